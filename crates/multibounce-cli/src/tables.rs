//! `multibounce tables`: regenerates the single-scattering energy tables that
//! `kulla-conty` and `turquin` compile in.

use multibounce::Distribution;
use multibounce::models::energy::{EnergyTable, N_ALPHA, N_MU};
use rayon::prelude::*;
use std::path::PathBuf;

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
}

pub fn run(a: TablesArgs) -> Result<(), String> {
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
