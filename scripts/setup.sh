#!/usr/bin/env bash
# Set up gearwear-ccx on a Debian machine: CalculiX and gmsh's system libraries from apt
# (only what is missing), a virtual environment in .venv, and the package installed from
# this checkout (non-editable, as users get it). Safe to run again; prints what it does.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(
  calculix-ccx                      # the solver, ccx 2.20 on Debian 12
  libglu1-mesa libgl1 libxrender1 libxcursor1 libxfixes3 libxext6 libxft2
  libfontconfig1 libxinerama1 libx11-6 libgomp1   # loaded by the gmsh wheel's libgmsh.so
)
missing=()
for pkg in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" \
    || missing+=("$pkg")
done
PY=${PYTHON:-python3}
if ! "$PY" -c 'import sys; assert sys.version_info >= (3, 11)' 2>/dev/null; then
  missing+=(python3 python3-venv)
elif ! "$PY" -c 'import ensurepip, venv' 2>/dev/null; then
  missing+=(python3-venv)
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing with apt-get: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
fi
command -v ccx >/dev/null || { echo "setup: ccx still not on PATH after apt-get" >&2; exit 1; }

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
echo "setup: installing gearwear-ccx and test tools into .venv"
.venv/bin/python -m pip install -q --upgrade ".[test]"
.venv/bin/gearwear --version
