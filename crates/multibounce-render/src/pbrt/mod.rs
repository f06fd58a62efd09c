//! pbrt-v4 scene files: the subset a conductor study needs, with the file and line of every
//! error and warning.
//!
//! Written here instead of using the `pbrt4` crate because every diagnostic must carry its
//! line and unsupported directives must warn rather than fail or pass silently; a tokenizer
//! that keeps line numbers and a directive table are short.
//!
//! Every directive and parameter type of pbrt-v4's format parses (`Texture` with its
//! three names, `MediumInterface` with one or two, `ActiveTransform` with its word). What
//! is rendered, approximated or ignored is listed in the README's table; everything not
//! rendered as pbrt-v4 would warns with its line (`render --list-unsupported`).
//! Textures ([`crate::texture`]) are evaluated per point on a diffuse `reflectance` and
//! on a conductor's or rough dielectric's roughness (the model built at each hit);
//! elsewhere (lights, a compensation model's roughness) a texture stands for one value:
//! exact for a `constant`, its mean otherwise. Spectra become values at 650/550/450 nm (`params::named_spectrum`,
//! `sampled_spectrum`, `blackbody_rgb`). `ObjectInstance` places the definition (stored
//! once, as a prototype with its own BVH) by the instance transform applied after the
//! definition's; a definition with emitters is copied instead.

mod build;
mod directives;
mod lexer;
mod params;
mod ply;

use lexer::{Tok, Token, describe, tokenize};
use params::{is_declaration, parse_params, type_strings};

use crate::filter::{Filter, FilterKind};
use crate::geometry::Primitive;
use crate::sampler::PixelSampler;
use crate::scene::{Camera, Environment, Light, Material, Object, Scene};
use glam::Mat4;
use multibounce::Rgb;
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
        // Line 0: the file as a whole (it cannot be read, say).
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

/// A loaded scene and the warnings about what it skipped.
#[derive(Debug)]
pub struct Loaded {
    pub scene: Scene,
    pub warnings: Vec<String>,
    /// How many conductors and rough dielectrics name no `"string multibounce"` and render
    /// with multiple scattering (`cui2023`, `heitz2016`) where pbrt-v4 renders single
    /// scattering.
    pub default_model_materials: usize,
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
    /// An `AreaLightSource`'s radiance, two-sidedness and spectrum (where the file gave
    /// one RGB only stands in for).
    area_light: Option<(Rgb, bool, Option<std::sync::Arc<crate::spectral::Spectrum>>)>,
    /// `ReverseOrientation`: one-sided emitters light the side opposite their normal.
    reverse: bool,
}

/// A `Texture`: its tree, evaluated per point by a diffuse reflectance, and one value
/// standing for it where a parameter takes a single value (exact for `constant`, the mean
/// for the rest: roughness, lights).
#[derive(Clone, Debug)]
struct TextureValue {
    value: Rgb,
    /// Whether `value` is the texture itself (a constant) rather than its mean.
    exact: bool,
    /// The texture, evaluated per point where a material takes it (diffuse reflectance).
    tex: std::sync::Arc<crate::texture::Texture>,
}

/// An `ObjectBegin` definition: its primitives and objects, in world space of the
/// definition's transforms.
#[derive(Clone, Default)]
struct ObjectDef {
    prims: Vec<Primitive>,
    objects: Vec<Object>,
    uvs: Vec<Option<[glam::Vec2; 3]>>,
}

struct State {
    warnings: Vec<String>,
    camera_from_world: Mat4,
    fov: f32,
    resolution: (u32, u32),
    spp: u32,
    max_depth: u32,
    filename: Option<String>,
    filter: FilterKind,
    sampler: PixelSampler,
    /// Conductors and rough dielectrics that name no `"string multibounce"` (rendered with
    /// multiple scattering).
    default_model_materials: usize,
    textures: HashMap<String, TextureValue>,
    /// Named coordinate systems (`CoordinateSystem`), and "camera".
    coordinate_systems: HashMap<String, Mat4>,
    /// `ActiveTransform EndTime`: transforms apply to the end time only, which this
    /// renderer (no motion blur) ignores.
    end_time_only: bool,
    /// Instances defined so far, and the one being defined.
    object_defs: HashMap<String, ObjectDef>,
    defining: Option<(String, ObjectDef)>,
    /// Instanced definitions: their primitives (once each), objects and uvs, the
    /// `(first, len)` of each in those lists, a definition's prototype by name, and the
    /// instances (prototype, world from object).
    proto_prims: Vec<Primitive>,
    proto_objects: Vec<Object>,
    proto_uvs: Vec<Option<[glam::Vec2; 3]>>,
    prototypes: Vec<(u32, u32)>,
    prototype_of: HashMap<String, u32>,
    instances: Vec<(u32, Mat4)>,
    /// Features already warned about once (media, motion).
    warned: std::collections::HashSet<&'static str>,
    attrs: Attributes,
    stack: Vec<Attributes>,
    named: HashMap<String, u32>,
    materials: Vec<Material>,
    prims: Vec<Primitive>,
    objects: Vec<Object>,
    /// Per-primitive surface coordinates (triangles of meshes with `uv`).
    uvs: Vec<Option<[glam::Vec2; 3]>>,
    /// Per-primitive orientation of spheres that are turned (world from object, unit
    /// scale).
    sphere_frames: Vec<Option<glam::Mat3>>,
    lights: Vec<Light>,
    environment: Option<Environment>,
    /// What the file gave spectrally (by material and light index, the environment, the
    /// film's imaging ratio).
    spectra: crate::spectral::scene::SceneSpectra,
    /// The spectra of the material being made, for [`SceneSpectra::materials`].
    material_spectra: crate::spectral::scene::MaterialSpectra,
    /// The film's ISO and the camera's exposure time (shutter close minus open): pbrt-v4's
    /// imaging ratio is their product over 100.
    iso: f32,
    exposure_time: f32,
    camera_seen: bool,
    world: bool,
}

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

/// Loads a pbrt-v4 file.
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
        // pbrt-v4's defaults: a gaussian filter and the zsobol sampler.
        filter: FilterKind::with_defaults("gaussian").map_err(|e| SceneError {
            file: file.into(),
            line: 0,
            message: e,
        })?,
        sampler: PixelSampler::Sobol,
        default_model_materials: 0,
        textures: HashMap::new(),
        coordinate_systems: HashMap::new(),
        end_time_only: false,
        object_defs: HashMap::new(),
        proto_prims: Vec::new(),
        proto_objects: Vec::new(),
        proto_uvs: Vec::new(),
        prototypes: Vec::new(),
        prototype_of: HashMap::new(),
        instances: Vec::new(),
        defining: None,
        warned: std::collections::HashSet::new(),
        attrs: Attributes { ctm: Mat4::IDENTITY, material: 0, area_light: None, reverse: false },
        stack: Vec::new(),
        named: HashMap::new(),
        materials: vec![Material::diffuse(Rgb::splat(0.5))],
        prims: Vec::new(),
        objects: Vec::new(),
        uvs: Vec::new(),
        sphere_frames: Vec::new(),
        lights: Vec::new(),
        environment: None,
        spectra: crate::spectral::scene::SceneSpectra::default(),
        material_spectra: crate::spectral::scene::MaterialSpectra::default(),
        iso: 100.0,
        exposure_time: 1.0,
        camera_seen: false,
        world: false,
    };
    let ctx = Ctx { file: file.to_string(), dir: dir.to_path_buf() };
    run(text, &ctx, &mut st, 0)?;
    if !st.world {
        return Err(ctx.err(text.lines().count().max(1), "no WorldBegin: the file describes no scene".into()));
    }
    if !st.stack.is_empty() {
        st.warnings
            .push(format!("{file}: {} AttributeBegin without AttributeEnd at the end of the file", st.stack.len()));
    }
    if !st.camera_seen {
        st.warnings.push(format!("{file}: no Camera directive; using a 90-degree perspective camera at the origin"));
    }
    let camera = Camera::new(st.camera_from_world.inverse(), st.fov);
    // Instanced prototypes follow the scene's own primitives.
    let flat = st.prims.len() as u32;
    st.prims.append(&mut st.proto_prims);
    st.objects.append(&mut st.proto_objects);
    st.uvs.resize(flat as usize, None);
    st.uvs.append(&mut st.proto_uvs);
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
    if !st.instances.is_empty() {
        let prototypes: Vec<(u32, u32)> = st.prototypes.iter().map(|&(first, len)| (flat + first, len)).collect();
        let instances = st
            .instances
            .iter()
            .map(|&(prototype, m)| crate::scene::Instance {
                prototype,
                world_from_object: m,
                object_from_world: m.inverse(),
            })
            .collect();
        scene.set_instances(&prototypes, instances);
    }
    scene.filename = st.filename;
    scene.sphere_frames = st.sphere_frames;
    st.spectra.film.imaging_ratio = st.iso / 100.0 * st.exposure_time;
    scene.spectra = st.spectra;
    if st.uvs.iter().any(Option::is_some) {
        scene.uvs = st.uvs;
    }
    scene.filter = Filter::new(st.filter).map_err(|e| SceneError { file: file.into(), line: 0, message: e })?;
    scene.sampler = st.sampler;
    if scene.lights.is_empty() {
        st.warnings.push(format!("{file}: no supported light: the image will be black"));
    }
    Ok(Loaded {
        scene,
        warnings: st.warnings.into_iter().map(cut_message).collect(),
        default_model_materials: st.default_model_materials,
    })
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
        // The quoted names a directive takes before its parameters: a type (`Shape
        // "sphere"`), or more (`Texture "name" "spectrum" "imagemap"`, `MediumInterface
        // "inside" "outside"` with the second optional).
        let (required, optional) = type_strings(&directive);
        let mut names: Vec<String> = Vec::new();
        while names.len() < required + optional {
            match toks.get(i) {
                Some(Token { tok: Tok::Str(s), .. }) if names.len() < required || !is_declaration(s) => {
                    names.push(s.clone());
                    i += 1;
                }
                _ if names.len() < required => {
                    return Err(ctx.err(line, format!("{directive}: expected {required} quoted name(s)")));
                }
                _ => break,
            }
        }
        // `ActiveTransform StartTime | EndTime | All` takes a bare word.
        if directive == "ActiveTransform" {
            match toks.get(i) {
                Some(Token { tok: Tok::Word(w), .. }) => {
                    names.push(w.clone());
                    i += 1;
                }
                _ => return Err(ctx.err(line, "ActiveTransform: expected StartTime, EndTime or All".into())),
            }
        }
        let (params, next) = parse_params(&toks, i, ctx)?;
        i = next;
        let call = directives::Call { name: &directive, names: &names, nums: &nums, p: &params, line, ctx, depth };
        directives::directive(&call, st)?;
        for p in params.unused() {
            st.warnings.push(format!(
                "{}:{}: parameter \"{} {}\" of {directive} is not supported; ignored",
                ctx.file, p.line, p.ty, p.name
            ));
        }
    }
    Ok(())
}

/// Fuzz body for the scene parser: any bytes must give a scene or an error with a line,
/// never a panic. Included files and meshes resolve in a folder that does not exist.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = parse(&text, "fuzz.pbrt", Path::new("/nonexistent-multibounce-fuzz")) {
        let _ = e.to_string();
    }
}
