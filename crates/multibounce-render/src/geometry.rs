//! Rays, spheres, triangles and a bounding volume hierarchy over both.
//!
//! The hierarchy is an eight-wide tree of uncompressed SSE nodes (`bvh8.rs`) widened from
//! obvhs's binary PLOC tree over the primitives' boxes (the crate only needs boxes, so
//! spheres and triangles mix); the intersection tests are ours, four primitives at a time
//! on a copy of each leaf's test data (`wide.rs`). On the traversal benchmark (1.3 M
//! triangles, one thread) it is 1.8x the primary and 1.7x the secondary rays per second
//! of obvhs's compressed 8-wide BVH that it replaced in stop 24 (itself 1.14x and 1.56x the
//! hand-written binary SAH BVH before it). Sets of at most 8 primitives skip the tree and
//! are tested four at a time. Tested against brute force and the tests against f64;
//! benchmarked by `cargo bench -p multibounce-render`.

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb as ObAabb;
use std::mem::MaybeUninit;

use crate::bvh8::{Bvh8, LEAF_PRIMITIVES, stack_size};
use crate::wide::Packed4;

/// A ray `o + t d`, `d` normalized.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
}

/// A geometric primitive.
#[derive(Clone, Debug)]
pub enum Primitive {
    Sphere {
        center: Vec3,
        radius: f32,
    },
    /// Vertices and optional per-vertex shading normals.
    Triangle {
        p: [Vec3; 3],
        n: Option<[Vec3; 3]>,
    },
}

/// An intersection.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub p: Vec3,
    /// Geometric normal (outward for spheres, by winding for triangles).
    pub ng: Vec3,
    /// Shading normal (interpolated where the mesh has normals), same side as `ng`.
    pub ns: Vec3,
    pub prim: u32,
    /// Barycentric coordinates `(b1, b2)` of a triangle hit (weights of vertices 1 and 2);
    /// zero for spheres.
    pub bary: glam::Vec2,
    /// The instance the primitive was hit through ([`NO_INSTANCE`] for scene geometry).
    pub instance: u32,
}

/// [`Hit::instance`] of a primitive that is not instanced.
pub const NO_INSTANCE: u32 = u32::MAX;

pub use multibounce::frame::Frame;

/// Axis-aligned box.
#[derive(Clone, Copy, Debug)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Self = Self { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };

    #[must_use]
    pub fn union(self, o: Self) -> Self {
        Self { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    #[must_use]
    pub fn grow(self, p: Vec3) -> Self {
        Self { min: self.min.min(p), max: self.max.max(p) }
    }

    /// The box around this box's corners moved by the affine `m`.
    #[must_use]
    pub fn transformed(&self, m: &glam::Mat4) -> Self {
        (0..8).fold(Self::EMPTY, |b, k| {
            let c = Vec3::new(
                if k & 1 == 0 { self.min.x } else { self.max.x },
                if k & 2 == 0 { self.min.y } else { self.max.y },
                if k & 4 == 0 { self.min.z } else { self.max.z },
            );
            b.grow(m.transform_point3(c))
        })
    }
}

impl Primitive {
    /// The bounding box.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        match self {
            Self::Sphere { center, radius } => {
                Aabb { min: *center - Vec3::splat(*radius), max: *center + Vec3::splat(*radius) }
            }
            Self::Triangle { p, .. } => Aabb::EMPTY.grow(p[0]).grow(p[1]).grow(p[2]),
        }
    }

    /// Surface area.
    #[must_use]
    pub fn area(&self) -> f32 {
        match self {
            Self::Sphere { radius, .. } => 4.0 * std::f32::consts::PI * radius * radius,
            Self::Triangle { p, .. } => 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length(),
        }
    }

    /// Nearest intersection with `t` in `(eps, t_max)`.
    #[must_use]
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32, prim: u32) -> Option<Hit> {
        self.distance(ray, t_max).map(|(t, bary)| self.hit_at(ray, t, bary, prim))
    }

    /// The intersection test alone: the nearest `t` in `(eps, t_max)` and the barycentric
    /// coordinates there (zero for a sphere). The traversal calls this for every candidate
    /// and [`Primitive::hit_at`] once for the nearest.
    #[must_use]
    #[inline]
    pub fn distance(&self, ray: &Ray, t_max: f32) -> Option<(f32, glam::Vec2)> {
        Packed::from(self).distance(ray.o.into(), ray.d.into(), t_max)
    }

    /// The hit record at distance `t` (barycentrics `bary`) found by [`Primitive::distance`].
    #[must_use]
    pub fn hit_at(&self, ray: &Ray, t: f32, bary: glam::Vec2, prim: u32) -> Hit {
        let p = ray.o + t * ray.d;
        match self {
            Self::Sphere { center, radius } => {
                let n = ((p - *center) * (1.0 / *radius)).normalize();
                Hit { t, p, ng: n, ns: n, prim, bary, instance: NO_INSTANCE }
            }
            Self::Triangle { p: v, n } => {
                let ng = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
                let (u, w) = (bary.x, bary.y);
                let ns = match n {
                    Some(n) => {
                        let s = (n[0] * (1.0 - u - w) + n[1] * u + n[2] * w).normalize();
                        if s.is_finite() { if s.dot(ng) < 0.0 { -s } else { s } } else { ng }
                    }
                    None => ng,
                };
                Hit { t, p, ng, ns, prim, bary, instance: NO_INSTANCE }
            }
        }
    }
}

impl Primitive {
    /// The surface's `dp/du` at `hit` (not normalised), as pbrt-v4 parameterises it: a
    /// sphere by `u = phi / 2 pi` about its `z` axis (`dpdu = 2 pi (-y, x, 0)` about the
    /// centre; at a pole, where it vanishes, pbrt-v4's nudge `x = 1e-5 r`), a triangle by
    /// its vertices' `uv` (`uv` of the mesh, else pbrt-v4's default `(0,0), (1,0), (1,1)`);
    /// a triangle whose `uv` are degenerate gets a tangent of its plane.
    #[must_use]
    pub fn dpdu(&self, hit: &Hit, uv: Option<&[glam::Vec2; 3]>) -> Vec3 {
        match self {
            Self::Sphere { center, radius } => {
                let d = hit.p - *center;
                let x = if d.x == 0.0 && d.y == 0.0 { 1e-5 * radius } else { d.x };
                std::f32::consts::TAU * Vec3::new(-d.y, x, 0.0)
            }
            Self::Triangle { p, .. } => {
                let t = uv.copied().unwrap_or([glam::Vec2::ZERO, glam::Vec2::X, glam::Vec2::ONE]);
                let (duv02, duv12) = (t[0] - t[2], t[1] - t[2]);
                let (dp02, dp12) = (p[0] - p[2], p[1] - p[2]);
                let det = duv02.x * duv12.y - duv02.y * duv12.x;
                let dpdu = (duv12.y * dp02 - duv02.y * dp12) * (1.0 / det);
                let dpdv = (duv02.x * dp12 - duv12.x * dp02) * (1.0 / det);
                if det.abs() < 1e-9 || !(dpdu.cross(dpdv).length_squared() > 0.0) || !dpdu.is_finite() {
                    return Frame::new((p[1] - p[0]).cross(p[2] - p[0]).normalize_or(Vec3::Z)).t;
                }
                dpdu
            }
        }
    }
}

/// The smallest distance a hit may have (scaled by the radius for spheres larger than 1):
/// the one-primitive tests here and the four-wide ones (`wide.rs`) share it.
pub(crate) const EPS: f32 = 1e-4;

/// What the intersection test reads of a primitive, 48 bytes: a triangle's first vertex and
/// two edges, or a sphere's centre and radius (`e1.x`; `e2` NaN marks a sphere). The
/// hierarchy keeps a copy in its leaf order, so that the candidates of a leaf lie next to
/// each other in memory.
#[derive(Clone, Copy, Debug)]
struct Packed {
    a: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
}

impl From<&Primitive> for Packed {
    #[inline]
    fn from(p: &Primitive) -> Self {
        match p {
            Primitive::Sphere { center, radius } => {
                Self { a: (*center).into(), e1: Vec3A::new(*radius, 0.0, 0.0), e2: Vec3A::NAN }
            }
            Primitive::Triangle { p, .. } => {
                Self { a: p[0].into(), e1: (p[1] - p[0]).into(), e2: (p[2] - p[0]).into() }
            }
        }
    }
}

impl Packed {
    /// See [`Primitive::distance`]: the ray `o + t d` (converted once per query).
    #[inline]
    fn distance(&self, o: Vec3A, d: Vec3A, t_max: f32) -> Option<(f32, glam::Vec2)> {
        if self.e2.x.is_nan() {
            let (center, radius) = (self.a, self.e1.x);
            let oc = o - center;
            let b = oc.dot(d);
            let c = oc.length_squared() - radius * radius;
            let disc = b * b - c;
            if disc < 0.0 {
                return None;
            }
            let s = disc.sqrt();
            let t = if -b - s > EPS * radius.max(1.0) { -b - s } else { -b + s };
            return (t > EPS * radius.max(1.0) && t < t_max).then_some((t, glam::Vec2::ZERO));
        }
        // Cramer's rule for o + t d = a + u e1 + v e2 with n = e1 x e2, c = a - o and
        // r = d x c: t = (c.n) / (d.n), u = -(r.e2) / (d.n), v = (r.e1) / (d.n). The inside
        // tests are combined without short-circuits (no branches to mispredict).
        let n = self.e1.cross(self.e2);
        let c = self.a - o;
        let r = d.cross(c);
        let dn = d.dot(n);
        let inv = 1.0 / dn;
        let u = -r.dot(self.e2) * inv;
        let v = r.dot(self.e1) * inv;
        if !((dn.abs() >= 1e-12) & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0)) {
            return None;
        }
        let t = c.dot(n) * inv;
        (t > EPS && t < t_max).then_some((t, glam::Vec2::new(u, v)))
    }
}

/// Bounding volume hierarchy over primitives (or boxes): an eight-wide tree of uncompressed
/// nodes (`bvh8.rs`) built from obvhs's binary PLOC tree, its leaves (at most eight
/// primitives) tested four at a time (`wide.rs`; a leaf's eight triangles at once with AVX2).
///
/// Only boxes that can be hit (finite, `min <= max`) enter the tree. A walk's stack is a
/// fixed array for trees of at most 48 levels and is sized to the tree on the heap for
/// deeper ones (hundreds of copies of one primitive make such a chain). At most 8
/// primitives skip the tree and are all tested four at a time.
#[derive(Clone, Debug)]
pub struct Bvh {
    tree: Bvh8,
    /// Primitive hierarchies: every leaf's primitives in groups of four (the leaf keeps
    /// where); a small set: all of them, no tree.
    groups: Packed4,
    /// Box hierarchies: the leaves' entries (a leaf keeps its first and its count).
    entries: Vec<u32>,
    /// Walk with a stack on the heap (the tree is deeper than `FIXED_DEPTH`).
    deep: bool,
    /// At most `SMALL` primitives: `groups` searched whole, no tree.
    small: bool,
    /// The instructions `distance` walks with.
    simd: Simd,
}

/// The instructions a hierarchy's walk uses, chosen at run time: the default build is
/// portable (x86-64-v2: SSE4.2), and on a CPU with AVX2 and FMA the primitives'
/// hierarchies are walked by code compiled for them (the node test in one group of eight
/// lanes with fused multiply-subtracts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// SSE through glam, four lanes: every x86-64-v2 CPU (and other targets' glam).
    Portable,
    /// AVX2 and FMA, eight lanes.
    Avx2Fma,
}

impl Simd {
    /// The widest this CPU runs.
    #[must_use]
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            return Self::Avx2Fma;
        }
        Self::Portable
    }

    /// `portable` or `avx2+fma`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Avx2Fma => "avx2+fma",
        }
    }
}

/// Deepest tree walked with a fixed stack (uninitialised, so its size costs nothing as long
/// as the frame stays below a page: 2.7 KB; 128 levels, 7 KB, made every query probe the
/// stack page: 1.1 % of `benches/speed/spheres.pbrt`). Real scenes stay far below it (the
/// traversal benchmark's 1.3 M triangles: 8 levels); copies of one primitive make a chain
/// about a seventh as many levels deep as there are copies (1000 copies: 145 levels).
const FIXED_DEPTH: usize = 48;

/// Hierarchies of at most this many primitives (one node) are searched by testing each,
/// four at a time: on `benches/speed/spheres.pbrt` (7 primitives) one at a time was 1.10x
/// the samples per second of the tree.
const SMALL: usize = 8;

impl Bvh {
    /// Builds the hierarchy.
    #[must_use]
    pub fn build(prims: &[Primitive]) -> Self {
        // Primitives `indices` (in the caller's order, so that of two hits at the same
        // distance the primitive listed first is found) as the groups' test data.
        let split = |indices: &[u32]| {
            let (mut triangles, mut spheres) = (Vec::new(), Vec::new());
            for &e in indices {
                let p = Packed::from(&prims[e as usize]);
                if p.e2.x.is_nan() { spheres.push((e, p.a, p.e1.x)) } else { triangles.push((e, [p.a, p.e1, p.e2])) }
            }
            (triangles, spheres)
        };
        let usable: Vec<u32> = (0..prims.len() as u32).filter(|&i| usable(&prims[i as usize].bounds())).collect();
        if usable.len() <= SMALL {
            let (triangles, spheres) = split(&usable);
            let groups = Packed4::new(&triangles, &spheres);
            return Self {
                tree: Bvh8::default(),
                groups,
                entries: Vec::new(),
                deep: false,
                small: true,
                simd: Simd::detect(),
            };
        }
        let boxes: Vec<ObAabb> = usable.iter().map(|&i| ob_box(&prims[i as usize].bounds())).collect();
        let mut groups = Packed4::default();
        let tree = Bvh8::build(&boxes, LEAF_PRIMITIVES, |leaf| {
            let mut indices: Vec<u32> = leaf.iter().map(|&k| usable[k as usize]).collect();
            indices.sort_unstable();
            let (triangles, spheres) = split(&indices);
            groups.add(&triangles, &spheres)
        });
        let deep = tree.depth() > FIXED_DEPTH;
        Self { tree, groups, entries: Vec::new(), deep, small: false, simd: Simd::detect() }
    }

    /// A hierarchy over boxes (leaf entries index `bounds`): the instances' top level.
    #[must_use]
    pub fn build_boxes(bounds: &[Aabb]) -> Self {
        let kept: Vec<u32> = (0..bounds.len() as u32).filter(|&i| usable(&bounds[i as usize])).collect();
        let boxes: Vec<ObAabb> = kept.iter().map(|&i| ob_box(&bounds[i as usize])).collect();
        let mut entries = Vec::with_capacity(kept.len());
        // One box per leaf: each instance's own tree is costlier than a box test.
        let tree = Bvh8::build(&boxes, 1, |leaf| {
            let first = entries.len() as u32;
            entries.extend(leaf.iter().map(|&k| kept[k as usize]));
            [first, leaf.len() as u32]
        });
        let deep = tree.depth() > FIXED_DEPTH;
        Self { tree, groups: Packed4::default(), entries, deep, small: false, simd: Simd::Portable }
    }

    /// The nearest hit along `ray` before `t_max` (`prims` as built).
    #[must_use]
    pub fn intersect(&self, prims: &[Primitive], ray: &Ray, t_max: f32) -> Option<Hit> {
        let (i, t, bary) = self.distance(ray, t_max, false)?;
        Some(prims[i as usize].hit_at(ray, t, bary, i))
    }

    /// Whether anything blocks the segment `(eps, t_max)` along `ray`.
    #[must_use]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.distance(ray, t_max, true).is_some()
    }

    /// The nearest (with `any`: the first found) primitive along `ray` before `t_max`, as
    /// `(index, t, barycentrics)` for [`Primitive::hit_at`]; for a hierarchy made by
    /// [`Bvh::build`].
    #[must_use]
    pub fn distance(&self, ray: &Ray, t_max: f32, any: bool) -> Option<(u32, f32, glam::Vec2)> {
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx2Fma {
            // SAFETY: `simd` is `Avx2Fma` only where the CPU has both (`Simd::detect`).
            return unsafe { self.distance_avx2(ray, t_max, any) };
        }
        self.distance_with::<false>(ray, t_max, any)
    }

    /// [`Bvh::distance`] compiled for AVX2 and FMA.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn distance_avx2(&self, ray: &Ray, t_max: f32, any: bool) -> Option<(u32, f32, glam::Vec2)> {
        self.distance_with::<true>(ray, t_max, any)
    }

    #[inline(always)]
    fn distance_with<const AVX: bool>(&self, ray: &Ray, t_max: f32, any: bool) -> Option<(u32, f32, glam::Vec2)> {
        let (o, d) = (Vec3A::from(ray.o), Vec3A::from(ray.d));
        if self.small {
            // A tree of one node: testing every primitive is cheaper than the node test.
            return self.groups.distance(o, d, t_max, any);
        }
        // The leaf test inlined into the walk: 1.05-1.1x the rays per second of a call.
        self.walk::<_, AVX>(
            o,
            d,
            t_max,
            any,
            // SAFETY: `build` gave each leaf the runs that `groups.add` returned (and with
            // `AVX` the caller has AVX2).
            #[inline(always)]
            |runs, t| unsafe {
                #[cfg(target_arch = "x86_64")]
                if AVX {
                    return self.groups.leaf_distance_avx(runs, o, d, t, any);
                }
                self.groups.leaf_distance(runs, o, d, t, any)
            },
        )
    }

    /// Which instructions the walk uses ([`Simd::detect`]'s choice when built).
    #[must_use]
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// The hierarchy walked with `simd` instead: [`Simd::Portable`] always works; a wider
    /// choice the CPU lacks falls back to it. For benchmarks and tests that compare the
    /// two on one machine.
    #[must_use]
    pub fn with_simd(mut self, simd: Simd) -> Self {
        self.simd = if simd == Simd::detect() { simd } else { Simd::Portable };
        self
    }

    /// The traversal with `leaf(entry, t_max)` testing one leaf entry (a primitive, or an
    /// instance for the top level): `Some((t, data))` for a hit nearer than `t_max`. Returns
    /// the nearest hit's `(entry, t, data)`, or with `any` the first one found; for a
    /// hierarchy made by [`Bvh::build_boxes`].
    pub fn traverse_with<T>(
        &self,
        ray: &Ray,
        t_max: f32,
        any: bool,
        mut leaf: impl FnMut(u32, f32) -> Option<(f32, T)>,
    ) -> Option<(u32, f32, T)> {
        let (o, d) = (Vec3A::from(ray.o), Vec3A::from(ray.d));
        self.walk::<_, false>(o, d, t_max, any, |[first, count], t_max| {
            let mut best = None;
            let mut t_max = t_max;
            for &entry in &self.entries[first as usize..(first + count) as usize] {
                if let Some((t, data)) = leaf(entry, t_max) {
                    t_max = t;
                    best = Some((entry, t, data));
                    if any {
                        break;
                    }
                }
            }
            best
        })
    }

    /// The tree's walk with a fixed stack, or one on the heap for a deep tree.
    #[inline(always)]
    fn walk<T, const AVX: bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        t_max: f32,
        any: bool,
        leaf: impl FnMut([u32; 2], f32) -> Option<(u32, f32, T)>,
    ) -> Option<(u32, f32, T)> {
        if self.deep {
            let mut stack = vec![MaybeUninit::uninit(); stack_size(self.tree.depth())];
            return self.tree.walk::<T, AVX>(&mut stack, o, d, t_max, any, leaf);
        }
        let mut stack = [MaybeUninit::uninit(); stack_size(FIXED_DEPTH)];
        self.tree.walk::<T, AVX>(&mut stack, o, d, t_max, any, leaf)
    }
}

/// Whether a box can be hit: finite, `min <= max`.
fn usable(b: &Aabb) -> bool {
    b.min.is_finite() && b.max.is_finite() && b.min.cmple(b.max).all()
}

/// The box in obvhs's type.
fn ob_box(b: &Aabb) -> ObAabb {
    ObAabb::new(b.min.into(), b.max.into())
}

/// Brute-force nearest hit (the reference the BVH is tested against).
#[must_use]
pub fn intersect_all(prims: &[Primitive], ray: &Ray, t_max: f32) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut t = t_max;
    for (i, p) in prims.iter().enumerate() {
        if let Some(h) = p.intersect(ray, t, i as u32) {
            t = h.t;
            best = Some(h);
        }
    }
    best
}

#[cfg(test)]
mod bvh_tests {
    use super::*;

    /// Random spheres and triangles, and rays through their region.
    fn scene(seed: u64, n: usize) -> (Vec<Primitive>, Vec<Ray>) {
        let mut rng = multibounce::sampling::stream(seed, 0);
        let mut u = || multibounce::sampling::uniform(&mut rng);
        let mut prims = Vec::new();
        for _ in 0..n {
            let c = Vec3::new(u() * 10.0 - 5.0, u() * 10.0 - 5.0, u() * 10.0 - 5.0);
            if u() < 0.5 {
                prims.push(Primitive::Sphere { center: c, radius: 0.05 + 0.2 * u() });
            } else {
                let e = |u: &mut dyn FnMut() -> f32| Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5);
                prims.push(Primitive::Triangle { p: [c, c + e(&mut u), c + e(&mut u)], n: None });
            }
        }
        // Half the rays aimed at a primitive's box centre, half anywhere.
        let rays = (0..2000)
            .map(|k| {
                let o = Vec3::new(u() * 12.0 - 6.0, -8.0, u() * 12.0 - 6.0);
                let target = if k % 2 == 0 {
                    {
                        let b = prims[((u() * n as f32) as usize).min(n - 1)].bounds();
                        0.5 * (b.min + b.max)
                    }
                } else {
                    Vec3::new(u() * 10.0 - 5.0, 0.0, u() * 10.0 - 5.0)
                };
                Ray { o, d: (target - o).normalize() }
            })
            .collect();
        (prims, rays)
    }

    /// The hierarchy finds the primitive brute force finds, nearest and any-hit, at 1 and 8
    /// primitives (searched without the tree), 9, 600 and 5000, walked with the fixed stack
    /// and with the heap stack of deep trees (forced here: no random scene is that deep). A
    /// traversal that dropped stack entries (the old hand-written BVH did, when its stack
    /// was full) fails this. Every walk this CPU runs (the portable one and, where the CPU
    /// has them, AVX2 and FMA) is checked, and the two find the same hit to the bit.
    #[test]
    fn the_hierarchy_finds_what_brute_force_finds() {
        for (seed, n) in [(3, 600), (4, 9), (5, 1), (6, SMALL), (9, 5000)] {
            let (prims, rays) = scene(seed, n);
            let fixed = Bvh::build(&prims);
            assert!(!fixed.deep);
            assert_eq!(fixed.simd(), Simd::detect());
            let heap = Bvh { deep: true, ..fixed.clone() };
            let portable = fixed.clone().with_simd(Simd::Portable);
            let heap_portable = heap.clone().with_simd(Simd::Portable);
            for ray in &rays {
                for any in [false, true] {
                    let bits = |b: &Bvh| {
                        b.distance(ray, f32::INFINITY, any)
                            .map(|(i, t, u)| (i, t.to_bits(), u.x.to_bits(), u.y.to_bits()))
                    };
                    assert_eq!(bits(&fixed), bits(&portable), "{n} primitives: the two walks differ");
                }
            }
            let mut found = 0;
            for bvh in [&fixed, &heap, &portable, &heap_portable] {
                for ray in &rays {
                    let (a, b) = (bvh.intersect(&prims, ray, f32::INFINITY), intersect_all(&prims, ray, f32::INFINITY));
                    assert_eq!(a.map(|h| h.prim), b.map(|h| h.prim), "{n} primitives");
                    assert_eq!(bvh.occluded(ray, f32::INFINITY), b.is_some());
                    if let Some(h) = b {
                        // Shortened before the nearest hit: nothing.
                        assert!(bvh.intersect(&prims, ray, 0.999 * h.t).is_none());
                    }
                    found += usize::from(a.is_some());
                }
            }
            assert!(found > 1000, "{found} hits of {n} primitives");
        }
    }

    /// A thousand copies of one sphere among other primitives (a scene file can repeat a
    /// shape) make a tree deeper than the fixed stack: it is walked with the heap stack and
    /// finds the nearest distance brute force finds (which copy is found may differ).
    #[test]
    fn copies_of_one_primitive_make_a_deep_tree_that_still_finds_every_hit() {
        let (mut prims, rays) = scene(10, 600);
        let copy = Primitive::Sphere { center: Vec3::new(0.5, 0.0, 0.5), radius: 0.7 };
        prims.extend(std::iter::repeat_n(copy, 1000));
        let bvh = Bvh::build(&prims);
        assert!(bvh.deep, "depth {}", bvh.tree.depth());
        let mut found = 0;
        for ray in &rays {
            let (a, b) = (bvh.intersect(&prims, ray, f32::INFINITY), intersect_all(&prims, ray, f32::INFINITY));
            assert_eq!(a.map(|h| h.t.to_bits()), b.map(|h| h.t.to_bits()));
            assert_eq!(bvh.occluded(ray, f32::INFINITY), b.is_some());
            found += usize::from(a.is_some());
        }
        assert!(found > 500, "{found} hits");
    }

    /// The four-wide search of small sets finds what testing each primitive alone finds,
    /// bit for bit (entry, `t`, barycentrics), for every count from 1 to [`SMALL`] (so both
    /// full and part-filled groups of four), with `t_max` just short of the hit, from
    /// outside and from inside spheres (the far root), and for four copies of one triangle
    /// (equal `t`: the first listed wins, as one at a time).
    #[test]
    fn four_at_a_time_is_one_at_a_time() {
        for n in 1..=SMALL + 1 {
            let (mut prims, mut rays) = if n <= SMALL { scene(20 + n as u64, n) } else { scene(20, 1) };
            if n > SMALL {
                let t = Primitive::Triangle {
                    p: [Vec3::new(-3.0, 0.0, -3.0), Vec3::new(3.0, 0.0, -3.0), Vec3::Z * 3.0],
                    n: None,
                };
                prims = vec![t; 4];
            }
            let mut rng = multibounce::sampling::stream(n as u64, 1);
            let mut u = || 2.0 * multibounce::sampling::uniform(&mut rng) - 1.0;
            for p in prims.clone() {
                if let Primitive::Sphere { center, .. } = p {
                    rays.extend((0..200).map(|_| Ray { o: center, d: Vec3::new(u(), u(), u()).normalize() }));
                }
            }
            let bvh = Bvh::build(&prims);
            assert!(bvh.small, "searched without the tree");
            let small = &bvh.groups;
            let one_at_a_time = |ray: &Ray, t_max: f32| {
                let mut best = None;
                let mut t_max = t_max;
                for (i, p) in prims.iter().enumerate() {
                    if let Some((t, bary)) = p.distance(ray, t_max) {
                        (t_max, best) = (t, Some((i as u32, t, bary)));
                    }
                }
                best
            };
            let mut found = 0;
            for ray in &rays {
                let (o, d) = (Vec3A::from(ray.o), Vec3A::from(ray.d));
                let want = one_at_a_time(ray, f32::INFINITY);
                let got = small.distance(o, d, f32::INFINITY, false);
                assert_eq!(
                    got.map(|h| (h.0, h.1.to_bits(), h.2.x.to_bits(), h.2.y.to_bits())),
                    want.map(|h| (h.0, h.1.to_bits(), h.2.x.to_bits(), h.2.y.to_bits())),
                    "{n} primitives"
                );
                assert_eq!(small.distance(o, d, f32::INFINITY, true).is_some(), want.is_some());
                if let Some((_, t, _)) = want {
                    assert!(small.distance(o, d, t, false).is_none());
                    assert!(small.distance(o, d, t, true).is_none());
                    found += 1;
                }
            }
            assert!(found > if n > SMALL { 100 } else { 300 }, "{found} hits of {} primitives", prims.len());
            if n > SMALL {
                assert!(rays.iter().any(|r| one_at_a_time(r, f32::INFINITY).is_some_and(|h| h.0 == 0)));
            }
        }
    }

    /// The triangle and sphere tests against the same intersections solved in f64 (a
    /// linear solve for the triangle, the quadratic for the sphere): hit or miss agree
    /// wherever the ray passes more than 1e-4 (in barycentrics or radii) from an edge, and
    /// where both hit, `t` and the barycentrics agree to 1e-4.
    #[test]
    fn the_intersection_tests_agree_with_f64() {
        let mut rng = multibounce::sampling::stream(11, 0);
        let mut u = || f64::from(multibounce::sampling::uniform(&mut rng));
        let (mut hits, mut checked) = (0, 0);
        for _ in 0..20000 {
            let mut v3 = |s: f64| [s * (u() - 0.5), s * (u() - 0.5), s * (u() - 0.5)];
            let (o, target, p0, p1, p2) = (v3(8.0), v3(1.0), v3(2.0), v3(2.0), v3(2.0));
            let f = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
            let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            let cross = |a: [f64; 3], b: [f64; 3]| {
                [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
            };
            let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            let d = sub(target, o);
            let len = dot(d, d).sqrt();
            let d = [d[0] / len, d[1] / len, d[2] / len];
            // Use the f32-rounded inputs in f64 so that only the arithmetic differs.
            let g = |a: [f64; 3]| {
                let v = f(a);
                [f64::from(v.x), f64::from(v.y), f64::from(v.z)]
            };
            let (o, d, p0, p1, p2) = (g(o), g(d), g(p0), g(p1), g(p2));
            let ray = Ray { o: f(o), d: f(d) };
            // Triangle: o + t d = p0 + b1 e1 + b2 e2 by Cramer's rule.
            let (e1, e2) = (sub(p1, p0), sub(p2, p0));
            let m = [-d[0], -d[1], -d[2]];
            let det = dot(m, cross(e1, e2));
            let rhs = sub(o, p0);
            let t = dot(rhs, cross(e1, e2)) / det;
            let b1 = dot(m, cross(rhs, e2)) / det;
            let b2 = dot(m, cross(e1, rhs)) / det;
            let margin = b1.min(b2).min(1.0 - b1 - b2);
            let tri = Primitive::Triangle { p: [f(p0), f(p1), f(p2)], n: None };
            let got = tri.distance(&ray, f32::INFINITY);
            if margin.abs() > 1e-4 && t.abs() > 1e-3 {
                checked += 1;
                let expect = margin > 0.0 && t > 0.0;
                assert_eq!(got.is_some(), expect, "t {t} bary {b1} {b2}");
                if let Some((tt, bary)) = got {
                    hits += 1;
                    assert!((f64::from(tt) - t).abs() < 1e-4 * t.max(1.0), "t {tt} vs {t}");
                    assert!((f64::from(bary.x) - b1).abs() < 1e-4 && (f64::from(bary.y) - b2).abs() < 1e-4);
                }
            }
            // Sphere at p0, radius 0.5 + |e1| / 4.
            let radius = f64::from((0.5 + dot(e1, e1).sqrt() / 4.0) as f32);
            let oc = sub(o, p0);
            let (b, c) = (dot(oc, d), dot(oc, oc) - radius * radius);
            let disc = b * b - c;
            let sphere = Primitive::Sphere { center: f(p0), radius: radius as f32 };
            let got = sphere.distance(&ray, f32::INFINITY);
            if disc.abs() > 1e-4 * radius * radius {
                let near = if disc > 0.0 {
                    [-b - disc.sqrt(), -b + disc.sqrt()].into_iter().find(|&t| t > 1e-3)
                } else {
                    None
                };
                assert_eq!(got.is_some(), near.is_some(), "sphere disc {disc}");
                if let (Some((tt, _)), Some(t)) = (got, near) {
                    assert!((f64::from(tt) - t).abs() < 1e-4 * t.max(1.0), "sphere t {tt} vs {t}");
                }
            }
        }
        assert!(checked > 15000 && hits > 2000, "{checked} checked, {hits} hits");
    }

    /// Boxes that cannot be hit (an empty prototype's, a non-finite one) stay out of the
    /// tree; the others keep their indices; no boxes at all is an empty hierarchy.
    #[test]
    fn unusable_boxes_are_left_out() {
        let unit = Aabb { min: Vec3::splat(-1.0), max: Vec3::splat(1.0) };
        let far = Aabb { min: Vec3::new(-1.0, 9.0, -1.0), max: Vec3::new(1.0, 11.0, 1.0) };
        let nan = Aabb { min: Vec3::splat(f32::NAN), max: Vec3::ONE };
        let bvh = Bvh::build_boxes(&[Aabb::EMPTY, unit, nan, far]);
        let mut kept = bvh.entries.clone();
        kept.sort_unstable();
        assert_eq!(kept, [1, 3]);
        let ray = Ray { o: Vec3::new(0.0, -5.0, 0.0), d: Vec3::Y };
        let mut seen = Vec::new();
        let _ = bvh.traverse_with(&ray, f32::INFINITY, false, |i, _| {
            seen.push(i);
            None::<(f32, ())>
        });
        seen.sort_unstable();
        assert_eq!(seen, [1, 3]);
        let empty = Bvh::build_boxes(&[Aabb::EMPTY]);
        assert!(
            empty.traverse_with(&ray, f32::INFINITY, false, |_, _| -> Option<(f32, ())> { unreachable!() }).is_none()
        );
    }

    /// The depth measure counts node levels: a handful of boxes fit in the root; a few
    /// hundred take a few levels, and the fixed stack is enough for them.
    #[test]
    fn depth_counts_levels() {
        let boxes = |n: usize| -> Vec<Aabb> { scene(7, n).0.iter().map(Primitive::bounds).collect() };
        assert_eq!(Bvh::build_boxes(&boxes(1)).tree.depth(), 1);
        assert_eq!(Bvh::build_boxes(&boxes(4)).tree.depth(), 1);
        assert_eq!(Bvh::build_boxes(&[]).tree.depth(), 0);
        let d = Bvh::build_boxes(&boxes(600)).tree.depth();
        assert!((4..=FIXED_DEPTH).contains(&d), "depth {d}");
    }
}
