// Paired A/B of skinning-kernel variants, for kernel work on a noisy shared machine. Exit codes: 0,
// 1 (a device or build failure, with its message), 2 (bad arguments).
//
//   crowdskin_kernel_ab [--instances N] [--method M] [--layout L] [--vertex-format F] [--rounds R]
//                       [--model synthetic:V,J,K] VARIANT [VARIANT...]
//   VARIANT: DIR[:OPTIONS] — the kernels read from DIR (as CROWDSKIN_KERNEL_DIR; "-" for the embedded
//            ones) and built with the extra OPTIONS (as CROWDSKIN_CL_OPTIONS, e.g. "-DCS_EXP=1");
//            a trailing "@vertex-major" or "@instance-major" overrides the layout for that variant,
//            a trailing "%8" or "%16" its lanes per work-item (as CROWDSKIN_KERNEL_LANES;
//            default: cs::skin::kernel_lanes()), e.g. "-%16 -%8", and a trailing "#rigid", "#shared",
//            "#uniform" or "#general" the scale path of DLB and dlb-precomputed (skin/scale_split.h: the rigid
//            synthetic palettes promoted to it, the same arithmetic as real scales), e.g. "- -#uniform",
//            and a trailing "!small" the small-batch kernel (kernels/skin_small.cl; lanes over
//            vertices, up to 8 instances in the Service), e.g. "--instances 1 - -!small".
//
// Every round launches each variant once, in turn, on the same palette and output buffer, on the
// synthetic:5002,54,4 workload (or --model's); the speed of each variant against the first is the
// median over rounds of the ratio of the two device times of the same round, so that the machine's
// swings (10-40 % between runs here) hit both sides of each ratio alike. Separate BM_Kernel runs
// are not comparable at that noise. Prints, per variant, the median and best M vertices/s and that
// paired median ratio.
#include "anim/crowd.h"
#include "asset/synthetic.h"
#include "skin/skinner.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

struct Variant {
  std::string dir, options, label;
  cs::skin::Layout layout;
  std::string lanes;  // "8" or "16"; "" for cs::skin::kernel_lanes()
  cs::skin::ScalePath path{cs::skin::ScalePath::kRigid};
  bool small{false};  // the small-batch kernel (lanes over vertices)
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

int usage(const char* why) {
  std::fprintf(stderr,
               "crowdskin_kernel_ab: %s\nusage: crowdskin_kernel_ab [--instances N] [--method lbs|dlb|dlb-precomputed|dlb-scale]\n"
               "       [--layout instance-major|vertex-major] [--vertex-format f32|oct16|f16] [--rounds R] [--model synthetic:V,J,K]\n"
               "       DIR[:OPTIONS][@LAYOUT][%%LANES][#PATH][!small]...\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) try {
  std::uint32_t n = 4096;
  int rounds = 30;
  auto method = cs::skin::Method::kDlb;
  auto layout = cs::skin::Layout::kInstanceMajor;
  auto format = cs::skin::Format::kF32;
  std::string model = "synthetic:5002,54,4";
  std::uint32_t mv = 5002, mj = 54, mk = 4;
  std::vector<std::string> specs;
  std::vector<Variant> variants;
  try {  // bad arguments are usage errors (exit 2)
    for (int a = 1; a < argc; ++a) {
      const std::string arg = argv[a];
      const bool has_value = a + 1 < argc;
      if (arg == "--instances" && has_value) n = std::uint32_t(std::stoul(argv[++a]));
      else if (arg == "--rounds" && has_value) rounds = std::stoi(argv[++a]);
      else if (arg == "--method" && has_value) method = cs::skin::parse_method(argv[++a]);
      else if (arg == "--layout" && has_value) layout = cs::skin::parse_layout(argv[++a]);
      else if (arg == "--vertex-format" && has_value) format = cs::skin::parse_format(argv[++a]);
      else if (arg == "--model" && has_value) {
        model = argv[++a];
        if (!cs::asset::parse_synthetic(model, &mv, &mj, &mk))
          throw std::invalid_argument("--model '" + model + "': only synthetic:V,J,K models are taken here");
      }
      else if (arg.rfind("--", 0) == 0) return usage(("unknown or incomplete option " + arg).c_str());
      else specs.push_back(arg);
    }
    if (specs.empty()) return usage("no variants given");
    if (n == 0 || rounds < 1) return usage("--instances and --rounds must be positive");
    for (const auto& s : specs) {
      Variant v{s, "", s, layout, "", cs::skin::ScalePath::kRigid};
      if (const auto bang = v.dir.rfind("!small"); bang != std::string::npos && bang + 6 == v.dir.size()) {
        v.small = true;
        v.dir.resize(bang);
      }
      if (const auto hash = v.dir.rfind('#'); hash != std::string::npos) {
        v.path = cs::skin::parse_scale_path(v.dir.substr(hash + 1));
        v.dir.resize(hash);
      }
      if (const auto pc = v.dir.rfind('%'); pc != std::string::npos) {
        v.lanes = v.dir.substr(pc + 1);
        if (v.lanes != "8" && v.lanes != "16") return usage(("variant '" + s + "': lanes must be 8 or 16").c_str());
        v.dir.resize(pc);
      }
      if (const auto at = v.dir.rfind('@'); at != std::string::npos) {
        v.layout = cs::skin::parse_layout(v.dir.substr(at + 1));
        v.dir.resize(at);
      }
      if (const auto colon = v.dir.find(':'); colon != std::string::npos) {
        v.options = v.dir.substr(colon + 1);
        v.dir.resize(colon);
      }
      if (v.dir.empty()) return usage(("variant '" + s + "' names no kernel directory (use - for the embedded kernels)").c_str());
      variants.push_back(v);
    }
  } catch (const std::logic_error& e) {  // std::invalid_argument and std::out_of_range (stoul, stoi)
    return usage(e.what());
  }

  cs::cl::Runtime rt("");
  const auto c = cs::asset::make_synthetic(mv, mj, mk);
  const std::uint32_t stride = cs::skin::palette_stride(n), joints = std::uint32_t(c.joints.size());
  std::vector<cs::skin::InstancePalette> pal;
  for (const auto& s : cs::anim::varied_instances(c, n, 3, true, method == cs::skin::Method::kDlbScale))
    pal.push_back(cs::anim::instance_palette(c, s, 0.1, method));
  std::vector<cl::Buffer> palettes;  // per variant: packed for its path
  for (const auto& v : variants) {
    const auto path = std::max(v.path, cs::skin::batch_path(method, pal));
    const auto host = v.small ? cs::skin::pack_small(method, pal, path) : cs::skin::pack_palettes(method, pal, stride, path);
    palettes.emplace_back(rt.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, host.size() * 4, const_cast<float*>(host.data()));
  }
  std::vector<std::unique_ptr<cs::skin::Skinner>> skinners;
  std::size_t out_floats = 0;
  for (const auto& v : variants) {
    skinners.emplace_back(new cs::skin::Skinner(rt, cs::skin::pack_rest(c)));
    out_floats = std::max(out_floats, skinners.back()->output_floats(v.layout, n, stride, false, format));
  }
  cl::Buffer out = rt.output_buffer(out_floats * 4, CL_MEM_WRITE_ONLY);
  auto launch = [&](std::size_t k) {
    const auto path = std::max(variants[k].path, cs::skin::batch_path(method, pal));
    cl::Event ev = skinners[k]->enqueue(method, variants[k].layout, palettes[k], cs::skin::palette_entries(method, path, joints), n, stride, out,
                                        false, nullptr, format, path, nullptr, variants[k].small);
    ev.wait();
    return double(ev.getProfilingInfo<CL_PROFILING_COMMAND_END>() - ev.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-9;
  };
  // A Skinner builds its programs on its first launch, reading the kernel directory and options from
  // the environment then (Runtime::program), so each variant's are set just before it.
  for (std::size_t k = 0; k < variants.size(); ++k) {
    if (variants[k].dir == "-") unsetenv("CROWDSKIN_KERNEL_DIR");
    else setenv("CROWDSKIN_KERNEL_DIR", variants[k].dir.c_str(), 1);
    setenv("CROWDSKIN_CL_OPTIONS", variants[k].options.c_str(), 1);
    if (variants[k].lanes.empty()) unsetenv("CROWDSKIN_KERNEL_LANES");
    else setenv("CROWDSKIN_KERNEL_LANES", variants[k].lanes.c_str(), 1);
    launch(k);
  }
  std::vector<std::vector<double>> t(variants.size());
  for (int r = 0; r < rounds; ++r)
    for (std::size_t k = 0; k < variants.size(); ++k) t[k].push_back(launch(k));
  const double verts = double(c.mesh.vertex_count()) * n;
  unsetenv("CROWDSKIN_KERNEL_LANES");
  std::printf("%s %s %s N=%u, %d paired rounds\n", model.c_str(), cs::skin::method_name(method), cs::skin::format_name(format), n, rounds);
  for (std::size_t k = 0; k < variants.size(); ++k) {
    std::vector<double> ratio;
    for (int r = 0; r < rounds; ++r) ratio.push_back(t[0][r] / t[k][r]);
    std::printf("  %-40s median %6.0f  best %6.0f M v/s   speed vs the first: %.3f\n", variants[k].label.c_str(),
                verts / median(t[k]) / 1e6, verts / *std::min_element(t[k].begin(), t[k].end()) / 1e6, median(ratio));
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "crowdskin_kernel_ab: %s\n", e.what());
  return 1;
}
