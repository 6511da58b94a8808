// crowdskin: skin crowds of animated characters on an OpenCL device every frame.
//
//   #include <crowdskin/crowdskin.h>
//
//   crowdskin::Service svc;                                      // the first CPU device (PoCL)
//   const int walker = svc.add_character(crowdskin::default_model());  // or a .glb / .gltf path
//   for (int i = 0; i < 1000; ++i) {
//     crowdskin::InstanceDesc d;
//     d.character = walker;
//     d.time_offset = i * 0.1;
//     d.root = crowdskin::Mat4::translation(i % 25, 0, i / 25);
//     svc.add_instance(d);
//   }
//   for (;;) {
//     svc.advance(1.0 / 60);
//     svc.skin();                      // asynchronous: poses, uploads and kernels enqueued
//     const float* v = svc.vertices(42);  // waits for that instance's batch; mapped, not copied
//     // ...or hand svc.outputs() (a cl_mem and a cl_event per batch) to the renderer
//   }
//
// This header is the whole public interface: C++17, the standard library and nothing else (no
// OpenCL, GLM or crowdskin header; the OpenCL handles are declared below as CL/cl.h declares them).
// Link crowdskin::crowdskin (CMake: find_package(crowdskin CONFIG)) or `pkg-config crowdskin`.
//
// Output: per instance, its vertices in the mesh's order, each position xyz, normal xyz (and tangent
// xyzw with ServiceOptions::tangents), float32, in world space (the instance's root transform
// applied). ServiceOptions::format picks a smaller vertex: Format::kOct16 (float32 position,
// octahedral snorm16 normal, 16 bytes) or Format::kF16 (half position and normal, 12 bytes; half
// keeps 11 bits, so place crowds near the origin or camera), neither with tangents; decode_vertex()
// reads any of them back. With Layout::kVertexMajor the batch buffers hold lanes of 16 instances
// instead and vertices() is not available.
//
// Errors: calls with bad arguments throw std::invalid_argument (an unknown character or clip, a
// span too short) or std::out_of_range (an unknown or removed instance id), with a message naming
// the call, the id and what is wrong; OpenCL failures throw std::runtime_error naming the OpenCL
// error. skin() throws MemoryLimitError when the crowd's buffers would pass ServiceOptions::memory_cap,
// and std::range_error naming the instance, time, joint and vertex when a pose would carry vertices
// past 1e30 from the origin (or scale a joint past 1e15), where the kernels' float arithmetic would
// give Inf or NaN: finite input gives finite output or an error. Nothing is clamped silently.
//
// Thread-safety: a Service is not thread-safe; call it from one thread (pose evaluation inside
// skin() uses the Service's own worker threads). Pointers from vertices() / previous_vertices() and
// the buffers in outputs() stay valid until the next skin() (previous_*: until the one after).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>  // what the calls throw
#include <string>
#include <vector>

// The OpenCL handles, exactly as CL/cl.h declares them (repeating a typedef is allowed in C++).
typedef struct _cl_context* cl_context;
typedef struct _cl_command_queue* cl_command_queue;
typedef struct _cl_mem* cl_mem;
typedef struct _cl_event* cl_event;

namespace crowdskin {

// The library's version, "MAJOR.MINOR.PATCH" (the CMake project's version).
const char* version();
// Where the bundled characters are: $CROWDSKIN_ASSETS if set, else share/crowdskin/assets under the
// installed prefix, else the source tree's assets/ (a build that is not installed).
std::string assets_dir();
// The bundled default character (a walking crowd character with one clip), a .glb path.
std::string default_model();

// Skinning methods (Kavan et al. 2008): linear blend skinning, dual quaternion linear blending with
// per-vertex antipodality, with signs precomputed against the parent joint, and two-phase DLB with
// per-instance proportion scales (InstanceDesc::proportions).
enum class Method : int { kLbs, kDlb, kDlbPrecomputed, kDlbScale };
// Output layouts: each instance's vertices contiguous (what engines want), or lanes of 16 instances.
enum class Layout : int { kInstanceMajor = 0, kVertexMajor = 1 };
// Output vertex formats (see the top of this file).
enum class Format : int { kF32 = 0, kOct16 = 1, kF16 = 2 };
// How the dual quaternion methods carry a rig's scale, cheapest first: none, one scale every joint
// shares, uniform scales per joint, any scale or shear (two-phase).
enum class ScalePath : int { kRigid = 0, kShared = 1, kUniform = 2, kGeneral = 3 };

// "lbs", "dlb", "dlb-precomputed", "dlb-scale": the names the command line uses.
const char* to_string(Method m);

// m[N * column + row] = a[column][row]: Mat4::from and Mat3::from.
template <int N, class M> void columns_from(const M& a, double* m) {
  for (int c = 0; c < N; ++c)
    for (int r = 0; r < N; ++r) m[N * c + r] = double(a[c][r]);
}

// A 4x4 affine transform in double precision, column-major (m[4 * column + row]), as GLM, glTF and
// OpenGL store it; the identity by default.
struct Mat4 {
  double m[16]{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  static Mat4 translation(double x, double y, double z) {
    Mat4 t;
    t.m[12] = x;
    t.m[13] = y;
    t.m[14] = z;
    return t;
  }
  // From any matrix type indexed a[column][row] (glm::mat4, glm::dmat4, ...).
  template <class M> static Mat4 from(const M& a) {
    Mat4 t;
    columns_from<4>(a, t.m);
    return t;
  }
};
// A 3x3 linear transform, column-major (m[3 * column + row]); the identity by default.
struct Mat3 {
  double m[9]{1, 0, 0, 0, 1, 0, 0, 0, 1};
  static Mat3 scale(double x, double y, double z) {
    Mat3 t;
    t.m[0] = x;
    t.m[4] = y;
    t.m[8] = z;
    return t;
  }
  template <class M> static Mat3 from(const M& a) {
    Mat3 t;
    columns_from<3>(a, t.m);
    return t;
  }
};

// Axis-aligned bounds of skinned positions.
struct Bounds {
  float min[3]{0, 0, 0}, max[3]{0, 0, 0};
};

// One output vertex read back from its words in any Format.
struct Vertex {
  float position[3]{0, 0, 0}, normal[3]{0, 0, 0};
};
Vertex decode_vertex(Format f, const float* words);

// The OpenCL device a Service runs on.
struct DeviceInfo {
  std::string name, vendor, type;  // type: "CPU", "GPU", "ACCELERATOR", ...
  std::string version;             // CL_DEVICE_VERSION
  std::uint32_t compute_units{0};
  std::uint64_t global_mem_bytes{0};
  bool host_unified_memory{false};  // shares host memory (CPU devices): outputs are mapped in place
};

inline constexpr unsigned kMaxThreads = 1024;                          // ServiceOptions::threads
inline constexpr std::size_t kMaxMemoryCap = std::size_t(1) << 56;    // ServiceOptions::memory_cap (64 PiB)

struct ServiceOptions {
  std::string device;             // selector (see `crowdskin devices`); ignored for interop
  // Several devices: the instances of each character are split between them in proportion to their
  // measured throughput (rebalanced after the first frames). Overrides `device` when not empty.
  std::vector<std::string> devices;
  // The most the Service's buffers may take, in bytes, all devices together: the batches' palettes,
  // row lists and outputs (on devices that share host memory these are the mapped host memory
  // vertices() returns), host staging copies of the palettes, and the rest meshes. skin() throws
  // MemoryLimitError, saying how much the crowd needs, when they would take more. 0: memory_share of
  // each device's global memory.
  std::size_t memory_cap{0};       // at most kMaxMemoryCap (std::invalid_argument beyond)
  double memory_share{0.75};      // per device, when memory_cap is 0 (Services side by side split it)
  unsigned threads{0};            // pose evaluation threads, at most kMaxThreads; 0: std::thread::hardware_concurrency()
  bool tangents{false};           // also skin tangents (characters must have them)
  bool keep_previous{false};      // keep the previous frame's output (motion vectors)
  Layout layout{Layout::kInstanceMajor};
  Format format{Format::kF32};    // vertex format of the output (f32 only with tangents)
  std::uint32_t max_batch{0};     // cap on instances per batch (0: as large as memory allows)
};

// One clip of a blend (InstanceDesc::layers): played at time_offset + speed * time(), weighted by
// `weight` times, per joint, joint_weights[j] (a mask: one entry in [0, 1] per joint, in the order
// of joint_count(); empty: 1 for every joint).
struct ClipLayer {
  int clip{0};
  double weight{1};  // >= 0; the layers' weights must sum to more than 0
  double time_offset{0};
  double speed{1};
  bool loop{true};
  std::vector<float> joint_weights;
};

// One instance of a character: what it plays and where it stands.
struct InstanceDesc {
  int character{0};
  int clip{0};                    // -1: the rest pose; a clip the character does not have is an error
  double time_offset{0};          // seconds added to the service time
  double speed{1};                // playback speed
  bool loop{true};                // loop the clip, else clamp at its ends
  Mat4 root;                      // world placement
  std::vector<Mat3> proportions;  // per joint local scale (Method::kDlbScale); empty: none
  // Not empty: the instance plays these clips blended in local space instead of `clip` (and its
  // time_offset, speed and loop), as ozz-animation's BlendingJob does: per joint, translations and
  // scales are weighted means, rotations the normalised weighted sum with each quaternion on the
  // shortest path; a joint whose weights are all 0 keeps its rest transform.
  std::vector<ClipLayer> layers;
};

// skin() could not plan the crowd's buffers within ServiceOptions::memory_cap (or memory_share): the
// message says how much the crowd needs, of what, and how much is allowed.
struct MemoryLimitError : std::runtime_error {
  MemoryLimitError(const std::string& what, std::size_t needed_bytes, std::size_t allowed_bytes)
      : std::runtime_error(what), needed(needed_bytes), allowed(allowed_bytes) {}
  std::size_t needed, allowed;
};

struct FrameStats {
  double pose_ms{0};    // host time evaluating poses and writing palettes
  double kernel_ms{0};  // device time of the frame's kernels (profiling events)
  double wall_ms{0};    // skin() until every batch is done (set by finish())
  std::size_t batches{0};
  std::size_t launches{0};  // kernel launches: one per device arena and kernel variant, whatever the characters
};

// One batch of a frame's results: a buffer with a row (instance_stride floats) per instance of a
// range of the character's instances, at one LOD. The frame's kernel wrote the rows of `skinned`
// only; the others keep what they held (invisible instances, instances at another LOD).
struct BatchOutput {
  int character{0};
  int lod{0};
  std::vector<int> instances;  // instance ids, one per row, in row order (vertex-major: per lane, this LOD's only)
  std::vector<int> skinned;    // the ids whose rows this frame wrote
  cl_mem buffer{nullptr};      // the batch's output (owned by the Service; may be a sub-buffer of a larger device buffer)
  cl_event done{nullptr};      // completes when the kernel has written it (nullptr: no kernel this frame)
};

class Service {
 public:
  explicit Service(const ServiceOptions& options = {});
  // Interop: run on the caller's context and (in-order) queue.
  Service(cl_context context, cl_command_queue queue, const ServiceOptions& options = {});
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Loads a character (a .glb / .gltf file, or "synthetic:V,J,K": V vertices, J joints, K influences)
  // and returns its id. Mesh nodes named for LODs as exporters name them ("Body_LOD0",
  // "Body_LOD1", ...) become its LODs. Throws std::runtime_error naming the file and the element for
  // a bad model.
  int add_character(const std::string& model);
  // A character with several meshes of one skeleton, LOD 0 (the finest) first; LOD 0's file gives
  // the skeleton and the clips, the others must have the same joints, by name, in order, with the
  // same bind pose. Throws std::invalid_argument for an empty list or a LOD of another skeleton.
  int add_character(const std::vector<std::string>& lods);
  std::uint32_t lod_count(int character) const;
  // The camera distances at which `character`'s instances switch LOD: lod_count - 1 ascending
  // distances; an instance whose root is nearer the camera than distances[k] is skinned at LOD k
  // at most, the farthest at the last LOD (until set: every instance at LOD 0). Takes effect at the
  // next skin(); may change every frame.
  // Throws std::invalid_argument for another count or distances that are not ascending.
  void set_lod_distances(int character, const std::vector<double>& distances);
  void set_camera(double x, double y, double z);  // for the LOD choice (the origin by default)
  // Pin an instance to a LOD (-1: chosen from the camera again).
  void set_lod(int id, int lod);
  // The LOD an instance's output is at: the one it was last skinned at (vertices() reads there).
  int lod(int id) const;
  // Floats between consecutive instances of `character` in the (instance-major) output: its vertex
  // count times stream_floats(), rounded up to an odd number of 16-float (64-byte) lines: every
  // instance 64-byte aligned, and the kernels' 16 interleaved store streams off the same banks.
  std::size_t instance_stride(int character, int lod = 0) const;
  // Have the kernels write `character`'s results (at `lod`) into caller memory: its k-th instance (in
  // the order added) at memory + k * instance_stride(character, lod). `memory` must be 64-byte aligned, hold
  // instances x instance_stride floats and stay valid while the Service uses it. On devices that
  // share host memory (PoCL) the kernels write there directly (no copy); after finish() the memory
  // holds the frame. Not with keep_previous or the vertex-major layout. nullptr goes back to the
  // Service's own buffers. Throws std::invalid_argument.
  void set_output_memory(int character, float* memory, std::size_t floats, int lod = 0);
  // Returns the instance id; throws std::invalid_argument for an unknown character or clip,
  // proportions of another joint count, a root, time offset or speed that is not finite, or layers
  // whose weights are not >= 0 with a positive sum or whose joint weights are not one per joint in
  // [0, 1].
  int add_instance(const InstanceDesc& d);
  // Removes an instance: its id is never given again, the other ids stay, and the next skin()
  // repacks its character's batches (results of the removed frame are not readable until then).
  // Throws std::out_of_range for an id that does not exist or was removed, std::invalid_argument
  // while its character writes into caller memory (set_output_memory).
  void remove_instance(int id);
  // Changes an instance from the next skin() on: root, clip, time offset, speed, loop, proportions,
  // layers (the character stays; a cross-fade in progress ends). Throws as add_instance, and
  // std::out_of_range for an unknown id.
  void set_instance(int id, const InstanceDesc& d);
  // Moves an instance (its root transform) from the next skin() on, leaving what it plays, and any
  // cross-fade, as they are: what an engine calls every frame for every moving agent.
  void set_root(int id, const Mat4& root);
  const InstanceDesc& instance(int id) const;  // as added or last set
  // Blends from what the instance plays now (its clip or layers) to `clip`, started now and played
  // at speed 1, looping, over `seconds`: the new clip's weight rises linearly from 0 to 1 while the
  // current layers' fall. At the end the instance plays `clip` alone (instance() says so). A
  // set_instance() cancels the fade. Throws as set_instance, and for seconds that are not > 0.
  void cross_fade(int id, int clip, double seconds);
  // The same to any layer (its time_offset and speed as in InstanceDesc, against time()).
  void cross_fade(int id, const ClipLayer& to, double seconds);

  // Engine-fed poses (ozz-animation's SkinningJob style): the engine's own animation system hands
  // per joint (joint_count(character) of them, in that order) either model-space matrices G_j
  // (column-major 4x4 floats, the joint's transform in the character's model space: the Service
  // skins with root * G_j * IBM_j) or local transforms (10 floats each: translation xyz, rotation
  // quaternion xyzw, scale xyz; the joint's transform relative to its parent node, the other nodes
  // at rest). `stride_bytes` between joints (0: packed). The pose is copied, holds from the next
  // skin() until replaced or cleared, and replaces the clips; the Service builds the palettes (signs,
  // scale paths) and skins as for a clip. Throws std::invalid_argument for a span shorter than the
  // joints, a stride shorter than an element, non-finite values or a zero quaternion.
  void set_pose_matrices(int id, const float* matrices, std::size_t count, std::size_t stride_bytes = 0);
  void set_pose_locals(int id, const float* trs, std::size_t count, std::size_t stride_bytes = 0);
  void clear_pose(int id);  // back to the clips

  // Visibility: an invisible instance is neither posed nor skinned, and its output keeps the last
  // frame it was skinned at (also after the Service repacks its batches: it is then skinned once
  // more at the time of that frame). Visible by default.
  void set_visible(int id, bool visible);
  bool visible(int id) const;
  std::size_t instance_count() const;          // instances added and not removed
  std::uint32_t vertex_count(int character, int lod = 0) const;
  std::uint32_t joint_count(int character) const;      // palette joints (the skin's joints, in order)
  std::vector<std::string> clip_names(int character) const;  // its clips, by index
  std::uint32_t stream_floats() const;                 // floats per output vertex

  // The service clock (seconds) that clips are played against: set it, or advance it per frame. A
  // time (or a step) that would leave the clock NaN or infinite throws std::invalid_argument and
  // leaves the clock as it was.
  void set_time(double t);
  void advance(double dt);
  double time() const;

  // The method skin() uses for a character (each character has its own; kDlb until set). Changing
  // it replans that character's buffers at the next skin().
  void set_method(int character, Method method);
  Method method(int character) const;

  // Evaluates every instance at time(), uploads the palettes and enqueues the kernels, each
  // character with its method, overlapping the host work of one batch with the kernels of the
  // previous one. Returns without waiting.
  FrameStats skin();
  // set_method(c, method) for every character, then skin().
  FrameStats skin(Method method);
  // Waits for the frame and completes its stats (kernel and wall time).
  FrameStats finish();

  // The last skin()'s batches, one per buffer (see BatchOutput); valid until the next skin().
  const std::vector<BatchOutput>& outputs() const;
  // The instance's last skinned output (at lod(instance)): waits for its batch. Throws
  // std::logic_error before it was ever skinned.
  const float* vertices(int instance);
  // The output of the frame before that, when the instance was skinned in both (keep_previous;
  // nullptr otherwise).
  const float* previous_vertices(int instance);
  Bounds bounds(int instance);                   // of the skinned positions (waits)

  DeviceInfo device() const;  // the first device (of ServiceOptions::devices)
  // Per device: its name, the instances it skinned in the last frame and its measured throughput.
  struct DeviceShare {
    std::string name;
    std::size_t instances{0};
    double vertices_per_s{0};
  };
  std::vector<DeviceShare> device_shares() const;
  // How the instances were packed into batches in the last frame (per character: batch sizes, LOD 0's
  // first, then LOD 1's, ...), and
  // how many times an allocation failure made the Service halve its batches.
  std::vector<std::vector<std::uint32_t>> batch_sizes() const;
  int allocation_retries() const;
  // Memory: the bytes of buffers the Service holds (as planned by the last skin()), the most it may
  // hold (ServiceOptions::memory_cap, or memory_share of its devices' global memory), and what one
  // more instance of `character` takes with its method now (every LOD: palettes, rows, outputs): a
  // caller that must stay under the limit skins limit / instance_bytes instances at a time.
  std::size_t memory_used() const;
  std::size_t memory_limit() const;
  std::size_t instance_bytes(int character) const;
  // The bytes the Service holds without instances: every character's rest meshes on every device.
  std::size_t rest_bytes() const;
  // A crowd too large for the memory limit in groups: how many instances of each character
  // characters[k] to hold at once (at most instances[k]; whole tiles of 16), the same number of groups
  // for all, the fewest that fit; instances[k] each when the crowd fits. Throws MemoryLimitError when
  // not even 16 of each fit, saying what they need; std::invalid_argument for an unknown character
  // or lists of different lengths.
  std::vector<std::uint32_t> group_sizes(const std::vector<int>& characters, const std::vector<std::uint32_t>& instances) const;
  // How the dual quaternion methods treated each character's scale in the last frame: the most
  // general path of its batches and why (the joint that decided it), and the first joint whose
  // matrix was singular (a zero scale; "" if none). LBS: kRigid, "lbs".
  struct ScaleReport {
    ScalePath path{ScalePath::kRigid};
    std::string reason;
    std::string singular_joint;
  };
  std::vector<ScaleReport> scale_paths() const;

 private:
  friend struct ServiceAccess;  // the library's own tools and tests (not part of this interface)
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace crowdskin
