#include "asset/character.h"

#include "dq/affine.h"

#include <cstdlib>
#include <stdexcept>

namespace cs::asset {

std::vector<Trs> rest_locals(const Character& c) {
  std::vector<Trs> l(c.nodes.size());
  for (std::size_t n = 0; n < c.nodes.size(); ++n) l[n] = c.nodes[n].rest;
  return l;
}

void local_to_model(const Character& c, std::span<const Trs> locals, std::span<glm::dmat4> model) {
  for (std::size_t n = 0; n < c.nodes.size(); ++n) {
    const glm::dmat4 l = locals[n].matrix();
    const int p = c.nodes[n].parent;
    model[n] = p >= 0 ? dq::affine_mul(model[std::size_t(p)], l) : l;
  }
}

int find_clip(const Character& c, const std::string& clip) {
  if (c.clips.empty()) {
    if (!clip.empty()) throw std::invalid_argument("--clip " + clip + ": the model has no animation");
    return -1;
  }
  if (clip.empty()) return 0;
  for (std::size_t k = 0; k < c.clips.size(); ++k)
    if (c.clips[k].name == clip) return int(k);
  char* end = nullptr;
  const long k = std::strtol(clip.c_str(), &end, 10);
  if (*end == '\0' && k >= 0 && std::size_t(k) < c.clips.size()) return int(k);
  std::string names;
  for (std::size_t k2 = 0; k2 < c.clips.size(); ++k2) names += (k2 ? ", " : "") + std::to_string(k2) + " '" + c.clips[k2].name + "'";
  throw std::invalid_argument("--clip " + clip + ": no such clip (the model has " + names + ")");
}

}  // namespace cs::asset
