// glTF import on the shared public models and on the project's own generated assets.
#include "anim/pose.h"
#include "skin/scale_split.h"
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include "support/files.h"
#include "support/shared_assets.h"
#include "asset/bounds.h"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

using namespace cs;

namespace {

const char* kAllShared[] = {
    "RiggedSimple/glTF-Binary/RiggedSimple.glb", "RiggedFigure/glTF-Binary/RiggedFigure.glb", "CesiumMan/glTF-Binary/CesiumMan.glb",
    "SimpleSkin/glTF/SimpleSkin.gltf", "SimpleSkin/glTF-Embedded/SimpleSkin.gltf",
    "AssetGenerator-Animation_Skin/Animation_Skin_00.gltf", "AssetGenerator-Animation_Skin/Animation_Skin_01.gltf",
    "AssetGenerator-Animation_Skin/Animation_Skin_02.gltf", "AssetGenerator-Animation_Skin/Animation_Skin_04.gltf",
    "AssetGenerator-Animation_Skin/Animation_Skin_05.gltf", "AssetGenerator-Animation_Skin/Animation_Skin_06.gltf",
    "AssetGenerator-Animation_Skin/Animation_Skin_07.gltf", "AssetGenerator-Animation_Skin/Animation_Skin_08.gltf",
    "AssetGenerator-Animation_Skin/Animation_Skin_09.gltf", "AssetGenerator-Animation_SkinType/Animation_SkinType_00.gltf",
    "AssetGenerator-Animation_SkinType/Animation_SkinType_01.gltf", "AssetGenerator-Animation_SkinType/Animation_SkinType_02.gltf",
    "AssetGenerator-Animation_SkinType/Animation_SkinType_03.gltf", "InterpolationTest/glTF-Binary/InterpolationTest.glb",
    "AssetGenerator-Animation_Node/Animation_Node_00.gltf", "AssetGenerator-Animation_Node/Animation_Node_01.gltf",
    "AssetGenerator-Animation_Node/Animation_Node_02.gltf", "AssetGenerator-Animation_Node/Animation_Node_03.gltf",
    "AssetGenerator-Animation_Node/Animation_Node_04.gltf", "AssetGenerator-Animation_Node/Animation_Node_05.gltf"};

// Skins every clip of c at a few times with the reference LBS and DLB.
void skin_everything(const asset::Character& c, const std::string& name) {
  const auto mesh = ref::to_ref_mesh(c);
  for (int clip = -1; clip < int(c.clips.size()); ++clip)
    for (double t : {0.0, 0.37, 1.0, 2.5}) {
      const auto pose = anim::evaluate(c, clip, t, asset::Wrap::kLoop);
      std::vector<dq::dualquatd> q;
      for (const auto& m : pose.skinning) q.push_back(dq::to_dualquat(skin::split_joint(m, glm::dvec3(0.0)).rigid));
      const auto lbs = ref::skin_lbs(mesh, pose.skinning);
      const auto dlb = ref::skin_dlb(mesh, q);
      ASSERT_EQ(ref::count_non_finite(lbs), 0u) << name << " clip " << clip << " t " << t;
      ASSERT_EQ(ref::count_non_finite(dlb), 0u) << name << " clip " << clip << " t " << t;
    }
}

double test_max_abs(const glm::dmat4& a, const glm::dmat4& b) {
  double m = 0;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) m = std::max(m, std::abs(a[c][r] - b[c][r]));
  return m;
}

double diagonal(const asset::Character& c) { return asset::bounds_of(c.mesh.positions).diagonal(); }

}  // namespace

TEST(Import, EverySharedModelLoadsAndSkins) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  for (const char* rel : kAllShared) {
    SCOPED_TRACE(rel);
    const auto c = asset::load_gltf(test::shared(rel));
    EXPECT_GT(c.mesh.vertex_count(), 0u);
    EXPECT_EQ(c.mesh.normals.size(), c.mesh.vertex_count());
    for (std::size_t v = 0; v < c.mesh.vertex_count(); ++v) {
      float s = 0;
      for (int k = 0; k < c.mesh.influence_count[v]; ++k) {
        s += c.mesh.weights[v][std::size_t(k)];
        if (k > 0) {
          EXPECT_GE(c.mesh.weights[v][std::size_t(k - 1)], c.mesh.weights[v][std::size_t(k)]);  // sorted
        }
        EXPECT_GT(c.mesh.weights[v][std::size_t(k)], 0.f);  // zero weights dropped
        EXPECT_LT(c.mesh.joints[v][std::size_t(k)], c.joints.size());
      }
      EXPECT_NEAR(s, 1.f, 1e-5f);
    }
    skin_everything(c, rel);
  }
}

// Facts table: vertex counts, joints, influences, clips.
TEST(Import, FactsTable) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  struct Fact { const char* file; std::size_t vertices; std::size_t joints; int influences; std::size_t clips; };
  const Fact facts[] = {{"RiggedSimple/glTF-Binary/RiggedSimple.glb", 160, 2, 2, 1},
                        {"RiggedFigure/glTF-Binary/RiggedFigure.glb", 370, 19, 4, 1},
                        {"CesiumMan/glTF-Binary/CesiumMan.glb", 3273, 19, 4, 1},
                        {"SimpleSkin/glTF/SimpleSkin.gltf", 10, 2, 2, 1},
                        {"AssetGenerator-Animation_Skin/Animation_Skin_05.gltf", 9, 2 + 1, 1, 1},  // + the rigid attachment
                        {"AssetGenerator-Animation_Skin/Animation_Skin_06.gltf", 12, 4, 1, 1},      // two skins of 2
                        {"InterpolationTest/glTF-Binary/InterpolationTest.glb", 220, 10, 1, 9}};
  for (const auto& f : facts) {
    SCOPED_TRACE(f.file);
    const auto c = asset::load_gltf(test::shared(f.file));
    EXPECT_EQ(c.mesh.vertex_count(), f.vertices);
    EXPECT_EQ(c.joints.size(), f.joints);
    EXPECT_EQ(c.max_influences(), f.influences);
    EXPECT_EQ(c.clips.size(), f.clips);
  }
  const auto six = asset::load_gltf(test::shared("AssetGenerator-Animation_Skin/Animation_Skin_06.gltf"));
  EXPECT_EQ(six.skins.size(), 2u);
  // Rigid attachment (Animation_Skin_05): the 3 vertices of mesh 1 follow joint1 with weight 1.
  const auto five = asset::load_gltf(test::shared("AssetGenerator-Animation_Skin/Animation_Skin_05.gltf"));
  EXPECT_EQ(five.parts.size(), 2u);
}

// At the bind pose (every joint at the inverse of its IBM) LBS reproduces the stored positions; at
// the rest pose every joint maps the mesh by one common matrix C (the facts table's "spread" ~ 0), so
// LBS gives C times the stored positions.
TEST(Import, BindAndRestPoseReproduceStoredPositions) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  for (const char* rel : {"RiggedSimple/glTF-Binary/RiggedSimple.glb", "RiggedFigure/glTF-Binary/RiggedFigure.glb",
                          "CesiumMan/glTF-Binary/CesiumMan.glb", "SimpleSkin/glTF/SimpleSkin.gltf"}) {
    SCOPED_TRACE(rel);
    const auto c = asset::load_gltf(test::shared(rel));
    const auto mesh = ref::to_ref_mesh(c);
    const double tol = 1e-5 * diagonal(c);
    // Bind pose: set the joints' model transforms to IBM^-1 directly.
    std::vector<glm::dmat4> model(c.nodes.size(), glm::dmat4(1.0)), bind(c.joints.size());
    for (const auto& j : c.joints) model[std::size_t(j.node)] = glm::inverse(j.inverse_bind);
    anim::skinning_matrices(c, model, bind);
    const auto at_bind = ref::skin_lbs(mesh, bind);
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_LT(glm::length(at_bind.positions[v] - mesh.positions[v]), tol);
    // Rest pose through the node hierarchy.
    const auto rest = anim::evaluate(c, -1, 0.0, asset::Wrap::kClamp);
    const glm::dmat4 common = rest.skinning[0];
    for (const auto& m : rest.skinning) EXPECT_LT(test_max_abs(m, common), 2e-6);
    const auto at_rest = ref::skin_lbs(mesh, rest.skinning);
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
      ASSERT_LT(glm::length(at_rest.positions[v] - glm::dvec3(common * glm::dvec4(mesh.positions[v], 1.0))), tol);
  }
}

// Animation_Skin_02 is Animation_Skin_00 with transforms on the skinned node and its parent, which
// must be ignored: the skinned results are the same.
TEST(Import, SkinnedMeshNodeTransformIsIgnored) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  const auto a = asset::load_gltf(test::shared("AssetGenerator-Animation_Skin/Animation_Skin_00.gltf"));
  const auto b = asset::load_gltf(test::shared("AssetGenerator-Animation_Skin/Animation_Skin_02.gltf"));
  const auto sa = ref::skin_lbs(ref::to_ref_mesh(a), anim::evaluate(a, -1, 0, asset::Wrap::kClamp).skinning);
  const auto sb = ref::skin_lbs(ref::to_ref_mesh(b), anim::evaluate(b, -1, 0, asset::Wrap::kClamp).skinning);
  ASSERT_EQ(sa.positions.size(), sb.positions.size());
  for (std::size_t v = 0; v < sa.positions.size(); ++v) EXPECT_LT(glm::length(sa.positions[v] - sb.positions[v]), 1e-6);
}

// JOINTS_0 as u8 / u16 and WEIGHTS_0 as float / normalised u8 / normalised u16 decode to the same data.
TEST(Import, EveryJointAndWeightComponentType) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  const auto ref_c = asset::load_gltf(test::shared("AssetGenerator-Animation_SkinType/Animation_SkinType_00.gltf"));
  for (int k = 1; k <= 3; ++k) {
    const auto c = asset::load_gltf(test::shared("AssetGenerator-Animation_SkinType/Animation_SkinType_0" + std::to_string(k) + ".gltf"));
    ASSERT_EQ(c.mesh.vertex_count(), ref_c.mesh.vertex_count());
    for (std::size_t v = 0; v < c.mesh.vertex_count(); ++v) {
      ASSERT_EQ(c.mesh.influence_count[v], ref_c.mesh.influence_count[v]);
      for (int i = 0; i < c.mesh.influence_count[v]; ++i) {
        EXPECT_EQ(c.mesh.joints[v][std::size_t(i)], ref_c.mesh.joints[v][std::size_t(i)]);
        EXPECT_NEAR(c.mesh.weights[v][std::size_t(i)], ref_c.mesh.weights[v][std::size_t(i)], 1.0 / 255);
      }
    }
  }
}

TEST(GeneratedAssets, CommittedFilesMatchTheGeneratorAndValidate) {
  const std::string dir = test::temp_dir("gen");
  for (const auto& g : asset::generated_assets()) {
    SCOPED_TRACE(g.file);
    const std::string fresh = dir + "/" + g.file;
    asset::save_gltf(g.make(), fresh);
    EXPECT_EQ(test::read_file(fresh), test::read_file(asset::assets_dir() + "/" + g.file)) << "run `crowdskin gen-assets` and commit assets/";
    const auto c = asset::load_gltf(fresh);
    EXPECT_TRUE(c.warnings.empty()) << c.warnings.front();
    skin_everything(c, g.file);
  }
  std::filesystem::remove_all(dir);
}

TEST(GeneratedAssets, WhatEachOneIsFor) {
  const auto walker = asset::load_gltf(asset::default_model_path());
  EXPECT_NEAR(double(walker.mesh.vertex_count()), 5000.0, 500.0);  // the paper's model size
  EXPECT_NEAR(double(walker.joints.size()), 50.0, 5.0);
  EXPECT_EQ(walker.max_influences(), 4);
  ASSERT_GE(walker.clips.size(), 1u);
  EXPECT_EQ(walker.clips[0].name, "walk");
  for (const auto& ch : walker.clips[0].channels) {  // looping: first key == last key
    const int n = ch.components();
    for (int k = 0; k < n; ++k) EXPECT_NEAR(ch.values[std::size_t(k)], ch.values[ch.values.size() - std::size_t(n - k)], 1e-6);
  }
  const auto tentacle = asset::load_gltf(asset::assets_dir() + "/tentacle8.glb");
  int lo = 99, hi = 0;
  for (auto n : tentacle.mesh.influence_count) {
    lo = std::min(lo, int(n));
    hi = std::max(hi, int(n));
  }
  EXPECT_GE(lo, 5);
  EXPECT_EQ(hi, 8);
  EXPECT_FALSE(tentacle.parts[0].fits_fast_path());
  const auto arm = asset::load_gltf(asset::assets_dir() + "/scaled_arm.glb");
  bool scaled = false;
  for (const auto& n : arm.nodes) scaled |= glm::length(n.rest.scale - glm::dvec3(1.0)) > 0.1;
  EXPECT_TRUE(scaled);
  const auto candy = asset::load_gltf(asset::assets_dir() + "/candy_wrapper.glb");
  ASSERT_EQ(candy.clips.size(), 1u);
  const auto half = anim::evaluate(candy, 0, 2.0, asset::Wrap::kClamp);
  EXPECT_NEAR(std::abs(half.locals[1].rotation.w), 0.0, 1e-6);  // twisted by 180 degrees at t = 2 s
}
