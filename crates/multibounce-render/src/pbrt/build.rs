//! Scene building: directives, materials, shapes and lights into the scene under construction.

use super::params::{ParamList, named_metal, rgb_param};
use super::ply::read_ply;
use super::{Ctx, SceneError, State, run};
use crate::filter::{Filter, FilterKind};
use crate::geometry::Primitive;
use crate::image_io;
use crate::sampler::PixelSampler;
use crate::scene::{Conductor, Environment, Light, Material, Object};
use glam::{Mat4, Vec2, Vec3};
use multibounce::bsdf::DEFAULT_MAX_BOUNCES;
use multibounce::models::{ModelKind, Options};
use multibounce::{Distribution, Fresnel, Microfacet, ParamError, Params, Rgb};
use std::path::Path;

pub(super) fn make_material(
    kind: &str,
    p: &ParamList,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
) -> Result<Material, SceneError> {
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
                None => {
                    st.default_model_conductors += 1;
                    ModelKind::default()
                }
            };
            let bounces = p.int("maxbounces", i64::from(DEFAULT_MAX_BOUNCES), ctx)?;
            let params = Params::new(mf, fresnel)
                .with_max_bounces(u32::try_from(bounces).unwrap_or(0))
                .map_err(|e| ctx.err(p.line_of("maxbounces"), e.to_string()))?;
            let asked = Options { uncorrelated: p.bool("uncorrelated", false), ..Options::default() };
            let options = asked.for_model(model);
            if options != asked {
                st.warnings.push(format!(
                    "{}:{}: \"bool uncorrelated\" applies to single and wang2022, not {model}; ignored",
                    ctx.file,
                    p.line_of("uncorrelated")
                ));
            }
            let c = Conductor::new(model, params, options)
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

pub(super) fn add_prim(st: &mut State, prim: Primitive) {
    let a = &st.attrs;
    st.prims.push(prim);
    st.objects.push(Object {
        material: a.material,
        emission: a.area_light.map(|l| l.0),
        two_sided: a.area_light.is_some_and(|l| l.1),
    });
}

#[allow(clippy::too_many_arguments)]
pub(super) fn directive_do(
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
            st.sampler = match kind_s {
                "independent" => PixelSampler::Independent,
                "sobol" => PixelSampler::Sobol,
                "zsobol" | "paddedsobol" | "halton" | "pmj02bn" | "stratified" => {
                    st.warnings.push(format!(
                        "{}:{line}: sampler \"{kind_s}\" is rendered with shuffled, scrambled Sobol' points (sobol)",
                        ctx.file
                    ));
                    PixelSampler::Sobol
                }
                other => {
                    st.warnings.push(format!("{}:{line}: sampler \"{other}\" is not known; using sobol", ctx.file));
                    PixelSampler::Sobol
                }
            };
        }
        "Integrator" => {
            if kind_s != "path" && kind_s != "volpath" {
                st.warnings
                    .push(format!("{}:{line}: integrator \"{kind_s}\" is rendered with the path tracer", ctx.file));
            }
            let m = p.int("maxdepth", 5, ctx)?;
            if !(0..=1000).contains(&m) {
                return Err(ctx.err(line, format!("maxdepth {m}: expected 0..=1000")));
            }
            st.max_depth = m as u32;
        }
        "PixelFilter" => {
            let base = match FilterKind::with_defaults(kind_s) {
                Ok(f) => f,
                Err(_) => {
                    st.warnings.push(format!(
                        "{}:{line}: pixel filter \"{kind_s}\" is not supported ({}); using gaussian",
                        ctx.file,
                        FilterKind::NAMES
                    ));
                    for q in &p.0 {
                        q.used.set(true);
                    }
                    st.filter = FilterKind::with_defaults("gaussian").map_err(|e| ctx.err(line, e))?;
                    return Ok(());
                }
            };
            let r = base.radius();
            let radius =
                Vec2::new(p.float("xradius", r.x.into(), ctx)? as f32, p.float("yradius", r.y.into(), ctx)? as f32);
            let kind = match base.with_radius(radius) {
                FilterKind::Gaussian { radius, sigma } => {
                    FilterKind::Gaussian { radius, sigma: p.float("sigma", sigma.into(), ctx)? as f32 }
                }
                FilterKind::Mitchell { radius, b, c } => FilterKind::Mitchell {
                    radius,
                    b: p.float("B", b.into(), ctx)? as f32,
                    c: p.float("C", c.into(), ctx)? as f32,
                },
                k => k,
            };
            Filter::new(kind).map_err(|e| ctx.err(line, e))?;
            st.filter = kind;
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

pub(super) fn shape(kind: &str, p: &ParamList, line: usize, ctx: &Ctx, st: &mut State) -> Result<(), SceneError> {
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

pub(super) fn mesh(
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
