#include "anim/two_phase_palette.h"

#include <stdexcept>
#include <string>

namespace cs::anim {

glm::dmat4 rigid_inverse(const glm::dmat4& m) {
  const glm::dmat3 rt = glm::transpose(glm::dmat3(m));
  glm::dmat4 inv(rt);
  inv[3] = glm::dvec4(-(rt * glm::dvec3(m[3])), 1.0);
  return inv;
}

namespace {
// Parents first: joint i's parent (or -1) comes before it.
void check_parent_order(std::span<const int> parents, std::size_t i) {
  if (parents[i] >= int(i))
    throw std::invalid_argument("two-phase skeleton: joint " + std::to_string(i) + " comes before its parent " + std::to_string(parents[i]));
}
}  // namespace

std::vector<glm::dmat4> rest_absolute_inverse(std::span<const int> parents, std::span<const glm::dmat4> rest_relative) {
  std::vector<glm::dmat4> a(parents.size()), inv(parents.size());
  for (std::size_t i = 0; i < parents.size(); ++i) {
    check_parent_order(parents, i);
    const int p = parents[i];
    a[i] = p >= 0 ? affine_mul(a[std::size_t(p)], rest_relative[i]) : rest_relative[i];
    inv[i] = rigid_inverse(a[i]);  // a product of rigid matrices
  }
  return inv;
}

TwoPhasePalette two_phase_palette(std::span<const int> parents, std::span<const glm::dmat4> rest_relative,
                                  std::span<const glm::dmat4> joint_transform, std::span<const glm::dmat3> local_scale, bool validate,
                                  std::span<const glm::dmat4> rest_absolute_inv) {
  const std::size_t n = parents.size();
  if (rest_relative.size() != n || joint_transform.size() != n || local_scale.size() != n ||
      (!rest_absolute_inv.empty() && rest_absolute_inv.size() != n))
    throw std::invalid_argument("two_phase_palette: parents, rest matrices, joint transforms and scales differ in count");
  std::vector<glm::dmat4> a_inv_local;
  if (rest_absolute_inv.empty()) {
    a_inv_local = rest_absolute_inverse(parents, rest_relative);
    rest_absolute_inv = a_inv_local;
  }
  std::vector<glm::dmat4> ap(n), fpp(n);  // A''_i, F''_i
  TwoPhasePalette out;
  out.scale.resize(n);
  out.rigid.resize(n);
  out.rigid_matrix.resize(n);
  if (validate) out.composed.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    check_parent_order(parents, i);  // again where A^-1 was given
    const int p = parents[i];
    if (validate)
      for (const auto* m : {&rest_relative[i], &joint_transform[i]}) {
        const auto r = dq::from_rigid_matrix(*m, 1e-6);
        if (!r.dq) throw std::invalid_argument("two_phase_palette: joint " + std::to_string(i) + ": " + r.error);
      }
    glm::dmat4 rp = rest_relative[i];  // R'_i: translation scaled by the parent's local scale
    if (p >= 0) rp[3] = glm::dvec4(local_scale[std::size_t(p)] * glm::dvec3(rp[3]), 1.0);
    ap[i] = p >= 0 ? affine_mul(ap[std::size_t(p)], rp) : rp;
    fpp[i] = affine_mul(p >= 0 ? affine_mul(fpp[std::size_t(p)], rp) : rp, joint_transform[i]);
    const glm::dmat4 fp = affine_mul(ap[i], glm::dmat4(local_scale[i]));
    out.scale[i] = affine_mul(fp, rest_absolute_inv[i]);
    out.rigid_matrix[i] = affine_mul(fpp[i], rigid_inverse(ap[i]));  // A''_i is a product of rigid matrices
    if (validate) {
      const auto r = dq::from_rigid_matrix(out.rigid_matrix[i], 1e-6);
      if (!r.dq) throw std::invalid_argument("two_phase_palette: joint " + std::to_string(i) + ": phase-two matrix: " + r.error);
      out.rigid[i] = *r.dq;
    } else {
      const glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(out.rigid_matrix[i])));
      out.rigid[i] = dq::from_rotation_translation(q.w < 0 ? -q : q, glm::dvec3(out.rigid_matrix[i][3]));
    }
    if (validate) out.composed[i] = affine_mul(out.rigid_matrix[i], out.scale[i]);
  }
  return out;
}

}  // namespace cs::anim
