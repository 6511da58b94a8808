// `crowdskin bake`: offline baking of a skinned crowd to vertex caches.
//
// raw: DIR/manifest.json (sharded: DIR/manifest.shard-I-of-N.json) plus one file per frame,
// frame_<index>.bin: instance after instance; each instance's vertices in part order; each vertex its
// streams interleaved (position xyz, normal xyz, then tangent xyzw when the model has tangents),
// little-endian float32. glb: frame_<index>.glb, each instance a static mesh. Every file is written
// to a temporary name and renamed into place; the manifest is rewritten after every frame, so an
// interrupted bake leaves only whole files and a rerun skips the frames the manifest lists whose files
// are there with the right size.
#pragma once

#include "io/write.h"
#include "skin/skinner.h"

#include <cstdint>
#include <stdexcept>
#include <string>

namespace cs::app {

struct BakeOptions {
  std::string model;
  std::string out_dir;
  std::uint32_t instances{1};
  std::string clip;               // name or index; "" = clip 0
  std::int64_t frame_begin{0};    // first frame
  std::int64_t frame_end{-1};     // one past the last; -1: through the end of the clip
  double time{0};                 // time of frame 0, seconds
  double fps{30};
  skin::Method method{skin::Method::kDlb};
  bool glb{false};
  skin::Format vertex_format{skin::Format::kF32};  // raw bakes only: glTF has no half or octahedral attributes
  std::uint64_t seed{1};
  std::uint32_t shard_index{0}, shard_count{1};
  std::string device;
  bool progress{false};
};

struct BakeResult {
  std::uint32_t frames_written{0}, frames_skipped{0};
  std::string manifest;
};

// Throws std::invalid_argument (bad options or a directory holding a different bake), asset::LoadError,
// cl::NoDevice / NoPlatform, io::WriteError.
BakeResult bake(const BakeOptions& opt);

// SHA-256 of a file as lowercase hex (OpenSSL libcrypto).
std::string sha256_file(const std::string& path);

}  // namespace cs::app
