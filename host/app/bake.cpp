#include "app/bake.h"

#include "app/placement.h"
#include "app/run.h"
#include "app/options.h"
#include "app/vat.h"
#include "anim/crowd.h"
#include "asset/bounds.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/look.h"
#include "engine/service.h"
#include "io/bytes.h"
#include "io/claim.h"
#include "io/hash.h"
#include "io/json.h"
#include "io/write.h"

#include <crowdskin/crowdskin.h>

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <openssl/evp.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <iomanip>
#include <iterator>
#include <map>
#include <set>
#include <sys/wait.h>
#include <unistd.h>

namespace cs::app {

namespace fs = std::filesystem;
using nlohmann::json;

const char* bake_format_name(BakeFormat f) {
  switch (f) {
    case BakeFormat::kRaw: return "raw";
    case BakeFormat::kGlb: return "glb";
    case BakeFormat::kUsd: return "usd";
    case BakeFormat::kVat: return "vat";
  }
  return "?";
}

BakeFormat parse_bake_format(const std::string& s) {
  for (BakeFormat f : {BakeFormat::kRaw, BakeFormat::kGlb, BakeFormat::kUsd, BakeFormat::kVat})
    if (s == bake_format_name(f)) return f;
  throw std::invalid_argument("--format '" + s + "': one of raw, glb, usd, vat");
}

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

std::string usd_exporter_path() {
  if (const char* e = std::getenv("CROWDSKIN_USD_EXPORTER"); e && *e) return e;
  std::error_code ec;
  const fs::path installed = fs::path(crowdskin::assets_dir()).parent_path() / "crowdskin_usd.py";
  if (fs::is_regular_file(installed, ec)) return installed.string();
  return std::string(CROWDSKIN_SOURCE_DIR) + "/scripts/crowdskin_usd.py";
}

namespace {

// The keys two manifests of the same bake agree on (a resume and a merge check them).
const char* const kIdentity[] = {"format", "schema_version", "model_sha256", "model_files", "method", "fps", "time", "clip", "instances",
                                 "vertex_count", "frame_range", "vertex_format"};

std::string manifest_name(std::uint32_t i, std::uint32_t n) {
  return n == 1 ? "manifest.json" : "manifest.shard-" + std::to_string(i) + "-of-" + std::to_string(n) + ".json";
}

std::string frame_file(std::int64_t f, const char* ext) {
  char name[64];
  std::snprintf(name, sizeof name, "frame_%06lld.%s", static_cast<long long>(f), ext);
  return name;
}

std::string vat_page_file(const char* stream, std::int64_t first, const char* ext) {
  char name[80];
  std::snprintf(name, sizeof name, "vat_%s_%06lld.%s", stream, static_cast<long long>(first), ext);
  return name;
}

// Every file name and value a manifest gives that a resume, a merge or the USD exporter uses: the
// names are exactly those a bake makes (frame_<index>, the page files of its index, topology.bin,
// textures/image_<k>.<ext>, vat_mesh.glb), so a manifest can point at nothing outside its directory
// nor at another frame's file; the numbers and strings have their types. Throws a json exception
// (read_manifest names the manifest).
void check_manifest(const json& m) {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  auto whole = [&](const json& v, const std::string& what) {
    if (!v.is_number_integer()) fail(what + " is not a whole number");
    return v.get<std::int64_t>();
  };
  auto file = [&](const json& e, const std::string& expect, const std::string& what) {
    if (!e.is_object() || !e.at("file").is_string() || e.at("file").get<std::string>() != expect)
      fail(what + " names " + (e.is_object() && e.contains("file") ? e["file"].dump() : std::string("no file")) + ", not " + expect);
    if (!e.at("bytes").is_number_unsigned()) fail(what + ": 'bytes' is not a whole number");
    if (e.contains("xxh3") && !e["xxh3"].is_string()) fail(what + ": 'xxh3' is not a string");
  };
  const std::string format = m.at("format").get<std::string>();
  const bool vat = format == "crowdskin-bake-vat";
  const char* ext = format == "crowdskin-bake-glb" ? "glb" : "bin";
  const auto& range = m.at("frame_range");
  if (!range.is_array() || range.size() != 2) fail("'frame_range' is not [A, B]");
  whole(range[0], "frame_range[0]");
  whole(range[1], "frame_range[1]");
  if (m.contains("topology")) file(m["topology"], "topology.bin", "'topology'");
  for (const auto& mat : m.value("materials", json::array()))
    for (const char* k : {"base_color_texture", "normal_texture"}) {
      const json& t = mat.value(k, json());
      if (t.is_null()) continue;
      const std::string s = t.is_string() ? t.get<std::string>() : "";
      std::size_t i = 0;
      char tail[8] = {};
      if (std::sscanf(s.c_str(), "textures/image_%zu.%7s", &i, tail) != 2 || s != "textures/image_" + std::to_string(i) + "." + tail ||
          !std::set<std::string>{"png", "jpg", "webp", "ktx2", "bin"}.count(tail))
        fail(std::string("a material's '") + k + "' is " + t.dump() + ", not textures/image_<k>.<png|jpg|webp|ktx2|bin>");
    }
  for (const auto& fr : m.at("frames")) {
    const std::int64_t f = whole(fr.at("index"), "a frame's 'index'");
    if (vat) whole(fr.at("page"), "frame " + std::to_string(f) + "'s 'page'");
    else file(fr, frame_file(f, ext), "frame " + std::to_string(f));
  }
  if (vat && m.at("vat").at("mesh") != "vat_mesh.glb") fail("'vat.mesh' is " + m["vat"]["mesh"].dump() + ", not vat_mesh.glb");
  for (const auto& pg : m.value("pages", json::array())) {
    const std::int64_t first = whole(pg.at("index"), "a page's 'index'");
    const auto& files = pg.at("files");
    if (!files.is_array() || files.size() != 4) fail("page " + std::to_string(first) + " does not list its four files");
    const std::string expect[4] = {vat_page_file("position", first, "exr"), vat_page_file("position", first, "png"), vat_page_file("normal", first, "exr"),
                                   vat_page_file("normal", first, "png")};
    for (std::size_t k = 0; k < 4; ++k) file(files[k], expect[k], "page " + std::to_string(first) + " file " + std::to_string(k));
  }
}

json read_manifest(const fs::path& p) {
  json m;
  try {
    std::ifstream f(p);
    m = json::parse(f);
  } catch (const std::exception& e) {
    throw std::invalid_argument(p.string() + ": unreadable manifest (" + e.what() + "); remove it to start over");
  }
  try {
    check_manifest(m);
  } catch (const std::exception& e) {
    throw std::invalid_argument(p.string() + ": not a manifest crowdskin wrote: " + e.what() + "; remove it to start over");
  }
  return m;
}

// Streamed into the file: a large crowd's manifest is tens of MB of text, not built as a string first.
void write_json(const fs::path& p, const json& j, const std::string& tmp_suffix = ".tmp") {
  io::write_file(p, [&](std::ostream& os) { os << std::setw(1) << j; }, tmp_suffix);
}

// A file a manifest lists as done: its name, size and XXH3 checksum ("" in manifests from before
// checksums).
struct Listed {
  std::string file;
  std::uint64_t bytes;
  std::string xxh3;
};
Listed listed(const json& e) { return {e.at("file").get<std::string>(), e.at("bytes").get<std::uint64_t>(), e.value("xxh3", std::string())}; }

// Every file a manifest lists as done: frames (raw, glb, usd) or VAT pages' files.
std::vector<Listed> listed_files(const json& m) {
  std::vector<Listed> out;
  for (const auto& p : m.value("pages", json::array()))
    for (const auto& f : p.at("files")) out.push_back(listed(f));
  if (!m.contains("pages"))
    for (const auto& fr : m.value("frames", json::array())) out.push_back(listed(fr));
  return out;
}

// Whether a listed file is there with its size (a merge's check).
bool present(const fs::path& dir, const Listed& f) {
  std::error_code ec;
  const fs::path p = dir / f.file;
  return fs::is_regular_file(fs::symlink_status(p, ec)) && fs::file_size(p, ec) == f.bytes;  // a symlink is not a frame the bake wrote
}
// Whether it is there with its size and its checksum (a resume's check: a frame that fails it, or
// that has no checksum, is baked again).
bool intact(const fs::path& dir, const Listed& f) { return present(dir, f) && !f.xxh3.empty() && io::hash_file(dir / f.file) == f.xxh3; }

// Runs a program (no shell) and returns its exit status; -1 when it cannot be started.
int run_program(const std::vector<std::string>& args) {
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execvp(argv[0], argv.data());
    std::fprintf(stderr, "crowdskin: cannot start %s: %s\n", argv[0], std::strerror(errno));
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

// The USD exporter on a manifest: its frames' layers, and with `root` the root layer over all of them.
void export_usd(const std::string& python, const fs::path& manifest, bool root, ProgressMode progress) {
  std::vector<std::string> args = {python, usd_exporter_path(), "--manifest", manifest.string(), "--progress",
                                   progress == ProgressMode::kOff ? "off" : progress == ProgressMode::kBar ? "bar" : "lines"};
  if (root) args.push_back("--root");
  const int rc = run_program(args);
  if (rc == 3) throw io::WriteError(manifest.parent_path().string() + ": the USD exporter could not write its layers (see above)");
  if (rc == 4)
    throw std::invalid_argument("bake --format usd needs Pixar's USD for Python ('" + python +
                                " -m pip install usd-core numpy'), or CROWDSKIN_PYTHON naming an interpreter that has it");
  if (rc != 0)
    throw std::invalid_argument("the USD exporter (" + python + " " + usd_exporter_path() + ") failed with exit status " + std::to_string(rc));
}

// The bake's shared files: triangles and UVs (topology.bin) and the source's images (textures/).
// Written by every shard, each through its own temporary name; the same bytes every time.
json write_shared(const asset::Character& c, const asset::Look& look, const fs::path& dir, const std::string& tmp_suffix) {
  std::vector<unsigned char> bin(c.indices.size() * 4 + c.mesh.uvs.size() * 8);
  if (!c.indices.empty()) std::memcpy(bin.data(), c.indices.data(), c.indices.size() * 4);  // a synthetic model has none: memcpy of null is UB
  for (std::size_t v = 0; v < c.mesh.uvs.size(); ++v) std::memcpy(bin.data() + c.indices.size() * 4 + v * 8, &c.mesh.uvs[v], 8);
  io::write_file(dir / "topology.bin", bin.data(), bin.size(), tmp_suffix);
  json topo = {{"file", "topology.bin"},
               {"bytes", bin.size()},
               {"indices", {{"offset", 0}, {"count", c.indices.size()}, {"type", "uint32"}}},
               {"uvs", c.mesh.uvs.empty() ? json(nullptr) : json({{"offset", c.indices.size() * 4}, {"count", c.mesh.uvs.size()}, {"type", "float32"}, {"components", 2}})}};
  std::vector<std::string> image_files;
  if (!look.images.empty()) {
    std::error_code ec;
    fs::create_directories(dir / "textures", ec);
  }
  for (std::size_t i = 0; i < look.images.size(); ++i) {
    const auto& im = look.images[i];
    const std::string name = "textures/image_" + std::to_string(i) + "." + im.extension();
    io::write_file(dir / name, im.bytes.data(), im.bytes.size(), tmp_suffix);
    image_files.push_back(name);
  }
  json materials = json::array();
  for (const auto& m : look.materials)
    materials.push_back({{"name", m.name},
                         {"base_color", m.base_color},
                         {"metallic", m.metallic},
                         {"roughness", m.roughness},
                         {"emissive", m.emissive},
                         {"double_sided", m.double_sided},
                         {"alpha_mode", m.alpha_mode},
                         {"alpha_cutoff", m.alpha_cutoff},
                         {"base_color_texture", m.base_color_image >= 0 ? json(image_files[std::size_t(m.base_color_image)]) : json(nullptr)},
                         {"normal_texture", m.normal_image >= 0 ? json(image_files[std::size_t(m.normal_image)]) : json(nullptr)}});
  return {{"topology", topo}, {"materials", materials}};
}

// The crowd: the placement file's instances, else a grid of --instances (seeded variety).
std::vector<crowdskin::InstanceDesc> crowd_of(const asset::Character& c, const BakeOptions& opt, int clip) {
  if (!opt.placement.empty()) {
    const auto rows = load_placement(opt.placement);
    if (opt.instances_given && rows.size() != opt.instances)
      throw std::invalid_argument("--instances " + std::to_string(opt.instances) + " but " + opt.placement + " places " +
                                  std::to_string(rows.size()) + " instances: give one or the other");
    std::vector<crowdskin::InstanceDesc> descs(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      auto& d = descs[i];
      if (rows[i].clip.empty()) {
        d.clip = clip;
      } else {
        try {
          d.clip = asset::find_clip(c, rows[i].clip);
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument(opt.placement + ": instance " + std::to_string(i) + ": " + e.what());
        }
      }
      d.time_offset = rows[i].time_offset;
      d.speed = rows[i].speed;
      d.loop = true;
      d.root = crowdskin::Mat4::from(rows[i].root);
    }
    return descs;
  }
  const bool vary = opt.instances > 1;
  auto descs = anim::varied_descs(c, 0, opt.instances, opt.seed, vary, vary && opt.method == skin::Method::kDlbScale);
  const double spacing = 1.2 * std::max(1e-3, asset::bounds_of(c.mesh.positions).diagonal());
  const auto side = std::uint32_t(std::ceil(std::sqrt(double(opt.instances))));
  if (vary && !(spacing * side < 1e7))
    throw std::invalid_argument(opt.model + ": its rest mesh spans " + std::to_string(spacing / 1.2) + " units: a grid of " + std::to_string(opt.instances) +
                                " instances would reach beyond 1e7, where float has no precision left; place them with --placement");
  for (std::uint32_t i = 0; i < opt.instances; ++i) {
    descs[i].clip = clip;
    if (vary) descs[i].root = crowdskin::Mat4::from(glm::translate(glm::dmat4(1.0), glm::dvec3(double(i % side) * spacing, 0.0, double(i / side) * spacing)));
  }
  return descs;
}

// Throws for the first skinned float of an instance that is not finite (finite input whose transforms
// overflow float: the README promises no NaN or Inf in the output, so such a frame is refused, not
// written), naming the frame, the instance and the vertex. Called once a scan found one.
[[noreturn]] void refuse_non_finite(const float* v, std::size_t floats, std::size_t stride, std::int64_t frame, double t, std::uint32_t instance) {
  std::size_t k = 0;
  while (k + 1 < floats && std::isfinite(v[k])) ++k;
  char at[160];
  std::snprintf(at, sizeof at, "frame %lld (%.6g s), instance %u, vertex %zu: the skinned %s is %s", static_cast<long long>(frame), t, instance,
                k / stride, k % stride < 3 ? "position" : k % stride < 6 ? "normal" : "tangent", std::isnan(v[k]) ? "NaN" : "infinite");
  throw std::invalid_argument(std::string(at) + "; the model's transforms (or the placement) overflow float precision at this size; the frame is not written");
}

// Whether a float is Inf or NaN, from its bits (all exponent bits set): an integer test, so that a
// loop OR-ing it vectorises (a float accumulation would not: its order is fixed).
inline std::uint32_t non_finite(float x) {
  std::uint32_t b;
  std::memcpy(&b, &x, 4);
  return (b & 0x7f800000u) == 0x7f800000u;
}

// An f32 instance's position bounds, and whether all its floats are finite.
bool scan_f32(const float* v, std::size_t vertices, std::size_t stride, float lo[3], float hi[3]) {
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = v[a];
  for (std::size_t k = 0; k < vertices; ++k)
    for (std::size_t a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], v[k * stride + a]);
      hi[a] = std::max(hi[a], v[k * stride + a]);
    }
  std::uint32_t bad = 0;
  for (std::size_t k = 0; k < vertices * stride; ++k) bad |= non_finite(v[k]);
  return bad == 0;
}

// One VAT page being built: positions and normals of its frames, row-major RGB, and the manifest
// entries of its frames (listed once the page is written).
struct VatPage {
  std::int64_t first{-1};
  std::vector<json> entries;    // one per frame packed so far
  std::vector<float> pos, nrm;  // kept between pages: no allocation (and page faults) per page
  std::vector<std::uint16_t> q_pos, q_nrm;  // the PNG codes, filled by the writer
  std::uint32_t rows{0};
  float lo[3]{}, hi[3]{};
};

// Writes a page's four files (EXR and 16-bit PNG, positions and normals); returns the manifest's
// "files" of the page.
json write_vat_page(const fs::path& dir, const VatLayout& layout, VatPage& page, const BakeOptions& opt) {
  const std::size_t n = std::size_t(page.rows) * layout.width * 3;
  auto stream_files = [&](bool is_pos) {
    const char* stream = is_pos ? "position" : "normal";
    const float* data = is_pos ? page.pos.data() : page.nrm.data();
    const std::string exr = vat_page_file(stream, page.first, "exr"), png = vat_page_file(stream, page.first, "png");
    write_exr_rgb(dir / exr, layout.width, page.rows, data, opt.vat_half);
    float lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
    if (is_pos)
      for (int a = 0; a < 3; ++a) lo[a] = page.lo[a], hi[a] = page.hi[a];
    std::vector<std::uint16_t>& q = is_pos ? page.q_pos : page.q_nrm;
    q.resize(n);
    const double scale[3] = {unorm16_scale(lo[0], hi[0]), unorm16_scale(lo[1], hi[1]), unorm16_scale(lo[2], hi[2])};
    for (std::size_t x = 0; x < n; x += 3)
      for (std::size_t a = 0; a < 3; ++a) q[x + a] = unorm16(data[x + a], lo[a], scale[a]);
    write_png16_rgb(dir / png, layout.width, page.rows, q.data(), opt.vat_png_level);
    std::error_code ec;
    return json::array({{{"file", exr}, {"bytes", fs::file_size(dir / exr, ec)}, {"xxh3", io::hash_file(dir / exr)}, {"stream", stream},
                         {"encoding", opt.vat_half ? "exr-half" : "exr-float"}},
                        {{"file", png}, {"bytes", fs::file_size(dir / png, ec)}, {"xxh3", io::hash_file(dir / png)}, {"stream", stream}, {"encoding", "png16"}}});
  };
  // The two streams on two threads: libpng's CRC and zlib's Adler-32 make a PNG slower to write
  // than the disk takes it.
  auto normals = std::async(std::launch::async, stream_files, false);
  json files = stream_files(true);
  for (auto& f : normals.get()) files.push_back(f);
  return files;
}

// The bake's frames [A, B): --frames as given, else the clip from --time to its end at --fps;
// check_frame_span's limit either way, checked in double before any count is made an integer.
std::pair<std::int64_t, std::int64_t> frame_span(const BakeOptions& opt, const asset::Character& c, int clip) {
  if (opt.frame_end >= 0) {
    check_frame_span(opt.frame_begin, opt.frame_end, "--frames " + std::to_string(opt.frame_begin) + ":" + std::to_string(opt.frame_end));
    return {opt.frame_begin, opt.frame_end};
  }
  const double end = clip >= 0 ? c.clips[std::size_t(clip)].end : 0.0;
  const double n = std::floor(std::max(0.0, end - opt.time) * opt.fps + 1e-9) + 1;
  char what[160];
  std::snprintf(what, sizeof what, "the clip (%.6g s) from --time %.6g at --fps %.6g", end, opt.time, opt.fps);
  if (!(n <= double(kMaxBakeFrames)))
    throw std::invalid_argument(std::string(what) + " is " + (std::isfinite(n) ? std::to_string(n).substr(0, std::to_string(n).find('.')) : "infinitely many") +
                                " frames, more than the " + std::to_string(kMaxBakeFrames) + " one bake takes; give --frames A:B");
  check_frame_span(opt.frame_begin, std::int64_t(n), what);
  return {opt.frame_begin, std::int64_t(n)};
}

// The model's other files (buffers, images) by their uris and SHA-256: part of the bake's identity,
// so that a resume or merge after one of them changed is refused like a changed .gltf.
json model_files(const asset::Character& c) {
  json files = json::array();
  for (const auto& r : c.references) files.push_back({{"uri", r.uri}, {"sha256", sha256_file(r.path)}});
  return files;
}

// One word for the bake's identity (its manifest's identity keys and the number of shards): the
// directory claim's, which the shards of one bake share.
std::string identity_digest(const json& header, std::uint32_t shards) {
  json id = json::object();
  for (const char* k : kIdentity) id[k] = header.value(k, json());
  id["shards"] = shards;
  const std::string text = id.dump();
  io::Hash h;
  h.update(text.data(), text.size());
  return h.hex();
}

// An interrupted run of this shard can leave partly written temporaries: removes those, and only
// names this shard makes (another shard may be writing into the same directory now): its frames' and
// pages' "<name>.tmp", its manifest's, and the shared files' "<name><tmp_suffix>". `frame_ext`: the
// frames' extension ("" for VAT pages).
void remove_own_temporaries(const fs::path& dir, const std::string& tmp_suffix, const std::string& manifest, const std::string& frame_ext,
                            const std::set<std::int64_t>& mine, std::size_t images) {
  std::set<std::string> names = {manifest + ".tmp", "topology.bin" + tmp_suffix, "vat_mesh.glb" + tmp_suffix};
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    long long f = -1;
    char stream[16] = {};
    if (!frame_ext.empty() && std::sscanf(n.c_str(), "frame_%lld.", &f) == 1 && mine.count(f) && n == frame_file(f, frame_ext.c_str()) + ".tmp")
      names.insert(n);
    if (frame_ext.empty() && std::sscanf(n.c_str(), "vat_%15[a-z]_%lld.", stream, &f) == 2 && mine.count(f))
      for (const char* ext : {"exr", "png"})
        if (n == vat_page_file(stream, f, ext) + ".tmp") names.insert(n);
  }
  for (std::size_t i = 0; i < images; ++i)
    for (const char* ext : {"png", "jpg", "webp", "ktx2", "bin"}) names.insert("textures/image_" + std::to_string(i) + "." + ext + tmp_suffix);
  for (const auto& n : names) {
    const fs::path p = dir / n;
    if (fs::is_regular_file(fs::symlink_status(p, ec)) || fs::is_symlink(fs::symlink_status(p, ec))) fs::remove(p, ec);
  }
}

}  // namespace

BakeResult bake(const BakeOptions& opt) {
  if (opt.shard_count == 0 || opt.shard_index >= opt.shard_count)
    throw std::invalid_argument("--shard " + std::to_string(opt.shard_index) + "/" + std::to_string(opt.shard_count) + ": I must be below N");
  if (!(opt.fps > 0) || !std::isfinite(opt.fps)) throw std::invalid_argument("--fps must be a positive number");
  if (!std::isfinite(opt.time)) throw std::invalid_argument("--time must be finite");
  if (opt.out_dir.empty()) throw std::invalid_argument("bake needs --out DIR");
  if (opt.format != BakeFormat::kRaw && opt.vertex_format != skin::Format::kF32)
    throw std::invalid_argument(std::string("--vertex-format ") + skin::format_name(opt.vertex_format) + " needs --format raw: " +
                                bake_format_name(opt.format) + " takes float32 positions and normals");
  const auto started = std::chrono::steady_clock::now();
  asset::LoadOptions lo;
  lo.access = opt.access;
  const asset::Character c = asset::load_model(opt.model, lo);
  const asset::Look look = asset::load_look(opt.model, opt.access);
  const int clip = asset::find_clip(c, opt.clip);
  const auto [fb, fe] = frame_span(opt, c, clip);
  const bool synthetic = opt.model.rfind("synthetic:", 0) == 0;
  const std::string sha = synthetic ? "" : sha256_file(opt.model);
  std::error_code ec;
  const std::string model_abs = synthetic ? opt.model : fs::absolute(opt.model, ec).lexically_normal().string();
  const fs::path dir(opt.out_dir);

  // The crowd: instance 0 is the model exactly as its file animates it when there is one instance.
  auto descs = crowd_of(c, opt, clip);
  const auto n_inst = std::uint32_t(descs.size());
  crowdskin::ServiceOptions so;
  so.device = opt.device;
  so.devices = split_devices(opt.device);
  so.tangents = c.has_tangents() && opt.vertex_format == skin::Format::kF32;  // the packed formats carry none
  so.format = opt.vertex_format;
  so.memory_cap = opt.memory_cap;
  // Resident: a frame is written while the next one is skinned (keep_previous). A crowd whose outputs
  // do not fit the memory limit is skinned in groups, each written before the next is skinned.
  so.keep_previous = opt.format != BakeFormat::kVat;
  auto svc = std::make_unique<crowdskin::Service>(so);
  int ch = crowdskin::add_character(*svc, c);
  svc->set_method(ch, opt.method);
  std::uint32_t group = group_size(*svc, ch, n_inst, !so.keep_previous);  // with keep_previous, 0 when 16 do not fit (retried without)
  if (group < n_inst && so.keep_previous) {  // streamed: one output set is enough
    so.keep_previous = false;
    svc = std::make_unique<crowdskin::Service>(so);
    ch = crowdskin::add_character(*svc, c);
    svc->set_method(ch, opt.method);
    group = group_size(*svc, ch, n_inst);
  }
  const bool streamed = group < n_inst;
  if (streamed && opt.format == BakeFormat::kGlb)
    throw crowdskin::MemoryLimitError("bake --format glb: a glb frame holds the whole crowd, and " + std::to_string(n_inst) + " instances need " +
                                          io::format_bytes(std::uint64_t(n_inst) * svc->instance_bytes(ch)) + " of buffers, more than the memory limit " +
                                          io::format_bytes(svc->memory_limit()) + " allows (" + std::to_string(group) +
                                          " at a time fit): raise --memory-cap, or bake raw, usd or vat, which write such crowds in groups",
                                      std::size_t(n_inst) * svc->instance_bytes(ch), svc->memory_limit());
  json instances = json::array();
  for (const auto& d : descs) {
    json root = json::array();
    for (double x : d.root.m) root.push_back(float(x));
    instances.push_back({{"clip", d.clip}, {"time_offset", d.time_offset}, {"speed", d.speed}, {"loop", d.loop}, {"root", root}});
  }
  GroupedCrowd crowd(*svc, ch, std::move(descs), group);
  json parts = json::array();
  for (const auto& p : c.parts)
    parts.push_back({{"node", p.node}, {"mesh", p.mesh}, {"primitive", p.primitive}, {"vertex_offset", p.vertex_offset},
                     {"vertex_count", p.vertex_count}, {"index_offset", p.index_offset}, {"index_count", p.index_count},
                     {"material", p.material >= 0 ? json(p.material) : json(nullptr)}});
  // Each vertex's words, in order (kernels/abi.h): f32 position, normal (tangent); oct16 an f32
  // position and one word of two snorm16 octahedral coordinates; f16 six halves, two per word.
  const bool half = opt.vertex_format == skin::Format::kF16, oct = opt.vertex_format == skin::Format::kOct16;
  json streams = json::array({{{"name", "position"}, {"type", half ? "float16" : "float32"}, {"components", 3}},
                              {{"name", "normal"}, {"type", oct ? "oct16" : half ? "float16" : "float32"}, {"components", oct ? 2 : 3}}});
  if (so.tangents) streams.push_back({{"name", "tangent"}, {"type", "float32"}, {"components", 4}});
  const std::uint32_t V = svc->vertex_count(ch), S = svc->stream_floats();
  json header = {{"format", std::string("crowdskin-bake-") + bake_format_name(opt.format)},
                 {"schema_version", io::kJsonSchemaVersion},
                 {"generator", "crowdskin " + std::string(crowdskin::version())},
                 {"model", opt.model},
                 {"model_absolute", model_abs},
                 {"model_sha256", sha},
                 {"model_files", model_files(c)},
                 {"method", skin::method_name(opt.method)},
                 {"fps", opt.fps},
                 {"time", opt.time},
                 {"clip", clip >= 0 ? json(c.clips[std::size_t(clip)].name) : json(nullptr)},
                 {"frame_range", {fb, fe}},
                 {"shard", {opt.shard_index, opt.shard_count}},
                 {"vertex_count", V},
                 {"vertex_format", skin::format_name(opt.vertex_format)},
                 {"vertex_bytes", S * 4},
                 {"instances", instances},
                 {"parts", parts},
                 {"streams", streams}};
  // This shard's frames, and for VAT its pages (consecutive runs of them).
  std::vector<std::int64_t> todo;
  for (std::int64_t f = fb + opt.shard_index; f < fe; f += opt.shard_count) todo.push_back(f);
  const bool vat = opt.format == BakeFormat::kVat;
  VatLayout layout;
  std::map<std::int64_t, std::vector<std::int64_t>> pages;  // first frame -> frames
  std::map<std::int64_t, std::int64_t> page_of;
  if (vat) {
    layout = VatLayout::make(V, n_inst, opt.vat_max_width, opt.vat_max_rows, opt.vat_page_bytes);
    for (std::size_t i = 0; i < todo.size(); i += layout.frames_per_page) {
      auto& pg = pages[todo[i]];
      for (std::size_t k = i; k < std::min(todo.size(), i + layout.frames_per_page); ++k) {
        pg.push_back(todo[k]);
        page_of[todo[k]] = todo[i];
      }
    }
    header["vat"] = {{"width", layout.width},
                     {"rows_per_instance", layout.rows_per_instance},
                     {"padding", layout.padding},
                     {"rows_per_frame", layout.rows_per_frame},
                     {"frames_per_page", layout.frames_per_page},
                     {"frame_count", fe - fb},
                     {"exr_pixel_type", opt.vat_half ? "half" : "float"},
                     {"png_bits", 16},
                     {"normal_encoding", {{"exr", "xyz"}, {"png", "xyz * 0.5 + 0.5"}}},
                     {"position_encoding", {{"exr", "xyz"}, {"png", "(xyz - page bounds min) / (max - min)"}}},
                     {"mesh", "vat_mesh.glb"}};
  }
  const fs::path manifest_path = dir / manifest_name(opt.shard_index, opt.shard_count);
  const std::set<std::int64_t> mine(todo.begin(), todo.end());

  // Nothing in --out is written or deleted before the bake has claimed it (io/claim.h) and found
  // that a manifest there is of this bake.
  fs::create_directories(opt.out_dir, ec);
  if (!fs::is_directory(opt.out_dir, ec)) throw io::WriteError(opt.out_dir + ": cannot be created" + (ec ? ": " + ec.message() : ""));
  const std::string shard_name = "shard-" + std::to_string(opt.shard_index) + "-of-" + std::to_string(opt.shard_count);
  const io::DirectoryClaim claim(dir, identity_digest(header, opt.shard_count), shard_name);
  // Resume: keep the frames (VAT: the pages) an earlier run of the same bake completed.
  std::map<std::int64_t, json> done, done_pages;
  if (fs::is_regular_file(manifest_path, ec)) {
    json old = read_manifest(manifest_path);
    if (!old.contains("vertex_format")) old["vertex_format"] = "f32";  // manifests written before the option
    if (!old.contains("model_files") && c.references.empty()) old["model_files"] = json::array();  // before it: a model of one file
    if (!old.contains("schema_version") && old.value("version", 0) == 1) {  // the same manifest, before JSON versions
      old["schema_version"] = io::kJsonSchemaVersion;
      old.erase("version");
    }
    for (const char* k : kIdentity)
      if (old.value(k, json()) != header[k])
        throw std::invalid_argument(opt.out_dir + " holds a different bake (its manifest's '" + std::string(k) +
                                    "' differs); use another --out directory or remove it");
    if (vat) {
      if (old.value("vat", json()) != header["vat"])
        throw std::invalid_argument(opt.out_dir + " holds a VAT bake with another texture layout; use another --out directory or remove it");
      for (const auto& pg : old.value("pages", json::array())) {
        bool whole = pages.count(pg.at("index").get<std::int64_t>()) > 0;
        for (const auto& f : pg.at("files")) whole = whole && intact(dir, listed(f));
        if (whole) done_pages[pg.at("index").get<std::int64_t>()] = pg;
      }
      for (const auto& fr : old.value("frames", json::array()))
        if (done_pages.count(fr.at("page").get<std::int64_t>())) done[fr.at("index").get<std::int64_t>()] = fr;
    } else {
      for (const auto& fr : old.value("frames", json::array()))
        if (intact(dir, listed(fr))) done[fr.at("index").get<std::int64_t>()] = fr;
    }
  }
  const std::string tmp_suffix = ".tmp" + std::to_string(opt.shard_index) + "-of-" + std::to_string(opt.shard_count);
  remove_own_temporaries(dir, tmp_suffix, manifest_path.filename().string(), vat ? "" : opt.format == BakeFormat::kGlb ? "glb" : "bin", mine,
                         look.images.size());
  const json shared = write_shared(c, look, dir, tmp_suffix);
  for (const auto& [k, v] : shared.items()) header[k] = v;


  BakeResult res;
  res.manifest = manifest_path.string();
  // The manifest is rewritten at most every kManifestEvery seconds and at the end: a large crowd's
  // manifest (bounds per instance and frame) grows with every frame, and a frame baked but not yet
  // listed is only baked again on a resume.
  constexpr double kManifestEvery = 2.0;
  auto last_manifest = std::chrono::steady_clock::now() - std::chrono::hours(1);
  bool unlisted = false;
  auto write_manifest = [&](bool force) {
    const auto now = std::chrono::steady_clock::now();
    unlisted = true;
    if (!force && std::chrono::duration<double>(now - last_manifest).count() < kManifestEvery) return;
    last_manifest = now;
    unlisted = false;
    // The header with the done frames (and pages) moved in for the write and back out after it: a
    // large crowd's header and frames are too big to copy every time.
    header["device"] = svc->device().name;
    auto lend = [&](std::map<std::int64_t, json>& from, const char* key) {
      json& list = header[key] = json::array();
      for (auto& [idx, e] : from) list.push_back(std::move(e));
    };
    auto give_back = [&](std::map<std::int64_t, json>& to, const char* key) {
      if (!header.contains(key)) return;
      auto it = header[key].begin();
      for (auto& [idx, e] : to) e = std::move(*it++);
      header.erase(key);
    };
    lend(done, "frames");
    if (vat) lend(done_pages, "pages");
    try {
      write_json(manifest_path, header);
    } catch (...) {
      give_back(done, "frames");
      give_back(done_pages, "pages");
      throw;
    }
    give_back(done, "frames");
    give_back(done_pages, "pages");
  };
  if (vat) {
    // The rest mesh the textures play on: TEXCOORD_1 = (column centre, row within the instance).
    std::vector<float> rest(std::size_t(V) * S, 0.f), uv1(std::size_t(V) * 2);
    for (std::uint32_t v = 0; v < V; ++v) {
      std::memcpy(&rest[std::size_t(v) * S], &c.mesh.positions[v], 12);
      std::memcpy(&rest[std::size_t(v) * S + 3], &c.mesh.normals[v], 12);
      if (S >= 10) std::memcpy(&rest[std::size_t(v) * S + 6], &c.mesh.tangents[v], 16);
      uv1[std::size_t(v) * 2] = (float(v % layout.width) + 0.5f) / float(layout.width);
      uv1[std::size_t(v) * 2 + 1] = float(v / layout.width);
    }
    asset::save_static_meshes(c, &look, {rest.data()}, S, (dir / "vat_mesh.glb").string(), &uv1, tmp_suffix);
  }

  VatPage vat_pages[2];
  int cur = 0, writing_page = -1;
  std::future<json> writing;
  // The page being written is done: its files and frames go into the manifest.
  auto finish_page = [&] {
    if (!writing.valid()) return;
    VatPage& p = vat_pages[writing_page];
    json files = writing.get();
    for (const auto& fl : files) res.bytes_written += fl.at("bytes").get<std::uint64_t>();
    json frames = json::array();
    for (const auto& e : p.entries) frames.push_back(e.at("index"));
    done_pages[p.first] = {{"index", p.first},
                           {"frames", frames},
                           {"rows", p.rows},
                           {"bounds", {{"min", {p.lo[0], p.lo[1], p.lo[2]}}, {"max", {p.hi[0], p.hi[1], p.hi[2]}}}},
                           {"files", files}};
    for (auto& e : p.entries) {
      const auto idx = e.at("index").get<std::int64_t>();
      done[idx] = std::move(e);
    }
    p.entries.clear();
    write_manifest(false);
  };
  std::vector<float> frame_copies[2];  // several devices: the frames being written (see below)
  struct Written {
    std::size_t bytes;
    std::string xxh3;
  };
  std::future<Written> frame_write;
  json frame_entry;
  // The frame being written is done: it goes into the manifest.
  auto finish_frame = [&] {
    if (!frame_write.valid()) return;
    const Written w = frame_write.get();
    res.bytes_written += w.bytes;
    frame_entry["bytes"] = w.bytes;
    frame_entry["xxh3"] = w.xxh3;
    const auto idx = frame_entry.at("index").get<std::int64_t>();
    done[idx] = std::move(frame_entry);
    write_manifest(false);
  };
  Progress progress(opt.progress, "bake", "frames", todo.size(), opt.progress_interval);
  const std::size_t per = std::size_t(V) * S;
  std::uint64_t k = 0;
  for (std::int64_t f : todo) {
    ++k;
    if (done.count(f)) {
      ++res.frames_skipped;
      progress.update(k, res.frames_skipped, res.bytes_written);
      continue;
    }
    const double t = opt.time + double(f) / opt.fps;
    svc->set_time(t);
    json bounds = json::array();
    // Every instance's skinned frame in crowd order, group by group: visit(instance, vertices). A
    // resident crowd is one group, skinned once.
    auto each_instance = [&](const auto& visit) {
      for (std::uint32_t g = 0; g < crowd.groups(); ++g) {
        const std::uint32_t first = crowd.assign(g);
        svc->skin(opt.method);
        svc->finish();
        for (std::uint32_t m = 0; m < crowd.count(g); ++m) visit(first + m, svc->vertices(crowd.id(m)), crowd.id(m));
      }
    };
    // An instance's bounds into the frame's list; a frame that is not finite is refused.
    auto scan = [&](std::uint32_t i, const float* v, int id) {
      if (opt.vertex_format == skin::Format::kF32) {
        float lo[3], hi[3];
        if (!scan_f32(v, V, S, lo, hi)) refuse_non_finite(v, per, S, f, t, i);
        bounds.push_back({lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]});
        return;
      }
      const auto b = svc->bounds(id);  // the packed formats (raw bakes only): decoded
      for (int a = 0; a < 3; ++a)
        if (!std::isfinite(b.min[a]) || !std::isfinite(b.max[a]))
          throw std::invalid_argument("frame " + std::to_string(f) + ", instance " + std::to_string(i) + ": the skinned positions do not fit --vertex-format " +
                                      skin::format_name(opt.vertex_format) + " (half floats end at 65504); bake f32, or place the crowd nearer the origin");
      bounds.push_back({b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]});
    };
    if (vat) {
      // Pack the frame's rows into the page; when its last frame is in, a thread writes it while the
      // next page's frames are skinned and packed into the other buffer.
      VatPage& page = vat_pages[cur];
      const std::int64_t first = page_of.at(f);
      const auto& frames = pages.at(first);
      if (page.entries.empty()) {
        page.first = first;
        page.rows = std::uint32_t(frames.size() * layout.rows_per_frame);
        const std::size_t floats = std::size_t(page.rows) * layout.width * 3;
        if (page.pos.size() < floats) {
          page.pos.resize(floats);
          page.nrm.resize(floats);
        }
        for (int a = 0; a < 3; ++a) {
          page.lo[a] = std::numeric_limits<float>::infinity();
          page.hi[a] = -std::numeric_limits<float>::infinity();
        }
      }
      const std::size_t row0 = page.entries.size() * layout.rows_per_frame, texels = std::size_t(layout.rows_per_instance) * layout.width;
      each_instance([&](std::uint32_t i, const float* src, int) {
        float* dp = page.pos.data() + (row0 + std::size_t(i) * layout.rows_per_instance) * layout.width * 3;
        float* dn = page.nrm.data() + (row0 + std::size_t(i) * layout.rows_per_instance) * layout.width * 3;
        float lo[3] = {src[0], src[1], src[2]}, hi[3] = {src[0], src[1], src[2]};
        std::uint32_t bad = 0;
        for (std::size_t v = 0; v < texels; ++v) {
          const float* sv = src + std::min(v, std::size_t(V) - 1) * S;  // padding repeats the last vertex
          for (std::size_t a = 0; a < 3; ++a) {
            dp[v * 3 + a] = sv[a];
            dn[v * 3 + a] = sv[3 + a];
            lo[a] = std::min(lo[a], sv[a]);
            hi[a] = std::max(hi[a], sv[a]);
            bad |= non_finite(sv[a]) | non_finite(sv[3 + a]);
          }
        }
        if (bad) refuse_non_finite(src, per, S, f, t, i);
        bounds.push_back({lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]});
        for (std::size_t a = 0; a < 3; ++a) {  // the page's bounds: the union of its instances'
          page.lo[a] = std::min(page.lo[a], lo[a]);
          page.hi[a] = std::max(page.hi[a], hi[a]);
        }
      });
      page.entries.push_back({{"index", f}, {"time", t}, {"page", first}, {"row", row0}, {"bounds", bounds}});
      if (page.entries.size() == frames.size()) {
        finish_page();
        writing = std::async(std::launch::async, [&dir, &layout, &page, &opt] { return write_vat_page(dir, layout, page, opt); });
        writing_page = cur;
        cur ^= 1;
      }
    } else if (streamed) {
      // Group by group into the frame's file (raw; usd's layers are made from it), each group written
      // before the next one is skinned into the same buffers.
      const std::string name = frame_file(f, "bin");
      io::Hash h;
      io::write_file(dir / name, [&](std::ostream& os) {
        each_instance([&](std::uint32_t i, const float* v, int id) {
          scan(i, v, id);
          os.write(reinterpret_cast<const char*>(v), std::streamsize(per * sizeof(float)));
          h.update(v, per * sizeof(float));
        });
      });
      res.bytes_written += per * n_inst * sizeof(float);
      done[f] = {{"index", f}, {"time", t}, {"file", name}, {"bounds", bounds}, {"bytes", per * n_inst * sizeof(float)}, {"xxh3", h.hex()}};
      write_manifest(false);
    } else {
      std::vector<const float*> inst_ptr;
      each_instance([&](std::uint32_t i, const float* v, int id) {
        scan(i, v, id);
        inst_ptr.push_back(v);
      });
      // A thread writes the frame while the next one is skinned: the Service keeps this frame's
      // outputs (keep_previous) until the skin() after next, and the write is waited for before it.
      // With several devices the Service rebalances them after the first frames, which replans the
      // batches and frees their buffers: then the frame is copied first, into one of two buffers.
      finish_frame();
      if (!so.devices.empty()) {
        auto& copy = frame_copies[std::size_t(res.frames_written % 2)];
        copy.resize(per * n_inst);
        for (std::uint32_t i = 0; i < n_inst; ++i) {
          std::memcpy(copy.data() + per * i, inst_ptr[i], per * sizeof(float));
          inst_ptr[i] = copy.data() + per * i;
        }
      }
      const std::string name = frame_file(f, opt.format == BakeFormat::kGlb ? "glb" : "bin");
      frame_entry = {{"index", f}, {"time", t}, {"file", name}, {"bounds", bounds}};
      frame_write = std::async(std::launch::async, [&c, &look, inst_ptr, S, per, path = dir / name, glb = opt.format == BakeFormat::kGlb] {
        if (glb) {
          asset::save_static_meshes(c, &look, inst_ptr, S, path.string());
          std::error_code e;
          return Written{std::size_t(fs::file_size(path, e)), io::hash_file(path)};
        }
        std::vector<io::Piece> pieces;
        io::Hash h;
        for (const float* p : inst_ptr) {
          pieces.push_back({p, per * sizeof(float)});
          h.update(p, per * sizeof(float));
        }
        io::write_file(path, pieces);
        return Written{per * inst_ptr.size() * sizeof(float), h.hex()};
      });
    }
    ++res.frames_written;
    progress.update(k, res.frames_skipped, res.bytes_written);
  }
  finish_frame();
  finish_page();
  if (res.frames_written == 0 || unlisted) write_manifest(true);
  progress.finish(k, res.frames_skipped, res.bytes_written);
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  if (opt.format == BakeFormat::kUsd) export_usd(opt.python, manifest_path, opt.shard_count == 1, opt.progress);
  return res;
}

MergeResult merge_bake(const std::string& dir_name, const std::string& python) {
  const fs::path dir(dir_name);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::invalid_argument(dir_name + ": no such directory");
  std::map<std::uint32_t, json> shards;
  std::uint32_t count = 0;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    unsigned i = 0, n = 0;
    char tail[8] = {};
    const std::string name = e.path().filename().string();
    if (std::sscanf(name.c_str(), "manifest.shard-%u-of-%u.jso%1s", &i, &n, tail) != 3 || name != manifest_name(i, n)) continue;
    if (count && n != count)
      throw std::invalid_argument(dir_name + ": shard manifests of different splits (of " + std::to_string(count) + " and of " + std::to_string(n) +
                                  "); remove the stale ones");
    count = n;
    if (fs::is_symlink(e.symlink_status(ec))) throw std::invalid_argument(e.path().string() + ": a symlink, not a manifest a shard wrote");
    shards[i] = read_manifest(e.path());
  }
  if (shards.empty()) throw std::invalid_argument(dir_name + ": no shard manifests (manifest.shard-I-of-N.json) to merge");
  for (std::uint32_t i = 0; i < count; ++i)
    if (!shards.count(i))
      throw std::invalid_argument(dir_name + ": shard " + std::to_string(i) + " of " + std::to_string(count) + " is missing (no " + manifest_name(i, count) +
                                  "); run it with --shard " + std::to_string(i) + "/" + std::to_string(count));
  const json& first = shards.at(0);
  json merged = first;
  json frames = json::array(), pages = json::array();
  std::set<std::int64_t> have;
  for (const auto& [i, m] : shards) {
    const std::string mname = manifest_name(i, count);
    for (const char* k : kIdentity)
      if (m.value(k, json()) != first.value(k, json()))
        throw std::invalid_argument(dir_name + ": " + mname + " is of another bake than shard 0 (its '" + std::string(k) + "' differs)");
    if (m.value("shard", json()) != json({i, count}))
      throw std::invalid_argument(dir_name + ": " + mname + " says it is shard " + m.value("shard", json()).dump());
    for (const auto& f : listed_files(m))
      if (!intact(dir, f))
        throw std::invalid_argument(dir_name + ": " + mname + " lists " + f.file + " (" + std::to_string(f.bytes) + " bytes, xxh3 " +
                                    (f.xxh3.empty() ? "none" : f.xxh3) + "), which is missing, of another size or another checksum; rerun shard " +
                                    std::to_string(i) + "/" + std::to_string(count) + " to bake it again");
    const auto range = m.at("frame_range");
    const std::int64_t fb = range[0].get<std::int64_t>(), fe = range[1].get<std::int64_t>();
    std::set<std::int64_t> listed;
    for (const auto& fr : m.at("frames")) listed.insert(fr.at("index").get<std::int64_t>());
    for (std::int64_t f = fb + i; f < fe; f += count)
      if (!listed.count(f))
        throw std::invalid_argument(dir_name + ": shard " + std::to_string(i) + "/" + std::to_string(count) + " is incomplete: frame " + std::to_string(f) +
                                    " is not baked (" + std::to_string(listed.size()) + " of its frames are); rerun it with --shard " + std::to_string(i) + "/" +
                                    std::to_string(count));
    for (const auto& fr : m.at("frames")) {
      const auto f = fr.at("index").get<std::int64_t>();
      if (f < fb || f >= fe || (f - fb) % count != i || !have.insert(f).second)
        throw std::invalid_argument(dir_name + ": " + mname + " lists frame " + std::to_string(f) + ", which is not shard " + std::to_string(i) + "'s");
      frames.push_back(fr);
    }
    for (const auto& p : m.value("pages", json::array())) pages.push_back(p);
  }
  std::sort(frames.begin(), frames.end(), [](const json& a, const json& b) { return a.at("index") < b.at("index"); });
  merged["frames"] = frames;
  if (first.contains("pages")) merged["pages"] = pages;
  merged["shard"] = {0, 1};
  merged["merged_from"] = count;
  const fs::path out = dir / "manifest.json";
  write_json(out, merged);
  if (first.value("format", "") == "crowdskin-bake-usd") export_usd(python, out, true, ProgressMode::kOff);
  return {count, std::uint32_t(frames.size()), out.string()};
}

}  // namespace cs::app
