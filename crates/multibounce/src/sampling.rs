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

/// `(sin 2 pi u, cos 2 pi u)` for `u` in `[0, 1]` (an angle in turns: what every sampler of
/// an azimuth needs), within 2e-7 of the exact values (tested against f64).
///
/// Written out because it is hot (every visible-normal and cosine sample takes one):
/// libm's `sincosf` reduces an arbitrary argument in radians; here `u` is reduced exactly
/// to the nearest quarter turn, `u = q / 4 + r` with `|r| <= 1/8`, and the eighth of a turn
/// left is a Taylor polynomial in `r` (truncation below 3e-9), then rotated by `q` quarter
/// turns.
#[must_use]
#[inline]
#[allow(clippy::excessive_precision)] // the coefficients as computed, rounded by the compiler
pub fn sin_cos_turns(u: f32) -> (f32, f32) {
    debug_assert!((0.0..=1.0).contains(&u) || u.is_nan(), "u = {u} outside [0, 1]");
    let q = (4.0 * u).round();
    // Exact: u and q / 4 are within a factor of two of each other, or q = 0.
    let r = u - 0.25 * q;
    let r2 = r * r;
    // sin(2 pi r) and cos(2 pi r): the Taylor series of sin and cos at 2 pi r.
    let s = r
        * (std::f32::consts::TAU
            + r2 * (-41.341_702_240_399_755
                + r2 * (81.605_249_276_075_04 + r2 * (-76.705_859_753_061_36 + r2 * 42.058_693_944_897_634))));
    let c = 1.0
        + r2 * (-19.739_208_802_178_716
            + r2 * (64.939_394_022_668_28
                + r2 * (-85.456_817_206_693_71 + r2 * (60.244_641_371_876_64 + r2 * -26.426_256_783_374_39))));
    // Rotate by q quarter turns: (s, c), (c, -s), (-s, -c), (-c, s).
    let q = q as i32;
    let (a, b) = if q & 1 == 0 { (s, c) } else { (c, s) };
    (if q & 2 == 0 { a } else { -a }, if (q + 1) & 2 == 0 { b } else { -b })
}

/// A cosine-distributed direction on the upper hemisphere for the uniforms `(u1, u2)`
/// (density `z / pi`): the one cosine sampler every model and the renderer use.
#[must_use]
#[inline]
pub fn cosine_hemisphere(u1: f32, u2: f32) -> glam::Vec3 {
    let r = u1.sqrt();
    let (sin, cos) = sin_cos_turns(u2);
    glam::Vec3::new(r * cos, r * sin, (1.0 - u1).max(0.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against f64 at 2^20 + 1 points of [0, 1] (every quadrant boundary and its
    /// neighbours included): within 2e-7 of sin and cos. A wrong quadrant, sign or
    /// coefficient is off by far more.
    #[test]
    fn sin_cos_turns_is_sin_and_cos() {
        let n = 1u32 << 20;
        let mut worst = 0.0f64;
        let mut check = |u: f32| {
            let (s, c) = sin_cos_turns(u);
            let x = std::f64::consts::TAU * f64::from(u);
            worst = worst.max((f64::from(s) - x.sin()).abs()).max((f64::from(c) - x.cos()).abs());
        };
        for k in 0..=n {
            check(k as f32 / n as f32);
        }
        for b in [0.125f32, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0] {
            check(b.next_down());
            check(b);
        }
        assert!(worst < 2e-7, "worst error {worst:e}");
    }
}
