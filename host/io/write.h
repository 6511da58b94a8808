// Writing output files: one error type for every output that cannot be written, and atomic writes.
#pragma once

#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

namespace cs::io {

// An output file could not be written (full disk, unwritable or missing directory): the commands'
// exit code 3. The message names the file and the system's reason.
struct WriteError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Writes `bytes` bytes to `path` through path + tmp_suffix and a rename, so a reader never sees half
// a file (processes that may write the same file at once give different suffixes). Throws WriteError.
void write_file(const std::filesystem::path& path, const void* data, std::size_t bytes, const std::string& tmp_suffix = ".tmp");
// The same for data in pieces, written one after the other (no copy into one buffer).
struct Piece {
  const void* data;
  std::size_t bytes;
};
void write_file(const std::filesystem::path& path, const std::vector<Piece>& pieces, const std::string& tmp_suffix = ".tmp");
// The same for output a serialiser streams: `write` gets an ostream over path + tmp_suffix whose
// every failed write is kept and reported (with the system's reason) once it returns. When `write`
// throws, the temporary is removed and the exception goes on (a WriteError if a write had failed).
void write_file(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write, const std::string& tmp_suffix = ".tmp");
// Creates the temporary `tmp` for writing with O_CREAT | O_EXCL | O_NOFOLLOW (a name that is already
// there, a planted symlink included, is unlinked first and never written through); throws WriteError.
FILE* create_temporary(const std::filesystem::path& tmp);
// Renames a finished `tmp` into place as `path`; throws WriteError (and removes tmp) when it fails.
void rename_into_place(const std::filesystem::path& tmp, const std::filesystem::path& path);
// Throws WriteError when `path`'s directory does not exist.
void require_directory_of(const std::filesystem::path& path);

}  // namespace cs::io
