//! Distributions: normalisation, signed Lambda against the projected area it stands for,
//! and visible-normal sampling in both hemispheres against its density.

mod common;
use common::*;
use glam::Vec3;
use multibounce::sampling::{stream, uniform};
use multibounce::testing::{HemisphereGrid, integrate_cells};
use multibounce::{Distribution, Microfacet};
use statrs::distribution::{ChiSquared, ContinuousCDF};

fn surfaces() -> Vec<Microfacet> {
    vec![
        ggx(0.3),
        ggx(1.0),
        beckmann(0.4),
        beckmann(1.0),
        Microfacet::new(Distribution::Ggx, 0.3, 0.8).unwrap(),
        Microfacet::new(Distribution::Beckmann, 0.7, 0.35).unwrap(),
    ]
}

const GRID: HemisphereGrid = HemisphereGrid { n_cos: 64, n_phi: 128, below: false };

#[test]
fn d_projects_to_unit_area() {
    for mf in surfaces() {
        let total: f64 = integrate_cells(GRID, 6, |m| (mf.d(m) * m.z) as f64).iter().sum();
        assert!((total - 1.0).abs() < 2e-3, "{mf:?}: int D cos = {total}");
    }
}

#[test]
fn signed_lambda_gives_projected_area_in_both_hemispheres() {
    // sigma(w) = |w.z| |Lambda(-w)| must equal int max(0, w.m) D(m) dm for any view w.
    for mf in surfaces() {
        for theta in [0.0f32, 30.0, 60.0, 85.0, 95.0, 120.0, 150.0, 178.0] {
            let w = dir(theta, 37.0);
            let quad: f64 = integrate_cells(GRID, 6, |m| (w.dot(m).max(0.0) * mf.d(m)) as f64).iter().sum();
            let sigma = mf.projected_area(w) as f64;
            assert!((quad - sigma).abs() < 2e-3 * (1.0 + sigma), "{mf:?} theta {theta}: quad {quad} vs sigma {sigma}");
        }
    }
}

#[test]
fn lambda_sign_convention() {
    let mf = ggx(0.5);
    assert_eq!(mf.lambda(Vec3::Z), 0.0);
    assert_eq!(mf.lambda(-Vec3::Z), -1.0);
    let w = dir(60.0, 10.0);
    assert!((mf.lambda(-w) - (-1.0 - mf.lambda(w))).abs() < 1e-6);
    assert!((mf.g1(w) - 1.0 / (1.0 + mf.lambda(w))).abs() < 1e-6);
}

#[test]
fn visible_normal_sampling_matches_its_density_for_views_up_and_down() {
    let grid = HemisphereGrid { n_cos: 16, n_phi: 32, below: false };
    let mut rng = stream(11, 0);
    for mf in surfaces() {
        for theta in [0.0f32, 45.0, 80.0, 100.0, 135.0, 170.0] {
            let w = dir(theta, 20.0);
            if mf.projected_area(w) < 1e-4 {
                continue; // nothing visible in f32 (the walk's weight is zero there)
            }
            let n = 200_000u64;
            let mut observed = vec![0.0f64; grid.len()];
            for _ in 0..n {
                let m = mf.sample_visible(w, uniform(&mut rng), uniform(&mut rng));
                assert!(m.is_finite() && m.z > 0.0);
                assert!(w.dot(m) >= -1e-4, "{mf:?} theta {theta}: invisible normal {m}");
                observed[grid.cell(m).unwrap()] += 1.0;
            }
            let expected = integrate_cells(grid, 10, |m| mf.pdf_visible(w, m) as f64);
            let tot: f64 = expected.iter().sum();
            assert!((tot - 1.0).abs() < 0.02, "{mf:?} theta {theta}: pdf integrates to {tot}");
            let (mut stat, mut dof, mut pool_o, mut pool_e) = (0.0, 0usize, 0.0, 0.0);
            for (o, e) in observed.iter().zip(expected.iter().map(|e| e * n as f64)) {
                if e < 20.0 {
                    pool_o += o;
                    pool_e += e;
                } else {
                    stat += (o - e).powi(2) / e;
                    dof += 1;
                }
            }
            if pool_e >= 20.0 {
                stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
                dof += 1;
            }
            let p = ChiSquared::new((dof - 1) as f64).unwrap().sf(stat);
            assert!(p > 1e-5, "{mf:?} theta {theta}: chi2 {stat} on {dof} cells, p = {p}");
        }
    }
}

#[test]
fn constructors_reject_bad_roughness() {
    for a in [0.0f32, -1.0, f32::NAN, f32::INFINITY, 1e-6, 5.0] {
        let e = Microfacet::isotropic(Distribution::Ggx, a).unwrap_err();
        assert!(e.to_string().contains("alpha"), "{e}");
    }
    assert!("phong".parse::<Distribution>().is_err());
}
