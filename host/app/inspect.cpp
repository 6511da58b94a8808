#include "app/inspect.h"

#include "anim/crowd.h"
#include "io/json.h"
#include "skin/contract.h"

#include <cstdio>
#include <sstream>

namespace cs::app {

std::string inspect_text(const std::string& model, const asset::Character& c) {
  std::ostringstream o;
  char line[512];
  std::snprintf(line, sizeof line, "%s\n  %zu nodes, %zu palette joints in %zu skins, %zu parts, %zu vertices, %zu triangles, max %d influences%s\n",
                model.c_str(), c.nodes.size(), c.joints.size(), c.skins.size(), c.parts.size(), c.mesh.vertex_count(), c.indices.size() / 3,
                c.max_influences(), c.has_tangents() ? ", tangents" : "");
  o << line;
  for (std::size_t i = 0; i < c.parts.size(); ++i) {
    const auto& p = c.parts[i];
    std::snprintf(line, sizeof line, "  part %zu: node %d mesh %d primitive %d, %u vertices from %u, skin %d, %d influences (%s path)\n", i,
                  p.node, p.mesh, p.primitive, p.vertex_count, p.vertex_offset, p.skin, p.max_influences,
                  p.fits_fast_path() ? "4-influence" : "8-influence");
    o << line;
  }
  for (const auto& cl : c.clips) {
    std::snprintf(line, sizeof line, "  clip '%s': %zu channels, keys %.4f..%.4f s\n", cl.name.c_str(), cl.channels.size(), cl.start, cl.end);
    o << line;
  }
  o << "  scale: " << anim::rig_scale(c).summary() << "\n";
  for (const auto& w : c.warnings) o << "  warning: " << w << "\n";
  return o.str();
}

std::string inspect_json(const std::string& model, const asset::Character& c) {
  std::ostringstream o;
  o.precision(9);
  auto str = [](const std::string& s) { return "\"" + io::json_escape(s) + "\""; };
  auto list = [&](const std::vector<std::string>& v) {
    std::string r = "[";
    for (std::size_t k = 0; k < v.size(); ++k) r += (k ? ", " : "") + str(v[k]);
    return r + "]";
  };
  o << "{\"schema_version\": " << io::kJsonSchemaVersion << ", \"model\": " << str(model) << ", \"nodes\": " << c.nodes.size()
    << ", \"joints\": " << c.joints.size() << ", \"skins\": " << c.skins.size() << ", \"vertices\": " << c.mesh.vertex_count()
    << ", \"triangles\": " << c.indices.size() / 3 << ", \"max_influences\": " << c.max_influences()
    << ", \"tangents\": " << (c.has_tangents() ? "true" : "false") << ", \"parts\": [";
  for (std::size_t i = 0; i < c.parts.size(); ++i) {
    const auto& p = c.parts[i];
    o << (i ? ", " : "") << "{\"node\": " << p.node << ", \"mesh\": " << p.mesh << ", \"primitive\": " << p.primitive
      << ", \"vertex_offset\": " << p.vertex_offset << ", \"vertices\": " << p.vertex_count << ", \"skin\": " << p.skin
      << ", \"max_influences\": " << p.max_influences << "}";
  }
  o << "], \"clips\": [";
  for (std::size_t i = 0; i < c.clips.size(); ++i) {
    const auto& cl = c.clips[i];
    o << (i ? ", " : "") << "{\"name\": " << str(cl.name) << ", \"channels\": " << cl.channels.size() << ", \"start\": " << cl.start
      << ", \"end\": " << cl.end << "}";
  }
  const anim::RigScale s = anim::rig_scale(c);
  o << "], \"scale\": {\"kind\": " << str(s.kind) << ", \"animated\": " << (s.animated ? "true" : "false")
    << ", \"scale_path\": " << str(skin::scale_path_name(s.path)) << ", \"scale_path_reason\": " << str(s.path_reason)
    << ", \"mirrored\": " << list(s.mirrored) << ", \"singular\": " << list(s.singular) << ", \"singular_where\": " << str(s.singular_where)
    << "}, \"warnings\": " << list(c.warnings) << "}\n";
  return o.str();
}

}  // namespace cs::app
