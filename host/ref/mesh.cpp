#include "ref/mesh.h"

#include <cmath>

namespace cs::ref {
namespace {
bool finite(const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool finite(const glm::dvec4& v) { return finite(glm::dvec3(v)) && std::isfinite(v.w); }
}  // namespace

void validate(const Mesh& mesh, std::size_t joint_count) {
  const std::size_t n = mesh.positions.size();
  if (mesh.influences.size() != n)
    throw InvalidInput("mesh has " + std::to_string(n) + " positions but " + std::to_string(mesh.influences.size()) +
                       " influence sets");
  if (!mesh.normals.empty() && mesh.normals.size() != n)
    throw InvalidInput("mesh has " + std::to_string(n) + " positions but " + std::to_string(mesh.normals.size()) +
                       " normals");
  if (!mesh.tangents.empty() && mesh.tangents.size() != n)
    throw InvalidInput("mesh has " + std::to_string(n) + " positions but " + std::to_string(mesh.tangents.size()) +
                       " tangents");
  for (std::size_t v = 0; v < n; ++v) {
    const std::string at = "vertex " + std::to_string(v);
    if (!finite(mesh.positions[v])) throw InvalidInput(at + ": position is not finite");
    if (!mesh.normals.empty() && !finite(mesh.normals[v])) throw InvalidInput(at + ": normal is not finite");
    if (!mesh.tangents.empty() && !finite(mesh.tangents[v])) throw InvalidInput(at + ": tangent is not finite");
    const Influences& in = mesh.influences[v];
    if (in.count == 0) throw InvalidInput(at + ": has no influences");
    if (in.count > kMaxInfluences)
      throw InvalidInput(at + ": " + std::to_string(in.count) + " influences (at most " +
                         std::to_string(kMaxInfluences) + ")");
    for (int k = 0; k < in.count; ++k) {
      if (in.joint[k] >= joint_count)
        throw InvalidInput(at + ", influence " + std::to_string(k) + ": joint " + std::to_string(in.joint[k]) +
                           " out of range (palette has " + std::to_string(joint_count) + " joints)");
      if (!std::isfinite(in.weight[k]))
        throw InvalidInput(at + ", influence " + std::to_string(k) + ": weight is not finite");
    }
  }
}

std::size_t count_non_finite(const Skinned& s) {
  std::size_t bad = 0;
  for (const auto& p : s.positions) bad += !finite(p);
  for (const auto& p : s.normals) bad += !finite(p);
  for (const auto& p : s.tangents) bad += !finite(p);
  return bad;
}

}  // namespace cs::ref
