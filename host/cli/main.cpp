// The crowdskin command: subcommands declared with CLI11, which generates their usage.
//
// Exit codes: 0 success; 1 a check failed; 2 bad usage, bad input or no OpenCL platform/device;
// 3 an output file could not be written.
#include "app/commands.h"
#include "app/validate.h"
#include "app/options.h"
#include "asset/generate.h"
#include "crowdskin/crowdskin.h"
#include "io/bytes.h"
#include "io/write.h"
#include "skin/contract.h"

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <functional>
#include <string>
#include <vector>

namespace {

using cs::app::kExitBadInput;
using cs::app::kExitOk;
using cs::app::kExitWriteFailed;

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


using Common = cs::app::CommandLine;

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
void add_json(CLI::App* c, Common& o) { c->add_flag("--json", o.json, "print the result as JSON (with schema_version)"); }
void add_instances(CLI::App* c, Common& o, std::uint32_t most, const char* what) {
  c->add_option("--instances", o.instances, what)->check(kWhole)->check(CLI::Range(1u, most));
}
// Everything the command line fills, alive until the chosen command runs.
struct Args {
  Common o;
  double blend_limit = cs::app::Tolerance::kBlendVsLbs;
  std::uint32_t batch = 0;
  CLI::Option* batch_opt{nullptr};
  cs::app::BakeCommand bake;
  CLI::Option* bake_instances{nullptr};
  CLI::Option* bake_clip{nullptr};
  cs::app::RenderCommand render;
  CLI::Option* render_clip{nullptr};
  std::string gen_out = cs::asset::assets_dir(), gen_scaled;
  std::function<int()> action;  // the chosen command's body
};

void declare_devices(CLI::App& app, Args& a) {
  Common& o = a.o;
  CLI::App* devices = app.add_subcommand("devices", "list every OpenCL platform and device (type, compute units, memory, OpenCL C version); exit 2 when no platform is found");
  add_json(devices, o);
  devices->callback([&a] { a.action = [&a] { return cs::app::devices_command(a.o); }; });
}

void declare_demo(CLI::App& app, Args& a) {
  CLI::App* demo = app.add_subcommand("demo", "the double-precision CPU reference on the candy-wrapper arm (paper, Fig. 4 and 6): middle-ring radius and drift per method, twist 0..180 deg");
  demo->callback([&a] { a.action = [] { return cs::app::demo_command(); }; });
}

void declare_inspect(CLI::App& app, Args& a) {
  Common& o = a.o;
  CLI::App* inspect = app.add_subcommand("inspect", "load and check a glTF model and print its parts, joints, clips, scale and the loader's warnings; exit 2 on errors");
  add_model(inspect, o, "a glTF file or synthetic:V,J,K (default: the bundled crowd character)");
  add_json(inspect, o);
  inspect->callback([&a] { a.action = [&a] { return cs::app::inspect_command(a.o); }; });
}

void declare_validate(CLI::App& app, Args& a) {
  Common& o = a.o;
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
  validate->add_option("--blend-limit", a.blend_limit, "blended vertices with a scaled joint: the most, as a fraction of the diagonal, "
                                                     "beyond DLB's rotational difference")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_fraction("--blend-limit", v); }, "FRACTION"))
      ->capture_default_str();
  validate->callback([&a] { a.action = [&a] { return cs::app::validate_command(a.o, a.blend_limit); }; });
}

void declare_run(CLI::App& app, Args& a) {
  Common& o = a.o;
  CLI::App* run = app.add_subcommand(
      "run", "the main job: animate and skin a crowd (default: the bundled character, 1000 instances, 60 frames, all methods); per method skinned vertices per second of kernel time and end to end, ms per frame, the time ratio to LBS and the fraction of the roofline measured in the run");
  run->add_option("MODEL", o.models, "glTF files or synthetic:V,J,K, one crowd of them all, the instances spread over them "
                                     "(synthetic:5002,54,4 is the paper's size)");
  add_allow_outside(run, o.access);
  add_instances(run, o, 1u << 24, "instances (default 1000)");
  run->add_option("--frames", o.frames, "frames (default 60)")->check(kWhole)->check(CLI::Range(1u, 1u << 20));
  add_methods(run, o);
  add_device(run, o);
  a.batch_opt = run->add_option("--batch", a.batch, "instances per batch at most (0: as memory allows; default 0 on CPU "
                                                             "devices, 256 elsewhere, so that poses overlap the kernels)")
                               ->check(kWhole)
                               ->check(CLI::Range(0u, 1u << 24));
  add_layout(run, o);
  add_vertex_format(run, o);
  add_seed(run, o);
  add_json(run, o);
  add_memory_cap(run, o, "the most the buffers may take, e.g. 512M or 2G (default: 75% of the device's memory); a crowd that does not fit is "
                         "skinned in groups that do");
  run->callback([&a] {
    a.action = [&a] { return cs::app::run_command(a.o, a.batch_opt->count() ? std::optional<std::uint32_t>(a.batch) : std::nullopt); };
  });
}

void declare_bake(CLI::App& app, Args& a) {
  Common& o = a.o;
  cs::app::BakeCommand& c = a.bake;
  CLI::App* bake = app.add_subcommand(
      "bake", "offline baking of a crowd for DCC tools and engines: raw frames, glb scenes, USD point caches or vertex animation textures "
              "(docs/BAKE.md); resumable, shardable over a farm (--shard, Slurm arrays, MPI ranks) and merged with --merge DIR; with "
              "--instances 1 instance 0 is the model exactly as its file animates it");
  bake->add_option("MODEL", c.b.model, "a glTF file or synthetic:V,J,K");
  add_allow_outside(bake, c.b.access);
  bake->add_option("--out", c.b.out_dir, "output directory");
  a.bake_instances = bake->add_option("--instances", c.b.instances, "instances on a grid (default 1)")->check(kWhole)->check(CLI::Range(1u, 1u << 20));
  bake->add_option("--placement", c.b.placement, "per-instance placement, CSV or JSON (docs/BAKE.md): position, heading or transform, scale, clip, time offset, speed")
      ->check(CLI::ExistingFile);
  a.bake_clip = bake->add_option("--clip", c.b.clip, "the clip, by name or index (default: clip 0)");
  bake->add_option("--frames", c.frames, "frames A:B (A..B-1), or N (0..N-1); default: the whole clip")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_frame_range(v); }, "A:B|N"));
  bake->add_option("--time", c.b.time, "time of frame 0, seconds")->capture_default_str();
  bake->add_option("--fps", c.b.fps, "frames per second")->check(CLI::PositiveNumber)->capture_default_str();
  bake->add_option("--method", c.method, "one method: " + cs::skin::method_names())
      ->check(parsed_by([](const std::string& v) { cs::skin::parse_method(v); }, "METHOD"))
      ->capture_default_str();
  bake->add_option("--format", c.format, "raw, glb, usd or vat")->check(CLI::IsMember({"raw", "glb", "usd", "vat"}))->capture_default_str();
  add_vertex_format(bake, o);
  add_seed(bake, o);
  bake->add_option("--shard", c.shard,
                   "this machine's share I/N of the frames (frames I, I + N, ...); default: from SLURM_ARRAY_TASK_ID or an MPI rank when set")
      ->check(parsed_by([](const std::string& v) { cs::app::parse_shard(v); }, "I/N"));
  bake->add_option("--merge", c.merge, "check that every shard's manifest in DIR is complete and write DIR/manifest.json (no baking)");
  bake->add_flag("--quiet,-q", c.quiet, "no progress (default: a bar on a terminal, else a line every --progress-every seconds)");
  bake->add_option("--progress-every", c.b.progress_interval, "seconds between progress lines when stderr is not a terminal")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  bake->add_option("--vat-max-width", c.b.vat_max_width, "VAT: texels per row at most")->check(kWhole)->check(CLI::Range(1u, 65536u))->capture_default_str();
  bake->add_option("--vat-max-rows", c.b.vat_max_rows, "VAT: rows per texture page at most")->check(kWhole)->check(CLI::Range(1u, 65536u))->capture_default_str();
  bake->add_flag("--vat-half", c.b.vat_half, "VAT: EXR pages in half floats (default float32)");
  bake->add_option("--vat-png-level", c.b.vat_png_level, "VAT: zlib level of the 16-bit PNG pages, 0 (stored) to 9")->check(kWhole)->check(CLI::Range(0, 9))->capture_default_str();
  add_device(bake, o);
  add_memory_cap(bake, o, "the most the buffers may take, e.g. 256M or 2G (default: 75% of the device's memory); a crowd that does not fit is "
                          "skinned and written in groups that do (raw, usd, vat)");
  bake->callback([&a] {
    a.action = [&a] {
      a.bake.instances_given = a.bake_instances->count() > 0;
      a.bake.clip_given = a.bake_clip->count() > 0;
      return cs::app::bake_command(a.bake, a.o);
    };
  });
}

void declare_render(CLI::App& app, Args& a) {
  Common& o = a.o;
  cs::app::RenderCommand& c = a.render;
  CLI::App* render = app.add_subcommand(
      "render", "a picture: one panel per method and time, the same camera (several models: a row each, framed on its own meshes); --color error colours each vertex by its distance to --against");
  render->add_option("MODEL", c.r.model, "glTF files, comma-separated (default: the bundled crowd character)");
  add_allow_outside(render, c.r.access);
  render->add_option("--out", c.r.out, "the picture, a .png file")
      ->required()
      ->check(parsed_by([](const std::string& v) { cs::app::require_png_name(v); }, "FILE.png"));
  render->add_option("--method", c.methods, "methods, comma-separated: " + cs::skin::method_names() + ", qlb, dib")
      ->capture_default_str();
  a.render_clip = render->add_option("--clip", c.r.clip, "the clip, by name or index (default: clip 0)");
  render->add_option("--time", c.times, "times in seconds, comma-separated")->capture_default_str();
  render->add_option("--instances", c.r.instances, "instances on a grid")->check(kWhole)->check(CLI::Range(1u, 4096u))->capture_default_str();
  render->add_option("--color,--colour", c.colour, "shaded, error, normal or checker")
      ->check(CLI::IsMember({"shaded", "error", "normal", "checker"}))
      ->capture_default_str();
  render->add_option("--against", c.r.against, "for --color error: a method, or 'kernel' (the OpenCL kernel against the reference)")
      ->capture_default_str();
  render->add_option("--size", c.size, "picture size WxH (64..8192 each; default 1200x600)");
  render->add_option("--offset", c.offset, "X,Y,Z: move the model's origin (its joints away from it: QLB's drift shows)");
  render->add_option("--view", c.view, "AZIMUTH,ELEVATION in degrees (default 30,15)");
  add_device(render, o);
  render->callback([&a] {
    a.action = [&a] {
      a.render.clip_given = a.render_clip->count() > 0;
      return cs::app::render_command(a.render, a.o);
    };
  });
}

void declare_gen_assets(CLI::App& app, Args& a) {
  CLI::App* gen = app.add_subcommand("gen-assets", "write the project's generated characters (.glb)");
  gen->add_option("--out", a.gen_out, "directory (default: the source tree's assets/)");
  gen->add_option("--scaled-rigs", a.gen_scaled, "write the rigs with scale (scaled armatures, shear, mirror) to this directory instead");
  gen->callback([&a] { a.action = [&a] { return cs::app::gen_assets_command(a.gen_out, a.gen_scaled); }; });
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"OpenCL compute skinning for crowds: dual quaternion linear blending (DLB, Kavan et al. 2008) with per-vertex antipodality, and linear blend skinning (LBS).",
               "crowdskin"};
  app.set_version_flag("--version", std::string("crowdskin ") + crowdskin::version());
  app.footer(kFooter);
  app.require_subcommand(1);
  app.fallthrough(false);

  Args a;
  for (auto declare : {declare_devices, declare_demo, declare_inspect, declare_validate, declare_run, declare_bake, declare_render,
                       declare_gen_assets})
    declare(app, a);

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
  return guarded(a.action);
}
