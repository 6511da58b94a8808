#include "ref/detail.h"

namespace cs::ref {

Skinned skin_qlb(const Mesh& mesh, std::span<const dualquatd> palette) {
  validate(mesh, palette.size());
  validate_palette(palette, "QLB palette");
  Skinned out = detail::shaped_like(mesh);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const detail::Gathered g = detail::gather(mesh.influences[v], palette);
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
    detail::apply_rigid(dq::from_rotation_translation(q, t), mesh.positions[v], mesh, v, out);
  }
  return out;
}

}  // namespace cs::ref
