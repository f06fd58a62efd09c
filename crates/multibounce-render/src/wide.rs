//! The intersection tests four primitives at a time: triangles and spheres in structure-of-
//! arrays groups of four (SSE lanes through glam's `Vec4`), for the scenes small enough to
//! test every primitive against every ray (see `geometry::SMALL`) and for the leaves of
//! the hierarchy (`bvh8.rs`: at most four primitives per leaf).
//!
//! Each lane does the same float operations in the same order as the one-primitive tests
//! in `geometry.rs` (`Packed::distance`), so a ray finds the same hit, bit for bit (tested):
//! the nearest `t`, and among equal `t` the primitive listed first (triangles before
//! spheres: the two kinds are grouped apart).

use crate::geometry::EPS;
use glam::{BVec4A, Vec2, Vec3A, Vec4};

/// What [`Packed4::distance`] returns: `(entry, t, barycentrics)` of the nearest hit.
pub(crate) type Found = (u32, f32, Vec2);

/// Three coordinates of four vectors.
#[derive(Clone, Copy, Debug, Default)]
struct V4 {
    x: Vec4,
    y: Vec4,
    z: Vec4,
}

impl V4 {
    /// Lane `k` of the four is `v`.
    fn set(&mut self, k: usize, v: Vec3A) {
        self.x[k] = v.x;
        self.y[k] = v.y;
        self.z[k] = v.z;
    }

    /// `(x * b.x + y * b.y) + z * b.z`: `Vec3A::dot`'s order of additions.
    #[inline(always)]
    fn dot(&self, b: &Self) -> Vec4 {
        self.x * b.x + self.y * b.y + self.z * b.z
    }

    /// `self x b` per lane, as `Vec3A::cross` rounds it.
    #[inline(always)]
    fn cross(&self, b: &Self) -> Self {
        Self { x: self.y * b.z - self.z * b.y, y: self.z * b.x - self.x * b.z, z: self.x * b.y - self.y * b.x }
    }

    /// The ray's origin or direction in every lane.
    #[inline(always)]
    fn splat(v: Vec3A) -> Self {
        Self { x: Vec4::splat(v.x), y: Vec4::splat(v.y), z: Vec4::splat(v.z) }
    }

    #[inline(always)]
    fn sub(&self, b: &Self) -> Self {
        Self { x: self.x - b.x, y: self.y - b.y, z: self.z - b.z }
    }
}

/// Four triangles: the first vertex, both edges and the unnormalised normal `e1 x e2`.
/// Unused lanes have zero edges (`d.n = 0`: never hit).
#[derive(Clone, Copy, Debug, Default)]
struct Triangles4 {
    a: V4,
    e1: V4,
    e2: V4,
    n: V4,
    entries: [u32; 4],
}

/// Four spheres: centre, squared radius and the self-intersection bound
/// `1e-4 max(r, 1)`. Unused lanes have a NaN centre (never hit).
#[derive(Clone, Copy, Debug)]
struct Spheres4 {
    c: V4,
    r2: Vec4,
    eps: Vec4,
    entries: [u32; 4],
}

/// Primitives as groups of four triangles and of four spheres: a small set searched
/// whole, or the leaves of a hierarchy, each leaf its own run of groups.
#[derive(Clone, Debug, Default)]
pub(crate) struct Packed4 {
    triangles: Vec<Triangles4>,
    spheres: Vec<Spheres4>,
}

/// Where a leaf's groups are, in two words (the tree keeps them in its leaf slot): the
/// first group of each kind in the low 28 bits, the count above. [`Packed4::add`] makes it.
pub(crate) type Runs = [u32; 2];

/// Bits of a [`Runs`] word that hold the first group.
const FIRST: u32 = (1 << 28) - 1;

impl Packed4 {
    /// Groups the primitives `(entry, test data)` in their order, triangles and spheres
    /// apart. A triangle is `(a, e1, e2)`; a sphere `(centre, radius)`.
    pub(crate) fn new(triangles: &[(u32, [Vec3A; 3])], spheres: &[(u32, Vec3A, f32)]) -> Self {
        let mut p = Self::default();
        let _ = p.add(triangles, spheres);
        p
    }

    /// Appends one leaf's primitives as groups (at most seven of each kind, and fewer
    /// than 2^28 groups in all: a leaf holds at most 28 primitives of a kind) and returns
    /// where they are.
    pub(crate) fn add(&mut self, triangles: &[(u32, [Vec3A; 3])], spheres: &[(u32, Vec3A, f32)]) -> Runs {
        debug_assert!(triangles.len() <= 28 && spheres.len() <= 28, "a leaf of at most 28 of a kind");
        debug_assert!(self.triangles.len().max(self.spheres.len()) <= FIRST as usize, "fewer than 2^28 groups");
        let runs = [
            self.triangles.len() as u32 | (triangles.len().div_ceil(4) as u32) << 28,
            self.spheres.len() as u32 | (spheres.len().div_ceil(4) as u32) << 28,
        ];
        self.triangles.extend(triangles.chunks(4).map(|group| {
            let mut q = Triangles4::default();
            for (k, &(entry, [a, e1, e2])) in group.iter().enumerate() {
                q.a.set(k, a);
                q.e1.set(k, e1);
                q.e2.set(k, e2);
                q.n.set(k, e1.cross(e2));
                q.entries[k] = entry;
            }
            q
        }));
        self.spheres.extend(spheres.chunks(4).map(|group| {
            let mut q = Spheres4 { c: V4::splat(Vec3A::NAN), r2: Vec4::ZERO, eps: Vec4::ZERO, entries: [0; 4] };
            for (k, &(entry, c, r)) in group.iter().enumerate() {
                q.c.set(k, c);
                q.r2[k] = r * r;
                q.eps[k] = EPS * r.max(1.0);
                q.entries[k] = entry;
            }
            q
        }));
        runs
    }

    /// The nearest hit among every group along `o + t d` before `t_max` (with `any`: the
    /// first group's nearest), as `(entry, t, barycentrics)`.
    #[inline]
    pub(crate) fn distance(&self, o: Vec3A, d: Vec3A, t_max: f32, any: bool) -> Option<Found> {
        search(&self.triangles, &self.spheres, o, d, t_max, any)
    }

    /// [`Packed4::distance`] among the groups of one leaf.
    ///
    /// # Safety
    /// `runs` was returned by [`Packed4::add`] on this set of groups (it is not bounds
    /// checked: 3 % of a ray on the traversal benchmark).
    #[inline(always)]
    pub(crate) unsafe fn leaf_distance(&self, runs: Runs, o: Vec3A, d: Vec3A, t_max: f32, any: bool) -> Option<Found> {
        /// The groups `w` names (made by [`Packed4::add`] on `all`: within it).
        #[inline(always)]
        fn run<G>(all: &[G], w: u32) -> &[G] {
            let (first, count) = ((w & FIRST) as usize, (w >> 28) as usize);
            debug_assert!(first + count <= all.len(), "runs made by `add`");
            // SAFETY: the caller's: `add` made `w` for groups it had pushed onto `all`,
            // which only grows.
            unsafe { all.get_unchecked(first..first + count) }
        }
        search(run(&self.triangles, runs[0]), run(&self.spheres, runs[1]), o, d, t_max, any)
    }
}

/// The nearest hit in `triangles`, then `spheres` (a sphere at the same `t` as a triangle
/// loses: triangles are listed first).
#[inline(always)]
fn search(triangles: &[Triangles4], spheres: &[Spheres4], o: Vec3A, d: Vec3A, t_max: f32, any: bool) -> Option<Found> {
    let (ow, dw) = (V4::splat(o), V4::splat(d));
    let mut best: Option<Found> = None;
    let mut t_max = t_max;
    for q in triangles {
        // Cramer's rule, as `Packed::distance`.
        let c = q.a.sub(&ow);
        let r = dw.cross(&c);
        let dn = dw.dot(&q.n);
        let inv = Vec4::ONE / dn;
        let u = -r.dot(&q.e2) * inv;
        let v = r.dot(&q.e1) * inv;
        let t = c.dot(&q.n) * inv;
        let hit = dn.abs().cmpge(Vec4::splat(1e-12))
            & u.cmpge(Vec4::ZERO)
            & v.cmpge(Vec4::ZERO)
            & (u + v).cmple(Vec4::ONE)
            & t.cmpgt(Vec4::splat(EPS))
            & t.cmplt(Vec4::splat(t_max));
        if let Some(k) = nearest(hit, t) {
            t_max = t[k];
            best = Some((q.entries[k], t_max, Vec2::new(u[k], v[k])));
            if any {
                return best;
            }
        }
    }
    for q in spheres {
        let oc = ow.sub(&q.c);
        let b = oc.dot(&dw);
        let c = oc.dot(&oc) - q.r2;
        let disc = b * b - c;
        let s = disc.max(Vec4::ZERO).sqrt();
        let (near, far) = (-b - s, -b + s);
        let t = Vec4::select(near.cmpgt(q.eps), near, far);
        let hit = disc.cmpge(Vec4::ZERO) & t.cmpgt(q.eps) & t.cmplt(Vec4::splat(t_max));
        if let Some(k) = nearest(hit, t) {
            t_max = t[k];
            best = Some((q.entries[k], t_max, Vec2::ZERO));
            if any {
                return best;
            }
        }
    }
    best
}

/// The first lane of the smallest `t` among the lanes in `hit`.
#[inline(always)]
fn nearest(hit: BVec4A, t: Vec4) -> Option<usize> {
    let bits = hit.bitmask();
    if bits == 0 {
        return None;
    }
    let t = Vec4::select(hit, t, Vec4::INFINITY);
    let smallest = t.min_element();
    let at = (t.cmpeq(Vec4::splat(smallest)) & hit).bitmask();
    Some(at.trailing_zeros() as usize)
}
