// The project's own assets, made procedurally (`crowdskin gen-assets`):
//   candy_wrapper.glb  two joints, a twist clip from 0 to 240 degrees, 180 at t = 2 s (paper, Fig. 4, 20)
//   crowd_walker.glb   the default model: about 5000 vertices, 52 joints, 4 smooth influences,
//                      looping "walk" and "idle" clips (the paper's model size)
//   tentacle8.glb      an 8-joint chain with 5 to 8 influences per vertex (JOINTS_1 / WEIGHTS_1), "wave"
//   scaled_arm.glb     a 3-joint arm whose joints are scaled (rest and animated non-uniform scale), "flex"
#pragma once

#include "asset/character.h"

#include <string>
#include <vector>

namespace cs::asset {

Character make_candy_wrapper_character();
Character make_crowd_walker();
Character make_tentacle8();
Character make_scaled_arm();

struct GeneratedAsset {
  std::string file;  // name inside the assets folder
  Character (*make)();
};
const std::vector<GeneratedAsset>& generated_assets();

// The bundled default character, as the commands find it: $CROWDSKIN_ASSETS/crowd_walker.glb, else
// share/crowdskin/assets of the installed prefix (found from where the library was loaded, or, for a
// static library in a program installed elsewhere, the prefix it was configured for), else the
// source tree's assets/ folder (compiled in, for a build that is not installed).
std::string default_model_path();
std::string assets_dir();

}  // namespace cs::asset
