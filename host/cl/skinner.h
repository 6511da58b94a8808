// Skinning one character's instances on an OpenCL device with the kernels of kernels/skin.cl.
//
// Rest data and palettes use the layouts of kernels/abi.h. A Skinner uploads a character's rest data
// once; each enqueue skins a whole batch of instances with one kernel launch. Not thread-safe (it
// shares the Runtime's queue).
#pragma once

#include "anim/scale_split.h"
#include "asset/character.h"
#include "cl/runtime.h"
#include "dq/dq.h"
#include "ref/mesh.h"

#include "kernels/abi.h"

#include <cstddef>
#include <cstdint>
#include <map>
#include <tuple>
#include <string>
#include <span>
#include <vector>

namespace cs::cl {

enum class Method { kLbs, kDlb, kDlbPrecomputed, kDlbScale };
inline constexpr Method kAllMethods[] = {Method::kLbs, Method::kDlb, Method::kDlbPrecomputed, Method::kDlbScale};
const char* method_name(Method m);  // "lbs", "dlb", "dlb-precomputed", "dlb-scale"
// Parses a method name; throws std::invalid_argument listing the valid names.
Method parse_method(const std::string& s);
using anim::ScalePath;
// Floats per joint in the palette: 12 (LBS), 20 (two-phase, dlb-scale); DLB and dlb-precomputed by
// the palette's scale path (anim/scale_split.h): 8 rigid and shared, 12 uniform (dq + s, (1 - s) c),
// 20 general (the two-phase layout: scale/shear rows, then the dq).
std::uint32_t palette_components(Method m, ScalePath path = ScalePath::kRigid);
// Palette entries per instance: the joints, and for the shared path one more (the last) holding
// the instance's scale in its first component.
std::uint32_t palette_entries(Method m, ScalePath path, std::uint32_t joints);
// The most a method's palette may need per joint (buffers are planned with it).
std::uint32_t max_palette_components(Method m);
// The path a method's kernels take for a palette of `path`: LBS has none (kRigid), dlb-scale is
// always kGeneral.
ScalePath kernel_path(Method m, ScalePath path);
// The kernel for a method and path: skin_lbs, skin_dlb[_precomputed][_shared|_uniform], skin_dlb_scale[_precomputed].
std::string kernel_name(Method m, ScalePath path);

enum class Layout {
  kInstanceMajor = CS_LAYOUT_INSTANCE_MAJOR,  // each instance's vertices contiguous (what engines want)
  kVertexMajor = CS_LAYOUT_VERTEX_MAJOR,      // lanes: out[(v * S + k) * stride + i]
};
const char* layout_name(Layout l);

enum class Format {
  kF32 = CS_FORMAT_F32,      // position, normal (tangent) as float32: 24 (40) bytes per vertex
  kOct16 = CS_FORMAT_OCT16,  // float32 position + octahedral snorm16 normal: 16 bytes, no tangents
  kF16 = CS_FORMAT_F16,      // position + normal as IEEE half: 12 bytes, no tangents
};
const char* format_name(Format f);
Format parse_format(const std::string& s);  // "f32" | "oct16" | "f16"; throws std::invalid_argument
// Floats (32-bit words) per vertex in a format.
inline std::uint32_t stream_floats(Format f, bool tangents) {
  return f == Format::kOct16 ? CS_STREAM_FLOATS_OCT16
         : f == Format::kF16 ? CS_STREAM_FLOATS_F16
         : tangents          ? CS_STREAM_FLOATS_TANGENTS
                             : CS_STREAM_FLOATS;
}
// Decodes an oct16 word back to a unit normal.
glm::vec3 decode_oct16(float word);
// Position and normal of one vertex from its stream_floats(f, ...) words, in any format.
struct DecodedVertex {
  glm::vec3 position, normal;
};
DecodedVertex decode_vertex(Format f, const float* words);

// Rest data in the kernel layout. Influence slots: 4 (every vertex has at most 4) or 8.
struct RestData {
  std::uint32_t vertex_count{0};
  std::uint32_t slots{4};
  bool has_tangents{false};
  std::vector<float> geom;       // vertex_count * CS_GEOM_FLOATS
  std::vector<float> tangents;   // vertex_count * 4, empty without tangents
  std::vector<std::uint16_t> joints;
  std::vector<float> weights;
  // weights / slot 0's weight, with slot 0 holding that weight itself (all 0 where slot 0 is 0): the
  // DLB kernels' weights (abi.h), written by pack_rest with the thresholds in geom.
  std::vector<float> relative_weights;
};

// Packs a reference mesh. Its influences must be sorted by |w| descending (slot 0 the heaviest; see
// sort_by_magnitude); throws std::invalid_argument naming the first vertex that is not.
RestData pack_rest(const ref::Mesh& mesh);
// Packs a loaded character (its weights are positive and already sorted).
RestData pack_rest(const asset::Character& c);
// Sorts each vertex's influences by |w| descending (stable), the order the kernels need.
void sort_by_magnitude(ref::Mesh& mesh);

// The lanes of a batch of `instances`: rounded up to CS_LANES (the palette_stride of abi.h).
std::uint32_t palette_stride(std::uint32_t instances);

// Where palette element (joint j, component c, instance i) lives in a batch's tiled palette.
inline std::size_t palette_index(std::uint32_t j, std::uint32_t c, std::uint32_t i, std::uint32_t components, std::uint32_t joints) {
  return ((std::size_t(i / CS_LANES) * joints + j) * components + c) * CS_LANES + i % CS_LANES;
}
// Floats from one instance's output to the next (instance-major): V * S rounded up to an odd number
// of 64-byte lines. Whole lines keep every instance 64-byte aligned for the streaming stores; an odd
// count of them keeps a work-item's 16 interleaved store streams off the same memory banks. Measured
// (16 streams of non-temporal stores, 2 threads): 31 GB/s at 1876 lines apart, 42 at 1877, as fast as
// one contiguous stream; every even count tried (1876-1880, 1920, 1892, 1940) gave 31-32.
inline std::size_t instance_stride(std::uint32_t V, std::uint32_t S) {
  const std::size_t lines = (std::size_t(V) * S + 15) / 16;
  return (lines | 1) * 16;
}
// Where output float k of vertex v of instance i lives (V vertices, S floats per vertex).
inline std::size_t output_index(Layout layout, std::uint32_t i, std::uint32_t v, std::uint32_t k, std::uint32_t V, std::uint32_t S) {
  return layout == Layout::kInstanceMajor ? std::size_t(i) * instance_stride(V, S) + std::size_t(v) * S + k
                                          : ((std::size_t(i / CS_LANES) * V + v) * S + k) * CS_LANES + i % CS_LANES;
}

// One instance's palette in double precision. LBS: `matrices` are C_j. The dual quaternion methods
// (anim/scale_split.h): `dqs` are the rigid parts X_j (signs used as given), and by `path`: nothing
// more (rigid), `shared` the one scale of every joint about the origin (shared), `uniform`
// (s_j, (1 - s_j) c_j) per joint, or `matrices` the scale/shear phases P_j (general; always for
// dlb-scale, whose P_j and X_j are the paper's C'_j and C''_j).
struct InstancePalette {
  std::vector<glm::dmat4> matrices;
  std::vector<dq::dualquatd> dqs;
  std::vector<glm::dvec4> uniform;
  double shared{1.0};
  ScalePath path{ScalePath::kRigid};
  int deciding_joint{-1};       // the joint that set `path` (-1: rigid), and its split
  anim::JointSplit deciding;
  int singular_joint{-1};       // the first joint with a singular matrix, -1 if none
  // The scale phase of joint j as a matrix, whatever the path (identity when rigid).
  glm::dmat4 scale_matrix(std::size_t j) const;
};
// The path a batch of palettes takes: the most general of its instances' (kernel_path of it).
ScalePath batch_path(Method method, std::span<const InstancePalette> instances);
// Packs per-instance palettes into the kernel layout for `method` and `path` (at least
// batch_path(method, instances); lanes of a lower path are promoted: s = 1, o = 0, or [s I | o]),
// with `stride` (>= instances); padding lanes repeat instance 0. Throws std::invalid_argument on
// missing or uneven palettes, or a path below an instance's.
std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride, ScalePath path);
// As above, with path = batch_path(method, instances).
std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride);
// Writes the palettes of consecutive lanes lane, lane + 1, ... (p[0] into `lane`) into a batch
// palette at `out` (kernel layout of `method` and `path`). They must lie in one tile of CS_LANES lanes:
// a whole tile is then written row by row, each row of CS_LANES floats once, instead of one float per
// row and instance. Throws std::invalid_argument when the lanes cross a tile, the palettes differ in
// size or one needs a more general path than `path`.
void write_lanes(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, float* out);

// Lanes (instances) one work-item of the skinning kernels takes: its vector width (kernels/skin.cl's
// CS_VEC), 16 (float16) on every device, or 8 (float8) with CROWDSKIN_KERNEL_LANES=8 (16 also
// accepted; any other value is an error). Palettes and vertex-major output keep their blocks of
// CS_LANES (16) either way. float8 was measured where it should win, AVX2 without AVX-512 (AMD EPYC
// Zen 2: a float16 value takes two registers and the DLB loop spills, 31 instructions per skinned
// vertex against 26 for float8), and it did not: DLB 1.01x, LBS 0.93x (docs/PERFORMANCE.md).
std::uint32_t kernel_lanes();

class Skinner {
 public:
  Skinner(Runtime& rt, const RestData& rest);

  std::uint32_t vertex_count() const { return rest_.vertex_count; }
  bool has_tangents() const { return rest_.has_tangents; }
  std::uint32_t stream_floats(bool tangents, Format f = Format::kF32) const { return cl::stream_floats(f, tangents); }
  // Floats of output for a batch.
  std::size_t output_floats(Layout layout, std::uint32_t instances, std::uint32_t stride, bool tangents, Format f = Format::kF32) const;

  // Skins `instances` instances whose palettes are in `palette` (kernel layout, `stride`), writing
  // `out`. tangents requires rest tangents. Throws std::invalid_argument for bad sizes and ClError.
  // `path` picks the kernel of the dual quaternion methods (kernel_path; the palette must be packed
  // for it).
  ::cl::Event enqueue(Method method, Layout layout, const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances,
                      std::uint32_t stride, const ::cl::Buffer& out, bool tangents, const std::vector<::cl::Event>* wait = nullptr,
                      Format format = Format::kF32, ScalePath path = ScalePath::kRigid);

  // Convenience for tools and tests: uploads `palette`, skins, reads the result back. Checks the
  // sizes against CL_DEVICE_MAX_MEM_ALLOC_SIZE first and throws ClError (CL_INVALID_BUFFER_SIZE)
  // naming the batch when one does not fit. kernel_ms gets the kernel's profiled time.
  std::vector<float> skin(Method method, Layout layout, const std::vector<float>& palette, std::uint32_t instances,
                          std::uint32_t stride, bool tangents, double* kernel_ms = nullptr, Format format = Format::kF32,
                          ScalePath path = ScalePath::kRigid);

  // The compiled kernel for a variant (programs are cached by the Runtime).
  ::cl::Kernel kernel(Method method, Layout layout, Format format, bool tangents, ScalePath path = ScalePath::kRigid);
  // The lanes per work-item of this Skinner's kernels: kernel_lanes(), read when the first kernel is
  // built (so a tool may set CROWDSKIN_KERNEL_LANES per Skinner, as CROWDSKIN_KERNEL_DIR); 0 before.
  std::uint32_t lanes() const { return lanes_; }

  // DLB with per-vertex antipodality in the scalar style of PoCL's implicit vectoriser
  // (kernels/skin_implicit.cl): one work-item per (vertex, instance), vertex-major output, positions
  // and normals as float32. The benchmarks' comparison for the explicit float16 kernels; same
  // arguments and output as enqueue(Method::kDlb, Layout::kVertexMajor, ...).
  ::cl::Event enqueue_implicit_dlb(const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances, std::uint32_t stride,
                                   const ::cl::Buffer& out);

 private:
  Runtime& rt_;
  RestData rest_;
  ::cl::Buffer geom_, tangents_, joints_, weights_, relative_weights_;
  std::map<std::tuple<int, int, int, bool, int>, ::cl::Kernel> kernels_;
  ::cl::Kernel implicit_;
  std::uint32_t lanes_{0};
  cs_skin_params params(std::uint32_t joints, std::uint32_t instances, std::uint32_t stride, bool tangents, Format format) const;
  // The buffers, arguments 0-5; `weights` is weights_ or relative_weights_ (the DLB kernels).
  void set_args(::cl::Kernel& k, const ::cl::Buffer& weights, const ::cl::Buffer& palette, const ::cl::Buffer& out);
};

}  // namespace cs::cl
