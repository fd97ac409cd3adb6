//! The rasterizer: nearest triangle and depth per pixel.
//!
//! # Method
//! Half-space (edge-function) rasterization in fixed point. Screen coordinates are rounded to
//! [`SUBPIXEL_BITS`] sub-pixel bits (1/256 px, half away from zero); the three edge functions
//! of a triangle are evaluated exactly in integers at the pixel centres `(i + ½, j + ½)` —
//! `i64` for vertices within ±2²¹ px of the origin, `i128` beyond that up to ±2⁴⁰ px — and
//! stepped incrementally across the pixels of the triangle's bounding box.
//!
//! # Coverage rule
//! A pixel centre belongs to a triangle when it lies strictly inside, or on an edge that is a
//! *top* or *left* edge of the triangle in the image (y down): equivalently, the sample point
//! is moved by an infinitesimal amount to the right and a much larger infinitesimal amount
//! down before the inside test. So a centre on an edge shared by two triangles belongs to
//! exactly one of them, a centre on a vertex to exactly one triangle of a fan around it: a
//! closed surface shows no cracks and a single-layer surface covers no centre twice. Both
//! windings are drawn (no culling).
//!
//! Skipped: triangles with an index outside the vertex array, with a non-finite vertex
//! coordinate (x, y or depth), with a vertex farther than ±2⁴⁰ px from the origin, and
//! triangles of zero area after rounding to fixed point. Triangles partly outside the image
//! are clipped to it.
//!
//! # Depth
//! The depth of a covered pixel is the triangle's depth plane through its three vertices (the
//! `f64` screen positions as given) evaluated in `f64` at the pixel centre — from its value at
//! the centre of the tile's first pixel plus whole-pixel steps, a few `f64` roundings — and
//! rounded to `f32`: within 1 `f32` ulp of the analytic plane (unless the plane's terms cancel
//! to a depth some 10⁸ times smaller than themselves). The nearest triangle wins (test `<` on
//! the stored `f32` depth); an equal `f32` depth goes to the lower triangle index, so the
//! result does not depend on the order of processing.
//!
//! # Parallel work
//! Triangles are binned into [`TILE_SIZE`]² pixel tiles: fixed chunks of the triangle list
//! (their size depends only on the triangle count) are binned in parallel and each tile reads
//! the chunks' lists in chunk order, so its triangles come in ascending index order. Rows of
//! tiles are rasterized in parallel, each owning its rows of the buffers. The output is
//! bit-identical for any number of threads. Small triangles (the common case for dense scans)
//! take a branch-free path: `i32` edge functions, a bit mask of the covered centres per row.
//!
//! Memory: one 56-byte record per (triangle, touched tile) pair besides the buffers, so a
//! great many triangles each covering a great many tiles cost much memory.

use std::ops::{Add, BitOr, Div, Mul, Sub};

use glam::DVec3;
use rayon::prelude::*;

/// Marks a pixel no triangle covers.
pub const NO_TRIANGLE: u32 = u32::MAX;

/// Sub-pixel bits of the fixed-point screen coordinates (1 px = 2⁸ units).
pub const SUBPIXEL_BITS: u32 = 8;

/// Side of the square screen tiles triangles are binned into, in pixels.
pub const TILE_SIZE: u32 = 1 << TILE_SHIFT;

const TILE_SHIFT: u32 = 6;
/// One pixel in fixed-point units.
const ONE: i64 = 1 << SUBPIXEL_BITS;
/// Half a pixel in fixed-point units (the offset of the pixel centre).
const HALF: i64 = ONE / 2;
/// Vertices with both fixed-point coordinates within ±this use `i64` edge functions.
const NEAR_LIMIT: i64 = 1 << 29;
/// Largest image side for which the `i64` edge functions cannot overflow.
const NEAR_MAX_SIDE: u32 = 1 << 20;
/// Largest accepted fixed-point coordinate magnitude (2⁴⁰ px).
const FAR_LIMIT: f64 = (1u64 << 48) as f64;
/// Marks a vertex that is not in the `i64` range (far or invalid) in the vertex table.
const NOT_NEAR: i32 = i32::MIN;
/// Smallest binning chunk (triangles).
const CHUNK_MIN: usize = 1 << 15;
/// Most binning chunks.
const MAX_CHUNKS: usize = 16;

/// Per pixel (row-major from the top-left): the nearest triangle and its depth.
#[derive(Debug, Clone, PartialEq)]
pub struct GBuffer {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Index of the nearest triangle, [`NO_TRIANGLE`] for background.
    pub tri: Vec<u32>,
    /// Depth (mm, smaller nearer) at the pixel centre; `f32::INFINITY` for background.
    pub depth: Vec<f32>,
}

impl GBuffer {
    /// An all-background buffer of `width × height` pixels.
    pub fn empty(width: u32, height: u32) -> GBuffer {
        let n = width as usize * height as usize;
        GBuffer {
            width,
            height,
            tri: vec![NO_TRIANGLE; n],
            depth: vec![f32::INFINITY; n],
        }
    }

    /// Index into [`GBuffer::tri`] and [`GBuffer::depth`] of pixel column `x`, row `y` (from
    /// the top). The caller keeps `x < width`, `y < height`.
    #[inline]
    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    /// The nearest triangle at pixel `(x, y)`, `None` for background or outside the image.
    #[inline]
    pub fn triangle_at(&self, x: u32, y: u32) -> Option<u32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let t = self.tri[self.index(x, y)];
        (t != NO_TRIANGLE).then_some(t)
    }
}

/// Rasterize `triangles` over vertices already in screen space (`x`, `y` in pixels with pixel
/// centres at `i + ½`, `z` the depth in mm, smaller nearer) into a `width × height` buffer.
///
/// Coverage follows the top-left rule in fixed point (see the [module docs](self)); both
/// windings are drawn (no culling); invalid and degenerate triangles are skipped. Per pixel
/// the result is the covering triangle with the smallest `f32` depth at the pixel centre, an
/// equal depth going to the lower triangle index. Runs on the current rayon pool; the result
/// is the same for any number of threads.
pub fn rasterize(screen: &[DVec3], triangles: &[[u32; 3]], width: u32, height: u32) -> GBuffer {
    let mut g = GBuffer {
        width,
        height,
        tri: Vec::new(),
        depth: Vec::new(),
    };
    rasterize_into(&mut g, screen, triangles, width, height);
    g
}

/// [`rasterize`] into an existing buffer, reusing its memory when it already holds
/// `width × height` pixels (rendering several views or styles of the same size then costs no
/// new allocation). The result is the same as [`rasterize`]'s.
pub fn rasterize_into(
    g: &mut GBuffer,
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    width: u32,
    height: u32,
) {
    rasterize_beyond_into(g, screen, triangles, width, height, f32::NEG_INFINITY);
}

/// [`rasterize_into`] keeping only what lies at a depth `≥ near` (mm): everything nearer the
/// viewer is cut away, as by a clipping plane parallel to the image (the section view of a
/// vessel drawing, which shows the inner surface beyond the cut). A pixel whose nearest
/// surfaces are all cut shows the next one behind the plane, or nothing.
pub fn rasterize_beyond_into(
    g: &mut GBuffer,
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    width: u32,
    height: u32,
    near: f32,
) {
    let n = width as usize * height as usize;
    g.width = width;
    g.height = height;
    if g.tri.len() != n || g.depth.len() != n {
        // Zeroed allocations are lazily mapped; the bands fill their own rows in parallel.
        g.tri = vec![0u32; n];
        g.depth = vec![0f32; n];
    }
    if n == 0 {
        return;
    }
    let setup = Setup::new(screen, triangles, width, height);
    let band_len = TILE_SIZE as usize * width as usize;
    g.tri
        .par_chunks_mut(band_len)
        .zip(g.depth.par_chunks_mut(band_len))
        .enumerate()
        .for_each(|(ty, (tri, depth))| {
            tri.fill(NO_TRIANGLE);
            depth.fill(f32::INFINITY);
            let w = width as usize;
            let y0 = ty as u32 * TILE_SIZE;
            setup.for_each_in_band(ty as u32, |ti, v, rect, plane| {
                v.scan(rect, &mut |y: u32, xa: u32, xb: u32| {
                    let zy = plane.row(y - rect.y0);
                    let r = (y - y0) as usize * w;
                    let (tri, depth) = (
                        &mut tri[r + xa as usize..=r + xb as usize],
                        &mut depth[r + xa as usize..=r + xb as usize],
                    );
                    for (i, (d, k)) in depth.iter_mut().zip(tri.iter_mut()).enumerate() {
                        let di = (xa - rect.x0) as usize + i;
                        let z = (zy + plane.zx * di as f64) as f32;
                        // Triangles come in ascending index order: `<` keeps the lower
                        // index on equal depth.
                        let nearer = z < *d && z >= near;
                        *d = if nearer { z } else { *d };
                        *k = if nearer { ti } else { *k };
                    }
                });
            });
        });
}

/// How many triangles cover each pixel centre of a `width × height` image (row-major from the
/// top-left), under exactly the coverage rule of [`rasterize`] (skipped triangles count
/// nowhere). A diagnostic for watertightness: a single-layer surface gives 1 inside its outline
/// and 0 outside, a closed surface an even count everywhere.
pub fn coverage_counts(
    screen: &[DVec3],
    triangles: &[[u32; 3]],
    width: u32,
    height: u32,
) -> Vec<u32> {
    let n = width as usize * height as usize;
    let mut counts = vec![0u32; n];
    if n == 0 {
        return counts;
    }
    let setup = Setup::new(screen, triangles, width, height);
    let band_len = TILE_SIZE as usize * width as usize;
    counts
        .par_chunks_mut(band_len)
        .enumerate()
        .for_each(|(ty, counts)| {
            let w = width as usize;
            let y0 = ty as u32 * TILE_SIZE;
            setup.for_each_in_band(ty as u32, |_, v, rect, _| {
                v.scan(rect, &mut |y: u32, xa: u32, xb: u32| {
                    let r = (y - y0) as usize * w;
                    for c in &mut counts[r + xa as usize..=r + xb as usize] {
                        *c += 1;
                    }
                });
            });
        });
    counts
}

/// Barycentric coordinates of the screen point `(x, y)` (pixels) in triangle `t`, relative to
/// its `f64` screen positions as given — the same positions [`rasterize`]'s depth plane goes
/// through, so `Σ lᵢ·zᵢ` reproduces the buffer's depth at a pixel centre (within rounding).
/// They sum to 1 and are all ≥ 0 inside. Coverage is decided on the vertices rounded to
/// 1/256 px, so at the centre of a pixel the rasterizer gave to `t` a coordinate can be
/// slightly negative (of the order of 1/512 px over the triangle's size); clamp before use
/// where that matters. A triangle of zero `f64` area gives `[1/3; 3]`.
///
/// The caller keeps the three indices of `t` below `screen.len()`.
#[inline]
pub fn barycentric(screen: &[DVec3], t: [u32; 3], x: f64, y: f64) -> [f64; 3] {
    let [a, b, c] = t.map(|i| screen[i as usize].truncate());
    let area = (b - a).perp_dot(c - a);
    if area == 0.0 || !area.is_finite() {
        return [1.0 / 3.0; 3];
    }
    let p = glam::DVec2::new(x, y);
    let wa = (c - b).perp_dot(p - b) / area;
    let wb = (a - c).perp_dot(p - c) / area;
    [wa, wb, 1.0 - wa - wb]
}

/// Integer types the edge functions are evaluated in (`i64`, or `i128` for far vertices).
trait EdgeInt:
    Copy
    + From<i64>
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + BitOr<Output = Self>
    + PartialOrd
{
    /// The value as `u32`, for values known to lie in `0..=u32::MAX`.
    fn low_u32(self) -> u32;
}

impl EdgeInt for i64 {
    #[inline(always)]
    fn low_u32(self) -> u32 {
        self as u32
    }
}

impl EdgeInt for i128 {
    #[inline(always)]
    fn low_u32(self) -> u32 {
        self as u32
    }
}

/// An inclusive rectangle of pixel indices: columns `x0..=x1`, rows `y0..=y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

/// A triangle in fixed point, counter-clockwise in the sense that all three edge functions are
/// positive inside; `far` when a vertex is outside the `i64` range.
#[derive(Debug, Clone, Copy)]
struct FixedTri {
    v: [[i64; 2]; 3],
    far: bool,
}

/// The pixel indices `i` with `lo ≤ 256·i + 128 ≤ hi`, clipped to `0..n`.
#[inline]
fn pixel_span(lo: i64, hi: i64, n: u32) -> Option<(u32, u32)> {
    // ceil((lo − ½)/1) and floor((hi − ½)/1) in pixel units; arithmetic shifts floor.
    let a = ((lo - HALF + ONE - 1) >> SUBPIXEL_BITS).max(0);
    let b = ((hi - HALF) >> SUBPIXEL_BITS).min(n as i64 - 1);
    (a <= b).then_some((a as u32, b as u32))
}

impl FixedTri {
    /// Orient the triangle (positive inside) and find the pixel centres of its bounding box in
    /// the image; `None` when it has zero area or its box holds no pixel centre of the image.
    #[inline]
    fn new(mut v: [[i64; 2]; 3], far: bool, width: u32, height: u32) -> Option<(FixedTri, Rect)> {
        let (e1, e2) = (
            [v[1][0] - v[0][0], v[1][1] - v[0][1]],
            [v[2][0] - v[0][0], v[2][1] - v[0][1]],
        );
        let positive = if far {
            let area = e1[0] as i128 * e2[1] as i128 - e1[1] as i128 * e2[0] as i128;
            if area == 0 {
                return None;
            }
            area > 0
        } else {
            let area = e1[0] * e2[1] - e1[1] * e2[0];
            if area == 0 {
                return None;
            }
            area > 0
        };
        // The edge function of edge a → b is (b − a) × (p − a); positive inside when the
        // triangle's signed area (b − a) × (c − a) is positive.
        if !positive {
            v.swap(1, 2);
        }
        let xmin = v[0][0].min(v[1][0]).min(v[2][0]);
        let xmax = v[0][0].max(v[1][0]).max(v[2][0]);
        let ymin = v[0][1].min(v[1][1]).min(v[2][1]);
        let ymax = v[0][1].max(v[1][1]).max(v[2][1]);
        let (x0, x1) = pixel_span(xmin, xmax, width)?;
        let (y0, y1) = pixel_span(ymin, ymax, height)?;
        Some((FixedTri { v, far }, Rect { x0, x1, y0, y1 }))
    }

    /// Call `span(y, xa, xb)` for every row `y` of `rect` (inside the triangle's bounding
    /// box) with the covered pixel centres `xa..=xb` of that row (a convex triangle covers a
    /// contiguous run), rows from the top; rows without covered centres are left out.
    #[inline]
    fn scan(&self, rect: Rect, span: &mut impl FnMut(u32, u32, u32)) {
        if self.far {
            scan_edges::<i128>(&self.v, rect, span);
        } else if rect.x1 - rect.x0 < NARROW && self.extent() <= SMALL_EXTENT {
            scan_small(&self.v, rect, span);
        } else {
            scan_edges::<i64>(&self.v, rect, span);
        }
    }

    /// The larger side of the triangle's bounding box, in fixed-point units.
    #[inline]
    fn extent(&self) -> i64 {
        let v = &self.v;
        let w = v[0][0].max(v[1][0]).max(v[2][0]) - v[0][0].min(v[1][0]).min(v[2][0]);
        let h = v[0][1].max(v[1][1]).max(v[2][1]) - v[0][1].min(v[1][1]).min(v[2][1]);
        w.max(h)
    }
}

/// Triangles whose bounding box is at most this large (fixed-point units, 64 px) have edge
/// functions within ±2³⁰ over their box widened by [`NARROW`] px: exact in `i32`.
const SMALL_EXTENT: i64 = 1 << 14;

/// [`scan_edges`] for a small triangle (bounding box within [`SMALL_EXTENT`]) over a rectangle
/// less than [`NARROW`] px wide: `i32` edge functions, eight columns at a time.
#[inline(always)]
fn scan_small(v: &[[i64; 2]; 3], rect: Rect, span: &mut impl FnMut(u32, u32, u32)) {
    let px = ((rect.x0 as i64) << SUBPIXEL_BITS) + HALF;
    let py = ((rect.y0 as i64) << SUBPIXEL_BITS) + HALF;
    let mut row = [0i32; 3];
    let mut sy = [0i32; 3];
    let mut off = [[0i32; NARROW as usize]; 3];
    for k in 0..3 {
        let a = v[k];
        let b = v[(k + 1) % 3];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        // the top-left rule as in `scan_edges`
        let bias = if dx > 0 || (dx == 0 && dy < 0) { 0 } else { 1 };
        row[k] = (dx * (py - a[1]) - dy * (px - a[0]) - bias) as i32;
        sy[k] = (dx * ONE) as i32;
        for (j, o) in off[k].iter_mut().enumerate() {
            *o = (-dy * ONE * j as i64) as i32;
        }
    }
    let valid = (2u32 << (rect.x1 - rect.x0)) - 1;
    for y in rect.y0..=rect.y1 {
        let mut m = 0u32;
        let columns = off[0].iter().zip(&off[1]).zip(&off[2]).enumerate();
        for (j, ((o0, o1), o2)) in columns {
            let e = (row[0] + o0) | (row[1] + o1) | (row[2] + o2);
            m |= ((e >= 0) as u32) << j;
        }
        m &= valid;
        if m != 0 {
            span(
                y,
                rect.x0 + m.trailing_zeros(),
                rect.x0 + 31 - m.leading_zeros(),
            );
        }
        row = [row[0] + sy[0], row[1] + sy[1], row[2] + sy[2]];
    }
}

/// Rows of the bounding box at most this wide are walked pixel by pixel; wider rows solve for
/// their run with one division per edge.
const NARROW: u32 = 8;

/// The edge-function walk over `rect` in the integer type `T` (exact for the vertex range the
/// caller chose `T` for).
#[inline(always)]
fn scan_edges<T: EdgeInt>(v: &[[i64; 2]; 3], rect: Rect, span: &mut impl FnMut(u32, u32, u32)) {
    let px = ((rect.x0 as i64) << SUBPIXEL_BITS) + HALF;
    let py = ((rect.y0 as i64) << SUBPIXEL_BITS) + HALF;
    let zero = T::from(0);
    let mut row = [zero; 3];
    let mut sx = [zero; 3];
    let mut sy = [zero; 3];
    for k in 0..3 {
        let a = v[k];
        let b = v[(k + 1) % 3];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        // Top-left rule: a centre exactly on the edge is inside when the sample moved by
        // (ε², ε) (right a little, down more) is, i.e. for dx > 0, or dx = 0 and dy < 0.
        let bias = if dx > 0 || (dx == 0 && dy < 0) { 0 } else { 1 };
        row[k] =
            T::from(dx) * T::from(py - a[1]) - T::from(dy) * T::from(px - a[0]) - T::from(bias);
        sx[k] = T::from(-dy * ONE);
        sy[k] = T::from(dx * ONE);
    }
    let last = rect.x1 - rect.x0;
    if last < NARROW {
        // Branch-free: a bit mask of the covered centres of the row.
        let valid = (2u32 << last) - 1;
        for y in rect.y0..=rect.y1 {
            let mut m = 0u32;
            let mut e = row;
            for j in 0..NARROW {
                m |= (((e[0] | e[1] | e[2]) >= zero) as u32) << j;
                e = [e[0] + sx[0], e[1] + sx[1], e[2] + sx[2]];
            }
            m &= valid;
            if m != 0 {
                let a = m.trailing_zeros();
                let b = 31 - m.leading_zeros();
                span(y, rect.x0 + a, rect.x0 + b);
            }
            row = [row[0] + sy[0], row[1] + sy[1], row[2] + sy[2]];
        }
    } else {
        let n = T::from(last as i64);
        for y in rect.y0..=rect.y1 {
            // the steps j = 0..=last with e + s·j ≥ 0 for all three edges
            let (mut lo, mut hi) = (zero, n);
            for k in 0..3 {
                let (e, s) = (row[k], sx[k]);
                if s > zero {
                    if e < zero {
                        let j = (zero - e + s - T::from(1)) / s;
                        lo = if j > lo { j } else { lo };
                    }
                } else if s < zero {
                    if e < zero {
                        hi = T::from(-1);
                    } else {
                        let j = e / (zero - s);
                        hi = if j < hi { j } else { hi };
                    }
                } else if e < zero {
                    hi = T::from(-1);
                }
            }
            if lo <= hi {
                // 0 ≤ lo ≤ hi ≤ last here
                span(y, rect.x0 + T::low_u32(lo), rect.x0 + T::low_u32(hi));
            }
            row = [row[0] + sy[0], row[1] + sy[1], row[2] + sy[2]];
        }
    }
}

/// A triangle's depth plane `z = z₀ + zₓ·(x − x₀) + z_y·(y − y₀)` in screen pixels.
#[derive(Debug, Clone, Copy)]
struct Plane {
    x0: f64,
    y0: f64,
    z0: f64,
    zx: f64,
    zy: f64,
}

impl Plane {
    /// The plane through the `f64` screen positions of `t`; if those are collinear (possible
    /// when only rounding to fixed point gave the triangle an area), through the fixed-point
    /// positions with the given depths.
    fn new(screen: &[DVec3], t: [u32; 3]) -> Plane {
        let [a, b, c] = t.map(|i| screen[i as usize]);
        Plane::through(a, b, c).unwrap_or_else(|| {
            let snap = |p: DVec3| match fixed_vertex(p) {
                Some([x, y]) => DVec3::new(x as f64 / ONE as f64, y as f64 / ONE as f64, p.z),
                None => p,
            };
            Plane::through(snap(a), snap(b), snap(c)).unwrap_or(Plane {
                x0: a.x,
                y0: a.y,
                z0: a.z.min(b.z).min(c.z),
                zx: 0.0,
                zy: 0.0,
            })
        })
    }

    fn through(a: DVec3, b: DVec3, c: DVec3) -> Option<Plane> {
        let (d1, d2) = (b - a, c - a);
        let det = d1.x * d2.y - d1.y * d2.x;
        let zx = (d1.z * d2.y - d2.z * d1.y) / det;
        let zy = (d2.z * d1.x - d1.z * d2.x) / det;
        (det != 0.0 && zx.is_finite() && zy.is_finite()).then_some(Plane {
            x0: a.x,
            y0: a.y,
            z0: a.z,
            zx,
            zy,
        })
    }

    /// The plane relative to the centre of pixel `(x, y)`.
    #[inline]
    fn at_pixel(&self, x: u32, y: u32) -> TilePlane {
        let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
        TilePlane {
            z: self.z0 + self.zx * (px - self.x0) + self.zy * (py - self.y0),
            zx: self.zx,
            zy: self.zy,
        }
    }
}

/// A screen coordinate in fixed point (rounded half away from zero), `None` when not finite
/// or beyond ±2⁴⁰ px.
#[inline]
fn fixed(v: f64) -> Option<i64> {
    let s = v * ONE as f64;
    if s.is_nan() || s.abs() > FAR_LIMIT {
        return None;
    }
    // Truncation and the remainder are exact in this range.
    let t = s as i64;
    let r = s - t as f64;
    Some(t + (r >= 0.5) as i64 - (r <= -0.5) as i64)
}

/// A vertex in fixed point, `None` when it cannot be drawn (a non-finite coordinate or depth,
/// or too far out).
#[inline]
fn fixed_vertex(p: DVec3) -> Option<[i64; 2]> {
    if !p.z.is_finite() {
        return None;
    }
    Some([fixed(p.x)?, fixed(p.y)?])
}

/// One triangle in one tile: for a triangle in the `i64` range its oriented fixed-point
/// vertices (`v[0][0] == NOT_NEAR` for the others), its pixel box within the tile relative to
/// the tile's top-left pixel, and its depth plane relative to that pixel's centre.
#[derive(Debug, Clone, Copy)]
struct Entry {
    v: [[i32; 2]; 3],
    ti: u32,
    /// `x0, x1, y0, y1` (inclusive), each in `0..TILE_SIZE`.
    rect: [u8; 4],
    plane: TilePlane,
}

/// A depth plane relative to the centre of one pixel: `z(i, j) = z + zx·i + zy·j` at the centre
/// of the pixel `i` columns right and `j` rows below it.
#[derive(Debug, Clone, Copy, Default)]
struct TilePlane {
    z: f64,
    zx: f64,
    zy: f64,
}

impl TilePlane {
    /// The depth at the centre of the pixel `j` rows below the origin pixel.
    #[inline(always)]
    fn row(&self, j: u32) -> f64 {
        self.z + self.zy * j as f64
    }
}

/// The triangles of one binning chunk sorted by tile: tile `t` holds
/// `items[offsets[t]..offsets[t + 1]]`, in ascending triangle order.
struct ChunkBins {
    offsets: Vec<usize>,
    items: Vec<Entry>,
}

/// Everything the tile pass needs: the vertices in fixed point and the binned triangles.
struct Setup<'a> {
    screen: &'a [DVec3],
    triangles: &'a [[u32; 3]],
    /// Fixed-point vertices in the `i64` range; `[NOT_NEAR, 0]` for the others.
    near: Vec<[i32; 2]>,
    width: u32,
    height: u32,
    tiles_x: u32,
    chunks: Vec<ChunkBins>,
}

impl<'a> Setup<'a> {
    fn new(screen: &'a [DVec3], triangles: &'a [[u32; 3]], width: u32, height: u32) -> Setup<'a> {
        let near_ok = width.max(height) <= NEAR_MAX_SIDE;
        let near: Vec<[i32; 2]> = screen
            .par_iter()
            .with_min_len(1 << 14)
            .map(|&p| match fixed_vertex(p) {
                Some([x, y]) if near_ok && x.abs() <= NEAR_LIMIT && y.abs() <= NEAR_LIMIT => {
                    [x as i32, y as i32]
                }
                _ => [NOT_NEAR, 0],
            })
            .collect();
        let tiles_x = width.div_ceil(TILE_SIZE);
        let tiles_y = height.div_ceil(TILE_SIZE);
        let mut s = Setup {
            screen,
            triangles,
            near,
            width,
            height,
            tiles_x,
            chunks: Vec::new(),
        };
        let n_tiles = tiles_x as usize * tiles_y as usize;
        let chunk = CHUNK_MIN.max(triangles.len().div_ceil(MAX_CHUNKS));
        let chunks: Vec<ChunkBins> = triangles
            .par_chunks(chunk)
            .enumerate()
            .map(|(c, tris)| s.bin_chunk(c * chunk, tris.len(), n_tiles))
            .collect();
        s.chunks = chunks;
        s
    }

    /// Triangle `ti` in fixed point with its pixel box in the image, `None` when skipped.
    #[inline]
    fn triangle(&self, ti: usize) -> Option<(FixedTri, Rect)> {
        let t = self.triangles[ti];
        let n = self.near.len();
        if t.iter().any(|&i| i as usize >= n) {
            return None;
        }
        let [a, b, c] = t.map(|i| self.near[i as usize]);
        if a[0] != NOT_NEAR && b[0] != NOT_NEAR && c[0] != NOT_NEAR {
            let v = [a, b, c].map(|p| [p[0] as i64, p[1] as i64]);
            FixedTri::new(v, false, self.width, self.height)
        } else {
            let v = [
                fixed_vertex(self.screen[t[0] as usize])?,
                fixed_vertex(self.screen[t[1] as usize])?,
                fixed_vertex(self.screen[t[2] as usize])?,
            ];
            FixedTri::new(v, true, self.width, self.height)
        }
    }

    /// Bin the `len` triangles from `start` by the tiles their pixel boxes touch (two passes
    /// over the chunk: count, then fill).
    fn bin_chunk(&self, start: usize, len: usize, n_tiles: usize) -> ChunkBins {
        let mut counts = vec![0usize; n_tiles + 1];
        let tx = self.tiles_x as usize;
        for ti in start..start + len {
            if let Some((_, r)) = self.triangle(ti) {
                for y in r.y0 >> TILE_SHIFT..=r.y1 >> TILE_SHIFT {
                    for x in r.x0 >> TILE_SHIFT..=r.x1 >> TILE_SHIFT {
                        counts[y as usize * tx + x as usize + 1] += 1;
                    }
                }
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let total = counts[n_tiles];
        let mut cursor = counts.clone();
        let mut items = Vec::with_capacity(total);
        // Every slot is written exactly once below; start from a cheap value.
        items.resize(
            total,
            Entry {
                v: [[0; 2]; 3],
                ti: 0,
                rect: [0; 4],
                plane: TilePlane::default(),
            },
        );
        let mask = TILE_SIZE - 1;
        for ti in start..start + len {
            let Some((f, r)) = self.triangle(ti) else {
                continue;
            };
            let v = if f.far {
                [[NOT_NEAR, 0]; 3]
            } else {
                f.v.map(|p| [p[0] as i32, p[1] as i32])
            };
            let plane = Plane::new(self.screen, self.triangles[ti]);
            let (tx0, tx1) = (r.x0 >> TILE_SHIFT, r.x1 >> TILE_SHIFT);
            let (ty0, ty1) = (r.y0 >> TILE_SHIFT, r.y1 >> TILE_SHIFT);
            for y in ty0..=ty1 {
                let ya = if y == ty0 { r.y0 & mask } else { 0 };
                let yb = if y == ty1 { r.y1 & mask } else { mask };
                for x in tx0..=tx1 {
                    let xa = if x == tx0 { r.x0 & mask } else { 0 };
                    let xb = if x == tx1 { r.x1 & mask } else { mask };
                    let k = y as usize * tx + x as usize;
                    items[cursor[k]] = Entry {
                        v,
                        ti: ti as u32,
                        rect: [xa as u8, xb as u8, ya as u8, yb as u8],
                        plane: plane.at_pixel(x << TILE_SHIFT, y << TILE_SHIFT),
                    };
                    cursor[k] += 1;
                }
            }
        }
        ChunkBins {
            offsets: counts,
            items,
        }
    }

    /// Call `f(index, fixed triangle, rect, plane)` for every triangle binned into the tile
    /// row `ty`, tile by tile from the left, in ascending triangle order within each tile,
    /// `rect` being the triangle's pixel box within the tile (image pixel indices) and `plane`
    /// its depth plane relative to the centre of the pixel `(rect.x0, rect.y0)`.
    fn for_each_in_band(&self, ty: u32, mut f: impl FnMut(u32, FixedTri, Rect, TilePlane)) {
        for tx in 0..self.tiles_x {
            let (x0, y0) = (tx * TILE_SIZE, ty * TILE_SIZE);
            let k = ty as usize * self.tiles_x as usize + tx as usize;
            for c in &self.chunks {
                for e in &c.items[c.offsets[k]..c.offsets[k + 1]] {
                    let (dx, dy) = (e.rect[0] as u32, e.rect[2] as u32);
                    let r = Rect {
                        x0: x0 + dx,
                        x1: x0 + e.rect[1] as u32,
                        y0: y0 + dy,
                        y1: y0 + e.rect[3] as u32,
                    };
                    let p = &e.plane;
                    let plane = TilePlane {
                        z: p.z + p.zx * dx as f64 + p.zy * dy as f64,
                        ..*p
                    };
                    if e.v[0][0] != NOT_NEAR {
                        let v = e.v.map(|p| [p[0] as i64, p[1] as i64]);
                        f(e.ti, FixedTri { v, far: false }, r, plane);
                    } else if let Some((v, _)) = self.triangle(e.ti as usize) {
                        f(e.ti, v, r, plane);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::{Camera, View};
    use crate::synth::rng::Rng;

    /// The spacing of `f32` values at the magnitude of `z`.
    fn ulp32(z: f64) -> f64 {
        let f = (z as f32).abs();
        (f32::from_bits(f.to_bits() + 1) - f) as f64
    }

    /// Reference coverage written from the definition: exact `i128` edge functions of the
    /// vertices rounded to 1/256 px, ties on an edge decided by moving the sample point by
    /// (ε², ε), ε → 0.
    fn covers_reference(tri: [DVec3; 3], px: u32, py: u32) -> bool {
        let q = |v: f64| (v * 256.0).round() as i128;
        let mut v = tri.map(|p| [q(p.x), q(p.y)]);
        let area =
            (v[1][0] - v[0][0]) * (v[2][1] - v[0][1]) - (v[1][1] - v[0][1]) * (v[2][0] - v[0][0]);
        if area == 0 {
            return false;
        }
        if area < 0 {
            v.swap(1, 2);
        }
        let p = [256 * px as i128 + 128, 256 * py as i128 + 128];
        (0..3).all(|k| {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let e = dx * (p[1] - a[1]) - dy * (p[0] - a[0]);
            // e(p + δ) = e + dx·δy − dy·δx with δ = (ε², ε)
            e > 0 || (e == 0 && (dx > 0 || (dx == 0 && dy < 0)))
        })
    }

    /// Reference G-buffer by brute force: per pixel the lexicographic minimum of (f32 depth of
    /// the plane at the centre, triangle index) over the covering triangles.
    fn rasterize_reference(screen: &[DVec3], tris: &[[u32; 3]], w: u32, h: u32) -> GBuffer {
        let mut g = GBuffer::empty(w, h);
        for (ti, t) in tris.iter().enumerate() {
            let p = t.map(|i| screen[i as usize]);
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            for y in 0..h {
                for x in 0..w {
                    if covers_reference(p, x, y) {
                        let l = barycentric(screen, *t, x as f64 + 0.5, y as f64 + 0.5);
                        let z = (l[0] * p[0].z + l[1] * p[1].z + l[2] * p[2].z) as f32;
                        let i = g.index(x, y);
                        if z < g.depth[i] {
                            g.depth[i] = z;
                            g.tri[i] = ti as u32;
                        }
                    }
                }
            }
        }
        g
    }

    /// A planar grid of `n × n` vertices 2 px apart from (10.5, 10.5) (pixel centres), the
    /// outline moved to 10.25 and `10.5 + 2(n−1) + 0.25`. Interior vertices: a third exactly
    /// on their pixel centre, a third jittered by multiples of 1/256 px, a third by arbitrary
    /// amounts (|jitter| ≤ 0.45 px, so no triangle folds over). Each cell is split along a
    /// random diagonal, each triangle gets a random winding. Returns the vertices, the
    /// triangles and the outline `(lo, hi)` (the same in x and y).
    fn jittered_grid(n: usize, seed: u64) -> (Vec<DVec3>, Vec<[u32; 3]>, f64, f64) {
        let mut rng = Rng::new(seed);
        let (lo, hi) = (10.25, 10.5 + 2.0 * (n - 1) as f64 + 0.25);
        let mut pts = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let base = |k: usize| 10.5 + 2.0 * k as f64;
                let mut p = DVec3::new(base(i), base(j), 0.0);
                let edge = |k: usize| k == 0 || k == n - 1;
                if !edge(i) && !edge(j) {
                    match rng.below(3) {
                        0 => {}
                        1 => {
                            p.x += rng.range(-115.0, 116.0).floor() / 256.0;
                            p.y += rng.range(-115.0, 116.0).floor() / 256.0;
                        }
                        _ => {
                            p.x += rng.range(-0.45, 0.45);
                            p.y += rng.range(-0.45, 0.45);
                        }
                    }
                }
                if i == 0 {
                    p.x = lo;
                }
                if i == n - 1 {
                    p.x = hi;
                }
                if j == 0 {
                    p.y = lo;
                }
                if j == n - 1 {
                    p.y = hi;
                }
                p.z = rng.range(-50.0, 50.0);
                pts.push(p);
            }
        }
        let mut tris = Vec::with_capacity(2 * (n - 1) * (n - 1));
        let id = |i: usize, j: usize| (j * n + i) as u32;
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                let pair = if rng.below(2) == 0 {
                    [[a, b, c], [a, c, d]]
                } else {
                    [[a, b, d], [b, c, d]]
                };
                for t in pair {
                    let [p, q, r] = t.map(|k| pts[k as usize]);
                    // no fold-over: every triangle keeps the grid's orientation
                    assert!((q - p).truncate().perp_dot((r - p).truncate()) > 0.1);
                    tris.push(if rng.below(2) == 0 {
                        t
                    } else {
                        [t[0], t[2], t[1]]
                    });
                }
            }
        }
        (pts, tris, lo, hi)
    }

    #[test]
    fn single_layer_grid_covers_every_inner_centre_exactly_once() {
        let n = 600; // 717 602 triangles
        let (pts, tris, lo, hi) = jittered_grid(n, 7);
        let (w, h) = (1220, 1230);
        let counts = coverage_counts(&pts, &tris, w, h);
        let g = rasterize(&pts, &tris, w, h);
        let mut inner = 0usize;
        for y in 0..h {
            for x in 0..w {
                let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                let inside = cx > lo && cx < hi && cy > lo && cy < hi;
                let i = g.index(x, y);
                assert_eq!(counts[i], inside as u32, "pixel ({x}, {y})");
                assert_eq!(g.tri[i] != NO_TRIANGLE, inside, "pixel ({x}, {y})");
                inner += inside as usize;
            }
        }
        assert_eq!(inner, 1199 * 1199);
        // The rasterized triangle is the one covering the centre.
        for y in (0..h).step_by(7) {
            for x in (0..w).step_by(5) {
                let t = g.tri[g.index(x, y)];
                if t != NO_TRIANGLE {
                    let p = tris[t as usize].map(|k| pts[k as usize]);
                    assert!(covers_reference(p, x, y));
                }
            }
        }
    }

    #[test]
    fn shared_edges_through_pixel_centres_and_fans_on_centres() {
        // Vertices exactly on pixel centres, edges axis-aligned and at ±45° through centres:
        // an 8-triangle fan around (20.5, 20.5) and a strip of right triangles.
        let c = DVec3::new(20.5, 20.5, 1.0);
        let ring: Vec<DVec3> = [
            (4.0, 0.0),
            (4.0, 4.0),
            (0.0, 4.0),
            (-4.0, 4.0),
            (-4.0, 0.0),
            (-4.0, -4.0),
            (0.0, -4.0),
            (4.0, -4.0),
        ]
        .iter()
        .map(|&(dx, dy)| c + DVec3::new(dx, dy, 0.0))
        .collect();
        let mut pts = vec![c];
        pts.extend(ring);
        let mut tris: Vec<[u32; 3]> = (0..8).map(|k| [0, 1 + k, 1 + (k + 1) % 8]).collect();
        tris[3] = [tris[3][0], tris[3][2], tris[3][1]]; // one clockwise
        let counts = coverage_counts(&pts, &tris, 48, 48);
        for y in 0..48u32 {
            for x in 0..48u32 {
                let (dx, dy) = (x as f64 + 0.5 - 20.5, y as f64 + 0.5 - 20.5);
                let want = if dx.abs() < 4.0 && dy.abs() < 4.0 {
                    1
                } else if dx.abs() > 4.0 || dy.abs() > 4.0 {
                    0
                } else {
                    counts[(y * 48 + x) as usize].min(1) // on the outline: 0 or 1
                };
                assert_eq!(counts[(y * 48 + x) as usize], want, "({x}, {y})");
            }
        }
        // The centre of the fan belongs to exactly one of its triangles.
        assert_eq!(counts[20 * 48 + 20], 1);
        // Two squares sharing all four sides with the fan's outline: cover it exactly once
        // with the fan in the middle of a 3 × 3 block of such squares.
        let mut big = pts.clone();
        let mut bt = tris.clone();
        for (ox, oy) in [(-8.0, 0.0), (8.0, 0.0), (0.0, -8.0), (0.0, 8.0)] {
            let base = big.len() as u32;
            for (dx, dy) in [(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)] {
                big.push(c + DVec3::new(ox + dx, oy + dy, 0.0));
            }
            bt.push([base, base + 1, base + 2]);
            bt.push([base, base + 3, base + 2]);
        }
        let counts = coverage_counts(&big, &bt, 48, 48);
        for y in 0..48u32 {
            for x in 0..48u32 {
                let (dx, dy) = (x as f64 + 0.5 - 20.5, y as f64 + 0.5 - 20.5);
                let cross =
                    (dx.abs() < 12.0 && dy.abs() < 4.0) || (dx.abs() < 4.0 && dy.abs() < 12.0);
                if cross {
                    assert_eq!(counts[(y * 48 + x) as usize], 1, "({x}, {y})");
                }
                assert!(counts[(y * 48 + x) as usize] <= 1, "({x}, {y})");
            }
        }
    }

    /// The icosphere of `r` mm seen from the front at `p` px/mm with its screen vertices.
    fn sphere_scene(r: f64, level: u32, p: f64) -> (crate::mesh::Mesh, Camera, Vec<DVec3>) {
        let m = crate::synth::icosphere(r, level);
        let cam = Camera::fit(&m.positions, View::Front, p, 2.0).unwrap();
        let s = m.positions.iter().map(|&q| cam.project(q)).collect();
        (m, cam, s)
    }

    #[test]
    fn closed_sphere_has_no_cracks_and_shows_its_front() {
        let (r, p) = (50.0, 8.0);
        let (m, cam, screen) = sphere_scene(r, 5, p);
        // The polyhedron contains the ball of the smallest face-plane distance r_in and lies
        // inside the sphere: its outline lies between the discs of r_in and r.
        let r_in = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                (b - a).cross(c - a).normalize().dot(a).abs()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(r_in < r && r_in > 0.999 * r);
        let (w, h) = (cam.width, cam.height);
        let counts = coverage_counts(&screen, &m.triangles, w, h);
        let g = rasterize(&screen, &m.triangles, w, h);
        let centre = cam.project(DVec3::ZERO);
        let slack = 1.0 / 256.0; // vertices move by ≤ 1/512 px in fixed point
        let mut inside = 0;
        for y in 0..h {
            for x in 0..w {
                let i = g.index(x, y);
                let rho = ((x as f64 + 0.5 - centre.x).powi(2)
                    + (y as f64 + 0.5 - centre.y).powi(2))
                .sqrt()
                    / p;
                assert_eq!(counts[i] % 2, 0, "odd coverage at ({x}, {y})");
                if rho < r_in - slack / p {
                    assert_eq!(counts[i], 2, "({x}, {y})");
                    inside += 1;
                } else if rho > r + slack / p {
                    assert_eq!(counts[i], 0, "({x}, {y})");
                }
                assert_eq!(g.tri[i] != NO_TRIANGLE, counts[i] > 0);
                let t = g.tri[i];
                if t != NO_TRIANGLE {
                    // the visible face faces the viewer, its depth is that of the front
                    // half of the polyhedron: between the sphere and the ball of r_in
                    let [a, b, c] = m.triangles[t as usize].map(|k| m.positions[k as usize]);
                    let nz = cam.to_view((b - a).cross(c - a)).z;
                    assert!(nz > 0.0, "back face visible at ({x}, {y})");
                    let d = g.depth[i] as f64;
                    let front = -(r * r - rho * rho).max(0.0).sqrt();
                    assert!(d >= front - 1e-4, "({x}, {y}) {d} {front}");
                    if rho < r_in {
                        let inner = -(r_in * r_in - rho * rho).sqrt();
                        assert!(d <= inner + 1e-4, "({x}, {y}) {d} {inner}");
                    }
                }
            }
        }
        let disc = std::f64::consts::PI * (r_in * p).powi(2);
        assert!((inside as f64 - disc).abs() < 0.01 * disc);
    }

    #[test]
    fn closed_torus_coverage_is_even_everywhere() {
        let m = crate::synth::torus(60.0, 25.0, 300, 120);
        // 30° up: the hole stays open (60 mm · sin 30° > 25 mm), the tube overlaps itself
        // towards the ends of the hole
        let view = View::Angle {
            azimuth_deg: 30.0,
            elevation_deg: 30.0,
        };
        let cam = Camera::fit(&m.positions, view, 5.0, 1.0).unwrap();
        let screen: Vec<DVec3> = m.positions.iter().map(|&q| cam.project(q)).collect();
        let counts = coverage_counts(&screen, &m.triangles, cam.width, cam.height);
        let g = rasterize(&screen, &m.triangles, cam.width, cam.height);
        assert!(counts.iter().all(|c| c % 2 == 0));
        assert!(counts.contains(&4));
        let covered = counts.iter().filter(|&&c| c > 0).count();
        for (i, &c) in counts.iter().enumerate() {
            assert_eq!(g.tri[i] != NO_TRIANGLE, c > 0);
        }
        // a large part of the image, with the hole in the middle open
        assert!(covered > counts.len() / 3);
        let mid = cam.project(DVec3::ZERO);
        assert_eq!(counts[g.index(mid.x as u32, mid.y as u32)], 0);
    }

    #[test]
    fn depth_is_the_plane_at_the_pixel_centre_within_one_ulp() {
        let (mut pts, tris, _, _) = jittered_grid(120, 3);
        let mut rng = Rng::new(11);
        for p in &mut pts {
            p.z = 300.0 + rng.range(-40.0, 40.0);
        }
        let (w, h) = (260, 250);
        let g = rasterize(&pts, &tris, w, h);
        let mut checked = 0;
        for y in 0..h {
            for x in 0..w {
                let i = g.index(x, y);
                let t = g.tri[i];
                if t == NO_TRIANGLE {
                    assert_eq!(g.depth[i], f32::INFINITY);
                    continue;
                }
                // the plane through the three vertices by Cramer's rule
                let [a, b, c] = tris[t as usize].map(|k| pts[k as usize]);
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let det = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
                let s = ((px - a.x) * (c.y - a.y) - (c.x - a.x) * (py - a.y)) / det;
                let u = ((b.x - a.x) * (py - a.y) - (px - a.x) * (b.y - a.y)) / det;
                let z = a.z + s * (b.z - a.z) + u * (c.z - a.z);
                assert!(
                    (g.depth[i] as f64 - z).abs() <= ulp32(z),
                    "({x}, {y}): {} vs {z}",
                    g.depth[i]
                );
                checked += 1;
            }
        }
        assert!(checked > 200 * 200);
    }

    #[test]
    fn a_100_mm_cube_at_600_dpi_spans_2362_px() {
        let mut pts = Vec::new();
        for k in 0..8 {
            pts.push(DVec3::new(
                100.0 * (k & 1) as f64,
                100.0 * ((k >> 1) & 1) as f64,
                100.0 * ((k >> 2) & 1) as f64,
            ));
        }
        // 12 triangles, two per face
        let faces = [
            [0, 1, 3, 2],
            [4, 6, 7, 5],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 5, 7, 3],
        ];
        let tris: Vec<[u32; 3]> = faces
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect();
        let p = 600.0 / 25.4;
        let cam = Camera::fit(&pts, View::Front, p, 0.0).unwrap();
        let screen: Vec<DVec3> = pts.iter().map(|&q| cam.project(q)).collect();
        let g = rasterize(&screen, &tris, cam.width, cam.height);
        let (w, h) = (cam.width, cam.height);
        let row = |y: u32| {
            (0..w)
                .filter(|&x| g.tri[g.index(x, y)] != NO_TRIANGLE)
                .count()
        };
        let col = |x: u32| {
            (0..h)
                .filter(|&y| g.tri[g.index(x, y)] != NO_TRIANGLE)
                .count()
        };
        for k in [1, h / 3, h / 2, h - 2] {
            assert!(row(k).abs_diff(2362) <= 1, "row {k}: {}", row(k));
        }
        for k in [1, w / 3, w / 2, w - 2] {
            assert!(col(k).abs_diff(2362) <= 1, "column {k}: {}", col(k));
        }
        // the front face (y = 0, depth 0) is the visible one
        let i = g.index(w / 2, h / 2);
        assert_eq!(g.depth[i], 0.0);
        assert!(g.tri[i] == 4 || g.tri[i] == 5, "{}", g.tri[i]);
    }

    #[test]
    fn output_is_identical_for_any_number_of_threads() {
        let m = crate::synth::torus(60.0, 25.0, 400, 200);
        let view = View::Angle {
            azimuth_deg: 10.0,
            elevation_deg: 60.0,
        };
        let cam = Camera::fit(&m.positions, view, 4.0, 1.0).unwrap();
        let screen: Vec<DVec3> = m.positions.iter().map(|&q| cam.project(q)).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                (
                    rasterize(&screen, &m.triangles, cam.width, cam.height),
                    coverage_counts(&screen, &m.triangles, cam.width, cam.height),
                )
            })
        };
        let (g1, c1) = run(1);
        // reusing a buffer of the same size or of another size changes nothing
        let mut reused = rasterize(&screen[..3], &m.triangles[..1], cam.width, cam.height);
        rasterize_into(&mut reused, &screen, &m.triangles, cam.width, cam.height);
        assert_eq!(reused, g1);
        let mut other = GBuffer::empty(3, 5);
        rasterize_into(&mut other, &screen, &m.triangles, cam.width, cam.height);
        assert_eq!(other, g1);
        for threads in [2, 3] {
            let (g, c) = run(threads);
            assert_eq!(g.tri, g1.tri);
            let bits = |d: &[f32]| d.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&g.depth), bits(&g1.depth));
            assert_eq!(c, c1);
        }
    }

    #[test]
    fn ties_go_to_the_lower_index_whatever_the_order() {
        // Overlapping triangles on three depth levels: many exact depth ties.
        let mut rng = Rng::new(5);
        let (w, h) = (150u32, 140u32);
        let mut pts = Vec::new();
        let mut tris = Vec::new();
        for k in 0..240u32 {
            let z = [1.0, 2.0, 3.0][rng.below(3)];
            let c = DVec3::new(rng.range(-20.0, 170.0), rng.range(-20.0, 160.0), z);
            for _ in 0..3 {
                let q = c + DVec3::new(rng.range(-30.0, 30.0), rng.range(-30.0, 30.0), 0.0);
                // some vertices snapped to pixel centres and edges
                pts.push(if rng.below(3) == 0 {
                    DVec3::new(q.x.floor() + 0.5, (q.y * 2.0).round() / 2.0, z)
                } else {
                    q
                });
            }
            tris.push([3 * k, 3 * k + 1, 3 * k + 2]);
        }
        let reference = rasterize_reference(&pts, &tris, w, h);
        assert_eq!(rasterize(&pts, &tris, w, h), reference);
        // Reversed order: the same pixels, each now won by the lowest new index.
        let rev: Vec<[u32; 3]> = tris.iter().rev().copied().collect();
        let g = rasterize(&pts, &rev, w, h);
        assert_eq!(g, rasterize_reference(&pts, &rev, w, h));
        assert_eq!(g.depth, reference.depth);
        let ties = (0..g.tri.len())
            .filter(|&i| g.tri[i] != NO_TRIANGLE && 239 - g.tri[i] != reference.tri[i])
            .count();
        assert!(ties > 100, "the test needs ties ({ties})");
        // Two identical coincident triangles: the first wins, whichever way round.
        let pts2 = [
            DVec3::new(2.0, 2.0, 5.0),
            DVec3::new(60.0, 10.0, 5.0),
            DVec3::new(20.0, 50.0, 5.0),
        ];
        let g = rasterize(&pts2, &[[0, 1, 2], [2, 1, 0]], 64, 64);
        assert!(g.tri.iter().all(|&t| t == 0 || t == NO_TRIANGLE));
        assert!(g.tri.contains(&0));
    }

    #[test]
    fn clipping_far_vertices_and_invalid_triangles() {
        let (w, h) = (200u32, 130u32);
        let pts = vec![
            // a triangle reaching far outside the image on the left and right (i128 path)
            DVec3::new(-3.0e7, 40.3, 1.0),
            DVec3::new(9.0e9, 80.7, 2.0),
            DVec3::new(100.2, -50.0, 3.0),
            // partly outside within the i64 range
            DVec3::new(150.0, 60.0, 0.5),
            DVec3::new(260.0, 140.0, 0.5),
            DVec3::new(120.0, 170.0, 0.5),
            // beyond ±2⁴⁰ px: skipped
            DVec3::new(3.0e12, 10.0, 0.0),
            // non-finite
            DVec3::new(f64::NAN, 10.0, 0.0),
            DVec3::new(10.0, 10.0, f64::INFINITY),
            // degenerate (collinear) and a near-miss at the top
            DVec3::new(10.0, 100.0, 0.0),
            DVec3::new(30.0, 110.0, 0.0),
            DVec3::new(50.0, 120.0, 0.0),
        ];
        let tris = vec![
            [0, 1, 2],
            [3, 4, 5],
            [6, 3, 5],
            [7, 3, 5],
            [8, 3, 5],
            [9, 10, 11],
            [0, 1, 99], // index out of range
        ];
        let g = rasterize(&pts, &tris, w, h);
        let reference = rasterize_reference(&pts, &tris[..2], w, h);
        assert_eq!(g, reference);
        assert!(g.tri.iter().filter(|&&t| t == 0).count() > 1000);
        assert!(g.tri.iter().filter(|&&t| t == 1).count() > 1000);
        let counts = coverage_counts(&pts, &tris, w, h);
        let c01 = coverage_counts(&pts, &tris[..2], w, h);
        assert_eq!(counts, c01);
        // empty images
        assert!(rasterize(&pts, &tris, 0, 10).tri.is_empty());
        assert!(coverage_counts(&pts, &tris, 10, 0).is_empty());
    }

    #[test]
    fn matches_the_reference_on_random_overlapping_triangles() {
        let mut rng = Rng::new(9);
        let (w, h) = (190u32, 131u32);
        let mut pts = Vec::new();
        let mut tris = Vec::new();
        for k in 0..300u32 {
            let size = [0.7, 3.0, 20.0, 120.0][rng.below(4)];
            let c = DVec3::new(rng.range(-10.0, 200.0), rng.range(-10.0, 140.0), 0.0);
            for _ in 0..3 {
                let d = DVec3::new(
                    rng.range(-size, size),
                    rng.range(-size, size),
                    rng.range(0.0, 10.0),
                );
                pts.push(c + d);
            }
            tris.push([3 * k, 3 * k + 1, 3 * k + 2]);
        }
        let g = rasterize(&pts, &tris, w, h);
        let reference = rasterize_reference(&pts, &tris, w, h);
        assert_eq!(g.tri, reference.tri);
        for (a, b) in g.depth.iter().zip(&reference.depth) {
            assert!(
                a == b || (a - b).abs() as f64 <= ulp32(*b as f64),
                "{a} {b}"
            );
        }
    }
}
