// The engine API and the scheduler: packing, memory caps, allocation failures, results, bounds.
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "asset/scaled_rigs.h"
#include "asset/synthetic.h"
#include "engine/service.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include "support/opencl.h"
#include "skin/decode.h"
#include "skin/reference.h"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

namespace {

const cs::asset::Character& walker() {
  static const auto c = cs::asset::load_gltf(cs::asset::default_model_path());
  return c;
}

std::vector<float> frame(crowdskin::Service& svc, int n) {
  std::vector<float> all;
  for (int i = 0; i < n; ++i) {
    const float* v = svc.vertices(i);
    all.insert(all.end(), v, v + std::size_t(svc.vertex_count(0)) * svc.stream_floats());
  }
  return all;
}

// Instance i of the test crowds: alternating clips (of `clips`), spread time offsets and speeds, on a grid.
crowdskin::InstanceDesc crowd_member(int ch, int i, int clips = 2) {
  crowdskin::InstanceDesc d;
  d.character = ch;
  d.clip = i % clips;
  d.time_offset = 0.13 * i;
  d.speed = 0.9 + 0.01 * i;
  d.root = crowdskin::Mat4::translation(i % 10, 0, i / 10);
  return d;
}

void add_crowd(crowdskin::Service& svc, int ch, int n, int clips = 2) {
  for (int i = 0; i < n; ++i) svc.add_instance(crowd_member(ch, i, clips));
}

}  // namespace

// The Service's output equals the double reference skinning of each instance, root transform included.
TEST(Service, ResultsMatchTheReference) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, walker());
  add_crowd(svc, ch, 21);
  svc.set_time(0.4);
  svc.skin(crowdskin::Method::kDlb);
  const auto st = svc.finish();
  EXPECT_GT(st.kernel_ms, 0.0);
  const auto mesh = cs::ref::to_ref_mesh(walker());
  for (int i : {0, 7, 20}) {
    cs::anim::InstanceSpec s;
    s.clip = i % 2;
    s.time_offset = 0.13 * i;
    s.speed = 0.9 + 0.01 * i;
    s.root = glm::translate(glm::dmat4(1.0), glm::dvec3(i % 10, 0, i / 10));
    const auto pal = cs::anim::instance_palette(walker(), s, 0.4, cs::skin::Method::kDlb);
    const auto want = cs::ref::skin_dlb(mesh, pal.dqs);
    const float* v = svc.vertices(i);
    double e = 0;
    for (std::size_t k = 0; k < mesh.vertex_count(); ++k) e = std::max(e, glm::length(glm::dvec3(v[k * 6], v[k * 6 + 1], v[k * 6 + 2]) - want.positions[k]));
    EXPECT_LT(e, 1e-4) << "instance " << i;
    const auto b = svc.bounds(i);
    for (std::size_t k = 0; k < mesh.vertex_count(); ++k) {
      EXPECT_LE(b.min[0], v[k * 6]);
      EXPECT_GE(b.max[1], v[k * 6 + 1]);
    }
  }
}

// Every method through the Service (pose threads with the bind, palettes written a tile at a time,
// kernels) against the double reference of each instance's palette made without the bind (the model
// matrices): 21 instances (a whole tile and part of one), rotated and scaled placements, proportion
// scales on some instances (two-phase reads them).
TEST(Service, EveryMethodMatchesTheReference) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto& c = walker();
  const auto mesh = cs::ref::to_ref_mesh(c);
  const int n = 21;
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, c);
  std::vector<cs::anim::InstanceSpec> specs(n);
  for (int i = 0; i < n; ++i) {
    crowdskin::InstanceDesc d = crowd_member(ch, i);
    d.root = crowdskin::Mat4::from(glm::scale(glm::rotate(crowdskin::to_glm(d.root), 0.3 * i, glm::dvec3(0, 1, 0)), glm::dvec3(i % 3 == 0 ? 1.25 : 1.0)));
    if (i % 4 == 1) {
      d.proportions.assign(c.joints.size(), crowdskin::Mat3{});
      d.proportions[std::size_t(5 + i % 7)] = crowdskin::Mat3::scale(1.3, 0.8, 1.1);
    }
    svc.add_instance(d);
    specs[std::size_t(i)].clip = d.clip;
    specs[std::size_t(i)].time_offset = d.time_offset;
    specs[std::size_t(i)].speed = d.speed;
    specs[std::size_t(i)].root = crowdskin::to_glm(d.root);
    for (const auto& m : d.proportions) specs[std::size_t(i)].proportion.push_back(crowdskin::to_glm(m));
  }
  svc.set_time(0.4);
  for (crowdskin::Method m : cs::skin::all_methods()) {
    svc.skin(m);
    svc.finish();
    for (int i = 0; i < n; ++i) {
      const auto want = cs::skin::reference_skin(m, mesh, cs::anim::instance_palette(c, specs[std::size_t(i)], 0.4, m));
      const float* v = svc.vertices(i);
      double e = 0;
      for (std::size_t k = 0; k < mesh.vertex_count(); ++k)
        e = std::max(e, glm::length(glm::dvec3(v[k * 6], v[k * 6 + 1], v[k * 6 + 2]) - want.positions[k]));
      EXPECT_LT(e, 1e-4) << cs::skin::method_name(m) << " instance " << i;
    }
  }
}

// memory_cap bounds every buffer of the Service together (not a batch): a cap just above what the
// crowd needs is obeyed (memory_used), splits it into several batches (each batch's two palettes and
// its output must fit the share of the cap), and gives the same output.
TEST(Service, MemoryCapBoundsTheTotalAndStillGivesTheSameOutput) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions big;
  crowdskin::Service a(big);
  add_crowd(a, crowdskin::add_character(a, walker()), 70);
  a.set_time(1.1);
  a.skin(crowdskin::Method::kLbs);
  a.finish();
  EXPECT_EQ(a.batch_sizes()[0], (std::vector<std::uint32_t>{64, 6}));  // one batch of whole tiles and the last 6 apart
  EXPECT_LE(a.memory_used(), a.memory_limit());
  crowdskin::ServiceOptions small;
  small.memory_cap = a.memory_used() + a.memory_used() / 4;
  crowdskin::Service b(small);
  const int ch = crowdskin::add_character(b, walker());
  add_crowd(b, ch, 70);
  b.set_time(1.1);
  b.skin(crowdskin::Method::kLbs);
  b.finish();
  EXPECT_EQ(b.memory_limit(), small.memory_cap);
  EXPECT_LE(b.memory_used(), small.memory_cap);
  EXPECT_GE(b.batch_sizes()[0].size(), 3u);
  EXPECT_EQ(frame(a, 70), frame(b, 70));
  // instance_bytes says what each instance adds: 70 of them and the rest mesh are what is used.
  EXPECT_NEAR(double(b.memory_used()), double(70 * b.instance_bytes(ch)), 0.15 * double(b.memory_used()));
}

// A crowd whose buffers cannot fit is refused at skin() with what it needs and what is allowed (the
// 2.6 GB a 10 MB cap once let 20,000 walkers take); the Service stays usable with fewer instances.
TEST(Service, ACrowdPastTheMemoryCapIsRefusedWithWhatItNeeds) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions o;
  o.memory_cap = 10 << 20;
  crowdskin::Service svc(o);
  const int ch = crowdskin::add_character(svc, walker());
  add_crowd(svc, ch, 2000);
  try {
    svc.skin(crowdskin::Method::kDlb);
    FAIL() << "a crowd of 2000 walkers fitted 10 MiB";
  } catch (const crowdskin::MemoryLimitError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("2000 instances of 1 character need "), std::string::npos) << m;
    EXPECT_NE(m.find("ServiceOptions::memory_cap allows 10.0 MiB"), std::string::npos) << m;
    EXPECT_EQ(e.allowed, o.memory_cap);
    EXPECT_GT(e.needed, 2000 * svc.instance_bytes(ch));
  }
  for (int id = 40; id < 2000; ++id) svc.remove_instance(id);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  EXPECT_LE(svc.memory_used(), o.memory_cap);
  EXPECT_TRUE(std::isfinite(svc.vertices(39)[0]));
}

// A pose that would carry vertices past skin::kMaxReach (float overflows in the kernels: DLB gives
// Inf and NaN) is refused at skin(), naming the instance, the time, the joint and its vertex; the same
// instance 1e29 away (just inside the limit) is skinned finite; an engine-fed scale past kMaxScale
// is refused too.
TEST(Service, PosesBeyondFloatRangeAreRefusedNotSkinnedIntoInfOrNaN) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, walker());
  add_crowd(svc, ch, 20);
  svc.set_root(13, crowdskin::Mat4::translation(3e37, 0, 0));
  for (crowdskin::Method m : {crowdskin::Method::kDlb, crowdskin::Method::kLbs}) {
    try {
      svc.skin(m);
      FAIL() << crowdskin::to_string(m) << ": skinned at 3e37";
    } catch (const std::range_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("skin: instance 13 at time 0 s: joint '"), std::string::npos) << msg;
      EXPECT_NE(msg.find("would carry vertex "), std::string::npos) << msg;
    }
  }
  svc.set_root(13, crowdskin::Mat4::translation(1e29, 0, 0));
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  const float* v = svc.vertices(13);
  for (std::size_t k = 0; k < std::size_t(svc.vertex_count(ch)) * svc.stream_floats(); ++k) ASSERT_TRUE(std::isfinite(v[k])) << k;
  EXPECT_GT(v[0], 9e28f);
  std::vector<float> pose(16 * svc.joint_count(ch), 0.f);
  for (std::size_t j = 0; j < svc.joint_count(ch); ++j) pose[16 * j] = pose[16 * j + 5] = pose[16 * j + 10] = 1e16f, pose[16 * j + 15] = 1.f;
  svc.set_pose_matrices(2, pose.data(), svc.joint_count(ch));
  EXPECT_THROW(svc.skin(crowdskin::Method::kDlb), std::range_error);
  svc.clear_pose(2);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
}

// An allocation failure (injected above 2 MiB) halves the batch and retries.
TEST(Service, AllocationFailureHalvesTheBatch) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service ref_svc;
  add_crowd(ref_svc, crowdskin::add_character(ref_svc, walker()), 64);
  ref_svc.skin(crowdskin::Method::kDlb);
  ref_svc.finish();
  setenv("CROWDSKIN_FAIL_ALLOC_ABOVE", "2000000", 1);
  crowdskin::Service svc;
  add_crowd(svc, crowdskin::add_character(svc, walker()), 64);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  unsetenv("CROWDSKIN_FAIL_ALLOC_ABOVE");
  EXPECT_GE(svc.allocation_retries(), 1);
  EXPECT_GT(svc.batch_sizes()[0].size(), 1u);
  EXPECT_EQ(frame(svc, 64), frame(ref_svc, 64));
}

TEST(Service, SeveralCharactersInOneFrameAndPreviousFrames) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions o;
  o.keep_previous = true;
  crowdskin::Service svc(o);
  const int w = crowdskin::add_character(svc, walker());
  const int t = crowdskin::add_character(svc, cs::asset::load_gltf(cs::asset::assets_dir() + "/tentacle8.glb"));
  add_crowd(svc, w, 5);
  crowdskin::InstanceDesc d;
  d.character = t;
  const int tid = svc.add_instance(d);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  EXPECT_EQ(svc.previous_vertices(0), nullptr);
  const std::vector<float> first(svc.vertices(0), svc.vertices(0) + 6 * svc.vertex_count(w));
  svc.advance(0.1);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  ASSERT_NE(svc.previous_vertices(0), nullptr);
  EXPECT_EQ(std::vector<float>(svc.previous_vertices(0), svc.previous_vertices(0) + first.size()), first);
  EXPECT_NE(std::vector<float>(svc.vertices(0), svc.vertices(0) + first.size()), first);
  EXPECT_EQ(svc.outputs().size(), 2u);  // one batch per character
  EXPECT_NE(svc.vertices(tid), nullptr);
}

// Unknown characters, clips and instances are errors that say so, never clamps.
TEST(Service, BadInstancesAreRejected) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  crowdskin::InstanceDesc d;
  auto message = [&](const auto& call) {
    try {
      call();
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  d.character = 3;
  EXPECT_EQ(message([&] { svc.add_instance(d); }), "instance: character 3 is not registered (0 characters)");
  d.character = crowdskin::add_character(svc, walker());
  for (int clip : {99, 2, -2}) {
    d.clip = clip;
    EXPECT_EQ(message([&] { svc.add_instance(d); }),
              "instance: clip " + std::to_string(clip) + " does not exist (the character has 2 clips; -1 is the rest pose)");
  }
  EXPECT_EQ(svc.instance_count(), 0u);
  d.clip = 1;
  EXPECT_NO_THROW(svc.add_instance(d));
  d.clip = -1;
  EXPECT_NO_THROW(svc.add_instance(d));
  EXPECT_EQ(message([&] { svc.vertex_count(5); }), "vertex_count: character 5 is not registered (1 characters)");
  EXPECT_EQ(message([&] { svc.set_output_memory(-1, nullptr, 0); }), "set_output_memory: character -1 is not registered (1 characters)");
  d.clip = 0;
  d.proportions.assign(3, crowdskin::Mat3{});
  EXPECT_THROW(svc.add_instance(d), std::invalid_argument);
  d.proportions.clear();
  d.speed = std::nan("");
  EXPECT_THROW(svc.add_instance(d), std::invalid_argument);
  EXPECT_EQ(message([&] { svc.vertices(99); }), "vertices: instance 99 does not exist");
}

// Results written straight into caller memory equal the Service's own buffers; on PoCL the kernels
// write there directly (the pointer handed back is the caller's).
TEST(Service, WritesIntoCallerMemory) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service own, caller;
  add_crowd(own, crowdskin::add_character(own, walker()), 40);
  add_crowd(caller, crowdskin::add_character(caller, walker()), 40);
  const std::size_t stride = caller.instance_stride(0);
  EXPECT_EQ(stride % 16, 0u);
  float* mem = static_cast<float*>(std::aligned_alloc(64, 40 * stride * sizeof(float)));
  EXPECT_THROW(caller.set_output_memory(0, mem + 1, 40 * stride), std::invalid_argument);  // not aligned
  EXPECT_THROW(caller.set_output_memory(0, mem, 39 * stride), std::invalid_argument);      // too small
  caller.set_output_memory(0, mem, 40 * stride);
  crowdskin::InstanceDesc more;
  EXPECT_THROW(caller.add_instance(more), std::invalid_argument);  // sized for 40
  for (auto* s : {&own, &caller}) {
    s->set_time(0.7);
    s->skin(crowdskin::Method::kDlb);
    s->finish();
  }
  const std::size_t n = std::size_t(own.vertex_count(0)) * own.stream_floats();
  for (int i = 0; i < 40; ++i)
    ASSERT_EQ(std::vector<float>(mem + std::size_t(i) * stride, mem + std::size_t(i) * stride + n),
              std::vector<float>(own.vertices(i), own.vertices(i) + n))
        << "instance " << i;
  if (rt->info().platform_name.find("Portable Computing Language") != std::string::npos) {
    EXPECT_EQ(caller.vertices(0), mem);
  }
  caller.set_output_memory(0, nullptr, 0);
  caller.skin(crowdskin::Method::kDlb);
  caller.finish();
  EXPECT_NE(caller.vertices(0), mem);
  std::free(mem);
  crowdskin::ServiceOptions prev;
  prev.keep_previous = true;
  crowdskin::Service p(prev);
  crowdskin::add_character(p, walker());
  alignas(64) float dummy[16];
  EXPECT_THROW(p.set_output_memory(0, dummy, 16), std::invalid_argument);
}

// ServiceOptions::format: the oct16 and f16 vertices through the Service decode to the f32 Service's
// within each format's quantisation (f16: half a half-ulp of the coordinate, world space included),
// bounds are computed from the decoded positions, and tangents are refused with a packed format.
// ServiceOptions::memory_share: the default cap's share of each device's memory (crowdskin run gives
// each of its side-by-side Services 1/methods of it); out of (0, 1] is rejected by name.
TEST(Service, MemoryShareSplitsTheDefaultCap) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto c = cs::asset::make_synthetic(5002, 54, 4);
  auto batches = [&](double share) {
    crowdskin::ServiceOptions o;
    o.memory_share = share;
    crowdskin::Service svc(o);
    add_crowd(svc, crowdskin::add_character(svc, c), 64, int(c.clips.size()));  // about 8 MB of outputs a frame
    svc.skin(crowdskin::Method::kDlb);
    return svc.finish().batches;
  };
  EXPECT_EQ(batches(0.75), 1u);
  // A share that leaves about 12 MB (the crowd needs about 16 MB with two output buffers): batched.
  const double tiny = double(std::size_t(12) << 20) / double(rt->info().global_mem_bytes);
  EXPECT_GE(batches(tiny), 2u);
  for (double bad : {0.0, -0.5, 1.5}) {
    crowdskin::ServiceOptions o;
    o.memory_share = bad;
    try {
      crowdskin::Service svc(o);
      ADD_FAILURE() << "memory_share " << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("memory_share must be in (0, 1]"), std::string::npos) << e.what();
    }
  }
}

TEST(Service, ReducedPrecisionVertexFormats) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions same;
  same.max_batch = 16;  // the same batches (and kernels: the 3-instance one is a small batch) as below
  crowdskin::Service f32(same);
  add_crowd(f32, crowdskin::add_character(f32, walker()), 19);
  f32.set_time(0.7);
  f32.skin(crowdskin::Method::kDlb);
  f32.finish();
  for (auto fmt : {crowdskin::Format::kOct16, crowdskin::Format::kF16}) {
    SCOPED_TRACE(cs::skin::format_name(fmt));
    crowdskin::ServiceOptions o;
    o.format = fmt;
    o.max_batch = 16;  // two batches
    crowdskin::Service svc(o);
    add_crowd(svc, crowdskin::add_character(svc, walker()), 19);
    EXPECT_EQ(svc.stream_floats(), cs::skin::stream_floats(fmt, false));
    svc.set_time(0.7);
    svc.skin(crowdskin::Method::kDlb);
    svc.finish();
    const std::uint32_t V = svc.vertex_count(0), S = svc.stream_floats();
    for (int i : {0, 11, 18}) {
      const float* a = f32.vertices(i);
      const float* b = svc.vertices(i);
      double ep = 0, en = 0;
      std::size_t over = 0;
      for (std::uint32_t k = 0; k < V; ++k) {
        const auto d = cs::skin::decode_vertex(fmt, b + std::size_t(k) * S);
        for (int c = 0; c < 3; ++c) {
          const double want = a[k * 6 + std::size_t(c)];
          const double tol = fmt == crowdskin::Format::kF16 ? std::ldexp(std::abs(want), -11) + 1e-7 : 1e-7;
          over += std::abs(double(d.position[c]) - want) > tol;
        }
        ep = std::max(ep, double(glm::length(d.position - glm::vec3(a[k * 6], a[k * 6 + 1], a[k * 6 + 2]))));
        const glm::dvec3 n(a[k * 6 + 3], a[k * 6 + 4], a[k * 6 + 5]);
        en = std::max(en, glm::degrees(std::atan2(glm::length(glm::cross(glm::dvec3(d.normal), n)), glm::dot(glm::dvec3(d.normal), n))));
      }
      EXPECT_EQ(over, 0u) << "instance " << i << ", largest position difference " << ep;
      EXPECT_LT(en, fmt == crowdskin::Format::kOct16 ? 0.02 : 0.05) << "instance " << i;
      const auto bf = f32.bounds(i), bs = svc.bounds(i);
      double db = 0;
      for (int k = 0; k < 3; ++k) db += std::abs(bf.min[k] - bs.min[k]) + std::abs(bf.max[k] - bs.max[k]);
      EXPECT_LT(db, 0.05) << "instance " << i;
    }
  }
  crowdskin::ServiceOptions bad;
  bad.format = crowdskin::Format::kF16;
  bad.tangents = true;
  EXPECT_THROW(crowdskin::Service{bad}, std::invalid_argument);
}

// The scale path follows each frame, per character: the walker with an animated elbow scale is
// rigid at the clip's start (scale 1) and general when the scale grows, and back; the walker under a
// 0.01 armature takes the shared path. The output matches the reference of each frame's palettes for every DQ
// method (a batch whose instances need a more general path than the last frame's is evaluated again).
TEST(Service, ScalePathFollowsEachFrame) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto rigs = cs::asset::scaled_rigs();
  const cs::asset::Character* animated = nullptr;
  const cs::asset::Character* small = nullptr;
  for (const auto& r : rigs) {
    if (r.name == "walker_animated_scale") animated = &r.character;
    if (r.name == "walker_armature_0.01") small = &r.character;
  }
  ASSERT_TRUE(animated && small);
  crowdskin::ServiceOptions so;
  so.max_batch = 16;  // two batches for the first character
  crowdskin::Service svc(so);
  const int a = crowdskin::add_character(svc, *animated), b = crowdskin::add_character(svc, *small);
  const int n = 20;
  for (int i = 0; i < n; ++i) {
    crowdskin::InstanceDesc d;
    d.character = i < 18 ? a : b;
    d.clip = 0;
    svc.add_instance(d);
  }
  const auto mesh_a = cs::ref::to_ref_mesh(*animated), mesh_b = cs::ref::to_ref_mesh(*small);
  for (crowdskin::Method m : {crowdskin::Method::kDlb, crowdskin::Method::kDlbPrecomputed, crowdskin::Method::kDlbScale}) {
    for (double t : {0.0, 0.3, 0.0}) {
      svc.set_time(t);
      svc.skin(m);
      svc.finish();
      const auto paths = svc.scale_paths();
      ASSERT_EQ(paths.size(), 2u);
      if (m != crowdskin::Method::kDlbScale) {
        EXPECT_EQ(paths[0].path, t == 0.0 ? cs::skin::ScalePath::kRigid : cs::skin::ScalePath::kGeneral) << paths[0].reason << " t " << t;
        EXPECT_EQ(paths[1].path, cs::skin::ScalePath::kShared) << paths[1].reason;
        if (t > 0) {
          EXPECT_NE(paths[0].reason.find("'elbow_L'"), std::string::npos) << paths[0].reason;
        }
      } else {
        EXPECT_EQ(paths[0].path, cs::skin::ScalePath::kGeneral);
      }
      for (int i = 0; i < n; ++i) {
        const auto& c = i < 18 ? *animated : *small;
        cs::anim::InstanceSpec spec;
        spec.clip = 0;
        const auto want = cs::skin::reference_skin(m, i < 18 ? mesh_a : mesh_b, cs::anim::instance_palette(c, spec, t, m));
        const float* v = svc.vertices(i);
        double e = 0, size = 0;
        for (std::size_t k = 0; k < want.positions.size(); ++k) {
          e = std::max(e, glm::length(glm::dvec3(v[k * 6], v[k * 6 + 1], v[k * 6 + 2]) - want.positions[k]));
          size = std::max(size, glm::length(want.positions[k]));
        }
        EXPECT_LT(e, 1e-5 * size) << cs::skin::method_name(m) << " instance " << i << " t " << t;
      }
    }
  }
}

namespace {
// The largest distance of instance i's skinned positions from the double reference of DLB for `d`.
double dlb_error(crowdskin::Service& svc, int i, const crowdskin::InstanceDesc& d, double t) {
  const auto mesh = cs::ref::to_ref_mesh(walker());
  cs::anim::InstanceSpec s;
  s.clip = d.clip;
  s.time_offset = d.time_offset;
  s.speed = d.speed;
  s.wrap = d.loop ? cs::asset::Wrap::kLoop : cs::asset::Wrap::kClamp;
  s.root = crowdskin::to_glm(d.root);
  const auto want = cs::ref::skin_dlb(mesh, cs::anim::instance_palette(walker(), s, t, cs::skin::Method::kDlb).dqs);
  const float* v = svc.vertices(i);
  double e = 0;
  for (std::size_t k = 0; k < mesh.vertex_count(); ++k) e = std::max(e, glm::length(glm::dvec3(v[k * 6], v[k * 6 + 1], v[k * 6 + 2]) - want.positions[k]));
  return e;
}
}  // namespace

// Removing instances keeps every other id, repacks the batches (37 instances: 2 whole tiles and
// part of a third) and leaves every remaining result equal to the reference; a removed id is an
// error, and new ids continue after the largest given.
TEST(Service, RemovedInstancesRepackAndKeepTheOtherIds) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions o;
  o.max_batch = 16;
  crowdskin::Service svc(o);
  const int ch = crowdskin::add_character(svc, walker());
  add_crowd(svc, ch, 40);
  svc.set_time(0.3);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  for (int id : {3, 17, 39}) svc.remove_instance(id);
  EXPECT_EQ(svc.instance_count(), 37u);
  EXPECT_THROW(svc.vertices(0), std::logic_error);  // the batches are repacked by the next frame
  EXPECT_THROW(svc.remove_instance(17), std::out_of_range);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  EXPECT_EQ(svc.batch_sizes()[0], (std::vector<std::uint32_t>{16, 16, 5}));
  for (int i = 0; i < 40; ++i) {
    if (i == 3 || i == 17 || i == 39) {
      try {
        svc.vertices(i);
        ADD_FAILURE() << "instance " << i << " was removed";
      } catch (const std::out_of_range& e) {
        EXPECT_EQ(std::string(e.what()), "vertices: instance " + std::to_string(i) + " was removed");
      }
      continue;
    }
    EXPECT_LT(dlb_error(svc, i, crowd_member(ch, i), 0.3), 1e-4) << "instance " << i;
  }
  EXPECT_EQ(svc.add_instance(crowd_member(ch, 40)), 40);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  EXPECT_LT(dlb_error(svc, 40, crowd_member(ch, 40), 0.3), 1e-4);
  EXPECT_LT(dlb_error(svc, 38, crowd_member(ch, 38), 0.3), 1e-4);
}

// An instance's root, clip, time offset, speed and loop change from the next frame on, each result
// equal to the reference of the new description; the others are untouched.
TEST(Service, SetInstanceChangesItFromTheNextFrame) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, walker());
  add_crowd(svc, ch, 20);
  svc.set_time(2.6);
  auto d = svc.instance(5);
  d.root = crowdskin::Mat4::from(glm::rotate(glm::translate(glm::dmat4(1.0), glm::dvec3(-4, 1, 2)), 0.7, glm::dvec3(0, 1, 0)));
  d.clip = 1 - d.clip;
  d.time_offset = 0.05;
  d.speed = 1.7;
  d.loop = false;  // 2.6 s x 1.7 is past the end of either clip: clamped there
  svc.set_instance(5, d);
  EXPECT_EQ(svc.instance(5).speed, 1.7);
  svc.skin(crowdskin::Method::kDlb);
  svc.finish();
  EXPECT_LT(dlb_error(svc, 5, d, 2.6), 1e-4);
  EXPECT_LT(dlb_error(svc, 6, crowd_member(ch, 6), 2.6), 1e-4);
  d.character = crowdskin::add_character(svc, walker());
  EXPECT_THROW(svc.set_instance(5, d), std::invalid_argument);  // the character stays
  d.character = ch;
  d.clip = 7;
  EXPECT_THROW(svc.set_instance(5, d), std::invalid_argument);
  EXPECT_THROW(svc.set_instance(99, d), std::out_of_range);
  EXPECT_THROW(svc.instance(-1), std::out_of_range);
}

// Vertex-major output with an instance at another LOD: each batch's `instances` names its lanes as
// they are (the active instances in order), and every lane holds the instance it names. Before issue
// 14 the batch named the range's rows, so with instance 2 at LOD 1 every later lane was misnamed
// (validate found it: 0.32 of the walker's extent off).
TEST(Service, VertexMajorBatchesNameTheirLanes) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions o;
  o.layout = crowdskin::Layout::kVertexMajor;
  crowdskin::Service svc(o);
  const int ch = crowdskin::add_character(svc, std::vector<cs::asset::Character>{walker(), walker()});
  add_crowd(svc, ch, 5);
  svc.set_lod(2, 1);
  svc.set_time(0.3);
  svc.skin(crowdskin::Method::kLbs);
  svc.finish();
  const auto mesh = cs::ref::to_ref_mesh(walker());
  const std::uint32_t V = svc.vertex_count(ch), S = svc.stream_floats();
  std::vector<int> seen;
  for (const auto& b : svc.outputs()) {
    ASSERT_EQ(b.instances, b.skinned) << "LOD " << b.lod;
    ::cl::Buffer buffer(b.buffer, true);
    std::vector<float> host(buffer.getInfo<CL_MEM_SIZE>() / sizeof(float));
    ::cl::CommandQueue q(buffer.getInfo<CL_MEM_CONTEXT>());  // the Service keeps its queue; any queue of the context reads the buffer
    q.enqueueReadBuffer(buffer, CL_TRUE, 0, host.size() * sizeof(float), host.data());
    for (std::size_t lane = 0; lane < b.instances.size(); ++lane) {
      const int id = b.instances[lane];
      seen.push_back(id);
      cs::anim::InstanceSpec s;
      s.clip = id % 2;
      s.time_offset = 0.13 * id;
      s.speed = 0.9 + 0.01 * id;
      s.root = glm::translate(glm::dmat4(1.0), glm::dvec3(id % 10, 0, id / 10));
      const auto want = cs::ref::skin_lbs(mesh, cs::anim::instance_palette(walker(), s, 0.3, cs::skin::Method::kLbs).matrices);
      double e = 0;
      for (std::uint32_t v = 0; v < V; ++v) {
        const auto at = [&](std::uint32_t k) { return double(host[cs::skin::output_index(cs::skin::Layout::kVertexMajor, std::uint32_t(lane), v, k, V, S)]); };
        e = std::max(e, glm::length(glm::dvec3(at(0), at(1), at(2)) - want.positions[v]));
      }
      EXPECT_LT(e, 1e-4) << "instance " << id << " in lane " << lane << " of LOD " << b.lod;
    }
  }
  std::sort(seen.begin(), seen.end());
  EXPECT_EQ(seen, (std::vector<int>{0, 1, 2, 3, 4}));
}
