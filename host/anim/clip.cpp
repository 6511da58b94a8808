#include "anim/clip.h"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>

namespace cs::anim {

glm::dmat4 Trs::matrix() const {
  glm::dmat4 m = glm::translate(glm::dmat4(1.0), translation);
  m = m * glm::mat4_cast(rotation);
  return glm::scale(m, scale);
}

double wrap_time(const Clip& clip, double t, Wrap wrap) {
  if (!std::isfinite(t)) return wrap == Wrap::kClamp ? 0.0 : clip.start;  // never propagate NaN into a pose
  if (wrap == Wrap::kClamp) return std::clamp(t, 0.0, clip.end);
  const double len = clip.end - clip.start;
  if (!(len > 0)) return clip.start;
  double u = std::fmod(t - clip.start, len);
  if (u < 0) u += len;
  return clip.start + u;
}

namespace {

glm::dvec4 key(const Channel& ch, std::size_t k, int which /* 0 in-tangent, 1 value, 2 out-tangent */) {
  const int c = ch.components();
  const std::size_t stride = ch.interpolation == Interpolation::kCubicSpline ? 3 : 1;
  const std::size_t slot = ch.interpolation == Interpolation::kCubicSpline ? std::size_t(which) : 0;
  const float* p = ch.values.data() + (k * stride + slot) * std::size_t(c);
  return c == 4 ? glm::dvec4(p[0], p[1], p[2], p[3]) : glm::dvec4(p[0], p[1], p[2], 0.0);
}

glm::dvec4 slerp_short(const glm::dvec4& a, glm::dvec4 b, double u) {
  double d = glm::dot(a, b);
  if (d < 0) {
    b = -b;
    d = -d;
  }
  if (d > 1.0 - 1e-9) return glm::normalize(a + (b - a) * u);  // (almost) equal keys: lerp
  const double th = std::acos(std::min(d, 1.0));
  const double s = std::sin(th);
  return a * (std::sin((1 - u) * th) / s) + b * (std::sin(u * th) / s);
}

}  // namespace

glm::dvec4 sample_channel(const Channel& ch, double t) {
  const std::size_t n = ch.times.size();
  const bool rot = ch.path == Path::kRotation;
  auto finish = [&](glm::dvec4 v) { return rot ? glm::normalize(v) : v; };
  if (t <= ch.times.front()) return finish(key(ch, 0, 1));
  if (t >= ch.times.back()) return finish(key(ch, n - 1, 1));
  // k: the last key with times[k] <= t
  const auto after = std::upper_bound(ch.times.begin(), ch.times.end(), t, [](double a, float b) { return a < double(b); });
  const std::size_t k = std::size_t(after - ch.times.begin()) - 1;  // in [0, n-2]: front < t < back
  const double tk = ch.times[k];
  if (t == tk) return finish(key(ch, k, 1));  // exact keyframes are used as they are
  const double td = double(ch.times[k + 1]) - tk;
  const double u = (t - tk) / td;
  switch (ch.interpolation) {
    case Interpolation::kStep:
      return finish(key(ch, k, 1));
    case Interpolation::kLinear:
      if (rot) return slerp_short(glm::normalize(key(ch, k, 1)), glm::normalize(key(ch, k + 1, 1)), u);
      return key(ch, k, 1) * (1 - u) + key(ch, k + 1, 1) * u;
    case Interpolation::kCubicSpline: {
      const double u2 = u * u, u3 = u2 * u;
      const glm::dvec4 v = key(ch, k, 1) * (2 * u3 - 3 * u2 + 1) + key(ch, k, 2) * (td * (u3 - 2 * u2 + u)) +
                           key(ch, k + 1, 1) * (-2 * u3 + 3 * u2) + key(ch, k + 1, 0) * (td * (u3 - u2));
      return finish(v);
    }
  }
  return finish(key(ch, k, 1));
}

void sample_clip(const Clip& clip, double t, std::vector<Trs>& locals) {
  for (const Channel& ch : clip.channels) {
    const glm::dvec4 v = sample_channel(ch, t);
    Trs& l = locals[std::size_t(ch.node)];
    switch (ch.path) {
      case Path::kTranslation: l.translation = glm::dvec3(v); break;
      case Path::kRotation: l.rotation = glm::dquat(v.w, v.x, v.y, v.z); break;
      case Path::kScale: l.scale = glm::dvec3(v); break;
    }
  }
}

}  // namespace cs::anim
