// Crowd instances of one character (clip, time offset, speed, wrap, proportion scales, placement)
// and their palettes at a time: what the Service, validate, run and bake pose.
#pragma once

#include "anim/pose.h"
#include "anim/two_phase_palette.h"
#include "skin/palette.h"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cs::anim {

// One clip of a blend: sampled at time_offset + speed * t, weighted by weight times the joint's
// entry of joint_weights (per palette joint, in [0, 1]; empty: 1 for every joint).
struct ClipLayer {
  int clip{-1};
  double weight{1};
  double time_offset{0};
  double speed{1};
  asset::Wrap wrap{asset::Wrap::kLoop};
  std::vector<double> joint_weights;
  double time(double t) const { return time_offset + speed * t; }
};

// A pose the engine computed (its own animation system): per palette joint, either the joint's
// model-space matrix G_j (skinning matrix root G_j IBM_j), or its local transform (the other nodes
// keep their rest transforms).
struct FedPose {
  std::vector<glm::dmat4> model;
  std::vector<asset::Trs> locals;
};

struct InstanceSpec {
  int clip{-1};          // -1: the rest pose
  double time_offset{0};
  double speed{1};
  asset::Wrap wrap{asset::Wrap::kLoop};
  std::vector<glm::dmat3> proportion;  // per palette joint local scale S_j (two-phase); empty: none
  glm::dmat4 root{1.0};                // placement of the instance in the world (applied to every joint)
  // Not empty: the instance plays these clips blended in local space (pose_locals) instead of `clip`.
  std::vector<ClipLayer> layers;
  // Set: the engine's pose instead of any clip (shared: the Service keeps it between frames).
  std::shared_ptr<const FedPose> fed;
  double time(double t) const { return time_offset + speed * t; }
};

// The local transform of every node of an instance at time t, without an engine-fed model pose:
// its clip sampled, the engine's joint locals over the rest pose, or its layers blended as
// ozz-animation's BlendingJob does: per node, with each layer's weight w_i (times its joint weight),
// translation and scale are the w-weighted means, the rotation the normalised w-weighted sum of the
// quaternions, each flipped to the hemisphere of the sum so far (the shortest path); a node whose
// weights sum to 0 keeps its rest transform.
void pose_locals(const asset::Character& c, const InstanceSpec& spec, double t, std::vector<asset::Trs>& out);

// anim/instance.h's varied_descs as the pose evaluates them (kernel-level tools and tests).
std::vector<InstanceSpec> varied_instances(const asset::Character& c, std::uint32_t n, std::uint64_t seed, bool vary,
                                           bool proportions);

// The skinning matrices that define the result of one instance at time t (glTF: LBS of them):
// M_j = root G_j IBM_j, and for dlb-scale with proportions Z_j = G''_j S_j IBM_j, where S_j is the
// instance's proportion of joint j (in the joint's local frame, after its node scale) and G''_j is
// G_j with each bone from the parent joint elongated by the parent's proportion (the paper's
// Section 4.2 elongation, composed with the rig's own, propagating, scale). `bind`: as below.
// With proportions, Z_j = M''_j C'_j: C'_j = A''_j S_j A_j^-1 is the paper's phase one (rest space
// to the proportioned rest space, A''_j the bind with elongated bones) and M''_j = G''_j A''_j^-1
// the rig's pose from there; `split` gets both and the proportioned bind positions (translations of
// A''_j), which split_to_palette takes.
struct ProportionSplit {
  std::vector<glm::dmat4> rig, phase;  // M''_j, C'_j
  std::vector<glm::dvec3> bind_position;
};
void truth_matrices(const asset::Character& c, const InstanceSpec& spec, double t, skin::Method method, const anim::TwoPhaseBind* bind,
                    std::vector<glm::dmat4>& out, ProportionSplit* split = nullptr);

// The palette of a dual quaternion method from skinning matrices `m` (skin::split_palette about the
// bind positions `c`; `parents`: the palette parents, for the shared centres and the mirror pull):
// the path, the scale phase of that path (kGeneral at least for dlb-scale), the rigid parts with
// scalar part >= 0 and the joint that decided. `pre`, when given (dlb-scale's proportion phase C'_j),
// is applied before the scale phase: P_j C'_j. Signs against the parent are the caller's
// (instance_palette makes them).
void split_to_palette(skin::Method method, std::span<const glm::dmat4> m, std::span<const glm::dvec3> c, skin::InstancePalette& out,
                      std::span<const int> parents = {}, std::span<const glm::dmat4> pre = {});

// The double-precision palette of one instance at time t for a method: LBS matrices M_j; for the
// dual quaternion methods the split of truth_matrices (skin/scale_split.h: rigid parts with scalar
// part >= 0 for kDlb, signed against the parent for kDlbPrecomputed and kDlbScale, and the scale
// phase of the palette's path; dlb-scale always takes the general path).
// `bind`: the character's anim::two_phase_bind(), computed once (nullptr: two-phase computes it). With
// it, the DLB methods compose dual quaternions directly where the rig is rigid (anim::rigid_dq_skinning:
// the same palette up to rounding, about 2x the speed: BM_Pose/1/0 against /1/1); without it, the matrix path.
skin::InstancePalette instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, skin::Method method,
                                     const anim::TwoPhaseBind* bind = nullptr);
// The same into `out`, reusing its memory (a crowd's pose threads call this per instance per frame).
void instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, skin::Method method,
                      const anim::TwoPhaseBind* bind, skin::InstancePalette& out);

// The scale a rig carries (crowdskin inspect), from its skinning matrices at rest and at 64 times of
// each clip: `kind` is "none", "global uniform S", "per-joint uniform", or "non-uniform" (shear
// included), with "animated" where the scales change over a clip; the mirrored and the singular
// (zero-scale) joints that influence vertices are named, with where the singular one was seen.
struct RigScale {
  std::string kind;
  bool animated{false};
  skin::ScalePath path{skin::ScalePath::kRigid};  // the most general path any sample took (DLB)
  std::string path_reason;
  std::vector<std::string> mirrored, singular;
  std::string singular_where;  // "clip 'walk' at 0.25 s" or "the rest pose"
  std::string summary() const; // one line
};
RigScale rig_scale(const asset::Character& c);

}  // namespace cs::anim
