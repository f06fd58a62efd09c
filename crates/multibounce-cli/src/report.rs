//! `multibounce report`: regenerates `docs/RESULTS.md` with every number and picture of
//! the evidence: estimator efficiency over a panel, equal-time renders of the `paper` scene
//! against a converged reference, the MIS pdf comparison, and the cost of eval and sample of
//! every model relative to `single`. `--quick` is the CI smoke test: everything runs and
//! every number is finite, at sizes too small to mean anything.

use crate::efficiency::{self, EfficiencyArgs};
use crate::variants::{self, Variant};
use glam::Vec3;
use multibounce::models::{MisPdf, Options};
use multibounce::sampling::{stream, uniform};
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params};
use multibounce_render::PixelSampler;
use multibounce_render::builtin::{self, ModelChoice};
use multibounce_render::image_io::{self, Image};
use multibounce_render::{RenderSettings, luminance, render};
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Tiny sizes and budgets: checks that everything runs (CI), not the results.
    #[arg(long)]
    quick: bool,
    /// Folder for RESULTS.md and its images (`scripts/results.sh` passes `docs`, the
    /// repository's copy; the default never overwrites tracked files).
    #[arg(long, default_value = "multibounce-report")]
    out: PathBuf,
    /// Wall-clock budget of each equal-time render, seconds (default 8; quick 0.2).
    #[arg(long)]
    budget: Option<f64>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Clone, Copy)]
struct Sizes {
    resolution: (u32, u32),
    reference_spp: u32,
    budget: f64,
    repeats: usize,
    samples: u64,
    timed: u64,
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cpu}, {} threads, {} {}", rayon::current_num_threads(), std::env::consts::OS, std::env::consts::ARCH)
}

fn choice(v: &Variant) -> ModelChoice {
    ModelChoice { model: v.model, options: v.options, ..ModelChoice::default() }
}

/// Renders `scene` with `c` for `spp` passes or `budget` seconds, with `sampler`.
fn shoot(
    scene: &str,
    c: &ModelChoice,
    res: (u32, u32),
    spp: u32,
    budget: Option<f64>,
    seed: u64,
    sampler: Option<PixelSampler>,
) -> Result<(Image, u32, f64), String> {
    let mut s = builtin::scene(scene, c, None)?;
    (s.width, s.height) = res;
    if let Some(sampler) = sampler {
        s.sampler = sampler;
    }
    let settings = RenderSettings { spp, time: budget.map(Duration::from_secs_f64), seed, max_depth: s.max_depth };
    let (acc, stats) = render(&s, &settings, &|_| {}, &AtomicBool::new(false));
    Ok((Image { width: res.0, height: res.1, pixels: acc.image() }, acc.passes, stats.wall_seconds))
}

/// Pixels whose luminance is off the reference by more than `max(0.5, 2 x reference)`:
/// isolated outliers an equal-time image should not have.
fn fireflies(img: &Image, reference: &Image) -> usize {
    img.pixels
        .iter()
        .zip(&reference.pixels)
        .filter(|(p, q)| {
            let (a, b) = (luminance(**p), luminance(**q));
            (a - b).abs() > (2.0 * b).max(0.5)
        })
        .count()
}

/// Mean, smallest and largest of a few numbers.
fn spread(v: &[f64]) -> (f64, f64, f64) {
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    (mean, v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// One variant's equal-time result: mean MSE over the repeats, its range, spp reached,
/// and fireflies (summed over the repeats).
struct EqualTime {
    label: String,
    mse: (f64, f64, f64),
    spp: f64,
    fireflies: usize,
}

/// A labelled variant of an equal-time study: its model choice and its sample values
/// (`None`: the built-in scenes' default, [`builtin::PIXEL_SAMPLER`]).
type RenderVariant = (String, ModelChoice, Option<PixelSampler>);

/// The equal-time study of one scene: a converged reference, then each variant at the same
/// budget, `z.repeats` times with different seeds (interleaved: repeat 1 of every
/// variant, then repeat 2, ...).
#[allow(clippy::too_many_arguments)]
fn equal_time(
    scene: &str,
    reference: &ModelChoice,
    variants: &[RenderVariant],
    z: &Sizes,
    seed: u64,
    out: &Path,
    stem: &str,
    md: &mut String,
) -> Result<(Vec<EqualTime>, Reference), String> {
    // Two independent references: their mean is the reference, and a quarter of their MSE
    // to each other is its own variance, subtracted from every MSE below (the expected
    // squared error of an image against a noisy reference is the sum of both variances).
    let (r1, ref_spp, t1) = shoot(scene, reference, z.resolution, z.reference_spp, None, seed ^ 0x5eed, None)?;
    let (r2, _, t2) = shoot(scene, reference, z.resolution, z.reference_spp, None, seed ^ 0x5eed ^ 0xa11, None)?;
    let reference_noise = image_io::metrics(&r1, &r2)?.0 / 4.0;
    let refimg = Image {
        width: r1.width,
        height: r1.height,
        pixels: r1.pixels.iter().zip(&r2.pixels).map(|(a, b)| 0.5 * (*a + *b)).collect(),
    };
    let reference_out = Reference { image: refimg.clone(), noise: reference_noise };
    let _ = writeln!(
        md,
        "Reference: the mean of two independent `{}` renders of {ref_spp} spp ({:.0} s); {}x{} pixels; its own noise ({reference_noise:.2e}, a quarter of the two renders' MSE to each other) is subtracted from every MSE. Every other image gets {:.1} s of wall-clock time, {} times with different seeds (interleaved). MSE is the mean over the repeats, with the smallest and largest in brackets; fireflies are pixels off the reference by more than max(0.5, 2x its value), summed over the repeats. Sample values: Sobol' points (the built-in scenes' default) where the label does not say `independent`.\n",
        reference.model,
        t1 + t2,
        z.resolution.0,
        z.resolution.1,
        z.budget,
        z.repeats
    );
    let (w, h) = z.resolution;
    let mut crops = vec![image_io::crop(&refimg, w / 4, h / 4, w / 2, h / 2)];
    let mut mses = vec![Vec::new(); variants.len()];
    let mut spps = vec![0u32; variants.len()];
    let mut flies = vec![0usize; variants.len()];
    for r in 0..z.repeats {
        for (i, (label, c, sampler)) in variants.iter().enumerate() {
            let (img, spp, _) =
                shoot(scene, c, z.resolution, 1_000_000, Some(z.budget), seed + 101 * r as u64, *sampler)?;
            let mse = image_io::metrics(&img, &refimg)?.0 - reference_noise;
            if !mse.is_finite() {
                return Err(format!("{label}: MSE is not finite"));
            }
            mses[i].push(mse);
            spps[i] += spp;
            flies[i] += fireflies(&img, &refimg);
            if r == 0 {
                crops.push(image_io::crop(&img, w / 4, h / 4, w / 2, h / 2));
            }
        }
    }
    let results: Vec<EqualTime> = variants
        .iter()
        .enumerate()
        .map(|(i, (label, _, _))| EqualTime {
            label: label.clone(),
            mse: spread(&mses[i]),
            spp: spps[i] as f64 / z.repeats as f64,
            fireflies: flies[i],
        })
        .collect();
    let base = results.first().map_or(f64::NAN, |r| r.mse.0);
    let _ =
        writeln!(md, "| model | spp reached | MSE [range] | MSE / heitz2016's | fireflies |\n|---|---|---|---|---|");
    for r in &results {
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.3e} [{:.3e}, {:.3e}] | {:.2} | {} |",
            r.label,
            r.spp,
            r.mse.0,
            r.mse.1,
            r.mse.2,
            r.mse.0 / base,
            r.fireflies
        );
    }
    let strip = out.join(format!("{stem}_crops.png"));
    image_io::write(&image_io::side_by_side(&crops), &strip, 0.0, &[])?;
    let names: Vec<&str> = std::iter::once("reference").chain(variants.iter().map(|v| v.0.as_str())).collect();
    let _ = writeln!(
        md,
        "\n![crops]({})\n\nCrops of the first repeat, left to right: {}.\n",
        strip.file_name().map(|f| format!("results/{}", f.to_string_lossy())).unwrap_or_default(),
        names.join(", ")
    );
    Ok((results, reference_out))
}

/// A converged image and its own noise (the expected MSE of the image to the truth).
struct Reference {
    image: Image,
    noise: f64,
}

/// Independent against Sobol' sample values at equal spp (the MSE of each, over the
/// repeats, against `reference`), and at equal time when `budget` is given. Appends one
/// table row per spp count and returns the MSE ratios sobol / independent.
#[allow(clippy::too_many_arguments)]
fn samplers(
    scene: &str,
    c: &ModelChoice,
    reference: &Reference,
    spps: &[u32],
    budget: Option<f64>,
    z: &Sizes,
    seed: u64,
    md: &mut String,
) -> Result<Vec<f64>, String> {
    let mut ratios = Vec::new();
    let runs: Vec<(String, u32, Option<f64>)> = spps
        .iter()
        .map(|n| (format!("{n} spp"), *n, None))
        .chain(budget.map(|b| (format!("equal time, {b:.1} s"), 1_000_000, Some(b))))
        .collect();
    for (what, spp, time) in runs {
        let mut mse = [Vec::new(), Vec::new()];
        let mut reached = [0u32; 2];
        for r in 0..z.repeats {
            for (k, sampler) in [PixelSampler::Independent, PixelSampler::Sobol].into_iter().enumerate() {
                let (img, n, _) = shoot(scene, c, z.resolution, spp, time, seed + 31 * r as u64, Some(sampler))?;
                let e = image_io::metrics(&img, &reference.image)?.0 - reference.noise;
                if !e.is_finite() {
                    return Err(format!("{scene} {sampler}: MSE is not finite"));
                }
                mse[k].push(e);
                reached[k] += n;
            }
        }
        let (i, s) = (spread(&mse[0]), spread(&mse[1]));
        let reps = z.repeats as f64;
        let _ = writeln!(
            md,
            "| {scene} | {what} | {:.0} / {:.0} | {:.3e} [{:.3e}, {:.3e}] | {:.3e} [{:.3e}, {:.3e}] | {:.2} |",
            f64::from(reached[0]) / reps,
            f64::from(reached[1]) / reps,
            i.0,
            i.1,
            i.2,
            s.0,
            s.1,
            s.2,
            s.0 / i.0
        );
        ratios.push(s.0 / i.0);
    }
    Ok(ratios)
}

/// Reflection and transmission albedo per bounce order of the dielectric walk, and of
/// `single`, from `samples` importance-transport samples each: rows of (alpha, theta,
/// walk R by order, walk T by order, single R, single T).
#[allow(clippy::type_complexity)]
fn dielectric_albedos(
    alphas: &[f32],
    thetas: &[f32],
    eta: f32,
    samples: u64,
    seed: u64,
) -> Result<Vec<(f32, f32, [f64; 4], [f64; 4], f64, f64)>, String> {
    use multibounce::bsdf::TransportMode;
    use multibounce::models::{ModelKind, build};
    let mut rows = Vec::new();
    for &alpha in alphas {
        for &theta in thetas {
            let mf = Microfacet::isotropic(Distribution::Ggx, alpha).map_err(|e| e.to_string())?;
            let params = Params::new(mf, Fresnel::dielectric(eta).map_err(|e| e.to_string())?)
                .with_max_bounces(64)
                .map_err(|e| e.to_string())?;
            let walk = build(ModelKind::Heitz2016, params, Options::default()).map_err(|e| e.to_string())?;
            let single = build(ModelKind::Single, params, Options::default()).map_err(|e| e.to_string())?;
            let wi = multibounce::direction_deg(theta, 0.0);
            let mut rng = stream(seed, (alpha * 1000.0) as u64 * 100 + theta as u64);
            let (mut r, mut t) = ([0.0f64; 4], [0.0f64; 4]);
            let (mut sr, mut st) = (0.0f64, 0.0f64);
            for _ in 0..samples {
                let u = multibounce::SampleValues::draw(&mut rng);
                if let Some(s) = walk.sample_with(wi, u, TransportMode::Importance, &mut rng) {
                    let k = (s.bounces as usize).clamp(1, 4) - 1;
                    if s.wo.z > 0.0 { r[k] += f64::from(s.weight.x) } else { t[k] += f64::from(s.weight.x) }
                }
                let u = multibounce::SampleValues::draw(&mut rng);
                if let Some(s) = single.sample_with(wi, u, TransportMode::Importance, &mut rng) {
                    if s.wo.z > 0.0 { sr += f64::from(s.weight.x) } else { st += f64::from(s.weight.x) }
                }
            }
            let n = samples as f64;
            rows.push((alpha, theta, r.map(|x| x / n), t.map(|x| x / n), sr / n, st / n));
        }
    }
    Ok(rows)
}

/// The renderer's traversal on the benchmark mesh (`multibounce_render::traversal`, the
/// same scene and rays as `cargo bench -p multibounce-render --bench traversal`).
fn traversal_section(quick: bool) -> String {
    let (levels, side) = if quick { (4, 64) } else { (8, 1024) };
    let s = multibounce_render::traversal::Setup::new(levels, side);
    let mut md = format!(
        "\n## Ray traversal (a displaced sphere of {} triangles, one thread)\n\nThe benchmark mesh of `cargo bench -p multibounce-render --bench traversal`: primary rays from a {side} x {side} pinhole camera, secondary rays cosine-distributed from every primary hit; the BVH (an eight-wide tree of uncompressed nodes, widened from obvhs's binary PLOC tree, leaves of up to eight triangles) built in {:.2} s; best of three passes, each ray's nearest hit (primitive, distance, barycentrics: what Embree's `rtcIntersect1` returns but for the normal; the hit record read back from the mesh is not timed).\n\n| rays | count | hits | M rays/s |\n|---|---|---|---|\n",
        s.triangles.len(),
        s.build_seconds
    );
    for (label, simd, count, hits, _, mrays) in s.measure() {
        let label = if label == "primary" { "primary (coherent)" } else { "secondary (incoherent)" };
        let _ = writeln!(md, "| {label}, {} | {count} | {hits} | {mrays:.2} |", simd.name());
    }
    md.push_str("\nThe walk with AVX2 and FMA is chosen at run time where the CPU has them (the node test in one group of eight lanes with fused multiply-subtracts, a leaf's two groups of four triangles in one group of eight lanes; the leaf tests are the same float operations, so both walks find the same hits to the bit); the portable rows are the SSE walk every x86-64-v2 CPU runs, measured in the same passes.\n\nThe anchor (not run here: it needs Debian's `libembree-dev`): Embree 3.13.5 shooting the same exported rays one at a time with `rtcIntersect1` on one thread (`benches/speed/embree_traversal.c`, the same hit counts and mean distances). On the development machine of 2026-12-24 (an AMD Zen 5, AVX-512 and AVX2; eight rounds back to back with this benchmark, after the third pass of issue 36) it measured 7.12-7.49 M primary and 4.46-4.84 M secondary rays per second against 6.05-6.79 and 3.79-4.42 here with AVX2 and FMA (portable: 5.05-5.82 and 3.34-3.68): Embree is 1.08-1.19x (median 1.14x) faster per primary ray and 1.01-1.27x (median 1.12x) per secondary ray; in instructions per ray (callgrind, one pass) 1.13x and 1.12x. Goal (issue 36): within 1.15x; met by the medians, not by every round. Embree restricted to AVX2 (`max_isa=avx2`) ran as fast as with AVX-512. Before the second pass (same machine, the hit record timed too) it was 1.54-1.67x and 1.40-1.52x; on the machine of 2026-12-14 (stop 25, a first-generation Zen) 1.45x and 1.40x.\n");
    md
}

/// The Mitsuba 3 anchor of issue 16's speed goal, measured on the development machine
/// (Mitsuba is not run here).
const MITSUBA_ANCHOR: &str = "Mitsuba 3.9.1's `llvm_ad_rgb` variant (one Dr.Jit thread, `benches/speed/mitsuba_spheres.py`, the same scene) measured 2.53-2.61 M camera samples per CPU second on the development machine (2026-12-14, stop 25), against 2.62-2.63 M for `single` here back to back in the same session (1.02x in the means, every run here above every Mitsuba run; the stop-24 binary: 2.36-2.40 M, 0.91x; `cui2023` 1.73 M, at stop 24 1.59-1.62 M).";

/// Camera samples per second of one thread on the issue-16 scene (`benches/speed/
/// spheres.pbrt`, when the report runs from the repository root) and two built-in scenes,
/// `single` and `cui2023`, the cases interleaved over the rounds.
fn render_speed_section(quick: bool) -> Result<String, String> {
    #[derive(clap::Parser)]
    struct Wrap {
        #[command(flatten)]
        a: crate::render::RenderArgs,
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| e.to_string())?;
    let file = "benches/speed/spheres.pbrt";
    let mut cases: Vec<(String, String, multibounce_render::Scene)> = Vec::new();
    for kind in [multibounce::ModelKind::Single, multibounce::ModelKind::Cui2023] {
        if Path::new(file).is_file() {
            let w = <Wrap as clap::Parser>::try_parse_from(["render", "--scene", file]).map_err(|e| e.to_string())?;
            let mut scene = crate::render::load_scene(&w.a, Some(kind), true)?;
            if quick {
                (scene.width, scene.height, scene.spp) = (64, 48, 1);
            }
            let label =
                format!("`{file}` ({}x{}, {} spp, depth {})", scene.width, scene.height, scene.spp, scene.max_depth);
            cases.push((label, kind.to_string(), scene));
        }
        for name in ["spheres", "paper"] {
            let c = ModelChoice { model: kind, ..ModelChoice::default() };
            let mut scene = builtin::scene(name, &c, None)?;
            (scene.width, scene.height, scene.spp) = if quick { (32, 24, 1) } else { (200, 150, 16) };
            let label = format!("`{name}` (built in, {}x{}, {} spp)", scene.width, scene.height, scene.spp);
            cases.push((label, kind.to_string(), scene));
        }
    }
    let rounds = if quick { 1 } else { 3 };
    let mut rates = vec![Vec::new(); cases.len()];
    for _ in 0..rounds {
        for (k, (_, _, scene)) in cases.iter().enumerate() {
            let settings = RenderSettings { spp: scene.spp, time: None, seed: 1, max_depth: scene.max_depth };
            let (_, stats) = pool.install(|| render(scene, &settings, &|_| {}, &AtomicBool::new(false)));
            rates[k].push(stats.samples_per_second / stats.threads.max(1) as f64 / 1e6);
        }
    }
    let mut md = format!(
        "\n## Renderer speed (one thread)\n\nCamera samples per second of `multibounce render --threads 1`, rounds: {rounds}, the cases interleaved (range over the rounds).\n\n| scene | model | M samples/s |\n|---|---|---|\n"
    );
    for ((label, model, _), r) in cases.iter().zip(&rates) {
        let (lo, hi) = r.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let _ = writeln!(md, "| {label} | {model} | {lo:.2}-{hi:.2} |");
    }
    let _ = writeln!(md, "\nThe anchor (not run here): {MITSUBA_ANCHOR} Goal (issue 16): at least 1x.");
    Ok(md)
}

/// One row of the position-free dielectric panel: roughness, case, walk and
/// position-free measures (same direction pair, interleaved).
type DielectricRow = (f32, &'static str, efficiency::Measure, efficiency::Measure);

/// The position-free dielectric estimator (`cui2023` with a dielectric Fresnel) against
/// the walk (`heitz2016`): mean, variance and time of one eval, GGX, eta 1.5, in
/// reflection and transmission from both sides.
fn dielectric_efficiency(alphas: &[f32], n: u64, seed: u64) -> Result<Vec<DielectricRow>, String> {
    let below = |t: f32, p: f32| {
        let v = multibounce::direction_deg(t, p);
        Vec3::new(v.x, v.y, -v.z)
    };
    let d = multibounce::direction_deg;
    let cases: [(&'static str, Vec3, Vec3); 4] = [
        ("R, outside: 40 to 30", d(40.0, 0.0), d(30.0, 180.0)),
        ("T, entering: 40 to 30 below", d(40.0, 0.0), below(30.0, 180.0)),
        ("T, leaving: 40 below to 20", below(40.0, 0.0), d(20.0, 180.0)),
        ("R, inside: 40 to 50 below", below(40.0, 0.0), below(50.0, 90.0)),
    ];
    let mut rows = Vec::new();
    for (i, &alpha) in alphas.iter().enumerate() {
        let mf = Microfacet::isotropic(Distribution::Ggx, alpha).map_err(|e| e.to_string())?;
        let params = Params::new(mf, Fresnel::dielectric(1.5).map_err(|e| e.to_string())?);
        let build = |k| multibounce::models::build(k, params, Options::default()).map_err(|e| e.to_string());
        let models =
            vec![build(multibounce::models::ModelKind::Heitz2016)?, build(multibounce::models::ModelKind::Cui2023)?];
        for (j, (label, wi, wo)) in cases.iter().enumerate() {
            let s = seed + 7000 + 10 * i as u64 + j as u64;
            let m = efficiency::measure_interleaved(&models, *wi, *wo, n, &[s, s + 500]);
            rows.push((alpha, *label, m[0], m[1]));
        }
    }
    Ok(rows)
}

/// Seconds per eval and per sample of every model (gold, alpha 0.5, K = 10) over fixed
/// direction pairs, in one run, with GGX and with Beckmann: `[GGX eval, GGX sample,
/// Beckmann eval, Beckmann sample]`, each the fastest of [`COST_ROUNDS`] rounds. In a round
/// the models take turns, and each model's four timings are taken back to back, so that the
/// Beckmann / GGX ratio compares timings seconds apart (the machine's speed drifts by up to
/// 1.5x between minutes; the fastest round is the one least disturbed). Beckmann takes a
/// quarter of the calls.
fn costs(timed: u64, seed: u64) -> Result<Vec<(String, [f64; 4])>, String> {
    let mut rng = stream(seed, 3);
    let pairs: Vec<(Vec3, Vec3)> = (0..1024)
        .map(|_| {
            let mut d = || multibounce::direction_deg(85.0 * uniform(&mut rng), 360.0 * uniform(&mut rng));
            (d(), d())
        })
        .collect();
    let list: Vec<Variant> = variants::DETERMINISTIC[..1]
        .iter()
        .chain(&variants::STOCHASTIC)
        .chain(&variants::DETERMINISTIC[1..])
        .copied()
        .collect();
    let build = |distribution: Distribution| -> Result<Vec<Box<dyn Bsdf>>, String> {
        let mf = Microfacet::isotropic(distribution, 0.5).map_err(|e| e.to_string())?;
        let params = Params::new(mf, Fresnel::preset("Au").map_err(|e| e.to_string())?);
        list.iter().map(|v| v.build(params)).collect()
    };
    let (ggx, beckmann) = (build(Distribution::Ggx)?, build(Distribution::Beckmann)?);
    let mut best = vec![[f64::INFINITY; 4]; list.len()];
    for _ in 0..COST_ROUNDS {
        for ((g, b), best) in ggx.iter().zip(&beckmann).zip(&mut best) {
            for (slot, (m, calls)) in [(g, timed), (b, (timed / 4).max(1))].into_iter().enumerate() {
                // Each model's stream starts afresh every round: the same work per round.
                let mut rng = stream(seed, 4);
                let t = Instant::now();
                for i in 0..calls as usize {
                    let (a, b) = pairs[i % pairs.len()];
                    black_box(m.eval(black_box(a), black_box(b), &mut rng));
                }
                let eval = t.elapsed().as_secs_f64() / calls as f64;
                let t = Instant::now();
                for i in 0..calls as usize {
                    black_box(m.sample_stream(black_box(pairs[i % pairs.len()].0), &mut rng));
                }
                let sample = t.elapsed().as_secs_f64() / calls as f64;
                best[2 * slot] = best[2 * slot].min(eval);
                best[2 * slot + 1] = best[2 * slot + 1].min(sample);
            }
        }
    }
    Ok(list.iter().zip(best).map(|(v, b)| (v.label.to_string(), b)).collect())
}

/// Rounds of the cost table; each model's fastest is reported.
const COST_ROUNDS: usize = 5;

/// The render variants: the baseline first.
fn render_variants() -> Result<Vec<RenderVariant>, String> {
    let by_label = |l: &str| variants::by_label(l).map(|v| choice(&v)).ok_or_else(|| format!("no variant '{l}'"));
    let mut out: Vec<RenderVariant> =
        ["heitz2016", "cui2023 mis", "cui2023 pt", "cui2023 paper", "bitterli2022 mis", "bitterli2022 pt"]
            .iter()
            .map(|l| Ok((l.to_string(), by_label(l)?, None)))
            .collect::<Result<_, String>>()?;
    // The headline pair with independent sample values too, the sampler of the studies
    // before the built-in scenes took Sobol' points.
    for l in ["heitz2016", "cui2023 mis"] {
        out.push((format!("{l}, independent"), by_label(l)?, Some(PixelSampler::Independent)));
    }
    // The paper's MIS pdf against the default (the MIS pdf section reads these rows).
    let cui = variants::by_label("cui2023 mis").ok_or("no variant 'cui2023 mis'")?;
    let h = Variant { options: Options { mis_pdf: Some(MisPdf::HFunction), ..cui.options }, ..cui };
    out.push(("cui2023 mis, H-function pdf".to_string(), choice(&h), None));
    Ok(out)
}

pub fn run(a: ReportArgs) -> Result<(), String> {
    let started = Instant::now();
    let z = if a.quick {
        Sizes {
            resolution: (40, 30),
            reference_spp: 32,
            budget: a.budget.unwrap_or(0.2),
            repeats: 1,
            samples: 200,
            timed: 2_000,
        }
    } else {
        Sizes {
            resolution: (200, 150),
            reference_spp: 2048,
            budget: a.budget.unwrap_or(8.0),
            repeats: 3,
            samples: 100_000,
            timed: 400_000,
        }
    };
    if !(z.budget.is_finite() && z.budget > 0.0 && z.budget < 3600.0) {
        return Err(format!("--budget {}: expected seconds in (0, 3600)", z.budget));
    }
    let results = a.out.join("results");
    multibounce_cli::output::prepare_folder(&results)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Results\n\nGenerated by `multibounce report{}` (`scripts/results.sh`). Do not edit by hand: rerun it.\n\nMachine: {}.\n",
        if a.quick { " --quick" } else { "" },
        machine()
    );
    if a.quick {
        md.push_str("**Quick mode**: sizes and budgets are a smoke test; these numbers mean nothing.\n\n");
    }

    efficiency_section(&a, &z, &results, &mut md)?;
    let variants = render_variants()?;
    let (mut references, pdf_ratios) = equal_time_section(&a, &z, &results, &variants, &mut md)?;
    let cui = variants::by_label("cui2023 mis").ok_or("no cui2023 variant")?;
    references.push(("mis", mis_section(&a, &z, &results, &cui, &pdf_ratios, &mut md)?));
    dielectric_section(&a, &z, &results, &mut md)?;
    dielectric_estimator_section(&a, &z, &mut md)?;
    sampler_section(&a, &z, &cui, &references, &mut md)?;
    cost_section(&z, a.seed, &mut md)?;
    // 7. Traversal and renderer speed.
    eprintln!("report: traversal");
    md.push_str(&traversal_section(a.quick));
    eprintln!("report: renderer speed");
    md.push_str(&render_speed_section(a.quick)?);
    let _ = writeln!(md, "\nThis page took {:.0} s to generate.", started.elapsed().as_secs_f64());
    let path = a.out.join("RESULTS.md");
    crate::atomic_write(&path, md.as_bytes())?;
    eprintln!("wrote {} in {:.0} s", path.display(), started.elapsed().as_secs_f64());
    Ok(())
}

/// The efficiency panel (`multibounce efficiency`) and its tables.
fn efficiency_section(a: &ReportArgs, z: &Sizes, results: &Path, md: &mut String) -> Result<(), String> {
    eprintln!("report: efficiency panel");
    let eff_args = EfficiencyArgs { samples: z.samples, quick: a.quick, out: results.to_path_buf(), seed: a.seed };
    let rows = efficiency::run_panel(&eff_args)?;
    let n = if a.quick { z.samples.min(400) } else { z.samples };
    efficiency::write_outputs(&eff_args, &rows, n)?;
    let trusted = rows.iter().filter(|r| efficiency::trusted(r)).count();
    let _ = writeln!(
        md,
        "## Efficiency of one BRDF evaluation\n\n`multibounce efficiency`: {} configurations (alpha 0.1, 0.3, 0.6, 1.0; theta_i 0, 30, 60, 80; three wo each; GGX and Beckmann; anisotropic GGX 0.2 x 0.9; F = 1 and gold), {n} evaluations each, the variants of a configuration timed interleaved in chunks of 1000 and drawing the same random stream (common random numbers: estimators that walk the same paths differ by what they compute, not by their samples). Efficiency is `1 / (variance x time)` relative to `heitz2016` in the same run (geometric mean); bias is against `heitz2016` with 16x the evaluations (z = difference / combined standard error). Every variance has its relative standard error from the fourth moment (`variance_rse` in `results/efficiency.csv`); the efficiencies below use the {trusted} configurations where every variant's variance is known to {:.0} % and at least one variant is not deterministic to 1e-3. The rest are near-deterministic (low-roughness Beckmann above all): their variance is made of rare events that no affordable count measures (at one of them 20 000 evaluations put the random walk's variance at 6e-15, 2 million at 7e-4). `cui2023 mis` is the default (the unidirectional walk plus one reverse sample from wo for the last direction of every path, balance heuristic); `cui2023 pt` the paper's Algorithm 3 with the exit roulette; `cui2023 paper` the released depth roulette instead of the exit roulette; `bitterli2022` and `wang2022` with the same estimators.\n",
        rows.len(),
        100.0 * efficiency::MAX_VARIANCE_RSE
    );
    md.push_str(&efficiency::summary_table(&rows, n));
    md.push_str("\nBy group (geometric mean over the trusted configurations of the group):\n\n");
    md.push_str(&efficiency::group_table(&rows));
    md.push_str("\n`cui2023` against `bitterli2022` with the same estimator: the two walk the same paths with the same weights and differ only in the path term (the exact segment term against the f32 hyperexponential), so with common random numbers their variances agree to the arithmetic and the efficiency ratio is the inverse time ratio (geometric means over the trusted configurations of each group; the time ratio of a configuration is measured interleaved):\n\n");
    md.push_str(&efficiency::same_paths_table(&rows));
    md.push_str("\n![value](results/value_vs_alpha.png)\n![inverse efficiency vs alpha](results/inverse_efficiency_vs_alpha.png)\n![inverse efficiency vs theta](results/inverse_efficiency_vs_theta.png)\n\n");
    let summary = efficiency::summarise(&rows, n);
    let eff_of = |label: &str| summary.iter().find(|s| s.0 == label).map_or(f64::NAN, |s| s.1);
    let _ = writeln!(
        md,
        "Goal: `cui2023` (default settings: `cui2023 mis`) at least 2.5x `heitz2016` over the panel, at least 1x in every group and at least `bitterli2022` in every group. Measured: {:.2}x `heitz2016`, {:.2}x `bitterli2022 mis` (the same estimator with Bitterli and d'Eon's exit probability) over the panel.\n",
        eff_of("cui2023 mis"),
        eff_of("cui2023 mis") / eff_of("bitterli2022 mis")
    );

    Ok(())
}

/// A scene and its equal-time MSE ratio of the H-function MIS pdf to the default.
type ScenePdfRatio = (&'static str, f64);

/// A scene and its reference render.
type SceneReference = (&'static str, Reference);

/// Equal-time renders of `paper` and `spheres` against their references; returns the
/// references (for the pixel-sampler section) and the MIS pdf ratios.
fn equal_time_section(
    a: &ReportArgs,
    z: &Sizes,
    results: &Path,
    variants: &[RenderVariant],
    md: &mut String,
) -> Result<(Vec<SceneReference>, Vec<ScenePdfRatio>), String> {
    let heitz = variants.first().map(|v| v.1.clone()).ok_or("no render variants")?;
    let mut ratios = Vec::new();
    let mut references = Vec::new();
    let mut pdf_ratios = Vec::new();
    for (scene, title) in [
        ("paper", "silver, GGX alpha 1 (`paper` scene, the setting of the paper's equal-time figure)"),
        ("spheres", "gold spheres alpha 0.2 to 1.5 (`spheres`, the default scene)"),
    ] {
        eprintln!("report: equal-time renders of {scene}");
        let _ = writeln!(md, "## Equal-time renders: {title}\n");
        let (r, reference) = equal_time(scene, &heitz, variants, z, a.seed, results, scene, md)?;
        references.push((scene, reference));
        let mse_of = |l: &str| r.iter().find(|p| p.label == l).map_or(f64::NAN, |p| p.mse.0);
        let _ = writeln!(
            md,
            "MSE ratios: cui2023 (mis, the default) / heitz2016 = {:.3}, cui2023 / bitterli2022 mis = {:.3}, cui2023 / bitterli2022 pt = {:.3}, cui2023 pt / heitz2016 = {:.3}, cui2023 with the paper's sampler / heitz2016 = {:.3}; with independent sample values cui2023 / heitz2016 = {:.3}.\n",
            mse_of("cui2023 mis") / mse_of("heitz2016"),
            mse_of("cui2023 mis") / mse_of("bitterli2022 mis"),
            mse_of("cui2023 mis") / mse_of("bitterli2022 pt"),
            mse_of("cui2023 pt") / mse_of("heitz2016"),
            mse_of("cui2023 paper") / mse_of("heitz2016"),
            mse_of("cui2023 mis, independent") / mse_of("heitz2016, independent"),
        );
        ratios.push((scene, mse_of("cui2023 mis") / mse_of("heitz2016")));
        pdf_ratios.push((scene, mse_of("cui2023 mis, H-function pdf") / mse_of("cui2023 mis")));
    }
    md.push_str("Goal: `cui2023` at most 0.7x the equal-time MSE of `heitz2016` and of `bitterli2022`. The published figure (silver, GGX alpha 1) gives 1.53e-4 (Cui) against 1.91e-4 (Heitz, 0.80x) and 1.62e-4 (Bitterli, 0.94x). Every walk-sampled model here reports the same MIS pdf (single + Lambert, the default; `cui2023 mis, H-function pdf` is the paper's).\n\n");

    Ok((references, pdf_ratios))
}

/// The MIS pdfs on the `mis` scene, and the ratios the equal-time sections measured on
/// `paper` and `spheres` (`others`); returns the `mis` scene's reference.
fn mis_section(
    a: &ReportArgs,
    z: &Sizes,
    results: &Path,
    cui: &Variant,
    others: &[(&str, f64)],
    md: &mut String,
) -> Result<Reference, String> {
    eprintln!("report: MIS pdf comparison");
    md.push_str("## MIS pdf: single + Lambert (the default) against the paper's H-function lobe (`mis` scene: aluminium, GGX alpha 0.15, sky and a small light)\n\n");
    let h = Variant { options: Options { mis_pdf: Some(MisPdf::HFunction), ..cui.options }, ..*cui };
    let mis_variants = vec![
        ("cui2023, single + Lambert pdf".to_string(), choice(cui), None),
        ("cui2023, H-function pdf".to_string(), choice(&h), None),
    ];
    let (mis, mis_reference) = equal_time("mis", &choice(cui), &mis_variants, z, a.seed + 7, results, "mis", md)?;
    let mut all = vec![("mis", mis[1].mse.0 / mis[0].mse.0)];
    all.extend_from_slice(others);
    let listed: Vec<String> = all.iter().map(|(s, r)| format!("{s} {r:.3}")).collect();
    let _ = writeln!(
        md,
        "MSE ratio H-function / Lambert at equal time: {} (above 1: the default wins; `paper` and `spheres` from their equal-time sections). Any deterministic pdf keeps the estimate unbiased (the walk samples, the pdf only weighs the strategies); the Lambert lobe integrates to 1 at every roughness, the H-function lobe to about 0.006, 0.09 and 0.9 at alpha 0.15, 0.5 and 1 (at mu_i = 0.5), and it weights grazing directions where Lambert weights the normal; which of these wins the scenes is measured here, not derived.\n",
        listed.join(", ")
    );

    Ok(mis_reference)
}

/// The rough dielectrics: albedo by order, and equal time on `glass`.
fn dielectric_section(a: &ReportArgs, z: &Sizes, results: &Path, md: &mut String) -> Result<(), String> {
    eprintln!("report: rough dielectrics");
    let alphas: &[f32] = if a.quick { &[0.3, 1.0] } else { &[0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.3] };
    let dsamples = if a.quick { 2_000 } else { 200_000 };
    let rows = dielectric_albedos(alphas, &[0.0, 60.0], 1.5, dsamples, a.seed)?;
    let _ = writeln!(
        md,
        "## Rough dielectrics (GGX, eta 1.5, light from outside)\n\nAlbedo by bounce order of the walk (`heitz2016` with `--fresnel dielectric:1.5`), reflection R and transmission T, from {dsamples} importance-transport samples per row (the walk's weights are 1: R + T is 1 but for walks longer than 64 collisions); `single` is Walter et al. 2007 with the walk's masking, so its R + T falls short by what the walk's higher orders carry.\n\n| alpha | theta_i | R1 | R2 | R3 | R>3 | T1 | T2 | T3 | T>3 | walk R + T | single R + T | single loses |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (alpha, theta, r, t, sr, st) in &rows {
        let total = r.iter().sum::<f64>() + t.iter().sum::<f64>();
        let _ = writeln!(
            md,
            "| {alpha} | {theta} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {total:.4} | {:.4} | {:.1} % |",
            r[0],
            r[1],
            r[2],
            r[3],
            t[0],
            t[1],
            t[2],
            t[3],
            sr + st,
            100.0 * (1.0 - (sr + st) / total.max(1e-12))
        );
    }
    let series: Vec<crate::plot::Series> = (0..4)
        .map(|k| crate::plot::Series {
            name: ["T, 1 bounce", "T, 2 bounces", "T, 3 bounces", "T, more"][k].into(),
            points: rows.iter().filter(|r| r.1 == 60.0).map(|r| (r.0, r.3[k] as f32)).collect(),
        })
        .chain(std::iter::once(crate::plot::Series {
            name: "single T".into(),
            points: rows.iter().filter(|r| r.1 == 60.0).map(|r| (r.0, r.5 as f32)).collect(),
        }))
        .collect();
    crate::plot::line_chart(
        &results.join("dielectric_transmission.png"),
        "transmission albedo by bounce order, GGX, eta 1.5, theta_i 60",
        "alpha",
        "albedo",
        &series,
        false,
    )?;
    md.push_str("\n![transmission per order](results/dielectric_transmission.png)\n\n");
    let glass_z = Sizes { reference_spp: (z.reference_spp / 2).max(16), ..*z };
    let walk_choice = ModelChoice { model: multibounce::models::ModelKind::Heitz2016, ..ModelChoice::default() };
    let single_choice = ModelChoice { model: multibounce::models::ModelKind::Single, ..ModelChoice::default() };
    md.push_str("Equal time on the `glass` scene (a rough glass sphere, alpha 0.3, and torus, alpha 0.6), against a converged walk: `single` is cheaper per sample but biased (energy lost), so its MSE does not fall with time.\n\n");
    let glass = equal_time(
        "glass",
        &walk_choice,
        &[("heitz2016".to_string(), walk_choice.clone(), None), ("single".to_string(), single_choice, None)],
        &glass_z,
        a.seed + 17,
        results,
        "glass",
        md,
    )?;
    let _ = writeln!(md, "MSE ratio single / heitz2016: {:.2}.\n", glass.0[1].mse.0 / glass.0[0].mse.0);

    Ok(())
}

/// The position-free dielectric estimator against the walk.
fn dielectric_estimator_section(a: &ReportArgs, z: &Sizes, md: &mut String) -> Result<(), String> {
    eprintln!("report: position-free dielectric estimator");
    let alphas: &[f32] = if a.quick { &[0.1, 1.0] } else { &[0.05, 0.1, 0.2, 0.3, 0.6, 1.0] };
    let n = if a.quick { 2_000 } else { z.samples };
    let rows = dielectric_efficiency(alphas, n, a.seed)?;
    let _ = writeln!(
        md,
        "### A position-free estimator for dielectrics\n\n`cui2023` with a dielectric Fresnel: the walk's directions (visible-normal reflection or refraction, independent of depth), order 1 in closed form, the heights of later collisions integrated on a 64-cell grid in `C1(h)` instead of sampled (docs/MODEL.md section 6b). Order 1 is exact at every angle, the later orders within 1.4 % of the multiple scattering (tested). {n} evaluations per row and model, interleaved in chunks of 1000; z is the difference of the means over their combined standard error; efficiency is `1 / (variance x time)` relative to the walk. Rows where either variance is not known to 25 % (its relative standard error from the fourth moment) are rare-event dominated (at alpha 0.05 one path in a million carries most of the variance of both estimators: three seeds of a million evals put either variance anywhere in a 5x range) and are left out of the means.\n\n| alpha | case | walk f | position-free f | z | variance / walk's | time / walk's | efficiency vs walk |\n|---|---|---|---|---|---|---|---|"
    );
    let mut by_alpha: Vec<(f32, Vec<f64>)> = Vec::new();
    for (alpha, label, w, p) in &rows {
        let se = (w.variance / n as f64 + p.variance / n as f64).sqrt();
        let z = if se > 0.0 { (p.mean - w.mean) / se } else { 0.0 };
        let (vr, tr) = (p.variance / w.variance.max(1e-300), p.seconds / w.seconds.max(1e-300));
        let eff = 1.0 / (vr * tr);
        let trusted = w.variance_rse <= efficiency::MAX_VARIANCE_RSE && p.variance_rse <= efficiency::MAX_VARIANCE_RSE;
        let _ = writeln!(
            md,
            "| {alpha} | {label} | {:.5} | {:.5} | {z:+.1} | {vr:.3} | {tr:.2} | {eff:.2}x{} |",
            w.mean,
            p.mean,
            if trusted { "" } else { " (rare events: variance to +- 25 % unknown)" }
        );
        if trusted && w.variance > 0.0 && p.variance > 0.0 {
            match by_alpha.iter_mut().find(|e| e.0 == *alpha) {
                Some(e) => e.1.push(eff.ln()),
                None => by_alpha.push((*alpha, vec![eff.ln()])),
            }
        }
    }
    let summary: Vec<String> = by_alpha
        .iter()
        .map(|(alpha, l)| format!("alpha {alpha}: {:.2}x", (l.iter().sum::<f64>() / l.len() as f64).exp()))
        .collect();
    let _ = writeln!(
        md,
        "\nGeometric mean efficiency against the walk by roughness (rows with known variances): {}. Rough dielectrics in scenes keep the walk by default; a scene file can name `\"string multibounce\" \"cui2023\"` on a `dielectric`.\n\nWhat limits it (the ignored tests `rao_blackwell_bound`, `roulette_efficiency` and `grid_error` in `crates/multibounce/src/models/dielectric.rs`, same cases, GGX, eta 1.5):\n\n- *What integrating the heights can remove at most.* Along the walk's own directions with no roulette the estimate is `E[walk | directions]`; its variance is 0.01-0.25 of the walk's at alpha 0.1-1 in reflection outside and transmission leaving, but 0.24-1.08 entering and 0.55-1.5 reflecting inside (there the directions' variance dominates, which no height integration touches; the values above 1 are the rare events of low roughness). The roulette on the grid's mass first undid most of the gain (continuing with probability equal to the mass: 0.25-1.1 of the walk's variance); it now starts below a mass of 0.1.\n- *What it costs.* It follows the walk's directions past the point where the walk would have escaped (2.0-3.2 directions per eval against the walk's 1.0-2.2 collisions) and each step is O(N) work over the cells (64 exponentials, four at a time with `wide`, and two sequential recurrences over the cells: 75 % of its time in a profile, the direction sampling 13 %): 5-8x the walk's time per eval.\n- *Cheaper grids lose exactness first.* 32 cells: efficiency 1.47x, 0.63x, 0.72x at alpha 0.1, 0.3, 1 (the same cases, one interleaved run), but the multiple scattering off by up to 5 % at 89.5 degrees; 16 cells: 1.72x, 0.89x, 1.04x, and about 4x that error (the `1 / N^2` law). No grid size wins in every group at the accuracy the tests hold it to; winning at alpha >= 0.2 needs the heights integrated without a grid (route (b) of docs/MODEL.md section 6b, a series in powers of `C1` with closed-form segments, not tried).\n",
        summary.join(", ")
    );

    Ok(())
}

/// Independent against Sobol' pixel samples on every reference scene.
fn sampler_section(
    a: &ReportArgs,
    z: &Sizes,
    cui: &Variant,
    references: &[(&'static str, Reference)],
    md: &mut String,
) -> Result<(), String> {
    eprintln!("report: pixel samplers");
    let spps: &[u32] = if a.quick { &[2, 4] } else { &[4, 16, 64] };
    let _ = writeln!(
        md,
        "## Pixel samplers: independent against Sobol' (`--pixel-sampler sobol`)

`cui2023` (default settings) on each built-in scene at {}x{}, against the references above (their noise subtracted), {} seeds each, the two samplers interleaved; the `spheres` scene also at equal time ({:.1} s). MSE is the mean over the seeds, smallest and largest in brackets.

| scene | spp | spp reached (independent / sobol) | independent MSE | sobol MSE | sobol / independent |
|---|---|---|---|---|---|",
        z.resolution.0,
        z.resolution.1,
        z.repeats,
        z.budget
    );
    let mut sobol_ratios = Vec::new();
    for (scene, reference) in references {
        let budget = (*scene == "spheres").then_some(z.budget);
        let r = samplers(scene, &choice(cui), reference, spps, budget, z, a.seed + 13, md)?;
        sobol_ratios.push((scene.to_string(), r));
    }
    let equal_time_ratio = sobol_ratios.iter().find(|s| s.0 == "spheres").and_then(|s| s.1.last().copied());
    let _ = writeln!(
        md,
        "
The default scene's equal-time MSE with `sobol`: {:.2}x `independent`'s. Sobol' points help most where the first bounces carry the noise (the pixel and the first light and BSDF choices take them; the stochastic walks inside a BSDF keep their own independent stream).
",
        equal_time_ratio.unwrap_or(f64::NAN)
    );

    Ok(())
}

/// The cost table of eval and sample.
fn cost_section(z: &Sizes, seed: u64, md: &mut String) -> Result<(), String> {
    eprintln!("report: costs");
    let table = costs(z.timed, seed)?;
    let single = table.first().map_or(1.0, |s| s.1[0]);
    let _ = write!(
        md,
        "## Cost of eval and sample (gold, alpha 0.5, max bounces 10, directions up to 85 degrees)\n\nMeasured in one run, relative to `single`'s GGX eval: the fastest of {COST_ROUNDS} rounds, the models interleaved in each and each model's GGX and Beckmann timings back to back (this machine's speed drifts by up to 1.5x from minute to minute). `cargo bench -p multibounce` measures the same with criterion (near-normal directions there).\n\n| model | GGX eval | GGX sample | Beckmann eval | Beckmann sample | Beckmann eval / GGX eval |\n|---|---|---|---|---|---|\n"
    );
    for (label, [e, s, be, bs]) in &table {
        if ![e, s, be, bs].iter().all(|x| x.is_finite()) {
            return Err(format!("{label}: cost is not finite"));
        }
        let _ = writeln!(
            md,
            "| {label} | {:.1}x ({:.0} ns) | {:.1}x ({:.0} ns) | {:.1}x ({:.0} ns) | {:.1}x ({:.0} ns) | {:.2} |",
            e / single,
            e * 1e9,
            s / single,
            s * 1e9,
            be / single,
            be * 1e9,
            bs / single,
            bs * 1e9,
            be / e
        );
    }
    md.push_str("\nGoal: `single` eval at most 40 ns, `cui2023` eval at most 2.5x `single`'s, a Beckmann eval within 1.5x of the same GGX eval.\n");

    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regenerates only the position-free dielectric section of `docs/RESULTS.md` (the
    /// full report takes hours on 2 cores), into `target/dielectric_estimator.md`:
    /// `cargo test --release -p multibounce-cli dielectric_estimator_panel -- --ignored`.
    #[test]
    #[ignore]
    fn dielectric_estimator_panel() {
        let a = ReportArgs { quick: false, out: PathBuf::from("unused"), budget: None, seed: 1 };
        let z = Sizes { resolution: (0, 0), reference_spp: 0, budget: 0.0, repeats: 0, samples: 100_000, timed: 0 };
        let mut md = String::new();
        dielectric_estimator_section(&a, &z, &mut md).unwrap();
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/dielectric_estimator.md");
        std::fs::write(&path, &md).unwrap();
        println!("{md}");
    }
}
