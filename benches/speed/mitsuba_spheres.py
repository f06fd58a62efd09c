"""The scene of spheres.pbrt in Mitsuba 3 (roughconductor, GGX, material Au), rendered three
times; prints samples per CPU second. Usage: python mitsuba_spheres.py VARIANT, with
VARIANT llvm_ad_rgb (one Dr.Jit thread; needs DRJIT_LIBLLVM_PATH to a libLLVM >= 17) or
scalar_rgb. Compare with
`multibounce render --scene benches/speed/spheres.pbrt --model single --threads 1`.
Mitsuba's max_depth counts the emitter hit: 9 is pbrt's maxdepth 8."""
import sys, time, numpy as np
import drjit as dr, mitsuba as mi
mi.set_variant(sys.argv[1])
if not sys.argv[1].startswith("scalar"):
    dr.set_thread_count(1)
T = mi.ScalarTransform4f
d = {"type": "scene", "integrator": {"type": "path", "max_depth": 9},
     "sensor": {"type": "perspective", "fov": 24, "fov_axis": "smaller",
                "to_world": T().look_at(origin=[0, -7.5, 3], target=[0, 0.5, 0.4], up=[0, 0, 1]),
                "film": {"type": "hdrfilm", "width": 256, "height": 192, "rfilter": {"type": "box"}},
                "sampler": {"type": "independent", "sample_count": 64}},
     "env": {"type": "constant", "radiance": {"type": "rgb", "value": 0.5}},
     "lamp": {"type": "point", "position": [2, -3, 5], "intensity": {"type": "rgb", "value": 20}},
     "floor": {"type": "rectangle", "to_world": T().scale([6, 6, 1]), "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}}}
for i, a in enumerate([0.2, 0.4, 0.7, 1.0, 1.5]):
    d[f"s{i}"] = {"type": "sphere", "center": [-2.4 + 1.2 * i, 0, 0.5], "radius": 0.5,
                  "bsdf": {"type": "roughconductor", "material": "Au", "distribution": "ggx", "alpha": a}}
scene = mi.load_dict(d)
for k in range(3):
    t0, c0 = time.time(), time.process_time()
    img = np.array(mi.render(scene, seed=k))
    t1, c1 = time.time(), time.process_time()
    n = 256 * 192 * 64
    print(f"{sys.argv[1]} run {k}: wall {t1-t0:.2f} s, cpu {c1-c0:.2f} s, {n/(c1-c0)/1e6:.2f} M samples per CPU second, mean {img[..., :3].mean():.4f}")
