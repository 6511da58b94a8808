// Export of a Character to glTF 2.0 (.glb, or .gltf with an embedded buffer), so generated assets are
// real glTF files other tools open. Writes nodes (TRS), skins with inverse bind matrices, one mesh per
// part (POSITION, NORMAL, TANGENT when present, JOINTS_0/WEIGHTS_0 and JOINTS_1/WEIGHTS_1 when a part
// has more than 4 influences; unsigned short joints, float weights; uint32 indices) and the clips.
// Rigid attachments (skins with source -1 and one joint) become mesh nodes without a skin.
#pragma once

#include "asset/character.h"
#include "asset/look.h"
#include "io/write.h"

#include <stdexcept>
#include <cstdint>
#include <string>
#include <vector>

namespace cs::asset {

enum class Format {
  kGlb,           // one binary .glb
  kGltfEmbedded,  // .gltf JSON with the buffer as a base64 data URI
  kGltfSeparate,  // .gltf JSON plus <stem>.bin next to it
};
// Written to a temporary name and renamed into place. Throws io::WriteError.
void save_gltf(const Character& c, const std::string& path, Format format = Format::kGlb);

// A frame of skinned instances as static meshes: one mesh + node per instance, one primitive per part
// with POSITION, NORMAL (and TANGENT when `stream_floats` is 10) from instance_vertices[i] (c's vertex
// count vertices, streams interleaved as the kernels write them). What the instances share is written
// once: each part's triangles and TEXCOORD_0 (c.mesh.uvs) are one accessor each, and with a `look`
// the source's materials, textures, samplers and images are carried over, each primitive keeping its
// part's material. `texcoord1` (2 floats per vertex of c) adds a second UV set shared by the
// instances (a VAT rest mesh's texture addresses; also written as TEXCOORD_0 when c has no UVs).
// Written atomically through path + tmp_suffix. Throws io::WriteError.
void save_static_meshes(const Character& c, const Look* look, const std::vector<const float*>& instance_vertices, std::uint32_t stream_floats,
                        const std::string& path, const std::vector<float>* texcoord1 = nullptr, const std::string& tmp_suffix = ".tmp");

}  // namespace cs::asset
