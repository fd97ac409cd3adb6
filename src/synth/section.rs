//! The wall section of a solid of revolution in the (r, z) half plane.
//!
//! A vessel's section is one polyline from the axis (underside centre) along the underside,
//! up the outer wall, over the lip, down the inner wall and along the inner floor back to the
//! axis; revolved about z it bounds a closed solid. A spindle whorl's section is a closed
//! polygon off the axis (the solid has a hole). The section is first built densely (0.05 mm)
//! from exact curves (splines, offsets, arcs), then resampled to mesh resolution with
//! vertices on the dense curve; the resampled polyline is the truth the mesh is built on.

use std::f64::consts::PI;

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::SynthError;
use super::geom2::{
    DensePoint, arc_lengths, catmull_rom_dense, ease_knots, is_simple_polygon, perp_ccw, perp_cw,
    remove_local_loops,
};
use super::spec::{BaseSpec, LipShape, Resolution, VesselSpec, WhorlSpec};

/// Spacing of the dense construction curve (mm).
pub(crate) const STEP: f64 = 0.05;

/// Which surface of the solid a section vertex lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    Underside,
    OuterWall,
    Lip,
    InnerWall,
    Floor,
    /// A break face of a sherd.
    Fracture,
    /// Spindle whorl: the lower face, the upper (decorated) face and the central hole.
    Lower,
    Upper,
    Hole,
}

/// Dense construction curve with per-point attributes.
#[derive(Debug, Default, Clone)]
struct Dense {
    pts: Vec<DVec2>,
    part: Vec<Part>,
    forced: Vec<bool>,
    s_outer: Vec<f64>,
}

impl Dense {
    fn push(&mut self, p: DVec2, part: Part, forced: bool, s_outer: f64) {
        self.pts.push(p);
        self.part.push(part);
        self.forced.push(forced);
        self.s_outer.push(s_outer);
    }

    /// Sample the straight segment `a → b`, `a` included, `b` excluded.
    fn push_line(&mut self, a: DVec2, b: DVec2, part: Part, a_forced: bool) {
        let n = (((b - a).length() / STEP).ceil() as usize).max(1);
        for i in 0..n {
            let t = i as f64 / n as f64;
            self.push(a + (b - a) * t, part, a_forced && i == 0, f64::NAN);
        }
    }

    fn len(&self) -> usize {
        self.pts.len()
    }
}

/// A section resampled to mesh resolution.
#[derive(Debug, Clone)]
pub struct Section {
    /// Vertices (r, z), counter-clockwise around the solid's section.
    pub pts: Vec<DVec2>,
    pub parts: Vec<Part>,
    /// Arc length along the undisplaced outer wall from its start (NaN off the outer wall).
    pub s_outer: Vec<f64>,
    /// Outward unit normals of the section polyline at the vertices.
    pub normals: Vec<DVec2>,
    /// Target spacing around the axis at each vertex (mm).
    pub h_ang: Vec<f64>,
    /// Closed polygon (whorl, sherd piece) or axis-to-axis polyline (vessel).
    #[allow(dead_code)]
    pub closed: bool,
}

impl Section {
    fn outward_normals(pts: &[DVec2], closed: bool) -> Vec<DVec2> {
        let n = pts.len();
        (0..n)
            .map(|i| {
                let prev = if i > 0 {
                    Some(i - 1)
                } else if closed {
                    Some(n - 1)
                } else {
                    None
                };
                let next = if i + 1 < n {
                    Some(i + 1)
                } else if closed {
                    Some(0)
                } else {
                    None
                };
                let mut acc = DVec2::ZERO;
                if let Some(p) = prev {
                    acc += perp_cw((pts[i] - pts[p]).normalize_or_zero());
                }
                if let Some(q) = next {
                    acc += perp_cw((pts[q] - pts[i]).normalize_or_zero());
                }
                acc.normalize_or_zero()
            })
            .collect()
    }
}

/// Refinement of the target spacing over an arc-length range of the dense section.
#[derive(Debug, Clone, Copy)]
struct Zone {
    s_lo: f64,
    s_hi: f64,
    h_prof: Option<f64>,
    h_ang: Option<f64>,
    transition: f64,
}

/// Landmarks of a vessel section (indices into [`Section::pts`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Landmarks {
    /// The outer edge of the flat base or foot ring (none for a round bottom).
    pub base_edge: Option<usize>,
    /// The inner edge of a foot ring's standing surface.
    pub foot_inner: Option<usize>,
    /// The last point of the outer wall (where the lip begins).
    pub outer_end: usize,
    /// The highest point of the lip (for a flat lip: the outer edge of the flat).
    pub lip_top: usize,
    /// The first point of the inner wall (where the lip ends).
    pub inner_start: usize,
}

/// A vessel's section with what the truth and the decoration need.
#[derive(Debug, Clone)]
pub struct VesselGeometry {
    pub section: Section,
    pub landmarks: Landmarks,
    /// The undisplaced outer wall, dense, and its arc lengths.
    pub outer_dense: Vec<DVec2>,
    pub outer_s: Vec<f64>,
    pub base_thickness: f64,
    /// Outer-wall arc length of each groove centre (in spec order).
    pub groove_s: Vec<f64>,
}

impl VesselGeometry {
    /// Outer-wall arc length at the first crossing of height `z` from the base.
    pub fn s_at_z(&self, z: f64) -> Option<f64> {
        s_at_z(&self.outer_dense, &self.outer_s, z)
    }
}

fn s_at_z(pts: &[DVec2], s: &[f64], z: f64) -> Option<f64> {
    for k in 1..pts.len() {
        let (a, b) = (pts[k - 1], pts[k]);
        if (a.y - z) * (b.y - z) <= 0.0 && a.y != b.y {
            let t = (z - a.y) / (b.y - a.y);
            return Some(s[k - 1] + (s[k] - s[k - 1]) * t);
        }
    }
    None
}

fn invalid(msg: impl Into<String>) -> SynthError {
    SynthError::InvalidSpec(msg.into())
}

/// Tangents of a dense open polyline (unit), one-sided at the ends.
fn tangent_at(pts: &[DVec2], k: usize) -> DVec2 {
    let n = pts.len();
    let (a, b) = if k == 0 {
        (pts[0], pts[1])
    } else if k == n - 1 {
        (pts[n - 2], pts[n - 1])
    } else {
        (pts[k - 1], pts[k + 1])
    };
    (b - a).normalize_or_zero()
}

/// Append an everted rim to the dense outer wall: an arc bending outward to `angle_deg` from
/// the vertical over 60 % of `length`, then straight.
fn append_eversion(outer: &mut Vec<DensePoint>, length: f64, angle_deg: f64) {
    let n = outer.len();
    if n < 2 || length <= 0.0 {
        return;
    }
    let q = outer[n - 1].p;
    let t = (outer[n - 1].p - outer[n - 2].p).normalize_or_zero();
    outer[n - 1].corner = false;
    let beta = t.x.atan2(t.y);
    let alpha = angle_deg.to_radians();
    let delta = alpha - beta;
    let mut last = q;
    let mut dir = t;
    let mut straight = length;
    if delta > 0.01 {
        let arc_len = 0.6 * length;
        let radius = arc_len / delta;
        let centre = q + perp_cw(t) * radius;
        let m = ((arc_len / STEP).ceil() as usize).max(4);
        let rel = q - centre;
        for i in 1..=m {
            let phi = -delta * i as f64 / m as f64;
            let (s, c) = phi.sin_cos();
            let p = centre + DVec2::new(rel.x * c - rel.y * s, rel.x * s + rel.y * c);
            outer.push(DensePoint { p, corner: false });
            last = p;
        }
        dir = DVec2::new(alpha.sin(), alpha.cos());
        straight = 0.4 * length;
    }
    let m = ((straight / STEP).ceil() as usize).max(2);
    for i in 1..=m {
        outer.push(DensePoint {
            p: last + dir * (straight * i as f64 / m as f64),
            corner: false,
        });
    }
    if let Some(e) = outer.last_mut() {
        e.corner = true;
    }
}

/// Cut a dense polyline (running upward at its end) at height `h`: drop everything after its
/// last crossing of z = h and end exactly on it.
fn trim_top(pts: &mut Vec<DVec2>, tags: &mut Vec<usize>, h: f64) {
    let mut k = pts.len();
    while k > 0 && pts[k - 1].y > h {
        k -= 1;
    }
    if k == 0 || k == pts.len() {
        return;
    }
    let (a, b) = (pts[k - 1], pts[k]);
    let t = (h - a.y) / (b.y - a.y);
    let x = DVec2::new(a.x + (b.x - a.x) * t, h);
    let tag = tags[k];
    pts.truncate(k);
    tags.truncate(k);
    if (pts[k - 1] - x).length() > 1e-9 {
        pts.push(x);
        tags.push(tag);
    } else {
        pts[k - 1] = x;
    }
}

/// Build the section of a vessel at resolution `res`.
pub fn build_vessel(spec: &VesselSpec, res: &Resolution) -> Result<VesselGeometry, SynthError> {
    check_resolution(res)?;
    if spec.outer.len() < 2 {
        return Err(invalid("the outer profile needs at least two points"));
    }
    if spec.thickness.is_empty() || spec.thickness.iter().any(|k| k[1] <= 0.0) {
        return Err(invalid("the wall thickness must be positive"));
    }
    let ctrl: Vec<DVec2> = spec
        .outer
        .iter()
        .map(|p| DVec2::new(p.r_mm, p.z_mm))
        .collect();
    for w in ctrl.windows(2) {
        if (w[1] - w[0]).length() < 1e-6 {
            return Err(invalid("two consecutive outer profile points coincide"));
        }
    }
    if ctrl
        .iter()
        .any(|p| p.x < 0.0 || !p.x.is_finite() || !p.y.is_finite())
    {
        return Err(invalid("outer profile points need finite r ≥ 0"));
    }
    let round = matches!(spec.base, BaseSpec::Round);
    if round && ctrl[0].length() > 1e-9 {
        return Err(invalid("a round bottom starts at (r, z) = (0, 0)"));
    }
    if !round && (ctrl[0].y.abs() > 1e-9 || ctrl[0].x <= 0.0) {
        return Err(invalid(
            "a flat base or ring foot starts at z = 0 with r > 0 (the base edge)",
        ));
    }
    let corners: Vec<bool> = spec.outer.iter().map(|p| p.corner).collect();
    let mut dense_outer = catmull_rom_dense(&ctrl, &corners, round, STEP);
    if let LipShape::Everted {
        length_mm,
        angle_deg,
    } = spec.lip
    {
        append_eversion(&mut dense_outer, length_mm, angle_deg);
    }
    let mut outer: Vec<DVec2> = dense_outer.iter().map(|d| d.p).collect();
    let ocorner: Vec<bool> = dense_outer.iter().map(|d| d.corner).collect();
    let s = arc_lengths(&outer);
    let total = *s.last().unwrap_or(&0.0);
    if total <= 0.0 {
        return Err(invalid("the outer profile has no length"));
    }
    let n = outer.len();
    let thick = |k: usize| ease_knots(&spec.thickness, s[k] / total);
    let t_max = spec.thickness.iter().map(|k| k[1]).fold(0.0, f64::max);

    // Inward normals and the raw inner offset (round joins at corners).
    let normals: Vec<DVec2> = (0..n).map(|k| perp_ccw(tangent_at(&outer, k))).collect();
    let mut inner: Vec<DVec2> = Vec::with_capacity(n + 64);
    let mut itag: Vec<usize> = Vec::with_capacity(n + 64);
    for k in 0..n {
        let t = thick(k);
        if ocorner[k] && k > 0 && k + 1 < n {
            let n_in = perp_ccw((outer[k] - outer[k - 1]).normalize_or_zero());
            let n_out = perp_ccw((outer[k + 1] - outer[k]).normalize_or_zero());
            let a0 = n_in.y.atan2(n_in.x);
            let mut d = n_out.y.atan2(n_out.x) - a0;
            while d > PI {
                d -= 2.0 * PI;
            }
            while d <= -PI {
                d += 2.0 * PI;
            }
            let m = ((d.abs() / 0.05).ceil() as usize).max(1);
            for i in 0..=m {
                let a = a0 + d * i as f64 / m as f64;
                inner.push(outer[k] + DVec2::new(a.cos(), a.sin()) * t);
                itag.push(k);
            }
        } else {
            inner.push(outer[k] + normals[k] * t);
            itag.push(k);
        }
    }
    let window = ((4.0 * t_max / STEP).ceil() as usize) + 400;
    remove_local_loops(&mut inner, &mut itag, window);

    // Lip (flat: trim both walls at the lower wall end).
    let mut lip_pts: Vec<DVec2> = Vec::new();
    let mut lip_top_in_lip: Option<usize> = None;
    let mut otags: Vec<usize> = (0..n).collect();
    match spec.lip {
        LipShape::Flat => {
            let (oe, ie) = (outer[n - 1], inner[inner.len() - 1]);
            let h = oe.y.min(ie.y);
            trim_top(&mut outer, &mut otags, h);
            trim_top(&mut inner, &mut itag, h);
            let (a, b) = (outer[outer.len() - 1], inner[inner.len() - 1]);
            if (a.y - h).abs() > 1e-9 || (b.y - h).abs() > 1e-9 || b.x >= a.x {
                return Err(invalid("the flat lip could not be cut horizontally"));
            }
            let m = (((a - b).length() / STEP).ceil() as usize).max(2);
            for i in 1..m {
                lip_pts.push(a + (b - a) * (i as f64 / m as f64));
            }
        }
        LipShape::Rounded | LipShape::Everted { .. } => {
            let q = outer[outer.len() - 1];
            let ie = inner[inner.len() - 1];
            let e = ie - q;
            let rho = 0.5 * e.length();
            if rho <= 0.0 {
                return Err(invalid("the wall has no thickness at the lip"));
            }
            let eh = e / (2.0 * rho);
            let t_end = tangent_at(&outer, outer.len() - 1);
            let mut b = perp_ccw(eh);
            if b.dot(t_end) < 0.0 {
                b = -b;
            }
            let mid = (q + ie) * 0.5;
            let m = ((PI * rho / STEP).ceil() as usize).max(8);
            let mut best = (f64::NEG_INFINITY, 0usize);
            for i in 1..m {
                let phi = PI * i as f64 / m as f64;
                let p = mid - eh * (rho * phi.cos()) + b * (rho * phi.sin());
                if p.y > best.0 {
                    best = (p.y, lip_pts.len());
                }
                lip_pts.push(p);
            }
            lip_top_in_lip = Some(best.1);
        }
    }
    let outer_s: Vec<f64> = otags.iter().map(|&k| s[k]).collect();
    let outer_plain = outer.clone();

    // Inner floor.
    let (z_floor, base_thickness) = match spec.base {
        BaseSpec::Flat { thickness_mm } => (thickness_mm, thickness_mm),
        BaseSpec::RingFoot {
            height_mm,
            thickness_mm,
            ..
        } => (height_mm + thickness_mm, thickness_mm),
        BaseSpec::Round => (0.0, thick(0)),
    };
    if !round {
        if base_thickness <= 0.0 {
            return Err(invalid("the base thickness must be positive"));
        }
        // First crossing of the inner wall with the floor plane, from the base upward.
        let mut cut: Option<(usize, DVec2)> = None;
        if inner[0].y > z_floor {
            let dir = (inner[0] - inner[1]).normalize_or_zero();
            if dir.y < -0.05 {
                let t = (z_floor - inner[0].y) / dir.y;
                cut = Some((0, inner[0] + dir * t));
            }
        } else {
            for k in 1..inner.len() {
                let (a, b) = (inner[k - 1], inner[k]);
                if a.y <= z_floor && b.y > z_floor {
                    let t = (z_floor - a.y) / (b.y - a.y);
                    cut = Some((k, DVec2::new(a.x + (b.x - a.x) * t, z_floor)));
                    break;
                }
            }
        }
        let Some((k, j)) = cut else {
            return Err(invalid("the inner wall does not meet the inner floor"));
        };
        if j.x <= 0.0 {
            return Err(invalid("the inner floor has no extent"));
        }
        let mut v = vec![DVec2::new(j.x, z_floor)];
        v.extend_from_slice(&inner[k..]);
        inner = v;
    } else {
        inner[0].x = 0.0;
    }

    // Grooves: displace the outer wall along its inward normal (the inner wall stays).
    let mut groove_s = Vec::with_capacity(spec.grooves.len());
    let onormals: Vec<DVec2> = (0..outer.len())
        .map(|k| perp_ccw(tangent_at(&outer_plain, k)))
        .collect();
    for g in &spec.grooves {
        if g.width_mm <= 0.0 || g.depth_mm < 0.0 {
            return Err(invalid("a groove needs a positive width"));
        }
        let sg = s_at_z(&outer_plain, &outer_s, g.z_mm)
            .ok_or_else(|| invalid(format!("groove at z = {} is off the wall", g.z_mm)))?;
        groove_s.push(sg);
        for k in 0..outer.len() {
            let x = (outer_s[k] - sg) / g.width_mm;
            if x.abs() < 0.5 {
                let c = (PI * x).cos();
                outer[k] += onormals[k] * (g.depth_mm * c * c);
            }
        }
    }

    // Assemble the dense section.
    let mut d = Dense::default();
    let mut foot_inner_dense = None;
    match spec.base {
        BaseSpec::Flat { .. } => {
            d.push_line(
                DVec2::ZERO,
                DVec2::new(outer[0].x, 0.0),
                Part::Underside,
                true,
            );
        }
        BaseSpec::RingFoot {
            inner_radius_mm,
            height_mm,
            ..
        } => {
            let rfo = outer[0].x;
            let slant = 0.3 * height_mm;
            if height_mm <= 0.0 || inner_radius_mm - slant <= 0.5 || inner_radius_mm >= rfo {
                return Err(invalid(
                    "ring foot: need 0 < height and a foot ring inside the base edge",
                ));
            }
            let p0 = DVec2::new(0.0, height_mm);
            let p1 = DVec2::new(inner_radius_mm - slant, height_mm);
            let p2 = DVec2::new(inner_radius_mm, 0.0);
            d.push_line(p0, p1, Part::Underside, true);
            d.push_line(p1, p2, Part::Underside, true);
            foot_inner_dense = Some(d.len());
            d.push_line(p2, DVec2::new(rfo, 0.0), Part::Underside, true);
        }
        BaseSpec::Round => {}
    }
    let base_edge_dense = (!round).then_some(d.len());
    let ocorner_trim: Vec<bool> = otags.iter().map(|&k| ocorner[k]).collect();
    for k in 0..outer.len() {
        let forced = k == 0 || k + 1 == outer.len() || ocorner_trim[k];
        d.push(outer[k], Part::OuterWall, forced, outer_s[k]);
    }
    let outer_end_dense = d.len() - 1;
    let lip_start = d.len();
    for (i, p) in lip_pts.iter().enumerate() {
        d.push(*p, Part::Lip, lip_top_in_lip == Some(i), f64::NAN);
    }
    let lip_top_dense = match lip_top_in_lip {
        Some(i) => lip_start + i,
        None => outer_end_dense,
    };
    let inner_start_dense = d.len();
    for (i, p) in inner.iter().enumerate().rev() {
        let forced = i == 0 || i + 1 == inner.len();
        d.push(*p, Part::InnerWall, forced, f64::NAN);
    }
    if !round {
        // The floor from the junction (already pushed as the inner wall's end) to the axis.
        let j = inner[0];
        let axis = DVec2::new(0.0, z_floor);
        let m = (((axis - j).length() / STEP).ceil() as usize).max(1);
        for i in 1..m {
            d.push(
                j + (axis - j) * (i as f64 / m as f64),
                Part::Floor,
                false,
                f64::NAN,
            );
        }
        d.push(axis, Part::Floor, true, f64::NAN);
    }
    if d.pts[0].x.abs() > 1e-12 || d.pts[d.len() - 1].x.abs() > 1e-12 {
        return Err(invalid("the section must start and end on the axis"));
    }

    // Refinement zones.
    let sec_s = arc_lengths(&d.pts);
    let mut zones = Vec::new();
    let outer_range = |z0: f64, z1: f64| -> Option<(f64, f64)> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for ((part, p), s) in d.part.iter().zip(&d.pts).zip(&sec_s) {
            if *part == Part::OuterWall && (z0..=z1).contains(&p.y) {
                lo = lo.min(*s);
                hi = hi.max(*s);
            }
        }
        (lo <= hi).then_some((lo, hi))
    };
    let outer_offset = base_edge_dense.map_or(0.0, |k| sec_s[k]);
    for (g, sg) in spec.grooves.iter().zip(&groove_s) {
        let c = outer_offset + sg;
        zones.push(Zone {
            s_lo: c - 0.5 * g.width_mm,
            s_hi: c + 0.5 * g.width_mm,
            h_prof: Some((g.width_mm / 6.0).min(res.edge_mm)),
            h_ang: None,
            transition: 1.0 + res.edge_mm,
        });
    }
    for band in &spec.dots {
        let half = match band.pattern {
            super::spec::DotPattern::Row { .. } => 0.0,
            super::spec::DotPattern::Zigzag { amplitude_mm, .. } => 0.5 * amplitude_mm,
        } + band.dot_radius_mm
            + 0.5;
        if let Some((lo, hi)) = outer_range(band.z_mm - half, band.z_mm + half) {
            zones.push(Zone {
                s_lo: lo,
                s_hi: hi,
                h_prof: Some(res.fine_edge_mm),
                h_ang: Some(res.fine_edge_mm),
                transition: 3.0 * res.edge_mm,
            });
        }
    }
    if let Some(h) = &spec.handle {
        let su = s_at_z(&outer_plain, &outer_s, h.z_upper_mm);
        let sl = s_at_z(&outer_plain, &outer_s, h.z_lower_mm);
        if !matches!((su, sl), (Some(su), Some(sl)) if su > sl) {
            return Err(invalid(
                "the handle must attach to the outer wall, upper above lower",
            ));
        }
    }

    let (section, map) = resample(&d, &sec_s, &zones, res, false);
    let landmarks = Landmarks {
        base_edge: base_edge_dense.map(|k| map[k]),
        foot_inner: foot_inner_dense.map(|k| map[k]),
        outer_end: map[outer_end_dense],
        lip_top: map[lip_top_dense],
        inner_start: map[inner_start_dense],
    };
    check_section(&section)?;
    Ok(VesselGeometry {
        section,
        landmarks,
        outer_dense: outer_plain,
        outer_s,
        base_thickness,
        groove_s,
    })
}

fn check_resolution(res: &Resolution) -> Result<(), SynthError> {
    if !(res.edge_mm > 0.05 && res.fine_edge_mm > 0.05 && res.chord_tolerance_mm > 0.0) {
        return Err(invalid("resolution: edge lengths must be > 0.05 mm"));
    }
    Ok(())
}

fn check_section(sec: &Section) -> Result<(), SynthError> {
    if sec.pts.len() < 3 {
        return Err(invalid("the section is degenerate"));
    }
    if !is_simple_polygon(&sec.pts) {
        return Err(invalid(
            "the wall section intersects itself (check thickness against the profile)",
        ));
    }
    if super::geom2::signed_area(&sec.pts) <= 0.0 {
        return Err(invalid("the wall section is not counter-clockwise"));
    }
    Ok(())
}

/// Resample a dense curve: every forced point becomes a vertex; between them vertices are
/// spread so that the spacing follows the target (zones and chord tolerance). Returns the
/// section and the map from dense index to section index for forced points (others map to
/// the nearest preceding vertex).
fn resample(
    d: &Dense,
    sec_s: &[f64],
    zones: &[Zone],
    res: &Resolution,
    closed: bool,
) -> (Section, Vec<usize>) {
    let n = d.len();
    // Target spacings per dense point.
    let mut h_prof = vec![res.edge_mm; n];
    let mut h_ang = vec![res.edge_mm; n];
    for z in zones {
        for k in 0..n {
            let dist = (z.s_lo - sec_s[k]).max(sec_s[k] - z.s_hi).max(0.0);
            let w = super::geom2::smoothstep(dist / z.transition.max(1e-9));
            if let Some(h) = z.h_prof {
                h_prof[k] = h_prof[k].min(h + (res.edge_mm - h) * w);
            }
            if let Some(h) = z.h_ang {
                h_ang[k] = h_ang[k].min(h + (res.edge_mm - h) * w);
            }
        }
    }
    // Chord tolerance: spacing ≤ sqrt(8·tol/κ), κ from the turning angle, windowed min.
    let mut h_curv = vec![f64::INFINITY; n];
    for (k, hc) in h_curv
        .iter_mut()
        .enumerate()
        .take(n.saturating_sub(1))
        .skip(1)
    {
        if d.forced[k] {
            continue;
        }
        let a = d.pts[k] - d.pts[k - 1];
        let b = d.pts[k + 1] - d.pts[k];
        let la = a.length();
        let lb = b.length();
        if la <= 0.0 || lb <= 0.0 {
            continue;
        }
        let turn = a.perp_dot(b).atan2(a.dot(b)).abs();
        let kappa = turn / (0.5 * (la + lb));
        if kappa > 1e-9 {
            *hc = (8.0 * res.chord_tolerance_mm / kappa).sqrt();
        }
    }
    let w = (1.0 / STEP) as usize;
    let mut h_eff = vec![0.0; n];
    for k in 0..n {
        let lo = k.saturating_sub(w);
        let hi = (k + w).min(n - 1);
        let hc = h_curv[lo..=hi]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        h_eff[k] = h_prof[k].min(hc).max(0.02);
    }

    let mut out = Dense::default();
    let mut hang: Vec<f64> = Vec::new();
    let mut map = vec![0usize; n];
    let forced: Vec<usize> = (0..n).filter(|&k| d.forced[k] || k == 0).collect();
    let mut push = |out: &mut Dense, p: DVec2, part: Part, so: f64, ha: f64| {
        out.push(p, part, false, so);
        hang.push(ha);
    };
    let lerp_nan = |a: f64, b: f64, t: f64| {
        if a.is_nan() || b.is_nan() {
            f64::NAN
        } else {
            a + (b - a) * t
        }
    };
    // Pieces between consecutive forced points (closed: the last one wraps to index 0).
    let mut ends: Vec<(usize, usize)> = forced.windows(2).map(|w| (w[0], w[1])).collect();
    let last_forced = *forced.last().unwrap_or(&0);
    if closed {
        ends.push((last_forced, n)); // n stands for index 0 again
    }
    let at = |k: usize| if k == n { 0 } else { k };
    for &(a, b) in &ends {
        map[a] = out.len();
        push(&mut out, d.pts[a], d.part[a], d.s_outer[a], h_ang[a]);
        // Density integral over the piece.
        let idx: Vec<usize> = (a..=b).map(at).collect();
        let mut cum = vec![0.0];
        for w2 in idx.windows(2) {
            let len = (d.pts[w2[1]] - d.pts[w2[0]]).length();
            let dens = 0.5 * (1.0 / h_eff[w2[0]] + 1.0 / h_eff[w2[1]]);
            cum.push(cum[cum.len() - 1] + len * dens);
        }
        let total = cum[cum.len() - 1];
        let m = (total.round() as usize).max(1);
        let piece_part = d.part[idx[1.min(idx.len() - 1)]];
        let mut seg = 0usize;
        for i in 1..m {
            let target = total * i as f64 / m as f64;
            while seg + 2 < cum.len() && cum[seg + 1] < target {
                seg += 1;
            }
            let span = cum[seg + 1] - cum[seg];
            let t = if span > 0.0 {
                ((target - cum[seg]) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (i0, i1) = (idx[seg], idx[seg + 1]);
            let p = d.pts[i0] + (d.pts[i1] - d.pts[i0]) * t;
            let so = lerp_nan(d.s_outer[i0], d.s_outer[i1], t);
            let ha = h_ang[i0] + (h_ang[i1] - h_ang[i0]) * t;
            push(&mut out, p, piece_part, so, ha);
        }
        let last = out.len() - 1;
        for m in map.iter_mut().take(b.min(n)).skip(a + 1) {
            *m = last;
        }
    }
    if !closed {
        map[last_forced] = out.len();
        push(
            &mut out,
            d.pts[last_forced],
            d.part[last_forced],
            d.s_outer[last_forced],
            h_ang[last_forced],
        );
    }
    let normals = Section::outward_normals(&out.pts, closed);
    (
        Section {
            pts: out.pts,
            parts: out.part,
            s_outer: out.s_outer,
            normals,
            h_ang: hang,
            closed,
        },
        map,
    )
}

/// A spindle whorl's section with its landmarks.
#[derive(Debug, Clone)]
pub struct WhorlGeometry {
    pub section: Section,
    /// Radius of the central hole.
    pub hole_radius: f64,
    /// Radius of the widest point and its height.
    pub max_radius: f64,
    pub z_max_radius: f64,
    pub height: f64,
    /// Radial range of the incised lines on the upper face.
    pub line_r: [f64; 2],
    /// Radius and section arc length of the groove centre, when present.
    pub groove: Option<(f64, f64)>,
}

/// A closed polyline through `corners` with a circular fillet of the given radius at each
/// corner (0 = sharp), sampled densely. Returns points and a forced flag (corners and the
/// tangent points of fillets).
fn filleted_polygon(corners: &[(DVec2, f64)]) -> Result<Vec<(DVec2, bool)>, SynthError> {
    let n = corners.len();
    // Per corner: the entry and exit points and the arc between them.
    let mut pieces: Vec<Vec<DVec2>> = Vec::with_capacity(n);
    for i in 0..n {
        let (p, rho) = corners[i];
        let a = corners[(i + n - 1) % n].0;
        let c = corners[(i + 1) % n].0;
        if rho <= 0.0 {
            pieces.push(vec![p]);
            continue;
        }
        let u = (a - p).normalize_or_zero();
        let v = (c - p).normalize_or_zero();
        let cosang = u.dot(v).clamp(-1.0, 1.0);
        let half = 0.5 * cosang.acos();
        if !(1e-3..=0.5 * PI - 1e-3).contains(&half) {
            pieces.push(vec![p]);
            continue;
        }
        let dist = rho / half.tan();
        if dist > 0.5 * (a - p).length() || dist > 0.5 * (c - p).length() {
            return Err(invalid("a fillet radius is too large for its corner"));
        }
        let t1 = p + u * dist;
        let t2 = p + v * dist;
        let centre = p + (u + v).normalize_or_zero() * (rho / half.sin());
        let a1 = (t1 - centre).y.atan2((t1 - centre).x);
        let mut sweep = (t2 - centre).y.atan2((t2 - centre).x) - a1;
        while sweep > PI {
            sweep -= 2.0 * PI;
        }
        while sweep <= -PI {
            sweep += 2.0 * PI;
        }
        let m = ((rho * sweep.abs() / STEP).ceil() as usize).max(4);
        let arc: Vec<DVec2> = (0..=m)
            .map(|k| {
                let ang = a1 + sweep * k as f64 / m as f64;
                centre + DVec2::new(ang.cos(), ang.sin()) * rho
            })
            .collect();
        pieces.push(arc);
    }
    let mut out: Vec<(DVec2, bool)> = Vec::new();
    for i in 0..n {
        let piece = &pieces[i];
        let last = piece.len() - 1;
        for (k, p) in piece.iter().enumerate() {
            out.push((*p, k == 0 || k == last));
        }
        // Straight line to the next piece's first point (exclusive both ends).
        let from = piece[last];
        let to = pieces[(i + 1) % n][0];
        let m = (((to - from).length() / STEP).ceil() as usize).max(1);
        for k in 1..m {
            out.push((from + (to - from) * (k as f64 / m as f64), false));
        }
    }
    Ok(out)
}

/// Build the closed section of a biconical spindle whorl.
pub fn build_whorl(spec: &WhorlSpec) -> Result<WhorlGeometry, SynthError> {
    let res = &spec.resolution;
    check_resolution(res)?;
    let big_r = 0.5 * spec.diameter_mm;
    let rh = 0.5 * spec.hole_diameter_mm;
    let h = spec.height_mm;
    if !(rh > 0.5 && big_r > rh + 6.0 && h > 4.0) {
        return Err(invalid(
            "spindle whorl: need hole > 1 mm, body wider than the hole + 12 mm",
        ));
    }
    let zc = spec.carination_fraction.clamp(0.2, 0.8) * h;
    let chamfer = 0.8;
    let r_bottom = rh + 0.35 * (big_r - rh);
    let r_top = rh + 0.22 * (big_r - rh);
    let corners = [
        (DVec2::new(rh, chamfer), 0.0),
        (DVec2::new(rh + chamfer, 0.0), 0.0),
        (DVec2::new(r_bottom, 0.0), 2.0),
        (DVec2::new(big_r, zc), spec.carination_radius_mm),
        (DVec2::new(r_top, h), 2.0),
        (DVec2::new(rh + chamfer, h), 0.0),
        (DVec2::new(rh, h - chamfer), 0.0),
    ];
    let pts = filleted_polygon(&corners)?;
    let mut d = Dense::default();
    for (p, forced) in &pts {
        let part = if (p.x - rh).abs() < 1e-9 {
            Part::Hole
        } else if p.y > zc {
            Part::Upper
        } else {
            Part::Lower
        };
        d.push(*p, part, *forced, f64::NAN);
    }
    // Part boundaries become vertices.
    for k in 1..d.len() {
        if d.part[k] != d.part[k - 1] {
            d.forced[k] = true;
        }
    }
    let max_k = (0..d.len())
        .max_by(|&a, &b| d.pts[a].x.total_cmp(&d.pts[b].x))
        .unwrap_or(0);
    d.forced[max_k] = true;
    let max_radius = d.pts[max_k].x;
    let z_max_radius = d.pts[max_k].y;

    // The upper face runs from the carination inward to the top; incised lines between.
    let line_r = [r_top + 1.5, big_r - spec.carination_radius_mm - 1.0];
    // Groove ring on the upper cone.
    let mut groove = None;
    let sec_s = {
        let mut closed_pts = d.pts.clone();
        closed_pts.push(d.pts[0]);
        arc_lengths(&closed_pts)
    };
    if let Some(f) = spec.groove_fraction {
        let rg = r_top + f.clamp(0.1, 0.9) * (big_r - r_top);
        let width = 3.0 * spec.line_width_mm;
        let k = (0..d.len())
            .filter(|&k| d.part[k] == Part::Upper)
            .min_by(|&a, &b| (d.pts[a].x - rg).abs().total_cmp(&(d.pts[b].x - rg).abs()));
        if let Some(k) = k {
            let sg = sec_s[k];
            let nrm: Vec<DVec2> = (0..d.len())
                .map(|i| {
                    let a = d.pts[(i + d.len() - 1) % d.len()];
                    let b = d.pts[(i + 1) % d.len()];
                    perp_ccw((b - a).normalize_or_zero())
                })
                .collect();
            for i in 0..d.len() {
                let x = (sec_s[i] - sg) / width;
                if x.abs() < 0.5 && d.part[i] == Part::Upper {
                    let c = (PI * x).cos();
                    d.pts[i] += nrm[i] * (spec.line_depth_mm * c * c);
                }
            }
            groove = Some((rg, sg));
        }
    }
    let mut zones = vec![Zone {
        s_lo: f64::NEG_INFINITY,
        s_hi: f64::INFINITY,
        h_prof: None,
        h_ang: Some(res.fine_edge_mm),
        transition: 1.0,
    }];
    if let Some((_, sg)) = groove {
        let width = 3.0 * spec.line_width_mm;
        zones.push(Zone {
            s_lo: sg - 0.5 * width,
            s_hi: sg + 0.5 * width,
            h_prof: Some(width / 6.0),
            h_ang: None,
            transition: 1.0,
        });
    }
    let (section, _) = resample(&d, &sec_s, &zones, res, true);
    check_section(&section)?;
    Ok(WhorlGeometry {
        section,
        hole_radius: rh,
        max_radius,
        z_max_radius,
        height: h,
        line_r,
        groove,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::spec::{ProfilePoint, VesselSpec};

    fn build(spec: &VesselSpec) -> VesselGeometry {
        match build_vessel(spec, &spec.resolution) {
            Ok(g) => g,
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn bowl_section_runs_axis_to_axis_counter_clockwise() {
        let g = build(&VesselSpec::test_bowl());
        let sec = &g.section;
        assert_eq!(sec.pts[0], DVec2::ZERO);
        assert_eq!(sec.pts[sec.pts.len() - 1], DVec2::new(0.0, 7.0));
        assert!(super::super::geom2::signed_area(&sec.pts) > 0.0);
        assert_eq!(sec.parts[0], Part::Underside);
        assert_eq!(sec.parts[sec.pts.len() - 1], Part::Floor);
        // The base edge is a vertex at (40, 0), the lip top is the highest vertex.
        let be = g.landmarks.base_edge.unwrap();
        assert!((sec.pts[be] - DVec2::new(40.0, 0.0)).length() < 1e-12);
        let top = g.landmarks.lip_top;
        assert!(sec.pts.iter().all(|p| p.y <= sec.pts[top].y));
        // Outward normals point down on the underside and up on the floor.
        assert!(sec.normals[1].y < -0.99);
        assert!(sec.normals[sec.pts.len() - 2].y > 0.99);
        // Spacing stays near the target edge length.
        for w in sec.pts.windows(2) {
            assert!((w[1] - w[0]).length() < 1.6 * sec_edge());
        }
    }

    fn sec_edge() -> f64 {
        Resolution::default().edge_mm
    }

    #[test]
    fn flat_lip_is_horizontal_and_round_bottom_starts_flat() {
        let mut spec = VesselSpec::test_bowl();
        spec.lip = LipShape::Flat;
        let g = build(&spec);
        let (o, i) = (g.landmarks.outer_end, g.landmarks.inner_start);
        assert_eq!(g.section.pts[o].y, g.section.pts[i].y);
        assert_eq!(g.landmarks.lip_top, o);
        let spec = VesselSpec {
            outer: vec![
                ProfilePoint::new(0.0, 0.0),
                ProfilePoint::new(40.0, 10.0),
                ProfilePoint::new(60.0, 50.0),
            ],
            base: BaseSpec::Round,
            ..VesselSpec::test_bowl()
        };
        let g = build(&spec);
        let sec = &g.section;
        assert_eq!(sec.pts[0], DVec2::ZERO);
        assert_eq!(sec.pts[sec.pts.len() - 1].x, 0.0);
        // Horizontal tangent at the axis: the first chord is nearly flat.
        let d = sec.pts[1] - sec.pts[0];
        assert!(d.y.abs() < 0.05 * d.x, "{d:?}");
        assert!((g.base_thickness - 6.0).abs() < 1e-9);
    }

    #[test]
    fn ring_foot_and_grooves() {
        let mut spec = VesselSpec::test_bowl();
        spec.base = BaseSpec::RingFoot {
            inner_radius_mm: 32.0,
            height_mm: 4.0,
            thickness_mm: 6.0,
        };
        spec.grooves = vec![crate::synth::spec::Groove {
            z_mm: 40.0,
            width_mm: 1.5,
            depth_mm: 0.4,
        }];
        let g = build(&spec);
        let sec = &g.section;
        assert_eq!(sec.pts[0], DVec2::new(0.0, 4.0));
        let fi = g.landmarks.foot_inner.unwrap();
        assert!((sec.pts[fi] - DVec2::new(32.0, 0.0)).length() < 1e-12);
        assert_eq!(sec.pts[sec.pts.len() - 1], DVec2::new(0.0, 10.0));
        // The groove is resolved: several vertices inside its width.
        let sg = g.groove_s[0];
        let n = sec
            .s_outer
            .iter()
            .filter(|s| (**s - sg).abs() < 0.75)
            .count();
        assert!(n >= 5, "{n} vertices in the groove");
    }

    #[test]
    fn impossible_walls_are_errors() {
        let mut spec = VesselSpec::test_bowl();
        spec.thickness = vec![[0.0, 60.0]];
        assert!(build_vessel(&spec, &spec.resolution).is_err());
        spec.thickness = vec![];
        assert!(build_vessel(&spec, &spec.resolution).is_err());
        let mut spec = VesselSpec::test_bowl();
        spec.outer.truncate(1);
        assert!(build_vessel(&spec, &spec.resolution).is_err());
        let mut spec = VesselSpec::test_bowl();
        spec.base = BaseSpec::Round;
        assert!(build_vessel(&spec, &spec.resolution).is_err());
        let mut spec = VesselSpec::test_bowl();
        spec.resolution.edge_mm = 0.0;
        assert!(build_vessel(&spec, &spec.resolution).is_err());
    }
}
