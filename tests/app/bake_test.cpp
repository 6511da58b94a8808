// crowdskin bake and run end to end: output against the reference, interruption and resume, shards,
// bad arguments.
#include "app/bake.h"
#include "app/run.h"
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "cl/runtime.h"
#include "io/json.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include "support/opencl.h"
#include "support/shared_assets.h"

#include "support/cli.h"
#include "support/files.h"
#include "support/bake.h"
#include "skin/decode.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <csignal>
#include <fstream>
#include <iterator>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

// How closely two kernels of the same method agree on a ~2 m character (float rounding of different
// operation orders: the small-batch and the 16-lane kernels).
constexpr double kKernelsAgree = 2e-5;

namespace {

using cs::test::run;

using cs::test::frame_files;
std::string read(const std::string& p) { return cs::test::read_file(p); }

// A bake of a model with one instance equals the reference skinning of the model as its file
// animates it, frame by frame.
void expect_bake_matches_reference(const std::string& model, const std::string& dir, cs::skin::Method method) {
  const auto r = run("bake " + model + " --out " + dir + " --frames 0:4 --fps 10 --method " + cs::skin::method_name(method));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto c = cs::asset::load_gltf(model);
  const auto mesh = cs::ref::to_ref_mesh(c);
  const auto m = nlohmann::json::parse(read(dir + "/manifest.json"));
  EXPECT_EQ(m["format"], "crowdskin-bake-raw");
  EXPECT_EQ(m["model_sha256"].get<std::string>().size(), 64u);
  ASSERT_EQ(m["frames"].size(), 4u);
  const std::size_t S = c.has_tangents() ? 10 : 6;
  cs::anim::InstanceSpec spec;  // instance 0: clip 0, offset 0, speed 1, clamped, identity root
  spec.clip = c.clips.empty() ? -1 : 0;
  spec.wrap = cs::asset::Wrap::kClamp;
  for (const auto& fr : m["frames"]) {
    const std::string bytes = read(dir + "/" + fr["file"].get<std::string>());
    ASSERT_EQ(bytes.size(), mesh.vertex_count() * S * 4);
    const float* v = reinterpret_cast<const float*>(bytes.data());
    const double t = fr["time"].get<double>();
    const auto pal = cs::anim::instance_palette(c, spec, t, method);
    const auto want = method == cs::skin::Method::kLbs ? cs::ref::skin_lbs(mesh, pal.matrices) : cs::ref::skin_dlb(mesh, pal.dqs);
    double e = 0;
    for (std::size_t k = 0; k < mesh.vertex_count(); ++k)
      e = std::max(e, glm::length(glm::dvec3(v[k * S], v[k * S + 1], v[k * S + 2]) - want.positions[k]));
    EXPECT_LT(e, 1e-4) << "frame " << fr["index"];
    const auto& b = fr["bounds"][0];
    EXPECT_LE(b[0].get<double>(), v[0]);
    EXPECT_GE(b[4].get<double>(), v[1]);
  }
}

}  // namespace

TEST(Bake, BundledCharacterEqualsTheReference) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("bake-walker");
  expect_bake_matches_reference(cs::asset::default_model_path(), dir, cs::skin::Method::kDlb);
  cs::test::check_manifests_and_remove(dir);
}

TEST(Bake, SharedModelEqualsTheReference) {
  CROWDSKIN_REQUIRE_OPENCL();
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  const auto dir = cs::test::temp_dir("bake-cesium");
  expect_bake_matches_reference(cs::test::shared("CesiumMan/glTF-Binary/CesiumMan.glb"), dir, cs::skin::Method::kLbs);
  cs::test::check_manifests_and_remove(dir);
}

TEST(Bake, GlbFramesAreGltfFiles) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("bake-glb");
  const auto r = run("bake " + cs::asset::default_model_path() + " --out " + dir + " --instances 3 --frames 2:4 --format glb");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(frame_files(dir), (std::vector<std::string>{"frame_000002.glb", "frame_000003.glb"}));
  const auto c = cs::asset::load_gltf(dir + "/frame_000003.glb");
  EXPECT_EQ(c.mesh.vertex_count(), 3u * 5108u);
  EXPECT_EQ(c.parts.size(), 3u);
  cs::test::check_manifests_and_remove(dir);
}

// A bake killed midway, then rerun, produces files identical to an uninterrupted bake.
TEST(Bake, InterruptedThenRerunEqualsUninterrupted) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto full = cs::test::temp_dir("bake-full"), cut = cs::test::temp_dir("bake-cut");
  const std::string args = " --instances 16 --frames 0:40 --seed 5";
  ASSERT_EQ(run("bake " + cs::asset::default_model_path() + " --out " + full + args).code, 0);
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string model = cs::asset::default_model_path();
    execl(CROWDSKIN_BINARY, CROWDSKIN_BINARY, "bake", model.c_str(), "--out", cut.c_str(), "--instances", "16", "--frames", "0:40",
          "--seed", "5", static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill it (SIGKILL: no cleanup) once a few frames are on disk.
  for (int tries = 0; tries < 20000; ++tries) {
    if (frame_files(cut).size() >= 3) break;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  const auto partial = frame_files(cut);
  std::printf("killed after %zu frame files\n", partial.size());
  const std::size_t frame_bytes = std::filesystem::file_size(full + "/frame_000000.bin");
  for (const auto& f : partial)  // files under their final name are whole; a partial one is still *.tmp
    if (f.find(".tmp") == std::string::npos) {
      EXPECT_EQ(std::filesystem::file_size(cut + "/" + f), frame_bytes) << f;
    }
  const auto r = run("bake " + cs::asset::default_model_path() + " --out " + cut + args);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("already complete"), std::string::npos);
  const auto a = frame_files(full), b = frame_files(cut);
  ASSERT_EQ(a, b);  // no temporary file is left after the rerun
  for (const auto& f : a) EXPECT_EQ(read(full + "/" + f), read(cut + "/" + f)) << f;
  const auto ma = nlohmann::json::parse(read(full + "/manifest.json")), mb = nlohmann::json::parse(read(cut + "/manifest.json"));
  EXPECT_EQ(ma["frames"], mb["frames"]);
  cs::test::check_manifests_and_remove(full);
  cs::test::check_manifests_and_remove(cut);
}

TEST(Bake, ShardsTogetherEqualTheUnshardedBake) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto whole = cs::test::temp_dir("bake-whole"), sharded = cs::test::temp_dir("bake-sharded");
  const std::string model = cs::asset::default_model_path(), args = " --instances 5 --frames 3:14 --seed 2";
  ASSERT_EQ(run("bake " + model + " --out " + whole + args).code, 0);
  ASSERT_EQ(run("bake " + model + " --out " + sharded + args + " --shard 0/2").code, 0);
  ASSERT_EQ(run("bake " + model + " --out " + sharded + args + " --shard 1/2").code, 0);
  ASSERT_EQ(frame_files(whole), frame_files(sharded));
  for (const auto& f : frame_files(whole)) EXPECT_EQ(read(whole + "/" + f), read(sharded + "/" + f)) << f;
  const auto m = nlohmann::json::parse(read(whole + "/manifest.json"));
  const auto s0 = nlohmann::json::parse(read(sharded + "/manifest.shard-0-of-2.json"));
  const auto s1 = nlohmann::json::parse(read(sharded + "/manifest.shard-1-of-2.json"));
  EXPECT_EQ(s0["frames"].size() + s1["frames"].size(), m["frames"].size());
  EXPECT_EQ(s0["frames"][0]["index"], 3);
  EXPECT_EQ(s1["frames"][0]["index"], 4);
  cs::test::check_manifests_and_remove(whole);
  cs::test::check_manifests_and_remove(sharded);
}

// --vertex-format oct16 / f16: the manifest names the words of a vertex, the frames hold them, and
// they decode to the f32 bake of the same crowd within the format's quantisation.
TEST(Bake, PackedVertexFormatsDecodeToTheF32Bake) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string model = cs::asset::default_model_path(), args = " --instances 5 --frames 0:2 --seed 3";
  const auto base = cs::test::temp_dir("bake-f32");
  ASSERT_EQ(run("bake " + model + " --out " + base + args).code, 0);
  const auto m32 = nlohmann::json::parse(read(base + "/manifest.json"));
  EXPECT_EQ(m32["vertex_format"], "f32");
  const std::size_t V = m32["vertex_count"].get<std::size_t>(), S32 = m32["vertex_bytes"].get<std::size_t>() / 4;  // 10: with tangents
  EXPECT_EQ(S32, 10u);
  for (cs::skin::Format f : {cs::skin::Format::kOct16, cs::skin::Format::kF16}) {
    SCOPED_TRACE(cs::skin::format_name(f));
    const auto dir = cs::test::temp_dir(std::string("bake-") + cs::skin::format_name(f));
    const auto r = run("bake " + model + " --out " + dir + args + " --vertex-format " + cs::skin::format_name(f));
    ASSERT_EQ(r.code, 0) << r.out;
    const auto m = nlohmann::json::parse(read(dir + "/manifest.json"));
    const std::size_t S = cs::skin::stream_floats(f, false);
    EXPECT_EQ(m["vertex_format"], cs::skin::format_name(f));
    EXPECT_EQ(m["vertex_bytes"].get<std::size_t>(), S * 4);
    EXPECT_EQ(m["streams"][1]["type"], f == cs::skin::Format::kF16 ? "float16" : "oct16");
    for (const char* name : {"frame_000000.bin", "frame_000001.bin"}) {
      const std::string a = read(base + "/" + name), b = read(dir + "/" + name);
      ASSERT_EQ(a.size(), 5 * V * S32 * 4);
      ASSERT_EQ(b.size(), 5 * V * S * 4);
      const float* va = reinterpret_cast<const float*>(a.data());
      const float* vb = reinterpret_cast<const float*>(b.data());
      std::size_t over = 0;
      double en = 0;
      for (std::size_t k = 0; k < 5 * V; ++k) {
        const auto d = cs::skin::decode_vertex(f, vb + k * S);
        for (int c = 0; c < 3; ++c) {
          const double want = va[k * S32 + std::size_t(c)];
          // The two bakes may take different kernels (with tangents the 16-lane one, without them the
          // small-batch one for 5 instances), which agree to float rounding (kKernelsAgree).
          over += std::abs(d.position[c] - want) > (f == cs::skin::Format::kF16 ? std::ldexp(std::abs(want), -11) + kKernelsAgree : kKernelsAgree);
        }
        const glm::dvec3 n(va[k * S32 + 3], va[k * S32 + 4], va[k * S32 + 5]);
        en = std::max(en, glm::degrees(std::acos(std::min(1.0, glm::dot(glm::normalize(glm::dvec3(d.normal)), glm::normalize(n))))));
      }
      EXPECT_EQ(over, 0u) << name;
      EXPECT_LT(en, 0.05) << name;
    }
    const auto again = run("bake " + model + " --out " + dir + args);  // resuming with f32 would mix formats
    EXPECT_EQ(again.code, 2) << again.out;
    EXPECT_NE(again.out.find("'vertex_format' differs"), std::string::npos) << again.out;
    cs::test::check_manifests_and_remove(dir);
  }
  cs::test::check_manifests_and_remove(base);
}

// A bake whose manifest was written before JSON outputs were versioned ("version": 1, the same
// format) resumes: its frames are kept, not rewritten.
TEST(Bake, AManifestFromBeforeSchemaVersionsResumes) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("bake-old-manifest");
  const std::string model = cs::asset::default_model_path();
  ASSERT_EQ(run("bake " + model + " --out " + dir + " --frames 0:2").code, 0);
  auto m = nlohmann::json::parse(read(dir + "/manifest.json"));
  m.erase("schema_version");
  m["version"] = 1;
  std::ofstream(dir + "/manifest.json") << m.dump();
  const auto r = run("bake " + model + " --out " + dir + " --frames 0:2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("baked 0 frames (2 already complete)"), std::string::npos) << r.out;
  m = nlohmann::json::parse(read(dir + "/manifest.json"));
  EXPECT_EQ(m["schema_version"], cs::io::kJsonSchemaVersion);
  EXPECT_FALSE(m.contains("version"));
  cs::test::check_manifests_and_remove(dir);
}

// A resume re-verifies every file its manifest lists, by size and XXH3 checksum: a frame (or VAT page)
// changed in place, at the same size, or listed without a checksum (a manifest from before them) is
// baked again, byte-identical to the first time; the intact ones are kept.
TEST(Bake, AResumeBakesAgainWhatNoLongerMatchesItsChecksum) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string model = cs::asset::default_model_path();
  for (const std::string format : {"raw", "glb", "vat"}) {
    const auto dir = cs::test::temp_dir("bake-checksum-" + format);
    const std::string cmd = "bake " + model + " --out " + dir + " --instances 3 --frames 0:4 -q --format " + format;
    ASSERT_EQ(run(cmd).code, 0) << format;
    const std::string victim = format == "raw" ? "frame_000001.bin" : format == "glb" ? "frame_000001.glb" : "vat_position_000000.exr";
    const std::string original = read(dir + "/" + victim);
    ASSERT_GT(original.size(), 100u);
    std::string changed = original;
    changed[changed.size() / 2] ^= 0x40;
    std::ofstream(dir + "/" + victim, std::ios::binary) << changed;
    auto r = run(cmd);
    ASSERT_EQ(r.code, 0) << r.out;
    if (format == "vat")  // one page holds the four frames: all of them are baked again
      EXPECT_NE(r.out.find("baked 4 frames (0 already complete)"), std::string::npos) << r.out;
    else
      EXPECT_NE(r.out.find("baked 1 frames (3 already complete)"), std::string::npos) << format << ": " << r.out;
    EXPECT_EQ(read(dir + "/" + victim), original) << format;
    if (format == "raw") {  // a frame listed without a checksum cannot be verified: baked again
      auto m = nlohmann::json::parse(read(dir + "/manifest.json"));
      for (auto& fr : m["frames"])
        if (fr["index"] == 2) fr.erase("xxh3");
      std::ofstream(dir + "/manifest.json") << m.dump();
      r = run(cmd);
      EXPECT_NE(r.out.find("baked 1 frames (3 already complete)"), std::string::npos) << r.out;
      EXPECT_TRUE(nlohmann::json::parse(read(dir + "/manifest.json"))["frames"][2].contains("xxh3"));
    }
    cs::test::check_manifests_and_remove(dir);
  }
}

TEST(Bake, ADirectoryHoldingAnotherBakeIsNotMixedUp) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("bake-mixed");
  const std::string model = cs::asset::default_model_path();
  ASSERT_EQ(run("bake " + model + " --out " + dir + " --frames 0:2").code, 0);
  const auto r = run("bake " + model + " --out " + dir + " --frames 0:2 --method lbs");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds a different bake"), std::string::npos) << r.out;
  cs::test::check_manifests_and_remove(dir);
}

