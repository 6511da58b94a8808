// crowdskin bake for DCC tools, engines and farms: glb that keeps the source's look, vertex animation
// textures decoded against the raw bake, USD re-opened with Pixar's library, placement files, shards
// from a scheduler's environment, concurrent shards merged, progress in a log.
#include "app/bake.h"
#include "app/options.h"
#include "app/placement.h"
#include "app/vat.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/look.h"
#include "asset/generate.h"

#include "support/bake.h"
#include "support/cli.h"
#include "support/files.h"
#include "support/opencl.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sys/wait.h>
#include <unistd.h>

namespace {

using cs::test::run;
using nlohmann::json;
namespace fs = std::filesystem;

std::string read(const std::string& p) { return cs::test::read_file(p); }
json manifest(const std::string& dir, const std::string& name = "manifest.json") { return json::parse(read(dir + "/" + name)); }
const float* floats(const std::string& bytes) { return reinterpret_cast<const float*>(bytes.data()); }
std::string walker() { return cs::asset::default_model_path(); }
std::string cesium() { return cs::test::shared("CesiumMan/glTF-Binary/CesiumMan.glb"); }

void write_text(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// A glTF accessor's floats (tightly packed float accessors, as crowdskin writes them).
std::vector<float> accessor_floats(const tinygltf::Model& m, int a) {
  const auto& acc = m.accessors[std::size_t(a)];
  const auto& bv = m.bufferViews[std::size_t(acc.bufferView)];
  const int n = tinygltf::GetNumComponentsInType(std::uint32_t(acc.type));
  const float* p = reinterpret_cast<const float*>(m.buffers[std::size_t(bv.buffer)].data.data() + bv.byteOffset + acc.byteOffset);
  return std::vector<float>(p, p + acc.count * std::size_t(n));
}

tinygltf::Model load_glb(const std::string& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
  return m;
}

}  // namespace

// glb frames carry the source's UVs, materials, textures and images; every instance shares each
// part's index and UV accessors; positions equal the raw bake's.
TEST(BakeFormats, GlbKeepsTheSourcesUvsMaterialsAndImages) {
  CROWDSKIN_REQUIRE_OPENCL();
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  const auto glb = cs::test::temp_dir("fmt-glb"), raw = cs::test::temp_dir("fmt-glb-raw");
  const std::string args = " --instances 3 --frames 0:2 --fps 10 -q";
  ASSERT_EQ(run("bake " + cesium() + " --out " + glb + args + " --format glb").code, 0);
  ASSERT_EQ(run("bake " + cesium() + " --out " + raw + args).code, 0);
  const auto src = cs::asset::load_gltf(cesium());
  const auto src_look = cs::asset::load_look(cesium());
  ASSERT_FALSE(src.mesh.uvs.empty());
  ASSERT_EQ(src_look.images.size(), 1u);
  const auto m = load_glb(glb + "/frame_000001.glb");
  EXPECT_EQ(m.materials.size(), src_look.source->materials.size());
  EXPECT_EQ(m.textures.size(), src_look.source->textures.size());
  EXPECT_EQ(m.samplers.size(), src_look.source->samplers.size());
  const auto look = cs::asset::load_look(glb + "/frame_000001.glb");
  ASSERT_EQ(look.images.size(), 1u);
  EXPECT_EQ(look.images[0].bytes, src_look.images[0].bytes);  // the same encoded image, not re-encoded
  EXPECT_EQ(look.images[0].mime_type, src_look.images[0].mime_type);
  EXPECT_EQ(look.materials[0].base_color_image, 0);
  ASSERT_EQ(m.meshes.size(), 3u);
  const auto& p0 = m.meshes[0].primitives.at(0);
  const std::string frame = read(raw + "/frame_000001.bin");
  const std::size_t V = src.mesh.vertex_count(), S = 6;
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& p = m.meshes[i].primitives.at(0);
    EXPECT_EQ(p.indices, p0.indices);
    EXPECT_EQ(p.attributes.at("TEXCOORD_0"), p0.attributes.at("TEXCOORD_0"));
    EXPECT_EQ(p.material, src.parts[0].material);
    const auto pos = accessor_floats(m, p.attributes.at("POSITION"));
    ASSERT_EQ(pos.size(), V * 3);
    for (std::size_t v = 0; v < V; ++v)
      for (int c = 0; c < 3; ++c) ASSERT_EQ(pos[v * 3 + std::size_t(c)], floats(frame)[(i * V + v) * S + std::size_t(c)]) << "instance " << i << " vertex " << v;
  }
  const auto uv = accessor_floats(m, p0.attributes.at("TEXCOORD_0"));
  for (std::size_t v = 0; v < V; ++v) {
    ASSERT_EQ(uv[v * 2], src.mesh.uvs[v].x);
    ASSERT_EQ(uv[v * 2 + 1], src.mesh.uvs[v].y);
  }
  // The textures and the topology beside a raw bake, as the manifest names them.
  const auto mr = manifest(raw);
  EXPECT_EQ(mr["materials"][0]["base_color_texture"], "textures/image_0.jpg");
  EXPECT_EQ(read(raw + "/textures/image_0.jpg").size(), src_look.images[0].bytes.size());
  const std::string topo = read(raw + "/topology.bin");
  ASSERT_EQ(topo.size(), mr["topology"]["bytes"].get<std::size_t>());
  EXPECT_EQ(std::memcmp(topo.data(), src.indices.data(), src.indices.size() * 4), 0);
  cs::test::check_manifests_and_remove(glb);
  cs::test::check_manifests_and_remove(raw);
}

// VAT pages decode to the raw bake: EXR float32 exactly, EXR half within half precision, 16-bit PNG
// within half a step of its range. Rows wrap (--vat-max-width) and frames span pages (--vat-max-rows).
TEST(BakeFormats, VatTexturesDecodeToTheRawBake) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-vat"), half = cs::test::temp_dir("fmt-vat-half"), raw = cs::test::temp_dir("fmt-vat-raw");
  const std::string args = " --instances 3 --frames 0:5 --seed 4 -q", vat = " --format vat --vat-max-width 2000 --vat-max-rows 20";
  ASSERT_EQ(run("bake " + walker() + " --out " + raw + args).code, 0);
  auto r = run("bake " + walker() + " --out " + dir + args + vat);
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_EQ(run("bake " + walker() + " --out " + half + args + vat + " --vat-half").code, 0);
  const auto m = manifest(dir), mraw = manifest(raw);
  const std::uint32_t V = 5108, S = 10, W = 2000, rpi = 3;
  EXPECT_EQ(m["format"], "crowdskin-bake-vat");
  EXPECT_EQ(m["vat"]["width"], W);
  EXPECT_EQ(m["vat"]["rows_per_instance"], rpi);
  EXPECT_EQ(m["vat"]["padding"], rpi * W - V);
  EXPECT_EQ(m["vat"]["rows_per_frame"], 3 * rpi);
  EXPECT_EQ(m["vat"]["frames_per_page"], 2u);  // 20 rows hold two frames of 9
  ASSERT_EQ(m["pages"].size(), 3u);
  ASSERT_EQ(m["frames"].size(), 5u);
  double worst_half = 0, worst_png = 0, worst_png_n = 0;
  for (const auto& fr : m["frames"]) {
    const auto f = fr["index"].get<std::int64_t>();
    const std::string bytes = read(raw + "/" + mraw["frames"][std::size_t(f)]["file"].get<std::string>());
    const float* want = floats(bytes);
    char stem[64];
    std::snprintf(stem, sizeof stem, "%06lld", static_cast<long long>(fr["page"].get<std::int64_t>()));
    std::uint32_t w = 0, h = 0;
    const auto pos = cs::app::read_exr_rgb(dir + "/vat_position_" + stem + ".exr", &w, &h);
    const auto nrm = cs::app::read_exr_rgb(dir + "/vat_normal_" + stem + ".exr", &w, &h);
    const auto hpos = cs::app::read_exr_rgb(half + "/vat_position_" + stem + ".exr", &w, &h);
    const auto qpos = cs::app::read_png16_rgb(dir + "/vat_position_" + stem + ".png", &w, &h);
    const auto qnrm = cs::app::read_png16_rgb(dir + "/vat_normal_" + stem + ".png", &w, &h);
    ASSERT_EQ(w, W);
    json page;
    for (const auto& p : m["pages"])
      if (p["index"] == fr["page"]) page = p;
    ASSERT_EQ(h, page["rows"].get<std::uint32_t>());
    const auto lo = page["bounds"]["min"], hi = page["bounds"]["max"];
    const std::uint32_t row0 = fr["row"].get<std::uint32_t>();
    for (std::uint32_t i = 0; i < 3; ++i)
      for (std::uint32_t t = 0; t < rpi * W; ++t) {
        const std::uint32_t v = std::min(t, V - 1);  // padding texels repeat the last vertex
        const std::size_t texel = (std::size_t(row0) + i * rpi + t / W) * W + t % W;
        for (int c = 0; c < 3; ++c) {
          const float x = want[(std::size_t(i) * V + v) * S + std::size_t(c)], n = want[(std::size_t(i) * V + v) * S + 3 + std::size_t(c)];
          ASSERT_EQ(pos[texel * 3 + std::size_t(c)], x) << "frame " << f << " instance " << i << " vertex " << v;
          ASSERT_EQ(nrm[texel * 3 + std::size_t(c)], n);
          worst_half = std::max(worst_half, std::abs(double(hpos[texel * 3 + std::size_t(c)]) - x) / std::max(std::abs(double(x)), 6.1e-5));
          const float l = lo[std::size_t(c)].get<float>(), u = hi[std::size_t(c)].get<float>();
          worst_png = std::max(worst_png, std::abs(double(cs::app::from_unorm16(qpos[texel * 3 + std::size_t(c)], l, u)) - x) / (double(u) - l));
          worst_png_n = std::max(worst_png_n, std::abs(double(cs::app::from_unorm16(qnrm[texel * 3 + std::size_t(c)], -1, 1)) - n) / 2.0);
        }
      }
  }
  std::printf("VAT precision: EXR float32 exact; EXR half %.3g relative (2^-11 = %.3g); PNG16 positions %.3g, normals %.3g of their range (half a step = %.3g)\n",
              worst_half, std::ldexp(1.0, -11), worst_png, worst_png_n, 0.5 / 65535);
  EXPECT_LE(worst_half, std::ldexp(1.0, -11));
  EXPECT_LE(worst_png, 0.5 / 65535 + 1e-7);
  EXPECT_LE(worst_png_n, 0.5 / 65535 + 1e-7);
  // The rest mesh addresses the columns: TEXCOORD_1 = (column centre, row within the instance).
  const auto mesh = load_glb(dir + "/vat_mesh.glb");
  const auto uv1 = accessor_floats(mesh, mesh.meshes.at(0).primitives.at(0).attributes.at("TEXCOORD_1"));
  ASSERT_EQ(uv1.size(), std::size_t(V) * 2);
  for (std::uint32_t v : {0u, 1999u, 2000u, 5107u}) {
    EXPECT_FLOAT_EQ(uv1[v * 2], (float(v % W) + 0.5f) / float(W));
    EXPECT_EQ(uv1[v * 2 + 1], float(v / W));
  }
  // A page lost after the bake is baked again on a rerun; the others are kept.
  const std::string lost = dir + "/" + m["pages"][1]["files"][0]["file"].get<std::string>();
  const std::string before = read(lost);
  fs::remove(lost);
  r = run("bake " + walker() + " --out " + dir + args + vat);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("baked 2 frames (3 already complete)"), std::string::npos) << r.out;
  EXPECT_EQ(read(lost), before);
  cs::test::check_manifests_and_remove(dir);
  cs::test::check_manifests_and_remove(half);
  cs::test::check_manifests_and_remove(raw);
}

TEST(BakeFormats, VatRefusesAFrameTallerThanATexture) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-vat-tall");
  const auto r = run("bake " + walker() + " --out " + dir + " --instances 30 --frames 0:1 --format vat --vat-max-width 1000 --vat-max-rows 100 -q");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("needs 180 texture rows, more than --vat-max-rows 100"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

// USD: the stage re-opened with Pixar's library equals a raw bake of the same crowd, sample for
// sample (tests/usd/check_usd.py); sharded USD bakes merge into one stage over both shards' layers.
TEST(BakeFormats, UsdStageReopensEqualToTheRawBake) {
  CROWDSKIN_REQUIRE_OPENCL();
  if (std::system("python3 -c 'import pxr.Usd, numpy' 2>/dev/null") != 0)
    GTEST_SKIP() << "SKIPPED: python3 has no usd-core (python3 -m pip install usd-core numpy); scripts/setup.sh installs it";
  // The bundled character (tangents, no UVs or materials) and, where the shared models are,
  // CesiumMan (UVs, a textured material).
  std::vector<std::string> models = {walker()};
  if (cs::test::have_shared_gltf()) models.push_back(cesium());
  else std::printf("SKIPPED part: the textured CesiumMan (shared glTF models not found at %s)\n", cs::test::shared_gltf_dir().c_str());
  for (const auto& model : models) {
    SCOPED_TRACE(model);
    const auto usd = cs::test::temp_dir("fmt-usd"), raw = cs::test::temp_dir("fmt-usd-raw"), shards = cs::test::temp_dir("fmt-usd-shards");
    const std::string args = " --instances 3 --frames 0:6 --fps 12 -q";
    ASSERT_EQ(run("bake " + model + " --out " + raw + args).code, 0);
    auto r = run("bake " + model + " --out " + usd + args + " --format usd");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_EQ(manifest(usd)["format"], "crowdskin-bake-usd");
    r = run(usd + " " + raw, "", "python3 " CROWDSKIN_SOURCE_DIR "/tests/usd/check_usd.py");
    EXPECT_EQ(r.code, 0) << r.out;
    std::printf("%s", r.out.c_str());
    ASSERT_EQ(run("bake " + model + " --out " + shards + args + " --format usd --shard 0/2").code, 0);
    ASSERT_EQ(run("bake " + model + " --out " + shards + args + " --format usd --shard 1/2").code, 0);
    EXPECT_FALSE(fs::exists(shards + "/crowd.usda"));  // no root until the shards are merged
    r = run("bake --merge " + shards);
    ASSERT_EQ(r.code, 0) << r.out;
    r = run(shards + " " + raw, "", "python3 " CROWDSKIN_SOURCE_DIR "/tests/usd/check_usd.py");
    EXPECT_EQ(r.code, 0) << r.out;
    std::size_t layers = 0;
    for (const auto& e : fs::directory_iterator(shards + "/usd")) layers += e.path().extension() == ".usdc";
    EXPECT_EQ(layers, 2u);  // one per shard
    cs::test::check_manifests_and_remove(usd);
    cs::test::check_manifests_and_remove(raw);
    cs::test::check_manifests_and_remove(shards);
  }
}

// --placement: each row's transform, clip, time offset and speed, against one-instance bakes of the
// same clip at the same times, transformed by the row's root.
TEST(BakeFormats, PlacementRowsPlaceTimeAndPickTheClipOfEachInstance) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-place"), walk = cs::test::temp_dir("fmt-place-walk"), idle = cs::test::temp_dir("fmt-place-idle");
  const std::string csv = dir + "/../crowdskin-test-place-" + std::to_string(getpid()) + ".csv";
  write_text(csv,
             "x,y,z,heading,scale,clip,time_offset,speed\n"
             "0,0,0,0,1,,,\n"
             "# a comment line\n"
             "4,0,-2,90,1.5,walk,0,1\n"
             "-3,0,1,,,idle,0.5,2\n");
  auto r = run("bake " + walker() + " --out " + dir + " --placement " + csv + " --frames 0:4 --method lbs -q");
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_EQ(run("bake " + walker() + " --out " + walk + " --frames 0:4 --method lbs -q").code, 0);
  ASSERT_EQ(run("bake " + walker() + " --out " + idle + " --clip idle --time 0.5 --fps 15 --frames 0:4 --method lbs -q").code, 0);
  const auto m = manifest(dir);
  ASSERT_EQ(m["instances"].size(), 3u);
  EXPECT_EQ(m["instances"][2]["speed"], 2.0);
  EXPECT_EQ(m["instances"][2]["time_offset"], 0.5);
  const glm::dmat4 roots[3] = {glm::dmat4(1.0),
                               glm::translate(glm::dmat4(1.0), {4, 0, -2}) * glm::rotate(glm::dmat4(1.0), glm::radians(90.0), {0, 1, 0}) *
                                   glm::scale(glm::dmat4(1.0), glm::dvec3(1.5)),
                               glm::translate(glm::dmat4(1.0), {-3, 0, 1})};
  const std::size_t V = 5108, S = 10;
  double worst = 0;
  for (int f = 0; f < 4; ++f) {
    const std::string name = "/frame_00000" + std::to_string(f) + ".bin";
    const std::string all = read(dir + name), a = read(walk + name), b = read(idle + name);
    ASSERT_EQ(all.size(), 3 * V * S * 4);
    for (std::size_t i = 0; i < 3; ++i) {
      const float* one = floats(i == 2 ? b : a);
      for (std::size_t v = 0; v < V; ++v) {
        const glm::dvec3 want = glm::dvec3(roots[i] * glm::dvec4(one[v * S], one[v * S + 1], one[v * S + 2], 1.0));
        const float* got = floats(all) + (i * V + v) * S;
        worst = std::max(worst, glm::length(glm::dvec3(got[0], got[1], got[2]) - want));
      }
    }
  }
  EXPECT_LT(worst, 2e-5);
  // The same crowd from JSON, with a full transform for instance 1.
  const std::string js = dir + "/../crowdskin-test-place-" + std::to_string(getpid()) + ".json";
  json rows = json::array();
  rows.push_back({{"position", {0, 0, 0}}});
  json t = json::array();
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 4; ++k) t.push_back(roots[1][c][k]);
  rows.push_back({{"transform", t}, {"clip", "walk"}});
  rows.push_back({{"position", {-3, 0, 1}}, {"clip", 1}, {"time_offset", 0.5}, {"speed", 2}});
  write_text(js, json({{"instances", rows}}).dump());
  const auto dir2 = cs::test::temp_dir("fmt-place-json");
  r = run("bake " + walker() + " --out " + dir2 + " --placement " + js + " --frames 0:4 --method lbs -q");
  ASSERT_EQ(r.code, 0) << r.out;
  for (int f = 0; f < 4; ++f) {
    const std::string name = "/frame_00000" + std::to_string(f) + ".bin";
    const std::string a = read(dir + name), b = read(dir2 + name);
    ASSERT_EQ(a.size(), b.size());
    double e = 0;
    for (std::size_t k = 0; k < a.size() / 4; ++k) e = std::max(e, double(std::abs(floats(a)[k] - floats(b)[k])));
    EXPECT_LT(e, 1e-5) << name;
  }
  r = run("bake " + walker() + " --out " + dir2 + "x --placement " + js + " --instances 2 --frames 0:1 -q");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--instances 2 but " + js + " places 3 instances"), std::string::npos) << r.out;
  fs::remove(csv);
  fs::remove(js);
  for (const auto& d : {dir, walk, idle, dir2}) cs::test::check_manifests_and_remove(d);
  fs::remove_all(dir2 + "x");
}

TEST(BakeFormats, BadPlacementRowsAreErrorsWithTheRowNumber) {
  using cs::app::parse_placement;
  const auto err = [](const std::string& text, bool json) {
    try {
      parse_placement(text, "crowd.csv", json);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_EQ(err("x,y,z\n1,2,3\n1,2\n", false), "crowd.csv: row 3: 2 fields, the header has 3");
  EXPECT_EQ(err("x,y,q\n1,2,3\n", false), "crowd.csv: row 1: unknown column 'q' (known: x y z heading scale sx sy sz m0..m15 clip time_offset speed)");
  EXPECT_EQ(err("x,heading\n1,north\n", false), "crowd.csv: row 2: heading 'north' is not a number");
  EXPECT_EQ(err("x\n1\nnan\n", false), "crowd.csv: row 3: x is not a finite number");
  EXPECT_EQ(err("x\n1e300\n", false).rfind("crowd.csv: row 2: x 1000", 0), 0u) << err("x\n1e300\n", false);
  EXPECT_EQ(err("scale\n0\n", false), "crowd.csv: row 2: scale must be positive, not 0.000000");
  EXPECT_EQ(err("speed\n-1\n", false), "crowd.csv: row 2: speed must be 0 or more, not -1.000000");
  EXPECT_EQ(err("m0,m5\n1,1\n", false), "crowd.csv: row 2: a transform needs all of m0..m15, 2 given");
  EXPECT_EQ(err("", false), "crowd.csv: no header row (x,y,z,heading,... naming the columns)");
  EXPECT_EQ(err("x,y\n", false), "crowd.csv: holds no instances");
  EXPECT_EQ(err("[{\"position\": [1, 2]}]", true), "crowd.csv: row 0 (instance 0): position needs an array of 3 numbers");
  EXPECT_EQ(err("[{}, {\"heading\": \"n\"}]", true), "crowd.csv: row 1 (instance 1): heading is not a number");
  EXPECT_EQ(err("[{}, {}, {\"colour\": 1}]", true),
            "crowd.csv: row 2 (instance 2): unknown field 'colour' (known: position heading scale transform clip time_offset speed)");
  EXPECT_EQ(err("[{\"transform\": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1], \"heading\": 3}]", true),
            "crowd.csv: row 0 (instance 0): a full transform and position/heading/scale together: give one or the other");
  EXPECT_EQ(err("[{\"transform\": [0,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}]", true), "crowd.csv: row 0 (instance 0): the transform is singular (determinant 0)");
  EXPECT_EQ(err("[{\"transform\": [1,0,0,1, 0,1,0,0, 0,0,1,0, 0,0,0,1]}]", true),
            "crowd.csv: row 0 (instance 0): the transform's last row is not 0 0 0 1 (m3, m7, m11, m15): a projection is not a placement");
  EXPECT_EQ(err("{\"instances\": 3}", true), "crowd.csv: needs an array of instances, or an object with \"instances\": [...]");
  EXPECT_EQ(err("[1,", true).rfind("crowd.csv: not valid JSON", 0), 0u);
  // Through the command: an unknown clip names the instance; the exit status is 2.
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-place-bad");
  const std::string csv = dir + "/crowd.csv";
  write_text(csv, "x,clip\n0,walk\n1,dance\n");
  const auto r = run("bake " + walker() + " --out " + dir + "/out --placement " + csv + " --frames 0:1 -q");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("crowd.csv: instance 1: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("dance"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(BakeFormats, ShardsComeFromTheSchedulersEnvironment) {
  using cs::app::choose_shard;
  auto env = [](std::map<std::string, std::string> vars) {
    return [vars](const char* n) -> const char* {
      const auto it = vars.find(n);
      return it == vars.end() ? nullptr : it->second.c_str();
    };
  };
  auto s = choose_shard("", env({{"SLURM_ARRAY_TASK_ID", "5"}, {"SLURM_ARRAY_TASK_MIN", "4"}, {"SLURM_ARRAY_TASK_COUNT", "3"}}));
  EXPECT_EQ(s.index, 1u);
  EXPECT_EQ(s.count, 3u);
  EXPECT_EQ(s.source, "SLURM_ARRAY_TASK_ID");
  s = choose_shard("", env({{"SLURM_ARRAY_TASK_ID", "2"}, {"SLURM_ARRAY_TASK_MAX", "3"}}));
  EXPECT_EQ(s.index, 2u);
  EXPECT_EQ(s.count, 4u);
  s = choose_shard("", env({{"OMPI_COMM_WORLD_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "2"}}));
  EXPECT_EQ(s.index, 1u);
  EXPECT_EQ(s.source, "OMPI_COMM_WORLD_RANK");
  s = choose_shard("", env({{"PMI_RANK", "3"}, {"PMI_SIZE", "4"}}));
  EXPECT_EQ(s.index, 3u);
  EXPECT_EQ(s.count, 4u);
  s = choose_shard("0/2", env({{"PMI_RANK", "3"}, {"PMI_SIZE", "4"}}));  // the option wins
  EXPECT_EQ(s.count, 2u);
  EXPECT_EQ(s.source, "--shard");
  s = choose_shard("", env({}));
  EXPECT_EQ(s.count, 1u);
  EXPECT_EQ(s.source, "");
  const auto err = [&](std::map<std::string, std::string> vars) {
    try {
      choose_shard("", env(vars));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_EQ(err({{"SLURM_ARRAY_TASK_ID", "x"}, {"SLURM_ARRAY_TASK_COUNT", "2"}}),
            "the environment's SLURM_ARRAY_TASK_ID needs a whole number from 0 to 1048576, not 'x'");
  EXPECT_EQ(err({{"SLURM_ARRAY_TASK_ID", "1"}}),
            "SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_COUNT nor SLURM_ARRAY_TASK_MAX: give --shard I/N");
  EXPECT_EQ(err({{"SLURM_ARRAY_TASK_ID", "7"}, {"SLURM_ARRAY_TASK_COUNT", "2"}}), "SLURM_ARRAY_TASK_ID 7 is outside the array's 0..1: give --shard I/N");
  EXPECT_EQ(err({{"SLURM_ARRAY_TASK_ID", "2"}, {"SLURM_ARRAY_TASK_COUNT", "3"}, {"SLURM_ARRAY_TASK_STEP", "2"}}),
            "a Slurm job array with a step (SLURM_ARRAY_TASK_STEP 2) does not number shards 0..N-1: use --array=0-N or give --shard I/N");
  EXPECT_EQ(err({{"OMPI_COMM_WORLD_RANK", "0"}}), "OMPI_COMM_WORLD_RANK is set but OMPI_COMM_WORLD_SIZE is not: give --shard I/N");
  EXPECT_EQ(err({{"PMI_RANK", "4"}, {"PMI_SIZE", "4"}}), "PMI_RANK 4 is not below PMI_SIZE 4");
  EXPECT_EQ(err({{"PMI_RANK", " 1"}, {"PMI_SIZE", "4"}}), "the environment's PMI_RANK needs a whole number from 0 to 1048576, not ' 1'");
  // Through the command.
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-slurm");
  const auto r = run("bake " + walker() + " --out " + dir + " --frames 0:3", "SLURM_ARRAY_TASK_ID=1 SLURM_ARRAY_TASK_COUNT=2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("shard 1/2 from SLURM_ARRAY_TASK_ID"), std::string::npos) << r.out;
  EXPECT_EQ(manifest(dir, "manifest.shard-1-of-2.json")["frames"].size(), 1u);
  const auto bad = run("bake " + walker() + " --out " + dir + " --frames 0:3", "SLURM_ARRAY_TASK_ID=1");
  EXPECT_EQ(bad.code, 2) << bad.out;
  cs::test::check_manifests_and_remove(dir);
}

namespace {

// Starts `crowdskin ARGS...` with `env` added; returns its pid.
pid_t spawn(const std::vector<std::string>& args, const std::vector<std::string>& env = {}) {
  const pid_t pid = fork();
  if (pid == 0) {
    for (const auto& e : env) putenv(const_cast<char*>(e.c_str()));
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execvp(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}
int wait_for(pid_t pid) {
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

void expect_same_frames(const std::string& a, const std::string& b) {
  const auto fa = cs::test::frame_files(a), fb = cs::test::frame_files(b);
  ASSERT_EQ(fa, fb);
  for (const auto& f : fa) EXPECT_EQ(read(a + "/" + f), read(b + "/" + f)) << f;
  auto ma = manifest(a), mb = manifest(b);
  EXPECT_EQ(ma["frames"], mb["frames"]);
  EXPECT_EQ(mb["shard"], json({0, 1}));
}

}  // namespace

// Two shard processes at once in one directory, then --merge: the unsharded bake's files and
// frames. An incomplete set is refused, naming what is missing.
TEST(BakeFormats, ConcurrentShardsMergeIntoTheUnshardedBake) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto whole = cs::test::temp_dir("fmt-whole"), dir = cs::test::temp_dir("fmt-concurrent");
  const std::vector<std::string> args = {CROWDSKIN_BINARY, "bake", walker(), "--instances", "6", "--frames", "0:9", "--seed", "3", "-q", "--out"};
  auto with = [&](std::vector<std::string> extra) {
    auto a = args;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  ASSERT_EQ(wait_for(spawn(with({whole}))), 0);
  const pid_t a = spawn(with({dir, "--shard", "0/2"})), b = spawn(with({dir, "--shard", "1/2"}));
  EXPECT_EQ(wait_for(a), 0);
  EXPECT_EQ(wait_for(b), 0);
  auto r = run("bake --merge " + dir);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("merged 2 shards, 9 frames"), std::string::npos) << r.out;
  expect_same_frames(whole, dir);
  // Broken sets: a truncated frame, a shard's frame missing from its manifest, a missing shard.
  const std::string frame = dir + "/frame_000004.bin", saved = read(frame);
  write_text(frame, saved.substr(0, 100));
  r = run("bake --merge " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("manifest.shard-0-of-2.json lists frame_000004.bin"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("missing, of another size or another checksum; rerun shard 0/2"), std::string::npos) << r.out;
  write_text(frame, saved);
  auto m1 = manifest(dir, "manifest.shard-1-of-2.json");
  m1["frames"].erase(m1["frames"].begin());
  write_text(dir + "/manifest.shard-1-of-2.json", m1.dump());
  r = run("bake --merge " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("shard 1/2 is incomplete: frame 1 is not baked (3 of its frames are)"), std::string::npos) << r.out;
  fs::remove(dir + "/manifest.shard-1-of-2.json");
  r = run("bake --merge " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("shard 1 of 2 is missing (no manifest.shard-1-of-2.json)"), std::string::npos) << r.out;
  r = run("bake --merge " + whole + "/nothing-here");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("no such directory"), std::string::npos) << r.out;
  cs::test::check_manifests_and_remove(whole);
  cs::test::check_manifests_and_remove(dir);
}

// The same under Open MPI's launcher: each rank finds its shard in OMPI_COMM_WORLD_RANK.
TEST(BakeFormats, MpirunRanksBakeTheirShards) {
  CROWDSKIN_REQUIRE_OPENCL();
  if (std::system("command -v mpirun >/dev/null 2>&1") != 0) GTEST_SKIP() << "SKIPPED: no mpirun (Debian's openmpi-bin)";
  const auto whole = cs::test::temp_dir("fmt-mpi-whole"), dir = cs::test::temp_dir("fmt-mpi");
  const std::string args = " --instances 4 --frames 0:6 --seed 8 -q --out ";
  ASSERT_EQ(run("bake " + walker() + args + whole).code, 0);
  const auto r = run("--allow-run-as-root --oversubscribe -np 2 " CROWDSKIN_BINARY " bake " + walker() + args + dir, "", "timeout 300 mpirun");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/manifest.shard-0-of-2.json"));
  EXPECT_TRUE(fs::exists(dir + "/manifest.shard-1-of-2.json"));
  const auto m = run("bake --merge " + dir);
  ASSERT_EQ(m.code, 0) << m.out;
  expect_same_frames(whole, dir);
  cs::test::check_manifests_and_remove(whole);
  cs::test::check_manifests_and_remove(dir);
}

// Progress when stderr is a log: whole lines with frames, rate and ETA; --quiet: none.
TEST(BakeFormats, ProgressIsLinesInALogAndQuietIsSilent) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-progress");
  auto r = run("bake " + walker() + " --out " + dir + "/a --frames 0:4 --progress-every 0.000001");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("bake: 1/4 frames (25 %), "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("frames/s, "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ETA "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("bake: 4/4 frames (100 %)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find('\r'), std::string::npos) << "no bar redrawn in a log";
  const auto runs = run("run " + walker() + " --instances 4 --frames 3 --method lbs");  // the same lines from `run`, no MB/s
  ASSERT_EQ(runs.code, 0) << runs.out;
  EXPECT_NE(runs.out.find("run: 3/3 frames (100 %), "), std::string::npos) << runs.out;
  EXPECT_EQ(runs.out.find("MB/s"), std::string::npos) << runs.out;
  r = run("bake " + walker() + " --out " + dir + "/b --frames 0:4 --quiet");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out.find("bake:"), std::string::npos) << r.out;
  // The manifest names the model as given, absolute, and by its SHA-256.
  const auto m = manifest(dir + "/b");
  EXPECT_EQ(m["model"], walker());
  EXPECT_EQ(m["model_absolute"], fs::absolute(walker()).lexically_normal().string());
  EXPECT_EQ(m["model_sha256"], cs::app::sha256_file(walker()));
  cs::test::expect_manifests_valid(dir + "/a");
  cs::test::check_manifests_and_remove(dir + "/b");
  fs::remove_all(dir);
}

// A full disk (a small tmpfs, filled up): every format exits 3 with the file and the system's reason,
// leaves no file under a final name that is not whole (each file the manifest lists has its size),
// and once there is space the same command finishes the bake, equal to one that never failed.
TEST(BakeFormats, AFullDiskExitsThreeLeavesNoPartialFileAndResumes) {
  CROWDSKIN_REQUIRE_OPENCL();
  if (geteuid() != 0) GTEST_SKIP() << "SKIPPED: mounting a small tmpfs needs root";
  const auto mnt = cs::test::temp_dir("fmt-full-disk"), ref = cs::test::temp_dir("fmt-full-ref");
  if (std::system(("mount -t tmpfs -o size=16m tmpfs " + mnt + " 2>/dev/null").c_str()) != 0)
    GTEST_SKIP() << "SKIPPED: cannot mount a tmpfs here (a container without CAP_SYS_ADMIN?)";
  const bool usd = std::system("python3 -c 'import pxr.Usd, numpy' 2>/dev/null") == 0;
  for (const std::string format : {"raw", "glb", "vat", "usd"}) {
    if (format == "usd" && !usd) continue;
    SCOPED_TRACE(format);
    const std::string args = " --instances 4 --frames 0:8 --seed 2 -q --format " + format + " --out ";
    const std::string dir = mnt + "/" + format;
    ASSERT_EQ(run("bake " + walker() + args + ref + "/" + format).code, 0);
    // Leave about 3 MB: the bake (5 to 9 MB) runs out partway.
    ASSERT_EQ(std::system(("head -c 13000000 /dev/zero > " + mnt + "/filler").c_str()), 0);
    auto r = run("bake " + walker() + args + dir);
    EXPECT_EQ(r.code, 3) << r.out;
    EXPECT_NE(r.out.find("No space left on device"), std::string::npos) << r.out;
    if (fs::exists(dir + "/manifest.json")) {
      const auto m = manifest(dir);
      for (const auto& fr : m["frames"]) {
        if (fr.contains("file")) {
          EXPECT_EQ(fs::file_size(dir + "/" + fr["file"].get<std::string>()), fr["bytes"].get<std::uintmax_t>());
        }
      }
      for (const auto& pg : m.value("pages", json::array()))
        for (const auto& f : pg["files"]) EXPECT_EQ(fs::file_size(dir + "/" + f["file"].get<std::string>()), f["bytes"].get<std::uintmax_t>());
    }
    for (const auto& e : fs::directory_iterator(dir)) {  // what is under a final name is whole
      const std::string n = e.path().filename().string();
      if (n.rfind("frame_", 0) == 0 && n.find(".tmp") == std::string::npos && fs::exists(ref + "/" + format + "/" + n)) {
        EXPECT_EQ(read(e.path().string()), read(ref + "/" + format + "/" + n)) << n;
      }
    }
    fs::remove(mnt + "/filler");
    r = run("bake " + walker() + args + dir);
    ASSERT_EQ(r.code, 0) << r.out;
    for (const auto& e : fs::directory_iterator(ref + "/" + format)) {
      const std::string n = e.path().filename().string();
      if (e.is_regular_file() && n != "manifest.json") {
        EXPECT_EQ(read(dir + "/" + n), read(e.path().string())) << n;
      }
    }
    EXPECT_EQ(manifest(dir)["frames"], manifest(ref + "/" + format)["frames"]);
    cs::test::expect_manifests_valid(dir);
    fs::remove_all(dir);
  }
  // The other commands that write: a picture and the generated characters, each exit 3 and leave no
  // file under its final name.
  fs::create_directories(mnt + "/assets");
  ASSERT_EQ(std::system(("cat /dev/zero > " + mnt + "/filler 2>/dev/null; true").c_str()), 0);  // every byte taken
  auto r = run("render " + walker() + " --size 512x512 --out " + mnt + "/picture.png");
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("No space left on device"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(mnt + "/picture.png"));
  r = run("gen-assets --out " + mnt + "/assets");
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("No space left on device"), std::string::npos) << r.out;
  for (const auto& e : fs::directory_iterator(mnt + "/assets")) ADD_FAILURE() << "left behind: " << e.path();
  EXPECT_EQ(std::system(("umount " + mnt).c_str()), 0);
  fs::remove_all(mnt);
  fs::remove_all(ref);
}

// Without usd-core the USD bake says what to install (exit 2), after keeping the raw frames.
TEST(BakeFormats, UsdWithoutUsdCoreSaysWhatToInstall) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-no-usd");
  const std::string python = dir + "/python-without-site-packages";
  write_text(python, "#!/bin/sh\nexec python3 -S \"$@\"\n");
  fs::permissions(python, fs::perms::owner_all);
  const auto r = run("bake " + walker() + " --out " + dir + "/out --frames 0:2 --format usd -q", "CROWDSKIN_PYTHON=" + python);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("bake --format usd needs Pixar's USD for Python"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("-m pip install usd-core numpy"), std::string::npos) << r.out;
  EXPECT_EQ(cs::test::frame_files(dir + "/out").size(), 2u);  // the raw frames are kept: a rerun only exports
  fs::remove_all(dir);
}

// Finite input that overflows float in the skinning (translations near 3e38: the dual quaternion
// methods' products overflow) is refused with the frame, instance and vertex, never written as NaN;
// a grid that would place instances beyond 1e7 is refused before anything is baked.
TEST(BakeFormats, OverflowingTransformsAreRefusedNotWrittenAsInfOrNaN) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("fmt-huge");
  auto c = cs::asset::load_gltf(walker());
  for (auto& n : c.nodes)
    if (n.parent < 0) n.rest.translation = {3e38, 0, 0};
  for (auto& clip : c.clips) {  // the walk's own root keys would override the rest translation
    std::vector<cs::asset::Channel> keep;
    for (const auto& ch : clip.channels)
      if (c.nodes[std::size_t(ch.node)].parent >= 0) keep.push_back(ch);
    clip.channels = keep;
  }
  cs::asset::save_gltf(c, dir + "/huge.glb");
  // The Service refuses the pose before the kernels run: the translation carries every vertex past
  // skin::kMaxReach (1e30), where DLB's float arithmetic gives Inf and NaN. LBS would stay finite at
  // 3e38 but has no margin left either: refused alike. run refuses it the same way.
  for (const char* m : {"dlb", "lbs"}) {
    auto r = run("bake " + dir + "/huge.glb --out " + dir + "/" + m + " --frames 0:2 -q --method " + m);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("skin: instance 0 at time 0 s: joint '"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("would carry vertex "), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("the frame is refused"), std::string::npos) << r.out;
    EXPECT_TRUE(cs::test::frame_files(dir + "/" + m).empty());
  }
  auto r = run("run " + dir + "/huge.glb --instances 3 --frames 1 --method dlb");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("would carry vertex "), std::string::npos) << r.out;
  // At the limit's side: 1e29 is skinned, finite, and written.
  for (auto& n : c.nodes)
    if (n.parent < 0) n.rest.translation = {1e29, 0, 0};
  cs::asset::save_gltf(c, dir + "/big.glb");
  r = run("bake " + dir + "/big.glb --out " + dir + "/big --frames 0:1 -q");
  EXPECT_EQ(r.code, 0) << r.out;
  const auto frame = cs::test::read_floats(dir + "/big/frame_000000.bin");
  ASSERT_FALSE(frame.empty());
  for (float x : frame) ASSERT_TRUE(std::isfinite(x));
  EXPECT_GT(frame[0], 9e28f);
  // One vertex at 3e38: the grid's spacing would overflow.
  auto v = cs::asset::load_gltf(walker());
  v.mesh.positions[0] = {3e38f, 0, 0};
  cs::asset::save_gltf(v, dir + "/far.glb");
  r = run("bake " + dir + "/far.glb --out " + dir + "/grid --instances 2 --frames 0:1 -q");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("would reach beyond 1e7, where float has no precision left; place them with --placement"), std::string::npos) << r.out;
  fs::remove_all(dir);
}
