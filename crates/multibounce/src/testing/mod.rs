//! Test harnesses of this workspace's tests and fuzzers: the chi-square tests of sampling,
//! quadratures, the independent depth Monte Carlo of the segment term, and the fuzz body of
//! the BRDF API. Hidden from the documentation: not part of the library's API (the
//! estimators the command line and the Python package use are [`crate::estimate`]).
//!
//! These allocate (histograms, per-order tables) and are not part of any per-sample path.

pub mod chi_square;
pub mod quadrature;

pub use crate::estimate::*;
pub use chi_square::*;
pub use quadrature::*;

use crate::spectrum::Rgb;
use glam::Vec3;

/// Fuzz body for the BRDF API: `data` picks a model, distribution, roughness, Fresnel and
/// two arbitrary vectors (any f32 bit patterns: NaN, infinities, subnormals, non-unit).
/// Construction may refuse the parameters; whatever is built must return finite,
/// non-negative values and never panic. Panics (the fuzzer's signal) on a violation.
pub fn fuzz_brdf(data: &[u8]) {
    use crate::models::{Estimator, ModelKind, Options, build};
    use crate::{Distribution, Fresnel, Microfacet, Params};
    if data.len() < 4 {
        return;
    }
    let f = |i: usize| {
        let b = [0, 1, 2, 3].map(|k| data.get(4 + 4 * i + k).copied().unwrap_or(0));
        f32::from_le_bytes(b)
    };
    let model = ModelKind::ALL[data[0] as usize % ModelKind::ALL.len()];
    let distribution = if data[1].is_multiple_of(2) { Distribution::Ggx } else { Distribution::Beckmann };
    let fresnel = match data[2] % 4 {
        0 => Fresnel::One,
        1 => Fresnel::preset(["Au", "Ag", "Cu", "Al", "Cr", "Fe", "Ti", "Ni"][data[3] as usize % 8])
            .unwrap_or(Fresnel::One),
        2 => Fresnel::schlick(Rgb::new(f(8), f(9), f(10))).unwrap_or(Fresnel::One),
        _ => Fresnel::conductor(Rgb::new(f(8), f(9), f(10)), Rgb::new(f(11), f(12), f(13))).unwrap_or(Fresnel::One),
    };
    let Ok(mf) = Microfacet::new(distribution, f(0), f(1)) else {
        return;
    };
    let Ok(params) = Params::new(mf, fresnel).with_max_bounces((data[3] as u32 % 32).max(1)) else {
        return;
    };
    let estimator = Estimator::ALL[usize::from((data[1] >> 1) % 3)];
    let options = Options { estimator: Some(estimator), ..Options::default() }.for_model(model);
    let Ok(m) = build(model, params, options) else {
        return;
    };
    let (wi, wo) = (Vec3::new(f(2), f(3), f(4)), Vec3::new(f(5), f(6), f(7)));
    let mut rng = crate::sampling::stream(u64::from(data[3]), 0);
    let ok = |c: Rgb| c.is_finite() && c.min_element() >= 0.0;
    for (a, b) in [(wi, wo), (wi.normalize_or_zero(), wo.normalize_or_zero())] {
        let v = m.eval(a, b, &mut rng);
        assert!(ok(v), "{model} eval({a}, {b}) = {v}");
        let p = m.pdf(a, b);
        assert!(p.is_finite() && p >= 0.0, "{model} pdf({a}, {b}) = {p}");
        if let Some(s) = m.sample_stream(a, &mut rng) {
            assert!(
                ok(s.weight) && s.pdf.is_finite() && s.pdf >= 0.0 && s.wo.is_finite(),
                "{model} sample({a}) = {s:?}"
            );
        }
    }
}
