// From local poses to the palettes the kernels read.
//
// Model space: G_n = G_parent(n) * L_n, parents first. Skinning matrix C_j = G_node(j) * IBM_j
// (glTF 2.0, Section 3.7.3.3; the skinned mesh node's own transform is ignored). Palettes are written
// into caller-provided memory with a stride, so a scheduler can pack many instances in whatever
// layout its kernels want.
#pragma once

#include "asset/character.h"
#include "dq/dq.h"

#include <cstddef>
#include <span>
#include <vector>

namespace cs::anim {

// Model-space transforms of every node. `locals` has one entry per node.
void local_to_model(const asset::Character& c, std::span<const Trs> locals, std::span<glm::dmat4> model);

// C_j = G_node(j) * IBM_j for every palette entry (both affine: the loader checks the IBMs' last row).
void skinning_matrices(const asset::Character& c, std::span<const glm::dmat4> model, std::span<glm::dmat4> out);

// The rigid part of an affine matrix: rotation of its orthonormalised 3x3 (scale removed by column
// norms), translation kept.
dq::dualquatd rigid_part(const glm::dmat4& m);

// Per-instance options for palette building.
struct PaletteOptions {
  // Per palette entry local scale/shear S_i for the two-phase method (paper, Section 4.2); empty
  // means identity. It affects joint i only; its children's bones are elongated instead.
  std::span<const glm::dmat3> proportion_scale;
};

// Strided float palettes. `stride` is in floats between consecutive joints.
// LBS: C_j as 3 rows of 4 floats (row-major 3x4), 12 floats.
void write_lbs_palette(std::span<const glm::dmat4> skinning, float* out, std::size_t stride);
// DLB: unit dual quaternion of each C_j's rigid part as 8 floats (real xyzw, dual xyzw). With
// `sign_against_parent` the signs are chosen against the parent joint (end of Section 4.1), else the
// scalar part is made non-negative.
void write_dq_palette(const asset::Character& c, std::span<const glm::dmat4> skinning, bool sign_against_parent,
                      float* out, std::size_t stride);

// Two-phase palettes for one pose: C'_j (scale/shear, 3x4 rows) and C''_j (rigid, dual quaternion),
// from the bind pose (inverse of the IBMs), the posed model matrices and the proportion scales.
// The bind pose is the rigid part of the IBM chain (its scale is already in the rest mesh). A change
// of glTF node scale from the bind pose is treated as part of that joint's local S_j, the paper's
// semantics: it elongates the children's bones but does not scale or shear the children, where glTF
// (and so LBS of G_j IBM_j) propagates it. With unit or uniform scales the two agree.
struct TwoPhase {
  std::vector<glm::dmat4> scale;
  std::vector<dq::dualquatd> rigid;
};
// The pose-independent part of two_phase(): joints in parent order, the rigid bind-pose bones R_j and
// the bind's own scales. Compute it once per character and pass it to every two_phase() call.
// It also holds what the DLB palettes' dual quaternion path needs (rigid_dq_skinning).
struct TwoPhaseBind {
  std::vector<std::size_t> order;  // palette entries, parents first
  std::vector<int> parents;        // in `order` positions
  std::vector<dq::RigidTransform<double>> rest, rest_inverse;  // R_j and R_j^-1
  // The nodes whose local transforms compose joint k's relative pose F_parent^-1 F_j (for a root
  // joint: its model matrix before placement), top first: relative_nodes[relative_begin[k]] to
  // relative_nodes[relative_begin[k + 1] - 1]. Usually one node, the joint's own.
  std::vector<int> relative_nodes;
  std::vector<std::size_t> relative_begin;
  std::vector<glm::dmat4> rest_absolute_inverse;  // A_j^-1 of two_phase_palette, in `order` positions
  std::vector<glm::dvec3> bind_scale;
  // Every palette entry's inverse bind matrix as a rotation and translation, when all of them are
  // rigid (dq::from_rigid_matrix within kRigidTolerance); empty when one is not.
  std::vector<dq::RigidTransform<double>> inverse_bind_rigid;
  // Per palette entry (joint order): the bind matrix A_j = IBM_j^-1 and its translation c_j, the
  // joint's bind position, about which anim/scale_split.h expresses the joint's scale.
  std::vector<glm::dmat4> bind_matrix;
  std::vector<glm::dvec3> bind_position;
};
inline constexpr double kRigidTolerance = 1e-6;
TwoPhaseBind two_phase_bind(const asset::Character& c);
// dq::sign_against_parent over the bind's joint order (parents first), without its bookkeeping: the
// pose threads call it per instance. `q` holds the palette in joint order; false, leaving q untouched,
// when its size is not the bind's.
bool sign_against_parent(const TwoPhaseBind& bind, std::span<dq::dualquatd> q);
TwoPhase two_phase(const asset::Character& c, std::span<const glm::dmat4> model, const PaletteOptions& opt = {},
                   const TwoPhaseBind* bind = nullptr);
// The per-frame form, from the sampled local transforms of every node and the instance's placement
// `root` (model = root * the node chain), without model matrices: each joint's relative pose is the
// product of the locals in TwoPhaseBind::relative_nodes, and where that is a single local with
// positive scales (and, for a root joint, no placement) its rotation (normalised), translation and
// scale are taken instead of split from a matrix (the same transform up to rounding). `bind` is
// two_phase_bind(c); `out`'s memory is reused. Throws std::invalid_argument when the sizes do not
// match the character.
void two_phase(const asset::Character& c, std::span<const Trs> locals, const glm::dmat4& root, const PaletteOptions& opt,
               const TwoPhaseBind& bind, TwoPhase& out);
void write_two_phase_palette(const asset::Character& c, const TwoPhase& tp, bool sign_against_parent, float* out,
                             std::size_t stride);  // 20 floats per joint: 12 (C' rows) + 8 (C'' dq)

// The local transforms of every node at time t of `clip` (-1: the rest pose); the second form
// reuses `out`'s memory.
std::vector<Trs> sample_locals(const asset::Character& c, int clip, double t, Wrap wrap);
void sample_locals(const asset::Character& c, int clip, double t, Wrap wrap, std::vector<Trs>& out);

// DLB skinning transforms composed as rigid transforms instead of matrices, for rigid rigs:
// Q_n = Q_parent(n) Q(L_n) over the nodes (Q_n = root Q(L_n) for the top ones), C_j = Q_node(j) IBM_j
// (`inverse_bind`, TwoPhaseBind::inverse_bind_rigid), as unit dual quaternions. The same transforms
// as rigid_part(root G_node(j) IBM_j) of the matrix path, up to rounding, at a fraction of the cost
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
// Reusing out's memory; without `with_skinning`, out.skinning is left empty (two-phase palettes are
// made from the model matrices alone).
void evaluate(const asset::Character& c, int clip, double t, Wrap wrap, Pose& out, bool with_skinning = true);

}  // namespace cs::anim
