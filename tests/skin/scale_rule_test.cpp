// Issue 08's rule 1, as a property: for random affine palettes (scales 0.001 to 1000, rotations near
// 180 degrees, shear, mirrors), a vertex with one influence, or whose influences all have the same
// matrix, gets exactly M_j p and the normal of M_j's cofactor from every method: each kernel on every
// path it can take (rigid, shared, uniform, general; lower palettes promoted), and the double reference of
// LBS, DLB, dlb-precomputed, dlb-scale, DIB and QLB. Singular joints give finite output.
#include "anim/crowd.h"
#include "skin/skinner.h"
#include "ref/skin.h"

#include "support/opencl.h"
#include "support/random.h"
#include "skin/reference.h"

#include <gtest/gtest.h>

using namespace cs;
namespace ccl = cs::skin;  // the skinning contract

namespace {

// Float kernels: the error relative to the magnitudes the vertex's transform goes through
// (|L| (|p| + |c|) + |t| + |c|): float rounding of the split's two phases, which cancel for tiny scales.
constexpr double kKernelRule1 = 2e-5;
// The double reference, relative the same way.
constexpr double kReferenceRule1 = 1e-9;
// Normals, where the matrix's condition number is at most 100 (beyond it float rounding of the
// small singular values alone turns a cofactor normal by more than this).
constexpr double kNormalDeg = 0.05;
constexpr double kCheckedCondition = 100.0;

constexpr int kDistinct = 6;             // joints 0..5 random; joint j + 6 has joint j's matrix
constexpr int kJoints = 2 * kDistinct;

struct Rig {
  ref::Mesh mesh;
  std::vector<char> rule1;  // vertices whose influences share one matrix
};

Rig make_rig(test::Rng& rng) {
  Rig r;
  for (int v = 0; v < 600; ++v) {
    r.mesh.positions.push_back(rng.vec3(2.0));
    r.mesh.normals.push_back(rng.unit3());
    ref::Influences in;
    const int kind = v % 3;  // one influence; 2-4 influences of one matrix; a blend of any joints
    const int j = int(rng.uniform() * kDistinct) % kDistinct;
    in.count = std::uint8_t(kind == 0 ? 1 : 2 + v % 3);
    double sum = 0;
    for (int k = 0; k < in.count; ++k) {
      in.joint[std::size_t(k)] =
          std::uint16_t(kind == 0 ? j : kind == 1 ? (k % 2 ? j + kDistinct : j) : int(rng.uniform() * kJoints) % kJoints);
      in.weight[std::size_t(k)] = rng.uniform(0.05, 1.0);
      sum += in.weight[std::size_t(k)];
    }
    if (kind == 1) in.count = 2;  // j and j + 6: the same joint may not appear twice
    sum = 0;
    for (int k = 0; k < in.count; ++k) sum += in.weight[std::size_t(k)];
    for (int k = 0; k < in.count; ++k) in.weight[std::size_t(k)] /= sum;
    r.mesh.influences.push_back(in);
    r.rule1.push_back(kind != 2);
  }
  ccl::sort_by_magnitude(r.mesh);
  return r;
}

// Random bind positions, one per joint.
std::vector<glm::dvec3> random_centres(test::Rng& rng) {
  std::vector<glm::dvec3> c(kJoints);
  for (auto& x : c) x = rng.vec3(3.0);
  return c;
}

enum class Family { kRigid, kShared, kUniform, kAffine };  // in ScalePath's order

std::vector<glm::dmat4> palette(test::Rng& rng, Family f) {
  std::vector<glm::dmat4> m(kJoints);
  const double shared = std::exp(rng.uniform(std::log(1e-3), std::log(1e3)));
  for (int j = 0; j < kDistinct; ++j) {
    if (f == Family::kAffine) {
      m[std::size_t(j)] = rng.affine();
    } else {
      m[std::size_t(j)] = dq::to_matrix(rng.rigid());
      if (f == Family::kUniform || f == Family::kShared) {
        const double s = std::exp(rng.uniform(std::log(1e-3), std::log(1e3)));
        for (int c = 0; c < 3; ++c) m[std::size_t(j)][c] *= s;
      }
    }
    if (f == Family::kShared) {  // one scale for every joint
      m[std::size_t(j)] = dq::to_matrix(rng.rigid());
      for (int c = 0; c < 3; ++c) m[std::size_t(j)][c] *= shared;
    }
    m[std::size_t(j + kDistinct)] = m[std::size_t(j)];
  }
  return m;
}

double transform_scale(const glm::dmat4& m, const glm::dvec3& p, const glm::dvec3& c) {
  const glm::dmat3 l(m);
  const double norm = std::max({glm::length(l[0]), glm::length(l[1]), glm::length(l[2])});
  return norm * (glm::length(p) + glm::length(c)) + glm::length(glm::dvec3(m[3])) + glm::length(c) + 1e-30;
}

double condition(const glm::dmat3& l) {
  const glm::dmat3 c(glm::cross(l[1], l[2]), glm::cross(l[2], l[0]), glm::cross(l[0], l[1]));
  const double a = std::max({glm::length(l[0]), glm::length(l[1]), glm::length(l[2])});
  const double d = std::abs(glm::determinant(l));
  return d > 0 ? a * std::max({glm::length(c[0]), glm::length(c[1]), glm::length(c[2])}) / d : 1e300;
}

glm::dvec3 truth_normal(const glm::dmat4& m, const glm::dvec3& n) {
  const glm::dmat3 l(m);
  return glm::normalize(glm::dmat3(glm::cross(l[1], l[2]), glm::cross(l[2], l[0]), glm::cross(l[0], l[1])) * n);
}

double angle_deg(const glm::dvec3& a, const glm::dvec3& b) {
  return glm::degrees(std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b)));
}

// Largest rule-1 error of `pos` / `nrm` (per vertex) relative to transform_scale, and normal angle.
struct Rule1 {
  double pos{0}, nrm{0};
  std::size_t non_finite{0};
};
Rule1 check(const Rig& rig, const std::vector<glm::dmat4>& m, const std::vector<glm::dvec3>& c, const std::vector<glm::dvec3>& pos,
            const std::vector<glm::dvec3>& nrm) {
  Rule1 r;
  for (std::size_t v = 0; v < rig.mesh.vertex_count(); ++v) {
    const glm::dvec3 p = pos[v], n = nrm[v];
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::isfinite(n.x) && std::isfinite(n.y) && std::isfinite(n.z))) {
      ++r.non_finite;
      continue;
    }
    if (!rig.rule1[v]) continue;
    const int j = rig.mesh.influences[v].joint[0];
    const glm::dmat4& mj = m[std::size_t(j)];
    const glm::dvec3 want(mj * glm::dvec4(rig.mesh.positions[v], 1.0));
    double cs = 0;
    for (int k = 0; k < rig.mesh.influences[v].count; ++k) cs = std::max(cs, glm::length(c[rig.mesh.influences[v].joint[std::size_t(k)]]));
    r.pos = std::max(r.pos, glm::length(p - want) / transform_scale(mj, rig.mesh.positions[v], glm::dvec3(cs, 0, 0)));
    if (condition(glm::dmat3(mj)) <= kCheckedCondition) r.nrm = std::max(r.nrm, angle_deg(n, truth_normal(mj, rig.mesh.normals[v])));
  }
  return r;
}

}  // namespace

TEST(ScaleRule, EveryMethodGivesTheMatrixWhereAVertexHasOneMatrix) {
  test::Rng rng(2008);
  const Rig rig = make_rig(rng);
  const std::vector<glm::dvec3> c = random_centres(rng);
  for (Family f : {Family::kRigid, Family::kShared, Family::kUniform, Family::kAffine})
    for (int trial = 0; trial < 6; ++trial) {
      const auto m = palette(rng, f);
      SCOPED_TRACE("family " + std::to_string(int(f)) + " trial " + std::to_string(trial));
      // The reference: LBS of M, every DQ method through its split.
      {
        const auto lbs = ref::skin_lbs(rig.mesh, m);
        const Rule1 e = check(rig, m, c, lbs.positions, lbs.normals);
        EXPECT_LT(e.pos, kReferenceRule1);
        EXPECT_LT(e.nrm, 1e-6);
      }
      for (ccl::Method method : {ccl::Method::kDlb, ccl::Method::kDlbPrecomputed, ccl::Method::kDlbScale}) {
        ccl::InstancePalette p;
        anim::split_to_palette(method, m, c, p);
        if (method != ccl::Method::kDlbScale) {
          EXPECT_EQ(int(p.path), int(f)) << ccl::method_name(method);
        }
        for (ref::RigidBlend blend : {ref::RigidBlend::kDlb, ref::RigidBlend::kDib, ref::RigidBlend::kQlb}) {
          if (blend != ref::RigidBlend::kDlb && method != ccl::Method::kDlb) continue;
          const auto s = skin::reference_skin(method, rig.mesh, p, blend);
          const Rule1 e = check(rig, m, c, s.positions, s.normals);
          EXPECT_LT(e.pos, kReferenceRule1) << ccl::method_name(method) << " blend " << int(blend);
          EXPECT_LT(e.nrm, 1e-6) << ccl::method_name(method) << " blend " << int(blend);
          EXPECT_EQ(e.non_finite, 0u);
        }
      }
    }
}

TEST(ScaleRule, EveryKernelOnEveryPathGivesTheMatrixWhereAVertexHasOneMatrix) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(2009);
  const Rig rig = make_rig(rng);
  const std::vector<glm::dvec3> c = random_centres(rng);
  ccl::Skinner sk(*rt, ccl::pack_rest(rig.mesh));
  const std::uint32_t V = sk.vertex_count(), S = sk.stream_floats(false);
  const std::uint32_t n = 19, stride = ccl::palette_stride(n);  // 19 instances: a tile and a part
  for (Family f : {Family::kRigid, Family::kShared, Family::kUniform, Family::kAffine}) {
    std::vector<std::vector<glm::dmat4>> ms(n);
    for (auto& m : ms) m = palette(rng, f);
    for (ccl::Method method : ccl::all_methods()) {
      std::vector<ccl::InstancePalette> pals(n);
      for (std::uint32_t i = 0; i < n; ++i) {
        if (method == ccl::Method::kLbs) pals[i].matrices = ms[i];
        else anim::split_to_palette(method, ms[i], c, pals[i]);
      }
      for (ccl::ScalePath path : {ccl::ScalePath::kRigid, ccl::ScalePath::kShared, ccl::ScalePath::kUniform, ccl::ScalePath::kGeneral}) {
        if (path < ccl::batch_path(method, pals) || ccl::kernel_path(method, path) != path) continue;
        SCOPED_TRACE(std::string(ccl::method_name(method)) + " on the " + skin::scale_path_name(path) + " path, family " +
                     std::to_string(int(f)));
        for (auto layout : {ccl::Layout::kInstanceMajor, ccl::Layout::kVertexMajor}) {
          const auto out = sk.skin(method, layout, ccl::pack_palettes(method, pals, stride, path), n, stride, false, nullptr, ccl::Format::kF32,
                                   path);
          Rule1 worst;
          for (std::uint32_t i = 0; i < n; ++i) {
            std::vector<glm::dvec3> pos(V), nrm(V);
            for (std::uint32_t v = 0; v < V; ++v) {
              const auto at = [&](std::uint32_t k) { return double(out[ccl::output_index(layout, i, v, k, V, S)]); };
              pos[v] = {at(0), at(1), at(2)};
              nrm[v] = {at(3), at(4), at(5)};
            }
            const Rule1 e = check(rig, ms[i], c, pos, nrm);
            worst.pos = std::max(worst.pos, e.pos);
            worst.nrm = std::max(worst.nrm, e.nrm);
            worst.non_finite += e.non_finite;
          }
          EXPECT_LT(worst.pos, kKernelRule1) << ccl::layout_name(layout);
          EXPECT_LT(worst.nrm, kNormalDeg) << ccl::layout_name(layout);
          EXPECT_EQ(worst.non_finite, 0u) << ccl::layout_name(layout);
        }
      }
    }
  }
}

// A singular joint (a zero scale on one axis, or on all three) that influences vertices: reported by
// the split, and every kernel's output finite; its single-influence vertices still land on M p.
TEST(ScaleRule, SingularJointsGiveFiniteOutput) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(77);
  const Rig rig = make_rig(rng);
  const std::vector<glm::dvec3> c = random_centres(rng);
  ccl::Skinner sk(*rt, ccl::pack_rest(rig.mesh));
  const std::uint32_t V = sk.vertex_count(), S = sk.stream_floats(false), stride = ccl::palette_stride(1);
  for (glm::dvec3 zero : {glm::dvec3(1, 0, 1), glm::dvec3(0.0)}) {
    auto m = palette(rng, Family::kRigid);
    for (int j : {1, 1 + kDistinct})
      for (int k = 0; k < 3; ++k) m[std::size_t(j)][k] *= zero[k];
    for (ccl::Method method : ccl::all_methods()) {
      std::vector<ccl::InstancePalette> pals(1);
      if (method == ccl::Method::kLbs) pals[0].matrices = m;
      else anim::split_to_palette(method, m, c, pals[0]);
      if (method != ccl::Method::kLbs) {
        EXPECT_EQ(pals[0].singular_joint, 1) << ccl::method_name(method);
      }
      const auto path = ccl::batch_path(method, pals);
      const auto out = sk.skin(method, ccl::Layout::kInstanceMajor, ccl::pack_palettes(method, pals, stride, path), 1, stride, false, nullptr,
                               ccl::Format::kF32, path);
      std::size_t bad = 0;
      double worst = 0;
      for (std::uint32_t v = 0; v < V; ++v) {
        for (std::uint32_t k = 0; k < S; ++k) bad += !std::isfinite(out[ccl::output_index(ccl::Layout::kInstanceMajor, 0, v, k, V, S)]);
        if (rig.mesh.influences[v].count == 1 || rig.rule1[v]) {
          const glm::dmat4& mj = m[rig.mesh.influences[v].joint[0]];
          const auto at = [&](std::uint32_t k) { return double(out[ccl::output_index(ccl::Layout::kInstanceMajor, 0, v, k, V, S)]); };
          const glm::dvec3 want(mj * glm::dvec4(rig.mesh.positions[v], 1.0));
          worst = std::max(worst, glm::length(glm::dvec3(at(0), at(1), at(2)) - want) / transform_scale(mj, rig.mesh.positions[v], glm::dvec3(3.0 * std::sqrt(3.0), 0, 0)));
        }
      }
      EXPECT_EQ(bad, 0u) << ccl::method_name(method);
      EXPECT_LT(worst, kKernelRule1) << ccl::method_name(method);
    }
  }
}
