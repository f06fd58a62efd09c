//! Traversal throughput on a mesh of 1.3 million triangles (issue 16): primary rays
//! (coherent: one per pixel of a 1024 x 1024 pinhole camera) and incoherent secondary
//! rays (cosine-distributed about the geometric normal at every primary hit), one
//! thread, million rays per second, and the hierarchy's build time; the scene and rays
//! are [`multibounce_render::traversal`]'s.
//!
//! `cargo bench -p multibounce-render --bench traversal` prints the numbers;
//! `cargo bench -p multibounce-render --bench traversal -- --export DIR` also writes the
//! mesh (`DIR/mesh.ply`, binary) and both ray sets (`DIR/primary.bin`,
//! `DIR/secondary.bin`: a little-endian u32 count, then origin and direction as six f32
//! per ray) so that `benches/speed/embree_traversal.c` shoots the same rays with Embree.

use glam::Vec3;
use multibounce_render::geometry::Ray;
use multibounce_render::traversal;
use std::io::Write;

fn export(
    dir: &std::path::Path,
    v: &[Vec3],
    f: &[[u32; 3]],
    primary: &[Ray],
    secondary: &[Ray],
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut ply = std::io::BufWriter::new(std::fs::File::create(dir.join("mesh.ply"))?);
    write!(
        ply,
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    )?;
    for p in v {
        for c in p.to_array() {
            ply.write_all(&c.to_le_bytes())?;
        }
    }
    for t in f {
        ply.write_all(&[3u8])?;
        for i in t {
            ply.write_all(&(*i as i32).to_le_bytes())?;
        }
    }
    for (name, rays) in [("primary.bin", primary), ("secondary.bin", secondary)] {
        let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join(name))?);
        w.write_all(&(rays.len() as u32).to_le_bytes())?;
        for r in rays {
            for c in r.o.to_array().into_iter().chain(r.d.to_array()) {
                w.write_all(&c.to_le_bytes())?;
            }
        }
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let export_dir =
        args.iter().position(|a| a == "--export").and_then(|i| args.get(i + 1)).map(std::path::PathBuf::from);
    let s = traversal::Setup::new(8, 1024);
    if let Some(dir) = export_dir {
        if let Err(e) = export(&dir, &s.vertices, &s.triangles, &s.primary, &s.secondary) {
            eprintln!("traversal: cannot write {}: {e}", dir.display());
            std::process::exit(1);
        }
        println!("wrote {}/mesh.ply, primary.bin, secondary.bin", dir.display());
    }
    println!("{} triangles, {} vertices; BVH build {:.2} s", s.triangles.len(), s.vertices.len(), s.build_seconds);
    for (label, simd, count, hits, mean_t, mrays) in s.measure() {
        let simd = simd.name();
        println!("{label} ({simd}): {count} rays, {hits} hits (mean t {mean_t:.6}), {mrays:.2} M rays/s on one thread");
    }
}
