// crowdskin render: pictures of skinned characters.
#include "asset/generate.h"

#include "support/cli.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace {
using cs::test::run;
}  // namespace

TEST(RenderCommand, WritesAPngAndReportsErrors) {
  const auto dir = cs::test::temp_dir("render");
  auto r = run("render " + cs::asset::assets_dir() + "/candy_wrapper.glb --method lbs,dlb --time 2 --size 320x160 --out " + dir + "/a.png");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir + "/a.png", std::ios::binary);
  char magic[8] = {};
  f.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  r = run("render --method dlb --color error --against dib --time 0.25 --size 200x200 --out " + dir + "/b.png");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("max distance to dib"), std::string::npos) << r.out;
  std::filesystem::remove_all(dir);
}

// Several models: a row each, framed on its own meshes (the scaled rigs' gallery picture), the panels
// labelled with the model; a missing one is named.
TEST(RenderCommand, SeveralModelsARowEach) {
  const auto dir = cs::test::temp_dir("render-rows");
  const std::string a = cs::asset::assets_dir() + "/candy_wrapper.glb", b = cs::asset::assets_dir() + "/scaled_arm.glb";
  auto r = run("render " + a + "," + b + " --method lbs,dlb --size 320x320 --out " + dir + "/rows.png");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("(4 panels)"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(dir + "/rows.png"));
  r = run("render " + a + "," + dir + "/missing.glb --out " + dir + "/x.png");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("missing.glb"), std::string::npos) << r.out;
  std::filesystem::remove_all(dir);
}

