#include "engine/arena.h"

namespace cs::engine {

float* Arena::begin_write(cl::Runtime& rt, int s) {
  if (!mapped_frame) {
    if (sent[s]()) sent[s].wait();  // the send from this staging area two frames ago
    return staging[s].data();
  }
  if (!frame_host[s])
    frame_host[s] = static_cast<float*>(rt.queue().enqueueMapBuffer(frame[s], CL_FALSE, CL_MAP_WRITE_INVALIDATE_REGION, 0,
                                                                     frame_words * sizeof(float), nullptr, &mapping[s]));
  if (mapping[s]()) {
    rt.queue().flush();
    mapping[s].wait();
    mapping[s] = ::cl::Event();
  }
  return frame_host[s];
}

void Arena::end_write(cl::Runtime& rt, int s) {
  if (!mapped_frame) {
    rt.queue().enqueueWriteBuffer(frame[s], CL_FALSE, 0, frame_words * sizeof(float), staging[s].data(), nullptr, &sent[s]);
    return;
  }
  rt.queue().enqueueUnmapMemObject(frame[s], frame_host[s]);
  frame_host[s] = nullptr;
  const int n = 1 - s;
  if (!frame_host[n])
    frame_host[n] = static_cast<float*>(rt.queue().enqueueMapBuffer(frame[n], CL_FALSE, CL_MAP_WRITE_INVALIDATE_REGION, 0,
                                                                     frame_words * sizeof(float), nullptr, &mapping[n]));
}

const float* Arena::read(cl::Runtime& rt, int s) {
  if (!out_host[s]) out_host[s] = static_cast<float*>(rt.queue().enqueueMapBuffer(out[s], CL_TRUE, CL_MAP_READ, 0, out_bytes));
  return out_host[s];
}

void Arena::release_output(cl::Runtime& rt, int s) {
  if (!out_host[s]) return;
  rt.queue().enqueueUnmapMemObject(out[s], out_host[s]);
  out_host[s] = nullptr;
}

void Arena::unmap_all(cl::Runtime& rt) {
  for (int s = 0; s < 2; ++s) {
    release_output(rt, s);
    if (frame_host[s]) {
      if (mapping[s]()) mapping[s].wait();
      mapping[s] = ::cl::Event();
      rt.queue().enqueueUnmapMemObject(frame[s], frame_host[s]);
      frame_host[s] = nullptr;
    }
  }
}

}  // namespace cs::engine
