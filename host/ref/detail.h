// Helpers shared by the reference methods (not part of the public API).
#pragma once

#include "ref/skin.h"

#include <array>

namespace cs::ref::detail {

// The influences of one vertex gathered as contiguous arrays.
struct Gathered {
  int n{0};
  std::array<double, kMaxInfluences> w{};
  std::array<dualquatd, kMaxInfluences> q{};
};
inline Gathered gather(const Influences& in, std::span<const dualquatd> palette) {
  Gathered g;
  g.n = in.count;
  for (int k = 0; k < g.n; ++k) {
    g.w[k] = in.weight[k];
    g.q[k] = palette[in.joint[k]];
  }
  return g;
}

// The rigid blend of one vertex's gathered influences (ref::RigidBlend), as a unit dual quaternion.
dualquatd blend_rigid(const Gathered& g, RigidBlend blend, Antipodality mode);

// sum w_i C_i over the vertex's influences (3x4 affine part; last row 0 0 0 1).
glm::dmat4 blend_matrices(const Influences& in, std::span<const glm::dmat4> palette);

// Cofactor of the 3x3 part: det(M) M^-T, defined for singular M too.
glm::dmat3 cofactor(const glm::dmat3& m);

// A normal through the cofactor of `m`, falling back to `fallback` when that collapses, renormalised.
glm::dvec3 transform_normal(const glm::dmat3& m, const glm::dmat3& fallback, const glm::dvec3& n);

// A surface direction (tangent xyz) through `m`, with the same fallback, renormalised.
glm::dvec3 transform_direction(const glm::dmat3& m, const glm::dmat3& fallback, const glm::dvec3& t);

// Writes vertex v of `out` from `p` (and n, t of `mesh`) through the unit dual quaternion `b`.
inline void apply_rigid(const dualquatd& b, const glm::dvec3& p, const Mesh& mesh, std::size_t v, Skinned& out) {
  out.positions[v] = dq::transform_point(b, p);
  if (!mesh.normals.empty()) out.normals[v] = dq::rotate_vector(b.real, mesh.normals[v]);
  if (!mesh.tangents.empty()) {
    const glm::dvec4 t = mesh.tangents[v];
    out.tangents[v] = glm::dvec4(dq::rotate_vector(b.real, glm::dvec3(t)), t.w);
  }
}

// Allocates an output shaped like `mesh`.
Skinned shaped_like(const Mesh& mesh);

}  // namespace cs::ref::detail
