#include "asset/file_access.h"

#include "asset/gltf_import.h"

#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

namespace cs::asset {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// tinygltf's decoding of a uri (dlib::urldecode: %XX, and '+' as a space), so that the file checked
// here is the file it asks for.
std::string url_decode(const std::string& s) {
  auto hex = [](unsigned char c) -> unsigned char {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return 0;
  };
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && s.size() > i + 2) {
      out += char((hex(static_cast<unsigned char>(s[i + 1])) << 4) | hex(static_cast<unsigned char>(s[i + 2])));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

// tinygltf's GetBaseDir and JoinPath: the names its file callbacks are asked for.
std::string base_dir_of(const std::string& path) {
  const auto k = path.find_last_of("/\\");
  return k == std::string::npos ? "" : path.substr(0, k);
}
std::string join(const std::string& dir, const std::string& name) {
  if (dir.empty()) return name;
  return dir.back() == '/' ? dir + name : dir + "/" + name;
}

bool has_scheme(const std::string& u) {
  const auto colon = u.find(':');
  if (colon == std::string::npos || colon == 0 || !std::isalpha(static_cast<unsigned char>(u[0]))) return false;
  return u.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789+.-") == colon;
}

bool inside(const fs::path& p, const fs::path& root) {
  auto it = p.begin();
  for (const auto& part : root) {
    if (part.empty()) continue;  // a trailing separator
    if (it == p.end() || *it != part) return false;
    ++it;
  }
  return true;
}

const char* kind_of(const struct stat& st) {
  if (S_ISDIR(st.st_mode)) return "a directory";
  if (S_ISFIFO(st.st_mode)) return "a FIFO";
  if (S_ISSOCK(st.st_mode)) return "a socket";
  if (S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode)) return "a device";
  return "not a regular file";
}

std::string fmt_bytes(std::uint64_t b) { return std::to_string(b) + " bytes"; }

class Checker {
 public:
  Checker(const std::string& model_path, const FileAccess& access) : model_(model_path) {
    std::error_code ec;
    const fs::path dir = fs::path(model_path).has_parent_path() ? fs::path(model_path).parent_path() : fs::path(".");
    dir_ = fs::canonical(dir, ec);
    if (ec) throw LoadError(model_path + ": its folder " + dir.string() + " cannot be resolved: " + ec.message());
    roots_.push_back(dir_);
    for (const auto& a : access.allow_outside) {
      const fs::path r = fs::canonical(a, ec);
      if (ec || !fs::is_directory(r, ec)) throw LoadError("--allow-outside " + a + ": no such folder");
      roots_.push_back(r);
    }
  }

  // A buffer or image uri (not a data: uri), checked; `declared`: a buffer's byteLength (-1 for an image).
  Reference check(const std::string& element, const std::string& uri, std::int64_t declared) const {
    const std::string where = model_ + ": " + element + " uri '" + uri + "'";
    const std::string name = url_decode(uri);
    if (name.empty()) throw LoadError(where + ": names no file");
    if (name.find('\0') != std::string::npos) throw LoadError(where + ": decodes to a name with a NUL byte");
    if (name[0] == '/' || name[0] == '\\') throw LoadError(where + ": is an absolute path; a model references its files by paths relative to its folder");
    if (has_scheme(name)) throw LoadError(where + ": is a URL; a model references its files by paths relative to its folder (or embeds them as data: uris)");
    std::error_code ec;
    const fs::path wanted = dir_ / name;
    const fs::path real = fs::canonical(wanted, ec);
    if (ec) throw LoadError(where + ": no such file (" + wanted.lexically_normal().string() + ": " + ec.message() + ")");
    bool allowed = false;
    for (const auto& r : roots_) allowed |= inside(real, r);
    if (!allowed)
      throw LoadError(where + ": resolves to " + real.string() + ", outside the model's folder " + dir_.string() +
                      "; a model may read only files in its folder (give --allow-outside DIR to allow another)");
    struct stat st {};
    if (::stat(real.c_str(), &st) != 0) throw LoadError(where + ": " + real.string() + " cannot be read: " + std::strerror(errno));
    if (!S_ISREG(st.st_mode)) throw LoadError(where + ": resolves to " + real.string() + ", which is " + kind_of(st) + ", not a regular file");
    const auto size = std::uint64_t(st.st_size);
    if (declared >= 0 && size != std::uint64_t(declared))
      throw LoadError(where + ": " + real.string() + " has " + fmt_bytes(size) + ", the buffer's byteLength says " + fmt_bytes(std::uint64_t(declared)) +
                      " [BUFFER_BYTE_LENGTH_MISMATCH]");
    const std::uint64_t limit = declared >= 0 ? kMaxBufferFileBytes : kMaxImageFileBytes;
    if (size > limit) throw LoadError(where + ": " + real.string() + " has " + fmt_bytes(size) + ", more than the limit of " + fmt_bytes(limit));
    return {element, uri, real.string(), size};
  }

 private:
  std::string model_;
  fs::path dir_;
  std::vector<fs::path> roots_;
};

// A whole number of a JSON member, or `fallback` when the member is absent; -1 when it is present but
// not a whole number of at most 2^53 (tinygltf reports the wrong type).
std::int64_t whole(const json& o, const char* key, std::int64_t fallback) {
  const auto it = o.find(key);
  if (it == o.end()) return fallback;
  if (it->is_number_unsigned()) return it->get<std::uint64_t>() <= (std::uint64_t(1) << 53) ? std::int64_t(it->get<std::uint64_t>()) : -1;
  if (it->is_number_integer()) return it->get<std::int64_t>() >= 0 ? it->get<std::int64_t>() : -1;
  if (it->is_number_float()) {
    const double d = it->get<double>();
    return d >= 0 && d <= 9007199254740992.0 && d == std::floor(d) ? std::int64_t(d) : -1;
  }
  return -1;
}

const json& array_of(const json& doc, const char* key) {
  static const json empty = json::array();
  const auto it = doc.find(key);
  return it != doc.end() && it->is_array() ? *it : empty;
}

// Every bufferView within its buffer and every image's bufferView present: checked before tinygltf
// hands an image loader a pointer into a buffer.
void check_views(const std::string& model, const json& doc) {
  const json& buffers = array_of(doc, "buffers");
  const json& views = array_of(doc, "bufferViews");
  for (std::size_t i = 0; i < views.size(); ++i) {
    const json& v = views[i];
    if (!v.is_object()) continue;
    const std::int64_t b = whole(v, "buffer", -1), off = whole(v, "byteOffset", 0), len = whole(v, "byteLength", -1);
    if (b < 0 || off < 0 || len < 0) continue;  // tinygltf names the missing or mistyped member
    const std::string el = model + ": bufferView " + std::to_string(i);
    if (std::size_t(b) >= buffers.size() || !buffers[std::size_t(b)].is_object())
      throw LoadError(el + ": names buffer " + std::to_string(b) + ", which does not exist (the file has " + std::to_string(buffers.size()) + ")");
    const std::int64_t have = whole(buffers[std::size_t(b)], "byteLength", -1);
    if (have >= 0 && (off > have || len > have - off))
      throw LoadError(el + " (offset " + std::to_string(off) + ", length " + std::to_string(len) + ") runs past the end of buffer " + std::to_string(b) +
                      " (" + fmt_bytes(std::uint64_t(have)) + ") [BUFFER_VIEW_TOO_LONG]");
  }
  const json& images = array_of(doc, "images");
  for (std::size_t i = 0; i < images.size(); ++i) {
    if (!images[i].is_object() || !images[i].contains("bufferView")) continue;
    const std::int64_t v = whole(images[i], "bufferView", -1);
    if (v < 0 || std::size_t(v) >= views.size())
      throw LoadError(model + ": image " + std::to_string(i) + ": bufferView " + images[i]["bufferView"].dump() + " does not exist (the file has " +
                      std::to_string(views.size()) + ")");
  }
}

bool is_data_uri(const std::string& u) { return u.rfind("data:", 0) == 0; }

}  // namespace

std::vector<Reference> check_references(const std::string& model_path, const json& doc, const FileAccess& access) {
  std::vector<Reference> refs;
  if (!doc.is_object()) return refs;
  check_views(model_path, doc);
  const Checker checker(model_path, access);
  auto each = [&](const char* key, const char* element, bool buffer) {
    const json& list = array_of(doc, key);
    for (std::size_t i = 0; i < list.size(); ++i) {
      if (!list[i].is_object()) continue;
      const auto u = list[i].find("uri");
      if (u == list[i].end() || !u->is_string() || is_data_uri(u->get<std::string>())) continue;
      const std::int64_t declared = buffer ? whole(list[i], "byteLength", -1) : -1;
      if (buffer && declared < 0) continue;  // tinygltf names the missing byteLength
      refs.push_back(checker.check(std::string(element) + " " + std::to_string(i), u->get<std::string>(), declared));
    }
  };
  each("buffers", "buffer", true);
  each("images", "image", false);
  return refs;
}

namespace {

const ReadList* list_of(void* user) { return static_cast<const ReadList*>(user); }

// The reference tinygltf asks for by name (its base directory joined with the decoded uri).
const Reference* find(const ReadList& l, const std::string& name) {
  for (const auto& r : l.refs)
    if (join(base_dir_of(l.model_path), url_decode(r.uri)) == name) return &r;
  return nullptr;
}

bool exists(const std::string& name, void* user) { return name == list_of(user)->model_path || find(*list_of(user), name) != nullptr; }

std::string expand(const std::string& name, void*) { return name; }  // no ~ or $VAR expansion

// Reads a file whole after an fstat of the open descriptor: regular, at most `limit` bytes, and the
// size it had when checked (`expect`, or any when -1).
bool read_checked(const std::string& path, std::uint64_t limit, std::int64_t expect, std::vector<unsigned char>* out, std::string* err) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return (*err = path + ": " + std::strerror(errno)), false;
  struct stat st {};
  bool ok = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && std::uint64_t(st.st_size) <= limit && (expect < 0 || st.st_size == expect);
  if (!ok) *err = path + ": no longer the regular file of the size it had when checked";
  if (ok) {
    out->resize(std::size_t(st.st_size));
    std::size_t got = 0;
    while (got < out->size()) {
      const ssize_t n = ::read(fd, out->data() + got, out->size() - got);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      got += std::size_t(n);
    }
    ok = got == out->size();
    if (!ok) *err = path + ": read " + std::to_string(got) + " of " + std::to_string(out->size()) + " bytes";
  }
  ::close(fd);
  return ok;
}

bool read_whole(std::vector<unsigned char>* out, std::string* err, const std::string& name, void* user) {
  const ReadList& l = *list_of(user);
  if (name == l.model_path) return read_checked(name, kMaxModelFileBytes, -1, out, err);
  const Reference* r = find(l, name);
  if (!r) return (*err = name + ": not a file this model may read"), false;
  return read_checked(r->path, r->bytes, std::int64_t(r->bytes), out, err);
}

bool write_whole(std::string* err, const std::string& name, const std::vector<unsigned char>&, void*) {
  *err = name + ": loading a model writes nothing";
  return false;
}

}  // namespace

void serve_reads_from(tinygltf::TinyGLTF& loader, const ReadList& list) {
  tinygltf::FsCallbacks fs{};
  fs.FileExists = exists;
  fs.ExpandFilePath = expand;
  fs.ReadWholeFile = read_whole;
  fs.WriteWholeFile = write_whole;
  fs.user_data = const_cast<ReadList*>(&list);
  loader.SetFsCallbacks(fs);
}

}  // namespace cs::asset
