//! Property tests over the whole input domain of every model: no NaN, no infinity, no
//! negative value, no panic; albedo never above 1 by more than its noise for F <= 1.

mod common;
use glam::Vec3;
use multibounce::models::{Estimator, ModelKind, Options, build};
use multibounce::sampling::stream;
use multibounce::testing::albedo;
use multibounce::{Distribution, Fresnel, Microfacet, Params};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn fresnel_strategy() -> impl Strategy<Value = Fresnel> {
    prop_oneof![
        Just(Fresnel::One),
        prop::sample::select(vec!["Au", "Ag", "Cu", "Al", "Cr", "Fe", "Ti", "Ni"])
            .prop_map(|n| Fresnel::preset(n).unwrap()),
        (0.0f32..=1.0, 0.0f32..=1.0, 0.0f32..=1.0)
            .prop_map(|(r, g, b)| Fresnel::Schlick { f0: multibounce::Rgb::new(r, g, b) }),
    ]
}

/// Roughness in [1e-4, 4] (log-uniform) and an anisotropy ratio up to 100.
fn surface_strategy() -> impl Strategy<Value = Microfacet> {
    (prop::bool::ANY, -4.0f32..0.6, -2.0f32..2.0).prop_map(|(ggx, la, lr)| {
        let d = if ggx { Distribution::Ggx } else { Distribution::Beckmann };
        let ax = 10f32.powf(la).clamp(1e-4, 4.0);
        let ay = (ax * 10f32.powf(lr)).clamp(1e-4, 4.0);
        Microfacet::new(d, ax, ay).unwrap()
    })
}

/// Unit directions over the whole sphere, with the edge cases weighted in: exactly normal,
/// grazing, below the horizon.
fn direction_strategy() -> impl Strategy<Value = Vec3> {
    prop_oneof![
        Just(Vec3::Z),
        Just(-Vec3::Z),
        (0.0f32..360.0).prop_map(|p| multibounce::direction_deg(89.999, p)),
        (0.0f32..360.0).prop_map(|p| multibounce::direction_deg(90.0, p)),
        (0.0f32..180.0, 0.0f32..360.0).prop_map(|(t, p)| multibounce::direction_deg(t, p)),
        (0.0f32..1e-3, 0.0f32..360.0).prop_map(|(t, p)| multibounce::direction_deg(t, p)),
    ]
}

fn valid(c: multibounce::Rgb) -> bool {
    c.is_finite() && c.min_element() >= 0.0
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, rng_seed: RngSeed::Fixed(0x6d62_0001), ..ProptestConfig::default() })]

    #[test]
    fn eval_sample_pdf_are_finite_and_non_negative(
        model in prop::sample::select(ModelKind::ALL.to_vec()),
        estimator in prop::sample::select(Estimator::ALL.to_vec()),
        mf in surface_strategy(),
        fresnel in fresnel_strategy(),
        wi in direction_strategy(),
        wo in direction_strategy(),
        seed in 0u64..1000,
    ) {
        let options = Options { estimator: Some(estimator), ..Options::default() }.for_model(model);
        let m = build(model, Params::new(mf, fresnel), options).unwrap();
        let mut rng = stream(seed, 0);
        for _ in 0..4 {
            let f = m.eval(wi, wo, &mut rng);
            prop_assert!(valid(f), "{model} eval {wi} {wo}: {f}");
            let p = m.pdf(wi, wo);
            prop_assert!(p.is_finite() && p >= 0.0, "{model} pdf {p}");
            if let Some(s) = m.sample_stream(wi, &mut rng) {
                prop_assert!(valid(s.weight) && s.pdf.is_finite() && s.pdf >= 0.0, "{model} sample {s:?}");
                prop_assert!(s.wo.z > 0.0 && (s.wo.length() - 1.0).abs() < 1e-3, "{model} wo {}", s.wo);
                prop_assert!(s.bounces >= 1 && s.bounces <= m.max_bounces());
            }
        }
    }

    #[test]
    fn arbitrary_floats_never_poison_the_api(
        model in prop::sample::select(ModelKind::ALL.to_vec()),
        raw in prop::array::uniform6(prop_oneof![
            Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(0.0f32), Just(-0.0f32),
            Just(f32::MIN_POSITIVE / 4.0), Just(1e30f32), -2.0f32..2.0,
        ]),
    ) {
        let m = build(model, Params::new(Microfacet::isotropic(Distribution::Ggx, 0.5).unwrap(), Fresnel::One), Options::default()).unwrap();
        let (wi, wo) = (Vec3::new(raw[0], raw[1], raw[2]), Vec3::new(raw[3], raw[4], raw[5]));
        let mut rng = stream(1, 0);
        prop_assert!(valid(m.eval(wi, wo, &mut rng)));
        prop_assert!(m.pdf(wi, wo).is_finite() && m.pdf(wi, wo) >= 0.0);
        if let Some(s) = m.sample_stream(wi, &mut rng) {
            prop_assert!(valid(s.weight));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, rng_seed: RngSeed::Fixed(0x6d62_0002), ..ProptestConfig::default() })]

    #[test]
    fn albedo_never_exceeds_one_beyond_its_noise(
        model in prop::sample::select(ModelKind::ALL.to_vec()),
        mf in surface_strategy(),
        fresnel in fresnel_strategy(),
        theta in 0.0f32..89.9,
        seed in 0u64..1000,
    ) {
        let m = build(model, Params::new(mf, fresnel).with_max_bounces(64).unwrap(), Options::default()).unwrap();
        let e = albedo(m.as_ref(), multibounce::direction_deg(theta, 0.0), 20_000, 0, &mut stream(seed, 1));
        // The compensation models are exact only up to their tables (1e-2).
        let floor = if matches!(model, ModelKind::KullaConty | ModelKind::Turquin) { 1e-2 } else { 1e-3 };
        for c in e.rgb.to_array().iter().zip(e.rgb_stderr.to_array()) {
            prop_assert!((*c.0 as f64) <= 1.0 + 5.0 * c.1 as f64 + floor, "{model} {mf:?} {fresnel:?} theta {theta}: {e:?}");
        }
    }
}
