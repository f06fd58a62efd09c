//! `multibounce compare`: the properties table of every model, measured in one run:
//! energy conservation (white furnace), bias against the random walk, reciprocity,
//! anisotropy, and cost per eval relative to `single`; then the lobe *shape* of the
//! deterministic models against `cui2023` (total-variation distance of the normalised
//! lobes, whole and multiple-scattering part).

use crate::estimate::{self, Job};
use crate::variants::{self, Variant};
use glam::Vec3;
use multibounce::ModelKind;
use multibounce::estimate::{Estimate, albedo_by_eval};
use multibounce::sampling::{stream, uniform};
use multibounce::segment::MAX_BOUNCES;
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params};
use multibounce_cli::material::parse_count;
use serde_json::json;
use std::hint::black_box;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Samples per albedo and eval estimate.
    #[arg(long, short = 'n', default_value = "400000", value_parser = parse_count)]
    samples: u64,
    /// Evaluations timed per model for the cost column.
    #[arg(long, default_value = "200000", value_parser = parse_count)]
    timed: u64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// JSON lines instead of Markdown tables.
    #[arg(long)]
    json: bool,
}

/// Every row of the table: the default `cui2023` first, then the rest of the compared
/// variants (one list, [`crate::variants`]).
fn variants() -> Vec<Variant> {
    let mut v: Vec<Variant> = variants::STOCHASTIC.iter().chain(&variants::DETERMINISTIC).copied().collect();
    v.swap(0, 1);
    v
}

fn build(name: &str, params: Params) -> Result<Box<dyn Bsdf>, String> {
    variants::by_label(name).ok_or_else(|| format!("no variant '{name}'"))?.build(params)
}

pub fn run(a: CompareArgs) -> Result<(), String> {
    let started = Instant::now();
    let ggx = |ax: f32, ay: f32| Microfacet::new(Distribution::Ggx, ax, ay).map_err(|e| e.to_string());
    let furnace =
        Params::new(ggx(1.0, 1.0)?, Fresnel::One).with_max_bounces(MAX_BOUNCES as u32).map_err(|e| e.to_string())?;
    let gold = Params::new(ggx(1.0, 1.0)?, Fresnel::preset("Au").map_err(|e| e.to_string())?);
    let aniso = Params::new(ggx(0.2, 0.9)?, Fresnel::preset("Cu").map_err(|e| e.to_string())?);
    let wi = multibounce::direction_deg(60.0, 0.0);
    let (ra, rb) = (multibounce::direction_deg(30.0, 0.0), multibounce::direction_deg(70.0, 120.0));
    let bar = estimate::progress(variants().len() as u64, "compare");
    let hidden = indicatif::ProgressBar::hidden();
    // The reference: the random walk, per order.
    let reference = |p: Params, seed: u64| -> Result<Estimate, String> {
        Ok(estimate::run(build("heitz2016", p)?.as_ref(), Job::Albedo { wi }, a.samples * 4, 5, seed, &hidden))
    };
    let ref_gold = reference(gold, a.seed ^ 0xabc)?;
    let ref_aniso = reference(aniso, a.seed ^ 0xdef)?;
    // Timing directions.
    let mut rng = stream(a.seed, 5);
    let pairs: Vec<(Vec3, Vec3)> = (0..1024)
        .map(|_| {
            let mut d = || multibounce::direction_deg(89.0 * uniform(&mut rng), 360.0 * uniform(&mut rng));
            (d(), d())
        })
        .collect();
    let time_eval = |m: &dyn Bsdf| {
        let mut rng = stream(a.seed, 9);
        let t = Instant::now();
        for i in 0..a.timed as usize {
            let (x, y) = pairs[i % pairs.len()];
            black_box(m.eval(black_box(x), black_box(y), &mut rng));
        }
        t.elapsed().as_secs_f64() / a.timed as f64
    };
    let single_cost = time_eval(build("single", gold)?.as_ref());
    let mut rows = Vec::new();
    for v in variants() {
        let name = v.model;
        let furnace_model = v.build(furnace)?;
        let (energy, energy_se) = albedo_by_eval(furnace_model.as_ref(), wi, a.samples, &mut stream(a.seed, 77));
        let bias = |p: Params, reference: &Estimate| -> Result<(Vec<f64>, f64, f64), String> {
            let m = v.build(p)?;
            let (albedo, se) = albedo_by_eval(m.as_ref(), wi, a.samples, &mut stream(a.seed + 1, 77));
            let orders = estimate::run(m.as_ref(), Job::Albedo { wi }, a.samples, 5, a.seed + 2, &hidden);
            let rel: Vec<f64> = (0..4)
                .map(|k| (orders.order_value[k] - reference.order_value[k]) / reference.order_value[k].max(1e-12))
                .collect();
            let z = (albedo - reference.value) / se.hypot(reference.stderr).max(1e-12);
            Ok((rel, (albedo - reference.value) / reference.value, z))
        };
        let (order_bias, total_bias, z_gold) = bias(gold, &ref_gold)?;
        let (_, aniso_bias, z_aniso) = bias(aniso, &ref_aniso)?;
        let recip = v.build(Params::new(ggx(0.6, 0.6)?, Fresnel::preset("Au").map_err(|e| e.to_string())?))?;
        let n = if recip.is_stochastic() { a.samples } else { 1 };
        let x = estimate::run(recip.as_ref(), Job::Eval { wi: ra, wo: rb }, n, 0, a.seed + 3, &hidden);
        let y = estimate::run(recip.as_ref(), Job::Eval { wi: rb, wo: ra }, n, 0, a.seed + 4, &hidden);
        let recip_rel = (x.value - y.value) / x.value.max(1e-12);
        // A deterministic model is reciprocal to rounding or not at all: no z-score.
        let recip_z = recip.is_stochastic().then(|| (x.value - y.value) / x.stderr.hypot(y.stderr).max(1e-9 * x.value));
        let reciprocal = recip_z.map_or(recip_rel.abs() < 1e-5, |z| z.abs() < 5.0);
        let cost = time_eval(v.build(gold)?.as_ref()) / single_cost;
        rows.push(json!({
            "model": v.label,
            "furnace_albedo": energy, "furnace_stderr": energy_se,
            "energy_conserving": (energy - 1.0).abs() <= 5.0 * energy_se + 1e-2,
            "bias_gold": total_bias, "bias_gold_z": z_gold, "bias_aniso": aniso_bias, "bias_aniso_z": z_aniso,
            "order_bias_gold": order_bias,
            "unbiased": z_gold.abs() < 5.0 && z_aniso.abs() < 5.0,
            "reciprocity_rel": recip_rel, "reciprocity_z": recip_z, "reciprocal": reciprocal,
            "anisotropic": if matches!(name, ModelKind::KullaConty | ModelKind::Turquin | ModelKind::Tabulated) { "tables by sqrt(ax ay)" } else { "yes" },
            "cost_vs_single": cost,
        }));
        bar.inc(1);
    }
    bar.finish_and_clear();
    if a.json {
        rows.iter().for_each(|r| println!("{r}"));
        return Ok(());
    }
    let yes = |b: &serde_json::Value| {
        if b.as_bool() == Some(true) { "yes" } else { "**no**" }
    };
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "| model | furnace albedo (GGX a=1, 60 deg, K=256) | energy-conserving | bias vs heitz2016: gold a=1 / Cu a=0.2x0.9 (z) | unbiased | reciprocity f(a,b)/f(b,a)-1 (z) | reciprocal | anisotropy | eval cost vs single |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {:.4} +- {:.4} | {} | {:+.4} ({:+.1}) / {:+.4} ({:+.1}) | {} | {:+.4} ({}) | {} | {} | {:.1}x |",
            r["model"].as_str().unwrap_or("?"),
            f(&r["furnace_albedo"]),
            f(&r["furnace_stderr"]),
            yes(&r["energy_conserving"]),
            f(&r["bias_gold"]),
            f(&r["bias_gold_z"]),
            f(&r["bias_aniso"]),
            f(&r["bias_aniso_z"]),
            yes(&r["unbiased"]),
            f(&r["reciprocity_rel"]),
            r["reciprocity_z"].as_f64().map_or_else(|| "deterministic".to_string(), |z| format!("{z:+.1}")),
            yes(&r["reciprocal"]),
            r["anisotropic"].as_str().unwrap_or("?"),
            f(&r["cost_vs_single"]),
        );
    }
    println!("\nPer-order albedo relative to heitz2016 (gold, GGX alpha 1, theta_i 60, by sample()):\n");
    println!("| model | 1 bounce | 2 bounces | 3 bounces | 4 bounces |\n|---|---|---|---|---|");
    for r in &rows {
        let o: Vec<String> = r["order_bias_gold"]
            .as_array()
            .map(|v| v.iter().map(|x| format!("{:+.4}", f(x))).collect())
            .unwrap_or_default();
        println!("| {} | {} |", r["model"].as_str().unwrap_or("?"), o.join(" | "));
    }
    shape_table(&a)?;
    println!(
        "\n{} samples per estimate, reference 4x that; measured in {:.0} s on {} threads by `multibounce compare`.",
        a.samples,
        started.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    Ok(())
}

/// Bins of the lobe-shape comparison: equal projected solid angle in `mu^2`, and the
/// folded azimuth over [0, pi].
const SHAPE_MU: usize = 8;
const SHAPE_PHI: usize = 8;

/// Bin averages of `f cos` (whole lobe and multiple-scattering part, mean over channels)
/// at directions drawn uniformly in each bin's projected solid angle (of the lower
/// hemisphere if `below`), `n` per bin, from stream `seed`; `multiple` gives `f` and its
/// multiple-scattering part at one direction.
fn bin_masses(
    n: u64,
    seed: u64,
    below: bool,
    multiple: &(dyn Fn(Vec3, &mut multibounce::sampling::Stream) -> (f32, f32) + Sync),
) -> (Vec<f64>, Vec<f64>) {
    use rayon::prelude::*;
    (0..SHAPE_MU * SHAPE_PHI)
        .into_par_iter()
        .map(|b| {
            let (j, k) = (b / SHAPE_PHI, b % SHAPE_PHI);
            let mut rng = stream(seed, b as u64);
            let (mut whole, mut ms) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let mu2 = (j as f32 + uniform(&mut rng)) / SHAPE_MU as f32;
                let mu = mu2.sqrt().max(1e-4);
                let phi = (k as f32 + uniform(&mut rng)) / SHAPE_PHI as f32 * std::f32::consts::PI;
                let st = (1.0 - mu * mu).max(0.0).sqrt();
                let wo = Vec3::new(st * phi.cos(), st * phi.sin(), if below { -mu } else { mu });
                let (f, f_ms) = multiple(wo, &mut rng);
                // mu^2 uniform: the measure is already the projected solid angle.
                whole += f64::from(f);
                ms += f64::from(f_ms);
            }
            // Every bin has the same projected solid angle: the mean is the mass up to a constant.
            (whole / n as f64, ms / n as f64)
        })
        .unzip()
}

/// Half the L1 distance between two lobes normalised to unit mass.
fn total_variation(a: &[f64], b: &[f64]) -> f64 {
    let (sa, sb) = (a.iter().sum::<f64>(), b.iter().sum::<f64>());
    if !(sa > 0.0 && sb > 0.0) {
        return 1.0;
    }
    0.5 * a.iter().zip(b).map(|(x, y)| (x / sa - y / sb).abs()).sum::<f64>()
}

/// The lobe-shape table: each deterministic model against `cui2023` (two independent
/// reference runs give the noise floor).
fn shape_table(a: &CompareArgs) -> Result<(), String> {
    let ggx = |alpha: f32| Microfacet::new(Distribution::Ggx, alpha, alpha).map_err(|e| e.to_string());
    let configs = [
        ("gold, a = 1, 60 deg", Params::new(ggx(1.0)?, Fresnel::preset("Au").map_err(|e| e.to_string())?), 60.0),
        ("F = 1, a = 0.5, 0 deg", Params::new(ggx(0.5)?, Fresnel::One), 0.0),
        ("Cu, a = 0.3, 75 deg", Params::new(ggx(0.3)?, Fresnel::preset("Cu").map_err(|e| e.to_string())?), 75.0),
    ];
    let n = (a.samples / (SHAPE_MU * SHAPE_PHI) as u64).max(64);
    println!(
        "\nLobe shape against cui2023: total-variation distance of the normalised lobes f cos (0 = same shape, 1 = disjoint), over {SHAPE_MU} x {SHAPE_PHI} bins of equal projected solid angle, {n} directions per bin; whole lobe / multiple-scattering part (orders >= 2; for the compensation models their lobe minus single scattering), and the relative error of the energy of each part:\n"
    );
    table_header(configs.iter().map(|c| c.0), "TV whole / ms; energy whole / ms");
    let mut refs = Vec::new();
    for (c, (_, params, theta)) in configs.iter().enumerate() {
        let wi = multibounce::direction_deg(*theta, 0.0);
        let params = params.with_max_bounces(MAX_BOUNCES as u32).map_err(|e| e.to_string())?;
        let cui = build("cui2023 mis", params)?;
        let orders_of = |m: &dyn Bsdf, wo: Vec3, rng: &mut multibounce::sampling::Stream| {
            let mut o = [multibounce::Rgb::ZERO; 2];
            let f = m.eval_orders(wi, wo, rng, &mut o);
            (multibounce::spectrum::mean(f), multibounce::spectrum::mean(f - o[0]))
        };
        let r1 = bin_masses(n, a.seed + 100 + c as u64, false, &|wo, rng| orders_of(cui.as_ref(), wo, rng));
        let r2 = bin_masses(n, a.seed + 200 + c as u64, false, &|wo, rng| orders_of(cui.as_ref(), wo, rng));
        refs.push((wi, params, r1, r2));
    }
    let mut row = String::from("| cui2023 (second run: the noise floor) |");
    for (_, _, r1, r2) in &refs {
        row += &format!(
            " {:.3} / {:.3}; {:+.3} / {:+.3} |",
            total_variation(&r1.0, &r2.0),
            total_variation(&r1.1, &r2.1),
            rel(&r2.0, &r1.0),
            rel(&r2.1, &r1.1)
        );
    }
    println!("{row}");
    for label in ["tabulated", "kulla-conty", "turquin", "single"] {
        let mut row = format!("| {label} |");
        for (wi, params, r1, _) in &refs {
            let m = build(label, *params)?;
            let single = build("single", *params)?;
            let wi = *wi;
            let parts = |wo: Vec3, rng: &mut multibounce::sampling::Stream| {
                let f = multibounce::spectrum::mean(m.eval(wi, wo, rng));
                (f, f - multibounce::spectrum::mean(single.eval(wi, wo, rng)))
            };
            let b = bin_masses(n, a.seed + 300, false, &parts);
            let ms_tv = if b.1.iter().sum::<f64>() > 0.0 {
                format!("{:.3}", total_variation(&b.1, &r1.1))
            } else {
                "none".into()
            };
            row += &format!(
                " {:.3} / {ms_tv}; {:+.3} / {:+.3} |",
                total_variation(&b.0, &r1.0),
                rel(&b.0, &r1.0),
                rel(&b.1, &r1.1)
            );
        }
        println!("{row}");
    }
    dielectric_table(a, n)
}

/// Rough glass: the energy of reflection and transmission, and the shape of each lobe,
/// of the position-free `cui2023`, `single` and `tabulated` against the walk `heitz2016` (light arriving along `wi`:
/// importance transport, so the energies are fractions of the incident energy).
fn dielectric_table(a: &CompareArgs, n: u64) -> Result<(), String> {
    use multibounce::bsdf::TransportMode;
    let configs: [(&str, f32, f32, f32); 3] = [
        ("eta 1.5, a = 0.3, 30 deg", 1.5, 0.3, 30.0),
        ("eta 1.5, a = 1, 60 deg", 1.5, 1.0, 60.0),
        ("from inside, eta 1.5, a = 0.5, 20 deg", 1.5, 0.5, -20.0),
    ];
    println!(
        "\nRough glass against the walk heitz2016 (GGX, light arriving along wi): reflected and transmitted energy, and the total-variation distance of each lobe's shape (same bins, both hemispheres):\n"
    );
    table_header(configs.iter().map(|c| c.0), "R / T energy; TV R / T");
    let mut rows: Vec<(String, Vec<String>)> = Vec::new();
    let mut refs = Vec::new();
    for (c, (_, eta, alpha, theta)) in configs.iter().enumerate() {
        let mf = Microfacet::isotropic(Distribution::Ggx, *alpha).map_err(|e| e.to_string())?;
        let params = Params::new(mf, Fresnel::Dielectric { eta: *eta })
            .with_max_bounces(MAX_BOUNCES as u32)
            .map_err(|e| e.to_string())?;
        let mut wi = multibounce::direction_deg(theta.abs(), 0.0);
        if *theta < 0.0 {
            wi.z = -wi.z;
        }
        let masses = |label: &str, seed: u64| -> Result<[Vec<f64>; 2], String> {
            let m = build(label, params)?;
            let f = |wo: Vec3, rng: &mut multibounce::sampling::Stream| {
                let v = multibounce::spectrum::mean(m.eval_with(wi, wo, TransportMode::Importance, rng, &mut []));
                (v, 0.0)
            };
            // The lobes on wi's side (reflection) and on the other (transmission).
            Ok([bin_masses(n, seed, wi.z < 0.0, &f).0, bin_masses(n, seed + 1, wi.z > 0.0, &f).0])
        };
        refs.push(masses("heitz2016", a.seed + 400 + 10 * c as u64)?);
        for (i, label) in ["cui2023 mis", "tabulated", "single"].iter().enumerate() {
            let b = masses(label, a.seed + 500 + 10 * c as u64)?;
            let r = &refs[c];
            // Mean of f cos per bin times the hemisphere's projected solid angle (pi).
            let e = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64 * std::f64::consts::PI;
            if rows.len() <= i {
                let name = if *label == "cui2023 mis" { "cui2023 (position-free)" } else { label };
                rows.push((name.to_string(), Vec::new()));
            }
            rows[i].1.push(format!(
                " {:.4} / {:.4} (walk {:.4} / {:.4}); {:.3} / {:.3} |",
                e(&b[0]),
                e(&b[1]),
                e(&r[0]),
                e(&r[1]),
                total_variation(&b[0], &r[0]),
                total_variation(&b[1], &r[1])
            ));
        }
    }
    for (label, cells) in rows {
        println!("| {label} |{}", cells.concat());
    }
    Ok(())
}

/// Prints the header of a Markdown table with a column per configuration.
fn table_header<'a>(names: impl Iterator<Item = &'a str>, what: &str) {
    let (mut header, mut rule) = (String::from("| model |"), String::from("|---|"));
    for name in names {
        header += &format!(" {name}: {what} |");
        rule += "---|";
    }
    println!("{header}\n{rule}");
}

/// Relative difference of the sums of two bin lists.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let (sa, sb) = (a.iter().sum::<f64>(), b.iter().sum::<f64>());
    (sa - sb) / sb.max(1e-12)
}
