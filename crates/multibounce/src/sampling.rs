//! Random streams and the small sampling helpers every estimator shares.

use rand_core::Rng;

/// The explicit random stream every stochastic routine takes. PCG32: small state, fast,
/// and with independent streams selected by a sequence number.
pub type Stream = rand_pcg::Pcg32;

/// A stream for `(seed, sequence)`: the same pair always gives the same numbers, so a
/// caller can derive one stream per pixel, sample or task and stay thread-count invariant.
#[must_use]
pub fn stream(seed: u64, sequence: u64) -> Stream {
    // Mix the sequence so that neighbouring indices give unrelated states.
    let mut s = Stream::new(seed ^ 0x9e37_79b9_7f4a_7c15, splitmix(sequence));
    let _ = s.next_u32();
    s
}

/// SplitMix64 finaliser: a bijective scramble of a 64-bit index.
#[must_use]
#[inline]
pub fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform f32 in `[0, 1)` (24 random bits).
#[must_use]
#[inline]
pub fn uniform(rng: &mut Stream) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// An exponential free-flight length with the given rate (rate > 0): `-ln(1 - u) / rate`.
#[must_use]
#[inline]
pub fn exponential(rng: &mut Stream, rate: f32) -> f32 {
    -(1.0 - uniform(rng)).ln() / rate
}

/// A cosine-distributed direction on the upper hemisphere for the uniforms `(u1, u2)`
/// (density `z / pi`): the one cosine sampler every model and the renderer use.
#[must_use]
#[inline]
pub fn cosine_hemisphere(u1: f32, u2: f32) -> glam::Vec3 {
    let r = u1.sqrt();
    let (sin, cos) = (std::f32::consts::TAU * u2).sin_cos();
    glam::Vec3::new(r * cos, r * sin, (1.0 - u1).max(0.0).sqrt())
}
