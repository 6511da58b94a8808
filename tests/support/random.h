// Seeded random inputs for the property tests.
#pragma once

#include "dq/dq.h"

#include <glm/gtc/constants.hpp>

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
  // A random affine skinning matrix of the kinds exporters write: rotations (a quarter of them within
  // 0.01 rad of 180 degrees), scales from 0.001 to 1000 (log-uniform): none, uniform, per-axis, a
  // shear (a rotated axis-scaled matrix times a non-uniform scale), or mirrored (one axis negated);
  // translation in [-s, s]^3.
  glm::dmat4 affine(double s = 5.0) {
    auto rot = [&] {
      if (uniform() < 0.25) return glm::angleAxis(glm::pi<double>() - uniform(0.0, 0.01), unit3());
      return rotation();
    };
    auto sc = [&] { return std::exp(uniform(std::log(1e-3), std::log(1e3))); };
    glm::dmat3 l = glm::mat3_cast(rot());
    const double kind = uniform();
    if (kind < 0.2) {
    } else if (kind < 0.45) {
      l *= sc();
    } else if (kind < 0.65) {
      l = l * glm::dmat3(glm::dvec3(sc(), 0, 0), glm::dvec3(0, sc(), 0), glm::dvec3(0, 0, sc()));
    } else if (kind < 0.85) {
      const glm::dmat3 d(glm::dvec3(sc(), 0, 0), glm::dvec3(0, sc(), 0), glm::dvec3(0, 0, sc()));
      l = l * d * glm::mat3_cast(rotation());
    } else {
      l = l * glm::dmat3(glm::dvec3(-sc(), 0, 0), glm::dvec3(0, sc(), 0), glm::dvec3(0, 0, sc()));
    }
    glm::dmat4 m(l);
    m[3] = glm::dvec4(vec3(s), 1.0);
    return m;
  }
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
