// Blender 5.0 as an outside reference (issue 14): its glTF importer and its own armature deform,
// Preserve Volume off (LBS) and on (its DQS), against `crowdskin bake` with lbs and dlb, vertex by
// vertex (matched by rest position), at two key times of clip 0. Runs where a Python with Blender's
// module is found ($CROWDSKIN_BPY_PYTHON, else .venv-bpy/bin/python in the source tree, made by
// `scripts/setup.sh --blender`, else python3) and skips visibly elsewhere.
//
// LBS must agree on every model (glTF defines the skinned result as LBS). DQS must agree with DLB
// where the rig carries no scale; on scaled rigs Blender's DQS blends a per-bone scale matrix beside
// the dual quaternions (the two differ by design), so the figure is reported, not bounded.
#include "anim/crowd.h"
#include "asset/bounds.h"
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"
#include "asset/scaled_rigs.h"

#include "support/cli.h"
#include "support/files.h"
#include "support/opencl.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <tuple>

namespace {

constexpr double kLbsAgree = 1e-5;  // of the skinned extent: Blender works in float32, as the kernels do
constexpr double kRigidDqsAgree = 1e-5;

std::string bpy_python() {
  std::vector<std::string> tries;
  if (const char* e = std::getenv("CROWDSKIN_BPY_PYTHON")) tries.push_back(e);
  tries.push_back(std::string(CROWDSKIN_SOURCE_DIR) + "/.venv-bpy/bin/python");
  tries.push_back("python3");
  for (const auto& py : tries)
    if (std::system((py + " -c 'import bpy' >/dev/null 2>&1").c_str()) == 0) return py;
  return "";
}

struct Blender {
  std::vector<glm::dvec3> rest_data, rest_world, rest_pose;  // three places the importer may leave the rest positions
  std::vector<std::vector<glm::dvec3>> lbs, dqs;  // per time
};
Blender read_blender(const std::string& path) {
  const std::string b = cs::test::read_file(path);
  Blender out;
  if (b.size() < 8) return out;
  std::uint32_t n, times;
  std::memcpy(&n, b.data(), 4);
  std::memcpy(&times, b.data() + 4, 4);
  if (b.size() != 8 + std::size_t(n) * 24 * (3 + 2 * std::size_t(times))) return out;
  const char* p = b.data() + 8;
  auto read = [&](std::vector<glm::dvec3>& v) {
    v.resize(n);
    std::memcpy(v.data(), p, std::size_t(n) * 24);
    p += std::size_t(n) * 24;
  };
  read(out.rest_data);
  read(out.rest_world);
  read(out.rest_pose);
  out.lbs.resize(times);
  out.dqs.resize(times);
  for (std::uint32_t t = 0; t < times; ++t) {
    read(out.lbs[t]);
    read(out.dqs[t]);
  }
  return out;
}

// Each of crowdskin's rest vertices' Blender vertex: the nearest rest position (-1: none within
// 1e-5 of the diagonal); among vertices at the same position (the walker's bone tubes meet there,
// with other weights) the one at the same index, where the importer kept the file's order.
std::vector<int> match(const std::vector<glm::vec3>& ours, const std::vector<glm::dvec3>& theirs, double diagonal) {
  const double cell = 1e-3 * diagonal, near = 1e-5 * diagonal, same = 1e-7 * diagonal;  // same: float rounding of one position
  auto key = [&](const glm::dvec3& p) { return std::make_tuple(long(std::floor(p.x / cell)), long(std::floor(p.y / cell)), long(std::floor(p.z / cell))); };
  std::map<std::tuple<long, long, long>, std::vector<int>> grid;
  for (std::size_t i = 0; i < theirs.size(); ++i) grid[key(theirs[i])].push_back(int(i));
  std::vector<int> out(ours.size(), -1);
  for (std::size_t v = 0; v < ours.size(); ++v) {
    const glm::dvec3 p(ours[v]);
    const auto [x, y, z] = key(p);
    double best = near;
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find({x + dx, y + dy, z + dz});
          if (it == grid.end()) continue;
          for (int i : it->second)
            if (const double d = glm::length(theirs[std::size_t(i)] - p); d < best - same || (d <= best + same && i == int(v))) {
              best = d;
              out[v] = i;
            }
        }
  }
  return out;
}

// Two key times of clip 0 (a quarter and half way through its first channel's keys).
std::pair<double, double> key_times(const cs::asset::Character& c) {
  const auto& ch = c.clips.at(0).channels.at(0);
  const std::size_t n = ch.times.size();
  const double a = ch.times[std::max<std::size_t>(1, n / 4)], b = ch.times[std::max<std::size_t>(2, n / 2) < n ? std::max<std::size_t>(2, n / 2) : n - 1];
  return {a, b > a ? b : a + 0.25};
}

// `crowdskin bake` of one instance of clip 0 at times a and b: each frame's positions.
std::vector<std::vector<glm::dvec3>> bake(const std::string& model, const std::string& dir, const char* method, double a, double b, std::size_t V,
                                          std::size_t S) {
  char args[512];
  std::snprintf(args, sizeof args, " --instances 1 --clip 0 --method %s --format raw --time %.17g --fps %.17g --frames 2 -q", method, a, 1.0 / (b - a));
  const auto r = cs::test::run("bake " + model + " --out " + dir + args);
  EXPECT_EQ(r.code, 0) << r.out;
  std::vector<std::vector<glm::dvec3>> out;
  for (const char* f : {"/frame_000000.bin", "/frame_000001.bin"}) {
    const auto w = cs::test::read_floats(dir + f);
    EXPECT_EQ(w.size(), V * S) << dir << f;
    out.emplace_back(V);
    for (std::size_t v = 0; v < V && w.size() == V * S; ++v) out.back()[v] = glm::dvec3(w[v * S], w[v * S + 1], w[v * S + 2]);
  }
  std::filesystem::remove_all(dir);
  return out;
}

struct Figures {
  double lbs{0}, dqs{0};  // worst over both times, of the skinned extent: ours against Blender's
  double dlb_lbs{0}, dqs_lbs{0};  // our DLB and Blender's DQS against glTF's LBS (ours), for scale
  std::size_t unmatched{0};
};

Figures compare(const std::string& py, const std::string& model, const std::string& work) {
  Figures f;
  const cs::asset::Character c = cs::asset::load_gltf(model);
  const auto [a, b] = key_times(c);
  const std::size_t V = c.mesh.vertex_count(), S = c.mesh.tangents.empty() ? 6 : 10;
  const auto lbs = bake(model, work + "/lbs", "lbs", a, b, V, S), dlb = bake(model, work + "/dlb", "dlb", a, b, V, S);
  char cmd[2048];
  std::snprintf(cmd, sizeof cmd, "%s %s/scripts/blender_skin.py '%s' '%s/blender.bin' 0 %.17g %.17g >%s/blender.log 2>&1", py.c_str(), CROWDSKIN_SOURCE_DIR,
                model.c_str(), work.c_str(), a, b, work.c_str());
  EXPECT_EQ(std::system(cmd), 0) << cs::test::read_file(work + "/blender.log");
  const Blender bl = read_blender(work + "/blender.bin");
  if (bl.lbs.size() != 2) {
    ADD_FAILURE() << model << ": Blender's output unreadable\n" << cs::test::read_file(work + "/blender.log");
    f.unmatched = V;
    return f;
  }
  const double diagonal = std::max(cs::asset::bounds_of(c.mesh.positions).diagonal(), 1e-12);
  // Where the importer kept the file's vertex order (every rest position where ours is), that order;
  // else the nearest rest positions, from whichever of Blender's three matches most vertices.
  std::vector<int> m;
  for (const auto* rest : {&bl.rest_data, &bl.rest_world, &bl.rest_pose}) {
    bool same_order = rest->size() == V;
    for (std::size_t v = 0; v < V && same_order; ++v) same_order = glm::length((*rest)[v] - glm::dvec3(c.mesh.positions[v])) <= 1e-5 * diagonal;
    if (same_order) {
      m.resize(V);
      for (std::size_t v = 0; v < V; ++v) m[v] = int(v);
      break;
    }
    const auto other = match(c.mesh.positions, *rest, diagonal);
    if (m.empty() || std::count(other.begin(), other.end(), -1) < std::count(m.begin(), m.end(), -1)) m = other;
  }
  for (int t = 0; t < 2; ++t) {
    const double extent = std::max(cs::asset::bounds_of(lbs[std::size_t(t)]).diagonal(), 1e-30);
    for (std::size_t v = 0; v < V; ++v) {
      if (m[v] < 0) {
        f.unmatched += t == 0;
        continue;
      }
      f.lbs = std::max(f.lbs, glm::length(lbs[std::size_t(t)][v] - bl.lbs[std::size_t(t)][std::size_t(m[v])]) / extent);
      f.dqs = std::max(f.dqs, glm::length(dlb[std::size_t(t)][v] - bl.dqs[std::size_t(t)][std::size_t(m[v])]) / extent);
      f.dlb_lbs = std::max(f.dlb_lbs, glm::length(dlb[std::size_t(t)][v] - lbs[std::size_t(t)][v]) / extent);
      f.dqs_lbs = std::max(f.dqs_lbs, glm::length(bl.dqs[std::size_t(t)][std::size_t(m[v])] - lbs[std::size_t(t)][v]) / extent);
    }
  }
  return f;
}

}  // namespace

TEST(Blender, LbsAndDqsAgainstCrowdskinBake) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string py = bpy_python();
  if (py.empty())
    GTEST_SKIP() << "Blender's Python module (bpy) is not importable: `scripts/setup.sh --blender` installs bpy==5.0.1 into .venv-bpy "
                    "(or set CROWDSKIN_BPY_PYTHON); the comparison with Blender did not run";
  const std::string work = cs::test::temp_dir("blender");
  std::vector<std::string> models;
  for (const auto& r : cs::asset::scaled_rigs()) {
    models.push_back(work + "/" + r.name + ".glb");
    cs::asset::save_gltf(r.character, models.back());
  }
  for (const auto& g : cs::asset::generated_assets()) models.push_back(cs::asset::assets_dir() + "/" + g.file);
  if (cs::test::have_shared_gltf())
    for (const char* rel : {"CesiumMan/glTF-Binary/CesiumMan.glb", "RiggedSimple/glTF-Binary/RiggedSimple.glb", "RiggedFigure/glTF-Binary/RiggedFigure.glb"})
      models.push_back(cs::test::shared(rel));
  else
    std::printf("shared glTF models not found (%s): the comparison runs on the generated ones only\n", cs::test::shared_gltf_dir().c_str());
  // Where Blender's importer changes the mesh so that rest positions cannot be matched: those
  // vertices are counted, not compared.
  const std::map<std::string, std::string> importer_changes = {
      {"attachments_x100.glb", "the single-joint skins become bone-parented meshes, outside the Armature modifier"},
      {"scaled_arm.glb", "the mesh is divided by the root joint's rest scale (1, 1.2, 1.2), which a Blender bone cannot hold"}};
  std::printf("| model | scale path (dlb) | lbs vs Blender LBS | dlb vs Blender DQS | dlb vs LBS | Blender DQS vs LBS | vertices not matched |\n"
              "|---|---|---|---|---|---|---|\n");
  for (const auto& model : models) {
    SCOPED_TRACE(model);
    const cs::asset::Character c = cs::asset::load_gltf(model);
    const auto scale = cs::anim::rig_scale(c);
    const Figures f = compare(py, model, work);
    const std::string file = std::filesystem::path(model).filename().string();
    if (!importer_changes.count(file)) {
      EXPECT_EQ(f.unmatched, 0u) << "vertices without a Blender vertex at their rest position";
    }
    EXPECT_LT(f.lbs, kLbsAgree);
    if (scale.path == cs::skin::ScalePath::kRigid) {
      EXPECT_LT(f.dqs, kRigidDqsAgree);
    }
    std::printf("| %s | %s | %.2e | %.2e | %.2e | %.2e | %zu of %zu%s%s |\n", file.c_str(), cs::skin::scale_path_name(scale.path), f.lbs, f.dqs,
                f.dlb_lbs, f.dqs_lbs, f.unmatched, c.mesh.vertex_count(), importer_changes.count(file) ? ": " : "",
                importer_changes.count(file) ? importer_changes.at(file).c_str() : "");
  }
  std::filesystem::remove_all(work);
}

// The script's bad inputs: an animation the file does not have, and a file that is not glTF, each
// exit 2 with the file named and what is wrong.
TEST(Blender, TheScriptRefusesBadInputWithAMessage) {
  const std::string py = bpy_python();
  if (py.empty()) GTEST_SKIP() << "Blender's Python module (bpy) is not importable: `scripts/setup.sh --blender`; the script's checks did not run";
  const std::string work = cs::test::temp_dir("blender-bad");
  auto script = [&](const std::string& model, int clip) {
    const std::string cmd = py + " " + CROWDSKIN_SOURCE_DIR + "/scripts/blender_skin.py '" + model + "' " + work + "/out.bin " + std::to_string(clip) +
                            " 0.25 >" + work + "/log 2>&1";
    const int st = std::system(cmd.c_str());
    return std::make_pair(WIFEXITED(st) ? WEXITSTATUS(st) : -1, cs::test::read_file(work + "/log"));
  };
  const std::string walker = cs::asset::assets_dir() + "/crowd_walker.glb";
  auto [code, log] = script(walker, 7);
  EXPECT_EQ(code, 2) << log;
  EXPECT_NE(log.find(walker + ": no animation 'Anim_7' (Blender has"), std::string::npos) << log;
  std::ofstream(work + "/broken.glb") << "glTF this is not a model";
  std::tie(code, log) = script(work + "/broken.glb", 0);
  EXPECT_EQ(code, 2) << log;
  EXPECT_NE(log.find(work + "/broken.glb: "), std::string::npos) << log;
  std::filesystem::remove_all(work);
}
