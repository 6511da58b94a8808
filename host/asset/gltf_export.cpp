#include "asset/gltf_export.h"

#include <tiny_gltf.h>

#include <cstring>
#include <filesystem>

namespace cs::asset {
namespace {

namespace tg = tinygltf;

// Appends typed data to the single buffer and creates a bufferView + accessor for it.
class Builder {
 public:
  explicit Builder(tg::Model& m) : m_(m) {
    m_.buffers.emplace_back();
  }
  template <class T>
  int add(const std::vector<T>& data, int component_type, int type, std::size_t count, int target, bool normalized = false,
          bool with_bounds = false, int ncomp = 0) {
    std::vector<unsigned char>& buf = m_.buffers[0].data;
    while (buf.size() % 4) buf.push_back(0);
    tg::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = buf.size();
    bv.byteLength = data.size() * sizeof(T);
    bv.target = target;
    const auto* p = reinterpret_cast<const unsigned char*>(data.data());
    buf.insert(buf.end(), p, p + bv.byteLength);
    m_.bufferViews.push_back(bv);
    tg::Accessor a;
    a.bufferView = int(m_.bufferViews.size()) - 1;
    a.byteOffset = 0;
    a.componentType = component_type;
    a.type = type;
    a.count = count;
    a.normalized = normalized;
    if (with_bounds && count > 0) {
      a.minValues.assign(std::size_t(ncomp), std::numeric_limits<double>::infinity());
      a.maxValues.assign(std::size_t(ncomp), -std::numeric_limits<double>::infinity());
      for (std::size_t i = 0; i < count; ++i)
        for (int c = 0; c < ncomp; ++c) {
          const double v = double(data[i * std::size_t(ncomp) + std::size_t(c)]);
          a.minValues[std::size_t(c)] = std::min(a.minValues[std::size_t(c)], v);
          a.maxValues[std::size_t(c)] = std::max(a.maxValues[std::size_t(c)], v);
        }
    }
    m_.accessors.push_back(a);
    return int(m_.accessors.size()) - 1;
  }

 private:
  tg::Model& m_;
};

}  // namespace

namespace {

// A mesh of one primitive added to `m`, and a node (not yet added) that holds it.
tg::Node mesh_node(tg::Model& m, const tg::Primitive& prim, const std::string& name) {
  tg::Mesh mesh;
  mesh.name = name;
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);
  tg::Node node;
  node.name = name;
  node.mesh = int(m.meshes.size()) - 1;
  return node;
}

void write_model(tg::Model& m, const std::string& path, Format format, const std::string& tmp_suffix = ".tmp") {
  const bool binary = format == Format::kGlb;
  const std::filesystem::path target(path);
  io::require_directory_of(target);
  tg::TinyGLTF writer;
  if (format == Format::kGltfSeparate) {
    // tinygltf writes the .bin beside it itself.
    const std::string tmp = path + tmp_suffix;
    m.buffers[0].uri = target.stem().string() + ".bin";
    if (!writer.WriteGltfSceneToFile(&m, tmp, true, false, true, false)) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw io::WriteError(path + ": could not be written (disk full or not writable?)");
    }
    io::rename_into_place(tmp, path);
    return;
  }
  // Streamed through io::write_file, which checks that every byte reached the file (tinygltf's own
  // file writer does not report a full disk).
  io::write_file(
      target,
      [&](std::ostream& out) {
        if (!writer.WriteGltfSceneToStream(&m, out, !binary, binary)) throw std::runtime_error("tinygltf could not serialise the model");
      },
      tmp_suffix);
}

}  // namespace

namespace {

// Copies the source's materials, textures, samplers and images into `m` (images as buffer views of
// m's buffer, their bytes as the source encoded them), so that part materials keep their indices.
void copy_look(const Look& look, tg::Model& m) {
  if (!look.source) return;
  const tg::Model& src = *look.source;
  m.materials = src.materials;
  m.textures = src.textures;
  m.samplers = src.samplers;
  for (const std::string& e : src.extensionsUsed)
    if (e.rfind("KHR_materials_", 0) == 0 || e.rfind("KHR_texture_", 0) == 0 || e == "EXT_texture_webp") m.extensionsUsed.push_back(e);
  for (const std::string& e : src.extensionsRequired)
    if (e.rfind("KHR_materials_", 0) == 0 || e.rfind("KHR_texture_", 0) == 0 || e == "EXT_texture_webp") m.extensionsRequired.push_back(e);
  std::vector<unsigned char>& buf = m.buffers[0].data;
  for (const Image& im : look.images) {
    while (buf.size() % 4) buf.push_back(0);
    tg::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = buf.size();
    bv.byteLength = im.bytes.size();
    buf.insert(buf.end(), im.bytes.begin(), im.bytes.end());
    m.bufferViews.push_back(bv);
    tg::Image ti;
    ti.name = im.name;
    ti.mimeType = im.mime_type;
    ti.bufferView = int(m.bufferViews.size()) - 1;
    m.images.push_back(ti);
  }
}

}  // namespace

void save_static_meshes(const Character& c, const Look* look, const std::vector<const float*>& instance_vertices, std::uint32_t stream_floats,
                        const std::string& path, const std::vector<float>* texcoord1, const std::string& tmp_suffix) {
  tg::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "crowdskin bake";
  Builder b(m);
  {  // one allocation for the whole buffer (it is hundreds of MB for a large crowd)
    std::size_t bytes = c.indices.size() * 4 + c.mesh.vertex_count() * 16 + instance_vertices.size() * c.mesh.vertex_count() * stream_floats * 4 +
                        64 * (c.parts.size() * (instance_vertices.size() + 1) * 4);
    if (look)
      for (const Image& im : look->images) bytes += im.bytes.size() + 4;
    m.buffers[0].data.reserve(bytes);
  }
  if (look) copy_look(*look, m);
  tg::Scene scene;
  const bool uvs = !c.mesh.uvs.empty();
  // What every instance shares: each part's triangles (part-relative) and UVs, one accessor each.
  std::vector<int> part_indices(c.parts.size(), -1), part_uvs(c.parts.size(), -1), part_uv1(c.parts.size(), -1);
  for (std::size_t pi = 0; pi < c.parts.size(); ++pi) {
    const Part& p = c.parts[pi];
    std::vector<std::uint32_t> idx(c.indices.begin() + p.index_offset, c.indices.begin() + p.index_offset + p.index_count);
    for (auto& i : idx) i -= p.vertex_offset;
    if (!idx.empty())
      part_indices[pi] = b.add(idx, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, idx.size(), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    if (uvs) {
      std::vector<float> uv;
      for (std::uint32_t v = p.vertex_offset; v < p.vertex_offset + p.vertex_count; ++v) uv.insert(uv.end(), {c.mesh.uvs[v].x, c.mesh.uvs[v].y});
      part_uvs[pi] = b.add(uv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, p.vertex_count, TINYGLTF_TARGET_ARRAY_BUFFER);
    }
    if (texcoord1) {
      std::vector<float> uv(texcoord1->begin() + std::ptrdiff_t(p.vertex_offset) * 2, texcoord1->begin() + std::ptrdiff_t(p.vertex_offset + p.vertex_count) * 2);
      part_uv1[pi] = b.add(uv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, p.vertex_count, TINYGLTF_TARGET_ARRAY_BUFFER);
    }
  }
  for (std::size_t i = 0; i < instance_vertices.size(); ++i) {
    tg::Mesh mesh;
    mesh.name = "instance " + std::to_string(i);
    for (std::size_t pi = 0; pi < c.parts.size(); ++pi) {
      const Part& part = c.parts[pi];
      const std::size_t n = part.vertex_count;
      std::vector<float> pos, nrm, tan;
      pos.reserve(n * 3);
      nrm.reserve(n * 3);
      const float* v = instance_vertices[i] + std::size_t(part.vertex_offset) * stream_floats;
      for (std::size_t k = 0; k < n; ++k) {
        const float* p = v + k * stream_floats;
        pos.insert(pos.end(), {p[0], p[1], p[2]});
        nrm.insert(nrm.end(), {p[3], p[4], p[5]});
        if (stream_floats >= 10) tan.insert(tan.end(), {p[6], p[7], p[8], p[9]});
      }
      tg::Primitive prim;
      prim.mode = TINYGLTF_MODE_TRIANGLES;
      prim.attributes["POSITION"] = b.add(pos, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n, TINYGLTF_TARGET_ARRAY_BUFFER, false, true, 3);
      prim.attributes["NORMAL"] = b.add(nrm, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n, TINYGLTF_TARGET_ARRAY_BUFFER);
      if (!tan.empty()) prim.attributes["TANGENT"] = b.add(tan, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
      if (part_uvs[pi] >= 0) prim.attributes["TEXCOORD_0"] = part_uvs[pi];
      if (part_uv1[pi] >= 0) {
        if (part_uvs[pi] < 0) prim.attributes["TEXCOORD_0"] = part_uv1[pi];  // glTF: TEXCOORD_1 only after TEXCOORD_0
        prim.attributes["TEXCOORD_1"] = part_uv1[pi];
      }
      prim.indices = part_indices[pi];
      if (look && look->source && part.material >= 0 && std::size_t(part.material) < m.materials.size()) prim.material = part.material;
      mesh.primitives.push_back(prim);
    }
    m.meshes.push_back(mesh);
    tg::Node node;
    node.name = mesh.name;
    node.mesh = int(m.meshes.size()) - 1;
    m.nodes.push_back(node);
    scene.nodes.push_back(int(m.nodes.size()) - 1);
  }
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  write_model(m, path, Format::kGlb, tmp_suffix);
}

void save_gltf(const Character& c, const std::string& path, Format format) {
  tg::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "crowdskin";
  Builder b(m);
  for (const Node& n : c.nodes) {
    tg::Node tn;
    tn.name = n.name;
    tn.translation = {n.rest.translation.x, n.rest.translation.y, n.rest.translation.z};
    tn.rotation = {n.rest.rotation.x, n.rest.rotation.y, n.rest.rotation.z, n.rest.rotation.w};
    tn.scale = {n.rest.scale.x, n.rest.scale.y, n.rest.scale.z};
    m.nodes.push_back(tn);
  }
  tg::Scene scene;
  for (std::size_t i = 0; i < c.nodes.size(); ++i) {
    if (c.nodes[i].parent >= 0) m.nodes[std::size_t(c.nodes[i].parent)].children.push_back(int(i));
    else scene.nodes.push_back(int(i));
  }
  std::vector<int> skin_out(c.skins.size(), -1);
  for (std::size_t s = 0; s < c.skins.size(); ++s) {
    const Skin& sk = c.skins[s];
    if (sk.source < 0 && sk.joint_count == 1 && sk.name.rfind("rigid:", 0) == 0) continue;  // rigid attachment
    tg::Skin ts;
    ts.name = sk.name;
    std::vector<float> ibm;
    for (int k = 0; k < sk.joint_count; ++k) {
      const Joint& j = c.joints[std::size_t(sk.palette_offset + k)];
      ts.joints.push_back(j.node);
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 4; ++r) ibm.push_back(float(j.inverse_bind[col][r]));
    }
    ts.inverseBindMatrices = b.add(ibm, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_MAT4, std::size_t(sk.joint_count), 0);
    skin_out[s] = int(m.skins.size());
    m.skins.push_back(ts);
  }
  const RestMesh& rm = c.mesh;
  for (std::size_t pi = 0; pi < c.parts.size(); ++pi) {
    const Part& p = c.parts[pi];
    const Skin& sk = c.skins[std::size_t(p.skin)];
    tg::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    std::vector<float> pos, nrm, tan;
    std::vector<std::uint16_t> j0, j1;
    std::vector<float> w0, w1;
    const bool eight = p.max_influences > kFastPathInfluences;
    for (std::uint32_t v = p.vertex_offset; v < p.vertex_offset + p.vertex_count; ++v) {
      pos.insert(pos.end(), {rm.positions[v].x, rm.positions[v].y, rm.positions[v].z});
      nrm.insert(nrm.end(), {rm.normals[v].x, rm.normals[v].y, rm.normals[v].z});
      if (c.has_tangents()) tan.insert(tan.end(), {rm.tangents[v].x, rm.tangents[v].y, rm.tangents[v].z, rm.tangents[v].w});
      for (int k = 0; k < kMaxInfluences; ++k) {
        const bool used = k < rm.influence_count[v];
        const std::uint16_t jid = used ? std::uint16_t(rm.joints[v][std::size_t(k)] - sk.palette_offset) : 0;
        const float w = used ? rm.weights[v][std::size_t(k)] : 0.f;
        if (k < 4) {
          j0.push_back(jid);
          w0.push_back(w);
        } else if (eight) {
          j1.push_back(jid);
          w1.push_back(w);
        }
      }
    }
    const std::size_t n = p.vertex_count;
    prim.attributes["POSITION"] = b.add(pos, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n, TINYGLTF_TARGET_ARRAY_BUFFER, false, true, 3);
    prim.attributes["NORMAL"] = b.add(nrm, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n, TINYGLTF_TARGET_ARRAY_BUFFER);
    if (c.has_tangents()) prim.attributes["TANGENT"] = b.add(tan, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
    if (!rm.uvs.empty()) {
      std::vector<float> uv;
      for (std::uint32_t v = p.vertex_offset; v < p.vertex_offset + p.vertex_count; ++v) uv.insert(uv.end(), {rm.uvs[v].x, rm.uvs[v].y});
      prim.attributes["TEXCOORD_0"] = b.add(uv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, n, TINYGLTF_TARGET_ARRAY_BUFFER);
    }
    if (skin_out[std::size_t(p.skin)] >= 0) {
      prim.attributes["JOINTS_0"] = b.add(j0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
      prim.attributes["WEIGHTS_0"] = b.add(w0, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
      if (eight) {
        prim.attributes["JOINTS_1"] = b.add(j1, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
        prim.attributes["WEIGHTS_1"] = b.add(w1, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
      }
    }
    std::vector<std::uint32_t> idx(c.indices.begin() + p.index_offset, c.indices.begin() + p.index_offset + p.index_count);
    for (auto& i : idx) i -= p.vertex_offset;
    if (!idx.empty()) prim.indices = b.add(idx, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, idx.size(), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    // A node per part holds the mesh (and the skin); it goes at the root, its transform is ignored.
    tg::Node holder = mesh_node(m, prim, "part " + std::to_string(pi));
    if (skin_out[std::size_t(p.skin)] >= 0) {
      holder.skin = skin_out[std::size_t(p.skin)];
      m.nodes.push_back(holder);
      scene.nodes.push_back(int(m.nodes.size()) - 1);
    } else {
      // Rigid attachment: the mesh goes on a child of the node it is attached to (identity local).
      m.nodes.push_back(holder);
      m.nodes[std::size_t(c.joints[std::size_t(sk.palette_offset)].node)].children.push_back(int(m.nodes.size()) - 1);
    }
  }
  for (const asset::Clip& clip : c.clips) {
    tg::Animation a;
    a.name = clip.name;
    for (const asset::Channel& ch : clip.channels) {
      tg::AnimationSampler s;
      s.input = b.add(ch.times, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, ch.times.size(), 0, false, true, 1);
      const std::size_t per = ch.interpolation == asset::Interpolation::kCubicSpline ? 3 : 1;
      s.output = b.add(ch.values, TINYGLTF_COMPONENT_TYPE_FLOAT, ch.components() == 4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3,
                       ch.times.size() * per, 0);
      s.interpolation = ch.interpolation == asset::Interpolation::kStep ? "STEP"
                        : ch.interpolation == asset::Interpolation::kLinear ? "LINEAR" : "CUBICSPLINE";
      a.samplers.push_back(s);
      tg::AnimationChannel tc;
      tc.sampler = int(a.samplers.size()) - 1;
      tc.target_node = ch.node;
      tc.target_path = ch.path == asset::Path::kTranslation ? "translation" : ch.path == asset::Path::kRotation ? "rotation" : "scale";
      a.channels.push_back(tc);
    }
    m.animations.push_back(a);
  }
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  write_model(m, path, format);
}

}  // namespace cs::asset
