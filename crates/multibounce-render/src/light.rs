//! Light sampling for next-event estimation, and the density of each light's sampling
//! (what a BSDF-sampled ray that finds the light weighs its MIS by), as pbrt-v4's
//! `Light::SampleLi` / `PDF_Li`.
//!
//! | light | sampled | density |
//! |-------|---------|---------|
//! | point, spot, distant | the one direction | delta (no MIS) |
//! | sphere seen from outside | uniform in the cone it subtends | `1 / (2 pi (1 - cos theta_max))` |
//! | triangle, sphere from inside | uniform by area | `dist^2 / (cos area)` |
//! | constant or sky environment | cosine about the shading normal | `cos / pi` |
//! | image environment | by texel luminance ([`crate::envmap`]) | the map's pdf |
//!
//! Every density includes the choice of the light among `n`, uniform: `1 / n`.

use crate::geometry::{Frame, Primitive};
use crate::scene::{Environment, Light, Scene};
use glam::Vec3;
use multibounce::Rgb;
use multibounce::sampling::{cosine_hemisphere, sin_cos_turns};
use std::f32::consts::{FRAC_1_PI, PI};

/// One light sample seen from a shading point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction towards the light.
    pub dir: Vec3,
    /// Distance to test for occlusion (infinite for distant and environment lights).
    pub dist: f32,
    /// Incident radiance divided by the density of choosing this light and direction.
    pub li_over_pdf: Rgb,
    /// That density per unit solid angle, for MIS; `None` for delta lights.
    pub pdf: Option<f32>,
}

/// How a path reads the scene's emitters: their RGB as stored ([`AsRgb`]), or spectra at
/// the path's wavelengths ([`crate::spectral::scene::AtWavelengths`]).
pub trait Radiance {
    /// Light `index`'s stored `rgb` (a point or spot light's intensity, a distant light's
    /// radiance).
    fn light(&self, index: usize, rgb: Rgb) -> Rgb;
    /// Object `object`'s emitted radiance, stored as `rgb`.
    fn emission(&self, object: u32, rgb: Rgb) -> Rgb;
    /// The environment's radiance from direction `d`.
    fn environment(&self, env: &Environment, d: Vec3) -> Rgb;
}

/// The stored RGB values.
#[derive(Clone, Copy, Debug, Default)]
pub struct AsRgb;

impl Radiance for AsRgb {
    #[inline]
    fn light(&self, _: usize, rgb: Rgb) -> Rgb {
        rgb
    }

    #[inline]
    fn emission(&self, _: u32, rgb: Rgb) -> Rgb {
        rgb
    }

    #[inline]
    fn environment(&self, env: &Environment, d: Vec3) -> Rgb {
        env.radiance(d)
    }
}

/// Uniform direction on the unit sphere.
fn sample_sphere(u1: f32, u2: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sin, cos) = sin_cos_turns(u2);
    Vec3::new(r * cos, r * sin, z)
}

/// A point on a primitive, uniform by area: `(point, normal)`.
fn sample_area(p: &Primitive, u1: f32, u2: f32) -> (Vec3, Vec3) {
    match p {
        Primitive::Sphere { center, radius } => {
            let n = sample_sphere(u1, u2);
            (*center + *radius * n, n)
        }
        Primitive::Triangle { p, .. } => {
            let su = u1.sqrt();
            let (b0, b1) = (1.0 - su, u2 * su);
            let q = p[0] * b0 + p[1] * b1 + p[2] * (1.0 - b0 - b1);
            (q, (p[1] - p[0]).cross(p[2] - p[0]).normalize())
        }
    }
}

/// The cosine of the half-angle of the cone a sphere subtends from `p`, for a sphere seen
/// from outside (and not so far away that the cone is numerically empty); `None` for
/// triangles and points inside.
#[inline]
pub(crate) fn sphere_cone(prim: &Primitive, p: Vec3) -> Option<f32> {
    let Primitive::Sphere { center, radius } = prim else {
        return None;
    };
    let sin2 = radius * radius / (*center - p).length_squared();
    (sin2 < 1.0 && sin2 > 1e-12).then(|| (1.0 - sin2).sqrt())
}

/// A point of a light's primitive for next-event estimation from `p`: uniform in the cone
/// a sphere subtends (only its visible cap, as pbrt-v4 does), else uniform by area.
pub(crate) fn sample_light_point(prim: &Primitive, p: Vec3, u1: f32, u2: f32) -> (Vec3, Vec3) {
    let (Some(cos_max), Primitive::Sphere { center, radius }) = (sphere_cone(prim, p), prim) else {
        return sample_area(prim, u1, u2);
    };
    let axis = (*center - p).normalize();
    let cos = 1.0 - u1 * (1.0 - cos_max);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let (s, c) = sin_cos_turns(u2);
    let d = Frame::new(axis).to_world(Vec3::new(sin * c, sin * s, cos));
    // The nearer intersection with the sphere (a grazing direction: the tangent point).
    let oc = p - *center;
    let b = oc.dot(d);
    let disc = (b * b - (oc.length_squared() - radius * radius)).max(0.0);
    let q = p + (-b - disc.sqrt()) * d;
    (q, (q - *center).normalize())
}

/// Hermite smoothstep of `x` between `a` and `b` (pbrt-v4's spot-light falloff).
fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    if a == b {
        return if x < a { 0.0 } else { 1.0 };
    }
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Emitted radiance of the area light `object` towards a ray travelling along `d` that
/// hits it at a point of geometric normal `ng`.
#[must_use]
pub fn emitted(scene: &Scene, object: u32, ng: Vec3, d: Vec3) -> Option<Rgb> {
    let o = &scene.objects[object as usize];
    let e = o.emission?;
    (o.two_sided || (d.dot(ng) < 0.0) != o.reverse).then_some(e)
}

/// Density (per unit solid angle, with the choice among the scene's lights) with which
/// next-event estimation from `p` samples the point `q` (normal `nq`) of area light
/// `object`.
#[must_use]
pub fn area_pdf(scene: &Scene, object: u32, p: Vec3, q: Vec3, nq: Vec3) -> f32 {
    let prim = &scene.primitives[object as usize];
    let n = scene.lights.len() as f32;
    if let Some(cos_max) = sphere_cone(prim, p) {
        return 1.0 / (2.0 * PI * (1.0 - cos_max)) / n;
    }
    let d = q - p;
    let cos = d.normalize().dot(nq).abs();
    if cos <= 1e-6 {
        return 0.0;
    }
    d.length_squared() / (cos * prim.area()) / n
}

/// Density with which next-event estimation from a vertex of shading normal `ns` samples
/// the environment in direction `d` (with the choice among the scene's lights).
#[must_use]
#[inline]
pub fn environment_pdf(scene: &Scene, ns: Vec3, d: Vec3) -> f32 {
    let n = scene.lights.len() as f32;
    match &scene.environment {
        Some(Environment::Image(map)) => map.pdf(d) / n,
        _ => ns.dot(d).max(0.0) * FRAC_1_PI / n,
    }
}

impl Light {
    /// Samples this light (`scene.lights[index]`) from `origin` (shading frame `frame`)
    /// with the uniforms `u`, its radiance read through `colours`. `None` where it sends
    /// nothing there (the back of a one-sided emitter).
    #[must_use]
    pub fn sample_li(
        &self,
        index: usize,
        scene: &Scene,
        origin: Vec3,
        frame: &Frame,
        u: [f32; 2],
        colours: &impl Radiance,
    ) -> Option<LightSample> {
        let n = scene.lights.len() as f32;
        match self {
            Light::Point { position, intensity } => {
                // One division (glam divides a vector by a scalar per lane).
                let d = *position - origin;
                let dist = d.length();
                let inv = 1.0 / dist;
                Some(LightSample {
                    dir: d * inv,
                    dist: dist * 0.999,
                    li_over_pdf: colours.light(index, *intensity) * (inv * inv * n),
                    pdf: None,
                })
            }
            Light::Spot { position, axis, cos_total, cos_start, intensity } => {
                let d = *position - origin;
                let dist = d.length();
                let inv = 1.0 / dist;
                let dir = d * inv;
                let falloff = smoothstep(*cos_total, *cos_start, (-dir).dot(*axis));
                (falloff > 0.0).then(|| LightSample {
                    dir,
                    dist: dist * 0.999,
                    li_over_pdf: colours.light(index, *intensity) * (falloff * inv * inv * n),
                    pdf: None,
                })
            }
            Light::Distant { to_light, radiance } => Some(LightSample {
                dir: *to_light,
                dist: f32::INFINITY,
                li_over_pdf: colours.light(index, *radiance) * n,
                pdf: None,
            }),
            Light::Area { object } => {
                let (q, nq) = sample_light_point(&scene.primitives[*object as usize], origin, u[0], u[1]);
                let d = q - origin;
                let dist = d.length();
                let dir = d * (1.0 / dist);
                let pdf = area_pdf(scene, *object, origin, q, nq);
                let e = colours.emission(*object, emitted(scene, *object, nq, dir)?);
                (pdf > 0.0).then(|| LightSample {
                    dir,
                    dist: dist * 0.999,
                    li_over_pdf: e * (1.0 / pdf),
                    pdf: Some(pdf),
                })
            }
            Light::Infinite => {
                let env = scene.environment.as_ref()?;
                // An image by its texels (pbrt-v4's ImageInfiniteLight); a constant or a
                // sky cosine-distributed about the shading normal (no sample below it).
                let dir = match env {
                    Environment::Image(map) => map.sample(u)?.0,
                    _ => frame.to_world(cosine_hemisphere(u[0], u[1])),
                };
                let pdf = environment_pdf(scene, frame.n, dir);
                (pdf > 0.0).then(|| LightSample {
                    dir,
                    dist: f32::INFINITY,
                    li_over_pdf: colours.environment(env, dir) * (1.0 / pdf),
                    pdf: Some(pdf),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::{stream, uniform};

    /// Irradiance at a point below a sphere light by cone sampling against the closed
    /// form `pi L sin^2(theta_max)`, and every sampled point on the sphere's visible cap.
    #[test]
    fn sphere_cone_sampling_gives_the_closed_form_irradiance() {
        let (center, radius) = (Vec3::new(0.0, 0.0, 3.0), 1.2);
        let prim = Primitive::Sphere { center, radius };
        let p = Vec3::ZERO;
        let cos_max = sphere_cone(&prim, p).unwrap();
        let pdf = 1.0 / (2.0 * PI * (1.0 - cos_max));
        let mut rng = stream(1, 2);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let (q, nq) = sample_light_point(&prim, p, uniform(&mut rng), uniform(&mut rng));
            assert!(((q - center).length() - radius).abs() < 1e-4);
            let d = (q - p).normalize();
            assert!(d.dot(nq) < 1e-3, "a point on the far side of the sphere");
            let e = (d.z / pdf) as f64;
            s += e;
            s2 += e * e;
        }
        let mean = s / n as f64;
        let se = ((s2 / n as f64 - mean * mean) / n as f64).sqrt();
        let exact = std::f64::consts::PI * (radius as f64 / 3.0).powi(2);
        assert!((mean - exact).abs() <= 5.0 * se + 1e-6, "{mean} +- {se} vs {exact}");
    }
}
