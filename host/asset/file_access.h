// What a model may read: one file-access policy for every file a glTF document references (buffer
// and image uris), used by every command and the library through read_gltf_document (SECURITY.md).
//
// A uri is percent-decoded as tinygltf decodes it, taken relative to the model's folder, resolved
// with every symlink followed, and must then name a regular file inside the model's folder (or
// inside a folder of FileAccess::allow_outside). Absolute paths and URLs (a scheme such as file:)
// are refused; the working directory is never searched. A buffer's file must have exactly its
// declared byteLength, an image's at most kMaxImageFileBytes; both are checked with a stat before
// anything is read. Every bufferView must lie within its buffer, offsets without overflow, so that no
// byte outside a buffer is ever handed on (tinygltf gives image loaders &data[byteOffset] unchecked).
// Each refusal is a LoadError naming the file, the element, the uri and where it resolved.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace tinygltf {
class TinyGLTF;
}

namespace cs::asset {

inline constexpr std::uint64_t kMaxBufferFileBytes = std::uint64_t(1) << 31;  // a buffer's external file (2 GiB)
inline constexpr std::uint64_t kMaxImageFileBytes = std::uint64_t(1) << 29;   // an image's external file (512 MiB)
inline constexpr std::uint64_t kMaxModelFileBytes = (std::uint64_t(1) << 32) + 64;  // the .gltf or .glb itself (glb chunk lengths are 32-bit)

struct FileAccess {
  std::vector<std::string> allow_outside;  // folders besides the model's own whose files it may reference (--allow-outside DIR)
};

// One file a model references, as checked.
struct Reference {
  std::string element;  // "buffer 1", "image 0"
  std::string uri;      // as the document writes it
  std::string path;     // where it resolved: absolute, every symlink followed
  std::uint64_t bytes{0};  // its size at the check
};

// The files that `doc` (the JSON document of `model_path`) references, each checked against
// `access`, and every bufferView checked against its buffer. Throws LoadError.
std::vector<Reference> check_references(const std::string& model_path, const nlohmann::json& doc, const FileAccess& access);

// Serves tinygltf's file reads from `refs` only (its FsCallbacks): the model file itself and the
// checked references, each re-checked (regular, same size) when opened; every other name, the
// working directory's included, does not exist for it, and it writes nothing. `refs` and
// `model_path` must outlive the loader's use.
struct ReadList {
  std::string model_path;
  std::vector<Reference> refs;
};
void serve_reads_from(tinygltf::TinyGLTF& loader, const ReadList& list);

}  // namespace cs::asset
