//! RGB to spectrum: the sigmoid-polynomial spectra of Jakob and Hanika ("A Low-Dimensional
//! Function Space for Efficient Spectral Upsampling", Eurographics 2019), the way pbrt-v4
//! lifts RGB values, generated here (not copied) by our own solver.
//!
//! A reflectance is `s(c0 l^2 + c1 l + c2)` with `l` the wavelength in nm and
//! `s(x) = 1/2 + x / (2 sqrt(1 + x^2))`, a smooth function in `(0, 1)`. For an RGB value,
//! the three coefficients are those whose spectrum, seen under the colour space's white
//! (D65 for sRGB) through the CIE 1931 observer, gives that RGB back (least squares in
//! CIELAB where it cannot be met exactly, at the rim of the gamut).
//!
//! The table: for each of the three channels that can be the largest, a cube of
//! `RES^3` coefficient triples over `(z, y, x)`, with `z` the largest channel (at nodes
//! `smoothstep(smoothstep(k / (RES - 1)))`, dense near 0 and 1) and `x`, `y` the two
//! others over it. Each cell is solved by Gauss-Newton, starting from its neighbour along
//! `z` (from a fifth of the way up, outwards), as the paper's optimiser does. A lookup
//! interpolates the coefficients trilinearly.

use super::data::{CIE_5NM, D65_5NM};
use rayon::prelude::*;

/// Nodes per axis of the table (pbrt-v4's resolution).
pub const RES: usize = 64;

/// Shortest and longest wavelength of the fit (nm).
const L0: f64 = 360.0;
const L1: f64 = 830.0;

/// Linear sRGB from CIE XYZ: the matrix of sRGB's primaries and pbrt-v4's D65 white,
/// `(0.9504707, 1, 1.0888285)`, what the film converts with.
pub const XYZ_TO_SRGB: [[f64; 3]; 3] =
    [[3.240_444, -1.537_134, -0.498_530], [-0.969_267, 1.876_012, 0.041_556], [0.055_644, -0.204_026, 1.057_227]];

/// CIE XYZ from linear sRGB as the Jakob-Hanika fit takes its targets (the optimiser's
/// own four-digit matrix, so that the fit solves the same problem as pbrt-v4's tables).
const FIT_SRGB_TO_XYZ: [[f64; 3]; 3] =
    [[0.412_453, 0.357_58, 0.180_423], [0.212_671, 0.715_16, 0.072_169], [0.019_334, 0.119_193, 0.950_227]];

/// The sigmoid `s(x) = 1/2 + x / (2 sqrt(1 + x^2))`, with its limits at infinity.
#[must_use]
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    if x.is_infinite() {
        return if x > 0.0 { 1.0 } else { 0.0 };
    }
    0.5 + x / (2.0 * (1.0 + x * x).sqrt())
}

/// A sigmoid-polynomial spectrum `s(c0 l^2 + c1 l + c2)`, `l` in nm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sigmoid(pub [f32; 3]);

impl Sigmoid {
    /// Its value at wavelength `l` (nm), in `[0, 1]`.
    #[must_use]
    #[inline]
    pub fn eval(&self, l: f32) -> f32 {
        let [a, b, c] = self.0;
        // Not `mul_add`: without FMA in the build's target features it is a library call
        // (4 % of a spectral render's time in `fmaf`).
        sigmoid((a * l + b) * l + c)
    }

    /// The grey `v` in `[0, 1]`: a constant spectrum.
    #[must_use]
    pub fn grey(v: f32) -> Self {
        let c = if v <= 0.0 {
            f32::NEG_INFINITY
        } else if v >= 1.0 {
            f32::INFINITY
        } else {
            (v - 0.5) / (v * (1.0 - v)).sqrt()
        };
        Self([0.0, 0.0, c])
    }
}

/// The coefficient tables of one RGB colour space (linear sRGB).
pub struct RgbToSpectrum {
    /// `z` nodes.
    scale: Vec<f32>,
    /// `[channel][z][y][x]` coefficient triples.
    coeffs: Vec<[f32; 3]>,
}

impl std::fmt::Debug for RgbToSpectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RgbToSpectrum({}^3)", self.scale.len())
    }
}

fn smoothstep(x: f64) -> f64 {
    x * x * (3.0 - 2.0 * x)
}

impl RgbToSpectrum {
    /// Solves the sRGB table (about a second on two cores at [`RES`]; [`super::Lift::srgb`]
    /// solves it once per process).
    #[must_use]
    pub fn srgb() -> Self {
        Self::solve(RES)
    }

    /// Solves a table of `res` nodes per axis (`res >= 2`).
    #[must_use]
    pub fn solve(res: usize) -> Self {
        debug_assert!(res >= 2);
        let fit = Fit::srgb();
        let scale: Vec<f64> = (0..res).map(|k| smoothstep(smoothstep(k as f64 / (res - 1) as f64))).collect();
        let start = res / 5;
        // One column (channel l, y node j, x node i) of z values at a time: each solve
        // starts from the previous node's coefficients.
        let columns: Vec<(usize, usize, usize)> =
            (0..3).flat_map(|l| (0..res).flat_map(move |j| (0..res).map(move |i| (l, j, i)))).collect();
        let solved: Vec<Vec<[f32; 3]>> = columns
            .par_iter()
            .map(|&(l, j, i)| {
                let (x, y) = (i as f64 / (res - 1) as f64, j as f64 / (res - 1) as f64);
                let mut out = vec![[0.0f32; 3]; res];
                let mut solve_at = |k: usize, c: &mut [f64; 3]| {
                    let z = scale[k];
                    let mut rgb = [0.0; 3];
                    rgb[l] = z;
                    rgb[(l + 1) % 3] = x * z;
                    rgb[(l + 2) % 3] = y * z;
                    // From the neighbour's coefficients; where that does not converge
                    // (a coarse table's steps are long), from the flat spectrum too,
                    // keeping the better.
                    let warm = fit.solve(rgb, c);
                    if warm > 1e-3 {
                        let mut cold = [0.0; 3];
                        if fit.solve(rgb, &mut cold) < warm {
                            *c = cold;
                        }
                    }
                    out[k] = to_nm(*c);
                };
                let mut c = [0.0; 3];
                for k in start..res {
                    solve_at(k, &mut c);
                }
                let mut c = [0.0; 3];
                for k in (0..start).rev() {
                    solve_at(k, &mut c);
                }
                out
            })
            .collect();
        let mut coeffs = vec![[0.0f32; 3]; 3 * res * res * res];
        for (&(l, j, i), col) in columns.iter().zip(&solved) {
            for (k, c) in col.iter().enumerate() {
                coeffs[((l * res + k) * res + j) * res + i] = *c;
            }
        }
        Self { scale: scale.iter().map(|&s| s as f32).collect(), coeffs }
    }

    /// The sigmoid spectrum of the linear sRGB reflectance `rgb` (each channel clamped to
    /// `[0, 1]`).
    #[must_use]
    pub fn lookup(&self, rgb: [f32; 3]) -> Sigmoid {
        let rgb = rgb.map(|v| if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) });
        if rgb[0] == rgb[1] && rgb[1] == rgb[2] {
            return Sigmoid::grey(rgb[0]);
        }
        let l = if rgb[0] > rgb[1] {
            if rgb[0] > rgb[2] { 0 } else { 2 }
        } else if rgb[1] > rgb[2] {
            1
        } else {
            2
        };
        let res = self.scale.len();
        let z = rgb[l];
        let n = (res - 1) as f32;
        let x = rgb[(l + 1) % 3] * n / z;
        let y = rgb[(l + 2) % 3] * n / z;
        let xi = (x as usize).min(res - 2);
        let yi = (y as usize).min(res - 2);
        let zi = self.scale.partition_point(|&s| s <= z).saturating_sub(1).min(res - 2);
        let (dx, dy) = (x - xi as f32, y - yi as f32);
        let dz = (z - self.scale[zi]) / (self.scale[zi + 1] - self.scale[zi]);
        let at = |k: usize, j: usize, i: usize| self.coeffs[((l * res + k) * res + j) * res + i];
        let mut c = [0.0f32; 3];
        for (m, cm) in c.iter_mut().enumerate() {
            let lerp = |t: f32, a: f32, b: f32| a + t * (b - a);
            let plane = |k: usize| {
                lerp(
                    dy,
                    lerp(dx, at(k, yi, xi)[m], at(k, yi, xi + 1)[m]),
                    lerp(dx, at(k, yi + 1, xi)[m], at(k, yi + 1, xi + 1)[m]),
                )
            };
            *cm = lerp(dz, plane(zi), plane(zi + 1));
        }
        Sigmoid(c)
    }
}

/// The coefficients of a polynomial in the normalised wavelength `t = (l - L0) / (L1 - L0)`
/// as one in `l` (nm).
fn to_nm(c: [f64; 3]) -> [f32; 3] {
    let d = L1 - L0;
    let (a, b, c0) = (c[0], c[1], c[2]);
    [(a / (d * d)) as f32, (b / d - 2.0 * a * L0 / (d * d)) as f32, (a * L0 * L0 / (d * d) - b * L0 / d + c0) as f32]
}

/// The fit's quadrature: at each node, the normalised wavelength and the XYZ weight of a
/// unit reflectance there under the white (summing to the white's XYZ, of Y = 1).
struct Fit {
    t: Vec<f64>,
    w: Vec<[f64; 3]>,
    white: [f64; 3],
}

/// CIELAB of `xyz` relative to `white`.
fn lab(xyz: [f64; 3], white: [f64; 3]) -> [f64; 3] {
    let f = |t: f64| {
        let d: f64 = 6.0 / 29.0;
        if t > d * d * d { t.cbrt() } else { t / (3.0 * d * d) + 4.0 / 29.0 }
    };
    let (fx, fy, fz) = (f(xyz[0] / white[0]), f(xyz[1] / white[1]), f(xyz[2] / white[2]));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

impl Fit {
    /// The 5 nm CIE observer under D65, by the trapezoid rule on the data's own nodes.
    /// (The paper's optimiser takes Simpson's 3/8 rule on the data linearly interpolated
    /// to a grid three times finer: the two tables' spectra differ by about 1e-4 in
    /// reflectance, and that one took 2.6x the time, 3.8 against 1.5 s for the 64^3
    /// table on two loaded cores.) The step cancels in the normalisation to Y = 1.
    fn srgb() -> Self {
        let n = CIE_5NM.len();
        let mut t = Vec::with_capacity(n);
        let mut w = Vec::with_capacity(n);
        for (i, (xyz, d65)) in CIE_5NM.iter().zip(D65_5NM.iter()).enumerate() {
            let weight = if i == 0 || i == n - 1 { 0.5 } else { 1.0 };
            t.push(i as f64 / (n - 1) as f64);
            w.push(xyz.map(|c| c * d65 * weight));
        }
        let y: f64 = w.iter().map(|v| v[1]).sum();
        for v in &mut w {
            *v = v.map(|c| c / y);
        }
        let white = w.iter().fold([0.0; 3], |a, v| [a[0] + v[0], a[1] + v[1], a[2] + v[2]]);
        Self { t, w, white }
    }

    /// The CIELAB of the spectrum of normalised coefficients `c`, and its derivatives by
    /// the coefficients (`[lab][coefficient]`), in one pass over the nodes.
    fn lab_and_jacobian(&self, c: &[f64; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
        let mut xyz = [0.0; 3];
        let mut d = [[0.0; 3]; 3];
        for (t, w) in self.t.iter().zip(&self.w) {
            let x = (c[0] * t + c[1]) * t + c[2];
            let q = 1.0 / (1.0 + x * x).sqrt();
            let s = 0.5 + 0.5 * x * q;
            let ds = 0.5 * q * q * q;
            let dp = [t * t, *t, 1.0];
            for k in 0..3 {
                xyz[k] += s * w[k];
                let g = ds * w[k];
                for m in 0..3 {
                    d[k][m] += g * dp[m];
                }
            }
        }
        let delta: f64 = 6.0 / 29.0;
        let (f, df): (Vec<f64>, Vec<f64>) = (0..3)
            .map(|k| {
                let r = xyz[k] / self.white[k];
                if r > delta * delta * delta {
                    (r.cbrt(), 1.0 / (3.0 * r.cbrt() * r.cbrt()) / self.white[k])
                } else {
                    (r / (3.0 * delta * delta) + 4.0 / 29.0, 1.0 / (3.0 * delta * delta) / self.white[k])
                }
            })
            .unzip();
        let lab = [116.0 * f[1] - 16.0, 500.0 * (f[0] - f[1]), 200.0 * (f[1] - f[2])];
        let row = |k: usize| -> [f64; 3] { std::array::from_fn(|m| df[k] * d[k][m]) };
        let (rx, ry, rz) = (row(0), row(1), row(2));
        let jac = [
            std::array::from_fn(|m| 116.0 * ry[m]),
            std::array::from_fn(|m| 500.0 * (rx[m] - ry[m])),
            std::array::from_fn(|m| 200.0 * (ry[m] - rz[m])),
        ];
        (lab, jac)
    }

    /// Gauss-Newton on the CIELAB difference to the sRGB colour `rgb`, from `c` (updated in
    /// place): at most 15 steps, until the squared residual is below 1e-6 or stops
    /// falling, the Jacobian analytic, the coefficients kept within 200 in magnitude. Returns the squared
    /// residual at the end.
    fn solve(&self, rgb: [f64; 3], c: &mut [f64; 3]) -> f64 {
        let target = lab(mul(&FIT_SRGB_TO_XYZ, rgb), self.white);
        let mut r2 = f64::INFINITY;
        for step in 0..=15 {
            let (v, jac) = self.lab_and_jacobian(c);
            let r = [v[0] - target[0], v[1] - target[1], v[2] - target[2]];
            let before = r2;
            r2 = r.iter().map(|x| x * x).sum::<f64>();
            // Met, out of steps, or stalled at the best the sigmoids can do (past the rim).
            if r2 < 1e-6 || step == 15 || r2 > 0.99 * before {
                break;
            }
            let Some(delta) = solve3(jac, r) else {
                break;
            };
            for k in 0..3 {
                c[k] -= delta[k];
            }
            let big = c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if big > 200.0 {
                for v in c.iter_mut() {
                    *v *= 200.0 / big;
                }
            }
        }
        r2
    }
}

/// `m x = b` by Cramer's rule; `None` when `m` is singular.
fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-15 || !d.is_finite() {
        return None;
    }
    Some(std::array::from_fn(|k| {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = b[r];
        }
        det(&mk) / d
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectral::data::CIE_1NM;

    /// The sRGB of a reflectance spectrum under D65, integrated independently of the fit:
    /// the 1 nm observer and D65 by the trapezoid rule.
    fn srgb_of(s: &Sigmoid) -> [f64; 3] {
        let d65 = crate::spectral::named("stdillum-D65").expect("D65");
        let mut xyz = [0.0; 3];
        let mut y = 0.0;
        for r in CIE_1NM.iter() {
            let l = r[0];
            let e = f64::from(d65.eval(l as f32));
            let v = f64::from(s.eval(l as f32));
            for k in 0..3 {
                xyz[k] += r[k + 1] * e * v;
            }
            y += r[2] * e;
        }
        mul(&XYZ_TO_SRGB, xyz.map(|v| v / y))
    }

    /// Lifted colours give their RGB back, through an integration the table never used,
    /// over the gamut's interior (the rim cannot always be met: the paper's figure 6).
    #[test]
    fn lifted_colours_give_their_rgb_back() {
        let table = crate::spectral::Lift::srgb().table;
        let mut worst = 0.0f64;
        for r in [0.02f32, 0.2, 0.5, 0.8, 0.95] {
            for g in [0.03f32, 0.3, 0.6, 0.9] {
                for b in [0.05f32, 0.4, 0.7] {
                    let s = table.lookup([r, g, b]);
                    let back = srgb_of(&s);
                    for (k, v) in [r, g, b].iter().enumerate() {
                        worst = worst.max((back[k] - f64::from(*v)).abs());
                    }
                }
            }
        }
        // Deterministic, not a Monte Carlo estimate: the bound covers the 5 nm fit read
        // through the 1 nm observer and the table's trilinear interpolation (measured
        // worst on this grid: 5.5e-4).
        assert!(worst < 2e-3, "worst channel error {worst}");
    }

    /// Greys are flat and exact.
    #[test]
    fn greys_are_flat() {
        let table = RgbToSpectrum::solve(4);
        for v in [0.0f32, 0.18, 0.5, 1.0] {
            let s = table.lookup([v; 3]);
            for l in [380.0f32, 550.0, 700.0] {
                assert!((s.eval(l) - v).abs() < 1e-6);
            }
        }
    }
}
