//! Vector styles from a tone image: stippling by weighted Voronoi relaxation and hatching by
//! evenly spaced streamlines, either along a fixed image direction or along the projected
//! principal curvature directions of the mesh.
//!
//! # Units
//! Every size parameter is in millimetres of the object (dot diameter, line spacing, stroke
//! width, step, minimum stroke length) and converted with the image's px per mm, so the same
//! parameters give the same printed look at any resolution. The drawing itself
//! ([`VectorDrawing`]) is in pixels of the tone image (x right, y down, pixel centres at
//! `i + ½`) and remembers its px per mm; [`VectorDrawing::to_svg`] writes the true size in mm.
//!
//! # Stippling (Secord 2002, "Weighted Voronoi stippling")
//! The density is `ρ = (1 − tone)^γ` inside the object and 0 outside. The number of dots is
//! `N = coverage · ∫ρ dA / (π r²)` with `r` the dot radius in mm, so a black area is covered
//! by dots to the fraction `coverage` and a constant tone `g` (with γ = 1) gets
//! `(1 − g) · coverage / (π r²)` dots per mm². The dots start from stratified samples of ρ
//! (seeded) and are relaxed by Lloyd's algorithm: every pixel goes to its nearest dot, every
//! dot moves to the ρ-weighted centroid of its pixels. The nearest dot is found per tile of
//! 8 × 8 samples from a bucket grid of the dots with an exact pruning (a dot whose nearest
//! point of the tile is farther than another dot's farthest point cannot win any sample), so
//! a step costs O(samples × a few candidates). Multi-resolution: the first iterations run on
//! 2×, 4×, ... reduced density grids (each coarse sample at the ρ-weighted centroid of its
//! block, so its mass and first moment are exact), the last ones at full resolution.
//! Tiles are processed in parallel; their partial sums are added in tile order, so the result
//! is bit-for-bit the same for any number of threads.
//!
//! # Hatching (Jobard & Lefer 1997, "Creating evenly-spaced streamlines")
//! Streamlines are traced with midpoint (RK2) steps through a line field (a fixed angle, or a
//! [`DirectionField`], sign-aligned to the direction of travel since a line field is ±
//! ambiguous). The separation `d_sep` depends on the tone: the line density `1/d_sep` grows
//! linearly with the darkness from `1/spacing_light_mm` at `highlight_tone` to
//! `1/spacing_dark_mm` at black, so the ink of parallel lines of a fixed width follows the
//! tone; at and above `highlight_tone` nothing is drawn. Below `cross_tone` a second family,
//! perpendicular in the image, is traced the same way (its density grows from
//! `1/spacing_light_mm` at `cross_tone` to `1/spacing_dark_mm` at black). A line stops at the
//! object's outline, where the field is undefined, where it turns sharply, where the tone
//! leaves its family's range and where it comes closer than `test_ratio · d_sep` to another
//! line of its family (or to an earlier part of itself); lines shorter than
//! `min_length_mm` are dropped. New seeds are taken at `d_sep` on both sides of every point
//! of every accepted line (breadth first), then from a lattice scanned in raster order, so
//! the result is deterministic. The two families are traced in parallel, each sequentially.
//!
//! # Strokes along principal directions
//! [`principal_direction_field`] projects a per-vertex principal direction into the image
//! (barycentric interpolation over the visible triangle, the three corner directions first
//! sign-aligned to one another). Which of the two principal directions is followed must be
//! one consistent family over the whole object, or the strokes switch by 90° in bands. The
//! default, [`PrincipalDirection::AcrossAxis`] with the frame's z axis, takes at each vertex
//! the principal direction closer to the horizontal tangent `z × n`: on a surface of
//! revolution in its vessel frame that is exactly the circumferential direction (the
//! draughtsman's lines around the body; on a cylinder of radius R the direction of curvature
//! 1/R), and on any other find the more horizontal family. [`PrincipalDirection::AlongAxis`]
//! gives the other family (meridional). Choosing by curvature magnitude
//! ([`PrincipalDirection::MaxAbsCurvature`], cross-contours) is also offered, but on a pot it
//! flips between circumferential and meridional wherever the profile's curvature passes the
//! circumferential one. [`hatch_principal`] chains the field and the tracer.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::ToneImage;
use super::camera::Camera;
use super::raster::{GBuffer, NO_TRIANGLE, barycentric};
use crate::mesh::Mesh;
use crate::mesh::curvature::Curvature;

/// The largest number of stipples one call makes (a guard against a dot size typed wrong).
pub const MAX_DOTS: u64 = 4_000_000;

/// Errors of the vector styles.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HatchError {
    /// The px per mm is not a positive finite number.
    #[error("the scale must be a positive number of px per mm, got {0}")]
    BadPxPerMm(f64),
    /// The tone image holds the wrong number of tones (all sizes in px).
    #[error("the tone image is {width} × {height} px but holds {len} tones")]
    ToneSize { width: u32, height: u32, len: usize },
    /// A direction field does not match the tone image (all sizes in px).
    #[error(
        "the direction field is {field_width} × {field_height} px (holding {len} directions) but the tone image is {width} × {height} px"
    )]
    FieldSize {
        field_width: u32,
        field_height: u32,
        len: usize,
        width: u32,
        height: u32,
    },
    /// The G-buffer does not match the camera (all sizes in px).
    #[error(
        "the G-buffer is {gbuffer_width} × {gbuffer_height} px but the camera's image is {width} × {height} px"
    )]
    GBufferSize {
        gbuffer_width: u32,
        gbuffer_height: u32,
        width: u32,
        height: u32,
    },
    /// The curvature is not per vertex of the mesh (vertex counts).
    #[error("the curvature has {curvature} vertices but the mesh has {mesh}")]
    CurvatureSize { curvature: usize, mesh: usize },
    /// The G-buffer names a triangle the mesh does not have.
    #[error(
        "pixel ({x}, {y}) of the G-buffer names triangle {triangle}, but the mesh has {triangles} triangles"
    )]
    TriangleOutOfRange {
        x: u32,
        y: u32,
        triangle: u32,
        triangles: usize,
    },
    /// A triangle of the mesh names a vertex the mesh does not have.
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertices} vertices")]
    VertexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    /// A parameter is out of its range (`value` in the parameter's unit).
    #[error("parameter {name} must be {expected}, got {value}")]
    BadParameter {
        name: &'static str,
        expected: &'static str,
        value: f64,
    },
    /// The dot count would exceed [`MAX_DOTS`].
    #[error(
        "the stippling would need {0} dots (more than {MAX_DOTS}): choose a larger dot diameter or a smaller coverage"
    )]
    TooManyDots(u64),
}

fn check(
    name: &'static str,
    expected: &'static str,
    value: f64,
    ok: bool,
) -> Result<(), HatchError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(HatchError::BadParameter {
            name,
            expected,
            value,
        })
    }
}

fn check_tone(tone: &ToneImage, px_per_mm: f64) -> Result<(), HatchError> {
    if !(px_per_mm > 0.0 && px_per_mm.is_finite()) {
        return Err(HatchError::BadPxPerMm(px_per_mm));
    }
    if tone.tone.len() != tone.width as usize * tone.height as usize {
        return Err(HatchError::ToneSize {
            width: tone.width,
            height: tone.height,
            len: tone.tone.len(),
        });
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------
// The drawing
// ------------------------------------------------------------------------------------------

/// A filled black circle, in pixels of the drawing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dot {
    /// Centre, px from the left edge.
    pub x: f32,
    /// Centre, px from the top edge.
    pub y: f32,
    /// Radius in px.
    pub r: f32,
}

/// A black polyline with round caps and joins, in pixels of the drawing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stroke {
    /// Vertices `[x, y]` in px (x right, y down).
    pub points: Vec<[f32; 2]>,
    /// Line width in px.
    pub width: f32,
}

impl Stroke {
    /// Length of the polyline in px.
    pub fn length(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| {
                let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
                (dx as f64).hypot(dy as f64)
            })
            .sum()
    }
}

/// A black-on-white vector drawing over the pixel grid of a tone image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VectorDrawing {
    /// Width of the drawing in px.
    pub width_px: u32,
    /// Height of the drawing in px.
    pub height_px: u32,
    /// Pixels per millimetre of the object (the true scale of the drawing).
    pub px_per_mm: f64,
    /// Stipples.
    pub dots: Vec<Dot>,
    /// Hatching lines.
    pub strokes: Vec<Stroke>,
}

/// A number for SVG text: at most `decimals` decimals, trailing zeros dropped, no `-0`.
pub(crate) fn num(v: f64, decimals: usize) -> String {
    let mut s = format!("{v:.decimals$}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

impl VectorDrawing {
    /// An empty drawing of `width_px × height_px` px at `px_per_mm`.
    pub fn new(width_px: u32, height_px: u32, px_per_mm: f64) -> VectorDrawing {
        VectorDrawing {
            width_px,
            height_px,
            px_per_mm,
            dots: Vec::new(),
            strokes: Vec::new(),
        }
    }

    /// Width of the drawing in mm.
    pub fn width_mm(&self) -> f64 {
        self.width_px as f64 / self.px_per_mm
    }

    /// Height of the drawing in mm.
    pub fn height_mm(&self) -> f64 {
        self.height_px as f64 / self.px_per_mm
    }

    /// A standalone SVG document, true to scale: `width`/`height` in mm and a `viewBox` in px
    /// of the drawing. Dots are `<circle>`s, strokes `<polyline>`s with round caps and joins,
    /// all black; `background` (RGB) adds a rectangle under everything (e.g. `[255, 255,
    /// 255]` for white paper), `None` leaves the page transparent. Coordinates are written
    /// with at most 2 decimals (0.01 px), so the same drawing always gives the same text.
    pub fn to_svg(&self, background: Option<[u8; 3]>) -> String {
        use std::fmt::Write;
        let mut s = String::with_capacity(128 + self.dots.len() * 48 + self.strokes.len() * 64);
        let (w, h) = (self.width_px, self.height_px);
        s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{}mm\" height=\"{}mm\" viewBox=\"0 0 {w} {h}\">",
            num(self.width_mm(), 4),
            num(self.height_mm(), 4)
        );
        if let Some([r, g, b]) = background {
            let _ = writeln!(
                s,
                "<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#{r:02x}{g:02x}{b:02x}\"/>"
            );
        }
        if !self.dots.is_empty() {
            s.push_str("<g fill=\"#000000\" stroke=\"none\">\n");
            for d in &self.dots {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"{}\"/>",
                    num(d.x as f64, 2),
                    num(d.y as f64, 2),
                    num(d.r as f64, 2)
                );
            }
            s.push_str("</g>\n");
        }
        if !self.strokes.is_empty() {
            s.push_str(
                "<g fill=\"none\" stroke=\"#000000\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n",
            );
            for st in &self.strokes {
                s.push_str("<polyline points=\"");
                for (i, p) in st.points.iter().enumerate() {
                    if i > 0 {
                        s.push(' ');
                    }
                    let _ = write!(s, "{},{}", num(p[0] as f64, 2), num(p[1] as f64, 2));
                }
                let _ = writeln!(s, "\" stroke-width=\"{}\"/>", num(st.width as f64, 3));
            }
            s.push_str("</g>\n");
        }
        s.push_str("</svg>\n");
        s
    }

    /// The drawing rasterised on white paper at its own pixel grid, anti-aliased by the
    /// distance of each pixel centre to the shape (coverage `clamp(r + ½ − d, 0, 1)` px, which
    /// integrates to the exact area of a disc or capsule of radius ≥ ½ px); overlapping shapes
    /// combine by the maximum ink. Tones are `1 − ink` everywhere (no background pixels).
    /// Parallel over bands of rows, the same result for any number of threads.
    pub fn rasterize(&self) -> ToneImage {
        let ink = self.ink();
        ToneImage {
            width: self.width_px,
            height: self.height_px,
            tone: ink.into_iter().map(|a| 1.0 - a).collect(),
        }
    }

    /// [`Self::rasterize`] as 8-bit grey values (0 black, 255 white), row-major, ready for a
    /// greyscale PNG.
    pub fn to_gray8(&self) -> Vec<u8> {
        self.ink()
            .into_iter()
            .map(|a| ((1.0 - a) * 255.0).round().clamp(0.0, 255.0) as u8)
            .collect()
    }

    /// Ink coverage per pixel in [0, 1].
    fn ink(&self) -> Vec<f32> {
        const BAND: usize = 32;
        let (w, h) = (self.width_px as usize, self.height_px as usize);
        let mut ink = vec![0.0f32; w * h];
        if w == 0 || h == 0 {
            return ink;
        }
        // Primitives: (centre or segment a, segment b, radius); a disc is a zero-length
        // segment.
        let mut prims: Vec<([f32; 2], [f32; 2], f32)> = Vec::new();
        for d in &self.dots {
            if d.x.is_finite() && d.y.is_finite() && d.r.is_finite() && d.r > 0.0 {
                prims.push(([d.x, d.y], [d.x, d.y], d.r));
            }
        }
        for st in &self.strokes {
            let r = 0.5 * st.width;
            if !(r.is_finite() && r > 0.0) {
                continue;
            }
            let pts: Vec<[f32; 2]> = st
                .points
                .iter()
                .copied()
                .filter(|p| p[0].is_finite() && p[1].is_finite())
                .collect();
            if pts.len() == 1 {
                prims.push((pts[0], pts[0], r));
            }
            for s in pts.windows(2) {
                prims.push((s[0], s[1], r));
            }
        }
        let nb = h.div_ceil(BAND);
        let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nb];
        for (k, (a, b, r)) in prims.iter().enumerate() {
            let y0 = (a[1].min(b[1]) - r - 1.0).floor().max(0.0) as usize;
            let y1 = (a[1].max(b[1]) + r + 1.0).ceil().max(0.0) as usize;
            if y0 >= h {
                continue;
            }
            for bin in bins
                .iter_mut()
                .take(y1.min(h - 1) / BAND + 1)
                .skip(y0 / BAND)
            {
                bin.push(k as u32);
            }
        }
        ink.par_chunks_mut(w * BAND)
            .zip(bins.par_iter())
            .enumerate()
            .for_each(|(band, (rows, bin))| {
                let row0 = band * BAND;
                let nrows = rows.len() / w;
                for &k in bin {
                    let (a, b, r) = prims[k as usize];
                    let x0 = (a[0].min(b[0]) - r - 1.0).floor().max(0.0) as usize;
                    let x1 = ((a[0].max(b[0]) + r + 1.0).ceil().max(0.0) as usize).min(w);
                    let y0 =
                        ((a[1].min(b[1]) - r - 1.0).floor().max(row0 as f32) as usize).max(row0);
                    let y1 =
                        ((a[1].max(b[1]) + r + 1.0).ceil().max(0.0) as usize).min(row0 + nrows);
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let ll = ex * ex + ey * ey;
                    for y in y0..y1 {
                        let py = y as f32 + 0.5;
                        let line = &mut rows[(y - row0) * w..(y - row0 + 1) * w];
                        for (x, px) in line.iter_mut().enumerate().take(x1).skip(x0) {
                            let pxc = x as f32 + 0.5;
                            let (qx, qy) = (pxc - a[0], py - a[1]);
                            let t = if ll > 0.0 {
                                ((qx * ex + qy * ey) / ll).clamp(0.0, 1.0)
                            } else {
                                0.0
                            };
                            let (dx, dy) = (qx - t * ex, qy - t * ey);
                            let d = (dx * dx + dy * dy).sqrt();
                            let c = (r + 0.5 - d).clamp(0.0, 1.0);
                            if c > *px {
                                *px = c;
                            }
                        }
                    }
                }
            });
        ink
    }
}

// ------------------------------------------------------------------------------------------
// Deterministic random numbers
// ------------------------------------------------------------------------------------------

/// SplitMix64: a tiny seeded generator (the same stream on every platform).
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

// ------------------------------------------------------------------------------------------
// Stippling
// ------------------------------------------------------------------------------------------

/// Parameters of [`stipple`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StippleParams {
    /// Dot diameter in mm (the nominal diameter when `size_by_density` is on).
    pub dot_diameter_mm: f64,
    /// Exponent γ of the density `ρ = (1 − tone)^γ` (> 0; 1 reproduces the tone, larger
    /// values lighten the mid tones).
    pub gamma: f64,
    /// Fraction of a black area that the dots cover, in (0, 2]: the dot count is
    /// `coverage · ∫ρ dA / (π r²)`.
    pub coverage: f64,
    /// Lloyd iterations in all (≥ 0).
    pub iterations: u32,
    /// Run the first iterations on reduced density grids (faster, same end result up to the
    /// final iterations): with it, the finest grid gets a fifth of the iterations (at least
    /// 3), the coarser grids share the rest.
    pub multiresolution: bool,
    /// Scale each dot with its local density: diameter `d · √(ρ_cell / ρ̄)` clamped to
    /// `[0.5 d, 1.5 d]`, with `ρ_cell` the mean density of the dot's Voronoi cell and `ρ̄` the
    /// ρ-weighted mean density. Off: every dot has the diameter `dot_diameter_mm`.
    pub size_by_density: bool,
    /// Seed of the initial sampling.
    pub seed: u64,
}

impl Default for StippleParams {
    fn default() -> StippleParams {
        StippleParams {
            dot_diameter_mm: 0.3,
            gamma: 1.0,
            coverage: 1.0,
            iterations: 50,
            multiresolution: true,
            size_by_density: false,
            seed: 0,
        }
    }
}

/// A density grid: samples at the ρ-weighted centroids of `f × f` pixel blocks.
struct Level {
    w: usize,
    h: usize,
    /// Pixels of the full-resolution grid per sample side.
    f: usize,
    /// Mass of the block (Σρ over its pixels).
    m: Vec<f32>,
    /// Centroid of the block's mass (full-resolution px); the block centre when `m = 0`.
    c: Vec<[f32; 2]>,
}

impl Level {
    fn full(rho: &[f32], w: usize, h: usize) -> Level {
        let c = (0..w * h)
            .map(|k| [(k % w) as f32 + 0.5, (k / w) as f32 + 0.5])
            .collect();
        Level {
            w,
            h,
            f: 1,
            m: rho.to_vec(),
            c,
        }
    }

    fn coarser(&self) -> Level {
        let (w, h) = (self.w.div_ceil(2), self.h.div_ceil(2));
        let f = self.f * 2;
        let mut m = vec![0.0f32; w * h];
        let mut c = vec![[0.0f32; 2]; w * h];
        m.par_chunks_mut(w)
            .zip(c.par_chunks_mut(w))
            .enumerate()
            .for_each(|(j, (mr, cr))| {
                for i in 0..w {
                    let (mut sm, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
                    for dj in 0..2 {
                        for di in 0..2 {
                            let (x, y) = (2 * i + di, 2 * j + dj);
                            if x < self.w && y < self.h {
                                let k = y * self.w + x;
                                let mk = self.m[k] as f64;
                                sm += mk;
                                sx += mk * self.c[k][0] as f64;
                                sy += mk * self.c[k][1] as f64;
                            }
                        }
                    }
                    mr[i] = sm as f32;
                    cr[i] = if sm > 0.0 {
                        [(sx / sm) as f32, (sy / sm) as f32]
                    } else {
                        [
                            ((i as f64 + 0.5) * f as f64) as f32,
                            ((j as f64 + 0.5) * f as f64) as f32,
                        ]
                    };
                }
            });
        Level { w, h, f, m, c }
    }
}

/// Per-site sums of one Lloyd step: mass, first moments and covered area (px²).
struct Sums {
    m: Vec<f64>,
    mx: Vec<f64>,
    my: Vec<f64>,
    area: Vec<f64>,
}

/// A bucket grid of sites (CSR, sites in index order within a bucket).
struct Buckets {
    g: f64,
    gw: usize,
    gh: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    fn new(sites: &[[f64; 2]], g: f64, width: f64, height: f64) -> Buckets {
        let gw = ((width / g).ceil() as usize).max(1);
        let gh = ((height / g).ceil() as usize).max(1);
        let cell = |p: &[f64; 2]| {
            let bx = ((p[0] / g).floor().max(0.0) as usize).min(gw - 1);
            let by = ((p[1] / g).floor().max(0.0) as usize).min(gh - 1);
            by * gw + bx
        };
        let mut count = vec![0u32; gw * gh + 1];
        for p in sites {
            count[cell(p) + 1] += 1;
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; sites.len()];
        for (i, p) in sites.iter().enumerate() {
            let c = cell(p);
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        Buckets {
            g,
            gw,
            gh,
            start: count,
            items,
        }
    }

    fn bucket(&self, bx: usize, by: usize) -> &[u32] {
        let k = by * self.gw + bx;
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

/// One Lloyd step on `level`, each of its samples split into `sub × sub` equal parts (only
/// for the full-resolution level, whose samples are uniform pixels): the sums of the samples
/// nearest to each site.
fn lloyd_sums(level: &Level, sub: usize, sites: &[[f64; 2]], buckets: &Buckets) -> Sums {
    const TILE: usize = 8;
    let sub = if level.f == 1 { sub.max(1) } else { 1 };
    let (gw, gh) = (level.w * sub, level.h * sub);
    let ntx = gw.div_ceil(TILE);
    let nty = gh.div_ceil(TILE);
    let f = level.f as f64 / sub as f64;
    let sub_mass = 1.0 / (sub * sub) as f64;
    // mass and position of sample (i, j) of the (split) grid
    let sample = |i: usize, j: usize| -> (f64, f64, f64) {
        if sub == 1 {
            let k = j * level.w + i;
            let [cx, cy] = level.c[k].map(|v| v as f64);
            (level.m[k] as f64, cx, cy)
        } else {
            let m = level.m[(j / sub) * level.w + i / sub] as f64 * sub_mass;
            (m, (i as f64 + 0.5) * f, (j as f64 + 0.5) * f)
        }
    };
    let partial: Vec<Vec<(u32, [f64; 4])>> = (0..ntx * nty)
        .into_par_iter()
        .map(|t| {
            let (tx, ty) = (t % ntx, t / ntx);
            let (i0, j0) = (tx * TILE, ty * TILE);
            let (i1, j1) = ((i0 + TILE).min(gw), (j0 + TILE).min(gh));
            let (si0, si1) = (i0 / sub, (i1 - 1) / sub + 1);
            if !(j0 / sub..(j1 - 1) / sub + 1).any(|j| {
                level.m[j * level.w + si0..j * level.w + si1]
                    .iter()
                    .any(|&m| m > 0.0)
            }) {
                return Vec::new();
            }
            // The tile's box in full-resolution px.
            let (x0, x1) = (i0 as f64 * f, i1 as f64 * f);
            let (y0, y1) = (j0 as f64 * f, j1 as f64 * f);
            let min_d2 = |p: &[f64; 2]| {
                let dx = (x0 - p[0]).max(p[0] - x1).max(0.0);
                let dy = (y0 - p[1]).max(p[1] - y1).max(0.0);
                dx * dx + dy * dy
            };
            let max_d2 = |p: &[f64; 2]| {
                let dx = (p[0] - x0).abs().max((p[0] - x1).abs());
                let dy = (p[1] - y0).abs().max((p[1] - y1).abs());
                dx * dx + dy * dy
            };
            let b = buckets;
            let bx0 = ((x0 / b.g).floor() as usize).min(b.gw - 1);
            let bx1 = ((x1 / b.g).floor() as usize).min(b.gw - 1);
            let by0 = ((y0 / b.g).floor() as usize).min(b.gh - 1);
            let by1 = ((y1 / b.g).floor() as usize).min(b.gh - 1);
            let mut found: Vec<u32> = Vec::new();
            let mut upper = f64::INFINITY;
            let rmax = b.gw.max(b.gh);
            for r in 0..=rmax {
                let (lx, hx) = (bx0 as isize - r as isize, bx1 as isize + r as isize);
                let (ly, hy) = (by0 as isize - r as isize, by1 as isize + r as isize);
                for by in ly.max(0)..=hy.min(b.gh as isize - 1) {
                    let edge_row = by == ly || by == hy;
                    for bx in lx.max(0)..=hx.min(b.gw as isize - 1) {
                        if !edge_row && bx != lx && bx != hx {
                            continue;
                        }
                        for &s in b.bucket(bx as usize, by as usize) {
                            upper = upper.min(max_d2(&sites[s as usize]));
                            found.push(s);
                        }
                    }
                }
                // Buckets of the next ring are at least r·g away from the box.
                let reach = r as f64 * b.g;
                if upper.is_finite() && reach * reach >= upper {
                    break;
                }
            }
            let mut cand: Vec<u32> = found
                .into_iter()
                .filter(|&s| min_d2(&sites[s as usize]) <= upper)
                .collect();
            cand.sort_unstable();
            let cpos: Vec<[f64; 2]> = cand.iter().map(|&s| sites[s as usize]).collect();
            let mut acc = vec![[0.0f64; 4]; cand.len()];
            let area = f * f;
            for j in j0..j1 {
                for i in i0..i1 {
                    let (m, cx, cy) = sample(i, j);
                    if m <= 0.0 {
                        continue;
                    }
                    let mut best = 0usize;
                    let mut bd = f64::INFINITY;
                    for (q, p) in cpos.iter().enumerate() {
                        let (dx, dy) = (p[0] - cx, p[1] - cy);
                        let d = dx * dx + dy * dy;
                        if d < bd {
                            bd = d;
                            best = q;
                        }
                    }
                    let a = &mut acc[best];
                    a[0] += m;
                    a[1] += m * cx;
                    a[2] += m * cy;
                    a[3] += area;
                }
            }
            cand.into_iter()
                .zip(acc)
                .filter(|(_, a)| a[0] > 0.0)
                .collect()
        })
        .collect();
    let n = sites.len();
    let mut sums = Sums {
        m: vec![0.0; n],
        mx: vec![0.0; n],
        my: vec![0.0; n],
        area: vec![0.0; n],
    };
    for tile in partial {
        for (s, a) in tile {
            let s = s as usize;
            sums.m[s] += a[0];
            sums.mx[s] += a[1];
            sums.my[s] += a[2];
            sums.area[s] += a[3];
        }
    }
    sums
}

/// Stipple `tone` (px per mm `px_per_mm`) by weighted Voronoi relaxation (see the module
/// documentation). Background (NaN) pixels get no dots. The result is deterministic for a
/// given seed and independent of the number of threads.
pub fn stipple(
    tone: &ToneImage,
    px_per_mm: f64,
    params: &StippleParams,
) -> Result<VectorDrawing, HatchError> {
    check_tone(tone, px_per_mm)?;
    let p = params;
    check(
        "dot_diameter_mm",
        "> 0 mm",
        p.dot_diameter_mm,
        p.dot_diameter_mm > 0.0,
    )?;
    check("gamma", "> 0", p.gamma, p.gamma > 0.0)?;
    check(
        "coverage",
        "in (0, 2]",
        p.coverage,
        p.coverage > 0.0 && p.coverage <= 2.0,
    )?;
    let (w, h) = (tone.width as usize, tone.height as usize);
    let gamma = p.gamma as f32;
    let rho: Vec<f32> = tone
        .tone
        .par_iter()
        .map(|&t| {
            if t.is_nan() {
                0.0
            } else {
                (1.0 - t.clamp(0.0, 1.0)).powf(gamma)
            }
        })
        .collect();
    let mass_px: f64 = rho.iter().map(|&r| r as f64).sum();
    let r_mm = 0.5 * p.dot_diameter_mm;
    let n_real =
        p.coverage * mass_px / (px_per_mm * px_per_mm) / (std::f64::consts::PI * r_mm * r_mm);
    if n_real.is_nan() || n_real >= MAX_DOTS as f64 {
        return Err(HatchError::TooManyDots(n_real.min(u64::MAX as f64) as u64));
    }
    let n = n_real.round() as usize;
    let mut out = VectorDrawing::new(tone.width, tone.height, px_per_mm);
    if n == 0 {
        return Ok(out);
    }
    let support = rho.iter().filter(|&&r| r > 0.0).count() as f64;

    // Split the pixels for the final iterations when the densest cells would hold fewer
    // than 64 samples (pixel quantisation would show as a lattice).
    let r_px = r_mm * px_per_mm;
    let rho_max = rho.iter().fold(0.0f32, |a, &b| a.max(b)) as f64;
    let min_cell = std::f64::consts::PI * r_px * r_px / (p.coverage * rho_max.max(1e-6));
    let mut sub = ((64.0 / min_cell).sqrt().ceil() as usize).clamp(1, 8);
    while sub > 1 && (w * h * sub * sub) as f64 > 64.0e6 {
        sub -= 1;
    }
    // A grid of sample side `fs` px is fast enough and fine enough for the early iterations
    // when it keeps ≥ 10 samples per dot on average and ≥ 2 in the densest cells.
    let coarse_ok = |fs: f64| support / (fs * fs) >= 10.0 * n as f64 && min_cell / (fs * fs) >= 2.0;
    let mut levels = vec![Level::full(&rho, w, h)];
    drop(rho);
    // Phases (level, split, iterations), finest first.
    let mut phases: Vec<(usize, usize, usize)> = vec![(0, sub, 0)];
    if p.multiresolution {
        if sub > 1 && coarse_ok(1.0) {
            phases.push((0, 1, 0));
        }
        while let Some(last) = levels.last() {
            if !coarse_ok((last.f * 2) as f64) || last.w < 16 || last.h < 16 {
                break;
            }
            let next = last.coarser();
            levels.push(next);
            phases.push((levels.len() - 1, 1, 0));
        }
    }
    // Iterations per phase: a fifth (at least 3) for the finest, the rest shared.
    let np = phases.len();
    let total = p.iterations as usize;
    if np == 1 {
        phases[0].2 = total;
    } else {
        let fine = total.div_ceil(5).max(3).min(total);
        phases[0].2 = fine;
        let rest = total - fine;
        for (k, ph) in phases.iter_mut().enumerate().skip(1) {
            // shares of the rest, the remainder to the coarsest
            ph.2 = rest / (np - 1) + usize::from(k == np - 1) * (rest % (np - 1));
        }
    }

    // Initial sites: stratified samples of the full-resolution mass in raster order (one
    // per `mass / N`, a random offset per stratum), uniform within their pixel.
    let mut rng = SplitMix(p.seed ^ 0x5354_4950_504c_4531);
    let mut sites: Vec<[f64; 2]> = Vec::with_capacity(n);
    {
        let fine = &levels[0];
        let step = mass_px / n as f64;
        let mut next = rng.uniform() * step;
        let mut acc = 0.0f64;
        let mut last_pixel = 0usize;
        for (k, &m) in fine.m.iter().enumerate() {
            if m <= 0.0 {
                continue;
            }
            acc += m as f64;
            last_pixel = k;
            while next < acc && sites.len() < n {
                let (i, j) = ((k % w) as f64, (k / w) as f64);
                sites.push([i + rng.uniform(), j + rng.uniform()]);
                next = (sites.len() as f64 + rng.uniform()) * step;
            }
        }
        // Rounding may leave the last one or two.
        while sites.len() < n {
            let (i, j) = ((last_pixel % w) as f64, (last_pixel / w) as f64);
            sites.push([i + rng.uniform(), j + rng.uniform()]);
        }
    }

    let spacing = (support / n as f64).sqrt().max(1.0);
    let mut last: Option<Sums> = None;
    for &(li, split, iterations) in phases.iter().rev() {
        for _ in 0..iterations {
            let buckets = Buckets::new(&sites, spacing, w as f64, h as f64);
            let sums = lloyd_sums(&levels[li], split, &sites, &buckets);
            sites.par_iter_mut().enumerate().for_each(|(s, q)| {
                if sums.m[s] > 0.0 {
                    *q = [sums.mx[s] / sums.m[s], sums.my[s] / sums.m[s]];
                }
            });
            last = Some(sums);
        }
    }

    let r_px = r_px as f32;
    let radius: Vec<f32> = if p.size_by_density {
        let sums = match last {
            Some(s) => s,
            None => {
                let buckets = Buckets::new(&sites, spacing, w as f64, h as f64);
                lloyd_sums(&levels[0], sub, &sites, &buckets)
            }
        };
        let (mut s2, mut s1) = (0.0f64, 0.0f64);
        for (&m, &a) in sums.m.iter().zip(&sums.area) {
            if a > 0.0 {
                s2 += m * m / a;
                s1 += m;
            }
        }
        let mean = if s1 > 0.0 { s2 / s1 } else { 1.0 };
        sums.m
            .iter()
            .zip(&sums.area)
            .map(|(&m, &a)| {
                let d = if a > 0.0 { m / a } else { mean };
                r_px * ((d / mean).sqrt().clamp(0.5, 1.5) as f32)
            })
            .collect()
    } else {
        vec![r_px; n]
    };
    out.dots = sites
        .iter()
        .zip(radius)
        .map(|(q, r)| Dot {
            x: q[0] as f32,
            y: q[1] as f32,
            r,
        })
        .collect();
    Ok(out)
}

// ------------------------------------------------------------------------------------------
// Direction fields
// ------------------------------------------------------------------------------------------

/// A per-pixel line field in image space (x right, y down): unit vectors `[dx, dy]`, `[0, 0]`
/// where undefined. Directions are ± ambiguous (a line field), so neighbouring pixels may hold
/// opposite signs.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionField {
    /// Width in px.
    pub width: u32,
    /// Height in px.
    pub height: u32,
    /// `width × height` directions, row-major from the top-left pixel.
    pub dir: Vec<[f32; 2]>,
}

impl DirectionField {
    /// The same direction everywhere: `angle_deg` counter-clockwise from the image's right as
    /// seen on screen (so 45° points to the upper right).
    pub fn constant(width: u32, height: u32, angle_deg: f64) -> DirectionField {
        let a = angle_deg.to_radians();
        let d = [a.cos() as f32, -a.sin() as f32];
        DirectionField {
            width,
            height,
            dir: vec![d; width as usize * height as usize],
        }
    }

    /// The direction at pixel `(x, y)` (`[0, 0]` where undefined or outside the field).
    pub fn get(&self, x: u32, y: u32) -> [f32; 2] {
        if x >= self.width || y >= self.height {
            return [0.0, 0.0];
        }
        self.dir
            .get(y as usize * self.width as usize + x as usize)
            .copied()
            .unwrap_or([0.0, 0.0])
    }
}

/// Which principal direction [`principal_direction_field`] follows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PrincipalDirection {
    /// The principal direction closer to `axis × n` (`axis` a direction in the object frame,
    /// `n` the normal): circumferential on a surface of revolution about `axis`. Undefined
    /// where the normal is within about 6° of the axis (there `axis × n` has no direction).
    AcrossAxis {
        /// The axis in the object frame (need not be unit length).
        axis: [f64; 3],
    },
    /// The principal direction farther from `axis × n`: meridional on a surface of
    /// revolution about `axis`. Undefined where the normal is within about 6° of the axis.
    AlongAxis {
        /// The axis in the object frame (need not be unit length).
        axis: [f64; 3],
    },
    /// The direction of the principal curvature of larger magnitude (cross-contour lines).
    MaxAbsCurvature,
    /// The direction of the principal curvature of smaller magnitude (along the form's
    /// generators: axial on a cylinder).
    MinAbsCurvature,
}

impl PrincipalDirection {
    /// The complementary family (the other principal direction).
    pub fn other(self) -> PrincipalDirection {
        match self {
            PrincipalDirection::AcrossAxis { axis } => PrincipalDirection::AlongAxis { axis },
            PrincipalDirection::AlongAxis { axis } => PrincipalDirection::AcrossAxis { axis },
            PrincipalDirection::MaxAbsCurvature => PrincipalDirection::MinAbsCurvature,
            PrincipalDirection::MinAbsCurvature => PrincipalDirection::MaxAbsCurvature,
        }
    }
}

impl Default for PrincipalDirection {
    /// Circumferential about the frame's z axis (the vessel axis).
    fn default() -> PrincipalDirection {
        PrincipalDirection::AcrossAxis {
            axis: [0.0, 0.0, 1.0],
        }
    }
}

/// Parameters of [`principal_direction_field`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PrincipalFieldParams {
    /// Which principal direction to follow.
    pub direction: PrincipalDirection,
    /// A vertex whose `|k1 − k2|` (mm⁻¹) is below this has no reliable direction (umbilics,
    /// flat areas) and does not contribute; 0 keeps every valid vertex.
    pub min_anisotropy_per_mm: f64,
    /// The field is undefined where the interpolated direction's image projection is shorter
    /// than this fraction of its length (it points at the viewer), in [0, 1).
    pub min_projected: f64,
}

impl Default for PrincipalFieldParams {
    fn default() -> PrincipalFieldParams {
        PrincipalFieldParams {
            direction: PrincipalDirection::default(),
            min_anisotropy_per_mm: 0.0,
            min_projected: 0.05,
        }
    }
}

/// The image-space line field of a principal direction: at every pixel of `gbuffer` the
/// visible triangle's three corner directions (per `params.direction`), sign-aligned to the
/// first defined corner, are interpolated barycentrically at the pixel centre, turned into
/// view coordinates and projected (image y down). Background pixels, triangles whose corners
/// all lack a direction and directions pointing at the viewer are `[0, 0]`.
///
/// `camera` must be the camera `gbuffer` was rasterised with; `curvature` is per vertex of
/// `mesh`.
pub fn principal_direction_field(
    mesh: &Mesh,
    camera: &Camera,
    gbuffer: &GBuffer,
    curvature: &Curvature,
    params: &PrincipalFieldParams,
) -> Result<DirectionField, HatchError> {
    let nv = mesh.positions.len();
    if gbuffer.width != camera.width
        || gbuffer.height != camera.height
        || gbuffer.tri.len() != gbuffer.width as usize * gbuffer.height as usize
    {
        return Err(HatchError::GBufferSize {
            gbuffer_width: gbuffer.width,
            gbuffer_height: gbuffer.height,
            width: camera.width,
            height: camera.height,
        });
    }
    for len in [
        curvature.d1.len(),
        curvature.d2.len(),
        curvature.k1.len(),
        curvature.k2.len(),
        curvature.valid.len(),
        curvature.normals.len(),
    ] {
        if len != nv {
            return Err(HatchError::CurvatureSize {
                curvature: len,
                mesh: nv,
            });
        }
    }
    check(
        "min_anisotropy_per_mm",
        "≥ 0 mm⁻¹",
        params.min_anisotropy_per_mm,
        params.min_anisotropy_per_mm >= 0.0,
    )?;
    if let PrincipalDirection::AcrossAxis { axis } | PrincipalDirection::AlongAxis { axis } =
        params.direction
    {
        let a = DVec3::from_array(axis);
        check("axis length", "> 0", a.length(), a.length() > 0.0)?;
    }
    check(
        "min_projected",
        "in [0, 1)",
        params.min_projected,
        (0.0..1.0).contains(&params.min_projected),
    )?;
    for (triangle, t) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= nv) {
            return Err(HatchError::VertexOutOfRange {
                triangle,
                index,
                vertices: nv,
            });
        }
    }
    let w = gbuffer.width as usize;
    if let Some(k) = gbuffer
        .tri
        .iter()
        .position(|&t| t != NO_TRIANGLE && t as usize >= mesh.triangles.len())
    {
        return Err(HatchError::TriangleOutOfRange {
            x: (k % w) as u32,
            y: (k / w) as u32,
            triangle: gbuffer.tri[k],
            triangles: mesh.triangles.len(),
        });
    }
    let vdir: Vec<DVec3> = (0..nv)
        .into_par_iter()
        .map(|v| {
            let (k1, k2) = (curvature.k1[v], curvature.k2[v]);
            if !curvature.valid[v]
                || !(k1 - k2).is_finite()
                || (k1 - k2).abs() < params.min_anisotropy_per_mm
            {
                return DVec3::ZERO;
            }
            let first = match params.direction {
                PrincipalDirection::MaxAbsCurvature => k1.abs() >= k2.abs(),
                PrincipalDirection::MinAbsCurvature => k1.abs() < k2.abs(),
                PrincipalDirection::AcrossAxis { axis }
                | PrincipalDirection::AlongAxis { axis } => {
                    let a = DVec3::from_array(axis);
                    let c = a.normalize_or_zero().cross(curvature.normals[v]);
                    // |c| = sin of the angle between the normal and the axis
                    if c.length().is_nan() || c.length() <= 0.1 {
                        return DVec3::ZERO;
                    }
                    let across = curvature.d1[v].dot(c).abs() >= curvature.d2[v].dot(c).abs();
                    across == matches!(params.direction, PrincipalDirection::AcrossAxis { .. })
                }
            };
            let d = if first {
                curvature.d1[v]
            } else {
                curvature.d2[v]
            };
            if d.is_finite() {
                d.normalize_or_zero()
            } else {
                DVec3::ZERO
            }
        })
        .collect();
    let screen: Vec<DVec3> = mesh
        .positions
        .par_iter()
        .map(|&p| camera.project(p))
        .collect();
    let mut dir = vec![[0.0f32; 2]; gbuffer.tri.len()];
    let min_proj = params.min_projected;
    dir.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let t = gbuffer.tri[y * w + x];
                if t == NO_TRIANGLE {
                    continue;
                }
                let tri = mesh.triangles[t as usize];
                let l = barycentric(&screen, tri, x as f64 + 0.5, y as f64 + 0.5);
                let l = l.map(|v| v.max(0.0));
                let mut refd = DVec3::ZERO;
                let mut sum = DVec3::ZERO;
                for (c, &wgt) in tri.iter().zip(&l) {
                    let d = vdir[*c as usize];
                    if d == DVec3::ZERO {
                        continue;
                    }
                    if refd == DVec3::ZERO {
                        refd = d;
                    }
                    let s = if d.dot(refd) < 0.0 { -1.0 } else { 1.0 };
                    sum += d * (s * wgt);
                }
                let len = sum.length();
                if len.is_nan() || len <= 1e-12 {
                    continue;
                }
                let v = camera.to_view(sum / len);
                let (ix, iy) = (v.x, -v.y);
                let pl = ix.hypot(iy);
                if pl > min_proj && pl > 1e-9 {
                    *out = [(ix / pl) as f32, (iy / pl) as f32];
                }
            }
        });
    Ok(DirectionField {
        width: gbuffer.width,
        height: gbuffer.height,
        dir,
    })
}

// ------------------------------------------------------------------------------------------
// Hatching
// ------------------------------------------------------------------------------------------

/// Parameters of [`hatch`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HatchParams {
    /// Line width in mm.
    pub stroke_width_mm: f64,
    /// Separation of neighbouring lines at black, in mm (the densest hatching).
    pub spacing_dark_mm: f64,
    /// Separation at `highlight_tone` (and for the second family at `cross_tone`), in mm.
    pub spacing_light_mm: f64,
    /// Tones at and above this get no lines (highlights), in (0, 1].
    pub highlight_tone: f32,
    /// Tones below this get a second, perpendicular family (cross-hatching), in [0,
    /// `highlight_tone`]; 0 turns cross-hatching off.
    pub cross_tone: f32,
    /// Direction of the lines without a direction field: degrees counter-clockwise from the
    /// image's right as seen on screen.
    pub angle_deg: f64,
    /// A line stops when it comes closer than `test_ratio · d_sep` to another line, in (0, 1].
    pub test_ratio: f64,
    /// Integration step in mm (at least half a pixel is used).
    pub step_mm: f64,
    /// Lines shorter than this (mm) are dropped.
    pub min_length_mm: f64,
    /// A line stops where its direction turns by more than this many degrees in one step
    /// (singularities of the field), in (0, 90].
    pub max_turn_deg: f64,
    /// Polyline simplification tolerance in mm (Douglas–Peucker; 0 keeps every step).
    pub simplify_mm: f64,
}

impl Default for HatchParams {
    fn default() -> HatchParams {
        HatchParams {
            stroke_width_mm: 0.12,
            spacing_dark_mm: 0.3,
            spacing_light_mm: 1.6,
            highlight_tone: 0.85,
            cross_tone: 0.4,
            angle_deg: 45.0,
            test_ratio: 0.6,
            step_mm: 0.1,
            min_length_mm: 1.0,
            max_turn_deg: 30.0,
            simplify_mm: 0.01,
        }
    }
}

impl HatchParams {
    fn validate(&self) -> Result<(), HatchError> {
        check(
            "stroke_width_mm",
            "> 0 mm",
            self.stroke_width_mm,
            self.stroke_width_mm > 0.0,
        )?;
        check(
            "spacing_dark_mm",
            "> 0 mm",
            self.spacing_dark_mm,
            self.spacing_dark_mm > 0.0,
        )?;
        check(
            "spacing_light_mm",
            "≥ spacing_dark_mm",
            self.spacing_light_mm,
            self.spacing_light_mm >= self.spacing_dark_mm,
        )?;
        let hl = self.highlight_tone as f64;
        check("highlight_tone", "in (0, 1]", hl, hl > 0.0 && hl <= 1.0)?;
        let ct = self.cross_tone as f64;
        check(
            "cross_tone",
            "in [0, highlight_tone]",
            ct,
            ct >= 0.0 && ct <= hl,
        )?;
        check("angle_deg", "finite", self.angle_deg, true)?;
        check(
            "test_ratio",
            "in (0, 1]",
            self.test_ratio,
            self.test_ratio > 0.0 && self.test_ratio <= 1.0,
        )?;
        check("step_mm", "> 0 mm", self.step_mm, self.step_mm > 0.0)?;
        check(
            "min_length_mm",
            "≥ 0 mm",
            self.min_length_mm,
            self.min_length_mm >= 0.0,
        )?;
        check(
            "max_turn_deg",
            "in (0, 90]",
            self.max_turn_deg,
            self.max_turn_deg > 0.0 && self.max_turn_deg <= 90.0,
        )?;
        check(
            "simplify_mm",
            "≥ 0 mm",
            self.simplify_mm,
            self.simplify_mm >= 0.0,
        )?;
        Ok(())
    }

    /// Line separation in mm for a family drawn below tone `limit` (None at and above it).
    pub fn separation_mm(&self, tone: f32, limit: f32) -> Option<f64> {
        if tone.is_nan() || tone >= limit || limit <= 0.0 {
            return None;
        }
        let dark = (1.0 - (tone.max(0.0) / limit)) as f64; // 1 at black, 0 at the limit
        let dens = 1.0 / self.spacing_light_mm
            + dark * (1.0 / self.spacing_dark_mm - 1.0 / self.spacing_light_mm);
        Some(1.0 / dens)
    }
}

/// An accepted sample of a streamline, in the spatial grid.
#[derive(Clone, Copy)]
struct GridPt {
    x: f32,
    y: f32,
    line: u32,
    idx: i32,
}

/// Points of one family in square cells.
struct PointGrid {
    cell: f32,
    gw: usize,
    gh: usize,
    cells: Vec<Vec<GridPt>>,
}

impl PointGrid {
    fn new(w: usize, h: usize, cell: f32) -> PointGrid {
        let gw = ((w as f32 / cell).ceil() as usize).max(1);
        let gh = ((h as f32 / cell).ceil() as usize).max(1);
        PointGrid {
            cell,
            gw,
            gh,
            cells: vec![Vec::new(); gw * gh],
        }
    }

    fn cell_of(&self, x: f32, y: f32) -> (usize, usize) {
        let cx = ((x / self.cell).floor().max(0.0) as usize).min(self.gw - 1);
        let cy = ((y / self.cell).floor().max(0.0) as usize).min(self.gh - 1);
        (cx, cy)
    }

    fn insert(&mut self, p: GridPt) {
        let (cx, cy) = self.cell_of(p.x, p.y);
        self.cells[cy * self.gw + cx].push(p);
    }

    /// Remove the points of `line` (they are the last ones of their cells).
    fn remove_line(&mut self, pts: &[[f32; 2]], line: u32) {
        for p in pts {
            let (cx, cy) = self.cell_of(p[0], p[1]);
            let c = &mut self.cells[cy * self.gw + cx];
            while c.last().is_some_and(|q| q.line == line) {
                c.pop();
            }
        }
    }

    /// Whether a point lies within `r` of `(x, y)`, ignoring the points of line `own` whose
    /// index is within `gap` of `idx`.
    fn blocked(&self, x: f32, y: f32, r: f32, own: u32, idx: i32, gap: i32) -> bool {
        let r2 = r * r;
        let (cx0, cy0) = self.cell_of(x - r, y - r);
        let (cx1, cy1) = self.cell_of(x + r, y + r);
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                for q in &self.cells[cy * self.gw + cx] {
                    let (dx, dy) = (q.x - x, q.y - y);
                    if dx * dx + dy * dy < r2 && !(q.line == own && (q.idx - idx).abs() <= gap) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// The line field that drives one family.
struct Family<'a> {
    tone: &'a ToneImage,
    field: Option<&'a DirectionField>,
    /// Constant direction without a field.
    fixed: [f32; 2],
    /// Rotate the field by 90° (second family).
    rotate: bool,
    /// Tones below this are drawn.
    limit: f32,
    params: &'a HatchParams,
    px_per_mm: f64,
}

impl Family<'_> {
    fn tone_at(&self, x: f32, y: f32) -> Option<f32> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (i, j) = (x as usize, y as usize);
        if i >= self.tone.width as usize || j >= self.tone.height as usize {
            return None;
        }
        let t = self.tone.tone[j * self.tone.width as usize + i];
        if t.is_nan() { None } else { Some(t) }
    }

    /// Separation in px at a point inside the family's range.
    fn dsep(&self, x: f32, y: f32) -> Option<f32> {
        let t = self.tone_at(x, y)?;
        self.params
            .separation_mm(t, self.limit)
            .map(|d| (d * self.px_per_mm) as f32)
    }

    /// The line direction at `(x, y)`, signed to agree with `reference` (when non-zero).
    fn dir(&self, x: f32, y: f32, reference: [f32; 2]) -> Option<[f32; 2]> {
        let d = match self.field {
            None => self.fixed,
            Some(f) => {
                let (w, h) = (f.width as usize, f.height as usize);
                let (gx, gy) = (x - 0.5, y - 0.5);
                let (i0, j0) = (gx.floor(), gy.floor());
                let (fx, fy) = (gx - i0, gy - j0);
                let (i0, j0) = (i0 as isize, j0 as isize);
                // the reference in the field's own frame (undo the family's rotation)
                let mut r = if self.rotate {
                    [reference[1], -reference[0]]
                } else {
                    reference
                };
                let mut s = [0.0f32; 2];
                let mut wsum = 0.0f32;
                for (dj, wy) in [(0isize, 1.0 - fy), (1, fy)] {
                    for (di, wx) in [(0isize, 1.0 - fx), (1, fx)] {
                        let (i, j) = (i0 + di, j0 + dj);
                        if i < 0 || j < 0 || i as usize >= w || j as usize >= h {
                            continue;
                        }
                        let v = f.dir[j as usize * w + i as usize];
                        let wt = wx * wy;
                        if (v[0] == 0.0 && v[1] == 0.0) || wt <= 0.0 {
                            continue;
                        }
                        if r == [0.0, 0.0] {
                            r = v;
                        }
                        let sg = if v[0] * r[0] + v[1] * r[1] < 0.0 {
                            -1.0
                        } else {
                            1.0
                        };
                        s[0] += sg * wt * v[0];
                        s[1] += sg * wt * v[1];
                        wsum += wt;
                    }
                }
                if wsum < 0.5 {
                    return None;
                }
                let l = s[0].hypot(s[1]);
                if l.is_nan() || l <= 1e-6 {
                    return None;
                }
                [s[0] / l, s[1] / l]
            }
        };
        let d = if self.rotate { [-d[1], d[0]] } else { d };
        if d[0] * reference[0] + d[1] * reference[1] < 0.0 {
            Some([-d[0], -d[1]])
        } else {
            Some(d)
        }
    }
}

/// Douglas–Peucker simplification of a polyline with tolerance `tol` px.
fn simplify(pts: &[[f32; 2]], tol: f32) -> Vec<[f32; 2]> {
    if pts.len() < 3 || tol <= 0.0 {
        return pts.to_vec();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0usize, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (p, q) = (pts[a], pts[b]);
        let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
        let ll = ex * ex + ey * ey;
        let mut worst = (0.0f32, a);
        for (k, r) in pts.iter().enumerate().take(b).skip(a + 1) {
            let (qx, qy) = (r[0] - p[0], r[1] - p[1]);
            let t = if ll > 0.0 {
                ((qx * ex + qy * ey) / ll).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (qx - t * ex).hypot(qy - t * ey);
            if d > worst.0 {
                worst = (d, k);
            }
        }
        if worst.0 > tol {
            keep[worst.1] = true;
            stack.push((a, worst.1));
            stack.push((worst.1, b));
        }
    }
    pts.iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

/// Trace one family of evenly spaced streamlines.
fn trace_family(fam: &Family) -> Vec<Vec<[f32; 2]>> {
    let p = fam.params;
    let (w, h) = (fam.tone.width as usize, fam.tone.height as usize);
    let step = ((p.step_mm * fam.px_per_mm) as f32).max(0.5);
    let dmin = (p.spacing_dark_mm * fam.px_per_mm) as f32;
    let ratio = p.test_ratio as f32;
    let min_len = (p.min_length_mm * fam.px_per_mm) as f32;
    let cos_turn = (p.max_turn_deg.to_radians().cos()) as f32;
    let mut grid = PointGrid::new(w, h, (dmin * ratio).max(2.0));
    // own points closer than this along the line are not a collision
    let gap = ((2.0 * (p.spacing_light_mm * fam.px_per_mm) as f32) / step).ceil() as i32 + 2;
    // a guard against endless loops: no line is longer than 16 × the image's perimeter
    let max_steps = ((8 * (w + h)) as f32 / step * 4.0).min(1.0e7) as usize;

    let mut lines: Vec<Vec<[f32; 2]>> = Vec::new();
    let mut next_id: u32 = 0;

    let valid_seed = |grid: &PointGrid, x: f32, y: f32| -> bool {
        match fam.dsep(x, y) {
            Some(d) => {
                fam.dir(x, y, [0.0, 0.0]).is_some() && !grid.blocked(x, y, d, u32::MAX, 0, 0)
            }
            None => false,
        }
    };

    let trace = |grid: &mut PointGrid, id: u32, sx: f32, sy: f32| -> Option<Vec<[f32; 2]>> {
        let d0 = fam.dir(sx, sy, [0.0, 0.0])?;
        grid.insert(GridPt {
            x: sx,
            y: sy,
            line: id,
            idx: 0,
        });
        let mut halves: [Vec<[f32; 2]>; 2] = [Vec::new(), Vec::new()];
        for (half, sign) in halves.iter_mut().zip([1i32, -1]) {
            let mut pos = [sx, sy];
            let mut refd = if sign > 0 { d0 } else { [-d0[0], -d0[1]] };
            let mut idx = 0i32;
            for _ in 0..max_steps {
                let Some(a) = fam.dir(pos[0], pos[1], refd) else {
                    break;
                };
                let mid = [pos[0] + 0.5 * step * a[0], pos[1] + 0.5 * step * a[1]];
                let Some(b) = fam.dir(mid[0], mid[1], a) else {
                    break;
                };
                if b[0] * refd[0] + b[1] * refd[1] < cos_turn {
                    break;
                }
                let q = [pos[0] + step * b[0], pos[1] + step * b[1]];
                let Some(ds) = fam.dsep(q[0], q[1]) else {
                    break;
                };
                if grid.blocked(q[0], q[1], ratio * ds, id, idx + sign, gap) {
                    break;
                }
                idx += sign;
                grid.insert(GridPt {
                    x: q[0],
                    y: q[1],
                    line: id,
                    idx,
                });
                half.push(q);
                pos = q;
                refd = b;
            }
        }
        let [fwd, bwd] = halves;
        let mut pts: Vec<[f32; 2]> = bwd.into_iter().rev().collect();
        pts.push([sx, sy]);
        pts.extend(fwd);
        let len = (pts.len().saturating_sub(1)) as f32 * step;
        if len < min_len || pts.len() < 2 {
            grid.remove_line(&pts, id);
            return None;
        }
        Some(pts)
    };

    let lattice = (0.5 * dmin).max(1.0);
    let (nx, ny) = (
        (w as f32 / lattice).ceil() as usize,
        (h as f32 / lattice).ceil() as usize,
    );
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = ((i as f32 + 0.5) * lattice, (j as f32 + 0.5) * lattice);
            if !valid_seed(&grid, x, y) {
                continue;
            }
            let id = next_id;
            next_id += 1;
            let Some(first) = trace(&mut grid, id, x, y) else {
                continue;
            };
            let mut queue = std::collections::VecDeque::new();
            queue.push_back(lines.len());
            lines.push(first);
            while let Some(li) = queue.pop_front() {
                let n = lines[li].len();
                for k in 0..n {
                    let pt = lines[li][k];
                    let (a, b) = (
                        lines[li][k.saturating_sub(1)],
                        lines[li][(k + 1).min(n - 1)],
                    );
                    let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
                    let tl = tx.hypot(ty);
                    if tl.is_nan() || tl <= 0.0 {
                        continue;
                    }
                    let Some(ds) = fam.dsep(pt[0], pt[1]) else {
                        continue;
                    };
                    let nrm = [-ty / tl, tx / tl];
                    for s in [1.0f32, -1.0] {
                        let c = [pt[0] + s * ds * nrm[0], pt[1] + s * ds * nrm[1]];
                        if !valid_seed(&grid, c[0], c[1]) {
                            continue;
                        }
                        let id = next_id;
                        next_id += 1;
                        if let Some(line) = trace(&mut grid, id, c[0], c[1]) {
                            queue.push_back(lines.len());
                            lines.push(line);
                        }
                    }
                }
            }
        }
    }
    lines
}

/// Hatch `tone` (px per mm `px_per_mm`) with evenly spaced streamlines (see the module
/// documentation): along `field` when given (it must have the tone image's size), otherwise
/// at `params.angle_deg`; a second, perpendicular family below `params.cross_tone`.
/// Deterministic and independent of the number of threads.
pub fn hatch(
    tone: &ToneImage,
    px_per_mm: f64,
    field: Option<&DirectionField>,
    params: &HatchParams,
) -> Result<VectorDrawing, HatchError> {
    hatch_with_cross_field(tone, px_per_mm, field, None, params)
}

/// [`hatch`] with the cross-hatching family along its own field `cross` (e.g. the other
/// principal direction) instead of perpendicular to the first family in the image. `None`
/// for `cross` means perpendicular to `field` (or to the fixed angle).
pub fn hatch_with_cross_field(
    tone: &ToneImage,
    px_per_mm: f64,
    field: Option<&DirectionField>,
    cross: Option<&DirectionField>,
    params: &HatchParams,
) -> Result<VectorDrawing, HatchError> {
    check_tone(tone, px_per_mm)?;
    params.validate()?;
    for f in [field, cross].into_iter().flatten() {
        if f.width != tone.width
            || f.height != tone.height
            || f.dir.len() != f.width as usize * f.height as usize
        {
            return Err(HatchError::FieldSize {
                field_width: f.width,
                field_height: f.height,
                len: f.dir.len(),
                width: tone.width,
                height: tone.height,
            });
        }
    }
    let a = params.angle_deg.to_radians();
    let fixed = [a.cos() as f32, -a.sin() as f32];
    let first = Family {
        tone,
        field,
        fixed,
        rotate: false,
        limit: params.highlight_tone,
        params,
        px_per_mm,
    };
    let second = match cross {
        Some(c) => Family {
            field: Some(c),
            limit: params.cross_tone,
            ..first
        },
        None => Family {
            rotate: true,
            limit: params.cross_tone,
            ..first
        },
    };
    let (l1, l2) = rayon::join(
        || trace_family(&first),
        || {
            if params.cross_tone > 0.0 {
                trace_family(&second)
            } else {
                Vec::new()
            }
        },
    );
    let width = (params.stroke_width_mm * px_per_mm) as f32;
    let tol = (params.simplify_mm * px_per_mm) as f32;
    let mut out = VectorDrawing::new(tone.width, tone.height, px_per_mm);
    out.strokes = l1
        .into_iter()
        .chain(l2)
        .map(|pts| Stroke {
            points: simplify(&pts, tol),
            width,
        })
        .collect();
    Ok(out)
}

/// Hatching along a projected principal curvature direction: [`principal_direction_field`]
/// for `field_params.direction` (the first family) and for its complement
/// ([`PrincipalDirection::other`], the cross-hatching family), then
/// [`hatch_with_cross_field`] with the camera's px per mm. `tone` must have the camera's
/// image size.
pub fn hatch_principal(
    mesh: &Mesh,
    camera: &Camera,
    gbuffer: &GBuffer,
    curvature: &Curvature,
    tone: &ToneImage,
    field_params: &PrincipalFieldParams,
    params: &HatchParams,
) -> Result<VectorDrawing, HatchError> {
    let field = principal_direction_field(mesh, camera, gbuffer, curvature, field_params)?;
    let cross = if params.cross_tone > 0.0 {
        let other = PrincipalFieldParams {
            direction: field_params.direction.other(),
            ..*field_params
        };
        Some(principal_direction_field(
            mesh, camera, gbuffer, curvature, &other,
        )?)
    } else {
        None
    };
    hatch_with_cross_field(tone, camera.px_per_mm, Some(&field), cross.as_ref(), params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::curvature::{CurvatureParams, principal_curvatures};
    use crate::render::camera::View;
    use crate::render::raster::rasterize;

    fn constant(w: u32, h: u32, g: f32) -> ToneImage {
        ToneImage {
            width: w,
            height: h,
            tone: vec![g; (w * h) as usize],
        }
    }

    fn ramp(w: u32, h: u32, t0: f32, t1: f32) -> ToneImage {
        let mut img = constant(w, h, 0.0);
        for y in 0..h {
            for x in 0..w {
                img.tone[(y * w + x) as usize] = t0 + (t1 - t0) * (x as f32 + 0.5) / w as f32;
            }
        }
        img
    }

    /// Separable Gaussian blur, normalised at the borders.
    fn blur(img: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f32> {
        let r = (3.0 * sigma).ceil() as isize;
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let pass = |src: &[f32], horizontal: bool| -> Vec<f32> {
            let mut dst = vec![0.0f32; w * h];
            for y in 0..h {
                for x in 0..w {
                    let (mut s, mut ws) = (0.0f64, 0.0f64);
                    for (o, kv) in (-r..=r).zip(&k) {
                        let (xx, yy) = if horizontal {
                            (x as isize + o, y as isize)
                        } else {
                            (x as isize, y as isize + o)
                        };
                        if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                            continue;
                        }
                        s += kv * src[yy as usize * w + xx as usize] as f64;
                        ws += kv;
                    }
                    dst[y * w + x] = (s / ws) as f32;
                }
            }
            dst
        };
        let a = pass(img, true);
        pass(&a, false)
    }

    fn nn_distances(dots: &[Dot]) -> Vec<f64> {
        dots.iter()
            .enumerate()
            .map(|(i, a)| {
                dots.iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, b)| ((a.x - b.x) as f64).hypot((a.y - b.y) as f64))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    fn mean_cv(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
        (m, var.sqrt() / m)
    }

    #[test]
    fn stipple_count_per_area_follows_darkness() {
        let p = StippleParams {
            dot_diameter_mm: 0.4,
            iterations: 5,
            ..Default::default()
        };
        let ppm = 10.0;
        let area_mm2 = 20.0 * 20.0;
        let mut per = Vec::new();
        for g in [0.1f32, 0.3, 0.5, 0.7, 0.9] {
            let d = stipple(&constant(200, 200, g), ppm, &p).unwrap();
            let expected = area_mm2 * (1.0 - g as f64) / (std::f64::consts::PI * 0.04);
            assert!(
                ((d.dots.len() as f64) - expected).abs() <= 1.0,
                "{g}: {}",
                d.dots.len()
            );
            per.push(d.dots.len() as f64 / area_mm2 / (1.0 - g as f64));
        }
        for v in &per {
            assert!((v / per[0] - 1.0).abs() < 0.02, "{per:?}");
        }
        // every dot inside the image
        let d = stipple(&constant(200, 200, 0.5), ppm, &p).unwrap();
        assert!(
            d.dots
                .iter()
                .all(|q| q.x >= 0.0 && q.y >= 0.0 && q.x <= 200.0 && q.y <= 200.0)
        );
    }

    #[test]
    fn stipple_converges_to_a_centroidal_blue_noise_set() {
        let p = StippleParams {
            dot_diameter_mm: 0.5,
            iterations: 80,
            ..Default::default()
        };
        let d = stipple(&constant(300, 300, 0.5), 10.0, &p).unwrap();
        let nn = nn_distances(&d.dots);
        let (m, cv) = mean_cv(&nn);
        // hexagonal spacing for the dot density
        let dens = d.dots.len() as f64 / (300.0 * 300.0);
        let hex = (2.0 / (3f64.sqrt() * dens)).sqrt();
        eprintln!(
            "dots {} nn mean {m:.3} px (hex {hex:.3}) cv {cv:.4}",
            d.dots.len()
        );
        assert!(cv < 0.1, "cv {cv}");
        assert!(m > 0.85 * hex && m < 1.02 * hex, "mean nn {m} vs hex {hex}");
        // random initial points only: much less regular
        let p0 = StippleParams { iterations: 0, ..p };
        let d0 = stipple(&constant(300, 300, 0.5), 10.0, &p0).unwrap();
        let (_, cv0) = mean_cv(&nn_distances(&d0.dots));
        assert!(cv0 > 2.0 * cv, "cv0 {cv0}");
    }

    #[test]
    fn multiresolution_and_split_pixels_converge_too() {
        // large dots: one coarse grid first (the multi-resolution path)
        let big = StippleParams {
            dot_diameter_mm: 0.8,
            ..Default::default()
        };
        let d = stipple(&constant(600, 600, 0.5), 10.0, &big).unwrap();
        let (_, cv) = mean_cv(&nn_distances(&d.dots));
        let single = stipple(
            &constant(600, 600, 0.5),
            10.0,
            &StippleParams {
                multiresolution: false,
                ..big
            },
        )
        .unwrap();
        let (_, cv1) = mean_cv(&nn_distances(&single.dots));
        eprintln!("multi-resolution cv {cv:.4}, single grid cv {cv1:.4}");
        assert!(cv < 0.1 && cv1 < 0.1, "{cv} {cv1}");
        // tiny dots (3 px across, 7 px² per dot in black): pixels are split for the
        // relaxation, so the dots do not lock onto the pixel lattice
        let small = StippleParams {
            dot_diameter_mm: 0.3,
            ..Default::default()
        };
        let d = stipple(&constant(200, 200, 0.0), 10.0, &small).unwrap();
        let (m, cv) = mean_cv(&nn_distances(&d.dots));
        let frac: Vec<f64> = d.dots.iter().map(|q| (q.x as f64).fract()).collect();
        let (fm, _) = mean_cv(&frac);
        eprintln!(
            "black, 3 px dots: {} dots, nn {m:.3} px, cv {cv:.4}",
            d.dots.len()
        );
        assert!(cv < 0.1, "{cv}");
        assert!(
            (fm - 0.5).abs() < 0.05,
            "sub-pixel positions are not uniform: {fm}"
        );
    }

    #[test]
    fn stipple_reproduces_a_ramp() {
        let (w, h) = (400u32, 200u32);
        let target = ramp(w, h, 0.15, 0.85);
        let p = StippleParams {
            dot_diameter_mm: 0.5,
            iterations: 50,
            ..Default::default()
        };
        let ppm = 10.0;
        let d = stipple(&target, ppm, &p).unwrap();
        // monotone: dot counts in 8 vertical bands decrease towards the light end
        let mut bands = [0usize; 8];
        for q in &d.dots {
            bands[((q.x / w as f32 * 8.0) as usize).min(7)] += 1;
        }
        assert!(bands.windows(2).all(|b| b[0] > b[1]), "{bands:?}");
        // blurred drawing vs the target, away from the borders
        let img = d.rasterize();
        let mean_dark = 0.5;
        let r_px = 0.25 * ppm;
        let sigma = (std::f64::consts::PI * r_px * r_px / mean_dark).sqrt();
        let b = blur(&img.tone, w as usize, h as usize, sigma);
        let m = (3.0 * sigma).ceil() as usize;
        let (mut err, mut cnt) = (0.0f64, 0usize);
        let mut cols = vec![(0.0f64, 0usize); w as usize];
        for y in m..h as usize - m {
            for (x, col) in cols.iter_mut().enumerate().take(w as usize - m).skip(m) {
                let k = y * w as usize + x;
                err += (b[k] - target.tone[k]).abs() as f64;
                cnt += 1;
                col.0 += b[k] as f64;
                col.1 += 1;
            }
        }
        let mae = err / cnt as f64;
        eprintln!(
            "ramp: {} dots, blur sigma {sigma:.2} px, MAE {mae:.4}",
            d.dots.len()
        );
        assert!(mae < 0.05, "mae {mae}");
        // the column means rise (in steps of 20 px, through the blur noise)
        let means: Vec<f64> = cols[m..w as usize - m]
            .chunks(20)
            .map(|c| c.iter().map(|v| v.0 / v.1 as f64).sum::<f64>() / c.len() as f64)
            .collect();
        assert!(means.windows(2).all(|p| p[1] > p[0]), "{means:?}");
    }

    #[test]
    fn stippling_keeps_to_the_object() {
        // a disc of tone 0.4 on background
        let (w, h) = (120u32, 120u32);
        let mut img = ToneImage::empty(w, h);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 + 0.5 - 60.0, y as f32 + 0.5 - 60.0);
                if dx.hypot(dy) < 50.0 {
                    img.tone[(y * w + x) as usize] = 0.4;
                }
            }
        }
        let d = stipple(&img, 5.0, &StippleParams::default()).unwrap();
        assert!(!d.dots.is_empty());
        for q in &d.dots {
            let r = (q.x - 60.0).hypot(q.y - 60.0);
            assert!(r < 50.71, "dot at radius {r}");
        }
        let ds = stipple(
            &img,
            5.0,
            &StippleParams {
                size_by_density: true,
                ..Default::default()
            },
        )
        .unwrap();
        let rr = 0.15 * 5.0;
        assert!(
            ds.dots
                .iter()
                .all(|q| q.r >= 0.5 * rr - 1e-4 && q.r <= 1.5 * rr + 1e-4)
        );
    }

    #[test]
    fn rasterized_shapes_have_their_area() {
        let mut d = VectorDrawing::new(60, 40, 4.0);
        d.dots.push(Dot {
            x: 15.3,
            y: 20.1,
            r: 4.0,
        });
        let ink: f64 = d.rasterize().tone.iter().map(|t| 1.0 - *t as f64).sum();
        let disc = std::f64::consts::PI * 16.0;
        assert!((ink - disc).abs() / disc < 0.01, "{ink} vs {disc}");
        let mut s = VectorDrawing::new(60, 40, 4.0);
        s.strokes.push(Stroke {
            points: vec![[10.0, 10.0], [40.0, 30.0], [50.0, 10.0]],
            width: 2.0,
        });
        let ink: f64 = s.rasterize().tone.iter().map(|t| 1.0 - *t as f64).sum();
        let len = s.strokes[0].length();
        let capsule = len * 2.0 + std::f64::consts::PI;
        assert!((ink - capsule).abs() / capsule < 0.05, "{ink} vs {capsule}");
        let g = s.to_gray8();
        assert_eq!(g.len(), 60 * 40);
        assert_eq!(g[0], 255);
        assert_eq!(g[20 * 60 + 25], 0);
    }

    #[test]
    fn svg_is_true_to_scale_and_well_formed() {
        let tone = ramp(100, 80, 0.2, 0.9);
        let mut d = stipple(&tone, 4.0, &StippleParams::default()).unwrap();
        let h = hatch(&tone, 4.0, None, &HatchParams::default()).unwrap();
        d.strokes = h.strokes;
        assert!(!d.dots.is_empty() && !d.strokes.is_empty());
        let svg = d.to_svg(Some([255, 255, 255]));
        assert!(svg.starts_with("<?xml version=\"1.0\""));
        assert!(svg.contains("width=\"25mm\" height=\"20mm\" viewBox=\"0 0 100 80\""));
        assert!(
            svg.contains("<rect x=\"0\" y=\"0\" width=\"100\" height=\"80\" fill=\"#ffffff\"/>")
        );
        assert_eq!(svg.matches("<circle ").count(), d.dots.len());
        assert_eq!(svg.matches("<polyline ").count(), d.strokes.len());
        assert!(svg.contains("stroke-linecap=\"round\""));
        assert!(svg.trim_end().ends_with("</svg>"));
        // balanced: every opened element is closed
        let opens = svg.matches("<g ").count() + svg.matches("<svg ").count();
        let closes = svg.matches("</g>").count() + svg.matches("</svg>").count();
        assert_eq!(opens, closes);
        let self_closed = svg.matches("/>").count();
        assert_eq!(self_closed, d.dots.len() + d.strokes.len() + 1);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        assert!(!d.to_svg(None).contains("<rect"));
        // the same drawing, the same text
        assert_eq!(svg, d.to_svg(Some([255, 255, 255])));
        assert_eq!(num(-0.0001, 2), "0");
        assert_eq!(num(12.5, 2), "12.5");
        assert_eq!(num(3.0, 2), "3");
    }

    #[test]
    fn fixed_angle_hatching_follows_the_angle_and_the_tone() {
        let (w, h) = (300u32, 200u32);
        let ppm = 8.0;
        let tone = ramp(w, h, 0.0, 1.0);
        let p = HatchParams {
            cross_tone: 0.0,
            ..Default::default()
        };
        let d = hatch(&tone, ppm, None, &p).unwrap();
        assert!(!d.strokes.is_empty());
        let min_len = p.min_length_mm * ppm;
        for s in &d.strokes {
            assert!(s.length() >= min_len - 1e-3);
            assert!((s.width as f64 - p.stroke_width_mm * ppm).abs() < 1e-5);
            for seg in s.points.windows(2) {
                let (dx, dy) = (seg[1][0] - seg[0][0], seg[1][1] - seg[0][1]);
                // 45° counter-clockwise on screen: dx = −dy
                let ang = (-dy as f64).atan2(dx as f64).to_degrees().rem_euclid(180.0);
                assert!((ang - 45.0).abs() < 0.5, "{ang}");
            }
            // nothing in the highlights
            for q in &s.points {
                assert!((q[0] as f64) < p.highlight_tone as f64 * w as f64 + 2.0);
            }
        }
        // darker → more line length per area: compare two bands
        let band_len = |x0: f32, x1: f32| -> f64 {
            d.strokes
                .iter()
                .flat_map(|s| s.points.windows(2))
                .filter(|g| {
                    let cx = 0.5 * (g[0][0] + g[1][0]);
                    cx >= x0 && cx < x1
                })
                .map(|g| ((g[1][0] - g[0][0]) as f64).hypot((g[1][1] - g[0][1]) as f64))
                .sum()
        };
        let dark = band_len(30.0, 90.0);
        let light = band_len(150.0, 210.0);
        assert!(dark > 1.5 * light, "{dark} vs {light}");
        // with cross-hatching there are lines at −45° in the dark part only
        let dc = hatch(&tone, ppm, None, &HatchParams::default()).unwrap();
        let cross: Vec<&Stroke> = dc
            .strokes
            .iter()
            .filter(|s| {
                let (a, b) = (s.points[0], s.points[s.points.len() - 1]);
                (b[0] - a[0]) * (b[1] - a[1]) > 0.0
            })
            .collect();
        assert!(!cross.is_empty());
        for s in cross {
            for q in &s.points {
                assert!((q[0] as f64) < 0.4 * w as f64 + 2.0);
            }
        }
    }

    #[test]
    fn strokes_stop_where_the_field_or_the_object_ends() {
        let (w, h) = (200u32, 150u32);
        let mut tone = constant(w, h, 0.3);
        // background on the right
        for y in 0..h {
            for x in 150..w {
                tone.tone[(y * w + x) as usize] = f32::NAN;
            }
        }
        let mut field = DirectionField::constant(w, h, 30.0);
        // no direction in a square hole
        for y in 50..100 {
            for x in 50..100 {
                field.dir[(y * w + x) as usize] = [0.0, 0.0];
            }
        }
        let d = hatch(&tone, 8.0, Some(&field), &HatchParams::default()).unwrap();
        assert!(d.strokes.len() > 20);
        for s in &d.strokes {
            for q in &s.points {
                assert!(q[0] < 151.0, "{q:?}");
                let inside = q[0] > 51.0 && q[0] < 99.0 && q[1] > 51.0 && q[1] < 99.0;
                assert!(!inside, "{q:?}");
            }
        }
    }

    #[test]
    fn line_separation_follows_the_tone() {
        let p = HatchParams::default();
        let s0 = p.separation_mm(0.0, 0.85).unwrap();
        let s1 = p.separation_mm(0.5, 0.85).unwrap();
        assert!((s0 - p.spacing_dark_mm).abs() < 1e-9);
        assert!(s1 > s0 && s1 < p.spacing_light_mm);
        assert!(p.separation_mm(0.85, 0.85).is_none());
        assert!(p.separation_mm(0.9, 0.85).is_none());
        // evenly spaced: a uniform tone gives parallel lines close to d_sep apart
        let tone = constant(200, 200, 0.5);
        let ppm = 10.0;
        let q = HatchParams {
            angle_deg: 0.0,
            cross_tone: 0.0,
            ..Default::default()
        };
        let d = hatch(&tone, ppm, None, &q).unwrap();
        let mut ys: Vec<f32> = d
            .strokes
            .iter()
            .filter(|s| s.length() > 150.0)
            .map(|s| s.points[0][1])
            .collect();
        ys.sort_by(f32::total_cmp);
        let gaps: Vec<f64> = ys.windows(2).map(|g| (g[1] - g[0]) as f64).collect();
        let want = q.separation_mm(0.5, q.highlight_tone).unwrap() * ppm;
        let (m, _) = mean_cv(&gaps);
        assert!(ys.len() > 10);
        assert!((m - want).abs() / want < 0.05, "gap {m} vs d_sep {want}");
    }

    fn cylinder_scene() -> (Mesh, Camera, GBuffer, Curvature, ToneImage) {
        let mesh = crate::synth::cylinder(30.0, 80.0, 256, 64, false);
        let camera = Camera::fit(&mesh.positions, View::Front, 6.0, 2.0).unwrap();
        let screen: Vec<DVec3> = mesh.positions.iter().map(|&p| camera.project(p)).collect();
        let g = rasterize(&screen, &mesh.triangles, camera.width, camera.height);
        let curv = principal_curvatures(&mesh, &CurvatureParams::default()).unwrap();
        // a Lambert-like tone from the view-space x of the surface (light from the left)
        let mut tone = ToneImage::empty(camera.width, camera.height);
        let cx = camera.width as f32 / 2.0;
        for y in 0..camera.height {
            for x in 0..camera.width {
                let k = g.index(x, y);
                if g.tri[k] != NO_TRIANGLE {
                    let u = (x as f32 + 0.5 - cx) / (30.0 * 6.0);
                    tone.tone[k] = (0.45 + 0.4 * u).clamp(0.0, 1.0);
                }
            }
        }
        (mesh, camera, g, curv, tone)
    }

    #[test]
    fn principal_hatching_on_a_cylinder_is_circumferential() {
        let (mesh, camera, g, curv, tone) = cylinder_scene();
        let field =
            principal_direction_field(&mesh, &camera, &g, &curv, &PrincipalFieldParams::default())
                .unwrap();
        // the field itself: horizontal in the image (circumferential)
        let mut worst = 0.0f64;
        let mut defined = 0usize;
        for (k, d) in field.dir.iter().enumerate() {
            if g.tri[k] == NO_TRIANGLE {
                assert_eq!(*d, [0.0, 0.0]);
                continue;
            }
            if *d != [0.0, 0.0] {
                defined += 1;
                worst = worst.max((d[1] as f64).abs().asin().to_degrees());
            }
        }
        assert!(defined as f64 > 0.95 * g.tri.iter().filter(|&&t| t != NO_TRIANGLE).count() as f64);
        assert!(worst < 2.0, "field deviates by {worst}°");
        let p = HatchParams {
            cross_tone: 0.0,
            ..Default::default()
        };
        let d = hatch_principal(
            &mesh,
            &camera,
            &g,
            &curv,
            &tone,
            &PrincipalFieldParams::default(),
            &p,
        )
        .unwrap();
        assert!(d.strokes.len() > 20);
        let (mut tot, mut dev) = (0.0f64, 0.0f64);
        let mut max_dev = 0.0f64;
        for s in &d.strokes {
            for seg in s.points.windows(2) {
                let (dx, dy) = (
                    (seg[1][0] - seg[0][0]) as f64,
                    (seg[1][1] - seg[0][1]) as f64,
                );
                let l = dx.hypot(dy);
                let a = dy.abs().atan2(dx.abs()).to_degrees();
                tot += l;
                dev += l * a;
                max_dev = max_dev.max(a);
            }
        }
        let mean = dev / tot;
        eprintln!(
            "cylinder: {} strokes, mean deviation {mean:.3}°, max {max_dev:.3}°",
            d.strokes.len()
        );
        assert!(mean < 1.0 && max_dev < 5.0, "mean {mean}° max {max_dev}°");
        // strokes stay on the object
        for s in &d.strokes {
            for q in &s.points {
                let (x, y) = (q[0] as u32, q[1] as u32);
                assert!(
                    g.tri[g.index(x.min(camera.width - 1), y.min(camera.height - 1))]
                        != NO_TRIANGLE
                );
            }
        }
        // the other family is axial (vertical); by curvature magnitude the same holds here
        let centre = (camera.width / 2, camera.height / 2);
        for (direction, vertical) in [
            (PrincipalDirection::MinAbsCurvature, true),
            (
                PrincipalDirection::AlongAxis {
                    axis: [0.0, 0.0, 2.0],
                },
                true,
            ),
            (PrincipalDirection::MaxAbsCurvature, false),
        ] {
            let f = principal_direction_field(
                &mesh,
                &camera,
                &g,
                &curv,
                &PrincipalFieldParams {
                    direction,
                    ..Default::default()
                },
            )
            .unwrap();
            let a = f.get(centre.0, centre.1);
            let (along, across) = if vertical { (a[1], a[0]) } else { (a[0], a[1]) };
            assert!(
                across.abs() < 0.02 && (along.abs() - 1.0).abs() < 1e-3,
                "{direction:?}: {a:?}"
            );
        }
        let zero_axis = PrincipalFieldParams {
            direction: PrincipalDirection::AcrossAxis { axis: [0.0; 3] },
            ..Default::default()
        };
        assert!(principal_direction_field(&mesh, &camera, &g, &curv, &zero_axis).is_err());
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let tone = ramp(240, 160, 0.1, 0.95);
        let (mesh, camera, g, curv, ctone) = cylinder_scene();
        // split pixels, the full grid and one coarse grid all take part
        let sp = StippleParams {
            dot_diameter_mm: 0.6,
            size_by_density: true,
            ..Default::default()
        };
        let run = || {
            let s = stipple(&tone, 10.0, &sp).unwrap();
            let h = hatch(&tone, 6.0, None, &HatchParams::default()).unwrap();
            let c = hatch_principal(
                &mesh,
                &camera,
                &g,
                &curv,
                &ctone,
                &PrincipalFieldParams::default(),
                &HatchParams::default(),
            )
            .unwrap();
            (s.to_svg(None), h.to_svg(None), c.to_svg(None), s.to_gray8())
        };
        let results: Vec<_> = [1usize, 2, 3]
            .iter()
            .map(|&n| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
                    .install(run)
            })
            .collect();
        assert!(results.windows(2).all(|r| r[0] == r[1]));
        // and another seed gives other dots
        let a = stipple(&tone, 10.0, &sp).unwrap();
        let b = stipple(&tone, 10.0, &StippleParams { seed: 7, ..sp }).unwrap();
        assert_eq!(a.dots.len(), b.dots.len());
        assert_ne!(a.dots, b.dots);
    }

    #[test]
    fn bad_input_is_an_error() {
        let t = constant(10, 10, 0.5);
        assert!(matches!(
            stipple(&t, 0.0, &StippleParams::default()),
            Err(HatchError::BadPxPerMm(_))
        ));
        let bad = StippleParams {
            dot_diameter_mm: -1.0,
            ..Default::default()
        };
        assert!(matches!(
            stipple(&t, 1.0, &bad),
            Err(HatchError::BadParameter { .. })
        ));
        let tiny = StippleParams {
            dot_diameter_mm: 1e-6,
            ..Default::default()
        };
        assert!(matches!(
            stipple(&t, 1.0, &tiny),
            Err(HatchError::TooManyDots(_))
        ));
        let short = ToneImage {
            width: 10,
            height: 10,
            tone: vec![0.5; 5],
        };
        assert!(matches!(
            stipple(&short, 1.0, &StippleParams::default()),
            Err(HatchError::ToneSize { .. })
        ));
        let f = DirectionField::constant(5, 5, 0.0);
        assert!(matches!(
            hatch(&t, 1.0, Some(&f), &HatchParams::default()),
            Err(HatchError::FieldSize { .. })
        ));
        let hp = HatchParams {
            spacing_light_mm: 0.1,
            ..Default::default()
        };
        assert!(matches!(
            hatch(&t, 1.0, None, &hp),
            Err(HatchError::BadParameter { .. })
        ));
        // empty and white images give empty drawings
        let white = constant(50, 50, 1.0);
        assert!(
            stipple(&white, 4.0, &StippleParams::default())
                .unwrap()
                .dots
                .is_empty()
        );
        assert!(
            hatch(&white, 4.0, None, &HatchParams::default())
                .unwrap()
                .strokes
                .is_empty()
        );
        let none = ToneImage::empty(0, 0);
        assert!(
            stipple(&none, 4.0, &StippleParams::default())
                .unwrap()
                .dots
                .is_empty()
        );
        assert!(
            hatch(&none, 4.0, None, &HatchParams::default())
                .unwrap()
                .strokes
                .is_empty()
        );
    }

    /// Lambert tone (light from the upper left) of a mesh seen from `view`, with the camera,
    /// G-buffer and curvature of the scene.
    fn lit_scene(mesh: &Mesh, view: View, ppm: f64) -> (Camera, GBuffer, Curvature, ToneImage) {
        let camera = Camera::fit(&mesh.positions, view, ppm, 2.0).unwrap();
        let screen: Vec<DVec3> = mesh.positions.iter().map(|&p| camera.project(p)).collect();
        let g = rasterize(&screen, &mesh.triangles, camera.width, camera.height);
        let curv = principal_curvatures(mesh, &CurvatureParams::default()).unwrap();
        let light = crate::render::Light::default().view_vector();
        let mut tone = ToneImage::empty(camera.width, camera.height);
        for y in 0..camera.height {
            for x in 0..camera.width {
                let k = g.index(x, y);
                let t = g.tri[k];
                if t == NO_TRIANGLE {
                    continue;
                }
                let tri = mesh.triangles[t as usize];
                let l = barycentric(&screen, tri, x as f64 + 0.5, y as f64 + 0.5);
                let n: DVec3 = tri
                    .iter()
                    .zip(l)
                    .map(|(&v, w)| curv.normals[v as usize] * w)
                    .sum();
                let nv = camera.to_view(n.normalize_or_zero());
                let nv = if nv.z < 0.0 { -nv } else { nv };
                tone.tone[k] = (0.1 + 0.9 * nv.dot(light).max(0.0)) as f32;
            }
        }
        (camera, g, curv, tone)
    }

    fn save(path: &str, d: &VectorDrawing) {
        let img = image::GrayImage::from_raw(d.width_px, d.height_px, d.to_gray8()).unwrap();
        img.save(path).unwrap();
        std::fs::write(
            path.replace(".png", ".svg"),
            d.to_svg(Some([255, 255, 255])),
        )
        .unwrap();
    }

    fn save_tone(path: &str, t: &ToneImage) {
        let px: Vec<u8> = t
            .tone
            .iter()
            .map(|v| {
                if v.is_nan() {
                    255
                } else {
                    (v * 255.0).round() as u8
                }
            })
            .collect();
        image::GrayImage::from_raw(t.width, t.height, px)
            .unwrap()
            .save(path)
            .unwrap();
    }

    /// Writes preview drawings to /tmp/sherd-hatch (run with `--ignored`).
    #[test]
    #[ignore]
    fn preview_drawings() {
        let dir = "/tmp/sherd-hatch";
        std::fs::create_dir_all(dir).unwrap();
        let ramp_t = ramp(600, 200, 0.05, 1.0);
        save_tone(&format!("{dir}/ramp_tone.png"), &ramp_t);
        save(
            &format!("{dir}/ramp_stipple.png"),
            &stipple(&ramp_t, 8.0, &StippleParams::default()).unwrap(),
        );
        save(
            &format!("{dir}/ramp_hatch.png"),
            &hatch(&ramp_t, 8.0, None, &HatchParams::default()).unwrap(),
        );
        let sphere = crate::synth::uv_sphere(20.0, 128, 64);
        let (_, _, _, st) = lit_scene(&sphere, View::Front, 10.0);
        save_tone(&format!("{dir}/sphere_tone.png"), &st);
        save(
            &format!("{dir}/sphere_stipple.png"),
            &stipple(&st, 10.0, &StippleParams::default()).unwrap(),
        );
        save(
            &format!("{dir}/sphere_stipple_var.png"),
            &stipple(
                &st,
                10.0,
                &StippleParams {
                    size_by_density: true,
                    ..Default::default()
                },
            )
            .unwrap(),
        );
        save(
            &format!("{dir}/sphere_hatch.png"),
            &hatch(&st, 10.0, None, &HatchParams::default()).unwrap(),
        );
        let cyl = crate::synth::cylinder(30.0, 80.0, 256, 64, false);
        let (cam, g, curv, ct) = lit_scene(&cyl, View::Front, 8.0);
        save_tone(&format!("{dir}/cylinder_tone.png"), &ct);
        save(
            &format!("{dir}/cylinder_principal.png"),
            &hatch_principal(
                &cyl,
                &cam,
                &g,
                &curv,
                &ct,
                &PrincipalFieldParams::default(),
                &HatchParams::default(),
            )
            .unwrap(),
        );
        let torus = crate::synth::torus(30.0, 12.0, 256, 128);
        let (cam, g, curv, tt) = lit_scene(
            &torus,
            View::Angle {
                azimuth_deg: 20.0,
                elevation_deg: 35.0,
            },
            8.0,
        );
        save_tone(&format!("{dir}/torus_tone.png"), &tt);
        save(
            &format!("{dir}/torus_principal.png"),
            &hatch_principal(
                &torus,
                &cam,
                &g,
                &curv,
                &tt,
                &PrincipalFieldParams::default(),
                &HatchParams::default(),
            )
            .unwrap(),
        );
        let pot = crate::synth::vessel(&crate::synth::VesselSpec::test_pot(), 1)
            .unwrap()
            .mesh;
        let (cam, g, curv, pt) = lit_scene(&pot, View::Front, 6.0);
        save_tone(&format!("{dir}/pot_tone.png"), &pt);
        save(
            &format!("{dir}/pot_principal.png"),
            &hatch_principal(
                &pot,
                &cam,
                &g,
                &curv,
                &pt,
                &PrincipalFieldParams::default(),
                &HatchParams::default(),
            )
            .unwrap(),
        );
        save(
            &format!("{dir}/pot_stipple.png"),
            &stipple(&pt, 6.0, &StippleParams::default()).unwrap(),
        );
        save(
            &format!("{dir}/torus_stipple.png"),
            &stipple(&tt, 8.0, &StippleParams::default()).unwrap(),
        );
    }

    /// Timing at 2000 × 2000 px with about 20k dots (run in release with `--ignored`).
    #[test]
    #[ignore]
    fn stipple_timing_2000px() {
        let ppm = 2000.0 / 85.0;
        let t = ramp(2000, 2000, 0.3, 1.0);
        let p = StippleParams {
            dot_diameter_mm: 0.4,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let d = stipple(&t, ppm, &p).unwrap();
        let dt = t0.elapsed();
        let t1 = std::time::Instant::now();
        let h = hatch(&t, ppm, None, &HatchParams::default()).unwrap();
        let dh = t1.elapsed();
        eprintln!(
            "stipple 2000x2000: {} dots in {:.2} s; hatch: {} strokes in {:.2} s",
            d.dots.len(),
            dt.as_secs_f64(),
            h.strokes.len(),
            dh.as_secs_f64()
        );
    }
}
