//! Scene description: camera, objects, materials, lights, environment, film settings.

use crate::envmap::EnvMap;
use crate::filter::Filter;
use crate::geometry::{Aabb, Bvh, Hit, Primitive, Ray};
use crate::sampler::PixelSampler;
use crate::texture::Texture;
use glam::{Mat4, Vec3};
use multibounce::materials::{Lambertian, SmoothDielectric};
use multibounce::models::{ModelKind, Options, build};
use multibounce::{Bsdf, ParamError, Params, Rgb};
use std::sync::Arc;

/// A pinhole perspective camera. Camera space as in pbrt: +z forward, +y up, +x towards
/// increasing raster x.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub world_from_camera: Mat4,
    /// Field of view of the shorter image axis, degrees (pbrt's convention).
    pub fov: f32,
    /// `tan(fov / 2)`, made once.
    tan_half: f32,
}

impl Camera {
    /// A camera at `from` looking at `to`, with image right = forward x up (right-handed world).
    #[must_use]
    pub fn look_at(from: Vec3, to: Vec3, up: Vec3, fov: f32) -> Self {
        let forward = (to - from).normalize();
        let right = forward.cross(up).normalize();
        let up = right.cross(forward);
        let world_from_camera =
            Mat4::from_cols(right.extend(0.0), up.extend(0.0), forward.extend(0.0), from.extend(1.0));
        Self::new(world_from_camera, fov)
    }

    /// A camera placed by `world_from_camera` with field of view `fov` (degrees).
    #[must_use]
    pub fn new(world_from_camera: Mat4, fov: f32) -> Self {
        Self { world_from_camera, fov, tan_half: (0.5 * fov.to_radians()).tan() }
    }

    /// The primary ray through film position `(x, y)` in pixels (y down).
    #[must_use]
    pub fn ray(&self, width: u32, height: u32, x: f32, y: f32) -> Ray {
        // One division, off the ray's dependency chain (it needs only the image size).
        let k = self.tan_half / width.min(height) as f32;
        let sx = (2.0 * x - width as f32) * k;
        let sy = (height as f32 - 2.0 * y) * k;
        // The image of the camera's origin: the matrix's translation.
        let o = self.world_from_camera.w_axis.truncate();
        let d = self.world_from_camera.transform_vector3(Vec3::new(sx, sy, 1.0)).normalize();
        Ray { o, d }
    }
}

/// A rough conductor: the model, its parameters and options, and the model built from them.
#[derive(Clone)]
pub struct Conductor {
    pub model: ModelKind,
    pub params: Params,
    pub options: Options,
    pub brdf: Arc<dyn Bsdf>,
}

impl Conductor {
    /// Builds `model` with `params` and `options` (an option the model does not take is an
    /// error).
    pub fn new(model: ModelKind, params: Params, options: Options) -> Result<Self, ParamError> {
        let brdf: Arc<dyn Bsdf> = Arc::from(build(model, params, options)?);
        Ok(Self { model, params, options, brdf })
    }
}

/// What [`Material::bsdf`] gives for a textured diffuse material away from a hit.
static MID_GREY: Lambertian = Lambertian { albedo: Rgb::splat(0.5) };

/// How a surface scatters. Every kind is a [`Bsdf`] ([`Material::bsdf`]): the integrator
/// never looks at the kind.
#[derive(Clone)]
pub enum Material {
    /// A rough conductor with one of the library's models.
    Conductor(Conductor),
    /// Lambertian reflector.
    Diffuse(Lambertian),
    /// A smooth dielectric interface (glass).
    Dielectric(SmoothDielectric),
    /// A Lambertian reflector whose albedo is a texture.
    TexturedDiffuse(Arc<Texture>),
    /// A microfacet material whose roughness is a texture.
    TexturedRoughness(TexturedRoughness),
    /// A dielectric coat over a base (pbrt-v4's `coateddiffuse`, `coatedconductor`).
    Coated(Coated),
}

/// A coated material: the layered BSDF, and its base when that is a conductor model (the
/// command line's `--model` and `--alpha` rebuild it).
#[derive(Clone)]
pub struct Coated {
    /// A rough coat's model (a rough dielectric), which `--model` rebuilds too; `None`
    /// for a smooth coat.
    pub coat: Option<Conductor>,
    pub base: Option<Conductor>,
    /// The Lambertian base's albedo, where the base is not a conductor.
    pub diffuse: Option<Rgb>,
    pub layered: Arc<multibounce::layered::Layered>,
}

impl Coated {
    /// The same slab with another rough coat and base (each `None`: kept).
    pub fn with_layers(&self, coat: Option<Conductor>, base: Option<Conductor>) -> Result<Self, ParamError> {
        let coat = coat.or_else(|| self.coat.clone());
        let base = base.or_else(|| self.base.clone());
        let top = coat.as_ref().map_or_else(|| self.layered.top().clone(), |c| c.brdf.clone());
        let bottom = base.as_ref().map_or_else(|| self.layered.bottom().clone(), |c| c.brdf.clone());
        let layered = self.layered.with_top_and_bottom(top, bottom)?;
        Ok(Self { coat, base, diffuse: self.diffuse, layered: Arc::new(layered) })
    }
}

/// A conductor or rough dielectric whose roughness is a texture (a roughness map): its
/// model is built by value at each hit ([`multibounce::models::Model`], no allocation).
#[derive(Clone)]
pub struct TexturedRoughness {
    /// The material at its mean roughness (used away from hits), and the model, options and
    /// Fresnel every hit shares.
    pub base: Conductor,
    /// Roughness along x and y (pbrt's `uroughness`, `vroughness`).
    pub u: Arc<Texture>,
    pub v: Arc<Texture>,
    /// pbrt's `remaproughness`: alpha = sqrt(roughness).
    pub remap: bool,
}

impl TexturedRoughness {
    /// The model at surface coordinates `uv`; `None` where the texture's value is not a
    /// usable roughness (the caller keeps the mean material).
    #[must_use]
    pub fn model_at(&self, uv: glam::Vec2) -> Option<multibounce::models::Model> {
        self.model_at_with(uv, None)
    }

    /// [`Self::model_at`] with another Fresnel (a renderer's per-wavelength one).
    #[must_use]
    pub fn model_at_with(
        &self,
        uv: glam::Vec2,
        fresnel: Option<multibounce::Fresnel>,
    ) -> Option<multibounce::models::Model> {
        let alpha = |t: &Texture| {
            let c = t.eval(uv);
            let r = (c.x + c.y + c.z) / 3.0;
            let a = if self.remap { r.max(0.0).sqrt() } else { r };
            a.clamp(1e-3, 4.0)
        };
        let mf =
            multibounce::Microfacet::new(self.base.params.microfacet.distribution(), alpha(&self.u), alpha(&self.v))
                .ok()?;
        let mut params = self.base.params;
        params.microfacet = mf;
        if let Some(f) = fresnel {
            params.fresnel = f;
        }
        multibounce::models::build_value(self.base.model, params, self.base.options).ok().flatten()
    }
}

/// Room for the BSDF a textured material builds at a hit.
#[derive(Clone, Debug)]
pub struct BsdfSlot {
    pub lambertian: Lambertian,
    pub model: Option<multibounce::models::Model>,
    pub dielectric: SmoothDielectric,
    pub layered: Option<multibounce::layered::Layered>,
}

impl Default for BsdfSlot {
    fn default() -> Self {
        Self {
            lambertian: Lambertian { albedo: Rgb::ZERO },
            model: None,
            dielectric: SmoothDielectric { eta: 1.5 },
            layered: None,
        }
    }
}

impl Material {
    /// A Lambertian reflector.
    #[must_use]
    pub fn diffuse(albedo: Rgb) -> Self {
        Self::Diffuse(Lambertian { albedo })
    }

    /// A smooth dielectric of relative index `eta`.
    #[must_use]
    pub fn dielectric(eta: f32) -> Self {
        Self::Dielectric(SmoothDielectric { eta })
    }

    /// The material's BSDF (a textured one at its mean: use [`Material::bsdf_at`] at a hit).
    #[must_use]
    #[inline]
    pub fn bsdf(&self) -> &dyn Bsdf {
        match self {
            Self::Conductor(c) => c.brdf.as_ref(),
            Self::Diffuse(d) => d,
            Self::Dielectric(d) => d,
            Self::TexturedDiffuse(_) => &MID_GREY,
            Self::TexturedRoughness(t) => t.base.brdf.as_ref(),
            Self::Coated(c) => c.layered.as_ref(),
        }
    }

    /// Whether the material's BSDF may depend on the turn of the shading frame about the
    /// normal (anisotropic roughness; roughness maps and coats conservatively): the
    /// integrator builds its frame from the surface's `dp/du` only for these.
    #[must_use]
    #[inline]
    pub fn is_anisotropic(&self) -> bool {
        match self {
            Self::Conductor(c) => {
                let (ax, ay) = c.params.microfacet.alpha();
                ax != ay
            }
            Self::TexturedRoughness(_) | Self::Coated(_) => true,
            Self::Diffuse(_) | Self::Dielectric(_) | Self::TexturedDiffuse(_) => false,
        }
    }

    /// The material's BSDF at surface coordinates `uv()` (asked only for a textured
    /// material), built in `slot` when it varies over the surface.
    #[must_use]
    #[inline]
    pub fn bsdf_at<'a>(&'a self, uv: impl FnOnce() -> glam::Vec2, slot: &'a mut BsdfSlot) -> &'a dyn Bsdf {
        match self {
            Self::TexturedDiffuse(t) => {
                slot.lambertian.albedo = t.eval(uv()).clamp(Rgb::ZERO, Rgb::ONE);
                &slot.lambertian
            }
            Self::TexturedRoughness(t) => {
                slot.model = t.model_at(uv());
                match &slot.model {
                    Some(m) => m,
                    None => t.base.brdf.as_ref(),
                }
            }
            other => other.bsdf(),
        }
    }
}

impl std::fmt::Debug for Material {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Conductor(c) => write!(f, "Conductor({}, {:?})", c.model, c.params.microfacet.alpha()),
            Self::Diffuse(d) => write!(f, "Diffuse({})", d.albedo),
            Self::Dielectric(d) => write!(f, "Dielectric({})", d.eta),
            Self::TexturedDiffuse(_) => write!(f, "TexturedDiffuse"),
            Self::TexturedRoughness(t) => write!(f, "TexturedRoughness({})", t.base.model),
            Self::Coated(c) => write!(f, "Coated({:?})", c.layered),
        }
    }
}

/// The infinite light's radiance towards the scene (directions are those of travel
/// *away* from the scene, i.e. where the light comes from).
#[derive(Clone, Debug)]
pub enum Environment {
    Constant(Rgb),
    /// A procedural sky around `up`: ground below, horizon to zenith gradient above.
    Sky {
        up: Vec3,
        zenith: Rgb,
        horizon: Rgb,
        ground: Rgb,
    },
    /// An image (pbrt-v4's equal-area square, or latitude-longitude), importance-sampled.
    Image(EnvMap),
}

impl Environment {
    /// Radiance arriving from direction `d` (unit).
    #[must_use]
    pub fn radiance(&self, d: Vec3) -> Rgb {
        match self {
            Self::Constant(l) => *l,
            Self::Sky { up, zenith, horizon, ground } => {
                let c = d.dot(*up);
                if c < 0.0 {
                    *ground
                } else {
                    let t = c.sqrt();
                    *horizon * (1.0 - t) + *zenith * t
                }
            }
            Self::Image(map) => map.radiance(d),
        }
    }
}

/// A light source.
#[derive(Clone, Debug)]
pub enum Light {
    Point {
        position: Vec3,
        intensity: Rgb,
    },
    /// pbrt-v4's spot light: a point light whose intensity falls off from `cos_start` to
    /// zero at `cos_total` (smoothstep in the cosine) about `axis` (unit, away from it).
    Spot {
        position: Vec3,
        axis: Vec3,
        cos_total: f32,
        cos_start: f32,
        intensity: Rgb,
    },
    /// Parallel light arriving from direction `to_light` (unit).
    Distant {
        to_light: Vec3,
        radiance: Rgb,
    },
    /// An emitting object (index into `Scene::objects`).
    Area {
        object: u32,
    },
    Infinite,
}

/// A shape with its material and optional emission.
#[derive(Clone, Debug)]
pub struct Object {
    pub material: u32,
    /// Emitted radiance (area light) on the side the normal faces (both if `two_sided`;
    /// the other side if `reverse`, pbrt's `ReverseOrientation`).
    pub emission: Option<Rgb>,
    pub two_sided: bool,
    pub reverse: bool,
    /// The emission's spectrum where the file gave one RGB only stands in for (a
    /// blackbody, a named spectrum), already at its luminance and scale; `None`: the RGB
    /// is lifted when rendering spectrally.
    pub emission_spectrum: Option<Arc<crate::spectral::Spectrum>>,
}

/// Everything the integrator needs.
#[derive(Debug)]
pub struct Scene {
    pub camera: Camera,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub max_depth: u32,
    pub primitives: Vec<Primitive>,
    pub objects: Vec<Object>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub environment: Option<Environment>,
    /// Output filename named by the scene (pbrt's Film "filename").
    pub filename: Option<String>,
    /// The pixel reconstruction filter (default: the one-pixel box).
    pub filter: Filter,
    /// Where the paths' sample values come from (default: independent uniforms).
    pub sampler: PixelSampler,
    /// Per-vertex surface coordinates of the triangles that have them, by primitive
    /// (empty: none in the scene).
    pub uvs: Vec<Option<[glam::Vec2; 3]>>,
    /// The orientation (world from object, a rotation or a mirroring) of each sphere that
    /// has one, by primitive (shorter or empty: none): its surface coordinates and `dp/du`
    /// are those of its own space, as pbrt-v4 takes them.
    pub sphere_frames: Vec<Option<glam::Mat3>>,
    /// Instanced geometry (pbrt-v4's `ObjectInstance`): each prototype's primitives are in
    /// `primitives` once, behind their own BVH; instances place them by a transform.
    pub prototypes: Vec<Prototype>,
    pub instances: Vec<Instance>,
    /// What the scene file gave spectrally (named spectra, blackbodies; the film's
    /// imaging ratio), for spectral rendering.
    pub spectra: crate::spectral::scene::SceneSpectra,
    /// The scene's colours as spectra, when it is rendered spectrally
    /// ([`Scene::render_spectrally`]); `None`: in RGB.
    pub spectral: Option<Arc<crate::spectral::scene::SpectralScene>>,
    bvh: Bvh,
    instance_bvh: Bvh,
}

/// Primitives `first..first + len` of [`Scene::primitives`] in their own object space,
/// with their BVH (leaf entries relative to `first`).
#[derive(Clone, Debug)]
pub struct Prototype {
    pub first: u32,
    pub len: u32,
    bvh: Bvh,
}

/// A prototype placed in the world by an affine transform.
#[derive(Clone, Copy, Debug)]
pub struct Instance {
    pub prototype: u32,
    pub world_from_object: Mat4,
    pub object_from_world: Mat4,
}

impl Scene {
    /// Assembles a scene and builds its BVH. Lights for emitting objects and the
    /// environment are added here.
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn new(
        camera: Camera,
        (width, height): (u32, u32),
        spp: u32,
        max_depth: u32,
        primitives: Vec<Primitive>,
        objects: Vec<Object>,
        materials: Vec<Material>,
        mut lights: Vec<Light>,
        environment: Option<Environment>,
    ) -> Self {
        for (i, o) in objects.iter().enumerate() {
            if o.emission.is_some() {
                lights.push(Light::Area { object: i as u32 });
            }
        }
        if environment.is_some() {
            lights.push(Light::Infinite);
        }
        let bvh = Bvh::build(&primitives);
        Self {
            camera,
            width,
            height,
            spp,
            max_depth,
            primitives,
            objects,
            materials,
            lights,
            environment,
            filename: None,
            filter: Filter::default(),
            sampler: PixelSampler::default(),
            uvs: Vec::new(),
            sphere_frames: Vec::new(),
            prototypes: Vec::new(),
            instances: Vec::new(),
            spectra: crate::spectral::scene::SceneSpectra::default(),
            spectral: None,
            bvh,
            instance_bvh: Bvh::build_boxes(&[]),
        }
    }

    /// Nearest hit.
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let hit = self.bvh.intersect(&self.primitives[..self.flat()], ray, f32::INFINITY);
        if self.instances.is_empty() {
            return hit;
        }
        self.intersect_instances(ray, hit.map_or(f32::INFINITY, |h| h.t), false).or(hit)
    }

    /// The primitives outside every prototype: `primitives[..flat]`.
    fn flat(&self) -> usize {
        self.prototypes.first().map_or(self.primitives.len(), |p| p.first as usize)
    }

    /// Makes primitives `flat..` the prototypes `(first, len)` and places `instances` of
    /// them (the scene BVH is rebuilt over the rest).
    pub fn set_instances(&mut self, prototypes: &[(u32, u32)], instances: Vec<Instance>) {
        self.prototypes = prototypes
            .iter()
            .map(|&(first, len)| Prototype {
                first,
                len,
                bvh: Bvh::build(&self.primitives[first as usize..(first + len) as usize]),
            })
            .collect();
        self.bvh = Bvh::build(&self.primitives[..self.flat()]);
        let boxes: Vec<Aabb> = instances
            .iter()
            .map(|i| {
                let p = &self.prototypes[i.prototype as usize];
                let b = self.primitives[p.first as usize..(p.first + p.len) as usize]
                    .iter()
                    .fold(Aabb::EMPTY, |b, q| b.union(q.bounds()));
                b.transformed(&i.world_from_object)
            })
            .collect();
        self.instance_bvh = Bvh::build_boxes(&boxes);
        self.instances = instances;
    }

    /// The nearest (or with `any` the first) hit through an instance before `t_max`, in
    /// world space: the ray moved into the prototype's space, its direction normalised
    /// there (distances scale by its length), the hit moved back.
    fn intersect_instances(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        let (_, _, hit) = self.instance_bvh.traverse_with(ray, t_max, any, |i, t_max| {
            let inst = &self.instances[i as usize];
            let proto = &self.prototypes[inst.prototype as usize];
            let d = inst.object_from_world.transform_vector3(ray.d);
            let scale = d.length();
            if !(scale > 0.0 && scale.is_finite()) {
                return None;
            }
            let local = Ray { o: inst.object_from_world.transform_point3(ray.o), d: d / scale };
            let prims = &self.primitives[proto.first as usize..(proto.first + proto.len) as usize];
            let (j, t, bary) = proto.bvh.distance(&local, t_max * scale, any)?;
            let h = prims[j as usize].hit_at(&local, t, bary, proto.first + j);
            let normal = |n: Vec3| inst.object_from_world.transpose().transform_vector3(n).normalize_or(n);
            let world = Hit {
                t: h.t / scale,
                p: inst.world_from_object.transform_point3(h.p),
                ng: normal(h.ng),
                ns: normal(h.ns),
                instance: i,
                ..h
            };
            Some((world.t, world))
        })?;
        Some(hit)
    }

    /// The surface coordinates of a hit (for textures), in the prototype's space for an
    /// instanced one.
    #[must_use]
    pub fn uv(&self, hit: &Hit) -> glam::Vec2 {
        let (local, _) = self.in_object_space(hit);
        let (local, _) = self.in_sphere_space(&local);
        crate::texture::surface_uv(&self.primitives[hit.prim as usize], &local, self.uv_of(hit))
    }

    /// A hit on a turned sphere with its point turned back into the sphere's own
    /// orientation, and that orientation; other hits unchanged.
    fn in_sphere_space(&self, hit: &Hit) -> (Hit, Option<glam::Mat3>) {
        let frame = self.sphere_frames.get(hit.prim as usize).copied().flatten();
        match (frame, &self.primitives[hit.prim as usize]) {
            (Some(m), Primitive::Sphere { center, .. }) => {
                (Hit { p: *center + m.transpose() * (hit.p - *center), ..*hit }, Some(m))
            }
            _ => (*hit, None),
        }
    }

    /// The surface's `dp/du` at a hit, in world space (the instance's transform applied to
    /// the prototype's): the tangent the shading frame is built from
    /// ([`crate::geometry::Frame::from_normal_tangent`]).
    #[must_use]
    pub fn dpdu(&self, hit: &Hit) -> Vec3 {
        let (local, inst) = self.in_object_space(hit);
        let (local, frame) = self.in_sphere_space(&local);
        let dpdu = self.primitives[hit.prim as usize].dpdu(&local, self.uv_of(hit));
        let dpdu = frame.map_or(dpdu, |m| m * dpdu);
        inst.map_or(dpdu, |i| i.world_from_object.transform_vector3(dpdu))
    }

    /// The mesh `uv` of a hit's primitive, if it has any.
    fn uv_of(&self, hit: &Hit) -> Option<&[glam::Vec2; 3]> {
        self.uvs.get(hit.prim as usize).and_then(Option::as_ref)
    }

    /// A hit with its point in its primitive's own space (a prototype's, for an instanced
    /// one), and the instance.
    fn in_object_space(&self, hit: &Hit) -> (Hit, Option<&Instance>) {
        match self.instances.get(hit.instance as usize) {
            Some(inst) => (Hit { p: inst.object_from_world.transform_point3(hit.p), ..*hit }, Some(inst)),
            None => (*hit, None),
        }
    }

    /// The material of primitive `prim`.
    #[must_use]
    #[inline]
    pub fn material_of(&self, prim: u32) -> &Material {
        &self.materials[self.objects[prim as usize].material as usize]
    }

    /// Renders from now on spectrally, colours lifted with `lift`. Fails where a
    /// material's model cannot take its Fresnel per wavelength.
    pub fn render_spectrally(&mut self, lift: crate::spectral::Lift) -> Result<(), String> {
        self.spectral = Some(Arc::new(crate::spectral::scene::SpectralScene::new(self, lift)?));
        Ok(())
    }

    /// The index of primitive `prim`'s material.
    #[must_use]
    #[inline]
    pub fn material_index(&self, prim: u32) -> u32 {
        self.objects[prim as usize].material
    }

    /// Whether the segment from `ray.o` to distance `t_max` is blocked.
    #[must_use]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.bvh.occluded(ray, t_max)
            || (!self.instances.is_empty() && self.intersect_instances(ray, t_max, true).is_some())
    }

    /// Rebuilds every conductor and rough dielectric, coated bases and roughness-mapped
    /// ones included (the command line's `--model` / `--alpha` overrides). A roughness map
    /// keeps its textures unless `fixed_roughness` (an `--alpha` given): then the material
    /// becomes the plain one `f` builds from its base.
    pub fn override_conductors(
        &mut self,
        fixed_roughness: bool,
        f: &dyn Fn(&Conductor) -> Result<Conductor, ParamError>,
    ) -> Result<(), ParamError> {
        for m in &mut self.materials {
            match m {
                Material::Conductor(c) => *c = f(c)?,
                Material::TexturedRoughness(t) if fixed_roughness => *m = Material::Conductor(f(&t.base)?),
                Material::TexturedRoughness(t) => t.base = f(&t.base)?,
                Material::Coated(coated) => {
                    // The coat takes the model too (a dielectric: the closure gives it the
                    // model's glass), but keeps its own roughness.
                    let coat = match &coated.coat {
                        Some(c) => {
                            let new = f(c)?;
                            Some(if fixed_roughness {
                                let mut params = new.params;
                                params.microfacet = c.params.microfacet;
                                Conductor::new(new.model, params, new.options)?
                            } else {
                                new
                            })
                        }
                        None => None,
                    };
                    let base = coated.base.as_ref().map(f).transpose()?;
                    *coated = coated.with_layers(coat, base)?;
                }
                _ => {}
            }
        }
        Ok(())
    }
}
