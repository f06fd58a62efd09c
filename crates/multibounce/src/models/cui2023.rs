//! `cui2023`: the exact multiple-bounce Smith conductor BRDF of Cui, Pan, Yang, Zhang,
//! Yan and Wang, "Multiple-bounce Smith Microfacet BRDFs using the Invariance Principle",
//! SIGGRAPH Asia 2023.
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `params.microfacet` | | GGX or Beckmann, anisotropic |
//! | `params.fresnel` | | Fresnel at every vertex |
//! | `params.max_bounces` | 10 | bounce limit K (1..=256) |
//! | `params.rr_depth` | 3 | bounce count from which roulette may end the eval walk |
//! | `estimator` | `Mis` | eval estimator: unidirectional with a reverse last step (`Mis`), unidirectional (`Pt`) or bidirectional (`Bdpt`) |
//! | `sampler` | `Walk` | sampler and roulette: the random walk (default) or the paper's Algorithm 2 and released roulette |
//! | `pdf` | `Lambert` | MIS pdf: single-bounce VNDF pdf plus `cos / pi` (it wins at equal time), or plus the paper's half-space H-function lobe |
//!
//! `f cos_o = sum_k int prod v(d_i, d_{i+1}) S(d0..dk)` (Eq. 1 of the supplementary), with
//! the exact segment term of [`crate::segment`]. Estimators:
//! - eval, default (`--estimator mis`): the unidirectional walk below plus one reverse
//!   sample from `wo` as a second strategy for the last direction of every path, balance
//!   heuristic (`eval_mis`);
//! - eval, `--estimator pt`: the unidirectional walk of Algorithm 3 (VNDF reflection from
//!   `-wi`, a connection to `wo` at every vertex). With the default [`Sampler::Walk`] its
//!   only roulette is the exit roulette: after an upward direction continue with
//!   probability `Lambda / (1 + Lambda)`, as the random walk escapes; a depth roulette on
//!   top only added variance (`docs/RESULTS.md`). [`Sampler::Paper`] uses the released
//!   code's `clamp(S, 0.3, 0.95)` from `rr_depth` on, and takes this estimator in place
//!   of the default `mis` (the paper's own setting; `bdpt` stays `bdpt`);
//! - eval, `--estimator bdpt`: the bidirectional estimator of Wang et al. 2022 with this
//!   segment term (`eval_bdpt`);
//! - sample, [`Sampler::Walk`] (default): the random walk in optical depth, whose weight is
//!   exactly the Fresnel product, with the model's own MIS pdf. The balance-heuristic
//!   weights of a renderer still sum to one (the pdf is deterministic and the same in both
//!   strategies), so the estimate stays unbiased; the Algorithm 2 weight has 200-6000x
//!   the variance;
//! - sample, [`Sampler::Paper`]: Algorithm 2 (VNDF walk; at an upward direction exit with
//!   probability `G1`; weight `prod F |Lambda| S / p(exit decisions)`).
//!
//! All are unbiased for the Smith multiple-scattering model truncated at K bounces.

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, EvalPdfSample, Params, SampleValues, TransportMode};
use crate::models::position_free::{
    Estimator, PathTerm, Sampler, Step, eval_bdpt, eval_mis, eval_pt, random_walk_from, random_walk_sample, sample_walk,
};
use crate::models::single::Single;
use crate::sampling::Stream;
use crate::segment::{MAX_BOUNCES, SMALL_CAP, SegmentTerm};
use crate::spectrum::Rgb;
use glam::Vec3;

/// Which deterministic pdf `pdf()` and `sample()` report for MIS. The sampler is the
/// random walk whatever this says; the pdf only shares the weight between the renderer's
/// strategies (any deterministic positive function keeps the estimate unbiased).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MisPdf {
    /// Single-bounce VNDF pdf plus `(a / 4 pi) (H(mu_i) H(mu_o) - 1) / (mu_i + mu_o)`
    /// (MODEL.md section 6, with the corrected H): the paper's.
    HFunction,
    /// Single-bounce VNDF pdf plus `cos(theta_o) / pi`: the default, lower noise at equal
    /// time than the H-function lobe on the `mis`, `paper` and `spheres` scenes
    /// (`docs/RESULTS.md`). This lobe integrates to 1 at every roughness, the H-function
    /// lobe to about 0.006, 0.09 and 0.9 at alpha 0.15, 0.5 and 1 (`mu_i = 0.5`), and that
    /// one weights grazing directions where this one weights the normal; which of these
    /// wins the scenes is measured, not derived.
    #[default]
    Lambert,
}

impl std::str::FromStr for MisPdf {
    type Err = crate::ParamError;
    /// The command line's names: `h-function` (also `h`, `hfunction`) or `lambert` (also
    /// `single+lambert`), any case.
    fn from_str(s: &str) -> Result<Self, crate::ParamError> {
        match s.to_ascii_lowercase().as_str() {
            "h-function" | "h" | "hfunction" => Ok(Self::HFunction),
            "lambert" | "single+lambert" => Ok(Self::Lambert),
            _ => Err(crate::ParamError::Unknown {
                what: "MIS pdf",
                value: crate::error::cut(s),
                accepted: "h-function, lambert",
            }),
        }
    }
}

impl std::fmt::Display for MisPdf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::HFunction => "h-function",
            Self::Lambert => "lambert",
        })
    }
}

/// The Cui et al. 2023 model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cui2023 {
    pub params: Params,
    pub pdf: MisPdf,
    pub estimator: Estimator,
    pub sampler: Sampler,
}

impl Cui2023 {
    /// The model with its defaults: the single + Lambert MIS pdf, the `mis` estimator, the walk sampler.
    #[must_use]
    pub fn new(params: Params) -> Self {
        Self { params, pdf: MisPdf::default(), estimator: Estimator::default(), sampler: Sampler::Walk }
    }

    /// The MIS pdf for upward `wi`, `wo` with `Lambda(wi) = lambda_i`: the VNDF pdf
    /// `D(h) G1(wi) / (4 cos_i)` (`h` the half vector) plus the multiple-bounce lobe.
    #[inline]
    fn mis_pdf(&self, wi: Vec3, wo: Vec3, lambda_i: f32) -> f32 {
        let h = wi + wo;
        self.mis_pdf_with(wi, wo, lambda_i, self.params.microfacet.d_half(h, h.length_squared()))
    }

    /// [`Cui2023::mis_pdf`] given `D(h)` of the half vector `h = wi + wo`.
    #[inline]
    fn mis_pdf_with(&self, wi: Vec3, wo: Vec3, lambda_i: f32, d_h: f32) -> f32 {
        let mf = &self.params.microfacet;
        let single = d_h / (4.0 * wi.z * (1.0 + lambda_i));
        let single = if single.is_finite() { single } else { 0.0 };
        match self.pdf {
            MisPdf::HFunction => single + h_lobe(mf.alpha(), wi.z, wo.z),
            MisPdf::Lambert => single + wo.z * std::f32::consts::FRAC_1_PI,
        }
    }
}

impl<const CAP: usize> PathTerm for SegmentTerm<CAP> {
    fn start(lambda_o: f32) -> Self {
        Self::new(lambda_o)
    }
    fn push(&mut self, lambda: f32) {
        SegmentTerm::push(self, lambda);
    }
    fn value(&self) -> f32 {
        SegmentTerm::value(self)
    }
    fn peek(&self, lambda: f32) -> f32 {
        SegmentTerm::peek(self, lambda)
    }
}

/// Chandrasekhar's H-function approximation for isotropic scattering of albedo `a`:
/// `H(mu) = (1 + 2 mu) / (1 + 2 mu sqrt(1 - a))`.
#[must_use]
#[inline]
pub fn h_function(mu: f32, a: f32) -> f32 {
    (1.0 + 2.0 * mu) / (1.0 + 2.0 * mu * (1.0 - a).sqrt())
}

/// The multiple-scattering MIS lobe of MODEL.md section 6:
/// `(a / 4 pi) (H(mu_i) H(mu_o) - 1) / (mu_i + mu_o)`, `a = min((ax + ay) / 2, 0.975)`.
#[must_use]
#[inline]
pub fn h_lobe(alpha: (f32, f32), mu_i: f32, mu_o: f32) -> f32 {
    let a = (0.5 * (alpha.0 + alpha.1)).min(0.975);
    let hh = h_function(mu_i, a) * h_function(mu_o, a);
    (a * std::f32::consts::FRAC_1_PI * 0.25 * (hh - 1.0) / (mu_i + mu_o)).max(0.0)
}

/// The MIS pdf of the walk-sampled multiple-bounce models (`heitz2016`, `bitterli2022`,
/// `wang2022`; `cui2023` by default): the single-bounce VNDF pdf plus `cos(theta_o) / pi`
/// (see [`MisPdf::Lambert`]).
#[must_use]
#[inline]
pub fn lambert_pdf(mf: &crate::Microfacet, wi: Vec3, wo: Vec3) -> f32 {
    Single::vndf_pdf(mf, wi, wo) + wo.z * std::f32::consts::FRAC_1_PI
}

impl LocalModel for Cui2023 {
    fn name(&self) -> &'static str {
        "cui2023"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY | BsdfFlags::STOCHASTIC | BsdfFlags::RECIPROCAL
    }

    fn max_bounces(&self) -> u32 {
        self.params.max_bounces()
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, _: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let p = &self.params;
        let small = p.max_bounces() <= SMALL_CAP as u32;
        // The paper's setting is its own estimator; an explicit bdpt stays bdpt.
        let estimator = match (self.estimator, self.sampler) {
            (Estimator::Mis, Sampler::Paper) => Estimator::Pt,
            (e, _) => e,
        };
        match (estimator, small) {
            (Estimator::Pt, true) => eval_pt::<SegmentTerm<SMALL_CAP>>(p, self.sampler, wi, wo, rng, orders),
            (Estimator::Pt, false) => eval_pt::<SegmentTerm<MAX_BOUNCES>>(p, self.sampler, wi, wo, rng, orders),
            (Estimator::Mis, true) => {
                eval_mis::<SegmentTerm<SMALL_CAP>>(p, wi, wo, p.microfacet.lambda_unsigned(wi), None, rng, orders).0
            }
            (Estimator::Mis, false) => {
                eval_mis::<SegmentTerm<MAX_BOUNCES>>(p, wi, wo, p.microfacet.lambda_unsigned(wi), None, rng, orders).0
            }
            (Estimator::Bdpt, true) => {
                eval_bdpt::<SegmentTerm<{ SMALL_CAP + 1 }>, { SMALL_CAP + 1 }>(p, wi, wo, rng, orders)
            }
            (Estimator::Bdpt, false) => {
                eval_bdpt::<SegmentTerm<{ MAX_BOUNCES + 1 }>, { MAX_BOUNCES + 1 }>(p, wi, wo, rng, orders)
            }
        }
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, _: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let p = &self.params;
        let (wo, weight, bounces) = match (self.sampler, p.max_bounces() <= SMALL_CAP as u32) {
            (Sampler::Walk, _) => random_walk_sample(p, wi, u.u, rng)?,
            (Sampler::Paper, true) => sample_walk::<SegmentTerm<SMALL_CAP>, SMALL_CAP>(p, wi, u.u, rng)?,
            (Sampler::Paper, false) => sample_walk::<SegmentTerm<MAX_BOUNCES>, MAX_BOUNCES>(p, wi, u.u, rng)?,
        };
        // `sample` checks wo and the pdf afterwards: no second input check here.
        let pdf = self.pdf_local(wi, wo, TransportMode::Radiance);
        Some(BsdfSample::walk(wo, weight, pdf, bounces))
    }

    /// The defaults (`mis` eval, `walk` sampler) share the first reflection: the sample's
    /// first direction, drawn by its sample values, is also the first reflection of the
    /// eval's forward walk (the eval needs one there, `-wi` pointing down, whatever
    /// follows). Both are still exact: each sees a VNDF reflection of `-wi`, the two
    /// estimates are merely correlated. Saves a reflection, a Fresnel factor and a Lambda
    /// per vertex.
    fn eval_pdf_sample_local(
        &self,
        wi: Vec3,
        wl: Vec3,
        u: SampleValues,
        mode: TransportMode,
        rng: &mut Stream,
    ) -> EvalPdfSample {
        let p = &self.params;
        if self.estimator != Estimator::Mis || self.sampler != Sampler::Walk {
            return (self.eval_pdf_local(wi, wl, mode, rng), self.sample_local(wi, u, mode, rng));
        }
        let lambda_i = p.microfacet.lambda_unsigned(wi);
        let first = Step::first(p, wi, u.u);
        let (f, d_l) = if p.max_bounces() <= SMALL_CAP as u32 {
            eval_mis::<SegmentTerm<SMALL_CAP>>(p, wi, wl, lambda_i, first, rng, &mut [])
        } else {
            eval_mis::<SegmentTerm<MAX_BOUNCES>>(p, wi, wl, lambda_i, first, rng, &mut [])
        };
        let sample = first
            .and_then(|s| random_walk_from(p, lambda_i, s, rng))
            .map(|(wo, weight, bounces)| BsdfSample::walk(wo, weight, self.mis_pdf(wi, wo, lambda_i), bounces));
        ((f, self.mis_pdf_with(wi, wl, lambda_i, d_l)), sample)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.mis_pdf(wi, wo, self.params.microfacet.lambda_unsigned(wi))
    }
}

/// The registry's constructor: the conductor model, or with a dielectric Fresnel the
/// position-free dielectric ([`crate::models::dielectric::PositionFreeDielectric`]).
pub(crate) fn build(params: Params, options: crate::Options) -> crate::models::Model {
    use crate::models::Model;
    match params.fresnel {
        crate::Fresnel::Dielectric { eta } => Model::PositionFreeDielectric(std::sync::Arc::new(
            crate::models::dielectric::PositionFreeDielectric::new(params.microfacet, eta, params.max_bounces()),
        )),
        _ => Model::Cui2023(Cui2023 {
            params,
            pdf: options.mis_pdf.unwrap_or_default(),
            estimator: options.estimator.unwrap_or_default(),
            sampler: options.sampler.unwrap_or_default(),
        }),
    }
}
