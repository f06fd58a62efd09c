//! Unidirectional path tracing with next-event estimation and BRDF sampling combined by
//! the balance heuristic (using each model's `pdf()`), and Russian roulette.
//!
//! Determinism: pass `p` of pixel `i` draws its path decisions from stream
//! `(seed ^ mix(p), i)`, and the BRDF calls at depth `k` from their own stream
//! `(seed ^ mix(p) ^ BRDF, i * 64 + k)`, so a stochastic BRDF consuming a variable number of
//! random numbers never shifts the path's decisions. Pixels are independent and each
//! accumulates its passes in order: the image depends on the seed and the pass count,
//! never on the thread count or scheduling.

use crate::geometry::{Primitive, Ray};
use crate::scene::{Light, Material, Scene};
use glam::{DVec3, Vec3};
use multibounce::Rgb;
use multibounce::sampling::{splitmix, stream, uniform};
use rayon::prelude::*;
use std::f32::consts::{FRAC_1_PI, PI};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How long and how much to render.
#[derive(Clone, Copy, Debug)]
pub struct RenderSettings {
    /// Samples per pixel (the pass count) in spp mode, or the cap in time mode.
    pub spp: u32,
    /// Equal-time mode: passes until this budget is spent (at least one pass).
    pub time: Option<Duration>,
    pub seed: u64,
    pub max_depth: u32,
}

/// Running per-pixel sums: enough to resume a render or to report noise.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulation {
    pub width: u32,
    pub height: u32,
    /// Passes (samples per pixel) accumulated.
    pub passes: u32,
    pub sum: Vec<DVec3>,
    /// Sum of squared luminance, per pixel.
    pub sum_sq: Vec<f64>,
}

impl Accumulation {
    /// An empty accumulation.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        let n = (width * height) as usize;
        Self { width, height, passes: 0, sum: vec![DVec3::ZERO; n], sum_sq: vec![0.0; n] }
    }

    /// The mean image.
    #[must_use]
    pub fn image(&self) -> Vec<Rgb> {
        let inv = 1.0 / self.passes.max(1) as f64;
        self.sum.iter().map(|s| (*s * inv).as_vec3()).collect()
    }

    /// Variance of each pixel's mean luminance.
    #[must_use]
    pub fn variance(&self) -> Vec<f64> {
        let n = self.passes.max(1) as f64;
        self.sum
            .iter()
            .zip(&self.sum_sq)
            .map(|(s, q)| {
                let m = luminance(s.as_vec3()) as f64 / n;
                ((q / n - m * m).max(0.0)) / (n - 1.0).max(1.0)
            })
            .collect()
    }
}

/// What the render measured.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    pub wall_seconds: f64,
    pub spp: u32,
    pub samples_per_second: f64,
    /// Estimated share of the rendering time spent inside BRDF eval/sample/pdf (one call
    /// in 16 is timed and scaled).
    pub brdf_time_share: f64,
    pub threads: usize,
    /// Whether the render stopped early (interrupted) before its target.
    pub partial: bool,
}

/// Rec. 709 luminance.
#[must_use]
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Renders more passes into `acc` until its target: `settings.spp` passes in all, or the
/// time budget. Checks `stop` between passes (a stopped render is marked partial).
/// `progress` is called after each pass with the passes done.
pub fn render_into(
    scene: &Scene,
    settings: &RenderSettings,
    acc: &mut Accumulation,
    progress: &(dyn Fn(u32) + Sync),
    stop: &AtomicBool,
) -> Stats {
    let start = Instant::now();
    let brdf_nanos = AtomicU64::new(0);
    let first = acc.passes;
    let width = scene.width as usize;
    let mut partial = false;
    while acc.passes < settings.spp {
        if let Some(budget) = settings.time
            && acc.passes > first
            && start.elapsed() >= budget
        {
            break;
        }
        if stop.load(Ordering::Relaxed) {
            partial = true;
            break;
        }
        let pass = acc.passes;
        acc.sum.par_chunks_mut(width).zip(acc.sum_sq.par_chunks_mut(width)).enumerate().for_each(
            |(y, (row, row_sq))| {
                let mut timed = 0u64;
                for x in 0..width {
                    let pixel = (y * width + x) as u64;
                    let l = sample_pixel(scene, settings, pixel, x as u32, y as u32, pass, &mut timed);
                    let l = if l.is_finite() { l.max(Rgb::ZERO) } else { Rgb::ZERO };
                    row[x] += l.as_dvec3();
                    let lum = luminance(l) as f64;
                    row_sq[x] += lum * lum;
                }
                brdf_nanos.fetch_add(timed, Ordering::Relaxed);
            },
        );
        acc.passes += 1;
        progress(acc.passes);
    }
    let wall = start.elapsed().as_secs_f64();
    let done = (acc.passes - first) as f64 * (scene.width * scene.height) as f64;
    let threads = rayon::current_num_threads();
    Stats {
        wall_seconds: wall,
        spp: acc.passes,
        samples_per_second: done / wall.max(1e-9),
        brdf_time_share: (brdf_nanos.load(Ordering::Relaxed) as f64 * 1e-9 / (wall * threads as f64).max(1e-9))
            .min(1.0),
        threads,
        partial,
    }
}

/// Renders a scene from scratch.
pub fn render(
    scene: &Scene,
    settings: &RenderSettings,
    progress: &(dyn Fn(u32) + Sync),
    stop: &AtomicBool,
) -> (Accumulation, Stats) {
    let mut acc = Accumulation::new(scene.width, scene.height);
    let stats = render_into(scene, settings, &mut acc, progress, stop);
    (acc, stats)
}

const BRDF_STREAM: u64 = 0x5bd1_e995_7f4a_7c15;

/// An orthonormal frame around a unit normal (Duff et al. 2017).
#[derive(Clone, Copy)]
struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    fn new(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Self {
            t: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            b: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }
    fn to_local(self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }
    fn to_world(self, w: Vec3) -> Vec3 {
        w.x * self.t + w.y * self.b + w.z * self.n
    }
}

/// Balance heuristic.
#[inline]
fn mis(a: f32, b: f32) -> f32 {
    if a + b > 0.0 { a / (a + b) } else { 0.0 }
}

/// Times one BRDF call in 16 (scaled by 16) into `timed`.
#[inline]
fn timed_call<T>(counter: &mut u32, timed: &mut u64, f: impl FnOnce() -> T) -> T {
    *counter += 1;
    if *counter % 16 == 0 {
        let t = Instant::now();
        let r = f();
        *timed += 16 * t.elapsed().as_nanos() as u64;
        r
    } else {
        f()
    }
}

fn sample_sphere(u1: f32, u2: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u2;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

fn sample_cosine(u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u1).max(0.0).sqrt())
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

/// Density with which next-event estimation samples the environment from a vertex with
/// shading normal `ns`: cosine-distributed about `ns` (before the choice of light).
#[inline]
fn env_pdf(ns: Vec3, d: Vec3) -> f32 {
    ns.dot(d).max(0.0) * FRAC_1_PI
}

/// The cosine of the half-angle of the cone a sphere subtends from `p`, for a sphere seen
/// from outside (and not so far away that the cone is numerically empty); `None` for
/// triangles and points inside.
#[inline]
fn sphere_cone(prim: &Primitive, p: Vec3) -> Option<f32> {
    let Primitive::Sphere { center, radius } = prim else {
        return None;
    };
    let sin2 = radius * radius / (*center - p).length_squared();
    // 1 - cos as sin^2 / (1 + cos): no cancellation for small cones.
    (sin2 < 1.0 && sin2 > 1e-12).then(|| (1.0 - sin2).sqrt())
}

/// A point of a light's primitive for next-event estimation from `p`: uniform in the cone
/// a sphere subtends (only its visible cap, as pbrt-v4 does), else uniform by area.
fn sample_light_point(prim: &Primitive, p: Vec3, u1: f32, u2: f32) -> (Vec3, Vec3) {
    let (Some(cos_max), Primitive::Sphere { center, radius }) = (sphere_cone(prim, p), prim) else {
        return sample_area(prim, u1, u2);
    };
    let axis = (*center - p).normalize();
    let cos = 1.0 - u1 * (1.0 - cos_max);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = 2.0 * PI * u2;
    let d = Frame::new(axis).to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos));
    // The nearer intersection with the sphere (a grazing direction: the tangent point).
    let oc = p - *center;
    let b = oc.dot(d);
    let disc = (b * b - (oc.length_squared() - radius * radius)).max(0.0);
    let q = p + (-b - disc.sqrt()) * d;
    (q, (q - *center).normalize())
}

/// Solid-angle pdf of choosing `light` (among `n` lights) and reaching `q` (normal `nq`)
/// from `p`, for an area light.
fn area_pdf(scene: &Scene, object: u32, p: Vec3, q: Vec3, nq: Vec3) -> f32 {
    let prim = &scene.primitives[object as usize];
    if let Some(cos_max) = sphere_cone(prim, p) {
        return 1.0 / (2.0 * PI * (1.0 - cos_max)) / scene.lights.len() as f32;
    }
    let d = q - p;
    let dist2 = d.length_squared();
    let cos = (d.normalize().dot(nq)).abs();
    if cos <= 1e-6 {
        return 0.0;
    }
    dist2 / (cos * prim.area()) / scene.lights.len() as f32
}

/// Emitted radiance of an area light towards a ray travelling along `d` that hits it.
fn emitted(scene: &Scene, object: u32, ng: Vec3, d: Vec3) -> Option<Rgb> {
    let o = &scene.objects[object as usize];
    let e = o.emission?;
    (o.two_sided || d.dot(ng) < 0.0).then_some(e)
}

/// One path through pixel `(x, y)`, pass `pass`.
fn sample_pixel(scene: &Scene, s: &RenderSettings, pixel: u64, x: u32, y: u32, pass: u32, timed: &mut u64) -> Rgb {
    let pass_seed = s.seed ^ splitmix(pass as u64);
    let mut rng = stream(pass_seed, pixel);
    let mut ray =
        scene.camera.ray(scene.width, scene.height, x as f32 + uniform(&mut rng), y as f32 + uniform(&mut rng));
    let mut beta = Rgb::ONE;
    let mut radiance = Rgb::ZERO;
    // MIS pdf of the BRDF sample that produced `ray`; None for camera rays and specular
    // bounces, whose emission is counted in full.
    let mut prev_pdf: Option<f32> = None;
    // Shading normal of the vertex `ray` left (for the environment's light pdf).
    let mut prev_ns = Vec3::Z;
    let mut calls = pixel as u32;
    let n_lights = scene.lights.len() as f32;
    let max_depth = s.max_depth.min(scene.max_depth.max(1)).max(1);
    for depth in 0..max_depth {
        let Some(hit) = scene.intersect(&ray) else {
            if let Some(env) = &scene.environment {
                // The light strategy's density for this direction: cosine about the shading
                // normal of the vertex the ray left (what next-event estimation samples).
                let w = prev_pdf.map_or(1.0, |p| mis(p, env_pdf(prev_ns, ray.d) / n_lights));
                radiance += beta * env.radiance(ray.d) * w;
            }
            break;
        };
        if let Some(e) = emitted(scene, hit.prim, hit.ng, ray.d) {
            let w = prev_pdf.map_or(1.0, |p| mis(p, area_pdf(scene, hit.prim, ray.o, hit.p, hit.ng)));
            radiance += beta * e * w;
        }
        let material = &scene.materials[scene.objects[hit.prim as usize].material as usize];
        let mut brdf_rng = stream(pass_seed ^ BRDF_STREAM, pixel * 64 + depth as u64);
        // Shading frame on the side the ray arrives from.
        let (ng, ns) = if ray.d.dot(hit.ng) < 0.0 { (hit.ng, hit.ns) } else { (-hit.ng, -hit.ns) };
        let eps = 1e-4 * (1.0 + hit.p.abs().max_element());
        if let Material::Dielectric { eta } = material {
            let entering = ray.d.dot(hit.ng) < 0.0;
            let eta_rel = if entering { 1.0 / *eta } else { *eta };
            let cos_i = -ray.d.dot(ng);
            let sin2_t = eta_rel * eta_rel * (1.0 - cos_i * cos_i);
            let fresnel = if sin2_t >= 1.0 {
                1.0
            } else {
                let cos_t = (1.0 - sin2_t).sqrt();
                let rs = (eta_rel * cos_i - cos_t) / (eta_rel * cos_i + cos_t);
                let rp = (cos_i - eta_rel * cos_t) / (cos_i + eta_rel * cos_t);
                0.5 * (rs * rs + rp * rp)
            };
            let d = if uniform(&mut rng) < fresnel {
                ray.d + 2.0 * cos_i * ng
            } else {
                let cos_t = (1.0 - sin2_t).sqrt();
                eta_rel * ray.d + (eta_rel * cos_i - cos_t) * ng
            }
            .normalize();
            let side = if d.dot(ng) > 0.0 { ng } else { -ng };
            ray = Ray { o: hit.p + eps * side, d };
            prev_pdf = None;
            continue;
        }
        let frame = Frame::new(ns);
        let view = frame.to_local(-ray.d);
        if view.z <= 0.0 {
            break; // shading normal facing away: a black fringe rather than a light leak
        }
        let origin = hit.p + eps * ng;
        // Next-event estimation: one light chosen uniformly.
        if !scene.lights.is_empty() {
            let li = ((uniform(&mut rng) * n_lights) as usize).min(scene.lights.len() - 1);
            let (u1, u2) = (uniform(&mut rng), uniform(&mut rng));
            let sampled = match &scene.lights[li] {
                Light::Point { position, intensity } => {
                    let d = *position - origin;
                    let dist = d.length();
                    Some((d / dist, dist * 0.999, *intensity / (dist * dist) * n_lights, None))
                }
                Light::Distant { to_light, radiance } => Some((*to_light, f32::INFINITY, *radiance * n_lights, None)),
                Light::Area { object } => {
                    let (q, nq) = sample_light_point(&scene.primitives[*object as usize], origin, u1, u2);
                    let d = q - origin;
                    let dist = d.length();
                    let dir = d / dist;
                    let pdf = area_pdf(scene, *object, origin, q, nq);
                    let e = emitted(scene, *object, nq, dir);
                    match e {
                        Some(e) if pdf > 0.0 => Some((dir, dist * 0.999, e / pdf, Some(pdf))),
                        _ => None,
                    }
                }
                Light::Infinite => scene.environment.as_ref().map(|env| {
                    // Cosine-distributed about the shading normal: no sample is spent below
                    // the surface, and the density follows the cosine of every BRDF.
                    let dir = frame.to_world(sample_cosine(u1, u2));
                    let pdf = env_pdf(ns, dir) / n_lights;
                    (dir, f32::INFINITY, env.radiance(dir) / pdf, Some(pdf))
                }),
            };
            if let Some((dir, dist, li_over_p, light_pdf)) = sampled {
                let l = frame.to_local(dir);
                if l.z > 0.0 && dir.dot(ng) > 0.0 && li_over_p.max_element() > 0.0 {
                    let (f, brdf_pdf) = match material {
                        Material::Diffuse(c) => (*c * FRAC_1_PI, l.z * FRAC_1_PI),
                        Material::Conductor(c) => {
                            timed_call(&mut calls, timed, || (c.brdf.eval(view, l, &mut brdf_rng), c.brdf.pdf(view, l)))
                        }
                        Material::Dielectric { .. } => (Rgb::ZERO, 0.0),
                    };
                    if f.max_element() > 0.0 && !scene.occluded(&Ray { o: origin, d: dir }, dist) {
                        let w = light_pdf.map_or(1.0, |p| mis(p, brdf_pdf));
                        radiance += beta * f * li_over_p * (l.z * w);
                    }
                }
            }
        }
        // BRDF sampling.
        let (l, weight, pdf) = match material {
            Material::Diffuse(c) => {
                let l = sample_cosine(uniform(&mut rng), uniform(&mut rng));
                (l, *c, l.z * FRAC_1_PI)
            }
            Material::Conductor(c) => match timed_call(&mut calls, timed, || c.brdf.sample(view, &mut brdf_rng)) {
                Some(smp) => (smp.wo, smp.weight, smp.pdf),
                None => break,
            },
            Material::Dielectric { .. } => break,
        };
        let dir = frame.to_world(l);
        if dir.dot(ng) <= 0.0 {
            break;
        }
        beta *= weight;
        prev_pdf = Some(pdf);
        prev_ns = ns;
        ray = Ray { o: origin, d: dir };
        if depth >= 3 {
            let q = beta.max_element().min(0.95);
            if !(uniform(&mut rng) < q) {
                break;
            }
            beta /= q;
        }
    }
    radiance
}

#[cfg(test)]
mod tests {
    use super::*;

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
