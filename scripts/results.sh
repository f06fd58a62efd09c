#!/usr/bin/env bash
# Regenerates docs/RESULTS.md and docs/results/ (about 15 minutes on 2 cores).
# Pass --quick for the smoke test CI runs (seconds; the numbers mean nothing).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --locked -- report --out docs "$@"
