#include "demo/candy_wrapper.h"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cs::demo {

CandyWrapper make_candy_wrapper(int rings, int segments, glm::dvec3 offset) {
  if (rings < 3 || rings % 2 == 0) throw std::invalid_argument("candy wrapper: rings must be odd and >= 3");
  if (segments < 3) throw std::invalid_argument("candy wrapper: segments must be >= 3");
  CandyWrapper c;
  c.rings = rings;
  c.segments = segments;
  c.offset = offset;
  for (int r = 0; r < rings; ++r) {
    const double x = 2.0 * r / (rings - 1);
    const double w1 = std::clamp(x - 0.5, 0.0, 1.0);
    for (int s = 0; s < segments; ++s) {
      const double a = 2.0 * glm::pi<double>() * s / segments;
      const glm::dvec3 radial(0.0, std::cos(a), std::sin(a));
      c.mesh.positions.push_back(glm::dvec3(x, 0.0, 0.0) + radial + offset);
      c.mesh.normals.push_back(radial);
      c.mesh.tangents.push_back(glm::dvec4(0.0, -std::sin(a), std::cos(a), 1.0));
      ref::Influences in;
      in.count = 2;
      in.joint = {0, 1};
      in.weight = {1.0 - w1, w1};
      c.mesh.influences.push_back(in);
    }
  }
  return c;
}

std::vector<glm::dmat4> twist_palette_matrices(const CandyWrapper& c, double angle) {
  const glm::dvec3 centre = glm::dvec3(1.0, 0.0, 0.0) + c.offset;
  glm::dmat4 m = glm::translate(glm::dmat4(1.0), centre);
  m = glm::rotate(m, angle, glm::dvec3(1.0, 0.0, 0.0));
  m = glm::translate(m, -centre);
  return {glm::dmat4(1.0), m};
}

std::vector<dq::dualquatd> twist_palette(const CandyWrapper& c, double angle) {
  const glm::dvec3 centre = glm::dvec3(1.0, 0.0, 0.0) + c.offset;
  const dq::Quat<double> r = glm::angleAxis(angle, glm::dvec3(1.0, 0.0, 0.0));
  // T(centre) R T(-centre): rotate, then translate by centre - R centre.
  const glm::dvec3 t = centre - dq::rotate_vector(r, centre);
  return {dq::identity<double>(), dq::from_rotation_translation(r, t)};
}

RingStats ring_stats(const CandyWrapper& c, const std::vector<glm::dvec3>& positions, int ring) {
  RingStats st;
  glm::dvec2 centroid(0.0);
  for (int s = 0; s < c.segments; ++s) {
    const glm::dvec3 p = positions[c.vertex(ring, s)] - c.offset;
    const glm::dvec2 yz(p.y, p.z);
    st.mean_radius += glm::length(yz);
    centroid += yz;
  }
  st.mean_radius /= c.segments;
  st.centre_drift = glm::length(centroid / double(c.segments));
  return st;
}

std::vector<glm::uvec3> side_triangles(const CandyWrapper& c) {
  std::vector<glm::uvec3> t;
  for (int r = 0; r + 1 < c.rings; ++r)
    for (int s = 0; s < c.segments; ++s) {
      const int s1 = (s + 1) % c.segments;
      const auto a = unsigned(c.vertex(r, s)), b = unsigned(c.vertex(r + 1, s)), d = unsigned(c.vertex(r, s1)),
                 e = unsigned(c.vertex(r + 1, s1));
      t.push_back({a, d, b});
      t.push_back({b, d, e});
    }
  return t;
}

double enclosed_volume(const CandyWrapper& c, const std::vector<glm::dvec3>& positions) {
  auto tet = [](const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& d) { return glm::dot(a, glm::cross(b, d)) / 6.0; };
  double v = 0;
  for (const auto& t : side_triangles(c)) v += tet(positions[t.x], positions[t.y], positions[t.z]);
  for (int end = 0; end < 2; ++end) {
    const int r = end == 0 ? 0 : c.rings - 1;
    glm::dvec3 centre(0.0);
    for (int s = 0; s < c.segments; ++s) centre += positions[c.vertex(r, s)];
    centre /= double(c.segments);
    for (int s = 0; s < c.segments; ++s) {
      const glm::dvec3& a = positions[c.vertex(r, s)];
      const glm::dvec3& b = positions[c.vertex(r, (s + 1) % c.segments)];
      v += end == 0 ? tet(centre, b, a) : tet(centre, a, b);  // outward: -x at the start, +x at the end
    }
  }
  return std::abs(v);
}

}  // namespace cs::demo
