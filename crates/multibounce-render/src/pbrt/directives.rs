//! The pbrt-v4 directives, one function each (as pbrt-v4's parser target has one method
//! per directive): [`directive`] dispatches by name.

use super::build::{make_material, shape, transform_prim, warn_once};
use super::params::{ParamList, rgb_param, spectrum_source, texture_value};
use super::{Ctx, ObjectDef, SceneError, State, run};
use crate::envmap::{EnvMap, Layout};
use crate::filter::{Filter, FilterKind};
use crate::geometry::Primitive;
use crate::image_io;
use crate::sampler::PixelSampler;
use crate::scene::{Environment, Light};
use glam::{Mat3, Mat4, Vec2, Vec3};
use multibounce::Rgb;
use std::path::Path;

/// One directive as the parser read it: its name, the quoted names and the numbers that
/// follow it, its parameter list, and where it stands.
pub(super) struct Call<'a> {
    pub name: &'a str,
    pub names: &'a [String],
    pub nums: &'a [f64],
    pub p: &'a ParamList,
    pub line: usize,
    pub ctx: &'a Ctx,
    /// Include depth.
    pub depth: usize,
}

impl Call<'_> {
    /// The first quoted name (a shape's or light's kind, a named object...), or "".
    fn kind(&self) -> &str {
        self.names.first().map_or("", String::as_str)
    }

    /// Exactly `n` finite numbers.
    fn need(&self, n: usize) -> Result<Vec<f32>, SceneError> {
        if self.nums.len() != n || self.nums.iter().any(|v| !v.is_finite()) {
            return Err(self.err(format!("{} takes {n} numbers, found {}", self.name, self.nums.len())));
        }
        Ok(self.nums.iter().map(|v| *v as f32).collect())
    }

    /// An error at this directive's line.
    fn err(&self, message: String) -> SceneError {
        self.ctx.err(self.line, message)
    }

    /// A warning at this directive's line.
    fn warn(&self, st: &mut State, message: &str) {
        st.warnings.push(format!("{}:{}: {message}", self.ctx.file, self.line));
    }

    /// Marks every parameter as read (a directive that is ignored whole).
    fn ignore_params(&self) {
        for q in &self.p.0 {
            q.used.set(true);
        }
    }
}

/// Carries out one directive.
pub(super) fn directive(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let transform =
        matches!(c.name, "Translate" | "Scale" | "Rotate" | "Transform" | "ConcatTransform" | "LookAt" | "Identity");
    if transform && st.end_time_only {
        // Motion blur is not rendered: the end-time transform is dropped.
        return Ok(());
    }
    match c.name {
        "LookAt" => look_at(c, st),
        "Identity" | "Translate" | "Scale" | "Rotate" | "Transform" | "ConcatTransform" => transform_directive(c, st),
        "Camera" => camera(c, st),
        "Film" => film(c, st),
        "Sampler" => sampler(c, st),
        "Integrator" => integrator(c, st),
        "PixelFilter" => pixel_filter(c, st),
        "WorldBegin" | "AttributeBegin" | "TransformBegin" | "AttributeEnd" | "TransformEnd" => scope(c, st),
        "Material" | "MakeNamedMaterial" | "NamedMaterial" => material(c, st),
        "AreaLightSource" => area_light(c, st),
        "LightSource" => light_source(c, st),
        "Shape" => shape(c.kind(), c.p, c.line, c.ctx, st),
        "Texture" => texture(c, st),
        "ReverseOrientation" => {
            st.attrs.reverse = !st.attrs.reverse;
            Ok(())
        }
        "CoordinateSystem" | "CoordSysTransform" => coordinate_system(c, st),
        "ActiveTransform" | "TransformTimes" => motion(c, st),
        "ObjectBegin" | "ObjectEnd" => object_definition(c, st),
        "ObjectInstance" => object_instance(c, st),
        "Include" | "Import" => include(c, st),
        "WorldEnd" => Ok(()),
        _ => unsupported(c, st),
    }
}

fn look_at(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let v = c.need(9)?;
    let (eye, at, up) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]), Vec3::new(v[6], v[7], v[8]));
    let dir = (at - eye).normalize();
    let right = up.normalize().cross(dir);
    if !(right.length() > 1e-6) || !dir.is_finite() {
        return Err(c.err("LookAt: the up vector is parallel to the view direction".into()));
    }
    let right = right.normalize();
    let new_up = dir.cross(right);
    let world_from_camera = Mat4::from_cols(right.extend(0.0), new_up.extend(0.0), dir.extend(0.0), eye.extend(1.0));
    st.attrs.ctm *= world_from_camera.inverse();
    Ok(())
}

/// `Identity`, `Translate`, `Scale`, `Rotate`, `Transform`, `ConcatTransform`.
fn transform_directive(c: &Call, st: &mut State) -> Result<(), SceneError> {
    match c.name {
        "Identity" => st.attrs.ctm = Mat4::IDENTITY,
        "Translate" => {
            let v = c.need(3)?;
            st.attrs.ctm *= Mat4::from_translation(Vec3::new(v[0], v[1], v[2]));
        }
        "Scale" => {
            let v = c.need(3)?;
            st.attrs.ctm *= Mat4::from_scale(Vec3::new(v[0], v[1], v[2]));
        }
        "Rotate" => {
            let v = c.need(4)?;
            let axis = Vec3::new(v[1], v[2], v[3]);
            if !(axis.length() > 0.0) {
                return Err(c.err("Rotate: the axis is zero".into()));
            }
            st.attrs.ctm *= Mat4::from_axis_angle(axis.normalize(), v[0].to_radians());
        }
        _ => {
            let v = c.need(16)?;
            // pbrt lists the matrix column by column.
            let m = Mat4::from_cols_slice(&v);
            st.attrs.ctm = if c.name == "Transform" { m } else { st.attrs.ctm * m };
        }
    }
    Ok(())
}

fn camera(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    if kind != "perspective" {
        c.warn(st, &format!("camera \"{kind}\" is not supported; using perspective"));
    }
    st.fov = c.p.float("fov", 90.0, c.ctx)? as f32;
    if !(st.fov > 0.0 && st.fov < 180.0) {
        return Err(c.err(format!("Camera fov {}: expected degrees in (0, 180)", st.fov)));
    }
    let (open, close) = (c.p.float("shutteropen", 0.0, c.ctx)?, c.p.float("shutterclose", 1.0, c.ctx)?);
    if !(close > open && (close - open).is_finite()) {
        return Err(c.err(format!("Camera shutteropen {open}, shutterclose {close}: expected open < close")));
    }
    st.exposure_time = (close - open) as f32;
    st.camera_from_world = st.attrs.ctm;
    st.camera_seen = true;
    Ok(())
}

fn film(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let w = c.p.int("xresolution", 1280, c.ctx)?;
    let h = c.p.int("yresolution", 720, c.ctx)?;
    if !(1..=16_384).contains(&w) || !(1..=16_384).contains(&h) {
        return Err(c.err(format!("Film resolution {w}x{h}: expected sides in 1..=16384")));
    }
    st.resolution = (w as u32, h as u32);
    st.filename = c.p.string("filename").map(|s| s.0);
    // pbrt-v4's imaging ratio: the exposure time (the camera's shutter, 1 by default)
    // times ISO / 100.
    let iso = c.p.float("iso", 100.0, c.ctx)?;
    if !(iso > 0.0 && iso.is_finite()) {
        return Err(c.err(format!("Film iso {iso}: expected a positive value")));
    }
    st.iso = iso as f32;
    Ok(())
}

fn sampler(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let n = c.p.int("pixelsamples", 16, c.ctx)?;
    if !(1..=1_000_000).contains(&n) {
        return Err(c.err(format!("pixelsamples {n}: expected 1..=1000000")));
    }
    st.spp = n as u32;
    st.sampler = match c.kind() {
        "independent" => PixelSampler::Independent,
        "sobol" => PixelSampler::Sobol,
        kind @ ("zsobol" | "paddedsobol" | "halton" | "pmj02bn" | "stratified") => {
            c.warn(st, &format!("sampler \"{kind}\" is rendered with shuffled, scrambled Sobol' points (sobol)"));
            PixelSampler::Sobol
        }
        other => {
            c.warn(st, &format!("sampler \"{other}\" is not known; using sobol"));
            PixelSampler::Sobol
        }
    };
    Ok(())
}

fn integrator(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    if kind != "path" && kind != "volpath" {
        c.warn(st, &format!("integrator \"{kind}\" is rendered with the path tracer"));
    }
    let m = c.p.int("maxdepth", 5, c.ctx)?;
    if !(0..=1000).contains(&m) {
        return Err(c.err(format!("maxdepth {m}: expected 0..=1000")));
    }
    st.max_depth = m as u32;
    Ok(())
}

fn pixel_filter(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let (p, ctx, kind) = (c.p, c.ctx, c.kind());
    let Ok(base) = FilterKind::with_defaults(kind) else {
        c.warn(st, &format!("pixel filter \"{kind}\" is not supported ({}); using gaussian", FilterKind::NAMES));
        c.ignore_params();
        st.filter = FilterKind::with_defaults("gaussian").map_err(|e| c.err(e))?;
        return Ok(());
    };
    let r = base.radius();
    let radius = Vec2::new(p.float("xradius", r.x.into(), ctx)? as f32, p.float("yradius", r.y.into(), ctx)? as f32);
    let filter = match base.with_radius(radius) {
        FilterKind::Gaussian { radius, sigma } => {
            FilterKind::Gaussian { radius, sigma: p.float("sigma", sigma.into(), ctx)? as f32 }
        }
        FilterKind::Mitchell { radius, b, c: cc } => FilterKind::Mitchell {
            radius,
            b: p.float("B", b.into(), ctx)? as f32,
            c: p.float("C", cc.into(), ctx)? as f32,
        },
        k => k,
    };
    Filter::new(filter).map_err(|e| c.err(e))?;
    st.filter = filter;
    Ok(())
}

/// `WorldBegin` and the attribute and transform scopes.
fn scope(c: &Call, st: &mut State) -> Result<(), SceneError> {
    match c.name {
        "WorldBegin" => {
            st.world = true;
            st.attrs.ctm = Mat4::IDENTITY;
        }
        "AttributeBegin" | "TransformBegin" => st.stack.push(st.attrs.clone()),
        _ => {
            let Some(a) = st.stack.pop() else {
                return Err(c.err(format!("{} without a matching begin", c.name)));
            };
            if c.name == "TransformEnd" {
                st.attrs.ctm = a.ctm;
            } else {
                st.attrs = a;
            }
        }
    }
    Ok(())
}

/// `Material`, `MakeNamedMaterial` and `NamedMaterial`.
fn material(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    match c.name {
        "Material" => {
            let m = make_material(kind, c.p, c.line, c.ctx, st)?;
            st.attrs.material = push_material(st, m);
        }
        "MakeNamedMaterial" => {
            let Some((ty, _)) = c.p.string("type") else {
                return Err(c.err("MakeNamedMaterial needs \"string type\"".into()));
            };
            let m = make_material(&ty, c.p, c.line, c.ctx, st)?;
            let index = push_material(st, m);
            st.named.insert(kind.to_string(), index);
        }
        _ => match st.named.get(kind) {
            Some(&m) => st.attrs.material = m,
            None => return Err(c.err(format!("NamedMaterial \"{kind}\" was never made"))),
        },
    }
    Ok(())
}

/// Adds a material made by `make_material`, with the spectra it recorded; its index.
fn push_material(st: &mut State, m: crate::scene::Material) -> u32 {
    st.materials.push(m);
    let index = st.materials.len() - 1;
    st.spectra.materials.resize(index, Default::default());
    st.spectra.materials.push(std::mem::take(&mut st.material_spectra));
    index as u32
}

/// A light's spectrum where the file gave one RGB only stands in for (at luminance 1,
/// times `scale`: pbrt-v4 divides every light's spectrum by its luminance).
fn light_spectrum(c: &Call, name: &str, scale: f32) -> Option<crate::spectral::Spectrum> {
    spectrum_source(c.p, name, c.ctx).map(|s| s.normalised().times(scale))
}

fn area_light(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    if kind != "diffuse" {
        c.warn(st, &format!("area light \"{kind}\" is not supported; ignored"));
        return Ok(());
    }
    let scale = c.p.float("scale", 1.0, c.ctx)? as f32;
    let l = rgb_param(c.p, "L", c.ctx, st)?.unwrap_or(Rgb::ONE) * scale;
    let spectrum = light_spectrum(c, "L", scale).map(std::sync::Arc::new);
    st.attrs.area_light = Some((l, c.p.bool("twosided", false), spectrum));
    Ok(())
}

fn light_source(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let (p, ctx) = (c.p, c.ctx);
    let scale = p.float("scale", 1.0, ctx)? as f32;
    match c.kind() {
        "point" => {
            let i = rgb_param(p, "I", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
            let from = p.vec3("from", ctx)?.unwrap_or(Vec3::ZERO);
            st.lights.push(Light::Point { position: st.attrs.ctm.transform_point3(from), intensity: i });
            push_light_spectrum(st, light_spectrum(c, "I", scale));
        }
        "spot" => spot_light(c, scale, st)?,
        "distant" => {
            let l = rgb_param(p, "L", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
            let from = p.vec3("from", ctx)?.unwrap_or(Vec3::ZERO);
            let to = p.vec3("to", ctx)?.unwrap_or(Vec3::Z);
            let dir = st.attrs.ctm.transform_vector3(from - to).normalize();
            if !dir.is_finite() {
                return Err(c.err("distant light: 'from' and 'to' coincide".into()));
            }
            st.lights.push(Light::Distant { to_light: dir, radiance: l });
            push_light_spectrum(st, light_spectrum(c, "L", scale));
        }
        "infinite" => infinite_light(c, scale, st)?,
        other => c.warn(st, &format!("light \"{other}\" is not supported; ignored")),
    }
    Ok(())
}

fn spot_light(c: &Call, scale: f32, st: &mut State) -> Result<(), SceneError> {
    let (p, ctx) = (c.p, c.ctx);
    let i = rgb_param(p, "I", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
    let from = p.vec3("from", ctx)?.unwrap_or(Vec3::ZERO);
    let to = p.vec3("to", ctx)?.unwrap_or(Vec3::Z);
    let cone = p.float("coneangle", 30.0, ctx)?;
    let delta = p.float("conedeltaangle", 5.0, ctx)?;
    if !(cone > 0.0 && cone <= 180.0 && (0.0..=cone).contains(&delta)) {
        return Err(c.err(format!(
            "spot light: coneangle {cone}, conedeltaangle {delta}: expected 0 < delta <= cone <= 180 degrees"
        )));
    }
    let m = st.attrs.ctm;
    let axis = m.transform_vector3(to - from).normalize();
    if !axis.is_finite() {
        return Err(c.err("spot light: 'from' and 'to' coincide".into()));
    }
    st.lights.push(Light::Spot {
        position: m.transform_point3(from),
        axis,
        cos_total: (cone.to_radians().cos()) as f32,
        cos_start: ((cone - delta).to_radians().cos()) as f32,
        intensity: i,
    });
    push_light_spectrum(st, light_spectrum(c, "I", scale));
    Ok(())
}

/// Records the spectrum of the light just pushed.
fn push_light_spectrum(st: &mut State, s: Option<crate::spectral::Spectrum>) {
    st.spectra.lights.resize(st.lights.len() - 1, None);
    st.spectra.lights.push(s);
}

fn infinite_light(c: &Call, scale: f32, st: &mut State) -> Result<(), SceneError> {
    let (p, ctx) = (c.p, c.ctx);
    let Some((name, fline)) = p.string("filename") else {
        let l = rgb_param(p, "L", ctx, st)?.unwrap_or(Rgb::ONE) * scale;
        st.environment = Some(Environment::Constant(l));
        st.spectra.environment = light_spectrum(c, "L", scale);
        return Ok(());
    };
    let path = ctx.dir.join(&name);
    let img = image_io::read_texture(&path).map_err(|e| ctx.err(fline, e))?;
    // pbrt-v4 requires its equal-area square layout; a wide image is read as
    // latitude-longitude (pbrt-v3's layout), with a warning.
    let layout = if img.width == img.height {
        Layout::EqualArea
    } else {
        st.warnings.push(format!(
            "{}:{fline}: '{name}' is not square: read as latitude-longitude (pbrt-v4 expects its equal-area square layout)",
            ctx.file
        ));
        Layout::LatLong
    };
    let to_world = Mat3::from_mat4(st.attrs.ctm);
    let map = EnvMap::new(img.width, img.height, img.pixels, Rgb::splat(scale), layout, to_world);
    st.environment = Some(Environment::Image(map));
    Ok(())
}

fn texture(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let (name, class) = (c.names[0].clone(), c.names[2].as_str());
    let v = texture_value(class, c.p, c.line, c.ctx, st)?;
    c.ignore_params();
    st.textures.insert(name, v);
    Ok(())
}

/// `CoordinateSystem` and `CoordSysTransform`.
fn coordinate_system(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    if c.name == "CoordinateSystem" {
        st.coordinate_systems.insert(kind.to_string(), st.attrs.ctm);
        return Ok(());
    }
    let m = if kind == "camera" && st.camera_seen {
        Some(st.camera_from_world.inverse())
    } else {
        st.coordinate_systems.get(kind).copied()
    };
    match m {
        Some(m) => st.attrs.ctm = m,
        None => c.warn(st, &format!("coordinate system \"{kind}\" was never defined; ignored")),
    }
    Ok(())
}

/// `ActiveTransform` and `TransformTimes`: motion blur is not rendered.
fn motion(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let (file, line, kind) = (&c.ctx.file, c.line, c.kind());
    if c.name == "TransformTimes" {
        warn_once(st, "motion", format!("{file}:{line}: motion blur is not rendered"));
        return Ok(());
    }
    st.end_time_only = kind == "EndTime";
    if kind != "All" {
        let message =
            format!("{file}:{line}: ActiveTransform {kind}: motion blur is not rendered (start-time transforms only)");
        warn_once(st, "motion", message);
    }
    Ok(())
}

/// `ObjectBegin` and `ObjectEnd`.
fn object_definition(c: &Call, st: &mut State) -> Result<(), SceneError> {
    if c.name == "ObjectBegin" {
        if st.defining.is_some() {
            return Err(c.err("ObjectBegin inside another ObjectBegin".into()));
        }
        st.stack.push(st.attrs.clone());
        st.defining = Some((c.kind().to_string(), ObjectDef::default()));
        return Ok(());
    }
    let Some((name, def)) = st.defining.take() else {
        return Err(c.err("ObjectEnd without ObjectBegin".into()));
    };
    st.prototype_of.remove(&name); // a redefinition makes a new prototype
    st.object_defs.insert(name, def);
    if let Some(a) = st.stack.pop() {
        st.attrs = a;
    }
    Ok(())
}

fn object_instance(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    let Some(def) = st.object_defs.get(kind) else {
        return Err(c.err(format!("ObjectInstance \"{kind}\" was never defined")));
    };
    // The instance's transform applies on top of the definition's (pbrt-v4's
    // renderFromInstance). The definition is stored once, behind its own BVH, and the
    // instance places it; one with emitters (which pbrt-v4 refuses) or with a singular
    // transform is copied into the scene instead.
    let m = st.attrs.ctm;
    let emits = def.objects.iter().any(|o| o.emission.is_some());
    if emits || !(m.determinant().abs() > 1e-12) || def.prims.is_empty() {
        let prims: Vec<Primitive> = def.prims.iter().map(|q| transform_prim(q, m)).collect();
        let (objects, uvs) = (def.objects.clone(), def.uvs.clone());
        st.uvs.resize(st.prims.len(), None);
        st.prims.extend(prims);
        st.objects.extend(objects);
        st.uvs.extend(uvs);
        return Ok(());
    }
    let proto = match st.prototype_of.get(kind) {
        Some(&p) => p,
        None => {
            let (first, len) = (st.proto_prims.len() as u32, def.prims.len() as u32);
            let (prims, objects, mut uvs) = (def.prims.clone(), def.objects.clone(), def.uvs.clone());
            uvs.resize(prims.len(), None);
            st.proto_prims.extend(prims);
            st.proto_objects.extend(objects);
            st.proto_uvs.extend(uvs);
            st.prototypes.push((first, len));
            let id = st.prototypes.len() as u32 - 1;
            st.prototype_of.insert(kind.to_string(), id);
            id
        }
    };
    st.instances.push((proto, m));
    Ok(())
}

fn include(c: &Call, st: &mut State) -> Result<(), SceneError> {
    if c.depth > 16 {
        return Err(c.err("Include nested more than 16 deep".into()));
    }
    let path = c.ctx.dir.join(c.kind());
    let text = std::fs::read_to_string(&path).map_err(|e| c.err(format!("cannot read '{}': {e}", path.display())))?;
    let sub = Ctx { file: path.display().to_string(), dir: path.parent().unwrap_or(Path::new(".")).to_path_buf() };
    run(&text, &sub, st, c.depth + 1)
}

/// Directives that are read and not rendered: media, options, colour spaces other than
/// sRGB, attributes, accelerators, and unknown ones.
fn unsupported(c: &Call, st: &mut State) -> Result<(), SceneError> {
    let kind = c.kind();
    match c.name {
        "MakeNamedMedium" | "MediumInterface" => {
            let message =
                format!("{}:{}: participating media are not rendered; {} ignored", c.ctx.file, c.line, c.name);
            warn_once(st, "media", message);
        }
        "ColorSpace" if kind == "srgb" => {}
        "Option" => {
            for q in &c.p.0 {
                st.warnings.push(format!(
                    "{}:{}: Option \"{} {}\" is not supported; ignored",
                    c.ctx.file, q.line, q.ty, q.name
                ));
            }
        }
        "ColorSpace" | "Attribute" | "Accelerator" => {
            c.warn(st, &format!("{} \"{kind}\" is not supported; ignored", c.name))
        }
        other => c.warn(st, &format!("directive {other} is not supported; ignored")),
    }
    c.ignore_params();
    Ok(())
}
