#include "skin/reference.h"

namespace cs::skin {

ref::Skinned reference_skin(Method method, const ref::Mesh& mesh, const InstancePalette& p, ref::RigidBlend blend) {
  const auto signs = method == Method::kDlbPrecomputed ? dq::Antipodality::kAsGiven : dq::Antipodality::kPerVertex;
  if (method == Method::kLbs) return ref::skin_lbs(mesh, p.matrices);
  if (method == Method::kDlbScale) return ref::skin_two_phase(mesh, p.matrices, p.dqs, signs, blend);
  if (p.path == ScalePath::kRigid) {
    switch (blend) {
      case ref::RigidBlend::kDib: return ref::skin_dib(mesh, p.dqs);
      case ref::RigidBlend::kQlb: return ref::skin_qlb(mesh, p.dqs);
      default: return ref::skin_dlb(mesh, p.dqs, signs);
    }
  }
  std::vector<glm::dmat4> scale(p.dqs.size());
  for (std::size_t j = 0; j < scale.size(); ++j) scale[j] = p.scale_matrix(j);
  return ref::skin_two_phase(mesh, scale, p.dqs, signs, blend);
}

}  // namespace cs::skin
