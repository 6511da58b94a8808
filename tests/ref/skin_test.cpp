// The reference methods: validity (rejections with their messages) and results.
#include "ref/skin.h"

#include "support/random.h"

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

using namespace cs;

namespace {

ref::Mesh random_mesh(test::Rng& rng, int vertices, int joints, int max_influences, bool negative_weights = false) {
  ref::Mesh m;
  for (int v = 0; v < vertices; ++v) {
    m.positions.push_back(rng.vec3(2));
    m.normals.push_back(rng.unit3());
    m.tangents.push_back(glm::dvec4(rng.unit3(), rng.uniform() < 0.5 ? -1.0 : 1.0));
    ref::Influences in;
    in.count = std::uint8_t(1 + int(rng.uniform() * max_influences) % max_influences);
    double s = 0;
    for (int k = 0; k < in.count; ++k) {
      in.joint[k] = std::uint16_t(int(rng.uniform() * joints) % joints);
      in.weight[k] = rng.uniform(negative_weights ? -0.3 : 0.05, 1.0);
      s += in.weight[k];
    }
    if (std::abs(s) > 1e-3)
      for (int k = 0; k < in.count; ++k) in.weight[k] /= s;
    m.influences.push_back(in);
  }
  return m;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ref::InvalidInput& e) {
    return e.what();
  }
  return "(no error)";
}

const std::vector<dq::dualquatd> kTwoIdentities(2, dq::identity<double>());
const std::vector<glm::dmat4> kTwoIdentityMatrices(2, glm::dmat4(1.0));

}  // namespace

TEST(RefValidity, RejectionsNameTheVertexAndTheRule) {
  test::Rng rng(41);
  auto m = random_mesh(rng, 5, 2, 2);
  m.influences[3].joint[0] = 9;
  EXPECT_EQ(message_of([&] { ref::skin_dlb(m, kTwoIdentities); }),
            "vertex 3, influence 0: joint 9 out of range (palette has 2 joints)");
  m = random_mesh(rng, 5, 2, 2);
  m.influences[1].count = 0;
  EXPECT_EQ(message_of([&] { ref::skin_lbs(m, kTwoIdentityMatrices); }), "vertex 1: has no influences");
  m = random_mesh(rng, 5, 2, 2);
  m.influences[1].count = 9;
  EXPECT_EQ(message_of([&] { ref::skin_lbs(m, kTwoIdentityMatrices); }), "vertex 1: 9 influences (at most 8)");
  m = random_mesh(rng, 5, 2, 2);
  m.positions[4].y = std::nan("");
  EXPECT_EQ(message_of([&] { ref::skin_qlb(m, kTwoIdentities); }), "vertex 4: position is not finite");
  m = random_mesh(rng, 5, 2, 2);
  m.influences[2].weight[0] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(message_of([&] { ref::skin_dib(m, kTwoIdentities); }), "vertex 2, influence 0: weight is not finite");
  m = random_mesh(rng, 5, 2, 2);
  m.normals.pop_back();
  EXPECT_EQ(message_of([&] { ref::skin_dlb(m, kTwoIdentities); }), "mesh has 5 positions but 4 normals");
  m = random_mesh(rng, 5, 2, 2);
  auto bad = kTwoIdentities;
  bad[1] = bad[1] * 2.0;
  EXPECT_EQ(message_of([&] { ref::skin_dlb(m, bad); }), "DLB palette entry 1 is not a unit dual quaternion");
  auto nan_mat = kTwoIdentityMatrices;
  nan_mat[0][3][0] = std::nan("");
  EXPECT_EQ(message_of([&] { ref::skin_lbs(m, nan_mat); }), "LBS palette entry 0 has a non-finite element");
  EXPECT_EQ(message_of([&] { ref::skin_two_phase(m, kTwoIdentityMatrices, std::vector<dq::dualquatd>(3, dq::identity<double>())); }),
            "two-phase palettes differ in size: 2 scale/shear matrices, 3 dual quaternions");
}

TEST(RefValidity, ZeroVerticesIsValid) {
  const ref::Mesh empty;
  EXPECT_TRUE(ref::skin_dlb(empty, kTwoIdentities).positions.empty());
  EXPECT_TRUE(ref::skin_lbs(empty, kTwoIdentityMatrices).positions.empty());
}

TEST(RefSkin, IdentityPaletteReproducesTheRestPose) {
  test::Rng rng(42);
  const auto m = random_mesh(rng, 200, 2, 8);
  for (const auto& s : {ref::skin_lbs(m, kTwoIdentityMatrices), ref::skin_dlb(m, kTwoIdentities), ref::skin_qlb(m, kTwoIdentities),
                        ref::skin_dib(m, kTwoIdentities), ref::skin_two_phase(m, kTwoIdentityMatrices, kTwoIdentities)}) {
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
      EXPECT_LT(glm::length(s.positions[v] - m.positions[v]), 1e-12);
      EXPECT_LT(glm::length(s.normals[v] - m.normals[v]), 1e-12);
      EXPECT_EQ(s.tangents[v].w, m.tangents[v].w);
    }
  }
}

// One rigid transform for all joints: every method gives exactly that transform.
TEST(RefSkin, AllMethodsAgreeOnARigidMotion) {
  test::Rng rng(43);
  const auto m = random_mesh(rng, 300, 4, 8);
  const auto q = rng.rigid();
  const std::vector<dq::dualquatd> pal = {q, -q, q, -q};  // signs must not matter with Algorithm 2
  const std::vector<glm::dmat4> mats(4, dq::to_matrix(q));
  const auto want = ref::skin_lbs(m, mats);
  for (const auto& s : {ref::skin_dlb(m, pal), ref::skin_qlb(m, pal), ref::skin_dib(m, pal)}) {
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
      EXPECT_LT(glm::length(s.positions[v] - want.positions[v]), 1e-9);
      EXPECT_LT(glm::length(s.normals[v] - want.normals[v]), 1e-9);
      EXPECT_LT(glm::length(s.tangents[v] - want.tangents[v]), 1e-9);
    }
  }
}

TEST(RefSkin, LbsNormalsUseTheInverseTranspose) {
  ref::Mesh m;
  m.positions = {glm::dvec3(1, 1, 0)};
  m.normals = {glm::normalize(glm::dvec3(1, 1, 0))};
  ref::Influences in;
  in.count = 1;
  in.weight[0] = 1.0;
  m.influences = {in};
  const std::vector<glm::dmat4> pal = {glm::scale(glm::dmat4(1.0), glm::dvec3(2.0, 1.0, 1.0))};
  const auto s = ref::skin_lbs(m, pal);
  EXPECT_LT(glm::length(s.normals[0] - glm::normalize(glm::dvec3(0.5, 1.0, 0.0))), 1e-12);
}

// Per-vertex antipodality and signs as given differ exactly when the palette has opposite signs for
// two influences of one vertex; each matches its own definition.
TEST(RefSkin, PerVertexAndPrecomputedSignsDiffer) {
  test::Rng rng(44);
  ref::Mesh m;
  m.positions = {glm::dvec3(0.3, 1.0, -0.5)};
  ref::Influences in;
  in.count = 2;
  in.joint = {0, 1};
  in.weight = {0.6, 0.4};
  m.influences = {in};
  const auto a = dq::from_rotation_translation(glm::angleAxis(0.2, glm::dvec3(0, 0, 1)), glm::dvec3(0.1, 0, 0));
  const auto b = dq::from_rotation_translation(glm::angleAxis(2.0, glm::dvec3(0, 1, 0)), glm::dvec3(0, 0.5, 0));
  const std::vector<dq::dualquatd> pal = {a, -b};
  const auto per_vertex = ref::skin_dlb(m, pal, dq::Antipodality::kPerVertex).positions[0];
  const auto as_given = ref::skin_dlb(m, pal, dq::Antipodality::kAsGiven).positions[0];
  EXPECT_GT(glm::length(per_vertex - as_given), 0.1);
  const auto want_pv = dq::normalize(dq::dualquatd(a.real * 0.6 + b.real * 0.4, a.dual * 0.6 + b.dual * 0.4));
  const auto want_ag = dq::normalize(dq::dualquatd(a.real * 0.6 - b.real * 0.4, a.dual * 0.6 - b.dual * 0.4));
  EXPECT_LT(glm::length(per_vertex - dq::transform_point(want_pv, m.positions[0])), 1e-12);
  EXPECT_LT(glm::length(as_given - dq::transform_point(want_ag, m.positions[0])), 1e-12);
}

TEST(RefSkin, NegativeWeightsAreBlendedAsGiven) {
  test::Rng rng(45);
  const auto m = random_mesh(rng, 500, 6, 8, /*negative_weights=*/true);
  std::vector<dq::dualquatd> pal;
  std::vector<glm::dmat4> mats;
  for (int j = 0; j < 6; ++j) {
    pal.push_back(rng.rigid(2.0));
    mats.push_back(dq::to_matrix(pal.back()));
  }
  const auto lbs = ref::skin_lbs(m, mats);
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {  // LBS is linear in the weights, negative ones too
    glm::dvec3 want(0.0);
    for (int k = 0; k < m.influences[v].count; ++k)
      want += m.influences[v].weight[k] * glm::dvec3(mats[m.influences[v].joint[k]] * glm::dvec4(m.positions[v], 1));
    EXPECT_LT(glm::length(lbs.positions[v] - want), 1e-12);
  }
  EXPECT_EQ(ref::count_non_finite(ref::skin_dlb(m, pal)), 0u);
  EXPECT_EQ(ref::count_non_finite(ref::skin_dib(m, pal)), 0u);
}

// Weights summing to zero and cancelling signs: every method gives finite output.
TEST(RefSkin, DegenerateBlendsGiveFiniteOutput) {
  test::Rng rng(46);
  ref::Mesh m;
  for (int v = 0; v < 3; ++v) {
    m.positions.push_back(rng.vec3(1));
    m.normals.push_back(rng.unit3());
    m.tangents.push_back(glm::dvec4(rng.unit3(), 1.0));
  }
  ref::Influences zero_sum;  // +0.5 / -0.5 on the same joint
  zero_sum.count = 2;
  zero_sum.joint = {0, 0};
  zero_sum.weight = {0.5, -0.5};
  ref::Influences cancel;  // joints 0 and 1 carry q and -q
  cancel.count = 2;
  cancel.joint = {0, 1};
  cancel.weight = {0.5, 0.5};
  ref::Influences all_zero;
  all_zero.count = 1;
  all_zero.weight = {0.0};
  m.influences = {zero_sum, cancel, all_zero};
  const auto q = rng.rigid();
  const std::vector<dq::dualquatd> pal = {q, -q};
  const std::vector<glm::dmat4> mats = {dq::to_matrix(q), dq::to_matrix(q)};
  EXPECT_EQ(ref::count_non_finite(ref::skin_lbs(m, mats)), 0u);
  EXPECT_EQ(ref::count_non_finite(ref::skin_dlb(m, pal)), 0u);
  const auto as_given = ref::skin_dlb(m, pal, dq::Antipodality::kAsGiven);
  EXPECT_EQ(ref::count_non_finite(as_given), 0u);
  // The documented fallback: the heaviest influence's transform.
  EXPECT_LT(glm::length(as_given.positions[1] - dq::transform_point(q, m.positions[1])), 1e-12);
  EXPECT_EQ(ref::count_non_finite(ref::skin_qlb(m, pal)), 0u);
  EXPECT_EQ(ref::count_non_finite(ref::skin_dib(m, pal)), 0u);
  EXPECT_EQ(ref::count_non_finite(ref::skin_two_phase(m, mats, pal, dq::Antipodality::kAsGiven)), 0u);
}
