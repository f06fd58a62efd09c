//! `multibounce tables --export DIR --engine NAME`: the single-scattering quantities that
//! each engine's multiple-scattering compensation reads, in the engine's own layout,
//! sample positions, channels and storage (docs/ENGINES.md, where each fact is sourced),
//! computed by quadrature instead of the engines' Monte Carlo.
//!
//! Every engine here compensates the single-scattering GGX lobe with a formula of its
//! single-scattering albedo `E(mu)` (`F = 1`): Filament, Bevy, three.js and Godot scale by
//! `1 + F0 (1 / E - 1)` (and three.js and Bevy's image lighting by Fdez-Aguera's
//! `Fms`), Cycles by `1 / E` (Turquin). So the tables hold single-scattering integrals of
//! the exact model's first order (height-correlated Smith), the quantity the formulas
//! need; what no table can fix is the formula's own error against the exact model.

use half::f16;
use multibounce::models::energy::{charlie_dfg, split_sum};
use multibounce::{Distribution, Microfacet};
use rayon::prelude::*;

/// An engine whose tables `--engine` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// Filament: `dfg.inc` / `dfg.bin`, 128 x 128 RGB16F (B, E, cloth).
    Filament,
    /// Bevy: `dfg.ktx2`, 64 x 64 R16G16_SFLOAT (A, B), behind Bevy's `dfg_lut` feature.
    Bevy,
    /// three.js: `DFGLUTData.data.js`, 16 x 16 RG half floats (A, B).
    Three,
    /// Godot (Forward+): `dfg_lut.rg16f`, 128 x 128 RG16F (B, E), roughness descending.
    Godot,
    /// Cycles: `shader.tables`, the six albedo tables of its `1 / E` scaling.
    Cycles,
}

impl Engine {
    /// Every engine, in the order the docs list them.
    pub const ALL: [Self; 5] = [Self::Filament, Self::Bevy, Self::Three, Self::Godot, Self::Cycles];

    /// The command-line spelling.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Filament => "filament",
            Self::Bevy => "bevy",
            Self::Three => "three",
            Self::Godot => "godot",
            Self::Cycles => "cycles",
        }
    }
}

/// One file of an engine export.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineFile {
    pub name: String,
    pub bytes: Vec<u8>,
}

/// Quadrature points per side of the visible-normal square for every entry (the default
/// of `--resolution` is too coarse for f16 at grazing angles only where noted).
pub const QUADRATURE: usize = 128;

/// The centre of texel `i` of `n`: `(i + 0.5) / n`.
#[must_use]
pub fn texel_centre(i: usize, n: usize) -> f32 {
    (i as f32 + 0.5) / n as f32
}

/// The node `i` of `n` from 0 to 1: `i / (n - 1)`.
#[must_use]
pub fn node(i: usize, n: usize) -> f32 {
    i as f32 / (n - 1) as f32
}

/// Below this perceptual roughness (`alpha < 1e-4`, the library's floor) an entry is the
/// smooth surface's limit, as Cycles' generator treats its `r = 0` node.
pub const SMOOTH: f32 = 1e-2;

/// `[A, B]` (Karis' scale and bias: `int (1 - Fc) f cos`, `int Fc f cos`, `F = 1`, the
/// exact model's first order) for perceptual roughness `r` (`alpha = r^2`) and cosine
/// `mu` (clamped to `[1e-4, 1]`); below [`SMOOTH`] the mirror's `[1 - (1 - mu)^5, (1 - mu)^5]`.
#[must_use]
pub fn karis(r: f32, mu: f32, quadrature: usize) -> [f64; 2] {
    let mu = mu.clamp(1e-4, 1.0);
    if r < SMOOTH {
        let fc = (1.0 - f64::from(mu)).powi(5);
        return [1.0 - fc, fc];
    }
    let r = r.min(1.0);
    split_sum(r * r, mu, quadrature)
}

fn halves(values: impl IntoIterator<Item = f64>) -> Vec<u16> {
    values.into_iter().map(|v| f16::from_f64(v).to_bits()).collect()
}

fn le_bytes(h: &[u16]) -> Vec<u8> {
    h.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// How the texel values of a GPU texture are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Texels {
    /// The quantity at each texel centre.
    Points,
    /// The values whose bilinear, clamp-to-edge lookup is closest to the quantity in the
    /// mean square over the whole square (its L2 projection onto the texture's bilinear
    /// functions, from the quantity at `2 n x 2 n` points): the engine reads between
    /// texels and clamps past the outer centres, where point values err most (three.js's
    /// 16 x 16 at roughness 1: 11 %).
    Fitted,
}

/// The hat functions of `n` texel centres with clamp-to-edge at `s` points `(k + 0.5) / s`:
/// per point, the two texels and their weights.
fn hats(n: usize, s: usize) -> Vec<[(usize, f64); 2]> {
    (0..s)
        .map(|k| {
            let x = (((k as f64 + 0.5) / s as f64) * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
            let i = (x.floor() as usize).min(n - 2);
            let t = x - i as f64;
            [(i, 1.0 - t), (i + 1, t)]
        })
        .collect()
}

/// Solves `M x = d` in place for the tridiagonal `M = B^T B` of [`hats`] (Thomas).
fn solve_normal(n: usize, h: &[[(usize, f64); 2]], d: &mut [f64]) {
    let (mut diag, mut off) = (vec![0.0; n], vec![0.0; n]);
    for [(i, a), (j, b)] in h {
        diag[*i] += a * a;
        diag[*j] += b * b;
        off[*i] += a * b; // couples i and i + 1
    }
    let mut c = vec![0.0; n];
    for i in 0..n {
        let prev = if i == 0 { 0.0 } else { off[i - 1] };
        let m = diag[i] - prev * if i == 0 { 0.0 } else { c[i - 1] };
        c[i] = off[i] / m;
        d[i] = (d[i] - if i == 0 { 0.0 } else { prev * d[i - 1] }) / m;
    }
    for i in (0..n - 1).rev() {
        d[i] -= c[i] * d[i + 1];
    }
}

/// `[A, B]` on an `n x n` texture indexed `[i_r][i_mu]` (perceptual roughness and `NoV` at
/// texel centres, both ascending), as point values or fitted ([`Texels`]).
#[must_use]
pub fn karis_texture(n: usize, quadrature: usize, texels: Texels) -> Vec<[f64; 2]> {
    match texels {
        Texels::Points => (0..n * n)
            .into_par_iter()
            .map(|k| karis(texel_centre(k / n, n), texel_centre(k % n, n), quadrature))
            .collect(),
        Texels::Fitted => {
            // Two points per texel and axis, each at three quarters of the quadrature
            // (within 2e-4 of 512 points, under f16's precision): 4x the work of the
            // point values.
            let s = 2 * n;
            let q = (quadrature * 3).div_ceil(4);
            let samples: Vec<[f64; 2]> =
                (0..s * s).into_par_iter().map(|k| karis(texel_centre(k / s, s), texel_centre(k % s, s), q)).collect();
            let h = hats(n, s);
            let mut out = vec![[0.0; 2]; n * n];
            for ch in 0..2 {
                // G = B_r^T E B_mu, then M_r^-1 G M_mu^-1 (the normal matrix is M_r x M_mu).
                let mut g = vec![0.0; n * n];
                for (kr, hr) in h.iter().enumerate() {
                    for (km, hm) in h.iter().enumerate() {
                        let e = samples[kr * s + km][ch];
                        for (i, a) in hr {
                            for (j, b) in hm {
                                g[i * n + j] += a * b * e;
                            }
                        }
                    }
                }
                for i in 0..n {
                    solve_normal(n, &h, &mut g[i * n..(i + 1) * n]);
                }
                for j in 0..n {
                    let mut col: Vec<f64> = (0..n).map(|i| g[i * n + j]).collect();
                    solve_normal(n, &h, &mut col);
                    (0..n).for_each(|i| out[i * n + j][ch] = col[i].clamp(0.0, 1.0));
                }
            }
            out
        }
    }
}

/// The files of `engine`'s export; `texels` for the GPU textures (Cycles' tables are
/// read at their nodes, so they hold point values).
#[must_use]
pub fn export(engine: Engine, quadrature: usize, texels: Texels) -> Vec<EngineFile> {
    match engine {
        Engine::Filament => filament(128, quadrature, texels),
        Engine::Bevy => bevy(64, quadrature, texels),
        Engine::Three => three(16, quadrature, texels),
        Engine::Godot => godot(128, quadrature, texels),
        Engine::Cycles => cycles(quadrature),
    }
}

/// Filament (`cmgen --ibl-dfg-multiscatter --ibl-dfg-cloth`): texel `(x, y)` of `n x n`, in
/// memory row `y` first, holds `NoV = (x + 0.5) / n`, perceptual roughness
/// `(y + 0.5) / n`, channels `(B, A + B, cloth)` as half floats (RGB16F).
fn filament(n: usize, quadrature: usize, texels: Texels) -> Vec<EngineFile> {
    let ab = karis_texture(n, quadrature, texels);
    let cloth: Vec<f64> = (0..n * n)
        .into_par_iter()
        .map(|k| {
            let r = texel_centre(k / n, n);
            charlie_dfg(r * r, texel_centre(k % n, n), quadrature)
        })
        .collect();
    let h = halves(ab.iter().zip(&cloth).flat_map(|([a, b], c)| [*b, a + b, *c]));
    let mut inc = format!(
        "// DFG LUT stored as an RGB16F texture, in GL order ({n} x {n}: NoV along x at texel centres, perceptual roughness along y)\n// made by multibounce tables --engine filament: R = int Fc f cos, G = E (height-correlated Smith GGX, F = 1), B = cloth (Charlie)\n"
    );
    for chunk in h.chunks(12) {
        let line: Vec<String> = chunk.iter().map(|v| format!("0x{v:04x}")).collect();
        inc.push_str(&line.join(", "));
        inc.push_str(",\n");
    }
    vec![
        EngineFile { name: "dfg.inc".into(), bytes: inc.into_bytes() },
        EngineFile { name: "dfg.bin".into(), bytes: le_bytes(&h) },
    ]
}

/// Bevy (`crates/bevy_pbr/src/environment_map/dfg.ktx2`): `n x n` R16G16_SFLOAT, row `y`
/// first (perceptual roughness `(y + 0.5) / n`), `NoV = (x + 0.5) / n`, channels `(A, B)`,
/// in a KTX2 file without supercompression.
fn bevy(n: usize, quadrature: usize, texels: Texels) -> Vec<EngineFile> {
    let ab = karis_texture(n, quadrature, texels);
    let data = le_bytes(&halves(ab.iter().flat_map(|[a, b]| [*a, *b])));
    vec![EngineFile { name: "dfg.ktx2".into(), bytes: ktx2_rg16f(n as u32, n as u32, &data) }]
}

/// A KTX2 file of one 2D level in `VK_FORMAT_R16G16_SFLOAT` (83), no supercompression,
/// with its basic data format descriptor (KTX 2.0 specification, Khronos Data Format 1.3).
#[must_use]
pub fn ktx2_rg16f(width: u32, height: u32, data: &[u8]) -> Vec<u8> {
    const ID: [u8; 12] = [0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A];
    let samples = 2u32;
    let block = 24 + 16 * samples; // the basic descriptor block
    let dfd_len = 4 + block;
    let dfd_offset = 12 + 36 + 32 + 24; // identifier, header, index, one level
    let level_offset = u64::from(dfd_offset + dfd_len).next_multiple_of(8);
    let mut f = Vec::with_capacity(level_offset as usize + data.len());
    f.extend_from_slice(&ID);
    for v in [83u32, 2, width, height, 0, 0, 1, 1, 0] {
        // vkFormat, typeSize, width, height, depth, layers, faces, levels, supercompression
        f.extend_from_slice(&v.to_le_bytes());
    }
    for v in [dfd_offset, dfd_len, 0, 0] {
        f.extend_from_slice(&v.to_le_bytes()); // dfd offset and length, no key/value data
    }
    f.extend_from_slice(&0u64.to_le_bytes()); // no supercompression global data
    f.extend_from_slice(&0u64.to_le_bytes());
    for v in [level_offset, data.len() as u64, data.len() as u64] {
        f.extend_from_slice(&v.to_le_bytes());
    }
    // Data format descriptor: total size, then the basic block (vendor 0, type 0,
    // version 2, its size; RGBSDA, BT.709 primaries, linear transfer, straight alpha; one
    // texel per block; 4 bytes in plane 0), then one sample per channel: bit offset, bit
    // length - 1, channel id with the FLOAT and SIGNED qualifiers, position 0, bounds
    // -1.0 and 1.0 as float bits.
    f.extend_from_slice(&dfd_len.to_le_bytes());
    f.extend_from_slice(&0u32.to_le_bytes());
    f.extend_from_slice(&2u16.to_le_bytes());
    f.extend_from_slice(&(block as u16).to_le_bytes());
    f.extend_from_slice(&[1, 1, 1, 0, 0, 0, 0, 0, 4, 0, 0, 0, 0, 0, 0, 0]);
    for channel in 0..samples {
        f.extend_from_slice(&((16 * channel) as u16).to_le_bytes());
        f.push(15);
        f.push(0xC0 | channel as u8);
        f.extend_from_slice(&[0, 0, 0, 0]);
        f.extend_from_slice(&(-1.0f32).to_bits().to_le_bytes());
        f.extend_from_slice(&1.0f32.to_bits().to_le_bytes());
    }
    f.resize(level_offset as usize, 0);
    f.extend_from_slice(data);
    f
}

/// three.js (`src/renderers/shaders/DFGLUTData.js` and its WebGPU copy): `n x n` RG half
/// floats, entry `(row n + col) 2 + channel`, row `NoV = (row + 0.5) / n`, column
/// perceptual roughness `(col + 0.5) / n`, channels `(A, B)`.
fn three(n: usize, quadrature: usize, texels: Texels) -> Vec<EngineFile> {
    // Rows are cosines here: the texture transposed.
    let t = karis_texture(n, quadrature, texels);
    let ab: Vec<[f64; 2]> = (0..n * n).map(|k| t[(k % n) * n + k / n]).collect();
    let h = halves(ab.iter().flat_map(|[a, b]| [*a, *b]));
    let mut js = format!(
        "// DFG LUT for three.js: {n} x {n} RG half floats (Uint16Array, RGFormat, HalfFloatType), entry (row * {n} + col) * 2 + channel,\n// row = NoV at (row + 0.5) / {n}, col = perceptual roughness at (col + 0.5) / {n}; R = int (1 - Fc) f cos, G = int Fc f cos\n// (height-correlated Smith GGX, F = 1, by quadrature). Made by `multibounce tables --engine three`: replace the DATA array of\n// src/renderers/shaders/DFGLUTData.js and src/nodes/functions/BSDF/DFGLUT.js with this one.\nexport const DATA = new Uint16Array( [\n"
    );
    for chunk in h.chunks(16) {
        let line: Vec<String> = chunk.iter().map(|v| format!("0x{v:04x}")).collect();
        js.push('\t');
        js.push_str(&line.join(", "));
        js.push_str(",\n");
    }
    js.push_str("] );\n");
    vec![EngineFile { name: "DFGLUTData.data.js".into(), bytes: js.into_bytes() }]
}

/// Godot 4 Forward+ (the `integrate_dfg` compute shader's texture): `n x n` RG16F, row `y`
/// first with perceptual roughness `(n - 0.5 - y) / n` (descending), `NoV = (x + 0.5) / n`,
/// channels `(B, A + B)`.
fn godot(n: usize, quadrature: usize, texels: Texels) -> Vec<EngineFile> {
    let t = karis_texture(n, quadrature, texels);
    let ab: Vec<[f64; 2]> = (0..n * n).map(|k| t[(n - 1 - k / n) * n + k % n]).collect();
    vec![EngineFile {
        name: "dfg_lut.rg16f".into(),
        bytes: le_bytes(&halves(ab.iter().flat_map(|[a, b]| [*b, a + b]))),
    }]
}

/// One Cycles table: `static const float table_NAME[N] = { ... };`, one row of `nx` values
/// per line (`%f` and `f`), a blank line between slices of `nx * ny`.
fn cycles_table(name: &str, values: &[f64], nx: usize, ny: usize) -> String {
    let mut s = format!("static const float table_{name}[{}] = {{\n", values.len());
    for (i, chunk) in values.chunks(nx).enumerate() {
        if i > 0 && i % ny == 0 {
            s.push('\n');
        }
        let line: Vec<String> = chunk.iter().map(|v| format!("{v:.6}f")).collect();
        s.push_str(&line.join(", "));
        s.push_str(if (i + 1) * nx == values.len() { "\n" } else { ",\n" });
    }
    s.push_str("};\n\n");
    s
}

/// `2 int_0^1 E(mu) mu dmu` by the midpoint rule on `k` cosines.
fn average(e: impl Fn(f32) -> f64, k: usize) -> f64 {
    (0..k)
        .map(|j| {
            let mu = texel_centre(j, k);
            2.0 * f64::from(mu) * e(mu)
        })
        .sum::<f64>()
        / k as f64
}

/// The glass coordinate `z = sqrt((eta - 1) / (eta + 1))` of node `k` of 16 (clamped to
/// [1e-4, 0.99] as Cycles' generator does) and its index `eta = (1 + z^2) / (1 - z^2)`.
#[must_use]
pub fn cycles_ior(k: usize) -> f32 {
    let z = node(k, 16).clamp(1e-4, 0.99);
    (1.0 + z * z) / (1.0 - z * z)
}

/// Single-scattering reflection plus transmission of Cycles' rough glass lobe (GGX, the
/// height-correlated `G2 = 1 / (1 + Lambda_i + Lambda_o)` for both, `Lambda_o` of the
/// transmitted direction from its own side; the energy fractions, no `1 / eta^2`) for
/// light at cosine `mu` from the side of relative index `eta`, `alpha = r^2`: the `E` its
/// `1 / E` scaling divides by. By the visible-normal nodes of `split_sum`, both Fresnel
/// branches of every normal.
#[must_use]
pub fn glass_albedo(r: f32, mu: f32, eta: f32, quadrature: usize) -> f64 {
    // A smooth interface, or one between equal indices, loses nothing.
    if r < SMOOTH || (eta - 1.0).abs() < 1e-4 {
        return 1.0;
    }
    let r = r.min(1.0);
    let Ok(mf) = Microfacet::isotropic(Distribution::Ggx, r * r) else { return f64::NAN };
    let mu = mu.clamp(1e-4, 1.0);
    let wi = glam::Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
    let lambda_i = f64::from(mf.lambda_unsigned(wi));
    let mut sum = 0.0f64;
    for (u1, u2, w) in multibounce::models::energy::visible_normal_nodes(quadrature) {
        let m = mf.sample_visible(wi, u1, u2);
        let c = wi.dot(m);
        if !(c > 0.0) {
            continue;
        }
        let (f, cos_t) = multibounce::materials::dielectric_fresnel(c.min(1.0), 1.0 / eta);
        let masking = |o: glam::Vec3| {
            let lambda_o = f64::from(mf.lambda_unsigned(o));
            (1.0 + lambda_i) / (1.0 + lambda_i + lambda_o)
        };
        let reflected = 2.0 * c * m - wi;
        if reflected.z > 0.0 {
            sum += w * f64::from(f) * masking(reflected);
        }
        if f < 1.0 {
            let e = 1.0 / eta;
            let refracted = (-e * wi + (e * c - cos_t) * m).normalize();
            if refracted.z < 0.0 {
                sum += w * f64::from(1.0 - f) * masking(refracted);
            }
        }
    }
    sum.min(1.0)
}

/// Cycles (`src/scene/shader.tables`): `ggx_E[mu][r]` 32 x 32 and `ggx_Eavg[r]` on nodes
/// `i / 31` (clamped below at 1e-4), `ggx_glass_E[z][mu][r]`, `ggx_glass_Eavg[z][r]` and
/// their `inv` (leaving: `1 / eta`) versions on nodes `i / 15` with
/// `z = sqrt((eta - 1) / (eta + 1))`.
fn cycles(quadrature: usize) -> Vec<EngineFile> {
    let e_at = |r: f32, mu: f32| karis(r, mu, quadrature).iter().sum::<f64>();
    let ggx_e: Vec<f64> = (0..32 * 32).into_par_iter().map(|k| e_at(node(k % 32, 32), node(k / 32, 32))).collect();
    let ggx_eavg: Vec<f64> = (0..32).into_par_iter().map(|i| average(|mu| e_at(node(i, 32), mu), 32)).collect();
    let glass = |inverse: bool| -> (Vec<f64>, Vec<f64>) {
        let eta = |k: usize| if inverse { 1.0 / cycles_ior(k) } else { cycles_ior(k) };
        let e: Vec<f64> = (0..16 * 16 * 16)
            .into_par_iter()
            .map(|k| glass_albedo(node(k % 16, 16), node((k / 16) % 16, 16), eta(k / 256), quadrature))
            .collect();
        let avg: Vec<f64> = (0..16 * 16)
            .into_par_iter()
            .map(|k| average(|mu| glass_albedo(node(k % 16, 16), mu, eta(k / 16), quadrature), 16))
            .collect();
        (e, avg)
    };
    let ((glass_e, glass_avg), (inv_e, inv_avg)) = (glass(false), glass(true));
    let mut s = String::from(
        "/* Made by `multibounce tables --engine cycles`: the six albedo tables of Cycles' microfacet energy\n * preservation (scale 1 / E), computed by quadrature from the exact model's single scattering (height-correlated\n * Smith GGX, F = 1; glass: reflection plus refraction of Cycles' own lobe, the same masking). Replace the tables of the same names in\n * src/scene/shader.tables; the gen_schlick tables are not energy tables and stay as they are. */\n\n",
    );
    s += &cycles_table("ggx_E", &ggx_e, 32, 32);
    s += &cycles_table("ggx_Eavg", &ggx_eavg, 32, 1);
    s += &cycles_table("ggx_glass_E", &glass_e, 16, 16);
    s += &cycles_table("ggx_glass_Eavg", &glass_avg, 16, 16);
    s += &cycles_table("ggx_glass_inv_E", &inv_e, 16, 16);
    s += &cycles_table("ggx_glass_inv_Eavg", &inv_avg, 16, 16);
    vec![EngineFile { name: "shader.tables".into(), bytes: s.into_bytes() }]
}
