"""The Mitsuba 3 plugin in the ``llvm_ad_rgb`` variant (Dr.Jit's evaluated mode; needs a
shared libLLVM 17 or newer, which scripts/python_tests.sh unpacks from Debian's
libllvm19): the white furnace, and ``single`` with uncorrelated G against
``roughconductor``, as in ``scalar_rgb``; and the same scene in both variants agrees."""

import os

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

import multibounce.mitsuba as mbm  # noqa: E402
import test_mitsuba as scalar  # noqa: E402


def _llvm_available():
    if not os.environ.get("DRJIT_LIBLLVM_PATH") and "llvm_ad_rgb" not in mi.variants():
        return False
    try:
        mi.set_variant("llvm_ad_rgb")
        return True
    except Exception:  # no usable libLLVM: Dr.Jit raises on set_variant
        return False


@pytest.fixture(autouse=True, scope="module")
def variant():
    if not _llvm_available():
        pytest.skip("llvm_ad_rgb needs a shared libLLVM >= 17 (DRJIT_LIBLLVM_PATH)")
    mi.set_variant("llvm_ad_rgb")
    mbm.register()
    yield
    mi.set_variant("scalar_rgb")


def test_cui2023_vanishes_in_a_white_furnace_in_llvm():
    assert mi.variant() == "llvm_ad_rgb"
    scalar.test_cui2023_vanishes_in_a_white_furnace_and_roughconductor_does_not()


def test_single_uncorrelated_matches_roughconductor_in_llvm():
    scalar.test_single_uncorrelated_matches_roughconductor()


def test_llvm_and_scalar_agree_in_mean():
    bsdf = {"type": "multibounce", "model": "cui2023", "alpha": 0.5, "material": "Au", "distribution": "ggx"}
    sun = {"type": "directional", "direction": [0.4, 0.5, -0.77], "irradiance": {"type": "rgb", "value": 3.0}}
    m = scalar.interior()
    llvm = scalar.render(bsdf, spp=32, seed=4, emitter=sun)[m]
    mi.set_variant("scalar_rgb")
    mbm.register()
    try:
        ref = scalar.render(bsdf, spp=32, seed=5, emitter=sun)[m]
    finally:
        mi.set_variant("llvm_ad_rgb")
        mbm.register()
    # Per-pixel differences of two independent renders: the image cancels, the noise stays.
    d = llvm.mean(axis=1) - ref.mean(axis=1)
    se = d.std() / np.sqrt(d.size)
    assert abs(d.mean()) < 5 * se + 1e-3, (d.mean(), se)
