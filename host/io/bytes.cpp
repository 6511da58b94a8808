#include "io/bytes.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace cs::io {

std::string format_bytes(std::uint64_t bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = double(bytes);
  int u = 0;
  while (v >= 1024 && u < 4) {
    v /= 1024;
    ++u;
  }
  char buf[32];
  if (u == 0)
    std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(bytes));
  else
    std::snprintf(buf, sizeof buf, v < 10 ? "%.2f %s" : "%.1f %s", v, units[u]);
  return buf;
}

std::uint64_t parse_bytes(const std::string& option, const std::string& text) {
  const std::string bad = option + " '" + text + "': a size in bytes, e.g. 268435456, 256M, 1.5G (K, M, G, T are powers of 1024)";
  if (text.empty() || !(std::isdigit(static_cast<unsigned char>(text[0])) || text[0] == '.') || text.find_first_of("xXpP") != std::string::npos)
    throw std::invalid_argument(bad);  // no sign, space, hexadecimal, inf or nan
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  std::string unit(end);
  for (auto& ch : unit) ch = char(std::toupper(static_cast<unsigned char>(ch)));
  double scale = 1;
  if (!unit.empty()) {
    const std::string units = "KMGT";
    const auto at = units.find(unit[0]);
    if (at != std::string::npos) {
      scale = std::pow(1024.0, double(at + 1));
      unit.erase(0, 1);
    }
    if (!(unit.empty() || unit == "B" || (scale > 1 && unit == "IB"))) throw std::invalid_argument(bad);
  }
  const double bytes = v * scale;
  if (!std::isfinite(bytes) || bytes < 1 || bytes >= 9.2e18) throw std::invalid_argument(bad);
  return std::uint64_t(bytes);
}

}  // namespace cs::io
