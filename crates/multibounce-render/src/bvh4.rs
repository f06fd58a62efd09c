//! A four-wide BVH with uncompressed nodes, walked with SSE.
//!
//! The tree is obvhs's binary one (PLOC with reinsertion, leaves collapsed by the SAH to
//! at most [`LEAF_PRIMITIVES`] primitives), each node widened to four children by opening
//! the child of largest surface area until four are reached or only leaves are left. A
//! node keeps its four boxes as six `Vec4` planes (structure of arrays), so the slab test
//! of all four children is a dozen SSE operations, and each leaf keeps two words its owner
//! chose at build time (for primitives: where its groups of four are, `wide.rs`).
//!
//! It replaced the traversal of obvhs's compressed 8-wide tree (CWBVH) in issue 16: on the
//! traversal benchmark (1.3 M triangles, one thread) 2.30 -> 3.79 M primary and 1.60 ->
//! 2.30 M secondary rays per second, of which the widened tree with one-primitive leaf
//! tests gave 2.87 / 1.80 and the leaves tested four at a time most of the rest (the
//! steps are in `benches/speed/README.md`).

use glam::{Vec3A, Vec4};
use obvhs::aabb::Aabb as ObAabb;
use obvhs::bvh2::Bvh2;
use std::mem::MaybeUninit;

/// A child lane with nothing in it (its box is empty: `min > max`, never hit).
const EMPTY: u32 = u32::MAX;

/// Set in `child` for a leaf, whose first payload word is the rest.
const LEAF: u32 = 1 << 31;

/// The most primitives a leaf holds: one group of four for the tests.
pub(crate) const LEAF_PRIMITIVES: u32 = 4;

/// Stack entries a walk needs for a tree of `depth` node levels (each level below the
/// root pushes at most three).
#[must_use]
pub(crate) fn stack_size(depth: usize) -> usize {
    3 * depth + 1
}

/// Four children: their boxes as planes (lane k: child k) and what each holds.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node4 {
    /// min x, max x, min y, max y, min z, max z.
    planes: [Vec4; 6],
    /// An inner child's node index, `LEAF | payload[0]` for a leaf, or [`EMPTY`].
    child: [u32; 4],
    /// A leaf's second payload word.
    payload: [u32; 4],
}

const BLANK: Node4 = Node4 {
    planes: [
        Vec4::INFINITY,
        Vec4::NEG_INFINITY,
        Vec4::INFINITY,
        Vec4::NEG_INFINITY,
        Vec4::INFINITY,
        Vec4::NEG_INFINITY,
    ],
    child: [EMPTY; 4],
    payload: [0; 4],
};

/// The tree; `nodes[0]` is the root (none for no boxes).
#[derive(Clone, Debug, Default)]
pub(crate) struct Bvh4 {
    nodes: Vec<Node4>,
    /// Node levels (the root alone: 1).
    depth: usize,
}

impl Bvh4 {
    /// The tree over `boxes` (each finite with `min <= max`), with leaves of at most
    /// `per_leaf` (1 to [`LEAF_PRIMITIVES`]) boxes; `leaf(indices)` is called once per
    /// leaf with its boxes' indices and returns the two words the leaf keeps (the first
    /// below 2^31).
    pub(crate) fn build(boxes: &[ObAabb], per_leaf: u32, mut leaf: impl FnMut(&[u32]) -> [u32; 2]) -> Self {
        if boxes.is_empty() {
            return Self::default();
        }
        let params = obvhs::BvhBuildParams {
            max_prims_per_leaf: per_leaf.clamp(1, LEAF_PRIMITIVES),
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
            let mut kids = [first, first + 1, 0, 0];
            let mut n = 2;
            while n < 4 {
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
        mut node: Node4,
        lane: usize,
        b2: &Bvh2,
        k: usize,
        inner: u32,
        leaf: &mut impl FnMut(&[u32]) -> [u32; 2],
    ) -> Node4 {
        let n = &b2.nodes[k];
        let (lo, hi) = (n.aabb.min, n.aabb.max);
        for (axis, (l, h)) in [(lo.x, hi.x), (lo.y, hi.y), (lo.z, hi.z)].into_iter().enumerate() {
            node.planes[2 * axis][lane] = l;
            node.planes[2 * axis + 1][lane] = h;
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
    #[inline(always)]
    pub(crate) fn walk<T>(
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
        debug_assert!(stack.len() >= stack_size(self.depth), "a stack of at least stack_size(depth)");
        // A zero direction component becomes a tiny one of the same sign, so that no slab
        // distance is 0 * inf.
        let tiny = |c: f32| if c.abs() < 1e-20 { 1e-20f32.copysign(c) } else { c };
        let inv = Vec3A::ONE / Vec3A::new(tiny(d.x), tiny(d.y), tiny(d.z));
        let oi = o * inv;
        let (ix, iy, iz) = (Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z));
        let (ox, oy, oz) = (Vec4::splat(oi.x), Vec4::splat(oi.y), Vec4::splat(oi.z));
        // The near plane of each axis: the box's min for a positive direction, else its max.
        let (nx, ny, nz) = (usize::from(inv.x < 0.0), 2 + usize::from(inv.y < 0.0), 4 + usize::from(inv.z < 0.0));
        // The far distances are widened by a few ulps so that rounding never culls a box
        // the ray grazes.
        let widen = 1.0 + 4.0 * f32::EPSILON;
        let (mut top, mut t_max, mut best, mut current) = (0usize, t_max, None, 0u32);
        loop {
            let node = &self.nodes[current as usize];
            let p = &node.planes;
            let t0 = (p[nx] * ix - ox).max(p[ny] * iy - oy).max((p[nz] * iz - oz).max(Vec4::ZERO));
            let t1 = (p[nx ^ 1] * ix - ox).min(p[ny ^ 1] * iy - oy).min((p[nz ^ 1] * iz - oz).min(Vec4::splat(t_max)));
            let hit = t0.cmple(t1 * widen);
            // Leaf lanes have the top bit of `child` set (so do empty ones, never hit).
            let leaves = Vec4::from_array(node.child.map(f32::from_bits)).is_negative_bitmask();
            let mut mask = hit.bitmask() & leaves;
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
            // The inner children still before the nearest hit, nearest walked next and the
            // others pushed farthest first.
            let mut mask = (hit & t0.cmple(Vec4::splat(t_max))).bitmask() & !leaves;
            if mask != 0 {
                let first = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if mask == 0 {
                    current = node.child[first];
                    continue;
                }
                let second = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if mask == 0 {
                    let (near, far) = if t0[first] <= t0[second] { (first, second) } else { (second, first) };
                    stack[top].write((node.child[far], t0[far]));
                    top += 1;
                    current = node.child[near];
                    continue;
                }
                // Three or four: sorted by insertion, farthest first.
                let mut inner = [(node.child[first], t0[first]), (0, 0.0), (0, 0.0), (0, 0.0)];
                let mut n = 1;
                for lane in [second].into_iter().chain((0..4).filter(|&l| mask >> l & 1 == 1)) {
                    let t = t0[lane];
                    let mut k = n;
                    while k > 0 && inner[k - 1].1 < t {
                        inner[k] = inner[k - 1];
                        k -= 1;
                    }
                    inner[k] = (node.child[lane], t);
                    n += 1;
                }
                for &e in &inner[..n - 1] {
                    stack[top].write(e);
                    top += 1;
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
                // SAFETY: the entries below the old `top` were all written above.
                let e = unsafe { stack[top].assume_init() };
                if e.1 <= t_max {
                    break e.0;
                }
            };
            current = next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::{stream, uniform};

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
    /// binary tree a chain, over 50 levels deep.)
    #[test]
    fn the_widened_tree_holds_every_box_once_inside_its_ancestors() {
        for (seed, n, per_leaf) in [(1, 1, 4), (2, 5, 1), (3, 300, 4), (4, 3000, 4), (5, 3000, 1)] {
            let input = boxes(seed, n);
            let mut leaves = Vec::new();
            let tree = Bvh4::build(&input, per_leaf, |ix| {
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
                let used = (0..4).filter(|&l| node.child[l] != EMPTY).count();
                assert!(used >= 1, "seed {seed}: an empty node");
                for lane in 0..4 {
                    let c = node.child[lane];
                    if c == EMPTY {
                        continue;
                    }
                    let p = &node.planes;
                    let (clo, chi) = (
                        Vec3A::new(p[0][lane], p[2][lane], p[4][lane]),
                        Vec3A::new(p[1][lane], p[3][lane], p[5][lane]),
                    );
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
            assert!(n < 3000 || tree.depth() > 50, "seed {seed}: copies of one box make a deep tree");
        }
    }
}
