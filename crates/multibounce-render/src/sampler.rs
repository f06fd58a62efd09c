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
//! A value costs about 80 instructions (three bit reversals, three Laine-Karras hashes, a
//! 64-bit mix; callgrind), about 9 % of a depth-1 render's time.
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
                // A third seed from the first two (an odd multiple, so it differs from both).
                let h2 = (h as u32 ^ (h >> 32) as u32).wrapping_mul(0x9e37_79b9) ^ 0x85eb_ca6b;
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
