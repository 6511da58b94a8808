// The candy-wrapper arm (paper, Fig. 4): a cylinder of radius 1 along +x from x = 0 to x = 2,
// shifted by `offset`, bound to two joints: joint 0 at the start, joint 1 at the middle (x = 1).
// Weights ramp linearly from (1, 0) at x = 0.5 to (0, 1) at x = 1.5, so the middle ring is 0.5/0.5.
#pragma once

#include "dq/dq.h"
#include "ref/mesh.h"

#include <vector>

namespace cs::demo {

struct CandyWrapper {
  ref::Mesh mesh;
  int rings{0};
  int segments{0};
  glm::dvec3 offset{0.0};
  int middle_ring() const { return rings / 2; }
  // Vertex index of (ring, segment).
  std::size_t vertex(int ring, int segment) const { return std::size_t(ring) * std::size_t(segments) + std::size_t(segment); }
};

// rings must be odd (>= 3) so a ring sits exactly at the middle; segments >= 3.
CandyWrapper make_candy_wrapper(int rings = 21, int segments = 24, glm::dvec3 offset = glm::dvec3(0.0));

// Joint 0 fixed; joint 1 twisted by `angle` radians about the cylinder axis, about its own centre.
std::vector<dq::dualquatd> twist_palette(const CandyWrapper& c, double angle);
std::vector<glm::dmat4> twist_palette_matrices(const CandyWrapper& c, double angle);

// Mean distance from the cylinder axis of the vertices of `ring` in `positions`, and the mean
// distance of their centroid from the axis (0 when the ring stays centred).
struct RingStats {
  double mean_radius{0};
  double centre_drift{0};
};
RingStats ring_stats(const CandyWrapper& c, const std::vector<glm::dvec3>& positions, int ring);

// Triangles of the side surface (two per quad between neighbouring rings), outward-facing at rest.
std::vector<glm::uvec3> side_triangles(const CandyWrapper& c);

// Volume enclosed by the side surface closed with flat fans around the centroids of the end rings
// (divergence theorem), for `positions` of the mesh deformed any way.
double enclosed_volume(const CandyWrapper& c, const std::vector<glm::dvec3>& positions);

}  // namespace cs::demo
