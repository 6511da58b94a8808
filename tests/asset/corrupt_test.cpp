// Small broken files written by the test, each giving its own specific error (or repair warning),
// never a crash. They start from a generated character saved as .gltf + .bin and are edited through
// the JSON and the binary buffer.
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"

#include "support/files.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>

using namespace cs;
using nlohmann::json;

namespace {

std::string read(const std::string& p) { return test::read_file(p); }
void write(const std::string& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

class Corrupt : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::temp_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    asset::save_gltf(asset::make_candy_wrapper_character(), dir_ + "/base.gltf", asset::Format::kGltfSeparate);
    doc_ = json::parse(read(dir_ + "/base.gltf"));
    bin_ = read(dir_ + "/base.bin");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // The byte offset in base.bin of element `i`, component `c` of accessor `a` (float data).
  std::size_t offset(int a, std::size_t i, std::size_t c = 0) const {
    const auto& acc = doc_["accessors"][std::size_t(a)];
    const auto& bv = doc_["bufferViews"][acc["bufferView"].get<std::size_t>()];
    const std::size_t comps = acc["type"] == "SCALAR" ? 1 : acc["type"] == "VEC3" ? 3 : acc["type"] == "VEC4" ? 4 : 16;
    return bv.value("byteOffset", std::size_t(0)) + acc.value("byteOffset", std::size_t(0)) + (i * comps + c) * 4;
  }
  void poke(int accessor, std::size_t i, std::size_t c, float v) { std::memcpy(&bin_[offset(accessor, i, c)], &v, 4); }
  float peek(int accessor, std::size_t i, std::size_t c) const {
    float v;
    std::memcpy(&v, &bin_[offset(accessor, i, c)], 4);
    return v;
  }
  int attribute(const char* name) const { return doc_["meshes"][0]["primitives"][0]["attributes"][name].get<int>(); }

  std::string save() {
    const std::string p = dir_ + "/broken.gltf";
    doc_["buffers"][0]["uri"] = "broken.bin";
    write(p, doc_.dump());
    write(dir_ + "/broken.bin", bin_);
    return p;
  }
  // Loads and returns the error message ("" when it loads).
  std::string error(const std::string& path) {
    try {
      last_ = asset::load_gltf(path);
    } catch (const asset::LoadError& e) {
      return e.what();
    }
    return "";
  }
  std::string warnings() const {
    std::string all;
    for (const auto& w : last_.warnings) all += w + "\n";
    return all;
  }

  std::string dir_;
  json doc_;
  std::string bin_;
  asset::Character last_;
};

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << "message: " << (text)

TEST_F(Corrupt, BaseFileLoadsCleanly) {
  EXPECT_EQ(error(save()), "");
  EXPECT_TRUE(last_.warnings.empty()) << warnings();
}

TEST_F(Corrupt, MissingFile) {
  const auto e = error(dir_ + "/nope.glb");
  EXPECT_HAS(e, "nope.glb: no such file");
}

TEST_F(Corrupt, TruncatedGlb) {
  const std::string glb = read(asset::assets_dir() + "/candy_wrapper.glb");
  for (std::size_t keep : {std::size_t(0), std::size_t(10), std::size_t(30), glb.size() / 2, glb.size() - 1}) {
    write(dir_ + "/cut.glb", glb.substr(0, keep));
    const auto e = error(dir_ + "/cut.glb");
    EXPECT_HAS(e, "cut.glb: ");
    EXPECT_FALSE(e.empty()) << "kept " << keep << " bytes";
  }
}

TEST_F(Corrupt, NotJson) {
  write(dir_ + "/junk.gltf", "{ this is not json");
  EXPECT_HAS(error(dir_ + "/junk.gltf"), "not a valid glTF 2.0 file");
}

TEST_F(Corrupt, AccessorOffsetPastItsBufferView) {
  doc_["accessors"][std::size_t(attribute("POSITION"))]["byteOffset"] = 1 << 20;
  const auto e = error(save());
  EXPECT_HAS(e, "broken.gltf: ");
  EXPECT_HAS(e, "POSITION");
}

TEST_F(Corrupt, BufferViewPastTheBuffer) {
  doc_["bufferViews"][0]["byteLength"] = 1 << 24;
  const auto e = error(save());
  EXPECT_HAS(e, "broken.gltf: ");
  EXPECT_FALSE(e.empty());
}

TEST_F(Corrupt, JointIndexOutOfRange) {
  doc_["skins"][0]["joints"] = json::array({doc_["skins"][0]["joints"][0]});
  const auto e = error(save());
  EXPECT_HAS(e, "JOINTS_0");
  EXPECT_HAS(e, "joint index 1 out of range, skin 0 has 1 joints [ACCESSOR_JOINTS_INDEX_OOB]");
}

TEST_F(Corrupt, NanInverseBindMatrix) {
  poke(doc_["skins"][0]["inverseBindMatrices"].get<int>(), 1, 5, std::nanf(""));
  const auto e = error(save());
  EXPECT_HAS(e, "skin 0 inverseBindMatrices");
  EXPECT_HAS(e, "element 1 is NaN [ACCESSOR_INVALID_FLOAT]");
}

TEST_F(Corrupt, NanPosition) {
  poke(attribute("POSITION"), 7, 1, std::numeric_limits<float>::infinity());
  EXPECT_HAS(error(save()), "POSITION (accessor " + std::to_string(attribute("POSITION")) + "): element 7 is infinite");
}

TEST_F(Corrupt, CyclicNodes) {
  doc_["nodes"][1]["children"] = json::array({0});
  EXPECT_HAS(error(save()), "NODE_LOOP");
}

TEST_F(Corrupt, NodeWithTwoParents) {
  doc_["nodes"].push_back({{"name", "extra"}, {"children", json::array({1})}});
  doc_["scenes"][0]["nodes"].push_back(doc_["nodes"].size() - 1);
  EXPECT_HAS(error(save()), "node 1: has two parents");
}

TEST_F(Corrupt, DecreasingSamplerTimes) {
  const int input = doc_["animations"][0]["samplers"][0]["input"].get<int>();
  poke(input, 3, 0, peek(input, 1, 0));
  const auto e = error(save());
  EXPECT_HAS(e, "animation 0 sampler 0 input");
  EXPECT_HAS(e, "times not strictly increasing at key 3");
  EXPECT_HAS(e, "[ACCESSOR_ANIMATION_INPUT_NON_INCREASING]");
}

TEST_F(Corrupt, NegativeSamplerTime) {
  poke(doc_["animations"][0]["samplers"][0]["input"].get<int>(), 0, 0, -1.f);
  EXPECT_HAS(error(save()), "ACCESSOR_ANIMATION_INPUT_NEGATIVE");
}

TEST_F(Corrupt, SamplerOutputCountMismatch) {
  const int output = doc_["animations"][0]["samplers"][0]["output"].get<int>();
  doc_["accessors"][std::size_t(output)]["count"] = doc_["accessors"][std::size_t(output)]["count"].get<int>() - 1;
  EXPECT_HAS(error(save()), "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT");
}

TEST_F(Corrupt, NegativeWeight) {
  poke(attribute("WEIGHTS_0"), 2, 0, -0.25f);
  EXPECT_HAS(error(save()), "vertex 2 slot 0: negative weight");
}

TEST_F(Corrupt, RequiredExtensionThatChangesGeometry) {
  doc_["extensionsUsed"] = json::array({"KHR_draco_mesh_compression"});
  doc_["extensionsRequired"] = json::array({"KHR_draco_mesh_compression"});
  EXPECT_HAS(error(save()), "extension KHR_draco_mesh_compression is not supported");
}

TEST_F(Corrupt, WrongJointComponentType) {
  doc_["accessors"][std::size_t(attribute("JOINTS_0"))]["componentType"] = 5126;  // float joints
  EXPECT_HAS(error(save()), "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
}

// Soft problems: repaired, with a warning that says how many and where.
TEST_F(Corrupt, WeightsNotSummingToOneAreRenormalised) {
  const int w = attribute("WEIGHTS_0");
  for (std::size_t v : {std::size_t(3), std::size_t(4)}) poke(w, v, 0, peek(w, v, 0) * 0.5f + 0.1f);
  ASSERT_EQ(error(save()), "");
  EXPECT_HAS(warnings(), "weights do not sum to 1");
  EXPECT_HAS(warnings(), "on 2 vertices (first: 3, 4); renormalised");
  float s = 0;
  for (int k = 0; k < last_.mesh.influence_count[3]; ++k) s += last_.mesh.weights[3][std::size_t(k)];
  EXPECT_NEAR(s, 1.f, 1e-6f);
}

TEST_F(Corrupt, NonUnitRotationKeysAreNormalised) {
  const int output = doc_["animations"][0]["samplers"][0]["output"].get<int>();
  for (std::size_t c = 0; c < 4; ++c) poke(output, 2, c, peek(output, 2, c) * 1.2f);
  ASSERT_EQ(error(save()), "");
  EXPECT_HAS(warnings(), "1 rotation keys not of unit length; normalised");
}

TEST_F(Corrupt, MorphTargetsAreReported) {
  doc_["meshes"][0]["primitives"][0]["targets"] = json::array({{{"POSITION", attribute("NORMAL")}}});
  ASSERT_EQ(error(save()), "");
  EXPECT_HAS(warnings(), "1 morph targets are not supported");
}

// A small mutation fuzz: random integers in the JSON's accessors / bufferViews / nodes and random
// bytes in the buffer. Every load either succeeds or throws LoadError: no crash, no hang, and (under
// the sanitizers) no memory error.
TEST_F(Corrupt, RandomMutationsNeverCrash) {
  std::mt19937 rng(1234);
  const json base = doc_;
  const std::string base_bin = bin_;
  int loaded = 0, rejected = 0;
  for (int it = 0; it < 300; ++it) {
    doc_ = base;
    bin_ = base_bin;
    const char* arrays[] = {"accessors", "bufferViews", "nodes", "skins", "animations"};
    const char* fields[] = {"count", "byteOffset", "byteLength", "bufferView", "componentType", "inverseBindMatrices", "mesh", "skin"};
    for (int m = 0; m < 2; ++m) {
      auto& arr = doc_[arrays[rng() % 5]];
      if (arr.empty()) continue;
      auto& el = arr[rng() % arr.size()];
      const int values[] = {-1, 0, 1, 3, 7, 1000, 5120, 5126, 1 << 30};
      el[fields[rng() % 8]] = values[rng() % 9];
    }
    for (int b = 0; b < 4; ++b) bin_[rng() % bin_.size()] = char(rng());
    const auto e = error(save());
    (e.empty() ? loaded : rejected)++;
  }
  EXPECT_GT(rejected, 50);
  std::printf("mutation fuzz: %d loaded, %d rejected with an error\n", loaded, rejected);
}

}  // namespace
