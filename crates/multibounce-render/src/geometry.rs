//! Rays, spheres, triangles and a bounding volume hierarchy over both.
//!
//! The hierarchy is obvhs's compressed 8-wide BVH over the primitives' boxes (the crate is
//! glam-based and only needs boxes, so spheres and triangles mix); the intersection tests
//! are ours, on a copy of each primitive's test data in the tree's leaf order. It replaced
//! a hand-written binary SAH BVH in issue 16: on the traversal benchmark (1.3 M triangles,
//! one thread) 1.14x the primary and 1.56x the secondary rays per second, and a 2.2x faster
//! build. Sets of at most 8 primitives skip the tree and are tested four at a time
//! (`wide.rs`). Tested against brute force and the tests against f64; benchmarked by
//! `cargo bench -p multibounce-render`.

use glam::{UVec2, Vec3, Vec3A};
use obvhs::aabb::Aabb as ObAabb;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh;
use obvhs::faststack::{FastStack, HeapStack, StackStack};
use obvhs::ray::Ray as ObRay;
use obvhs::{BvhBuildParams, traverse};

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

/// An orthonormal frame around a unit normal (Duff et al. 2017, "Building an Orthonormal
/// Basis, Revisited"): the local shading frame, `n` its +z.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// The frame around the unit vector `n`.
    #[must_use]
    pub fn new(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Self {
            t: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            b: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }

    /// World to local coordinates.
    #[must_use]
    #[inline]
    pub fn to_local(self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }

    /// Local to world coordinates.
    #[must_use]
    #[inline]
    pub fn to_world(self, w: Vec3) -> Vec3 {
        w.x * self.t + w.y * self.b + w.z * self.n
    }
}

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

/// Bounding volume hierarchy over primitives (or boxes): obvhs's compressed 8-wide BVH
/// (Ylitie et al. 2017; PLOC build with reinsertion, SSE tests of four children at a time).
///
/// Only boxes that can be hit (finite, `min <= max`) enter the tree. The traversal's fixed
/// stack (obvhs's `StackStack` of 32 groups) silently overwrites its top entry when full,
/// so the build measures the tree's depth and a tree deeper than 30 levels (never seen in
/// a real scene; possible for adversarial input) is walked with a stack on the heap sized
/// to it. At most 8 primitives (one node) are searched by testing each.
#[derive(Clone, Debug)]
pub struct Bvh {
    tree: CwBvh,
    /// The leaf entry (index into the caller's primitives or boxes) of each of the tree's
    /// primitive slots.
    entries: Vec<u32>,
    /// The primitives' test data by slot (empty for a hierarchy over boxes).
    packed: Vec<Packed>,
    /// The tree's depth in nodes when it exceeds [`STACK`], else `None`.
    deep: Option<usize>,
    /// The primitives in groups of four, for a hierarchy of at most [`SMALL`] (searched by
    /// testing each).
    small: Option<Packed4>,
}

/// Deepest tree walked with a fixed stack of `STACK + 2` groups (each level pushes at most
/// one).
const STACK: usize = 30;

/// Hierarchies of at most this many primitives (one node) are searched by testing each,
/// four at a time: on `benches/speed/spheres.pbrt` (7 primitives) one at a time was 1.10x
/// the samples per second of the tree.
const SMALL: usize = 8;

/// The state obvhs's `traverse!` macro walks with (the fields it names), over a stack `S`.
struct Walk<S> {
    stack: S,
    current_group: UVec2,
    primitive_group: UVec2,
    oct_inv4: u32,
    primitive_id: u32,
    hitmask: u32,
}

impl<S> Walk<S> {
    /// The start at the root (the tree is not empty) for direction `d`: the root group, and
    /// the direction's octant in the form the compressed nodes' child order reads (each
    /// byte `4 [d.x >= 0] + 2 [d.y >= 0] + [d.z >= 0]`, as obvhs's `new_traversal` makes it).
    #[inline]
    fn new(stack: S, d: Vec3) -> Self {
        let octant = 4 * u32::from(!(d.x < 0.0)) + 2 * u32::from(!(d.y < 0.0)) + u32::from(!(d.z < 0.0));
        Self {
            stack,
            current_group: UVec2::new(0, 0x8000_0000),
            primitive_group: UVec2::ZERO,
            oct_inv4: octant * 0x0101_0101,
            primitive_id: 0,
            hitmask: 0,
        }
    }
}

impl Bvh {
    /// Builds the hierarchy.
    #[must_use]
    pub fn build(prims: &[Primitive]) -> Self {
        let bounds: Vec<Aabb> = prims.iter().map(Primitive::bounds).collect();
        let mut bvh = Self::build_boxes(&bounds);
        bvh.packed = bvh.entries.iter().map(|&e| Packed::from(&prims[e as usize])).collect();
        if bvh.packed.len() <= SMALL {
            let (mut triangles, mut spheres) = (Vec::new(), Vec::new());
            // In the caller's order, so that of two hits at the same distance the primitive
            // listed first is found.
            let mut listed: Vec<(u32, &Packed)> = bvh.entries.iter().copied().zip(&bvh.packed).collect();
            listed.sort_unstable_by_key(|&(e, _)| e);
            for (e, p) in listed {
                if p.e2.x.is_nan() { spheres.push((e, p.a, p.e1.x)) } else { triangles.push((e, [p.a, p.e1, p.e2])) }
            }
            bvh.small = Some(Packed4::new(&triangles, &spheres));
        }
        bvh
    }

    /// A hierarchy over boxes (leaf entries index `bounds`): the instances' top level.
    #[must_use]
    pub fn build_boxes(bounds: &[Aabb]) -> Self {
        let usable = |b: &Aabb| b.min.is_finite() && b.max.is_finite() && b.min.cmple(b.max).all();
        let (kept, boxes): (Vec<u32>, Vec<ObAabb>) = bounds
            .iter()
            .enumerate()
            .filter(|(_, b)| usable(b))
            .map(|(i, b)| (i as u32, ObAabb::new(b.min.into(), b.max.into())))
            .unzip();
        if boxes.is_empty() {
            return Self { tree: CwBvh::default(), entries: Vec::new(), packed: Vec::new(), deep: None, small: None };
        }
        let tree = build_cwbvh(&boxes, BvhBuildParams::medium_build(), &mut std::time::Duration::default());
        let entries = tree.primitive_indices.iter().map(|&i| kept[i as usize]).collect();
        let depth = Self::depth_of(&tree);
        Self { tree, entries, packed: Vec::new(), deep: (depth > STACK).then_some(depth), small: None }
    }

    /// The number of node levels of `tree` (the root alone: 1).
    fn depth_of(tree: &CwBvh) -> usize {
        let mut deepest = 0;
        let mut todo = vec![(0usize, 1usize)];
        while let Some((idx, depth)) = todo.pop() {
            deepest = deepest.max(depth);
            let node = &tree.nodes[idx];
            // Inner children are stored contiguously from child_base_idx.
            for k in 0..node.imask.count_ones() as usize {
                todo.push((node.child_base_idx as usize + k, depth + 1));
            }
        }
        deepest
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
        debug_assert_eq!(self.packed.len(), self.entries.len(), "built by Bvh::build");
        let (o, d) = (Vec3A::from(ray.o), Vec3A::from(ray.d));
        if let Some(small) = &self.small {
            // A tree of one node: testing every primitive is cheaper than the node test.
            return small.distance(o, d, t_max, any);
        }
        let (slot, t, bary) = self.walk_slots(ray, t_max, any, |k, t| self.packed[k as usize].distance(o, d, t))?;
        Some((self.entries[slot as usize], t, bary))
    }

    /// The traversal with `leaf(entry, t_max)` testing one leaf entry (a primitive, or an
    /// instance for the top level): `Some((t, data))` for a hit nearer than `t_max`. Returns
    /// the nearest hit's `(entry, t, data)`, or with `any` the first one found.
    pub fn traverse_with<T>(
        &self,
        ray: &Ray,
        t_max: f32,
        any: bool,
        mut leaf: impl FnMut(u32, f32) -> Option<(f32, T)>,
    ) -> Option<(u32, f32, T)> {
        let (slot, t, data) = self.walk_slots(ray, t_max, any, |k, t| leaf(self.entries[k as usize], t))?;
        Some((self.entries[slot as usize], t, data))
    }

    /// The traversal by the tree's primitive slots.
    #[inline(always)]
    fn walk_slots<T>(
        &self,
        ray: &Ray,
        t_max: f32,
        any: bool,
        leaf: impl FnMut(u32, f32) -> Option<(f32, T)>,
    ) -> Option<(u32, f32, T)> {
        if self.entries.is_empty() || !(t_max > 0.0) {
            return None;
        }
        let r = ObRay::new(ray.o.into(), ray.d.into(), 0.0, t_max);
        match self.deep {
            None => self.walk(r, Walk::new(StackStack::<UVec2, { STACK + 2 }>::default(), ray.d), any, leaf),
            Some(depth) => self.walk(r, Walk::new(HeapStack::new_with_capacity(depth + 1), ray.d), any, leaf),
        }
    }

    /// obvhs's traversal loop (its `traverse!` macro) from `state`.
    #[inline(always)]
    fn walk<S: FastStack<UVec2>, T>(
        &self,
        mut r: ObRay,
        mut state: Walk<S>,
        any: bool,
        mut leaf: impl FnMut(u32, f32) -> Option<(f32, T)>,
    ) -> Option<(u32, f32, T)> {
        let mut best = None;
        let tree = &self.tree;
        let mut node;
        'walk: {
            traverse!(tree, node, state, node.intersect_ray(&r, state.oct_inv4), {
                let slot = state.primitive_id;
                if let Some((t, data)) = leaf(slot, r.tmax) {
                    r.tmax = t;
                    best = Some((slot, t, data));
                    if any {
                        break 'walk;
                    }
                }
            });
        }
        best
    }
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
    /// primitives (searched without the tree), 9 and 600, walked with the fixed stack and
    /// with the heap stack of deep trees (forced here: no random scene is that deep). A traversal that dropped stack
    /// entries (the old hand-written BVH did, when its stack was full) fails this.
    #[test]
    fn the_hierarchy_finds_what_brute_force_finds() {
        for (seed, n) in [(3, 600), (4, 9), (5, 1), (6, SMALL)] {
            let (prims, rays) = scene(seed, n);
            let fixed = Bvh::build(&prims);
            assert!(fixed.deep.is_none());
            let heap = Bvh { deep: Some(Bvh::depth_of(&fixed.tree)), ..fixed.clone() };
            let mut found = 0;
            for bvh in [&fixed, &heap] {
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
            let small = bvh.small.as_ref().expect("searched without the tree");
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

    /// The traversal's start is the one obvhs makes, in every octant (its format, checked
    /// against the crate's own `new_traversal` so that an update that changes it fails here).
    #[test]
    fn the_start_state_is_obvhs_own() {
        let (prims, _) = scene(8, 50);
        let bvh = Bvh::build(&prims);
        for k in 0..8 {
            let d = Vec3::new(
                if k & 1 == 0 { 0.3 } else { -0.3 },
                if k & 2 == 0 { 0.5 } else { -0.5 },
                if k & 4 == 0 { 0.8 } else { -0.8 },
            );
            let ours = Walk::new((), d);
            let theirs = bvh.tree.new_traversal(d.into());
            assert_eq!(
                (ours.current_group, ours.primitive_group, ours.oct_inv4),
                (theirs.current_group, theirs.primitive_group, theirs.oct_inv4)
            );
        }
    }

    /// The depth measure counts node levels: a handful of boxes fit in the root.
    #[test]
    fn depth_counts_levels() {
        let (prims, _) = scene(6, 4);
        assert_eq!(Bvh::depth_of(&Bvh::build(&prims).tree), 1);
        let (prims, _) = scene(7, 600);
        let d = Bvh::depth_of(&Bvh::build(&prims).tree);
        assert!((3..=STACK).contains(&d), "depth {d}");
    }
}

#[cfg(test)]
mod frame_tests {
    use super::Frame;
    use glam::Vec3;

    /// Orthonormal and right-handed for normals all over the sphere, including the poles
    /// and the `n.z = -1` branch, and the two transforms inverse to each other.
    #[test]
    fn frames_are_orthonormal_and_invert() {
        let mut normals = vec![Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.0, -1.0, 1e-7).normalize()];
        for i in 0..200 {
            let (t, p) = (i as f32 * 0.0157, i as f32 * 0.731);
            normals.push(Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()));
        }
        for n in normals {
            let f = Frame::new(n);
            for (a, b) in [(f.t, f.b), (f.b, f.n), (f.n, f.t)] {
                assert!(a.dot(b).abs() < 1e-5, "{n}: not orthogonal");
            }
            for v in [f.t, f.b, f.n] {
                assert!((v.length() - 1.0).abs() < 1e-5, "{n}: not unit");
            }
            assert!(f.t.cross(f.b).dot(f.n) > 0.999, "{n}: not right-handed");
            let w = Vec3::new(0.3, -0.5, 0.81).normalize();
            assert!((f.to_world(f.to_local(w)) - w).length() < 1e-5);
            assert!((f.to_local(n) - Vec3::Z).length() < 1e-5);
        }
    }
}
