// Copies of kernels/ with one change, for CROWDSKIN_KERNEL_DIR: kernels wrong on purpose, which the
// checks must catch.
#pragma once

#include "support/files.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace cs::test {

// A copy of every file of kernels/ in a fresh temporary directory, with `from` replaced by `to` in
// `file` (which must contain it).
inline std::string mutated_kernels(const std::string& name, const std::string& file, const std::string& from, const std::string& to) {
  const std::string dir = temp_dir("kernels-" + name);
  bool found = false;
  for (const auto& e : std::filesystem::directory_iterator(std::string(CROWDSKIN_SOURCE_DIR) + "/kernels")) {
    std::string text = read_file(e.path().string());
    if (e.path().filename() == file) {
      const auto at = text.find(from);
      if (at != std::string::npos) {
        text.replace(at, from.size(), to);
        found = true;
      }
    }
    std::ofstream(dir + "/" + e.path().filename().string()) << text;
  }
  EXPECT_TRUE(found) << "kernels/" << file << " has no '" << from << "'";
  return dir;
}

}  // namespace cs::test
