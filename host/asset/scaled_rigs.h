// Rigs that carry scale the way exporters write it (issue 08's test material), made from the
// bundled walker and a small attachment rig in memory: the tests, `crowdskin gen-assets
// --scaled-rigs DIR` and the gallery (docs/gallery/scaled_rigs.png) use them.
#pragma once

#include "asset/character.h"

#include <string>
#include <vector>

namespace cs::asset {

struct ScaledRig {
  std::string name;         // file stem: walker_armature_0.01, ...
  std::string description;  // one line: what the scale is and what path the DQ methods take
  Character character;
};
// walker_armature_0.01      the walker under an armature node scaled 0.01, inverse binds unchanged
//                           (every M_j a rigid motion times 0.01: the shared path)
// walker_armature_100       the walker under an armature node scaled x100, inverse binds unchanged (the
//                           skinned result 100 times the rest mesh, as three.js's RobotExpressive: shared)
// walker_x100_compensated   the walker at x100 under a x100 armature whose inverse binds compensate it,
//                           every joint's scale 1 +- 3e-6 (an exporter's unit scale: the rigid path)
// attachments_x100          boxes rigidly attached under joints of a x100 armature scaled x100 and
//                           x0.227, and a skinned tube over them (uniform scales only: the uniform path)
// walker_animated_scale     the walk with a non-uniform scale channel on the left elbow (1, 1 + 0.6 s, 1 + 0.6 s),
//                           s = sin^2 of the walk's phase: rigid at s = 0, general otherwise
// walker_shear              the left shoulder scaled (1, 1.7, 1) with its children rotating under it (shear)
// walker_mirrored           the left shoulder mirrored (scale -1, 1, 1), propagated to the arm
// Stretchy rigs (issue 14), every one on the general path:
// walker_stretchy           stretch-to chains on the spine (spine1..3, along y), the left arm (shoulder,
//                           elbow, wrist, along x) and the left leg (thigh, knee, along y): each joint's
//                           own axis q = 1 + 0.3 sin(2 pi t / T + 0.9 k), the others 1 / sqrt q (volume
//                           kept), k the joint's place in its chain; the children inherit (shear)
// walker_stretchy_armature_0.01   the same under an armature scaled 0.01 (the rig issue 14 found torn)
// walker_squash_stretch     the hips (1 / sqrt q, q, 1 / sqrt q), q = 1 + 0.25 sin(2 pi t / T): the whole body
// walker_inherited_shear_armature_0.01   spine3 scaled (1 + 0.5 s, 1 - 0.2 s, 1 + 0.2 s), s = sin^2(pi t / T),
//                           its children (clavicles, arms, neck) rotating under it, under a 0.01 armature
std::vector<ScaledRig> scaled_rigs();

}  // namespace cs::asset
