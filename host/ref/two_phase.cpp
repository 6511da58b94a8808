#include "ref/detail.h"

namespace cs::ref {

Skinned skin_two_phase(const Mesh& mesh, std::span<const glm::dmat4> scale_palette,
                       std::span<const dualquatd> rigid_palette, Antipodality mode, RigidBlend blend) {
  if (scale_palette.size() != rigid_palette.size())
    throw InvalidInput("two-phase palettes differ in size: " + std::to_string(scale_palette.size()) +
                       " scale/shear matrices, " + std::to_string(rigid_palette.size()) + " dual quaternions");
  validate(mesh, rigid_palette.size());
  validate_palette(scale_palette, "two-phase scale/shear palette");
  validate_palette(rigid_palette, "two-phase rigid palette");
  Skinned out = detail::shaped_like(mesh);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const Influences& in = mesh.influences[v];
    const detail::Gathered g = detail::gather(in, rigid_palette);
    const std::span<const double> w(g.w.data(), std::size_t(g.n));
    // Phase one: linear blend of the scale/shear matrices in the rest pose.
    const glm::dmat4 m = detail::blend_matrices(in, scale_palette);
    const glm::dmat3 heavy(scale_palette[in.joint[dq::heaviest(w)]]);
    const glm::dvec3 p1 = glm::dvec3(m * glm::dvec4(mesh.positions[v], 1.0));
    // Phase two: the rigid blend of the rigid parts.
    const dualquatd b = detail::blend_rigid(g, blend, mode);
    out.positions[v] = dq::transform_point(b, p1);
    if (!mesh.normals.empty())
      out.normals[v] = dq::rotate_vector(b.real, detail::transform_normal(glm::dmat3(m), heavy, mesh.normals[v]));
    if (!mesh.tangents.empty()) {
      const glm::dvec4 t = mesh.tangents[v];
      const glm::dvec3 t1 = detail::transform_direction(glm::dmat3(m), heavy, glm::dvec3(t));
      out.tangents[v] = glm::dvec4(dq::rotate_vector(b.real, t1), t.w);
    }
  }
  return out;
}

}  // namespace cs::ref
