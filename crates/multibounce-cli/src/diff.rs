//! `multibounce diff`: MSE, RMSE and relative MSE between two images, and a false-colour
//! map of the error.

use multibounce::Rgb;
use multibounce_render::image_io::{self, Image};
use serde_json::json;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct DiffArgs {
    /// The image to judge (.exr or .pfm).
    a: PathBuf,
    /// The reference (.exr or .pfm).
    b: PathBuf,
    /// Write a false-colour map of the per-pixel error: PNG with its colour bar (log
    /// scale over four decades below the largest error), or EXR / PFM of the colours.
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// A false-colour ramp (black, blue, magenta, red, yellow, white) for `t` in [0, 1].
fn ramp(t: f32) -> Rgb {
    let stops = [
        Rgb::ZERO,
        Rgb::new(0.0, 0.0, 1.0),
        Rgb::new(1.0, 0.0, 1.0),
        Rgb::new(1.0, 0.0, 0.0),
        Rgb::new(1.0, 1.0, 0.0),
        Rgb::ONE,
    ];
    let x = t.clamp(0.0, 1.0) * (stops.len() - 1) as f32;
    let i = (x as usize).min(stops.len() - 2);
    let f = x - i as f32;
    stops[i] * (1.0 - f) + stops[i + 1] * f
}

pub fn diff(a: DiffArgs) -> Result<(), String> {
    if let Some(out) = &a.out {
        image_io::Format::of(out)?;
        multibounce_cli::output::check_files([out], &[])?;
    }
    let (x, y) = (image_io::read(&a.a)?, image_io::read(&a.b)?);
    let (mse, rmse, rel_mse) = image_io::metrics(&x, &y)?;
    let errors: Vec<f32> = x.pixels.iter().zip(&y.pixels).map(|(p, q)| (*p - *q).abs().element_sum() / 3.0).collect();
    if a.json {
        println!("{}", json!({"mse": mse, "rmse": rmse, "rel_mse": rel_mse, "pixels": x.pixels.len()}));
    } else {
        println!("MSE {mse:.6e}  RMSE {rmse:.6e}  relMSE {rel_mse:.6e}  ({} pixels)", x.pixels.len());
    }
    if let Some(out) = &a.out {
        // Log scale over four decades below the largest error.
        let max = errors.iter().copied().fold(1e-12f32, f32::max);
        let pixels = errors.iter().map(|e| ramp(((e / max).max(1e-4).log10() + 4.0) / 4.0)).collect();
        let map = Image { width: x.width, height: x.height, pixels };
        let png = matches!(image_io::Format::of(out)?, image_io::Format::Png);
        let bar = crate::figure::ColourBar {
            colour: ramp,
            ticks: (0..=4).map(|k| (k as f32 / 4.0, format!("{:.1e}", max * 10f32.powi(k - 4)))).collect(),
            caption: "absolute error |a - b|, mean over RGB, in the images' units (log scale)".into(),
        };
        let label = format!("{} against {}", a.a.display(), a.b.display());
        let labelled = png && {
            let r = crate::figure::write_png(out, &[(&map, label)], 0.0, Some(&bar));
            if let Err(e) = &r {
                eprintln!("warning: {e}; writing the map without its colour bar");
            }
            r.is_ok()
        };
        if !labelled {
            image_io::write(&map, out, 0.0, &[])?;
        }
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
