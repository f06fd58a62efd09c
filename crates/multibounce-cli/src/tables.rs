//! `multibounce tables`: regenerates the single-scattering energy tables that
//! `kulla-conty` and `turquin` compile in, or, with `--export`, writes the ground-truth
//! tables of the exact model ([`multibounce::tables`]) as npy, csv, exr or a C header.

use multibounce::Distribution;
use multibounce::models::energy::{EnergyTable, N_ALPHA, N_MU};
use multibounce::tables::{self, Families, Resolution, Table};
use multibounce_cli::table_files::{self, Format};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Points per side of the midpoint rule the committed tables were made with.
pub const TABLE_RESOLUTION: usize = 256;

#[derive(clap::Args, Debug)]
pub struct TablesArgs {
    /// Folder to write energy_ggx.csv and energy_beckmann.csv into (`scripts/tables.sh`
    /// passes crates/multibounce/data, the copy the models compile in; the default never
    /// overwrites tracked files).
    #[arg(long, default_value = "multibounce-tables")]
    out: PathBuf,
    /// Points per side of the quadrature over the visible-normal sampling square.
    #[arg(long, default_value_t = TABLE_RESOLUTION as u32, value_parser = clap::value_parser!(u32).range(8..=4096))]
    resolution: u32,
    /// Write the ground-truth tables of the exact multiple-bounce model into this folder
    /// instead: albedo (single, total), its average, E_ms over Schlick F0 and per metal,
    /// rough dielectrics (entering, leaving) and the multiple-scattering lobe, GGX and
    /// Beckmann, each entry with its estimated error. About 5 minutes on 2 cores.
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    export: Option<PathBuf>,
    /// With --export: write the tables an engine's multiple-scattering compensation reads,
    /// in the engine's own layout, sample positions, channels and storage, computed by
    /// quadrature (docs/ENGINES.md): filament (dfg.inc, dfg.bin), bevy (dfg.ktx2), three
    /// (DFGLUTData.data.js), godot (dfg_lut.rg16f), cycles (shader.tables).
    #[arg(long, value_enum, requires = "export")]
    engine: Option<multibounce_cli::engines::Engine>,
    /// With --engine: store each texel's value at its centre instead of the values whose
    /// bilinear lookup fits the quantity best over the whole texture (the default).
    #[arg(long, requires = "engine")]
    point_values: bool,
    /// File formats of --export (comma-separated): npy (+ .stderr.npy + .json), csv, exr,
    /// header (one C header with a lookup function).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "npy,csv", requires = "export")]
    format: Vec<Format>,
    /// Table families of --export (comma-separated): conductor, dielectric, lobe.
    #[arg(long, value_delimiter = ',', default_value = "conductor,dielectric,lobe", value_parser = ["conductor", "dielectric", "lobe"], requires = "export")]
    only: Vec<String>,
    /// Multiplies every walk count of --export (their errors scale as 1/sqrt of it).
    #[arg(long, default_value_t = 1.0, value_parser = parse_effort, requires = "export")]
    effort: f64,
    /// A small, fast set (a few nodes per axis) for trying the formats out.
    #[arg(long, requires = "export")]
    quick: bool,
    /// Seed of --export (each entry has its own stream: the same tables on any thread count).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn parse_effort(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (1e-3..=1e3).contains(&v) => Ok(v),
        _ => Err(format!("'{s}': expected a factor in [0.001, 1000]")),
    }
}

/// Computes a table set, the jobs in parallel with a progress bar.
pub fn compute(res: &Resolution, families: Families, seed: u64) -> Vec<Table> {
    let jobs = tables::jobs(res, families);
    let bar = crate::estimate::progress(jobs.len() as u64, "tables");
    let results: Vec<_> = jobs
        .par_iter()
        .map(|job| {
            let r = tables::run_job(*job, res, seed);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    tables::assemble(res, &jobs, &results)
}

fn export(a: &TablesArgs, dir: &Path) -> Result<(), String> {
    let mut res = if a.quick { Resolution::quick() } else { Resolution::default() };
    let scale = |w: u64| ((w as f64 * a.effort).round() as u64).max(16);
    res.walks = scale(res.walks);
    res.dielectric_walks = scale(res.dielectric_walks);
    res.lobe_walks = scale(res.lobe_walks);
    res.validate()?;
    let has = |f: &str| a.only.iter().any(|x| x == f);
    let families = Families { conductor: has("conductor"), dielectric: has("dielectric"), lobe: has("lobe") };
    multibounce_cli::output::prepare_folder(dir)?;
    let started = Instant::now();
    let set = compute(&res, families, a.seed);
    let seconds = started.elapsed().as_secs_f64();
    let mut formats = a.format.clone();
    formats.dedup();
    let mut count = 0;
    for f in formats {
        count += table_files::write(dir, &set, f)?.len();
    }
    eprintln!(
        "wrote {count} files for {} tables into {} (computed in {seconds:.0} s on {} threads)",
        set.len(),
        dir.display(),
        rayon::current_num_threads()
    );
    for t in &set {
        let lost = t.metadata.iter().find(|(k, _)| k == "lost").map_or(String::new(), |(_, v)| format!(", lost {v}"));
        eprintln!(
            "  {:<22} {:>14} entries, max error {:.2e}{lost}",
            t.name,
            format!("{:?}", t.shape()),
            t.max_stderr()
        );
    }
    Ok(())
}

/// `--export DIR --engine NAME`.
fn export_engine(
    engine: multibounce_cli::engines::Engine,
    quick: bool,
    points: bool,
    dir: &Path,
) -> Result<(), String> {
    use multibounce_cli::engines;
    multibounce_cli::output::prepare_folder(dir)?;
    let started = Instant::now();
    eprintln!("tables: {} (quadrature on every entry)", engine.name());
    let texels = if points { engines::Texels::Points } else { engines::Texels::Fitted };
    let files = engines::export(engine, if quick { 16 } else { engines::QUADRATURE }, texels);
    for f in &files {
        let path = dir.join(&f.name);
        crate::atomic_write(&path, &f.bytes)?;
        eprintln!("  wrote {} ({} bytes)", path.display(), f.bytes.len());
    }
    eprintln!("computed in {:.1} s; docs/ENGINES.md says where each file goes", started.elapsed().as_secs_f64());
    Ok(())
}

pub fn run(a: TablesArgs) -> Result<(), String> {
    if let (Some(dir), Some(engine)) = (&a.export, a.engine) {
        return export_engine(engine, a.quick, a.point_values, dir);
    }
    if let Some(dir) = &a.export {
        return export(&a, dir);
    }
    multibounce_cli::output::prepare_folder(&a.out)?;
    let jobs = [(Distribution::Ggx, "energy_ggx.csv"), (Distribution::Beckmann, "energy_beckmann.csv")];
    let n = a.resolution as usize;
    let bar = crate::estimate::progress((jobs.len() * N_ALPHA) as u64, "tables");
    let tables: Vec<EnergyTable> = jobs
        .iter()
        .map(|(d, _)| {
            let rows: Vec<[f32; N_MU]> = (0..N_ALPHA)
                .into_par_iter()
                .map(|i| {
                    let row = EnergyTable::compute_row(*d, i, n);
                    bar.inc(1);
                    row
                })
                .collect();
            EnergyTable::from_entries(std::array::from_fn(|i| rows[i]))
        })
        .collect();
    bar.finish_and_clear();
    for ((d, file), table) in jobs.iter().zip(tables) {
        let header = format!(
            "single-scattering albedo E(alpha, mu), {}, F = 1; made by `multibounce tables --resolution {}`",
            d.name(),
            a.resolution
        );
        let path = a.out.join(file);
        crate::atomic_write(&path, table.to_csv(&header).as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
