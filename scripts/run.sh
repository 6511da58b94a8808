#!/usr/bin/env bash
# The main job: set up, build (Release), list the OpenCL devices, run the reference demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
./build/crowdskin devices
./build/crowdskin demo
