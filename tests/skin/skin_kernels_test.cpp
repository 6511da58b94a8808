// Every kernel against the double-precision reference on PoCL (or whatever device is the default).
#include "anim/crowd.h"
#include "skin/skinner.h"
#include "dq/blend.h"
#include "ref/skin.h"

#include "support/opencl.h"
#include "support/random.h"
#include "skin/decode.h"
#include "skin/reference.h"

#include <glm/gtc/matrix_transform.hpp>
#include <cstdlib>
#include <cstring>
#include <gtest/gtest.h>

using namespace cs;

namespace {

// Named tolerances for float32 kernels against the double reference, on meshes of size ~5 units:
// absolute position error, and normal / tangent angle.
constexpr double kPositionTol = 5e-5;
// Negative weights cancel, and float rounding in the blend is amplified by 1 / |blended real part|.
constexpr double kPositionTolCancelling = 2e-4;
constexpr double kNormalTolDeg = 0.02;

struct Workload {
  ref::Mesh mesh;
  int joints{0};
  std::vector<cs::skin::InstancePalette> pal;
};

// A random mesh with 1..max influences (optionally negative weights) and `n` instances of random
// rigid palettes with negated quaternions and rotations near 180 degrees. Palettes whose real parts
// are within 1e-3 of orthogonal are redrawn: there the sign choice of Algorithm 2 is a tie that float
// and double may break differently.
Workload make(test::Rng& rng, int vertices, int joints, int max_inf, int n, bool negative = false, bool scale = false) {
  Workload s;
  s.joints = joints;
  for (int v = 0; v < vertices; ++v) {
    s.mesh.positions.push_back(rng.vec3(2.0));
    s.mesh.normals.push_back(rng.unit3());
    s.mesh.tangents.push_back(glm::dvec4(rng.unit3(), rng.uniform() < 0.5 ? -1.0 : 1.0));
    ref::Influences in;
    in.count = std::uint8_t(1 + int(rng.uniform() * max_inf) % max_inf);
    double sum = 0;
    for (int k = 0; k < in.count; ++k) {
      in.joint[std::size_t(k)] = std::uint16_t(int(rng.uniform() * joints) % joints);
      in.weight[std::size_t(k)] = rng.uniform(negative ? -0.3 : 0.05, 1.0);
      sum += in.weight[std::size_t(k)];
    }
    for (int k = 0; k < in.count; ++k) in.weight[std::size_t(k)] /= sum;
    s.mesh.influences.push_back(in);
  }
  cs::skin::sort_by_magnitude(s.mesh);
  for (int i = 0; i < n; ++i) {
    cs::skin::InstancePalette p;
    for (;;) {
      p.dqs.clear();
      for (int j = 0; j < joints; ++j) {
        auto q = rng.rigid(2.0);
        if (rng.uniform() < 0.3) {  // near 180 degrees
          q = dq::from_rotation_translation(glm::angleAxis(glm::radians(rng.uniform(170.0, 178.0)), rng.unit3()), rng.vec3(2.0));
          if (rng.uniform() < 0.5) q = -q;
        }
        p.dqs.push_back(q);
      }
      bool tie = false;
      for (int a = 0; a < joints; ++a)
        for (int b = a + 1; b < joints; ++b) tie |= std::abs(dq::dot4(p.dqs[std::size_t(a)].real, p.dqs[std::size_t(b)].real)) < 1e-3;
      if (!tie) break;
    }
    for (int j = 0; j < joints; ++j) {
      glm::dmat4 m = dq::to_matrix(p.dqs[std::size_t(j)]);
      if (scale) {  // two-phase: scale/shear matrices C'
        m = glm::dmat4(1.0);
        m[0][0] = rng.uniform(0.7, 1.4);
        m[1][1] = rng.uniform(0.7, 1.4);
        m[2][2] = rng.uniform(0.7, 1.4);
        m[1][0] = rng.uniform(-0.2, 0.2);
        m[3] = glm::dvec4(rng.vec3(0.3), 1.0);
      }
      p.matrices.push_back(m);
    }
    s.pal.push_back(p);
  }
  return s;
}

ref::Skinned reference(cs::skin::Method m, const ref::Mesh& mesh, const cs::skin::InstancePalette& p) {
  return cs::skin::reference_skin(m, mesh, p);
}

double angle_deg(const glm::dvec3& a, const glm::dvec3& b) {
  return glm::degrees(std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b)));
}

struct Errors {
  double pos{0}, nrm{0}, tan{0};
  std::size_t non_finite{0};
};

Errors compare(cs::skin::Skinner& sk, cs::skin::Method m, cs::skin::Layout layout, const Workload& s, bool tangents) {
  const auto n = std::uint32_t(s.pal.size());
  const auto stride = cs::skin::palette_stride(n);
  const auto out = sk.skin(m, layout, cs::skin::pack_palettes(m, s.pal, stride), n, stride, tangents);
  const std::uint32_t S = sk.stream_floats(tangents);
  const std::uint32_t V = sk.vertex_count();
  auto at = [&](std::uint32_t i, std::uint32_t v, std::uint32_t k) {
    return out[cs::skin::output_index(layout, i, v, k, V, S)];
  };
  Errors e;
  for (std::uint32_t i = 0; i < n; ++i) {
    const auto r = reference(m, s.mesh, s.pal[i]);
    for (std::uint32_t v = 0; v < V; ++v) {
      const glm::dvec3 p(at(i, v, 0), at(i, v, 1), at(i, v, 2)), nn(at(i, v, 3), at(i, v, 4), at(i, v, 5));
      for (std::uint32_t k = 0; k < S; ++k) e.non_finite += !std::isfinite(at(i, v, k));
      e.pos = std::max(e.pos, glm::length(p - r.positions[v]));
      e.nrm = std::max(e.nrm, angle_deg(nn, r.normals[v]));
      if (tangents) {
        const glm::dvec3 t(at(i, v, 6), at(i, v, 7), at(i, v, 8));
        e.tan = std::max(e.tan, angle_deg(t, glm::dvec3(r.tangents[v])));
        EXPECT_EQ(double(at(i, v, 9)), r.tangents[v].w);
      }
    }
  }
  return e;
}

}  // namespace

// Instances in the instance-major output start on whole 64-byte lines (the streaming stores), an odd
// number of lines apart (a work-item's 16 store streams then reach the contiguous bandwidth: the
// roofline probe's write_nt_lanes against write_nt_lanes_even), with the fewest lines that hold V * S.
TEST(Layout, InstanceStrideIsTheFewestOddLinesThatHoldAnInstance) {
  for (std::uint32_t V : {1u, 2u, 5u, 8u, 500u, 5002u, 4096u})
    for (std::uint32_t S : {3u, 4u, 6u, 10u}) {
      const std::size_t stride = cs::skin::instance_stride(V, S), lines = stride / 16;
      EXPECT_EQ(stride % 16, 0u) << V << "x" << S;
      EXPECT_EQ(lines % 2, 1u) << V << "x" << S;
      EXPECT_GE(stride, std::size_t(V) * S) << V << "x" << S;
      if (lines > 1) {
        EXPECT_LT((lines - 2) * 16, std::size_t(V) * S) << V << "x" << S;  // no smaller odd count holds it
      }
    }
  EXPECT_EQ(cs::skin::instance_stride(5002, 6), 1877u * 16);  // 30012 floats: 1876 lines, made odd
  EXPECT_EQ(cs::skin::instance_stride(8, 6), 3u * 16);        // 48 floats: 3 lines already
}

// Component c of joint j of one instance's palette, as abi.h lays out an entry: LBS C_j as 3 rows of
// 4; a dual quaternion as real xyzw, dual xyzw; two-phase both, rows first.
float palette_component(cs::skin::Method m, const cs::skin::InstancePalette& p, std::uint32_t j, std::uint32_t c) {
  if (m == cs::skin::Method::kLbs || m == cs::skin::Method::kDlbScale) {
    if (c < 12) return float(p.matrices[j][int(c % 4)][int(c / 4)]);
    c -= 12;
  }
  const dq::dualquatd& q = p.dqs[j];
  return float(c < 4 ? q.real[int(c)] : q.dual[int(c - 4)]);
}

// The Service's pose threads write a tile's lanes together (write_lanes, row by row); groups of
// lanes give the palette that pack_palettes gives, and every element sits where palette_index says.
// Lanes that cross a tile and palettes of another size are refused by name.
TEST(Layout, WriteLanesPutsEveryLaneWherePaletteIndexSays) {
  const std::uint32_t J = 5, n = 37, stride = cs::skin::palette_stride(n);
  std::vector<cs::skin::InstancePalette> pal(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    pal[i].matrices.resize(J);
    pal[i].dqs.resize(J);
    for (std::uint32_t j = 0; j < J; ++j) {
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 4; ++r) pal[i].matrices[j][col][r] = 1000.0 * i + 100.0 * j + 10.0 * col + r;
      for (int k = 0; k < 4; ++k) {
        pal[i].dqs[j].real[k] = 1000.0 * i + 100.0 * j + 50 + k;
        pal[i].dqs[j].dual[k] = 1000.0 * i + 100.0 * j + 60 + k;
      }
    }
  }
  const std::span<const cs::skin::InstancePalette> all(pal);
  for (cs::skin::Method m : cs::skin::all_methods()) {
    const std::uint32_t comps = cs::skin::palette_components(m);
    const auto packed = cs::skin::pack_palettes(m, pal, stride);
    ASSERT_EQ(packed.size(), std::size_t(J) * comps * stride);
    for (std::uint32_t i = 0; i < stride; ++i)  // padding lanes repeat instance 0
      for (std::uint32_t j = 0; j < J; ++j)
        for (std::uint32_t c = 0; c < comps; ++c)
          ASSERT_EQ(packed[cs::skin::palette_index(j, c, i, comps, J)], palette_component(m, pal[i < n ? i : 0], j, c))
              << cs::skin::method_name(m) << " lane " << i << " joint " << j << " component " << c;
    std::vector<float> grouped(packed.size(), -1.f);
    for (std::uint32_t k = 0; k < n;) {  // groups of up to 3, split at tile ends
      const std::uint32_t end = std::min({n, k + 3, (k / CS_LANES + 1) * CS_LANES});
      cs::skin::write_lanes(m, cs::skin::ScalePath::kRigid, all.subspan(k, end - k), k, grouped.data());
      k = end;
    }
    for (std::uint32_t i = 0; i < n; ++i)
      for (std::uint32_t j = 0; j < J; ++j)
        for (std::uint32_t c = 0; c < comps; ++c) {
          const std::size_t at = cs::skin::palette_index(j, c, i, comps, J);
          ASSERT_EQ(grouped[at], packed[at]) << cs::skin::method_name(m) << " lane " << i;
        }
  }
  std::vector<float> buf(std::size_t(J) * CS_TWO_PHASE_FLOATS * stride);
  auto refused = [&](std::span<const cs::skin::InstancePalette> p, std::uint32_t lane) -> std::string {
    try {
      cs::skin::write_lanes(cs::skin::Method::kDlb, cs::skin::ScalePath::kRigid, p, lane, buf.data());
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_NE(refused(all.subspan(14, 3), 14).find("lanes 14 to 16 cross a tile of 16"), std::string::npos) << refused(all.subspan(14, 3), 14);
  auto uneven = pal;
  uneven[2].dqs.pop_back();
  const std::string msg = refused(std::span<const cs::skin::InstancePalette>(uneven).first(4), 0);
  EXPECT_NE(msg.find("lane 2 has a palette of another size"), std::string::npos) << msg;
}

TEST(Kernels, EveryMethodMatchesTheReference) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(51);
  for (int max_inf : {1, 2, 4, 8}) {
    for (bool negative : {false, true}) {
      for (cs::skin::Method m : cs::skin::all_methods()) {
        const Workload s = make(rng, 257, 12, max_inf, 37, negative, m == cs::skin::Method::kDlbScale);
        cs::skin::Skinner sk(*rt, cs::skin::pack_rest(s.mesh));
        for (cs::skin::Layout layout : {cs::skin::Layout::kInstanceMajor, cs::skin::Layout::kVertexMajor})
          for (bool tangents : {false, true}) {
            SCOPED_TRACE(std::string(cs::skin::method_name(m)) + " " + cs::skin::layout_name(layout) + " max influences " +
                         std::to_string(max_inf) + (negative ? " negative weights" : "") + (tangents ? " tangents" : ""));
            const Errors e = compare(sk, m, layout, s, tangents);
            EXPECT_EQ(e.non_finite, 0u);
            EXPECT_LT(e.pos, negative ? kPositionTolCancelling : kPositionTol);
            EXPECT_LT(e.nrm, kNormalTolDeg);
            if (tangents) {
              EXPECT_LT(e.tan, kNormalTolDeg);
            }
          }
      }
    }
  }
}

// The float8 kernels (CROWDSKIN_KERNEL_LANES=8: a work-item takes one half of a 16-lane palette
// block) match the reference and the float16 kernels, in every layout, format and with tangents, for
// instance counts that leave a block's upper half empty, partly filled and full. A bad value is
// refused.
TEST(Kernels, EightLanesPerWorkItemMatchSixteen) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(58);
  struct Lanes {  // CROWDSKIN_KERNEL_LANES for the scope, as a tool sets it per Skinner; restored after
    explicit Lanes(const char* v) {
      if (const char* e = std::getenv("CROWDSKIN_KERNEL_LANES")) before = e;
      setenv("CROWDSKIN_KERNEL_LANES", v, 1);
    }
    ~Lanes() { before.empty() ? unsetenv("CROWDSKIN_KERNEL_LANES") : setenv("CROWDSKIN_KERNEL_LANES", before.c_str(), 1); }
    std::string before;
  };
  for (int n : {5, 8, 13, 37}) {
    for (cs::skin::Method m : cs::skin::all_methods()) {
      const Workload s = make(rng, 131, 10, 4, n, false, m == cs::skin::Method::kDlbScale);
      cs::skin::Skinner sk16(*rt, cs::skin::pack_rest(s.mesh)), sk8(*rt, cs::skin::pack_rest(s.mesh));
      const auto stride = cs::skin::palette_stride(std::uint32_t(n));
      const auto pal = cs::skin::pack_palettes(m, s.pal, stride);
      for (cs::skin::Layout layout : {cs::skin::Layout::kInstanceMajor, cs::skin::Layout::kVertexMajor}) {
        for (cs::skin::Format f : {cs::skin::Format::kF32, cs::skin::Format::kOct16, cs::skin::Format::kF16}) {
          for (bool tangents : {false, true}) {
            if (tangents && f != cs::skin::Format::kF32) continue;
            SCOPED_TRACE(std::string(cs::skin::method_name(m)) + " " + cs::skin::layout_name(layout) + " " + cs::skin::format_name(f) +
                         (tangents ? " tangents" : "") + ", " + std::to_string(n) + " instances");
            std::vector<float> want, got;
            {
              Lanes sixteen("16");  // whatever the environment says
              want = sk16.skin(m, layout, pal, std::uint32_t(n), stride, tangents, nullptr, f);
            }
            {
              Lanes eight("8");
              got = sk8.skin(m, layout, pal, std::uint32_t(n), stride, tangents, nullptr, f);
            }
            ASSERT_EQ(sk16.lanes(), 16u);
            ASSERT_EQ(sk8.lanes(), 8u);
            ASSERT_EQ(got.size(), want.size());
            const std::uint32_t V = sk8.vertex_count(), S = sk8.stream_floats(tangents, f);
            std::size_t differ = 0;
            for (std::uint32_t i = 0; i < std::uint32_t(n); ++i)
              for (std::uint32_t v = 0; v < V; ++v)
                for (std::uint32_t k = 0; k < S; ++k) {
                  const std::size_t at = cs::skin::output_index(layout, i, v, k, V, S);
                  differ += f == cs::skin::Format::kF32 ? !(std::abs(got[at] - want[at]) <= 1e-6f * (1.0f + std::abs(want[at])))
                                                      : std::memcmp(&got[at], &want[at], 4) != 0;
                }
            EXPECT_EQ(differ, 0u);
          }
        }
        if (layout == cs::skin::Layout::kInstanceMajor) {
          Lanes eight("8");
          cs::skin::Skinner sk(*rt, cs::skin::pack_rest(s.mesh));
          const Errors e = compare(sk, m, layout, s, true);
          EXPECT_EQ(e.non_finite, 0u);
          EXPECT_LT(e.pos, kPositionTol);
          EXPECT_LT(e.nrm, kNormalTolDeg);
          EXPECT_LT(e.tan, kNormalTolDeg);
        }
      }
    }
  }
  Lanes bad("7");
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(make(rng, 4, 2, 1, 1).mesh));
  try {
    sk.kernel(cs::skin::Method::kDlb, cs::skin::Layout::kInstanceMajor, cs::skin::Format::kF32, false);
    ADD_FAILURE() << "CROWDSKIN_KERNEL_LANES=7 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "CROWDSKIN_KERNEL_LANES is '7': use 8 or 16");
  }
}

// Per-vertex antipodality and precomputed signs disagree when the palette carries signs that do not
// suit a vertex: each kernel matches its own reference, and the two results differ.
TEST(Kernels, PerVertexAndPrecomputedSignsGiveDifferentResults) {
  CROWDSKIN_REQUIRE_OPENCL();
  ref::Mesh mesh;
  mesh.positions = {glm::dvec3(0.3, 1.0, -0.5)};
  mesh.normals = {glm::dvec3(0, 1, 0)};
  ref::Influences in;
  in.count = 2;
  in.joint = {0, 1};
  in.weight = {0.6, 0.4};
  mesh.influences = {in};
  const auto a = dq::from_rotation_translation(glm::angleAxis(0.2, glm::dvec3(0, 0, 1)), glm::dvec3(0.1, 0, 0));
  const auto b = dq::from_rotation_translation(glm::angleAxis(2.0, glm::dvec3(0, 1, 0)), glm::dvec3(0, 0.5, 0));
  Workload s;
  s.mesh = mesh;
  s.pal.resize(1);
  s.pal[0].dqs = {a, -b};
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(mesh));
  for (cs::skin::Method m : {cs::skin::Method::kDlb, cs::skin::Method::kDlbPrecomputed}) {
    const Errors e = compare(sk, m, cs::skin::Layout::kInstanceMajor, s, false);
    EXPECT_LT(e.pos, kPositionTol) << cs::skin::method_name(m);
  }
  const auto pv = ref::skin_dlb(mesh, s.pal[0].dqs, dq::Antipodality::kPerVertex).positions[0];
  const auto pc = ref::skin_dlb(mesh, s.pal[0].dqs, dq::Antipodality::kAsGiven).positions[0];
  EXPECT_GT(glm::length(pv - pc), 0.1);
}

// Weights summing to zero and cancelling signs: finite output, and the reference's fallback.
TEST(Kernels, DegenerateBlendsGiveFiniteOutput) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(52);
  ref::Mesh mesh;
  for (int v = 0; v < 5; ++v) {
    mesh.positions.push_back(rng.vec3(1));
    mesh.normals.push_back(rng.unit3());
  }
  ref::Influences zero_sum, cancel, collapse, near_zero;
  zero_sum.count = 2;
  zero_sum.joint = {0, 0};
  zero_sum.weight = {0.5, -0.5};
  cancel.count = 2;
  cancel.joint = {0, 1};
  cancel.weight = {0.5, 0.5};
  collapse.count = 2;  // identity + 180 degree twist at 0.5 / 0.5: LBS collapses, its normal falls back
  collapse.joint = {0, 2};
  collapse.weight = {0.5, 0.5};
  // |b0| = 1e-7 sum |w|: under the degenerate threshold (abi.h, precomputed by pack_rest), so slot 0's
  // transform; normalising the float blend instead would give a direction of rounding noise.
  near_zero.count = 2;
  near_zero.joint = {3, 3};
  near_zero.weight = {0.5 + 1e-7, -0.5};
  mesh.influences = {zero_sum, cancel, collapse, cancel, near_zero};
  const auto q = rng.rigid();
  const auto twist = dq::from_rotation_translation(glm::angleAxis(glm::pi<double>(), glm::dvec3(1, 0, 0)), glm::dvec3(0.0));
  Workload s;
  s.mesh = mesh;
  cs::skin::InstancePalette p;
  const auto other = rng.rigid();
  p.dqs = {q, -q, twist, other};
  p.matrices = {dq::to_matrix(q), dq::to_matrix(q), dq::to_matrix(twist), dq::to_matrix(other)};
  p.matrices[0] = glm::dmat4(1.0);
  p.dqs[0] = dq::identity<double>();
  p.dqs[1] = -dq::identity<double>();
  // Lanes of one 16-instance block that are degenerate beside lanes that are not: the kernels take
  // the fallback per lane (only blocks with a degenerate lane run it).
  cs::skin::InstancePalette p2 = p;
  p2.dqs[1] = rng.rigid();
  p2.matrices[1] = dq::to_matrix(p2.dqs[1]);
  s.pal = {p, p2, p, p, p2};
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(mesh));
  for (cs::skin::Method m : cs::skin::all_methods()) {
    const Errors e = compare(sk, m, cs::skin::Layout::kInstanceMajor, s, false);
    EXPECT_EQ(e.non_finite, 0u) << cs::skin::method_name(m);
    EXPECT_LT(e.pos, kPositionTol) << cs::skin::method_name(m);
    EXPECT_LT(e.nrm, kNormalTolDeg) << cs::skin::method_name(m);
  }
  // A block whose only degenerate lane is in its upper half (lane 11 of 16): the test of whether any
  // lane needs the fallback must see every lane (on AVX2 each half of a float16 is tested apart).
  // +0.5 / -0.5 on joints 0 and 1: with p's q and -q, Algorithm 2 flips the second sign and the dual
  // quaternion blend is zero; with p2's unrelated joint 1 it is not. The matrix blends (LBS, phase one)
  // are (I - R) / 2 there, of rank 2, whose normals float and double resolve differently, so only the
  // dual quaternion methods' normals are compared.
  ref::Influences opposed;
  opposed.count = 2;
  opposed.joint = {0, 1};
  opposed.weight = {0.5, -0.5};
  Workload upper;
  upper.mesh.positions = {mesh.positions[0], mesh.positions[1]};
  upper.mesh.normals = {mesh.normals[0], mesh.normals[1]};
  upper.mesh.influences = {opposed, opposed};
  upper.pal.assign(16, p2);
  upper.pal[11] = p;
  cs::skin::Skinner sk_upper(*rt, cs::skin::pack_rest(upper.mesh));
  for (cs::skin::Layout layout : {cs::skin::Layout::kInstanceMajor, cs::skin::Layout::kVertexMajor})
    for (cs::skin::Method m : cs::skin::all_methods()) {
      const Errors e = compare(sk_upper, m, layout, upper, false);
      const std::string what = std::string(cs::skin::method_name(m)) + (layout == cs::skin::Layout::kInstanceMajor ? ", instance-major" : ", vertex-major");
      EXPECT_EQ(e.non_finite, 0u) << what;
      EXPECT_LT(e.pos, kPositionTol) << what;
      if (m == cs::skin::Method::kDlb || m == cs::skin::Method::kDlbPrecomputed) {
        EXPECT_LT(e.nrm, kNormalTolDeg) << what;
      }
    }
}

// The DLB kernels blend relative weights w_k / w_0 (abi.h), so their degenerate threshold is scaled
// by 1 / w_0 as well (geom's t2 / w_0^2). Two joints with the same rotation and different
// translations, weights 0.25 + e and -0.25: the real part is e q, the dual part is not small, so
// normalising that blend throws the vertex far away. With e = 0.4 of the threshold the blend is
// degenerate and slot 0's transform is right; compared against the unscaled threshold, the relative
// blend (|b0| = e / w_0, 1.6 of it) would not be, and the test fails by metres.
TEST(Kernels, RelativeWeightsKeepTheDegenerateThreshold) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(55);
  ref::Mesh mesh;
  ref::Influences near;
  near.count = 2;
  near.joint = {0, 1};
  const double e = 0.4 * 1e-6 * 0.5;  // 0.4 * CS_DEGENERATE_BLEND * sum |w|
  near.weight = {0.25 + e, -0.25};
  for (int v = 0; v < 3; ++v) {
    mesh.positions.push_back(rng.vec3(1));
    mesh.normals.push_back(rng.unit3());
    mesh.influences.push_back(near);
  }
  const auto r = rng.rotation();
  Workload s;
  s.mesh = mesh;
  cs::skin::InstancePalette p;
  p.dqs = {dq::from_rotation_translation(r, glm::dvec3(0.5, 0, 0)), dq::from_rotation_translation(r, glm::dvec3(0, 0.5, 0))};
  s.pal = {p, p};
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(mesh));
  for (cs::skin::Method m : {cs::skin::Method::kDlb, cs::skin::Method::kDlbPrecomputed}) {
    const Errors err = compare(sk, m, cs::skin::Layout::kInstanceMajor, s, false);
    EXPECT_EQ(err.non_finite, 0u) << cs::skin::method_name(m);
    EXPECT_LT(err.pos, kPositionTol) << cs::skin::method_name(m);
    EXPECT_LT(err.nrm, kNormalTolDeg) << cs::skin::method_name(m);
  }
}

TEST(Kernels, ABatchTooLargeForTheDeviceIsReported) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(53);
  const Workload s = make(rng, 64, 2, 2, 1);
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(s.mesh));
  // Enough instances that the output exceeds CL_DEVICE_MAX_MEM_ALLOC_SIZE (nothing is allocated).
  const std::uint64_t per_instance = 64ull * 6 * 4;
  const auto n = std::uint32_t(std::min<std::uint64_t>(rt->info().max_alloc_bytes / per_instance + 16, 0xfffffff0u));
  const auto stride = cs::skin::palette_stride(n);
  std::vector<float> palette(std::size_t(2) * 8 * stride, 0.f);
  try {
    sk.skin(cs::skin::Method::kDlb, cs::skin::Layout::kInstanceMajor, palette, n, stride, false);
    FAIL() << "expected CL_INVALID_BUFFER_SIZE";
  } catch (const cs::cl::ClError& e) {
    EXPECT_NE(std::string(e.what()).find("CL_INVALID_BUFFER_SIZE"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(rt->info().name), std::string::npos) << e.what();
  }
}

TEST(Kernels, BadBatchArgumentsAreRejected) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(54);
  const Workload s = make(rng, 10, 2, 2, 3);
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(s.mesh));
  EXPECT_THROW(sk.skin(cs::skin::Method::kDlb, cs::skin::Layout::kInstanceMajor, std::vector<float>(7), 3, 16, false), std::invalid_argument);
  EXPECT_THROW(sk.skin(cs::skin::Method::kDlb, cs::skin::Layout::kInstanceMajor, std::vector<float>(2 * 8 * 16), 3, 15, false), std::invalid_argument);
  ref::Mesh unsorted = s.mesh;
  unsorted.influences[0].count = 2;
  unsorted.influences[0].weight = {0.2, 0.8};
  EXPECT_THROW(cs::skin::pack_rest(unsorted), std::invalid_argument);
}

// The reduced-precision formats against the reference, decoded with skin::decode_vertex:
//   oct16: float32 positions as before, octahedral snorm16 normals within 0.02 deg;
//   f16:   every position component within half a half-precision ulp of the reference (2^-11 of
//          its magnitude, round to nearest even) plus the float32 tolerance; normals within 0.05 deg.
TEST(Kernels, ReducedPrecisionOutputFormats) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(55);
  for (cs::skin::Format f : {cs::skin::Format::kOct16, cs::skin::Format::kF16}) {
    const double normal_tol = f == cs::skin::Format::kOct16 ? 0.02 : 0.05;
    for (cs::skin::Method m : cs::skin::all_methods()) {
      const Workload s = make(rng, 130, 9, 4, 21, false, m == cs::skin::Method::kDlbScale);
      cs::skin::Skinner sk(*rt, cs::skin::pack_rest(s.mesh));
      const auto stride = cs::skin::palette_stride(21);
      for (auto layout : {cs::skin::Layout::kInstanceMajor, cs::skin::Layout::kVertexMajor}) {
        SCOPED_TRACE(std::string(cs::skin::format_name(f)) + " " + cs::skin::method_name(m) + " " + cs::skin::layout_name(layout));
        const auto out = sk.skin(m, layout, cs::skin::pack_palettes(m, s.pal, stride), 21, stride, false, nullptr, f);
        ASSERT_EQ(out.size(), sk.output_floats(layout, 21, stride, false, f));
        const std::uint32_t V = sk.vertex_count(), S = sk.stream_floats(false, f);
        double ep = 0, en = 0;
        std::size_t over = 0;
        for (std::uint32_t i = 0; i < 21; ++i) {
          const auto r = reference(m, s.mesh, s.pal[i]);
          for (std::uint32_t v = 0; v < V; ++v) {
            float w[CS_STREAM_FLOATS_TANGENTS];
            for (std::uint32_t k = 0; k < S; ++k) w[k] = out[cs::skin::output_index(layout, i, v, k, V, S)];
            const auto d = cs::skin::decode_vertex(f, w);
            for (int c = 0; c < 3; ++c) {
              const double half_ulp = f == cs::skin::Format::kF16 ? std::ldexp(std::abs(r.positions[v][c]), -11) + 1e-7 : 0.0;
              over += std::abs(double(d.position[c]) - r.positions[v][c]) > half_ulp + kPositionTol;
            }
            ep = std::max(ep, glm::length(glm::dvec3(d.position) - r.positions[v]));
            en = std::max(en, angle_deg(glm::dvec3(d.normal), r.normals[v]));
          }
        }
        EXPECT_EQ(over, 0u) << "largest position error " << ep;
        if (f == cs::skin::Format::kF16) {
          EXPECT_GT(ep, 1e-5);  // really rounded to half, not float32 in disguise
        } else {
          EXPECT_LT(ep, kPositionTol);
        }
        EXPECT_LT(en, normal_tol);
      }
    }
  }
  EXPECT_THROW(cs::skin::parse_format("half"), std::invalid_argument);
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(make(rng, 4, 2, 1, 1).mesh));
  EXPECT_THROW(sk.skin(cs::skin::Method::kDlb, cs::skin::Layout::kInstanceMajor, std::vector<float>(2 * 8 * 16), 1, 16, true, nullptr,
                       cs::skin::Format::kF16),
               std::invalid_argument);  // no tangents in f16
}

// The scalar kernel written for PoCL's implicit vectoriser (the benchmarks' comparison) computes the
// same DLB as the explicit float16 kernel: both against the reference, with 1 to 8 influences,
// negative weights and degenerate lanes.
TEST(Kernels, ImplicitVectoriserKernelMatchesTheReference) {
  CROWDSKIN_REQUIRE_OPENCL();
  test::Rng rng(56);
  for (int max_inf : {1, 4, 8}) {
    for (bool negative : {false, true}) {
      const Workload s = make(rng, 133, 10, max_inf, 19, negative);
      cs::skin::Skinner sk(*rt, cs::skin::pack_rest(s.mesh));
      const auto n = std::uint32_t(s.pal.size());
      const auto stride = cs::skin::palette_stride(n);
      const auto host = cs::skin::pack_palettes(cs::skin::Method::kDlb, s.pal, stride);
      ::cl::Buffer pal(rt->context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, host.size() * 4, const_cast<float*>(host.data()));
      const std::size_t floats = sk.output_floats(cs::skin::Layout::kVertexMajor, n, stride, false);
      ::cl::Buffer out(rt->context(), CL_MEM_WRITE_ONLY, floats * 4);
      sk.enqueue_implicit_dlb(pal, 10, n, stride, out).wait();
      std::vector<float> got(floats);
      rt->queue().enqueueReadBuffer(out, CL_TRUE, 0, floats * 4, got.data());
      const std::uint32_t V = sk.vertex_count(), S = 6;
      double ep = 0, en = 0;
      std::size_t non_finite = 0;
      for (std::uint32_t i = 0; i < n; ++i) {
        const auto r = reference(cs::skin::Method::kDlb, s.mesh, s.pal[i]);
        for (std::uint32_t v = 0; v < V; ++v) {
          auto at = [&](std::uint32_t k) { return double(got[cs::skin::output_index(cs::skin::Layout::kVertexMajor, i, v, k, V, S)]); };
          for (std::uint32_t k = 0; k < S; ++k) non_finite += !std::isfinite(at(k));
          ep = std::max(ep, glm::length(glm::dvec3(at(0), at(1), at(2)) - r.positions[v]));
          en = std::max(en, angle_deg(glm::dvec3(at(3), at(4), at(5)), r.normals[v]));
        }
      }
      SCOPED_TRACE("max influences " + std::to_string(max_inf) + (negative ? " negative weights" : ""));
      EXPECT_EQ(non_finite, 0u);
      EXPECT_LT(ep, negative ? kPositionTolCancelling : kPositionTol);
      EXPECT_LT(en, kNormalTolDeg);
    }
  }
}
