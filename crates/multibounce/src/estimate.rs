//! Monte Carlo estimates of a BSDF: accumulators with standard errors, and the directional
//! albedo and eval split by bounce count (by `sample()` and by `eval()`), as the command
//! line's `albedo`, `eval` and `compare` and the Python package compute them. They
//! allocate (per-order tables) and are not part of any per-sample path.

use crate::bsdf::Bsdf;
use crate::sampling::{Stream, uniform};
use crate::spectrum::{Rgb, mean};
use glam::{DVec3, Vec3};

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

    /// Counts one sample's total; returns it in f64 and its channel mean.
    fn add_total(&mut self, total: Rgb) -> (DVec3, f64) {
        let t = total.as_dvec3();
        self.n += 1;
        self.sum += t;
        self.sum_sq += t * t;
        let m = mean(total) as f64;
        self.sum_mean_sq += m * m;
        (t, m)
    }

    /// Adds one sample: its total and its per-order parts (`orders` may be shorter).
    pub fn add(&mut self, total: Rgb, orders: &[Rgb]) {
        self.add_total(total);
        for (i, o) in orders.iter().enumerate().take(self.order_sum.len()) {
            let o = o.as_dvec3();
            self.order_sum[i] += o;
            let m = (o.x + o.y + o.z) / 3.0;
            self.order_mean_sq[i] += m * m;
        }
    }

    /// Adds a sample that lies entirely in one bounce count `k` (1-based).
    pub fn add_single_order(&mut self, total: Rgb, k: u32) {
        let (t, m) = self.add_total(total);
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
            rgb: Rgb::from_vec3(m.as_vec3()),
            rgb_stderr: Rgb::new(
                se(self.sum.x, self.sum_sq.x) as f32,
                se(self.sum.y, self.sum_sq.y) as f32,
                se(self.sum.z, self.sum_sq.z) as f32,
            ),
            value: total_mean / n,
            stderr: se(total_mean, self.sum_mean_sq),
            order_rgb: self.order_sum.iter().map(|s| Rgb::from_vec3((*s / n).as_vec3())).collect(),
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
/// by the sampled paths' bounce counts, accumulated into `acc`. A transmissive BSDF is
/// sampled in importance transport, so that its albedo is the share of energy reflected
/// or transmitted (radiance would divide a refraction by `eta^2`).
pub fn albedo_into(brdf: &dyn Bsdf, wi: Vec3, samples: u64, rng: &mut Stream, acc: &mut Accumulator) {
    let mode = albedo_mode(brdf);
    for _ in 0..samples {
        let u = crate::bsdf::SampleValues::draw(rng);
        match brdf.sample_with(wi, u, mode, rng) {
            Some(s) => acc.add_single_order(s.weight, s.bounces),
            None => acc.add_zero(),
        }
    }
}

/// The directional albedo of `samples` samples with its split by where the sampled
/// direction leaves: `[total, reflected, transmitted]`, `reflected` the samples on `wi`'s
/// side, `transmitted` those on the other (each sample counted as zero in the other), so
/// that their means add up to the total's. A reflection-only BSDF is sampled once into the
/// total, which is also its reflection (the same stream use and sums as [`albedo_into`]).
#[must_use]
pub fn albedo_split(brdf: &dyn Bsdf, wi: Vec3, samples: u64, orders: usize, rng: &mut Stream) -> [Accumulator; 3] {
    let mut total = Accumulator::new(orders);
    let mut transmitted = Accumulator::new(orders);
    if !brdf.flags().contains(crate::bsdf::BsdfFlags::TRANSMISSION) {
        albedo_into(brdf, wi, samples, rng, &mut total);
        transmitted.n = total.n;
        return [total.clone(), total, transmitted];
    }
    let mut reflected = Accumulator::new(orders);
    let mode = albedo_mode(brdf);
    for _ in 0..samples {
        let u = crate::bsdf::SampleValues::draw(rng);
        match brdf.sample_with(wi, u, mode, rng) {
            Some(s) => {
                total.add_single_order(s.weight, s.bounces);
                let (hit, miss) = if (s.wo.z > 0.0) == (wi.z > 0.0) {
                    (&mut reflected, &mut transmitted)
                } else {
                    (&mut transmitted, &mut reflected)
                };
                hit.add_single_order(s.weight, s.bounces);
                miss.add_zero();
            }
            None => {
                total.add_zero();
                reflected.add_zero();
                transmitted.add_zero();
            }
        }
    }
    [total, reflected, transmitted]
}

/// The transport mode in which an albedo is the energy share: importance for a
/// transmissive BSDF, radiance (the same for reflection) otherwise.
#[must_use]
pub fn albedo_mode(brdf: &dyn Bsdf) -> crate::bsdf::TransportMode {
    if brdf.flags().contains(crate::bsdf::BsdfFlags::TRANSMISSION) {
        crate::bsdf::TransportMode::Importance
    } else {
        crate::bsdf::TransportMode::Radiance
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
