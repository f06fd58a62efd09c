//! `multibounce efficiency`: the variance and cost of one BRDF evaluation for every
//! stochastic model and estimator over a panel of configurations, the efficiency
//! `1 / (variance * time)` relative to `heitz2016` measured in the same run, and the bias
//! against a high-sample reference.
//!
//! The variants of one configuration are timed interleaved, a chunk of evaluations each in
//! turn, so that drift of the shared machine affects them alike, and the time per
//! evaluation is the median over the chunks (robust to another process taking the core).
//! They draw the same random stream (common random numbers), so that two estimators that
//! walk the same paths, `cui2023` and `bitterli2022` with one estimator, are compared by
//! what they compute rather than by their samples ([`same_paths_table`]). Every variance
//! comes with its relative standard error from the fourth moment; a configuration counts in the
//! summaries only where it is *trusted*: every variance known to 25 % and at least one
//! estimator not deterministic to 1e-3 (variance / mean^2 >= 1e-6). Near-deterministic
//! configurations (low-roughness Beckmann) have rare-event variances that no affordable
//! sample count measures: 20 000 evaluations put the random walk's variance at 6e-15 where
//! 2 million put it at 7e-4.

use crate::plot::{Series, line_chart};
use glam::Vec3;
use multibounce::sampling::stream;
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params};
use multibounce_cli::material::parse_count;
use rayon::prelude::*;
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct EfficiencyArgs {
    /// Evaluations per (configuration, model); the reference takes 16 times as many.
    #[arg(long, short = 'n', default_value = "100000", value_parser = parse_count)]
    pub samples: u64,
    /// A small panel and few samples: a smoke test that everything runs.
    #[arg(long)]
    pub quick: bool,
    /// Folder for efficiency.csv, efficiency.json and the plots.
    #[arg(long, default_value = "efficiency")]
    pub out: PathBuf,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The estimators compared, `heitz2016` first (the baseline).
pub use crate::variants::STOCHASTIC as VARIANTS;

/// One configuration of the panel.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    pub distribution: Distribution,
    pub alpha: (f32, f32),
    pub theta_i: f32,
    pub wo: (f32, f32),
    pub fresnel: &'static str,
}

fn panel(quick: bool) -> Vec<Config> {
    let mut v = Vec::new();
    let (alphas, thetas, dists, fresnels): (&[f32], &[f32], &[Distribution], &[&str]) = if quick {
        (&[0.3, 1.0], &[30.0, 60.0], &[Distribution::Ggx], &["one"])
    } else {
        (&[0.1, 0.3, 0.6, 1.0], &[0.0, 30.0, 60.0, 80.0], &[Distribution::Ggx, Distribution::Beckmann], &["one", "Au"])
    };
    for &fresnel in fresnels {
        for &distribution in dists {
            for &a in alphas {
                for &t in thetas {
                    // Mirror direction, normal, and off the plane of incidence.
                    for wo in
                        [(t.max(5.0), 180.0), (0.0, 0.0), (45.0, 90.0)].into_iter().take(if quick { 1 } else { 3 })
                    {
                        v.push(Config { distribution, alpha: (a, a), theta_i: t, wo, fresnel });
                    }
                }
            }
        }
        // The anisotropic case.
        for &t in thetas {
            v.push(Config {
                distribution: Distribution::Ggx,
                alpha: (0.2, 0.9),
                theta_i: t,
                wo: (t.max(5.0), 180.0),
                fresnel,
            });
        }
    }
    v
}

/// Mean, variance of one eval (channel mean), the variance's relative standard error, and
/// seconds per eval (the median over the timed chunks, see [`median`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Measure {
    pub mean: f64,
    pub variance: f64,
    /// Relative standard error of `variance`: `sqrt((m4 / var^2 - (n - 3) / (n - 1)) / n)`.
    pub variance_rse: f64,
    pub seconds: f64,
}

/// Running sums of one variant: power sums of the value (shifted by the first value, so
/// that near-constant estimators keep their digits) and the time per evaluation of each
/// timed chunk.
#[derive(Clone, Default)]
struct Sums {
    n: u64,
    shift: f64,
    s: [f64; 4],
    chunk_seconds: Vec<f64>,
}

impl Sums {
    fn add(&mut self, v: f64) {
        if self.n == 0 {
            self.shift = v;
        }
        self.n += 1;
        let d = v - self.shift;
        let d2 = d * d;
        self.s[0] += d;
        self.s[1] += d2;
        self.s[2] += d2 * d;
        self.s[3] += d2 * d2;
    }

    fn measure(&self) -> Measure {
        let n = self.n.max(2) as f64;
        let [m1, r2, r3, r4] = self.s.map(|x| x / n);
        let var_b = (r2 - m1 * m1).max(0.0);
        // Central fourth moment from the raw (shifted) ones.
        let m4 = (r4 - 4.0 * m1 * r3 + 6.0 * m1 * m1 * r2 - 3.0 * m1.powi(4)).max(0.0);
        let variance = var_b * n / (n - 1.0);
        let variance_rse = if var_b > 0.0 {
            ((m4 / (var_b * var_b) - (n - 3.0) / (n - 1.0)).max(0.0) / n).sqrt()
        } else {
            f64::INFINITY
        };
        Measure { mean: self.shift + m1, variance, variance_rse, seconds: median(&self.chunk_seconds) }
    }
}

/// Evaluations per timed chunk: long enough for the clock, short enough to interleave.
const CHUNK: u64 = 1000;

/// The median of `values` (0 for none). The time per evaluation is the median over the
/// chunks: a chunk sums a thousand evaluations, so its time is close to normal and its
/// median is its mean, except that another process taking the core adds one-sided
/// outliers (one configuration measured 1.36x slower than its twin estimator that way),
/// which the median ignores and the mean does not.
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Measures `models` at one direction pair, `n` evaluations each, interleaved by chunks.
pub fn measure_interleaved(models: &[Box<dyn Bsdf>], wi: Vec3, wo: Vec3, n: u64, seeds: &[u64]) -> Vec<Measure> {
    let mut rngs: Vec<_> = seeds.iter().map(|s| stream(*s, 0)).collect();
    let mut sums = vec![Sums::default(); models.len()];
    let mut done = 0;
    while done < n {
        let chunk = CHUNK.min(n - done);
        for ((m, rng), acc) in models.iter().zip(&mut rngs).zip(&mut sums) {
            let t = Instant::now();
            for _ in 0..chunk {
                acc.add(multibounce::spectrum::mean(m.eval(wi, wo, rng)) as f64);
            }
            acc.chunk_seconds.push(t.elapsed().as_secs_f64() / chunk as f64);
        }
        done += chunk;
    }
    sums.iter().map(Sums::measure).collect()
}

/// One row: a configuration and every variant's measure, plus the reference.
pub struct Row {
    pub config: Config,
    pub reference: Measure,
    pub reference_n: u64,
    pub variants: Vec<Measure>,
    /// See [`trusted`].
    pub trusted: bool,
}

/// Runs the panel.
pub fn run_panel(args: &EfficiencyArgs) -> Result<Vec<Row>, String> {
    let n = if args.quick { args.samples.min(400) } else { args.samples };
    let configs = panel(args.quick);
    let bar = crate::estimate::progress(configs.len() as u64, "efficiency");
    let rows: Result<Vec<Row>, String> = configs
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let mf = Microfacet::new(c.distribution, c.alpha.0, c.alpha.1).map_err(|e| e.to_string())?;
            let fresnel: Fresnel = c.fresnel.parse().map_err(|e: multibounce::ParamError| e.to_string())?;
            let params = Params::new(mf, fresnel);
            let wi = multibounce::direction_deg(c.theta_i, 0.0);
            let wo = multibounce::direction_deg(c.wo.0, c.wo.1);
            let reference =
                measure_interleaved(&[VARIANTS[0].build(params)?], wi, wo, 16 * n, &[args.seed ^ 0xfeed ^ i as u64])[0];
            let models = VARIANTS.iter().map(|v| v.build(params)).collect::<Result<Vec<_>, String>>()?;
            // Common random numbers: every variant of a configuration draws the same stream,
            // so that estimators walking the same paths (`cui2023` and `bitterli2022` with
            // one estimator) differ by what they compute, not by their samples.
            let seeds = vec![args.seed + i as u64; models.len()];
            let variants = measure_interleaved(&models, wi, wo, n, &seeds);
            bar.inc(1);
            let trusted = args.quick || well_measured(&variants);
            Ok(Row { config: *c, reference, reference_n: 16 * n, variants, trusted })
        })
        .collect();
    bar.finish_and_clear();
    rows
}

/// Largest relative standard error of a variance that a trusted row may have.
pub const MAX_VARIANCE_RSE: f64 = 0.25;

/// Whether variances are measured well enough to compare (see the module docs).
fn well_measured(variants: &[Measure]) -> bool {
    let known = variants.iter().all(|m| m.variance_rse <= MAX_VARIANCE_RSE);
    let random = variants.iter().any(|m| m.variance >= 1e-6 * m.mean * m.mean && m.variance > 0.0);
    known && random
}

/// Whether a row counts in the summaries: well measured, or any row in `--quick` mode
/// (a smoke test whose few evaluations measure nothing well).
pub fn trusted(row: &Row) -> bool {
    row.trusted
}

/// Efficiency of variant `v` relative to `heitz2016` (variant 0) in one row.
pub fn relative_efficiency(row: &Row, v: usize) -> Option<f64> {
    let (h, x) = (&row.variants[0], &row.variants[v]);
    let r = (h.variance * h.seconds) / (x.variance * x.seconds);
    (r.is_finite() && r > 0.0).then_some(r)
}

/// Bias z-score of variant `v` against the reference.
pub fn bias_z(row: &Row, v: usize, n: u64) -> f64 {
    let x = &row.variants[v];
    let se = (x.variance / n as f64 + row.reference.variance / row.reference_n as f64).sqrt();
    if se > 0.0 { (x.mean - row.reference.mean) / se } else { 0.0 }
}

/// Geometric mean (NaN for none).
fn geometric_mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, c), e| (s + e.ln(), c + 1));
    if count == 0 { f64::NAN } else { (sum / count as f64).exp() }
}

/// Whether a configuration belongs to a group.
pub type Group = Box<dyn Fn(&Config) -> bool>;

/// The configuration groups the goals are stated for: each roughness, each distribution,
/// normal and grazing incidence, and the whole panel.
pub fn groups() -> Vec<(String, Group)> {
    let mut g: Vec<(String, Group)> = vec![("all".into(), Box::new(|_| true))];
    for a in [0.1f32, 0.3, 0.6, 1.0] {
        g.push((format!("alpha {a}"), Box::new(move |c| c.alpha == (a, a))));
    }
    g.push(("alpha 0.2 x 0.9".into(), Box::new(|c| c.alpha.0 != c.alpha.1)));
    g.push(("GGX".into(), Box::new(|c| c.distribution == Distribution::Ggx)));
    g.push(("Beckmann".into(), Box::new(|c| c.distribution == Distribution::Beckmann)));
    g.push(("normal incidence".into(), Box::new(|c| c.theta_i == 0.0)));
    g.push(("grazing (80 degrees)".into(), Box::new(|c| c.theta_i == 80.0)));
    g
}

/// Markdown table: geometric-mean efficiency relative to heitz2016 of every variant in
/// every group, over the trusted configurations, with their count.
pub fn group_table(rows: &[Row]) -> String {
    let mut s = String::from("| group | trusted configs |");
    for v in VARIANTS.iter().skip(1) {
        let label = v.label;
        let _ = write!(s, " {label} |");
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(VARIANTS.len() - 1));
    s.push('\n');
    for (name, pick) in groups() {
        let sel: Vec<&Row> = rows.iter().filter(|r| pick(&r.config)).collect();
        let ok: Vec<&Row> = sel.iter().copied().filter(|r| trusted(r)).collect();
        if sel.is_empty() {
            continue;
        }
        let _ = write!(s, "| {name} | {} of {} |", ok.len(), sel.len());
        for v in 1..VARIANTS.len() {
            let _ = write!(s, " {:.2}x |", geometric_mean(ok.iter().filter_map(|r| relative_efficiency(r, v))));
        }
        s.push('\n');
    }
    s
}

/// The pairs of variants that walk the same paths with the same weights and differ only in
/// their path term: `cui2023`'s exact segment term against `bitterli2022`'s f32
/// hyperexponential.
pub const SAME_PATHS: [(&str, &str); 2] = [("cui2023 mis", "bitterli2022 mis"), ("cui2023 pt", "bitterli2022 pt")];

/// Markdown table: for each pair of [`SAME_PATHS`] and each group, the geometric means over
/// the trusted configurations of the variance ratio, the time ratio and the efficiency
/// ratio of the first to the second. With common random numbers the two variances differ
/// only by the arithmetic, so the efficiency ratio is in effect the inverse time ratio.
pub fn same_paths_table(rows: &[Row]) -> String {
    let index = |label: &str| VARIANTS.iter().position(|v| v.label == label);
    let mut s =
        String::from("| group | pair | variance ratio | time ratio | efficiency ratio |\n|---|---|---|---|---|\n");
    for (name, pick) in groups() {
        let ok: Vec<&Row> = rows.iter().filter(|r| pick(&r.config) && trusted(r)).collect();
        if ok.is_empty() {
            continue;
        }
        for (a, b) in SAME_PATHS {
            let (Some(ia), Some(ib)) = (index(a), index(b)) else { continue };
            let ratio = |f: &dyn Fn(&Measure) -> f64| {
                geometric_mean(
                    ok.iter().map(|r| f(&r.variants[ia]) / f(&r.variants[ib])).filter(|x| x.is_finite() && *x > 0.0),
                )
            };
            let (var, time) = (ratio(&|m| m.variance), ratio(&|m| m.seconds));
            if var.is_finite() && time.is_finite() {
                let _ = writeln!(s, "| {name} | {a} / {b} | {var:.4} | {time:.4} | {:.4}x |", 1.0 / (var * time));
            }
        }
    }
    s
}

/// Summary per variant: geometric-mean efficiency relative to heitz2016, the largest
/// |bias z|, the mean relative bias, and how many configurations had |z| > 5.
pub fn summarise(rows: &[Row], n: u64) -> Vec<(String, f64, f64, f64, usize)> {
    VARIANTS
        .iter()
        .enumerate()
        .map(|(v, variant)| {
            let label = variant.label;
            let geo = geometric_mean(rows.iter().filter(|r| trusted(r)).filter_map(|r| relative_efficiency(r, v)));
            let zs: Vec<f64> = rows.iter().map(|r| bias_z(r, v, n)).collect();
            let max_z = zs.iter().fold(0.0f64, |a, z| a.max(z.abs()));
            let rel: Vec<f64> = rows
                .iter()
                .filter(|r| r.reference.mean > 1e-6)
                .map(|r| (r.variants[v].mean - r.reference.mean) / r.reference.mean)
                .collect();
            let mean_rel = rel.iter().sum::<f64>() / rel.len().max(1) as f64;
            (label.to_string(), geo, max_z, mean_rel, zs.iter().filter(|z| z.abs() > 5.0).count())
        })
        .collect()
}

/// The Markdown summary table.
pub fn summary_table(rows: &[Row], n: u64) -> String {
    let mut s = String::from(
        "| model | efficiency vs heitz2016 (geometric mean, trusted configs) | mean relative bias | configs with abs(z) > 5 | max abs(z) |\n|---|---|---|---|---|\n",
    );
    for (label, geo, max_z, mean_rel, over) in summarise(rows, n) {
        let _ = writeln!(s, "| {label} | {geo:.2}x | {mean_rel:+.4} | {over} of {} | {max_z:.1} |", rows.len());
    }
    s
}

pub fn write_outputs(args: &EfficiencyArgs, rows: &[Row], n: u64) -> Result<(), String> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let mut csv = String::from(
        "distribution,alpha_x,alpha_y,theta_i,theta_o,phi_o,fresnel,model,f,variance,variance_rse,seconds_per_eval,efficiency_vs_heitz2016,trusted,bias_z,reference_f\n",
    );
    let mut js = Vec::new();
    for r in rows {
        let c = &r.config;
        for (v, variant) in VARIANTS.iter().enumerate() {
            let label = variant.label;
            let x = &r.variants[v];
            let eff = relative_efficiency(r, v).unwrap_or(f64::NAN);
            let z = bias_z(r, v, n);
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{label},{:.6e},{:.6e},{:.3},{:.6e},{eff:.4},{},{z:.2},{:.6e}",
                c.distribution.name(),
                c.alpha.0,
                c.alpha.1,
                c.theta_i,
                c.wo.0,
                c.wo.1,
                c.fresnel,
                x.mean,
                x.variance,
                x.variance_rse,
                x.seconds,
                r.trusted,
                r.reference.mean
            );
            js.push(json!({"distribution": c.distribution.name(), "alpha": [c.alpha.0, c.alpha.1], "theta_i": c.theta_i, "wo": [c.wo.0, c.wo.1],
                "fresnel": c.fresnel, "model": label, "f": x.mean, "variance": x.variance, "variance_rse": x.variance_rse,
                "seconds_per_eval": x.seconds, "efficiency_vs_heitz2016": eff, "trusted": r.trusted, "bias_z": z, "reference_f": r.reference.mean}));
        }
    }
    crate::atomic_write(&args.out.join("efficiency.csv"), csv.as_bytes())?;
    crate::atomic_write(&args.out.join("efficiency.json"), serde_json::Value::Array(js).to_string().as_bytes())?;
    // Plots: against roughness (GGX, F = one, theta_i 60 or the largest, mirror wo) and
    // against the incident angle (alpha 0.6 or the largest).
    let pick = |r: &Row, t: f32| {
        r.config.distribution == Distribution::Ggx
            && r.config.fresnel == "one"
            && r.config.alpha.0 == r.config.alpha.1
            && r.config.theta_i == t
            && r.config.wo.1 == 180.0
    };
    let t_plot = 60.0;
    let a_plot = if args.quick { 1.0 } else { 0.6 };
    let by_alpha: Vec<&Row> = rows.iter().filter(|r| pick(r, t_plot)).collect();
    let by_theta: Vec<&Row> = rows.iter().filter(|r| pick(r, r.config.theta_i) && r.config.alpha.0 == a_plot).collect();
    let series = |sel: &[&Row], x: &dyn Fn(&Row) -> f32, y: &dyn Fn(&Row, usize) -> f64| -> Vec<Series> {
        VARIANTS
            .iter()
            .enumerate()
            .map(|(v, variant)| Series {
                name: variant.label.to_string(),
                points: sel.iter().map(|r| (x(r), y(r, v) as f32)).collect(),
            })
            .collect()
    };
    let inv_eff = |r: &Row, v: usize| relative_efficiency(r, v).map_or(f64::NAN, |e| 1.0 / e);
    let value = |r: &Row, v: usize| r.variants[v].mean;
    let alpha = |r: &Row| r.config.alpha.0;
    let theta = |r: &Row| r.config.theta_i;
    line_chart(
        &args.out.join("value_vs_alpha.png"),
        &format!("f(wi, mirror wo), GGX, F = 1, theta_i {t_plot}"),
        "alpha",
        "f",
        &series(&by_alpha, &alpha, &value),
        false,
    )?;
    line_chart(
        &args.out.join("inverse_efficiency_vs_alpha.png"),
        &format!("variance x time relative to heitz2016, theta_i {t_plot}"),
        "alpha",
        "variance x time / heitz2016's",
        &series(&by_alpha, &alpha, &inv_eff),
        true,
    )?;
    line_chart(
        &args.out.join("inverse_efficiency_vs_theta.png"),
        &format!("variance x time relative to heitz2016, alpha {a_plot}"),
        "theta_i (degrees)",
        "variance x time / heitz2016's",
        &series(&by_theta, &theta, &inv_eff),
        true,
    )?;
    Ok(())
}

pub fn run(args: EfficiencyArgs) -> Result<(), String> {
    multibounce_cli::output::prepare_folder(&args.out)?;
    let n = if args.quick { args.samples.min(400) } else { args.samples };
    let rows = run_panel(&args)?;
    write_outputs(&args, &rows, n)?;
    print!("{}", summary_table(&rows, n));
    println!();
    print!("{}", group_table(&rows));
    println!();
    print!("{}", same_paths_table(&rows));
    println!(
        "\n{} configurations, {n} evals each (reference: heitz2016, {} evals); wrote {}",
        rows.len(),
        16 * n,
        args.out.display()
    );
    let any_trusted = rows.iter().any(trusted);
    for (label, geo, ..) in summarise(&rows, n) {
        if any_trusted && !geo.is_finite() {
            return Err(format!("{label}: efficiency is not finite"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::models::{Estimator, ModelKind, Options, build};

    #[test]
    fn median_of_odd_even_and_no_values() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0, 1.0, 1e9]), 5.0, "one outlier does not move it");
        assert_eq!(median(&[]), 0.0);
    }

    /// The premise of [`same_paths_table`]: with one stream, `cui2023` and `bitterli2022`
    /// with the same estimator walk the same paths, so their means and variances agree to
    /// the f32 arithmetic of their path terms (a few 1e-7 per evaluation; 1e-4 asked,
    /// 8e-6 measured), where on independent streams the variances differ by their own
    /// estimation noise: a model that drew one more or one fewer number from the stream
    /// fails this. The control asks the two-stream difference to exceed a tenth of the
    /// variances' combined relative standard error (measured: 6-7 % apart, at 3-4 %).
    #[test]
    fn cui2023_and_bitterli2022_walk_the_same_paths_on_one_stream() {
        let mf = Microfacet::isotropic(Distribution::Ggx, 0.5).unwrap();
        let params = Params::new(mf, Fresnel::preset("Au").unwrap());
        let (wi, wo) = (multibounce::direction_deg(60.0, 0.0), multibounce::direction_deg(45.0, 90.0));
        for estimator in [Estimator::Mis, Estimator::Pt] {
            let options = Options { estimator: Some(estimator), ..Options::default() };
            let models = [
                build(ModelKind::Cui2023, params, options).unwrap(),
                build(ModelKind::Bitterli2022, params, options).unwrap(),
            ];
            let same = measure_interleaved(&models, wi, wo, 20_000, &[5, 5]);
            let apart = measure_interleaved(&models, wi, wo, 20_000, &[5, 6]);
            let rel = |a: f64, b: f64| (a / b - 1.0).abs();
            assert!(rel(same[0].mean, same[1].mean) < 1e-4, "{estimator:?}: {same:?}");
            assert!(rel(same[0].variance, same[1].variance) < 1e-4, "{estimator:?}: {same:?}");
            // The control: on two streams the variances differ by their estimation noise.
            let noise = apart[0].variance_rse.hypot(apart[1].variance_rse);
            assert!(rel(apart[0].variance, apart[1].variance) > 0.1 * noise, "{estimator:?}: {apart:?}");
            assert!(0.1 * noise > 1e-3, "{estimator:?}: the control cannot tell the streams apart: {apart:?}");
        }
    }
}
