// Per-instance placement for `bake --placement FILE`, as crowd simulators export it.
//
// CSV: a header row naming the columns, then one instance per row. Columns (any order, all optional):
//   x, y, z                  position (default 0)
//   heading                  degrees about +Y (glTF's up), counter-clockwise seen from above
//   scale                    uniform scale; or sx, sy, sz
//   m0 .. m15                a full 4x4 transform, column-major (glTF's order); not with the above
//   clip                     a clip name or index (default: the bake's --clip)
//   time_offset              seconds added to the bake's time (default 0)
//   speed                    playback rate (default 1)
// JSON: an array of objects, or {"instances": [...]}, each with "position": [x,y,z], "heading",
// "scale" (a number or [sx,sy,sz]) or "transform" (16 numbers, column-major), "clip" (a name or an
// index), "time_offset", "speed".
// Errors throw std::invalid_argument naming the file, the row (CSV: its line number; JSON: the
// instance's index) and what is wrong. Limits, checked while reading (README "Limits"): at most
// kMaxPlacementRows instances, CSV lines of at most kMaxPlacementLine bytes (a CSV file is streamed),
// a JSON file of at most kMaxPlacementJsonBytes (checked with a stat before it is read).
#pragma once

#include <glm/mat4x4.hpp>

#include <cstddef>
#include <istream>
#include <string>
#include <vector>

namespace cs::app {

inline constexpr std::size_t kMaxPlacementRows = std::size_t(1) << 20;       // instances (the bake's limit)
inline constexpr std::size_t kMaxPlacementLine = std::size_t(1) << 16;       // bytes of one CSV line (64 KiB)
inline constexpr std::size_t kMaxPlacementJsonBytes = std::size_t(1) << 28;  // a JSON placement file (256 MiB)

struct Placement {
  glm::dmat4 root{1.0};
  std::string clip;        // "" = the bake's clip
  double time_offset{0};
  double speed{1};
};

std::vector<Placement> load_placement(const std::string& path);
// The same from text (`name` for messages; `json`: JSON, else CSV).
std::vector<Placement> parse_placement(const std::string& text, const std::string& name, bool json);
// CSV from a stream, line by line.
std::vector<Placement> parse_placement_csv(std::istream& in, const std::string& name);

}  // namespace cs::app
