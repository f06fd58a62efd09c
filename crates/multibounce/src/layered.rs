//! A layered BSDF: a dielectric coating over a base, with an optional homogeneous medium
//! between them (pbrt-v4's `coateddiffuse` and `coatedconductor`; the scattering model of
//! its `LayeredBxDF`, written from the description in Pharr, Jakob and Humphreys,
//! *Physically Based Rendering*, 4th edition, section 14.3; docs/MODEL.md section 6d).
//!
//! | parameter | pbrt-v4 default | meaning |
//! |-----------|-----------------|---------|
//! | `top` | | the coating: any dielectric of this crate ([`crate::materials::SmoothDielectric`], `single` or `heitz2016` with a dielectric Fresnel); +z outside |
//! | `bottom` | | the base, seen from inside the coating: any reflection model (Lambertian, a conductor model) |
//! | `thickness` | 0.01 | of the slab, in mean free paths of the medium (extinction 1) |
//! | `albedo` | 0 | single-scattering albedo of the medium (0: absorbing only, `exp(-thickness / |cos|)` per crossing) |
//! | `g` | 0 | Henyey-Greenstein asymmetry of the medium |
//! | `max_depth` | 10 | scattering events inside the slab per path |
//! | `samples` | 1 | independent paths averaged per eval |
//!
//! Eval is a stochastic estimator: a path from `wi` enters through the coating by
//! sampling it; the light's side is reached from every vertex inside (at the base and in
//! the medium) through a direction `x` sampled from the coating for `wo` (importance
//! transport: its weight is `f_top(x, wo) |x.z| / p(x)`, the adjoint of the exit). Paths
//! that leave through the coating by sampling are not counted in eval (the connections
//! count them), so no MIS is needed and the estimator is unbiased; with a smooth coating
//! both the entry and the exit are deterministic up to the Fresnel choice. Sample walks the
//! same slab by sampling every event; it returns the coating's delta reflection as a
//! specular sample and every other exit with this model's MIS pdf (`pdf_is_density:
//! false`, as pbrt-v4's `pdfIsProportional`). Reflection only: `wi` and `wo` above.

use crate::bsdf::LocalModel;
use crate::bsdf::{Bsdf, BsdfFlags, BsdfSample, SampleValues, TransportMode, add_order};
use crate::error::ParamError;
use crate::sampling::{Stream, exponential, uniform};
use crate::spectrum::Rgb;
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI};
use std::sync::Arc;

/// A coating over a base. See the module documentation.
#[derive(Clone)]
pub struct Layered {
    top: Arc<dyn Bsdf>,
    bottom: Arc<dyn Bsdf>,
    thickness: f32,
    albedo: Rgb,
    g: f32,
    max_depth: u32,
    samples: u32,
}

/// The slab between a [`Layered`] coating and its base, with pbrt-v4's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    /// In mean free paths of the medium, `> 0` and finite.
    pub thickness: f32,
    /// Single-scattering albedo of the medium, each channel in `[0, 1]`.
    pub albedo: Rgb,
    /// Henyey-Greenstein asymmetry, in `(-1, 1)`.
    pub g: f32,
    /// Scattering events per path, `1..=1000`.
    pub max_depth: u32,
    /// Independent paths averaged per eval, `1..=1000`.
    pub samples: u32,
}

impl Default for Slab {
    fn default() -> Self {
        Self { thickness: 0.01, albedo: Rgb::ZERO, g: 0.0, max_depth: 10, samples: 1 }
    }
}

impl Layered {
    /// A coating `top` (a dielectric: it must transmit) over a base `bottom` (it must
    /// reflect only), with the slab between; every parameter checked.
    pub fn new(top: Arc<dyn Bsdf>, bottom: Arc<dyn Bsdf>, slab: Slab) -> Result<Self, ParamError> {
        let range = |name, value: f64, accepted| ParamError::OutOfRange { name, value, accepted };
        if !top.flags().contains(BsdfFlags::TRANSMISSION) {
            return Err(ParamError::Malformed {
                what: "coating",
                value: top.name().to_string(),
                expected: "a dielectric (a BSDF that transmits)",
            });
        }
        if bottom.flags().contains(BsdfFlags::TRANSMISSION) {
            return Err(ParamError::Malformed {
                what: "coated base",
                value: bottom.name().to_string(),
                expected: "a reflection model",
            });
        }
        let Slab { thickness, albedo, g, max_depth, samples } = slab;
        if !(thickness > 0.0 && thickness.is_finite()) {
            return Err(range("slab thickness", f64::from(thickness), "a finite value > 0"));
        }
        if !(albedo.min_element() >= 0.0 && albedo.max_element() <= 1.0) {
            return Err(range("slab albedo", f64::from(albedo.max_element()), "each channel in [0, 1]"));
        }
        if !(g > -1.0 && g < 1.0) {
            return Err(range("slab g", f64::from(g), "a value in (-1, 1)"));
        }
        for (name, v) in [("slab max depth", max_depth), ("slab samples", samples)] {
            if !(1..=1000).contains(&v) {
                return Err(range(name, f64::from(v), "an integer in 1..=1000"));
            }
        }
        Ok(Self { top, bottom, thickness, albedo, g, max_depth, samples })
    }

    /// The same coating over another base, with the slab's albedo `albedo` (a renderer's
    /// per-wavelength colours), checked as [`Layered::new`] checks them.
    pub fn with_bottom_and_albedo(&self, bottom: Arc<dyn Bsdf>, albedo: Rgb) -> Result<Self, ParamError> {
        Self::new(self.top.clone(), bottom, Slab { albedo, ..self.slab() })
    }

    /// The same slab between another coat and base (checked as [`Layered::new`] checks
    /// them).
    pub fn with_top_and_bottom(&self, top: Arc<dyn Bsdf>, bottom: Arc<dyn Bsdf>) -> Result<Self, ParamError> {
        Self::new(top, bottom, self.slab())
    }

    /// The coating.
    #[must_use]
    pub fn top(&self) -> &Arc<dyn Bsdf> {
        &self.top
    }

    /// The base.
    #[must_use]
    pub fn bottom(&self) -> &Arc<dyn Bsdf> {
        &self.bottom
    }

    /// The slab between the coat and the base.
    #[must_use]
    pub fn slab(&self) -> Slab {
        Slab {
            thickness: self.thickness,
            albedo: self.albedo,
            g: self.g,
            max_depth: self.max_depth,
            samples: self.samples,
        }
    }
}

impl std::fmt::Debug for Layered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Layered({} over {}, thickness {}, albedo {:?}, g {}, max depth {}, {} samples)",
            self.top.name(),
            self.bottom.name(),
            self.thickness,
            self.albedo.to_array(),
            self.g,
            self.max_depth,
            self.samples
        )
    }
}

/// Henyey-Greenstein phase function of the angle between travel directions, `cos`.
#[inline]
fn hg(cos: f32, g: f32) -> f32 {
    let d = 1.0 + g * g - 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * PI * d * d.max(1e-12).sqrt())
}

/// A travel direction scattered from `d` by Henyey-Greenstein (sampled exactly: the
/// weight is 1).
fn sample_hg(d: Vec3, g: f32, u1: f32, u2: f32) -> Vec3 {
    let cos = if g.abs() < 1e-3 {
        1.0 - 2.0 * u1
    } else {
        let s = (1.0 - g * g) / (1.0 + g - 2.0 * g * u1);
        ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
    };
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let (sin_p, cos_p) = crate::sampling::sin_cos_turns(u2);
    let (t, b) = d.any_orthonormal_pair();
    (sin * cos_p * t + sin * sin_p * b + cos * d).normalize()
}

/// Where a path is inside the slab: height (0 the base, `thickness` the coating), travel
/// direction, throughput.
struct Walk {
    z: f32,
    d: Vec3,
    beta: Rgb,
}

/// What happens next to a walk.
enum Event {
    /// A scattering in the medium at the walk's new height.
    Medium,
    /// The walk reached the base (`d.z < 0`) or the coating (`d.z > 0`).
    Interface,
}

impl Layered {
    /// Flies the walk to its next event (the medium's free flight, or the interface ahead,
    /// with the transmittance when the medium only absorbs).
    fn fly(&self, w: &mut Walk, rng: &mut Stream) -> Event {
        let target = if w.d.z < 0.0 { 0.0 } else { self.thickness };
        let dist = ((target - w.z) / w.d.z).max(0.0);
        if self.albedo.max_element() > 0.0 {
            let t = exponential(rng, 1.0);
            if t < dist {
                w.z = (w.z + t * w.d.z).clamp(0.0, self.thickness);
                w.beta *= self.albedo;
                return Event::Medium;
            }
        } else {
            w.beta *= (-dist).exp();
        }
        w.z = target;
        Event::Interface
    }

    /// Transmittance between height `z` and the coating along `x` (the unscattered
    /// fraction: in a scattering medium the rest is other paths).
    fn to_top(&self, z: f32, x: Vec3) -> f32 {
        (-(self.thickness - z) / x.z.abs()).exp()
    }

    /// Russian roulette after three events: `false` ends the walk.
    fn survive(&self, depth: u32, w: &mut Walk, rng: &mut Stream) -> bool {
        if depth < 3 {
            return true;
        }
        let q = w.beta.max_element().min(1.0);
        if q >= 0.25 {
            return true;
        }
        if uniform(rng) < q {
            w.beta /= q;
            true
        } else {
            false
        }
    }

    /// One path's estimate of `f(wi, wo)` (radiance transport, `wi` towards the viewer),
    /// without the coating's own reflection.
    fn path(&self, wi: Vec3, wo: Vec3, rng: &mut Stream) -> Rgb {
        // Into the slab from wi, and the exit towards wo (adjoint: importance).
        let Some(enter) = self.top.as_local().sample_local(wi, SampleValues::draw(rng), TransportMode::Radiance, rng)
        else {
            return Rgb::ZERO;
        };
        let Some(exit) = self.top.as_local().sample_local(wo, SampleValues::draw(rng), TransportMode::Importance, rng)
        else {
            return Rgb::ZERO;
        };
        if !(enter.wo.z < 0.0 && exit.wo.z < 0.0) {
            return Rgb::ZERO; // reflected at the coating: no path through the slab this time
        }
        let x = exit.wo; // the light's travel direction inside, downward
        let mut w = Walk { z: self.thickness, d: enter.wo, beta: enter.weight };
        let mut f = Rgb::ZERO;
        for depth in 0..self.max_depth {
            match self.fly(&mut w, rng) {
                Event::Medium => {
                    // Connect: the light comes down along x, scatters into -d. In a volume
                    // there is no cosine: exit.weight / |x.z| is f_top / p.
                    let phase = hg(w.d.dot(-x), self.g);
                    f += w.beta * exit.weight * (phase * self.to_top(w.z, x) / x.z.abs());
                    w.d = sample_hg(w.d, self.g, uniform(rng), uniform(rng));
                }
                Event::Interface if w.d.z < 0.0 => {
                    // The base, seen from inside: view -d, light -x, both up.
                    let fb = self.bottom.as_local().eval_local(-w.d, -x, TransportMode::Radiance, rng, &mut []);
                    f += w.beta * fb * exit.weight * self.to_top(0.0, x);
                    let Some(s) = self.bottom.as_local().sample_local(
                        -w.d,
                        SampleValues::draw(rng),
                        TransportMode::Radiance,
                        rng,
                    ) else {
                        break;
                    };
                    if !(s.wo.z > 0.0) {
                        break;
                    }
                    w.beta *= s.weight;
                    w.d = s.wo;
                }
                Event::Interface => {
                    // The coating from inside: reflect back down, or leave (counted by the
                    // connections, so the path ends).
                    let Some(s) =
                        self.top.as_local().sample_local(-w.d, SampleValues::draw(rng), TransportMode::Radiance, rng)
                    else {
                        break;
                    };
                    if !(s.wo.z < 0.0) {
                        break;
                    }
                    w.beta *= s.weight;
                    w.d = s.wo;
                }
            }
            if !w.beta.is_finite() || !self.survive(depth, &mut w, rng) {
                break;
            }
        }
        f
    }

    /// The kind of the slab's lobe: glossy, and diffuse over a diffuse base.
    fn lobe(&self) -> BsdfFlags {
        if self.bottom.flags().contains(BsdfFlags::DIFFUSE) {
            BsdfFlags::GLOSSY | BsdfFlags::DIFFUSE
        } else {
            BsdfFlags::GLOSSY
        }
    }

    /// `f(wi, wo)` in radiance transport: the coating's reflection plus the slab.
    fn eval_radiance(&self, wi: Vec3, wo: Vec3, rng: &mut Stream) -> Rgb {
        let top = self.top.as_local().eval_local(wi, wo, TransportMode::Radiance, rng, &mut []);
        let n = self.samples.max(1);
        let slab = (0..n).fold(Rgb::ZERO, |acc, _| acc + self.path(wi, wo, rng)) / n as f32;
        top + slab
    }
}

impl LocalModel for Layered {
    fn name(&self) -> &'static str {
        "layered"
    }

    fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::STOCHASTIC | self.lobe()
    }

    fn max_bounces(&self) -> u32 {
        self.max_depth
    }

    fn eval_local(&self, wi: Vec3, wo: Vec3, mode: TransportMode, rng: &mut Stream, orders: &mut [Rgb]) -> Rgb {
        if !(wi.z > 0.0 && wo.z > 0.0) {
            return Rgb::ZERO;
        }
        // Importance transport is the adjoint: the same estimator with the roles swapped.
        let f = if mode == TransportMode::Importance {
            self.eval_radiance(wo, wi, rng)
        } else {
            self.eval_radiance(wi, wo, rng)
        };
        add_order(orders, 1, f);
        f
    }

    fn sample_local(&self, wi: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        if !(wi.z > 0.0) {
            return None;
        }
        let first = self.top.as_local().sample_local(wi, u, mode, rng)?;
        if first.wo.z > 0.0 {
            // Reflected by the coating: a delta lobe stays specular, a rough one takes this
            // model's MIS pdf.
            let mut s = first;
            if !s.lobe.contains(BsdfFlags::SPECULAR) {
                s.pdf = self.pdf_local(wi, s.wo, mode);
                s.pdf_is_density = false;
            }
            return Some(s);
        }
        let mut w = Walk { z: self.thickness, d: first.wo, beta: first.weight };
        for depth in 0..self.max_depth {
            match self.fly(&mut w, rng) {
                Event::Medium => w.d = sample_hg(w.d, self.g, uniform(rng), uniform(rng)),
                Event::Interface if w.d.z < 0.0 => {
                    let s = self.bottom.as_local().sample_local(-w.d, SampleValues::draw(rng), mode, rng)?;
                    if !(s.wo.z > 0.0) {
                        return None;
                    }
                    w.beta *= s.weight;
                    w.d = s.wo;
                }
                Event::Interface => {
                    let s = self.top.as_local().sample_local(-w.d, SampleValues::draw(rng), mode, rng)?;
                    w.beta *= s.weight;
                    if s.wo.z > 0.0 {
                        let weight = w.beta;
                        let pdf = self.pdf_local(wi, s.wo, mode);
                        let lobe = BsdfFlags::REFLECTION | self.lobe();
                        return (weight.is_finite() && pdf > 0.0).then_some(BsdfSample {
                            wo: s.wo,
                            weight,
                            pdf,
                            pdf_is_density: false,
                            lobe,
                            bounces: depth + 1,
                            eta: 1.0,
                        });
                    }
                    w.d = s.wo;
                }
            }
            if !w.beta.is_finite() || !self.survive(depth, &mut w, rng) {
                return None;
            }
        }
        None
    }

    /// The MIS pdf: half the coating's own reflection density, half a cosine lobe.
    fn pdf_local(&self, wi: Vec3, wo: Vec3, _: TransportMode) -> f32 {
        if !(wi.z > 0.0 && wo.z > 0.0) {
            return 0.0;
        }
        0.5 * self.top.as_local().pdf_local(wi, wo, TransportMode::Radiance) + 0.5 * wo.z * FRAC_1_PI
    }
}
