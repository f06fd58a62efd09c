#!/usr/bin/env bash
# Builds the C example against the static library and checks its values against the CLI:
# single's f exactly (deterministic), cui2023's mean within 5 combined standard errors.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --workspace
out="$(mktemp -d)"
cc -std=c99 -Wall -Wextra -Werror examples/c/eval.c -I crates/multibounce-capi/include \
  target/release/libmultibounce_capi.a -lm -lpthread -ldl -o "$out/mb_eval"
"$out/mb_eval" > "$out/c.txt"
target/release/multibounce eval --json --model single,cui2023 -f Au --alpha 0.5 --wi 30,0 --wo 60,180 -n 20000 \
  > "$out/cli.jsonl" 2>/dev/null
python3 - "$out/c.txt" "$out/cli.jsonl" <<'PY'
import json, math, sys
c = {l.split()[0]: l.split()[1:] for l in open(sys.argv[1])}
cli = {j["model"]: j for j in map(json.loads, open(sys.argv[2]))}
single = [float(v) for v in c["single_f"]]
for a, b in zip(single, cli["single"]["f_rgb"]):
    assert abs(a - b) <= 1e-6 * max(abs(b), 1e-6), f"single f: C {single} against CLI {cli['single']['f_rgb']}"
mean, se = map(float, c["cui2023_f_green_mean"])
ref = cli["cui2023"]["f_rgb"][1]
assert abs(mean - ref) <= 5 * math.sqrt(2) * se, f"cui2023 green: C {mean} +- {se} against CLI {ref}"
assert c["bad_model"][0] == "1" and "cook" in " ".join(c["bad_model"]), c["bad_model"]
print(f"C example agrees with the CLI (single exactly; cui2023 {mean:.5f} against {ref:.5f}, se {se:.1e})")
PY
