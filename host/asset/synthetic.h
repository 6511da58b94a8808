// Synthetic characters for benchmarks and `crowdskin run synthetic:V,J,K`: V vertices in a unit box,
// J joints in a random tree, exactly K influences per vertex (distinct joints, random weights summing
// to 1, sorted), and a looping 2 s clip of random rigid joint motion (rotations within 60 degrees,
// small translations). Deterministic for a seed.
#pragma once

#include "asset/character.h"

#include <cstdint>
#include <string>

namespace cs::asset {

Character make_synthetic(std::uint32_t vertices, std::uint32_t joints, std::uint32_t influences, std::uint64_t seed = 7);

// Parses "synthetic:V,J,K"; returns false when `spec` does not start with "synthetic:". Throws
// std::invalid_argument for a malformed or out-of-range spec (1 <= K <= 8, K <= J, V >= 1).
bool parse_synthetic(const std::string& spec, std::uint32_t* v, std::uint32_t* j, std::uint32_t* k);

}  // namespace cs::asset
