//! Rays, spheres, triangles and a bounding volume hierarchy over both.
//!
//! The hierarchy is obvhs's compressed 8-wide BVH over the primitives' boxes (the crate is
//! glam-based and only needs boxes, so spheres and triangles mix); the intersection tests
//! are ours. It replaced a hand-written binary SAH BVH in issue 16: on the traversal
//! benchmark (1.3 M triangles, one thread) 1.1x the primary and 1.5x the secondary rays per
//! second, and a 2.4x faster build. Tested against brute force; benchmarked by
//! `cargo bench -p multibounce-render`.

use glam::{UVec2, Vec3};
use obvhs::aabb::Aabb as ObAabb;
use obvhs::cwbvh::builder::build_cwbvh;
use obvhs::cwbvh::{CwBvh, Traversal};
use obvhs::faststack::{FastStack, HeapStack, StackStack};
use obvhs::ray::Ray as ObRay;
use obvhs::{BvhBuildParams, traverse};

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

    #[must_use]
    pub fn area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }

    #[must_use]
    pub fn centre(&self) -> Vec3 {
        0.5 * (self.min + self.max)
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
        const EPS: f32 = 1e-4;
        match self {
            Self::Sphere { center, radius } => {
                let oc = ray.o - *center;
                let b = oc.dot(ray.d);
                let c = oc.length_squared() - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                let t = if -b - s > EPS * radius.max(1.0) { -b - s } else { -b + s };
                (t > EPS * radius.max(1.0) && t < t_max).then_some((t, glam::Vec2::ZERO))
            }
            Self::Triangle { p, .. } => {
                // Moller-Trumbore.
                let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
                let pv = ray.d.cross(e2);
                let det = e1.dot(pv);
                if det.abs() < 1e-12 {
                    return None;
                }
                let inv = 1.0 / det;
                let tv = ray.o - p[0];
                let u = tv.dot(pv) * inv;
                if !(0.0..=1.0).contains(&u) {
                    return None;
                }
                let qv = tv.cross(e1);
                let v = ray.d.dot(qv) * inv;
                if v < 0.0 || u + v > 1.0 {
                    return None;
                }
                let t = e2.dot(qv) * inv;
                (t > EPS && t < t_max).then_some((t, glam::Vec2::new(u, v)))
            }
        }
    }

    /// The hit record at distance `t` (barycentrics `bary`) found by [`Primitive::distance`].
    #[must_use]
    pub fn hit_at(&self, ray: &Ray, t: f32, bary: glam::Vec2, prim: u32) -> Hit {
        let p = ray.o + t * ray.d;
        match self {
            Self::Sphere { center, radius } => {
                let n = ((p - *center) / *radius).normalize();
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

/// Bounding volume hierarchy over primitives (or boxes): obvhs's compressed 8-wide BVH
/// (Ylitie et al. 2017; PLOC build with reinsertion, SSE tests of four children at a time).
///
/// Only boxes that can be hit (finite, `min <= max`) enter the tree. obvhs's traversal
/// stack holds 32 groups and silently drops the oldest when full, so the build measures
/// the tree's depth and a tree deeper than [`STACK`] levels (never seen in a real scene;
/// possible for adversarial input) is walked with a stack on the heap sized to it.
#[derive(Clone, Debug)]
pub struct Bvh {
    tree: CwBvh,
    /// The leaf entry (index into the caller's primitives or boxes) of each of the tree's
    /// primitive slots.
    entries: Vec<u32>,
    /// The tree's depth in nodes when it exceeds [`STACK`], else `None`.
    deep: Option<usize>,
}

/// Deepest tree walked with a fixed stack of `STACK + 2` groups (each level pushes at most
/// one).
const STACK: usize = 30;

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
    fn new(stack: S, start: &Traversal) -> Self {
        Self {
            stack,
            current_group: start.current_group,
            primitive_group: start.primitive_group,
            oct_inv4: start.oct_inv4,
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
        Self::build_boxes(&bounds)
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
            return Self { tree: CwBvh::default(), entries: Vec::new(), deep: None };
        }
        let tree = build_cwbvh(&boxes, BvhBuildParams::medium_build(), &mut std::time::Duration::default());
        let entries = tree.primitive_indices.iter().map(|&i| kept[i as usize]).collect();
        let depth = Self::depth_of(&tree);
        Self { tree, entries, deep: (depth > STACK).then_some(depth) }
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

    /// The nearest hit along `ray` before `t_max`.
    #[must_use]
    pub fn intersect(&self, prims: &[Primitive], ray: &Ray, t_max: f32) -> Option<Hit> {
        let (i, t, bary) = self.traverse_with(ray, t_max, false, |i, t| prims[i as usize].distance(ray, t))?;
        Some(prims[i as usize].hit_at(ray, t, bary, i))
    }

    /// Whether anything blocks the segment `(eps, t_max)` along `ray`.
    #[must_use]
    pub fn occluded(&self, prims: &[Primitive], ray: &Ray, t_max: f32) -> bool {
        self.traverse_with(ray, t_max, true, |i, t| prims[i as usize].distance(ray, t)).is_some()
    }

    /// The traversal with `leaf(entry, t_max)` testing one leaf entry (a primitive, or an
    /// instance for the top level): `Some((t, data))` for a hit nearer than `t_max`. Returns
    /// the nearest hit's `(entry, t, data)`, or with `any` the first one found.
    pub fn traverse_with<T>(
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
        let start = self.tree.new_traversal(r.direction);
        match self.deep {
            None => self.walk(r, Walk::new(StackStack::<UVec2, { STACK + 2 }>::default(), &start), any, leaf),
            Some(depth) => self.walk(r, Walk::new(HeapStack::new_with_capacity(depth + 1), &start), any, leaf),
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
                let entry = self.entries[state.primitive_id as usize];
                if let Some((t, data)) = leaf(entry, r.tmax) {
                    r.tmax = t;
                    best = Some((entry, t, data));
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
                    prims[((u() * n as f32) as usize).min(n - 1)].bounds().centre()
                } else {
                    Vec3::new(u() * 10.0 - 5.0, 0.0, u() * 10.0 - 5.0)
                };
                Ray { o, d: (target - o).normalize() }
            })
            .collect();
        (prims, rays)
    }

    /// The hierarchy finds the primitive brute force finds, nearest and any-hit, at 1, 7
    /// and 600 primitives, walked with the fixed stack and with the heap stack of deep
    /// trees (forced here: no random scene is that deep). A traversal that dropped stack
    /// entries (the old hand-written BVH did, when its stack was full) fails this.
    #[test]
    fn the_hierarchy_finds_what_brute_force_finds() {
        for (seed, n) in [(3, 600), (4, 7), (5, 1)] {
            let (prims, rays) = scene(seed, n);
            let fixed = Bvh::build(&prims);
            assert!(fixed.deep.is_none());
            let heap = Bvh { deep: Some(Bvh::depth_of(&fixed.tree)), ..fixed.clone() };
            let mut found = 0;
            for bvh in [&fixed, &heap] {
                for ray in &rays {
                    let (a, b) = (bvh.intersect(&prims, ray, f32::INFINITY), intersect_all(&prims, ray, f32::INFINITY));
                    assert_eq!(a.map(|h| h.prim), b.map(|h| h.prim), "{n} primitives");
                    assert_eq!(bvh.occluded(&prims, ray, f32::INFINITY), b.is_some());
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
        assert!(empty.traverse_with(&ray, f32::INFINITY, false, |_, _| -> Option<(f32, ())> { unreachable!() }).is_none());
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
