//! Meshing solids of revolution: rings of vertices around the axis, one ring per section
//! vertex (a single pole vertex on the axis), joined by strips. Rings may have different
//! vertex counts; strips between unequal rings are zipped by angle, strips between equal
//! rings are quads split the same way every time (so that patches can be cut out for
//! handles). Triangles are oriented counter-clockwise seen from outside the solid.

use std::f64::consts::TAU;

use glam::{DVec2, DVec3};

use super::geom2::{ear_clip, refine_triangulation};
use crate::mesh::Mesh;

/// A mesh with, for every vertex, the section vertex it came from and its angle.
#[derive(Debug, Clone, Default)]
pub struct RingMesh {
    pub mesh: Mesh,
    /// Section vertex index per mesh vertex (`u32::MAX` for vertices not on a ring).
    pub vsec: Vec<u32>,
    /// Angle about the axis per mesh vertex (radians).
    pub vtheta: Vec<f64>,
    /// First mesh vertex of each ring and its count.
    pub ring_start: Vec<u32>,
    pub ring_count: Vec<u32>,
}

impl RingMesh {
    /// The mesh vertex of ring `i` at segment `j` (modulo the ring's count).
    pub fn vertex(&self, i: usize, j: i64) -> u32 {
        let n = self.ring_count[i] as i64;
        self.ring_start[i] + j.rem_euclid(n) as u32
    }
}

fn ring_point(p: DVec2, theta: f64) -> DVec3 {
    let (s, c) = theta.sin_cos();
    DVec3::new(p.x * c, p.x * s, p.y)
}

/// Zip two vertex chains with monotone parameters (`a.len() == ta.len()`, same for `b`).
fn zip(tris: &mut Vec<[u32; 3]>, a: &[u32], ta: &[f64], b: &[u32], tb: &[f64]) {
    let (na, nb) = (a.len() - 1, b.len() - 1);
    let (mut p, mut q) = (0usize, 0usize);
    while p < na || q < nb {
        let advance_a = if p == na {
            false
        } else if q == nb {
            true
        } else {
            ta[p + 1] <= tb[q + 1]
        };
        if advance_a {
            tris.push([a[p], a[p + 1], b[q]]);
            p += 1;
        } else {
            tris.push([a[p], b[q + 1], b[q]]);
            q += 1;
        }
    }
}

/// Revolve a section. `counts[i]` is the number of vertices of ring `i` (ignored and 1 for
/// vertices on the axis). `skip(i, j)` drops the quad between rings `i` and `i + 1` at
/// segment `j` when both rings have the same count.
pub fn revolve(
    pts: &[DVec2],
    counts: &[usize],
    closed: bool,
    skip: &dyn Fn(usize, usize) -> bool,
) -> RingMesh {
    let m = pts.len();
    let mut rm = RingMesh::default();
    let mut positions = Vec::new();
    for (i, p) in pts.iter().enumerate() {
        let pole = p.x.abs() < 1e-12;
        let n = if pole { 1 } else { counts[i].max(3) };
        rm.ring_start.push(positions.len() as u32);
        rm.ring_count.push(n as u32);
        for j in 0..n {
            let theta = if pole { 0.0 } else { TAU * j as f64 / n as f64 };
            positions.push(if pole {
                DVec3::new(0.0, 0.0, p.y)
            } else {
                ring_point(*p, theta)
            });
            rm.vsec.push(i as u32);
            rm.vtheta.push(theta);
        }
    }
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let strips = if closed { m } else { m - 1 };
    for i in 0..strips {
        let k = (i + 1) % m;
        let (sa, na) = (rm.ring_start[i], rm.ring_count[i] as usize);
        let (sb, nb) = (rm.ring_start[k], rm.ring_count[k] as usize);
        let pole_a = pts[i].x.abs() < 1e-12;
        let pole_b = pts[k].x.abs() < 1e-12;
        if pole_a && pole_b {
            continue;
        }
        if pole_a {
            for q in 0..nb {
                tris.push([sa, sb + ((q + 1) % nb) as u32, sb + q as u32]);
            }
        } else if pole_b {
            for p in 0..na {
                tris.push([sa + p as u32, sa + ((p + 1) % na) as u32, sb]);
            }
        } else if na == nb {
            for j in 0..na {
                if skip(i, j) {
                    continue;
                }
                let a = sa + j as u32;
                let b = sa + ((j + 1) % na) as u32;
                let c = sb + ((j + 1) % nb) as u32;
                let d = sb + j as u32;
                tris.push([a, b, d]);
                tris.push([b, c, d]);
            }
        } else {
            let a: Vec<u32> = (0..=na).map(|j| sa + (j % na) as u32).collect();
            let ta: Vec<f64> = (0..=na).map(|j| j as f64 / na as f64).collect();
            let b: Vec<u32> = (0..=nb).map(|j| sb + (j % nb) as u32).collect();
            let tb: Vec<f64> = (0..=nb).map(|j| j as f64 / nb as f64).collect();
            zip(&mut tris, &a, &ta, &b, &tb);
        }
    }
    rm.mesh = Mesh {
        positions,
        triangles: tris,
        ..Mesh::default()
    };
    rm
}

/// Sweep a closed counter-clockwise polygon from `theta_a(z)` to `theta_b(z)` (so the radial
/// break faces may be wavy) with `counts[k]` steps at polygon vertex `k`, and close both ends
/// with the polygon, triangulated with interior points about `cap_edge` apart: a closed solid
/// piece of a solid of revolution.
pub fn sweep_piece(
    pts: &[DVec2],
    counts: &[usize],
    theta_a: &dyn Fn(f64) -> f64,
    theta_b: &dyn Fn(f64) -> f64,
    cap_edge: f64,
) -> RingMesh {
    let (theta_a_fn, theta_b_fn) = (theta_a, theta_b);
    let theta_a: Vec<f64> = pts.iter().map(|p| theta_a_fn(p.y)).collect();
    let theta_b_v: Vec<f64> = pts.iter().map(|p| theta_b_fn(p.y)).collect();
    let m = pts.len();
    let mut rm = RingMesh::default();
    let mut positions = Vec::new();
    for k in 0..m {
        let n = counts[k].max(1);
        rm.ring_start.push(positions.len() as u32);
        rm.ring_count.push(n as u32 + 1);
        for j in 0..=n {
            let theta = theta_a[k] + (theta_b_v[k] - theta_a[k]) * j as f64 / n as f64;
            positions.push(ring_point(pts[k], theta));
            rm.vsec.push(k as u32);
            rm.vtheta.push(theta);
        }
    }
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for i in 0..m {
        let k = (i + 1) % m;
        let (sa, na) = (rm.ring_start[i], rm.ring_count[i] as usize);
        let (sb, nb) = (rm.ring_start[k], rm.ring_count[k] as usize);
        let a: Vec<u32> = (0..na).map(|j| sa + j as u32).collect();
        let ta: Vec<f64> = (0..na).map(|j| j as f64 / (na - 1) as f64).collect();
        let b: Vec<u32> = (0..nb).map(|j| sb + j as u32).collect();
        let tb: Vec<f64> = (0..nb).map(|j| j as f64 / (nb - 1) as f64).collect();
        zip(&mut tris, &a, &ta, &b, &tb);
    }
    let mut cap = ear_clip(pts);
    let mut cap_pts = pts.to_vec();
    refine_triangulation(&mut cap_pts, &mut cap, cap_edge);
    // Interior cap points get a vertex on each break face.
    let mut start_v: Vec<u32> = (0..m).map(|k| rm.ring_start[k]).collect();
    let mut end_v: Vec<u32> = (0..m)
        .map(|k| rm.ring_start[k] + rm.ring_count[k] - 1)
        .collect();
    for p in &cap_pts[m..] {
        for (list, theta) in [
            (&mut start_v, theta_a_fn(p.y)),
            (&mut end_v, theta_b_fn(p.y)),
        ] {
            list.push(positions.len() as u32);
            positions.push(ring_point(*p, theta));
            rm.vsec.push(u32::MAX);
            rm.vtheta.push(theta);
        }
    }
    for t in cap {
        // Start cap (θa side, outward −e_θ): counter-clockwise in (r, z) as is.
        tris.push([start_v[t[0]], start_v[t[1]], start_v[t[2]]]);
        tris.push([end_v[t[0]], end_v[t[2]], end_v[t[1]]]);
    }
    rm.mesh = Mesh {
        positions,
        triangles: tris,
        ..Mesh::default()
    };
    rm
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge_balance(mesh: &Mesh) -> bool {
        let mut edges: Vec<(u32, u32)> = Vec::new();
        for t in &mesh.triangles {
            for e in 0..3 {
                edges.push((t[e], t[(e + 1) % 3]));
            }
        }
        edges.sort_unstable();
        let has = |e: (u32, u32)| edges.binary_search(&e).is_ok();
        edges.windows(2).all(|w| w[0] != w[1]) && edges.iter().all(|&(a, b)| has((b, a)))
    }

    #[test]
    fn revolved_box_is_closed() {
        // Axis-to-axis polyline: a cylinder r = 10, h = 5 with different ring counts.
        let pts = [
            DVec2::new(0.0, 0.0),
            DVec2::new(5.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 5.0),
            DVec2::new(0.0, 5.0),
        ];
        let rm = revolve(&pts, &[1, 12, 24, 30, 1], false, &|_, _| false);
        assert!(edge_balance(&rm.mesh));
    }

    #[test]
    fn swept_piece_is_closed() {
        let pts = [
            DVec2::new(20.0, 0.0),
            DVec2::new(25.0, 0.0),
            DVec2::new(26.0, 10.0),
            DVec2::new(21.0, 10.0),
        ];
        let ta = |z: f64| 0.01 * z;
        let tb = |z: f64| 1.0 + 0.005 * z;
        let rm = sweep_piece(&pts, &[10, 12, 13, 9], &ta, &tb, 1.0);
        assert!(rm.mesh.positions.len() > 4 * 10 + 40);
        assert!(edge_balance(&rm.mesh));
    }
}
