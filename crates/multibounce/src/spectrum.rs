//! RGB spectra: three f32 channels, linear (x = R, y = G, z = B), a type of their own so
//! that a colour is never taken for a direction.

use glam::Vec3;
use std::ops::{Add, AddAssign, Deref, DerefMut, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A linear RGB triple (reflectance, radiance or BRDF value per channel). It reads like a
/// `glam::Vec3` (`c.x`, `c.max_element()`: it derefs to one, for reading), but it is
/// another type: arithmetic on colours gives colours, and a colour is passed where a
/// direction is expected only through an explicit [`Rgb::as_vec3`].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(transparent)]
pub struct Rgb(Vec3);

impl Rgb {
    pub const ZERO: Self = Self(Vec3::ZERO);
    pub const ONE: Self = Self(Vec3::ONE);

    /// The colour `(r, g, b)`.
    #[must_use]
    #[inline]
    pub const fn new(r: f32, g: f32, b: f32) -> Self {
        Self(Vec3::new(r, g, b))
    }

    /// The grey `(v, v, v)`.
    #[must_use]
    #[inline]
    pub const fn splat(v: f32) -> Self {
        Self(Vec3::splat(v))
    }

    /// From `[r, g, b]`.
    #[must_use]
    #[inline]
    pub const fn from_array(a: [f32; 3]) -> Self {
        Self(Vec3::from_array(a))
    }

    /// The channels as a vector, for arithmetic that mixes colours with geometry on
    /// purpose (tables, plots).
    #[must_use]
    #[inline]
    pub const fn as_vec3(self) -> Vec3 {
        self.0
    }

    /// The colour of a vector's components.
    #[must_use]
    #[inline]
    pub const fn from_vec3(v: Vec3) -> Self {
        Self(v)
    }

    /// Channel-wise minimum.
    #[must_use]
    #[inline]
    pub fn min(self, o: Self) -> Self {
        Self(self.0.min(o.0))
    }

    /// Channel-wise maximum.
    #[must_use]
    #[inline]
    pub fn max(self, o: Self) -> Self {
        Self(self.0.max(o.0))
    }

    /// Each channel clamped to `[lo, hi]`.
    #[must_use]
    #[inline]
    pub fn clamp(self, lo: Self, hi: Self) -> Self {
        Self(self.0.clamp(lo.0, hi.0))
    }

    /// Channel-wise absolute value.
    #[must_use]
    #[inline]
    pub fn abs(self) -> Self {
        Self(self.0.abs())
    }

    /// Channel-wise `e^c`.
    #[must_use]
    #[inline]
    pub fn exp(self) -> Self {
        Self(self.0.exp())
    }

    /// Channel-wise power.
    #[must_use]
    #[inline]
    pub fn powf(self, n: f32) -> Self {
        Self(self.0.powf(n))
    }

    /// Channel-wise square root.
    #[must_use]
    #[inline]
    pub fn sqrt(self) -> Self {
        Self(Vec3::new(self.0.x.sqrt(), self.0.y.sqrt(), self.0.z.sqrt()))
    }

    /// Channel-wise reciprocal.
    #[must_use]
    #[inline]
    pub fn recip(self) -> Self {
        Self(self.0.recip())
    }

    /// Each channel mapped by `f`.
    #[must_use]
    #[inline]
    pub fn map(self, f: impl Fn(f32) -> f32) -> Self {
        Self(self.0.map(f))
    }
}

impl Deref for Rgb {
    type Target = Vec3;
    #[inline]
    fn deref(&self) -> &Vec3 {
        &self.0
    }
}

impl DerefMut for Rgb {
    #[inline]
    fn deref_mut(&mut self) -> &mut Vec3 {
        &mut self.0
    }
}

impl std::fmt::Display for Rgb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Display::fmt(&self.0, f)
    }
}

macro_rules! ops {
    ($($tr:ident $f:ident $atr:ident $af:ident),*) => {$(
        impl $tr for Rgb {
            type Output = Self;
            #[inline]
            fn $f(self, o: Self) -> Self {
                Self(self.0.$f(o.0))
            }
        }
        impl $tr<f32> for Rgb {
            type Output = Self;
            #[inline]
            fn $f(self, o: f32) -> Self {
                Self(self.0.$f(o))
            }
        }
        impl $tr<Rgb> for f32 {
            type Output = Rgb;
            #[inline]
            fn $f(self, o: Rgb) -> Rgb {
                Rgb(self.$f(o.0))
            }
        }
        impl $atr for Rgb {
            #[inline]
            fn $af(&mut self, o: Self) {
                self.0.$af(o.0);
            }
        }
        impl $atr<f32> for Rgb {
            #[inline]
            fn $af(&mut self, o: f32) {
                self.0.$af(o);
            }
        }
    )*};
}

ops!(Add add AddAssign add_assign, Sub sub SubAssign sub_assign, Mul mul MulAssign mul_assign, Div div DivAssign div_assign);

impl Neg for Rgb {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self(-self.0)
    }
}

impl std::iter::Sum for Rgb {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::ZERO, Add::add)
    }
}

impl From<[f32; 3]> for Rgb {
    fn from(a: [f32; 3]) -> Self {
        Self::from_array(a)
    }
}

/// Mean of the three channels.
#[must_use]
#[inline]
pub fn mean(c: Rgb) -> f32 {
    (c.x + c.y + c.z) * (1.0 / 3.0)
}

/// Whether every channel is finite and non-negative.
#[must_use]
#[inline]
pub fn is_valid(c: Rgb) -> bool {
    c.is_finite() && c.min_element() >= 0.0
}
