//! Estimators shared by the position-free models (`cui2023`, `wang2022`): the path
//! contribution is `prod v(d_i, d_{i+1}) * T(d0..dk)` with the vertex terms of
//! [`crate::bsdf::vertex`] and a model-specific *path term* `T` of the signed Lambdas
//! (Cui 2023: the exact segment term; Wang 2022: a product of local shadowing factors).
//!
//! - `eval_pt`: unidirectional walk from `wi` with a connection to `wo` at every vertex
//!   (supplementary Alg. 3) and Russian roulette;
//! - `eval_bdpt`: sub-paths from `wi` and from `wo`, every split joined by one vertex term,
//!   balance heuristic over the splits (Wang et al. 2022, Sec. 5);
//! - `sample_walk`: VNDF walk exiting upward directions with probability G1 (Alg. 2);
//! - `random_walk_sample`: the random walk in optical depth, the default sampler.

use crate::bsdf::{Params, Reflection, add_order, reflect, reflect_random, upward, vertex, vertex_with_d};
use crate::fresnel::Fresnel;
use crate::microfacet::Microfacet;
use crate::models::heitz2016::flight;
use crate::sampling::{Stream, exponential, uniform};
use crate::spectrum::Rgb;
use glam::Vec3;

/// A path term read incrementally: fixed exit direction, travel directions pushed in order.
pub(crate) trait PathTerm: Clone {
    /// A term for paths that end in a direction with Lambda `lambda_o >= 0`.
    fn start(lambda_o: f32) -> Self;
    /// Appends the next travel direction by its signed Lambda.
    fn push(&mut self, lambda: f32);
    /// The term for the directions pushed so far followed by the exit direction.
    fn value(&self) -> f32;
    /// The term `push(lambda)` followed by `value()` would read, leaving `self` as it is.
    fn peek(&self, lambda: f32) -> f32 {
        let mut t = self.clone();
        t.push(lambda);
        t.value()
    }
}

/// Which estimator `eval` uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Estimator {
    /// The default, the one that wins at equal time (`docs/RESULTS.md`): the
    /// unidirectional walk of [`Estimator::Pt`] plus a second strategy for the last
    /// direction of every path, one reverse sample from `wo`, combined by the balance
    /// heuristic (`eval_mis`).
    #[default]
    Mis,
    /// Unidirectional path tracing from `wi` (the paper's Algorithm 3).
    Pt,
    /// Bidirectional: sub-paths from `wi` and `wo`, balance heuristic over the splits.
    Bdpt,
}

impl Estimator {
    /// Every estimator, the default first.
    pub const ALL: [Self; 3] = [Self::Mis, Self::Pt, Self::Bdpt];
}

impl std::str::FromStr for Estimator {
    type Err = crate::ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "pt" => Ok(Self::Pt),
            "bdpt" => Ok(Self::Bdpt),
            "mis" => Ok(Self::Mis),
            _ => Err(crate::ParamError::Unknown {
                what: "estimator",
                value: crate::error::cut(s),
                accepted: "mis, pt, bdpt",
            }),
        }
    }
}

impl std::fmt::Display for Estimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Pt => "pt",
            Self::Bdpt => "bdpt",
            Self::Mis => "mis",
        })
    }
}

/// How `cui2023` and `bitterli2022` sample and roulette their walks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Sampler {
    /// The default, the one that wins at equal time (`docs/RESULTS.md`). `sample()` draws
    /// `wo` with the random walk in optical depth (an exact sampler of `f cos / prod F`, so
    /// the weight is exactly the Fresnel product) and reports the model's deterministic
    /// MIS pdf; the eval walk ends only by the exit roulette (no depth roulette).
    #[default]
    Walk,
    /// The paper's own: Algorithm 2's position-free sampler (weight
    /// `prod F |Lambda| S / p(exit decisions)`) and the released code's depth roulette,
    /// continue with `clamp(S, 0.3, 0.95)` from the roulette depth on, no exit roulette.
    /// Kept to reproduce the paper's numbers.
    Paper,
}

impl Sampler {
    /// The command-line spelling.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Walk => "walk",
            Self::Paper => "paper",
        }
    }
}

impl std::str::FromStr for Sampler {
    type Err = crate::ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "walk" => Ok(Self::Walk),
            "paper" => Ok(Self::Paper),
            _ => Err(crate::ParamError::Unknown {
                what: "sampler",
                value: crate::error::cut(s),
                accepted: "walk, paper",
            }),
        }
    }
}

impl std::fmt::Display for Sampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The released code's depth roulette: from the roulette depth on, continue with
/// probability `clamp(term, 0.3, 0.95)` (`term` is the path term read at this vertex).
/// Divides the throughput by the continue probability; returns whether to go on.
#[inline]
pub(crate) fn released_roulette(rng: &mut Stream, throughput: &mut Rgb, term: f32) -> bool {
    let q = if term.is_finite() { term.clamp(0.3, 0.95) } else { 0.95 };
    if uniform(rng) >= q {
        return false;
    }
    *throughput /= q;
    true
}

/// Exit roulette: going on from an upward direction multiplies the throughput by its
/// Lambda, small for steep directions, so continue with probability
/// `1 - G1(d) = Lambda / (1 + Lambda)`, the random walk's escape probability averaged over
/// depth; the throughput then gains `F (1 + Lambda)`, bounded. (A floor of 0.1 on the
/// probability, as before, made the walk reflect steep upward directions whose
/// contribution is nearly zero; for Beckmann those views from below are the slowest to
/// sample.) Downward directions (signed Lambda `<= -1`) always go on; an upward Lambda
/// that underflowed to 0 stops. Returns whether to go on.
#[inline]
pub(crate) fn exit_roulette(rng: &mut Stream, throughput: &mut Rgb, lambda: f32) -> bool {
    if lambda < 0.0 {
        return true;
    }
    let q = lambda / (1.0 + lambda);
    if uniform(rng) >= q {
        return false;
    }
    *throughput /= q;
    true
}

/// Unidirectional eval (`f`, no cosine) for `wi`, `wo` above the horizon. `sampler` picks
/// the roulette: [`Sampler::Walk`] the exit roulette alone, [`Sampler::Paper`] the
/// released depth roulette alone.
pub(crate) fn eval_pt<T: PathTerm>(
    params: &Params,
    sampler: Sampler,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Stream,
    orders: &mut [Rgb],
) -> Rgb {
    let Params { microfacet: mf, fresnel, .. } = params;
    let (k_max, rr_depth) = (params.max_bounces(), params.rr_depth());
    let mut term = T::start(mf.lambda(wo));
    let mut d = -wi;
    let mut throughput = Rgb::ONE;
    let mut f = Rgb::ZERO;
    let inv_cos_o = 1.0 / wo.z;
    let paper = sampler == Sampler::Paper;
    for k in 1..=k_max {
        let lambda = mf.lambda(d);
        term.push(lambda);
        let t = term.value();
        if paper && k >= rr_depth && !released_roulette(rng, &mut throughput, t) {
            break;
        }
        let c = throughput * vertex(mf, fresnel, d, wo) * (t * inv_cos_o);
        // Only a numerically vertical upward direction (a null set) can overflow here.
        if c.is_finite() {
            f += c;
            add_order(orders, k, c);
        }
        if k == k_max {
            break;
        }
        if !paper && !exit_roulette(rng, &mut throughput, lambda) {
            break;
        }
        let Some(Reflection { next, cos: c, .. }) = reflect_random(mf, d, rng) else {
            break;
        };
        // Reflection raises z: once d.z >= wo.z no later vertex can connect to wo (checked
        // before the Fresnel factor, which such a path never uses).
        if next.z >= wo.z {
            break;
        }
        // v / p = F |Lambda(d)| (MODEL.md section 4).
        throughput *= fresnel.eval(c) * lambda.abs();
        d = next;
    }
    f
}

/// Density of reflecting the travel direction `d` (signed Lambda `lambda_d`) by a
/// visible normal of `-d` into a direction whose half vector with `d` has
/// `D(m) = d_m`: `D(m) / (4 |d.z| |Lambda(d)|)` (MODEL.md section 2).
#[inline]
fn forward_density(d_m: f32, d: Vec3, lambda_d: f32) -> f32 {
    d_m / (4.0 * d.z.abs() * lambda_d.abs())
}

/// Unidirectional eval with two strategies for the last direction before `wo` (the
/// default estimator, [`Estimator::Mis`]; MODEL.md section 6), for `Lambda(wi) =
/// lambda_i`; `first`, where given, is the walk's first reflection (a VNDF reflection of
/// `-wi` drawn by the caller: the vertex's BSDF sample shares it). Returns `f` and `D(h)`
/// of the half vector `h = wi + wo` (the caller's MIS pdf needs it: the same float
/// operations as computing it anew).
///
/// The walk is [`eval_pt`]'s (VNDF reflection from `-wi`, the exit roulette). Before it
/// starts, one *reverse* sample `r` is drawn: `-wo` reflected by a visible normal of
/// `wo` gives `-r`, so `r` is a direction that reflects into `wo`, with density
/// `p_r(r) = D(m) / (4 cos_o (1 + Lambda(wo)))`, `m = normalize(wo - r)`. A path
/// `d0 .. d_{k-1}, wo` of `k >= 2` collisions is then made two ways:
/// - forward: the walk reaches `d_{k-1}` and connects it to `wo` (as `eval_pt`);
/// - reverse: the walk reaches `d_{k-2}` and connects it to `r = d_{k-1}`.
///
/// Each is weighted by the balance heuristic `p_s / (p_fwd + p_r)`, where `p_fwd` is the
/// forward density of `d_{k-1}` given `d_{k-2}` times the roulette's continue
/// probability there (MODEL.md section 2's `D(m) / (4 |d.z| |Lambda(d)|)`). The weights of
/// a path sum to one and each strategy divides by its own density, so the sum is
/// unbiased for every order; order 1 (`d0` to `wo`) has one strategy and weight 1. The
/// reverse strategy finds the second collision that a narrow lobe makes the forward
/// walk miss, at the cost of one VNDF sample and one more connection per vertex.
pub(crate) fn eval_mis<T: PathTerm>(
    params: &Params,
    wi: Vec3,
    wo: Vec3,
    lambda_i: f32,
    first: Option<Step>,
    rng: &mut Stream,
    orders: &mut [Rgb],
) -> (Rgb, f32) {
    let Params { microfacet: mf, fresnel, .. } = params;
    let k_max = params.max_bounces();
    let lambda_o = mf.lambda(wo);
    let inv_cos_o = 1.0 / wo.z;
    let mut term = T::start(lambda_o);
    let mut d = -wi;
    let mut lambda = -1.0 - lambda_i;
    // Order 1 (d0 to wo): one strategy, deterministic.
    term.push(lambda);
    let (v, d_h) = vertex_with_d(mf, fresnel, d, wo);
    let mut f = v * (term.value() * inv_cos_o);
    if !f.is_finite() {
        f = Rgb::ZERO;
    }
    add_order(orders, 1, f);
    if k_max == 1 {
        return (f, d_h);
    }
    let pr_scale = 1.0 / (4.0 * wo.z * (1.0 + lambda_o));
    // The reverse sample: r, Lambda(r), v(r, wo) / cos_o and p_r(r).
    let (u1, u2) = (uniform(rng), uniform(rng));
    let reverse = reflect(mf, -wo, u1, u2).and_then(|Reflection { next: e, m, cos: c }| {
        let r = -e;
        let d_r = mf.d(m);
        let v_r = fresnel.eval(c) * (d_r / (4.0 * r.z.abs()));
        let p_r = d_r * pr_scale;
        (p_r > 0.0 && p_r.is_finite() && v_r.is_finite()).then(|| (r, mf.lambda(r), v_r * inv_cos_o, p_r))
    });
    let mut throughput = Rgb::ONE;
    let mut first = first;
    // k counts the collisions of the path up to d; its contribution (order k) is made.
    for k in 1..k_max {
        // The exit roulette of `exit_roulette`: continue with q; going on from an upward
        // direction multiplies the throughput by |Lambda| / q = 1 + Lambda.
        let (q, gain) = if lambda < 0.0 { (1.0, -lambda) } else { (lambda / (1.0 + lambda), 1.0 + lambda) };
        // The reverse strategy's path d0 .. d, r, wo (order k + 1).
        if let Some((r, lambda_r, v_r, p_r)) = reverse
            && r.z > d.z
        {
            let (v, d_m) = vertex_with_d(mf, fresnel, d, r);
            let p_f = q * forward_density(d_m, d, lambda);
            let c = throughput * v * v_r * (term.peek(lambda_r) / (p_f + p_r));
            if c.is_finite() {
                f += c;
                add_order(orders, k + 1, c);
            }
        }
        if q < 1.0 && !(uniform(rng) < q) {
            break;
        }
        // The first reflection (k = 1, where q = 1) may come from the caller.
        let step = match first.take() {
            Some(step) => step,
            None => {
                let (u1, u2) = (uniform(rng), uniform(rng));
                let Some(r) = reflect(mf, d, u1, u2) else {
                    break;
                };
                // Reflection raises z: once d.z >= wo.z no later vertex can connect to wo
                // or r (checked before the Fresnel factor and Lambda, which such a path
                // never uses).
                if r.next.z >= wo.z {
                    break;
                }
                Step::new(mf, fresnel, r)
            }
        };
        if step.next.z >= wo.z {
            break;
        }
        // Forward density of the new direction, roulette included.
        let p_fwd = q * forward_density(mf.d(step.m), d, lambda);
        // v / p = F |Lambda(d)| (MODEL.md section 4), over the roulette's q.
        throughput *= step.fresnel * gain;
        d = step.next;
        lambda = step.lambda;
        // The forward strategy's path d0 .. d, wo (order k + 1).
        term.push(lambda);
        let (v, d_conn) = vertex_with_d(mf, fresnel, d, wo);
        let c = throughput * v * (term.value() * inv_cos_o) * (p_fwd / (p_fwd + d_conn * pr_scale));
        if c.is_finite() {
            f += c;
            add_order(orders, k + 1, c);
        }
    }
    (f, d_h)
}

/// One visible-normal reflection with what every walk reads of it: the Fresnel factor of
/// its collision and the signed Lambda of the new direction. `sample` and `eval` at one
/// vertex can share the first one ([`crate::bsdf::LocalModel::eval_pdf_sample_local`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Step {
    pub next: Vec3,
    pub m: Vec3,
    pub fresnel: Rgb,
    pub lambda: f32,
}

impl Step {
    #[inline]
    pub fn new(mf: &Microfacet, fresnel: &Fresnel, r: Reflection) -> Self {
        Self { next: r.next, m: r.m, fresnel: fresnel.eval(r.cos), lambda: mf.lambda(r.next) }
    }

    /// The first reflection of `-wi` for the uniforms `u`.
    #[inline]
    pub fn first(params: &Params, wi: Vec3, u: [f32; 2]) -> Option<Self> {
        let Params { microfacet: mf, fresnel, .. } = params;
        reflect(mf, -wi, u[0], u[1]).map(|r| Self::new(mf, fresnel, r))
    }
}

/// The random walk of Heitz et al. 2016 in optical depth (MODEL.md section 3): returns
/// `(wo, prod F, bounces)`, an exact sample of `f cos / prod F` (VNDF reflection samples
/// the phase function, free flights the depth), or `None` for a path absorbed by the
/// bounce limit or leaving below the horizon.
/// The first reflection takes the uniforms `u`, every later decision the stream.
pub(crate) fn random_walk_sample(params: &Params, wi: Vec3, u: [f32; 2], rng: &mut Stream) -> Option<(Vec3, Rgb, u32)> {
    let lambda_i = params.microfacet.lambda_unsigned(wi);
    random_walk_from(params, lambda_i, Step::first(params, wi, u)?, rng)
}

/// [`random_walk_sample`] from its first reflection `first`, for `Lambda(wi) = lambda_i`.
///
/// The first collision's depth is never drawn where the path leaves after it: with the
/// depth `t ~ Exp(a)`, `a = 1 + Lambda(wi)`, and an upward flight `s ~ Exp(Lambda)`, the
/// path leaves (`s >= t`) with probability `a / (a + Lambda)`, and where it does not the
/// depth left, `t - s`, is again `Exp(a)` (the joint density of `(t - s, s)` factors into
/// `a e^(-a (t - s))` and `Lambda e^(-(a + Lambda) s)`). One uniform decides the common
/// case; the logarithms come only with a second collision.
pub(crate) fn random_walk_from(
    params: &Params,
    lambda_i: f32,
    first: Step,
    rng: &mut Stream,
) -> Option<(Vec3, Rgb, u32)> {
    let Params { microfacet: mf, fresnel, .. } = params;
    let a = 1.0 + lambda_i;
    let mut throughput = first.fresnel;
    let mut d = first.next;
    let mut tau = if d.z > 0.0 {
        let lambda = first.lambda;
        if !(lambda > 0.0) || uniform(rng) * (a + lambda) < a {
            return upward(d).then_some((d, throughput, 1));
        }
        exponential(rng, a)
    } else {
        exponential(rng, a) + exponential(rng, -first.lambda)
    };
    for k in 2..=params.max_bounces() {
        let r = reflect_random(mf, d, rng)?;
        throughput *= fresnel.eval(r.cos);
        d = r.next;
        match flight(rng, tau, d, mf.lambda(d)) {
            Some(t) => tau = t,
            None => return upward(d).then_some((d, throughput, k)),
        }
    }
    None
}

/// Sampling walk: returns `(wo, weight = prod F |Lambda| T / p(exit decisions), bounces)`.
/// The first reflection takes the uniforms `u`, every later decision the stream.
pub(crate) fn sample_walk<T: PathTerm, const CAP: usize>(
    params: &Params,
    wi: Vec3,
    u: [f32; 2],
    rng: &mut Stream,
) -> Option<(Vec3, Rgb, u32)> {
    let Params { microfacet: mf, fresnel, .. } = params;
    let k_max = params.max_bounces();
    let mut lambdas = [0.0f32; CAP];
    let mut d = -wi;
    let mut lambda = mf.lambda(d);
    let mut fresnel_product = Rgb::ONE;
    let mut rates = 1.0f64; // prod |Lambda(d_i)|, in f64: it grows as fast as T shrinks
    let mut p_exit = 1.0f64; // probability of the exit decisions taken
    let mut k = 0u32;
    loop {
        lambdas[k as usize] = lambda;
        let (next, fr) = if k == 0 { reflect(mf, d, u[0], u[1]) } else { reflect_random(mf, d, rng) }
            .map(|r| (r.next, fresnel.eval(r.cos)))?;
        fresnel_product *= fr;
        rates *= lambda.abs() as f64;
        k += 1;
        d = next;
        lambda = mf.lambda(d);
        if d.z > 0.0 {
            if k == k_max {
                break; // forced exit: T carries the escape probability
            }
            let g1 = 1.0 / (1.0 + lambda);
            if uniform(rng) < g1 {
                p_exit *= g1 as f64;
                break;
            }
            p_exit *= (1.0 - g1) as f64;
        } else if k == k_max {
            return None; // a path longer than the bounce limit
        }
    }
    let mut term = T::start(lambda);
    lambdas[..k as usize].iter().for_each(|l| term.push(*l));
    let weight = fresnel_product * (rates * term.value() as f64 / p_exit) as f32;
    (weight.is_finite() && upward(d)).then_some((d, weight, k))
}

/// Density of reflecting `d` (signed Lambda `lambda_d`) into `d_next` by a visible normal
/// of `-d`: `D(m) / (4 |d.z| |Lambda(d)|)` (MODEL.md section 2), in f64.
#[inline]
fn reflection_density(mf: &Microfacet, d: Vec3, d_next: Vec3, lambda_d: f32) -> f64 {
    let h = d_next - d;
    if h.z <= 0.0 {
        return 0.0;
    }
    let m = h.normalize();
    mf.d(m) as f64 / (4.0 * d.z.abs() as f64 * lambda_d.abs() as f64)
}

/// Signed Lambda of a direction with unsigned Lambda `unsigned` and height component `z`:
/// the same line read either way round, so a sub-path's directions and their negations
/// share one Lambda evaluation.
#[inline]
fn signed(unsigned: f32, z: f32) -> f32 {
    if z > 0.0 { unsigned } else { -1.0 - unsigned }
}

/// A sub-path traced by VNDF reflection: directions `dirs[0..len]` (dirs[0] fixed), the
/// unsigned Lambda of each (computed once: Beckmann's needs erfc) and the throughput
/// `prod F |Lambda|` up to each.
struct SubPath<const CAP: usize> {
    dirs: [Vec3; CAP],
    lambdas: [f32; CAP],
    throughput: [Rgb; CAP],
    len: usize,
}

impl<const CAP: usize> SubPath<CAP> {
    /// Traces up to `steps` reflections from `start`, stopping once `z` reaches `z_stop`
    /// (no connection can be made from there).
    fn trace(mf: &Microfacet, fresnel: &Fresnel, start: Vec3, steps: usize, z_stop: f32, rng: &mut Stream) -> Self {
        let mut p = Self { dirs: [Vec3::ZERO; CAP], lambdas: [0.0; CAP], throughput: [Rgb::ZERO; CAP], len: 1 };
        p.dirs[0] = start;
        p.lambdas[0] = mf.lambda_unsigned(start);
        p.throughput[0] = Rgb::ONE;
        let mut d = start;
        while p.len <= steps.min(CAP - 1) {
            let Some(Reflection { next, cos: c, .. }) = reflect_random(mf, d, rng) else {
                break;
            };
            if next.z >= z_stop {
                break;
            }
            let i = p.len;
            p.throughput[i] = p.throughput[i - 1] * fresnel.eval(c) * signed(p.lambdas[i - 1], d.z).abs();
            p.dirs[i] = next;
            p.lambdas[i] = mf.lambda_unsigned(next);
            p.len += 1;
            d = next;
        }
        p
    }
}

/// Bidirectional eval (`f`, no cosine). For a path `d0 = -wi, ..., dk = wo` made of `s`
/// forward-sampled directions and `t = k - 1 - s` reverse-sampled ones (traced from
/// `-wo` by the same reflection, then reversed and negated), the estimate is
/// `T_fwd(s) v(d_s, d_{s+1}) T_rev(t) T(d0..dk) / |d_{s+1}.z|` (the reverse vertex terms
/// differ from the forward ones by a ratio of cosines that telescopes to `cos_o /
/// |d_{s+1}.z|`, and `f = f cos_o / cos_o`), weighted by the balance heuristic over the
/// `k` splits of the same path.
pub(crate) fn eval_bdpt<T: PathTerm, const CAP: usize>(
    params: &Params,
    wi: Vec3,
    wo: Vec3,
    rng: &mut Stream,
    orders: &mut [Rgb],
) -> Rgb {
    let Params { microfacet: mf, fresnel, .. } = params;
    let k_max = params.max_bounces() as usize;
    // Forward: z rises from -wi.z; a direction at or above wo.z cannot connect. Reverse:
    // from -wo, z rises; at or above wi.z it cannot connect to the forward side.
    let fwd = SubPath::<CAP>::trace(mf, fresnel, -wi, k_max - 1, wo.z, rng);
    let rev = SubPath::<CAP>::trace(mf, fresnel, -wo, k_max - 1, wi.z, rng);
    let lambda_o = mf.lambda(wo);
    let mut path = [Vec3::ZERO; CAP];
    let mut unsigned = [0.0f32; CAP]; // unsigned Lambda of path[i]
    let mut f = Rgb::ZERO;
    for s in 0..fwd.len {
        for t in 0..rev.len {
            let k = s + t + 1;
            if k > k_max || k + 1 > CAP {
                continue;
            }
            // Directions d0..dk of the joined path.
            path[..=s].copy_from_slice(&fwd.dirs[..=s]);
            unsigned[..=s].copy_from_slice(&fwd.lambdas[..=s]);
            for j in 0..=t {
                path[k - j] = -rev.dirs[j];
                unsigned[k - j] = rev.lambdas[j];
            }
            let lambda = |i: usize| signed(unsigned[i], path[i].z);
            let (a, b) = (path[s], path[s + 1]);
            let connection = vertex(mf, fresnel, a, b);
            if connection == Rgb::ZERO {
                continue;
            }
            let mut term = T::start(lambda_o);
            (0..k).for_each(|i| term.push(lambda(i)));
            let value = fwd.throughput[s] * connection * rev.throughput[t] * (term.value() / b.z.abs());
            // Balance heuristic: p_{s'} / p_s as products of r_j = pf_j / pr_j, where pf_j
            // is the forward density of d_j and pr_j the reverse density of -d_j.
            let ratio = |j: usize| {
                let pf = reflection_density(mf, path[j - 1], path[j], lambda(j - 1));
                let pr = reflection_density(mf, -path[j + 1], -path[j], signed(unsigned[j + 1], -path[j + 1].z));
                pf / pr
            };
            let mut sum = 1.0f64;
            let mut r = 1.0f64;
            for j in s + 1..k {
                r *= ratio(j);
                sum += r;
            }
            let mut r = 1.0f64;
            for j in (1..=s).rev() {
                r /= ratio(j);
                sum += r;
            }
            if !sum.is_finite() || sum <= 0.0 {
                continue;
            }
            let c = value * (1.0 / sum) as f32;
            if c.is_finite() {
                f += c;
                add_order(orders, k as u32, c);
            }
        }
    }
    f
}
