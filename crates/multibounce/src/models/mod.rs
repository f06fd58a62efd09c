//! Every model, selectable by its paper's name ([`ModelKind`]), with its own options.

pub mod bitterli2022;
pub mod compensation;
pub mod cui2023;
pub mod dielectric;
pub mod energy;
pub mod heitz2016;
pub mod position_free;
pub mod single;
pub mod tabulated;
pub mod wang2022;

pub use bitterli2022::Bitterli2022;
pub use compensation::{KullaConty, Turquin};
pub use cui2023::{Cui2023, MisPdf};
pub use heitz2016::Heitz2016;
pub use position_free::{Estimator, Sampler};
pub use single::Single;
pub use tabulated::Tabulated;
pub use wang2022::Wang2022;

use crate::bsdf::{Bsdf, BsdfFlags, BsdfSample, EvalPdfSample, LocalModel, Params, SampleValues, TransportMode};
use crate::error::ParamError;
use crate::fresnel::Fresnel;
use crate::sampling::Stream;
use crate::spectrum::Rgb;
use dielectric::{Heitz2016Dielectric, SingleDielectric};
use glam::Vec3;
use std::sync::Arc;

/// Whether a model takes a dielectric Fresnel, and what a scene renders its rough glass
/// with when this model is asked for (`--model`, a scene's `"string multibounce"` on a
/// conductor).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Glass {
    /// A conductor model only: a dielectric Fresnel is refused, and a scene's glass keeps
    /// its own model.
    None,
    /// A dielectric version that scenes render glass with.
    Own,
    /// A dielectric version (for `eval`, `albedo` and the APIs), while scenes render glass
    /// with the walk, `heitz2016`, which is more efficient at equal time (docs/RESULTS.md).
    Walk,
}

/// What the registry knows of one model: what every front end (command line, renderer,
/// pbrt-v4 loader, C API, Python package) reads, so that they agree.
#[derive(Debug)]
pub struct ModelInfo {
    pub kind: ModelKind,
    /// The command-line name (`cui2023`).
    pub name: &'static str,
    /// The paper it is named after.
    pub paper: &'static str,
    /// The options it takes, by their command-line names, `, `-separated (or `none`).
    pub options: &'static str,
    /// Whether it has a dielectric version, and whether scenes render glass with it.
    pub glass: Glass,
    /// Builds the model (a dielectric one when `params.fresnel` is dielectric; refused
    /// before this is called when [`ModelInfo::glass`] is [`Glass::None`]); the options
    /// are checked before.
    build: fn(Params, Options) -> Model,
}

impl ModelInfo {
    /// Whether the model takes the option named `option` (its command-line name).
    #[must_use]
    pub fn takes(&self, option: &str) -> bool {
        self.options.split(", ").any(|o| o == option)
    }

    /// Whether the model takes a dielectric Fresnel.
    #[must_use]
    pub fn dielectric(&self) -> bool {
        self.glass != Glass::None
    }

    /// Whether the model takes `fresnel`: every Fresnel for a model with a dielectric
    /// version, the conductor ones for the others. The refusal is the same message for
    /// every front end.
    pub fn check_fresnel(&self, fresnel: &Fresnel) -> Result<(), ParamError> {
        if matches!(fresnel, Fresnel::Dielectric { .. }) && !self.dielectric() {
            return Err(ParamError::NoDielectric { model: self.name });
        }
        Ok(())
    }
}

/// The registry: one entry per model, the default first. Each entry names the model's
/// kind, its descriptor and the types it dispatches to (the conductor and, if any, the
/// dielectric version). [`ModelKind`], [`Model`], [`MODEL_LIST`] and the forwarding of
/// every [`Bsdf`] method are generated from it: adding a model is its file and one entry.
macro_rules! registry {
    ($(
        $(#[$doc:meta])*
        $kind:ident {
            name: $name:literal,
            paper: $paper:literal,
            options: $options:literal,
            glass: $glass:ident,
            build: $build:path,
            types: [$($var:ident($ty:ty)),+ $(,)?] $(,)?
        }
    ),+ $(,)?) => {
        /// The models, named after their papers; the first, [`ModelKind::Cui2023`], is the
        /// default.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum ModelKind {
            $($(#[$doc])* $kind,)+
        }

        /// Every model's descriptor, in the order of [`ModelKind::ALL`].
        static REGISTRY: [ModelInfo; registry!(@count $($kind)+)] = [$(
            ModelInfo {
                kind: ModelKind::$kind,
                name: $name,
                paper: $paper,
                options: $options,
                glass: Glass::$glass,
                build: $build,
            },
        )+];

        impl ModelKind {
            /// Every model, the default first.
            pub const ALL: [Self; registry!(@count $($kind)+)] = [$(Self::$kind),+];

            /// The command-line name.
            #[must_use]
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$kind => $name,)+
                }
            }
        }

        /// Comma-separated list of the accepted model names, for messages and `--help`.
        pub const MODEL_LIST: &str = registry!(@join $($name)+);

        /// A model held by value, whichever it is: what [`build`] returns boxed, what a
        /// renderer builds at each shading point when a parameter varies over the surface
        /// (a roughness map; [`Model::is_shared`] tells which ones hold tables behind an
        /// `Arc` and are not built per point). Every [`Bsdf`] method is forwarded.
        #[derive(Clone, Debug)]
        pub enum Model {
            $($($var($ty),)+)+
        }

        /// Calls `$body` with the model inside `$self` bound to `$m`.
        macro_rules! with_model {
            ($self_:expr, $m_:ident => $body_:expr) => {
                match $self_ {
                    $($(Model::$var($m_) => $body_,)+)+
                }
            };
        }
    };
    (@count) => { 0 };
    (@count $head:ident $($tail:ident)*) => { 1 + registry!(@count $($tail)*) };
    (@join $first:literal $($rest:literal)*) => { concat!($first $(, ", ", $rest)*) };
}

registry! {
    /// Cui et al. 2023: the exact position-free model.
    Cui2023 {
        name: "cui2023",
        paper: "Cui et al. 2023",
        options: "estimator, mis-pdf, sampler",
        glass: Walk,
        build: cui2023::build,
        types: [Cui2023(Cui2023), PositionFreeDielectric(Arc<dielectric::PositionFreeDielectric>)],
    },
    /// Heitz et al. 2016: the random walk.
    Heitz2016 {
        name: "heitz2016",
        paper: "Heitz et al. 2016",
        options: "none",
        glass: Own,
        build: heitz2016::build,
        types: [Heitz2016(Heitz2016), Heitz2016Dielectric(Heitz2016Dielectric)],
    },
    /// Bitterli and d'Eon 2022: the hyperexponential position-free model (f32).
    Bitterli2022 {
        name: "bitterli2022",
        paper: "Bitterli and d'Eon 2022",
        options: "estimator, sampler",
        glass: None,
        build: bitterli2022::build,
        types: [Bitterli2022(Bitterli2022)],
    },
    /// Wang et al. 2022: local shadowing (biased).
    Wang2022 {
        name: "wang2022",
        paper: "Wang et al. 2022",
        options: "estimator, uncorrelated",
        glass: None,
        build: wang2022::build,
        types: [Wang2022(Wang2022)],
    },
    /// Single scattering.
    Single {
        name: "single",
        paper: "Cook-Torrance, Walter et al. 2007",
        options: "uncorrelated, pbrt-masking",
        glass: Own,
        build: single::build,
        types: [Single(Single), SingleDielectric(SingleDielectric)],
    },
    /// Kulla and Conty 2017 energy compensation.
    KullaConty {
        name: "kulla-conty",
        paper: "Kulla and Conty 2017",
        options: "none",
        glass: None,
        build: compensation::build_kulla_conty,
        types: [KullaConty(Arc<KullaConty>)],
    },
    /// Turquin 2019 energy compensation.
    Turquin {
        name: "turquin",
        paper: "Turquin 2019",
        options: "none",
        glass: None,
        build: compensation::build_turquin,
        types: [Turquin(Arc<Turquin>)],
    },
    /// Single scattering plus this project's tables of the exact multiple scattering.
    Tabulated {
        name: "tabulated",
        paper: "this project",
        options: "none",
        glass: Own,
        build: tabulated::build,
        types: [Tabulated(Arc<Tabulated>), TabulatedDielectric(Arc<tabulated::TabulatedDielectric>)],
    },
}

/// The models with a dielectric version, from the registry, for messages:
/// `cui2023, heitz2016, single and tabulated` (in the registry's order).
#[must_use]
pub fn dielectric_models() -> String {
    let names: Vec<&str> = ModelKind::ALL.iter().filter(|k| k.info().dielectric()).map(|k| k.name()).collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
        Some((last, _)) => (*last).to_string(),
        None => String::new(),
    }
}

impl Default for ModelKind {
    fn default() -> Self {
        Self::ALL[0]
    }
}

impl ModelKind {
    /// The model's descriptor.
    #[must_use]
    pub fn info(self) -> &'static ModelInfo {
        &REGISTRY[self as usize]
    }

    /// The model a scene renders a rough dielectric with when `self` is asked for and
    /// the glass would otherwise render with `current` ([`Glass`]).
    #[must_use]
    pub fn for_glass(self, current: Self) -> Self {
        match self.info().glass {
            Glass::Own => self,
            Glass::Walk => Self::Heitz2016,
            Glass::None => current,
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = ParamError;
    /// A model name, case-insensitive.
    fn from_str(s: &str) -> Result<Self, ParamError> {
        let t = s.trim();
        Self::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(t)).ok_or_else(|| ParamError::Unknown {
            what: "model",
            value: crate::error::cut(t),
            accepted: MODEL_LIST,
        })
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Options beyond the shared parameters; `None` (or `false`) means *not given*: the
/// model's default. Giving an option to a model that does not take it is an error
/// (the registry's [`ModelInfo::options`] lists what each takes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Options {
    /// Eval estimator of `cui2023`, `bitterli2022` and `wang2022` (default `mis`).
    pub estimator: Option<Estimator>,
    /// MIS pdf of `cui2023` (default single + Lambert).
    pub mis_pdf: Option<MisPdf>,
    /// Sampler and roulette of `cui2023` and `bitterli2022` (default the walk).
    pub sampler: Option<Sampler>,
    /// Uncorrelated masking-shadowing (`single`: G1 G1; `wang2022`: products of G1).
    pub uncorrelated: bool,
    /// `single`'s rough transmission with pbrt-v4's masking, the reflection's
    /// `1 / (1 + Lambda_i + Lambda_o)`, instead of the walk's first order
    /// `B(1 + Lambda_i, 1 + Lambda_o)`.
    pub pbrt_masking: bool,
}

impl Options {
    /// The options given, by their command-line names.
    fn given(&self) -> [(&'static str, bool); 5] {
        [
            ("estimator", self.estimator.is_some()),
            ("mis-pdf", self.mis_pdf.is_some()),
            ("sampler", self.sampler.is_some()),
            ("uncorrelated", self.uncorrelated),
            ("pbrt-masking", self.pbrt_masking),
        ]
    }

    /// Checks that `kind` takes every option given.
    pub fn check(&self, kind: ModelKind) -> Result<(), ParamError> {
        let info = kind.info();
        match self.given().into_iter().find(|&(option, is_given)| is_given && !info.takes(option)) {
            Some((option, _)) => Err(ParamError::Unsupported { model: info.name, option, accepted: info.options }),
            None => Ok(()),
        }
    }

    /// The options of `self` that `kind` takes (the rest dropped): for comparisons that
    /// apply one command line's options to several models on purpose.
    #[must_use]
    pub fn for_model(&self, kind: ModelKind) -> Self {
        let info = kind.info();
        Self {
            estimator: self.estimator.filter(|_| info.takes("estimator")),
            mis_pdf: self.mis_pdf.filter(|_| info.takes("mis-pdf")),
            sampler: self.sampler.filter(|_| info.takes("sampler")),
            uncorrelated: self.uncorrelated && info.takes("uncorrelated"),
            pbrt_masking: self.pbrt_masking && info.takes("pbrt-masking"),
        }
    }
}

/// Builds a model from the names and values the command line, the C API and the Python
/// package share: `model` (see [`MODEL_LIST`]), `distribution` (`ggx`, `beckmann`),
/// roughness, `fresnel` as [`Fresnel`]'s `FromStr` spells it, and the bounce limit.
pub fn build_named(
    model: &str,
    distribution: &str,
    (alpha_x, alpha_y): (f32, f32),
    fresnel: &str,
    max_bounces: u32,
    options: Options,
) -> Result<Box<dyn Bsdf>, ParamError> {
    let kind: ModelKind = model.parse()?;
    let distribution: crate::Distribution = distribution.parse()?;
    let fresnel: Fresnel = fresnel.parse()?;
    let mf = crate::Microfacet::new(distribution, alpha_x, alpha_y)?;
    build(kind, Params::new(mf, fresnel).with_max_bounces(max_bounces)?, options)
}

impl Model {
    /// Whether the model holds tables behind an `Arc` (the table-driven models and the
    /// dielectric `cui2023`): built once per material, not per shading point.
    #[must_use]
    pub fn is_shared(&self) -> bool {
        matches!(
            self,
            Self::KullaConty(_)
                | Self::Turquin(_)
                | Self::Tabulated(_)
                | Self::TabulatedDielectric(_)
                | Self::PositionFreeDielectric(_)
        )
    }

    /// Builds `kind` by value; an option it does not take, or a dielectric Fresnel for a
    /// conductor model, is an error.
    pub fn new(kind: ModelKind, params: Params, options: Options) -> Result<Self, ParamError> {
        let info = kind.info();
        options.check(kind)?;
        info.check_fresnel(&params.fresnel)?;
        Ok((info.build)(params, options))
    }

    /// The model boxed as itself (no enum dispatch in the hot path).
    #[must_use]
    pub fn boxed(self) -> Box<dyn Bsdf> {
        with_model!(self, m => Box::new(m) as Box<dyn Bsdf>)
    }
}

impl LocalModel for Model {
    fn name(&self) -> &'static str {
        with_model!(self, m => LocalModel::name(m))
    }
    fn flags(&self) -> BsdfFlags {
        with_model!(self, m => LocalModel::flags(m))
    }
    fn max_bounces(&self) -> u32 {
        with_model!(self, m => LocalModel::max_bounces(m))
    }
    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        with_model!(self, m => m.eval_local(wi, wo, mode, rng, orders))
    }
    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        with_model!(self, m => m.sample_local(wi, u, mode, rng))
    }
    fn pdf_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32 {
        with_model!(self, m => m.pdf_local(wi, wo, mode))
    }
    fn eval_pdf_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream) -> (Rgb, f32) {
        with_model!(self, m => m.eval_pdf_local(wi, wo, mode, rng))
    }
    fn eval_pdf_sample_local(
        &self,
        wi: Vec3,
        wl: Vec3,
        u: SampleValues,
        mode: TransportMode,
        rng: &mut Stream,
    ) -> EvalPdfSample {
        with_model!(self, m => m.eval_pdf_sample_local(wi, wl, u, mode, rng))
    }
}

/// A model behind an `Arc` is the model: every method forwarded.
impl<T: LocalModel + ?Sized> LocalModel for Arc<T> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn flags(&self) -> BsdfFlags {
        (**self).flags()
    }
    fn max_bounces(&self) -> u32 {
        (**self).max_bounces()
    }
    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        (**self).eval_local(wi, wo, mode, rng, orders)
    }
    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        (**self).sample_local(wi, u, mode, rng)
    }
    fn pdf_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32 {
        (**self).pdf_local(wi, wo, mode)
    }
    fn eval_pdf_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream) -> (Rgb, f32) {
        (**self).eval_pdf_local(wi, wo, mode, rng)
    }
    fn eval_pdf_sample_local(
        &self,
        wi: Vec3,
        wl: Vec3,
        u: SampleValues,
        mode: TransportMode,
        rng: &mut Stream,
    ) -> EvalPdfSample {
        (**self).eval_pdf_sample_local(wi, wl, u, mode, rng)
    }
}

/// `kind` by value ([`Model`]) where it is cheap to build at every shading point; `None`
/// for the models that hold tables ([`Model::is_shared`]). An option the model does not
/// take is an error.
pub fn build_value(kind: ModelKind, params: Params, options: Options) -> Result<Option<Model>, ParamError> {
    Model::new(kind, params, options).map(|m| (!m.is_shared()).then_some(m))
}

/// Builds `kind`; an option it does not take, or a dielectric Fresnel for a conductor
/// model, is an error.
pub fn build(kind: ModelKind, params: Params, options: Options) -> Result<Box<dyn Bsdf>, ParamError> {
    Model::new(kind, params, options).map(Model::boxed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::microfacet::{Distribution, Microfacet};
    use crate::sampling::stream;
    use crate::testing::chi_square::{HemisphereGrid, chi2_weighted_sample_vs_eval};

    /// A model whose sample() weighs its multiple scattering 10 % up while eval keeps it
    /// must fail the eval-against-sample test (a test that cannot fail is a defect). It
    /// lives here, not in tests/, because models implement the crate's sealed local layer.
    #[test]
    fn weighted_histogram_test_catches_a_wrong_sampler() {
        struct Wrong(Cui2023);
        impl LocalModel for Wrong {
            fn name(&self) -> &'static str {
                "wrong"
            }
            fn flags(&self) -> BsdfFlags {
                LocalModel::flags(&self.0)
            }
            fn max_bounces(&self) -> u32 {
                10
            }
            fn eval_local(&self, wi: Vec3, wo: Vec3, m: TransportMode, rng: &mut Stream, o: &mut [Rgb]) -> Rgb {
                self.0.eval_local(wi, wo, m, rng, o)
            }
            fn sample_local(
                &self,
                wi: Vec3,
                u: SampleValues,
                m: TransportMode,
                rng: &mut Stream,
            ) -> Option<BsdfSample> {
                self.0.sample_local(wi, u, m, rng).map(|mut s| {
                    if s.bounces > 1 {
                        s.weight *= 1.1;
                    }
                    s
                })
            }
            fn pdf_local(&self, wi: Vec3, wo: Vec3, m: TransportMode) -> f32 {
                self.0.pdf_local(wi, wo, m)
            }
        }
        let mf = Microfacet::isotropic(Distribution::Ggx, 1.0).unwrap();
        let wrong = Wrong(Cui2023::new(Params::new(mf, Fresnel::One)));
        let grid = HemisphereGrid { n_cos: 8, n_phi: 16, below: false };
        let wi = crate::direction_deg(60.0, 0.0);
        let c = chi2_weighted_sample_vs_eval(&wrong, wi, grid, 400_000, 256, &mut stream(14, 0));
        assert!(c.p_value < 1e-6, "a 10% error in multiple scattering went unnoticed: p = {}", c.p_value);
    }
}
