#!/usr/bin/env bash
# Builds the native Mitsuba 3 plugin `multibounce` against the Mitsuba 3 wheel of a Python
# and installs it next to Mitsuba's own plugins, so that XML scenes, the `mitsuba` command
# and `mi.load_dict` find <bsdf type="multibounce"> with no Python call.
#
#   bash integrations/mitsuba3/build.sh [--python PY] [--out DIR] [--no-llvm]
#
#   --python PY  the Python whose `mitsuba` package gets the plugin (default: python3)
#   --out DIR    write DIR/plugins/multibounce.so instead of installing into the wheel
#                (then `mi.file_resolver().prepend(DIR)` before loading a scene)
#   --no-llvm    scalar_rgb and scalar_spectral only (faster to build)
#
# Needs cargo, a C++17 compiler, and in that Python: mitsuba 3.9 and nanobind 2.14 (the
# headers the wheel leaves out: nanobind's intrusive counter and tsl::robin_map), e.g.
# `PY -m pip install "mitsuba==3.9.*" "nanobind==2.14.0"`.
set -euo pipefail
cd "$(dirname "$0")/../.."
py=python3 out="" llvm=1
while [ $# -gt 0 ]; do
  case "$1" in
    --python) py="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --no-llvm) llvm=0; shift ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "build.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
paths="$("$py" - <<'PYEOF'
import os, sys
try:
    import mitsuba, drjit
except ImportError as e:
    sys.exit(f"build.sh: this Python has no Mitsuba 3 ({e}): pip install 'mitsuba==3.9.*'")
try:
    import nanobind
except ImportError:
    sys.exit("build.sh: this Python has no nanobind (the wheel lacks two of its headers): pip install 'nanobind==2.14.0'")
if not mitsuba.__version__.startswith("3.9"):
    sys.exit(f"build.sh: Mitsuba {mitsuba.__version__} found; the plugin is built and tested against 3.9")
print(os.path.dirname(mitsuba.__file__), os.path.dirname(drjit.__file__), os.path.dirname(nanobind.__file__))
PYEOF
)"
read -r mi dr nb <<< "$paths"
cargo build --release --locked -p multibounce-capi --quiet
dest="${out:-$mi}/plugins"
mkdir -p "$dest"
# MB_MARCH: only for the test that the layout guard fires (the wheel is built for haswell).
flags=(-std=c++17 -O3 -march="${MB_MARCH:-haswell}" -fPIC -shared -fvisibility=hidden
  -DMI_ENABLE_LLVM=1 -DMI_ENABLE_CUDA=1 -DMI_ENABLE_EMBREE=1 -DMI_ENABLE_AUTODIFF=1)
[ "$llvm" = 1 ] && flags+=(-DMB_WITH_LLVM=1)
tmp="$(mktemp "$dest/.multibounce.XXXXXX.so")"
trap 'rm -f "$tmp"' EXIT
"${CXX:-c++}" "${flags[@]}" \
  -I "$mi/include" -I "$dr/include" -I "$nb/include" -I "$nb/ext/robin_map/include" \
  -I crates/multibounce-capi/include \
  integrations/mitsuba3/multibounce.cpp target/release/libmultibounce_capi.a \
  -L "$mi" -L "$dr" -lmitsuba -ldrjit-core -ldrjit-extra -lnanothread -lpthread -ldl -lm \
  -Wl,--exclude-libs,ALL -Wl,-rpath,"$mi" -Wl,-rpath,"$dr" -o "$tmp"
mv "$tmp" "$dest/multibounce.so"
trap - EXIT
echo "installed $dest/multibounce.so"
