#include "ref/detail.h"

#include <cmath>

namespace cs::ref {

void validate_palette(std::span<const glm::dmat4> palette, const char* what) {
  for (std::size_t j = 0; j < palette.size(); ++j)
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 3; ++r)
        if (!std::isfinite(palette[j][c][r]))
          throw InvalidInput(std::string(what) + " entry " + std::to_string(j) + " has a non-finite element");
}

void validate_palette(std::span<const dualquatd> palette, const char* what) {
  for (std::size_t j = 0; j < palette.size(); ++j) {
    const dualquatd& q = palette[j];
    const double e[8] = {q.real.w, q.real.x, q.real.y, q.real.z, q.dual.w, q.dual.x, q.dual.y, q.dual.z};
    for (double x : e)
      if (!std::isfinite(x))
        throw InvalidInput(std::string(what) + " entry " + std::to_string(j) + " has a non-finite element");
    if (!dq::is_unit(q, 1e-6))
      throw InvalidInput(std::string(what) + " entry " + std::to_string(j) + " is not a unit dual quaternion");
  }
}

namespace detail {

glm::dmat4 blend_matrices(const Influences& in, std::span<const glm::dmat4> palette) {
  glm::dmat4 m(0.0);
  for (int k = 0; k < in.count; ++k) m += palette[in.joint[k]] * in.weight[k];
  m[0][3] = m[1][3] = m[2][3] = 0.0;
  m[3][3] = 1.0;
  return m;
}

glm::dmat3 cofactor(const glm::dmat3& m) {
  // Columns of the cofactor matrix are cross products of the columns of m.
  return glm::dmat3(glm::cross(m[1], m[2]), glm::cross(m[2], m[0]), glm::cross(m[0], m[1]));
}

namespace {
glm::dvec3 through(const glm::dmat3& a, const glm::dmat3& b, const glm::dvec3& v) {
  constexpr double kCollapsed = 1e-12;
  const glm::dvec3 x = a * v;
  const double lx = glm::length(x);
  if (lx > kCollapsed * glm::length(v)) return x / lx;
  const glm::dvec3 y = b * v;
  const double ly = glm::length(y);
  if (ly > kCollapsed * glm::length(v)) return y / ly;
  return v;
}
}  // namespace

glm::dvec3 transform_normal(const glm::dmat3& m, const glm::dmat3& fallback, const glm::dvec3& n) {
  return through(cofactor(m), cofactor(fallback), n);
}
glm::dvec3 transform_direction(const glm::dmat3& m, const glm::dmat3& fallback, const glm::dvec3& t) {
  return through(m, fallback, t);
}

Skinned shaped_like(const Mesh& mesh) {
  Skinned s;
  s.positions.resize(mesh.positions.size());
  s.normals.resize(mesh.normals.size());
  s.tangents.resize(mesh.tangents.size());
  return s;
}

}  // namespace detail

Skinned skin_lbs(const Mesh& mesh, std::span<const glm::dmat4> palette) {
  validate(mesh, palette.size());
  validate_palette(palette, "LBS palette");
  Skinned out = detail::shaped_like(mesh);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const Influences& in = mesh.influences[v];
    const glm::dmat4 m = detail::blend_matrices(in, palette);
    out.positions[v] = glm::dvec3(m * glm::dvec4(mesh.positions[v], 1.0));
    std::array<double, kMaxInfluences> w{};
    for (int k = 0; k < in.count; ++k) w[k] = in.weight[k];
    const glm::dmat3 heavy(palette[in.joint[dq::heaviest(std::span<const double>(w.data(), in.count))]]);
    if (!mesh.normals.empty()) out.normals[v] = detail::transform_normal(glm::dmat3(m), heavy, mesh.normals[v]);
    if (!mesh.tangents.empty()) {
      const glm::dvec4 t = mesh.tangents[v];
      out.tangents[v] = glm::dvec4(detail::transform_direction(glm::dmat3(m), heavy, glm::dvec3(t)), t.w);
    }
  }
  return out;
}

}  // namespace cs::ref
