#include "asset/scaled_rigs.h"

#include "asset/clip.h"
#include "asset/generate.h"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace cs::asset {
namespace {

int find_node(const Character& c, const std::string& name) {
  for (std::size_t n = 0; n < c.nodes.size(); ++n)
    if (c.nodes[n].name == name) return int(n);
  throw std::logic_error("scaled_rigs: the walker has no node '" + name + "'");
}

// c under a new top node "Armature" with local scale s (every node index moves up by one).
Character under_armature(Character c, double s) {
  auto shift = [](int& n) {
    if (n >= 0) ++n;
  };
  for (auto& nd : c.nodes) shift(nd.parent);
  for (auto& nd : c.nodes)
    if (nd.parent < 0) nd.parent = 0;
  for (auto& jt : c.joints) shift(jt.node);
  for (auto& cl : c.clips)
    for (auto& ch : cl.channels) shift(ch.node);
  Node a;
  a.name = "Armature";
  a.rest.scale = glm::dvec3(s);
  c.nodes.insert(c.nodes.begin(), a);  // index 0: the old roots' new parent
  return c;
}

// A linear scale channel on `node` over the clip's length: keys + 1 keys, scale f(u) at u = k / keys.
template <class F> void add_scale_keys(asset::Clip& cl, int node, int keys, F f) {
  asset::Channel ch;
  ch.node = node;
  ch.path = asset::Path::kScale;
  ch.interpolation = asset::Interpolation::kLinear;
  for (int k = 0; k <= keys; ++k) {
    const double u = double(k) / keys;
    const glm::dvec3 s = f(u);
    ch.times.push_back(float(cl.start + (cl.end - cl.start) * u));
    ch.values.insert(ch.values.end(), {float(s.x), float(s.y), float(s.z)});
  }
  cl.channels.push_back(ch);
  asset::prepare_segments(cl);
}

constexpr double kPi = 3.14159265358979323846;

// A scale channel on `node` over the clip's length: (1, 1 + a s, 1 + a s), s = sin^2(pi t / length).
void add_scale_channel(asset::Clip& cl, int node, double a) {
  add_scale_keys(cl, node, 16, [a](double u) {
    const double s = std::pow(std::sin(kPi * u), 2.0);
    return glm::dvec3(1.0, 1.0 + a * s, 1.0 + a * s);
  });
}

// A stretch-to channel on `node` over the clip's length, as Blender's Stretch To and stretchy-limb
// rigs animate it: the bone's own axis `axis` scaled by q = 1 + a sin(2 pi t / length + phase) and
// the two others by 1 / sqrt(q) (volume kept).
void add_stretch_channel(asset::Clip& cl, int node, int axis, double a, double phase) {
  add_scale_keys(cl, node, 24, [=](double u) {
    const double q = 1.0 + a * std::sin(2 * kPi * u + phase);
    glm::dvec3 s(1.0 / std::sqrt(q));
    s[axis] = q;
    return s;
  });
}

// The walker with stretch-to chains on its spine (y), left arm (x) and left leg (y), each joint's
// stretch out of phase with its parent's by 0.9 rad.
Character stretchy_walker() {
  Character c = make_crowd_walker();
  const std::vector<std::pair<std::vector<std::string>, int>> chains = {
      {{"spine1", "spine2", "spine3"}, 1}, {{"shoulder_L", "elbow_L", "wrist_L"}, 0}, {{"thigh_L", "knee_L"}, 1}};
  for (auto& cl : c.clips)
    for (const auto& [names, axis] : chains)
      for (std::size_t k = 0; k < names.size(); ++k) add_stretch_channel(cl, find_node(c, names[k]), axis, 0.3, 0.9 * double(k));
  return c;
}

// Boxes of half size h at the origin of palette entry `joint`'s node (rigid attachments: identity
// inverse bind, one influence), as a part of their own.
void attach_box(Character& c, int node, double h) {
  Skin s;
  s.name = "rigid:" + c.nodes[std::size_t(node)].name;
  s.source = -1;
  s.palette_offset = int(c.joints.size());
  s.joint_count = 1;
  Joint j;
  j.node = node;
  c.joints.push_back(j);
  c.skins.push_back(s);
  Part p;
  p.node = node;
  p.skin = int(c.skins.size()) - 1;
  p.vertex_offset = std::uint32_t(c.mesh.positions.size());
  p.index_offset = std::uint32_t(c.indices.size());
  p.max_influences = 1;
  // 6 faces, 4 vertices each (flat normals).
  for (int axis = 0; axis < 3; ++axis)
    for (int sign : {-1, 1}) {
      glm::dvec3 n(0.0);
      n[axis] = sign;
      const glm::dvec3 u = axis == 0 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
      const glm::dvec3 w = glm::cross(n, u);
      const auto base = std::uint32_t(c.mesh.positions.size());
      for (int k = 0; k < 4; ++k) {
        const double a = k & 1 ? 1 : -1, b = k & 2 ? 1 : -1;
        c.mesh.positions.push_back(glm::vec3((n + a * u + b * w) * h));
        c.mesh.normals.push_back(glm::vec3(n));
        c.mesh.tangents.push_back(glm::vec4(glm::vec3(u), 1.f));
        c.mesh.influence_count.push_back(1);
        std::array<std::uint16_t, kMaxInfluences> ids{};
        std::array<float, kMaxInfluences> ws{};
        ids[0] = std::uint16_t(s.palette_offset);
        ws[0] = 1.f;
        c.mesh.joints.push_back(ids);
        c.mesh.weights.push_back(ws);
      }
      c.indices.insert(c.indices.end(), {base, base + 1, base + 2, base + 2, base + 1, base + 3});
    }
  p.vertex_count = std::uint32_t(c.mesh.positions.size()) - p.vertex_offset;
  p.index_count = std::uint32_t(c.indices.size()) - p.index_offset;
  c.parts.push_back(p);
}

// Stretchy rigs (issue 14): non-uniform scale animated on parented chains, propagated to the
// children as glTF does, at armature scale 1 and under a 0.01 armature.
void add_stretchy_rigs(std::vector<ScaledRig>& out, const Character& walker) {
  out.push_back({"walker_stretchy", "stretch-to chains (volume kept, out of phase) on the spine, left arm and left leg", stretchy_walker()});
  out.push_back({"walker_stretchy_armature_0.01", "the stretch-to chains under an armature scaled 0.01 (the rig that tore before issue 14)",
                 under_armature(stretchy_walker(), 0.01)});
  {
    Character c = walker;
    for (auto& cl : c.clips) add_stretch_channel(cl, find_node(c, "hips"), 1, 0.25, 0.0);
    out.push_back({"walker_squash_stretch", "squash and stretch of the whole body: the hips' (1 / sqrt q, q, 1 / sqrt q) inherited by every joint",
                   c});
  }
  {
    Character c = walker;
    for (auto& cl : c.clips)
      add_scale_keys(cl, find_node(c, "spine3"), 24, [](double u) {
        const double s = std::pow(std::sin(kPi * u), 2.0);
        return glm::dvec3(1.0 + 0.5 * s, 1.0 - 0.2 * s, 1.0 + 0.2 * s);
      });
    out.push_back({"walker_inherited_shear_armature_0.01",
                   "the chest scaled (1 + 0.5 s, 1 - 0.2 s, 1 + 0.2 s) with the clavicles, arms and neck rotating under it, under a 0.01 armature",
                   under_armature(c, 0.01)});
  }
}

}  // namespace

std::vector<ScaledRig> scaled_rigs() {
  std::vector<ScaledRig> out;
  const Character walker = make_crowd_walker();

  out.push_back({"walker_armature_0.01", "armature scaled 0.01, inverse binds unchanged: every M_j rigid x 0.01 (shared path)",
                 under_armature(walker, 0.01)});
  out.push_back({"walker_armature_100", "armature scaled x100 over a rest mesh in its own units (three.js's RobotExpressive): the skinned result is 100x the rest",
                 under_armature(walker, 100.0)});

  {
    Character c = under_armature(walker, 100.0);
    const glm::dmat4 shrink = glm::scale(glm::dmat4(1.0), glm::dvec3(0.01));
    for (auto& j : c.joints) j.inverse_bind = j.inverse_bind * shrink;  // IBM' = IBM S^-1: M' = S M S^-1, rigid
    for (auto& p : c.mesh.positions) p *= 100.f;
    // An exporter's rounding noise: +-3e-6 by node parity (a chain's product stays within the tolerance).
    for (std::size_t n = 1; n < c.nodes.size(); ++n) c.nodes[n].rest.scale = glm::dvec3(n % 2 ? 1.0 + 3e-6 : 1.0 - 3e-6);
    out.push_back({"walker_x100_compensated",
                   "x100 armature with compensating inverse binds, every joint scaled 1 +- 3e-6 (an exporter's unit scale: rigid path)", c});
  }

  {
    // A three-joint rig under a x100 armature: hips, chest scaled x100 ... and x0.227, a tube skinned
    // over them, boxes rigidly attached to each joint.
    Character c;
    auto node = [&](const std::string& name, int parent, glm::dvec3 t, glm::dvec3 s) {
      Node n;
      n.name = name;
      n.parent = parent;
      n.rest.translation = t;
      n.rest.scale = s;
      c.nodes.push_back(n);
      return int(c.nodes.size()) - 1;
    };
    const int arm = node("Armature", -1, glm::dvec3(0.0), glm::dvec3(100.0));
    const int j0 = node("hips", arm, glm::dvec3(0, 0.01, 0), glm::dvec3(1.0));
    const int j1 = node("chest", j0, glm::dvec3(0, 0.004, 0), glm::dvec3(100.0));
    const int j2 = node("head", j1, glm::dvec3(0, 0.00004, 0), glm::dvec3(0.227));
    std::vector<glm::dmat4> g(c.nodes.size());
    for (std::size_t n = 0; n < c.nodes.size(); ++n) {
      const glm::dmat4 l = c.nodes[n].rest.matrix();
      g[n] = c.nodes[n].parent >= 0 ? g[std::size_t(c.nodes[n].parent)] * l : l;
    }
    Skin s;
    s.name = "skin";
    s.source = 0;
    s.joint_count = 3;
    c.skins.push_back(s);
    for (int n : {j0, j1, j2}) {
      Joint jt;
      jt.node = n;
      jt.inverse_bind = glm::inverse(g[std::size_t(n)]);
      jt.parent = n == j0 ? -1 : int(c.joints.size()) - 1;
      c.joints.push_back(jt);
    }
    // The tube from the hips (y = 1) to the head, weights hips -> chest -> head.
    Part p;
    p.node = j0;
    p.skin = 0;
    const glm::dvec3 a(g[std::size_t(j0)][3]), b(g[std::size_t(j2)][3]);
    const int rings = 25, seg = 16;
    for (int r = 0; r < rings; ++r) {
      const double u = double(r) / (rings - 1);
      const double w1 = std::clamp((u - 0.25) / 0.2, 0.0, 1.0), w2 = std::clamp((u - 0.75) / 0.15, 0.0, 1.0);
      const double wj[3] = {1 - w1, w1 * (1 - w2), w2};
      for (int k = 0; k < seg; ++k) {
        const double ang = 2 * kPi * k / seg;
        const glm::dvec3 radial(std::cos(ang), 0, std::sin(ang));
        c.mesh.positions.push_back(glm::vec3(a + (b - a) * u + radial * 0.12));
        c.mesh.normals.push_back(glm::vec3(radial));
        c.mesh.tangents.push_back(glm::vec4(0, 1, 0, 1));
        std::array<std::pair<double, int>, 3> ws{{{wj[0], 0}, {wj[1], 1}, {wj[2], 2}}};
        std::sort(ws.begin(), ws.end(), [](auto x, auto y) { return x.first > y.first; });
        std::array<std::uint16_t, kMaxInfluences> ids{};
        std::array<float, kMaxInfluences> wf{};
        int n = 0;
        for (const auto& [w, j] : ws)
          if (w > 1e-6) {
            ids[std::size_t(n)] = std::uint16_t(j);
            wf[std::size_t(n++)] = float(w);
          }
        c.mesh.joints.push_back(ids);
        c.mesh.weights.push_back(wf);
        c.mesh.influence_count.push_back(std::uint8_t(n));
      }
    }
    for (int r = 0; r + 1 < rings; ++r)
      for (int k = 0; k < seg; ++k) {
        const auto q = [&](int rr, int kk) { return std::uint32_t(rr * seg + (kk % seg)); };
        c.indices.insert(c.indices.end(), {q(r, k), q(r + 1, k), q(r, k + 1), q(r, k + 1), q(r + 1, k), q(r + 1, k + 1)});
      }
    p.vertex_count = std::uint32_t(c.mesh.positions.size());
    p.index_count = std::uint32_t(c.indices.size());
    p.max_influences = 3;
    c.parts.push_back(p);
    // Boxes attached under each joint: their local size is divided by the joint's global scale.
    attach_box(c, j0, 0.15 / 100.0);
    attach_box(c, j1, 0.12 / 10000.0);
    attach_box(c, j2, 0.1 / (10000.0 * 0.227));
    // A bend: the chest and head rotate.
    asset::Clip cl;
    cl.name = "bend";
    for (int n : {j1, j2}) {
      asset::Channel ch;
      ch.node = n;
      ch.path = asset::Path::kRotation;
      ch.interpolation = asset::Interpolation::kLinear;
      for (int k = 0; k <= 8; ++k) {
        const double t = k / 8.0;
        const glm::dquat q = glm::angleAxis(0.5 * std::sin(kPi * t), glm::dvec3(0, 0, 1));
        ch.times.push_back(float(t));
        ch.values.insert(ch.values.end(), {float(q.x), float(q.y), float(q.z), float(q.w)});
      }
      cl.channels.push_back(ch);
    }
    cl.start = 0;
    cl.end = 1;
    asset::prepare_segments(cl);
    c.clips.push_back(cl);
    out.push_back({"attachments_x100", "boxes rigidly attached under joints of a x100 armature scaled x100 and x0.227, a tube skinned over them",
                   c});
  }

  {
    Character c = walker;
    for (auto& cl : c.clips) add_scale_channel(cl, find_node(c, "elbow_L"), 0.6);
    out.push_back({"walker_animated_scale", "a non-uniform scale channel on the left elbow (1, 1 + 0.6 s, 1 + 0.6 s): rigid at s = 0, general otherwise", c});
  }
  {
    Character c = walker;
    c.nodes[std::size_t(find_node(c, "shoulder_L"))].rest.scale = glm::dvec3(1.0, 1.7, 1.0);
    out.push_back({"walker_shear", "the left shoulder scaled (1, 1.7, 1), its children rotating under it (shear)", c});
  }
  {
    Character c = walker;
    c.nodes[std::size_t(find_node(c, "shoulder_L"))].rest.scale = glm::dvec3(-1.0, 1.0, 1.0);
    out.push_back({"walker_mirrored", "the left shoulder mirrored (scale -1, 1, 1), propagated to the arm", c});
  }
  add_stretchy_rigs(out, walker);
  for (auto& r : out) r.character.source = "generated:" + r.name;
  return out;
}

}  // namespace cs::asset
