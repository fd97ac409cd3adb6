//! The raster backend: an anti-aliased rasterizer for pages and the PNG writer.
//!
//! # Method
//!
//! A page is drawn onto a white 8-bit grey canvas of `round(width_mm × px_per_mm)` ×
//! `round(height_mm × px_per_mm)` pixels, item after item. Every fill, stroke and text item
//! becomes a set of polygon edges in pixel coordinates and is filled with exact-area
//! coverage:
//!
//! * Each polygon's edges are grouped into y-monotone chains (consecutive edges running the
//!   same way up or down). In a horizontal strip of a pixel row, the chains crossing it are
//!   sorted by their x at mid-height and swept left to right with the winding number; a
//!   chain where the fill rule's inside/outside state changes gets the sign +1 (entering)
//!   or −1 (leaving), chains inside the fill (winding 1 → 2, say) get 0. The edge pieces of
//!   the signed chains then add the exact area to their right, cell by cell, to a row
//!   accumulator (as font rasterizers do), and a prefix sum gives each pixel's covered
//!   area. Because the signs come from the fill rule, both non-zero and even-odd are exact,
//!   and overlapping parts of a stroke do not darken twice.
//! * A row whose chains all span its full height and do not cross is one strip (exact).
//!   Otherwise the row is cut into [`STRIPS`] equal strips, and a strip in which chains
//!   begin or end (at a polygon's turning vertices) is cut further at those heights, so
//!   that every chain swept spans its whole (sub-)strip: a winding change then holds at
//!   every height of the sweep, and each entering chain is matched by a leaving one of the
//!   same height. The only approximation is where edges cross inside a strip.
//! * Coverage `a` composites `dst = round(dst·(1 − a) + grey·a)` (half up); coverage within
//!   1e-9 of 0 or 1 is taken as 0 or 1, which rounds to the same value, so the inside of a
//!   fill is a plain copy of its grey.
//!
//! Strokes become fill polygons (a quad per segment, round/miter/bevel joins, butt/round/
//! square caps, dashes carried along the polyline), all oriented the same way and filled
//! with the non-zero rule in one pass per stroke. Images are copied exactly when their
//! rectangle falls on pixel boundaries at one page pixel per image pixel, and otherwise
//! resampled with an exact area-average (box) filter of the image's square pixels, alpha
//! (premultiplied) included.
//!
//! The canvas is drawn in bands of rows in parallel (rayon); every pixel is computed from
//! the same data in the same order whatever the band or thread, so the bytes are identical
//! for any thread count.

use std::borrow::Cow;

use png::{BitDepth, ColorType, PixelDimensions, Unit};
use rayon::prelude::*;

use super::page::{
    FillRule, ImageItem, Item, LineCap, LineJoin, Page, PathItem, PlateError, Stroke, SubPath,
    TextItem,
};
use super::text;

/// The largest raster side, in pixels.
pub const MAX_SIDE_PX: u32 = 30_000;

/// Equal strips per pixel row when a row has many vertices or crossings.
pub const STRIPS: usize = 4;

/// Rows per parallel band.
const BAND_ROWS: usize = 32;

/// Miter joins longer than this many stroke widths become bevels (as in SVG and PDF).
pub const MITER_LIMIT: f64 = 4.0;

/// The flattening tolerance for round joins and caps, mm on the paper (also never coarser
/// than 0.1 px).
pub const ROUND_TOLERANCE_MM: f64 = 0.005;

/// A grey raster: `width × height` pixels, row-major from the top-left, 0 black … 255
/// white.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Raster {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width × height` grey values, row-major from the top-left pixel.
    pub grey: Vec<u8>,
}

/// `v` (a grey level 0 … 255) rounded half up to the nearest integer and clamped, without
/// a library call.
#[inline]
fn round_u8(v: f64) -> u8 {
    (v + 0.5).clamp(0.0, 255.0) as u8
}

/// A grey level (0 black … 1 white) as an 8-bit value (rounded, clamped).
pub(crate) fn grey_u8(g: f32) -> u8 {
    (f64::from(g).clamp(0.0, 1.0) * 255.0).round() as u8
}

fn bad(what: &str, reason: String) -> PlateError {
    PlateError::Geometry {
        what: what.to_string(),
        reason,
    }
}

fn finite2(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Checks that a page can be drawn: positive finite size, finite coordinates, grey levels
/// that are numbers, stroke widths and dashes finite and not negative, image buffers of the
/// declared size, finite non-negative text sizes. Shared by all backends.
pub(crate) fn validate_page(page: &Page) -> Result<(), PlateError> {
    if !(page.width_mm.is_finite()
        && page.height_mm.is_finite()
        && page.width_mm > 0.0
        && page.height_mm > 0.0)
    {
        return Err(PlateError::Page(format!(
            "the page size {} × {} mm is not usable",
            page.width_mm, page.height_mm
        )));
    }
    for (k, item) in page.items.iter().enumerate() {
        match item {
            Item::Path(p) => {
                if p.subpaths.iter().any(|s| !s.points.iter().all(finite2)) {
                    return Err(bad(
                        &format!("path {k}"),
                        "a point is not finite".to_string(),
                    ));
                }
                if p.fill.is_some_and(|f| f.grey.is_nan()) {
                    return Err(bad(&format!("path {k}"), "fill grey is NaN".to_string()));
                }
                if let Some(s) = &p.stroke {
                    if !(s.width_mm.is_finite() && s.width_mm >= 0.0) || s.grey.is_nan() {
                        return Err(bad(
                            &format!("path {k}"),
                            format!("stroke width {} mm / grey {}", s.width_mm, s.grey),
                        ));
                    }
                    if s.dash_mm.iter().any(|d| !(d.is_finite() && *d >= 0.0)) {
                        return Err(bad(
                            &format!("path {k}"),
                            format!("dash pattern {:?} mm", s.dash_mm),
                        ));
                    }
                }
            }
            Item::Image(i) => {
                let n = i.width_px as usize * i.height_px as usize;
                if ![i.x_mm, i.y_mm, i.width_mm, i.height_mm]
                    .iter()
                    .all(|v| v.is_finite())
                {
                    return Err(bad(
                        &format!("image {k}"),
                        "its rectangle is not finite".to_string(),
                    ));
                }
                if i.grey.len() != n || i.alpha.as_ref().is_some_and(|a| a.len() != n) {
                    return Err(bad(
                        &format!("image {k}"),
                        format!(
                            "{} × {} px needs {n} values, has {} grey / {:?} alpha",
                            i.width_px,
                            i.height_px,
                            i.grey.len(),
                            i.alpha.as_ref().map(Vec::len)
                        ),
                    ));
                }
            }
            Item::Text(t) => {
                if !(t.x_mm.is_finite() && t.y_mm.is_finite() && t.size_mm.is_finite())
                    || t.size_mm < 0.0
                    || t.grey.is_nan()
                {
                    return Err(bad(
                        &format!("text {k} {:?}", t.text),
                        format!(
                            "position, size {} mm or grey {} not usable",
                            t.size_mm, t.grey
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Edges and fills
// ---------------------------------------------------------------------------------------

/// A non-horizontal polygon edge in pixels, stored top to bottom (`y0 < y1`); `dir` is +1
/// if the polygon runs downwards along it, −1 if upwards. `chain` numbers the y-monotone
/// chain of its polygon it belongs to (consecutive edges running the same way).
#[derive(Debug, Clone, Copy)]
struct Seg {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    dir: i32,
    chain: u32,
}

impl Seg {
    fn x_at(&self, y: f64) -> f64 {
        if y <= self.y0 {
            self.x0
        } else if y >= self.y1 {
            self.x1
        } else {
            self.x0 + (y - self.y0) * (self.x1 - self.x0) / (self.y1 - self.y0)
        }
    }
}

/// Collects polygon edges (pixels), numbering their monotone chains.
#[derive(Default)]
struct Edges {
    segs: Vec<Seg>,
    chains: u32,
    /// Scratch polygon for [`Edges::oriented`].
    tmp: Vec<[f64; 2]>,
}

impl Edges {
    /// The closed polygon through the points `at(0) .. at(n − 1)`.
    fn closed_by(&mut self, n: usize, at: impl Fn(usize) -> [f64; 2]) {
        if n < 2 {
            return;
        }
        let start = self.segs.len();
        let first_chain = self.chains;
        let mut dir = 0;
        for i in 0..n {
            let (a, b) = (at(i), at((i + 1) % n));
            let d = if a[1] < b[1] {
                1
            } else if a[1] > b[1] {
                -1
            } else {
                continue;
            };
            if d != dir {
                dir = d;
                self.chains += 1;
            }
            let chain = self.chains - 1;
            let (p, q) = if d > 0 { (a, b) } else { (b, a) };
            self.segs.push(Seg {
                x0: p[0],
                y0: p[1],
                x1: q[0],
                y1: q[1],
                dir: d,
                chain,
            });
        }
        // The chain through the start point: the last chain continues the first.
        if self.chains > first_chain + 1 && self.segs[start].dir == dir {
            let last = self.chains - 1;
            for s in self.segs[start..].iter_mut().rev() {
                if s.chain != last {
                    break;
                }
                s.chain = first_chain;
            }
        }
    }

    /// The closed polygon through `pts`, as given.
    fn polygon(&mut self, pts: &[[f64; 2]]) {
        self.closed_by(pts.len(), |i| pts[i]);
    }

    /// The closed polygon in `self.tmp`, reversed if needed so that its signed area is
    /// positive (all stroke pieces turn the same way, so their union is non-zero inside).
    fn oriented(&mut self) {
        let pts = std::mem::take(&mut self.tmp);
        let n = pts.len();
        if n >= 3 {
            let mut a = 0.0;
            for i in 0..n {
                let (p, q) = (pts[i], pts[(i + 1) % n]);
                a += p[0] * q[1] - q[0] * p[1];
            }
            if a > 0.0 {
                self.polygon(&pts);
            } else if a < 0.0 {
                self.closed_by(n, |i| pts[n - 1 - i]);
            }
        }
        self.tmp = pts;
        self.tmp.clear();
    }
}

/// A polygon fill on the canvas: edges sorted by top y, its pixel bounding box (clipped to
/// the canvas), rule and grey.
struct FillJob {
    segs: Vec<Seg>,
    /// The first band of rows with edges, and the edges of each band from there.
    first_band: usize,
    bands: Vec<Vec<u32>>,
    rule: FillRule,
    grey: f64,
    col0: usize,
    col1: usize,
    row0: usize,
    row1: usize,
}

impl FillJob {
    fn new(mut edges: Edges, rule: FillRule, grey: f64, w: usize, h: usize) -> Option<FillJob> {
        if edges.segs.is_empty() {
            return None;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for s in &edges.segs {
            x0 = x0.min(s.x0.min(s.x1));
            x1 = x1.max(s.x0.max(s.x1));
            y0 = y0.min(s.y0);
            y1 = y1.max(s.y1);
        }
        let col0 = x0.floor().clamp(0.0, w as f64) as usize;
        let col1 = x1.ceil().clamp(0.0, w as f64) as usize;
        let row0 = y0.floor().clamp(0.0, h as f64) as usize;
        let row1 = y1.ceil().clamp(0.0, h as f64) as usize;
        // Shapes entirely left of the canvas still cover nothing: winding sums to zero in
        // every row, so only the bounding box test matters.
        if col0 >= col1 || row0 >= row1 {
            return None;
        }
        edges.segs.sort_by(|a, b| a.y0.total_cmp(&b.y0));
        // The edges of each band of rows, in the same (top y) order.
        let first_band = row0 / BAND_ROWS;
        let mut bands = vec![Vec::new(); (row1 - 1) / BAND_ROWS + 1 - first_band];
        for (k, s) in edges.segs.iter().enumerate() {
            let ra = (s.y0.floor().max(0.0) as usize).max(row0);
            let rb = ((s.y1.ceil() as usize).saturating_sub(1)).min(row1 - 1);
            if ra > rb {
                continue;
            }
            for band in &mut bands[ra / BAND_ROWS - first_band..=rb / BAND_ROWS - first_band] {
                band.push(k as u32);
            }
        }
        Some(FillJob {
            segs: edges.segs,
            first_band,
            bands,
            rule,
            grey,
            col0,
            col1,
            row0,
            row1,
        })
    }

    fn inside(&self, w: i32) -> bool {
        match self.rule {
            FillRule::NonZero => w != 0,
            FillRule::EvenOdd => w & 1 != 0,
        }
    }

    /// Draws the rows `r0 .. r0 + band.len() / width` of the canvas held in `band`.
    fn draw(&self, band: &mut [u8], r0: usize, width: usize, sc: &mut Scratch) {
        let nrows = band.len() / width;
        let ra = r0.max(self.row0);
        let rb = (r0 + nrows).min(self.row1);
        if ra >= rb {
            return;
        }
        let Some(list) = (r0 / BAND_ROWS)
            .checked_sub(self.first_band)
            .and_then(|b| self.bands.get(b))
        else {
            return;
        };
        if list.is_empty() {
            return;
        }
        let wp = self.col1 - self.col0;
        sc.acc.clear();
        sc.acc.resize(wp + 2, 0.0);
        sc.row.clear();
        let mut next = 0;
        for r in ra..rb {
            let yr = r as f64;
            // The active edges of the row: drop those ending above, add those starting.
            sc.row.retain(|&k| self.segs[k as usize].y1 > yr);
            while next < list.len() && self.segs[list[next] as usize].y0 < yr + 1.0 {
                if self.segs[list[next] as usize].y1 > yr {
                    sc.row.push(list[next]);
                }
                next += 1;
            }
            if sc.row.is_empty() {
                continue;
            }
            self.accumulate_row(yr, sc);
            let row = &mut band[(r - r0) * width + self.col0..(r - r0) * width + self.col1];
            self.composite_row(row, sc);
        }
    }

    /// Turns the accumulated row into coverage and composites it: between the touched
    /// cells the coverage is constant, so those spans are filled (or skipped) at once.
    /// Coverage within 1e-9 of 0 or 1 is taken as 0 or 1, which gives the same rounded
    /// value as blending.
    fn composite_row(&self, row: &mut [u8], sc: &mut Scratch) {
        sc.touched.sort_unstable();
        sc.touched.dedup();
        let g8 = self.grey as u8;
        let blend = |px: &mut u8, a: f64| {
            if a >= 1.0 - 1e-9 {
                *px = g8;
            } else if a > 1e-9 {
                let d = f64::from(*px);
                *px = round_u8(d + (self.grey - d) * a);
            }
        };
        let span = |row: &mut [u8], a: f64| {
            if a >= 1.0 - 1e-9 {
                row.fill(g8);
            } else if a > 1e-9 {
                row.iter_mut().for_each(|px| blend(px, a));
            }
        };
        let wp = row.len();
        let mut s = 0.0f64;
        let mut next = 0;
        for &t in &sc.touched {
            let t = t as usize;
            if t < wp {
                span(&mut row[next..t], s.clamp(0.0, 1.0));
                s += sc.acc[t];
                blend(&mut row[t], s.clamp(0.0, 1.0));
                next = t + 1;
            }
            sc.acc[t] = 0.0;
        }
        if next < wp {
            span(&mut row[next..], s.clamp(0.0, 1.0));
        }
        sc.touched.clear();
    }

    /// Adds row `yr`'s coverage to `sc.acc` (relative to `col0`), noting the cells
    /// written in `sc.touched`.
    fn accumulate_row(&self, yr: f64, sc: &mut Scratch) {
        // One strip if every chain spans the row and none cross (exact).
        self.chains_in(yr, yr + 1.0, sc);
        let full = sc
            .chains
            .iter()
            .all(|c| c.top <= yr && c.bottom >= yr + 1.0)
            && sc
                .chains
                .windows(2)
                .all(|w| w[0].x_top <= w[1].x_top && w[0].x_bottom <= w[1].x_bottom);
        if full {
            self.sweep(&sc.chains, &sc.pieces, &mut sc.acc, &mut sc.touched, 0);
            return;
        }
        let h = 1.0 / STRIPS as f64;
        for k in 0..STRIPS {
            let ys = yr + k as f64 * h;
            let ye = ys + h;
            self.chains_in(ys, ye, sc);
            if sc.chains.iter().all(|c| c.top <= ys && c.bottom >= ye) {
                self.sweep(&sc.chains, &sc.pieces, &mut sc.acc, &mut sc.touched, 0);
            } else {
                self.sweep_split(ys, ye, sc);
            }
        }
    }

    /// Sweeps a strip `ys .. ye` in which some chains begin or end (at a turning vertex of
    /// their polygon). The winding number a chain changes holds only over the chain's own
    /// height, so such a strip cannot be swept as one: a chain ending inside it would change
    /// the inside/outside state (and so the signs of the chains to its right) also at the
    /// heights it does not reach, and an entering chain and the leaving chain matched with
    /// it would then have different heights, leaving a sliver of area to the right of both
    /// across the whole row. So the strip is cut at the chain ends inside it, and each
    /// sub-strip, in which every chain spans the full height, is swept on its own.
    fn sweep_split(&self, ys: f64, ye: f64, sc: &mut Scratch) {
        sc.cuts.clear();
        sc.cuts.push(ys);
        sc.cuts.push(ye);
        for c in &sc.chains {
            for y in [c.top, c.bottom] {
                if y > ys && y < ye {
                    sc.cuts.push(y);
                }
            }
        }
        sc.cuts.sort_unstable_by(f64::total_cmp);
        sc.cuts.dedup();
        for q in 0..sc.cuts.len() - 1 {
            let (a, b) = (sc.cuts[q], sc.cuts[q + 1]);
            sc.sub_pieces.clear();
            for p in &sc.pieces {
                if p.ya < b && p.yb > a {
                    let ya = p.ya.max(a);
                    let yb = p.yb.min(b);
                    let at = |y: f64| p.xa + (y - p.ya) * (p.xb - p.xa) / (p.yb - p.ya);
                    sc.sub_pieces.push(Piece {
                        xa: if ya == p.ya { p.xa } else { at(ya) },
                        xb: if yb == p.yb { p.xb } else { at(yb) },
                        ya,
                        yb,
                        ..*p
                    });
                }
            }
            group(&mut sc.sub_pieces, &mut sc.sub_chains);
            self.sweep(
                &sc.sub_chains,
                &sc.sub_pieces,
                &mut sc.acc,
                &mut sc.touched,
                0,
            );
        }
    }

    /// The row's edge pieces in the strip `ys .. ye` grouped into their monotone chains,
    /// and the chains sorted by x at their mid-height.
    fn chains_in(&self, ys: f64, ye: f64, sc: &mut Scratch) {
        sc.pieces.clear();
        for &k in &sc.row {
            let s = &self.segs[k as usize];
            if s.y0 < ye && s.y1 > ys {
                let ya = s.y0.max(ys);
                let yb = s.y1.min(ye);
                if yb <= ya {
                    continue;
                }
                sc.pieces.push(Piece {
                    xa: s.x_at(ya) - self.col0 as f64,
                    xb: s.x_at(yb) - self.col0 as f64,
                    ya,
                    yb,
                    chain: s.chain,
                    dir: s.dir,
                });
            }
        }
        group(&mut sc.pieces, &mut sc.chains);
    }

    /// Sweeps the sorted chains of a strip with the fill rule, from the winding number `w`
    /// on their left, and accumulates the pieces of those where the inside changes, +1
    /// entering and −1 leaving. Returns the winding number on the right.
    fn sweep(
        &self,
        chains: &[Chain],
        pieces: &[Piece],
        acc: &mut [f64],
        touched: &mut Vec<u32>,
        mut w: i32,
    ) -> i32 {
        let wlim = (self.col1 - self.col0) as f64;
        for c in chains {
            let before = self.inside(w);
            w += c.dir;
            let after = self.inside(w);
            let sign = match (before, after) {
                (false, true) => 1.0,
                (true, false) => -1.0,
                _ => continue,
            };
            for p in &pieces[c.start as usize..c.end as usize] {
                add_piece(acc, touched, wlim, p.xa, p.xb, sign * (p.yb - p.ya));
            }
        }
        w
    }
}

/// Groups the edge pieces of a strip into their monotone chains (`pieces` is sorted by
/// chain and top) and sorts the chains by x at their mid-height.
fn group(pieces: &mut [Piece], chains: &mut Vec<Chain>) {
    pieces.sort_unstable_by(|a, b| a.chain.cmp(&b.chain).then(a.ya.total_cmp(&b.ya)));
    chains.clear();
    let mut i = 0;
    while i < pieces.len() {
        let chain = pieces[i].chain;
        let mut j = i + 1;
        while j < pieces.len() && pieces[j].chain == chain {
            j += 1;
        }
        let (first, last) = (pieces[i], pieces[j - 1]);
        let mid = 0.5 * (first.ya + last.yb);
        let key = pieces[i..j]
            .iter()
            .find(|p| p.yb >= mid)
            .map_or(last.xb, |p| {
                p.xa + (mid - p.ya).max(0.0) * (p.xb - p.xa) / (p.yb - p.ya)
            });
        // All segments of a chain run the same way.
        let dir = first.dir;
        chains.push(Chain {
            start: i as u32,
            end: j as u32,
            key,
            top: first.ya,
            bottom: last.yb,
            x_top: first.xa,
            x_bottom: last.xb,
            dir,
            id: chain,
        });
        i = j;
    }
    chains.sort_unstable_by(|a, b| a.key.total_cmp(&b.key).then(a.id.cmp(&b.id)));
}

/// An edge piece within one strip, x relative to the fill's first column.
#[derive(Debug, Clone, Copy)]
struct Piece {
    xa: f64,
    xb: f64,
    ya: f64,
    yb: f64,
    chain: u32,
    dir: i32,
}

/// The pieces `start .. end` of one monotone chain within a strip.
#[derive(Debug, Clone, Copy)]
struct Chain {
    start: u32,
    end: u32,
    key: f64,
    top: f64,
    bottom: f64,
    x_top: f64,
    x_bottom: f64,
    dir: i32,
    id: u32,
}

/// Per-band scratch buffers.
#[derive(Default)]
struct Scratch {
    row: Vec<u32>,
    pieces: Vec<Piece>,
    chains: Vec<Chain>,
    acc: Vec<f64>,
    touched: Vec<u32>,
    /// [`FillJob::sweep_split`]: the cut heights, and the pieces and chains of one
    /// sub-strip.
    cuts: Vec<f64>,
    sub_pieces: Vec<Piece>,
    sub_chains: Vec<Chain>,
    tmp_p: Vec<f64>,
    tmp_a: Vec<f64>,
}

/// Adds the area to the right of a straight piece from x `xa` to `xb` (cells, relative) of
/// signed height `dy` to the accumulator: within each cell the piece crosses, the cell gets
/// the trapezoid right of the piece and the next cell the rest, so that the running sum is
/// the covered area. Parts left of cell 0 count as a vertical edge at 0; parts right of
/// `wlim` are invisible and dropped. The cells written are pushed to `touched`.
fn add_piece(acc: &mut [f64], touched: &mut Vec<u32>, wlim: f64, xa: f64, xb: f64, dy: f64) {
    let (xl, xr) = if xa <= xb { (xa, xb) } else { (xb, xa) };
    if xr <= 0.0 {
        acc[0] += dy;
        touched.push(0);
        return;
    }
    if xl >= wlim {
        return;
    }
    // x ≥ 0 below, so truncation is the floor.
    if xl >= 0.0 && xr <= (xl as usize) as f64 + 1.0 {
        let c = (xl as usize) as f64;
        let m = 0.5 * (xl + xr) - c;
        let ci = c as usize;
        acc[ci] += dy * (1.0 - m);
        acc[ci + 1] += dy * m;
        touched.extend([ci as u32, ci as u32 + 1]);
        return;
    }
    let per_x = dy / (xr - xl);
    let mut x = xl;
    if x < 0.0 {
        acc[0] += per_x * -x;
        touched.push(0);
        x = 0.0;
    }
    let xend = xr.min(wlim);
    while x < xend {
        let c = (x as usize) as f64;
        let xn = (c + 1.0).min(xend);
        let d = per_x * (xn - x);
        let m = 0.5 * (x + xn) - c;
        let ci = c as usize;
        acc[ci] += d * (1.0 - m);
        acc[ci + 1] += d * m;
        touched.extend([ci as u32, ci as u32 + 1]);
        x = xn;
    }
}

// ---------------------------------------------------------------------------------------
// Strokes
// ---------------------------------------------------------------------------------------

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

fn mul(a: [f64; 2], k: f64) -> [f64; 2] {
    [a[0] * k, a[1] * k]
}

fn len(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// `a` rotated by 90° (towards +y from +x).
fn perp(a: [f64; 2]) -> [f64; 2] {
    [-a[1], a[0]]
}

fn rot(a: [f64; 2], ang: f64) -> [f64; 2] {
    let (s, c) = ang.sin_cos();
    [a[0] * c - a[1] * s, a[0] * s + a[1] * c]
}

/// Stroke geometry in pixels.
struct StrokeGeom {
    /// Half the stroke width.
    hw: f64,
    cap: LineCap,
    join: LineJoin,
    /// Angle step of round joins and caps.
    step: f64,
}

impl StrokeGeom {
    /// The arc around `c` from offset `o` rotated by `sweep` (radians), appended to `tmp`.
    fn arc(&self, tmp: &mut Vec<[f64; 2]>, c: [f64; 2], o: [f64; 2], sweep: f64) {
        let n = ((sweep.abs() / self.step).ceil() as usize).clamp(1, 10_000);
        for i in 0..=n {
            tmp.push(add(c, rot(o, sweep * i as f64 / n as f64)));
        }
    }

    /// A dot for a zero-length subpath (round: disc; square: axis-aligned square).
    fn dot(&self, e: &mut Edges, p: [f64; 2]) {
        match self.cap {
            LineCap::Butt => {}
            LineCap::Round => {
                let mut t = std::mem::take(&mut e.tmp);
                self.arc(&mut t, p, [self.hw, 0.0], std::f64::consts::TAU);
                t.pop();
                e.tmp = t;
                e.oriented();
            }
            LineCap::Square => {
                let h = self.hw;
                e.tmp.extend([
                    [p[0] - h, p[1] - h],
                    [p[0] + h, p[1] - h],
                    [p[0] + h, p[1] + h],
                    [p[0] - h, p[1] + h],
                ]);
                e.oriented();
            }
        }
    }

    /// The cap at `p`, where the line leaves in unit direction `d` (`d` points away from
    /// the line).
    fn cap(&self, e: &mut Edges, p: [f64; 2], d: [f64; 2]) {
        let n = mul(perp(d), self.hw);
        match self.cap {
            LineCap::Butt => {}
            LineCap::Round => {
                // From −n through d to +n.
                let mut t = std::mem::take(&mut e.tmp);
                self.arc(&mut t, p, mul(n, -1.0), std::f64::consts::PI);
                e.tmp = t;
                e.oriented();
            }
            LineCap::Square => {
                let f = mul(d, self.hw);
                e.tmp
                    .extend([sub(p, n), add(sub(p, n), f), add(add(p, n), f), add(p, n)]);
                e.oriented();
            }
        }
    }

    /// The join at `v` between a segment arriving in unit direction `d0` and one leaving in
    /// `d1`.
    fn join(&self, e: &mut Edges, v: [f64; 2], d0: [f64; 2], d1: [f64; 2]) {
        let cross = d0[0] * d1[1] - d0[1] * d1[0];
        let dot = d0[0] * d1[0] + d0[1] * d1[1];
        let phi = cross.atan2(dot);
        if phi.abs() < 1e-9 {
            return;
        }
        // The outer offsets: on the side away from the turn. o1 = o0 rotated by phi.
        let n0 = mul(perp(d0), self.hw);
        let n1 = mul(perp(d1), self.hw);
        let (o0, o1) = if phi >= 0.0 {
            (mul(n0, -1.0), mul(n1, -1.0))
        } else {
            (n0, n1)
        };
        let mut t = std::mem::take(&mut e.tmp);
        t.push(v);
        match self.join {
            LineJoin::Round => self.arc(&mut t, v, o0, phi),
            LineJoin::Miter | LineJoin::Bevel => {
                t.push(add(v, o0));
                let half = 0.5 * phi.abs();
                if self.join == LineJoin::Miter && half.cos() > 1.0 / MITER_LIMIT {
                    let b = add(o0, o1);
                    let bl = len(b);
                    if bl > 0.0 {
                        t.push(add(v, mul(b, self.hw / (bl * half.cos()))));
                    }
                }
                t.push(add(v, o1));
            }
        }
        e.tmp = t;
        e.oriented();
    }

    /// Strokes an open (`closed = false`) or closed polyline of distinct consecutive points.
    fn polyline(&self, e: &mut Edges, pts: &[[f64; 2]], closed: bool) {
        let n = pts.len();
        if n < 2 {
            if let Some(&p) = pts.first() {
                self.dot(e, p);
            }
            return;
        }
        let nseg = if closed { n } else { n - 1 };
        let dir = |i: usize| {
            let d = sub(pts[(i + 1) % n], pts[i]);
            mul(d, 1.0 / len(d))
        };
        for i in 0..nseg {
            let (p, q) = (pts[i], pts[(i + 1) % n]);
            let nn = mul(perp(dir(i)), self.hw);
            e.tmp
                .extend([add(p, nn), add(q, nn), sub(q, nn), sub(p, nn)]);
            e.oriented();
        }
        if closed {
            for (i, &v) in pts.iter().enumerate() {
                let prev = (i + n - 1) % n;
                self.join(e, v, dir(prev), dir(i));
            }
        } else {
            for (i, &v) in pts.iter().enumerate().take(n - 1).skip(1) {
                self.join(e, v, dir(i - 1), dir(i));
            }
            self.cap(e, pts[0], mul(dir(0), -1.0));
            self.cap(e, pts[n - 1], dir(n - 2));
        }
    }
}

/// `pts` with consecutive (near-)duplicates removed, and the closing duplicate of a closed
/// path.
fn distinct(pts: &[[f64; 2]], closed: bool) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(pts.len());
    for &p in pts {
        if out.last().is_none_or(|q| len(sub(p, *q)) > 1e-9) {
            out.push(p);
        }
    }
    if closed && out.len() > 1 && len(sub(out[0], out[out.len() - 1])) <= 1e-9 {
        out.pop();
    }
    out
}

/// Splits a polyline (pixels, distinct points) into dashes with the `pattern` (pixels, even
/// length, positive sum): the phase runs on across vertices. Zero-length dashes are kept as
/// a tiny piece in the local direction so round and square caps draw a dot.
fn dashes(pts: &[[f64; 2]], closed: bool, pattern: &[f64]) -> Vec<Vec<[f64; 2]>> {
    let n = pts.len();
    let mut out = Vec::new();
    if n < 2 {
        return out;
    }
    let nseg = if closed { n } else { n - 1 };
    let mut k = 0usize; // pattern index: even = dash, odd = gap
    let mut left = pattern[0];
    let mut cur: Vec<[f64; 2]> = vec![pts[0]];
    for i in 0..nseg {
        let (p, q) = (pts[i], pts[(i + 1) % n]);
        let l = len(sub(q, p));
        let d = mul(sub(q, p), 1.0 / l);
        let mut t = 0.0;
        loop {
            let rest = l - t;
            if left > rest {
                left -= rest;
                if k.is_multiple_of(2) {
                    cur.push(q);
                }
                break;
            }
            t += left;
            let at = add(p, mul(d, t));
            if k.is_multiple_of(2) {
                cur.push(at);
                if cur.iter().all(|c| *c == cur[0]) {
                    // A zero-length dash: a tiny piece along the line.
                    cur = vec![at, add(at, mul(d, 1e-6))];
                }
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![at];
            }
            k = (k + 1) % pattern.len();
            left = pattern[k];
        }
    }
    if k.is_multiple_of(2) && cur.len() >= 2 {
        out.push(cur);
    }
    out
}

/// The most dashes one stroke may make (a guard against patterns far finer than a pixel).
const MAX_DASHES: f64 = 4e6;

/// The fill polygons of a stroke of the path (pixels), as one edge set.
fn stroke_edges(subpaths: &[SubPath], st: &Stroke, k: f64) -> Result<Edges, PlateError> {
    let mut e = Edges::default();
    let hw = 0.5 * st.width_mm * k;
    if hw <= 0.0 {
        return Ok(e);
    }
    let tol = (ROUND_TOLERANCE_MM * k).min(0.1);
    let step = if tol < hw {
        2.0 * (1.0 - tol / hw).acos()
    } else {
        std::f64::consts::FRAC_PI_2
    }
    .clamp(1e-3, std::f64::consts::FRAC_PI_2);
    let g = StrokeGeom {
        hw,
        cap: st.cap,
        join: st.join,
        step,
    };
    let mut pattern: Vec<f64> = st.dash_mm.iter().map(|d| d * k).collect();
    if pattern.len() % 2 == 1 {
        pattern.extend_from_within(..);
    }
    let period: f64 = pattern.iter().sum();
    let dashed = !pattern.is_empty() && period > 0.0;
    if dashed {
        let length: f64 = subpaths
            .iter()
            .map(|s| {
                let open: f64 = s.points.windows(2).map(|w| len(sub(w[1], w[0]))).sum();
                let close = match (s.closed, s.points.first(), s.points.last()) {
                    (true, Some(&a), Some(&b)) => len(sub(a, b)),
                    _ => 0.0,
                };
                (open + close) * k
            })
            .sum();
        if length / period > MAX_DASHES {
            return Err(bad(
                "stroke",
                format!(
                    "the dash pattern {:?} mm makes more than {MAX_DASHES} dashes",
                    st.dash_mm
                ),
            ));
        }
    }
    for s in subpaths {
        let pts: Vec<[f64; 2]> = s.points.iter().map(|p| mul(*p, k)).collect();
        let pts = distinct(&pts, s.closed);
        if dashed && pts.len() >= 2 {
            for d in dashes(&pts, s.closed, &pattern) {
                let d = distinct(&d, false);
                g.polyline(&mut e, &d, false);
            }
        } else {
            g.polyline(&mut e, &pts, s.closed && pts.len() > 2);
        }
    }
    Ok(e)
}

// ---------------------------------------------------------------------------------------
// Images
// ---------------------------------------------------------------------------------------

/// Box-filter weights of one destination pixel column (or row): coverage of the pixel by
/// the image and the source indices with their normalized weights.
#[derive(Debug, Clone, Default)]
struct Taps {
    cover: f64,
    start: usize,
    weights: Vec<f64>,
}

/// Taps for destination pixels `lo .. hi` of an image spanning `x0 .. x0 + len` (pixels)
/// with `n` source pixels.
fn taps(lo: usize, hi: usize, x0: f64, size: f64, n: usize) -> Vec<Taps> {
    let k = n as f64 / size;
    (lo..hi)
        .map(|c| {
            let a = (c as f64).max(x0);
            let b = (c as f64 + 1.0).min(x0 + size);
            if b <= a {
                return Taps::default();
            }
            let sa = ((a - x0) * k).clamp(0.0, n as f64);
            let sb = ((b - x0) * k).clamp(0.0, n as f64);
            let j0 = (sa.floor() as usize).min(n - 1);
            if sb - sa <= 1e-12 {
                return Taps {
                    cover: b - a,
                    start: j0,
                    weights: vec![1.0],
                };
            }
            let j1 = (sb.ceil() as usize).clamp(j0 + 1, n);
            let weights = (j0..j1)
                .map(|j| ((j as f64 + 1.0).min(sb) - (j as f64).max(sa)).max(0.0) / (sb - sa))
                .collect();
            Taps {
                cover: b - a,
                start: j0,
                weights,
            }
        })
        .collect()
}

struct ImageJob<'a> {
    img: &'a ImageItem,
    /// Exact copy: the image's top-left pixel on the canvas.
    exact: Option<(i64, i64)>,
    col0: usize,
    col1: usize,
    row0: usize,
    row1: usize,
    cols: Vec<Taps>,
    rows: Vec<Taps>,
    /// Source columns used.
    src_lo: usize,
    src_hi: usize,
}

impl<'a> ImageJob<'a> {
    fn new(img: &'a ImageItem, k: f64, w: usize, h: usize) -> Option<ImageJob<'a>> {
        let (iw, ih) = (img.width_px as usize, img.height_px as usize);
        if iw == 0 || ih == 0 || img.width_mm <= 0.0 || img.height_mm <= 0.0 {
            return None;
        }
        let (x0, y0) = (img.x_mm * k, img.y_mm * k);
        let (sw, sh) = (img.width_mm * k, img.height_mm * k);
        let near = |v: f64| (v - v.round()).abs() < 1e-6;
        let exact = (near(x0)
            && near(y0)
            && (sw - iw as f64).abs() < 1e-6
            && (sh - ih as f64).abs() < 1e-6)
            .then(|| (x0.round() as i64, y0.round() as i64));
        let (col0, col1, row0, row1) = match exact {
            // Exactly the image's pixels.
            Some((ox, oy)) => (
                ox.clamp(0, w as i64) as usize,
                ox.saturating_add(iw as i64).clamp(0, w as i64) as usize,
                oy.clamp(0, h as i64) as usize,
                oy.saturating_add(ih as i64).clamp(0, h as i64) as usize,
            ),
            None => (
                x0.floor().clamp(0.0, w as f64) as usize,
                (x0 + sw).ceil().clamp(0.0, w as f64) as usize,
                y0.floor().clamp(0.0, h as f64) as usize,
                (y0 + sh).ceil().clamp(0.0, h as f64) as usize,
            ),
        };
        if col0 >= col1 || row0 >= row1 {
            return None;
        }
        let (cols, rows) = if exact.is_some() {
            (Vec::new(), Vec::new())
        } else {
            (taps(col0, col1, x0, sw, iw), taps(row0, row1, y0, sh, ih))
        };
        let src_lo = cols.iter().map(|t| t.start).min().unwrap_or(0);
        let src_hi = cols
            .iter()
            .map(|t| t.start + t.weights.len())
            .max()
            .unwrap_or(0);
        Some(ImageJob {
            img,
            exact,
            col0,
            col1,
            row0,
            row1,
            cols,
            rows,
            src_lo,
            src_hi,
        })
    }

    fn draw(&self, band: &mut [u8], r0: usize, width: usize, sc: &mut Scratch) {
        let nrows = band.len() / width;
        let ra = r0.max(self.row0);
        let rb = (r0 + nrows).min(self.row1);
        let iw = self.img.width_px as usize;
        for r in ra..rb {
            let row = &mut band[(r - r0) * width..(r - r0 + 1) * width];
            if let Some((ox, oy)) = self.exact {
                let sy = (r as i64 - oy) as usize;
                let src = &self.img.grey[sy * iw..(sy + 1) * iw];
                let sx0 = (self.col0 as i64 - ox) as usize;
                let n = self.col1 - self.col0;
                let dst = &mut row[self.col0..self.col1];
                match &self.img.alpha {
                    None => dst.copy_from_slice(&src[sx0..sx0 + n]),
                    Some(alpha) => {
                        let al = &alpha[sy * iw + sx0..sy * iw + sx0 + n];
                        for ((d, &g), &a) in dst.iter_mut().zip(&src[sx0..sx0 + n]).zip(al) {
                            let (dv, gv, av) = (u32::from(*d), u32::from(g), u32::from(a));
                            let num = dv * (255 - av) + gv * av;
                            *d = ((2 * num + 255) / 510) as u8;
                        }
                    }
                }
                continue;
            }
            let ty = &self.rows[r - self.row0];
            if ty.cover <= 0.0 {
                continue;
            }
            // Vertical pass over the used source columns: premultiplied grey and alpha.
            let (lo, hi) = (self.src_lo, self.src_hi);
            sc.tmp_p.clear();
            sc.tmp_p.resize(hi - lo, 0.0);
            sc.tmp_a.clear();
            sc.tmp_a.resize(hi - lo, 0.0);
            for (i, &wy) in ty.weights.iter().enumerate() {
                let sy = ty.start + i;
                let g = &self.img.grey[sy * iw + lo..sy * iw + hi];
                match &self.img.alpha {
                    None => {
                        for (p, &v) in sc.tmp_p.iter_mut().zip(g) {
                            *p += wy * f64::from(v);
                        }
                        for a in sc.tmp_a.iter_mut() {
                            *a += wy;
                        }
                    }
                    Some(alpha) => {
                        let al = &alpha[sy * iw + lo..sy * iw + hi];
                        for ((p, a), (&v, &av)) in sc
                            .tmp_p
                            .iter_mut()
                            .zip(sc.tmp_a.iter_mut())
                            .zip(g.iter().zip(al))
                        {
                            let af = f64::from(av) / 255.0;
                            *p += wy * f64::from(v) * af;
                            *a += wy * af;
                        }
                    }
                }
            }
            for (c, tx) in (self.col0..self.col1).zip(&self.cols) {
                if tx.cover <= 0.0 {
                    continue;
                }
                let (mut p, mut a) = (0.0, 0.0);
                for (j, &wx) in tx.weights.iter().enumerate() {
                    p += wx * sc.tmp_p[tx.start + j - lo];
                    a += wx * sc.tmp_a[tx.start + j - lo];
                }
                let cov = tx.cover * ty.cover;
                let d = f64::from(row[c]);
                row[c] = round_u8(d * (1.0 - cov * a) + cov * p);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Page
// ---------------------------------------------------------------------------------------

enum Job<'a> {
    Fill(FillJob),
    Image(ImageJob<'a>),
}

fn fill_edges(subpaths: &[SubPath], k: f64) -> Edges {
    let mut e = Edges::default();
    for s in subpaths {
        let pts: Vec<[f64; 2]> = s.points.iter().map(|p| mul(*p, k)).collect();
        e.polygon(&pts);
    }
    e
}

fn path_jobs(p: &PathItem, k: f64, w: usize, h: usize) -> Result<Vec<Job<'static>>, PlateError> {
    let mut jobs = Vec::new();
    if let Some(f) = p.fill {
        let e = fill_edges(&p.subpaths, k);
        jobs.extend(FillJob::new(e, f.rule, f64::from(grey_u8(f.grey)), w, h).map(Job::Fill));
    }
    if let Some(s) = &p.stroke {
        let e = stroke_edges(&p.subpaths, s, k)?;
        jobs.extend(
            FillJob::new(e, FillRule::NonZero, f64::from(grey_u8(s.grey)), w, h).map(Job::Fill),
        );
    }
    Ok(jobs)
}

fn text_job(t: &TextItem, k: f64, w: usize, h: usize) -> Result<Option<Job<'static>>, PlateError> {
    let paths = text::outline(t)?;
    let e = fill_edges(&paths, k);
    Ok(FillJob::new(e, FillRule::NonZero, f64::from(grey_u8(t.grey)), w, h).map(Job::Fill))
}

/// Draws `page` at `px_per_mm` pixels per millimetre onto a white grey canvas of
/// `round(width_mm × px_per_mm)` × `round(height_mm × px_per_mm)` pixels (see the module
/// documentation for the method). The result is the same bytes on every run and for any
/// number of threads.
///
/// Errors: [`PlateError::Page`] for a scale that is not a positive number, a raster side
/// under 1 px or over [`MAX_SIDE_PX`], or an unusable page size; [`PlateError::Geometry`]
/// for non-finite coordinates or inconsistent image buffers; [`PlateError::Font`] if the
/// bundled font cannot be read.
pub fn rasterize(page: &Page, px_per_mm: f64) -> Result<Raster, PlateError> {
    validate_page(page)?;
    if !(px_per_mm.is_finite() && px_per_mm > 0.0) {
        return Err(PlateError::Page(format!(
            "the scale {px_per_mm} px/mm is not a positive number"
        )));
    }
    let wf = (page.width_mm * px_per_mm).round();
    let hf = (page.height_mm * px_per_mm).round();
    let max = f64::from(MAX_SIDE_PX);
    if !(wf >= 1.0 && hf >= 1.0 && wf <= max && hf <= max) {
        return Err(PlateError::Page(format!(
            "a {wf} × {hf} px raster is outside 1 … {MAX_SIDE_PX} px per side"
        )));
    }
    let (w, h) = (wf as usize, hf as usize);
    let k = px_per_mm;
    let built: Vec<Result<Vec<Job<'_>>, PlateError>> = page
        .items
        .par_iter()
        .map(|item| match item {
            Item::Path(p) => path_jobs(p, k, w, h),
            Item::Image(i) => Ok(ImageJob::new(i, k, w, h)
                .map(Job::Image)
                .into_iter()
                .collect()),
            Item::Text(t) => Ok(text_job(t, k, w, h)?.into_iter().collect()),
        })
        .collect();
    let mut jobs = Vec::with_capacity(built.len());
    for b in built {
        jobs.extend(b?);
    }
    let mut grey = vec![255u8; w * h];
    grey.par_chunks_mut(BAND_ROWS * w)
        .enumerate()
        .for_each_init(Scratch::default, |sc, (b, band)| {
            let r0 = b * BAND_ROWS;
            for job in &jobs {
                match job {
                    Job::Fill(f) => f.draw(band, r0, w, sc),
                    Job::Image(i) => i.draw(band, r0, w, sc),
                }
            }
        });
    Ok(Raster {
        width: w as u32,
        height: h as u32,
        grey,
    })
}

// ---------------------------------------------------------------------------------------
// PNG
// ---------------------------------------------------------------------------------------

/// Text longer than this (bytes) goes into a compressed chunk.
const LONG_TEXT: usize = 1024;

fn encode_err(e: impl std::fmt::Display) -> PlateError {
    PlateError::Encode {
        format: "PNG",
        reason: e.to_string(),
    }
}

/// Encodes 8-bit grey (`ColorType::Grayscale`) or grey-alpha (`GrayscaleAlpha`, interleaved)
/// pixels as a PNG with fixed settings (zlib level 6, Paeth filter on every row), an
/// optional `pHYs` chunk in pixels per metre, and text chunks: `tEXt` for short Latin-1
/// text, `zTXt` for long Latin-1 text, compressed `iTXt` otherwise.
pub(crate) fn encode_png(
    width: u32,
    height: u32,
    data: &[u8],
    color: ColorType,
    px_per_metre: Option<u32>,
    texts: &[(&str, &str)],
) -> Result<Vec<u8>, PlateError> {
    let mut info = png::Info::with_size(width, height);
    info.color_type = color;
    info.bit_depth = BitDepth::Eight;
    info.pixel_dims = px_per_metre.map(|p| PixelDimensions {
        xppu: p,
        yppu: p,
        unit: Unit::Meter,
    });
    for &(key, text) in texts {
        let latin1 = text.chars().all(|c| (c as u32) < 256 && c != '\0');
        if latin1 && text.len() <= LONG_TEXT {
            info.uncompressed_latin1_text
                .push(png::text_metadata::TEXtChunk::new(key, text));
        } else if latin1 {
            let mut z = png::text_metadata::ZTXtChunk::new(key, text);
            z.compress_text().map_err(encode_err)?;
            info.compressed_latin1_text.push(z);
        } else {
            let mut t = png::text_metadata::ITXtChunk::new(key, text);
            t.compressed = true;
            t.compress_text().map_err(encode_err)?;
            info.utf8_text.push(t);
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::with_info(&mut out, info).map_err(encode_err)?;
        enc.set_deflate_compression(png::DeflateCompression::Level(6));
        enc.set_filter(png::Filter::Paeth);
        let mut wr = enc.write_header().map_err(encode_err)?;
        wr.write_image_data(data).map_err(encode_err)?;
        wr.finish().map_err(encode_err)?;
    }
    Ok(out)
}

/// The page as an 8-bit greyscale PNG at `px_per_mm` (see [`rasterize`]), with `pHYs` =
/// `round(px_per_mm × 1000)` pixels per metre, and the text chunks `Software` =
/// `sherd <version>`, `Title` = the page title and `sherd:provenance` = the provenance
/// (`tEXt`; `zTXt` when long, `iTXt` when not Latin-1). Fixed encoder settings make the
/// bytes deterministic.
pub fn to_png(page: &Page, px_per_mm: f64) -> Result<Vec<u8>, PlateError> {
    let r = rasterize(page, px_per_mm)?;
    let ppm = (px_per_mm * 1000.0).round();
    let ppm = if ppm >= 1.0 && ppm <= f64::from(u32::MAX) {
        Some(ppm as u32)
    } else {
        None
    };
    let software = format!("sherd {}", crate::VERSION);
    encode_png(
        r.width,
        r.height,
        &r.grey,
        ColorType::Grayscale,
        ppm,
        &[
            ("Software", software.as_str()),
            ("Title", page.title.as_str()),
            ("sherd:provenance", page.provenance.as_str()),
        ],
    )
}

/// An image item's pixels as PNG bytes (grey, or grey-alpha if it has alpha), for
/// embedding.
pub(crate) fn image_png(img: &ImageItem) -> Result<Vec<u8>, PlateError> {
    let data: Cow<'_, [u8]> = match &img.alpha {
        None => Cow::Borrowed(&img.grey),
        Some(a) => Cow::Owned(img.grey.iter().zip(a).flat_map(|(&g, &a)| [g, a]).collect()),
    };
    let color = if img.alpha.is_some() {
        ColorType::GrayscaleAlpha
    } else {
        ColorType::Grayscale
    };
    encode_png(img.width_px, img.height_px, &data, color, None, &[])
}

#[cfg(test)]
mod tests {
    use super::super::page::{Anchor, Fill, Stroke};
    use super::*;

    fn black(rule: FillRule) -> Option<Fill> {
        Some(Fill { grey: 0.0, rule })
    }

    /// Total darkness Σ (255 − v) / 255 in px².
    fn dark(r: &Raster) -> f64 {
        r.grey.iter().map(|&v| f64::from(255 - v) / 255.0).sum()
    }

    fn circle(cx: f64, cy: f64, r: f64, n: usize, ccw: bool) -> SubPath {
        let pts = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64 * if ccw { 1.0 } else { -1.0 };
                [cx + r * a.cos(), cy + r * a.sin()]
            })
            .collect();
        SubPath::closed(pts)
    }

    #[test]
    fn rect_on_pixel_boundaries_is_exact() {
        // 1 px/mm: the rect covers px x 3..13, y 5..9.
        let mut page = Page::new(20.0, 15.0);
        page.path(
            vec![SubPath::rect(3.0, 5.0, 10.0, 4.0)],
            Some(Fill::black()),
            None,
        );
        let r = rasterize(&page, 1.0).unwrap();
        assert_eq!((r.width, r.height), (20, 15));
        for y in 0..15 {
            for x in 0..20 {
                let inside = (3..13).contains(&x) && (5..9).contains(&y);
                assert_eq!(r.grey[y * 20 + x], if inside { 0 } else { 255 }, "{x},{y}");
            }
        }
        // Also at a finer scale, and with even-odd.
        let mut page = Page::new(20.0, 15.0);
        page.path(
            vec![SubPath::rect(2.5, 1.25, 10.0, 4.5)],
            black(FillRule::EvenOdd),
            None,
        );
        let r = rasterize(&page, 4.0).unwrap();
        for y in 0..60 {
            for x in 0..80 {
                let inside = (10..50).contains(&x) && (5..23).contains(&y);
                assert_eq!(r.grey[y * 80 + x], if inside { 0 } else { 255 }, "{x},{y}");
            }
        }
    }

    #[test]
    fn half_pixel_edges_are_half_grey() {
        let mut page = Page::new(10.0, 10.0);
        page.path(
            vec![SubPath::rect(2.5, 2.0, 3.0, 3.0)],
            Some(Fill::black()),
            None,
        );
        let r = rasterize(&page, 1.0).unwrap();
        assert_eq!(r.grey[3 * 10 + 2], 128); // 255·0.5 = 127.5 → 128
        assert_eq!(r.grey[3 * 10 + 3], 0);
        assert_eq!(r.grey[3 * 10 + 5], 128);
    }

    #[test]
    fn disc_area() {
        for (rad, n) in [(50.0, 4000), (7.3, 1000)] {
            let mut page = Page::new(128.0, 128.0);
            page.path(
                vec![circle(64.2, 63.7, rad, n, true)],
                Some(Fill::black()),
                None,
            );
            let r = rasterize(&page, 1.0).unwrap();
            let want = std::f64::consts::PI * rad * rad;
            let got = dark(&r);
            eprintln!(
                "disc r = {rad} px: relative area error {:.2e}",
                got / want - 1.0
            );
            assert!((got / want - 1.0).abs() < 1e-3, "r {rad}: {got} vs {want}");
        }
    }

    #[test]
    fn even_odd_annulus_and_nonzero_disc() {
        let (ro, ri) = (40.0, 25.0);
        let paths = vec![
            circle(60.0, 60.0, ro, 4000, true),
            circle(60.3, 59.8, ri, 4000, true),
        ];
        let ring = std::f64::consts::PI * (ro * ro - ri * ri);
        let mut page = Page::new(120.0, 120.0);
        page.path(paths.clone(), black(FillRule::EvenOdd), None);
        let got = dark(&rasterize(&page, 1.0).unwrap());
        eprintln!(
            "even-odd annulus: relative area error {:.2e}",
            got / ring - 1.0
        );
        assert!((got / ring - 1.0).abs() < 1e-3, "{got} vs {ring}");
        // Same orientation with non-zero: the full disc.
        let mut page = Page::new(120.0, 120.0);
        page.path(paths, black(FillRule::NonZero), None);
        let got = dark(&rasterize(&page, 1.0).unwrap());
        let disc = std::f64::consts::PI * ro * ro;
        assert!((got / disc - 1.0).abs() < 1e-3, "{got} vs {disc}");
        // Opposite orientation with non-zero: the ring again.
        let mut page = Page::new(120.0, 120.0);
        page.path(
            vec![
                circle(60.0, 60.0, ro, 4000, true),
                circle(60.3, 59.8, ri, 4000, false),
            ],
            black(FillRule::NonZero),
            None,
        );
        let got = dark(&rasterize(&page, 1.0).unwrap());
        assert!((got / ring - 1.0).abs() < 1e-3, "{got} vs {ring}");
    }

    #[test]
    fn overlapping_nonzero_does_not_double() {
        // Two overlapping rects in one path: the union, no darker than black anywhere, and
        // a grey fill stays that grey in the overlap.
        let mut page = Page::new(40.0, 40.0);
        page.path(
            vec![
                SubPath::rect(5.0, 5.0, 20.0, 20.0),
                SubPath::rect(15.3, 15.3, 20.0, 20.0),
            ],
            Some(Fill {
                grey: 0.5,
                rule: FillRule::NonZero,
            }),
            None,
        );
        let r = rasterize(&page, 1.0).unwrap();
        assert_eq!(r.grey[10 * 40 + 10], 128);
        assert_eq!(r.grey[20 * 40 + 20], 128);
        assert_eq!(r.grey[30 * 40 + 30], 128);
        assert_eq!(r.grey[30 * 40 + 10], 255);
    }

    #[test]
    fn stroke_area() {
        for w in [0.35, 1.0, 2.7] {
            let mut page = Page::new(50.0, 20.0);
            page.line([5.0, 10.13], [45.0, 10.13], Stroke::solid(w));
            let r = rasterize(&page, 10.0).unwrap();
            let want = w * 40.0 * 100.0;
            let got = dark(&r);
            assert!((got / want - 1.0).abs() < 0.01, "w {w}: {got} vs {want}");
        }
        // A slanted line too, with square caps: (L + w) × w.
        let mut page = Page::new(50.0, 50.0);
        let mut s = Stroke::solid(1.0);
        s.cap = LineCap::Square;
        page.line([5.0, 5.0], [35.0, 45.0], s);
        let got = dark(&rasterize(&page, 10.0).unwrap());
        let want = (50.0 + 1.0) * 1.0 * 100.0;
        assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
    }

    #[test]
    fn stroke_joins_do_not_double_darken() {
        // A closed square outline with round joins stroked in grey: every stroked pixel is
        // at most the stroke grey (no double darkening at the overlapping corners).
        for join in [LineJoin::Round, LineJoin::Miter, LineJoin::Bevel] {
            let mut page = Page::new(30.0, 30.0);
            let mut s = Stroke::solid(2.0);
            s.grey = 0.5;
            s.join = join;
            page.path(vec![SubPath::rect(5.0, 5.0, 20.0, 20.0)], None, Some(s));
            let r = rasterize(&page, 4.0).unwrap();
            assert!(r.grey.iter().all(|&v| v >= 128), "{join:?}");
            // Corner pixel outside the square: filled by miter, not by bevel.
            let corner = r.grey[16 * 120 + 16];
            match join {
                LineJoin::Miter => assert_eq!(corner, 128),
                LineJoin::Bevel => assert_eq!(corner, 255),
                LineJoin::Round => assert_eq!(corner, 255),
            }
            // Area: outer 22² − inner 18², minus the corners for bevel/round.
            let got = dark(&r) / 16.0 / (127.0 / 255.0); // grey 128
            let full = 22.0 * 22.0 - 18.0 * 18.0;
            let want = match join {
                LineJoin::Miter => full,
                LineJoin::Bevel => full - 4.0 * 0.5,
                LineJoin::Round => full - 4.0 * (1.0 - std::f64::consts::PI / 4.0),
            };
            assert!((got / want - 1.0).abs() < 0.01, "{join:?} {got} vs {want}");
        }
    }

    #[test]
    fn round_cap_dot() {
        let mut page = Page::new(20.0, 20.0);
        let mut s = Stroke::solid(8.0);
        s.cap = LineCap::Round;
        page.path(vec![SubPath::open(vec![[10.0, 10.0]])], None, Some(s));
        let got = dark(&rasterize(&page, 4.0).unwrap()) / 16.0;
        let want = std::f64::consts::PI * 16.0;
        assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
    }

    #[test]
    fn dashes_dark_length() {
        // [2, 1] over 30 mm: 10 dashes of 2 mm = 20 mm dark, with a 0.5 mm butt line.
        let mut page = Page::new(40.0, 10.0);
        page.line([5.0, 5.0], [35.0, 5.0], Stroke::dashed(0.5, &[2.0, 1.0]));
        let r = rasterize(&page, 10.0).unwrap();
        let dark_len = dark(&r) / 100.0 / 0.5;
        assert!((dark_len / 20.0 - 1.0).abs() < 0.01, "{dark_len}");
        // Columns: dark along 5..7, light along 7..8 mm.
        let row = 50 * 400;
        assert!(r.grey[row + 60] < 10 && r.grey[row + 75] == 255, "phase");
        // The phase carries across vertices: an L-shaped 16 + 14 mm path (the corner in the
        // middle of a dash) gives the same.
        let mut page = Page::new(40.0, 40.0);
        page.path(
            vec![SubPath::open(vec![[5.0, 5.0], [21.0, 5.0], [21.0, 19.0]])],
            None,
            Some(Stroke {
                join: LineJoin::Bevel,
                ..Stroke::dashed(0.5, &[2.0, 1.0])
            }),
        );
        let r = rasterize(&page, 10.0).unwrap();
        let dark_len = dark(&r) / 100.0 / 0.5;
        assert!((dark_len / 20.0 - 1.0).abs() < 0.01, "{dark_len}");
        // Odd patterns repeat: [1] = 1 on, 1 off → 15 mm of 30.
        let mut page = Page::new(40.0, 10.0);
        page.line([5.0, 5.0], [35.0, 5.0], Stroke::dashed(0.5, &[1.0]));
        let dark_len = dark(&rasterize(&page, 10.0).unwrap()) / 100.0 / 0.5;
        assert!((dark_len / 15.0 - 1.0).abs() < 0.01, "{dark_len}");
    }

    fn test_image(w: u32, h: u32, alpha: bool) -> ImageItem {
        let grey = (0..w * h)
            .map(|i| ((i * 37 + i / w * 11) % 256) as u8)
            .collect();
        ImageItem {
            x_mm: 3.0,
            y_mm: 2.0,
            width_mm: f64::from(w) / 2.0,
            height_mm: f64::from(h) / 2.0,
            width_px: w,
            height_px: h,
            grey,
            alpha: alpha.then(|| (0..w * h).map(|i| (i * 5 % 256) as u8).collect()),
        }
    }

    #[test]
    fn image_exact_copy() {
        let img = test_image(17, 9, false);
        let mut page = Page::new(20.0, 10.0);
        page.items.push(Item::Image(img.clone()));
        let r = rasterize(&page, 2.0).unwrap();
        for y in 0..9 {
            for x in 0..17 {
                assert_eq!(r.grey[(y + 4) * 40 + x + 6], img.grey[y * 17 + x]);
            }
        }
        assert_eq!(r.grey[3 * 40 + 6], 255);
        assert_eq!(r.grey[4 * 40 + 5], 255);
        // Half-transparent pixels over white.
        let img = test_image(17, 9, true);
        let mut page = Page::new(20.0, 10.0);
        page.items.push(Item::Image(img.clone()));
        let r = rasterize(&page, 2.0).unwrap();
        let al = img.alpha.as_ref().unwrap();
        for i in [0usize, 5, 50, 100] {
            let (x, y) = (i % 17, i / 17);
            let a = f64::from(al[i]) / 255.0;
            let want = (255.0 * (1.0 - a) + f64::from(img.grey[i]) * a).round() as u8;
            assert_eq!(r.grey[(y + 4) * 40 + x + 6], want, "{i}");
        }
    }

    #[test]
    fn image_resampled_keeps_mean() {
        // The 17 × 9 image at 2× scale (each image pixel 2 × 2 page pixels, offset by ½ px):
        // the area average keeps the total ink.
        let img = test_image(17, 9, false);
        let mut page = Page::new(40.0, 20.0);
        let mut big = img.clone();
        big.x_mm = 3.25;
        big.y_mm = 2.25;
        big.width_mm = 17.0;
        big.height_mm = 9.0;
        page.items.push(Item::Image(big));
        let r = rasterize(&page, 2.0).unwrap();
        let ink_src: f64 = img.grey.iter().map(|&v| f64::from(255 - v)).sum::<f64>() * 4.0;
        let ink: f64 = r.grey.iter().map(|&v| f64::from(255 - v)).sum();
        assert!((ink / ink_src - 1.0).abs() < 2e-3, "{ink} vs {ink_src}");
        // Aligned 2× upscale copies each pixel into 2 × 2 blocks.
        let mut page = Page::new(40.0, 20.0);
        let mut big = img.clone();
        big.width_mm = 17.0;
        big.height_mm = 9.0;
        page.items.push(Item::Image(big));
        let r = rasterize(&page, 2.0).unwrap();
        for y in 0..18 {
            for x in 0..34 {
                assert_eq!(r.grey[(y + 4) * 80 + x + 6], img.grey[y / 2 * 17 + x / 2]);
            }
        }
    }

    fn busy_page() -> Page {
        let mut page = Page::new(210.0, 297.0);
        for i in 0..300 {
            let f = i as f64;
            let pts = (0..60)
                .map(|k| {
                    let a = k as f64 / 60.0 * std::f64::consts::TAU;
                    [
                        105.0 + (20.0 + f * 0.25) * a.cos(),
                        150.0 + (30.0 + f * 0.3) * a.sin(),
                    ]
                })
                .collect();
            page.path(
                vec![SubPath::closed(pts)],
                (i % 3 == 0).then_some(Fill {
                    grey: 0.9,
                    rule: FillRule::EvenOdd,
                }),
                Some(Stroke::dashed(0.25, &[1.0, 0.5])),
            );
        }
        let (w, h) = (1500u32, 1000u32);
        page.items.push(Item::Image(ImageItem {
            x_mm: 10.3,
            y_mm: 20.1,
            width_mm: 150.0,
            height_mm: 100.0,
            width_px: w,
            height_px: h,
            grey: (0..w * h).map(|i| (i % 251) as u8).collect(),
            alpha: None,
        }));
        for k in 0..40 {
            page.text(
                20.0,
                150.0 + k as f64 * 3.5,
                3.0,
                "Sherd 12, Trench B — rim diameter 184 mm",
                Anchor::Start,
            );
        }
        page.title = "Plate 1".into();
        page.provenance = "{\"a\": 1}".into();
        page
    }

    #[test]
    fn deterministic_for_any_thread_count() {
        let page = busy_page();
        let a = to_png(&page, 4.0).unwrap();
        let b = to_png(&page, 4.0).unwrap();
        assert_eq!(a, b);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let c = pool.install(|| to_png(&page, 4.0).unwrap());
        assert_eq!(a, c);
    }

    #[test]
    fn png_metadata() {
        let mut page = Page::new(30.0, 20.0);
        page.path(
            vec![SubPath::rect(1.0, 1.0, 5.0, 5.0)],
            Some(Fill::black()),
            None,
        );
        page.title = "Plate 3: Grube 7".into();
        page.provenance = format!("{{\"note\": \"Töpfe ≈ {}\"}}", "x".repeat(2000));
        let bytes = to_png(&page, 11.811).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let reader = dec.read_info().unwrap();
        let info = reader.info();
        assert_eq!((info.width, info.height), (354, 236));
        assert_eq!(info.color_type, ColorType::Grayscale);
        let dims = info.pixel_dims.unwrap();
        assert_eq!(
            (dims.xppu, dims.yppu, dims.unit),
            (11811, 11811, Unit::Meter)
        );
        let t: Vec<_> = info
            .uncompressed_latin1_text
            .iter()
            .map(|c| (c.keyword.as_str(), c.text.as_str()))
            .collect();
        assert!(t.contains(&("Software", format!("sherd {}", crate::VERSION).as_str())));
        assert!(t.contains(&("Title", "Plate 3: Grube 7")));
        let it = info
            .utf8_text
            .iter()
            .find(|c| c.keyword == "sherd:provenance")
            .unwrap();
        assert_eq!(it.get_text().unwrap(), page.provenance);
    }

    #[test]
    fn clipped_at_the_canvas_edges() {
        let mut page = Page::new(10.0, 10.0);
        page.path(
            vec![
                SubPath::rect(-5.0, -3.0, 8.0, 5.0),
                SubPath::rect(7.0, 6.0, 50.0, 50.0),
            ],
            Some(Fill::black()),
            None,
        );
        let r = rasterize(&page, 1.0).unwrap();
        for y in 0..10 {
            for x in 0..10 {
                let inside = (x < 3 && y < 2) || (x >= 7 && y >= 6);
                assert_eq!(r.grey[y * 10 + x], if inside { 0 } else { 255 }, "{x},{y}");
            }
        }
    }

    #[test]
    fn extreme_values_do_not_panic() {
        let mut page = Page::new(10.0, 10.0);
        page.path(
            vec![SubPath::closed(vec![
                [-1e300, 1.0],
                [1e300, 2.0],
                [5.0, 1e300],
            ])],
            Some(Fill::black()),
            Some(Stroke::solid(1e6)),
        );
        page.items.push(Item::Image(ImageItem {
            x_mm: 1e30,
            y_mm: -1e30,
            width_mm: 1e300,
            height_mm: 1e300,
            width_px: 1,
            height_px: 1,
            grey: vec![0],
            alpha: None,
        }));
        page.text(-1e9, 5.0, 3.0, "far away", Anchor::End);
        assert!(rasterize(&page, 1.0).is_ok());
        // A dash pattern far below a pixel is refused rather than made into billions.
        let mut page = Page::new(10.0, 10.0);
        page.line([0.0, 5.0], [1e9, 5.0], Stroke::dashed(0.1, &[1e-6, 1e-6]));
        assert!(matches!(
            rasterize(&page, 1.0),
            Err(PlateError::Geometry { .. })
        ));
    }

    #[test]
    fn refuses_bad_sizes() {
        let page = Page::new(210.0, 297.0);
        assert!(matches!(rasterize(&page, 200.0), Err(PlateError::Page(_))));
        assert!(matches!(rasterize(&page, 0.0), Err(PlateError::Page(_))));
        assert!(matches!(
            rasterize(&page, f64::NAN),
            Err(PlateError::Page(_))
        ));
        let mut page = Page::new(10.0, 10.0);
        page.line([0.0, f64::NAN], [1.0, 1.0], Stroke::solid(1.0));
        assert!(rasterize(&page, 1.0).is_err());
    }

    #[test]
    fn text_is_drawn() {
        let mut page = Page::new(40.0, 20.0);
        page.text(5.0, 12.0, 8.0, "Hg", Anchor::Start);
        let r = rasterize(&page, 4.0).unwrap();
        let d = dark(&r);
        assert!(d > 100.0, "{d}");
        // Nothing drawn far right of the advance.
        let right = 4.0 * (5.0 + text::advance_mm("Hg", 8.0)) + 2.0;
        for y in 0..80 {
            for x in right as usize..160 {
                assert_eq!(r.grey[y * 160 + x], 255);
            }
        }
    }

    #[test]
    #[ignore = "timing; run in release: cargo test --release --lib plate::png -- --ignored"]
    fn a4_is_fast() {
        let page = busy_page();
        let t = std::time::Instant::now();
        let r = rasterize(&page, 12.0).unwrap();
        let el = t.elapsed();
        eprintln!(
            "A4 at 12 px/mm ({} × {}), dashed: {el:?}",
            r.width, r.height
        );
        assert!(el.as_secs_f64() < 1.0);
        // The same with solid strokes (a more usual drawing).
        let mut page = page;
        for item in &mut page.items {
            if let Item::Path(p) = item {
                p.stroke = Some(Stroke::solid(0.25));
            }
        }
        let t = std::time::Instant::now();
        let _ = rasterize(&page, 12.0).unwrap();
        let el = t.elapsed();
        eprintln!("A4 at 12 px/mm, solid: {el:?}");
        assert!(el.as_secs_f64() < 1.0);
    }

    /// Brute-force reference of a stroke with butt caps and round joins (pixels): the
    /// coverage of every pixel from 4 × 4 samples (a sample is inside if it lies on a
    /// segment body or within `hw` of a joined vertex) and the distance of the pixel's
    /// centre from the polyline.
    fn reference(
        pts: &[[f64; 2]],
        closed: bool,
        hw: f64,
        w: usize,
        h: usize,
    ) -> (Vec<f64>, Vec<f64>) {
        let n = pts.len();
        let nseg = if closed { n } else { n - 1 };
        let mut inside = vec![false; w * h * 16];
        let mut dist = vec![f64::MAX; w * h];
        let body = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| -> (f64, bool) {
            let d = sub(b, a);
            let l2 = d[0] * d[0] + d[1] * d[1];
            let t = ((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2;
            let tc = t.clamp(0.0, 1.0);
            let q = add(a, mul(d, tc));
            let dd = len(sub(p, q));
            let perp_d = ((p[0] - a[0]) * d[1] - (p[1] - a[1]) * d[0]).abs() / l2.sqrt();
            (dd, (0.0..=1.0).contains(&t) && perp_d <= hw)
        };
        // The round join at the vertex between segments `s0` and `s1` (indices mod n): the
        // sector of radius `hw` between the two segments' ends on the outer side.
        let in_join = |p: [f64; 2], s0: usize, s1: usize| -> bool {
            let (s0, s1) = (s0 % n, s1 % n);
            let v = pts[s1];
            let d0 = sub(v, pts[s0]);
            let d1 = sub(pts[(s1 + 1) % n], v);
            let q = sub(p, v);
            len(q) <= hw && q[0] * d0[0] + q[1] * d0[1] >= 0.0 && q[0] * d1[0] + q[1] * d1[1] <= 0.0
        };
        for i in 0..nseg {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            let joined_a = closed || i > 0;
            let joined_b = closed || i + 1 < nseg;
            let m = hw + 2.0;
            let c0 = (a[0].min(b[0]) - m).floor().max(0.0) as usize;
            let c1 = ((a[0].max(b[0]) + m).ceil().max(0.0) as usize).min(w);
            let r0 = (a[1].min(b[1]) - m).floor().max(0.0) as usize;
            let r1 = ((a[1].max(b[1]) + m).ceil().max(0.0) as usize).min(h);
            for r in r0..r1 {
                for c in c0..c1 {
                    let (d, _) = body([c as f64 + 0.5, r as f64 + 0.5], a, b);
                    dist[r * w + c] = dist[r * w + c].min(d);
                    for s in 0..16 {
                        let p = [
                            c as f64 + (s % 4) as f64 * 0.25 + 0.125,
                            r as f64 + (s / 4) as f64 * 0.25 + 0.125,
                        ];
                        let (_, on_body) = body(p, a, b);
                        let on_join = (joined_a && in_join(p, i + n - 1, i))
                            || (joined_b && in_join(p, i, i + 1));
                        if on_body || on_join {
                            inside[(r * w + c) * 16 + s] = true;
                        }
                    }
                }
            }
        }
        let cover = inside
            .chunks(16)
            .map(|c| c.iter().filter(|&&b| b).count() as f64 / 16.0)
            .collect();
        (cover, dist)
    }

    /// Strokes `pts_mm` (butt caps, round joins, `dash` if not empty) on a page and checks
    /// it against [`reference`]: nothing farther than `hw + 1` px from the polyline is
    /// darker than 250, no pixel differs from the reference by more than `tol` coverage,
    /// and (undashed) the ink is `width × length` within 2 %.
    fn check_stroke(pts_mm: &[[f64; 2]], closed: bool, page_mm: [f64; 2], width: f64, k: f64) {
        let mut page = Page::new(page_mm[0], page_mm[1]);
        let sp = if closed {
            SubPath::closed(pts_mm.to_vec())
        } else {
            SubPath::open(pts_mm.to_vec())
        };
        page.path(vec![sp], None, Some(Stroke::solid(width)));
        let r = rasterize(&page, k).unwrap();
        let (w, h) = (r.width as usize, r.height as usize);
        let pts: Vec<[f64; 2]> = pts_mm.iter().map(|p| mul(*p, k)).collect();
        let hw = 0.5 * width * k;
        let (cover, dist) = reference(&pts, closed, hw, w, h);
        let mut far = Vec::new();
        let mut worst = (0.0f64, 0, 0);
        for row in 0..h {
            for col in 0..w {
                let v = r.grey[row * w + col];
                if dist[row * w + col] > hw + 1.0 && v < 250 {
                    far.push((col, row, v));
                }
                let got = f64::from(255 - v) / 255.0;
                let e = (got - cover[row * w + col]).abs();
                if e > worst.0 {
                    worst = (e, col, row);
                }
            }
        }
        assert!(
            far.is_empty(),
            "{} far dark pixels, e.g. {:?}",
            far.len(),
            &far[..far.len().min(12)]
        );
        assert!(
            worst.0 < 0.2,
            "coverage off by {:.3} at {:?}",
            worst.0,
            (worst.1, worst.2)
        );
        let nseg = if closed { pts.len() } else { pts.len() - 1 };
        let length: f64 = (0..nseg)
            .map(|i| len(sub(pts[(i + 1) % pts.len()], pts[i])))
            .sum();
        let got = dark(&r);
        let want = 2.0 * hw * length;
        assert!((got / want - 1.0).abs() < 0.02, "ink {got} vs {want} px²");
        let refd: f64 = cover.iter().sum();
        assert!(
            (got / refd - 1.0).abs() < 0.01,
            "ink {got} vs reference {refd} px²"
        );
    }

    /// The wall section of a vessel (`testdata/section-poly.json`, 588 points 0.2 … 0.26
    /// mm apart): outer wall, lip, inner wall, floor, closed along the axis.
    fn section_points() -> Vec<[f64; 2]> {
        let text = include_str!("testdata/section-poly.json");
        let v: Vec<[f64; 2]> = serde_json::from_str(text).unwrap();
        assert_eq!(v.len(), 588);
        v
    }

    #[test]
    fn long_closed_stroke_has_no_streaks() {
        check_stroke(&section_points(), true, [30.0, 62.0], 0.25, 12.0);
    }

    /// A synthetic wall section: an S-shaped outer wall, a rounded lip, the inner wall 5 mm
    /// inside, a floor, closed along the vertical axis at x = 27.58; points ≈ 0.23 mm apart.
    fn synthetic_section() -> Vec<[f64; 2]> {
        let axis = 27.58;
        // The outer wall from the lip (top) down to the foot, as x(y).
        let outer = |y: f64| {
            2.5 + 3.0 * (std::f64::consts::PI * (y - 2.5) / 28.0).sin().abs() * 0.6
                + 0.08 * (y - 2.5)
        };
        let mut curve: Vec<[f64; 2]> = Vec::new();
        // Axis bottom → foot → outer wall up (dense sampling, resampled below).
        let mut raw: Vec<[f64; 2]> = Vec::new();
        let n = 4000;
        for i in 0..=n {
            raw.push([axis - (axis - outer(59.3)) * i as f64 / n as f64, 59.3]);
        }
        for i in 0..=n {
            let y = 59.3 - (59.3 - 2.5) * i as f64 / n as f64;
            raw.push([outer(y), y]);
        }
        // The rounded lip: a half circle of radius 2.5 over to the inner wall.
        for i in 0..=n {
            let a = std::f64::consts::PI * (1.0 - i as f64 / n as f64);
            raw.push([outer(2.5) + 2.5 + 2.5 * a.cos(), 2.5 - 2.5 * a.sin()]);
        }
        // The inner wall 5 mm inside, down to the floor at y = 54.3, then to the axis.
        for i in 0..=n {
            let y = 2.5 + (54.3 - 2.5) * i as f64 / n as f64;
            raw.push([outer(y) + 5.0, y]);
        }
        for i in 0..=n {
            let x0 = outer(54.3) + 5.0;
            raw.push([x0 + (axis - x0) * i as f64 / n as f64, 54.3]);
        }
        // Resample with steps alternating 0.2 … 0.26 mm.
        let mut acc = 0.0;
        let mut step = 0.2;
        curve.push(raw[0]);
        for w in raw.windows(2) {
            acc += len(sub(w[1], w[0]));
            if acc >= step {
                curve.push(w[1]);
                acc = 0.0;
                step = 0.2 + 0.06 * ((curve.len() * 7) % 11) as f64 / 10.0;
            }
        }
        curve
    }

    #[test]
    fn synthetic_closed_section_has_no_streaks() {
        let pts = synthetic_section();
        assert!((500..800).contains(&pts.len()), "{}", pts.len());
        check_stroke(&pts, true, [30.0, 62.0], 0.25, 12.0);
    }

    #[test]
    fn open_polylines_match_reference() {
        // 300 points of a wavy open line, steps ≈ 0.2 mm, at a few widths.
        let pts: Vec<[f64; 2]> = (0..300)
            .map(|i| {
                let t = i as f64 * 0.2;
                [
                    3.0 + t * 0.9,
                    20.0 + 8.0 * (t / 7.0).sin() + 0.3 * (t * 1.3).cos(),
                ]
            })
            .collect();
        for width in [0.25, 0.35, 1.0] {
            check_stroke(&pts, false, [60.0, 40.0], width, 12.0);
        }
        // And the section as an open line.
        check_stroke(&section_points(), false, [30.0, 62.0], 0.25, 12.0);
    }

    #[test]
    fn dash_dot_vertical_line_matches_reference() {
        let mut page = Page::new(20.0, 80.0);
        let pattern = [6.0, 1.2, 0.6, 1.2];
        page.line([10.03, 5.0], [10.03, 75.0], Stroke::dashed(0.25, &pattern));
        let k = 12.0;
        let r = rasterize(&page, k).unwrap();
        let (w, h) = (r.width as usize, r.height as usize);
        // Expected: the dashes along y (butt caps), each a 0.25 mm wide bar.
        let mut dashes = Vec::new();
        let (mut y, mut i) = (5.0, 0);
        while y < 75.0 {
            let e = (y + pattern[i % 4]).min(75.0);
            if i % 2 == 0 {
                dashes.push([y * k, e * k]);
            }
            y = e;
            i += 1;
        }
        let (x0, x1) = ((10.03 - 0.125) * k, (10.03 + 0.125) * k);
        let mut worst = 0.0f64;
        for row in 0..h {
            for col in 0..w {
                let cx = (x1.min(col as f64 + 1.0) - x0.max(col as f64)).max(0.0);
                let cy: f64 = dashes
                    .iter()
                    .map(|d| (d[1].min(row as f64 + 1.0) - d[0].max(row as f64)).max(0.0))
                    .sum();
                let got = f64::from(255 - r.grey[row * w + col]) / 255.0;
                worst = worst.max((got - cx * cy).abs());
            }
        }
        assert!(worst <= 1.0 / 255.0, "{worst}");
    }
}
