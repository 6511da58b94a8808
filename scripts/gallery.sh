#!/usr/bin/env bash
# Renders the gallery of the paper's artefacts into docs/gallery/ (and prints the measured errors).
# Usage: scripts/gallery.sh   (needs a Release build: scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x build/crowdskin ] || scripts/build.sh
cs=./build/crowdskin
out=docs/gallery
mkdir -p "$out"
# Fig. 4 / 14: the candy wrapper at 180 degrees of twist: LBS collapses, DLB keeps the volume.
$cs render assets/candy_wrapper.glb --method lbs,dlb --time 2 --view 55,25 --size 1000x420 --color checker --out $out/candy_wrapper_lbs_dlb.png
# Fig. 6: QLB blends translations about the origin: with the arm 3 units away it drifts; DLB does not.
$cs render assets/candy_wrapper.glb --method qlb,dlb --time 1.5 --offset 0,1,0 --view 0,0 --size 1000x500 --color checker --out $out/qlb_drift.png
# Fig. 20: per-vertex antipodality takes the short way: from 179 to 181 degrees DLB flips; LBS does not.
$cs render assets/candy_wrapper.glb --method dlb,lbs --time 1.98889,2.01111 --view 55,25 --size 1200x600 --color checker --out $out/flip_179_181.png
# Fig. 13: a scaled arm flexing: two-phase DLB against LBS of the same scaled joints.
$cs render assets/scaled_arm.glb --method lbs,dlb-scale --clip flex --time 0.6 --view 20,70 --size 1000x420 --out $out/scaled_arm.png
# Fig. 25: DLB against DIB on the bundled character, coloured by the distance (the paper: at most 0.29 units).
$cs render --method dlb --color error --against dib --time 0.25 --size 700x700 --out $out/dlb_vs_dib_error.png
# The OpenCL kernel against the double-precision reference, same colouring.
$cs render --method dlb --color error --against kernel --time 0.25 --size 700x700 --out $out/kernel_vs_reference.png
# Issue 08: LBS against DLB on rigs that carry scale as exporters write it (asset/scaled_rigs.h),
# a row each, framed on its own mesh: DLB agrees with glTF's LBS wherever a vertex has one matrix.
rigs=$(mktemp -d)
$cs gen-assets --scaled-rigs "$rigs" >/dev/null
list=""
for r in walker_armature_0.01 walker_x100_compensated attachments_x100 walker_animated_scale walker_shear walker_mirrored; do
  list="$list${list:+,}$rigs/$r.glb"
done
$cs render "$list" --method lbs,dlb --time 0.3 --view 30,10 --size 900x1800 --out $out/scaled_rigs.png
# Issue 14: the stretchy rigs (non-uniform scale animated on parented chains, at armature scale 1
# and under 0.01), LBS, DLB and DLB-scale at two times, coloured by the distance to LBS (of each row's
# diagonal): the 0.01 row is the 1.0 row scaled, blends included.
list=""
for r in walker_stretchy walker_stretchy_armature_0.01 walker_squash_stretch walker_inherited_shear_armature_0.01; do
  list="$list${list:+,}$rigs/$r.glb"
done
$cs render "$list" --method lbs,dlb,dlb-scale --time 0.25,0.6 --color error --against lbs --view 30,10 --size 2100x1700 --out $out/stretchy_rigs.png
rm -rf "$rigs"
# A crowd frame.
$cs render --method dlb --instances 36 --time 0.3 --view 35,25 --size 1200x800 --out $out/crowd.png
ls -la $out
