//! The PLY reader: ASCII and binary little-endian, plain or gzipped, triangles and quads.

use std::path::Path;

/// Positions, triangle indices, and optional per-vertex normals and `(u, v)`.
pub(super) type PlyData = (Vec<f64>, Vec<f64>, Option<Vec<f64>>, Option<Vec<f64>>);
/// A PLY property: name, scalar type, and for lists (count type, item type).
pub(super) type PlyProperty = (String, String, Option<(String, String)>);
/// A PLY element: name, count, properties.
pub(super) type PlyElement = (String, usize, Vec<PlyProperty>);

/// Reads an ASCII or binary little-endian PLY: vertex x, y, z (nx, ny, nz optional) and
/// faces with `vertex_indices` (triangles and quads).
/// The file's bytes, gunzipped when they are gzip (pbrt-v4's official scenes ship
/// `.ply.gz`; the magic bytes decide).
fn inflate(raw: Vec<u8>) -> Result<Vec<u8>, String> {
    if !raw.starts_with(&[0x1f, 0x8b]) {
        return Ok(raw);
    }
    use std::io::Read;
    let mut out = Vec::new();
    // Bounded: a hostile file must not inflate without end.
    flate2::read::GzDecoder::new(raw.as_slice())
        .take(4 << 30)
        .read_to_end(&mut out)
        .map_err(|e| format!("cannot decompress: {e}"))?;
    Ok(out)
}

/// The header: the format (`ascii` or `le`), the elements with their properties, and
/// where the body starts.
fn header(bytes: &[u8]) -> Result<(&'static str, Vec<PlyElement>, usize), String> {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or("no end_header")? + 11;
    let header = String::from_utf8_lossy(&bytes[..end]);
    let mut format = "";
    let mut elements: Vec<PlyElement> = Vec::new();
    for l in header.lines() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, ..] => {
                format = if *f == "ascii" {
                    "ascii"
                } else if *f == "binary_little_endian" {
                    "le"
                } else {
                    "?"
                }
            }
            ["element", name, count] => {
                elements.push((name.to_string(), count.parse().map_err(|_| "bad element count")?, vec![]))
            }
            ["property", "list", ct, it, name] => elements.last_mut().ok_or("property before element")?.2.push((
                name.to_string(),
                String::new(),
                Some((ct.to_string(), it.to_string())),
            )),
            ["property", ty, name] => {
                elements.last_mut().ok_or("property before element")?.2.push((name.to_string(), ty.to_string(), None))
            }
            _ => {}
        }
    }
    if format == "?" || format.is_empty() {
        return Err("only ascii and binary_little_endian PLY files are supported".into());
    }
    Ok((format, elements, end))
}

pub(super) fn read_ply(path: &Path) -> Result<PlyData, String> {
    let bytes = inflate(std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?)?;
    let (format, elements, end) = header(&bytes)?;
    let size = |t: &str| -> Result<usize, String> {
        Ok(match t {
            "char" | "uchar" | "int8" | "uint8" => 1,
            "short" | "ushort" | "int16" | "uint16" => 2,
            "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
            "double" | "float64" => 8,
            _ => return Err(format!("unknown PLY type '{t}'")),
        })
    };
    let mut ascii = String::from_utf8_lossy(&bytes[end..])
        .into_owned()
        .split_whitespace()
        .map(str::to_string)
        .collect::<Vec<_>>()
        .into_iter();
    let mut off = end;
    let mut read = |t: &str| -> Result<f64, String> {
        if format == "ascii" {
            return ascii.next().ok_or("truncated")?.parse::<f64>().map_err(|_| "bad number".to_string());
        }
        let n = size(t)?;
        let b = bytes.get(off..off + n).ok_or("truncated")?;
        off += n;
        Ok(match t {
            "char" | "int8" => b[0] as i8 as f64,
            "uchar" | "uint8" => b[0] as f64,
            "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
            "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
            "int" | "int32" => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            "uint" | "uint32" => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            "float" | "float32" => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        })
    };
    let (mut pos, mut idx, mut nrm, mut uvs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // Texture coordinates go by several names.
    let uv_slot = |n: &str| match n {
        "u" | "s" | "texture_u" | "texture_s" => Some(6),
        "v" | "t" | "texture_v" | "texture_t" => Some(7),
        _ => None,
    };
    for (name, count, props) in &elements {
        if *count > 50_000_000 {
            return Err(format!("{count} {name} elements is implausible"));
        }
        for _ in 0..*count {
            let mut face = Vec::new();
            let mut v = [0.0f64; 8];
            for (pname, ty, list) in props {
                if let Some((ct, it)) = list {
                    let k = read(ct)? as usize;
                    if k > 64 {
                        return Err(format!("a face with {k} vertices"));
                    }
                    for _ in 0..k {
                        face.push(read(it)?);
                    }
                } else {
                    let x = read(ty)?;
                    if let Some(slot) = ["x", "y", "z", "nx", "ny", "nz"].iter().position(|n| n == pname) {
                        v[slot] = x;
                    } else if let Some(slot) = uv_slot(pname) {
                        v[slot] = x;
                    }
                }
            }
            if name == "vertex" {
                pos.extend_from_slice(&v[..3]);
                if props.iter().any(|p| p.0 == "nx") {
                    nrm.extend_from_slice(&v[3..6]);
                }
                if props.iter().any(|p| uv_slot(&p.0) == Some(6)) && props.iter().any(|p| uv_slot(&p.0) == Some(7)) {
                    uvs.extend_from_slice(&v[6..8]);
                }
            } else if name == "face" {
                for k in 1..face.len().saturating_sub(1) {
                    idx.extend_from_slice(&[face[0], face[k], face[k + 1]]);
                }
            }
        }
    }
    let normals = (!nrm.is_empty()).then_some(nrm);
    let uv = (!uvs.is_empty()).then_some(uvs);
    Ok((pos, idx, normals, uv))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!("mb-ply-{}-{name}", std::process::id()));
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn ascii_quad_becomes_two_triangles_with_normals() {
        let text = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
                    property float nx\nproperty float ny\nproperty float nz\nelement face 1\n\
                    property list uchar int vertex_indices\nend_header\n\
                    0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n4 0 1 2 3\n";
        let (p, idx, n, _) = read_ply(&write("a.ply", text.as_bytes())).unwrap();
        assert_eq!(p.len(), 12);
        assert_eq!(idx, vec![0.0, 1.0, 2.0, 0.0, 2.0, 3.0]);
        assert_eq!(n.map(|n| n.len()), Some(12));
    }

    #[test]
    fn binary_little_endian_matches_ascii() {
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                      property float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n"
            .to_vec();
        for v in [0.0f32, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0, 0.5] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(3);
        for i in [0u32, 1, 2] {
            b.extend_from_slice(&i.to_le_bytes());
        }
        let (p, idx, n, _) = read_ply(&write("b.ply", &b)).unwrap();
        assert_eq!(p, vec![0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0, 0.5]);
        assert_eq!(idx, vec![0.0, 1.0, 2.0]);
        assert!(n.is_none());
    }

    #[test]
    fn broken_files_are_errors() {
        for (name, text) in [
            ("c.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"),
            ("d.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n0\n"),
            ("e.ply", "ply\nformat binary_big_endian 1.0\nend_header\n"),
        ] {
            assert!(read_ply(&write(name, text.as_bytes())).is_err(), "{name} accepted");
        }
    }

    /// Texture coordinates by any of their names (`u v`, `s t`, `texture_u texture_v`).
    #[test]
    fn texture_coordinates_are_read_by_any_name() {
        for (u, v) in [("u", "v"), ("s", "t"), ("texture_u", "texture_v")] {
            let text = format!(
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
                 property float {u}\nproperty float {v}\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
                 0 0 0 0 0\n1 0 0 1 0\n0 1 0 0.5 1\n3 0 1 2\n"
            );
            let (_, _, _, uv) = read_ply(&write(&format!("uv-{u}.ply"), text.as_bytes())).unwrap();
            assert_eq!(uv, Some(vec![0.0, 0.0, 1.0, 0.0, 0.5, 1.0]), "{u} {v}");
        }
    }
}
