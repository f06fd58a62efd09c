//! The command line: bad input exits 2 with one clear line; good input gives numbers.

use std::process::Command;

fn multibounce(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_multibounce")).args(args).output().expect("run multibounce")
}

#[test]
fn bad_input_exits_2_with_one_line_naming_the_value() {
    let cases: &[(&[&str], &str)] = &[
        (&["albedo", "--alpha", "0"], "0"),
        (&["albedo", "--alpha", "-1"], "-1"),
        (&["albedo", "--alpha", "nan"], "nan"),
        (&["albedo", "--alpha", "inf"], "inf"),
        (&["albedo", "--theta", "90"], "90"),
        (&["albedo", "--theta", "-5"], "-5"),
        (&["albedo", "--model", "cook"], "cook"),
        (&["albedo", "--fresnel", "unobtainium"], "unobtainium"),
        (&["albedo", "--fresnel", "schlick:1,2"], "1,2"),
        (&["albedo", "--fresnel", "conductor:1,1,1"], "conductor:1,1,1"),
        (&["albedo", "--distribution", "phong"], "phong"),
        (&["albedo", "--max-order", "0"], "0"),
        (&["eval", "--wi", "30,0", "--wo", "95,0"], "95"),
        (&["eval", "--wi", "30,0,1", "--wo", "10,0"], "30,0,1"),
        (&["eval", "--wi", "abc", "--wo", "10,0"], "abc"),
    ];
    for (args, bad) in cases {
        let out = multibounce(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: more than one line: {err}");
        assert!(err.contains(bad), "{args:?}: message does not name '{bad}': {err}");
        assert!(!err.contains("panicked") && !err.contains("backtrace"), "{args:?}: {err}");
    }
}

#[test]
fn albedo_json_has_the_documented_fields_and_conserves_energy() {
    let out =
        multibounce(&["albedo", "--json", "--alpha", "0.6", "--theta", "30", "-n", "100000", "--max-order", "64"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["model", "samples", "albedo", "albedo_rgb", "stderr", "order_albedo", "order_stderr"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    let a = v["albedo"].as_f64().unwrap();
    let se = v["stderr"].as_f64().unwrap();
    assert!((a - 1.0).abs() < 5.0 * se + 1e-3, "furnace albedo {a} +- {se}");
    let orders: f64 = v["order_albedo"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).sum();
    assert!((orders - a).abs() < 1e-9, "orders sum {orders} vs total {a}");
}

#[test]
fn eval_json_has_the_documented_fields() {
    let out = multibounce(&["eval", "--json", "--wi", "30,0", "--wo", "45,180", "-f", "Cu", "-n", "20000"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["model", "samples", "f", "f_rgb", "stderr", "order_f", "pdf"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert!(v["f"].as_f64().unwrap() > 0.0);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let args = ["albedo", "--json", "-n", "50000", "--seed", "9"];
    let run = |threads: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_multibounce"))
            .args(args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        String::from_utf8(out.stdout).unwrap()
    };
    assert_eq!(run("1"), run("2"));
}

#[test]
fn default_albedo_table_runs() {
    let out = multibounce(&["albedo", "-n", "20000"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("total") && s.contains("cui2023"), "{s}");
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mb-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn default_render_writes_png_and_exr_in_the_current_directory() {
    let dir = temp_dir("default");
    let out = Command::new(env!("CARGO_BIN_EXE_multibounce")).arg("render").current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["multibounce.png", "multibounce.exr"] {
        assert!(dir.join(f).metadata().map(|m| m.len() > 1000).unwrap_or(false), "{f} missing");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn malformed_scene_file_exits_2_with_its_line_and_writes_nothing() {
    let dir = temp_dir("malformed");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../multibounce-render/tests/data/malformed.pbrt");
    let out = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(["render", "--scene", scene, "--out", "x.png"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("malformed.pbrt:5:"), "{err}");
    assert!(!dir.join("x.png").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn example_scene_file_renders_and_diff_compares() {
    let dir = temp_dir("pbrt");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../multibounce-render/tests/data/all.pbrt");
    let render = |threads: &str, out: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_multibounce"))
            .args(["render", "--scene", scene, "--threads", threads, "--out", out, "--stats", "stats.json"])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = render("1", "a.pfm");
    assert!(err.contains("warning:") && err.contains("all.pbrt:"), "{err}");
    render("2", "b.pfm");
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("stats.json")).unwrap()).unwrap();
    for k in ["wall_seconds", "spp", "samples_per_second", "brdf_time_share"] {
        assert!(stats.get(k).is_some(), "stats lack {k}");
    }
    let d = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(["diff", "a.pfm", "b.pfm", "--json", "--out", "heat.png"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
    let v: serde_json::Value = serde_json::from_slice(&d.stdout).unwrap();
    assert_eq!(v["mse"].as_f64(), Some(0.0), "1 and 2 threads differ: {v}");
    assert!(dir.join("heat.png").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn render_refuses_absurd_requests() {
    for args in [
        &["render", "--resolution", "100000x100000"][..],
        &["render", "--resolution", "0x10"],
        &["render", "--spp", "99999999999"],
        &["render", "--scene", "nosuch"],
        &["render", "--model", "nosuch"],
        &["render", "--alpha", "0"],
        &["render", "--out", "x.bmp"],
        &["render", "--time", "-1"],
    ] {
        let out = multibounce(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

fn read_stats(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("st.json")).unwrap()).unwrap()
}

fn diff_is_zero(dir: &std::path::Path, a: &str, b: &str) -> bool {
    let d = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(["diff", a, b, "--json"])
        .current_dir(dir)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&d.stdout).unwrap();
    v["mse"].as_f64() == Some(0.0)
}

#[test]
fn sigint_writes_a_partial_image_and_resuming_equals_an_uninterrupted_render() {
    let dir = temp_dir("sigint");
    let base = ["render", "--scene", "furnace", "--resolution", "24x24", "--seed", "4"];
    let child = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(base)
        .args(["--spp", "1000000", "--out", "part.pfm", "--stats", "st.json"])
        .current_dir(&dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("PARTIAL") && err.contains("--resume"), "{err}");
    let st = read_stats(&dir);
    assert_eq!(st["partial"].as_bool(), Some(true));
    let done = st["spp"].as_u64().unwrap();
    assert!(done > 0 && done < 1_000_000, "{done} passes");
    assert!(dir.join("part.pfm").exists() && dir.join("part.mbstate").exists());
    // Resume to a fixed total and compare with a straight render of that total.
    let total = (done + 7).to_string();
    let resumed = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(base)
        .args(["--spp", &total, "--out", "resumed.pfm", "--resume", "part.mbstate"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let straight = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(base)
        .args(["--spp", &total, "--out", "straight.pfm"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(straight.status.success());
    assert!(diff_is_zero(&dir, "resumed.pfm", "straight.pfm"), "resumed render differs");
    // A state made with other settings is refused.
    let other = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args([
            "render",
            "--scene",
            "furnace",
            "--resolution",
            "24x24",
            "--seed",
            "5",
            "--spp",
            &total,
            "--out",
            "x.pfm",
            "--resume",
            "part.mbstate",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("other settings"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_render_can_be_extended_from_its_state() {
    let dir = temp_dir("extend");
    let base = ["render", "--scene", "spheres", "--resolution", "32x16", "--seed", "2"];
    let run = |extra: &[&str]| {
        let o =
            Command::new(env!("CARGO_BIN_EXE_multibounce")).args(base).args(extra).current_dir(&dir).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["--spp", "3", "--out", "a.pfm", "--state", "s.mbstate"]);
    run(&["--spp", "8", "--out", "b.pfm", "--resume", "s.mbstate"]);
    run(&["--spp", "8", "--out", "c.pfm"]);
    assert!(diff_is_zero(&dir, "b.pfm", "c.pfm"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn quick_report_runs_and_writes_finite_numbers() {
    let dir = temp_dir("report");
    let out = multibounce(&["report", "--quick", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let md = std::fs::read_to_string(dir.join("RESULTS.md")).unwrap();
    for section in ["## Efficiency", "## Equal-time renders", "## MIS pdf", "## Cost of eval and sample"] {
        assert!(md.contains(section), "missing {section}");
    }
    assert!(!md.contains("NaN") && !md.contains("inf"), "non-finite numbers in the report");
    for f in ["efficiency.csv", "efficiency.json", "paper_crops.png", "mis_crops.png", "value_vs_alpha.png"] {
        assert!(dir.join("results").join(f).exists(), "missing {f}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn max_order_overrides_a_scene_files_maxbounces_even_at_its_default_value() {
    // The file asks for single scattering; --max-order 10 (the default value) must still
    // override it: the image then differs from the file's own (same seed, same streams).
    let dir = temp_dir("maxorder");
    let scene = dir.join("k1.pbrt");
    std::fs::write(
        &scene,
        "LookAt 0 -4 0  0 0 0  0 0 1\nCamera \"perspective\" \"float fov\" [ 30 ]\n\
         Film \"rgb\" \"integer xresolution\" [ 24 ] \"integer yresolution\" [ 24 ]\nWorldBegin\n\
         LightSource \"infinite\" \"rgb L\" [ 1 1 1 ]\n\
         Material \"conductor\" \"spectrum eta\" \"metal-Ag-eta\" \"spectrum k\" \"metal-Ag-k\" \
         \"float roughness\" 1 \"bool remaproughness\" false \"integer maxbounces\" 1\n\
         Shape \"sphere\" \"float radius\" 1\n",
    )
    .unwrap();
    let render = |extra: &[&str], out: &str| {
        let out = dir.join(out);
        let mut args = vec!["render", "--scene", scene.to_str().unwrap(), "--spp", "4", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = multibounce(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    };
    let (a, b) = (render(&[], "a.exr"), render(&["--max-order", "10"], "b.exr"));
    let o = multibounce(&["diff", a.to_str().unwrap(), b.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    let mse: f64 = text.split_whitespace().nth(1).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    assert!(mse > 0.0, "--max-order 10 was ignored: {text}");
}

#[test]
fn a_missing_output_folder_is_refused_before_rendering() {
    let dir = temp_dir("nodir");
    let out = dir.join("no-such-folder").join("x.png");
    let o = multibounce(&["render", "--spp", "64", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no-such-folder") && err.contains("does not exist"), "{err}");
    assert!(!err.contains("spp in"), "it rendered before refusing: {err}");
}
