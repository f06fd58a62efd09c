#!/usr/bin/env bash
# Regenerates the single-scattering energy tables that kulla-conty and turquin compile in
# (crates/multibounce/data/energy_{ggx,beckmann}.csv; about 2 minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --locked -- tables --out crates/multibounce/data "$@"
