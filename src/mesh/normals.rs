//! Per-vertex normals and the vertex → face incidence they are gathered from.
//!
//! [`vertex_normals`] uses the weights of Max (1999, "Weights for computing vertex normals from
//! facet normals"): every face corner contributes `(a × b) / (|a|² |b|²)`, with `a` and `b` the
//! two edges leaving the vertex. These weights are exact for vertices sampled on a sphere,
//! which makes them the right input for curvature estimation from normal differences
//! ([`super::curvature`]).
//!
//! Everything is a gather over a vertex → face table built once (counting sort in face order),
//! parallel over vertices with rayon; every sum runs in a fixed order, so the results do not
//! depend on the number of threads.

use glam::DVec3;
use rayon::prelude::*;

use super::Mesh;

/// Compressed rows: row `i` is `items[offsets[i]..offsets[i + 1]]`.
#[derive(Debug, Clone, Default)]
pub(crate) struct Csr {
    pub offsets: Vec<usize>,
    pub items: Vec<u32>,
}

impl Csr {
    /// Row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.items[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The faces around each vertex, in increasing face order. A face that names a vertex
    /// twice is listed once for it. Every index must be `< n_vertices` (checked by callers).
    pub fn vertex_faces(n_vertices: usize, triangles: &[[u32; 3]]) -> Csr {
        let mut counts = vec![0usize; n_vertices + 1];
        for t in triangles {
            for (c, &v) in t.iter().enumerate() {
                if !t[..c].contains(&v) {
                    counts[v as usize + 1] += 1;
                }
            }
        }
        for i in 0..n_vertices {
            counts[i + 1] += counts[i];
        }
        let offsets = counts;
        let mut fill = offsets.clone();
        let mut items = vec![0u32; offsets[n_vertices]];
        for (f, t) in triangles.iter().enumerate() {
            for (c, &v) in t.iter().enumerate() {
                if !t[..c].contains(&v) {
                    items[fill[v as usize]] = f as u32;
                    fill[v as usize] += 1;
                }
            }
        }
        Csr { offsets, items }
    }
}

/// Max-weighted normal of `v` from its faces `faces` (zero when no face has area).
pub(crate) fn max_weighted_normal(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    faces: &[u32],
    v: u32,
) -> DVec3 {
    let p = positions[v as usize];
    let mut sum = DVec3::ZERO;
    for &f in faces {
        let t = triangles[f as usize];
        let Some(c) = t.iter().position(|&x| x == v) else {
            continue;
        };
        let a = positions[t[(c + 1) % 3] as usize] - p;
        let b = positions[t[(c + 2) % 3] as usize] - p;
        let denom = a.length_squared() * b.length_squared();
        if denom > 0.0 {
            let w = a.cross(b) / denom;
            if w.is_finite() {
                sum += w;
            }
        }
    }
    sum.normalize_or_zero()
}

/// Unit outward normal per vertex (Max 1999 weights, see the module documentation), following
/// the winding of the triangles (counter-clockwise seen from outside gives outward normals).
///
/// Isolated vertices and vertices whose faces all have zero area get the zero vector.
/// Triangle indices out of range are ignored. Parallel and deterministic.
pub fn vertex_normals(mesh: &Mesh) -> Vec<DVec3> {
    let n = mesh.positions.len();
    let tris: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&i| (i as usize) < n))
        .collect();
    let vf = Csr::vertex_faces(n, &tris);
    normals_from(&mesh.positions, &tris, &vf)
}

/// [`vertex_normals`] with a prebuilt vertex → face table.
pub(crate) fn normals_from(positions: &[DVec3], triangles: &[[u32; 3]], vf: &Csr) -> Vec<DVec3> {
    (0..positions.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|v| max_weighted_normal(positions, triangles, vf.row(v), v as u32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_normals_point_outward() {
        let mesh = Mesh {
            positions: vec![
                DVec3::new(1.0, 1.0, 1.0),
                DVec3::new(1.0, -1.0, -1.0),
                DVec3::new(-1.0, 1.0, -1.0),
                DVec3::new(-1.0, -1.0, 1.0),
                DVec3::new(5.0, 5.0, 5.0),
            ],
            triangles: vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]],
            ..Mesh::default()
        };
        let n = vertex_normals(&mesh);
        for (p, n) in mesh.positions.iter().zip(&n).take(4) {
            assert!((*n - p.normalize()).length() < 1e-12);
        }
        assert_eq!(n[4], DVec3::ZERO);
    }
}
