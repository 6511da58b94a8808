#include "skin/rest.h"

#include "kernels/abi.h"
#include "ref/character_mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cs::skin {

void sort_by_magnitude(ref::Mesh& mesh) {
  for (auto& in : mesh.influences) {
    std::array<int, ref::kMaxInfluences> order{};
    for (int k = 0; k < in.count; ++k) order[std::size_t(k)] = k;
    std::stable_sort(order.begin(), order.begin() + in.count,
                     [&](int a, int b) { return std::abs(in.weight[std::size_t(a)]) > std::abs(in.weight[std::size_t(b)]); });
    ref::Influences s = in;
    for (int k = 0; k < in.count; ++k) {
      s.joint[std::size_t(k)] = in.joint[std::size_t(order[std::size_t(k)])];
      s.weight[std::size_t(k)] = in.weight[std::size_t(order[std::size_t(k)])];
    }
    in = s;
  }
}

namespace {
// The DLB kernels' degenerate-blend thresholds on |b0|^2 (abi.h: geom's t2, summed in float in slot
// order) and the relative weights w_k / w_0 with their threshold t2 / w_0^2 (0 where w_0 is 0: every
// weight is then 0, and the relative blend gives slot 0's transform, the fallback's).
void write_dq_blend(RestData& r) {
  r.relative_weights.assign(r.weights.size(), 0.f);
  for (std::size_t v = 0; v < r.vertex_count; ++v) {
    const float* w = &r.weights[v * r.slots];
    float sum = 0.f;
    for (std::uint32_t k = 0; k < r.slots; ++k) sum += std::abs(w[k]);
    const float t = CS_DEGENERATE_BLEND * sum;
    float* g = &r.geom[v * CS_GEOM_FLOATS];
    g[CS_GEOM_THRESHOLD] = t * t;
    g[CS_GEOM_THRESHOLD_RELATIVE] = 0.f;
    if (w[0] == 0.f) continue;
    for (std::uint32_t k = 0; k < r.slots; ++k) r.relative_weights[v * r.slots + k] = k == 0 ? w[0] : w[k] / w[0];
    const float tr = t / std::abs(w[0]);
    g[CS_GEOM_THRESHOLD_RELATIVE] = tr * tr;
  }
}
}  // namespace

RestData pack_rest(const ref::Mesh& mesh) {
  RestData r;
  r.vertex_count = std::uint32_t(mesh.vertex_count());
  int most = 1;
  for (const auto& in : mesh.influences) most = std::max(most, int(in.count));
  r.slots = most <= 4 ? 4 : 8;
  r.has_tangents = !mesh.tangents.empty();
  r.geom.resize(std::size_t(r.vertex_count) * CS_GEOM_FLOATS);
  r.joints.assign(std::size_t(r.vertex_count) * r.slots, 0);
  r.weights.assign(std::size_t(r.vertex_count) * r.slots, 0.f);
  if (r.has_tangents) r.tangents.resize(std::size_t(r.vertex_count) * 4);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const auto& p = mesh.positions[v];
    const glm::dvec3 n = mesh.normals.empty() ? glm::dvec3(0, 0, 1) : mesh.normals[v];
    const float g[6] = {float(p.x), float(p.y), float(p.z), float(n.x), float(n.y), float(n.z)};
    std::copy(g, g + 6, r.geom.begin() + std::ptrdiff_t(v * CS_GEOM_FLOATS));
    if (r.has_tangents)
      for (int k = 0; k < 4; ++k) r.tangents[v * 4 + std::size_t(k)] = float(mesh.tangents[v][k]);
    const auto& in = mesh.influences[v];
    for (int k = 0; k < in.count; ++k) {
      if (k > 0 && std::abs(in.weight[std::size_t(k)]) > std::abs(in.weight[std::size_t(k - 1)]))
        throw std::invalid_argument("vertex " + std::to_string(v) + ": influences are not sorted by |weight| (call sort_by_magnitude)");
      r.joints[v * r.slots + std::size_t(k)] = in.joint[std::size_t(k)];
      r.weights[v * r.slots + std::size_t(k)] = float(in.weight[std::size_t(k)]);
    }
  }
  write_dq_blend(r);
  return r;
}

// The character's float data goes through the reference mesh's doubles and back exactly.
RestData pack_rest(const asset::Character& c) { return pack_rest(ref::to_ref_mesh(c)); }

}  // namespace cs::skin
