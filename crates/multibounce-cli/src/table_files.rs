//! The files `multibounce tables --export` writes, and their readers (the tests read every
//! format back; `check-compensation` reads CSV).
//!
//! | format | files per table | metadata |
//! |--------|-----------------|----------|
//! | `npy` | `NAME.npy` (shape: axes, then channels), `NAME.stderr.npy`, `NAME.json` | the JSON: axes, channels, method, errors |
//! | `csv` | `NAME.csv`: one row per grid point, the axes' coordinates, each channel, each channel's `_stderr` | `# key: value` lines on top |
//! | `exr` | `NAME.exr`: width the last axis, height the others (row-major), a channel per table channel and one `CHANNEL_stderr` each, 32-bit float | text attributes |
//! | `header` | one `multibounce_tables.h` for the whole set: `static const float` arrays, an `mb_table` per table and `mb_table_lookup` (multilinear) | comments and the `mb_table` fields |

use multibounce::tables::{Axis, Table};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The export formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Npy,
    Csv,
    Exr,
    Header,
}

/// The header file's name.
pub const HEADER_FILE: &str = "multibounce_tables.h";

/// The metadata of a table as JSON (what the `.json` next to a `.npy` holds).
#[must_use]
pub fn metadata_json(t: &Table) -> serde_json::Value {
    let axes: Vec<serde_json::Value> = t
        .axes
        .iter()
        .map(|a| {
            json!({"name": a.name, "lo": a.lo, "hi": a.hi, "n": a.n, "computed_at_least": a.floor,
                   "nodes": (0..a.n).map(|j| a.node(j)).collect::<Vec<_>>(), "meaning": a.meaning})
        })
        .collect();
    let extra: serde_json::Map<String, serde_json::Value> =
        t.metadata.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
    json!({
        "name": t.name, "description": t.description, "shape": t.shape(), "axes": axes, "channels": t.channels,
        "layout": "row-major (C order) over the axes, channels last; node j of an axis at lo + j (hi - lo) / (n - 1)",
        "stderr": "the estimated error of every entry, same layout, in NAME.stderr.npy",
        "metadata": extra,
        "made_by": format!("multibounce {} tables --export", env!("CARGO_PKG_VERSION")),
    })
}

/// Writes `tables` to `dir` in `format`; returns the files written.
pub fn write(dir: &Path, tables: &[Table], format: Format) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    let mut put = |name: String, bytes: Vec<u8>| -> Result<(), String> {
        let path = dir.join(name);
        multibounce_render::image_io::atomic_write(&path, &bytes)?;
        written.push(path);
        Ok(())
    };
    match format {
        Format::Npy => {
            for t in tables {
                let shape = t.shape();
                put(format!("{}.npy", t.name), multibounce::tables::npy::encode(&t.values, &shape))?;
                put(format!("{}.stderr.npy", t.name), multibounce::tables::npy::encode(&t.stderr, &shape))?;
                let meta = serde_json::to_string_pretty(&metadata_json(t)).map_err(|e| e.to_string())?;
                put(format!("{}.json", t.name), (meta + "\n").into_bytes())?;
            }
        }
        Format::Csv => {
            for t in tables {
                put(format!("{}.csv", t.name), to_csv(t).into_bytes())?;
            }
        }
        Format::Exr => {
            for t in tables {
                let path = dir.join(format!("{}.exr", t.name));
                write_exr(&path, t)?;
                written.push(path);
            }
        }
        Format::Header => put(HEADER_FILE.into(), to_header(tables).into_bytes())?,
    }
    Ok(written)
}

/// Every grid index of `axes` in row-major order.
fn grid(axes: &[Axis]) -> impl Iterator<Item = Vec<usize>> + '_ {
    let total: usize = axes.iter().map(|a| a.n).product();
    (0..total).map(move |mut flat| {
        let mut idx = vec![0; axes.len()];
        for (d, a) in axes.iter().enumerate().rev() {
            idx[d] = flat % a.n;
            flat /= a.n;
        }
        idx
    })
}

/// The CSV form: `# key: value` lines, a header row, one row per grid point.
#[must_use]
pub fn to_csv(t: &Table) -> String {
    let mut s = format!("# {}: {}\n", t.name, t.description);
    for a in &t.axes {
        let _ = writeln!(
            s,
            "# axis {}: {} nodes over [{}, {}], computed at >= {}; {}",
            a.name, a.n, a.lo, a.hi, a.floor, a.meaning
        );
    }
    for (k, v) in &t.metadata {
        let _ = writeln!(s, "# {k}: {v}");
    }
    let mut columns: Vec<String> = t.axes.iter().map(|a| a.name.to_string()).collect();
    columns.extend(t.channels.iter().cloned());
    columns.extend(t.channels.iter().map(|c| format!("{c}_stderr")));
    s += &columns.join(",");
    s.push('\n');
    for idx in grid(&t.axes) {
        let mut row: Vec<String> = idx.iter().zip(&t.axes).map(|(j, a)| a.node(*j).to_string()).collect();
        let base = t.flat(&idx, 0);
        let n = t.channels.len();
        row.extend(t.values[base..base + n].iter().map(f32::to_string));
        row.extend(t.stderr[base..base + n].iter().map(f32::to_string));
        s += &row.join(",");
        s.push('\n');
    }
    s
}

/// A CSV table: its column names and rows of numbers (`#` lines skipped).
#[derive(Clone, Debug, PartialEq)]
pub struct Csv {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Csv {
    /// Parses a CSV with a header row of column names and numeric rows; `#` lines and
    /// blank lines are skipped.
    pub fn parse(text: &str, what: &str) -> Result<Self, String> {
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines.next().ok_or_else(|| format!("{what}: no header row (column names)"))?;
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        let mut rows = Vec::new();
        for (n, line) in lines {
            let row: Vec<f64> =
                line.split(',').map(|v| v.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| {
                    format!(
                        "{what}, line {}: expected {} numbers, found '{}'",
                        n + 1,
                        columns.len(),
                        multibounce::error::cut(line)
                    )
                })?;
            if row.len() != columns.len() {
                return Err(format!("{what}, line {}: {} values for {} columns", n + 1, row.len(), columns.len()));
            }
            rows.push(row);
        }
        Ok(Self { columns, rows })
    }

    /// The index of the column `name` (case-insensitive).
    #[must_use]
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.eq_ignore_ascii_case(name))
    }
}

/// Reads back a table written by [`to_csv`] into `like`'s layout (values and errors).
pub fn read_csv_into(text: &str, like: &Table) -> Result<(Vec<f32>, Vec<f32>), String> {
    let csv = Csv::parse(text, &like.name)?;
    let (mut values, mut stderr) = (vec![f32::NAN; like.values.len()], vec![f32::NAN; like.values.len()]);
    let n_axes = like.axes.len();
    let n = like.channels.len();
    if csv.columns.len() != n_axes + 2 * n || csv.rows.len() * n != like.values.len() {
        return Err(format!("{}: the CSV does not have the table's shape", like.name));
    }
    for (row, idx) in csv.rows.iter().zip(grid(&like.axes)) {
        let base = like.flat(&idx, 0);
        for c in 0..n {
            values[base + c] = row[n_axes + c] as f32;
            stderr[base + c] = row[n_axes + n + c] as f32;
        }
    }
    Ok((values, stderr))
}

fn write_exr(path: &Path, t: &Table) -> Result<(), String> {
    use exr::prelude::*;
    let width = t.axes.last().map_or(1, |a| a.n);
    let height = t.values.len() / t.channels.len() / width;
    let n = t.channels.len();
    let channel = |name: String, data: &[f32], c: usize| {
        AnyChannel::new(name.as_str(), FlatSamples::F32(data.iter().skip(c).step_by(n).copied().collect()))
    };
    let mut list = SmallVec::new();
    for (c, name) in t.channels.iter().enumerate() {
        list.push(channel(name.clone(), &t.values, c));
        list.push(channel(format!("{name}_stderr"), &t.stderr, c));
    }
    let mut attributes = LayerAttributes::named(t.name.as_str());
    let mut text = |k: &str, v: String| {
        attributes.other.insert(Text::from(k), AttributeValue::Text(Text::from(v.as_str())));
    };
    text("description", t.description.clone());
    for (d, a) in t.axes.iter().enumerate() {
        text(
            &format!("axis{d}"),
            format!("{}: {} nodes over [{}, {}], computed at >= {}; {}", a.name, a.n, a.lo, a.hi, a.floor, a.meaning),
        );
    }
    text("layout", "x: the last axis; y: the other axes row-major".into());
    for (k, v) in &t.metadata {
        text(k, v.clone());
    }
    let layer = Layer::new((width, height), attributes, Encoding::SMALL_LOSSLESS, AnyChannels::sort(list));
    // Encoded in memory, then written by the one atomic write.
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| format!("cannot encode {}: {e}", path.display()))?;
    multibounce_render::image_io::atomic_write(path, &bytes.into_inner())
}

/// Reads back an EXR written by [`write()`] with [`Format::Exr`] into `like`'s layout.
pub fn read_exr_into(path: &Path, like: &Table) -> Result<(Vec<f32>, Vec<f32>), String> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let n = like.channels.len();
    let (mut values, mut stderr) = (vec![f32::NAN; like.values.len()], vec![f32::NAN; like.values.len()]);
    for ch in &image.layer_data.channel_data.list {
        let name = ch.name.to_string();
        let (target, base) = match name.strip_suffix("_stderr") {
            Some(b) => (&mut stderr, b.to_string()),
            None => (&mut values, name.clone()),
        };
        let c = like.channels.iter().position(|x| *x == base).ok_or_else(|| format!("unexpected channel {name}"))?;
        for (i, v) in ch.sample_data.values_as_f32().enumerate() {
            *target.get_mut(i * n + c).ok_or("the EXR is larger than the table")? = v;
        }
    }
    Ok((values, stderr))
}

/// An identifier for C: lower case, `_` for anything else.
fn c_name(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '_' }).collect()
}

/// A float literal that reads back to the same f32.
fn c_float(v: f32) -> String {
    if v.is_finite() { format!("{v:e}f") } else { "0.0f".into() }
}

/// The C header of a table set.
#[must_use]
pub fn to_header(tables: &[Table]) -> String {
    let mut s = String::from(
        "/* Ground-truth energy-compensation tables from the exact multiple-bounce Smith model.\n * Generated by `multibounce tables --export DIR --format header`; do not edit.\n *\n * Each table is an `mb_table`: `rank` uniform axes (node j of axis d at\n * lo[d] + j (hi[d] - lo[d]) / (dims[d] - 1)), `channels` values per grid point, row-major\n * (C order) with the channels last. `mb_table_lookup(&mb_albedo_ggx, coords, channel)`\n * interpolates multilinearly at `coords` (one per axis, clamped to the grid).\n * `stderr` holds the estimated error of every entry (same layout).\n */\n#ifndef MULTIBOUNCE_TABLES_H\n#define MULTIBOUNCE_TABLES_H\n\n#define MB_TABLE_MAX_RANK 4\n\ntypedef struct mb_table {\n    const char *name;\n    int rank;\n    int dims[MB_TABLE_MAX_RANK];\n    float lo[MB_TABLE_MAX_RANK];\n    float hi[MB_TABLE_MAX_RANK];\n    int channels;\n    const float *values;\n    const float *stderr;\n} mb_table;\n\n/* Multilinear interpolation of `channel` at `coords` (rank values). */\nstatic inline float mb_table_lookup(const mb_table *t, const float *coords, int channel) {\n    int cell[MB_TABLE_MAX_RANK];\n    float frac[MB_TABLE_MAX_RANK];\n    float sum = 0.0f;\n    for (int d = 0; d < t->rank; ++d) {\n        float x = (coords[d] - t->lo[d]) / (t->hi[d] - t->lo[d]) * (float)(t->dims[d] - 1);\n        if (!(x > 0.0f)) x = 0.0f;\n        if (x > (float)(t->dims[d] - 1)) x = (float)(t->dims[d] - 1);\n        int i = (int)x;\n        if (i > t->dims[d] - 2) i = t->dims[d] - 2;\n        cell[d] = i;\n        frac[d] = x - (float)i;\n    }\n    for (int corner = 0; corner < (1 << t->rank); ++corner) {\n        float w = 1.0f;\n        long flat = 0;\n        for (int d = 0; d < t->rank; ++d) {\n            int up = (corner >> d) & 1;\n            w *= up ? frac[d] : 1.0f - frac[d];\n            flat = flat * t->dims[d] + cell[d] + up;\n        }\n        if (w != 0.0f) sum += w * t->values[flat * t->channels + channel];\n    }\n    return sum;\n}\n",
    );
    for t in tables {
        let id = c_name(&t.name);
        let _ = writeln!(s, "\n/* {}: {}", t.name, t.description);
        for (d, a) in t.axes.iter().enumerate() {
            let _ = writeln!(
                s,
                " * axis {d}: {} ({} nodes over [{}, {}], computed at >= {}): {}",
                a.name, a.n, a.lo, a.hi, a.floor, a.meaning
            );
        }
        let _ = writeln!(s, " * channels: {}", t.channels.join(", "));
        for (k, v) in &t.metadata {
            let _ = writeln!(s, " * {k}: {v}");
        }
        s += " */\n";
        for (suffix, data) in [("values", &t.values), ("stderr", &t.stderr)] {
            let _ = write!(s, "static const float mb_{id}_{suffix}[{}] = {{", data.len());
            for (i, v) in data.iter().enumerate() {
                s += if i % 8 == 0 { "\n    " } else { " " };
                s += &c_float(*v);
                s.push(',');
            }
            s += "\n};\n";
        }
        let pad = |f: &dyn Fn(&Axis) -> String| {
            let mut v: Vec<String> = t.axes.iter().map(f).collect();
            v.resize(4, "0".into());
            v.join(", ")
        };
        let _ = writeln!(
            s,
            "static const mb_table mb_{id} = {{\"{}\", {}, {{{}}}, {{{}}}, {{{}}}, {}, mb_{id}_values, mb_{id}_stderr}};",
            t.name,
            t.axes.len(),
            pad(&|a| a.n.to_string()),
            pad(&|a| c_float(a.lo)),
            pad(&|a| c_float(a.hi)),
            t.channels.len()
        );
        for (c, name) in t.channels.iter().enumerate() {
            let _ = writeln!(s, "#define MB_{}_{} {c}", id.to_ascii_uppercase(), c_name(name).to_ascii_uppercase());
        }
    }
    s += "\n#endif /* MULTIBOUNCE_TABLES_H */\n";
    s
}

/// Reads the values and errors of table `name` back from a header written by [`to_header`].
pub fn read_header_arrays(text: &str, name: &str) -> Result<(Vec<f32>, Vec<f32>), String> {
    let id = c_name(name);
    let array = |suffix: &str| -> Result<Vec<f32>, String> {
        let start = format!("static const float mb_{id}_{suffix}[");
        let body = text.split(&start).nth(1).ok_or_else(|| format!("no array mb_{id}_{suffix}"))?;
        let body = body.split('{').nth(1).and_then(|b| b.split('}').next()).ok_or("malformed array")?;
        body.split(',')
            .map(str::trim)
            .filter(|v| !v.is_empty())
            .map(|v| v.trim_end_matches('f').parse::<f32>().map_err(|_| format!("bad number {v}")))
            .collect()
    };
    Ok((array("values")?, array("stderr")?))
}
