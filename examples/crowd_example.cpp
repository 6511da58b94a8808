// A minimal engine loop with the public crowdskin interface: 500 walkers skinned with DLB every
// frame. Build: part of the CMake project (target crowd_example, linked to crowdskin::crowdskin
// only). Run: build/crowd_example [MODEL]
#include <crowdskin/crowdskin.h>

#include <cstdio>

int main(int argc, char** argv) {
  crowdskin::ServiceOptions options;  // default device: the first CPU device (PoCL)
  crowdskin::Service svc(options);
  const int walker = svc.add_character(argc > 1 ? argv[1] : crowdskin::default_model());
  for (int i = 0; i < 500; ++i) {
    crowdskin::InstanceDesc d;
    d.character = walker;
    d.clip = 0;                  // "walk"
    d.time_offset = 0.037 * i;   // out of step
    d.speed = 0.9 + 0.0004 * i;
    d.root = crowdskin::Mat4::translation(i % 25, 0.0, i / 25);
    svc.add_instance(d);
  }
  for (int frame = 0; frame < 10; ++frame) {
    svc.advance(1.0 / 60.0);
    svc.skin();                           // asynchronous; each character with its method (DLB)
    const auto stats = svc.finish();      // or hand svc.outputs() (cl_mem + cl_event) to a renderer
    const crowdskin::Bounds b = svc.bounds(42);
    const float* v = svc.vertices(42);    // mapped, not copied
    std::printf("frame %d: %.2f ms (kernels %.2f ms, poses %.2f ms); instance 42 vertex 0 at (%.3f %.3f %.3f), bounds y %.3f..%.3f\n",
                frame, stats.wall_ms, stats.kernel_ms, stats.pose_ms, v[0], v[1], v[2], b.min[1], b.max[1]);
  }
  return 0;
}
