#!/usr/bin/env python3
"""The pbrt-v4 parity suite: renders tests/pbrt-parity/scenes with pbrt-v4 and with
multibounce, and writes the table (docs/PBRT_PARITY.md) and the picture strip
(docs/results/pbrt_parity.png: pbrt-v4 | ours | difference in units of noise).

    python3 scripts/pbrt_parity.py --pbrt PBRT --imgtool IMGTOOL [--multibounce BIN]
        [--spp 1024] [--threads 2] [--references] [NAME ...]

pbrt-v4 renders each scene at seeds 1 and 2, ours at seeds 1 and 2, all at --spp; both
with the scene's own settings, ours with `--model single --pbrt-masking` (what pbrt-v4
renders). --references also rewrites the committed references the CI test compares
against: tests/pbrt-parity/pbrt/NAME.exr (pbrt-v4, seed 1) and noise.tsv (the standard
error of that image's mean per channel, from the two seeds). Renders are kept in
target/pbrt-parity/. Needs numpy; pbrt-v4 as ../shared/tools/build-pbrt-v4.sh builds it.
"""
import argparse
import os
import shutil
import struct
import subprocess
import sys
import time
import zlib

import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SUITE = os.path.join(ROOT, "tests", "pbrt-parity")
WORK = os.path.join(ROOT, "target", "pbrt-parity")


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        ch = 3 if kind == b"PF" else 1
        data = np.frombuffer(f.read(w * h * ch * 4), dtype="<f4" if scale < 0 else ">f4")
    img = data.reshape(h, w, ch)[::-1].astype(np.float64)
    return np.repeat(img, 3, axis=2) if ch == 1 else img


def write_png(path, rgb8):
    h, w, _ = rgb8.shape
    raw = b"".join(b"\x00" + rgb8[y].tobytes() for y in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def srgb(x):
    x = np.clip(x, 0, 1)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def blocks(img, b=8):
    h, w, c = img.shape
    return img[: h // b * b, : w // b * b].reshape(h // b, b, w // b, b, c).mean(axis=(1, 3))


def scenes():
    rows = []
    for line in open(os.path.join(SUITE, "scenes.tsv")):
        if line.strip() and not line.startswith("#"):
            name, status = line.rstrip("\n").split("\t", 1)
            rows.append((name, status))
    return rows


def run(cmd, cwd, log):
    t0 = time.time()
    with open(log, "w") as f:
        subprocess.run(cmd, cwd=cwd, stdout=f, stderr=subprocess.STDOUT, check=True)
    return time.time() - t0


def ours_scene(name):
    """The file ours renders: NAME.ours.pbrt where the scene has one (the same scene with
    an input pbrt-v4 reads only after a conversion: a latitude-longitude map that pbrt-v4
    reads converted by `imgtool makeequiarea`), else NAME.pbrt."""
    ours = f"{name}.ours.pbrt"
    return ours if os.path.exists(os.path.join(SUITE, "scenes", ours)) else f"{name}.pbrt"


def render(name, a):
    scene_dir = os.path.join(SUITE, "scenes")
    w = os.path.join(WORK, name)
    os.makedirs(w, exist_ok=True)
    times = {}
    # pbrt-v4 reads a latitude-longitude map converted to its equal-area square, made here
    # (not committed: imgtool derives it from the committed map).
    for ll in [f for f in os.listdir(scene_dir) if f.startswith(name + "_ll") and f.endswith(".pfm")]:
        ea = os.path.join(scene_dir, ll.replace("_ll", "_ea"))
        if not os.path.exists(ea):
            subprocess.run([a.imgtool, "makeequiarea", "--outfile", ea, os.path.join(scene_dir, ll)], check=True,
                           stdout=subprocess.DEVNULL)
    for s in (1, 2):
        exr = os.path.join(w, f"pbrt.s{s}.exr")
        if not (a.ours_only and os.path.exists(exr[:-4] + ".pfm")):
            times[f"pbrt{s}"] = run([a.pbrt, "--nthreads", str(a.threads), "--seed", str(s), "--spp", str(a.spp),
                                     "--outfile", exr, f"{name}.pbrt"], scene_dir, exr + ".log")
            subprocess.run([a.imgtool, "convert", "--outfile", exr[:-4] + ".pfm", exr], check=True,
                           stdout=subprocess.DEVNULL)
        pfm = os.path.join(w, f"ours.s{s}.pfm")
        times[f"ours{s}"] = run([a.multibounce, "render", "--scene", ours_scene(name), "--model", "single",
                                 "--pbrt-masking", "--spp", str(a.spp), "--seed", str(s), "--threads",
                                 str(a.threads), "--out", pfm], scene_dir, pfm + ".log")
    return times


def compare(name):
    w = os.path.join(WORK, name)
    p1, p2 = read_pfm(os.path.join(w, "pbrt.s1.pfm")), read_pfm(os.path.join(w, "pbrt.s2.pfm"))
    o1, o2 = read_pfm(os.path.join(w, "ours.s1.pfm")), read_pfm(os.path.join(w, "ours.s2.pfm"))
    n = p1.shape[0] * p1.shape[1]
    pm, om = 0.5 * (p1 + p2), 0.5 * (o1 + o2)
    var_p, var_o = 0.5 * (p1 - p2) ** 2, 0.5 * (o1 - o2) ** 2  # one render's pixel variance
    r = {"name": name, "ratio": om.mean((0, 1)) / pm.mean((0, 1)), "seeds": p1.mean((0, 1)) / p2.mean((0, 1))}
    # The standard error of the two-seed means' ratio, per channel.
    se = np.sqrt(0.5 * (var_o.sum((0, 1)) + var_p.sum((0, 1)))) / n / pm.mean((0, 1))
    r["se"] = se
    r["sigma_s1"] = np.sqrt(var_p.sum((0, 1))) / n  # of pbrt's seed-1 image mean
    b1, b2, bo = blocks(p1).sum(2), blocks(p2).sum(2), blocks(o1).sum(2)
    big = b1 > 1e-3 * max(np.abs(b1).max(), 1e-12)

    def q(x):
        return (np.percentile(x, 10), np.percentile(x, 90)) if x.size else (np.nan, np.nan)

    r["blk_ours"], r["blk_seeds"] = q(bo[big] / b1[big]), q(b2[big] / b1[big])
    # Ours carries its own noise (three wavelengths a sample where pbrt-v4 takes four):
    # the spread of ours / pbrt-v4 expected from noise alone is the two-seed spread times
    # sqrt((var ours + var pbrt) / (2 var pbrt)).
    r["noise_scale"] = float(np.sqrt((var_o.sum() + var_p.sum()) / (2 * var_p.sum() + 1e-30)))
    # Block chi^2: mean over blocks of ((ours - pbrt) / sigma)^2 of the two-seed means, each
    # block's variance from both renderers' seeds (about 1 where they agree).
    bvo, bvp = (blocks(v.sum(2, keepdims=True))[..., 0] / 64.0 for v in (var_o, var_p))
    zb = (blocks(om).sum(2) - blocks(pm).sum(2)) / np.sqrt(0.5 * (bvo + bvp) + 1e-30)
    r["chi2"] = float(np.mean(zb[big] ** 2)) if big.any() else float("nan")
    sig = np.sqrt(0.5 * ((p1 - p2) ** 2).sum(2).mean() + 1e-12)
    d = (om - pm).sum(2) / sig / 4
    scale = max(np.percentile(pm, 99.5), 1e-6)
    strip = np.concatenate([srgb(p1 / scale), srgb(o1 / scale),
                            np.stack([np.clip(d, 0, 1), np.zeros_like(d), np.clip(-d, 0, 1)], -1)], 1)
    return r, strip


def verdict(r):
    mean_ok = all(abs(x - 1) <= max(0.01, 5 * s) for x, s in zip(r["ratio"], r["se"]))
    lo, hi = r["blk_ours"]
    slo, shi = r["blk_seeds"]
    # Block percentiles within 1.5x the two-seed spread about 1.
    k = 1.5 * r["noise_scale"]
    blk_ok = (1 - lo) <= k * max(1 - slo, 1e-3) and (hi - 1) <= k * max(shi - 1, 1e-3)
    return mean_ok, blk_ok


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pbrt", required=True)
    ap.add_argument("--imgtool", required=True)
    ap.add_argument("--multibounce", default=os.path.join(ROOT, "target", "release", "multibounce"))
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--references", action="store_true", help="rewrite tests/pbrt-parity/pbrt and noise.tsv")
    ap.add_argument("--no-render", action="store_true", help="compare the renders already in target/pbrt-parity")
    ap.add_argument("--ours-only", action="store_true", help="keep pbrt-v4's renders already in target/pbrt-parity")
    ap.add_argument("names", nargs="*")
    a = ap.parse_args()
    rows = [s for s in scenes() if not a.names or s[0] in a.names]
    results, strips, times = [], [], {}
    for i, (name, status) in enumerate(rows):
        print(f"[{i + 1}/{len(rows)}] {name}", file=sys.stderr)
        if not a.no_render:
            times[name] = render(name, a)
        r, strip = compare(name)
        r["status"] = status
        results.append(r)
        # Halved (2x2 means), which keeps the strip small enough to commit.
        h, w, _ = strip.shape
        strips.append(strip[: h // 2 * 2, : w // 2 * 2].reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3)))
        if a.references:
            os.makedirs(os.path.join(SUITE, "pbrt"), exist_ok=True)
            shutil.copy(os.path.join(WORK, name, "pbrt.s1.exr"), os.path.join(SUITE, "pbrt", f"{name}.exr"))
    if a.references:
        # Updates the rows of the scenes rendered, keeping the others, in scenes.tsv's order.
        path = os.path.join(SUITE, "noise.tsv")
        rows = {}
        if os.path.exists(path):
            for line in open(path):
                if line.strip() and not line.startswith("#"):
                    rows[line.split("\t", 1)[0]] = line.rstrip("\n")
        for r in results:
            rows[r["name"]] = r["name"] + "\t" + "\t".join(f"{v:.3e}" for v in r["sigma_s1"])
        with open(path, "w") as f:
            f.write("# scene\tstandard error of the mean of pbrt/NAME.exr, R G B (from pbrt-v4's seeds 1 and 2)\n")
            for name, _ in scenes():
                if name in rows:
                    f.write(rows[name] + "\n")
    lines = ["| scene | ours / pbrt-v4, R G B | pbrt-v4 seed 1 / seed 2 | blocks ours / pbrt-v4, p10 p90 "
             "| blocks seed 2 / seed 1, p10 p90 | noise ours+pbrt / 2 pbrt | block chi2 | mean | blocks | status |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        m, b = verdict(r)
        f3 = lambda v: " ".join(f"{x:.3f}" for x in v)  # noqa: E731
        lines.append(f"| {r['name']} | {f3(r['ratio'])} | {f3(r['seeds'])} | {r['blk_ours'][0]:.3f} "
                     f"{r['blk_ours'][1]:.3f} | {r['blk_seeds'][0]:.3f} {r['blk_seeds'][1]:.3f} | "
                     f"{r['noise_scale']:.2f} | {r['chi2']:.1f} | "
                     f"{'yes' if m else 'NO'} | {'yes' if b else 'NO'} | {r['status']} |")
    print("\n".join(lines))
    with open(os.path.join(WORK, "table.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    if strips:
        h = max(s.shape[0] for s in strips)
        cols = 3
        grid_rows = [np.concatenate(strips[i:i + cols] + [np.zeros_like(strips[0])] * (cols - len(strips[i:i + cols])),
                                    1) for i in range(0, len(strips), cols)]
        grid = np.concatenate([g[:h] for g in grid_rows], 0)
        os.makedirs(os.path.join(ROOT, "docs", "results"), exist_ok=True)
        write_png(os.path.join(ROOT, "docs", "results", "pbrt_parity.png"), (grid * 255 + 0.5).astype(np.uint8))
    if times:
        with open(os.path.join(WORK, "times.tsv"), "w") as f:
            for name, t in times.items():
                f.write(name + "\t" + "\t".join(f"{k}={v:.2f}" for k, v in t.items()) + "\n")


if __name__ == "__main__":
    main()
