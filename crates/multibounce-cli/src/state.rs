//! Saved render state: the per-pixel sums of a render, so that an interrupted render can be
//! resumed or a finished one extended (`--state`, `--resume`) with the same result as an
//! uninterrupted render of the same seed and spp. One file holds every model of a
//! `--compare` (or of the default single / cui2023 pair).
//!
//! Format (little endian): `MBSTATE2`, the number of renders (u32), then per render the
//! description length (u32) and text (the settings that must match to resume), width,
//! height, passes (u32), and per pixel the RGB sums (3 x f64) and the squared-luminance
//! sum (f64).

use multibounce_render::Accumulation;
use std::path::Path;

const MAGIC: &[u8; 8] = b"MBSTATE2";

/// Writes the state of every render atomically.
pub fn save(path: &Path, renders: &[(String, Accumulation)]) -> Result<(), String> {
    let mut b = Vec::new();
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&(renders.len() as u32).to_le_bytes());
    for (description, acc) in renders {
        b.extend_from_slice(&(description.len() as u32).to_le_bytes());
        b.extend_from_slice(description.as_bytes());
        for v in [acc.width, acc.height, acc.passes] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for (s, q) in acc.sum.iter().zip(&acc.sum_sq) {
            for v in [s.x, s.y, s.z, *q] {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    crate::atomic_write(path, &b)
}

/// Reads a state written by [`save`] and checks that it was made with `descriptions`, in
/// order.
pub fn load(path: &Path, descriptions: &[String]) -> Result<Vec<Accumulation>, String> {
    let b = std::fs::read(path)
        .map_err(|e| format!("cannot read state {}: {}", path.display(), multibounce_cli::output::describe(&e)))?;
    let bad = |why: &str| format!("{} is not a usable render state: {why}", path.display());
    if b.len() < 12 || &b[..8] != MAGIC {
        return Err(bad("not a state file of this version of multibounce"));
    }
    let u32_at = |o: usize| -> Result<u32, String> {
        b.get(o..o + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]])).ok_or_else(|| bad("truncated"))
    };
    let count = u32_at(8)? as usize;
    let mut o = 12;
    let mut saved = Vec::new();
    let mut accs = Vec::new();
    for _ in 0..count.min(64) {
        let n = u32_at(o)? as usize;
        let text = b.get(o + 4..o + 4 + n).ok_or_else(|| bad("truncated"))?;
        saved.push(String::from_utf8_lossy(text).into_owned());
        o += 4 + n;
        let (w, h, passes) = (u32_at(o)?, u32_at(o + 4)?, u32_at(o + 8)?);
        let pixels = (w as usize).checked_mul(h as usize).ok_or_else(|| bad("size"))?;
        let data = b.get(o + 12..o + 12 + pixels * 32).ok_or_else(|| bad("pixel data does not match the size"))?;
        o += 12 + pixels * 32;
        let mut acc = Accumulation::new(w, h);
        acc.passes = passes;
        for (i, c) in data.chunks_exact(32).enumerate() {
            let f = |k: usize| {
                f64::from_le_bytes([c[k], c[k + 1], c[k + 2], c[k + 3], c[k + 4], c[k + 5], c[k + 6], c[k + 7]])
            };
            acc.sum[i] = glam::DVec3::new(f(0), f(8), f(16));
            acc.sum_sq[i] = f(24);
        }
        accs.push(acc);
    }
    if o != b.len() || count > 64 {
        return Err(bad("trailing bytes"));
    }
    if saved != descriptions {
        return Err(format!(
            "{} was made with other settings:\n  saved: {}\n  now:   {}\nresume with the same scene, models, roughness, resolution, depth, filter, sampler and seed",
            path.display(),
            saved.join("\n         "),
            descriptions.join("\n         ")
        ));
    }
    Ok(accs)
}
