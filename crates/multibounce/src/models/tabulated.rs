//! `tabulated`: a noise-free preview of the exact model from this crate's own tables
//! ([`crate::tables`], docs/MODEL.md section 6c).
//!
//! | parameter | default | meaning |
//! |-----------|---------|---------|
//! | `microfacet` | | GGX or Beckmann; anisotropic surfaces look up `r = (alpha_x alpha_y)^(1/4)` |
//! | `fresnel` | | Fresnel of the single-scattering lobe; the multiple-scattering colour uses its `F0 = F(1)` |
//!
//! `f(wi, wo) = f_single(wi, wo) + E_ms(r, mu_i, F0) * shape(r, mu_i, mu_o, |phi_o - phi_i|)`:
//! the exact single-scattering lobe, plus the energy single scattering misses,
//! `E_ms` from the walk with Schlick `F0` at every collision (per channel), spread with
//! the *shape* of the exact multiple-scattering lobe (the walk's exit directions, F = 1),
//! not the cosine lobe of Kulla and Conty. Deterministic. With `F = 1` it conserves energy
//! to the tables' error (their metadata; `tests/tables.rs` checks the furnace). Its error
//! against `cui2023` in energy and in shape is measured by `multibounce compare`.
//!
//! Approximations, each stated: the Fresnel of multiple scattering is Schlick's with the
//! surface's `F0` (for a conductor preset the exact-Fresnel table `ms_metals` shows the
//! difference); the lobe shape is that of `F = 1`; roughness beyond `alpha = 1` uses the
//! `alpha = 1` entries; the tables are interpolated linearly. Not reciprocal (`E_ms`
//! depends on `mu_i` only): importance transport evaluates the adjoint `f(wo, wi)`.
//!
//! The tables are compiled in (`crates/multibounce/data/tabulated/`, written by
//! `scripts/tables.sh`) and parsed once per distribution.

use crate::bsdf::LocalModel;
use crate::bsdf::{BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order};
use crate::fresnel::Fresnel;
use crate::microfacet::{Distribution, Microfacet};
use crate::models::compensation::{mixture_pdf, sample_mixture};
use crate::models::dielectric::SingleDielectric;
use crate::models::energy::{EnergyTable, table};
use crate::models::single::Single;
use crate::sampling::Stream;
use crate::spectrum::Rgb;
use crate::tables::{cell as locate, lobe_value, npy, trilinear};
use glam::Vec3;
use std::sync::OnceLock;

/// The compiled-in tables of one distribution.
#[derive(Debug, PartialEq)]
pub struct Data {
    /// `E_ms[r][mu][f0]`, uniform nodes over [0, 1] each.
    ms: Vec<f32>,
    ms_stderr: Vec<f32>,
    ms_dims: [usize; 3],
    /// `shape[r][mu_i][mu_o][phi]`: r and mu_i uniform nodes over [0, 1], mu_o and phi
    /// bin centres (see [`lobe_value`]).
    lobe: Vec<f32>,
    lobe_dims: [usize; 4],
}

fn parse(values: &[u8], stderr: &[u8], lobe: &[u8]) -> Result<Data, String> {
    let (ms, shape) = npy::decode(values)?;
    let (ms_stderr, shape_e) = npy::decode(stderr)?;
    let (lobe, lobe_shape) = npy::decode(lobe)?;
    let ms_dims: [usize; 3] = match shape[..] {
        [r, m, f, 1] if shape_e == shape && r >= 2 && m >= 2 && f >= 2 => [r, m, f],
        _ => return Err(format!("ms_schlick: shape {shape:?}, expected [r, mu, f0, 1]")),
    };
    let lobe_dims: [usize; 4] = match lobe_shape[..] {
        [r, mi, mo, p, 1] if r >= 2 && mi >= 2 && mo >= 2 && p >= 2 => [r, mi, mo, p],
        _ => return Err(format!("ms_lobe: shape {lobe_shape:?}, expected [r, mu_i, mu_o, phi, 1]")),
    };
    Ok(Data { ms, ms_stderr, ms_dims, lobe, lobe_dims })
}

/// The compiled-in tables of `distribution` (parsed on first use; read-only after).
#[must_use]
pub fn data(distribution: Distribution) -> &'static Data {
    static GGX: OnceLock<Data> = OnceLock::new();
    static BECKMANN: OnceLock<Data> = OnceLock::new();
    let (cell, bytes): (_, [&[u8]; 3]) = match distribution {
        Distribution::Ggx => (
            &GGX,
            [
                include_bytes!("../../data/tabulated/ms_schlick_ggx.npy"),
                include_bytes!("../../data/tabulated/ms_schlick_ggx.stderr.npy"),
                include_bytes!("../../data/tabulated/ms_lobe_ggx.npy"),
            ],
        ),
        Distribution::Beckmann => (
            &BECKMANN,
            [
                include_bytes!("../../data/tabulated/ms_schlick_beckmann.npy"),
                include_bytes!("../../data/tabulated/ms_schlick_beckmann.stderr.npy"),
                include_bytes!("../../data/tabulated/ms_lobe_beckmann.npy"),
            ],
        ),
    };
    // The files are generated and tested; a parse failure is a build defect.
    cell.get_or_init(|| parse(bytes[0], bytes[1], bytes[2]).unwrap_or_else(|e| panic!("compiled-in table: {e}")))
}

impl Data {
    /// `E_ms(r, mu, f0)`, trilinear; and its tabulated error at the nearest node.
    #[must_use]
    pub fn e_ms(&self, r: f32, mu: f32, f0: f32) -> f32 {
        let [nr, nm, nf] = self.ms_dims;
        let mut sum = 0.0;
        trilinear(locate(r, nr), locate(mu, nm), locate(f0, nf), |i, j, k, w| {
            sum += w * self.ms[(i * nm + j) * nf + k]
        });
        sum
    }

    /// The estimated error of the `E_ms` entry nearest to `(r, mu, f0)`.
    #[must_use]
    pub fn e_ms_stderr(&self, r: f32, mu: f32, f0: f32) -> f32 {
        let [nr, nm, nf] = self.ms_dims;
        let near = |x: f32, n: usize| ((x.clamp(0.0, 1.0) * (n - 1) as f32).round() as usize).min(n - 1);
        self.ms_stderr[(near(r, nr) * nm + near(mu, nm)) * nf + near(f0, nf)]
    }
}

/// Lobe slices of one roughness, `[mu_i][mu_o][phi]`, and their sizes.
type Slices = (Vec<f32>, [usize; 3]);

/// The tabulated preview model: the tables blended to its roughness and Fresnel once, at
/// construction, so that an evaluation interpolates only in the directions.
#[derive(Clone, Debug, PartialEq)]
pub struct Tabulated {
    single: Single,
    data: &'static Data,
    energy: EnergyTable,
    /// `r = sqrt(alpha)` of the tables, and `alpha` of the energy table.
    r: f32,
    alpha: f32,
    f0: Rgb,
    /// `E_ms(mu)` per channel on the table's `mu` nodes, for this `r` and `F0`.
    ms: Vec<Rgb>,
    /// The lobe at this `r`.
    lobe: Slices,
}

/// `acos` to 7e-5 rad (Abramowitz and Stegun 4.4.45), far below the lobe table's bins.
#[inline]
fn acos_fast(x: f32) -> f32 {
    let a = x.abs().min(1.0);
    let p = (1.0 - a).sqrt() * (1.570_728_8 + a * (-0.212_114_4 + a * (0.074_261_0 - 0.018_729_3 * a)));
    if x < 0.0 { std::f32::consts::PI - p } else { p }
}

impl Tabulated {
    /// The model for a microsurface and Fresnel term.
    #[must_use]
    pub fn new(microfacet: Microfacet, fresnel: Fresnel) -> Self {
        let (ax, ay) = microfacet.alpha();
        let alpha = (ax * ay).sqrt();
        let f0 = fresnel.f0();
        let f0 = Rgb::new(f0.x.clamp(0.0, 1.0), f0.y.clamp(0.0, 1.0), f0.z.clamp(0.0, 1.0));
        let data = data(microfacet.distribution());
        let r = alpha.sqrt();
        let n_mu = data.ms_dims[1];
        let ms = (0..n_mu)
            .map(|j| {
                let mu = j as f32 / (n_mu - 1) as f32;
                Rgb::new(data.e_ms(r, mu, f0.x), data.e_ms(r, mu, f0.y), data.e_ms(r, mu, f0.z))
            })
            .collect();
        let [nr, ni, no, np] = data.lobe_dims;
        let (i, a) = locate(r, nr);
        let len = ni * no * np;
        let lobe = data.lobe[i * len..(i + 1) * len]
            .iter()
            .zip(&data.lobe[(i + 1) * len..(i + 2) * len])
            .map(|(lo, hi)| lo * (1.0 - a) + hi * a)
            .collect();
        Self {
            single: Single::new(microfacet, fresnel),
            data,
            energy: table(microfacet.distribution()),
            r,
            alpha,
            f0,
            ms,
            lobe: (lobe, [ni, no, np]),
        }
    }

    /// `E_ms(mu)` per channel.
    fn e_ms(&self, mu: f32) -> Rgb {
        let (j, b) = locate(mu, self.ms.len());
        self.ms[j] * (1.0 - b) + self.ms[j + 1] * b
    }

    /// The tabulated error of `E_ms` at `wi` (largest channel): what a furnace may miss by.
    #[must_use]
    pub fn stated_error(&self, mu_i: f32) -> f32 {
        let d = self.data;
        [self.f0.x, self.f0.y, self.f0.z].iter().map(|f| d.e_ms_stderr(self.r, mu_i, *f)).fold(0.0, f32::max)
    }

    /// The multiple-scattering part from `a` (whose `E_ms` is used) towards `b`.
    fn multiple(&self, a: Vec3, b: Vec3) -> Rgb {
        if !(a.z > 0.0 && b.z > 0.0) {
            return Rgb::ZERO;
        }
        // |phi_b - phi_a| in [0, pi] from the horizontal components.
        let (ha, hb) = (a.x * a.x + a.y * a.y, b.x * b.x + b.y * b.y);
        let phi = if ha > 1e-12 && hb > 1e-12 { acos_fast((a.x * b.x + a.y * b.y) / (ha * hb).sqrt()) } else { 0.0 };
        let (values, [ni, no, np]) = (&self.lobe.0, self.lobe.1);
        let (j, t) = locate(a.z, ni);
        let slice = |j: usize| lobe_value(&values[j * no * np..(j + 1) * no * np], no, np, b.z, phi);
        self.e_ms(a.z) * (slice(j) * (1.0 - t) + slice(j + 1) * t)
    }

    fn single_probability(&self, wi: Vec3) -> f32 {
        let es = self.energy.e(self.alpha, wi.z);
        let em = self.e_ms(wi.z).max_element();
        (es / (es + em).max(1e-6)).clamp(0.05, 0.95)
    }
}

impl LocalModel for Tabulated {
    fn name(&self) -> &'static str {
        "tabulated"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::GLOSSY
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let single = self.single.eval_local(wi, wo, mode, rng, &mut []);
        let ms = if mode == TransportMode::Importance { self.multiple(wo, wi) } else { self.multiple(wi, wo) };
        add_order(orders, 1, single);
        add_order(orders, 2, ms); // every order >= 2 together
        single + ms
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        sample_mixture(self, &self.single, self.single_probability(wi), wi, u, mode, rng)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        mixture_pdf(&self.single, self.single_probability(wi), wi, wo)
    }
}

/// The dielectric tables of one distribution: `[eta][r][mu][channel]`, channels
/// `R_single, R_total, T_single, T_total`, light from outside (`enter`) and from inside
/// (`leave`); eta nodes over [1, 3], r and mu over [0, 1].
#[derive(Debug, PartialEq)]
pub struct DielectricData {
    enter: Vec<f32>,
    leave: Vec<f32>,
    dims: [usize; 3],
}

fn parse_dielectric(enter: &[u8], leave: &[u8]) -> Result<DielectricData, String> {
    let (enter, shape) = npy::decode(enter)?;
    let (leave, shape_l) = npy::decode(leave)?;
    match shape[..] {
        [ne, nr, nm, 4] if shape_l == shape && ne >= 2 && nr >= 2 && nm >= 2 => {
            Ok(DielectricData { enter, leave, dims: [ne, nr, nm] })
        }
        _ => Err(format!("dielectric tables: shape {shape:?}, expected [eta, r, mu, 4]")),
    }
}

/// The compiled-in dielectric tables of `distribution` (parsed on first use).
#[must_use]
pub fn dielectric_data(distribution: Distribution) -> &'static DielectricData {
    static GGX: OnceLock<DielectricData> = OnceLock::new();
    static BECKMANN: OnceLock<DielectricData> = OnceLock::new();
    let (cell, bytes): (_, [&[u8]; 2]) = match distribution {
        Distribution::Ggx => (
            &GGX,
            [
                include_bytes!("../../data/tabulated/dielectric_enter_ggx.npy"),
                include_bytes!("../../data/tabulated/dielectric_leave_ggx.npy"),
            ],
        ),
        Distribution::Beckmann => (
            &BECKMANN,
            [
                include_bytes!("../../data/tabulated/dielectric_enter_beckmann.npy"),
                include_bytes!("../../data/tabulated/dielectric_leave_beckmann.npy"),
            ],
        ),
    };
    cell.get_or_init(|| parse_dielectric(bytes[0], bytes[1]).unwrap_or_else(|e| panic!("compiled-in table: {e}")))
}

impl DielectricData {
    /// The four channels at relative index `e` (light's side over the other, any value:
    /// below 1 is the other table at `1 / e`), roughness `r`, cosine `mu`; trilinear.
    fn at(&self, e: f32, r: f32, mu: f32) -> [f32; 4] {
        let (table, eta) = if e >= 1.0 { (&self.enter, e) } else { (&self.leave, 1.0 / e) };
        let [ne, nr, nm] = self.dims;
        let mut out = [0.0f32; 4];
        trilinear(locate((eta - 1.0) / 2.0, ne), locate(r, nr), locate(mu, nm), |i, j, k, w| {
            let base = ((i * nr + j) * nm + k) * 4;
            out.iter_mut().zip(&table[base..base + 4]).for_each(|(o, v)| *o += w * v);
        });
        out
    }
}

/// Points in `mu` of a dielectric model's scale curves, and the quadrature per point.
const SCALE_POINTS: usize = 64;
const SCALE_QUADRATURE: usize = 48;

/// How one lobe (reflection or transmission) of [`TabulatedDielectric`] carries the
/// energy multiple scattering adds for light from one direction: `scale` times the
/// single-scattering lobe plus a cosine lobe of energy `diffuse` in the same hemisphere.
#[derive(Clone, Copy, Debug, PartialEq)]
struct LobeShare {
    scale: f32,
    diffuse: f32,
}

impl LobeShare {
    /// The split of the missing energy `m = total - single` of a lobe whose
    /// single-scattering energy is `e`: the fraction `m / (m + e)` of it (the share of the
    /// lobe's total that multiple scattering carries) goes to the cosine lobe, the rest
    /// scales single scattering. Where single scattering's lobe vanishes (`e -> 0`, a
    /// transmission past the critical angle) all of it goes to the cosine lobe, so the
    /// walk's energy is not lost; where `m` is small the lobe keeps single scattering's
    /// shape. The energy is `e (1 + m / (m + e)) + m^2 / (m + e) = e + m` for any `e`, and a
    /// relative error `eps` in the quadrature's `e` costs at most `eps min(e, m)`.
    fn split(e: f32, m: f32) -> Self {
        let m = m.max(0.0);
        if !(m + e > 0.0) {
            return Self { scale: 1.0, diffuse: 0.0 };
        }
        Self { scale: 1.0 + m / (m + e), diffuse: m * m / (m + e) }
    }

    fn lerp(a: Self, b: Self, t: f32) -> Self {
        Self { scale: a.scale * (1.0 - t) + b.scale * t, diffuse: a.diffuse * (1.0 - t) + b.diffuse * t }
    }
}

/// `tabulated` for a rough dielectric: [`SingleDielectric`]'s reflection and refraction
/// lobes plus, per lobe, the energy the walk adds (the tables' `total - single` for the
/// light's side, roughness, cosine and index), shared between a scaled single-scattering
/// lobe and a cosine lobe in the same hemisphere (docs/MODEL.md section 6c). Reflection plus
/// transmission is 1 (the walk's: nothing is absorbed) up to the quadrature of single
/// scattering's lobe energies (within 1 %, tested) for light arriving from any direction, each lobe carrying the walk's share: the split is that of the direction the
/// light comes from, `wo` in radiance transport (`wi` looks towards the viewer) and `wi`
/// in importance transport (the adjoint). Not reciprocal.
#[derive(Clone, Debug, PartialEq)]
pub struct TabulatedDielectric {
    single: SingleDielectric,
    /// Per side (0: light from outside, 1: from inside), per `mu` node, the shares of
    /// reflection and transmission.
    shares: [Vec<[LobeShare; 2]>; 2],
}

impl TabulatedDielectric {
    /// The model for a microsurface and the relative index `eta` (inside over outside).
    /// Builds the shares on 64 points uniform in `sqrt(mu)` per side, from the single-scattering
    /// energies of each lobe (a midpoint rule, about 300 000 normals: milliseconds) and the
    /// table's missing energy `total - single` (smooth in `mu`, where the ratio
    /// `total / single` is not).
    #[must_use]
    pub fn new(microfacet: Microfacet, eta: f32) -> Self {
        let data = dielectric_data(microfacet.distribution());
        let (ax, ay) = microfacet.alpha();
        let r = (ax * ay).sqrt().sqrt();
        let single = SingleDielectric { microfacet, eta, correlated: true, pbrt_masking: false };
        let side = |below: bool| -> Vec<[LobeShare; 2]> {
            let e = if below { 1.0 / eta } else { eta };
            (0..SCALE_POINTS)
                .map(|k| {
                    // Nodes uniform in sqrt(mu): dense at grazing, where the lobes'
                    // energies change fastest.
                    let x = k as f32 / (SCALE_POINTS - 1) as f32;
                    let mu = (x * x).max(1e-5);
                    let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, if below { -mu } else { mu });
                    let (rs, ts) = single.lobe_energies(wi, SCALE_QUADRATURE);
                    // Nothing is absorbed: the walk's total is 1, so multiple scattering
                    // adds `1 - rs - ts`; the table says how it splits between the lobes
                    // (at its nearest roughness past alpha 1, the table's end).
                    let [trs, trt, tts, ttt] = data.at(e, r, mu);
                    let (mr, mt) = ((trt - trs).max(0.0), (ttt - tts).max(0.0));
                    let missing = (1.0 - rs - ts).max(0.0);
                    let to_r = if mr + mt > 0.0 { mr / (mr + mt) } else { 0.5 };
                    [LobeShare::split(rs, missing * to_r), LobeShare::split(ts, missing * (1.0 - to_r))]
                })
                .collect()
        };
        Self { single, shares: [side(false), side(true)] }
    }

    /// The shares of both lobes for light arriving along `light`.
    fn shares(&self, light: Vec3) -> [LobeShare; 2] {
        let table = &self.shares[usize::from(light.z < 0.0)];
        let (k, t) = locate(light.z.abs().sqrt(), table.len());
        [0, 1].map(|lobe| LobeShare::lerp(table[k][lobe], table[k + 1][lobe], t))
    }

    /// The model's `f` from single scattering's `single` (in `mode`): the lobe's scale and
    /// its cosine lobe.
    fn with_shares(&self, wi: Vec3, wo: Vec3, mode: TransportMode, single: f32) -> f32 {
        let (light, other) = light_side(wi, wo, mode);
        let share = self.shares(light)[Self::lobe(light, other)];
        single * share.scale + share.diffuse * std::f32::consts::FRAC_1_PI
    }

    /// The lobe (0: reflection, 1: transmission) that takes light along `light` to `other`.
    fn lobe(light: Vec3, other: Vec3) -> usize {
        usize::from((light.z > 0.0) != (other.z > 0.0))
    }

    /// The probability of sampling the cosine lobes from `wi` (their energy with `wi`'s
    /// own shares: the total is about 1, nothing being absorbed), kept in [0.05, 0.9]
    /// where they carry anything, and the share of reflection among them.
    fn diffuse_probability(&self, wi: Vec3) -> (f32, f32) {
        let [r, t] = self.shares(wi);
        let d = r.diffuse + t.diffuse;
        if !(d > 1e-6) {
            return (0.0, 0.5);
        }
        (d.clamp(0.05, 0.9), r.diffuse / d)
    }

    /// The density of the mixture `sample` draws from, given `diffuse_probability(wi)` and
    /// single scattering's own density of `wo`.
    fn mixture_pdf(&self, (p, p_r): (f32, f32), single: f32, wi: Vec3, wo: Vec3) -> f32 {
        let hemisphere = if (wi.z > 0.0) == (wo.z > 0.0) { p_r } else { 1.0 - p_r };
        (1.0 - p) * single + p * hemisphere * wo.z.abs() * std::f32::consts::FRAC_1_PI
    }
}

/// `(direction the light arrives along, the other direction)` of an evaluation.
#[inline]
fn light_side(wi: Vec3, wo: Vec3, mode: TransportMode) -> (Vec3, Vec3) {
    if mode == TransportMode::Importance { (wi, wo) } else { (wo, wi) }
}

impl LocalModel for TabulatedDielectric {
    fn name(&self) -> &'static str {
        "tabulated"
    }

    fn flags(&self) -> BsdfFlags {
        LocalModel::flags(&self.single) | BsdfFlags::DIFFUSE // no RECIPROCAL: neither is single (refraction) nor the split
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        let f = Rgb::splat(self.with_shares(wi, wo, mode, self.single.eval_local(wi, wo, mode, rng, &mut []).x));
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        let (p, p_r) = self.diffuse_probability(wi);
        let (wo, mut s, single_f, single_pdf) = if u.uc < p {
            // A cosine lobe: reflection or transmission, then a cosine-weighted direction.
            let v = u.uc / p;
            let reflect = v < p_r;
            let local = crate::sampling::cosine_hemisphere(u.u[0], u.u[1]);
            let side = if (wi.z > 0.0) == reflect { 1.0 } else { -1.0 };
            let wo = Vec3::new(local.x, local.y, side * local.z);
            let (lobe, eta) = if reflect {
                (BsdfFlags::REFLECTION, 1.0)
            } else {
                (BsdfFlags::TRANSMISSION, if wi.z > 0.0 { self.single.eta } else { 1.0 / self.single.eta })
            };
            let s = BsdfSample {
                wo,
                weight: Rgb::ZERO,
                pdf: 0.0,
                pdf_is_density: true,
                lobe: lobe | BsdfFlags::DIFFUSE,
                bounces: 1,
                eta,
            };
            let (f, pdf) = self.single.eval_pdf_world(wi, wo, mode);
            (wo, s, f, pdf)
        } else {
            let v = SampleValues { uc: (u.uc - p) / (1.0 - p), u: u.u };
            let s = self.single.sample_local(wi, v, mode, rng)?;
            // Single scattering's own f (in `mode`) and density, from its sample.
            let f = s.weight.x * s.pdf / s.wo.z.abs();
            (s.wo, s, f, s.pdf)
        };
        let pdf = self.mixture_pdf((p, p_r), single_pdf, wi, wo);
        if !(pdf > 0.0) || !(wo.z.abs() > 0.0) {
            return None;
        }
        s.weight = Rgb::splat(self.with_shares(wi, wo, mode, single_f) * (wo.z.abs() / pdf));
        s.pdf = pdf;
        Some(s)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        let single = self.single.pdf_local(wi, wo, TransportMode::Radiance);
        self.mixture_pdf(self.diffuse_probability(wi), single, wi, wo)
    }
}

/// The registry's constructor: the conductor, or with a dielectric Fresnel
/// [`TabulatedDielectric`].
pub(crate) fn build(params: crate::Params, _: crate::Options) -> crate::models::Model {
    use crate::models::Model;
    match params.fresnel {
        Fresnel::Dielectric { eta } => {
            Model::TabulatedDielectric(std::sync::Arc::new(TabulatedDielectric::new(params.microfacet, eta)))
        }
        fresnel => Model::Tabulated(std::sync::Arc::new(Tabulated::new(params.microfacet, fresnel))),
    }
}
