// Checksums of output files: XXH3-64 (xxHash), fast enough to hash every frame a bake writes and to
// re-verify every frame a resume keeps (rates in docs/PERFORMANCE.md).
#pragma once

#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

namespace cs::io {

// An XXH3-64 over data given in pieces; hex() is 16 lowercase hex digits.
class Hash {
 public:
  Hash();
  ~Hash();
  Hash(Hash&&) noexcept;
  Hash& operator=(Hash&&) noexcept;
  void update(const void* data, std::size_t bytes);
  std::string hex() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

// The XXH3-64 of a file's bytes; "" when it cannot be read.
std::string hash_file(const std::filesystem::path& path);

}  // namespace cs::io
