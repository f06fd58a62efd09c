//! Built-in scenes (no files needed): `spheres`, `furnace`, `paper`, `mis`, `glass`.
//!
//! World space is z-up. Every conductor uses the model chosen on the command line; each
//! scene picks its own metal and roughness (overridden by `--alpha`). Their paths draw
//! [`PIXEL_SAMPLER`]'s values, as pbrt-v4's scenes do by default.

use crate::geometry::Primitive;
use crate::sampler::PixelSampler;
use crate::scene::{Camera, Conductor, Environment, Material, Object, Scene};
use glam::{Mat3, Vec3};
use multibounce::bsdf::DEFAULT_MAX_BOUNCES;
use multibounce::models::{ModelKind, Options};
use multibounce::{Distribution, Fresnel, Microfacet, Params, Rgb};

/// Names of the built-in scenes, default first.
pub const BUILTIN_SCENES: [&str; 5] = ["spheres", "furnace", "paper", "mis", "glass"];

/// The sample values of the built-in scenes: Sobol' points, the counterpart of pbrt-v4's
/// default `zsobol`. At equal time they lower the MSE of the default scene to 0.60x that
/// of independent values (`docs/RESULTS.md`, "Pixel samplers"); the BSDFs' own walks
/// keep their independent streams.
pub const PIXEL_SAMPLER: PixelSampler = PixelSampler::Sobol;

/// The conductor model every metal of a scene uses.
#[derive(Clone, Debug)]
pub struct ModelChoice {
    pub model: ModelKind,
    pub options: Options,
    pub max_bounces: u32,
    pub distribution: Distribution,
}

impl Default for ModelChoice {
    fn default() -> Self {
        Self {
            model: ModelKind::default(),
            options: Options::default(),
            max_bounces: DEFAULT_MAX_BOUNCES,
            distribution: Distribution::Ggx,
        }
    }
}

impl ModelChoice {
    /// A conductor of this model with the given Fresnel and roughness.
    pub fn conductor(&self, fresnel: Fresnel, alpha: f32) -> Result<Material, String> {
        let mf = Microfacet::isotropic(self.distribution, alpha).map_err(|e| e.to_string())?;
        let params = Params::new(mf, fresnel).with_max_bounces(self.max_bounces).map_err(|e| e.to_string())?;
        Conductor::new(self.model, params, self.options).map(Material::Conductor).map_err(|e| e.to_string())
    }

    /// A rough dielectric of relative index `eta`, with the model the registry says
    /// scenes render glass with for this model ([`ModelKind::for_glass`]; the walk,
    /// `heitz2016`, for a conductor model).
    pub fn dielectric(&self, eta: f32, alpha: f32) -> Result<Material, String> {
        let mf = Microfacet::isotropic(self.distribution, alpha).map_err(|e| e.to_string())?;
        let fresnel = Fresnel::dielectric(eta).map_err(|e| e.to_string())?;
        let params = Params::new(mf, fresnel).with_max_bounces(self.max_bounces).map_err(|e| e.to_string())?;
        let model = self.model.for_glass(ModelKind::Heitz2016);
        Conductor::new(model, params, self.options.for_model(model)).map(Material::Conductor).map_err(|e| e.to_string())
    }
}

fn quad(c: [Vec3; 4]) -> [Primitive; 2] {
    [Primitive::Triangle { p: [c[0], c[1], c[2]], n: None }, Primitive::Triangle { p: [c[0], c[2], c[3]], n: None }]
}

fn sky() -> Environment {
    Environment::Sky {
        up: Vec3::Z,
        zenith: Rgb::new(0.35, 0.55, 1.0),
        horizon: Rgb::new(1.0, 0.98, 0.92),
        ground: Rgb::new(0.25, 0.23, 0.2),
    }
}

/// Builder collecting primitives with their objects.
#[derive(Default)]
struct Builder {
    prims: Vec<Primitive>,
    objects: Vec<Object>,
    materials: Vec<Material>,
}

impl Builder {
    fn material(&mut self, m: Material) -> u32 {
        self.materials.push(m);
        (self.materials.len() - 1) as u32
    }
    /// A large diffuse ground quad at z = 0.
    fn floor(&mut self, m: Material) {
        let floor = self.material(m);
        let c = [
            Vec3::new(-30.0, -30.0, 0.0),
            Vec3::new(30.0, -30.0, 0.0),
            Vec3::new(30.0, 30.0, 0.0),
            Vec3::new(-30.0, 30.0, 0.0),
        ];
        for p in quad(c) {
            self.add(p, floor, None);
        }
    }

    fn add(&mut self, p: Primitive, material: u32, emission: Option<Rgb>) {
        self.prims.push(p);
        self.objects.push(Object { material, emission, two_sided: false, reverse: false, emission_spectrum: None });
    }
}

/// A torus of major radius `big`, minor `small`, with smooth normals, rotated and moved.
fn torus(big: f32, small: f32, nu: usize, nv: usize, rot: Mat3, at: Vec3) -> Vec<Primitive> {
    let point = |i: usize, j: usize| {
        let (u, v) = (std::f32::consts::TAU * i as f32 / nu as f32, std::f32::consts::TAU * j as f32 / nv as f32);
        let n = Vec3::new(v.cos() * u.cos(), v.cos() * u.sin(), v.sin());
        let p = Vec3::new(big * u.cos(), big * u.sin(), 0.0) + small * n;
        (rot * p + at, rot * n)
    };
    let mut out = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            out.push(Primitive::Triangle { p: [a.0, b.0, c.0], n: Some([a.1, b.1, c.1]) });
            out.push(Primitive::Triangle { p: [a.0, c.0, d.0], n: Some([a.1, c.1, d.1]) });
        }
    }
    out
}

/// Builds a built-in scene. `alpha` overrides every conductor's roughness.
pub fn scene(name: &str, choice: &ModelChoice, alpha: Option<f32>) -> Result<Scene, String> {
    let mut scene = geometry_of(name, choice, alpha)?;
    scene.sampler = PIXEL_SAMPLER;
    Ok(scene)
}

/// The camera, shapes, materials and lights of built-in scene `name`.
fn geometry_of(name: &str, choice: &ModelChoice, alpha: Option<f32>) -> Result<Scene, String> {
    let mut b = Builder::default();
    match name {
        "spheres" => {
            // A roughness gradient of gold under a bright, neutral sky and a large soft
            // lamp, on a dark floor: the gold reads as gold, the view stays below the
            // horizon, and the soft lamp keeps the smooth spheres' caustics from
            // becoming fireflies at 32 spp.
            b.floor(Material::diffuse(Rgb::new(0.16, 0.15, 0.14)));
            let gold = Fresnel::preset("Au").map_err(|e| e.to_string())?;
            for (i, a) in [0.2f32, 0.4, 0.7, 1.0, 1.5].into_iter().enumerate() {
                let m = b.material(choice.conductor(gold, alpha.unwrap_or(a))?);
                b.add(Primitive::Sphere { center: Vec3::new(-2.4 + 1.2 * i as f32, 0.0, 0.5), radius: 0.5 }, m, None);
            }
            let lamp = b.material(Material::diffuse(Rgb::ZERO));
            b.add(
                Primitive::Sphere { center: Vec3::new(3.5, -4.5, 5.5), radius: 1.2 },
                lamp,
                Some(Rgb::new(6.0, 5.7, 5.2)),
            );
            let camera = Camera::look_at(Vec3::new(0.0, -7.5, 3.0), Vec3::new(0.0, 0.5, 0.4), Vec3::Z, 20.0);
            let sky = Environment::Sky {
                up: Vec3::Z,
                zenith: Rgb::new(0.75, 0.8, 0.9),
                horizon: Rgb::new(1.0, 0.96, 0.88),
                ground: Rgb::new(0.1, 0.1, 0.1),
            };
            Ok(Scene::new(camera, (560, 240), 32, 8, b.prims, b.objects, b.materials, vec![], Some(sky)))
        }
        "furnace" => {
            let m = b.material(choice.conductor(Fresnel::One, alpha.unwrap_or(1.0))?);
            b.add(Primitive::Sphere { center: Vec3::ZERO, radius: 1.0 }, m, None);
            let camera = Camera::look_at(Vec3::new(0.0, -4.0, 0.0), Vec3::ZERO, Vec3::Z, 34.0);
            Ok(Scene::new(
                camera,
                (128, 128),
                16,
                16,
                b.prims,
                b.objects,
                b.materials,
                vec![],
                Some(Environment::Constant(Rgb::ONE)),
            ))
        }
        "paper" => {
            b.floor(Material::diffuse(Rgb::splat(0.35)));
            let silver =
                b.material(choice.conductor(Fresnel::preset("Ag").map_err(|e| e.to_string())?, alpha.unwrap_or(1.0))?);
            let rot = Mat3::from_rotation_x(1.1) * Mat3::from_rotation_z(0.4);
            for p in torus(1.0, 0.38, 96, 48, rot, Vec3::new(-0.3, 0.0, 1.45)) {
                b.add(p, silver, None);
            }
            b.add(Primitive::Sphere { center: Vec3::new(1.35, -0.6, 0.55), radius: 0.55 }, silver, None);
            let camera = Camera::look_at(Vec3::new(0.5, -7.6, 3.0), Vec3::new(0.3, 0.0, 0.95), Vec3::Z, 30.0);
            Ok(Scene::new(camera, (400, 300), 32, 8, b.prims, b.objects, b.materials, vec![], Some(sky())))
        }
        "mis" => {
            // The MIS pdf comparison: a low-roughness aluminium torus under a sky and a
            // small bright light, where BRDF sampling and light sampling both matter.
            b.floor(Material::diffuse(Rgb::splat(0.3)));
            let al =
                b.material(choice.conductor(Fresnel::preset("Al").map_err(|e| e.to_string())?, alpha.unwrap_or(0.15))?);
            let rot = Mat3::from_rotation_x(1.2);
            for p in torus(1.0, 0.4, 96, 48, rot, Vec3::new(0.0, 0.0, 1.4)) {
                b.add(p, al, None);
            }
            let lamp = b.material(Material::diffuse(Rgb::ZERO));
            b.add(
                Primitive::Sphere { center: Vec3::new(-2.5, -3.0, 4.0), radius: 0.15 },
                lamp,
                Some(Rgb::splat(400.0)),
            );
            let camera = Camera::look_at(Vec3::new(0.0, -7.0, 2.8), Vec3::new(0.0, 0.0, 1.2), Vec3::Z, 30.0);
            Ok(Scene::new(camera, (320, 240), 32, 8, b.prims, b.objects, b.materials, vec![], Some(sky())))
        }
        "glass" => {
            // Rough glass (eta 1.5): a sphere and a torus over a checkered floor under a
            // sky, so that what the glass transmits has structure.
            let (light, dark) = (
                b.material(Material::diffuse(Rgb::splat(0.7))),
                b.material(Material::diffuse(Rgb::new(0.08, 0.1, 0.16))),
            );
            let n = 16;
            let size = 1.0;
            for i in 0..n {
                for j in 0..n {
                    let (x, y) = (-8.0 + size * i as f32, -6.0 + size * j as f32);
                    let c = [
                        Vec3::new(x, y, 0.0),
                        Vec3::new(x + size, y, 0.0),
                        Vec3::new(x + size, y + size, 0.0),
                        Vec3::new(x, y + size, 0.0),
                    ];
                    let m = if (i + j) % 2 == 0 { light } else { dark };
                    for p in quad(c) {
                        b.add(p, m, None);
                    }
                }
            }
            let glass = b.material(choice.dielectric(1.5, alpha.unwrap_or(0.3))?);
            b.add(Primitive::Sphere { center: Vec3::new(-1.1, 0.0, 0.8), radius: 0.8 }, glass, None);
            let rough = b.material(choice.dielectric(1.5, alpha.unwrap_or(0.6))?);
            let rot = Mat3::from_rotation_x(1.3) * Mat3::from_rotation_z(0.5);
            for p in torus(0.6, 0.25, 64, 32, rot, Vec3::new(1.2, 0.2, 0.75)) {
                b.add(p, rough, None);
            }
            let camera = Camera::look_at(Vec3::new(0.0, -6.0, 3.4), Vec3::new(0.0, 0.4, 0.45), Vec3::Z, 28.0);
            Ok(Scene::new(camera, (360, 240), 32, 12, b.prims, b.objects, b.materials, vec![], Some(sky())))
        }
        _ => Err(format!("unknown scene '{name}': expected one of {} or a .pbrt file", BUILTIN_SCENES.join(", "))),
    }
}
