// The commands' bodies (cli/main.cpp declares the commands with CLI11 and fills these): each takes
// what the command line gave, parses the rest with app/options.h's parsers, runs, prints what it did
// and returns the exit code. Errors are exceptions (cli/main.cpp turns them into messages and codes).
#pragma once

#include "app/bake.h"
#include "app/render.h"
#include "asset/file_access.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cs::app {

// Exit codes: 0 success; 1 a check failed; 2 bad usage, bad input or no OpenCL platform/device;
// 3 an output file could not be written.
constexpr int kExitOk = 0;
constexpr int kExitCheckFailed = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitWriteFailed = 3;

// The options several commands share, as given (one name and one set of values each).
struct CommandLine {
  std::string model, device, methods = "all", layout = "instance-major", vertex_format = "f32";
  std::vector<std::string> models;  // run's MODEL...
  std::uint32_t instances{0}, frames{0};  // 0: the command's default
  std::uint64_t seed{1};
  bool json{false};
  std::string memory_cap;        // --memory-cap SIZE
  asset::FileAccess access;      // --allow-outside DIR
};

int devices_command(const CommandLine& o);
int demo_command();
int inspect_command(const CommandLine& o);
int validate_command(const CommandLine& o, double blend_limit);
int run_command(const CommandLine& o, std::optional<std::uint32_t> batch);
int gen_assets_command(const std::string& out, const std::string& scaled);

// bake's own options as given.
struct BakeCommand {
  BakeOptions b;  // the options CLI11 fills directly
  std::string method = "dlb", frames, shard, format = "raw", merge;
  bool quiet{false}, instances_given{false}, clip_given{false};
};
int bake_command(BakeCommand c, const CommandLine& o);

// render's own options as given.
struct RenderCommand {
  RenderOptions r;  // the options CLI11 fills directly
  std::string methods = "lbs,dlb", times = "0", colour = "shaded", size, offset, view;
  bool clip_given{false};
};
int render_command(RenderCommand c, const CommandLine& o);

}  // namespace cs::app
