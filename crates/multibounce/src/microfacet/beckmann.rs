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

/// `D(m) = exp(-(x^2/ax^2 + y^2/ay^2) / z^2) / (pi ax ay z^4)`.
#[inline]
pub(super) fn d(m: Vec3, ax: f32, ay: f32) -> f32 {
    let z2 = m.z * m.z;
    let (x, y) = (m.x / ax, m.y / ay);
    let e = (-(x * x + y * y) / z2).exp();
    e / (std::f32::consts::PI * ax * ay * z2 * z2)
}

/// Unsigned Lambda with `a = z / sqrt(r2)`: `(exp(-a^2) / (a sqrt pi) - erfc(a)) / 2`,
/// computed in f64 (the two terms nearly cancel for large `a`).
#[inline]
pub(super) fn lambda(r2: f32, z2: f32) -> f32 {
    if z2 == 0.0 {
        return f32::INFINITY;
    }
    if r2 == 0.0 {
        return 0.0;
    }
    let a = (z2 as f64 / r2 as f64).sqrt();
    let l = ((-a * a).exp() * INV_SQRT_PI / a - libm::erfc(a)) * 0.5;
    l.max(0.0) as f32
}

/// Inverts a monotone CDF on `[lo, hi]` by Newton steps on `ln C(x) = ln target` from
/// `x0`, kept inside a shrinking bracket (a step that would leave it bisects instead).
/// The logarithm makes the Gaussian-like tails (views from below the horizon, whose
/// visible slopes all lie in the CDF's far tail) nearly quadratic, where Newton on `C`
/// itself crawls. Stops once a step is below `1e-7 (1 + |x|)`: Newton converges
/// quadratically, so the point after that step is good to far below the f32 the normal
/// is returned in.
fn invert_cdf(cdf: impl Fn(f64) -> f64, pdf: impl Fn(f64) -> f64, target: f64, x0: f64, lo: f64, hi: f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    let ln_target = target.ln();
    let mut x = if x0 > lo && x0 < hi { x0 } else { 0.5 * (lo + hi) };
    for _ in 0..100 {
        let c = cdf(x);
        let g = c.ln() - ln_target;
        if g > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let step = g * c / pdf(x);
        if step.abs() <= 1e-7 * (1.0 + x.abs()) {
            return x - step;
        }
        let next = x - step;
        x = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        // Deep in the tail (views from nearly straight below at low roughness) the CDF's
        // two terms cancel to a few digits and Newton can wander within its noise: the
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
    let cdf = |x: f64| 0.5 * cos_t * libm::erfc(-x) + 0.5 * sin_t * INV_SQRT_PI * (-x * x).exp();
    let pdf = |x: f64| INV_SQRT_PI * (-x * x).exp() * (cos_t - x * sin_t);
    let hi = if sin_t > 1e-12 { (cos_t / sin_t).min(10.0) } else { 10.0 };
    let lo = hi.min(0.0) - 10.0;
    let area = cdf(hi);
    if !(area > 1e-300) {
        // Nothing is visible in f64: sigma(w), hence the walk's weight, is zero here.
        return Vec3::Z;
    }
    let target = u1 as f64 * area;
    // Starting guess: the Gaussian quantile (exact at normal incidence), or, where the
    // linear factor dominates (grazing views), that of -x exp(-x^2) on x < 0, shifted to
    // end at cot t when cot t < 0. Newton corrects either.
    let x0 = if cos_t >= sin_t {
        gaussian_quantile(u1 as f64)
    } else {
        hi.min(0.0) - (-(u1 as f64).max(1e-300).ln()).sqrt()
    };
    let x = invert_cdf(cdf, pdf, target, x0, lo, hi);
    // Slope y across the azimuth: a Gaussian with density exp(-y^2) / sqrt(pi), inverted
    // in closed form.
    let y = gaussian_quantile(u2 as f64);
    // Rotate the slopes back to the view's azimuth; the stretched normal is (-x, -y, 1).
    let (sx, sy) = (cos_p * x - sin_p * y, sin_p * x + cos_p * y);
    super::unstretch_normal([-sx, -sy, 1.0], ax, ay)
}

/// The quantile of the density `exp(-y^2) / sqrt(pi)` (CDF `erfc(-y) / 2`) at `u`, kept in
/// `[-10, 10]` (beyond which the density is below f64's reach).
#[inline]
fn gaussian_quantile(u: f64) -> f64 {
    (-statrs::function::erf::erfc_inv(2.0 * u)).clamp(-10.0, 10.0)
}
