//! The traversal benchmark's scene and rays (issue 16), shared by
//! `benches/traversal.rs` and `multibounce report`: a displaced sphere of 1.3 million
//! triangles (an icosahedron subdivided 8 times, its radius modulated by products of
//! sines), primary rays from a pinhole camera and diffuse secondary rays from their hits.

use crate::geometry::{Bvh, Primitive, Ray, Simd};
use glam::Vec3;
use multibounce::sampling::{stream, uniform};
use std::collections::HashMap;
use std::time::Instant;

/// The displaced sphere subdivided `levels` times: vertices and triangles (`20 4^levels`).
#[must_use]
pub fn displaced_sphere(levels: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(4 * f.len());
        for [a, b, c] in f {
            let mut m = |i: u32, j: u32| {
                *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    v.push(((v[i as usize] + v[j as usize]) * 0.5).normalize());
                    (v.len() - 1) as u32
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    for p in &mut v {
        let r = 1.0
            + 0.06 * (9.0 * p.x).sin() * (11.0 * p.y).sin() * (7.0 * p.z).sin()
            + 0.015 * (41.0 * p.x + 3.0 * p.z).sin();
        *p *= r;
    }
    (v, f)
}

/// The mesh as primitives (no shading normals).
#[must_use]
pub fn primitives(v: &[Vec3], f: &[[u32; 3]]) -> Vec<Primitive> {
    f.iter().map(|t| Primitive::Triangle { p: t.map(|i| v[i as usize]), n: None }).collect()
}

/// One ray per pixel of a `w x h` pinhole camera 3.5 units from the sphere, 40 degrees
/// across: coherent primary rays.
#[must_use]
pub fn camera_rays(w: usize, h: usize) -> Vec<Ray> {
    let eye = Vec3::new(0.0, -3.5, 0.3);
    let half = 20f32.to_radians().tan();
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
            let d = Vec3::new((2.0 * x / w as f32 - 1.0) * half, 1.0, (1.0 - 2.0 * y / h as f32) * half);
            Ray { o: eye, d: d.normalize() }
        })
        .collect()
}

/// From every hit of `primary`, a ray cosine-distributed about the geometric normal that
/// faces it (a diffuse bounce): incoherent secondary rays.
#[must_use]
pub fn diffuse_rays(bvh: &Bvh, prims: &[Primitive], primary: &[Ray], seed: u64) -> Vec<Ray> {
    let mut rng = stream(seed, 0);
    primary
        .iter()
        .filter_map(|r| bvh.intersect(prims, r, f32::INFINITY).map(|hit| (r, hit)))
        .map(|(r, hit)| {
            let n = if hit.ng.dot(r.d) > 0.0 { -hit.ng } else { hit.ng };
            let (a, b) = n.any_orthonormal_pair();
            let (u1, u2) = (uniform(&mut rng), uniform(&mut rng));
            let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
            let rr = u1.sqrt();
            let d = (a * (rr * c) + b * (rr * s) + n * (1.0 - u1).max(0.0).sqrt()).normalize();
            Ray { o: hit.p + n * 1e-4, d }
        })
        .collect()
}

/// Shoots `rays` on this thread: (seconds, hits, mean hit distance).
///
/// Each ray's nearest hit is found as [`Bvh::distance`] finds it (the primitive, its
/// distance and barycentrics: what Embree's `rtcIntersect1` returns in
/// `benches/speed/embree_traversal.c`, but for the normal). The hit record
/// ([`Primitive::hit_at`]: position and normals, from the mesh) is not timed, as the Embree
/// program does not read its mesh back either. With it, the primary rays took 1.3x as long
/// (it reads each hit's triangle from a second array of 130 MB: a cache miss per hit), the
/// secondary rays (5 % of them hit) 1.0-1.1x. Never inlined, so that a profile can count
/// one pass alone (`examples/walk.rs`).
#[must_use]
#[inline(never)]
pub fn shoot(bvh: &Bvh, rays: &[Ray]) -> (f64, usize, f64) {
    let start = Instant::now();
    let (mut hits, mut sum_t) = (0usize, 0.0f64);
    for r in rays {
        if let Some((_, t, _)) = bvh.distance(r, f32::INFINITY, false) {
            hits += 1;
            sum_t += f64::from(t);
        }
    }
    (start.elapsed().as_secs_f64(), hits, sum_t / hits.max(1) as f64)
}

/// The benchmark's scene and rays: the mesh, its hierarchy (and its build time), the
/// primary rays of a `side x side` camera and the diffuse rays from their hits.
pub struct Setup {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub bvh: Bvh,
    pub build_seconds: f64,
    pub primary: Vec<Ray>,
    pub secondary: Vec<Ray>,
}

impl Setup {
    /// The mesh subdivided `levels` times (8: 1.3 million triangles) and `side^2` camera rays.
    #[must_use]
    pub fn new(levels: u32, side: usize) -> Self {
        let (vertices, triangles) = displaced_sphere(levels);
        let prims = primitives(&vertices, &triangles);
        let start = Instant::now();
        let bvh = Bvh::build(&prims);
        let build_seconds = start.elapsed().as_secs_f64();
        let primary = camera_rays(side, side);
        let secondary = diffuse_rays(&bvh, &prims, &primary, 16);
        Self { vertices, triangles, bvh, build_seconds, primary, secondary }
    }

    /// `(rays, simd, count, hits, mean hit distance, M rays/s)` for the primary and the
    /// secondary rays, walked with every [`Simd`] this CPU runs (the widest first, then
    /// the portable walk: both in one run, interleaved), best of three passes on this
    /// thread.
    #[must_use]
    pub fn measure(&self) -> Vec<(&'static str, Simd, usize, usize, f64, f64)> {
        let portable = (self.bvh.simd() != Simd::Portable).then(|| self.bvh.clone().with_simd(Simd::Portable));
        let walks: Vec<(Simd, &Bvh)> =
            std::iter::once((self.bvh.simd(), &self.bvh)).chain(portable.iter().map(|b| (Simd::Portable, b))).collect();
        let mut out = Vec::new();
        for (label, rays) in [("primary", &self.primary), ("secondary", &self.secondary)] {
            let mut best = vec![(f64::INFINITY, 0usize, 0.0f64); walks.len()];
            for _ in 0..3 {
                for (b, (_, bvh)) in best.iter_mut().zip(&walks) {
                    let r = shoot(bvh, rays);
                    if r.0 < b.0 {
                        *b = r;
                    }
                }
            }
            for ((simd, _), (secs, hits, mean_t)) in walks.iter().zip(best) {
                out.push((label, *simd, rays.len(), hits, mean_t, rays.len() as f64 / secs / 1e6));
            }
        }
        out
    }
}
