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
  for (std::size_t j = 0; j < c.joints.size(); ++j) out[j] = model[std::size_t(c.joints[j].node)] * c.joints[j].inverse_bind;
}

namespace {

// Splits an affine m = [R diag(d) | t] into (rigid [R | t], d).
std::pair<glm::dmat4, glm::dvec3> split_scale(const glm::dmat4& m) {
  glm::dvec3 d(glm::length(glm::dvec3(m[0])), glm::length(glm::dvec3(m[1])), glm::length(glm::dvec3(m[2])));
  for (int k = 0; k < 3; ++k)
    if (!(d[k] > 1e-12)) d[k] = 1.0;
  const glm::dmat3 r{glm::dvec3(m[0]) / d.x, glm::dvec3(m[1]) / d.y, glm::dvec3(m[2]) / d.z};
  const glm::dquat q = glm::normalize(glm::quat_cast(r));  // nearest rotation for the small residue
  glm::dmat4 rigid(glm::mat3_cast(q));
  rigid[3] = glm::dvec4(glm::dvec3(m[3]), 1.0);
  return {rigid, d};
}

}  // namespace

dq::dualquatd rigid_part(const glm::dmat4& m) {
  // split_scale's rotation without its matrix round trip: the nearest rotation of the column-normalised
  // 3x3, as a unit quaternion.
  glm::dvec3 d(glm::length(glm::dvec3(m[0])), glm::length(glm::dvec3(m[1])), glm::length(glm::dvec3(m[2])));
  for (int k = 0; k < 3; ++k)
    if (!(d[k] > 1e-12)) d[k] = 1.0;
  const glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(glm::dvec3(m[0]) / d.x, glm::dvec3(m[1]) / d.y, glm::dvec3(m[2]) / d.z)));
  return dq::from_rotation_translation(q, glm::dvec3(m[3]));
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
  b.bind_scale.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const asset::Joint& jt = c.joints[b.order[k]];
    const int p = jt.parent;
    b.parents[k] = p >= 0 ? int(rank[std::size_t(p)]) : -1;
    const glm::dmat4 bind = glm::inverse(jt.inverse_bind);  // A_j
    const glm::dmat4 rel_bind = p >= 0 ? c.joints[std::size_t(p)].inverse_bind * bind : bind;
    const auto [r, d_bind] = split_scale(rel_bind);  // R_j (rigid bind-pose bone) and the bind's own scale
    b.rest[k] = r;
    b.rest_inverse[k] = rigid_inverse(r);
    b.bind_scale[k] = d_bind;
  }
  b.rest_absolute_inverse = rest_absolute_inverse(b.parents, b.rest);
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

TwoPhase two_phase(const asset::Character& c, std::span<const glm::dmat4> model, const PaletteOptions& opt, const TwoPhaseBind* bind) {
  const std::size_t n = c.joints.size();
  if (!opt.proportion_scale.empty() && opt.proportion_scale.size() != n)
    throw std::invalid_argument("proportion scales: " + std::to_string(opt.proportion_scale.size()) + " given for " +
                                std::to_string(n) + " joints");
  TwoPhaseBind local;
  if (!bind || bind->order.size() != n) {
    local = two_phase_bind(c);
    bind = &local;
  }
  std::vector<glm::dmat4> pose(n);
  std::vector<glm::dmat3> scale(n);
  // F_p^-1 of each parent joint p (model matrices are affine), once however many children it has.
  std::vector<glm::dmat4> parent_inverse(n);
  std::vector<char> inverted(n, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t j = bind->order[k];
    const asset::Joint& jt = c.joints[j];
    const glm::dmat4& g = model[std::size_t(jt.node)];  // F_j
    glm::dmat4 rel_pose = g;
    if (jt.parent >= 0) {
      const auto p = std::size_t(jt.parent);
      if (!inverted[p]) {
        parent_inverse[p] = affine_inverse(model[std::size_t(c.joints[p].node)]);
        inverted[p] = 1;
      }
      rel_pose = affine_mul(parent_inverse[p], g);
    }
    const auto [pr, d_pose] = split_scale(rel_pose);  // R_j T_j and the posed scale
    pose[k] = affine_mul(bind->rest_inverse[k], pr);  // T_j: a product of rigid matrices
    // The bind pose's scale is already in the rest mesh; only the change from it is a local S_j.
    const glm::dvec3 d = d_pose / bind->bind_scale[k];
    const glm::dmat3 s = opt.proportion_scale.empty() ? glm::dmat3(1.0) : opt.proportion_scale[j];
    scale[k] = glm::dmat3(glm::dvec3(d.x, 0, 0), glm::dvec3(0, d.y, 0), glm::dvec3(0, 0, d.z)) * s;
  }
  const TwoPhasePalette tp = two_phase_palette(bind->parents, bind->rest, pose, scale, /*validate=*/false, bind->rest_absolute_inverse);
  TwoPhase out;
  out.scale.resize(n);
  out.rigid.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    out.scale[bind->order[k]] = tp.scale[k];
    out.rigid[bind->order[k]] = tp.rigid[k];
  }
  return out;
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

void evaluate(const asset::Character& c, int clip, double t, Wrap wrap, Pose& p) {
  sample_locals(c, clip, t, wrap, p.locals);
  p.model.resize(c.nodes.size());
  local_to_model(c, p.locals, p.model);
  p.skinning.resize(c.joints.size());
  skinning_matrices(c, p.model, p.skinning);
}

}  // namespace cs::anim
