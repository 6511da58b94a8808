#include "ref/character_mesh.h"

namespace cs::ref {

Mesh to_ref_mesh(const asset::Character& c) {
  const asset::RestMesh& rm = c.mesh;
  Mesh m;
  m.positions.assign(rm.positions.begin(), rm.positions.end());
  m.normals.assign(rm.normals.begin(), rm.normals.end());
  m.tangents.assign(rm.tangents.begin(), rm.tangents.end());
  m.influences.resize(rm.vertex_count());
  for (std::size_t v = 0; v < rm.vertex_count(); ++v) {
    Influences& in = m.influences[v];
    in.count = rm.influence_count[v];
    for (int k = 0; k < in.count; ++k) {
      in.joint[std::size_t(k)] = rm.joints[v][std::size_t(k)];
      in.weight[std::size_t(k)] = rm.weights[v][std::size_t(k)];
    }
  }
  return m;
}

}  // namespace cs::ref
