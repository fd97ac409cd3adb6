//! Analytic test shapes: spheres, tori, cylinders and cone frustums, outward oriented.

use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use super::revolve::revolve;
use crate::mesh::Mesh;

/// A geodesic sphere: an icosahedron subdivided `subdivisions` times, vertices projected onto
/// the sphere of `radius` about the origin. 20·4ⁿ triangles, 10·4ⁿ + 2 vertices, all vertices
/// exactly on the sphere (curvature 1/radius everywhere).
pub fn icosphere(radius: f64, subdivisions: u32) -> Mesh {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<DVec3> = [
        (-1.0, phi, 0.0),
        (1.0, phi, 0.0),
        (-1.0, -phi, 0.0),
        (1.0, -phi, 0.0),
        (0.0, -1.0, phi),
        (0.0, 1.0, phi),
        (0.0, -1.0, -phi),
        (0.0, 1.0, -phi),
        (phi, 0.0, -1.0),
        (phi, 0.0, 1.0),
        (-phi, 0.0, -1.0),
        (-phi, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        // The cache is only looked up, never iterated: the output order is deterministic.
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(tris.len() * 4);
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                let p = ((pos[a as usize] + pos[b as usize]) * 0.5).normalize();
                pos.push(p);
                (pos.len() - 1) as u32
            })
        };
        for t in &tris {
            let ab = midpoint(t[0], t[1], &mut pos);
            let bc = midpoint(t[1], t[2], &mut pos);
            let ca = midpoint(t[2], t[0], &mut pos);
            next.push([t[0], ab, ca]);
            next.push([t[1], bc, ab]);
            next.push([t[2], ca, bc]);
            next.push([ab, bc, ca]);
        }
        tris = next;
    }
    for p in &mut pos {
        *p *= radius;
    }
    Mesh {
        positions: pos,
        triangles: tris,
        ..Mesh::default()
    }
}

/// A latitude–longitude sphere of `radius` about the origin with `n_lat` bands (≥ 2) and
/// `n_lon` segments (≥ 3); poles on ±z.
pub fn uv_sphere(radius: f64, n_lat: u32, n_lon: u32) -> Mesh {
    let n_lat = n_lat.max(2) as usize;
    let pts: Vec<DVec2> = (0..=n_lat)
        .map(|i| {
            let a = -0.5 * PI + PI * i as f64 / n_lat as f64;
            if i == 0 || i == n_lat {
                DVec2::new(0.0, radius * a.sin())
            } else {
                DVec2::new(radius * a.cos(), radius * a.sin())
            }
        })
        .collect();
    let counts = vec![n_lon.max(3) as usize; pts.len()];
    revolve(&pts, &counts, false, &|_, _| false).mesh
}

/// A torus about the z axis: centre-line radius `major`, tube radius `minor` (< `major`),
/// `n_major` segments around the axis and `n_minor` around the tube. Volume 2π²Rr² and area
/// 4π²Rr in the limit; curvatures at tube angle v: 1/r and cos v/(R + r cos v).
pub fn torus(major: f64, minor: f64, n_major: u32, n_minor: u32) -> Mesh {
    let n_minor = n_minor.max(3) as usize;
    let pts: Vec<DVec2> = (0..n_minor)
        .map(|i| {
            let v = TAU * i as f64 / n_minor as f64 - 0.5 * PI;
            DVec2::new(major + minor * v.cos(), minor * v.sin())
        })
        .collect();
    let counts = vec![n_major.max(3) as usize; pts.len()];
    revolve(&pts, &counts, true, &|_, _| false).mesh
}

/// A cone frustum about the z axis from radius `r0` at z = 0 to `r1` at z = `height`, with
/// `n_around` segments and `n_height` rings of quads; `capped` closes both ends with discs
/// (a closed solid), otherwise the lateral surface has two boundary loops (for unrolling).
pub fn cone_frustum(
    r0: f64,
    r1: f64,
    height: f64,
    n_around: u32,
    n_height: u32,
    capped: bool,
) -> Mesh {
    let n_height = n_height.max(1) as usize;
    let mut pts: Vec<DVec2> = Vec::new();
    if capped {
        pts.push(DVec2::new(0.0, 0.0));
    }
    for i in 0..=n_height {
        let t = i as f64 / n_height as f64;
        pts.push(DVec2::new(r0 + (r1 - r0) * t, height * t));
    }
    if capped {
        pts.push(DVec2::new(0.0, height));
    }
    let counts = vec![n_around.max(3) as usize; pts.len()];
    revolve(&pts, &counts, false, &|_, _| false).mesh
}

/// A cylinder of `radius` and `height` (see [`cone_frustum`]).
pub fn cylinder(radius: f64, height: f64, n_around: u32, n_height: u32, capped: bool) -> Mesh {
    cone_frustum(radius, radius, height, n_around, n_height, capped)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume(m: &Mesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn icosphere_counts_and_radius() {
        let m = icosphere(2.0, 3);
        assert_eq!(m.triangles.len(), 20 * 64);
        assert_eq!(m.positions.len(), 10 * 64 + 2);
        assert!(m.positions.iter().all(|p| (p.length() - 2.0).abs() < 1e-12));
        let v = volume(&m);
        assert!(v > 0.0 && (v - 4.0 / 3.0 * PI * 8.0).abs() / v < 0.02);
    }

    #[test]
    fn closed_shapes_have_positive_volume() {
        let t = torus(20.0, 5.0, 128, 64);
        let vt = 2.0 * PI * PI * 20.0 * 25.0;
        assert!((volume(&t) - vt).abs() / vt < 0.005);
        let s = uv_sphere(10.0, 64, 128);
        let vs = 4.0 / 3.0 * PI * 1000.0;
        assert!((volume(&s) - vs).abs() / vs < 0.005);
        let c = cylinder(5.0, 10.0, 256, 4, true);
        let vc = PI * 25.0 * 10.0;
        assert!((volume(&c) - vc).abs() / vc < 0.001);
        let open = cylinder(5.0, 10.0, 32, 4, false);
        assert_eq!(open.triangles.len(), 2 * 32 * 4);
    }
}
