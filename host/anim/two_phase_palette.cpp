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
    a[i] = p >= 0 ? dq::affine_mul(a[std::size_t(p)], rest_relative[i]) : rest_relative[i];
    inv[i] = rigid_inverse(a[i]);  // a product of rigid matrices
  }
  return inv;
}

void two_phase_chain(std::span<const int> parents, std::span<const dq::RigidTransform<double>> rest_relative,
                     std::span<const dq::RigidTransform<double>> joint_transform, std::span<const glm::dmat3> local_scale,
                     std::span<const glm::dmat4> rest_absolute_inv, std::span<glm::dmat4> scale, std::span<dq::dualquatd> rigid) {
  const std::size_t n = parents.size();
  thread_local std::vector<dq::RigidTransform<double>> ap, fpp;  // A''_i, F''_i; reused (called per instance per frame)
  ap.resize(n);
  fpp.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    check_parent_order(parents, i);
    const int p = parents[i];
    dq::RigidTransform<double> rp = rest_relative[i];  // R'_i: translation scaled by the parent's local scale
    if (p >= 0) {
      rp.t = local_scale[std::size_t(p)] * rp.t;
      ap[i] = ap[std::size_t(p)] * rp;
      fpp[i] = fpp[std::size_t(p)] * rp * joint_transform[i];
    } else {
      ap[i] = rp;
      fpp[i] = rp * joint_transform[i];
    }
    glm::dmat4 fp(glm::mat3_cast(ap[i].r) * local_scale[i]);  // F'_i = A''_i S_i
    fp[3] = glm::dvec4(ap[i].t, 1.0);
    scale[i] = dq::affine_mul(fp, rest_absolute_inv[i]);
    const dq::dualquatd q = dq::to_dualquat(fpp[i] * dq::inverse(ap[i]));  // C''_i = F''_i A''_i^-1
    rigid[i] = q.real.w < 0 ? -q : q;
  }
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
  std::vector<dq::RigidTransform<double>> r(n), t(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!validate) {
      r[i] = rigid_transform(glm::dmat3(rest_relative[i]), glm::dvec3(rest_relative[i][3]));
      t[i] = rigid_transform(glm::dmat3(joint_transform[i]), glm::dvec3(joint_transform[i][3]));
      continue;
    }
    for (auto [m, x] : {std::pair{&rest_relative[i], &r[i]}, std::pair{&joint_transform[i], &t[i]}}) {
      const auto q = dq::from_rigid_matrix(*m, 1e-6);
      if (!q.dq) throw std::invalid_argument("two_phase_palette: joint " + std::to_string(i) + ": " + q.error);
      *x = dq::to_rigid(*q.dq);
    }
  }
  TwoPhasePalette out;
  out.scale.resize(n);
  out.rigid.resize(n);
  two_phase_chain(parents, r, t, local_scale, rest_absolute_inv, out.scale, out.rigid);
  out.rigid_matrix.resize(n);
  for (std::size_t i = 0; i < n; ++i) out.rigid_matrix[i] = dq::to_matrix(out.rigid[i]);
  if (validate) {
    out.composed.resize(n);
    for (std::size_t i = 0; i < n; ++i) out.composed[i] = dq::affine_mul(out.rigid_matrix[i], out.scale[i]);
  }
  return out;
}

}  // namespace cs::anim
