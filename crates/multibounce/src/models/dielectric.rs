//! Rough dielectrics: `single` (Walter et al. 2007, reflection and transmission through
//! the generalized half vector) and `heitz2016` (the random walk of Heitz et al. 2016 in
//! both media), built by [`crate::models::build`] when the Fresnel is
//! [`crate::Fresnel::Dielectric`] (docs/MODEL.md section 6b).
//!
//! Conventions. The local frame has `+z` outside; `eta` is the index inside relative to
//! outside. `wi` is the direction the path arrives from (the camera side in radiance
//! transport), `wo` the one it leaves by; either may be on either side. Everything is
//! computed in the frame of `wi`'s side (flipped, with `eta -> 1/eta`, when `wi` is
//! inside), where `e` is the index of the other side relative to `wi`'s.
//!
//! The value computed first is the importance (flux) BSDF, whose cosine-weighted integral
//! over `wo` is the albedo; radiance transport multiplies a transmission by
//! `(eta_wi / eta_wo)^2 = 1 / e^2` (pbrt-v4's `ft /= Sqr(etap)`), so that
//! `f(wi, wo) / eta_wi^2 = f(wo, wi) / eta_wo^2` (Veach's generalized reciprocity).
//!
//! Masking: the walk's first order is Walter's model with the masking of uncorrelated
//! heights: `1 / (1 + Lambda_i + Lambda_o)` for reflection and
//! `B(1 + Lambda_i, 1 + Lambda_o)` (a Beta function; `Lambda_o` of the transmitted
//! direction seen from its own side) for transmission, so `single` uses those and
//! `heitz2016`'s order 1 equals it. `--uncorrelated` gives `G1 G1` for both (Walter's and
//! Mitsuba 3's `roughdielectric`).

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order};
use crate::materials::dielectric_fresnel;
use crate::microfacet::Microfacet;
use crate::models::heitz2016::flight;
use crate::sampling::{Stream, exponential, uniform};
use crate::spectrum::Rgb;
use glam::Vec3;

/// `B(a, b) = Gamma(a) Gamma(b) / Gamma(a + b)` for `a, b >= 1`, in f64.
#[must_use]
pub fn beta(a: f64, b: f64) -> f64 {
    (libm::lgamma(a) + libm::lgamma(b) - libm::lgamma(a + b)).exp()
}

/// `wi`'s side: the sign that maps world to that side's frame, and the index of the other
/// side relative to it.
#[inline]
fn side_of(wi: Vec3, eta: f32) -> (f32, f32) {
    if wi.z > 0.0 { (1.0, eta) } else { (-1.0, 1.0 / eta) }
}

/// The generalized half vector of a refraction from `a` (above, index 1) to `b` (below,
/// index `e`), facing up: `-(a + e b)` normalized. `None` unless the microfacet faces both.
#[inline]
fn refraction_half(a: Vec3, b: Vec3, e: f32) -> Option<Vec3> {
    let h = -(a + e * b);
    let h = if h.z < 0.0 { -h } else { h };
    let h = h.normalize();
    (h.is_finite() && h.z > 0.0 && a.dot(h) > 0.0 && b.dot(h) < 0.0).then_some(h)
}

/// The direction refracted from `a` (above, pointing away) through the microfacet `m`
/// into the side of relative index `e`, given `cos_t` from [`dielectric_fresnel`].
#[inline]
fn refract(a: Vec3, m: Vec3, e: f32, cos_t: f32) -> Vec3 {
    let eta = 1.0 / e;
    (-eta * a + (eta * a.dot(m) - cos_t) * m).normalize()
}

/// Walter et al. 2007: single scattering from a rough dielectric interface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingleDielectric {
    pub microfacet: Microfacet,
    /// Index inside relative to outside.
    pub eta: f32,
    /// Height-correlated masking (default) or `G1 G1`.
    pub correlated: bool,
}

impl SingleDielectric {
    fn g_reflect(&self, a: Vec3, b: Vec3) -> f32 {
        let mf = &self.microfacet;
        if self.correlated { mf.g2(a, b) } else { mf.g1(a) * mf.g1(b) }
    }

    /// Transmission masking for `a` above and `b_up` (the transmitted direction seen from
    /// its own side, so upward).
    fn g_transmit(&self, a: Vec3, b_up: Vec3) -> f32 {
        let mf = &self.microfacet;
        if a.z <= 0.0 || b_up.z <= 0.0 {
            return 0.0;
        }
        if self.correlated {
            let (la, lb) = (f64::from(mf.lambda_unsigned(a)), f64::from(mf.lambda_unsigned(b_up)));
            beta(1.0 + la, 1.0 + lb) as f32
        } else {
            mf.g1(a) * mf.g1(b_up)
        }
    }

    /// The importance BSDF and the sampling density of `b` given `a`, in `a`'s frame
    /// (`a.z > 0`, the other side of index `e`).
    fn eval_pdf_frame(&self, a: Vec3, b: Vec3, e: f32) -> (f32, f32) {
        let mf = &self.microfacet;
        if b.z > 0.0 {
            let h = (a + b).normalize();
            if !(h.z > 0.0) {
                return (0.0, 0.0);
            }
            let (f_r, _) = dielectric_fresnel(a.dot(h).min(1.0), 1.0 / e);
            let f = f_r * mf.d(h) * self.g_reflect(a, b) / (4.0 * a.z * b.z);
            let pdf = f_r * mf.pdf_visible(a, h) / (4.0 * a.dot(h));
            (f, pdf)
        } else {
            let Some(h) = refraction_half(a, b, e) else { return (0.0, 0.0) };
            let (ah, bh) = (a.dot(h), b.dot(h));
            let (f_r, _) = dielectric_fresnel(ah.min(1.0), 1.0 / e);
            let t = 1.0 - f_r;
            let denom = (ah + e * bh) * (ah + e * bh);
            // dm / db: |b.h| e^2 / (a.h + e b.h)^2.
            let jacobian = e * e * bh.abs() / denom;
            let f = t * mf.d(h) * self.g_transmit(a, -b) * ah * jacobian / (a.z * b.z.abs());
            let pdf = t * mf.pdf_visible(a, h) * jacobian;
            (f, pdf)
        }
    }

    /// The fractions of the energy arriving along `wi` (either side) that single scattering
    /// reflects and transmits, by the `n x n` midpoint rule over the visible-normal square
    /// (both branches of every normal, each weighted by its Fresnel probability).
    #[must_use]
    pub fn lobe_energies(&self, wi: Vec3, n: usize) -> (f32, f32) {
        let (s, e) = side_of(wi, self.eta);
        let a = s * wi;
        let (mut r, mut t) = (0.0f64, 0.0f64);
        for i in 0..n {
            for j in 0..n {
                let m = self.microfacet.sample_visible(a, (i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                let am = a.dot(m);
                if !(am > 0.0) {
                    continue;
                }
                let (f_r, cos_t) = dielectric_fresnel(am.min(1.0), 1.0 / e);
                let branch = |b: Vec3, p: f32| {
                    let (f, pdf) = self.eval_pdf_frame(a, b, e);
                    if pdf > 0.0 { f64::from(f * b.z.abs() / pdf * p) } else { 0.0 }
                };
                let b_r = (2.0 * am * m - a).normalize();
                if f_r > 0.0 && b_r.z > 0.0 {
                    r += branch(b_r, f_r);
                }
                let b_t = refract(a, m, e, cos_t);
                if f_r < 1.0 && b_t.z < 0.0 {
                    t += branch(b_t, 1.0 - f_r);
                }
            }
        }
        let count = (n * n) as f64;
        ((r / count) as f32, (t / count) as f32)
    }

    /// `(f, pdf)` for world directions, in transport `mode`.
    fn eval_pdf_world(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> (f32, f32) {
        let (s, e) = side_of(wi, self.eta);
        let (a, b) = (s * wi, s * wo);
        let (f, pdf) = self.eval_pdf_frame(a, b, e);
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { 1.0 / (e * e) } else { 1.0 };
        (f * scale, pdf)
    }
}

const DIELECTRIC_FLAGS: BsdfFlags = BsdfFlags::REFLECTION.union(BsdfFlags::TRANSMISSION).union(BsdfFlags::GLOSSY);

impl LocalModel for SingleDielectric {
    fn name(&self) -> &'static str {
        "single"
    }

    fn flags(&self) -> BsdfFlags {
        DIELECTRIC_FLAGS
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, _: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let f = Rgb::splat(self.eval_pdf_world(wi, wo, mode).0);
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, _: &mut Stream) -> Option<BsdfSample> {
        let (s, e) = side_of(wi, self.eta);
        let a = s * wi;
        let m = self.microfacet.sample_visible(a, u.u[0], u.u[1]);
        let am = a.dot(m);
        if !(am > 0.0) {
            return None;
        }
        let (f_r, cos_t) = dielectric_fresnel(am.min(1.0), 1.0 / e);
        let (b, lobe) = if u.uc < f_r {
            ((2.0 * am * m - a).normalize(), BsdfFlags::REFLECTION)
        } else {
            (refract(a, m, e, cos_t), BsdfFlags::TRANSMISSION)
        };
        if (lobe == BsdfFlags::REFLECTION) != (b.z > 0.0) {
            return None; // reflected below the horizon or refracted back up: masked
        }
        let (f, pdf) = self.eval_pdf_frame(a, b, e);
        if !(pdf > 0.0) {
            return None;
        }
        let scale = if b.z < 0.0 && mode == TransportMode::Radiance { 1.0 / (e * e) } else { 1.0 };
        Some(BsdfSample {
            wo: s * b,
            weight: Rgb::splat(f * scale * b.z.abs() / pdf),
            pdf,
            pdf_is_density: true,
            lobe: lobe | BsdfFlags::GLOSSY,
            bounces: 1,
            eta: if b.z < 0.0 { e } else { 1.0 },
        })
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.eval_pdf_world(wi, wo, TransportMode::Radiance).1
    }
}

/// The Heitz et al. 2016 random walk through a rough dielectric interface: at each
/// collision a visible normal, reflection with the Fresnel reflectance, else refraction
/// into the other medium, where the walk goes on over the same microsurface seen from
/// below (the frame flipped, `eta -> 1/eta`, the depth mapped `t -> -ln(1 - e^-t)` between
/// the sides' optical depths `-ln C1(h)` and `-ln(1 - C1(h))`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heitz2016Dielectric {
    pub microfacet: Microfacet,
    pub eta: f32,
    pub max_bounces: u32,
}

/// The phase function of a collision towards `wo` and how the path leaves from there.
struct Exit {
    /// Phase function (reflection or refraction into `wo`, Fresnel included).
    phase: f32,
    /// Whether `wo` is on the collision's side (reflection) or the other (refraction).
    same_side: bool,
    /// Lambda of `wo` seen from its own side: the escape probability from depth `t` of
    /// that side is `exp(-lambda t)`.
    lambda: f32,
}

/// The phase function of a collision of the walk `w` (its direction and side; the depth
/// is not used) towards world direction `wo`. `None` where the microfacet cannot reach it.
fn phase_towards(mf: &Microfacet, w: &Walk, wo: Vec3) -> Option<Exit> {
    let i = -w.d;
    let sigma = mf.projected_area(i);
    if !(sigma > 0.0) {
        return None;
    }
    let b = w.flip * wo;
    if b.z > 0.0 {
        // Reflection on this side, then escape upwards.
        let h = (i + b).normalize();
        if !(h.z > 0.0) || i.dot(h) <= 0.0 {
            return None;
        }
        let (f_r, _) = dielectric_fresnel(i.dot(h).min(1.0), 1.0 / w.e);
        Some(Exit { phase: f_r * mf.d(h) / (4.0 * sigma), same_side: true, lambda: mf.lambda(b) })
    } else {
        // Refraction into the other side, then escape from its depth.
        let h = refraction_half(i, b, w.e)?;
        let (ih, bh) = (i.dot(h), b.dot(h));
        let (f_r, _) = dielectric_fresnel(ih.min(1.0), 1.0 / w.e);
        let jacobian = w.e * w.e * bh.abs() / ((ih + w.e * bh) * (ih + w.e * bh));
        let phase = (1.0 - f_r) * ih * mf.d(h) / sigma * jacobian;
        Some(Exit { phase, same_side: false, lambda: mf.lambda(-b) })
    }
}

/// The optical depth of the other side at the same height: `-ln(1 - e^-t)`.
#[inline]
fn other_depth(t: f32) -> f32 {
    let v = -(-(t as f64)).exp_m1(); // 1 - e^-t, accurate for small t
    (-v.ln()) as f32
}

/// The state of a walk in the frame of its current side.
struct Walk {
    /// World = `flip` x frame.
    flip: f32,
    /// Index of the other side relative to the current one.
    e: f32,
    /// Travel direction, in the frame.
    d: Vec3,
    /// Optical depth on the current side.
    t: f32,
}

impl Heitz2016Dielectric {
    /// The walk's first collision from `wi`.
    fn start(&self, wi: Vec3, rng: &mut Stream) -> Walk {
        let (flip, e) = side_of(wi, self.eta);
        let d = -(flip * wi);
        let t = exponential(rng, -self.microfacet.lambda(d));
        Walk { flip, e, d, t }
    }

    /// One collision at the walk's depth with the uniforms `(u1, u2, uc)`: reflect or
    /// refract. `false` where the sampled normal is unusable.
    fn scatter(&self, w: &mut Walk, u1: f32, u2: f32, uc: f32) -> bool {
        let i = -w.d;
        let m = self.microfacet.sample_visible(i, u1, u2);
        let c = i.dot(m);
        if !(c > 0.0) {
            return false;
        }
        let (f_r, cos_t) = dielectric_fresnel(c.min(1.0), 1.0 / w.e);
        if uc < f_r {
            w.d = (w.d + 2.0 * c * m).normalize();
        } else {
            // The refracted travel direction, then the other side's frame.
            let t_dir = refract(i, m, w.e, cos_t);
            w.d = -t_dir;
            w.flip = -w.flip;
            w.e = 1.0 / w.e;
            w.t = other_depth(w.t);
        }
        w.d.is_finite() && w.d.z.abs() > 1e-7
    }

    /// The phase function of a collision at the walk's state towards world direction
    /// `wo`, times the probability of escaping towards it from that depth: the
    /// contribution of this collision to `f(wi, wo) |wo.z|` (importance).
    fn towards(&self, w: &Walk, wo: Vec3) -> f32 {
        match phase_towards(&self.microfacet, w, wo) {
            Some(Exit { phase, same_side: true, lambda }) => phase * (-lambda * w.t).exp(),
            Some(Exit { phase, same_side: false, lambda }) => phase * (-lambda * other_depth(w.t)).exp(),
            None => 0.0,
        }
    }

    /// The radiance factor `(eta_wi / eta_wo)^2` for a path from `wi` leaving by `wo`.
    fn radiance_scale(&self, wi: Vec3, wo: Vec3, mode: TransportMode) -> f32 {
        if mode == TransportMode::Radiance && (wi.z > 0.0) != (wo.z > 0.0) {
            let (_, e) = side_of(wi, self.eta);
            1.0 / (e * e)
        } else {
            1.0
        }
    }

    /// The MIS pdf: single scattering's density (the walk's own has no closed form).
    fn mis_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        SingleDielectric { microfacet: self.microfacet, eta: self.eta, correlated: true }.pdf_local(
            wi,
            wo,
            TransportMode::Radiance,
        )
    }
}

impl LocalModel for Heitz2016Dielectric {
    fn name(&self) -> &'static str {
        "heitz2016"
    }

    fn flags(&self) -> BsdfFlags {
        DIELECTRIC_FLAGS | BsdfFlags::STOCHASTIC
    }

    fn max_bounces(&self) -> u32 {
        self.max_bounces
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let mut w = self.start(wi, rng);
        let inv_cos = 1.0 / wo.z.abs();
        let scale = self.radiance_scale(wi, wo, mode);
        let mut f = 0.0;
        for k in 1..=self.max_bounces {
            let c = self.towards(&w, wo) * inv_cos * scale;
            f += c;
            add_order(orders, k, Rgb::splat(c));
            if k == self.max_bounces || !self.scatter(&mut w, uniform(rng), uniform(rng), uniform(rng)) {
                break;
            }
            match flight(rng, w.t, w.d, self.microfacet.lambda(w.d)) {
                Some(t) => w.t = t,
                None => break,
            }
        }
        Rgb::splat(f)
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let mut w = self.start(wi, rng);
        for k in 1..=self.max_bounces {
            let (u1, u2, uc) = if k == 1 { (u.u[0], u.u[1], u.uc) } else { (uniform(rng), uniform(rng), uniform(rng)) };
            if !self.scatter(&mut w, u1, u2, uc) {
                return None;
            }
            match flight(rng, w.t, w.d, self.microfacet.lambda(w.d)) {
                Some(t) => w.t = t,
                None => {
                    let wo = w.flip * w.d;
                    let lobe =
                        if (wo.z > 0.0) == (wi.z > 0.0) { BsdfFlags::REFLECTION } else { BsdfFlags::TRANSMISSION };
                    let weight = Rgb::splat(self.radiance_scale(wi, wo, mode));
                    let mut s = BsdfSample::walk(wo, weight, self.mis_pdf(wi, wo), k);
                    s.lobe = lobe | BsdfFlags::GLOSSY;
                    if lobe == BsdfFlags::TRANSMISSION {
                        s.eta = side_of(wi, self.eta).1;
                    }
                    return Some(s);
                }
            }
        }
        None // more collisions than max_bounces: discarded, as the conductor walk does
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.mis_pdf(wi, wo)
    }
}

/// Cells of [`PositionFreeDielectric`]'s height grid.
pub const HEIGHT_CELLS: usize = 32;

/// A position-free estimator for rough dielectrics (docs/MODEL.md section 6b, "heights
/// integrated numerically"): the walk's directions (visible-normal reflection or
/// refraction, exactly as [`Heitz2016Dielectric`] samples them, independent of depth), and
/// instead of sampled depths the distribution of the current collision's height carried
/// on a grid and propagated deterministically.
///
/// Heights are read as `w = exp(-t)` in the current side's optical depth `t`, that is
/// `w = C1(h)` outside and `w = 1 - C1(h)` inside, so that a refraction, which keeps the
/// height, maps cell `i` of one side to cell `N - 1 - i` of the other when the grid is
/// symmetric (`g_j = (1 - cos(pi j / N)) / 2`, clustered at both ends). In `w` a flight of
/// rate `r` into the surface moves `w0` to `w1 < w0` with density `r w1^(r-1) / w0^r`; a
/// flight of rate `l` out of it escapes with probability `w0^l` and otherwise stops at
/// `w1 > w0` with density `l w0^l w1^(-l-1)`; the escape towards `wo` from `w` is `w^L`.
/// Within a cell the height is taken as uniform, so that every transition between cells
/// has a closed form and one step costs O(N) with prefix sums (a Volterra kernel that
/// separates). The result is unbiased up to that quadrature (measured against the walk
/// per order: `docs/RESULTS.md`); with `N = 32` cells the single-scattering part is within
/// 2.4e-4 of its closed form (the error falls as `1 / N^2`: 9.5e-4 at 16 cells, 6e-5 at
/// 64).
///
/// The walk's directions go on while the path's surviving probability (the grid's total
/// mass) is not negligible: a roulette continues with probability `max(mass, 0.05)` and
/// rescales the masses by it.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFreeDielectric {
    pub microfacet: Microfacet,
    pub eta: f32,
    pub max_bounces: u32,
    /// Cell boundaries `g_0 = 0 .. g_N = 1` and their logarithms.
    grid: Box<[f64; HEIGHT_CELLS + 1]>,
    ln_grid: Box<[f64; HEIGHT_CELLS + 1]>,
}

/// Masses of the current collision's height over the cells of its side's `w`.
type Masses = [f64; HEIGHT_CELLS];

impl PositionFreeDielectric {
    /// The estimator with the symmetric grid.
    #[must_use]
    pub fn new(microfacet: Microfacet, eta: f32, max_bounces: u32) -> Self {
        let n = HEIGHT_CELLS;
        let mut grid = Box::new([0.0; HEIGHT_CELLS + 1]);
        let mut ln_grid = Box::new([f64::NEG_INFINITY; HEIGHT_CELLS + 1]);
        for j in 1..=n {
            // (1 - cos x) / 2 = sin^2(x / 2): exact near 0, and symmetric.
            let s = (std::f64::consts::FRAC_PI_2 * j as f64 / n as f64).sin();
            grid[j] = if j == n { 1.0 } else { s * s };
            ln_grid[j] = grid[j].ln();
        }
        // Exact symmetry g_j = 1 - g_{N-j}: a refraction reverses the cells.
        for j in n / 2 + 1..n {
            grid[j] = 1.0 - grid[n - j];
            ln_grid[j] = grid[j].ln();
        }
        Self { microfacet, eta, max_bounces, grid, ln_grid }
    }

    /// The walk with the same microsurface (its direction sampling).
    fn walk(&self) -> Heitz2016Dielectric {
        Heitz2016Dielectric { microfacet: self.microfacet, eta: self.eta, max_bounces: self.max_bounces }
    }

    /// `(g_j / g_{j+1})^rate` for every cell (0 for the bottom one when `rate > 0`).
    #[inline]
    fn ratios(&self, rate: f64, out: &mut Masses) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = if j == 0 { 0.0 } else { (rate * (self.ln_grid[j] - self.ln_grid[j + 1])).exp() };
        }
    }

    /// `g_j^x` for every cell boundary (`0^0 = 1`, `g_N = 1`).
    #[inline]
    fn powers(&self, x: f64) -> [f64; HEIGHT_CELLS + 1] {
        std::array::from_fn(|j| match j {
            0 if x != 0.0 => 0.0,
            0 | HEIGHT_CELLS => 1.0,
            _ => (x * self.ln_grid[j]).exp(),
        })
    }

    /// The first collision's height from a flight of rate `r` starting at the top: cell
    /// `j` holds `g_{j+1}^r - g_j^r`.
    fn first(&self, r: f64) -> Masses {
        let p = self.powers(r);
        std::array::from_fn(|j| p[j + 1] - p[j])
    }

    /// A flight of rate `r >= 1` into the surface (`w` decreasing).
    fn down(&self, m: &mut Masses, r: f64) {
        let g = &self.grid;
        let mut rho = [0.0; HEIGHT_CELLS];
        self.ratios(r, &mut rho);
        // A_j = E[(g_j / w)^r] for w uniform in cell j = [a, b]:
        // (a - rho b) / ((r - 1)(b - a)) = a (1 - (a / b)^(r - 1)) / ((r - 1)(b - a)),
        // with expm1 where r is near 1 (the difference cancels there).
        let stay = |j: usize| -> f64 {
            if j == 0 {
                return 0.0;
            }
            let (a, b) = (g[j], g[j + 1]);
            let x = r - 1.0;
            let frac = if x > 1e-2 {
                (1.0 - rho[j] * b / a) / x
            } else if x > 1e-12 {
                -(x * (self.ln_grid[j] - self.ln_grid[j + 1])).exp_m1() / x
            } else {
                self.ln_grid[j + 1] - self.ln_grid[j]
            };
            a * frac / (b - a)
        };
        // S_j = sum over higher cells of what leaves them, scaled to cell j's top.
        let mut s = 0.0;
        for j in (0..HEIGHT_CELLS).rev() {
            let leaves = stay(j);
            let mj = m[j];
            m[j] = (1.0 - rho[j]) * s + mj * (1.0 - leaves);
            s = s * rho[j] + mj * leaves;
        }
    }

    /// A flight of rate `l >= 0` out of the surface (`w` increasing); what escapes is
    /// removed.
    fn up(&self, m: &mut Masses, l: f64) {
        if !(l > 0.0) {
            m.fill(0.0); // straight up: nothing to hit
            return;
        }
        let g = &self.grid;
        let mut sigma = [0.0; HEIGHT_CELLS];
        self.ratios(l, &mut sigma);
        // B_j = E[(w / g_{j+1})^l] for w uniform in cell j: (b - a sigma) / ((l + 1)(b - a)).
        let mut t = 0.0;
        for j in 0..HEIGHT_CELLS {
            let (a, b) = (g[j], g[j + 1]);
            let reach = (b - a * sigma[j]) / ((l + 1.0) * (b - a));
            let mj = m[j];
            m[j] = (1.0 - sigma[j]) * t + mj * (1.0 - reach);
            t = t * sigma[j] + mj * reach;
        }
    }

    /// `E_j[w^L]` for `w` uniform in each cell: the escape probability towards a direction
    /// of Lambda `L` from a collision in cell `j` of the exit side. The exit direction is
    /// `wo` seen from its own side whatever the collision, so one table serves a whole eval.
    fn escape_table(&self, lambda: f64) -> Masses {
        let (g, p) = (&self.grid, self.powers(lambda));
        std::array::from_fn(|j| (g[j + 1] * p[j + 1] - g[j] * p[j]) / ((lambda + 1.0) * (g[j + 1] - g[j])))
    }
}

impl LocalModel for PositionFreeDielectric {
    fn name(&self) -> &'static str {
        "cui2023"
    }

    fn flags(&self) -> BsdfFlags {
        DIELECTRIC_FLAGS | BsdfFlags::STOCHASTIC
    }

    fn max_bounces(&self) -> u32 {
        self.max_bounces
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let walk = self.walk();
        let mf = &self.microfacet;
        let (flip, e) = side_of(wi, self.eta);
        let mut w = Walk { flip, e, d: -(flip * wi), t: 0.0 };
        let mut m = self.first(f64::from(-mf.lambda(w.d)));
        let inv_cos = 1.0 / wo.z.abs();
        let scale = walk.radiance_scale(wi, wo, mode);
        let mut f = 0.0f64;
        // Lambda of wo seen from its own side, the exit of every connection.
        let escape = self.escape_table(f64::from(mf.lambda_unsigned(wo)));
        for k in 1..=self.max_bounces {
            if let Some(x) = phase_towards(mf, &w, wo) {
                let reach: f64 = if x.same_side {
                    m.iter().zip(&escape).map(|(a, b)| a * b).sum()
                } else {
                    m.iter().rev().zip(&escape).map(|(a, b)| a * b).sum()
                };
                let c = (f64::from(x.phase) * reach * f64::from(inv_cos * scale)) as f32;
                if c.is_finite() {
                    f += f64::from(c);
                    add_order(orders, k, Rgb::splat(c));
                }
            }
            if k == self.max_bounces {
                break;
            }
            let side = w.flip;
            if !walk.scatter(&mut w, uniform(rng), uniform(rng), uniform(rng)) {
                break;
            }
            if w.flip != side {
                m.reverse(); // refracted: the same heights, read from the other side
            }
            let lambda = f64::from(mf.lambda(w.d));
            if w.d.z < 0.0 {
                self.down(&mut m, -lambda)
            } else {
                self.up(&mut m, lambda)
            }
            // Roulette on the probability that the walk is still going.
            let mass: f64 = m.iter().sum();
            let q = mass.clamp(0.05, 1.0);
            if !(mass > 0.0) || f64::from(uniform(rng)) >= q {
                break;
            }
            m.iter_mut().for_each(|x| *x /= q);
        }
        Rgb::splat(f as f32)
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        self.walk().sample_local(wi, u, mode, rng)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        self.walk().mis_pdf(wi, wo)
    }
}
