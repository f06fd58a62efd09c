"""The evidence for the pbrt-v4 drop-in (docs/PBRT_V4.md): renders scenes with the patched
pbrt-v4, with unpatched pbrt-v4 and with `multibounce render`, and prints the comparisons.

    python3 integrations/pbrt-v4/evidence.py --pbrt PATCHED/pbrt [--pbrt-base UNPATCHED/pbrt]
        [--multibounce target/release/multibounce] [--killeroo DIR] [--out DIR] [--quick]

Needs python3 with numpy. Images are written and read as PFM (both renderers write it).

- furnace: a rough F = 1 conductor sphere (alpha 1) and a rough glass sphere (alpha 1,
  eta 1.5) in a uniform environment: the sphere's mean over the environment's, with
  cui2023 / heitz2016 and with pbrt-v4's own materials;
- agreement: the same file rendered by the patched pbrt-v4 and by `multibounce render`,
  two seeds each: per-channel mean ratio, 10x10-block relative differences (10th / 50th /
  90th percentiles of |a / b - 1|) against the same statistic between two seeds of one
  renderer; with "string multibounce" "single" against pbrt-v4's own conductor;
- cost: samples per second with one thread, cui2023 against pbrt-v4's conductor on the
  spheres scene, interleaved, each from the difference of two sample counts (scene loading
  cancels).
"""

import argparse
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    c = 3 if kind == b"PF" else 1
    return np.flipud(data.reshape(h, w, c)).astype(np.float64)


HEADER = """LookAt 0 0 5  0 0 0  0 1 0
Camera "perspective" "float fov" 30
Sampler "independent" "integer pixelsamples" {spp}
Integrator "path" "integer maxdepth" {depth}
Film "rgb" "integer xresolution" {res} "integer yresolution" {res} "string filename" "out.pfm"
PixelFilter "box"
WorldBegin
"""


def furnace(material, spp, res=48):
    return HEADER.format(spp=spp, depth=256, res=res) + f"""LightSource "infinite" "rgb L" [1 1 1]
{material}
Shape "sphere" "float radius" 1
"""


def spheres(params, metal, spp):
    """benches/speed/spheres.pbrt with `params` added to each conductor and its metal
    replaced by `metal` (pbrt-v4 parameters)."""
    text = open(os.path.join(ROOT, "benches", "speed", "spheres.pbrt")).read()
    text = text.replace('"spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"', metal + " " + params)
    return text.replace('"integer pixelsamples" 64', f'"integer pixelsamples" {spp}')


def glass(params, spp):
    """Three rough glass spheres (alpha 0.1, 0.4, 1) on a diffuse floor, an environment and a
    point light."""
    text = spheres("", '"spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"', spp)
    head, _, _ = text.partition("AttributeBegin\nTranslate -2.4")
    out = head.replace('"integer maxdepth" 8', '"integer maxdepth" 32')
    for x, r in [(-1.2, 0.1), (0.0, 0.4), (1.2, 1.0)]:
        out += (f'AttributeBegin\nTranslate {x} 0 0.5\nMaterial "dielectric" "float eta" 1.5 '
                f'"float roughness" {r} "bool remaproughness" false {params}\n'
                'Shape "sphere" "float radius" 0.5\nAttributeEnd\n')
    return out


class Renderer:
    def __init__(self, args, tmp):
        self.args, self.tmp, self.n = args, tmp, 0

    def scene(self, text, name):
        path = os.path.join(self.tmp, name + ".pbrt")
        with open(path, "w") as f:
            f.write(text)
        return path

    def pbrt(self, exe, scene, seed, threads=None):
        self.n += 1
        out = os.path.join(self.tmp, f"img{self.n}.pfm")
        cmd = [exe, "--quiet", "--seed", str(seed), "--outfile", out, scene]
        if threads:
            cmd[1:1] = ["--nthreads", str(threads)]
        t0 = time.time()
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
        return read_pfm(out), time.time() - t0

    def ours(self, scene, seed, extra=()):
        self.n += 1
        out = os.path.join(self.tmp, f"img{self.n}.pfm")
        cmd = [self.args.multibounce, "render", "--scene", scene, "--seed", str(seed), "-o", out, *extra]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{p.stderr[-2000:]}")
        return read_pfm(out)


def blocks(img, size=10):
    h, w = img.shape[0] // size * size, img.shape[1] // size * size
    b = img[:h, :w].reshape(h // size, size, w // size, size, 3).mean(axis=(1, 3))
    return b.reshape(-1, 3)


def block_stats(a, b, floor):
    """Percentiles 10 / 50 / 90 of |a / b - 1| over 10x10 blocks whose reference is above
    `floor` (dim blocks left out)."""
    ba, bb = blocks(a), blocks(b)
    keep = bb > floor
    r = np.abs(ba[keep] / bb[keep] - 1)
    return np.percentile(r, [10, 50, 90]) if r.size else np.zeros(3)


def compare(label, a, b, noise_pair):
    """a, b: (image of seed 1, image of seed 2) of two renderers; noise_pair: the two seeds
    of b. Prints the mean ratio and the block statistics against the two-seed noise."""
    ma, mb = a[0].mean(axis=(0, 1)), b[0].mean(axis=(0, 1))
    floor = 0.05 * np.mean(blocks(b[0]))
    s = block_stats(a[0], b[0], floor)
    n = block_stats(noise_pair[0], noise_pair[1], floor)
    ratio = ma / mb
    # The mean's own noise: the two seeds of b.
    seed_ratio = noise_pair[0].mean(axis=(0, 1)) / noise_pair[1].mean(axis=(0, 1))
    print(f"  {label}: mean ratio R {ratio[0]:.4f} G {ratio[1]:.4f} B {ratio[2]:.4f} "
          f"(two seeds: {np.abs(seed_ratio - 1).max():.4f}); blocks |a/b-1| p10/p50/p90 "
          f"{s[0]:.4f}/{s[1]:.4f}/{s[2]:.4f} against the two-seed {n[0]:.4f}/{n[1]:.4f}/{n[2]:.4f} "
          f"(p90 {s[2] / max(n[2], 1e-9):.2f}x)", flush=True)
    return ratio, s, n


def sphere_over_background(img):
    h, w = img.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    r = np.hypot(x + 0.5 - w / 2, y + 0.5 - h / 2) / (w / 2)
    # fov 30 at distance 5: the unit sphere's radius is 0.75 of the half frame.
    inner, outer = img[r < 0.5], img[r > 0.9]
    v = inner.mean(axis=1)
    return inner.mean() / outer.mean(), v.std() / np.sqrt(v.size) / outer.mean()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pbrt", required=True, help="the patched pbrt-v4 executable")
    ap.add_argument("--pbrt-base", help="an unpatched pbrt-v4 executable (the same commit)")
    ap.add_argument("--multibounce", default=os.path.join(ROOT, "target", "release", "multibounce"))
    ap.add_argument("--killeroo", help="the folder of pbrt-v4-scenes' killeroo-gold (a scene file named killeroo-gold*.pbrt)")
    ap.add_argument("--out", default="pbrt-v4-evidence")
    ap.add_argument("--quick", action="store_true", help="fewer samples (a smoke test)")
    ap.add_argument("--only", choices=["furnace", "agreement", "gain", "cost"], action="append")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    r = Renderer(args, os.path.abspath(args.out))
    spp = 16 if args.quick else 256
    only = set(args.only or ["furnace", "agreement", "gain", "cost"])

    if "furnace" in only:
        print("White furnace (sphere mean over the environment's, 5 sigma):")
        cases = [
            ("cui2023 conductor, alpha 1", '"string multibounce" "cui2023" "integer maxbounces" 256'),
            ("pbrt-v4's conductor, alpha 1", ""),
        ]
        for label, extra in cases:
            m = f'Material "conductor" "rgb reflectance" [1 1 1] "float roughness" 1 "bool remaproughness" false {extra}'
            img, _ = r.pbrt(args.pbrt, r.scene(furnace(m, spp), "furnace"), 1)
            v, se = sphere_over_background(img)
            print(f"  {label}: {v:.4f} +- {5 * se:.4f}", flush=True)
        for label, extra in [("heitz2016 glass, alpha 1, eta 1.5", '"string multibounce" "heitz2016" "integer maxbounces" 256'),
                             ("pbrt-v4's dielectric, alpha 1, eta 1.5", "")]:
            m = f'Material "dielectric" "float eta" 1.5 "float roughness" 1 "bool remaproughness" false {extra}'
            img, _ = r.pbrt(args.pbrt, r.scene(furnace(m, spp), "furnace_glass"), 1)
            v, se = sphere_over_background(img)
            print(f"  {label}: {v:.4f} +- {5 * se:.4f}", flush=True)

    if "agreement" in only:
        print("Agreement (patched pbrt-v4 against multibounce render, two seeds each):")
        grey = '"spectrum eta" [300 0.2 800 0.2] "spectrum k" [300 3 800 3]'
        gold = '"spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"'
        sets = [
            ("spheres, grey metal, cui2023", spheres('"string multibounce" "cui2023"', grey, spp), None),
            ("spheres, gold, cui2023", spheres('"string multibounce" "cui2023"', gold, spp), None),
            ("spheres, gold, single", spheres('"string multibounce" "single"', gold, spp), None),
            ("rough glass, heitz2016", glass('"string multibounce" "heitz2016"', spp), None),
        ]
        if args.killeroo:
            for name in sorted(os.listdir(args.killeroo)):
                if name.startswith("killeroo-gold") and name.endswith("small.pbrt"):
                    text = open(os.path.join(args.killeroo, name)).read()
                    text = text.replace('"float roughness" [ 0.002 ]', '"float roughness" [ 0.002 ] "string multibounce" "cui2023"')
                    path = os.path.join(args.killeroo, "mb-" + name)
                    with open(path, "w") as f:
                        f.write(text)
                    sets.append((f"{name}, cui2023", None, path))
        for label, text, path in sets:
            scene = path or r.scene(text, "agree")
            p = [r.pbrt(args.pbrt, scene, s)[0] for s in (1, 2)]
            o = [r.ours(scene, s) for s in (1, 2)]
            compare(label + ": pbrt-v4 / ours", p, o, o)
        if args.pbrt_base:
            print("pbrt-v4's conductor against the patched pbrt-v4's \"single\", and the patch's effect on pbrt-v4's own:")
            for metal_label, metal in [("gold", gold), ("grey", grey)]:
                own = r.scene(spheres("", metal, spp), "own")
                single = r.scene(spheres('"string multibounce" "single"', metal, spp), "single")
                b = [r.pbrt(args.pbrt_base, own, s)[0] for s in (1, 2)]
                ps = [r.pbrt(args.pbrt, single, s)[0] for s in (1, 2)]
                compare(f"spheres, {metal_label}: patched single / unpatched conductor", ps, b, b)
                if metal_label == "gold":
                    # coatedconductor: pbrt-v4's own, and ours with a single / cui2023 base.
                    def coated(extra):
                        t = spheres("", metal, spp).replace(
                            'Material "conductor" ' + metal,
                            'Material "coatedconductor" "float interface.roughness" 0.05 '
                            + metal.replace('"spectrum eta"', '"spectrum conductor.eta"').replace('"spectrum k"', '"spectrum conductor.k"'))
                        t = t.replace('"float roughness"', '"float conductor.roughness"')
                        return t.replace('"bool remaproughness" false', '"bool remaproughness" false ' + extra)
                    cb = [r.pbrt(args.pbrt_base, r.scene(coated(""), "coat_own"), s)[0] for s in (1, 2)]
                    cs = [r.pbrt(args.pbrt, r.scene(coated('"string multibounce" "single"'), "coat_single"), s)[0] for s in (1, 2)]
                    cc_scene = r.scene(coated('"string multibounce" "cui2023"'), "coat_cui")
                    cc = [r.pbrt(args.pbrt, cc_scene, s)[0] for s in (1, 2)]
                    compare("coated gold spheres: patched single base / unpatched coatedconductor", cs, cb, cb)
                    compare("coated gold spheres: patched cui2023 base / unpatched coatedconductor", cc, cb, cb)
                    oc = [r.ours(cc_scene, s) for s in (1, 2)]
                    compare("coated gold spheres, cui2023 base: pbrt-v4 / ours", cc, oc, oc)
                po = r.pbrt(args.pbrt, own, 1)[0]
                print(f"  spheres, {metal_label}: patched pbrt-v4 without the parameter is bit-identical to unpatched: "
                      f"{bool(np.array_equal(po, b[0]))}", flush=True)

    if "gain" in only:
        print("The multiple-scattering gain (cui2023 over single, per renderer) and the renderers' own difference (single):")
        for metal_label, metal in [("grey", '"spectrum eta" [300 0.2 800 0.2] "spectrum k" [300 3 800 3]'),
                                   ("gold", '"spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"')]:
            cui = r.scene(spheres('"string multibounce" "cui2023"', metal, spp), "gain_cui")
            single = r.scene(spheres('"string multibounce" "single"', metal, spp), "gain_single")
            pc = [r.pbrt(args.pbrt, cui, s)[0] for s in (1, 2)]
            ps = [r.pbrt(args.pbrt, single, s)[0] for s in (1, 2)]
            oc = [r.ours(cui, s) for s in (1, 2)]
            os_ = [r.ours(single, s) for s in (1, 2)]
            compare(f"spheres, {metal_label}, single: pbrt-v4 / ours", ps, os_, os_)
            eps = 1e-3
            gp = [(c + eps) / (s_ + eps) for c, s_ in zip(pc, ps)]
            go = [(c + eps) / (s_ + eps) for c, s_ in zip(oc, os_)]
            compare(f"spheres, {metal_label}, cui2023 / single: pbrt-v4's gain over ours", gp, go, go)

    if "cost" in only:
        print("Cost (one thread, samples per second from the difference of 64 and 16 spp, interleaved):")
        gold = '"spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"'
        variants = [("pbrt-v4's conductor", ""), ("cui2023", '"string multibounce" "cui2023"'),
                    ("single", '"string multibounce" "single"')]
        rounds = 1 if args.quick else 3
        rates = {k: [] for k, _ in variants}
        for _ in range(rounds):
            for label, extra in variants:
                t = {}
                for n in (16, 64):
                    scene = r.scene(spheres(extra, gold, n), f"cost{n}")
                    t[n] = r.pbrt(args.pbrt, scene, 1, threads=1)[1]
                rates[label].append(256 * 192 * 48 / (t[64] - t[16]))
        base = np.array(rates["pbrt-v4's conductor"])
        for label, v in rates.items():
            v = np.array(v)
            print(f"  {label}: {np.median(v) / 1e6:.3f} M samples/s; time per sample "
                  f"{np.median(base / v):.2f}x pbrt-v4's conductor ({(base / v).min():.2f}-{(base / v).max():.2f})", flush=True)


if __name__ == "__main__":
    main()
