//! `multibounce compare`: the properties table of every model, measured in one run:
//! energy conservation (white furnace), bias against the random walk, reciprocity,
//! anisotropy, and cost per eval relative to `single`.

use crate::estimate::{self, Job};
use crate::variants::{self, Variant};
use glam::Vec3;
use multibounce::ModelKind;
use multibounce::sampling::{stream, uniform};
use multibounce::segment::MAX_BOUNCES;
use multibounce::testing::{Estimate, albedo_by_eval};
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
            "anisotropic": if matches!(name, ModelKind::KullaConty | ModelKind::Turquin) { "tables by sqrt(ax ay)" } else { "yes" },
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
    println!(
        "\n{} samples per estimate, reference 4x that; measured in {:.0} s on {} threads by `multibounce compare`.",
        a.samples,
        started.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    Ok(())
}
