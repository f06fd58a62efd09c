//! `multibounce lobe`: f cos(theta_o) in the plane of incidence, one curve per model.

use crate::estimate::{self, Job};
use crate::plot::{Series, line_chart};
use multibounce::ModelKind;
use multibounce_cli::material::{MaterialArgs, parse_count, parse_theta};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct LobeArgs {
    #[command(flatten)]
    material: MaterialArgs,
    /// Incidence angle theta_i in degrees, in [0, 90).
    #[arg(long, short, default_value = "60", value_parser = parse_theta)]
    theta: f32,
    /// Evaluations per plotted point for stochastic models.
    #[arg(long, short = 'n', default_value = "4000", value_parser = parse_count)]
    samples: u64,
    /// Number of outgoing angles across [-90, 90] degrees.
    #[arg(long, default_value_t = 121, value_parser = clap::value_parser!(u32).range(3..=2000))]
    points: u32,
    /// Seed of the random streams.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output PNG.
    #[arg(long, short, default_value = "lobe.png")]
    out: PathBuf,
}

pub fn run(a: LobeArgs) -> Result<(), String> {
    multibounce_cli::output::check_files([&a.out], &["png"])?;
    let mut material = a.material.clone();
    if material.model.0 == [ModelKind::Cui2023] {
        // One curve says little: by default compare against single scattering and the walk.
        material.model.0 = vec![ModelKind::Single, ModelKind::Cui2023, ModelKind::Heitz2016];
    }
    let models = material.models()?;
    let wi = multibounce::direction_deg(a.theta, 0.0);
    let n = a.points as usize;
    let angles: Vec<f32> = (0..n).map(|i| -89.5 + 179.0 * i as f32 / (n - 1) as f32).collect();
    let bar = estimate::progress((models.len() * n) as u64, "lobe");
    let curves: Vec<Vec<(f32, f32)>> = models
        .iter()
        .map(|m| {
            angles
                .iter()
                .enumerate()
                .map(|(i, &t)| {
                    // Positive angles: forward (phi = 180), negative: back towards wi.
                    let wo = multibounce::direction_deg(t.abs(), if t >= 0.0 { 180.0 } else { 0.0 });
                    let samples = if m.is_stochastic() { a.samples } else { 1 };
                    let e = estimate::run(m.as_ref(), Job::Eval { wi, wo }, samples, 0, a.seed ^ i as u64, &bar);
                    (t, e.value as f32 * wo.z)
                })
                .collect()
        })
        .collect();
    bar.finish_and_clear();
    let title = format!(
        "f cos(theta_o), {} alpha {}, theta_i {}, Fresnel {}",
        a.material.distribution.name(),
        a.material.alpha,
        a.theta,
        a.material.fresnel
    );
    let series: Vec<Series> =
        models.iter().zip(curves).map(|(m, points)| Series { name: m.name().to_string(), points }).collect();
    let x_label = "theta_o in the plane of incidence (negative: back towards wi), degrees";
    line_chart(&a.out, &title, x_label, "f cos(theta_o)", &series, false)?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}
