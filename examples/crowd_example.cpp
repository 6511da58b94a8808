// A minimal engine loop with the crowdskin engine API: 500 walkers skinned with DLB every frame.
// Build: part of the CMake project (target crowd_example). Run: build/crowd_example [MODEL]
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "engine/crowdskin.h"

#include <glm/gtc/matrix_transform.hpp>

#include <cstdio>

int main(int argc, char** argv) {
  crowdskin::ServiceOptions options;  // default device: the first CPU device (PoCL)
  crowdskin::Service svc(options);
  const int walker = svc.add_character(cs::asset::load_gltf(argc > 1 ? argv[1] : cs::asset::default_model_path()));
  for (int i = 0; i < 500; ++i) {
    crowdskin::InstanceDesc d;
    d.character = walker;
    d.clip = 0;                  // "walk"
    d.time_offset = 0.037 * i;   // out of step
    d.speed = 0.9 + 0.0004 * i;
    d.root = glm::translate(glm::dmat4(1.0), glm::dvec3(i % 25, 0.0, i / 25));
    svc.add_instance(d);
  }
  for (int frame = 0; frame < 10; ++frame) {
    svc.advance(1.0 / 60.0);
    svc.skin(crowdskin::Method::kDlb);    // asynchronous
    const auto stats = svc.finish();      // or hand svc.outputs() (cl_mem + cl_event) to a renderer
    const crowdskin::Bounds b = svc.bounds(42);
    const float* v = svc.vertices(42);    // mapped, not copied
    std::printf("frame %d: %.2f ms (kernels %.2f ms, poses %.2f ms); instance 42 vertex 0 at (%.3f %.3f %.3f), bounds y %.3f..%.3f\n",
                frame, stats.wall_ms, stats.kernel_ms, stats.pose_ms, v[0], v[1], v[2], b.min.y, b.max.y);
  }
  return 0;
}
