//! Smith microfacet distributions (GGX and Beckmann, anisotropic) in the local shading frame.
//!
//! Conventions (MODEL.md section 2): the macro normal is +z, `alpha_x` acts along x.
//! [`Microfacet::lambda`] is the *signed* Smith Lambda of a travel direction: the usual
//! `Lambda(w) >= 0` for upward `w`, and `-1 - Lambda(-w)` for downward `w`, so that
//! `|Lambda(d)|` is the extinction rate of travel direction `d` per unit optical depth.

mod beckmann;
mod ggx;

use crate::error::ParamError;
use glam::Vec3;

/// Smallest and largest accepted roughness. Below 1e-4 the lobe is narrower than f32 can
/// resolve in direction space; above 4 the microsurface is a forest of spikes no measured
/// material has.
pub const ALPHA_RANGE: (f32, f32) = (1e-4, 4.0);

/// Which normal distribution function the microsurface has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Distribution {
    /// Trowbridge-Reitz / GGX: long tails, the default of most renderers.
    Ggx,
    /// Beckmann: Gaussian slopes.
    Beckmann,
}

impl Distribution {
    /// The lower-case name used on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Ggx => "ggx",
            Self::Beckmann => "beckmann",
        }
    }
}

impl std::str::FromStr for Distribution {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        match s.to_ascii_lowercase().as_str() {
            "ggx" | "trowbridge-reitz" => Ok(Self::Ggx),
            "beckmann" => Ok(Self::Beckmann),
            _ => Err(ParamError::Unknown {
                what: "distribution",
                value: crate::error::cut(s),
                accepted: "ggx, beckmann",
            }),
        }
    }
}

/// An anisotropic Smith microsurface: a distribution and its two roughnesses.
///
/// | parameter | meaning | range |
/// |-----------|---------|-------|
/// | `distribution` | GGX or Beckmann | |
/// | `alpha_x` | roughness along x (slope RMS / sqrt 2) | [`ALPHA_RANGE`] |
/// | `alpha_y` | roughness along y | [`ALPHA_RANGE`] |
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    distribution: Distribution,
    alpha_x: f32,
    alpha_y: f32,
}

impl Microfacet {
    /// A validated microsurface. Errors name the bad roughness and the accepted range.
    pub fn new(distribution: Distribution, alpha_x: f32, alpha_y: f32) -> Result<Self, ParamError> {
        for (name, a) in [("alpha_x", alpha_x), ("alpha_y", alpha_y)] {
            if !(a.is_finite() && a >= ALPHA_RANGE.0 && a <= ALPHA_RANGE.1) {
                return Err(ParamError::OutOfRange {
                    name,
                    value: a as f64,
                    accepted: "a finite roughness in [1e-4, 4]",
                });
            }
        }
        Ok(Self { distribution, alpha_x, alpha_y })
    }

    /// An isotropic microsurface (`alpha_x = alpha_y = alpha`).
    pub fn isotropic(distribution: Distribution, alpha: f32) -> Result<Self, ParamError> {
        Self::new(distribution, alpha, alpha)
    }

    /// The distribution kind.
    #[must_use]
    pub fn distribution(&self) -> Distribution {
        self.distribution
    }

    /// Roughness along x and y.
    #[must_use]
    pub fn alpha(&self) -> (f32, f32) {
        (self.alpha_x, self.alpha_y)
    }

    /// Normal distribution `D(m)` per unit solid angle of `m` (`int D(m) m.z dm = 1`).
    /// Zero for `m.z <= 0`. `m` must be normalized: [`Microfacet::d_half`] with `h.h = 1`.
    #[must_use]
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        self.d_half(m, 1.0)
    }

    /// [`Microfacet::d`] in f64 for a normalized f64 `m`: where `m` is computed in f64 (the
    /// dielectrics' generalized half vector), the f32 rounding of `m` alone would cost
    /// Beckmann's tails their last digits (its exponent `tan^2 / alpha^2` amplifies the
    /// relative error of `m` by itself).
    #[must_use]
    pub fn d_f64(&self, m: glam::DVec3) -> f64 {
        if m.z <= 0.0 {
            return 0.0;
        }
        let (ax, ay) = (f64::from(self.alpha_x), f64::from(self.alpha_y));
        let (x, y, z2) = (m.x / ax, m.y / ay, m.z * m.z);
        let pi = std::f64::consts::PI;
        match self.distribution {
            Distribution::Ggx => {
                let t = x * x + y * y + z2;
                1.0 / (pi * ax * ay * t * t)
            }
            Distribution::Beckmann => (-(x * x + y * y) / z2).exp() / (pi * ax * ay * z2 * z2),
        }
    }

    /// `D(h / |h|)` for an unnormalised `h` and its squared length `hh = h.h > 0` (the half
    /// vector `wo - d` as it comes): no square root or division to normalise it first. Zero
    /// for `h.z <= 0`.
    #[must_use]
    #[inline]
    pub fn d_half(&self, h: Vec3, hh: f32) -> f32 {
        if h.z <= 0.0 {
            return 0.0;
        }
        let (ax, ay) = (self.alpha_x, self.alpha_y);
        match self.distribution {
            Distribution::Ggx => ggx::d_half(h, hh, ax, ay),
            Distribution::Beckmann => beckmann::d_half(h, hh, ax, ay),
        }
    }

    /// The unsigned Smith Lambda of the line through `w`, that is `Lambda(w)` for the
    /// upward member of `{w, -w}`. Infinite for horizontal `w`.
    #[must_use]
    #[inline]
    pub fn lambda_unsigned(&self, w: Vec3) -> f32 {
        let r2 = self.projected_r2(w);
        match self.distribution {
            Distribution::Ggx => ggx::lambda(r2, w.z.abs()),
            Distribution::Beckmann => beckmann::lambda(r2, w.z * w.z),
        }
    }

    /// `ax^2 x^2 + ay^2 y^2`: the projected roughness squared times `tan^2(theta) z^2`.
    #[inline(always)]
    fn projected_r2(&self, w: Vec3) -> f32 {
        let (ax, ay) = (self.alpha_x, self.alpha_y);
        (ax * w.x) * (ax * w.x) + (ay * w.y) * (ay * w.y)
    }

    /// `|(ax w.x, ay w.y, w.z)|`, the length of the stretched direction: GGX's
    /// `1 + 2 Lambda(w)` times `|w.z|` (the closed forms of `single`).
    #[must_use]
    #[inline(always)]
    pub fn stretched_length(&self, w: Vec3) -> f32 {
        (self.projected_r2(w) + w.z * w.z).sqrt()
    }

    /// Signed Smith Lambda of the travel direction `w` (MODEL.md section 2): `>= 0` for
    /// `w.z > 0`, `<= -1` for `w.z < 0`. `w` must be normalized.
    #[must_use]
    #[inline]
    pub fn lambda(&self, w: Vec3) -> f32 {
        let l = self.lambda_unsigned(w);
        if w.z > 0.0 { l } else { -1.0 - l }
    }

    /// Smith masking `G1(w) = 1 / (1 + Lambda(w))` for upward `w` (0 below the horizon).
    #[must_use]
    #[inline]
    pub fn g1(&self, w: Vec3) -> f32 {
        if w.z <= 0.0 {
            return 0.0;
        }
        1.0 / (1.0 + self.lambda_unsigned(w))
    }

    /// Height-correlated masking-shadowing `G2 = 1 / (1 + Lambda(wi) + Lambda(wo))` for
    /// upward `wi`, `wo` (0 otherwise).
    #[must_use]
    #[inline]
    pub fn g2(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        1.0 / (1.0 + self.lambda_unsigned(wi) + self.lambda_unsigned(wo))
    }

    /// Projected area of the microfacets visible from the view direction `w`, in either
    /// hemisphere: `sigma(w) = |w.z| |Lambda(-w)|`.
    #[must_use]
    #[inline]
    pub fn projected_area(&self, w: Vec3) -> f32 {
        w.z.abs() * self.lambda(-w).abs()
    }

    /// Density of visible normals `D_w(m) = max(0, w.m) D(m) / sigma(w)` for a view `w` in
    /// either hemisphere, per unit solid angle of `m`.
    #[must_use]
    pub fn pdf_visible(&self, w: Vec3, m: Vec3) -> f32 {
        let cos = w.dot(m);
        if cos <= 0.0 {
            return 0.0;
        }
        let sigma = self.projected_area(w);
        if !(sigma > 0.0) {
            return 0.0;
        }
        cos * self.d(m) / sigma
    }

    /// Samples a visible normal `m ~ D_w(m)` for a view `w` in *either* hemisphere (the
    /// walk needs views below the horizon). `u1, u2` are uniform in `[0, 1)`; `w` must be
    /// normalized. The result has `m.z > 0` (it may be a fallback `+z` where the visible
    /// area underflows, which only happens where `sigma(w)` is zero in f32).
    #[must_use]
    #[inline]
    pub fn sample_visible(&self, w: Vec3, u1: f32, u2: f32) -> Vec3 {
        let (ax, ay) = (self.alpha_x, self.alpha_y);
        match self.distribution {
            Distribution::Ggx => ggx::sample_visible(w, ax, ay, u1, u2),
            Distribution::Beckmann => beckmann::sample_visible(w, ax, ay, u1, u2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `D` in f64 from the normal `h / |h|`, written as the textbook formulas, and its
    /// condition number: Beckmann's `exp(-E)` has relative error `E` times that of `E`.
    fn d_f64(mf: &Microfacet, h: Vec3) -> (f64, f64) {
        let (ax, ay) = (f64::from(mf.alpha_x), f64::from(mf.alpha_y));
        let n = f64::from(h.length());
        let (x, y, z) = (f64::from(h.x) / n, f64::from(h.y) / n, f64::from(h.z) / n);
        let slopes = (x / ax).powi(2) + (y / ay).powi(2);
        match mf.distribution {
            Distribution::Ggx => (1.0 / (std::f64::consts::PI * ax * ay * (slopes + z * z).powi(2)), 1.0),
            Distribution::Beckmann => {
                let e = slopes / (z * z);
                ((-e).exp() / (std::f64::consts::PI * ax * ay * z.powi(4)), 1.0 + e)
            }
        }
    }

    /// `d_half` (no normalisation) against D in f64 at the normalised vector, for half
    /// vectors of length 2 down to 1e-6 (as `wo - d` gets for a `d` close to `wo`), GGX and
    /// Beckmann at the ends of the roughness range and anisotropic: within 1e-5 relative
    /// (times the condition number of Beckmann's exponential).
    #[test]
    fn d_of_an_unnormalised_half_vector_is_d() {
        let mut rng = crate::sampling::stream(5, 0);
        let mut checked = 0;
        for distribution in [Distribution::Ggx, Distribution::Beckmann] {
            for (ax, ay) in [(1e-3, 1e-3), (0.05, 0.05), (0.5, 0.5), (0.2, 0.9), (4.0, 4.0)] {
                let mf = Microfacet::new(distribution, ax, ay).unwrap();
                for _ in 0..2000 {
                    let mut u = || crate::sampling::uniform(&mut rng);
                    let m = crate::direction_deg(89.0 * u(), 360.0 * u());
                    let h = m * 10f32.powf(-6.0 * u()) * 2.0;
                    let ((want, condition), got) = (d_f64(&mf, h), f64::from(mf.d_half(h, h.length_squared())));
                    if !(1e-30..=1e30).contains(&want) {
                        continue; // under- or overflows f32 either way
                    }
                    let tol = 1e-5 * condition * want;
                    assert!((got - want).abs() <= tol, "{distribution:?} {ax} {ay} h {h}: {got} vs {want}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 15_000, "{checked}");
        assert_eq!(Microfacet::isotropic(Distribution::Ggx, 0.5).unwrap().d_half(-Vec3::Z, 1.0), 0.0);
    }
}
