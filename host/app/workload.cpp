#include "app/workload.h"

#include "dq/blend.h"

#include <random>

namespace cs::app {

std::vector<InstanceSpec> varied_instances(const asset::Character& c, std::uint32_t n, std::uint64_t seed, bool vary,
                                           bool proportions) {
  std::vector<InstanceSpec> out(n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::uint32_t i = 0; i < n; ++i) {
    InstanceSpec& s = out[i];
    s.clip = c.clips.empty() ? -1 : int(i % c.clips.size());
    if (!vary) {
      s.wrap = anim::Wrap::kClamp;
      continue;
    }
    const double len = s.clip >= 0 ? c.clips[std::size_t(s.clip)].end : 1.0;
    s.time_offset = u(rng) * len;
    s.speed = 0.8 + 0.45 * u(rng);
    if (proportions) {
      s.proportion.assign(c.joints.size(), glm::dmat3(1.0));
      for (auto& m : s.proportion)
        if (u(rng) < 0.33) m = glm::dmat3(glm::dvec3(0.85 + 0.35 * u(rng), 0, 0), glm::dvec3(0, 0.85 + 0.35 * u(rng), 0),
                                          glm::dvec3(0, 0, 0.85 + 0.35 * u(rng)));
    }
  }
  return out;
}

cl::InstancePalette instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, cl::Method method,
                                     const anim::TwoPhaseBind* bind) {
  cl::InstancePalette p;
  instance_palette(c, spec, t, method, bind, p);
  return p;
}

void instance_palette(const asset::Character& c, const InstanceSpec& spec, double t, cl::Method method,
                      const anim::TwoPhaseBind* bind, cl::InstancePalette& p) {
  p.matrices.clear();
  p.dqs.clear();
  auto sign_against_parent = [&](std::vector<dq::dualquatd>& q) {
    if (bind && anim::sign_against_parent(*bind, q)) return;
    thread_local std::vector<int> parents;
    parents.resize(c.joints.size());
    for (std::size_t j = 0; j < c.joints.size(); ++j) parents[j] = c.joints[j].parent;
    dq::sign_against_parent<double>(parents, q);
  };
  auto dlb_signs = [&] {
    for (auto& q : p.dqs)
      if (q.real.w < 0) q = -q;
    if (method == cl::Method::kDlbPrecomputed) sign_against_parent(p.dqs);
  };
  thread_local std::vector<anim::Trs> locals;  // reused: a crowd calls this per instance per frame
  anim::PaletteOptions two_phase_opt;
  two_phase_opt.proportion_scale = spec.proportion;
  if ((method == cl::Method::kDlb || method == cl::Method::kDlbPrecomputed) && bind && !bind->inverse_bind_rigid.empty()) {
    const auto root = spec.root == glm::dmat4(1.0) ? dq::FromMatrix<double>{dq::identity<double>(), {}}
                                                   : dq::from_rigid_matrix(spec.root, anim::kRigidTolerance);
    if (root.dq) anim::sample_locals(c, spec.clip, spec.time(t), spec.wrap, locals);
    if (root.dq && anim::rigid_dq_skinning(c, locals, bind->inverse_bind_rigid, dq::to_rigid(*root.dq), p.dqs)) {
      dlb_signs();
      return;
    }
  }
  if (method == cl::Method::kDlbScale && bind && bind->order.size() == c.joints.size()) {
    // Two-phase palettes from the locals alone: no model or skinning matrices.
    thread_local anim::TwoPhase tp;  // its memory and p's trade places instance to instance
    anim::sample_locals(c, spec.clip, spec.time(t), spec.wrap, locals);
    anim::two_phase(c, locals, spec.root, two_phase_opt, *bind, tp);
    std::swap(p.matrices, tp.scale);
    std::swap(p.dqs, tp.rigid);
    sign_against_parent(p.dqs);
    return;
  }
  thread_local anim::Pose pose;  // reused, as `locals` above
  anim::evaluate(c, spec.clip, spec.time(t), spec.wrap, pose, method != cl::Method::kDlbScale);
  if (spec.root != glm::dmat4(1.0)) {
    if (method == cl::Method::kDlbScale) {  // two-phase needs the placed model matrices themselves
      for (auto& m : pose.model) m = spec.root * m;
    } else {
      for (auto& m : pose.skinning) m = spec.root * m;  // root (F_j B_j^-1): one product per joint
    }
  }
  switch (method) {
    case cl::Method::kLbs:
      p.matrices = pose.skinning;
      break;
    case cl::Method::kDlb:
    case cl::Method::kDlbPrecomputed:
      p.dqs.reserve(pose.skinning.size());
      for (const auto& m : pose.skinning) p.dqs.push_back(anim::rigid_part(m));
      dlb_signs();
      break;
    case cl::Method::kDlbScale: {  // without a bind: the bind is made here, the relative poses split from the model matrices
      auto tp = anim::two_phase(c, pose.model, two_phase_opt, bind);
      p.matrices = std::move(tp.scale);
      p.dqs = std::move(tp.rigid);
      sign_against_parent(p.dqs);
      break;
    }
  }
}

ref::Skinned reference_skin(cl::Method method, const ref::Mesh& mesh, const cl::InstancePalette& p) {
  switch (method) {
    case cl::Method::kLbs: return ref::skin_lbs(mesh, p.matrices);
    case cl::Method::kDlb: return ref::skin_dlb(mesh, p.dqs, dq::Antipodality::kPerVertex);
    case cl::Method::kDlbPrecomputed: return ref::skin_dlb(mesh, p.dqs, dq::Antipodality::kAsGiven);
    case cl::Method::kDlbScale: return ref::skin_two_phase(mesh, p.matrices, p.dqs);
  }
  return {};
}

}  // namespace cs::app
