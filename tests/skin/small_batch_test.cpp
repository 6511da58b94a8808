// The small-batch kernels (kernels/skin_small.cl: lanes over vertices) against the double reference
// and against the 16-lane kernels, in every vertex format, at 1, 3 and 8 instances, with output rows
// given per lane; and the scheduler's choice of them.
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "ref/character_mesh.h"
#include "skin/decode.h"
#include "skin/reference.h"
#include "skin/skinner.h"

#include "support/opencl.h"

#include <gtest/gtest.h>

namespace {

using cs::skin::Format;
using cs::skin::Method;

const cs::asset::Character& walker() {  // 5108 vertices: the last group of 8 is half full
  static const auto c = cs::asset::load_gltf(cs::asset::default_model_path());
  return c;
}

constexpr float kUntouched = 12345.f;  // what the output holds where no kernel may write

// Skins `pal` with the small kernel (or the 16-lane one), instance k into row rows[k]; the output
// rows hold kUntouched before.
std::vector<float> run(cs::cl::Runtime& rt, cs::skin::Skinner& sk, Method m, Format f, const std::vector<cs::skin::InstancePalette>& pal,
                       const std::vector<std::uint32_t>& rows, std::uint32_t row_count, bool small) {
  const auto n = std::uint32_t(pal.size()), stride = cs::skin::palette_stride(n);
  const auto host = small ? cs::skin::pack_small(m, pal) : cs::skin::pack_palettes(m, pal, stride);
  cl::Buffer pb(rt.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, host.size() * 4, const_cast<float*>(host.data()));
  cl::Buffer rb(rt.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, rows.size() * 4, const_cast<std::uint32_t*>(rows.data()));
  std::vector<float> out(std::size_t(row_count) * cs::skin::instance_stride(sk.vertex_count(), cs::skin::stream_floats(f, false)), kUntouched);
  cl::Buffer ob(rt.context(), CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, out.size() * 4, out.data());
  const auto joints = cs::skin::palette_entries(m, cs::skin::ScalePath::kRigid, std::uint32_t(walker().joints.size()));
  sk.enqueue(m, cs::skin::Layout::kInstanceMajor, pb, joints, n, stride, ob, false, nullptr, f, cs::skin::ScalePath::kRigid, &rb, small).wait();
  rt.queue().enqueueReadBuffer(ob, CL_TRUE, 0, out.size() * 4, out.data());
  return out;
}

}  // namespace

TEST(SmallBatch, MatchesTheReferenceAndTheLaneKernelsInEveryFormat) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto& c = walker();
  const auto mesh = cs::ref::to_ref_mesh(c);
  cs::skin::Skinner sk(*rt, cs::skin::pack_rest(c));
  const std::uint32_t V = sk.vertex_count();
  for (const Method m : {Method::kLbs, Method::kDlb, Method::kDlbPrecomputed})
    for (const Format f : {Format::kF32, Format::kOct16, Format::kF16})
      for (const std::uint32_t n : {1u, 3u, 8u}) {
        SCOPED_TRACE(std::string(cs::skin::method_name(m)) + " " + cs::skin::format_name(f) + " n=" + std::to_string(n));
        std::vector<cs::skin::InstancePalette> pal;
        for (const auto& s : cs::anim::varied_instances(c, n, 11, true, false)) pal.push_back(cs::anim::instance_palette(c, s, 0.3, m));
        // Rows in another order, with a gap: lane k into row rows[k] of n + 1.
        std::vector<std::uint32_t> rows;
        for (std::uint32_t k = 0; k < n; ++k) rows.push_back((k * 5 + 2) % (n + 1));
        std::sort(rows.begin(), rows.end());
        std::reverse(rows.begin(), rows.end());
        const auto small = run(*rt, sk, m, f, pal, rows, n + 1, true);
        const auto lanes = run(*rt, sk, m, f, pal, rows, n + 1, false);
        const std::uint32_t S = cs::skin::stream_floats(f, false);
        const std::size_t stride = cs::skin::instance_stride(V, S);
        std::vector<bool> used(n + 1, false);
        for (std::uint32_t k = 0; k < n; ++k) {
          used[rows[k]] = true;
          const auto want = cs::skin::reference_skin(m, mesh, pal[k]);
          const float* a = small.data() + rows[k] * stride;
          const float* b = lanes.data() + rows[k] * stride;
          double ep = 0, ed = 0, en = 0;
          for (std::uint32_t v = 0; v < V; ++v) {
            const auto x = cs::skin::decode_vertex(f, a + std::size_t(v) * S), y = cs::skin::decode_vertex(f, b + std::size_t(v) * S);
            ep = std::max(ep, glm::length(glm::dvec3(x.position) - want.positions[v]));
            ed = std::max(ed, double(glm::length(x.position - y.position)));
            en = std::max(en, double(glm::length(x.normal - glm::vec3(want.normals[v]))));
          }
          const double tol = f == Format::kF16 ? 2e-3 : 1e-4;  // half keeps 11 bits of a ~2 m character
          EXPECT_LT(ep, tol) << "instance " << k;
          EXPECT_LT(ed, f == Format::kF16 ? 2e-3 : 2e-5) << "instance " << k << ": small and 16-lane kernels differ";
          EXPECT_LT(en, f == Format::kF32 ? 1e-4 : 2e-3) << "instance " << k;
          // Nothing past the instance's vertices in its row.
          for (std::size_t q = std::size_t(V) * S; q < stride; ++q) ASSERT_EQ(a[q], kUntouched) << "row padding " << q;
        }
        for (std::uint32_t r = 0; r <= n; ++r)
          if (!used[r]) {
            for (std::size_t q = 0; q < stride; ++q) ASSERT_EQ(small[r * stride + q], kUntouched) << "row " << r << " is no lane's";
          }
      }
}

TEST(SmallBatch, TheSchedulerTakesItWhereItIsTheFaster) {
  using cs::skin::Layout;
  using cs::skin::ScalePath;
  EXPECT_TRUE(cs::skin::takes_small_kernel(Method::kDlb, ScalePath::kRigid, Layout::kInstanceMajor, false, 1));
  EXPECT_TRUE(cs::skin::takes_small_kernel(Method::kLbs, ScalePath::kRigid, Layout::kInstanceMajor, false, CS_SMALL_BATCH));
  EXPECT_FALSE(cs::skin::takes_small_kernel(Method::kDlb, ScalePath::kRigid, Layout::kInstanceMajor, false, CS_SMALL_BATCH + 1));
  EXPECT_FALSE(cs::skin::takes_small_kernel(Method::kDlb, ScalePath::kUniform, Layout::kInstanceMajor, false, 1));  // rigid only
  EXPECT_FALSE(cs::skin::takes_small_kernel(Method::kDlbScale, ScalePath::kGeneral, Layout::kInstanceMajor, false, 1));
  EXPECT_FALSE(cs::skin::takes_small_kernel(Method::kDlb, ScalePath::kRigid, Layout::kVertexMajor, false, 1));
  EXPECT_FALSE(cs::skin::takes_small_kernel(Method::kDlb, ScalePath::kRigid, Layout::kInstanceMajor, true, 1));  // tangents
  EXPECT_THROW(cs::skin::kernel_build({Method::kDlb, ScalePath::kUniform, Layout::kInstanceMajor, Format::kF32, false, 4, 16, true}),
               std::invalid_argument);
}
