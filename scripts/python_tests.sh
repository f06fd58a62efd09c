#!/usr/bin/env bash
# Builds the Python package (bindings/python, PyO3 + maturin, abi3 wheel) into a venv and
# runs its tests against the CLI and the C example. Needs python3 with venv and the
# package registry (maturin, numpy, pytest, and mitsuba and nanobind for the plugins'
# tests; a C++17 compiler for the native Mitsuba plugin).
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${MULTIBOUNCE_VENV:-.venv-python}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade "maturin>=1.5,<2" "numpy>=1.21" "pytest>=7" "mitsuba==3.9.*" "nanobind==2.14.0" "distributed>=2024.1"
out="$(mktemp -d)"
"$venv/bin/maturin" build --release --locked --manifest-path bindings/python/Cargo.toml --out "$out/wheels" --quiet
"$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$out"/wheels/*.whl
# The C example's output: the package must give the same numbers for the same streams.
cargo build --release --locked --workspace
cc -std=c99 examples/c/eval.c -I crates/multibounce-capi/include target/release/libmultibounce_capi.a \
  -lm -lpthread -ldl -o "$out/mb_eval"
"$out/mb_eval" > "$out/c.txt"
# Mitsuba's llvm_ad_rgb variant needs a shared libLLVM; Dr.Jit 1.x (Mitsuba 3.9) needs
# version 17 or newer (16 fails to select `fmaximum`). Use DRJIT_LIBLLVM_PATH if set, else
# Debian's libllvm19 unpacked into the venv (apt-get download: no root, nothing installed
# system-wide); without it the LLVM tests are skipped and say why.
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
  root="$(cd "$venv" && pwd)/llvm"
  llvm="$root/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
  if [ ! -f "$llvm" ] && command -v apt-get > /dev/null && command -v dpkg-deb > /dev/null; then
    (cd "$out" && apt-get download libllvm19 > /dev/null 2>&1 && dpkg-deb -x libllvm19_*.deb "$root") \
      || echo "python_tests: could not fetch Debian's libllvm19: the llvm_ad_rgb tests will be skipped" >&2
  fi
  if [ -f "$llvm" ]; then export DRJIT_LIBLLVM_PATH="$llvm"; fi
fi
# The native Mitsuba plugin, built against the venv's wheel and installed next to
# Mitsuba's own plugins (its tests fail rather than skip when it is missing).
bash integrations/mitsuba3/build.sh --python "$venv/bin/python"
MULTIBOUNCE_NATIVE_REQUIRED=1 MULTIBOUNCE_C_OUTPUT="$out/c.txt" "$venv/bin/python" -m pytest -q -rs bindings/python/tests
