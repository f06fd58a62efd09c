//! Directional-albedo tables of single scattering, `E(alpha, mu)` and
//! `E_avg(alpha) = 2 int E(mu) mu dmu`, for the energy-compensation models.
//!
//! The tables are computed by this crate from its own `single` model ([`compute_albedo`]),
//! written by `scripts/tables.sh` (`multibounce tables --out crates/multibounce/data`) to
//! `crates/multibounce/data/energy_{ggx,beckmann}.csv` and compiled in. A test regenerates entries and compares.
//!
//! Grid: `alpha_i = 2^(-8 + 10 i / 63)` (1/256 to 4, log-spaced), `mu_j = j / 31` (the
//! `mu = 0` column is computed at `mu = 1e-4`). Lookups interpolate bilinearly in
//! `(log2 alpha, mu)`; `E_avg` is the exact `2 int E mu dmu` of the interpolant, so the
//! Kulla-Conty lobe integrates to exactly `1 - E_table(mu_i)`.

use crate::error::ParamError;
use crate::fresnel::Fresnel;
use crate::microfacet::{Distribution, Microfacet};
use crate::models::single::Single;
use glam::Vec3;

/// Number of roughness rows.
pub const N_ALPHA: usize = 64;
/// Number of cosine columns.
pub const N_MU: usize = 32;

/// Roughness of row `i`.
#[must_use]
pub fn alpha_at(i: usize) -> f32 {
    (2.0f32).powf(-8.0 + 10.0 * i as f32 / (N_ALPHA - 1) as f32)
}

/// Cosine of column `j` (the value the entry was computed at).
#[must_use]
pub fn mu_at(j: usize) -> f32 {
    (j as f32 / (N_MU - 1) as f32).max(1e-4)
}

/// Single-scattering albedo with `F = 1` by a deterministic `n x n` midpoint rule over the
/// visible-normal sampling square (the integrand `G2 / G1` is smooth there, so this
/// converges fast for every roughness, even near-specular ones where a direction-space
/// quadrature cannot resolve the lobe).
#[must_use]
pub fn compute_albedo(distribution: Distribution, alpha: f32, mu: f32, n: usize) -> f64 {
    let Ok(mf) = Microfacet::isotropic(distribution, alpha) else {
        return f64::NAN;
    };
    let single = Single::new(mf, Fresnel::One);
    let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let mut sum = 0.0f64;
    for a in 0..n {
        for b in 0..n {
            let (u1, u2) = ((a as f32 + 0.5) / n as f32, (b as f32 + 0.5) / n as f32);
            if let Some(s) = single.sample_from(wi, u1, u2) {
                sum += s.weight.x as f64;
            }
        }
    }
    sum / (n * n) as f64
}

/// A table `E(alpha, mu)` with its averages.
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyTable {
    e: [[f32; N_MU]; N_ALPHA],
    e_avg: [f32; N_ALPHA],
}

impl EnergyTable {
    /// Builds a table from its entries, computing the averages of the interpolant.
    #[must_use]
    pub fn from_entries(e: [[f32; N_MU]; N_ALPHA]) -> Self {
        let mut e_avg = [0.0; N_ALPHA];
        let h = 1.0 / (N_MU - 1) as f64;
        for (avg, row) in e_avg.iter_mut().zip(&e) {
            // 2 int_0^1 E(mu) mu dmu for piecewise-linear E, exactly.
            let mut s = 0.0f64;
            for j in 0..N_MU - 1 {
                let (m0, m1) = (j as f64 * h, (j + 1) as f64 * h);
                let (e0, e1) = (row[j] as f64, row[j + 1] as f64);
                // int over [m0, m1] of (e0 + (e1 - e0)(mu - m0)/h) mu dmu
                let slope = (e1 - e0) / h;
                let f = |mu: f64| (e0 - slope * m0) * mu * mu / 2.0 + slope * mu * mu * mu / 3.0;
                s += f(m1) - f(m0);
            }
            *avg = (2.0 * s) as f32;
        }
        Self { e, e_avg }
    }

    /// Parses the CSV written by [`EnergyTable::to_csv`]: a header line, then one row per
    /// alpha: `alpha, E(mu_0), ..., E(mu_31)`.
    pub fn parse(text: &str) -> Result<Self, ParamError> {
        let bad = |line: &str| ParamError::Malformed {
            what: "energy table row",
            value: line.chars().take(60).collect(),
            expected: "alpha followed by 32 albedos",
        };
        let mut e = [[0.0f32; N_MU]; N_ALPHA];
        let mut rows = 0;
        for line in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("alpha") && !l.trim().is_empty()) {
            if rows == N_ALPHA {
                return Err(bad(line));
            }
            let mut fields = line.split(',').map(|t| t.trim().parse::<f32>());
            let _alpha = fields.next().ok_or_else(|| bad(line))?.map_err(|_| bad(line))?;
            for slot in e[rows].iter_mut() {
                *slot = fields.next().ok_or_else(|| bad(line))?.map_err(|_| bad(line))?;
            }
            rows += 1;
        }
        if rows != N_ALPHA {
            return Err(bad("(too few rows)"));
        }
        Ok(Self::from_entries(e))
    }

    /// Computes one row (roughness `alpha_at(i)`) with `n x n` points per entry; the
    /// committed tables use 256. Rows are independent, so callers may compute them in
    /// parallel and assemble them with [`EnergyTable::from_entries`].
    #[must_use]
    pub fn compute_row(distribution: Distribution, i: usize, n: usize) -> [f32; N_MU] {
        std::array::from_fn(|j| compute_albedo(distribution, alpha_at(i), mu_at(j), n) as f32)
    }

    /// The CSV form.
    #[must_use]
    pub fn to_csv(&self, header: &str) -> String {
        let mut s = format!("# {header}\nalpha");
        for j in 0..N_MU {
            s += &format!(",mu={:.6}", j as f32 / (N_MU - 1) as f32);
        }
        s.push('\n');
        for (i, row) in self.e.iter().enumerate() {
            s += &format!("{:.8}", alpha_at(i));
            for v in row {
                s += &format!(",{v:.7}");
            }
            s.push('\n');
        }
        s
    }

    /// The raw entry of row `i`, column `j`.
    #[must_use]
    pub fn entry(&self, i: usize, j: usize) -> f32 {
        self.e[i][j]
    }

    fn alpha_coordinate(alpha: f32) -> (usize, f32) {
        let t = ((alpha.max(1e-9).log2() + 8.0) / 10.0 * (N_ALPHA - 1) as f32).clamp(0.0, (N_ALPHA - 1) as f32);
        let i = (t as usize).min(N_ALPHA - 2);
        (i, t - i as f32)
    }

    /// `E(alpha, mu)`, bilinear; alpha is clamped to the table's range.
    #[must_use]
    pub fn e(&self, alpha: f32, mu: f32) -> f32 {
        let (i, a) = Self::alpha_coordinate(alpha);
        let t = (mu.clamp(0.0, 1.0) * (N_MU - 1) as f32).min((N_MU - 1) as f32);
        let j = (t as usize).min(N_MU - 2);
        let b = t - j as f32;
        let row = |r: &[f32; N_MU]| r[j] * (1.0 - b) + r[j + 1] * b;
        row(&self.e[i]) * (1.0 - a) + row(&self.e[i + 1]) * a
    }

    /// `E_avg(alpha) = 2 int E(alpha, mu) mu dmu` of the interpolant.
    #[must_use]
    pub fn e_avg(&self, alpha: f32) -> f32 {
        let (i, a) = Self::alpha_coordinate(alpha);
        self.e_avg[i] * (1.0 - a) + self.e_avg[i + 1] * a
    }
}

/// The committed table of a distribution.
#[must_use]
pub fn table(distribution: Distribution) -> EnergyTable {
    let text = match distribution {
        Distribution::Ggx => include_str!("../../data/energy_ggx.csv"),
        Distribution::Beckmann => include_str!("../../data/energy_beckmann.csv"),
    };
    // The files are generated and tested; a parse failure is a build defect.
    EnergyTable::parse(text).unwrap_or_else(|e| panic!("committed energy table is corrupt: {e}"))
}

/// The `n x n` nodes of the midpoint rule over the visible-normal sampling square with
/// its second coordinate (the cap height: grazing normals near 1) substituted as
/// `u2 = 1 - (1 - s)^3`: `(u1, u2, weight)`, the weights summing to 1. The integrand falls
/// to 0 where a reflection crosses the horizon, which for a smooth surface seen from above
/// happens within the last 0.5 % of `u2` (GGX alpha 0.067 at normal incidence: a uniform
/// 64-point rule gave 0.9997 where the albedo is 0.99507).
pub fn visible_normal_nodes(n: usize) -> impl Iterator<Item = (f32, f32, f64)> {
    (0..n * n).map(move |k| {
        let (a, b) = (k / n, k % n);
        let s = (b as f64 + 0.5) / n as f64;
        let weight = 3.0 * (1.0 - s) * (1.0 - s) / (n * n) as f64;
        ((a as f32 + 0.5) / n as f32, (1.0 - (1.0 - s).powi(3)) as f32, weight)
    })
}

/// The split-sum integrals of single-scattering GGX with `F = 1` (height-correlated
/// Smith, the exact model's first order) for a view at cosine
/// `mu` (Karis 2013): `[int (1 - Fc) f cos dwo, int Fc f cos dwo]` with the Schlick weight
/// `Fc = (1 - v.h)^5`; their sum is the albedo `E(mu)`, and `F0 A + F90 B` the albedo
/// with Schlick's Fresnel. By [`visible_normal_nodes`].
#[must_use]
pub fn split_sum(alpha: f32, mu: f32, n: usize) -> [f64; 2] {
    let Ok(mf) = Microfacet::isotropic(Distribution::Ggx, alpha) else {
        return [f64::NAN; 2];
    };
    let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let lambda_i = f64::from(mf.lambda_unsigned(wi));
    let mut sums = [0.0f64; 2];
    for (u1, u2, weight) in visible_normal_nodes(n) {
        let m = mf.sample_visible(wi, u1, u2);
        let c = wi.dot(m);
        let wo = 2.0 * c * m - wi;
        if !(c > 0.0) || !(wo.z > 0.0) {
            continue;
        }
        let lambda_o = f64::from(mf.lambda_unsigned(wo));
        let w = weight * (1.0 + lambda_i) / (1.0 + lambda_i + lambda_o);
        let fc = (1.0 - f64::from(c)).powi(5);
        sums[0] += w * (1.0 - fc);
        sums[1] += w * fc;
    }
    sums
}

/// Filament's cloth term, `int D_Charlie(h) V_Ashikhmin(mu, mu_l) mu_l dwl` over the
/// upper hemisphere of `l = reflect(v, h)` for a view at cosine `mu`, with
/// `D_Charlie = (2 + 1 / alpha) sin(theta_h)^(1 / alpha) / (2 pi)` and
/// `V = 1 / (4 (mu_l + mu - mu_l mu))`; by the midpoint rule on `n x 2n` cells in
/// `(cos theta_h, phi_h)` (`dl = 4 (v.h) dh`). Not a microfacet multiple-scattering
/// quantity: it is computed so that a Filament table stays a drop-in.
#[must_use]
pub fn charlie_dfg(alpha: f32, mu: f32, n: usize) -> f64 {
    let (alpha, mu) = (f64::from(alpha).max(1e-4), f64::from(mu));
    let v = glam::DVec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let inv = 1.0 / alpha;
    let mut sum = 0.0;
    for i in 0..n {
        let ch = (i as f64 + 0.5) / n as f64;
        let sh = (1.0 - ch * ch).sqrt();
        let d = (2.0 + inv) * sh.powf(inv) / std::f64::consts::TAU;
        for j in 0..2 * n {
            let phi = std::f64::consts::TAU * (j as f64 + 0.5) / (2 * n) as f64;
            let h = glam::DVec3::new(sh * phi.cos(), sh * phi.sin(), ch);
            let vh = v.dot(h);
            let l = 2.0 * vh * h - v;
            if vh <= 0.0 || l.z <= 0.0 {
                continue;
            }
            let vis = 1.0 / (4.0 * (l.z + mu - l.z * mu));
            sum += d * vis * l.z * 4.0 * vh;
        }
    }
    // Cell area in (cos theta_h, phi): (1 / n) (2 pi / 2n).
    sum * std::f64::consts::TAU / (2 * n * n) as f64
}
