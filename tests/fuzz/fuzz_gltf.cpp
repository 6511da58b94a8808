// libFuzzer target: the glTF loader (asset::load_gltf) on arbitrary bytes, as a .glb when they start
// with the binary container's magic and as a .gltf otherwise. A LoadError is the expected answer to
// bad input; anything else that escapes, a crash, a hang, a sanitizer report or a loaded character
// with non-finite rest data is a finding.
#include "asset/gltf_import.h"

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
  std::remove(path.c_str());
  return 0;
}
