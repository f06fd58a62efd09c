//! `multibounce merge`: parts of one render, rendered anywhere (`render --passes A..B
//! --state PART`, by hand, a Slurm array job or a cluster), merged into its image. The
//! parts' sums are exact (fixed point), so the merge does not depend on their order and
//! parts covering passes `0..N` give the bits of one `N` spp render.

use crate::state::{Saved, read};
use multibounce_render::image_io::Image;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The parts (`.mbstate` files written by `render --passes A..B --state PART`).
    #[arg(required = true, num_args = 1..)]
    pub parts: Vec<PathBuf>,
    /// The merged image(s): .exr, .png or .pfm.
    #[arg(long, short, required = true, num_args = 1..)]
    pub out: Vec<PathBuf>,
    /// Also save the merged state here (to extend it, or merge it again).
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Exposure of PNG output, in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
}

/// The passes of a part, `first..end`.
fn range(s: &Saved) -> (u32, u32) {
    (s.acc.first_pass, s.acc.first_pass + s.acc.passes)
}

/// Checks that `parts` belong to one render (the same settings and sizes, render by
/// render) and that their pass ranges do not overlap; merges them.
pub fn merge_parts(parts: Vec<(PathBuf, Vec<Saved>)>) -> Result<Vec<Saved>, String> {
    let mut it = parts.into_iter();
    let (first_path, mut merged) = it.next().ok_or("no parts to merge")?;
    let mut ranges = vec![(range(&merged[0]), first_path.clone())];
    for (path, part) in it {
        if part.len() != merged.len() {
            return Err(format!(
                "{} holds {} render(s), {} holds {}: they are not parts of one render",
                path.display(),
                part.len(),
                first_path.display(),
                merged.len()
            ));
        }
        for (m, p) in merged.iter().zip(&part) {
            if m.description != p.description || (m.acc.width, m.acc.height) != (p.acc.width, p.acc.height) {
                return Err(format!(
                    "{} and {} are parts of different renders (scene, settings, size or seed differ):\n  {}\n  {}",
                    first_path.display(),
                    path.display(),
                    m.description,
                    p.description
                ));
            }
            if range(p) != range(&part[0]) {
                return Err(format!("{}: its renders cover different passes", path.display()));
            }
        }
        let r = range(&part[0]);
        if let Some((o, other)) = ranges.iter().find(|(o, _)| o.0 < r.1 && r.0 < o.1) {
            return Err(format!(
                "{} (passes {}..{}) overlaps {} (passes {}..{}): each pass may be merged once",
                path.display(),
                r.0,
                r.1,
                other.display(),
                o.0,
                o.1
            ));
        }
        ranges.push((r, path));
        for (m, p) in merged.iter_mut().zip(&part) {
            m.acc.merge(&p.acc);
        }
    }
    Ok(merged)
}

/// The pass ranges of merged parts, in order, as `0..8, 16..24`.
fn coverage(mut ranges: Vec<(u32, u32)>) -> (String, bool) {
    ranges.sort_unstable();
    let mut joined: Vec<(u32, u32)> = Vec::new();
    for r in ranges {
        match joined.last_mut() {
            Some(last) if last.1 == r.0 => last.1 = r.1,
            _ => joined.push(r),
        }
    }
    let contiguous = joined.len() == 1 && joined[0].0 == 0;
    (joined.iter().map(|(a, b)| format!("{a}..{b}")).collect::<Vec<_>>().join(", "), contiguous)
}

pub fn run(a: MergeArgs) -> Result<(), String> {
    crate::render::check_writable(a.out.iter().chain(&a.state))?;
    let mut parts = Vec::new();
    let mut ranges = Vec::new();
    for path in &a.parts {
        let part = read(path)?;
        if part.is_empty() {
            return Err(format!("{} holds no render", path.display()));
        }
        ranges.push(range(&part[0]));
        parts.push((path.clone(), part));
    }
    let merged = merge_parts(parts)?;
    let images: Vec<Image> =
        merged.iter().map(|m| Image { width: m.acc.width, height: m.acc.height, pixels: m.acc.image() }).collect();
    let captions: Vec<String> = merged.iter().map(|m| m.caption.clone()).collect();
    let passes = merged[0].acc.passes;
    let (covered, contiguous) = coverage(ranges);
    let attributes = vec![
        ("multibounce/parts", a.parts.len().to_string()),
        ("multibounce/passes", covered.clone()),
        ("multibounce/spp", passes.to_string()),
    ];
    for out in &a.out {
        crate::render::write_image(out, &images, &captions, a.exposure, &attributes)?;
    }
    if let Some(path) = &a.state {
        crate::state::save(path, &merged)?;
    }
    let note = if contiguous {
        format!("the image of one {passes} spp render")
    } else {
        format!("{passes} spp that are not the passes 0..{passes}: an unbiased image, but not one render's bits")
    };
    eprintln!("merged {} parts, passes {covered}: {note}", a.parts.len());
    Ok(())
}
