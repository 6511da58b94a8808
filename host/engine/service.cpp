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
#include "skin/skinner.h"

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
  struct BatchBuffers {
    cs::sched::Batch plan;  // a range of the character's instances (rows first .. first + count)
    int dev{0};
    ::cl::Buffer palette[2];
    // Devices that share host memory: palette[s] is mapped and written in place, no copy. Others: the
    // palettes are written into host staging copies, then sent non-blocking.
    bool mapped_palette{false};
    bool caller_memory{false};  // out[0] wraps the caller's memory (set_output_memory)
    std::vector<float> staging[2];
    ::cl::Event written[2];
    // The output row of each palette lane (the batch's instances skinned this frame), per set; sent
    // only when it changes.
    ::cl::Buffer rows[2];
    std::vector<std::uint32_t> rows_sent[2];
    ::cl::Event rows_written[2];
    ::cl::Buffer out[2];
    ::cl::Event done[2];
    int ran_frame{-1};          // the frame whose kernel last ran on this batch
    std::uint32_t ran_count{0}; // and the instances it skinned
    float* mapped[2]{nullptr, nullptr};
    cs::skin::ScalePath path{cs::skin::ScalePath::kRigid};  // the last frame's (tried first)
    cs::skin::InstancePalette decided;                        // the palette that set it (its report)
  };
  // One LOD of a character: its mesh on each device and its batches.
  struct Mesh {
    std::vector<std::unique_ptr<cs::skin::Skinner>> skinners;  // one per device
    std::vector<BatchBuffers> batches;
    float* user_out{nullptr};  // caller memory for the output (set_output_memory)
    std::uint32_t vertex_count() const { return skinners[0]->vertex_count(); }
  };
  struct Character {
    cs::asset::Character data;  // LOD 0's: the skeleton, the clips and LOD 0's mesh
    std::vector<Mesh> meshes;   // LOD 0, 1, ...
    std::vector<double> lod_distances;
    std::vector<int> instances;
    cs::anim::TwoPhaseBind bind;  // two-phase's pose-independent part, computed once
    // Per palette joint: the farthest distance from the origin of a vertex it moves (any LOD; -1: it
    // moves none) and that vertex (LOD 0's, or the first LOD's that has one): skin() refuses poses
    // that would carry it past skin::kMaxReach.
    std::vector<double> radius;
    std::vector<std::uint32_t> far_vertex;
    Method method{Method::kDlb};          // what skin() uses for it
    Method planned_method{Method::kDlb};  // what its batches were planned for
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
    weight.assign(rts.size(), 1.0 / double(rts.size()));
    measured.assign(rts.size(), 0.0);
    share.assign(rts.size(), 0);
  }

  ServiceOptions opt;
  std::vector<std::unique_ptr<cs::cl::Runtime>> rts;
  cs::engine::ThreadPool pool;
  std::vector<Character> chars;
  std::vector<Instance> inst;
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

  // Palettes in driver-allocated host-visible memory; outputs through Runtime::output_buffer (huge
  // pages where the device shares host memory).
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
    each_batch([&](Character&, Mesh&, BatchBuffers& b) {
      for (int s = 0; s < 2; ++s)
        if (b.mapped[s]) {
          queue(b.dev).enqueueUnmapMemObject(b.out[s], b.mapped[s]);
          b.mapped[s] = nullptr;
        }
    });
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

  // Memory (ServiceOptions::memory_cap): what the Service's buffers take, by kind.
  struct Need {
    std::uint64_t outputs{0}, palettes{0}, rest{0};  // outputs; palettes, their staging and row lists; rest meshes
    std::uint64_t total() const { return outputs + palettes + rest; }
    void add(const Need& o) {
      outputs += o.outputs;
      palettes += o.palettes;
      rest += o.rest;
    }
  };
  // A planned batch's buffers: two palettes and row lists, host staging where the palettes are not
  // mapped, and its output sets (caller memory is the caller's: not counted).
  Need batch_need(const cs::sched::Batch& p, std::size_t d, bool caller) const {
    Need n;
    n.palettes = 2 * (std::uint64_t(p.palette_bytes) + std::uint64_t(p.stride) * sizeof(std::uint32_t));
    if (!rts[d]->info().host_unified_memory) n.palettes += 2 * std::uint64_t(p.palette_bytes);
    if (!caller) n.outputs = std::uint64_t(opt.keep_previous ? 2 : 1) * p.output_bytes;
    return n;
  }
  // What one instance of c takes at all its LODs on device d (batches round their palettes up to
  // whole tiles of 16 lanes: a batch holds at most 15 lanes more).
  Need instance_need(const Character& c, std::size_t d) const {
    const std::uint64_t pal = std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) * sizeof(float);
    Need n;
    for (const auto& m : c.meshes) {
      n.palettes += 2 * (pal + sizeof(std::uint32_t)) + (rts[d]->info().host_unified_memory ? 0 : 2 * pal);
      if (!m.user_out) n.outputs += std::uint64_t(opt.keep_previous ? 2 : 1) * cs::skin::instance_stride(m.vertex_count(), stream_floats()) * sizeof(float);
    }
    return n;
  }
  // The most device d's buffers may take without memory_cap: memory_share of its global memory.
  std::uint64_t share_of(std::size_t d) const { return std::uint64_t(double(rts[d]->info().global_mem_bytes) * opt.memory_share); }
  std::uint64_t limit() const {
    if (opt.memory_cap) return opt.memory_cap;
    std::uint64_t l = 0;
    for (std::size_t d = 0; d < rts.size(); ++d) l += share_of(d);
    return l;
  }
  // Throws MemoryLimitError when the buffers `need` (per device) pass the limit: memory_cap for all
  // devices together, else each device's memory_share.
  void check_limit(const std::vector<Need>& need) const {
    Need all;
    for (const auto& n : need) all.add(n);
    std::size_t over = rts.size();
    if (opt.memory_cap) {
      if (all.total() <= opt.memory_cap) return;
    } else {
      for (std::size_t d = 0; d < rts.size() && over == rts.size(); ++d)
        if (need[d].total() > share_of(d)) over = d;
      if (over == rts.size()) return;
    }
    std::size_t instances = 0;
    for (const auto& c : chars) instances += c.instances.size();
    const Need& n = opt.memory_cap ? all : need[over];
    const std::uint64_t allowed = opt.memory_cap ? opt.memory_cap : share_of(over);
    const std::string allows =
        opt.memory_cap ? "ServiceOptions::memory_cap allows " + cs::io::format_bytes(allowed)
                       : std::to_string(int(std::lround(opt.memory_share * 100))) + "% of " + rts[over]->info().name + "'s " +
                             cs::io::format_bytes(rts[over]->info().global_mem_bytes) + " of global memory allows " + cs::io::format_bytes(allowed) +
                             " (ServiceOptions::memory_share, or memory_cap)";
    throw MemoryLimitError(
        "skin: " + std::to_string(instances) + " instances of " + std::to_string(chars.size()) + (chars.size() == 1 ? " character" : " characters") +
            " need " + cs::io::format_bytes(n.total()) + " of buffers (outputs " + cs::io::format_bytes(n.outputs) + ", palettes " +
            cs::io::format_bytes(n.palettes) + ", rest meshes " + cs::io::format_bytes(n.rest) + "), more than " + allows +
            ": raise the limit, skin fewer instances per Service, or skin them in groups (crowdskin bake streams such crowds by itself)",
        n.total(), allowed);
  }

  // Plans every character's batches for its method (the palette sizes depend on it), at every LOD: a
  // row for each instance in each LOD's buffers, so that an instance keeps its rows while it is
  // invisible or at another LOD. All of them must fit the memory limit (check_limit).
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
        for (const auto& m : c.meshes) need[d].rest += m.skinners[d]->device_bytes();
      }
    check_limit(need);
    // Each mesh's share of a device's budget for one batch, by what its buffers need.
    std::vector<std::vector<std::uint64_t>> weight_of(chars.size());
    std::uint64_t weight_total = 0;
    for (std::size_t k = 0; k < chars.size(); ++k) {
      const auto& c = chars[k];
      for (const auto& m : c.meshes) {
        weight_of[k].push_back(std::uint64_t(c.instances.size()) *
                               (std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) +
                                std::uint64_t(m.vertex_count()) * stream_floats()) *
                               4);
        weight_total += weight_of[k].back();
      }
    }
    // The current buffers, taken again by a batch of the same range and sizes on the same device (a
    // removal and an addition leave most of them so): a repack then allocates only what changed.
    std::vector<std::vector<std::vector<BatchBuffers>>> old(chars.size());
    for (std::size_t k = 0; k < chars.size(); ++k)
      for (auto& m : chars[k].meshes) old[k].push_back(std::move(m.batches));
    auto reuse = [&](std::size_t k, std::size_t l, const cs::sched::Batch& p, int dev, bool user) -> std::optional<BatchBuffers> {
      if (user || k >= old.size() || l >= old[k].size()) return std::nullopt;
      for (auto& b : old[k][l])
        if (b.palette[0]() && !b.caller_memory && b.dev == dev && b.plan.first == p.first && b.plan.count == p.count && b.plan.stride == p.stride &&
            b.plan.palette_bytes == p.palette_bytes && b.plan.output_bytes == p.output_bytes) {
          BatchBuffers r = std::move(b);
          b.palette[0] = ::cl::Buffer();  // taken
          return r;
        }
      return std::nullopt;
    };
    // The batches of every device, character and LOD, for batches of at most `limit` instances.
    struct Planned {
      std::size_t d, k, l;
      cs::sched::Batch p;
    };
    auto batches_for = [&](std::uint32_t limit) {
      std::vector<Planned> out;
      std::fill(share.begin(), share.end(), 0);
      for (std::size_t d = 0; d < rts.size(); ++d) {
        const std::uint64_t cap = opt.memory_cap ? opt.memory_cap : share_of(d);
        for (std::size_t k = 0; k < chars.size(); ++k) {
          auto& c = chars[k];
          const auto parts = split(std::uint32_t(c.instances.size()));
          const std::uint32_t begin = std::accumulate(parts.begin(), parts.begin() + std::ptrdiff_t(d), 0u);
          if (parts[d] == 0) continue;
          for (std::size_t l = 0; l < c.meshes.size(); ++l) {
            cs::sched::PlanInput in;
            in.instances = parts[d];
            in.vertex_count = c.meshes[l].skinners[d]->vertex_count();
            in.palette_floats_per_lane = cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()));
            in.stream_floats = stream_floats();
            in.vertex_major = opt.layout == Layout::kVertexMajor;
            in.max_alloc_bytes = rts[d]->info().max_alloc_bytes;
            in.budget_bytes = weight_total ? std::uint64_t(double(cap) * double(weight_of[k][l]) / double(weight_total)) : cap;
            in.buffers = 2;
            in.max_batch = limit;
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
    };
    std::uint32_t limit = opt.max_batch;
    for (;;) {
      try {
        for (auto& c : chars)
          for (auto& m : c.meshes) m.batches.clear();
        const auto planned_batches = batches_for(limit);
        std::vector<Need> exact(rts.size());
        for (std::size_t d = 0; d < rts.size(); ++d) exact[d].rest = need[d].rest;
        for (const auto& pb : planned_batches) exact[pb.d].add(batch_need(pb.p, pb.d, chars[pb.k].meshes[pb.l].user_out != nullptr));
        check_limit(exact);
        used = 0;
        for (const auto& n : exact) used += n.total();
        for (const auto& [d, k, l, p] : planned_batches) {
          auto& m = chars[k].meshes[l];
          if (auto kept = reuse(k, l, p, int(d), m.user_out != nullptr)) {
            m.batches.push_back(std::move(*kept));
            continue;
          }
          BatchBuffers b;
          b.plan = p;
          b.dev = int(d);
          b.mapped_palette = rts[d]->info().host_unified_memory;
          for (int s = 0; s < 2; ++s) {
            b.palette[s] = buffer(int(d), p.palette_bytes, CL_MEM_READ_ONLY);
            if (!b.mapped_palette) b.staging[s].assign(p.palette_bytes / sizeof(float), 0.f);
            b.rows[s] = ::cl::Buffer(rts[d]->context(), CL_MEM_READ_ONLY, std::size_t(p.stride) * sizeof(std::uint32_t));
          }
          b.caller_memory = m.user_out != nullptr;
          if (m.user_out) {
            float* at = m.user_out + std::size_t(p.first) * cs::skin::instance_stride(m.vertex_count(), stream_floats());
            b.out[0] = ::cl::Buffer(rts[d]->context(), CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, p.output_bytes, at);
          } else {
            for (int s = 0; s < (opt.keep_previous ? 2 : 1); ++s) b.out[s] = buffer(int(d), p.output_bytes, CL_MEM_READ_WRITE, true);
          }
          m.batches.push_back(std::move(b));
        }
        break;
      } catch (const ::cl::Error& e) {
        if (!is_allocation_failure(e.err())) rts[0]->fail(e, "allocating batch buffers");
        std::uint32_t largest = 0;
        each_batch([&](Character&, Mesh&, BatchBuffers& b) { largest = std::max(largest, b.plan.count); });
        for (auto& c : chars)
          for (auto& m : c.meshes) m.batches.clear();
        const std::uint32_t current = limit ? limit : std::max<std::uint32_t>(largest, CS_LANES * 2);
        if (current <= CS_LANES) {
          used = 0;
          throw std::runtime_error("allocating batch buffers failed even for " + std::to_string(CS_LANES) + " instances: " +
                                   cs::cl::error_name(e.err()) + "; the crowd's buffers total " + cs::io::format_bytes(std::accumulate(need.begin(), need.end(), std::uint64_t(0), [](std::uint64_t a, const Need& n) { return a + n.total(); })) +
                                   " and the limit is " + cs::io::format_bytes(this->limit()) +
                                   ", more than the device could allocate: lower ServiceOptions::memory_cap (--memory-cap) to what the device has");
        }
        limit = std::max<std::uint32_t>(CS_LANES, current / 2 / CS_LANES * CS_LANES);
        ++retries;
      }
    }
    planned = true;
    for (auto& c : chars) c.planned_method = c.method;
    for (auto& i : inst) i.written[0] = i.written[1] = -1;  // new buffers: every row is empty
    frame = -1;
  }

  // The first joint whose pose in `p` would carry a vertex past skin::kMaxReach (or scale past
  // kMaxScale, or is not finite), -1 if none: a check of O(joints) per instance, beside the pose.
  static int beyond_reach(const Character& c, const cs::skin::InstancePalette& p) {
    for (std::size_t j = 0; j < c.radius.size(); ++j) {
      if (c.radius[j] >= 0 && !cs::skin::within_reach(p, j, c.radius[j])) return int(j);
    }
    return -1;
  }
  static std::string reach_message(const Character& c, const cs::skin::InstancePalette& p, int j, int id, double t) {
    const auto r = cs::skin::joint_reach(p, std::size_t(j), c.radius[std::size_t(j)]);
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "skin: instance %d at time %.6g s: joint '%s' (palette joint %d) would carry vertex %u %.3g from the origin (scale %.3g), "
                  "beyond %.0e (or a scale beyond %.0e), where the kernels' float arithmetic overflows into Inf or NaN; the frame is refused: "
                  "the model's, the clip's or the instance's transforms are out of float's range",
                  id, t, cs::asset::joint_name(c.data, std::size_t(j)).c_str(), j, c.far_vertex[std::size_t(j)], r.distance, r.scale,
                  cs::skin::kMaxReach, cs::skin::kMaxScale);
    return buf;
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
  BatchBuffers& batch_of(Mesh& m, std::uint32_t k, std::uint32_t* row) {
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
    BatchBuffers& b = batch_of(m, i.slot, &row);
    if (!b.mapped[s]) {
      if (b.done[s]()) b.done[s].wait();
      b.mapped[s] = static_cast<float*>(queue(b.dev).enqueueMapBuffer(b.out[s], CL_TRUE, CL_MAP_READ, 0, b.plan.output_bytes));
    }
    return b.mapped[s] + std::size_t(row) * cs::skin::instance_stride(m.vertex_count(), stream_floats());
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

int ServiceAccess::add_character(Service& s, cs::asset::Character c) { return add_character(s, cs::asset::split_lods(c)); }

int ServiceAccess::add_character(Service& s, std::vector<cs::asset::Character> lods) {
  auto& impl_ = s.impl_;
  if (lods.empty()) throw std::invalid_argument("add_character: the list of LODs is empty");
  Service::Impl::Character ch;
  for (const auto& c : lods) {
    if (impl_->opt.tangents && !c.has_tangents()) throw std::invalid_argument("tangents requested but the character has none");
    Service::Impl::Mesh m;
    const auto rest = cs::skin::pack_rest(c);
    for (auto& rt : impl_->rts) m.skinners.push_back(std::make_unique<cs::skin::Skinner>(*rt, rest));
    ch.meshes.push_back(std::move(m));
  }
  ch.bind = cs::anim::two_phase_bind(lods[0]);
  ch.radius.assign(lods[0].joints.size(), -1.0);
  ch.far_vertex.assign(lods[0].joints.size(), 0);
  for (const auto& c : lods) {
    const auto& mesh = c.mesh;
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      const double r = glm::length(glm::dvec3(mesh.positions[v]));
      for (std::size_t k = 0; k < mesh.influence_count[v]; ++k) {
        const std::size_t j = mesh.joints[v][k];
        if (mesh.weights[v][k] > 0 && j < ch.radius.size() && (r > ch.radius[j] || !std::isfinite(r))) {
          if (&c == &lods[0] || ch.radius[j] < 0) ch.far_vertex[j] = std::uint32_t(v);
          ch.radius[j] = r;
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
  I.repacked = false;
  I.started = Clock::now();
  ++I.frame;
  const bool restore = I.frame == 0;  // new buffers: invisible instances are skinned once at their last time
  const int s = I.set(), os = I.out_set(I.frame);
  I.each_batch([&](Impl::Character&, Impl::Mesh&, Impl::BatchBuffers& b) {  // the set this frame writes may still be mapped
    if (b.mapped[os]) {
      I.queue(b.dev).enqueueUnmapMemObject(b.out[os], b.mapped[os]);
      b.mapped[os] = nullptr;
    }
  });
  I.outputs.clear();
  I.ran.clear();
  I.stats = FrameStats{};
  double pose_ms = 0;
  // This frame's descriptions of fading instances, and each instance's LOD.
  for (auto& c : I.chars)
    for (int id : c.instances) {
      auto& i = I.inst[std::size_t(id)];
      if (i.fade.active) {
        const InstanceDesc d = I.fading(i, I.t);
        i.spec = I.spec_of(d, "cross_fade");
        i.spec.fed = i.fed;
        if (I.t >= i.fade.start + i.fade.duration) {  // done: the instance plays the target alone
          i.desc.clip = i.fade.to.clip;
          i.desc.time_offset = i.fade.to.time_offset;
          i.desc.speed = i.fade.to.speed;
          i.desc.loop = i.fade.to.loop;
          i.desc.layers.clear();
          if (i.fade.to.weight != 1 || !i.fade.to.joint_weights.empty()) i.desc.layers.push_back(i.fade.to);
          i.spec = I.spec_of(i.desc, "cross_fade");
          i.spec.fed = i.fed;
          i.fade.active = false;
        }
      }
      i.lod = I.lod_of(c, i);
    }
  std::vector<std::uint32_t> active;  // the batch's instances skinned this frame (slots)
  std::vector<double> when;           // and the service time each is posed at
  try {
    for (std::size_t ci = 0; ci < I.chars.size(); ++ci) {
      auto& c = I.chars[ci];
      const Method method = c.method;
      const std::uint32_t joints = std::uint32_t(c.data.joints.size());
      for (std::size_t lod = 0; lod < c.meshes.size(); ++lod) {
        auto& mesh = c.meshes[lod];
        for (auto& b : mesh.batches) {
          active.clear();
          when.clear();
          for (std::uint32_t k = b.plan.first; k < b.plan.first + b.plan.count; ++k) {
            const auto& i = I.inst[std::size_t(c.instances[k])];
            if (i.visible && i.lod == int(lod)) {
              active.push_back(k);
              when.push_back(I.t);
            } else if (restore && !i.visible && i.last_lod == int(lod)) {
              active.push_back(k);
              when.push_back(i.last_time);
            }
          }
          BatchOutput o;
          o.character = int(ci);
          o.lod = int(lod);
          o.instances.assign(c.instances.begin() + b.plan.first, c.instances.begin() + b.plan.first + b.plan.count);
          o.buffer = b.out[os]();
          const std::uint32_t n = std::uint32_t(active.size());
          // Vertex-major lanes hold the active instances in order (no row list): with instances at
          // another LOD they are not the range's rows, so the batch names them as the lanes hold them.
          if (I.opt.layout == Layout::kVertexMajor) {
            o.instances.clear();
            for (std::uint32_t k : active) o.instances.push_back(c.instances[k]);
          }
          if (n == 0) {
            I.outputs.push_back(std::move(o));
            continue;
          }
          // Vertex-major output keeps every lane (set_visible refuses invisibility there); instance-major
          // output skins the active lanes only, writing their rows.
          const std::uint32_t stride = I.opt.layout == Layout::kVertexMajor ? b.plan.stride : cs::skin::palette_stride(n);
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
          // The batch's path: the one its palettes took last frame, tried first; when an instance needs
          // a more general one (a scale appeared), the batch is evaluated again with that path.
          using cs::skin::ScalePath;
          ScalePath path = cs::skin::kernel_path(method, b.path);
          bool small = false;  // the small-batch kernel: lanes over vertices (fewer instances than lanes)
          try {
            for (;;) {
              small = cs::skin::takes_small_kernel(method, path, I.opt.layout, I.opt.tangents, n);
              std::atomic<int> seen{int(ScalePath::kRigid)};
              std::atomic<bool> singular{false};
              std::mutex decided_lock;
              cs::skin::InstancePalette decided;
              std::atomic<bool> too_far{false};
              std::string too_far_message;
              I.pool.parallel_for(n, [&](std::size_t lo, std::size_t hi) {
                // One tile's lanes at a time, so that each palette row is written once per tile: reused by
                // the range's tiles.
                std::array<cs::skin::InstancePalette, CS_LANES> p;
                for (std::size_t k = lo; k < hi;) {
                  const std::size_t end = std::min(hi, (k / CS_LANES + 1) * CS_LANES);
                  ScalePath tile = ScalePath::kRigid;
                  for (std::size_t m = k; m < end; ++m) {
                    const auto& inst = I.inst[std::size_t(c.instances[active[m]])];
                    cs::anim::instance_palette(c.data, inst.spec, when[m], method, &c.bind, p[m - k]);
                    if (const int j = I.beyond_reach(c, p[m - k]); j >= 0 && !too_far.exchange(true)) {
                      std::lock_guard<std::mutex> g(decided_lock);
                      too_far_message = I.reach_message(c, p[m - k], j, c.instances[active[m]], when[m]);
                    }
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
                  if (tile <= path)
                    (small ? cs::skin::write_small : cs::skin::write_lanes)(method, path, std::span(p.data(), end - k), std::uint32_t(k), pal);
                  k = end;
                }
              });
              if (too_far) throw std::range_error(too_far_message);
              b.path = ScalePath(seen.load());
              b.decided = std::move(decided);
              if (b.path <= path) break;
              path = b.path;
            }
          } catch (...) {
            if (b.mapped_palette) I.queue(b.dev).enqueueUnmapMemObject(b.palette[s], pal);
            throw;
          }
          if (!small) cs::skin::pad_lanes(method, path, joints, n, stride, pal);
          const auto J = cs::skin::palette_entries(method, path, joints);
          pose_ms += ms_since(t0);
          // Non-blocking: the host goes on to the next batch while this one is copied and skinned.
          if (b.mapped_palette)
            I.queue(b.dev).enqueueUnmapMemObject(b.palette[s], pal);
          else
            I.queue(b.dev).enqueueWriteBuffer(b.palette[s], CL_FALSE, 0, b.plan.palette_bytes, pal, nullptr, &b.written[s]);
          // The lanes' rows, sent when they differ from what this set's buffer holds.
          auto& rows = b.rows_sent[s];
          bool same = rows.size() == n;
          for (std::uint32_t m = 0; same && m < n; ++m) same = rows[m] == active[m] - b.plan.first;
          if (!same) {
            if (b.rows_written[s]()) b.rows_written[s].wait();
            rows.resize(n);
            for (std::uint32_t m = 0; m < n; ++m) rows[m] = active[m] - b.plan.first;
            I.queue(b.dev).enqueueWriteBuffer(b.rows[s], CL_FALSE, 0, n * sizeof(std::uint32_t), rows.data(), nullptr, &b.rows_written[s]);
          }
          b.done[os] = mesh.skinners[std::size_t(b.dev)]->enqueue(method, I.opt.layout, b.palette[s], J, n, stride, b.out[os], I.opt.tangents,
                                                                  nullptr, I.opt.format, path, &b.rows[s], small);
          I.queue(b.dev).flush();
          for (std::uint32_t m = 0; m < n; ++m) {
            const int id = c.instances[active[m]];
            auto& i = I.inst[std::size_t(id)];
            o.skinned.push_back(id);
            i.written[os] = I.frame;
            i.last_lod = int(lod);
            i.last_time = when[m];
          }
          I.ran.push_back({I.outputs.size(), small ? cs::skin::small_kernel_entry(method, path)->name : cs::skin::kernel_name(method, path), path, small});
          o.done = b.done[os]();
          b.ran_frame = I.frame;
          b.ran_count = n;
          I.outputs.push_back(std::move(o));
          ++I.stats.batches;
        }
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
  I.each_batch([&](Impl::Character&, Impl::Mesh& m, Impl::BatchBuffers& b) {
    if (b.ran_frame != I.frame) return;
    b.done[os].wait();
    if (I.rts[std::size_t(b.dev)]->profiling()) {
      const double ms = double(b.done[os].getProfilingInfo<CL_PROFILING_COMMAND_END>() - b.done[os].getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
      kernel += ms;
      dev_ms[std::size_t(b.dev)] += ms;
      dev_verts[std::size_t(b.dev)] += double(b.ran_count) * m.vertex_count();
    }
  });
  I.each_batch([&](Impl::Character&, Impl::Mesh& m, Impl::BatchBuffers& b) {
    if (m.user_out && !b.mapped[os])
      b.mapped[os] = static_cast<float*>(I.queue(b.dev).enqueueMapBuffer(b.out[os], CL_TRUE, CL_MAP_READ, 0, b.plan.output_bytes));
  });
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
