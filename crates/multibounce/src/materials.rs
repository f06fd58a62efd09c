//! The renderer's non-microfacet materials behind the same [`crate::Bsdf`] trait as every model:
//! a Lambertian reflector and a smooth dielectric interface.

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order};
use crate::sampling::{Stream, cosine_hemisphere};
use crate::spectrum::Rgb;
use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

/// A Lambertian reflector of albedo `albedo` (each channel in `[0, 1]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lambertian {
    pub albedo: Rgb,
}

impl LocalModel for Lambertian {
    fn name(&self) -> &'static str {
        "diffuse"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::DIFFUSE | BsdfFlags::RECIPROCAL
    }

    fn eval_local(&self, _: Vec3, _: Vec3, _: TransportMode, _: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let f = self.albedo * FRAC_1_PI;
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, _: Vec3, u: SampleValues, _: TransportMode, _: &mut Stream) -> Option<BsdfSample> {
        let wo = cosine_hemisphere(u.u[0], u.u[1]);
        let lobe = BsdfFlags::REFLECTION | BsdfFlags::DIFFUSE;
        Some(BsdfSample {
            wo,
            weight: self.albedo,
            pdf: wo.z * FRAC_1_PI,
            pdf_is_density: true,
            lobe,
            bounces: 1,
            eta: 1.0,
        })
    }

    fn pdf_local(&self, _: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        wo.z * FRAC_1_PI
    }
}

/// A smooth dielectric interface: index of refraction `eta` inside (the `-z` side of the
/// local frame) relative to outside. Directions on both sides are valid: `wi.z > 0` is
/// outside. Sampling chooses reflection with the dielectric Fresnel reflectance by `uc`,
/// else refraction (total internal reflection reflects always); both are delta lobes, so
/// `eval` and `pdf` are zero. Radiance transport divides a refracted weight by the squared
/// relative index `(eta_t / eta_i)^2` (radiance is compressed into the denser medium);
/// importance transport does not (pbrt-v4's convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothDielectric {
    pub eta: f32,
}

/// Unpolarised Fresnel reflectance of a dielectric interface for incidence cosine
/// `cos_i > 0` and relative index `eta_rel = eta_i / eta_t`; 1 under total internal
/// reflection. Returns `(R, cos_t)`. Computed in f64 ([`dielectric_fresnel_f64`]): near the
/// critical angle `cos_t^2 = 1 - eta_rel^2 (1 - cos_i^2)` cancels, and f32 loses digits
/// there.
#[must_use]
#[inline]
pub fn dielectric_fresnel(cos_i: f32, eta_rel: f32) -> (f32, f32) {
    let (r, cos_t) = dielectric_fresnel_f64(f64::from(cos_i), f64::from(eta_rel));
    (r as f32, cos_t as f32)
}

/// [`dielectric_fresnel`] in f64.
#[must_use]
#[inline]
pub fn dielectric_fresnel_f64(cos_i: f64, eta_rel: f64) -> (f64, f64) {
    let sin2_t = eta_rel * eta_rel * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return (1.0, 0.0);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (eta_rel * cos_i - cos_t) / (eta_rel * cos_i + cos_t);
    let rp = (cos_i - eta_rel * cos_t) / (cos_i + eta_rel * cos_t);
    (0.5 * (rs * rs + rp * rp), cos_t)
}

impl LocalModel for SmoothDielectric {
    fn name(&self) -> &'static str {
        "dielectric"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::TRANSMISSION | BsdfFlags::SPECULAR
    }

    fn eval_local(&self, _: Vec3, _: Vec3, _: TransportMode, _: &mut Stream, _: &mut [Rgb]) -> Rgb {
        Rgb::ZERO
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, _: &mut Stream) -> Option<BsdfSample> {
        let entering = wi.z > 0.0;
        let eta_rel = if entering { 1.0 / self.eta } else { self.eta };
        let cos_i = wi.z.abs();
        let (r, cos_t) = dielectric_fresnel(cos_i, eta_rel);
        let sample = |wo: Vec3, weight: f32, lobe: BsdfFlags, eta: f32| BsdfSample {
            wo,
            weight: Rgb::splat(weight),
            pdf: 0.0,
            pdf_is_density: true,
            lobe: lobe | BsdfFlags::SPECULAR,
            bounces: 1,
            eta,
        };
        if u.uc < r {
            return Some(sample(Vec3::new(-wi.x, -wi.y, wi.z), 1.0, BsdfFlags::REFLECTION, 1.0));
        }
        // Refraction: -eta_rel wi + (eta_rel cos_i - cos_t) n, n the normal on wi's side.
        let n = if entering { Vec3::Z } else { -Vec3::Z };
        let wo = (-eta_rel * wi + (eta_rel * cos_i - cos_t) * n).normalize();
        let scale = if mode == TransportMode::Radiance { eta_rel * eta_rel } else { 1.0 };
        Some(sample(wo, scale, BsdfFlags::TRANSMISSION, 1.0 / eta_rel))
    }

    fn pdf_local(&self, _: Vec3, _: Vec3, _: TransportMode) -> f32 {
        0.0
    }
}
