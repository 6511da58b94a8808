#!/usr/bin/env bash
# Installs the Debian packages crowdskin needs, only those that are missing (Debian 12, as root or
# with sudo). Safe to run again. --blender also installs Blender's Python module (bpy==5.0.1, about
# 1 GB from PyPI) into .venv-bpy, for the comparison with Blender (tests/blender/blender_test.cpp).
set -euo pipefail
blender=false
[ "${1:-}" = "--blender" ] && blender=true
packages=(build-essential cmake pkg-config
  pocl-opencl-icd ocl-icd-opencl-dev opencl-c-headers opencl-clhpp-headers clinfo
  libglm-dev libtinygltf-dev nlohmann-json3-dev libstb-dev libssl-dev libcli11-dev
  libgtest-dev libbenchmark-dev
  libopenexr-dev libpng-dev libxxhash-dev openmpi-bin strace)
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "crowdskin setup: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# Python packages of the bake's USD export (Pixar's usd-core) and the manifest schema check, from PyPI.
python=${CROWDSKIN_PYTHON:-python3}
if ! "$python" -c 'import pxr.Usd, numpy, jsonschema' 2>/dev/null; then
  echo "crowdskin setup: installing usd-core numpy jsonschema for $python (pip)"
  if ! "$python" -m pip --version >/dev/null 2>&1; then  # Debian's own python3 comes without pip
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends python3-pip >/dev/null
  fi
  pip_args=(install --quiet --disable-pip-version-check usd-core numpy jsonschema)
  # Debian 12's python3 is "externally managed" (PEP 668): pip then needs --break-system-packages.
  "$python" -m pip "${pip_args[@]}" 2>/dev/null || "$python" -m pip "${pip_args[@]}" --break-system-packages 2>&1 | grep -v "as the 'root' user" || true
  "$python" -c 'import pxr.Usd, numpy, jsonschema' || { echo "crowdskin setup: pip could not install usd-core numpy jsonschema" >&2; exit 1; }
fi
if $blender; then
  venv="$(cd "$(dirname "$0")/.." && pwd)/.venv-bpy"
  if ! "$venv/bin/python" -c 'import bpy' 2>/dev/null; then
    echo "crowdskin setup: installing bpy==5.0.1 into $venv (pip)"
    "$python" -m venv "$venv" 2>/dev/null || {
      $sudo apt-get update -qq
      DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends python3-venv >/dev/null
      "$python" -m venv "$venv"
    }
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check bpy==5.0.1
    "$venv/bin/python" -c 'import bpy' || { echo "crowdskin setup: bpy does not import in $venv" >&2; exit 1; }
  fi
fi
echo "crowdskin setup: all packages present"
