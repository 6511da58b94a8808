// libFuzzer target: every input parser a bake runs, on arbitrary bytes: the glTF loader
// (asset::load_gltf) and the bake's image path (asset::load_look: image bytes from buffer views, data
// uris and files, materials' textures), on the bytes as a .glb when they start with the binary
// container's magic and as a .gltf otherwise; and the placement parser (app::parse_placement) on the
// same bytes as CSV and as JSON. A LoadError or std::invalid_argument is the expected answer to bad
// input; anything else that escapes, a crash, a hang, a sanitizer report or a loaded character with
// non-finite rest data is a finding.
#include "app/placement.h"
#include "asset/gltf_import.h"
#include "asset/look.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

namespace {

std::string scratch(const char* ext) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir && *dir ? dir : "/tmp") + "/crowdskin-fuzz-" + std::to_string(::getpid()) + ext;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const bool glb = size >= 4 && data[0] == 'g' && data[1] == 'l' && data[2] == 'T' && data[3] == 'F';
  const std::string path = scratch(glb ? ".glb" : ".gltf");
  if (FILE* f = std::fopen(path.c_str(), "wb")) {
    if (size) std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  try {
    const auto c = cs::asset::load_gltf(path);
    for (const auto& p : c.mesh.positions)
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) std::abort();  // the loader admits finite data only
  } catch (const cs::asset::LoadError&) {
  }
  try {
    const auto look = cs::asset::load_look(path);
    for (const auto& m : look.materials)
      if (m.base_color_image >= int(look.images.size()) || m.normal_image >= int(look.images.size())) std::abort();
  } catch (const cs::asset::LoadError&) {
  }
  std::remove(path.c_str());
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (bool json : {false, true}) {
    try {
      for (const auto& p : cs::app::parse_placement(text, "fuzz", json))
        for (int c = 0; c < 4; ++c)
          for (int r = 0; r < 4; ++r)
            if (!std::isfinite(p.root[c][r])) std::abort();  // the parser admits finite placements only
    } catch (const std::invalid_argument&) {
    }
  }
  return 0;
}
