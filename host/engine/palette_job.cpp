#include "engine/palette_job.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdio>
#include <memory>
#include <mutex>
#include <span>
#include <stdexcept>

namespace cs::engine {

using skin::InstancePalette;
using skin::ScalePath;

void PaletteJob::validate() const {
  if (!batches || !pool) throw std::invalid_argument("PaletteJob: no batches or no pose threads");
  for (std::size_t k = 0; k < batches->size(); ++k) {
    const PaletteBatch& b = (*batches)[k];
    const std::string at = "PaletteJob: batch " + std::to_string(k) + ": ";
    if (!b.character || !b.reach || !b.palette) throw std::invalid_argument(at + "no character, reach limits or palette memory");
    if (b.specs.empty() || b.when.size() != b.specs.size() || b.ids.size() != b.specs.size())
      throw std::invalid_argument(at + "needs one time and one id per lane, and at least one lane");
    if (b.stride < b.lanes() || b.stride % CS_LANES != 0)
      throw std::invalid_argument(at + "palette stride " + std::to_string(b.stride) + " for " + std::to_string(b.lanes()) + " lanes");
    if (b.reach->radius.size() != b.character->joints.size()) throw std::invalid_argument(at + "reach limits of another joint count");
  }
}

namespace {
// The first joint whose pose in `p` would carry a vertex past skin::kMaxReach (or scale past
// kMaxScale, or is not finite), -1 if none: a check of O(joints) per instance, beside the pose.
int beyond_reach(const ReachLimits& r, const InstancePalette& p) {
  for (std::size_t j = 0; j < r.radius.size(); ++j)
    if (r.radius[j] >= 0 && !skin::within_reach(p, j, r.radius[j])) return int(j);
  return -1;
}
std::string reach_message(const PaletteBatch& b, const InstancePalette& p, int j, std::size_t lane) {
  const auto r = skin::joint_reach(p, std::size_t(j), b.reach->radius[std::size_t(j)]);
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "skin: instance %d at time %.6g s: joint '%s' (palette joint %d) would carry vertex %u %.3g from the origin (scale %.3g), "
                "beyond %.0e (or a scale beyond %.0e), where the kernels' float arithmetic overflows into Inf or NaN; the frame is refused: "
                "the model's, the clip's or the instance's transforms are out of float's range",
                b.ids[lane], b.when[lane], asset::joint_name(*b.character, std::size_t(j)).c_str(), j, b.reach->far_vertex[std::size_t(j)],
                r.distance, r.scale, skin::kMaxReach, skin::kMaxScale);
  return buf;
}

// What a round learns of a batch: the most general path its palettes need, the palette that set it
// (and the first singular joint), guarded for the pose threads.
struct Seen {
  std::atomic<int> path{int(ScalePath::kRigid)};
  std::atomic<bool> singular{false};
  std::mutex lock;
  InstancePalette decided;
  void see(ScalePath q, const InstancePalette& p) {
    const bool first_singular = p.singular_joint >= 0 && !singular.load();
    if (int(q) <= path.load() && !first_singular) return;
    std::lock_guard<std::mutex> g(lock);
    if (int(q) > path.load()) {
      const int keep = decided.singular_joint;
      decided = p;
      decided.path = q;
      if (decided.singular_joint < 0) decided.singular_joint = keep;
      path = int(q);
    }
    if (p.singular_joint >= 0 && decided.singular_joint < 0) decided.singular_joint = p.singular_joint;
    if (decided.singular_joint >= 0) singular = true;
  }
};

// One tile of CS_LANES lanes of a batch (lanes [lane, lane + CS_LANES) or fewer).
struct Tile {
  std::size_t batch;
  std::uint32_t lane;
};
}  // namespace

void PaletteJob::run() {
  validate();
  auto& bs = *batches;
  std::vector<std::size_t> todo(bs.size());
  for (std::size_t k = 0; k < bs.size(); ++k) {
    todo[k] = k;
    bs[k].path = skin::kernel_path(bs[k].method, bs[k].path);
  }
  while (!todo.empty()) {
    std::vector<Tile> tiles;
    for (std::size_t k : todo) {
      PaletteBatch& b = bs[k];
      b.small = skin::takes_small_kernel(b.method, b.path, layout, tangents, b.lanes());
      for (std::uint32_t l = 0; l < b.lanes(); l += CS_LANES) tiles.push_back({k, l});
    }
    std::unique_ptr<Seen[]> seen(new Seen[bs.size()]);
    std::atomic<bool> too_far{false};
    std::mutex message_lock;
    std::string message;
    pool->parallel_for(tiles.size(), [&](std::size_t lo, std::size_t hi) {
      std::array<InstancePalette, CS_LANES> p;  // reused by the range's tiles
      for (std::size_t t = lo; t < hi; ++t) {
        const PaletteBatch& b = bs[tiles[t].batch];
        const std::uint32_t first = tiles[t].lane, end = std::min(b.lanes(), first + CS_LANES);
        ScalePath tile = ScalePath::kRigid;
        for (std::uint32_t m = first; m < end; ++m) {
          InstancePalette& q = p[m - first];
          anim::instance_palette(*b.character, *b.specs[m], b.when[m], b.method, b.bind, q);
          if (const int j = beyond_reach(*b.reach, q); j >= 0 && !too_far.exchange(true)) {
            std::lock_guard<std::mutex> g(message_lock);
            message = reach_message(b, q, j, m);
          }
          const ScalePath path = skin::kernel_path(b.method, q.path);
          tile = std::max(tile, path);
          seen[tiles[t].batch].see(path, q);
        }
        if (tile <= b.path)
          (b.small ? skin::write_small : skin::write_lanes)(b.method, b.path, std::span(p.data(), end - first), first, b.palette);
      }
    });
    if (too_far) throw std::range_error(message);
    std::vector<std::size_t> again;
    for (std::size_t k : todo) {
      PaletteBatch& b = bs[k];
      b.needed = ScalePath(seen[k].path.load());
      b.decided = std::move(seen[k].decided);
      if (b.needed > b.path) {  // written again on the path its lanes need
        b.path = b.needed;
        again.push_back(k);
      }
    }
    todo = std::move(again);
  }
  for (auto& b : bs)
    if (!b.small) skin::pad_lanes(b.method, b.path, std::uint32_t(b.character->joints.size()), b.lanes(), b.stride, b.palette);
}

}  // namespace cs::engine
