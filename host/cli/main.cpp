// The crowdskin command.
//
// Exit codes: 0 success; 1 a check failed; 2 bad usage, bad input, or no OpenCL platform/device.
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/scaled_rigs.h"
#include "anim/crowd.h"
#include "app/bake.h"
#include "app/render.h"
#include "app/run.h"
#include "app/validate.h"

#include <unistd.h>
#include "cl/devices.h"
#include "cl/runtime.h"
#include "demo/candy_wrapper.h"
#include "ref/skin.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

namespace {

constexpr int kExitOk = 0;
constexpr int kExitUsage = 2;

const char* kUsage =
    "usage: crowdskin <command> [options]\n"
    "\n"
    "OpenCL compute skinning for crowds: dual quaternion linear blending (DLB, Kavan et al. 2008)\n"
    "with per-vertex antipodality, and linear blend skinning (LBS).\n"
    "\n"
    "commands:\n"
    "  devices [--json]   list every OpenCL platform and device (type, compute units, memory,\n"
    "                     OpenCL C version); exit 2 when no platform is found\n"
    "  demo               the double-precision CPU reference on the candy-wrapper arm (paper,\n"
    "                     Fig. 4 and 6): middle-ring radius and drift per method, twist 0..180 deg\n"
    "  inspect [MODEL]    load and validate a glTF model (default: the bundled crowd character) and\n"
    "                     print its parts, joints, clips and the loader's warnings; exit 2 on errors\n"
    "  validate [MODEL] [--method lbs|dlb|dlb-precomputed|dlb-scale|all] [--instances N]\n"
    "           [--frames F] [--layout instance|vertex] [--format f32|oct16|f16] [--seed S] [--device SEL] [--json]\n"
    "           [--blend-limit L]\n"
    "                     skin MODEL (default: the bundled crowd character) on the device and with\n"
    "                     the double-precision reference; per method the max and mean position error,\n"
    "                     the max relative to the bounding-box diagonal, the max normal angle error and\n"
    "                     the non-finite count; and against glTF's LBS: vertices with one matrix within\n"
    "                     the tolerance, blended ones with a scaled joint within L (default 0.05) of the\n"
    "                     diagonal beyond DLB's rotational difference; the scale path and why; exit 0\n"
    "                     when every method passes, 1 when one does not, 2 on bad input or no device\n"
    "  run [MODEL] [--instances N] [--frames F] [--method M|all] [--device SEL] [--batch B]\n"
    "      [--format f32|oct16|f16] [--json]\n"
    "                     the main job: animate and skin a crowd (default: the bundled character, 1000\n"
    "                     instances, 60 frames, all methods); per method skinned vertices per second\n"
    "                     of kernel time and end to end, ms per frame and the time ratio to LBS.\n"
    "                     MODEL may be synthetic:V,J,K (synthetic:5002,54,4 is the paper's size);\n"
    "                     --batch B caps the instances per batch (0: as memory allows; default 0 on\n"
    "                     CPU devices, 256 elsewhere, so that poses overlap the device's kernels)\n"
    "  bake MODEL --out DIR [--instances N] [--clip NAME|INDEX] [--frames A:B] [--time T] [--fps R]\n"
    "       [--method M] [--format raw|glb] [--vertex-format f32|oct16|f16] [--seed S] [--shard I/N]\n"
    "       [--device SEL]\n"
    "                     offline baking: frames A..B-1 (default: the whole clip) at R fps (30) into\n"
    "                     DIR/frame_*.bin + manifest.json (raw) or frame_*.glb; resumable, shardable;\n"
    "                     --vertex-format oct16 (16 bytes) or f16 (12 bytes) for raw bakes, no tangents;\n"
    "                     with --instances 1 instance 0 is the model exactly as its file animates it\n"
    "  render MODEL[,MODEL...] --out FILE.png [--method lbs,dlb,...] [--clip NAME|INDEX] [--time T[,T...]]\n"
    "         [--instances N] [--color shaded|error|normal|checker] [--against METHOD|kernel] [--size WxH]\n"
    "         [--offset X,Y,Z] [--view AZIMUTH,ELEVATION] [--device SEL]\n"
    "                     a picture: one panel per method and time, same camera (several models: a row\n"
    "                     each, framed on its own meshes); --color error colours\n"
    "                     each vertex by its distance to --against (default dib; 'kernel' compares the\n"
    "                     OpenCL kernel with the reference) with a legend in model units\n"
    "  gen-assets [--out DIR] [--scaled-rigs DIR]  write the project's generated characters (.glb) to DIR (default:\n"
    "                     the source tree's assets/)\n"
    "\n"
    "options:\n"
    "  -h, --help         this text\n"
    "  --version          the version\n"
    "\n"
    "exit codes: 0 success, 1 a check failed, 2 bad usage, bad input or no OpenCL platform/device,\n"
    "            3 an output file could not be written (full disk, unwritable directory)\n";

// Runs a command's body and turns the errors it may raise into a message and the documented exit
// code: 3 for an output that could not be written, 2 for bad input, a bad model or no device.
template <class F>
int guarded(F&& body) {
  try {
    return body();
  } catch (const cs::app::WriteError& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return 3;
  } catch (const cs::asset::LoadError& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return 2;
  } catch (const cs::cl::NoDevice& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return 2;
  } catch (const cs::cl::NoPlatform& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return 2;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return 2;
  }
}

int usage_error(const std::string& msg) {
  std::fprintf(stderr, "crowdskin: %s\n(run 'crowdskin --help' for usage)\n", msg.c_str());
  return kExitUsage;
}

int cmd_devices(const std::vector<std::string>& args) {
  bool json = false;
  for (const auto& a : args) {
    if (a == "--json") json = true;
    else return usage_error("devices: unknown option '" + a + "'");
  }
  return guarded([&]() -> int {
    const auto devices = cs::cl::list_devices();
    std::fputs((json ? cs::cl::devices_json(devices) : cs::cl::format_devices(devices)).c_str(), stdout);
    return kExitOk;
  });
}

int cmd_demo(const std::vector<std::string>& args) {
  if (!args.empty()) return usage_error("demo: unknown option '" + args[0] + "'");
  // Joint 1 sits 3 units from the model origin, so QLB's drift (Fig. 6) shows.
  const auto c = cs::demo::make_candy_wrapper(21, 32, glm::dvec3(0.0, 3.0, 0.0));
  std::printf("candy-wrapper arm: %zu vertices, 2 joints, middle ring 0.5/0.5, joint 1 at distance 3 from the origin\n",
              c.mesh.vertex_count());
  std::printf("%8s  %-22s %-22s %-22s %-22s\n", "twist", "LBS radius/drift", "DLB radius/drift", "QLB radius/drift",
              "DIB radius/drift");
  for (int deg = 0; deg <= 180; deg += 30) {
    const double a = glm::radians(double(deg));
    const auto dqs = cs::demo::twist_palette(c, a);
    const auto mats = cs::demo::twist_palette_matrices(c, a);
    const cs::ref::Skinned r[4] = {cs::ref::skin_lbs(c.mesh, mats), cs::ref::skin_dlb(c.mesh, dqs),
                                   cs::ref::skin_qlb(c.mesh, dqs), cs::ref::skin_dib(c.mesh, dqs)};
    std::printf("%6d deg", deg);
    for (const auto& s : r) {
      const auto st = cs::demo::ring_stats(c, s.positions, c.middle_ring());
      std::printf("  %9.6f / %-9.6f", st.mean_radius, st.centre_drift);
    }
    std::printf("\n");
  }
  std::printf("rest radius is 1: LBS collapses towards the axis at 180 deg (candy wrapper), DLB and DIB keep it,\n"
              "QLB keeps the radius but its ring drifts off the axis because it blends translations about the origin.\n");
  return kExitOk;
}

int cmd_inspect(const std::vector<std::string>& args) {
  std::string model = cs::asset::default_model_path();
  for (const auto& a : args) {
    if (!a.empty() && a[0] == '-') return usage_error("inspect: unknown option '" + a + "'");
    model = a;
  }
  return guarded([&]() -> int {
    const auto c = cs::asset::load_gltf(model);
    std::printf("%s\n  %zu nodes, %zu palette joints in %zu skins, %zu parts, %zu vertices, %zu triangles, max %d influences%s\n",
                model.c_str(), c.nodes.size(), c.joints.size(), c.skins.size(), c.parts.size(), c.mesh.vertex_count(),
                c.indices.size() / 3, c.max_influences(), c.has_tangents() ? ", tangents" : "");
    for (std::size_t i = 0; i < c.parts.size(); ++i) {
      const auto& p = c.parts[i];
      std::printf("  part %zu: node %d mesh %d primitive %d, %u vertices from %u, skin %d, %d influences (%s path)\n", i, p.node,
                  p.mesh, p.primitive, p.vertex_count, p.vertex_offset, p.skin, p.max_influences, p.fits_fast_path() ? "4-influence" : "8-influence");
    }
    for (const auto& cl : c.clips)
      std::printf("  clip '%s': %zu channels, keys %.4f..%.4f s\n", cl.name.c_str(), cl.channels.size(), cl.start, cl.end);
    std::printf("  scale: %s\n", cs::anim::rig_scale(c).summary().c_str());
    for (const auto& w : c.warnings) std::printf("  warning: %s\n", w.c_str());
    return kExitOk;
  });
}

// Options shared by the commands that take them.
struct Args {
  std::string model;
  std::vector<cs::skin::Method> methods{cs::skin::all_methods()};
  std::uint32_t instances{0}, frames{0};
  std::uint64_t seed{1};
  std::string device;
  bool json{false};
  cs::skin::Layout layout{cs::skin::Layout::kInstanceMajor};
  std::uint32_t batch{0};
  bool batch_set{false};
  cs::skin::Format format{cs::skin::Format::kF32};
  double blend_limit{cs::app::Tolerance::kBlendVsLbs};
};

std::uint64_t parse_count(const std::string& opt, const std::string& v, std::uint64_t lo, std::uint64_t hi) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long x = std::strtoull(v.c_str(), &end, 10);
  if (v.empty() || v[0] == '-' || *end != '\0' || errno != 0 || x < lo || x > hi)
    throw std::invalid_argument(opt + " needs a whole number from " + std::to_string(lo) + " to " + std::to_string(hi) + ", not '" + v + "'");
  return x;
}

// Parses [MODEL] and the options in `allowed`; throws std::invalid_argument.
Args parse_args(const std::string& cmd, const std::vector<std::string>& args, const std::vector<std::string>& allowed) {
  Args a;
  auto ok = [&](const std::string& o) { return std::find(allowed.begin(), allowed.end(), o) != allowed.end(); };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& o = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw std::invalid_argument(cmd + ": " + o + " needs a value");
      return args[++i];
    };
    if (!o.empty() && o[0] == '-' && !ok(o)) throw std::invalid_argument(cmd + ": unknown option '" + o + "'");
    if (o == "--json") a.json = true;
    else if (o == "--method") {
      const std::string v = value();
      a.methods.clear();
      if (v == "all") a.methods = cs::skin::all_methods();
      else a.methods.push_back(cs::skin::parse_method(v));
    } else if (o == "--instances") a.instances = std::uint32_t(parse_count(o, value(), 1, 1u << 24));
    else if (o == "--frames") a.frames = std::uint32_t(parse_count(o, value(), 1, 1u << 20));
    else if (o == "--seed") a.seed = parse_count(o, value(), 0, ~0ull);
    else if (o == "--format") a.format = cs::skin::parse_format(value());
    else if (o == "--batch") {
      a.batch = std::uint32_t(parse_count(o, value(), 0, 1u << 24));
      a.batch_set = true;
    }
    else if (o == "--device") a.device = value();
    else if (o == "--blend-limit") {
      const std::string v = value();
      char* end = nullptr;
      a.blend_limit = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(a.blend_limit > 0 && a.blend_limit <= 1))
        throw std::invalid_argument(cmd + ": --blend-limit needs a fraction of the diagonal in (0, 1], not '" + v + "'");
    } else if (o == "--layout") {
      const std::string v = value();
      if (v == "instance") a.layout = cs::skin::Layout::kInstanceMajor;
      else if (v == "vertex") a.layout = cs::skin::Layout::kVertexMajor;
      else throw std::invalid_argument(cmd + ": --layout is 'instance' or 'vertex', not '" + v + "'");
    } else if (!a.model.empty()) throw std::invalid_argument(cmd + ": more than one model given ('" + a.model + "', '" + o + "')");
    else a.model = o;
  }
  if (a.model.empty()) a.model = cs::asset::default_model_path();
  return a;
}

int cmd_validate(const std::vector<std::string>& args) {
  Args a;
  try {
    a = parse_args("validate", args, {"--method", "--instances", "--frames", "--device", "--json", "--layout", "--seed", "--format", "--blend-limit"});
  } catch (const std::invalid_argument& e) {
    return usage_error(e.what());
  }
  return guarded([&]() -> int {
    const auto c = cs::asset::load_gltf(a.model);
    cs::cl::Runtime rt(a.device);
    cs::app::ValidateOptions opt;
    opt.methods = a.methods;
    if (a.instances) opt.instances = a.instances;
    if (a.frames) opt.frames = a.frames;
    opt.seed = a.seed;
    opt.layout = a.layout;
    opt.format = a.format;
    opt.blend_rel = a.blend_limit;
    const auto reports = cs::app::validate(rt, c, opt);
    std::fputs((a.json ? cs::app::validate_json(rt, a.model, opt, reports) : cs::app::validate_table(rt, a.model, opt, reports)).c_str(), stdout);
    for (const auto& r : reports)
      if (!r.pass()) return 1;
    return kExitOk;
  });
}

int cmd_run(const std::vector<std::string>& args) {
  Args a;
  try {
    a = parse_args("run", args, {"--method", "--instances", "--frames", "--device", "--json", "--layout", "--seed", "--batch", "--format"});
  } catch (const std::invalid_argument& e) {
    return usage_error(e.what());
  }
  return guarded([&]() -> int {
    cs::app::RunOptions opt;
    opt.model = a.model;
    if (a.instances) opt.instances = a.instances;
    if (a.frames) opt.frames = a.frames;
    opt.methods = a.methods;
    opt.device = a.device;
    opt.seed = a.seed;
    opt.layout = a.layout;
    opt.format = a.format;
    if (a.batch_set) opt.max_batch = a.batch;
    opt.progress = isatty(2) != 0;
    const auto r = cs::app::run_crowd(opt);
    std::fputs((a.json ? cs::app::run_json(r) : cs::app::run_table(r)).c_str(), stdout);
    return kExitOk;
  });
}

double parse_number(const std::string& opt, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(x)) throw std::invalid_argument(opt + " needs a number, not '" + v + "'");
  return x;
}

int cmd_bake(const std::vector<std::string>& args) {
  cs::app::BakeOptions o;
  try {
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw std::invalid_argument("bake: " + a + " needs a value");
        return args[++i];
      };
      if (a == "--out") o.out_dir = value();
      else if (a == "--instances") o.instances = std::uint32_t(parse_count(a, value(), 1, 1u << 20));
      else if (a == "--clip") o.clip = value();
      else if (a == "--frames") {
        const std::string v = value();
        const auto colon = v.find(':');
        if (colon == std::string::npos) throw std::invalid_argument("--frames needs A:B, not '" + v + "'");
        o.frame_begin = std::int64_t(parse_count("--frames A", v.substr(0, colon), 0, 1u << 30));
        o.frame_end = std::int64_t(parse_count("--frames B", v.substr(colon + 1), 0, 1u << 30));
        if (o.frame_end <= o.frame_begin) throw std::invalid_argument("--frames " + v + ": B must be greater than A");
      } else if (a == "--time") o.time = parse_number(a, value());
      else if (a == "--fps") {
        o.fps = parse_number(a, value());
        if (!(o.fps > 0)) throw std::invalid_argument("--fps must be positive");
      } else if (a == "--method") o.method = cs::skin::parse_method(value());
      else if (a == "--format") {
        const std::string v = value();
        if (v != "raw" && v != "glb") throw std::invalid_argument("--format is raw or glb, not '" + v + "'");
        o.glb = v == "glb";
      } else if (a == "--vertex-format") o.vertex_format = cs::skin::parse_format(value());
      else if (a == "--seed") o.seed = parse_count(a, value(), 0, ~0ull);
      else if (a == "--shard") {
        const std::string v = value();
        const auto slash = v.find('/');
        if (slash == std::string::npos) throw std::invalid_argument("--shard needs I/N, not '" + v + "'");
        o.shard_index = std::uint32_t(parse_count("--shard I", v.substr(0, slash), 0, 1u << 20));
        o.shard_count = std::uint32_t(parse_count("--shard N", v.substr(slash + 1), 1, 1u << 20));
        if (o.shard_index >= o.shard_count) throw std::invalid_argument("--shard " + v + ": I must be below N");
      } else if (a == "--device") o.device = value();
      else if (!a.empty() && a[0] == '-') throw std::invalid_argument("bake: unknown option '" + a + "'");
      else if (!o.model.empty()) throw std::invalid_argument("bake: more than one model given");
      else o.model = a;
    }
    if (o.model.empty()) throw std::invalid_argument("bake: MODEL is required");
    if (o.out_dir.empty()) throw std::invalid_argument("bake: --out DIR is required");
  } catch (const std::invalid_argument& e) {
    return usage_error(e.what());
  }
  o.progress = isatty(2) != 0;
  return guarded([&]() -> int {
    const auto r = cs::app::bake(o);
    std::printf("baked %u frames (%u already complete) into %s; manifest %s\n", r.frames_written, r.frames_skipped, o.out_dir.c_str(),
                r.manifest.c_str());
    return kExitOk;
  });
}

std::vector<std::string> split_list(const std::string& v) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const auto comma = v.find(',', start);
    out.push_back(v.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

int cmd_render(const std::vector<std::string>& args) {
  cs::app::RenderOptions o;
  try {
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw std::invalid_argument("render: " + a + " needs a value");
        return args[++i];
      };
      if (a == "--out") o.out = value();
      else if (a == "--method") o.methods = split_list(value());
      else if (a == "--clip") o.clip = value();
      else if (a == "--time") {
        o.times.clear();
        for (const auto& t : split_list(value())) o.times.push_back(parse_number("--time", t));
      } else if (a == "--instances") o.instances = std::uint32_t(parse_count(a, value(), 1, 4096));
      else if (a == "--color" || a == "--colour") {
        const std::string v = value();
        if (v == "shaded") o.colour = cs::app::RenderOptions::Colour::kShaded;
        else if (v == "error") o.colour = cs::app::RenderOptions::Colour::kError;
        else if (v == "normal") o.colour = cs::app::RenderOptions::Colour::kNormal;
        else if (v == "checker") o.colour = cs::app::RenderOptions::Colour::kChecker;
        else throw std::invalid_argument("--color is shaded, error, normal or checker, not '" + v + "'");
      } else if (a == "--against") o.against = value();
      else if (a == "--size") {
        const std::string v = value();
        const auto x = v.find('x');
        if (x == std::string::npos) throw std::invalid_argument("--size needs WxH, not '" + v + "'");
        o.width = int(parse_count("--size W", v.substr(0, x), 64, 8192));
        o.height = int(parse_count("--size H", v.substr(x + 1), 64, 8192));
      } else if (a == "--offset") {
        const auto p = split_list(value());
        if (p.size() != 3) throw std::invalid_argument("--offset needs X,Y,Z");
        o.root_offset = glm::dvec3(parse_number("--offset", p[0]), parse_number("--offset", p[1]), parse_number("--offset", p[2]));
      } else if (a == "--view") {
        const auto p = split_list(value());
        if (p.size() != 2) throw std::invalid_argument("--view needs AZIMUTH,ELEVATION in degrees");
        o.azimuth = parse_number("--view", p[0]);
        o.elevation = parse_number("--view", p[1]);
      } else if (a == "--device") o.device = value();
      else if (!a.empty() && a[0] == '-') throw std::invalid_argument("render: unknown option '" + a + "'");
      else if (!o.model.empty()) throw std::invalid_argument("render: more than one model given");
      else o.model = a;
    }
    if (o.model.empty()) o.model = cs::asset::default_model_path();
    if (o.out.empty()) throw std::invalid_argument("render: --out FILE.png is required");
  } catch (const std::invalid_argument& e) {
    return usage_error(e.what());
  }
  return guarded([&]() -> int {
    const auto reports = cs::app::render(o);
    std::printf("wrote %s (%zu panels)\n", o.out.c_str(), reports.size());
    if (o.colour == cs::app::RenderOptions::Colour::kError)
      for (const auto& r : reports) std::printf("  %s: max distance to %s %.6g model units\n", r.label.c_str(), o.against.c_str(), r.max_error);
    return kExitOk;
  });
}

int cmd_gen_assets(const std::vector<std::string>& args) {
  std::string out = cs::asset::assets_dir(), scaled;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--out" && i + 1 < args.size()) out = args[++i];
    else if (args[i] == "--scaled-rigs" && i + 1 < args.size()) scaled = args[++i];
    else return usage_error("gen-assets: unknown option '" + args[i] + "'");
  }
  if (!scaled.empty()) {  // issue 08's rigs with scale (asset/scaled_rigs.h), not bundled
    for (const auto& r : cs::asset::scaled_rigs()) {
      const std::string path = scaled + "/" + r.name + ".glb";
      cs::asset::save_gltf(r.character, path);
      const auto back = cs::asset::load_gltf(path);
      std::printf("wrote %s: %zu vertices, %zu joints; %s\n  scale: %s\n", path.c_str(), back.mesh.vertex_count(), back.joints.size(),
                  r.description.c_str(), cs::anim::rig_scale(back).summary().c_str());
    }
    return kExitOk;
  }
  for (const auto& g : cs::asset::generated_assets()) {
    const std::string path = out + "/" + g.file;
    const auto c = g.make();
    cs::asset::save_gltf(c, path);
    const auto back = cs::asset::load_gltf(path);  // every generated asset passes validation
    std::printf("wrote %s: %zu vertices, %zu joints, max %d influences, %zu clips, %zu warnings\n", path.c_str(),
                back.mesh.vertex_count(), back.joints.size(), back.max_influences(), back.clips.size(), back.warnings.size());
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) {
    std::fputs(kUsage, stderr);
    return kExitUsage;
  }
  const std::string cmd = args[0];
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  try {
    if (cmd == "-h" || cmd == "--help" || cmd == "help") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    }
    if (cmd == "--version") {
      std::printf("crowdskin %s\n", CROWDSKIN_VERSION);
      return kExitOk;
    }
    if (cmd == "devices") return cmd_devices(rest);
    if (cmd == "demo") return cmd_demo(rest);
    if (cmd == "inspect") return cmd_inspect(rest);
    if (cmd == "gen-assets") return cmd_gen_assets(rest);
    if (cmd == "validate") return cmd_validate(rest);
    if (cmd == "run") return cmd_run(rest);
    if (cmd == "bake") return cmd_bake(rest);
    if (cmd == "render") return cmd_render(rest);
    return usage_error("unknown command '" + cmd + "'");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitUsage;
  }
}
