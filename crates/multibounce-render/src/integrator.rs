//! Unidirectional path tracing with next-event estimation and BRDF sampling combined by
//! the balance heuristic (using each model's `pdf()`), and Russian roulette.
//!
//! Every material is a [`multibounce::Bsdf`]: the integrator asks its flags (specular
//! lobes skip next-event estimation; transmissive ones keep the geometric orientation of
//! the frame), calls `eval_pdf` for next-event estimation and `sample` for the next
//! direction, and never matches on a material kind. Light sampling is
//! `sample_ld`, with each light's sampling and density in [`crate::light`].
//!
//! Determinism: pass `p` of pixel `i` draws its path decisions (pixel position, light
//! choice, light and BSDF sample values) from stream `(seed ^ mix(p), i)`, and the
//! stochastic BSDF walks at depth `k` from their own stream `(seed ^ mix(p) ^ BSDF ^
//! mix(k + 1), i)`, so a stochastic BSDF consuming a variable number of random numbers
//! never shifts the path's decisions, and no two (pixel, depth) pairs share a stream at
//! any depth. Pixels are independent and each accumulates its passes in order: the image
//! depends on the seed and the pass count, never on the thread count or scheduling.

use crate::geometry::{Frame, Ray};
use crate::light::{AsRgb, LightSample, Radiance, area_pdf, emitted, environment_pdf};
use crate::sampler::{PathSamples, VertexSamples};
use crate::scene::{BsdfSlot, Material, Scene};
use crate::spectral::Wavelengths;
use crate::spectral::scene::AtWavelengths;
use glam::{DVec3, Vec3};
use multibounce::frame::Shaded;
use multibounce::sampling::{Stream, splitmix, stream};
use multibounce::{Bsdf, BsdfFlags, Rgb, SampleValues, TransportMode};
use rayon::prelude::*;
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

/// An exact sum of `f32` samples: fixed point in an `i128` with a resolution of `2^-32`
/// (a sample is truncated towards zero to it, the same way wherever it is added: a bias
/// below 2.4e-10 per sample), so that integer addition makes the sum independent of the
/// order of its terms: sums of disjoint pass ranges rendered anywhere merge into the bits
/// of one uninterrupted render. A sample is exact from `2^-32` to `2^31` (larger ones are
/// capped there); the sum wraps past `2^95`, far beyond any pixel's radiance sum.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExactSum(pub i128);

impl ExactSum {
    /// Adds the finite sample `v`, truncated towards zero to `2^-32` (one float-to-`i64`
    /// conversion; scaling by a power of two is exact).
    #[inline]
    pub fn add(&mut self, v: f32) {
        self.0 = self.0.wrapping_add(i128::from((v * TWO_32) as i64));
    }

    /// Adds another sum.
    #[inline]
    pub fn merge(&mut self, o: Self) {
        self.0 = self.0.wrapping_add(o.0);
    }

    /// The sum, rounded to the nearest `f64`.
    #[must_use]
    #[inline]
    pub fn value(self) -> f64 {
        self.0 as f64 / f64::from(TWO_32)
    }
}

const TWO_32: f32 = 4_294_967_296.0;

/// Running per-pixel sums: enough to resume a render, to merge it with renders of other
/// passes, or to report noise.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulation {
    pub width: u32,
    pub height: u32,
    /// The first pass index (0 unless this is a part of a render, `render --passes`).
    pub first_pass: u32,
    /// Passes (samples per pixel) accumulated: pass indices `first_pass..first_pass + passes`.
    pub passes: u32,
    /// RGB sums per pixel.
    pub sum: Vec<[ExactSum; 3]>,
    /// Sum of squared luminance, per pixel (for noise estimates only: an `f64` sum, whose
    /// last bits depend on the order of a merge).
    pub sum_sq: Vec<f64>,
}

impl Accumulation {
    /// An empty accumulation.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        let n = (width * height) as usize;
        Self { width, height, first_pass: 0, passes: 0, sum: vec![[ExactSum::default(); 3]; n], sum_sq: vec![0.0; n] }
    }

    /// An empty accumulation of the passes from `first_pass` on.
    #[must_use]
    pub fn starting_at(width: u32, height: u32, first_pass: u32) -> Self {
        Self { first_pass, ..Self::new(width, height) }
    }

    /// Adds the sums of `other` (the same size; its passes disjoint from these, which the
    /// caller checks): exact, so the result does not depend on the order of the merges.
    /// The passes add; `first_pass` becomes the smaller.
    pub fn merge(&mut self, other: &Self) {
        debug_assert!(self.width == other.width && self.height == other.height);
        for (a, b) in self.sum.iter_mut().zip(&other.sum) {
            for k in 0..3 {
                a[k].merge(b[k]);
            }
        }
        for (a, b) in self.sum_sq.iter_mut().zip(&other.sum_sq) {
            *a += *b;
        }
        self.first_pass = self.first_pass.min(other.first_pass);
        self.passes += other.passes;
    }

    /// The RGB sum of pixel `i`.
    #[must_use]
    #[inline]
    fn pixel_sum(&self, i: usize) -> DVec3 {
        let [r, g, b] = self.sum[i];
        DVec3::new(r.value(), g.value(), b.value())
    }

    /// The mean image.
    #[must_use]
    pub fn image(&self) -> Vec<Rgb> {
        let inv = 1.0 / self.passes.max(1) as f64;
        (0..self.sum.len()).map(|i| Rgb::from_vec3((self.pixel_sum(i) * inv).as_vec3())).collect()
    }

    /// Variance of each pixel's mean luminance, for independent passes (Sobol' passes are
    /// not independent: the mean's error is then usually smaller than this says).
    #[must_use]
    pub fn variance(&self) -> Vec<f64> {
        let n = self.passes.max(1) as f64;
        (0..self.sum.len())
            .map(|i| {
                let m = luminance(Rgb::from_vec3(self.pixel_sum(i).as_vec3())) as f64 / n;
                ((self.sum_sq[i] / n - m * m).max(0.0)) / (n - 1.0).max(1.0)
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
    /// in 64 is timed and scaled).
    pub brdf_time_share: f64,
    /// Estimated share spent finding hits and testing shadow rays (one ray in 64 timed).
    pub traversal_time_share: f64,
    /// Rays traced per second of wall time: camera rays (one per sample), continuation
    /// rays of the paths, and shadow rays of next-event estimation.
    pub rays_per_second: [f64; 3],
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
    let [brdf_nanos, trace_nanos, secondary, shadow] = [(); 4].map(|()| AtomicU64::new(0));
    let first = acc.passes;
    let width = scene.width as usize;
    let clock = clock_overhead();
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
        let pass = acc.first_pass + acc.passes;
        acc.sum.par_chunks_mut(width).zip(acc.sum_sq.par_chunks_mut(width)).enumerate().for_each(
            |(y, (row, row_sq))| {
                let mut work = Work { clock_nanos: clock, ..Work::default() };
                for x in 0..width {
                    let pixel = (y * width + x) as u64;
                    let l = sample_pixel(scene, settings, pixel, x as u32, y as u32, pass, &mut work);
                    let l = if l.is_finite() { l } else { Rgb::ZERO };
                    let [r, g, b] = &mut row[x];
                    r.add(l.x);
                    g.add(l.y);
                    b.add(l.z);
                    let lum = luminance(l) as f64;
                    row_sq[x] += lum * lum;
                }
                brdf_nanos.fetch_add(work.brdf_nanos, Ordering::Relaxed);
                trace_nanos.fetch_add(work.trace_nanos, Ordering::Relaxed);
                secondary.fetch_add(work.secondary, Ordering::Relaxed);
                shadow.fetch_add(work.shadow, Ordering::Relaxed);
            },
        );
        acc.passes += 1;
        progress(acc.passes);
    }
    let wall = start.elapsed().as_secs_f64();
    let done = (acc.passes - first) as f64 * (scene.width * scene.height) as f64;
    let threads = rayon::current_num_threads();
    let share =
        |nanos: &AtomicU64| (nanos.load(Ordering::Relaxed) as f64 * 1e-9 / (wall * threads as f64).max(1e-9)).min(1.0);
    Stats {
        wall_seconds: wall,
        spp: acc.passes,
        samples_per_second: done / wall.max(1e-9),
        brdf_time_share: share(&brdf_nanos),
        traversal_time_share: share(&trace_nanos),
        rays_per_second: [done, secondary.load(Ordering::Relaxed) as f64, shadow.load(Ordering::Relaxed) as f64]
            .map(|n| n / wall.max(1e-9)),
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

/// Sets the BSDF streams apart from the path streams.
const BSDF_STREAM: u64 = 0x5bd1_e995_7f4a_7c15;

/// The stream of the stochastic BSDF calls of pixel `pixel` at path depth `depth`: a seed
/// per depth and a sequence per pixel, so no two (pixel, depth) pairs share one at any
/// depth (the former `pixel * 64 + depth` numbering overlapped past depth 64).
#[inline]
fn bsdf_stream(pass_seed: u64, pixel: u64, depth: u32) -> Stream {
    stream(pass_seed ^ BSDF_STREAM ^ splitmix(u64::from(depth) + 1), pixel)
}

/// Depth from which Russian roulette may end a path.
const ROULETTE_DEPTH: u32 = 3;

/// Largest continue probability of the path roulette.
const ROULETTE_MAX: f32 = 0.95;

/// Balance heuristic.
#[inline]
fn mis(a: f32, b: f32) -> f32 {
    if a + b > 0.0 { a / (a + b) } else { 0.0 }
}

/// What one worker's paths did: BSDF and traversal time (sampled), and the rays traced
/// after the camera rays (continuations) and for next-event estimation (shadow rays).
#[derive(Clone, Copy, Debug, Default)]
struct Work {
    brdf_nanos: u64,
    trace_nanos: u64,
    secondary: u64,
    shadow: u64,
    /// The clock's own cost ([`clock_overhead`]), which the timed calls subtract.
    clock_nanos: u64,
}

/// The shortest of 64 timed empty intervals: the clock's own cost, which would otherwise
/// dominate the timing of calls of a few tens of nanoseconds.
fn clock_overhead() -> u64 {
    (0..64).map(|_| Instant::now().elapsed().as_nanos() as u64).min().unwrap_or(0)
}

/// The timing of one path's calls: one BSDF call in 256 and one ray query in 256 are timed
/// (scaled by 256, less `clock`, the clock's own cost); the counters start at the pixel's
/// index, so that across pixels the timed calls fall on every kind of call. Two clock reads
/// per timed call cost 1.4 % of a render when one call in 16 was timed, and one in 64 still
/// 0.8 % (`benches/speed/spheres.pbrt`).
struct Clocks {
    bsdf: u32,
    rays: u32,
    clock: u64,
}

impl Clocks {
    /// A BSDF call, its time into `work.brdf_nanos`.
    #[inline(always)]
    fn bsdf<T>(&mut self, work: &mut Work, f: impl FnOnce() -> T) -> T {
        Self::timed(&mut self.bsdf, &mut work.brdf_nanos, self.clock, f)
    }

    /// A ray query, its time into `work.trace_nanos`.
    #[inline]
    fn ray<T>(&mut self, work: &mut Work, f: impl FnOnce() -> T) -> T {
        Self::timed(&mut self.rays, &mut work.trace_nanos, self.clock, f)
    }

    /// The start of a BSDF call timed without a closure ([`Clocks::bsdf_end`] ends it):
    /// for the vertex's fused call, whose closure LLVM would not inline (107 more
    /// instructions per call in one measurement).
    #[inline(always)]
    fn bsdf_start(&mut self) -> Option<Instant> {
        Self::start(&mut self.bsdf)
    }

    #[inline(always)]
    fn bsdf_end(&self, work: &mut Work, start: Option<Instant>) {
        Self::end(&mut work.brdf_nanos, self.clock, start);
    }

    /// Counts a call; the clock reading where this one is timed.
    #[inline(always)]
    fn start(counter: &mut u32) -> Option<Instant> {
        *counter += 1;
        counter.is_multiple_of(256).then(Instant::now)
    }

    /// Adds a timed call's time, scaled by 256, less the clock's own cost.
    #[inline(always)]
    fn end(nanos: &mut u64, clock: u64, start: Option<Instant>) {
        if let Some(t) = start {
            *nanos += 256 * (t.elapsed().as_nanos() as u64).saturating_sub(clock);
        }
    }

    #[inline(always)]
    fn timed<T>(counter: &mut u32, nanos: &mut u64, clock: u64, f: impl FnOnce() -> T) -> T {
        // One call site of `f`, so that it inlines.
        let start = Self::start(counter);
        let r = f();
        Self::end(nanos, clock, start);
        r
    }
}

/// A path's colours: how it reads emitters ([`Radiance`]) and makes a material's BSDF,
/// in RGB or at its wavelengths. The path functions are generic over it, so the RGB path
/// pays nothing for the spectral one.
trait Colours: Radiance {
    /// Material `index` (`material`) at the hit whose surface coordinates `uv()` gives.
    fn bsdf_at<'m>(
        &mut self,
        index: u32,
        material: &'m Material,
        uv: impl FnOnce() -> glam::Vec2,
        slot: &'m mut BsdfSlot,
    ) -> &'m dyn Bsdf;
}

impl Colours for AsRgb {
    #[inline]
    fn bsdf_at<'m>(
        &mut self,
        _: u32,
        material: &'m Material,
        uv: impl FnOnce() -> glam::Vec2,
        slot: &'m mut BsdfSlot,
    ) -> &'m dyn Bsdf {
        material.bsdf_at(uv, slot)
    }
}

impl Colours for AtWavelengths<'_> {
    #[inline]
    fn bsdf_at<'m>(
        &mut self,
        index: u32,
        material: &'m Material,
        uv: impl FnOnce() -> glam::Vec2,
        slot: &'m mut BsdfSlot,
    ) -> &'m dyn Bsdf {
        self.scene.bsdf_at(index, material, uv, &mut self.wl, slot)
    }
}

/// The shading point of one path vertex.
struct Vertex<'a> {
    /// The material's BSDF in the shading frame, for the direction back along the
    /// arriving ray.
    shaded: Shaded<'a>,
    /// Geometric normal on the side of the shading frame.
    ng: Vec3,
    p: Vec3,
    eps: f32,
}

impl Vertex<'_> {
    /// A ray origin off the surface on the side `dir` leaves by.
    fn origin(&self, dir: Vec3) -> Vec3 {
        self.p + self.eps * if dir.dot(self.ng) > 0.0 { self.ng } else { -self.ng }
    }
}

/// The light sample of next-event estimation at a vertex (pbrt-v4's `SampleLd`): one
/// light chosen uniformly and sampled with the vertex's values `smp`; `None` where it
/// cannot contribute (no sample, no radiance, or behind an opaque surface); with the
/// cosine of its direction to the shading normal.
#[inline(always)]
fn light_sample(scene: &Scene, colours: &impl Colours, v: &Vertex, smp: &VertexSamples) -> Option<(LightSample, f32)> {
    let n = scene.lights.len();
    let li = ((smp.light * n as f32) as usize).min(n - 1);
    let frame = &v.shaded.frame;
    let origin = v.origin(frame.n);
    let ls = scene.lights[li].sample_li(li, scene, origin, frame, smp.light_u, colours)?;
    let cos_l = ls.dir.dot(frame.n);
    let transmits = v.shaded.bsdf.flags().contains(BsdfFlags::TRANSMISSION);
    let faces = transmits || (cos_l > 0.0 && ls.dir.dot(v.ng) > 0.0);
    (faces && ls.li_over_pdf.max_element() > 0.0).then_some((ls, cos_l))
}

/// Next-event estimation's contribution (without the path throughput) for the light
/// sample `ls`, the BSDF's value `f` and MIS pdf `bsdf_pdf` for its direction (evaluated
/// with the vertex's BSDF stream, together with the vertex's BSDF sample): the shadow
/// ray, and the two strategies combined by the balance heuristic.
#[inline(always)]
fn shade_light(
    scene: &Scene,
    v: &Vertex,
    (ls, cos_l): &(LightSample, f32),
    (f, bsdf_pdf): (Rgb, f32),
    clocks: &mut Clocks,
    work: &mut Work,
) -> Rgb {
    if f.max_element() <= 0.0 {
        return Rgb::ZERO;
    }
    work.shadow += 1;
    let shadow = Ray { o: v.origin(ls.dir), d: ls.dir };
    if clocks.ray(work, || scene.occluded(&shadow, ls.dist)) {
        return Rgb::ZERO;
    }
    let w = ls.pdf.map_or(1.0, |p| mis(p, bsdf_pdf));
    f * ls.li_over_pdf * (cos_l.abs() * w)
}

/// One path through pixel `(x, y)`, pass `pass`: its radiance times the filter sample's
/// weight.
fn sample_pixel(scene: &Scene, s: &RenderSettings, pixel: u64, x: u32, y: u32, pass: u32, work: &mut Work) -> Rgb {
    let pass_seed = s.seed ^ splitmix(pass as u64);
    let mut rng = stream(pass_seed, pixel);
    // The low-discrepancy points of a pixel run over its passes: their seed has no pass.
    let mut smp = PathSamples::new(scene.sampler, &mut rng, pass, splitmix(s.seed ^ PIXEL_SEED) ^ pixel);
    let (offset, weight) = scene.filter.sample(smp.get2d());
    let (fx, fy) = (x as f32 + 0.5 + offset.x, y as f32 + 0.5 + offset.y);
    let ray = scene.camera.ray(scene.width, scene.height, fx, fy);
    let film = scene.spectra.film;
    let rgb = match &scene.spectral {
        None => trace(scene, s, pixel, pass_seed, ray, &mut smp, &mut AsRgb, work).max(Rgb::ZERO) * film.imaging_ratio,
        Some(spectral) => {
            // The sample's wavelengths from one more value (pbrt-v4 draws it first; only
            // spectral renders draw it, so RGB renders keep their sample values).
            let mut colours = AtWavelengths { scene: spectral, wl: Wavelengths::sample_visible(smp.get1d()) };
            let l = trace(scene, s, pixel, pass_seed, ray, &mut smp, &mut colours, work);
            // One sample's sRGB may be negative in a channel (a wavelength outside that
            // primary's span): kept, as pbrt-v4's film keeps it, or the mean would be
            // biased up (a yellow's blue by 11 %).
            film.to_rgb(l.max(Rgb::ZERO), &colours.wl)
        }
    };
    rgb * weight
}

/// Sets the pixels' low-discrepancy seeds apart from the streams.
const PIXEL_SEED: u64 = 0x2545_f491_4f6c_dd1d;

/// The radiance arriving along the camera ray `ray`.
#[allow(clippy::too_many_arguments)]
fn trace(
    scene: &Scene,
    s: &RenderSettings,
    pixel: u64,
    pass_seed: u64,
    mut ray: Ray,
    smp: &mut PathSamples,
    colours: &mut impl Colours,
    work: &mut Work,
) -> Rgb {
    let mut beta = Rgb::ONE;
    // The product of eta^2 over the refractions so far (pbrt-v4's etaScale).
    let mut eta_scale = 1.0f32;
    let mut radiance = Rgb::ZERO;
    // MIS pdf of the BSDF sample that produced `ray`; None for camera rays and specular
    // bounces, whose emission is counted in full.
    let mut prev_pdf: Option<f32> = None;
    // Shading normal of the vertex `ray` left (for the environment's light pdf).
    let mut prev_ns = Vec3::Z;
    let mut clocks = Clocks { bsdf: pixel as u32, rays: pixel as u32, clock: work.clock_nanos };
    let max_depth = s.max_depth;
    // Up to `max_depth` scattering vertices (0: only the emission the camera sees); the ray
    // the last one samples is still traced for the emission it finds (with its MIS weight),
    // as pbrt-v4's PathIntegrator does: without it the BSDF-sampling share of the lights
    // at the last bounce is lost.
    for depth in 0..=max_depth {
        work.secondary += u64::from(depth > 0);
        let Some(hit) = clocks.ray(work, || scene.intersect(&ray)) else {
            if let Some(env) = &scene.environment {
                let w = prev_pdf.map_or(1.0, |p| mis(p, environment_pdf(scene, prev_ns, ray.d)));
                radiance += beta * colours.environment(env, ray.d) * w;
            }
            break;
        };
        if let Some(e) = emitted(scene, hit.prim, hit.ng, ray.d) {
            let w = prev_pdf.map_or(1.0, |p| mis(p, area_pdf(scene, hit.prim, ray.o, hit.p, hit.ng)));
            radiance += beta * colours.emission(hit.prim, e) * w;
        }
        if depth == max_depth {
            break;
        }
        let vs = smp.vertex();
        let mut slot = crate::scene::BsdfSlot::default();
        let material = scene.material_of(hit.prim);
        let bsdf = colours.bsdf_at(scene.material_index(hit.prim), material, || scene.uv(&hit), &mut slot);
        let flags = bsdf.flags();
        let transmits = flags.contains(BsdfFlags::TRANSMISSION);
        // Opaque surfaces are two-sided: the shading frame faces the arriving ray.
        // Transmissive ones keep the geometric orientation (+z outside).
        let (ng, ns) = if !transmits && ray.d.dot(hit.ng) > 0.0 { (-hit.ng, -hit.ns) } else { (hit.ng, hit.ns) };
        // The frame's x axis along dp/du, as pbrt-v4 orients it, where the material is
        // anisotropic; an isotropic BSDF does not depend on the turn about the normal, and
        // the normal alone gives its frame for less. (Computing the tangent at every vertex
        // cost 7 % more instructions per sample of `single` on benches/speed/spheres.pbrt,
        // inlining the anisotropic branch 2 %; out of line it is 0.4 %.)
        let mut frame = Frame::new(ns);
        if material.is_anisotropic() {
            frame = tangent_frame(scene, &hit, ns);
        }
        let shaded = Shaded::new(bsdf, frame, -ray.d);
        if !transmits && shaded.wi_local().z <= 0.0 {
            break; // shading normal facing away: a black fringe rather than a light leak
        }
        let v = Vertex { shaded, ng, p: hit.p, eps: 1e-4 * (1.0 + hit.p.abs().max_element()) };
        let mut bsdf_rng = bsdf_stream(pass_seed, pixel, depth);
        let u = SampleValues { uc: vs.lobe, u: vs.bsdf_u };
        let mode = TransportMode::Radiance;
        let light = if flags.contains(BsdfFlags::SPECULAR) || scene.lights.is_empty() {
            None
        } else {
            light_sample(scene, colours, &v, &vs)
        };
        // Next-event estimation and the next direction in one BSDF call, which lets the
        // model share work between them.
        let sampled = match &light {
            Some(ls) => {
                let start = clocks.bsdf_start();
                let (fp, bs) = v.shaded.eval_pdf_sample(ls.0.dir, u, mode, &mut bsdf_rng);
                clocks.bsdf_end(work, start);
                radiance += beta * shade_light(scene, &v, ls, fp, &mut clocks, work);
                bs
            }
            None => clocks.bsdf(work, || v.shaded.sample(u, mode, &mut bsdf_rng)),
        };
        let Some(bs) = sampled else {
            break;
        };
        let dir = bs.wo;
        if !transmits && dir.dot(ng) <= 0.0 {
            break;
        }
        beta *= bs.weight;
        if bs.lobe.contains(BsdfFlags::TRANSMISSION) {
            eta_scale *= bs.eta * bs.eta;
        }
        prev_pdf = (!bs.lobe.contains(BsdfFlags::SPECULAR)).then_some(bs.pdf);
        prev_ns = ns;
        ray = Ray { o: v.origin(dir), d: dir };
        if depth >= ROULETTE_DEPTH {
            // On the throughput with the radiance scaling of refractions divided out
            // (pbrt-v4's etaScale): inside glass beta carries 1 / eta^2, which is undone
            // on the way out and says nothing about the path's worth.
            let q = (beta * eta_scale).max_element().min(ROULETTE_MAX);
            if !(vs.roulette < q) {
                break;
            }
            beta /= q;
        }
    }
    radiance
}

/// The shading frame along the surface's `dp/du` (kept out of the path loop: only
/// anisotropic materials need it).
#[inline(never)]
#[cold]
fn tangent_frame(scene: &Scene, hit: &crate::geometry::Hit, ns: Vec3) -> Frame {
    Frame::from_normal_tangent(ns, scene.dpdu(hit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::uniform;

    /// Every (pixel, depth) pair of a pass gets its own stream, far past depth 64.
    #[test]
    fn bsdf_streams_are_distinct_for_every_pixel_and_depth() {
        let mut seen = std::collections::HashSet::new();
        for pixel in 0..70u64 {
            for depth in 0..300u32 {
                let mut s = bsdf_stream(42, pixel, depth);
                let first: [u32; 3] = std::array::from_fn(|_| (uniform(&mut s) * 16_777_216.0) as u32);
                assert!(seen.insert(first), "pixel {pixel} depth {depth} repeats a stream");
            }
        }
    }
}

#[cfg(test)]
mod exact_sum_tests {
    use super::ExactSum;

    /// The conversion is the truncation of `v 2^32` towards zero: against the
    /// float-to-integer conversion for values over the whole exact range, both signs; and
    /// the sum of a list is the sum of the list reversed, bit for bit.
    #[test]
    fn exact_sums_truncate_as_the_conversion_and_do_not_depend_on_order() {
        let mut values = vec![0.0f32, -0.0, 1.0, -1.0, 0.5, 3.0e-10, 5.4e-10, 1e-25, 2.0f32.powi(30), -7.25e8];
        let mut x = 0.123_456_7f64;
        for _ in 0..4000 {
            x = (x * 9301.0 + 49297.0) % 233_280.0;
            let v = (x / 233_280.0 - 0.3) * 10f64.powi((x as i32 % 19) - 10);
            values.push(v as f32);
        }
        for &v in &values {
            let mut s = ExactSum::default();
            s.add(v);
            assert_eq!(s.0, (f64::from(v) * 4_294_967_296.0) as i128, "{v}");
        }
        let (mut a, mut b) = (ExactSum::default(), ExactSum::default());
        values.iter().for_each(|&v| a.add(v));
        values.iter().rev().for_each(|&v| b.add(v));
        assert_eq!(a, b);
        // And it is the sum: the f64 sum of these differs from it by rounding only.
        let f: f64 = values.iter().map(|&v| f64::from(v)).sum();
        assert!((a.value() - f).abs() <= 1e-9 * f.abs().max(1.0), "{} {f}", a.value());
    }
}
