// The crowdskin command: subcommands declared with CLI11, which generates their usage.
//
// Exit codes: 0 success; 1 a check failed; 2 bad usage, bad input or no OpenCL platform/device;
// 3 an output file could not be written.
#include "app/bake.h"
#include "app/inspect.h"
#include "app/options.h"
#include "app/render.h"
#include "app/run.h"
#include "app/validate.h"
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/scaled_rigs.h"
#include "cl/devices.h"
#include "cl/runtime.h"
#include "demo/candy_wrapper.h"
#include "io/bytes.h"
#include "io/write.h"
#include "ref/skin.h"

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <functional>
#include <string>
#include <vector>

namespace {

constexpr int kExitOk = 0;
constexpr int kExitCheckFailed = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitWriteFailed = 3;

const char* kFooter =
    "exit codes: 0 success, 1 a check failed, 2 bad usage, bad input or no OpenCL platform/device,\n"
    "            3 an output file could not be written (full disk, unwritable directory)";

// Runs a command's body and turns the errors it may raise into a message and the documented exit code.
int guarded(const std::function<int()>& body) {
  try {
    return body();
  } catch (const cs::io::WriteError& e) {
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitWriteFailed;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "crowdskin: out of memory: this machine (or its memory limit, ulimit -v) could not give the command the memory it "
                         "asked for; skin fewer instances, a smaller model, or give run and bake a --memory-cap\n");
    return kExitBadInput;
  } catch (const std::exception& e) {  // LoadError, NoDevice, NoPlatform, invalid_argument, OpenCL errors
    std::fprintf(stderr, "crowdskin: %s\n", e.what());
    return kExitBadInput;
  }
}

// A CLI11 check from one of our parsers: the parser's message is the error.
CLI::Validator parsed_by(const std::function<void(const std::string&)>& parse, const std::string& what) {
  return CLI::Validator(
      [parse](std::string& v) -> std::string {
        try {
          parse(v);
          return {};
        } catch (const std::invalid_argument& e) {
          return e.what();
        }
      },
      what);
}

// A whole number as people type it: digits only (CLI11 alone takes " 2", "+2" and "0x2").
const CLI::Validator kWhole(
    [](std::string& v) -> std::string {
      if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos) return "'" + v + "' is not a whole number (digits only)";
      return {};
    },
    "N");

// An option given with an empty value ("--clip ''") is an error, not the option's default.
void require_not_empty(const CLI::Option* opt, const std::string& value) {
  if (opt->count() > 0 && value.empty())
    throw std::invalid_argument(opt->get_name() + " '': give a value, or leave the option out for its default");
}

// The options several subcommands share, with one name and one set of values each.
struct Common {
  std::string model, device, methods = "all", layout = "instance-major", vertex_format = "f32";
  std::vector<std::string> models;  // run's MODEL...
  std::uint32_t instances{0}, frames{0};
  std::uint64_t seed{1};
  bool json{false};
  std::string memory_cap;  // --memory-cap SIZE
  cs::asset::FileAccess access;  // --allow-outside DIR
};

void add_allow_outside(CLI::App* c, cs::asset::FileAccess& a) {
  c->add_option("--allow-outside", a.allow_outside,
                "a folder outside the model's own whose files the model may reference (repeatable; default: only the model's folder, SECURITY.md)");
}
void add_model(CLI::App* c, Common& o, const char* what) {
  c->add_option("MODEL", o.model, what);
  add_allow_outside(c, o.access);
}
void add_device(CLI::App* c, Common& o) {
  c->add_option("--device", o.device, "OpenCL device: an index, or part of a platform or device name (see 'crowdskin devices')");
}
void add_methods(CLI::App* c, Common& o) {
  c->add_option("--method", o.methods, "methods, comma-separated, or all (" + cs::skin::method_names() + ")")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_methods(v); }, "LIST"))
      ->capture_default_str();
}
void add_layout(CLI::App* c, Common& o) {
  c->add_option("--layout", o.layout, "output layout: " + cs::skin::layout_names())
      ->check(parsed_by([](const std::string& v) { cs::skin::parse_layout(v); }, "LAYOUT"))
      ->capture_default_str();
}
void add_vertex_format(CLI::App* c, Common& o) {
  c->add_option("--vertex-format", o.vertex_format, "output vertex format: " + cs::skin::format_names())
      ->check(parsed_by([](const std::string& v) { cs::skin::parse_format(v); }, "FORMAT"))
      ->capture_default_str();
}
void add_seed(CLI::App* c, Common& o) { c->add_option("--seed", o.seed, "seed of the crowd's variety")->check(kWhole)->capture_default_str(); }
void add_memory_cap(CLI::App* c, Common& o, const char* what) {
  c->add_option("--memory-cap", o.memory_cap, what)
      ->check(parsed_by([](const std::string& v) { cs::io::parse_bytes("--memory-cap", v); }, "SIZE"));
}
std::size_t memory_cap_of(const Common& o) { return o.memory_cap.empty() ? 0 : std::size_t(cs::io::parse_bytes("--memory-cap", o.memory_cap)); }
void add_json(CLI::App* c, Common& o) { c->add_flag("--json", o.json, "print the result as JSON (with schema_version)"); }
void add_instances(CLI::App* c, Common& o, std::uint32_t most, const char* what) {
  c->add_option("--instances", o.instances, what)->check(kWhole)->check(CLI::Range(1u, most));
}
std::string model_or_default(const Common& o) { return o.model.empty() ? cs::asset::default_model_path() : o.model; }

int cmd_devices(const Common& o) {
  const auto devices = cs::cl::list_devices();
  std::fputs((o.json ? cs::cl::devices_json(devices) : cs::cl::format_devices(devices)).c_str(), stdout);
  return kExitOk;
}

int cmd_demo() {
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
  std::printf("rest radius is 1: LBS collapses towards the axis at 180 deg (candy wrapper), DLB and DIB keep it, QLB keeps the radius but its ring drifts off the axis because it blends translations about the origin.\n");
  return kExitOk;
}

cs::asset::LoadOptions model_options(const Common& o) {
  cs::asset::LoadOptions lo;
  lo.access = o.access;
  return lo;
}

int cmd_inspect(const Common& o) {
  const std::string model = model_or_default(o);
  const auto c = cs::asset::load_model(model, model_options(o));
  std::fputs((o.json ? cs::app::inspect_json(model, c) : cs::app::inspect_text(model, c)).c_str(), stdout);
  return kExitOk;
}

int cmd_validate(const Common& o, double blend_limit) {
  const std::string model = model_or_default(o);
  const auto c = cs::asset::load_model(model, model_options(o));
  cs::cl::Runtime rt(o.device);
  cs::app::ValidateOptions opt;
  opt.methods = cs::app::parse_methods(o.methods);
  if (o.instances) opt.instances = o.instances;
  if (o.frames) opt.frames = o.frames;
  opt.seed = o.seed;
  opt.layout = cs::skin::parse_layout(o.layout);
  opt.format = cs::skin::parse_format(o.vertex_format);
  opt.blend_rel = blend_limit;
  const auto reports = cs::app::validate(rt, c, opt);
  std::fputs((o.json ? cs::app::validate_json(rt, model, opt, reports) : cs::app::validate_table(rt, model, opt, reports)).c_str(), stdout);
  for (const auto& r : reports)
    if (!r.pass()) return kExitCheckFailed;
  return kExitOk;
}

int cmd_run(const Common& o, const CLI::Option* batch_opt, std::uint32_t batch) {
  cs::app::RunOptions opt;
  opt.models = o.models.empty() ? std::vector<std::string>{cs::asset::default_model_path()} : o.models;
  if (o.instances) opt.instances = o.instances;
  if (o.frames) opt.frames = o.frames;
  opt.methods = cs::app::parse_methods(o.methods);
  opt.device = o.device;
  opt.seed = o.seed;
  opt.layout = cs::skin::parse_layout(o.layout);
  opt.format = cs::skin::parse_format(o.vertex_format);
  if (batch_opt->count()) opt.max_batch = batch;
  opt.memory_cap = memory_cap_of(o);
  opt.access = o.access;
  opt.progress = cs::app::progress_mode_for_stderr(false);
  const auto r = cs::app::run_crowd(opt);
  std::fputs((o.json ? cs::app::run_json(r) : cs::app::run_table(r)).c_str(), stdout);
  return kExitOk;
}

int cmd_gen_assets(const std::string& out, const std::string& scaled) {
  if (!scaled.empty()) {  // the rigs with scale of asset/scaled_rigs.h, not bundled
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
    cs::asset::save_gltf(g.make(), path);
    const auto back = cs::asset::load_gltf(path);  // every generated asset passes validation
    std::printf("wrote %s: %zu vertices, %zu joints, max %d influences, %zu clips, %zu warnings\n", path.c_str(),
                back.mesh.vertex_count(), back.joints.size(), back.max_influences(), back.clips.size(), back.warnings.size());
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"OpenCL compute skinning for crowds: dual quaternion linear blending (DLB, Kavan et al. 2008) with per-vertex antipodality, and linear blend skinning (LBS).",
               "crowdskin"};
  app.set_version_flag("--version", std::string("crowdskin ") + crowdskin::version());
  app.footer(kFooter);
  app.require_subcommand(1);
  app.fallthrough(false);

  Common o;
  std::function<int()> action;

  CLI::App* devices = app.add_subcommand("devices", "list every OpenCL platform and device (type, compute units, memory, OpenCL C version); exit 2 when no platform is found");
  add_json(devices, o);
  devices->callback([&] { action = [&] { return cmd_devices(o); }; });

  CLI::App* demo = app.add_subcommand("demo", "the double-precision CPU reference on the candy-wrapper arm (paper, Fig. 4 and 6): middle-ring radius and drift per method, twist 0..180 deg");
  demo->callback([&] { action = [] { return cmd_demo(); }; });

  CLI::App* inspect = app.add_subcommand("inspect", "load and check a glTF model and print its parts, joints, clips, scale and the loader's warnings; exit 2 on errors");
  add_model(inspect, o, "a glTF file or synthetic:V,J,K (default: the bundled crowd character)");
  add_json(inspect, o);
  inspect->callback([&] { action = [&] { return cmd_inspect(o); }; });

  double blend_limit = cs::app::Tolerance::kBlendVsLbs;
  CLI::App* validate = app.add_subcommand(
      "validate",
      "skin MODEL through the engine (a Service on the device: batches of 1..8 and --instances, a hidden instance, LOD 1, each scale path) and with the double-precision reference: per method and kernel variant the position and normal errors and non-finite outputs; against glTF's LBS, vertices with one matrix within the tolerance and blends with a scaled joint within the blend limit; the scale path and why. Exit 0 when every method passes, 1 when one does not");
  add_model(validate, o, "a glTF file or synthetic:V,J,K (default: the bundled crowd character)");
  add_methods(validate, o);
  add_instances(validate, o, 1u << 24, "the largest batch (default 17); batches of 1..8 and the scale-path groups run too");
  validate->add_option("--frames", o.frames, "frames (default 4)")->check(kWhole)->check(CLI::Range(1u, 1u << 20));
  add_layout(validate, o);
  add_vertex_format(validate, o);
  add_seed(validate, o);
  add_device(validate, o);
  add_json(validate, o);
  validate->add_option("--blend-limit", blend_limit, "blended vertices with a scaled joint: the most, as a fraction of the diagonal, "
                                                     "beyond DLB's rotational difference")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_fraction("--blend-limit", v); }, "FRACTION"))
      ->capture_default_str();
  validate->callback([&] { action = [&] { return cmd_validate(o, blend_limit); }; });

  std::uint32_t batch = 0;
  CLI::App* run = app.add_subcommand(
      "run", "the main job: animate and skin a crowd (default: the bundled character, 1000 instances, 60 frames, all methods); per method skinned vertices per second of kernel time and end to end, ms per frame, the time ratio to LBS and the fraction of the roofline measured in the run");
  run->add_option("MODEL", o.models, "glTF files or synthetic:V,J,K, one crowd of them all, the instances spread over them "
                                     "(synthetic:5002,54,4 is the paper's size)");
  add_allow_outside(run, o.access);
  add_instances(run, o, 1u << 24, "instances (default 1000)");
  run->add_option("--frames", o.frames, "frames (default 60)")->check(kWhole)->check(CLI::Range(1u, 1u << 20));
  add_methods(run, o);
  add_device(run, o);
  CLI::Option* batch_opt = run->add_option("--batch", batch, "instances per batch at most (0: as memory allows; default 0 on CPU "
                                                             "devices, 256 elsewhere, so that poses overlap the kernels)")
                               ->check(kWhole)
                               ->check(CLI::Range(0u, 1u << 24));
  add_layout(run, o);
  add_vertex_format(run, o);
  add_seed(run, o);
  add_json(run, o);
  add_memory_cap(run, o, "the most the buffers may take, e.g. 512M or 2G (default: 75% of the device's memory); a crowd that does not fit is "
                         "skinned in groups that do");
  run->callback([&] { action = [&] { return cmd_run(o, batch_opt, batch); }; });

  cs::app::BakeOptions b;
  std::string bake_method = "dlb", bake_frames, bake_shard, bake_format = "raw", bake_merge;
  bool bake_quiet = false;
  CLI::App* bake = app.add_subcommand(
      "bake", "offline baking of a crowd for DCC tools and engines: raw frames, glb scenes, USD point caches or vertex animation textures "
              "(docs/BAKE.md); resumable, shardable over a farm (--shard, Slurm arrays, MPI ranks) and merged with --merge DIR; with "
              "--instances 1 instance 0 is the model exactly as its file animates it");
  bake->add_option("MODEL", b.model, "a glTF file or synthetic:V,J,K");
  add_allow_outside(bake, b.access);
  bake->add_option("--out", b.out_dir, "output directory");
  auto* inst_opt = bake->add_option("--instances", b.instances, "instances on a grid (default 1)")->check(kWhole)->check(CLI::Range(1u, 1u << 20));
  bake->add_option("--placement", b.placement, "per-instance placement, CSV or JSON (docs/BAKE.md): position, heading or transform, scale, clip, time offset, speed")
      ->check(CLI::ExistingFile);
  CLI::Option* bake_clip = bake->add_option("--clip", b.clip, "the clip, by name or index (default: clip 0)");
  bake->add_option("--frames", bake_frames, "frames A:B (A..B-1), or N (0..N-1); default: the whole clip")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_frame_range(v); }, "A:B|N"));
  bake->add_option("--time", b.time, "time of frame 0, seconds")->capture_default_str();
  bake->add_option("--fps", b.fps, "frames per second")->check(CLI::PositiveNumber)->capture_default_str();
  bake->add_option("--method", bake_method, "one method: " + cs::skin::method_names())
      ->check(parsed_by([](const std::string& v) { cs::skin::parse_method(v); }, "METHOD"))
      ->capture_default_str();
  bake->add_option("--format", bake_format, "raw, glb, usd or vat")->check(CLI::IsMember({"raw", "glb", "usd", "vat"}))->capture_default_str();
  add_vertex_format(bake, o);
  add_seed(bake, o);
  bake->add_option("--shard", bake_shard,
                   "this machine's share I/N of the frames (frames I, I + N, ...); default: from SLURM_ARRAY_TASK_ID or an MPI rank when set")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_shard(v); }, "I/N"));
  bake->add_option("--merge", bake_merge, "check that every shard's manifest in DIR is complete and write DIR/manifest.json (no baking)");
  bake->add_flag("--quiet,-q", bake_quiet, "no progress (default: a bar on a terminal, else a line every --progress-every seconds)");
  bake->add_option("--progress-every", b.progress_interval, "seconds between progress lines when stderr is not a terminal")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  bake->add_option("--vat-max-width", b.vat_max_width, "VAT: texels per row at most")->check(kWhole)->check(CLI::Range(1u, 65536u))->capture_default_str();
  bake->add_option("--vat-max-rows", b.vat_max_rows, "VAT: rows per texture page at most")->check(kWhole)->check(CLI::Range(1u, 65536u))->capture_default_str();
  bake->add_flag("--vat-half", b.vat_half, "VAT: EXR pages in half floats (default float32)");
  bake->add_option("--vat-png-level", b.vat_png_level, "VAT: zlib level of the 16-bit PNG pages, 0 (stored) to 9")->check(kWhole)->check(CLI::Range(0, 9))->capture_default_str();
  add_device(bake, o);
  add_memory_cap(bake, o, "the most the buffers may take, e.g. 256M or 2G (default: 75% of the device's memory); a crowd that does not fit is "
                          "skinned and written in groups that do (raw, usd, vat)");
  bake->callback([&] {
    action = [&] {
      if (const char* py = std::getenv("CROWDSKIN_PYTHON"); py && *py) b.python = py;
      if (!bake_merge.empty()) {
        if (!b.model.empty()) throw std::invalid_argument("bake --merge DIR takes no MODEL: it merges the shards already in DIR");
        const auto m = cs::app::merge_bake(bake_merge, b.python);
        std::printf("merged %u shards, %u frames, into %s\n", m.shards, m.frames, m.manifest.c_str());
        return kExitOk;
      }
      if (b.model.empty()) throw std::invalid_argument("bake needs MODEL (a glTF file), or --merge DIR");
      require_not_empty(bake_clip, b.clip);
      if (b.out_dir.empty()) throw std::invalid_argument("bake needs --out DIR");
      b.instances_given = inst_opt->count() > 0;
      b.method = cs::skin::parse_method(bake_method);
      b.format = cs::app::parse_bake_format(bake_format);
      b.vertex_format = cs::skin::parse_format(o.vertex_format);
      b.seed = o.seed;
      b.device = o.device;
      b.memory_cap = memory_cap_of(o);
      if (!bake_frames.empty()) std::tie(b.frame_begin, b.frame_end) = cs::app::parse_frame_range(bake_frames);
      const auto shard = cs::app::choose_shard(bake_shard, [](const char* n) { return std::getenv(n); });
      b.shard_index = shard.index;
      b.shard_count = shard.count;
      b.progress = cs::app::progress_mode_for_stderr(bake_quiet);
      if (!shard.source.empty() && shard.source != "--shard" && !bake_quiet)
        std::fprintf(stderr, "bake: shard %u/%u from %s\n", shard.index, shard.count, shard.source.c_str());
      const auto r = cs::app::bake(b);
      std::printf("baked %u frames (%u already complete) into %s; manifest %s\n", r.frames_written, r.frames_skipped, b.out_dir.c_str(),
                  r.manifest.c_str());
      return kExitOk;
    };
  });

  cs::app::RenderOptions r;
  std::string render_methods = "lbs,dlb", render_times = "0", render_colour = "shaded", render_size, render_offset, render_view;
  CLI::App* render = app.add_subcommand(
      "render", "a picture: one panel per method and time, the same camera (several models: a row each, framed on its own meshes); --color error colours each vertex by its distance to --against");
  render->add_option("MODEL", r.model, "glTF files, comma-separated (default: the bundled crowd character)");
  add_allow_outside(render, r.access);
  render->add_option("--out", r.out, "the picture, a .png file")
      ->required()
      ->check(parsed_by([](const std::string& v) { cs::app::require_png_name(v); }, "FILE.png"));
  render->add_option("--method", render_methods, "methods, comma-separated: " + cs::skin::method_names() + ", qlb, dib")
      ->capture_default_str();
  CLI::Option* render_clip = render->add_option("--clip", r.clip, "the clip, by name or index (default: clip 0)");
  render->add_option("--time", render_times, "times in seconds, comma-separated")->capture_default_str();
  render->add_option("--instances", r.instances, "instances on a grid")->check(kWhole)->check(CLI::Range(1u, 4096u))->capture_default_str();
  render->add_option("--color,--colour", render_colour, "shaded, error, normal or checker")
      ->check(CLI::IsMember({"shaded", "error", "normal", "checker"}))
      ->capture_default_str();
  render->add_option("--against", r.against, "for --color error: a method, or 'kernel' (the OpenCL kernel against the reference)")
      ->capture_default_str();
  render->add_option("--size", render_size, "picture size WxH (64..8192 each; default 1200x600)");
  render->add_option("--offset", render_offset, "X,Y,Z: move the model's origin (its joints away from it: QLB's drift shows)");
  render->add_option("--view", render_view, "AZIMUTH,ELEVATION in degrees (default 30,15)");
  add_device(render, o);
  render->callback([&] {
    action = [&] {
      if (r.model.empty()) r.model = cs::asset::default_model_path();
      require_not_empty(render_clip, r.clip);
      r.methods = cs::app::split_list(render_methods);
      r.times = cs::app::parse_numbers("--time", render_times, 0);
      r.colour = render_colour == "error"    ? cs::app::RenderOptions::Colour::kError
                 : render_colour == "normal" ? cs::app::RenderOptions::Colour::kNormal
                 : render_colour == "checker" ? cs::app::RenderOptions::Colour::kChecker
                                              : cs::app::RenderOptions::Colour::kShaded;
      if (!render_size.empty()) std::tie(r.width, r.height) = cs::app::parse_size(render_size);
      if (!render_offset.empty()) {
        const auto p = cs::app::parse_numbers("--offset", render_offset, 3);
        r.root_offset = glm::dvec3(p[0], p[1], p[2]);
      }
      if (!render_view.empty()) {
        const auto p = cs::app::parse_numbers("--view", render_view, 2);
        r.azimuth = p[0];
        r.elevation = p[1];
      }
      r.device = o.device;
      const auto reports = cs::app::render(r);
      std::printf("wrote %s (%zu panels)\n", r.out.c_str(), reports.size());
      if (r.colour == cs::app::RenderOptions::Colour::kError)
        for (const auto& p : reports)
          std::printf("  %s: max distance to %s %.6g %s\n", p.label.c_str(), r.against.c_str(), p.max_error,
                      r.model.find(',') != std::string::npos ? "of the row's diagonal" : "model units");
      return kExitOk;
    };
  });

  std::string gen_out = cs::asset::assets_dir(), gen_scaled;
  CLI::App* gen = app.add_subcommand("gen-assets", "write the project's generated characters (.glb)");
  gen->add_option("--out", gen_out, "directory (default: the source tree's assets/)");
  gen->add_option("--scaled-rigs", gen_scaled, "write the rigs with scale (scaled armatures, shear, mirror) to this directory instead");
  gen->callback([&] { action = [&] { return cmd_gen_assets(gen_out, gen_scaled); }; });

  if (argc < 2) {
    std::fputs(app.help().c_str(), stderr);
    return kExitBadInput;
  }
  if (argv[1][0] != '-') {
    try {
      app.get_subcommand(argv[1]);
    } catch (const CLI::OptionNotFound&) {
      std::fprintf(stderr, "crowdskin: unknown command '%s'\n(run 'crowdskin --help' for the commands)\n", argv[1]);
      return kExitBadInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    CLI::App* sub = app.get_subcommands().empty() ? &app : app.get_subcommands().front();
    std::fputs(sub->help().c_str(), stdout);
    return kExitOk;
  } catch (const CLI::CallForVersion& e) {
    std::printf("%s\n", e.what());
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    const auto subs = app.get_subcommands();
    std::fprintf(stderr, "crowdskin: %s%s\n(run 'crowdskin %s--help' for usage)\n", subs.empty() ? "" : (subs.front()->get_name() + ": ").c_str(),
                 e.what(), subs.empty() ? "" : (subs.front()->get_name() + " ").c_str());
    return kExitBadInput;
  }
  return guarded(action);
}
