#include "app/bake.h"

#include "app/run.h"
#include "anim/crowd.h"
#include "asset/gltf_export.h"
#include "engine/service.h"
#include "asset/bounds.h"
#include "io/json.h"
#include "asset/gltf_import.h"

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <openssl/evp.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace cs::app {

namespace fs = std::filesystem;
using nlohmann::json;

std::string sha256_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::invalid_argument(path + ": cannot be read");
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  char buf[1 << 16];
  while (f.read(buf, sizeof buf) || f.gcount() > 0) EVP_DigestUpdate(ctx, buf, std::size_t(f.gcount()));
  unsigned char md[32];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, md, &len);
  EVP_MD_CTX_free(ctx);
  std::string hex;
  char h[3];
  for (unsigned i = 0; i < len; ++i) {
    std::snprintf(h, sizeof h, "%02x", md[i]);
    hex += h;
  }
  return hex;
}

namespace {


}  // namespace

BakeResult bake(const BakeOptions& opt) {
  if (opt.shard_count == 0 || opt.shard_index >= opt.shard_count)
    throw std::invalid_argument("--shard " + std::to_string(opt.shard_index) + "/" + std::to_string(opt.shard_count) + ": I must be below N");
  if (!(opt.fps > 0) || !std::isfinite(opt.fps)) throw std::invalid_argument("--fps must be a positive number");
  if (!std::isfinite(opt.time)) throw std::invalid_argument("--time must be finite");
  if (opt.out_dir.empty()) throw std::invalid_argument("bake needs --out DIR");
  if (opt.glb && opt.vertex_format != skin::Format::kF32)
    throw std::invalid_argument(std::string("--vertex-format ") + skin::format_name(opt.vertex_format) +
                                " needs --format raw: glTF vertex attributes cannot be half floats or octahedral normals");
  const asset::Character c = asset::load_model(opt.model);
  const int clip = asset::find_clip(c, opt.clip);
  const double clip_end = clip >= 0 ? c.clips[std::size_t(clip)].end : 0.0;
  std::int64_t fb = opt.frame_begin, fe = opt.frame_end;
  if (fe < 0) fe = std::int64_t(std::floor(std::max(0.0, clip_end - opt.time) * opt.fps + 1e-9)) + 1;
  if (fb < 0 || fe <= fb) throw std::invalid_argument("--frames " + std::to_string(fb) + ":" + std::to_string(fe) + " is an empty or negative range");
  const bool synthetic = opt.model.rfind("synthetic:", 0) == 0;
  const std::string sha = synthetic ? "" : sha256_file(opt.model);

  std::error_code ec;
  fs::create_directories(opt.out_dir, ec);
  if (!fs::is_directory(opt.out_dir, ec)) throw io::WriteError(opt.out_dir + ": cannot be created" + (ec ? ": " + ec.message() : ""));

  // The crowd: instance 0 is the model exactly as its file animates it when there is one instance.
  crowdskin::ServiceOptions so;
  so.device = opt.device;
  so.devices = split_devices(opt.device);
  so.tangents = c.has_tangents() && opt.vertex_format == skin::Format::kF32;  // the packed formats carry none
  so.format = opt.vertex_format;
  crowdskin::Service svc(so);
  const int ch = crowdskin::add_character(svc, c);
  const bool vary = opt.instances > 1;
  auto specs = anim::varied_instances(c, opt.instances, opt.seed, vary, vary && opt.method == skin::Method::kDlbScale);
  const double spacing = 1.2 * std::max(1e-3, asset::bounds_of(c.mesh.positions).diagonal());
  const auto side = std::uint32_t(std::ceil(std::sqrt(double(opt.instances))));
  json instances = json::array();
  for (std::uint32_t i = 0; i < opt.instances; ++i) {
    auto& s = specs[i];
    s.clip = clip;
    if (vary) s.root = glm::translate(glm::dmat4(1.0), glm::dvec3(double(i % side) * spacing, 0.0, double(i / side) * spacing));
    json root = json::array();
    for (int col = 0; col < 4; ++col)
      for (int r = 0; r < 4; ++r) root.push_back(float(s.root[col][r]));
    instances.push_back({{"clip", clip}, {"time_offset", s.time_offset}, {"speed", s.speed}, {"loop", vary}, {"root", root}});
  }
  add_instances(svc, ch, specs);
  json parts = json::array();
  for (const auto& p : c.parts)
    parts.push_back({{"node", p.node}, {"mesh", p.mesh}, {"primitive", p.primitive}, {"vertex_offset", p.vertex_offset}, {"vertex_count", p.vertex_count}});
  // Each vertex's words, in order (kernels/abi.h): f32 position, normal (tangent); oct16 an f32
  // position and one word of two snorm16 octahedral coordinates; f16 six halves, two per word.
  const bool half = opt.vertex_format == skin::Format::kF16, oct = opt.vertex_format == skin::Format::kOct16;
  json streams = json::array({{{"name", "position"}, {"type", half ? "float16" : "float32"}, {"components", 3}},
                              {{"name", "normal"}, {"type", oct ? "oct16" : half ? "float16" : "float32"}, {"components", oct ? 2 : 3}}});
  if (so.tangents) streams.push_back({{"name", "tangent"}, {"type", "float32"}, {"components", 4}});
  json header = {{"format", opt.glb ? "crowdskin-bake-glb" : "crowdskin-bake-raw"},
                 {"schema_version", io::kJsonSchemaVersion},
                 {"model", opt.model},
                 {"model_sha256", sha},
                 {"method", skin::method_name(opt.method)},
                 {"fps", opt.fps},
                 {"time", opt.time},
                 {"clip", clip >= 0 ? json(c.clips[std::size_t(clip)].name) : json(nullptr)},
                 {"frame_range", {fb, fe}},
                 {"shard", {opt.shard_index, opt.shard_count}},
                 {"vertex_count", svc.vertex_count(ch)},
                 {"vertex_format", skin::format_name(opt.vertex_format)},
                 {"vertex_bytes", svc.stream_floats() * 4},
                 {"instances", instances},
                 {"parts", parts},
                 {"streams", streams}};
  const std::string manifest_name = opt.shard_count == 1 ? "manifest.json"
                                                         : "manifest.shard-" + std::to_string(opt.shard_index) + "-of-" + std::to_string(opt.shard_count) + ".json";
  const fs::path manifest_path = fs::path(opt.out_dir) / manifest_name;
  const std::size_t frame_bytes = std::size_t(opt.instances) * svc.vertex_count(ch) * svc.stream_floats() * sizeof(float);

  // An interrupted run can leave a partly written temporary file: remove those first.
  for (const auto& e : fs::directory_iterator(opt.out_dir, ec)) {
    const std::string n = e.path().filename().string();
    if ((n.rfind("frame_", 0) == 0 || n.rfind("manifest", 0) == 0) && e.path().extension() == ".tmp") fs::remove(e.path(), ec);
  }
  // Resume: keep the frames an earlier run of the same bake completed.
  std::map<std::int64_t, json> done;
  if (fs::is_regular_file(manifest_path, ec)) {
    json old;
    try {
      std::ifstream f(manifest_path);
      old = json::parse(f);
    } catch (const std::exception& e) {
      throw std::invalid_argument(manifest_path.string() + ": unreadable manifest (" + e.what() + "); remove it to start over");
    }
    if (!old.contains("vertex_format")) old["vertex_format"] = "f32";  // manifests written before the option
    if (!old.contains("schema_version") && old.value("version", 0) == 1) {  // the same manifest, before JSON versions
      old["schema_version"] = io::kJsonSchemaVersion;
      old.erase("version");
    }
    for (const char* k : {"format", "schema_version", "model_sha256", "method", "fps", "time", "clip", "instances", "vertex_count", "frame_range",
                          "vertex_format"})
      if (old.value(k, json()) != header[k])
        throw std::invalid_argument(opt.out_dir + " holds a different bake (its manifest's '" + std::string(k) +
                                    "' differs); use another --out directory or remove it");
    for (const auto& fr : old.value("frames", json::array())) {
      const fs::path p = fs::path(opt.out_dir) / fr.at("file").get<std::string>();
      if (fs::is_regular_file(p, ec) && fs::file_size(p, ec) == fr.at("bytes").get<std::size_t>()) done[fr.at("index").get<std::int64_t>()] = fr;
    }
  }

  std::vector<std::int64_t> todo;
  for (std::int64_t f = fb + opt.shard_index; f < fe; f += opt.shard_count) todo.push_back(f);
  BakeResult res;
  res.manifest = manifest_path.string();
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t k = 0;
  auto write_manifest = [&] {
    json m = header;
    m["device"] = svc.device().name;
    json frames = json::array();
    for (const auto& [idx, fr] : done) frames.push_back(fr);
    m["frames"] = frames;
    const std::string text = m.dump(1);
    io::write_file(manifest_path, text.data(), text.size());
  };
  for (std::int64_t f : todo) {
    ++k;
    if (done.count(f)) {
      ++res.frames_skipped;
      continue;
    }
    const double t = opt.time + double(f) / opt.fps;
    svc.set_time(t);
    svc.skin(opt.method);
    svc.finish();
    char name[64];
    std::snprintf(name, sizeof name, "frame_%06lld.%s", static_cast<long long>(f), opt.glb ? "glb" : "bin");
    const fs::path path = fs::path(opt.out_dir) / name;
    const std::size_t per = std::size_t(svc.vertex_count(ch)) * svc.stream_floats();
    json bounds = json::array();
    std::vector<const float*> inst_ptr;
    for (std::uint32_t i = 0; i < opt.instances; ++i) {
      const auto b = svc.bounds(int(i));
      bounds.push_back({b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]});
      inst_ptr.push_back(svc.vertices(int(i)));
    }
    std::size_t bytes = 0;
    if (opt.glb) {
      asset::save_static_meshes(c, inst_ptr, svc.stream_floats(), path.string());
      bytes = fs::file_size(path, ec);
    } else {
      std::vector<float> buf(per * opt.instances);
      for (std::uint32_t i = 0; i < opt.instances; ++i) std::memcpy(buf.data() + per * i, inst_ptr[i], per * sizeof(float));
      io::write_file(path, buf.data(), buf.size() * sizeof(float));
      bytes = frame_bytes;
    }
    done[f] = {{"index", f}, {"time", t}, {"file", name}, {"bytes", bytes}, {"bounds", bounds}};
    write_manifest();
    ++res.frames_written;
    if (opt.progress) {
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double eta = res.frames_written ? el / res.frames_written * double(todo.size() - k) : 0;
      const int width = 30, fill = int(width * double(k) / double(todo.size()));
      std::fprintf(stderr, "\r[%s%s] %zu/%zu frames  ETA %.1f s   ", std::string(std::size_t(fill), '#').c_str(),
                   std::string(std::size_t(width - fill), '.').c_str(), k, todo.size(), eta);
    }
  }
  if (res.frames_written == 0) write_manifest();
  if (opt.progress) std::fprintf(stderr, "\n");
  return res;
}

}  // namespace cs::app
