// The Service's internals (include/crowdskin/crowdskin.h's Service::Impl), shared by its files:
// service.cpp (lifetime, characters, outputs, reports), service_plan.cpp (memory, batches, arenas),
// service_frame.cpp (a frame's jobs: poses and fades, palettes, dispatch) and service_instances.cpp
// (instance descriptions, their checks, fades, fed poses, visibility).
#pragma once

#include "engine/service.h"

#include "anim/crowd.h"
#include "cl/errors.h"
#include "cl/runtime.h"
#include "engine/arena.h"
#include "engine/dispatch_job.h"
#include "engine/memory.h"
#include "engine/palette_job.h"
#include "engine/thread_pool.h"
#include "io/bytes.h"
#include "sched/plan.h"
#include "skin/dispatch.h"
#include "skin/rest_pool.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

namespace crowdskin {

using Clock = std::chrono::steady_clock;
inline double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
inline bool is_allocation_failure(int err) {
  return err == CL_MEM_OBJECT_ALLOCATION_FAILURE || err == CL_OUT_OF_RESOURCES || err == CL_OUT_OF_HOST_MEMORY ||
         err == CL_INVALID_BUFFER_SIZE;
}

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
  ::cl::Buffer buffer(int dev, std::size_t bytes, cl_mem_flags flags, bool output = false);

  template <class F> void each_batch(F f) {
    for (auto& c : chars)
      for (auto& m : c.meshes)
        for (auto& b : m.batches) f(c, m, b);
  }

  void unmap_all();

  // Splits n instances between the devices by weight: contiguous ranges, multiples of 16 but the last.
  std::vector<std::uint32_t> split(std::uint32_t n) const;

  using Need = cs::engine::Need;
  cs::engine::MemoryLimit memory_limit() const;
  std::uint64_t limit() const { return memory_limit().total(); }
  void check_limit(const std::vector<Need>& need) const;
  // A planned batch's buffers: its share of two frame buffers (palettes, rows and a chunk-table
  // entry), host staging where they are not mapped, and its output sets (caller memory is the
  // caller's: not counted).
  Need batch_need(const cs::sched::Batch& p, std::size_t d, bool caller) const;
  // What one instance of c takes at all its LODs on device d (batches round their palettes up to
  // whole tiles of 16 lanes: a batch holds at most 15 lanes more).
  Need instance_need(const Character& c, std::size_t d) const;

  // One planned batch: device, character, LOD and its range.
  struct Planned {
    std::size_t d, k, l;
    cs::sched::Batch p;
  };
  // The batches of every device, character and LOD, for batches of at most `max_batch` instances;
  // each mesh gets a share of a device's budget by what its buffers need.
  std::vector<Planned> batches_for(std::uint32_t max_batch);

  // Gives each planned batch its arena and place there: a device's batches share one arena while it
  // stays within the device's largest allocation (`separate`: one arena each, after an allocation
  // failure); caller memory is an arena of its own per batch.
  void place_batches(const std::vector<Planned>& planned, bool separate);

  // Allocates the arenas' buffers and each batch's view of its output.
  void allocate();

  // Plans every character's batches for its method (the palette sizes depend on it), at every LOD: a
  // row for each instance in each LOD's buffers, so that an instance keeps its rows while it is
  // invisible or at another LOD. All of them must fit the memory limit (check_limit). An allocation
  // the device refuses halves the batches (one arena each) until 16 instances.
  void plan();


  // Character `id`, or std::invalid_argument naming the call and the characters there are.
  Character& character(int id, const char* call);
  Mesh& mesh(int character_id, int lod, const char* call);

  // The instance `id`, or std::out_of_range unless it was added and not removed.
  Instance& live(int id, const char* call);


  // Checks an instance's description against its character; its pose description. Throws
  // std::invalid_argument for an unknown character or clip, proportions of another joint count, a
  // time offset or speed that is not finite, or layers whose weights are not >= 0 with a positive sum
  // or whose joint weights are not one per joint in [0, 1].
  cs::anim::InstanceSpec spec_of(const InstanceDesc& d, const char* call);

  // What a fading instance plays at time t: the layers it faded from, weighted by 1 - a, and the
  // layer it fades to, weighted by a = (t - start) / duration.
  InstanceDesc fading(const Instance& i, double now) const;

  // The LOD instance i takes this frame: its pin, or the camera distance of its root.
  int lod_of(const Character& c, const Instance& i) const;

  // The batch of `mesh` that holds instance slot k, and its row there.
  Batch& batch_of(Mesh& m, std::uint32_t k, std::uint32_t* row);

  // Instance `id`'s output of the frame written into set `s` (-1: its latest); nullptr for none.
  const float* output(int id, bool previous);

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
  void begin_frame();
  // A fading instance's pose description at the service time; the target alone once the fade ends.
  void advance_fade(Instance& i);

  // This frame's work: per batch with lanes to skin, its palettes' job (into its arena's frame
  // buffer, whose rows it writes now) and where its results go; every batch's output entry.
  struct FrameWork {
    std::vector<cs::engine::PaletteBatch> palettes;
    std::vector<Batch*> batches;
    std::vector<const Mesh*> meshes;
    std::vector<int> lods;
    std::vector<std::size_t> output;                // the batch's entry in `outputs`
  };
  // The batch's lanes this frame: its visible instances at this LOD, and on a plan's first frame
  // (restore) the invisible ones whose rows held this LOD, at the time they were last skinned.
  void lanes_of(const Character& c, const Batch& b, int lod, bool restore, std::vector<std::uint32_t>& slots, std::vector<double>& when) const;
  void add_work(FrameWork& w, Character& c, Mesh& m, Batch& b, int lod, const std::vector<std::uint32_t>& slots, std::vector<double> when);
  FrameWork collect(bool restore);

  // The frame's launches: each arena's batches as one work list, one launch per kernel variant.
  std::vector<::cl::Event> dispatch(const FrameWork& w);

  // What a batch's launch leaves: its output's event, its instances' rows and the path it needs.
  void record(FrameWork& w, std::size_t k, const ::cl::Event& done);

  // Several devices: after a frame, move the split towards the measured throughputs (a few times).
  void rebalance();
};

}  // namespace crowdskin
