// glTF 2.0 import (.gltf with external or embedded buffers, and .glb) with validation.
//
// Hard errors stop the load with a LoadError whose message names the file, the element and its
// index, and the rule (glTF-Validator's code where it has one), e.g.
//   "RiggedSimple.glb: mesh 0 primitive 0 JOINTS_0 (accessor 4) vertex 17 slot 2: joint index 9 out
//    of range, skin 0 has 2 joints [ACCESSOR_JOINTS_INDEX_OOB]"
// Soft problems are repaired and listed in Character::warnings with counts and where: weights not
// summing to 1 within LoadOptions::weight_sum_tolerance (renormalised), non-unit rotations
// (normalised), duplicate joints on a vertex (merged), more than 8 influences (the 8 heaviest kept).
// Unsupported features are reported: morph targets and 'weights' channels (warning: skinned without
// them), point and line primitives (warning: skinned, no triangles), sparse accessors and required
// extensions other than KHR_mesh_quantization and KHR_materials_* / KHR_texture_* (error).
//
// What is loaded: every mesh node of the scene (the default scene, else scene 0). A node with a skin
// becomes parts bound to that skin; a mesh node without a skin becomes parts rigidly attached to the
// node (one palette entry with an identity inverse bind matrix), so the whole scene skins. The skinned
// mesh node's own transform is ignored (glTF 3.7.3.2). Normals are computed area-weighted when absent.
#pragma once

#include "asset/character.h"
#include "asset/file_access.h"

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace tinygltf {
class Model;
}

namespace cs::asset {

struct LoadError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Limits on what a file may hold, so that every input is loaded in bounded time and memory (each
// is an error naming the element past it; README "Limits").
inline constexpr std::uint32_t kMaxHierarchyDepth = 1024;  // levels of the node hierarchy
inline constexpr std::size_t kMaxPaletteJoints = 65535;    // palette entries (skins' joints and rigid attachments): 16-bit ids
inline constexpr int kMaxJsonDepth = 64;                   // nesting of the JSON document (arrays and objects)
inline constexpr std::size_t kMaxNodes = std::size_t(1) << 18;     // nodes in the document (262,144)
inline constexpr std::size_t kMaxVertices = std::size_t(1) << 24;  // vertices of a character, all its parts (16,777,216)
inline constexpr std::size_t kMaxZeroValues = std::size_t(1) << 24; // values of an accessor without a bufferView (zeros: nothing in the file bounds them)

struct LoadOptions {
  double weight_sum_tolerance = 1e-3;  // |sum w - 1| above this is repaired with a warning
  double unit_quat_tolerance = 1e-3;   // | |q| - 1 | above this is repaired with a warning
  FileAccess access;                   // which files the model may reference (asset/file_access.h)
};

// The glTF document of a .glb or .gltf file as tinygltf reads it, images kept encoded or skipped,
// reading only the files `access` allows (asset/file_access.h; `refs`, when given, gets them);
// returns tinygltf's warnings. Throws LoadError naming the file.
std::string read_gltf_document(const std::string& path, tinygltf::Model& model, bool keep_images, const FileAccess& access = {},
                               std::vector<Reference>* refs = nullptr);
// Throws LoadError.
Character load_gltf(const std::string& path, const LoadOptions& options = {});
// A model as the commands name it: synthetic:V,J,K (asset/synthetic.h) or a glTF file.
Character load_model(const std::string& spec, const LoadOptions& options = {});

}  // namespace cs::asset
