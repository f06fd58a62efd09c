//! The models against each other and against closed forms: furnace, single-bounce
//! identities, per-order agreement of the position-free estimators with the random walk,
//! reciprocity, sampling, and pdf sanity.

mod common;
use common::*;
use glam::Vec3;
use multibounce::models::{Cui2023, Heitz2016, ModelKind, Options, Sampler, Single, build};
use multibounce::sampling::stream;
use multibounce::testing::{
    HemisphereGrid, albedo, albedo_quadrature, chi2_sample_vs_pdf, chi2_weighted_sample_vs_eval, eval_mean,
};
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params, Stream};

fn furnace(model: ModelKind, mf: Microfacet, theta: f32, samples: u64) {
    // cui2023's own Algorithm 2 sampler: its default sampler is the random walk of
    // heitz2016, which that model's furnace covers.
    let options = Options { sampler: Some(Sampler::Paper), ..Options::default() }.for_model(model);
    let brdf = build(model, params(mf, Fresnel::One, 256), options).unwrap();
    let mut rng = stream(17, (theta * 10.0) as u64);
    let e = albedo(brdf.as_ref(), dir(theta, 15.0), samples, 0, &mut rng);
    assert_close(&format!("{model} furnace {mf:?} theta {theta}"), e.value, 1.0, e.stderr, 1e-3);
}

fn furnace_surfaces() -> Vec<Microfacet> {
    let mut v = Vec::new();
    for d in [Distribution::Ggx, Distribution::Beckmann] {
        for a in [0.1, 0.3, 0.6, 1.0, 1.5] {
            v.push(Microfacet::isotropic(d, a).unwrap());
        }
    }
    v.push(Microfacet::new(Distribution::Ggx, 0.2, 1.2).unwrap());
    v
}

const FURNACE_THETAS: [f32; 5] = [0.0, 30.0, 60.0, 80.0, 89.0];

#[test]
fn furnace_cui2023_is_one_for_all_alphas_and_angles() {
    for mf in furnace_surfaces() {
        for theta in FURNACE_THETAS {
            furnace(ModelKind::Cui2023, mf, theta, 40_000);
        }
    }
}

#[test]
fn furnace_heitz2016_is_one_for_all_alphas_and_angles() {
    for mf in furnace_surfaces() {
        for theta in FURNACE_THETAS {
            furnace(ModelKind::Heitz2016, mf, theta, 40_000);
        }
    }
}

#[test]
fn furnace_single_loses_energy_at_high_roughness() {
    let brdf = build(ModelKind::Single, params(ggx(1.0), Fresnel::One, 1), Options::default()).unwrap();
    let e = albedo(brdf.as_ref(), dir(0.0, 0.0), 100_000, 1, &mut stream(1, 0));
    assert!(e.value < 0.8, "single bounce albedo {}", e.value);
}

#[test]
fn one_bounce_part_of_cui2023_eval_equals_single_exactly() {
    let mut rng = stream(5, 0);
    for mf in [ggx(0.2), ggx(1.0), beckmann(0.5), Microfacet::new(Distribution::Ggx, 0.1, 0.9).unwrap()] {
        let fresnel = Fresnel::preset("Cu").unwrap();
        let cui = Cui2023::new(params(mf, fresnel, 10));
        let single = Single::new(mf, fresnel);
        for (ti, to, phi) in [(0.0, 30.0, 0.0), (45.0, 45.0, 180.0), (70.0, 20.0, 90.0), (85.0, 85.0, 160.0)] {
            let (wi, wo) = (dir(ti, 0.0), dir(to, phi));
            let mut orders = [multibounce::Rgb::ZERO; 10];
            cui.eval_orders(wi, wo, &mut rng, &mut orders);
            let s = single.eval(wi, wo, &mut rng);
            assert!((orders[0] - s).abs().max_element() <= 1e-6 * s.max_element(), "{orders:?} vs {s}");
        }
    }
}

#[test]
fn single_albedo_matches_published_values() {
    // MODEL.md section 7: GGX, F = 1.
    let mut rng = stream(0, 0);
    for (alpha, mu, expected) in [(1.0f32, 1.0f32, 0.306), (1.0, 0.5, 0.45), (0.5, 1.0, 0.688)] {
        let single = Single::new(ggx(alpha), Fresnel::One);
        let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
        let q = albedo_quadrature(&single, wi, 256, &mut rng).x as f64;
        assert!((q - expected).abs() < 0.005, "alpha {alpha} mu {mu}: {q} vs {expected}");
    }
}

#[test]
fn one_bounce_albedo_of_cui2023_matches_quadrature_of_single() {
    let mut rng = stream(6, 0);
    for (mf, theta) in [(ggx(0.3), 20.0), (ggx(1.0), 60.0), (beckmann(0.7), 45.0)] {
        let wi = dir(theta, 0.0);
        let fresnel = Fresnel::preset("Au").unwrap();
        let q = albedo_quadrature(&Single::new(mf, fresnel), wi, 256, &mut rng);
        let cui = Cui2023::new(params(mf, fresnel, 10));
        let e = albedo(&cui, wi, 200_000, 10, &mut rng);
        let q_mean = ((q.x + q.y + q.z) / 3.0) as f64;
        assert_close(&format!("order-1 albedo {mf:?}"), e.order_value[0], q_mean, e.order_stderr[0], 1e-3);
    }
}

/// cui2023 with the paper's Algorithm 2 sampler and released roulette.
fn cui_paper(p: multibounce::Params) -> Cui2023 {
    Cui2023 { sampler: Sampler::Paper, ..Cui2023::new(p) }
}

/// Configurations for the cross-checks: (surface, fresnel, theta_i).
fn cross_configs() -> Vec<(Microfacet, Fresnel, f32)> {
    vec![
        (ggx(0.5), Fresnel::One, 40.0),
        (ggx(1.0), Fresnel::preset("Au").unwrap(), 70.0),
        (Microfacet::new(Distribution::Ggx, 0.2, 0.9).unwrap(), Fresnel::One, 60.0),
        (beckmann(0.8), Fresnel::preset("Cu").unwrap(), 30.0),
    ]
}

#[test]
fn per_order_albedo_of_cui2023_agrees_with_heitz2016() {
    for (i, (mf, fresnel, theta)) in cross_configs().into_iter().enumerate() {
        let wi = dir(theta, 10.0);
        let p = params(mf, fresnel, 10);
        // Algorithm 2: the default sampler is heitz2016's own walk, nothing to compare.
        let a = albedo(&cui_paper(p), wi, 300_000, 5, &mut stream(7, i as u64));
        let b = albedo(&Heitz2016::new(p), wi, 300_000, 5, &mut stream(8, i as u64));
        for k in 0..5 {
            let sigma = a.order_stderr[k].hypot(b.order_stderr[k]);
            assert_close(&format!("albedo order {} {mf:?}", k + 1), a.order_value[k], b.order_value[k], sigma, 2e-4);
        }
    }
}

#[test]
fn per_order_eval_of_cui2023_agrees_with_heitz2016() {
    for (i, (mf, fresnel, theta)) in cross_configs().into_iter().enumerate() {
        let p = params(mf, fresnel, 10);
        for (j, (to, phi)) in [(20.0, 180.0), (60.0, 90.0), (75.0, 0.0)].into_iter().enumerate() {
            let (wi, wo) = (dir(theta, 0.0), dir(to, phi));
            let seq = (i * 10 + j) as u64;
            let b = eval_mean(&Heitz2016::new(p), wi, wo, 200_000, 5, &mut stream(10, seq));
            // Both roulettes: the exit roulette (default) and the released depth roulette.
            for (r, cui) in [Cui2023::new(p), cui_paper(p)].into_iter().enumerate() {
                let a = eval_mean(&cui, wi, wo, 200_000, 5, &mut stream(9 + 100 * r as u64, seq));
                for k in 0..5 {
                    let sigma = a.order_stderr[k].hypot(b.order_stderr[k]);
                    let what = format!("eval order {} {:?} {mf:?} wi {theta} wo {to},{phi}", k + 1, cui.sampler);
                    assert_close(&what, a.order_value[k], b.order_value[k], sigma, 1e-4 * (1.0 + b.order_value[0]));
                }
            }
        }
    }
}

#[test]
fn cui2023_eval_is_reciprocal() {
    let mut rng = stream(12, 0);
    for (mf, fresnel, _) in cross_configs() {
        let cui = Cui2023::new(params(mf, fresnel, 10));
        for (a, b) in [((30.0, 0.0), (70.0, 120.0)), ((80.0, 45.0), (10.0, 200.0)), ((60.0, 0.0), (60.0, 180.0))] {
            let (wi, wo) = (dir(a.0, a.1), dir(b.0, b.1));
            let x = eval_mean(&cui, wi, wo, 200_000, 0, &mut rng);
            let y = eval_mean(&cui, wo, wi, 200_000, 0, &mut rng);
            assert_close(&format!("reciprocity {mf:?} {a:?} {b:?}"), x.value, y.value, x.stderr.hypot(y.stderr), 1e-5);
        }
    }
}

#[test]
fn weighted_sample_histogram_matches_integrated_eval() {
    let grid = HemisphereGrid { n_cos: 8, n_phi: 16, below: false };
    for (i, (mf, fresnel, theta)) in cross_configs().into_iter().enumerate() {
        let p = params(mf, fresnel, 10);
        let wi = dir(theta, 0.0);
        // cui2023 samples by the random walk and evaluates position-free (two independent
        // computations); with Algorithm 2 both are position-free; heitz2016 both walks.
        let models: [Box<dyn Bsdf>; 3] =
            [Box::new(Cui2023::new(p)), Box::new(cui_paper(p)), Box::new(Heitz2016::new(p))];
        for m in &models {
            let c = chi2_weighted_sample_vs_eval(m.as_ref(), wi, grid, 400_000, 1024, &mut stream(13, i as u64));
            assert!(
                c.p_value > 1e-4,
                "{} {mf:?}: chi2 {} on {} cells, p = {}",
                m.name(),
                c.statistic,
                c.dof,
                c.p_value
            );
        }
    }
}

#[test]
fn single_sample_matches_its_pdf() {
    let grid = HemisphereGrid { n_cos: 16, n_phi: 32, below: false };
    for (i, mf) in [ggx(0.3), ggx(1.0), beckmann(0.5), Microfacet::new(Distribution::Ggx, 0.2, 0.7).unwrap()]
        .into_iter()
        .enumerate()
    {
        for theta in [10.0, 50.0, 80.0] {
            let s = Single::new(mf, Fresnel::One);
            let c = chi2_sample_vs_pdf(&s, dir(theta, 30.0), grid, 300_000, &mut stream(15, i as u64));
            assert!(c.p_value > 1e-4, "{mf:?} theta {theta}: chi2 {} dof {} p {}", c.statistic, c.dof, c.p_value);
        }
    }
}

#[test]
fn cui2023_sample_is_not_distributed_by_its_mis_pdf() {
    // By design (MODEL.md section 7): the MIS pdf is an approximation.
    let grid = HemisphereGrid { n_cos: 16, n_phi: 32, below: false };
    let cui = Cui2023::new(params(ggx(1.0), Fresnel::One, 10));
    let c = chi2_sample_vs_pdf(&cui, dir(60.0, 0.0), grid, 300_000, &mut stream(16, 0));
    assert!(c.p_value < 1e-6, "p = {}", c.p_value);
}

#[test]
fn pdfs_are_finite_and_non_negative_on_the_hemisphere() {
    let fresnel = Fresnel::preset("Ag").unwrap();
    for name in ModelKind::ALL {
        for mf in [ggx(1e-3), ggx(0.5), ggx(2.0), beckmann(1e-3), beckmann(2.0)] {
            let brdf = build(name, params(mf, fresnel, 10), Options::default()).unwrap();
            for ti in [0.0f32, 10.0, 45.0, 80.0, 89.9] {
                for to in [0.0f32, 1.0, 30.0, 60.0, 89.0, 89.9] {
                    for phi in [0.0f32, 90.0, 180.0] {
                        let p = brdf.pdf(dir(ti, 0.0), dir(to, phi));
                        assert!(p.is_finite() && p >= 0.0, "{name} {mf:?} {ti} {to} {phi}: {p}");
                    }
                }
            }
        }
    }
}

/// The pdf a sample carries is the one `pdf(wi, wo)` gives for its direction (the MIS
/// weights of a renderer mix the two), for every model on GGX and Beckmann, smooth to
/// rough, near-normal to grazing `wi`. Where the sample's pdf is computed from the sampled
/// normal rather than the half vector the two differ by rounding only (1e-4 relative).
#[test]
fn the_sample_pdf_is_the_pdf_of_its_direction() {
    let mut rng = stream(29, 0);
    for model in ModelKind::ALL {
        for (d, alpha) in [(Distribution::Ggx, 0.3), (Distribution::Ggx, 1.0), (Distribution::Beckmann, 0.6)] {
            let mf = Microfacet::isotropic(d, alpha).unwrap();
            let m = build(model, Params::new(mf, Fresnel::preset("Au").unwrap()), Options::default()).unwrap();
            let mut checked = 0;
            for ti in [5.0f32, 45.0, 75.0] {
                let wi = dir(ti, 30.0);
                for _ in 0..200 {
                    if let Some(s) = m.sample_stream(wi, &mut rng) {
                        let p = m.pdf(wi, s.wo);
                        assert!(
                            (s.pdf - p).abs() <= 1e-4 * p.max(s.pdf) + 1e-7,
                            "{} {d:?} {alpha} theta {ti}: sample pdf {} against pdf {p}",
                            model.name(),
                            s.pdf
                        );
                        checked += 1;
                    }
                }
            }
            assert!(checked > 300, "{}: {checked} samples", model.name());
        }
    }
}

/// `eval_pdf` (what next-event estimation calls; `single` fuses the two) gives exactly
/// what `eval` and `pdf` give alone, for every model, from the same stream.
#[test]
fn eval_pdf_is_eval_and_pdf() {
    let mut rng = stream(31, 0);
    for model in ModelKind::ALL {
        for (d, alpha) in [(Distribution::Ggx, 0.4), (Distribution::Beckmann, 0.8)] {
            let mf = Microfacet::isotropic(d, alpha).unwrap();
            let m = build(model, Params::new(mf, Fresnel::preset("Cu").unwrap()), Options::default()).unwrap();
            for k in 0..64u64 {
                let u = |rng: &mut Stream| multibounce::sampling::uniform(rng);
                let (wi, wo) =
                    (dir(88.0 * u(&mut rng), 360.0 * u(&mut rng)), dir(88.0 * u(&mut rng), 360.0 * u(&mut rng)));
                let (f, p) = m.eval_pdf(wi, wo, &mut stream(k, 1));
                let f_alone = m.eval(wi, wo, &mut stream(k, 1));
                assert_eq!((f, p), (f_alone, m.pdf(wi, wo)), "{} {d:?} {wi} {wo}", model.name());
            }
        }
    }
}

/// Mean and standard error of `n` draws of `x()`.
fn mean_se(n: u64, mut x: impl FnMut() -> f64) -> (f64, f64) {
    let (mut s, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        let v = x();
        s += v;
        s2 += v * v;
    }
    let m = s / n as f64;
    (m, ((s2 / n as f64 - m * m).max(0.0) / (n - 1) as f64).sqrt())
}

/// The largest of `|a - b| / (5 sigma + floor)` over what `eval_pdf_sample` and the two
/// separate calls estimate of one vertex: `f(wi, wl)`, and of the sample its mean weight
/// and its mean `weight * wo.z` (a moment of the sampled distribution); the separate
/// calls on `reference`. 1 or less: they agree.
fn fused_against_separate(fused: &dyn Bsdf, reference: &dyn Bsdf, wi: Vec3, wl: Vec3, seed: u64) -> f64 {
    const N: u64 = 200_000;
    let u = |rng: &mut Stream| multibounce::SampleValues::draw(rng);
    let (mut a, mut b) = (stream(seed, 0), stream(seed, 1));
    let luminance = |c: multibounce::Rgb| f64::from(c.as_vec3().element_sum()) / 3.0;
    let mut samples = Vec::with_capacity(N as usize);
    let f_fused = mean_se(N, || {
        let v = u(&mut a);
        let ((f, p), s) = fused.eval_pdf_sample_with(wi, wl, v, multibounce::TransportMode::Radiance, &mut a);
        assert_eq!(p, fused.pdf(wi, wl), "the fused pdf is the pdf");
        if let Some(s) = s {
            assert!((s.pdf - fused.pdf(wi, s.wo)).abs() <= 1e-6 * s.pdf, "the sample's pdf is the pdf");
        }
        samples.push(s.map_or((0.0, 0.0), |s| (luminance(s.weight), luminance(s.weight) * f64::from(s.wo.z))));
        luminance(f)
    });
    let f_separate = mean_se(N, || luminance(reference.eval(wi, wl, &mut b)));
    let separate: Vec<(f64, f64)> = (0..N)
        .map(|_| {
            let v = u(&mut b);
            reference
                .sample(wi, v, &mut b)
                .map_or((0.0, 0.0), |s| (luminance(s.weight), luminance(s.weight) * f64::from(s.wo.z)))
        })
        .collect();
    let moment = |v: &[(f64, f64)], k: usize| {
        let mut it = v.iter().map(|p| if k == 0 { p.0 } else { p.1 });
        mean_se(v.len() as u64, || it.next().unwrap_or(0.0))
    };
    let z = |x: (f64, f64), y: (f64, f64)| (x.0 - y.0).abs() / (5.0 * x.1.hypot(y.1) + 1e-4 * y.0.abs());
    z(f_fused, f_separate)
        .max(z(moment(&samples, 0), moment(&separate, 0)))
        .max(z(moment(&samples, 1), moment(&separate, 1)))
}

/// `eval_pdf_sample` (the renderer's one call per vertex, where cui2023 shares the first
/// reflection between next-event estimation and the sample) estimates what `eval_pdf`
/// and `sample` estimate apart: the value, the pdf, and the sample's weight and a moment
/// of its directions, within 5 sigma, for gold and white, GGX and Beckmann, near-normal
/// and grazing. The same comparison against a model one roughness step away fails (the
/// check can tell).
#[test]
fn eval_pdf_sample_agrees_with_eval_pdf_and_sample() {
    let cases = [
        (ggx(0.3), Fresnel::preset("Au").unwrap(), 20.0, (40.0, 170.0)),
        (ggx(1.0), Fresnel::One, 70.0, (60.0, 60.0)),
        (beckmann(0.6), Fresnel::preset("Cu").unwrap(), 45.0, (10.0, 0.0)),
    ];
    for (i, (mf, fresnel, ti, (to, phi))) in cases.into_iter().enumerate() {
        let (wi, wl) = (dir(ti, 0.0), dir(to, phi));
        let cui = Cui2023::new(params(mf, fresnel, 10));
        let z = fused_against_separate(&cui, &cui, wi, wl, 40 + i as u64);
        assert!(z <= 1.0, "{mf:?}: fused and separate calls differ ({z} of the tolerance)");
    }
    // Control: alpha 1.0 against alpha 0.8 (values 7 % apart here) must not pass.
    let (wi, wl) = (dir(70.0, 0.0), dir(60.0, 60.0));
    let a = Cui2023::new(params(ggx(1.0), Fresnel::One, 10));
    let b = Cui2023::new(params(ggx(0.8), Fresnel::One, 10));
    let z = fused_against_separate(&a, &b, wi, wl, 50);
    assert!(z > 1.0, "the check cannot tell alpha 1.0 from 0.8 ({z})");
}
