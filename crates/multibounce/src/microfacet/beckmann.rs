//! Beckmann: D, Lambda and visible-normal sampling by inverting the visible-slope CDF,
//! valid for views in both hemispheres.
//!
//! In the stretched configuration (alpha = 1) with the view rotated into the xz-plane,
//! `v = (sin t, 0, cos t)`, slopes `(x, y)` of a normal `m ~ (-x, -y, 1)` are seen with
//! density `exp(-x^2 - y^2) / pi * max(0, cos t - x sin t) / A`. The two slopes separate:
//! `y` is a plain Gaussian slope, and `x < cot t` has the CDF
//! `C(x) = cos t erfc(-x) / 2 + sin t exp(-x^2) / (2 sqrt pi)` (up to `A = C(cot t)`).
//! This holds for `t > pi/2` too (views below the horizon), where `cot t < 0`.

use glam::Vec3;

const INV_SQRT_PI: f64 = 0.564_189_583_547_756_3;

/// `D(m) = exp(-(x^2/ax^2 + y^2/ay^2) / z^2) / (pi ax ay z^4)` at `m = h / |h|`, from `h`
/// and `hh = h.h` (`hh = 1` for a normalised `m`): the slopes are scale-free and
/// `m.z^2 = h.z^2 / hh`.
#[inline]
pub(super) fn d_half(h: Vec3, hh: f32, ax: f32, ay: f32) -> f32 {
    let z2 = h.z * h.z;
    let (x, y) = (h.x / ax, h.y / ay);
    let e = (-(x * x + y * y) / z2).exp();
    let mz2 = z2 / hh;
    e / (std::f32::consts::PI * ax * ay * mz2 * mz2)
}

/// Unsigned Lambda with `a = z / sqrt(r2)`: `(exp(-a^2) / (a sqrt pi) - erfc(a)) / 2`,
/// computed in f64 as `exp(-a^2) (1 / (a sqrt pi) - erfcx(a)) / 2` (one exponential; the
/// two terms nearly cancel for large `a`, which f64 absorbs: the difference keeps about
/// `1e-14 * 2 a^2` of relative error, below 1e-10 wherever `exp(-a^2)` is not zero).
#[inline]
pub(super) fn lambda(r2: f32, z2: f32) -> f32 {
    if z2 == 0.0 {
        return f32::INFINITY;
    }
    if r2 == 0.0 {
        return 0.0;
    }
    let a = (z2 as f64 / r2 as f64).sqrt();
    let l = (-a * a).exp() * (INV_SQRT_PI / a - erfcx(a)) * 0.5;
    l.max(0.0) as f32
}

/// The scaled complementary error function `erfcx(x) = exp(x^2) erfc(x)` for `x >= 0`
/// (finite), within 2e-15 relative. With `r = 1 / (x + 4)` and `y = 1 - 8 r = (x - 4) /
/// (x + 4)` in `[-1, 1)` (Schonfelder's mapping, Math. Comp. 32, 1978), `erfcx(x) / (8 r)`
/// is smooth in `y` (it tends to `1 / (8 sqrt pi)` as `x -> inf`) and is here a degree-9
/// polynomial on each eighth of the `y` interval (in the local variable
/// `t = 8 (y - centre)`), fitted to Chebyshev nodes by `mpmath.chebyfit` at 40 digits
/// (max relative error 1.2e-15) and evaluated by Estrin's scheme: one division in all.
/// `erfc(x) = exp(-x^2) erfcx(x)` then costs one exponential, which callers share, where
/// the `libm` crate's `erfc` takes two of its own (about 28 ns against 6 ns for `exp`).
/// (A Horner chain, without FMA in the x86-64-v2 build, and a second division made the
/// Beckmann walks 1.1x slower than with `libm`'s `erfc`.)
#[inline]
fn erfcx(x: f64) -> f64 {
    debug_assert!(x >= 0.0 && x.is_finite(), "erfcx of a finite x >= 0: {x}");
    let r = 1.0 / (x + 4.0);
    let y = 1.0 - 8.0 * r;
    let k = (((y + 1.0) * 4.0) as usize).min(7);
    let t = 8.0 * (y - (-0.875 + 0.25 * k as f64));
    let c = &ERFCX[k];
    let t2 = t * t;
    let t4 = t2 * t2;
    let p = (c[0] + c[1] * t)
        + t2 * (c[2] + c[3] * t)
        + t4 * ((c[4] + c[5] * t) + t2 * (c[6] + c[7] * t))
        + t4 * t4 * (c[8] + c[9] * t);
    p * (8.0 * r)
}

/// [`erfcx`]'s eight polynomials, lowest degree first.
#[allow(clippy::excessive_precision)]
const ERFCX: [[f64; 10]; 8] = [
    [
        0.4043308438446684,
        -0.08288542270796503,
        0.011533814795472313,
        -0.0011600520890238217,
        8.529042112981862e-05,
        -4.432204642059634e-06,
        1.42828162368752e-07,
        -1.2234956749259361e-09,
        -1.1080636620834826e-10,
        3.753230984631348e-12,
    ],
    [
        0.27664661506797983,
        -0.048269301257167385,
        0.006299171721029394,
        -0.0006330273308171618,
        4.908708353887531e-05,
        -2.862766223560539e-06,
        1.1595363159708248e-07,
        -2.4187513985424447e-09,
        -3.791785611668864e-11,
        3.9679790131104484e-12,
    ],
    [
        0.20094136933842674,
        -0.02930602731523651,
        0.0034762298378196973,
        -0.0003376904724034423,
        2.6712305636995795e-05,
        -1.6838956678548423e-06,
        8.032186778062586e-08,
        -2.5138659749512452e-09,
        2.069740906524253e-11,
        2.3520141899705855e-12,
    ],
    [
        0.15391104778326622,
        -0.018718989612114,
        0.0019741057618679653,
        -0.0001798555480535229,
        1.4020328417434633e-05,
        -9.179042226833308e-07,
        4.8708905714892084e-08,
        -1.938305857518388e-09,
        4.488683059829071e-11,
        4.134238918304016e-13,
    ],
    [
        0.1231284804725014,
        -0.012597084526131796,
        0.001168497393251185,
        -9.761928524654332e-05,
        7.272249311320109e-06,
        -4.7577210133379126e-07,
        2.6662303734591883e-08,
        -1.222415510589549e-09,
        4.115001792226338e-11,
        -6.4861044359689e-13,
    ],
    [
        0.10193003810226442,
        -0.008895264067141818,
        0.00072490197791858,
        -5.482073818292477e-05,
        3.8152469098114e-06,
        -2.4151297095418666e-07,
        1.366656344039565e-08,
        -6.720086219889731e-10,
        2.722440816878535e-11,
        -7.888250186538538e-13,
    ],
    [
        0.08665466272258295,
        -0.00654838914397304,
        0.000471096039987097,
        -3.2104310488123205e-05,
        2.0593580989841286e-06,
        -1.2329091430652287e-07,
        6.8076386987557494e-09,
        -3.405434300467591e-10,
        1.5014561113290503e-11,
        -5.463095143980528e-13,
    ],
    [
        0.07521483420141113,
        -0.004992051863711832,
        0.0003194609789735312,
        -1.963844114580071e-05,
        1.1543160942607164e-06,
        -6.448483247749756e-08,
        3.3961652167748754e-09,
        -1.667036059637912e-10,
        7.51916499697173e-12,
        -3.0006862171978046e-13,
    ],
];

/// The visible-slope CDF of the stretched view `(sin t, 0, cos t)`, its density and the
/// density's derivative at `x`, sharing one `exp(-x^2)`:
/// `C = cos t erfc(-x) / 2 + sin t exp(-x^2) / (2 sqrt pi)`,
/// `p = exp(-x^2) (cos t - x sin t) / sqrt pi`, `p' = -exp(-x^2) (2 x (cos t - x sin t) + sin t) / sqrt pi`.
#[inline]
fn slope_cdf(x: f64, cos_t: f64, sin_t: f64) -> (f64, f64, f64) {
    let g = (-x * x).exp();
    // erfc(-x) = erfc(|x|) for x <= 0, 2 - erfc(x) above.
    let tail = g * erfcx(x.abs());
    let erfc_minus_x = if x <= 0.0 { tail } else { 2.0 - tail };
    let e = g * INV_SQRT_PI;
    let lin = cos_t - x * sin_t;
    (0.5 * cos_t * erfc_minus_x + 0.5 * sin_t * e, e * lin, -e * (2.0 * x * lin + sin_t))
}

/// Inverts the slope CDF on `[lo, hi]`: `C(x) = target` by Halley steps from `x0`, kept
/// inside a shrinking bracket (a step that would leave it bisects instead). With
/// `log_space` the steps are on `g(x) = ln C(x) - ln target`: the logarithm makes the
/// Gaussian-like tails (views from below the horizon, whose visible slopes all lie in the
/// CDF's far tail, and tiny targets) nearly quadratic, where a step on `C` itself crawls;
/// elsewhere they are on `g = C - target`, which needs no logarithm. Halley's step
/// `2 g g' / (2 g'^2 - g g'')` converges cubically: from the starting guesses below about
/// three evaluations of `erfc` and `exp` are typical (the Newton steps this replaced took
/// 4.5). Stops once a step is below `1e-5 (1 + |x|)`: the point after that step is good
/// to about 1e-9, far below the f32 the normal is returned in.
fn invert_slope_cdf(cos_t: f64, sin_t: f64, target: f64, x0: f64, (lo, hi): (f64, f64), log_space: bool) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    let ln_target = if log_space { target.ln() } else { 0.0 };
    let mut x = if x0 > lo && x0 < hi { x0 } else { 0.5 * (lo + hi) };
    for _ in 0..100 {
        let (c, p, dp) = slope_cdf(x, cos_t, sin_t);
        let (g, g1, g2) = if log_space {
            if !(c > 0.0) {
                lo = x; // underflowed far in the left tail
                x = 0.5 * (lo + hi);
                continue;
            }
            let g1 = p / c;
            (c.ln() - ln_target, g1, dp / c - g1 * g1)
        } else {
            (c - target, p, dp)
        };
        if g > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let den = 2.0 * g1 * g1 - g * g2;
        let step = if den > 0.0 && den.is_finite() { 2.0 * g * g1 / den } else { g / g1 };
        if step.abs() <= 1e-5 * (1.0 + x.abs()) {
            return x - step;
        }
        let next = x - step;
        x = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        // Deep in the tail (views from nearly straight below at low roughness) the CDF's
        // two terms cancel to a few digits and the steps can wander within its noise: the
        // bracket still shrinks every step, so stop once it is as narrow as the tolerance.
        if hi - lo <= 1e-7 * (1.0 + x.abs()) {
            return 0.5 * (lo + hi);
        }
    }
    x
}

/// Visible normal for the view `w` (either hemisphere).
pub(super) fn sample_visible(w: Vec3, ax: f32, ay: f32, u1: f32, u2: f32) -> Vec3 {
    let v = super::stretch(w, ax, ay);
    let sin_t = (v[0] * v[0] + v[1] * v[1]).sqrt();
    let cos_t = v[2];
    let (cos_p, sin_p) = if sin_t > 0.0 { (v[0] / sin_t, v[1] / sin_t) } else { (1.0, 0.0) };

    // Slope x along the view's azimuth: density exp(-x^2) (cos t - x sin t) on x < cot t.
    let hi = if sin_t > 1e-12 { (cos_t / sin_t).min(10.0) } else { 10.0 };
    let lo = hi.min(0.0) - 10.0;
    let area = slope_cdf(hi, cos_t, sin_t).0;
    if !(area > 1e-300) {
        // Nothing is visible in f64: sigma(w), hence the walk's weight, is zero here.
        return Vec3::Z;
    }
    let target = u1 as f64 * area;
    // Starting guess: the Gaussian quantile (exact at normal incidence), or, where the
    // linear factor dominates (grazing views), that of -x exp(-x^2) on x < 0, shifted to
    // end at cot t when cot t < 0. Halley's steps correct either.
    let x0 = if cos_t >= sin_t {
        gaussian_quantile(u1 as f64)
    } else {
        hi.min(0.0) - (-(u1 as f64).max(1e-300).ln()).sqrt()
    };
    let x = invert_slope_cdf(cos_t, sin_t, target, x0, (lo, hi), cos_t <= 0.0 || u1 < 0.05);
    // Slope y across the azimuth: a Gaussian with density exp(-y^2) / sqrt(pi), inverted
    // in closed form.
    let y = gaussian_quantile(u2 as f64);
    // Rotate the slopes back to the view's azimuth; the stretched normal is (-x, -y, 1).
    let (sx, sy) = (cos_p * x - sin_p * y, sin_p * x + cos_p * y);
    super::unstretch_normal([-sx, -sy, 1.0], ax, ay)
}

/// The quantile of the density `exp(-y^2) / sqrt(pi)` (CDF `erfc(-y) / 2`) at `u`, that is
/// `erfinv(2 u - 1)`, kept in `[-10, 10]`: Giles' single-precision approximation ("Approximating
/// the erfinv function", GPU Computing Gems Jade Edition, 2011), evaluated in f64 with
/// `(1 - x)(1 + x) = 4 u (1 - u)`: relative error below 2e-7 over every f32 `u` (tested
/// against `erf`), far cheaper than an iterative inverse.
#[inline]
fn gaussian_quantile(u: f64) -> f64 {
    if !(u > 0.0) {
        return -10.0;
    }
    if !(u < 1.0) {
        return 10.0;
    }
    let x = 2.0 * u - 1.0;
    let w = -(4.0 * u * (1.0 - u)).ln();
    let p = if w < 5.0 {
        let w = w - 2.5;
        [
            3.432_739_39e-7,
            -3.523_387_7e-6,
            -4.391_506_54e-6,
            2.185_808_7e-4,
            -1.253_725_03e-3,
            -4.177_681_64e-3,
            2.466_407_27e-1,
            1.501_409_41,
        ]
        .iter()
        .fold(2.810_226_36e-8, |p, c| c + p * w)
    } else {
        let w = w.sqrt() - 3.0;
        [
            1.009_505_58e-4,
            1.349_343_22e-3,
            -3.673_428_44e-3,
            5.739_507_73e-3,
            -7.622_461_3e-3,
            9.438_870_47e-3,
            1.001_674_06,
            2.832_976_82,
        ]
        .iter()
        .fold(-2.002_142_57e-4, |p, c| c + p * w)
    };
    (p * x).clamp(-10.0, 10.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `exp(-x^2) erfcx(x)` is the `libm` crate's `erfc` (an independent implementation,
    /// FreeBSD's rational approximations) to `2e-14 + 4e-16 x^2` relative over `x <= 26`
    /// (where erfc is above 1e-300; the second term is the rounding of `x^2` in `exp`), on a dense grid and at the pieces' joints; and Lambda matches the
    /// textbook formula in f64 to 1e-6 relative (the f32 it is returned in).
    #[test]
    fn erfcx_is_erfc_scaled_and_lambda_follows() {
        let mut xs: Vec<f64> = (0..=260_000).map(|i| i as f64 * 1e-4).collect();
        // The joints of the eight pieces, y = -0.75, -0.5, ..., 0.75: x = 4 (1 + y) / (1 - y).
        for x in [4.0 / 7.0, 4.0 / 3.0, 2.4, 4.0, 4.0 * 1.25 / 0.75, 12.0, 28.0] {
            xs.extend([x * (1.0 - 1e-15), x, x * (1.0 + 1e-15)]);
        }
        xs.extend([1e-300, 1e-12, 1e-6]);
        for &x in &xs {
            let ours = (-x * x).exp() * erfcx(x);
            let reference = libm::erfc(x);
            // exp(-x^2) inherits the rounding of x^2: 1.1e-16 x^2 relative.
            let tolerance = 2e-14 + 4e-16 * x * x;
            assert!((ours - reference).abs() <= tolerance * reference, "x {x}: {ours} against {reference}");
        }
        // Far beyond: the asymptotic series 1 / (x sqrt pi) (1 - 1 / (2 x^2) + 3 / (4 x^4)),
        // whose next term is below 3e-15 here.
        for x in [300.0, 1e4, 1e8, 1e150] {
            let r = 1.0 / (x * x);
            let asymptotic = INV_SQRT_PI / x * (1.0 - 0.5 * r + 0.75 * r * r);
            assert!((erfcx(x) - asymptotic).abs() <= 2e-14 * asymptotic, "x {x}: {} against {asymptotic}", erfcx(x));
        }
        for i in 1..4000 {
            let a = i as f64 * 0.01;
            let (r2, z2) = (1.0f32, (a * a) as f32);
            let a = (z2 as f64).sqrt();
            let reference = ((-a * a).exp() * INV_SQRT_PI / a - libm::erfc(a)) * 0.5;
            let ours = lambda(r2, z2) as f64;
            assert!((ours - reference).abs() <= 1e-6 * reference + 1e-38, "a {a}: {ours} against {reference}");
        }
    }

    /// `erf(quantile(u)) = 2 u - 1` to the stated relative error in the slope, over a
    /// dense grid of u including the f32 extremes.
    #[test]
    fn gaussian_quantile_inverts_erf() {
        let mut us: Vec<f64> = (1..100_000).map(|i| i as f64 / 100_000.0).collect();
        us.extend([f32::EPSILON as f64 / 2.0, 1e-7, 1e-6, 1.0 - f32::EPSILON as f64 / 2.0, 0.5]);
        for u in us {
            let y = gaussian_quantile(u);
            let dy = (libm::erf(y) - (2.0 * u - 1.0)) / (2.0 * INV_SQRT_PI * (-y * y).exp());
            assert!(dy.abs() <= 2e-7 * y.abs().max(1e-3), "u {u}: y {y}, error {dy}");
        }
        assert_eq!(gaussian_quantile(0.0), -10.0);
        assert_eq!(gaussian_quantile(1.0), 10.0);
    }

    /// The sampled slope solves C(x) = u C(cot t) to 1e-8 (relative to 1 + |x|), against a
    /// bisection to 1e-14, over views in both hemispheres.
    #[test]
    fn slope_inversion_is_accurate() {
        let mut worst = 0.0f64;
        for i in 0..200 {
            let t = std::f64::consts::PI * 0.995 * (i as f64 + 0.5) / 200.0;
            let (sin_t, cos_t) = t.sin_cos();
            let hi = (cos_t / sin_t).min(10.0);
            let lo = hi.min(0.0) - 10.0;
            let area = slope_cdf(hi, cos_t, sin_t).0;
            if !(area > 1e-300) {
                continue;
            }
            for j in 0..50 {
                let u = (j as f64 + 0.5) / 50.0;
                let target = u * area;
                let x =
                    invert_slope_cdf(cos_t, sin_t, target, gaussian_quantile(u), (lo, hi), cos_t <= 0.0 || u < 0.05);
                let (mut a, mut b) = (lo, hi);
                for _ in 0..200 {
                    let m = 0.5 * (a + b);
                    if slope_cdf(m, cos_t, sin_t).0 > target { b = m } else { a = m }
                }
                worst = worst.max((x - 0.5 * (a + b)).abs() / (1.0 + x.abs()));
            }
        }
        assert!(worst < 1e-7, "worst slope error {worst}");
    }
}
