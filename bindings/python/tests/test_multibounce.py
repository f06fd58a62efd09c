"""The Python package against the command line and the C API, the furnace, shapes,
dtypes and bad input. Run by scripts/python_tests.sh (CI), which builds the wheel."""

import json
import os
import subprocess

import numpy as np
import pytest

import multibounce as mb

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
CLI = os.environ.get("MULTIBOUNCE_CLI", os.path.join(ROOT, "target", "release", "multibounce"))


def cli_eval(models, **kw):
    args = [CLI, "eval", "--json", "--model", models, "-f", kw["fresnel"], "--alpha", str(kw["alpha"]),
            "--wi", kw["wi"], "--wo", kw["wo"], "-n", str(kw.get("n", 20000))]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    return {j["model"]: j for j in map(json.loads, out.splitlines())}


def test_values_agree_with_the_command_line():
    wi, wo = mb.direction(30.0, 0.0), mb.direction(60.0, 180.0)
    cli = cli_eval("single,cui2023", fresnel="Au", alpha=0.5, wi="30,0", wo="60,180")
    single = mb.Bsdf("single", alpha=0.5, fresnel="Au").eval(wi, wo)[0]
    assert np.allclose(single, cli["single"]["f_rgb"], rtol=1e-6, atol=0), (single, cli["single"]["f_rgb"])
    n = 20000
    f = mb.Bsdf("cui2023", alpha=0.5, fresnel="Au").eval(np.tile(wi, (n, 1)), np.tile(wo, (n, 1)), seed=1)
    mean, se = f.mean(axis=0), f.std(axis=0) / np.sqrt(n)
    # The CLI's standard error is of the same size (same count): 5 combined sigmas.
    assert np.all(np.abs(mean - cli["cui2023"]["f_rgb"]) < 5 * np.sqrt(2) * se), (mean, cli["cui2023"]["f_rgb"], se)


def test_rows_use_the_streams_of_the_c_api_bit_for_bit():
    path = os.environ.get("MULTIBOUNCE_C_OUTPUT")
    if path is None:
        pytest.skip("scripts/python_tests.sh runs the C example first and sets MULTIBOUNCE_C_OUTPUT")
    c = {l.split()[0]: l.split()[1:] for l in open(path)}
    wi, wo = mb.direction(30.0, 0.0), mb.direction(60.0, 180.0)
    n = 20000
    g = mb.Bsdf("cui2023", alpha=0.5, fresnel="Au").eval(np.tile(wi, (n, 1)), np.tile(wo, (n, 1)), seed=1)[:, 1]
    # Same f32 values summed in f64 by both: equal up to summation order.
    assert abs(g.astype(np.float64).mean() - float(c["cui2023_f_green_mean"][0])) < 1e-6


def test_energy_is_conserved_in_a_white_furnace():
    bsdf = mb.Bsdf("cui2023", alpha=1.0, fresnel="one", max_bounces=256)
    a, se = bsdf.albedo([0.0, 45.0, 80.0], samples=100_000, seed=3)
    assert np.all(np.abs(a - 1.0) < 5 * se + 1e-3), (a, se)
    single, sse = mb.Bsdf("single", alpha=1.0).albedo([45.0], samples=100_000)
    assert np.all(single < 1.0 - 5 * sse - 0.1), single
    glass, gse = mb.Bsdf("heitz2016", alpha=0.5, fresnel=("dielectric", 1.5), max_bounces=256).albedo([60.0], 50_000)
    assert np.all(np.abs(glass - 1.0) < 5 * gse + 1e-3), glass


def test_shapes_orders_and_sampling():
    b = mb.Bsdf("cui2023", alpha=(0.3, 0.6), fresnel="Cu")
    wi = mb.direction(np.linspace(0, 80, 7), np.zeros(7))
    wo = mb.direction(45.0, 180.0)
    f, split = b.eval(wi, wo, seed=2, orders=4)
    assert f.shape == (7, 3) and split.shape == (7, 4, 3) and f.dtype == np.float32
    assert np.all(split.sum(axis=1) <= f + 1e-5)
    assert b.pdf(wi, wo).shape == (7,)
    s = b.sample(wi, seed=5)
    assert s["wo"].shape == (7, 3) and s["valid"].dtype == bool
    ok = s["valid"]
    assert np.allclose(np.linalg.norm(s["wo"][ok], axis=1), 1.0, atol=1e-3)
    assert np.all(np.isfinite(s["weight"])) and np.all(s["weight"] >= 0)
    glass = mb.Bsdf("single", alpha=0.3, fresnel=("dielectric", 1.5))
    t = glass.sample(np.tile(mb.direction(20.0, 0.0), (200, 1)), seed=1)
    assert glass.transmits and np.any(t["wo"][t["valid"], 2] < 0), "a dielectric transmits"


def test_dtypes_and_layouts_give_the_same_values():
    b = mb.Bsdf("heitz2016", alpha=0.8, fresnel="Ag")
    wi = mb.direction(np.linspace(5, 75, 11), np.linspace(0, 300, 11)).astype(np.float64)
    wo = mb.direction(np.linspace(70, 10, 11), np.linspace(90, 180, 11))
    ref = b.eval(wi.astype(np.float32), wo, seed=9)
    wide = np.zeros((11, 6))
    wide[:, ::2] = wi
    strided = wide[:, ::2]
    assert not strided.flags["C_CONTIGUOUS"]
    for w in (wi, strided, wi.tolist(), np.asfortranarray(wi)):
        assert np.array_equal(b.eval(w, wo, seed=9), ref)
    # The same seed gives the same numbers; another seed other numbers.
    assert np.array_equal(b.eval(wi, wo, seed=9), ref) and not np.array_equal(b.eval(wi, wo, seed=10), ref)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(model="cook"), "cook"),
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=float("nan")), "alpha"),
        (dict(fresnel="unobtainium"), "unobtainium"),
        (dict(distribution="phong"), "phong"),
        (dict(max_bounces=0), "max_bounces"),
        (dict(model="wang2022", fresnel=("dielectric", 1.5)), "cui2023, heitz2016, single and tabulated"),
        (dict(model="single", estimator="bdpt"), "estimator"),
    ],
)
def test_bad_parameters_raise_value_errors_naming_them(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        mb.Bsdf(**kwargs)


def test_bad_arrays_raise_value_errors():
    b = mb.Bsdf()
    with pytest.raises(ValueError, match="shape"):
        b.eval(np.zeros((4, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="rows"):
        b.eval(np.ones((4, 3)), np.ones((5, 3)))
    with pytest.raises(ValueError, match="dtype"):
        b.eval(np.array([["a", "b", "c"]]), np.ones(3))
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        b.sample(mb.direction(10.0, 0.0), u=[0.5, 1.5, 0.1])
    with pytest.raises(ValueError, match="mode"):
        b.eval(mb.direction(10.0, 0.0), mb.direction(20.0, 0.0), mode="sideways")
    # NaN and downward directions are not errors: zero, as in Rust.
    f = b.eval([[np.nan, 0, 1], [0, 0, -1]], mb.direction(20.0, 0.0))
    assert np.all(f == 0)


def test_render_returns_an_image():
    img = mb.render("furnace", spp=4, model="cui2023", resolution=(16, 12))
    assert img.shape == (12, 16, 3) and img.dtype == np.float32 and np.all(np.isfinite(img))
    with pytest.raises(ValueError, match="unknown scene"):
        mb.render("no-such-scene")
    assert "cui2023" in mb.models()


def test_exported_tables_load_in_numpy_and_match_their_csv(tmp_path):
    # `tables --export` writes .npy that NumPy reads as written (shape, dtype, values),
    # and the tabulated model is a model by name like the others.
    out = tmp_path / "tables"
    subprocess.run([CLI, "tables", "--export", str(out), "--quick", "--only", "conductor",
                    "--format", "npy,csv"], check=True, capture_output=True)
    values = np.load(out / "ms_schlick_ggx.npy")
    stderr = np.load(out / "ms_schlick_ggx.stderr.npy")
    meta = json.loads((out / "ms_schlick_ggx.json").read_text())
    assert values.dtype == np.float32 and list(values.shape) == meta["shape"] == list(stderr.shape)
    lines = [l for l in (out / "ms_schlick_ggx.csv").read_text().splitlines() if not l.startswith("#")]
    rows = np.genfromtxt(lines, delimiter=",", names=True)
    assert np.array_equal(values.reshape(-1), rows["E_ms"].astype(np.float32))
    assert np.array_equal(stderr.reshape(-1), rows["E_ms_stderr"].astype(np.float32))
    bsdf = mb.Bsdf("tabulated", alpha=0.5, fresnel="one")
    wi = np.array([[0.0, 0.0, 1.0]])
    assert np.all(bsdf.eval(wi, wi) > 0)


def test_per_row_seeds_equal_one_row_calls():
    # seed may be one uint64 per row: row i then draws what a one-row call with seed[i] does.
    bsdf = mb.Bsdf("cui2023", alpha=0.7, fresnel="Au")
    rng = np.random.default_rng(3)
    wi = np.tile(mb.direction(40, 0), (5, 1))
    wo = np.tile(mb.direction(60, 150), (5, 1))
    seeds = rng.integers(0, 2**62, size=5, dtype=np.uint64)
    batched = bsdf.eval(wi, wo, seed=seeds)
    single = np.concatenate([bsdf.eval(wi[i], wo[i], seed=int(seeds[i])) for i in range(5)])
    assert np.array_equal(batched, single)
    u = rng.random((5, 3), dtype=np.float32)
    s = bsdf.sample(wi, u=u, seed=seeds)
    for i in range(5):
        one = bsdf.sample(wi[i], u=u[i], seed=int(seeds[i]))
        assert np.array_equal(s["wo"][i], one["wo"][0]) and np.array_equal(s["weight"][i], one["weight"][0])
    with pytest.raises(ValueError, match="per-row seeds"):
        bsdf.eval(wi, wo, seed=seeds[:3])


def test_models_take_exactly_the_registrys_fresnel_kinds():
    """The package accepts exactly the registry's (model, Fresnel kind) pairs and refuses the
    rest with the library's message, the one the command line and the C API give."""
    with_dielectric = mb.dielectric_models()
    assert "single" in with_dielectric and "heitz2016" in with_dielectric
    *rest, last = with_dielectric
    for model in mb.models():
        mb.Bsdf(model=model, fresnel="Au")
        if model in with_dielectric:
            b = mb.Bsdf(model=model, fresnel=("dielectric", 1.5))
            s = b.sample(mb.direction(150.0, 0.0), seed=1)
            assert np.all(s["eta"][s["valid"]] > 0)
        else:
            message = (f"{model} is a conductor model and takes no dielectric Fresnel (the models with a "
                       f"dielectric version: {', '.join(rest)} and {last})")
            with pytest.raises(ValueError) as e:
                mb.Bsdf(model=model, fresnel=("dielectric", 1.5))
            assert message in str(e.value)



def test_per_wavelength_fresnel_retraces_one_path_for_every_wavelength():
    # Five wavelengths of gold-like indices: each is the model built with that index,
    # bit for bit (the same streams), for a stochastic model and a deterministic one.
    eta = np.array([0.2, 0.35, 0.6, 1.1, 1.4])
    k = np.array([3.6, 2.9, 2.4, 1.9, 1.8])
    rng = np.random.default_rng(4)
    wi = np.column_stack([rng.normal(size=(16, 2)) * 0.4, np.ones(16)])
    wo = np.column_stack([rng.normal(size=(16, 2)) * 0.6, np.ones(16)])
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    for model in ["cui2023", "single"]:
        b = mb.Bsdf(model=model, alpha=0.6)
        f = b.eval_spectral(wi, wo, eta, k, seed=9)
        assert f.shape == (16, 5)
        for w in range(5):
            one = mb.Bsdf(model=model, alpha=0.6, fresnel=((eta[w],) * 3, (k[w],) * 3)).eval(wi, wo, seed=9)
            np.testing.assert_array_equal(f[:, w], one[:, 0])
        # And it is the Fresnel that changes: another index gives other values.
        other = b.eval_spectral(wi, wo, eta + 0.5, k, seed=9)
        lit = f != 0
        assert lit.sum() > f.size // 2, "most rows should reflect"
        assert np.all(other[lit] != f[lit])
    with pytest.raises(ValueError, match="same length"):
        mb.Bsdf().eval_spectral(wi, wo, eta, k[:3])


def test_scene_files_render_spectrally_unless_asked_for_rgb(tmp_path):
    scene = tmp_path / "gold.pbrt"
    scene.write_text(
        'LookAt 0 -4 0  0 0 0  0 0 1\nCamera "perspective" "float fov" 30\n'
        'Film "rgb" "integer xresolution" 8 "integer yresolution" 8\nWorldBegin\n'
        'LightSource "infinite" "rgb L" [1 1 1]\n'
        'Material "conductor" "spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k" "float roughness" 0.3\n'
        'Shape "sphere" "float radius" 1.2\n'
    )
    spectral = [mb.render(str(scene), spp=1024, model="single", seed=s) for s in (1, 2)]
    rgb = mb.render(str(scene), spp=1024, model="single", color="rgb")
    assert spectral[0].shape == rgb.shape == (8, 8, 3)
    # Gold's three point wavelengths are bluer than its spectrum seen through the observer
    # (docs/PBRT_PARITY.md): the RGB render's blue differs from the spectral one's by more
    # than five standard errors, each render's pixel variance taken from the two spectral
    # seeds' pixel differences, (s1 - s2)^2 / 2.
    s1, s2, r = (img[2:6, 2:6, 2] for img in (*spectral, rgb))
    n = s1.size
    var = np.mean((s1 - s2) ** 2) / 2
    se = np.sqrt(var / n + var / (2 * n))  # the RGB mean against the two seeds' mean
    assert se > 0 and abs(r.mean() - (s1.mean() + s2.mean()) / 2) > 5 * se, (s1.mean(), s2.mean(), r.mean(), se)
    with pytest.raises(ValueError, match="color"):
        mb.render(str(scene), spp=1, color="cmyk")
