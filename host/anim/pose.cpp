#include "anim/pose.h"

#include "anim/two_phase_palette.h"
#include "dq/blend.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace cs::anim {

void skinning_matrices(const asset::Character& c, std::span<const glm::dmat4> model, std::span<glm::dmat4> out) {
  for (std::size_t j = 0; j < c.joints.size(); ++j) out[j] = dq::affine_mul(model[std::size_t(c.joints[j].node)], c.joints[j].inverse_bind);
}

bool sign_against_parent(const TwoPhaseBind& bind, std::span<dq::dualquatd> q) {
  if (q.size() != bind.order.size()) return false;
  for (std::size_t k = 0; k < q.size(); ++k) {
    const int p = bind.parents[k];
    if (p < 0) continue;
    dq::dualquatd& x = q[bind.order[k]];
    if (dq::dot4(q[bind.order[std::size_t(p)]].real, x.real) < 0.0) x = -x;
  }
  return true;
}

TwoPhaseBind two_phase_bind(const asset::Character& c) {
  const std::size_t n = c.joints.size();
  TwoPhaseBind b;
  b.order.resize(n);
  std::iota(b.order.begin(), b.order.end(), std::size_t(0));
  std::stable_sort(b.order.begin(), b.order.end(), [&](std::size_t x, std::size_t y) { return c.joints[x].node < c.joints[y].node; });
  std::vector<std::size_t> rank(n);
  for (std::size_t k = 0; k < n; ++k) rank[b.order[k]] = k;
  b.parents.resize(n);
  b.joint_parents.resize(n);
  for (std::size_t j = 0; j < n; ++j) b.joint_parents[j] = c.joints[j].parent;
  for (std::size_t k = 0; k < n; ++k) {
    const asset::Joint& jt = c.joints[b.order[k]];
    const int p = jt.parent;
    b.parents[k] = p >= 0 ? int(rank[std::size_t(p)]) : -1;
    // The parent joint's node must be an ancestor of this joint's node.
    const int stop = p >= 0 ? c.joints[std::size_t(p)].node : -1;
    for (int node = jt.node; node != stop; node = c.nodes[std::size_t(node)].parent)
      if (node < 0)
        throw std::invalid_argument("two_phase_bind: " + (c.source.empty() ? std::string("generated character") : c.source) + ": joint " +
                                    std::to_string(b.order[k]) + ": its parent joint " + std::to_string(p) + " is not an ancestor of its node");
  }
  b.bind_matrix.resize(n);
  b.bind_position.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    b.bind_matrix[j] = dq::affine_inverse(c.joints[j].inverse_bind);
    b.bind_position[j] = glm::dvec3(b.bind_matrix[j][3]);
  }
  b.inverse_bind_rigid.reserve(n);
  for (const asset::Joint& jt : c.joints) {
    const auto q = dq::from_rigid_matrix(jt.inverse_bind, kRigidTolerance);
    if (!q.dq) {
      b.inverse_bind_rigid.clear();
      break;
    }
    b.inverse_bind_rigid.push_back(dq::to_rigid(*q.dq));
  }
  return b;
}

bool rigid_dq_skinning(const asset::Character& c, std::span<const Trs> locals,
                       std::span<const dq::RigidTransform<double>> inverse_bind, const dq::RigidTransform<double>& root,
                       std::vector<dq::dualquatd>& out) {
  if (inverse_bind.size() != c.joints.size() || locals.size() != c.nodes.size()) return false;
  thread_local std::vector<dq::RigidTransform<double>> model;  // per node; reused (one crowd, many calls)
  model.resize(c.nodes.size());
  for (std::size_t n = 0; n < c.nodes.size(); ++n) {
    const Trs& l = locals[n];
    if (l.scale != glm::dvec3(1.0)) return false;
    // glTF's T R S with S = 1: the rotation, then the translation.
    const dq::RigidTransform<double> q{l.rotation, l.translation};
    const int p = c.nodes[n].parent;
    model[n] = (p >= 0 ? model[std::size_t(p)] : root) * q;
  }
  out.resize(c.joints.size());
  for (std::size_t j = 0; j < c.joints.size(); ++j) out[j] = dq::to_dualquat(model[std::size_t(c.joints[j].node)] * inverse_bind[j]);
  return true;
}

std::vector<Trs> sample_locals(const asset::Character& c, int clip, double t, Wrap wrap) {
  std::vector<Trs> locals;
  sample_locals(c, clip, t, wrap, locals);
  return locals;
}

void sample_locals(const asset::Character& c, int clip, double t, Wrap wrap, std::vector<Trs>& out) {
  out.resize(c.nodes.size());
  for (std::size_t n = 0; n < c.nodes.size(); ++n) out[n] = c.nodes[n].rest;
  if (clip >= 0) {
    const asset::Clip& cl = c.clips.at(std::size_t(clip));
    asset::sample_clip(cl, asset::wrap_time(cl, t, wrap), out);
  }
}

Pose evaluate(const asset::Character& c, int clip, double t, Wrap wrap) {
  Pose p;
  evaluate(c, clip, t, wrap, p);
  return p;
}

void evaluate(const asset::Character& c, int clip, double t, Wrap wrap, Pose& p, bool with_skinning) {
  sample_locals(c, clip, t, wrap, p.locals);
  p.model.resize(c.nodes.size());
  asset::local_to_model(c, p.locals, p.model);
  p.skinning.resize(with_skinning ? c.joints.size() : 0);
  if (with_skinning) skinning_matrices(c, p.model, p.skinning);
}

}  // namespace cs::anim
