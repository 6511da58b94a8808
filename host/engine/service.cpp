#include "engine/service.h"

#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "asset/lod.h"
#include "cl/errors.h"
#include "cl/runtime.h"
#include "engine/thread_pool.h"
#include "io/bytes.h"
#include "sched/plan.h"
#include "skin/decode.h"
#include "engine/arena.h"
#include "engine/dispatch_job.h"
#include "engine/memory.h"
#include "engine/palette_job.h"
#include "skin/dispatch.h"
#include "skin/rest_pool.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <numeric>
#include <optional>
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
  using Arena = cs::engine::Arena;
  // A range of a character's instances at one LOD (rows first .. first + count) and where its pieces
  // lie in its arena: the arena's output (a sub-buffer each, for outputs()), and its rows and
  // palettes in the arena's frame buffer.
  struct Batch {
    cs::sched::Batch plan;
    int dev{0};
    std::size_t arena{0};
    cs::engine::ArenaPlace at;
    ::cl::Buffer out[2];
    ::cl::Event done[2];
    int ran_frame{-1};          // the frame whose kernel last ran on this batch
    std::uint32_t ran_count{0}; // and the instances it skinned
    cs::skin::ScalePath path{cs::skin::ScalePath::kRigid};  // the last frame's need (tried first)
    cs::skin::InstancePalette decided;                        // the palette that set it (its report)
  };
  // One LOD of a character: its mesh in each device's rest pool and its batches.
  struct Mesh {
    std::vector<int> rest;  // its RestPool mesh, per device
    std::uint32_t vertices{0};
    std::uint32_t slots{4};
    std::size_t rest_bytes{0};  // on each device
    std::vector<Batch> batches;
    float* user_out{nullptr};  // caller memory for the output (set_output_memory)
    std::uint32_t vertex_count() const { return vertices; }
  };
  struct Character {
    cs::asset::Character data;  // LOD 0's: the skeleton, the clips and LOD 0's mesh
    std::vector<Mesh> meshes;   // LOD 0, 1, ...
    std::vector<double> lod_distances;
    std::vector<int> instances;
    cs::anim::TwoPhaseBind bind;  // two-phase's pose-independent part, computed once
    // Per palette joint (any LOD): skin() refuses poses that would carry a vertex past skin::kMaxReach.
    cs::engine::ReachLimits reach;
    Method method{Method::kDlb};          // what skin() uses for it
    Method planned_method{Method::kDlb};  // what its batches were planned for
  };
  // One device's meshes (every character's, every LOD) and compiled kernels.
  struct Device {
    explicit Device(cs::cl::Runtime& rt) : rest(rt), kernels(rt) {}
    cs::skin::RestPool rest;
    cs::skin::KernelCache kernels;
    std::uint32_t lanes{0};  // kernel_lanes(), read at the first frame
  };
  struct Fade {
    bool active{false};
    std::vector<ClipLayer> from;
    ClipLayer to;
    double start{0}, duration{1};
  };
  struct Instance {
    InstanceDesc desc;
    cs::anim::InstanceSpec spec;
    int character{-1};       // -1: removed
    std::uint32_t slot{0};   // index in its character's instance list (its row)
    bool visible{true};
    int lod_pin{-1};
    int lod{0};              // this frame's
    int last_lod{-1};        // the LOD its output is at; -1: never skinned since the plan
    double last_time{0};     // the service time it was last skinned at
    int written[2]{-1, -1};  // per output set: the frame that last wrote its row (-1: none)
    Fade fade;
    std::shared_ptr<const cs::anim::FedPose> fed;
  };

  // The options' limits, checked before anything is made from them.
  static const ServiceOptions& checked(const ServiceOptions& o) {
    if (o.threads > kMaxThreads)
      throw std::invalid_argument("ServiceOptions: threads " + std::to_string(o.threads) + " is more than " + std::to_string(kMaxThreads) + " (0: one per core)");
    if (o.memory_cap > kMaxMemoryCap)
      throw std::invalid_argument("ServiceOptions: memory_cap " + std::to_string(o.memory_cap) + " bytes is more than " + cs::io::format_bytes(kMaxMemoryCap) +
                                  ", more than any device has (0: memory_share of the device's memory)");
    return o;
  }

  Impl(const ServiceOptions& o, std::vector<std::unique_ptr<cs::cl::Runtime>> r)
      : opt(checked(o)), rts(std::move(r)), pool(o.threads ? o.threads : std::max(1u, std::thread::hardware_concurrency())) {
    if (!(opt.memory_share > 0 && opt.memory_share <= 1))
      throw std::invalid_argument("ServiceOptions: memory_share must be in (0, 1], not " + std::to_string(opt.memory_share));
    if (opt.tangents && opt.format != Format::kF32)
      throw std::invalid_argument(std::string("ServiceOptions: the ") + cs::skin::format_name(opt.format) + " vertex format has no tangents");
    for (auto& rt : rts) devs.push_back(std::make_unique<Device>(*rt));
    weight.assign(rts.size(), 1.0 / double(rts.size()));
    measured.assign(rts.size(), 0.0);
    share.assign(rts.size(), 0);
  }

  ServiceOptions opt;
  std::vector<std::unique_ptr<cs::cl::Runtime>> rts;
  std::vector<std::unique_ptr<Device>> devs;  // per runtime
  cs::engine::ThreadPool pool;
  std::vector<Character> chars;
  std::vector<Instance> inst;
  std::vector<Arena> arenas;  // every device's
  bool repacked{false};  // an instance was removed since the last skin()
  double t{0};
  glm::dvec3 camera{0.0};
  bool planned{false};
  int frame{-1};  // frames skinned since the last plan - 1; buffer set = frame & 1
  std::vector<BatchOutput> outputs;
  // The last frame's kernel per batch that ran one (ServiceAccess::batch_kernels): its index in
  // `outputs` and the entry point (the variant table's static name; nothing allocated per frame).
  struct Ran {
    std::size_t output;
    const char* kernel;
    cs::skin::ScalePath path;
    bool small;
  };
  std::vector<Ran> ran;
  std::vector<cs::engine::Launch> launches;  // the last frame's, each with its arena's device
  std::vector<int> launch_dev;
  FrameStats stats;
  Clock::time_point started;
  int retries{0};
  int rebalances{0};
  std::uint64_t used{0};  // bytes of the planned buffers (memory_used)
  std::size_t fail_alloc_above{0};
  std::vector<double> weight, measured;  // per device: share of the instances, vertices/s
  std::vector<std::size_t> share;        // per device: instances in the current plan

  std::uint32_t stream_floats() const { return cs::skin::stream_floats(opt.format, opt.tangents); }
  int set() const { return frame & 1; }
  int out_set(int f) const { return opt.keep_previous ? (f & 1) : 0; }
  ::cl::CommandQueue& queue(int dev) { return rts[std::size_t(dev)]->queue(); }
  cs::cl::Runtime& rt(int dev) { return *rts[std::size_t(dev)]; }

  // Frame buffers in driver-allocated host-visible memory; outputs through Runtime::output_buffer
  // (huge pages where the device shares host memory).
  ::cl::Buffer buffer(int dev, std::size_t bytes, cl_mem_flags flags, bool output = false) {
    if (fail_alloc_above && bytes > fail_alloc_above) throw ::cl::Error(CL_MEM_OBJECT_ALLOCATION_FAILURE, "clCreateBuffer (injected)");
    if (output) return rts[std::size_t(dev)]->output_buffer(bytes, flags);
    return ::cl::Buffer(rts[std::size_t(dev)]->context(), flags | CL_MEM_ALLOC_HOST_PTR, bytes);
  }

  template <class F> void each_batch(F f) {
    for (auto& c : chars)
      for (auto& m : c.meshes)
        for (auto& b : m.batches) f(c, m, b);
  }

  void unmap_all() {
    for (auto& a : arenas) a.unmap_all(rt(a.dev));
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

  using Need = cs::engine::Need;
  cs::engine::MemoryLimit memory_limit() const {
    cs::engine::MemoryLimit l{opt.memory_cap, opt.memory_share, {}};
    for (const auto& r : rts) l.devices.push_back(&r->info());
    return l;
  }
  std::uint64_t limit() const { return memory_limit().total(); }
  void check_limit(const std::vector<Need>& need) const {
    std::size_t instances = 0;
    for (const auto& c : chars) instances += c.instances.size();
    memory_limit().check(need, instances, chars.size());
  }
  // A planned batch's buffers: its share of two frame buffers (palettes, rows and a chunk-table
  // entry), host staging where they are not mapped, and its output sets (caller memory is the
  // caller's: not counted).
  Need batch_need(const cs::sched::Batch& p, std::size_t d, bool caller) const {
    Need n;
    n.palettes = 2 * (std::uint64_t(p.palette_bytes) + std::uint64_t(p.stride) * sizeof(std::uint32_t) + sizeof(cs_chunk));
    if (!rts[d]->info().host_unified_memory) n.palettes *= 2;
    if (!caller) n.outputs = std::uint64_t(opt.keep_previous ? 2 : 1) * p.output_bytes;
    return n;
  }
  // What one instance of c takes at all its LODs on device d (batches round their palettes up to
  // whole tiles of 16 lanes: a batch holds at most 15 lanes more).
  Need instance_need(const Character& c, std::size_t d) const {
    const std::uint64_t pal = std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) * sizeof(float);
    Need n;
    for (const auto& m : c.meshes) {
      n.palettes += 2 * (pal + sizeof(std::uint32_t)) * (rts[d]->info().host_unified_memory ? 1 : 2);
      if (!m.user_out) n.outputs += std::uint64_t(opt.keep_previous ? 2 : 1) * cs::skin::instance_stride(m.vertex_count(), stream_floats()) * sizeof(float);
    }
    return n;
  }

  // One planned batch: device, character, LOD and its range.
  struct Planned {
    std::size_t d, k, l;
    cs::sched::Batch p;
  };
  // The batches of every device, character and LOD, for batches of at most `max_batch` instances;
  // each mesh gets a share of a device's budget by what its buffers need.
  std::vector<Planned> batches_for(std::uint32_t max_batch) {
    std::vector<std::vector<std::uint64_t>> weight_of(chars.size());
    std::uint64_t weight_total = 0;
    for (std::size_t k = 0; k < chars.size(); ++k)
      for (const auto& m : chars[k].meshes) {
        const auto& c = chars[k];
        weight_of[k].push_back(std::uint64_t(c.instances.size()) *
                               (std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) +
                                std::uint64_t(m.vertex_count()) * stream_floats()) * 4);
        weight_total += weight_of[k].back();
      }
    const auto mem = memory_limit();
    std::vector<Planned> out;
    std::fill(share.begin(), share.end(), 0);
    for (std::size_t d = 0; d < rts.size(); ++d) {
      const std::uint64_t cap = opt.memory_cap ? opt.memory_cap : mem.share_of(d);
      for (std::size_t k = 0; k < chars.size(); ++k) {
        auto& c = chars[k];
        const auto parts = split(std::uint32_t(c.instances.size()));
        const std::uint32_t begin = std::accumulate(parts.begin(), parts.begin() + std::ptrdiff_t(d), 0u);
        if (parts[d] == 0) continue;
        for (std::size_t l = 0; l < c.meshes.size(); ++l) {
          cs::sched::PlanInput in;
          in.instances = parts[d];
          in.vertex_count = c.meshes[l].vertex_count();
          in.palette_floats_per_lane = cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()));
          in.stream_floats = stream_floats();
          in.vertex_major = opt.layout == Layout::kVertexMajor;
          in.max_alloc_bytes = rts[d]->info().max_alloc_bytes;
          in.budget_bytes = weight_total ? std::uint64_t(double(cap) * double(weight_of[k][l]) / double(weight_total)) : cap;
          in.buffers = 2;
          in.max_batch = max_batch;
          in.split_rest = !opt.tangents;  // the rest for the small-batch kernel (it has no tangents)
          for (auto p : cs::sched::plan_batches(in)) {
            p.first += begin;
            out.push_back({d, k, l, p});
          }
        }
        share[d] += parts[d];
      }
    }
    return out;
  }

  // Gives each planned batch its arena and place there: a device's batches share one arena while it
  // stays within the device's largest allocation (`separate`: one arena each, after an allocation
  // failure); caller memory is an arena of its own per batch.
  void place_batches(const std::vector<Planned>& planned, bool separate) {
    std::vector<std::ptrdiff_t> open(rts.size(), -1);
    std::vector<std::uint64_t> body;  // per arena: words of rows and palettes
    for (const auto& [d, k, l, p] : planned) {
      auto& m = chars[k].meshes[l];
      const auto& info = rts[d]->info();
      const std::uint64_t align = std::max<std::uint64_t>(64, info.base_align_bytes);
      const std::uint64_t words = p.stride + (p.palette_bytes / sizeof(float) + 15) / 16 * 16;
      std::ptrdiff_t a = open[d];
      const bool fits = a >= 0 && (arenas[std::size_t(a)].out_bytes + align + p.output_bytes <= info.max_alloc_bytes) &&
                        (body[std::size_t(a)] + words + 16 * (arenas[std::size_t(a)].chunk_capacity + 1)) * sizeof(float) <= info.max_alloc_bytes;
      if (m.user_out || separate || !fits) {
        arenas.emplace_back();
        body.push_back(0);
        a = std::ptrdiff_t(arenas.size()) - 1;
        arenas.back().dev = int(d);
        arenas.back().caller_memory = m.user_out != nullptr;
        if (!m.user_out) open[d] = a;
      }
      Arena& ar = arenas[std::size_t(a)];
      Batch b;
      b.plan = p;
      b.dev = int(d);
      b.arena = std::size_t(a);
      b.at.out_bytes = (ar.out_bytes + align - 1) / align * align;
      ar.out_bytes = b.at.out_bytes + p.output_bytes;
      b.at.rows = std::uint32_t(body[b.arena]);  // the chunk table's size is added below
      b.at.palette = body[b.arena] + p.stride;
      body[b.arena] += words;
      ++ar.chunk_capacity;
      m.batches.push_back(std::move(b));
    }
    for (auto& ar : arenas) ar.frame_words = (std::uint64_t(ar.chunk_capacity) * cs::engine::kChunkWords + 15) / 16 * 16;
    each_batch([&](Character&, Mesh&, Batch& b) {
      b.at.rows += std::uint32_t(arenas[b.arena].frame_words);
      b.at.palette += arenas[b.arena].frame_words;
    });
    for (std::size_t a = 0; a < arenas.size(); ++a) arenas[a].frame_words += body[a];
  }

  // Allocates the arenas' buffers and each batch's view of its output.
  void allocate() {
    for (auto& ar : arenas) {
      const int d = ar.dev;
      ar.mapped_frame = rt(d).info().host_unified_memory;
      for (int s = 0; s < 2; ++s) {
        ar.frame[s] = buffer(d, ar.frame_words * sizeof(float), CL_MEM_READ_ONLY);
        if (!ar.mapped_frame) ar.staging[s].assign(ar.frame_words, 0.f);
      }
      if (!ar.caller_memory)
        for (int s = 0; s < (opt.keep_previous ? 2 : 1); ++s) ar.out[s] = buffer(d, ar.out_bytes, CL_MEM_READ_WRITE, true);
    }
    each_batch([&](Character&, Mesh& m, Batch& b) {
      Arena& ar = arenas[b.arena];
      if (ar.caller_memory) {
        float* at = m.user_out + std::size_t(b.plan.first) * cs::skin::instance_stride(m.vertex_count(), stream_floats());
        ar.out[0] = ::cl::Buffer(rt(b.dev).context(), CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, b.plan.output_bytes, at);
      }
      for (int s = 0; s < 2; ++s) {
        if (!ar.out[s]()) continue;
        if (b.at.out_bytes == 0 && b.plan.output_bytes == ar.out_bytes) {
          b.out[s] = ar.out[s];
          continue;
        }
        const cl_buffer_region region{std::size_t(b.at.out_bytes), std::size_t(b.plan.output_bytes)};
        b.out[s] = ar.out[s].createSubBuffer(CL_MEM_READ_WRITE, CL_BUFFER_CREATE_TYPE_REGION, &region);
      }
    });
  }

  // Plans every character's batches for its method (the palette sizes depend on it), at every LOD: a
  // row for each instance in each LOD's buffers, so that an instance keeps its rows while it is
  // invisible or at another LOD. All of them must fit the memory limit (check_limit). An allocation
  // the device refuses halves the batches (one arena each) until 16 instances.
  void plan() {
    unmap_all();
    for (auto& r : rts) r->queue().finish();
    std::vector<Need> need(rts.size());  // per device, estimated from the instances before planning
    for (std::size_t d = 0; d < rts.size(); ++d)
      for (const auto& c : chars) {
        const std::uint32_t n = split(std::uint32_t(c.instances.size()))[d];
        Need per = instance_need(c, d);
        need[d].outputs += n * per.outputs;
        need[d].palettes += n * per.palettes;
        for (const auto& m : c.meshes) need[d].rest += m.rest_bytes;
      }
    check_limit(need);
    std::uint32_t max_batch = opt.max_batch;
    bool separate = false;
    for (;;) {
      try {
        arenas.clear();
        for (auto& c : chars)
          for (auto& m : c.meshes) m.batches.clear();
        const auto planned_batches = batches_for(max_batch);
        std::vector<Need> exact(rts.size());
        for (std::size_t d = 0; d < rts.size(); ++d) exact[d].rest = need[d].rest;
        for (const auto& pb : planned_batches) exact[pb.d].add(batch_need(pb.p, pb.d, chars[pb.k].meshes[pb.l].user_out != nullptr));
        check_limit(exact);
        used = 0;
        for (const auto& n : exact) used += n.total();
        place_batches(planned_batches, separate);
        allocate();
        break;
      } catch (const ::cl::Error& e) {
        if (!is_allocation_failure(e.err())) rts[0]->fail(e, "allocating batch buffers");
        std::uint32_t largest = 0;
        each_batch([&](Character&, Mesh&, Batch& b) { largest = std::max(largest, b.plan.count); });
        const std::uint32_t current = max_batch ? max_batch : std::max<std::uint32_t>(largest, CS_LANES * 2);
        if (separate && current <= CS_LANES) {
          used = 0;
          arenas.clear();
          throw std::runtime_error("allocating batch buffers failed even for " + std::to_string(CS_LANES) + " instances: " +
                                   cs::cl::error_name(e.err()) + "; the crowd's buffers total " + cs::io::format_bytes(std::accumulate(need.begin(), need.end(), std::uint64_t(0), [](std::uint64_t a, const Need& n) { return a + n.total(); })) +
                                   " and the limit is " + cs::io::format_bytes(this->limit()) +
                                   ", more than the device could allocate: lower ServiceOptions::memory_cap (--memory-cap) to what the device has");
        }
        if (separate) max_batch = std::max<std::uint32_t>(CS_LANES, current / 2 / CS_LANES * CS_LANES);
        separate = true;  // first the arenas apart, then smaller batches
        ++retries;
      }
    }
    planned = true;
    for (auto& c : chars) c.planned_method = c.method;
    for (auto& i : inst) i.written[0] = i.written[1] = -1;  // new buffers: every row is empty
    frame = -1;
  }


  // Character `id`, or std::invalid_argument naming the call and the characters there are.
  Character& character(int id, const char* call) {
    if (id < 0 || std::size_t(id) >= chars.size())
      throw std::invalid_argument(std::string(call) + ": character " + std::to_string(id) + " is not registered (" +
                                  std::to_string(chars.size()) + " characters)");
    return chars[std::size_t(id)];
  }
  Mesh& mesh(int character_id, int lod, const char* call) {
    auto& c = character(character_id, call);
    if (lod < 0 || std::size_t(lod) >= c.meshes.size())
      throw std::invalid_argument(std::string(call) + ": character " + std::to_string(character_id) + " has no LOD " + std::to_string(lod) +
                                  " (it has " + std::to_string(c.meshes.size()) + ")");
    return c.meshes[std::size_t(lod)];
  }

  // The instance `id`, or std::out_of_range unless it was added and not removed.
  Instance& live(int id, const char* call) {
    if (id < 0 || std::size_t(id) >= inst.size())
      throw std::out_of_range(std::string(call) + ": instance " + std::to_string(id) + " does not exist");
    if (inst[std::size_t(id)].character < 0) throw std::out_of_range(std::string(call) + ": instance " + std::to_string(id) + " was removed");
    return inst[std::size_t(id)];
  }

  // A clip index of character c, checked; -1 (the rest pose) allowed; clip 0 of a model without
  // animation is its rest pose (the default of InstanceDesc).
  static int clip_of(const cs::asset::Character& c, int clip, const char* call) {
    if (clip < -1 || (clip >= int(c.clips.size()) && !(c.clips.empty() && clip == 0)))
      throw std::invalid_argument(std::string(call) + ": clip " + std::to_string(clip) + " does not exist (the character has " +
                                  std::to_string(c.clips.size()) + " clips; -1 is the rest pose)");
    return c.clips.empty() ? -1 : clip;
  }

  // Checks an instance's description against its character; its pose description. Throws
  // std::invalid_argument for an unknown character or clip, proportions of another joint count, a
  // time offset or speed that is not finite, or layers whose weights are not >= 0 with a positive sum
  // or whose joint weights are not one per joint in [0, 1].
  cs::anim::InstanceSpec spec_of(const InstanceDesc& d, const char* call) {
    const auto& c = character(d.character, call).data;
    const std::string at = std::string(call) + ": ";
    if (!d.proportions.empty() && d.proportions.size() != c.joints.size())
      throw std::invalid_argument(at + std::to_string(d.proportions.size()) + " proportion scales for " + std::to_string(c.joints.size()) +
                                  " joints");
    if (!std::isfinite(d.time_offset) || !std::isfinite(d.speed)) throw std::invalid_argument(at + "time offset and speed must be finite");
    for (double x : d.root.m)
      if (!std::isfinite(x)) throw std::invalid_argument(at + "the root transform is not finite");
    for (const auto& m : d.proportions)
      for (double x : m.m)
        if (!std::isfinite(x)) throw std::invalid_argument(at + "a proportion scale is not finite");
    cs::anim::InstanceSpec s;
    s.clip = clip_of(c, d.clip, call);
    s.time_offset = d.time_offset;
    s.speed = d.speed;
    s.wrap = d.loop ? cs::asset::Wrap::kLoop : cs::asset::Wrap::kClamp;
    for (const auto& m : d.proportions) s.proportion.push_back(to_glm(m));
    s.root = to_glm(d.root);
    double sum = 0;
    for (std::size_t k = 0; k < d.layers.size(); ++k) {
      const ClipLayer& l = d.layers[k];
      const std::string layer = at + "layer " + std::to_string(k) + ": ";
      if (!(l.weight >= 0) || !std::isfinite(l.weight))
        throw std::invalid_argument(layer + "weight " + std::to_string(l.weight) + " (weights must be finite and >= 0)");
      if (!std::isfinite(l.time_offset) || !std::isfinite(l.speed)) throw std::invalid_argument(layer + "time offset and speed must be finite");
      if (!l.joint_weights.empty() && l.joint_weights.size() != c.joints.size())
        throw std::invalid_argument(layer + std::to_string(l.joint_weights.size()) + " joint weights for " + std::to_string(c.joints.size()) +
                                    " joints");
      cs::anim::ClipLayer o;
      o.clip = clip_of(c, l.clip, call);
      o.weight = l.weight;
      o.time_offset = l.time_offset;
      o.speed = l.speed;
      o.wrap = l.loop ? cs::asset::Wrap::kLoop : cs::asset::Wrap::kClamp;
      for (std::size_t j = 0; j < l.joint_weights.size(); ++j) {
        const float w = l.joint_weights[j];
        if (!(w >= 0.f && w <= 1.f))
          throw std::invalid_argument(layer + "joint weight " + std::to_string(w) + " of joint '" + cs::asset::joint_name(c, j) +
                                      "' is not in [0, 1]");
        o.joint_weights.push_back(double(w));
      }
      sum += l.weight;
      s.layers.push_back(std::move(o));
    }
    if (!d.layers.empty() && !(sum > 0))
      throw std::invalid_argument(at + "the layers' weights sum to " + std::to_string(sum) + " (they must sum to more than 0)");
    return s;
  }

  // What a fading instance plays at time t: the layers it faded from, weighted by 1 - a, and the
  // layer it fades to, weighted by a = (t - start) / duration.
  InstanceDesc fading(const Instance& i, double now) const {
    InstanceDesc d = i.desc;
    const double a = std::clamp((now - i.fade.start) / i.fade.duration, 0.0, 1.0);
    d.layers = i.fade.from;
    for (auto& l : d.layers) l.weight *= 1 - a;
    d.layers.push_back(i.fade.to);
    d.layers.back().weight *= a;
    if (a <= 0) d.layers.pop_back();  // the sum stays positive at both ends
    if (a >= 1) d.layers.erase(d.layers.begin(), d.layers.end() - 1);
    return d;
  }

  // The LOD instance i takes this frame: its pin, or the camera distance of its root.
  int lod_of(const Character& c, const Instance& i) const {
    if (i.lod_pin >= 0) return i.lod_pin;
    if (c.meshes.size() < 2) return 0;
    const glm::dvec3 at(i.desc.root.m[12], i.desc.root.m[13], i.desc.root.m[14]);
    const double dist = glm::length(at - camera);
    int l = 0;
    while (std::size_t(l) < c.lod_distances.size() && dist >= c.lod_distances[std::size_t(l)]) ++l;
    return l;
  }

  // The batch of `mesh` that holds instance slot k, and its row there.
  Batch& batch_of(Mesh& m, std::uint32_t k, std::uint32_t* row) {
    for (auto& b : m.batches)
      if (k >= b.plan.first && k < b.plan.first + b.plan.count) {
        *row = k - b.plan.first;
        return b;
      }
    throw std::logic_error("instance slot " + std::to_string(k) + " is in no batch");
  }

  // Instance `id`'s output of the frame written into set `s` (-1: its latest); nullptr for none.
  const float* output(int id, bool previous) {
    Instance& i = live(id, previous ? "previous_vertices" : "vertices");
    if (frame < 0 || repacked)
      throw std::logic_error(repacked ? "instances were removed since the last frame: call skin() before reading results"
                                      : "no frame has been skinned yet");
    if (i.last_lod < 0) throw std::logic_error("instance " + std::to_string(id) + " has not been skinned yet (it has been invisible)");
    if (opt.layout != Layout::kInstanceMajor) throw std::logic_error("vertices() needs the instance-major layout");
    const int latest = i.written[1] > i.written[0] ? 1 : 0;
    int s = latest;
    if (previous) {
      s = 1 - latest;
      if (i.written[s] < 0 || i.written[s] != i.written[latest] - 1) return nullptr;
    }
    auto& m = chars[std::size_t(i.character)].meshes[std::size_t(i.last_lod)];
    std::uint32_t row = 0;
    Batch& b = batch_of(m, i.slot, &row);
    if (b.done[s]()) b.done[s].wait();
    const float* base = arenas[b.arena].read(rt(b.dev), s) + b.at.out_bytes / sizeof(float);
    return base + std::size_t(row) * cs::skin::instance_stride(m.vertex_count(), stream_floats());
  }

  // Copies an engine pose of `floats` per joint into the instance, each joint's values checked and
  // put into the FedPose by fill(pose, values, joint), joint() naming it for a message.
  template <class Fill> void feed(int id, const float* data, std::size_t count, std::size_t stride_bytes, std::size_t floats,
                                  const char* call, Fill fill) {
    Instance& i = live(id, call);
    const auto& c = chars[std::size_t(i.character)].data;
    const std::string at = std::string(call) + ": instance " + std::to_string(id) + ": ";
    if (!data) throw std::invalid_argument(at + "no data");
    if (count < c.joints.size())
      throw std::invalid_argument(at + "the span holds " + std::to_string(count) + " joints, the character has " + std::to_string(c.joints.size()));
    const std::size_t stride = stride_bytes ? stride_bytes : floats * sizeof(float);
    if (stride < floats * sizeof(float) || stride % alignof(float) != 0)
      throw std::invalid_argument(at + "stride " + std::to_string(stride_bytes) + " bytes is shorter than an element (" +
                                  std::to_string(floats * sizeof(float)) + " bytes) or not a multiple of 4");
    auto pose = std::make_shared<cs::anim::FedPose>();
    pose->model.reserve(floats == 16 ? c.joints.size() : 0);
    pose->locals.reserve(floats == 16 ? 0 : c.joints.size());
    const char* base = reinterpret_cast<const char*>(data);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      // The joint, for a message (built only then: this runs per joint per instance per frame).
      auto joint = [&] { return at + "joint " + std::to_string(j) + " ('" + cs::asset::joint_name(c, j) + "')"; };
      float e[16];
      std::memcpy(e, base + j * stride, floats * sizeof(float));
      for (std::size_t k = 0; k < floats; ++k)
        if (!std::isfinite(e[k])) throw std::invalid_argument(joint() + " has a non-finite value");
      fill(*pose, e, joint);
    }
    i.fed = pose;
    i.spec.fed = pose;
  }

  // The frame's start: the output set it writes unmapped, the per-frame records cleared, and each
  // instance's description (fades) and LOD this frame.
  void begin_frame() {
    repacked = false;
    started = Clock::now();
    ++frame;
    for (auto& a : arenas) a.release_output(rt(a.dev), out_set(frame));
    outputs.clear();
    ran.clear();
    stats = FrameStats{};
    for (auto& c : chars)
      for (int id : c.instances) {
        auto& i = inst[std::size_t(id)];
        if (i.fade.active) advance_fade(i);
        i.lod = lod_of(c, i);
      }
  }
  // A fading instance's pose description at the service time; the target alone once the fade ends.
  void advance_fade(Instance& i) {
    i.spec = spec_of(fading(i, t), "cross_fade");
    i.spec.fed = i.fed;
    if (t < i.fade.start + i.fade.duration) return;
    i.desc.clip = i.fade.to.clip;
    i.desc.time_offset = i.fade.to.time_offset;
    i.desc.speed = i.fade.to.speed;
    i.desc.loop = i.fade.to.loop;
    i.desc.layers.clear();
    if (i.fade.to.weight != 1 || !i.fade.to.joint_weights.empty()) i.desc.layers.push_back(i.fade.to);
    i.spec = spec_of(i.desc, "cross_fade");
    i.spec.fed = i.fed;
    i.fade.active = false;
  }

  // This frame's work: per batch with lanes to skin, its palettes' job (into its arena's frame
  // buffer, whose rows it writes now) and where its results go; every batch's output entry.
  struct FrameWork {
    std::vector<cs::engine::PaletteBatch> palettes;
    std::vector<Batch*> batches;
    std::vector<const Mesh*> meshes;
    std::vector<int> lods;
    std::vector<std::vector<std::uint32_t>> slots;  // each lane's instance slot
    std::vector<std::size_t> output;                // the batch's entry in `outputs`
  };
  // The batch's lanes this frame: its visible instances at this LOD, and on a plan's first frame
  // (restore) the invisible ones whose rows held this LOD, at the time they were last skinned.
  void lanes_of(const Character& c, const Batch& b, int lod, bool restore, std::vector<std::uint32_t>& slots, std::vector<double>& when) const {
    for (std::uint32_t k = b.plan.first; k < b.plan.first + b.plan.count; ++k) {
      const auto& i = inst[std::size_t(c.instances[k])];
      if (i.visible && i.lod == lod) {
        slots.push_back(k);
        when.push_back(t);
      } else if (restore && !i.visible && i.last_lod == lod) {
        slots.push_back(k);
        when.push_back(i.last_time);
      }
    }
  }
  void add_work(FrameWork& w, Character& c, Mesh& m, Batch& b, int lod, std::vector<std::uint32_t> slots, std::vector<double> when) {
    float* host = arenas[b.arena].begin_write(rt(b.dev), set());
    std::vector<std::uint32_t> rows(slots.size());
    for (std::size_t k = 0; k < slots.size(); ++k) rows[k] = slots[k] - b.plan.first;
    std::memcpy(host + b.at.rows, rows.data(), rows.size() * sizeof(std::uint32_t));
    cs::engine::PaletteBatch p;
    p.character = &c.data;
    p.bind = &c.bind;
    p.reach = &c.reach;
    p.method = c.method;
    for (std::uint32_t k : slots) {
      p.specs.push_back(&inst[std::size_t(c.instances[k])].spec);
      p.ids.push_back(c.instances[k]);
    }
    p.when = std::move(when);
    p.path = b.path;
    p.palette = host + b.at.palette;
    // Vertex-major output keeps every lane (set_visible refuses invisibility there); instance-major
    // output skins the active lanes only, writing their rows.
    p.stride = opt.layout == Layout::kVertexMajor ? b.plan.stride : cs::skin::palette_stride(std::uint32_t(slots.size()));
    w.palettes.push_back(std::move(p));
    w.batches.push_back(&b);
    w.meshes.push_back(&m);
    w.lods.push_back(lod);
    w.slots.push_back(std::move(slots));
  }
  FrameWork collect(bool restore) {
    FrameWork w;
    const int os = out_set(frame);
    for (std::size_t ci = 0; ci < chars.size(); ++ci) {
      auto& c = chars[ci];
      for (std::size_t lod = 0; lod < c.meshes.size(); ++lod)
        for (auto& b : c.meshes[lod].batches) {
          std::vector<std::uint32_t> slots;
          std::vector<double> when;
          lanes_of(c, b, int(lod), restore, slots, when);
          BatchOutput o;
          o.character = int(ci);
          o.lod = int(lod);
          o.buffer = b.out[os]();
          // Vertex-major lanes hold the active instances in order (no row list): with instances at
          // another LOD they are not the range's rows, so the batch names them as the lanes hold them.
          if (opt.layout == Layout::kVertexMajor)
            for (std::uint32_t k : slots) o.instances.push_back(c.instances[k]);
          else
            o.instances.assign(c.instances.begin() + b.plan.first, c.instances.begin() + b.plan.first + b.plan.count);
          if (!slots.empty()) {
            w.output.push_back(outputs.size());
            add_work(w, c, c.meshes[lod], b, int(lod), std::move(slots), std::move(when));
          }
          outputs.push_back(std::move(o));
        }
    }
    return w;
  }

  // The frame's launches: each arena's batches as one work list, one launch per kernel variant.
  std::vector<::cl::Event> dispatch(const FrameWork& w) {
    std::vector<std::vector<cs::engine::DispatchChunk>> per(arenas.size());
    for (std::size_t k = 0; k < w.palettes.size(); ++k) {
      const auto& p = w.palettes[k];
      const Batch& b = *w.batches[k];
      const Mesh& m = *w.meshes[k];
      Device& dev = *devs[std::size_t(b.dev)];
      if (!dev.lanes) dev.lanes = cs::skin::kernel_lanes();
      cs::engine::DispatchChunk c;
      c.variant = {p.method, p.path, opt.layout, opt.format, opt.tangents, m.slots, dev.lanes, p.small};
      c.spec.vertex_count = m.vertices;
      c.spec.rest_base = dev.rest.base(m.rest[std::size_t(b.dev)]);
      c.spec.instances = p.lanes();
      c.spec.stride = p.stride;
      c.spec.joints = cs::skin::palette_entries(p.method, p.path, std::uint32_t(p.character->joints.size()));
      c.spec.instance_stride = std::uint32_t(cs::skin::instance_stride(m.vertices, stream_floats()));
      c.spec.rows_base = b.at.rows;
      c.spec.palette_base = b.at.palette;
      c.spec.out_base = b.at.out_bytes / sizeof(float);
      c.batch = k;
      per[b.arena].push_back(c);
    }
    launches.clear();
    launch_dev.clear();
    std::vector<::cl::Event> done(w.palettes.size());
    for (std::size_t a = 0; a < arenas.size(); ++a) {
      if (per[a].empty()) continue;
      const int d = arenas[a].dev;
      cs::engine::DispatchJob job{&rt(d), &devs[std::size_t(d)]->kernels, &devs[std::size_t(d)]->rest, &arenas[a], set(), out_set(frame), &per[a]};
      for (auto& l : job.run()) {
        for (std::size_t k : l.batches) done[k] = l.done;
        launches.push_back(std::move(l));
        launch_dev.push_back(d);
      }
    }
    stats.launches = launches.size();
    return done;
  }

  // What a batch's launch leaves: its output's event, its instances' rows and the path it needs.
  void record(FrameWork& w, std::size_t k, const ::cl::Event& done) {
    const int os = out_set(frame);
    auto& p = w.palettes[k];
    Batch& b = *w.batches[k];
    BatchOutput& o = outputs[w.output[k]];
    b.done[os] = done;
    o.done = done();
    for (std::size_t m = 0; m < p.ids.size(); ++m) {
      auto& i = inst[std::size_t(p.ids[m])];
      o.skinned.push_back(p.ids[m]);
      i.written[os] = frame;
      i.last_lod = w.lods[k];
      i.last_time = p.when[m];
    }
    ran.push_back({w.output[k], p.small ? cs::skin::small_kernel_entry(p.method, p.path)->name : cs::skin::kernel_name(p.method, p.path), p.path, p.small});
    b.ran_frame = frame;
    b.ran_count = p.lanes();
    b.path = p.needed;
    b.decided = std::move(p.decided);
    ++stats.batches;
  }

  // Several devices: after a frame, move the split towards the measured throughputs (a few times).
  void rebalance() {
    if (rts.size() < 2 || rebalances >= 3) return;
    double total = 0;
    bool all = true;
    for (double m : measured) {
      total += m;
      all &= m > 0;
    }
    if (!all || !(total > 0)) return;
    double change = 0;
    std::vector<double> w(rts.size());
    for (std::size_t d = 0; d < w.size(); ++d) {
      w[d] = measured[d] / total;
      change = std::max(change, std::abs(w[d] - weight[d]));
    }
    if (change > 0.05) {
      weight = w;
      planned = false;  // the next skin() replans with the new split
      ++rebalances;
    }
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

int Service::add_character(const std::vector<std::string>& lods) {
  if (lods.empty()) throw std::invalid_argument("add_character: the list of LODs is empty");
  if (lods.size() == 1) return add_character(lods[0]);
  std::vector<cs::asset::Character> meshes;
  meshes.push_back(cs::asset::load_model(lods[0]));
  for (std::size_t k = 1; k < lods.size(); ++k) meshes.push_back(cs::asset::with_mesh_of(meshes[0], cs::asset::load_model(lods[k])));
  return ServiceAccess::add_character(*this, std::move(meshes));
}

const cs::cl::DeviceInfo& ServiceAccess::device(const Service& s) { return s.impl_->rts[0]->info(); }
std::vector<ServiceAccess::BatchKernel> ServiceAccess::batch_kernels(const Service& s) {
  std::vector<BatchKernel> out;
  for (const auto& r : s.impl_->ran) {
    const BatchOutput& o = s.impl_->outputs.at(r.output);
    out.push_back({o.character, o.lod, o.skinned, r.kernel, r.path, r.small});
  }
  return out;
}

void ServiceAccess::read_output(Service& s, const BatchOutput& b, float* out, std::size_t floats) {
  int dev = -1;  // the device whose batch it is
  s.impl_->each_batch([&](Service::Impl::Character&, Service::Impl::Mesh&, Service::Impl::Batch& x) {
    for (const auto& o : x.out)
      if (o() && o() == b.buffer) dev = x.dev;
  });
  if (dev < 0) throw std::invalid_argument("read_output: the buffer is no batch's output of this Service");
  try {
    if (b.done) clWaitForEvents(1, &b.done);
    const cl_int err = clEnqueueReadBuffer(s.impl_->queue(dev)(), b.buffer, CL_TRUE, 0, floats * sizeof(float), out, 0, nullptr, nullptr);
    if (err != CL_SUCCESS) throw ::cl::Error(err, "clEnqueueReadBuffer");
  } catch (const ::cl::Error& e) {
    s.impl_->rts[0]->fail(e, "reading a batch's output");
  }
}

int ServiceAccess::add_character(Service& s, cs::asset::Character c) { return add_character(s, cs::asset::split_lods(c)); }

int ServiceAccess::add_character(Service& s, std::vector<cs::asset::Character> lods) {
  auto& impl_ = s.impl_;
  if (lods.empty()) throw std::invalid_argument("add_character: the list of LODs is empty");
  Service::Impl::Character ch;
  for (const auto& c : lods) {
    if (impl_->opt.tangents && !c.has_tangents()) throw std::invalid_argument("tangents requested but the character has none");
    Service::Impl::Mesh m;
    const auto rest = cs::skin::pack_rest(c);
    m.vertices = rest.vertex_count;
    m.slots = rest.slots;
    for (auto& d : impl_->devs) m.rest.push_back(d->rest.add(rest));
    m.rest_bytes = impl_->devs[0]->rest.device_bytes(m.rest[0]);
    ch.meshes.push_back(std::move(m));
  }
  ch.bind = cs::anim::two_phase_bind(lods[0]);
  auto& radius = ch.reach.radius;
  auto& far_vertex = ch.reach.far_vertex;
  radius.assign(lods[0].joints.size(), -1.0);
  far_vertex.assign(lods[0].joints.size(), 0);
  for (const auto& c : lods) {
    const auto& mesh = c.mesh;
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      const double r = glm::length(glm::dvec3(mesh.positions[v]));
      for (std::size_t k = 0; k < mesh.influence_count[v]; ++k) {
        const std::size_t j = mesh.joints[v][k];
        if (mesh.weights[v][k] > 0 && j < radius.size() && (r > radius[j] || !std::isfinite(r))) {
          if (&c == &lods[0] || radius[j] < 0) far_vertex[j] = std::uint32_t(v);
          radius[j] = r;
        }
      }
    }
  }
  ch.data = std::move(lods[0]);
  ch.lod_distances.assign(ch.meshes.size() - 1, std::numeric_limits<double>::infinity());
  impl_->chars.push_back(std::move(ch));
  impl_->planned = false;
  return int(impl_->chars.size()) - 1;
}

std::uint32_t Service::lod_count(int character) const { return std::uint32_t(impl_->character(character, "lod_count").meshes.size()); }

void Service::set_lod_distances(int character, const std::vector<double>& distances) {
  auto& c = impl_->character(character, "set_lod_distances");
  if (distances.size() + 1 != c.meshes.size())
    throw std::invalid_argument("set_lod_distances: character " + std::to_string(character) + " has " + std::to_string(c.meshes.size()) +
                                " LODs, so " + std::to_string(c.meshes.size() - 1) + " distances, not " + std::to_string(distances.size()));
  for (std::size_t k = 0; k < distances.size(); ++k)
    if (!(distances[k] >= 0) || (k > 0 && !(distances[k] > distances[k - 1])))
      throw std::invalid_argument("set_lod_distances: the distances must be >= 0 and ascending (distance " + std::to_string(k) + " is " +
                                  std::to_string(distances[k]) + ")");
  c.lod_distances = distances;
}

void Service::set_camera(double x, double y, double z) {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) throw std::invalid_argument("set_camera: the position must be finite");
  impl_->camera = glm::dvec3(x, y, z);
}

void Service::set_lod(int id, int lod) {
  auto& i = impl_->live(id, "set_lod");
  if (lod != -1) impl_->mesh(i.character, lod, "set_lod");
  i.lod_pin = lod;
}

int Service::lod(int id) const {
  const auto& i = impl_->live(id, "lod");
  return i.last_lod < 0 ? impl_->lod_of(impl_->chars[std::size_t(i.character)], i) : i.last_lod;
}

int Service::add_instance(const InstanceDesc& d) {
  Impl::Instance i;
  i.spec = impl_->spec_of(d, "instance");
  auto& ch = impl_->chars[std::size_t(d.character)];
  for (const auto& m : ch.meshes)
    if (m.user_out)
      throw std::invalid_argument("instance: character " + std::to_string(d.character) + " writes into caller memory sized for its instances; "
                                  "call set_output_memory again after adding instances");
  i.desc = d;
  i.character = d.character;
  i.slot = std::uint32_t(ch.instances.size());
  impl_->inst.push_back(std::move(i));
  ch.instances.push_back(int(impl_->inst.size()) - 1);
  impl_->planned = false;
  return int(impl_->inst.size()) - 1;
}

void Service::remove_instance(int id) {
  auto& i = impl_->live(id, "remove_instance");
  auto& ch = impl_->chars[std::size_t(i.character)];
  for (const auto& m : ch.meshes)
    if (m.user_out)
      throw std::invalid_argument("remove_instance: character " + std::to_string(i.character) +
                                  " writes into caller memory laid out by its instances; call set_output_memory(" +
                                  std::to_string(i.character) + ", nullptr, 0) first");
  ch.instances.erase(ch.instances.begin() + std::ptrdiff_t(i.slot));
  for (std::size_t n = i.slot; n < ch.instances.size(); ++n) impl_->inst[std::size_t(ch.instances[n])].slot = std::uint32_t(n);
  i.character = -1;  // removed: the id is never given again
  i.fed.reset();
  i.spec = {};
  impl_->planned = false;
  impl_->repacked = true;
}

void Service::set_instance(int id, const InstanceDesc& d) {
  auto& i = impl_->live(id, "set_instance");
  if (d.character != i.character)
    throw std::invalid_argument("set_instance: instance " + std::to_string(id) + " is of character " + std::to_string(i.character) + ", not " +
                                std::to_string(d.character) + " (remove it and add one of the other character)");
  i.spec = impl_->spec_of(d, "set_instance");
  i.spec.fed = i.fed;
  i.desc = d;
  i.fade.active = false;
}

void Service::set_root(int id, const Mat4& root) {
  auto& i = impl_->live(id, "set_root");
  for (double x : root.m)
    if (!std::isfinite(x)) throw std::invalid_argument("set_root: instance " + std::to_string(id) + ": the root transform is not finite");
  i.desc.root = root;
  i.spec.root = to_glm(root);
}

const InstanceDesc& Service::instance(int id) const { return impl_->live(id, "instance").desc; }

void Service::cross_fade(int id, int clip, double seconds) {
  ClipLayer to;
  to.clip = clip;
  to.time_offset = -impl_->t;  // starts now, at the clip's beginning
  cross_fade(id, to, seconds);
}

void Service::cross_fade(int id, const ClipLayer& to, double seconds) {
  auto& i = impl_->live(id, "cross_fade");
  if (!(seconds > 0) || !std::isfinite(seconds))
    throw std::invalid_argument("cross_fade: the fade must last more than 0 seconds, not " + std::to_string(seconds));
  Impl::Fade f;
  const InstanceDesc now = i.fade.active ? impl_->fading(i, impl_->t) : i.desc;
  f.from = now.layers;
  if (f.from.empty()) {
    ClipLayer l;
    l.clip = now.clip;
    l.time_offset = now.time_offset;
    l.speed = now.speed;
    l.loop = now.loop;
    f.from.push_back(l);
  }
  f.to = to;
  f.start = impl_->t;
  f.duration = seconds;
  f.active = true;
  InstanceDesc check = i.desc;
  check.layers = f.from;
  check.layers.push_back(to);
  impl_->spec_of(check, "cross_fade");  // the target layer is checked now
  i.fade = std::move(f);
}

void Service::set_pose_matrices(int id, const float* matrices, std::size_t count, std::size_t stride_bytes) {
  impl_->feed(id, matrices, count, stride_bytes, 16, "set_pose_matrices", [](cs::anim::FedPose& p, const float* e, const auto& at) {
    glm::dmat4 m;
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) m[c][r] = double(e[4 * c + r]);
    if (std::abs(m[0][3]) + std::abs(m[1][3]) + std::abs(m[2][3]) + std::abs(m[3][3] - 1.0) > 1e-5)
      throw std::invalid_argument(at() + ": the matrix's last row is not 0 0 0 1 (an affine transform)");
    p.model.push_back(m);
  });
}

void Service::set_pose_locals(int id, const float* trs, std::size_t count, std::size_t stride_bytes) {
  impl_->feed(id, trs, count, stride_bytes, 10, "set_pose_locals", [](cs::anim::FedPose& p, const float* e, const auto& at) {
    cs::asset::Trs l;
    l.translation = glm::dvec3(e[0], e[1], e[2]);
    l.rotation = glm::dquat(double(e[6]), double(e[3]), double(e[4]), double(e[5]));  // (w, x, y, z)
    const double len = glm::length(l.rotation);
    if (!(len > 1e-6)) throw std::invalid_argument(at() + ": the rotation quaternion is zero");
    l.rotation /= len;
    l.scale = glm::dvec3(e[7], e[8], e[9]);
    p.locals.push_back(l);
  });
}

void Service::clear_pose(int id) {
  auto& i = impl_->live(id, "clear_pose");
  i.fed.reset();
  i.spec.fed.reset();
}

void Service::set_visible(int id, bool visible) {
  auto& i = impl_->live(id, "set_visible");
  if (!visible && impl_->opt.layout != Layout::kInstanceMajor)
    throw std::invalid_argument("set_visible: needs the instance-major layout (vertex-major batches skin every lane)");
  i.visible = visible;
}
bool Service::visible(int id) const { return impl_->live(id, "visible").visible; }

std::size_t Service::instance_count() const {
  std::size_t n = 0;
  for (const auto& c : impl_->chars) n += c.instances.size();  // removed instances are in no list
  return n;
}

std::size_t Service::instance_stride(int character, int lod) const {
  return cs::skin::instance_stride(vertex_count(character, lod), stream_floats());
}

void Service::set_output_memory(int character, float* memory, std::size_t floats, int lod) {
  auto& m = impl_->mesh(character, lod, "set_output_memory");
  const auto& c = impl_->chars[std::size_t(character)];
  if (memory) {
    if (impl_->opt.keep_previous) throw std::invalid_argument("set_output_memory: not with keep_previous");
    if (impl_->opt.layout != Layout::kInstanceMajor) throw std::invalid_argument("set_output_memory: needs the instance-major layout");
    if (reinterpret_cast<std::uintptr_t>(memory) % 64 != 0) throw std::invalid_argument("set_output_memory: memory must be 64-byte aligned");
    const std::size_t need = c.instances.size() * instance_stride(character, lod);
    if (floats < need)
      throw std::invalid_argument("set_output_memory: " + std::to_string(floats) + " floats given, " + std::to_string(need) + " needed (" +
                                  std::to_string(c.instances.size()) + " instances x " + std::to_string(instance_stride(character, lod)) + ")");
  }
  impl_->unmap_all();
  for (auto& r : impl_->rts) r->queue().finish();
  m.user_out = memory;
  impl_->planned = false;
}
std::uint32_t Service::vertex_count(int character, int lod) const { return impl_->mesh(character, lod, "vertex_count").vertex_count(); }
std::uint32_t Service::joint_count(int character) const { return std::uint32_t(impl_->character(character, "joint_count").data.joints.size()); }
std::vector<std::string> Service::clip_names(int character) const {
  std::vector<std::string> names;
  for (const auto& c : impl_->character(character, "clip_names").data.clips) names.push_back(c.name);
  return names;
}
std::uint32_t Service::stream_floats() const { return impl_->stream_floats(); }
void Service::set_time(double t) {
  if (!std::isfinite(t)) throw std::invalid_argument("set_time: " + std::to_string(t) + " is not a finite time; the clock stays at " + std::to_string(impl_->t) + " s");
  impl_->t = t;
}
void Service::advance(double dt) {
  if (!std::isfinite(dt) || !std::isfinite(impl_->t + dt))
    throw std::invalid_argument("advance: " + std::to_string(dt) + " s does not leave a finite clock; it stays at " + std::to_string(impl_->t) + " s");
  impl_->t += dt;
}
double Service::time() const { return impl_->t; }
int Service::allocation_retries() const { return impl_->retries; }
std::size_t Service::memory_used() const { return impl_->used; }
std::size_t Service::memory_limit() const { return impl_->limit(); }
std::size_t Service::instance_bytes(int character) const {
  const auto n = impl_->instance_need(impl_->character(character, "instance_bytes"), 0);
  return n.outputs + n.palettes;
}
const std::vector<BatchOutput>& Service::outputs() const { return impl_->outputs; }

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
    for (const auto& m : c.meshes)
      for (const auto& b : m.batches) {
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
    for (const auto& m : c.meshes)
      for (const auto& b : m.batches) out.back().push_back(b.plan.count);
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
    if (const char* e = std::getenv("CROWDSKIN_FAIL_ALLOC_ABOVE"); e && *e) {  // a test hook: fail allocations above this many bytes
      const std::string v = e;
      if (v.find_first_not_of("0123456789") != std::string::npos || v.size() > 19)
        throw std::invalid_argument("CROWDSKIN_FAIL_ALLOC_ABOVE='" + v + "': a byte count (digits only), or unset");
      I.fail_alloc_above = std::strtoull(e, nullptr, 10);
    }
    I.plan();
  }
  I.begin_frame();
  try {
    Impl::FrameWork work = I.collect(I.frame == 0);  // new buffers: invisible instances are skinned once at their last time
    const auto t0 = Clock::now();
    cs::engine::PaletteJob{&work.palettes, &I.pool, I.opt.layout, I.opt.tangents}.run();
    I.stats.pose_ms = ms_since(t0);
    const auto done = I.dispatch(work);
    for (std::size_t k = 0; k < done.size(); ++k) I.record(work, k, done[k]);
  } catch (const ::cl::Error& e) {
    I.rts[0]->fail(e, "skinning a frame");
  }
  return I.stats;
}

FrameStats Service::finish() {
  Impl& I = *impl_;
  if (I.frame < 0) return I.stats;
  const int os = I.out_set(I.frame);
  std::vector<double> dev_ms(I.rts.size(), 0.0), dev_verts(I.rts.size(), 0.0);
  double kernel = 0;
  for (std::size_t k = 0; k < I.launches.size(); ++k) {
    auto& l = I.launches[k];
    const std::size_t d = std::size_t(I.launch_dev[k]);
    l.done.wait();
    if (!I.rts[d]->profiling()) continue;
    const double ms = double(l.done.getProfilingInfo<CL_PROFILING_COMMAND_END>() - l.done.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
    kernel += ms;
    dev_ms[d] += ms;
    dev_verts[d] += l.vertices;
  }
  for (auto& a : I.arenas)  // caller memory: mapped, so that the caller's copy is current
    if (a.caller_memory) a.read(I.rt(a.dev), os);
  I.stats.kernel_ms = kernel;
  I.stats.wall_ms = ms_since(I.started);
  for (std::size_t d = 0; d < I.rts.size(); ++d)
    if (dev_ms[d] > 0) I.measured[d] = dev_verts[d] / (dev_ms[d] * 1e-3);
  I.rebalance();
  return I.stats;
}

const float* Service::vertices(int instance) { return impl_->output(instance, false); }

const float* Service::previous_vertices(int instance) {
  if (!impl_->opt.keep_previous) throw std::logic_error("previous_vertices() needs ServiceOptions::keep_previous");
  if (impl_->frame < 1) return nullptr;
  return impl_->output(instance, true);
}

Bounds Service::bounds(int instance) {
  const float* v = vertices(instance);
  const auto& i = impl_->inst[std::size_t(instance)];
  const std::uint32_t n = vertex_count(i.character, i.last_lod), S = stream_floats();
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

}  // namespace crowdskin
