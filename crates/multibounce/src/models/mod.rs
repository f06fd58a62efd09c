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

use crate::bsdf::{Bsdf, Params};
use crate::error::ParamError;
use crate::fresnel::Fresnel;
use dielectric::{Heitz2016Dielectric, SingleDielectric};

/// The models, named after their papers; [`ModelKind::Cui2023`] is the default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum ModelKind {
    /// Cui et al. 2023: the exact position-free model.
    #[default]
    Cui2023,
    /// Heitz et al. 2016: the random walk.
    Heitz2016,
    /// Bitterli and d'Eon 2022: the hyperexponential position-free model (f32).
    Bitterli2022,
    /// Wang et al. 2022: local shadowing (biased).
    Wang2022,
    /// Single scattering.
    Single,
    /// Kulla and Conty 2017 energy compensation.
    KullaConty,
    /// Turquin 2019 energy compensation.
    Turquin,
    /// Single scattering plus this project's tables of the exact multiple scattering.
    Tabulated,
}

/// Comma-separated list of the accepted model names, for messages and `--help`.
pub const MODEL_LIST: &str = "cui2023, heitz2016, bitterli2022, wang2022, single, kulla-conty, turquin, tabulated";

impl ModelKind {
    /// Every model, the default first.
    pub const ALL: [Self; 8] = [
        Self::Cui2023,
        Self::Heitz2016,
        Self::Bitterli2022,
        Self::Wang2022,
        Self::Single,
        Self::KullaConty,
        Self::Turquin,
        Self::Tabulated,
    ];

    /// The command-line name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Cui2023 => "cui2023",
            Self::Heitz2016 => "heitz2016",
            Self::Bitterli2022 => "bitterli2022",
            Self::Wang2022 => "wang2022",
            Self::Single => "single",
            Self::KullaConty => "kulla-conty",
            Self::Turquin => "turquin",
            Self::Tabulated => "tabulated",
        }
    }

    /// The options this model takes, by their command-line names.
    #[must_use]
    pub const fn option_names(self) -> &'static str {
        match self {
            Self::Cui2023 => "estimator, mis-pdf, sampler",
            Self::Bitterli2022 => "estimator, sampler",
            Self::Wang2022 => "estimator, uncorrelated",
            Self::Single => "uncorrelated",
            Self::Heitz2016 | Self::KullaConty | Self::Turquin | Self::Tabulated => "none",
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
/// ([`ModelKind::option_names`] lists what each takes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Options {
    /// Eval estimator of `cui2023`, `bitterli2022` and `wang2022` (default `mis`).
    pub estimator: Option<Estimator>,
    /// MIS pdf of `cui2023` (default the H-function lobe).
    pub mis_pdf: Option<MisPdf>,
    /// Sampler and roulette of `cui2023` and `bitterli2022` (default the walk).
    pub sampler: Option<Sampler>,
    /// Uncorrelated masking-shadowing (`single`: G1 G1; `wang2022`: products of G1).
    pub uncorrelated: bool,
}

impl Options {
    /// Checks that `kind` takes every option given.
    pub fn check(&self, kind: ModelKind) -> Result<(), ParamError> {
        use ModelKind::*;
        let given = [
            ("estimator", self.estimator.is_some(), matches!(kind, Cui2023 | Bitterli2022 | Wang2022)),
            ("mis-pdf", self.mis_pdf.is_some(), matches!(kind, Cui2023)),
            ("sampler", self.sampler.is_some(), matches!(kind, Cui2023 | Bitterli2022)),
            ("uncorrelated", self.uncorrelated, matches!(kind, Wang2022 | Single)),
        ];
        match given.iter().find(|(_, is_given, takes)| *is_given && !*takes) {
            Some((option, ..)) => {
                Err(ParamError::Unsupported { model: kind.name(), option, accepted: kind.option_names() })
            }
            None => Ok(()),
        }
    }

    /// The options of `self` that `kind` takes (the rest dropped): for comparisons that
    /// apply one command line's options to several models on purpose.
    #[must_use]
    pub fn for_model(&self, kind: ModelKind) -> Self {
        use ModelKind::*;
        Self {
            estimator: self.estimator.filter(|_| matches!(kind, Cui2023 | Bitterli2022 | Wang2022)),
            mis_pdf: self.mis_pdf.filter(|_| matches!(kind, Cui2023)),
            sampler: self.sampler.filter(|_| matches!(kind, Cui2023 | Bitterli2022)),
            uncorrelated: self.uncorrelated && matches!(kind, Wang2022 | Single),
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

/// A model held by value: what a renderer builds at each shading point, without
/// allocation, when a parameter varies over the surface (a roughness map). Every model but
/// the table-driven models (kulla-conty, turquin, tabulated: their tables make them large)
/// has one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    Cui2023(Cui2023),
    Heitz2016(Heitz2016),
    Bitterli2022(Bitterli2022),
    Wang2022(Wang2022),
    Single(Single),
    SingleDielectric(SingleDielectric),
    Heitz2016Dielectric(Heitz2016Dielectric),
}

/// Calls `$body` with the model inside `$self` bound to `$m`.
macro_rules! with_model {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            Model::Cui2023($m) => $body,
            Model::Heitz2016($m) => $body,
            Model::Bitterli2022($m) => $body,
            Model::Wang2022($m) => $body,
            Model::Single($m) => $body,
            Model::SingleDielectric($m) => $body,
            Model::Heitz2016Dielectric($m) => $body,
        }
    };
}

impl Bsdf for Model {
    fn name(&self) -> &'static str {
        with_model!(self, m => m.name())
    }
    fn flags(&self) -> crate::bsdf::BsdfFlags {
        with_model!(self, m => m.flags())
    }
    fn max_bounces(&self) -> u32 {
        with_model!(self, m => m.max_bounces())
    }
    fn eval_local(
        &self,
        wi: glam::Vec3,
        wo: glam::Vec3,
        mode: crate::bsdf::TransportMode,
        rng: &mut crate::sampling::Stream,
        orders: &mut [crate::spectrum::Rgb],
    ) -> crate::spectrum::Rgb {
        with_model!(self, m => m.eval_local(wi, wo, mode, rng, orders))
    }
    fn sample_local(
        &self,
        wi: glam::Vec3,
        u: crate::bsdf::SampleValues,
        mode: crate::bsdf::TransportMode,
        rng: &mut crate::sampling::Stream,
    ) -> Option<crate::bsdf::BsdfSample> {
        with_model!(self, m => m.sample_local(wi, u, mode, rng))
    }
    fn pdf_local(&self, wi: glam::Vec3, wo: glam::Vec3) -> f32 {
        with_model!(self, m => m.pdf_local(wi, wo))
    }
}

/// `kind` by value ([`Model`]); `None` for the table-driven models (kulla-conty,
/// turquin, tabulated). An option the model
/// does not take is an error.
pub fn build_value(kind: ModelKind, params: Params, options: Options) -> Result<Option<Model>, ParamError> {
    options.check(kind)?;
    let (mf, fresnel) = (params.microfacet, params.fresnel);
    let estimator = options.estimator.unwrap_or_default();
    let sampler = options.sampler.unwrap_or_default();
    if let Fresnel::Dielectric { eta } = fresnel {
        // A dielectric is the same model with a dielectric Fresnel (docs/MODEL.md).
        return match kind {
            ModelKind::Single => Ok(Some(Model::SingleDielectric(SingleDielectric {
                microfacet: mf,
                eta,
                correlated: !options.uncorrelated,
            }))),
            ModelKind::Heitz2016 => Ok(Some(Model::Heitz2016Dielectric(Heitz2016Dielectric {
                microfacet: mf,
                eta,
                max_bounces: params.max_bounces(),
            }))),
            ModelKind::Tabulated | ModelKind::Cui2023 => Ok(None),
            other => Err(ParamError::Unsupported {
                model: other.name(),
                option: "a dielectric Fresnel",
                accepted: "dielectrics: single, heitz2016, cui2023 and tabulated (the others are conductor models)",
            }),
        };
    }
    Ok(Some(match kind {
        ModelKind::Cui2023 => {
            Model::Cui2023(Cui2023 { params, pdf: options.mis_pdf.unwrap_or_default(), estimator, sampler })
        }
        ModelKind::Heitz2016 => Model::Heitz2016(Heitz2016::new(params)),
        ModelKind::Bitterli2022 => Model::Bitterli2022(Bitterli2022 { params, sampler, estimator }),
        ModelKind::Wang2022 => Model::Wang2022(Wang2022 { params, estimator, correlated: !options.uncorrelated }),
        ModelKind::Single => Model::Single(Single { microfacet: mf, fresnel, correlated: !options.uncorrelated }),
        ModelKind::KullaConty | ModelKind::Turquin | ModelKind::Tabulated => return Ok(None),
    }))
}

/// Builds `kind`; an option it does not take is an error.
pub fn build(kind: ModelKind, params: Params, options: Options) -> Result<Box<dyn Bsdf>, ParamError> {
    // Each model boxed as itself: no enum dispatch in the hot path.
    if let Some(m) = build_value(kind, params, options)? {
        return Ok(with_model!(m, x => Box::new(x) as Box<dyn Bsdf>));
    }
    let (mf, fresnel) = (params.microfacet, params.fresnel);
    // What build_value leaves: the table-driven models and the dielectric cui2023.
    Ok(match (kind, fresnel) {
        (ModelKind::KullaConty, _) => Box::new(KullaConty::new(mf, fresnel)),
        (ModelKind::Tabulated, Fresnel::Dielectric { eta }) => Box::new(tabulated::TabulatedDielectric::new(mf, eta)),
        (ModelKind::Tabulated, _) => Box::new(Tabulated::new(mf, fresnel)),
        (ModelKind::Cui2023, Fresnel::Dielectric { eta }) => {
            Box::new(dielectric::PositionFreeDielectric::new(mf, eta, params.max_bounces()))
        }
        _ => Box::new(Turquin::new(mf, fresnel)),
    })
}
