//! Rough dielectrics: `single` (Walter et al. 2007, reflection and transmission through
//! the generalized half vector) and `heitz2016` (the random walk of Heitz et al. 2016 in
//! both media), built by [`crate::models::build`] when the Fresnel is
//! [`crate::Fresnel::Dielectric`] (docs/MODEL.md section 6b).
//!
//! Conventions. The local frame has `+z` outside; `eta` is the index inside relative to
//! outside. `wi` is the direction the path arrives from (the camera side in radiance
//! transport), `wo` the one it leaves by; either may be on either side. Everything is
//! computed in the frame of `wi`'s side (flipped, with `eta -> 1/eta`, when `wi` is
//! inside), where `e` is the index of the other side relative to `wi`'s.
//!
//! The value computed first is the importance (flux) BSDF, whose cosine-weighted integral
//! over `wo` is the albedo; radiance transport multiplies a transmission by
//! `(eta_wi / eta_wo)^2 = 1 / e^2` (pbrt-v4's `ft /= Sqr(etap)`), so that
//! `f(wi, wo) / eta_wi^2 = f(wo, wi) / eta_wo^2` (Veach's generalized reciprocity).
//!
//! Masking: the walk's first order is Walter's model with the masking of uncorrelated
//! heights: `1 / (1 + Lambda_i + Lambda_o)` for reflection and
//! `B(1 + Lambda_i, 1 + Lambda_o)` (a Beta function; `Lambda_o` of the transmitted
//! direction seen from its own side) for transmission, so `single` uses those and
//! `heitz2016`'s order 1 equals it. `--uncorrelated` gives `G1 G1` for both (Walter's and
//! Mitsuba 3's `roughdielectric`).

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order};
use crate::materials::{dielectric_fresnel, dielectric_fresnel_f64};
use crate::microfacet::Microfacet;
use crate::models::heitz2016::flight;
use crate::sampling::{Stream, exponential, uniform};
use crate::spectrum::Rgb;
use glam::Vec3;

/// `B(a, b) = Gamma(a) Gamma(b) / Gamma(a + b)` for `a, b >= 1`, in f64.
#[must_use]
pub fn beta(a: f64, b: f64) -> f64 {
    (libm::lgamma(a) + libm::lgamma(b) - libm::lgamma(a + b)).exp()
}

/// `wi`'s side: the sign that maps world to that side's frame, and the index of the other
/// side relative to it.
#[inline]
fn side_of(wi: Vec3, eta: f32) -> (f32, f32) {
    if wi.z > 0.0 { (1.0, eta) } else { (-1.0, 1.0 / eta) }
}

/// The index of the other side relative to `wi`'s, in f64 (`1 / eta` rounded to f32 moves
/// the generalized half vector, which Beckmann's tails amplify past 1e-5).
#[inline]
fn index_of(wi: Vec3, eta: f32) -> f64 {
    if wi.z > 0.0 { f64::from(eta) } else { 1.0 / f64::from(eta) }
}

/// The terms of a refraction from `a` (above, index 1, pointing away) to `b` (below, index
/// `e`), in f64 from the f32 directions: the generalized half vector `h = -(a + e b)`
/// normalized (facing up), `a.h`, `b.h`, the Fresnel transmittance at `a.h` and the
/// Jacobian `dm / db = e^2 |b.h| / (a.h + e b.h)^2`, whose denominator is `|a + e b|^2`
/// (no cancellation near the critical angle, where `a.h + e b.h` is a difference of nearly
/// equal terms). `None` unless the microfacet faces both.
#[derive(Clone, Copy, Debug)]
struct Refraction {
    h: glam::DVec3,
    ah: f64,
    transmittance: f64,
    jacobian: f64,
}

#[inline]
fn refraction(a: Vec3, b: Vec3, e64: f64) -> Option<Refraction> {
    let (a64, b64) = (a.as_dvec3(), b.as_dvec3());
    let v = -(a64 + e64 * b64);
    let len2 = v.length_squared();
    let h = if v.z < 0.0 { -v } else { v } / len2.sqrt();
    let (ah, bh) = (a64.dot(h), b64.dot(h));
    if !(h.is_finite() && h.z > 0.0 && ah > 0.0 && bh < 0.0) {
        return None;
    }
    let (f_r, _) = dielectric_fresnel_f64(ah.min(1.0), 1.0 / e64);
    Some(Refraction { h, ah, transmittance: 1.0 - f_r, jacobian: e64 * e64 * -bh / len2 })
}

/// The direction refracted from `a` (above, pointing away) through the microfacet `m`
/// into the side of relative index `e`, given `cos_t` from [`dielectric_fresnel`].
#[inline]
fn refract(a: Vec3, m: Vec3, e: f32, cos_t: f32) -> Vec3 {
    let eta = 1.0 / e;
    (-eta * a + (eta * a.dot(m) - cos_t) * m).normalize()
}

/// Walter et al. 2007: single scattering from a rough dielectric interface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingleDielectric {
    pub microfacet: Microfacet,
    /// Index inside relative to outside.
    pub eta: f32,
    /// Height-correlated masking (default) or `G1 G1`.
    pub correlated: bool,
}

impl SingleDielectric {
    fn g_reflect(&self, a: Vec3, b: Vec3) -> f32 {
        let mf = &self.microfacet;
        if self.correlated { mf.g2(a, b) } else { mf.g1(a) * mf.g1(b) }
    }

    /// Transmission masking for `a` above and `b_up` (the transmitted direction seen from
    /// its own side, so upward).
    fn g_transmit(&self, a: Vec3, b_up: Vec3) -> f32 {
        let mf = &self.microfacet;
        if a.z <= 0.0 || b_up.z <= 0.0 {
            return 0.0;
        }
        if self.correlated {
            let (la, lb) = (f64::from(mf.lambda_unsigned(a)), f64::from(mf.lambda_unsigned(b_up)));
            beta(1.0 + la, 1.0 + lb) as f32
        } else {
            mf.g1(a) * mf.g1(b_up)
        }
    }

    /// The importance BSDF and the sampling density of `b` given `a`, in `a`'s frame
    /// (`a.z > 0`, the other side of index `e`).
    fn eval_pdf_frame(&self, a: Vec3, b: Vec3, e: f64) -> (f32, f32) {
        let mf = &self.microfacet;
        if b.z > 0.0 {
            let h = (a.as_dvec3() + b.as_dvec3()).normalize();
            let ah = a.as_dvec3().dot(h);
            if !(h.z > 0.0 && ah > 0.0) {
                return (0.0, 0.0);
            }
            let (f_r, _) = dielectric_fresnel_f64(ah.min(1.0), 1.0 / e);
            let d = mf.d_f64(h);
            let f = f_r * d * f64::from(self.g_reflect(a, b)) / (4.0 * f64::from(a.z) * f64::from(b.z));
            let pdf = f_r * d / (4.0 * f64::from(mf.projected_area(a)));
            (f as f32, pdf as f32)
        } else {
            let Some(Refraction { h, ah, transmittance: t, jacobian }) = refraction(a, b, e) else {
                return (0.0, 0.0);
            };
            let d = mf.d_f64(h);
            let f = t * d * f64::from(self.g_transmit(a, -b)) * ah * jacobian / (f64::from(a.z) * f64::from(b.z.abs()));
            // The visible-normal density (a.h) D(h) / sigma(a).
            let pdf = t * ah * d / f64::from(mf.projected_area(a)) * jacobian;
            (f as f32, pdf as f32)
        }
    }

    /// The fractions of the energy arriving along `wi` (either side) that single scattering
    /// reflects and transmits, by the `n x n` midpoint rule over the visible-normal square
    /// (both branches of every normal, each weighted by its Fresnel probability).
    #[must_use]
    pub fn lobe_energies(&self, wi: Vec3, n: usize) -> (f32, f32) {
        let (s, e) = side_of(wi, self.eta);
        let a = s * wi;
        let (mut r, mut t) = (0.0f64, 0.0f64);
        for i in 0..n {
            for j in 0..n {
                let m = self.microfacet.sample_visible(a, (i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                let am = a.dot(m);
                if !(am > 0.0) {
                    continue;
                }
                let (f_r, cos_t) = dielectric_fresnel(am.min(1.0), 1.0 / e);
                let branch = |b: Vec3, p: f32| {
                    let (f, pdf) = self.eval_pdf_frame(a, b, index_of(wi, self.eta));
                    if pdf > 0.0 { f64::from(f * b.z.abs() / pdf * p) } else { 0.0 }
                };
                let b_r = (2.0 * am * m - a).normalize();
                if f_r > 0.0 && b_r.z > 0.0 {
                    r += branch(b_r, f_r);
                }
                let b_t = refract(a, m, e, cos_t);
                if f_r < 1.0 && b_t.z < 0.0 {
                    t += branch(b_t, 1.0 - f_r);
                }
            }
        }
        let count = (n * n) as f64;
        ((r / count) as f32, (t / count) as f32)
    }

    /// `(f, pdf)` for world directions, in transport `mode`.
    fn eval_pdf_world(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> (f32, f32) {
        let (s, e) = side_of(wi, self.eta);
        let (a, b) = (s * wi, s * wo);
        let (f, pdf) = self.eval_pdf_frame(a, b, index_of(wi, self.eta));
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { 1.0 / (e * e) } else { 1.0 };
        (f * scale, pdf)
    }
}

const DIELECTRIC_FLAGS: BsdfFlags = BsdfFlags::REFLECTION.union(BsdfFlags::TRANSMISSION).union(BsdfFlags::GLOSSY);

impl LocalModel for SingleDielectric {
    fn name(&self) -> &'static str {
        "single"
    }

    fn flags(&self) -> BsdfFlags {
        DIELECTRIC_FLAGS
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, _: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let f = Rgb::splat(self.eval_pdf_world(wi, wo, mode).0);
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, _: &mut Stream) -> Option<BsdfSample> {
        let (s, e) = side_of(wi, self.eta);
        let a = s * wi;
        let m = self.microfacet.sample_visible(a, u.u[0], u.u[1]);
        let am = a.dot(m);
        if !(am > 0.0) {
            return None;
        }
        let (f_r, cos_t) = dielectric_fresnel(am.min(1.0), 1.0 / e);
        let (b, lobe) = if u.uc < f_r {
            ((2.0 * am * m - a).normalize(), BsdfFlags::REFLECTION)
        } else {
            (refract(a, m, e, cos_t), BsdfFlags::TRANSMISSION)
        };
        if (lobe == BsdfFlags::REFLECTION) != (b.z > 0.0) {
            return None; // reflected below the horizon or refracted back up: masked
        }
        let (f, pdf) = self.eval_pdf_frame(a, b, index_of(wi, self.eta));
        if !(pdf > 0.0) {
            return None;
        }
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { 1.0 / (e * e) } else { 1.0 };
        Some(BsdfSample {
            wo: s * b,
            weight: Rgb::splat(f * scale * b.z.abs() / pdf),
            pdf,
            pdf_is_density: true,
            lobe: lobe | BsdfFlags::GLOSSY,
            bounces: 1,
            eta: if b.z < 0.0 { e } else { 1.0 },
        })
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.eval_pdf_world(wi, wo, TransportMode::Radiance).1
    }
}

/// The Heitz et al. 2016 random walk through a rough dielectric interface: at each
/// collision a visible normal, reflection with the Fresnel reflectance, else refraction
/// into the other medium, where the walk goes on over the same microsurface seen from
/// below (the frame flipped, `eta -> 1/eta`, the depth mapped `t -> -ln(1 - e^-t)` between
/// the sides' optical depths `-ln C1(h)` and `-ln(1 - C1(h))`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heitz2016Dielectric {
    pub microfacet: Microfacet,
    pub eta: f32,
    pub max_bounces: u32,
}

/// The phase function of a collision towards `wo` and how the path leaves from there.
struct Exit {
    /// Phase function (reflection or refraction into `wo`, Fresnel included).
    phase: f32,
    /// Whether `wo` is on the collision's side (reflection) or the other (refraction).
    same_side: bool,
    /// Lambda of `wo` seen from its own side: the escape probability from depth `t` of
    /// that side is `exp(-lambda t)`.
    lambda: f32,
}

/// The phase function of a collision of the walk `w` (its direction and side; the depth
/// is not used) towards world direction `wo`. `None` where the microfacet cannot reach it.
fn phase_towards(mf: &Microfacet, w: &Walk, wo: Vec3) -> Option<Exit> {
    let i = -w.d;
    let sigma = mf.projected_area(i);
    if !(sigma > 0.0) {
        return None;
    }
    let b = w.flip * wo;
    if b.z > 0.0 {
        // Reflection on this side, then escape upwards.
        let h = (i + b).normalize();
        if !(h.z > 0.0) || i.dot(h) <= 0.0 {
            return None;
        }
        let (f_r, _) = dielectric_fresnel(i.dot(h).min(1.0), (1.0 / w.e) as f32);
        Some(Exit { phase: f_r * mf.d(h) / (4.0 * sigma), same_side: true, lambda: mf.lambda(b) })
    } else {
        // Refraction into the other side, then escape from its depth.
        let Refraction { h, ah, transmittance, jacobian } = refraction(i, b, w.e)?;
        let phase = transmittance * ah * mf.d_f64(h) / f64::from(sigma) * jacobian;
        Some(Exit { phase: phase as f32, same_side: false, lambda: mf.lambda(-b) })
    }
}

/// The optical depth of the other side at the same height: `-ln(1 - e^-t)`.
#[inline]
fn other_depth(t: f32) -> f32 {
    let v = -(-(t as f64)).exp_m1(); // 1 - e^-t, accurate for small t
    (-v.ln()) as f32
}

/// The state of a walk in the frame of its current side.
struct Walk {
    /// World = `flip` x frame.
    flip: f32,
    /// Index of the other side relative to the current one.
    e: f64,
    /// Travel direction, in the frame.
    d: Vec3,
    /// Optical depth on the current side.
    t: f32,
}

impl Heitz2016Dielectric {
    /// The walk's first collision from `wi`.
    fn start(&self, wi: Vec3, rng: &mut Stream) -> Walk {
        let (flip, _) = side_of(wi, self.eta);
        let d = -(flip * wi);
        let t = exponential(rng, -self.microfacet.lambda(d));
        Walk { flip, e: index_of(wi, self.eta), d, t }
    }

    /// One collision at the walk's depth with the uniforms `(u1, u2, uc)`: reflect or
    /// refract. `false` where the sampled normal is unusable.
    fn scatter(&self, w: &mut Walk, u1: f32, u2: f32, uc: f32) -> bool {
        let i = -w.d;
        let m = self.microfacet.sample_visible(i, u1, u2);
        let c = i.dot(m);
        if !(c > 0.0) {
            return false;
        }
        let (f_r, cos_t) = dielectric_fresnel(c.min(1.0), (1.0 / w.e) as f32);
        if uc < f_r {
            w.d = (w.d + 2.0 * c * m).normalize();
        } else {
            // The refracted travel direction, then the other side's frame.
            let t_dir = refract(i, m, w.e as f32, cos_t);
            w.d = -t_dir;
            w.flip = -w.flip;
            w.e = 1.0 / w.e;
            w.t = other_depth(w.t);
        }
        w.d.is_finite() && w.d.z.abs() > 1e-7
    }

    /// The phase function of a collision at the walk's state towards world direction
    /// `wo`, times the probability of escaping towards it from that depth: the
    /// contribution of this collision to `f(wi, wo) |wo.z|` (importance).
    fn towards(&self, w: &Walk, wo: Vec3) -> f32 {
        match phase_towards(&self.microfacet, w, wo) {
            Some(Exit { phase, same_side: true, lambda }) => phase * (-lambda * w.t).exp(),
            Some(Exit { phase, same_side: false, lambda }) => phase * (-lambda * other_depth(w.t)).exp(),
            None => 0.0,
        }
    }

    /// The radiance factor `(eta_wi / eta_wo)^2` for a path from `wi` leaving by `wo`.
    fn radiance_scale(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32 {
        if mode == TransportMode::Radiance && (wi.z > 0.0) != (wo.z > 0.0) {
            let (_, e) = side_of(wi, self.eta);
            1.0 / (e * e)
        } else {
            1.0
        }
    }

    /// The MIS pdf: single scattering's density (the walk's own has no closed form).
    fn mis_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        SingleDielectric { microfacet: self.microfacet, eta: self.eta, correlated: true }.pdf_local(
            wi,
            wo,
            TransportMode::Radiance,
        )
    }
}

impl LocalModel for Heitz2016Dielectric {
    fn name(&self) -> &'static str {
        "heitz2016"
    }

    fn flags(&self) -> BsdfFlags {
        DIELECTRIC_FLAGS | BsdfFlags::STOCHASTIC
    }

    fn max_bounces(&self) -> u32 {
        self.max_bounces
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let mut w = self.start(wi, rng);
        let inv_cos = 1.0 / wo.z.abs();
        let scale = self.radiance_scale(wi, wo, mode);
        let mut f = 0.0;
        for k in 1..=self.max_bounces {
            let c = self.towards(&w, wo) * inv_cos * scale;
            f += c;
            add_order(orders, k, Rgb::splat(c));
            if k == self.max_bounces || !self.scatter(&mut w, uniform(rng), uniform(rng), uniform(rng)) {
                break;
            }
            match flight(rng, w.t, w.d, self.microfacet.lambda(w.d)) {
                Some(t) => w.t = t,
                None => break,
            }
        }
        Rgb::splat(f)
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let mut w = self.start(wi, rng);
        for k in 1..=self.max_bounces {
            let (u1, u2, uc) = if k == 1 { (u.u[0], u.u[1], u.uc) } else { (uniform(rng), uniform(rng), uniform(rng)) };
            if !self.scatter(&mut w, u1, u2, uc) {
                return None;
            }
            match flight(rng, w.t, w.d, self.microfacet.lambda(w.d)) {
                Some(t) => w.t = t,
                None => {
                    let wo = w.flip * w.d;
                    let lobe =
                        if (wo.z > 0.0) == (wi.z > 0.0) { BsdfFlags::REFLECTION } else { BsdfFlags::TRANSMISSION };
                    let weight = Rgb::splat(self.radiance_scale(wi, wo, mode));
                    let mut s = BsdfSample::walk(wo, weight, self.mis_pdf(wi, wo), k);
                    s.lobe = lobe | BsdfFlags::GLOSSY;
                    if lobe == BsdfFlags::TRANSMISSION {
                        s.eta = side_of(wi, self.eta).1;
                    }
                    return Some(s);
                }
            }
        }
        None // more collisions than max_bounces: discarded, as the conductor walk does
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.mis_pdf(wi, wo)
    }
}

/// Cells of [`PositionFreeDielectric`]'s height grid.
pub const HEIGHT_CELLS: usize = 64;

/// The default grid's shape ([`grid_boundary`]): `sin^2`, quadratic near both ends.
const GRADING: f64 = -1.0;

/// Boundary `j` of `n` cells in `w`: symmetric (`g_j = 1 - g_{n-j}`), `g_0 = 0`, `g_n = 1`.
/// With `x = 2 j / n` in `[0, 1]` on the lower half: `grading < 0` gives the default
/// `sin^2(pi x / 4)` (`(1 - cos(pi j / n)) / 2`, quadratic near the ends); `grading = K > 0`
/// gives `(exp(K x) - 1) / (2 (exp(K) - 1))` (geometric near the ends); 0 a uniform grid.
/// Measured against 1024 cells along the same directions (the ignored test
/// `grid_experiment`), the orders from 2 on err by at most 5.0 % of the multiple
/// scattering at 32 `sin^2` cells and 1.4 % at 64 (at 89.5 degrees, alpha 2, eta 1/2.4; the
/// error falls as `1 / N^2`); the geometric grids do no better at equal `N`.
#[must_use]
pub fn grid_boundary(j: usize, n: usize, grading: f64) -> f64 {
    let half = |j: usize| {
        let x = 2.0 * j as f64 / n as f64;
        if grading < 0.0 {
            let s = (std::f64::consts::FRAC_PI_4 * x).sin();
            s * s
        } else if grading > 0.0 {
            0.5 * (grading * x).exp_m1() / grading.exp_m1()
        } else {
            0.5 * x
        }
    };
    if 2 * j <= n { half(j) } else { 1.0 - half(n - j) }
}

/// One cell `[lo, hi]` of the height grid in `w` and the logarithms of its ends.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cell {
    lo: f64,
    hi: f64,
    ln_lo: f64,
    ln_hi: f64,
}

/// A position-free estimator for rough dielectrics (docs/MODEL.md section 6b, "heights
/// integrated numerically"): the walk's directions (visible-normal reflection or
/// refraction, exactly as [`Heitz2016Dielectric`] samples them, independent of depth), and
/// instead of sampled depths the distribution of the current collision's height carried
/// on a grid and propagated deterministically. Order 1 is the closed form
/// ([`SingleDielectric`], whose masking is the walk's): exact at every angle.
///
/// Heights are read as `w = exp(-t)` in the current side's optical depth `t`, that is
/// `w = C1(h)` outside and `w = 1 - C1(h)` inside, so that a refraction, which keeps the
/// height, maps cell `i` of one side to cell `N - 1 - i` of the other on a symmetric grid
/// ([`grid_boundary`]: geometric near both ends, where the heights of grazing directions
/// crowd). In `w` a flight of rate `r` into the surface moves `w0` to `w1 < w0` with
/// density `r w1^(r-1) / w0^r`; a flight of rate `l` out of it escapes with probability
/// `w0^l` and otherwise stops at `w1 > w0` with density `l w0^l w1^(-l-1)`; the escape
/// towards `wo` from `w` is `w^L`. Within a cell the height is taken as uniform, so that
/// every transition between cells has a closed form and one step costs O(N) with prefix
/// sums (a Volterra kernel that separates). Orders from 2 on are unbiased up to that
/// quadrature (measured against the walk per order: `docs/RESULTS.md`, and tested).
///
/// The walk's directions go on while the path's surviving probability (the grid's total
/// mass) is not negligible: a roulette continues with probability `max(mass, 0.05)` and
/// rescales the masses by it.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFreeDielectric<const N: usize = HEIGHT_CELLS> {
    pub microfacet: Microfacet,
    pub eta: f32,
    pub max_bounces: u32,
    cells: Box<[Cell; N]>,
}

/// Masses of the current collision's height over the cells of its side's `w`.
type Masses<const N: usize> = [f64; N];

impl PositionFreeDielectric {
    /// The estimator with the default grid.
    #[must_use]
    pub fn new(microfacet: Microfacet, eta: f32, max_bounces: u32) -> Self {
        Self::with_grid(microfacet, eta, max_bounces, GRADING)
    }
}

impl<const N: usize> PositionFreeDielectric<N> {
    /// The estimator with `N` cells graded by `grading` ([`grid_boundary`]).
    #[must_use]
    pub fn with_grid(microfacet: Microfacet, eta: f32, max_bounces: u32, grading: f64) -> Self {
        let g = |j: usize| grid_boundary(j, N, grading);
        let cells = Box::new(std::array::from_fn(|j| {
            let (lo, hi) = (g(j), g(j + 1));
            Cell { lo, hi, ln_lo: lo.ln(), ln_hi: hi.ln() }
        }));
        Self { microfacet, eta, max_bounces, cells }
    }

    /// The walk with the same microsurface (its direction sampling).
    fn walk(&self) -> Heitz2016Dielectric {
        Heitz2016Dielectric { microfacet: self.microfacet, eta: self.eta, max_bounces: self.max_bounces }
    }

    /// `(lo_j / hi_j)^rate` for every cell (0 for the bottom one when `rate > 0`).
    #[inline]
    fn ratios(&self, rate: f64) -> Masses<N> {
        std::array::from_fn(|j| {
            let c = &self.cells[j];
            if j == 0 { 0.0 } else { (rate * (c.ln_lo - c.ln_hi)).exp() }
        })
    }

    /// `hi_j^x` for every cell (`hi_{N-1} = 1`); `lo_j^x` is `hi_{j-1}^x` and `0^x`.
    #[inline]
    fn powers(&self, x: f64) -> Masses<N> {
        std::array::from_fn(|j| if j == N - 1 { 1.0 } else { (x * self.cells[j].ln_hi).exp() })
    }

    /// The first collision's height from a flight of rate `r > 0` starting at the top:
    /// cell `j` holds `hi_j^r - lo_j^r`.
    fn first(&self, r: f64) -> Masses<N> {
        let p = self.powers(r);
        std::array::from_fn(|j| p[j] - if j == 0 { 0.0 } else { p[j - 1] })
    }

    /// A flight of rate `r >= 1` into the surface (`w` decreasing).
    fn down(&self, m: &mut Masses<N>, r: f64) {
        let rho = self.ratios(r);
        // A_j = E[(lo / w)^r] for w uniform in cell j = [lo, hi]:
        // lo (1 - (lo / hi)^(r - 1)) / ((r - 1)(hi - lo)), with expm1 where r is near 1
        // (the difference cancels there).
        let stay = |j: usize| -> f64 {
            if j == 0 {
                return 0.0;
            }
            let c = &self.cells[j];
            let x = r - 1.0;
            let frac = if x > 1e-2 {
                (1.0 - rho[j] * c.hi / c.lo) / x
            } else if x > 1e-12 {
                -(x * (c.ln_lo - c.ln_hi)).exp_m1() / x
            } else {
                c.ln_hi - c.ln_lo
            };
            c.lo * frac / (c.hi - c.lo)
        };
        // S_j = sum over higher cells of what leaves them, scaled to cell j's top.
        let mut s = 0.0;
        for j in (0..N).rev() {
            let leaves = stay(j);
            let mj = m[j];
            m[j] = (1.0 - rho[j]) * s + mj * (1.0 - leaves);
            s = s * rho[j] + mj * leaves;
        }
    }

    /// A flight of rate `l >= 0` out of the surface (`w` increasing); what escapes is
    /// removed.
    fn up(&self, m: &mut Masses<N>, l: f64) {
        if !(l > 0.0) {
            m.fill(0.0); // straight up: nothing to hit
            return;
        }
        let sigma = self.ratios(l);
        // B_j = E[(w / hi)^l] for w uniform in cell j: (hi - lo sigma) / ((l + 1)(hi - lo)).
        let mut t = 0.0;
        for j in 0..N {
            let c = &self.cells[j];
            let reach = (c.hi - c.lo * sigma[j]) / ((l + 1.0) * (c.hi - c.lo));
            let mj = m[j];
            m[j] = (1.0 - sigma[j]) * t + mj * (1.0 - reach);
            t = t * sigma[j] + mj * reach;
        }
    }

    /// `E_j[w^L]` for `w` uniform in each cell: the escape probability towards a direction
    /// of Lambda `L` from a collision in cell `j` of the exit side. The exit direction is
    /// `wo` seen from its own side whatever the collision, so one table serves a whole eval.
    fn escape_table(&self, lambda: f64) -> Masses<N> {
        let p = self.powers(lambda);
        std::array::from_fn(|j| {
            let c = &self.cells[j];
            let below = if j == 0 { 0.0 } else { c.lo * p[j - 1] };
            (c.hi * p[j] - below) / ((lambda + 1.0) * (c.hi - c.lo))
        })
    }

    /// The eval, with the roulette on the grid's mass switched by `roulette` (off only in
    /// the tests, which compare grids along the same directions).
    fn eval_grid(
        &self,
        wi: Vec3,
        wo: Vec3,
        mode: TransportMode,
        rng: &mut Stream,
        orders: &mut [Rgb],
        roulette: bool,
    ) -> Rgb {
        let walk = self.walk();
        let mf = &self.microfacet;
        let (flip, _) = side_of(wi, self.eta);
        let mut w = Walk { flip, e: index_of(wi, self.eta), d: -(flip * wi), t: 0.0 };
        let inv_cos = 1.0 / wo.z.abs();
        let scale = walk.radiance_scale(wi, wo, mode);
        // Order 1 in closed form (the walk's masking is single's correlated one).
        let single = SingleDielectric { microfacet: *mf, eta: self.eta, correlated: true };
        let f1 = single.eval_pdf_world(wi, wo, mode).0;
        let mut f = if f1.is_finite() { f64::from(f1) } else { 0.0 };
        add_order(orders, 1, Rgb::splat(f as f32));
        if self.max_bounces < 2 {
            return Rgb::splat(f as f32);
        }
        let mut m = self.first(f64::from(-mf.lambda(w.d)));
        // Lambda of wo seen from its own side, the exit of every connection.
        let escape = self.escape_table(f64::from(mf.lambda_unsigned(wo)));
        for k in 2..=self.max_bounces {
            let side = w.flip;
            if !walk.scatter(&mut w, uniform(rng), uniform(rng), uniform(rng)) {
                break;
            }
            if w.flip != side {
                m.reverse(); // refracted: the same heights, read from the other side
            }
            let lambda = f64::from(mf.lambda(w.d));
            if w.d.z < 0.0 {
                self.down(&mut m, -lambda)
            } else {
                self.up(&mut m, lambda)
            }
            // Roulette on the probability that the walk is still going.
            let mass: f64 = m.iter().sum();
            if !(mass > 0.0) {
                break;
            }
            if roulette {
                let q = mass.clamp(0.05, 1.0);
                if f64::from(uniform(rng)) >= q {
                    break;
                }
                m.iter_mut().for_each(|x| *x /= q);
            }
            if let Some(x) = phase_towards(mf, &w, wo) {
                let reach: f64 = if x.same_side {
                    m.iter().zip(&escape).map(|(a, b)| a * b).sum()
                } else {
                    m.iter().rev().zip(&escape).map(|(a, b)| a * b).sum()
                };
                let c = (f64::from(x.phase) * reach * f64::from(inv_cos * scale)) as f32;
                if c.is_finite() {
                    f += f64::from(c);
                    add_order(orders, k, Rgb::splat(c));
                }
            }
        }
        Rgb::splat(f as f32)
    }
}

impl<const N: usize> LocalModel for PositionFreeDielectric<N> {
    fn name(&self) -> &'static str {
        "cui2023"
    }

    fn flags(&self) -> BsdfFlags {
        DIELECTRIC_FLAGS | BsdfFlags::STOCHASTIC
    }

    fn max_bounces(&self) -> u32 {
        self.max_bounces
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        self.eval_grid(wi, wo, mode, rng, orders, true)
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        self.walk().sample_local(wi, u, mode, rng)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.walk().mis_pdf(wi, wo)
    }
}

/// The measurement behind [`grid_boundary`]'s figures (ignored: it takes minutes): the
/// orders 2-4 of grids of 32 and 64 cells in each shape against 1024 cells along the same
/// directions (the same stream, the mass roulette off), as a share of the multiple
/// scattering. `cargo test --release -p multibounce --lib grid_error -- --ignored --nocapture`.
#[cfg(test)]
mod grid_experiment {
    use super::*;
    use crate::Distribution;

    fn run<const N: usize>(pf: &PositionFreeDielectric<N>, wi: Vec3, wo: Vec3, n: usize) -> [f64; 4] {
        let mut sums = [0.0f64; 4];
        for s in 0..n {
            let mut rng = crate::sampling::stream(7, s as u64);
            let mut orders = [Rgb::ZERO; 4];
            pf.eval_grid(wi, wo, TransportMode::Importance, &mut rng, &mut orders, false);
            sums.iter_mut().zip(&orders).for_each(|(a, o)| *a += f64::from(o.x));
        }
        sums.map(|v| v / n as f64)
    }

    #[test]
    #[ignore]
    fn grid_error() {
        let cases = [
            (80.0, 0.0, 80.0, 180.0),
            (89.0, 0.0, 100.0, 180.0),
            (89.5, 0.0, 89.5, 180.0),
            (60.0, 0.0, 89.0, 90.0),
            (40.0, 0.0, 130.0, 180.0),
            (89.0, 0.0, 150.0, 0.0),
            (100.0, 0.0, 95.0, 180.0),
            (170.0, 0.0, 89.5, 0.0),
            (10.0, 0.0, 170.0, 0.0),
        ];
        let grids: [(&str, f64); 6] =
            [("sin2", -1.0), ("K2", 2.0), ("K3", 3.0), ("K4", 4.0), ("K5", 5.0), ("lin", 0.0)];
        let mut worst = vec![0.0f64; 2 * grids.len()];
        for (d, alpha) in [
            (Distribution::Ggx, 1.0f32),
            (Distribution::Ggx, 2.0),
            (Distribution::Ggx, 0.1),
            (Distribution::Beckmann, 1.0),
            (Distribution::Ggx, 0.3),
        ] {
            let mf = Microfacet::new(d, alpha, alpha).unwrap();
            for eta in [1.5f32, 1.0 / 2.4, 2.4] {
                for &(ti, pi, to, po) in &cases {
                    let (wi, wo) = (crate::direction_deg(ti, pi), crate::direction_deg(to, po));
                    let reference = run(&PositionFreeDielectric::<1024>::with_grid(mf, eta, 4, 10.0), wi, wo, 3000);
                    let total: f64 = reference[1..].iter().sum();
                    if !(total > 0.0) {
                        continue;
                    }
                    let err = |v: &[f64]| -> f64 { (1..4).map(|k| (v[k] - reference[k]).abs()).sum::<f64>() / total };
                    let mut line = format!("{d:?} a{alpha} eta{eta:.3} {ti}/{to}: ms {total:.3e}");
                    for (g, &(name, k)) in grids.iter().enumerate() {
                        let e32 = err(&run(&PositionFreeDielectric::<32>::with_grid(mf, eta, 4, k), wi, wo, 3000));
                        let e64 = err(&run(&PositionFreeDielectric::<64>::with_grid(mf, eta, 4, k), wi, wo, 3000));
                        worst[2 * g] = worst[2 * g].max(e32);
                        worst[2 * g + 1] = worst[2 * g + 1].max(e64);
                        line += &format!(" | {name} {e32:.4} {e64:.4}");
                    }
                    println!("{line}");
                }
            }
        }
        println!(
            "worst (32, 64): {:?}",
            grids.iter().enumerate().map(|(g, (n, _))| (n, worst[2 * g], worst[2 * g + 1])).collect::<Vec<_>>()
        );
    }
}
