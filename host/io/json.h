// The commands' JSON outputs: their schema version and string escaping.
#pragma once

#include <string>

namespace cs::io {

// Every JSON output carries "schema_version": this. 2: methods keyed by name everywhere, devices in
// an object, "vertex_format" for the output format (1: the unversioned outputs before).
inline constexpr int kJsonSchemaVersion = 2;

// `s` as the inside of a JSON string literal.
std::string json_escape(const std::string& s);

}  // namespace cs::io
