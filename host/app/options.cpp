#include "app/options.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <stdexcept>

namespace cs::app {

namespace {
std::uint64_t whole(const std::string& option, const std::string& v, std::uint64_t lo, std::uint64_t hi) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long x = std::strtoull(v.c_str(), &end, 10);
  const bool digits = !v.empty() && std::all_of(v.begin(), v.end(), [](unsigned char ch) { return std::isdigit(ch) != 0; });
  if (!digits || *end != '\0' || errno != 0 || x < lo || x > hi)
    throw std::invalid_argument(option + " needs a whole number from " + std::to_string(lo) + " to " + std::to_string(hi) + ", not '" + v + "'");
  return x;
}
double number(const std::string& option, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(x)) throw std::invalid_argument(option + " needs a number, not '" + v + "'");
  return x;
}
}  // namespace

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::size_t a = 0;
  for (;;) {
    const std::size_t b = s.find(',', a);
    out.push_back(s.substr(a, b == std::string::npos ? std::string::npos : b - a));
    if (b == std::string::npos) break;
    a = b + 1;
  }
  return out;
}

std::vector<skin::Method> parse_methods(const std::string& s) {
  if (s == "all") return skin::all_methods();
  std::vector<skin::Method> out;
  for (const auto& name : split_list(s)) {
    const skin::Method m = skin::parse_method(name);
    if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(m);
  }
  return out;
}

double parse_fraction(const std::string& option, const std::string& s) {
  char* end = nullptr;
  const double x = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !(x > 0 && x <= 1))
    throw std::invalid_argument(option + " needs a fraction of the diagonal in (0, 1], not '" + s + "'");
  return x;
}

std::vector<double> parse_numbers(const std::string& option, const std::string& s, std::size_t count) {
  std::vector<double> out;
  for (const auto& p : split_list(s)) out.push_back(number(option, p));
  if (count && out.size() != count)
    throw std::invalid_argument(option + " needs " + std::to_string(count) + " comma-separated numbers, not '" + s + "'");
  return out;
}

void check_frame_span(std::int64_t a, std::int64_t b, const std::string& what) {
  if (a < 0 || b <= a) throw std::invalid_argument(what + " is an empty or negative range of frames");
  if (b > kMaxFrameIndex) throw std::invalid_argument(what + " reaches frame " + std::to_string(b - 1) + ", beyond the last frame index " + std::to_string(kMaxFrameIndex - 1));
  if (b - a > kMaxBakeFrames)
    throw std::invalid_argument(what + " is " + std::to_string(b - a) + " frames, more than the " + std::to_string(kMaxBakeFrames) +
                                " one bake takes; bake it in parts with --frames A:B");
}

std::pair<std::int64_t, std::int64_t> parse_frame_range(const std::string& s) {
  const auto colon = s.find(':');
  std::int64_t a = 0, b = 0;
  if (colon == std::string::npos) {
    b = std::int64_t(whole("--frames N", s, 1, std::uint64_t(kMaxFrameIndex)));
  } else {
    a = std::int64_t(whole("--frames A", s.substr(0, colon), 0, std::uint64_t(kMaxFrameIndex)));
    b = std::int64_t(whole("--frames B", s.substr(colon + 1), 0, std::uint64_t(kMaxFrameIndex)));
    if (b <= a) throw std::invalid_argument("--frames " + s + ": B must be greater than A");
  }
  check_frame_span(a, b, "--frames " + s);
  return {a, b};
}

std::pair<std::uint32_t, std::uint32_t> parse_shard(const std::string& s) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) throw std::invalid_argument("--shard needs I/N, not '" + s + "'");
  const auto i = std::uint32_t(whole("--shard I", s.substr(0, slash), 0, 1u << 20));
  const auto n = std::uint32_t(whole("--shard N", s.substr(slash + 1), 1, 1u << 20));
  if (i >= n) throw std::invalid_argument("--shard " + s + ": I must be below N");
  return {i, n};
}

ShardChoice choose_shard(const std::string& option, const std::function<const char*(const char*)>& env) {
  if (!option.empty()) {
    const auto [i, n] = parse_shard(option);
    return {i, n, "--shard"};
  }
  auto get = [&](const char* name) -> std::string {
    const char* v = env(name);
    return v ? v : "";
  };
  auto num = [&](const char* name, std::uint64_t lo) { return std::uint32_t(whole(std::string("the environment's ") + name, get(name), lo, 1u << 20)); };
  // A Slurm job array (sbatch --array=A-B): task ids from A (SLURM_ARRAY_TASK_MIN) with no step.
  if (!get("SLURM_ARRAY_TASK_ID").empty()) {
    const std::uint32_t id = num("SLURM_ARRAY_TASK_ID", 0);
    const std::uint32_t lo = get("SLURM_ARRAY_TASK_MIN").empty() ? 0 : num("SLURM_ARRAY_TASK_MIN", 0);
    std::uint32_t count = 0;
    if (!get("SLURM_ARRAY_TASK_COUNT").empty()) count = num("SLURM_ARRAY_TASK_COUNT", 1);
    else if (!get("SLURM_ARRAY_TASK_MAX").empty()) count = num("SLURM_ARRAY_TASK_MAX", 0) + 1 - lo;
    else throw std::invalid_argument("SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_COUNT nor SLURM_ARRAY_TASK_MAX: give --shard I/N");
    if (!get("SLURM_ARRAY_TASK_STEP").empty() && num("SLURM_ARRAY_TASK_STEP", 1) != 1)
      throw std::invalid_argument("a Slurm job array with a step (SLURM_ARRAY_TASK_STEP " + get("SLURM_ARRAY_TASK_STEP") +
                                  ") does not number shards 0..N-1: use --array=0-N or give --shard I/N");
    if (id < lo || id - lo >= count)
      throw std::invalid_argument("SLURM_ARRAY_TASK_ID " + std::to_string(id) + " is outside the array's " + std::to_string(lo) + ".." +
                                  std::to_string(lo + count - 1) + ": give --shard I/N");
    return {id - lo, count, "SLURM_ARRAY_TASK_ID"};
  }
  // MPI launchers: Open MPI (mpirun), then MPICH / Intel MPI / srun's PMI.
  for (const auto& [rank, size] : {std::pair{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"}, std::pair{"PMI_RANK", "PMI_SIZE"}}) {
    if (get(rank).empty()) continue;
    if (get(size).empty()) throw std::invalid_argument(std::string(rank) + " is set but " + size + " is not: give --shard I/N");
    const std::uint32_t i = num(rank, 0), n = num(size, 1);
    if (i >= n) throw std::invalid_argument(std::string(rank) + " " + std::to_string(i) + " is not below " + size + " " + std::to_string(n));
    return {i, n, rank};
  }
  return {};
}

std::pair<int, int> parse_size(const std::string& s) {
  const auto x = s.find('x');
  if (x == std::string::npos) throw std::invalid_argument("--size needs WxH, not '" + s + "'");
  return {int(whole("--size W", s.substr(0, x), 64, 8192)), int(whole("--size H", s.substr(x + 1), 64, 8192))};
}

void require_png_name(const std::string& path) {
  std::string ext = path.size() >= 4 ? path.substr(path.size() - 4) : "";
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext != ".png") throw std::invalid_argument("'" + path + "': render writes PNG pictures only; name the file .png");
}

}  // namespace cs::app
