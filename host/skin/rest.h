// A character's rest data in the kernels' layout (kernels/abi.h), uploaded once per character.
#pragma once

#include "asset/character.h"
#include "ref/mesh.h"

#include <cstdint>
#include <vector>

namespace cs::skin {

// Influence slots: 4 (every vertex has at most 4) or 8.
struct RestData {
  std::uint32_t vertex_count{0};
  std::uint32_t slots{4};
  bool has_tangents{false};
  std::vector<float> geom;       // vertex_count * CS_GEOM_FLOATS
  std::vector<float> tangents;   // vertex_count * 4, empty without tangents
  std::vector<std::uint16_t> joints;
  std::vector<float> weights;
  // The CS_WEIGHTS_RELATIVE kernels' weights (abi.h): w_k / w_0, slot 0 holding w_0.
  std::vector<float> relative_weights;
};

// Packs a reference mesh. Its influences must be sorted by |w| descending (slot 0 the heaviest; see
// sort_by_magnitude); throws std::invalid_argument naming the first vertex that is not.
RestData pack_rest(const ref::Mesh& mesh);
// Packs a loaded character (its weights are positive and already sorted).
RestData pack_rest(const asset::Character& c);
// Sorts each vertex's influences by |w| descending (stable), the order the kernels need.
void sort_by_magnitude(ref::Mesh& mesh);

}  // namespace cs::skin
