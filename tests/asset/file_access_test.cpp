// The file-access policy (asset/file_access.h): every uri a model names resolves to a regular file
// inside its folder (or an --allow-outside folder), is checked with a stat before it is read, and
// every bufferView lies within its buffer. Each route out of the folder is a named error, for the
// loader (load_gltf: inspect, validate, run, render, the library) and the look (load_look: bake).
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/look.h"

#include "support/cli.h"
#include "support/files.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

using namespace cs;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << "expected '" << (part) << "' in: " << (text)

void write(const std::string& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

class FileAccess : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = test::temp_dir(std::string("access-") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    dir_ = root_ + "/model";
    out_ = root_ + "/outside";
    fs::create_directories(dir_);
    fs::create_directories(out_);
    asset::save_gltf(asset::make_candy_wrapper_character(), dir_ + "/base.gltf", asset::Format::kGltfSeparate);
    doc_ = json::parse(test::read_file(dir_ + "/base.gltf"));
    bin_ = test::read_file(dir_ + "/base.bin");
    write(out_ + "/victim.bin", "SECRET-VICTIM-BYTES-0123456789");
  }
  void TearDown() override { fs::remove_all(root_); }

  std::string save(const std::string& name = "m.gltf") {
    const std::string p = dir_ + "/" + name;
    write(p, doc_.dump());
    return p;
  }
  // The model with one image whose uri is `uri` (and a material using it as its base colour).
  std::string with_image(const std::string& uri) {
    doc_["images"] = json::array({{{"uri", uri}}});
    doc_["textures"] = json::array({{{"source", 0}}});
    doc_["materials"] = json::array({{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}});
    for (auto& p : doc_["meshes"][0]["primitives"]) p["material"] = 0;
    return save();
  }
  // The error of loading `path` through the loader and through the look (each must fail the same way).
  static std::string errors(const std::string& path, const asset::FileAccess& access = {}) {
    std::string out;
    asset::LoadOptions lo;
    lo.access = access;
    try {
      asset::load_gltf(path, lo);
      out += "[load_gltf loaded]";
    } catch (const asset::LoadError& e) {
      out += std::string("[load_gltf] ") + e.what();
    }
    try {
      asset::load_look(path, access);
      out += "[load_look loaded]";
    } catch (const asset::LoadError& e) {
      out += std::string("[load_look] ") + e.what();
    }
    return out;
  }

  std::string root_, dir_, out_;
  json doc_;
  std::string bin_;
};

TEST_F(FileAccess, ABufferOutsideTheFolderIsRefusedAndAllowOutsideAdmitsIt) {
  fs::rename(dir_ + "/base.bin", out_ + "/geo.bin");
  doc_["buffers"][0]["uri"] = "../outside/geo.bin";
  const std::string p = save();
  const std::string e = errors(p);
  EXPECT_HAS(e, "[load_gltf] " + p + ": buffer 0 uri '../outside/geo.bin': resolves to " + fs::canonical(out_).string() + "/geo.bin, outside the model's folder");
  EXPECT_HAS(e, "[load_look] ");
  EXPECT_HAS(e, "--allow-outside");
  EXPECT_EQ(errors(p, {{out_}}), "[load_gltf loaded][load_look loaded]");
  EXPECT_HAS(errors(p, {{root_ + "/nope"}}), "--allow-outside " + root_ + "/nope: no such folder");
}

TEST_F(FileAccess, AnImageUriOutsideTheFolderIsRefusedAtAnyDepthAndEveryEncoding) {
  const std::string up = "../../../../../../../../../../../../";
  for (const std::string& uri : {up + "etc/passwd", std::string("..%2F..%2F..%2F..%2F..%2F..%2F..%2F..%2F..%2F..%2Fetc%2Fpasswd"), std::string("../outside/victim.bin"),
                                std::string("..%2foutside%2fvictim.bin")}) {
    const std::string e = errors(with_image(uri));
    EXPECT_HAS(e, "[load_gltf] ");
    EXPECT_HAS(e, "image 0 uri '" + uri + "': resolves to ");
    EXPECT_HAS(e, "outside the model's folder");
    EXPECT_HAS(e, "[load_look] ");
  }
  EXPECT_HAS(errors(with_image("/etc/passwd")), "image 0 uri '/etc/passwd': is an absolute path");
  EXPECT_HAS(errors(with_image("%2Fetc%2Fpasswd")), "is an absolute path");
  EXPECT_HAS(errors(with_image("file:///etc/passwd")), "image 0 uri 'file:///etc/passwd': is a URL");
  EXPECT_HAS(errors(with_image("a%00b.png")), "a NUL byte");
}

TEST_F(FileAccess, ASymlinkInsideTheFolderThatPointsOutIsRefused) {
  fs::create_symlink(out_ + "/victim.bin", dir_ + "/link.png");
  EXPECT_HAS(errors(with_image("link.png")), "image 0 uri 'link.png': resolves to " + fs::canonical(out_).string() + "/victim.bin, outside the model's folder");
  fs::create_directory_symlink(out_, dir_ + "/textures");
  EXPECT_HAS(errors(with_image("textures/victim.bin")), "outside the model's folder");
  // A symlink that stays inside is followed.
  fs::copy_file(out_ + "/victim.bin", dir_ + "/real.png");
  fs::create_symlink("real.png", dir_ + "/inner.png");
  EXPECT_EQ(errors(with_image("inner.png")), "[load_gltf loaded][load_look loaded]");
}

TEST_F(FileAccess, TheWorkingDirectoryIsNeverSearched) {
  write(out_ + "/cwd_only.png", "PNG-IN-THE-WORKING-DIRECTORY");
  const std::string p = with_image("cwd_only.png");
  const fs::path was = fs::current_path();
  fs::current_path(out_);
  const std::string e = errors(p);
  fs::current_path(was);
  EXPECT_HAS(e, "[load_gltf] " + p + ": image 0 uri 'cwd_only.png': no such file (" + dir_ + "/cwd_only.png");
  EXPECT_HAS(e, "[load_look] ");
}

TEST_F(FileAccess, NonRegularAndOversizedFilesAreRefusedBeforeReading) {
  ASSERT_EQ(::mkfifo((dir_ + "/pipe.png").c_str(), 0600), 0);
  EXPECT_HAS(errors(with_image("pipe.png")), "image 0 uri 'pipe.png': resolves to " + fs::canonical(dir_).string() + "/pipe.png, which is a FIFO, not a regular file");
  fs::create_directory(dir_ + "/folder.png");
  EXPECT_HAS(errors(with_image("folder.png")), "which is a directory, not a regular file");
  // A 50 GB sparse file: refused from its size, nothing read (this would take minutes and 50 GB).
  {
    const int fd = ::open((dir_ + "/huge.bin").c_str(), O_CREAT | O_WRONLY, 0600);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::ftruncate(fd, off_t(50) << 30), 0);
    ::close(fd);
  }
  EXPECT_HAS(errors(with_image("huge.bin")), "image 0 uri 'huge.bin': " + fs::canonical(dir_).string() + "/huge.bin has 53687091200 bytes, more than the limit of 536870912 bytes");
  doc_.erase("images");
  doc_.erase("textures");
  doc_.erase("materials");
  for (auto& p : doc_["meshes"][0]["primitives"]) p.erase("material");
  doc_["buffers"][0]["uri"] = "huge.bin";
  EXPECT_HAS(errors(save()), "buffer 0 uri 'huge.bin': " + fs::canonical(dir_).string() + "/huge.bin has 53687091200 bytes, the buffer's byteLength says");
  doc_["buffers"][0]["byteLength"] = std::uint64_t(50) << 30;
  EXPECT_HAS(errors(save()), "huge.bin has 53687091200 bytes, more than the limit of 2147483648 bytes");
  doc_["buffers"][0]["uri"] = "base.bin";
  doc_["buffers"][0]["byteLength"] = bin_.size() + 4;
  EXPECT_HAS(errors(save()), "[BUFFER_BYTE_LENGTH_MISMATCH]");
}

TEST_F(FileAccess, AnImageBufferViewPastItsBufferIsRefusedBeforeAByteIsCopied) {
  const std::size_t n = doc_["bufferViews"].size();
  doc_["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", bin_.size() - 16}, {"byteLength", 60000}});
  doc_["images"] = json::array({{{"bufferView", n}, {"mimeType", "image/png"}}});
  EXPECT_HAS(errors(save()), "bufferView " + std::to_string(n) + " (offset " + std::to_string(bin_.size() - 16) + ", length 60000) runs past the end of buffer 0");
  doc_["bufferViews"][n]["byteOffset"] = std::uint64_t(1) << 34;
  doc_["bufferViews"][n]["byteLength"] = 16;
  const std::string e = errors(save());
  EXPECT_HAS(e, "[load_gltf] ");
  EXPECT_HAS(e, "(offset 17179869184, length 16) runs past the end of buffer 0");
  EXPECT_HAS(e, "[load_look] ");
  doc_["bufferViews"][n]["byteOffset"] = 0;
  doc_["images"][0]["bufferView"] = n + 5;
  EXPECT_HAS(errors(save()), "image 0: bufferView " + std::to_string(n + 5) + " does not exist");
}

TEST_F(FileAccess, CompressedOrMissingPositionsAndDanglingTexturesAreErrors) {
  const int pos = doc_["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<int>();
  doc_["accessors"][std::size_t(pos)].erase("bufferView");
  doc_["accessors"][std::size_t(pos)].erase("byteOffset");
  EXPECT_HAS(errors(save()), "mesh 0 primitive 0 POSITION (accessor " + std::to_string(pos) + "): has no data (no bufferView and no sparse values)");
  doc_["extensionsUsed"] = json::array({"KHR_draco_mesh_compression"});
  doc_["meshes"][0]["primitives"][0]["extensions"] = {{"KHR_draco_mesh_compression", {{"bufferView", 0}, {"attributes", {{"POSITION", 0}}}}}};
  EXPECT_HAS(errors(save()), "mesh 0 primitive 0: is compressed with KHR_draco_mesh_compression, which crowdskin does not decode");
  asset::save_gltf(asset::make_candy_wrapper_character(), dir_ + "/base.gltf", asset::Format::kGltfSeparate);
  doc_ = json::parse(test::read_file(dir_ + "/base.gltf"));
  fs::copy_file(out_ + "/victim.bin", dir_ + "/real.png");
  with_image("real.png");
  doc_["materials"][0]["emissiveTexture"] = {{"index", 7}};
  std::string e = errors(save());
  EXPECT_HAS(e, "[load_look] " + dir_ + "/m.gltf: material 0 emissiveTexture uses texture 7, out of range (file has 1)");
  doc_["materials"][0].erase("emissiveTexture");
  doc_["materials"][0]["occlusionTexture"] = {{"index", 3}};
  EXPECT_HAS(errors(save()), "material 0 occlusionTexture uses texture 3");
  doc_["materials"][0].erase("occlusionTexture");
  doc_["textures"][0]["sampler"] = 2;
  EXPECT_HAS(errors(save()), "texture 0 uses sampler 2, out of range (file has 0)");
}

// The route of the report end to end: a glb bake of a model whose image points out of its folder
// exits 2 naming it, writes nothing under --out, and (where strace is installed) never opens the file.
TEST_F(FileAccess, ABakeOfAModelThatReadsOutsideWritesNothingAndOpensNothingOutside) {
  const std::string p = with_image("../outside/victim.bin");
  const std::string out = root_ + "/bake";
  const auto r = test::run("bake " + p + " --format glb --frames 0:2 --out " + out + " -q");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_HAS(r.out, "image 0 uri '../outside/victim.bin': resolves to ");
  EXPECT_FALSE(fs::exists(out)) << "the bake wrote into --out before refusing the model";
  if (std::system("strace -V >/dev/null 2>&1") != 0) {
    std::printf("[  SKIPPED ] the open-file check: strace is not installed (scripts/setup.sh installs it)\n");
    return;
  }
  // LeakSanitizer cannot run under ptrace: off for the traced runs (the sanitizer pass runs them too).
  const std::string trace_env = "ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0 strace -f -qq ";
  for (const std::string& cmd : {"inspect " + p, "bake " + p + " --format glb --frames 0:2 -q --out " + out, "run " + p + " --instances 1 --frames 1"}) {
    const std::string log = root_ + "/strace.log";
    test::run(cmd, trace_env + "-e trace=open,openat,stat,newfstatat -o " + log);
    const std::string trace = test::read_file(log);
    ASSERT_FALSE(trace.empty());
    EXPECT_EQ(trace.find("victim.bin\", O_RDONLY"), std::string::npos) << cmd << " opened the file outside the model's folder:\n" << trace.substr(0, 4000);
  }
  // The check sees such an open: with the folder allowed, the same model reads the file.
  const std::string log = root_ + "/strace-allowed.log";
  const auto allowed = test::run("inspect " + p + " --allow-outside " + out_, trace_env + "-e trace=open,openat -o " + log);
  EXPECT_EQ(allowed.code, 0) << allowed.out;
  EXPECT_NE(test::read_file(log).find("victim.bin\", O_RDONLY"), std::string::npos);
}

}  // namespace
