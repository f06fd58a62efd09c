//! `single`: single-bounce Cook-Torrance microfacet reflection.
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `microfacet` | | GGX or Beckmann, anisotropic |
//! | `fresnel` | | Fresnel at the half vector |
//! | `correlated` | true | height-correlated `G2 = 1/(1 + Lambda_i + Lambda_o)`; false: `G1(wi) G1(wo)` (Mitsuba's form) |
//!
//! `f = F(wi.h) D(h) G / (4 cos_i cos_o)`, sampled by visible normals of `wi` with the
//! exact pdf `D(h) G1(wi) / (4 cos_i)`. Unbiased for the single-scattering Smith model; it
//! loses the energy of every higher order (MODEL.md section 7).

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order, upward, vertex_with_d};
use crate::fresnel::Fresnel;
use crate::microfacet::{Distribution, Microfacet};
use crate::sampling::Stream;
use crate::segment::s1;
use crate::spectrum::{Rgb, is_valid};
use glam::Vec3;

/// Single-bounce microfacet conductor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Single {
    pub microfacet: Microfacet,
    pub fresnel: Fresnel,
    pub correlated: bool,
}

impl Single {
    /// Height-correlated single bounce.
    #[must_use]
    pub fn new(microfacet: Microfacet, fresnel: Fresnel) -> Self {
        Self { microfacet, fresnel, correlated: true }
    }

    /// `(G1(wi), G)` for upward `wi`, `wo`, with one Lambda of `wi` (Beckmann; GGX takes
    /// the closed forms of [`Single::value_pdf_ggx`]). G2 is written as the one-segment
    /// term `S1(-wi, wo)`, the same float operations as the first connection of the
    /// multiple-bounce estimators (`Lambda(-wi) = -1 - Lambda(wi)` exactly).
    #[inline]
    fn masking(&self, wi: Vec3, wo: Vec3) -> (f32, f32) {
        let mf = &self.microfacet;
        let lambda_i = mf.lambda_unsigned(wi);
        let g1_i = 1.0 / (1.0 + lambda_i);
        (g1_i, if self.correlated { s1(-1.0 - lambda_i, mf.lambda(wo)) } else { g1_i * mf.g1(wo) })
    }

    /// The exact VNDF sampling pdf `D(h) G1(wi) / (4 cos_i)` of `wo`.
    #[must_use]
    #[inline]
    pub fn vndf_pdf(mf: &Microfacet, wi: Vec3, wo: Vec3) -> f32 {
        if !upward(wi) || !upward(wo) {
            return 0.0;
        }
        let h = wi + wo;
        let d = mf.d_half(h, h.length_squared());
        match mf.distribution() {
            Distribution::Ggx => ggx_vndf_density(d, wi.z, mf.stretched_length(wi)),
            Distribution::Beckmann => vndf_density(d, mf.g1(wi), wi.z),
        }
    }

    /// `f(wi, wo)` and the VNDF pdf for upward `wi`, `wo`, sharing the half vector, D and
    /// Lambda(wi) (the same float operations as [`Single::vndf_pdf`] for the pdf).
    #[inline(always)]
    fn value_pdf(&self, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        if self.microfacet.distribution() == Distribution::Ggx {
            return self.value_pdf_ggx(wi, wo);
        }
        let (v, dm) = vertex_with_d(&self.microfacet, &self.fresnel, -wi, wo);
        let (g1_i, shadowing) = self.masking(wi, wo);
        (v * shadowing / wo.z, vndf_density(dm, g1_i, wi.z))
    }

    /// [`Single::value_pdf`] for GGX, where Smith's terms have closed forms in the lengths
    /// `s = |(ax x, ay y, z)|` of the stretched directions (`1 + 2 Lambda(w) = s / z`):
    /// `G1(wi) = 2 zi / (zi + si)`, `G2 = 2 zi zo / (si zo + so zi)`, so that
    /// `D G2 / (4 zi zo) = D / (2 (si zo + so zi))` and the pdf `D G1(wi) / (4 zi)` is
    /// `D / (2 (zi + si))` (the height-correlated visibility term of Heitz 2014, section 6):
    /// two square roots and two divisions where the Lambda form takes two of each and five
    /// divisions. Together with D from the unnormalised half vector and the Fresnel term
    /// from `cos^2`, nothing is normalised.
    #[inline(always)]
    fn value_pdf_ggx(&self, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        let mf = &self.microfacet;
        let h = wi + wo;
        let d = mf.d_half(h, h.length_squared());
        let (si, so) = (mf.stretched_length(wi), mf.stretched_length(wo));
        let v = if self.correlated { d / (2.0 * (si * wo.z + so * wi.z)) } else { d / ((wi.z + si) * (wo.z + so)) };
        // (wi.m)^2 = (wi.h)^2 / h.h = (wi.h) / 2 for unit wi, wo.
        (self.fresnel.eval_cos2(0.5 * wi.dot(h)) * v, ggx_vndf_density(d, wi.z, si))
    }
}

/// GGX's VNDF pdf `D G1(wi) / (4 cos_i) = D / (2 (cos_i + s_i))` (0 where not finite).
#[inline(always)]
fn ggx_vndf_density(d: f32, cos_i: f32, s_i: f32) -> f32 {
    let p = d / (2.0 * (cos_i + s_i));
    if p.is_finite() { p } else { 0.0 }
}

/// The VNDF pdf `D(m) G1(wi) / (4 cos_i)` from its parts (0 where not finite).
#[inline]
fn vndf_density(d: f32, g1_i: f32, cos_i: f32) -> f32 {
    let p = d * g1_i / (4.0 * cos_i);
    if p.is_finite() { p } else { 0.0 }
}

impl LocalModel for Single {
    fn name(&self) -> &'static str {
        "single"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY | BsdfFlags::RECIPROCAL
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, _: TransportMode, _: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let f = self.value_pdf(wi, wo).0;
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, _: TransportMode, _: &mut Stream) -> Option<BsdfSample> {
        self.sample_from(wi, u.u[0], u.u[1])
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        Self::vndf_pdf(&self.microfacet, wi, wo)
    }

    /// `eval` and `pdf` in one pass (the same float operations as each alone: next-event
    /// estimation calls this).
    fn eval_pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode, _: &mut Stream) -> (Rgb, f32) {
        self.value_pdf(wi, wo)
    }
}

impl Single {
    /// The VNDF sample for the uniforms `(u1, u2)`: `sample()` without the stream, for
    /// deterministic quadratures over the sampling square.
    #[must_use]
    pub fn sample_from(&self, wi: Vec3, u1: f32, u2: f32) -> Option<BsdfSample> {
        if !upward(wi) {
            return None;
        }
        let mf = &self.microfacet;
        let m = mf.sample_visible(wi, u1, u2);
        let c = wi.dot(m);
        let wo = (2.0 * c * m - wi).normalize();
        if !upward(wo) {
            return None;
        }
        // f cos / p = F G / G1(wi): D and the half-vector Jacobian cancel. The pdf is
        // D(m) G1(wi) / (4 cos_i) at the sampled normal (the half vector of wi, wo).
        let (gain, pdf) = if mf.distribution() == Distribution::Ggx {
            // G / G1(wi) in the stretched lengths (see `value_pdf_ggx`).
            let (si, so) = (mf.stretched_length(wi), mf.stretched_length(wo));
            let gain =
                if self.correlated { wo.z * (wi.z + si) / (si * wo.z + so * wi.z) } else { 2.0 * wo.z / (wo.z + so) };
            (gain, ggx_vndf_density(mf.d(m), wi.z, si))
        } else {
            let (g1_i, shadowing) = self.masking(wi, wo);
            (shadowing / g1_i, vndf_density(mf.d(m), g1_i, wi.z))
        };
        let weight = self.fresnel.eval(c) * gain;
        if !is_valid(weight) {
            return None; // grazing wi where G1 underflows: a null set
        }
        let lobe = BsdfFlags::REFLECTION | BsdfFlags::GLOSSY;
        Some(BsdfSample { wo, weight, pdf, pdf_is_density: true, lobe, bounces: 1, eta: 1.0 })
    }
}

/// The registry's constructor: the conductor, or with a dielectric Fresnel Walter et al.'s
/// reflection and transmission ([`crate::models::dielectric::SingleDielectric`]).
pub(crate) fn build(params: crate::Params, options: crate::Options) -> crate::models::Model {
    use crate::models::Model;
    let (microfacet, correlated) = (params.microfacet, !options.uncorrelated);
    match params.fresnel {
        Fresnel::Dielectric { eta } => Model::SingleDielectric(crate::models::dielectric::SingleDielectric {
            microfacet,
            eta,
            correlated,
            pbrt_masking: options.pbrt_masking,
        }),
        fresnel => Model::Single(Single { microfacet, fresnel, correlated }),
    }
}
