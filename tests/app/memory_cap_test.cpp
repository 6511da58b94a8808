// --memory-cap: crowds whose outputs cannot all be resident are skinned (and baked) in groups that fit,
// with the same results as a resident crowd; what cannot fit at all is refused with what it needs.
#include "asset/generate.h"
#include "io/bytes.h"

#include "support/cli.h"
#include "support/files.h"
#include "support/opencl.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>

namespace {

using cs::test::run;
using nlohmann::json;
namespace fs = std::filesystem;

json manifest(const std::string& dir) { return json::parse(cs::test::read_file(dir + "/manifest.json")); }

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;  // ASan's shadow memory and quarantine make RSS meaningless
#else
constexpr bool kSanitized = false;
#endif

}  // namespace

TEST(MemoryCap, SizesParseAsPeopleWriteThem) {
  EXPECT_EQ(cs::io::parse_bytes("--memory-cap", "268435456"), 268435456u);
  EXPECT_EQ(cs::io::parse_bytes("--memory-cap", "256M"), 256u << 20);
  EXPECT_EQ(cs::io::parse_bytes("--memory-cap", "256MiB"), 256u << 20);
  EXPECT_EQ(cs::io::parse_bytes("--memory-cap", "256mb"), 256u << 20);
  EXPECT_EQ(cs::io::parse_bytes("--memory-cap", "1.5G"), 3ull << 29);
  EXPECT_EQ(cs::io::parse_bytes("--memory-cap", "64k"), 64u << 10);
  for (const char* bad : {"", "0", " 2", "+2", "-1", "0x10", "inf", "nan", "12Q", "5 M", "1e30", "M"})
    EXPECT_THROW(cs::io::parse_bytes("--memory-cap", bad), std::invalid_argument) << bad;
  EXPECT_EQ(cs::io::format_bytes(512), "512 B");
  EXPECT_EQ(cs::io::format_bytes(256u << 20), "256.0 MiB");
  EXPECT_EQ(cs::io::format_bytes(3ull << 29), "1.50 GiB");
  const auto r = run("run --memory-cap 12Q");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--memory-cap '12Q': a size in bytes"), std::string::npos) << r.out;
}

// The case: 100,000 instances baked under a 256 MiB cap. The Service holds a group that fits
// and each group is written before the next is skinned; the frame is whole and the process's peak
// memory stays under twice the cap above what the same bake of 16 instances takes (the OpenCL
// runtime, its compiler and the model).
TEST(MemoryCap, AHundredThousandInstancesBakeUnder256MiB) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("cap-100k");
  const std::string common = " --frames 0:1 --memory-cap 256M -q synthetic:200,20,4 --out ";
  const auto base = cs::test::run_measured("bake --instances 16" + common + dir + "/small");
  ASSERT_EQ(base.code, 0) << base.err;
  const auto big = cs::test::run_measured("bake --instances 100000" + common + dir + "/big");
  ASSERT_EQ(big.code, 0) << big.err;
  EXPECT_EQ(fs::file_size(dir + "/big/frame_000000.bin"), 100000ull * 200 * 6 * 4);  // 458 MiB: more than the cap
  const auto m = manifest(dir + "/big");
  EXPECT_EQ(m.at("frames").at(0).at("bounds").size(), 100000u);
  std::printf("peak RSS: 16 instances %.0f MiB, 100000 instances %.0f MiB (cap 256 MiB)\n", base.peak_rss / 1048576.0, big.peak_rss / 1048576.0);
  // Under ASan (shadow memory, quarantine) the bake runs, and must run clean, but its RSS says nothing.
  if (!kSanitized) {
    EXPECT_LT(big.peak_rss, base.peak_rss + 2 * (std::size_t(256) << 20));
  }
  fs::remove_all(dir);
}

// Grouped bakes give the bytes a resident bake gives: raw frames and manifests' bounds, VAT pages.
// glb, whose frame holds the whole crowd at once, refuses such a crowd saying why.
TEST(MemoryCap, BakesInGroupsEqualResidentBakes) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("cap-groups");
  const std::string model = cs::asset::default_model_path();
  for (const char* format : {"raw", "vat"}) {
    const std::string common = std::string(" --format ") + format + " --instances 70 --frames 0:3 -q " + model + " --out " + dir + "/" + format;
    auto r = run("bake" + common + "-resident");
    ASSERT_EQ(r.code, 0) << r.out;
    r = run("bake --memory-cap 8M" + common + "-grouped");
    ASSERT_EQ(r.code, 0) << r.out;
    std::size_t files = 0;
    for (const auto& e : fs::directory_iterator(dir + "/" + format + "-resident")) {
      const std::string name = e.path().filename().string();
      if (name == "manifest.json") continue;
      ++files;
      EXPECT_EQ(cs::test::read_file(e.path().string()), cs::test::read_file(dir + "/" + format + "-grouped/" + name)) << format << " " << name;
    }
    EXPECT_GE(files, 3u) << format;
    const auto a = manifest(dir + "/" + format + "-resident"), b = manifest(dir + "/" + format + "-grouped");
    EXPECT_EQ(a.at("frames"), b.at("frames")) << format;
  }
  auto r = run("bake --memory-cap 8M --format glb --instances 70 --frames 0:1 -q " + model + " --out " + dir + "/glb");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("a glb frame holds the whole crowd, and 70 instances need "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("bake raw, usd or vat, which write such crowds in groups"), std::string::npos) << r.out;
  for (const char* format : {"raw", "vat"}) {  // a cap that does not hold 16 instances: refused, not one at a time
    r = run(std::string("bake --memory-cap 1M --format ") + format + " --instances 70 --frames 0:1 -q " + model + " --out " + dir + "/tiny-" + format);
    EXPECT_EQ(r.code, 2) << format << ": " << r.out;
    EXPECT_NE(r.out.find("the memory limit 1.00 MiB does not hold 16 instances of the character"), std::string::npos) << r.out;
  }
  fs::remove_all(dir);
}

// run skins a crowd past the cap in groups every frame (the JSON says how many); a cap that cannot
// hold 16 instances is refused with what they need.
TEST(MemoryCap, RunSkinsInGroupsOrSaysWhatSixteenInstancesNeed) {
  CROWDSKIN_REQUIRE_OPENCL();
  auto r = run("run --instances 200 --frames 2 --method dlb --memory-cap 8M --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = json::parse(r.std_out);
  EXPECT_GT(j.at("methods").at("dlb").at("groups").get<int>(), 1);
  EXPECT_GT(j.at("methods").at("dlb").at("kernel_vertices_per_s").get<double>(), 0);
  r = run("run --instances 200 --frames 1 --method dlb");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out.find("groups per frame"), std::string::npos) << r.out;
  r = run("run --instances 200 --frames 1 --method dlb --memory-cap 1M");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("the memory limit 1.00 MiB does not hold 16 instances of the character: they need "), std::string::npos) << r.out;
}

// Running out of host memory is a message and exit 2, not a bare "std::bad_alloc" (or an abort).
TEST(MemoryCap, OutOfHostMemoryIsNamed) {
  if (kSanitized) GTEST_SKIP() << "ASan reserves terabytes of address space: ulimit -v cannot be used under it";
  const auto r = run("inspect synthetic:40000000,50,4", "ulimit -v 600000;");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("crowdskin: out of memory: "), std::string::npos) << r.out;
}
