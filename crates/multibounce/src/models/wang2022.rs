//! `wang2022`: the position-free multiple-bounce conductor BRDF of Wang, Jin, Fan, Yang,
//! Holzschuch and Yan, "Position-free Multiple-bounce Computations for Smith Microfacet
//! BSDFs", SIGGRAPH 2022.
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `params` | | microfacet, Fresnel, bounce limit, roulette depth (as every model) |
//! | `estimator` | `Mis` | eval: unidirectional with a reverse last step (as `cui2023`), unidirectional, or bidirectional |
//! | `correlated` | true | height-correlated local shadowing; false: products of G1 |
//!
//! The same vertex terms as `cui2023`, but the path term is a product of *local*
//! shadowing factors instead of the exact segment term (with `in` the travel direction
//! arriving at a vertex, `out` the one leaving it):
//! - middle vertex, `out` downward: `1 / |Lambda(in)|`;
//! - middle vertex, `out` upward: `1/|Lambda(in)| - 1/(|Lambda(in)| + Lambda(out))`
//!   (uncorrelated: `G1(in) (1 - G1(out))` with `G1(in) = 1/|Lambda(in)|`);
//! - last vertex towards `wo`: `1 / (|Lambda(in)| + Lambda(wo))` (uncorrelated: `G1(in) G1(wo)`).
//!
//! Exact for one bounce (it is `single` there); **biased** for two or more, because the
//! heights of consecutive segments are treated as independent. MIS pdf: single-bounce VNDF
//! pdf plus `cos(theta_o)`.

use crate::bsdf::LocalModel;
use crate::bsdf::{Bsdf, BsdfFlags, BsdfSample, Params, SampleValues, TransportMode};
use crate::models::position_free::{Estimator, PathTerm, Sampler, eval_bdpt, eval_mis, eval_pt, sample_walk};
use crate::models::single::Single;
use crate::sampling::{Stream, cosine_hemisphere};
use crate::segment::{MAX_BOUNCES, SMALL_CAP};
use crate::spectrum::Rgb;
use glam::Vec3;

/// The Wang et al. 2022 model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wang2022 {
    pub params: Params,
    pub estimator: Estimator,
    pub correlated: bool,
}

impl Wang2022 {
    /// Height-correlated local shadowing, unidirectional eval.
    #[must_use]
    pub fn new(params: Params) -> Self {
        Self { params, estimator: Estimator::default(), correlated: true }
    }
}

/// Wang's product of local shadowing factors, read incrementally.
#[derive(Clone, Copy, Debug)]
pub struct LocalShadowing<const CORRELATED: bool> {
    lambda_o: f32,
    last: Option<f32>,
    product: f32,
}

impl<const CORRELATED: bool> PathTerm for LocalShadowing<CORRELATED> {
    fn start(lambda_o: f32) -> Self {
        Self { lambda_o, last: None, product: 1.0 }
    }

    fn push(&mut self, lambda: f32) {
        if let Some(l_in) = self.last {
            // |Lambda| of a vertical upward direction is 0; keep the factor finite.
            let l_in = l_in.abs().max(f32::MIN_POSITIVE);
            let g_in = 1.0 / l_in;
            self.product *= if lambda < 0.0 {
                g_in
            } else if CORRELATED {
                g_in - 1.0 / (l_in + lambda)
            } else {
                g_in * (1.0 - 1.0 / (1.0 + lambda))
            };
        }
        self.last = Some(lambda);
    }

    fn value(&self) -> f32 {
        match self.last {
            None => 0.0,
            Some(l_in) if CORRELATED => self.product / (l_in.abs() + self.lambda_o),
            Some(l_in) => self.product / (l_in.abs().max(f32::MIN_POSITIVE) * (1.0 + self.lambda_o)),
        }
    }
}

impl LocalModel for Wang2022 {
    fn name(&self) -> &'static str {
        "wang2022"
    }

    /// Not reciprocal (its local shadowing depends on which end the walk starts from):
    /// importance transport evaluates the adjoint `f(wo, wi)`, and samples the mixture of
    /// its MIS pdf exactly with the adjoint as the weight.
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY | BsdfFlags::STOCHASTIC
    }

    fn max_bounces(&self) -> u32 {
        self.params.max_bounces()
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let (wi, wo) = if mode == TransportMode::Importance { (wo, wi) } else { (wi, wo) };
        let p = &self.params;
        let small = p.max_bounces() <= SMALL_CAP as u32;
        match (self.estimator, self.correlated) {
            (Estimator::Pt, true) => eval_pt::<LocalShadowing<true>>(p, Sampler::Walk, wi, wo, rng, orders),
            (Estimator::Pt, false) => eval_pt::<LocalShadowing<false>>(p, Sampler::Walk, wi, wo, rng, orders),
            (Estimator::Bdpt, true) if small => {
                eval_bdpt::<LocalShadowing<true>, { SMALL_CAP + 1 }>(p, wi, wo, rng, orders)
            }
            (Estimator::Bdpt, false) if small => {
                eval_bdpt::<LocalShadowing<false>, { SMALL_CAP + 1 }>(p, wi, wo, rng, orders)
            }
            (Estimator::Bdpt, true) => eval_bdpt::<LocalShadowing<true>, { MAX_BOUNCES + 1 }>(p, wi, wo, rng, orders),
            (Estimator::Bdpt, false) => eval_bdpt::<LocalShadowing<false>, { MAX_BOUNCES + 1 }>(p, wi, wo, rng, orders),
            (Estimator::Mis, true) => {
                eval_mis::<LocalShadowing<true>>(p, wi, wo, p.microfacet.lambda_unsigned(wi), None, rng, orders).0
            }
            (Estimator::Mis, false) => {
                eval_mis::<LocalShadowing<false>>(p, wi, wo, p.microfacet.lambda_unsigned(wi), None, rng, orders).0
            }
        }
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let p = &self.params;
        let lobe = BsdfFlags::REFLECTION | BsdfFlags::GLOSSY;
        if mode == TransportMode::Importance {
            // Half VNDF, half cosine: an exact density, the adjoint eval as the weight.
            let wo = if u.uc < 0.5 {
                Single::new(p.microfacet, p.fresnel).sample_from(wi, u.u[0], u.u[1])?.wo
            } else {
                cosine_hemisphere(u.u[0], u.u[1])
            };
            let density = 0.5 * self.pdf_local(wi, wo, mode);
            let f = self.eval_with(wi, wo, mode, rng, &mut []);
            let weight = f * (wo.z / density);
            let pdf = self.pdf(wi, wo);
            return Some(BsdfSample { wo, weight, pdf, pdf_is_density: false, lobe, bounces: 1, eta: 1.0 });
        }
        let (wo, weight, bounces) = match (p.max_bounces() <= SMALL_CAP as u32, self.correlated) {
            (true, true) => sample_walk::<LocalShadowing<true>, SMALL_CAP>(p, wi, u.u, rng)?,
            (true, false) => sample_walk::<LocalShadowing<false>, SMALL_CAP>(p, wi, u.u, rng)?,
            (false, true) => sample_walk::<LocalShadowing<true>, MAX_BOUNCES>(p, wi, u.u, rng)?,
            (false, false) => sample_walk::<LocalShadowing<false>, MAX_BOUNCES>(p, wi, u.u, rng)?,
        };
        let pdf = self.pdf_local(wi, wo, mode);
        Some(BsdfSample { wo, weight, pdf, pdf_is_density: false, lobe, bounces, eta: 1.0 })
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        crate::models::cui2023::lambert_pdf(&self.params.microfacet, wi, wo)
    }
}

/// The registry's constructor.
pub(crate) fn build(params: Params, options: crate::Options) -> crate::models::Model {
    crate::models::Model::Wang2022(Wang2022 {
        params,
        estimator: options.estimator.unwrap_or_default(),
        correlated: !options.uncorrelated,
    })
}
