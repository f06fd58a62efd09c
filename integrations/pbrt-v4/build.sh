#!/usr/bin/env bash
# Adds multibounce's models to a pbrt-v4 checkout and builds it (CPU only):
#
#   bash integrations/pbrt-v4/build.sh PBRT_SRC [BUILD_DIR]
#
# PBRT_SRC: a clone of github.com/mmp/pbrt-v4 with its submodules (git clone --recursive),
# at the commit this was built and measured against (PINNED below; another commit is tried
# with a warning). BUILD_DIR defaults to PBRT_SRC/build-multibounce. The script
#   1. builds the C API's static library (cargo build --release -p multibounce-capi);
#   2. copies integrations/pbrt-v4/src/* into PBRT_SRC/src/pbrt/ and applies
#      integrations/pbrt-v4/pbrt-v4.patch (29 lines in six files; skipped when applied);
#   3. configures with CMake (Release, no GPU) and builds the `pbrt` executable.
# Then `conductor`, `dielectric` and `coatedconductor` take "string multibounce" "MODEL"
# (docs/PBRT_V4.md); without it pbrt-v4 renders as before. Needs cargo, CMake >= 3.12, a
# C++17 compiler and pbrt-v4's own dependencies (zlib; OpenEXR is built from its submodule
# unless installed). Extra CMake arguments: PBRT_CMAKE_ARGS.
set -euo pipefail
PINNED=5f7a606806a4ac7b939131ded9d7a30ebd02416e
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
if [ $# -lt 1 ] || [ "$1" = -h ] || [ "$1" = --help ]; then
  sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'
  exit $([ $# -lt 1 ] && echo 2 || echo 0)
fi
src="$(cd "$1" && pwd)"
build="${2:-$src/build-multibounce}"
[ -f "$src/src/pbrt/bxdfs.h" ] || { echo "build.sh: $src is not a pbrt-v4 checkout (no src/pbrt/bxdfs.h)" >&2; exit 2; }
commit="$(git -C "$src" rev-parse HEAD 2>/dev/null || echo unknown)"
if [ "$commit" != "$PINNED" ]; then
  echo "build.sh: warning: pbrt-v4 at $commit, not $PINNED (the commit this patch was made and measured for)" >&2
fi
(cd "$root" && cargo build --release --locked -p multibounce-capi --quiet)
lib="$root/target/release/libmultibounce_capi.a"
cp "$here"/src/multibounce_bxdf.h "$here"/src/multibounce_material.h "$here"/src/multibounce_material.cpp "$src/src/pbrt/"
if git -C "$src" apply --reverse --check "$here/pbrt-v4.patch" 2>/dev/null; then
  echo "build.sh: the patch is already applied"
else
  git -C "$src" apply "$here/pbrt-v4.patch" || {
    echo "build.sh: the patch does not apply to this pbrt-v4 (see docs/PBRT_V4.md for the six edits by hand)" >&2
    exit 1
  }
fi
generator=()
command -v ninja > /dev/null && generator=(-G Ninja)
# shellcheck disable=SC2086
cmake -S "$src" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release \
  -DPBRT_BUILD_NATIVE_EXECUTABLE=OFF -DBUILD_TESTING=OFF \
  -DMULTIBOUNCE_CAPI_DIR="$root/crates/multibounce-capi" -DMULTIBOUNCE_CAPI_LIB="$lib" \
  ${PBRT_CMAKE_ARGS:-}
cmake --build "$build" --target pbrt_exe -j "${JOBS:-$(nproc)}"
echo "built $build/pbrt"
