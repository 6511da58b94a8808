// A loaded character's rest mesh as the reference's double-precision mesh.
#pragma once

#include "asset/character.h"
#include "ref/mesh.h"

namespace cs::ref {

Mesh to_ref_mesh(const asset::Character& c);

}  // namespace cs::ref
