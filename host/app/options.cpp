#include "app/options.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace cs::app {

namespace {
std::uint64_t whole(const std::string& option, const std::string& v, std::uint64_t lo, std::uint64_t hi) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long x = std::strtoull(v.c_str(), &end, 10);
  if (v.empty() || v[0] == '-' || *end != '\0' || errno != 0 || x < lo || x > hi)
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

std::pair<std::int64_t, std::int64_t> parse_frame_range(const std::string& s) {
  const auto colon = s.find(':');
  if (colon == std::string::npos) return {0, std::int64_t(whole("--frames N", s, 1, 1u << 30))};
  const auto a = std::int64_t(whole("--frames A", s.substr(0, colon), 0, 1u << 30));
  const auto b = std::int64_t(whole("--frames B", s.substr(colon + 1), 0, 1u << 30));
  if (b <= a) throw std::invalid_argument("--frames " + s + ": B must be greater than A");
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
