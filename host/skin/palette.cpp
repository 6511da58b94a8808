#include "skin/palette.h"

#include "skin/variants.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cs::skin {

namespace {
constexpr std::uint32_t kMaxPaletteComponents = CS_TWO_PHASE_FLOATS;  // the widest palette entry
static_assert(kMaxPaletteComponents >= CS_LBS_FLOATS && kMaxPaletteComponents >= CS_DQ_FLOATS);
}  // namespace

glm::dmat4 InstancePalette::scale_matrix(std::size_t j) const {
  switch (path) {
    case ScalePath::kRigid: return glm::dmat4(1.0);
    case ScalePath::kShared: return glm::dmat4(glm::dmat3(shared));
    case ScalePath::kUniform: return uniform_matrix(uniform.at(j));
    default: return matrices.at(j);
  }
}

Reach joint_reach(const InstancePalette& p, std::size_t j, double r) {
  const bool dq = !p.dqs.empty();
  const glm::dmat4 s = dq ? p.scale_matrix(j) : p.matrices.at(j);
  double f = 0;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) f += s[c][k] * s[c][k];
  f = std::sqrt(f);
  double distance = f * r + glm::length(glm::dvec3(s[3]));
  if (dq) {
    const auto& q = p.dqs.at(j);
    const glm::dvec4 real(q.real.x, q.real.y, q.real.z, q.real.w), dual(q.dual.x, q.dual.y, q.dual.z, q.dual.w);
    distance += 2 * glm::length(dual) / glm::length(real);  // |t| of a unit dual quaternion
  }
  return {distance, f};
}

bool within_reach(const InstancePalette& p, std::size_t j, double r) {
  // Sufficient: the linear part carries r at most half the reach, the scale phase's offset and the
  // rigid translation a quarter each (Frobenius norms, squared).
  constexpr double half = kMaxReach / 2, quarter = kMaxReach / 4;
  const double lin = std::min(kMaxScale, half / std::max(r, 1.0));
  double f2 = 3, o2 = 0, t2 = 0;
  auto matrix = [&](const glm::dmat4& m) {
    f2 = 0;
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) f2 += m[c][k] * m[c][k];
    o2 = m[3][0] * m[3][0] + m[3][1] * m[3][1] + m[3][2] * m[3][2];
  };
  if (p.dqs.empty()) {
    matrix(p.matrices.at(j));
  } else {
    const auto& q = p.dqs.at(j);
    const double rr = q.real.x * q.real.x + q.real.y * q.real.y + q.real.z * q.real.z + q.real.w * q.real.w;
    const double dd = q.dual.x * q.dual.x + q.dual.y * q.dual.y + q.dual.z * q.dual.z + q.dual.w * q.dual.w;
    t2 = 4 * dd / rr;  // |t|^2 of a unit dual quaternion
    if (p.path == ScalePath::kShared) f2 = 3 * p.shared * p.shared;
    if (p.path == ScalePath::kUniform) {
      const glm::dvec4& u = p.uniform.at(j);
      f2 = 3 * u.x * u.x;
      o2 = u.y * u.y + u.z * u.z + u.w * u.w;
    }
    if (p.path == ScalePath::kGeneral) matrix(p.matrices.at(j));
  }
  if (f2 <= lin * lin && o2 <= quarter * quarter && t2 <= quarter * quarter) return true;
  const Reach e = joint_reach(p, j, r);  // near the limits (or not finite): the bound itself
  return e.distance <= kMaxReach && e.scale <= kMaxScale;
}

ScalePath batch_path(Method method, std::span<const InstancePalette> instances) {
  ScalePath p = ScalePath::kRigid;
  for (const auto& x : instances) p = std::max(p, x.path);
  return kernel_path(method, p);
}

namespace {
// Checks one lane's palette against the batch's: sizes for `joints` entries, and a path the batch's covers.
void check_lane(Method method, ScalePath path, const InstancePalette& p, std::size_t joints, const std::string& where) {
  bool ok = method == Method::kLbs ? p.matrices.size() == joints : p.dqs.size() == joints;
  if (method == Method::kDlbScale) ok = ok && p.matrices.size() == joints;
  if (ok && method != Method::kLbs && method != Method::kDlbScale) {
    if (kernel_path(method, p.path) > path) {
      throw std::invalid_argument(where + " needs the " + scale_path_name(p.path) + " path, the batch is packed for " +
                                  scale_path_name(path));
    }
    ok = (p.path != ScalePath::kUniform || p.uniform.size() == joints) && (p.path != ScalePath::kGeneral || p.matrices.size() == joints) &&
         (p.path != ScalePath::kShared || p.shared > 0);
  }
  if (!ok)
    throw std::invalid_argument(where + " has a palette of another size (" + std::to_string(joints) + " joints expected for " +
                                method_name(method) + ")");
}
std::size_t palette_joints(Method method, const InstancePalette& p) { return method == Method::kLbs ? p.matrices.size() : p.dqs.size(); }
}  // namespace

namespace {
// Lane palette p's components of joint j for `method` on `path`, put(c, value) for c = 0, 1, ...
template <class Put> void joint_components(Method method, ScalePath path, const InstancePalette& p, std::size_t j, Put put) {
  std::uint32_t c = 0;
  if (method == Method::kLbs || path == ScalePath::kGeneral) {  // 12 matrix rows first
    const glm::dmat4 m = method == Method::kLbs || method == Method::kDlbScale ? p.matrices[j] : p.scale_matrix(j);
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 4; ++col) put(c++, float(m[col][r]));
  }
  if (method != Method::kLbs) {
    const dq::dualquatd& q = p.dqs[j];
    // Shared: [R | t / s], the scale factored out (dual part / s); the kernel scales the position.
    const double d = path == ScalePath::kShared ? 1.0 / p.shared : 1.0;
    for (double x : {q.real.x, q.real.y, q.real.z, q.real.w, d * q.dual.x, d * q.dual.y, d * q.dual.z, d * q.dual.w}) put(c++, float(x));
  }
  if (path == ScalePath::kUniform) {
    const glm::dvec4 u = p.path == ScalePath::kUniform ? p.uniform[j]
                         : p.path == ScalePath::kShared ? glm::dvec4(p.shared, 0.0, 0.0, 0.0)
                                                        : glm::dvec4(1.0, 0.0, 0.0, 0.0);
    for (int k = 0; k < 4; ++k) put(c++, float(u[k]));
  }
}

// The checks of write_lanes and write_small: the path and the joints of the lanes' palettes.
std::size_t checked_joints(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, const char* call) {
  const std::size_t joints = palette_joints(method, p[0]);
  for (std::size_t l = 0; l < p.size(); ++l) check_lane(method, path, p[l], joints, std::string(call) + ": lane " + std::to_string(lane + l));
  return joints;
}
}  // namespace

void write_lanes(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, float* out) {
  if (p.empty()) return;
  if (lane % CS_LANES + p.size() > CS_LANES)
    throw std::invalid_argument("write_lanes: lanes " + std::to_string(lane) + " to " + std::to_string(lane + p.size() - 1) +
                                " cross a tile of " + std::to_string(CS_LANES));
  path = kernel_path(method, path);
  const std::uint32_t comps = palette_components(method, path);
  const std::size_t joints = checked_joints(method, path, p, lane, "write_lanes");
  // Component c of joint j is CS_LANES floats after component c - 1, and joint j + 1 follows joint j's
  // last component: one pointer walks the tile's rows.
  float* o = out + palette_index(0, 0, lane, comps, palette_entries(method, path, std::uint32_t(joints)));
  float row[kMaxPaletteComponents][CS_LANES];  // one joint's rows for these lanes
  for (std::size_t j = 0; j < joints; ++j) {
    for (std::size_t l = 0; l < p.size(); ++l) joint_components(method, path, p[l], j, [&](std::uint32_t c, float x) { row[c][l] = x; });
    for (std::uint32_t c = 0; c < comps; ++c, o += CS_LANES) std::copy_n(row[c], p.size(), o);
  }
  if (path == ScalePath::kShared) {  // the last entry: each lane's scale
    for (std::uint32_t c = 0; c < comps; ++c) {
      for (std::size_t l = 0; l < p.size(); ++l) row[c][l] = c == 0 ? float(p[l].shared) : 0.f;
      std::copy_n(row[c], p.size(), o + c * CS_LANES);
    }
  }
}

bool has_small_layout(Method method, ScalePath path) { return small_kernel_entry(method, path) != nullptr; }

void write_small(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, float* out) {
  if (p.empty()) return;
  path = kernel_path(method, path);
  if (!has_small_layout(method, path))
    throw std::invalid_argument(std::string("write_small: no small-batch kernel for ") + method_name(method) + " on the " + scale_path_name(path) +
                                " path");
  const std::uint32_t comps = palette_components(method, path);
  const std::size_t joints = checked_joints(method, path, p, lane, "write_small");
  for (std::size_t l = 0; l < p.size(); ++l)
    for (std::size_t j = 0; j < joints; ++j) {
      float* o = out + cs_small_palette_index(std::uint32_t(j), 0, lane + std::uint32_t(l), comps, std::uint32_t(joints));
      joint_components(method, path, p[l], j, [&](std::uint32_t c, float x) { o[c] = x; });
    }
}

std::vector<float> pack_small(Method method, const std::vector<InstancePalette>& instances, ScalePath path) {
  if (instances.empty()) throw std::invalid_argument("pack_small: no instances");
  path = kernel_path(method, path);
  const std::size_t joints = palette_joints(method, instances[0]);
  std::vector<float> out(instances.size() * joints * palette_components(method, path));
  write_small(method, path, instances, 0, out.data());
  return out;
}

void pad_lanes(Method method, ScalePath path, std::uint32_t joints, std::uint32_t count, std::uint32_t stride, float* out) {
  const std::uint32_t comps = palette_components(method, path), J = palette_entries(method, path, joints);
  for (std::uint32_t l = count; l < stride; ++l)
    for (std::uint32_t j = 0; j < J; ++j)
      for (std::uint32_t q = 0; q < comps; ++q) out[palette_index(j, q, l, comps, J)] = out[palette_index(j, q, 0, comps, J)];
}

std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride) {
  return pack_palettes(method, instances, stride, batch_path(method, instances));
}

std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride, ScalePath path) {
  if (instances.empty()) throw std::invalid_argument("pack_palettes: no instances");
  if (stride < instances.size()) throw std::invalid_argument("pack_palettes: stride smaller than the instance count");
  path = kernel_path(method, path);
  const std::size_t joints = palette_joints(method, instances[0]);
  for (std::size_t i = 0; i < instances.size(); ++i) check_lane(method, path, instances[i], joints, "pack_palettes: instance " + std::to_string(i));
  std::vector<float> out(std::size_t(palette_entries(method, path, std::uint32_t(joints))) * palette_components(method, path) * stride);
  const std::span<const InstancePalette> all(instances);
  for (std::size_t i = 0; i < instances.size(); i += CS_LANES)
    write_lanes(method, path, all.subspan(i, std::min<std::size_t>(CS_LANES, instances.size() - i)), std::uint32_t(i), out.data());
  pad_lanes(method, path, std::uint32_t(joints), std::uint32_t(instances.size()), stride, out.data());
  return out;
}

}  // namespace cs::skin
