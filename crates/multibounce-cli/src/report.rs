//! `multibounce report`: regenerates `docs/RESULTS.md` with every number and picture of
//! the evidence: estimator efficiency over a panel, equal-time renders of the `paper` scene
//! against a converged reference, the MIS pdf comparison, and the cost of eval and sample of
//! every model relative to `single`. `--quick` is the CI smoke test: everything runs and
//! every number is finite, at sizes too small to mean anything.

use crate::efficiency::{self, EfficiencyArgs};
use glam::Vec3;
use multibounce::models::{self, Estimator, MisPdf, Options};
use multibounce::sampling::{stream, uniform};
use multibounce::{Brdf, Distribution, Fresnel, Microfacet, Params};
use multibounce_render::builtin::{self, ModelChoice};
use multibounce_render::image_io::{self, Image};
use multibounce_render::{RenderSettings, render};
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
    /// Folder for RESULTS.md and its images.
    #[arg(long, default_value = "docs")]
    out: PathBuf,
    /// Wall-clock budget of each equal-time render, seconds (default 15; quick 0.3).
    #[arg(long)]
    budget: Option<f64>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

struct Sizes {
    resolution: (u32, u32),
    reference_spp: u32,
    budget: f64,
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

fn choice(model: &str, estimator: Estimator, mis_pdf: MisPdf) -> ModelChoice {
    ModelChoice {
        model: model.into(),
        options: Options { estimator, mis_pdf, ..Options::default() },
        max_bounces: 10,
        distribution: Distribution::Ggx,
    }
}

/// Renders `scene` with `c` for `spp` passes or `budget` seconds.
fn shoot(
    scene: &str,
    c: &ModelChoice,
    res: (u32, u32),
    spp: u32,
    budget: Option<f64>,
    seed: u64,
) -> Result<(Image, u32, f64), String> {
    let mut s = builtin::scene(scene, c, None)?;
    (s.width, s.height) = res;
    let settings = RenderSettings { spp, time: budget.map(Duration::from_secs_f64), seed, max_depth: s.max_depth };
    let (acc, stats) = render(&s, &settings, &|_| {}, &AtomicBool::new(false));
    Ok((Image { width: res.0, height: res.1, pixels: acc.image() }, acc.passes, stats.wall_seconds))
}

/// The equal-time study of one scene: reference, then each variant at the same budget.
#[allow(clippy::too_many_arguments)]
fn equal_time(
    scene: &str,
    reference: &ModelChoice,
    variants: &[(String, ModelChoice)],
    z: &Sizes,
    seed: u64,
    out: &Path,
    stem: &str,
    md: &mut String,
) -> Result<Vec<(String, f64)>, String> {
    let (refimg, ref_spp, ref_time) = shoot(scene, reference, z.resolution, z.reference_spp, None, seed ^ 0x5eed)?;
    let _ = writeln!(
        md,
        "Reference: `{}` at {ref_spp} spp ({ref_time:.0} s); {}x{} pixels; every other image gets {:.1} s of wall-clock time.\n",
        reference.model, z.resolution.0, z.resolution.1, z.budget
    );
    let _ = writeln!(md, "| model | spp reached | MSE | relative MSE | MSE x time |\n|---|---|---|---|---|");
    let (w, h) = z.resolution;
    let mut crops = vec![image_io::crop(&refimg, w / 4, h / 4, w / 2, h / 2)];
    let mut results = Vec::new();
    for (label, c) in variants {
        let (img, spp, secs) = shoot(scene, c, z.resolution, 1_000_000, Some(z.budget), seed)?;
        let (mse, _, rel) = image_io::metrics(&img, &refimg)?;
        if !mse.is_finite() {
            return Err(format!("{label}: MSE is not finite"));
        }
        let _ = writeln!(md, "| {label} | {spp} | {mse:.3e} | {rel:.3e} | {:.3e} |", mse * secs);
        crops.push(image_io::crop(&img, w / 4, h / 4, w / 2, h / 2));
        results.push((label.clone(), mse));
    }
    let strip = out.join(format!("{stem}_crops.png"));
    image_io::write(&image_io::side_by_side(&crops), &strip, 0.0, &[])?;
    let names: Vec<&str> = std::iter::once("reference").chain(variants.iter().map(|v| v.0.as_str())).collect();
    let _ = writeln!(
        md,
        "\n![crops]({})\n\nCrops, left to right: {}.\n",
        strip.file_name().map(|f| format!("results/{}", f.to_string_lossy())).unwrap_or_default(),
        names.join(", ")
    );
    Ok(results)
}

/// Seconds per eval and per sample of every model (gold, GGX alpha 0.5, K = 10) over fixed
/// direction pairs, in one run.
fn costs(timed: u64, seed: u64) -> Result<Vec<(String, f64, f64)>, String> {
    let mf = Microfacet::isotropic(Distribution::Ggx, 0.5).map_err(|e| e.to_string())?;
    let params = Params::new(mf, Fresnel::preset("Au").map_err(|e| e.to_string())?);
    let mut rng = stream(seed, 3);
    let pairs: Vec<(Vec3, Vec3)> = (0..1024)
        .map(|_| {
            let mut d = || multibounce::direction_deg(85.0 * uniform(&mut rng), 360.0 * uniform(&mut rng));
            (d(), d())
        })
        .collect();
    let mut out = Vec::new();
    for (name, est, label) in [("single", Estimator::Pt, "single")]
        .into_iter()
        .chain(efficiency::VARIANTS.iter().copied())
        .chain([("kulla-conty", Estimator::Pt, "kulla-conty"), ("turquin", Estimator::Pt, "turquin")])
    {
        let m: Box<dyn Brdf> = models::build_with(name, params, Options { estimator: est, ..Options::default() })
            .map_err(|e| e.to_string())?;
        let mut rng = stream(seed, 4);
        let t = Instant::now();
        for i in 0..timed as usize {
            let (a, b) = pairs[i % pairs.len()];
            black_box(m.eval(black_box(a), black_box(b), &mut rng));
        }
        let eval = t.elapsed().as_secs_f64() / timed as f64;
        let t = Instant::now();
        for i in 0..timed as usize {
            black_box(m.sample(black_box(pairs[i % pairs.len()].0), &mut rng));
        }
        let sample = t.elapsed().as_secs_f64() / timed as f64;
        out.push((label.to_string(), eval, sample));
    }
    Ok(out)
}

pub fn run(a: ReportArgs) -> Result<(), String> {
    let started = Instant::now();
    let z = if a.quick {
        Sizes { resolution: (40, 30), reference_spp: 32, budget: a.budget.unwrap_or(0.3), samples: 200, timed: 2_000 }
    } else {
        Sizes {
            resolution: (200, 150),
            reference_spp: 2048,
            budget: a.budget.unwrap_or(15.0),
            samples: 4000,
            timed: 400_000,
        }
    };
    if !(z.budget.is_finite() && z.budget > 0.0 && z.budget < 3600.0) {
        return Err(format!("--budget {}: expected seconds in (0, 3600)", z.budget));
    }
    let results = a.out.join("results");
    std::fs::create_dir_all(&results).map_err(|e| format!("cannot create {}: {e}", results.display()))?;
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

    // 1. Efficiency.
    eprintln!("report: efficiency panel");
    let eff_args = EfficiencyArgs { samples: z.samples, quick: a.quick, out: results.clone(), seed: a.seed };
    let rows = efficiency::run_panel(&eff_args)?;
    let n = if a.quick { z.samples.min(400) } else { z.samples };
    efficiency::write_outputs(&eff_args, &rows, n)?;
    let _ = writeln!(
        md,
        "## Efficiency of one BRDF evaluation\n\n`multibounce efficiency`: {} configurations (alpha 0.1, 0.3, 0.6, 1.0; theta_i 0, 30, 60, 80; three wo each; GGX and Beckmann; anisotropic GGX 0.2 x 0.9; F = 1 and gold), {n} evaluations each. Efficiency is `1 / (variance x time)` relative to `heitz2016` in the same run (geometric mean over the panel); bias is against `heitz2016` with 16x the evaluations (z = difference / combined standard error). Data: `results/efficiency.csv`.\n",
        rows.len()
    );
    md.push_str(&efficiency::summary_table(&rows, n));
    md.push_str("\n![value](results/value_vs_alpha.png)\n![inverse efficiency vs alpha](results/inverse_efficiency_vs_alpha.png)\n![inverse efficiency vs theta](results/inverse_efficiency_vs_theta.png)\n\n");
    let summary = efficiency::summarise(&rows, n);
    let eff_of = |label: &str| summary.iter().find(|s| s.0 == label).map_or(f64::NAN, |s| s.1);
    let best_cui = eff_of("cui2023 pt").max(eff_of("cui2023 bdpt"));
    let _ = writeln!(
        md,
        "Goal: `cui2023` (best estimator) at least 2x `heitz2016` and 1.5x `bitterli2022`. Measured: {best_cui:.2}x `heitz2016` and {:.2}x `bitterli2022`.\n",
        best_cui / eff_of("bitterli2022")
    );

    // 2. Equal-time renders of the paper scene.
    eprintln!("report: equal-time renders");
    md.push_str("## Equal-time renders: silver, GGX alpha 1 (`paper` scene)\n\n");
    let variants: Vec<(String, ModelChoice)> = [
        ("heitz2016", "heitz2016", Estimator::Pt),
        ("cui2023 pt", "cui2023", Estimator::Pt),
        ("cui2023 bdpt", "cui2023", Estimator::Bdpt),
        ("bitterli2022", "bitterli2022", Estimator::Pt),
        ("wang2022 pt", "wang2022", Estimator::Pt),
    ]
    .iter()
    .map(|(l, m, e)| (l.to_string(), choice(m, *e, MisPdf::HFunction)))
    .collect();
    let paper = equal_time(
        "paper",
        &choice("heitz2016", Estimator::Pt, MisPdf::HFunction),
        &variants,
        &z,
        a.seed,
        &results,
        "paper",
        &mut md,
    )?;
    let mse_of = |l: &str| paper.iter().find(|p| p.0 == l).map_or(f64::NAN, |p| p.1);
    let best = mse_of("cui2023 pt").min(mse_of("cui2023 bdpt"));
    let _ = writeln!(
        md,
        "Goal: `cui2023` below `heitz2016` and `bitterli2022`. Measured MSE ratios: cui2023 / heitz2016 = {:.3}, cui2023 / bitterli2022 = {:.3}. The published equal-time figure (silver, GGX alpha 1) gives 1.53e-4 (Cui) against 1.91e-4 (Heitz) and 1.62e-4 (Bitterli).\n",
        best / mse_of("heitz2016"),
        best / mse_of("bitterli2022")
    );

    // 3. MIS pdf comparison.
    eprintln!("report: MIS pdf comparison");
    md.push_str("## MIS pdf: H-function lobe against single + Lambert (`mis` scene: aluminium, GGX alpha 0.15, sky and a small light)\n\n");
    let mis_variants = vec![
        ("cui2023, H-function pdf".to_string(), choice("cui2023", Estimator::Pt, MisPdf::HFunction)),
        ("cui2023, single + Lambert pdf".to_string(), choice("cui2023", Estimator::Pt, MisPdf::Lambert)),
    ];
    let mis = equal_time(
        "mis",
        &choice("cui2023", Estimator::Pt, MisPdf::HFunction),
        &mis_variants,
        &z,
        a.seed + 7,
        &results,
        "mis",
        &mut md,
    )?;
    let _ = writeln!(
        md,
        "MSE ratio H-function / Lambert: {:.3} (below 1: the paper's pdf lowers the noise).\n",
        mis[0].1 / mis[1].1
    );

    // 4. Costs.
    eprintln!("report: costs");
    let c = costs(z.timed, a.seed)?;
    let single = c.first().map_or(1.0, |s| s.1);
    md.push_str("## Cost of eval and sample (gold, GGX alpha 0.5, max order 10, directions up to 85 degrees)\n\nMeasured in one run, relative to `single`'s eval. `cargo bench -p multibounce` measures the same with criterion (near-normal directions there).\n\n| model | eval | sample |\n|---|---|---|\n");
    for (label, e, s) in &c {
        if !(e.is_finite() && s.is_finite()) {
            return Err(format!("{label}: cost is not finite"));
        }
        let _ = writeln!(
            md,
            "| {label} | {:.1}x ({:.0} ns) | {:.1}x ({:.0} ns) |",
            e / single,
            e * 1e9,
            s / single,
            s * 1e9
        );
    }
    let _ = writeln!(md, "\nThis page took {:.0} s to generate.", started.elapsed().as_secs_f64());
    let path = a.out.join("RESULTS.md");
    crate::atomic_write(&path, md.as_bytes())?;
    eprintln!("wrote {} in {:.0} s", path.display(), started.elapsed().as_secs_f64());
    Ok(())
}
