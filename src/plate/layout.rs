//! Plates: true-to-scale pages of finds.
//!
//! # A find's plate (A4 portrait)
//! A header (inventory number, site, context, period, object type), the vessel drawing
//! ([`super::drawing`]), the top view, the exterior view of a sherd, the unrolling of a
//! decorated vessel, the measurement table (value, uncertainty, unit, method) and the scale bar
//! with the scale stated, plus a footer with the software version and the provenance hash.
//!
//! The scale is the smallest of [`PlateParams::denominators`] (1:1, then 1:2, then coarser
//! ones for large finds) at which the drawing and the views fit the page; the unrolling,
//! which is 2πr long, is drawn at the plate's scale when it fits the width and otherwise at
//! its own coarser scale, with its own scale bar and caption. Every part is placed on the
//! paper's pixel grid, so a raster plate copies the rendered parts pixel for pixel, and the
//! scale bar spans exactly its stated length: `length / denominator × px_per_mm` pixels (an
//! integer at the default 12 px/mm for the default scales).
//!
//! # Catalogue plates
//! Several finds per page in a grid, one common scale per page (the smallest that fits every
//! cell), each with its inventory number and rim diameter, one scale bar per page.

use serde::{Deserialize, Serialize};

use super::drawing::{self, Drawing, DrawingKind, SectionProfile, image_item};
use super::page::{A4_MM, Anchor, Fill, Item, Page, PlateError, Stroke, SubPath};
use super::text;
use crate::render::ToneImage;
use crate::render::camera::{Camera, View};
use crate::render::figure::{RenderCache, RenderParams, render_with_camera};
use crate::render::scene::Scene;
use crate::vessel::analyze::{Analysis, Quantity, format_measurement, quantity_label};

/// The method recorded with plates.
pub const METHOD: &str = "sherd.plate/1";

/// Everything a plate is made with (recorded with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlateParams {
    /// Paper size (mm), portrait.
    pub paper_mm: [f64; 2],
    /// Blank border of the page (mm).
    pub margin_mm: f64,
    /// Raster resolution on the paper (px per paper mm; 12 = 304.8 dpi). Integral values keep
    /// every default scale bar a whole number of pixels.
    pub px_per_mm: f64,
    /// The scales tried, finest first (1:1, 1:2, ...).
    pub denominators: Vec<f64>,
    /// The style of the exterior half and the views.
    pub exterior: RenderParams,
    /// Draw the top view.
    pub top_view: bool,
    /// Draw the unrolling (when one is offered: decorated finds).
    pub unrolling: bool,
}

impl Default for PlateParams {
    fn default() -> PlateParams {
        PlateParams {
            paper_mm: A4_MM,
            margin_mm: 15.0,
            px_per_mm: 12.0,
            denominators: vec![1.0, 2.0, 3.0, 4.0, 5.0, 10.0],
            exterior: RenderParams::default(),
            top_view: true,
            unrolling: true,
        }
    }
}

impl PlateParams {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), PlateError> {
        let bad = |what: &str, reason: String| {
            Err(PlateError::Geometry {
                what: what.into(),
                reason,
            })
        };
        if !(self.px_per_mm > 0.0 && self.px_per_mm <= 100.0) {
            return bad(
                "px_per_mm",
                format!(
                    "{} px per mm: must be within 0..100 (12 = 305 dpi)",
                    self.px_per_mm
                ),
            );
        }
        let [w, h] = self.paper_mm;
        if !(w > 2.0 * self.margin_mm + 20.0 && h > 2.0 * self.margin_mm + 20.0) {
            return bad(
                "paper",
                format!(
                    "{w} × {h} mm with {} mm margins leaves no room",
                    self.margin_mm
                ),
            );
        }
        if self.denominators.is_empty()
            || self
                .denominators
                .iter()
                .any(|d| !(*d >= 1.0 && d.is_finite()))
        {
            return bad("scale", "the scales must be 1:N with N ≥ 1".into());
        }
        Ok(())
    }
}

/// The catalogue record shown in a plate's header.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FindHeader {
    pub inventory_no: String,
    pub site: String,
    pub context: String,
    pub period: String,
    pub object_type: String,
}

/// An unrolling offered to the layout: its developed size (object mm) and how to draw it at
/// a scale.
pub struct UnrollPart<'a> {
    /// Width and height of the development (object mm).
    pub extent_mm: [f64; 2],
    /// Caption (kind, reference circle, distortion).
    pub caption: String,
    /// Draw it at `px_per_mm` (object) and return the tone image.
    pub draw: Box<dyn FnMut(f64) -> Result<ToneImage, PlateError> + 'a>,
}

/// One find on a plate.
pub struct PlateFind<'a> {
    pub header: FindHeader,
    pub analysis: &'a Analysis,
    /// The find in its vessel frame (for a reconstruction: sherd + revolved part, flagged).
    pub scene: &'a Scene,
    pub section: SectionProfile<'a>,
    pub kind: DrawingKind,
    /// The sherd alone, for its exterior view next to the profile (sherd plates).
    pub sherd_view: Option<&'a Scene>,
    pub unrolling: Option<UnrollPart<'a>>,
    /// Lines printed under the table (completion, reconstruction, warnings).
    pub notes: Vec<String>,
}

/// Where the scale bar is (paper mm) and how long it is (object mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScaleBar {
    pub x_mm: f64,
    /// The top of the bar's full-length base stroke.
    pub y_mm: f64,
    /// Length on the paper (mm).
    pub paper_length_mm: f64,
    /// The length it stands for on the object (mm).
    pub object_length_mm: f64,
    /// Height of the full-length base stroke (mm).
    pub base_height_mm: f64,
    pub denominator: f64,
}

/// What a plate holds, for the caller and the tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlateInfo {
    pub denominator: f64,
    pub scale_bars: Vec<ScaleBar>,
    /// The parts drawn ("drawing", "top view", "exterior", "unrolling 1:3", "table").
    pub parts: Vec<String>,
    /// The render parameters of the exterior views as used.
    pub rendered: Option<RenderParams>,
}

const HEADER_MM: f64 = 16.0;
const GAP_MM: f64 = 8.0;
const CAPTION_MM: f64 = 2.6;
const TABLE_FONT_MM: f64 = 2.6;
const TABLE_ROW_MM: f64 = 3.6;
const FOOTER_MM: f64 = 6.0;
const BAR_BLOCK_MM: f64 = 1.2;
const BAR_BASE_MM: f64 = 0.4;

/// Round up to the paper pixel grid.
fn snap(v: f64, px: f64) -> f64 {
    (v * px).round() / px
}

/// Object-mm sizes of the parts (width, height) before drawing: the drawing box, the top view,
/// the sherd view.
fn drawing_extent(find: &PlateFind, margin: f64) -> [f64; 2] {
    let pts = find.section.outer.iter().chain(find.section.inner.iter());
    let r = pts.clone().map(|p| p[0]).fold(0.0, f64::max);
    let (mut rx, mut z0, mut z1) = (r, f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        z0 = z0.min(p[1]);
        z1 = z1.max(p[1]);
    }
    if find.kind != DrawingKind::Profile {
        for q in &find.scene.mesh.positions {
            rx = rx.max(q.x.abs());
            z0 = z0.min(q.z);
            z1 = z1.max(q.z);
        }
    }
    [2.0 * (rx + margin), z1 - z0 + 2.0 * margin]
}

fn view_extent(scene: &Scene, view: View, margin: f64) -> [f64; 2] {
    let (right, up, _) = view.basis();
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in &scene.mesh.positions {
        let (u, v) = (p.dot(right), p.dot(up));
        lo = [lo[0].min(u), lo[1].min(v)];
        hi = [hi[0].max(u), hi[1].max(v)];
    }
    if !lo[0].is_finite() {
        return [0.0, 0.0];
    }
    [hi[0] - lo[0] + 2.0 * margin, hi[1] - lo[1] + 2.0 * margin]
}

/// A rendered view as a page of its own (paper mm), at `1:d` and paper `px`.
fn view_page(
    scene: &Scene,
    view: View,
    style: &RenderParams,
    d: f64,
    px: f64,
    cache: &mut RenderCache,
) -> Result<(Page, RenderParams), PlateError> {
    let mut p = style.clone();
    p.view = view;
    p.scale = drawing::object_scale(d, px);
    p.clip_front_mm = None;
    let camera = Camera::fit(&scene.mesh.positions, view, px / d, p.margin_mm)
        .map_err(|e| geo("view", e.to_string()))?;
    let fig = render_with_camera(scene, &p, Some(camera), cache)
        .map_err(|e| geo(&format!("{} view", view.name()), e.to_string()))?;
    let img = image_item(&fig.image, 0.0, 0.0, px);
    let mut page = Page::new(img.width_mm, img.height_mm);
    page.items.push(Item::Image(img));
    Ok((page, fig.resolved))
}

fn geo(what: &str, reason: String) -> PlateError {
    PlateError::Geometry {
        what: what.into(),
        reason,
    }
}

fn fmt_denominator(d: f64) -> String {
    if (d - d.round()).abs() < 1e-9 {
        format!("1:{}", d.round() as i64)
    } else {
        format!("1:{d}")
    }
}

/// Draw a scale bar of `object_mm` at `1:d` with its left end at `(x, y)` (paper mm, the top
/// of the blocks): alternating blocks per centimetre (or per 5 or 10 cm on long bars) above a
/// full-length base stroke, labelled at both ends.
pub fn scale_bar(page: &mut Page, x: f64, y: f64, object_mm: f64, d: f64, px: f64) -> ScaleBar {
    let len = object_mm / d;
    let x = snap(x, px);
    let y = snap(y, px);
    let unit = if object_mm <= 100.0 {
        10.0
    } else if object_mm <= 500.0 {
        50.0
    } else {
        100.0
    };
    let n = (object_mm / unit).round().max(1.0) as usize;
    let seg = len / n as f64;
    let mut blocks = Vec::new();
    for i in (0..n).step_by(2) {
        blocks.push(SubPath::rect(x + seg * i as f64, y, seg, BAR_BLOCK_MM));
    }
    page.path(blocks, Some(Fill::black()), None);
    // outline of the white blocks: thin strokes inside the block band
    let base_y = y + BAR_BLOCK_MM;
    page.path(
        vec![SubPath::rect(x, base_y, len, BAR_BASE_MM)],
        Some(Fill::black()),
        None,
    );
    page.path(
        vec![SubPath::open(vec![[x, y + 0.05], [x + len, y + 0.05]])],
        None,
        Some(Stroke::solid(0.1)),
    );
    let label_y = base_y + BAR_BASE_MM + 3.0;
    page.text(x, label_y, CAPTION_MM, "0", Anchor::Middle);
    let label = if object_mm >= 10.0 && (object_mm / 10.0).fract() == 0.0 {
        format!("{} cm", object_mm / 10.0)
    } else {
        format!("{object_mm} mm")
    };
    page.text(x + len, label_y, CAPTION_MM, &label, Anchor::Middle);
    ScaleBar {
        x_mm: x,
        y_mm: base_y,
        paper_length_mm: len,
        object_length_mm: object_mm,
        base_height_mm: BAR_BASE_MM,
        denominator: d,
    }
}

/// [`scale_bar`] with the scale stated beside it (`Scale 1:N` and `what`, if any).
fn labelled_scale_bar(
    page: &mut Page,
    at: [f64; 2],
    object_mm: f64,
    d: f64,
    px: f64,
    what: &str,
) -> ScaleBar {
    let bar = scale_bar(page, at[0], at[1], object_mm, d, px);
    page.text(
        at[0] + bar.paper_length_mm + 12.0,
        at[1] + 2.5,
        3.0,
        &format!("Scale {}{what}", fmt_denominator(d)),
        Anchor::Start,
    );
    bar
}

/// The longest round object length whose bar at `1:d` fits `max_paper_mm`.
fn bar_length(d: f64, max_paper_mm: f64) -> f64 {
    let mut best = 10.0;
    for l in [10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0] {
        if l / d <= max_paper_mm {
            best = l;
        }
    }
    best
}

/// The rows of the measurement table: (quantity, value ± uncertainty unit, method).
pub fn table_rows(analysis: &Analysis) -> Vec<[String; 3]> {
    let mut q: Vec<&Quantity> = analysis.quantities.iter().collect();
    q.sort_by_key(|q| crate::vessel::analyze::quantity_rank(&q.quantity));
    q.iter()
        .map(|q| {
            [
                quantity_label(&q.quantity).to_string(),
                format_measurement(q.value, &q.unit, q.uncertainty),
                q.method.clone(),
            ]
        })
        .collect()
}

fn draw_table(page: &mut Page, x: f64, y: f64, width: f64, rows: &[[String; 3]]) -> f64 {
    let cols = [x, x + 0.32 * width, x + 0.58 * width];
    let mut yy = y + TABLE_ROW_MM;
    page.text(cols[0], yy, TABLE_FONT_MM, "Measurement", Anchor::Start);
    page.text(cols[1], yy, TABLE_FONT_MM, "Value", Anchor::Start);
    page.text(cols[2], yy, TABLE_FONT_MM, "Method", Anchor::Start);
    page.line([x, yy + 1.0], [x + width, yy + 1.0], Stroke::solid(0.15));
    for r in rows {
        yy += TABLE_ROW_MM;
        page.text(cols[0], yy, TABLE_FONT_MM, &r[0], Anchor::Start);
        page.text(cols[1], yy, TABLE_FONT_MM, &r[1], Anchor::Start);
        let mut method = r[2].clone();
        let room = x + width - cols[2];
        while method.chars().count() > 4 && text::advance_mm(&method, TABLE_FONT_MM) > room {
            method.pop();
        }
        page.text(cols[2], yy, TABLE_FONT_MM, &method, Anchor::Start);
    }
    yy + 1.5 - y
}

fn draw_header(page: &mut Page, x: f64, y: f64, width: f64, h: &FindHeader) {
    page.text(x, y + 6.0, 5.0, &h.inventory_no, Anchor::Start);
    let line: Vec<&str> = [
        h.site.as_str(),
        h.context.as_str(),
        h.period.as_str(),
        h.object_type.as_str(),
    ]
    .into_iter()
    .filter(|s| !s.is_empty())
    .collect();
    let mut l = line.join(" · ");
    while l.chars().count() > 4 && text::advance_mm(&l, 3.0) > width {
        l.pop();
    }
    page.text(x, y + 11.5, 3.0, &l, Anchor::Start);
    page.line(
        [x, y + HEADER_MM - 2.0],
        [x + width, y + HEADER_MM - 2.0],
        Stroke::solid(0.2),
    );
}

/// The plate of one find.
pub fn find_plate(
    find: &mut PlateFind,
    params: &PlateParams,
    provenance_hash: &str,
    cache: &mut RenderCache,
) -> Result<(Page, PlateInfo), PlateError> {
    params.validate()?;
    let px = params.px_per_mm;
    let [pw, ph] = params.paper_mm;
    let m = params.margin_mm;
    let cw = pw - 2.0 * m;
    let rows = table_rows(find.analysis);
    let notes_h = (find.notes.len() + 2) as f64 * TABLE_ROW_MM;
    let table_h = (rows.len() + 1) as f64 * TABLE_ROW_MM + 2.0 + notes_h;
    let bar_h = 10.0;
    let avail_h = ph - 2.0 * m - HEADER_MM - FOOTER_MM - table_h - bar_h - GAP_MM;
    let obj_margin = params.exterior.margin_mm.max(2.0) + 2.0;
    let dr = drawing_extent(find, obj_margin);
    let tv = if params.top_view {
        Some(view_extent(
            find.scene,
            View::Top,
            params.exterior.margin_mm,
        ))
    } else {
        None
    };
    let sv = find
        .sherd_view
        .map(|s| view_extent(s, View::Front, params.exterior.margin_mm));
    // the second part beside or below the drawing: the top view, or the sherd's exterior
    let second = sv.or(tv);
    // the finest scale first: at 1:1 and 1:2 the second part (top view, exterior) is left
    // out rather than the drawing made smaller; coarser scales keep it
    let mut attempts: Vec<(f64, bool)> = Vec::new();
    for fine in [true, false] {
        for with_second in [true, false] {
            for &d in &params.denominators {
                if (d <= 2.0) == fine {
                    attempts.push((d, with_second));
                }
            }
        }
    }
    let mut choice = None;
    for &(d, with_second) in &attempts {
        let a = [dr[0] / d, dr[1] / d];
        if !(a[0] <= cw && a[1] <= avail_h) {
            continue;
        }
        let layout = match second.filter(|_| with_second) {
            None => Some(false),
            Some(s) => {
                let b = [s[0] / d, s[1] / d];
                if a[0] + GAP_MM + b[0] <= cw && a[1].max(b[1]) <= avail_h {
                    Some(false) // side by side
                } else if a[0].max(b[0]) <= cw && a[1] + GAP_MM + b[1] <= avail_h {
                    Some(true) // stacked
                } else {
                    None
                }
            }
        };
        if let Some(stacked) = layout {
            choice = Some((d, stacked, with_second || second.is_none()));
            break;
        }
    }
    let Some((d, stacked, show_second)) = choice else {
        let last = params.denominators.last().copied().unwrap_or(1.0);
        return Err(geo(
            "plate",
            format!(
                "the find ({:.0} × {:.0} mm drawn) does not fit the page even at {}",
                dr[0],
                dr[1],
                fmt_denominator(last)
            ),
        ));
    };
    let mut page = Page::new(pw, ph);
    let mut info = PlateInfo {
        denominator: d,
        scale_bars: Vec::new(),
        parts: Vec::new(),
        rendered: None,
    };
    draw_header(&mut page, m, m, cw, &find.header);
    let top = snap(m + HEADER_MM, px);
    let dw: Drawing = drawing::vessel_drawing(
        find.scene,
        &find.section,
        find.kind,
        &params.exterior,
        d,
        px,
        cache,
    )?;
    info.rendered = dw.rendered.clone();
    let x0 = snap(m, px);
    page.place(&dw.page, x0, top);
    info.parts.push("drawing".into());
    let mut bottom = top + dw.page.height_mm;
    let mut right = x0 + dw.page.width_mm;
    // the second part
    if !show_second {
        find.notes.push(format!(
            "The {} is left out to draw the find at {}.",
            if find.sherd_view.is_some() {
                "exterior view"
            } else {
                "top view"
            },
            fmt_denominator(d)
        ));
    }
    let second_page = match (
        find.sherd_view.filter(|_| show_second),
        params.top_view && show_second,
    ) {
        (Some(s), _) => {
            let mut c = RenderCache::new();
            Some((
                view_page(s, View::Front, &params.exterior, d, px, &mut c)?,
                "exterior",
            ))
        }
        (None, true) => Some((
            view_page(find.scene, View::Top, &params.exterior, d, px, cache)?,
            "top view",
        )),
        (None, false) => None,
    };
    if let Some(((sp, _), name)) = &second_page {
        let (sx, sy) = if stacked {
            (x0, snap(bottom + GAP_MM, px))
        } else {
            (snap(right + GAP_MM, px), top)
        };
        page.place(sp, sx, sy);
        page.text(
            sx + sp.width_mm / 2.0,
            sy + sp.height_mm + 3.5,
            CAPTION_MM,
            name,
            Anchor::Middle,
        );
        bottom = bottom.max(sy + sp.height_mm + 4.0);
        right = right.max(sx + sp.width_mm);
        info.parts.push((*name).into());
    }
    let _ = right;
    let mut y = snap(bottom + 2.0, px);
    // scale bar of the plate
    let bl = bar_length(d, 60.0);
    let bar = labelled_scale_bar(&mut page, [x0, y], bl, d, px, "");
    info.scale_bars.push(bar);
    y += bar_h;
    // the unrolling
    if params.unrolling
        && let Some(u) = find.unrolling.as_mut()
    {
        let room_h = ph - m - FOOTER_MM - table_h - y - GAP_MM - bar_h;
        let ud = params
            .denominators
            .iter()
            .copied()
            .filter(|&k| k >= d)
            .find(|&k| u.extent_mm[0] / k <= cw && u.extent_mm[1] / k <= room_h);
        if let Some(ud) = ud {
            let img = (u.draw)(px / ud)?;
            let item = image_item(&img, 0.0, 0.0, px);
            let (iw, ih) = (item.width_mm, item.height_mm);
            let ux = snap(m + (cw - iw).max(0.0) / 2.0, px);
            let uy = snap(y + 2.0, px);
            page.items.push(Item::Image(super::page::ImageItem {
                x_mm: ux,
                y_mm: uy,
                ..item
            }));
            let cap = format!("unrolling, {}: {}", fmt_denominator(ud), u.caption);
            page.text(ux, uy + ih + 3.5, CAPTION_MM, &cap, Anchor::Start);
            y = uy + ih + 5.0;
            if ud != d {
                let ub = labelled_scale_bar(
                    &mut page,
                    [x0, y],
                    bar_length(ud, 60.0),
                    ud,
                    px,
                    " (unrolling)",
                );
                info.scale_bars.push(ub);
                y += bar_h;
            }
            info.parts
                .push(format!("unrolling {}", fmt_denominator(ud)));
        } else {
            find.notes
                .push("unrolling left out: it does not fit the page".into());
        }
    }
    // the table and the notes
    let ty = snap(y + 2.0, px);
    let th = draw_table(&mut page, x0, ty, cw, &rows);
    let mut ny = ty + th + 2.0;
    for n in &find.notes {
        ny += TABLE_ROW_MM;
        page.text(x0, ny, TABLE_FONT_MM, n, Anchor::Start);
    }
    info.parts.push("table".into());
    // footer
    page.text(
        x0,
        ph - m + 2.0,
        2.2,
        &format!(
            "sherd {} · {} · plate {}",
            crate::VERSION,
            METHOD,
            provenance_hash
        ),
        Anchor::Start,
    );
    Ok((page, info))
}

/// The vessel drawing alone on a page of its own size: the drawing, its inventory number and
/// the scale bar with the scale stated (at `denominator`, or the finest of the plate's scales
/// at which it fits the paper).
pub fn drawing_page(
    find: &PlateFind,
    params: &PlateParams,
    cache: &mut RenderCache,
) -> Result<(Page, PlateInfo), PlateError> {
    params.validate()?;
    let px = params.px_per_mm;
    let [pw, ph] = params.paper_mm;
    let obj_margin = params.exterior.margin_mm.max(2.0) + 2.0;
    let dr = drawing_extent(find, obj_margin);
    let d = params
        .denominators
        .iter()
        .copied()
        .find(|&d| dr[0] / d <= pw - 10.0 && dr[1] / d <= ph - 30.0)
        .ok_or_else(|| {
            geo(
                "drawing",
                "the find does not fit the paper at any scale".into(),
            )
        })?;
    let dw = drawing::vessel_drawing(
        find.scene,
        &find.section,
        find.kind,
        &params.exterior,
        d,
        px,
        cache,
    )?;
    let pad = 5.0;
    let bl = bar_length(d, (dw.page.width_mm - 2.0).max(12.0));
    let w = snap(
        (dw.page.width_mm + 2.0 * pad).max(bl / d + 2.0 * pad + 30.0),
        px,
    )
    .ceil();
    let h = (dw.page.height_mm + 2.0 * pad + 22.0).ceil();
    let mut page = Page::new(w, h);
    page.text(
        pad,
        pad + 4.0,
        3.5,
        &find.header.inventory_no,
        Anchor::Start,
    );
    let top = snap(pad + 7.0, px);
    page.place(&dw.page, snap(pad, px), top);
    let by = top + dw.page.height_mm + 3.0;
    let bar = labelled_scale_bar(&mut page, [pad, by], bl, d, px, "");
    let info = PlateInfo {
        denominator: d,
        scale_bars: vec![bar],
        parts: vec!["drawing".into()],
        rendered: dw.rendered,
    };
    Ok((page, info))
}

/// Catalogue plates: `finds` in a grid of `per_page` cells per page, one scale per page.
pub fn catalogue_plates(
    finds: &mut [PlateFind],
    per_page: usize,
    params: &PlateParams,
) -> Result<Vec<(Page, PlateInfo)>, PlateError> {
    params.validate()?;
    if per_page == 0 {
        return Err(geo("per_page", "at least one find per page".into()));
    }
    let px = params.px_per_mm;
    let [pw, ph] = params.paper_mm;
    let m = params.margin_mm;
    let cols = (per_page as f64).sqrt().ceil() as usize;
    let rows = per_page.div_ceil(cols);
    let cw = (pw - 2.0 * m - (cols - 1) as f64 * GAP_MM) / cols as f64;
    let ch = (ph - 2.0 * m - 14.0 - (rows - 1) as f64 * GAP_MM) / rows as f64 - 8.0;
    let mut pages = Vec::new();
    let n_pages = finds.len().div_ceil(per_page);
    for (pi, chunk) in finds.chunks_mut(per_page).enumerate() {
        let obj_margin = params.exterior.margin_mm.max(2.0) + 2.0;
        let d = params
            .denominators
            .iter()
            .copied()
            .find(|&d| {
                chunk.iter().all(|f| {
                    let e = drawing_extent(f, obj_margin);
                    e[0] / d <= cw && e[1] / d <= ch
                })
            })
            .ok_or_else(|| {
                geo(
                    "plate",
                    "a find does not fit its cell even at the coarsest scale: use fewer finds per page"
                        .into(),
                )
            })?;
        let mut page = Page::new(pw, ph);
        let mut info = PlateInfo {
            denominator: d,
            scale_bars: Vec::new(),
            parts: Vec::new(),
            rendered: None,
        };
        for (k, f) in chunk.iter_mut().enumerate() {
            let (r, c) = (k / cols, k % cols);
            let cx = m + c as f64 * (cw + GAP_MM);
            let cy = m + r as f64 * (ch + 8.0 + GAP_MM);
            let mut cache = RenderCache::new();
            let dw = drawing::vessel_drawing(
                f.scene,
                &f.section,
                f.kind,
                &params.exterior,
                d,
                px,
                &mut cache,
            )?;
            let x = snap(cx + (cw - dw.page.width_mm).max(0.0) / 2.0, px);
            let y = snap(cy + (ch - dw.page.height_mm).max(0.0), px);
            page.place(&dw.page, x, y);
            let mut label = f.header.inventory_no.clone();
            if let Some(rim) = f.analysis.measurements.rim_diameter_mm {
                label.push_str(&format!("  rim Ø {rim:.0} mm"));
            }
            page.text(cx + cw / 2.0, cy + ch + 5.0, 3.0, &label, Anchor::Middle);
            info.parts.push(f.header.inventory_no.clone());
            if info.rendered.is_none() {
                info.rendered = dw.rendered.clone();
            }
        }
        let by = ph - m - 10.0;
        let bar = labelled_scale_bar(&mut page, [m, by], bar_length(d, 60.0), d, px, "");
        page.text(
            pw - m,
            by + 2.5,
            2.6,
            &format!("plate {} of {n_pages} · sherd {}", pi + 1, crate::VERSION),
            Anchor::End,
        );
        info.scale_bars.push(bar);
        pages.push((page, info));
    }
    Ok(pages)
}
