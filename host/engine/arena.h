// One launch's buffers on a device (the Service's unit of allocation): the output of its batches, two
// sets with keep_previous, and the frame buffer, two sets, that holds each frame's chunk table, the
// lanes' output rows and the palettes, so that a frame maps (or sends) one buffer and launches once
// per kernel variant for all its batches, whatever their characters.
//
// Frame buffer layout, in 4-byte words: chunk table (chunk_capacity entries of kernels/abi.h's
// cs_chunk), then each batch's rows and palettes at the offsets the plan gave it (arena_place).
#pragma once

#include "cl/runtime.h"
#include "kernels/abi.h"

#include <cstdint>
#include <vector>

namespace cs::engine {

constexpr std::uint32_t kChunkWords = sizeof(cs_chunk) / sizeof(float);

struct Arena {
  int dev{0};                       // the Service's device index
  bool caller_memory{false};        // out[0] wraps the caller's memory (set_output_memory)
  bool mapped_frame{false};         // the device shares host memory: the frame buffer is mapped and written in place
  std::uint64_t out_bytes{0};       // of each output set
  std::uint64_t frame_words{0};     // of each frame buffer
  std::uint32_t chunk_capacity{0};  // chunk table entries (the arena's batches)
  ::cl::Buffer out[2], frame[2];
  std::vector<float> staging[2];    // devices that do not share host memory: written here, then sent
  ::cl::Event sent[2];              // the send from staging[s]
  ::cl::Event mapping[2];           // frame[s]'s map, enqueued ahead (before the kernels that precede it in the frame)
  float* frame_host[2]{nullptr, nullptr};
  float* out_host[2]{nullptr, nullptr};  // out[s] mapped for reading

  // The host memory that set s of the frame buffer is written through this frame.
  float* begin_write(cl::Runtime& rt, int s);
  // Hands set s to the device (unmap or non-blocking send); on shared memory, maps set 1 - s ahead
  // for the next frame (its last readers precede this point in the in-order queue).
  void end_write(cl::Runtime& rt, int s);
  // Output set s for reading (mapped once per frame; blocking).
  const float* read(cl::Runtime& rt, int s);
  // Unmaps output set s (before a frame writes it).
  void release_output(cl::Runtime& rt, int s);
  // Unmaps everything (before a replan or the end).
  void unmap_all(cl::Runtime& rt);
};

// Where a batch's pieces lie in its arena (words from the frame buffer's start; bytes of output).
struct ArenaPlace {
  std::uint32_t rows{0};
  std::uint64_t palette{0};
  std::uint64_t out_bytes{0};
};

}  // namespace cs::engine
