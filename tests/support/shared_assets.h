// Where the shared public glTF models are (../shared/assets/gltf beside the checkout); tests that
// need them skip with a visible message when the folder is absent.
#pragma once

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace cs::test {

inline std::string shared_gltf_dir() {
  if (const char* e = std::getenv("CROWDSKIN_SHARED_GLTF"); e && *e) return e;
  return std::string(CROWDSKIN_SOURCE_DIR) + "/../shared/assets/gltf";
}
inline bool have_shared_gltf() { return std::filesystem::is_directory(shared_gltf_dir()); }
inline std::string shared(const std::string& rel) { return shared_gltf_dir() + "/" + rel; }

#define CROWDSKIN_REQUIRE_SHARED_ASSETS()                                                                        \
  do {                                                                                                           \
    if (!cs::test::have_shared_gltf())                                                                           \
      GTEST_SKIP() << "SKIPPED: shared glTF models not found at " << cs::test::shared_gltf_dir()                 \
                   << " (they live in ../shared/assets/gltf beside the checkout)";                                \
  } while (0)

inline std::string temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("crowdskin-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d.string();
}

}  // namespace cs::test
