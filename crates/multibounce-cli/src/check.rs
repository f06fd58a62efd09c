//! `multibounce check-compensation TABLE`: an engine's own energy table against the exact
//! model, entry by entry, each of ours computed afresh at the engine's coordinates (no
//! interpolation on our side) with its estimated error.
//!
//! The table is a CSV file (`#` lines and blank lines are skipped) whose first row names
//! the columns; what we read:
//! - the cosine `mu` (not for averages);
//! - the roughness as `alpha`, or as `roughness` (`r = sqrt(alpha)`, the perceptual
//!   roughness most engines store);
//! - `f0` for multiple scattering with a Schlick Fresnel (absent: `F = 1`);
//! - the value, in the column `--column` names, or else the first of `E_ms`, `E_single`,
//!   `E_total`, `E_avg`, `E`, `value`.
//!
//! The quantity is `--quantity`, or follows from the value column's name (`E_ms`:
//! multiple, `E_total`: total, `E_avg`: average single, `E` or `E_single`: single).
//! Every row of our own CSV export (`tables --export --format csv`) of the `albedo` tables
//! is accepted with `--column single` or `--column total`.

use crate::estimate;
use crate::plot::{self, Series};
use multibounce::Distribution;
use multibounce::tables::{Quantity, reference_value};
use multibounce_cli::material::parse_count;
use multibounce_cli::table_files::Csv;
use rayon::prelude::*;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QuantityArg {
    /// Single-scattering albedo E(mu), F = 1 (Kulla-Conty's E).
    Single,
    /// Albedo of every order, F = 1.
    Total,
    /// Multiple-scattering albedo E_ms(mu), orders >= 2, Schlick `f0` (column) or F = 1.
    Ms,
    /// Average single-scattering albedo E_avg = 2 int E mu dmu.
    AvgSingle,
    /// Average multiple-scattering albedo.
    AvgMs,
}

impl QuantityArg {
    fn quantity(self) -> Quantity {
        match self {
            Self::Single => Quantity::Single,
            Self::Total => Quantity::Total,
            Self::Ms => Quantity::Multiple,
            Self::AvgSingle => Quantity::AverageSingle,
            Self::AvgMs => Quantity::AverageMultiple,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// The engine's table: a CSV whose header row names the columns (mu, alpha or
    /// roughness (= sqrt alpha), optionally f0, and the value column); `#` lines are skipped.
    table: PathBuf,
    /// What the table holds (default: from the value column's name).
    #[arg(long, value_enum)]
    quantity: Option<QuantityArg>,
    /// The value column (default: the first of E_ms, E_single, E_total, E_avg, E, value).
    #[arg(long)]
    column: Option<String>,
    /// Microfacet distribution of the table.
    #[arg(long, default_value = "ggx", value_parser = multibounce_cli::material::parse_distribution)]
    distribution: Distribution,
    /// Random walks per entry for the quantities that need them.
    #[arg(long, short = 'n', default_value = "100000", value_parser = parse_count)]
    samples: u64,
    /// Folder for check.csv (every entry) and check.png (the error against mu).
    #[arg(long, default_value = "multibounce-check")]
    out: PathBuf,
    /// Seed (entry i uses stream (seed, i)).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

struct Row {
    alpha: f32,
    mu: f32,
    f0: f32,
    theirs: f64,
    ours: f64,
    err: f64,
}

pub fn run(a: CheckArgs) -> Result<(), String> {
    let text = std::fs::read_to_string(&a.table)
        .map_err(|e| format!("cannot read {}: {}", a.table.display(), multibounce_cli::output::describe(&e)))?;
    let csv = Csv::parse(&text, &a.table.display().to_string())?;
    let value_col = match &a.column {
        Some(c) => csv.column(c).ok_or_else(|| format!("no column '{c}' in {}: it has {}", a.table.display(), csv.columns.join(", ")))?,
        None => ["E_ms", "E_single", "E_total", "E_avg", "E", "value"]
            .iter()
            .find_map(|c| csv.column(c))
            .ok_or_else(|| format!("{}: no value column (E_ms, E_single, E_total, E_avg, E or value; or name one with --column); it has {}", a.table.display(), csv.columns.join(", ")))?,
    };
    let value_name = csv.columns[value_col].to_ascii_lowercase();
    let quantity = match a.quantity {
        Some(q) => q.quantity(),
        None => match value_name.as_str() {
            "e_ms" => Quantity::Multiple,
            "e_total" | "total" => Quantity::Total,
            "e_avg" | "e_avg_single" => Quantity::AverageSingle,
            "e_avg_ms" => Quantity::AverageMultiple,
            _ => Quantity::Single,
        },
    };
    let mu_col = csv.column("mu");
    if quantity.has_mu() && mu_col.is_none() {
        return Err(format!("{}: no 'mu' column (the cosine of the incident direction)", a.table.display()));
    }
    let (alpha_col, is_r) = match (csv.column("alpha"), csv.column("roughness")) {
        (Some(c), _) => (c, false),
        (None, Some(c)) => (c, true),
        _ => return Err(format!("{}: no 'alpha' or 'roughness' column", a.table.display())),
    };
    let f0_col = csv.column("f0");
    if f0_col.is_some() && !matches!(quantity, Quantity::Multiple | Quantity::AverageMultiple) {
        return Err("an f0 column is only meaningful for multiple scattering (--quantity ms or avg-ms)".into());
    }
    let mut entries = Vec::with_capacity(csv.rows.len());
    for (i, r) in csv.rows.iter().enumerate() {
        let alpha = if is_r { r[alpha_col] * r[alpha_col] } else { r[alpha_col] } as f32;
        let mu = mu_col.map_or(1.0, |c| r[c]) as f32;
        let f0 = f0_col.map_or(1.0, |c| r[c]) as f32;
        if !r[value_col].is_finite() {
            return Err(format!(
                "{}, row {}: the value {} is not a finite number",
                a.table.display(),
                i + 1,
                r[value_col]
            ));
        }
        if !(1e-4..=4.0).contains(&alpha) && alpha != 0.0 || !(0.0..=1.0).contains(&mu) || !(0.0..=1.0).contains(&f0) {
            return Err(format!(
                "{}, row {}: alpha {alpha}, mu {mu}, f0 {f0} outside alpha in [0, 4], mu and f0 in [0, 1]",
                a.table.display(),
                i + 1
            ));
        }
        entries.push((alpha, mu, f0, r[value_col]));
    }
    if entries.is_empty() {
        return Err(format!("{}: no rows", a.table.display()));
    }
    let bar = estimate::progress(entries.len() as u64, "check");
    let rows: Vec<Row> = entries
        .par_iter()
        .enumerate()
        .map(|(i, &(alpha, mu, f0, theirs))| {
            let mut rng = multibounce::sampling::stream(a.seed, i as u64);
            let (ours, err) = reference_value(quantity, a.distribution, alpha, mu, f0, (a.samples, 256), &mut rng);
            bar.inc(1);
            Row { alpha, mu, f0, theirs, ours, err }
        })
        .collect();
    bar.finish_and_clear();
    multibounce_cli::output::prepare_folder(&a.out)?;
    let mut out = String::from("alpha,mu,f0,theirs,ours,ours_stderr,difference,z\n");
    println!(
        "{:>8} {:>7} {:>5} {:>10} {:>10} {:>9} {:>10} {:>7}",
        "alpha", "mu", "f0", "theirs", "ours", "+-", "diff", "z"
    );
    for r in &rows {
        let d = r.theirs - r.ours;
        let z = d / r.err.max(1e-9);
        println!(
            "{:>8.4} {:>7.4} {:>5.3} {:>10.6} {:>10.6} {:>9.2e} {:>+10.6} {:>+7.1}",
            r.alpha, r.mu, r.f0, r.theirs, r.ours, r.err, d, z
        );
        out += &format!("{},{},{},{},{},{},{},{}\n", r.alpha, r.mu, r.f0, r.theirs, r.ours, r.err, d, z);
    }
    multibounce_render::image_io::atomic_write(&a.out.join("check.csv"), out.as_bytes())?;
    let n = rows.len() as f64;
    let rms = (rows.iter().map(|r| (r.theirs - r.ours).powi(2)).sum::<f64>() / n).sqrt();
    let worst = rows.iter().max_by(|x, y| (x.theirs - x.ours).abs().total_cmp(&(y.theirs - y.ours).abs()));
    let beyond = rows.iter().filter(|r| (r.theirs - r.ours).abs() > 5.0 * r.err + 1e-3).count();
    println!(
        "\n{} entries of {quantity:?} ({}): RMS error {rms:.2e}; {beyond} differ by more than 5 sigma + 1e-3 (our errors: max {:.1e})",
        rows.len(),
        a.distribution.name(),
        rows.iter().map(|r| r.err).fold(0.0, f64::max)
    );
    if let Some(w) = worst {
        println!(
            "worst: alpha {:.4}, mu {:.4}, f0 {:.3}: theirs {:.6}, ours {:.6} +- {:.1e} ({:+.2e})",
            w.alpha,
            w.mu,
            w.f0,
            w.theirs,
            w.ours,
            w.err,
            w.theirs - w.ours
        );
    }
    // The plot: error against mu (or alpha for averages), one curve per roughness (or f0).
    let mut keys: Vec<(f32, f32)> =
        rows.iter().map(|r| if quantity.has_mu() { (r.alpha, r.f0) } else { (r.f0, 0.0) }).collect();
    keys.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    keys.dedup();
    let step = keys.len().div_ceil(8).max(1);
    let series: Vec<Series> = keys
        .iter()
        .step_by(step)
        .map(|k| {
            let mut points: Vec<(f32, f32)> = rows
                .iter()
                .filter(|r| if quantity.has_mu() { (r.alpha, r.f0) == *k } else { r.f0 == k.0 })
                .map(|r| (if quantity.has_mu() { r.mu } else { r.alpha }, (r.theirs - r.ours) as f32))
                .collect();
            points.sort_by(|x, y| x.0.total_cmp(&y.0));
            let name = if quantity.has_mu() {
                if f0_col.is_some() { format!("alpha {:.3}, f0 {:.2}", k.0, k.1) } else { format!("alpha {:.3}", k.0) }
            } else {
                format!("f0 {:.2}", k.0)
            };
            Series { name, points }
        })
        .collect();
    let png = a.out.join("check.png");
    let x_label = if quantity.has_mu() { "mu = cos theta_i" } else { "alpha" };
    plot::line_chart(
        &png,
        &format!("{}: theirs - exact ({})", a.table.display(), a.distribution.name()),
        x_label,
        "error",
        &series,
        false,
    )?;
    eprintln!("wrote {} and {}", a.out.join("check.csv").display(), png.display());
    Ok(())
}
