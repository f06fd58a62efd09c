"""The native Mitsuba 3 plugin against Mitsuba's `roughconductor` on the scene of
mitsuba_spheres.py (five gold spheres, alpha 0.2-1.5, a diffuse floor, a point lamp and a
constant environment), one thread, the BSDFs interleaved round by round:

    python benches/speed/mitsuba_native.py scalar_rgb [--rounds 3] [--python-plugin]
    DRJIT_LIBLLVM_PATH=... python benches/speed/mitsuba_native.py llvm_ad_rgb

Prints M camera samples per CPU second of each BSDF in each round and the median over the
rounds of each one's time per sample over `roughconductor`'s in the same round. In
llvm_ad_rgb the plugin needs Dr.Jit's evaluated mode; `roughconductor` is timed in both
the default (symbolic) mode and the evaluated one, so that the price of the mode and the
price of the BSDF are told apart. --python-plugin times multibounce.mitsuba's Python plugin
instead (at 1/16 of the samples: it is slow), against roughconductor. Needs the plugin installed
(integrations/mitsuba3/build.sh)."""
import argparse
import gc
import time

import drjit as dr
import mitsuba as mi
import numpy as np

ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("variant", choices=["scalar_rgb", "scalar_spectral", "llvm_ad_rgb"])
ap.add_argument("--rounds", type=int, default=3)
ap.add_argument("--spp", type=int, default=32)
ap.add_argument("--python-plugin", action="store_true")
ap.add_argument("--samples-per-pass", type=int, default=0,
                help="the path integrator's samples_per_pass (0: Mitsuba's default, all in one pass)")
ap.add_argument("--only", help="time only the BSDF of this label (for instruction counts: run under "
                "valgrind --tool=callgrind at two --spp and take the difference)")
args = ap.parse_args()
mi.set_variant(args.variant)
dr.set_thread_count(1)
jit = not args.variant.startswith("scalar")
T = mi.ScalarTransform4f
W, H = 256, 192


def scene(bsdf, spp):
    integrator = {"type": "path", "max_depth": 9}
    if args.samples_per_pass:
        integrator["samples_per_pass"] = args.samples_per_pass
    d = {"type": "scene", "integrator": integrator,
         "sensor": {"type": "perspective", "fov": 24, "fov_axis": "smaller",
                    "to_world": T().look_at(origin=[0, -7.5, 3], target=[0, 0.5, 0.4], up=[0, 0, 1]),
                    "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"}},
                    "sampler": {"type": "independent", "sample_count": spp}},
         "env": {"type": "constant", "radiance": {"type": "rgb", "value": 0.5}},
         "lamp": {"type": "point", "position": [2, -3, 5], "intensity": {"type": "rgb", "value": 20}},
         "floor": {"type": "rectangle", "to_world": T().scale([6, 6, 1]),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}}}
    for i, a in enumerate([0.2, 0.4, 0.7, 1.0, 1.5]):
        d[f"s{i}"] = {"type": "sphere", "center": [-2.4 + 1.2 * i, 0, 0.5], "radius": 0.5,
                      "bsdf": dict(bsdf, material="Au", distribution="ggx", alpha=a)}
    return mi.load_dict(d, parallel=False)


# (label, bsdf, evaluated mode, share of the samples)
configs = [("roughconductor", {"type": "roughconductor"}, False, 1)]
if jit:
    configs.append(("roughconductor, evaluated mode", {"type": "roughconductor"}, True, 1))
configs += [
    ("multibounce single uncorrelated", {"type": "multibounce", "model": "single", "uncorrelated": True}, jit, 1),
    ("multibounce single", {"type": "multibounce", "model": "single"}, jit, 1),
    ("multibounce cui2023", {"type": "multibounce", "model": "cui2023"}, jit, 1),
]
if args.python_plugin:
    # register() replaces the native plugin in this process: only roughconductor and the
    # Python plugin are timed in such a run.
    import multibounce.mitsuba as mbm
    mbm.register()
    configs = [configs[0], ("Python plugin cui2023", {"type": "multibounce", "model": "cui2023"}, True, 16)]


if args.only:
    configs = [c for c in configs if c[0] == args.only]
    if not configs:
        ap.error(f"--only: no BSDF labelled '{args.only}'")


def set_mode(evaluated):
    if jit:
        dr.set_flag(dr.JitFlag.SymbolicLoops, not evaluated)
        dr.set_flag(dr.JitFlag.SymbolicCalls, not evaluated)


# Each render gets a fresh scene (built untimed, warmed by a 1 spp render that compiles or
# finds its kernels), dropped before the next: a symbolic call traces every live BSDF of
# the process, and a live multibounce instance stops a symbolic render of another scene.
rows = {label: [] for label, *_ in configs}
for r in range(args.rounds):
    for label, bsdf, evaluated, share in configs:
        set_mode(evaluated)
        spp = max(1, args.spp // share)
        s = scene(bsdf, spp)
        mi.render(s, seed=99, spp=1)
        c0 = time.process_time()
        img = np.array(mi.render(s, seed=r, spp=spp))
        c1 = time.process_time()
        del s
        gc.collect()
        per_sample = (c1 - c0) / (W * H * spp)
        rows[label].append(per_sample)
        print(f"round {r}: {label:34s} {1e-6 / per_sample:6.3f} M samples/CPU s, mean {img[..., :3].mean():.4f}", flush=True)

if "roughconductor" not in rows:
    raise SystemExit(0)
base = np.array(rows["roughconductor"])
print(f"\n{args.variant}, one thread, {args.rounds} interleaved rounds: time per sample over roughconductor's (median; min-max)")
for label, t in rows.items():
    ratio = np.array(t) / base
    print(f"  {label:34s} {np.median(ratio):6.2f}x  ({ratio.min():.2f}-{ratio.max():.2f})")
