#include "asset/synthetic.h"

#include "asset/character.h"

#include <algorithm>
#include <numeric>
#include <random>
#include <stdexcept>

namespace cs::asset {

Character make_synthetic(std::uint32_t vertices, std::uint32_t joints, std::uint32_t influences, std::uint64_t seed) {
  if (vertices == 0 || joints == 0 || influences == 0 || influences > std::uint32_t(kMaxInfluences) || influences > joints)
    throw std::invalid_argument("synthetic character needs V >= 1, 1 <= K <= 8 and K <= J");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Character c;
  c.source = "synthetic:" + std::to_string(vertices) + "," + std::to_string(joints) + "," + std::to_string(influences);
  for (std::uint32_t j = 0; j < joints; ++j) {
    Node n;
    n.name = "joint" + std::to_string(j);
    n.parent = j == 0 ? -1 : int(rng() % j);
    n.rest.translation = j == 0 ? glm::dvec3(0.0) : glm::dvec3(u(rng), u(rng), u(rng)) * 0.3;
    c.nodes.push_back(n);
  }
  std::vector<glm::dmat4> model(joints);
  local_to_model(c, rest_locals(c), model);
  Skin s;
  s.name = "skin";
  s.source = 0;
  s.joint_count = int(joints);
  c.skins.push_back(s);
  for (std::uint32_t j = 0; j < joints; ++j) {
    Joint jt;
    jt.node = int(j);
    jt.inverse_bind = glm::inverse(model[j]);
    jt.parent = c.nodes[j].parent;
    c.joints.push_back(jt);
  }
  std::vector<std::uint16_t> all(joints);
  std::iota(all.begin(), all.end(), std::uint16_t(0));
  for (std::uint32_t v = 0; v < vertices; ++v) {
    c.mesh.positions.emplace_back(u(rng), u(rng), u(rng));
    c.mesh.normals.push_back(glm::normalize(glm::vec3(float(u(rng)), float(u(rng)), float(u(rng))) + glm::vec3(0, 0, 1e-3f)));
    std::shuffle(all.begin(), all.end(), rng);
    std::vector<std::pair<float, std::uint16_t>> w;
    float sum = 0;
    for (std::uint32_t k = 0; k < influences; ++k) {
      const float x = 0.05f + float(u(rng) + 1.0);
      w.push_back({x, all[k]});
      sum += x;
    }
    std::sort(w.begin(), w.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    std::array<std::uint16_t, kMaxInfluences> ids{};
    std::array<float, kMaxInfluences> ws{};
    for (std::uint32_t k = 0; k < influences; ++k) {
      ids[k] = w[k].second;
      ws[k] = w[k].first / sum;
    }
    c.mesh.joints.push_back(ids);
    c.mesh.weights.push_back(ws);
    c.mesh.influence_count.push_back(std::uint8_t(influences));
  }
  Part p;
  p.skin = 0;
  p.vertex_count = vertices;
  p.max_influences = int(influences);
  c.parts.push_back(p);
  asset::Clip clip;
  clip.name = "random";
  clip.start = 0;
  clip.end = 2.0;
  for (std::uint32_t j = 0; j < joints; ++j) {
    asset::Channel ch;
    ch.node = int(j);
    ch.path = asset::Path::kRotation;
    glm::dquat first;
    for (int k = 0; k <= 8; ++k) {
      ch.times.push_back(float(0.25 * k));
      glm::dquat q = k == 8 ? first : glm::angleAxis(glm::radians(60.0 * u(rng)), glm::normalize(glm::dvec3(u(rng), u(rng), u(rng)) + 1e-6));
      if (k == 0) first = q;
      ch.values.insert(ch.values.end(), {float(q.x), float(q.y), float(q.z), float(q.w)});
    }
    clip.channels.push_back(std::move(ch));
  }
  asset::prepare_segments(clip);
  c.clips.push_back(std::move(clip));
  return c;
}

bool parse_synthetic(const std::string& spec, std::uint32_t* v, std::uint32_t* j, std::uint32_t* k) {
  const std::string prefix = "synthetic:";
  if (spec.rfind(prefix, 0) != 0) return false;
  unsigned long a = 0, b = 0, c = 0;
  char tail = 0;
  if (std::sscanf(spec.c_str() + prefix.size(), "%lu,%lu,%lu%c", &a, &b, &c, &tail) != 3 || a < 1 || a > (1ul << 26) || b < 1 ||
      b > 65535 || c < 1 || c > 8 || c > b)
    throw std::invalid_argument("'" + spec + "': expected synthetic:V,J,K with V >= 1 vertices, J <= 65535 joints and 1 <= K <= min(8, J) influences");
  *v = std::uint32_t(a);
  *j = std::uint32_t(b);
  *k = std::uint32_t(c);
  return true;
}

}  // namespace cs::asset
