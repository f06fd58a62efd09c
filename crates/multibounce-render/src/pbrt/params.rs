//! Parameter lists (`"float radius" [ 1 ]`): parsing, typed access, RGB and named spectra.

use super::lexer::{Tok, Token, describe};
use super::{Ctx, SceneError, State, TextureValue};
use crate::spectral::Spectrum;
use crate::texture::{Texture, UvMapping};
use glam::Vec2;
use glam::Vec3;
use multibounce::{Fresnel, Rgb};
use std::sync::Arc;

/// One parameter: type, name, values.
#[derive(Clone, Debug)]
pub(super) struct Param {
    pub(super) ty: String,
    pub(super) name: String,
    pub(super) nums: Vec<f64>,
    pub(super) strs: Vec<String>,
    pub(super) line: usize,
    pub(super) used: std::cell::Cell<bool>,
}

pub(super) struct ParamList(pub(super) Vec<Param>);

impl ParamList {
    pub(super) fn get(&self, name: &str) -> Option<&Param> {
        let p = self.0.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }
    pub(super) fn float(&self, name: &str, default: f64, e: &Ctx) -> Result<f64, SceneError> {
        match self.get(name) {
            None => Ok(default),
            Some(p) if p.nums.len() == 1 && p.nums[0].is_finite() => Ok(p.nums[0]),
            Some(p) => Err(e.err(p.line, format!("parameter '{name}' needs one finite number"))),
        }
    }
    pub(super) fn int(&self, name: &str, default: i64, e: &Ctx) -> Result<i64, SceneError> {
        let v = self.float(name, default as f64, e)?;
        if v.fract() != 0.0 || v.abs() > 1e9 {
            return Err(e.err(self.line_of(name), format!("parameter '{name}' needs an integer, got {v}")));
        }
        Ok(v as i64)
    }
    pub(super) fn string(&self, name: &str) -> Option<(String, usize)> {
        self.get(name).and_then(|p| p.strs.first().map(|s| (s.clone(), p.line)))
    }
    pub(super) fn bool(&self, name: &str, default: bool) -> bool {
        match self.get(name) {
            Some(p) => p.strs.first().map_or(p.nums.first().is_some_and(|v| *v != 0.0), |s| s == "true"),
            None => default,
        }
    }
    pub(super) fn vec3(&self, name: &str, e: &Ctx) -> Result<Option<Vec3>, SceneError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) if p.nums.len() == 3 && p.nums.iter().all(|v| v.is_finite()) => {
                Ok(Some(Vec3::new(p.nums[0] as f32, p.nums[1] as f32, p.nums[2] as f32)))
            }
            Some(p) => Err(e.err(p.line, format!("parameter '{name}' needs three finite numbers"))),
        }
    }
    pub(super) fn floats(&self, name: &str) -> Option<(&[f64], usize)> {
        self.get(name).map(|p| (p.nums.as_slice(), p.line))
    }
    pub(super) fn line_of(&self, name: &str) -> usize {
        self.0.iter().find(|p| p.name == name).map_or(0, |p| p.line)
    }
    pub(super) fn unused(&self) -> impl Iterator<Item = &Param> {
        self.0.iter().filter(|p| !p.used.get())
    }
}

/// How many quoted names directive `d` takes before its parameters: required, and
/// optional after them.
pub(super) fn type_strings(d: &str) -> (usize, usize) {
    match d {
        "Texture" => (3, 0),
        "MediumInterface" => (1, 1),
        "Camera" | "Film" | "Sampler" | "Integrator" | "Shape" | "Material" | "LightSource" | "AreaLightSource"
        | "MakeNamedMaterial" | "NamedMaterial" | "Include" | "Import" | "PixelFilter" | "Accelerator"
        | "ColorSpace" | "ObjectBegin" | "ObjectInstance" | "MakeNamedMedium" | "CoordinateSystem"
        | "CoordSysTransform" | "Attribute" => (1, 0),
        _ => (0, 0),
    }
}

/// The parameter types of pbrt-v4's format.
const PARAM_TYPES: [&str; 17] = [
    "integer",
    "float",
    "point2",
    "vector2",
    "point3",
    "vector3",
    "normal",
    "normal3",
    "spectrum",
    "rgb",
    "blackbody",
    "bool",
    "string",
    "texture",
    "point",
    "vector",
    "color",
];

/// Whether `s` declares a parameter (`"float radius"`): a known type and a name.
pub(super) fn is_declaration(s: &str) -> bool {
    let mut parts = s.split_whitespace();
    matches!((parts.next(), parts.next(), parts.next()), (Some(ty), Some(_), None) if PARAM_TYPES.contains(&ty))
}

pub(super) fn parse_params(toks: &[Token], mut i: usize, ctx: &Ctx) -> Result<(ParamList, usize), SceneError> {
    let mut out = Vec::new();
    while let Some(Token { tok: Tok::Str(decl), line }) = toks.get(i) {
        let mut parts = decl.split_whitespace();
        let (Some(ty), Some(name), None) = (parts.next(), parts.next(), parts.next()) else {
            // A bare string after the parameters (e.g. Texture's class): stop here.
            break;
        };
        let line = *line;
        i += 1;
        let mut nums = Vec::new();
        let mut strs = Vec::new();
        let mut take = |t: &Tok| -> Result<bool, SceneError> {
            match t {
                Tok::Num(v) => nums.push(*v),
                Tok::Str(s) => strs.push(s.clone()),
                Tok::Word(w) if w == "true" || w == "false" => strs.push(w.clone()),
                _ => return Ok(false),
            }
            Ok(true)
        };
        match toks.get(i).map(|t| &t.tok) {
            Some(Tok::Open) => {
                i += 1;
                loop {
                    match toks.get(i) {
                        Some(Token { tok: Tok::Close, .. }) => {
                            i += 1;
                            break;
                        }
                        Some(t) if take(&t.tok)? => i += 1,
                        Some(t) => {
                            let found = format!("{} on line {}", describe(&t.tok), t.line);
                            return Err(ctx.err(line, format!("parameter \"{decl}\": missing ']' (found {found})")));
                        }
                        None => {
                            return Err(ctx.err(line, format!("parameter \"{decl}\": missing ']'")));
                        }
                    }
                }
            }
            Some(t) if take(t)? => i += 1,
            _ => return Err(ctx.err(line, format!("parameter \"{decl}\" has no value"))),
        }
        out.push(Param { ty: ty.into(), name: name.into(), nums, strs, line, used: std::cell::Cell::new(false) });
    }
    Ok((ParamList(out), i))
}

/// A spectrum pbrt-v4 names (`metal-Au-eta`, `metal-Au-k`, `glass-BK7`, ...) at the
/// renderer's three wavelengths, 650/550/450 nm.
pub(super) fn named_spectrum(name: &str) -> Option<Rgb> {
    if let Some(rest) = name.strip_prefix("metal-") {
        let (metal, part) = rest.rsplit_once('-')?;
        let (eta, k) = match metal {
            "CuZn" => (Rgb::new(0.44, 0.53, 1.09), Rgb::new(3.70, 2.77, 1.83)),
            _ => match Fresnel::preset(metal).ok()? {
                Fresnel::Conductor { eta, k } => (eta, k),
                _ => return None,
            },
        };
        return match part {
            "eta" => Some(eta),
            "k" => Some(k),
            _ => None,
        };
    }
    // Glasses by their refractive index at the three wavelengths (Schott catalogue,
    // Sellmeier fits evaluated at 650 / 550 / 450 nm).
    let n = match name {
        "glass-BK7" => [1.5145, 1.5185, 1.5253],
        "glass-BAF10" => [1.6660, 1.6726, 1.6850],
        "glass-FK51A" => [1.4846, 1.4873, 1.4917],
        "glass-LASF9" => [1.8424, 1.8552, 1.8810],
        // pbrt-v4's F5, F10 and F11 are the SF5, SF10 and SF11 flint glasses.
        "glass-F5" => [1.6677, 1.6764, 1.6951],
        "glass-F10" => [1.7220, 1.7330, 1.7560],
        "glass-F11" => [1.7766, 1.7909, 1.8200],
        _ => return None,
    };
    Some(Rgb::new(n[0], n[1], n[2]))
}

/// A sampled spectrum (wavelength-value pairs, ascending wavelengths) at 650/550/450 nm,
/// linearly interpolated and held constant past its ends.
pub(super) fn sampled_spectrum(pairs: &[f64]) -> Option<Rgb> {
    if pairs.len() < 2 || !pairs.len().is_multiple_of(2) || pairs.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let pts: Vec<(f64, f64)> = pairs.chunks(2).map(|c| (c[0], c[1])).collect();
    if pts.windows(2).any(|w| w[1].0 <= w[0].0) {
        return None;
    }
    let at = |l: f64| -> f32 {
        let i = pts.partition_point(|p| p.0 < l);
        let v = if i == 0 {
            pts[0].1
        } else if i == pts.len() {
            pts[pts.len() - 1].1
        } else {
            let (a, b) = (pts[i - 1], pts[i]);
            a.1 + (b.1 - a.1) * (l - a.0) / (b.0 - a.0)
        };
        v as f32
    };
    Some(Rgb::new(at(650.0), at(550.0), at(450.0)))
}

/// A `"spectrum NAME"` parameter as RGB: a named spectrum, an `.spd` file of
/// wavelength-value pairs, inline pairs, or one constant value. `None` when absent or not
/// spectral.
/// A name that is neither known nor a file warns and gives `fallback`.
pub(super) fn spectrum_param(
    p: &ParamList,
    name: &str,
    fallback: (Rgb, &str),
    ctx: &Ctx,
    st: &mut State,
) -> Result<Option<Rgb>, SceneError> {
    let Some(q) = p.get(name).filter(|q| q.ty == "spectrum") else {
        return Ok(None);
    };
    if let Some(s) = q.strs.first() {
        if let Some(v) = named_spectrum(s) {
            return Ok(Some(v));
        }
        let path = ctx.dir.join(s);
        let Some(nums) = spd_file(&path) else {
            st.warnings.push(format!(
                "{}:{}: spectrum \"{s}\" is neither a named spectrum we know nor a readable .spd file; using {}",
                ctx.file, q.line, fallback.1
            ));
            return Ok(Some(fallback.0));
        };
        return nums
            .ok()
            .and_then(|v| sampled_spectrum(&v))
            .map(Some)
            .ok_or_else(|| ctx.err(q.line, format!("{}: expected wavelength-value pairs", path.display())));
    }
    match q.nums.len() {
        1 => Ok(Some(Rgb::splat(q.nums[0] as f32))),
        _ => sampled_spectrum(&q.nums)
            .map(Some)
            .ok_or_else(|| ctx.err(q.line, format!("spectrum '{name}': expected one value or wavelength-value pairs"))),
    }
}

/// The numbers of an `.spd` file (`#` comments); `None` if it cannot be read, `Err` if a
/// token is not a number.
fn spd_file(path: &std::path::Path) -> Option<Result<Vec<f64>, std::num::ParseFloatError>> {
    let text = std::fs::read_to_string(path).ok()?;
    Some(
        text.lines()
            .map(|l| l.split('#').next().unwrap_or(""))
            .flat_map(str::split_whitespace)
            .map(str::parse::<f64>)
            .collect(),
    )
}

/// The spectrum parameter `name` gives where its RGB value only stands in for it: a named
/// spectrum, an `.spd` file, inline wavelength-value pairs, one constant value, a
/// blackbody (at luminance 1). `None` for RGB values, textures and absent parameters (and
/// for what [`spectrum_param`] or [`rgb_param`] already refused or warned about).
pub(super) fn spectrum_source(p: &ParamList, name: &str, ctx: &Ctx) -> Option<Spectrum> {
    let q = p.get(name)?;
    match q.ty.as_str() {
        "blackbody" if q.nums.len() == 1 && q.nums[0] > 0.0 && q.nums[0] < 1e6 => {
            Some(Spectrum::Blackbody { kelvin: q.nums[0] as f32, scale: 1.0 }.normalised())
        }
        "spectrum" => {
            if let Some(s) = q.strs.first() {
                if let Some(v) = crate::spectral::named(s) {
                    return Some(v);
                }
                return pairs_spectrum(&spd_file(&ctx.dir.join(s))?.ok()?);
            }
            match q.nums.len() {
                1 => Some(Spectrum::Constant(q.nums[0] as f32)),
                _ => pairs_spectrum(&q.nums),
            }
        }
        _ => None,
    }
}

/// Wavelength-value pairs as a spectrum (zero past its ends, as pbrt-v4 keeps a file's).
fn pairs_spectrum(nums: &[f64]) -> Option<Spectrum> {
    if !nums.len().is_multiple_of(2) {
        return None;
    }
    let pairs: Vec<(f32, f32)> = nums.chunks(2).map(|c| (c[0] as f32, c[1] as f32)).collect();
    crate::spectral::Piecewise::new(&pairs).map(|p| Spectrum::Piecewise(Arc::new(p)))
}

pub(super) fn rgb_param(p: &ParamList, name: &str, ctx: &Ctx, st: &mut State) -> Result<Option<Rgb>, SceneError> {
    let Some(param) = p.get(name) else {
        return Ok(None);
    };
    match param.ty.as_str() {
        "rgb" | "color" if param.nums.len() == 3 => {
            let v = Rgb::new(param.nums[0] as f32, param.nums[1] as f32, param.nums[2] as f32);
            if !v.is_finite() || v.min_element() < 0.0 {
                return Err(ctx.err(param.line, format!("parameter '{name}' needs three finite non-negative values")));
            }
            Ok(Some(v))
        }
        "spectrum" if param.nums.len() == 1 => Ok(Some(Rgb::splat(param.nums[0] as f32))),
        "blackbody" if param.nums.len() == 1 && param.nums[0] > 0.0 && param.nums[0] < 1e6 => {
            Ok(Some(blackbody_rgb(param.nums[0])))
        }
        "texture" => Ok(Some(texture_ref(param, ctx, st)?.value)),
        _ => Err(ctx.err(param.line, format!("parameter '{name}': expected \"rgb {name}\" [r g b]"))),
    }
}

/// The linear sRGB colour of a blackbody at `kelvin`, of luminance 1: pbrt-v4 normalises
/// every light's spectrum to unit luminance before its scale, and an `rgb` light of
/// (1, 1, 1) has luminance 1 here, so the two agree. Planck's law is integrated against
/// the CIE 1931 matching functions in Wyman, Sloan and Shirley's multi-lobe fit (JCGT
/// 2013) from 360 to 830 nm, then converted to linear sRGB (negative channels clamped).
pub(super) fn blackbody_rgb(kelvin: f64) -> Rgb {
    let g = |l: f64, mu: f64, s1: f64, s2: f64| {
        let t = (l - mu) / if l < mu { s1 } else { s2 };
        (-0.5 * t * t).exp()
    };
    let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
    for i in 0..=470 {
        let l = 360.0 + f64::from(i);
        let m = l * 1e-9;
        // Planck's law up to a constant factor: 1 / (lambda^5 (exp(hc / (lambda k T)) - 1)).
        let b = 1.0 / (m.powi(5) * ((0.014_387_77 / (m * kelvin)).exp() - 1.0));
        x += b * (1.056 * g(l, 599.8, 37.9, 31.0) + 0.362 * g(l, 442.0, 16.0, 26.7) - 0.065 * g(l, 501.1, 20.4, 26.2));
        y += b * (0.821 * g(l, 568.8, 46.9, 40.5) + 0.286 * g(l, 530.9, 16.3, 31.1));
        z += b * (1.217 * g(l, 437.0, 11.8, 36.0) + 0.681 * g(l, 459.0, 26.0, 13.8));
    }
    let (x, z) = (x / y, z / y);
    let r = 3.2406 * x - 1.5372 - 0.4986 * z;
    let gr = -0.9689 * x + 1.8758 + 0.0415 * z;
    let bl = 0.0557 * x - 0.2040 + 1.0570 * z;
    Rgb::new(r.max(0.0) as f32, gr.max(0.0) as f32, bl.max(0.0) as f32)
}

/// The texture a `"texture NAME" "tex"` parameter names.
pub(super) fn texture_ref(param: &Param, ctx: &Ctx, st: &State) -> Result<TextureValue, SceneError> {
    let Some(tex) = param.strs.first() else {
        return Err(ctx.err(param.line, format!("parameter \"texture {}\" needs a texture name", param.name)));
    };
    st.textures.get(tex).cloned().ok_or_else(|| ctx.err(param.line, format!("texture \"{tex}\" was never defined")))
}

/// A float parameter that may also name a texture (roughness maps): the texture's value
/// (its mean, for a non-constant one: `Texture` said so).
pub(super) fn float_or_texture(
    p: &ParamList,
    name: &str,
    default: f64,
    ctx: &Ctx,
    st: &State,
) -> Result<f64, SceneError> {
    match p.get(name) {
        Some(q) if q.ty == "texture" => {
            let v = texture_ref(q, ctx, st)?.value;
            Ok(f64::from((v.x + v.y + v.z) / 3.0))
        }
        _ => p.float(name, default, ctx),
    }
}

/// A spectrum parameter that may name a texture: the texture itself when it varies over the
/// surface, else `None` (the caller reads the value).
pub(super) fn varying_texture(
    p: &ParamList,
    name: &str,
    ctx: &Ctx,
    st: &State,
) -> Result<Option<Arc<Texture>>, SceneError> {
    match p.get(name) {
        Some(q) if q.ty == "texture" => {
            let t = texture_ref(q, ctx, st)?;
            Ok((!t.tex.is_constant()).then_some(t.tex))
        }
        _ => Ok(None),
    }
}

fn constant(value: Rgb) -> TextureValue {
    TextureValue { value, exact: true, tex: Arc::new(Texture::Constant(value)) }
}

/// A texture's parameter: a number, an RGB value or another texture; `default` when absent.
fn texture_input(
    p: &ParamList,
    name: &str,
    default: f32,
    ctx: &Ctx,
    st: &mut State,
) -> Result<TextureValue, SceneError> {
    match p.get(name) {
        None => Ok(constant(Rgb::splat(default))),
        Some(q) if q.ty == "texture" => texture_ref(q, ctx, st),
        Some(q) if q.nums.len() == 1 => Ok(constant(Rgb::splat(q.nums[0] as f32))),
        Some(_) => Ok(constant(rgb_param(p, name, ctx, st)?.unwrap_or(Rgb::splat(default)))),
    }
}

/// pbrt-v4's UV mapping parameters of a texture.
fn mapping(p: &ParamList, ctx: &Ctx) -> Result<UvMapping, SceneError> {
    let f = |n: &str, d: f64| p.float(n, d, ctx).map(|v| v as f32);
    Ok(UvMapping {
        scale: Vec2::new(f("uscale", 1.0)?, f("vscale", 1.0)?),
        delta: Vec2::new(f("udelta", 0.0)?, f("vdelta", 0.0)?),
    })
}

/// A `Texture` of `class`: its tree and the value standing for it (exact for `constant`
/// and `scale` / `mix` of constants, the mean over the texture for the others:
/// `checkerboard` of its two values, `imagemap` of its texels).
pub(super) fn texture_value(
    class: &str,
    p: &ParamList,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
) -> Result<TextureValue, SceneError> {
    Ok(match class {
        "constant" => texture_input(p, "value", 1.0, ctx, st)?,
        "checkerboard" => {
            let (a, b) = (texture_input(p, "tex1", 1.0, ctx, st)?, texture_input(p, "tex2", 0.0, ctx, st)?);
            let dims = p.int("dimension", 2, ctx)?;
            if dims != 2 {
                st.warnings.push(format!("{}:{line}: a {dims}D checkerboard is rendered as 2D", ctx.file));
            }
            let tex =
                Arc::new(Texture::Checkerboard { tex1: a.tex.clone(), tex2: b.tex.clone(), mapping: mapping(p, ctx)? });
            TextureValue { value: 0.5 * (a.value + b.value), exact: false, tex }
        }
        "scale" => {
            let (t, s) = (texture_input(p, "tex", 1.0, ctx, st)?, texture_input(p, "scale", 1.0, ctx, st)?);
            let tex = Arc::new(Texture::Scale { tex: t.tex.clone(), scale: s.tex.clone() });
            TextureValue { value: t.value * s.value, exact: t.exact && s.exact, tex }
        }
        "mix" | "directionmix" => {
            let (a, b) = (texture_input(p, "tex1", 0.0, ctx, st)?, texture_input(p, "tex2", 1.0, ctx, st)?);
            let t = texture_input(p, "amount", 0.5, ctx, st)?;
            let exact = a.exact && b.exact && t.exact && class == "mix";
            let tex = Arc::new(Texture::Mix { tex1: a.tex.clone(), tex2: b.tex.clone(), amount: t.tex.clone() });
            TextureValue { value: a.value + (b.value - a.value) * t.value, exact, tex }
        }
        "bilerp" => {
            let v: Vec<Rgb> = [("v00", 0.0), ("v01", 1.0), ("v10", 0.0), ("v11", 1.0)]
                .iter()
                .map(|(n, d)| texture_input(p, n, *d, ctx, st).map(|t| t.value))
                .collect::<Result<_, _>>()?;
            let tex =
                Arc::new(Texture::Bilerp { v00: v[0], v01: v[1], v10: v[2], v11: v[3], mapping: mapping(p, ctx)? });
            TextureValue { value: 0.25 * (v[0] + v[1] + v[2] + v[3]), exact: false, tex }
        }
        "imagemap" => {
            let Some((file, fline)) = p.string("filename") else {
                return Err(ctx.err(line, "imagemap needs \"string filename\"".into()));
            };
            let path = ctx.dir.join(&file);
            let img = crate::image_io::read_texture(&path).map_err(|e| ctx.err(fline, e))?;
            let n = img.pixels.len().max(1) as f32;
            let scale = p.float("scale", 1.0, ctx)? as f32;
            let invert = p.bool("invert", false);
            let mut value = img.pixels.iter().fold(Rgb::ZERO, |a, b| a + *b) / n * scale;
            if invert {
                value = (Rgb::ONE - value).max(Rgb::ZERO);
            }
            let tex = Arc::new(Texture::Image { image: Arc::new(img), mapping: mapping(p, ctx)?, scale, invert });
            TextureValue { value, exact: false, tex }
        }
        _ => {
            st.warnings.push(format!("{}:{line}: texture class \"{class}\" is not supported; using 0.5", ctx.file));
            constant(Rgb::splat(0.5))
        }
    })
}
