//! The one trait every model and material implements ([`Bsdf`]), its flags, sample
//! values and transport mode, the shared model parameters, and the vertex operations that
//! the position-free estimators share.

use crate::error::ParamError;
use crate::fresnel::Fresnel;
use crate::microfacet::Microfacet;
use crate::sampling::{Stream, uniform};
use crate::segment::MAX_BOUNCES;
use crate::spectrum::{Rgb, is_valid};
use glam::Vec3;

/// Default maximum bounce count (the released code's default).
pub const DEFAULT_MAX_BOUNCES: u32 = 10;
/// Default depth from which Russian roulette may end a walk.
pub const DEFAULT_RR_DEPTH: u32 = 3;

/// Parameters shared by every conductor model.
///
/// | parameter | default | meaning |
/// |-----------|---------|---------|
/// | `microfacet` | | distribution and roughness |
/// | `fresnel` | | Fresnel term at every vertex |
/// | `max_bounces` | 10 | largest bounce count `k` a path may have, 1..=256 |
/// | `rr_depth` | 3 | bounce count from which Russian roulette may end an eval walk |
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub microfacet: Microfacet,
    pub fresnel: Fresnel,
    max_bounces: u32,
    rr_depth: u32,
}

impl Params {
    /// Parameters with the default bounce limit and roulette depth.
    #[must_use]
    pub fn new(microfacet: Microfacet, fresnel: Fresnel) -> Self {
        Self { microfacet, fresnel, max_bounces: DEFAULT_MAX_BOUNCES, rr_depth: DEFAULT_RR_DEPTH }
    }

    /// Sets the bounce limit; it must be in `1..=256`.
    pub fn with_max_bounces(mut self, max_bounces: u32) -> Result<Self, ParamError> {
        if !(1..=MAX_BOUNCES as u32).contains(&max_bounces) {
            return Err(ParamError::OutOfRange {
                name: "max bounces",
                value: max_bounces as f64,
                accepted: "an integer in 1..=256",
            });
        }
        self.max_bounces = max_bounces;
        Ok(self)
    }

    /// Sets the Russian-roulette start depth; it must be at least 1.
    pub fn with_rr_depth(mut self, rr_depth: u32) -> Result<Self, ParamError> {
        if rr_depth == 0 {
            return Err(ParamError::OutOfRange { name: "roulette depth", value: 0.0, accepted: "an integer >= 1" });
        }
        self.rr_depth = rr_depth;
        Ok(self)
    }

    /// The bounce limit.
    #[must_use]
    pub fn max_bounces(&self) -> u32 {
        self.max_bounces
    }

    /// The roulette start depth.
    #[must_use]
    pub fn rr_depth(&self) -> u32 {
        self.rr_depth
    }
}

/// What a BSDF does, as pbrt-v4's `BxDFFlags` and Mitsuba 3's `BSDFFlags` say it: which
/// hemispheres it scatters into, its lobe kinds, and two properties renderers branch on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct BsdfFlags(u16);

impl BsdfFlags {
    /// Scatters into the hemisphere of `wi`.
    pub const REFLECTION: Self = Self(1);
    /// Scatters into the other hemisphere (`wi.z` and `wo.z` of opposite signs).
    pub const TRANSMISSION: Self = Self(1 << 1);
    /// A Lambertian-like lobe.
    pub const DIFFUSE: Self = Self(1 << 2);
    /// A rough (non-delta) lobe.
    pub const GLOSSY: Self = Self(1 << 3);
    /// A delta lobe: `eval` and `pdf` are zero, only `sample` finds it.
    pub const SPECULAR: Self = Self(1 << 4);
    /// `eval` and `sample` are Monte Carlo estimates that consume the random stream.
    pub const STOCHASTIC: Self = Self(1 << 5);
    /// `f(wi, wo) = f(wo, wi)`: radiance and importance transport agree.
    pub const RECIPROCAL: Self = Self(1 << 6);

    /// Whether every flag of `other` is set.
    #[must_use]
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// The union.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// The flags' names, `|`-separated (`reflection|glossy|reciprocal`).
    #[must_use]
    pub fn names(self) -> String {
        const NAMES: [(BsdfFlags, &str); 7] = [
            (BsdfFlags::REFLECTION, "reflection"),
            (BsdfFlags::TRANSMISSION, "transmission"),
            (BsdfFlags::DIFFUSE, "diffuse"),
            (BsdfFlags::GLOSSY, "glossy"),
            (BsdfFlags::SPECULAR, "specular"),
            (BsdfFlags::STOCHASTIC, "stochastic"),
            (BsdfFlags::RECIPROCAL, "reciprocal"),
        ];
        NAMES.iter().filter(|(f, _)| self.contains(*f)).map(|(_, n)| *n).collect::<Vec<_>>().join("|")
    }
}

impl std::ops::BitOr for BsdfFlags {
    type Output = Self;
    fn bitor(self, rhs: Self) -> Self {
        self.union(rhs)
    }
}

/// Which quantity the path carries (pbrt-v4's `TransportMode`). Radiance paths start at
/// the camera, importance paths at the lights; the adjoint BSDF of importance transport is
/// `f*(wi, wo) = f(wo, wi)`, which differs only for the models without
/// [`BsdfFlags::RECIPROCAL`] (`wang2022`, `turquin`) and, once they exist, for refraction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TransportMode {
    #[default]
    Radiance,
    Importance,
}

/// The sample values of one scattering decision, as pbrt-v4's `Sample_f(wo, uc, u)` takes
/// them: `uc` chooses among lobes (reflection or refraction, single or compensation lobe),
/// `u` places the direction. A low-discrepancy sampler drives these; a stochastic walk
/// takes its first reflection from `u` and every later decision from the random stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleValues {
    pub uc: f32,
    pub u: [f32; 2],
}

impl SampleValues {
    /// Three independent uniforms from a stream.
    #[must_use]
    #[inline]
    pub fn draw(rng: &mut Stream) -> Self {
        Self { uc: uniform(rng), u: [uniform(rng), uniform(rng)] }
    }

    /// Whether every value is in `[0, 1)` (what the samplers may assume).
    #[must_use]
    pub fn is_valid(&self) -> bool {
        [self.uc, self.u[0], self.u[1]].iter().all(|v| (0.0..1.0).contains(v))
    }
}

/// One sampled outgoing direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// The outgoing direction, unit length (for a reflection-only BSDF, `wo.z > 0`).
    pub wo: Vec3,
    /// An unbiased estimate of `f(wi, wo) |cos(theta_o)| / p(wo)` (exact for deterministic
    /// models), `p` the density `wo` was drawn from.
    pub weight: Rgb,
    /// The pdf to weigh this sample by in MIS, per unit solid angle (0 for a specular lobe).
    pub pdf: f32,
    /// Whether `pdf` is the density `wo` was drawn from (`true` for deterministic models)
    /// or only a deterministic function to weigh by (pbrt-v4's `pdfIsProportional`): the
    /// stochastic walks sample a density nobody can evaluate and report their model's MIS
    /// pdf. A renderer must then use the weight as it is and the pdf only in MIS weights.
    pub pdf_is_density: bool,
    /// The lobe sampled: reflection or transmission, and glossy, diffuse or specular.
    pub lobe: BsdfFlags,
    /// Number of microfacet bounces of the sampled path (1 = single scattering).
    pub bounces: u32,
    /// The index of refraction on `wo`'s side relative to `wi`'s (pbrt-v4's
    /// `BSDFSample::eta`): 1 for a reflection. Radiance transport scales a transmission's
    /// weight by `1 / eta^2`; a renderer's Russian roulette divides that back out (pbrt-v4's
    /// `etaScale`), so that paths inside glass are not ended for it.
    pub eta: f32,
}

impl BsdfSample {
    /// A sample of a microfacet walk: glossy reflection, its pdf an MIS weight only.
    #[must_use]
    pub fn walk(wo: Vec3, weight: Rgb, pdf: f32, bounces: u32) -> Self {
        let lobe = BsdfFlags::REFLECTION.union(BsdfFlags::GLOSSY);
        Self { wo, weight, pdf, pdf_is_density: false, lobe, bounces, eta: 1.0 }
    }
}

mod sealed {
    use super::{BsdfFlags, BsdfSample, Rgb, SampleValues, Stream, TransportMode, Vec3};

    /// The unchecked local-frame layer (pbrt-v4's `BxDF`): what every model and material
    /// of this crate implements, and nothing outside it can (the trait is sealed). Its
    /// methods may assume valid arguments: finite unit directions off the horizon, above
    /// it for a BSDF without [`BsdfFlags::TRANSMISSION`], and sample values in `[0, 1)`.
    /// Callers outside this crate reach a model only through the checked [`super::Bsdf`],
    /// which every `LocalModel` is.
    pub trait LocalModel: Send + Sync {
        /// The model's command-line name (`cui2023`, `heitz2016`, `single`, `diffuse`, ...).
        fn name(&self) -> &'static str;

        /// What the BSDF does.
        fn flags(&self) -> BsdfFlags;

        /// Largest bounce count of a path this model counts (1 for single scattering).
        fn max_bounces(&self) -> u32 {
            1
        }

        /// `f(wi, wo)` (no cosine), RGB: exact for deterministic models, an unbiased
        /// estimate for stochastic ones; the adjoint for importance transport. The
        /// contribution of paths with `k` bounces is also *added* to `orders[k - 1]` where
        /// that index exists (`&mut []` skips it).
        fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb;

        /// Draws `wo`; `None` when the sampled path is absorbed, truncated or leaves the
        /// allowed hemispheres.
        fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample>;

        /// The deterministic MIS pdf of `wo` given `wi`, per unit solid angle.
        fn pdf_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32;

        /// `f` and the MIS pdf together: the hook for models that share work between the
        /// two (next-event estimation asks for both).
        fn eval_pdf_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream) -> (Rgb, f32) {
            (self.eval_local(wi, wo, mode, rng, &mut []), self.pdf_local(wi, wo, mode))
        }

        /// Next-event estimation and BSDF sampling of one vertex together: `f` and the MIS
        /// pdf of `wl` (the light's direction) and a sample, as `eval_pdf_local` and
        /// `sample_local` give them. The hook for models whose two calls can share work
        /// (each result must stay exact on its own; they may be correlated).
        fn eval_pdf_sample_local(
            &self,
            wi: Vec3,
            wl: Vec3,
            u: SampleValues,
            mode: TransportMode,
            rng: &mut Stream,
        ) -> super::EvalPdfSample {
            (self.eval_pdf_local(wi, wl, mode, rng), self.sample_local(wi, u, mode, rng))
        }
    }
}

pub(crate) use sealed::LocalModel;

/// What a path vertex's one call returns ([`Bsdf::eval_pdf_sample_with`]): `f` and the
/// MIS pdf for the light's direction, and the sample of the next direction.
pub type EvalPdfSample = ((Rgb, f32), Option<BsdfSample>);

/// A BSDF in the local shading frame (normal +z), checked: every model of this library and
/// every material of the renderer, as the integrator, the C API, the Python package and
/// the Mitsuba plugin call it. `wi` and `wo` point away from the surface.
///
/// Every method checks its arguments once (finite, unit length within 1e-3, not within
/// `MIN_COS` of the horizon, and for a BSDF without [`BsdfFlags::TRANSMISSION`] both above
/// it; sample values in `[0, 1)`) and calls the model's unchecked local layer. Bad input
/// gives zero, a zero pdf or no sample; no input makes a method return NaN, infinity or a
/// negative value, or panic. Every sample carries its `eta`. The trait is implemented for
/// every model of this crate (and for `Arc`s of them); it cannot be implemented outside it.
pub trait Bsdf: Send + Sync {
    /// The model's command-line name (`cui2023`, `heitz2016`, `single`, `diffuse`, ...).
    fn name(&self) -> &'static str;

    /// What the BSDF does.
    fn flags(&self) -> BsdfFlags;

    /// Largest bounce count of a path this model counts (1 for single scattering).
    fn max_bounces(&self) -> u32;

    /// The unchecked layer, for the models of this crate that hold other models (a coat's
    /// interface and base).
    #[doc(hidden)]
    fn as_local(&self) -> &dyn LocalModel;

    /// `f(wi, wo)` (or its adjoint for importance transport), split into `orders` by
    /// bounce count (the contribution of `k`-bounce paths added to `orders[k - 1]`).
    fn eval_with(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb;

    /// The MIS pdf of `wo` given `wi`, finite and `>= 0`.
    fn pdf_with(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32;

    /// `f(wi, wo)` and the MIS pdf together (one input check; what next-event estimation
    /// needs).
    fn eval_pdf_with(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream) -> (Rgb, f32);

    /// Samples `wo` for either transport mode from the sample values `u` (and, for the
    /// stochastic models, the stream).
    fn sample_with(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample>;

    /// Whether `eval` and `sample` consume random numbers.
    fn is_stochastic(&self) -> bool {
        self.flags().contains(BsdfFlags::STOCHASTIC)
    }

    /// Whether `(wi, wo)` is a pair this BSDF is defined for (see the trait's docs).
    fn accepts(&self, wi: Vec3, wo: Vec3) -> bool {
        let transmits = self.flags().contains(BsdfFlags::TRANSMISSION);
        allowed(transmits, wi) && allowed(transmits, wo)
    }

    /// `f(wi, wo)` for radiance transport.
    fn eval(&self, wi: Vec3, wo: Vec3, rng: &mut Stream) -> Rgb {
        self.eval_with(wi, wo, TransportMode::Radiance, rng, &mut [])
    }

    /// `f(wi, wo)` for radiance transport, split by bounce count into `orders`.
    fn eval_orders(&self, wi: Vec3, wo: Vec3, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        self.eval_with(wi, wo, TransportMode::Radiance, rng, orders)
    }

    /// The MIS pdf of `wo` given `wi` for radiance transport.
    fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        self.pdf_with(wi, wo, TransportMode::Radiance)
    }

    /// `f(wi, wo)` and the MIS pdf for radiance transport.
    fn eval_pdf(&self, wi: Vec3, wo: Vec3, rng: &mut Stream) -> (Rgb, f32) {
        self.eval_pdf_with(wi, wo, TransportMode::Radiance, rng)
    }

    /// [`Bsdf::eval_pdf_with`] for `wl` and [`Bsdf::sample_with`] in one call, as a path
    /// tracer's vertex asks for them (next-event estimation, then the next direction):
    /// the same checks and results, with the work the model's two calls can share done
    /// once. The two results may be correlated; each is what its own call would give.
    fn eval_pdf_sample_with(
        &self,
        wi: Vec3,
        wl: Vec3,
        u: SampleValues,
        mode: TransportMode,
        rng: &mut Stream,
    ) -> EvalPdfSample;

    /// Samples `wo` for radiance transport.
    fn sample(&self, wi: Vec3, u: SampleValues, rng: &mut Stream) -> Option<BsdfSample> {
        self.sample_with(wi, u, TransportMode::Radiance, rng)
    }

    /// Samples `wo` with sample values drawn from the stream itself.
    fn sample_stream(&self, wi: Vec3, rng: &mut Stream) -> Option<BsdfSample> {
        let u = SampleValues::draw(rng);
        self.sample_with(wi, u, TransportMode::Radiance, rng)
    }
}

/// The checked layer over the unchecked one: every input checked once, here.
impl<T: LocalModel> Bsdf for T {
    fn name(&self) -> &'static str {
        LocalModel::name(self)
    }

    fn flags(&self) -> BsdfFlags {
        LocalModel::flags(self)
    }

    fn max_bounces(&self) -> u32 {
        LocalModel::max_bounces(self)
    }

    fn as_local(&self) -> &dyn LocalModel {
        self
    }

    fn eval_with(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        if !self.accepts(wi, wo) {
            return Rgb::ZERO;
        }
        value_or_zero(self.eval_local(wi, wo, mode, rng, orders))
    }

    fn pdf_with(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32 {
        if !self.accepts(wi, wo) {
            return 0.0;
        }
        density_or_zero(self.pdf_local(wi, wo, mode))
    }

    fn eval_pdf_with(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream) -> (Rgb, f32) {
        if !self.accepts(wi, wo) {
            return (Rgb::ZERO, 0.0);
        }
        let (f, p) = self.eval_pdf_local(wi, wo, mode, rng);
        (value_or_zero(f), density_or_zero(p))
    }

    fn sample_with(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let transmits = LocalModel::flags(self).contains(BsdfFlags::TRANSMISSION);
        if !allowed(transmits, wi) || !u.is_valid() {
            return None;
        }
        let s = self.sample_local(wi, u, mode, rng)?;
        checked_sample(transmits, s)
    }

    fn eval_pdf_sample_with(
        &self,
        wi: Vec3,
        wl: Vec3,
        u: SampleValues,
        mode: TransportMode,
        rng: &mut Stream,
    ) -> EvalPdfSample {
        if !self.accepts(wi, wl) || !u.is_valid() {
            return (self.eval_pdf_with(wi, wl, mode, rng), self.sample_with(wi, u, mode, rng));
        }
        let ((f, p), s) = self.eval_pdf_sample_local(wi, wl, u, mode, rng);
        let transmits = LocalModel::flags(self).contains(BsdfFlags::TRANSMISSION);
        ((value_or_zero(f), density_or_zero(p)), s.and_then(|s| checked_sample(transmits, s)))
    }
}

/// A model's sample where its weight, pdf and direction are valid.
#[inline]
fn checked_sample(transmits: bool, s: BsdfSample) -> Option<BsdfSample> {
    let fine = is_valid(s.weight) && s.pdf.is_finite() && s.pdf >= 0.0 && allowed(transmits, s.wo);
    fine.then_some(s)
}

/// Smallest `|z|` of a usable direction: below it `1 / cos` overflows f32 arithmetic, and
/// `f cos` is zero to f32 precision anyway.
pub const MIN_COS: f32 = 1e-6;

/// Whether a direction is usable at all: finite, unit length (within 1e-3) and not within
/// [`MIN_COS`] of the horizon. (The length test alone rejects every NaN or infinite
/// component, whose squared length is NaN or infinite: no separate finiteness test.)
#[must_use]
#[inline]
pub fn usable(w: Vec3) -> bool {
    w.z.abs() > MIN_COS && (w.length_squared() - 1.0).abs() < 2e-3
}

/// Whether a reflection argument is usable: [`usable`] and above the horizon. Every
/// reflection model's arguments and sampled directions pass this, so that bad input
/// (NaN, infinities, non-unit or downward vectors) gives zero or no sample, never NaN.
#[must_use]
#[inline]
pub fn upward(w: Vec3) -> bool {
    w.z > MIN_COS && usable(w)
}

/// Whether `w` is a usable argument of a BSDF that transmits ([`usable`]) or only
/// reflects ([`upward`]).
#[inline]
fn allowed(transmits: bool, w: Vec3) -> bool {
    if transmits { usable(w) } else { upward(w) }
}

/// What the provided methods return for a value: `f` where it is finite and `>= 0`, else 0.
#[must_use]
#[inline]
pub(crate) fn value_or_zero(f: Rgb) -> Rgb {
    if is_valid(f) { f } else { Rgb::ZERO }
}

/// What the provided methods return for a pdf: `p` where it is finite and `> 0`, else 0.
#[must_use]
#[inline]
pub(crate) fn density_or_zero(p: f32) -> f32 {
    if p.is_finite() && p > 0.0 { p } else { 0.0 }
}

/// The position-free vertex term `v(d, wo) = F(|d.m|) D(m) / (4 |d.z|)` with
/// `m = normalize(wo - d)` (MODEL.md section 4); zero when `m.z <= 0`, i.e. `wo.z <= d.z`.
#[must_use]
#[inline]
pub fn vertex(mf: &Microfacet, fresnel: &Fresnel, d: Vec3, wo: Vec3) -> Rgb {
    vertex_with_d(mf, fresnel, d, wo).0
}

/// [`vertex`] and `D(m)` of its half vector (both 0 where `m.z <= 0`): the MIS weights
/// of the `mis` estimator need the density the vertex term already evaluated.
#[must_use]
#[inline(always)]
pub fn vertex_with_d(mf: &Microfacet, fresnel: &Fresnel, d: Vec3, wo: Vec3) -> (Rgb, f32) {
    let h = wo - d;
    if h.z <= 0.0 {
        return (Rgb::ZERO, 0.0);
    }
    // Without normalising h: D from h and h.h, and the collision cosine from
    // (d.m)^2 = (d.h)^2 / h.h = -(d.h) / 2 (unit d and wo: d.h = d.wo - 1 and
    // h.h = 2 - 2 d.wo), which stays accurate where h is short.
    let dm = mf.d_half(h, h.length_squared());
    if dm == 0.0 {
        return (Rgb::ZERO, 0.0);
    }
    (fresnel.eval_cos2(-0.5 * d.dot(h)) * (dm / (4.0 * d.z.abs())), dm)
}

/// One visible-normal reflection of a travel direction `d` (`m ~ D_{-d}`, `next =
/// reflect(d, m)`): what [`reflect`] and [`reflect_random`] return. The Fresnel factor is
/// the caller's, `F(cos)`, evaluated only once the path can use it; the position-free
/// weight `v(d, next) / p(next | d)` is that factor times `|Lambda(d)|` (the D and cosines
/// cancel).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Reflection {
    /// The new travel direction.
    pub next: Vec3,
    /// The sampled microfacet normal.
    pub m: Vec3,
    /// The collision cosine `|d.m|`.
    pub cos: f32,
}

/// The reflection of `d` for the uniforms `(u1, u2)`; `None` for a numerically horizontal
/// new direction, where Lambda is infinite (a null set).
#[inline(always)]
pub(crate) fn reflect(mf: &Microfacet, d: Vec3, u1: f32, u2: f32) -> Option<Reflection> {
    let m = mf.sample_visible(-d, u1, u2);
    let dm = d.dot(m);
    if !(dm < 0.0) {
        return None; // a fallback normal the view cannot see: only where sigma(-d) underflows
    }
    let next = (d - 2.0 * dm * m).normalize();
    if !(next.z.abs() > 1e-7) || !next.is_finite() {
        return None;
    }
    Some(Reflection { next, m, cos: -dm })
}

/// [`reflect`] with its two uniforms drawn from the stream (`u1` first).
#[inline]
pub(crate) fn reflect_random(mf: &Microfacet, d: Vec3, rng: &mut Stream) -> Option<Reflection> {
    let (u1, u2) = (uniform(rng), uniform(rng));
    reflect(mf, d, u1, u2)
}

/// Adds `c` to `orders[k - 1]` when that slot exists.
#[inline]
pub(crate) fn add_order(orders: &mut [Rgb], k: u32, c: Rgb) {
    if let Some(slot) = orders.get_mut(k as usize - 1) {
        *slot += c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A NaN or infinite component anywhere, a huge finite one, a non-unit length or a
    /// grazing `z` makes a direction unusable; unit directions off the horizon are usable.
    #[test]
    fn usable_rejects_every_non_finite_or_non_unit_direction() {
        let unit = Vec3::new(0.6, 0.0, 0.8);
        assert!(usable(unit) && usable(-unit) && upward(unit) && !upward(-unit));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e30, 1e20] {
            for k in 0..3 {
                let mut w = unit.to_array();
                w[k] = bad;
                assert!(!usable(Vec3::from_array(w)), "{w:?}");
            }
        }
        assert!(!usable(unit * 1.01) && !usable(Vec3::X) && !usable(Vec3::ZERO));
    }
}
