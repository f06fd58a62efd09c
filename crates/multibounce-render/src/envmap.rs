//! Image environment maps: pbrt-v4's equal-area square layout (Clarberg's octahedral
//! equal-area mapping, which pbrt-v4 requires of image `infinite` lights) and the
//! latitude-longitude layout, each looked up through the light's transform and
//! importance-sampled by a piecewise-constant distribution over its texels (luminance,
//! times `sin theta` for latitude-longitude), as pbrt-v4's `ImageInfiniteLight` does.

use glam::{Mat3, Vec2, Vec3};
use multibounce::Rgb;
use std::f32::consts::{FRAC_PI_4, PI};

/// How directions map to the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// pbrt-v4's equal-area octahedral square (square images): every texel covers the
    /// same solid angle, `4 pi / (width height)`.
    EqualArea,
    /// `u = 0.5 + atan2(y, x) / 2 pi`, `v = acos(z) / pi`.
    LatLong,
}

/// Clarberg's equal-area mapping from the unit square to the sphere (pbrt-v4's
/// `EqualAreaSquareToSphere`).
#[must_use]
pub fn square_to_sphere(p: Vec2) -> Vec3 {
    let (u, v) = (2.0 * p.x - 1.0, 2.0 * p.y - 1.0);
    let (up, vp) = (u.abs(), v.abs());
    let signed = 1.0 - (up + vp);
    let r = 1.0 - signed.abs();
    let phi = if r == 0.0 { 1.0 } else { (vp - up) / r + 1.0 } * FRAC_PI_4;
    let z = (1.0 - r * r).copysign(signed);
    let (sin, cos) = phi.sin_cos();
    let s = r * (2.0 - r * r).max(0.0).sqrt();
    Vec3::new(cos.copysign(u) * s, sin.copysign(v) * s, z)
}

/// The inverse of [`square_to_sphere`] (pbrt-v4's `EqualAreaSphereToSquare`), for a unit
/// direction.
#[must_use]
pub fn sphere_to_square(d: Vec3) -> Vec2 {
    let (x, y, z) = (d.x.abs(), d.y.abs(), d.z.abs());
    let r = (1.0 - z).max(0.0).sqrt();
    let (a, b) = (x.max(y), x.min(y));
    let b = if a == 0.0 { 0.0 } else { b / a };
    let mut phi = b.atan() * 2.0 / PI;
    if x < y {
        phi = 1.0 - phi;
    }
    let mut v = phi * r;
    let mut u = r - v;
    if d.z < 0.0 {
        std::mem::swap(&mut u, &mut v);
        u = 1.0 - u;
        v = 1.0 - v;
    }
    let (u, v) = (u.copysign(d.x), v.copysign(d.y));
    Vec2::new(0.5 * (u + 1.0), 0.5 * (v + 1.0))
}

/// An environment image with its sampling distribution.
#[derive(Clone, Debug)]
pub struct EnvMap {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Rgb>,
    pub scale: Rgb,
    pub layout: Layout,
    /// Light space from world space (the inverse of the light's rotation).
    pub from_world: Mat3,
    /// Cumulative texel weights, row by row: `cdf[i]` is the sum of the first `i`.
    cdf: Vec<f64>,
}

impl EnvMap {
    /// The map of `texels` (`width x height`, rows top first), lit `scale` times,
    /// oriented by the light-to-world rotation `to_world`.
    #[must_use]
    pub fn new(width: u32, height: u32, texels: Vec<Rgb>, scale: Rgb, layout: Layout, to_world: Mat3) -> Self {
        let (w, h) = (width as usize, height as usize);
        let mut cdf = Vec::with_capacity(w * h + 1);
        cdf.push(0.0);
        let mut sum = 0.0f64;
        for y in 0..h {
            let row_weight = match layout {
                Layout::EqualArea => 1.0,
                Layout::LatLong => (PI * (y as f32 + 0.5) / h as f32).sin(),
            };
            for x in 0..w {
                let c = texels[y * w + x] * scale;
                let lum = (0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z).max(0.0);
                sum += f64::from(if lum.is_finite() { lum * row_weight } else { 0.0 });
                cdf.push(sum);
            }
        }
        let from_world = if to_world.determinant().abs() > 1e-12 { to_world.inverse() } else { Mat3::IDENTITY };
        Self { width, height, texels, scale, layout, from_world, cdf }
    }

    /// The image position `[0, 1)^2` of world direction `d`.
    fn uv(&self, d: Vec3) -> Vec2 {
        let l = (self.from_world * d).normalize();
        match self.layout {
            Layout::EqualArea => sphere_to_square(l),
            // u = phi / (2 pi), phi = atan2(y, x) in [0, 2 pi), v = theta / pi: the layout
            // pbrt-v4's `imgtool makeequiarea` reads (pbrt-v3's).
            Layout::LatLong => {
                let u = l.y.atan2(l.x) / (2.0 * PI);
                Vec2::new(if u < 0.0 { u + 1.0 } else { u }, l.z.clamp(-1.0, 1.0).acos() / PI)
            }
        }
    }

    /// The world direction of image position `uv`.
    fn direction(&self, uv: Vec2) -> Vec3 {
        let l = match self.layout {
            Layout::EqualArea => square_to_sphere(uv),
            Layout::LatLong => {
                let (phi, theta) = (uv.x * 2.0 * PI, uv.y * PI);
                let s = theta.sin();
                Vec3::new(s * phi.cos(), s * phi.sin(), theta.cos())
            }
        };
        (self.from_world.transpose() * l).normalize()
    }

    fn texel(&self, uv: Vec2) -> usize {
        let x = ((uv.x * self.width as f32) as u32).min(self.width - 1);
        let y = ((uv.y * self.height as f32) as u32).min(self.height - 1);
        (y * self.width + x) as usize
    }

    /// Radiance arriving from world direction `d` (nearest texel).
    #[must_use]
    pub fn radiance(&self, d: Vec3) -> Rgb {
        self.texels[self.texel(self.uv(d))] * self.scale
    }

    /// The density per unit solid angle with which [`EnvMap::sample`] picks `d`.
    #[must_use]
    pub fn pdf(&self, d: Vec3) -> f32 {
        let total = self.cdf[self.cdf.len() - 1];
        if total <= 0.0 {
            return 0.0;
        }
        let uv = self.uv(d);
        let i = self.texel(uv);
        let p_texel = ((self.cdf[i + 1] - self.cdf[i]) / total) as f32;
        let texels = (self.width * self.height) as f32;
        match self.layout {
            Layout::EqualArea => p_texel * texels / (4.0 * PI),
            Layout::LatLong => {
                let sin = (uv.y * PI).sin();
                if sin <= 1e-6 { 0.0 } else { p_texel * texels / (2.0 * PI * PI * sin) }
            }
        }
    }

    /// A direction drawn with density [`EnvMap::pdf`] from the uniforms `u`; `None` for a
    /// black map.
    #[must_use]
    pub fn sample(&self, u: [f32; 2]) -> Option<(Vec3, f32)> {
        let total = self.cdf[self.cdf.len() - 1];
        if total <= 0.0 {
            return None;
        }
        let target = f64::from(u[0]) * total;
        let i = self.cdf.partition_point(|c| *c <= target).saturating_sub(1).min(self.texels.len() - 1);
        let mass = self.cdf[i + 1] - self.cdf[i];
        // Reuse the remainder of u[0] for the position across the texel.
        let t = if mass > 0.0 { ((target - self.cdf[i]) / mass).clamp(0.0, 0.999_999) as f32 } else { 0.5 };
        let (x, y) = (i as u32 % self.width, i as u32 / self.width);
        let uv = Vec2::new((x as f32 + t) / self.width as f32, (y as f32 + u[1].min(0.999_999)) / self.height as f32);
        let d = self.direction(uv);
        let pdf = self.pdf(d);
        (pdf > 0.0).then_some((d, pdf))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two mappings invert each other, and known points land where pbrt-v4 puts them:
    /// the square's centre is +z, its corners -z, the middles of its edges the horizon.
    #[test]
    fn equal_area_mapping_round_trips_and_hits_known_points() {
        assert!((square_to_sphere(Vec2::new(0.5, 0.5)) - Vec3::Z).length() < 1e-6);
        assert!((square_to_sphere(Vec2::new(0.0, 0.0)) + Vec3::Z).length() < 1e-6);
        assert!((square_to_sphere(Vec2::new(1.0, 0.5)) - Vec3::X).length() < 1e-6);
        assert!((square_to_sphere(Vec2::new(0.5, 1.0)) - Vec3::Y).length() < 1e-6);
        for i in 0..64 {
            for j in 0..64 {
                let p = Vec2::new((i as f32 + 0.5) / 64.0, (j as f32 + 0.5) / 64.0);
                let d = square_to_sphere(p);
                assert!((d.length() - 1.0).abs() < 1e-5);
                assert!((sphere_to_square(d) - p).length() < 1e-4, "{p} -> {d} -> {}", sphere_to_square(d));
            }
        }
    }

    /// Equal area: the directions of a fine grid of the square are uniform on the sphere
    /// (each octant holds an eighth of them, each z band its share).
    #[test]
    fn equal_area_mapping_preserves_area() {
        let n = 256;
        let mut bands = [0u32; 8];
        for i in 0..n {
            for j in 0..n {
                // Off-centre points: a midpoint grid puts hundreds of points exactly on the
                // horizon diamond |u| + |v| = 1.
                let d = square_to_sphere(Vec2::new((i as f32 + 0.37) / n as f32, (j as f32 + 0.61) / n as f32));
                bands[(((d.z + 1.0) * 4.0) as usize).min(7)] += 1;
            }
        }
        for b in bands {
            let share = f64::from(b) / f64::from(n * n);
            assert!((share - 0.125).abs() < 2e-3, "{bands:?}");
        }
    }

    /// Sampling follows the pdf: the mean of `L / pdf` over samples is the integral of
    /// the radiance over the sphere (the sum of texels times their solid angle), for both
    /// layouts and a rotated light.
    #[test]
    fn importance_sampling_integrates_the_map() {
        let (w, h) = (16u32, 16u32);
        let texels: Vec<Rgb> =
            (0..w * h).map(|i| Rgb::splat(if i == 37 { 200.0 } else { 0.1 + (i % 7) as f32 * 0.05 })).collect();
        let rot = Mat3::from_rotation_x(-1.2);
        for layout in [Layout::EqualArea, Layout::LatLong] {
            let map = EnvMap::new(w, h, texels.clone(), Rgb::ONE, layout, rot);
            // The exact integral of the nearest-texel radiance.
            let exact: f64 = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .map(|(x, y)| {
                    let l = f64::from(texels[(y * w + x) as usize].x);
                    let omega = match layout {
                        Layout::EqualArea => 4.0 * std::f64::consts::PI / f64::from(w * h),
                        Layout::LatLong => {
                            let (t0, t1) = (
                                std::f64::consts::PI * f64::from(y) / f64::from(h),
                                std::f64::consts::PI * f64::from(y + 1) / f64::from(h),
                            );
                            2.0 * std::f64::consts::PI / f64::from(w) * (t0.cos() - t1.cos())
                        }
                    };
                    l * omega
                })
                .sum();
            let n = 200_000;
            let mut sum = 0.0f64;
            for k in 0..n {
                let u = [(k as f32 + 0.5) / n as f32, ((k * 7919) % n) as f32 / n as f32];
                if let Some((d, pdf)) = map.sample(u) {
                    assert!((map.pdf(d) - pdf).abs() <= 1e-3 * pdf);
                    sum += f64::from(map.radiance(d).x / pdf);
                }
            }
            let mean = sum / f64::from(n);
            assert!((mean - exact).abs() < 5e-3 * exact, "{layout:?}: {mean} against {exact}");
        }
    }
}
