// The skinning contract between the host and the kernels: the methods, output layouts, vertex
// formats and scale paths with their names (one table each), and the buffer layouts of
// kernels/abi.h (whose index formulas both sides compile).
#pragma once

#include "crowdskin/crowdskin.h"
#include "kernels/abi.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cs::skin {

// The enums are the public interface's (include/crowdskin/crowdskin.h); their values are the
// kernels' (abi.h), checked below.
using Method = crowdskin::Method;
using Layout = crowdskin::Layout;
using Format = crowdskin::Format;
// How a dual quaternion method's palette carries the joints' scale (skin/scale_split.h), from the
// cheapest kernel to the most general; ordered, so a batch takes the largest of its instances'.
using ScalePath = crowdskin::ScalePath;
static_assert(int(Layout::kInstanceMajor) == CS_LAYOUT_INSTANCE_MAJOR && int(Layout::kVertexMajor) == CS_LAYOUT_VERTEX_MAJOR);
static_assert(int(Format::kF32) == CS_FORMAT_F32 && int(Format::kOct16) == CS_FORMAT_OCT16 && int(Format::kF16) == CS_FORMAT_F16);

// A value's name, as the CLI, the JSON outputs and the tools spell it.
template <class E> struct Named {
  E value;
  const char* name;
};
inline constexpr std::array<Named<Method>, 4> kMethods{
    {{Method::kLbs, "lbs"}, {Method::kDlb, "dlb"}, {Method::kDlbPrecomputed, "dlb-precomputed"}, {Method::kDlbScale, "dlb-scale"}}};
inline constexpr std::array<Named<Layout>, 2> kLayouts{{{Layout::kInstanceMajor, "instance-major"}, {Layout::kVertexMajor, "vertex-major"}}};
inline constexpr std::array<Named<Format>, 3> kFormats{{{Format::kF32, "f32"}, {Format::kOct16, "oct16"}, {Format::kF16, "f16"}}};
inline constexpr std::array<Named<ScalePath>, 4> kScalePaths{
    {{ScalePath::kRigid, "rigid"}, {ScalePath::kShared, "shared"}, {ScalePath::kUniform, "uniform"}, {ScalePath::kGeneral, "general"}}};

const char* method_name(Method m);
const char* layout_name(Layout l);
const char* format_name(Format f);
const char* scale_path_name(ScalePath p);
// Parse a name; throw std::invalid_argument("unknown method 'x' (use lbs, dlb, dlb-precomputed or dlb-scale)").
Method parse_method(const std::string& s);
// The method a name names, if any (for callers that accept other names too).
std::optional<Method> find_method(const std::string& s);
Layout parse_layout(const std::string& s);
Format parse_format(const std::string& s);
ScalePath parse_scale_path(const std::string& s);
// "a, b, c or d": the names of a table, for messages and usage.
std::string method_names();
std::string layout_names();
std::string format_names();
std::string scale_path_names();
// Every method, in table order.
std::vector<Method> all_methods();

// The path a method's kernels take for a palette of `path`: LBS has none (kRigid), dlb-scale is
// always kGeneral (two-phase).
ScalePath kernel_path(Method m, ScalePath path);
// Floats per joint in the palette of a method on a path (abi.h): 12 LBS; 8 rigid and shared, 12
// uniform, 20 general (two-phase) for the dual quaternion methods.
std::uint32_t palette_components(Method m, ScalePath path = ScalePath::kRigid);
// Palette entries per instance: the joints, and on the shared path one more holding the lane's scale.
std::uint32_t palette_entries(Method m, ScalePath path, std::uint32_t joints);
// The most floats a method's palette may need per instance of `joints` joints, on any path (buffers
// are planned with it).
std::uint32_t max_palette_floats(Method m, std::uint32_t joints);

// Words per vertex in a format (abi.h's S).
std::uint32_t stream_floats(Format f, bool tangents);
// The lanes of a batch of `instances`: rounded up to CS_LANES.
inline std::uint32_t palette_stride(std::uint32_t instances) { return cs_palette_stride(instances); }
// Where palette element (joint j, component c, instance i) lives in a batch's tiled palette.
inline std::size_t palette_index(std::uint32_t j, std::uint32_t c, std::uint32_t i, std::uint32_t components, std::uint32_t joints) {
  return cs_palette_index(j, c, i, components, joints);
}
// Floats from one instance's output to the next (instance-major).
inline std::size_t instance_stride(std::uint32_t V, std::uint32_t S) { return cs_instance_stride(V, S); }
// Where output word k of vertex v of instance i lives (V vertices, S words per vertex).
inline std::size_t output_index(Layout layout, std::uint32_t i, std::uint32_t v, std::uint32_t k, std::uint32_t V, std::uint32_t S) {
  return cs_output_index(cs_u32(layout), i, v, k, V, S);
}
// Output floats of a batch of `instances` in `stride` lanes.
std::size_t output_floats(Layout layout, std::uint32_t vertices, std::uint32_t instances, std::uint32_t stride, std::uint32_t S);

}  // namespace cs::skin
