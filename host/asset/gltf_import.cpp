#include "asset/gltf_import.h"

#include "asset/synthetic.h"

#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <functional>
#include <map>
#include <set>
#include <sstream>

namespace cs::asset {

int Character::max_influences() const {
  int m = 0;
  for (const Part& p : parts) m = std::max(m, p.max_influences);
  return m;
}

namespace {

namespace tg = tinygltf;

// Everything the loader reports goes through this: "<file>: <element>: <problem> [<rule>]".
struct Reporter {
  std::string file;
  std::vector<std::string>* warnings;
  [[noreturn]] void fail(const std::string& element, const std::string& problem, const std::string& rule = "") const {
    throw LoadError(file + ": " + element + ": " + problem + (rule.empty() ? "" : " [" + rule + "]"));
  }
  void warn(const std::string& element, const std::string& problem) const { warnings->push_back(element + ": " + problem); }
};

std::string idx(const char* what, std::size_t i) { return std::string(what) + " " + std::to_string(i); }

int component_size(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

int component_count(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

const char* component_name(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: return "byte";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return "unsigned byte";
    case TINYGLTF_COMPONENT_TYPE_SHORT: return "short";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return "unsigned short";
    case TINYGLTF_COMPONENT_TYPE_INT: return "int";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return "unsigned int";
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return "float";
    default: return "unknown";
  }
}

// One decoded component, normalised integers mapped as glTF 3.11 says.
double decode(const std::uint8_t* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const auto v = static_cast<std::int8_t>(p[0]);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      std::uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      std::int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      std::uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      std::int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    default: return 0.0;
  }
}

// An accessor decoded to doubles after every bounds check (glTF 3.6.2), sparse ones included.
struct Decoded {
  std::size_t count{0};
  int components{0};
  int component_type{0};
  bool normalized{false};
  std::vector<double> v;  // count * components
  double at(std::size_t i, int c) const { return v[i * std::size_t(components) + std::size_t(c)]; }
};

class Reader {
 public:
  Reader(const tg::Model& m, const Reporter& r) : m_(m), r_(r) {}

  // `what` names the element that uses the accessor, e.g. "mesh 0 primitive 1 POSITION".
  Decoded read(int accessor, const std::string& what) const {
    if (accessor < 0 || std::size_t(accessor) >= m_.accessors.size())
      r_.fail(what, "accessor index " + std::to_string(accessor) + " out of range (file has " +
                        std::to_string(m_.accessors.size()) + " accessors)");
    const tg::Accessor& a = m_.accessors[std::size_t(accessor)];
    const std::string el = what + " (accessor " + std::to_string(accessor) + ")";
    Decoded d;
    d.count = a.count;
    d.components = component_count(a.type);
    d.component_type = a.componentType;
    d.normalized = a.normalized;
    const int csize = component_size(a.componentType);
    if (d.components == 0 || csize == 0) r_.fail(el, "unknown accessor type or component type");
    const std::size_t elem = std::size_t(csize) * std::size_t(d.components);
    if (a.bufferView >= 0) {
      fill(a.bufferView, a.byteOffset, a.count, elem, csize, a, d, el);  // checks the bounds, then allocates
    } else {
      // No bufferView: all zeros (or sparse on zeros). Nothing in the file bounds the count, so cap
      // the values it would decode into (8 bytes each).
      if (d.count > kMaxZeroValues / std::size_t(d.components))
        r_.fail(el, "has no bufferView and " + std::to_string(d.count) + " elements of " + std::to_string(d.components) + " components, more than the limit of " +
                        std::to_string(kMaxZeroValues) + " values");
      d.v.assign(d.count * std::size_t(d.components), 0.0);
    }
    if (a.sparse.isSparse) {
      const int n = a.sparse.count;
      if (n < 0 || std::size_t(n) > d.count) r_.fail(el, "sparse count " + std::to_string(n) + " exceeds the accessor count");
      const int isize = component_size(a.sparse.indices.componentType);
      if (isize == 0 || a.sparse.indices.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT)
        r_.fail(el, "sparse indices have an invalid component type");
      Decoded ids;
      ids.components = 1;
      ids.v.assign(std::size_t(n), 0.0);
      tg::Accessor ia;
      ia.componentType = a.sparse.indices.componentType;
      ia.normalized = false;
      fill(a.sparse.indices.bufferView, std::size_t(a.sparse.indices.byteOffset), std::size_t(n), std::size_t(isize), isize,
           ia, ids, el + " sparse indices");
      Decoded vals;
      vals.components = d.components;
      vals.v.assign(std::size_t(n) * std::size_t(d.components), 0.0);
      fill(a.sparse.values.bufferView, std::size_t(a.sparse.values.byteOffset), std::size_t(n), elem, csize, a, vals,
           el + " sparse values");
      for (int k = 0; k < n; ++k) {
        const double i = ids.v[std::size_t(k)];
        if (i >= double(d.count)) r_.fail(el, "sparse index " + std::to_string(std::size_t(i)) + " out of range");
        for (int c = 0; c < d.components; ++c)
          d.v[std::size_t(i) * std::size_t(d.components) + std::size_t(c)] = vals.v[std::size_t(k) * std::size_t(d.components) + std::size_t(c)];
      }
    }
    if (a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT)
      for (std::size_t i = 0; i < d.v.size(); ++i)
        if (!std::isfinite(d.v[i]))
          r_.fail(el, "element " + std::to_string(i / std::size_t(d.components)) + " is " + (std::isnan(d.v[i]) ? "NaN" : "infinite"),
                  "ACCESSOR_INVALID_FLOAT");
    return d;
  }

  // Checks an accessor's type and component type before its data is read.
  void require(int accessor, const std::string& what, std::initializer_list<int> components,
               std::initializer_list<std::pair<int, bool>> types, const char* rule) const {
    if (accessor < 0 || std::size_t(accessor) >= m_.accessors.size())
      r_.fail(what, "accessor index " + std::to_string(accessor) + " out of range (file has " +
                        std::to_string(m_.accessors.size()) + " accessors)");
    const tg::Accessor& a = m_.accessors[std::size_t(accessor)];
    Decoded d;
    d.components = component_count(a.type);
    d.component_type = a.componentType;
    d.normalized = a.normalized;
    const bool comp_ok = std::find(components.begin(), components.end(), d.components) != components.end();
    bool type_ok = false;
    for (const auto& [t, norm] : types) type_ok |= (d.component_type == t && (t == TINYGLTF_COMPONENT_TYPE_FLOAT || d.normalized == norm));
    if (!comp_ok || !type_ok)
      r_.fail(what + " (accessor " + std::to_string(accessor) + ")",
              std::string("has ") + std::to_string(d.components) + " " + (d.normalized ? "normalized " : "") +
                  component_name(d.component_type) + " components, which this attribute does not allow",
              rule);
  }

 private:
  // Decodes `count` elements of `elem` bytes at `offset` in bufferView `view` into d, after the checks.
  void fill(int view, std::size_t offset, std::size_t count, std::size_t elem, int csize, const tg::Accessor& a,
            Decoded& d, const std::string& el) const {
    if (view < 0 || std::size_t(view) >= m_.bufferViews.size())
      r_.fail(el, "bufferView " + std::to_string(view) + " out of range");
    const tg::BufferView& bv = m_.bufferViews[std::size_t(view)];
    if (bv.buffer < 0 || std::size_t(bv.buffer) >= m_.buffers.size())
      r_.fail(el, "bufferView " + std::to_string(view) + " names buffer " + std::to_string(bv.buffer) + ", which does not exist");
    const tg::Buffer& buf = m_.buffers[std::size_t(bv.buffer)];
    if (bv.byteOffset > buf.data.size() || bv.byteLength > buf.data.size() - bv.byteOffset)
      r_.fail(el, "bufferView " + std::to_string(view) + " (offset " + std::to_string(bv.byteOffset) + ", length " +
                      std::to_string(bv.byteLength) + ") runs past the end of buffer " + std::to_string(bv.buffer) + " (" +
                      std::to_string(buf.data.size()) + " bytes)",
              "BUFFER_VIEW_TOO_LONG");
    const std::size_t stride = bv.byteStride ? bv.byteStride : elem;
    if (stride < elem) r_.fail(el, "byteStride " + std::to_string(stride) + " is smaller than an element (" + std::to_string(elem) + " bytes)");
    if (stride % std::size_t(csize) != 0) r_.fail(el, "byteStride is not a multiple of the component size");
    if (count > 0) {
      const std::size_t need = offset + stride * (count - 1) + elem;
      if (offset > bv.byteLength || need > bv.byteLength || (count - 1) > (bv.byteLength / stride))
        r_.fail(el, "byteOffset " + std::to_string(offset) + " with " + std::to_string(count) + " elements of stride " +
                        std::to_string(stride) + " needs " + std::to_string(need) + " bytes, bufferView " + std::to_string(view) +
                        " has " + std::to_string(bv.byteLength),
                "ACCESSOR_TOTAL_OFFSET_ALIGNMENT / ACCESSOR_TOO_LONG");
    }
    d.v.assign(count * std::size_t(d.components), 0.0);
    const std::uint8_t* base = buf.data.data() + bv.byteOffset + offset;
    for (std::size_t i = 0; i < count; ++i)
      for (int c = 0; c < d.components; ++c)
        d.v[i * std::size_t(d.components) + std::size_t(c)] = decode(base + i * stride + std::size_t(c * csize), a.componentType, a.normalized);
  }

  const tg::Model& m_;
  const Reporter& r_;
};

bool no_image_loader(tg::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;  // textures are not needed for skinning
}

// Keeps every image's bytes (buffer view, data URI or file) encoded, as the file has them.
bool keep_encoded(tg::Image* image, const int, std::string*, std::string*, int, int, const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

asset::Trs node_trs(const tg::Node& n, std::size_t index, const Reporter& rep, const LoadOptions& opt) {
  asset::Trs t;
  const std::string el = idx("node", index);
  if (!n.matrix.empty()) {
    if (n.matrix.size() != 16) rep.fail(el, "matrix has " + std::to_string(n.matrix.size()) + " elements, not 16");
    if (!n.translation.empty() || !n.rotation.empty() || !n.scale.empty()) rep.fail(el, "has both matrix and TRS", "NODE_MATRIX_TRS");
    glm::dmat4 m;
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) {
        m[c][r] = n.matrix[std::size_t(c * 4 + r)];
        if (!std::isfinite(m[c][r])) rep.fail(el, "matrix element " + std::to_string(c * 4 + r) + " is not finite", "ACCESSOR_INVALID_FLOAT");
      }
    if (std::abs(m[0][3]) + std::abs(m[1][3]) + std::abs(m[2][3]) + std::abs(m[3][3] - 1.0) > 1e-6)
      rep.fail(el, "matrix is projective (last row is not 0 0 0 1)", "NODE_MATRIX_NON_TRS");
    t.translation = glm::dvec3(m[3]);
    glm::dmat3 r(m);
    t.scale = glm::dvec3(glm::length(r[0]), glm::length(r[1]), glm::length(r[2]));
    if (glm::determinant(r) < 0) t.scale.x = -t.scale.x;
    for (int k = 0; k < 3; ++k) {
      if (t.scale[k] == 0.0) rep.fail(el, "matrix has a zero scale", "NODE_MATRIX_NON_TRS");
      r[k] /= t.scale[k];
    }
    const glm::dmat3 rtr = glm::transpose(r) * r;
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k)
        if (std::abs(rtr[c][k] - (c == k ? 1.0 : 0.0)) > 1e-4) rep.fail(el, "matrix has shear: it is not decomposable to TRS", "NODE_MATRIX_NON_TRS");
    t.rotation = glm::normalize(glm::quat_cast(r));
    return t;
  }
  auto finite = [&](const std::vector<double>& v, const char* what) {
    for (double x : v)
      if (!std::isfinite(x)) rep.fail(el, std::string(what) + " is not finite", "ACCESSOR_INVALID_FLOAT");
  };
  finite(n.translation, "translation");
  finite(n.rotation, "rotation");
  finite(n.scale, "scale");
  if (n.translation.size() == 3) t.translation = glm::dvec3(n.translation[0], n.translation[1], n.translation[2]);
  if (n.scale.size() == 3) t.scale = glm::dvec3(n.scale[0], n.scale[1], n.scale[2]);
  if (n.rotation.size() == 4) {
    glm::dquat q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
    const double len = glm::length(q);
    if (!(len > 0)) rep.fail(el, "rotation is the zero quaternion", "ROTATION_NON_UNIT");
    if (std::abs(len - 1.0) > opt.unit_quat_tolerance)
      rep.warn(el, "rotation has length " + std::to_string(len) + ", normalised [ROTATION_NON_UNIT]");
    t.rotation = q / len;
  }
  return t;
}

// Triangles of a primitive as absolute vertex ids; strips and fans converted.
std::vector<std::uint32_t> triangles(const tg::Primitive& p, std::size_t vcount, std::uint32_t base, const Reader& rd,
                                     const std::string& el, const Reporter& rep) {
  std::vector<std::uint32_t> ids;
  if (p.indices >= 0) {
    const Decoded d = rd.read(p.indices, el + " indices");
    if (d.components != 1 || d.component_type == TINYGLTF_COMPONENT_TYPE_FLOAT)
      rep.fail(el + " indices (accessor " + std::to_string(p.indices) + ")", "must be unsigned integer scalars");
    ids.resize(d.count);
    for (std::size_t i = 0; i < d.count; ++i) {
      if (d.v[i] >= double(vcount))
        rep.fail(el + " indices (accessor " + std::to_string(p.indices) + ")",
                 "index " + std::to_string(std::size_t(d.v[i])) + " at " + std::to_string(i) + " out of range (" +
                     std::to_string(vcount) + " vertices)",
                 "ACCESSOR_INDEX_OOB");
      ids[i] = std::uint32_t(d.v[i]);
    }
  } else {
    ids.resize(vcount);
    for (std::size_t i = 0; i < vcount; ++i) ids[i] = std::uint32_t(i);
  }
  std::vector<std::uint32_t> tri;
  const int mode = p.mode < 0 ? TINYGLTF_MODE_TRIANGLES : p.mode;
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    for (std::size_t i = 0; i + 2 < ids.size(); i += 3) tri.insert(tri.end(), {ids[i], ids[i + 1], ids[i + 2]});
  } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
    for (std::size_t i = 0; i + 2 < ids.size(); ++i) {
      if (i % 2 == 0) tri.insert(tri.end(), {ids[i], ids[i + 1], ids[i + 2]});
      else tri.insert(tri.end(), {ids[i + 1], ids[i], ids[i + 2]});
    }
  } else if (mode == TINYGLTF_MODE_TRIANGLE_FAN) {
    for (std::size_t i = 1; i + 1 < ids.size(); ++i) tri.insert(tri.end(), {ids[0], ids[i], ids[i + 1]});
  } else {
    rep.warn(el, "mode " + std::to_string(mode) + " (points or lines) is skinned but has no triangles");
  }
  for (auto& t : tri) t += base;
  return tri;
}

struct Influence {
  std::uint32_t joint;
  double weight;
};

// Up to three examples of where a repair happened, for the warning text.
struct Where {
  std::size_t count{0};
  std::string first;
  void add(std::size_t v) {
    if (count < 3) first += (count ? ", " : "") + std::to_string(v);
    ++count;
  }
  std::string text() const { return std::to_string(count) + " vertices (first: " + first + (count > 3 ? ", ..." : "") + ")"; }
};

class Importer {
 public:
  Importer(const tg::Model& m, const std::string& file, const LoadOptions& opt, Character& out)
      : m_(m), opt_(opt), out_(out), rep_{file, &out.warnings}, rd_(m, rep_) {}

  void run() {
    extensions();
    hierarchy();
    skins();
    meshes();
    animations();
    if (out_.parts.empty()) rep_.fail("scene " + std::to_string(scene_), "has no mesh to skin");
  }

 private:
  void extensions() {
    static const std::set<std::string> supported = {"KHR_mesh_quantization", "KHR_materials_unlit", "KHR_texture_transform",
                                                    "KHR_materials_pbrSpecularGlossiness", "KHR_materials_emissive_strength",
                                                    "KHR_texture_basisu", "KHR_materials_variants", "KHR_lights_punctual"};
    for (const auto& e : m_.extensionsRequired)
      if (!supported.count(e) && e.rfind("KHR_materials_", 0) != 0)
        rep_.fail("extensionsRequired", "extension " + e + " is not supported (it may change the geometry)", "UNSUPPORTED_EXTENSION");
    for (const auto& e : m_.extensionsUsed)
      if (e == "KHR_draco_mesh_compression" || e == "EXT_meshopt_compression" || e == "EXT_mesh_gpu_instancing")
        rep_.warn("extensionsUsed", e + " is not supported; the uncompressed / non-instanced data is used");
  }

  void hierarchy() {
    const std::size_t n = m_.nodes.size();
    if (n > kMaxNodes)
      rep_.fail("nodes", "the document has " + std::to_string(n) + " nodes, more than the limit of " + std::to_string(kMaxNodes));
    std::vector<int> parent(n, -1);
    for (std::size_t i = 0; i < n; ++i)
      for (int c : m_.nodes[i].children) {
        if (c < 0 || std::size_t(c) >= n) rep_.fail(idx("node", i), "child " + std::to_string(c) + " does not exist");
        if (std::size_t(c) == i) rep_.fail(idx("node", i), "is its own child", "NODE_LOOP");
        if (parent[std::size_t(c)] >= 0)
          rep_.fail(idx("node", std::size_t(c)), "has two parents (nodes " + std::to_string(parent[std::size_t(c)]) + " and " + std::to_string(i) + ")",
                    "NODE_PARENT_OVERRIDE");
        parent[std::size_t(c)] = int(i);
      }
    // A cycle (walking up never reaches a root) and each node's depth, in one pass: every node is
    // walked once (state 1 while on the current path, 2 once its depth is known).
    std::vector<std::uint8_t> state(n, 0);
    std::vector<std::uint32_t> depth(n, 0);
    std::vector<int> path;
    for (std::size_t i = 0; i < n; ++i) {
      path.clear();
      int k = int(i);
      while (k >= 0 && state[std::size_t(k)] == 0) {
        state[std::size_t(k)] = 1;
        path.push_back(k);
        k = parent[std::size_t(k)];
      }
      if (k >= 0 && state[std::size_t(k)] == 1) rep_.fail(idx("node", std::size_t(k)), "is part of a cycle in the node hierarchy", "NODE_LOOP");
      std::uint32_t d = k >= 0 ? depth[std::size_t(k)] + 1 : 0;
      for (auto it = path.rbegin(); it != path.rend(); ++it, ++d) {
        depth[std::size_t(*it)] = d;
        state[std::size_t(*it)] = 2;
        if (d >= kMaxHierarchyDepth)
          rep_.fail(idx("node", std::size_t(*it)), "is " + std::to_string(d + 1) + " levels deep in the node hierarchy, more than the limit of " +
                                                     std::to_string(kMaxHierarchyDepth));
      }
    }
    std::vector<int> roots;
    if (!m_.scenes.empty()) {
      scene_ = m_.defaultScene >= 0 ? m_.defaultScene : 0;
      if (std::size_t(scene_) >= m_.scenes.size()) rep_.fail("scene", "default scene " + std::to_string(scene_) + " does not exist");
      roots = m_.scenes[std::size_t(scene_)].nodes;
    } else {
      for (std::size_t i = 0; i < n; ++i)
        if (parent[i] < 0) roots.push_back(int(i));
    }
    node_map_.assign(n, -1);
    // Depth first, children in order, without recursion: (file node, Character parent) pairs.
    std::vector<std::pair<int, int>> stack;
    auto visit = [&](int root) {
      stack.assign(1, {root, -1});
      while (!stack.empty()) {
        const auto [src, par] = stack.back();
        stack.pop_back();
        if (node_map_[std::size_t(src)] >= 0) continue;
        Node nd;
        nd.name = m_.nodes[std::size_t(src)].name;
        nd.parent = par;
        nd.source = src;
        nd.rest = node_trs(m_.nodes[std::size_t(src)], std::size_t(src), rep_, opt_);
        node_map_[std::size_t(src)] = int(out_.nodes.size());
        out_.nodes.push_back(nd);
        const int me = node_map_[std::size_t(src)];
        const auto& children = m_.nodes[std::size_t(src)].children;
        for (auto it = children.rbegin(); it != children.rend(); ++it) stack.emplace_back(*it, me);
      }
    };
    for (int r : roots) {
      if (r < 0 || std::size_t(r) >= n) rep_.fail("scene " + std::to_string(scene_), "root node " + std::to_string(r) + " does not exist");
      if (parent[std::size_t(r)] >= 0) rep_.fail("scene " + std::to_string(scene_), "root node " + std::to_string(r) + " has a parent", "SCENE_NON_ROOT_NODE");
      visit(r);
    }
  }

  void skins() {
    skin_map_.assign(m_.skins.size(), -1);
  }

  // The palette of a file skin, created on first use.
  int skin_of(int s, const std::string& by) {
    if (s < 0 || std::size_t(s) >= m_.skins.size()) rep_.fail(by, "skin " + std::to_string(s) + " does not exist");
    if (skin_map_[std::size_t(s)] >= 0) return skin_map_[std::size_t(s)];
    const tg::Skin& sk = m_.skins[std::size_t(s)];
    const std::string el = idx("skin", std::size_t(s));
    if (sk.joints.empty()) rep_.fail(el, "has no joints");
    Skin out;
    out.name = sk.name;
    out.source = s;
    out.palette_offset = int(out_.joints.size());
    out.joint_count = int(sk.joints.size());
    std::vector<glm::dmat4> ibm(sk.joints.size(), glm::dmat4(1.0));
    if (sk.inverseBindMatrices >= 0) {
      const Decoded d = rd_.read(sk.inverseBindMatrices, el + " inverseBindMatrices");
      if (d.components != 16 || d.component_type != TINYGLTF_COMPONENT_TYPE_FLOAT)
        rep_.fail(el + " inverseBindMatrices", "must be float MAT4", "SKIN_IBM_INVALID_FORMAT");
      if (d.count < sk.joints.size())
        rep_.fail(el + " inverseBindMatrices", std::to_string(d.count) + " matrices for " + std::to_string(sk.joints.size()) + " joints",
                  "INVALID_IBM_ACCESSOR_COUNT");
      for (std::size_t k = 0; k < sk.joints.size(); ++k) {
        for (int c = 0; c < 4; ++c)
          for (int r = 0; r < 4; ++r) ibm[k][c][r] = d.at(k, c * 4 + r);
        if (std::abs(ibm[k][0][3]) + std::abs(ibm[k][1][3]) + std::abs(ibm[k][2][3]) + std::abs(ibm[k][3][3] - 1.0) > 1e-6)
          rep_.fail(el + " inverseBindMatrices", "matrix " + std::to_string(k) + " has a 4th row other than (0, 0, 0, 1)", "ACCESSOR_INVALID_IBM");
        // Singular relative to the matrix's own scale: an armature at x100 * x100 has inverse binds
        // scaled by 1e-4 (|det| 1e-12), which are fine.
        const glm::dmat3 l(ibm[k]);
        const double size = std::max({glm::length(l[0]), glm::length(l[1]), glm::length(l[2])});
        if (!(std::abs(glm::determinant(l)) > 1e-12 * size * size * size))
          rep_.fail(el + " inverseBindMatrices", "matrix " + std::to_string(k) + " is singular");
      }
    }
    std::map<int, int> node_to_entry;
    for (std::size_t k = 0; k < sk.joints.size(); ++k) {
      const int src = sk.joints[k];
      if (src < 0 || std::size_t(src) >= m_.nodes.size())
        rep_.fail(el, "joint " + std::to_string(k) + " names node " + std::to_string(src) + ", which does not exist");
      if (node_map_[std::size_t(src)] < 0)
        rep_.fail(el, "joint " + std::to_string(k) + " (node " + std::to_string(src) + ") is not in scene " + std::to_string(scene_),
                  "NODE_SKIN_NO_SCENE");
      if (node_to_entry.count(node_map_[std::size_t(src)]))
        rep_.fail(el, "joint " + std::to_string(k) + " (node " + std::to_string(src) + ") is listed twice");
      node_to_entry[node_map_[std::size_t(src)]] = out.palette_offset + int(k);
      if (out_.joints.size() >= kMaxPaletteJoints) palette_full(el);
      Joint j;
      j.node = node_map_[std::size_t(src)];
      j.inverse_bind = ibm[k];
      out_.joints.push_back(j);
    }
    for (int k = out.palette_offset; k < out.palette_offset + out.joint_count; ++k) {  // nearest joint ancestor
      for (int a = out_.nodes[std::size_t(out_.joints[std::size_t(k)].node)].parent; a >= 0; a = out_.nodes[std::size_t(a)].parent) {
        const auto it = node_to_entry.find(a);
        if (it != node_to_entry.end()) {
          out_.joints[std::size_t(k)].parent = it->second;
          break;
        }
      }
    }
    skin_map_[std::size_t(s)] = int(out_.skins.size());
    out_.skins.push_back(out);
    return skin_map_[std::size_t(s)];
  }

  // A one-joint palette for a mesh attached rigidly to a node.
  [[noreturn]] void palette_full(const std::string& el) {
    rep_.fail(el, "needs palette joint " + std::to_string(kMaxPaletteJoints + 1) + ": the model's skins and rigid attachments together may have at most " +
                      std::to_string(kMaxPaletteJoints) + " (joint ids are 16-bit)");
  }

  int rigid_skin(int node) {
    const auto it = rigid_.find(node);
    if (it != rigid_.end()) return it->second;
    if (out_.joints.size() >= kMaxPaletteJoints) palette_full(idx("node", std::size_t(out_.nodes[std::size_t(node)].source)) + " (a mesh attached rigidly)");
    Skin s;
    s.name = "rigid:" + out_.nodes[std::size_t(node)].name;
    s.palette_offset = int(out_.joints.size());
    s.joint_count = 1;
    Joint j;
    j.node = node;
    out_.joints.push_back(j);
    rigid_[node] = int(out_.skins.size());
    out_.skins.push_back(s);
    return rigid_[node];
  }

  void meshes() {
    for (std::size_t ni = 0; ni < out_.nodes.size(); ++ni) {
      const int src = out_.nodes[ni].source;
      const tg::Node& n = m_.nodes[std::size_t(src)];
      if (n.mesh < 0) {
        if (n.skin >= 0) rep_.fail(idx("node", std::size_t(src)), "has a skin but no mesh");
        continue;
      }
      if (std::size_t(n.mesh) >= m_.meshes.size()) rep_.fail(idx("node", std::size_t(src)), "mesh " + std::to_string(n.mesh) + " does not exist");
      const int skin = n.skin >= 0 ? skin_of(n.skin, idx("node", std::size_t(src))) : rigid_skin(int(ni));
      const tg::Mesh& mesh = m_.meshes[std::size_t(n.mesh)];
      for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) primitive(src, n.mesh, int(pi), skin, n.skin >= 0);
    }
  }

  void primitive(int node, int mesh, int prim, int skin, bool skinned) {
    const tg::Primitive& p = m_.meshes[std::size_t(mesh)].primitives[std::size_t(prim)];
    const std::string el = "mesh " + std::to_string(mesh) + " primitive " + std::to_string(prim);
    auto attr = [&](const std::string& name) {
      const auto it = p.attributes.find(name);
      return it == p.attributes.end() ? -1 : it->second;
    };
    if (!p.targets.empty())
      rep_.warn(el, std::to_string(p.targets.size()) + " morph targets are not supported; skinned without them");
    for (const char* ext : {"KHR_draco_mesh_compression", "EXT_meshopt_compression"})
      if (p.extensions.count(ext))
        rep_.fail(el, std::string("is compressed with ") + ext + ", which crowdskin does not decode: its geometry would be lost; export it uncompressed",
                  "UNSUPPORTED_EXTENSION");
    const int pos_acc = attr("POSITION");
    if (pos_acc < 0) rep_.fail(el, "has no POSITION attribute");
    rd_.require(pos_acc, el + " POSITION", {3},
                {{TINYGLTF_COMPONENT_TYPE_FLOAT, false}, {TINYGLTF_COMPONENT_TYPE_BYTE, false}, {TINYGLTF_COMPONENT_TYPE_BYTE, true},
                 {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, false}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, true},
                 {TINYGLTF_COMPONENT_TYPE_SHORT, false}, {TINYGLTF_COMPONENT_TYPE_SHORT, true},
                 {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, false}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, true}},
                "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
    const std::size_t declared = m_.accessors[std::size_t(pos_acc)].count;  // (require checked the index)
    if (declared > kMaxVertices - std::min(kMaxVertices, out_.mesh.positions.size()))
      rep_.fail(el + " POSITION (accessor " + std::to_string(pos_acc) + ")",
                "has " + std::to_string(declared) + " vertices, which brings the model to " + std::to_string(out_.mesh.positions.size() + declared) +
                    ", more than the limit of " + std::to_string(kMaxVertices));
    const Decoded pos = rd_.read(pos_acc, el + " POSITION");
    if (m_.accessors[std::size_t(pos_acc)].bufferView < 0 && !m_.accessors[std::size_t(pos_acc)].sparse.isSparse)
      rep_.fail(el + " POSITION (accessor " + std::to_string(pos_acc) + ")",
                "has no data (no bufferView and no sparse values): every vertex would be at the origin");
    const std::size_t vc = pos.count;
    auto same_count = [&](const Decoded& d, const std::string& name) {
      if (d.count != vc)
        rep_.fail(el + " " + name, std::to_string(d.count) + " elements but POSITION has " + std::to_string(vc), "MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT");
    };
    Part part;
    part.node = node;
    part.mesh = mesh;
    part.primitive = prim;
    part.skin = skin;
    part.vertex_offset = std::uint32_t(out_.mesh.positions.size());
    part.vertex_count = std::uint32_t(vc);
    const auto tri = triangles(p, vc, part.vertex_offset, rd_, el, rep_);
    part.index_offset = std::uint32_t(out_.indices.size());
    part.index_count = std::uint32_t(tri.size());
    out_.indices.insert(out_.indices.end(), tri.begin(), tri.end());

    RestMesh& rm = out_.mesh;
    for (std::size_t v = 0; v < vc; ++v) rm.positions.emplace_back(pos.at(v, 0), pos.at(v, 1), pos.at(v, 2));
    const int nrm_acc = attr("NORMAL");
    if (nrm_acc >= 0) {
      rd_.require(nrm_acc, el + " NORMAL", {3},
                  {{TINYGLTF_COMPONENT_TYPE_FLOAT, false}, {TINYGLTF_COMPONENT_TYPE_BYTE, true}, {TINYGLTF_COMPONENT_TYPE_SHORT, true}},
                  "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
      const Decoded nrm = rd_.read(nrm_acc, el + " NORMAL");
      same_count(nrm, "NORMAL");
      for (std::size_t v = 0; v < vc; ++v) {
        glm::vec3 n(nrm.at(v, 0), nrm.at(v, 1), nrm.at(v, 2));
        const float l = glm::length(n);
        rm.normals.push_back(l > 0 ? n / l : glm::vec3(0, 0, 1));
      }
    } else {
      area_weighted_normals(part, tri);
    }
    const int tan_acc = attr("TANGENT");
    if (tan_acc >= 0) {
      rd_.require(tan_acc, el + " TANGENT", {4},
                  {{TINYGLTF_COMPONENT_TYPE_FLOAT, false}, {TINYGLTF_COMPONENT_TYPE_BYTE, true}, {TINYGLTF_COMPONENT_TYPE_SHORT, true}},
                  "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
      const Decoded tan = rd_.read(tan_acc, el + " TANGENT");
      same_count(tan, "TANGENT");
      if (rm.tangents.size() < part.vertex_offset) rm.tangents.resize(part.vertex_offset, glm::vec4(1, 0, 0, 1));
      for (std::size_t v = 0; v < vc; ++v) rm.tangents.emplace_back(tan.at(v, 0), tan.at(v, 1), tan.at(v, 2), tan.at(v, 3) < 0 ? -1.f : 1.f);
    } else if (!rm.tangents.empty()) {
      rm.tangents.resize(rm.positions.size(), glm::vec4(1, 0, 0, 1));
    }
    const int uv_acc = attr("TEXCOORD_0");
    if (uv_acc >= 0) {
      rd_.require(uv_acc, el + " TEXCOORD_0", {2},
                  {{TINYGLTF_COMPONENT_TYPE_FLOAT, false}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, true}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, true},
                   {TINYGLTF_COMPONENT_TYPE_BYTE, false}, {TINYGLTF_COMPONENT_TYPE_BYTE, true}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, false},
                   {TINYGLTF_COMPONENT_TYPE_SHORT, false}, {TINYGLTF_COMPONENT_TYPE_SHORT, true}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, false}},
                  "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
      const Decoded uv = rd_.read(uv_acc, el + " TEXCOORD_0");
      same_count(uv, "TEXCOORD_0");
      rm.uvs.resize(part.vertex_offset, glm::vec2(0));
      for (std::size_t v = 0; v < vc; ++v) rm.uvs.emplace_back(uv.at(v, 0), uv.at(v, 1));
    } else if (!rm.uvs.empty()) {
      rm.uvs.resize(rm.positions.size(), glm::vec2(0));
    }
    if (p.material >= 0 && std::size_t(p.material) >= m_.materials.size())
      rep_.fail(el, "material " + std::to_string(p.material) + " out of range (file has " + std::to_string(m_.materials.size()) + " materials)");
    part.material = p.material;
    influences(p, el, skin, skinned, vc, part);
    out_.parts.push_back(part);
  }

  void area_weighted_normals(const Part& part, const std::vector<std::uint32_t>& tri) {
    RestMesh& rm = out_.mesh;
    std::vector<glm::dvec3> acc(part.vertex_count, glm::dvec3(0.0));
    for (std::size_t t = 0; t + 2 < tri.size(); t += 3) {
      const glm::dvec3 a = rm.positions[tri[t]], b = rm.positions[tri[t + 1]], c = rm.positions[tri[t + 2]];
      const glm::dvec3 n = glm::cross(b - a, c - a);  // length = twice the area: area weighting
      for (int k = 0; k < 3; ++k) acc[tri[t + std::size_t(k)] - part.vertex_offset] += n;
    }
    std::size_t lonely = 0;
    for (const auto& n : acc) {
      const double l = glm::length(n);
      if (!(l > 0)) ++lonely;
      rm.normals.push_back(l > 0 ? glm::vec3(n / l) : glm::vec3(0, 0, 1));
    }
    rep_.warn("mesh " + std::to_string(part.mesh) + " primitive " + std::to_string(part.primitive),
              "has no NORMAL; computed area-weighted from the triangles" +
                  (lonely ? " (" + std::to_string(lonely) + " vertices in no triangle got +z)" : std::string()));
  }

  void influences(const tg::Primitive& p, const std::string& el, int skin, bool skinned, std::size_t vc, Part& part) {
    RestMesh& rm = out_.mesh;
    const Skin& sk = out_.skins[std::size_t(skin)];
    std::vector<std::vector<Influence>> per(vc);
    if (skinned) {
      int sets = 0;
      while (p.attributes.count("JOINTS_" + std::to_string(sets)) || p.attributes.count("WEIGHTS_" + std::to_string(sets))) {
        const std::string jn = "JOINTS_" + std::to_string(sets), wn = "WEIGHTS_" + std::to_string(sets);
        if (!p.attributes.count(jn) || !p.attributes.count(wn))
          rep_.fail(el, "has " + (p.attributes.count(jn) ? jn : wn) + " without " + (p.attributes.count(jn) ? wn : jn),
                    "MESH_PRIMITIVE_JOINTS_WEIGHTS_MISMATCH");
        const int ja = p.attributes.at(jn), wa = p.attributes.at(wn);
        rd_.require(ja, el + " " + jn, {4}, {{TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, false}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, false}},
                    "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
        rd_.require(wa, el + " " + wn, {4},
                    {{TINYGLTF_COMPONENT_TYPE_FLOAT, false}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, true}, {TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, true}},
                    "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT");
        const Decoded j = rd_.read(ja, el + " " + jn), w = rd_.read(wa, el + " " + wn);
        if (j.count != vc) rep_.fail(el + " " + jn, std::to_string(j.count) + " elements but POSITION has " + std::to_string(vc), "MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT");
        if (w.count != vc) rep_.fail(el + " " + wn, std::to_string(w.count) + " elements but POSITION has " + std::to_string(vc), "MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT");
        for (std::size_t v = 0; v < vc; ++v)
          for (int c = 0; c < 4; ++c) {
            const double jid = j.at(v, c), wt = w.at(v, c);
            if (jid >= double(sk.joint_count))
              rep_.fail(el + " " + jn + " (accessor " + std::to_string(ja) + ") vertex " + std::to_string(v) + " slot " + std::to_string(c),
                        "joint index " + std::to_string(std::size_t(jid)) + " out of range, skin " + std::to_string(sk.source) + " has " +
                            std::to_string(sk.joint_count) + " joints",
                        "ACCESSOR_JOINTS_INDEX_OOB");
            if (wt < 0)
              rep_.fail(el + " " + wn + " (accessor " + std::to_string(wa) + ") vertex " + std::to_string(v) + " slot " + std::to_string(c),
                        "negative weight " + std::to_string(wt), "ACCESSOR_WEIGHTS_NEGATIVE");
            if (wt > 0) per[v].push_back({std::uint32_t(jid), wt});
          }
        ++sets;
      }
      if (sets == 0) rep_.fail(el, "belongs to a skinned node but has no JOINTS_0 / WEIGHTS_0", "NODE_SKIN_WITH_NON_SKINNED_MESH");
    } else {
      for (auto& v : per) v.push_back({0, 1.0});
    }
    Where dup, many, sum;
    for (std::size_t v = 0; v < vc; ++v) {
      auto& in = per[v];
      std::sort(in.begin(), in.end(), [](const Influence& a, const Influence& b) { return a.joint < b.joint; });
      std::vector<Influence> merged;
      for (const auto& x : in) {
        if (!merged.empty() && merged.back().joint == x.joint) {
          merged.back().weight += x.weight;
          if (dup.count == 0 || dup.first.find(std::to_string(v)) == std::string::npos) dup.add(v);
        } else {
          merged.push_back(x);
        }
      }
      std::stable_sort(merged.begin(), merged.end(), [](const Influence& a, const Influence& b) { return a.weight > b.weight; });
      if (merged.empty())
        rep_.fail(el + " vertex " + std::to_string(v), "has no non-zero weight", "ACCESSOR_WEIGHTS_NON_NORMALIZED");
      double total = 0;
      for (const auto& x : merged) total += x.weight;
      if (merged.size() > std::size_t(kMaxInfluences)) {
        many.add(v);
        merged.resize(kMaxInfluences);
      }
      double kept = 0;
      for (const auto& x : merged) kept += x.weight;
      if (std::abs(total - 1.0) > opt_.weight_sum_tolerance) sum.add(v);
      std::array<std::uint16_t, kMaxInfluences> ids{};
      std::array<float, kMaxInfluences> ws{};
      for (std::size_t k = 0; k < merged.size(); ++k) {
        ids[k] = std::uint16_t(sk.palette_offset + int(merged[k].joint));
        ws[k] = float(merged[k].weight / kept);
      }
      rm.joints.push_back(ids);
      rm.weights.push_back(ws);
      rm.influence_count.push_back(std::uint8_t(merged.size()));
      part.max_influences = std::max(part.max_influences, int(merged.size()));
    }
    if (dup.count) rep_.warn(el, "the same joint appears twice on " + dup.text() + "; weights merged [ACCESSOR_JOINTS_INDEX_DUPLICATE]");
    if (many.count) rep_.warn(el, "more than 8 influences on " + many.text() + "; the 8 heaviest kept and renormalised");
    if (sum.count)
      rep_.warn(el, "weights do not sum to 1 within " + std::to_string(opt_.weight_sum_tolerance) + " on " + sum.text() +
                        "; renormalised [ACCESSOR_WEIGHTS_NON_NORMALIZED]");
  }

  void animations() {
    for (std::size_t ai = 0; ai < m_.animations.size(); ++ai) {
      const tg::Animation& a = m_.animations[ai];
      asset::Clip clip;
      clip.name = a.name.empty() ? "animation " + std::to_string(ai) : a.name;
      clip.start = std::numeric_limits<double>::infinity();
      clip.end = 0;
      std::size_t non_unit = 0;
      std::set<std::pair<int, int>> targets;
      for (std::size_t ci = 0; ci < a.channels.size(); ++ci) {
        const tg::AnimationChannel& ch = a.channels[ci];
        const std::string el = "animation " + std::to_string(ai) + " channel " + std::to_string(ci);
        if (ch.target_node < 0) {
          rep_.warn(el, "has no target node; ignored");
          continue;
        }
        if (std::size_t(ch.target_node) >= m_.nodes.size()) rep_.fail(el, "target node " + std::to_string(ch.target_node) + " does not exist");
        asset::Channel out;
        if (ch.target_path == "translation") out.path = asset::Path::kTranslation;
        else if (ch.target_path == "rotation") out.path = asset::Path::kRotation;
        else if (ch.target_path == "scale") out.path = asset::Path::kScale;
        else if (ch.target_path == "weights") {
          rep_.warn(el, "animates morph target weights, which are not supported; ignored");
          continue;
        } else rep_.fail(el, "unknown target path '" + ch.target_path + "'");
        if (!m_.nodes[std::size_t(ch.target_node)].matrix.empty())
          rep_.fail(el, "animates node " + std::to_string(ch.target_node) + ", which has a matrix", "ANIMATION_CHANNEL_TARGET_NODE_MATRIX");
        if (!targets.insert({ch.target_node, int(out.path)}).second)
          rep_.fail(el, "targets node " + std::to_string(ch.target_node) + " " + ch.target_path + " a second time", "ANIMATION_DUPLICATE_TARGETS");
        if (node_map_[std::size_t(ch.target_node)] < 0) {
          rep_.warn(el, "targets node " + std::to_string(ch.target_node) + ", which is not in the scene; ignored");
          continue;
        }
        out.node = node_map_[std::size_t(ch.target_node)];
        if (ch.sampler < 0 || std::size_t(ch.sampler) >= a.samplers.size()) rep_.fail(el, "sampler " + std::to_string(ch.sampler) + " does not exist");
        const tg::AnimationSampler& s = a.samplers[std::size_t(ch.sampler)];
        const std::string sel = "animation " + std::to_string(ai) + " sampler " + std::to_string(ch.sampler);
        if (s.interpolation == "STEP") out.interpolation = asset::Interpolation::kStep;
        else if (s.interpolation == "CUBICSPLINE") out.interpolation = asset::Interpolation::kCubicSpline;
        else if (s.interpolation == "LINEAR" || s.interpolation.empty()) out.interpolation = asset::Interpolation::kLinear;
        else rep_.fail(sel, "unknown interpolation '" + s.interpolation + "'");
        const Decoded in = rd_.read(s.input, sel + " input");
        if (in.components != 1 || in.component_type != TINYGLTF_COMPONENT_TYPE_FLOAT)
          rep_.fail(sel + " input", "must be float SCALAR", "ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT");
        if (in.count == 0) rep_.fail(sel + " input", "has no keys");
        if (out.interpolation == asset::Interpolation::kCubicSpline && in.count < 2)
          rep_.fail(sel + " input", "CUBICSPLINE needs at least 2 keys", "ANIMATION_SAMPLER_INPUT_ACCESSOR_TOO_FEW_ELEMENTS");
        for (std::size_t k = 0; k < in.count; ++k) {
          if (in.v[k] < 0) rep_.fail(sel + " input (accessor " + std::to_string(s.input) + ")", "time " + std::to_string(in.v[k]) + " at key " + std::to_string(k) + " is negative", "ACCESSOR_ANIMATION_INPUT_NEGATIVE");
          if (k > 0 && !(in.v[k] > in.v[k - 1]))
            rep_.fail(sel + " input (accessor " + std::to_string(s.input) + ")",
                      "times not strictly increasing at key " + std::to_string(k) + " (" + std::to_string(in.v[k - 1]) + " then " + std::to_string(in.v[k]) + ")",
                      "ACCESSOR_ANIMATION_INPUT_NON_INCREASING");
          out.times.push_back(float(in.v[k]));
        }
        const Decoded ov = rd_.read(s.output, sel + " output");
        const int comps = out.components();
        if (ov.components != comps)
          rep_.fail(sel + " output (accessor " + std::to_string(s.output) + ")",
                    "has " + std::to_string(ov.components) + " components, " + ch.target_path + " needs " + std::to_string(comps),
                    "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT");
        if (out.path != asset::Path::kRotation && ov.component_type != TINYGLTF_COMPONENT_TYPE_FLOAT)
          rep_.fail(sel + " output", ch.target_path + " keys must be float", "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT");
        const std::size_t want = in.count * (out.interpolation == asset::Interpolation::kCubicSpline ? 3 : 1);
        if (ov.count != want)
          rep_.fail(sel + " output (accessor " + std::to_string(s.output) + ")",
                    std::to_string(ov.count) + " values for " + std::to_string(in.count) + " keys (" + s.interpolation + " needs " + std::to_string(want) + ")",
                    "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT");
        out.values.assign(ov.v.begin(), ov.v.end());
        if (out.path == asset::Path::kRotation) {
          const bool cubic = out.interpolation == asset::Interpolation::kCubicSpline;
          for (std::size_t k = 0; k < ov.count; ++k) {
            if (cubic && k % 3 != 1) continue;  // tangents are not unit quaternions
            float* q = out.values.data() + k * 4;
            const double len = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] + double(q[3]) * q[3]);
            if (!(len > 0)) rep_.fail(sel + " output", "rotation key " + std::to_string(k) + " is the zero quaternion", "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION");
            if (std::abs(len - 1.0) > opt_.unit_quat_tolerance) ++non_unit;
            for (int c = 0; c < 4; ++c) q[c] = float(q[c] / len);
          }
        }
        clip.start = std::min(clip.start, double(out.times.front()));
        clip.end = std::max(clip.end, double(out.times.back()));
        clip.channels.push_back(std::move(out));
      }
      if (non_unit)
        rep_.warn("animation " + std::to_string(ai), std::to_string(non_unit) + " rotation keys not of unit length; normalised [ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION]");
      if (clip.channels.empty()) {
        rep_.warn("animation " + std::to_string(ai), "has no channel that moves the scene; skipped");
        continue;
      }
      asset::prepare_segments(clip);
      out_.clips.push_back(std::move(clip));
    }
  }

  const tg::Model& m_;
  const LoadOptions& opt_;
  Character& out_;
  Reporter rep_;
  Reader rd_;
  int scene_{0};
  std::vector<int> node_map_;  // file node -> Character node, -1 when not in the scene
  std::vector<int> skin_map_;  // file skin -> Character skin
  std::map<int, int> rigid_;   // Character node -> rigid skin
};

}  // namespace

namespace {

// Throws when the JSON text nests arrays and objects deeper than kMaxJsonDepth (tinygltf's conversion
// of `extras` recurses once per level: a 40 KB file can overflow the stack).
void check_json_depth(const std::string& path, const char* p, std::size_t n) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < n; ++i) {
    const char ch = p[i];
    if (in_string) {
      if (ch == '\\') ++i;
      else if (ch == '"') in_string = false;
    } else if (ch == '"') {
      in_string = true;
    } else if (ch == '[' || ch == '{') {
      if (++depth > kMaxJsonDepth)
        throw LoadError(path + ": the JSON nests arrays and objects more than " + std::to_string(kMaxJsonDepth) + " deep (at byte " + std::to_string(i) +
                        "); the limit is " + std::to_string(kMaxJsonDepth));
    } else if (ch == ']' || ch == '}') {
      --depth;
    }
  }
}

// The JSON text of a .gltf file, or of a .glb's first chunk ("" when the header is malformed: tinygltf
// says why). A chunk length past the end of the file is an error here, before anything is allocated
// for it (a 437-byte file may claim a 3 GB chunk).
std::string json_text(const std::string& path, std::ifstream& f, bool glb, std::uintmax_t file_size) {
  f.seekg(0);
  if (!glb) return std::string(std::istreambuf_iterator<char>(f), {});
  unsigned char h[20] = {};
  f.read(reinterpret_cast<char*>(h), 20);
  if (f.gcount() != 20 || std::memcmp(h + 16, "JSON", 4) != 0) return "";
  const std::uint32_t len = std::uint32_t(h[12]) | std::uint32_t(h[13]) << 8 | std::uint32_t(h[14]) << 16 | std::uint32_t(h[15]) << 24;
  if (std::uintmax_t(len) > file_size - 20)
    throw LoadError(path + ": not a valid glTF 2.0 file (.glb): its JSON chunk claims " + std::to_string(len) + " bytes, but the file has " +
                    std::to_string(file_size - 20) + " after the chunk header");
  std::string text(len, '\0');
  f.read(text.data(), std::streamsize(len));
  text.resize(std::size_t(f.gcount()));
  return text;
}

}  // namespace

std::string read_gltf_document(const std::string& path, tinygltf::Model& model, bool keep_images, const FileAccess& access, std::vector<Reference>* refs) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (st.type() == std::filesystem::file_type::directory) throw LoadError(path + ": is a directory, not a glTF file");
  if (std::filesystem::exists(st) && st.type() != std::filesystem::file_type::regular)
    throw LoadError(path + ": is not a regular file (a FIFO, socket or device): a glTF file is read whole");
  if (!std::filesystem::is_regular_file(st)) throw LoadError(path + ": no such file");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw LoadError(path + ": cannot be read");
  char magic[4] = {};
  probe.read(magic, 4);
  const bool glb = probe.gcount() == 4 && std::memcmp(magic, "glTF", 4) == 0;
  probe.clear();
  const std::uintmax_t file_size = std::filesystem::file_size(path, ec);  // uintmax_t(-1) on error: no bound
  if (!ec && file_size > kMaxModelFileBytes)
    throw LoadError(path + ": " + std::to_string(file_size) + " bytes, more than a glTF file may have (" + std::to_string(kMaxModelFileBytes) + ")");
  const std::string text = json_text(path, probe, glb, file_size);
  check_json_depth(path, text.data(), text.size());
  probe.close();
  // Every file the document names is checked against the access policy before tinygltf reads any,
  // and tinygltf reads only those (asset/file_access.h).
  ReadList reads{path, {}};
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  if (!doc.is_discarded()) reads.refs = check_references(path, doc, access);
  tg::TinyGLTF loader;
  serve_reads_from(loader, reads);
  loader.SetImageLoader(keep_images ? keep_encoded : no_image_loader, nullptr);
  std::string err, warn;
  const bool ok = glb ? loader.LoadBinaryFromFile(&model, &err, &warn, path) : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    throw LoadError(path + ": not a valid glTF 2.0 file" + (glb ? " (.glb)" : "") + ": " + (err.empty() ? "unknown parse error" : err));
  }
  if (refs) *refs = std::move(reads.refs);
  return warn;
}

Character load_gltf(const std::string& path, const LoadOptions& options) {
  tg::Model model;
  std::vector<Reference> refs;
  read_gltf_document(path, model, false, options.access, &refs);
  Character c;
  c.source = path;
  for (const auto& r : refs) c.references.push_back({r.uri, r.path});
  Importer(model, path, options, c).run();
  return c;
}

Character load_model(const std::string& spec, const LoadOptions& options) {
  std::uint32_t v = 0, j = 0, k = 0;
  if (parse_synthetic(spec, &v, &j, &k)) return make_synthetic(v, j, k);
  return load_gltf(spec, options);
}

}  // namespace cs::asset
