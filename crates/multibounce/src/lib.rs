//! # multibounce
//!
//! Multiple-bounce Smith microfacet conductor BRDFs: the exact position-free model of Cui
//! et al. 2023 and the models it is compared with, behind one [`Bsdf`] trait.
//!
//! Pure math: no I/O, no threads, no heap allocation in any per-sample routine (paths live
//! in fixed-size arrays bounded by [`segment::MAX_BOUNCES`]). Every stochastic routine
//! takes an explicit [`Stream`]. Conventions follow MODEL.md: local frame with the macro
//! normal +z, BRDF arguments pointing away from the surface, microsurface paths as lists of
//! *travel* directions, and the *signed* Smith Lambda.
//!
//! ```
//! use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, ModelKind, Options, Params, SampleValues};
//! use multibounce::{models, sampling};
//! # fn main() -> Result<(), multibounce::ParamError> {
//! let mf = Microfacet::isotropic(Distribution::Ggx, 0.5)?;
//! let params = Params::new(mf, Fresnel::preset("Au")?);
//! let bsdf = models::build(ModelKind::Cui2023, params, Options::default())?;
//! let wi = glam::Vec3::new(0.5, 0.0, 0.75f32.sqrt());
//! let mut rng = sampling::stream(7, 0);
//! // f(wi, wo) and the MIS pdf, as next-event estimation needs them.
//! let (f, pdf) = bsdf.eval_pdf(wi, glam::Vec3::Z, &mut rng);
//! assert!(f.is_finite() && f.min_element() >= 0.0 && pdf > 0.0);
//! // A sampled direction from three sample values (a sampler's) and the stream.
//! let u = SampleValues { uc: 0.3, u: [0.25, 0.75] };
//! if let Some(s) = bsdf.sample(wi, u, &mut rng) {
//!     assert!(s.wo.z > 0.0 && !s.pdf_is_density); // the walk's density is not known
//! }
//! # Ok(())
//! # }
//! ```

pub mod bsdf;
pub mod error;
pub mod estimate;
pub mod frame;
pub mod fresnel;
pub mod layered;
pub mod materials;
pub mod microfacet;
pub mod models;
pub mod sampling;
pub mod segment;
pub mod spectrum;
pub mod tables;
#[doc(hidden)]
pub mod testing;

pub use bsdf::{Bsdf, BsdfFlags, BsdfSample, EvalPdfSample, Params, SampleValues, TransportMode};
pub use error::ParamError;
pub use fresnel::Fresnel;
pub use microfacet::{Distribution, Microfacet};
pub use models::{ModelKind, Options};
pub use sampling::Stream;
pub use spectrum::Rgb;

/// The direction `(sin t cos p, sin t sin p, cos t)` for `theta`, `phi` in degrees.
#[must_use]
pub fn direction_deg(theta: f32, phi: f32) -> glam::Vec3 {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    glam::Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// The README's code blocks, compiled and run as doc-tests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
