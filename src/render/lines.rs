//! The line layers: silhouettes with interior occluding contours, and creases.
//!
//! Lines are boolean masks over the image (true = line pixel, drawn in tone 0 by
//! [`apply_mask`]). They are only ever drawn on pixels the object covers, so a figure with
//! lines has exactly the extent of the figure without them, which is the object's true
//! extent at the chosen scale.
//!
//! # Silhouettes
//! The outline is drawn *inside* the object: a covered pixel is a line pixel when its centre
//! lies within the line width `w` (mm, converted with px per mm; at least one pixel) of the
//! background, that is when the exact Euclidean distance `d` from its centre to the nearest
//! background pixel centre satisfies `d < w + ½` px (the outline runs half a pixel beyond
//! the last covered centre). Outside the image counts as background. The distances come
//! from the separable exact distance transform of Felzenszwalb & Huttenlocher (2012): a
//! 1-D pass down the columns (strips of columns in parallel), then the lower envelope of
//! parabolas along every row (rows in parallel).
//!
//! # Interior occluding contours
//! Where one part of the object hides another (a handle before the body, the far rim seen
//! over the near one) the depth jumps. Every covered pixel `p` predicts the depth of each of
//! its 8 neighbours `q` from the plane of its own triangle (the G-buffer depth plus the
//! screen-space depth gradient of the triangle). `p` is on the near side of a depth
//! discontinuity when `q` is farther than `p`'s plane predicts *and* `p` is nearer than
//! `q`'s plane predicts, both by more than the threshold (mm). A smooth or creased surface
//! never fires, however steep: on a convex surface each point lies behind the other's
//! tangent plane, on a concave one in front of it, never one in front and one behind. The
//! near-side pixels are widened to a band of the line width centred on them.
//!
//! # Creases
//! Mesh edges whose dihedral angle exceeds a threshold (degrees): rims, lips, carinations,
//! fracture edges of sherds. The face normals are first smoothed over a small scale (mm)
//! by a bilateral diffusion over edge-adjacent faces that only averages faces whose normals
//! differ by less than half the threshold: scan noise (a few degrees from face to face) is
//! averaged out, a real crease is kept sharp on both sides. Optionally, border edges (used by
//! one face) are drawn too. An edge is drawn where it is visible: it is sampled every half
//! pixel and a sample is kept when the pixel's nearest triangle is one of the edge's faces
//! or shares a vertex with it, or when the sample is no farther than that triangle's plane
//! plus a tolerance (mm). The kept samples are widened like interior contours.
//!
//! All widths and depths are in millimetres of the object (at a print scale of 1:2 a
//! 0.3 mm line prints 0.15 mm wide). Everything is parallel over rows, column strips, faces
//! or edges, each output a fixed function of the inputs: bit-identical for any number of
//! threads.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::ToneImage;
use super::camera::Camera;
use super::raster::{GBuffer, NO_TRIANGLE};
use crate::mesh::Mesh;

/// Errors of the line layers.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LineError {
    /// Two inputs that must agree in size do not.
    #[error("{what}: expected {expected} entries, got {got}")]
    SizeMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A triangle names a vertex the mesh does not have.
    #[error("triangle {triangle} refers to vertex {index}, but there are {vertices} vertices")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    /// A line parameter is out of its range.
    #[error("line parameter {name} = {value} is out of range ({range})")]
    BadParameter {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
}

/// Silhouettes and interior occluding contours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SilhouetteParams {
    /// Draw the outline at all.
    pub enabled: bool,
    /// Line width in mm of the object (> 0; at least one pixel is drawn).
    pub width_mm: f64,
    /// Also draw interior occluding contours (depth discontinuities inside the object).
    pub interior: bool,
    /// The smallest depth jump (mm, > 0) that counts as an occluding contour.
    pub depth_jump_mm: f64,
}

impl Default for SilhouetteParams {
    fn default() -> Self {
        SilhouetteParams {
            enabled: true,
            width_mm: 0.3,
            interior: true,
            depth_jump_mm: 1.0,
        }
    }
}

/// Crease lines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CreaseParams {
    /// Draw creases at all (off by default).
    pub enabled: bool,
    /// Smallest dihedral angle (degrees, 0–180) between the smoothed normals of the two
    /// faces of an edge that makes a crease.
    pub angle_deg: f64,
    /// Line width in mm of the object (> 0; at least one pixel is drawn).
    pub width_mm: f64,
    /// Scale in mm (≥ 0) over which face normals are smoothed before the angle test (about
    /// the scan's sampling distance; 0 uses the raw face normals).
    pub normal_scale_mm: f64,
    /// Visibility tolerance in mm (≥ 0): how far behind the visible surface an edge sample
    /// may lie and still be drawn.
    pub depth_tolerance_mm: f64,
    /// Also draw border edges (edges of one face: the open rim of a single-sheet surface,
    /// the borders of scan holes).
    pub borders: bool,
}

impl Default for CreaseParams {
    fn default() -> Self {
        CreaseParams {
            enabled: false,
            angle_deg: 40.0,
            width_mm: 0.2,
            normal_scale_mm: 0.3,
            depth_tolerance_mm: 0.1,
            borders: false,
        }
    }
}

/// All line layers of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct LineParams {
    /// Silhouettes and interior contours (on by default).
    pub silhouette: SilhouetteParams,
    /// Creases (off by default).
    pub crease: CreaseParams,
}

/// A crease edge: its two vertices and the faces it separates (`faces[1]` is
/// [`NO_TRIANGLE`] for a border edge).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CreaseEdge {
    /// The vertices, smaller index first.
    pub vertices: [u32; 2],
    /// The faces on either side.
    pub faces: [u32; 2],
}

/// Columns per strip of the column pass.
const STRIP: usize = 64;

/// The column pass of the distance transforms: per pixel the distance (px) to the nearest
/// site in its column (the pixels above and below the grid are sites with
/// `border_is_site`), stored strip-major (strip, then row, then column in the strip).
fn column_distances(sites: &[bool], w: usize, h: usize, border_is_site: bool) -> Vec<f32> {
    let nstrips = w.div_ceil(STRIP);
    let inf = f32::INFINITY;
    let mut col = vec![inf; nstrips * h * STRIP];
    col.par_chunks_mut(h * STRIP)
        .enumerate()
        .for_each(|(s, buf)| {
            let x0 = s * STRIP;
            let sw = STRIP.min(w - x0);
            let start = if border_is_site { 0.0 } else { inf };
            let mut prev = [start; STRIP];
            for y in 0..h {
                let row = &sites[y * w + x0..y * w + x0 + sw];
                let out = &mut buf[y * STRIP..y * STRIP + sw];
                for ((o, p), &site) in out.iter_mut().zip(prev.iter_mut()).zip(row) {
                    *p = if site { 0.0 } else { *p + 1.0 };
                    *o = *p;
                }
            }
            let mut prev = [start; STRIP];
            for y in (0..h).rev() {
                let out = &mut buf[y * STRIP..y * STRIP + sw];
                for (o, p) in out.iter_mut().zip(prev.iter_mut()) {
                    *p = if *o == 0.0 { 0.0 } else { *p + 1.0 };
                    *o = o.min(*p);
                }
            }
        });
    col
}

/// Per pixel: is the exact Euclidean distance from its centre to the nearest site centre
/// at most `radius` px (`d² ≤ radius²`)? The same distances as [`distance_transform_sq`],
/// but only searched within the radius: after the column pass, a pixel scans the columns
/// within the radius, and only when one of them holds a column distance within the radius
/// (a prefix count per row), so pixels far from every site cost O(1).
fn within_distance(
    sites: &[bool],
    w: usize,
    h: usize,
    border_is_site: bool,
    radius: f64,
) -> Vec<bool> {
    let mut out = vec![false; w * h];
    if w == 0 || h == 0 || radius.is_nan() || radius < 0.0 {
        return out;
    }
    let col = column_distances(sites, w, h, border_is_site);
    let lim = (radius * radius) as f32;
    let r = radius.floor() as usize;
    out.par_chunks_mut(w).enumerate().for_each_init(
        || (Vec::<f32>::new(), Vec::<u32>::new()),
        |(dv, cnt), (y, orow)| {
            dv.clear();
            dv.extend((0..w).map(|x| col[(x / STRIP) * h * STRIP + y * STRIP + x % STRIP]));
            cnt.clear();
            cnt.push(0);
            let mut c = 0u32;
            for &d in dv.iter() {
                c += u32::from(d <= r as f32);
                cnt.push(c);
            }
            for (x, o) in orow.iter_mut().enumerate() {
                let lo = x.saturating_sub(r);
                let hi = (x + r).min(w - 1);
                let mut best = f32::INFINITY;
                if border_is_site {
                    let bx = (x + 1).min(w - x) as f32;
                    best = bx * bx;
                }
                if cnt[hi + 1] > cnt[lo] {
                    for (xx, &d) in dv[lo..=hi].iter().enumerate() {
                        let dx = (lo + xx) as f32 - x as f32;
                        best = best.min(d * d + dx * dx);
                    }
                }
                *o = best <= lim;
            }
        },
    );
    out
}

/// Squared Euclidean distance (px²) from every pixel centre of a `width × height` grid to
/// the nearest site (`sites[i]` true), exact (Felzenszwalb & Huttenlocher). With
/// `border_is_site`, the pixels just outside the grid count as sites. `f32::INFINITY` where
/// there is no site at all.
pub fn distance_transform_sq(
    sites: &[bool],
    width: u32,
    height: u32,
    border_is_site: bool,
) -> Result<Vec<f32>, LineError> {
    let (w, h) = (width as usize, height as usize);
    if sites.len() != w * h {
        return Err(LineError::SizeMismatch {
            what: "distance transform sites",
            expected: w * h,
            got: sites.len(),
        });
    }
    if w == 0 || h == 0 {
        return Ok(Vec::new());
    }
    let col = column_distances(sites, w, h, border_is_site);
    let inf = f32::INFINITY;
    // Row pass: lower envelope of the parabolas (x − q)² + f(q), f = column distance².
    let mut out = vec![inf; w * h];
    out.par_chunks_mut(w).enumerate().for_each_init(
        || (Vec::<f64>::new(), Vec::<f64>::new(), Vec::<f64>::new()),
        |(vq, vf, z), (y, orow)| {
            vq.clear();
            vf.clear();
            z.clear();
            let f_at = |x: usize| -> f64 {
                let d = col[(x / STRIP) * h * STRIP + y * STRIP + x % STRIP];
                if d.is_finite() {
                    let d = d as f64;
                    d * d
                } else {
                    f64::INFINITY
                }
            };
            let mut push = |q: f64, f: f64| {
                if !f.is_finite() {
                    return;
                }
                while let (Some(&pq), Some(&pf)) = (vq.last(), vf.last()) {
                    let s = ((f + q * q) - (pf + pq * pq)) / (2.0 * (q - pq));
                    if z.last().is_some_and(|&zl| s <= zl) {
                        vq.pop();
                        vf.pop();
                        z.pop();
                    } else {
                        vq.push(q);
                        vf.push(f);
                        z.push(s);
                        return;
                    }
                }
                vq.push(q);
                vf.push(f);
                z.push(f64::NEG_INFINITY);
            };
            if border_is_site {
                push(-1.0, 0.0);
            }
            for x in 0..w {
                push(x as f64, f_at(x));
            }
            if border_is_site {
                push(w as f64, 0.0);
            }
            if vq.is_empty() {
                return;
            }
            let mut k = 0;
            for (x, o) in orow.iter_mut().enumerate() {
                let xf = x as f64;
                while k + 1 < vq.len() && z[k + 1] < xf {
                    k += 1;
                }
                let dx = xf - vq[k];
                *o = (dx * dx + vf[k]) as f32;
            }
        },
    );
    Ok(out)
}

/// The silhouette and (with `params.interior`) interior-contour line pixels of a rendered
/// image, see the module documentation. `screen` are the projected vertices and `triangles`
/// the mesh's triangles the G-buffer refers to; `px_per_mm` the camera's scale. All false
/// when `params.enabled` is false.
pub fn silhouette_mask(
    gbuf: &GBuffer,
    px_per_mm: f64,
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    params: &SilhouetteParams,
) -> Result<Vec<bool>, LineError> {
    check_gbuf(gbuf)?;
    scale_ok(px_per_mm)?;
    positive("silhouette width_mm", params.width_mm)?;
    positive("depth_jump_mm", params.depth_jump_mm)?;
    let n = gbuf.tri.len();
    if !params.enabled {
        return Ok(vec![false; n]);
    }
    let width_px = (params.width_mm * px_per_mm).max(1.0);
    // d < w + ½ on the integer lattice of squared distances.
    let lim = (width_px + 0.5) * (width_px + 0.5);
    let lim = if lim.fract() == 0.0 {
        lim - 1.0
    } else {
        lim.floor()
    };
    let outline_radius = (lim + 0.5).sqrt();
    let band_radius = 0.5 * (width_px - 1.0).max(0.0) + 1e-6;
    if params.interior {
        check_triangles(screen, triangles)?;
    }
    if let (Some(outline), Some(band)) =
        (DiscLimit::new(outline_radius), DiscLimit::new(band_radius))
    {
        return Ok(sparse_silhouette(
            gbuf,
            screen,
            triangles,
            params.interior.then_some(params.depth_jump_mm as f32),
            outline,
            band,
        ));
    }
    let background: Vec<bool> = gbuf.tri.par_iter().map(|&t| t == NO_TRIANGLE).collect();
    let near = within_distance(
        &background,
        gbuf.width as usize,
        gbuf.height as usize,
        true,
        outline_radius,
    );
    let mut mask: Vec<bool> = near
        .par_iter()
        .zip(&background)
        .map(|(&n, &bg)| !bg && n)
        .collect();
    if params.interior {
        let grad = depth_gradients(gbuf, screen, triangles);
        let seeds = contour_seeds(gbuf, &grad, params.depth_jump_mm as f32);
        widen_into(&mut mask, &seeds, gbuf, width_px)?;
    }
    Ok(mask)
}

/// The disc of [`within_distance`] for one radius as integer offsets: a pixel is within the
/// radius of a site `(dx, dy)` pixels away exactly when `dx² + dy² ≤ k`.
#[derive(Debug, Clone, Copy)]
struct DiscLimit {
    /// The largest `|dx|` and `|dy|` in the disc.
    r: usize,
    /// The largest squared distance in the disc.
    k: i64,
}

impl DiscLimit {
    /// The disc [`within_distance`] tests for `radius`, `None` where the sparse evaluation
    /// would not reproduce it exactly (a squared radius that rounds up onto the next square in
    /// `f32`, or radii beyond the exact range of the `f32` squares).
    fn new(radius: f64) -> Option<DiscLimit> {
        if !(0.0..2048.0).contains(&radius) {
            return None;
        }
        let lim = (radius * radius) as f32;
        let r = radius.floor() as i64;
        let k = (lim as f64).floor() as i64;
        (k < (r + 1) * (r + 1)).then_some(DiscLimit { r: r as usize, k })
    }

    /// Half the width of the disc's row `dy` rows from its centre (`None` outside the disc).
    fn half_width(&self, dy: usize) -> Option<usize> {
        let rest = self.k - (dy * dy) as i64;
        if rest < 0 {
            return None;
        }
        let mut hw = (rest as f64).sqrt() as i64;
        while hw * hw > rest {
            hw -= 1;
        }
        while (hw + 1) * (hw + 1) <= rest {
            hw += 1;
        }
        Some(hw as usize)
    }
}

/// Set `row[x − hw ..= x + hw]` (clipped) for every site `x` of `sites` (ascending).
#[inline]
fn stamp_row(row: &mut [bool], sites: &[u32], hw: usize) {
    let w = row.len();
    let mut next = 0usize;
    for &x in sites {
        let x = x as usize;
        let a = x.saturating_sub(hw).max(next);
        let b = (x + hw + 1).min(w);
        if a < b {
            row[a..b].fill(true);
            next = b;
        }
    }
}

/// Per row, the ascending columns of its sites.
type RowSites = Vec<Vec<u32>>;

/// Set `out` (row `y`) where a site of `sites` lies within `disc`.
#[inline]
fn stamp_disc(out: &mut [bool], sites: &RowSites, y: usize, disc: DiscLimit) {
    let h = sites.len();
    for dy in 0..=disc.r {
        let Some(hw) = disc.half_width(dy) else {
            break;
        };
        if y >= dy {
            stamp_row(out, &sites[y - dy], hw);
        }
        if dy > 0 && y + dy < h {
            stamp_row(out, &sites[y + dy], hw);
        }
    }
}

/// [`silhouette_mask`] from sparse sites: the background pixels next to a covered one (the
/// nearest background pixel of a covered pixel always is one) and the contour seeds, each
/// widened by stamping its disc into the rows it reaches. The same pixels as the dense
/// distance transforms.
fn sparse_silhouette(
    gbuf: &GBuffer,
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    jump: Option<f32>,
    outline: DiscLimit,
    band: DiscLimit,
) -> Vec<bool> {
    let (w, h) = (gbuf.width as usize, gbuf.height as usize);
    let mut mask = vec![false; w * h];
    if w == 0 || h == 0 {
        return mask;
    }
    let (edge, seeds) = row_sites(gbuf, screen, triangles, jump);
    let border = outline.half_width(0).unwrap_or(0);
    let tri = &gbuf.tri;
    mask.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let trow = &tri[y * w..(y + 1) * w];
        if y < border || h - y <= border {
            out.fill(true);
        } else {
            let b = border.min(w);
            out[..b].fill(true);
            out[w - b..].fill(true);
        }
        stamp_disc(out, &edge, y, outline);
        if jump.is_some() {
            stamp_disc(out, &seeds, y, band);
        }
        for (o, &t) in out.iter_mut().zip(trow) {
            *o &= t != NO_TRIANGLE;
        }
    });
    mask
}

/// Rows per task of [`row_sites`].
const SITE_ROWS: usize = 16;

/// Entries of the triangle gradient cache of [`row_sites`].
const GRAD_CACHE: usize = 4096;

/// Per row: the background pixels with a covered 4-neighbour, and (with `jump`) the contour
/// seeds of [`contour_seeds`], both as ascending columns.
fn row_sites(
    gbuf: &GBuffer,
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    jump: Option<f32>,
) -> (RowSites, RowSites) {
    let (w, h) = (gbuf.width as usize, gbuf.height as usize);
    let tri = &gbuf.tri;
    let depth = &gbuf.depth;
    let chunks: Vec<(RowSites, RowSites)> = (0..h.div_ceil(SITE_ROWS))
        .into_par_iter()
        .map(|c| {
            let (y0, y1) = (c * SITE_ROWS, ((c + 1) * SITE_ROWS).min(h));
            // the depth gradients of rows y0 − 1 ..= y1 (clipped), x and y apart
            let (g0, g1) = (y0.saturating_sub(1), (y1 + 1).min(h));
            let glen = if jump.is_some() { (g1 - g0) * w } else { 0 };
            let (mut gxs, mut gys) = (vec![0.0f32; glen], vec![0.0f32; glen]);
            if jump.is_some() {
                // a direct-mapped cache of triangle gradients: neighbouring rows show
                // mostly the same triangles
                let mut cache = vec![(NO_TRIANGLE, [0.0f32; 2]); GRAD_CACHE];
                for k in 0..g1 - g0 {
                    let y = g0 + k;
                    let trow = &tri[y * w..(y + 1) * w];
                    let (ox, oy) = (&mut gxs[k * w..(k + 1) * w], &mut gys[k * w..(k + 1) * w]);
                    for ((gx, gy), &t) in ox.iter_mut().zip(oy.iter_mut()).zip(trow) {
                        if t == NO_TRIANGLE {
                            continue;
                        }
                        let slot = &mut cache[t as usize % GRAD_CACHE];
                        if slot.0 != t {
                            let g = triangles
                                .get(t as usize)
                                .map_or([0.0; 2], |tri| plane_gradient(screen, tri));
                            *slot = (t, g);
                        }
                        [*gx, *gy] = slot.1;
                    }
                }
            }
            let mut edge = Vec::with_capacity(y1 - y0);
            let mut seeds = Vec::with_capacity(y1 - y0);
            let mut hit = vec![false; if jump.is_some() { w } else { 0 }];
            for y in y0..y1 {
                let row = &tri[y * w..(y + 1) * w];
                let up = (y > 0).then(|| &tri[(y - 1) * w..y * w]);
                let down = (y + 1 < h).then(|| &tri[(y + 1) * w..(y + 2) * w]);
                let mut e = Vec::new();
                for x in 0..w {
                    if row[x] != NO_TRIANGLE {
                        continue;
                    }
                    let covered = |t: u32| t != NO_TRIANGLE;
                    if (x > 0 && covered(row[x - 1]))
                        || (x + 1 < w && covered(row[x + 1]))
                        || up.is_some_and(|r| covered(r[x]))
                        || down.is_some_and(|r| covered(r[x]))
                    {
                        e.push(x as u32);
                    }
                }
                edge.push(e);
                let mut s = Vec::new();
                if let Some(jump) = jump {
                    hit.fill(false);
                    let grow = |yy: usize| {
                        let k = (yy - g0) * w;
                        (&gxs[k..k + w], &gys[k..k + w])
                    };
                    let zrow = &depth[y * w..(y + 1) * w];
                    let (gxp, gyp) = grow(y);
                    for dy in -1i64..=1 {
                        let qy = y as i64 + dy;
                        if qy < 0 || qy >= h as i64 {
                            continue;
                        }
                        let qy = qy as usize;
                        let qrow = &tri[qy * w..(qy + 1) * w];
                        let qz = &depth[qy * w..(qy + 1) * w];
                        let (qgx, qgy) = grow(qy);
                        for dx in -1i64..=1 {
                            if dx == 0 && dy == 0 {
                                continue;
                            }
                            // p = x over xa..xb, q = x + dx
                            let (xa, xb) = ((-dx).max(0) as usize, (w as i64 - dx.max(0)) as usize);
                            if xa >= xb {
                                continue;
                            }
                            let (qa, qb) = ((xa as i64 + dx) as usize, (xb as i64 + dx) as usize);
                            let (fx, fy) = (dx as f32, dy as f32);
                            let p_side = row[xa..xb]
                                .iter()
                                .zip(&zrow[xa..xb])
                                .zip(gxp[xa..xb].iter().zip(&gyp[xa..xb]));
                            let q_side = qrow[qa..qb]
                                .iter()
                                .zip(&qz[qa..qb])
                                .zip(qgx[qa..qb].iter().zip(&qgy[qa..qb]));
                            for ((o, ((&tp, &zp), (&gx, &gy))), ((&tq, &zq), (&qgx, &qgy))) in
                                hit[xa..xb].iter_mut().zip(p_side).zip(q_side)
                            {
                                // Background is the silhouette's; the same triangle is the
                                // same plane.
                                let valid = tp != NO_TRIANGLE && tq != NO_TRIANGLE && tq != tp;
                                let q_behind = zq - (zp + gx * fx + gy * fy) > jump;
                                let p_before = (zq - qgx * fx - qgy * fy) - zp > jump;
                                *o |= valid & q_behind & p_before;
                            }
                        }
                    }
                    s.extend(
                        hit.iter()
                            .enumerate()
                            .filter(|&(_, &h)| h)
                            .map(|(x, _)| x as u32),
                    );
                }
                seeds.push(s);
            }
            (edge, seeds)
        })
        .collect();
    let mut edge = Vec::with_capacity(h);
    let mut seeds = Vec::with_capacity(h);
    for (e, s) in chunks {
        edge.extend(e);
        seeds.extend(s);
    }
    (edge, seeds)
}

/// The depth gradients of one row of triangles (see [`depth_gradients`]).
#[inline]
fn gradient_row(trow: &[u32], screen: &[DVec3], triangles: &[[u32; 3]], out: &mut [[f32; 2]]) {
    let mut last = (NO_TRIANGLE, [0.0f32; 2]);
    for (o, &t) in out.iter_mut().zip(trow) {
        if t == NO_TRIANGLE {
            continue;
        }
        if t != last.0 {
            let g = triangles
                .get(t as usize)
                .map_or([0.0; 2], |tri| plane_gradient(screen, tri));
            last = (t, g);
        }
        *o = last.1;
    }
}

/// The crease edges of `mesh` (view-independent: compute once per mesh and parameters),
/// see the module documentation. Ordered by their vertices.
pub fn crease_edges(mesh: &Mesh, params: &CreaseParams) -> Result<Vec<CreaseEdge>, LineError> {
    crease_ok(params)?;
    let pos = &mesh.positions;
    let tris = &mesh.triangles;
    check_triangles(pos, tris)?;
    // Edge → faces by sorting (vertex pair, face).
    let mut half: Vec<(u32, u32, u32)> = tris
        .par_iter()
        .enumerate()
        .flat_map_iter(|(f, t)| {
            (0..3).filter_map(move |c| {
                let (a, b) = (t[c], t[(c + 1) % 3]);
                (a != b).then(|| (a.min(b), a.max(b), f as u32))
            })
        })
        .collect();
    half.par_sort_unstable();
    // Runs of equal vertex pairs.
    let mut starts: Vec<usize> = Vec::new();
    for i in 0..half.len() {
        if i == 0 || (half[i].0, half[i].1) != (half[i - 1].0, half[i - 1].1) {
            starts.push(i);
        }
    }
    starts.push(half.len());
    // Face normals (unit) and areas, then the bilateral smoothing.
    let (fnrm, area): (Vec<DVec3>, Vec<f64>) = tris
        .par_iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            let cr = (b - a).cross(c - a);
            let l = cr.length();
            if l > 0.0 && l.is_finite() {
                (cr / l, 0.5 * l)
            } else {
                (DVec3::ZERO, 0.0)
            }
        })
        .unzip();
    let cos_cut = (0.5 * params.angle_deg).to_radians().cos();
    let smooth = smooth_face_normals(
        &half,
        &starts,
        &fnrm,
        &area,
        pos,
        tris,
        params.normal_scale_mm,
        cos_cut,
    );
    let cos_crease = params.angle_deg.to_radians().cos();
    let borders = params.borders;
    let edges: Vec<CreaseEdge> = starts
        .par_windows(2)
        .filter_map(|r| {
            let run = &half[r[0]..r[1]];
            let (a, b, f0) = run[0];
            if run.len() == 1 {
                return (borders && smooth[f0 as usize] != DVec3::ZERO).then_some(CreaseEdge {
                    vertices: [a, b],
                    faces: [f0, NO_TRIANGLE],
                });
            }
            let n0 = smooth[f0 as usize];
            if n0 == DVec3::ZERO {
                return None;
            }
            run[1..].iter().find_map(|&(_, _, f1)| {
                let n1 = smooth[f1 as usize];
                (n1 != DVec3::ZERO && n0.dot(n1) < cos_crease).then_some(CreaseEdge {
                    vertices: [a, b],
                    faces: [f0, f1],
                })
            })
        })
        .collect();
    Ok(edges)
}

/// Face normals smoothed over about `scale_mm` by a bilateral diffusion over edge-adjacent
/// faces (neighbours whose current normals differ by more than the cut are left out).
#[allow(clippy::too_many_arguments)]
fn smooth_face_normals(
    half: &[(u32, u32, u32)],
    starts: &[usize],
    fnrm: &[DVec3],
    area: &[f64],
    pos: &[DVec3],
    tris: &[[u32; 3]],
    scale_mm: f64,
    cos_cut: f64,
) -> Vec<DVec3> {
    let nf = tris.len();
    if scale_mm <= 0.0 || nf == 0 {
        return fnrm.to_vec();
    }
    // Face adjacency (CSR) from the edge runs; at most a few neighbours per face.
    let mut deg = vec![0u32; nf + 1];
    for r in starts.windows(2) {
        let run = &half[r[0]..r[1]];
        if run.len() < 2 {
            continue;
        }
        for &(_, _, f) in run {
            deg[f as usize + 1] += run.len() as u32 - 1;
        }
    }
    for i in 0..nf {
        deg[i + 1] += deg[i];
    }
    let off = deg;
    let mut fill = off.clone();
    let mut nbr = vec![0u32; off[nf] as usize];
    for r in starts.windows(2) {
        let run = &half[r[0]..r[1]];
        if run.len() < 2 {
            continue;
        }
        for &(_, _, f) in run {
            for &(_, _, g) in run {
                if g != f {
                    nbr[fill[f as usize] as usize] = g;
                    fill[f as usize] += 1;
                }
            }
        }
    }
    // Steps: a face moves to each of its (about 3) neighbours; the centroids are about 0.58
    // edge lengths apart, a step adds about 0.125 ē² of variance per axis, so σ² needs
    // 8 (σ / ē)² steps (capped).
    let mean_edge = {
        let s: f64 = tris
            .par_iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| pos[i as usize]);
                a.distance(b) + b.distance(c) + c.distance(a)
            })
            .sum();
        s / (3 * nf) as f64
    };
    if mean_edge.is_nan() || mean_edge <= 0.0 {
        return fnrm.to_vec();
    }
    let steps = (8.0 * (scale_mm / mean_edge).powi(2)).ceil().min(400.0) as usize;
    let mut cur = fnrm.to_vec();
    let mut next = vec![DVec3::ZERO; nf];
    for _ in 0..steps {
        next.par_iter_mut()
            .with_min_len(4096)
            .enumerate()
            .for_each(|(f, out)| {
                let m = cur[f];
                if m == DVec3::ZERO {
                    *out = m;
                    return;
                }
                let mut acc = m * area[f];
                for &g in &nbr[off[f] as usize..off[f + 1] as usize] {
                    let mg = cur[g as usize];
                    if m.dot(mg) >= cos_cut {
                        acc += mg * area[g as usize];
                    }
                }
                *out = acc.normalize_or(m);
            });
        std::mem::swap(&mut cur, &mut next);
    }
    cur
}

/// The visible crease line pixels of `edges` (from [`crease_edges`]) in a rendered image. All
/// false when `params.enabled` is false.
pub fn crease_mask(
    gbuf: &GBuffer,
    px_per_mm: f64,
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    edges: &[CreaseEdge],
    params: &CreaseParams,
) -> Result<Vec<bool>, LineError> {
    check_gbuf(gbuf)?;
    scale_ok(px_per_mm)?;
    crease_ok(params)?;
    check_triangles(screen, triangles)?;
    let n = gbuf.tri.len();
    let mut mask = vec![false; n];
    if !params.enabled || edges.is_empty() {
        return Ok(mask);
    }
    let nv = screen.len();
    if let Some(e) = edges
        .iter()
        .find(|e| e.vertices.iter().any(|&v| v as usize >= nv))
    {
        return Err(LineError::IndexOutOfRange {
            triangle: e.faces[0] as usize,
            index: e.vertices[0].max(e.vertices[1]),
            vertices: nv,
        });
    }
    let grad = depth_gradients(gbuf, screen, triangles);
    let w = gbuf.width as usize;
    let tol = params.depth_tolerance_mm;
    let hits: Vec<u32> = edges
        .par_iter()
        .with_min_len(256)
        .flat_map_iter(|e| {
            let pa = screen[e.vertices[0] as usize];
            let pb = screen[e.vertices[1] as usize];
            let len = (pb - pa).truncate().length();
            let steps = if len.is_finite() {
                (2.0 * len).ceil().clamp(1.0, 1e6) as usize
            } else {
                0
            };
            let mut out: Vec<u32> = Vec::new();
            let mut last = usize::MAX;
            for s in 0..=steps {
                let p = pa.lerp(pb, s as f64 / steps.max(1) as f64);
                let Some(i) = covered_pixel_at(gbuf, p.x, p.y) else {
                    continue;
                };
                if i == last {
                    continue;
                }
                let (ix, iy) = (i % w, i / w);
                let t = gbuf.tri[i];
                let Some(tri) = triangles.get(t as usize) else {
                    continue;
                };
                let visible =
                    e.faces.contains(&t) || tri.iter().any(|v| e.vertices.contains(v)) || {
                        let [gx, gy] = grad[i];
                        let z = gbuf.depth[i] as f64
                            + gx as f64 * (p.x - ix as f64 - 0.5)
                            + gy as f64 * (p.y - iy as f64 - 0.5);
                        p.z <= z + tol
                    };
                if visible {
                    out.push(i as u32);
                    last = i;
                }
            }
            out
        })
        .collect();
    let mut seeds = vec![false; n];
    for i in hits {
        seeds[i as usize] = true;
    }
    let width_px = (params.width_mm * px_per_mm).max(1.0);
    widen_into(&mut mask, &seeds, gbuf, width_px)?;
    Ok(mask)
}

/// The covered pixel a point on the surface at screen `(x, y)` is drawn in: the pixel
/// containing it when covered, otherwise the covered pixel among the four whose centres
/// surround it with the nearest centre (a point on the outline may fall into a pixel whose
/// centre is outside). `None` when none is covered or the point is outside the image.
fn covered_pixel_at(gbuf: &GBuffer, x: f64, y: f64) -> Option<usize> {
    let (w, h) = (gbuf.width as i64, gbuf.height as i64);
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    let (ix, iy) = (x.floor() as i64, y.floor() as i64);
    let at = |px: i64, py: i64| -> Option<usize> {
        (px >= 0 && py >= 0 && px < w && py < h)
            .then(|| (py * w + px) as usize)
            .filter(|&i| gbuf.tri[i] != NO_TRIANGLE)
    };
    if let Some(i) = at(ix, iy) {
        return Some(i);
    }
    let (bx, by) = ((x - 0.5).floor() as i64, (y - 0.5).floor() as i64);
    let mut best: Option<(f64, usize)> = None;
    for (px, py) in [(bx, by), (bx + 1, by), (bx, by + 1), (bx + 1, by + 1)] {
        if let Some(i) = at(px, py) {
            let d = (px as f64 + 0.5 - x).powi(2) + (py as f64 + 0.5 - y).powi(2);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
    }
    best.map(|b| b.1)
}

/// The union of all enabled line layers of `params` (creases are computed from `mesh`).
pub fn line_mask(
    gbuf: &GBuffer,
    camera: &Camera,
    screen: &[DVec3],
    mesh: &Mesh,
    params: &LineParams,
) -> Result<Vec<bool>, LineError> {
    let mut mask = silhouette_mask(
        gbuf,
        camera.px_per_mm,
        screen,
        &mesh.triangles,
        &params.silhouette,
    )?;
    if params.crease.enabled {
        let edges = crease_edges(mesh, &params.crease)?;
        let c = crease_mask(
            gbuf,
            camera.px_per_mm,
            screen,
            &mesh.triangles,
            &edges,
            &params.crease,
        )?;
        mask.par_iter_mut().zip(&c).for_each(|(m, &c)| *m |= c);
    }
    Ok(mask)
}

/// Draw the line pixels of `mask` into `image` in black (tone 0). Background pixels stay
/// background.
pub fn apply_mask(image: &mut ToneImage, mask: &[bool]) -> Result<(), LineError> {
    if mask.len() != image.tone.len() {
        return Err(LineError::SizeMismatch {
            what: "line mask",
            expected: image.tone.len(),
            got: mask.len(),
        });
    }
    image.tone.par_iter_mut().zip(mask).for_each(|(t, &m)| {
        if m && !t.is_nan() {
            *t = 0.0;
        }
    });
    Ok(())
}

/// Per pixel: the screen-space gradient `(∂z/∂x, ∂z/∂y)` (mm per px) of the depth plane of
/// its triangle; zero for background and degenerate triangles.
fn depth_gradients(gbuf: &GBuffer, screen: &[DVec3], triangles: &[[u32; 3]]) -> Vec<[f32; 2]> {
    let w = gbuf.width as usize;
    let mut grad = vec![[0.0f32; 2]; gbuf.tri.len()];
    if w == 0 {
        return grad;
    }
    grad.par_chunks_mut(w)
        .zip(gbuf.tri.par_chunks(w))
        .for_each(|(out, trow)| gradient_row(trow, screen, triangles, out));
    grad
}

/// The depth gradient of a screen-space triangle.
fn plane_gradient(screen: &[DVec3], tri: &[u32; 3]) -> [f32; 2] {
    let [a, b, c] = tri.map(|i| screen[i as usize]);
    let (e1, e2) = (b - a, c - a);
    let area = e1.x * e2.y - e1.y * e2.x;
    if area == 0.0 || !area.is_finite() {
        return [0.0; 2];
    }
    let gx = (e1.z * e2.y - e2.z * e1.y) / area;
    let gy = (e2.z * e1.x - e1.z * e2.x) / area;
    if gx.is_finite() && gy.is_finite() {
        [gx as f32, gy as f32]
    } else {
        [0.0; 2]
    }
}

/// The near-side pixels of depth discontinuities (see the module documentation).
fn contour_seeds(gbuf: &GBuffer, grad: &[[f32; 2]], jump: f32) -> Vec<bool> {
    let (w, h) = (gbuf.width as usize, gbuf.height as usize);
    let mut seeds = vec![false; w * h];
    if w == 0 {
        return seeds;
    }
    seeds.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        for (x, o) in out.iter_mut().enumerate() {
            let i = y * w + x;
            if gbuf.tri[i] == NO_TRIANGLE {
                continue;
            }
            let zp = gbuf.depth[i];
            let [gx, gy] = grad[i];
            'nb: for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (qx, qy) = (x as i64 + dx, y as i64 + dy);
                    if qx < 0 || qy < 0 || qx >= w as i64 || qy >= h as i64 {
                        continue;
                    }
                    let j = qy as usize * w + qx as usize;
                    // Background is the silhouette's; the same triangle is the same plane.
                    if gbuf.tri[j] == NO_TRIANGLE || gbuf.tri[j] == gbuf.tri[i] {
                        continue;
                    }
                    let (fx, fy) = (dx as f32, dy as f32);
                    let zq = gbuf.depth[j];
                    let [qgx, qgy] = grad[j];
                    let q_behind = zq - (zp + gx * fx + gy * fy) > jump;
                    let p_before = (zq - qgx * fx - qgy * fy) - zp > jump;
                    if q_behind && p_before {
                        *o = true;
                        break 'nb;
                    }
                }
            }
        }
    });
    seeds
}

/// Set `mask` on covered pixels within a band of `width_px` centred on the `seeds`.
fn widen_into(
    mask: &mut [bool],
    seeds: &[bool],
    gbuf: &GBuffer,
    width_px: f64,
) -> Result<(), LineError> {
    if !seeds.par_iter().any(|&s| s) {
        return Ok(());
    }
    let r = 0.5 * (width_px - 1.0).max(0.0);
    let w = gbuf.width as usize;
    if let Some(disc) = DiscLimit::new(r + 1e-6)
        && w > 0
    {
        let sites: RowSites = seeds
            .par_chunks(w)
            .map(|row| {
                row.iter()
                    .enumerate()
                    .filter(|&(_, &s)| s)
                    .map(|(x, _)| x as u32)
                    .collect()
            })
            .collect();
        mask.par_chunks_mut(w)
            .zip(gbuf.tri.par_chunks(w))
            .enumerate()
            .for_each_init(Vec::new, |near, (y, (m, trow))| {
                near.clear();
                near.resize(w, false);
                stamp_disc(near, &sites, y, disc);
                for ((m, &n), &t) in m.iter_mut().zip(near.iter()).zip(trow) {
                    if t != NO_TRIANGLE && n {
                        *m = true;
                    }
                }
            });
        return Ok(());
    }
    let near = within_distance(
        seeds,
        gbuf.width as usize,
        gbuf.height as usize,
        false,
        r + 1e-6,
    );
    mask.par_iter_mut()
        .zip(&near)
        .zip(&gbuf.tri)
        .for_each(|((m, &n), &t)| {
            if t != NO_TRIANGLE && n {
                *m = true;
            }
        });
    Ok(())
}

fn check_gbuf(g: &GBuffer) -> Result<(), LineError> {
    let n = g.width as usize * g.height as usize;
    for (len, what) in [
        (g.tri.len(), "G-buffer triangles"),
        (g.depth.len(), "G-buffer depths"),
    ] {
        if len != n {
            return Err(LineError::SizeMismatch {
                what,
                expected: n,
                got: len,
            });
        }
    }
    Ok(())
}

fn check_triangles(vertices: &[DVec3], triangles: &[[u32; 3]]) -> Result<(), LineError> {
    let nv = vertices.len();
    let bad = triangles
        .par_iter()
        .enumerate()
        .find_first(|(_, t)| t.iter().any(|&i| i as usize >= nv));
    if let Some((triangle, t)) = bad {
        let index = t.iter().copied().find(|&i| i as usize >= nv).unwrap_or(0);
        return Err(LineError::IndexOutOfRange {
            triangle,
            index,
            vertices: nv,
        });
    }
    Ok(())
}

fn crease_ok(p: &CreaseParams) -> Result<(), LineError> {
    if !(p.angle_deg.is_finite() && p.angle_deg > 0.0 && p.angle_deg < 180.0) {
        return Err(bad("crease angle_deg", p.angle_deg, "0–180, exclusive"));
    }
    positive("crease width_mm", p.width_mm)?;
    non_negative("normal_scale_mm", p.normal_scale_mm)?;
    non_negative("depth_tolerance_mm", p.depth_tolerance_mm)
}

fn scale_ok(px_per_mm: f64) -> Result<(), LineError> {
    positive("px_per_mm", px_per_mm)
}

fn bad(name: &'static str, value: f64, range: &'static str) -> LineError {
    LineError::BadParameter { name, value, range }
}

fn positive(name: &'static str, v: f64) -> Result<(), LineError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(name, v, "> 0"))
    }
}

fn non_negative(name: &'static str, v: f64) -> Result<(), LineError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(name, v, "≥ 0"))
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::render::camera::View;
    use crate::render::shade::testutil::{Scene, write_png};
    use crate::synth;

    fn covered(s: &Scene) -> Vec<bool> {
        s.gbuf.tri.iter().map(|&t| t != NO_TRIANGLE).collect()
    }

    #[test]
    fn distance_transform_is_exact() {
        let (w, h) = (37usize, 23usize);
        let mut state = 12345u64;
        let sites: Vec<bool> = (0..w * h)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 33).is_multiple_of(29)
            })
            .collect();
        for border in [false, true] {
            let d = distance_transform_sq(&sites, w as u32, h as u32, border).unwrap();
            for y in 0..h as i64 {
                for x in 0..w as i64 {
                    let mut best = f64::INFINITY;
                    for yy in -1..=h as i64 {
                        for xx in -1..=w as i64 {
                            let inside = xx >= 0 && yy >= 0 && xx < w as i64 && yy < h as i64;
                            let site = if inside {
                                sites[yy as usize * w + xx as usize]
                            } else {
                                border
                            };
                            if site {
                                best = best.min(((xx - x).pow(2) + (yy - y).pow(2)) as f64);
                            }
                        }
                    }
                    assert_eq!(
                        d[y as usize * w + x as usize] as f64,
                        best,
                        "{x},{y} {border}"
                    );
                }
            }
        }
        for border in [false, true] {
            let d = distance_transform_sq(&sites, w as u32, h as u32, border).unwrap();
            for r in [0.0, 1.0, 1.5, 2.3, 4.0, 7.2] {
                let near = within_distance(&sites, w, h, border, r);
                for (i, (&n, &dd)) in near.iter().zip(&d).enumerate() {
                    assert_eq!(
                        n,
                        dd as f64 <= r * r,
                        "pixel {i} radius {r} border {border}"
                    );
                }
            }
        }
        let none = distance_transform_sq(&[false; 12], 4, 3, false).unwrap();
        assert!(none.iter().all(|d| d.is_infinite()));
    }

    #[test]
    fn sphere_silhouette_lies_inside_the_true_disc() {
        let p = 10.0;
        let s = Scene::new(synth::icosphere(10.0, 6), View::Front, p, 1.0);
        let params = SilhouetteParams::default();
        let mask = silhouette_mask(&s.gbuf, p, &s.screen, &s.mesh.triangles, &params).unwrap();
        let cov = covered(&s);
        let c = s.camera.project(DVec3::ZERO);
        let (r, wpx) = (10.0 * p, params.width_mm * p);
        let w = s.gbuf.width as usize;
        let mut lines = 0;
        for i in 0..mask.len() {
            let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
            let d = (x - c.x).hypot(y - c.y);
            // The covered extent is the analytic disc (± 1 px).
            if d < r - 1.0 {
                assert!(cov[i], "{x},{y} inside the disc not covered");
            }
            if d > r + 1.0 {
                assert!(!cov[i], "{x},{y} outside the disc covered");
            }
            if mask[i] {
                lines += 1;
                assert!(cov[i], "line outside the object");
                assert!(d > r - wpx - 1.5, "line pixel too far inside: {d}");
            } else if cov[i] {
                assert!(d < r - wpx + 1.0, "unlined pixel in the band: {d}");
            }
        }
        // The band is about w wide all round.
        let band = std::f64::consts::PI * (r * r - (r - wpx).powi(2));
        assert!(
            (lines as f64 - band).abs() < 0.1 * band,
            "{lines} vs {band}"
        );
        // Drawing the lines keeps the extent.
        let mut img = crate::render::ToneImage::empty(s.gbuf.width, s.gbuf.height);
        for (t, &c) in img.tone.iter_mut().zip(&cov) {
            if c {
                *t = 0.5;
            }
        }
        let before: Vec<bool> = img.tone.iter().map(|t| !t.is_nan()).collect();
        apply_mask(&mut img, &mask).unwrap();
        let after: Vec<bool> = img.tone.iter().map(|t| !t.is_nan()).collect();
        assert_eq!(before, after);
        // A sphere has no interior contours, however steep its rim.
        let outline = silhouette_mask(
            &s.gbuf,
            p,
            &s.screen,
            &s.mesh.triangles,
            &SilhouetteParams {
                interior: false,
                ..params
            },
        )
        .unwrap();
        assert_eq!(outline, mask);
    }

    #[test]
    fn cylinder_contours_are_at_plus_minus_r() {
        let p = 12.0;
        let s = Scene::new(
            synth::cylinder(10.0, 30.0, 512, 10, true),
            View::Front,
            p,
            1.0,
        );
        let params = SilhouetteParams::default();
        let mask = silhouette_mask(&s.gbuf, p, &s.screen, &s.mesh.triangles, &params).unwrap();
        let w = s.gbuf.width as usize;
        let c = s.camera.project(DVec3::new(0.0, 0.0, 15.0));
        let wpx = (params.width_mm * p).round() as usize;
        for z in [5.0, 15.0, 25.0] {
            let y = s.camera.project(DVec3::new(0.0, 0.0, z)).y.floor() as usize;
            let row = &mask[y * w..(y + 1) * w];
            let cov: Vec<bool> = s.gbuf.tri[y * w..(y + 1) * w]
                .iter()
                .map(|&t| t != NO_TRIANGLE)
                .collect();
            let left = cov.iter().position(|&c| c).unwrap();
            let right = cov.iter().rposition(|&c| c).unwrap();
            // The outer edges of the covered run are at ∓R.
            assert!((left as f64 - (c.x - 10.0 * p)).abs() <= 1.0, "left {left}");
            assert!(
                (right as f64 + 1.0 - (c.x + 10.0 * p)).abs() <= 1.0,
                "right {right}"
            );
            // The lines are w px wide, inside.
            assert!(row[left..left + wpx].iter().all(|&m| m));
            assert!(!row[left + wpx] && !row[right - wpx]);
            assert!(row[right + 1 - wpx..=right].iter().all(|&m| m));
            assert!(row[left + wpx + 2..right - wpx - 1].iter().all(|&m| !m));
        }
    }

    #[test]
    fn interior_contours_outline_the_occluding_part() {
        let mut mesh = synth::icosphere(10.0, 5);
        let small = synth::icosphere(3.0, 4);
        let off = mesh.positions.len() as u32;
        let centre = DVec3::new(4.0, -14.0, 2.0);
        mesh.positions
            .extend(small.positions.iter().map(|&q| q + centre));
        mesh.triangles
            .extend(small.triangles.iter().map(|t| t.map(|i| i + off)));
        let p = 10.0;
        let s = Scene::new(mesh, View::Front, p, 1.0);
        let params = SilhouetteParams::default();
        let mask = silhouette_mask(&s.gbuf, p, &s.screen, &s.mesh.triangles, &params).unwrap();
        let outline = silhouette_mask(
            &s.gbuf,
            p,
            &s.screen,
            &s.mesh.triangles,
            &SilhouetteParams {
                interior: false,
                ..params
            },
        )
        .unwrap();
        let c = s.camera.project(centre);
        let w = s.gbuf.width as usize;
        let (r, wpx) = (3.0 * p, params.width_mm * p);
        let (mut on, mut total) = (0, 0);
        for i in 0..mask.len() {
            let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
            let d = (x - c.x).hypot(y - c.y);
            if mask[i] && !outline[i] {
                // Every interior contour pixel is within the line width of the small outline.
                assert!(
                    (d - r).abs() < 0.5 * wpx + 1.5,
                    "stray contour pixel at {d}"
                );
            }
            if (d - (r - 0.5)).abs() < 0.5 {
                total += 1;
                on += mask[i] as usize;
            }
        }
        assert!(on as f64 > 0.98 * total as f64, "{on} of {total}");
    }

    #[test]
    fn creases_are_drawn_where_visible() {
        let mesh = synth::cylinder(10.0, 20.0, 128, 10, true);
        let view = View::Angle {
            azimuth_deg: 0.0,
            elevation_deg: 25.0,
        };
        let p = 10.0;
        let s = Scene::new(mesh, view, p, 1.0);
        let params = CreaseParams {
            enabled: true,
            ..Default::default()
        };
        let edges = crease_edges(&s.mesh, &params).unwrap();
        // Exactly the two rims.
        assert_eq!(edges.len(), 256);
        let mask = crease_mask(&s.gbuf, p, &s.screen, &s.mesh.triangles, &edges, &params).unwrap();
        let near = |q: DVec3| {
            let i = s.pixel_of(q);
            let w = s.gbuf.width as usize;
            let (x, y) = (i % w, i / w);
            (y - 2..=y + 2).any(|yy| (x - 2..=x + 2).any(|xx| mask[yy * w + xx]))
        };
        for a in 0..16 {
            let t = a as f64 / 16.0 * std::f64::consts::TAU;
            let (x, y) = (10.0 * t.cos(), 10.0 * t.sin());
            assert!(near(DVec3::new(x, y, 20.0)), "top rim at {t}");
            if y < -3.0 {
                assert!(near(DVec3::new(x, y, 0.0)), "front bottom rim at {t}");
            }
            if y > 3.0 {
                assert!(
                    !near(DVec3::new(x, y, 0.0)),
                    "hidden bottom rim drawn at {t}"
                );
            }
        }
        let cov = covered(&s);
        if std::env::var_os("SHERD_WRITE_IMAGES").is_some() {
            let mut img = crate::render::ToneImage::empty(s.gbuf.width, s.gbuf.height);
            for ((t, &c), &m) in img.tone.iter_mut().zip(&cov).zip(&mask) {
                if c {
                    *t = if m { 0.0 } else { 0.8 };
                }
            }
            write_png(&img, "/tmp/sherd_creases_cylinder.png");
        }
        assert!(mask.iter().zip(&cov).all(|(&m, &c)| !m || c));
        // No creases on a smooth sphere, even with scan noise.
        let mut noisy = synth::icosphere(10.0, 5);
        synth::add_normal_noise(&mut noisy, 0.02, 3);
        assert!(crease_edges(&noisy, &params).unwrap().is_empty());
        let raw = crease_edges(
            &noisy,
            &CreaseParams {
                normal_scale_mm: 0.0,
                angle_deg: 10.0,
                ..params
            },
        )
        .unwrap();
        eprintln!("noisy sphere, raw normals, 10°: {} crease edges", raw.len());
    }

    #[test]
    fn lines_are_deterministic_across_thread_counts() {
        let mesh = synth::torus(20.0, 6.0, 200, 60);
        let view = View::Angle {
            azimuth_deg: 10.0,
            elevation_deg: 35.0,
        };
        let s = Scene::new(mesh, view, 8.0, 1.0);
        let params = LineParams {
            crease: CreaseParams {
                enabled: true,
                angle_deg: 5.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| line_mask(&s.gbuf, &s.camera, &s.screen, &s.mesh, &params).unwrap())
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
        // The torus seen from above shows interior contours (the near tube over the hole).
        let outline = silhouette_mask(
            &s.gbuf,
            8.0,
            &s.screen,
            &s.mesh.triangles,
            &SilhouetteParams {
                interior: false,
                ..Default::default()
            },
        )
        .unwrap();
        let extra = one
            .iter()
            .zip(&outline)
            .filter(|(a, b)| **a && !**b)
            .count();
        assert!(extra > 100, "{extra}");
        let mut img = crate::render::ToneImage::empty(s.gbuf.width, s.gbuf.height);
        for (t, &tri) in img.tone.iter_mut().zip(&s.gbuf.tri) {
            if tri != NO_TRIANGLE {
                *t = 0.8;
            }
        }
        apply_mask(&mut img, &one).unwrap();
        if std::env::var_os("SHERD_WRITE_IMAGES").is_some() {
            write_png(&img, "/tmp/sherd_lines_torus.png");
        }
    }
}

#[cfg(test)]
mod timing {
    use std::time::Instant;

    use super::*;
    use crate::mesh::curvature::{CurvatureParams, principal_curvatures};
    use crate::render::Light;
    use crate::render::camera::View;
    use crate::render::shade::testutil::Scene;
    use crate::render::shade::{ShadeStyle, shade};
    use crate::synth;

    /// Times shading and lines of a 1M-triangle torus at about 2000 × 2000 px (run in
    /// release with `--ignored --nocapture`).
    #[test]
    #[ignore]
    fn time_composite_and_lines_at_2000_px() {
        let mesh = synth::torus(40.0, 15.0, 1000, 500);
        let view = View::Angle {
            azimuth_deg: 20.0,
            elevation_deg: 40.0,
        };
        let s = Scene::new(mesh, view, 18.0, 0.5);
        eprintln!(
            "{} triangles, {} × {} px",
            s.mesh.triangles.len(),
            s.camera.width,
            s.camera.height
        );
        let k = principal_curvatures(
            &s.mesh,
            &CurvatureParams {
                scale_mm: Some(0.5),
            },
        )
        .unwrap();
        let style = ShadeStyle::default();
        let params = LineParams::default();
        for _ in 0..3 {
            let t0 = Instant::now();
            let mut img = shade(&s.input(Some(&k), None), &style, Light::default()).unwrap();
            let t1 = Instant::now();
            let mask = line_mask(&s.gbuf, &s.camera, &s.screen, &s.mesh, &params).unwrap();
            let t2 = Instant::now();
            apply_mask(&mut img, &mask).unwrap();
            let t3 = Instant::now();
            eprintln!(
                "composite {:.1} ms, lines {:.1} ms, apply {:.1} ms",
                (t1 - t0).as_secs_f64() * 1e3,
                (t2 - t1).as_secs_f64() * 1e3,
                (t3 - t2).as_secs_f64() * 1e3
            );
        }
        let outline = SilhouetteParams {
            interior: false,
            ..Default::default()
        };
        let t0 = Instant::now();
        let _ = silhouette_mask(
            &s.gbuf,
            s.camera.px_per_mm,
            &s.screen,
            &s.mesh.triangles,
            &outline,
        )
        .unwrap();
        let t1 = Instant::now();
        let grad = depth_gradients(&s.gbuf, &s.screen, &s.mesh.triangles);
        let t2 = Instant::now();
        let _ = contour_seeds(&s.gbuf, &grad, 1.0);
        let t3 = Instant::now();
        eprintln!(
            "outline only {:.1} ms, gradients {:.1} ms, contour seeds {:.1} ms",
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            (t3 - t2).as_secs_f64() * 1e3
        );
        let crease = CreaseParams {
            enabled: true,
            ..Default::default()
        };
        let t0 = Instant::now();
        let edges = crease_edges(&s.mesh, &crease).unwrap();
        let t1 = Instant::now();
        let _ = crease_mask(
            &s.gbuf,
            s.camera.px_per_mm,
            &s.screen,
            &s.mesh.triangles,
            &edges,
            &crease,
        )
        .unwrap();
        let t2 = Instant::now();
        eprintln!(
            "crease edges {:.1} ms ({} edges), crease mask {:.1} ms",
            (t1 - t0).as_secs_f64() * 1e3,
            edges.len(),
            (t2 - t1).as_secs_f64() * 1e3
        );
    }
}
