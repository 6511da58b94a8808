// Checks on a bake directory that every bake test makes: its manifests against the schema.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace cs::test {

// Validates every manifest*.json in `dir` against docs/manifest.schema.json (scripts/check_manifest.py,
// Python's jsonschema). A machine without jsonschema says so once and skips the check.
inline void expect_manifests_valid(const std::string& dir) {
  std::string files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("manifest", 0) == 0 && e.path().extension() == ".json") files += " '" + e.path().string() + "'";
  }
  if (files.empty()) return;
  const int st = std::system(("python3 " CROWDSKIN_SOURCE_DIR "/scripts/check_manifest.py" + files).c_str());
  const int rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  if (rc == 77) {
    static bool said = false;
    if (!said) std::printf("SKIPPED: manifest schema checks (python3 has no jsonschema: python3 -m pip install jsonschema)\n");
    said = true;
    return;
  }
  EXPECT_EQ(rc, 0) << "a manifest in " << dir << " does not match docs/manifest.schema.json (errors above)";
}

// The schema check, then the directory removed.
inline void check_manifests_and_remove(const std::string& dir) {
  expect_manifests_valid(dir);
  std::filesystem::remove_all(dir);
}

}  // namespace cs::test
