#include "anim/pose.h"

#include "anim/two_phase_palette.h"
#include "dq/blend.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace cs::anim {

void local_to_model(const asset::Character& c, std::span<const Trs> locals, std::span<glm::dmat4> model) {
  for (std::size_t n = 0; n < c.nodes.size(); ++n) {
    const glm::dmat4 l = locals[n].matrix();
    const int p = c.nodes[n].parent;
    model[n] = p >= 0 ? affine_mul(model[std::size_t(p)], l) : l;
  }
}

void skinning_matrices(const asset::Character& c, std::span<const glm::dmat4> model, std::span<glm::dmat4> out) {
  for (std::size_t j = 0; j < c.joints.size(); ++j) out[j] = affine_mul(model[std::size_t(c.joints[j].node)], c.joints[j].inverse_bind);
}

namespace {

// Splits an affine m = [R diag(d) | t] into (rigid [R | t], d); R is the nearest rotation of the
// column-normalised 3x3. A mirroring m (negative determinant) gets d.x < 0, the loader's convention
// for node matrices, so that R is a rotation and not a reflection.
struct ScaleSplit {
  dq::RigidTransform<double> rigid;
  glm::dvec3 scale;
};
ScaleSplit split_scale(const glm::dmat4& m) {
  glm::dvec3 d(glm::length(glm::dvec3(m[0])), glm::length(glm::dvec3(m[1])), glm::length(glm::dvec3(m[2])));
  for (int k = 0; k < 3; ++k)
    if (!(d[k] > 1e-12)) d[k] = 1.0;
  if (glm::determinant(glm::dmat3(m)) < 0) d.x = -d.x;
  return {rigid_transform(glm::dmat3(glm::dvec3(m[0]) / d.x, glm::dvec3(m[1]) / d.y, glm::dvec3(m[2]) / d.z), glm::dvec3(m[3])), d};
}

}  // namespace

dq::dualquatd rigid_part(const glm::dmat4& m) {
  const dq::RigidTransform<double> r = split_scale(m).rigid;
  return dq::from_rotation_translation(r.r, r.t);
}

void write_lbs_palette(std::span<const glm::dmat4> skinning, float* out, std::size_t stride) {
  for (std::size_t j = 0; j < skinning.size(); ++j) {
    float* o = out + j * stride;
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 4; ++col) o[r * 4 + col] = float(skinning[j][col][r]);
  }
}

namespace {

std::vector<int> palette_parents(const asset::Character& c) {
  std::vector<int> p(c.joints.size());
  for (std::size_t j = 0; j < c.joints.size(); ++j) p[j] = c.joints[j].parent;
  return p;
}

void fix_signs(const asset::Character& c, std::span<dq::dualquatd> q, bool against_parent) {
  if (against_parent) {
    const auto parents = palette_parents(c);
    if (!dq::sign_against_parent<double>(parents, q)) throw std::logic_error("palette parents form a cycle");
  } else {
    for (auto& x : q)
      if (x.real.w < 0) x = -x;
  }
}

void write_dq(const dq::dualquatd& q, float* o) {
  const double v[8] = {q.real.x, q.real.y, q.real.z, q.real.w, q.dual.x, q.dual.y, q.dual.z, q.dual.w};
  for (int k = 0; k < 8; ++k) o[k] = float(v[k]);
}

}  // namespace

void write_dq_palette(const asset::Character& c, std::span<const glm::dmat4> skinning, bool sign_against_parent,
                      float* out, std::size_t stride) {
  std::vector<dq::dualquatd> q(skinning.size());
  for (std::size_t j = 0; j < q.size(); ++j) q[j] = rigid_part(skinning[j]);
  fix_signs(c, q, sign_against_parent);
  for (std::size_t j = 0; j < q.size(); ++j) write_dq(q[j], out + j * stride);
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
  b.rest.resize(n);
  b.rest_inverse.resize(n);
  b.relative_begin.resize(n + 1);
  b.bind_scale.resize(n);
  std::vector<glm::dmat4> rest(n);
  for (std::size_t k = 0; k < n; ++k) {
    const asset::Joint& jt = c.joints[b.order[k]];
    const int p = jt.parent;
    b.parents[k] = p >= 0 ? int(rank[std::size_t(p)]) : -1;
    // The node path from just below the parent joint's node (a root joint: from the top) to its own.
    const int stop = p >= 0 ? c.joints[std::size_t(p)].node : -1;
    const std::size_t first = b.relative_nodes.size();
    int node = jt.node;
    for (; node != stop; node = c.nodes[std::size_t(node)].parent) {
      if (node < 0)
        throw std::invalid_argument("two_phase_bind: " + (c.source.empty() ? std::string("generated character") : c.source) + ": joint " +
                                    std::to_string(b.order[k]) + ": its parent joint " + std::to_string(p) + " is not an ancestor of its node");
      b.relative_nodes.push_back(node);
    }
    std::reverse(b.relative_nodes.begin() + std::ptrdiff_t(first), b.relative_nodes.end());
    b.relative_begin[k] = first;
    const glm::dmat4 bind = glm::inverse(jt.inverse_bind);  // A_j
    const glm::dmat4 rel_bind = p >= 0 ? c.joints[std::size_t(p)].inverse_bind * bind : bind;
    const auto [r, d_bind] = split_scale(rel_bind);  // R_j (rigid bind-pose bone) and the bind's own scale
    b.rest[k] = r;
    b.rest_inverse[k] = dq::inverse(r);
    rest[k] = rigid_matrix(r);
    b.bind_scale[k] = d_bind;
  }
  b.relative_begin[n] = b.relative_nodes.size();
  b.rest_absolute_inverse = rest_absolute_inverse(b.parents, rest);
  b.bind_matrix.resize(n);
  b.bind_position.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    b.bind_matrix[j] = affine_inverse(c.joints[j].inverse_bind);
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
    const Clip& cl = c.clips.at(std::size_t(clip));
    sample_clip(cl, wrap_time(cl, t, wrap), out);
  }
}

namespace {

// Two-phase palettes once each joint's relative pose is known: rel(k, j) gives R_j T_j and the posed
// scale of the joint at `bind.order` position k (palette entry j).
template <class Relative>
void two_phase_from(const asset::Character& c, const PaletteOptions& opt, const TwoPhaseBind& bind, Relative rel, TwoPhase& out) {
  const std::size_t n = c.joints.size();
  if (!opt.proportion_scale.empty() && opt.proportion_scale.size() != n)
    throw std::invalid_argument("proportion scales: " + std::to_string(opt.proportion_scale.size()) + " given for " +
                                std::to_string(n) + " joints");
  // Reused per thread: a crowd calls this per instance per frame. All in `bind.order` positions.
  thread_local std::vector<dq::RigidTransform<double>> pose;  // T_j
  thread_local std::vector<glm::dmat3> scale;                 // S_j
  thread_local std::vector<glm::dmat4> scale_out;
  thread_local std::vector<dq::dualquatd> rigid_out;
  pose.resize(n);
  scale.resize(n);
  scale_out.resize(n);
  rigid_out.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t j = bind.order[k];
    const ScaleSplit r = rel(k, j);
    pose[k] = bind.rest_inverse[k] * r.rigid;  // T_j: a product of rigid transforms
    // The bind pose's scale is already in the rest mesh; only the change from it is a local S_j.
    const glm::dvec3 d = r.scale / bind.bind_scale[k];
    const glm::dmat3 s = opt.proportion_scale.empty() ? glm::dmat3(1.0) : opt.proportion_scale[j];
    scale[k] = glm::dmat3(d * s[0], d * s[1], d * s[2]);  // diag(d) s
  }
  two_phase_chain(bind.parents, bind.rest, pose, scale, bind.rest_absolute_inverse, scale_out, rigid_out);
  out.scale.resize(n);
  out.rigid.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    out.scale[bind.order[k]] = scale_out[k];
    out.rigid[bind.order[k]] = rigid_out[k];
  }
}

}  // namespace

TwoPhase two_phase(const asset::Character& c, std::span<const glm::dmat4> model, const PaletteOptions& opt, const TwoPhaseBind* bind) {
  TwoPhaseBind local;
  if (!bind || bind->order.size() != c.joints.size()) {
    local = two_phase_bind(c);
    bind = &local;
  }
  if (model.size() != c.nodes.size())
    throw std::invalid_argument("two_phase: " + std::to_string(model.size()) + " model matrices for " + std::to_string(c.nodes.size()) + " nodes");
  // F_p^-1 of each parent joint p (model matrices are affine), once however many children it has.
  std::vector<glm::dmat4> parent_inverse(c.joints.size());
  std::vector<char> inverted(c.joints.size(), 0);
  TwoPhase out;
  two_phase_from(c, opt, *bind, [&](std::size_t, std::size_t j) {
    const asset::Joint& jt = c.joints[j];
    const glm::dmat4& g = model[std::size_t(jt.node)];  // F_j
    if (jt.parent < 0) return split_scale(g);
    const auto p = std::size_t(jt.parent);
    if (!inverted[p]) {
      parent_inverse[p] = affine_inverse(model[std::size_t(c.joints[p].node)]);
      inverted[p] = 1;
    }
    return split_scale(affine_mul(parent_inverse[p], g));
  }, out);
  return out;
}

void two_phase(const asset::Character& c, std::span<const Trs> locals, const glm::dmat4& root, const PaletteOptions& opt,
               const TwoPhaseBind& bind, TwoPhase& out) {
  if (bind.order.size() != c.joints.size() || bind.relative_begin.size() != c.joints.size() + 1 || locals.size() != c.nodes.size())
    throw std::invalid_argument("two_phase: the bind or the locals do not match the character's " + std::to_string(c.joints.size()) +
                                " joints and " + std::to_string(c.nodes.size()) + " nodes");
  const bool placed = root != glm::dmat4(1.0);
  two_phase_from(c, opt, bind, [&](std::size_t k, std::size_t) -> ScaleSplit {
    const std::size_t first = bind.relative_begin[k], end = bind.relative_begin[k + 1];
    const bool top = bind.parents[k] < 0;
    if (end - first == 1 && !(top && placed)) {
      const Trs& l = locals[std::size_t(bind.relative_nodes[first])];
      if (l.scale.x > 1e-12 && l.scale.y > 1e-12 && l.scale.z > 1e-12)
        return {{glm::normalize(l.rotation), l.translation}, l.scale};  // T R S: the split, without splitting
    }
    glm::dmat4 m = top ? root : glm::dmat4(1.0);
    for (std::size_t i = first; i < end; ++i) m = affine_mul(m, locals[std::size_t(bind.relative_nodes[i])].matrix());
    return split_scale(m);
  }, out);
}

void write_two_phase_palette(const asset::Character& c, const TwoPhase& tp, bool sign_against_parent, float* out,
                             std::size_t stride) {
  std::vector<dq::dualquatd> q = tp.rigid;
  fix_signs(c, q, sign_against_parent);
  write_lbs_palette(tp.scale, out, stride);
  for (std::size_t j = 0; j < q.size(); ++j) write_dq(q[j], out + j * stride + 12);
}

Pose evaluate(const asset::Character& c, int clip, double t, Wrap wrap) {
  Pose p;
  evaluate(c, clip, t, wrap, p);
  return p;
}

void evaluate(const asset::Character& c, int clip, double t, Wrap wrap, Pose& p, bool with_skinning) {
  sample_locals(c, clip, t, wrap, p.locals);
  p.model.resize(c.nodes.size());
  local_to_model(c, p.locals, p.model);
  p.skinning.resize(with_skinning ? c.joints.size() : 0);
  if (with_skinning) skinning_matrices(c, p.model, p.skinning);
}

}  // namespace cs::anim
