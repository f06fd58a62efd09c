"""The Mitsuba 3 plugin (``multibounce.mitsuba``) in Mitsuba 3.9's ``scalar_rgb``
variant: a white furnace where ``cui2023`` vanishes and Mitsuba's ``roughconductor``
darkens, and the plugin's ``single`` with uncorrelated G against ``roughconductor`` in the
same render (per-pixel relMSE at the noise level of two roughconductor renders)."""

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")  # scripts/python_tests.sh installs it: CI runs these

import multibounce.mitsuba as mbm  # noqa: E402
from mitsuba_scene import interior, scene_dict  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def variant():
    # Set per module, not at import: test_mitsuba_llvm.py switches to llvm_ad_rgb.
    mi.set_variant("scalar_rgb")
    mbm.register()


def render(bsdf, spp=16, res=24, seed=0, emitter=None):
    scene = mi.load_dict(scene_dict(mi, bsdf, spp=spp, res=res, emitter=emitter))
    return np.array(mi.render(scene, seed=seed))[..., :3]


def test_cui2023_vanishes_in_a_white_furnace_and_roughconductor_does_not():
    m = interior()
    img = render({"type": "multibounce", "model": "cui2023", "alpha": 1.0, "material": "none",
                  "distribution": "ggx", "max_bounces": 64})
    v = img[m].mean(axis=1)
    mean, se = v.mean(), v.std() / np.sqrt(v.size)
    assert abs(mean - 1.0) < 5 * se + 2e-3, (mean, se)
    rc = render({"type": "roughconductor", "alpha": 1.0, "material": "none", "distribution": "ggx"})
    assert rc[m].mean() < 0.8, rc[m].mean()


def test_single_uncorrelated_matches_roughconductor():
    # A directional light gives the sphere structure; F = 1 avoids the metals' spectra.
    sun = {"type": "directional", "direction": [0.4, 0.5, -0.77], "irradiance": {"type": "rgb", "value": 3.0}}
    common = {"alpha": 0.4, "material": "none", "distribution": "ggx"}
    ours = render({"type": "multibounce", "model": "single", "uncorrelated": True, **common}, spp=32, seed=1, emitter=sun)
    rc1 = render({"type": "roughconductor", **common}, spp=32, seed=2, emitter=sun)
    rc2 = render({"type": "roughconductor", **common}, spp=32, seed=3, emitter=sun)
    m = interior()

    def rel_mse(a, b):
        return float(np.mean((a[m] - b[m]) ** 2 / (0.5 * (a[m] + b[m]) ** 2 + 1e-2)))

    noise = rel_mse(rc1, rc2)
    assert rel_mse(ours, rc1) < 2.0 * noise + 1e-5, (rel_mse(ours, rc1), noise)
    assert abs(ours[m].mean() - rc1[m].mean()) < 0.02 * rc1[m].mean()


def test_unknown_material_is_a_clear_error():
    with pytest.raises(Exception, match="unobtainium"):
        render({"type": "multibounce", "material": "unobtainium"})
