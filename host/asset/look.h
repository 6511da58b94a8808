// What a renderer needs of a source model besides its geometry: materials and the images their
// textures use, kept so that baked output (glb, USD, VAT rest meshes) looks like the source. The UVs
// and each part's material index live in the Character (RestMesh::uvs, Part::material).
#pragma once

#include "asset/file_access.h"

#include <array>
#include <memory>
#include <string>
#include <vector>

namespace tinygltf {
class Model;
}

namespace cs::asset {

// An image as the source stores it: encoded bytes (PNG, JPEG, ...), never decoded.
struct Image {
  std::string name, mime_type;  // mime_type from the file, else from the bytes' signature
  std::vector<unsigned char> bytes;
  std::string extension() const;  // "png", "jpg", "webp", "ktx2" or "bin"
};

// The metallic-roughness material of glTF 2.0, as far as USD's UsdPreviewSurface and engines use it.
struct Material {
  std::string name;
  std::array<double, 4> base_color{1, 1, 1, 1};
  double metallic{1}, roughness{1};
  std::array<double, 3> emissive{0, 0, 0};
  bool double_sided{false};
  std::string alpha_mode{"OPAQUE"};
  double alpha_cutoff{0.5};
  int base_color_image{-1};  // index into Look::images, -1 none
  int normal_image{-1};
};

struct Look {
  std::vector<Material> materials;  // the source's materials, in its order (Part::material indexes them)
  std::vector<Image> images;        // the source's images, in its order
  // The source document itself, for glTF output that keeps materials, textures and samplers verbatim
  // (extensions included); null for a generated model.
  std::shared_ptr<const tinygltf::Model> source;
};

// The look of a glTF file (path as the commands name models: "synthetic:..." or "" give an empty
// Look). Throws LoadError naming the file and the image or material that cannot be read.
// Reads only the files `access` allows (asset/file_access.h).
Look load_look(const std::string& path, const FileAccess& access = {});

}  // namespace cs::asset
