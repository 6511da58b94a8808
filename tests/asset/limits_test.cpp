// The loader's named limits (asset/gltf_import.h): each input at the limit loads (or fails for
// another reason) and one past it is a named error, in bounded time: no recursion follows the
// file's structure, and no check is quadratic in it.
#include "asset/gltf_import.h"

#include "support/shared_assets.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <string>

namespace {

// One triangle at the origin (3 float positions), as a data URI.
const char* const kTriangle = "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";
// Its influences for mesh 1: joint 0 (uint16 VEC4) with weight 1 (float VEC4).
const char* const kWeights =
    "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAAAA";

// A glTF document: `nodes` (JSON array items), the scene's root nodes, skins, and one triangle as
// mesh 0 and, with influences, as mesh 1.
std::string document(const std::string& nodes, const std::string& scene_nodes, const std::string& skins = "", const std::string& extras = "0") {
  return R"({"asset": {"version": "2.0", "extras": )" + extras + R"(},
    "buffers": [{"byteLength": 36, "uri": ")" + kTriangle + R"("}, {"byteLength": 72, "uri": ")" + kWeights + R"("}],
    "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 1, "byteLength": 24}, {"buffer": 1, "byteOffset": 24, "byteLength": 48}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
                  {"bufferView": 1, "componentType": 5123, "count": 3, "type": "VEC4"},
                  {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}, {"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}}]}],
    "nodes": [)" + nodes + R"(],)" + (skins.empty() ? "" : R"("skins": [)" + skins + "],") + R"(
    "scenes": [{"nodes": [)" + scene_nodes + R"(]}], "scene": 0})";
}

// A chain of `n` nodes, each the child of the one before; the last holds the mesh.
std::string chain(std::size_t n) {
  std::string nodes;
  for (std::size_t i = 0; i < n; ++i) {
    if (i) nodes += ",";
    nodes += i + 1 < n ? R"({"children": [)" + std::to_string(i + 1) + "]}" : R"({"mesh": 0})";
  }
  return nodes;
}

// Loads `bytes` as a file named `name` + `ext`: the loader's error, or "(loaded)".
std::string load_error(const std::string& bytes, const std::string& name, const std::string& ext = ".gltf") {
  const std::string path = cs::test::temp_dir("limits") + "/" + name + ext;
  std::ofstream(path, std::ios::binary) << bytes;
  try {
    cs::asset::load_gltf(path);
  } catch (const cs::asset::LoadError& e) {
    return e.what();
  }
  return "(loaded)";
}

}  // namespace

TEST(Limits, HierarchyDepthAtTheLimitLoadsAndOnePastIsAnError) {
  const auto at = cs::asset::kMaxHierarchyDepth;
  EXPECT_EQ(load_error(document(chain(at), "0"), "deep-at"), "(loaded)");
  const std::string past = load_error(document(chain(at + 1), "0"), "deep-past");
  EXPECT_NE(past.find("node 1024: is 1025 levels deep in the node hierarchy, more than the limit of 1024"), std::string::npos) << past;
  // The file of the report: 20,000 deep (it overflowed the stack of a recursive walk).
  const std::string deep = load_error(document(chain(20000), "0"), "deep-20000");
  EXPECT_NE(deep.find("levels deep in the node hierarchy"), std::string::npos) << deep;
}

TEST(Limits, LongChainsOutsideTheSceneAndCyclesAreFoundInOnePass) {
  // kMaxNodes (262,144) nodes, in chains of 1000 that no scene references (the report: 300,000 ran
  // 139 s, then crashed), and a node of the scene holding the mesh: loads. One node more is the
  // node limit's error.
  auto chains = [](std::size_t total) {
    std::string nodes = R"({"mesh": 0})";
    for (std::size_t i = 1; i + 1 < total; ++i) nodes += i % 1000 ? R"(,{"children": [)" + std::to_string(i + 1) + "]}" : ",{}";
    return nodes + ",{}";
  };
  EXPECT_EQ(load_error(document(chains(cs::asset::kMaxNodes), "0"), "unreferenced"), "(loaded)");
  const std::string past = load_error(document(chains(cs::asset::kMaxNodes + 1), "0"), "too-many-nodes");
  EXPECT_NE(past.find("nodes: the document has 262145 nodes, more than the limit of 262144"), std::string::npos) << past;
  // A cycle of 100,000 nodes.
  std::string cycle;
  for (std::size_t i = 0; i < 100000; ++i) cycle += (i ? "," : "") + std::string(R"({"children": [)") + std::to_string((i + 1) % 100000 + 1) + "]}";
  const std::string e = load_error(document(R"({"mesh": 0},)" + cycle, "0"), "cycle");
  EXPECT_NE(e.find("is part of a cycle in the node hierarchy [NODE_LOOP]"), std::string::npos) << e;
}

TEST(Limits, JsonNestingAtTheLimitLoadsAndOnePastIsAnError) {
  const int at = cs::asset::kMaxJsonDepth;
  auto nested = [](int levels) { return std::string(std::size_t(levels), '[') + std::string(std::size_t(levels), ']'); };
  // The document's own objects take 2 levels (the root and "asset") above the extras.
  EXPECT_EQ(load_error(document(R"({"mesh": 0})", "0", "", nested(at - 2)), "json-at"), "(loaded)");
  const std::string past = load_error(document(R"({"mesh": 0})", "0", "", nested(at - 1)), "json-past");
  EXPECT_NE(past.find("the JSON nests arrays and objects more than 64 deep"), std::string::npos) << past;
  // The file of the report: 20,000 arrays in extras, 40 KB (it overflowed tinygltf's recursion).
  const std::string deep = load_error(document(R"({"mesh": 0})", "0", "", nested(20000)), "json-20000");
  EXPECT_NE(deep.find("more than 64 deep"), std::string::npos) << deep;
  // Brackets inside strings are text, not nesting.
  EXPECT_EQ(load_error(document(R"({"mesh": 0, "name": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[\"["})", "0"), "json-string"),
            "(loaded)");
}

TEST(Limits, MoreThan65535PaletteJointsIsAnErrorNotAWrap) {
  // Two skins of 40,000 joints each (the report: ids wrapped at 65536, a vertex did not move, exit 0).
  auto skinned = [](std::size_t first, std::size_t second) {
    std::string nodes = R"({"mesh": 1, "skin": 0},{"mesh": 1, "skin": 1})", scene = "0,1", skins;
    std::size_t node = 2;
    for (int s = 0; s < 2; ++s) {
      skins += s ? "," : "";
      skins += R"({"joints": [)";
      for (std::size_t k = 0; k < (s ? second : first); ++k, ++node) {
        nodes += ",{}";
        scene += "," + std::to_string(node);
        skins += (k ? "," : "") + std::to_string(node);
      }
      skins += "]}";
    }
    return document(nodes, scene, skins);
  };
  const std::string past = load_error(skinned(40000, 40000), "joints-past");
  EXPECT_NE(past.find("needs palette joint 65536: the model's skins and rigid attachments together may have at most 65535 (joint ids are 16-bit)"),
            std::string::npos)
      << past;
  // At the limit (65,535 in all) it loads.
  EXPECT_EQ(load_error(skinned(32767, 32768), "joints-at"), "(loaded)");
}

// A character's vertices, all parts together, at most kMaxVertices (2^24): checked on the count an
// accessor declares, before its data is read. At the limit the file fails for another reason (its
// buffer holds 3 vertices); one past it is the vertex limit's error.
TEST(Limits, VerticesAtTheLimitAndOnePastIsAnError) {
  auto declaring = [](std::size_t count) {
    std::string d = document(R"({"mesh": 0})", "0");
    const std::string from = R"("count": 3, "type": "VEC3")";
    d.replace(d.find(from), from.size(), R"("count": )" + std::to_string(count) + R"(, "type": "VEC3")");
    return d;
  };
  const std::string at = load_error(declaring(cs::asset::kMaxVertices), "vertices-at");
  EXPECT_EQ(at.find("more than the limit"), std::string::npos) << at;
  EXPECT_NE(at.find("mesh 0 primitive 0 POSITION"), std::string::npos) << at;
  const std::string past = load_error(declaring(cs::asset::kMaxVertices + 1), "vertices-past");
  EXPECT_NE(past.find("mesh 0 primitive 0 POSITION (accessor 0): has 16777217 vertices, which brings the model to 16777217, more than the limit of 16777216"),
            std::string::npos)
      << past;
}

// An accessor without a bufferView is zeros that nothing in the file bounds: its values (elements x
// components) are capped at kMaxZeroValues, so a file of a few hundred bytes cannot ask for gigabytes.
TEST(Limits, AnAccessorWithoutDataAtTheLimitAndOnePastIsAnError) {
  auto zeros = [](std::size_t count) {
    std::string d = document(R"({"mesh": 0})", "0");
    const std::string from = R"({"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3")";
    d.replace(d.find(from), from.size(), R"({"componentType": 5126, "count": )" + std::to_string(count) + R"(, "type": "VEC3")");
    return d;
  };
  const std::size_t most = cs::asset::kMaxZeroValues / 3;
  // At the limit the accessor is read; POSITION without data is then refused for what it is.
  const std::string at = load_error(zeros(most), "zeros-at");
  EXPECT_EQ(at.find("more than the limit"), std::string::npos) << at;
  EXPECT_NE(at.find("POSITION (accessor 0): has no data (no bufferView and no sparse values)"), std::string::npos) << at;
  const std::string past = load_error(zeros(most + 1), "zeros-past");
  EXPECT_NE(past.find("has no bufferView and 5592406 elements of 3 components, more than the limit of 16777216 values"), std::string::npos) << past;
}

// A .glb's JSON chunk: one that ends where the file ends loads; one byte longer than the file is an
// error before anything is allocated for it (a fuzzed 437-byte file claimed 3 GB).
TEST(Limits, AGlbJsonChunkThatEndsAtTheFileLoadsAndOnePastIsAnError) {
  std::string json = document(R"({"mesh": 0})", "0");
  json.append((4 - json.size() % 4) % 4, ' ');
  auto glb = [&](std::uint32_t chunk_length) {
    const std::uint32_t header[5] = {0x46546C67u /* glTF */, 2u, std::uint32_t(20 + json.size()), chunk_length, 0x4E4F534Au /* JSON */};
    std::string bytes(reinterpret_cast<const char*>(header), sizeof header);
    return bytes + json;
  };
  EXPECT_EQ(load_error(glb(std::uint32_t(json.size())), "chunk-at", ".glb"), "(loaded)");
  const std::string past = load_error(glb(std::uint32_t(json.size() + 1)), "chunk-past", ".glb");
  EXPECT_NE(past.find("chunk-past.glb: not a valid glTF 2.0 file (.glb): its JSON chunk claims " + std::to_string(json.size() + 1) +
                      " bytes, but the file has " + std::to_string(json.size()) + " after the chunk header"),
            std::string::npos)
      << past;
}
