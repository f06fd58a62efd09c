//! The command line: bad input exits 2 with a message for a person (clap's whole message
//! for bad arguments, one line for ours); good input gives numbers and images.

use std::process::Command;

fn multibounce(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_multibounce")).args(args).output().expect("run multibounce")
}

#[test]
fn bad_arguments_exit_2_with_clap_naming_the_value_on_the_first_line() {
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
        (&["albedo", "--max-bounces", "0"], "0"),
        (&["eval", "--wi", "30,0", "--wo", "190,0"], "190"),
        (&["eval", "--wi", "90,0", "--wo", "10,0"], "90"),
        (&["eval", "--wi", "30,0,1", "--wo", "10,0"], "30,0,1"),
        (&["eval", "--wi", "abc", "--wo", "10,0"], "abc"),
    ];
    for (args, bad) in cases {
        let out = multibounce(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        let first = err.lines().next().unwrap_or("");
        assert!(
            first.starts_with("error: ") && first.contains(bad),
            "{args:?}: first line does not name '{bad}': {err}"
        );
        assert!(err.contains("--help"), "{args:?}: clap's hint is missing: {err}");
        assert!(!err.contains("panicked") && !err.contains("backtrace"), "{args:?}: {err}");
    }
}

/// Each invocation a newcomer got wrong: exit 2 and a message that says what to do, with
/// no Rust debug output.
#[test]
fn every_bad_invocation_says_what_to_do() {
    let dir = temp_dir("bad");
    let d = dir.to_str().unwrap();
    let nofolder = format!("{d}/no-such-folder/x.png");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        // Missing arguments are named.
        (vec!["eval", "--wi", "30,0"], vec!["--wo"]),
        // A misspelled flag gets clap's suggestion.
        (vec!["albedo", "--alpah", "0.3"], vec!["--alpha"]),
        // The accepted values are listed.
        (vec!["diagnose", "cui2023"], vec!["bitterli2022"]),
        (vec!["render", "--filter", "sinc"], vec!["box, gaussian, triangle, mitchell"]),
        (vec!["render", "--pixel-sampler", "halton"], vec!["independent, sobol"]),
        // A negative time is a bad value, not an unknown argument.
        (vec!["render", "--time", "-1"], vec!["-1", "positive number of seconds"]),
        // Output folders are checked before any work, in words.
        (vec!["lobe", "--out", &nofolder], vec!["does not exist"]),
        (vec!["lobe", "--out", "x.jpg"], vec![".png"]),
        (vec!["diff", "a.exr", "b.exr", "--out", &nofolder], vec!["does not exist"]),
        // A missing scene file has no line number.
        (vec!["render", "--scene", "no-such-file.pbrt"], vec!["no-such-file.pbrt: cannot read"]),
    ];
    for (args, needles) in &cases {
        let out = multibounce(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: message lacks '{n}': {err}");
        }
        for debug in ["Os {", "IoError", "ImageError", "panicked", ":0:", "Some("] {
            assert!(!err.contains(debug), "{args:?}: debug output '{debug}': {err}");
        }
    }
    // Our own errors stay on one line.
    let out = multibounce(&["render", "--scene", "no-such-scene"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!((out.status.code(), err.trim().lines().count()), (Some(2), 1), "{err}");
    // A state resumed with other settings names them as the command line does.
    let state = format!("{d}/s.mbstate");
    let common = ["render", "--model", "cui2023", "--resolution", "8x8", "--spp", "1", "--out"];
    let (a_pfm, b_pfm) = (format!("{d}/a.pfm"), format!("{d}/b.pfm"));
    let first: Vec<&str> = common.iter().copied().chain([a_pfm.as_str(), "--state", &state]).collect();
    assert!(multibounce(&first).status.success());
    let second: Vec<&str> =
        common.iter().copied().chain([b_pfm.as_str(), "--resume", &state, "--estimator", "bdpt"]).collect();
    let out = multibounce(&second);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("estimator=bdpt") && err.contains("estimator=default"), "{err}");
    assert!(!err.contains("Bdpt") && !err.contains("HFunction"), "Rust names in: {err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn albedo_json_has_the_documented_fields_and_conserves_energy() {
    let out =
        multibounce(&["albedo", "--json", "--alpha", "0.6", "--theta", "30", "-n", "100000", "--max-bounces", "64"]);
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

/// The default render is the labelled single / cui2023 pair, written to the current
/// folder, and says what it renders when stderr is not a terminal (here: a pipe).
#[test]
fn default_render_writes_the_labelled_pair_as_png_and_exr_in_the_current_directory() {
    let dir = temp_dir("default");
    let out = Command::new(env!("CARGO_BIN_EXE_multibounce")).arg("render").current_dir(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for f in ["multibounce.png", "multibounce.exr"] {
        assert!(dir.join(f).metadata().map(|m| m.len() > 1000).unwrap_or(false), "{f} missing");
    }
    assert!(err.contains("render single: 560x240, 32 spp") && err.contains("render cui2023: 560x240"), "{err}");
    let exr = multibounce_render::image_io::read(&dir.join("multibounce.exr")).unwrap();
    assert_eq!((exr.width, exr.height), (1120, 240), "two panels side by side");
    let png = std::fs::read(dir.join("multibounce.png")).unwrap();
    // PNG header: width and height, big endian, at bytes 16..24; the labels add a strip.
    let be = |o: usize| u32::from_be_bytes([png[o], png[o + 1], png[o + 2], png[o + 3]]);
    assert_eq!(be(16), 1120);
    assert!(be(20) > 240, "no label strip: height {}", be(20));
    std::fs::remove_dir_all(&dir).ok();
}

/// `--max-depth 0` renders emission only; `--uncorrelated` gives exactly the image of the
/// scene file's `"bool uncorrelated" true`, and not the default's; a conductor without a
/// model and a scene without a supported light are said on stderr; `--stats` names the
/// scene's model.
#[test]
fn render_matches_pbrt_and_mitsuba_options_and_says_what_differs() {
    let dir = temp_dir("agree");
    let scene = |name: &str, param: &str, light: &str| {
        let path = dir.join(name);
        std::fs::write(
            &path,
            format!(
                "LookAt 0 -4 2  0 0 0  0 0 1\nCamera \"perspective\" \"float fov\" 30\n\
                 Film \"rgb\" \"integer xresolution\" 16 \"integer yresolution\" 16\nWorldBegin\n{light}\n\
                 Material \"conductor\" \"float roughness\" 0.7 \"bool remaproughness\" false {param}\n\
                 Shape \"sphere\" \"float radius\" 1\n"
            ),
        )
        .unwrap();
        path
    };
    let sky = "LightSource \"infinite\" \"rgb L\" [1 1 1]";
    let plain = scene("plain.pbrt", "", sky);
    let file_uncorrelated = scene("unc.pbrt", "\"string multibounce\" \"single\" \"bool uncorrelated\" true", sky);
    let render = |scene: &std::path::Path, extra: &[&str], out: &str| {
        let out = dir.join(out);
        let mut args = vec!["render", "--scene", scene.to_str().unwrap(), "--spp", "4", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = multibounce(&args);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{args:?}: {err}");
        err
    };
    let err = render(&plain, &["--max-depth", "0"], "d0.pfm");
    assert!(
        err.contains("name no \"string multibounce\"") && err.contains("--model single"),
        "no note on the model: {err}"
    );
    render(&plain, &["--model", "single", "--uncorrelated"], "flag.pfm");
    render(&file_uncorrelated, &[], "param.pfm");
    render(&plain, &["--model", "single"], "correlated.pfm");
    assert!(diff_is_zero(&dir, "flag.pfm", "param.pfm"), "--uncorrelated and the scene parameter differ");
    assert!(!diff_is_zero(&dir, "flag.pfm", "correlated.pfm"), "--uncorrelated changed nothing");
    let dark = scene("dark.pbrt", "\"string multibounce\" \"single\"", "LightSource \"goniometric\" \"rgb I\" [1 1 1]");
    let err = render(&dark, &["--stats", dir.join("st.json").to_str().unwrap()], "dark.pfm");
    assert!(err.contains("no supported light"), "{err}");
    assert!(!err.contains("name no \"string multibounce\""), "the file names its model: {err}");
    let stats = read_stats(&dir);
    assert_eq!(stats["model"], "single", "{stats}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `tables` without `--out` writes into a folder of the user's, not the repository's data.
#[test]
fn tables_default_to_a_folder_of_their_own() {
    let dir = temp_dir("tables");
    let out = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(["tables", "--resolution", "8"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["energy_ggx.csv", "energy_beckmann.csv"] {
        assert!(dir.join("multibounce-tables").join(f).exists(), "{f} missing");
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
    for k in ["wall_seconds", "spp", "samples_per_second", "brdf_time_share", "traversal_time_share"] {
        assert!(stats.get(k).is_some(), "stats lack {k}");
    }
    // Both shares are sampled estimates of disjoint parts of the time.
    let (b, t) = (stats["brdf_time_share"].as_f64().unwrap(), stats["traversal_time_share"].as_f64().unwrap());
    assert!(b > 0.0 && t > 0.0 && b + t < 1.2, "{stats}");
    // One camera ray per sample; the scene has lights, so paths continue and cast shadow rays.
    let rays = &stats["rays_per_second"];
    assert_eq!(rays["camera"].as_f64(), stats["samples_per_second"].as_f64(), "{stats}");
    assert!(rays["continuation"].as_f64().unwrap() > 0.0 && rays["shadow"].as_f64().unwrap() > 0.0, "{stats}");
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
fn quick_report_runs_and_writes_finite_numbers_into_its_own_folder() {
    // Run from an empty folder without --out: everything lands in multibounce-report/,
    // so a report run from the repository root leaves the tracked docs alone.
    let cwd = temp_dir("report");
    let out =
        Command::new(env!("CARGO_BIN_EXE_multibounce")).args(["report", "--quick"]).current_dir(&cwd).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let entries: Vec<_> = std::fs::read_dir(&cwd).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(entries, vec![std::ffi::OsString::from("multibounce-report")], "the report wrote elsewhere");
    let dir = cwd.join("multibounce-report");
    let md = std::fs::read_to_string(dir.join("RESULTS.md")).unwrap();
    for section in [
        "## Efficiency",
        "## Equal-time renders",
        "## MIS pdf",
        "## Rough dielectrics",
        "## Pixel samplers",
        "## Cost of eval and sample",
    ] {
        assert!(md.contains(section), "missing {section}");
    }
    assert!(!md.contains("NaN") && !md.contains("inf"), "non-finite numbers in the report");
    for f in ["efficiency.csv", "efficiency.json", "paper_crops.png", "mis_crops.png", "value_vs_alpha.png"] {
        assert!(dir.join("results").join(f).exists(), "missing {f}");
    }
    std::fs::remove_dir_all(&cwd).ok();
}

#[test]
fn max_bounces_overrides_a_scene_files_maxbounces_even_at_its_default_value() {
    // The file asks for single scattering; --max-bounces 10 (the default value) must still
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
    let (a, b) = (render(&[], "a.exr"), render(&["--max-bounces", "10"], "b.exr"));
    let o = multibounce(&["diff", a.to_str().unwrap(), b.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    let mse: f64 = text.split_whitespace().nth(1).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    assert!(mse > 0.0, "--max-bounces 10 was ignored: {text}");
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

/// `--list-unsupported` lists what a scene file loses, once per kind with its first
/// line, and renders nothing.
#[test]
fn list_unsupported_names_each_ignored_feature_once() {
    let dir = temp_dir("unsupported");
    let scene = dir.join("s.pbrt");
    std::fs::write(
        &scene,
        "WorldBegin\nMaterial \"measured\"\nShape \"sphere\"\nMaterial \"measured\"\nShape \"sphere\"\nMakeNamedMedium \"m\" \"string type\" \"homogeneous\"\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_multibounce"))
        .args(["render", "--scene", scene.to_str().unwrap(), "--list-unsupported"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let measured: Vec<&str> = text.lines().filter(|l| l.contains("measured")).collect();
    assert_eq!(measured.len(), 1, "{text}");
    assert!(measured[0].contains("(2 times)") && measured[0].contains("s.pbrt:2"), "{text}");
    assert!(text.contains("participating media"), "{text}");
    assert!(!dir.join("multibounce.png").exists(), "it rendered");
    std::fs::remove_dir_all(&dir).ok();
}

/// The command line accepts exactly the registry's (model, Fresnel kind) pairs and refuses
/// the rest with the registry's message, directions on both sides of a dielectric
/// included.
#[test]
fn eval_accepts_exactly_the_registrys_model_and_fresnel_pairs() {
    for kind in multibounce::ModelKind::ALL {
        let name = kind.name();
        let out =
            multibounce(&["eval", "--model", name, "--fresnel", "Au", "--wi", "30,0", "--wo", "40,180", "-n", "20"]);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let out = multibounce(&[
            "eval",
            "--model",
            name,
            "--fresnel",
            "dielectric:1.5",
            "--wi",
            "30,0",
            "--wo",
            "140,180",
            "-n",
            "20",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        if kind.info().dielectric() {
            assert!(out.status.success(), "{name}: {err}");
        } else {
            assert_eq!(out.status.code(), Some(2), "{name}: {err}");
            let message = multibounce::ParamError::NoDielectric { model: name }.to_string();
            assert!(err.contains(&message), "{name}: {err}");
        }
    }
}

/// A direction below the surface is a dielectric's: a conductor model refuses it with a
/// message that says so (exit 2), a dielectric evaluates its transmission and its albedo
/// splits into reflection and transmission that add up to the total.
#[test]
fn directions_below_the_surface_are_for_dielectrics() {
    let out = multibounce(&["eval", "--model", "single", "--wi", "30,0", "--wo", "95,0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("95") && err.contains("only reflects") && err.contains("dielectric"), "{err}");
    let out = multibounce(&[
        "albedo",
        "--model",
        "single,heitz2016",
        "--fresnel",
        "dielectric:1.5",
        "--theta",
        "150",
        "-n",
        "40000",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let get = |k: &str| v[k].as_f64().unwrap();
        let (r, t, total) = (get("reflection"), get("transmission"), get("albedo"));
        assert!((r + t - total).abs() < 1e-9 * total.max(1.0), "{v}");
        // From inside glass at 150 degrees (30 from the normal), most light leaves.
        assert!(t > 3.0 * get("transmission_stderr") && t > r, "{v}");
    }
    // A conductor reflects everything: its reflection is its albedo, its transmission 0.
    let out = multibounce(&["albedo", "--model", "cui2023", "--fresnel", "Au", "-n", "20000", "--json"]);
    let v: serde_json::Value = serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    assert_eq!(v["reflection"], v["albedo"], "{v}");
    assert_eq!(v["transmission"].as_f64(), Some(0.0), "{v}");
}

/// Parts of one render, rendered separately (`render --passes A..B --state PART`), merge
/// into the bits of the uninterrupted render, in any order; overlapping parts, parts of
/// other settings and a part without a state are refused with messages that say why.
#[test]
fn parts_merge_into_the_bits_of_one_render() {
    let dir = temp_dir("parts");
    let p = |name: &str| dir.join(name).display().to_string();
    let common = ["render", "--scene", "spheres", "--model", "cui2023", "--resolution", "40x30", "--seed", "9"];
    let run = |extra: &[&str]| {
        let out = multibounce(&common.iter().copied().chain(extra.iter().copied()).collect::<Vec<_>>());
        assert!(out.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    run(&["--spp", "7", "--out", &p("full.pfm")]);
    run(&["--passes", "3..7", "--state", &p("b.mbstate")]);
    run(&["--passes", "0..1", "--state", &p("a1.mbstate")]);
    run(&["--passes", "1..3", "--state", &p("a2.mbstate")]);
    let merge = |parts: &[&str], out: &str| {
        let args: Vec<&str> = ["merge"].into_iter().chain(parts.iter().copied()).chain(["--out", out]).collect();
        multibounce(&args)
    };
    let (b, a1, a2) = (p("b.mbstate"), p("a1.mbstate"), p("a2.mbstate"));
    let out = merge(&[&b, &a2, &a1], &p("merged.pfm"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("one 7 spp render"));
    let full = std::fs::read(p("full.pfm")).unwrap();
    assert_eq!(std::fs::read(p("merged.pfm")).unwrap(), full, "the merged parts differ from the one render");
    // Overlapping passes, another seed, a missing state.
    run(&["--passes", "2..4", "--state", &p("overlap.mbstate")]);
    let out = merge(&[&a2, &p("overlap.mbstate")], &p("x.pfm"));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("overlaps"), "{}", String::from_utf8_lossy(&out.stderr));
    let other = ["render", "--scene", "spheres", "--model", "cui2023", "--resolution", "40x30", "--seed", "10"];
    let out =
        multibounce(&other.iter().copied().chain(["--passes", "7..8", "--state", &p("c.mbstate")]).collect::<Vec<_>>());
    assert!(out.status.success());
    let out = merge(&[&b, &p("c.mbstate")], &p("x.pfm"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(2) && err.contains("different renders") && err.contains("seed=10"), "{err}");
    let out = multibounce(&common.iter().copied().chain(["--passes", "0..2"]).collect::<Vec<_>>());
    assert!(out.status.code() == Some(2) && String::from_utf8_lossy(&out.stderr).contains("--state"));
    let out = multibounce(&common.iter().copied().chain(["--passes", "4..2", "--state", &p("y")]).collect::<Vec<_>>());
    assert!(out.status.code() == Some(2) && String::from_utf8_lossy(&out.stderr).contains("A..B"));
}
