//! # multibounce-render
//!
//! A small CPU path tracer that shows the `multibounce` BRDF models on real scenes:
//! spheres and triangle meshes in a BVH, conductors (any model), diffuse and smooth
//! dielectric materials, point, distant, area and infinite lights, built-in scenes and a
//! pbrt-v4 subset, and EXR / PNG / PFM output.

pub mod builtin;
mod bvh8;
pub mod envmap;
pub mod filter;
pub mod geometry;
pub mod image_io;
pub mod integrator;
pub mod light;
pub mod pbrt;
pub mod sampler;
pub mod scene;
pub mod spectral;
pub mod subdivision;
pub mod texture;
pub mod traversal;
mod wide;

pub use filter::{Filter, FilterKind};
pub use integrator::{Accumulation, ExactSum, RenderSettings, Stats, luminance, render, render_into};
pub use sampler::PixelSampler;
pub use scene::{Camera, Conductor, Environment, Light, Material, Object, Scene};
