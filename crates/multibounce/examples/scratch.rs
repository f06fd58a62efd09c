use multibounce::sampling::stream;
use multibounce::{Distribution, Fresnel, Microfacet, Params, direction_deg, models};
use std::hint::black_box;
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dist: Distribution = args[1].parse().unwrap();
    let alpha: f32 = args[2].parse().unwrap();
    let (ti, to, po): (f32, f32, f32) = (args[3].parse().unwrap(), args[4].parse().unwrap(), args[5].parse().unwrap());
    let models_: Vec<&str> = args[6].split(',').collect();
    let n: u64 = args.get(7).map_or(200_000, |s| s.parse().unwrap());
    let mf = Microfacet::isotropic(dist, alpha).unwrap();
    let p = Params::new(mf, Fresnel::One);
    let (wi, wo) = (direction_deg(ti, 0.0), direction_deg(to, po));
    for name in models_ {
        let m = models::build(name, p).unwrap();
        let mut rng = stream(1, 0);
        let t = Instant::now();
        let (mut acc, mut acc2, mut mx) = (0.0, 0.0, 0.0f64);
        for _ in 0..n {
            let v = m.eval(black_box(wi), black_box(wo), &mut rng).x as f64;
            acc += v;
            acc2 += v * v;
            mx = mx.max(v);
        }
        let mean = acc / n as f64;
        println!(
            "{name}: {:.0} ns mean {} var {:.3e} max {:.3e}",
            t.elapsed().as_secs_f64() / n as f64 * 1e9,
            mean,
            acc2 / n as f64 - mean * mean,
            mx
        );
    }
}
