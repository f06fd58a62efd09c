//! The layered BSDF against closed forms and against itself: a smooth clear coat over a
//! Lambertian base (the albedo of the two-interface problem in closed form), eval against
//! sample, the adjoint, a rough coat's energy, and a conductor base.
//!
//! Tolerances: 5 standard errors of the estimates plus 1e-3 (the closed form's quadrature).

use multibounce::bsdf::{Bsdf, BsdfFlags, SampleValues, TransportMode};
use multibounce::layered::{Layered, Slab};
use multibounce::materials::{Lambertian, SmoothDielectric, dielectric_fresnel};
use multibounce::models::dielectric::SingleDielectric;
use multibounce::models::{ModelKind, Options, build};
use multibounce::sampling::{stream, uniform};
use multibounce::{Distribution, Fresnel, Microfacet, Params, Rgb};
use std::sync::Arc;

fn coat_over(bottom: Arc<dyn Bsdf>, eta: f32, thickness: f32) -> Layered {
    let slab = Slab { thickness, albedo: Rgb::ZERO, g: 0.0, max_depth: 64, samples: 1 };
    Layered::new(Arc::new(SmoothDielectric { eta }), bottom, slab).unwrap()
}

fn dir(mu: f32) -> glam::Vec3 {
    glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu)
}

/// Mean and standard error of the sample weights from `wi` (the channel mean, as
/// `albedo_by_eval` takes it).
fn albedo_by_sample(m: &dyn Bsdf, wi: glam::Vec3, n: u64, seed: u64) -> (f64, f64) {
    let mut rng = stream(seed, 0);
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let u = SampleValues { uc: uniform(&mut rng), u: [uniform(&mut rng), uniform(&mut rng)] };
        let w = m
            .sample_with(wi, u, TransportMode::Radiance, &mut rng)
            .map_or(0.0, |s| f64::from(multibounce::spectrum::mean(s.weight)));
        s += w;
        s2 += w * w;
    }
    let mean = s / n as f64;
    (mean, ((s2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt())
}

/// The albedo of a smooth coat over a Lambertian base (albedo A) through an absorbing
/// slab of thickness `t`: `E = R + (1 - R) exp(-t / mu_t) A X_out / (1 - A X_back)`. Light
/// that enters (refracted cosine `mu_t`) reaches the base; what the base reflects is
/// diffuse inside, and of its cosine-weighted internal directions (cosine `m`) a share
/// `X_out = 2 int exp(-t/m) (1 - F_inside(m)) m dm` leaves and `X_back = 2 int exp(-2t/m)
/// F_inside(m) m dm` comes back to the base. With `t = 0`: `X_out = 1 - F_int`,
/// `X_back = F_int`, the two-interface result.
fn closed_form(eta: f32, a: f32, mu: f32, t: f64) -> f64 {
    let (r, mu_t) = dielectric_fresnel(mu, 1.0 / eta);
    let n = 20_000;
    let (mut x_out, mut x_back) = (0.0f64, 0.0f64);
    for i in 0..n {
        let m = (i as f64 + 0.5) / n as f64;
        let f = f64::from(dielectric_fresnel(m as f32, eta).0);
        x_out += 2.0 * (-t / m).exp() * (1.0 - f) * m / n as f64;
        x_back += 2.0 * (-2.0 * t / m).exp() * f * m / n as f64;
    }
    let (r, a) = (f64::from(r), f64::from(a));
    r + (1.0 - r) * (-t / f64::from(mu_t)).exp() * a * x_out / (1.0 - a * x_back)
}

#[test]
fn a_clear_coat_over_lambert_matches_the_closed_form() {
    for (eta, a, mu) in [(1.5f32, 0.8f32, 0.9f32), (1.5, 0.5, 0.4), (2.0, 1.0, 0.7)] {
        let m = coat_over(Arc::new(Lambertian { albedo: Rgb::splat(a) }), eta, 1e-6);
        let wi = dir(mu);
        let expected = closed_form(eta, a, mu, 0.0);
        let (e, se) = albedo_by_sample(&m, wi, 400_000, 1);
        assert!(
            (e - expected).abs() < 5.0 * se + 1e-3,
            "sample, eta {eta}, A {a}, mu {mu}: {e:.4} +- {se:.1e} against {expected:.4}"
        );
        // Eval over cosine-sampled directions misses only the coat's delta reflection.
        let (ev, sev) = multibounce::testing::albedo_by_eval(&m, wi, 200_000, &mut stream(2, 0));
        let r = f64::from(dielectric_fresnel(mu, 1.0 / eta).0);
        assert!(
            (ev + r - expected).abs() < 5.0 * sev + 1e-3,
            "eval, eta {eta}, A {a}, mu {mu}: {:.4} +- {sev:.1e} against {expected:.4}",
            ev + r
        );
    }
}

#[test]
fn absorption_in_the_slab_matches_the_closed_form() {
    // Thin (no loss), half a mean free path and two, at two incidences; A = 1 and 0.6.
    for (t, a, mu) in [(1e-6f32, 1.0f32, 1.0f32), (0.5, 1.0, 1.0), (0.5, 0.6, 0.5), (2.0, 1.0, 0.8)] {
        let m = coat_over(Arc::new(Lambertian { albedo: Rgb::splat(a) }), 1.5, t);
        let expected = closed_form(1.5, a, mu, f64::from(t));
        let (e, se) = albedo_by_sample(&m, dir(mu), 200_000, 3);
        assert!(
            (e - expected).abs() < 5.0 * se + 1e-3,
            "t {t}, A {a}, mu {mu}: {e:.4} +- {se:.1e} against {expected:.4}"
        );
    }
}

#[test]
fn eval_matches_sample_and_importance_is_the_adjoint() {
    // A rough coat over rough gold: the mean of f cos / p over sampled directions equals
    // the sample weights' mean (both estimate the albedo), and f(wi, wo) in importance
    // transport equals f(wo, wi) in radiance transport.
    let mf = Microfacet::isotropic(Distribution::Ggx, 0.3).unwrap();
    let gold = build(
        ModelKind::Cui2023,
        Params::new(Microfacet::isotropic(Distribution::Ggx, 0.5).unwrap(), Fresnel::preset("Au").unwrap()),
        Options::default(),
    )
    .unwrap();
    let m = Layered::new(
        Arc::new(SingleDielectric { microfacet: mf, eta: 1.5, correlated: true, pbrt_masking: false }),
        Arc::from(gold),
        Slab { thickness: 0.05, albedo: Rgb::ZERO, g: 0.0, max_depth: 32, samples: 1 },
    )
    .unwrap();
    assert!(m.flags().contains(BsdfFlags::STOCHASTIC) && !m.flags().contains(BsdfFlags::SPECULAR));
    let wi = dir(0.6);
    let (e_sample, s1) = albedo_by_sample(&m, wi, 400_000, 5);
    let (e_eval, s2) = multibounce::testing::albedo_by_eval(&m, wi, 400_000, &mut stream(6, 0));
    assert!(
        (e_sample - e_eval).abs() < 5.0 * s1.hypot(s2) + 1e-3,
        "sample {e_sample:.4} +- {s1:.1e}, eval {e_eval:.4} +- {s2:.1e}"
    );
    let (a, b) = (dir(0.3), glam::Vec3::new(-0.5, 0.4, 0.768_114_6));
    let mean = |x: glam::Vec3, y: glam::Vec3, mode: TransportMode, seed: u64| {
        let mut rng = stream(seed, 0);
        let n = 200_000;
        let v: Vec<f64> = (0..n).map(|_| f64::from(m.eval_with(x, y, mode, &mut rng, &mut []).x)).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        (mean, (var / n as f64).sqrt())
    };
    let (f_rad, sa) = mean(b, a, TransportMode::Radiance, 7);
    let (f_imp, sb) = mean(a, b, TransportMode::Importance, 8);
    assert!((f_rad - f_imp).abs() < 5.0 * sa.hypot(sb) + 1e-4, "adjoint: {f_rad} +- {sa} against {f_imp} +- {sb}");
    // The layered material is reciprocal (both interfaces are): f(a, b) = f(b, a).
    let (f_ab, sc) = mean(a, b, TransportMode::Radiance, 9);
    assert!((f_rad - f_ab).abs() < 5.0 * sa.hypot(sc) + 1e-4, "reciprocity: {f_rad} +- {sa} against {f_ab} +- {sc}");
    // Energy: a coat over a conductor never reflects more than it receives.
    assert!(e_sample < 1.0 && e_sample > 0.2, "{e_sample}");
}

#[test]
fn a_scattering_slab_conserves_energy_over_a_white_base() {
    // Medium albedo 1 (no absorption) over a white base under a clear coat: everything
    // comes back out, whatever the thickness and the phase function.
    let m = Layered::new(
        Arc::new(SmoothDielectric { eta: 1.5 }),
        Arc::new(Lambertian { albedo: Rgb::ONE }),
        Slab { thickness: 0.5, albedo: Rgb::ONE, g: 0.6, max_depth: 512, samples: 1 },
    )
    .unwrap();
    let (e, se) = albedo_by_sample(&m, dir(0.8), 200_000, 10);
    assert!((e - 1.0).abs() < 5.0 * se + 2e-3, "{e} +- {se}");
    let (ev, sev) = multibounce::testing::albedo_by_eval(&m, dir(0.8), 200_000, &mut stream(11, 0));
    let r = f64::from(dielectric_fresnel(0.8, 1.0 / 1.5).0);
    assert!((ev + r - 1.0).abs() < 5.0 * sev + 2e-3, "eval {} +- {sev}", ev + r);
}

/// The constructor refuses what no coating can be: a coat that does not transmit, a base
/// that does, and slab parameters out of range, each with a message naming it.
#[test]
fn layered_refuses_bad_coats_bases_and_slabs() {
    let glass: Arc<dyn Bsdf> = Arc::new(SmoothDielectric { eta: 1.5 });
    let white: Arc<dyn Bsdf> = Arc::new(Lambertian { albedo: Rgb::ONE });
    let ok = Slab::default();
    assert!(Layered::new(glass.clone(), white.clone(), ok).is_ok());
    assert!(Layered::new(white.clone(), white.clone(), ok).unwrap_err().to_string().contains("coating"));
    assert!(Layered::new(glass.clone(), glass.clone(), ok).unwrap_err().to_string().contains("base"));
    for (bad, name) in [
        (Slab { thickness: 0.0, ..ok }, "thickness"),
        (Slab { thickness: f32::NAN, ..ok }, "thickness"),
        (Slab { albedo: Rgb::splat(1.5), ..ok }, "albedo"),
        (Slab { g: 1.0, ..ok }, "g"),
        (Slab { max_depth: 0, ..ok }, "max depth"),
        (Slab { samples: 5000, ..ok }, "samples"),
    ] {
        let e = Layered::new(glass.clone(), white.clone(), bad).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
    }
}
