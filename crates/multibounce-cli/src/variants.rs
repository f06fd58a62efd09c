//! The one list of compared model variants (a model and its options), shared by
//! `efficiency`, `report` and `compare`.

use multibounce::models::{Estimator, ModelKind, Options, Sampler};

/// A model by name with its options, and the label the tables print.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    pub model: ModelKind,
    pub options: Options,
    pub label: &'static str,
}

/// `model` with the given options (`None`: the model's default).
const fn variant(
    model: ModelKind,
    estimator: Option<Estimator>,
    sampler: Option<Sampler>,
    label: &'static str,
) -> Variant {
    Variant {
        model,
        options: Options { estimator, mis_pdf: None, sampler, uncorrelated: false, pbrt_masking: false },
        label,
    }
}

/// The stochastic estimators, `heitz2016` first (the baseline every ratio is taken to).
/// `cui2023 mis` is the default; `cui2023 pt` the paper's Algorithm 3 with the exit
/// roulette; `cui2023 paper` the paper's own setting: Algorithm 2's sampler and the
/// released depth roulette (in eval, only the roulette differs from `cui2023 pt`).
/// `bitterli2022` and `wang2022` get the same estimators (their best version is `mis`).
pub const STOCHASTIC: [Variant; 9] = [
    variant(ModelKind::Heitz2016, None, None, "heitz2016"),
    variant(ModelKind::Cui2023, Some(Estimator::Mis), None, "cui2023 mis"),
    variant(ModelKind::Cui2023, Some(Estimator::Pt), None, "cui2023 pt"),
    variant(ModelKind::Cui2023, Some(Estimator::Pt), Some(Sampler::Paper), "cui2023 paper"),
    variant(ModelKind::Cui2023, Some(Estimator::Bdpt), None, "cui2023 bdpt"),
    variant(ModelKind::Bitterli2022, Some(Estimator::Mis), None, "bitterli2022 mis"),
    variant(ModelKind::Bitterli2022, Some(Estimator::Pt), None, "bitterli2022 pt"),
    variant(ModelKind::Wang2022, Some(Estimator::Mis), None, "wang2022 mis"),
    variant(ModelKind::Wang2022, Some(Estimator::Bdpt), None, "wang2022 bdpt"),
];

/// The deterministic models.
pub const DETERMINISTIC: [Variant; 4] = [
    variant(ModelKind::Single, None, None, "single"),
    variant(ModelKind::KullaConty, None, None, "kulla-conty"),
    variant(ModelKind::Turquin, None, None, "turquin"),
    variant(ModelKind::Tabulated, None, None, "tabulated"),
];

/// The variant called `label` in [`STOCHASTIC`] or [`DETERMINISTIC`].
#[must_use]
pub fn by_label(label: &str) -> Option<Variant> {
    STOCHASTIC.iter().chain(&DETERMINISTIC).find(|v| v.label == label).copied()
}

impl Variant {
    /// The model with these options.
    pub fn build(&self, params: multibounce::Params) -> Result<Box<dyn multibounce::Bsdf>, String> {
        multibounce::models::build(self.model, params, self.options).map_err(|e| e.to_string())
    }
}
