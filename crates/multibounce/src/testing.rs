//! Statistical harnesses shared by the tests and the CLI: Monte Carlo accumulators with
//! standard errors, albedo and eval estimates split by bounce count, quadratures, the
//! chi-square tests of sampling, and the independent depth Monte Carlo of the segment term.
//!
//! These allocate (histograms, per-order tables) and are not part of any per-sample path.

use crate::bsdf::Bsdf;
use crate::sampling::{Stream, uniform};
use crate::spectrum::{Rgb, mean};
use glam::{DVec3, Vec3};
use rand_core::Rng;
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Running sums of an RGB Monte Carlo estimator, total and per bounce count.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator {
    pub n: u64,
    sum: DVec3,
    sum_sq: DVec3,
    sum_mean_sq: f64,
    order_sum: Vec<DVec3>,
    order_mean_sq: Vec<f64>,
}

/// A finished estimate: means and standard errors of the mean.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub samples: u64,
    /// Mean per channel.
    pub rgb: Rgb,
    /// Standard error per channel.
    pub rgb_stderr: Rgb,
    /// Mean of the channel mean, and its standard error.
    pub value: f64,
    pub stderr: f64,
    /// Per bounce count (index 0 = one bounce): mean RGB, and stderr of the channel mean.
    pub order_rgb: Vec<Rgb>,
    pub order_value: Vec<f64>,
    pub order_stderr: Vec<f64>,
}

impl Accumulator {
    /// An empty accumulator that splits `orders` bounce counts.
    #[must_use]
    pub fn new(orders: usize) -> Self {
        Self {
            n: 0,
            sum: DVec3::ZERO,
            sum_sq: DVec3::ZERO,
            sum_mean_sq: 0.0,
            order_sum: vec![DVec3::ZERO; orders],
            order_mean_sq: vec![0.0; orders],
        }
    }

    /// Adds one sample: its total and its per-order parts (`orders` may be shorter).
    pub fn add(&mut self, total: Rgb, orders: &[Rgb]) {
        let t = total.as_dvec3();
        self.n += 1;
        self.sum += t;
        self.sum_sq += t * t;
        let m = mean(total) as f64;
        self.sum_mean_sq += m * m;
        for (i, o) in orders.iter().enumerate().take(self.order_sum.len()) {
            let o = o.as_dvec3();
            self.order_sum[i] += o;
            let m = (o.x + o.y + o.z) / 3.0;
            self.order_mean_sq[i] += m * m;
        }
    }

    /// Adds a sample that lies entirely in one bounce count `k` (1-based).
    pub fn add_single_order(&mut self, total: Rgb, k: u32) {
        let t = total.as_dvec3();
        self.n += 1;
        self.sum += t;
        self.sum_sq += t * t;
        let m = mean(total) as f64;
        self.sum_mean_sq += m * m;
        if let Some(i) = (k as usize).checked_sub(1).filter(|i| *i < self.order_sum.len()) {
            self.order_sum[i] += t;
            self.order_mean_sq[i] += m * m;
        }
    }

    /// Adds a sample of value zero (an absorbed or missing sample).
    pub fn add_zero(&mut self) {
        self.n += 1;
    }

    /// Merges another accumulator (sums add, so merging fixed chunks in a fixed order gives
    /// the same result whatever the thread count).
    pub fn merge(&mut self, other: &Self) {
        self.n += other.n;
        self.sum += other.sum;
        self.sum_sq += other.sum_sq;
        self.sum_mean_sq += other.sum_mean_sq;
        for (a, b) in self.order_sum.iter_mut().zip(&other.order_sum) {
            *a += *b;
        }
        for (a, b) in self.order_mean_sq.iter_mut().zip(&other.order_mean_sq) {
            *a += *b;
        }
    }

    /// Means and standard errors so far.
    #[must_use]
    pub fn estimate(&self) -> Estimate {
        let n = self.n.max(1) as f64;
        let se = |sum: f64, sq: f64| ((sq / n - (sum / n).powi(2)).max(0.0) / (n - 1.0).max(1.0)).sqrt();
        let m = self.sum / n;
        let total_mean = (self.sum.x + self.sum.y + self.sum.z) / 3.0;
        Estimate {
            samples: self.n,
            rgb: m.as_vec3(),
            rgb_stderr: Vec3::new(
                se(self.sum.x, self.sum_sq.x) as f32,
                se(self.sum.y, self.sum_sq.y) as f32,
                se(self.sum.z, self.sum_sq.z) as f32,
            ),
            value: total_mean / n,
            stderr: se(total_mean, self.sum_mean_sq),
            order_rgb: self.order_sum.iter().map(|s| (*s / n).as_vec3()).collect(),
            order_value: self.order_sum.iter().map(|s| (s.x + s.y + s.z) / 3.0 / n).collect(),
            order_stderr: self
                .order_sum
                .iter()
                .zip(&self.order_mean_sq)
                .map(|(s, sq)| se((s.x + s.y + s.z) / 3.0, *sq))
                .collect(),
        }
    }
}

/// Directional albedo `int f cos dwo` by the model's own `sample()` (mean weight), split
/// by the sampled paths' bounce counts, accumulated into `acc`.
pub fn albedo_into(brdf: &dyn Bsdf, wi: Vec3, samples: u64, rng: &mut Stream, acc: &mut Accumulator) {
    for _ in 0..samples {
        match brdf.sample_stream(wi, rng) {
            Some(s) => acc.add_single_order(s.weight, s.bounces),
            None => acc.add_zero(),
        }
    }
}

/// The mean of `samples` independent evaluations of `f(wi, wo)`, split by bounce count.
pub fn eval_into(brdf: &dyn Bsdf, wi: Vec3, wo: Vec3, samples: u64, rng: &mut Stream, acc: &mut Accumulator) {
    let mut orders = vec![Rgb::ZERO; acc.order_sum.len()];
    for _ in 0..samples {
        orders.iter_mut().for_each(|o| *o = Rgb::ZERO);
        let f = brdf.eval_orders(wi, wo, rng, &mut orders);
        acc.add(f, &orders);
    }
}

/// Convenience: albedo estimate with `orders` bounce counts split.
#[must_use]
pub fn albedo(brdf: &dyn Bsdf, wi: Vec3, samples: u64, orders: usize, rng: &mut Stream) -> Estimate {
    let mut acc = Accumulator::new(orders);
    albedo_into(brdf, wi, samples, rng, &mut acc);
    acc.estimate()
}

/// Convenience: eval estimate with `orders` bounce counts split.
#[must_use]
pub fn eval_mean(brdf: &dyn Bsdf, wi: Vec3, wo: Vec3, samples: u64, orders: usize, rng: &mut Stream) -> Estimate {
    let mut acc = Accumulator::new(orders);
    eval_into(brdf, wi, wo, samples, rng, &mut acc);
    acc.estimate()
}

/// A grid over the upper hemisphere in `(cos theta, phi)`: cells of equal solid angle.
#[derive(Clone, Copy, Debug)]
pub struct HemisphereGrid {
    pub n_cos: usize,
    pub n_phi: usize,
}

impl HemisphereGrid {
    /// Number of cells.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n_cos * self.n_phi
    }

    /// Whether the grid has no cells.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Solid angle of one cell.
    #[must_use]
    pub fn cell_solid_angle(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.len() as f64
    }

    /// The cell of an upward direction.
    #[must_use]
    pub fn cell(&self, w: Vec3) -> Option<usize> {
        if !(w.z > 0.0) {
            return None;
        }
        let c = ((w.z.min(1.0) * self.n_cos as f32) as usize).min(self.n_cos - 1);
        let phi = w.y.atan2(w.x).rem_euclid(std::f32::consts::TAU);
        let p = ((phi / std::f32::consts::TAU * self.n_phi as f32) as usize).min(self.n_phi - 1);
        Some(c * self.n_phi + p)
    }

    /// The direction at fractional position `(a, b)` in `[0,1)^2` inside cell `cell`.
    #[must_use]
    pub fn point(&self, cell: usize, a: f32, b: f32) -> Vec3 {
        let (c, p) = (cell / self.n_phi, cell % self.n_phi);
        let z = ((c as f32 + a) / self.n_cos as f32).clamp(1e-6, 1.0);
        let phi = (p as f32 + b) / self.n_phi as f32 * std::f32::consts::TAU;
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }
}

/// `int_cell g(w) dw` for every cell, by a `k x k` midpoint rule per cell.
#[must_use]
pub fn integrate_cells(grid: HemisphereGrid, k: usize, mut g: impl FnMut(Vec3) -> f64) -> Vec<f64> {
    let dw = grid.cell_solid_angle() / (k * k) as f64;
    (0..grid.len())
        .map(|cell| {
            let mut s = 0.0;
            for i in 0..k {
                for j in 0..k {
                    s += g(grid.point(cell, (i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32));
                }
            }
            s * dw
        })
        .collect()
}

/// Outcome of a chi-square test.
#[derive(Clone, Debug, PartialEq)]
pub struct Chi2 {
    pub statistic: f64,
    pub dof: usize,
    /// Probability of a statistic at least this large if the two sides agree.
    pub p_value: f64,
}

fn chi2_result(statistic: f64, dof: usize) -> Chi2 {
    let p_value = ChiSquared::new(dof.max(1) as f64).map(|c| c.sf(statistic)).unwrap_or(0.0);
    Chi2 { statistic, dof, p_value }
}

/// Pearson chi-square of `sample()` directions against `pdf()` integrated over a grid
/// (for models that sample their own pdf exactly). Cells with expected count below 5 are
/// pooled into one.
#[must_use]
pub fn chi2_sample_vs_pdf(brdf: &dyn Bsdf, wi: Vec3, grid: HemisphereGrid, samples: u64, rng: &mut Stream) -> Chi2 {
    let mut observed = vec![0.0f64; grid.len()];
    for _ in 0..samples {
        if let Some(cell) = brdf.sample_stream(wi, rng).and_then(|s| grid.cell(s.wo)) {
            observed[cell] += 1.0;
        }
    }
    let expected: Vec<f64> =
        integrate_cells(grid, 12, |w| brdf.pdf(wi, w) as f64).into_iter().map(|p| p * samples as f64).collect();
    let (mut stat, mut dof) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (o, e) in observed.iter().zip(&expected) {
        if *e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            stat += (o - e).powi(2) / e;
            dof += 1;
        }
    }
    if pool_e >= 5.0 {
        stat += (pool_o - pool_e).powi(2) / pool_e;
        dof += 1;
    } else if pool_o > 10.0 + 5.0 * pool_e {
        stat += pool_o; // samples where the pdf says almost none
    }
    chi2_result(stat, dof.saturating_sub(1))
}

/// Chi-square of the *weighted* histogram of `sample()` (mean weight per cell, an estimate
/// of `int_cell f cos`) against `int_cell f cos` from `eval()` (stratified Monte Carlo with
/// `evals_per_cell` jittered points). Each cell's difference is divided by its combined
/// standard error, so this works for stochastic eval and sample alike. Cells where both
/// sides have (numerically) no variance are skipped.
#[must_use]
pub fn chi2_weighted_sample_vs_eval(
    brdf: &dyn Bsdf,
    wi: Vec3,
    grid: HemisphereGrid,
    samples: u64,
    evals_per_cell: usize,
    rng: &mut Stream,
) -> Chi2 {
    let cells = grid.len();
    let (mut h, mut h2) = (vec![0.0f64; cells], vec![0.0f64; cells]);
    for _ in 0..samples {
        if let Some(s) = brdf.sample_stream(wi, rng)
            && let Some(cell) = grid.cell(s.wo)
        {
            let w = mean(s.weight) as f64;
            h[cell] += w;
            h2[cell] += w * w;
        }
    }
    let n = samples as f64;
    let dw = grid.cell_solid_angle();
    let side = (evals_per_cell as f64).sqrt().ceil() as usize;
    let m = (side * side) as f64;
    let (mut stat, mut dof) = (0.0, 0usize);
    for cell in 0..cells {
        let (mut e, mut e2) = (0.0f64, 0.0f64);
        for i in 0..side {
            for j in 0..side {
                let a = (i as f32 + uniform(rng)) / side as f32;
                let b = (j as f32 + uniform(rng)) / side as f32;
                let w = grid.point(cell, a, b);
                let v = mean(brdf.eval(wi, w, rng)) as f64 * w.z as f64 * dw;
                e += v;
                e2 += v * v;
            }
        }
        let (e_mean, e_var) = (e / m, (e2 / m - (e / m).powi(2)).max(0.0) / (m - 1.0));
        let (h_mean, h_var) = (h[cell] / n, (h2[cell] / n - (h[cell] / n).powi(2)).max(0.0) / (n - 1.0));
        let var = e_var + h_var;
        if var > 1e-18 {
            stat += (h_mean - e_mean).powi(2) / var;
            dof += 1;
        }
    }
    chi2_result(stat, dof)
}

/// The independent ground truth of the segment term (MODEL.md section 5): directions held
/// fixed (signed Lambdas `lambdas`, exit `lambda_o`), depths sampled segment by segment, in
/// f64. A downward segment's length is drawn from `Exp(|Lambda|)` (weight `1/|Lambda|`); an
/// upward one from depth `tau` is drawn from `Exp(Lambda)` *truncated* to `[0, tau]` (weight
/// `(1 - exp(-Lambda tau)) / Lambda`), which is the rejection of segments crossing `tau = 0`
/// done analytically, so that nearly vertical upward directions (tiny rates) do not starve
/// the estimate. Each path scores `exp(-lambda_o tau_k)`. Returns `(mean, stderr)`.
#[must_use]
pub fn segment_term_monte_carlo(lambdas: &[f64], lambda_o: f64, samples: u64, rng: &mut Stream) -> (f64, f64) {
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..samples {
        let mut tau = 0.0f64;
        let mut w = 1.0f64;
        for &l in lambdas {
            // A 53-bit uniform in (0, 1).
            let u = ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0);
            if l < 0.0 {
                tau += -(u.ln()) / -l;
                w /= -l;
            } else {
                let mass = -(-l * tau).exp_m1(); // 1 - exp(-l tau)
                if mass <= 0.0 {
                    w = 0.0;
                    break;
                }
                let len = -(-u * mass).ln_1p() / l;
                tau = (tau - len).max(0.0);
                w *= mass / l;
            }
        }
        let v = w * (-lambda_o * tau).exp();
        s += v;
        s2 += v * v;
    }
    let n = samples as f64;
    let m = s / n;
    (m, ((s2 / n - m * m).max(0.0) / (n - 1.0)).sqrt())
}

/// Directional albedo of a deterministic model by a `(cos theta, phi)` midpoint quadrature
/// with `n x 2n` points (exact in the limit; accurate to ~1e-4 at n = 512 for alpha >= 0.1).
#[must_use]
pub fn albedo_quadrature(brdf: &dyn Bsdf, wi: Vec3, n: usize, rng: &mut Stream) -> Rgb {
    let grid = HemisphereGrid { n_cos: n, n_phi: 2 * n };
    let dw = grid.cell_solid_angle();
    let mut s = DVec3::ZERO;
    for cell in 0..grid.len() {
        let w = grid.point(cell, 0.5, 0.5);
        s += (brdf.eval(wi, w, rng) * w.z).as_dvec3() * dw;
    }
    s.as_vec3()
}

/// Fuzz body for the BRDF API: `data` picks a model, distribution, roughness, Fresnel and
/// two arbitrary vectors (any f32 bit patterns: NaN, infinities, subnormals, non-unit).
/// Construction may refuse the parameters; whatever is built must return finite,
/// non-negative values and never panic. Panics (the fuzzer's signal) on a violation.
pub fn fuzz_brdf(data: &[u8]) {
    use crate::models::{Estimator, ModelKind, Options, build};
    use crate::{Distribution, Fresnel, Microfacet, Params};
    if data.len() < 4 {
        return;
    }
    let f = |i: usize| {
        let b = [0, 1, 2, 3].map(|k| data.get(4 + 4 * i + k).copied().unwrap_or(0));
        f32::from_le_bytes(b)
    };
    let model = ModelKind::ALL[data[0] as usize % ModelKind::ALL.len()];
    let distribution = if data[1].is_multiple_of(2) { Distribution::Ggx } else { Distribution::Beckmann };
    let fresnel = match data[2] % 4 {
        0 => Fresnel::One,
        1 => Fresnel::preset(["Au", "Ag", "Cu", "Al", "Cr", "Fe", "Ti", "Ni"][data[3] as usize % 8])
            .unwrap_or(Fresnel::One),
        2 => Fresnel::schlick(Rgb::new(f(8), f(9), f(10))).unwrap_or(Fresnel::One),
        _ => Fresnel::conductor(Rgb::new(f(8), f(9), f(10)), Rgb::new(f(11), f(12), f(13))).unwrap_or(Fresnel::One),
    };
    let Ok(mf) = Microfacet::new(distribution, f(0), f(1)) else {
        return;
    };
    let Ok(params) = Params::new(mf, fresnel).with_max_bounces((data[3] as u32 % 32).max(1)) else {
        return;
    };
    let estimator = if data[1] & 2 == 0 { Estimator::Pt } else { Estimator::Bdpt };
    let options = Options { estimator: Some(estimator), ..Options::default() }.for_model(model);
    let Ok(m) = build(model, params, options) else {
        return;
    };
    let (wi, wo) = (Vec3::new(f(2), f(3), f(4)), Vec3::new(f(5), f(6), f(7)));
    let mut rng = crate::sampling::stream(u64::from(data[3]), 0);
    let ok = |c: Rgb| c.is_finite() && c.min_element() >= 0.0;
    for (a, b) in [(wi, wo), (wi.normalize_or_zero(), wo.normalize_or_zero())] {
        let v = m.eval(a, b, &mut rng);
        assert!(ok(v), "{model} eval({a}, {b}) = {v}");
        let p = m.pdf(a, b);
        assert!(p.is_finite() && p >= 0.0, "{model} pdf({a}, {b}) = {p}");
        if let Some(s) = m.sample_stream(a, &mut rng) {
            assert!(
                ok(s.weight) && s.pdf.is_finite() && s.pdf >= 0.0 && s.wo.is_finite(),
                "{model} sample({a}) = {s:?}"
            );
        }
    }
}

/// Directional albedo by **eval**: `int f cos dwo` as `E[pi f(wi, wo)]` with `wo`
/// cosine-distributed (mean of channels). Checks eval-side estimators (pt, bdpt) the way
/// [`albedo`] checks `sample()`. Returns `(mean, stderr)`.
#[must_use]
pub fn albedo_by_eval(brdf: &dyn Bsdf, wi: Vec3, samples: u64, rng: &mut Stream) -> (f64, f64) {
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..samples {
        let wo = crate::sampling::cosine_hemisphere(uniform(rng), uniform(rng));
        let v = mean(brdf.eval(wi, wo, rng)) as f64 * std::f64::consts::PI;
        s += v;
        s2 += v * v;
    }
    let n = samples as f64;
    (s / n, ((s2 / n - (s / n).powi(2)).max(0.0) / (n - 1.0)).sqrt())
}
