//! `heitz2016`: the stochastic random walk of Heitz, Hanika, d'Eon and Dachsbacher,
//! "Multiple-Scattering Microfacet BSDFs with the Smith Model", SIGGRAPH 2016, for
//! conductors, simulated in optical depth `tau = -ln C1(h)` (MODEL.md section 3).
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `params.microfacet` | | GGX or Beckmann, anisotropic |
//! | `params.fresnel` | | Fresnel at every collision |
//! | `params.max_bounces` | 10 | paths with more collisions are discarded |
//!
//! In tau the microsurface is a homogeneous half-space with extinction `|Lambda(d)|` along
//! travel direction `d`, whatever the height distribution: the first collision is at
//! `tau ~ Exp(|Lambda(-wi)|)`, each collision reflects by a visible normal, and an upward
//! flight escapes when its Exp(Lambda) length exceeds the depth. Eval sums, over the
//! collisions of a walk from `wi`, the phase function towards `wo` times the masking
//! `exp(-Lambda(wo) tau)` from that depth. Unbiased; the independent cross-check of the
//! position-free estimators, which never use depths.

use crate::bsdf::LocalModel;
use crate::bsdf::{
    BsdfFlags, BsdfSample, Params, Reflection, SampleValues, TransportMode, add_order, reflect_random, vertex,
};
use crate::models::cui2023::lambert_pdf;
use crate::models::position_free::random_walk_sample;
use crate::sampling::{Stream, exponential};
use crate::spectrum::Rgb;
use glam::Vec3;

/// The Heitz et al. 2016 random walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heitz2016 {
    pub params: Params,
}

impl Heitz2016 {
    /// The model.
    #[must_use]
    pub fn new(params: Params) -> Self {
        Self { params }
    }
}

/// Free flight along `d` (signed Lambda `lambda`) from depth `tau`: the new depth, or
/// `None` if the flight escapes through `tau = 0`.
#[inline]
pub(crate) fn flight(rng: &mut Stream, tau: f32, d: Vec3, lambda: f32) -> Option<f32> {
    if d.z > 0.0 {
        if !(lambda > 0.0) {
            return None; // straight up: nothing to hit
        }
        let s = exponential(rng, lambda);
        if s >= tau { None } else { Some(tau - s) }
    } else {
        Some(tau + exponential(rng, -lambda))
    }
}

impl LocalModel for Heitz2016 {
    fn name(&self) -> &'static str {
        "heitz2016"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY | BsdfFlags::STOCHASTIC | BsdfFlags::RECIPROCAL
    }

    fn max_bounces(&self) -> u32 {
        self.params.max_bounces()
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, _: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let Params { microfacet: mf, fresnel, .. } = &self.params;
        let lambda_o = mf.lambda(wo);
        let mut d = -wi;
        let mut lambda = mf.lambda(d);
        let mut tau = exponential(rng, -lambda);
        let mut throughput = Rgb::ONE;
        let mut f = Rgb::ZERO;
        let inv_cos_o = 1.0 / wo.z;
        for k in 1..=self.params.max_bounces() {
            // Phase function towards wo is v(d, wo) / |Lambda(d)|; masking from depth tau.
            let c = throughput * vertex(mf, fresnel, d, wo) * ((-lambda_o * tau).exp() / lambda.abs());
            f += c;
            add_order(orders, k, c * inv_cos_o);
            if k == self.params.max_bounces() {
                break;
            }
            let Some(Reflection { next, cos: c, .. }) = reflect_random(mf, d, rng) else {
                break;
            };
            if next.z >= wo.z {
                break; // no later collision can reflect into wo
            }
            lambda = mf.lambda(next);
            match flight(rng, tau, next, lambda) {
                Some(t) => tau = t,
                None => break,
            }
            // The Fresnel factor only for a path that goes on to another collision.
            throughput *= fresnel.eval(c);
            d = next;
        }
        f * inv_cos_o
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, _: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let (wo, weight, bounces) = random_walk_sample(&self.params, wi, u.u, rng)?;
        // `sample` checks wo and the pdf afterwards: no second input check here.
        let pdf = self.pdf_local(wi, wo, TransportMode::Radiance);
        Some(BsdfSample::walk(wo, weight, pdf, bounces))
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        lambert_pdf(&self.params.microfacet, wi, wo)
    }
}

/// The registry's constructor: the conductor walk, or with a dielectric Fresnel the walk
/// through both media.
pub(crate) fn build(params: Params, _: crate::Options) -> crate::models::Model {
    use crate::models::Model;
    match params.fresnel {
        crate::Fresnel::Dielectric { eta } => {
            Model::Heitz2016Dielectric(crate::models::dielectric::Heitz2016Dielectric {
                microfacet: params.microfacet,
                eta,
                max_bounces: params.max_bounces(),
            })
        }
        _ => Model::Heitz2016(Heitz2016::new(params)),
    }
}
