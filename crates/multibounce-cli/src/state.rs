//! Saved render state: the per-pixel sums of a render, so that an interrupted render can be
//! resumed or a finished one extended (`--state`, `--resume`) with the same result as an
//! uninterrupted render of the same seed and spp, and so that parts rendered anywhere
//! (`render --passes A..B --state PART`) merge into the same bits (`multibounce merge`).
//! One file holds every model of a `--compare` (or of the default single / cui2023 pair).
//!
//! Format (little endian): `MBSTATE3`, the number of renders (u32), then per render the
//! description length (u32) and text (the settings that must match to resume or merge),
//! the caption length (u32) and text (the image panel's label), width, height, first pass
//! and passes (u32), and per pixel the RGB sums, exact fixed-point sums (i128, `2^-32`
//! units), and the squared-luminance sum (f64).

use multibounce_render::{Accumulation, ExactSum};
use std::path::Path;

const MAGIC: &[u8; 8] = b"MBSTATE3";
const OLD_MAGIC: &[u8; 8] = b"MBSTATE2";

/// One render of a state file: its settings, its caption and its sums.
pub struct Saved {
    pub description: String,
    pub caption: String,
    pub acc: Accumulation,
}

/// Writes the state of every render atomically.
pub fn save(path: &Path, renders: &[Saved]) -> Result<(), String> {
    let mut b = Vec::new();
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&(renders.len() as u32).to_le_bytes());
    for r in renders {
        for text in [&r.description, &r.caption] {
            b.extend_from_slice(&(text.len() as u32).to_le_bytes());
            b.extend_from_slice(text.as_bytes());
        }
        let acc = &r.acc;
        for v in [acc.width, acc.height, acc.first_pass, acc.passes] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for (s, q) in acc.sum.iter().zip(&acc.sum_sq) {
            for v in s {
                b.extend_from_slice(&v.0.to_le_bytes());
            }
            b.extend_from_slice(&q.to_le_bytes());
        }
    }
    crate::atomic_write(path, &b)
}

/// Bytes of one pixel: three i128 sums and an f64.
const PIXEL_BYTES: usize = 56;

/// Reads every render of a state written by [`save`].
pub fn read(path: &Path) -> Result<Vec<Saved>, String> {
    let b = std::fs::read(path)
        .map_err(|e| format!("cannot read state {}: {}", path.display(), multibounce_cli::output::describe(&e)))?;
    let bad = |why: &str| format!("{} is not a usable render state: {why}", path.display());
    if b.len() >= 8 && &b[..8] == OLD_MAGIC {
        return Err(bad("it was written by an older multibounce (rerender it: its sums were not exact)"));
    }
    if b.len() < 12 || &b[..8] != MAGIC {
        return Err(bad("not a state file of this version of multibounce"));
    }
    let u32_at = |o: usize| -> Result<u32, String> {
        b.get(o..o + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]])).ok_or_else(|| bad("truncated"))
    };
    let count = u32_at(8)? as usize;
    if count > 64 {
        return Err(bad("more than 64 renders"));
    }
    let mut o = 12;
    let mut out = Vec::new();
    for _ in 0..count {
        let mut texts = Vec::new();
        for _ in 0..2 {
            let n = u32_at(o)? as usize;
            let text = b.get(o + 4..o + 4 + n).ok_or_else(|| bad("truncated"))?;
            texts.push(String::from_utf8_lossy(text).into_owned());
            o += 4 + n;
        }
        let (w, h, first, passes) = (u32_at(o)?, u32_at(o + 4)?, u32_at(o + 8)?, u32_at(o + 12)?);
        let pixels = (w as usize).checked_mul(h as usize).filter(|&p| p <= 1 << 28).ok_or_else(|| bad("size"))?;
        let data =
            b.get(o + 16..o + 16 + pixels * PIXEL_BYTES).ok_or_else(|| bad("pixel data does not match the size"))?;
        o += 16 + pixels * PIXEL_BYTES;
        let mut acc = Accumulation::starting_at(w, h, first);
        acc.passes = passes;
        for (i, c) in data.chunks_exact(PIXEL_BYTES).enumerate() {
            let f = |k: usize| {
                let mut x = [0u8; 16];
                x.copy_from_slice(&c[16 * k..16 * k + 16]);
                ExactSum(i128::from_le_bytes(x))
            };
            acc.sum[i] = [f(0), f(1), f(2)];
            let mut q = [0u8; 8];
            q.copy_from_slice(&c[48..56]);
            acc.sum_sq[i] = f64::from_le_bytes(q);
        }
        let caption = texts.pop().unwrap_or_default();
        let description = texts.pop().unwrap_or_default();
        out.push(Saved { description, caption, acc });
    }
    if o != b.len() {
        return Err(bad("trailing bytes"));
    }
    Ok(out)
}

/// Reads a state and checks that it was made with `descriptions`, in order.
pub fn load(path: &Path, descriptions: &[String]) -> Result<Vec<Accumulation>, String> {
    let saved = read(path)?;
    let texts: Vec<&String> = saved.iter().map(|s| &s.description).collect();
    if texts != descriptions.iter().collect::<Vec<_>>() {
        return Err(format!(
            "{} was made with other settings:\n  saved: {}\n  now:   {}\nresume with the same scene, models, roughness, resolution, depth, filter, sampler and seed",
            path.display(),
            texts.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n         "),
            descriptions.join("\n         ")
        ));
    }
    Ok(saved.into_iter().map(|s| s.acc).collect())
}
