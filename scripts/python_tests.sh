#!/usr/bin/env bash
# Builds the Python package (bindings/python, PyO3 + maturin, abi3 wheel) into a venv and
# runs its tests against the CLI and the C example. Needs python3 with venv and the
# package registry (maturin, numpy, pytest, and mitsuba for the plugin's tests).
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${MULTIBOUNCE_VENV:-.venv-python}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade "maturin>=1.5,<2" "numpy>=1.21" "pytest>=7" "mitsuba==3.9.*"
out="$(mktemp -d)"
"$venv/bin/maturin" build --release --locked --manifest-path bindings/python/Cargo.toml --out "$out/wheels" --quiet
"$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$out"/wheels/*.whl
# The C example's output: the package must give the same numbers for the same streams.
cargo build --release --locked --workspace
cc -std=c99 examples/c/eval.c -I crates/multibounce-capi/include target/release/libmultibounce_capi.a \
  -lm -lpthread -ldl -o "$out/mb_eval"
"$out/mb_eval" > "$out/c.txt"
MULTIBOUNCE_C_OUTPUT="$out/c.txt" "$venv/bin/python" -m pytest -q bindings/python/tests
