#include "ref/detail.h"

namespace cs::ref {

namespace detail {
namespace {
// QLB: each C_i split into (q_i, t_i) about the model origin, q = normalise(sum w_i q_i) with
// Algorithm 2 signs, t = sum w_i t_i.
dualquatd blend_qlb(const Gathered& g) {
  dq::Quat<double> q(0, 0, 0, 0);
  glm::dvec3 t(0.0);
  for (int k = 0; k < g.n; ++k) {
    const double s = (k > 0 && dq::dot4(g.q[0].real, g.q[k].real) < 0) ? -1.0 : 1.0;  // Algorithm 2
    q += g.q[k].real * (s * g.w[k]);
    t += dq::translation(g.q[k]) * g.w[k];
  }
  const double n = std::sqrt(dq::dot4(q, q));
  if (!(n > dq::kDegenerateBlend<double>)) q = g.q[dq::heaviest<double>({g.w.data(), std::size_t(g.n)})].real;
  else q = q / n;
  return dq::from_rotation_translation(q, t);
}
}  // namespace

dualquatd blend_rigid(const Gathered& g, RigidBlend blend, Antipodality mode) {
  const std::span<const double> w(g.w.data(), std::size_t(g.n));
  const std::span<const dualquatd> q(g.q.data(), std::size_t(g.n));
  switch (blend) {
    case RigidBlend::kDib: return dq::dib<double>(w, q, {}).q;
    case RigidBlend::kQlb: return blend_qlb(g);
    default: return dq::dlb<double>(w, q, mode).q;
  }
}
}  // namespace detail

Skinned skin_qlb(const Mesh& mesh, std::span<const dualquatd> palette) {
  validate(mesh, palette.size());
  validate_palette(palette, "QLB palette");
  Skinned out = detail::shaped_like(mesh);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    detail::apply_rigid(detail::blend_rigid(detail::gather(mesh.influences[v], palette), RigidBlend::kQlb, Antipodality::kPerVertex),
                        mesh.positions[v], mesh, v, out);
  return out;
}

}  // namespace cs::ref
