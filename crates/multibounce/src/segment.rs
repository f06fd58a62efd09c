//! The position-free segment term `S(d0, ..., dk)` of Cui et al. 2023.
//!
//! `S` is the depth integral of the transmittances of a path of travel directions with
//! the per-collision `|Lambda|` factors left out (MODEL.md sections 3-5). Every conductor
//! path is `N` downward directions followed by upward ones, and for those the invariance
//! principle gives the two-term recursion
//! `S(d0..dk) = S1(d0, dk) (S(d0..d_{k-1}) + S(d1..dk))`, `S1 = 1 / (|Lambda(d0)| + Lambda(dk))`.
//!
//! [`SegmentTerm`] is the incremental dynamic programme of the supplementary's Algorithm 1:
//! fix `Lambda_o = Lambda(wo)`, push the signed Lambda of each travel direction, and read
//! `S(d0..dj, wo)` after each push. Only sums of positive rates appear in denominators, so
//! it has no singularity and no cancellation (compare [`crate::models::bitterli2022`]'s
//! differences of rates).
//!
//! State after pushing `N` downward rates `l_1..l_N` and some upward rates `u`:
//! `e_n = 1 / (Lambda_o + l_n)` and
//! `g_n = sum over the ways the upward directions can leave down-segment n`, so that
//! `S = e_1 (g_1 + e_2 (g_2 + ... e_N g_N))`. Before the first upward push
//! `S = prod e_n`, kept as a running product.

/// Largest bounce count any estimator supports: the segment term's fixed-size capacity.
pub const MAX_BOUNCES: usize = 256;

/// Capacity of the fixed-size path arrays used for bounce limits up to this value (the
/// default limit is 10): most evaluations never touch the 256-slot arrays.
pub const SMALL_CAP: usize = 16;

/// Incremental segment term for paths ending in a fixed exit direction `wo`.
///
/// `CAP` bounds the number of *downward* directions (at most the path's bounce count).
/// Preconditions (checked by `debug_assert!`): all downward pushes come before any upward
/// one (true of every path reflection can make: reflection strictly increases `z`), and
/// at most `CAP` downward pushes. A path that breaks the order reads `S = 0` in release.
#[derive(Clone, Debug)]
pub struct SegmentTerm<const CAP: usize> {
    lambda_o: f32,
    n: usize,
    has_up: bool,
    broken: bool,
    product: f32,
    /// `S` after the last upward push (the g-loop computes it on the way).
    value: f32,
    e: [f32; CAP],
    g: [f32; CAP],
    l: [f32; CAP],
}

impl<const CAP: usize> SegmentTerm<CAP> {
    /// A segment term for paths ending in a direction of (positive) Lambda `lambda_o`.
    #[must_use]
    #[inline]
    pub fn new(lambda_o: f32) -> Self {
        debug_assert!(lambda_o >= 0.0, "the exit direction must point up");
        Self {
            lambda_o,
            n: 0,
            has_up: false,
            broken: false,
            product: 1.0,
            value: 0.0,
            e: [0.0; CAP],
            g: [0.0; CAP],
            l: [0.0; CAP],
        }
    }

    /// Appends a travel direction by its *signed* Lambda (negative: downward).
    #[inline]
    pub fn push(&mut self, lambda: f32) {
        if lambda < 0.0 {
            debug_assert!(!self.has_up, "a downward direction after an upward one");
            debug_assert!(self.n < CAP, "more downward directions than the capacity");
            if self.has_up || self.n >= CAP {
                self.broken = true;
                return;
            }
            let l = -lambda;
            let e = 1.0 / (self.lambda_o + l);
            self.l[self.n] = l;
            self.e[self.n] = e;
            self.g[self.n] = 0.0;
            self.product *= e;
            self.n += 1;
        } else {
            let n = self.n;
            if n == 0 {
                // The path starts upward: S = 0 whatever follows.
                self.broken = true;
                return;
            }
            // The last downward segment gains one more upward continuation. The same
            // top-down pass accumulates S = e_1 (g_1 + e_2 (g_2 + ... e_N g_N)).
            let top = n - 1;
            let mut g = if self.has_up { self.g[top] } else { 1.0 } / (lambda + self.l[top]);
            self.g[top] = g;
            let mut s = self.e[top] * g;
            self.has_up = true;
            for i in (0..top).rev() {
                g = (self.g[i] + g) / (lambda + self.l[i]);
                self.g[i] = g;
                s = self.e[i] * (s + g);
            }
            self.value = s;
        }
    }

    /// What [`Self::value`] would read after `push(lambda)`, without pushing.
    #[must_use]
    #[inline]
    pub fn peek(&self, lambda: f32) -> f32 {
        if self.broken {
            return 0.0;
        }
        if lambda < 0.0 {
            if self.has_up || self.n >= CAP {
                return 0.0;
            }
            return self.product / (self.lambda_o - lambda);
        }
        let n = self.n;
        if n == 0 {
            return 0.0;
        }
        let top = n - 1;
        let mut g = if self.has_up { self.g[top] } else { 1.0 } / (lambda + self.l[top]);
        let mut s = self.e[top] * g;
        for i in (0..top).rev() {
            g = (self.g[i] + g) / (lambda + self.l[i]);
            s = self.e[i] * (s + g);
        }
        s
    }

    /// `S(d0, ..., dj, wo)` for the directions pushed so far (0 before the first push).
    #[must_use]
    #[inline]
    pub fn value(&self) -> f32 {
        if self.broken || self.n == 0 {
            return 0.0;
        }
        if self.has_up { self.value } else { self.product }
    }
}

/// `S(d0, ..., d_{k-1}, wo)` of a whole path given the signed Lambdas of its travel
/// directions and `Lambda(wo) >= 0`. `lambdas.len()` must not exceed [`MAX_BOUNCES`].
#[must_use]
pub fn segment_term(lambdas: &[f32], lambda_o: f32) -> f32 {
    debug_assert!(lambdas.len() <= MAX_BOUNCES);
    if lambdas.len() <= SMALL_CAP {
        let mut s = SegmentTerm::<SMALL_CAP>::new(lambda_o);
        lambdas.iter().for_each(|&l| s.push(l));
        s.value()
    } else {
        let mut s = SegmentTerm::<MAX_BOUNCES>::new(lambda_o);
        lambdas.iter().for_each(|&l| s.push(l));
        s.value()
    }
}

/// `S1(d0, d1) = 1 / (|Lambda(d0)| + Lambda(d1))` for `d0` down and `d1` up, else 0.
#[must_use]
#[inline]
pub fn s1(lambda0: f32, lambda1: f32) -> f32 {
    if lambda0 >= 0.0 || lambda1 < 0.0 {
        return 0.0;
    }
    1.0 / (-lambda0 + lambda1)
}

/// The two-term recursion `S(d0..dk) = S1(d0, dk) (S(d0..d_{k-1}) + S(d1..dk))` over the
/// whole list of signed Lambdas (the last entry is the exit direction), in f64 with
/// memoisation. A reference for tests, independent of [`SegmentTerm`]; allocates.
#[must_use]
pub fn segment_term_recursive(lambdas: &[f64]) -> f64 {
    let k = lambdas.len();
    if k < 2 {
        return 0.0;
    }
    // memo[i][j]: S(d_i .. d_j).
    let mut memo = vec![vec![0.0f64; k]; k];
    for len in 1..k {
        for i in 0..k - len {
            let j = i + len;
            let (a, b) = (lambdas[i], lambdas[j]);
            if a >= 0.0 || b < 0.0 {
                memo[i][j] = 0.0;
                continue;
            }
            let s1 = 1.0 / (-a + b);
            memo[i][j] = if len == 1 { s1 } else { s1 * (memo[i][j - 1] + memo[i + 1][j]) };
        }
    }
    memo[0][k - 1]
}
