//! `multibounce tables --export DIR --engine NAME`: every engine's file read back by a
//! reader written here from the engine's documented layout (docs/ENGINES.md), its entries
//! equal to the quantity recomputed at the documented sample positions within the
//! storage's precision, and known entries recomputed independently (the closed form
//! `E(alpha = 1, mu = 1) = 1 - ln 2`, and Monte Carlo estimates within 5 sigma).

use half::f16;
use multibounce_cli::engines::{self, Engine, EngineFile, Texels, karis, node, texel_centre};

/// A coarse quadrature: the readers check layout and precision, not the integrals.
const Q: usize = 16;

fn file<'a>(files: &'a [EngineFile], name: &str) -> &'a [u8] {
    &files.iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no {name}")).bytes
}

fn halves_le(bytes: &[u8]) -> Vec<f32> {
    bytes.chunks_exact(2).map(|c| f16::from_bits(u16::from_le_bytes([c[0], c[1]])).to_f32()).collect()
}

fn hex_halves(text: &str) -> Vec<f32> {
    text.split(|c: char| c == ',' || c.is_whitespace())
        .filter_map(|t| t.strip_prefix("0x"))
        .map(|h| f16::from_bits(u16::from_str_radix(h, 16).unwrap()).to_f32())
        .collect()
}

/// `|a - b| <= tol`, with the entry named.
fn close(what: &str, a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{what}: {a} against {b} (tolerance {tol})");
}

/// f16 keeps 11 significant bits: half an ulp is 2^-11 relative, plus subnormals.
fn f16_tol(v: f64) -> f64 {
    v.abs() * 4.9e-4 + 1e-7
}

/// Entries checked per table: the corners and a few inside.
const PROBES: [(usize, usize); 5] = [(0, 0), (3, 11), (7, 2), (15, 15), (9, 6)];

#[test]
fn filament_inc_and_bin_are_rgb16f_in_gl_order() {
    let files = engines::export(Engine::Filament, Q, Texels::Points);
    let n = 128;
    let bin = halves_le(file(&files, "dfg.bin"));
    let inc = hex_halves(std::str::from_utf8(file(&files, "dfg.inc")).unwrap());
    assert_eq!(bin.len(), n * n * 3);
    assert_eq!(inc, bin, "the text and the binary hold the same halves");
    for (y, x) in PROBES.map(|(a, b)| (a * 8 + 3, b * 8 + 1)) {
        let [a, b] = karis(texel_centre(y, n), texel_centre(x, n), Q);
        let at = |c: usize| f64::from(bin[(y * n + x) * 3 + c]);
        close(&format!("filament R at ({x}, {y})"), at(0), b, f16_tol(b));
        close(&format!("filament G at ({x}, {y})"), at(1), a + b, f16_tol(a + b));
        let r = texel_centre(y, n);
        let cloth = multibounce::models::energy::charlie_dfg(r * r, texel_centre(x, n), Q);
        close(&format!("filament B (cloth) at ({x}, {y})"), at(2), cloth, f16_tol(cloth));
    }
}

#[test]
fn bevy_ktx2_is_r16g16_sfloat_with_a_basic_descriptor() {
    let files = engines::export(Engine::Bevy, Q, Texels::Points);
    let f = file(&files, "dfg.ktx2");
    let u32_at = |o: usize| u32::from_le_bytes(f[o..o + 4].try_into().unwrap());
    let u64_at = |o: usize| u64::from_le_bytes(f[o..o + 8].try_into().unwrap());
    assert_eq!(&f[..12], &[0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A]);
    let header: Vec<u32> = (0..9).map(|i| u32_at(12 + 4 * i)).collect();
    assert_eq!(
        header,
        [83, 2, 64, 64, 0, 0, 1, 1, 0],
        "vkFormat, typeSize, size, depth, layers, faces, levels, scheme"
    );
    let (dfd_offset, dfd_len) = (u32_at(48) as usize, u32_at(52) as usize);
    assert_eq!(u32_at(dfd_offset) as usize, dfd_len, "dfdTotalSize");
    // Basic block: colour model RGBSDA, linear, 4 bytes per texel; two 16-bit float samples.
    assert_eq!(f[dfd_offset + 12], 1);
    assert_eq!(f[dfd_offset + 14], 1);
    assert_eq!(f[dfd_offset + 20], 4);
    for s in 0..2 {
        let o = dfd_offset + 28 + 16 * s;
        assert_eq!(u16::from_le_bytes([f[o], f[o + 1]]) as usize, 16 * s);
        assert_eq!(f[o + 2], 15);
        assert_eq!(f[o + 3], 0xC0 | s as u8);
    }
    let (level_offset, level_len) = (u64_at(80) as usize, u64_at(88) as usize);
    assert_eq!(level_offset % 8, 0);
    assert_eq!(level_len, 64 * 64 * 4);
    let data = halves_le(&f[level_offset..level_offset + level_len]);
    for (y, x) in PROBES.map(|(a, b)| (a * 4 + 1, b * 4 + 2)) {
        let [a, b] = karis(texel_centre(y, 64), texel_centre(x, 64), Q);
        close(&format!("bevy A at ({x}, {y})"), f64::from(data[(y * 64 + x) * 2]), a, f16_tol(a));
        close(&format!("bevy B at ({x}, {y})"), f64::from(data[(y * 64 + x) * 2 + 1]), b, f16_tol(b));
    }
}

#[test]
fn three_data_is_16_by_16_rg_halves_rows_of_nov() {
    let files = engines::export(Engine::Three, Q, Texels::Points);
    let text = std::str::from_utf8(file(&files, "DFGLUTData.data.js")).unwrap();
    let body = text.split("new Uint16Array( [").nth(1).unwrap().split("] );").next().unwrap();
    let data = hex_halves(body);
    assert_eq!(data.len(), 16 * 16 * 2);
    for (row, col) in PROBES {
        let [a, b] = karis(texel_centre(col, 16), texel_centre(row, 16), Q);
        close(&format!("three A at row {row} col {col}"), f64::from(data[(row * 16 + col) * 2]), a, f16_tol(a));
        close(&format!("three B at row {row} col {col}"), f64::from(data[(row * 16 + col) * 2 + 1]), b, f16_tol(b));
    }
}

#[test]
fn godot_rg16f_rows_run_from_rough_to_smooth() {
    let files = engines::export(Engine::Godot, Q, Texels::Points);
    let data = halves_le(file(&files, "dfg_lut.rg16f"));
    let n = 128;
    assert_eq!(data.len(), n * n * 2);
    for (y, x) in PROBES.map(|(a, b)| (a * 8 + 5, b * 8)) {
        let r = (n as f32 - 0.5 - y as f32) / n as f32;
        let [a, b] = karis(r, texel_centre(x, n), Q);
        close(&format!("godot R at ({x}, {y})"), f64::from(data[(y * n + x) * 2]), b, f16_tol(b));
        close(&format!("godot G at ({x}, {y})"), f64::from(data[(y * n + x) * 2 + 1]), a + b, f16_tol(a + b));
    }
}

/// Cycles' tables by name, parsed as Cycles' `shader.tables` is laid out.
fn cycles_tables(text: &str) -> Vec<(String, Vec<f64>)> {
    let mut out = Vec::new();
    for part in text.split("static const float table_").skip(1) {
        let (head, rest) = part.split_once("] = {").unwrap();
        let (name, count) = head.split_once('[').unwrap();
        let body = rest.split("};").next().unwrap();
        let values: Vec<f64> = body
            .split(',')
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .map(|t| t.trim_end_matches('f').parse().unwrap())
            .collect();
        assert_eq!(values.len(), count.parse::<usize>().unwrap(), "{name}");
        out.push((name.to_string(), values));
    }
    out
}

#[test]
fn cycles_tables_are_the_six_albedo_tables_in_cycles_layout() {
    let files = engines::export(Engine::Cycles, Q, Texels::Points);
    let tables = cycles_tables(std::str::from_utf8(file(&files, "shader.tables")).unwrap());
    let names: Vec<&str> = tables.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["ggx_E", "ggx_Eavg", "ggx_glass_E", "ggx_glass_Eavg", "ggx_glass_inv_E", "ggx_glass_inv_Eavg"]);
    let get = |name: &str| &tables.iter().find(|(n, _)| n == name).unwrap().1;
    // ggx_E[mu][r] on nodes i / 31; 6 decimals.
    for (j, i) in PROBES.map(|(a, b)| (a * 2 + 1, b * 2)) {
        let e: f64 = karis(node(i, 32), node(j, 32), Q).iter().sum();
        close(&format!("ggx_E mu {j} r {i}"), get("ggx_E")[j * 32 + i], e, 6e-7);
    }
    // ggx_glass_E[z][mu][r] on nodes i / 15, z = sqrt((eta - 1) / (eta + 1)).
    for (k, j, i) in [(0, 0, 0), (3, 5, 7), (8, 8, 8), (15, 15, 15), (12, 2, 9)] {
        let e = engines::glass_albedo(node(i, 16), node(j, 16), engines::cycles_ior(k), Q);
        close(&format!("glass_E z {k} mu {j} r {i}"), get("ggx_glass_E")[(k * 16 + j) * 16 + i], e, 6e-7);
        let inv = engines::glass_albedo(node(i, 16), node(j, 16), 1.0 / engines::cycles_ior(k), Q);
        close(&format!("glass_inv_E z {k} mu {j} r {i}"), get("ggx_glass_inv_E")[(k * 16 + j) * 16 + i], inv, 6e-7);
    }
    // The averages are 2 int E mu dmu of the same E: between the extremes of their rows.
    for (i, avg) in get("ggx_Eavg").iter().enumerate() {
        let row: Vec<f64> = (0..32).map(|j| get("ggx_E")[j * 32 + i]).collect();
        let (lo, hi) = row.iter().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        assert!(*avg >= lo - 1e-3 && *avg <= hi + 1e-3, "ggx_Eavg[{i}] = {avg} outside [{lo}, {hi}]");
    }
}

/// The closed form at normal incidence and alpha = 1: `E = 1 - ln 2` (at `mu = 1` both
/// masking forms give `G2 / G1 = 1 / (1 + Lambda_o)`), from the default quadrature.
#[test]
fn a_known_entry_is_one_minus_ln_2() {
    let e: f64 = karis(1.0, 1.0, engines::QUADRATURE).iter().sum();
    close("E(alpha 1, mu 1)", e, 1.0 - std::f64::consts::LN_2, 1e-4);
}

/// One entry of each quantity against a Monte Carlo estimate written here (random
/// visible normals instead of the quadrature's midpoints) within 5 sigma plus the
/// quadrature's own error bound (1e-4): the split-sum pair and Cycles' glass albedo
/// entering and leaving.
#[test]
fn entries_agree_with_an_independent_monte_carlo() {
    use multibounce::sampling::{stream, uniform};
    use multibounce::{Distribution, Microfacet};
    let mc = |r: f32, mu: f32, eta: Option<f32>, seed: u64| -> [(f64, f64); 2] {
        let mf = Microfacet::isotropic(Distribution::Ggx, r * r).unwrap();
        let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
        let li = f64::from(mf.lambda_unsigned(wi));
        let g = |o: glam::Vec3| (1.0 + li) / (1.0 + li + f64::from(mf.lambda_unsigned(o)));
        let mut rng = stream(seed, 0);
        let n = 400_000;
        let mut acc = [[0.0f64; 2]; 2];
        for _ in 0..n {
            let m = mf.sample_visible(wi, uniform(&mut rng), uniform(&mut rng));
            let c = wi.dot(m);
            let o = 2.0 * c * m - wi;
            let v = match eta {
                None if o.z > 0.0 => {
                    let fc = (1.0 - f64::from(c)).powi(5);
                    [g(o) * (1.0 - fc), g(o) * fc]
                }
                None => [0.0, 0.0],
                Some(eta) => {
                    let (f, cos_t) = multibounce::materials::dielectric_fresnel(c, 1.0 / eta);
                    let t = (-wi / eta + (c / eta - cos_t) * m).normalize();
                    let r = if o.z > 0.0 { f64::from(f) * g(o) } else { 0.0 };
                    let tr = if f < 1.0 && t.z < 0.0 { f64::from(1.0 - f) * g(t) } else { 0.0 };
                    [r + tr, 0.0]
                }
            };
            for k in 0..2 {
                acc[k][0] += v[k];
                acc[k][1] += v[k] * v[k];
            }
        }
        acc.map(|[s, s2]| {
            let mean = s / n as f64;
            (mean, ((s2 / n as f64 - mean * mean) / n as f64).sqrt())
        })
    };
    for (r, mu) in [(0.3f32, 0.7f32), (0.8, 0.2)] {
        let [a, b] = karis(r, mu, engines::QUADRATURE);
        let [(ma, sa), (mb, sb)] = mc(r, mu, None, 1);
        close(&format!("A at r {r}, mu {mu}"), a, ma, 5.0 * sa + 1e-4);
        close(&format!("B at r {r}, mu {mu}"), b, mb, 5.0 * sb + 1e-4);
    }
    for (r, mu, eta) in [(0.5f32, 0.6f32, 1.5f32), (0.7, 0.4, 1.0 / 1.5)] {
        let e = engines::glass_albedo(r, mu, eta, engines::QUADRATURE);
        let [(m, s), _] = mc(r, mu, Some(eta), 2);
        close(&format!("glass E at r {r}, mu {mu}, eta {eta}"), e, m, 5.0 * s + 1e-4);
    }
}

/// The fitted texels (the default) bring the engine's bilinear, clamp-to-edge lookup of
/// `E` closer to the quantity than point values, in the mean square and at the worst
/// point (three.js's 16 x 16 texture, where the clamp past the outer centres errs most),
/// checked on a grid the fit never saw.
#[test]
fn fitted_texels_are_closer_to_e_than_point_values_under_the_engines_lookup() {
    let n = 16;
    let lookup = |t: &[[f64; 2]], r: f64, mu: f64| {
        let at = |x: f64| {
            let x = (x * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
            let i = (x.floor() as usize).min(n - 2);
            (i, x - i as f64)
        };
        let ((i, s), (j, u)) = (at(r), at(mu));
        let e = |i: usize, j: usize| t[i * n + j][0] + t[i * n + j][1];
        (e(i, j) * (1.0 - u) + e(i, j + 1) * u) * (1.0 - s) + (e(i + 1, j) * (1.0 - u) + e(i + 1, j + 1) * u) * s
    };
    let points = engines::karis_texture(n, Q, Texels::Points);
    let fitted = engines::karis_texture(n, Q, Texels::Fitted);
    let (mut sq, mut worst) = ([0.0f64; 2], [0.0f64; 2]);
    for a in 0..=40 {
        for b in 0..=40 {
            let (r, mu) = (0.02 + 0.98 * f64::from(a) / 40.0, 0.02 + 0.98 * f64::from(b) / 40.0);
            let e: f64 = karis(r as f32, mu as f32, Q).iter().sum();
            for (k, t) in [&points, &fitted].into_iter().enumerate() {
                let d = (lookup(t, r, mu) - e).abs();
                sq[k] += d * d;
                worst[k] = worst[k].max(d);
            }
        }
    }
    // The L2 projection is the best bilinear texture in the mean square over the square,
    // so on any fine grid it must not lose to the point values (measured: 0.75x their mean
    // square, 0.89x their worst error, at the test's 16-point quadrature).
    println!("fitted / points: mean square {:.3}, worst {:.3}", sq[1] / sq[0], worst[1] / worst[0]);
    assert!(sq[1] < sq[0], "mean square: fitted {} against points {}", sq[1], sq[0]);
    assert!(worst[1] < worst[0], "worst: fitted {} against points {}", worst[1], worst[0]);
}

fn multibounce(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_multibounce")).args(args).output().expect("run multibounce")
}

/// The command line end to end: `tables --export DIR --engine three --quick`, then
/// `check-engine three --shipped` on that file writes its plot and summary; a file that
/// is not the engine's format is a clear error, not a panic.
#[test]
fn export_and_check_engine_from_the_command_line() {
    let dir = std::env::temp_dir().join(format!("mb-engines-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let export = dir.join("three");
    let out = multibounce(&["tables", "--export", export.to_str().unwrap(), "--engine", "three", "--quick"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let shipped = export.join("DFGLUTData.data.js");
    assert!(shipped.exists());
    let check = dir.join("check");
    let out = multibounce(&[
        "check-engine",
        "three",
        "--shipped",
        shipped.to_str().unwrap(),
        "--out",
        check.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(check.join("three_furnace.png").exists() && check.join("three.md").exists());
    let md = std::fs::read_to_string(check.join("three.md")).unwrap();
    assert!(md.contains("| ours, fitted (the default) |") && md.contains("shipped"), "{md}");
    // Not a KTX2 file for bevy, not a table for cycles.
    for engine in ["bevy", "cycles"] {
        let out = multibounce(&[
            "check-engine",
            engine,
            "--shipped",
            shipped.to_str().unwrap(),
            "--out",
            check.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && !err.contains("panicked"), "{engine}: {err}");
        assert!(err.contains("KTX2") || err.contains("table_ggx_E"), "{engine}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
