// Crowd instances of one character (clip, time offset, speed, wrap, proportion scales) and their
// palettes at a time, shared by validate, run and bake.
#pragma once

#include "anim/pose.h"
#include "cl/skinner.h"
#include "ref/skin.h"

#include <cstdint>
#include <vector>

namespace cs::app {

struct InstanceSpec {
  int clip{-1};          // -1: the rest pose
  double time_offset{0};
  double speed{1};
  anim::Wrap wrap{anim::Wrap::kLoop};
  std::vector<glm::dmat3> proportion;  // per palette joint local scale S_j (two-phase); empty: none
  glm::dmat4 root{1.0};                // placement of the instance in the world (applied to every joint)
  double time(double t) const { return time_offset + speed * t; }
};

// `n` instances with clips cycling through the character's clips, seeded random time offsets within
// the clip and speeds in [0.8, 1.25]; with `proportions`, about a third of the joints get a random
// local scale in [0.85, 1.2] per axis (the crowd's proportion variety). n == 1 and vary == false
// gives instance 0 exactly as the file animates it: clip 0, offset 0, speed 1, clamped.
std::vector<InstanceSpec> varied_instances(const asset::Character& c, std::uint32_t n, std::uint64_t seed, bool vary,
                                           bool proportions);

// The double-precision palette of one instance at time t for a method: LBS matrices; DLB dual
// quaternions (scalar part >= 0 for kDlb, signed against the parent for kDlbPrecomputed); two-phase
// C' matrices and C'' dual quaternions (signed against the parent).
// `bind`: the character's anim::two_phase_bind(), computed once (nullptr: two-phase computes it). With
// it, the DLB methods compose dual quaternions directly where the rig is rigid (anim::rigid_dq_skinning:
// the same palette up to rounding, about 2x the speed: BM_Pose/1/0 against /1/1); without it, the matrix path.
cl::InstancePalette instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, cl::Method method,
                                     const anim::TwoPhaseBind* bind = nullptr);
// The same into `out`, reusing its memory (a crowd's pose threads call this per instance per frame).
void instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, cl::Method method,
                      const anim::TwoPhaseBind* bind, cl::InstancePalette& out);

// The double-precision reference result of a kernel method for one instance's palette (what every
// kernel is checked against).
ref::Skinned reference_skin(cl::Method method, const ref::Mesh& mesh, const cl::InstancePalette& p);

}  // namespace cs::app
