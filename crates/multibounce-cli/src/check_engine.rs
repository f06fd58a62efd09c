//! `multibounce check-engine NAME [--shipped FILE]`: an engine's energy compensation
//! (its own formula, its own table lookup) with the table it ships and with ours, against
//! the exact model: the white furnace (F0 = 1, where every engine's formula is exact, so
//! all of its error is the table's) and the directional albedo at Schlick F0 < 1 (where
//! the formula's own error shows: what no table can fix). Direct lighting: the engine's
//! single-scattering lobe (integrated exactly here) times its compensation factor.
//!
//! Shipped tables are read as the engines ship them (three.js `DFGLUTData.js`, Bevy's
//! `dfg.ktx2` with its zstd supercompression, Cycles' `shader.tables`, Filament's
//! `dfg.inc` or `dfg.bin`, Godot's texture as raw RG16F). Filament and Godot generate
//! theirs at build or start-up time: without `--shipped`, their generators are emulated
//! from their documented algorithms (1024 Hammersley samples per texel; docs/ENGINES.md).

use crate::plot::{self, Series};
use half::f16;
use multibounce::Distribution;
use multibounce::models::tabulated;
use multibounce_cli::engines::{self, Engine};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct CheckEngineArgs {
    /// The engine: filament, bevy, three, godot or cycles.
    #[arg(value_enum)]
    engine: Engine,
    /// The engine's own table as it ships it (three: DFGLUTData.js; bevy: dfg.ktx2;
    /// cycles: shader.tables; filament: dfg.inc or dfg.bin; godot: raw RG16F 128x128).
    /// Without it, filament's and godot's generators are emulated and the others compare
    /// ours alone.
    #[arg(long)]
    shipped: Option<PathBuf>,
    /// Folder for the plot (ENGINE_furnace.png) and the summary (ENGINE.md).
    #[arg(long, default_value = "multibounce-engines")]
    out: PathBuf,
}

/// An engine's single-scattering albedo table `E(r, mu)` (`F = 1`) and how it is read.
#[derive(Clone, Debug)]
pub struct Lut {
    /// `e[i_r][i_mu]`.
    e: Vec<Vec<f64>>,
    /// Cycles' `E_avg(r)`.
    e_avg: Option<Vec<f64>>,
    /// Cycles' glass albedo entering and leaving, `[z][mu][r]` on 16 nodes each.
    glass: Option<[Vec<f64>; 2]>,
    /// Texel centres with clamp-to-edge (GPU textures) or nodes `i / (n - 1)` (Cycles).
    centres: bool,
    /// Godot's rows run from rough to smooth.
    descending: bool,
}

/// Linear interpolation weights of `t` in `[0, 1]` over `n` samples.
fn locate(t: f64, n: usize, centres: bool) -> (usize, usize, f64) {
    let x = if centres { t * n as f64 - 0.5 } else { t * (n - 1) as f64 };
    let x = x.clamp(0.0, (n - 1) as f64);
    let i = (x.floor() as usize).min(n - 1);
    (i, (i + 1).min(n - 1), x - i as f64)
}

impl Lut {
    /// Bilinear lookup as the engine filters it.
    fn lookup(&self, table: &[Vec<f64>], r: f64, mu: f64) -> f64 {
        let r = if self.descending { 1.0 - r } else { r };
        let (i0, i1, s) = locate(r, table.len(), self.centres);
        let (j0, j1, t) = locate(mu, table[0].len(), self.centres);
        let row = |i: usize| table[i][j0] * (1.0 - t) + table[i][j1] * t;
        row(i0) * (1.0 - s) + row(i1) * s
    }

    fn e(&self, r: f64, mu: f64) -> f64 {
        self.lookup(&self.e, r, mu)
    }
}

fn halves(bytes: &[u8]) -> Vec<f64> {
    bytes.chunks_exact(2).map(|c| f64::from(f16::from_bits(u16::from_le_bytes([c[0], c[1]])).to_f32())).collect()
}

fn hex_halves(text: &str) -> Vec<f64> {
    text.split(|c: char| c == ',' || c.is_whitespace() || c == '[' || c == ']')
        .filter_map(|t| t.strip_prefix("0x"))
        .filter_map(|h| u16::from_str_radix(h, 16).ok())
        .map(|h| f64::from(f16::from_bits(h).to_f32()))
        .collect()
}

/// A square texture of `channels` halves per texel, `row`-major, as `e[row][col]` of
/// the channel sum selected by `e_of`.
fn square(values: &[f64], channels: usize, e_of: impl Fn(&[f64]) -> f64) -> Result<Vec<Vec<f64>>, String> {
    let texels = values.len() / channels;
    let n = (texels as f64).sqrt().round() as usize;
    if n * n * channels != values.len() || n < 2 {
        return Err(format!("{} values are not a square texture of {channels} channels", values.len()));
    }
    Ok((0..n).map(|row| (0..n).map(|col| e_of(&values[(row * n + col) * channels..][..channels])).collect()).collect())
}

fn transpose(t: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    (0..t[0].len()).map(|j| t.iter().map(|row| row[j]).collect()).collect()
}

/// Reads a shipped (or exported) table of `engine`.
pub fn read(engine: Engine, path: &Path) -> Result<Lut, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let text = || String::from_utf8_lossy(&bytes).into_owned();
    let gpu = |e| Lut { e, e_avg: None, glass: None, centres: true, descending: false };
    match engine {
        // Rows are NoV, columns roughness, channels (A, B).
        Engine::Three => {
            let t = text();
            let body = t.split("Uint16Array(").nth(1).ok_or("no Uint16Array in the file")?;
            let body = body.split(']').next().unwrap_or_default();
            Ok(gpu(transpose(square(&hex_halves(body), 2, |c| c[0] + c[1])?)))
        }
        Engine::Bevy => Ok(gpu(square(&ktx2_level(&bytes)?, 2, |c| c[0] + c[1])?)),
        Engine::Godot => Ok(Lut { descending: true, ..gpu(square(&halves(&bytes), 2, |c| c[1])?) }),
        Engine::Filament => {
            let values =
                if bytes.starts_with(b"//") || bytes.starts_with(b"0x") { hex_halves(&text()) } else { halves(&bytes) };
            let channels = if square(&values, 3, |c| c[1]).is_ok() { 3 } else { 2 };
            Ok(gpu(square(&values, channels, |c| c[1])?))
        }
        Engine::Cycles => {
            let t = text();
            let table = |name: &str| -> Result<Vec<f64>, String> {
                let start = t.find(&format!("table_{name}[")).ok_or(format!("no table_{name}"))?;
                let body = t[start..].split_once('{').map(|(_, b)| b).unwrap_or_default();
                let body = body.split("};").next().unwrap_or_default();
                body.split(',')
                    .map(|v| v.trim().trim_end_matches('f').parse::<f64>().map_err(|e| format!("table_{name}: {e}")))
                    .collect()
            };
            let e = table("ggx_E")?;
            if e.len() != 32 * 32 {
                return Err(format!("table_ggx_E has {} values, expected 1024", e.len()));
            }
            // ggx_E[mu][r]: as e[r][mu].
            let e = (0..32).map(|i| (0..32).map(|j| e[j * 32 + i]).collect()).collect();
            let glass = [table("ggx_glass_E")?, table("ggx_glass_inv_E")?];
            if glass.iter().any(|g| g.len() != 4096) {
                return Err("the glass tables do not have 16 x 16 x 16 values".into());
            }
            Ok(Lut { e, e_avg: Some(table("ggx_Eavg")?), glass: Some(glass), centres: false, descending: false })
        }
    }
}

/// The first level of a KTX2 file in R16G16_SFLOAT, zstd-supercompressed or not.
fn ktx2_level(f: &[u8]) -> Result<Vec<f64>, String> {
    let u32_at = |o: usize| f.get(o..o + 4).map(|b| u32::from_le_bytes(b.try_into().unwrap_or_default()));
    let u64_at = |o: usize| f.get(o..o + 8).map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()));
    if f.get(..12) != Some(&[0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A][..]) {
        return Err("not a KTX2 file".into());
    }
    let (Some(format), Some(scheme), Some(offset), Some(length)) = (u32_at(12), u32_at(44), u64_at(80), u64_at(88))
    else {
        return Err("truncated KTX2 header".into());
    };
    if format != 83 {
        return Err(format!("KTX2 vkFormat {format}, expected 83 (R16G16_SFLOAT)"));
    }
    let data = f.get(offset as usize..(offset + length) as usize).ok_or("KTX2 level past the end")?;
    match scheme {
        0 => Ok(halves(data)),
        2 => {
            let mut out = Vec::new();
            let mut decoder = ruzstd::decoding::StreamingDecoder::new(data).map_err(|e| format!("zstd: {e}"))?;
            std::io::Read::read_to_end(&mut decoder, &mut out).map_err(|e| format!("zstd: {e}"))?;
            Ok(halves(&out))
        }
        s => Err(format!("KTX2 supercompression {s} is not read")),
    }
}

/// Radical inverse in base 2.
fn radical_inverse(i: u32) -> f64 {
    f64::from(i.reverse_bits()) / 4_294_967_296.0
}

/// The DFG generators Filament's `cmgen` and Godot's `integrate_dfg` run, emulated from
/// their documented algorithms: 1024 Hammersley points per texel, half vectors sampled
/// with density `D(h) cos(theta_h)`, `l = reflect(v, h)`, the estimate `4 V NoL VoH / NoH`
/// (Filament: height-correlated `V`) or `G VoH / (NoH NoV)` (Godot: separable Schlick-Smith,
/// `k = alpha / 2`). Filament's roughness rows are read as its code computes them, one
/// texel above the centres (`r = (j + 1.5) / n`, clamped to 1).
fn emulate(engine: Engine) -> Lut {
    let (n, filament) = match engine {
        Engine::Filament => (128usize, true),
        _ => (128, false),
    };
    let samples = 1024u32;
    let e: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|j| {
            let r = if filament { ((j as f64 + 1.5) / n as f64).min(1.0) } else { (j as f64 + 0.5) / n as f64 };
            let a = r * r;
            (0..n)
                .map(|i| {
                    let nv = (i as f64 + 0.5) / n as f64;
                    let v = glam::DVec3::new((1.0 - nv * nv).sqrt(), 0.0, nv);
                    let mut sum = 0.0;
                    for s in 0..samples {
                        let (u, w) = (f64::from(s) / f64::from(samples), radical_inverse(s));
                        let ch = ((1.0 - u) / (1.0 + (a * a - 1.0) * u)).sqrt();
                        let sh = (1.0 - ch * ch).max(0.0).sqrt();
                        let phi = std::f64::consts::TAU * w;
                        let h = glam::DVec3::new(sh * phi.cos(), sh * phi.sin(), ch);
                        let vh = v.dot(h);
                        let l = 2.0 * vh * h - v;
                        let nl = l.z;
                        if nl <= 0.0 || vh <= 0.0 {
                            continue;
                        }
                        sum += if filament {
                            let gv = nl * (nv * nv * (1.0 - a * a) + a * a).sqrt();
                            let gl = nv * (nl * nl * (1.0 - a * a) + a * a).sqrt();
                            4.0 * (0.5 / (gv + gl)) * nl * vh / ch
                        } else {
                            let k = a / 2.0;
                            let g = nv / (nv * (1.0 - k) + k) * nl / (nl * (1.0 - k) + k);
                            g * vh / (ch * nv)
                        };
                    }
                    sum / f64::from(samples)
                })
                .collect()
        })
        .collect();
    Lut { e, e_avg: None, glass: None, centres: true, descending: false }
}

/// Our table of `engine`, read back from its own export (so that the reader is the one
/// the shipped file goes through).
fn ours(engine: Engine, texels: engines::Texels, scratch: &Path) -> Result<Lut, String> {
    let files = engines::export(engine, engines::QUADRATURE, texels);
    let f = files.iter().find(|f| f.name != "dfg.inc").ok_or("no file")?;
    let tag = if texels == engines::Texels::Points { "points" } else { "fitted" };
    let path = scratch.join(format!("{tag}_{}", f.name));
    crate::atomic_write(&path, &f.bytes)?;
    read(engine, &path)
}

/// The compensated directional albedo of the engine's direct lighting for Schlick `f0`:
/// the true single-scattering albedo `f0 A + B` times the engine's factor.
fn compensated(engine: Engine, lut: &Lut, r: f64, mu: f64, f0: f64, ab: [f64; 2]) -> f64 {
    let e_tab = lut.e(r, mu);
    let ess = f0 * ab[0] + ab[1];
    match engine {
        Engine::Cycles => {
            let e_avg = lut.e_avg.as_ref().map_or(e_tab, |avg| {
                let (i0, i1, s) = locate(r, avg.len(), false);
                avg[i0] * (1.0 - s) + avg[i1] * s
            });
            let fss = f0 + (1.0 - f0) / 21.0;
            let fms = fss * e_avg / (1.0 - fss * (1.0 - e_avg));
            ess * (1.0 + fms * (1.0 - e_tab) / e_tab)
        }
        _ => ess * (1.0 + f0 * (1.0 / e_tab - 1.0)),
    }
}

/// The exact model's directional albedo for Schlick `f0` at every collision: single
/// scattering `f0 A + B` plus the walk's tabulated `E_ms`.
fn exact(r: f64, mu: f64, f0: f64, ab: [f64; 2]) -> f64 {
    let ms = tabulated::data(Distribution::Ggx).e_ms(r as f32, mu as f32, f0 as f32);
    f0 * ab[0] + ab[1] + f64::from(ms)
}

/// Cycles' glass albedo table `g[z][mu][r]` read trilinearly at its nodes.
fn glass_lookup(g: &[f64], r: f64, mu: f64, z: f64) -> f64 {
    let (i0, i1, a) = locate(r, 16, false);
    let (j0, j1, b) = locate(mu, 16, false);
    let (k0, k1, c) = locate(z, 16, false);
    let at = |k: usize, j: usize, i: usize| g[(k * 16 + j) * 16 + i];
    let plane = |k: usize| {
        let row = |j: usize| at(k, j, i0) * (1.0 - a) + at(k, j, i1) * a;
        row(j0) * (1.0 - b) + row(j1) * b
    };
    plane(k0) * (1.0 - c) + plane(k1) * c
}

/// The glass furnace of Cycles' `1 / E` scaling: its lobe's albedo (computed here) over
/// the table's, against the walk's 1 (nothing is absorbed), for indices 1.33, 1.5, 2 and
/// their inverses: the largest `|E / E_table - 1|`.
fn glass_furnace(g: &[Vec<f64>; 2], steps: &[f64]) -> f64 {
    let points: Vec<(f64, f64, f32, usize)> = [1.33f32, 1.5, 2.0]
        .iter()
        .flat_map(|&eta| [(eta, 0usize), (1.0 / eta, 1)])
        .flat_map(|(eta, t)| {
            steps.iter().step_by(2).flat_map(move |&r| steps.iter().step_by(2).map(move |&mu| (r, mu, eta, t)))
        })
        .collect();
    points
        .into_par_iter()
        .map(|(r, mu, eta, t)| {
            let e = engines::glass_albedo(r as f32, mu as f32, eta, 48);
            let ior = if t == 0 { f64::from(eta) } else { 1.0 / f64::from(eta) };
            let z = ((ior - 1.0) / (ior + 1.0)).sqrt();
            (e / glass_lookup(&g[t], r, mu, z) - 1.0).abs()
        })
        .reduce(|| 0.0, f64::max)
}

/// The largest error of the engine's direct-lighting albedo for gold, copper and
/// aluminium (Schlick with each channel's normal reflectance, as the engines shade a
/// metal) against the exact model with the metals' own Fresnel (`cui2023`, 20 000
/// samples per point; its standard error is under 0.004), over roughness 0.2-1 and NoV
/// 0.2-1.
fn metal_error(engine: Engine, lut: &Lut) -> Result<f64, String> {
    let mut points = Vec::new();
    for metal in ["Au", "Cu", "Al"] {
        for r in [0.2f64, 0.4, 0.6, 0.8, 1.0] {
            for mu in [0.2f64, 0.5, 0.8, 1.0] {
                points.push((metal, r, mu));
            }
        }
    }
    let errors: Result<Vec<f64>, String> = points
        .into_par_iter()
        .enumerate()
        .map(|(k, (metal, r, mu))| {
            let fresnel = multibounce::Fresnel::preset(metal).map_err(|e| e.to_string())?;
            let mf =
                multibounce::Microfacet::isotropic(Distribution::Ggx, (r * r) as f32).map_err(|e| e.to_string())?;
            let params = multibounce::Params::new(mf, fresnel);
            let model =
                multibounce::models::build(multibounce::ModelKind::Cui2023, params, multibounce::Options::default())
                    .map_err(|e| e.to_string())?;
            let wi = glam::Vec3::new((1.0 - mu * mu).sqrt() as f32, 0.0, mu as f32);
            let mut rng = multibounce::sampling::stream(17, k as u64);
            let exact = multibounce::estimate::albedo(model.as_ref(), wi, 20_000, 1, &mut rng).rgb;
            let ab = engines::karis(r as f32, mu as f32, 64);
            let f0 = fresnel.f0();
            Ok((0..3)
                .map(|c| (compensated(engine, lut, r, mu, f64::from(f0[c]), ab) - f64::from(exact[c])).abs())
                .fold(0.0, f64::max))
        })
        .collect();
    Ok(errors?.into_iter().fold(0.0, f64::max))
}

/// Statistics of `|x - reference|` over the grid.
#[derive(Clone, Copy, Debug, Default)]
struct Error {
    max: f64,
    mean: f64,
    at: (f64, f64),
}

fn errors(grid: &[(f64, f64, [f64; 2])], f: impl Fn(f64, f64, [f64; 2]) -> f64) -> Error {
    let mut e = Error::default();
    for &(r, mu, ab) in grid {
        let d = f(r, mu, ab).abs();
        e.mean += d / grid.len() as f64;
        if d > e.max {
            e.max = d;
            e.at = (r, mu);
        }
    }
    e
}

pub fn run(a: CheckEngineArgs) -> Result<(), String> {
    multibounce_cli::output::prepare_folder(&a.out)?;
    let name = a.engine.name();
    // The shipped file first: a wrong one fails before anything is computed.
    let (theirs, source) = match (&a.shipped, a.engine) {
        (Some(p), e) => (
            Some(read(e, p)?),
            format!("shipped (`{}`)", p.file_name().map_or(String::new(), |f| f.to_string_lossy().into_owned())),
        ),
        (None, e @ (Engine::Filament | Engine::Godot)) => (Some(emulate(e)), "its generator, emulated".to_string()),
        (None, _) => (None, String::new()),
    };
    let fitted = ours(a.engine, engines::Texels::Fitted, &a.out)?;
    let points = ours(a.engine, engines::Texels::Points, &a.out)?;
    // Roughness and cosine between and on texels, away from r = 0 (specular engines
    // switch to other code there): 0.05 .. 1 by 0.05, mu 0.05 .. 1 by 0.05.
    let steps: Vec<f64> = (1..=20).map(|k| f64::from(k) * 0.05).collect();
    let grid: Vec<(f64, f64, [f64; 2])> = steps
        .iter()
        .flat_map(|&r| steps.iter().map(move |&mu| (r, mu)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(r, mu)| (r, mu, engines::karis(r as f32, mu as f32, 96)))
        .collect();
    let mut md = format!(
        "## {name}\n\nDirect lighting: the single-scattering GGX lobe (height-correlated Smith) times {name}'s compensation factor, over perceptual roughness 0.05-1 and NoV 0.05-1 (400 points, between texels as well as on them), against the exact model (`cui2023`: single scattering plus the walk's tabulated `E_ms`, Schlick F0 at every collision).\n\n| table | furnace F0 = 1: max abs error (at r, NoV) | mean | F0 0.04: max | F0 0.5: max | F0 0.9: max | Au, Cu, Al: max |{}\n|---|---|---|---|---|---|---|{}\n",
        if a.engine == Engine::Cycles { " glass furnace: max |E / E_table - 1| |" } else { "" },
        if a.engine == Engine::Cycles { "---|" } else { "" }
    );
    let mut curves = Vec::new();
    let mut tables: Vec<(&str, &str, &Lut)> = vec![("ours, fitted (the default)", "ours", &fitted)];
    if a.engine != Engine::Cycles {
        tables.push(("ours, point values (`--point-values`)", "ours, points", &points));
    }
    let short = if a.shipped.is_some() { "shipped" } else { "emulated" };
    tables.extend(theirs.as_ref().map(|t| (source.as_str(), short, t)));
    for (label, tag, lut) in tables {
        let furnace = errors(&grid, |r, mu, ab| compensated(a.engine, lut, r, mu, 1.0, ab) - 1.0);
        let at = |f0: f64| errors(&grid, |r, mu, ab| compensated(a.engine, lut, r, mu, f0, ab) - exact(r, mu, f0, ab));
        let (e1, e2, e3) = (at(0.04), at(0.5), at(0.9));
        let metals = metal_error(a.engine, lut)?;
        let glass = lut.glass.as_ref().map_or(String::new(), |g| format!(" {:.4} |", glass_furnace(g, &steps)));
        let _ = writeln!(
            md,
            "| {label} | {:.4} ({:.2}, {:.2}) | {:.4} | {:.4} | {:.4} | {:.4} | {metals:.4} |{glass}",
            furnace.max, furnace.at.0, furnace.at.1, furnace.mean, e1.max, e2.max, e3.max
        );
        for mu in [0.1, 0.5, 1.0] {
            let points = steps
                .iter()
                .map(|&r| {
                    let ab = engines::karis(r as f32, mu as f32, 96);
                    (r as f32, compensated(a.engine, lut, r, mu, 1.0, ab) as f32)
                })
                .collect();
            curves.push(Series { name: format!("{tag}, NoV {mu}"), points });
        }
    }
    let glass_note = if a.engine == Engine::Cycles {
        " The glass column: Cycles' glass lobe (integrated here) divided by the table's `E`, against the walk's 1, at eta 1.33, 1.5, 2 and their inverses."
    } else {
        ""
    };
    let _ = writeln!(
        md,
        "\nAt F0 = 1 the formula is exact (every engine's factor becomes `1 / E`), so the furnace error is the table's, and with our values the layout's (its resolution and the clamp past the outer texels); at F0 < 1 the columns give the formula's error against the exact model, which with our table is what no table can fix. The metals column shades each channel with Schlick at the metal's normal reflectance, as the engines do, against `cui2023` with the metal's own Fresnel (20 000 samples per point, standard error under 0.004).{}",
        glass_note
    );
    let png = a.out.join(format!("{name}_furnace.png"));
    plot::line_chart(
        &png,
        &format!("{name}: white furnace (F0 = 1), direct lighting"),
        "perceptual roughness",
        "albedo",
        &curves,
        false,
    )?;
    crate::atomic_write(&a.out.join(format!("{name}.md")), md.as_bytes())?;
    print!("{md}");
    eprintln!("wrote {} and {}", png.display(), a.out.join(format!("{name}.md")).display());
    Ok(())
}
