#include "io/write.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <streambuf>
#include <system_error>

namespace cs::io {

namespace fs = std::filesystem;

void require_directory_of(const fs::path& path) {
  std::error_code ec;
  if (path.has_parent_path() && !fs::is_directory(path.parent_path(), ec))
    throw WriteError(path.string() + ": directory " + path.parent_path().string() + " does not exist");
}

void rename_into_place(const fs::path& tmp, const fs::path& path) {
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw WriteError(path.string() + ": cannot be renamed into place: " + ec.message());
  }
}

FILE* create_temporary(const fs::path& tmp) {
  // O_EXCL | O_NOFOLLOW: never through a name planted beforehand (a symlink to a victim is refused,
  // not written through). The name is the writer's own: one left by an interrupted run (or planted)
  // is unlinked, which removes the link itself, and created afresh.
  const int flags = O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC;
  int fd = ::open(tmp.c_str(), flags, 0644);
  if (fd < 0 && errno == EEXIST && ::unlink(tmp.c_str()) == 0) fd = ::open(tmp.c_str(), flags, 0644);
  if (fd < 0) throw WriteError(tmp.string() + ": cannot be created: " + std::strerror(errno));
  FILE* f = ::fdopen(fd, "wb");
  if (!f) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    throw WriteError(tmp.string() + ": cannot be opened: " + std::strerror(err));
  }
  return f;
}

namespace {

// Flushes and closes `f` (the temporary `tmp`), then renames it to `path`; on any failure (`err`, an
// error of the writes so far, or the flush's or close's: a full disk can show only then) removes tmp
// and throws WriteError with the system's reason and how much was `written`.
void finish_write(FILE* f, const fs::path& tmp, const fs::path& path, int err, const std::string& written) {
  if (!err && std::fflush(f) != 0) err = errno ? errno : EIO;
  if (std::fclose(f) != 0 && !err) err = errno ? errno : EIO;
  if (err) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw WriteError(tmp.string() + ": write failed after " + written + ": " + std::strerror(err));
  }
  rename_into_place(tmp, path);
}

}  // namespace

void write_file(const fs::path& path, const void* data, std::size_t bytes, const std::string& tmp_suffix) {
  write_file(path, std::vector<Piece>{{data, bytes}}, tmp_suffix);
}

void write_file(const fs::path& path, const std::vector<Piece>& pieces, const std::string& tmp_suffix) {
  require_directory_of(path);
  const fs::path tmp = path.string() + tmp_suffix;
  FILE* f = create_temporary(tmp);
  std::size_t n = 0, bytes = 0;
  int err = 0;
  for (const Piece& p : pieces) {
    bytes += p.bytes;
    if (n != bytes - p.bytes) continue;  // an earlier piece failed: count the rest, write nothing
    const std::size_t w = p.bytes ? std::fwrite(p.data, 1, p.bytes, f) : 0;
    n += w;
    if (w != p.bytes) err = errno;
  }
  finish_write(f, tmp, path, n == bytes ? 0 : err ? err : EIO, std::to_string(n) + " of " + std::to_string(bytes) + " bytes");
}

namespace {

// A streambuf over a FILE* that remembers the first failed write and its errno.
class FileBuf : public std::streambuf {
 public:
  explicit FileBuf(FILE* f) : f_(f) {}
  int error() const { return err_; }
  std::size_t written() const { return n_; }

 protected:
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    if (err_) return 0;
    const std::size_t w = std::fwrite(s, 1, std::size_t(n), f_);
    n_ += w;
    if (w != std::size_t(n)) err_ = errno ? errno : EIO;
    return std::streamsize(w);
  }
  int_type overflow(int_type ch) override {
    if (traits_type::eq_int_type(ch, traits_type::eof())) return traits_type::not_eof(ch);
    const char c = traits_type::to_char_type(ch);
    return xsputn(&c, 1) == 1 ? ch : traits_type::eof();
  }

 private:
  FILE* f_;
  int err_{0};
  std::size_t n_{0};
};

}  // namespace

void write_file(const fs::path& path, const std::function<void(std::ostream&)>& write, const std::string& tmp_suffix) {
  require_directory_of(path);
  const fs::path tmp = path.string() + tmp_suffix;
  FILE* f = create_temporary(tmp);
  FileBuf buf(f);
  std::ostream out(&buf);
  try {
    write(out);
  } catch (...) {
    // The writer gave up: nothing stays under either name. A failed write is a WriteError; anything
    // else (the writer's own error) goes on as it is.
    std::fclose(f);
    std::error_code ec;
    fs::remove(tmp, ec);
    if (buf.error()) throw WriteError(tmp.string() + ": write failed after " + std::to_string(buf.written()) + " bytes: " + std::strerror(buf.error()));
    throw;
  }
  finish_write(f, tmp, path, buf.error() ? buf.error() : out.good() ? 0 : EIO, std::to_string(buf.written()) + " bytes");
}

}  // namespace cs::io
