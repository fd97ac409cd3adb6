//! Topology and size statistics of a mesh as read (what `sherd inspect` reports).
//!
//! Definitions:
//! - **surface area**: sum of the triangle areas.
//! - **edges**: the distinct undirected edges of the faces that have three distinct, valid
//!   indices. A *boundary* edge has one face, a *non-manifold* edge more than two.
//! - **watertight**: at least one face, and every edge has exactly two faces that run along
//!   it in opposite directions (no boundary, no non-manifold edge, consistent orientation).
//! - **volume**: only for watertight meshes, by the divergence theorem (sum of signed
//!   tetrahedra against a reference point), as an absolute value.
//! - **boundary loops**: closed loops of boundary edges; loops touching at a vertex count
//!   separately (see [`topology::boundary_loops`]).
//! - **components**: connected sets of faces, where faces sharing a *vertex* are connected.
//!   Vertices no face uses are not counted, so a point cloud has 0 components.
//! - **degenerate faces**: faces with a repeated (or invalid) index, or zero area: twice the
//!   area at most `1e-12` times the squared longest edge (collinear corners).
//! - **mean edge**: mean length of the distinct edges.
//!
//! Sums are taken over fixed chunks in a fixed order, so results do not depend on the
//! number of threads.

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use super::Mesh;
use super::topology;

/// Statistics of a mesh, computed without changing it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshStats {
    /// Sum of the triangle areas, mm².
    pub surface_area_mm2: f64,
    /// Enclosed volume; `None` when the surface is not closed.
    pub volume_mm3: Option<f64>,
    /// Closed, manifold and consistently oriented.
    pub watertight: bool,
    /// Number of closed loops of boundary edges.
    pub boundary_loops: usize,
    /// Number of connected components of faces (sharing vertices).
    pub components: usize,
    /// Edges with more than two faces.
    pub non_manifold_edges: usize,
    /// Faces with repeated indices or zero area.
    pub degenerate_faces: usize,
    /// Mean length of the distinct edges, mm.
    pub mean_edge_mm: f64,
}

/// Faces per parallel work item (fixed, for deterministic sums).
const CHUNK: usize = 1 << 15;

#[derive(Default, Clone, Copy)]
struct FaceSums {
    area2: f64,
    volume6: f64,
    degenerate: usize,
}

impl MeshStats {
    /// Compute the statistics of `mesh` (see the module documentation for definitions).
    pub fn compute(mesh: &Mesh) -> MeshStats {
        let p = &mesh.positions;
        let tris = &mesh.triangles;
        let n = p.len();
        // Reference point for the volume: near the mesh, to keep the sum well conditioned.
        let origin = mesh
            .bbox()
            .map(|(lo, hi)| (lo + hi) * 0.5)
            .unwrap_or(DVec3::ZERO);
        let ((parts, edges), components) = rayon::join(
            || {
                rayon::join(
                    || {
                        tris.par_chunks(CHUNK)
                            .map(|c| face_sums(p, c, origin))
                            .collect::<Vec<_>>()
                    },
                    || topology::edge_summary(p, tris),
                )
            },
            || topology::face_components(n, tris),
        );
        let mut sums = FaceSums::default();
        for s in parts {
            sums.area2 += s.area2;
            sums.volume6 += s.volume6;
            sums.degenerate += s.degenerate;
        }
        let watertight = !tris.is_empty()
            && edges.unique_edges > 0
            && edges.boundary_edges.is_empty()
            && edges.non_manifold_edges == 0
            && edges.inconsistent_edges == 0;
        let boundary_loops = topology::boundary_loops(&edges.boundary_edges);
        MeshStats {
            surface_area_mm2: sums.area2 * 0.5,
            volume_mm3: watertight.then(|| (sums.volume6 / 6.0).abs()),
            watertight,
            boundary_loops,
            components,
            non_manifold_edges: edges.non_manifold_edges,
            degenerate_faces: sums.degenerate,
            mean_edge_mm: if edges.unique_edges > 0 {
                edges.length_sum / edges.unique_edges as f64
            } else {
                0.0
            },
        }
    }
}

fn face_sums(p: &[DVec3], tris: &[[u32; 3]], origin: DVec3) -> FaceSums {
    let mut s = FaceSums::default();
    for t in tris {
        let (Some(&a), Some(&b), Some(&c)) = (
            p.get(t[0] as usize),
            p.get(t[1] as usize),
            p.get(t[2] as usize),
        ) else {
            s.degenerate += 1;
            continue;
        };
        let (a, b, c) = (a - origin, b - origin, c - origin);
        let cross = (b - a).cross(c - a);
        let area2 = cross.length();
        s.area2 += area2;
        s.volume6 += a.dot(b.cross(c));
        let longest2 = (b - a)
            .length_squared()
            .max((c - b).length_squared())
            .max((a - c).length_squared());
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || area2 <= 1e-12 * longest2 {
            s.degenerate += 1;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh(positions: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Mesh {
        Mesh {
            positions,
            triangles,
            ..Default::default()
        }
    }

    /// An axis-aligned box from `lo` to `hi`, outward-facing triangles.
    fn cuboid(lo: DVec3, hi: DVec3, first: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for i in 0..8 {
            p.push(DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            ));
        }
        let quads = [
            [0, 2, 3, 1], // z = lo
            [4, 5, 7, 6], // z = hi
            [0, 1, 5, 4], // y = lo
            [2, 6, 7, 3], // y = hi
            [0, 4, 6, 2], // x = lo
            [1, 3, 7, 5], // x = hi
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0] + first, q[1] + first, q[2] + first]);
            t.push([q[0] + first, q[2] + first, q[3] + first]);
        }
        (p, t)
    }

    fn icosphere(subdiv: u32) -> Mesh {
        crate::synth::icosphere(1.0, subdiv)
    }

    #[test]
    fn cube_is_exact() {
        let (p, t) = cuboid(DVec3::ZERO, DVec3::new(2.0, 3.0, 4.0), 0);
        let s = MeshStats::compute(&mesh(p, t));
        assert!(s.watertight);
        assert_eq!(s.surface_area_mm2, 2.0 * (6.0 + 8.0 + 12.0));
        assert!((s.volume_mm3.unwrap() - 24.0).abs() < 1e-12);
        assert_eq!(s.components, 1);
        assert_eq!(s.boundary_loops, 0);
        assert_eq!(s.non_manifold_edges, 0);
        assert_eq!(s.degenerate_faces, 0);
        // 12 box edges + 6 face diagonals.
        let want =
            (4.0 * (2.0 + 3.0 + 4.0) + 2.0 * (13f64.sqrt() + 20f64.sqrt() + 25f64.sqrt())) / 18.0;
        assert!((s.mean_edge_mm - want).abs() < 1e-12);
    }

    #[test]
    fn inside_out_cube_has_positive_volume() {
        let (p, mut t) = cuboid(DVec3::ZERO, DVec3::ONE, 0);
        for f in &mut t {
            f.swap(1, 2);
        }
        let s = MeshStats::compute(&mesh(p, t));
        assert!(s.watertight);
        assert!((s.volume_mm3.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn flipped_face_breaks_watertightness() {
        let (p, mut t) = cuboid(DVec3::ZERO, DVec3::ONE, 0);
        t[0].swap(1, 2);
        let s = MeshStats::compute(&mesh(p, t));
        assert!(!s.watertight);
        assert_eq!(s.volume_mm3, None);
        assert_eq!(s.boundary_loops, 0);
    }

    #[test]
    fn icosphere_converges_to_sphere() {
        let m = icosphere(4);
        assert_eq!(m.triangles.len(), 20 * 256);
        let s = MeshStats::compute(&m);
        assert!(s.watertight);
        assert_eq!(s.components, 1);
        assert_eq!(s.boundary_loops, 0);
        // Euler: V - E + F = 2.
        assert_eq!(m.positions.len() as i64 - 30 * 256 + 20 * 256, 2);
        let area = 4.0 * std::f64::consts::PI;
        let vol = 4.0 / 3.0 * std::f64::consts::PI;
        assert!(s.surface_area_mm2 < area && s.surface_area_mm2 > 0.99 * area);
        let v = s.volume_mm3.unwrap();
        assert!(v < vol && v > 0.98 * vol, "{v}");
        // The exact volume of the polyhedron: sum of tetrahedra from the centre.
        let exact: f64 = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        assert!((v - exact).abs() < 1e-12);
    }

    #[test]
    fn open_cylinder_has_two_loops() {
        let (k, rings) = (24u32, 5u32);
        let mut p = Vec::new();
        for r in 0..rings {
            for i in 0..k {
                let a = f64::from(i) / f64::from(k) * std::f64::consts::TAU;
                p.push(DVec3::new(a.cos(), a.sin(), f64::from(r)));
            }
        }
        let mut t = Vec::new();
        for r in 0..rings - 1 {
            for i in 0..k {
                let (a, b) = (r * k + i, r * k + (i + 1) % k);
                let (c, d) = (a + k, b + k);
                t.push([a, b, d]);
                t.push([a, d, c]);
            }
        }
        let s = MeshStats::compute(&mesh(p, t));
        assert!(!s.watertight);
        assert_eq!(s.volume_mm3, None);
        assert_eq!(s.boundary_loops, 2);
        assert_eq!(s.components, 1);
        let side = 2.0 * (std::f64::consts::PI / f64::from(k)).sin();
        assert!((s.surface_area_mm2 - side * 4.0 * f64::from(k)).abs() < 1e-9);
    }

    #[test]
    fn two_cubes_are_two_components() {
        let (mut p, mut t) = cuboid(DVec3::ZERO, DVec3::ONE, 0);
        let (p2, t2) = cuboid(DVec3::splat(5.0), DVec3::splat(7.0), 8);
        p.extend(p2);
        t.extend(t2);
        // An unreferenced vertex does not make a component.
        p.push(DVec3::splat(100.0));
        let s = MeshStats::compute(&mesh(p, t));
        assert_eq!(s.components, 2);
        assert!(s.watertight);
        assert!((s.volume_mm3.unwrap() - 9.0).abs() < 1e-12);
        assert_eq!(s.surface_area_mm2, 6.0 + 24.0);
    }

    #[test]
    fn fin_is_non_manifold() {
        // Three triangles on the edge 0-1.
        let p = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(0.5, 1.0, 0.0),
            DVec3::new(0.5, -1.0, 0.0),
            DVec3::new(0.5, 0.0, 1.0),
        ];
        let t = vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        let s = MeshStats::compute(&mesh(p, t));
        assert_eq!(s.non_manifold_edges, 1);
        assert!(!s.watertight);
        assert_eq!(s.components, 1);
        // The six outer edges are three paths from 0 to 1 (0-2-1, 1-3-0, 0-4-1): two of
        // them close one loop, the third stays an open chain and is not counted.
        assert_eq!(s.boundary_loops, 1);
    }

    #[test]
    fn degenerate_triangles_are_counted() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(2.0, 0.0, 0.0)];
        let t = vec![[0, 1, 2], [0, 1, 3], [2, 2, 1]];
        let s = MeshStats::compute(&mesh(p, t));
        assert_eq!(s.degenerate_faces, 2);
        assert_eq!(s.surface_area_mm2, 0.5);
        assert_eq!(s.boundary_loops, 1);
    }

    #[test]
    fn point_cloud_and_empty() {
        let s = MeshStats::compute(&mesh(vec![DVec3::ZERO, DVec3::X], vec![]));
        assert_eq!(s.components, 0);
        assert!(!s.watertight);
        assert_eq!(s.surface_area_mm2, 0.0);
        assert_eq!(s.mean_edge_mm, 0.0);
        let s = MeshStats::compute(&Mesh::default());
        assert_eq!(s.components, 0);
        // Out-of-range indices do not panic.
        let s = MeshStats::compute(&mesh(vec![DVec3::ZERO], vec![[0, 5, 9]]));
        assert_eq!(s.degenerate_faces, 1);
    }
}
