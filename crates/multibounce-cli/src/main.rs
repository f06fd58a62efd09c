//! `multibounce`: renders, evidence (efficiency, report, compare, diagnose), energy
//! tables, and the directional albedo, evaluation and lobe plots of multiple-bounce Smith
//! microfacet conductors.

mod check;
mod check_engine;
mod compare;
mod diagnose;
mod diff;
mod efficiency;
mod estimate;
mod figure;
mod lobe;
mod merge;
mod plot;
mod render;
mod report;
mod state;
mod stats;
mod tables;
mod variants;

use clap::{Parser, Subcommand};
use estimate::Job;
use multibounce_cli::material::{
    Direction, MaterialArgs, check_side, parse_count, parse_direction, parse_theta_sphere,
};
use serde_json::json;
use std::process::ExitCode;

/// Multiple-bounce Smith microfacet BRDFs for rough metals that keep their energy.
///
/// Directions are THETA,PHI in degrees in the local frame: (sin t cos p, sin t sin p, cos t),
/// z the macro normal, alpha_x along x.
#[derive(Parser, Debug)]
#[command(name = "multibounce", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene (built-in or pbrt-v4) with the models: PNG + EXR by default.
    Render(Box<render::RenderArgs>),
    /// Merges parts of one render (`render --passes A..B --state PART`, rendered on any
    /// machines) into its image: the parts must share scene, settings and seed and cover
    /// disjoint passes; parts covering 0..N give the bits of one N spp render.
    Merge(merge::MergeArgs),
    /// MSE, RMSE and relative MSE between two images (EXR/PFM), and a false-colour map.
    Diff(diff::DiffArgs),
    /// Directional albedo by each model's own sample() (mean weight), split by bounce count.
    Albedo(AlbedoArgs),
    /// The mean of N independent evaluations of f(wi, wo) (no cosine), split by bounce count.
    Eval(EvalArgs),
    /// A PNG plot of f cos(theta_o) in the plane of incidence, one curve per model.
    Lobe(lobe::LobeArgs),
    /// How often a model's arithmetic breaks in f32 (bitterli2022's exit probability).
    Diagnose(diagnose::DiagnoseArgs),
    /// Variance, cost, efficiency relative to heitz2016 and bias of every estimator over a panel.
    Efficiency(efficiency::EfficiencyArgs),
    /// Regenerate docs/RESULTS.md: efficiency, equal-time renders, MIS pdf, costs.
    Report(report::ReportArgs),
    /// The properties table of every model: energy, bias, reciprocity, cost (one run).
    Compare(compare::CompareArgs),
    /// Energy tables: those kulla-conty and turquin compile in, or (--export) the
    /// ground-truth tables of the exact model as npy, csv, exr or a C header.
    Tables(tables::TablesArgs),
    /// An engine's energy-compensation table (CSV) against the exact model, per entry and
    /// as a plot. Columns: mu, alpha or roughness (= sqrt alpha), optionally f0, and the
    /// value (E_ms, E_single, E_total, E_avg, E or value).
    CheckCompensation(check::CheckArgs),
    /// An engine's energy compensation (its formula, its table lookup) with the table it
    /// ships and with ours (`tables --export DIR --engine NAME`), against the exact model:
    /// the white furnace and the albedo at Schlick F0 < 1, a plot and a summary.
    CheckEngine(check_engine::CheckEngineArgs),
}

#[derive(clap::Args, Debug)]
struct AlbedoArgs {
    #[command(flatten)]
    material: MaterialArgs,
    /// Incidence angle theta_i in degrees, in [0, 180] but not 90: past 90 the light
    /// arrives from inside a dielectric (--fresnel dielectric:ETA).
    #[arg(long, short, default_value = "45", value_parser = parse_theta_sphere)]
    theta: f32,
    /// Incidence azimuth in degrees.
    #[arg(long, default_value_t = 0.0, value_parser = multibounce_cli::material::parse_phi)]
    phi: f32,
    /// Number of samples per model.
    #[arg(long, short = 'n', default_value = "1000000", value_parser = parse_count)]
    samples: u64,
    /// Seed of the random streams (same seed, same result on any thread count).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object per model instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct EvalArgs {
    #[command(flatten)]
    material: MaterialArgs,
    /// Incident direction THETA,PHI in degrees, theta in [0, 180] but not 90 (past 90:
    /// inside a dielectric).
    #[arg(long, value_parser = parse_direction)]
    wi: Direction,
    /// Outgoing direction THETA,PHI in degrees, as --wi (on the other side of a
    /// dielectric: its transmission).
    #[arg(long, value_parser = parse_direction)]
    wo: Direction,
    /// Number of independent evaluations per model.
    #[arg(long, short = 'n', default_value = "100000", value_parser = parse_count)]
    samples: u64,
    /// Seed of the random streams.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object per model instead of a table.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            // clap's whole message: the missing arguments by name, "did you mean", the
            // accepted values and the usage line.
            let _ = e.print();
            let ok = matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion);
            return if ok { ExitCode::SUCCESS } else { ExitCode::from(2) };
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) if msg == render::INTERRUPTED => ExitCode::from(130),
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Render(a) => render::run(*a),
        Command::Merge(a) => merge::run(a),
        Command::Diff(a) => diff::diff(a),
        Command::Albedo(a) => albedo(a),
        Command::Eval(a) => eval(a),
        Command::Lobe(a) => lobe::run(a),
        Command::Diagnose(a) => diagnose::run(a),
        Command::Tables(a) => tables::run(a),
        Command::CheckCompensation(a) => check::run(a),
        Command::CheckEngine(a) => check_engine::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Efficiency(a) => efficiency::run(a),
        Command::Report(a) => report::run(a),
    }
}

pub use multibounce_render::image_io::atomic_write;

fn albedo(a: AlbedoArgs) -> Result<(), String> {
    let models = a.material.models()?;
    check_side(&models, "--theta", a.theta)?;
    let wi = multibounce::direction_deg(a.theta, a.phi);
    let orders = a.material.max_bounces as usize;
    let bar = estimate::progress(a.samples * models.len() as u64, "albedo");
    let results: Vec<[multibounce::estimate::Estimate; 3]> =
        models.iter().map(|m| estimate::albedo_split(m.as_ref(), wi, a.samples, orders, a.seed, &bar)).collect();
    bar.finish_and_clear();
    for (m, [e, r, t]) in models.iter().zip(&results) {
        if a.json {
            let v = json!({
                "model": m.name(),
                "samples": e.samples,
                "theta": a.theta,
                "albedo": e.value,
                "albedo_rgb": e.rgb.to_array(),
                "stderr": e.stderr,
                "order_albedo": e.order_value,
                "order_stderr": e.order_stderr,
                "reflection": r.value,
                "reflection_stderr": r.stderr,
                "transmission": t.value,
                "transmission_stderr": t.stderr,
            });
            println!("{v}");
        }
    }
    if !a.json {
        let totals: Vec<_> = results.iter().map(|[e, ..]| e.clone()).collect();
        print_table(&a.material, &format!("directional albedo, theta_i = {}", a.theta), &models, &totals, a.samples);
        if models.iter().any(|m| m.flags().contains(multibounce::BsdfFlags::TRANSMISSION)) {
            for (label, k) in [("refl.", 1), ("trans.", 2)] {
                print!("{label:>7}");
                for r in &results {
                    print!("  {:>12.6} +- {:<8.6}", r[k].value, r[k].stderr);
                }
                println!();
            }
        }
    }
    Ok(())
}

fn eval(a: EvalArgs) -> Result<(), String> {
    let models = a.material.models()?;
    check_side(&models, "--wi", a.wi.theta)?;
    check_side(&models, "--wo", a.wo.theta)?;
    let (wi, wo) = (a.wi.vector(), a.wo.vector());
    let orders = a.material.max_bounces as usize;
    // Deterministic models need one evaluation.
    let count = |m: &dyn multibounce::Bsdf| if m.is_stochastic() { a.samples } else { 1 };
    let bar = estimate::progress(models.iter().map(|m| count(m.as_ref())).sum(), "eval");
    let results: Vec<_> = models
        .iter()
        .map(|m| {
            let n = count(m.as_ref());
            estimate::run(m.as_ref(), Job::Eval { wi, wo }, n, orders, a.seed, &bar)
        })
        .collect();
    bar.finish_and_clear();
    for (m, e) in models.iter().zip(&results) {
        if a.json {
            let v = json!({
                "model": m.name(),
                "samples": e.samples,
                "f": e.value,
                "f_rgb": e.rgb.to_array(),
                "stderr": e.stderr,
                "order_f": e.order_value,
                "order_stderr": e.order_stderr,
                "pdf": m.pdf(wi, wo),
            });
            println!("{v}");
        }
    }
    if !a.json {
        let title = format!(
            "f(wi, wo), wi = {},{} wo = {},{} (pdf: {})",
            a.wi.theta,
            a.wi.phi,
            a.wo.theta,
            a.wo.phi,
            models.iter().map(|m| format!("{} {:.4}", m.name(), m.pdf(wi, wo))).collect::<Vec<_>>().join(", ")
        );
        print_table(&a.material, &title, &models, &results, a.samples);
    }
    Ok(())
}

fn print_table(
    m: &MaterialArgs,
    title: &str,
    models: &[Box<dyn multibounce::Bsdf>],
    results: &[multibounce::estimate::Estimate],
    samples: u64,
) {
    let alpha_y = m.alpha_y.map(|a| format!(" x {a}")).unwrap_or_default();
    println!(
        "{title}\n{} alpha {}{alpha_y}, Fresnel {}, max bounces {}, {samples} samples per model\n",
        m.distribution.name(),
        m.alpha,
        m.fresnel,
        m.max_bounces
    );
    print!("{:>7}", "order");
    for model in models {
        print!("  {:>22}", model.name());
    }
    println!();
    let shown = results.iter().map(|e| e.order_value.len()).max().unwrap_or(0).min(8);
    for k in 0..shown {
        print!("{:>7}", k + 1);
        for e in results {
            match (e.order_value.get(k), e.order_stderr.get(k)) {
                (Some(v), Some(s)) => print!("  {:>12.6} +- {:<8.6}", v, s),
                _ => print!("  {:>22}", "-"),
            }
        }
        println!();
    }
    if results.iter().any(|e| e.order_value.len() > shown) {
        print!("{:>7}", format!(">{shown}"));
        for e in results {
            let rest: f64 = e.order_value.iter().skip(shown).sum();
            print!("  {:>12.6}{:11}", rest, "");
        }
        println!();
    }
    print!("{:>7}", "total");
    for e in results {
        print!("  {:>12.6} +- {:<8.6}", e.value, e.stderr);
    }
    println!();
    print!("{:>7}", "RGB");
    for e in results {
        print!("  {:>22}", format!("{:.4} {:.4} {:.4}", e.rgb.x, e.rgb.y, e.rgb.z));
    }
    println!();
}
