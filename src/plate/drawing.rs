//! The archaeological vessel drawing.
//!
//! # Conventions
//! Orthographic front view in the vessel frame, true to scale (`1:denominator`):
//! - a vertical dash-dot line on the rotational axis;
//! - left of it, the **section** through the axis: the wall cut filled black (the median
//!   profile, mirrored to the left), and beyond it the inner surface of the far half of the
//!   vessel, rendered (everything nearer the viewer than the section plane is cut away);
//! - right of it, the **exterior view** (composite style unless another is chosen);
//! - horizontal lines at the rim and at the base, across the whole diameter;
//! - completed (offset or caliper) parts of the inner wall drawn dashed, their cut filled grey;
//!   reconstructed surface (revolved from a sherd, hole-filled) rendered much brighter.
//!
//! A sherd without reconstruction is drawn as its profile: the section at its true radius left
//! of the axis, with the rim line across the full rim diameter (the usual rim-sherd drawing);
//! its exterior view is a separate figure of the plate.
//!
//! The two rendered halves share one camera whose image columns are aligned so that the axis
//! falls on a pixel boundary; the halves meet there without resampling. The drawing is a
//! [`Page`] in paper millimetres whose raster part is exactly `paper_px_per_mm` pixels per
//! paper millimetre, so a plate at that resolution copies it pixel for pixel.

use glam::DVec3;

use super::page::{Fill, FillRule, ImageItem, Page, PlateError, Stroke, SubPath};
use crate::render::ToneImage;
use crate::render::camera::{Camera, Scale, View};
use crate::render::figure::{RenderCache, RenderParams, render_with_camera};
use crate::render::scene::Scene;

/// Line widths (paper mm) and patterns of the drawing.
pub const AXIS_WIDTH_MM: f64 = 0.18;
/// Dash-dot: a long dash, a gap, a dot, a gap (paper mm).
pub const AXIS_DASH_MM: [f64; 4] = [6.0, 1.2, 0.6, 1.2];
/// Rim and base lines.
pub const RIM_LINE_WIDTH_MM: f64 = 0.2;
/// The section's outline.
pub const SECTION_LINE_WIDTH_MM: f64 = 0.25;
/// Dashes of completed (reconstructed) lines.
pub const COMPLETED_DASH_MM: [f64; 2] = [1.5, 1.0];
/// Grey of the cut where the inner wall is completed.
pub const COMPLETED_GREY: f32 = 0.62;

/// What the drawing shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DrawingKind {
    /// A complete (or nearly complete) vessel: section left, exterior right.
    Vessel,
    /// A sherd: its profile at its true radius, the rim line across the diameter.
    Profile,
    /// A vessel reconstructed from a sherd (reconstructed faces flagged in the scene).
    Reconstructed,
}

/// The section to draw: the median profile, (r, z) mm in the vessel frame.
#[derive(Debug, Clone, Copy)]
pub struct SectionProfile<'a> {
    /// Outer wall, base (or lowest point) → lip.
    pub outer: &'a [[f64; 2]],
    /// Inner wall, lip → floor (or lowest point).
    pub inner: &'a [[f64; 2]],
    /// Per point of `inner`: completed (drawn dashed). Empty = all scanned.
    pub inner_completed: &'a [bool],
    /// Half the measured base diameter (mm), for the base line; `None`: no base line.
    pub base_radius_mm: Option<f64>,
}

/// A finished drawing.
#[derive(Debug, Clone)]
pub struct Drawing {
    /// The drawing, in paper mm from its top-left corner.
    pub page: Page,
    /// Where the axis is (paper mm from the left).
    pub axis_x_mm: f64,
    /// Where the base plane is (paper mm from the top).
    pub base_y_mm: f64,
    /// The scale's denominator.
    pub denominator: f64,
    /// The render parameters used for the exterior half (resolved), when rendered.
    pub rendered: Option<RenderParams>,
}

/// Object view coordinates (u right, v up, mm) → paper mm of the drawing.
#[derive(Debug, Clone, Copy)]
pub struct PaperMap {
    pub u0: f64,
    pub v0: f64,
    pub denominator: f64,
}

impl PaperMap {
    /// Paper position of the object point with view coordinates `(u, v)`.
    pub fn map(&self, u: f64, v: f64) -> [f64; 2] {
        [
            (u - self.u0) / self.denominator,
            (self.v0 - v) / self.denominator,
        ]
    }

    /// The section point `(r, z)` on the left of the axis.
    pub fn left(&self, p: [f64; 2]) -> [f64; 2] {
        self.map(-p[0], p[1])
    }
}

/// The grey image of a tone image (background white or transparent).
pub fn image_item(tone: &ToneImage, x_mm: f64, y_mm: f64, paper_px_per_mm: f64) -> ImageItem {
    let grey = crate::render::output::grey_bytes(tone);
    let alpha: Vec<u8> = tone
        .tone
        .iter()
        .map(|t| if t.is_nan() { 0 } else { 255 })
        .collect();
    ImageItem {
        x_mm,
        y_mm,
        width_mm: tone.width as f64 / paper_px_per_mm,
        height_mm: tone.height as f64 / paper_px_per_mm,
        width_px: tone.width,
        height_px: tone.height,
        grey,
        alpha: Some(alpha),
    }
}

/// The object's px per mm for a drawing at `1:denominator` on paper of `paper_px_per_mm`.
pub fn object_scale(denominator: f64, paper_px_per_mm: f64) -> Scale {
    Scale::PxPerMm(paper_px_per_mm / denominator)
}

/// Draw `scene` (vessel frame) with its `section` at `1:denominator`, the raster parts at
/// `paper_px_per_mm`. `exterior` is the style of the exterior half (its view and scale are
/// set here). `margin_mm` is the blank border around the object (object mm).
pub fn vessel_drawing(
    scene: &Scene,
    section: &SectionProfile,
    kind: DrawingKind,
    exterior: &RenderParams,
    denominator: f64,
    paper_px_per_mm: f64,
    cache: &mut RenderCache,
) -> Result<Drawing, PlateError> {
    if !(denominator > 0.0 && denominator.is_finite()) {
        return Err(geometry("scale", format!("1:{denominator} is not a scale")));
    }
    if !(paper_px_per_mm > 0.0 && paper_px_per_mm.is_finite()) {
        return Err(geometry(
            "resolution",
            format!("{paper_px_per_mm} px per mm is not a resolution"),
        ));
    }
    if section.outer.len() < 2 {
        return Err(geometry(
            "profile",
            "the find has no measured outer profile to draw".into(),
        ));
    }
    let margin = exterior.margin_mm.max(2.0) + 2.0;
    let r_max = section
        .outer
        .iter()
        .chain(section.inner.iter())
        .map(|p| p[0])
        .fold(0.0, f64::max);
    let z_lo = section
        .outer
        .iter()
        .chain(section.inner.iter())
        .map(|p| p[1])
        .fold(f64::INFINITY, f64::min);
    let z_hi = section
        .outer
        .iter()
        .chain(section.inner.iter())
        .map(|p| p[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let mut page;
    let map;
    let mut rendered = None;
    match kind {
        DrawingKind::Vessel | DrawingKind::Reconstructed => {
            let mut params = exterior.clone();
            params.view = View::Front;
            params.scale = object_scale(denominator, paper_px_per_mm);
            params.margin_mm = margin;
            params.clip_front_mm = None;
            // one camera for both halves, symmetric about the axis so that the section
            // (which is the median profile) fits on the left whatever the scan's asymmetry
            let mut pts: Vec<DVec3> = scene.mesh.positions.clone();
            pts.push(DVec3::new(-r_max, 0.0, z_lo));
            pts.push(DVec3::new(r_max, 0.0, z_hi));
            let (lo, hi) = extent_x(&pts);
            let half = lo.abs().max(hi.abs());
            pts.push(DVec3::new(-half, 0.0, z_lo));
            pts.push(DVec3::new(half, 0.0, z_lo));
            let camera = Camera::fit(&pts, View::Front, params.scale.px_per_mm(), margin)
                .map_err(|e| geometry("camera", e.to_string()))?;
            let full = render_with_camera(scene, &params, Some(camera), cache)
                .map_err(|e| geometry("exterior view", e.to_string()))?;
            let mut cut_params = params.clone();
            cut_params.clip_front_mm = Some(0.0);
            let cut = render_with_camera(scene, &cut_params, Some(camera), cache)
                .map_err(|e| geometry("section view", e.to_string()))?;
            // the axis column: u = 0 ↔ x = −u0·p, an integer because u0 is on the grid
            let axis_col = (-camera.u0 * camera.px_per_mm).round().max(0.0) as u32;
            let mut tone = full.image.clone();
            for y in 0..tone.height {
                let row = (y * tone.width) as usize;
                for x in 0..axis_col.min(tone.width) {
                    tone.tone[row + x as usize] = cut.image.tone[row + x as usize];
                }
            }
            map = PaperMap {
                u0: camera.u0,
                v0: camera.v0,
                denominator,
            };
            let w = camera.width as f64 / paper_px_per_mm;
            let h = camera.height as f64 / paper_px_per_mm;
            page = Page::new(w, h);
            page.items.push(super::page::Item::Image(image_item(
                &tone,
                0.0,
                0.0,
                paper_px_per_mm,
            )));
            rendered = Some(full.resolved);
        }
        DrawingKind::Profile => {
            // a box on the pixel grid around the mirrored section and the rim line
            let p = paper_px_per_mm / denominator;
            let u0 = ((-r_max - margin) * p).floor() / p;
            let u1 = ((r_max + margin) * p).ceil() / p;
            let v0 = ((z_hi + margin) * p).ceil() / p;
            let v1 = ((z_lo - margin) * p).floor() / p;
            map = PaperMap {
                u0,
                v0,
                denominator,
            };
            page = Page::new((u1 - u0) / denominator, (v0 - v1) / denominator);
        }
    }
    draw_section(&mut page, &map, section);
    // the axis, dash-dot, a little beyond the vessel
    let over = 4.0 * denominator;
    page.line(
        map.map(0.0, z_lo - over.min(margin)),
        map.map(0.0, z_hi + over.min(margin)),
        Stroke::dashed(AXIS_WIDTH_MM, &AXIS_DASH_MM),
    );
    // rim line across the diameter at the lip
    if let Some(lip) = section.outer.last() {
        let a = map.map(-lip[0], lip[1]);
        let b = map.map(lip[0], lip[1]);
        page.line(a, b, Stroke::solid(RIM_LINE_WIDTH_MM));
    }
    // base line across the base
    if let Some(rb) = section.base_radius_mm
        && rb > 0.0
        && kind != DrawingKind::Profile
    {
        page.line(
            map.map(-rb, 0.0),
            map.map(rb, 0.0),
            Stroke::solid(RIM_LINE_WIDTH_MM),
        );
    }
    let axis = map.map(0.0, 0.0);
    Ok(Drawing {
        page,
        axis_x_mm: axis[0],
        base_y_mm: axis[1],
        denominator,
        rendered,
    })
}

fn extent_x(p: &[DVec3]) -> (f64, f64) {
    p.iter()
        .filter(|q| q.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q.x), hi.max(q.x))
        })
}

fn geometry(what: &str, reason: String) -> PlateError {
    PlateError::Geometry {
        what: what.into(),
        reason,
    }
}

/// The section's closed polygon, (r, z): outer then inner, closed along the axis or the break.
pub fn section_polygon(section: &SectionProfile) -> Vec<[f64; 2]> {
    let mut poly: Vec<[f64; 2]> = Vec::with_capacity(section.outer.len() + section.inner.len());
    for &p in section.outer.iter().chain(section.inner.iter()) {
        if p[0].is_finite() && p[1].is_finite() && poly.last() != Some(&p) {
            poly.push(p);
        }
    }
    poly
}

/// The section on the left of the axis: the cut filled black and outlined, the completed
/// parts of the inner wall filled grey and outlined dashed.
fn draw_section(page: &mut Page, map: &PaperMap, section: &SectionProfile) {
    let poly = section_polygon(section);
    if poly.len() < 3 {
        return;
    }
    let paper: Vec<[f64; 2]> = poly.iter().map(|&p| map.left(p)).collect();
    page.path(
        vec![SubPath::closed(paper.clone())],
        Some(Fill::black()),
        Some(Stroke::solid(SECTION_LINE_WIDTH_MM)),
    );
    // completed runs of the inner wall
    let flags = section.inner_completed;
    if flags.len() != section.inner.len() || !flags.iter().any(|&f| f) {
        return;
    }
    let mut i = 0;
    while i < flags.len() {
        if !flags[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < flags.len() && flags[i] {
            i += 1;
        }
        let end = i - 1;
        // the run, one point further each side so it joins the scanned line
        let a = start.saturating_sub(1);
        let b = (end + 1).min(flags.len() - 1);
        let run: Vec<[f64; 2]> = section.inner[a..=b].to_vec();
        if run.len() < 2 {
            continue;
        }
        // the part of the outer wall opposite the run: from the outer point nearest the run's
        // end back to the one nearest its start
        let nearest = |q: [f64; 2]| {
            let mut best = (f64::INFINITY, 0usize);
            for (k, p) in section.outer.iter().enumerate() {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if d < best.0 {
                    best = (d, k);
                }
            }
            best.1
        };
        let (oa, ob) = (nearest(run[0]), nearest(run[run.len() - 1]));
        let (lo, hi) = (oa.min(ob), oa.max(ob));
        let mut region: Vec<[f64; 2]> = run.clone();
        let outer_part: Vec<[f64; 2]> = if oa >= ob {
            section.outer[lo..=hi].to_vec()
        } else {
            section.outer[lo..=hi].iter().rev().copied().collect()
        };
        region.extend(outer_part);
        let region_paper: Vec<[f64; 2]> = region.iter().map(|&p| map.left(p)).collect();
        page.path(
            vec![SubPath::closed(region_paper)],
            Some(Fill {
                grey: COMPLETED_GREY,
                rule: FillRule::EvenOdd,
            }),
            None,
        );
        // the completed line itself: white under, dashed black over, so it reads on grey
        let line: Vec<[f64; 2]> = run.iter().map(|&p| map.left(p)).collect();
        page.path(
            vec![SubPath::open(line.clone())],
            None,
            Some(Stroke {
                grey: 1.0,
                ..Stroke::solid(SECTION_LINE_WIDTH_MM)
            }),
        );
        page.path(
            vec![SubPath::open(line)],
            None,
            Some(Stroke::dashed(SECTION_LINE_WIDTH_MM, &COMPLETED_DASH_MM)),
        );
    }
}
