//! An eight-wide BVH with uncompressed nodes, walked with SSE.
//!
//! The tree is obvhs's binary one (PLOC with reinsertion, leaves collapsed by the SAH to
//! at most [`LEAF_PRIMITIVES`] primitives), each node widened to eight children by
//! opening the child of largest surface area until eight are reached or only leaves are
//! left. A node keeps its eight boxes as six planes of two `Vec4` each (structure of
//! arrays), so the slab test of all eight children is two dozen SSE operations, and each
//! leaf keeps two words its owner chose at build time (for primitives: where its groups
//! of four are, `wide.rs`).
//!
//! It replaced the traversal of obvhs's compressed 8-wide tree (CWBVH) in issue 16: on the
//! traversal benchmark (1.3 M triangles, one thread) 2.30 -> 3.79 M primary and 1.60 ->
//! 2.30 M secondary rays per second with four children per node (stop 24), and 4.11 / 2.75
//! with eight (stop 25; 4.15 / 2.76 in the fat-LTO release build: a third fewer node
//! levels, and the walk waits on node loads more than on the slab tests; the steps are in
//! `benches/speed/README.md`). The width is [`H`] groups of four lanes; `H = 1` (four
//! wide) measured 3.69 / 2.34 in the same run as 4.11 / 2.75.

use glam::{Vec3A, Vec4};
use obvhs::aabb::Aabb as ObAabb;
use obvhs::bvh2::Bvh2;
use std::mem::MaybeUninit;

/// A child lane with nothing in it (its box is empty: `min > max`, never hit).
const EMPTY: u32 = u32::MAX;

/// Set in `child` for a leaf, whose first payload word is the rest.
const LEAF: u32 = 1 << 31;

/// The most primitives a leaf holds: two groups of four for the tests, which the AVX2 walk
/// tests as one group of eight lanes. Against leaves of four (one group), on the traversal
/// benchmark, the AVX2 walk takes 0.98x the instructions per primary ray and 0.97x per
/// secondary ray, and shoots 1.07-1.20x the primary and 0.97-1.14x the secondary rays per
/// second (three interleaved rounds: fewer nodes to load); the portable walk, which tests
/// the two groups one after the other, takes about 1.03x the instructions.
pub(crate) const LEAF_PRIMITIVES: u32 = 8;

/// Groups of four child lanes in a node (a node has `4 H` children; any `H >= 1` works).
const H: usize = 2;

/// Children per node.
const W: usize = 4 * H;

/// Stack entries a walk needs for a tree of `depth` node levels (each level below the
/// root pushes at most `W - 1`).
#[must_use]
pub(crate) const fn stack_size(depth: usize) -> usize {
    (W - 1) * depth + 1
}

/// The first group of a node's plane of `axis` (0, 1, 2): its min with `max = 0`, its
/// max with `max = 1`; group `h` of the plane is `plane(axis, max) + h`.
const fn plane(axis: usize, max: usize) -> usize {
    (2 * axis + max) * H
}

/// The near and far plane of each axis (`[near x, near y, near z, far x, far y, far z]`,
/// as [`plane`]s) for each sign mask of a direction (bit `axis` set: negative): the near
/// plane is the box's min for a positive direction, else its max. A table read instead of
/// the arithmetic: 6 fewer instructions per ray (0.7 %).
const PLANES: [[usize; 6]; 8] = {
    let mut t = [[0; 6]; 8];
    let mut negative = 0;
    while negative < 8 {
        let mut axis = 0;
        while axis < 3 {
            let bit = negative >> axis & 1;
            t[negative][axis] = plane(axis, bit);
            t[negative][3 + axis] = plane(axis, 1 - bit);
            axis += 1;
        }
        negative += 1;
    }
    t
};

/// `W` children: their boxes as planes (`planes[plane * H + h]` lane k: child `4 h + k`)
/// and what each holds.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node8 {
    /// min x, max x, min y, max y, min z, max z.
    planes: [Vec4; 6 * H],
    /// An inner child's node index, `LEAF | payload[0]` for a leaf, or [`EMPTY`].
    child: [u32; W],
    /// A leaf's second payload word.
    payload: [u32; W],
}

/// A node of empty lanes: every box `+inf` to `-inf`, which no ray enters.
const BLANK: Node8 = {
    let mut planes = [Vec4::INFINITY; 6 * H];
    let mut axis = 0;
    while axis < 3 {
        let mut h = 0;
        while h < H {
            planes[plane(axis, 1) + h] = Vec4::NEG_INFINITY;
            h += 1;
        }
        axis += 1;
    }
    Node8 { planes, child: [EMPTY; W], payload: [0; W] }
};

/// The tree; `nodes[0]` is the root (none for no boxes).
#[derive(Clone, Debug, Default)]
pub(crate) struct Bvh8 {
    nodes: Vec<Node8>,
    /// Node levels (the root alone: 1).
    depth: usize,
}

impl Bvh8 {
    /// The tree over `boxes` (each finite with `min <= max`), with leaves of at most
    /// `per_leaf` (1 to [`LEAF_PRIMITIVES`]) boxes; `leaf(indices)` is called once per
    /// leaf with its boxes' indices and returns the two words the leaf keeps (the first
    /// below 2^31).
    pub(crate) fn build(boxes: &[ObAabb], per_leaf: u32, mut leaf: impl FnMut(&[u32]) -> [u32; 2]) -> Self {
        if boxes.is_empty() {
            return Self::default();
        }
        // `medium_build` with twice its reinsertion batch (the share of nodes moved per
        // pass of the optimiser): on the traversal benchmark 0.975x the instructions per
        // primary ray and 0.974x per secondary ray, for 1.2-1.3x the build time (1.3 s for
        // 1.3 M triangles); 0.2 took 0.975x / 0.967x for 2.2x the build time.
        let params = obvhs::BvhBuildParams {
            max_prims_per_leaf: per_leaf.clamp(1, LEAF_PRIMITIVES),
            reinsertion_batch_ratio: 0.1,
            ..obvhs::BvhBuildParams::medium_build()
        };
        let b2 = obvhs::bvh2::builder::build_bvh2(boxes, params, &mut std::time::Duration::default());
        let mut tree = Self { nodes: vec![BLANK], depth: 1 };
        let root = &b2.nodes[0];
        if root.prim_count > 0 {
            tree.nodes[0] = Self::lane(BLANK, 0, &b2, 0, EMPTY, &mut leaf);
            return tree;
        }
        // (node index, the binary node whose descendants it holds, its level)
        let mut todo = vec![(0usize, 0usize, 1usize)];
        while let Some((at, n2, level)) = todo.pop() {
            tree.depth = tree.depth.max(level);
            let first = b2.nodes[n2].first_index as usize;
            let mut kids = [0usize; W];
            (kids[0], kids[1]) = (first, first + 1);
            let mut n = 2;
            while n < W {
                let open = (0..n)
                    .filter(|&i| b2.nodes[kids[i]].prim_count == 0)
                    .max_by(|&i, &j| b2.nodes[kids[i]].aabb.half_area().total_cmp(&b2.nodes[kids[j]].aabb.half_area()));
                let Some(i) = open else { break };
                let f = b2.nodes[kids[i]].first_index as usize;
                (kids[i], kids[n]) = (f, f + 1);
                n += 1;
            }
            let mut node = BLANK;
            for (lane, &k) in kids[..n].iter().enumerate() {
                let inner = if b2.nodes[k].prim_count == 0 {
                    tree.nodes.push(BLANK);
                    todo.push((tree.nodes.len() - 1, k, level + 1));
                    (tree.nodes.len() - 1) as u32
                } else {
                    EMPTY
                };
                node = Self::lane(node, lane, &b2, k, inner, &mut leaf);
            }
            tree.nodes[at] = node;
        }
        tree
    }

    /// `node` with lane `lane` holding binary node `k` (an inner one at node index `inner`).
    fn lane(
        mut node: Node8,
        lane: usize,
        b2: &Bvh2,
        k: usize,
        inner: u32,
        leaf: &mut impl FnMut(&[u32]) -> [u32; 2],
    ) -> Node8 {
        let n = &b2.nodes[k];
        let (lo, hi) = (n.aabb.min, n.aabb.max);
        let (h, l4) = (lane / 4, lane % 4);
        for (axis, (l, hh)) in [(lo.x, hi.x), (lo.y, hi.y), (lo.z, hi.z)].into_iter().enumerate() {
            node.planes[plane(axis, 0) + h][l4] = l;
            node.planes[plane(axis, 1) + h][l4] = hh;
        }
        if n.prim_count > 0 {
            let first = n.first_index as usize;
            let [a, b] = leaf(&b2.primitive_indices[first..first + n.prim_count as usize]);
            debug_assert!(a < LEAF, "a leaf's first word is below 2^31");
            (node.child[lane], node.payload[lane]) = (LEAF | a, b);
        } else {
            node.child[lane] = inner;
        }
        node
    }

    /// A lane's box as (min, max).
    #[cfg(test)]
    fn lane_box(node: &Node8, lane: usize) -> (Vec3A, Vec3A) {
        let p = &node.planes;
        let (h, l) = (lane / 4, lane % 4);
        let at = |axis: usize, max: usize| p[plane(axis, max) + h][l];
        (Vec3A::new(at(0, 0), at(1, 0), at(2, 0)), Vec3A::new(at(0, 1), at(1, 1), at(2, 1)))
    }

    /// Node levels (the root alone: 1; 0 when empty).
    #[must_use]
    pub(crate) fn depth(&self) -> usize {
        if self.nodes.is_empty() { 0 } else { self.depth }
    }

    /// The nearest hit along `o + t d` before `t_max` of `leaf(payload, t_max)`, which
    /// tests one leaf and returns `(entry, t, data)` for a hit nearer than `t_max` (with
    /// `any`: the first found). Nearest children first: a node's leaves are tested as it
    /// is visited, its inner children pushed farthest first, and an entry popped after
    /// `t_max` has fallen below its entry distance is skipped. `stack` holds at least
    /// [`stack_size`]`(self.depth())` entries (uninitialised: a walk reads only what it
    /// wrote, and zeroing it cost 3 % of a query).
    ///
    /// # Panics
    /// If `stack` is shorter than that (a bug of the caller's: the entries are written
    /// without bounds checks, so the length is checked once per walk).
    ///
    /// With `AVX`, the eight boxes are tested in one AVX lane group with fused
    /// multiply-subtracts ([`avx::Rays`]); callers pass `true` only from code compiled
    /// for AVX2 and FMA on a CPU that has them (`geometry::Bvh::distance` checks).
    #[inline(always)]
    pub(crate) fn walk<T, const AVX: bool>(
        &self,
        stack: &mut [MaybeUninit<(u32, f32)>],
        o: Vec3A,
        d: Vec3A,
        t_max: f32,
        any: bool,
        mut leaf: impl FnMut([u32; 2], f32) -> Option<(u32, f32, T)>,
    ) -> Option<(u32, f32, T)> {
        if self.nodes.is_empty() || !(t_max > 0.0) {
            return None;
        }
        // Checked in every build: `push` writes without bounds checks on the strength of it.
        assert!(stack.len() >= stack_size(self.depth), "a stack of at least stack_size(depth)");
        // A zero direction component becomes a tiny one of the same sign, so that no slab
        // distance is 0 * inf.
        let tiny = |c: f32| if c.abs() < 1e-20 { 1e-20f32.copysign(c) } else { c };
        let inv = Vec3A::ONE / Vec3A::new(tiny(d.x), tiny(d.y), tiny(d.z));
        let oi = o * inv;
        let (ix, iy, iz) = (Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z));
        let (ox, oy, oz) = (Vec4::splat(oi.x), Vec4::splat(oi.y), Vec4::splat(oi.z));
        // The near and far plane of each axis, by the direction's signs.
        // (`& 7`: the mask has three bits, and the index needs no bounds check.)
        let [nx, ny, nz, fx, fy, fz] = PLANES[inv.is_negative_bitmask() as usize & 7];
        // The far distances are widened by a few ulps so that rounding never culls a box
        // the ray grazes.
        let widen = 1.0 + 4.0 * f32::EPSILON;
        #[cfg(target_arch = "x86_64")]
        // SAFETY: with `AVX` the caller runs on a CPU with AVX2 and FMA (see above).
        let rays = AVX.then(|| unsafe { avx::Rays::new(inv, oi, [nx, ny, nz], [fx, fy, fz]) });
        let (mut top, mut t_max, mut best, mut current) = (0usize, t_max, None, 0u32);
        loop {
            debug_assert!((current as usize) < self.nodes.len(), "child indices come from `build`");
            // SAFETY: `build` made every child index from `nodes.len()`.
            let node = unsafe { self.nodes.get_unchecked(current as usize) };
            let p = &node.planes;
            // Entry distances of the eight boxes.
            let mut ts = [0.0f32; W];
            let (mut hits, mut leaves) = (0u32, 0u32);
            #[cfg(target_arch = "x86_64")]
            if let Some(r) = &rays {
                // SAFETY: as for `rays`.
                hits = unsafe { r.test(node, t_max, widen, &mut ts) };
            }
            for h in 0..H {
                if !AVX || cfg!(not(target_arch = "x86_64")) {
                    let a = (p[nx + h] * ix - ox).max(p[ny + h] * iy - oy).max((p[nz + h] * iz - oz).max(Vec4::ZERO));
                    let b = (p[fx + h] * ix - ox)
                        .min(p[fy + h] * iy - oy)
                        .min((p[fz + h] * iz - oz).min(Vec4::splat(t_max)));
                    hits |= a.cmple(b * widen).bitmask() << (4 * h);
                    ts[4 * h..4 * h + 4].copy_from_slice(&a.to_array());
                }
                // Leaf lanes have the top bit of `child` set (so do empty ones, never hit).
                let c = Vec4::from_array(std::array::from_fn(|k| f32::from_bits(node.child[4 * h + k])));
                leaves |= c.is_negative_bitmask() << (4 * h);
            }
            let mut mask = hits & leaves;
            let t_node = t_max;
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if let Some((entry, t, data)) = leaf([node.child[lane] & !LEAF, node.payload[lane]], t_max) {
                    t_max = t;
                    best = Some((entry, t, data));
                    if any {
                        return best;
                    }
                }
            }
            // The inner children still before the nearest hit (a hit box's entry is within
            // `t_node` times `widen`: only a leaf's hit culls more), nearest walked next
            // and the others pushed farthest first.
            let mut mask = hits & !leaves;
            if t_max < t_node {
                for h in 0..H {
                    let t = Vec4::from_slice(&ts[4 * h..4 * h + 4]);
                    mask &= !(t.cmpgt(Vec4::splat(t_max)).bitmask() << (4 * h));
                }
            }
            if mask != 0 {
                let entry = |lane: usize| ts[lane];
                let first = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if mask == 0 {
                    current = node.child[first];
                    continue;
                }
                let second = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if mask == 0 {
                    let (near, far) = if entry(first) <= entry(second) { (first, second) } else { (second, first) };
                    push(stack, &mut top, (node.child[far], entry(far)));
                    current = node.child[near];
                    continue;
                }
                // Three or more: sorted by insertion, farthest first.
                let mut inner = [(0u32, 0.0f32); W];
                inner[0] = (node.child[first], entry(first));
                let mut n = 1;
                let mut rest = mask | 1 << second;
                while rest != 0 {
                    let lane = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    let t = entry(lane);
                    let mut k = n;
                    while k > 0 && inner[k - 1].1 < t {
                        inner[k] = inner[k - 1];
                        k -= 1;
                    }
                    inner[k] = (node.child[lane], t);
                    n += 1;
                }
                for &e in &inner[..n - 1] {
                    push(stack, &mut top, e);
                }
                current = inner[n - 1].0;
                continue;
            }
            // The next entry not already beyond the nearest hit.
            let next = loop {
                if top == 0 {
                    return best;
                }
                top -= 1;
                // SAFETY: `top` is below the length (`push`), and the entries below the old
                // `top` were all written there.
                let e = unsafe { stack.get_unchecked(top).assume_init() };
                if e.1 <= t_max {
                    break e.0;
                }
            };
            current = next;
        }
    }
}

/// Writes `e` at `top` and moves `top` up.
///
/// A walk pushes at most `W - 1` entries for each node level above the one it is at (it
/// goes down after pushing, and pops back only to a child of a node it pushed from), so
/// with a stack of [`stack_size`]`(depth)` `top` stays within it.
#[inline(always)]
fn push(stack: &mut [MaybeUninit<(u32, f32)>], top: &mut usize, e: (u32, f32)) {
    debug_assert!(*top < stack.len(), "a stack of at least stack_size(depth)");
    // SAFETY: `top` is below the length (above; `walk` checks the stack's length).
    unsafe { stack.get_unchecked_mut(*top) }.write(e);
    *top += 1;
}

/// The node test in one group of eight AVX lanes with fused multiply-subtracts, for
/// CPUs with AVX2 and FMA (chosen at run time: the default build stays portable).
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{H, Node8};
    use glam::Vec3A;
    use std::arch::x86_64::{
        __m256, _CMP_LE_OQ, _mm256_cmp_ps, _mm256_fmsub_ps, _mm256_load_ps, _mm256_max_ps, _mm256_min_ps,
        _mm256_movemask_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };

    // The two groups of four lanes of a plane are one aligned group of eight.
    const _: () = assert!(H == 2 && std::mem::align_of::<Node8>() >= 32);

    /// One ray's reciprocal direction and scaled origin in eight lanes, and its near and
    /// far plane of each axis.
    pub(super) struct Rays {
        inv: [__m256; 3],
        oi: [__m256; 3],
        near: [usize; 3],
        far: [usize; 3],
    }

    impl Rays {
        /// # Safety
        /// The CPU has AVX2 and FMA.
        #[inline(always)]
        pub(super) unsafe fn new(inv: Vec3A, oi: Vec3A, near: [usize; 3], far: [usize; 3]) -> Self {
            // SAFETY: the caller's.
            unsafe {
                Self {
                    inv: [_mm256_set1_ps(inv.x), _mm256_set1_ps(inv.y), _mm256_set1_ps(inv.z)],
                    oi: [_mm256_set1_ps(oi.x), _mm256_set1_ps(oi.y), _mm256_set1_ps(oi.z)],
                    near,
                    far,
                }
            }
        }

        /// The slab test of the node's eight boxes before `t_max` (far distances times
        /// `widen`): the mask of boxes hit, with their entry distances written to `ts`.
        /// The same test as the SSE one but for the rounding of `plane * inv - o * inv`,
        /// once here, twice there (the widening covers both).
        ///
        /// # Safety
        /// The CPU has AVX2 and FMA.
        #[inline(always)]
        pub(super) unsafe fn test(&self, node: &Node8, t_max: f32, widen: f32, ts: &mut [f32; 8]) -> u32 {
            // SAFETY: the caller's; planes `i * H .. i * H + 2` are 32 aligned bytes of
            // the 64-aligned node.
            unsafe {
                let group = |i: usize| _mm256_load_ps(node.planes.as_ptr().add(i).cast::<f32>());
                let t = |i: usize, axis: usize| _mm256_fmsub_ps(group(i), self.inv[axis], self.oi[axis]);
                let (n, f) = (self.near, self.far);
                let a = _mm256_max_ps(
                    _mm256_max_ps(t(n[0], 0), t(n[1], 1)),
                    _mm256_max_ps(t(n[2], 2), _mm256_setzero_ps()),
                );
                let b = _mm256_min_ps(
                    _mm256_min_ps(t(f[0], 0), t(f[1], 1)),
                    _mm256_min_ps(t(f[2], 2), _mm256_set1_ps(t_max)),
                );
                _mm256_storeu_ps(ts.as_mut_ptr(), a);
                _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(a, _mm256_mul_ps(b, _mm256_set1_ps(widen)))) as u32
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::{stream, uniform};

    /// Every lane of a blank node is the empty box, `+inf` to `-inf`, on every axis (a
    /// max plane left at `+inf`, or a min at `-inf`, fails it).
    #[test]
    fn blank_lanes_are_empty_boxes() {
        for lane in 0..W {
            assert_eq!(Bvh8::lane_box(&BLANK, lane), (Vec3A::INFINITY, Vec3A::NEG_INFINITY), "lane {lane}");
        }
    }

    /// Random boxes, some tiny, some large, some repeated.
    fn boxes(seed: u64, n: usize) -> Vec<ObAabb> {
        let mut rng = stream(seed, 0);
        let mut u = || uniform(&mut rng);
        (0..n)
            .map(|k| {
                let c = Vec3A::new(10.0 * u() - 5.0, 10.0 * u() - 5.0, 10.0 * u() - 5.0);
                let h = Vec3A::new(u(), u(), u()) * if k % 7 == 0 { 2.0 } else { 0.05 };
                if k % 11 == 0 { ObAabb::new(Vec3A::ONE, Vec3A::ONE * 1.5) } else { ObAabb::new(c - h, c + h) }
            })
            .collect()
    }

    /// Every box lands in exactly one leaf, within the boxes of every node above it; leaves
    /// hold at most `per_leaf` boxes; the measured depth is the deepest leaf's level; no
    /// node is empty. (Every eleventh box is the same one: a few hundred copies make the
    /// binary tree a chain, over 30 eight-wide levels deep.)
    #[test]
    fn the_widened_tree_holds_every_box_once_inside_its_ancestors() {
        for (seed, n, per_leaf) in [(1, 1, 4), (2, 5, 1), (3, 300, 4), (4, 3000, 4), (5, 3000, 1)] {
            let input = boxes(seed, n);
            let mut leaves = Vec::new();
            let tree = Bvh8::build(&input, per_leaf, |ix| {
                leaves.push(ix.to_vec());
                [leaves.len() as u32 - 1, ix.len() as u32]
            });
            let mut seen = vec![0u32; n];
            let mut deepest = 0;
            // (node, its box as min/max, level)
            let mut todo = vec![(0usize, Vec3A::NEG_INFINITY, Vec3A::INFINITY, 1usize)];
            let inside = |lo: Vec3A, hi: Vec3A, b: &ObAabb| b.min.cmpge(lo).all() && b.max.cmple(hi).all();
            while let Some((at, lo, hi, level)) = todo.pop() {
                let node = &tree.nodes[at];
                let used = (0..W).filter(|&l| node.child[l] != EMPTY).count();
                assert!(used >= 1, "seed {seed}: an empty node");
                for lane in 0..W {
                    let c = node.child[lane];
                    if c == EMPTY {
                        continue;
                    }
                    let (clo, chi) = Bvh8::lane_box(node, lane);
                    assert!(clo.cmpge(lo).all() && chi.cmple(hi).all(), "seed {seed}: a child outside its parent");
                    if c & LEAF != 0 {
                        deepest = deepest.max(level);
                        let ix = &leaves[(c & !LEAF) as usize];
                        assert_eq!(node.payload[lane] as usize, ix.len());
                        assert!(!ix.is_empty() && ix.len() <= per_leaf as usize, "seed {seed}: a leaf of {}", ix.len());
                        for &i in ix {
                            assert!(inside(clo, chi, &input[i as usize]), "seed {seed}: box {i} outside its leaf");
                            seen[i as usize] += 1;
                        }
                    } else {
                        todo.push((c as usize, clo, chi, level + 1));
                    }
                }
            }
            assert!(seen.iter().all(|&k| k == 1), "seed {seed}: a box missing or repeated");
            assert_eq!(tree.depth(), deepest, "seed {seed}");
            assert!(n < 3000 || tree.depth() > 30, "seed {seed}: copies of one box make a deep tree");
        }
    }
}
