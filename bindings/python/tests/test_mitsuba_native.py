"""The native Mitsuba 3 plugin (integrations/mitsuba3, installed into the venv's Mitsuba by
scripts/python_tests.sh): each test runs in a fresh process that imports only Mitsuba
(mitsuba_native_worker.py), so the plugin is found as Mitsuba's own plugins are.

Comparisons with Mitsuba's BSDFs render two seeds of each and require (a) the per-pixel
squared difference between the two BSDFs to be within the two-seed noise, 5 sigma of the
ratio's spread (2 / sqrt(n) for n values) above it, and (b) the per-channel means to agree
within 5 standard errors of the pixel differences. Negative controls (the same BSDF 5 %
darker through ``specular_reflectance``, a constant roughness for a texture) must fail."""

import os
import subprocess
import sys
import tempfile
import textwrap

import numpy as np
import pytest
from mitsuba_scene import interior

mi = pytest.importorskip("mitsuba")  # scripts/python_tests.sh installs it: CI runs these

HERE = os.path.dirname(os.path.abspath(__file__))
PLUGIN = os.path.join(os.path.dirname(mi.__file__), "plugins", "multibounce.so")

if not os.path.exists(PLUGIN):
    if os.environ.get("MULTIBOUNCE_NATIVE_REQUIRED") == "1":
        raise RuntimeError(f"the native plugin is not installed at {PLUGIN}: integrations/mitsuba3/build.sh")
    pytest.skip("the native plugin is not installed (bash integrations/mitsuba3/build.sh)", allow_module_level=True)


def run(variant, code, evaluated=False, check=True):
    """Runs `code` in the worker; returns (its `out` arrays, stderr)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "out.npz")
        env = dict(os.environ, MB_EVALUATED="1" if evaluated else "0")
        p = subprocess.run([sys.executable, os.path.join(HERE, "mitsuba_native_worker.py"), variant, path],
                           input=textwrap.dedent(code), capture_output=True, text=True, env=env)
        if check and p.returncode != 0:
            raise AssertionError(f"worker failed ({variant}):\n{p.stderr[-3000:]}")
        out = dict(np.load(path)) if os.path.exists(path) else {}
        return out, p.stderr


def agreement(a, b, mask):
    """(a, b): renders of two seeds each, shape (2, res, res, 3). Returns (difference,
    noise, limit, mean differences, their 5-sigma bounds)."""
    norm = b.mean(0)[mask] ** 2 + 1e-2
    d = np.mean((a[0] - b[0])[mask] ** 2 / norm)
    noise = 0.5 * (np.mean((a[0] - a[1])[mask] ** 2 / norm) + np.mean((b[0] - b[1])[mask] ** 2 / norm))
    n = norm.size
    diff = (a.mean(0) - b.mean(0))[mask]
    return d, noise, noise * (1 + 10 / np.sqrt(n)) + 1e-7, diff.mean(0), 5 * diff.std(0) / np.sqrt(len(diff)) + 1e-4


def disagreement(a, b, mask):
    """Why two stacks of renders disagree, or None."""
    d, noise, limit, mean, bound = agreement(a, b, mask)
    if d >= limit:
        return f"per-pixel difference {d:.3g} over the noise {noise:.3g} (limit {limit:.3g})"
    if not np.all(np.abs(mean) < bound):
        return f"channel means differ by {mean} (5 sigma {bound})"
    return None


def assert_agree(a, b, mask, what):
    why = disagreement(a, b, mask)
    assert why is None, f"{what}: {why}"


SUN = '{"type": "directional", "direction": [0.4, 0.5, -0.77], "irradiance": {"type": "rgb", "value": 3.0}}'


@pytest.mark.parametrize("variant", ["scalar_rgb", "scalar_spectral"])
def test_cui2023_vanishes_in_a_white_furnace(variant):
    out, _ = run(variant, """
        common = {"alpha": 1.0, "distribution": "ggx"}
        out["cui"] = render({"type": "multibounce", "model": "cui2023", "max_bounces": 64, **common}, spp=32, seeds=(1, 2))
        out["single"] = render({"type": "multibounce", "model": "single", **common}, spp=8, seeds=(1,))
    """)
    m = interior(24)
    v = out["cui"][:, m].mean(axis=2).ravel()
    mean, se = v.mean(), v.std() / np.sqrt(v.size)
    assert abs(mean - 1.0) < 5 * se + 2e-3, (variant, mean, se)
    # The furnace can fail: single scattering loses about a quarter at alpha 1.
    assert out["single"][:, m].mean() < 1.0 - 50 * se, out["single"][:, m].mean()


@pytest.mark.parametrize("variant", ["scalar_rgb", "scalar_spectral"])
@pytest.mark.parametrize("params", [
    {"alpha": 0.3, "material": "Au", "distribution": "ggx"},
    {"alpha_u": 0.08, "alpha_v": 0.5, "material": "Cu", "distribution": "beckmann"},
    {"alpha": 0.4, "eta": {"type": "rgb", "value": [0.2, 0.9, 1.1]}, "k": {"type": "rgb", "value": [3.9, 2.4, 2.2]}, "distribution": "ggx"},
], ids=["Au-ggx", "Cu-anisotropic-beckmann", "eta-k"])
def test_single_uncorrelated_matches_roughconductor_per_pixel(variant, params):
    out, _ = run(variant, f"""
        params = {params!r}
        sun = {SUN}
        out["ours"] = render({{"type": "multibounce", "model": "single", "uncorrelated": True, **params}}, spp=256, seeds=(1, 2), emitter=sun)
        out["rc"] = render({{"type": "roughconductor", **params}}, spp=256, seeds=(3, 4), emitter=sun)
        out["dark"] = render({{"type": "multibounce", "model": "single", "uncorrelated": True, "specular_reflectance": 0.95, **params}}, spp=256, seeds=(1, 2), emitter=sun)
    """)
    m = interior(24)
    assert_agree(out["ours"], out["rc"], m, f"{variant} {params}")
    assert disagreement(out["dark"], out["rc"], m), "the comparison cannot see a 5 % darker BSDF"


def test_textured_roughness_matches_roughconductor():
    out, _ = run("scalar_rgb", f"""
        alpha = {{"type": "checkerboard", "color0": 0.05, "color1": 0.5, "to_uv": mi.ScalarTransform4f().scale([4, 4, 1])}}
        sun = {SUN}
        out["ours"] = render({{"type": "multibounce", "model": "single", "uncorrelated": True, "alpha": alpha, "material": "Al"}}, spp=256, seeds=(1, 2), emitter=sun)
        out["rc"] = render({{"type": "roughconductor", "alpha": alpha, "material": "Al"}}, spp=256, seeds=(3, 4), emitter=sun)
        out["flat"] = render({{"type": "multibounce", "model": "single", "uncorrelated": True, "alpha": 0.05, "material": "Al"}}, spp=256, seeds=(1, 2), emitter=sun)
    """)
    m = interior(24)
    assert_agree(out["ours"], out["rc"], m, "checkerboard alpha")
    assert disagreement(out["flat"], out["rc"], m), "a constant roughness passes for the texture"


def test_dielectric_mode_matches_roughdielectric_per_pixel():
    out, _ = run("scalar_rgb", f"""
        params = {{"alpha": 0.3, "int_ior": 1.5, "ext_ior": 1.0, "distribution": "ggx"}}
        sun = {SUN}
        out["ours"] = render({{"type": "multibounce", "model": "single", "uncorrelated": True, **params}}, spp=256, seeds=(1, 2), emitter=sun)
        out["rd"] = render({{"type": "roughdielectric", **params}}, spp=256, seeds=(3, 4), emitter=sun)
        # 256 spp: the test must see the 7 % a plugin that drops samples of MIS pdf 0 loses.
        out["furnace"] = render({{"type": "multibounce", "model": "heitz2016", "alpha": 1.0, "int_ior": 1.5, "distribution": "ggx", "max_bounces": 256}}, spp=256, seeds=(1, 2), max_depth=256)
    """)
    m = interior(24)
    assert_agree(out["ours"], out["rd"], m, "rough glass")
    v = out["furnace"][:, m].mean(axis=2).ravel()
    assert abs(v.mean() - 1.0) < 5 * v.std() / np.sqrt(v.size) + 2e-3, v.mean()


def test_the_context_is_honoured_and_calls_are_deterministic():
    out, _ = run("scalar_rgb", """
        def bsdf(d):
            return mi.load_dict(dict({"type": "multibounce", "alpha": 0.5}, **d))
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(0.3, 0.2, 0.932737905)
        si.wi = si.wi / dr.norm(si.wi)
        wo_r = mi.Vector3f(-0.5, 0.1, 0.860232527)
        wo_t = mi.Vector3f(-0.2, 0.1, -0.974679434)
        radiance, importance = mi.BSDFContext(), mi.BSDFContext(mi.TransportMode.Importance)
        no_glossy = mi.BSDFContext(mi.TransportMode.Radiance, +mi.BSDFFlags.Diffuse)
        only_t = mi.BSDFContext(mi.TransportMode.Radiance, +mi.BSDFFlags.All, 1)
        cui = bsdf({"model": "cui2023", "material": "Au"})
        glass = bsdf({"model": "single", "int_ior": 1.5, "ext_ior": 1.0})
        e = lambda b, ctx, wo: np.array(b.eval(ctx, si, wo))
        out["twice"] = [e(cui, radiance, wo_r), e(cui, radiance, wo_r)]
        out["masked"] = [e(cui, no_glossy, wo_r), e(glass, only_t, wo_r)]
        out["t_modes"] = [e(glass, radiance, wo_t), e(glass, importance, wo_t)]
        out["t_only"] = e(glass, only_t, wo_t)
        v, p = cui.eval_pdf(radiance, si, wo_r)
        out["pdfs"] = [p, cui.pdf(radiance, si, wo_r)]
        bs, w = glass.sample(radiance, si, 0.9, [0.3, 0.6])
        bs2, w2 = glass.sample(radiance, si, 0.9, [0.3, 0.6])
        out["sample"] = [np.array(w), np.array(w2)]
        out["sample_eta"] = [bs.eta, float(bs.sampled_type), bs.sampled_component, bs.wo.z]
        # Sample values whose full-context sample refracts: with only reflection requested
        # the same sample must be dropped.
        only_r = mi.BSDFContext(mi.TransportMode.Radiance, +mi.BSDFFlags.GlossyReflection)
        refracted = []
        for k in range(64):
            u = [(k * 0.618034) % 1.0, (k * 0.414214) % 1.0, (k * 0.732051) % 1.0]
            full, wf = glass.sample(radiance, si, u[0], u[1:])
            if full.wo.z < 0 and np.array(wf).max() > 0:
                _, wr = glass.sample(only_r, si, u[0], u[1:])
                refracted.append(np.array(wr).max())
        out["reflection_only"] = refracted
        out["flags"] = [glass.flags(), cui.flags(), glass.component_count()]
    """)
    assert np.array_equal(out["twice"][0], out["twice"][1]) and out["twice"][0].min() > 0
    assert np.all(out["masked"] == 0.0)
    rad, imp = out["t_modes"]
    # Radiance divides a refraction by eta^2 (entering glass of 1.5); importance does not.
    assert rad.min() > 0 and np.allclose(imp / rad, 1.5 ** 2, rtol=1e-4), (rad, imp)
    assert np.array_equal(out["t_only"], rad)
    assert out["pdfs"][0] == out["pdfs"][1] and out["pdfs"][0] > 0
    assert np.array_equal(out["sample"][0], out["sample"][1])
    eta, sampled_type, component, z = out["sample_eta"]
    if z < 0:  # a refraction: eta is glass over air, the transmission component
        assert eta == pytest.approx(1.5) and sampled_type == int(mi.BSDFFlags.GlossyTransmission) and component == 1
    else:
        assert eta == 1.0 and sampled_type == int(mi.BSDFFlags.GlossyReflection) and component == 0
    # With only reflection requested a refracted sample is dropped.
    assert len(out["reflection_only"]) > 0 and np.all(out["reflection_only"] == 0), out["reflection_only"]
    assert out["flags"][2] == 2


def test_an_xml_scene_renders_with_the_mitsuba_command(tmp_path):
    xml = tmp_path / "furnace.xml"
    xml.write_text("""<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="64"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="30"/>
    <transform name="to_world"><lookat origin="0, -4, 0" target="0, 0, 0" up="0, 0, 1"/></transform>
    <sampler type="independent"><integer name="sample_count" value="32"/></sampler>
    <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere">
    <bsdf type="multibounce">
      <string name="model" value="cui2023"/><float name="alpha" value="1.0"/>
      <string name="distribution" value="ggx"/><integer name="max_bounces" value="64"/>
    </bsdf>
  </shape>
  <emitter type="constant"><rgb name="radiance" value="1.0"/></emitter>
</scene>
""")
    exe = os.path.join(os.path.dirname(sys.executable), "mitsuba")
    m = interior(24)
    for variant in ["scalar_rgb", "scalar_spectral"]:
        exr = tmp_path / f"{variant}.exr"
        p = subprocess.run([exe, "-m", variant, "-o", str(exr), str(xml)], capture_output=True, text=True)
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        mi.set_variant("scalar_rgb")
        img = np.array(mi.Bitmap(str(exr)))[..., :3]
        v = img[m].mean(axis=1)
        assert abs(v.mean() - 1.0) < 5 * v.std() / np.sqrt(v.size) + 2e-3, (variant, v.mean())
    out, _ = run("scalar_rgb", f"""
        scene = mi.load_file({str(xml)!r})
        out["img"] = np.array(mi.render(scene, seed=3))[..., :3]
    """)
    v = out["img"][m].mean(axis=1)
    assert abs(v.mean() - 1.0) < 5 * v.std() / np.sqrt(v.size) + 2e-3, v.mean()


@pytest.mark.parametrize("params, words", [
    ({"model": "cook"}, ["cook", "model"]),
    ({"distribution": "phong"}, ["phong", "distribution"]),
    ({"alpha": -0.5}, ["alpha"]),
    ({"max_bounces": 0}, ["max bounces"]),
    ({"material": "Au", "eta": 0.2}, ["eta", "material"]),
    ({"int_ior": 1.5, "material": "Au"}, ["int_ior", "material"]),
    ({"int_ior": 1.0, "ext_ior": 1.0}, ["int_ior"]),
    ({"model": "tabulated", "material": "Au"}, ["tabulated", "material"]),
    ({"model": "single", "estimator": "pt"}, ["estimator"]),
    ({"options": "estimator=fast"}, ["fast"]),
    ({"model": "cui2023", "uncorrelated": True}, ["uncorrelated"]),
    ({"alpha_u": 0.2}, ["alpha_v"]),
])
def test_bad_parameters_name_the_parameter(params, words):
    out, err = run("scalar_rgb", f"""
        try:
            mi.load_dict(dict({{"type": "multibounce"}}, **{params!r}))
            out["message"] = "loaded"
        except Exception as e:
            out["message"] = str(e)
    """)
    message = str(out["message"])
    assert message != "loaded", params
    for w in words:
        assert w in message, (params, message)


def _llvm_ready():
    probe = subprocess.run([sys.executable, "-c", "import mitsuba as mi; mi.set_variant('llvm_ad_rgb')"],
                           capture_output=True, text=True)
    return probe.returncode == 0


@pytest.mark.skipif(not _llvm_ready(), reason="llvm_ad_rgb needs a shared libLLVM >= 17 (DRJIT_LIBLLVM_PATH)")
def test_llvm_ad_rgb_in_evaluated_mode():
    code = f"""
        sun = {SUN}
        common = {{"alpha": 0.3, "material": "Au", "distribution": "ggx"}}
        out["ours"] = render({{"type": "multibounce", "model": "single", "uncorrelated": True, **common}}, spp=256, seeds=(1, 2), emitter=sun)
        out["rc"] = render({{"type": "roughconductor", **common}}, spp=256, seeds=(3, 4), emitter=sun)
        out["cui"] = render({{"type": "multibounce", "model": "cui2023", "alpha": 1.0, "distribution": "ggx", "max_bounces": 64}}, spp=32, seeds=(1, 2))
    """
    out, _ = run("llvm_ad_rgb", code, evaluated=True)
    m = interior(24)
    assert_agree(out["ours"], out["rc"], m, "llvm_ad_rgb")
    v = out["cui"][:, m].mean(axis=2).ravel()
    assert abs(v.mean() - 1.0) < 5 * v.std() / np.sqrt(v.size) + 2e-3, v.mean()
    # Symbolic mode (Dr.Jit's default) cannot call out: a clear error, not garbage.
    _, err = run("llvm_ad_rgb", code, evaluated=False, check=False)
    assert "evaluated mode" in err and "-W -W" in err, err[-2000:]


def test_a_build_without_the_wheels_instruction_set_fails(tmp_path):
    # Without -march=haswell Dr.Jit's arrays have another layout: the plugin would load and
    # return garbage. The source's static_assert must stop such a build.
    root = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
    env = dict(os.environ, MB_MARCH="x86-64")
    p = subprocess.run(["bash", os.path.join(root, "integrations", "mitsuba3", "build.sh"), "--python",
                        sys.executable, "--out", str(tmp_path), "--no-llvm"], capture_output=True, text=True, env=env)
    assert p.returncode != 0 and "-march=haswell" in p.stderr, p.stderr[-2000:]
    assert not (tmp_path / "plugins" / "multibounce.so").exists()
