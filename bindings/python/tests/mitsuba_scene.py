"""The Mitsuba test scene shared by the Python plugin's tests and the native plugin's
worker: a unit sphere seen from 4 units (fov 30), a path tracer, an environment or the
given emitter. Imports nothing but numpy (the worker must not import multibounce)."""

import numpy as np


def scene_dict(mi, bsdf, spp=16, res=24, emitter=None, max_depth=32, shape=None):
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": max_depth},
        "sensor": {
            "type": "perspective",
            "fov": 30,
            "to_world": mi.ScalarTransform4f().look_at(origin=[0, -4, 0], target=[0, 0, 0], up=[0, 0, 1]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "emitter": emitter or {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}},
        "shape": dict(shape or {"type": "sphere"}, bsdf=bsdf),
    }


def interior(res=24):
    """Pixels well inside the sphere (radius 1 at distance 4, fov 30: about 0.48 of the frame)."""
    y, x = np.mgrid[0:res, 0:res]
    return np.hypot(x + 0.5 - res / 2, y + 0.5 - res / 2) / (res / 2) < 0.6
