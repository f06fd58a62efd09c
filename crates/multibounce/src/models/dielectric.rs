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
//! Mitsuba 3's `roughdielectric`), `--pbrt-masking` the reflection's form for transmission
//! too (pbrt-v4's `DielectricBxDF`).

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
/// side relative to it, in f64 (`1 / eta` rounded to f32 moves the generalized half vector, which
/// Beckmann's tails amplify past 1e-5).
#[inline]
fn side_of(wi: Vec3, eta: f32) -> (f32, f64) {
    let eta = f64::from(eta);
    if wi.z > 0.0 { (1.0, eta) } else { (-1.0, 1.0 / eta) }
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
    /// Height-correlated transmission masking as pbrt-v4 takes it,
    /// `1 / (1 + Lambda_i + Lambda_o)`, instead of `B(1 + Lambda_i, 1 + Lambda_o)`.
    pub pbrt_masking: bool,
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
            if self.pbrt_masking { (1.0 / (1.0 + la + lb)) as f32 } else { beta(1.0 + la, 1.0 + lb) as f32 }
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
        let e32 = e as f32;
        let (mut r, mut t) = (0.0f64, 0.0f64);
        for i in 0..n {
            for j in 0..n {
                let m = self.microfacet.sample_visible(a, (i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                let am = a.dot(m);
                if !(am > 0.0) {
                    continue;
                }
                let (f_r, cos_t) = dielectric_fresnel(am.min(1.0), 1.0 / e32);
                let branch = |b: Vec3, p: f32| {
                    let (f, pdf) = self.eval_pdf_frame(a, b, e);
                    if pdf > 0.0 { f64::from(f * b.z.abs() / pdf * p) } else { 0.0 }
                };
                let b_r = (2.0 * am * m - a).normalize();
                if f_r > 0.0 && b_r.z > 0.0 {
                    r += branch(b_r, f_r);
                }
                let b_t = refract(a, m, e32, cos_t);
                if f_r < 1.0 && b_t.z < 0.0 {
                    t += branch(b_t, 1.0 - f_r);
                }
            }
        }
        let count = (n * n) as f64;
        ((r / count) as f32, (t / count) as f32)
    }

    /// `(f, pdf)` for world directions, in transport `mode`.
    pub(crate) fn eval_pdf_world(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> (f32, f32) {
        let (s, e) = side_of(wi, self.eta);
        let (a, b) = (s * wi, s * wo);
        let (f, pdf) = self.eval_pdf_frame(a, b, e);
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { (1.0 / (e * e)) as f32 } else { 1.0 };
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
        let (f_r, cos_t) = dielectric_fresnel(am.min(1.0), (1.0 / e) as f32);
        let (b, lobe) = if u.uc < f_r {
            ((2.0 * am * m - a).normalize(), BsdfFlags::REFLECTION)
        } else {
            (refract(a, m, e as f32, cos_t), BsdfFlags::TRANSMISSION)
        };
        if (lobe == BsdfFlags::REFLECTION) != (b.z > 0.0) {
            return None; // reflected below the horizon or refracted back up: masked
        }
        let (f, pdf) = self.eval_pdf_frame(a, b, e);
        if !(pdf > 0.0) {
            return None;
        }
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { (1.0 / (e * e)) as f32 } else { 1.0 };
        Some(BsdfSample {
            wo: s * b,
            weight: Rgb::splat(f * scale * b.z.abs() / pdf),
            pdf,
            pdf_is_density: true,
            lobe: lobe | BsdfFlags::GLOSSY,
            bounces: 1,
            eta: if b.z < 0.0 { e as f32 } else { 1.0 },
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
        let (flip, e) = side_of(wi, self.eta);
        let d = -(flip * wi);
        let t = exponential(rng, -self.microfacet.lambda(d));
        Walk { flip, e, d, t }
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
            (1.0 / (e * e)) as f32
        } else {
            1.0
        }
    }

    /// The MIS pdf: single scattering's density (the walk's own has no closed form).
    fn mis_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        SingleDielectric { microfacet: self.microfacet, eta: self.eta, correlated: true, pbrt_masking: false }
            .pdf_local(wi, wo, TransportMode::Radiance)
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
                        s.eta = side_of(wi, self.eta).1 as f32;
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

/// The mass below which [`PositionFreeDielectric`]'s roulette starts ending paths. With
/// 1 (continue with the mass itself, as before) the roulette's own variance undid most of
/// what integrating the heights removes: the variance against the walk's rose from
/// 0.01-0.55 without a roulette to 0.25-1.1 (GGX, eta 1.5, alpha 0.1-1); 0.1 keeps
/// 0.1-0.9 of the walk's variance for about 1.2x the time of 1 (the ignored test
/// `roulette_efficiency`).
const ROULETTE_THRESHOLD: f64 = 0.1;

/// Boundary `j` of `n` cells in `w`: `(1 - cos(pi j / n)) / 2`, symmetric
/// (`g_j = 1 - g_{n-j}`, so that a refraction reverses the cells), `g_0 = 0`, `g_n = 1`,
/// quadratic near both ends, where the heights of grazing directions crowd. Measured
/// against 1024 cells along the same directions (the ignored test `grid_error`), the
/// orders from 2 on err by at most 5.0 % of the multiple scattering at 32 cells and 1.4 %
/// at 64 (at 89.5 degrees, alpha 2, eta 1/2.4; the error falls as `1 / N^2`). Gradings
/// geometric near the ends did no better at equal `N` (measured while choosing this one,
/// and not kept).
#[must_use]
pub fn grid_boundary(j: usize, n: usize) -> f64 {
    let half = |j: usize| {
        // sin^2(pi j / 2n) = (1 - cos(pi j / n)) / 2, exact near 0.
        let s = (std::f64::consts::FRAC_PI_2 * j as f64 / n as f64).sin();
        s * s
    };
    if 2 * j <= n { half(j) } else { 1.0 - half(n - j) }
}

/// The height grid in `w`, by cell `j = [lo_j, hi_j]`, as the constants the steps use
/// (struct of arrays, so that the per-cell loops vectorize).
#[derive(Clone, Debug, PartialEq)]
struct Grid<const N: usize> {
    /// `ln(lo_j / hi_j) <= 0` (a large negative number for the bottom cell, `lo_0 = 0`).
    ln_ratio: [f64; N],
    /// `ln hi_j` (0 for the top cell).
    ln_hi: [f64; N],
    /// `lo_j / (hi_j - lo_j)` and `hi_j / (hi_j - lo_j)`.
    lo_width: [f64; N],
    hi_width: [f64; N],
    /// `hi_j / lo_j` (unused for the bottom cell).
    hi_lo: [f64; N],
}

/// `exp(x)` of every element, four at a time (`wide`'s polynomial, within 2 ulp; inputs
/// below -708 give 0, which is what the grid wants of its vanishing ratios). Measured: a
/// position-free step spent most of its time in scalar `exp` calls.
#[inline]
fn exp_all<const N: usize>(x: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, c) in out.chunks_exact_mut(4).zip(x.chunks_exact(4)) {
        let v = wide::f64x4::from([c[0], c[1], c[2], c[3]]).exp();
        o.copy_from_slice(&v.to_array());
    }
    out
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
/// ([`grid_boundary`]: `sin^2`, dense near both ends, where the heights of grazing
/// directions crowd). In `w` a flight of rate `r` into the surface moves `w0` to `w1 < w0` with
/// density `r w1^(r-1) / w0^r`; a flight of rate `l` out of it escapes with probability
/// `w0^l` and otherwise stops at `w1 > w0` with density `l w0^l w1^(-l-1)`; the escape
/// towards `wo` from `w` is `w^L`. Within a cell the height is taken as uniform, so that
/// every transition between cells has a closed form and one step costs O(N) with prefix
/// sums (a Volterra kernel that separates). Orders from 2 on are unbiased up to that
/// quadrature (measured against the walk per order: `docs/RESULTS.md`, and tested).
///
/// The walk's directions go on while the path's surviving probability (the grid's total
/// mass) is not negligible: below a mass of 0.1 a roulette continues with probability
/// `max(mass / 0.1, 0.05)` and rescales the masses by it.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFreeDielectric<const N: usize = HEIGHT_CELLS> {
    pub microfacet: Microfacet,
    pub eta: f32,
    pub max_bounces: u32,
    grid: Box<Grid<N>>,
}

/// Masses of the current collision's height over the cells of its side's `w`.
type Masses<const N: usize> = [f64; N];

impl PositionFreeDielectric {
    /// The estimator with the default grid.
    #[must_use]
    pub fn new(microfacet: Microfacet, eta: f32, max_bounces: u32) -> Self {
        Self::with_cells(microfacet, eta, max_bounces)
    }
}

impl<const N: usize> PositionFreeDielectric<N> {
    /// The estimator with `N` cells ([`grid_boundary`]); `N` is a multiple of 4.
    #[must_use]
    pub fn with_cells(microfacet: Microfacet, eta: f32, max_bounces: u32) -> Self {
        const { assert!(N.is_multiple_of(4) && N >= 4) };
        let g = |j: usize| grid_boundary(j, N);
        let (lo, hi): ([f64; N], [f64; N]) = (std::array::from_fn(g), std::array::from_fn(|j| g(j + 1)));
        let grid = Grid {
            ln_ratio: std::array::from_fn(|j| if j == 0 { -1e300 } else { (lo[j] / hi[j]).ln() }),
            ln_hi: std::array::from_fn(|j| if j == N - 1 { 0.0 } else { hi[j].ln() }),
            lo_width: std::array::from_fn(|j| lo[j] / (hi[j] - lo[j])),
            hi_width: std::array::from_fn(|j| hi[j] / (hi[j] - lo[j])),
            hi_lo: std::array::from_fn(|j| if j == 0 { 0.0 } else { hi[j] / lo[j] }),
        };
        Self { microfacet, eta, max_bounces, grid: Box::new(grid) }
    }

    /// The walk with the same microsurface (its direction sampling).
    fn walk(&self) -> Heitz2016Dielectric {
        Heitz2016Dielectric { microfacet: self.microfacet, eta: self.eta, max_bounces: self.max_bounces }
    }

    /// `(lo_j / hi_j)^rate` for every cell (0 for the bottom one, `rate > 0`).
    #[inline]
    fn ratios(&self, rate: f64) -> Masses<N> {
        exp_all(self.grid.ln_ratio.map(|l| (rate * l).max(-800.0)))
    }

    /// `hi_j^x` for every cell (`hi_{N-1} = 1`); `lo_j^x` is `hi_{j-1}^x` and `0^x = 0`.
    #[inline]
    fn powers(&self, x: f64) -> Masses<N> {
        exp_all(self.grid.ln_hi.map(|l| (x * l).max(-800.0)))
    }

    /// The first collision's height from a flight of rate `r > 0` starting at the top:
    /// cell `j` holds `hi_j^r - lo_j^r`.
    fn first(&self, r: f64) -> Masses<N> {
        let p = self.powers(r);
        std::array::from_fn(|j| p[j] - if j == 0 { 0.0 } else { p[j - 1] })
    }

    /// A flight of rate `r >= 1` into the surface (`w` decreasing).
    fn down(&self, m: &mut Masses<N>, r: f64) {
        let g = &self.grid;
        let rho = self.ratios(r);
        // A_j = E[(lo / w)^r] for w uniform in cell j = [lo, hi]:
        // lo (1 - (lo / hi)^(r - 1)) / ((r - 1)(hi - lo)), where (lo / hi)^(r - 1) is
        // rho_j hi / lo; near r = 1 the difference cancels and the series of
        // -expm1(y) / x in y = (r - 1) ln(lo / hi) (|y| < 0.02 there) takes over.
        let x = r - 1.0;
        let stay: Masses<N> = if x > 1e-2 {
            let inv = 1.0 / x;
            std::array::from_fn(|j| g.lo_width[j] * (1.0 - rho[j] * g.hi_lo[j]) * inv)
        } else {
            std::array::from_fn(|j| {
                let (l, y) = (g.ln_ratio[j], x * g.ln_ratio[j]);
                -g.lo_width[j] * l * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0))))
            })
        };
        // S_j = sum over higher cells of what leaves them, scaled to cell j's top.
        let mut s = 0.0;
        for j in (1..N).rev() {
            let mj = m[j];
            m[j] = (1.0 - rho[j]) * s + mj * (1.0 - stay[j]);
            s = s * rho[j] + mj * stay[j];
        }
        m[0] += s; // the bottom cell keeps what reaches it (rho_0 = 0, A_0 = 0)
    }

    /// A flight of rate `l > 0` out of the surface (`w` increasing); what escapes is
    /// removed.
    fn up(&self, m: &mut Masses<N>, l: f64) {
        if !(l > 0.0) {
            m.fill(0.0); // straight up: nothing to hit
            return;
        }
        let g = &self.grid;
        let sigma = self.ratios(l);
        // B_j = E[(w / hi)^l] for w uniform in cell j: (hi - lo sigma) / ((l + 1)(hi - lo)).
        let inv = 1.0 / (l + 1.0);
        let reach: Masses<N> = std::array::from_fn(|j| (g.hi_width[j] - g.lo_width[j] * sigma[j]) * inv);
        let mut t = 0.0;
        for j in 0..N {
            let mj = m[j];
            m[j] = (1.0 - sigma[j]) * t + mj * (1.0 - reach[j]);
            t = t * sigma[j] + mj * reach[j];
        }
    }

    /// `E_j[w^L]` for `w` uniform in each cell: the escape probability towards a direction
    /// of Lambda `L` from a collision in cell `j` of the exit side. The exit direction is
    /// `wo` seen from its own side whatever the collision, so one table serves a whole eval.
    fn escape_table(&self, lambda: f64) -> Masses<N> {
        let (g, p) = (&self.grid, self.powers(lambda));
        let inv = 1.0 / (lambda + 1.0);
        std::array::from_fn(|j| {
            let below = if j == 0 { 0.0 } else { g.lo_width[j] * p[j - 1] };
            (g.hi_width[j] * p[j] - below) * inv
        })
    }

    /// The eval with the roulette on the grid's mass `m`: continue with probability
    /// `clamp(m / threshold, 0.05, 1)` (`threshold = 0`: no roulette, only in the tests,
    /// which compare grids along the same directions), and the number of directions it
    /// sampled.
    fn eval_grid(
        &self,
        wi: Vec3,
        wo: Vec3,
        mode: TransportMode,
        rng: &mut Stream,
        orders: &mut [Rgb],
        threshold: f64,
    ) -> (Rgb, u32) {
        let walk = self.walk();
        let mf = &self.microfacet;
        let (flip, e) = side_of(wi, self.eta);
        let mut w = Walk { flip, e, d: -(flip * wi), t: 0.0 };
        let inv_cos = 1.0 / wo.z.abs();
        let scale = walk.radiance_scale(wi, wo, mode);
        // Order 1 in closed form (the walk's masking is single's correlated one).
        let single = SingleDielectric { microfacet: *mf, eta: self.eta, correlated: true, pbrt_masking: false };
        let f1 = single.eval_pdf_world(wi, wo, mode).0;
        let mut f = if f1.is_finite() { f64::from(f1) } else { 0.0 };
        add_order(orders, 1, Rgb::splat(f as f32));
        if self.max_bounces < 2 {
            return (Rgb::splat(f as f32), 0);
        }
        let mut m = self.first(f64::from(-mf.lambda(w.d)));
        // Lambda of wo seen from its own side, the exit of every connection.
        let escape = self.escape_table(f64::from(mf.lambda_unsigned(wo)));
        let mut steps = 0;
        for k in 2..=self.max_bounces {
            steps += 1;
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
            if threshold > 0.0 {
                let q = (mass / threshold).clamp(0.05, 1.0);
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
        (Rgb::splat(f as f32), steps)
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
        self.eval_grid(wi, wo, mode, rng, orders, ROULETTE_THRESHOLD).0
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        self.walk().sample_local(wi, u, mode, rng)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.walk().mis_pdf(wi, wo)
    }
}

/// The measurements behind [`grid_boundary`]'s figures and `docs/RESULTS.md`'s bound on
/// what integrating the heights can gain (ignored: it takes minutes): the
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
            pf.eval_grid(wi, wo, TransportMode::Importance, &mut rng, &mut orders, 0.0);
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
        let surfaces = [
            (Distribution::Ggx, 1.0f32),
            (Distribution::Ggx, 2.0),
            (Distribution::Ggx, 0.1),
            (Distribution::Beckmann, 1.0),
            (Distribution::Ggx, 0.3),
        ];
        let mut worst = [0.0f64; 4];
        for (d, alpha) in surfaces {
            let mf = Microfacet::new(d, alpha, alpha).unwrap();
            for eta in [1.5f32, 1.0 / 2.4, 2.4] {
                for &(ti, pi, to, po) in &cases {
                    let (wi, wo) = (crate::direction_deg(ti, pi), crate::direction_deg(to, po));
                    let reference = run(&PositionFreeDielectric::<1024>::with_cells(mf, eta, 4), wi, wo, 3000);
                    let total: f64 = reference[1..].iter().sum();
                    if !(total > 0.0) {
                        continue;
                    }
                    let err = |v: &[f64; 4]| (1..4).map(|k| (v[k] - reference[k]).abs()).sum::<f64>() / total;
                    let f16 = run(&PositionFreeDielectric::<16>::with_cells(mf, eta, 4), wi, wo, 3000);
                    let f32_ = run(&PositionFreeDielectric::<32>::with_cells(mf, eta, 4), wi, wo, 3000);
                    let f64_ = run(&PositionFreeDielectric::<64>::with_cells(mf, eta, 4), wi, wo, 3000);
                    let rich =
                        |a: &[f64; 4], b: &[f64; 4]| -> [f64; 4] { std::array::from_fn(|k| (4.0 * b[k] - a[k]) / 3.0) };
                    let e = [err(&f32_), err(&f64_), err(&rich(&f16, &f32_)), err(&rich(&f32_, &f64_))];
                    worst.iter_mut().zip(&e).for_each(|(w, x)| *w = w.max(*x));
                    println!(
                        "{d:?} a{alpha} eta{eta:.3} {ti}/{to}: ms {total:.3e} | 32 {:.4} 64 {:.4} R16-32 {:.4} R32-64 {:.4}",
                        e[0], e[1], e[2], e[3]
                    );
                }
            }
        }
        println!("worst: 32 {:.4} 64 {:.4} R16-32 {:.4} R32-64 {:.4}", worst[0], worst[1], worst[2], worst[3]);
    }

    /// The variance of `E[walk | directions]` (the position-free estimate with its mass
    /// roulette off: the heights integrated, nothing else changed) over the walk's, the
    /// most any height integration can remove, and the directions each samples per eval
    /// (the walk stops at its escape, a height integration goes on while mass is left).
    #[test]
    #[ignore]
    fn rao_blackwell_bound() {
        let below = |t: f32, p: f32| {
            let v = crate::direction_deg(t, p);
            Vec3::new(v.x, v.y, -v.z)
        };
        let d = crate::direction_deg;
        let cases = [
            ("R out", d(40.0, 0.0), d(30.0, 180.0)),
            ("T enter", d(40.0, 0.0), below(30.0, 180.0)),
            ("T leave", below(40.0, 0.0), d(20.0, 180.0)),
            ("R in", below(40.0, 0.0), below(50.0, 90.0)),
        ];
        for alpha in [0.1f32, 0.2, 0.3, 0.6, 1.0] {
            let mf = Microfacet::new(Distribution::Ggx, alpha, alpha).unwrap();
            let pf = PositionFreeDielectric::new(mf, 1.5, 10);
            let walk = pf.walk();
            for (label, wi, wo) in cases {
                let n = 200_000u64;
                let moments = |f: &mut dyn FnMut(&mut Stream) -> (f64, u32)| {
                    let (mut s1, mut s2, mut steps) = (0.0f64, 0.0f64, 0u64);
                    for i in 0..n {
                        let (v, k) = f(&mut crate::sampling::stream(11, i));
                        s1 += v;
                        s2 += v * v;
                        steps += u64::from(k);
                    }
                    let m = s1 / n as f64;
                    (m, s2 / n as f64 - m * m, steps as f64 / n as f64)
                };
                let mode = TransportMode::Importance;
                let (_, v_rb, k_rb) = moments(&mut |rng| {
                    let (f, k) = pf.eval_grid(wi, wo, mode, rng, &mut [], 0.0);
                    (f64::from(f.x), k + 1)
                });
                let (_, v_pf, k_pf) = moments(&mut |rng| {
                    let (f, k) = pf.eval_grid(wi, wo, mode, rng, &mut [], ROULETTE_THRESHOLD);
                    (f64::from(f.x), k + 1)
                });
                let (_, v_walk, _) = moments(&mut |rng| (f64::from(walk.eval_local(wi, wo, mode, rng, &mut []).x), 0));
                let (_, _, k_walk) = moments(&mut |rng| {
                    let u = crate::bsdf::SampleValues::draw(rng);
                    (0.0, walk.sample_local(wi, u, mode, rng).map_or(0, |s| s.bounces))
                });
                println!(
                    "alpha {alpha} {label}: var(E[walk | dirs]) / var(walk) {:.3}, with the roulette {:.3}; directions per eval: walk {k_walk:.2}, integrated {k_rb:.2}, with the roulette {k_pf:.2}",
                    v_rb / v_walk,
                    v_pf / v_walk
                );
            }
        }
    }

    /// Efficiency `1 / (variance x time)` against the walk of the roulette thresholds and
    /// grid sizes, interleaved in chunks of 1000 evals.
    #[test]
    #[ignore]
    fn roulette_efficiency() {
        let below = |t: f32, p: f32| {
            let v = crate::direction_deg(t, p);
            Vec3::new(v.x, v.y, -v.z)
        };
        let d = crate::direction_deg;
        let cases = [
            ("R out", d(40.0, 0.0), d(30.0, 180.0)),
            ("T enter", d(40.0, 0.0), below(30.0, 180.0)),
            ("T leave", below(40.0, 0.0), d(20.0, 180.0)),
            ("R in", below(40.0, 0.0), below(50.0, 90.0)),
        ];
        let thresholds = [1.0f64, 0.3, 0.1, 0.03];
        for alpha in [0.1f32, 0.3, 1.0] {
            let mf = Microfacet::new(Distribution::Ggx, alpha, alpha).unwrap();
            let p64 = PositionFreeDielectric::new(mf, 1.5, 10);
            let p32 = PositionFreeDielectric::<32>::with_cells(mf, 1.5, 10);
            let p16 = PositionFreeDielectric::<16>::with_cells(mf, 1.5, 10);
            let walk = p64.walk();
            let mode = TransportMode::Importance;
            let mut logs = vec![0.0f64; 3 * thresholds.len()];
            for (label, wi, wo) in cases {
                let variants = 1 + 3 * thresholds.len();
                let mut acc = vec![[0.0f64; 3]; variants];
                let mut rngs: Vec<Stream> = (0..variants).map(|v| crate::sampling::stream(21, v as u64)).collect();
                for _ in 0..60 {
                    for v in 0..variants {
                        let rng = &mut rngs[v];
                        let t = std::time::Instant::now();
                        let (mut s1, mut s2) = (0.0, 0.0);
                        for _ in 0..1000 {
                            let f = if v == 0 {
                                walk.eval_local(wi, wo, mode, rng, &mut []).x
                            } else {
                                let (g, th) = ((v - 1) / thresholds.len(), thresholds[(v - 1) % thresholds.len()]);
                                match g {
                                    0 => p64.eval_grid(wi, wo, mode, rng, &mut [], th).0.x,
                                    1 => p32.eval_grid(wi, wo, mode, rng, &mut [], th).0.x,
                                    _ => p16.eval_grid(wi, wo, mode, rng, &mut [], th).0.x,
                                }
                            };
                            let f = f64::from(f);
                            s1 += f;
                            s2 += f * f;
                        }
                        acc[v][2] += t.elapsed().as_secs_f64();
                        acc[v][0] += s1;
                        acc[v][1] += s2;
                    }
                }
                let n = 60_000.0;
                let var = |a: &[f64; 3]| a[1] / n - (a[0] / n) * (a[0] / n);
                let mut line = format!("alpha {alpha} {label}:");
                for v in 1..variants {
                    let eff = var(&acc[0]) * acc[0][2] / (var(&acc[v]) * acc[v][2]);
                    logs[v - 1] += eff.ln() / cases.len() as f64;
                    let (g, th) = ((v - 1) / thresholds.len(), thresholds[(v - 1) % thresholds.len()]);
                    line += &format!(
                        " N{} t{th}: {eff:.2} (v {:.2} t {:.1})",
                        [64, 32, 16][g],
                        var(&acc[v]) / var(&acc[0]),
                        acc[v][2] / acc[0][2]
                    );
                }
                println!("{line}");
            }
            println!(
                "alpha {alpha} geometric means: {:?}",
                logs.iter().map(|l| format!("{:.2}", l.exp())).collect::<Vec<_>>()
            );
        }
    }
}
