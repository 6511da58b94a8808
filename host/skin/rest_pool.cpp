#include "skin/rest_pool.h"

#include "kernels/abi.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace cs::skin {

int RestPool::add(const RestData& rest) {
  if (rest.vertex_count == 0) throw std::invalid_argument("Skinner: the character has no vertices");
  if (rest.slots != 4 && rest.slots != 8) throw std::invalid_argument("influence slots are 4 or 8, not " + std::to_string(rest.slots));
  meshes_.push_back({rest, 0});
  stale_ = true;
  return int(meshes_.size()) - 1;
}

std::size_t RestPool::device_bytes(int mesh) const {
  const RestData& r = rest(mesh);
  const std::size_t per_vertex = CS_GEOM_FLOATS * sizeof(float) + r.slots * (sizeof(std::uint16_t) + 2 * sizeof(float)) +
                                 (r.has_tangents ? 4 * sizeof(float) : 0);
  return std::size_t(padded_vertices(r.vertex_count)) * per_vertex;
}

namespace {
// Appends `per` values per vertex of `v` (n vertices), padded with copies of the last vertex; an empty
// `v` appends zeros (a mesh without tangents in a pool with some).
template <class T> void append_padded(std::vector<T>& to, const std::vector<T>& v, std::uint32_t n, std::size_t per) {
  if (v.empty()) {
    to.insert(to.end(), std::size_t(padded_vertices(n)) * per, T{});
    return;
  }
  to.insert(to.end(), v.begin(), v.end());
  for (std::uint32_t k = n; k < padded_vertices(n); ++k) to.insert(to.end(), v.end() - std::ptrdiff_t(per), v.end());
}
}  // namespace

void RestPool::build() {
  streams_.clear();
  for (std::uint32_t slots : {4u, 8u}) {
    std::vector<float> geom, tangents, weights, relative;
    std::vector<std::uint16_t> joints;
    std::uint32_t base = 0;
    bool any_tangents = false;
    for (auto& m : meshes_) any_tangents |= m.rest.slots == slots && m.rest.has_tangents;
    for (auto& m : meshes_) {
      if (m.rest.slots != slots) continue;
      const std::uint32_t n = m.rest.vertex_count;
      m.base = base;
      append_padded(geom, m.rest.geom, n, CS_GEOM_FLOATS);
      append_padded(joints, m.rest.joints, n, slots);
      append_padded(weights, m.rest.weights, n, slots);
      append_padded(relative, m.rest.relative_weights, n, slots);
      if (any_tangents) append_padded(tangents, m.rest.tangents, n, 4);
      base += padded_vertices(n);
    }
    if (base == 0) continue;
    auto upload = [&](const auto& v) {
      using T = typename std::decay_t<decltype(v)>::value_type;
      const std::size_t bytes = std::max<std::size_t>(16, v.size() * sizeof(T));
      if (v.empty()) return ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY, bytes);
      return ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, const_cast<T*>(v.data()));
    };
    try {
      streams_[slots] = {upload(geom), upload(tangents), upload(joints), upload(weights), upload(relative)};
    } catch (const ::cl::Error& e) {
      rt_.fail(e, "uploading the rest data");
    }
  }
  stale_ = false;
}

const RestPool::Streams& RestPool::streams(std::uint32_t slots) {
  if (stale_) build();
  const auto it = streams_.find(slots);
  if (it == streams_.end()) throw std::logic_error("no mesh of " + std::to_string(slots) + " influence slots in the rest pool");
  return it->second;
}

std::uint32_t RestPool::base(int mesh) {
  if (stale_) build();
  return meshes_.at(std::size_t(mesh)).base;
}

}  // namespace cs::skin
