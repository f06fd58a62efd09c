use glam::Vec3;
use multibounce::{Distribution, Fresnel, Microfacet, ModelKind, Options, Params};
use multibounce::{direction_deg, models, sampling};
use std::hint::black_box;
use std::time::Instant;
fn main() {
    let kind: ModelKind = std::env::args().nth(1).unwrap_or("cui2023".into()).parse().unwrap();
    let n: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(4_000_000);
    let mf = Microfacet::isotropic(Distribution::Ggx, 0.5).unwrap();
    let params = Params::new(mf, Fresnel::preset("Au").unwrap());
    let m = models::build(kind, params, Options::default()).unwrap();
    let mut rng = sampling::stream(1, 3);
    let pairs: Vec<(Vec3, Vec3)> = (0..1024)
        .map(|_| {
            let mut d = || direction_deg(85.0 * sampling::uniform(&mut rng), 360.0 * sampling::uniform(&mut rng));
            (d(), d())
        })
        .collect();
    let mut rng = sampling::stream(1, 4);
    let t = Instant::now();
    for i in 0..n {
        let (a, b) = pairs[i % pairs.len()];
        black_box(m.eval(black_box(a), black_box(b), &mut rng));
    }
    println!("{kind:?} eval {:.1} ns", t.elapsed().as_secs_f64() / n as f64 * 1e9);
}
