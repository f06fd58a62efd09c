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

use crate::bsdf::{Bsdf, BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order};
use crate::materials::dielectric_fresnel;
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

/// The generalized half vector of a refraction from `a` (above, index 1) to `b` (below,
/// index `e`), facing up: `-(a + e b)` normalized. `None` unless the microfacet faces both.
#[inline]
fn refraction_half(a: Vec3, b: Vec3, e: f32) -> Option<Vec3> {
    let h = -(a + e * b);
    let h = if h.z < 0.0 { -h } else { h };
    let h = h.normalize();
    (h.is_finite() && h.z > 0.0 && a.dot(h) > 0.0 && b.dot(h) < 0.0).then_some(h)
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
    fn eval_pdf_frame(&self, a: Vec3, b: Vec3, e: f32) -> (f32, f32) {
        let mf = &self.microfacet;
        if b.z > 0.0 {
            let h = (a + b).normalize();
            if !(h.z > 0.0) {
                return (0.0, 0.0);
            }
            let (f_r, _) = dielectric_fresnel(a.dot(h).min(1.0), 1.0 / e);
            let f = f_r * mf.d(h) * self.g_reflect(a, b) / (4.0 * a.z * b.z);
            let pdf = f_r * mf.pdf_visible(a, h) / (4.0 * a.dot(h));
            (f, pdf)
        } else {
            let Some(h) = refraction_half(a, b, e) else { return (0.0, 0.0) };
            let (ah, bh) = (a.dot(h), b.dot(h));
            let (f_r, _) = dielectric_fresnel(ah.min(1.0), 1.0 / e);
            let t = 1.0 - f_r;
            let denom = (ah + e * bh) * (ah + e * bh);
            // dm / db: |b.h| e^2 / (a.h + e b.h)^2.
            let jacobian = e * e * bh.abs() / denom;
            let f = t * mf.d(h) * self.g_transmit(a, -b) * ah * jacobian / (a.z * b.z.abs());
            let pdf = t * mf.pdf_visible(a, h) * jacobian;
            (f, pdf)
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
                    let (f, pdf) = self.eval_pdf_frame(a, b, e);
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
        let (f, pdf) = self.eval_pdf_frame(a, b, e);
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { 1.0 / (e * e) } else { 1.0 };
        (f * scale, pdf)
    }
}

const DIELECTRIC_FLAGS: BsdfFlags = BsdfFlags::REFLECTION.union(BsdfFlags::TRANSMISSION).union(BsdfFlags::GLOSSY);

impl Bsdf for SingleDielectric {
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
        let (f, pdf) = self.eval_pdf_frame(a, b, e);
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
        })
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3) -> f32 {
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
    e: f32,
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
        let (f_r, cos_t) = dielectric_fresnel(c.min(1.0), 1.0 / w.e);
        if uc < f_r {
            w.d = (w.d + 2.0 * c * m).normalize();
        } else {
            // The refracted travel direction, then the other side's frame.
            let t_dir = refract(i, m, w.e, cos_t);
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
        let mf = &self.microfacet;
        let i = -w.d;
        let sigma = mf.projected_area(i);
        if !(sigma > 0.0) {
            return 0.0;
        }
        let b = w.flip * wo;
        if b.z > 0.0 {
            // Reflection on this side, then escape upwards from depth t.
            let h = (i + b).normalize();
            if !(h.z > 0.0) || i.dot(h) <= 0.0 {
                return 0.0;
            }
            let (f_r, _) = dielectric_fresnel(i.dot(h).min(1.0), 1.0 / w.e);
            f_r * mf.d(h) / (4.0 * sigma) * (-mf.lambda(b) * w.t).exp()
        } else {
            // Refraction into the other side, then escape from its depth.
            let Some(h) = refraction_half(i, b, w.e) else { return 0.0 };
            let (ih, bh) = (i.dot(h), b.dot(h));
            let (f_r, _) = dielectric_fresnel(ih.min(1.0), 1.0 / w.e);
            let jacobian = w.e * w.e * bh.abs() / ((ih + w.e * bh) * (ih + w.e * bh));
            let phase = (1.0 - f_r) * ih * mf.d(h) / sigma * jacobian;
            phase * (-mf.lambda(-b) * other_depth(w.t)).exp()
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
        SingleDielectric { microfacet: self.microfacet, eta: self.eta, correlated: true }.pdf_local(wi, wo)
    }
}

impl Bsdf for Heitz2016Dielectric {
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
                    return Some(s);
                }
            }
        }
        None // more collisions than max_bounces: discarded, as the conductor walk does
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3) -> f32 {
        self.mis_pdf(wi, wo)
    }
}
