"""A Mitsuba 3 BSDF plugin in Python: ``multibounce.mitsuba.register()`` adds the BSDF
type ``"multibounce"`` to Mitsuba's registry, usable from a scene dict or XML.

This is the fallback. The native plugin (``bash integrations/mitsuba3/build.sh``, see
docs/MITSUBA.md) takes the same parameters and more, needs no Python call, and runs at
native speed in the scalar variants; ``register()`` replaces it in the calling process.

Parameters, named as Mitsuba's ``roughconductor`` names them where they exist:
``alpha`` or ``alpha_u`` / ``alpha_v`` (default 0.1), ``distribution`` (``ggx`` or
``beckmann``; Mitsuba's default, beckmann), ``material`` (a metal preset: Au, Ag, Cu, Al,
Cr, Fe, Ti, Ni, or ``none`` for F = 1, as in Mitsuba) or ``eta`` / ``k`` (RGB or one
value), plus ``model`` (default ``cui2023``), ``max_bounces`` (10) and ``uncorrelated``
(G1 G1 for ``single``: what ``roughconductor`` renders).

Every call hands the whole batch to the Rust core: one lane in the scalar variants, all
lanes of a wavefront in Mitsuba's evaluated (non-symbolic) LLVM mode. The random stream
of a lane is seeded from its sample values (``sample``) or from its pair of directions
(``eval``, ``pdf``), as pbrt-v4's LayeredBxDF seeds its walks, so renders are
deterministic. ``sample`` returns the model's MIS pdf, which the path integrator needs.

In the LLVM (JIT) variants a Python BSDF can only run in Dr.Jit's *evaluated* mode:
``register()`` turns ``dr.JitFlag.SymbolicLoops`` and ``dr.JitFlag.SymbolicCalls`` off
(process-wide, as Mitsuba's own Python-BSDF examples require); symbolic loops cannot call
out to Rust. The LLVM variants need a shared libLLVM 17 or newer (``DRJIT_LIBLLVM_PATH``).
Tested in ``scalar_rgb`` and ``llvm_ad_rgb`` (libLLVM 19).
"""

from __future__ import annotations

import numpy as np

from . import Bsdf

_PRESETS = {"au": "Au", "ag": "Ag", "cu": "Cu", "al": "Al", "cr": "Cr", "fe": "Fe", "ti": "Ti", "ni": "Ni"}


def _seed(*arrays):
    """A 63-bit seed per lane from the bits of its float32 inputs (a splitmix-style hash)."""
    h = np.zeros(arrays[0].shape[0], dtype=np.uint64)
    with np.errstate(over="ignore"):
        for a in arrays:
            for col in np.atleast_2d(a.T):
                h ^= np.ascontiguousarray(col, dtype=np.float32).view(np.uint32).astype(np.uint64)
                h = (h + np.uint64(0x9E3779B97F4A7C15)) * np.uint64(0xBF58476D1CE4E5B9)
                h ^= h >> np.uint64(31)
    return h & np.uint64((1 << 63) - 1)


def register():
    """Registers the ``multibounce`` BSDF with Mitsuba 3 (call after ``mi.set_variant``;
    in a JIT variant this also switches Dr.Jit to evaluated loops and calls)."""
    import drjit as dr
    import mitsuba as mi

    if not mi.variant().startswith("scalar"):
        dr.set_flag(dr.JitFlag.SymbolicLoops, False)
        dr.set_flag(dr.JitFlag.SymbolicCalls, False)

    def vec(v):
        """A Mitsuba 3-vector (scalar or wide) as rows of shape (N, 3)."""
        return np.stack([np.atleast_1d(np.asarray(c, dtype=np.float32)) for c in (v.x, v.y, v.z)], axis=1)

    def scalar_variant():
        return mi.variant().startswith("scalar")

    def out3(cls, rows):
        if scalar_variant():
            return cls(*map(float, rows[0]))
        return cls(*(mi.Float(np.ascontiguousarray(rows[:, i])) for i in range(3)))

    def out1(values):
        return float(values[0]) if scalar_variant() else mi.Float(np.ascontiguousarray(values))

    class MultibounceBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            alpha = props.get("alpha", 0.1)
            au, av = props.get("alpha_u", alpha), props.get("alpha_v", alpha)
            material = str(props.get("material", "none"))
            if "eta" in props or "k" in props:
                rgb = lambda name: np.broadcast_to(np.asarray(props.get(name, 0.0), dtype=float), (3,))  # noqa: E731
                fresnel = (rgb("eta"), rgb("k"))
            elif material.lower() == "none":
                fresnel = "one"
            elif material.lower() in _PRESETS:
                fresnel = _PRESETS[material.lower()]
            else:
                raise ValueError(f"multibounce: unknown material '{material}': expected none or one of "
                                 + ", ".join(_PRESETS.values()))
            self.bsdf = Bsdf(str(props.get("model", "cui2023")), alpha=(float(au), float(av)),
                             distribution=str(props.get("distribution", "beckmann")), fresnel=fresnel,
                             max_bounces=int(props.get("max_bounces", 10)),
                             uncorrelated=bool(props.get("uncorrelated", False)))
            flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def sample(self, ctx, si, sample1, sample2, active=True):
            wi = vec(si.wi)
            u = np.stack([np.atleast_1d(np.asarray(sample1, dtype=np.float32)), *vec_2(sample2)], axis=1)
            u = np.minimum(u, np.float32(1.0 - 2 ** -24))
            # One call for the whole batch; each lane on its own stream, seeded from its
            # sample values (an invalid sample comes back as zeros).
            out = self.bsdf.sample(wi, u=u, seed=_seed(u))
            bs = mi.BSDFSample3f()
            bs.wo = out3(mi.Vector3f, out["wo"])
            bs.pdf = out1(out["pdf"])
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
            bs.sampled_component = 0
            return bs, out3(mi.Color3f, out["weight"])

        def _eval_rows(self, si, wo):
            wi, w = vec(si.wi), vec(wo)
            f = self.bsdf.eval(wi, w, seed=_seed(wi, w))
            # Mitsuba's eval includes the cosine of the outgoing direction.
            return f * np.abs(w[:, 2:3]), self.bsdf.pdf(wi, w)

        def eval(self, ctx, si, wo, active=True):
            return out3(mi.Color3f, self._eval_rows(si, wo)[0])

        def pdf(self, ctx, si, wo, active=True):
            return out1(self.bsdf.pdf(vec(si.wi), vec(wo)))

        def eval_pdf(self, ctx, si, wo, active=True):
            f, p = self._eval_rows(si, wo)
            return out3(mi.Color3f, f), out1(p)

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"MultibounceBSDF[{self.bsdf!r}]"

    def vec_2(v):
        return [np.atleast_1d(np.asarray(v.x, dtype=np.float32)), np.atleast_1d(np.asarray(v.y, dtype=np.float32))]

    mi.register_bsdf("multibounce", lambda props: MultibounceBSDF(props))
