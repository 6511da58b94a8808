// The frame's palettes (the engine's second job, after the poses' descriptions): for every batch of
// the frame, each lane's pose sampled, composed and split into the method's palette on the batch's
// scale path, written into its place in the frame buffer, on the pose threads, all batches in one
// parallel pass. A batch whose instances need a more general path than the one tried first (its
// last frame's) is written again with that path.
#pragma once

#include "anim/crowd.h"
#include "anim/two_phase_palette.h"
#include "asset/character.h"
#include "engine/thread_pool.h"
#include "skin/contract.h"
#include "skin/palette.h"
#include "skin/variants.h"

#include <cstdint>
#include <string>
#include <vector>

namespace cs::engine {

// A character's poses' limits: per palette joint, the farthest distance from the origin of a vertex
// it moves (-1: none) and that vertex, for the reach check (skin::kMaxReach).
struct ReachLimits {
  std::vector<double> radius;
  std::vector<std::uint32_t> far_vertex;
};

// One batch's palettes this frame.
struct PaletteBatch {
  const asset::Character* character{nullptr};   // the skeleton and clips
  const anim::TwoPhaseBind* bind{nullptr};      // its two-phase bind (computed once)
  const ReachLimits* reach{nullptr};            // its limits
  skin::Method method{skin::Method::kDlb};
  std::vector<const anim::InstanceSpec*> specs;  // the lanes' instances, in lane order
  std::vector<double> when;                      // the service time each lane is posed at
  std::vector<int> ids;                          // each lane's instance id (messages)
  skin::ScalePath path{skin::ScalePath::kRigid}; // in: the path tried first; out: the path written (its kernel's)
  skin::ScalePath needed{skin::ScalePath::kRigid};  // out: the most general path a lane needs (next frame's try)
  float* palette{nullptr};                       // where the palettes go (the plan's palette_bytes)
  std::uint32_t stride{0};                       // palette lanes (>= lanes, a multiple of CS_LANES)
  bool small{false};                             // out: written in the small-batch layout
  skin::InstancePalette decided;                 // out: the palette that set the path (its report)
  std::uint32_t lanes() const { return std::uint32_t(specs.size()); }
};

struct PaletteJob {
  std::vector<PaletteBatch>* batches{nullptr};  // written in place
  ThreadPool* pool{nullptr};                    // the pose threads
  skin::Layout layout{skin::Layout::kInstanceMajor};
  bool tangents{false};
  // Throws std::invalid_argument naming the batch and what is missing or inconsistent.
  void validate() const;
  // Writes every batch's palettes. Throws std::range_error naming the instance, time, joint and
  // vertex when a pose would carry a vertex past skin::kMaxReach (the frame is refused).
  void run();
};

}  // namespace cs::engine
