//! Scene building: materials, shapes and meshes into the scene under construction (the
//! directives that call them are in `directives.rs`).

use super::params::{
    ParamList, float_or_texture, named_spectrum, rgb_param, spectrum_param, spectrum_source, texture_ref,
    varying_texture,
};
use super::ply::read_ply;
use super::{Ctx, SceneError, State};
use crate::geometry::Primitive;
use crate::scene::{Conductor, Material, Object, TexturedRoughness};
use glam::{Mat4, Vec2, Vec3};
use multibounce::bsdf::DEFAULT_MAX_BOUNCES;
use multibounce::models::{ModelKind, Options};
use multibounce::{Distribution, Fresnel, Microfacet, ParamError, Params, Rgb};

pub(super) fn make_material(
    kind: &str,
    p: &ParamList,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
) -> Result<Material, SceneError> {
    match kind {
        "conductor" => {
            // eta and k: spectra (named, .spd files, inline pairs) or RGB; pbrt's default
            // is copper.
            let copper = |part: &str| named_spectrum(&format!("metal-Cu-{part}")).unwrap_or(Rgb::ONE);
            let value = |key: &str, st: &mut State| -> Result<Option<Rgb>, SceneError> {
                match spectrum_param(p, key, (copper(key), "copper's"), ctx, st)? {
                    Some(v) => Ok(Some(v)),
                    None => rgb_param(p, key, ctx, st),
                }
            };
            let (eta, k) = (value("eta", st)?, value("k", st)?);
            // At full resolution for spectral renders: the named or tabulated spectra
            // (copper's by default).
            let copper_spectrum = |part: &str| crate::spectral::named(&format!("metal-Cu-{part}"));
            st.material_spectra = match (eta, k) {
                (None, None) => crate::spectral::scene::MaterialSpectra {
                    eta: copper_spectrum("eta"),
                    k: copper_spectrum("k"),
                    ..Default::default()
                },
                _ => crate::spectral::scene::MaterialSpectra {
                    eta: spectrum_source(p, "eta", ctx),
                    k: spectrum_source(p, "k", ctx),
                    ..Default::default()
                },
            };
            let fresnel = match (eta, k) {
                (Some(eta), Some(k)) => Fresnel::conductor(eta, k).map_err(|e| ctx.err(line, e.to_string()))?,
                (None, None) => Fresnel::preset("Cu").map_err(|e| ctx.err(line, e.to_string()))?,
                _ => return Err(ctx.err(line, "conductor: give both eta and k".into())),
            };
            let (ax, ay) = roughness(p, ctx, st)?;
            let (ax, ay) = if ax < 1e-3 || ay < 1e-3 {
                st.warnings.push(format!(
                    "{}:{line}: roughness below alpha 1e-3 (a mirror) is rendered at alpha 1e-3",
                    ctx.file
                ));
                (ax.max(1e-3), ay.max(1e-3))
            } else {
                (ax, ay)
            };
            let model = model_param(p, ModelKind::default(), line, ctx, st)?;
            microfacet_material(p, (ax, ay), fresnel, model, line, ctx, st)
        }
        "diffuse" => match varying_texture(p, "reflectance", ctx, st)? {
            Some(t) => Ok(Material::TexturedDiffuse(t)),
            None => Ok(Material::diffuse(rgb_param(p, "reflectance", ctx, st)?.unwrap_or(Rgb::splat(0.5)))),
        },
        "dielectric" => {
            // A spectral eta (a named glass, a file, pairs) is rendered at 550 nm: one
            // refractive index for every channel (no dispersion).
            let eta = match spectrum_param(p, "eta", (Rgb::splat(1.5), "1.5"), ctx, st)? {
                Some(v) => f64::from(v.y),
                None => p.float("eta", 1.5, ctx)?,
            };
            if !(eta > 0.0 && eta < 10.0) {
                return Err(ctx.err(line, format!("dielectric eta {eta}: expected a value in (0, 10)")));
            }
            // Spectral renders disperse: the index at the path's first wavelength, the
            // others terminated, as pbrt-v4 does for an index that is not constant.
            st.material_spectra.dispersive_eta = spectrum_source(p, "eta", ctx)
                .filter(|s| !matches!(s, crate::spectral::Spectrum::Constant(_)))
                .filter(|s| (360..=830).all(|l| (0.5..10.0).contains(&s.eval(l as f32))));
            let (ax, ay) = roughness(p, ctx, st)?;
            if ax <= 0.0 && ay <= 0.0 || (eta - 1.0).abs() <= 1e-4 {
                return Ok(Material::dielectric(eta as f32));
            }
            // A rough interface: the random walk (heitz2016, multiple scattering) unless
            // the file names another model; one without a dielectric version is refused
            // with the registry's message.
            let fresnel = Fresnel::dielectric(eta as f32).map_err(|e| ctx.err(line, e.to_string()))?;
            let model = model_param(p, ModelKind::Heitz2016, line, ctx, st)?;
            microfacet_material(p, (ax.max(1e-3), ay.max(1e-3)), fresnel, model, line, ctx, st)
        }
        "coateddiffuse" | "coatedconductor" => coated(kind, p, line, ctx, st),
        "interface" => {
            // A medium boundary: media are not rendered, so light passes straight through
            // (a smooth interface of index 1; each crossing counts as a path vertex).
            warn_once(
                st,
                "interface",
                format!(
                    "{}:{line}: material \"interface\" is a pass-through boundary (media are not rendered)",
                    ctx.file
                ),
            );
            Ok(Material::dielectric(1.0))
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

/// pbrt's roughness parameters as alphas: `roughness`, or `uroughness` / `vroughness`,
/// square-rooted unless `remaproughness` is false.
fn roughness(p: &ParamList, ctx: &Ctx, st: &mut State) -> Result<(f32, f32), SceneError> {
    prefixed_roughness(p, "", ctx, st)
}

/// [`roughness`] with pbrt's layer prefix (`interface.`, `conductor.`).
fn prefixed_roughness(p: &ParamList, prefix: &str, ctx: &Ctx, st: &mut State) -> Result<(f32, f32), SceneError> {
    let rough = float_or_texture(p, &format!("{prefix}roughness"), 0.0, ctx, st)?;
    let u = float_or_texture(p, &format!("{prefix}uroughness"), rough, ctx, st)?;
    let v = float_or_texture(p, &format!("{prefix}vroughness"), rough, ctx, st)?;
    let remap = p.bool("remaproughness", true);
    let to_alpha = |r: f64| -> f32 { if remap { r.max(0.0).sqrt() as f32 } else { r.max(0.0) as f32 } };
    Ok((to_alpha(u), to_alpha(v)))
}

/// pbrt-v4's `coateddiffuse` and `coatedconductor`: a dielectric coat (smooth, or rough:
/// `heitz2016`'s walk, or `single` when the file names `single`) over a Lambertian or a
/// conductor base (the named model, `cui2023` by default; eta and k relative to the
/// coat's index, as pbrt-v4 divides them), with the slab's thickness, albedo and g.
/// Textured inputs are taken at their mean, with a warning.
fn coated(kind: &str, p: &ParamList, line: usize, ctx: &Ctx, st: &mut State) -> Result<Material, SceneError> {
    use crate::scene::Coated;
    use multibounce::layered::{Layered, Slab};
    use multibounce::materials::{Lambertian, SmoothDielectric};
    use std::sync::Arc;
    let conductor = kind == "coatedconductor";
    let pre = if conductor { "interface." } else { "" };
    let eta_name = format!("{pre}eta");
    let eta = match spectrum_param(p, &eta_name, (Rgb::splat(1.5), "1.5"), ctx, st)? {
        Some(v) => f64::from(v.y),
        None => p.float(&eta_name, 1.5, ctx)?,
    };
    if !(eta > 0.0 && eta < 10.0) {
        return Err(ctx.err(line, format!("{kind}: {eta_name} {eta}: expected a value in (0, 10)")));
    }
    let eta = eta as f32;
    let mean_of_texture = |name: &str, st: &mut State| {
        if p.get(name).is_some_and(|q| q.ty == "texture") {
            warn_once(
                st,
                "coated-texture",
                format!("{}:{line}: a textured {name} of {kind} is rendered at its mean", ctx.file),
            );
        }
    };
    let model = model_param(p, ModelKind::default(), line, ctx, st)?;
    // The coat.
    let (ax, ay) = prefixed_roughness(p, pre, ctx, st)?;
    mean_of_texture(&format!("{pre}roughness"), st);
    let mut coat = None;
    let top: Arc<dyn multibounce::Bsdf> = if ax <= 0.0 && ay <= 0.0 || (eta - 1.0).abs() <= 1e-4 {
        Arc::new(SmoothDielectric { eta })
    } else {
        let mf =
            Microfacet::new(Distribution::Ggx, ax.max(1e-3), ay.max(1e-3)).map_err(|e| ctx.err(line, e.to_string()))?;
        let fresnel = Fresnel::dielectric(eta).map_err(|e| ctx.err(line, e.to_string()))?;
        let coat_model = model.for_glass(ModelKind::Heitz2016);
        let params =
            Params::new(mf, fresnel).with_max_bounces(DEFAULT_MAX_BOUNCES).map_err(|e| ctx.err(line, e.to_string()))?;
        let c = Conductor::new(coat_model, params, Options::default()).map_err(|e| ctx.err(line, e.to_string()))?;
        let brdf = c.brdf.clone();
        coat = Some(c);
        brdf
    };
    // The base.
    let (base, diffuse, bottom): (Option<Conductor>, Option<Rgb>, Arc<dyn multibounce::Bsdf>) = if conductor {
        let copper = |part: &str| named_spectrum(&format!("metal-Cu-{part}")).unwrap_or(Rgb::ONE);
        let value = |key: &str, st: &mut State| -> Result<Option<Rgb>, SceneError> {
            match spectrum_param(p, key, (copper(key.trim_start_matches("conductor.")), "copper's"), ctx, st)? {
                Some(v) => Ok(Some(v)),
                None => rgb_param(p, key, ctx, st),
            }
        };
        let (ce, ck) = (value("conductor.eta", st)?, value("conductor.k", st)?);
        let relative = |name: &str| spectrum_source(p, name, ctx).map(|s| s.times(1.0 / eta));
        let copper_relative =
            |part: &str| crate::spectral::named(&format!("metal-Cu-{part}")).map(|s| s.times(1.0 / eta));
        st.material_spectra = match (ce, ck) {
            (Some(_), Some(_)) => crate::spectral::scene::MaterialSpectra {
                eta: relative("conductor.eta"),
                k: relative("conductor.k"),
                ..Default::default()
            },
            (None, None) if p.get("reflectance").is_none() => crate::spectral::scene::MaterialSpectra {
                eta: copper_relative("eta"),
                k: copper_relative("k"),
                ..Default::default()
            },
            _ => Default::default(),
        };
        let reflectance = rgb_param(p, "reflectance", ctx, st)?;
        let fresnel = match (ce, ck, reflectance) {
            (Some(e), Some(k), _) => Fresnel::conductor(e / eta, k / eta),
            (None, None, Some(r)) => {
                // pbrt-v4's artist-friendly conductor: eta 1 and k = 2 sqrt(r) / sqrt(1 - r).
                let r = r.clamp(Rgb::ZERO, Rgb::splat(0.9999));
                let k = Rgb::new(r.x.sqrt(), r.y.sqrt(), r.z.sqrt()) * 2.0
                    / Rgb::new((1.0 - r.x).sqrt(), (1.0 - r.y).sqrt(), (1.0 - r.z).sqrt());
                Fresnel::conductor(Rgb::ONE / eta, k / eta)
            }
            (None, None, None) => Fresnel::conductor(copper("eta") / eta, copper("k") / eta),
            _ => return Err(ctx.err(line, "coatedconductor: give both conductor.eta and conductor.k".into())),
        }
        .map_err(|e| ctx.err(line, e.to_string()))?;
        let (bx, by) = prefixed_roughness(p, "conductor.", ctx, st)?;
        mean_of_texture("conductor.roughness", st);
        let mf =
            Microfacet::new(Distribution::Ggx, bx.max(1e-3), by.max(1e-3)).map_err(|e| ctx.err(line, e.to_string()))?;
        let params = Params::new(mf, fresnel);
        let c = Conductor::new(model, params, Options::default()).map_err(|e| ctx.err(line, e.to_string()))?;
        let brdf = c.brdf.clone();
        (Some(c), None, brdf)
    } else {
        mean_of_texture("reflectance", st);
        let albedo = match p.get("reflectance") {
            Some(q) if q.ty == "texture" => texture_ref(q, ctx, st)?.value,
            _ => rgb_param(p, "reflectance", ctx, st)?.unwrap_or(Rgb::splat(0.5)),
        };
        let albedo = albedo.clamp(Rgb::ZERO, Rgb::ONE);
        (None, Some(albedo), Arc::new(Lambertian { albedo }))
    };
    let thickness = float_or_texture(p, "thickness", 0.01, ctx, st)? as f32;
    mean_of_texture("thickness", st);
    let albedo = match p.get("albedo") {
        Some(q) if q.ty == "texture" => texture_ref(q, ctx, st)?.value,
        _ => rgb_param(p, "albedo", ctx, st)?.unwrap_or(Rgb::ZERO),
    };
    mean_of_texture("albedo", st);
    let g = float_or_texture(p, "g", 0.0, ctx, st)? as f32;
    let max_depth = p.int("maxdepth", 10, ctx)?;
    let samples = p.int("nsamples", 1, ctx)?;
    let valid = thickness.is_finite() && thickness >= 0.0 && g > -1.0 && g < 1.0;
    if !valid || !(1..=1000).contains(&max_depth) || !(1..=1000).contains(&samples) {
        return Err(ctx.err(line, format!("{kind}: thickness {thickness} (>= 0), g {g} (in (-1, 1)), maxdepth {max_depth} and nsamples {samples} (1 to 1000)")));
    }
    let slab = Slab {
        thickness: thickness.max(1e-6),
        albedo: albedo.clamp(Rgb::ZERO, Rgb::ONE),
        g,
        max_depth: max_depth as u32,
        samples: samples as u32,
    };
    let layered = Layered::new(top, bottom, slab).map_err(|e| ctx.err(line, format!("{kind}: {e}")))?;
    Ok(Material::Coated(Coated { coat, base, diffuse, layered: Arc::new(layered) }))
}

/// Our `"string multibounce"` model name, or `default` (counted: pbrt-v4 renders single
/// scattering there).
fn model_param(
    p: &ParamList,
    default: ModelKind,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
) -> Result<ModelKind, SceneError> {
    match p.string("multibounce") {
        Some(s) => s.0.parse().map_err(|e: ParamError| ctx.err(p.line_of("multibounce").max(line), e.to_string())),
        None => {
            st.default_model_materials += 1;
            Ok(default)
        }
    }
}

/// A GGX microfacet material of `model`: a conductor or a rough dielectric, with
/// `"integer maxbounces"` and `"bool uncorrelated"`.
fn microfacet_material(
    p: &ParamList,
    (ax, ay): (f32, f32),
    fresnel: Fresnel,
    model: ModelKind,
    line: usize,
    ctx: &Ctx,
    st: &mut State,
) -> Result<Material, SceneError> {
    let mf = Microfacet::new(Distribution::Ggx, ax, ay).map_err(|e| ctx.err(line, e.to_string()))?;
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
    // A roughness map: the model is built at each hit from the texture (its mean above).
    let rough = varying_texture(p, "roughness", ctx, st)?;
    let (u, v) = (varying_texture(p, "uroughness", ctx, st)?, varying_texture(p, "vroughness", ctx, st)?);
    if let Some(any) = u.clone().or(v.clone()).or(rough.clone()) {
        let constant = |a: f32| std::sync::Arc::new(crate::texture::Texture::Constant(Rgb::splat(a)));
        // A roughness given as a number is pbrt's, before remapping: undo the alpha.
        let remap = p.bool("remaproughness", true);
        let raw = |a: f32| if remap { a * a } else { a };
        let u = u.or(rough.clone()).unwrap_or_else(|| if v.is_some() { constant(raw(ax)) } else { any.clone() });
        let v = v.or(rough).unwrap_or_else(|| constant(raw(ay)));
        if multibounce::models::build_value(model, params, options).ok().flatten().is_none() {
            st.warnings.push(format!(
                "{}:{line}: a roughness map on {model} (a model built with tables or a height grid) is rendered at its mean roughness",
                ctx.file
            ));
            return Ok(Material::Conductor(c));
        }
        return Ok(Material::TexturedRoughness(TexturedRoughness { base: c, u, v, remap }));
    }
    Ok(Material::Conductor(c))
}

pub(super) fn add_prim(st: &mut State, prim: Primitive, uv: Option<[Vec2; 3]>) {
    let a = &st.attrs;
    let object = Object {
        material: a.material,
        emission: a.area_light.as_ref().map(|l| l.0),
        two_sided: a.area_light.as_ref().is_some_and(|l| l.1),
        emission_spectrum: a.area_light.as_ref().and_then(|l| l.2.clone()),
        reverse: emits_backwards(&prim, a.reverse, glam::Mat3::from_mat4(a.ctm).determinant() < 0.0),
    };
    // Inside ObjectBegin the shape joins the definition, not the scene.
    let (prims, objects, uvs) = match &mut st.defining {
        Some((_, def)) => (&mut def.prims, &mut def.objects, &mut def.uvs),
        None => (&mut st.prims, &mut st.objects, &mut st.uvs),
    };
    prims.push(prim);
    objects.push(object);
    uvs.push(uv);
}

/// Whether a one-sided emitter `prim` (in world space) emits on the side opposite its
/// geometric normal (the winding's `(p1 - p0) x (p2 - p0)`, a sphere's outward normal), as
/// pbrt-v4 orients it: a mesh with normals `N` emits on their side (`ReverseOrientation`
/// flips them); one without, and a sphere, on the side of their normal in their own
/// space, flipped by `ReverseOrientation` (`reverse`) and by a transform that mirrors
/// (`mirrors`: the world winding normal of a mirrored mesh points the other way).
fn emits_backwards(prim: &Primitive, reverse: bool, mirrors: bool) -> bool {
    match prim {
        Primitive::Triangle { p, n: Some(n) } => {
            let ns = n[0] + n[1] + n[2];
            let ns = if reverse { -ns } else { ns };
            (p[1] - p[0]).cross(p[2] - p[0]).dot(ns) < 0.0
        }
        _ => reverse != mirrors,
    }
}

/// `prim` moved by `m` (a sphere keeps its roundness: its radius scales by the mean axis
/// scale).
pub(super) fn transform_prim(prim: &Primitive, m: Mat4) -> Primitive {
    match prim {
        Primitive::Sphere { center, radius } => {
            let scale =
                (m.x_axis.truncate().length() + m.y_axis.truncate().length() + m.z_axis.truncate().length()) / 3.0;
            Primitive::Sphere { center: m.transform_point3(*center), radius: radius * scale }
        }
        Primitive::Triangle { p, n } => {
            let nm = m.inverse().transpose();
            Primitive::Triangle {
                p: p.map(|q| m.transform_point3(q)),
                n: n.map(|ns| ns.map(|v| nm.transform_vector3(v).normalize())),
            }
        }
    }
}

/// Says once per file that `feature` is ignored.
pub(super) fn warn_once(st: &mut State, key: &'static str, message: String) {
    if st.warned.insert(key) {
        st.warnings.push(message);
    }
}

#[allow(clippy::too_many_arguments)]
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
            add_prim(st, Primitive::Sphere { center: ctm.transform_point3(Vec3::ZERO), radius: r * scales[0] }, None);
            // Its orientation, where the transform turns (or mirrors) it: pbrt-v4 takes
            // the surface coordinates and dp/du in the sphere's own space.
            let m = glam::Mat3::from_mat4(ctm) * (1.0 / scales[0]);
            if st.defining.is_none() && !m.abs_diff_eq(glam::Mat3::IDENTITY, 1e-6) {
                let i = st.prims.len() - 1;
                st.sphere_frames.resize(i, None);
                st.sphere_frames.push(Some(m));
            }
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
            let uv = p.floats("uv").or_else(|| p.floats("st")).map(|(u, _)| u.to_vec());
            mesh(&pos, &indices, normals.as_deref(), uv.as_deref(), pline, ctx, st)?;
        }
        "plymesh" => {
            let Some((name, fline)) = p.string("filename") else {
                return Err(ctx.err(line, "plymesh needs \"string filename\"".into()));
            };
            let path = ctx.dir.join(&name);
            let (pos, indices, normals, uv) =
                read_ply(&path).map_err(|e| ctx.err(fline, format!("{}: {e}", path.display())))?;
            mesh(&pos, &indices, normals.as_deref(), uv.as_deref(), fline, ctx, st)?;
        }
        "bilinearmesh" => {
            // Each quad (vertices 0 1 2 3 in pbrt's bilinear order) as two triangles: exact
            // for planar patches.
            let Some((pos, pline)) = p.floats("P") else {
                return Err(ctx.err(line, "bilinearmesh needs \"point3 P\"".into()));
            };
            let pos = pos.to_vec();
            let quads: Vec<f64> = match p.floats("indices") {
                Some((i, _)) => i.to_vec(),
                None if pos.len() == 12 => vec![0.0, 1.0, 2.0, 3.0],
                None => return Err(ctx.err(line, "bilinearmesh needs \"integer indices\"".into())),
            };
            if !quads.len().is_multiple_of(4) {
                return Err(ctx.err(pline, format!("bilinearmesh indices: {} is not a multiple of 4", quads.len())));
            }
            let tris: Vec<f64> = quads.chunks(4).flat_map(|q| [q[0], q[1], q[3], q[0], q[3], q[2]]).collect();
            let normals = p.floats("N").map(|(n, _)| n.to_vec());
            warn_once(
                st,
                "bilinear",
                format!("{}:{line}: bilinear patches are rendered as two triangles each", ctx.file),
            );
            let uv = p.floats("uv").map(|(u, _)| u.to_vec());
            mesh(&pos, &tris, normals.as_deref(), uv.as_deref(), pline, ctx, st)?;
        }
        "loopsubdiv" => {
            let Some((pos, pline)) = p.floats("P") else {
                return Err(ctx.err(line, "loopsubdiv needs \"point3 P\"".into()));
            };
            let pos = pos.to_vec();
            let Some((indices, _)) = p.floats("indices") else {
                return Err(ctx.err(line, "loopsubdiv needs \"integer indices\"".into()));
            };
            let indices = indices.to_vec();
            let levels = p.int("levels", 3, ctx)?;
            if !(0..=8).contains(&levels) {
                return Err(
                    ctx.err(p.line_of("levels").max(line), format!("loopsubdiv levels {levels}: expected 0 to 8"))
                );
            }
            let n = pos.len() / 3;
            if !pos.len().is_multiple_of(3) || !indices.len().is_multiple_of(3) || pos.iter().any(|v| !v.is_finite()) {
                return Err(ctx.err(pline, "loopsubdiv: P must be x y z triples and indices a multiple of 3".into()));
            }
            let Some(tris) = indices
                .chunks_exact(3)
                .map(|c| {
                    let ok = |v: f64| (v >= 0.0 && v.fract() == 0.0 && (v as usize) < n).then_some(v as u32);
                    Some([ok(c[0])?, ok(c[1])?, ok(c[2])?])
                })
                .collect::<Option<Vec<[u32; 3]>>>()
            else {
                return Err(ctx.err(line, format!("loopsubdiv: an index is not a vertex of the {n} given")));
            };
            let points: Vec<Vec3> =
                pos.chunks_exact(3).map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)).collect();
            let (q, t, normals) = crate::subdivision::loop_subdivide(&points, &tris, levels as u32);
            let flat = |v: &[Vec3]| v.iter().flat_map(|x| x.to_array().map(f64::from)).collect::<Vec<f64>>();
            let idx: Vec<f64> = t.iter().flat_map(|c| c.map(f64::from)).collect();
            mesh(&flat(&q), &idx, Some(&flat(&normals)), None, pline, ctx, st)?;
        }
        "disk" | "cylinder" => {
            let (pos, indices, normals, _) = tessellate(kind, p, ctx)?;
            warn_once(
                st,
                "tessellated",
                format!("{}:{line}: disks and cylinders are rendered as 128-segment triangle meshes", ctx.file),
            );
            mesh(&pos, &indices, normals.as_deref(), None, line, ctx, st)?;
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

/// pbrt-v4's `disk` (`radius`, `innerradius`, `height`, `phimax`) and `cylinder`
/// (`radius`, `zmin`, `zmax`, `phimax`) as triangle meshes in object space: positions,
/// indices and, for the cylinder, smooth normals.
fn tessellate(kind: &str, p: &ParamList, ctx: &Ctx) -> Result<super::ply::PlyData, SceneError> {
    const SEGMENTS: usize = 128;
    let radius = p.float("radius", 1.0, ctx)?;
    let phimax = p.float("phimax", 360.0, ctx)?.clamp(0.0, 360.0).to_radians();
    if !(radius > 0.0) {
        return Err(ctx.err(p.line_of("radius"), format!("{kind} radius {radius}: expected a positive number")));
    }
    let ring = |r: f64, z: f64| -> Vec<f64> {
        (0..=SEGMENTS)
            .flat_map(|k| {
                let phi = phimax * k as f64 / SEGMENTS as f64;
                [r * phi.cos(), r * phi.sin(), z]
            })
            .collect()
    };
    let quads = |a: usize, b: usize| -> Vec<f64> {
        (0..SEGMENTS)
            .flat_map(|k| {
                let (i0, i1, j0, j1) = (a + k, a + k + 1, b + k, b + k + 1);
                [i0, i1, j1, i0, j1, j0].map(|v| v as f64)
            })
            .collect()
    };
    let n = SEGMENTS + 1;
    if kind == "disk" {
        let (h, inner) = (p.float("height", 0.0, ctx)?, p.float("innerradius", 0.0, ctx)?.clamp(0.0, radius));
        // The outer ring, then the inner ring (a point when innerradius is 0): the disk's
        // normal is +z, as pbrt's.
        let mut pos = ring(radius, h);
        pos.extend(ring(inner.max(1e-9 * radius), h));
        Ok((pos, quads(0, n), None, None))
    } else {
        let (z0, z1) = (p.float("zmin", -1.0, ctx)?, p.float("zmax", 1.0, ctx)?);
        let mut pos = ring(radius, z0);
        pos.extend(ring(radius, z1));
        let normals: Vec<f64> = pos.chunks(3).flat_map(|v| [v[0] / radius, v[1] / radius, 0.0]).collect();
        Ok((pos, quads(0, n), Some(normals), None))
    }
}

pub(super) fn mesh(
    pos: &[f64],
    indices: &[f64],
    normals: Option<&[f64]>,
    uv: Option<&[f64]>,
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
    if let Some(u) = uv
        && (u.len() != 2 * n || u.iter().any(|v| !v.is_finite()))
    {
        return Err(ctx.err(line, "mesh uv: one finite (u, v) pair per vertex expected".into()));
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
        let tuv = uv.map(|u| idx.map(|i| Vec2::new(u[2 * i] as f32, u[2 * i + 1] as f32)));
        add_prim(st, Primitive::Triangle { p, n: nn }, tuv);
    }
    Ok(())
}
