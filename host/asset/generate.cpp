#include "asset/generate.h"

#include "asset/character.h"

#include <glm/gtc/matrix_transform.hpp>

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>

namespace cs::asset {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Builds a Character: nodes with rest translations, one skin over all nodes, tubes along bones.
class Builder {
 public:
  int node(const std::string& name, int parent, glm::dvec3 t, glm::dquat r = glm::dquat(1, 0, 0, 0), glm::dvec3 s = glm::dvec3(1.0)) {
    Node n;
    n.name = name;
    n.parent = parent;
    n.rest.translation = t;
    n.rest.rotation = r;
    n.rest.scale = s;
    c.nodes.push_back(n);
    return int(c.nodes.size()) - 1;
  }

  // One skin over every node; IBMs from the rest pose.
  void finish_skeleton() {
    const auto locals = rest_locals(c);
    global.resize(c.nodes.size());
    local_to_model(c, locals, global);
    Skin s;
    s.name = "skin";
    s.source = 0;
    s.joint_count = int(c.nodes.size());
    c.skins.push_back(s);
    for (std::size_t i = 0; i < c.nodes.size(); ++i) {
      Joint j;
      j.node = int(i);
      j.inverse_bind = glm::inverse(global[i]);
      j.parent = c.nodes[i].parent;
      c.joints.push_back(j);
    }
  }

  glm::dvec3 pos(int n) const { return glm::dvec3(global[std::size_t(n)][3]); }

  // A tube from a to b: `rings` rings of `segments` vertices, radius ra at a to rb at b; weights(u)
  // gives (joint, weight) pairs for parameter u in [0, 1] along the tube.
  template <class W>
  void tube(glm::dvec3 a, glm::dvec3 b, double ra, double rb, int rings, int segments, W weights) {
    const glm::dvec3 axis = glm::normalize(b - a);
    const glm::dvec3 ref = std::abs(axis.y) < 0.9 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
    const glm::dvec3 e1 = glm::normalize(glm::cross(axis, ref)), e2 = glm::cross(axis, e1);
    const auto base = std::uint32_t(c.mesh.positions.size());
    for (int r = 0; r < rings; ++r) {
      const double u = double(r) / (rings - 1);
      const double rad = ra + (rb - ra) * u;
      const auto w = weights(u);
      for (int s = 0; s < segments; ++s) {
        const double ang = 2 * kPi * s / segments;
        const glm::dvec3 radial = e1 * std::cos(ang) + e2 * std::sin(ang);
        const glm::dvec3 tangent = -e1 * std::sin(ang) + e2 * std::cos(ang);
        c.mesh.positions.push_back(glm::vec3(a + (b - a) * u + radial * rad));
        c.mesh.normals.push_back(glm::vec3(radial));
        c.mesh.tangents.push_back(glm::vec4(glm::vec3(tangent), 1.f));
        push_influences(w);
      }
    }
    for (int r = 0; r + 1 < rings; ++r)
      for (int s = 0; s < segments; ++s) {
        const int s1 = (s + 1) % segments;
        const std::uint32_t i00 = base + std::uint32_t(r * segments + s), i01 = base + std::uint32_t(r * segments + s1),
                            i10 = base + std::uint32_t((r + 1) * segments + s), i11 = base + std::uint32_t((r + 1) * segments + s1);
        c.indices.insert(c.indices.end(), {i00, i01, i10, i10, i01, i11});
      }
  }

  void push_influences(std::vector<std::pair<int, double>> w) {
    std::map<int, double> merged;
    for (const auto& [j, x] : w)
      if (x > 1e-6) merged[j] += x;
    std::vector<std::pair<int, double>> v(merged.begin(), merged.end());
    std::stable_sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
    if (v.size() > std::size_t(kMaxInfluences)) v.resize(kMaxInfluences);
    double sum = 0;
    for (const auto& x : v) sum += x.second;
    std::array<std::uint16_t, kMaxInfluences> ids{};
    std::array<float, kMaxInfluences> ws{};
    for (std::size_t k = 0; k < v.size(); ++k) {
      ids[k] = std::uint16_t(v[k].first);
      ws[k] = float(v[k].second / sum);
    }
    c.mesh.joints.push_back(ids);
    c.mesh.weights.push_back(ws);
    c.mesh.influence_count.push_back(std::uint8_t(v.size()));
  }

  // One part over everything built.
  Character done() {
    Part p;
    p.node = -1;
    p.mesh = 0;
    p.primitive = 0;
    p.skin = 0;
    p.vertex_count = std::uint32_t(c.mesh.positions.size());
    p.index_count = std::uint32_t(c.indices.size());
    for (auto n : c.mesh.influence_count) p.max_influences = std::max(p.max_influences, int(n));
    c.parts.push_back(p);
    return c;
  }

  // A rotation channel sampled from f(t) at `keys` + 1 keys over [0, duration].
  template <class F>
  static asset::Channel rotation_channel(int node, double duration, int keys, F f) {
    asset::Channel ch;
    ch.node = node;
    ch.path = asset::Path::kRotation;
    ch.interpolation = asset::Interpolation::kLinear;
    for (int k = 0; k <= keys; ++k) {
      const double t = duration * k / keys;
      const glm::dquat q = glm::normalize(f(t));
      ch.times.push_back(float(t));
      ch.values.insert(ch.values.end(), {float(q.x), float(q.y), float(q.z), float(q.w)});
    }
    return ch;
  }
  template <class F>
  static asset::Channel vec3_channel(int node, asset::Path path, double duration, int keys, F f) {
    asset::Channel ch;
    ch.node = node;
    ch.path = path;
    ch.interpolation = asset::Interpolation::kLinear;
    for (int k = 0; k <= keys; ++k) {
      const double t = duration * k / keys;
      const glm::dvec3 v = f(t);
      ch.times.push_back(float(t));
      ch.values.insert(ch.values.end(), {float(v.x), float(v.y), float(v.z)});
    }
    return ch;
  }

  void clip(const std::string& name, std::vector<asset::Channel> channels) {
    asset::Clip cl;
    cl.name = name;
    cl.channels = std::move(channels);
    cl.start = 1e30;
    cl.end = 0;
    for (const auto& ch : cl.channels) {
      cl.start = std::min(cl.start, double(ch.times.front()));
      cl.end = std::max(cl.end, double(ch.times.back()));
    }
    asset::prepare_segments(cl);
    c.clips.push_back(std::move(cl));
  }

  Character c;
  std::vector<glm::dmat4> global;
};

glm::dquat axis_angle(double deg, glm::dvec3 axis) { return glm::angleAxis(glm::radians(deg), glm::normalize(axis)); }

}  // namespace

Character make_candy_wrapper_character() {
  Builder b;
  const int j0 = b.node("arm_root", -1, glm::dvec3(0.0));
  const int j1 = b.node("arm_twist", j0, glm::dvec3(1.0, 0.0, 0.0));
  b.finish_skeleton();
  b.tube(glm::dvec3(0.0), glm::dvec3(2.0, 0, 0), 0.25, 0.25, 41, 24, [&](double u) {
    const double x = 2 * u, w1 = std::clamp(x - 0.5, 0.0, 1.0);
    return std::vector<std::pair<int, double>>{{j0, 1 - w1}, {j1, w1}};
  });
  // 90 degrees per second up to 240: 180 degrees at t = 2 (Fig. 4), 179 / 181 at 2 -+ 1/90 s (Fig. 20).
  b.clip("twist", {Builder::rotation_channel(j1, 8.0 / 3.0, 8, [](double t) { return axis_angle(90.0 * t, {1, 0, 0}); })});
  return b.done();
}

Character make_crowd_walker() {
  Builder b;
  const int hips = b.node("hips", -1, {0, 1.0, 0});
  const int sp1 = b.node("spine1", hips, {0, 0.12, 0});
  const int sp2 = b.node("spine2", sp1, {0, 0.12, 0});
  const int sp3 = b.node("spine3", sp2, {0, 0.12, 0});
  const int neck = b.node("neck", sp3, {0, 0.14, 0});
  const int head = b.node("head", neck, {0, 0.1, 0});
  struct Leg { int thigh, knee, ankle, toe; };
  struct Arm { int clav, shoulder, elbow, wrist; std::vector<std::array<int, 3>> fingers; };
  Leg legs[2];
  Arm arms[2];
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1.0 : -1.0;
    const std::string sn = side == 0 ? "L" : "R";
    legs[side].thigh = b.node("thigh_" + sn, hips, {0.1 * sx, -0.02, 0});
    legs[side].knee = b.node("knee_" + sn, legs[side].thigh, {0, -0.45, 0});
    legs[side].ankle = b.node("ankle_" + sn, legs[side].knee, {0, -0.45, 0});
    legs[side].toe = b.node("toe_" + sn, legs[side].ankle, {0, -0.06, 0.14});
    arms[side].clav = b.node("clavicle_" + sn, sp3, {0.04 * sx, 0.1, 0});
    arms[side].shoulder = b.node("shoulder_" + sn, arms[side].clav, {0.15 * sx, 0.0, 0});
    arms[side].elbow = b.node("elbow_" + sn, arms[side].shoulder, {0.28 * sx, 0, 0});
    arms[side].wrist = b.node("wrist_" + sn, arms[side].elbow, {0.25 * sx, 0, 0});
    for (int f = 0; f < 5; ++f) {
      const double z = (f - 2) * 0.018;
      const int f1 = b.node("finger" + std::to_string(f) + "a_" + sn, arms[side].wrist, {0.07 * sx, 0, z});
      const int f2 = b.node("finger" + std::to_string(f) + "b_" + sn, f1, {0.035 * sx, 0, 0});
      const int f3 = b.node("finger" + std::to_string(f) + "c_" + sn, f2, {0.03 * sx, 0, 0});
      arms[side].fingers.push_back({f1, f2, f3});
    }
  }
  b.finish_skeleton();
  const auto& nodes = b.c.nodes;
  auto parent = [&](int j) { return j >= 0 ? nodes[std::size_t(j)].parent : -1; };
  // Smooth weights along bone j -> child: j, its parent near the start, the child near the end and
  // the grandparent a little: up to 4 influences.
  auto bone_weights = [&](int j, int child) {
    return [=](double u) {
      std::vector<std::pair<int, double>> w = {{j, 1.0}};
      if (parent(j) >= 0) w.push_back({parent(j), 0.7 * (1 - u) * (1 - u)});
      if (child >= 0) w.push_back({child, 0.7 * u * u});
      if (parent(parent(j)) >= 0) w.push_back({parent(parent(j)), 0.12 * (1 - u) * (1 - u) * (1 - u)});
      return w;
    };
  };
  auto bone = [&](int j, int child, double ra, double rb, int rings, int segs, glm::dvec3 end_override = glm::dvec3(NAN)) {
    const glm::dvec3 a = b.pos(j), e = std::isnan(end_override.x) ? b.pos(child) : end_override;
    b.tube(a, e, ra, rb, rings, segs, bone_weights(j, child));
  };
  bone(hips, sp1, 0.16, 0.15, 12, 24);
  bone(sp1, sp2, 0.15, 0.15, 12, 24);
  bone(sp2, sp3, 0.15, 0.17, 12, 24);
  bone(sp3, neck, 0.17, 0.07, 12, 24);
  bone(neck, head, 0.06, 0.06, 6, 16);
  bone(head, -1, 0.1, 0.09, 14, 24, b.pos(head) + glm::dvec3(0, 0.24, 0));
  for (int side = 0; side < 2; ++side) {
    bone(legs[side].thigh, legs[side].knee, 0.085, 0.06, 16, 20);
    bone(legs[side].knee, legs[side].ankle, 0.06, 0.045, 16, 20);
    bone(legs[side].ankle, legs[side].toe, 0.045, 0.04, 6, 14);
    bone(arms[side].clav, arms[side].shoulder, 0.05, 0.05, 6, 14);
    bone(arms[side].shoulder, arms[side].elbow, 0.05, 0.04, 14, 18);
    bone(arms[side].elbow, arms[side].wrist, 0.04, 0.032, 14, 18);
    for (const auto& f : arms[side].fingers) {
      bone(arms[side].wrist, f[0], 0.012, 0.01, 4, 6, glm::mix(b.pos(arms[side].wrist), b.pos(f[0]), 1.0));
      bone(f[0], f[1], 0.009, 0.008, 4, 6);
      bone(f[1], f[2], 0.008, 0.007, 4, 6);
      bone(f[2], -1, 0.007, 0.004, 3, 6, b.pos(f[2]) + (b.pos(f[2]) - b.pos(f[1])) * 0.8);
    }
  }
  // "walk": a 1 s loop; "idle": a 3 s breathing sway. Keys at 24 fps, first key == last key.
  std::vector<asset::Channel> walk, idle;
  const double T = 1.0;
  auto ph = [&](double t) { return 2 * kPi * t / T; };
  walk.push_back(Builder::vec3_channel(hips, asset::Path::kTranslation, T, 24,
                                       [&](double t) { return glm::dvec3(0, 1.0 + 0.025 * std::cos(2 * ph(t)), 0); }));
  walk.push_back(Builder::rotation_channel(sp1, T, 24, [&](double t) { return axis_angle(6 * std::sin(ph(t)), {0, 1, 0}); }));
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1.0 : -1.0;
    walk.push_back(Builder::rotation_channel(legs[side].thigh, T, 24, [=](double t) { return axis_angle(-30 * s * std::sin(ph(t)), {1, 0, 0}); }));
    walk.push_back(Builder::rotation_channel(legs[side].knee, T, 24,
                                             [=](double t) { return axis_angle(45 * std::max(0.0, std::sin(ph(t) + s * kPi / 2)), {1, 0, 0}); }));
    walk.push_back(Builder::rotation_channel(arms[side].shoulder, T, 24, [=](double t) {
      return axis_angle(-65 * s, {0, 0, 1}) * axis_angle(25 * s * std::sin(ph(t)), {0, 1, 0});
    }));
    walk.push_back(Builder::rotation_channel(arms[side].elbow, T, 24, [=](double t) { return axis_angle(-s * (20 + 15 * std::sin(ph(t))), {0, 1, 0}); }));
    for (const auto& f : arms[side].fingers)
      for (int k = 0; k < 3; ++k)
        walk.push_back(Builder::rotation_channel(f[std::size_t(k)], T, 24, [=](double t) { return axis_angle(s * (25 + 10 * std::sin(ph(t))), {0, 0, 1}); }));
    idle.push_back(Builder::rotation_channel(arms[side].shoulder, 3.0, 24, [=](double t) {
      return axis_angle(-70 * s, {0, 0, 1}) * axis_angle(5 * std::sin(2 * kPi * t / 3.0), {1, 0, 0});
    }));
  }
  idle.push_back(Builder::rotation_channel(sp2, 3.0, 24, [&](double t) { return axis_angle(3 * std::sin(2 * kPi * t / 3.0), {1, 0, 0}); }));
  idle.push_back(Builder::rotation_channel(neck, 3.0, 24, [&](double t) { return axis_angle(12 * std::sin(2 * kPi * t / 3.0), {0, 1, 0}); }));
  b.clip("walk", std::move(walk));
  b.clip("idle", std::move(idle));
  return b.done();
}

Character make_tentacle8() {
  Builder b;
  int prev = -1;
  std::vector<int> chain;
  for (int k = 0; k < 8; ++k) {
    prev = b.node("seg" + std::to_string(k), prev, k == 0 ? glm::dvec3(0.0) : glm::dvec3(0.25, 0, 0));
    chain.push_back(prev);
  }
  b.finish_skeleton();
  // Wide Gaussian weights over all 8 joints: between 5 and 8 above the cut-off per vertex.
  b.tube(glm::dvec3(0.0), glm::dvec3(2.0, 0, 0), 0.15, 0.05, 81, 16, [&](double u) {
    std::vector<std::pair<int, double>> w;
    const double x = 2.0 * u;
    for (int k = 0; k < 8; ++k) {
      const double d = (x - 0.25 * k - 0.125) / 0.4;
      const double g = std::exp(-0.5 * d * d);
      if (g > 0.01) w.push_back({chain[std::size_t(k)], g});
    }
    return w;
  });
  std::vector<asset::Channel> wave;
  for (int k = 1; k < 8; ++k)
    wave.push_back(Builder::rotation_channel(chain[std::size_t(k)], 2.0, 24,
                                             [=](double t) { return axis_angle(25 * std::sin(kPi * t - 0.6 * k), {0, 0, 1}) * axis_angle(15 * std::cos(kPi * t - 0.4 * k), {1, 0, 0}); }));
  b.clip("wave", std::move(wave));
  return b.done();
}

Character make_scaled_arm() {
  Builder b;
  const int a0 = b.node("upper", -1, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), glm::dvec3(1.0, 1.2, 1.2));
  const int a1 = b.node("fore", a0, glm::dvec3(1.0, 0, 0));
  const int a2 = b.node("hand", a1, glm::dvec3(1.0, 0, 0), glm::dquat(1, 0, 0, 0), glm::dvec3(0.8, 1.0, 1.0));
  b.finish_skeleton();
  auto w = [&](double u) {
    const double x = 2.4 * u;
    const double w1 = std::clamp((x - 0.8) / 0.4, 0.0, 1.0), w2 = std::clamp((x - 1.8) / 0.4, 0.0, 1.0);
    return std::vector<std::pair<int, double>>{{a0, 1 - w1}, {a1, w1 * (1 - w2)}, {a2, w2}};
  };
  // The tube is laid out in the bind pose's model space (the rest scales are part of the bind).
  b.tube(glm::dvec3(0.0), glm::dvec3(2.4, 0, 0), 0.2, 0.2, 49, 20, w);
  std::vector<asset::Channel> flex;
  flex.push_back(Builder::rotation_channel(a1, 2.0, 16, [](double t) { return axis_angle(60 * std::sin(kPi * t), {0, 0, 1}); }));
  flex.push_back(Builder::vec3_channel(a1, asset::Path::kScale, 2.0, 16,
                                       [](double t) { return glm::dvec3(1.0, 1.0 + 0.4 * std::sin(kPi * t) * std::sin(kPi * t), 1.0 + 0.4 * std::sin(kPi * t) * std::sin(kPi * t)); }));
  b.clip("flex", std::move(flex));
  return b.done();
}

const std::vector<GeneratedAsset>& generated_assets() {
  static const std::vector<GeneratedAsset> list = {{"candy_wrapper.glb", make_candy_wrapper_character},
                                                   {"crowd_walker.glb", make_crowd_walker},
                                                   {"tentacle8.glb", make_tentacle8},
                                                   {"scaled_arm.glb", make_scaled_arm}};
  return list;
}

namespace {
// share/crowdskin/assets of the prefix the library (or, linked statically, the program) is installed
// in, found from where this code was loaded; "" when it is not there (a build tree).
std::string installed_assets() {
  Dl_info info{};
  if (!dladdr(reinterpret_cast<void*>(&installed_assets), &info) || !info.dli_fname) return "";
  std::error_code ec;
  const std::filesystem::path here = std::filesystem::canonical(info.dli_fname, ec).parent_path();
  if (ec) return "";
  for (const char* rel : {CROWDSKIN_LIBDIR_TO_ASSETS, CROWDSKIN_BINDIR_TO_ASSETS}) {
    const auto dir = (here / rel).lexically_normal();
    if (std::filesystem::exists(dir / "crowd_walker.glb", ec)) return dir.string();
  }
  return "";
}
}  // namespace

std::string assets_dir() {
  if (const char* e = std::getenv("CROWDSKIN_ASSETS"); e && *e) return e;
  static const std::string installed = [] {
    std::string dir = installed_assets();
    std::error_code ec;
    // A static library inside a program installed elsewhere: the prefix it was configured for.
    if (dir.empty() && std::filesystem::exists(std::filesystem::path(CROWDSKIN_INSTALL_ASSETS) / "crowd_walker.glb", ec))
      dir = CROWDSKIN_INSTALL_ASSETS;
    return dir;
  }();
  return installed.empty() ? CROWDSKIN_SOURCE_ASSETS : installed;
}

std::string default_model_path() { return assets_dir() + "/crowd_walker.glb"; }

}  // namespace cs::asset
