// Reading what the commands wrote.
#pragma once

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace cs::test {

// A whole file's bytes ("" when it cannot be read), in one read: the tests are built unoptimised,
// where a character-at-a-time copy of a bake's frames takes seconds under ASan.
inline std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) return "";
  std::string bytes(std::size_t(f.tellg()), '\0');
  f.seekg(0);
  f.read(bytes.data(), std::streamsize(bytes.size()));
  bytes.resize(std::size_t(f.gcount()));
  return bytes;
}

// A file of float32 values (empty when it cannot be read).
inline std::vector<float> read_floats(const std::string& path) {
  const std::string bytes = read_file(path);
  std::vector<float> v(bytes.size() / sizeof(float));
  if (!v.empty()) std::memcpy(v.data(), bytes.data(), v.size() * sizeof(float));
  return v;
}

// The frame_* files of a bake directory, sorted.
inline std::vector<std::string> frame_files(const std::string& dir) {
  std::vector<std::string> v;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().filename().string().rfind("frame_", 0) == 0) v.push_back(e.path().filename().string());
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace cs::test
