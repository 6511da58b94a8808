#include "skin/contract.h"

#include <algorithm>
#include <stdexcept>

namespace cs::skin {

static_assert(sizeof(cs_skin_params) == 16, "cs_skin_params must match the OpenCL C struct");
static_assert(CS_LANES == 16, "palette blocks of 16 lanes: a work-item takes all 16 (float16) or one half (float8)");
static_assert(CS_TWO_PHASE_FLOATS == CS_LBS_FLOATS + CS_DQ_FLOATS, "two-phase palette = scale rows + dq");

namespace {
template <class E, std::size_t N> const char* name_in(const std::array<Named<E>, N>& table, E v) {
  for (const auto& n : table)
    if (n.value == v) return n.name;
  return "?";
}
template <class E, std::size_t N> std::string names_in(const std::array<Named<E>, N>& table) {
  std::string s;
  for (std::size_t i = 0; i < N; ++i) s += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(table[i].name);
  return s;
}
template <class E, std::size_t N> std::optional<E> find_in(const std::array<Named<E>, N>& table, const std::string& s) {
  for (const auto& n : table)
    if (s == n.name) return n.value;
  return std::nullopt;
}
template <class E, std::size_t N> E parse_in(const std::array<Named<E>, N>& table, const std::string& s, const char* what) {
  if (const auto v = find_in(table, s)) return *v;
  throw std::invalid_argument("unknown " + std::string(what) + " '" + s + "' (use " + names_in(table) + ")");
}
}  // namespace

const char* method_name(Method m) { return name_in(kMethods, m); }
const char* layout_name(Layout l) { return name_in(kLayouts, l); }
const char* format_name(Format f) { return name_in(kFormats, f); }
const char* scale_path_name(ScalePath p) { return name_in(kScalePaths, p); }
Method parse_method(const std::string& s) { return parse_in(kMethods, s, "method"); }
std::optional<Method> find_method(const std::string& s) { return find_in(kMethods, s); }
Layout parse_layout(const std::string& s) { return parse_in(kLayouts, s, "layout"); }
Format parse_format(const std::string& s) { return parse_in(kFormats, s, "vertex format"); }
ScalePath parse_scale_path(const std::string& s) { return parse_in(kScalePaths, s, "scale path"); }
std::string method_names() { return names_in(kMethods); }
std::string layout_names() { return names_in(kLayouts); }
std::string format_names() { return names_in(kFormats); }
std::string scale_path_names() { return names_in(kScalePaths); }

std::vector<Method> all_methods() {
  std::vector<Method> out;
  for (const auto& n : kMethods) out.push_back(n.value);
  return out;
}

ScalePath kernel_path(Method m, ScalePath path) {
  return m == Method::kLbs ? ScalePath::kRigid : m == Method::kDlbScale ? ScalePath::kGeneral : path;
}

std::uint32_t palette_components(Method m, ScalePath path) {
  if (m == Method::kLbs) return CS_LBS_FLOATS;
  switch (kernel_path(m, path)) {
    case ScalePath::kRigid:
    case ScalePath::kShared: return CS_DQ_FLOATS;
    case ScalePath::kUniform: return CS_DQ_UNIFORM_FLOATS;
    case ScalePath::kGeneral: break;
  }
  return CS_TWO_PHASE_FLOATS;
}

std::uint32_t palette_entries(Method m, ScalePath path, std::uint32_t joints) {
  return joints + (kernel_path(m, path) == ScalePath::kShared ? 1u : 0u);
}

std::uint32_t max_palette_floats(Method m, std::uint32_t joints) {
  std::uint32_t most = 0;
  for (const auto& p : kScalePaths) most = std::max(most, palette_entries(m, p.value, joints) * palette_components(m, p.value));
  return most;
}

std::uint32_t stream_floats(Format f, bool tangents) {
  return f == Format::kOct16 ? CS_STREAM_FLOATS_OCT16
         : f == Format::kF16 ? CS_STREAM_FLOATS_F16
         : tangents          ? CS_STREAM_FLOATS_TANGENTS
                             : CS_STREAM_FLOATS;
}

std::size_t output_floats(Layout layout, std::uint32_t vertices, std::uint32_t instances, std::uint32_t stride, std::uint32_t S) {
  return layout == Layout::kInstanceMajor ? std::size_t(instances) * instance_stride(vertices, S) : std::size_t(stride) * vertices * S;
}

}  // namespace cs::skin
