#include "engine/crowdskin.h"

#include "app/workload.h"
#include "cl/errors.h"
#include "engine/thread_pool.h"
#include "sched/plan.h"

#include <chrono>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace crowdskin {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
bool is_allocation_failure(int err) {
  return err == CL_MEM_OBJECT_ALLOCATION_FAILURE || err == CL_OUT_OF_RESOURCES || err == CL_OUT_OF_HOST_MEMORY ||
         err == CL_INVALID_BUFFER_SIZE;
}
}  // namespace

struct Service::Impl {
  struct BatchBuffers {
    cs::sched::Batch plan;
    ::cl::Buffer palette[2];
    std::vector<float> staging[2];  // host copies the palettes are written into, then sent non-blocking
    ::cl::Event written[2];
    ::cl::Buffer out[2];
    ::cl::Event done[2];
    float* mapped[2]{nullptr, nullptr};
  };
  struct Character {
    cs::asset::Character data;
    std::unique_ptr<cs::cl::Skinner> skinner;
    std::vector<int> instances;
    std::vector<BatchBuffers> batches;
  };

  explicit Impl(const ServiceOptions& o, std::unique_ptr<cs::cl::Runtime> r)
      : opt(o), rt(std::move(r)), pool(o.threads ? o.threads : std::max(1u, std::thread::hardware_concurrency())) {}

  ServiceOptions opt;
  std::unique_ptr<cs::cl::Runtime> rt;
  cs::engine::ThreadPool pool;
  std::vector<Character> chars;
  std::vector<InstanceDesc> inst;
  std::vector<cs::app::InstanceSpec> spec;
  std::vector<std::pair<int, std::uint32_t>> where;  // instance -> (character, index within its list)
  double t{0};
  bool planned{false};
  Method planned_method{Method::kDlb};
  int frame{-1};  // frames skinned so far - 1; buffer set = frame & 1
  std::vector<BatchOutput> outputs;
  FrameStats stats;
  Clock::time_point started;
  int retries{0};
  std::size_t fail_alloc_above{0};

  std::uint32_t stream_floats() const { return opt.tangents ? CS_STREAM_FLOATS_TANGENTS : CS_STREAM_FLOATS; }
  int set() const { return frame & 1; }
  int out_set(int f) const { return opt.keep_previous ? (f & 1) : 0; }

  ::cl::Buffer buffer(std::size_t bytes, cl_mem_flags flags) {
    if (fail_alloc_above && bytes > fail_alloc_above) throw ::cl::Error(CL_MEM_OBJECT_ALLOCATION_FAILURE, "clCreateBuffer (injected)");
    return ::cl::Buffer(rt->context(), flags | CL_MEM_ALLOC_HOST_PTR, bytes);
  }

  void unmap_all() {
    for (auto& c : chars)
      for (auto& b : c.batches)
        for (int s = 0; s < 2; ++s)
          if (b.mapped[s]) {
            rt->queue().enqueueUnmapMemObject(b.out[s], b.mapped[s]);
            b.mapped[s] = nullptr;
          }
  }

  void plan(Method m) {
    unmap_all();
    rt->queue().finish();
    const std::uint64_t global = rt->info().global_mem_bytes;
    const std::uint64_t cap = opt.memory_cap ? opt.memory_cap : global / 4 * 3;
    std::uint64_t need_total = 0;
    std::vector<std::uint64_t> need(chars.size());
    for (std::size_t k = 0; k < chars.size(); ++k) {
      const auto& c = chars[k];
      need[k] = std::uint64_t(c.instances.size()) *
                (std::uint64_t(c.data.joints.size()) * cs::cl::palette_components(m) + std::uint64_t(c.skinner->vertex_count()) * stream_floats()) * 4;
      need_total += need[k];
    }
    std::uint32_t limit = opt.max_batch;
    for (;;) {
      try {
        for (std::size_t k = 0; k < chars.size(); ++k) {
          auto& c = chars[k];
          c.batches.clear();
          if (c.instances.empty()) continue;
          cs::sched::PlanInput in;
          in.instances = std::uint32_t(c.instances.size());
          in.vertex_count = c.skinner->vertex_count();
          in.palette_floats_per_lane = std::uint32_t(c.data.joints.size()) * cs::cl::palette_components(m);
          in.stream_floats = stream_floats();
          in.vertex_major = opt.layout == Layout::kVertexMajor;
          in.max_alloc_bytes = rt->info().max_alloc_bytes;
          in.budget_bytes = need_total ? std::uint64_t(double(cap) * double(need[k]) / double(need_total)) : cap;
          in.buffers = 2;
          in.max_batch = limit;
          for (const auto& p : cs::sched::plan_batches(in)) {
            BatchBuffers b;
            b.plan = p;
            for (int s = 0; s < 2; ++s) {
              b.palette[s] = buffer(p.palette_bytes, CL_MEM_READ_ONLY);
              b.staging[s].assign(p.palette_bytes / sizeof(float), 0.f);
            }
            for (int s = 0; s < (opt.keep_previous ? 2 : 1); ++s) b.out[s] = buffer(p.output_bytes, CL_MEM_READ_WRITE);
            c.batches.push_back(std::move(b));
          }
        }
        break;
      } catch (const ::cl::Error& e) {
        if (!is_allocation_failure(e.err())) rt->fail(e, "allocating batch buffers");
        std::uint32_t largest = 0;
        for (auto& c : chars)
          for (auto& b : c.batches) largest = std::max(largest, b.plan.count);
        for (auto& c : chars) c.batches.clear();
        const std::uint32_t current = limit ? limit : std::max<std::uint32_t>(largest, CS_LANES * 2);
        if (current <= CS_LANES)
          throw std::runtime_error("allocating batch buffers failed on " + rt->info().name + " even for " + std::to_string(CS_LANES) +
                                   " instances: " + cs::cl::error_name(e.err()));
        limit = std::max<std::uint32_t>(CS_LANES, current / 2 / CS_LANES * CS_LANES);
        ++retries;
      }
    }
    planned = true;
    planned_method = m;
    frame = -1;
  }

  BatchBuffers& locate(int instance, std::uint32_t* lane) {
    if (instance < 0 || std::size_t(instance) >= inst.size()) throw std::out_of_range("instance " + std::to_string(instance) + " does not exist");
    if (frame < 0) throw std::logic_error("no frame has been skinned yet");
    auto& c = chars[std::size_t(where[std::size_t(instance)].first)];
    const std::uint32_t k = where[std::size_t(instance)].second;
    for (auto& b : c.batches)
      if (k >= b.plan.first && k < b.plan.first + b.plan.count) {
        *lane = k - b.plan.first;
        return b;
      }
    throw std::logic_error("instance " + std::to_string(instance) + " is in no batch");
  }

  const float* map_out(BatchBuffers& b, int s, const cs::cl::Skinner& sk, std::uint32_t lane) {
    if (opt.layout != Layout::kInstanceMajor) throw std::logic_error("vertices() needs the instance-major layout");
    if (!b.mapped[s]) {
      b.done[s].wait();
      b.mapped[s] = static_cast<float*>(rt->queue().enqueueMapBuffer(b.out[s], CL_TRUE, CL_MAP_READ, 0, b.plan.output_bytes));
    }
    return b.mapped[s] + std::size_t(lane) * sk.vertex_count() * stream_floats();
  }
};

Service::Service(const ServiceOptions& options) : impl_(std::make_unique<Impl>(options, std::make_unique<cs::cl::Runtime>(options.device))) {}
Service::Service(cl_context context, cl_command_queue queue, const ServiceOptions& options)
    : impl_(std::make_unique<Impl>(options, std::make_unique<cs::cl::Runtime>(context, queue))) {}
Service::~Service() {
  try {
    impl_->unmap_all();
    impl_->rt->queue().finish();
  } catch (...) {
  }
}

int Service::add_character(cs::asset::Character c) {
  Impl::Character ch;
  if (impl_->opt.tangents && !c.has_tangents()) throw std::invalid_argument("tangents requested but the character has none");
  ch.skinner = std::make_unique<cs::cl::Skinner>(*impl_->rt, cs::cl::pack_rest(c));
  ch.data = std::move(c);
  impl_->chars.push_back(std::move(ch));
  impl_->planned = false;
  return int(impl_->chars.size()) - 1;
}

int Service::add_instance(const InstanceDesc& d) {
  if (d.character < 0 || std::size_t(d.character) >= impl_->chars.size())
    throw std::invalid_argument("instance: character " + std::to_string(d.character) + " is not registered");
  const auto& c = impl_->chars[std::size_t(d.character)].data;
  if (!d.proportions.empty() && d.proportions.size() != c.joints.size())
    throw std::invalid_argument("instance: " + std::to_string(d.proportions.size()) + " proportion scales for " +
                                std::to_string(c.joints.size()) + " joints");
  if (!std::isfinite(d.time_offset) || !std::isfinite(d.speed)) throw std::invalid_argument("instance: time offset and speed must be finite");
  cs::app::InstanceSpec s;
  s.clip = c.clips.empty() || d.clip < 0 ? -1 : std::min(d.clip, int(c.clips.size()) - 1);
  s.time_offset = d.time_offset;
  s.speed = d.speed;
  s.wrap = d.loop ? cs::anim::Wrap::kLoop : cs::anim::Wrap::kClamp;
  s.proportion = d.proportions;
  s.root = d.root;
  impl_->inst.push_back(d);
  impl_->spec.push_back(s);
  auto& list = impl_->chars[std::size_t(d.character)].instances;
  impl_->where.emplace_back(d.character, std::uint32_t(list.size()));
  list.push_back(int(impl_->inst.size()) - 1);
  impl_->planned = false;
  return int(impl_->inst.size()) - 1;
}

std::size_t Service::instance_count() const { return impl_->inst.size(); }
std::uint32_t Service::vertex_count(int character) const { return impl_->chars.at(std::size_t(character)).skinner->vertex_count(); }
std::uint32_t Service::stream_floats() const { return impl_->stream_floats(); }
void Service::set_time(double t) { impl_->t = t; }
void Service::advance(double dt) { impl_->t += dt; }
double Service::time() const { return impl_->t; }
const cs::cl::DeviceInfo& Service::device() const { return impl_->rt->info(); }
int Service::allocation_retries() const { return impl_->retries; }
const std::vector<BatchOutput>& Service::outputs() const { return impl_->outputs; }

std::vector<std::vector<std::uint32_t>> Service::batch_sizes() const {
  std::vector<std::vector<std::uint32_t>> out;
  for (const auto& c : impl_->chars) {
    out.emplace_back();
    for (const auto& b : c.batches) out.back().push_back(b.plan.count);
  }
  return out;
}

FrameStats Service::skin(Method method) {
  Impl& I = *impl_;
  if (!I.planned || I.planned_method != method) {
    I.fail_alloc_above = 0;
    if (const char* e = std::getenv("CROWDSKIN_FAIL_ALLOC_ABOVE"); e && *e) I.fail_alloc_above = std::strtoull(e, nullptr, 10);
    I.plan(method);
  }
  I.started = Clock::now();
  ++I.frame;
  const int s = I.set(), os = I.out_set(I.frame);
  // The output set this frame writes may still be mapped from an earlier frame.
  for (auto& c : I.chars)
    for (auto& b : c.batches)
      if (b.mapped[os]) {
        I.rt->queue().enqueueUnmapMemObject(b.out[os], b.mapped[os]);
        b.mapped[os] = nullptr;
      }
  I.outputs.clear();
  I.stats = FrameStats{};
  double pose_ms = 0;
  const std::uint32_t comps = cs::cl::palette_components(method);
  try {
    for (std::size_t ci = 0; ci < I.chars.size(); ++ci) {
      auto& c = I.chars[ci];
      for (auto& b : c.batches) {
        const auto t0 = Clock::now();
        if (b.written[s]()) b.written[s].wait();  // the copy sent from this staging area two frames ago
        float* pal = b.staging[s].data();
        const std::uint32_t stride = b.plan.stride;
        I.pool.parallel_for(b.plan.count, [&](std::size_t lo, std::size_t hi) {
          for (std::size_t k = lo; k < hi; ++k) {
            const int id = c.instances[b.plan.first + k];
            const auto p = cs::app::instance_palette(c.data, I.spec[std::size_t(id)], I.t, method);
            cs::cl::write_lane(method, p, std::uint32_t(k), pal, stride);
          }
        });
        const std::size_t rows = c.data.joints.size() * comps;  // padding lanes repeat lane 0
        for (std::size_t r = 0; r < rows; ++r)
          for (std::uint32_t l = b.plan.count; l < stride; ++l) pal[r * stride + l] = pal[r * stride];
        pose_ms += ms_since(t0);
        // Non-blocking: the host goes on to the next batch while this one is copied and skinned.
        I.rt->queue().enqueueWriteBuffer(b.palette[s], CL_FALSE, 0, b.plan.palette_bytes, pal, nullptr, &b.written[s]);
        b.done[os] = c.skinner->enqueue(method, I.opt.layout, b.palette[s], b.plan.count, stride, b.out[os], I.opt.tangents);
        I.rt->queue().flush();  // start the kernel while the next batch's poses are evaluated
        BatchOutput o;
        o.character = int(ci);
        o.instances.assign(c.instances.begin() + b.plan.first, c.instances.begin() + b.plan.first + b.plan.count);
        o.buffer = b.out[os]();
        o.done = b.done[os]();
        I.outputs.push_back(std::move(o));
        ++I.stats.batches;
      }
    }
  } catch (const ::cl::Error& e) {
    I.rt->fail(e, "skinning a frame");
  }
  I.stats.pose_ms = pose_ms;
  return I.stats;
}

FrameStats Service::finish() {
  Impl& I = *impl_;
  if (I.frame < 0) return I.stats;
  const int os = I.out_set(I.frame);
  double kernel = 0;
  for (auto& c : I.chars)
    for (auto& b : c.batches) {
      b.done[os].wait();
      if (I.rt->profiling())
        kernel += double(b.done[os].getProfilingInfo<CL_PROFILING_COMMAND_END>() - b.done[os].getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
    }
  I.stats.kernel_ms = kernel;
  I.stats.wall_ms = ms_since(I.started);
  return I.stats;
}

const float* Service::vertices(int instance) {
  std::uint32_t lane = 0;
  auto& b = impl_->locate(instance, &lane);
  return impl_->map_out(b, impl_->out_set(impl_->frame), *impl_->chars[std::size_t(impl_->where[std::size_t(instance)].first)].skinner, lane);
}

const float* Service::previous_vertices(int instance) {
  if (!impl_->opt.keep_previous) throw std::logic_error("previous_vertices() needs ServiceOptions::keep_previous");
  if (impl_->frame < 1) return nullptr;
  std::uint32_t lane = 0;
  auto& b = impl_->locate(instance, &lane);
  return impl_->map_out(b, impl_->out_set(impl_->frame - 1), *impl_->chars[std::size_t(impl_->where[std::size_t(instance)].first)].skinner, lane);
}

Bounds Service::bounds(int instance) {
  const float* v = vertices(instance);
  const std::uint32_t n = vertex_count(impl_->where[std::size_t(instance)].first), S = stream_floats();
  Bounds b;
  b.min = glm::vec3(std::numeric_limits<float>::infinity());
  b.max = -b.min;
  for (std::uint32_t k = 0; k < n; ++k) {
    const glm::vec3 p(v[k * S], v[k * S + 1], v[k * S + 2]);
    b.min = glm::min(b.min, p);
    b.max = glm::max(b.max, p);
  }
  return b;
}

}  // namespace crowdskin
