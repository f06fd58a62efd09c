//! Ground-truth tables for energy compensation, computed from the exact multiple-bounce
//! model (docs/MODEL.md section 6c), for engines that tabulate multiple scattering.
//!
//! | table | axes | channels | how |
//! |-------|------|----------|-----|
//! | `albedo_D` | roughness, mu | `single`, `total` (F = 1) | single: midpoint rule over the visible-normal square; total: the random walk |
//! | `albedo_avg_D` | roughness | `single`, `total` | `2 int E mu dmu` of the piecewise-linear `albedo_D` |
//! | `ms_schlick_D` | roughness, mu, f0 | `E_ms` | the walk, orders >= 2, Schlick Fresnel at every collision |
//! | `ms_metals_D` | roughness, mu | `Au.R`, `Au.G`, ... per preset | the walk, orders >= 2, exact conductor Fresnel |
//! | `dielectric_enter_D`, `dielectric_leave_D` | eta, roughness, mu | `R_single`, `R_total`, `T_single`, `T_total` | the dielectric walk, energy fractions |
//! | `ms_lobe_D` | roughness, mu_i, mu_o, phi | `shape` | histogram of the walk's exit directions, orders >= 2, F = 1, normalised |
//! | `ms_lobe_energy_D` | roughness, mu_i | `E_ms` | the fraction of walks leaving after two or more collisions |
//!
//! `D` is `ggx` or `beckmann`; `roughness` is `r = sqrt(alpha)`; `mu` the cosine of the
//! fixed direction. Every axis is a uniform grid ([`Axis`]); an entry is computed at its
//! node clamped to the axis's `floor` (`mu = 1e-4`, `alpha = 1e-4`). Every entry carries
//! its estimated error: the standard error of its Monte Carlo mean, or for the quadrature
//! the difference between `n x n` and `n/2 x n/2` points.
//!
//! The walk is the Heitz et al. 2016 random walk (the exact Smith model, MODEL.md section
//! 3) with up to [`MAX_BOUNCES`] collisions; the fraction of walks still inside after that
//! is in each table's metadata (`lost`). One walk serves every Fresnel: its collision
//! cosines are kept and the product of `F` over them is taken per `F0` and per metal.
//!
//! Pure math: [`jobs`] lists the independent pieces of work, [`run_job`] computes one from
//! its own stream (the same seed gives the same table on any thread count and with any
//! choice of families), [`assemble`]
//! builds the tables. The command line runs the jobs in parallel and writes the files.

use crate::bsdf::{LocalModel, SampleValues, TransportMode, reflect_random};
use crate::fresnel::{Fresnel, PRESETS};
use crate::microfacet::{Distribution, Microfacet};
use crate::models::dielectric::Heitz2016Dielectric;
use crate::models::energy::compute_albedo;
use crate::models::heitz2016::flight;
use crate::sampling::{Stream, exponential, stream, uniform};
use crate::segment::MAX_BOUNCES;
use crate::spectrum::Rgb;
use glam::Vec3;

/// A uniform grid: node `j` at `lo + j (hi - lo) / (n - 1)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The coordinate's name (`roughness`, `mu`, `f0`, `eta`, `mu_o`, `phi`).
    pub name: &'static str,
    pub lo: f32,
    pub hi: f32,
    pub n: usize,
    /// Entries at nodes below this are computed at it.
    pub floor: f32,
    /// What the coordinate is, for the files' metadata.
    pub meaning: &'static str,
}

impl Axis {
    const fn new(name: &'static str, lo: f32, hi: f32, n: usize, floor: f32, meaning: &'static str) -> Self {
        Self { name, lo, hi, n, floor, meaning }
    }

    /// The node `j`.
    #[must_use]
    pub fn node(&self, j: usize) -> f32 {
        if self.n < 2 { self.lo } else { self.lo + (self.hi - self.lo) * j as f32 / (self.n - 1) as f32 }
    }

    /// The coordinate entry `j` is computed at.
    #[must_use]
    pub fn at(&self, j: usize) -> f32 {
        self.node(j).max(self.floor)
    }

    /// The cell of `x` (clamped to the axis) and the weight of its upper node.
    #[must_use]
    pub fn locate(&self, x: f32) -> (usize, f32) {
        if self.n < 2 {
            return (0, 0.0);
        }
        cell((x - self.lo) / (self.hi - self.lo), self.n)
    }
}

/// The cell of `t` in [0, 1] (clamped; NaN at 0) on `n >= 2` uniform nodes and the weight
/// of its upper node.
#[inline]
pub(crate) fn cell(t: f32, n: usize) -> (usize, f32) {
    debug_assert!(n >= 2);
    let t = (t * (n - 1) as f32).clamp(0.0, (n - 1) as f32);
    let t = if t.is_nan() { 0.0 } else { t };
    let i = (t as usize).min(n - 2);
    (i, t - i as f32)
}

/// Calls `f(i, j, k, weight)` for the eight corners of a trilinear interpolation in the
/// cells `(i, a)`, `(j, b)`, `(k, c)` of [`cell`].
#[inline]
pub(crate) fn trilinear(
    (i, a): (usize, f32),
    (j, b): (usize, f32),
    (k, c): (usize, f32),
    mut f: impl FnMut(usize, usize, usize, f32),
) {
    for (di, wi) in [(0, 1.0 - a), (1, a)] {
        for (dj, wj) in [(0, 1.0 - b), (1, b)] {
            for (dk, wk) in [(0, 1.0 - c), (1, c)] {
                f(i + di, j + dj, k + dk, wi * wj * wk);
            }
        }
    }
}

/// Grid sizes and sample counts of a table set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Resolution {
    /// Nodes in roughness `r = sqrt(alpha)` over [0, 1], and in `mu` over [0, 1].
    pub roughness: usize,
    pub mu: usize,
    /// Nodes in Schlick `F0` over [0, 1].
    pub f0: usize,
    /// Walks per (roughness, mu) of the conductor tables.
    pub walks: u64,
    /// Points per side of the single-scattering quadrature.
    pub quadrature: usize,
    /// Dielectric tables: nodes in eta over [1, 3], roughness and mu; walks per entry.
    pub eta: usize,
    pub dielectric_roughness: usize,
    pub dielectric_mu: usize,
    pub dielectric_walks: u64,
    /// Lobe table: nodes in roughness, mu_i, mu_o over [0, 1] and phi over [0, pi]; walks
    /// per (roughness, mu_i).
    pub lobe_roughness: usize,
    pub lobe_mu_i: usize,
    pub lobe_mu_o: usize,
    pub lobe_phi: usize,
    pub lobe_walks: u64,
}

impl Default for Resolution {
    /// The resolution of the exported set and of the committed tables of `tabulated`.
    fn default() -> Self {
        Self {
            roughness: 32,
            mu: 32,
            f0: 17,
            walks: 1 << 16,
            quadrature: 256,
            eta: 17,
            dielectric_roughness: 16,
            dielectric_mu: 16,
            dielectric_walks: 1 << 14,
            lobe_roughness: 16,
            lobe_mu_i: 16,
            lobe_mu_o: 16,
            lobe_phi: 12,
            lobe_walks: 1 << 20,
        }
    }
}

impl Resolution {
    /// A small set for tests: a few nodes per axis, few walks.
    #[must_use]
    pub fn quick() -> Self {
        Self {
            roughness: 4,
            mu: 4,
            f0: 3,
            walks: 4096,
            quadrature: 64,
            eta: 3,
            dielectric_roughness: 3,
            dielectric_mu: 3,
            dielectric_walks: 2048,
            lobe_roughness: 3,
            lobe_mu_i: 3,
            lobe_mu_o: 5,
            lobe_phi: 4,
            lobe_walks: 1 << 14,
        }
    }

    /// Roughness `r = sqrt(alpha)` in [0, 1], computed at `alpha >= 1e-4`.
    #[must_use]
    pub fn roughness_axis(n: usize) -> Axis {
        Axis::new("roughness", 0.0, 1.0, n, 0.01, "r = sqrt(alpha) of GGX or Beckmann (alpha = r^2)")
    }

    /// Cosine of the fixed direction in [0, 1], computed at `mu >= 1e-4`.
    #[must_use]
    pub fn mu_axis(n: usize) -> Axis {
        Axis::new("mu", 0.0, 1.0, n, 1e-4, "cosine of the fixed direction wi to the normal")
    }

    fn f0_axis(&self) -> Axis {
        Axis::new("f0", 0.0, 1.0, self.f0, 0.0, "Schlick normal-incidence reflectance, at every collision")
    }

    fn eta_axis(&self) -> Axis {
        Axis::new("eta", 1.0, 3.0, self.eta, 1.0001, "relative index of the medium below over the one above")
    }

    /// Roughness of the lobe table, computed at `r >= 0.2` (`alpha >= 0.04`): below, the
    /// multiple-scattering lobe is a few near-mirror paths with almost no energy (under
    /// 1e-3 of the incident), which a grid cannot hold nor a next-event sum resolve.
    #[must_use]
    pub fn lobe_roughness_axis(n: usize) -> Axis {
        Axis::new("roughness", 0.0, 1.0, n, 0.2, "r = sqrt(alpha) of GGX or Beckmann (alpha = r^2)")
    }

    /// Cosine of `wi` of the lobe table, computed at `mu_i >= 0.05`.
    #[must_use]
    pub fn lobe_mu_i_axis(n: usize) -> Axis {
        Axis::new("mu_i", 0.0, 1.0, n, 0.05, "cosine of wi to the normal")
    }

    /// Cosine of `wo` of the lobe table: the centres of `n` equal bins over [0, 1].
    #[must_use]
    pub fn mu_o_axis(n: usize) -> Axis {
        let h = 0.5 / n as f32;
        Axis::new("mu_o", h, 1.0 - h, n, 0.0, "cosine of wo to the normal: centres of equal bins over [0, 1]")
    }

    /// Azimuth of `wo` from `wi`'s: the centres of `n` equal bins over [0, pi] (0: back
    /// towards `wi`'s side; the lobe is mirror-symmetric, so `phi` and `-phi` share a bin).
    #[must_use]
    pub fn phi_axis(n: usize) -> Axis {
        let h = 0.5 * std::f32::consts::PI / n as f32;
        Axis::new(
            "phi",
            h,
            std::f32::consts::PI - h,
            n,
            0.0,
            "azimuth of wo from wi's azimuth (0: wi's side): centres of equal bins over [0, pi]",
        )
    }

    /// Checks the sizes: at least two nodes per axis, at least 16 walks per entry.
    pub fn validate(&self) -> Result<(), String> {
        let nodes = [
            ("roughness", self.roughness),
            ("mu", self.mu),
            ("f0", self.f0),
            ("eta", self.eta),
            ("dielectric roughness", self.dielectric_roughness),
            ("dielectric mu", self.dielectric_mu),
            ("lobe roughness", self.lobe_roughness),
            ("lobe mu_i", self.lobe_mu_i),
            ("lobe mu_o", self.lobe_mu_o),
            ("lobe phi", self.lobe_phi),
        ];
        if let Some((name, n)) = nodes.iter().find(|(_, n)| !(2..=1024).contains(n)) {
            return Err(format!("{name}: {n} nodes; expected 2 to 1024"));
        }
        let walks = [self.walks, self.dielectric_walks, self.lobe_walks];
        if walks.iter().any(|w| !(16..=1 << 40).contains(w)) || !(8..=4096).contains(&self.quadrature) {
            return Err("walks must be 16 to 2^40 per entry and the quadrature 8 to 4096 points per side".into());
        }
        Ok(())
    }
}

/// A table: values and their estimated errors over a grid, channels last.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: String,
    pub description: String,
    pub axes: Vec<Axis>,
    pub channels: Vec<String>,
    /// Row-major over the axes, then the channels.
    pub values: Vec<f32>,
    /// The estimated error of each value (same layout).
    pub stderr: Vec<f32>,
    /// Further facts for the files' metadata (method, walks, lost fraction).
    pub metadata: Vec<(String, String)>,
}

impl Table {
    /// The shape: the axes' sizes, then the number of channels.
    #[must_use]
    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.n).chain(std::iter::once(self.channels.len())).collect()
    }

    /// The flat index of the entry at grid `index` and `channel`.
    #[must_use]
    pub fn flat(&self, index: &[usize], channel: usize) -> usize {
        debug_assert_eq!(index.len(), self.axes.len());
        index.iter().zip(&self.axes).fold(0, |acc, (i, a)| acc * a.n + i) * self.channels.len() + channel
    }

    /// Multilinear interpolation of `channel` at `coords` (one per axis, clamped).
    #[must_use]
    pub fn lookup(&self, coords: &[f32], channel: usize) -> f32 {
        debug_assert_eq!(coords.len(), self.axes.len());
        let cells: Vec<(usize, f32)> = self.axes.iter().zip(coords).map(|(a, x)| a.locate(*x)).collect();
        let mut sum = 0.0f32;
        let mut index = vec![0usize; cells.len()];
        for corner in 0..1usize << cells.len() {
            let mut w = 1.0f32;
            for (d, (i, t)) in cells.iter().enumerate() {
                let up = (corner >> d) & 1 == 1;
                index[d] = (i + usize::from(up)).min(self.axes[d].n - 1);
                w *= if up { *t } else { 1.0 - t };
            }
            if w != 0.0 {
                sum += w * self.values[self.flat(&index, channel)];
            }
        }
        sum
    }

    /// The largest estimated error.
    #[must_use]
    pub fn max_stderr(&self) -> f32 {
        self.stderr.iter().copied().fold(0.0, f32::max)
    }
}

/// Mean and standard error accumulated in f64.
#[derive(Clone, Copy, Debug, Default)]
struct Moments {
    sum: f64,
    sum2: f64,
}

impl Moments {
    #[inline]
    fn add(&mut self, x: f64) {
        self.sum += x;
        self.sum2 += x * x;
    }

    fn mean_err(&self, n: u64) -> (f32, f32) {
        let n = n as f64;
        let mean = self.sum / n;
        let var = (self.sum2 / n - mean * mean).max(0.0) * n / (n - 1.0).max(1.0);
        (mean as f32, (var / n).sqrt() as f32)
    }
}

/// The isotropic microsurface of roughness `r` (alpha = r^2, at least 1e-4).
fn surface(distribution: Distribution, r: f32) -> Microfacet {
    // The floor keeps alpha inside Microfacet's accepted range [1e-4, 4].
    Microfacet::isotropic(distribution, (r * r).clamp(1e-4, 4.0))
        .unwrap_or_else(|e| panic!("alpha is clamped into the accepted range: {e}"))
}

/// The incident direction of cosine `mu` (azimuth 0); below the surface if `below`.
fn incident(mu: f32, below: bool) -> Vec3 {
    let mu = mu.clamp(1e-4, 1.0);
    Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, if below { -mu } else { mu })
}

/// The conductor walk from `wi` with the cosines `|d.m|` of its collisions written to
/// `cosines`: the number of collisions when it escapes upwards, `None` when it is lost
/// (more than [`MAX_BOUNCES`] collisions, or a numerically horizontal direction).
fn conductor_walk(
    mf: &Microfacet,
    wi: Vec3,
    rng: &mut Stream,
    cosines: &mut [f32; MAX_BOUNCES],
) -> Option<(usize, Vec3)> {
    let mut d = -wi;
    let mut tau = exponential(rng, -mf.lambda(d));
    for (k, slot) in cosines.iter_mut().enumerate() {
        let r = reflect_random(mf, d, rng)?;
        let (next, c) = (r.next, r.cos);
        *slot = c.min(1.0);
        d = next;
        match flight(rng, tau, d, mf.lambda(d)) {
            Some(t) => tau = t,
            None => return Some((k + 1, d)),
        }
    }
    None
}

/// One piece of work: a grid point of one table family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Job {
    /// `albedo`, `ms_schlick` and `ms_metals` at (roughness node, mu node).
    Conductor { distribution: Distribution, roughness: usize, mu: usize },
    /// `dielectric_{enter,leave}` at (eta node, roughness node, mu node).
    Dielectric { distribution: Distribution, leaving: bool, eta: usize, roughness: usize, mu: usize },
    /// `ms_lobe` at (roughness node, mu_i node).
    Lobe { distribution: Distribution, roughness: usize, mu_i: usize },
}

/// The values and errors a job computed, in its tables' channel order.
#[derive(Clone, Debug, PartialEq)]
pub struct JobResult {
    pub values: Vec<f32>,
    pub stderr: Vec<f32>,
    /// Walks lost (see the module documentation), and walks taken.
    pub lost: u64,
    pub walks: u64,
}

/// Which families a set holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Families {
    pub conductor: bool,
    pub dielectric: bool,
    pub lobe: bool,
}

impl Families {
    pub const ALL: Self = Self { conductor: true, dielectric: true, lobe: true };
}

/// Every job of a set, in a fixed order ([`Job::id`] seeds its stream).
#[must_use]
pub fn jobs(res: &Resolution, families: Families) -> Vec<Job> {
    let mut out = Vec::new();
    for distribution in [Distribution::Ggx, Distribution::Beckmann] {
        if families.conductor {
            for roughness in 0..res.roughness {
                out.extend((0..res.mu).map(|mu| Job::Conductor { distribution, roughness, mu }));
            }
        }
        if families.dielectric {
            for leaving in [false, true] {
                for eta in 0..res.eta {
                    for roughness in 0..res.dielectric_roughness {
                        out.extend((0..res.dielectric_mu).map(|mu| Job::Dielectric {
                            distribution,
                            leaving,
                            eta,
                            roughness,
                            mu,
                        }));
                    }
                }
            }
        }
        if families.lobe {
            for roughness in 0..res.lobe_roughness {
                out.extend((0..res.lobe_mu_i).map(|mu_i| Job::Lobe { distribution, roughness, mu_i }));
            }
        }
    }
    out
}

/// Channels of a conductor job: `single`, `total`, the `f0` nodes, then the metals' RGB.
fn conductor_job(distribution: Distribution, r: f32, mu: f32, res: &Resolution, rng: &mut Stream) -> JobResult {
    let mf = surface(distribution, r);
    let alpha = (r * r).clamp(1e-4, 4.0);
    let wi = incident(mu, false);
    let n = res.quadrature;
    let single = compute_albedo(distribution, alpha, wi.z, n);
    let single_coarse = compute_albedo(distribution, alpha, wi.z, n / 2);
    let f0s: Vec<f32> = (0..res.f0).map(|j| res.f0_axis().node(j)).collect();
    let metals: Vec<Fresnel> = PRESETS
        .iter()
        .map(|(_, e, k)| Fresnel::Conductor { eta: Rgb::from_array(*e), k: Rgb::from_array(*k) })
        .collect();
    let mut total = Moments::default();
    let mut schlick = vec![Moments::default(); f0s.len()];
    let mut metal = vec![[Moments::default(); 3]; metals.len()];
    let mut cosines = [0.0f32; MAX_BOUNCES];
    let mut prod_s = vec![1.0f32; f0s.len()];
    let mut lost = 0;
    for _ in 0..res.walks {
        let Some((k, _)) = conductor_walk(&mf, wi, rng, &mut cosines) else {
            lost += 1;
            continue;
        };
        total.add(1.0);
        if k < 2 {
            continue; // single scattering: zero in every E_ms sum
        }
        prod_s.iter_mut().for_each(|p| *p = 1.0);
        for c in &cosines[..k] {
            let w = (1.0 - c).powi(5);
            prod_s.iter_mut().zip(&f0s).for_each(|(p, f0)| *p *= f0 + (1.0 - f0) * w);
        }
        schlick.iter_mut().zip(&prod_s).for_each(|(m, p)| m.add(f64::from(*p)));
        for (m, fresnel) in metal.iter_mut().zip(&metals) {
            let p = cosines[..k].iter().fold(Rgb::ONE, |acc, c| acc * fresnel.eval(*c));
            m.iter_mut().zip(p.to_array()).for_each(|(mc, v)| mc.add(f64::from(v)));
        }
    }
    let w = res.walks;
    let (t, t_err) = total.mean_err(w);
    let mut values = vec![single as f32, t];
    let mut stderr = vec![(single - single_coarse).abs() as f32, t_err];
    for m in schlick.iter().chain(metal.iter().flatten()) {
        let (v, e) = m.mean_err(w);
        values.push(v);
        stderr.push(e);
    }
    JobResult { values, stderr, lost, walks: w }
}

/// Channels of a dielectric job: `R_single`, `R_total`, `T_single`, `T_total`, as
/// fractions of the incident energy (importance transport: every walk weighs 1).
fn dielectric_job(
    distribution: Distribution,
    r: f32,
    mu: f32,
    eta: f32,
    leaving: bool,
    walks: u64,
    rng: &mut Stream,
) -> JobResult {
    let model = Heitz2016Dielectric { microfacet: surface(distribution, r), eta, max_bounces: MAX_BOUNCES as u32 };
    let wi = incident(mu, leaving);
    let mut m = [Moments::default(); 4];
    let mut lost = 0;
    for _ in 0..walks {
        let u = SampleValues::draw(rng);
        let Some(s) = model.sample_local(wi, u, TransportMode::Importance, rng) else {
            lost += 1;
            continue;
        };
        let base = if (s.wo.z > 0.0) == (wi.z > 0.0) { 0 } else { 2 };
        if s.bounces == 1 {
            m[base].add(1.0);
        }
        m[base + 1].add(1.0);
    }
    let (values, stderr) = m.iter().map(|x| x.mean_err(walks)).unzip();
    JobResult { values, stderr, lost, walks }
}

/// The bin of `wo` in a lobe histogram of `n_mu x n_phi` bins, uniform in `mu_o` over
/// [0, 1] and in the folded azimuth `|phi|` over [0, pi] (from `wi`'s azimuth 0).
fn lobe_bin(wo: Vec3, n_mu: usize, n_phi: usize) -> usize {
    let j = ((wo.z * n_mu as f32) as usize).min(n_mu - 1);
    let phi = wo.y.atan2(wo.x).abs();
    let k = ((phi / std::f32::consts::PI * n_phi as f32) as usize).min(n_phi - 1);
    j * n_phi + k
}

/// `int f cos dw` over the hemisphere of the interpolant [`lobe_value`] of a lobe slice
/// (`n_mu x n_phi` bin values), by a 4x finer midpoint rule in `(mu_o, phi)`.
#[must_use]
pub fn lobe_integral(values: &[f32], n_mu: usize, n_phi: usize) -> f64 {
    let (m, p) = (4 * n_mu, 4 * n_phi);
    let mut sum = 0.0f64;
    for a in 0..m {
        let mu = (a as f32 + 0.5) / m as f32;
        for b in 0..p {
            let phi = (b as f32 + 0.5) / p as f32 * std::f32::consts::PI;
            sum += f64::from(lobe_value(values, n_mu, n_phi, mu, phi)) * f64::from(mu);
        }
    }
    // Both halves of the azimuth: 2 * pi / p per column, 1 / m per row.
    sum * 2.0 * std::f64::consts::PI / (m * p) as f64
}

/// The lobe slice's value at `(mu_o, |phi|)`: bilinear between bin centres, constant
/// beyond the outermost centres.
#[must_use]
pub fn lobe_value(values: &[f32], n_mu: usize, n_phi: usize, mu: f32, phi: f32) -> f32 {
    let locate = |x: f32, n: usize| {
        let t = (x * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let i = (t as usize).min(n.saturating_sub(2));
        (i, (t - i as f32).min(1.0))
    };
    let ((j, a), (k, b)) = (locate(mu, n_mu), locate(phi / std::f32::consts::PI, n_phi));
    let at = |j: usize, k: usize| values[j.min(n_mu - 1) * n_phi + k.min(n_phi - 1)];
    let row = |j: usize| at(j, k) * (1.0 - b) + at(j, k + 1) * b;
    row(j) * (1.0 - a) + row(j + 1) * a
}

/// Values of a lobe job: the shape `f_ms(wi, wo) / E_ms(wi)` per steradian, orders >= 2,
/// F = 1, at the centre of every (mu_o, phi) bin (the histogram of where the walks leave,
/// rescaled so that its interpolant [`lobe_value`] integrates to exactly 1), then, as the
/// last entry, `E_ms(wi)`: the fraction of walks that leave after two or more collisions.
fn lobe_job(distribution: Distribution, r: f32, mu_i: f32, res: &Resolution, rng: &mut Stream) -> JobResult {
    let mf = surface(distribution, r);
    let wi = incident(mu_i, false);
    let (n_mu, n_phi) = (res.lobe_mu_o, res.lobe_phi);
    let mut counts = vec![0u64; n_mu * n_phi];
    let mut cosines = [0.0f32; MAX_BOUNCES];
    let (mut lost, mut multiple) = (0u64, 0u64);
    for _ in 0..res.lobe_walks {
        match conductor_walk(&mf, wi, rng, &mut cosines) {
            None => lost += 1,
            Some((k, wo)) if k >= 2 => {
                multiple += 1;
                counts[lobe_bin(wo, n_mu, n_phi)] += 1;
            }
            Some(_) => {}
        }
    }
    let n = res.lobe_walks as f64;
    // Projected solid angle of a bin, both azimuth halves: (mu1^2 - mu0^2) / 2 * 2 dphi.
    let area = |j: usize| {
        let (m0, m1) = (j as f64 / n_mu as f64, (j + 1) as f64 / n_mu as f64);
        (m1 * m1 - m0 * m0) * std::f64::consts::PI / n_phi as f64
    };
    let e_ms = multiple as f64 / n;
    let (mut values, mut stderr): (Vec<f32>, Vec<f32>) = if multiple >= 16 {
        counts
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let p = *c as f64 / n;
                let a = area(i / n_phi) * e_ms;
                ((p / a) as f32, ((p * (1.0 - p) / n).sqrt() / a) as f32)
            })
            .unzip()
    } else {
        // Too few multiple-scattering walks to give a shape: a cosine lobe (integral 1).
        (vec![std::f32::consts::FRAC_1_PI; counts.len()], vec![std::f32::consts::FRAC_1_PI; counts.len()])
    };
    let scale = (1.0 / lobe_integral(&values, n_mu, n_phi)) as f32;
    values.iter_mut().chain(stderr.iter_mut()).for_each(|v| *v *= scale);
    values.push(e_ms as f32);
    stderr.push((e_ms * (1.0 - e_ms) / n).sqrt() as f32);
    JobResult { values, stderr, lost, walks: res.lobe_walks }
}

impl Job {
    /// A number that names the job by its coordinates alone (not by its place in a list),
    /// so that a table computes the same whichever families are chosen with it.
    #[must_use]
    pub fn id(&self) -> u64 {
        let d = |x: Distribution| u64::from(x == Distribution::Beckmann);
        let c = |x: usize| x as u64 & 0xfff;
        match *self {
            Self::Conductor { distribution, roughness, mu } => {
                (1 << 60) | d(distribution) << 56 | c(roughness) << 12 | c(mu)
            }
            Self::Dielectric { distribution, leaving, eta, roughness, mu } => {
                (2 << 60) | d(distribution) << 56 | u64::from(leaving) << 52 | c(eta) << 24 | c(roughness) << 12 | c(mu)
            }
            Self::Lobe { distribution, roughness, mu_i } => {
                (3 << 60) | d(distribution) << 56 | c(roughness) << 12 | c(mu_i)
            }
        }
    }
}

/// Computes `job` from the stream `(seed, job.id())`.
#[must_use]
pub fn run_job(job: Job, res: &Resolution, seed: u64) -> JobResult {
    let mut rng = stream(seed, job.id());
    let r_axis = |n| Resolution::roughness_axis(n);
    match job {
        Job::Conductor { distribution, roughness, mu } => conductor_job(
            distribution,
            r_axis(res.roughness).at(roughness),
            Resolution::mu_axis(res.mu).at(mu),
            res,
            &mut rng,
        ),
        Job::Dielectric { distribution, leaving, eta, roughness, mu } => dielectric_job(
            distribution,
            r_axis(res.dielectric_roughness).at(roughness),
            Resolution::mu_axis(res.dielectric_mu).at(mu),
            res.eta_axis().at(eta),
            leaving,
            res.dielectric_walks,
            &mut rng,
        ),
        Job::Lobe { distribution, roughness, mu_i } => lobe_job(
            distribution,
            Resolution::lobe_roughness_axis(res.lobe_roughness).at(roughness),
            Resolution::lobe_mu_i_axis(res.lobe_mu_i).at(mu_i),
            res,
            &mut rng,
        ),
    }
}

/// A table being filled: values and errors by flat index.
struct Builder {
    table: Table,
    lost: u64,
    walks: u64,
}

impl Builder {
    fn new(name: String, description: String, axes: Vec<Axis>, channels: Vec<String>, method: &str) -> Self {
        let len = axes.iter().map(|a| a.n).product::<usize>() * channels.len();
        let metadata = vec![("method".to_string(), method.to_string())];
        let table =
            Table { name, description, axes, channels, values: vec![0.0; len], stderr: vec![0.0; len], metadata };
        Self { table, lost: 0, walks: 0 }
    }

    /// Writes `values[range]` into the entries at grid `index` (all channels, or, with
    /// an inner axis, the whole last-axis run).
    fn put(&mut self, index: &[usize], values: &[f32], stderr: &[f32]) {
        let start = self.table.flat(index, 0);
        self.table.values[start..start + values.len()].copy_from_slice(values);
        self.table.stderr[start..start + stderr.len()].copy_from_slice(stderr);
    }

    fn finish(mut self, walks_per_entry: Option<u64>) -> Table {
        if let Some(w) = walks_per_entry {
            self.table.metadata.push(("walks_per_entry".into(), w.to_string()));
            let lost = if self.walks > 0 { self.lost as f64 / self.walks as f64 } else { 0.0 };
            self.table.metadata.push(("lost".into(), format!("{lost:.3e}")));
        }
        self.table.metadata.push(("max_stderr".into(), format!("{:.3e}", self.table.max_stderr())));
        self.table
    }
}

/// The piecewise-linear average `2 int E mu dmu` over the `mu` nodes of one row: weights
/// of each node, so that the error propagates too.
fn average_weights(n: usize) -> Vec<f64> {
    let h = 1.0 / (n - 1) as f64;
    // 2 int hat_j(mu) mu dmu: interior h x_j, ends h^2/6 and (1 - h) h / 2 + h^2 / 3.
    (0..n)
        .map(|j| {
            2.0 * if j == 0 {
                h * h / 6.0
            } else if j == n - 1 {
                (1.0 - h) * h / 2.0 + h * h / 3.0
            } else {
                h * j as f64 * h
            }
        })
        .collect()
}

/// Builds the tables from every job's result (`results[i]` of `jobs[i]`).
#[must_use]
pub fn assemble(res: &Resolution, jobs: &[Job], results: &[JobResult]) -> Vec<Table> {
    let mut out = Vec::new();
    for distribution in [Distribution::Ggx, Distribution::Beckmann] {
        let dn = distribution.name();
        let r_axis = Resolution::roughness_axis(res.roughness);
        let mu_axis = Resolution::mu_axis(res.mu);
        let mut albedo = Builder::new(
            format!("albedo_{dn}"),
            format!("directional albedo E(roughness, mu) of {dn} with F = 1: single scattering and every order"),
            vec![r_axis.clone(), mu_axis.clone()],
            vec!["single".into(), "total".into()],
            "single: midpoint rule over the visible-normal square (error: n against n/2 points); total: the random walk",
        );
        let mut schlick = Builder::new(
            format!("ms_schlick_{dn}"),
            format!("multiple-scattering albedo E_ms(roughness, mu, f0) of {dn}, orders >= 2, Schlick Fresnel"),
            vec![r_axis.clone(), mu_axis.clone(), res.f0_axis()],
            vec!["E_ms".into()],
            "the random walk, product of Schlick F over every collision",
        );
        let metal_channels: Vec<String> =
            PRESETS.iter().flat_map(|(n, ..)| ["R", "G", "B"].map(|c| format!("{n}.{c}"))).collect();
        let mut metals = Builder::new(
            format!("ms_metals_{dn}"),
            format!(
                "multiple-scattering albedo E_ms(roughness, mu) of {dn}, orders >= 2, per metal preset (650, 550, 450 nm)"
            ),
            vec![r_axis.clone(), mu_axis.clone()],
            metal_channels,
            "the random walk, product of the exact conductor Fresnel over every collision",
        );
        let d_axes = vec![
            res.eta_axis(),
            Resolution::roughness_axis(res.dielectric_roughness),
            Resolution::mu_axis(res.dielectric_mu),
        ];
        let d_channels: Vec<String> = ["R_single", "R_total", "T_single", "T_total"].map(String::from).to_vec();
        let mut dielectric = [false, true].map(|leaving| {
            let side = if leaving { "leave" } else { "enter" };
            let from = if leaving { "from inside (the medium of index eta)" } else { "from outside" };
            Builder::new(
                format!("dielectric_{side}_{dn}"),
                format!("rough dielectric {dn}, light arriving {from}: fractions of the energy reflected and transmitted, single scattering and every order"),
                d_axes.clone(),
                d_channels.clone(),
                "the dielectric random walk (Heitz et al. 2016), importance transport (each walk weighs 1)",
            )
        });
        let mut lobe = Builder::new(
            format!("ms_lobe_{dn}"),
            format!(
                "shape of the multiple-scattering lobe of {dn}, orders >= 2, F = 1: f_ms(wi, wo) / E_ms(wi), per steradian; int shape cos dwo = 1 for the bilinear interpolant between bin centres (constant beyond them)"
            ),
            vec![
                Resolution::lobe_roughness_axis(res.lobe_roughness),
                Resolution::lobe_mu_i_axis(res.lobe_mu_i),
                Resolution::mu_o_axis(res.lobe_mu_o),
                Resolution::phi_axis(res.lobe_phi),
            ],
            vec!["shape".into()],
            "histogram of the random walk's exit directions (orders >= 2) in equal (mu_o, |phi|) bins, values at the bin centres, rescaled per (roughness, mu_i) so the bilinear interpolant integrates to 1",
        );
        let mut lobe_energy = Builder::new(
            format!("ms_lobe_energy_{dn}"),
            format!(
                "E_ms(roughness, mu_i) of {dn}, F = 1: the fraction of walks leaving after two or more collisions (the lobe table's energy)"
            ),
            vec![Resolution::lobe_roughness_axis(res.lobe_roughness), Resolution::lobe_mu_i_axis(res.lobe_mu_i)],
            vec!["E_ms".into()],
            "the random walk, the lobe table's walks",
        );
        let mut have = Families { conductor: false, dielectric: false, lobe: false };
        for (job, r) in jobs.iter().zip(results) {
            match *job {
                Job::Conductor { distribution: d, roughness, mu } if d == distribution => {
                    have.conductor = true;
                    let idx = [roughness, mu];
                    albedo.put(&idx, &r.values[..2], &r.stderr[..2]);
                    let nf = res.f0;
                    schlick.put(&[roughness, mu, 0], &r.values[2..2 + nf], &r.stderr[2..2 + nf]);
                    metals.put(&idx, &r.values[2 + nf..], &r.stderr[2 + nf..]);
                    for b in [&mut albedo, &mut schlick, &mut metals] {
                        b.lost += r.lost;
                        b.walks += r.walks;
                    }
                }
                Job::Dielectric { distribution: d, leaving, eta, roughness, mu } if d == distribution => {
                    have.dielectric = true;
                    let b = &mut dielectric[usize::from(leaving)];
                    b.put(&[eta, roughness, mu], &r.values, &r.stderr);
                    b.lost += r.lost;
                    b.walks += r.walks;
                }
                Job::Lobe { distribution: d, roughness, mu_i } if d == distribution => {
                    have.lobe = true;
                    let n = r.values.len() - 1;
                    lobe.put(&[roughness, mu_i, 0, 0], &r.values[..n], &r.stderr[..n]);
                    lobe_energy.put(&[roughness, mu_i], &r.values[n..], &r.stderr[n..]);
                    for b in [&mut lobe, &mut lobe_energy] {
                        b.lost += r.lost;
                        b.walks += r.walks;
                    }
                }
                _ => {}
            }
        }
        if have.conductor {
            let albedo = albedo.finish(Some(res.walks));
            out.push(average_table(&albedo, res, dn));
            out.push(albedo);
            out.push(schlick.finish(Some(res.walks)));
            out.push(metals.finish(Some(res.walks)));
        }
        if have.dielectric {
            out.extend(dielectric.map(|b| b.finish(Some(res.dielectric_walks))));
        }
        if have.lobe {
            out.push(lobe.finish(Some(res.lobe_walks)));
            out.push(lobe_energy.finish(Some(res.lobe_walks)));
        }
    }
    out
}

/// `E_avg(roughness) = 2 int E mu dmu` of the piecewise-linear albedo table.
fn average_table(albedo: &Table, res: &Resolution, dn: &str) -> Table {
    let w = average_weights(res.mu);
    let mut b = Builder::new(
        format!("albedo_avg_{dn}"),
        format!("average albedo E_avg(roughness) = 2 int E(mu) mu dmu of {dn} with F = 1, single and total"),
        vec![Resolution::roughness_axis(res.roughness)],
        vec!["single".into(), "total".into()],
        "the exact integral of the piecewise-linear interpolant of albedo in mu",
    );
    for i in 0..res.roughness {
        let (mut v, mut e) = ([0.0f32; 2], [0.0f32; 2]);
        for c in 0..2 {
            let (s, s2) = (0..res.mu).fold((0.0f64, 0.0f64), |(s, s2), j| {
                let k = albedo.flat(&[i, j], c);
                (s + w[j] * f64::from(albedo.values[k]), s2 + (w[j] * f64::from(albedo.stderr[k])).powi(2))
            });
            v[c] = s as f32;
            e[c] = s2.sqrt() as f32;
        }
        b.put(&[i], &v, &e);
    }
    b.table.metadata.extend(albedo.metadata.iter().filter(|(k, _)| k != "method" && k != "max_stderr").cloned());
    b.finish(None)
}

/// A quantity an engine tabulates, computed afresh at any coordinate by
/// [`reference_value`] (what `multibounce check-compensation` compares a table with).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// `E_single(alpha, mu)`, F = 1.
    Single,
    /// `E_total(alpha, mu)`, F = 1 (1 up to the walks lost).
    Total,
    /// `E_ms(alpha, mu, f0)`: orders >= 2 with Schlick `f0` at every collision.
    Multiple,
    /// `E_avg(alpha) = 2 int E mu dmu` of single scattering.
    AverageSingle,
    /// `E_avg` of multiple scattering with Schlick `f0`.
    AverageMultiple,
}

impl Quantity {
    /// Whether the quantity depends on `mu`.
    #[must_use]
    pub const fn has_mu(self) -> bool {
        matches!(self, Self::Single | Self::Total | Self::Multiple)
    }
}

/// `quantity` at `(alpha, mu, f0)` with its estimated error: single scattering by the
/// midpoint rule (`quadrature` points per side; error `n` against `n/2`), the rest by
/// `walks` random walks (standard error). Averages draw `mu` with density `2 mu`.
#[must_use]
pub fn reference_value(
    quantity: Quantity,
    distribution: Distribution,
    alpha: f32,
    mu: f32,
    f0: f32,
    (walks, quadrature): (u64, usize),
    rng: &mut Stream,
) -> (f64, f64) {
    let alpha = alpha.clamp(1e-4, 4.0);
    let mu = mu.clamp(1e-4, 1.0);
    let n = quadrature.max(8);
    match quantity {
        Quantity::Single => {
            let (a, b) = (compute_albedo(distribution, alpha, mu, n), compute_albedo(distribution, alpha, mu, n / 2));
            (a, (a - b).abs())
        }
        Quantity::AverageSingle => {
            // 2 int E mu dmu by the midpoint rule in mu^2 (64 points), each E by quadrature.
            let m = 64;
            let avg = |q: usize| {
                (0..m)
                    .map(|i| compute_albedo(distribution, alpha, ((i as f32 + 0.5) / m as f32).sqrt(), q))
                    .sum::<f64>()
                    / m as f64
            };
            let (a, b) = (avg(n), avg(n / 2));
            (a, (a - b).abs())
        }
        Quantity::Total | Quantity::Multiple | Quantity::AverageMultiple => {
            let mf = surface(distribution, alpha.sqrt());
            let mut cosines = [0.0f32; MAX_BOUNCES];
            let mut m = Moments::default();
            for _ in 0..walks {
                let cos_i = if quantity == Quantity::AverageMultiple { uniform(rng).max(1e-8).sqrt() } else { mu };
                let x = match conductor_walk(&mf, incident(cos_i, false), rng, &mut cosines) {
                    None => 0.0,
                    Some(_) if quantity == Quantity::Total => 1.0,
                    Some((k, _)) if k < 2 => 0.0,
                    Some((k, _)) => {
                        cosines[..k].iter().fold(1.0f64, |p, c| p * f64::from(f0 + (1.0 - f0) * (1.0 - c).powi(5)))
                    }
                };
                m.add(x);
            }
            let (v, e) = m.mean_err(walks);
            (f64::from(v), f64::from(e))
        }
    }
}

/// NumPy `.npy` (format 1.0, little-endian f32, C order) as bytes.
pub mod npy {
    /// Encodes `values` of `shape`.
    #[must_use]
    pub fn encode(values: &[f32], shape: &[usize]) -> Vec<u8> {
        debug_assert_eq!(values.len(), shape.iter().product::<usize>());
        let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
        let tuple = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
        let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {tuple}, }}");
        // Magic (6) + version (2) + length (2) + header + '\n', padded to 64 bytes.
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        values.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
        out
    }

    /// Decodes what [`encode`] writes (little-endian f32, C order): values and shape.
    pub fn decode(bytes: &[u8]) -> Result<(Vec<f32>, Vec<usize>), String> {
        if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
            return Err("not a .npy file (no \\x93NUMPY magic)".into());
        }
        let (len, start) = match bytes[6] {
            1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
            2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
            v => return Err(format!(".npy version {v} is not supported")),
        };
        let header = bytes.get(start..start + len).ok_or("truncated .npy header")?;
        let header = std::str::from_utf8(header).map_err(|_| "the .npy header is not text")?;
        if !header.contains("'descr': '<f4'") || !header.contains("'fortran_order': False") {
            return Err(format!("expected little-endian float32 in C order, found {}", header.trim()));
        }
        let shape_text = header
            .split("'shape':")
            .nth(1)
            .and_then(|s| s.split(')').next())
            .ok_or("the .npy header has no shape")?
            .trim()
            .trim_start_matches('(');
        let shape: Vec<usize> = shape_text
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<usize>().map_err(|_| format!("bad .npy shape '{shape_text}'")))
            .collect::<Result<_, _>>()?;
        let data = &bytes[start + len..];
        let count: usize = shape.iter().product();
        if data.len() != 4 * count {
            return Err(format!("the .npy data holds {} bytes; shape {shape:?} needs {}", data.len(), 4 * count));
        }
        Ok((data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(), shape))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trip() {
        let v: Vec<f32> = (0..24).map(|i| i as f32 * 0.37 - 2.0).collect();
        for shape in [vec![24], vec![2, 3, 4]] {
            let bytes = npy::encode(&v, &shape);
            assert_eq!(usize::from(u16::from_le_bytes([bytes[8], bytes[9]])) + 10, bytes.len() - 4 * v.len());
            assert_eq!((bytes.len() - 4 * v.len()) % 64, 0);
            assert_eq!(npy::decode(&bytes).unwrap(), (v.clone(), shape));
        }
        assert!(npy::decode(b"not numpy").is_err());
    }

    #[test]
    fn a_cosine_lobe_integrates_to_one() {
        // f = 1/pi everywhere: int f cos dw = 1 (the midpoint rule is exact for mu).
        let (n_mu, n_phi) = (7, 5);
        let v = vec![std::f32::consts::FRAC_1_PI; n_mu * n_phi];
        assert!((lobe_integral(&v, n_mu, n_phi) - 1.0).abs() < 1e-6);
        // 2 int mu dmu = 1 from the average weights of E = 1.
        assert!((average_weights(9).iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lookup_is_exact_at_nodes_and_linear_between() {
        let axes = vec![Resolution::roughness_axis(3), Resolution::mu_axis(5)];
        let values: Vec<f32> = (0..15).map(|i| (i / 5) as f32 * 10.0 + (i % 5) as f32).collect();
        let t = Table {
            name: "t".into(),
            description: String::new(),
            axes,
            channels: vec!["v".into()],
            stderr: vec![0.0; 15],
            values,
            metadata: vec![],
        };
        assert_eq!(t.lookup(&[0.5, 0.25], 0), 11.0);
        assert!((t.lookup(&[0.75, 0.125], 0) - 15.5).abs() < 1e-5);
        assert_eq!(t.lookup(&[2.0, -1.0], 0), 20.0);
    }
}
