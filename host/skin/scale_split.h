// Skinning matrices with scale, for the dual quaternion methods (issue 08).
//
// glTF defines the skinned result as LBS of M_j = G_j IBM_j, and M_j may be any affine matrix:
// uniform scale (an armature scaled by 0.01), per-joint or animated non-uniform scale, shear (a
// non-uniformly scaled parent of a rotated child), a mirror (det < 0). A unit dual quaternion holds
// only a rigid motion, so each M_j is split here into two maps, the paper's two phases (Section 4.2),
// generalised to matrices that already carry glTF's propagated scale:
//
//   M_j = X_j P_j,   P_j(p) = K_j p + c_j           (scale/shear: the scale phase)
//                    X_j(x) = R_j x + (m_j - R_j c_j)   (rigid; m_j the translation of M_j)
//
// R_j is the proper rotation nearest to M_j's linear part L_j (Horn's quaternion: the eigenvector of
// the largest eigenvalue of a symmetric 4x4 built from L_j) and K_j = R_j^T L_j. The offsets make
// the phases continuous at every joint (issue 14): a root joint's phase is about the model origin
// (c = 0), and each other joint's agrees with its parent's at the joint's bind position e_j (the
// translation of IBM_j^-1):
//
//   P_j(e_j) = P_parent(e_j),   so   c_j = c_parent + (K_parent - K_j) e_j.
//
// Both maps are exact for any offset: a vertex with one influence, or whose influences all have the
// same matrix, gets M_j p under every method, and its normal the cofactor of M_j.
//
// Why that rule. The rigid blend afterwards can only rotate the phases' results: where two joints'
// phases disagree at the joint between them, rotations that differ throw the difference across the
// mesh. Under an unscaled parent (K_parent = I, c_parent = 0) the rule scales about the joint's own
// bind position, so a scaled forearm blended with its unscaled upper arm scales the vertices around
// the elbow and the elbow stays where it is (a plain polar split about the origin drifts it in
// proportion to the limb's distance from the origin: tests/skin/scale_split_test.cpp). Where a
// joint's scale is its parent's (a whole rig under a 0.01 armature, the hand under a scaled forearm)
// c_j = c_parent: one phase for the group, so a common scale factors out exactly and DLB of the
// split is the unscaled DLB scaled (README, "Scale"). The earlier rule (each joint's scale about its
// own bind position once K_j differs from the parent's) broke both only where a non-uniform scale
// sits under a scaled parent, the stretchy chain under a 0.01 armature: there the parent's phase
// takes e_j to 0.01 e_j and the joint's left it at e_j, 0.99 e_j apart in rest units, and the rigid
// blend threw that across the mesh (docs/ACCURACY.md has the figures). The offsets use
// the path's K (s_j I on the uniform path), so the phases the kernels apply are continuous too.
//
// Mirrors: R_j is still a rotation and the reflection stays in K_j, which then has one negative
// eigenvalue. A mirror with equal singular values (scale -1, 1, 1) has no nearest rotation: every
// reflection axis gives one, up to 180 degrees apart, and one 180 degrees from the parent joint's
// would make DLB's sign choice across the mirror boundary a tie. So a mirrored joint takes the
// rotation nearest to L_j + kMirrorPull |L_j| R_parent: among the near-tied rotations the one nearest
// its parent joint's (the identity for a root), which for a mirror at rest is the identity with the
// reflection in K_j; K_j is then R_j^T L_j, symmetric up to that pull. Single-influence vertices are
// exact whatever R_j is. Blending a mirrored joint with an unmirrored one passes through a singular
// scale phase, as LBS does.
//
// The path a palette takes follows its most general joint: rigid (every K_j within
// kRigidScaleTolerance of I), shared (every K_j the same s I, s > 0, about the origin: the scale of
// the whole rig, a 0.01 armature; it factors out exactly, M_j p = s (R_j p + t_j / s), so the rigid
// kernels blend [R_j | t_j / s] and multiply the position by s), uniform (every K_j within the
// tolerance of s_j I, s_j > 0: the kernels fold the scalar into the blend, 12 floats per joint), or
// general (the two-phase kernel, 20 floats).
#pragma once

#include "dq/dq.h"
#include "skin/contract.h"

#include <span>
#include <string>
#include <vector>

namespace cs::skin {

// Largest |K - I| (rigid) or |K - s I| / s (uniform) element treated as no scale / uniform scale.
// Treating such a joint as rigid (uniform) moves a vertex by at most this times its distance from
// the joint's bind position.
inline constexpr double kRigidScaleTolerance = 1e-5;
// A linear part whose |det| is below this times its largest singular value cubed is singular (a
// zero scale on some axis): reported, and skinned through the general path (finite output).
inline constexpr double kSingularScale = 1e-12;
// How strongly a mirrored joint's rotation is pulled towards its parent's (relative to |L|).
inline constexpr double kMirrorPull = 1e-3;

// The proper rotation nearest to `l` (the maximiser of trace(R^T l); for det l > 0 the rotation of
// its polar decomposition), as a unit quaternion with w >= 0. Defined for singular l too.
glm::dquat nearest_rotation(const glm::dmat3& l);

// One joint's split.
struct JointSplit {
  dq::RigidTransform<double> rigid;  // X_j
  glm::dmat3 scale{1.0};             // K_j
  ScalePath path{ScalePath::kRigid};
  double uniform{1.0};               // s_j = trace(K_j) / 3
  glm::dvec3 singular{1.0};          // singular values of L_j, largest first
  bool mirrored{false};              // det L_j < 0
  bool degenerate{false};            // singular (kSingularScale)
};
// Splits M (affine) about the centre c. `toward`: the rotation a mirrored M's is pulled to (the
// parent joint's).
JointSplit split_joint(const glm::dmat4& m, const glm::dvec3& c, const glm::dquat& toward = glm::dquat(1, 0, 0, 0));

// A palette's split in the form the kernels of its path read.
struct SplitPalette {
  ScalePath path{ScalePath::kRigid};
  std::vector<dq::dualquatd> rigid;   // X_j (scalar part >= 0)
  double shared{1.0};                 // kShared: the scale every joint has (about the origin)
  std::vector<glm::dvec4> uniform;    // kUniform: (s_j, (1 - s_j) e_j)
  std::vector<glm::dmat4> scale;      // kGeneral: P_j = [K_j | c_j]
  std::vector<glm::dvec3> offset;     // c_j (every path; 0 where rigid)
  std::vector<int> parent;            // the parent whose phase c_j continues (-1: a root)
  int deciding_joint{-1};             // the joint that set the path (-1: all rigid)
  JointSplit deciding;                // its split
  int singular_joint{-1};             // the first singular joint, -1 if none
  std::vector<JointSplit> joints;     // every joint's split (rigid.t = m_j - R_j c_j)
  // The scale phase the path's kernels apply to x for joint j: K x + c_j, K as the path takes it.
  glm::dvec3 phase(std::size_t j, const glm::dvec3& x) const;
};
// Splits every M_j with phases continuous at the joints' bind positions `bind_position` (above).
// `at_least` raises the path (a batch whose other instances need more; dlb-scale always kGeneral).
// `parents` (palette parent of each joint, -1 for roots; empty: all roots, every phase about the
// origin) give the continuity and mirrored joints their pull.
void split_palette(std::span<const glm::dmat4> m, std::span<const glm::dvec3> bind_position, ScalePath at_least, SplitPalette& out,
                   std::span<const int> parents = {});

// Why a palette took its path, for run / validate / inspect: rigid_reason() where no joint decided
// (deciding_joint < 0), else describe_split(deciding) + " on joint 'NAME'": "uniform scale 0.01 on
// joint 'hips'", "mirror (det < 0; singular values 1, 1, 1) on joint 'shoulder_L'".
std::string path_reason(int deciding_joint, const JointSplit& deciding, const std::string& joint_name);
std::string describe_split(const JointSplit& j);
std::string rigid_reason();

// The scale phase of a uniform entry as the general path's matrix [s I | o].
inline glm::dmat4 uniform_matrix(const glm::dvec4& u) {
  glm::dmat4 m(u.x);
  m[3] = glm::dvec4(u.y, u.z, u.w, 1.0);
  return m;
}

}  // namespace cs::skin
