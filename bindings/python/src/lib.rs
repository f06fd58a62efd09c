//! The compiled half of the `multibounce` Python package (`multibounce._multibounce`).
//! `python/multibounce/__init__.py` turns user input into contiguous `float32` arrays of
//! shape `(N, 3)` and calls these functions; they release the GIL and run over the rows in
//! parallel. Row `i` of a call with seed `s` draws from the stream `stream(s, i)`: the
//! result is the Rust API's for that stream, bit for bit, on any thread count.

use multibounce::models::{Estimator, MisPdf, ModelKind, Options, Sampler, build_named};
use multibounce::sampling::stream;
use multibounce::{BsdfFlags, Rgb, SampleValues, TransportMode};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn mode(m: &str) -> PyResult<TransportMode> {
    match m {
        "radiance" => Ok(TransportMode::Radiance),
        "importance" => Ok(TransportMode::Importance),
        other => Err(value_error(format!("unknown mode '{other}': expected radiance or importance"))),
    }
}

fn vec3(row: numpy::ndarray::ArrayView1<f32>) -> glam::Vec3 {
    glam::Vec3::new(row[0], row[1], row[2])
}

fn rgb_array(rows: Vec<Rgb>) -> Array2<f32> {
    vec3_array(rows.into_iter().map(Rgb::as_vec3).collect())
}

/// Rows of directions as an `(N, 3)` array.
fn vec3_array(rows: Vec<glam::Vec3>) -> Array2<f32> {
    let n = rows.len();
    Array2::from_shape_vec((n, 3), rows.into_iter().flat_map(|c| c.to_array()).collect()).unwrap_or_default()
}

/// One BSDF (see the package docstring for the parameters).
#[pyclass(frozen, module = "multibounce._multibounce")]
struct Bsdf {
    inner: Box<dyn multibounce::Bsdf>,
    description: String,
}

/// The stream of row `i`: `(seed, i)`, or with per-row `seeds` `(seeds[i], 0)` (what a
/// one-row call with that seed draws: the Mitsuba plugin's per-lane streams, batched).
fn row_streams<'a>(
    seed: u64,
    seeds: Option<&'a numpy::ndarray::ArrayView1<'a, u64>>,
    rows: usize,
) -> PyResult<impl Fn(usize) -> multibounce::sampling::Stream + Sync + 'a> {
    if let Some(s) = seeds.filter(|s| s.len() != rows) {
        return Err(PyValueError::new_err(format!("seed: {} per-row seeds for {rows} rows", s.len())));
    }
    Ok(move |i: usize| match seeds {
        Some(s) => stream(s[i], 0),
        None => stream(seed, i as u64),
    })
}

#[pymethods]
impl Bsdf {
    #[new]
    #[pyo3(signature = (model, distribution, alpha_x, alpha_y, fresnel, max_bounces, estimator=None, mis_pdf=None, sampler=None, uncorrelated=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        model: &str,
        distribution: &str,
        alpha_x: f32,
        alpha_y: f32,
        fresnel: &str,
        max_bounces: u32,
        estimator: Option<&str>,
        mis_pdf: Option<&str>,
        sampler: Option<&str>,
        uncorrelated: bool,
    ) -> PyResult<Self> {
        let options = Options {
            estimator: estimator.map(str::parse::<Estimator>).transpose().map_err(value_error)?,
            mis_pdf: mis_pdf.map(str::parse::<MisPdf>).transpose().map_err(value_error)?,
            sampler: sampler.map(str::parse::<Sampler>).transpose().map_err(value_error)?,
            uncorrelated,
            pbrt_masking: false,
        };
        let inner =
            build_named(model, distribution, (alpha_x, alpha_y), fresnel, max_bounces, options).map_err(value_error)?;
        let description = format!(
            "Bsdf(model='{model}', distribution='{distribution}', alpha=({alpha_x}, {alpha_y}), fresnel='{fresnel}', max_bounces={max_bounces})"
        );
        Ok(Self { inner, description })
    }

    fn __repr__(&self) -> String {
        self.description.clone()
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// Whether eval and sample are Monte Carlo estimates (the walks and position-free models).
    #[getter]
    fn is_stochastic(&self) -> bool {
        self.inner.flags().contains(BsdfFlags::STOCHASTIC)
    }

    /// Whether the BSDF transmits (a rough dielectric).
    #[getter]
    fn transmits(&self) -> bool {
        self.inner.flags().contains(BsdfFlags::TRANSMISSION)
    }

    /// `f(wi, wo)` per row, RGB `(N, 3)`, and with `orders > 0` the split by bounce count
    /// `(N, orders, 3)` as well.
    #[pyo3(signature = (wi, wo, seed, mode_name, orders, seeds=None))]
    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        wo: PyReadonlyArray2<'py, f32>,
        seed: u64,
        mode_name: &str,
        orders: usize,
        seeds: Option<PyReadonlyArray1<'py, u64>>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Option<Bound<'py, PyArray3<f32>>>)> {
        let m = mode(mode_name)?;
        let (wi, wo) = (wi.as_array(), wo.as_array());
        let seeds = seeds.as_ref().map(|s| s.as_array());
        let row_stream = row_streams(seed, seeds.as_ref(), wi.nrows())?;
        let bsdf = self.inner.as_ref();
        let rows: Vec<(Rgb, Vec<Rgb>)> = py.detach(|| {
            (0..wi.nrows())
                .into_par_iter()
                .map(|i| {
                    let mut rng = row_stream(i);
                    let mut split = vec![Rgb::ZERO; orders];
                    let f = bsdf.eval_with(vec3(wi.row(i)), vec3(wo.row(i)), m, &mut rng, &mut split);
                    (f, split)
                })
                .collect()
        });
        let split = (orders > 0).then(|| {
            let n = rows.len();
            Array3::from_shape_vec(
                (n, orders, 3),
                rows.iter().flat_map(|(_, s)| s.iter().flat_map(|c| c.to_array())).collect(),
            )
            .unwrap_or_else(|_| Array3::zeros((n, orders, 3)))
            .into_pyarray(py)
        });
        Ok((rgb_array(rows.into_iter().map(|r| r.0).collect()).into_pyarray(py), split))
    }

    /// The MIS density of `wo` given `wi`, per row.
    fn pdf<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        wo: PyReadonlyArray2<'py, f32>,
    ) -> Bound<'py, PyArray1<f32>> {
        let (wi, wo) = (wi.as_array(), wo.as_array());
        let bsdf = self.inner.as_ref();
        let p: Vec<f32> =
            py.detach(|| (0..wi.nrows()).into_par_iter().map(|i| bsdf.pdf(vec3(wi.row(i)), vec3(wo.row(i)))).collect());
        Array1::from(p).into_pyarray(py)
    }

    /// Samples per row from the sample values `u` (`uc, u0, u1` in `[0, 1)`): `wo`,
    /// `weight` (RGB), `pdf`, `pdf_is_density`, `bounces`, `eta` (the relative index
    /// across the sample: 1 for a reflection), and `valid` (False: no sample; the other
    /// entries are zero).
    #[pyo3(signature = (wi, u, seed, mode_name, seeds=None))]
    #[allow(clippy::type_complexity)]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        u: PyReadonlyArray2<'py, f32>,
        seed: u64,
        mode_name: &str,
        seeds: Option<PyReadonlyArray1<'py, u64>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let m = mode(mode_name)?;
        let (wi, u) = (wi.as_array(), u.as_array());
        let seeds = seeds.as_ref().map(|s| s.as_array());
        let row_stream = row_streams(seed, seeds.as_ref(), wi.nrows())?;
        let bsdf = self.inner.as_ref();
        let rows: Vec<Option<multibounce::BsdfSample>> = py.detach(|| {
            (0..wi.nrows())
                .into_par_iter()
                .map(|i| {
                    let mut rng = row_stream(i);
                    let v = SampleValues { uc: u[(i, 0)], u: [u[(i, 1)], u[(i, 2)]] };
                    if !v.is_valid() {
                        return None;
                    }
                    bsdf.sample_with(vec3(wi.row(i)), v, m, &mut rng)
                })
                .collect()
        });
        let wo = vec3_array(rows.iter().map(|s| s.map_or(glam::Vec3::ZERO, |s| s.wo)).collect());
        let weight = rgb_array(rows.iter().map(|s| s.map_or(Rgb::ZERO, |s| s.weight)).collect());
        let pdf = Array1::from(rows.iter().map(|s| s.map_or(0.0, |s| s.pdf)).collect::<Vec<_>>());
        let dens = Array1::from(rows.iter().map(|s| s.is_some_and(|s| s.pdf_is_density)).collect::<Vec<_>>());
        let bounces = Array1::from(rows.iter().map(|s| s.map_or(0, |s| s.bounces)).collect::<Vec<_>>());
        let eta = Array1::from(rows.iter().map(|s| s.map_or(0.0, |s| s.eta)).collect::<Vec<_>>());
        let valid = Array1::from(rows.iter().map(Option::is_some).collect::<Vec<_>>());
        Ok((
            wo.into_pyarray(py),
            weight.into_pyarray(py),
            pdf.into_pyarray(py),
            dens.into_pyarray(py),
            bounces.into_pyarray(py),
            eta.into_pyarray(py),
            valid.into_pyarray(py),
        ))
    }

    /// Directional albedo per incident direction: the mean sample weight over `samples`
    /// samples (row `i` on stream `(seed, i)`), RGB, and its standard error per channel; a
    /// transmissive BSDF in importance transport (the energy share).
    fn albedo<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        samples: u64,
        seed: u64,
    ) -> (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>) {
        let wi = wi.as_array();
        let bsdf = self.inner.as_ref();
        let m = multibounce::estimate::albedo_mode(bsdf);
        let rows: Vec<(Rgb, Rgb)> = py.detach(|| {
            (0..wi.nrows())
                .into_par_iter()
                .map(|i| {
                    let w = vec3(wi.row(i));
                    let mut rng = stream(seed, i as u64);
                    let (mut s, mut s2) = (glam::DVec3::ZERO, glam::DVec3::ZERO);
                    for _ in 0..samples {
                        let v = SampleValues::draw(&mut rng);
                        if let Some(smp) = bsdf.sample_with(w, v, m, &mut rng) {
                            let x = smp.weight.as_dvec3();
                            s += x;
                            s2 += x * x;
                        }
                    }
                    let n = samples.max(1) as f64;
                    let mean = s / n;
                    let se = ((s2 / n - mean * mean).max(glam::DVec3::ZERO) / n).powf(0.5);
                    (Rgb::from_vec3(mean.as_vec3()), Rgb::from_vec3(se.as_vec3()))
                })
                .collect()
        });
        let (m, e): (Vec<Rgb>, Vec<Rgb>) = rows.into_iter().unzip();
        (rgb_array(m).into_pyarray(py), rgb_array(e).into_pyarray(py))
    }
}

/// The scene of `render` and `render_part`: a built-in scene or a pbrt-v4 file, the model
/// and resolution overrides applied.
/// The scene `scene` with `model` and `resolution` applied, rendered spectrally or in RGB
/// as `color` says (`"spectral"`, `"rgb"`; default: spectral for a pbrt-v4 file, RGB for
/// a built-in scene, as the command line renders them).
fn scene_for(
    scene: &str,
    model: Option<&str>,
    resolution: Option<(u32, u32)>,
    color: Option<&str>,
) -> PyResult<multibounce_render::Scene> {
    use multibounce_render::builtin::{self, ModelChoice};
    let kind: Option<ModelKind> = model.map(str::parse).transpose().map_err(value_error)?;
    let file = scene.ends_with(".pbrt") || std::path::Path::new(scene).is_file();
    let spectral = match color {
        None => file,
        Some("spectral") => true,
        Some("rgb") => false,
        Some(other) => return Err(value_error(format!("color '{other}': expected 'spectral' or 'rgb'"))),
    };
    let mut s = if file {
        let mut loaded = multibounce_render::pbrt::load(std::path::Path::new(scene)).map_err(value_error)?.scene;
        if let Some(k) = kind {
            loaded
                .override_conductors(false, &|c| {
                    // Glass takes the model the registry says scenes render it with.
                    let k = if matches!(c.params.fresnel, multibounce::Fresnel::Dielectric { .. }) {
                        k.for_glass(c.model)
                    } else {
                        k
                    };
                    multibounce_render::Conductor::new(k, c.params, c.options.for_model(k))
                })
                .map_err(value_error)?;
        }
        loaded
    } else {
        let choice = ModelChoice { model: kind.unwrap_or_default(), ..ModelChoice::default() };
        builtin::scene(scene, &choice, None).map_err(value_error)?
    };
    if let Some((w, h)) = resolution {
        if !(1..=8192).contains(&w) || !(1..=8192).contains(&h) {
            return Err(value_error(format!("resolution {w}x{h}: expected sides in 1..=8192")));
        }
        (s.width, s.height) = (w, h);
    }
    if spectral {
        s.render_spectrally(multibounce_render::spectral::Lift::srgb()).map_err(value_error)?;
    }
    Ok(s)
}

/// Renders a built-in scene or a pbrt-v4 file; returns the linear RGB image `(H, W, 3)`.
/// `color`: `"spectral"` or `"rgb"` (default: spectral for a file, as the command line).
#[pyfunction]
#[pyo3(signature = (scene, spp=None, model=None, resolution=None, seed=1, max_depth=None, color=None))]
#[allow(clippy::too_many_arguments)]
fn render<'py>(
    py: Python<'py>,
    scene: &str,
    spp: Option<u32>,
    model: Option<&str>,
    resolution: Option<(u32, u32)>,
    seed: u64,
    max_depth: Option<u32>,
    color: Option<&str>,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let s = scene_for(scene, model, resolution, color)?;
    let spp = spp.unwrap_or(s.spp).clamp(1, 1_000_000);
    let settings = multibounce_render::RenderSettings {
        spp,
        time: None,
        seed,
        max_depth: max_depth.unwrap_or(s.max_depth).min(1000),
    };
    let (acc, _) = py.detach(|| multibounce_render::render(&s, &settings, &|_| {}, &AtomicBool::new(false)));
    let (w, h) = (acc.width as usize, acc.height as usize);
    let img: Vec<f32> = acc.image().into_iter().flat_map(|c| c.to_array()).collect();
    let arr = Array3::from_shape_vec((h, w, 3), img).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

/// Magic of a part's bytes.
const PART_MAGIC: &[u8; 8] = b"MBPART02";

/// A part of a render: its settings, the pass ranges it holds, and its exact sums.
struct Part {
    description: String,
    ranges: Vec<(u32, u32)>,
    acc: multibounce_render::Accumulation,
}

impl Part {
    fn to_bytes(&self) -> Vec<u8> {
        let acc = &self.acc;
        let mut b = Vec::with_capacity(64 + self.description.len() + 8 * self.ranges.len() + acc.sum.len() * 48);
        b.extend_from_slice(PART_MAGIC);
        for v in [acc.width, acc.height, self.ranges.len() as u32, self.description.len() as u32] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for (first, end) in &self.ranges {
            b.extend_from_slice(&first.to_le_bytes());
            b.extend_from_slice(&end.to_le_bytes());
        }
        b.extend_from_slice(self.description.as_bytes());
        for px in &acc.sum {
            for c in px {
                b.extend_from_slice(&c.0.to_le_bytes());
            }
        }
        b
    }

    fn from_bytes(b: &[u8]) -> Result<Self, String> {
        let bad = |why: &str| format!("not a part of a multibounce render: {why}");
        if b.len() < 24 || &b[..8] != PART_MAGIC {
            return Err(bad("no header"));
        }
        let u = |o: usize| b.get(o..o + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]])).ok_or_else(|| bad("truncated"));
        let (w, h, n_ranges, n_text) = (u(8)?, u(12)?, u(16)? as usize, u(20)? as usize);
        if n_ranges > 1 << 20 {
            return Err(bad("too many pass ranges"));
        }
        let ranges = (0..n_ranges).map(|k| Ok((u(24 + 8 * k)?, u(28 + 8 * k)?))).collect::<Result<Vec<_>, String>>()?;
        let o = 24 + 8 * n_ranges;
        let text = b.get(o..o + n_text).ok_or_else(|| bad("truncated"))?;
        let pixels = (w as usize).checked_mul(h as usize).filter(|&p| p <= 1 << 28).ok_or_else(|| bad("size"))?;
        let data = b.get(o + n_text..).filter(|d| d.len() == pixels * 48).ok_or_else(|| bad("the sums do not match the size"))?;
        let first = ranges.iter().map(|r| r.0).min().unwrap_or(0);
        let mut acc = multibounce_render::Accumulation::starting_at(w, h, first);
        acc.passes = ranges.iter().map(|(a, b)| b.saturating_sub(*a)).sum();
        for (px, c) in acc.sum.iter_mut().zip(data.chunks_exact(48)) {
            for (k, v) in px.iter_mut().enumerate() {
                let mut x = [0u8; 16];
                x.copy_from_slice(&c[16 * k..16 * k + 16]);
                *v = multibounce_render::ExactSum(i128::from_le_bytes(x));
            }
        }
        Ok(Self { description: String::from_utf8_lossy(text).into_owned(), ranges, acc })
    }
}

/// Renders the passes `first..end` of a render (the same scene, model, resolution, seed
/// and depth make the same passes anywhere) and returns their exact sums as bytes, for
/// `combine_parts` and `merge_parts`.
#[pyfunction]
#[pyo3(signature = (scene, first, end, model=None, resolution=None, seed=1, max_depth=None, color=None))]
#[allow(clippy::too_many_arguments)]
fn render_part<'py>(
    py: Python<'py>,
    scene: &str,
    first: u32,
    end: u32,
    model: Option<&str>,
    resolution: Option<(u32, u32)>,
    seed: u64,
    max_depth: Option<u32>,
    color: Option<&str>,
) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    if !(first < end && end <= 1_000_000) {
        return Err(value_error(format!("passes {first}..{end}: expected first < end <= 1000000")));
    }
    let s = scene_for(scene, model, resolution, color)?;
    let max_depth = max_depth.unwrap_or(s.max_depth).min(1000);
    let settings = multibounce_render::RenderSettings { spp: end - first, time: None, seed, max_depth };
    let mut acc = multibounce_render::Accumulation::starting_at(s.width, s.height, first);
    py.detach(|| multibounce_render::render_into(&s, &settings, &mut acc, &|_| {}, &AtomicBool::new(false)));
    let description =
        format!("scene={scene} model={model:?} resolution={}x{} seed={seed} max_depth={max_depth}{}", s.width, s.height,
            if s.spectral.is_some() { " color=spectral" } else { "" });
    let part = Part { description, ranges: vec![(first, end)], acc };
    Ok(pyo3::types::PyBytes::new(py, &part.to_bytes()))
}

/// Parts of one render combined: the same settings and disjoint passes, or an error
/// naming the part that differs.
fn combine(parts: &[Vec<u8>]) -> Result<Part, String> {
    let mut read = parts.iter().enumerate().map(|(i, b)| Part::from_bytes(b).map_err(|e| format!("part {i}: {e}")));
    let mut merged = read.next().ok_or("no parts to merge")??;
    for (i, part) in read.enumerate() {
        let part = part?;
        if part.description != merged.description || (part.acc.width, part.acc.height) != (merged.acc.width, merged.acc.height) {
            return Err(format!("part {} is of another render:\n  {}\n  {}", i + 1, merged.description, part.description));
        }
        for r in &part.ranges {
            if let Some(o) = merged.ranges.iter().find(|o| o.0 < r.1 && r.0 < o.1) {
                return Err(format!("part {} (passes {}..{}) overlaps passes {}..{}", i + 1, r.0, r.1, o.0, o.1));
            }
        }
        merged.ranges.extend(part.ranges);
        merged.acc.merge(&part.acc);
    }
    merged.ranges.sort_unstable();
    Ok(merged)
}

/// Combines parts of one render into one part (what a cluster reduces in a tree, so that
/// no one machine holds every part): exact, so the grouping does not change a bit.
#[pyfunction]
fn combine_parts<'py>(py: Python<'py>, parts: Vec<Vec<u8>>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let merged = py.detach(|| combine(&parts)).map_err(value_error)?;
    Ok(pyo3::types::PyBytes::new(py, &merged.to_bytes()))
}

/// Merges parts (`render_part`, `combine_parts`) of one render into its image `(H, W, 3)`
/// and the passes they hold: the same render settings and disjoint passes, or a
/// `ValueError` naming what differs. Exact sums: the order of the parts does not change a
/// bit, and parts covering passes `0..N` give the image of `render(..., spp=N)`.
#[pyfunction]
fn merge_parts<'py>(py: Python<'py>, parts: Vec<Vec<u8>>) -> PyResult<(Bound<'py, PyArray3<f32>>, u32)> {
    let merged = py.detach(|| combine(&parts)).map_err(value_error)?;
    let acc = &merged.acc;
    let (w, h) = (acc.width as usize, acc.height as usize);
    let img: Vec<f32> = acc.image().into_iter().flat_map(|c| c.to_array()).collect();
    let arr = Array3::from_shape_vec((h, w, 3), img).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((arr.into_pyarray(py), acc.passes))
}

/// The samples per pixel a scene renders by default.
#[pyfunction]
#[pyo3(signature = (scene, model=None, resolution=None))]
fn scene_spp(scene: &str, model: Option<&str>, resolution: Option<(u32, u32)>) -> PyResult<u32> {
    Ok(scene_for(scene, model, resolution, None)?.spp.clamp(1, 1_000_000))
}

/// The table set `tables` computes: its resolution (`quick` or the default, the walk
/// counts times `effort`) and its families.
fn table_set(quick: bool, effort: f64, families: &[String]) -> PyResult<(multibounce::tables::Resolution, Vec<multibounce::tables::Job>)> {
    use multibounce::tables::{Families, Resolution, jobs};
    if !(1e-3..=1e3).contains(&effort) {
        return Err(value_error(format!("effort {effort}: expected a factor in [0.001, 1000]")));
    }
    if let Some(f) = families.iter().find(|f| !["conductor", "dielectric", "lobe"].contains(&f.as_str())) {
        return Err(value_error(format!("unknown table family '{f}': expected conductor, dielectric or lobe")));
    }
    let mut res = if quick { Resolution::quick() } else { Resolution::default() };
    let scale = |w: u64| ((w as f64 * effort).round() as u64).max(16);
    res.walks = scale(res.walks);
    res.dielectric_walks = scale(res.dielectric_walks);
    res.lobe_walks = scale(res.lobe_walks);
    res.validate().map_err(value_error)?;
    let has = |f: &str| families.iter().any(|x| x == f);
    let set = Families { conductor: has("conductor"), dielectric: has("dielectric"), lobe: has("lobe") };
    let all = jobs(&res, set);
    Ok((res, all))
}

/// The number of jobs (table entries computed together) of a table set.
#[pyfunction]
fn table_job_count(quick: bool, effort: f64, families: Vec<String>) -> PyResult<usize> {
    Ok(table_set(quick, effort, &families)?.1.len())
}

/// Runs the jobs `first..end` of a table set (each job on its own stream: the same results
/// anywhere); returns them as bytes for `table_assemble`.
#[pyfunction]
fn table_jobs<'py>(
    py: Python<'py>,
    quick: bool,
    effort: f64,
    families: Vec<String>,
    first: usize,
    end: usize,
    seed: u64,
) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let (res, all) = table_set(quick, effort, &families)?;
    if !(first < end && end <= all.len()) {
        return Err(value_error(format!("jobs {first}..{end}: expected first < end <= {}", all.len())));
    }
    let results: Vec<multibounce::tables::JobResult> =
        py.detach(|| all[first..end].par_iter().map(|job| multibounce::tables::run_job(*job, &res, seed)).collect());
    let mut b = Vec::new();
    for v in [first as u64, end as u64] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for r in &results {
        for v in [r.values.len() as u64, r.lost, r.walks] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for x in r.values.iter().chain(&r.stderr) {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    Ok(pyo3::types::PyBytes::new(py, &b))
}

/// Reads the results of `table_jobs`.
fn read_jobs(b: &[u8]) -> Option<(usize, Vec<multibounce::tables::JobResult>)> {
    let u = |o: usize| b.get(o..o + 8).map(|s| u64::from_le_bytes(s.try_into().unwrap_or([0; 8])));
    let (first, end) = (u(0)? as usize, u(8)? as usize);
    let mut o = 16;
    let mut out = Vec::new();
    for _ in first..end {
        let (n, lost, walks) = (u(o)? as usize, u(o + 8)?, u(o + 16)?);
        o += 24;
        let f = |k: usize| b.get(k..k + 4).map(|s| f32::from_le_bytes(s.try_into().unwrap_or([0; 4])));
        let values = (0..n).map(|i| f(o + 4 * i)).collect::<Option<Vec<f32>>>()?;
        let stderr = (0..n).map(|i| f(o + 4 * (n + i))).collect::<Option<Vec<f32>>>()?;
        o += 8 * n;
        out.push(multibounce::tables::JobResult { values, stderr, lost, walks });
    }
    (o == b.len()).then_some((first, out))
}

/// Assembles the results of `table_jobs` covering every job of the set once into its
/// tables: `[(name, shape, values, stderr)]`, the same whatever the split.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn table_assemble<'py>(
    py: Python<'py>,
    quick: bool,
    effort: f64,
    families: Vec<String>,
    parts: Vec<Vec<u8>>,
) -> PyResult<Vec<(String, Vec<usize>, Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>)>> {
    let (res, all) = table_set(quick, effort, &families)?;
    let mut slots: Vec<Option<multibounce::tables::JobResult>> = vec![None; all.len()];
    for (i, part) in parts.iter().enumerate() {
        let (first, results) = read_jobs(part).ok_or_else(|| value_error(format!("part {i}: not table results")))?;
        for (k, r) in results.into_iter().enumerate() {
            let slot = slots.get_mut(first + k).ok_or_else(|| value_error(format!("part {i}: jobs past the set")))?;
            if slot.replace(r).is_some() {
                return Err(value_error(format!("part {i}: job {} is in two parts", first + k)));
            }
        }
    }
    let results = slots
        .into_iter()
        .enumerate()
        .map(|(k, r)| r.ok_or_else(|| value_error(format!("job {k} is in no part"))))
        .collect::<PyResult<Vec<_>>>()?;
    let tables = multibounce::tables::assemble(&res, &all, &results);
    Ok(tables
        .into_iter()
        .map(|t| {
            let shape = t.shape();
            (t.name, shape, Array1::from(t.values).into_pyarray(py), Array1::from(t.stderr).into_pyarray(py))
        })
        .collect())
}

/// Names of the models, the default first.
#[pyfunction]
fn models() -> Vec<&'static str> {
    ModelKind::ALL.iter().map(|m| m.name()).collect()
}

/// Names of the models that take a dielectric Fresnel (the registry's), the default first.
#[pyfunction]
fn dielectric_models() -> Vec<&'static str> {
    ModelKind::ALL.iter().filter(|m| m.info().dielectric()).map(|m| m.name()).collect()
}

#[pymodule]
fn _multibounce(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dielectric_models, m)?)?;
    m.add_function(wrap_pyfunction!(render_part, m)?)?;
    m.add_function(wrap_pyfunction!(merge_parts, m)?)?;
    m.add_function(wrap_pyfunction!(combine_parts, m)?)?;
    m.add_function(wrap_pyfunction!(scene_spp, m)?)?;
    m.add_function(wrap_pyfunction!(table_job_count, m)?)?;
    m.add_function(wrap_pyfunction!(table_jobs, m)?)?;
    m.add_function(wrap_pyfunction!(table_assemble, m)?)?;
    m.add_class::<Bsdf>()?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(models, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
