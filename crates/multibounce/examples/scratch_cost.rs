use glam::Vec3;
use multibounce::sampling::{stream, uniform};
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params, models};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dist =
        if args.get(1).map(|s| s == "beckmann").unwrap_or(false) { Distribution::Beckmann } else { Distribution::Ggx };
    let fres = args.get(2).cloned().unwrap_or("Au".into());
    let mf = Microfacet::isotropic(dist, 0.5).unwrap();
    let fr = if fres == "one" { Fresnel::One } else { Fresnel::preset(&fres).unwrap() };
    let params = Params::new(mf, fr);
    let mut rng = stream(7, 3);
    let pairs: Vec<(Vec3, Vec3)> = (0..1024)
        .map(|_| {
            let mut d = || multibounce::direction_deg(85.0 * uniform(&mut rng), 360.0 * uniform(&mut rng));
            (d(), d())
        })
        .collect();
    let n = 4_000_000usize;
    let kinds: Vec<multibounce::ModelKind> = if args.get(3).is_some() {
        vec![args[3].parse().unwrap()]
    } else {
        vec![multibounce::ModelKind::Single, multibounce::ModelKind::Cui2023, multibounce::ModelKind::Heitz2016]
    };
    for kind in kinds {
        let m: Box<dyn Bsdf> = models::build(kind, params, multibounce::Options::default()).unwrap();
        for rep in 0..2 {
            let mut rng = stream(1, 4);
            let t = Instant::now();
            for i in 0..n {
                let (a, b) = pairs[i % pairs.len()];
                black_box(m.eval(black_box(a), black_box(b), &mut rng));
            }
            let e1 = t.elapsed().as_secs_f64() / n as f64 * 1e9;
            let t = Instant::now();
            for i in 0..n {
                let (a, b) = pairs[i & 1023];
                black_box(m.eval(black_box(a), black_box(b), &mut rng));
            }
            let e2 = t.elapsed().as_secs_f64() / n as f64 * 1e9;
            let t = Instant::now();
            for i in 0..n {
                let (a, b) = pairs[i & 1023];
                black_box((a, b));
            }
            let e3 = t.elapsed().as_secs_f64() / n as f64 * 1e9;
            println!("{:?} rep {rep}: eval(mod) {e1:.1} ns, eval(mask) {e2:.1} ns, empty {e3:.1}", kind);
        }
    }
}
