#!/usr/bin/env bash
# Regenerates the tables the library compiles in:
# - crates/multibounce/data/energy_{ggx,beckmann}.csv, the single-scattering energy tables
#   of kulla-conty and turquin (about 2 minutes on 2 cores);
# - crates/multibounce/data/tabulated/, the E_ms and lobe tables of `tabulated`, from the
#   exact model (about 4 minutes on 2 cores; the full `tables --export` takes about 6).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --locked -- tables --out crates/multibounce/data "$@"
tmp="$(mktemp -d)"
cargo run --release --locked -- tables --export "$tmp" --only conductor,lobe --format npy
for d in ggx beckmann; do
  cp "$tmp/ms_schlick_$d.npy" "$tmp/ms_schlick_$d.stderr.npy" "$tmp/ms_lobe_$d.npy" crates/multibounce/data/tabulated/
done
rm -rf "$tmp"
