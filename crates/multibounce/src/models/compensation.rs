//! Energy compensation of single scattering: `kulla-conty` and `turquin`.
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `microfacet` | | GGX or Beckmann; anisotropic surfaces look up `sqrt(alpha_x alpha_y)` |
//! | `fresnel` | | Fresnel of the single-scattering lobe (and its averages) |
//!
//! Both add energy to [`Single`] from the tables of [`crate::models::energy`]; neither is a
//! model of the Smith microsurface's multiple scattering, so neither is unbiased for it,
//! but with `F = 1` both conserve energy up to the tables' accuracy.
//!
//! - **Kulla and Conty**, "Revisiting Physically Based Shading at Imageworks", SIGGRAPH
//!   2017 course: `f = f_single + F_ms (1 - E(mu_i))(1 - E(mu_o)) / (pi (1 - E_avg))` with
//!   `F_ms = F_avg^2 E_avg / (1 - F_avg (1 - E_avg))` and `F_avg = 2 int F(mu) mu dmu`.
//!   Reciprocal. Sampled by a mixture: the single lobe's visible normals with probability
//!   `P = clamp(E(mu_i), 0.05, 0.95)`, else cosine-weighted; `pdf` is that mixture exactly.
//! - **Turquin**, "Practical multiple scattering compensation for microfacet models", 2019:
//!   `f = f_single (1 + F0 (1 - E(mu)) / E(mu))`, with `mu` the cosine of the *view*
//!   direction. Turquin's view is his `wo`; in this library the fixed argument of `sample`
//!   (the one a renderer passes towards the viewer) is `wi`, so `mu = mu_i` here, which is
//!   what makes `int f cos dwo = 1` hold for `F = 1`. Not reciprocal. Sampled like `single`.

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order, upward};
use crate::fresnel::Fresnel;
use crate::microfacet::Microfacet;
use crate::models::energy::{EnergyTable, table};
use crate::models::single::Single;
use crate::sampling::{Stream, cosine_hemisphere};
use crate::spectrum::Rgb;
use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

/// Points of the midpoint rule for the average Fresnel reflectance.
const F_AVG_POINTS: usize = 256;

fn table_alpha(mf: &Microfacet) -> f32 {
    let (ax, ay) = mf.alpha();
    (ax * ay).sqrt()
}

/// Sampling of a single-scattering lobe plus a broad remainder: `single`'s visible
/// normals with probability `p`, else a cosine lobe; the weight `f cos / pdf` of `model`
/// with the mixture's exact density ([`mixture_pdf`]).
pub(crate) fn sample_mixture(
    model: &dyn LocalModel,
    single: &Single,
    p: f32,
    wi: Vec3,
    u: SampleValues,
    mode: TransportMode,
    rng: &mut Stream,
) -> Option<BsdfSample> {
    let wo = if u.uc < p { single.sample_from(wi, u.u[0], u.u[1])?.wo } else { cosine_hemisphere(u.u[0], u.u[1]) };
    if !upward(wo) {
        return None;
    }
    let pdf = mixture_pdf(single, p, wi, wo);
    let weight = model.eval_local(wi, wo, mode, rng, &mut []) * (wo.z / pdf);
    let lobe = BsdfFlags::REFLECTION | BsdfFlags::GLOSSY;
    (pdf > 0.0).then_some(BsdfSample { wo, weight, pdf, pdf_is_density: true, lobe, bounces: 1, eta: 1.0 })
}

/// The density of [`sample_mixture`].
pub(crate) fn mixture_pdf(single: &Single, p: f32, wi: Vec3, wo: Vec3) -> f32 {
    p * single.pdf_local(wi, wo, TransportMode::Radiance) + (1.0 - p) * wo.z * FRAC_1_PI
}

/// The Kulla-Conty compensated conductor.
#[derive(Clone, Debug, PartialEq)]
pub struct KullaConty {
    single: Single,
    table: EnergyTable,
    alpha: f32,
    e_avg: f32,
    f_ms: Rgb,
}

impl KullaConty {
    /// The model for a microsurface and Fresnel term.
    #[must_use]
    pub fn new(microfacet: Microfacet, fresnel: Fresnel) -> Self {
        let table = table(microfacet.distribution());
        let alpha = table_alpha(&microfacet);
        let e_avg = table.e_avg(alpha);
        // F_avg = 2 int F(mu) mu dmu, by a midpoint rule.
        let n = F_AVG_POINTS;
        let f_avg = (0..n)
            .map(|i| {
                let mu = (i as f32 + 0.5) / n as f32;
                fresnel.eval(mu) * (2.0 * mu / n as f32)
            })
            .fold(Rgb::ZERO, |a, b| a + b);
        let f_ms = f_avg * f_avg * e_avg / (Rgb::ONE - f_avg * (1.0 - e_avg));
        Self { single: Single::new(microfacet, fresnel), table, alpha, e_avg, f_ms }
    }

    fn lobe(&self, wi: Vec3, wo: Vec3) -> Rgb {
        let ei = self.table.e(self.alpha, wi.z);
        let eo = self.table.e(self.alpha, wo.z);
        let denom = std::f32::consts::PI * (1.0 - self.e_avg);
        if !(denom > 1e-6) {
            return Rgb::ZERO;
        }
        self.f_ms * ((1.0 - ei).max(0.0) * (1.0 - eo).max(0.0) / denom)
    }

    fn single_probability(&self, wi: Vec3) -> f32 {
        self.table.e(self.alpha, wi.z).clamp(0.05, 0.95)
    }
}

impl LocalModel for KullaConty {
    fn name(&self) -> &'static str {
        "kulla-conty"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY | BsdfFlags::RECIPROCAL
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let f = self.single.eval_local(wi, wo, mode, rng, &mut []) + self.lobe(wi, wo);
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        sample_mixture(self, &self.single, self.single_probability(wi), wi, u, mode, rng)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        mixture_pdf(&self.single, self.single_probability(wi), wi, wo)
    }
}

/// The Turquin compensated conductor.
#[derive(Clone, Debug, PartialEq)]
pub struct Turquin {
    single: Single,
    table: EnergyTable,
    alpha: f32,
    f0: Rgb,
}

impl Turquin {
    /// The model for a microsurface and Fresnel term.
    #[must_use]
    pub fn new(microfacet: Microfacet, fresnel: Fresnel) -> Self {
        Self {
            single: Single::new(microfacet, fresnel),
            table: table(microfacet.distribution()),
            alpha: table_alpha(&microfacet),
            f0: fresnel.f0(),
        }
    }

    /// `1 + F0 (1 - E(mu)) / E(mu)` for the view cosine `mu`.
    fn scale(&self, mu: f32) -> Rgb {
        let e = self.table.e(self.alpha, mu).max(1e-4);
        Rgb::ONE + self.f0 * ((1.0 - e) / e)
    }
}

impl LocalModel for Turquin {
    fn name(&self) -> &'static str {
        "turquin"
    }

    /// Not reciprocal: the scale depends on the view direction `wi` only. Importance
    /// transport evaluates the adjoint `f(wo, wi)` (the scale of `wo`) exactly.
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let view = if mode == TransportMode::Importance { wo } else { wi };
        let f = self.single.eval_local(wi, wo, mode, rng, &mut []) * self.scale(view.z);
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let mut s = self.single.sample_local(wi, u, mode, rng)?;
        let view = if mode == TransportMode::Importance { s.wo } else { wi };
        s.weight *= self.scale(view.z);
        Some(s)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.single.pdf_local(wi, wo, TransportMode::Radiance)
    }
}

/// The registry's constructor of `kulla-conty`.
pub(crate) fn build_kulla_conty(params: crate::Params, _: crate::Options) -> crate::models::Model {
    crate::models::Model::KullaConty(std::sync::Arc::new(KullaConty::new(params.microfacet, params.fresnel)))
}

/// The registry's constructor of `turquin`.
pub(crate) fn build_turquin(params: crate::Params, _: crate::Options) -> crate::models::Model {
    crate::models::Model::Turquin(std::sync::Arc::new(Turquin::new(params.microfacet, params.fresnel)))
}
