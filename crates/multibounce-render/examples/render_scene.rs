//! Render a built-in scene from code: `cargo run --release -p multibounce-render --example render_scene`.
//!
//! Renders the `spheres` scene at a small size with `cui2023` and writes `spheres.png`
//! (sRGB) and `spheres.exr` (linear) into the system's temporary folder.

use multibounce::ModelKind;
use multibounce_render::builtin::{self, ModelChoice};
use multibounce_render::image_io::{self, Image};
use multibounce_render::{RenderSettings, render};
use std::sync::atomic::AtomicBool;

fn main() -> Result<(), String> {
    let choice = ModelChoice { model: ModelKind::Cui2023, ..ModelChoice::default() };
    let mut scene = builtin::scene("spheres", &choice, None)?;
    (scene.width, scene.height) = (320, 120);
    let settings = RenderSettings { spp: 16, time: None, seed: 1, max_depth: scene.max_depth };
    let (acc, stats) = render(&scene, &settings, &|_| {}, &AtomicBool::new(false));
    let image = Image { width: scene.width, height: scene.height, pixels: acc.image() };
    let dir = std::env::temp_dir();
    for name in ["spheres.png", "spheres.exr"] {
        image_io::write(&image, &dir.join(name), 0.0, &[])?;
    }
    println!(
        "{} spp in {:.2} s ({:.2} M samples/s); wrote spheres.png and spheres.exr in {}",
        stats.spp,
        stats.wall_seconds,
        stats.samples_per_second * 1e-6,
        dir.display()
    );
    Ok(())
}
