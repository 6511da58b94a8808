#include "io/hash.h"

#include <xxhash.h>

#include <cstdio>
#include <vector>

namespace cs::io {

struct Hash::State {
  XXH3_state_t* st{XXH3_createState()};
  State() { XXH3_64bits_reset(st); }
  ~State() { XXH3_freeState(st); }
};

Hash::Hash() : s_(std::make_unique<State>()) {}
Hash::~Hash() = default;
Hash::Hash(Hash&&) noexcept = default;
Hash& Hash::operator=(Hash&&) noexcept = default;

void Hash::update(const void* data, std::size_t bytes) { XXH3_64bits_update(s_->st, data, bytes); }

std::string Hash::hex() const {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(XXH3_64bits_digest(s_->st)));
  return buf;
}

std::string hash_file(const std::filesystem::path& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return "";
  Hash h;
  std::vector<char> buf(std::size_t(1) << 20);
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) h.update(buf.data(), n);
  const bool ok = !std::ferror(f);
  std::fclose(f);
  return ok ? h.hex() : "";
}

}  // namespace cs::io
