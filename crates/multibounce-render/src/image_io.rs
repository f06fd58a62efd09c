//! Image files: EXR (linear, via the `exr` crate), PNG (sRGB with exposure, via `image`)
//! and PFM (written and read here: a 3-line header and raw floats). Every write goes to a
//! temporary file beside the target and is renamed into place, so a reader never sees a
//! half-written image.

use multibounce::Rgb;
use std::path::{Path, PathBuf};

/// A linear RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Rgb>,
}

/// Output formats, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Exr,
    Png,
    Pfm,
}

impl Format {
    /// The format named by a path's extension.
    pub fn of(path: &Path) -> Result<Self, String> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("exr") => Ok(Self::Exr),
            Some("png") => Ok(Self::Png),
            Some("pfm") => Ok(Self::Pfm),
            _ => {
                Err(format!("cannot tell the image format of '{}': expected a .exr, .png or .pfm file", path.display()))
            }
        }
    }
}

fn temp_beside(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // Keep the extension last: some encoders look at it.
    path.with_file_name(format!(".tmp-{}-{name}", std::process::id()))
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename, so that
/// a reader never sees a half-written file (the one atomic write of the workspace).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let tmp = temp_beside(path);
    let written = std::fs::write(&tmp, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()));
    commit(&tmp, path, written)
}

fn commit(tmp: &Path, path: &Path, result: Result<(), String>) -> Result<(), String> {
    if let Err(e) = result {
        let _ = std::fs::remove_file(tmp);
        return Err(e);
    }
    std::fs::rename(tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        format!("cannot write {}: {e}", path.display())
    })
}

/// sRGB transfer function of a linear value.
#[must_use]
pub fn srgb(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// The sRGB bytes (RGB, row by row) of `image` at `exposure` stops.
#[must_use]
pub fn srgb8(image: &Image, exposure: f32) -> Vec<u8> {
    let scale = 2f32.powf(exposure);
    image.pixels.iter().flat_map(|p| (*p * scale).to_array().map(srgb)).collect()
}

/// Writes sRGB bytes (RGB, row by row, `width` x `height`) as a PNG, atomically.
pub fn write_png_bytes(path: &Path, width: u32, height: u32, bytes: &[u8]) -> Result<(), String> {
    let tmp = temp_beside(path);
    let result = image::save_buffer_with_format(
        &tmp,
        bytes,
        width,
        height,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| format!("cannot write {}: {e}", path.display()));
    commit(&tmp, path, result)
}

/// Writes `image` to `path` in the format of its extension; `exposure` (stops) applies to
/// PNG only. `attributes` are stored as EXR header text attributes (ignored elsewhere).
pub fn write(image: &Image, path: &Path, exposure: f32, attributes: &[(&str, String)]) -> Result<(), String> {
    let format = Format::of(path)?;
    let tmp = temp_beside(path);
    let (w, h) = (image.width as usize, image.height as usize);
    let result = match format {
        Format::Png => return write_png_bytes(path, image.width, image.height, &srgb8(image, exposure)),
        Format::Pfm => {
            let mut bytes = format!("PF\n{w} {h}\n-1.0\n").into_bytes();
            for y in (0..h).rev() {
                for p in &image.pixels[y * w..(y + 1) * w] {
                    for c in p.to_array() {
                        bytes.extend_from_slice(&c.to_le_bytes());
                    }
                }
            }
            std::fs::write(&tmp, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
        }
        Format::Exr => {
            use exr::prelude::*;
            let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
                let v = image.pixels[p.y() * w + p.x()];
                (v.x, v.y, v.z)
            });
            let mut layer_attributes = LayerAttributes::named("multibounce");
            for (k, v) in attributes {
                layer_attributes.other.insert(Text::from(*k), AttributeValue::Text(Text::from(v.as_str())));
            }
            let layer = Layer::new((w, h), layer_attributes, Encoding::SMALL_LOSSLESS, channels);
            exr::image::Image::from_layer(layer)
                .write()
                .to_file(&tmp)
                .map_err(|e| format!("cannot write {}: {e}", path.display()))
        }
    };
    commit(&tmp, path, result)
}

/// Reads an EXR or PFM image.
pub fn read(path: &Path) -> Result<Image, String> {
    match Format::of(path)? {
        Format::Pfm => read_pfm(path),
        Format::Exr => {
            use exr::prelude::*;
            let img = read_first_rgba_layer_from_file(
                path,
                |resolution, _| {
                    (resolution.width(), resolution.height(), vec![Rgb::ZERO; resolution.width() * resolution.height()])
                },
                |(w, _, px): &mut (usize, usize, Vec<Rgb>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                    px[pos.y() * *w + pos.x()] = Rgb::new(r, g, b);
                },
            )
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let (w, h, pixels) = img.layer_data.channel_data.pixels;
            Ok(self::Image { width: w as u32, height: h as u32, pixels })
        }
        Format::Png => Err(format!("{}: PNG is 8-bit display output; compare EXR or PFM images", path.display())),
    }
}

/// Reads an image for use as a texture or environment: EXR and PFM as linear values, PNG
/// and TGA decoded from sRGB.
pub fn read_texture(path: &Path) -> Result<Image, String> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    if ext != "png" && ext != "tga" {
        return read(path);
    }
    let img = image::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?.to_rgb8();
    let linear = |v: u8| {
        let c = f32::from(v) / 255.0;
        if c <= 0.040_45 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
    };
    let pixels = img.pixels().map(|p| Rgb::new(linear(p[0]), linear(p[1]), linear(p[2]))).collect();
    Ok(Image { width: img.width(), height: img.height(), pixels })
}

fn read_pfm(path: &Path) -> Result<Image, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let bad = |why: &str| format!("{} is not a valid PFM file: {why}", path.display());
    // Three whitespace-terminated header tokens.
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 && i < bytes.len() {
        while i < bytes.len() && bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while i < bytes.len() && !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..i]).into_owned());
    }
    i += 1;
    if fields.len() < 4 || fields[0] != "PF" {
        return Err(bad("expected a colour 'PF' header"));
    }
    let w: usize = fields[1].parse().map_err(|_| bad("bad width"))?;
    let h: usize = fields[2].parse().map_err(|_| bad("bad height"))?;
    let scale: f32 = fields[3].parse().map_err(|_| bad("bad scale"))?;
    if w == 0 || h == 0 || w.saturating_mul(h) > 1 << 28 {
        return Err(bad("implausible size"));
    }
    let data = &bytes[i.min(bytes.len())..];
    if data.len() < w * h * 12 {
        return Err(bad("truncated pixel data"));
    }
    let little = scale < 0.0;
    let mut pixels = vec![Rgb::ZERO; w * h];
    for y in 0..h {
        for x in 0..w {
            let o = ((h - 1 - y) * w + x) * 12;
            let f = |k: usize| {
                let b = [data[o + k], data[o + k + 1], data[o + k + 2], data[o + k + 3]];
                if little { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) }
            };
            pixels[y * w + x] = Rgb::new(f(0), f(4), f(8));
        }
    }
    Ok(Image { width: w as u32, height: h as u32, pixels })
}

/// Error metrics of `a` against the reference `b` (same size): MSE and RMSE over all
/// channels, and relative MSE `mean((a - b)^2 / (b^2 + 1e-2))`.
pub fn metrics(a: &Image, b: &Image) -> Result<(f64, f64, f64), String> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(format!("the images differ in size: {}x{} vs {}x{}", a.width, a.height, b.width, b.height));
    }
    let n = a.pixels.len().max(1) as f64 * 3.0;
    let (mut se, mut rel) = (0.0f64, 0.0f64);
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let d = (*p - *q).as_dvec3();
        se += d.length_squared();
        let r = q.as_dvec3();
        rel += (d * d / (r * r + glam::DVec3::splat(1e-2))).element_sum();
    }
    Ok((se / n, (se / n).sqrt(), rel / n))
}

/// The rectangle `(x, y, w, h)` of an image.
#[must_use]
pub fn crop(img: &Image, x: u32, y: u32, w: u32, h: u32) -> Image {
    let (w, h) = (w.min(img.width.saturating_sub(x)), h.min(img.height.saturating_sub(y)));
    let pixels = (0..h)
        .flat_map(|j| (0..w).map(move |i| ((y + j) * img.width + x + i) as usize))
        .map(|k| img.pixels[k])
        .collect();
    Image { width: w, height: h, pixels }
}

/// Images side by side (top-aligned, black below shorter ones).
#[must_use]
pub fn side_by_side(images: &[Image]) -> Image {
    let h = images.iter().map(|i| i.height).max().unwrap_or(0);
    let w: u32 = images.iter().map(|i| i.width).sum();
    let mut pixels = vec![Rgb::ZERO; (w * h) as usize];
    let mut x0 = 0;
    for img in images {
        for y in 0..img.height {
            for x in 0..img.width {
                pixels[(y * w + x0 + x) as usize] = img.pixels[(y * img.width + x) as usize];
            }
        }
        x0 += img.width;
    }
    Image { width: w, height: h, pixels }
}
