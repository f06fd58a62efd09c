//! `tables --export`: every format read back equals the in-memory table, bit for bit;
//! `check-compensation` finds a wrong entry and names bad input.

use multibounce::tables::{self, Families, Resolution};
use multibounce_cli::table_files::{self, Format};
use std::process::Command;

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("multibounce-tables-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn every_format_reads_back_to_the_in_memory_table() {
    let res = Resolution::quick();
    let jobs = tables::jobs(&res, Families::ALL);
    let results: Vec<_> = jobs.iter().map(|j| tables::run_job(*j, &res, 3)).collect();
    let set = tables::assemble(&res, &jobs, &results);
    assert_eq!(set.len(), 16, "albedo, average, schlick, metals, two dielectric, lobe, lobe energy; twice");
    let dir = temp("formats");
    for f in [Format::Npy, Format::Csv, Format::Exr, Format::Header] {
        table_files::write(&dir, &set, f).unwrap();
    }
    let header = std::fs::read_to_string(dir.join(table_files::HEADER_FILE)).unwrap();
    for t in &set {
        let npy = |suffix: &str| {
            let bytes = std::fs::read(dir.join(format!("{}{suffix}.npy", t.name))).unwrap();
            tables::npy::decode(&bytes).unwrap()
        };
        let (v, shape) = npy("");
        assert_eq!(shape, t.shape(), "{}", t.name);
        assert_eq!(bits(&v), bits(&t.values), "{} npy", t.name);
        assert_eq!(bits(&npy(".stderr").0), bits(&t.stderr), "{} stderr npy", t.name);
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{}.json", t.name))).unwrap()).unwrap();
        assert_eq!(meta["shape"].as_array().unwrap().len(), t.shape().len());
        assert_eq!(meta["axes"][0]["n"].as_u64().unwrap() as usize, t.axes[0].n);
        let csv = std::fs::read_to_string(dir.join(format!("{}.csv", t.name))).unwrap();
        let (v, e) = table_files::read_csv_into(&csv, t).unwrap();
        assert_eq!((bits(&v), bits(&e)), (bits(&t.values), bits(&t.stderr)), "{} csv", t.name);
        let (v, e) = table_files::read_exr_into(&dir.join(format!("{}.exr", t.name)), t).unwrap();
        assert_eq!((bits(&v), bits(&e)), (bits(&t.values), bits(&t.stderr)), "{} exr", t.name);
        let (v, e) = table_files::read_header_arrays(&header, &t.name).unwrap();
        assert_eq!((bits(&v), bits(&e)), (bits(&t.values), bits(&t.stderr)), "{} header", t.name);
    }
    // The same seed gives the same entries on many threads, and whichever families are
    // computed together.
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let parallel: Vec<_> = pool.install(|| jobs.par_iter().map(|j| tables::run_job(*j, &res, 3)).collect());
    assert_eq!(parallel, results);
    let lobe_only = Families { conductor: false, dielectric: false, lobe: true };
    for job in tables::jobs(&res, lobe_only) {
        let i = jobs.iter().position(|j| *j == job).unwrap();
        assert_eq!(tables::run_job(job, &res, 3), results[i]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn multibounce(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_multibounce")).args(args).output().expect("run multibounce")
}

#[test]
fn check_compensation_finds_the_wrong_entry() {
    let dir = temp("check");
    // An engine's E(mu) table: our quadrature at three entries, one of them 0.05 too high.
    let mut rng = multibounce::sampling::stream(1, 0);
    let mut csv = String::from("# a test table\nroughness,mu,E\n");
    for (i, (r, mu)) in [(0.5f32, 0.5f32), (1.0, 0.25), (0.8, 0.9)].iter().enumerate() {
        let (e, _) = tables::reference_value(
            tables::Quantity::Single,
            multibounce::Distribution::Ggx,
            r * r,
            *mu,
            1.0,
            (0, 256),
            &mut rng,
        );
        let e = if i == 1 { e + 0.05 } else { e };
        csv += &format!("{r},{mu},{e}\n");
    }
    let table = dir.join("engine.csv");
    std::fs::write(&table, csv).unwrap();
    let out_dir = dir.join("out");
    let out = multibounce(&["check-compensation", table.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("1 differ by more than 5 sigma"), "{stdout}");
    assert!(stdout.contains("worst: alpha 1.0000, mu 0.2500"), "{stdout}");
    assert!(out_dir.join("check.csv").exists() && out_dir.join("check.png").exists());
    // Bad input: a clear message, exit 2, no panic.
    std::fs::write(&table, "mu,E\n0.5,0.9\n").unwrap();
    let out = multibounce(&["check-compensation", table.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no 'alpha' or 'roughness' column"), "{err}");
    std::fs::write(&table, "alpha,mu,E\n0.5,0.5,nan\n").unwrap();
    let out = multibounce(&["check-compensation", table.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("not a finite number"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(&table, "alpha,mu,E\n0.5,abc,0.9\n").unwrap();
    let out = multibounce(&["check-compensation", table.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 2"), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn quick_export_writes_every_format() {
    let dir = temp("export");
    let out = multibounce(&[
        "tables",
        "--export",
        dir.to_str().unwrap(),
        "--quick",
        "--only",
        "conductor",
        "--format",
        "npy,csv,exr,header",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in [
        "albedo_ggx.npy",
        "albedo_ggx.stderr.npy",
        "albedo_ggx.json",
        "ms_schlick_beckmann.csv",
        "ms_metals_ggx.exr",
        "multibounce_tables.h",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    assert!(!dir.join("ms_lobe_ggx.npy").exists(), "--only conductor wrote the lobe");
    let _ = std::fs::remove_dir_all(&dir);
}
