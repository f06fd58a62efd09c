//! pbrt-v4 scene files: the subset a conductor study needs, with the file and line of every
//! error and warning.
//!
//! Written here instead of using the `pbrt4` crate because every diagnostic must carry its
//! line and unsupported directives must warn rather than fail or pass silently; a tokenizer
//! that keeps line numbers and a directive table are short.
//!
//! Supported: `LookAt`, `Camera "perspective"` (`fov`), `Film` (`xresolution`,
//! `yresolution`, `filename`), `Sampler` (`pixelsamples`), `Integrator` (`maxdepth`),
//! `WorldBegin`, `AttributeBegin`/`End`, `Identity`, `Translate`, `Rotate`, `Scale`,
//! `Transform`, `ConcatTransform`, `Include`, `Material` and `MakeNamedMaterial` /
//! `NamedMaterial` (`conductor`: `spectrum eta`/`k` named `metal-*-eta`/`-k` or `rgb eta`/`k`,
//! `roughness`, `uroughness`/`vroughness`, `remaproughness`, and our `string multibounce`
//! (model name) and `integer maxbounces`; `diffuse`: `rgb reflectance`; `dielectric`:
//! `float eta`, smooth), `Shape` (`sphere`, `trianglemesh`, `plymesh`), `LightSource`
//! (`point`, `distant`, `infinite` with `rgb L` or an image `filename`), `AreaLightSource
//! "diffuse"`. RGB light values are used as RGB radiance (pbrt-v4 would treat them as
//! illuminant spectra). Anything else warns with its line and is skipped.

use crate::geometry::Primitive;
use crate::image_io;
use crate::scene::{Camera, Conductor, Environment, Light, Material, Object, Scene};
use glam::{Mat4, Vec3};
use multibounce::bsdf::DEFAULT_MAX_BOUNCES;
use multibounce::models::{ModelKind, Options};
use multibounce::{Distribution, Fresnel, Microfacet, ParamError, Params, Rgb};
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// An error in a scene file, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

impl std::error::Error for SceneError {}

/// A loaded scene and the warnings about what it skipped.
#[derive(Debug)]
pub struct Loaded {
    pub scene: Scene,
    pub warnings: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Word(String),
    Str(String),
    Num(f64),
    Open,
    Close,
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    line: usize,
}

fn tokenize(text: &str, file: &str) -> Result<Vec<Token>, SceneError> {
    let mut out = Vec::new();
    let bytes = text.as_bytes();
    let (mut i, mut line) = (0usize, 1usize);
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'\n' => {
                line += 1;
                i += 1;
            }
            c if c.is_ascii_whitespace() => i += 1,
            b'#' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'[' => {
                out.push(Token { tok: Tok::Open, line });
                i += 1;
            }
            b']' => {
                out.push(Token { tok: Tok::Close, line });
                i += 1;
            }
            b'"' => {
                let start = i + 1;
                let mut j = start;
                while j < bytes.len() && bytes[j] != b'"' {
                    if bytes[j] == b'\n' {
                        return Err(SceneError { file: file.into(), line, message: "unterminated string".into() });
                    }
                    j += 1;
                }
                if j >= bytes.len() {
                    return Err(SceneError { file: file.into(), line, message: "unterminated string".into() });
                }
                out.push(Token { tok: Tok::Str(text[start..j].to_string()), line });
                i = j + 1;
            }
            _ => {
                let start = i;
                while i < bytes.len()
                    && !bytes[i].is_ascii_whitespace()
                    && !matches!(bytes[i], b'[' | b']' | b'"' | b'#')
                {
                    i += 1;
                }
                let word = &text[start..i];
                let first = word.as_bytes()[0];
                if first.is_ascii_digit() || matches!(first, b'-' | b'+' | b'.') {
                    let v: f64 = word.parse().map_err(|_| SceneError {
                        file: file.into(),
                        line,
                        message: cut_message(format!("malformed number '{word}'")),
                    })?;
                    out.push(Token { tok: Tok::Num(v), line });
                } else {
                    out.push(Token { tok: Tok::Word(word.to_string()), line });
                }
            }
        }
    }
    Ok(out)
}

/// One parameter: type, name, values.
#[derive(Clone, Debug)]
struct Param {
    ty: String,
    name: String,
    nums: Vec<f64>,
    strs: Vec<String>,
    line: usize,
    used: std::cell::Cell<bool>,
}

struct ParamList(Vec<Param>);

impl ParamList {
    fn get(&self, name: &str) -> Option<&Param> {
        let p = self.0.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }
    fn float(&self, name: &str, default: f64, e: &Ctx) -> Result<f64, SceneError> {
        match self.get(name) {
            None => Ok(default),
            Some(p) if p.nums.len() == 1 && p.nums[0].is_finite() => Ok(p.nums[0]),
            Some(p) => Err(e.err(p.line, format!("parameter '{name}' needs one finite number"))),
        }
    }
    fn int(&self, name: &str, default: i64, e: &Ctx) -> Result<i64, SceneError> {
        let v = self.float(name, default as f64, e)?;
        if v.fract() != 0.0 || v.abs() > 1e9 {
            return Err(e.err(self.line_of(name), format!("parameter '{name}' needs an integer, got {v}")));
        }
        Ok(v as i64)
    }
    fn string(&self, name: &str) -> Option<(String, usize)> {
        self.get(name).and_then(|p| p.strs.first().map(|s| (s.clone(), p.line)))
    }
    fn bool(&self, name: &str, default: bool) -> bool {
        match self.get(name) {
            Some(p) => p.strs.first().map_or(p.nums.first().is_some_and(|v| *v != 0.0), |s| s == "true"),
            None => default,
        }
    }
    fn vec3(&self, name: &str, e: &Ctx) -> Result<Option<Vec3>, SceneError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) if p.nums.len() == 3 && p.nums.iter().all(|v| v.is_finite()) => {
                Ok(Some(Vec3::new(p.nums[0] as f32, p.nums[1] as f32, p.nums[2] as f32)))
            }
            Some(p) => Err(e.err(p.line, format!("parameter '{name}' needs three finite numbers"))),
        }
    }
    fn floats(&self, name: &str) -> Option<(&[f64], usize)> {
        self.get(name).map(|p| (p.nums.as_slice(), p.line))
    }
    fn line_of(&self, name: &str) -> usize {
        self.0.iter().find(|p| p.name == name).map_or(0, |p| p.line)
    }
    fn unused(&self) -> impl Iterator<Item = &Param> {
        self.0.iter().filter(|p| !p.used.get())
    }
}

struct Ctx {
    file: String,
    dir: PathBuf,
}

impl Ctx {
    fn err(&self, line: usize, message: String) -> SceneError {
        SceneError { file: self.file.clone(), line, message: cut_message(message) }
    }
}

#[derive(Clone)]
struct Attributes {
    ctm: Mat4,
    material: u32,
    area_light: Option<(Rgb, bool)>,
}

struct State {
    warnings: Vec<String>,
    camera_from_world: Mat4,
    fov: f32,
    resolution: (u32, u32),
    spp: u32,
    max_depth: u32,
    filename: Option<String>,
    attrs: Attributes,
    stack: Vec<Attributes>,
    named: HashMap<String, u32>,
    materials: Vec<Material>,
    prims: Vec<Primitive>,
    objects: Vec<Object>,
    lights: Vec<Light>,
    environment: Option<Environment>,
    camera_seen: bool,
    world: bool,
}

/// Loads a pbrt-v4 file.
/// Longest message a scene file can make (a message quotes tokens of the file, and a
/// token can be 50 MB long).
const MAX_MESSAGE: usize = 300;

/// `message` cut to [`MAX_MESSAGE`] characters, saying how long it was.
fn cut_message(message: String) -> String {
    let n = message.chars().count();
    if n <= MAX_MESSAGE {
        return message;
    }
    let head: String = message.chars().take(MAX_MESSAGE).collect();
    format!("{head}... (cut; {n} characters)")
}

pub fn load(path: &Path) -> Result<Loaded, SceneError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SceneError {
        file: file.clone(),
        line: 0,
        message: format!("cannot read: {e}"),
    })?;
    parse(&text, &file, path.parent().unwrap_or(Path::new(".")))
}

/// Parses pbrt-v4 text; `dir` resolves relative file names.
pub fn parse(text: &str, file: &str, dir: &Path) -> Result<Loaded, SceneError> {
    let mut st = State {
        warnings: Vec::new(),
        camera_from_world: Mat4::IDENTITY,
        fov: 90.0,
        resolution: (1280, 720),
        spp: 16,
        max_depth: 5,
        filename: None,
        attrs: Attributes { ctm: Mat4::IDENTITY, material: 0, area_light: None },
        stack: Vec::new(),
        named: HashMap::new(),
        materials: vec![Material::diffuse(Rgb::splat(0.5))],
        prims: Vec::new(),
        objects: Vec::new(),
        lights: Vec::new(),
        environment: None,
        camera_seen: false,
        world: false,
    };
    let ctx = Ctx { file: file.to_string(), dir: dir.to_path_buf() };
    run(text, &ctx, &mut st, 0)?;
    if !st.world {
        return Err(ctx.err(text.lines().count().max(1), "no WorldBegin: the file describes no scene".into()));
    }
    if !st.camera_seen {
        st.warnings.push(format!("{file}: no Camera directive; using a 90-degree perspective camera at the origin"));
    }
    let camera = Camera { world_from_camera: st.camera_from_world.inverse(), fov: st.fov };
    let mut scene = Scene::new(
        camera,
        st.resolution,
        st.spp,
        st.max_depth,
        st.prims,
        st.objects,
        st.materials,
        st.lights,
        st.environment,
    );
    scene.filename = st.filename;
    Ok(Loaded { scene, warnings: st.warnings.into_iter().map(cut_message).collect() })
}

fn run(text: &str, ctx: &Ctx, st: &mut State, depth: usize) -> Result<(), SceneError> {
    let toks = tokenize(text, &ctx.file)?;
    let mut i = 0;
    while i < toks.len() {
        let Token { tok, line } = toks[i].clone();
        let Tok::Word(directive) = tok else {
            return Err(ctx.err(line, format!("expected a directive, found {}", describe(&toks[i].tok))));
        };
        i += 1;
        // Positional numbers.
        let mut nums = Vec::new();
        let bracketed = matches!(toks.get(i).map(|t| &t.tok), Some(Tok::Open))
            && matches!(directive.as_str(), "Transform" | "ConcatTransform");
        if bracketed {
            i += 1;
        }
        while let Some(Token { tok: Tok::Num(v), .. }) = toks.get(i) {
            nums.push(*v);
            i += 1;
        }
        if bracketed {
            match toks.get(i) {
                Some(Token { tok: Tok::Close, .. }) => i += 1,
                _ => return Err(ctx.err(line, format!("{directive}: missing ']'"))),
            }
        }
        // A type string for directives that take one.
        let mut kind = None;
        if takes_type(&directive) {
            match toks.get(i) {
                Some(Token { tok: Tok::Str(s), .. }) => {
                    kind = Some(s.clone());
                    i += 1;
                }
                _ => return Err(ctx.err(line, format!("{directive}: expected a quoted type name"))),
            }
        }
        let (params, next) = parse_params(&toks, i, ctx)?;
        i = next;
        directive_do(&directive, kind.as_deref(), &nums, &params, line, ctx, st, depth)?;
        for p in params.unused() {
            st.warnings.push(format!(
                "{}:{}: parameter \"{} {}\" of {directive} is not supported; ignored",
                ctx.file, p.line, p.ty, p.name
            ));
        }
    }
    Ok(())
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Word(w) => format!("'{w}'"),
        Tok::Str(s) => format!("string \"{s}\""),
        Tok::Num(n) => format!("number {n}"),
        Tok::Open => "'['".into(),
        Tok::Close => "']'".into(),
    }
}

fn takes_type(d: &str) -> bool {
    matches!(
        d,
        "Camera"
            | "Film"
            | "Sampler"
            | "Integrator"
            | "Shape"
            | "Material"
            | "LightSource"
            | "AreaLightSource"
            | "MakeNamedMaterial"
            | "NamedMaterial"
            | "Include"
            | "Import"
            | "PixelFilter"
            | "Accelerator"
            | "ColorSpace"
            | "Texture"
            | "ObjectBegin"
            | "ObjectInstance"
            | "MakeNamedMedium"
            | "MediumInterface"
            | "CoordinateSystem"
            | "CoordSysTransform"
            | "Attribute"
    )
}

fn parse_params(toks: &[Token], mut i: usize, ctx: &Ctx) -> Result<(ParamList, usize), SceneError> {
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

/// Metals pbrt-v4 names by spectrum, as (eta, k) at 650/550/450 nm.
fn named_metal(name: &str) -> Option<Fresnel> {
    let metal = name.strip_prefix("metal-")?.rsplit_once('-')?.0;
    match metal {
        "Au" | "Ag" | "Cu" | "Al" => Fresnel::preset(metal).ok(),
        "CuZn" => Fresnel::conductor(Rgb::new(0.44, 0.53, 1.09), Rgb::new(3.70, 2.77, 1.83)).ok(),
        _ => None,
    }
}

fn rgb_param(p: &ParamList, name: &str, ctx: &Ctx, st: &mut State) -> Result<Option<Rgb>, SceneError> {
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
        "blackbody" => {
            st.warnings.push(format!("{}:{}: blackbody '{name}' is approximated by white", ctx.file, param.line));
            Ok(Some(Rgb::ONE))
        }
        _ => Err(ctx.err(param.line, format!("parameter '{name}': expected \"rgb {name}\" [r g b]"))),
    }
}

fn make_material(kind: &str, p: &ParamList, line: usize, ctx: &Ctx, st: &mut State) -> Result<Material, SceneError> {
    match kind {
        "conductor" => {
            let spectral =
                |key: &str| p.get(key).and_then(|q| (q.ty == "spectrum").then(|| q.strs.first().cloned()).flatten());
            let fresnel = match (spectral("eta"), spectral("k")) {
                (Some(eta), Some(_k)) => match named_metal(&eta) {
                    Some(f) => f,
                    None => {
                        st.warnings.push(format!("{}:{line}: spectrum '{eta}' is not known; using metal-Cu", ctx.file));
                        Fresnel::preset("Cu").map_err(|e| ctx.err(line, e.to_string()))?
                    }
                },
                _ => {
                    let eta = rgb_param(p, "eta", ctx, st)?;
                    let k = rgb_param(p, "k", ctx, st)?;
                    match (eta, k) {
                        (Some(eta), Some(k)) => Fresnel::conductor(eta, k).map_err(|e| ctx.err(line, e.to_string()))?,
                        (None, None) => Fresnel::preset("Cu").map_err(|e| ctx.err(line, e.to_string()))?, // pbrt's default
                        _ => return Err(ctx.err(line, "conductor: give both eta and k".into())),
                    }
                }
            };
            let rough = p.float("roughness", 0.0, ctx)?;
            let u = p.float("uroughness", rough, ctx)?;
            let v = p.float("vroughness", rough, ctx)?;
            let remap = p.bool("remaproughness", true);
            let to_alpha = |r: f64| -> f32 { if remap { r.max(0.0).sqrt() as f32 } else { r as f32 } };
            let (mut ax, mut ay) = (to_alpha(u), to_alpha(v));
            if ax < 1e-3 || ay < 1e-3 {
                st.warnings.push(format!(
                    "{}:{line}: roughness below alpha 1e-3 (a mirror) is rendered at alpha 1e-3",
                    ctx.file
                ));
                ax = ax.max(1e-3);
                ay = ay.max(1e-3);
            }
            let mf = Microfacet::new(Distribution::Ggx, ax, ay).map_err(|e| ctx.err(line, e.to_string()))?;
            let model: ModelKind = match p.string("multibounce") {
                Some(s) => {
                    s.0.parse().map_err(|e: ParamError| ctx.err(p.line_of("multibounce").max(line), e.to_string()))?
                }
                None => ModelKind::default(),
            };
            let bounces = p.int("maxbounces", i64::from(DEFAULT_MAX_BOUNCES), ctx)?;
            let params = Params::new(mf, fresnel)
                .with_max_bounces(u32::try_from(bounces).unwrap_or(0))
                .map_err(|e| ctx.err(p.line_of("maxbounces"), e.to_string()))?;
            let c = Conductor::new(model, params, Options::default())
                .map_err(|e| ctx.err(p.line_of("multibounce").max(line), e.to_string()))?;
            Ok(Material::Conductor(c))
        }
        "diffuse" => Ok(Material::diffuse(rgb_param(p, "reflectance", ctx, st)?.unwrap_or(Rgb::splat(0.5)))),
        "dielectric" => {
            let eta = p.float("eta", 1.5, ctx)?;
            let r = p.float("roughness", 0.0, ctx)?.max(p.float("uroughness", 0.0, ctx)?).max(p.float(
                "vroughness",
                0.0,
                ctx,
            )?);
            let _ = p.bool("remaproughness", true);
            if r > 0.0 {
                st.warnings.push(format!("{}:{line}: rough dielectric is rendered smooth", ctx.file));
            }
            if !(eta > 0.0 && eta < 10.0) {
                return Err(ctx.err(line, format!("dielectric eta {eta}: expected a value in (0, 10)")));
            }
            Ok(Material::dielectric(eta as f32))
        }
        other => {
            st.warnings.push(format!("{}:{line}: material \"{other}\" is not supported; using diffuse 0.5", ctx.file));
            for q in &p.0 {
                q.used.set(true);
            }
            Ok(Material::diffuse(Rgb::splat(0.5)))
        }
    }
}

fn add_prim(st: &mut State, prim: Primitive) {
    let a = &st.attrs;
    st.prims.push(prim);
    st.objects.push(Object {
        material: a.material,
        emission: a.area_light.map(|l| l.0),
        two_sided: a.area_light.is_some_and(|l| l.1),
    });
}

#[allow(clippy::too_many_arguments)]
fn directive_do(
    d: &str,
    kind: Option<&str>,
    nums: &[f64],
    p: &ParamList,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
    depth: usize,
) -> Result<(), SceneError> {
    let need = |n: usize| -> Result<Vec<f32>, SceneError> {
        if nums.len() != n || nums.iter().any(|v| !v.is_finite()) {
            return Err(ctx.err(line, format!("{d} takes {n} numbers, found {}", nums.len())));
        }
        Ok(nums.iter().map(|v| *v as f32).collect())
    };
    let kind_s = kind.unwrap_or("");
    match d {
        "LookAt" => {
            let v = need(9)?;
            let (eye, at, up) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]), Vec3::new(v[6], v[7], v[8]));
            let dir = (at - eye).normalize();
            let right = up.normalize().cross(dir);
            if !(right.length() > 1e-6) || !dir.is_finite() {
                return Err(ctx.err(line, "LookAt: the up vector is parallel to the view direction".into()));
            }
            let right = right.normalize();
            let new_up = dir.cross(right);
            let world_from_camera =
                Mat4::from_cols(right.extend(0.0), new_up.extend(0.0), dir.extend(0.0), eye.extend(1.0));
            st.attrs.ctm *= world_from_camera.inverse();
        }
        "Identity" => st.attrs.ctm = Mat4::IDENTITY,
        "Translate" => {
            let v = need(3)?;
            st.attrs.ctm *= Mat4::from_translation(Vec3::new(v[0], v[1], v[2]));
        }
        "Scale" => {
            let v = need(3)?;
            st.attrs.ctm *= Mat4::from_scale(Vec3::new(v[0], v[1], v[2]));
        }
        "Rotate" => {
            let v = need(4)?;
            let axis = Vec3::new(v[1], v[2], v[3]);
            if !(axis.length() > 0.0) {
                return Err(ctx.err(line, "Rotate: the axis is zero".into()));
            }
            st.attrs.ctm *= Mat4::from_axis_angle(axis.normalize(), v[0].to_radians());
        }
        "Transform" | "ConcatTransform" => {
            let v = need(16)?;
            // pbrt lists the matrix column by column.
            let m = Mat4::from_cols_slice(&v);
            st.attrs.ctm = if d == "Transform" { m } else { st.attrs.ctm * m };
        }
        "Camera" => {
            if kind_s != "perspective" {
                st.warnings
                    .push(format!("{}:{line}: camera \"{kind_s}\" is not supported; using perspective", ctx.file));
            }
            st.fov = p.float("fov", 90.0, ctx)? as f32;
            if !(st.fov > 0.0 && st.fov < 180.0) {
                return Err(ctx.err(line, format!("Camera fov {}: expected degrees in (0, 180)", st.fov)));
            }
            st.camera_from_world = st.attrs.ctm;
            st.camera_seen = true;
        }
        "Film" => {
            let w = p.int("xresolution", 1280, ctx)?;
            let h = p.int("yresolution", 720, ctx)?;
            if !(1..=16_384).contains(&w) || !(1..=16_384).contains(&h) {
                return Err(ctx.err(line, format!("Film resolution {w}x{h}: expected sides in 1..=16384")));
            }
            st.resolution = (w as u32, h as u32);
            st.filename = p.string("filename").map(|s| s.0);
        }
        "Sampler" => {
            let n = p.int("pixelsamples", 16, ctx)?;
            if !(1..=1_000_000).contains(&n) {
                return Err(ctx.err(line, format!("pixelsamples {n}: expected 1..=1000000")));
            }
            st.spp = n as u32;
            if kind_s != "independent" {
                // Our passes draw independent random numbers whatever sampler is named.
                st.warnings
                    .push(format!("{}:{line}: sampler \"{kind_s}\" is rendered with independent samples", ctx.file));
            }
        }
        "Integrator" => {
            if kind_s != "path" && kind_s != "volpath" {
                st.warnings
                    .push(format!("{}:{line}: integrator \"{kind_s}\" is rendered with the path tracer", ctx.file));
            }
            let m = p.int("maxdepth", 5, ctx)?;
            if !(1..=1000).contains(&m) {
                return Err(ctx.err(line, format!("maxdepth {m}: expected 1..=1000")));
            }
            st.max_depth = m as u32;
        }
        "WorldBegin" => {
            st.world = true;
            st.attrs.ctm = Mat4::IDENTITY;
        }
        "AttributeBegin" | "TransformBegin" => st.stack.push(st.attrs.clone()),
        "AttributeEnd" | "TransformEnd" => {
            let Some(a) = st.stack.pop() else {
                return Err(ctx.err(line, format!("{d} without a matching begin")));
            };
            if d == "TransformEnd" {
                st.attrs.ctm = a.ctm;
            } else {
                st.attrs = a;
            }
        }
        "Material" => {
            let m = make_material(kind_s, p, line, ctx, st)?;
            st.materials.push(m);
            st.attrs.material = (st.materials.len() - 1) as u32;
        }
        "MakeNamedMaterial" => {
            let Some((ty, _)) = p.string("type") else {
                return Err(ctx.err(line, "MakeNamedMaterial needs \"string type\"".into()));
            };
            let m = make_material(&ty, p, line, ctx, st)?;
            st.materials.push(m);
            st.named.insert(kind_s.to_string(), (st.materials.len() - 1) as u32);
        }
        "NamedMaterial" => match st.named.get(kind_s) {
            Some(&m) => st.attrs.material = m,
            None => return Err(ctx.err(line, format!("NamedMaterial \"{kind_s}\" was never made"))),
        },
        "AreaLightSource" => {
            if kind_s != "diffuse" {
                st.warnings.push(format!("{}:{line}: area light \"{kind_s}\" is not supported; ignored", ctx.file));
                return Ok(());
            }
            let l = rgb_param(p, "L", ctx, st)?.unwrap_or(Rgb::ONE) * p.float("scale", 1.0, ctx)? as f32;
            st.attrs.area_light = Some((l, p.bool("twosided", false)));
        }
        "LightSource" => {
            let scale = p.float("scale", 1.0, ctx)? as f32;
            match kind_s {
                "point" => {
                    let i = rgb_param(p, "I", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
                    let from = p.vec3("from", ctx)?.unwrap_or(Vec3::ZERO);
                    st.lights.push(Light::Point { position: st.attrs.ctm.transform_point3(from), intensity: i });
                }
                "distant" => {
                    let l = rgb_param(p, "L", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
                    let from = p.vec3("from", ctx)?.unwrap_or(Vec3::ZERO);
                    let to = p.vec3("to", ctx)?.unwrap_or(Vec3::Z);
                    let dir = st.attrs.ctm.transform_vector3(from - to).normalize();
                    if !dir.is_finite() {
                        return Err(ctx.err(line, "distant light: 'from' and 'to' coincide".into()));
                    }
                    st.lights.push(Light::Distant { to_light: dir, radiance: l });
                }
                "infinite" => {
                    if let Some((name, fline)) = p.string("filename") {
                        let path = ctx.dir.join(&name);
                        let img = image_io::read(&path).map_err(|e| ctx.err(fline, e))?;
                        if img.width == img.height {
                            st.warnings.push(format!(
                                "{}:{fline}: '{name}' is square (pbrt-v4's equal-area layout?); it is read as latitude-longitude",
                                ctx.file
                            ));
                        }
                        st.environment = Some(Environment::Image {
                            width: img.width,
                            height: img.height,
                            texels: img.pixels,
                            scale: Rgb::splat(scale),
                        });
                    } else {
                        let l = rgb_param(p, "L", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
                        st.environment = Some(Environment::Constant(l));
                    }
                }
                other => st.warnings.push(format!("{}:{line}: light \"{other}\" is not supported; ignored", ctx.file)),
            }
        }
        "Shape" => shape(kind_s, p, line, ctx, st)?,
        "Include" | "Import" => {
            if depth > 16 {
                return Err(ctx.err(line, "Include nested more than 16 deep".into()));
            }
            let path = ctx.dir.join(kind_s);
            let text = std::fs::read_to_string(&path)
                .map_err(|e| ctx.err(line, format!("cannot read '{}': {e}", path.display())))?;
            let sub =
                Ctx { file: path.display().to_string(), dir: path.parent().unwrap_or(Path::new(".")).to_path_buf() };
            run(&text, &sub, st, depth + 1)?;
        }
        "WorldEnd" => {}
        _ => {
            st.warnings.push(format!("{}:{line}: directive {d} is not supported; ignored", ctx.file));
            for q in &p.0 {
                q.used.set(true);
            }
        }
    }
    Ok(())
}

fn shape(kind: &str, p: &ParamList, line: usize, ctx: &Ctx, st: &mut State) -> Result<(), SceneError> {
    let ctm = st.attrs.ctm;
    match kind {
        "sphere" => {
            let r = p.float("radius", 1.0, ctx)? as f32;
            if !(r > 0.0) {
                return Err(ctx.err(line, format!("sphere radius {r}: expected a positive number")));
            }
            let scales =
                [ctm.x_axis.truncate().length(), ctm.y_axis.truncate().length(), ctm.z_axis.truncate().length()];
            if (scales[0] - scales[1]).abs() > 1e-4 * scales[0] || (scales[0] - scales[2]).abs() > 1e-4 * scales[0] {
                st.warnings.push(format!("{}:{line}: sphere under a non-uniform scale is rendered round", ctx.file));
            }
            add_prim(st, Primitive::Sphere { center: ctm.transform_point3(Vec3::ZERO), radius: r * scales[0] });
        }
        "trianglemesh" => {
            let Some((pos, pline)) = p.floats("P") else {
                return Err(ctx.err(line, "trianglemesh needs \"point3 P\"".into()));
            };
            let pos = pos.to_vec();
            let indices: Vec<f64> = match p.floats("indices") {
                Some((i, _)) => i.to_vec(),
                None if pos.len() == 9 => vec![0.0, 1.0, 2.0],
                None => return Err(ctx.err(line, "trianglemesh needs \"integer indices\"".into())),
            };
            let normals = p.floats("N").map(|(n, _)| n.to_vec());
            mesh(&pos, &indices, normals.as_deref(), pline, ctx, st)?;
        }
        "plymesh" => {
            let Some((name, fline)) = p.string("filename") else {
                return Err(ctx.err(line, "plymesh needs \"string filename\"".into()));
            };
            let path = ctx.dir.join(&name);
            let (pos, indices, normals) =
                read_ply(&path).map_err(|e| ctx.err(fline, format!("{}: {e}", path.display())))?;
            mesh(&pos, &indices, normals.as_deref(), fline, ctx, st)?;
        }
        other => {
            st.warnings.push(format!("{}:{line}: shape \"{other}\" is not supported; ignored", ctx.file));
            for q in &p.0 {
                q.used.set(true);
            }
        }
    }
    Ok(())
}

fn mesh(
    pos: &[f64],
    indices: &[f64],
    normals: Option<&[f64]>,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
) -> Result<(), SceneError> {
    if !pos.len().is_multiple_of(3) || pos.iter().any(|v| !v.is_finite()) {
        return Err(ctx.err(line, "mesh positions must be finite x y z triples".into()));
    }
    if !indices.len().is_multiple_of(3) {
        return Err(ctx.err(line, format!("mesh indices: {} is not a multiple of 3", indices.len())));
    }
    let n = pos.len() / 3;
    if let Some(nr) = normals
        && nr.len() != pos.len()
    {
        return Err(ctx.err(line, "mesh normals: one per vertex expected".into()));
    }
    let ctm = st.attrs.ctm;
    let normal_m = ctm.inverse().transpose();
    let vertex =
        |i: usize| ctm.transform_point3(Vec3::new(pos[3 * i] as f32, pos[3 * i + 1] as f32, pos[3 * i + 2] as f32));
    let normal = |nr: &[f64], i: usize| {
        normal_m.transform_vector3(Vec3::new(nr[3 * i] as f32, nr[3 * i + 1] as f32, nr[3 * i + 2] as f32)).normalize()
    };
    for t in indices.chunks(3) {
        let mut idx = [0usize; 3];
        for (k, v) in t.iter().enumerate() {
            if !(v.fract() == 0.0 && *v >= 0.0 && (*v as usize) < n) {
                return Err(ctx.err(line, format!("mesh index {v} is out of range: {n} vertices")));
            }
            idx[k] = *v as usize;
        }
        let p = [vertex(idx[0]), vertex(idx[1]), vertex(idx[2])];
        if (p[1] - p[0]).cross(p[2] - p[0]).length_squared() == 0.0 {
            continue; // degenerate
        }
        let nn = normals.map(|nr| [normal(nr, idx[0]), normal(nr, idx[1]), normal(nr, idx[2])]);
        add_prim(st, Primitive::Triangle { p, n: nn });
    }
    Ok(())
}

type PlyData = (Vec<f64>, Vec<f64>, Option<Vec<f64>>);
/// A PLY property: name, scalar type, and for lists (count type, item type).
type PlyProperty = (String, String, Option<(String, String)>);
/// A PLY element: name, count, properties.
type PlyElement = (String, usize, Vec<PlyProperty>);

/// Reads an ASCII or binary little-endian PLY: vertex x, y, z (nx, ny, nz optional) and
/// faces with `vertex_indices` (triangles and quads).
pub fn read_ply(path: &Path) -> Result<PlyData, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or("no end_header")? + 11;
    let header = String::from_utf8_lossy(&bytes[..end]);
    let mut format = "";
    let mut elements: Vec<PlyElement> = Vec::new();
    for l in header.lines() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, ..] => {
                format = if *f == "ascii" {
                    "ascii"
                } else if *f == "binary_little_endian" {
                    "le"
                } else {
                    "?"
                }
            }
            ["element", name, count] => {
                elements.push((name.to_string(), count.parse().map_err(|_| "bad element count")?, vec![]))
            }
            ["property", "list", ct, it, name] => elements.last_mut().ok_or("property before element")?.2.push((
                name.to_string(),
                String::new(),
                Some((ct.to_string(), it.to_string())),
            )),
            ["property", ty, name] => {
                elements.last_mut().ok_or("property before element")?.2.push((name.to_string(), ty.to_string(), None))
            }
            _ => {}
        }
    }
    if format == "?" || format.is_empty() {
        return Err("only ascii and binary_little_endian PLY files are supported".into());
    }
    let size = |t: &str| -> Result<usize, String> {
        Ok(match t {
            "char" | "uchar" | "int8" | "uint8" => 1,
            "short" | "ushort" | "int16" | "uint16" => 2,
            "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
            "double" | "float64" => 8,
            _ => return Err(format!("unknown PLY type '{t}'")),
        })
    };
    let mut ascii = String::from_utf8_lossy(&bytes[end..])
        .into_owned()
        .split_whitespace()
        .map(str::to_string)
        .collect::<Vec<_>>()
        .into_iter();
    let mut off = end;
    let mut read = |t: &str| -> Result<f64, String> {
        if format == "ascii" {
            return ascii.next().ok_or("truncated")?.parse::<f64>().map_err(|_| "bad number".to_string());
        }
        let n = size(t)?;
        let b = bytes.get(off..off + n).ok_or("truncated")?;
        off += n;
        Ok(match t {
            "char" | "int8" => b[0] as i8 as f64,
            "uchar" | "uint8" => b[0] as f64,
            "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
            "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
            "int" | "int32" => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            "uint" | "uint32" => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            "float" | "float32" => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        })
    };
    let (mut pos, mut idx, mut nrm) = (Vec::new(), Vec::new(), Vec::new());
    for (name, count, props) in &elements {
        if *count > 50_000_000 {
            return Err(format!("{count} {name} elements is implausible"));
        }
        for _ in 0..*count {
            let mut face = Vec::new();
            let mut v = [0.0f64; 6];
            for (pname, ty, list) in props {
                if let Some((ct, it)) = list {
                    let k = read(ct)? as usize;
                    if k > 64 {
                        return Err(format!("a face with {k} vertices"));
                    }
                    for _ in 0..k {
                        face.push(read(it)?);
                    }
                } else {
                    let x = read(ty)?;
                    if let Some(slot) = ["x", "y", "z", "nx", "ny", "nz"].iter().position(|n| n == pname) {
                        v[slot] = x;
                    }
                }
            }
            if name == "vertex" {
                pos.extend_from_slice(&v[..3]);
                if props.iter().any(|p| p.0 == "nx") {
                    nrm.extend_from_slice(&v[3..]);
                }
            } else if name == "face" {
                for k in 1..face.len().saturating_sub(1) {
                    idx.extend_from_slice(&[face[0], face[k], face[k + 1]]);
                }
            }
        }
    }
    let normals = (!nrm.is_empty()).then_some(nrm);
    Ok((pos, idx, normals))
}

/// Fuzz body for the scene parser: any bytes must give a scene or an error with a line,
/// never a panic. Included files and meshes resolve in a folder that does not exist.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = parse(&text, "fuzz.pbrt", Path::new("/nonexistent-multibounce-fuzz")) {
        let _ = e.to_string();
    }
}
