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

# The generated tables header: lookups against the CSV export of the same tables.
target/release/multibounce tables --export "$out/tables" --quick --only conductor --format header,csv 2>/dev/null
cc -std=c99 -Wall -Wextra -Werror examples/c/tables.c -I "$out/tables" -o "$out/mb_tables"
"$out/mb_tables" > "$out/tables.txt"
python3 - "$out/tables.txt" "$out/tables/albedo_ggx.csv" "$out/tables/ms_schlick_ggx.csv" <<'PY'
import csv, sys
c = {l.split()[0]: float(l.split()[1]) for l in open(sys.argv[1])}
def read(path):
    rows = list(csv.reader(l for l in open(path) if not l.startswith("#")))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]
def lerp_table(path, coords, column):
    head, rows = read(path)
    k = len(coords)
    axes = [sorted({r[d] for r in rows}) for d in range(k)]
    value = {tuple(r[:k]): r[head.index(column)] for r in rows}
    cells = []
    for x, nodes in zip(coords, axes):
        t = min(max(x, nodes[0]), nodes[-1])
        i = max(j for j in range(len(nodes) - 1) if nodes[j] <= t)
        cells.append((i, (t - nodes[i]) / (nodes[i + 1] - nodes[i]), nodes))
    total = 0.0
    for corner in range(1 << k):
        w, key = 1.0, []
        for d, (i, f, nodes) in enumerate(cells):
            up = (corner >> d) & 1
            w *= f if up else 1 - f
            key.append(nodes[i + up])
        total += w * value[tuple(key)]
    return total
checks = [
    ("albedo_single_node", lerp_table(sys.argv[2], [1.0, 1.0], "single")),
    ("albedo_single_between", lerp_table(sys.argv[2], [0.8, 0.4], "single")),
    ("ms_schlick_between", lerp_table(sys.argv[3], [0.8, 0.4, 0.5], "E_ms")),
]
for name, ref in checks:
    assert abs(c[name] - ref) <= 1e-5 * max(abs(ref), 1e-3), f"{name}: C {c[name]} against the CSV {ref}"
assert c["stderr_node"] >= 0
print("C tables header agrees with the CSV export (a node and two interpolated points)")
PY
