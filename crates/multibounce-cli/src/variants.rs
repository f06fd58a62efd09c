//! The one list of compared model variants (a model and its options), shared by
//! `efficiency`, `report` and `compare`.

use multibounce::models::{Estimator, MisPdf, Options, Sampler};

/// A model by name with its options, and the label the tables print.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    pub model: &'static str,
    pub options: Options,
    pub label: &'static str,
}

const fn options(estimator: Estimator, sampler: Sampler) -> Options {
    Options { estimator, mis_pdf: MisPdf::HFunction, sampler, uncorrelated: false }
}

const fn variant(model: &'static str, estimator: Estimator, sampler: Sampler, label: &'static str) -> Variant {
    Variant { model, options: options(estimator, sampler), label }
}

/// The stochastic estimators, `heitz2016` first (the baseline every ratio is taken to).
/// `cui2023 paper` is the paper's own setting: Algorithm 2's sampler and the released
/// depth roulette (in eval, only the roulette differs from `cui2023 pt`).
pub const STOCHASTIC: [Variant; 7] = [
    variant("heitz2016", Estimator::Pt, Sampler::Walk, "heitz2016"),
    variant("cui2023", Estimator::Pt, Sampler::Walk, "cui2023 pt"),
    variant("cui2023", Estimator::Pt, Sampler::Paper, "cui2023 paper"),
    variant("cui2023", Estimator::Bdpt, Sampler::Walk, "cui2023 bdpt"),
    variant("bitterli2022", Estimator::Pt, Sampler::Walk, "bitterli2022"),
    variant("wang2022", Estimator::Pt, Sampler::Walk, "wang2022 pt"),
    variant("wang2022", Estimator::Bdpt, Sampler::Walk, "wang2022 bdpt"),
];

/// The deterministic models.
pub const DETERMINISTIC: [Variant; 3] = [
    variant("single", Estimator::Pt, Sampler::Walk, "single"),
    variant("kulla-conty", Estimator::Pt, Sampler::Walk, "kulla-conty"),
    variant("turquin", Estimator::Pt, Sampler::Walk, "turquin"),
];

/// The variant called `label` in [`STOCHASTIC`] or [`DETERMINISTIC`].
#[must_use]
pub fn by_label(label: &str) -> Option<Variant> {
    STOCHASTIC.iter().chain(&DETERMINISTIC).find(|v| v.label == label).copied()
}

impl Variant {
    /// The model with these options.
    pub fn build(&self, params: multibounce::Params) -> Result<Box<dyn multibounce::Brdf>, String> {
        multibounce::models::build_with(self.model, params, self.options).map_err(|e| e.to_string())
    }
}
