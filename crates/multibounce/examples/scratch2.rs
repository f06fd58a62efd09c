use std::hint::black_box;
use std::time::Instant;
fn main() {
    let n = 1_000_000;
    let t = Instant::now();
    let mut acc = 0.0;
    for i in 0..n {
        acc += statrs::function::erf::erfc_inv(black_box(2.0 * (i as f64 + 0.5) / n as f64));
    }
    println!("erfc_inv {:.0} ns {acc}", t.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t = Instant::now();
    for i in 0..n {
        acc += libm::erfc(black_box(-3.0 + 6.0 * (i as f64) / n as f64));
    }
    println!("libm erfc {:.0} ns {acc}", t.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t = Instant::now();
    for i in 0..n {
        acc += statrs::function::erf::erfc(black_box(-3.0 + 6.0 * (i as f64) / n as f64));
    }
    println!("statrs erfc {:.0} ns {acc}", t.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t = Instant::now();
    for i in 0..n {
        acc += libm::erfcf(black_box(-3.0 + 6.0 * (i as f32) / n as f32)) as f64;
    }
    println!("libm erfcf {:.0} ns {acc}", t.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t = Instant::now();
    for i in 0..n {
        acc += (black_box(-3.0 + 6.0 * (i as f64) / n as f64)).exp();
    }
    println!("exp {:.0} ns {acc}", t.elapsed().as_secs_f64() / n as f64 * 1e9);
}
