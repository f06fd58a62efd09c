//! A scene's colours as spectra: what the scene file said spectrally ([`SceneSpectra`],
//! the builder's record), and, at render time, every material, light and emitter lifted
//! once ([`SpectralScene`]) so that a path vertex only evaluates spectra at its
//! wavelengths.

use super::{Film, Lift, Spectrum, Wavelengths};
use crate::scene::{BsdfSlot, Environment, Light, Material, Scene};
use multibounce::models::Model;
use multibounce::{Bsdf, Fresnel, Rgb};
use std::sync::Arc;

/// What a scene file gave spectrally where its RGB value is only a stand-in (named
/// spectra, files, wavelength-value pairs, blackbodies), by role; `None` everywhere else
/// (the RGB value is lifted).
#[derive(Clone, Debug, Default)]
pub struct SceneSpectra {
    /// By material index.
    pub materials: Vec<MaterialSpectra>,
    /// By light index, for the lights the file declares (point, spot, distant).
    pub lights: Vec<Option<Spectrum>>,
    /// A constant environment's radiance.
    pub environment: Option<Spectrum>,
    /// The film's imaging ratio (ISO / 100 times the exposure time).
    pub film: Film,
}

/// A material's spectral inputs.
#[derive(Clone, Debug, Default)]
pub struct MaterialSpectra {
    /// A conductor's (or a coated conductor's base's) complex index, already relative to
    /// a coat where there is one.
    pub eta: Option<Spectrum>,
    pub k: Option<Spectrum>,
    /// A dielectric's index where it varies with wavelength (dispersion).
    pub dispersive_eta: Option<Spectrum>,
}

/// How one material's BSDF is made at a path's wavelengths.
#[derive(Clone, Debug)]
enum Spectral {
    /// Nothing about it depends on the wavelength (a smooth dielectric, `F = 1`).
    Same,
    Diffuse(Spectrum),
    /// A texture's texels, lifted as reflectances at each hit.
    TexturedDiffuse,
    /// A microfacet model with a conductor's Fresnel.
    Conductor {
        eta: Spectrum,
        k: Spectrum,
    },
    /// Schlick's Fresnel with a reflectance at normal incidence.
    Schlick(Spectrum),
    /// A dielectric whose index varies: the first wavelength's, the others terminated.
    Dispersive(Spectrum),
    /// A coat over a base: the base's colour and the slab's albedo.
    Coated {
        base: Box<Spectral>,
        albedo: Spectrum,
    },
}

/// The scene's colours lifted to spectra, ready for paths.
#[derive(Debug)]
pub struct SpectralScene {
    lift: Lift,
    materials: Vec<Spectral>,
    emission: Vec<Option<Spectrum>>,
    lights: Vec<Option<Spectrum>>,
    environment: Option<Spectrum>,
    pub film: Film,
}

/// Conductor `c`'s model with another Fresnel, by value (`None` for a model that holds
/// tables and is not built per hit).
fn with_fresnel(c: &crate::scene::Conductor, fresnel: Fresnel) -> Option<Model> {
    let mut params = c.params;
    params.fresnel = fresnel;
    multibounce::models::build_value(c.model, params, c.options).ok().flatten()
}

/// A model's Fresnel as spectra.
fn fresnel_spectral(f: &Fresnel, lift: &Lift, given: &MaterialSpectra) -> Spectral {
    match f {
        Fresnel::One => Spectral::Same,
        Fresnel::Schlick { f0 } => Spectral::Schlick(lift.albedo(*f0)),
        Fresnel::Conductor { eta, k } => Spectral::Conductor {
            eta: given.eta.clone().unwrap_or_else(|| lift.unbounded(*eta)),
            k: given.k.clone().unwrap_or_else(|| lift.unbounded(*k)),
        },
        Fresnel::Dielectric { .. } => match &given.dispersive_eta {
            Some(s) => Spectral::Dispersive(s.clone()),
            None => Spectral::Same,
        },
    }
}

impl SpectralScene {
    /// Lifts `scene`'s colours with `lift`. Fails, naming the material, where a model
    /// cannot take its Fresnel per wavelength (those that tabulate it: `kulla-conty`,
    /// `turquin`, `tabulated`).
    pub fn new(scene: &Scene, lift: Lift) -> Result<Self, String> {
        let s = &scene.spectra;
        let none = MaterialSpectra::default();
        let mut materials = Vec::with_capacity(scene.materials.len());
        for (i, m) in scene.materials.iter().enumerate() {
            let given = s.materials.get(i).unwrap_or(&none);
            let shared = |c: &crate::scene::Conductor| -> Result<(), String> {
                match with_fresnel(c, c.params.fresnel) {
                    Some(_) => Ok(()),
                    None => Err(format!(
                        "material {i}: model '{}' tabulates its Fresnel and cannot take one per wavelength; render with --color rgb",
                        c.model
                    )),
                }
            };
            materials.push(match m {
                Material::Conductor(c) => {
                    let f = fresnel_spectral(&c.params.fresnel, &lift, given);
                    if !matches!(f, Spectral::Same) {
                        shared(c)?;
                    }
                    f
                }
                Material::TexturedRoughness(t) => fresnel_spectral(&t.base.params.fresnel, &lift, given),
                Material::Diffuse(d) => Spectral::Diffuse(lift.albedo(d.albedo)),
                Material::TexturedDiffuse(_) => Spectral::TexturedDiffuse,
                Material::Dielectric(_) => match &given.dispersive_eta {
                    Some(e) => Spectral::Dispersive(e.clone()),
                    None => Spectral::Same,
                },
                Material::Coated(c) => {
                    let base = match &c.base {
                        Some(b) => {
                            shared(b)?;
                            fresnel_spectral(&b.params.fresnel, &lift, given)
                        }
                        None => Spectral::Diffuse(lift.albedo(c.diffuse.unwrap_or(Rgb::ZERO))),
                    };
                    Spectral::Coated { base: Box::new(base), albedo: lift.albedo(c.layered.slab().albedo) }
                }
            });
        }
        let emission = scene
            .objects
            .iter()
            .map(|o| {
                let e = o.emission?;
                Some(o.emission_spectrum.as_deref().cloned().unwrap_or_else(|| lift.illuminant(e)))
            })
            .collect();
        let lights = scene
            .lights
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let rgb = match l {
                    Light::Point { intensity, .. } | Light::Spot { intensity, .. } => *intensity,
                    Light::Distant { radiance, .. } => *radiance,
                    Light::Area { .. } | Light::Infinite => return None,
                };
                Some(s.lights.get(i).cloned().flatten().unwrap_or_else(|| lift.illuminant(rgb)))
            })
            .collect();
        let environment = match &scene.environment {
            Some(Environment::Constant(l)) => Some(s.environment.clone().unwrap_or_else(|| lift.illuminant(*l))),
            _ => None,
        };
        Ok(Self { lift, materials, emission, lights, environment, film: s.film })
    }

    /// Light `index`'s intensity (point, spot) or radiance (distant) at `wl`.
    #[must_use]
    #[inline]
    pub fn light(&self, index: usize, wl: &Wavelengths) -> Rgb {
        self.lights.get(index).and_then(Option::as_ref).map_or(Rgb::ZERO, |s| s.sample(wl))
    }

    /// Object `object`'s emitted radiance at `wl`.
    #[must_use]
    #[inline]
    pub fn emission(&self, object: u32, wl: &Wavelengths) -> Rgb {
        self.emission.get(object as usize).and_then(Option::as_ref).map_or(Rgb::ZERO, |s| s.sample(wl))
    }

    /// The environment's radiance from `d` at `wl`.
    #[must_use]
    #[inline]
    pub fn environment(&self, env: &Environment, d: glam::Vec3, wl: &Wavelengths) -> Rgb {
        match (env, &self.environment) {
            (Environment::Constant(_), Some(s)) => s.sample(wl),
            _ => self.lift.illuminant_at(env.radiance(d), wl),
        }
    }

    /// Material `index`'s BSDF at `wl` (built in `slot` where it depends on them; a
    /// dispersive one terminates the secondary wavelengths).
    #[must_use]
    pub fn bsdf_at<'a>(
        &self,
        index: u32,
        material: &'a Material,
        uv: impl FnOnce() -> glam::Vec2,
        wl: &mut Wavelengths,
        slot: &'a mut BsdfSlot,
    ) -> &'a dyn Bsdf {
        let Some(spectral) = self.materials.get(index as usize) else {
            return material.bsdf_at(uv, slot);
        };
        match (spectral, material) {
            (Spectral::Same, m) => m.bsdf_at(uv, slot),
            (Spectral::Diffuse(s), _) => {
                slot.lambertian.albedo = s.sample(wl);
                &slot.lambertian
            }
            (Spectral::TexturedDiffuse, Material::TexturedDiffuse(t)) => {
                slot.lambertian.albedo = self.lift.albedo_at(t.eval(uv()).clamp(Rgb::ZERO, Rgb::ONE), wl);
                &slot.lambertian
            }
            (Spectral::Dispersive(eta), Material::Dielectric(_)) => {
                wl.terminate_secondary();
                slot.dielectric.eta = eta.eval(wl.lambda[0]);
                &slot.dielectric
            }
            (f, Material::Conductor(c)) => {
                let Some(fresnel) = self.fresnel(f, wl) else {
                    return material.bsdf_at(uv, slot);
                };
                slot.model = with_fresnel(c, fresnel);
                slot.model.as_ref().map_or(c.brdf.as_ref(), |m: &Model| m)
            }
            (f, Material::TexturedRoughness(t)) => {
                let fresnel = self.fresnel(f, wl);
                slot.model = t.model_at_with(uv(), fresnel);
                slot.model.as_ref().map_or(t.base.brdf.as_ref(), |m: &Model| m)
            }
            (Spectral::Coated { base, albedo }, Material::Coated(c)) => {
                let bottom: Arc<dyn Bsdf> = match (base.as_ref(), &c.base) {
                    (Spectral::Diffuse(s), _) => Arc::new(multibounce::materials::Lambertian { albedo: s.sample(wl) }),
                    (f, Some(b)) => match self.fresnel(f, wl).and_then(|fresnel| with_fresnel(b, fresnel)) {
                        Some(m) => Arc::new(m),
                        None => b.brdf.clone(),
                    },
                    _ => return material.bsdf_at(uv, slot),
                };
                slot.layered =
                    c.layered.with_bottom_and_albedo(bottom, albedo.sample(wl).clamp(Rgb::ZERO, Rgb::ONE)).ok();
                match &slot.layered {
                    Some(l) => l,
                    None => material.bsdf(),
                }
            }
            (_, m) => m.bsdf_at(uv, slot),
        }
    }

    /// The Fresnel of a microfacet material at `wl` (`None`: it does not vary; a
    /// dispersive dielectric terminates the secondary wavelengths).
    fn fresnel(&self, f: &Spectral, wl: &mut Wavelengths) -> Option<Fresnel> {
        match f {
            Spectral::Conductor { eta, k } => Some(Fresnel::Conductor { eta: eta.sample(wl), k: k.sample(wl) }),
            Spectral::Schlick(f0) => Some(Fresnel::Schlick { f0: f0.sample(wl).clamp(Rgb::ZERO, Rgb::ONE) }),
            Spectral::Dispersive(eta) => {
                wl.terminate_secondary();
                Some(Fresnel::Dielectric { eta: eta.eval(wl.lambda[0]) })
            }
            _ => None,
        }
    }
}

/// A path's view of the spectral scene: its wavelengths.
#[derive(Clone, Copy, Debug)]
pub struct AtWavelengths<'a> {
    pub scene: &'a SpectralScene,
    pub wl: Wavelengths,
}

impl crate::light::Radiance for AtWavelengths<'_> {
    #[inline]
    fn light(&self, index: usize, _: Rgb) -> Rgb {
        self.scene.light(index, &self.wl)
    }

    #[inline]
    fn emission(&self, object: u32, _: Rgb) -> Rgb {
        self.scene.emission(object, &self.wl)
    }

    #[inline]
    fn environment(&self, env: &Environment, d: glam::Vec3) -> Rgb {
        self.scene.environment(env, d, &self.wl)
    }
}
