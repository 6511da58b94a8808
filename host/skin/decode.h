// Decoders of the kernels' output formats (abi.h): what a consumer of a crowdskin bake or buffer runs.
#pragma once

#include "skin/contract.h"

#include <glm/glm.hpp>

namespace cs::skin {

// A unit normal from an oct16 word.
glm::vec3 decode_oct16(float word);

struct DecodedVertex {
  glm::vec3 position, normal;
};
// Position and normal of one vertex from its stream_floats(f, ...) words, in any format.
DecodedVertex decode_vertex(Format f, const float* words);

}  // namespace cs::skin
