#include "asset/lod.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <stdexcept>

namespace cs::asset {

int lod_of_name(const std::string& name) {
  std::size_t end = name.size(), digits = end;
  while (digits > 0 && std::isdigit(static_cast<unsigned char>(name[digits - 1]))) --digits;
  if (digits == end || digits < 3 || end - digits > 3) return -1;
  auto up = [&](std::size_t i) { return char(std::toupper(static_cast<unsigned char>(name[i]))); };
  if (up(digits - 3) != 'L' || up(digits - 2) != 'O' || up(digits - 1) != 'D') return -1;
  if (digits > 3) {
    const char sep = name[digits - 4];
    // "…LOD1" glued to a word is a LOD only after a separator or a lower-case letter ("BodyLOD1").
    if (!(sep == '_' || sep == '.' || sep == '-' || sep == ' ' || std::islower(static_cast<unsigned char>(sep)))) return -1;
  }
  return std::stoi(name.substr(digits));
}

namespace {

// c with the parts for which keep(part) holds: their vertices renumbered in order, their triangles
// remapped.
template <class Keep> Character with_parts(const Character& c, Keep keep) {
  Character out = c;
  out.parts.clear();
  out.indices.clear();
  RestMesh& m = out.mesh;
  m = RestMesh{};
  const bool tangents = c.has_tangents(), uvs = !c.mesh.uvs.empty();
  for (const Part& p : c.parts) {
    if (!keep(p)) continue;
    Part q = p;
    q.vertex_offset = std::uint32_t(m.positions.size());
    q.index_offset = std::uint32_t(out.indices.size());
    for (std::uint32_t v = p.vertex_offset; v < p.vertex_offset + p.vertex_count; ++v) {
      m.positions.push_back(c.mesh.positions[v]);
      m.normals.push_back(c.mesh.normals[v]);
      if (tangents) m.tangents.push_back(c.mesh.tangents[v]);
      if (uvs) m.uvs.push_back(c.mesh.uvs[v]);
      m.influence_count.push_back(c.mesh.influence_count[v]);
      m.joints.push_back(c.mesh.joints[v]);
      m.weights.push_back(c.mesh.weights[v]);
    }
    for (std::uint32_t i = p.index_offset; i < p.index_offset + p.index_count; ++i)
      out.indices.push_back(c.indices[i] - p.vertex_offset + q.vertex_offset);
    out.parts.push_back(q);
  }
  return out;
}

std::string part_node_name(const Character& c, const Part& p) {
  for (const Node& n : c.nodes)
    if (n.source == p.node) return n.name;
  return "";
}

}  // namespace

std::vector<Character> split_lods(const Character& c) {
  std::map<int, int> lods;  // LOD -> parts
  std::vector<int> part_lod;
  for (const Part& p : c.parts) {
    part_lod.push_back(lod_of_name(part_node_name(c, p)));
    if (part_lod.back() >= 0) ++lods[part_lod.back()];
  }
  if (lods.empty()) return {c};
  int k = 0;
  for (const auto& [lod, n] : lods) {
    if (lod != k)
      throw std::invalid_argument((c.source.empty() ? std::string("the character") : c.source) + ": mesh nodes are named for LOD " +
                                  std::to_string(lod) + " but not for LOD " + std::to_string(k) + " (LODs must be 0..n)");
    ++k;
  }
  std::vector<Character> out;
  for (int lod = 0; lod < k; ++lod) {
    std::size_t i = 0;
    out.push_back(with_parts(c, [&](const Part&) {
      const int l = part_lod[i++];
      return l < 0 || l == lod;
    }));
  }
  return out;
}

Character with_mesh_of(const Character& base, const Character& lod) {
  const std::string file = lod.source.empty() ? std::string("the LOD") : lod.source;
  if (lod.joints.size() != base.joints.size())
    throw std::invalid_argument(file + ": " + std::to_string(lod.joints.size()) + " palette joints, but LOD 0 (" + base.source + ") has " +
                                std::to_string(base.joints.size()) + " (a LOD must be skinned to the same skeleton)");
  for (std::size_t j = 0; j < base.joints.size(); ++j) {
    if (joint_name(lod, j) != joint_name(base, j))
      throw std::invalid_argument(file + ": palette joint " + std::to_string(j) + " is '" + joint_name(lod, j) + "', LOD 0's is '" +
                                  joint_name(base, j) + "'");
    const glm::dmat4 &a = lod.joints[j].inverse_bind, &b = base.joints[j].inverse_bind;
    double diff = 0, size = 1e-12;
    for (int col = 0; col < 4; ++col)
      for (int r = 0; r < 4; ++r) {
        diff = std::max(diff, std::abs(a[col][r] - b[col][r]));
        size = std::max(size, std::abs(b[col][r]));
      }
    if (diff > 1e-4 * size)
      throw std::invalid_argument(file + ": the inverse bind matrix of joint '" + joint_name(base, j) + "' differs from LOD 0's by " +
                                  std::to_string(diff) + " (a LOD must have the same bind pose)");
  }
  Character out = base;
  out.parts = lod.parts;
  out.mesh = lod.mesh;
  out.indices = lod.indices;
  return out;
}

}  // namespace cs::asset
