// An engine's frame loop over the public crowdskin interface (include/crowdskin/crowdskin.h only):
// 600 agents walk across a square; each frame the engine moves them, culls those outside the
// camera's view (they are then neither posed nor skinned and keep their last frame), and, for a
// character with LODs, picks each agent's mesh by its distance to the camera. At 2 s the agents of
// the left half cross-fade from walking to idling (0.4 s) and stop. The skinned buffers go to the
// renderer as cl_mem + cl_event per batch (here: counted and summarised).
//
// Build: part of the CMake project (target crowd_example, linked to crowdskin::crowdskin only).
// Run:   build/crowd_example [MODEL [LOD1_MODEL ...]]   (default: the bundled walker, one LOD)
#include <crowdskin/crowdskin.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace {

struct Agent {
  double x, z, heading, speed;  // metres, radians, metres per second
  bool stopping{false};
};

// Inside a 70-degree horizontal field of view of a camera at (cx, cz) looking along +z, with 1.5 m
// of margin for the agent's size.
bool in_view(double cx, double cz, double x, double z) {
  const double dz = z - cz, dx = x - cx;
  return dz > -1.5 && std::abs(dx) < dz * std::tan(35.0 * 3.14159265358979 / 180.0) + 1.5;
}

crowdskin::Mat4 placement(const Agent& a) {  // a rotation about y by the heading, then the position
  crowdskin::Mat4 m = crowdskin::Mat4::translation(a.x, 0, a.z);
  m.m[0] = std::cos(a.heading);
  m.m[2] = -std::sin(a.heading);
  m.m[8] = std::sin(a.heading);
  m.m[10] = std::cos(a.heading);
  return m;
}

}  // namespace

int main(int argc, char** argv) try {
  std::vector<std::string> lods;
  for (int k = 1; k < argc; ++k) lods.push_back(argv[k]);
  if (lods.empty()) lods.push_back(crowdskin::default_model());

  crowdskin::Service svc;  // the first CPU device (PoCL); Service(context, queue) shares an engine's
  const int walker = svc.add_character(lods);
  const auto clips = svc.clip_names(walker);
  int walk = 0, idle = 0;
  for (std::size_t k = 0; k < clips.size(); ++k) {
    if (clips[k] == "walk") walk = int(k);
    if (clips[k] == "idle") idle = int(k);
  }
  if (svc.lod_count(walker) > 1) {  // LOD k up to distances[k] from the camera
    std::vector<double> d;
    for (std::uint32_t k = 1; k < svc.lod_count(walker); ++k) d.push_back(12.0 * k);
    svc.set_lod_distances(walker, d);
  }

  std::vector<Agent> agents;
  std::vector<int> ids;
  for (int i = 0; i < 600; ++i) {
    Agent a{double(i % 30) * 1.5, double(i / 30) * 1.5, 0.0, 1.1 + 0.002 * (i % 50)};
    crowdskin::InstanceDesc d;
    d.character = walker;
    d.clip = walk;
    d.time_offset = 0.037 * i;  // out of step
    d.speed = a.speed / 1.2;    // the clip's stride is made for 1.2 m/s
    d.root = placement(a);
    agents.push_back(a);
    ids.push_back(svc.add_instance(d));
  }

  const double dt = 1.0 / 60;
  const double camera_x = 22, camera_z = -6;
  svc.set_camera(camera_x, 1.7, camera_z);
  for (int frame = 0; frame < 240; ++frame) {
    // The engine's simulation: move, turn, stop.
    for (std::size_t i = 0; i < agents.size(); ++i) {
      Agent& a = agents[i];
      if (frame == 120 && a.x < 22) {  // the left half stops: walk -> idle over 0.4 s
        a.stopping = true;
        svc.cross_fade(ids[i], idle, 0.4);
      }
      const double v = a.stopping ? a.speed * std::max(0.0, 1.0 - (frame - 120) * dt / 0.4) : a.speed;
      a.heading += 0.15 * std::sin(0.01 * frame + double(i)) * dt;
      a.x += v * std::sin(a.heading) * dt;
      a.z += v * std::cos(a.heading) * dt;
      svc.set_root(ids[i], placement(a));
      svc.set_visible(ids[i], in_view(camera_x, camera_z, a.x, a.z));
    }
    svc.advance(dt);
    svc.skin();  // asynchronous: poses on the Service's threads, palettes uploaded, kernels enqueued
    // The renderer takes each batch's buffer once its event completes: rows in `instances` order,
    // the rows of `skinned` new this frame (the others are invisible or at another LOD).
    std::size_t buffers = 0, drawn = 0, vertices = 0;
    for (const crowdskin::BatchOutput& b : svc.outputs()) {
      if (b.skinned.empty()) continue;
      ++buffers;  // renderer.draw(b.buffer, b.done, b.instances, b.skinned, b.lod)
      drawn += b.skinned.size();
      vertices += b.skinned.size() * svc.vertex_count(walker, b.lod);
    }
    const crowdskin::FrameStats stats = svc.finish();
    if (frame % 30 == 29) {
      const int watched = ids[615 % ids.size()];  // an agent in front of the camera
      const crowdskin::Bounds box = svc.bounds(watched);
      std::printf("frame %3d: %3zu of %zu agents in view in %zu buffers, %.2f M vertices; %.2f ms (kernels %.2f, poses %.2f); "
                  "agent %d (%s) at x %.2f..%.2f\n",
                  frame + 1, drawn, agents.size(), buffers, vertices * 1e-6, stats.wall_ms, stats.kernel_ms, stats.pose_ms, watched,
                  svc.visible(watched) ? "in view" : "culled, last frame kept", box.min[0], box.max[0]);
    }
  }
  std::printf("crowdskin %s on %s: agent 0 (stopped) plays '%s', agent 599 '%s'\n", crowdskin::version(), svc.device().name.c_str(),
              clips.empty() ? "(rest pose)" : clips[std::size_t(svc.instance(ids[0]).clip)].c_str(),
              clips.empty() ? "(rest pose)" : clips[std::size_t(svc.instance(ids[599]).clip)].c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "crowd_example: %s\n", e.what());
  return 1;
}
