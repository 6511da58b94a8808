// The crowdskin command.
//
// Exit codes: 0 success; 1 a check failed; 2 bad usage, bad input, or no OpenCL platform/device.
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
    return usage_error("unknown command '" + cmd + "'");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitUsage;
  }
}
