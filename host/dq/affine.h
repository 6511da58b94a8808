// Affine 4x4 matrices (last row 0 0 0 1, as every TRS and joint matrix is): product and inverse.
#pragma once

#include <glm/glm.hpp>

namespace cs::dq {

// Inverse of an affine [L | t]: [L^-1 | -L^-1 t] (a 3x3 inverse where glm::inverse takes a 4x4 one).
inline glm::dmat4 affine_inverse(const glm::dmat4& m) {
  const glm::dmat3 li = glm::inverse(glm::dmat3(m));
  glm::dmat4 r(li);
  r[3] = glm::dvec4(-(li * glm::dvec3(m[3])), 1.0);
  return r;
}

// a * b for affine matrices (last row 0 0 0 1, as every TRS and joint matrix is): 36 multiplies
// instead of a 4x4 product's 64, the same result up to rounding.
inline glm::dmat4 affine_mul(const glm::dmat4& a, const glm::dmat4& b) {
  const glm::dmat3 l(a);
  glm::dmat4 r(l * glm::dmat3(b));
  r[3] = glm::dvec4(l * glm::dvec3(b[3]) + glm::dvec3(a[3]), 1.0);
  return r;
}

}  // namespace cs::dq
