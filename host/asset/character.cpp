#include "asset/character.h"

#include "dq/affine.h"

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

}  // namespace cs::asset
