// One frame, one dispatch (issue 15): a crowd of several characters skinned by one launch per kernel
// variant equals each character skinned alone, bit for bit; the work list's chunk boundaries; the
// jobs' validate(); the frame's launches counted.
#include "anim/crowd.h"
#include "asset/lod.h"
#include "asset/scaled_rigs.h"
#include "asset/synthetic.h"
#include "engine/dispatch_job.h"
#include "engine/palette_job.h"
#include "engine/service.h"
#include "ref/character_mesh.h"
#include "skin/reference.h"

#include "support/opencl.h"

#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <set>

namespace {

using crowdskin::Method;

// A character of a test crowd: its LODs and the method it is skinned with.
struct Cast {
  std::vector<cs::asset::Character> lods;
  Method method{Method::kDlb};
};
// One instance: its character, description, visibility in the second frame and LOD pin (-1: none).
struct Member {
  int cast{0};
  crowdskin::InstanceDesc desc;
  bool hidden{false};
  int lod{-1};
};

crowdskin::InstanceDesc desc(int k) {
  crowdskin::InstanceDesc d;
  d.clip = 0;
  d.time_offset = 0.11 * k;
  d.speed = 0.8 + 0.03 * k;
  d.root = crowdskin::Mat4::translation(k % 5, 0, k / 5);
  return d;
}

// The crowd in one Service: two frames (at 0.3 s, and at 0.7 s with the hidden members hidden), each
// member's output after the second; *stats the second frame's figures, *kernels the variants it ran.
std::vector<std::vector<float>> skin(const std::vector<Cast>& cast, const std::vector<Member>& members, crowdskin::Layout layout,
                                     crowdskin::FrameStats* stats = nullptr, std::vector<crowdskin::ServiceAccess::BatchKernel>* kernels = nullptr) {
  crowdskin::ServiceOptions o;
  o.layout = layout;
  crowdskin::Service svc(o);
  std::vector<int> chars;
  for (const auto& c : cast) {
    chars.push_back(crowdskin::ServiceAccess::add_character(svc, c.lods));
    svc.set_method(chars.back(), c.method);
  }
  std::vector<int> ids;
  for (const auto& m : members) {
    crowdskin::InstanceDesc d = m.desc;
    d.character = chars[std::size_t(m.cast)];
    ids.push_back(svc.add_instance(d));
    if (m.lod >= 0) svc.set_lod(ids.back(), m.lod);
  }
  svc.set_time(0.3);
  svc.skin();
  svc.finish();
  for (std::size_t k = 0; k < members.size(); ++k)
    if (members[k].hidden) svc.set_visible(ids[k], false);
  svc.set_time(0.7);
  svc.skin();
  const auto st = svc.finish();
  if (stats) *stats = st;
  if (kernels) *kernels = crowdskin::ServiceAccess::batch_kernels(svc);
  std::vector<std::vector<float>> out;
  if (layout == crowdskin::Layout::kVertexMajor) {  // each lane of each batch, in the members' order
    std::map<int, std::vector<float>> by_id;
    for (const auto& b : svc.outputs()) {
      const std::size_t V = svc.vertex_count(b.character, b.lod), S = svc.stream_floats(), stride = (b.instances.size() + 15) / 16 * 16;
      std::vector<float> all(V * S * stride);
      svc.finish();
      crowdskin::ServiceAccess::read_output(svc, b, all.data(), all.size());
      for (std::size_t lane = 0; lane < b.instances.size(); ++lane) {
        auto& v = by_id[b.instances[lane]];
        for (std::size_t x = 0; x < V; ++x)
          for (std::size_t s = 0; s < S; ++s) v.push_back(all[cs::skin::output_index(cs::skin::Layout::kVertexMajor, std::uint32_t(lane), std::uint32_t(x), std::uint32_t(s), std::uint32_t(V), std::uint32_t(S))]);
      }
    }
    for (int id : ids) out.push_back(by_id[id]);
    return out;
  }
  for (int id : ids) {
    const auto& i = svc.instance(id);
    const float* v = svc.vertices(id);
    out.emplace_back(v, v + std::size_t(svc.vertex_count(i.character, svc.lod(id))) * svc.stream_floats());
  }
  return out;
}

// Each character of `cast` alone (its members only, in order) against the crowd's output.
void expect_each_alone_equal(const std::vector<Cast>& cast, const std::vector<Member>& members, const std::vector<std::vector<float>>& crowd,
                             crowdskin::Layout layout) {
  for (std::size_t c = 0; c < cast.size(); ++c) {
    std::vector<Member> own;
    std::vector<std::size_t> at;
    for (std::size_t k = 0; k < members.size(); ++k)
      if (members[k].cast == int(c)) {
        own.push_back(members[k]);
        own.back().cast = 0;
        at.push_back(k);
      }
    if (own.empty()) continue;
    const auto alone = skin({cast[c]}, own, layout);
    for (std::size_t k = 0; k < own.size(); ++k) {
      const auto& a = alone[k];
      const auto& b = crowd[at[k]];
      ASSERT_EQ(a.size(), b.size()) << "character " << c << " member " << at[k];
      EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0) << "character " << c << " member " << at[k] << " differs from it alone";
    }
  }
}

std::vector<Cast> mixed_cast() {
  std::vector<Cast> cast(4);
  cast[0].lods = {cs::asset::make_synthetic(301, 12, 4), cs::asset::make_synthetic(157, 12, 4)};
  cast[0].lods[1] = cs::asset::with_mesh_of(cast[0].lods[0], cast[0].lods[1]);
  cast[0].method = Method::kDlb;
  cast[1].lods = {cs::asset::make_synthetic(203, 31, 8)};  // 8 influence slots: the other rest streams
  cast[1].method = Method::kLbs;
  for (const auto& r : cs::asset::scaled_rigs())
    if (r.name == "walker_stretchy") cast[2].lods = {r.character};  // the general scale path
  cast[2].method = Method::kDlb;
  cast[3].lods = {cs::asset::make_synthetic(517, 40, 4)};
  cast[3].method = Method::kDlbPrecomputed;
  return cast;
}

}  // namespace

// Several characters (LODs, an 8-slot rig, a stretchy rig on the general path, methods mixed,
// hidden instances, a LOD pin) in one Service equal each character skinned alone, bit for bit, and
// the frame launches once per kernel variant, not once per batch.
TEST(OneDispatch, MixedCrowdEqualsEachCharacterAlone) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto cast = mixed_cast();
  ASSERT_FALSE(cast[2].lods.empty());
  std::vector<Member> members;
  const int counts[] = {17, 9, 7, 1};
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < counts[c]; ++k) {
      Member m;
      m.cast = c;
      m.desc = desc(k + 3 * c);
      m.hidden = c < 3 && k == 5;
      m.lod = c == 0 && k % 4 == 3 ? 1 : -1;
      members.push_back(m);
    }
  crowdskin::FrameStats st;
  std::vector<crowdskin::ServiceAccess::BatchKernel> ran;
  const auto crowd = skin(cast, members, crowdskin::Layout::kInstanceMajor, &st, &ran);
  expect_each_alone_equal(cast, members, crowd, crowdskin::Layout::kInstanceMajor);
  std::set<std::pair<std::string, int>> variants;  // entry point and slot count
  for (const auto& r : ran) variants.insert({r.kernel, r.character == 1 ? 8 : 4});
  EXPECT_EQ(st.launches, variants.size());
  EXPECT_LT(st.launches, st.batches);
  EXPECT_GE(variants.size(), 4u);  // lbs, dlb rigid, the general path, dlb-precomputed small
}

// Characters added and removed between frames: every frame equals each character alone.
TEST(OneDispatch, CharactersAddedAndRemovedBetweenFrames) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto cast = mixed_cast();
  crowdskin::Service svc;
  std::vector<int> chars, ids;
  std::vector<Member> members;
  auto add = [&](int c, int n) {
    chars.resize(std::max<std::size_t>(chars.size(), std::size_t(c) + 1), -1);
    chars[std::size_t(c)] = crowdskin::ServiceAccess::add_character(svc, cast[std::size_t(c)].lods);
    svc.set_method(chars[std::size_t(c)], cast[std::size_t(c)].method);
    for (int k = 0; k < n; ++k) {
      Member m;
      m.cast = c;
      m.desc = desc(k + 5 * c);
      crowdskin::InstanceDesc d = m.desc;
      d.character = chars[std::size_t(c)];
      ids.push_back(svc.add_instance(d));
      members.push_back(m);
    }
  };
  auto check = [&](const char* when) {
    SCOPED_TRACE(when);
    svc.set_time(0.3);
    svc.skin();
    svc.finish();
    svc.set_time(0.7);
    svc.skin();
    svc.finish();
    std::vector<std::vector<float>> crowd;
    std::vector<Member> live;
    for (std::size_t k = 0; k < members.size(); ++k) {
      if (ids[k] < 0) continue;
      const float* v = svc.vertices(ids[k]);
      crowd.emplace_back(v, v + std::size_t(svc.vertex_count(svc.instance(ids[k]).character, 0)) * svc.stream_floats());
      live.push_back(members[k]);
    }
    expect_each_alone_equal(cast, live, crowd, crowdskin::Layout::kInstanceMajor);
  };
  add(0, 9);
  add(1, 3);
  check("two characters");
  add(3, 20);
  check("a third added");
  for (std::size_t k = 0; k < members.size(); ++k)
    if (members[k].cast == 0) {
      svc.remove_instance(ids[k]);
      ids[k] = -1;
    }
  check("the first one's instances removed");
}

// The work list's chunk boundaries: two characters of different joint counts and vertex counts that
// no lane count divides, n instances each, in one launch per variant; both layouts. Each equals
// itself alone, and its first and last instance the double reference.
TEST(OneDispatch, ChunkBoundaries) {
  CROWDSKIN_REQUIRE_OPENCL();
  std::vector<Cast> cast(2);
  cast[0].lods = {cs::asset::make_synthetic(203, 9, 4)};
  cast[1].lods = {cs::asset::make_synthetic(517, 40, 4)};
  for (auto layout : {crowdskin::Layout::kInstanceMajor, crowdskin::Layout::kVertexMajor})
    for (int n : {1, 7, 8, 9, 15, 16, 17}) {
      SCOPED_TRACE(std::string(cs::skin::layout_name(layout)) + ", " + std::to_string(n) + " instances each");
      std::vector<Member> members;
      for (int c = 0; c < 2; ++c)
        for (int k = 0; k < n; ++k) members.push_back({c, desc(k), false, -1});
      crowdskin::FrameStats st;
      std::vector<crowdskin::ServiceAccess::BatchKernel> ran;
      const auto crowd = skin(cast, members, layout, &st, &ran);
      std::set<std::string> variants;
      for (const auto& r : ran) variants.insert(r.kernel);
      EXPECT_EQ(st.launches, variants.size());
      expect_each_alone_equal(cast, members, crowd, layout);
      for (int c = 0; c < 2; ++c) {
        const auto& ch = cast[std::size_t(c)].lods[0];
        const auto mesh = cs::ref::to_ref_mesh(ch);
        for (int k : {0, n - 1}) {
          cs::anim::InstanceSpec s;
          s.clip = 0;
          s.time_offset = 0.11 * k;
          s.speed = 0.8 + 0.03 * k;
          s.root = crowdskin::to_glm(crowdskin::Mat4::translation(k % 5, 0, k / 5));
          const auto want = cs::skin::reference_skin(cs::skin::Method::kDlb, mesh, cs::anim::instance_palette(ch, s, 0.7, cs::skin::Method::kDlb));
          const auto& v = crowd[std::size_t(c * n + k)];
          double e = 0;
          for (std::size_t x = 0; x < mesh.vertex_count(); ++x)
            e = std::max(e, glm::length(glm::dvec3(v[x * 6], v[x * 6 + 1], v[x * 6 + 2]) - want.positions[x]));
          EXPECT_LT(e, 1e-4) << "character " << c << " instance " << k;
        }
      }
    }
}

// The batches' outputs (sub-buffers of one arena) hold what vertices() reads, row by row.
TEST(OneDispatch, BatchOutputsAreTheirArenasRows) {
  CROWDSKIN_REQUIRE_OPENCL();
  crowdskin::Service svc;
  const int a = crowdskin::add_character(svc, cs::asset::make_synthetic(203, 9, 4));
  const int b = crowdskin::add_character(svc, cs::asset::make_synthetic(517, 40, 4));
  for (int k = 0; k < 21; ++k) {
    crowdskin::InstanceDesc d = desc(k);
    d.character = k % 2 ? a : b;
    svc.add_instance(d);
  }
  svc.set_time(0.5);
  svc.skin(Method::kDlb);
  svc.finish();
  std::set<cl_mem> buffers;
  for (const auto& o : svc.outputs()) {
    buffers.insert(o.buffer);
    const std::size_t stride = svc.instance_stride(o.character, o.lod);
    std::vector<float> all(stride * o.instances.size());
    crowdskin::ServiceAccess::read_output(svc, o, all.data(), all.size());
    for (std::size_t r = 0; r < o.instances.size(); ++r) {
      const float* v = svc.vertices(o.instances[r]);
      EXPECT_EQ(std::memcmp(v, all.data() + r * stride, svc.vertex_count(o.character) * svc.stream_floats() * sizeof(float)), 0)
          << "row " << r << " of character " << o.character;
    }
  }
  EXPECT_EQ(buffers.size(), svc.outputs().size());  // each batch its own view
  crowdskin::BatchOutput foreign = svc.outputs().front();
  foreign.buffer = nullptr;  // no batch's output: refused, not read
  float one = 0;
  try {
    crowdskin::ServiceAccess::read_output(svc, foreign, &one, 1);
    ADD_FAILURE() << "read_output took a buffer that is no batch's";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no batch's output of this Service"), std::string::npos) << e.what();
  }
}

// Each job refuses what it cannot run, saying what is wrong.
TEST(OneDispatch, JobsValidateTheirInput) {
  auto message = [](auto f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(nothing thrown)");
  };
  cs::engine::PaletteJob none;
  EXPECT_NE(message([&] { none.validate(); }).find("PaletteJob: no batches"), std::string::npos);
  const auto c = cs::asset::make_synthetic(50, 4, 4);
  cs::engine::ReachLimits reach{std::vector<double>(c.joints.size(), 1.0), std::vector<std::uint32_t>(c.joints.size(), 0)};
  cs::anim::InstanceSpec spec;
  std::vector<float> pal(4096);
  std::vector<cs::engine::PaletteBatch> batches(1);
  batches[0].character = &c;
  batches[0].reach = &reach;
  batches[0].palette = pal.data();
  batches[0].specs = {&spec, &spec};
  batches[0].when = {0.0};
  batches[0].ids = {0, 1};
  batches[0].stride = 16;
  cs::engine::ThreadPool pool(1);
  cs::engine::PaletteJob job{&batches, &pool};
  EXPECT_NE(message([&] { job.validate(); }).find("batch 0: needs one time and one id per lane"), std::string::npos);
  batches[0].when = {0.0, 0.0};
  batches[0].stride = 17;
  EXPECT_NE(message([&] { job.validate(); }).find("palette stride 17 for 2 lanes"), std::string::npos);
  batches[0].stride = 16;
  EXPECT_EQ(message([&] { job.validate(); }), "(nothing thrown)");

  cs::engine::DispatchJob dispatch;
  EXPECT_NE(message([&] { dispatch.validate(); }).find("DispatchJob: no device"), std::string::npos);
  cs::skin::ChunkSpec chunk;
  chunk.vertex_count = 10;
  chunk.joints = 4;
  chunk.instances = 3;
  chunk.stride = 8;
  EXPECT_NE(message([&] { chunk.validate(); }).find("palette stride 8 must be a multiple of 16"), std::string::npos);
  chunk.stride = 16;
  chunk.instances = 0;
  EXPECT_NE(message([&] { chunk.validate(); }).find("at least one instance"), std::string::npos);
}

// The engine plans a crowd too large for its memory limit in groups: the same number of groups for
// every character, whole tiles, within the limit; a limit that does not hold 16 of each is refused.
TEST(OneDispatch, GroupSizesFitTheLimit) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto a_char = cs::asset::make_synthetic(2000, 20, 4), b_char = cs::asset::make_synthetic(700, 30, 4);
  crowdskin::ServiceOptions probe_opt;
  crowdskin::Service probe(probe_opt);
  const int pa = crowdskin::add_character(probe, a_char), pb = crowdskin::add_character(probe, b_char);
  EXPECT_EQ(probe.group_sizes({pa, pb}, {300, 100}), (std::vector<std::uint32_t>{300, 100}));  // fits the default limit
  const std::size_t per_a = probe.instance_bytes(pa), per_b = probe.instance_bytes(pb);
  crowdskin::ServiceOptions o;
  o.memory_cap = probe.rest_bytes() + 100 * per_a + 40 * per_b;  // about a third of the crowd
  crowdskin::Service svc(o);
  const int a = crowdskin::add_character(svc, a_char), b = crowdskin::add_character(svc, b_char);
  const auto sizes = svc.group_sizes({a, b}, {300, 100});
  ASSERT_EQ(sizes.size(), 2u);
  EXPECT_EQ(sizes[0] % 16, 0u);
  EXPECT_EQ(sizes[1] % 16, 0u);
  EXPECT_LT(sizes[0], 300u);
  EXPECT_EQ((300 + sizes[0] - 1) / sizes[0], (100 + sizes[1] - 1) / sizes[1]) << sizes[0] << " " << sizes[1];  // the same groups
  EXPECT_LE(svc.rest_bytes() + sizes[0] * per_a + sizes[1] * per_b, svc.memory_limit());
  for (std::uint32_t k = 0; k < sizes[0]; ++k) {  // one group of each skins within the limit
    crowdskin::InstanceDesc d = desc(int(k));
    d.character = a;
    svc.add_instance(d);
  }
  for (std::uint32_t k = 0; k < sizes[1]; ++k) {
    crowdskin::InstanceDesc d = desc(int(k));
    d.character = b;
    svc.add_instance(d);
  }
  svc.skin();
  svc.finish();
  EXPECT_LE(svc.memory_used(), svc.memory_limit());
  crowdskin::ServiceOptions tiny;
  tiny.memory_cap = probe.rest_bytes() + 8 * per_a;
  crowdskin::Service none(tiny);
  const int n = crowdskin::add_character(none, a_char);
  try {
    none.group_sizes({n}, {100});
    ADD_FAILURE() << "no MemoryLimitError";
  } catch (const crowdskin::MemoryLimitError& e) {
    EXPECT_NE(std::string(e.what()).find("does not hold 16 instances of the character"), std::string::npos) << e.what();
  }
  EXPECT_THROW(svc.group_sizes({a}, {1, 2}), std::invalid_argument);
}
