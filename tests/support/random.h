// Seeded random inputs for the property tests.
#pragma once

#include "dq/dq.h"

#include <random>

namespace cs::test {

// Named tolerances (double-precision algebra on values of order 1-10).
inline constexpr double kExact = 1e-12;   // identities that hold to rounding
inline constexpr double kTight = 1e-9;    // a few chained operations, trig included

struct Rng {
  std::mt19937_64 gen;
  explicit Rng(unsigned long long seed) : gen(seed) {}
  double uniform(double a = 0.0, double b = 1.0) { return std::uniform_real_distribution<double>(a, b)(gen); }
  double normal() { return std::normal_distribution<double>(0.0, 1.0)(gen); }
  // Uniformly distributed unit quaternion (normalised Gaussian 4-vector).
  dq::Quat<double> rotation() {
    dq::Quat<double> q(normal(), normal(), normal(), normal());
    return glm::normalize(q);
  }
  glm::dvec3 vec3(double s) { return {uniform(-s, s), uniform(-s, s), uniform(-s, s)}; }
  glm::dvec3 unit3() { return glm::normalize(glm::dvec3(normal(), normal(), normal())); }
  // Random rigid transform, translation in [-s, s]^3, random sign.
  dq::dualquatd rigid(double s = 5.0) {
    auto q = dq::from_rotation_translation(rotation(), vec3(s));
    return uniform() < 0.5 ? -q : q;
  }
};

inline double dq_distance(const dq::dualquatd& a, const dq::dualquatd& b) {
  const dq::dualquatd d(a.real - b.real, a.dual - b.dual);
  return std::sqrt(dq::dot4(d.real, d.real) + dq::dot4(d.dual, d.dual));
}
// Distance up to the sign (q and -q are the same transform).
inline double dq_distance_signless(const dq::dualquatd& a, const dq::dualquatd& b) {
  return std::min(dq_distance(a, b), dq_distance(a, -b));
}
inline double mat_distance(const glm::dmat4& a, const glm::dmat4& b) {
  double m = 0;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) m = std::max(m, std::abs(a[c][r] - b[c][r]));
  return m;
}

}  // namespace cs::test
