// The mesh the double-precision CPU reference skins: rest positions, optional normals and tangents,
// and up to 8 (joint, weight) influences per vertex. Weights may be negative (the paper allows it)
// and need not sum to 1; each method states what it does with them.
#pragma once

#include <glm/glm.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace cs::ref {

inline constexpr int kMaxInfluences = 8;

struct Influences {
  std::uint8_t count{0};                        // 0..kMaxInfluences used slots
  std::array<std::uint16_t, kMaxInfluences> joint{};
  std::array<double, kMaxInfluences> weight{};
};

struct Mesh {
  std::vector<glm::dvec3> positions;
  std::vector<glm::dvec3> normals;   // empty: no normals (else one per vertex)
  std::vector<glm::dvec4> tangents;  // empty: no tangents (else one per vertex; w is kept)
  std::vector<Influences> influences;  // one per vertex
  std::size_t vertex_count() const { return positions.size(); }
};

// Skinned streams; normals/tangents are empty when the mesh has none.
struct Skinned {
  std::vector<glm::dvec3> positions;
  std::vector<glm::dvec3> normals;
  std::vector<glm::dvec4> tangents;
};

// Thrown for a mesh or palette that cannot be skinned; the message names the vertex, the slot and
// the rule ("vertex 12, influence 3: joint 60 out of range (palette has 54 joints)").
struct InvalidInput : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// Checks stream sizes, influence counts, joint indices against `joint_count`, and finiteness.
// Throws InvalidInput. Every reference method calls it first.
void validate(const Mesh& mesh, std::size_t joint_count);

// Counts of the non-finite values in a result (0 for a good one).
std::size_t count_non_finite(const Skinned& s);

}  // namespace cs::ref
