// A rigged, animated character: immutable once loaded (rest mesh, skeleton, clips), shared by every
// instance of a crowd. Per-frame state (poses, palettes, outputs) lives elsewhere.
#pragma once

#include "asset/clip.h"

#include <array>
#include <span>
#include <cstdint>
#include <string>
#include <vector>

namespace cs::asset {

inline constexpr int kMaxInfluences = 8;
inline constexpr int kFastPathInfluences = 4;

// The node hierarchy of the scene, parents before children.
struct Node {
  std::string name;
  int parent{-1};     // index into Character::nodes, -1 for a root
  int source{-1};     // the node's index in the source file (-1 when generated)
  asset::Trs rest;     // local transform without animation
};

// One palette entry: what the kernels get per joint. Several skins are concatenated: skin s, joint k
// is palette entry skins[s].palette_offset + k. Meshes attached rigidly to a node (no skin) get an
// entry with an identity inverse bind matrix.
struct Joint {
  int node{0};                  // index into Character::nodes
  glm::dmat4 inverse_bind{1.0};
  int parent{-1};               // nearest ancestor that is a palette entry of the same skin, -1 if none
};

struct Skin {
  std::string name;
  int source{-1};               // skin index in the file, -1 for a rigid attachment
  int palette_offset{0};
  int joint_count{0};
};

// A mesh primitive instanced by one node; its vertices are [vertex_offset, vertex_offset + vertex_count).
struct Part {
  int node{-1}, mesh{-1}, primitive{-1};  // source indices (node: in the file)
  int skin{0};                            // index into Character::skins
  std::uint32_t vertex_offset{0}, vertex_count{0};
  std::uint32_t index_offset{0}, index_count{0};  // triangles in Character::indices (absolute vertex ids)
  int max_influences{0};                  // over the part's vertices
  int material{-1};                       // the primitive's material in the source file, -1 none
  bool fits_fast_path() const { return max_influences <= kFastPathInfluences; }
};

// Rest data, one entry per vertex over all parts. Influences are sorted by weight (heaviest first),
// zero weights dropped, joint ids are palette indices, weights sum to 1.
struct RestMesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;
  std::vector<glm::vec4> tangents;  // empty when no part has tangents; w (handedness) kept
  std::vector<glm::vec2> uvs;       // TEXCOORD_0; empty when no part has one (parts without get 0,0)
  std::vector<std::uint8_t> influence_count;
  std::vector<std::array<std::uint16_t, kMaxInfluences>> joints;
  std::vector<std::array<float, kMaxInfluences>> weights;
  std::size_t vertex_count() const { return positions.size(); }
};

// A file a model was read from besides its own: a buffer's or an image's.
struct FileRef {
  std::string uri;   // as the model names it
  std::string path;  // where it resolved (absolute, symlinks followed)
};

struct Character {
  std::string source;  // file it came from ("" when generated)
  std::vector<FileRef> references;  // the other files it read, in the document's order (buffers, then images)
  std::vector<Node> nodes;
  std::vector<Skin> skins;
  std::vector<Joint> joints;  // the palette
  std::vector<Part> parts;
  RestMesh mesh;
  std::vector<std::uint32_t> indices;  // triangles, absolute vertex ids
  std::vector<asset::Clip> clips;
  std::vector<std::string> warnings;   // what the loader repaired or does not support
  int max_influences() const;
  bool has_tangents() const { return !mesh.tangents.empty(); }
};

// Palette entry j's name for messages: its node's name, or "#j" where the node has none.
inline std::string joint_name(const Character& c, std::size_t j) {
  const std::string& n = c.nodes[std::size_t(c.joints[j].node)].name;
  return n.empty() ? "#" + std::to_string(j) : n;
}

// The rest pose's local transforms (a copy of every node's `rest`).
std::vector<Trs> rest_locals(const Character& c);
// The clip a --clip value names: its name or index; "" is clip 0, or -1 (the rest pose) for a model
// without animation. Throws std::invalid_argument listing the clips.
int find_clip(const Character& c, const std::string& clip);
// Model-space transforms of every node from its local transforms (`locals`: one per node).
void local_to_model(const Character& c, std::span<const Trs> locals, std::span<glm::dmat4> model);

}  // namespace cs::asset
