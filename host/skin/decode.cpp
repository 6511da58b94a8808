#include "skin/decode.h"

#include <glm/gtc/packing.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace cs::skin {

DecodedVertex decode_vertex(Format f, const float* w) {
  switch (f) {
    case Format::kOct16:
      return {glm::vec3(w[0], w[1], w[2]), decode_oct16(w[3])};
    case Format::kF16: {
      std::uint32_t u[3];
      std::memcpy(u, w, sizeof u);
      const glm::vec2 a = glm::unpackHalf2x16(u[0]), b = glm::unpackHalf2x16(u[1]), c = glm::unpackHalf2x16(u[2]);
      return {glm::vec3(a.x, a.y, b.x), glm::vec3(b.y, c.x, c.y)};
    }
    case Format::kF32:
      break;
  }
  return {glm::vec3(w[0], w[1], w[2]), glm::vec3(w[3], w[4], w[5])};
}

glm::vec3 decode_oct16(float word) {
  std::uint32_t u;
  std::memcpy(&u, &word, 4);
  const float x = std::max(float(std::int16_t(u & 0xffff)) / 32767.f, -1.f), y = std::max(float(std::int16_t(u >> 16)) / 32767.f, -1.f);
  glm::vec3 n(x, y, 1.f - std::abs(x) - std::abs(y));
  if (n.z < 0) {
    const float ox = n.x;
    n.x = (1.f - std::abs(n.y)) * (ox >= 0 ? 1.f : -1.f);
    n.y = (1.f - std::abs(ox)) * (n.y >= 0 ? 1.f : -1.f);
  }
  return glm::normalize(n);
}

}  // namespace cs::skin
