// `crowdskin bake`: offline baking of a skinned crowd, for artists' tools and game engines.
//
// Formats (docs/BAKE.md describes each file; docs/manifest.schema.json is the manifest's schema):
//  raw  DIR/frame_<index>.bin: instance after instance; each instance's vertices in part order; each
//       vertex its streams interleaved (position xyz, normal xyz, then tangent xyzw when the model has
//       tangents; the packed --vertex-format layouts as the manifest's `streams` say), little-endian.
//  glb  DIR/frame_<index>.glb: each instance a static mesh, one primitive per part, with the source's
//       UVs, materials, textures and images; the instances share each part's index and UV accessors.
//  usd  the raw frames, then Pixar's USD (scripts/crowdskin_usd.py, usd-core): DIR/crowd.usda, the
//       root layer (each instance a UsdGeomMesh with topology, UVs and material once), composing
//       DIR/usd/*.usdc value-clip layers that hold the time-sampled points, normals and extents.
//  vat  vertex animation textures (app/vat.h): DIR/vat_{position,normal}_<first frame>.{exr,png}
//       pages, and DIR/vat_mesh.glb, the rest mesh whose TEXCOORD_1 addresses the texture columns.
// Every format also writes DIR/topology.bin (triangles and UVs, as the manifest says) and the
// source's images under DIR/textures/. A manifest records what is complete; it is rewritten after
// every frame (or VAT page), so an interrupted bake leaves only whole files and a rerun goes on where
// it stopped. Shards (--shard I/N, or a scheduler's environment) each write their own manifest;
// merge_bake() checks that all are complete and writes DIR/manifest.json.
#pragma once

#include "app/progress.h"
#include "asset/file_access.h"
#include "io/write.h"
#include "skin/skinner.h"

#include <cstdint>
#include <stdexcept>
#include <string>

namespace cs::app {

enum class BakeFormat { kRaw, kGlb, kUsd, kVat };
const char* bake_format_name(BakeFormat f);
BakeFormat parse_bake_format(const std::string& s);  // throws std::invalid_argument

struct BakeOptions {
  std::string model;
  asset::FileAccess access;       // which files the model may reference (--allow-outside)
  std::string out_dir;
  std::uint32_t instances{1};
  bool instances_given{false};    // --instances was given (with --placement it must agree)
  std::string placement;          // --placement FILE (app/placement.h): one instance per row
  std::string clip;               // name or index; "" = clip 0
  std::int64_t frame_begin{0};    // first frame
  std::int64_t frame_end{-1};     // one past the last; -1: through the end of the clip
  double time{0};                 // time of frame 0, seconds
  double fps{30};
  skin::Method method{skin::Method::kDlb};
  BakeFormat format{BakeFormat::kRaw};
  skin::Format vertex_format{skin::Format::kF32};  // raw bakes only: glTF, USD and VAT take float32
  std::uint64_t seed{1};
  std::uint32_t shard_index{0}, shard_count{1};
  std::string device;
  // The most the Service's buffers may take (bytes; 0: its default share of the device's memory). A
  // crowd whose outputs do not all fit is skinned in groups that do, each written as it is done
  // (raw, usd, vat); a glb frame holds the whole crowd at once, so glb refuses such a crowd.
  std::size_t memory_cap{0};
  ProgressMode progress{ProgressMode::kOff};
  double progress_interval{5};    // seconds between progress lines (ProgressMode::kLines)
  // VAT
  std::uint32_t vat_max_width{8192}, vat_max_rows{8192};
  bool vat_half{false};           // EXR half instead of float32
  int vat_png_level{0};           // zlib level of the PNG pages (0: stored, as fast as the disk)
  std::size_t vat_page_bytes{std::size_t(256) << 20};  // host memory for one page while it is built
  // USD
  std::string python{"python3"};  // the interpreter with usd-core (pxr)
};

struct BakeResult {
  std::uint32_t frames_written{0}, frames_skipped{0};
  std::uint64_t bytes_written{0};  // this run's files (frames, pages), not the manifest's
  double seconds{0};
  std::string manifest;
};

// Throws std::invalid_argument (bad options or input, a directory holding a different bake),
// asset::LoadError, cl::NoDevice / NoPlatform, io::WriteError.
BakeResult bake(const BakeOptions& opt);

struct MergeResult {
  std::uint32_t shards{0}, frames{0};
  std::string manifest;
};
// Checks that DIR holds every shard's manifest of one bake (the same bake, shards 0..N-1, each one
// complete, every file listed present with its size) and writes DIR/manifest.json listing all of
// their frames (and, for USD, the root layer over every shard's layers). Throws std::invalid_argument
// naming what is missing; io::WriteError.
MergeResult merge_bake(const std::string& dir, const std::string& python = "python3");

// SHA-256 of a file as lowercase hex (OpenSSL libcrypto).
std::string sha256_file(const std::string& path);

// The USD exporter (scripts/crowdskin_usd.py): $CROWDSKIN_USD_EXPORTER, else beside the installed
// assets (share/crowdskin/), else the source tree's scripts/.
std::string usd_exporter_path();

}  // namespace cs::app
