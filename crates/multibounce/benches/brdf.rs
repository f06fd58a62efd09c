//! Cost of eval and sample of every model at alpha 0.1, 0.5 and 1.0 (GGX, gold, K = 10),
//! and of the microsurface primitives the walks repeat (visible-normal sampling for views
//! from above and below, Lambda) for GGX and Beckmann at alpha 0.5. Compare ratios within
//! one run: `cargo bench -p multibounce`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use multibounce::sampling::{stream, uniform};
use multibounce::{Distribution, Fresnel, Microfacet, Params, models};
use std::hint::black_box;

/// A fixed set of direction pairs spread over the hemisphere.
fn directions() -> Vec<(Vec3, Vec3)> {
    let mut rng = stream(42, 0);
    (0..256)
        .map(|_| {
            let mut dir = || {
                let z = uniform(&mut rng).max(0.02);
                let phi = uniform(&mut rng) * std::f32::consts::TAU;
                let s = (1.0 - z * z).sqrt();
                Vec3::new(s * phi.cos(), s * phi.sin(), z)
            };
            (dir(), dir())
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let dirs = directions();
    for alpha in [0.1f32, 0.5, 1.0] {
        let mf = Microfacet::isotropic(Distribution::Ggx, alpha).unwrap();
        let params = Params::new(mf, Fresnel::preset("Au").unwrap());
        for kind in multibounce::ModelKind::ALL {
            let name = kind.name();
            let brdf = models::build(kind, params, multibounce::Options::default()).unwrap();
            let mut group = c.benchmark_group(format!("alpha_{alpha}"));
            let mut rng = stream(1, 0);
            let mut i = 0usize;
            group.bench_function(format!("eval/{name}"), |b| {
                b.iter(|| {
                    let (wi, wo) = dirs[i % dirs.len()];
                    i += 1;
                    black_box(brdf.eval(black_box(wi), black_box(wo), &mut rng))
                })
            });
            group.bench_function(format!("sample/{name}"), |b| {
                b.iter(|| {
                    let (wi, _) = dirs[i % dirs.len()];
                    i += 1;
                    black_box(brdf.sample_stream(black_box(wi), &mut rng))
                })
            });
            group.finish();
        }
    }
}

/// Visible-normal sampling (views from above: the first reflection; from below: every later
/// vertex of a walk) and Lambda, GGX against Beckmann.
fn microfacet(c: &mut Criterion) {
    let dirs = directions();
    let mut group = c.benchmark_group("microfacet_alpha_0.5");
    for distribution in [Distribution::Ggx, Distribution::Beckmann] {
        let mf = Microfacet::isotropic(distribution, 0.5).unwrap();
        let name = distribution.name();
        let mut rng = stream(2, 0);
        let mut i = 0usize;
        for (view, sign) in [("above", 1.0f32), ("below", -1.0)] {
            group.bench_function(format!("sample_visible_{view}/{name}"), |b| {
                b.iter(|| {
                    let (w, _) = dirs[i % dirs.len()];
                    i += 1;
                    black_box(mf.sample_visible(black_box(w * sign), uniform(&mut rng), uniform(&mut rng)))
                })
            });
        }
        group.bench_function(format!("lambda/{name}"), |b| {
            b.iter(|| {
                let (w, _) = dirs[i % dirs.len()];
                i += 1;
                black_box(mf.lambda(black_box(w)))
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = bench, microfacet
}
criterion_main!(benches);
