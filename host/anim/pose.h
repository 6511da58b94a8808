// From local poses to the matrices and transforms palettes are made of.
//
// Model space: G_n = G_parent(n) * L_n, parents first. Skinning matrix C_j = G_node(j) * IBM_j
// (glTF 2.0, Section 3.7.3.3; the skinned mesh node's own transform is ignored). The dual quaternion
// methods split C_j into a scale phase and a rigid part (skin/scale_split.h, anim::instance_palette);
// skin::write_lanes packs the palettes into the kernels' layout.
#pragma once

#include "asset/character.h"
#include "dq/dq.h"

#include <cstddef>
#include <span>
#include <vector>

namespace cs::anim {

using asset::Trs;
using asset::Wrap;

// C_j = G_node(j) * IBM_j for every palette entry (both affine: the loader checks the IBMs' last row).
void skinning_matrices(const asset::Character& c, std::span<const glm::dmat4> model, std::span<glm::dmat4> out);

// A character's pose-independent palette data, computed once per character (the Service keeps one
// per character) and passed to every anim::instance_palette call.
struct TwoPhaseBind {
  std::vector<std::size_t> order;  // palette entries, parents first
  std::vector<int> parents;        // in `order` positions
  std::vector<int> joint_parents;  // in joint order: c.joints[j].parent
  // Every palette entry's inverse bind matrix as a rotation and translation, when all of them are
  // rigid (dq::from_rigid_matrix within kRigidTolerance); empty when one is not.
  std::vector<dq::RigidTransform<double>> inverse_bind_rigid;
  // Per palette entry (joint order): the bind matrix A_j = IBM_j^-1 and its translation c_j, the
  // joint's bind position, about which skin/scale_split.h expresses the joint's scale.
  std::vector<glm::dmat4> bind_matrix;
  std::vector<glm::dvec3> bind_position;
};
inline constexpr double kRigidTolerance = 1e-6;
// Throws std::invalid_argument naming the joint when a joint's parent joint is not an ancestor of
// its node.
TwoPhaseBind two_phase_bind(const asset::Character& c);

// dq::sign_against_parent over the bind's joint order (parents first), without its bookkeeping: the
// pose threads call it per instance. `q` holds the palette in joint order; false, leaving q untouched,
// when its size is not the bind's.
bool sign_against_parent(const TwoPhaseBind& bind, std::span<dq::dualquatd> q);
// The local transforms of every node at time t of `clip` (-1: the rest pose); the second form
// reuses `out`'s memory.
std::vector<Trs> sample_locals(const asset::Character& c, int clip, double t, Wrap wrap);
void sample_locals(const asset::Character& c, int clip, double t, Wrap wrap, std::vector<Trs>& out);

// DLB skinning transforms composed as rigid transforms instead of matrices, for rigid rigs:
// Q_n = Q_parent(n) Q(L_n) over the nodes (Q_n = root Q(L_n) for the top ones), C_j = Q_node(j) IBM_j
// (`inverse_bind`, TwoPhaseBind::inverse_bind_rigid), as unit dual quaternions. The same transforms
// as the matrix path's root G_node(j) IBM_j (split by skin::split_joint), up to rounding, at a fraction of the cost
// (no 4x4 products, no square roots, rotation-translation pairs rather than dual quaternion products
// along the chain). Returns false, leaving `out` unspecified, when some local scale is not exactly 1
// or inverse_bind is empty: the caller then takes the matrix path. Signs: real parts as composed
// (callers choose them).
bool rigid_dq_skinning(const asset::Character& c, std::span<const Trs> locals,
                       std::span<const dq::RigidTransform<double>> inverse_bind, const dq::RigidTransform<double>& root,
                       std::vector<dq::dualquatd>& out);

// Convenience: everything for one instance at one time.
struct Pose {
  std::vector<Trs> locals;
  std::vector<glm::dmat4> model;     // per node
  std::vector<glm::dmat4> skinning;  // per palette entry
};
Pose evaluate(const asset::Character& c, int clip, double t, Wrap wrap);
// Reusing out's memory; without `with_skinning`, out.skinning is left empty.
void evaluate(const asset::Character& c, int clip, double t, Wrap wrap, Pose& out, bool with_skinning = true);

}  // namespace cs::anim
