// Axis-aligned bounds of a point set and their diagonal: the scale that placement, tolerances and
// framing are relative to.
#pragma once

#include <glm/glm.hpp>

#include <limits>
#include <vector>

namespace cs::asset {

template <class V> struct Bounds {
  V lo{std::numeric_limits<typename V::value_type>::max()};
  V hi{std::numeric_limits<typename V::value_type>::lowest()};
  void add(const V& p) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  // The diagonal's length in double (0 for no points).
  double diagonal() const { return hi.x < lo.x ? 0.0 : glm::length(glm::dvec3(hi - lo)); }
};

template <class V> Bounds<V> bounds_of(const std::vector<V>& points) {
  Bounds<V> b;
  for (const V& p : points) b.add(p);
  return b;
}

}  // namespace cs::asset
