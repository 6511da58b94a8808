// Palettes for the kernels: strides, signs, two-phase decomposition on real characters.
#include "anim/pose.h"
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/synthetic.h"
#include "asset/gltf_import.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include "support/random.h"
#include "support/shared_assets.h"
#include "skin/reference.h"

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
asset::Character with_node_above(asset::Character c, std::size_t joint, const asset::Trs& t) {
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
}  // namespace

// dlb-precomputed's palettes: unit dual quaternions, each signed against its parent joint (end of
// Section 4.1), the rotation of the skinning matrix.
TEST(Palette, DualQuaternionsSignedAgainstTheParent) {
  const auto& c = walker();
  const auto bind = anim::two_phase_bind(c);
  anim::InstanceSpec spec;
  spec.clip = 0;
  for (double t : {0.0, 0.25, 0.5, 0.9}) {
    const auto pose = anim::evaluate(c, 0, t, asset::Wrap::kLoop);
    const auto p = anim::instance_palette(c, spec, t, cs::skin::Method::kDlbPrecomputed, &bind);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      const auto& q = p.dqs[j];
      EXPECT_TRUE(dq::is_unit(q, 1e-6));
      EXPECT_LT(test::mat_distance(dq::to_matrix(q), pose.skinning[j]), 1e-5) << "joint " << j;
      const int parent = c.joints[j].parent;
      if (parent >= 0) {
        EXPECT_GE(dq::dot4(p.dqs[std::size_t(parent)].real, q.real), 0.0) << "joint " << j;
      }
    }
  }
}

// Without scales or proportions, two-phase is plain DLB: the scale phases are I and the rigid parts
// the skinning matrices.
TEST(Palette, TwoPhaseOnARigidCharacterIsDlb) {
  const auto& c = walker();
  anim::InstanceSpec spec;
  spec.clip = 0;
  for (double t : {0.0, 0.4, 0.8}) {
    const auto pose = anim::evaluate(c, 0, t, asset::Wrap::kLoop);
    const auto p = anim::instance_palette(c, spec, t, cs::skin::Method::kDlbScale);
    ASSERT_EQ(p.path, skin::ScalePath::kGeneral);
    for (std::size_t j = 0; j < c.joints.size(); ++j) {
      EXPECT_LT(test::mat_distance(p.matrices[j], glm::dmat4(1.0)), 1e-9) << "joint " << j;
      EXPECT_LT(test::mat_distance(dq::to_matrix(p.dqs[j]), pose.skinning[j]), 1e-9) << "joint " << j;
    }
  }
}

// A proportion S on one joint at the rest pose scales the vertices bound only to it about that
// joint's bind frame: phase one is A S A^-1, the rigid part I. Its children are moved (their bones
// elongated), not scaled.
TEST(Palette, ProportionScaleIsLocalToTheJoint) {
  const auto& c = walker();
  anim::InstanceSpec spec;
  spec.clip = -1;
  spec.proportion.assign(c.joints.size(), glm::dmat3(1.0));
  const std::size_t j = 10;
  spec.proportion[j] = glm::dmat3(glm::dvec3(1.5, 0, 0), glm::dvec3(0, 0.8, 0), glm::dvec3(0, 0, 1.2));
  const auto p = anim::instance_palette(c, spec, 0.0, cs::skin::Method::kDlbScale);
  const glm::dmat4 a = glm::inverse(c.joints[j].inverse_bind);
  EXPECT_LT(test::mat_distance(p.matrices[j], a * glm::dmat4(spec.proportion[j]) * glm::inverse(a)), 1e-6);
  EXPECT_LT(test::mat_distance(dq::to_matrix(p.dqs[j]), glm::dmat4(1.0)), 1e-6);  // the rest pose against the float inverse binds
  int children = 0;
  for (std::size_t k = 0; k < c.joints.size(); ++k)
    if (c.joints[k].parent == int(j)) {
      ++children;
      EXPECT_NEAR(glm::determinant(glm::dmat3(p.matrices[k])), 1.0, 1e-9) << "child " << k;
      EXPECT_GT(glm::length(glm::dvec3(p.matrices[k][3])), 1e-3) << "child " << k << " is moved";
    }
  EXPECT_GT(children, 0);
}

// The scaled arm (rest and animated non-uniform scale): at the rest pose dlb-scale reproduces the rest
// mesh; flexing, its output is finite and the upper arm's rigid vertices are where LBS puts them.
TEST(Palette, TwoPhaseOnTheScaledArm) {
  const auto c = asset::load_gltf(asset::assets_dir() + "/scaled_arm.glb");
  const auto mesh = ref::to_ref_mesh(c);
  anim::InstanceSpec spec;
  spec.clip = -1;
  auto s = skin::reference_skin(cs::skin::Method::kDlbScale, mesh, anim::instance_palette(c, spec, 0.0, cs::skin::Method::kDlbScale));
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) ASSERT_LT(glm::length(s.positions[v] - mesh.positions[v]), 1e-6);
  spec.clip = 0;
  spec.wrap = asset::Wrap::kClamp;
  s = skin::reference_skin(cs::skin::Method::kDlbScale, mesh, anim::instance_palette(c, spec, 0.5, cs::skin::Method::kDlbScale));
  EXPECT_EQ(ref::count_non_finite(s), 0u);
  const auto flex = anim::evaluate(c, 0, 0.5, asset::Wrap::kClamp);
  const auto lbs = ref::skin_lbs(mesh, flex.skinning);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    if (mesh.influences[v].count == 1) {
      EXPECT_LT(glm::length(s.positions[v] - lbs.positions[v]), 1e-9) << "vertex " << v;
    }
}

// The DLB palettes' dual quaternion path (anim::rigid_dq_skinning, taken by anim::instance_palette
// when given the bind) against the matrix path (the split of G IBM, taken without it): the same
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
    std::vector<anim::InstanceSpec> specs(3);
    specs[1].clip = specs[2].clip = c.clips.empty() ? -1 : 0;
    specs[2].time_offset = 0.37;
    specs[2].root = glm::rotate(glm::translate(glm::dmat4(1.0), glm::dvec3(3, 0, -2)), 1.1, glm::dvec3(0, 1, 0));
    for (const auto& spec : specs) {
      for (cs::skin::Method m : {cs::skin::Method::kDlb, cs::skin::Method::kDlbPrecomputed}) {
        for (double t : {0.0, 0.45}) {
          std::vector<dq::dualquatd> fast;
          // Where a node carries a scale the dual quaternion path refuses and the matrix path gives the
          // palette, exactly.
          const bool rigid = anim::rigid_dq_skinning(c, anim::sample_locals(c, spec.clip, spec.time(t), spec.wrap),
                                                     bind.inverse_bind_rigid, dq::to_rigid(*dq::from_rigid_matrix(spec.root).dq), fast);
          if (name == "crowd_walker" || name == "synthetic") {
            EXPECT_TRUE(rigid) << name;
          }
          const auto a = anim::instance_palette(c, spec, t, m, &bind), b = anim::instance_palette(c, spec, t, m, nullptr);
          ASSERT_EQ(a.dqs.size(), b.dqs.size());
          for (std::size_t j = 0; j < a.dqs.size(); ++j) {
            double e = 0;
            for (int k = 0; k < 4; ++k) e = std::max({e, std::abs(a.dqs[j].real[k] - b.dqs[j].real[k]), std::abs(a.dqs[j].dual[k] - b.dqs[j].dual[k])});
            EXPECT_LE(e, rigid ? 1e-6 : 0.0) << name << " joint " << j << " method " << cs::skin::method_name(m) << " t " << t;
            EXPECT_GE(a.dqs[j].real.w, m == cs::skin::Method::kDlb ? 0.0 : -1.0);
          }
        }
      }
    }
    // A placement with scale is not rigid: the matrix path, exactly.
    anim::InstanceSpec scaled = specs[1];
    scaled.root = glm::scale(glm::dmat4(1.0), glm::dvec3(2.0));
    const auto a = anim::instance_palette(c, scaled, 0.2, cs::skin::Method::kDlb, &bind), b = anim::instance_palette(c, scaled, 0.2, cs::skin::Method::kDlb, nullptr);
    for (std::size_t j = 0; j < a.dqs.size(); ++j) EXPECT_EQ(a.dqs[j], b.dqs[j]) << name;
  }
}

// Local scales that are not 1 leave the dual quaternion path (the caller takes the matrix path).
TEST(Palette, DualQuaternionPathRefusesScaledLocals) {
  const auto& c = walker();
  const auto bind = anim::two_phase_bind(c);
  auto locals = anim::sample_locals(c, 0, 0.3, asset::Wrap::kLoop);
  std::vector<dq::dualquatd> out;
  EXPECT_TRUE(anim::rigid_dq_skinning(c, locals, bind.inverse_bind_rigid, {}, out));
  locals[locals.size() / 2].scale = glm::dvec3(1.0, 1.0, 1.0001);
  EXPECT_FALSE(anim::rigid_dq_skinning(c, locals, bind.inverse_bind_rigid, {}, out));
  EXPECT_FALSE(anim::rigid_dq_skinning(c, anim::sample_locals(c, 0, 0.3, asset::Wrap::kLoop), {}, {}, out));
}

// The Service's palettes (with the character's bind) and the tools' reference path (without it)
// are the same, for every dual quaternion method, on real and generated characters, at rest and
// animated, with proportions, a placement with scale, and a node between a joint and its parent.
// A parent joint that is not an ancestor is refused by name.
TEST(Palette, WithAndWithoutTheBindTheSamePalettes) {
  std::vector<std::pair<std::string, asset::Character>> chars;
  chars.emplace_back("crowd_walker", walker());
  chars.emplace_back("scaled_arm", asset::load_gltf(asset::assets_dir() + "/scaled_arm.glb"));
  chars.emplace_back("synthetic", asset::make_synthetic(500, 54, 4));
  asset::Trs between;
  between.rotation = glm::angleAxis(0.6, glm::normalize(glm::dvec3(1, 2, 0.5)));
  between.translation = glm::dvec3(0.1, -0.2, 0.3);
  between.scale = glm::dvec3(1.2, 0.9, 1.1);
  chars.emplace_back("walker with a node above joint 5", with_node_above(walker(), 5, between));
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
    for (cs::skin::Method m : {cs::skin::Method::kDlb, cs::skin::Method::kDlbPrecomputed, cs::skin::Method::kDlbScale}) {
      auto specs = anim::varied_instances(c, 3, 11, true, m == cs::skin::Method::kDlbScale);
      specs[0].clip = -1;
      specs[0].proportion.clear();
      specs[2].root = placed;
      for (const auto& spec : specs)
        for (double t : {0.0, 0.45}) {
          const auto a = anim::instance_palette(c, spec, t, m, &bind), b = anim::instance_palette(c, spec, t, m, nullptr);
          ASSERT_EQ(a.dqs.size(), c.joints.size());
          EXPECT_EQ(a.path, b.path) << name;
          for (std::size_t j = 0; j < c.joints.size(); ++j) {
            EXPECT_LT(test::mat_distance(a.scale_matrix(j), b.scale_matrix(j)), 1e-9) << name << " joint " << j;
            EXPECT_LT(test::dq_distance(a.dqs[j], b.dqs[j]), 1e-6) << name << " joint " << j;  // signs chosen alike
          }
        }
    }
  }
  const auto& c = walker();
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
