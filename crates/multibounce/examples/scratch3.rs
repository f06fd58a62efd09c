const INV_SQRT_PI: f64 = 0.564_189_583_547_756_3;
fn gq(u: f64) -> f64 {
    (-statrs::function::erf::erfc_inv(2.0 * u)).clamp(-10.0, 10.0)
}
fn main() {
    for theta in [178.0f64, 179.0, 179.5] {
        for logspace in [false, true] {
            let t = theta.to_radians();
            let (sin_t, cos_t) = (t.sin(), t.cos());
            let cdf = |x: f64| 0.5 * cos_t * libm::erfc(-x) + 0.5 * sin_t * INV_SQRT_PI * (-x * x).exp();
            let pdf = |x: f64| INV_SQRT_PI * (-x * x).exp() * (cos_t - x * sin_t);
            let hi = (cos_t / sin_t).min(10.0);
            let lo = hi.min(0.0) - 10.0;
            let area = cdf(hi);
            let mut total = 0;
            let n = 1000;
            for i in 0..n {
                let u1 = (i as f64 + 0.5) / n as f64;
                let target = u1 * area;
                let x0 = if cos_t >= sin_t { gq(u1) } else { hi.min(0.0) - (-(u1).ln()).sqrt() };
                let (mut l, mut h) = (lo, hi);
                let mut x = if x0 > l && x0 < h { x0 } else { 0.5 * (l + h) };
                let lt = target.ln();
                for it in 0..100 {
                    total += 1;
                    let c = cdf(x);
                    let g = if logspace { c.ln() - lt } else { c - target };
                    if g > 0.0 {
                        h = x
                    } else {
                        l = x
                    }
                    let step = if logspace { g * c / pdf(x) } else { g / pdf(x) };
                    if step.abs() <= 1e-7 * (1.0 + x.abs()) {
                        break;
                    }
                    let next = x - step;
                    x = if next > l && next < h { next } else { 0.5 * (l + h) };
                    if h - l <= 1e-7 * (1.0 + x.abs()) {
                        break;
                    }
                    let _ = it;
                }
            }
            println!("theta {theta} log {logspace}: mean iterations {:.2}", total as f64 / n as f64);
        }
    }
}
