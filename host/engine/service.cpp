#include "engine/service.h"

#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "cl/errors.h"
#include "cl/runtime.h"
#include "engine/thread_pool.h"
#include "sched/plan.h"
#include "skin/decode.h"
#include "skin/skinner.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <mutex>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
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
    int dev{0};
    ::cl::Buffer palette[2];
    // Devices that share host memory: palette[s] is mapped and written in place, no copy. Others: the
    // palettes are written into host staging copies, then sent non-blocking.
    bool mapped_palette{false};
    std::vector<float> staging[2];
    ::cl::Event written[2];
    ::cl::Buffer out[2];
    ::cl::Event done[2];
    float* mapped[2]{nullptr, nullptr};
    cs::skin::ScalePath path{cs::skin::ScalePath::kRigid};  // the last frame's (tried first)
    cs::skin::InstancePalette decided;                        // the palette that set it (its report)
  };
  struct Character {
    cs::asset::Character data;
    std::vector<std::unique_ptr<cs::skin::Skinner>> skinners;  // one per device
    std::vector<int> instances;
    std::vector<BatchBuffers> batches;
    cs::anim::TwoPhaseBind bind;  // two-phase's pose-independent part, computed once
    float* user_out{nullptr};  // caller memory for the output (set_output_memory)
    std::size_t user_floats{0};
    Method method{Method::kDlb};          // what skin() uses for it
    Method planned_method{Method::kDlb};  // what its batches were planned for
  };

  Impl(const ServiceOptions& o, std::vector<std::unique_ptr<cs::cl::Runtime>> r)
      : opt(o), rts(std::move(r)), pool(o.threads ? o.threads : std::max(1u, std::thread::hardware_concurrency())) {
    if (!(opt.memory_share > 0 && opt.memory_share <= 1))
      throw std::invalid_argument("ServiceOptions: memory_share must be in (0, 1], not " + std::to_string(opt.memory_share));
    if (opt.tangents && opt.format != Format::kF32)
      throw std::invalid_argument(std::string("ServiceOptions: the ") + cs::skin::format_name(opt.format) + " vertex format has no tangents");
    weight.assign(rts.size(), 1.0 / double(rts.size()));
    measured.assign(rts.size(), 0.0);
    share.assign(rts.size(), 0);
  }

  ServiceOptions opt;
  std::vector<std::unique_ptr<cs::cl::Runtime>> rts;
  cs::engine::ThreadPool pool;
  std::vector<Character> chars;
  std::vector<InstanceDesc> inst;
  std::vector<cs::anim::InstanceSpec> spec;
  std::vector<std::pair<int, std::uint32_t>> where;  // instance -> (character, index within its list); character -1: removed
  bool repacked{false};                               // an instance was removed since the last skin()
  double t{0};
  bool planned{false};
  int frame{-1};  // frames skinned since the last plan - 1; buffer set = frame & 1
  std::vector<BatchOutput> outputs;
  FrameStats stats;
  Clock::time_point started;
  int retries{0};
  int rebalances{0};
  std::size_t fail_alloc_above{0};
  std::vector<double> weight, measured;  // per device: share of the instances, vertices/s
  std::vector<std::size_t> share;        // per device: instances in the current plan

  std::uint32_t stream_floats() const { return cs::skin::stream_floats(opt.format, opt.tangents); }
  int set() const { return frame & 1; }
  int out_set(int f) const { return opt.keep_previous ? (f & 1) : 0; }
  ::cl::CommandQueue& queue(int dev) { return rts[std::size_t(dev)]->queue(); }

  // Palettes in driver-allocated host-visible memory; outputs through Runtime::output_buffer (huge
  // pages where the device shares host memory).
  ::cl::Buffer buffer(int dev, std::size_t bytes, cl_mem_flags flags, bool output = false) {
    if (fail_alloc_above && bytes > fail_alloc_above) throw ::cl::Error(CL_MEM_OBJECT_ALLOCATION_FAILURE, "clCreateBuffer (injected)");
    if (output) return rts[std::size_t(dev)]->output_buffer(bytes, flags);
    return ::cl::Buffer(rts[std::size_t(dev)]->context(), flags | CL_MEM_ALLOC_HOST_PTR, bytes);
  }

  void unmap_all() {
    for (auto& c : chars)
      for (auto& b : c.batches)
        for (int s = 0; s < 2; ++s)
          if (b.mapped[s]) {
            queue(b.dev).enqueueUnmapMemObject(b.out[s], b.mapped[s]);
            b.mapped[s] = nullptr;
          }
  }

  // Splits n instances between the devices by weight: contiguous ranges, multiples of 16 but the last.
  std::vector<std::uint32_t> split(std::uint32_t n) const {
    std::vector<std::uint32_t> parts(rts.size(), 0);
    std::uint32_t left = n;
    for (std::size_t d = 0; d + 1 < rts.size(); ++d) {
      std::uint32_t k = std::uint32_t(std::lround(weight[d] * n));
      if (k < n) k = k / CS_LANES * CS_LANES;
      parts[d] = std::min(k, left);
      left -= parts[d];
    }
    parts.back() = left;
    return parts;
  }

  // Plans every character's batches for its method (the palette sizes depend on it).
  void plan() {
    unmap_all();
    for (auto& r : rts) r->queue().finish();
    // Each character's share of the memory budget, by what its buffers need.
    std::vector<std::uint64_t> need(chars.size());
    std::uint64_t need_total = 0;
    for (std::size_t k = 0; k < chars.size(); ++k) {
      const auto& c = chars[k];
      need[k] = std::uint64_t(c.instances.size()) *
                (std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) + std::uint64_t(c.skinners[0]->vertex_count()) * stream_floats()) * 4;
      need_total += need[k];
    }
    std::uint32_t limit = opt.max_batch;
    for (;;) {
      try {
        std::fill(share.begin(), share.end(), 0);
        for (std::size_t d = 0; d < rts.size(); ++d) {
          const std::uint64_t global = rts[d]->info().global_mem_bytes;
          const std::uint64_t cap = opt.memory_cap ? opt.memory_cap : std::uint64_t(double(global) * opt.memory_share);
          for (std::size_t k = 0; k < chars.size(); ++k) {
            auto& c = chars[k];
            if (d == 0) c.batches.clear();
            const auto parts = split(std::uint32_t(c.instances.size()));
            const std::uint32_t begin = std::accumulate(parts.begin(), parts.begin() + std::ptrdiff_t(d), 0u);
            if (parts[d] == 0) continue;
            cs::sched::PlanInput in;
            in.instances = parts[d];
            in.vertex_count = c.skinners[d]->vertex_count();
            in.palette_floats_per_lane = cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()));
            in.stream_floats = stream_floats();
            in.vertex_major = opt.layout == Layout::kVertexMajor;
            in.max_alloc_bytes = rts[d]->info().max_alloc_bytes;
            in.budget_bytes = need_total ? std::uint64_t(double(cap) * double(need[k]) / double(need_total)) : cap;
            in.buffers = 2;
            in.max_batch = limit;
            for (auto p : cs::sched::plan_batches(in)) {
              p.first += begin;
              BatchBuffers b;
              b.plan = p;
              b.dev = int(d);
              b.mapped_palette = rts[d]->info().host_unified_memory;
              for (int s = 0; s < 2; ++s) {
                b.palette[s] = buffer(int(d), p.palette_bytes, CL_MEM_READ_ONLY);
                if (!b.mapped_palette) b.staging[s].assign(p.palette_bytes / sizeof(float), 0.f);
              }
              if (c.user_out) {
                float* at = c.user_out + std::size_t(p.first) * cs::skin::instance_stride(c.skinners[d]->vertex_count(), stream_floats());
                b.out[0] = ::cl::Buffer(rts[d]->context(), CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, p.output_bytes, at);
              } else {
                for (int s = 0; s < (opt.keep_previous ? 2 : 1); ++s) b.out[s] = buffer(int(d), p.output_bytes, CL_MEM_READ_WRITE, true);
              }
              c.batches.push_back(std::move(b));
            }
            share[d] += parts[d];
          }
        }
        break;
      } catch (const ::cl::Error& e) {
        if (!is_allocation_failure(e.err())) rts[0]->fail(e, "allocating batch buffers");
        std::uint32_t largest = 0;
        for (auto& c : chars)
          for (auto& b : c.batches) largest = std::max(largest, b.plan.count);
        for (auto& c : chars) c.batches.clear();
        const std::uint32_t current = limit ? limit : std::max<std::uint32_t>(largest, CS_LANES * 2);
        if (current <= CS_LANES)
          throw std::runtime_error("allocating batch buffers failed even for " + std::to_string(CS_LANES) + " instances: " +
                                   cs::cl::error_name(e.err()));
        limit = std::max<std::uint32_t>(CS_LANES, current / 2 / CS_LANES * CS_LANES);
        ++retries;
      }
    }
    planned = true;
    for (auto& c : chars) c.planned_method = c.method;
    frame = -1;
  }

  // Character `id`, or std::invalid_argument naming the call and the characters there are.
  Character& character(int id, const char* call) {
    if (id < 0 || std::size_t(id) >= chars.size())
      throw std::invalid_argument(std::string(call) + ": character " + std::to_string(id) + " is not registered (" +
                                  std::to_string(chars.size()) + " characters)");
    return chars[std::size_t(id)];
  }

  // Throws std::out_of_range unless `id` is an instance that was added and not removed.
  void live_instance(int id, const char* call) const {
    if (id < 0 || std::size_t(id) >= inst.size())
      throw std::out_of_range(std::string(call) + ": instance " + std::to_string(id) + " does not exist");
    if (where[std::size_t(id)].first < 0) throw std::out_of_range(std::string(call) + ": instance " + std::to_string(id) + " was removed");
  }

  // Checks an instance's description against its character; its pose description. Throws
  // std::invalid_argument for an unknown character or clip, proportions of another joint count, or
  // a time offset or speed that is not finite.
  cs::anim::InstanceSpec spec_of(const InstanceDesc& d, const char* call) {
    const auto& c = character(d.character, call).data;
    // Clip 0 of a model without animation is its rest pose (the default of InstanceDesc).
    if (d.clip < -1 || (d.clip >= int(c.clips.size()) && !(c.clips.empty() && d.clip == 0)))
      throw std::invalid_argument(std::string(call) + ": clip " + std::to_string(d.clip) + " does not exist (the character has " +
                                  std::to_string(c.clips.size()) + " clips; -1 is the rest pose)");
    if (!d.proportions.empty() && d.proportions.size() != c.joints.size())
      throw std::invalid_argument(std::string(call) + ": " + std::to_string(d.proportions.size()) + " proportion scales for " +
                                  std::to_string(c.joints.size()) + " joints");
    if (!std::isfinite(d.time_offset) || !std::isfinite(d.speed))
      throw std::invalid_argument(std::string(call) + ": time offset and speed must be finite");
    cs::anim::InstanceSpec s;
    s.clip = c.clips.empty() ? -1 : d.clip;
    s.time_offset = d.time_offset;
    s.speed = d.speed;
    s.wrap = d.loop ? cs::asset::Wrap::kLoop : cs::asset::Wrap::kClamp;
    s.proportion.clear();
    for (const auto& m : d.proportions) s.proportion.push_back(to_glm(m));
    s.root = to_glm(d.root);
    return s;
  }

  BatchBuffers& locate(int instance, std::uint32_t* lane) {
    live_instance(instance, "vertices");
    if (frame < 0) throw std::logic_error("no frame has been skinned yet");
    if (repacked) throw std::logic_error("instances were removed since the last frame: call skin() before reading results");
    auto& c = chars[std::size_t(where[std::size_t(instance)].first)];
    const std::uint32_t k = where[std::size_t(instance)].second;
    for (auto& b : c.batches)
      if (k >= b.plan.first && k < b.plan.first + b.plan.count) {
        *lane = k - b.plan.first;
        return b;
      }
    throw std::logic_error("instance " + std::to_string(instance) + " is in no batch");
  }

  const float* map_out(BatchBuffers& b, int s, std::uint32_t vertex_count, std::uint32_t lane) {
    if (opt.layout != Layout::kInstanceMajor) throw std::logic_error("vertices() needs the instance-major layout");
    if (!b.mapped[s]) {
      b.done[s].wait();
      b.mapped[s] = static_cast<float*>(queue(b.dev).enqueueMapBuffer(b.out[s], CL_TRUE, CL_MAP_READ, 0, b.plan.output_bytes));
    }
    return b.mapped[s] + std::size_t(lane) * cs::skin::instance_stride(vertex_count, stream_floats());
  }
};

namespace {
std::vector<std::unique_ptr<cs::cl::Runtime>> open_devices(const ServiceOptions& o) {
  std::vector<std::unique_ptr<cs::cl::Runtime>> r;
  if (o.devices.empty()) {
    r.push_back(std::make_unique<cs::cl::Runtime>(o.device));
    return r;
  }
  for (const auto& sel : o.devices) {
    auto rt = std::make_unique<cs::cl::Runtime>(sel);
    for (const auto& other : r)
      if (other->info().global_index == rt->info().global_index)
        throw std::invalid_argument("device '" + sel + "' is given twice (" + rt->info().name + ")");
    r.push_back(std::move(rt));
  }
  return r;
}
}  // namespace

Service::Service(const ServiceOptions& options) : impl_(std::make_unique<Impl>(options, open_devices(options))) {}
Service::Service(cl_context context, cl_command_queue queue, const ServiceOptions& options) {
  std::vector<std::unique_ptr<cs::cl::Runtime>> r;
  r.push_back(std::make_unique<cs::cl::Runtime>(context, queue));
  impl_ = std::make_unique<Impl>(options, std::move(r));
}
Service::~Service() {
  try {
    impl_->unmap_all();
    for (auto& r : impl_->rts) r->queue().finish();
  } catch (...) {
  }
}

int Service::add_character(const std::string& model) { return ServiceAccess::add_character(*this, cs::asset::load_model(model)); }

const cs::cl::DeviceInfo& ServiceAccess::device(const Service& s) { return s.impl_->rts[0]->info(); }

int ServiceAccess::add_character(Service& s, cs::asset::Character c) {
  auto& impl_ = s.impl_;
  Service::Impl::Character ch;
  if (impl_->opt.tangents && !c.has_tangents()) throw std::invalid_argument("tangents requested but the character has none");
  const auto rest = cs::skin::pack_rest(c);
  for (auto& rt : impl_->rts) ch.skinners.push_back(std::make_unique<cs::skin::Skinner>(*rt, rest));
  ch.bind = cs::anim::two_phase_bind(c);
  ch.data = std::move(c);
  impl_->chars.push_back(std::move(ch));
  impl_->planned = false;
  return int(impl_->chars.size()) - 1;
}

int Service::add_instance(const InstanceDesc& d) {
  const cs::anim::InstanceSpec s = impl_->spec_of(d, "instance");
  auto& ch = impl_->chars[std::size_t(d.character)];
  if (ch.user_out)
    throw std::invalid_argument("instance: character " + std::to_string(d.character) + " writes into caller memory sized for its instances; "
                                "call set_output_memory again after adding instances");
  impl_->inst.push_back(d);
  impl_->spec.push_back(s);
  impl_->where.emplace_back(d.character, std::uint32_t(ch.instances.size()));
  ch.instances.push_back(int(impl_->inst.size()) - 1);
  impl_->planned = false;
  return int(impl_->inst.size()) - 1;
}

void Service::remove_instance(int id) {
  impl_->live_instance(id, "remove_instance");
  auto& [ci, k] = impl_->where[std::size_t(id)];
  auto& ch = impl_->chars[std::size_t(ci)];
  if (ch.user_out)
    throw std::invalid_argument("remove_instance: character " + std::to_string(ci) + " writes into caller memory laid out by its instances; "
                                "call set_output_memory(" + std::to_string(ci) + ", nullptr, 0) first");
  ch.instances.erase(ch.instances.begin() + std::ptrdiff_t(k));
  for (std::size_t n = k; n < ch.instances.size(); ++n) impl_->where[std::size_t(ch.instances[n])].second = std::uint32_t(n);
  ci = -1;  // removed: the id is never given again
  impl_->planned = false;
  impl_->repacked = true;
}

void Service::set_instance(int id, const InstanceDesc& d) {
  impl_->live_instance(id, "set_instance");
  if (d.character != impl_->inst[std::size_t(id)].character)
    throw std::invalid_argument("set_instance: instance " + std::to_string(id) + " is of character " +
                                std::to_string(impl_->inst[std::size_t(id)].character) + ", not " + std::to_string(d.character) +
                                " (remove it and add one of the other character)");
  impl_->spec[std::size_t(id)] = impl_->spec_of(d, "set_instance");
  impl_->inst[std::size_t(id)] = d;
}

const InstanceDesc& Service::instance(int id) const {
  impl_->live_instance(id, "instance");
  return impl_->inst[std::size_t(id)];
}

std::size_t Service::instance_count() const {
  std::size_t n = 0;
  for (const auto& c : impl_->chars) n += c.instances.size();  // removed instances are in no list
  return n;
}

std::size_t Service::instance_stride(int character) const {
  return cs::skin::instance_stride(vertex_count(character), stream_floats());
}

void Service::set_output_memory(int character, float* memory, std::size_t floats) {
  auto& c = impl_->character(character, "set_output_memory");
  if (memory) {
    if (impl_->opt.keep_previous) throw std::invalid_argument("set_output_memory: not with keep_previous");
    if (impl_->opt.layout != Layout::kInstanceMajor) throw std::invalid_argument("set_output_memory: needs the instance-major layout");
    if (reinterpret_cast<std::uintptr_t>(memory) % 64 != 0) throw std::invalid_argument("set_output_memory: memory must be 64-byte aligned");
    const std::size_t need = c.instances.size() * instance_stride(character);
    if (floats < need)
      throw std::invalid_argument("set_output_memory: " + std::to_string(floats) + " floats given, " + std::to_string(need) + " needed (" +
                                  std::to_string(c.instances.size()) + " instances x " + std::to_string(instance_stride(character)) + ")");
  }
  impl_->unmap_all();
  for (auto& r : impl_->rts) r->queue().finish();
  c.user_out = memory;
  c.user_floats = floats;
  impl_->planned = false;
}
std::uint32_t Service::vertex_count(int character) const { return impl_->character(character, "vertex_count").skinners[0]->vertex_count(); }
std::uint32_t Service::stream_floats() const { return impl_->stream_floats(); }
void Service::set_time(double t) { impl_->t = t; }
void Service::advance(double dt) { impl_->t += dt; }
double Service::time() const { return impl_->t; }
DeviceInfo Service::device() const {
  const auto& i = impl_->rts[0]->info();
  DeviceInfo d;
  d.name = i.name;
  d.vendor = i.vendor;
  d.type = i.type;
  d.version = i.device_version;
  d.compute_units = i.compute_units;
  d.global_mem_bytes = i.global_mem_bytes;
  d.host_unified_memory = i.host_unified_memory;
  return d;
}
std::uint32_t Service::joint_count(int character) const { return std::uint32_t(impl_->character(character, "joint_count").data.joints.size()); }
std::vector<std::string> Service::clip_names(int character) const {
  std::vector<std::string> names;
  for (const auto& c : impl_->character(character, "clip_names").data.clips) names.push_back(c.name);
  return names;
}

const char* version() { return CROWDSKIN_VERSION; }
std::string assets_dir() { return cs::asset::assets_dir(); }
std::string default_model() { return cs::asset::default_model_path(); }
const char* to_string(Method m) { return cs::skin::method_name(m); }
Vertex decode_vertex(Format f, const float* words) {
  const auto d = cs::skin::decode_vertex(f, words);
  Vertex v;
  for (int k = 0; k < 3; ++k) {
    v.position[k] = d.position[k];
    v.normal[k] = d.normal[k];
  }
  return v;
}
int Service::allocation_retries() const { return impl_->retries; }
const std::vector<BatchOutput>& Service::outputs() const { return impl_->outputs; }

std::vector<Service::DeviceShare> Service::device_shares() const {
  std::vector<DeviceShare> v;
  for (std::size_t d = 0; d < impl_->rts.size(); ++d) v.push_back({impl_->rts[d]->info().name, impl_->share[d], impl_->measured[d]});
  return v;
}

std::vector<Service::ScaleReport> Service::scale_paths() const {
  std::vector<ScaleReport> out;
  for (const auto& c : impl_->chars) {
    ScaleReport r;
    auto name = [&](int j) { return cs::asset::joint_name(c.data, std::size_t(j)); };
    const Method method = c.planned_method;
    if (method == Method::kLbs) r.reason = "lbs";
    const cs::skin::InstancePalette* decided = nullptr;
    for (const auto& b : c.batches) {
      if (!decided || b.path > r.path) {
        r.path = b.path;
        decided = &b.decided;
      }
      if (b.decided.singular_joint >= 0 && r.singular_joint.empty()) r.singular_joint = name(b.decided.singular_joint);
    }
    if (decided && method != Method::kLbs) {
      r.reason = cs::skin::path_reason(decided->deciding_joint, decided->deciding, decided->deciding_joint < 0 ? "" : name(decided->deciding_joint));
      if (method == Method::kDlbScale) r.reason = "dlb-scale always takes the two-phase path; " + r.reason;
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<std::vector<std::uint32_t>> Service::batch_sizes() const {
  std::vector<std::vector<std::uint32_t>> out;
  for (const auto& c : impl_->chars) {
    out.emplace_back();
    for (const auto& b : c.batches) out.back().push_back(b.plan.count);
  }
  return out;
}

FrameStats Service::skin(Method method) {
  for (auto& c : impl_->chars) c.method = method;
  return skin();
}

void Service::set_method(int character, Method method) { impl_->character(character, "set_method").method = method; }
Method Service::method(int character) const { return impl_->character(character, "method").method; }

FrameStats Service::skin() {
  Impl& I = *impl_;
  bool replan = !I.planned;
  for (const auto& c : I.chars) replan |= c.method != c.planned_method;
  if (replan) {
    I.fail_alloc_above = 0;
    if (const char* e = std::getenv("CROWDSKIN_FAIL_ALLOC_ABOVE"); e && *e) I.fail_alloc_above = std::strtoull(e, nullptr, 10);
    I.plan();
  }
  I.repacked = false;
  I.started = Clock::now();
  ++I.frame;
  const int s = I.set(), os = I.out_set(I.frame);
  for (auto& c : I.chars)  // the output set this frame writes may still be mapped from an earlier frame
    for (auto& b : c.batches)
      if (b.mapped[os]) {
        I.queue(b.dev).enqueueUnmapMemObject(b.out[os], b.mapped[os]);
        b.mapped[os] = nullptr;
      }
  I.outputs.clear();
  I.stats = FrameStats{};
  double pose_ms = 0;
  try {
    for (std::size_t ci = 0; ci < I.chars.size(); ++ci) {
      auto& c = I.chars[ci];
      const Method method = c.method;
      for (auto& b : c.batches) {
        float* pal;
        if (b.mapped_palette) {
          // Blocking: the in-order queue first finishes what it holds, the kernel that last read this
          // palette included (on a CPU device the pose threads and the kernels share the cores, so
          // there is no overlap to lose). Measured: see docs/PERFORMANCE.md, "End to end".
          pal = static_cast<float*>(I.queue(b.dev).enqueueMapBuffer(b.palette[s], CL_TRUE, CL_MAP_WRITE_INVALIDATE_REGION, 0, b.plan.palette_bytes));
        } else {
          if (b.written[s]()) b.written[s].wait();  // the copy sent from this staging area two frames ago
          pal = b.staging[s].data();
        }
        const auto t0 = Clock::now();
        const std::uint32_t stride = b.plan.stride;
        // The batch's path: the one its palettes took last frame, tried first; when an instance needs
        // a more general one (a scale appeared), the batch is evaluated again with that path.
        using cs::skin::ScalePath;
        ScalePath path = cs::skin::kernel_path(method, b.path);
        try {
          for (;;) {
            std::atomic<int> seen{int(ScalePath::kRigid)};
            std::atomic<bool> singular{false};
            std::mutex decided_lock;
            cs::skin::InstancePalette decided;
            I.pool.parallel_for(b.plan.count, [&](std::size_t lo, std::size_t hi) {
              // One tile's lanes at a time, so that each palette row is written once per tile: reused by
              // the range's tiles.
              std::array<cs::skin::InstancePalette, CS_LANES> p;
              for (std::size_t k = lo; k < hi;) {
                const std::size_t end = std::min(hi, (k / CS_LANES + 1) * CS_LANES);
                ScalePath tile = ScalePath::kRigid;
                for (std::size_t m = k; m < end; ++m) {
                  const int id = c.instances[b.plan.first + m];
                  cs::anim::instance_palette(c.data, I.spec[std::size_t(id)], I.t, method, &c.bind, p[m - k]);
                  const ScalePath q = cs::skin::kernel_path(method, p[m - k].path);
                  if (q > tile) tile = q;
                  const bool first_singular = p[m - k].singular_joint >= 0 && !singular.load();
                  if (int(q) > seen.load() || first_singular) {
                    std::lock_guard<std::mutex> g(decided_lock);
                    if (int(q) > seen.load()) {
                      const int keep = decided.singular_joint;
                      decided = p[m - k];
                      decided.path = q;
                      if (decided.singular_joint < 0) decided.singular_joint = keep;
                      seen = int(q);
                    }
                    if (p[m - k].singular_joint >= 0 && decided.singular_joint < 0) decided.singular_joint = p[m - k].singular_joint;
                    if (decided.singular_joint >= 0) singular = true;
                  }
                }
                if (tile <= path) cs::skin::write_lanes(method, path, std::span(p.data(), end - k), std::uint32_t(k), pal);
                k = end;
              }
            });
            b.path = ScalePath(seen.load());
            b.decided = std::move(decided);
            if (b.path <= path) break;
            path = b.path;
          }
        } catch (...) {
          if (b.mapped_palette) I.queue(b.dev).enqueueUnmapMemObject(b.palette[s], pal);
          throw;
        }
        cs::skin::pad_lanes(method, path, std::uint32_t(c.data.joints.size()), b.plan.count, stride, pal);
        const auto J = cs::skin::palette_entries(method, path, std::uint32_t(c.data.joints.size()));
        pose_ms += ms_since(t0);
        // Non-blocking: the host goes on to the next batch while this one is copied and skinned.
        if (b.mapped_palette)
          I.queue(b.dev).enqueueUnmapMemObject(b.palette[s], pal);
        else
          I.queue(b.dev).enqueueWriteBuffer(b.palette[s], CL_FALSE, 0, b.plan.palette_bytes, pal, nullptr, &b.written[s]);
        b.done[os] = c.skinners[std::size_t(b.dev)]->enqueue(method, I.opt.layout, b.palette[s], J, b.plan.count, stride, b.out[os], I.opt.tangents, nullptr, I.opt.format, path);
        I.queue(b.dev).flush();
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
    I.rts[0]->fail(e, "skinning a frame");
  }
  I.stats.pose_ms = pose_ms;
  return I.stats;
}

FrameStats Service::finish() {
  Impl& I = *impl_;
  if (I.frame < 0) return I.stats;
  const int os = I.out_set(I.frame);
  std::vector<double> dev_ms(I.rts.size(), 0.0), dev_verts(I.rts.size(), 0.0);
  double kernel = 0;
  for (auto& c : I.chars)
    for (auto& b : c.batches) {
      b.done[os].wait();
      if (I.rts[std::size_t(b.dev)]->profiling()) {
        const double ms = double(b.done[os].getProfilingInfo<CL_PROFILING_COMMAND_END>() - b.done[os].getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
        kernel += ms;
        dev_ms[std::size_t(b.dev)] += ms;
        dev_verts[std::size_t(b.dev)] += double(b.plan.count) * c.skinners[0]->vertex_count();
      }
    }
  for (auto& c : I.chars)
    if (c.user_out)
      for (auto& b : c.batches)
        if (!b.mapped[os]) b.mapped[os] = static_cast<float*>(I.queue(b.dev).enqueueMapBuffer(b.out[os], CL_TRUE, CL_MAP_READ, 0, b.plan.output_bytes));
  I.stats.kernel_ms = kernel;
  I.stats.wall_ms = ms_since(I.started);
  for (std::size_t d = 0; d < I.rts.size(); ++d)
    if (dev_ms[d] > 0) I.measured[d] = dev_verts[d] / (dev_ms[d] * 1e-3);
  // Several devices: after a frame, move the split towards the measured throughputs (a few times).
  if (I.rts.size() > 1 && I.rebalances < 3) {
    double total = 0;
    bool all = true;
    for (double m : I.measured) {
      total += m;
      all &= m > 0;
    }
    if (all && total > 0) {
      double change = 0;
      std::vector<double> w(I.rts.size());
      for (std::size_t d = 0; d < w.size(); ++d) {
        w[d] = I.measured[d] / total;
        change = std::max(change, std::abs(w[d] - I.weight[d]));
      }
      if (change > 0.05) {
        I.weight = w;
        I.planned = false;  // the next skin() replans with the new split
        ++I.rebalances;
      }
    }
  }
  return I.stats;
}

const float* Service::vertices(int instance) {
  std::uint32_t lane = 0;
  auto& b = impl_->locate(instance, &lane);
  return impl_->map_out(b, impl_->out_set(impl_->frame), vertex_count(impl_->where[std::size_t(instance)].first), lane);
}

const float* Service::previous_vertices(int instance) {
  if (!impl_->opt.keep_previous) throw std::logic_error("previous_vertices() needs ServiceOptions::keep_previous");
  if (impl_->frame < 1) return nullptr;
  std::uint32_t lane = 0;
  auto& b = impl_->locate(instance, &lane);
  return impl_->map_out(b, impl_->out_set(impl_->frame - 1), vertex_count(impl_->where[std::size_t(instance)].first), lane);
}

Bounds Service::bounds(int instance) {
  const float* v = vertices(instance);
  const std::uint32_t n = vertex_count(impl_->where[std::size_t(instance)].first), S = stream_floats();
  glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
  for (std::uint32_t k = 0; k < n; ++k) {
    const glm::vec3 p = cs::skin::decode_vertex(impl_->opt.format, v + std::size_t(k) * S).position;
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  Bounds b;
  for (int k = 0; k < 3; ++k) {
    b.min[k] = lo[k];
    b.max[k] = hi[k];
  }
  return b;
}

}  // namespace crowdskin
