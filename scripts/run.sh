#!/usr/bin/env bash
# The main job: set up, build (Release), list the OpenCL devices, run the reference demo, then
# animate and skin the bundled crowd character (1000 instances, 60 frames, every method).
# Extra arguments go to `crowdskin run` (e.g. scripts/run.sh synthetic:5002,54,4 --instances 4096).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
./build/crowdskin devices
./build/crowdskin demo
./build/crowdskin run "$@"
