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

const INV_SQRT_PI: f32 = 0.564_189_6;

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
/// computed as `exp(-a^2) g(a) / a` with `g(a) = (1 / sqrt pi - a erfcx(a)) / 2` fitted
/// directly ([`tails`]), so that nothing cancels for large `a` (where the two terms of the
/// textbook formula agree to `1 - 1 / (2 a^2)`), in f32: one exponential, one square root,
/// two divisions. The f32 inputs bound the accuracy anyway: `exp(-a^2)` has the relative
/// error of `a^2` times `a^2`.
#[inline]
pub(super) fn lambda(r2: f32, z2: f32) -> f32 {
    if z2 == 0.0 {
        return f32::INFINITY;
    }
    if r2 == 0.0 {
        return 0.0;
    }
    let q = z2 / r2;
    if !(q < 104.0) {
        return 0.0; // exp(-a^2) is below the smallest f32
    }
    let a = q.sqrt();
    // One division: with inv = 1 / (a (a + 2)^2), the fit's variable y = (a - 2) / (a + 2)
    // is (a - 2) a (a + 2) inv, and g(a) / a = 16 Q(y) inv (see `tails`).
    let inv = 1.0 / (a * (a + 2.0) * (a + 2.0));
    let y = (a - 2.0) * a * (a + 2.0) * inv;
    let (k, t) = piece(y);
    (-q).exp() * 16.0 * poly6(&G[k], t) * inv
}

/// The piece of [`tails`]'s fits that `y` in `[-1, 1]` lies in and the local variable
/// `t = 4 (y - centre)` in `[-1, 1]`.
#[inline(always)]
fn piece(y: f32) -> (usize, f32) {
    let k = usize::from(y >= -0.5) + usize::from(y >= 0.0) + usize::from(y >= 0.5);
    (k, 4.0 * (y - (-0.75 + 0.5 * k as f32)))
}

/// A degree-6 polynomial by Estrin's scheme (no FMA in the x86-64-v2 build: the short
/// chain matters more than the operation count).
#[inline(always)]
fn poly6(c: &[f32; 7], t: f32) -> f32 {
    let t2 = t * t;
    (c[0] + c[1] * t) + t2 * (c[2] + c[3] * t) + (t2 * t2) * ((c[4] + c[5] * t) + t2 * c[6])
}

/// `erfcx(u) = exp(u^2) erfc(u)` and `g(u) = (1 / sqrt pi - u erfcx(u)) / 2` for `u >= 0`
/// (`u = +inf` gives 0 and 0), in f32 within about 3e-7 relative (tested against `libm`'s
/// `erfc` and the asymptotic series). With `r = 1 / (u + 2)` and `y = 1 - 4 r =
/// (u - 2) / (u + 2)` in `[-1, 1]` (Schonfelder's mapping, Math. Comp. 32, 1978),
/// `erfcx(u) / (4 r)` and `g(u) / (4 r)^2` are smooth in `y` (they tend to constants as
/// `u -> inf`: `erfcx ~ 1 / (u sqrt pi)`, `g ~ 1 / (4 u^2 sqrt pi)`); each is a degree-6
/// polynomial on each quarter of the `y` interval, fitted to Chebyshev nodes by
/// `mpmath.chebyfit` at 40 digits and rounded to f32 (fit error below 7e-8). `g` is the
/// difference that Lambda and the visible-slope CDF of views from below need, fitted
/// itself because in f32 it cannot be formed from `erfcx` without cancellation.
#[inline]
fn tails(u: f32, with_g: bool) -> (f32, f32) {
    debug_assert!(u >= 0.0, "tails of u >= 0: {u}");
    let r = 1.0 / (u + 2.0);
    let (k, t) = piece(1.0 - 4.0 * r);
    let s = 4.0 * r;
    let e = s * poly6(&ERFCX[k], t);
    (e, if with_g { s * s * poly6(&G[k], t) } else { 0.0 })
}

/// [`tails`]'s fits of `erfcx(u) / (4 r)`, lowest degree first.
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
const ERFCX: [[f32; 7]; 4] = [
    [
        0.425446480512619,
        -0.07038138061761856,
        0.004334057681262493,
        0.00014415681653190404,
        -1.9112585505354218e-05,
        -1.3033530876782606e-06,
        5.1495977260174186e-08,
    ],
    [
        0.30282992124557495,
        -0.052017368376255035,
        0.004654978401958942,
        -4.6591783757321537e-05,
        -2.5812230887822807e-05,
        3.289226810920809e-07,
        2.0761865471286e-07,
    ],
    [
        0.21665328741073608,
        -0.03471619263291359,
        0.003831966547295451,
        -0.00020734569989144802,
        -1.0879714864131529e-05,
        2.2700160116073675e-06,
        3.7931389584855424e-08,
    ],
    [
        0.1607889086008072,
        -0.022044038400053978,
        0.0025036924052983522,
        -0.00020980140834581107,
        7.835382348275743e-06,
        9.693482070360915e-07,
        -1.7672179808414512e-07,
    ],
];

/// [`tails`]'s fits of `g(u) / (4 r)^2`, lowest degree first.
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
const G: [[f32; 7]; 4] = [
    [
        0.057382259517908096,
        -0.012589973397552967,
        0.0006234168540686369,
        6.948445661691949e-05,
        -3.078002919210121e-06,
        -6.221652597560023e-07,
        -1.2312946218173693e-08,
    ],
    [
        0.035182297229766846,
        -0.009411532431840897,
        0.0009164841030724347,
        2.061441591649782e-05,
        -8.566255928599276e-06,
        -2.6301538014195103e-07,
        7.958831815813028e-08,
    ],
    [
        0.020050115883350372,
        -0.005776512902230024,
        0.0008351387805305421,
        -4.3671196181094274e-05,
        -5.571550445893081e-06,
        8.031453830881219e-07,
        5.132385183514998e-08,
    ],
    [
        0.011427059769630432,
        -0.003068466205149889,
        0.0005087794852443039,
        -5.4409603762906045e-05,
        2.1474138520716224e-06,
        4.301797389416606e-07,
        -7.863157946985666e-08,
    ],
];

/// The visible-slope CDF of the stretched view `(sin t, 0, cos t)` and its derivatives, in
/// forms that neither cancel nor underflow: `C(x) = cos t erfc(-x) / 2 + sin t exp(-x^2) /
/// (2 sqrt pi)` is, for `x <= 0`, `exp(-x^2) B(x) / 2` with
/// - `B = cos t erfcx(-x) + sin t / sqrt pi` for views from above (`cos t >= 0`), and
/// - `B = sin t (2 g(-x) + (cot t - x) erfcx(-x))` for views from below (both terms `>= 0`
///   on the support `x < cot t`; the textbook form is a difference that cancels to
///   `1 / (2 x^2)` of its terms),
///
/// so `ln C = -x^2 + ln(B / 2)` is exact far in the tail; for `x > 0` (only views from
/// above) `C = cos t - exp(-x^2) (cos t erfcx(x) - sin t / sqrt pi) / 2`. The density is
/// `p = exp(-x^2) (cos t - x sin t) / sqrt pi`.
#[derive(Clone, Copy)]
struct SlopeCdf {
    cos_t: f32,
    sin_t: f32,
    cot_t: f32,
}

impl SlopeCdf {
    /// `B(x)` for `x <= 0`.
    #[inline(always)]
    fn b(&self, x: f32) -> f32 {
        if self.cos_t >= 0.0 {
            self.cos_t * tails(-x, false).0 + self.sin_t * INV_SQRT_PI
        } else {
            let (e, g) = tails(-x, true);
            self.sin_t * (2.0 * g + (self.cot_t - x) * e)
        }
    }

    /// `C(x)` for `x > 0` given `exp(-x^2)`.
    #[inline]
    fn upper(&self, x: f32, gauss: f32) -> f32 {
        self.cos_t - 0.5 * gauss * (self.cos_t * tails(x, false).0 - self.sin_t * INV_SQRT_PI)
    }

    /// `(C(x) - target, p(x), p'(x))`.
    #[inline]
    fn linear(&self, x: f32, target: f32) -> (f32, f32, f32) {
        let gauss = (-x * x).exp();
        let c = if x <= 0.0 { 0.5 * gauss * self.b(x) } else { self.upper(x, gauss) };
        let (e, lin) = (gauss * INV_SQRT_PI, self.cos_t - x * self.sin_t);
        (c - target, e * lin, -e * (2.0 * x * lin + self.sin_t))
    }

    /// `(ln C(x) - ln_target, (ln C)', (ln C)'')`; for `x <= 0` without an exponential
    /// (`exp(-x^2)` cancels from `p / C`).
    #[inline]
    fn log(&self, x: f32, ln_target: f32) -> (f32, f32, f32) {
        let lin = self.cos_t - x * self.sin_t;
        if x <= 0.0 {
            let b = self.b(x);
            let k = 2.0 * INV_SQRT_PI / b;
            let g1 = k * lin;
            (-x * x + (0.5 * b).ln() - ln_target, g1, -k * (2.0 * x * lin + self.sin_t) - g1 * g1)
        } else {
            let (c, p, dp) = self.linear(x, 0.0);
            let g1 = p / c;
            (c.ln() - ln_target, g1, dp / c - g1 * g1)
        }
    }

    /// `ln C(x)`.
    #[inline]
    fn ln_c(&self, x: f32) -> f32 {
        if x <= 0.0 { -x * x + (0.5 * self.b(x)).ln() } else { self.upper(x, (-x * x).exp()).ln() }
    }
}

/// The stopping step of [`invert_slope_cdf`], relative to `1 + |x|` times the support's
/// width (1 from above the horizon, `1 / (1 + 2 |cot t|)` from below, where the slopes crowd
/// under the top of the support): the error after a Halley step of this size is of the
/// order of its cube in units of the width. Newton's step `g / g'` must be as small: next to
/// the density's zero (the top of the support) Halley's step is small far from the root,
/// because `g g''` dominates its denominator. At 1e-3 the accuracy test's worst residual is
/// the f32 rounding's (0.76 of its tolerance, as at 1e-5); 3e-3 fails it (1.5), so the
/// stopping error at 1e-3 is about 27x below the tolerance.
const STEP: f32 = 1e-3;

/// Inverts the slope CDF on `[lo, hi]`: `C(x) = target` (`ln C(x) = ln_target` with
/// `log_space`) by Halley steps from `x0`, kept inside a shrinking bracket (a step that
/// would leave it bisects instead). The logarithm makes the Gaussian-like tails (views from
/// below the horizon, whose visible slopes all lie in the CDF's far tail, and small
/// targets) nearly quadratic, where a step on `C` itself crawls; elsewhere the steps are on
/// `C - target`, which needs no logarithm. Halley's step `2 g g' / (2 g'^2 - g g'')`
/// converges cubically: about two evaluations are typical (2.1 in the walk's views). Stops
/// once Halley's and Newton's steps are both below [`STEP`] `width (1 + |x|)`, or once the
/// bracket is narrower than `1e-6 (1 + |x|)`, about ten f32 ulps (where f32 cannot resolve
/// the CDF's slope, such as the top of the support, where the density vanishes). The result
/// solves the equation to about 1e-6 in CDF space (tested), far below what any estimate here
/// resolves.
fn invert_slope_cdf(cdf: &SlopeCdf, target: f32, x0: f32, (lo, hi): (f32, f32), log_space: bool, width: f32) -> f32 {
    let (mut lo, mut hi) = (lo, hi);
    let mut x = if x0 > lo && x0 < hi { x0 } else { 0.5 * (lo + hi) };
    let stop = STEP * width;
    for _ in 0..60 {
        let (g, g1, g2) = if log_space { cdf.log(x, target) } else { cdf.linear(x, target) };
        if g > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let den = 2.0 * g1 * g1 - g * g2;
        let newton = g / g1;
        let step = if den > 0.0 && den.is_finite() { 2.0 * g * g1 / den } else { newton };
        let scale = 1.0 + x.abs();
        if step.abs().max(newton.abs()) <= stop * scale {
            return (x - step).clamp(lo, hi);
        }
        let next = x - step;
        x = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        if hi - lo <= 1e-6 * scale {
            return 0.5 * (lo + hi);
        }
    }
    x
}

/// Visible normal for the view `w` (either hemisphere), in f32: the slope along the view's
/// azimuth by inverting its CDF ([`SlopeCdf`], [`invert_slope_cdf`]), the slope across it
/// (a Gaussian) in closed form.
pub(super) fn sample_visible(w: Vec3, ax: f32, ay: f32, u1: f32, u2: f32) -> Vec3 {
    // The stretched view; its azimuth and cot t from the unnormalised vector.
    let v = Vec3::new(ax * w.x, ay * w.y, w.z);
    let r2 = v.x * v.x + v.y * v.y;
    let (rho, n) = (r2.sqrt(), (r2 + v.z * v.z).sqrt());
    let (cos_t, sin_t) = (v.z / n, rho / n);
    let (cos_p, sin_p) = if rho > 0.0 { (v.x / rho, v.y / rho) } else { (1.0, 0.0) };
    let cot_t = if rho > 0.0 { v.z / rho } else { f32::INFINITY.copysign(v.z) };
    if !(cot_t > -1e15) || !n.is_finite() {
        // Straight down (nothing is visible; also where cot^2 t would overflow) or a
        // non-finite view.
        return Vec3::Z;
    }
    let cdf = SlopeCdf { cos_t, sin_t, cot_t };
    let Some(x) = slope_along(&cdf, u1) else {
        return Vec3::Z; // nothing visible in f32: sigma(w), hence the walk's weight, is zero
    };
    // Slope y across the azimuth: a Gaussian with density exp(-y^2) / sqrt(pi).
    let y = gaussian_quantile(u2);
    // Rotate the slopes back to the view's azimuth; the stretched normal is (-x, -y, 1),
    // and unstretched (-ax sx, -ay sy, 1).
    let (sx, sy) = (cos_p * x - sin_p * y, sin_p * x + cos_p * y);
    let m = Vec3::new(-ax * sx, -ay * sy, 1.0);
    let n2 = m.length_squared();
    if !(n2.is_finite()) {
        return Vec3::Z;
    }
    m * n2.sqrt().recip()
}

/// The slope along the view's azimuth for the uniform `u1`: density `exp(-x^2) (cos t -
/// x sin t)` on `x < cot t`, by [`invert_slope_cdf`] from a starting guess; `None` where
/// nothing is visible in f32.
fn slope_along(cdf: &SlopeCdf, u1: f32) -> Option<f32> {
    let SlopeCdf { cos_t, sin_t, cot_t } = *cdf;
    let hi = cot_t.min(10.0);
    let lo = hi.min(0.0) - 10.0;
    if !(u1 > 0.0) {
        return Some(lo);
    }
    let log_space = cos_t <= 0.0 || u1 < 0.05;
    // Starting guess: the Gaussian quantile shifted by -tan(t) / 2 (the density is
    // exp(-x^2) (1 - x tan t) ~ exp(-(x + tan(t) / 2)^2) for small tan t; exact at normal
    // incidence); where the linear factor dominates (grazing views from above), the
    // quantile of -x exp(-x^2) on x < 0; for views from below, where the slopes of the tail
    // below cot t have density about s exp(-2 |cot t| s - s^2) in s = cot t - x, that of
    // s exp(-s^2) or, for |cot t| >= 1, of the Gamma density s exp(-2 |cot t| s), whose
    // upper quantile z / (2 |cot t|) solves (1 + z) exp(-z) = u, z ~ L + ln(1 + L),
    // L = -ln u. Halley's steps correct each.
    let from_gaussian = cos_t >= sin_t;
    let l = if from_gaussian && !log_space { 0.0 } else { -u1.ln() };
    let x0 = if from_gaussian {
        gaussian_quantile(u1) - 0.5 * sin_t / cos_t
    } else if cot_t <= -1.0 {
        cot_t + (l + l.ln_1p()) / (2.0 * cot_t)
    } else {
        hi.min(0.0) - l.sqrt()
    };
    let target = if log_space { -l + cdf.ln_c(hi) } else { u1 * cdf.upper(hi, (-hi * hi).exp()) };
    // The support's width relative to 1 + |x|: below the horizon the slopes crowd into
    // about 1 / (2 |cot t|) under the top of the support.
    let width = 1.0 / (1.0 + 2.0 * (-cot_t).max(0.0));
    target.is_finite().then(|| invert_slope_cdf(cdf, target, x0, (lo, hi), log_space, width))
}

/// The quantile of the density `exp(-y^2) / sqrt(pi)` (CDF `erfc(-y) / 2`) at `u`, that is
/// `erfinv(2 u - 1)`: Giles' single-precision approximation ("Approximating the erfinv
/// function", GPU Computing Gems Jade Edition, 2011), with `(1 - x)(1 + x) = 4 u (1 - u)`
/// (exact in f32 where `2 u - 1` is not): within 1.5e-6 relative over every f32 `u` (tested
/// against `erf`); `u = 0` gives the quantile of the smallest positive f32 sample, about -3.7.
#[inline]
#[allow(clippy::excessive_precision)] // Giles' coefficients as published
fn gaussian_quantile(u: f32) -> f32 {
    let u = u.clamp(f32::EPSILON * 0.5, 1.0 - f32::EPSILON * 0.5);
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
    p * x
}

#[cfg(test)]
mod tests {
    use super::*;

    const INV_SQRT_PI_F64: f64 = 0.564_189_583_547_756_3;
    /// Largest relative rounding of one f32 operation.
    const ULP: f64 = f32::EPSILON as f64 * 0.5;

    /// `erfcx` and `g` in f64 from the `libm` crate's `erfc` (an independent implementation,
    /// FreeBSD's rational approximations) up to 26, where `exp(u^2)` still fits, and from
    /// the asymptotic series beyond (next terms below 1e-9 relative there).
    fn tails_f64(u: f64) -> (f64, f64) {
        if u <= 26.0 {
            let e = (u * u).exp() * libm::erfc(u);
            (e, (INV_SQRT_PI_F64 - u * e) * 0.5)
        } else {
            let r = 1.0 / (u * u);
            let e = INV_SQRT_PI_F64 / u * (1.0 - 0.5 * r + 0.75 * r * r - 1.875 * r * r * r);
            (e, 0.25 * INV_SQRT_PI_F64 * r * (1.0 - 1.5 * r + 3.75 * r * r))
        }
    }

    /// The fits against f64 over a dense grid of u in [0, 40], the pieces' joints (y = -0.5,
    /// 0, 0.5: u = 2/3, 2, 6) and far beyond: within 6e-7 relative, the fit's 7e-8 plus
    /// eight f32 roundings (the division, the map, Estrin's six operations, the scale).
    #[test]
    fn tails_are_erfcx_and_g() {
        let mut us: Vec<f32> = (0..=400_000).map(|i| i as f32 * 1e-4).collect();
        for u in [2.0f32 / 3.0, 2.0, 6.0] {
            us.extend([u.next_down(), u, u.next_up()]);
        }
        us.extend([1e-30, 1e-6, 1e3, 1e6, 1e12]);
        for &u in &us {
            let ((e, g), (want_e, want_g)) = (tails(u, true), tails_f64(f64::from(u)));
            for (got, want, what) in [(e, want_e, "erfcx"), (g, want_g, "g")] {
                let err = (f64::from(got) - want).abs() / want;
                assert!(err <= 6e-7, "{what}({u}) = {got}, want {want}: {err:e}");
            }
        }
        assert_eq!(tails(f32::INFINITY, true), (0.0, 0.0));
    }

    /// Lambda against the textbook formula `(exp(-a^2) / (a sqrt pi) - erfc(a)) / 2` in f64
    /// (its cancellation costs it `2 a^2` ulps of f64, below 1e-13 for a < 10.2, beyond which
    /// Lambda is below the smallest f32 and returned as 0) at the f32 inputs, a up to 10:
    /// within 1.5e-6 relative (about 16 f32 roundings and the fit), plus the rounding of
    /// `a^2 = z2 / r2` times its condition `a^2` where `r2 != 1`.
    #[test]
    fn lambda_is_the_textbook_formula() {
        let mut checked = 0;
        for r2 in [1.0f32, 0.3, 7.0] {
            for i in 1..10_000 {
                let a = i as f64 * 1e-3;
                let z2 = (a * a * f64::from(r2)) as f32;
                let q = f64::from(z2) / f64::from(r2);
                let a = q.sqrt();
                let want = ((-q).exp() * INV_SQRT_PI_F64 / a - libm::erfc(a)) * 0.5;
                let got = f64::from(lambda(r2, z2));
                let condition = if r2 == 1.0 { 0.0 } else { q * ULP };
                let tol = (1.5e-6 + condition) * want + 1e-38;
                assert!((got - want).abs() <= tol, "r2 {r2} a {a}: {got} against {want}");
                checked += 1;
            }
        }
        assert!(checked > 29_000);
        assert_eq!(lambda(1.0, 0.0), f32::INFINITY);
        assert_eq!(lambda(0.0, 1.0), 0.0);
        assert_eq!(lambda(1.0, 200.0), 0.0);
    }

    /// `erf(quantile(u)) = 2 u - 1` to 1.5e-6 relative in the slope (Giles' stated 3.7e-7
    /// and the roundings of the nine-term Horner chain in f32), over a dense grid of u
    /// including the f32 extremes.
    #[test]
    fn gaussian_quantile_inverts_erf() {
        let mut us: Vec<f32> = (1..100_000).map(|i| i as f32 / 100_000.0).collect();
        us.extend([f32::EPSILON / 2.0, 1e-7, 1e-6, 1.0 - f32::EPSILON / 2.0, 0.5]);
        for u in us {
            let y = f64::from(gaussian_quantile(u));
            let dy = (libm::erf(y) - (2.0 * f64::from(u) - 1.0)) / (2.0 * INV_SQRT_PI_F64 * (-y * y).exp());
            assert!(dy.abs() <= 1.5e-6 * y.abs().max(1e-3), "u {u}: y {y}, error {dy}");
        }
        assert!(gaussian_quantile(0.0).is_finite() && gaussian_quantile(1.0).is_finite());
    }

    /// The visible-slope CDF in f64, the textbook form (accurate to 1e-12 wherever it does
    /// not underflow, |x| <= 26).
    fn cdf_f64(x: f64, cos_t: f64, sin_t: f64) -> (f64, f64) {
        let c = 0.5 * cos_t * libm::erfc(-x) + 0.5 * sin_t * (-x * x).exp() * INV_SQRT_PI_F64;
        (c, (-x * x).exp() * (cos_t - x * sin_t) * INV_SQRT_PI_F64)
    }

    /// The sampled slope ([`slope_along`]: its starting guesses, target and inversion)
    /// solves `C(x) = u C(cot t)` in f64, over views in both hemispheres and u over (0, 1):
    /// the residual in CDF space (what biases a sampler) is within `4e-6 + 4 ulp x^2` of the
    /// target, relative (the f32 evaluation of C; in the tails
    /// `ln C = -x^2 + ln(B / 2)` rounds where it is formed, `x^2` and the sum, for `x` and
    /// for the top of the support), plus what rounding `x` itself to f32 moves C by,
    /// `p(x) 2 ulp (1 + |x|)`.
    #[test]
    fn slope_inversion_is_accurate() {
        let mut worst = 0.0f64;
        let mut checked = 0;
        for i in 0..400 {
            let t = std::f64::consts::PI * 0.995 * (i as f64 + 0.5) / 400.0;
            let (sin_t, cos_t) = (t.sin() as f32, t.cos() as f32);
            let cdf = SlopeCdf { cos_t, sin_t, cot_t: cos_t / sin_t };
            let (s64, c64) = (f64::from(sin_t), f64::from(cos_t));
            let hi = cdf.cot_t.min(10.0);
            let lo = hi.min(0.0) - 10.0;
            let area = cdf_f64(f64::from(hi), c64, s64).0;
            if !(area > 1e-300) || hi < -25.0 {
                continue;
            }
            for j in 0..200 {
                let u = ((j as f64 + 0.5) / 200.0).powi(3) as f32;
                let x = slope_along(&cdf, u).expect("visible");
                assert!(x >= lo && x <= hi, "t {t} u {u}: {x} outside [{lo}, {hi}]");
                let x64 = f64::from(x);
                let want = f64::from(u) * area;
                let (c, p) = cdf_f64(x64, c64, s64);
                let tol = (4e-6 + 4.0 * ULP * x64 * x64) * want + p * 2.0 * ULP * (1.0 + x64.abs());
                worst = worst.max((c - want).abs() / tol);
                checked += 1;
            }
        }
        assert!(checked > 50_000, "{checked}");
        assert!(worst <= 1.0, "worst residual {worst} of its tolerance");
    }

    /// Views the inversion cannot resolve in f32 still give finite upward normals: straight
    /// down and nearly so (cot t = -1e4), horizontal, straight up, grazing from above.
    #[test]
    fn extreme_views_give_finite_normals() {
        for w in [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(1e-4, 0.0, -1.0).normalize(),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1e-6).normalize(),
        ] {
            for (u1, u2) in [(0.0, 0.0), (0.5, 0.5), (1.0 - f32::EPSILON / 2.0, 0.999), (1e-7, 0.3)] {
                for a in [1e-4f32, 0.5, 4.0] {
                    let m = sample_visible(w, a, a, u1, u2);
                    assert!(m.is_finite() && m.z > 0.0 && (m.length() - 1.0).abs() < 1e-5, "{w} {a} {u1}: {m}");
                }
            }
        }
    }
}
