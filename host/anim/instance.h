// The one description of an instance (crowdskin::InstanceDesc, the public header's), from which every
// tool and the Service build the pose's own form once: spec_of checks it against its character and
// converts it; varied_descs makes a varied crowd of them (run, bake, validate, render, benchmarks).
#pragma once

#include "anim/crowd.h"
#include "asset/character.h"
#include "crowdskin/crowdskin.h"

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace crowdskin {  // the public matrices and GLM's (column-major both)

inline glm::dmat4 to_glm(const Mat4& a) {
  glm::dmat4 r;
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 4; ++k) r[c][k] = a.m[4 * c + k];
  return r;
}
inline glm::dmat3 to_glm(const Mat3& a) {
  glm::dmat3 r;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) r[c][k] = a.m[3 * c + k];
  return r;
}
inline std::vector<Mat3> to_mat3s(const std::vector<glm::dmat3>& v) {
  std::vector<Mat3> r;
  r.reserve(v.size());
  for (const auto& m : v) r.push_back(Mat3::from(m));
  return r;
}

}  // namespace crowdskin

namespace cs::anim {

// A clip index of character c, checked; -1 (the rest pose) allowed; clip 0 of a model without
// animation is its rest pose (the default of InstanceDesc). Throws std::invalid_argument (`call`: ...).
int clip_of(const asset::Character& c, int clip, const char* call);

// Description `d` (its character's index not checked here) as the pose evaluates it. Throws
// std::invalid_argument prefixed by `call` for an unknown clip, proportions of another joint count, a
// time offset, speed or transform that is not finite, or layers whose weights are not >= 0 with a
// positive sum or whose joint weights are not one per joint in [0, 1].
InstanceSpec spec_of(const asset::Character& c, const crowdskin::InstanceDesc& d, const char* call);

// `n` instances of character `character` (the Service's index) with clips cycling through c's
// clips, seeded random time offsets within the clip and speeds in [0.8, 1.25]; with `proportions`,
// about a third of the joints get a random local scale in [0.85, 1.2] per axis (the crowd's
// proportion variety). n == 1 and vary == false gives instance 0 exactly as the file animates it:
// clip 0, offset 0, speed 1, clamped.
std::vector<crowdskin::InstanceDesc> varied_descs(const asset::Character& c, int character, std::uint32_t n, std::uint64_t seed, bool vary,
                                                  bool proportions);

}  // namespace cs::anim
