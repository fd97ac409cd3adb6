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
//!   its outer edge): the outer profile's last point when it ends within 1 mm of the top (the
//!   lip found on the sections), else the outermost point within `top_tolerance_mm` of the top;
//! - maximum diameter and its height: the widest point of the outer profile;
//! - neck diameter: the narrowest point of the outer profile between the maximum and the rim,
//!   when it is narrower than both by more than `neck_min_depth_mm`;
//! - base diameter: the outer edge of the standing surface (the outermost point of the outer
//!   profile within `base_tolerance_mm` of its lowest point, which is on or just above the
//!   base plane); 0 for a round bottom (a contact
//!   narrower than `round_base_max_radius_mm`);
//! - ring foot inner diameter: the inner edge of the standing ring, when the underside inside
//!   it rises more than `foot_min_height_mm` above the standing surface;
//! - wall thickness statistics (min, median, max): along the outer wall from the base edge to
//!   `lip_exclusion_mm` below the top (the lip is not the wall);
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
    /// The underside inside a ring foot is raised at least this much above the standing
    /// surface (mm).
    pub foot_min_height_mm: f64,
    /// The wall-thickness statistics (min, median, max) leave out the lip: the top this many
    /// mm of the profile.
    pub lip_exclusion_mm: f64,
    /// The arc-length step the profile was resampled at (a median profile), if it was: the
    /// edge of the standing surface may then fall between two samples and is reconstructed
    /// from the wall above it. `None` for exact polylines (drawings, truth).
    pub sample_step_mm: Option<f64>,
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
            lip_exclusion_mm: 3.0,
            foot_min_height_mm: 0.5,
            sample_step_mm: None,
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
    /// A ring foot's inner diameter: the inner edge of the standing ring, when the underside
    /// inside it is raised above the standing surface by more than `foot_min_height_mm`.
    pub base_inner_diameter_mm: Option<f64>,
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

/// Distance from a point to a segment.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dz * dz;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dz)
}

/// Nearest-distance queries to a polyline through a uniform grid of its segments (cells of
/// `CELL_MM`): a query scans rings of cells outwards until the ring is farther than the best
/// distance found. Exact (the same value as testing every segment).
struct SegmentGrid<'a> {
    line: &'a [[f64; 2]],
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    nz: usize,
    /// CSR: segments of cell c are `items[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    items: Vec<u32>,
}

const CELL_MM: f64 = 2.0;

impl<'a> SegmentGrid<'a> {
    fn new(line: &'a [[f64; 2]]) -> SegmentGrid<'a> {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in line {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !(lo[0].is_finite() && lo[1].is_finite() && hi[0].is_finite() && hi[1].is_finite()) {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let cell = CELL_MM;
        let nx = (((hi[0] - lo[0]) / cell) as usize + 1).min(4096);
        let nz = (((hi[1] - lo[1]) / cell) as usize + 1).min(4096);
        let cell_of = |v: f64, o: f64, n: usize| (((v - o) / cell) as usize).min(n - 1);
        let mut cells: Vec<(u32, u32)> = Vec::new();
        for (i, w) in line.windows(2).enumerate() {
            let (x0, x1) = (
                cell_of(w[0][0].min(w[1][0]), lo[0], nx),
                cell_of(w[0][0].max(w[1][0]), lo[0], nx),
            );
            let (z0, z1) = (
                cell_of(w[0][1].min(w[1][1]), lo[1], nz),
                cell_of(w[0][1].max(w[1][1]), lo[1], nz),
            );
            for z in z0..=z1 {
                for x in x0..=x1 {
                    cells.push(((z * nx + x) as u32, i as u32));
                }
            }
        }
        cells.sort_unstable();
        let mut start = vec![0u32; nx * nz + 1];
        for (c, _) in &cells {
            start[*c as usize + 1] += 1;
        }
        for c in 0..nx * nz {
            start[c + 1] += start[c];
        }
        SegmentGrid {
            line,
            origin: lo,
            cell,
            nx,
            nz,
            start,
            items: cells.into_iter().map(|(_, i)| i).collect(),
        }
    }

    fn distance(&self, p: [f64; 2]) -> f64 {
        if self.line.len() < 2 || !(p[0].is_finite() && p[1].is_finite()) {
            return f64::INFINITY;
        }
        let fx = ((p[0] - self.origin[0]) / self.cell).floor();
        let fz = ((p[1] - self.origin[1]) / self.cell).floor();
        let cx = fx.clamp(0.0, (self.nx - 1) as f64) as i64;
        let cz = fz.clamp(0.0, (self.nz - 1) as f64) as i64;
        // distance from p to the grid's box (rings start counting from the clamped cell)
        let outside = {
            let dx = (self.origin[0] - p[0])
                .max(p[0] - (self.origin[0] + self.nx as f64 * self.cell))
                .max(0.0);
            let dz = (self.origin[1] - p[1])
                .max(p[1] - (self.origin[1] + self.nz as f64 * self.cell))
                .max(0.0);
            dx.hypot(dz)
        };
        let mut best = f64::INFINITY;
        let max_ring = self.nx.max(self.nz) as i64;
        for ring in 0..=max_ring {
            // every cell of this ring is at least (ring - 1) cells and `outside` away from p
            if best.is_finite() && outside.max((ring - 1).max(0) as f64 * self.cell) > best {
                break;
            }
            for z in (cz - ring)..=(cz + ring) {
                if z < 0 || z >= self.nz as i64 {
                    continue;
                }
                let on_edge = z == cz - ring || z == cz + ring;
                let mut x = cx - ring;
                while x <= cx + ring {
                    if x >= 0 && x < self.nx as i64 {
                        let c = z as usize * self.nx + x as usize;
                        for &i in &self.items[self.start[c] as usize..self.start[c + 1] as usize] {
                            let i = i as usize;
                            best = best.min(segment_distance(p, self.line[i], self.line[i + 1]));
                        }
                    }
                    x += if on_edge || ring == 0 { 1 } else { 2 * ring };
                }
            }
        }
        best
    }
}

/// The outer edge of the standing surface, sharpened: the sampled profile's last point within
/// `tol` of the base plane lies up to one sample before the edge, so the wall just above it
/// (from the next point to the first one at least 1 mm higher) is extended down to the
/// standing surface's height `zb`.
/// Exact for a sharp edge and a straight wall; the result stays between the last contact
/// point and the next point, and only a gap of at most one sample `step` is bridged.
fn base_edge(outer: &[[f64; 2]], contact_r: f64, tol: f64, zb: f64, step: f64) -> f64 {
    let Some(j) = outer.iter().rposition(|p| p[1] <= tol && p[0] >= contact_r) else {
        return contact_r;
    };
    let Some(&c) = outer.get(j + 1) else {
        return contact_r;
    };
    let a = outer[j];
    if c[1] <= a[1] || (c[0] - a[0]).hypot(c[1] - a[1]) > 1.01 * step {
        return contact_r;
    }
    let Some(d) = outer[j + 1..].iter().find(|p| p[1] >= c[1] + 1.0) else {
        return contact_r;
    };
    let slope = (d[0] - c[0]) / (d[1] - c[1]);
    let r0 = c[0] - slope * (c[1] - zb);
    if r0.is_finite() && r0 >= contact_r && r0 <= c[0].max(contact_r) {
        r0
    } else {
        contact_r
    }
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
    // rim: the end of the outer profile when it ends at the lip (profiles from
    // `extract_profile` do: the lip was found on the section), else the outermost outer
    // point at the top
    let last = outer[outer.len() - 1];
    let ends_at_lip = last[1] >= top - LIP_ZONE_MM;
    let rim_r = if ends_at_lip {
        last[0]
    } else {
        outer
            .iter()
            .filter(|p| p[1] >= top - params.top_tolerance_mm)
            .map(|p| p[0])
            .fold(0.0, f64::max)
    };
    // widest point of the outer profile
    let (imax, pmax) =
        outer.iter().enumerate().fold(
            (0, outer[0]),
            |(bi, b), (i, p)| {
                if p[0] > b[0] { (i, *p) } else { (bi, b) }
            },
        );
    // neck: narrowest outer point between the widest point and the rim
    let itop = if ends_at_lip {
        outer.len() - 1
    } else {
        outer
            .iter()
            .rposition(|p| p[1] >= top - params.top_tolerance_mm)
            .unwrap_or(outer.len() - 1)
    };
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
    // the standing surface: within the tolerance of the profile's lowest point (the base
    // plane may be a support plane a little below the mean surface of a noisy or leaning base)
    let zb = outer
        .iter()
        .map(|p| p[1])
        .fold(f64::INFINITY, f64::min)
        .max(0.0);
    let base_tol = zb + params.base_tolerance_mm;
    let contact_r = outer
        .iter()
        .filter(|p| p[1] <= base_tol)
        .map(|p| p[0])
        .fold(0.0, f64::max);
    let contact_r = match params.sample_step_mm {
        Some(step) => base_edge(outer, contact_r, base_tol, zb, step),
        None => contact_r,
    };
    let round_base = contact_r < params.round_base_max_radius_mm;
    let base_r = if round_base { 0.0 } else { contact_r };
    // ring foot: the standing band [r_in, r_out] has a raised underside inside it
    let foot_inner = (!round_base)
        .then(|| {
            let stand: Vec<usize> = (0..outer.len())
                .filter(|&i| outer[i][1] <= base_tol)
                .collect();
            let first = *stand.first()?;
            let r_in = outer[first][0];
            let raised = outer[..first]
                .iter()
                .any(|p| p[1] > zb + params.foot_min_height_mm);
            (raised && r_in > params.round_base_max_radius_mm && r_in < base_r).then_some(r_in)
        })
        .flatten();

    // wall thickness along the outer wall (from the base edge to the lip), nearest inner point
    let wall_from = outer
        .iter()
        .position(|p| p[1] > base_tol && p[0] >= base_r * 0.5)
        .unwrap_or(1)
        .saturating_sub(1);
    // the outer wall sampled every `WALL_STEP_MM` of arc length
    let grid = SegmentGrid::new(inner);
    let mut t: Vec<f64> = resample(&outer[wall_from..=itop], WALL_STEP_MM)
        .into_iter()
        .filter(|p| {
            p[1] > base_tol && p[1] < top - params.lip_exclusion_mm.max(params.top_tolerance_mm)
        })
        .map(|p| grid.distance(p))
        .collect();
    let at = |z: f64| radius_at(&outer[wall_from..=itop], z).map(|(r, _)| grid.distance([r, z]));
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
        base_inner_diameter_mm: foot_inner.map(|r| 2.0 * r),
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
    fn grid_distance_is_exact() {
        let mut line = Vec::new();
        for k in 0..400 {
            let t = k as f64 * 0.05;
            line.push([40.0 + 10.0 * t.sin(), 3.0 * t + 0.7 * (3.0 * t).cos()]);
        }
        let g = SegmentGrid::new(&line);
        let brute = |p: [f64; 2]| {
            line.windows(2)
                .map(|w| segment_distance(p, w[0], w[1]))
                .fold(f64::INFINITY, f64::min)
        };
        for k in 0..500 {
            let p = [
                20.0 + (k as f64 * 0.37) % 45.0,
                -10.0 + (k as f64 * 1.13) % 80.0,
            ];
            assert_eq!(g.distance(p), brute(p), "{p:?}");
        }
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
