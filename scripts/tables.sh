#!/usr/bin/env bash
# Regenerates the tables the library compiles in:
# - crates/multibounce/data/energy_{ggx,beckmann}.csv, the single-scattering energy tables
#   of kulla-conty and turquin (about 2 minutes on 2 cores);
# - crates/multibounce/data/tabulated/, the E_ms, lobe and dielectric tables of
#   `tabulated`, from the exact model (the full `tables --export`, about 5 minutes on 2
#   cores; every entry has its own stream, so the files come out bit for bit the same).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --locked -- tables --out crates/multibounce/data "$@"
tmp="$(mktemp -d)"
cargo run --release --locked -- tables --export "$tmp" --format npy
for d in ggx beckmann; do
  for t in ms_schlick_$d ms_schlick_$d.stderr ms_lobe_$d dielectric_enter_$d dielectric_leave_$d; do
    cp "$tmp/$t.npy" crates/multibounce/data/tabulated/
  done
done
rm -rf "$tmp"
