"""Multiple-bounce Smith microfacet BSDFs: Cui et al. 2023 (``cui2023``, the default) and
the models it is compared with, from Python.

>>> import multibounce as mb, numpy as np
>>> bsdf = mb.Bsdf("cui2023", alpha=0.5, fresnel="Au")
>>> wi = mb.direction(30.0, 0.0); wo = mb.direction(60.0, 180.0)
>>> f = bsdf.eval(np.tile(wi, (1000, 1)), np.tile(wo, (1000, 1)), seed=1).mean(axis=0)

Directions are rows of shape ``(N, 3)`` (or one ``(3,)`` vector) in the local shading
frame: ``+z`` the normal, ``alpha_x`` along ``x``, every direction pointing away from the
surface. Any float dtype and memory layout is accepted. Row ``i`` of a call with seed
``s`` uses the random stream ``(s, i)``, so results are those of the Rust API for that
stream, bit for bit, on any thread count. The work runs in parallel without the GIL.
Names, ranges and error messages are the command line's; bad values raise
``ValueError``.
"""

from __future__ import annotations

import numpy as np

from . import _multibounce
from ._multibounce import dielectric_models, models

__all__ = ["Bsdf", "direction", "render", "render_part", "merge_parts", "tables", "models", "dielectric_models", "__version__"]
__version__ = _multibounce.__version__


def direction(theta_deg, phi_deg):
    """Unit directions from polar and azimuthal angles in degrees (broadcast), shape (..., 3)."""
    t, p = np.radians(np.asarray(theta_deg, dtype=np.float64)), np.radians(np.asarray(phi_deg, dtype=np.float64))
    t, p = np.broadcast_arrays(t, p)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).astype(np.float32)


def _rows(x, name, n=None):
    """``x`` as a contiguous float32 array of shape (N, 3); a (3,) vector repeats to n rows."""
    a = np.asarray(x)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected numbers, got dtype {a.dtype}")
    a = a.astype(np.float32, copy=False)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3) or (3,), got {np.shape(x)}")
    if n is not None and a.shape[0] == 1 and n > 1:
        a = np.repeat(a, n, axis=0)
    return np.ascontiguousarray(a)


def _pair(wi, wo):
    """wi and wo as (N, 3) rows; a single vector repeats to the other's count."""
    wi, wo = _rows(wi, "wi"), _rows(wo, "wo")
    n = max(wi.shape[0], wo.shape[0])
    wi, wo = _rows(wi, "wi", n), _rows(wo, "wo", n)
    if wi.shape[0] != wo.shape[0]:
        raise ValueError(f"wi and wo: {wi.shape[0]} and {wo.shape[0]} rows")
    return wi, wo


def _fresnel(fresnel):
    """The CLI's Fresnel spelling from a string, (eta, k) RGB pairs, ("schlick", rgb) or ("dielectric", eta)."""
    if isinstance(fresnel, str):
        return fresnel
    if isinstance(fresnel, tuple) and len(fresnel) == 2 and isinstance(fresnel[0], str):
        kind, value = fresnel
        if kind == "dielectric":
            return f"dielectric:{float(value)}"
        if kind == "schlick":
            return "schlick:" + ",".join(str(float(v)) for v in np.broadcast_to(np.asarray(value, dtype=float), (3,)))
        raise ValueError(f"fresnel: unknown kind '{kind}': expected schlick or dielectric")
    if isinstance(fresnel, tuple) and len(fresnel) == 2:
        eta, k = (np.broadcast_to(np.asarray(v, dtype=float), (3,)) for v in fresnel)
        return "conductor:" + ",".join(map(str, eta)) + ":" + ",".join(map(str, k))
    raise ValueError(f"fresnel: expected a name, (eta, k), ('schlick', rgb) or ('dielectric', eta), got {fresnel!r}")


class Bsdf:
    """One BSDF model with its parameters.

    model: cui2023 (default), heitz2016, bitterli2022, wang2022, single, kulla-conty, turquin,
        tabulated.
    alpha: roughness, a number or (alpha_x, alpha_y), each in [1e-4, 4].
    distribution: "ggx" or "beckmann".
    fresnel: "one", a metal preset ("Au", "Ag", "Cu", "Al", "Cr", "Fe", "Ti", "Ni"),
        (eta, k) RGB triples, ("schlick", f0) or ("dielectric", eta) (single, heitz2016, cui2023 and tabulated).
    max_bounces: 1..=256 (default 10).
    estimator, mis_pdf, sampler, uncorrelated: the models' own options, as on the command line.
    """

    def __init__(self, model="cui2023", alpha=0.5, distribution="ggx", fresnel="one", max_bounces=10,
                 estimator=None, mis_pdf=None, sampler=None, uncorrelated=False):
        ax, ay = (alpha, alpha) if np.isscalar(alpha) else tuple(alpha)
        if not isinstance(max_bounces, (int, np.integer)) or not 1 <= int(max_bounces) <= 256:
            raise ValueError(f"max_bounces {max_bounces!r}: expected an integer in 1..=256")
        self._b = _multibounce.Bsdf(str(model), str(distribution), float(ax), float(ay), _fresnel(fresnel),
                                    int(max_bounces), estimator, mis_pdf, sampler, bool(uncorrelated))
        self._args = dict(model=model, alpha=alpha, distribution=distribution, max_bounces=max_bounces,
                          estimator=estimator, mis_pdf=mis_pdf, sampler=sampler, uncorrelated=uncorrelated)

    def __repr__(self):
        return repr(self._b)

    @property
    def name(self) -> str:
        return self._b.name

    @property
    def is_stochastic(self) -> bool:
        return self._b.is_stochastic

    @property
    def transmits(self) -> bool:
        return self._b.transmits

    def eval(self, wi, wo, seed=0, mode="radiance", orders=0):
        """f(wi, wo) (no cosine), RGB of shape (N, 3); with orders=K also the split by bounce
        count, shape (N, K, 3). seed: an int (row i on stream (seed, i)) or one uint64 per
        row (row i on stream (seed[i], 0), what a one-row call with that seed draws)."""
        wi, wo = _pair(wi, wo)
        seed, seeds = _seeds(seed, wi.shape[0])
        f, split = self._b.eval(wi, wo, seed, str(mode), int(orders), seeds)
        return (f, split) if orders else f

    def eval_spectral(self, wi, wo, eta, k, seed=0, mode="radiance"):
        """f(wi, wo) with a conductor's Fresnel per wavelength: eta and k of shape (W,) (the
        complex index at W wavelengths, e.g. a spectral renderer's), returns shape (N, W).
        One microfacet path serves every wavelength (only Fresnel depends on it): each
        group of three wavelengths is the model with those three indices, evaluated from
        the same streams, so a stochastic model retraces one path for all of them. This
        BSDF's own Fresnel is not used. seed as in eval."""
        eta = np.asarray(eta, dtype=np.float64).reshape(-1)
        k = np.asarray(k, dtype=np.float64).reshape(-1)
        if eta.shape != k.shape or eta.size == 0:
            raise ValueError(f"eta {eta.shape} and k {k.shape}: expected two arrays of the same length, at least 1")
        out = []
        for a in range(0, eta.size, 3):
            # The last group padded with its last wavelength.
            pick = [min(a + j, eta.size - 1) for j in range(3)]
            part = Bsdf(fresnel=(tuple(eta[pick]), tuple(k[pick])), **self._args)
            out.append(part.eval(wi, wo, seed, mode)[:, : min(3, eta.size - a)])
        return np.concatenate(out, axis=1)

    def pdf(self, wi, wo):
        """The MIS density of wo given wi, shape (N,)."""
        wi, wo = _pair(wi, wo)
        return self._b.pdf(wi, wo)

    def eval_pdf(self, wi, wo, seed=0, mode="radiance"):
        """(eval, pdf) of the same rows."""
        return self.eval(wi, wo, seed, mode), self.pdf(wi, wo)

    def sample(self, wi, u=None, seed=0, mode="radiance"):
        """Samples per row. u: sample values (uc, u0, u1) in [0, 1), shape (N, 3); drawn from
        the seed when None. seed as in eval. Returns a dict of wo (N, 3), weight (N, 3), pdf (N,),
        pdf_is_density (N,), bounces (N,), eta (N,: the relative index across the sample, 1 for
        a reflection; radiance divides a refraction's weight by eta^2) and valid (N,)."""
        wi = _rows(wi, "wi")
        if u is None:
            if np.ndim(seed) != 0:
                raise ValueError("seed: per-row seeds need the sample values u")
            u = np.random.default_rng(seed).random((wi.shape[0], 3), dtype=np.float32)
            u = np.minimum(u, np.float32(1.0 - 2 ** -24))
        u = _rows(u, "u", wi.shape[0])
        if u.shape[0] != wi.shape[0]:
            raise ValueError(f"wi and u: {wi.shape[0]} and {u.shape[0]} rows")
        if not np.all((u >= 0) & (u < 1)):
            raise ValueError("u: sample values must lie in [0, 1)")
        seed, seeds = _seeds(seed, wi.shape[0])
        wo, weight, pdf, dens, bounces, eta, valid = self._b.sample(wi, u, seed, str(mode), seeds)
        return {"wo": wo, "weight": weight, "pdf": pdf, "pdf_is_density": dens, "bounces": bounces, "eta": eta,
                "valid": valid}

    def albedo(self, theta_deg, samples=100_000, seed=0):
        """Directional albedo (mean sample weight, RGB) for incidence angles theta_deg (degrees,
        azimuth 0), and its standard error: two arrays of shape (N, 3)."""
        theta = np.atleast_1d(np.asarray(theta_deg, dtype=np.float64))
        if not np.all((theta >= 0) & (theta < 90)):
            raise ValueError("theta_deg: expected angles in [0, 90) degrees")
        if int(samples) < 1:
            raise ValueError("samples: expected at least 1")
        return self._b.albedo(_rows(direction(theta, 0.0), "wi"), int(samples), int(seed))


def _seeds(seed, rows):
    """(seed, None) for one seed, (0, uint64 array) for one seed per row."""
    if np.ndim(seed) == 0:
        return int(seed), None
    seeds = np.ascontiguousarray(seed, dtype=np.uint64).reshape(-1)
    if seeds.shape[0] != rows:
        raise ValueError(f"seed: {seeds.shape[0]} per-row seeds for {rows} rows")
    return 0, seeds


def render(scene="spheres", spp=None, model=None, resolution=None, seed=1, max_depth=None, client=None,
           passes_per_task=None, progress=None, color=None):
    """Renders a built-in scene (spheres, furnace, paper, mis, glass) or a pbrt-v4 file with
    multibounce's path tracer; returns the linear RGB image, shape (height, width, 3).

    color: "spectral" (sampled wavelengths, as pbrt-v4 renders) or "rgb"; default spectral
    for a pbrt-v4 file and rgb for a built-in scene, as the command line renders them.

    client: a dask.distributed Client. The passes (one sample per pixel each) are split into
    tasks of passes_per_task passes (default: four tasks per worker), rendered on the
    cluster's workers and merged. The pixel sums are exact, so the image is bit-identical to
    the one-process render of the same seed, whatever the split, the order the tasks finish
    in, or a worker lost mid-run (the cluster reruns its task). progress(done, total) is
    called as tasks complete. A scene file must be readable at the same path on the workers.
    """
    if client is None:
        return _multibounce.render(str(scene), spp, model, resolution, int(seed), max_depth, color)
    from distributed import as_completed

    spp = int(spp) if spp is not None else _multibounce.scene_spp(str(scene), model, resolution)
    if not 1 <= spp <= 1_000_000:
        raise ValueError(f"spp {spp}: expected 1..=1000000")
    step = _task_size(client, spp, passes_per_task, "passes_per_task")
    ranges = [(a, min(a + step, spp)) for a in range(0, spp, step)]
    futures = [
        client.submit(_multibounce.render_part, str(scene), a, b, model, resolution, int(seed), max_depth, color,
                      pure=True, key=f"multibounce-part-{scene}-{model}-{resolution}-{seed}-{max_depth}-{color}-{a}-{b}")
        for a, b in ranges
    ]
    # Parts are combined on the workers as they complete, in groups (a tree: no machine
    # holds every part; exact sums, so the grouping does not change a bit).
    pending, done, total = [], 0, len(futures)
    for future in as_completed(futures):
        done += 1
        if progress is not None:
            progress(done, total)
        pending.append(future)
        if len(pending) == _GROUP:
            pending = [client.submit(_multibounce.combine_parts, pending, pure=True)]
    image, _ = _multibounce.merge_parts(client.gather(pending))
    return image


# Parts combined per reduction task.
_GROUP = 8


def _task_size(client, n, size, name):
    """Items (passes, jobs) per task: `size`, or four tasks per worker of the cluster."""
    if size is None:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        return max(1, -(-n // (4 * workers)))
    if int(size) < 1:
        raise ValueError(f"{name} {size}: expected at least 1")
    return int(size)


def tables(families=("conductor", "dielectric", "lobe"), quick=False, effort=1.0, seed=1, client=None,
           jobs_per_task=None, progress=None):
    """The ground-truth tables of the exact model (as `multibounce tables --export`):
    a dict of name -> (values, stderr), numpy arrays shaped by the table's axes then its
    channels. quick: the small test set; effort multiplies every walk count.

    client: a dask.distributed Client. The jobs (each with its own random stream) are split
    into tasks of jobs_per_task jobs (default: four tasks per worker) on the cluster's
    workers; the tables are bit-identical to the one-process ones. progress(done, total) is
    called as tasks complete."""
    fam = [str(f) for f in families]
    n = _multibounce.table_job_count(bool(quick), float(effort), fam)
    if client is None:
        parts = [_multibounce.table_jobs(bool(quick), float(effort), fam, 0, n, int(seed))]
    else:
        from distributed import as_completed

        step = _task_size(client, n, jobs_per_task, "jobs_per_task")
        futures = [
            client.submit(_multibounce.table_jobs, bool(quick), float(effort), fam, a, min(a + step, n), int(seed),
                          pure=True, key=f"multibounce-tables-{quick}-{effort}-{'+'.join(fam)}-{seed}-{a}-{step}")
            for a in range(0, n, step)
        ]
        done = {}
        for k, future in enumerate(as_completed(futures), 1):
            done[future.key] = future.result()
            if progress is not None:
                progress(k, len(futures))
        parts = [done[f.key] for f in futures]
    out = {}
    for name, shape, values, stderr in _multibounce.table_assemble(bool(quick), float(effort), fam, parts):
        out[name] = (values.reshape(shape), stderr.reshape(shape))
    return out


def render_part(scene, first, end, model=None, resolution=None, seed=1, max_depth=None, color=None):
    """The exact pixel sums of passes first..end of a render, as bytes (for merge_parts):
    what one task of render(client=...) computes, for any other scheduler."""
    return _multibounce.render_part(str(scene), int(first), int(end), model, resolution, int(seed), max_depth, color)


def merge_parts(parts):
    """Merges parts (render_part) of one render into its image (H, W, 3) and the number of
    passes they hold; a ValueError names a part of another render or overlapping passes."""
    return _multibounce.merge_parts([bytes(p) for p in parts])
