//! Reconstruction of a whole vessel from a sherd.
//!
//! # Method
//! The sherd's median section (outer wall base → lip, inner wall lip → floor, in the (r, z)
//! half plane of its vessel frame) is closed into one polygon and revolved about the axis over
//! the part of the circle the sherd does **not** cover: the reconstructed surface meets the
//! preserved one at the sherd's breaks and never lies on top of it. The sherd's own faces
//! stay as scanned; every revolved face is flagged as reconstructed, so drawings show the
//! interpretative part distinguishably (brighter) and data keep it apart.
//!
//! The angular range the sherd covers is taken from its vertices in the frame given (the
//! complement of the largest empty angular gap). The revolution steps so that the chord
//! at the largest radius is at most `chord_mm` (between 1° and 0.1°). The break faces of
//! the revolved part are left open: they lie against the sherd's breaks.
//!
//! Faces are wound so that their normals point out of the wall (away from the material).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;

/// The method recorded with reconstructions.
pub const METHOD: &str = "sherd.reconstruct/1";

/// Parameters of [`reconstruct`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReconstructParams {
    /// Largest chord of the revolution at the widest radius (mm).
    pub chord_mm: f64,
}

impl Default for ReconstructParams {
    fn default() -> ReconstructParams {
        ReconstructParams { chord_mm: 0.5 }
    }
}

/// Errors of [`reconstruct`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReconstructError {
    #[error("the profile has too few points to revolve ({0}; at least 3 are needed)")]
    Profile(usize),
    #[error("the profile holds a non-finite or negative-radius point")]
    BadPoint,
    #[error("the sherd has no vertices")]
    Empty,
    #[error("chord_mm must be a positive length in mm, not {0}")]
    Chord(f64),
}

/// A reconstructed vessel: the sherd plus the revolved rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Reconstruction {
    /// The sherd's faces first (as given), then the revolved faces.
    pub mesh: Mesh,
    /// Per face: reconstructed (revolved) rather than scanned or hole-filled.
    pub reconstructed: Vec<bool>,
    /// Angular range the sherd covers, `[start, end]` degrees (`end > start`, may pass 360).
    pub preserved_deg: [f64; 2],
    /// Faces of the revolved part.
    pub revolved_faces: usize,
}

/// The angular range (degrees, counter-clockwise from +x) covered by `points` about the z
/// axis: the complement of the largest empty gap between their angles. Points on the axis
/// are ignored. `None` without off-axis points.
pub fn covered_range_deg(points: &[DVec3]) -> Option<[f64; 2]> {
    let mut a: Vec<f64> = points
        .iter()
        .filter(|p| p.is_finite() && p.x.hypot(p.y) > 1e-9)
        .map(|p| p.y.atan2(p.x).to_degrees().rem_euclid(360.0))
        .collect();
    if a.is_empty() {
        return None;
    }
    a.sort_by(f64::total_cmp);
    let n = a.len();
    let (mut gap, mut at) = (a[0] + 360.0 - a[n - 1], n - 1);
    for i in 0..n - 1 {
        let g = a[i + 1] - a[i];
        if g > gap {
            gap = g;
            at = i;
        }
    }
    // the gap runs from a[at] to a[at + 1]: the covered range starts after it
    let start = a[(at + 1) % n];
    let end = a[at];
    let end = if end < start { end + 360.0 } else { end };
    Some([start, end])
}

/// Revolve the closed section `outer` (base → lip) + `inner` (lip → floor) about the z axis
/// over the angles the sherd `sherd` (vessel frame) does not cover, and join it to the sherd.
/// `filled` flags the sherd's own hole-filled faces (kept as reconstructed too).
pub fn reconstruct(
    sherd: &Mesh,
    filled: &[bool],
    outer: &[[f64; 2]],
    inner: &[[f64; 2]],
    params: &ReconstructParams,
) -> Result<Reconstruction, ReconstructError> {
    if !(params.chord_mm > 0.0 && params.chord_mm.is_finite()) {
        return Err(ReconstructError::Chord(params.chord_mm));
    }
    let mut poly: Vec<[f64; 2]> = Vec::with_capacity(outer.len() + inner.len());
    for &p in outer.iter().chain(inner.iter()) {
        if !(p[0].is_finite() && p[1].is_finite() && p[0] >= -1e-9) {
            return Err(ReconstructError::BadPoint);
        }
        let q = [p[0].max(0.0), p[1]];
        if poly.last() != Some(&q) {
            poly.push(q);
        }
    }
    if poly.len() > 1 && poly.first() == poly.last() {
        poly.pop();
    }
    if poly.len() < 3 {
        return Err(ReconstructError::Profile(poly.len()));
    }
    let preserved = covered_range_deg(&sherd.positions).ok_or(ReconstructError::Empty)?;
    let (t0, t1) = (preserved[1], preserved[0] + 360.0);
    let r_max = poly.iter().map(|p| p[0]).fold(0.0, f64::max);
    let span = (t1 - t0).to_radians();
    let step = (params.chord_mm / r_max.max(1e-6)).clamp(0.1f64.to_radians(), 1f64.to_radians());
    let steps = ((span / step).ceil() as usize).max(1);
    let mut mesh = sherd.clone();
    mesh.normals = None;
    mesh.colors = None;
    mesh.uvs = None;
    let base = mesh.positions.len() as u32;
    let m = poly.len();
    // ring j holds the polygon at angle t0 + j·span/steps; points on the axis (r = 0) repeat
    // per ring (the degenerate faces they make are dropped)
    for j in 0..=steps {
        let t = (t0 + (t1 - t0) * j as f64 / steps as f64).to_radians();
        let (s, c) = t.sin_cos();
        for p in &poly {
            mesh.positions.push(DVec3::new(p[0] * c, p[0] * s, p[1]));
        }
    }
    let idx = |j: usize, i: usize| base + (j * m + i) as u32;
    let before = mesh.triangles.len();
    // orientation: the polygon's signed area in (r, z) says which side is the material
    let area: f64 = (0..m)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % m]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    let ccw = area > 0.0;
    for j in 0..steps {
        for i in 0..m {
            let k = (i + 1) % m;
            let (a0, b0, a1, b1) = (idx(j, i), idx(j, k), idx(j + 1, i), idx(j + 1, k));
            let on_axis = |q: usize| poly[q][0] <= 1e-12;
            // a counter-clockwise section: (a0, a1, b1), (a0, b1, b0) point out of the wall
            let mut push = |t: [u32; 3]| {
                if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                    mesh.triangles
                        .push(if ccw { t } else { [t[0], t[2], t[1]] });
                }
            };
            if !on_axis(i) {
                push([a0, a1, b1]);
            }
            if !on_axis(k) {
                push([a0, b1, b0]);
            }
        }
    }
    let revolved = mesh.triangles.len() - before;
    let mut reconstructed = vec![false; before];
    for (f, &x) in reconstructed.iter_mut().zip(filled.iter()) {
        *f = x;
    }
    reconstructed.resize(mesh.triangles.len(), true);
    Ok(Reconstruction {
        mesh,
        reconstructed,
        preserved_deg: preserved,
        revolved_faces: revolved,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc_sherd(r: f64, from_deg: f64, to_deg: f64) -> Mesh {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let n = 20;
        for j in 0..=n {
            let t = (from_deg + (to_deg - from_deg) * j as f64 / n as f64).to_radians();
            positions.push(DVec3::new(r * t.cos(), r * t.sin(), 0.0));
            positions.push(DVec3::new(r * t.cos(), r * t.sin(), 10.0));
        }
        for j in 0..n as u32 {
            let (a, b, c, d) = (2 * j, 2 * j + 1, 2 * j + 2, 2 * j + 3);
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
        Mesh {
            positions,
            triangles,
            normals: None,
            colors: None,
            uvs: None,
        }
    }

    #[test]
    fn covered_range_is_the_complement_of_the_largest_gap() {
        let m = arc_sherd(50.0, 300.0, 400.0);
        let r = covered_range_deg(&m.positions).unwrap();
        assert!(
            (r[0] - 300.0).abs() < 1e-9 && (r[1] - 400.0).abs() < 1e-9,
            "{r:?}"
        );
        let m = arc_sherd(50.0, -60.0, -20.0);
        let r = covered_range_deg(&m.positions).unwrap();
        assert!(
            (r[0] - 300.0).abs() < 1e-9 && (r[1] - 340.0).abs() < 1e-9,
            "{r:?}"
        );
    }

    #[test]
    fn revolved_part_fills_the_rest_of_the_circle_with_outward_faces() {
        // a straight wall 50..55 mm, 0..10 mm high: closed section counter-clockwise
        let outer = [[55.0, 0.0], [55.0, 10.0]];
        let inner = [[50.0, 10.0], [50.0, 0.0]];
        let sherd = arc_sherd(55.0, 250.0, 290.0);
        let rec = reconstruct(&sherd, &[], &outer, &inner, &ReconstructParams::default()).unwrap();
        assert_eq!(rec.reconstructed.len(), rec.mesh.triangles.len());
        assert!(
            rec.reconstructed[..sherd.triangles.len()]
                .iter()
                .all(|f| !f)
        );
        assert_eq!(
            rec.revolved_faces,
            rec.mesh.triangles.len() - sherd.triangles.len()
        );
        // the revolved part covers 320° and nothing of the sherd's 40°
        let p = &rec.mesh.positions[sherd.positions.len()..];
        for q in p {
            let a = q.y.atan2(q.x).to_degrees().rem_euclid(360.0);
            assert!(!(250.0 + 1e-6..290.0 - 1e-6).contains(&a), "{a}");
        }
        // outward normals: on the outer wall they point away from the axis
        let mut outer_ok = 0;
        let mut outer_all = 0;
        for t in &rec.mesh.triangles[sherd.triangles.len()..] {
            let [a, b, c] = t.map(|i| rec.mesh.positions[i as usize]);
            let n = (b - a).cross(c - a);
            let centre = (a + b + c) / 3.0;
            let r = centre.x.hypot(centre.y);
            if r > 54.9 && n.z.abs() < 0.1 * n.length() {
                outer_all += 1;
                let radial = DVec3::new(centre.x, centre.y, 0.0) / r;
                if n.dot(radial) > 0.0 {
                    outer_ok += 1;
                }
            }
        }
        assert!(
            outer_all > 100 && outer_ok == outer_all,
            "{outer_ok}/{outer_all}"
        );
        // the revolved wall's volume: a 320° slice of the annulus, by the divergence theorem
        // over the closed revolved solid (caps at the two ends added analytically)
        let span = 320f64.to_radians();
        let expect = 0.5 * span * (55.0f64 * 55.0 - 50.0 * 50.0) * 10.0;
        let mut vol = 0.0;
        for t in &rec.mesh.triangles[sherd.triangles.len()..] {
            let [a, b, c] = t.map(|i| rec.mesh.positions[i as usize]);
            vol += a.dot(b.cross(c)) / 6.0;
        }
        // the open ends' caps are planes through the axis: they add nothing to ∫ x·n
        // (x·n = 0 on a plane through the origin), so the sum is the volume up to the chords
        assert!((vol - expect).abs() / expect < 2e-4, "{vol} vs {expect}");
    }

    #[test]
    fn bad_input_is_an_error() {
        let sherd = arc_sherd(55.0, 0.0, 40.0);
        let p = ReconstructParams::default();
        assert_eq!(
            reconstruct(&sherd, &[], &[[1.0, 0.0]], &[], &p),
            Err(ReconstructError::Profile(1))
        );
        assert_eq!(
            reconstruct(
                &sherd,
                &[],
                &[[f64::NAN, 0.0], [1.0, 1.0], [2.0, 2.0]],
                &[],
                &p
            ),
            Err(ReconstructError::BadPoint)
        );
        let bad = ReconstructParams { chord_mm: 0.0 };
        assert!(matches!(
            reconstruct(
                &sherd,
                &[],
                &[[1.0, 0.0], [1.0, 1.0], [0.5, 1.0]],
                &[],
                &bad
            ),
            Err(ReconstructError::Chord(_))
        ));
    }
}
