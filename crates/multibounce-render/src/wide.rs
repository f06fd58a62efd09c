//! The intersection tests four primitives at a time: triangles and spheres in structure-of-
//! arrays groups of four (SSE lanes through glam's `Vec4`), for the scenes small enough to
//! test every primitive against every ray (see `geometry::SMALL`) and for the leaves of
//! the hierarchy (`bvh8.rs`: at most eight primitives per leaf; with AVX2, a leaf's two
//! groups of triangles are tested as one group of eight lanes, `mod avx`).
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

    /// [`Packed4::leaf_distance`] with a leaf's two groups of triangles tested as one group
    /// of eight AVX lanes: the same float operations per lane (no fused ones), so the same
    /// hit, bit for bit.
    ///
    /// # Safety
    /// As [`Packed4::leaf_distance`]; and the CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(crate) unsafe fn leaf_distance_avx(
        &self,
        runs: Runs,
        o: Vec3A,
        d: Vec3A,
        t_max: f32,
        any: bool,
    ) -> Option<Found> {
        if runs[0] >> 28 != 2 || runs[1] >> 28 != 0 {
            // SAFETY: the caller's.
            return unsafe { self.leaf_distance(runs, o, d, t_max, any) };
        }
        let first = (runs[0] & FIRST) as usize;
        debug_assert!(first + 2 <= self.triangles.len(), "runs made by `add`");
        // SAFETY: the caller's (`add` made `runs` for two groups it had pushed).
        unsafe {
            avx::two_groups(
                self.triangles.get_unchecked(first),
                self.triangles.get_unchecked(first + 1),
                o,
                d,
                t_max,
                any,
            )
        }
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

/// Two groups of four triangles tested in eight AVX lanes.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Found, Triangles4, V4};
    use crate::geometry::EPS;
    use glam::{Vec2, Vec3A, Vec4};
    use std::arch::x86_64::{
        __m256, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _mm256_add_ps, _mm256_and_ps,
        _mm256_blendv_ps, _mm256_castsi256_ps, _mm256_cmp_ps, _mm256_div_ps, _mm256_loadu2_m128, _mm256_min_ps,
        _mm256_movemask_ps, _mm256_mul_ps, _mm256_permute_ps, _mm256_permute2f128_ps, _mm256_set1_ps,
        _mm256_setr_epi32, _mm256_setzero_ps, _mm256_storeu_ps, _mm256_sub_ps, _mm256_xor_ps,
    };

    /// Three coordinates of eight vectors.
    struct V8 {
        x: __m256,
        y: __m256,
        z: __m256,
    }

    impl V8 {
        /// Lanes 0-3 from `lo`, 4-7 from `hi`.
        #[inline(always)]
        unsafe fn join(lo: &V4, hi: &V4) -> Self {
            let j = |a: &Vec4, b: &Vec4| {
                // SAFETY: two 16-byte reads of `Vec4`s; the caller has AVX.
                unsafe { _mm256_loadu2_m128(b.as_ref().as_ptr(), a.as_ref().as_ptr()) }
            };
            Self { x: j(&lo.x, &hi.x), y: j(&lo.y, &hi.y), z: j(&lo.z, &hi.z) }
        }

        #[inline(always)]
        unsafe fn splat(v: Vec3A) -> Self {
            // SAFETY: the caller has AVX.
            unsafe { Self { x: _mm256_set1_ps(v.x), y: _mm256_set1_ps(v.y), z: _mm256_set1_ps(v.z) } }
        }

        /// `(x * b.x + y * b.y) + z * b.z`, as [`V4::dot`].
        #[inline(always)]
        unsafe fn dot(&self, b: &Self) -> __m256 {
            // SAFETY: the caller has AVX.
            unsafe {
                _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(self.x, b.x), _mm256_mul_ps(self.y, b.y)),
                    _mm256_mul_ps(self.z, b.z),
                )
            }
        }

        /// `self x b`, as [`V4::cross`].
        #[inline(always)]
        unsafe fn cross(&self, b: &Self) -> Self {
            // SAFETY: the caller has AVX.
            unsafe {
                Self {
                    x: _mm256_sub_ps(_mm256_mul_ps(self.y, b.z), _mm256_mul_ps(self.z, b.y)),
                    y: _mm256_sub_ps(_mm256_mul_ps(self.z, b.x), _mm256_mul_ps(self.x, b.z)),
                    z: _mm256_sub_ps(_mm256_mul_ps(self.x, b.y), _mm256_mul_ps(self.y, b.x)),
                }
            }
        }

        #[inline(always)]
        unsafe fn sub(&self, b: &Self) -> Self {
            // SAFETY: the caller has AVX.
            unsafe {
                Self { x: _mm256_sub_ps(self.x, b.x), y: _mm256_sub_ps(self.y, b.y), z: _mm256_sub_ps(self.z, b.z) }
            }
        }
    }

    /// The nearest hit in `g0` then `g1` (at equal `t`, the lane listed first; with `any`,
    /// `g0`'s nearest when it has one), as `search` finds it.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[inline(always)]
    pub(super) unsafe fn two_groups(
        g0: &Triangles4,
        g1: &Triangles4,
        o: Vec3A,
        d: Vec3A,
        t_max: f32,
        any: bool,
    ) -> Option<Found> {
        // SAFETY: the caller's.
        unsafe {
            let (ow, dw) = (V8::splat(o), V8::splat(d));
            let (a, e1, e2, n) =
                (V8::join(&g0.a, &g1.a), V8::join(&g0.e1, &g1.e1), V8::join(&g0.e2, &g1.e2), V8::join(&g0.n, &g1.n));
            // Cramer's rule, as `search`.
            let c = a.sub(&ow);
            let r = dw.cross(&c);
            let dn = dw.dot(&n);
            let one = _mm256_set1_ps(1.0);
            let zero = _mm256_setzero_ps();
            let inv = _mm256_div_ps(one, dn);
            let u = _mm256_mul_ps(_mm256_xor_ps(r.dot(&e2), _mm256_set1_ps(-0.0)), inv);
            let v = _mm256_mul_ps(r.dot(&e1), inv);
            let t = _mm256_mul_ps(c.dot(&n), inv);
            let abs = _mm256_and_ps(dn, _mm256_set1_ps(f32::from_bits(0x7fff_ffff)));
            let hit = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_and_ps(
                        _mm256_cmp_ps::<_CMP_GE_OQ>(abs, _mm256_set1_ps(1e-12)),
                        _mm256_cmp_ps::<_CMP_GE_OQ>(u, zero),
                    ),
                    _mm256_and_ps(
                        _mm256_cmp_ps::<_CMP_GE_OQ>(v, zero),
                        _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_add_ps(u, v), one),
                    ),
                ),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GT_OQ>(t, _mm256_set1_ps(EPS)),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(t, _mm256_set1_ps(t_max)),
                ),
            );
            let bits = _mm256_movemask_ps(hit) as u32;
            if bits == 0 {
                return None;
            }
            // With `any` and a hit in `g0`, only `g0`'s lanes (as `search`, which stops there).
            let keep = if any && bits & 0xf != 0 {
                _mm256_and_ps(hit, _mm256_castsi256_ps(_mm256_setr_epi32(-1, -1, -1, -1, 0, 0, 0, 0)))
            } else {
                hit
            };
            // The smallest `t` among the kept lanes, then the first lane that has it.
            let tt = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), t, keep);
            let m = _mm256_min_ps(tt, _mm256_permute_ps::<0b10_11_00_01>(tt));
            let m = _mm256_min_ps(m, _mm256_permute_ps::<0b01_00_11_10>(m));
            let m = _mm256_min_ps(m, _mm256_permute2f128_ps::<1>(m, m));
            let at = _mm256_movemask_ps(_mm256_and_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(tt, m), keep)) as u32;
            let k = at.trailing_zeros() as usize;
            let mut ts = [0.0f32; 8];
            let mut us = [0.0f32; 8];
            let mut vs = [0.0f32; 8];
            _mm256_storeu_ps(ts.as_mut_ptr(), t);
            _mm256_storeu_ps(us.as_mut_ptr(), u);
            _mm256_storeu_ps(vs.as_mut_ptr(), v);
            let entry = if k < 4 { g0.entries[k] } else { g1.entries[k - 4] };
            Some((entry, ts[k], Vec2::new(us[k], vs[k])))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::{stream, uniform};

    /// A leaf of two groups of triangles tested in eight AVX lanes finds what the two
    /// groups of four find, bit for bit (entry, `t`, both barycentrics), nearest and first
    /// found, with and without a `t_max` that cuts hits off; some leaves repeat triangles
    /// (equal `t`: the one listed first must win in both).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn eight_lanes_are_two_groups_of_four() {
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            eprintln!("skipped: this CPU has no AVX2");
            return;
        }
        let (mut hits, mut ties) = (0, 0);
        for seed in 0..60u64 {
            let mut rng = stream(seed, 7);
            let mut u = || uniform(&mut rng);
            let mut point = |s: f32| Vec3A::new(u() - 0.5, u() - 0.5, u() - 0.5) * s;
            let mut triangles: Vec<(u32, [Vec3A; 3])> = Vec::new();
            for k in 0..5 + seed as u32 % 4 {
                let repeat = seed % 3 == 0 && k % 3 == 2;
                let tri = if repeat { triangles[k as usize - 1].1 } else { [point(1.0), point(1.5), point(1.5)] };
                triangles.push((100 + k, tri));
            }
            let mut p = Packed4::default();
            let _ = p.add(&triangles[..3], &[]);
            let runs = p.add(&triangles, &[]);
            assert_eq!(runs[0] >> 28, 2, "two groups");
            for _ in 0..400 {
                let o = point(2.0).normalize_or(Vec3A::X) * 3.0;
                let d = (point(1.0) - o).normalize();
                for (t_max, any) in [(f32::INFINITY, false), (f32::INFINITY, true), (3.0, false), (3.0, true)] {
                    let bits = |f: Option<Found>| f.map(|(e, t, b)| (e, t.to_bits(), b.x.to_bits(), b.y.to_bits()));
                    // SAFETY: `runs` came from `add` on `p`, and the CPU has AVX2.
                    let (four, eight) = unsafe {
                        (p.leaf_distance(runs, o, d, t_max, any), p.leaf_distance_avx(runs, o, d, t_max, any))
                    };
                    assert_eq!(bits(four), bits(eight), "seed {seed}, t_max {t_max}, any {any}");
                    hits += usize::from(four.is_some());
                    ties += usize::from(four.is_some_and(|(e, ..)| seed % 3 == 0 && (e - 100) % 3 == 1));
                }
            }
        }
        assert!(hits > 5000 && ties > 200, "{hits} hits, {ties} of a repeated triangle");
    }
}
