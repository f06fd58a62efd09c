//! The sample values of a path: independent uniforms, or a low-discrepancy sequence over
//! the passes of each pixel.
//!
//! `sobol` is the shuffled, Owen-scrambled Sobol' sequence of Burley ("Practical
//! Hash-based Owen Scrambling", JCGT 2020), padded in pairs of dimensions: each request
//! of a path (the pixel position, then per vertex the light choice, light position, BSDF
//! lobe, BSDF sample and roulette) takes the first two Sobol' dimensions (the van der
//! Corput sequence and the Pascal matrix, a (0, 2)-sequence in base 2) of the pass index,
//! the index shuffled and the digits scrambled with hashes of (seed, pixel, request);
//! single decisions take the scrambled van der Corput sequence. The passes of a pixel are
//! then stratified in every such pair: for `2^m` passes, each of the `2^m` elementary
//! boxes of any shape holds exactly one point (a (0, m, 2)-net), whatever the hash.
//! A request costs about 80 instructions one by one (three bit reversals, three
//! Laine-Karras hashes, a 64-bit mix; callgrind); a path vertex makes its five requests
//! together ([`PathSamples::vertex`]), in SSE lanes where the build has SSE4.1. On the
//! default scene (`heitz2016`, one thread) that took Sobol' renders from 0.87x to 0.94x the
//! samples per second of independent values.
//! pbrt-v4's `zsobol` draws the same kind of points and, in addition, orders the pixels
//! along a Morton curve to spread the error as blue noise; that ordering is not
//! reproduced, so `zsobol`, `sobol`, `paddedsobol`, `halton`, `pmj02bn` and `stratified`
//! in a scene file all render with this sampler (a warning says so).

use multibounce::sampling::{Stream, splitmix, uniform};

/// Which values a path draws.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PixelSampler {
    /// Independent uniforms from the path's stream.
    #[default]
    Independent,
    /// Shuffled, scrambled Sobol' points over the passes of each pixel.
    Sobol,
}

impl PixelSampler {
    /// Accepted names.
    pub const NAMES: &'static str = "independent, sobol";

    /// The name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Independent => "independent",
            Self::Sobol => "sobol",
        }
    }
}

impl std::str::FromStr for PixelSampler {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "independent" => Ok(Self::Independent),
            "sobol" => Ok(Self::Sobol),
            other => Err(format!("unknown pixel sampler '{other}': expected one of {}", Self::NAMES)),
        }
    }
}

impl std::fmt::Display for PixelSampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The values one path vertex draws, all at once: next-event estimation's light choice
/// and light position, the BSDF's lobe choice and direction, and the roulette.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexSamples {
    pub light: f32,
    pub light_u: [f32; 2],
    pub lobe: f32,
    pub bsdf_u: [f32; 2],
    pub roulette: f32,
}

/// The sample values of one path (one pass of one pixel).
pub struct PathSamples<'a> {
    rng: &'a mut Stream,
    /// `(bit-reversed pass index, per-pixel seed)` for the Sobol' points; `None`:
    /// independent.
    sobol: Option<(u32, u64)>,
    dimension: u64,
}

impl<'a> PathSamples<'a> {
    /// The values of pass `pass` of the pixel whose seed is `pixel_seed` (the same for
    /// every pass of the pixel); independent values come from `rng`.
    pub fn new(kind: PixelSampler, rng: &'a mut Stream, pass: u32, pixel_seed: u64) -> Self {
        // The index is kept bit-reversed: every scramble of it starts there.
        let sobol = (kind == PixelSampler::Sobol).then_some((pass.reverse_bits(), pixel_seed));
        Self { rng, sobol, dimension: 0 }
    }

    /// The hash of the next dimension (one 64-bit mix of the pixel seed and the
    /// dimension; its halves seed the index shuffle and the first scramble).
    #[inline]
    fn next_hash(&mut self, seed: u64) -> u64 {
        self.dimension += 1;
        splitmix(seed.wrapping_add(self.dimension.wrapping_mul(0xd1b5_4a32_d192_ed03)))
    }

    /// The next vertex's values: the five requests `get1d`, `get2d`, `get1d`, `get2d`,
    /// `get1d`, with the same values. Every vertex takes all five whether or not it uses
    /// them (a specular vertex samples no light, the roulette starts at depth 3), so the
    /// values of each depth keep their dimensions across the passes of a pixel. Sobol'
    /// points are made four lanes at a time where the build has SSE4.1 (x86-64-v2, this
    /// workspace's default): Sobol' renders of the default scene 1.08x faster than five
    /// requests one by one.
    #[inline]
    pub fn vertex(&mut self) -> VertexSamples {
        #[cfg(all(target_arch = "x86_64", target_feature = "sse4.1"))]
        if let Some((reversed_index, seed)) = self.sobol {
            let hashes: [u64; 5] = std::array::from_fn(|_| self.next_hash(seed));
            // SAFETY: the build enables SSE4.1 (the `cfg` above), so every CPU it runs on
            // has it.
            return unsafe { lanes::sobol_vertex(reversed_index, hashes) };
        }
        self.vertex_one_by_one()
    }

    /// [`Self::vertex`] by five requests in turn.
    #[inline]
    fn vertex_one_by_one(&mut self) -> VertexSamples {
        VertexSamples {
            light: self.get1d(),
            light_u: self.get2d(),
            lobe: self.get1d(),
            bsdf_u: self.get2d(),
            roulette: self.get1d(),
        }
    }

    /// One value in `[0, 1)`.
    #[inline]
    pub fn get1d(&mut self) -> f32 {
        match self.sobol {
            None => uniform(self.rng),
            Some((reversed_index, seed)) => {
                let h = self.next_hash(seed);
                // The shuffled index i = scramble(index); the point is
                // scramble(reverse(i)) = reverse(LK(i)) (van der Corput, then Owen).
                let i = laine_karras(reversed_index, h as u32).reverse_bits();
                to_unit(laine_karras(i, (h >> 32) as u32).reverse_bits())
            }
        }
    }

    /// Two values in `[0, 1)`.
    #[inline]
    pub fn get2d(&mut self) -> [f32; 2] {
        match self.sobol {
            None => [uniform(self.rng), uniform(self.rng)],
            Some((reversed_index, seed)) => {
                let h = self.next_hash(seed);
                let h2 = third_seed(h);
                let i = laine_karras(reversed_index, h as u32).reverse_bits();
                [
                    to_unit(laine_karras(i, (h >> 32) as u32).reverse_bits()),
                    // scramble(sobol_1(i)) = reverse(LK(reverse(sobol_1(i)))).
                    to_unit(laine_karras(sobol_dim1_reversed(i), h2).reverse_bits()),
                ]
            }
        }
    }
}

/// A third scramble seed of a 2D request from the two halves of its hash (an odd
/// multiple, so it differs from both).
#[inline(always)]
fn third_seed(h: u64) -> u32 {
    (h as u32 ^ (h >> 32) as u32).wrapping_mul(0x9e37_79b9) ^ 0x85eb_ca6b
}

/// The Sobol' values of a vertex in SSE lanes: the same hashes, scrambles and bit
/// reversals as the requests one by one, on four 32-bit lanes at a time (`pmulld` for the
/// hash's multiplies, `pshufb` byte and nibble tables for the reversals).
#[cfg(all(target_arch = "x86_64", target_feature = "sse4.1"))]
mod lanes {
    use super::{VertexSamples, sobol_dim1_reversed, third_seed};
    use std::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_and_si128, _mm_cvtepi32_ps, _mm_mul_ps, _mm_mullo_epi32, _mm_or_si128,
        _mm_set1_epi8, _mm_set1_epi32, _mm_set1_ps, _mm_setr_epi8, _mm_setr_epi32, _mm_shuffle_epi8, _mm_slli_epi16,
        _mm_srli_epi16, _mm_srli_epi32, _mm_xor_si128,
    };

    /// [`super::laine_karras`] in each lane.
    #[inline]
    #[target_feature(enable = "sse4.1")]
    fn laine_karras(x: __m128i, seed: __m128i) -> __m128i {
        let mut x = _mm_add_epi32(x, seed);
        for m in [0x6c50_b47c_u32, 0xb82f_1e52, 0xc7af_e638, 0x8d22_f6e6] {
            x = _mm_xor_si128(x, _mm_mullo_epi32(x, _mm_set1_epi32(m as i32)));
        }
        x
    }

    /// `u32::reverse_bits` in each lane: the bytes reversed, then each byte's nibbles
    /// swapped and reversed by a table.
    #[inline]
    #[target_feature(enable = "sse4.1")]
    fn reverse_bits(x: __m128i) -> __m128i {
        let x = _mm_shuffle_epi8(x, _mm_setr_epi8(3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12));
        let table = _mm_setr_epi8(0, 8, 4, 12, 2, 10, 6, 14, 1, 9, 5, 13, 3, 11, 7, 15);
        let low = _mm_set1_epi8(0x0f);
        let (lo, hi) = (_mm_and_si128(x, low), _mm_and_si128(_mm_srli_epi16(x, 4), low));
        // Table values are below 16, so the 16-bit shift moves nothing across bytes.
        _mm_or_si128(_mm_slli_epi16(_mm_shuffle_epi8(table, lo), 4), _mm_shuffle_epi8(table, hi))
    }

    /// The lanes of `x`.
    #[inline]
    #[target_feature(enable = "sse4.1")]
    fn split(x: __m128i) -> [u32; 4] {
        // SAFETY: `__m128i` and `[u32; 4]` are 16 plain bytes.
        unsafe { std::mem::transmute(x) }
    }

    /// Each lane's fixed-point fraction as `f32` ([`super::to_unit`]).
    #[inline]
    #[target_feature(enable = "sse4.1")]
    fn to_unit(x: __m128i) -> [f32; 4] {
        let v = _mm_mul_ps(_mm_cvtepi32_ps(_mm_srli_epi32(x, 8)), _mm_set1_ps(1.0 / 16_777_216.0));
        // SAFETY: `__m128` and `[f32; 4]` are 16 plain bytes.
        unsafe { std::mem::transmute(v) }
    }

    /// The vertex's five requests (1D, 2D, 1D, 2D, 1D) from their dimension hashes.
    #[inline]
    #[target_feature(enable = "sse4.1")]
    pub(super) fn sobol_vertex(reversed_index: u32, h: [u64; 5]) -> VertexSamples {
        let lo = |k: usize| h[k] as u32 as i32;
        let hi = |k: usize| (h[k] >> 32) as u32 as i32;
        let index = _mm_set1_epi32(reversed_index as i32);
        // The shuffled index of each request.
        let a = split(reverse_bits(laine_karras(index, _mm_setr_epi32(lo(0), lo(1), lo(2), lo(3)))));
        let i4 = split(reverse_bits(laine_karras(index, _mm_set1_epi32(lo(4)))))[0];
        // Each request's first value, then the second values of the 2D requests.
        let first = to_unit(reverse_bits(laine_karras(
            _mm_setr_epi32(a[0] as i32, a[1] as i32, a[2] as i32, a[3] as i32),
            _mm_setr_epi32(hi(0), hi(1), hi(2), hi(3)),
        )));
        let rest = to_unit(reverse_bits(laine_karras(
            _mm_setr_epi32(i4 as i32, sobol_dim1_reversed(a[1]) as i32, sobol_dim1_reversed(a[3]) as i32, 0),
            _mm_setr_epi32(hi(4), third_seed(h[1]) as i32, third_seed(h[3]) as i32, 0),
        )));
        VertexSamples {
            light: first[0],
            light_u: [first[1], rest[1]],
            lobe: first[2],
            bsdf_u: [first[3], rest[2]],
            roulette: rest[0],
        }
    }
}

/// A 32-bit fixed-point fraction as an `f32` in `[0, 1)` (its top 24 bits).
#[inline]
fn to_unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Column `j` of the second Sobol' dimension's generator matrix (the Pascal matrix mod 2):
/// `v_j = v_{j-1} ^ (v_{j-1} >> 1)` from `v_0 = 2^31`.
const fn pascal_columns() -> [u32; 32] {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut j = 1;
    while j < 32 {
        v[j] = v[j - 1] ^ (v[j - 1] >> 1);
        j += 1;
    }
    v
}

/// The bit-reversed matrix applied to each byte of the index: `PASCAL_BYTES[k][b]` is
/// the XOR of the reversed columns `8k + i` for the set bits `i` of `b`.
const PASCAL_BYTES: [[u32; 256]; 4] = {
    let v = pascal_columns();
    let mut t = [[0u32; 256]; 4];
    let mut k = 0;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            let mut x = 0;
            let mut i = 0;
            while i < 8 {
                if b & (1 << i) != 0 {
                    x ^= v[8 * k + i].reverse_bits();
                }
                i += 1;
            }
            t[k][b] = x;
            b += 1;
        }
        k += 1;
    }
    t
};

/// The second Sobol' dimension of `index`, bit-reversed: the Pascal matrix times its
/// bits, a byte at a time (four table reads instead of a loop over 32 bits).
#[inline]
fn sobol_dim1_reversed(index: u32) -> u32 {
    let b = index.to_le_bytes();
    PASCAL_BYTES[0][b[0] as usize]
        ^ PASCAL_BYTES[1][b[1] as usize]
        ^ PASCAL_BYTES[2][b[2] as usize]
        ^ PASCAL_BYTES[3][b[3] as usize]
}

/// Laine and Karras's hash-based approximation of a nested uniform (Owen) scramble, on
/// bit-reversed values: each output bit depends on the same and lower bits of the input.
/// Owen scrambling a fixed-point fraction `x` is `reverse(laine_karras(reverse(x)))`
/// (Burley 2020): each digit permuted by a hash of the digits above it.
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::stream;

    /// For 2^m passes, every 2D dimension pair of a pixel is a (0, m, 2)-net: each
    /// elementary box of area 2^-m (all 2^k x 2^(m-k) shapes) holds exactly one point, for
    /// any pixel seed and any dimension. Independent uniforms fail this.
    #[test]
    fn sobol_pairs_are_nets_for_every_seed_and_dimension() {
        let m = 8u32;
        let n = 1u32 << m;
        for seed in [1u64, 7, 12345] {
            for dim in 0..5 {
                let points: Vec<[f32; 2]> = (0..n)
                    .map(|p| {
                        let mut rng = stream(0, 0);
                        let mut s = PathSamples::new(PixelSampler::Sobol, &mut rng, p, seed);
                        for _ in 0..dim {
                            let _ = s.get2d();
                        }
                        s.get2d()
                    })
                    .collect();
                for k in 0..=m {
                    let (nx, ny) = (1u32 << k, 1u32 << (m - k));
                    let mut seen = vec![false; n as usize];
                    for q in &points {
                        let cell = (q[0] * nx as f32) as u32 * ny + (q[1] * ny as f32) as u32;
                        assert!(!seen[cell as usize], "seed {seed} dim {dim}: box {k} holds two points");
                        seen[cell as usize] = true;
                    }
                }
            }
        }
        // The test can fail: independent points are not a net.
        let mut rng = stream(3, 0);
        let mut s = PathSamples::new(PixelSampler::Independent, &mut rng, 0, 0);
        let mut seen = vec![false; n as usize];
        let collision = (0..n).any(|_| {
            let q = s.get2d();
            let cell = ((q[0] * 16.0) as usize) * 16 + (q[1] * 16.0) as usize;
            std::mem::replace(&mut seen[cell], true)
        });
        assert!(collision);
    }

    /// One-dimensional values are stratified over the passes too, and different pixels
    /// and dimensions get different scrambles.
    #[test]
    fn sobol_1d_values_are_stratified_and_decorrelated() {
        let n = 64u32;
        let values = |seed: u64, skip: usize| -> Vec<f32> {
            (0..n)
                .map(|p| {
                    let mut rng = stream(0, 0);
                    let mut s = PathSamples::new(PixelSampler::Sobol, &mut rng, p, seed);
                    for _ in 0..skip {
                        let _ = s.get1d();
                    }
                    s.get1d()
                })
                .collect()
        };
        for (seed, skip) in [(1, 0), (1, 3), (99, 0)] {
            let mut cells: Vec<u32> = values(seed, skip).iter().map(|v| (v * n as f32) as u32).collect();
            cells.sort_unstable();
            assert_eq!(cells, (0..n).collect::<Vec<_>>(), "seed {seed} dimension {skip}");
        }
        assert_ne!(values(1, 0), values(2, 0));
        assert_ne!(values(1, 0), values(1, 1));
    }

    /// A vertex's Sobol' values made together (four lanes at a time on x86-64-v2) are the
    /// five requests made one by one, for many pixels, passes and depths. (Independent
    /// values take the one-by-one path itself: nothing to compare.)
    #[test]
    fn a_vertex_draws_its_five_requests() {
        for k in 0..3000u32 {
            let (pass, seed) = (k.wrapping_mul(2_654_435_761) >> (k % 32), splitmix(u64::from(k)));
            let (mut r1, mut r2) = (stream(u64::from(k), 5), stream(u64::from(k), 5));
            let mut a = PathSamples::new(PixelSampler::Sobol, &mut r1, pass, seed);
            let mut b = PathSamples::new(PixelSampler::Sobol, &mut r2, pass, seed);
            let _ = (a.get2d(), b.get2d());
            for depth in 0..4 {
                assert_eq!(a.vertex(), b.vertex_one_by_one(), "pass {pass} depth {depth}");
            }
            assert_eq!(a.get1d().to_bits(), b.get1d().to_bits());
        }
    }

    /// The byte tables give the matrix product of the bit loop.
    #[test]
    fn the_tabulated_pascal_matrix_equals_the_bit_loop() {
        let v = pascal_columns();
        for k in 0..10_000u32 {
            let i = if k < 300 { k } else { splitmix(u64::from(k)) as u32 };
            let slow = (0..32).filter(|j| i >> j & 1 == 1).fold(0u32, |x, j| x ^ v[j]);
            assert_eq!(sobol_dim1_reversed(i).reverse_bits(), slow, "index {i}");
        }
        // The first points of the second Sobol' dimension in natural order.
        let first: Vec<u32> = (0..4).map(|i| sobol_dim1_reversed(i).reverse_bits() >> 30).collect();
        assert_eq!(first, [0, 2, 3, 1]);
    }

    #[test]
    fn names_round_trip() {
        for s in [PixelSampler::Independent, PixelSampler::Sobol] {
            assert_eq!(s.name().parse::<PixelSampler>(), Ok(s));
        }
        assert!("zsobol".parse::<PixelSampler>().unwrap_err().contains("independent, sobol"));
    }
}
