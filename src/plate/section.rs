//! Cross sections of any find through given planes, drawn true to scale.
//!
//! # Method
//! The exact plane sections of [`crate::vessel::section`] (edge-keyed chaining, closed loops
//! on closed meshes) through a plane given by a point and a normal in the scan's coordinates
//! (mm), and optionally through `count` parallel planes `step_mm` apart along the normal.
//! Each section is drawn in the plane's own 2D coordinates: its vertical is the scan's up
//! direction projected into the plane (or, when the plane is horizontal, the scan's y), its
//! horizontal completes a right-handed frame seen from the positive side of the normal.
//! Closed loops are filled black with the even-odd rule (so a hollow object shows its wall
//! as a ring) and outlined; open chains (open scans) are drawn as lines. The sections are
//! laid out left to right, each labelled with its offset along the normal.

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use super::page::{Anchor, Fill, FillRule, Page, PlateError, Stroke, SubPath};
use crate::mesh::Mesh;
use crate::vessel::section::{Plane, SectionIndex};

/// The method recorded with sections.
pub const METHOD: &str = "sherd.section/1";

/// A series of parallel section planes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SectionParams {
    /// A point of the first plane (scan coordinates, mm).
    pub point_mm: [f64; 3],
    /// The planes' normal (scan coordinates; normalised).
    pub normal: [f64; 3],
    /// Number of parallel planes (≥ 1).
    pub count: usize,
    /// Distance between the planes along the normal (mm).
    pub step_mm: f64,
    /// The scan's up direction (for the drawing's vertical).
    pub up: [f64; 3],
    /// Drawn at `1:denominator`.
    pub denominator: f64,
    /// Outline width (paper mm).
    pub line_mm: f64,
}

/// Parse `X,Y,Z,NX,NY,NZ` (mm and a direction).
pub fn parse_plane(s: &str) -> Result<([f64; 3], [f64; 3]), PlateError> {
    let bad = |reason: String| PlateError::Geometry {
        what: format!("--plane {s}"),
        reason,
    };
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    if v.len() != 6 {
        return Err(bad(format!(
            "expected six numbers X,Y,Z,NX,NY,NZ (a point in mm and a normal), found {}",
            v.len()
        )));
    }
    let mut n = [0.0; 6];
    for (i, t) in v.iter().enumerate() {
        n[i] = t
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| bad(format!("`{t}` is not a number")))?;
    }
    if n[3] == 0.0 && n[4] == 0.0 && n[5] == 0.0 {
        return Err(bad("the normal NX,NY,NZ must not be zero".into()));
    }
    Ok(([n[0], n[1], n[2]], [n[3], n[4], n[5]]))
}

/// One drawn section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SectionSummary {
    /// Offset of the plane from the first one along the normal (mm).
    pub offset_mm: f64,
    pub loops: usize,
    pub open_chains: usize,
    /// Enclosed area of the loops (even-odd, mm²).
    pub area_mm2: f64,
    /// Width and height of the section in its plane (mm).
    pub extent_mm: [f64; 2],
}

/// One section ready to draw: its chains in the plane (closed or not), its bounding box
/// `[u0, v0, u1, v1]` and its summary.
type Drawn = (Vec<(Vec<DVec2>, bool)>, [f64; 4], SectionSummary);

/// The in-plane 2D frame: (origin, horizontal, vertical).
fn plane_frame(point: DVec3, normal: DVec3, up: DVec3) -> (DVec3, DVec3, DVec3) {
    let mut v = up - normal * up.dot(normal);
    if v.length() < 1e-6 {
        let alt = if normal.y.abs() < 0.9 {
            DVec3::Y
        } else {
            DVec3::X
        };
        v = alt - normal * alt.dot(normal);
    }
    let v = v.normalize();
    // seen from the positive side (the normal towards the viewer): right = v × n
    let h = v.cross(normal).normalize();
    (point, h, v)
}

/// Signed area of a closed 2D polygon (mm²).
fn area(p: &[DVec2]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>() * 0.5
}

/// Draw the sections of `mesh` (scan coordinates, mm): the page (paper mm) and a summary per
/// plane. A plane that misses the mesh is an error naming it.
pub fn section_drawing(
    mesh: &Mesh,
    params: &SectionParams,
) -> Result<(Page, Vec<SectionSummary>), PlateError> {
    let geo = |reason: String| PlateError::Geometry {
        what: "section".into(),
        reason,
    };
    let d = params.denominator;
    if !(d > 0.0 && d.is_finite()) {
        return Err(geo(format!("1:{d} is not a scale")));
    }
    if params.count == 0 || params.count > 200 {
        return Err(geo(format!(
            "{} planes: give between 1 and 200",
            params.count
        )));
    }
    if params.count > 1 && !(params.step_mm > 0.0 && params.step_mm.is_finite()) {
        return Err(geo(format!(
            "the step between planes must be a positive length in mm, not {}",
            params.step_mm
        )));
    }
    let point = DVec3::from_array(params.point_mm);
    let normal = DVec3::from_array(params.normal)
        .try_normalize()
        .ok_or_else(|| geo("the plane's normal is zero".into()))?;
    let index = SectionIndex::new(mesh);
    let planes: Vec<Plane> = (0..params.count)
        .filter_map(|k| Plane::new(point + normal * (k as f64 * params.step_mm), normal))
        .collect();
    let sections = index.sections(&planes);
    let up = DVec3::from_array(params.up);
    let mut drawn: Vec<Drawn> = Vec::new();
    for (k, (plane, sec)) in planes.iter().zip(sections.iter()).enumerate() {
        let (o, h, v) = plane_frame(plane.point, normal, up);
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut chains = Vec::new();
        let (mut loops, mut open, mut a) = (0, 0, 0.0);
        for pl in &sec.polylines {
            let pts: Vec<DVec2> = pl
                .points
                .iter()
                .map(|p| DVec2::new((*p - o).dot(h), (*p - o).dot(v)))
                .collect();
            for q in &pts {
                lo = [lo[0].min(q.x), lo[1].min(q.y)];
                hi = [hi[0].max(q.x), hi[1].max(q.y)];
            }
            if pl.closed {
                loops += 1;
                a += area(&pts);
            } else {
                open += 1;
            }
            chains.push((pts, pl.closed));
        }
        let offset = k as f64 * params.step_mm;
        if chains.is_empty() {
            return Err(geo(format!(
                "the plane through ({:.1}, {:.1}, {:.1}) mm with normal ({:.3}, {:.3}, {:.3}) at offset {offset} mm does not cut the find",
                plane.point.x, plane.point.y, plane.point.z, normal.x, normal.y, normal.z
            )));
        }
        drawn.push((
            chains,
            [lo[0], lo[1], hi[0], hi[1]],
            SectionSummary {
                offset_mm: offset,
                loops,
                open_chains: open,
                area_mm2: a.abs(),
                extent_mm: [hi[0] - lo[0], hi[1] - lo[1]],
            },
        ));
    }
    // layout: left to right, 10 mm (paper) apart, bottoms aligned, labels below
    let pad = 10.0;
    let label_h = 8.0;
    let height = drawn
        .iter()
        .map(|(_, b, _)| (b[3] - b[1]) / d)
        .fold(0.0, f64::max);
    let width: f64 = drawn.iter().map(|(_, b, _)| (b[2] - b[0]) / d).sum::<f64>()
        + pad * (drawn.len() + 1) as f64;
    let mut page = Page::new(width.ceil(), (height + 2.0 * pad + label_h).ceil());
    let mut x = pad;
    let mut summaries = Vec::new();
    for (chains, b, s) in drawn {
        let to_paper = |q: DVec2| [x + (q.x - b[0]) / d, pad + height - (q.y - b[1]) / d];
        let closed: Vec<SubPath> = chains
            .iter()
            .filter(|(_, c)| *c)
            .map(|(p, _)| SubPath::closed(p.iter().map(|&q| to_paper(q)).collect()))
            .collect();
        if !closed.is_empty() {
            page.path(
                closed,
                Some(Fill {
                    grey: 0.0,
                    rule: FillRule::EvenOdd,
                }),
                Some(Stroke::solid(params.line_mm)),
            );
        }
        let open: Vec<SubPath> = chains
            .iter()
            .filter(|(_, c)| !*c)
            .map(|(p, _)| SubPath::open(p.iter().map(|&q| to_paper(q)).collect()))
            .collect();
        if !open.is_empty() {
            page.path(open, None, Some(Stroke::solid(params.line_mm)));
        }
        let w = (b[2] - b[0]) / d;
        page.text(
            x + w / 2.0,
            pad + height + 6.0,
            2.8,
            &format!("{:+.1} mm", s.offset_mm),
            Anchor::Middle,
        );
        x += w + pad;
        summaries.push(s);
    }
    Ok((page, summaries))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::icosphere;

    #[test]
    fn parse_plane_accepts_six_numbers_and_names_the_problem() {
        assert_eq!(
            parse_plane("0, 0, 10, 0, 0, 1").unwrap(),
            ([0.0, 0.0, 10.0], [0.0, 0.0, 1.0])
        );
        let e = parse_plane("0,0,10,0,0").unwrap_err().to_string();
        assert!(e.contains("six numbers"), "{e}");
        let e = parse_plane("0,0,x,0,0,1").unwrap_err().to_string();
        assert!(e.contains("`x`"), "{e}");
        let e = parse_plane("0,0,0,0,0,0").unwrap_err().to_string();
        assert!(e.contains("zero"), "{e}");
    }

    #[test]
    fn sections_of_a_sphere_have_the_analytic_areas() {
        let r = 30.0;
        let mesh = icosphere(r, 5);
        let params = SectionParams {
            point_mm: [0.0, 0.0, 0.0],
            normal: [0.0, 0.0, 1.0],
            count: 3,
            step_mm: 10.0,
            up: [0.0, 0.0, 1.0],
            denominator: 1.0,
            line_mm: 0.25,
        };
        let (page, s) = section_drawing(&mesh, &params).unwrap();
        assert_eq!(s.len(), 3);
        for q in &s {
            let rr: f64 = r * r - q.offset_mm * q.offset_mm;
            let exact = std::f64::consts::PI * rr;
            // the inscribed polygon loses at most a few per mille at this tessellation
            assert!(
                q.area_mm2 < exact && q.area_mm2 > 0.99 * exact,
                "{} vs {exact}",
                q.area_mm2
            );
            assert_eq!(q.loops, 1);
        }
        assert!(page.width_mm > 2.0 * r * 3.0);
        // a plane beyond the sphere is an error naming the offset
        let far = SectionParams {
            count: 3,
            step_mm: 20.0,
            ..params
        };
        let e = section_drawing(&mesh, &far).unwrap_err().to_string();
        assert!(e.contains("offset 40 mm"), "{e}");
    }
}
