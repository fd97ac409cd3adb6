//! What turns exact geometry into something that looks scanned: asymmetry, noise along the
//! normals, small holes, and an arbitrary pose. All deterministic in the seed.

use std::f64::consts::TAU;

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::rng::Rng;
use super::spec::Asymmetry;
use crate::mesh::Mesh;

/// Area-weighted vertex normals (unit; zero for unreferenced vertices).
pub fn vertex_normals(mesh: &Mesh) -> Vec<DVec3> {
    let mut n = vec![DVec3::ZERO; mesh.positions.len()];
    for t in &mesh.triangles {
        let a = mesh.positions[t[0] as usize];
        let b = mesh.positions[t[1] as usize];
        let c = mesh.positions[t[2] as usize];
        let fnrm = (b - a).cross(c - a);
        for &i in t {
            n[i as usize] += fnrm;
        }
    }
    for v in &mut n {
        *v = v.normalize_or_zero();
    }
    n
}

/// Move every vertex along its (area-weighted) normal by a Gaussian amount of standard
/// deviation `sigma` (mm). Deterministic in `seed`.
pub fn add_normal_noise(mesh: &mut Mesh, sigma: f64, seed: u64) {
    if sigma <= 0.0 {
        return;
    }
    let normals = vertex_normals(mesh);
    let mut rng = Rng::stream(seed, 0x6e6f_6973);
    for (p, n) in mesh.positions.iter_mut().zip(&normals) {
        *p += *n * (sigma * rng.normal());
    }
}

/// Apply ovality and lean (see [`Asymmetry`]) in the vessel frame; `height` is the H of the
/// formulas.
pub fn apply_asymmetry(mesh: &mut Mesh, a: &Asymmetry, height: f64) {
    if (a.ovality == 0.0 && a.lean_mm == 0.0) || height <= 0.0 {
        return;
    }
    let t0 = a.ovality_angle_deg.to_radians();
    let (ls, lc) = a.lean_angle_deg.to_radians().sin_cos();
    for p in &mut mesh.positions {
        let h = p.z / height;
        let theta = p.y.atan2(p.x);
        let f = 1.0 + a.ovality * h * (2.0 * (theta - t0)).cos();
        let shift = a.lean_mm * h * h;
        p.x = p.x * f + shift * lc;
        p.y = p.y * f + shift * ls;
    }
}

/// A small hole punched into a scan: the triangles whose centroid lay within `radius_mm`
/// of the centre were removed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HoleTruth {
    /// Centre in scan coordinates (after the pose).
    pub center_mm: [f64; 3],
    /// Centre in the vessel frame.
    pub center_vessel_mm: [f64; 3],
    pub radius_mm: f64,
    pub triangles_removed: usize,
}

/// Remove `count` small patches of triangles (radius uniform in `radius_mm`), centred on
/// random triangles for which `eligible` holds, at least 8 radii apart. Centres are returned
/// in the mesh's current frame (`center_vessel_mm`; `center_mm` is set equal and should be
/// mapped by the caller once the pose is applied).
pub fn punch_holes(
    mesh: &mut Mesh,
    count: usize,
    radius_mm: [f64; 2],
    seed: u64,
    eligible: &dyn Fn(usize) -> bool,
) -> Vec<HoleTruth> {
    let mut rng = Rng::stream(seed, 0x686f_6c65);
    let mut holes: Vec<HoleTruth> = Vec::new();
    let nt = mesh.triangles.len();
    if nt == 0 || count == 0 {
        return holes;
    }
    let centroid = |mesh: &Mesh, t: usize| {
        let tri = mesh.triangles[t];
        (mesh.positions[tri[0] as usize]
            + mesh.positions[tri[1] as usize]
            + mesh.positions[tri[2] as usize])
            / 3.0
    };
    let mut removed = vec![false; nt];
    let mut centres: Vec<(DVec3, f64)> = Vec::new();
    let mut attempts = 0;
    while holes.len() < count && attempts < 1000 {
        attempts += 1;
        let t = rng.below(nt);
        if removed[t] || !eligible(t) {
            continue;
        }
        let c = centroid(mesh, t);
        let r = rng.range(radius_mm[0], radius_mm[1]);
        if centres
            .iter()
            .any(|(q, rq)| (*q - c).length() < 8.0 * r.max(*rq))
        {
            continue;
        }
        let mut n = 0;
        for (k, rem) in removed.iter_mut().enumerate() {
            if !*rem && (centroid(mesh, k) - c).length() <= r {
                *rem = true;
                n += 1;
            }
        }
        centres.push((c, r));
        holes.push(HoleTruth {
            center_mm: c.to_array(),
            center_vessel_mm: c.to_array(),
            radius_mm: r,
            triangles_removed: n,
        });
    }
    let mut k = 0;
    mesh.triangles.retain(|_| {
        let keep = !removed[k];
        k += 1;
        keep
    });
    holes
}

/// Drop vertices no triangle uses (keeping the order of the others). Returns the map from
/// old to new index (`u32::MAX` for dropped vertices).
pub fn compact(mesh: &mut Mesh) -> Vec<u32> {
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        for &i in t {
            used[i as usize] = true;
        }
    }
    let mut map = vec![u32::MAX; mesh.positions.len()];
    let mut next = 0u32;
    for (i, u) in used.iter().enumerate() {
        if *u {
            map[i] = next;
            next += 1;
        }
    }
    let mut k = 0;
    mesh.positions.retain(|_| {
        let keep = used[k];
        k += 1;
        keep
    });
    for t in &mut mesh.triangles {
        for i in t.iter_mut() {
            *i = map[*i as usize];
        }
    }
    mesh.normals = None;
    mesh.colors = None;
    mesh.uvs = None;
    map
}

/// A uniformly distributed random rotation (Shoemake's method), deterministic in `seed`.
pub fn random_rotation(seed: u64) -> DMat3 {
    let mut rng = Rng::stream(seed, 0x0072_6f74);
    let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
    let a = (1.0 - u1).sqrt();
    let b = u1.sqrt();
    let q = DQuat::from_xyzw(
        a * (TAU * u2).sin(),
        a * (TAU * u2).cos(),
        b * (TAU * u3).sin(),
        b * (TAU * u3).cos(),
    )
    .normalize();
    DMat3::from_quat(q)
}

/// A random rigid motion: a uniform rotation and a translation with components uniform in
/// ±60 mm. Apply as `p' = R·p + t`.
pub fn random_rigid_motion(seed: u64) -> (DMat3, DVec3) {
    random_rigid_motion_within(seed, 60.0)
}

/// [`random_rigid_motion`] with translation components uniform in ±`max_offset_mm`.
pub fn random_rigid_motion_within(seed: u64, max_offset_mm: f64) -> (DMat3, DVec3) {
    let r = random_rotation(seed);
    let mut rng = Rng::stream(seed, 0x7472_616e);
    let t = DVec3::new(
        rng.range(-max_offset_mm, max_offset_mm),
        rng.range(-max_offset_mm, max_offset_mm),
        rng.range(-max_offset_mm, max_offset_mm),
    );
    (r, t)
}

/// Apply `p' = rotation·p + translation` to every vertex (and rotate normals, if any).
pub fn apply_rigid_motion(mesh: &mut Mesh, rotation: DMat3, translation: DVec3) {
    for p in &mut mesh.positions {
        *p = rotation * *p + translation;
    }
    if let Some(ns) = &mut mesh.normals {
        let r = rotation.as_mat3();
        for n in ns.iter_mut() {
            *n = r * *n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_are_orthonormal_and_deterministic() {
        for seed in 0..20 {
            let r = random_rotation(seed);
            let e = (r.transpose() * r - DMat3::IDENTITY).to_cols_array();
            assert!(e.iter().all(|x| x.abs() < 1e-12));
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert_eq!(r, random_rotation(seed));
        }
        let (_, t) = random_rigid_motion(5);
        assert!(t.abs().max_element() <= 60.0);
    }
}
