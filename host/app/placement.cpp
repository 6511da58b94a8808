#include "app/placement.h"

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <filesystem>
#include <set>
#include <sstream>
#include <stdexcept>

namespace cs::app {

namespace {

// Largest coordinate a placement may use: positions and transforms far beyond a crowd's extent would
// lose all float precision in the skinned output.
constexpr double kMaxCoordinate = 1e7;

struct Fields {
  bool has_position{false}, has_heading{false}, has_scale{false}, has_transform{false};
  glm::dvec3 position{0.0}, scale{1.0};
  double heading{0};
  double transform[16]{};
};

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw std::invalid_argument(where + ": " + what); }

double finite(const std::string& where, const std::string& field, double v, double limit = kMaxCoordinate) {
  if (!std::isfinite(v)) fail(where, field + " is not a finite number");
  if (std::abs(v) > limit) fail(where, field + " " + std::to_string(v) + " is beyond +-" + std::to_string(limit));
  return v;
}

Placement build(const std::string& where, const Fields& f, Placement p) {
  if (f.has_transform && (f.has_position || f.has_heading || f.has_scale))
    fail(where, "a full transform and position/heading/scale together: give one or the other");
  if (f.has_transform) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) p.root[c][r] = f.transform[c * 4 + r];
    if (p.root[0][3] != 0 || p.root[1][3] != 0 || p.root[2][3] != 0 || p.root[3][3] != 1)
      fail(where, "the transform's last row is not 0 0 0 1 (m3, m7, m11, m15): a projection is not a placement");
    if (!(std::abs(glm::determinant(glm::dmat3(p.root))) > 1e-12)) fail(where, "the transform is singular (determinant 0)");
  } else {
    for (int k = 0; k < 3; ++k)
      if (!(f.scale[k] > 0)) fail(where, "scale must be positive, not " + std::to_string(f.scale[k]));
    p.root = glm::translate(glm::dmat4(1.0), f.position) * glm::rotate(glm::dmat4(1.0), glm::radians(f.heading), glm::dvec3(0, 1, 0)) *
             glm::scale(glm::dmat4(1.0), f.scale);
  }
  if (!(p.speed >= 0)) fail(where, "speed must be 0 or more, not " + std::to_string(p.speed));
  return p;
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (char ch : line) {
    if (ch == '"') quoted = !quoted;
    else if (ch == ',' && !quoted) {
      out.push_back(cur);
      cur.clear();
    } else cur += ch;
  }
  out.push_back(cur);
  for (auto& s : out) {
    const auto b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
    s = b == std::string::npos ? "" : s.substr(b, e - b + 1);
  }
  return out;
}

double parse_double(const std::string& where, const std::string& field, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0') fail(where, field + " '" + v + "' is not a number");
  return x;
}

// The element of a matrix column m0..m15, or -1 (m16, m01, m2147483648 are not one).
int matrix_column(const std::string& c) {
  for (int k = 0; k < 16; ++k)
    if (c == "m" + std::to_string(k)) return k;
  return -1;
}

// One line of at most kMaxPlacementLine bytes into `line`; false at the end of the stream.
bool read_line(std::istream& in, std::string& line, const std::string& where_next) {
  line.clear();
  std::streambuf* sb = in.rdbuf();
  for (;;) {
    const int ch = sb->sbumpc();
    if (ch == std::char_traits<char>::eof()) return !line.empty();
    if (ch == '\n') return true;
    if (line.size() == kMaxPlacementLine) fail(where_next, "a line longer than " + std::to_string(kMaxPlacementLine) + " bytes");
    line.push_back(char(ch));
  }
}

void check_header(const std::string& where, const std::vector<std::string>& cols) {
  static const std::set<std::string> known = {"x", "y", "z", "heading", "scale", "sx", "sy", "sz", "clip", "time_offset", "speed"};
  std::set<std::string> seen;
  for (const auto& c : cols) {
    if (!known.count(c) && matrix_column(c) < 0)
      fail(where, "unknown column '" + c + "' (known: x y z heading scale sx sy sz m0..m15 clip time_offset speed)");
    if (!seen.insert(c).second) fail(where, "column '" + c + "' appears twice");
  }
}

std::vector<Placement> parse_csv(std::istream& in, const std::string& name) {
  std::string line;
  std::vector<std::string> cols;
  std::vector<Placement> out;
  std::size_t lineno = 0;
  while (read_line(in, line, name + ": row " + std::to_string(lineno + 1))) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[line.find_first_not_of(" \t\r")] == '#') continue;
    const std::string where = name + ": row " + std::to_string(lineno);
    auto cells = split_csv_line(line);
    if (cols.empty()) {
      cols = cells;
      check_header(where, cols);
      continue;
    }
    if (out.size() == kMaxPlacementRows) fail(where, "more than " + std::to_string(kMaxPlacementRows) + " instances, the most a bake takes");
    if (cells.size() != cols.size())
      fail(where, std::to_string(cells.size()) + " fields, the header has " + std::to_string(cols.size()));
    Fields f;
    Placement p;
    int matrix_fields = 0;
    for (std::size_t k = 0; k < cols.size(); ++k) {
      const std::string& c = cols[k];
      const std::string& v = cells[k];
      if (c == "clip") {
        p.clip = v;
        continue;
      }
      if (v.empty()) continue;  // an empty cell keeps the default
      const double x = parse_double(where, c, v);
      if (c == "x" || c == "y" || c == "z") {
        f.position[c[0] - 'x'] = finite(where, c, x);
        f.has_position = true;
      } else if (c == "heading") {
        f.heading = finite(where, c, x, 1e6);
        f.has_heading = true;
      } else if (c == "scale") {
        f.scale = glm::dvec3(finite(where, c, x, 1e6));
        f.has_scale = true;
      } else if (c == "sx" || c == "sy" || c == "sz") {
        f.scale[c[1] - 'x'] = finite(where, c, x, 1e6);
        f.has_scale = true;
      } else if (c == "time_offset") {
        p.time_offset = finite(where, c, x, 1e9);
      } else if (c == "speed") {
        p.speed = finite(where, c, x, 1e6);
      } else {
        f.transform[matrix_column(c)] = finite(where, c, x);
        f.has_transform = true;
        ++matrix_fields;
      }
    }
    if (f.has_transform && matrix_fields != 16) fail(where, "a transform needs all of m0..m15, " + std::to_string(matrix_fields) + " given");
    out.push_back(build(where, f, p));
  }
  if (cols.empty()) fail(name, "no header row (x,y,z,heading,... naming the columns)");
  return out;
}

std::vector<Placement> parse_json(const std::string& text, const std::string& name) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    fail(name, std::string("not valid JSON: ") + e.what());
  }
  const nlohmann::json& list = doc.is_object() && doc.contains("instances") ? doc["instances"] : doc;
  if (!list.is_array()) fail(name, "needs an array of instances, or an object with \"instances\": [...]");
  if (list.size() > kMaxPlacementRows)
    fail(name, std::to_string(list.size()) + " instances, more than " + std::to_string(kMaxPlacementRows) + ", the most a bake takes");
  std::vector<Placement> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where = name + ": row " + std::to_string(i) + " (instance " + std::to_string(i) + ")";
    const auto& o = list[i];
    if (!o.is_object()) fail(where, "is not an object");
    auto num = [&](const nlohmann::json& v, const std::string& field, double limit) {
      if (!v.is_number()) fail(where, field + " is not a number");
      return finite(where, field, v.get<double>(), limit);
    };
    auto vec = [&](const std::string& field, std::size_t n, double limit) {
      const auto& v = o[field];
      if (!v.is_array() || v.size() != n) fail(where, field + " needs an array of " + std::to_string(n) + " numbers");
      std::vector<double> r;
      for (std::size_t k = 0; k < n; ++k) r.push_back(num(v[k], field + "[" + std::to_string(k) + "]", limit));
      return r;
    };
    Fields f;
    Placement p;
    for (const auto& [key, v] : o.items()) {
      if (key == "position") {
        const auto r = vec(key, 3, kMaxCoordinate);
        f.position = {r[0], r[1], r[2]};
        f.has_position = true;
      } else if (key == "heading") {
        f.heading = num(v, key, 1e6);
        f.has_heading = true;
      } else if (key == "scale") {
        if (v.is_array()) {
          const auto r = vec(key, 3, 1e6);
          f.scale = {r[0], r[1], r[2]};
        } else {
          f.scale = glm::dvec3(num(v, key, 1e6));
        }
        f.has_scale = true;
      } else if (key == "transform") {
        const auto r = vec(key, 16, kMaxCoordinate);
        for (int k = 0; k < 16; ++k) f.transform[k] = r[std::size_t(k)];
        f.has_transform = true;
      } else if (key == "clip") {
        if (v.is_string()) p.clip = v.get<std::string>();
        else if (v.is_number_unsigned()) p.clip = std::to_string(v.get<std::uint64_t>());
        else fail(where, "clip needs a name or an index");
      } else if (key == "time_offset") {
        p.time_offset = num(v, key, 1e9);
      } else if (key == "speed") {
        p.speed = num(v, key, 1e6);
      } else {
        fail(where, "unknown field '" + key + "' (known: position heading scale transform clip time_offset speed)");
      }
    }
    out.push_back(build(where, f, p));
  }
  return out;
}

}  // namespace

std::vector<Placement> parse_placement_csv(std::istream& in, const std::string& name) {
  auto out = parse_csv(in, name);
  if (out.empty()) fail(name, "holds no instances");
  return out;
}

std::vector<Placement> parse_placement(const std::string& text, const std::string& name, bool json) {
  if (!json) {
    std::istringstream in(text);
    return parse_placement_csv(in, name);
  }
  if (text.size() > kMaxPlacementJsonBytes) fail(name, std::to_string(text.size()) + " bytes of JSON, more than " + std::to_string(kMaxPlacementJsonBytes));
  auto out = parse_json(text, name);
  if (out.empty()) fail(name, "holds no instances");
  return out;
}

std::vector<Placement> load_placement(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::invalid_argument(path + ": the placement file is not a regular file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::invalid_argument(path + ": the placement file cannot be read");
  int first = f.rdbuf()->sgetc();
  while (first == ' ' || first == '\t' || first == '\r' || first == '\n') {
    f.rdbuf()->sbumpc();
    first = f.rdbuf()->sgetc();
  }
  const bool json = (path.size() >= 5 && path.substr(path.size() - 5) == ".json") || first == '[' || first == '{';
  f.seekg(0);
  if (!json) return parse_placement_csv(f, path);
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size > kMaxPlacementJsonBytes)
    fail(path, std::to_string(size) + " bytes of JSON, more than " + std::to_string(kMaxPlacementJsonBytes) + "; give a large crowd as CSV, which is streamed");
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return parse_placement(text, path, true);
}

}  // namespace cs::app
