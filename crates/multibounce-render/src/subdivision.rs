//! Loop subdivision of triangle meshes (pbrt-v4's `loopsubdiv` shape): Loop 1987, with
//! the usual boundary rules. Each level splits every triangle into four; a new edge point
//! is `3/8 (a + b) + 1/8 (c + d)` inside (c, d the opposite corners) and the midpoint on
//! a boundary; an old point of valence `n` moves to `(1 - n beta) v + beta sum(neighbours)`,
//! `beta = 3 / 16` for `n = 3`, else `3 / (8 n)`, and on a boundary to
//! `3/4 v + 1/8 (b0 + b1)`. After the last level every point moves to its limit position
//! (as pbrt-v4 does): `(1 - n gamma) v + gamma sum(neighbours)` with
//! `gamma = 1 / (n + 3 / (8 beta))`, and `3/5 v + 1/5 (b0 + b1)` on a boundary. Smooth
//! vertex normals are averaged from the faces.

use glam::Vec3;
use std::collections::HashMap;

/// The mesh after `levels` subdivisions: positions, triangles and per-vertex normals.
/// Triangles must index `positions` (checked by the caller).
#[must_use]
pub fn loop_subdivide(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    levels: u32,
) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<Vec3>) {
    let (mut p, mut t) = (positions.to_vec(), triangles.to_vec());
    for _ in 0..levels {
        (p, t) = level(&p, &t);
    }
    if levels > 0 {
        p = limit(&p, &t);
    }
    let mut normals = vec![Vec3::ZERO; p.len()];
    for tri in &t {
        let [a, b, c] = tri.map(|i| p[i as usize]);
        let n = (b - a).cross(c - a); // area-weighted
        for i in tri {
            normals[*i as usize] += n;
        }
    }
    let normals = normals.into_iter().map(|n| n.try_normalize().unwrap_or(Vec3::Z)).collect();
    (p, t, normals)
}

fn edge(a: u32, b: u32) -> (u32, u32) {
    if a < b { (a, b) } else { (b, a) }
}

/// Loop's weight of a point of valence `n`.
fn beta(n: usize) -> f32 {
    if n == 3 { 3.0 / 16.0 } else { 3.0 / (8.0 * n as f32) }
}

/// The neighbours of every point, and its boundary neighbours (edges of one face).
fn rings(n: usize, t: &[[u32; 3]]) -> (Vec<Vec<u32>>, Vec<Vec<u32>>) {
    let mut faces: HashMap<(u32, u32), u32> = HashMap::new();
    for tri in t {
        for k in 0..3 {
            *faces.entry(edge(tri[k], tri[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    let (mut neighbours, mut boundary) = (vec![Vec::new(); n], vec![Vec::new(); n]);
    for (&(a, b), &count) in &faces {
        neighbours[a as usize].push(b);
        neighbours[b as usize].push(a);
        if count != 2 {
            boundary[a as usize].push(b);
            boundary[b as usize].push(a);
        }
    }
    (neighbours, boundary)
}

/// Every point at its limit position.
fn limit(p: &[Vec3], t: &[[u32; 3]]) -> Vec<Vec3> {
    let (neighbours, boundary) = rings(p.len(), t);
    p.iter()
        .enumerate()
        .map(|(i, v)| match (&boundary[i][..], neighbours[i].len()) {
            ([b0, b1], _) => 0.6 * *v + 0.2 * (p[*b0 as usize] + p[*b1 as usize]),
            ([], n) if n > 0 => {
                let gamma = 1.0 / (n as f32 + 3.0 / (8.0 * beta(n)));
                let sum: Vec3 = neighbours[i].iter().map(|j| p[*j as usize]).sum();
                (1.0 - n as f32 * gamma) * *v + gamma * sum
            }
            _ => *v,
        })
        .collect()
}

/// One level of Loop subdivision.
fn level(p: &[Vec3], t: &[[u32; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    // Every edge, its new point's index and the corners opposite it.
    let mut edges: HashMap<(u32, u32), (u32, Vec<u32>)> = HashMap::new();
    let mut next = p.len() as u32;
    for tri in t {
        for k in 0..3 {
            let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
            let e = edges.entry(edge(a, b)).or_insert_with(|| {
                next += 1;
                (next - 1, Vec::new())
            });
            e.1.push(c);
        }
    }
    let (neighbours, boundary) = rings(p.len(), t);
    let mut out = vec![Vec3::ZERO; next as usize];
    for (i, v) in p.iter().enumerate() {
        out[i] = match (&boundary[i][..], neighbours[i].len()) {
            ([b0, b1], _) => 0.75 * *v + 0.125 * (p[*b0 as usize] + p[*b1 as usize]),
            ([], n) if n > 0 => {
                let sum: Vec3 = neighbours[i].iter().map(|j| p[*j as usize]).sum();
                (1.0 - n as f32 * beta(n)) * *v + beta(n) * sum
            }
            _ => *v, // isolated, or a corner where several boundaries meet: kept
        };
    }
    for (&(a, b), (index, opposite)) in &edges {
        let (pa, pb) = (p[a as usize], p[b as usize]);
        out[*index as usize] = match opposite[..] {
            [c, d] => 0.375 * (pa + pb) + 0.125 * (p[c as usize] + p[d as usize]),
            _ => 0.5 * (pa + pb),
        };
    }
    let mid = |a: u32, b: u32| edges[&edge(a, b)].0;
    let mut tris = Vec::with_capacity(4 * t.len());
    for &[a, b, c] in t {
        let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
        tris.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
    }
    (out, tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_mesh_stays_flat_and_each_level_quadruples_the_triangles() {
        let p =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let t = [[0, 1, 2], [0, 2, 3]];
        let (q, s, n) = loop_subdivide(&p, &t, 3);
        assert_eq!(s.len(), 2 * 64);
        assert!(q.iter().all(|v| v.z == 0.0) && n.iter().all(|n| (n.z - 1.0).abs() < 1e-6));
        // Boundary corners of valence 2 on the boundary move along it only.
        assert!(q.iter().all(|v| v.x >= -1e-6 && v.x <= 1.0 + 1e-6 && v.y >= -1e-6 && v.y <= 1.0 + 1e-6));
    }

    #[test]
    fn a_closed_octahedron_shrinks_towards_a_smooth_convex_surface() {
        let p = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
        let t = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        let (q, s, _) = loop_subdivide(&p, &t, 4);
        assert_eq!(s.len(), 8 * 256);
        assert_eq!(q.len(), 2 + 4 * 256); // V - E + F = 2 with F = 8 * 4^4
        let r: Vec<f32> = q.iter().map(|v| v.length()).collect();
        let (lo, hi) = r.iter().fold((f32::MAX, 0.0f32), |(a, b), x| (a.min(*x), b.max(*x)));
        // Loop's points are convex combinations: inside the octahedron |x| + |y| + |z| <= 1;
        // and the surface is close to round.
        assert!(q.iter().all(|v| v.x.abs() + v.y.abs() + v.z.abs() < 1.0));
        assert!(hi / lo < 1.25, "radii {lo}..{hi}");
        // Symmetric: the centroid stays at the origin.
        let c: Vec3 = q.iter().copied().sum::<Vec3>() / q.len() as f32;
        assert!(c.length() < 1e-4, "{c}");
    }
}
