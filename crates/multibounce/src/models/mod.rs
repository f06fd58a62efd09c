//! Every BRDF model, selectable by its paper's name.

pub mod bitterli2022;
pub mod compensation;
pub mod cui2023;
pub mod energy;
pub mod heitz2016;
pub mod position_free;
pub mod single;
pub mod wang2022;

pub use bitterli2022::Bitterli2022;
pub use compensation::{KullaConty, Turquin};
pub use cui2023::{Cui2023, MisPdf};
pub use heitz2016::Heitz2016;
pub use position_free::{Estimator, Sampler};
pub use single::Single;
pub use wang2022::Wang2022;

use crate::brdf::{Brdf, Params};
use crate::error::ParamError;

/// The models by command-line name, default first.
pub const MODEL_NAMES: [&str; 7] =
    ["cui2023", "heitz2016", "bitterli2022", "wang2022", "single", "kulla-conty", "turquin"];

/// Comma-separated list of the accepted names, for error messages.
pub const MODEL_LIST: &str = "cui2023, heitz2016, bitterli2022, wang2022, single, kulla-conty, turquin";

/// Model options beyond the shared parameters; each applies where the model has it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Options {
    /// Eval estimator of `cui2023` and `wang2022`.
    pub estimator: Estimator,
    /// MIS pdf of `cui2023`.
    pub mis_pdf: MisPdf,
    /// Sampler and roulette of `cui2023` and `bitterli2022`.
    pub sampler: Sampler,
    /// Uncorrelated masking-shadowing (`single`: G1 G1; `wang2022`: products of G1).
    pub uncorrelated: bool,
}

/// Builds the model called `name` (case-insensitive) with default options.
pub fn build(name: &str, params: Params) -> Result<Box<dyn Brdf>, ParamError> {
    build_with(name, params, Options::default())
}

/// Builds the model called `name` (case-insensitive).
pub fn build_with(name: &str, params: Params, options: Options) -> Result<Box<dyn Brdf>, ParamError> {
    let (mf, fresnel) = (params.microfacet, params.fresnel);
    Ok(match name.to_ascii_lowercase().as_str() {
        "cui2023" => {
            Box::new(Cui2023 { params, pdf: options.mis_pdf, estimator: options.estimator, sampler: options.sampler })
        }
        "heitz2016" => Box::new(Heitz2016::new(params)),
        "bitterli2022" => Box::new(Bitterli2022 { params, sampler: options.sampler }),
        "wang2022" => Box::new(Wang2022 { params, estimator: options.estimator, correlated: !options.uncorrelated }),
        "single" => Box::new(Single { microfacet: mf, fresnel, correlated: !options.uncorrelated }),
        "kulla-conty" => Box::new(KullaConty::new(mf, fresnel)),
        "turquin" => Box::new(Turquin::new(mf, fresnel)),
        _ => {
            return Err(ParamError::Unknown { what: "model", value: name.to_string(), accepted: MODEL_LIST });
        }
    })
}
