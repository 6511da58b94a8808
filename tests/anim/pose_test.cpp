// Palettes for the kernels: strides, signs, two-phase decomposition on real characters.
#include "anim/pose.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include <gtest/gtest.h>

using namespace cs;

namespace {
const asset::Character& walker() {
  static const auto c = asset::load_gltf(asset::default_model_path());
  return c;
}
dq::dualquatd read_dq(const float* p) {
  return dq::dualquatd(dq::Quat<double>(p[3], p[0], p[1], p[2]), dq::Quat<double>(p[7], p[4], p[5], p[6]));
}
}  // namespace

TEST(Palette, LbsRowsWithStride) {
  const auto pose = anim::evaluate(walker(), 0, 0.3, anim::Wrap::kLoop);
  const std::size_t stride = 16;  // padded rows
  std::vector<float> buf(pose.skinning.size() * stride, -7.f);
  anim::write_lbs_palette(pose.skinning, buf.data(), stride);
  for (std::size_t j = 0; j < pose.skinning.size(); ++j) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) EXPECT_FLOAT_EQ(buf[j * stride + std::size_t(r * 4 + c)], float(pose.skinning[j][c][r]));
    for (std::size_t pad = 12; pad < stride; ++pad) EXPECT_EQ(buf[j * stride + pad], -7.f);  // padding untouched
  }
}

TEST(Palette, DualQuaternionsSignedAgainstTheParent) {
  const auto& c = walker();
  for (double t : {0.0, 0.25, 0.5, 0.9}) {
    const auto pose = anim::evaluate(c, 0, t, anim::Wrap::kLoop);
    std::vector<float> buf(pose.skinning.size() * 8);
    anim::write_dq_palette(c, pose.skinning, true, buf.data(), 8);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      const auto q = read_dq(&buf[j * 8]);
      EXPECT_TRUE(dq::is_unit(q, 1e-6));
      EXPECT_LT(glm::length(glm::dvec3(dq::to_matrix(q)[3]) - glm::dvec3(pose.skinning[j][3])), 1e-5);
      const int p = c.joints[j].parent;
      if (p >= 0) {
        EXPECT_GE(dq::dot4(read_dq(&buf[std::size_t(p) * 8]).real, q.real), 0.0) << "joint " << j;
      }
    }
  }
}

// Without scales, two-phase is plain DLB: C' = I and C'' = C.
TEST(Palette, TwoPhaseOnARigidCharacterIsDlb) {
  const auto& c = walker();
  for (double t : {0.0, 0.4, 0.8}) {
    const auto pose = anim::evaluate(c, 0, t, anim::Wrap::kLoop);
    const auto tp = anim::two_phase(c, pose.model);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      double e = 0;
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 3; ++r) e = std::max(e, std::abs(tp.scale[j][col][r] - (col == r ? 1.0 : 0.0)));
      EXPECT_LT(e, 1e-9);
      const glm::dmat4 m = dq::to_matrix(tp.rigid[j]);
      double f = 0;
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 3; ++r) f = std::max(f, std::abs(m[col][r] - pose.skinning[j][col][r]));
      EXPECT_LT(f, 1e-9);
    }
  }
}

// A proportion scale S on one joint at the rest pose scales the vertices bound only to it about that
// joint's bind frame: C' = A S A^-1, C'' = I.
TEST(Palette, ProportionScaleIsLocalToTheJoint) {
  const auto& c = walker();
  const auto pose = anim::evaluate(c, -1, 0.0, anim::Wrap::kClamp);
  std::vector<glm::dmat3> s(c.joints.size(), glm::dmat3(1.0));
  const std::size_t j = 10;
  s[j] = glm::dmat3(glm::dvec3(1.5, 0, 0), glm::dvec3(0, 0.8, 0), glm::dvec3(0, 0, 1.2));
  anim::PaletteOptions opt;
  opt.proportion_scale = s;
  const auto tp = anim::two_phase(c, pose.model, opt);
  const glm::dmat4 a = glm::inverse(c.joints[j].inverse_bind);
  const glm::dmat4 want = a * glm::dmat4(s[j]) * glm::inverse(a);
  for (int col = 0; col < 4; ++col)
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(tp.scale[j][col][r], want[col][r], 1e-9);
  // The children are not scaled, only moved (their bones elongated by S_j).
  for (std::size_t k = 0; k < c.joints.size(); ++k)
    if (c.joints[k].parent == int(j)) {
      const glm::dmat3 lin(tp.scale[k]);
      EXPECT_NEAR(glm::determinant(lin), 1.0, 1e-9) << "child " << k;
    }
}

// The scaled arm: at the rest pose two-phase reproduces the rest mesh (the bind scale is not
// applied twice); while flexing, the result stays finite and rigid-ish where weights are 1.
TEST(Palette, TwoPhaseOnTheScaledArm) {
  const auto c = asset::load_gltf(asset::assets_dir() + "/scaled_arm.glb");
  const auto mesh = ref::to_ref_mesh(c);
  const auto rest = anim::evaluate(c, -1, 0.0, anim::Wrap::kClamp);
  auto tp = anim::two_phase(c, rest.model);
  auto s = ref::skin_two_phase(mesh, tp.scale, tp.rigid);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_LT(glm::length(s.positions[v] - mesh.positions[v]), 1e-6);
  const auto flex = anim::evaluate(c, 0, 0.5, anim::Wrap::kClamp);
  tp = anim::two_phase(c, flex.model);
  s = ref::skin_two_phase(mesh, tp.scale, tp.rigid);
  EXPECT_EQ(ref::count_non_finite(s), 0u);
  const auto lbs = ref::skin_lbs(mesh, flex.skinning);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    if (mesh.influences[v].count == 1 && mesh.influences[v].joint[0] == 0) {  // upper arm: does not move
      EXPECT_LT(glm::length(s.positions[v] - lbs.positions[v]), 1e-6);
    }
}
