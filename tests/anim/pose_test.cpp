// Palettes for the kernels: strides, signs, two-phase decomposition on real characters.
#include "anim/pose.h"
#include "app/workload.h"
#include "asset/generate.h"
#include "asset/synthetic.h"
#include "asset/gltf_import.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include "support/random.h"
#include "support/shared_assets.h"

#include <glm/gtc/matrix_transform.hpp>
#include <algorithm>
#include <gtest/gtest.h>

using namespace cs;

namespace {
const asset::Character& walker() {
  static const auto c = asset::load_gltf(asset::default_model_path());
  return c;
}
// c with a node inserted between joint `joint`'s node and its parent node, carrying `t`: that joint's
// relative pose is then the product of two locals.
asset::Character with_node_above(asset::Character c, std::size_t joint, const anim::Trs& t) {
  const int at = c.joints[joint].node;  // the new node's index; this node and every later one move up by one
  auto shift = [&](int& n) {
    if (n >= at) ++n;
  };
  for (auto& nd : c.nodes) shift(nd.parent);
  for (auto& jt : c.joints) shift(jt.node);
  for (auto& cl : c.clips)
    for (auto& ch : cl.channels) shift(ch.node);
  asset::Node x;
  x.name = "inserted";
  x.parent = c.nodes[std::size_t(at)].parent;
  x.rest = t;
  c.nodes.insert(c.nodes.begin() + at, x);
  c.nodes[std::size_t(at) + 1].parent = at;
  return c;
}
dq::dualquatd read_dq(const float* p) {
  return dq::dualquatd(dq::Quat<double>(p[3], p[0], p[1], p[2]), dq::Quat<double>(p[7], p[4], p[5], p[6]));
}
}  // namespace

TEST(Palette, LbsRowsWithStride) {
  const auto pose = anim::evaluate(walker(), 0, 0.3, anim::Wrap::kLoop);
  const std::size_t stride = 16;  // padded rows
  std::vector<float> buf(pose.skinning.size() * stride, -7.f);
  anim::write_lbs_palette(pose.skinning, buf.data(), stride);
  for (std::size_t j = 0; j < pose.skinning.size(); ++j) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) EXPECT_FLOAT_EQ(buf[j * stride + std::size_t(r * 4 + c)], float(pose.skinning[j][c][r]));
    for (std::size_t pad = 12; pad < stride; ++pad) EXPECT_EQ(buf[j * stride + pad], -7.f);  // padding untouched
  }
}

TEST(Palette, DualQuaternionsSignedAgainstTheParent) {
  const auto& c = walker();
  for (double t : {0.0, 0.25, 0.5, 0.9}) {
    const auto pose = anim::evaluate(c, 0, t, anim::Wrap::kLoop);
    std::vector<float> buf(pose.skinning.size() * 8);
    anim::write_dq_palette(c, pose.skinning, true, buf.data(), 8);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      const auto q = read_dq(&buf[j * 8]);
      EXPECT_TRUE(dq::is_unit(q, 1e-6));
      EXPECT_LT(glm::length(glm::dvec3(dq::to_matrix(q)[3]) - glm::dvec3(pose.skinning[j][3])), 1e-5);
      const int p = c.joints[j].parent;
      if (p >= 0) {
        EXPECT_GE(dq::dot4(read_dq(&buf[std::size_t(p) * 8]).real, q.real), 0.0) << "joint " << j;
      }
    }
  }
}

// Without scales, two-phase is plain DLB: C' = I and C'' = C.
TEST(Palette, TwoPhaseOnARigidCharacterIsDlb) {
  const auto& c = walker();
  for (double t : {0.0, 0.4, 0.8}) {
    const auto pose = anim::evaluate(c, 0, t, anim::Wrap::kLoop);
    const auto tp = anim::two_phase(c, pose.model);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      double e = 0;
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 3; ++r) e = std::max(e, std::abs(tp.scale[j][col][r] - (col == r ? 1.0 : 0.0)));
      EXPECT_LT(e, 1e-9);
      const glm::dmat4 m = dq::to_matrix(tp.rigid[j]);
      double f = 0;
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 3; ++r) f = std::max(f, std::abs(m[col][r] - pose.skinning[j][col][r]));
      EXPECT_LT(f, 1e-9);
    }
  }
}

// A proportion scale S on one joint at the rest pose scales the vertices bound only to it about that
// joint's bind frame: C' = A S A^-1, C'' = I.
TEST(Palette, ProportionScaleIsLocalToTheJoint) {
  const auto& c = walker();
  const auto pose = anim::evaluate(c, -1, 0.0, anim::Wrap::kClamp);
  std::vector<glm::dmat3> s(c.joints.size(), glm::dmat3(1.0));
  const std::size_t j = 10;
  s[j] = glm::dmat3(glm::dvec3(1.5, 0, 0), glm::dvec3(0, 0.8, 0), glm::dvec3(0, 0, 1.2));
  anim::PaletteOptions opt;
  opt.proportion_scale = s;
  const auto tp = anim::two_phase(c, pose.model, opt);
  const glm::dmat4 a = glm::inverse(c.joints[j].inverse_bind);
  const glm::dmat4 want = a * glm::dmat4(s[j]) * glm::inverse(a);
  for (int col = 0; col < 4; ++col)
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(tp.scale[j][col][r], want[col][r], 1e-9);
  // The children are not scaled, only moved (their bones elongated by S_j).
  for (std::size_t k = 0; k < c.joints.size(); ++k)
    if (c.joints[k].parent == int(j)) {
      const glm::dmat3 lin(tp.scale[k]);
      EXPECT_NEAR(glm::determinant(lin), 1.0, 1e-9) << "child " << k;
    }
}

// The scaled arm: at the rest pose two-phase reproduces the rest mesh (the bind scale is not
// applied twice); while flexing, the result stays finite and rigid-ish where weights are 1.
TEST(Palette, TwoPhaseOnTheScaledArm) {
  const auto c = asset::load_gltf(asset::assets_dir() + "/scaled_arm.glb");
  const auto mesh = ref::to_ref_mesh(c);
  const auto rest = anim::evaluate(c, -1, 0.0, anim::Wrap::kClamp);
  auto tp = anim::two_phase(c, rest.model);
  auto s = ref::skin_two_phase(mesh, tp.scale, tp.rigid);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_LT(glm::length(s.positions[v] - mesh.positions[v]), 1e-6);
  const auto flex = anim::evaluate(c, 0, 0.5, anim::Wrap::kClamp);
  tp = anim::two_phase(c, flex.model);
  s = ref::skin_two_phase(mesh, tp.scale, tp.rigid);
  EXPECT_EQ(ref::count_non_finite(s), 0u);
  const auto lbs = ref::skin_lbs(mesh, flex.skinning);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    if (mesh.influences[v].count == 1 && mesh.influences[v].joint[0] == 0) {  // upper arm: does not move
      EXPECT_LT(glm::length(s.positions[v] - lbs.positions[v]), 1e-6);
    }
}

// The DLB palettes' dual quaternion path (anim::rigid_dq_skinning, taken by app::instance_palette
// when given the bind) against the matrix path (rigid_part of G IBM, taken without it): the same
// palette up to the rounding of the float inverse binds, for resting, animated and placed instances;
// a scaled placement falls back to the matrix path.
TEST(Palette, DualQuaternionPathMatchesTheMatrixPath) {
  std::vector<std::pair<std::string, asset::Character>> chars;
  chars.emplace_back("crowd_walker", walker());
  chars.emplace_back("synthetic", asset::make_synthetic(500, 54, 4));
  if (test::have_shared_gltf()) {
    chars.emplace_back("CesiumMan", asset::load_gltf(test::shared("CesiumMan/glTF-Binary/CesiumMan.glb")));
    chars.emplace_back("RiggedFigure", asset::load_gltf(test::shared("RiggedFigure/glTF-Binary/RiggedFigure.glb")));
  } else {
    std::printf("SKIPPED (part): shared glTF models not found at %s\n", test::shared_gltf_dir().c_str());
  }
  for (const auto& [name, c] : chars) {
    const auto bind = anim::two_phase_bind(c);
    // Inverse binds that are not rigid (RiggedFigure's carry a scale) leave inverse_bind_rigid empty.
    if (name == "crowd_walker" || name == "synthetic") {
      EXPECT_EQ(bind.inverse_bind_rigid.size(), c.joints.size()) << name;
    }
    std::vector<app::InstanceSpec> specs(3);
    specs[1].clip = specs[2].clip = c.clips.empty() ? -1 : 0;
    specs[2].time_offset = 0.37;
    specs[2].root = glm::rotate(glm::translate(glm::dmat4(1.0), glm::dvec3(3, 0, -2)), 1.1, glm::dvec3(0, 1, 0));
    for (const auto& spec : specs) {
      for (cs::cl::Method m : {cs::cl::Method::kDlb, cs::cl::Method::kDlbPrecomputed}) {
        for (double t : {0.0, 0.45}) {
          std::vector<dq::dualquatd> fast;
          // Where a node carries a scale the dual quaternion path refuses and the matrix path gives the
          // palette, exactly.
          const bool rigid = anim::rigid_dq_skinning(c, anim::sample_locals(c, spec.clip, spec.time(t), spec.wrap),
                                                     bind.inverse_bind_rigid, dq::to_rigid(*dq::from_rigid_matrix(spec.root).dq), fast);
          if (name == "crowd_walker" || name == "synthetic") {
            EXPECT_TRUE(rigid) << name;
          }
          const auto a = app::instance_palette(c, spec, t, m, &bind), b = app::instance_palette(c, spec, t, m, nullptr);
          ASSERT_EQ(a.dqs.size(), b.dqs.size());
          for (std::size_t j = 0; j < a.dqs.size(); ++j) {
            double e = 0;
            for (int k = 0; k < 4; ++k) e = std::max({e, std::abs(a.dqs[j].real[k] - b.dqs[j].real[k]), std::abs(a.dqs[j].dual[k] - b.dqs[j].dual[k])});
            EXPECT_LE(e, rigid ? 1e-6 : 0.0) << name << " joint " << j << " method " << cs::cl::method_name(m) << " t " << t;
            EXPECT_GE(a.dqs[j].real.w, m == cs::cl::Method::kDlb ? 0.0 : -1.0);
          }
        }
      }
    }
    // A placement with scale is not rigid: the matrix path, exactly.
    app::InstanceSpec scaled = specs[1];
    scaled.root = glm::scale(glm::dmat4(1.0), glm::dvec3(2.0));
    const auto a = app::instance_palette(c, scaled, 0.2, cs::cl::Method::kDlb, &bind), b = app::instance_palette(c, scaled, 0.2, cs::cl::Method::kDlb, nullptr);
    for (std::size_t j = 0; j < a.dqs.size(); ++j) EXPECT_EQ(a.dqs[j], b.dqs[j]) << name;
  }
}

// Local scales that are not 1 leave the dual quaternion path (the caller takes the matrix path).
TEST(Palette, DualQuaternionPathRefusesScaledLocals) {
  const auto& c = walker();
  const auto bind = anim::two_phase_bind(c);
  auto locals = anim::sample_locals(c, 0, 0.3, anim::Wrap::kLoop);
  std::vector<dq::dualquatd> out;
  EXPECT_TRUE(anim::rigid_dq_skinning(c, locals, bind.inverse_bind_rigid, {}, out));
  locals[locals.size() / 2].scale = glm::dvec3(1.0, 1.0, 1.0001);
  EXPECT_FALSE(anim::rigid_dq_skinning(c, locals, bind.inverse_bind_rigid, {}, out));
  EXPECT_FALSE(anim::rigid_dq_skinning(c, anim::sample_locals(c, 0, 0.3, anim::Wrap::kLoop), {}, {}, out));
}

// Two-phase palettes from the locals (the Service's path: each relative pose the product of the
// locals between a joint and its parent joint, a single local's TRS taken as it is) against the split
// of the model matrices (F_p^-1 F_j): the same palettes on real and generated characters, at rest and
// animated, with proportion scales, a placement with scale, a node between a joint and its parent, and
// a negative local scale (which leaves the TRS shortcut). Through app::instance_palette too, with the
// bind (the locals) and without (the model split).
TEST(Palette, TwoPhaseFromLocalsMatchesTheModelSplit) {
  std::vector<std::pair<std::string, asset::Character>> chars;
  chars.emplace_back("crowd_walker", walker());
  chars.emplace_back("scaled_arm", asset::load_gltf(asset::assets_dir() + "/scaled_arm.glb"));
  chars.emplace_back("synthetic", asset::make_synthetic(500, 54, 4));
  anim::Trs between;
  between.rotation = glm::angleAxis(0.6, glm::normalize(glm::dvec3(1, 2, 0.5)));
  between.translation = glm::dvec3(0.1, -0.2, 0.3);
  between.scale = glm::dvec3(1.2, 0.9, 1.1);
  const std::size_t inserted_above = 5;
  chars.emplace_back("walker with a node above joint 5", with_node_above(walker(), inserted_above, between));
  if (test::have_shared_gltf()) {
    chars.emplace_back("CesiumMan", asset::load_gltf(test::shared("CesiumMan/glTF-Binary/CesiumMan.glb")));
    chars.emplace_back("RiggedFigure", asset::load_gltf(test::shared("RiggedFigure/glTF-Binary/RiggedFigure.glb")));
  } else {
    std::printf("SKIPPED (part): shared glTF models not found at %s\n", test::shared_gltf_dir().c_str());
  }
  const glm::dmat4 placed = glm::scale(glm::rotate(glm::translate(glm::dmat4(1.0), glm::dvec3(3, 0, -2)), 1.1, glm::dvec3(0, 1, 0)),
                                       glm::dvec3(1.3, 0.8, 1.1));
  for (const auto& [name, c] : chars) {
    const auto bind = anim::two_phase_bind(c);
    ASSERT_EQ(bind.relative_begin.size(), c.joints.size() + 1) << name;
    for (std::size_t k = 0; k < c.joints.size(); ++k) {
      const std::size_t count = bind.relative_begin[k + 1] - bind.relative_begin[k];
      const bool inserted = name.find("node above") != std::string::npos && bind.order[k] == inserted_above;
      if (bind.parents[k] >= 0) {  // a root joint's path starts at the top: any length
        EXPECT_EQ(count, inserted ? 2u : 1u) << name << " joint " << bind.order[k];
      }
      EXPECT_EQ(bind.relative_nodes[bind.relative_begin[k + 1] - 1], c.joints[bind.order[k]].node) << name;
    }
    auto specs = app::varied_instances(c, 3, 11, true, true);  // proportion scales on a third of the joints
    specs[0].clip = -1;
    specs[0].proportion.clear();
    specs[2].root = placed;
    for (const auto& spec : specs)
      for (double t : {0.0, 0.45})
        for (bool negative : {false, true}) {
          auto locals = anim::sample_locals(c, spec.clip, spec.time(t), spec.wrap);
          if (negative) locals[std::size_t(c.joints[c.joints.size() / 2].node)].scale.y *= -1.0;
          std::vector<glm::dmat4> model(c.nodes.size());
          anim::local_to_model(c, locals, model);
          for (auto& m : model) m = spec.root * m;
          anim::PaletteOptions opt;
          opt.proportion_scale = spec.proportion;
          const anim::TwoPhase want = anim::two_phase(c, model, opt, &bind);
          anim::TwoPhase got;
          anim::two_phase(c, locals, spec.root, opt, bind, got);
          ASSERT_EQ(got.scale.size(), c.joints.size());
          for (std::size_t j = 0; j < c.joints.size(); ++j) {
            EXPECT_LT(test::mat_distance(got.scale[j], want.scale[j]), 1e-9) << name << " joint " << j << " t " << t;
            EXPECT_LT(test::dq_distance_signless(got.rigid[j], want.rigid[j]), 1e-9) << name << " joint " << j << " t " << t;
          }
          if (negative) continue;
          const auto a = app::instance_palette(c, spec, t, cs::cl::Method::kDlbScale, &bind);
          const auto b = app::instance_palette(c, spec, t, cs::cl::Method::kDlbScale, nullptr);
          for (std::size_t j = 0; j < c.joints.size(); ++j) {
            EXPECT_LT(test::mat_distance(a.matrices[j], b.matrices[j]), 1e-9) << name << " joint " << j;
            EXPECT_LT(test::dq_distance(a.dqs[j], b.dqs[j]), 1e-9) << name << " joint " << j;  // signs chosen alike
          }
        }
  }
  // Bad input, named: a bind of another character, model matrices or locals of another size, a parent
  // joint that is not an ancestor.
  anim::TwoPhase out;
  const auto& c = walker();
  const auto bind = anim::two_phase_bind(c);
  auto locals = anim::sample_locals(c, 0, 0.1, anim::Wrap::kLoop);
  EXPECT_THROW(anim::two_phase(c, locals, glm::dmat4(1.0), {}, anim::TwoPhaseBind{}, out), std::invalid_argument);
  std::vector<glm::dmat4> model(c.nodes.size());
  anim::local_to_model(c, locals, model);
  model.pop_back();
  EXPECT_THROW(anim::two_phase(c, model, {}, &bind), std::invalid_argument);
  locals.pop_back();
  EXPECT_THROW(anim::two_phase(c, locals, glm::dmat4(1.0), {}, bind, out), std::invalid_argument);
  asset::Character bad = c;
  std::size_t leaf = 0;  // a joint that is no other joint's parent, made the parent of joint 1
  for (std::size_t j = 0; j < bad.joints.size(); ++j)
    if (std::none_of(bad.joints.begin(), bad.joints.end(), [&](const asset::Joint& x) { return x.parent == int(j); })) leaf = j;
  ASSERT_GT(leaf, 1u);
  bad.joints[1].parent = int(leaf);
  try {
    anim::two_phase_bind(bad);
    FAIL() << "a parent joint that is not an ancestor must be rejected";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("crowd_walker.glb: joint 1: its parent joint " + std::to_string(leaf) + " is not an ancestor"),
              std::string::npos)
        << e.what();
  }
}

// A mirrored node (negative scale, in the bind pose as in the animation) splits into a rotation and a
// negative scale, not a reflection: on a rig that is otherwise rigid, two-phase gives the mirrored
// joint what DLB of its skinning matrix gives (C' = I, C'' = C), animated. A reflection taken for a
// rotation gives a meaningless quaternion there. (Its descendants differ: glTF propagates the mirror
// to them, the paper's local S_j does not, as for any non-uniform scale.)
TEST(Palette, TwoPhaseWithAMirroredNodeIsDlb) {
  asset::Character c = walker();
  const std::size_t mirrored = std::size_t(c.joints[12].node);
  c.nodes[mirrored].rest.scale = glm::dvec3(1.0, -1.0, 1.0);
  for (auto& cl : c.clips)  // keep the mirror while animated
    cl.channels.erase(std::remove_if(cl.channels.begin(), cl.channels.end(),
                                     [&](const anim::Channel& ch) { return ch.node == int(mirrored) && ch.path == anim::Path::kScale; }),
                      cl.channels.end());
  const auto rest = anim::evaluate(c, -1, 0.0, anim::Wrap::kClamp);
  for (std::size_t j = 0; j < c.joints.size(); ++j) c.joints[j].inverse_bind = glm::inverse(rest.model[std::size_t(c.joints[j].node)]);
  const auto bind = anim::two_phase_bind(c);
  auto below_mirror = [&](std::size_t j) {
    for (int p = c.joints[j].parent; p >= 0; p = c.joints[std::size_t(p)].parent)
      if (p == 12) return true;
    return false;
  };
  for (double t : {0.2, 0.7}) {
    const auto pose = anim::evaluate(c, 0, t, anim::Wrap::kLoop);
    anim::TwoPhase from_locals;
    anim::two_phase(c, pose.locals, glm::dmat4(1.0), {}, bind, from_locals);
    for (const anim::TwoPhase& tp : {anim::two_phase(c, pose.model, {}, &bind), from_locals})
      for (std::size_t j = 0; j < c.joints.size(); ++j) {
        if (below_mirror(j)) continue;
        EXPECT_LT(test::mat_distance(tp.scale[j], glm::dmat4(1.0)), 1e-9) << "joint " << j << " t " << t;
        EXPECT_LT(test::mat_distance(dq::to_matrix(tp.rigid[j]), pose.skinning[j]), 1e-9) << "joint " << j << " t " << t;
      }
  }
}

// The bind's sign pass is dq::sign_against_parent, on characters whose joint list is and is not in
// node order (the bind walks parents first whatever the list order), with random signs in.
TEST(Palette, BindSignPassMatchesTheGenericOne) {
  std::vector<std::pair<std::string, asset::Character>> chars;
  chars.emplace_back("crowd_walker", walker());
  chars.emplace_back("synthetic", asset::make_synthetic(50, 54, 4));
  asset::Character reversed = walker();  // the joint list backwards: children before their parents
  std::reverse(reversed.joints.begin(), reversed.joints.end());
  const int n = int(reversed.joints.size());
  for (auto& jt : reversed.joints)
    if (jt.parent >= 0) jt.parent = n - 1 - jt.parent;
  chars.emplace_back("walker, joints reversed", reversed);
  test::Rng rng(7);
  for (const auto& [name, c] : chars) {
    const auto bind = anim::two_phase_bind(c);
    std::vector<int> parents;
    for (const auto& jt : c.joints) parents.push_back(jt.parent);
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<dq::dualquatd> a(c.joints.size());
      for (auto& q : a) q = rng.rigid();
      auto b = a;
      ASSERT_TRUE(anim::sign_against_parent(bind, a)) << name;
      ASSERT_TRUE(dq::sign_against_parent<double>(parents, b)) << name;
      for (std::size_t j = 0; j < a.size(); ++j) {
        EXPECT_EQ(a[j], b[j]) << name << " joint " << j;
        if (parents[j] >= 0) {
          EXPECT_GE(dq::dot4(a[std::size_t(parents[j])].real, a[j].real), 0.0) << name << " joint " << j;
        }
      }
    }
  }
  std::vector<dq::dualquatd> short_palette(3);
  EXPECT_FALSE(anim::sign_against_parent(anim::two_phase_bind(walker()), short_palette));
}
