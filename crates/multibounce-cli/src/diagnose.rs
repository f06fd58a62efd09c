//! `multibounce diagnose bitterli2022`: how often Bitterli and d'Eon's f32 exit
//! probability breaks on random walk paths.

use multibounce::models::bitterli2022::{Breakdown, diagnose};
use multibounce::sampling::stream;
use multibounce::{Distribution, Microfacet};
use multibounce_cli::material::parse_count;
use rayon::prelude::*;
use serde_json::json;

#[derive(clap::Args, Debug)]
pub struct DiagnoseArgs {
    /// The model to diagnose (only bitterli2022 has an arithmetic to diagnose).
    #[arg(value_parser = ["bitterli2022"])]
    model: String,
    /// Roughnesses to test, comma-separated.
    #[arg(long, default_value = "0.1,0.3,0.6,1.0,1.5")]
    alphas: String,
    /// Incidence angles in degrees, comma-separated.
    #[arg(long, default_value = "0,30,60,80")]
    thetas: String,
    /// Distribution: ggx or beckmann.
    #[arg(long, default_value = "ggx")]
    distribution: String,
    /// Random walk paths per configuration.
    #[arg(long, short = 'n', default_value = "100000", value_parser = parse_count)]
    paths: u64,
    /// Bounce limit of the walks.
    #[arg(long, alias = "max-order", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=256))]
    max_bounces: u32,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

fn parse_list(s: &str, what: &str) -> Result<Vec<f32>, String> {
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<f32>()
                .map_err(|_| format!("malformed {what} list '{s}': expected numbers separated by commas"))
        })
        .collect()
}

pub fn run(a: DiagnoseArgs) -> Result<(), String> {
    let distribution: Distribution = a.distribution.parse().map_err(|e: multibounce::ParamError| e.to_string())?;
    let alphas = parse_list(&a.alphas, "alpha")?;
    let thetas = parse_list(&a.thetas, "theta")?;
    let mut configs = Vec::new();
    for &alpha in &alphas {
        let mf = Microfacet::isotropic(distribution, alpha).map_err(|e| e.to_string())?;
        for &theta in &thetas {
            if !(0.0..90.0).contains(&theta) {
                return Err(format!("theta {theta} is out of range: expected [0, 90) degrees"));
            }
            configs.push((mf, alpha, theta));
        }
    }
    let results: Vec<Breakdown> = configs
        .par_iter()
        .enumerate()
        .map(|(i, (mf, _, theta))| {
            let mut rng = stream(a.seed, i as u64);
            diagnose(mf, multibounce::direction_deg(*theta, 0.0), a.paths, a.max_bounces as usize, &mut rng)
        })
        .collect();
    if !a.json {
        println!(
            "bitterli2022 f32 exit probability vs the core segment term ({} walk paths each, {})",
            a.paths,
            distribution.name()
        );
        println!(
            "{:>6} {:>6} {:>12} {:>11} {:>11} {:>9} {:>12}",
            "alpha", "theta", "connections", "rel>1e-3 %", "nonfinite", "dropped", "max rel err"
        );
    }
    let mut total = Breakdown::default();
    for ((_, alpha, theta), r) in configs.iter().zip(&results) {
        total.connections += r.connections;
        total.inaccurate += r.inaccurate;
        total.non_finite += r.non_finite;
        total.dropped += r.dropped;
        total.max_relative_error = total.max_relative_error.max(r.max_relative_error);
        let pct = 100.0 * r.inaccurate as f64 / r.connections.max(1) as f64;
        if a.json {
            println!(
                "{}",
                json!({"model": "bitterli2022", "distribution": distribution.name(), "alpha": alpha, "theta": theta,
                       "connections": r.connections, "inaccurate": r.inaccurate, "inaccurate_fraction": pct / 100.0,
                       "non_finite": r.non_finite, "dropped": r.dropped, "max_relative_error": r.max_relative_error,
                       "max_bounces": r.max_bounces})
            );
        } else {
            println!(
                "{:>6} {:>6} {:>12} {:>11.4} {:>11} {:>9} {:>12.3e}",
                alpha, theta, r.connections, pct, r.non_finite, r.dropped, r.max_relative_error
            );
        }
    }
    if !a.json {
        let pct = 100.0 * total.inaccurate as f64 / total.connections.max(1) as f64;
        println!(
            "{:>13} {:>12} {:>11.4} {:>11} {:>9} {:>12.3e}",
            "all", total.connections, pct, total.non_finite, total.dropped, total.max_relative_error
        );
    }
    Ok(())
}
