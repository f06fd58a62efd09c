//! The ground-truth tables (`multibounce::tables`) against independent computations, and
//! the `tabulated` model's furnace within the tables' stated error.
//!
//! Tolerances are 5 combined standard errors (the table's own and the reference's) plus
//! a small floor for the f32 rounding of the sums.

use multibounce::bsdf::{Bsdf, SampleValues, TransportMode};
use multibounce::models::dielectric::SingleDielectric;
use multibounce::models::{Cui2023, ModelKind, Options, Single, build};
use multibounce::sampling::{stream, uniform};
use multibounce::tables::{self, Job, Quantity, Resolution, reference_value};
use multibounce::testing::albedo_by_eval;
use multibounce::{Distribution, Fresnel, Microfacet, Params, Rgb};

const GGX: Distribution = Distribution::Ggx;

fn res() -> Resolution {
    Resolution { walks: 40_000, quadrature: 128, dielectric_walks: 40_000, lobe_walks: 400_000, ..Resolution::quick() }
}

fn agree(what: &str, a: f64, sa: f64, b: f64, sb: f64) {
    let tol = 5.0 * sa.hypot(sb) + 2e-4;
    assert!((a - b).abs() <= tol, "{what}: {a:.5} +- {sa:.1e} against {b:.5} +- {sb:.1e} (tolerance {tol:.1e})");
}

/// Single scattering with `fresnel` by the midpoint rule over the visible-normal square
/// (the weight of a visible-normal sample is `F G2 / G1`).
fn single_quadrature(mf: Microfacet, fresnel: Fresnel, mu: f32, n: usize) -> Rgb {
    let single = Single::new(mf, fresnel);
    let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
    let mut sum = Rgb::ZERO;
    for a in 0..n {
        for b in 0..n {
            if let Some(s) = single.sample_from(wi, (a as f32 + 0.5) / n as f32, (b as f32 + 0.5) / n as f32) {
                sum += s.weight;
            }
        }
    }
    sum / (n * n) as f32
}

/// A conductor entry against the position-free model: `E_ms = E(cui2023) - E_single`, the
/// first by eval with cosine-sampled directions, the second by quadrature.
#[test]
fn conductor_entries_agree_with_cui2023_minus_single_scattering() {
    let res = res();
    let (ri, mj) = (2, 2); // r = 2/3, mu = 2/3
    let r = Resolution::roughness_axis(res.roughness).at(ri);
    let mu = Resolution::mu_axis(res.mu).at(mj);
    let job = Job::Conductor { distribution: GGX, roughness: ri, mu: mj };
    let out = tables::run_job(job, &res, 7);
    let mf = Microfacet::isotropic(GGX, r * r).unwrap();
    let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
    // Single scattering, F = 1: quadrature against eval of `single`.
    let (e1, s1) = albedo_by_eval(&Single::new(mf, Fresnel::One), wi, 400_000, &mut stream(3, 1));
    agree("E_single", f64::from(out.values[0]), f64::from(out.stderr[0]), e1, s1);
    // Every order with F = 1 is 1 but for the walks lost.
    let kept = 1.0 - out.lost as f64 / out.walks as f64;
    assert!(
        (f64::from(out.values[1]) - kept).abs() < 1e-6 && kept > 0.999,
        "E_total {} (lost {})",
        out.values[1],
        out.lost
    );
    let n_f0 = res.f0;
    let pf = |fresnel: Fresnel| {
        let params = Params::new(mf, fresnel).with_max_bounces(256).unwrap();
        Cui2023::new(params)
    };
    for k in 0..n_f0 {
        let f0 = k as f32 / (n_f0 - 1) as f32;
        let fresnel = Fresnel::schlick(Rgb::splat(f0)).unwrap();
        let (total, se) = albedo_by_eval(&pf(fresnel), wi, 200_000, &mut stream(4, k as u64));
        let single = f64::from(single_quadrature(mf, fresnel, mu, 256).x);
        agree(
            &format!("E_ms(f0 = {f0})"),
            f64::from(out.values[2 + k]),
            f64::from(out.stderr[2 + k]),
            total - single,
            se,
        );
    }
    // Gold, per channel (the presets come first in PRESETS order; Au is among them).
    let au = multibounce::fresnel::PRESETS.iter().position(|(n, ..)| *n == "Au").unwrap();
    let gold = Fresnel::preset("Au").unwrap();
    let m = pf(gold);
    let mut rng = stream(5, 0);
    let (mut s, mut s2) = (Rgb::ZERO, Rgb::ZERO);
    let n = 200_000;
    for _ in 0..n {
        let wo = multibounce::sampling::cosine_hemisphere(uniform(&mut rng), uniform(&mut rng));
        let v = m.eval(wi, wo, &mut rng) * std::f32::consts::PI;
        s += v;
        s2 += v * v;
    }
    let single = single_quadrature(mf, gold, mu, 256);
    for c in 0..3 {
        let mean = f64::from(s[c]) / n as f64;
        let se = ((f64::from(s2[c]) / n as f64 - mean * mean) / n as f64).sqrt();
        let i = 2 + n_f0 + 3 * au + c;
        agree(
            &format!("E_ms(Au) channel {c}"),
            f64::from(out.values[i]),
            f64::from(out.stderr[i]),
            mean - f64::from(single[c]),
            se,
        );
    }
}

/// A dielectric entry's single scattering against `single`'s own sampler (Walter et al.
/// 2007, a different code path from the walk), and its totals summing to one.
#[test]
fn dielectric_entries_agree_with_single_scattering_and_conserve_energy() {
    let res = res();
    for (leaving, ei) in [(false, 1), (true, 2)] {
        let (ri, mj) = (2, 1); // r = 1, mu = 0.5
        let job = Job::Dielectric { distribution: GGX, leaving, eta: ei, roughness: ri, mu: mj };
        let out = tables::run_job(job, &res, 9);
        let eta = 1.0 + 2.0 * ei as f32 / (res.eta - 1) as f32;
        let r = Resolution::roughness_axis(res.dielectric_roughness).at(ri);
        let mu = Resolution::mu_axis(res.dielectric_mu).at(mj);
        let model = SingleDielectric {
            microfacet: Microfacet::isotropic(GGX, r * r).unwrap(),
            eta,
            correlated: true,
            pbrt_masking: false,
        };
        let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, if leaving { -mu } else { mu });
        let mut rng = stream(11, u64::from(leaving));
        let n = 400_000;
        let (mut m, mut m2) = ([0.0f64; 2], [0.0f64; 2]);
        for _ in 0..n {
            let u = SampleValues { uc: uniform(&mut rng), u: [uniform(&mut rng), uniform(&mut rng)] };
            if let Some(s) = model.sample_with(wi, u, TransportMode::Importance, &mut rng) {
                let side = usize::from((s.wo.z > 0.0) != (wi.z > 0.0));
                let w = f64::from(s.weight.x);
                m[side] += w;
                m2[side] += w * w;
            }
        }
        for (side, col) in [(0, 0), (1, 2)] {
            let mean = m[side] / n as f64;
            let se = ((m2[side] / n as f64 - mean * mean) / n as f64).sqrt();
            agree(
                &format!("leaving {leaving}, single {}", ["R", "T"][side]),
                f64::from(out.values[col]),
                f64::from(out.stderr[col]),
                mean,
                se,
            );
        }
        let sum = out.values[1] + out.values[3];
        let kept = 1.0 - out.lost as f64 / out.walks as f64;
        assert!((f64::from(sum) - kept).abs() < 1e-6 && kept > 0.999, "R + T = {sum}, lost {}", out.lost);
        assert!(out.values[1] >= out.values[0] && out.values[3] >= out.values[2]);
    }
}

/// The lobe table's shape against `cui2023`'s multiple scattering averaged over two bins
/// (directions drawn uniformly in each bin's projected solid angle): the ratio of the two
/// bins does not depend on the table's normalisation.
#[test]
fn lobe_shape_agrees_with_cui2023_bin_averages() {
    let res = Resolution { lobe_mu_o: 4, lobe_phi: 3, ..res() };
    let (ri, mi) = (1, 1); // r = 0.5, mu_i = 0.5: a lobe that depends on the azimuth
    let out = tables::run_job(Job::Lobe { distribution: GGX, roughness: ri, mu_i: mi }, &res, 13);
    let (n_mu, n_phi) = (res.lobe_mu_o, res.lobe_phi);
    let mu_i = Resolution::lobe_mu_i_axis(res.lobe_mu_i).at(mi);
    let wi = glam::Vec3::new((1.0 - mu_i * mu_i).sqrt(), 0.0, mu_i);
    let r = Resolution::lobe_roughness_axis(res.lobe_roughness).at(ri);
    let mf = Microfacet::isotropic(GGX, r * r).unwrap();
    let params = Params::new(mf, Fresnel::One).with_max_bounces(256).unwrap();
    let model = Cui2023::new(params);
    let bin_average = |j: usize, k: usize, seed: u64| {
        let mut rng = stream(seed, 0);
        let mut orders = [Rgb::ZERO; 8];
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        let n = 100_000;
        for _ in 0..n {
            // mu^2 uniform in the bin: the projected solid angle measure.
            let (m0, m1) = (j as f32 / n_mu as f32, (j + 1) as f32 / n_mu as f32);
            let mu = (m0 * m0 + uniform(&mut rng) * (m1 * m1 - m0 * m0)).sqrt();
            let phi = (k as f32 + uniform(&mut rng)) / n_phi as f32 * std::f32::consts::PI;
            let st = (1.0 - mu * mu).sqrt();
            let wo = glam::Vec3::new(st * phi.cos(), st * phi.sin(), mu);
            orders.iter_mut().for_each(|o| *o = Rgb::ZERO);
            let f = model.eval_orders(wi, wo, &mut rng, &mut orders);
            let v = f64::from(f.x - orders[0].x);
            s += v;
            s2 += v * v;
        }
        let mean = s / n as f64;
        (mean, ((s2 / n as f64 - mean * mean) / n as f64).sqrt())
    };
    let (a, b) = ((2, 0), (2, 2)); // one cosine bin, back and forward azimuths
    let (ta, sa) = (f64::from(out.values[a.0 * n_phi + a.1]), f64::from(out.stderr[a.0 * n_phi + a.1]));
    let (tb, sb) = (f64::from(out.values[b.0 * n_phi + b.1]), f64::from(out.stderr[b.0 * n_phi + b.1]));
    let (ra, rsa) = bin_average(a.0, a.1, 21);
    let (rb, rsb) = bin_average(b.0, b.1, 22);
    let ratio = |x: f64, sx: f64, y: f64, sy: f64| (x / y, (x / y) * ((sx / x).powi(2) + (sy / y).powi(2)).sqrt());
    let (t, st) = ratio(ta, sa, tb, sb);
    let (q, sq) = ratio(ra, rsa, rb, rsb);
    assert!((q - 1.0).abs() > 10.0 * sq, "the bins chosen must differ: ratio {q} +- {sq}");
    agree("lobe ratio of two bins", t, st, q, sq);
    // The energy of the lobe job against the conductor table's E_ms(F = 1).
    let e_lobe = f64::from(*out.values.last().unwrap());
    let se_lobe = f64::from(*out.stderr.last().unwrap());
    let (e, se) = reference_value(Quantity::Multiple, GGX, r * r, mu_i, 1.0, (200_000, 64), &mut stream(23, 0));
    agree("lobe energy", e_lobe, se_lobe, e, se);
}

/// `tabulated` with F = 1 at table nodes: the exact single scattering plus the tabulated
/// `E_ms` is one, within the entry's stated error and the eval's standard error.
#[test]
fn tabulated_furnace_is_one_within_the_stated_error() {
    for d in [Distribution::Ggx, Distribution::Beckmann] {
        for (ri, mj) in [(31, 31), (20, 15), (12, 25), (31, 3)] {
            let (r, mu) = (ri as f32 / 31.0, mj as f32 / 31.0);
            let mf = Microfacet::isotropic(d, r * r).unwrap();
            let m = multibounce::models::Tabulated::new(mf, Fresnel::One);
            let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let (e, se) = albedo_by_eval(&m, wi, 200_000, &mut stream(31, ri as u64 * 100 + mj as u64));
            let stated = f64::from(m.stated_error(mu));
            let tol = 5.0 * se.hypot(stated) + 1e-3;
            assert!((e - 1.0).abs() <= tol, "{d:?} r {r} mu {mu}: furnace {e:.5} +- {se:.1e}, stated {stated:.1e}");
        }
    }
    // It is a model by name like the others.
    let mf = Microfacet::isotropic(GGX, 0.5).unwrap();
    let m = build(ModelKind::Tabulated, Params::new(mf, Fresnel::preset("Cu").unwrap()), Options::default()).unwrap();
    assert_eq!(m.name(), "tabulated");
    let glass = Params::new(mf, Fresnel::Dielectric { eta: 1.5 });
    let m = build(ModelKind::Tabulated, glass, Options::default()).unwrap();
    assert!(m.flags().contains(multibounce::BsdfFlags::TRANSMISSION));
    assert!(build(ModelKind::KullaConty, glass, Options::default()).is_err());
}

/// Tabulated colour: with a Schlick F0 at a node, the albedo is the exact single
/// scattering plus the table's E_ms, which the position-free model confirms.
#[test]
fn tabulated_coloured_albedo_agrees_with_cui2023() {
    let (r, mu, f0) = (1.0f32, 20.0f32 / 31.0, 0.5f32);
    let mf = Microfacet::isotropic(GGX, r * r).unwrap();
    let fresnel = Fresnel::schlick(Rgb::splat(f0)).unwrap();
    let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
    let t = multibounce::models::Tabulated::new(mf, fresnel);
    let (a, sa) = albedo_by_eval(&t, wi, 200_000, &mut stream(41, 0));
    let params = Params::new(mf, fresnel).with_max_bounces(256).unwrap();
    let (b, sb) = albedo_by_eval(&Cui2023::new(params), wi, 200_000, &mut stream(42, 0));
    let stated = f64::from(t.stated_error(mu));
    agree("tabulated against cui2023, Schlick 0.5", a, sa.hypot(stated), b, sb);
}

/// `tabulated` for glass: reflection plus transmission of light from either side is one,
/// within the table's noise of single scattering (its single and total energies come
/// from the same walks, so only the singles' noise enters) and the eval's standard error.
#[test]
fn tabulated_dielectric_conserves_energy_at_table_nodes() {
    let walks = Resolution::default().dielectric_walks as f64;
    for (r, eta) in [(1.0f32, 1.5f32), (0.6, 2.0), (0.6, 1.0 / 1.5)] {
        let mf = Microfacet::isotropic(GGX, r * r).unwrap();
        let m = build(ModelKind::Tabulated, Params::new(mf, Fresnel::Dielectric { eta }), Options::default()).unwrap();
        let single = SingleDielectric { microfacet: mf, eta, correlated: true, pbrt_masking: false };
        for (mu, below) in [(1.0f32 / 3.0, false), (2.0 / 3.0, true), (1.0, false)] {
            let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, if below { -mu } else { mu });
            // Light arriving along wi: importance transport, sampled by the model.
            let mut rng = stream(51, (mu * 100.0) as u64);
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            let n = 200_000;
            for _ in 0..n {
                let u = SampleValues { uc: uniform(&mut rng), u: [uniform(&mut rng), uniform(&mut rng)] };
                let w =
                    m.sample_with(wi, u, TransportMode::Importance, &mut rng).map_or(0.0, |x| f64::from(x.weight.x));
                s += w;
                s2 += w * w;
            }
            let mean = s / n as f64;
            let se = ((s2 / n as f64 - mean * mean) / n as f64).sqrt();
            let (rs, ts) = single.lobe_energies(wi, 64);
            let p = f64::from(rs + ts);
            let table_se = (p * (1.0 - p) / walks).sqrt();
            let tol = 5.0 * se.hypot(table_se) + 2e-3;
            assert!(
                (mean - 1.0).abs() <= tol,
                "r {r}, eta {eta}, mu {mu}, below {below}: {mean:.4} +- {se:.1e} (tolerance {tol:.1e})"
            );
        }
    }
}
