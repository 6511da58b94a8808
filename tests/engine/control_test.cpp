// The engine's runtime control of a crowd, each against the double reference: visibility, blends and
// cross-fades, engine-fed poses, LODs and a method per character; and the bad calls of each.
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "asset/lod.h"
#include "engine/service.h"
#include "ref/character_mesh.h"
#include "skin/reference.h"

#include "support/opencl.h"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <cstring>

namespace {

const cs::asset::Character& walker() {
  static const auto c = cs::asset::load_gltf(cs::asset::default_model_path());
  return c;
}

// One clip of a reference blend (independent of the Service's description types).
struct Layer {
  int clip;
  double weight;
  double offset{0}, speed{1};
  std::vector<double> mask;  // per joint; empty: 1
};

// The skinning matrices root G_j IBM_j of the locals (per node) of character c.
std::vector<glm::dmat4> skinning_of(const cs::asset::Character& c, const std::vector<cs::asset::Trs>& locals, const glm::dmat4& root) {
  std::vector<glm::dmat4> model(c.nodes.size()), m(c.joints.size());
  cs::asset::local_to_model(c, locals, model);
  for (std::size_t j = 0; j < c.joints.size(); ++j) m[j] = root * model[std::size_t(c.joints[j].node)] * c.joints[j].inverse_bind;
  return m;
}

// The local pose of a blend at time t, written out plainly: per node the weighted mean of the
// translations and scales and the normalised weighted sum of the rotations, each turned to the side
// of the first weighted rotation; rest where every weight is 0.
std::vector<cs::asset::Trs> blended_locals(const cs::asset::Character& c, const std::vector<Layer>& layers, double t) {
  std::vector<int> joint(c.nodes.size(), -1);
  for (std::size_t j = 0; j < c.joints.size(); ++j) joint[std::size_t(c.joints[j].node)] = int(j);
  std::vector<std::vector<cs::asset::Trs>> sampled;
  for (const Layer& l : layers) sampled.push_back(cs::anim::sample_locals(c, l.clip, l.offset + l.speed * t, cs::asset::Wrap::kLoop));
  std::vector<cs::asset::Trs> out(c.nodes.size());
  for (std::size_t n = 0; n < c.nodes.size(); ++n) {
    glm::dvec3 tr(0.0), sc(0.0);
    glm::dvec4 q(0.0), first(0.0);
    double total = 0;
    for (std::size_t k = 0; k < layers.size(); ++k) {
      const double w = layers[k].weight * (layers[k].mask.empty() || joint[n] < 0 ? 1.0 : layers[k].mask[std::size_t(joint[n])]);
      if (w <= 0) continue;
      const auto& a = sampled[k][n];
      glm::dvec4 r(a.rotation.x, a.rotation.y, a.rotation.z, a.rotation.w);
      if (total == 0) first = r;
      if (glm::dot(first, r) < 0) r = -r;
      tr += w * a.translation;
      sc += w * a.scale;
      q += w * r;
      total += w;
    }
    if (total == 0) {
      out[n] = c.nodes[n].rest;
      continue;
    }
    q = glm::normalize(q);
    out[n].translation = tr / total;
    out[n].scale = sc / total;
    out[n].rotation = glm::dquat(q.w, q.x, q.y, q.z);
  }
  return out;
}

// The reference result of a method for skinning matrices m: LBS of them, or DLB of their rigid parts.
cs::ref::Skinned reference_of(crowdskin::Method method, const cs::asset::Character& c, const std::vector<glm::dmat4>& m) {
  cs::skin::InstancePalette p;
  if (method == crowdskin::Method::kLbs) {
    p.matrices = m;
  } else {
    const auto bind = cs::anim::two_phase_bind(c);
    cs::anim::split_to_palette(method, m, bind.bind_position, p, bind.joint_parents);
  }
  return cs::skin::reference_skin(method, cs::ref::to_ref_mesh(c), p);
}

// The largest distance of an output's positions from a reference's.
double position_error(const float* v, std::uint32_t stream, const cs::ref::Skinned& want) {
  double e = 0;
  for (std::size_t k = 0; k < want.positions.size(); ++k)
    e = std::max(e, glm::length(glm::dvec3(v[k * stream], v[k * stream + 1], v[k * stream + 2]) - want.positions[k]));
  return e;
}

// The reference of instance description d at time t (its clip alone).
cs::ref::Skinned clip_reference(crowdskin::Method method, const cs::asset::Character& c, int clip, double time, const glm::dmat4& root) {
  return reference_of(method, c, skinning_of(c, cs::anim::sample_locals(c, clip, time, cs::asset::Wrap::kLoop), root));
}

crowdskin::InstanceDesc member(int ch, int i) {
  crowdskin::InstanceDesc d;
  d.character = ch;
  d.clip = i % 2;
  d.time_offset = 0.13 * i;
  d.root = crowdskin::Mat4::translation(i % 10, 0, i / 10);
  return d;
}

double member_error(crowdskin::Service& svc, int ch, int i, double t) {
  const auto d = member(ch, i);
  return position_error(svc.vertices(i), svc.stream_floats(),
                        clip_reference(crowdskin::Method::kDlb, walker(), d.clip, d.time_offset + t, crowdskin::to_glm(d.root)));
}

std::vector<float> copy_of(crowdskin::Service& svc, int id) {
  const float* v = svc.vertices(id);
  return std::vector<float>(v, v + std::size_t(svc.vertex_count(0)) * svc.stream_floats());
}

}  // namespace

// Invisible instances are not skinned (a batch with none visible runs no kernel) and their rows keep
// the last frame, also across a repack (adding an instance replans: they are skinned once more at
// the time of their last frame); visible again, they follow the clock.
TEST(Visibility, InvisibleInstancesKeepTheirLastFrame) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions o;
  o.max_batch = 16;
  crowdskin::Service svc(o);
  const int ch = crowdskin::add_character(svc, walker());
  for (int i = 0; i < 40; ++i) svc.add_instance(member(ch, i));
  svc.set_time(0.3);
  svc.skin();
  svc.finish();
  std::vector<int> hidden{3, 39};
  for (int i = 16; i < 32; ++i) hidden.push_back(i);  // the whole second batch
  std::map<int, std::vector<float>> kept;
  for (int i : hidden) {
    kept[i] = copy_of(svc, i);
    svc.set_visible(i, false);
  }
  EXPECT_FALSE(svc.visible(3));
  svc.set_time(0.9);
  svc.skin();
  svc.finish();
  ASSERT_EQ(svc.outputs().size(), 3u);
  EXPECT_EQ(svc.outputs()[0].skinned.size(), 15u);
  EXPECT_TRUE(svc.outputs()[1].skinned.empty());
  EXPECT_EQ(svc.outputs()[1].done, nullptr);
  EXPECT_EQ(svc.outputs()[2].instances.size(), 8u);
  EXPECT_EQ(svc.outputs()[2].skinned.size(), 7u);
  for (int i = 0; i < 40; ++i) {
    if (kept.count(i)) {
      EXPECT_EQ(copy_of(svc, i), kept[i]) << "invisible instance " << i << " changed";
    } else {
      EXPECT_LT(member_error(svc, ch, i, 0.9), 1e-4) << "instance " << i;
    }
  }
  svc.add_instance(member(ch, 40));  // new buffers
  svc.set_time(1.2);
  svc.skin();
  svc.finish();
  for (int i : hidden) {
    const auto now = copy_of(svc, i);
    double d = 0;
    for (std::size_t k = 0; k < now.size(); ++k) d = std::max(d, double(std::abs(now[k] - kept[i][k])));
    // The same pose; the repacked batch may take the other kernel (small-batch or 16-lane), which
    // agrees to float rounding.
    EXPECT_LT(d, 2e-5) << "invisible instance " << i << " after the repack";
  }
  EXPECT_LT(member_error(svc, ch, 40, 1.2), 1e-4);
  svc.set_visible(20, true);
  svc.set_time(1.5);
  svc.skin();
  svc.finish();
  EXPECT_LT(member_error(svc, ch, 20, 1.5), 1e-4);
  EXPECT_THROW(svc.set_visible(99, false), std::out_of_range);
}

// An instance added invisible has no output to read; previous_vertices() is there only for instances
// skinned in both of the last two frames.
TEST(Visibility, NeverSkinnedAndPreviousFrames) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::ServiceOptions o;
  o.keep_previous = true;
  crowdskin::Service svc(o);
  const int ch = crowdskin::add_character(svc, walker());
  for (int i = 0; i < 3; ++i) svc.add_instance(member(ch, i));
  svc.set_visible(2, false);
  svc.skin();
  svc.finish();
  EXPECT_THROW(svc.vertices(2), std::logic_error);
  svc.advance(0.1);
  svc.set_visible(1, false);
  svc.skin();
  svc.finish();
  EXPECT_NE(svc.previous_vertices(0), nullptr);
  EXPECT_EQ(svc.previous_vertices(1), nullptr);  // skinned in frame 0 only
  EXPECT_LT(member_error(svc, ch, 1, 0.0), 1e-4);  // its last frame
  EXPECT_LT(member_error(svc, ch, 0, 0.1), 1e-4);
  crowdskin::ServiceOptions vm;
  vm.layout = crowdskin::Layout::kVertexMajor;
  crowdskin::Service lanes(vm);
  lanes.add_instance(member(crowdskin::add_character(lanes, walker()), 0));
  EXPECT_THROW(lanes.set_visible(0, false), std::invalid_argument);
}

// Layers blend in local space: two clips 70/30 (LBS and DLB), a layer masked off everywhere (the
// other clip alone), a mask on some joints; each equal to the reference of the blended locals.
TEST(Blend, WeightedClipsEqualTheReferenceBlend) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto& c = walker();
  std::vector<double> upper(c.joints.size(), 0.0);
  for (std::size_t j = 0; j < c.joints.size(); j += 2) upper[j] = 1.0;  // every other joint
  const std::vector<double> none(c.joints.size(), 0.0);
  const std::vector<std::vector<Layer>> cases = {
      {{0, 0.7, 0.2, 1.0, {}}, {1, 0.3, 0.0, 1.3, {}}},
      {{0, 0.5, 0.0, 1.0, {}}, {1, 0.5, 0.0, 1.0, none}},
      {{0, 1.0, 0.0, 1.0, {}}, {1, 1.0, 0.4, 0.8, upper}},
  };
  for (const auto method : {crowdskin::Method::kLbs, crowdskin::Method::kDlb}) {
    crowdskin::Service svc;
    const int ch = crowdskin::add_character(svc, c);
    svc.set_method(ch, method);
    for (std::size_t k = 0; k < cases.size(); ++k) {
      crowdskin::InstanceDesc d;
      d.character = ch;
      d.root = crowdskin::Mat4::translation(double(k), 0, 0);
      for (const Layer& l : cases[k]) {
        crowdskin::ClipLayer cl;
        cl.clip = l.clip;
        cl.weight = l.weight;
        cl.time_offset = l.offset;
        cl.speed = l.speed;
        cl.joint_weights.assign(l.mask.begin(), l.mask.end());
        d.layers.push_back(cl);
      }
      svc.add_instance(d);
    }
    svc.set_time(0.55);
    svc.skin();
    svc.finish();
    for (std::size_t k = 0; k < cases.size(); ++k) {
      const auto m = skinning_of(c, blended_locals(c, cases[k], 0.55), glm::translate(glm::dmat4(1.0), glm::dvec3(double(k), 0, 0)));
      EXPECT_LT(position_error(svc.vertices(int(k)), svc.stream_floats(), reference_of(method, c, m)), 1e-4)
          << crowdskin::to_string(method) << " case " << k;
    }
    // The masked-off layer: the first clip alone.
    EXPECT_LT(position_error(svc.vertices(1), svc.stream_floats(), clip_reference(method, c, 0, 0.55, glm::translate(glm::dmat4(1.0), glm::dvec3(1, 0, 0)))), 1e-4);
  }
}

// A cross-fade starts at the current clip alone, is halfway the 50/50 blend, and ends at the new clip
// alone, which instance() then describes.
TEST(Blend, CrossFadeGoesFromOneClipToTheOther) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto& c = walker();
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, c);
  crowdskin::InstanceDesc d;
  d.character = ch;
  d.clip = 0;
  d.time_offset = 0.25;
  svc.add_instance(d);
  svc.set_time(1.0);
  svc.cross_fade(0, 1, 0.4);
  svc.skin();
  svc.finish();
  EXPECT_LT(position_error(svc.vertices(0), svc.stream_floats(), clip_reference(crowdskin::Method::kDlb, c, 0, 1.25, glm::dmat4(1.0))), 1e-4);
  svc.set_time(1.2);
  svc.set_root(0, crowdskin::Mat4::translation(2, 0, 0));  // moving the agent keeps the fade
  svc.skin();
  svc.finish();
  const auto half = skinning_of(c, blended_locals(c, {{0, 0.5, 0.25, 1.0, {}}, {1, 0.5, -1.0, 1.0, {}}}, 1.2),
                                glm::translate(glm::dmat4(1.0), glm::dvec3(2, 0, 0)));
  EXPECT_LT(position_error(svc.vertices(0), svc.stream_floats(), reference_of(crowdskin::Method::kDlb, c, half)), 1e-4);
  EXPECT_EQ(svc.instance(0).clip, 0);  // still fading
  svc.set_time(1.5);
  svc.skin();
  svc.finish();
  EXPECT_EQ(svc.instance(0).clip, 1);
  EXPECT_TRUE(svc.instance(0).layers.empty());
  EXPECT_DOUBLE_EQ(svc.instance(0).time_offset, -1.0);
  EXPECT_LT(position_error(svc.vertices(0), svc.stream_floats(), clip_reference(crowdskin::Method::kDlb, c, 1, 0.5,
                                                                               glm::translate(glm::dmat4(1.0), glm::dvec3(2, 0, 0)))), 1e-4);
  crowdskin::Mat4 bad;
  bad.m[13] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(svc.set_root(0, bad), std::invalid_argument);
  auto d2 = svc.instance(0);
  d2.root = bad;
  EXPECT_THROW(svc.set_instance(0, d2), std::invalid_argument);
}

TEST(Blend, BadLayersAreRejected) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, walker());
  crowdskin::InstanceDesc d;
  d.character = ch;
  const int id = svc.add_instance(d);
  auto with = [&](std::vector<crowdskin::ClipLayer> layers) {
    auto e = d;
    e.layers = std::move(layers);
    return e;
  };
  crowdskin::ClipLayer a, b;
  a.clip = 0;
  b.clip = 1;
  a.weight = -0.5;
  EXPECT_THROW(svc.set_instance(id, with({a, b})), std::invalid_argument);
  a.weight = 0;
  b.weight = 0;
  try {
    svc.set_instance(id, with({a, b}));
    ADD_FAILURE() << "weights summing to 0 were accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sum to 0"), std::string::npos) << e.what();
  }
  a.weight = 1;
  a.joint_weights = {1.f, 0.f};
  EXPECT_THROW(svc.set_instance(id, with({a})), std::invalid_argument);  // not one per joint
  a.joint_weights.assign(svc.joint_count(ch), 1.5f);
  EXPECT_THROW(svc.set_instance(id, with({a})), std::invalid_argument);  // not in [0, 1]
  a.joint_weights.clear();
  a.clip = 9;
  EXPECT_THROW(svc.set_instance(id, with({a})), std::invalid_argument);
  EXPECT_THROW(svc.cross_fade(id, 1, 0.0), std::invalid_argument);
  EXPECT_THROW(svc.cross_fade(id, 9, 0.3), std::invalid_argument);
  EXPECT_THROW(svc.cross_fade(7, 1, 0.3), std::out_of_range);
}

// Poses from the engine: the clip's own joint model matrices (strided, as an engine's array of
// structs holds them) or local transforms give the clip-sampled result.
TEST(EnginePose, FedMatricesAndLocalsReproduceTheClip) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto& c = walker();
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, c);
  const glm::dmat4 root = glm::rotate(glm::translate(glm::dmat4(1.0), glm::dvec3(2, 0, -1)), 0.4, glm::dvec3(0, 1, 0));
  crowdskin::InstanceDesc d;
  d.character = ch;
  d.clip = 1;  // what is played when the pose is cleared
  d.root = crowdskin::Mat4::from(root);
  svc.add_instance(d);
  svc.add_instance(d);
  const auto pose = cs::anim::evaluate(c, 0, 0.7, cs::asset::Wrap::kLoop);
  struct Joint {  // an engine's joint record: the matrix and more
    float matrix[16];
    float other[4];
  };
  std::vector<Joint> joints(c.joints.size());
  std::vector<float> locals(c.joints.size() * 10);
  for (std::size_t j = 0; j < c.joints.size(); ++j) {
    const auto node = std::size_t(c.joints[j].node);
    for (int k = 0; k < 16; ++k) joints[j].matrix[k] = float(pose.model[node][k / 4][k % 4]);
    const auto& l = pose.locals[node];
    const float v[10] = {float(l.translation.x), float(l.translation.y), float(l.translation.z), float(l.rotation.x), float(l.rotation.y),
                         float(l.rotation.z),    float(l.rotation.w),    float(l.scale.x),       float(l.scale.y),    float(l.scale.z)};
    std::memcpy(&locals[j * 10], v, sizeof v);
  }
  svc.set_pose_matrices(0, joints[0].matrix, joints.size(), sizeof(Joint));
  svc.set_pose_locals(1, locals.data(), c.joints.size());
  svc.set_time(3.0);  // ignored by fed poses
  svc.skin();
  svc.finish();
  const auto want = clip_reference(crowdskin::Method::kDlb, c, 0, 0.7, root);
  EXPECT_LT(position_error(svc.vertices(0), svc.stream_floats(), want), 2e-4);
  EXPECT_LT(position_error(svc.vertices(1), svc.stream_floats(), want), 2e-4);
  // Matrices with a scale (the rigid shortcut does not apply: the scale split does), each joint
  // 1.25 times larger about the model origin.
  std::vector<float> scaled(c.joints.size() * 16);
  std::vector<glm::dmat4> want_scaled(c.joints.size());
  for (std::size_t j = 0; j < c.joints.size(); ++j) {
    const glm::dmat4 g = glm::scale(glm::dmat4(1.0), glm::dvec3(1.25)) * pose.model[std::size_t(c.joints[j].node)];
    for (int k = 0; k < 16; ++k) scaled[j * 16 + std::size_t(k)] = float(g[k / 4][k % 4]);
    want_scaled[j] = root * g * c.joints[j].inverse_bind;
  }
  svc.set_pose_matrices(1, scaled.data(), c.joints.size());
  svc.clear_pose(0);
  svc.skin();
  svc.finish();
  EXPECT_LT(position_error(svc.vertices(0), svc.stream_floats(), clip_reference(crowdskin::Method::kDlb, c, 1, 3.0, root)), 1e-4);
  EXPECT_LT(position_error(svc.vertices(1), svc.stream_floats(), reference_of(crowdskin::Method::kDlb, c, want_scaled)), 2e-4);
  // Bad spans.
  EXPECT_THROW(svc.set_pose_matrices(0, joints[0].matrix, joints.size() - 1, sizeof(Joint)), std::invalid_argument);
  EXPECT_THROW(svc.set_pose_matrices(0, joints[0].matrix, joints.size(), 32), std::invalid_argument);
  EXPECT_THROW(svc.set_pose_matrices(0, nullptr, joints.size()), std::invalid_argument);
  joints[3].matrix[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(svc.set_pose_matrices(0, joints[0].matrix, joints.size(), sizeof(Joint)), std::invalid_argument);
  joints[3].matrix[5] = 1;
  joints[3].matrix[3] = 0.5f;  // not affine
  EXPECT_THROW(svc.set_pose_matrices(0, joints[0].matrix, joints.size(), sizeof(Joint)), std::invalid_argument);
  for (int k = 3; k < 7; ++k) locals[20 + std::size_t(k)] = 0;  // joint 2: a zero quaternion
  EXPECT_THROW(svc.set_pose_locals(1, locals.data(), c.joints.size()), std::invalid_argument);
  EXPECT_THROW(svc.set_pose_locals(9, locals.data(), c.joints.size()), std::out_of_range);
}

namespace {
// The walker with a second, coarser mesh: its part's node named "..._LOD0", and a LOD 1 part (the
// first 3000 vertices and the triangles among them) under a node named "walker_LOD1".
cs::asset::Character two_lods() {
  auto c = walker();
  const cs::asset::Part p0 = c.parts.at(0);
  for (auto& n : c.nodes)
    if (n.source == p0.node) n.name += "_LOD0";
  cs::asset::Node lod1;
  lod1.name = "walker_LOD1";
  lod1.source = 10000;
  c.nodes.push_back(lod1);
  cs::asset::Part p1 = p0;
  p1.node = lod1.source;
  p1.vertex_offset = std::uint32_t(c.mesh.vertex_count());
  p1.vertex_count = 3000;
  p1.index_offset = std::uint32_t(c.indices.size());
  for (std::uint32_t v = 0; v < 3000; ++v) {
    c.mesh.positions.push_back(c.mesh.positions[v]);
    c.mesh.normals.push_back(c.mesh.normals[v]);
    if (c.has_tangents()) c.mesh.tangents.push_back(c.mesh.tangents[v]);
    c.mesh.influence_count.push_back(c.mesh.influence_count[v]);
    c.mesh.joints.push_back(c.mesh.joints[v]);
    c.mesh.weights.push_back(c.mesh.weights[v]);
  }
  for (std::size_t t = p0.index_offset; t + 2 < p0.index_offset + p0.index_count; t += 3)
    if (c.indices[t] < 3000 && c.indices[t + 1] < 3000 && c.indices[t + 2] < 3000)
      for (int k = 0; k < 3; ++k) c.indices.push_back(c.indices[t + std::size_t(k)] + p1.vertex_offset);
  p1.index_count = std::uint32_t(c.indices.size()) - p1.index_offset;
  c.parts.push_back(p1);
  return c;
}
}  // namespace

TEST(Lod, NamesFollowTheExportersSuffix) {
  EXPECT_EQ(cs::asset::lod_of_name("Body_LOD0"), 0);
  EXPECT_EQ(cs::asset::lod_of_name("hair.lod2"), 2);
  EXPECT_EQ(cs::asset::lod_of_name("Armor LOD10"), 10);
  EXPECT_EQ(cs::asset::lod_of_name("BodyLOD1"), 1);
  EXPECT_EQ(cs::asset::lod_of_name("LOD3"), 3);
  EXPECT_EQ(cs::asset::lod_of_name("Body"), -1);
  EXPECT_EQ(cs::asset::lod_of_name("BLOOD1"), -1);  // "LOD" inside a word
  EXPECT_EQ(cs::asset::lod_of_name("Body_LOD"), -1);
  const auto lods = cs::asset::split_lods(two_lods());
  ASSERT_EQ(lods.size(), 2u);
  EXPECT_EQ(lods[0].mesh.vertex_count(), walker().mesh.vertex_count());
  EXPECT_EQ(lods[1].mesh.vertex_count(), 3000u);
  EXPECT_EQ(cs::asset::split_lods(walker()).size(), 1u);
  auto gap = two_lods();
  gap.nodes.back().name = "walker_LOD2";
  EXPECT_THROW(cs::asset::split_lods(gap), std::invalid_argument);
  // Another skeleton is not a LOD of the walker.
  const auto tentacle = cs::asset::load_gltf(cs::asset::assets_dir() + "/tentacle8.glb");
  try {
    cs::asset::with_mesh_of(walker(), tentacle);
    ADD_FAILURE() << "the tentacle was taken as a LOD of the walker";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tentacle8.glb"), std::string::npos) << e.what();
  }
}

// Instances take the LOD of their distance from the camera, switch when it moves, and each output
// equals the reference skinning of its LOD's mesh; a pinned instance stays.
TEST(Lod, InstancesSwitchWithTheCamera) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto lods = cs::asset::split_lods(two_lods());
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, two_lods());
  ASSERT_EQ(svc.lod_count(ch), 2u);
  EXPECT_EQ(svc.vertex_count(ch, 1), 3000u);
  for (int i = 0; i < 10; ++i) {
    crowdskin::InstanceDesc d;
    d.character = ch;
    d.time_offset = 0.1 * i;
    d.root = crowdskin::Mat4::translation(i, 0, 0);
    svc.add_instance(d);
  }
  svc.set_lod_distances(ch, {4.5});
  svc.set_lod(9, 0);
  auto check = [&](double t, double camera_x) {
    svc.set_camera(camera_x, 0, 0);
    svc.set_time(t);
    svc.skin();
    svc.finish();
    for (int i = 0; i < 10; ++i) {
      const int want_lod = i == 9 ? 0 : (std::abs(i - camera_x) < 4.5 ? 0 : 1);
      EXPECT_EQ(svc.lod(i), want_lod) << "instance " << i << " camera at " << camera_x;
      const auto& mesh = lods[std::size_t(want_lod)];
      const auto want = clip_reference(crowdskin::Method::kDlb, mesh, 0, 0.1 * i + t, glm::translate(glm::dmat4(1.0), glm::dvec3(i, 0, 0)));
      EXPECT_LT(position_error(svc.vertices(i), svc.stream_floats(), want), 1e-4) << "instance " << i << " camera at " << camera_x;
    }
  };
  check(0.2, 0.0);
  check(0.5, 9.0);
  int lod1_rows = 0;
  for (const auto& o : svc.outputs())
    if (o.lod == 1) lod1_rows += int(o.skinned.size());
  EXPECT_EQ(lod1_rows, 5);  // instances 0..4, 4.5 or more from the camera at x = 9
  EXPECT_THROW(svc.set_lod_distances(ch, {}), std::invalid_argument);
  EXPECT_THROW(svc.set_lod_distances(ch, {-1.0}), std::invalid_argument);
  EXPECT_THROW(svc.set_lod(0, 2), std::invalid_argument);
  EXPECT_THROW(svc.set_camera(std::numeric_limits<double>::quiet_NaN(), 0, 0), std::invalid_argument);
  EXPECT_THROW(svc.add_character(std::vector<std::string>{}), std::invalid_argument);
  EXPECT_THROW(svc.add_character(std::vector<std::string>{cs::asset::default_model_path(), cs::asset::assets_dir() + "/tentacle8.glb"}),
               std::invalid_argument);
  const int two_files = svc.add_character(std::vector<std::string>{cs::asset::default_model_path(), cs::asset::default_model_path()});
  EXPECT_EQ(svc.lod_count(two_files), 2u);
}

// Each character skins with its own method in one frame.
TEST(Service, AMethodPerCharacter) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto& c = walker();
  crowdskin::Service svc;
  const int a = crowdskin::add_character(svc, c), b = crowdskin::add_character(svc, c);
  svc.set_method(a, crowdskin::Method::kLbs);
  EXPECT_EQ(svc.method(b), crowdskin::Method::kDlb);
  crowdskin::InstanceDesc d;
  d.character = a;
  svc.add_instance(d);
  d.character = b;
  svc.add_instance(d);
  svc.set_time(0.4);
  svc.skin();
  svc.finish();
  EXPECT_LT(position_error(svc.vertices(0), 6, clip_reference(crowdskin::Method::kLbs, c, 0, 0.4, glm::dmat4(1.0))), 1e-4);
  EXPECT_LT(position_error(svc.vertices(1), 6, clip_reference(crowdskin::Method::kDlb, c, 0, 0.4, glm::dmat4(1.0))), 1e-4);
  // LBS and DLB differ on this rig (the candy-wrapper joints), so the check tells them apart.
  EXPECT_GT(position_error(svc.vertices(0), 6, clip_reference(crowdskin::Method::kDlb, c, 0, 0.4, glm::dmat4(1.0))), 1e-4);
  EXPECT_THROW(svc.set_method(5, crowdskin::Method::kLbs), std::invalid_argument);
}

namespace {
// The largest distance of instance id's positions from the reference of its description (its clip).
double desc_error(crowdskin::Service& svc, int id, const cs::asset::Character& c, const crowdskin::InstanceDesc& d, double t,
                  crowdskin::Method m) {
  cs::anim::InstanceSpec s;
  s.clip = c.clips.empty() ? -1 : d.clip;
  s.time_offset = d.time_offset;
  s.speed = d.speed;
  s.root = crowdskin::to_glm(d.root);
  const auto want = cs::skin::reference_skin(m, cs::ref::to_ref_mesh(c), cs::anim::instance_palette(c, s, t, m));
  return position_error(svc.vertices(id), svc.stream_floats(), want);
}
}  // namespace

// Batches of 1, 3, 15 and 17 instances (16 + 1 with max_batch 16): the small-batch kernel for 1 and
// 3 and the 17th, the 16-lane one for 15 and 16; every instance equal to the reference, LBS and DLB.
TEST(SmallBatch, ServiceBatchesOfOneThreeFifteenSeventeen) {
  CROWDSKIN_REQUIRE_OPENCL();
  for (const auto m : {crowdskin::Method::kLbs, crowdskin::Method::kDlb})
    for (const int n : {1, 3, 15, 17}) {
      crowdskin::ServiceOptions o;
      o.max_batch = 16;
      crowdskin::Service svc(o);
      const int ch = crowdskin::add_character(svc, walker());
      svc.set_method(ch, m);
      for (int i = 0; i < n; ++i) svc.add_instance(member(ch, i));
      svc.set_time(0.45);
      svc.skin();
      svc.finish();
      for (int i = 0; i < n; ++i)
        EXPECT_LT(desc_error(svc, i, walker(), member(ch, i), 0.45, m), 1e-4) << crowdskin::to_string(m) << " n=" << n << " instance " << i;
    }
}

// A mixed crowd: characters of 4 and 8 influences and a scaled rig (a scale path, which has no
// small-batch kernel), 2 to 5 instances each, the last with LBS; all in one frame, each equal to its
// reference.
TEST(SmallBatch, MixedCrowd) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::vector<cs::asset::Character> chars = {walker(), cs::asset::load_gltf(cs::asset::assets_dir() + "/tentacle8.glb"),
                                                   cs::asset::load_gltf(cs::asset::assets_dir() + "/scaled_arm.glb"), walker()};
  crowdskin::Service svc;
  std::vector<std::pair<int, crowdskin::InstanceDesc>> made;  // (character index, description)
  for (std::size_t k = 0; k < chars.size(); ++k) {
    const int ch = crowdskin::add_character(svc, chars[k]);
    for (int i = 0; i < int(k) + 2; ++i) {
      crowdskin::InstanceDesc d;
      d.character = ch;
      d.time_offset = 0.2 * i;
      d.root = crowdskin::Mat4::translation(3.0 * double(k), 0, i);
      svc.add_instance(d);
      made.emplace_back(int(k), d);
    }
  }
  svc.set_method(3, crowdskin::Method::kLbs);  // the last character with LBS, the others with DLB
  svc.set_time(0.8);
  svc.skin();
  svc.finish();
  for (std::size_t id = 0; id < made.size(); ++id) {
    const auto& [k, d] = made[id];
    const auto m = k == 3 ? crowdskin::Method::kLbs : crowdskin::Method::kDlb;
    const double size = k == 2 ? 100.0 : 1.0;  // scaled_arm is centimetre-scale
    EXPECT_LT(desc_error(svc, int(id), chars[std::size_t(k)], d, 0.8, m), 1e-4 * size) << "character " << k << " instance " << id;
  }
}
