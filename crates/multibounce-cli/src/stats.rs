//! The statistics of a render: the summary line per model and the `--stats` JSON.

use multibounce_render::Stats;
use serde_json::json;
use std::path::Path;

/// One rendered model: its label, the image size and what the render measured.
pub type Rendered = (String, u32, u32, Stats);

/// Prints one summary line per rendered model.
pub fn print(all_stats: &[Rendered]) {
    for (label, w, h, s) in all_stats {
        let [primary, secondary, shadow] = s.rays_per_second.map(|r| r * 1e-6);
        eprintln!(
            "{label}: {w}x{h}, {} spp in {:.2} s, {:.3} M samples/s on {} threads ({:.0} % of the time in the BRDF, {:.0} % in traversal); M rays/s: {primary:.3} camera, {secondary:.3} continuation, {shadow:.3} shadow",
            s.spp,
            s.wall_seconds,
            s.samples_per_second * 1e-6,
            s.threads,
            100.0 * s.brdf_time_share,
            100.0 * s.traversal_time_share
        );
    }
}

/// Writes the `--stats` JSON: one object, or an array of them for `--compare`.
pub fn write_json(path: &Path, scene: &str, seed: u64, partial: bool, all_stats: &[Rendered]) -> Result<(), String> {
    let v: Vec<_> = all_stats
        .iter()
        .map(|(label, w, h, s)| {
            json!({"model": label, "scene": scene, "width": w, "height": h, "wall_seconds": s.wall_seconds, "spp": s.spp,
                   "samples_per_second": s.samples_per_second, "samples_per_second_per_core": s.samples_per_second / s.threads as f64,
                   "brdf_time_share": s.brdf_time_share, "traversal_time_share": s.traversal_time_share, "threads": s.threads, "seed": seed, "partial": partial,
                   "rays_per_second": {"camera": s.rays_per_second[0], "continuation": s.rays_per_second[1], "shadow": s.rays_per_second[2]}})
        })
        .collect();
    let text = if v.len() == 1 { v[0].to_string() } else { serde_json::Value::Array(v).to_string() };
    crate::atomic_write(path, text.as_bytes())
}
