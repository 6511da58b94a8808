#include "asset/look.h"

#include "asset/gltf_import.h"
#include "asset/synthetic.h"

#include <tiny_gltf.h>

#include <cstring>

namespace cs::asset {

namespace tg = tinygltf;

namespace {

std::string sniff_mime(const std::vector<unsigned char>& b) {
  auto starts = [&](const char* sig, std::size_t n, std::size_t at = 0) { return b.size() >= at + n && std::memcmp(b.data() + at, sig, n) == 0; };
  if (starts("\x89PNG", 4)) return "image/png";
  if (starts("\xFF\xD8\xFF", 3)) return "image/jpeg";
  if (starts("RIFF", 4) && starts("WEBP", 4, 8)) return "image/webp";
  if (starts("\xABKTX 20", 7)) return "image/ktx2";
  return "application/octet-stream";
}

}  // namespace

std::string Image::extension() const {
  if (mime_type == "image/png") return "png";
  if (mime_type == "image/jpeg") return "jpg";
  if (mime_type == "image/webp") return "webp";
  if (mime_type == "image/ktx2") return "ktx2";
  return "bin";
}

Look load_look(const std::string& path, const FileAccess& access) {
  Look look;
  std::uint32_t v = 0, j = 0, k = 0;
  if (path.empty() || parse_synthetic(path, &v, &j, &k)) return look;
  auto model = std::make_shared<tg::Model>();
  const std::string warn = read_gltf_document(path, *model, true, access);
  for (std::size_t i = 0; i < model->images.size(); ++i) {
    const tg::Image& im = model->images[i];
    if (im.image.empty())
      throw LoadError(path + ": image " + std::to_string(i) + (im.uri.empty() ? "" : " (" + im.uri + ")") + " has no data: " +
                      (warn.empty() ? "missing file?" : warn));
    Image out;
    out.name = im.name.empty() ? "image_" + std::to_string(i) : im.name;
    out.bytes = im.image;
    out.mime_type = im.mimeType.empty() ? sniff_mime(out.bytes) : im.mimeType;
    look.images.push_back(std::move(out));
  }
  auto image_of = [&](int texture, const std::string& what) {
    if (texture < 0) return -1;
    if (std::size_t(texture) >= model->textures.size())
      throw LoadError(path + ": " + what + " uses texture " + std::to_string(texture) + ", out of range (file has " +
                      std::to_string(model->textures.size()) + ")");
    const int src = model->textures[std::size_t(texture)].source;
    if (src < -1 || src >= int(model->images.size()))
      throw LoadError(path + ": texture " + std::to_string(texture) + " uses image " + std::to_string(src) + ", out of range");
    return src;
  };
  for (std::size_t t = 0; t < model->textures.size(); ++t) {
    const int smp = model->textures[t].sampler;
    if (smp < -1 || smp >= int(model->samplers.size()))
      throw LoadError(path + ": texture " + std::to_string(t) + " uses sampler " + std::to_string(smp) + ", out of range (file has " +
                      std::to_string(model->samplers.size()) + ")");
    image_of(int(t), "texture " + std::to_string(t));
  }
  for (std::size_t i = 0; i < model->materials.size(); ++i) {
    const tg::Material& m = model->materials[i];
    const std::string what = "material " + std::to_string(i);
    Material out;
    out.name = m.name.empty() ? "material_" + std::to_string(i) : m.name;
    for (std::size_t c = 0; c < 4 && c < m.pbrMetallicRoughness.baseColorFactor.size(); ++c) out.base_color[c] = m.pbrMetallicRoughness.baseColorFactor[c];
    for (std::size_t c = 0; c < 3 && c < m.emissiveFactor.size(); ++c) out.emissive[c] = m.emissiveFactor[c];
    out.metallic = m.pbrMetallicRoughness.metallicFactor;
    out.roughness = m.pbrMetallicRoughness.roughnessFactor;
    out.double_sided = m.doubleSided;
    out.alpha_mode = m.alphaMode.empty() ? "OPAQUE" : m.alphaMode;
    out.alpha_cutoff = m.alphaCutoff;
    out.base_color_image = image_of(m.pbrMetallicRoughness.baseColorTexture.index, what + " baseColorTexture");
    out.normal_image = image_of(m.normalTexture.index, what + " normalTexture");
    // Not used here, but copied into glb output with the source's materials: a dangling one would
    // make that output invalid.
    image_of(m.pbrMetallicRoughness.metallicRoughnessTexture.index, what + " metallicRoughnessTexture");
    image_of(m.occlusionTexture.index, what + " occlusionTexture");
    image_of(m.emissiveTexture.index, what + " emissiveTexture");
    look.materials.push_back(std::move(out));
  }
  look.source = std::move(model);
  return look;
}

}  // namespace cs::asset
