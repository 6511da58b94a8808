// Nothing read or written outside where it belongs (issue 13): the bake's output directory is owned
// by one bake at a time (io/claim.h), temporaries are never written through planted names, cleanup
// deletes only the names a bake makes, manifests name only the files a bake writes, a resume sees a
// changed .bin, frame counts and placement files are bounded before work, and the Service refuses a
// clock or options it cannot honour.
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "io/claim.h"
#include "io/hash.h"

#include "support/bake.h"
#include "support/cli.h"
#include "support/files.h"
#include "support/opencl.h"
#include "support/shared_assets.h"

#include <crowdskin/crowdskin.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <functional>
#include <map>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << "expected '" << (part) << "' in: " << (text)

void write_text(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }
json manifest(const std::string& dir, const std::string& name = "manifest.json") { return json::parse(cs::test::read_file(dir + "/" + name)); }
const std::string kBake = "bake synthetic:300,6,4 -q --frames 0:4 --out ";

// Every file under `dir` (relative names, dot files included) with its bytes.
std::map<std::string, std::string> tree(const std::string& dir) {
  std::map<std::string, std::string> t;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() || e.is_symlink()) t[fs::relative(e.path(), dir).string()] = e.is_symlink() ? "->" + fs::read_symlink(e.path()).string() : cs::test::read_file(e.path().string());
  return t;
}

TEST(DirectoryClaim, OneJobAtATimeItsPartsOnceEach) {
  const auto dir = cs::test::temp_dir("claim");
  {
    const cs::io::DirectoryClaim a0(dir, "job-a", "shard-0-of-2");
    const cs::io::DirectoryClaim a1(dir, "job-a", "shard-1-of-2");  // a shard of the same bake joins
    try {
      const cs::io::DirectoryClaim b(dir, "job-b", "shard-0-of-1");
      ADD_FAILURE() << "a bake of other settings claimed a directory in use";
    } catch (const cs::io::DirectoryBusy& e) {
      EXPECT_HAS(e.what(), dir + ": another bake is writing into this directory");
    }
    try {
      const cs::io::DirectoryClaim again(dir, "job-a", "shard-1-of-2");
      ADD_FAILURE() << "the same shard claimed twice";
    } catch (const cs::io::DirectoryBusy& e) {
      EXPECT_HAS(e.what(), "shard-1-of-2 of this bake is already running");
    }
  }
  const cs::io::DirectoryClaim b(dir, "job-b", "shard-0-of-1");  // free again once released
  fs::remove_all(dir);
}

// A bake refused because the directory is in use writes and deletes nothing there.
TEST(OutDir, ABakeIntoADirectoryInUseIsRefusedAndTouchesNothing) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("outdir-busy");
  write_text(dir + "/frame_000001.bin.tmp", "an interrupted temporary of whoever holds the directory");
  const auto before = tree(dir);
  {
    const cs::io::DirectoryClaim other(dir, "another-bake", "shard-0-of-1");
    const auto r = cs::test::run(kBake + dir);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_HAS(r.out, dir + ": another bake is writing into this directory");
  }
  auto after = tree(dir);
  after.erase(".crowdskin.lock");  // the holder's lock files
  after.erase(".crowdskin.shard-0-of-1.lock");
  auto expect = before;
  EXPECT_EQ(after, expect);
  fs::remove_all(dir);
}

// The report's case: two bakes of different settings started into one --out at once. One bakes, the
// other is refused; the manifest's every frame is the file it lists (checksum), never the other's.
TEST(OutDir, TwoBakesStartedTogetherOneWinsAndItsManifestHoldsItsOwnFrames) {
  CROWDSKIN_REQUIRE_OPENCL();
  for (int round = 0; round < 3; ++round) {
    const auto dir = cs::test::temp_dir("outdir-race-" + std::to_string(round));
    auto spawn = [&](const char* seed) {
      const pid_t pid = fork();
      if (pid == 0) {
        const int null = ::open("/dev/null", O_WRONLY);
        ::dup2(null, 1);
        ::dup2(null, 2);
        execl(CROWDSKIN_BINARY, CROWDSKIN_BINARY, "bake", "synthetic:2000,12,4", "--instances", "4", "--frames", "0:8", "-q", "--seed", seed, "--out",
              dir.c_str(), static_cast<char*>(nullptr));
        _exit(127);
      }
      return pid;
    };
    const pid_t a = spawn("1"), b = spawn("2");
    int sa = 0, sb = 0;
    waitpid(a, &sa, 0);
    waitpid(b, &sb, 0);
    const int ca = WEXITSTATUS(sa), cb = WEXITSTATUS(sb);
    EXPECT_TRUE((ca == 0 && cb == 2) || (ca == 2 && cb == 0)) << "exit codes " << ca << " and " << cb;
    const json m = manifest(dir);
    EXPECT_EQ(m["frames"].size(), 8u);
    for (const auto& fr : m["frames"]) EXPECT_EQ(cs::io::hash_file(dir + "/" + fr["file"].get<std::string>()), fr["xxh3"]) << fr["file"];
    fs::remove_all(dir);
  }
}

TEST(OutDir, APlantedSymlinkAtATemporaryNameIsNotWrittenThrough) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto root = cs::test::temp_dir("outdir-symlink");
  const std::string dir = root + "/out", victim = root + "/victim";
  fs::create_directories(dir);
  write_text(victim, "VICTIM");
  for (const char* name : {"topology.bin.tmp0-of-1", "frame_000000.bin.tmp", "frame_000002.bin.tmp", "manifest.json.tmp"})
    fs::create_symlink(victim, dir + "/" + name);
  for (const char* format : {"raw", "vat"}) {
    if (std::string(format) == "vat") {
      fs::remove_all(dir);
      fs::create_directories(dir);
      for (const char* name : {"vat_position_000000.exr.tmp", "vat_normal_000000.png.tmp", "vat_mesh.glb.tmp0-of-1"}) fs::create_symlink(victim, dir + "/" + name);
    }
    const auto r = cs::test::run(kBake + dir + " --format " + format);
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_EQ(cs::test::read_file(victim), "VICTIM") << format;
    for (const auto& e : fs::directory_iterator(dir)) EXPECT_FALSE(e.is_symlink()) << e.path() << " is still a planted symlink";
  }
  fs::remove_all(root);
}

TEST(OutDir, CleanupDeletesOnlyTheNamesTheBakeMakes) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("outdir-cleanup");
  const std::vector<std::string> theirs = {"frame_000001.tmpl", "notes.tmp", "frame_000001.bin.tmp7", "frame_000009.bin.tmp", "x.tmp0-of-1"};
  for (const auto& n : theirs) write_text(dir + "/" + n, n);
  write_text(dir + "/frame_000001.bin.tmp", "an interrupted run's own temporary");
  const auto r = cs::test::run(kBake + dir);
  ASSERT_EQ(r.code, 0) << r.out;
  for (const auto& n : theirs) EXPECT_EQ(cs::test::read_file(dir + "/" + n), n) << n << " was not the bake's to delete";
  EXPECT_FALSE(fs::exists(dir + "/frame_000001.bin.tmp"));
  fs::remove_all(dir);
}

// Manifests name only the files a bake writes, with the manifest's name in every error.
TEST(OutDir, ForgedManifestsAreRefusedByMergeAndResume) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("outdir-forged");
  for (const char* shard : {"0/2", "1/2"}) ASSERT_EQ(cs::test::run(kBake + dir + " --shard " + shard).code, 0);
  ASSERT_EQ(cs::test::run("bake --merge " + dir).code, 0);
  const std::string m0 = dir + "/manifest.shard-0-of-2.json";
  const std::string saved = cs::test::read_file(m0);
  auto forge = [&](const std::function<void(json&)>& edit) {
    json m = json::parse(saved);
    edit(m);
    write_text(m0, m.dump());
    return cs::test::run("bake --merge " + dir);
  };
  auto r = forge([](json& m) { m["frames"][0]["file"] = "/etc/passwd"; });
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, m0 + ": not a manifest crowdskin wrote: frame 0 names \"/etc/passwd\", not frame_000000.bin");
  r = forge([&](json& m) { m["frames"][0]["file"] = m["frames"][1]["file"], m["frames"][0]["bytes"] = m["frames"][1]["bytes"], m["frames"][0]["xxh3"] = m["frames"][1]["xxh3"]; });
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, "frame 0 names \"frame_000002.bin\", not frame_000000.bin");
  r = forge([](json& m) { m["topology"]["file"] = "/etc/passwd"; });
  EXPECT_HAS(r.out, "'topology' names \"/etc/passwd\", not topology.bin");
  r = forge([](json& m) { m["frames"][0]["index"] = "zero"; });
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, m0 + ": not a manifest crowdskin wrote: a frame's 'index' is not a whole number");
  r = forge([](json& m) { m["frames"] = 7; });
  EXPECT_HAS(r.out, m0 + ": not a manifest crowdskin wrote");
  // A frame's bytes changed, its size kept: the merge checks the checksum.
  write_text(m0, saved);
  std::string frame = cs::test::read_file(dir + "/frame_000000.bin");
  frame[10] = char(frame[10] ^ 1);
  write_text(dir + "/frame_000000.bin", frame);
  r = cs::test::run("bake --merge " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, "lists frame_000000.bin");
  EXPECT_HAS(r.out, "another checksum");
  // A resume whose manifest points outside: refused, not trusted (the frame is never skipped).
  json m = json::parse(saved);
  m["frames"][0]["file"] = "../elsewhere/victim.bin";
  write_text(m0, m.dump());
  r = cs::test::run(kBake + dir + " --shard 0/2");
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, m0 + ": not a manifest crowdskin wrote: frame 0 names \"../elsewhere/victim.bin\"");
  fs::remove_all(dir);
}

// A bake refused because --out holds another bake writes nothing there (it used to rewrite
// topology.bin and textures/ first); only the lock file's identity changes hands.
TEST(OutDir, ABakeRefusedForAnotherBakesManifestLeavesTheDirectoryAsItWas) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("outdir-other");
  ASSERT_EQ(cs::test::run(kBake + dir).code, 0);
  auto before = tree(dir);
  const auto r = cs::test::run(kBake + dir + " --fps 24");
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, dir + " holds a different bake");
  auto after = tree(dir);
  before.erase(".crowdskin.lock");
  after.erase(".crowdskin.lock");
  EXPECT_EQ(after, before);
  fs::remove_all(dir);
}

// The model's identity covers every file it reads: a resume after its .bin changed is another bake.
TEST(OutDir, AResumeAfterTheModelsBinChangedIsRefused) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto dir = cs::test::temp_dir("outdir-bin");
  const std::string model = dir + "/m.gltf", out = dir + "/out";
  cs::asset::save_gltf(cs::asset::make_candy_wrapper_character(), model, cs::asset::Format::kGltfSeparate);
  auto r = cs::test::run("bake " + model + " -q --frames 0:2 --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const json files = manifest(out)["model_files"];
  ASSERT_EQ(files.size(), 1u);
  EXPECT_EQ(files[0]["uri"], "m.bin");
  std::string bin = cs::test::read_file(dir + "/m.bin");
  float x = 0;
  std::memcpy(&x, bin.data(), 4);
  x += 0.25f;  // the first position moves
  std::memcpy(bin.data(), &x, 4);
  write_text(dir + "/m.bin", bin);
  r = cs::test::run("bake " + model + " -q --frames 0:2 --out " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_HAS(r.out, out + " holds a different bake (its manifest's 'model_files' differs)");
  fs::remove_all(dir);
}

TEST(OutDir, FrameCountsAreBoundedBeforeAnyListIsBuilt) {
  const auto dir = cs::test::temp_dir("outdir-frames");
  const auto t0 = std::chrono::steady_clock::now();
  auto r = cs::test::run(kBake.substr(0, kBake.find("--frames")) + "--frames 0:1073741824 --out " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, "--frames 0:1073741824 is 1073741824 frames, more than the 1048576 one bake takes");
  r = cs::test::run("bake " + cs::asset::default_model_path() + " -q --fps 1e12 --out " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, "at --fps 1e+12 is ");
  EXPECT_HAS(r.out, "frames, more than the 1048576 one bake takes; give --frames A:B");
  r = cs::test::run("bake " + cs::asset::default_model_path() + " -q --fps 1e30 --out " + dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.out.find("--frames 0:-"), std::string::npos) << r.out;
  EXPECT_HAS(r.out, "at --fps 1e+30 is ");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 60.0);
  fs::remove_all(dir);
}

TEST(OutDir, PlacementHeadersAndSizesAreCheckedInFull) {
  const auto dir = cs::test::temp_dir("outdir-placement");
  auto bake_with = [&](const std::string& csv) {
    write_text(dir + "/p.csv", csv);
    return cs::test::run(kBake + dir + "/out --placement " + dir + "/p.csv");
  };
  auto r = bake_with("m2147483648\n1\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, dir + "/p.csv: row 1: unknown column 'm2147483648'");
  EXPECT_HAS(bake_with("m4294967311\n1\n").out, "unknown column 'm4294967311'");
  EXPECT_HAS(bake_with("m01\n1\n").out, "unknown column 'm01'");
  EXPECT_HAS(bake_with("x,x,z\n1,2,3\n").out, "row 1: column 'x' appears twice");
  EXPECT_HAS(bake_with("x,z\n1," + std::string(70000, '1') + "\n").out, "row 2: a line longer than 65536 bytes");
  {  // a 300 MB JSON placement (sparse): refused from its size, not read
    const int fd = ::open((dir + "/big.json").c_str(), O_CREAT | O_WRONLY, 0600);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::ftruncate(fd, off_t(300) << 20), 0);
    ::close(fd);
    const auto big = cs::test::run(kBake + dir + "/out --placement " + dir + "/big.json");
    EXPECT_EQ(big.code, 2);
    EXPECT_HAS(big.out, dir + "/big.json: 314572800 bytes of JSON, more than 268435456; give a large crowd as CSV, which is streamed");
  }
  std::string many = "x\n";
  for (int i = 0; i <= (1 << 20); ++i) many += "0\n";
  r = bake_with(many);
  EXPECT_EQ(r.code, 2);
  EXPECT_HAS(r.out, "row 1048578: more than 1048576 instances");
  fs::remove_all(dir);
}

TEST(ServiceLimits, NonFiniteClocksAndImpossibleOptionsAreRefused) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  svc.set_time(2.0);
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
    try {
      svc.advance(bad);
      ADD_FAILURE() << "advance(" << bad << ") was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_HAS(e.what(), "does not leave a finite clock; it stays at 2.000000 s");
    }
    EXPECT_THROW(svc.set_time(bad), std::invalid_argument);
  }
  svc.set_time(std::numeric_limits<double>::max());
  EXPECT_THROW(svc.advance(std::numeric_limits<double>::max()), std::invalid_argument);  // a finite step past the largest time
  crowdskin::ServiceOptions o;
  o.memory_cap = SIZE_MAX;
  try {
    crowdskin::Service s(o);
    ADD_FAILURE() << "memory_cap SIZE_MAX accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_HAS(e.what(), "ServiceOptions: memory_cap 18446744073709551615 bytes is more than");
  }
  o.memory_cap = 0;
  o.threads = 100000;
  try {
    crowdskin::Service s(o);
    ADD_FAILURE() << "threads 100000 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_HAS(e.what(), "ServiceOptions: threads 100000 is more than 1024");
  }
}

}  // namespace
