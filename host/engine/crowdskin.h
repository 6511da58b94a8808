// crowdskin engine API: skin crowds of animated characters on an OpenCL device every frame.
//
//   crowdskin::Service svc({.device = "pocl"});
//   int hero = svc.add_character(cs::asset::load_gltf("walker.glb"));
//   for (int i = 0; i < 1000; ++i) svc.add_instance({.character = hero, .clip = 0, .time_offset = i * 0.1});
//   for (;;) {
//     svc.advance(1.0 / 60);
//     svc.skin(crowdskin::Method::kDlb);          // asynchronous: poses, uploads and kernels enqueued
//     const float* v = svc.vertices(42);           // waits for that batch; mapped, not copied
//     ...or hand svc.outputs() (cl_mem + cl_event per batch) to the renderer
//   }
//
// Output: per instance, its vertices in part order, each position xyz, normal xyz (and tangent xyzw
// with ServiceOptions::tangents), float32, in world space (the instance's root transform applied).
// ServiceOptions::format picks a smaller vertex (kernels/abi.h): Format::kOct16 (float32 position,
// octahedral snorm16 normal, 16 bytes) or Format::kF16 (half position and normal, 12 bytes; half
// keeps 11 bits, so place crowds near the origin or camera), neither with tangents;
// cs::skin::decode_vertex() reads any of them back.
// With Layout::kVertexMajor the batch buffers hold lanes instead (see kernels/abi.h) and vertices()
// is not available.
//
// Thread-safety: a Service is not thread-safe; call it from one thread (pose evaluation inside
// skin() uses the Service's own worker threads). Pointers from vertices() / previous_vertices() and
// the buffers in outputs() stay valid until the next skin() (previous_*: until the one after).
#pragma once

#include "asset/character.h"
#include "cl/runtime.h"
#include "skin/skinner.h"

#include <CL/opencl.h>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace crowdskin {

using Method = cs::skin::Method;
using Layout = cs::skin::Layout;
using Format = cs::skin::Format;

struct ServiceOptions {
  std::string device;             // selector (see `crowdskin devices`); ignored for interop
  // Several devices: the instances of each character are split between them in proportion to their
  // measured throughput (rebalanced after the first frames). Overrides `device` when not empty.
  std::vector<std::string> devices;
  std::size_t memory_cap{0};      // bytes for all device buffers; 0: memory_share of the device's global memory
  double memory_share{0.75};      // per device, when memory_cap is 0 (Services side by side split it)
  unsigned threads{0};            // pose evaluation threads; 0: std::thread::hardware_concurrency()
  bool tangents{false};           // also skin tangents (characters must have them)
  bool keep_previous{false};      // keep the previous frame's output (motion vectors)
  Layout layout{Layout::kInstanceMajor};
  Format format{Format::kF32};    // vertex format of the output (f32 only with tangents)
  std::uint32_t max_batch{0};     // cap on instances per batch (0: as large as memory allows)
};

struct InstanceDesc {
  int character{0};
  int clip{0};                    // -1: the rest pose; a clip the character does not have is an error
  double time_offset{0};          // seconds added to the service time
  double speed{1};                // playback speed
  bool loop{true};                // loop the clip, else clamp at its ends
  glm::dmat4 root{1.0};           // world placement
  std::vector<glm::dmat3> proportions;  // per palette joint local scale (Method::kDlbScale); empty: none
};

struct Bounds {
  glm::vec3 min{0.f}, max{0.f};
};

struct FrameStats {
  double pose_ms{0};    // host time evaluating poses and writing palettes
  double kernel_ms{0};  // device time of the frame's kernels (profiling events)
  double wall_ms{0};    // skin() until every batch is done (set by finish())
  std::size_t batches{0};
};

// One batch of a frame's results.
struct BatchOutput {
  int character{0};
  std::vector<int> instances;  // instance ids, in lane order
  cl_mem buffer{nullptr};      // the batch's output (owned by the Service)
  cl_event done{nullptr};      // completes when the kernel has written it
};

class Service {
 public:
  explicit Service(const ServiceOptions& options = {});
  Service(cl_context context, cl_command_queue queue, const ServiceOptions& options = {});  // interop
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  int add_character(cs::asset::Character c);            // returns the character id
  // Floats between consecutive instances of `character` in the (instance-major) output: its vertex
  // count times stream_floats(), rounded up to an odd number of 16-float (64-byte) lines: every
  // instance 64-byte aligned, and the kernels' 16 interleaved store streams off the same banks.
  std::size_t instance_stride(int character) const;
  // Have the kernels write `character`'s results into caller memory: its k-th instance (in the order
  // added) at memory + k * instance_stride(character). `memory` must be 64-byte aligned, hold
  // instances x instance_stride floats and stay valid while the Service uses it. On devices that
  // share host memory (PoCL) the kernels write there directly (CL_MEM_USE_HOST_PTR, no copy); after
  // finish() the memory holds the frame. Not with keep_previous or the vertex-major layout. nullptr
  // goes back to the Service's own buffers. Throws std::invalid_argument.
  void set_output_memory(int character, float* memory, std::size_t floats);
  // Returns the instance id; throws std::invalid_argument for an unknown character or clip, or
  // proportions of another joint count.
  int add_instance(const InstanceDesc& d);
  // Removes an instance: its id is never given again, the other ids stay, and the next skin()
  // repacks its character's batches (results of the removed frame are not readable until then).
  // Throws std::out_of_range for an id that does not exist or was removed, std::invalid_argument
  // while its character writes into caller memory (set_output_memory).
  void remove_instance(int id);
  // Changes an instance from the next skin() on: root, clip, time offset, speed, loop, proportions
  // (the character stays). Throws as add_instance, and std::out_of_range for an unknown id.
  void set_instance(int id, const InstanceDesc& d);
  const InstanceDesc& instance(int id) const;  // as added or last set
  std::size_t instance_count() const;          // instances added and not removed
  std::uint32_t vertex_count(int character) const;
  std::uint32_t stream_floats() const;

  void set_time(double t);
  void advance(double dt);
  double time() const;

  // Evaluates every instance at time(), uploads the palettes and enqueues the kernels, overlapping
  // the host work of one batch with the kernels of the previous one. Returns without waiting.
  FrameStats skin(Method method);
  // Waits for the frame and completes its stats (kernel and wall time).
  FrameStats finish();

  const std::vector<BatchOutput>& outputs() const;
  const float* vertices(int instance);           // waits for the instance's batch
  const float* previous_vertices(int instance);  // needs keep_previous; nullptr before the second frame
  Bounds bounds(int instance);                   // of the skinned positions (waits)

  const cs::cl::DeviceInfo& device() const;  // the first device
  // Per device: its name, the instances it skinned in the last frame and its measured throughput.
  struct DeviceShare {
    std::string name;
    std::size_t instances{0};
    double vertices_per_s{0};
  };
  std::vector<DeviceShare> device_shares() const;
  // How the instances were packed into batches in the last frame (per character: batch sizes), and
  // how many times an allocation failure made the Service halve its batches.
  std::vector<std::vector<std::uint32_t>> batch_sizes() const;
  int allocation_retries() const;
  // How the dual quaternion methods treated each character's scale in the last frame
  // (skin/scale_split.h): the most general path of its batches and why (the joint that decided it),
  // and the first joint whose matrix was singular (a zero scale; "" if none). LBS: kRigid, "lbs".
  struct ScaleReport {
    cs::skin::ScalePath path{cs::skin::ScalePath::kRigid};
    std::string reason;
    std::string singular_joint;
  };
  std::vector<ScaleReport> scale_paths() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace crowdskin
