//! Deterministic and independent references: the depth Monte Carlo of the segment term
//! and the albedo by quadrature over the sampling square.

use super::HemisphereGrid;
use crate::bsdf::Bsdf;
use crate::sampling::Stream;
use crate::spectrum::Rgb;
use glam::{DVec3, Vec3};
use rand_core::Rng;

/// The independent ground truth of the segment term (MODEL.md section 5): directions held
/// fixed (signed Lambdas `lambdas`, exit `lambda_o`), depths sampled segment by segment, in
/// f64. A downward segment's length is drawn from `Exp(|Lambda|)` (weight `1/|Lambda|`); an
/// upward one from depth `tau` is drawn from `Exp(Lambda)` *truncated* to `[0, tau]` (weight
/// `(1 - exp(-Lambda tau)) / Lambda`), which is the rejection of segments crossing `tau = 0`
/// done analytically, so that nearly vertical upward directions (tiny rates) do not starve
/// the estimate. Each path scores `exp(-lambda_o tau_k)`. Returns `(mean, stderr)`.
#[must_use]
pub fn segment_term_monte_carlo(lambdas: &[f64], lambda_o: f64, samples: u64, rng: &mut Stream) -> (f64, f64) {
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..samples {
        let mut tau = 0.0f64;
        let mut w = 1.0f64;
        for &l in lambdas {
            // A 53-bit uniform in (0, 1).
            let u = ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0);
            if l < 0.0 {
                tau += -(u.ln()) / -l;
                w /= -l;
            } else {
                let mass = -(-l * tau).exp_m1(); // 1 - exp(-l tau)
                if mass <= 0.0 {
                    w = 0.0;
                    break;
                }
                let len = -(-u * mass).ln_1p() / l;
                tau = (tau - len).max(0.0);
                w *= mass / l;
            }
        }
        let v = w * (-lambda_o * tau).exp();
        s += v;
        s2 += v * v;
    }
    let n = samples as f64;
    let m = s / n;
    (m, ((s2 / n - m * m).max(0.0) / (n - 1.0)).sqrt())
}

/// Directional albedo of a deterministic model by a `(cos theta, phi)` midpoint quadrature
/// with `n x 2n` points (exact in the limit; accurate to ~1e-4 at n = 512 for alpha >= 0.1).
#[must_use]
pub fn albedo_quadrature(brdf: &dyn Bsdf, wi: Vec3, n: usize, rng: &mut Stream) -> Rgb {
    let grid = HemisphereGrid { n_cos: n, n_phi: 2 * n, below: false };
    let dw = grid.cell_solid_angle();
    let mut s = DVec3::ZERO;
    for cell in 0..grid.len() {
        let w = grid.point(cell, 0.5, 0.5);
        s += (brdf.eval(wi, w, rng) * w.z).as_dvec3() * dw;
    }
    Rgb::from_vec3(s.as_vec3())
}
