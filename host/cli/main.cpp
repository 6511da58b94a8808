// The crowdskin command.
//
// Exit codes: 0 success; 1 a check failed; 2 bad usage, bad input, or no OpenCL platform/device.
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "cl/devices.h"
#include "demo/candy_wrapper.h"
#include "ref/skin.h"

#include <cstdio>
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
    "  gen-assets [--out DIR]  write the project's generated characters (.glb) to DIR (default:\n"
    "                     the source tree's assets/)\n"
    "\n"
    "options:\n"
    "  -h, --help         this text\n"
    "  --version          the version\n"
    "\n"
    "exit codes: 0 success, 1 a check failed, 2 bad usage, bad input or no OpenCL platform\n";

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
  try {
    const auto devices = cs::cl::list_devices();
    std::fputs((json ? cs::cl::devices_json(devices) : cs::cl::format_devices(devices)).c_str(), stdout);
    return kExitOk;
  } catch (const cs::cl::NoPlatform& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitUsage;
  }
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
  try {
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
    for (const auto& w : c.warnings) std::printf("  warning: %s\n", w.c_str());
    return kExitOk;
  } catch (const cs::asset::LoadError& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitUsage;
  }
}

int cmd_gen_assets(const std::vector<std::string>& args) {
  std::string out = cs::asset::assets_dir();
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--out" && i + 1 < args.size()) out = args[++i];
    else return usage_error("gen-assets: unknown option '" + args[i] + "'");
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
    return usage_error("unknown command '" + cmd + "'");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitUsage;
  }
}
