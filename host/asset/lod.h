// Levels of detail of a character: meshes of one skeleton, LOD 0 the finest. From mesh nodes named
// as exporters name them ("Body_LOD0", "Body_LOD1", "hair.lod2": a suffix LOD<k>, any case, after
// '_', '.', '-', ' ' or nothing), or from several files of the same skeleton.
#pragma once

#include "asset/character.h"

#include <string>
#include <vector>

namespace cs::asset {

// The LOD a node name carries (its LOD<k> suffix), or -1.
int lod_of_name(const std::string& name);

// The character's LODs from its mesh nodes' names: one Character per LOD (the skeleton, clips and
// every part without a LOD suffix in each, the parts of that LOD only), or {c} when no part is
// named for a LOD. Throws std::invalid_argument naming the file when the LODs are not 0..n.
std::vector<Character> split_lods(const Character& c);

// `base` with the mesh of `lod` (a file of the same skeleton): the same palette joints, by name and
// in order, with the same inverse bind matrices (to 1e-4 of their size). Throws
// std::invalid_argument naming `lod`'s file and the first joint that differs.
Character with_mesh_of(const Character& base, const Character& lod);

}  // namespace cs::asset
