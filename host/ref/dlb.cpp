#include "ref/detail.h"

namespace cs::ref {

Skinned skin_dlb(const Mesh& mesh, std::span<const dualquatd> palette, Antipodality mode) {
  validate(mesh, palette.size());
  validate_palette(palette, "DLB palette");
  Skinned out = detail::shaped_like(mesh);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const detail::Gathered g = detail::gather(mesh.influences[v], palette);
    const auto b = dq::dlb<double>({g.w.data(), std::size_t(g.n)}, {g.q.data(), std::size_t(g.n)}, mode);
    detail::apply_rigid(b.q, mesh.positions[v], mesh, v, out);
  }
  return out;
}

}  // namespace cs::ref
