//! PNG figures that can be read on their own: images side by side under their labels, and
//! a colour bar with its units (`render --compare`, the default render, `diff`).
//!
//! The pixels are the renderer's sRGB encoding; only the text is drawn with plotters
//! (a system sans-serif font). Where no font can be loaded the caller writes the plain
//! image and says so.

use multibounce::Rgb;
use multibounce_render::image_io::{self, Image};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Height of the label strip above each panel, pixels.
const LABEL: u32 = 26;
/// Height of the colour bar strip, pixels.
const BAR: u32 = 58;

/// A colour scale: the colour of a value mapped to `[0, 1]`, labelled ticks, a caption.
pub struct ColourBar {
    /// Linear RGB of a position in `[0, 1]`.
    pub colour: fn(f32) -> Rgb,
    /// Tick positions in `[0, 1]` and their labels.
    pub ticks: Vec<(f32, String)>,
    /// What the colours measure, with units.
    pub caption: String,
}

/// Writes `panels` side by side, each under its label, with `bar` below when given.
/// Errors when the text cannot be drawn (no font): the caller falls back to the plain image.
pub fn write_png(
    out: &Path,
    panels: &[(&Image, String)],
    exposure: f32,
    bar: Option<&ColourBar>,
) -> Result<(), String> {
    let width: u32 = panels.iter().map(|(img, _)| img.width).sum();
    let height = LABEL + panels.iter().map(|(img, _)| img.height).max().unwrap_or(0) + bar.map_or(0, |_| BAR);
    let (w, h) = (width as usize, height as usize);
    let mut buf = vec![255u8; w * h * 3];
    let mut x0 = 0usize;
    for (img, _) in panels {
        let bytes = image_io::srgb8(img, exposure);
        let iw = img.width as usize;
        for y in 0..img.height as usize {
            let dst = ((LABEL as usize + y) * w + x0) * 3;
            buf[dst..dst + iw * 3].copy_from_slice(&bytes[y * iw * 3..(y + 1) * iw * 3]);
        }
        x0 += iw;
    }
    let bar_top = height - bar.map_or(0, |_| BAR);
    let (bar_x0, bar_x1) = (w / 8, w - w / 8);
    if let Some(b) = bar {
        for x in bar_x0..bar_x1 {
            let t = (x - bar_x0) as f32 / (bar_x1 - bar_x0 - 1).max(1) as f32;
            let c = (b.colour)(t).to_array().map(image_io::srgb);
            for y in bar_top as usize + 4..bar_top as usize + 20 {
                buf[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
            }
        }
    }
    draw_text(&mut buf, (width, height), panels, bar.map(|b| (b, bar_top, bar_x0, bar_x1)))
        .map_err(|e| format!("cannot draw the labels of {}: {e}", out.display()))?;
    image_io::write_png_bytes(out, width, height, &buf)
}

type BarPlace<'a> = (&'a ColourBar, u32, usize, usize);

fn draw_text(
    buf: &mut [u8],
    size: (u32, u32),
    panels: &[(&Image, String)],
    bar: Option<BarPlace>,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    let font = ("sans-serif", 18).into_font().color(&BLACK);
    let mut x0 = 0i32;
    for (img, label) in panels {
        let style = font.clone().pos(Pos::new(HPos::Center, VPos::Center));
        root.draw(&Text::new(label.as_str(), (x0 + img.width as i32 / 2, LABEL as i32 / 2), style))?;
        x0 += img.width as i32;
    }
    if let Some((b, top, bx0, bx1)) = bar {
        let small = ("sans-serif", 14).into_font().color(&BLACK);
        for (t, label) in &b.ticks {
            let x = bx0 as i32 + (t * (bx1 - bx0 - 1) as f32) as i32;
            root.draw(&PathElement::new(vec![(x, top as i32 + 20), (x, top as i32 + 25)], BLACK))?;
            let style = small.clone().pos(Pos::new(HPos::Center, VPos::Top));
            root.draw(&Text::new(label.as_str(), (x, top as i32 + 26), style))?;
        }
        let style = small.pos(Pos::new(HPos::Center, VPos::Top));
        root.draw(&Text::new(b.caption.as_str(), (size.0 as i32 / 2, top as i32 + 42), style))?;
    }
    root.present()?;
    Ok(())
}
