#include "anim/instance.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace cs::anim {

int clip_of(const asset::Character& c, int clip, const char* call) {
  if (clip < -1 || (clip >= int(c.clips.size()) && !(c.clips.empty() && clip == 0)))
    throw std::invalid_argument(std::string(call) + ": clip " + std::to_string(clip) + " does not exist (the character has " +
                                std::to_string(c.clips.size()) + " clips; -1 is the rest pose)");
  return c.clips.empty() ? -1 : clip;
}


InstanceSpec spec_of(const asset::Character& c, const crowdskin::InstanceDesc& d, const char* call) {
  const std::string at = std::string(call) + ": ";
  if (!d.proportions.empty() && d.proportions.size() != c.joints.size())
    throw std::invalid_argument(at + std::to_string(d.proportions.size()) + " proportion scales for " + std::to_string(c.joints.size()) +
                                " joints");
  if (!std::isfinite(d.time_offset) || !std::isfinite(d.speed)) throw std::invalid_argument(at + "time offset and speed must be finite");
  for (double x : d.root.m)
    if (!std::isfinite(x)) throw std::invalid_argument(at + "the root transform is not finite");
  for (const auto& m : d.proportions)
    for (double x : m.m)
      if (!std::isfinite(x)) throw std::invalid_argument(at + "a proportion scale is not finite");
  InstanceSpec s;
  s.clip = clip_of(c, d.clip, call);
  s.time_offset = d.time_offset;
  s.speed = d.speed;
  s.wrap = d.loop ? asset::Wrap::kLoop : asset::Wrap::kClamp;
  for (const auto& m : d.proportions) s.proportion.push_back(to_glm(m));
  s.root = to_glm(d.root);
  double sum = 0;
  for (std::size_t k = 0; k < d.layers.size(); ++k) {
    const crowdskin::ClipLayer& l = d.layers[k];
    const std::string layer = at + "layer " + std::to_string(k) + ": ";
    if (!(l.weight >= 0) || !std::isfinite(l.weight))
      throw std::invalid_argument(layer + "weight " + std::to_string(l.weight) + " (weights must be finite and >= 0)");
    if (!std::isfinite(l.time_offset) || !std::isfinite(l.speed)) throw std::invalid_argument(layer + "time offset and speed must be finite");
    if (!l.joint_weights.empty() && l.joint_weights.size() != c.joints.size())
      throw std::invalid_argument(layer + std::to_string(l.joint_weights.size()) + " joint weights for " + std::to_string(c.joints.size()) +
                                  " joints");
    ClipLayer o;
    o.clip = clip_of(c, l.clip, call);
    o.weight = l.weight;
    o.time_offset = l.time_offset;
    o.speed = l.speed;
    o.wrap = l.loop ? asset::Wrap::kLoop : asset::Wrap::kClamp;
    for (std::size_t j = 0; j < l.joint_weights.size(); ++j) {
      const float w = l.joint_weights[j];
      if (!(w >= 0.f && w <= 1.f))
        throw std::invalid_argument(layer + "joint weight " + std::to_string(w) + " of joint '" + asset::joint_name(c, j) +
                                    "' is not in [0, 1]");
      o.joint_weights.push_back(double(w));
    }
    sum += l.weight;
    s.layers.push_back(std::move(o));
  }
  if (!d.layers.empty() && !(sum > 0))
    throw std::invalid_argument(at + "the layers' weights sum to " + std::to_string(sum) + " (they must sum to more than 0)");
  return s;
}

std::vector<crowdskin::InstanceDesc> varied_descs(const asset::Character& c, int character, std::uint32_t n, std::uint64_t seed, bool vary,
                                                  bool proportions) {
  std::vector<crowdskin::InstanceDesc> out(n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::uint32_t i = 0; i < n; ++i) {
    crowdskin::InstanceDesc& d = out[i];
    d.character = character;
    d.clip = c.clips.empty() ? -1 : int(i % c.clips.size());
    if (!vary) {
      d.loop = false;
      continue;
    }
    const double len = d.clip >= 0 ? c.clips[std::size_t(d.clip)].end : 1.0;
    d.time_offset = u(rng) * len;
    d.speed = 0.8 + 0.45 * u(rng);
    if (proportions) {
      d.proportions.assign(c.joints.size(), crowdskin::Mat3{});
      for (auto& m : d.proportions)
        if (u(rng) < 0.33)  // one expression as before, so a seed gives the crowd it always gave
          m = crowdskin::Mat3::from(glm::dmat3(glm::dvec3(0.85 + 0.35 * u(rng), 0, 0), glm::dvec3(0, 0.85 + 0.35 * u(rng), 0),
                                               glm::dvec3(0, 0, 0.85 + 0.35 * u(rng))));
    }
  }
  return out;
}

}  // namespace cs::anim
