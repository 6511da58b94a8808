#include "anim/crowd.h"

#include "anim/instance.h"
#include "anim/two_phase_palette.h"
#include "dq/blend.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <random>

namespace cs::anim {

std::vector<InstanceSpec> varied_instances(const asset::Character& c, std::uint32_t n, std::uint64_t seed, bool vary,
                                           bool proportions) {
  std::vector<InstanceSpec> out;
  out.reserve(n);
  for (const auto& d : varied_descs(c, 0, n, seed, vary, proportions)) out.push_back(spec_of(c, d, "varied_instances"));
  return out;
}

skin::InstancePalette instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, skin::Method method,
                                     const anim::TwoPhaseBind* bind) {
  skin::InstancePalette p;
  instance_palette(c, spec, t, method, bind, p);
  return p;
}

namespace {

// The character's bind: the caller's, or computed into `local` (the tools' reference path).
const anim::TwoPhaseBind& bind_of(const asset::Character& c, const anim::TwoPhaseBind* bind, anim::TwoPhaseBind& local) {
  if (bind && bind->bind_position.size() == c.joints.size()) return *bind;
  local = anim::two_phase_bind(c);
  return local;
}

// lin(a) s lin(a)^-1 applied to d: a bone vector d in the frame of the affine a, scaled by s in a's
// local frame. A singular a leaves d as it is (no elongation through a zero scale).
glm::dvec3 elongate(const glm::dmat4& a, const glm::dmat3& s, const glm::dvec3& d) {
  const glm::dmat3 l(a);
  const double det = glm::determinant(l);
  if (!(std::abs(det) > skin::kSingularScale * std::pow(std::max({glm::length(l[0]), glm::length(l[1]), glm::length(l[2])}), 3.0)))
    return d;
  return l * (s * (glm::inverse(l) * d));
}

// Engine-fed model matrices G_j of a rigid rig as rigid transforms: root G_j IBM_j composed without
// the scale split; false (out unspecified) when some G_j is not rigid within kRigidTolerance.
bool rigid_fed(std::span<const glm::dmat4> model, std::span<const dq::RigidTransform<double>> inverse_bind,
               const dq::RigidTransform<double>& root, std::vector<dq::dualquatd>& out) {
  if (model.size() != inverse_bind.size()) return false;
  out.resize(model.size());
  for (std::size_t j = 0; j < model.size(); ++j) {
    const auto g = dq::from_rigid_matrix(model[j], anim::kRigidTolerance);
    if (!g.dq) return false;
    out[j] = dq::to_dualquat(root * dq::to_rigid(*g.dq) * inverse_bind[j]);
  }
  return true;
}

}  // namespace

void truth_matrices(const asset::Character& c, const InstanceSpec& spec, double t, skin::Method method, const anim::TwoPhaseBind* bind_in,
                    std::vector<glm::dmat4>& out, ProportionSplit* split) {
  thread_local anim::Pose pose;  // reused: a crowd calls this per instance per frame
  const std::size_t n = c.joints.size();
  if (spec.fed && !spec.fed->model.empty()) {
    // The engine's model-space joint matrices: the joint nodes' model matrices (all that is read
    // below), and the skinning matrices G_j IBM_j.
    pose.model.resize(c.nodes.size());
    pose.skinning.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      pose.model[std::size_t(c.joints[j].node)] = spec.fed->model[j];
      pose.skinning[j] = dq::affine_mul(spec.fed->model[j], c.joints[j].inverse_bind);
    }
  } else {
    pose_locals(c, spec, t, pose.locals);
    pose.model.resize(c.nodes.size());
    asset::local_to_model(c, pose.locals, pose.model);
    pose.skinning.resize(n);
    skinning_matrices(c, pose.model, pose.skinning);
  }
  out.resize(n);
  const bool proportions = method == skin::Method::kDlbScale && !spec.proportion.empty();
  if (!proportions) {
    const bool placed = spec.root != glm::dmat4(1.0);
    for (std::size_t j = 0; j < n; ++j) out[j] = placed ? dq::affine_mul(spec.root, pose.skinning[j]) : pose.skinning[j];
    if (split) {
      split->rig.clear();
      split->phase.clear();
      split->bind_position.clear();
    }
    return;
  }
  if (spec.proportion.size() != n)
    throw std::invalid_argument("proportion scales: " + std::to_string(spec.proportion.size()) + " given for " + std::to_string(n) + " joints");
  anim::TwoPhaseBind local;
  const anim::TwoPhaseBind& bind = bind_of(c, bind_in, local);
  thread_local std::vector<glm::dmat4> posed;      // G''_j, in joint order
  thread_local std::vector<glm::dvec3> bind_moved;  // a''_j
  posed.resize(n);
  bind_moved.resize(n);
  for (std::size_t k = 0; k < n; ++k) {  // parents first
    const std::size_t j = bind.order[k];
    const glm::dmat4 g = dq::affine_mul(spec.root, pose.model[std::size_t(c.joints[j].node)]);
    posed[j] = g;
    bind_moved[j] = bind.bind_position[j];
    const int pk = bind.parents[k];
    if (pk >= 0) {
      const std::size_t p = bind.order[std::size_t(pk)];
      const glm::dmat4 gp = dq::affine_mul(spec.root, pose.model[std::size_t(c.joints[p].node)]);
      posed[j][3] = glm::dvec4(glm::dvec3(posed[p][3]) + elongate(gp, spec.proportion[p], glm::dvec3(g[3]) - glm::dvec3(gp[3])), 1.0);
      bind_moved[j] = bind_moved[p] + elongate(bind.bind_matrix[p], spec.proportion[p], bind.bind_position[j] - bind.bind_position[p]);
    }
  }
  for (std::size_t j = 0; j < n; ++j) out[j] = dq::affine_mul(dq::affine_mul(posed[j], glm::dmat4(spec.proportion[j])), c.joints[j].inverse_bind);
  if (!split) return;
  split->rig.resize(n);
  split->phase.resize(n);
  split->bind_position.assign(bind_moved.begin(), bind_moved.end());
  for (std::size_t j = 0; j < n; ++j) {
    glm::dmat4 a2 = bind.bind_matrix[j];  // A''_j: the bind's linear part, the elongated position
    a2[3] = glm::dvec4(bind_moved[j], 1.0);
    split->phase[j] = dq::affine_mul(dq::affine_mul(a2, glm::dmat4(spec.proportion[j])), c.joints[j].inverse_bind);
    split->rig[j] = dq::affine_mul(posed[j], dq::affine_inverse(a2));
  }
}

void pose_locals(const asset::Character& c, const InstanceSpec& spec, double t, std::vector<asset::Trs>& out) {
  if (spec.fed && !spec.fed->locals.empty()) {
    out.resize(c.nodes.size());
    for (std::size_t n = 0; n < c.nodes.size(); ++n) out[n] = c.nodes[n].rest;
    for (std::size_t j = 0; j < c.joints.size(); ++j) out[std::size_t(c.joints[j].node)] = spec.fed->locals[j];
    return;
  }
  if (spec.layers.empty()) {
    anim::sample_locals(c, spec.clip, spec.time(t), spec.wrap, out);
    return;
  }
  const std::size_t nodes = c.nodes.size();
  thread_local std::vector<asset::Trs> layer;
  thread_local std::vector<double> total;
  thread_local std::vector<int> joint_of;  // node -> palette joint, -1 for the other nodes
  joint_of.assign(nodes, -1);
  for (std::size_t j = 0; j < c.joints.size(); ++j) joint_of[std::size_t(c.joints[j].node)] = int(j);
  out.assign(nodes, asset::Trs{glm::dvec3(0.0), glm::dquat(0.0, 0.0, 0.0, 0.0), glm::dvec3(0.0)});
  total.assign(nodes, 0.0);
  for (const ClipLayer& l : spec.layers) {
    if (!(l.weight > 0)) continue;
    anim::sample_locals(c, l.clip, l.time(t), l.wrap, layer);
    for (std::size_t n = 0; n < nodes; ++n) {
      const double w = l.weight * (l.joint_weights.empty() || joint_of[n] < 0 ? 1.0 : l.joint_weights[std::size_t(joint_of[n])]);
      if (!(w > 0)) continue;
      asset::Trs& o = out[n];
      const asset::Trs& a = layer[n];
      o.translation += w * a.translation;
      o.scale += w * a.scale;
      const double d = glm::dot(o.rotation, a.rotation);
      o.rotation = o.rotation + (d < 0 ? -w : w) * a.rotation;
      total[n] += w;
    }
  }
  for (std::size_t n = 0; n < nodes; ++n) {
    asset::Trs& o = out[n];
    const double len = glm::length(o.rotation);
    if (!(total[n] > 0) || !(len > 0)) {
      o = c.nodes[n].rest;
      continue;
    }
    o.translation /= total[n];
    o.scale /= total[n];
    o.rotation = o.rotation / len;
  }
}

void instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, skin::Method method,
                      const anim::TwoPhaseBind* bind, skin::InstancePalette& p) {
  p.matrices.clear();
  p.dqs.clear();
  p.uniform.clear();
  p.path = skin::ScalePath::kRigid;
  p.deciding_joint = p.singular_joint = -1;
  anim::TwoPhaseBind local;
  const anim::TwoPhaseBind& b = bind_of(c, bind, local);
  auto dlb_signs = [&] {
    for (auto& q : p.dqs)
      if (q.real.w < 0) q = -q;
    if (method != skin::Method::kDlb) anim::sign_against_parent(b, p.dqs);
  };
  thread_local std::vector<asset::Trs> locals;  // reused: a crowd calls this per instance per frame
  if ((method == skin::Method::kDlb || method == skin::Method::kDlbPrecomputed) && bind && !bind->inverse_bind_rigid.empty()) {
    // A rigid rig (every local scale exactly 1, rigid inverse binds): the rigid path, composed as
    // rotation-translation pairs without matrices.
    const auto root = spec.root == glm::dmat4(1.0) ? dq::FromMatrix<double>{dq::identity<double>(), {}}
                                                   : dq::from_rigid_matrix(spec.root, anim::kRigidTolerance);
    const bool fed_model = spec.fed && !spec.fed->model.empty();
    if (root.dq && !fed_model) pose_locals(c, spec, t, locals);
    if (root.dq && !fed_model && anim::rigid_dq_skinning(c, locals, bind->inverse_bind_rigid, dq::to_rigid(*root.dq), p.dqs)) {
      dlb_signs();
      return;
    }
    if (root.dq && fed_model && rigid_fed(spec.fed->model, bind->inverse_bind_rigid, dq::to_rigid(*root.dq), p.dqs)) {
      dlb_signs();
      return;
    }
  }
  thread_local std::vector<glm::dmat4> m;
  thread_local ProportionSplit prop;
  truth_matrices(c, spec, t, method, &b, m, &prop);
  if (method == skin::Method::kLbs) {
    p.matrices = m;
    return;
  }
  if (prop.rig.empty()) split_to_palette(method, m, b.bind_position, p, b.joint_parents);
  else split_to_palette(method, prop.rig, prop.bind_position, p, b.joint_parents, prop.phase);
  if (method != skin::Method::kDlb) anim::sign_against_parent(b, p.dqs);  // split_to_palette made w >= 0
}

void split_to_palette(skin::Method method, std::span<const glm::dmat4> m, std::span<const glm::dvec3> c, skin::InstancePalette& p,
                      std::span<const int> parents, std::span<const glm::dmat4> pre) {
  thread_local skin::SplitPalette split;
  skin::split_palette(m, c, method == skin::Method::kDlbScale || !pre.empty() ? skin::ScalePath::kGeneral : skin::ScalePath::kRigid, split,
                      parents);
  if (!pre.empty())
    for (std::size_t j = 0; j < split.scale.size(); ++j) split.scale[j] = dq::affine_mul(split.scale[j], pre[j]);
  p.path = split.path;
  p.shared = split.shared;
  p.deciding_joint = split.deciding_joint;
  p.deciding = split.deciding;
  p.singular_joint = split.singular_joint;
  std::swap(p.dqs, split.rigid);  // the memory trades places instance to instance
  std::swap(p.uniform, split.uniform);
  std::swap(p.matrices, split.scale);
  for (auto& q : p.dqs)
    if (q.real.w < 0) q = -q;
}

RigScale rig_scale(const asset::Character& c) {
  RigScale out;
  const anim::TwoPhaseBind bind = anim::two_phase_bind(c);
  std::vector<char> influencing(c.joints.size(), 0);
  for (std::size_t v = 0; v < c.mesh.vertex_count(); ++v)
    for (int k = 0; k < c.mesh.influence_count[v]; ++k) influencing[c.mesh.joints[v][std::size_t(k)]] = 1;
  auto name = [&](std::size_t j) { return asset::joint_name(c, j); };
  std::vector<glm::dvec3> first(c.joints.size());
  std::vector<char> mirrored(c.joints.size(), 0), singular(c.joints.size(), 0);
  bool any_general = false, any_scale = false, seen = false;
  double s_min = 1e300, s_max = -1e300;
  std::vector<glm::dmat4> m;
  skin::SplitPalette split;
  auto sample = [&](int clip, double t, const std::string& where) {
    InstanceSpec spec;
    spec.clip = clip;
    spec.wrap = asset::Wrap::kClamp;
    truth_matrices(c, spec, t, skin::Method::kDlb, &bind, m);
    skin::split_palette(m, bind.bind_position, skin::ScalePath::kRigid, split, bind.joint_parents);
    if (split.deciding_joint >= 0 && (split.path > out.path || out.path_reason.empty())) {  // the first sample of the most general path
      out.path = split.path;
      out.path_reason = skin::path_reason(split.deciding_joint, split.deciding, name(std::size_t(split.deciding_joint))) + " (" + where + ")";
    }
    for (std::size_t j = 0; j < m.size(); ++j) {
      if (!influencing[j]) continue;
      const skin::JointSplit& js = split.joints[j];
      if (js.mirrored) mirrored[j] = 1;
      if (js.degenerate && !singular[j]) {
        singular[j] = 1;
        if (out.singular_where.empty()) out.singular_where = where;
      }
      if (js.path == skin::ScalePath::kGeneral) any_general = true;
      if (js.path != skin::ScalePath::kRigid) any_scale = true;
      if (js.path == skin::ScalePath::kUniform) {
        s_min = std::min(s_min, js.uniform);
        s_max = std::max(s_max, js.uniform);
      } else if (js.path == skin::ScalePath::kRigid) {
        s_min = std::min(s_min, 1.0);
        s_max = std::max(s_max, 1.0);
      }
      if (!seen) first[j] = js.singular;
      else if (glm::length(js.singular - first[j]) > skin::kRigidScaleTolerance * std::max(1.0, glm::length(first[j])))
        out.animated = true;
    }
    seen = true;
  };
  sample(-1, 0.0, "the rest pose");
  for (std::size_t k = 0; k < c.clips.size(); ++k) {
    const auto& cl = c.clips[k];
    for (int i = 0; i <= 64; ++i) {
      const double t = cl.start + (cl.end - cl.start) * i / 64.0;
      char where[160];
      std::snprintf(where, sizeof where, "clip '%s' at %.4g s", cl.name.c_str(), t);
      sample(int(k), t, where);
    }
  }
  if (!any_scale) out.kind = "none";
  else if (any_general) out.kind = "non-uniform";
  else if (s_max - s_min <= skin::kRigidScaleTolerance * s_max) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "global uniform %.6g", s_max);
    out.kind = buf;
  } else out.kind = "per-joint uniform";
  if (out.path == skin::ScalePath::kRigid) out.path_reason = skin::rigid_reason();
  for (std::size_t j = 0; j < c.joints.size(); ++j) {
    if (mirrored[j]) out.mirrored.push_back(name(j));
    if (singular[j]) out.singular.push_back(name(j));
  }
  return out;
}

std::string RigScale::summary() const {
  std::string s = kind + (animated ? ", animated" : "") + "; the dual quaternion methods take the " + skin::scale_path_name(path) +
                  " path (" + path_reason + ")";
  auto list = [](const std::vector<std::string>& v) {
    std::string r;
    for (std::size_t k = 0; k < v.size() && k < 8; ++k) r += (k ? ", '" : "'") + v[k] + "'";
    if (v.size() > 8) r += " and " + std::to_string(v.size() - 8) + " more";
    return r;
  };
  if (!mirrored.empty()) s += "; mirrored joints: " + list(mirrored);
  if (!singular.empty())
    s += "; SINGULAR (zero scale) joints influencing vertices: " + list(singular) + ", first in " + singular_where +
         " (their vertices collapse; the output stays finite)";
  return s;
}


}  // namespace cs::anim
