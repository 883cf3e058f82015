#!/usr/bin/env bash
# Build CalculiX ccx 2.20 from Debian 12's own source package (calculix-ccx 2.20-1, the
# same sources and patches as the apt binary) with -O3 instead of Debian's -O2, and
# install it as DEST (default /usr/local/bin/ccx-o3). The same results as the apt ccx to
# the digits ccx prints, in 0.94 of its ccx time on the seed's Model 2 (benchmarks/RESULTS.md,
# round 3: item new_ccx_o3). Needs apt-get (root or sudo) for compilers and headers.
#
#     bash scripts/build_ccx.sh [DEST]      then: gearwear run ... --ccx DEST
#
# CCX_OPT replaces -O3, e.g. CCX_OPT="-O2 -g -fno-omit-frame-pointer" for a ccx that
# `perf record -g` can resolve into ccx's own routines (Debian's binary is stripped).
#
# Portable: no -march=native, so a binary built in a Docker image runs on any x86-64.
# The source index goes to a temporary folder: the machine's apt sources are not changed.
set -euo pipefail
DEST=${1:-/usr/local/bin/ccx-o3}
OPT=${CCX_OPT:--O3}
VERSION=2.20-1
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"

echo "build_ccx: installing the compilers and headers with apt-get"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
  gfortran gcc make libspooles-dev libarpack2-dev dpkg-dev xz-utils bzip2 >/dev/null

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
chmod 755 "$work"  # apt's download user reads and writes in it
mkdir -p "$work/lists/partial"
echo "deb-src http://deb.debian.org/debian bookworm main" > "$work/sources.list"
apt_src=(-o Dir::Etc::SourceList="$work/sources.list" -o Dir::Etc::SourceParts=/dev/null
         -o Dir::State::Lists="$work/lists")
echo "build_ccx: fetching Debian's source package calculix-ccx $VERSION"
apt-get "${apt_src[@]}" update -qq
(cd "$work" && apt-get "${apt_src[@]}" source -qq "calculix-ccx=$VERSION" >/dev/null 2>&1)
src=$(echo "$work"/calculix-ccx-*/ccx_2.20/src)
[ -f "$src/Makefile" ] || { echo "build_ccx: no ccx sources in $work" >&2; exit 1; }

# Debian's own defines (debian/rules), $OPT for C and Fortran
echo "build_ccx: compiling (a few minutes on 2 cores)"
make -C "$src" -j"$(nproc)" ccx_2.20 \
  CFLAGS="-w $OPT -I/usr/include/spooles -DARCH=\"Linux\" -DSPOOLES -DARPACK -DMATRIXSTORAGE -DUSE_MT=1" \
  FFLAGS="-w $OPT -fallow-argument-mismatch" >"$work/build.log" 2>&1 \
  || { tail -20 "$work/build.log" >&2; exit 1; }
$SUDO install -m 0755 "$src/ccx_2.20" "$DEST"
echo "build_ccx: installed $DEST"
