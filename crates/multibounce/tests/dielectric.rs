//! Rough dielectrics: the walk conserves energy, its first order is Walter's model, each
//! sampler follows its density (reflection and transmission hemispheres), the weighted
//! samples agree with eval, the radiance BSDF obeys the generalized reciprocity with its
//! eta^2 factor, importance is its adjoint, and nothing breaks at eta -> 1 or under total
//! internal reflection. Every tolerance is 5 standard errors (plus a small floor).

mod common;

use common::{dir, ggx};
use glam::Vec3;
use multibounce::bsdf::TransportMode;
use multibounce::models::{ModelKind, Options, build};
use multibounce::sampling::{stream, uniform};
use multibounce::testing::chi_square::{HemisphereGrid, chi2_sample_vs_pdf, chi2_weighted_sample_vs_eval};
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params, SampleValues};

fn model(kind: ModelKind, mf: Microfacet, eta: f32, max_bounces: u32) -> Box<dyn Bsdf> {
    let params = Params::new(mf, Fresnel::dielectric(eta).unwrap()).with_max_bounces(max_bounces).unwrap();
    build(kind, params, Options::default()).unwrap()
}

/// A uniform direction on the sphere.
fn sphere(u1: f32, u2: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// `int f(wi, wo) |wo.z| dwo` over the sphere by uniform sampling of `wo` with eval, in
/// importance transport: the albedo, reflection and transmission together. Returns
/// (reflection, transmission, standard error of their sum).
fn albedo_by_eval(m: &dyn Bsdf, wi: Vec3, n: u32, seed: u64) -> (f64, f64, f64) {
    let mut rng = stream(seed, 1);
    let (mut r, mut t, mut s2) = (0.0f64, 0.0f64, 0.0f64);
    let p = 1.0 / (4.0 * std::f64::consts::PI);
    for _ in 0..n {
        let wo = sphere(uniform(&mut rng), uniform(&mut rng));
        let f = m.eval_with(wi, wo, TransportMode::Importance, &mut rng, &mut []);
        let v = f64::from(f.x) * f64::from(wo.z.abs()) / p;
        if (wo.z > 0.0) == (wi.z > 0.0) {
            r += v
        } else {
            t += v
        }
        s2 += v * v;
    }
    let nf = f64::from(n);
    let mean = (r + t) / nf;
    (r / nf, t / nf, ((s2 / nf - mean * mean) / nf).sqrt())
}

const CONFIGS: [(f32, f32, f32); 8] = [
    (0.3, 0.0, 1.5),
    (0.3, 60.0, 1.5),
    (1.0, 0.0, 1.5),
    (1.0, 80.0, 1.5),
    (0.3, 30.0, 1.0 / 1.5),
    (1.0, 60.0, 1.0 / 1.5),
    (0.6, 45.0, 2.4),
    (0.6, 70.0, 1.33),
];

/// White furnace: with nothing absorbed, the walk's reflection plus transmission is 1
/// (by eval over the sphere, and every sample's importance weight is 1); `single` loses a
/// measured share, and its samples agree with its eval in total.
#[test]
fn the_walk_conserves_energy_and_single_loses_some() {
    for (k, (alpha, theta, eta)) in CONFIGS.into_iter().enumerate() {
        let wi = dir(theta, 20.0);
        let walk = model(ModelKind::Heitz2016, ggx(alpha), eta, 256);
        let (r, t, se) = albedo_by_eval(walk.as_ref(), wi, 200_000, k as u64);
        assert!(
            (r + t - 1.0).abs() < 5.0 * se + 2e-3,
            "walk alpha {alpha} theta {theta} eta {eta}: R {r} + T {t} (se {se})"
        );
        // The position-free estimator too (order 1 exact, later orders on its grid).
        let pf = model(ModelKind::Cui2023, ggx(alpha), eta, 256);
        let (r, t, se) = albedo_by_eval(pf.as_ref(), wi, 100_000, 50 + k as u64);
        assert!(
            (r + t - 1.0).abs() < 5.0 * se + 2e-3,
            "position-free alpha {alpha} theta {theta} eta {eta}: R {r} + T {t} (se {se})"
        );
        let mut rng = stream(k as u64, 2);
        let mut lost = 0;
        for _ in 0..20_000 {
            // Radiance weights: 1 for a reflection, (eta_wi / eta_wo)^2 for a refraction
            // (wi is outside, index 1; inside is eta); importance weights are always 1.
            let u = SampleValues::draw(&mut rng);
            let mut copy = rng.clone();
            match walk.sample(wi, u, &mut rng) {
                Some(s) => {
                    let expect = if s.wo.z > 0.0 { 1.0 } else { 1.0 / (eta * eta) };
                    assert!(
                        (s.weight.x - expect).abs() < 1e-6 * expect,
                        "radiance weight {} against {expect}",
                        s.weight.x
                    );
                    let i = walk.sample_with(wi, u, TransportMode::Importance, &mut copy).unwrap();
                    assert_eq!((i.wo, i.weight.x), (s.wo, 1.0), "importance: the same walk with weight 1");
                }
                None => lost += 1,
            }
        }
        assert!(lost < 20, "{lost} of 20000 walks found no exit");
        let single = model(ModelKind::Single, ggx(alpha), eta, 1);
        let (r1, t1, se1) = albedo_by_eval(single.as_ref(), wi, 200_000, 100 + k as u64);
        // Its sample weights (importance) estimate the same albedo.
        let mut rng = stream(k as u64, 3);
        let (mut sum, mut sum2, n) = (0.0f64, 0.0f64, 100_000);
        for _ in 0..n {
            if let Some(s) = single.sample_with(wi, SampleValues::draw(&mut rng), TransportMode::Importance, &mut rng) {
                let w = f64::from(s.weight.x);
                sum += w;
                sum2 += w * w;
            }
        }
        let mean = sum / f64::from(n);
        let se2 = ((sum2 / f64::from(n) - mean * mean) / f64::from(n)).sqrt();
        // Rough or grazing: single scattering loses a visible share (at alpha 0.3 and
        // normal incidence it is under 0.1 %); it never gains.
        if alpha >= 0.6 || theta >= 60.0 {
            assert!(mean < 1.0 - 5.0 * se2 - 1e-3, "single should lose energy: {mean} +- {se2}");
        }
        assert!(mean < 1.0 + 5.0 * se2, "single gains energy: {mean}");
        let tol = 5.0 * (se1 * se1 + se2 * se2).sqrt() + 1e-3;
        assert!((mean - (r1 + t1)).abs() < tol, "single alpha {alpha} theta {theta}: sample {mean} eval {}", r1 + t1);
    }
}

/// The walk's first order equals `single` (Walter et al. with the height-correlated
/// masking its model implies), in reflection and in transmission, from either side.
#[test]
fn the_walks_first_order_is_single_scattering() {
    for (alpha, eta) in [(0.3f32, 1.5f32), (1.0, 1.5), (0.6, 1.0 / 1.5)] {
        // Reflection outside, refraction in, refraction out, each bent the way Snell's law
        // bends it (towards the normal entering the denser side, away leaving it).
        let pairs = if eta > 1.0 {
            [(dir(30.0, 0.0), dir(50.0, 160.0)), (dir(60.0, 0.0), -dir(20.0, 10.0)), (-dir(20.0, 0.0), dir(40.0, 0.0))]
        } else {
            [(dir(30.0, 0.0), dir(50.0, 160.0)), (dir(20.0, 0.0), -dir(35.0, 0.0)), (-dir(40.0, 0.0), dir(20.0, 0.0))]
        };
        let walk = model(ModelKind::Heitz2016, ggx(alpha), eta, 64);
        let single = model(ModelKind::Single, ggx(alpha), eta, 1);
        for (k, (wi, wo)) in pairs.iter().enumerate() {
            let exact = f64::from(single.eval_with(*wi, *wo, TransportMode::Radiance, &mut stream(0, 0), &mut []).x);
            let mut rng = stream(k as u64, 7);
            let (mut s, mut s2, n) = (0.0f64, 0.0f64, 200_000);
            let mut orders = [multibounce::Rgb::ZERO; 2];
            for _ in 0..n {
                orders = [multibounce::Rgb::ZERO; 2];
                let _ = walk.eval_with(*wi, *wo, TransportMode::Radiance, &mut rng, &mut orders);
                let v = f64::from(orders[0].x);
                s += v;
                s2 += v * v;
            }
            let _ = orders;
            let mean = s / f64::from(n);
            let se = ((s2 / f64::from(n) - mean * mean) / f64::from(n)).sqrt();
            assert!(exact > 0.0, "alpha {alpha} eta {eta} pair {k}: single is zero");
            assert!(
                (mean - exact).abs() < 5.0 * se + 1e-4 * exact,
                "alpha {alpha} eta {eta} pair {k}: walk order 1 {mean} +- {se}, single {exact}"
            );
        }
    }
}

/// `single` samples exactly its pdf, on both hemispheres (chi-square, p > 1e-4), and its
/// weighted samples agree with its eval cell by cell.
#[test]
fn single_samples_its_pdf_and_agrees_with_eval_on_both_sides() {
    for (alpha, theta, eta) in [(0.3f32, 40.0f32, 1.5f32), (0.8, 70.0, 1.5), (0.5, 20.0, 1.0 / 1.5)] {
        let wi = dir(theta, 0.0);
        let single = model(ModelKind::Single, ggx(alpha), eta, 1);
        for below in [false, true] {
            let grid = HemisphereGrid { n_cos: 12, n_phi: 24, below };
            let mut rng = stream(5, u64::from(below));
            let c = chi2_sample_vs_pdf(single.as_ref(), wi, grid, 400_000, &mut rng);
            assert!(c.p_value > 1e-4, "single pdf alpha {alpha} theta {theta} eta {eta} below {below}: {c:?}");
            let c = chi2_weighted_sample_vs_eval(single.as_ref(), wi, grid, 200_000, 16, &mut rng);
            assert!(
                c.p_value > 1e-4,
                "single sample vs eval alpha {alpha} theta {theta} eta {eta} below {below}: {c:?}"
            );
        }
    }
}

/// The walk's samples against its eval, per bounce order, side and azimuth sixth: the
/// share of walks leaving there (importance weights are 1) against the integral of
/// eval's per-order split over those directions (cosine-weighted directions per side).
/// The walk's eval is heavy-tailed near grazing refraction, so cells are coarse.
#[test]
fn the_walks_samples_agree_with_its_eval_per_order_side_and_azimuth() {
    for (alpha, theta, eta) in [(0.8f32, 70.0f32, 1.0 / 1.5), (0.5, 30.0, 1.5), (1.0, 0.0, 1.33)] {
        let wi = dir(theta, 0.0);
        let walk = model(ModelKind::Heitz2016, ggx(alpha), eta, 8);
        let bin = |w: Vec3, k: usize| -> usize {
            let phi = w.y.atan2(w.x).rem_euclid(std::f32::consts::TAU);
            let b = ((phi / std::f32::consts::TAU * 6.0) as usize).min(5);
            (usize::from(w.z < 0.0) * 4 + k.min(3)) * 6 + b
        };
        let n = 1_000_000u32;
        let mut rng = stream(11, 1);
        let mut count = vec![0.0f64; 48];
        for _ in 0..n {
            if let Some(s) = walk.sample_with(wi, SampleValues::draw(&mut rng), TransportMode::Importance, &mut rng) {
                count[bin(s.wo, s.bounces as usize - 1)] += 1.0;
            }
        }
        let (mut sum, mut sq) = (vec![0.0f64; 48], vec![0.0f64; 48]);
        for _ in 0..n {
            let below = uniform(&mut rng) < 0.5;
            let (u1, u2) = (uniform(&mut rng), uniform(&mut rng));
            let (r, phi) = (u1.sqrt(), std::f32::consts::TAU * u2);
            let z = (1.0 - u1).max(0.0).sqrt();
            let wo = Vec3::new(r * phi.cos(), r * phi.sin(), if below { -z } else { z });
            let pdf = 0.5 * f64::from(z) / std::f64::consts::PI;
            let mut orders = [multibounce::Rgb::ZERO; 8];
            let _ = walk.eval_with(wi, wo, TransportMode::Importance, &mut rng, &mut orders);
            for (k, o) in orders.iter().enumerate() {
                let v = f64::from(o.x) * f64::from(z) / pdf;
                sum[bin(wo, k)] += v;
                sq[bin(wo, k)] += v * v;
            }
        }
        // Cells of orders >= 4 pool several orders on the sample side only: compare 1..3.
        let nf = f64::from(n);
        for cell in (0..48).filter(|c| (c / 6) % 4 < 3) {
            let p = count[cell] / nf;
            let se_s = (p * (1.0 - p) / nf).sqrt();
            let m = sum[cell] / nf;
            let se_e = ((sq[cell] / nf - m * m).max(0.0) / nf).sqrt();
            let tol = 5.0 * (se_s * se_s + se_e * se_e).sqrt() + 2e-4;
            assert!(
                (p - m).abs() < tol,
                "alpha {alpha} theta {theta} eta {eta} cell {cell}: sample {p} eval {m} (tol {tol})"
            );
        }
    }
}

/// Radiance: `f(wi, wo) / eta_wi^2 = f(wo, wi) / eta_wo^2` (Veach), exactly for `single`
/// and in the mean for the walk; importance is the adjoint: `f_imp(wi, wo) = f_rad(wo, wi)`.
#[test]
fn radiance_obeys_generalized_reciprocity_and_importance_is_its_adjoint() {
    let eta = 1.5f32;
    let (wi, wo) = (dir(35.0, 0.0), -dir(25.0, 30.0)); // outside (index 1), inside (1.5)
    let single = model(ModelKind::Single, ggx(0.5), eta, 1);
    let f = |m: &dyn Bsdf, a: Vec3, b: Vec3, mode| f64::from(m.eval_with(a, b, mode, &mut stream(0, 0), &mut []).x);
    let (ab, ba) =
        (f(single.as_ref(), wi, wo, TransportMode::Radiance), f(single.as_ref(), wo, wi, TransportMode::Radiance));
    assert!(ab > 0.0);
    let e2 = f64::from(eta * eta);
    assert!((ab / 1.0 - ba / e2).abs() < 1e-5 * ab, "f(wi,wo) {ab}, f(wo,wi) {ba}");
    let imp = f(single.as_ref(), wi, wo, TransportMode::Importance);
    assert!((imp - ba).abs() < 1e-5 * imp, "importance {imp} against radiance adjoint {ba}");
    let walk = model(ModelKind::Heitz2016, ggx(0.5), eta, 64);
    let mean = |a: Vec3, b: Vec3, seed: u64| {
        let mut rng = stream(seed, 9);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let v = f64::from(walk.eval_with(a, b, TransportMode::Radiance, &mut rng, &mut []).x);
            s += v;
            s2 += v * v;
        }
        let m = s / f64::from(n);
        (m, ((s2 / f64::from(n) - m * m) / f64::from(n)).sqrt())
    };
    let ((m1, s1), (m2, s2)) = (mean(wi, wo, 1), mean(wo, wi, 2));
    let (l, r, se) = (m1, m2 / e2, (s1 * s1 + (s2 / e2).powi(2)).sqrt());
    assert!((l - r).abs() < 5.0 * se, "walk: f(wi,wo) {l} against f(wo,wi)/eta^2 {r} (se {se})");
}

/// Finite, non-negative values and valid samples on a grid of directions on both sides,
/// for eta near 1 and for total internal reflection (inside, grazing), GGX and Beckmann.
#[test]
fn nothing_breaks_near_eta_one_or_under_total_internal_reflection() {
    for distribution in [Distribution::Ggx, Distribution::Beckmann] {
        for eta in [1.0002f32, 1.0 / 1.0002, 1.5, 1.0 / 1.5, 4.0, 0.25] {
            for alpha in [0.01f32, 0.3, 1.5] {
                let mf = Microfacet::isotropic(distribution, alpha).unwrap();
                for kind in [ModelKind::Single, ModelKind::Heitz2016, ModelKind::Cui2023] {
                    let m = model(kind, mf, eta, 32);
                    let mut rng = stream(3, 3);
                    for i in 0..40 {
                        let wi = sphere((i as f32 + 0.5) / 40.0, 0.37 * i as f32);
                        for j in 0..10 {
                            let wo = sphere((j as f32 + 0.5) / 10.0, 0.61 * j as f32);
                            let f = m.eval(wi, wo, &mut rng);
                            assert!(
                                f.is_finite() && f.min_element() >= 0.0,
                                "{} eta {eta} alpha {alpha}: f {f}",
                                m.name()
                            );
                            let p = m.pdf(wi, wo);
                            assert!(p.is_finite() && p >= 0.0);
                        }
                        if let Some(s) = m.sample(wi, SampleValues::draw(&mut rng), &mut rng) {
                            assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0 && s.wo.is_finite());
                            assert!((s.wo.length() - 1.0).abs() < 1e-3);
                        }
                    }
                }
            }
        }
    }
}

/// A dielectric Fresnel is refused by the conductor-only models, with a message naming
/// the models that take it; a bad index is refused.
#[test]
fn dielectric_fresnel_is_for_single_heitz2016_cui2023_and_tabulated() {
    let params = Params::new(ggx(0.5), Fresnel::dielectric(1.5).unwrap());
    let e = build(ModelKind::Bitterli2022, params, Options::default()).err().unwrap().to_string();
    assert!(e.contains("cui2023, heitz2016, single and tabulated"), "{e}");
    assert!(build(ModelKind::Cui2023, params, Options::default()).is_ok());
    assert!(Fresnel::dielectric(1.0).is_err() && Fresnel::dielectric(f32::NAN).is_err());
    assert_eq!("dielectric:1.5".parse::<Fresnel>().unwrap(), Fresnel::Dielectric { eta: 1.5 });
}

/// One collision of the depth Monte Carlo below: the new travel direction in the frame of
/// the side it continues on, and whether it crossed. The frame of a side is the world's
/// point-reflected on the lower side, so that "up" is always away into that side's medium.
fn depth_mc_scatter(mf: &Microfacet, d: Vec3, e: f32, u: [f32; 3]) -> Option<(Vec3, bool)> {
    let i = -d;
    let m = mf.sample_visible(i, u[0], u[1]);
    let c = i.dot(m);
    if !(c > 0.0) {
        return None;
    }
    let (r, cos_t) = multibounce::materials::dielectric_fresnel(c.min(1.0), 1.0 / e);
    if u[2] < r {
        return Some(((d + 2.0 * c * m).normalize(), false));
    }
    // Snell: the transmitted direction, then the other side's frame (point reflection).
    let n = 1.0 / e;
    let t = (-n * i + (n * c - cos_t) * m).normalize();
    Some((-t, true))
}

/// The first two orders of the dielectric walk by an independent estimator: heights drawn
/// uniformly in `u = C1(h)` (and `1 - u` on the lower side) and weighted by the flight
/// densities written out in those variables (`|L| (w'/w)^|L| / w'` downwards, `L (w/w')^L
/// / w'` upwards, escape `w^L`), instead of the walk's exponential flights in optical
/// depth and its depth map between the sides. Returns (R1, T1, R2, T2) and their standard
/// errors.
fn depth_mc_orders(mf: &Microfacet, eta: f32, wi: Vec3, n: u64, seed: u64) -> ([f64; 4], [f64; 4]) {
    let mut rng = stream(seed, 0);
    let (mut s, mut s2) = ([0.0f64; 4], [0.0f64; 4]);
    let below0 = wi.z < 0.0;
    for _ in 0..n {
        let mut u = || uniform(&mut rng);
        let mut x = [0.0f64; 4];
        // The first collision below the top of the side the light comes from.
        let (flip0, e0) = if below0 { (-1.0, 1.0 / eta) } else { (1.0, eta) };
        let d0 = -(flip0 * wi);
        let l0 = mf.lambda(d0).abs();
        let w1 = u().max(1e-12);
        let weight1 = f64::from(l0 * w1.powf(l0 - 1.0));
        if let Some((d1, crossed1)) = depth_mc_scatter(mf, d0, e0, [u(), u(), u()]) {
            let e1 = if crossed1 { 1.0 / e0 } else { e0 };
            // w on the side the walk is on: u above, 1 - u below (the same height).
            let w1s = if crossed1 { 1.0 - w1 } else { w1 };
            let lambda1 = mf.lambda(d1);
            let side1 = usize::from(crossed1) * 2; // 0: reflection so far, 2: transmission
            if d1.z > 0.0 {
                // Order 1 leaves now with probability w^L.
                x[side1 / 2] += weight1 * f64::from(w1s.max(0.0).powf(lambda1));
            }
            // The second collision: upwards in (w, 1), drawn with density 1 / (w' ln(1/w));
            // downwards in (0, w), drawn uniformly.
            let (w2, weight2) = if d1.z > 0.0 {
                let w = w1s.max(1e-12);
                let w2 = w.powf(1.0 - u());
                (w2, f64::from(lambda1 * (w / w2).powf(lambda1) * (-w.ln())))
            } else {
                let w2 = (u() * w1s).max(1e-12);
                let l = lambda1.abs();
                (w2, f64::from(w1s * l * (w2 / w1s).powf(l) / w2))
            };
            if let Some((d2, crossed2)) = depth_mc_scatter(mf, d1, e1, [u(), u(), u()])
                && d2.z > 0.0
            {
                let w2s = if crossed2 { 1.0 - w2 } else { w2 };
                let transmitted = crossed1 != crossed2;
                let escape = f64::from(w2s.max(0.0).powf(mf.lambda(d2)));
                x[2 + usize::from(transmitted)] += weight1 * weight2 * escape;
            }
        }
        for k in 0..4 {
            s[k] += x[k];
            s2[k] += x[k] * x[k];
        }
    }
    let mean = s.map(|v| v / n as f64);
    let se = std::array::from_fn(|k| ((s2[k] / n as f64 - mean[k] * mean[k]).max(0.0) / n as f64).sqrt());
    (mean, se)
}

/// The walk's first two orders of reflection and transmission equal the depth Monte
/// Carlo's (independent flights and depth maps), from outside and from inside (total
/// internal reflection), for GGX and Beckmann.
#[test]
fn the_walks_first_two_orders_match_an_independent_depth_monte_carlo() {
    for (d, alpha, eta, wi) in [
        (Distribution::Ggx, 0.5f32, 1.5f32, dir(40.0, 0.0)),
        (Distribution::Ggx, 1.0, 1.5, dir(70.0, 0.0)),
        (Distribution::Beckmann, 0.6, 1.33, dir(20.0, 0.0)),
        (Distribution::Ggx, 0.5, 1.5, -dir(50.0, 0.0)),
    ] {
        let mf = Microfacet::isotropic(d, alpha).unwrap();
        let (reference, se_ref) = depth_mc_orders(&mf, eta, wi, 2_000_000, 3);
        let walk = build(
            ModelKind::Heitz2016,
            Params::new(mf, Fresnel::Dielectric { eta }).with_max_bounces(64).unwrap(),
            Options::default(),
        )
        .unwrap();
        let mut rng = stream(4, 0);
        let n = 1_000_000u64;
        let mut counts = [0u64; 4];
        for _ in 0..n {
            let u = SampleValues { uc: uniform(&mut rng), u: [uniform(&mut rng), uniform(&mut rng)] };
            if let Some(s) = walk.sample_with(wi, u, TransportMode::Importance, &mut rng) {
                let transmitted = (s.wo.z > 0.0) != (wi.z > 0.0);
                if s.bounces <= 2 {
                    counts[2 * (s.bounces as usize - 1) + usize::from(transmitted)] += 1;
                }
            }
        }
        for k in 0..4 {
            let p = counts[k] as f64 / n as f64;
            let se = (p * (1.0 - p) / n as f64).sqrt();
            let tol = 5.0 * se.hypot(se_ref[k]) + 1e-4;
            assert!(
                (p - reference[k]).abs() <= tol,
                "{d:?} alpha {alpha} eta {eta} wi {wi}: {} walk {p:.5} +- {se:.1e}, depth MC {:.5} +- {:.1e}",
                ["R1", "T1", "R2", "T2"][k],
                reference[k],
                se_ref[k]
            );
        }
    }
}

/// The position-free estimator (`cui2023` with a dielectric Fresnel: order 1 in closed
/// form, the heights of later collisions integrated on a grid) agrees with the walk per
/// order over a grid of indices, roughnesses and direction pairs that includes grazing
/// ones (89 and 89.5 degrees, on both sides, reflection and transmission), within 5 sigma
/// plus a floor of 1e-2 of the walk's value of that order (the grid's quadrature error,
/// measured against 1024 cells along the same directions: at most 1.4 % of the multiple
/// scattering with 64 cells) and 1e-4 of the case's total, at least 1e-4 absolute (the
/// walk's high orders and dim lobes at grazing angles are rare-event dominated: at 40 000
/// samples their standard errors miss the rare paths, e.g. leaving to 89.5 degrees,
/// Beckmann alpha 1, eta 1/2.4: order 2 is 7.7e-5 +- 0.2e-5 by the grid and
/// 9.3e-5 +- 3.2e-5 by the walk at a million samples, 0.4e-5 in the walk's first 40 000). With the previous 32-cell
/// grid and no closed-form order 1, order 1 alone missed by 2-47 % at these points.
#[test]
fn position_free_dielectric_agrees_with_the_walk_per_order() {
    let surfaces = [ggx(0.1), ggx(1.0), ggx(2.0), Microfacet::isotropic(Distribution::Beckmann, 1.0).unwrap()];
    let pairs = [
        (dir(89.5, 0.0), dir(89.5, 180.0)),  // reflection outside, both grazing
        (dir(89.0, 0.0), dir(100.0, 180.0)), // entering, grazing
        (dir(170.0, 0.0), dir(89.5, 0.0)),   // leaving to grazing
        (dir(100.0, 0.0), dir(95.0, 180.0)), // reflection inside, grazing
        (dir(60.0, 0.0), dir(89.0, 90.0)),
        (dir(40.0, 0.0), dir(150.0, 180.0)),
    ];
    let mut case = 0u64;
    for mf in surfaces {
        for eta in GRID_ETAS {
            for (wi, wo) in pairs {
                case += 1;
                let pf = model(ModelKind::Cui2023, mf, eta, 10);
                let walk = model(ModelKind::Heitz2016, mf, eta, 10);
                let n = 40_000;
                let x = multibounce::testing::eval_mean(pf.as_ref(), wi, wo, n, 5, &mut stream(900 + case, 0));
                let y = multibounce::testing::eval_mean(walk.as_ref(), wi, wo, n, 5, &mut stream(5000 + case, 0));
                for k in 0..5 {
                    let sigma = x.order_stderr[k].hypot(y.order_stderr[k]);
                    let floor = 1e-2 * y.order_value[k].abs() + 1e-4 * y.value.abs().max(1.0);
                    common::assert_close(
                        &format!("{mf:?} eta {eta} {wi} to {wo}: order {}", k + 1),
                        x.order_value[k],
                        y.order_value[k],
                        sigma,
                        floor,
                    );
                }
            }
        }
    }
}

/// Every sample carries the relative index across it (pbrt-v4's `BSDFSample::eta`): 1 for
/// a reflection, the index of `wo`'s side over `wi`'s for a transmission, and that is the
/// factor radiance transport divides the weight by (`eta^2`; the renderer's roulette
/// multiplies it back). The two transport modes draw the same path from the same stream,
/// so their weights differ by exactly that factor (but for `tabulated`, whose lobe scale
/// also depends on which side the light is on: its eta alone is checked).
#[test]
fn samples_carry_the_relative_index_the_radiance_weight_is_scaled_by() {
    let mf = ggx(0.4);
    for kind in [ModelKind::Single, ModelKind::Heitz2016, ModelKind::Cui2023, ModelKind::Tabulated] {
        for eta in [1.5f32, 1.0 / 1.33] {
            let m = model(kind, mf, eta, 16);
            let (mut reflected, mut transmitted) = (0, 0);
            for (k, theta) in [20.0f32, 60.0, 160.0, 120.0].into_iter().enumerate() {
                let wi = dir(theta, 30.0);
                let (mut a, mut b) = (stream(17, k as u64), stream(17, k as u64));
                for _ in 0..400 {
                    let u = SampleValues::draw(&mut a);
                    let _ = SampleValues::draw(&mut b);
                    let r = m.sample_with(wi, u, TransportMode::Radiance, &mut a);
                    let i = m.sample_with(wi, u, TransportMode::Importance, &mut b);
                    let (Some(r), Some(i)) = (r, i) else {
                        assert!(r.is_none() && i.is_none(), "{kind} {eta}: the modes drew different paths");
                        continue;
                    };
                    assert_eq!(r.wo, i.wo, "{kind} {eta}: the modes drew different paths");
                    assert_eq!(r.eta, i.eta);
                    let inside = |w: Vec3| if w.z > 0.0 { 1.0 } else { eta };
                    if (r.wo.z > 0.0) == (wi.z > 0.0) {
                        reflected += 1;
                        assert_eq!(r.eta, 1.0, "{kind} {eta}: a reflection's eta");
                    } else {
                        transmitted += 1;
                        let expected = inside(r.wo) / inside(wi);
                        assert!(
                            (r.eta - expected).abs() < 1e-6 * expected,
                            "{kind} {eta}: eta {} for {expected}",
                            r.eta
                        );
                        let back = r.weight * (r.eta * r.eta);
                        let close = (back - i.weight).abs().max_element() <= 1e-5 * i.weight.max_element();
                        assert!(
                            kind == ModelKind::Tabulated || close,
                            "{kind} {eta}: radiance weight {} times eta^2 against importance {}",
                            r.weight,
                            i.weight
                        );
                    }
                }
            }
            assert!(
                reflected > 50 && transmitted > 50,
                "{kind} {eta}: {reflected} reflected, {transmitted} transmitted"
            );
        }
    }
}

/// Walter et al. 2007 with the walk's masking (reflection `1 / (1 + Lambda_i + Lambda_o)`,
/// transmission `B(1 + Lambda_i, 1 + Lambda_o)`), importance transport, written in f64 for
/// the tests from the formulas (docs/MODEL.md section 6b), from the f32 directions.
struct Walter64 {
    ggx: bool,
    alpha: f64,
    eta: f64,
}

impl Walter64 {
    fn lambda(&self, w: glam::DVec3) -> f64 {
        let t2 = (w.x * w.x + w.y * w.y) / (w.z * w.z);
        if self.ggx {
            0.5 * ((1.0 + self.alpha * self.alpha * t2).sqrt() - 1.0)
        } else {
            let a = 1.0 / (self.alpha * t2.sqrt());
            0.5 * (libm::erf(a) - 1.0) + (-a * a).exp() / (2.0 * a * std::f64::consts::PI.sqrt())
        }
    }

    fn d(&self, h: glam::DVec3) -> f64 {
        let (c2, a2) = (h.z * h.z, self.alpha * self.alpha);
        let t2 = (1.0 - c2) / c2;
        let pi = std::f64::consts::PI;
        if self.ggx {
            1.0 / (pi * a2 * c2 * c2 * (1.0 + t2 / a2).powi(2))
        } else {
            (-t2 / a2).exp() / (pi * a2 * c2 * c2)
        }
    }

    fn fresnel(cos_i: f64, eta_rel: f64) -> f64 {
        let s2 = eta_rel * eta_rel * (1.0 - cos_i * cos_i);
        if s2 >= 1.0 {
            return 1.0;
        }
        let ct = (1.0 - s2).sqrt();
        let rs = (eta_rel * cos_i - ct) / (eta_rel * cos_i + ct);
        let rp = (cos_i - eta_rel * ct) / (cos_i + eta_rel * ct);
        0.5 * (rs * rs + rp * rp)
    }

    fn beta(a: f64, b: f64) -> f64 {
        (libm::lgamma(a) + libm::lgamma(b) - libm::lgamma(a + b)).exp()
    }

    fn f(&self, wi: Vec3, wo: Vec3) -> f64 {
        let (s, e) = if wi.z > 0.0 { (1.0, self.eta) } else { (-1.0, 1.0 / self.eta) };
        let (a, b) = (s * wi.as_dvec3(), s * wo.as_dvec3());
        if b.z > 0.0 {
            let h = (a + b).normalize();
            let g = 1.0 / (1.0 + self.lambda(a) + self.lambda(b));
            Self::fresnel(a.dot(h), 1.0 / e) * self.d(h) * g / (4.0 * a.z * b.z)
        } else {
            let mut h = -(a + e * b).normalize();
            if h.z < 0.0 {
                h = -h;
            }
            let (ah, bh) = (a.dot(h), b.dot(h));
            if ah <= 0.0 || bh >= 0.0 {
                return 0.0;
            }
            let t = 1.0 - Self::fresnel(ah, 1.0 / e);
            let g = Self::beta(1.0 + self.lambda(a), 1.0 + self.lambda(-b));
            t * self.d(h) * g * ah * -bh * e * e / (a.z * -b.z * (ah + e * bh).powi(2))
        }
    }
}

/// Incident and exit directions over the whole sphere: both sides, reflection and
/// transmission, up to 89.5 degrees from the normal on either side.
fn sphere_grid() -> Vec<(Vec3, Vec3)> {
    let thetas = [0.0f32, 30.0, 60.0, 80.0, 88.0, 89.5];
    let mut pairs = Vec::new();
    for &ti in &thetas {
        for &to in &thetas {
            for po in [0.0f32, 90.0, 180.0] {
                for (si, so) in [(1.0f32, 1.0f32), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    let (wi, wo) = (dir(ti, 0.0), dir(to, po));
                    pairs.push((Vec3::new(wi.x, wi.y, si * wi.z), Vec3::new(wo.x, wo.y, so * wo.z)));
                }
            }
        }
    }
    pairs
}

const GRID_ETAS: [f32; 5] = [1.0 / 2.4, 1.0 / 1.5, 1.33, 1.5, 2.4];
const GRID_ALPHAS: [f32; 5] = [0.05, 0.1, 0.3, 1.0, 2.0];

/// The worst relative error of `value(wi, wo)` against `Walter64` over the sphere grid,
/// every index and roughness, GGX and Beckmann, separately for reflection and
/// transmission; values below 1e-25 (f32 underflow) are skipped.
fn worst_against_f64(value: impl Fn(Microfacet, f32, Vec3, Vec3) -> f32) -> (f64, f64, usize) {
    let (mut worst_r, mut worst_t, mut compared) = (0.0f64, 0.0f64, 0);
    for ggx_d in [true, false] {
        for alpha in GRID_ALPHAS {
            let d = if ggx_d { Distribution::Ggx } else { Distribution::Beckmann };
            let mf = Microfacet::isotropic(d, alpha).unwrap();
            for eta in GRID_ETAS {
                let reference = Walter64 { ggx: ggx_d, alpha: f64::from(alpha), eta: f64::from(eta) };
                for (wi, wo) in sphere_grid() {
                    let r = reference.f(wi, wo);
                    if !(r > 1e-25) {
                        continue;
                    }
                    let err = (f64::from(value(mf, eta, wi, wo)) - r).abs() / r;
                    compared += 1;
                    if (wi.z > 0.0) == (wo.z > 0.0) {
                        worst_r = worst_r.max(err);
                    } else {
                        worst_t = worst_t.max(err);
                    }
                }
            }
        }
    }
    (worst_r, worst_t, compared)
}

/// `single`'s transmission (and reflection) within 1e-5 relative of an f64 evaluation over
/// the whole sphere, grazing directions and the critical angle of every index included:
/// the refracted cosine and the generalized half vector are computed without
/// cancellation (in f32, transmission out of the denser medium near the critical angle
/// lost three digits: 2.4e-3 at GGX 0.1, eta 2.4, 150 to (85, 135)).
#[test]
fn single_dielectric_is_within_1e5_of_an_f64_evaluation_over_the_sphere() {
    let (r, t, n) = worst_against_f64(|mf, eta, wi, wo| {
        let m = model(ModelKind::Single, mf, eta, 1);
        m.eval_with(wi, wo, TransportMode::Importance, &mut stream(1, 0), &mut []).x
    });
    assert!(n > 10_000, "compared {n} pairs");
    println!("single against f64 over {n} pairs: reflection {r:.2e}, transmission {t:.2e}");
    assert!(t < 1e-5, "transmission: worst relative error {t}");
    assert!(r < 1e-5, "reflection: worst relative error {r}");
    // The point, where f32 lost three digits.
    let (wi, wo) = (dir(150.0, 0.0), dir(85.0, 135.0));
    let reference = Walter64 { ggx: true, alpha: 0.1, eta: 2.4 }.f(wi, wo);
    let m = model(ModelKind::Single, ggx(0.1), 2.4, 1);
    let v = f64::from(m.eval_with(wi, wo, TransportMode::Importance, &mut stream(1, 0), &mut []).x);
    assert!((v - reference).abs() < 1e-5 * reference, "{v} vs {reference}");
}

/// The position-free estimator's first order is Walter's closed form (the walk's
/// masking), within 1e-4 relative of the f64 evaluation over the whole sphere of
/// directions, grazing ones included (a height grid alone erred by 12-25 % within a
/// degree of grazing).
#[test]
fn position_free_dielectric_order_one_is_exact_over_the_sphere() {
    let (r, t, n) = worst_against_f64(|mf, eta, wi, wo| {
        let m = model(ModelKind::Cui2023, mf, eta, 10);
        let mut orders = [multibounce::Rgb::ZERO; 1];
        m.eval_with(wi, wo, TransportMode::Importance, &mut stream(1, 0), &mut orders);
        orders[0].x
    });
    assert!(n > 10_000, "compared {n} pairs");
    println!("cui2023 order 1 against f64 over {n} pairs: reflection {r:.2e}, transmission {t:.2e}");
    assert!(r.max(t) < 1e-4, "order 1: worst relative error {r} (reflection), {t} (transmission)");
}

/// `tabulated` dielectrics keep their energy claim over the whole grid: reflection plus
/// transmission (the walk's total, 1: nothing is absorbed) within 1 % plus 5 sigma, for
/// light from either side at up to 89.5 degrees, every index, roughness 0.05 to 2, GGX
/// and Beckmann (by the model's own samples; before, Beckmann alpha 1 from inside at
/// normal incidence gave 0.966, GGX at 85 degrees 1.016, alpha 2 0.75-0.85).
#[test]
fn tabulated_dielectric_energy_is_one_within_a_percent_over_the_grid() {
    let mut worst = 0.0f64;
    let mut case = 0u64;
    for d in [Distribution::Ggx, Distribution::Beckmann] {
        for alpha in GRID_ALPHAS {
            let mf = Microfacet::isotropic(d, alpha).unwrap();
            for eta in GRID_ETAS {
                let m = model(ModelKind::Tabulated, mf, eta, 10);
                for theta in [0.0f32, 30.0, 60.0, 80.0, 88.0, 89.5] {
                    for wi in [dir(theta, 0.0), -dir(theta, 0.0)] {
                        case += 1;
                        let [total, _, _] =
                            multibounce::estimate::albedo_split(m.as_ref(), wi, 20_000, 1, &mut stream(7000 + case, 0));
                        let e = total.estimate();
                        worst = worst.max((e.value - 1.0).abs());
                        common::assert_close(
                            &format!("{d:?} {alpha} eta {eta} from {wi}"),
                            e.value,
                            1.0,
                            e.stderr,
                            1e-2,
                        );
                    }
                }
            }
        }
    }
    println!("tabulated dielectric: worst |R + T - 1| = {worst:.4} over {case} directions");
}

/// Where single scattering's lobe vanishes or nearly does, `tabulated` puts the walk's
/// energy where the walk does: its reflection and its transmission each agree with the
/// walk's within 1 % (absolute, of the light) plus 5 sigma (roughness within the table,
/// alpha <= 1; past it the split is the table's at alpha 1).
#[test]
fn tabulated_dielectric_lobes_carry_the_walks_energy() {
    let cases = [
        (Distribution::Beckmann, 1.0f32, 1.0 / 1.5, 0.0f32),
        (Distribution::Beckmann, 1.0, 1.0 / 1.5, 85.0),
        (Distribution::Ggx, 1.0, 1.5, 85.0),
        (Distribution::Ggx, 0.2, 1.0 / 1.5, 0.0),
        (Distribution::Ggx, 0.05, 1.0 / 2.4, 89.5),
        (Distribution::Ggx, 0.3, 1.5, 150.0),
    ];
    for (i, (d, alpha, eta, theta)) in cases.into_iter().enumerate() {
        let mf = Microfacet::isotropic(d, alpha).unwrap();
        let wi = dir(theta, 0.0);
        let tab = model(ModelKind::Tabulated, mf, eta, 64);
        let walk = model(ModelKind::Heitz2016, mf, eta, 64);
        let [_, tr, tt] =
            multibounce::estimate::albedo_split(tab.as_ref(), wi, 100_000, 1, &mut stream(8100 + i as u64, 0));
        let [_, wr, wt] =
            multibounce::estimate::albedo_split(walk.as_ref(), wi, 100_000, 1, &mut stream(8200 + i as u64, 0));
        for (what, a, b) in [("reflection", tr, wr), ("transmission", tt, wt)] {
            let (a, b) = (a.estimate(), b.estimate());
            common::assert_close(
                &format!("{d:?} {alpha} eta {eta} at {theta}: {what}"),
                a.value,
                b.value,
                a.stderr.hypot(b.stderr),
                1e-2,
            );
        }
    }
}
