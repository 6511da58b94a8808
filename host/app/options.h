// Parsers of the commands' option values, shared by the CLI and the tools: each throws
// std::invalid_argument naming the option and what it needs.
#pragma once

#include "skin/contract.h"

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace cs::app {

// "a,b,c" -> {"a", "b", "c"} (one empty item for "").
std::vector<std::string> split_list(const std::string& s);
// "all" or a comma-separated list of method names.
std::vector<skin::Method> parse_methods(const std::string& s);
// A number in (0, 1].
double parse_fraction(const std::string& option, const std::string& s);
// Comma-separated finite numbers, exactly `count` of them (0: at least one).
std::vector<double> parse_numbers(const std::string& option, const std::string& s, std::size_t count);
// The most frames one bake takes (9.7 hours at 30 fps), however they are given (--frames, or a clip
// at --fps), and the largest frame index; checked before any list of frames is built.
inline constexpr std::int64_t kMaxBakeFrames = std::int64_t(1) << 20;
inline constexpr std::int64_t kMaxFrameIndex = std::int64_t(1) << 30;
// Throws std::invalid_argument when frames A..B-1 (`what` says where they came from) break that rule.
void check_frame_span(std::int64_t a, std::int64_t b, const std::string& what);
// --frames A:B (frames A..B-1, B > A) or N (0..N-1), checked with check_frame_span.
std::pair<std::int64_t, std::int64_t> parse_frame_range(const std::string& s);
// --shard I/N, I < N.
std::pair<std::uint32_t, std::uint32_t> parse_shard(const std::string& s);
// Which share of a bake this process makes: --shard I/N when given, else the environment of a job
// scheduler (a Slurm job array: SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT;
// Open MPI: OMPI_COMM_WORLD_RANK of OMPI_COMM_WORLD_SIZE; MPICH, Intel MPI, srun: PMI_RANK of
// PMI_SIZE), else 0/1. `source` names where it came from ("" for none). Malformed values throw
// std::invalid_argument naming the variable.
struct ShardChoice {
  std::uint32_t index{0}, count{1};
  std::string source;
};
ShardChoice choose_shard(const std::string& option, const std::function<const char*(const char*)>& env);
// --size WxH, each 64..8192.
std::pair<int, int> parse_size(const std::string& s);
// A picture's file name must end in .png (any case): render writes PNG only.
void require_png_name(const std::string& path);

}  // namespace cs::app
