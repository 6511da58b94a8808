// Two-phase palettes (paper, Section 4.2) from a skeleton: rest relative matrices R_i (rigid), joint
// transforms T_i (rigid) and local scale/shear matrices S_i that affect joint i only (they do not
// propagate to the children; the children's bones are elongated instead: R'_k is R_k with its
// translation scaled by S_parent(k)).
//   A_i   = R_1 ... R_i                 (rest absolute)      C'_i  = F'_i A_i^-1   (phase one)
//   A''_i = R'_1 ... R'_i               F'_i = A''_i S_i
//   F''_i = R'_1 T_1 ... R'_i T_i                            C''_i = F''_i A''_i^-1 (rigid, phase two)
#pragma once

#include "dq/affine.h"
#include "dq/dq.h"

#include <span>
#include <string>
#include <vector>

namespace cs::anim {

struct TwoPhasePalette {
  std::vector<glm::dmat4> scale;          // C'_i
  std::vector<dq::dualquatd> rigid;       // C''_i as unit dual quaternions (sign: scalar part >= 0)
  std::vector<glm::dmat4> rigid_matrix;   // C''_i as matrices
  std::vector<glm::dmat4> composed;       // C''_i C'_i: what LBS would blend for the same pose
};

// parents[i] < i for every non-root joint (parents first), -1 for roots. Throws std::invalid_argument
// naming the joint when the order is wrong, the sizes differ, or R_i or T_i is not rigid.
// `validate` false is for callers that built R_i and T_i rigid themselves: no rigidity checks (the
// rotations are taken from the matrices as they are), and `composed` is left empty.
// `rest_absolute_inverse`, when given, holds A_i^-1 (pose-independent: rest_absolute_inverse()
// computes it once per skeleton).
TwoPhasePalette two_phase_palette(std::span<const int> parents, std::span<const glm::dmat4> rest_relative,
                                  std::span<const glm::dmat4> joint_transform, std::span<const glm::dmat3> local_scale,
                                  bool validate = true, std::span<const glm::dmat4> rest_absolute_inverse = {});

// The per-frame core of two_phase_palette (and of anim::two_phase), on rotation + translation pairs:
// the rigid chains A''_i and F''_i are composed as quaternions and translations, so C''_i comes out
// as a dual quaternion without a matrix-to-quaternion conversion. R_i and T_i are taken as rigid,
// A_i^-1 is given, the parents-first order is checked. Writes C'_i to scale[i] and C''_i (scalar part
// >= 0) to rigid[i]; all spans have parents.size() entries.
void two_phase_chain(std::span<const int> parents, std::span<const dq::RigidTransform<double>> rest_relative,
                     std::span<const dq::RigidTransform<double>> joint_transform, std::span<const glm::dmat3> local_scale,
                     std::span<const glm::dmat4> rest_absolute_inverse, std::span<glm::dmat4> scale,
                     std::span<dq::dualquatd> rigid);

// [R | t] for a rotation matrix R (orthonormal up to rounding) as a rotation + translation pair.
inline dq::RigidTransform<double> rigid_transform(const glm::dmat3& r, const glm::dvec3& t) {
  return {glm::normalize(glm::quat_cast(r)), t};
}
// The 4x4 matrix of a rotation + translation pair (the rotation taken as unit).
inline glm::dmat4 rigid_matrix(const dq::RigidTransform<double>& x) {
  glm::dmat4 m(glm::mat3_cast(x.r));
  m[3] = glm::dvec4(x.t, 1.0);
  return m;
}

// A_i^-1 = (R_1 ... R_i)^-1 for every joint (parents first, as two_phase_palette takes them).
std::vector<glm::dmat4> rest_absolute_inverse(std::span<const int> parents, std::span<const glm::dmat4> rest_relative);

// Inverse of a rigid [R | t]: [R^T | -R^T t].
glm::dmat4 rigid_inverse(const glm::dmat4& m);

}  // namespace cs::anim
