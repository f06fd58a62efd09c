//! The pbrt-v4 parity suite (`tests/pbrt-parity/`, docs/PBRT_PARITY.md): small
//! one-feature scenes, each rendered by pbrt-v4 itself (the committed references,
//! 1024 spp) and here by `multibounce render --model single --pbrt-masking` (what pbrt-v4
//! renders: single scattering, its transmission masking), spectrally as for every scene
//! file. Each channel's image mean must agree within 1 % plus five standard errors: ours
//! from its two seeds' pixel differences, pbrt-v4's from the two seeds the references
//! were rendered with (`noise.tsv`). Scenes whose difference is pbrt-v4's own (a defect of
//! its layered BSDF's `f()`) or a feature not rendered here are listed, not tested.
//!
//! The test can fail: the same comparison rejects gold rendered in RGB (three point
//! wavelengths, off by 2-3 % in red and blue).

use multibounce_render::image_io;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Samples per pixel of each of our two renders.
const SPP: &str = "128";

fn suite() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/pbrt-parity")
}

/// Per channel: the image mean and the variance of that mean.
struct Means {
    mean: [f64; 3],
    var: [f64; 3],
}

/// Ours, seeds 1 and 2 averaged, with the variance of that average from the two seeds'
/// pixel differences.
fn ours(scene: &Path, extra: &[&str], out: &Path) -> Means {
    let images: Vec<image_io::Image> = ["1", "2"]
        .iter()
        .map(|seed| {
            let file = out.join(format!("seed{seed}.pfm"));
            let mut args = vec!["render", "--scene", scene.to_str().unwrap(), "--model", "single", "--pbrt-masking"];
            args.extend_from_slice(&["--spp", SPP, "--seed", seed, "--out", file.to_str().unwrap()]);
            args.extend_from_slice(extra);
            let run = Command::new(env!("CARGO_BIN_EXE_multibounce"))
                .args(&args)
                .current_dir(scene.parent().unwrap())
                .output()
                .expect("run multibounce");
            assert!(run.status.success(), "{}: {}", scene.display(), String::from_utf8_lossy(&run.stderr));
            image_io::read(&file).expect("our render")
        })
        .collect();
    let n = images[0].pixels.len() as f64;
    let mut m = Means { mean: [0.0; 3], var: [0.0; 3] };
    for (a, b) in images[0].pixels.iter().zip(&images[1].pixels) {
        for k in 0..3 {
            let (x, y) = (f64::from(a[k]), f64::from(b[k]));
            m.mean[k] += 0.5 * (x + y) / n;
            // One render's pixel variance is (x - y)^2 / 2; the average of two halves it.
            m.var[k] += 0.25 * (x - y) * (x - y) / (n * n);
        }
    }
    m
}

/// pbrt-v4's reference: its image mean, and the variance of that mean from `noise.tsv`.
fn pbrt(name: &str, noise: &[(String, [f64; 3])]) -> Means {
    let img = image_io::read(&suite().join("pbrt").join(format!("{name}.exr"))).expect("pbrt-v4 reference");
    let n = img.pixels.len() as f64;
    let mut mean = [0.0; 3];
    for p in &img.pixels {
        for k in 0..3 {
            mean[k] += f64::from(p[k]) / n;
        }
    }
    let sigma = noise.iter().find(|(s, _)| s == name).map_or_else(|| panic!("{name}: not in noise.tsv"), |r| r.1);
    Means { mean, var: sigma.map(|s| s * s) }
}

/// Per channel: whether ours is within 1 % plus five standard errors of pbrt-v4's.
fn agrees(o: &Means, p: &Means) -> [bool; 3] {
    std::array::from_fn(|k| {
        let tol = 0.01 * p.mean[k].abs() + 5.0 * (o.var[k] + p.var[k]).sqrt();
        (o.mean[k] - p.mean[k]).abs() <= tol
    })
}

/// `scenes.tsv`: name, then `match` or what keeps the scene from matching.
fn scenes() -> Vec<(String, String)> {
    std::fs::read_to_string(suite().join("scenes.tsv"))
        .expect("scenes.tsv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (name, status) = l.split_once('\t').expect("name<TAB>status");
            (name.to_string(), status.to_string())
        })
        .collect()
}

fn noise() -> Vec<(String, [f64; 3])> {
    std::fs::read_to_string(suite().join("noise.tsv"))
        .expect("noise.tsv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            (f[0].to_string(), [1, 2, 3].map(|i| f[i].parse::<f64>().expect("sigma")))
        })
        .collect()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mb-parity-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_matching_scene_agrees_with_pbrt_v4_in_each_channel() {
    let noise = noise();
    let mut failures = Vec::new();
    let mut tested = 0;
    for (name, status) in scenes() {
        if status != "match" {
            continue;
        }
        let dir = temp(&name);
        // NAME.ours.pbrt where pbrt-v4 reads an input only after a conversion (a
        // latitude-longitude map, converted by `imgtool makeequiarea` for pbrt-v4).
        let scenes = suite().join("scenes");
        let own = scenes.join(format!("{name}.ours.pbrt"));
        let scene = if own.exists() { own } else { scenes.join(format!("{name}.pbrt")) };
        let o = ours(&scene, &[], &dir);
        let p = pbrt(&name, &noise);
        let ok = agrees(&o, &p);
        if ok.contains(&false) {
            let ratio: Vec<String> = (0..3).map(|k| format!("{:.4}", o.mean[k] / p.mean[k])).collect();
            failures.push(format!("{name}: ours/pbrt-v4 = {} (agrees {ok:?})", ratio.join(" ")));
        }
        tested += 1;
        std::fs::remove_dir_all(&dir).ok();
    }
    assert!(tested >= 20, "only {tested} scenes tested");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The negative control: gold in RGB (three point wavelengths) is rejected.
#[test]
fn the_comparison_rejects_gold_rendered_in_rgb() {
    let dir = temp("rgb-gold");
    let o = ours(&suite().join("scenes/conductor_au.pbrt"), &["--color", "rgb"], &dir);
    let p = pbrt("conductor_au", &noise());
    std::fs::remove_dir_all(&dir).ok();
    assert!(agrees(&o, &p).contains(&false), "RGB gold passed as pbrt-v4's");
}
