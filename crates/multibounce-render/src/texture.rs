//! Textures evaluated per shading point, on pbrt-v4's `(u, v)` parameterization: the
//! classes real files use (`constant`, `checkerboard`, `imagemap`, `scale`, `mix`,
//! `bilerp`), with pbrt-v4's UV mapping (`uscale`, `vscale`, `udelta`, `vdelta`).
//!
//! Surface coordinates ([`surface_uv`]): a triangle interpolates its mesh's `uv` (pbrt's
//! default `(0,0), (1,0), (1,1)` where the mesh has none); a sphere uses pbrt's
//! `u = phi / 2 pi`, `v = 1 - theta / pi` about the world axes (our spheres keep no
//! rotation).

use crate::geometry::{Hit, Primitive};
use crate::image_io::Image;
use glam::{Vec2, Vec3};
use multibounce::Rgb;
use std::sync::Arc;

/// pbrt-v4's UV mapping: `s = uscale u + udelta`, `t = vscale v + vdelta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvMapping {
    pub scale: Vec2,
    pub delta: Vec2,
}

impl Default for UvMapping {
    fn default() -> Self {
        Self { scale: Vec2::ONE, delta: Vec2::ZERO }
    }
}

impl UvMapping {
    #[must_use]
    pub fn map(&self, uv: Vec2) -> Vec2 {
        uv * self.scale + self.delta
    }
}

/// A texture tree.
#[derive(Clone, Debug)]
pub enum Texture {
    Constant(Rgb),
    /// `tex1` where `floor(s) + floor(t)` is even, else `tex2`.
    Checkerboard {
        tex1: Arc<Texture>,
        tex2: Arc<Texture>,
        mapping: UvMapping,
    },
    /// Bilinear lookup of an image (its top row at `t = 1`, as pbrt-v4), repeated, times
    /// `scale`, optionally inverted.
    Image {
        image: Arc<Image>,
        mapping: UvMapping,
        scale: f32,
        invert: bool,
    },
    Scale {
        tex: Arc<Texture>,
        scale: Arc<Texture>,
    },
    Mix {
        tex1: Arc<Texture>,
        tex2: Arc<Texture>,
        amount: Arc<Texture>,
    },
    /// Bilinear in `(s, t)` over `[0, 1]^2` between the four corner values.
    Bilerp {
        v00: Rgb,
        v01: Rgb,
        v10: Rgb,
        v11: Rgb,
        mapping: UvMapping,
    },
}

impl Texture {
    /// The value at surface coordinates `uv`.
    #[must_use]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        match self {
            Self::Constant(c) => *c,
            Self::Checkerboard { tex1, tex2, mapping } => {
                let st = mapping.map(uv);
                if (st.x.floor() as i64 + st.y.floor() as i64).rem_euclid(2) == 0 {
                    tex1.eval(uv)
                } else {
                    tex2.eval(uv)
                }
            }
            Self::Image { image, mapping, scale, invert } => {
                let st = mapping.map(uv);
                let v = bilinear(image, st.x, 1.0 - st.y) * *scale;
                if *invert { (Rgb::ONE - v).max(Rgb::ZERO) } else { v }
            }
            Self::Scale { tex, scale } => tex.eval(uv) * scale.eval(uv),
            Self::Mix { tex1, tex2, amount } => {
                let t = amount.eval(uv);
                tex1.eval(uv) * (Rgb::ONE - t) + tex2.eval(uv) * t
            }
            Self::Bilerp { v00, v01, v10, v11, mapping } => {
                let st = mapping.map(uv);
                let (s, t) = (st.x.clamp(0.0, 1.0), st.y.clamp(0.0, 1.0));
                (*v00 * (1.0 - s) + *v10 * s) * (1.0 - t) + (*v01 * (1.0 - s) + *v11 * s) * t
            }
        }
    }

    /// Whether the texture is one value everywhere.
    #[must_use]
    pub fn is_constant(&self) -> bool {
        match self {
            Self::Constant(_) => true,
            Self::Scale { tex, scale } => tex.is_constant() && scale.is_constant(),
            Self::Mix { tex1, tex2, amount } => tex1.is_constant() && tex2.is_constant() && amount.is_constant(),
            _ => false,
        }
    }
}

/// Bilinear interpolation of texel centres at `(x, y)` in `[0, 1)` image coordinates
/// (`y = 0` the top row), repeating.
fn bilinear(img: &Image, x: f32, y: f32) -> Rgb {
    let (w, h) = (img.width as i64, img.height as i64);
    if w == 0 || h == 0 || !x.is_finite() || !y.is_finite() {
        return Rgb::ZERO;
    }
    let (fx, fy) = (x * w as f32 - 0.5, y * h as f32 - 0.5);
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let at = |i: i64, j: i64| img.pixels[(j.rem_euclid(h) * w + i.rem_euclid(w)) as usize];
    let (i, j) = (x0 as i64, y0 as i64);
    (at(i, j) * (1.0 - tx) + at(i + 1, j) * tx) * (1.0 - ty) + (at(i, j + 1) * (1.0 - tx) + at(i + 1, j + 1) * tx) * ty
}

/// The surface coordinates of `hit` on `prim`, with the mesh's per-vertex `uv` if any.
#[must_use]
pub fn surface_uv(prim: &Primitive, hit: &Hit, uv: Option<&[Vec2; 3]>) -> Vec2 {
    match prim {
        Primitive::Sphere { center, .. } => {
            let d = (hit.p - *center).normalize_or(Vec3::Z);
            let phi = d.y.atan2(d.x).rem_euclid(std::f32::consts::TAU);
            Vec2::new(phi / std::f32::consts::TAU, 1.0 - d.z.clamp(-1.0, 1.0).acos() / std::f32::consts::PI)
        }
        Primitive::Triangle { .. } => {
            let (b1, b2) = (hit.bary.x, hit.bary.y);
            let t = uv.copied().unwrap_or([Vec2::ZERO, Vec2::X, Vec2::ONE]);
            t[0] * (1.0 - b1 - b2) + t[1] * b1 + t[2] * b2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkerboard_alternates_and_image_lookup_interpolates() {
        let c = Texture::Checkerboard {
            tex1: Arc::new(Texture::Constant(Rgb::ONE)),
            tex2: Arc::new(Texture::Constant(Rgb::ZERO)),
            mapping: UvMapping { scale: Vec2::splat(4.0), delta: Vec2::ZERO },
        };
        assert_eq!(c.eval(Vec2::new(0.1, 0.1)), Rgb::ONE);
        assert_eq!(c.eval(Vec2::new(0.3, 0.1)), Rgb::ZERO);
        assert_eq!(c.eval(Vec2::new(0.3, 0.3)), Rgb::ONE);
        // A 2x1 image, black then white: the middle is grey, each texel centre its value.
        let img = Image { width: 2, height: 1, pixels: vec![Rgb::ZERO, Rgb::ONE] };
        let t = Texture::Image { image: Arc::new(img), mapping: UvMapping::default(), scale: 1.0, invert: false };
        assert!((t.eval(Vec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-6);
        assert!(t.eval(Vec2::new(0.25, 0.5)).x.abs() < 1e-6);
        assert!((t.eval(Vec2::new(0.75, 0.5)).x - 1.0).abs() < 1e-6);
    }
}
