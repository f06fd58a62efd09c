//! The rest of the field: bidirectional cui2023, bitterli2022, wang2022, the energy
//! compensations and their tables, and finiteness of every model.

mod common;
use common::*;
use glam::Vec3;
use multibounce::models::energy::{self, EnergyTable, alpha_at, compute_albedo, mu_at};
use multibounce::models::{Bitterli2022, Cui2023, Estimator, ModelKind, Options, Sampler, Single, Wang2022, build};
use multibounce::sampling::stream;
use multibounce::testing::{albedo, albedo_by_eval, albedo_quadrature, eval_mean};
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params};

fn cui(p: Params, estimator: Estimator) -> Cui2023 {
    Cui2023 { estimator, ..Cui2023::new(p) }
}

fn configs() -> Vec<(Microfacet, Fresnel, f32)> {
    vec![
        (ggx(0.5), Fresnel::One, 40.0),
        (ggx(1.0), Fresnel::preset("Au").unwrap(), 70.0),
        (Microfacet::new(Distribution::Ggx, 0.2, 0.9).unwrap(), Fresnel::One, 60.0),
        (beckmann(0.8), Fresnel::preset("Cu").unwrap(), 30.0),
    ]
}

/// Per-order eval of two models at a few direction pairs, 5 sigma.
fn agree_per_order(a: &dyn Bsdf, b: &dyn Bsdf, theta: f32, samples: u64, seed: u64) {
    for (j, (to, phi)) in [(20.0, 180.0), (60.0, 90.0), (75.0, 0.0)].into_iter().enumerate() {
        let (wi, wo) = (dir(theta, 0.0), dir(to, phi));
        let x = eval_mean(a, wi, wo, samples, 5, &mut stream(seed, j as u64));
        let y = eval_mean(b, wi, wo, samples, 5, &mut stream(seed + 1, j as u64));
        for k in 0..5 {
            let sigma = x.order_stderr[k].hypot(y.order_stderr[k]);
            let what = format!("{} vs {} order {} wi {theta} wo {to},{phi}", a.name(), b.name(), k + 1);
            assert_close(&what, x.order_value[k], y.order_value[k], sigma, 1e-4 * (1.0 + y.order_value[0]));
        }
    }
}

#[test]
fn cui2023_bdpt_agrees_with_pt_per_order() {
    for (i, (mf, fresnel, theta)) in configs().into_iter().enumerate() {
        let p = params(mf, fresnel, 10);
        agree_per_order(&cui(p, Estimator::Bdpt), &cui(p, Estimator::Pt), theta, 100_000, 100 + 2 * i as u64);
    }
}

#[test]
fn cui2023_mis_agrees_with_pt_per_order() {
    for (i, (mf, fresnel, theta)) in configs().into_iter().enumerate() {
        let p = params(mf, fresnel, 10);
        agree_per_order(&cui(p, Estimator::Mis), &cui(p, Estimator::Pt), theta, 100_000, 150 + 2 * i as u64);
    }
}

/// Grazing light on a very rough surface: many paths go on after an upward direction,
/// where the exit roulette's continue probability enters the forward density of the MIS
/// weights. Leaving it out of the reverse strategy's weight biases orders 3 and 4 by about
/// 8 and 10 sigma at this count (checked); the weights as they are agree with `pt`.
#[test]
fn cui2023_mis_weights_include_the_exit_roulette() {
    let p = params(ggx(1.5), Fresnel::One, 10);
    let (wi, wo) = (dir(80.0, 0.0), dir(60.0, 180.0));
    let x = eval_mean(&cui(p, Estimator::Mis), wi, wo, 2_000_000, 5, &mut stream(180, 0));
    let y = eval_mean(&cui(p, Estimator::Pt), wi, wo, 2_000_000, 5, &mut stream(181, 0));
    for k in 1..4 {
        let sigma = x.order_stderr[k].hypot(y.order_stderr[k]);
        assert_close(&format!("mis vs pt order {}", k + 1), x.order_value[k], y.order_value[k], sigma, 1e-5);
    }
}

#[test]
fn bitterli2022_mis_agrees_with_its_pt_per_order() {
    let p = params(ggx(0.4), Fresnel::preset("Au").unwrap(), 10);
    let pt = Bitterli2022 { estimator: Estimator::Pt, ..Bitterli2022::new(p) };
    agree_per_order(&Bitterli2022::new(p), &pt, 40.0, 100_000, 170);
}

#[test]
fn furnace_cui2023_every_estimator_eval_is_one() {
    for (i, (mf, theta)) in
        [(ggx(0.3), 30.0), (ggx(1.0), 60.0), (beckmann(1.5), 0.0), (ggx(0.6), 80.0)].into_iter().enumerate()
    {
        for estimator in Estimator::ALL {
            let m = cui(params(mf, Fresnel::One, 256), estimator);
            let (a, se) = albedo_by_eval(&m, dir(theta, 0.0), 100_000, &mut stream(200 + i as u64, 0));
            assert_close(&format!("{estimator:?} furnace {mf:?} theta {theta}"), a, 1.0, se, 1e-3);
        }
    }
}

#[test]
fn bitterli2022_agrees_with_cui2023_per_order() {
    for (i, (mf, fresnel, theta)) in configs().into_iter().enumerate() {
        let p = params(mf, fresnel, 10);
        agree_per_order(&Bitterli2022::new(p), &Cui2023::new(p), theta, 100_000, 300 + 2 * i as u64);
        let wi = dir(theta, 0.0);
        // Their own position-free samplers (the default for both is the same random walk).
        let a = albedo(
            &Bitterli2022 { sampler: Sampler::Paper, ..Bitterli2022::new(p) },
            wi,
            200_000,
            5,
            &mut stream(310, i as u64),
        );
        let b =
            albedo(&Cui2023 { sampler: Sampler::Paper, ..Cui2023::new(p) }, wi, 200_000, 5, &mut stream(311, i as u64));
        for k in 0..5 {
            let s = a.order_stderr[k].hypot(b.order_stderr[k]);
            assert_close(&format!("bitterli albedo order {}", k + 1), a.order_value[k], b.order_value[k], s, 2e-4);
        }
    }
}

#[test]
fn bitterli2022_breakdown_is_counted_and_fails_safe() {
    // Nearly equal downward rates: the hyperexponential divides by their difference.
    let mut h = multibounce::models::bitterli2022::HyperExponential::<4>::new(-2.0);
    h.push(-2.000_000_1);
    let p = h.exit(0.7);
    let exact = 2.0 * 2.000_000_1 / ((2.0 + 0.7) * (2.000_000_1 + 0.7));
    assert!(!((p as f64 - exact).abs() <= 1e-3 * exact), "f32 expansion unexpectedly exact: {p} vs {exact}");
    // The model stays finite on the paths where the expansion is worst (rough, grazing).
    let mut rng = stream(320, 0);
    let mf = ggx(1.5);
    let b = Bitterli2022::new(params(mf, Fresnel::One, 64));
    for i in 0..20_000 {
        let (f, _) = b.eval_checked(dir(85.0, 0.0), dir((i % 89) as f32, 180.0), &mut rng, &mut []);
        assert!(f.is_finite() && f.min_element() >= 0.0);
    }
    // And the diagnosis finds the breakdown on random walks at normal incidence, where
    // consecutive downward rates are most often close: with ~30k connections and a
    // breakdown rate of a few per thousand, finding none would mean the comparison is broken.
    let d = multibounce::models::bitterli2022::diagnose(&mf, dir(0.0, 0.0), 20_000, 64, &mut rng);
    assert!(d.connections > 20_000, "{d:?}");
    assert!(d.inaccurate > 0, "no f32 breakdown found: {d:?}");
    assert!((d.inaccurate as f64) < 0.05 * d.connections as f64, "implausibly many: {d:?}");
    assert!(d.dropped <= d.inaccurate + d.non_finite, "{d:?}");
}

#[test]
fn wang2022_single_bounce_part_equals_single() {
    let mut rng = stream(400, 0);
    for correlated in [true, false] {
        for mf in [ggx(0.3), beckmann(0.9), Microfacet::new(Distribution::Ggx, 0.1, 0.6).unwrap()] {
            let fresnel = Fresnel::preset("Al").unwrap();
            let w = Wang2022 { correlated, ..Wang2022::new(params(mf, fresnel, 10)) };
            let s = Single { microfacet: mf, fresnel, correlated };
            for (ti, to, phi) in [(0.0, 30.0, 0.0), (45.0, 45.0, 180.0), (80.0, 20.0, 90.0)] {
                let (wi, wo) = (dir(ti, 0.0), dir(to, phi));
                let mut orders = [multibounce::Rgb::ZERO; 10];
                w.eval_orders(wi, wo, &mut rng, &mut orders);
                let e = s.eval(wi, wo, &mut rng);
                assert!((orders[0] - e).abs().max_element() <= 1e-5 * e.max_element(), "{orders:?} vs {e}");
            }
        }
    }
}

#[test]
fn wang2022_bdpt_agrees_with_its_pt() {
    let p = params(ggx(0.8), Fresnel::One, 10);
    let pt = Wang2022 { estimator: Estimator::Pt, ..Wang2022::new(p) };
    let bd = Wang2022 { estimator: Estimator::Bdpt, ..pt };
    agree_per_order(&bd, &pt, 50.0, 100_000, 410);
    agree_per_order(&Wang2022::new(p), &pt, 50.0, 100_000, 412);
}

#[test]
fn wang2022_is_biased_at_two_bounces() {
    // Its local shadowing treats heights as independent: the second order differs from
    // the exact model by far more than the noise (the sign and size are reported, not fixed).
    let p = params(ggx(1.0), Fresnel::One, 10);
    let wi = dir(60.0, 0.0);
    let a = albedo(&Wang2022::new(p), wi, 400_000, 3, &mut stream(420, 0));
    let b = albedo(&Cui2023::new(p), wi, 400_000, 3, &mut stream(421, 0));
    let sigma = a.order_stderr[1].hypot(b.order_stderr[1]);
    assert!((a.order_value[1] - b.order_value[1]).abs() > 10.0 * sigma, "{:?} vs {:?}", a.order_value, b.order_value);
}

#[test]
fn committed_energy_tables_regenerate() {
    for (d, rows) in [(Distribution::Ggx, [0usize, 20, 41, 63]), (Distribution::Beckmann, [5, 30, 50, 63])] {
        let t = energy::table(d);
        for i in rows {
            for j in [0usize, 5, 17, 31] {
                let fresh = compute_albedo(d, alpha_at(i), mu_at(j), 256) as f32;
                assert!((fresh - t.entry(i, j)).abs() < 2e-6, "{d:?} [{i}][{j}]: {fresh} vs {}", t.entry(i, j));
            }
        }
    }
    assert!(EnergyTable::parse("alpha,1\n0.1,0.5\n").is_err());
}

#[test]
fn energy_table_matches_independent_quadrature_off_grid() {
    // Interpolated E against a direction-space quadrature of `single`: the table accuracy.
    let t = energy::table(Distribution::Ggx);
    let mut rng = stream(0, 0);
    for (alpha, mu) in [(0.25f32, 0.9f32), (0.7, 0.5), (1.3, 0.3), (0.45, 0.15)] {
        let q = albedo_quadrature(
            &Single::new(ggx(alpha), Fresnel::One),
            Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu),
            256,
            &mut rng,
        )
        .x;
        let e = t.e(alpha, mu);
        assert!((q - e).abs() < 5e-3, "alpha {alpha} mu {mu}: table {e} vs quadrature {q}");
    }
}

#[test]
fn furnace_energy_compensation_is_one_within_table_accuracy() {
    // Accuracy of the tables (bilinear interpolation on a 32 x 32 grid): 1e-2.
    let mut rng = stream(430, 0);
    for name in [ModelKind::KullaConty, ModelKind::Turquin] {
        for mf in [ggx(0.2), ggx(0.7), ggx(1.4), beckmann(0.5), beckmann(1.1)] {
            let m = build(name, params(mf, Fresnel::One, 1), Options::default()).unwrap();
            for theta in [0.0f32, 40.0, 70.0, 85.0] {
                let a = albedo_quadrature(m.as_ref(), dir(theta, 0.0), 256, &mut rng).x as f64;
                assert!((a - 1.0).abs() < 1e-2, "{name} {mf:?} theta {theta}: albedo {a}");
                let s = albedo(m.as_ref(), dir(theta, 0.0), 100_000, 1, &mut rng);
                assert_close(&format!("{name} sampled albedo"), s.value, a, s.stderr, 2e-3);
            }
        }
    }
}

#[test]
fn kulla_conty_sample_matches_its_pdf() {
    use multibounce::testing::{HemisphereGrid, chi2_sample_vs_pdf};
    let grid = HemisphereGrid { n_cos: 16, n_phi: 32, below: false };
    let m =
        build(ModelKind::KullaConty, params(ggx(0.5), Fresnel::preset("Au").unwrap(), 1), Options::default()).unwrap();
    let c = chi2_sample_vs_pdf(m.as_ref(), dir(50.0, 0.0), grid, 300_000, &mut stream(440, 0));
    assert!(c.p_value > 1e-4, "{c:?}");
}

#[test]
fn every_model_is_finite_on_a_dense_grid_including_grazing_and_near_specular() {
    let mut rng = stream(500, 0);
    let thetas = [0.0f32, 0.5, 10.0, 30.0, 60.0, 80.0, 89.0, 89.9];
    for name in ModelKind::ALL {
        for estimator in Estimator::ALL {
            for (d, alpha) in [
                (Distribution::Ggx, 1e-3f32),
                (Distribution::Ggx, 0.05),
                (Distribution::Ggx, 2.0),
                (Distribution::Beckmann, 1e-3),
                (Distribution::Beckmann, 2.0),
            ] {
                let mf = Microfacet::isotropic(d, alpha).unwrap();
                let m = build(
                    name,
                    params(mf, Fresnel::preset("Cu").unwrap(), 10),
                    Options { estimator: Some(estimator), ..Options::default() }.for_model(name),
                )
                .unwrap();
                for ti in thetas {
                    let wi = dir(ti, 0.0);
                    for to in thetas {
                        for phi in [0.0f32, 90.0, 180.0] {
                            let wo = dir(to, phi);
                            let f = m.eval(wi, wo, &mut rng);
                            assert!(
                                f.is_finite() && f.min_element() >= 0.0,
                                "{name} {d:?} {alpha} eval {ti} {to} {phi}: {f}"
                            );
                            let p = m.pdf(wi, wo);
                            assert!(p.is_finite() && p >= 0.0, "{name} pdf: {p}");
                        }
                    }
                    for _ in 0..50 {
                        if let Some(s) = m.sample_stream(wi, &mut rng) {
                            assert!(
                                s.weight.is_finite()
                                    && s.weight.min_element() >= 0.0
                                    && s.pdf.is_finite()
                                    && s.pdf >= 0.0,
                                "{name} sample {s:?}"
                            );
                            assert!(s.wo.z > 0.0 && (s.wo.length() - 1.0).abs() < 1e-3);
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn wang2022_mis_lobe_is_a_normalised_cosine() {
    // Its MIS pdf is the single-bounce VNDF pdf plus cos / pi (it used to add a bare cos,
    // which integrates to pi): the difference integrates to 1 over the hemisphere.
    let w = Wang2022::new(params(ggx(0.7), Fresnel::One, 10));
    let mf = ggx(0.7);
    let wi = dir(40.0, 0.0);
    let mut rng = stream(450, 0);
    let n = 200_000;
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        // Uniform on the hemisphere: density 1 / (2 pi).
        let (u1, u2) = (multibounce::sampling::uniform(&mut rng), multibounce::sampling::uniform(&mut rng));
        let z = u1.max(1e-4);
        let r = (1.0 - z * z).sqrt();
        let wo = Vec3::new(r * (std::f32::consts::TAU * u2).cos(), r * (std::f32::consts::TAU * u2).sin(), z);
        let lobe = (w.pdf(wi, wo) - Single::vndf_pdf(&mf, wi, wo)) as f64 * std::f64::consts::TAU;
        s += lobe;
        s2 += lobe * lobe;
    }
    let mean = s / n as f64;
    let se = ((s2 / n as f64 - mean * mean) / n as f64).sqrt();
    assert_close("wang2022 MIS lobe integral", mean, 1.0, se, 1e-3);
}
