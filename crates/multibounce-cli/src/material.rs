//! Command-line arguments shared by every command that builds a BRDF, and their parsers.

use clap::Args;
use glam::Vec3;
use multibounce::bsdf::{DEFAULT_MAX_BOUNCES, DEFAULT_RR_DEPTH};
use multibounce::models::{self, Estimator, MisPdf, ModelKind, Options, Sampler};
use multibounce::segment::MAX_BOUNCES;
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, Params};

/// The material: model, microsurface, Fresnel and bounce limits.
#[derive(Args, Clone, Debug)]
pub struct MaterialArgs {
    /// BRDF model(s), comma-separated: cui2023 (default), heitz2016, bitterli2022,
    /// wang2022, single, kulla-conty, turquin, tabulated.
    #[arg(long, short, default_value = "cui2023", value_parser = parse_models)]
    pub model: ModelList,
    /// Roughness alpha (alpha_x when --alpha-y is given), in [1e-4, 4].
    #[arg(long, short, default_value_t = 1.0, value_parser = parse_alpha)]
    pub alpha: f32,
    /// Roughness along y for anisotropic surfaces (default: --alpha).
    #[arg(long, value_parser = parse_alpha)]
    pub alpha_y: Option<f32>,
    /// Normal distribution: ggx or beckmann.
    #[arg(long, short, default_value = "ggx", value_parser = parse_distribution)]
    pub distribution: Distribution,
    /// Fresnel: one, a metal (Au, Ag, Cu, Al, Cr, Fe, Ti, Ni), schlick:R,G,B or
    /// conductor:ETA_R,ETA_G,ETA_B:K_R,K_G,K_B.
    #[arg(long, short, default_value = "one", value_parser = parse_fresnel)]
    pub fresnel: Fresnel,
    /// Maximum bounce count K of a microfacet path, 1..=256 (`max_bounces` in the APIs,
    /// `maxbounces` in scene files; not the depth of a light path, `render --max-depth`).
    #[arg(long, alias = "max-order", default_value_t = DEFAULT_MAX_BOUNCES, value_parser = parse_max_bounces)]
    pub max_bounces: u32,
    /// Bounce count from which the paper sampler's depth roulette may end an eval walk (>= 1).
    #[arg(long, default_value_t = DEFAULT_RR_DEPTH, value_parser = clap::value_parser!(u32).range(1..))]
    pub rr_depth: u32,
    #[command(flatten)]
    pub options: ModelOptions,
}

/// The options some models take; giving one to a model that does not take it is an error.
#[derive(Args, Clone, Debug, Default)]
pub struct ModelOptions {
    /// MIS pdf of cui2023: lambert (single + cos/pi, default: lower noise at equal time) or h-function (the paper's lobe).
    #[arg(long, value_parser = parse_mis_pdf)]
    pub mis_pdf: Option<MisPdf>,
    /// Eval estimator of cui2023, bitterli2022 and wang2022: mis (default: the
    /// unidirectional walk plus one reverse sample from wo for the last direction of every
    /// path, balance heuristic; it wins at equal time), pt (unidirectional, the paper's
    /// Algorithm 3) or bdpt (bidirectional).
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<Estimator>,
    /// Sampler and roulette of cui2023 and bitterli2022: walk (default: the random walk's
    /// sampler with the model's MIS pdf and the exit roulette, which wins at equal time) or
    /// paper (the paper's Algorithm 2 sampler and the released depth roulette).
    #[arg(long, value_parser = parse_sampler)]
    pub sampler: Option<Sampler>,
    /// Uncorrelated masking-shadowing (single: G1 G1, Mitsuba's form; wang2022: products
    /// of G1).
    #[arg(long)]
    pub uncorrelated: bool,
    /// single's rough transmission with pbrt-v4's masking, 1 / (1 + Lambda_i +
    /// Lambda_o), instead of the walk's first order B(1 + Lambda_i, 1 + Lambda_o): what
    /// pbrt-v4's dielectric renders (up to a few percent darker at grazing angles).
    #[arg(long)]
    pub pbrt_masking: bool,
}

impl ModelOptions {
    /// The library's options.
    #[must_use]
    pub fn options(&self) -> Options {
        Options {
            estimator: self.estimator,
            mis_pdf: self.mis_pdf,
            sampler: self.sampler,
            uncorrelated: self.uncorrelated,
            pbrt_masking: self.pbrt_masking,
        }
    }
}

/// A non-empty list of models.
#[derive(Clone, Debug)]
pub struct ModelList(pub Vec<ModelKind>);

impl MaterialArgs {
    /// The shared parameters.
    pub fn params(&self) -> Result<Params, String> {
        let mf = Microfacet::new(self.distribution, self.alpha, self.alpha_y.unwrap_or(self.alpha))
            .map_err(|e| e.to_string())?;
        Params::new(mf, self.fresnel)
            .with_max_bounces(self.max_bounces)
            .and_then(|p| p.with_rr_depth(self.rr_depth))
            .map_err(|e| e.to_string())
    }

    /// Every requested model, built.
    pub fn models(&self) -> Result<Vec<Box<dyn Bsdf>>, String> {
        let params = self.params()?;
        self.model.0.iter().map(|kind| build(*kind, params, self)).collect()
    }
}

/// Builds one model with the command line's options (an option it does not take is an
/// error naming the model and what it takes).
pub fn build(kind: ModelKind, params: Params, m: &MaterialArgs) -> Result<Box<dyn Bsdf>, String> {
    models::build(kind, params, m.options.options()).map_err(|e| e.to_string())
}

/// A clap value parser.
pub fn parse_models(s: &str) -> Result<ModelList, String> {
    let kinds: Vec<ModelKind> = s
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<ModelKind>().map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    if kinds.is_empty() {
        return Err(format!("expected one or more of {}", models::MODEL_LIST));
    }
    Ok(ModelList(kinds))
}

/// A clap value parser: one model name.
pub fn parse_model(s: &str) -> Result<ModelKind, String> {
    s.parse().map_err(|e: multibounce::ParamError| e.to_string())
}

/// A clap value parser.
pub fn parse_alpha(s: &str) -> Result<f32, String> {
    let a: f32 = s.trim().parse().map_err(|_| format!("'{s}' is not a number: expected a roughness in [1e-4, 4]"))?;
    Microfacet::isotropic(Distribution::Ggx, a).map(|_| a).map_err(|e| e.to_string())
}

/// A clap value parser.
pub fn parse_distribution(s: &str) -> Result<Distribution, String> {
    s.parse().map_err(|e: multibounce::ParamError| e.to_string())
}

/// A clap value parser.
pub fn parse_fresnel(s: &str) -> Result<Fresnel, String> {
    s.parse().map_err(|e: multibounce::ParamError| e.to_string())
}

/// A clap value parser.
pub fn parse_max_bounces(s: &str) -> Result<u32, String> {
    let k: u32 = s.trim().parse().map_err(|_| format!("'{s}' is not an integer: expected 1..={MAX_BOUNCES}"))?;
    if (1..=MAX_BOUNCES as u32).contains(&k) {
        Ok(k)
    } else {
        Err(format!("{k} is out of range: expected 1..={MAX_BOUNCES}"))
    }
}

/// A clap value parser.
pub fn parse_sampler(s: &str) -> Result<Sampler, String> {
    s.parse().map_err(|e: multibounce::ParamError| e.to_string())
}

/// A clap value parser.
pub fn parse_mis_pdf(s: &str) -> Result<MisPdf, String> {
    s.parse().map_err(|e: multibounce::ParamError| e.to_string())
}

/// Parses an incidence angle in degrees, in [0, 90).
pub fn parse_theta(s: &str) -> Result<f32, String> {
    let t: f32 =
        s.trim().parse().map_err(|_| format!("'{s}' is not a number: expected an angle in [0, 90) degrees"))?;
    if t.is_finite() && (0.0..90.0).contains(&t) {
        Ok(t)
    } else {
        Err(format!("theta {t} is out of range: expected an angle in [0, 90) degrees"))
    }
}

/// Parses a polar angle in degrees over the whole sphere, in [0, 180] but not 90 (the
/// horizon): past 90 degrees a direction is below the surface, inside a dielectric.
pub fn parse_theta_sphere(s: &str) -> Result<f32, String> {
    let t: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number: expected an angle in [0, 180] degrees (not 90)"))?;
    if !(t.is_finite() && (0.0..=180.0).contains(&t)) {
        Err(format!("theta {t} is out of range: expected an angle in [0, 180] degrees (not 90)"))
    } else if (t - 90.0).abs() < 1e-4 {
        Err(format!("theta {t} is the horizon, where no BSDF is defined: expected an angle in [0, 180] other than 90"))
    } else {
        Ok(t)
    }
}

/// Refuses a direction below the surface (theta past 90 degrees) for a model that only
/// reflects: what such a direction means is light inside a dielectric.
pub fn check_side(models: &[Box<dyn multibounce::Bsdf>], what: &str, theta: f32) -> Result<(), String> {
    let reflect_only: Vec<&str> =
        models.iter().filter(|m| !m.flags().contains(multibounce::BsdfFlags::TRANSMISSION)).map(|m| m.name()).collect();
    if theta > 90.0 && !reflect_only.is_empty() {
        return Err(format!(
            "{what} theta {theta} is below the surface, but {} only reflects: directions past 90 degrees are for \
             dielectrics (--fresnel dielectric:ETA with {})",
            reflect_only.join(", "),
            multibounce::models::dielectric_models()
        ));
    }
    Ok(())
}

/// Parses an azimuth in degrees (any finite value).
pub fn parse_phi(s: &str) -> Result<f32, String> {
    let p: f32 = s.trim().parse().map_err(|_| format!("'{s}' is not a number: expected an azimuth in degrees"))?;
    if p.is_finite() { Ok(p) } else { Err(format!("phi {p} is not finite")) }
}

/// A direction given as `THETA,PHI` in degrees, theta in [0, 180] (not 90): past 90
/// degrees below the surface.
#[derive(Clone, Copy, Debug)]
pub struct Direction {
    pub theta: f32,
    pub phi: f32,
}

impl Direction {
    /// The unit vector `(sin t cos p, sin t sin p, cos t)`.
    pub fn vector(&self) -> Vec3 {
        multibounce::direction_deg(self.theta, self.phi)
    }
}

/// Parses `THETA,PHI` (or `THETA` alone, phi = 0).
pub fn parse_direction(s: &str) -> Result<Direction, String> {
    let parts: Vec<&str> = s.split(',').collect();
    match parts.as_slice() {
        [t] => Ok(Direction { theta: parse_theta_sphere(t)?, phi: 0.0 }),
        [t, p] => Ok(Direction { theta: parse_theta_sphere(t)?, phi: parse_phi(p)? }),
        _ => Err(format!("malformed direction '{s}': expected THETA,PHI in degrees, e.g. 30,180")),
    }
}

/// Parses a positive sample count.
pub fn parse_count(s: &str) -> Result<u64, String> {
    let n: u64 =
        s.trim().replace('_', "").parse().map_err(|_| format!("'{s}' is not a count: expected a positive integer"))?;
    if n == 0 {
        return Err("0 samples: expected a positive integer".into());
    }
    if n > 100_000_000_000 {
        return Err(format!("{n} samples would take days: expected at most 1e11"));
    }
    Ok(n)
}

/// A clap value parser.
pub fn parse_estimator(s: &str) -> Result<Estimator, String> {
    s.parse().map_err(|e: multibounce::ParamError| e.to_string())
}

/// Largest accepted image side and pixel count: beyond this the film state (32 bytes per
/// pixel) stops fitting comfortably in memory.
pub const MAX_SIDE: u32 = 16_384;
/// See [`MAX_SIDE`].
pub const MAX_PIXELS: u64 = 50_000_000;

/// Parses `WIDTHxHEIGHT`.
pub fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("malformed resolution '{s}': expected WIDTHxHEIGHT, e.g. 640x360");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE || w as u64 * h as u64 > MAX_PIXELS {
        return Err(format!(
            "resolution {w}x{h} is out of range: expected sides in 1..={MAX_SIDE} and at most {MAX_PIXELS} pixels"
        ));
    }
    Ok((w, h))
}
