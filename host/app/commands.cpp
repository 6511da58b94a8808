#include "app/commands.h"

#include "anim/crowd.h"
#include "app/inspect.h"
#include "app/options.h"
#include "app/run.h"
#include "app/validate.h"
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/scaled_rigs.h"
#include "cl/devices.h"
#include "cl/runtime.h"
#include "demo/candy_wrapper.h"
#include "io/bytes.h"
#include "ref/skin.h"

#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace cs::app {

namespace {
std::string model_or_default(const CommandLine& o) { return o.model.empty() ? asset::default_model_path() : o.model; }
std::size_t memory_cap_of(const CommandLine& o) { return o.memory_cap.empty() ? 0 : std::size_t(io::parse_bytes("--memory-cap", o.memory_cap)); }
// An option given with an empty value ("--clip ''") is an error, not the option's default.
void require_not_empty(bool given, const char* name, const std::string& value) {
  if (given && value.empty()) throw std::invalid_argument(std::string(name) + " '': give a value, or leave the option out for its default");
}
asset::LoadOptions model_options(const CommandLine& o) {
  asset::LoadOptions lo;
  lo.access = o.access;
  return lo;
}
}  // namespace

int devices_command(const CommandLine& o) {
  const auto devices = cl::list_devices();
  std::fputs((o.json ? cl::devices_json(devices) : cl::format_devices(devices)).c_str(), stdout);
  return kExitOk;
}

int demo_command() {
  // Joint 1 sits 3 units from the model origin, so QLB's drift (Fig. 6) shows.
  const auto c = demo::make_candy_wrapper(21, 32, glm::dvec3(0.0, 3.0, 0.0));
  std::printf("candy-wrapper arm: %zu vertices, 2 joints, middle ring 0.5/0.5, joint 1 at distance 3 from the origin\n",
              c.mesh.vertex_count());
  std::printf("%8s  %-22s %-22s %-22s %-22s\n", "twist", "LBS radius/drift", "DLB radius/drift", "QLB radius/drift",
              "DIB radius/drift");
  for (int deg = 0; deg <= 180; deg += 30) {
    const double a = glm::radians(double(deg));
    const auto dqs = demo::twist_palette(c, a);
    const auto mats = demo::twist_palette_matrices(c, a);
    const ref::Skinned r[4] = {ref::skin_lbs(c.mesh, mats), ref::skin_dlb(c.mesh, dqs),
                                   ref::skin_qlb(c.mesh, dqs), ref::skin_dib(c.mesh, dqs)};
    std::printf("%6d deg", deg);
    for (const auto& s : r) {
      const auto st = demo::ring_stats(c, s.positions, c.middle_ring());
      std::printf("  %9.6f / %-9.6f", st.mean_radius, st.centre_drift);
    }
    std::printf("\n");
  }
  std::printf("rest radius is 1: LBS collapses towards the axis at 180 deg (candy wrapper), DLB and DIB keep it, QLB keeps the radius but its ring drifts off the axis because it blends translations about the origin.\n");
  return kExitOk;
}

int inspect_command(const CommandLine& o) {
  const std::string model = model_or_default(o);
  const auto c = asset::load_model(model, model_options(o));
  std::fputs((o.json ? inspect_json(model, c) : inspect_text(model, c)).c_str(), stdout);
  return kExitOk;
}

int validate_command(const CommandLine& o, double blend_limit) {
  const std::string model = model_or_default(o);
  const auto c = asset::load_model(model, model_options(o));
  cl::Runtime rt(o.device);
  ValidateOptions opt;
  opt.methods = parse_methods(o.methods);
  if (o.instances) opt.instances = o.instances;
  if (o.frames) opt.frames = o.frames;
  opt.seed = o.seed;
  opt.layout = skin::parse_layout(o.layout);
  opt.format = skin::parse_format(o.vertex_format);
  opt.blend_rel = blend_limit;
  const auto reports = validate(rt, c, opt);
  std::fputs((o.json ? validate_json(rt, model, opt, reports) : validate_table(rt, model, opt, reports)).c_str(), stdout);
  for (const auto& r : reports)
    if (!r.pass()) return kExitCheckFailed;
  return kExitOk;
}

int run_command(const CommandLine& o, std::optional<std::uint32_t> batch) {
  RunOptions opt;
  opt.models = o.models.empty() ? std::vector<std::string>{asset::default_model_path()} : o.models;
  if (o.instances) opt.instances = o.instances;
  if (o.frames) opt.frames = o.frames;
  opt.methods = parse_methods(o.methods);
  opt.device = o.device;
  opt.seed = o.seed;
  opt.layout = skin::parse_layout(o.layout);
  opt.format = skin::parse_format(o.vertex_format);
  opt.max_batch = batch;
  opt.memory_cap = memory_cap_of(o);
  opt.access = o.access;
  opt.progress = progress_mode_for_stderr(false);
  const auto r = run_crowd(opt);
  std::fputs((o.json ? run_json(r) : run_table(r)).c_str(), stdout);
  return kExitOk;
}

int gen_assets_command(const std::string& out, const std::string& scaled) {
  if (!scaled.empty()) {  // the rigs with scale of asset/scaled_rigs.h, not bundled
    for (const auto& r : asset::scaled_rigs()) {
      const std::string path = scaled + "/" + r.name + ".glb";
      asset::save_gltf(r.character, path);
      const auto back = asset::load_gltf(path);
      std::printf("wrote %s: %zu vertices, %zu joints; %s\n  scale: %s\n", path.c_str(), back.mesh.vertex_count(), back.joints.size(),
                  r.description.c_str(), anim::rig_scale(back).summary().c_str());
    }
    return kExitOk;
  }
  for (const auto& g : asset::generated_assets()) {
    const std::string path = out + "/" + g.file;
    asset::save_gltf(g.make(), path);
    const auto back = asset::load_gltf(path);  // every generated asset passes validation
    std::printf("wrote %s: %zu vertices, %zu joints, max %d influences, %zu clips, %zu warnings\n", path.c_str(),
                back.mesh.vertex_count(), back.joints.size(), back.max_influences(), back.clips.size(), back.warnings.size());
  }
  return kExitOk;
}

int bake_command(BakeCommand c, const CommandLine& o) {
  BakeOptions& b = c.b;
  if (const char* py = std::getenv("CROWDSKIN_PYTHON"); py && *py) b.python = py;
  if (!c.merge.empty()) {
    if (!b.model.empty()) throw std::invalid_argument("bake --merge DIR takes no MODEL: it merges the shards already in DIR");
    const auto m = merge_bake(c.merge, b.python);
    std::printf("merged %u shards, %u frames, into %s\n", m.shards, m.frames, m.manifest.c_str());
    return kExitOk;
  }
  if (b.model.empty()) throw std::invalid_argument("bake needs MODEL (a glTF file), or --merge DIR");
  require_not_empty(c.clip_given, "--clip", b.clip);
  if (b.out_dir.empty()) throw std::invalid_argument("bake needs --out DIR");
  b.instances_given = c.instances_given;
  b.method = skin::parse_method(c.method);
  b.format = parse_bake_format(c.format);
  b.vertex_format = skin::parse_format(o.vertex_format);
  b.seed = o.seed;
  b.device = o.device;
  b.memory_cap = memory_cap_of(o);
  if (!c.frames.empty()) std::tie(b.frame_begin, b.frame_end) = parse_frame_range(c.frames);
  const auto shard = choose_shard(c.shard, [](const char* n) { return std::getenv(n); });
  b.shard_index = shard.index;
  b.shard_count = shard.count;
  b.progress = progress_mode_for_stderr(c.quiet);
  if (!shard.source.empty() && shard.source != "--shard" && !c.quiet)
    std::fprintf(stderr, "bake: shard %u/%u from %s\n", shard.index, shard.count, shard.source.c_str());
  const auto r = bake(b);
  std::printf("baked %u frames (%u already complete) into %s; manifest %s\n", r.frames_written, r.frames_skipped, b.out_dir.c_str(),
              r.manifest.c_str());
  return kExitOk;
}

int render_command(RenderCommand c, const CommandLine& o) {
  RenderOptions& r = c.r;
  if (r.model.empty()) r.model = asset::default_model_path();
  require_not_empty(c.clip_given, "--clip", r.clip);
  r.methods = split_list(c.methods);
  r.times = parse_numbers("--time", c.times, 0);
  r.colour = c.colour == "error"    ? RenderOptions::Colour::kError
             : c.colour == "normal" ? RenderOptions::Colour::kNormal
             : c.colour == "checker" ? RenderOptions::Colour::kChecker
                                          : RenderOptions::Colour::kShaded;
  if (!c.size.empty()) std::tie(r.width, r.height) = parse_size(c.size);
  if (!c.offset.empty()) {
    const auto p = parse_numbers("--offset", c.offset, 3);
    r.root_offset = glm::dvec3(p[0], p[1], p[2]);
  }
  if (!c.view.empty()) {
    const auto p = parse_numbers("--view", c.view, 2);
    r.azimuth = p[0];
    r.elevation = p[1];
  }
  r.device = o.device;
  const auto reports = render(r);
  std::printf("wrote %s (%zu panels)\n", r.out.c_str(), reports.size());
  if (r.colour == RenderOptions::Colour::kError)
    for (const auto& p : reports)
      std::printf("  %s: max distance to %s %.6g %s\n", p.label.c_str(), r.against.c_str(), p.max_error,
                  r.model.find(',') != std::string::npos ? "of the row's diagonal" : "model units");
  return kExitOk;
}

}  // namespace cs::app
