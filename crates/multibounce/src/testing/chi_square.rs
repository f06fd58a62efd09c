//! Chi-square tests of sampling: `sample()` against `pdf()`, and the weighted histogram of
//! `sample()` against the integrated `eval()`, on a grid of the hemisphere.

use crate::bsdf::Bsdf;
use crate::sampling::{Stream, uniform};
use crate::spectrum::mean;
use glam::Vec3;
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// A grid over the upper hemisphere (or, `below`, the lower one: transmission) in
/// `(|cos theta|, phi)`: cells of equal solid angle.
#[derive(Clone, Copy, Debug)]
pub struct HemisphereGrid {
    pub n_cos: usize,
    pub n_phi: usize,
    pub below: bool,
}

impl HemisphereGrid {
    /// Number of cells.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n_cos * self.n_phi
    }

    /// Whether the grid has no cells.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Solid angle of one cell.
    #[must_use]
    pub fn cell_solid_angle(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.len() as f64
    }

    /// The cell of a direction in the grid's hemisphere.
    #[must_use]
    pub fn cell(&self, w: Vec3) -> Option<usize> {
        let z = if self.below { -w.z } else { w.z };
        if !(z > 0.0) {
            return None;
        }
        let c = ((z.min(1.0) * self.n_cos as f32) as usize).min(self.n_cos - 1);
        let phi = w.y.atan2(w.x).rem_euclid(std::f32::consts::TAU);
        let p = ((phi / std::f32::consts::TAU * self.n_phi as f32) as usize).min(self.n_phi - 1);
        Some(c * self.n_phi + p)
    }

    /// The direction at fractional position `(a, b)` in `[0,1)^2` inside cell `cell`.
    #[must_use]
    pub fn point(&self, cell: usize, a: f32, b: f32) -> Vec3 {
        let (c, p) = (cell / self.n_phi, cell % self.n_phi);
        let z = ((c as f32 + a) / self.n_cos as f32).clamp(1e-6, 1.0);
        let phi = (p as f32 + b) / self.n_phi as f32 * std::f32::consts::TAU;
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), if self.below { -z } else { z })
    }
}

/// `int_cell g(w) dw` for every cell, by a `k x k` midpoint rule per cell.
#[must_use]
pub fn integrate_cells(grid: HemisphereGrid, k: usize, mut g: impl FnMut(Vec3) -> f64) -> Vec<f64> {
    let dw = grid.cell_solid_angle() / (k * k) as f64;
    (0..grid.len())
        .map(|cell| {
            let mut s = 0.0;
            for i in 0..k {
                for j in 0..k {
                    s += g(grid.point(cell, (i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32));
                }
            }
            s * dw
        })
        .collect()
}

/// Outcome of a chi-square test.
#[derive(Clone, Debug, PartialEq)]
pub struct Chi2 {
    pub statistic: f64,
    pub dof: usize,
    /// Probability of a statistic at least this large if the two sides agree.
    pub p_value: f64,
}

fn chi2_result(statistic: f64, dof: usize) -> Chi2 {
    let p_value = ChiSquared::new(dof.max(1) as f64).map(|c| c.sf(statistic)).unwrap_or(0.0);
    Chi2 { statistic, dof, p_value }
}

/// Pearson chi-square of `sample()` directions against `pdf()` integrated over a grid
/// (for models that sample their own pdf exactly). Cells with expected count below 5 are
/// pooled into one.
#[must_use]
pub fn chi2_sample_vs_pdf(brdf: &dyn Bsdf, wi: Vec3, grid: HemisphereGrid, samples: u64, rng: &mut Stream) -> Chi2 {
    let mut observed = vec![0.0f64; grid.len()];
    for _ in 0..samples {
        if let Some(cell) = brdf.sample_stream(wi, rng).and_then(|s| grid.cell(s.wo)) {
            observed[cell] += 1.0;
        }
    }
    let expected: Vec<f64> =
        integrate_cells(grid, 12, |w| brdf.pdf(wi, w) as f64).into_iter().map(|p| p * samples as f64).collect();
    let (mut stat, mut dof) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (o, e) in observed.iter().zip(&expected) {
        if *e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            stat += (o - e).powi(2) / e;
            dof += 1;
        }
    }
    if pool_e >= 5.0 {
        stat += (pool_o - pool_e).powi(2) / pool_e;
        dof += 1;
    } else if pool_o > 10.0 + 5.0 * pool_e {
        stat += pool_o; // samples where the pdf says almost none
    }
    chi2_result(stat, dof.saturating_sub(1))
}

/// Smallest expected sample count of a cell that the weighted test compares.
const MIN_EXPECTED: f64 = 20.0;

/// Chi-square of the *weighted* histogram of `sample()` (mean weight per cell, an estimate
/// of `int_cell f cos`) against `int_cell f cos` from `eval()` (stratified Monte Carlo with
/// `evals_per_cell` jittered points). Each cell's difference is divided by its combined
/// standard error, so this works for stochastic eval and sample alike. Cells where both
/// sides have (numerically) no variance, or where eval predicts fewer than 20 samples, are
/// skipped.
#[must_use]
pub fn chi2_weighted_sample_vs_eval(
    brdf: &dyn Bsdf,
    wi: Vec3,
    grid: HemisphereGrid,
    samples: u64,
    evals_per_cell: usize,
    rng: &mut Stream,
) -> Chi2 {
    let cells = grid.len();
    let (mut h, mut h2) = (vec![0.0f64; cells], vec![0.0f64; cells]);
    let (mut weight_sum, mut hits) = (0.0f64, 0u64);
    for _ in 0..samples {
        if let Some(s) = brdf.sample_stream(wi, rng)
            && let Some(cell) = grid.cell(s.wo)
        {
            let w = mean(s.weight) as f64;
            h[cell] += w;
            h2[cell] += w * w;
            weight_sum += w;
            hits += 1;
        }
    }
    let n = samples as f64;
    // A cell expected to hold few samples has no usable sample variance (often none landed
    // there at all): such cells are left out, by the count eval predicts with the grid's
    // mean weight per sample.
    let mean_weight = if hits > 0 { weight_sum / hits as f64 } else { 1.0 };
    let dw = grid.cell_solid_angle();
    let side = (evals_per_cell as f64).sqrt().ceil() as usize;
    let m = (side * side) as f64;
    let (mut stat, mut dof) = (0.0, 0usize);
    for cell in 0..cells {
        let (mut e, mut e2) = (0.0f64, 0.0f64);
        for i in 0..side {
            for j in 0..side {
                let a = (i as f32 + uniform(rng)) / side as f32;
                let b = (j as f32 + uniform(rng)) / side as f32;
                let w = grid.point(cell, a, b);
                let v = mean(brdf.eval(wi, w, rng)) as f64 * w.z.abs() as f64 * dw;
                e += v;
                e2 += v * v;
            }
        }
        let (e_mean, e_var) = (e / m, (e2 / m - (e / m).powi(2)).max(0.0) / (m - 1.0));
        let (h_mean, h_var) = (h[cell] / n, (h2[cell] / n - (h[cell] / n).powi(2)).max(0.0) / (n - 1.0));
        let var = e_var + h_var;
        let expected_count = e_mean * n / mean_weight.max(1e-12);
        if var > 1e-18 && expected_count >= MIN_EXPECTED {
            stat += (h_mean - e_mean).powi(2) / var;
            dof += 1;
        }
    }
    chi2_result(stat, dof)
}
