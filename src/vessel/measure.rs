//! Measurements of a vessel from its profile in the vessel frame.
//!
//! The input is the outer profile (from the axis along the underside and up the outside to the
//! top of the lip) and the inner profile (from the top of the lip down the inside to the axis),
//! as `[r, z]` points in millimetres, z = 0 on the base plane. Volumes and areas are exact for
//! the polylines (Pappus: every segment is a frustum); lengths are read off the polylines.
//!
//! Conventions (those of archaeological drawings):
//! - height: the highest point of the profile above the base plane;
//! - rim diameter: twice the radius of the outer profile at the top of the lip (for a flat lip
//!   its outer edge: the outermost point within `top_tolerance_mm` of the top);
//! - maximum diameter and its height: the widest point of the outer profile;
//! - neck diameter: the narrowest point of the outer profile between the maximum and the rim,
//!   when it is narrower than both by more than `neck_min_depth_mm`;
//! - base diameter: the outer edge of the standing surface (the outermost point of the outer
//!   profile within `base_tolerance_mm` of the base plane); 0 for a round bottom (a contact
//!   narrower than `round_base_max_radius_mm`);
//! - wall thickness at a height: the distance from the outer profile's point at that height to
//!   the inner profile (nearest point), which is the thickness along the wall's normal;
//! - capacity: the volume enclosed by the inner profile, the axis and the plane of the lip top;
//! - material volume: the volume of the section (outer and inner profiles closed along the
//!   axis) revolved about the axis.

use serde::{Deserialize, Serialize};

/// Parameters of [`measure_profile`] (all in mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MeasureParams {
    /// Points within this distance of the top count as the top of the lip.
    pub top_tolerance_mm: f64,
    /// Points within this distance of the base plane count as standing on it.
    pub base_tolerance_mm: f64,
    /// A neck must be narrower than the maximum and the rim by at least this (radius).
    pub neck_min_depth_mm: f64,
    /// A standing surface narrower than this (radius) is a round bottom touching the plane in
    /// a point: its base diameter is 0 and `round_base` is set.
    pub round_base_max_radius_mm: f64,
    /// The wall thickness "below the rim" is read this far below the lip top.
    pub below_rim_mm: f64,
    /// Wall thickness "near the base" is read this far above the base plane's inside floor.
    pub near_base_mm: f64,
}

impl Default for MeasureParams {
    fn default() -> Self {
        MeasureParams {
            top_tolerance_mm: 0.005,
            base_tolerance_mm: 0.05,
            neck_min_depth_mm: 1.0,
            round_base_max_radius_mm: 3.0,
            below_rim_mm: 10.0,
            near_base_mm: 10.0,
        }
    }
}

/// Wall thickness statistics along the profile (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallThickness {
    pub min: f64,
    pub median: f64,
    pub max: f64,
    /// At `below_rim_mm` below the lip top.
    pub below_rim: Option<f64>,
    /// At the height of the maximum diameter (`None` when the widest point is the lip).
    pub at_max_diameter: Option<f64>,
    /// At `near_base_mm` above the base plane.
    pub near_base: Option<f64>,
}

/// The measurements of one profile. Lengths in mm, volume in cm³, capacity in ml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileMeasurements {
    pub height_mm: f64,
    pub rim_diameter_mm: f64,
    pub max_diameter_mm: f64,
    pub max_diameter_height_mm: f64,
    pub neck_diameter_mm: Option<f64>,
    pub neck_height_mm: Option<f64>,
    pub base_diameter_mm: f64,
    /// The vessel stands on a point (round bottom): `base_diameter_mm` is 0.
    pub round_base: bool,
    pub wall_thickness_mm: Option<WallThickness>,
    pub capacity_ml: Option<f64>,
    pub material_volume_cm3: Option<f64>,
    pub outer_surface_area_mm2: f64,
    pub inner_surface_area_mm2: f64,
}

/// Why a profile cannot be measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasureError {
    #[error("the {0} profile has fewer than two points")]
    TooShort(&'static str),
    #[error("the {0} profile has a point that is not finite or has a negative radius")]
    BadPoint(&'static str),
}

fn check(p: &[[f64; 2]], name: &'static str) -> Result<(), MeasureError> {
    if p.len() < 2 {
        return Err(MeasureError::TooShort(name));
    }
    if p.iter()
        .any(|q| !q[0].is_finite() || !q[1].is_finite() || q[0] < 0.0)
    {
        return Err(MeasureError::BadPoint(name));
    }
    Ok(())
}

/// Signed volume of a closed (r, z) polygon revolved about the z axis (Pappus, exact per
/// segment): positive for counter-clockwise polygons in the (r, z) plane.
pub fn revolved_volume(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    let mut v = 0.0;
    for i in 0..n {
        let [r0, z0] = poly[i];
        let [r1, z1] = poly[(i + 1) % n];
        // ∮ π r² dz along the boundary, exact for a linear segment
        v += (r0 * r0 + r0 * r1 + r1 * r1) * (z1 - z0);
    }
    std::f64::consts::PI * v / 3.0
}

/// Area of the surface swept by an (r, z) polyline revolved about the z axis.
pub fn revolved_area(line: &[[f64; 2]]) -> f64 {
    line.windows(2)
        .map(|w| {
            let ([r0, z0], [r1, z1]) = (w[0], w[1]);
            std::f64::consts::PI * (r0 + r1) * (r1 - r0).hypot(z1 - z0)
        })
        .sum()
}

/// The radius of a polyline at height `z`: the outermost crossing (for an outer wall) of the
/// horizontal line at `z`, with `ascending_only` restricting to segments going up.
fn radius_at(line: &[[f64; 2]], z: f64) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for (i, w) in line.windows(2).enumerate() {
        let ([r0, z0], [r1, z1]) = (w[0], w[1]);
        let (lo, hi) = if z0 <= z1 { (z0, z1) } else { (z1, z0) };
        if z < lo || z > hi || hi == lo {
            continue;
        }
        let t = (z - z0) / (z1 - z0);
        let r = r0 + t * (r1 - r0);
        if best.is_none_or(|(b, _)| r > b) {
            best = Some((r, i));
        }
    }
    best
}

/// Below this distance from the top a point belongs to the lip (mm).
const LIP_ZONE_MM: f64 = 1.0;

/// Arc-length step of the wall-thickness readings along the outer wall (mm).
const WALL_STEP_MM: f64 = 0.5;

/// Points along a polyline every `step` of arc length (the vertices included).
fn resample(line: &[[f64; 2]], step: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for w in line.windows(2) {
        let ([r0, z0], [r1, z1]) = (w[0], w[1]);
        let len = (r1 - r0).hypot(z1 - z0);
        let n = ((len / step).ceil() as usize).clamp(1, 100_000);
        for k in 0..n {
            let t = k as f64 / n as f64;
            out.push([r0 + t * (r1 - r0), z0 + t * (z1 - z0)]);
        }
    }
    if let Some(last) = line.last() {
        out.push(*last);
    }
    out
}

/// Distance from a point to a polyline.
fn distance_to_polyline(p: [f64; 2], line: &[[f64; 2]]) -> f64 {
    line.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dz * dz;
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dz) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dz)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Measure a vessel from its outer and inner profiles (see the module documentation).
/// `complete` says whether the profile runs to the axis (a whole section), so that capacity
/// and material volume mean something.
pub fn measure_profile(
    outer: &[[f64; 2]],
    inner: &[[f64; 2]],
    params: &MeasureParams,
) -> Result<ProfileMeasurements, MeasureError> {
    check(outer, "outer")?;
    check(inner, "inner")?;
    let top = outer
        .iter()
        .chain(inner)
        .map(|p| p[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let height = top;
    // rim: the outermost outer point at the top
    let rim_r = outer
        .iter()
        .filter(|p| p[1] >= top - params.top_tolerance_mm)
        .map(|p| p[0])
        .fold(0.0, f64::max);
    // widest point of the outer profile
    let (imax, pmax) =
        outer.iter().enumerate().fold(
            (0, outer[0]),
            |(bi, b), (i, p)| {
                if p[0] > b[0] { (i, *p) } else { (bi, b) }
            },
        );
    // neck: narrowest outer point between the widest point and the rim
    let itop = outer
        .iter()
        .rposition(|p| p[1] >= top - params.top_tolerance_mm)
        .unwrap_or(outer.len() - 1);
    let neck = if imax < itop {
        outer[imax..=itop]
            .iter()
            .fold(None::<[f64; 2]>, |b, p| match b {
                Some(b) if b[0] <= p[0] => Some(b),
                _ => Some(*p),
            })
            .filter(|n| {
                n[0] + params.neck_min_depth_mm < pmax[0] && n[0] + params.neck_min_depth_mm < rim_r
            })
    } else {
        None
    };
    let contact_r = outer
        .iter()
        .filter(|p| p[1] <= params.base_tolerance_mm)
        .map(|p| p[0])
        .fold(0.0, f64::max);
    let round_base = contact_r < params.round_base_max_radius_mm;
    let base_r = if round_base { 0.0 } else { contact_r };

    // wall thickness along the outer wall (from the base edge to the lip), nearest inner point
    let wall_from = outer
        .iter()
        .position(|p| p[1] > params.base_tolerance_mm && p[0] >= base_r * 0.5)
        .unwrap_or(1)
        .saturating_sub(1);
    // the outer wall sampled every `WALL_STEP_MM` of arc length
    let mut t: Vec<f64> = resample(&outer[wall_from..=itop], WALL_STEP_MM)
        .into_iter()
        .filter(|p| p[1] > params.base_tolerance_mm && p[1] < top - params.top_tolerance_mm)
        .map(|p| distance_to_polyline(p, inner))
        .collect();
    let at = |z: f64| {
        radius_at(&outer[wall_from..=itop], z).map(|(r, _)| distance_to_polyline([r, z], inner))
    };
    t.sort_by(f64::total_cmp);
    let wall = (!t.is_empty()).then(|| WallThickness {
        min: t[0],
        median: t[t.len() / 2],
        max: t[t.len() - 1],
        below_rim: at(top - params.below_rim_mm),
        // not defined when the widest point is the lip itself
        at_max_diameter: (pmax[1] < top - LIP_ZONE_MM).then(|| at(pmax[1])).flatten(),
        near_base: at(params.near_base_mm),
    });

    // volumes: only when both profiles reach the axis
    let reaches_axis = |p: &[[f64; 2]], first: bool| {
        let q = if first { p[0] } else { p[p.len() - 1] };
        q[0].abs() < 1e-6
    };
    let whole = reaches_axis(outer, true) && reaches_axis(inner, false);
    let capacity_ml = whole.then(|| {
        let mut cavity: Vec<[f64; 2]> = inner.to_vec();
        cavity.push([0.0, top]);
        (-revolved_volume(&cavity)).max(0.0) / 1000.0
    });
    let material_volume_cm3 = whole.then(|| {
        let mut section: Vec<[f64; 2]> = outer.to_vec();
        section.extend_from_slice(&inner[1..]);
        revolved_volume(&section).abs() / 1000.0
    });
    Ok(ProfileMeasurements {
        height_mm: height,
        rim_diameter_mm: 2.0 * rim_r,
        max_diameter_mm: 2.0 * pmax[0],
        max_diameter_height_mm: pmax[1],
        neck_diameter_mm: neck.map(|n| 2.0 * n[0]),
        neck_height_mm: neck.map(|n| n[1]),
        base_diameter_mm: 2.0 * base_r,
        round_base,
        wall_thickness_mm: wall,
        capacity_ml,
        material_volume_cm3,
        outer_surface_area_mm2: revolved_area(outer),
        inner_surface_area_mm2: revolved_area(inner),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cylindrical cup: outer radius 50, wall 5, base 8 thick, 100 high.
    fn cup() -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let outer = vec![[0.0, 0.0], [50.0, 0.0], [50.0, 100.0]];
        let inner = vec![[50.0, 100.0], [45.0, 100.0], [45.0, 8.0], [0.0, 8.0]];
        (outer, inner)
    }

    #[test]
    fn cylinder_cup_is_exact() {
        let (o, i) = cup();
        let m = measure_profile(&o, &i, &MeasureParams::default()).unwrap();
        let pi = std::f64::consts::PI;
        assert_eq!(m.height_mm, 100.0);
        assert_eq!(m.rim_diameter_mm, 100.0);
        assert_eq!(m.max_diameter_mm, 100.0);
        assert_eq!(m.base_diameter_mm, 100.0);
        assert!(m.neck_diameter_mm.is_none());
        let cap = pi * 45.0 * 45.0 * 92.0 / 1000.0;
        assert!((m.capacity_ml.unwrap() - cap).abs() < 1e-9 * cap);
        let vol = (pi * 50.0 * 50.0 * 100.0 - pi * 45.0 * 45.0 * 92.0) / 1000.0;
        assert!((m.material_volume_cm3.unwrap() - vol).abs() < 1e-9 * vol);
        let w = m.wall_thickness_mm.unwrap();
        assert!((w.median - 5.0).abs() < 1e-9, "{w:?}");
        assert!((w.below_rim.unwrap() - 5.0).abs() < 1e-9);
        assert!((revolved_area(&o) - (pi * 2500.0 + 2.0 * pi * 50.0 * 100.0)).abs() < 1e-6);
    }

    #[test]
    fn bad_profiles_are_errors() {
        let (o, _) = cup();
        assert_eq!(
            measure_profile(&o, &[[1.0, 1.0]], &MeasureParams::default()),
            Err(MeasureError::TooShort("inner"))
        );
        assert!(
            measure_profile(
                &o,
                &[[1.0, f64::NAN], [0.0, 0.0]],
                &MeasureParams::default()
            )
            .is_err()
        );
    }
}
