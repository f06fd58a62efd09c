//! `bitterli2022`: the position-free path integral of Bitterli and d'Eon, "A Position-Free
//! Path Integral for Homogeneous Slabs and Multiple Scattering on Smith Microfacets",
//! EGSR 2022, for conductors.
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `params` | | microfacet, Fresnel, bounce limit, roulette depth (as every model) |
//! | `estimator` | `Mis` | eval estimator, as `cui2023`'s |
//! | `sampler` | `Walk` | sampler, as `cui2023`'s |
//!
//! The same path space as `cui2023`, written as phase functions `f_p = v / |Lambda(d)|`
//! (VNDF sampling samples them exactly, leaving the Fresnel factor as the weight) times
//! the exit probability `p_exit(d0..dk)`, which they obtain by pre-integrating the depth
//! as a hyperexponential `sum_j a_j exp(-b_j tau)` (supplementary Eqs. 5 and 6): a downward
//! direction with rate `r` maps `a_j -> a_j r / (r - b_j)` and appends `a = -sum a_j`,
//! `b = r`; an upward one with rate `l` maps `a_j -> a_j l / (b_j + l)`; and
//! `p_exit = sum_j a_j / (b_j + Lambda(wo))`. In real arithmetic `p_exit = prod |Lambda|
//! * S` (supplementary Eq. 7), so the model is unbiased; in f32 the divisions by `r - b_j`
//! cancel catastrophically when two downward rates are close. This implementation keeps
//! the f32 arithmetic a renderer would use and **fails safe**: a `p_exit` that is not
//! finite or outside `[0, 1]` is dropped (the connection contributes 0) and counted, see
//! [`Bitterli2022::eval_checked`] and [`diagnose`]. Eval: unidirectional walk with a
//! connection at every vertex, as `cui2023`; sample: the random walk in optical depth by
//! default, or (`Sampler::Paper`) the VNDF walk with G1 exits weighted by `p_exit`.

use crate::bsdf::LocalModel;
use crate::bsdf::{
    BsdfFlags, BsdfSample, Params, Reflection, SampleValues, TransportMode, add_order, reflect_random, upward, vertex,
};
use crate::microfacet::Microfacet;
use crate::models::cui2023::lambert_pdf;
use crate::models::position_free::{
    Estimator, PathTerm, Sampler, eval_bdpt, eval_mis, exit_roulette, random_walk_sample, sample_walk,
};
use crate::sampling::{Stream, uniform};
use crate::segment::{MAX_BOUNCES, SMALL_CAP, SegmentTerm};
use crate::spectrum::Rgb;
use glam::Vec3;

/// The hyperexponential depth density of Bitterli and d'Eon, in f32.
#[derive(Clone, Debug)]
pub struct HyperExponential<const CAP: usize> {
    a: [f32; CAP],
    b: [f32; CAP],
    n: usize,
}

impl<const CAP: usize> HyperExponential<CAP> {
    /// The density of the first collision along `d0` (signed Lambda `lambda0 < 0`).
    #[must_use]
    pub fn new(lambda0: f32) -> Self {
        let mut h = Self { a: [0.0; CAP], b: [0.0; CAP], n: 1 };
        h.a[0] = lambda0.abs();
        h.b[0] = lambda0.abs();
        h
    }

    /// The density of the next collision after travelling along a direction of signed
    /// Lambda `lambda` (supplementary Eq. 6).
    pub fn push(&mut self, lambda: f32) {
        if lambda < 0.0 {
            if self.n >= CAP {
                self.a[..self.n].iter_mut().for_each(|a| *a = f32::NAN);
                return;
            }
            let r = -lambda;
            let mut sum = 0.0;
            for j in 0..self.n {
                self.a[j] *= r / (r - self.b[j]);
                sum += self.a[j];
            }
            self.a[self.n] = -sum;
            self.b[self.n] = r;
            self.n += 1;
        } else {
            for j in 0..self.n {
                self.a[j] *= lambda / (self.b[j] + lambda);
            }
        }
    }

    /// `p_exit` towards a direction of Lambda `lambda_o` (supplementary Eq. 5).
    #[must_use]
    pub fn exit(&self, lambda_o: f32) -> f32 {
        (0..self.n).map(|j| self.a[j] / (self.b[j] + lambda_o)).sum()
    }
}

/// Whether an f32 `p_exit` is usable (a probability).
#[inline]
fn sane(p: f32) -> bool {
    p.is_finite() && (-1e-6..=1.0 + 1e-3).contains(&p)
}

/// The Bitterli and d'Eon 2022 model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bitterli2022 {
    pub params: Params,
    /// [`Sampler::Walk`] (default): `sample()` is the random walk in optical depth, as for
    /// `cui2023`; [`Sampler::Paper`]: the position-free VNDF walk with G1 exits weighted by
    /// this model's `p_exit`. The eval walk ends by the exit roulette either way (Bitterli
    /// and d'Eon give no roulette rule; this is the one `cui2023` uses, like for like).
    pub sampler: Sampler,
    /// Eval estimator, as `cui2023`'s: [`Estimator::Mis`] (default; the same two-strategy
    /// walk, so that the comparison is like for like), [`Estimator::Pt`] (the walk of
    /// [`Self::eval_checked`], which counts dropped connections) or [`Estimator::Bdpt`].
    pub estimator: Estimator,
}

impl Bitterli2022 {
    /// The model.
    #[must_use]
    pub fn new(params: Params) -> Self {
        Self { params, sampler: Sampler::Walk, estimator: Estimator::default() }
    }

    /// Eval that also returns how many connections had an unusable `p_exit` (dropped).
    pub fn eval_checked(&self, wi: Vec3, wo: Vec3, rng: &mut Stream, orders: &mut [Rgb]) -> (Rgb, u32) {
        if !upward(wi) || !upward(wo) {
            return (Rgb::ZERO, 0);
        }
        if self.params.max_bounces() <= SMALL_CAP as u32 {
            self.walk::<SMALL_CAP>(wi, wo, rng, orders)
        } else {
            self.walk::<MAX_BOUNCES>(wi, wo, rng, orders)
        }
    }

    fn walk<const CAP: usize>(&self, wi: Vec3, wo: Vec3, rng: &mut Stream, orders: &mut [Rgb]) -> (Rgb, u32) {
        let Params { microfacet: mf, fresnel, .. } = &self.params;
        let k_max = self.params.max_bounces();
        let lambda_o = mf.lambda(wo);
        let mut d = -wi;
        let mut lambda = mf.lambda(d);
        let mut depth = HyperExponential::<CAP>::new(lambda);
        let mut throughput = Rgb::ONE; // prod F: VNDF sampling samples the phase function
        let (mut f, mut flagged) = (Rgb::ZERO, 0u32);
        let inv_cos_o = 1.0 / wo.z;
        for k in 1..=k_max {
            let p_exit = depth.exit(lambda_o);
            let ok = sane(p_exit);
            flagged += u32::from(!ok);
            // This vertex's weight towards wo, p_exit / |Lambda(d)| (the phase function's
            // 1 / |Lambda|).
            let weight = if ok { p_exit.max(0.0) / lambda.abs() } else { 0.0 };
            if ok {
                let c = throughput * vertex(mf, fresnel, d, wo) * (weight * inv_cos_o);
                if c.is_finite() {
                    f += c;
                    add_order(orders, k, c);
                } else {
                    flagged += 1;
                }
            }
            if k == k_max {
                break;
            }
            if !exit_roulette(rng, &mut throughput, lambda) {
                break;
            }
            let Some(Reflection { next, cos: c, .. }) = reflect_random(mf, d, rng) else {
                break;
            };
            // As `cui2023`'s walk: no Fresnel factor for a path that cannot connect.
            if next.z >= wo.z {
                break;
            }
            throughput *= fresnel.eval(c);
            d = next;
            lambda = mf.lambda(d);
            depth.push(lambda);
        }
        (f, flagged)
    }
}

/// `p_exit / prod |Lambda|` as a path term, so that the shared sampling walk can weigh
/// paths by it; unusable values read 0.
#[derive(Clone)]
struct ExitTerm<const CAP: usize> {
    lambda_o: f32,
    depth: Option<HyperExponential<CAP>>,
    rates: f32,
}

impl<const CAP: usize> PathTerm for ExitTerm<CAP> {
    fn start(lambda_o: f32) -> Self {
        Self { lambda_o, depth: None, rates: 1.0 }
    }
    fn push(&mut self, lambda: f32) {
        self.rates *= lambda.abs();
        match &mut self.depth {
            None => self.depth = Some(HyperExponential::new(lambda)),
            Some(d) => d.push(lambda),
        }
    }
    fn value(&self) -> f32 {
        let p = self.depth.as_ref().map_or(0.0, |d| d.exit(self.lambda_o));
        if sane(p) { p.max(0.0) / self.rates } else { 0.0 }
    }
}

impl LocalModel for Bitterli2022 {
    fn name(&self) -> &'static str {
        "bitterli2022"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY | BsdfFlags::STOCHASTIC | BsdfFlags::RECIPROCAL
    }

    fn max_bounces(&self) -> u32 {
        self.params.max_bounces()
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, _: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let (p, small) = (&self.params, self.params.max_bounces() <= SMALL_CAP as u32);
        match (self.estimator, small) {
            (Estimator::Pt, _) => self.eval_checked(wi, wo, rng, orders).0,
            (Estimator::Mis, true) => {
                eval_mis::<ExitTerm<SMALL_CAP>>(p, wi, wo, p.microfacet.lambda_unsigned(wi), None, rng, orders).0
            }
            (Estimator::Mis, false) => {
                eval_mis::<ExitTerm<MAX_BOUNCES>>(p, wi, wo, p.microfacet.lambda_unsigned(wi), None, rng, orders).0
            }
            (Estimator::Bdpt, true) => {
                eval_bdpt::<ExitTerm<{ SMALL_CAP + 1 }>, { SMALL_CAP + 1 }>(p, wi, wo, rng, orders)
            }
            (Estimator::Bdpt, false) => {
                eval_bdpt::<ExitTerm<{ MAX_BOUNCES + 1 }>, { MAX_BOUNCES + 1 }>(p, wi, wo, rng, orders)
            }
        }
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, _: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let p = &self.params;
        let (wo, weight, bounces) = match (self.sampler, p.max_bounces() <= SMALL_CAP as u32) {
            (Sampler::Walk, _) => random_walk_sample(p, wi, u.u, rng)?,
            (Sampler::Paper, true) => sample_walk::<ExitTerm<SMALL_CAP>, SMALL_CAP>(p, wi, u.u, rng)?,
            (Sampler::Paper, false) => sample_walk::<ExitTerm<MAX_BOUNCES>, MAX_BOUNCES>(p, wi, u.u, rng)?,
        };
        // `sample` checks wo and the pdf afterwards: no second input check here.
        let pdf = self.pdf_local(wi, wo, TransportMode::Radiance);
        Some(BsdfSample::walk(wo, weight, pdf, bounces))
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        lambert_pdf(&self.params.microfacet, wi, wo)
    }
}

/// How often the f32 hyperexponential breaks, over the prefixes of random walk paths.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Breakdown {
    /// Path prefixes (connections) examined.
    pub connections: u64,
    /// Of which `p_exit` was not finite.
    pub non_finite: u64,
    /// Of which `p_exit / prod |Lambda|` differed from the core segment term by more than
    /// 1e-3 relative (including the non-finite ones).
    pub inaccurate: u64,
    /// Of which the model dropped the connection (non-finite or outside [0, 1]).
    pub dropped: u64,
    /// Largest finite relative error seen.
    pub max_relative_error: f64,
    /// Longest prefix examined, in bounces.
    pub max_bounces: u32,
}

/// Traces `paths` VNDF random walks from `wi` (G1 exits, up to `max_bounces`) and, for
/// every prefix `d0..dj` and the walk's exit direction, compares Bitterli and d'Eon's f32
/// `p_exit / prod |Lambda|` with the core f32 segment term.
pub fn diagnose(mf: &Microfacet, wi: Vec3, paths: u64, max_bounces: usize, rng: &mut Stream) -> Breakdown {
    let mut out = Breakdown::default();
    let cap = max_bounces.min(MAX_BOUNCES);
    for _ in 0..paths {
        // Walk first (the exit direction is needed by both terms).
        let mut lambdas = [0.0f32; MAX_BOUNCES];
        let mut d = -wi;
        let mut n = 0usize;
        let exit = loop {
            lambdas[n] = mf.lambda(d);
            n += 1;
            let Some(Reflection { next, .. }) = reflect_random(mf, d, rng) else {
                break None;
            };
            d = next;
            if d.z > 0.0 && (n == cap || uniform(rng) < mf.g1(d)) {
                break Some(mf.lambda(d));
            }
            if n == cap {
                break None;
            }
        };
        let Some(lambda_o) = exit else { continue };
        let mut core = SegmentTerm::<MAX_BOUNCES>::new(lambda_o);
        let mut depth = HyperExponential::<MAX_BOUNCES>::new(lambdas[0]);
        let mut rates = 1.0f32;
        for (j, &l) in lambdas[..n].iter().enumerate() {
            core.push(l);
            if j > 0 {
                depth.push(l);
            }
            rates *= l.abs();
            let p = depth.exit(lambda_o);
            let (s_core, s_bit) = (core.value() as f64, (p / rates) as f64);
            out.connections += 1;
            out.max_bounces = out.max_bounces.max(j as u32 + 1);
            if !p.is_finite() {
                out.non_finite += 1;
            }
            if !sane(p) {
                out.dropped += 1;
            }
            let rel = (s_bit - s_core).abs() / s_core.abs().max(f64::MIN_POSITIVE);
            if !(rel <= 1e-3) {
                out.inaccurate += 1;
            }
            if rel.is_finite() {
                out.max_relative_error = out.max_relative_error.max(rel);
            }
        }
    }
    out
}

/// The registry's constructor.
pub(crate) fn build(params: Params, options: crate::Options) -> crate::models::Model {
    crate::models::Model::Bitterli2022(Bitterli2022 {
        params,
        sampler: options.sampler.unwrap_or_default(),
        estimator: options.estimator.unwrap_or_default(),
    })
}
