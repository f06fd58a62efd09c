//! Rays, spheres, triangles and a bounding volume hierarchy over both.
//!
//! The BVH is written here rather than taken from a crate: the maintained Rust BVH crates
//! either bring a second linear-algebra library (nalgebra) or do not mix analytic spheres
//! with triangles; ours is a binned-SAH build (deterministic: no threads, stable sorts) and
//! a stack traversal, ~150 lines, tested against brute force and benchmarked
//! (`cargo bench -p multibounce-render`).

use glam::Vec3;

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

    /// Slab test: whether the ray enters the box before `t_max`.
    #[inline]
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

    fn hit(&self, o: Vec3, inv_d: Vec3, t_max: f32) -> bool {
        let t0 = (self.min - o) * inv_d;
        let t1 = (self.max - o) * inv_d;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element().min(t_max);
        near <= far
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
                if !(t > EPS * radius.max(1.0) && t < t_max) {
                    return None;
                }
                let p = ray.o + t * ray.d;
                let n = ((p - *center) / *radius).normalize();
                Some(Hit { t, p, ng: n, ns: n, prim, bary: glam::Vec2::ZERO, instance: NO_INSTANCE })
            }
            Self::Triangle { p, n } => {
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
                if !(t > EPS && t < t_max) {
                    return None;
                }
                let ng = e1.cross(e2).normalize();
                let ns = match n {
                    Some(n) => {
                        let s = (n[0] * (1.0 - u - v) + n[1] * u + n[2] * v).normalize();
                        if s.is_finite() { if s.dot(ng) < 0.0 { -s } else { s } } else { ng }
                    }
                    None => ng,
                };
                Some(Hit { t, p: ray.o + t * ray.d, ng, ns, prim, bary: glam::Vec2::new(u, v), instance: NO_INSTANCE })
            }
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    /// Leaf: first primitive index in `order`; inner: index of the right child (left is next).
    offset: u32,
    /// Number of primitives for a leaf, 0 for an inner node.
    count: u32,
}

/// Bounding volume hierarchy over primitives.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const BINS: usize = 12;
const LEAF: usize = 4;
/// Deepest node the build makes (deeper subtrees become one leaf): the traversal stack
/// holds at most depth + 1 entries, so [`STACK`] can never overflow.
const MAX_DEPTH: usize = 62;
/// Traversal stack size.
const STACK: usize = MAX_DEPTH + 2;

impl Bvh {
    /// Builds the hierarchy (binned surface-area heuristic).
    #[must_use]
    pub fn build(prims: &[Primitive]) -> Self {
        Self::build_bounded(prims, MAX_DEPTH)
    }

    /// The build with subtrees below `max_depth` (at most [`MAX_DEPTH`]) made leaves.
    fn build_bounded(prims: &[Primitive], max_depth: usize) -> Self {
        let bounds: Vec<Aabb> = prims.iter().map(Primitive::bounds).collect();
        Self::build_over(&bounds, max_depth)
    }

    /// A hierarchy over boxes (leaf entries index `bounds`): the instances' top level.
    #[must_use]
    pub fn build_boxes(bounds: &[Aabb]) -> Self {
        Self::build_over(bounds, MAX_DEPTH)
    }

    fn build_over(bounds: &[Aabb], max_depth: usize) -> Self {
        let centres: Vec<Vec3> = bounds.iter().map(Aabb::centre).collect();
        let mut order: Vec<u32> = (0..bounds.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * bounds.len().max(1));
        if !bounds.is_empty() {
            let max_depth = max_depth.min(MAX_DEPTH);
            Self::split(&mut nodes, &mut order, (0, bounds.len()), (0, max_depth), bounds, &centres);
        }
        Self { nodes, order }
    }

    fn split(
        nodes: &mut Vec<Node>,
        order: &mut [u32],
        (start, end): (usize, usize),
        (depth, max_depth): (usize, usize),
        b: &[Aabb],
        c: &[Vec3],
    ) -> usize {
        let me = nodes.len();
        let bounds = order[start..end].iter().fold(Aabb::EMPTY, |a, &i| a.union(b[i as usize]));
        nodes.push(Node { bounds, offset: start as u32, count: (end - start) as u32 });
        let n = end - start;
        if n <= LEAF || depth >= max_depth {
            return me;
        }
        let cb = order[start..end].iter().fold(Aabb::EMPTY, |a, &i| a.grow(c[i as usize]));
        let extent = cb.max - cb.min;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        if !(extent[axis] > 0.0) {
            return me; // all centres coincide: keep a leaf
        }
        let bin_of =
            |i: u32| (((c[i as usize][axis] - cb.min[axis]) / extent[axis] * BINS as f32) as usize).min(BINS - 1);
        let mut bin_bounds = [Aabb::EMPTY; BINS];
        let mut bin_count = [0usize; BINS];
        for &i in &order[start..end] {
            let k = bin_of(i);
            bin_bounds[k] = bin_bounds[k].union(b[i as usize]);
            bin_count[k] += 1;
        }
        let (mut best, mut best_cost) = (BINS, f32::INFINITY);
        for s in 1..BINS {
            let (l, lc) = (0..s).fold((Aabb::EMPTY, 0), |(a, n), k| (a.union(bin_bounds[k]), n + bin_count[k]));
            let (r, rc) = (s..BINS).fold((Aabb::EMPTY, 0), |(a, n), k| (a.union(bin_bounds[k]), n + bin_count[k]));
            if lc == 0 || rc == 0 {
                continue;
            }
            let cost = l.area() * lc as f32 + r.area() * rc as f32;
            if cost < best_cost {
                best_cost = cost;
                best = s;
            }
        }
        if best == BINS {
            return me;
        }
        // Stable partition by bin.
        let slice = &mut order[start..end];
        slice.sort_by_key(|&i| usize::from(bin_of(i) >= best));
        let mid = start + slice.iter().filter(|&&i| bin_of(i) < best).count();
        nodes[me].count = 0;
        Self::split(nodes, order, (start, mid), (depth + 1, max_depth), b, c);
        let right = Self::split(nodes, order, (mid, end), (depth + 1, max_depth), b, c);
        nodes[me].offset = right as u32;
        me
    }

    /// The nearest hit along `ray` before `t_max`.
    #[must_use]
    pub fn intersect(&self, prims: &[Primitive], ray: &Ray, t_max: f32) -> Option<Hit> {
        self.traverse(prims, ray, t_max, false)
    }

    /// Whether anything blocks the segment `(eps, t_max)` along `ray`.
    #[must_use]
    pub fn occluded(&self, prims: &[Primitive], ray: &Ray, t_max: f32) -> bool {
        self.traverse(prims, ray, t_max, true).is_some()
    }

    /// Stack traversal: the nearest hit, or with `any` the first one found.
    fn traverse(&self, prims: &[Primitive], ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        self.traverse_with(ray, t_max, any, |i, t| prims[i as usize].intersect(ray, t, i))
    }

    /// The traversal with `leaf(entry, t_max)` intersecting one leaf entry (a primitive,
    /// or an instance for the top level); hits must be nearer than `t_max`.
    pub fn traverse_with(
        &self,
        ray: &Ray,
        t_max: f32,
        any: bool,
        mut leaf: impl FnMut(u32, f32) -> Option<Hit>,
    ) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let inv_d = Vec3::ONE / ray.d;
        let mut stack = [0u32; STACK];
        let mut top = 1usize;
        let mut best: Option<Hit> = None;
        let mut t_max = t_max;
        while top > 0 {
            top -= 1;
            let idx = stack[top];
            let node = &self.nodes[idx as usize];
            if !node.bounds.hit(ray.o, inv_d, t_max) {
                continue;
            }
            if node.count > 0 {
                for &i in &self.order[node.offset as usize..(node.offset + node.count) as usize] {
                    if let Some(h) = leaf(i, t_max) {
                        if any {
                            return Some(h);
                        }
                        t_max = h.t;
                        best = Some(h);
                    }
                }
            } else {
                // Right child below, left child (stored right after its parent) on top.
                // The depth bound of the build keeps `top + 2 <= STACK`.
                debug_assert!(top + 2 <= STACK);
                stack[top] = node.offset;
                stack[top + 1] = idx + 1;
                top += 2;
            }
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

    /// The depth bound makes leaves of whatever lies below it (real scenes of a million
    /// triangles reach depth 30 or so; the bound is there so that no scene can overflow
    /// the traversal stack, which used to drop children when full). A bounded build must
    /// still find every hit brute force finds; checked at bounds 1, 3 and 8 on random
    /// spheres and triangles.
    #[test]
    fn a_depth_bounded_hierarchy_loses_no_hit() {
        let mut rng = multibounce::sampling::stream(3, 0);
        let mut u = || multibounce::sampling::uniform(&mut rng);
        let mut prims = Vec::new();
        for _ in 0..600 {
            let c = Vec3::new(u() * 10.0 - 5.0, u() * 10.0 - 5.0, u() * 10.0 - 5.0);
            if u() < 0.5 {
                prims.push(Primitive::Sphere { center: c, radius: 0.05 + 0.2 * u() });
            } else {
                let e = |u: &mut dyn FnMut() -> f32| Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5);
                prims.push(Primitive::Triangle { p: [c, c + e(&mut u), c + e(&mut u)], n: None });
            }
        }
        for bound in [1, 3, 8] {
            let bvh = Bvh::build_bounded(&prims, bound);
            assert_eq!(bvh.depth(0), bound);
            let mut found = 0;
            for _ in 0..2000 {
                let o = Vec3::new(u() * 12.0 - 6.0, -8.0, u() * 12.0 - 6.0);
                let d = (Vec3::new(u() * 10.0 - 5.0, 0.0, u() * 10.0 - 5.0) - o).normalize();
                let ray = Ray { o, d };
                let (a, b) = (bvh.intersect(&prims, &ray, f32::INFINITY), intersect_all(&prims, &ray, f32::INFINITY));
                assert_eq!(a.map(|h| h.prim), b.map(|h| h.prim), "bound {bound}");
                assert_eq!(bvh.occluded(&prims, &ray, f32::INFINITY), b.is_some());
                found += usize::from(a.is_some());
            }
            assert!(found > 500, "{found} hits");
        }
        assert!(Bvh::build(&prims).depth(0) <= MAX_DEPTH);
    }

    impl Bvh {
        /// Depth of the subtree at `node` (a leaf: 0).
        fn depth(&self, node: usize) -> usize {
            let nd = &self.nodes[node];
            if nd.count > 0 { 0 } else { 1 + self.depth(node + 1).max(self.depth(nd.offset as usize)) }
        }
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
