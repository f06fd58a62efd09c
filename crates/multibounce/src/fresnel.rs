//! Fresnel reflectance of conductors, per RGB channel.
//!
//! | variant | parameters | meaning |
//! |---------|------------|---------|
//! | `One` | | `F = 1`: the white-furnace material |
//! | `Schlick` | `f0: Rgb` | `F0 + (1 - F0)(1 - cos)^5` |
//! | `Conductor` | `eta, k: Rgb` | exact unpolarised Fresnel of a conductor with complex IOR `eta + i k` (outside medium: vacuum) |
//!
//! Named presets (see [`Fresnel::preset`]) give `eta` and `k` at 650, 550 and 450 nm (the
//! R, G, B channels), read from published measurements: Johnson and Christy, Phys. Rev. B
//! 6, 4370 (1972) for Au, Ag, Cu; Johnson and Christy, Phys. Rev. B 9, 5056 (1974) for
//! Cr, Fe, Ti, Ni; Rakic et al., Appl. Opt. 37, 5271 (1998) for Al. They are point samples
//! at three wavelengths, rounded to two or three digits (Au, Ag, Cu, Al to a few percent;
//! the transition metals Cr, Fe, Ti, Ni less certainly, about ten percent), not integrals
//! over the sRGB primaries: for colour-critical work pass measured values with
//! `conductor:ETA:K`, or integrate the tables in a spectral renderer.

use crate::error::ParamError;
use crate::spectrum::Rgb;
use glam::Vec3A;

/// Measured metals: `(name, eta RGB, k RGB)`.
#[allow(clippy::approx_constant)] // Cr k = 3.14 is a measurement, not pi
pub const PRESETS: [(&str, [f32; 3], [f32; 3]); 8] = [
    ("Au", [0.15, 0.43, 1.38], [3.60, 2.46, 1.91]),
    ("Ag", [0.05, 0.06, 0.04], [4.48, 3.59, 2.66]),
    ("Cu", [0.21, 1.00, 1.24], [3.67, 2.58, 2.40]),
    ("Al", [1.47, 0.96, 0.62], [7.79, 6.69, 5.47]),
    ("Cr", [3.11, 3.18, 2.32], [3.33, 3.33, 3.14]),
    ("Fe", [2.87, 2.88, 2.56], [3.36, 3.05, 2.88]),
    ("Ti", [2.16, 1.89, 1.68], [2.93, 2.70, 2.45]),
    ("Ni", [1.98, 1.77, 1.65], [3.74, 3.30, 2.80]),
];

/// The Fresnel term of a conductor vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fresnel {
    /// `F = 1` (the white furnace).
    One,
    /// Schlick's approximation with normal-incidence reflectance `f0` in `[0, 1]`.
    Schlick { f0: Rgb },
    /// Exact conductor Fresnel for the complex IOR `eta + i k`.
    Conductor { eta: Rgb, k: Rgb },
    /// A dielectric interface of relative index `eta` (inside, the `-z` side, over outside):
    /// the models that have a dielectric version (`single`, `heitz2016`) reflect and
    /// transmit; `eval` is the reflectance seen from outside.
    Dielectric { eta: f32 },
}

impl Fresnel {
    /// A validated Schlick term: every channel of `f0` finite and in `[0, 1]`.
    pub fn schlick(f0: Rgb) -> Result<Self, ParamError> {
        if !f0.to_array().iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)) {
            return Err(ParamError::OutOfRange {
                name: "Schlick F0",
                value: f0.max_element() as f64,
                accepted: "three finite reflectances in [0, 1]",
            });
        }
        Ok(Self::Schlick { f0 })
    }

    /// A validated conductor: `eta > 0` and `k >= 0`, finite, per channel.
    pub fn conductor(eta: Rgb, k: Rgb) -> Result<Self, ParamError> {
        if !eta.to_array().iter().all(|c| c.is_finite() && *c > 0.0 && *c < 1e3) {
            return Err(ParamError::OutOfRange {
                name: "conductor eta",
                value: eta.min_element() as f64,
                accepted: "three finite values in (0, 1000)",
            });
        }
        if !k.to_array().iter().all(|c| c.is_finite() && *c >= 0.0 && *c < 1e3) {
            return Err(ParamError::OutOfRange {
                name: "conductor k",
                value: k.min_element() as f64,
                accepted: "three finite values in [0, 1000)",
            });
        }
        Ok(Self::Conductor { eta, k })
    }

    /// A named measured metal (case-insensitive): Au, Ag, Cu, Al, Cr, Fe, Ti, Ni.
    pub fn preset(name: &str) -> Result<Self, ParamError> {
        PRESETS
            .iter()
            .find(|(n, _, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, eta, k)| Self::Conductor { eta: Rgb::from_array(*eta), k: Rgb::from_array(*k) })
            .ok_or_else(|| ParamError::Unknown {
                what: "Fresnel preset",
                value: crate::error::cut(name),
                accepted: "one, Au, Ag, Cu, Al, Cr, Fe, Ti, Ni, schlick:R,G,B, conductor:ETA_R,ETA_G,ETA_B:K_R,K_G,K_B, dielectric:ETA",
            })
    }

    /// A validated dielectric: `eta` finite, in `[1/4, 4]` and not within 1e-4 of 1 (an
    /// index-matched interface has no microsurface to scatter from).
    pub fn dielectric(eta: f32) -> Result<Self, ParamError> {
        if !(eta.is_finite() && (0.25..=4.0).contains(&eta) && (eta - 1.0).abs() > 1e-4) {
            return Err(ParamError::OutOfRange {
                name: "dielectric eta",
                value: f64::from(eta),
                accepted: "a relative index in [0.25, 4], not 1",
            });
        }
        Ok(Self::Dielectric { eta })
    }

    /// Reflectance for the cosine between the travel direction and the microfacet normal
    /// (`cos` in `[0, 1]`; it is clamped).
    #[must_use]
    #[inline]
    pub fn eval(&self, cos: f32) -> Rgb {
        let c = cos.clamp(0.0, 1.0);
        match *self {
            Self::One => Rgb::ONE,
            Self::Schlick { f0 } => {
                let t = (1.0 - c).powi(5);
                f0 + (Rgb::ONE - f0) * t
            }
            Self::Conductor { eta, k } => conductor(c, eta, k),
            Self::Dielectric { eta } => Rgb::splat(crate::materials::dielectric_fresnel(c, 1.0 / eta).0),
        }
    }

    /// [`Fresnel::eval`] from the squared cosine `c2` (clamped to `[0, 1]`): the vertex
    /// terms know `c^2` before `c`, and the conductor needs `c` only late, so its square
    /// root runs beside the rest.
    #[must_use]
    #[inline]
    pub fn eval_cos2(&self, c2: f32) -> Rgb {
        let c2 = c2.clamp(0.0, 1.0);
        match *self {
            Self::Conductor { eta, k } => conductor_parts(c2.sqrt(), c2, 1.0 - c2, eta, k),
            _ => self.eval(c2.sqrt()),
        }
    }

    /// Normal-incidence reflectance `F(1)`.
    #[must_use]
    pub fn f0(&self) -> Rgb {
        self.eval(1.0)
    }
}

/// Unpolarised reflectance of a conductor `n = eta + i k` seen from vacuum at incidence
/// cosine `c`, for the three channels at once. With `n^2 - sin^2 = (a + i b)^2` and
/// `t = |n^2 - sin^2| = a^2 + b^2`:
/// `Rs = (t + c^2 - 2 a c) / (t + c^2 + 2 a c)` and
/// `Rp = Rs (t c^2 - 2 a c s^2 + s^4) / (t c^2 + 2 a c s^2 + s^4)` (Born and Wolf,
/// Principles of Optics, section 14.2, multiplied through by `c^2` so that grazing
/// incidence needs no division by `c`). Only `a` is needed; it is taken as
/// `sqrt((t + re) / 2)` where `re >= 0` and as `(im / 2) / sqrt((t - re) / 2)` where
/// `re < 0`, so that neither form cancels; the second form's division is folded into the
/// final one (one division in all, none between the square roots and the end). In f32 lanes: within 2e-6 of the f64
/// evaluation [`conductor_f64`] for every preset and absorbing material (tested; up to 2e-3
/// for a non-absorbing `eta <= 1` at its critical angle, where `sqrt(re)` is ill-conditioned).
#[inline]
fn conductor(c: f32, eta: Rgb, k: Rgb) -> Rgb {
    conductor_parts(c, c * c, (1.0 - c) * (1.0 + c), eta, k)
}

/// [`conductor`] from `c`, `c2 = c^2` and `s2 = 1 - c^2`. Written for a short dependency
/// chain from `c2` (every vertex term waits on it): `re = (eta^2 - k^2 - 1) + c^2` (the
/// bracket does not depend on the angle), and the square roots of `(t -+ re) / 2` taken as
/// `sqrt(t -+ re) / sqrt 2` with the `1 / sqrt 2` folded into the factors beside them.
#[inline]
fn conductor_parts(c: f32, c2: f32, s2: f32, eta: Rgb, k: Rgb) -> Rgb {
    let (eta, k) = (Vec3A::from(eta.as_vec3()), Vec3A::from(k.as_vec3()));
    let re = (eta * eta - k * k - Vec3A::ONE) + Vec3A::splat(c2);
    let im = 2.0 * eta * k;
    let t = sqrt3(re * re + im * im);
    // sqrt 2 a = sqrt(t + re) and sqrt 2 b = sqrt(t - re) (t >= |re| up to rounding).
    let a_plus = sqrt3((t + re).max(Vec3A::ZERO));
    let b_minus = sqrt3((t - re).max(Vec3A::ZERO));
    // 2 a c as a fraction n / q: sqrt 2 c a_plus / 1 where re >= 0, sqrt 2 c im / b_minus
    // where re < 0 (a = im / (2 b) there; b > 0 whenever re < 0), so that no division
    // waits for a.
    let plus = re.cmpge(Vec3A::ZERO);
    let sqrt2_c = std::f32::consts::SQRT_2 * c;
    let n = Vec3A::select(plus, sqrt2_c * a_plus, sqrt2_c * im);
    let q = Vec3A::select(plus, Vec3A::ONE, b_minus);
    // rs = A / B with A, B = P -+ 2 a c, P = t + c^2; rp = rs C / E with C, E = R -+ 2 a c s^2,
    // R = t c^2 + s^4; so (rs + rp) / 2 = A R / (B E), and with every factor times q:
    // (P q - n) R q / ((P q + n) (R q + n s^2)): one division.
    let (pq, rr) = ((t + Vec3A::splat(c2)) * q, t * c2 + Vec3A::splat(s2 * s2));
    let rq = rr * q;
    let r = (pq - n) * rq / ((pq + n) * (rq + n * s2));
    // 0 / 0 only at grazing incidence with t = 0 (eta = 1, k = 0), where F = 1.
    Rgb::from_vec3(clamp_unit_nan_one(r).into())
}

/// `clamp(r, 0, 1)` lane-wise with NaN lanes set to 1: on x86-64 two instructions, since
/// `minps(r, 1)` returns its second operand where `r` is NaN.
#[inline]
fn clamp_unit_nan_one(r: Vec3A) -> Vec3A {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_max_ps, _mm_min_ps};
        // SAFETY: SSE is part of the x86-64 baseline, so the instructions always exist.
        Vec3A::from(unsafe { _mm_max_ps(_mm_min_ps(r.into(), Vec3A::ONE.into()), Vec3A::ZERO.into()) })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Vec3A::select(r.is_nan_mask(), Vec3A::ONE, r).clamp(Vec3A::ZERO, Vec3A::ONE)
    }
}

/// Lane-wise square root: one SSE instruction on x86-64 (glam's `Vec3A::sqrt` takes three
/// scalar ones), three scalar ones elsewhere.
#[inline]
fn sqrt3(v: Vec3A) -> Vec3A {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE is part of the x86-64 baseline, so the instruction always exists.
        Vec3A::from(unsafe { std::arch::x86_64::_mm_sqrt_ps(v.into()) })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        v.map(f32::sqrt)
    }
}

/// The same reflectance in f64 per channel, written as the textbook formula: the reference
/// the f32 lanes are tested against.
#[must_use]
pub fn conductor_f64(c: f32, eta: f32, k: f32) -> f32 {
    let c = c.clamp(0.0, 1.0) as f64;
    let (eta, k) = (eta as f64, k as f64);
    let s2 = 1.0 - c * c;
    // (a + i b)^2 = eta^2 - k^2 - s2 + 2 i eta k.
    let re = eta * eta - k * k - s2;
    let im = 2.0 * eta * k;
    let modulus = (re * re + im * im).sqrt();
    let a = (0.5 * (modulus + re)).max(0.0).sqrt();
    let b = (0.5 * (modulus - re)).max(0.0).sqrt();
    let rs = ((c - a).powi(2) + b * b) / ((c + a).powi(2) + b * b);
    if c <= 0.0 {
        return 1.0;
    }
    let st = s2 / c;
    let rp = rs * ((a - st).powi(2) + b * b) / ((a + st).powi(2) + b * b);
    (0.5 * (rs + rp)).clamp(0.0, 1.0) as f32
}

impl std::str::FromStr for Fresnel {
    type Err = ParamError;
    /// `one`, a preset name, `schlick:R,G,B`, `conductor:ETA_R,ETA_G,ETA_B:K_R,K_G,K_B` or
    /// `dielectric:ETA`.
    fn from_str(s: &str) -> Result<Self, ParamError> {
        let s = s.trim();
        if let Some(rest) = s.strip_prefix("dielectric:") {
            let eta = rest.trim().parse::<f32>().map_err(|_| ParamError::Malformed {
                what: "Fresnel",
                value: crate::error::cut(s),
                expected: "dielectric:ETA, e.g. dielectric:1.5",
            })?;
            return Self::dielectric(eta);
        }
        if s.eq_ignore_ascii_case("one") {
            return Ok(Self::One);
        }
        if let Some(rest) = s.strip_prefix("schlick:") {
            return Self::schlick(parse_rgb(rest, "schlick:R,G,B")?);
        }
        if let Some(rest) = s.strip_prefix("conductor:") {
            let expected = "conductor:ETA_R,ETA_G,ETA_B:K_R,K_G,K_B";
            let (eta, k) = rest.split_once(':').ok_or_else(|| ParamError::Malformed {
                what: "Fresnel",
                value: crate::error::cut(s),
                expected,
            })?;
            return Self::conductor(parse_rgb(eta, expected)?, parse_rgb(k, expected)?);
        }
        Self::preset(s)
    }
}

/// Parses `R,G,B` (or a single value for all three channels).
pub fn parse_rgb(s: &str, expected: &'static str) -> Result<Rgb, ParamError> {
    let bad = || ParamError::Malformed { what: "RGB triple", value: crate::error::cut(s), expected };
    let v: Vec<f32> = s.split(',').map(|t| t.trim().parse::<f32>().map_err(|_| bad())).collect::<Result<_, _>>()?;
    match v.as_slice() {
        [g] => Ok(Rgb::splat(*g)),
        [r, g, b] => Ok(Rgb::new(*r, *g, *b)),
        _ => Err(bad()),
    }
}

impl std::fmt::Display for Fresnel {
    /// The command-line spelling: `one`, a preset name, `schlick:...`, `conductor:...` or
    /// `dielectric:...`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::One => write!(f, "one"),
            Self::Schlick { f0 } => write!(f, "schlick:{},{},{}", f0.x, f0.y, f0.z),
            Self::Conductor { eta, k } => {
                if let Some((name, _, _)) =
                    PRESETS.iter().find(|(_, e, kk)| Rgb::from_array(*e) == *eta && Rgb::from_array(*kk) == *k)
                {
                    return write!(f, "{name}");
                }
                write!(f, "conductor:{},{},{}:{},{},{}", eta.x, eta.y, eta.z, k.x, k.y, k.z)
            }
            Self::Dielectric { eta } => write!(f, "dielectric:{eta}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 lanes against the f64 textbook formula, every preset and a sweep of
    /// materials (dielectric-like k = 0, k >> eta, eta near 1, large eta), 2001 cosines.
    #[test]
    fn f32_conductor_matches_f64_formula() {
        let mut materials: Vec<(f32, f32)> =
            PRESETS.iter().flat_map(|(_, e, k)| (0..3).map(|i| (e[i], k[i]))).collect();
        for eta in [0.01f32, 0.2, 0.99, 1.0, 1.5, 3.0, 20.0, 999.0] {
            for k in [0.0f32, 1e-3, 0.5, 1.0, 4.0, 10.0, 999.0] {
                materials.push((eta, k));
            }
        }
        let mut worst = 0.0f32;
        for (eta, k) in materials {
            let f = Fresnel::conductor(Rgb::splat(eta), Rgb::splat(k)).unwrap();
            for i in 0..=2000 {
                let c = i as f32 / 2000.0;
                let (got, want) = (f.eval(c).x, conductor_f64(c, eta, k));
                assert!(got.is_finite(), "eta {eta} k {k} cos {c}: {got}");
                // The same from the squared cosine (the vertex terms' form).
                let from_c2 = f.eval_cos2(c * c).x;
                let tol = if k < 0.1 && eta <= 1.0 { 5e-3 } else { 2e-6 };
                assert!((from_c2 - want).abs() < tol, "eta {eta} k {k} cos^2 {}: {from_c2} vs {want}", c * c);
                worst = worst.max((got - want).abs());
                // Without absorption and with eta <= 1 (not a metal) a = sqrt(re) is
                // ill-conditioned where re = eta^2 - sin^2 crosses 0 (the critical
                // angle; grazing for eta = 1): f32 rounding of eta^2 alone moves the
                // result by up to 2e-3 there.
                let tol = if k < 0.1 && eta <= 1.0 { 5e-3 } else { 2e-6 };
                assert!((got - want).abs() < tol, "eta {eta} k {k} cos {c}: f32 {got} vs f64 {want}");
            }
        }
        assert!(worst > 0.0, "the comparison compared nothing");
    }
}
