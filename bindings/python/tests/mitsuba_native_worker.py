"""Runs a snippet in a fresh Python process with the native ``multibounce`` Mitsuba plugin
and nothing else: no ``multibounce`` import, no ``register()`` (the Python fallback would
replace the native plugin in its process). Used by test_mitsuba_native.py:

    python mitsuba_native_worker.py VARIANT OUT.npz < snippet.py

The snippet sees ``mi``, ``dr``, ``np``, ``render`` and fills the dict ``out`` with arrays,
saved to OUT.npz. ``MB_EVALUATED=1`` turns Dr.Jit's symbolic loops and calls off first."""

import os
import sys

import drjit as dr
import mitsuba as mi
import numpy as np
from mitsuba_scene import scene_dict

variant, path = sys.argv[1], sys.argv[2]
mi.set_variant(variant)
if os.environ.get("MB_EVALUATED") == "1":
    dr.set_flag(dr.JitFlag.SymbolicLoops, False)
    dr.set_flag(dr.JitFlag.SymbolicCalls, False)


def render(bsdf, spp=16, seeds=(0,), **kw):
    """Renders of the scene, one per seed: an array (seeds, res, res, 3)."""
    scene = mi.load_dict(scene_dict(mi, bsdf, spp=spp, **kw))
    return np.stack([np.array(mi.render(scene, seed=s))[..., :3] for s in seeds])


out = {}
exec(sys.stdin.read())
np.savez(path, **{k: np.asarray(v) for k, v in out.items()})
