//! Profile completion: the inner wall where it could not be scanned, drawn as the equidistant
//! (offset) line of the outer wall.
//!
//! # What and why
//! Narrow necks and closed jars hide part of the inner surface from the scanner, so the
//! profile's inner wall ([`Profile::inner`](super::profile::Profile::inner)) has gaps, or is
//! missing altogether. Archaeological drawing convention completes the section with a line at
//! the wall thickness from the outer wall and draws the reconstructed part dashed.
//! [`complete_profile`] does that; [`offset_polyline`] and [`Pchip`] are its building blocks.
//!
//! All coordinates are (r, z) in millimetres in the vessel frame: r ≥ 0 the distance to the
//! axis, z the height above the base plane. The outer wall runs from the base centre (or the
//! lowest point) up to the lip, the inner wall from the lip down to the floor.
//!
//! # Method
//! 1. **Offset line** ([`offset_polyline`]). The line is resampled (every segment split into
//!    pieces of at most `step_mm`, the thickness interpolated linearly), and each piece is moved
//!    to its left by the thickness. With a varying thickness the moved piece is the outer common
//!    tangent of the circles of radius t at its two ends, so the result is the boundary of the
//!    union of the disks of radius t(s) along the line (for a constant t the exact offset of
//!    the polyline: every vertex at distance t from it, up to rounding). Where the line turns
//!    away from the offset side the pieces are joined by a circular arc around the vertex
//!    (round join). Where it turns towards it the pieces overlap; these small loops, and the
//!    swallowtails of bends tighter than the thickness (t·κ ≥ 1), are cut out by following the
//!    line and jumping to the last later segment that crosses the current one (a grid keeps
//!    this near linear). Points still closer to the line than their thickness (dangling ends
//!    of a swallowtail at the ends of an open line) are trimmed, and the result is clipped to
//!    r ≥ 0 (the longest part is kept). The result does not cross itself.
//! 2. **Thickness.** Caliper readings (z, t) are placed on the outer wall by walking down from
//!    the lip to the first point at height z (so a reading lands on the wall, not the base) and
//!    interpolated in arc length with a monotone cubic ([`Pchip`], Fritsch–Carlson 1980): it
//!    never overshoots the readings and is constant beyond the first and last. Otherwise a
//!    given constant thickness is used, otherwise it is estimated as the median of the normal
//!    distances between the outer and the scanned inner wall where both exist.
//! 3. **Coverage.** Every outer sample (every `step_mm` of arc length) casts a ray along its
//!    inward normal. It has a scanned inner wall opposite it when the ray meets the inner
//!    polyline within 3 × the local thickness and the hit is *mutual* (the hit is no closer than
//!    2/3 of the ray length to the outer wall, which rejects grazing hits on a far part of the
//!    inner wall), or when the inner wall comes within half a thickness of it (where the two
//!    walls meet, as at the lip). Without a given thickness the reference thickness for this is
//!    first the median of the mutual ray lengths and then, twice, the median over the covered
//!    samples. Segments of the inner wall longer than 10 × its median spacing (and 2 mm) are
//!    taken as jumps over an unscanned part, not as scan. Gaps shorter than two samples are
//!    closed, and covered islands shorter than the thickness between gaps are dropped.
//! 4. **Composition.** Walking from the lip down, the scanned inner wall is used where it is
//!    opposite a covered part and the offset line elsewhere. Over `blend_mm` of outer arc
//!    length on the scanned side of each gap the two are mixed with a cubic Hermite weight
//!    w = 3u² − 2u³, which has zero slope at both ends, so the line has no kink where they meet
//!    (C¹ for smooth inputs); these blended points count as completed. Where the gap reaches
//!    the lip, the inner wall starts at the lip point and goes straight to the offset opposite
//!    it (closing the section). Where it reaches the base the offset of the bottom is the
//!    floor, ending at the axis. The result is checked: a completed segment must not cross the
//!    inner wall elsewhere nor the outer wall.
//!
//! Everything is deterministic and single threaded.
//!
//! # Limits
//! - Walls more than 3 × the reference thickness from the scanned inner wall (a solid foot, a
//!   very thick base) count as not scanned and are completed at the reference thickness;
//!   caliper readings there raise the local thickness and so keep the scan.
//! - A neck narrower than the wall thickness leaves no room for the offset; the result is then
//!   likely to be rejected with [`CompleteError::NotSimple`].
//! - With a varying thickness the offset distance deviates from t(s) by about t·t′²/2
//!   (t′ = dt/ds), negligible for caliper readings a few centimetres apart.

use std::collections::HashMap;

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::synth::geom2::{arc_lengths, perp_ccw, segment_intersection, smoothstep};

/// Identifier of this method and its version, recorded with the results.
pub const METHOD: &str = "sherd.complete/1";

/// Points closer than this (mm) count as the same point.
const SAME_MM: f64 = 1e-9;
/// At most this many samples per line; a smaller step is widened to respect it.
const MAX_SAMPLES: f64 = 2.0e6;
/// A ray hit farther than this multiple of the thickness is not the wall opposite.
const MAX_WALL_FACTOR: f64 = 3.0;
/// A ray hit is mutual when its length is at most this multiple of the hit's distance to the
/// outer wall.
const MUTUAL_FACTOR: f64 = 1.5;
/// Where the inner wall comes within this fraction of the thickness, the walls meet.
const MEET_FACTOR: f64 = 0.5;
/// An inner segment longer than this multiple of the inner's median spacing, and than
/// [`JUMP_MIN_MM`], jumps over an unscanned part.
const JUMP_FACTOR: f64 = 10.0;
/// Longest first inner segment (from the lip point) taken as the lip's closing rather than
/// as a jump over an unscanned part (mm).
const LIP_CLOSING_MM: f64 = 8.0;
/// See [`JUMP_FACTOR`] (mm).
const JUMP_MIN_MM: f64 = 2.0;

/// One caliper measurement of the wall: its thickness at a height.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CaliperReading {
    /// Height above the base plane (mm).
    pub z_mm: f64,
    /// Wall thickness there (mm, > 0).
    pub thickness_mm: f64,
}

/// Errors of this module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompleteError {
    /// An item of a caliper string is malformed.
    #[error("caliper reading {index} ({item:?}): {reason}")]
    BadCaliper {
        /// Position of the item in the list (1-based).
        index: usize,
        /// The item as written.
        item: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A caliper string without any reading.
    #[error("no caliper readings in {0:?}: expected Z:T,Z:T,... in mm, e.g. \"20:6.5,80:5.2\"")]
    NoCalipers(String),
    /// A caliper height the outer wall never reaches.
    #[error(
        "the caliper reading at z = {z_mm} mm is off the outer wall, whose height spans \
         {z_min_mm} to {z_max_mm} mm"
    )]
    CaliperOffWall {
        /// The reading's height (mm).
        z_mm: f64,
        /// Lowest height of the outer wall (mm).
        z_min_mm: f64,
        /// Highest height of the outer wall (mm).
        z_max_mm: f64,
    },
    /// Bad data for [`Pchip::new`].
    #[error("invalid interpolation data: {0}")]
    Interpolation(String),
    /// Bad [`CompleteParams`].
    #[error("invalid completion parameters: {0}")]
    InvalidParams(String),
    /// Bad outer or inner wall.
    #[error("invalid profile: {0}")]
    InvalidProfile(String),
    /// The thickness can neither be estimated nor was it given.
    #[error(
        "the wall thickness is unknown: {scanned_pct:.1} % of the outer wall has a scanned \
         inner wall opposite it, at least {min_pct:.1} % is needed to estimate it; give a \
         thickness (thickness_mm) or caliper readings (Z:T,... in mm)"
    )]
    NeedsThickness {
        /// Percentage of the outer wall samples with a scanned inner wall opposite.
        scanned_pct: f64,
        /// The required percentage ([`CompleteParams::min_inner_fraction`] × 100).
        min_pct: f64,
    },
    /// The completed inner wall would cross itself or the outer wall.
    #[error("the completed inner wall {0}")]
    NotSimple(String),
}

/// Parse caliper readings written as `"Z:T,Z:T,..."` (heights and thicknesses in mm), e.g.
/// `"20:6.5,80:5.2"`. Spaces around items and numbers are allowed; the readings are returned in
/// the order written. Errors name the item and why it is bad: not a `Z:T` pair, not a finite
/// number, T ≤ 0, Z < 0 or a Z given twice.
pub fn parse_calipers(s: &str) -> Result<Vec<CaliperReading>, CompleteError> {
    if s.trim().is_empty() {
        return Err(CompleteError::NoCalipers(s.to_string()));
    }
    let mut out: Vec<CaliperReading> = Vec::new();
    for (k, raw) in s.split(',').enumerate() {
        let item = raw.trim();
        let bad = |reason: String| CompleteError::BadCaliper {
            index: k + 1,
            item: item.to_string(),
            reason,
        };
        if item.is_empty() {
            return Err(bad("empty item (a stray comma?)".into()));
        }
        let Some((zs, ts)) = item.split_once(':') else {
            return Err(bad("expected Z:T (height:thickness in mm)".into()));
        };
        let num = |v: &str, what: &str| -> Result<f64, CompleteError> {
            match v.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                Ok(_) => Err(bad(format!(
                    "the {what} {:?} is not a finite number",
                    v.trim()
                ))),
                Err(_) => Err(bad(format!("the {what} {:?} is not a number", v.trim()))),
            }
        };
        let z = num(zs, "height Z")?;
        let t = num(ts, "thickness T")?;
        if z < 0.0 {
            return Err(bad(format!(
                "the height Z = {z} mm is below the base (Z < 0)"
            )));
        }
        if t <= 0.0 {
            return Err(bad(format!("the thickness T = {t} mm is not positive")));
        }
        if out.iter().any(|r| r.z_mm == z) {
            return Err(bad(format!("the height Z = {z} mm is given twice")));
        }
        out.push(CaliperReading {
            z_mm: z,
            thickness_mm: t,
        });
    }
    Ok(out)
}

/// Monotone piecewise cubic Hermite interpolation (PCHIP, Fritsch & Carlson 1980).
///
/// The slopes start as the mean of the neighbouring secants (one-sided at the ends), are zero
/// at local extrema and flat stretches of the data, and are scaled down where
/// α² + β² > 9 (α, β the slopes over the secant), so each piece is monotone: the curve never
/// leaves the range of the two data points it joins, and linear data are reproduced exactly.
/// Beyond the first and last point the value is constant.
#[derive(Debug, Clone, PartialEq)]
pub struct Pchip {
    xs: Vec<f64>,
    ys: Vec<f64>,
    ms: Vec<f64>,
}

impl Pchip {
    /// Build the interpolant through `(xs[i], ys[i])`; `xs` strictly increasing, all values
    /// finite, at least one point (one point gives a constant).
    pub fn new(xs: &[f64], ys: &[f64]) -> Result<Pchip, CompleteError> {
        let n = xs.len();
        if n == 0 {
            return Err(CompleteError::Interpolation("no data points".into()));
        }
        if ys.len() != n {
            return Err(CompleteError::Interpolation(format!(
                "{n} x values but {} y values",
                ys.len()
            )));
        }
        if let Some(i) = (0..n).find(|&i| !xs[i].is_finite() || !ys[i].is_finite()) {
            return Err(CompleteError::Interpolation(format!(
                "point {i} ({}, {}) is not finite",
                xs[i], ys[i]
            )));
        }
        if let Some(i) = (1..n).find(|&i| xs[i] <= xs[i - 1]) {
            return Err(CompleteError::Interpolation(format!(
                "x values must increase strictly, but x[{}] = {} follows x[{}] = {}",
                i,
                xs[i],
                i - 1,
                xs[i - 1]
            )));
        }
        let mut ms = vec![0.0; n];
        if n >= 2 {
            let d: Vec<f64> = (0..n - 1)
                .map(|k| (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]))
                .collect();
            ms[0] = d[0];
            ms[n - 1] = d[n - 2];
            for k in 1..n - 1 {
                ms[k] = if d[k - 1] * d[k] <= 0.0 {
                    0.0
                } else {
                    0.5 * (d[k - 1] + d[k])
                };
            }
            for k in 0..n - 1 {
                if d[k] == 0.0 {
                    ms[k] = 0.0;
                    ms[k + 1] = 0.0;
                    continue;
                }
                let a = ms[k] / d[k];
                let b = ms[k + 1] / d[k];
                let r2 = a * a + b * b;
                if r2 > 9.0 {
                    let tau = 3.0 / r2.sqrt();
                    ms[k] = tau * a * d[k];
                    ms[k + 1] = tau * b * d[k];
                }
            }
        }
        Ok(Pchip {
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            ms,
        })
    }

    /// The interpolated value at `x` (constant beyond the ends; NaN for a NaN `x`).
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.xs.len();
        if x.is_nan() || n == 0 {
            return f64::NAN;
        }
        if x <= self.xs[0] {
            return self.ys[0];
        }
        if x >= self.xs[n - 1] {
            return self.ys[n - 1];
        }
        // xs[k] < x < xs[k + 1]
        let k = self
            .xs
            .partition_point(|&v| v <= x)
            .saturating_sub(1)
            .min(n - 2);
        let h = self.xs[k + 1] - self.xs[k];
        let u = (x - self.xs[k]) / h;
        let u2 = u * u;
        let u3 = u2 * u;
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = u3 - 2.0 * u2 + u;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = u3 - u2;
        h00 * self.ys[k] + h10 * h * self.ms[k] + h01 * self.ys[k + 1] + h11 * h * self.ms[k + 1]
    }
}

/// Parameters of [`complete_profile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CompleteParams {
    /// A constant wall thickness (mm) to use instead of the estimate from the scan.
    pub thickness_mm: Option<f64>,
    /// Caliper readings (take precedence over `thickness_mm`).
    pub calipers: Vec<CaliperReading>,
    /// Arc length (mm, along the outer wall) over which the scanned inner wall is blended into
    /// the offset line; 0 joins them directly.
    pub blend_mm: f64,
    /// Resampling step of the outer wall and of the offset line (mm).
    pub step_mm: f64,
    /// Without a given thickness, at least this fraction of the outer wall must have a scanned
    /// inner wall opposite it to estimate the thickness from the scan (0 … 1).
    pub min_inner_fraction: f64,
}

impl Default for CompleteParams {
    fn default() -> Self {
        CompleteParams {
            thickness_mm: None,
            calipers: Vec::new(),
            blend_mm: 5.0,
            step_mm: 0.25,
            min_inner_fraction: 0.05,
        }
    }
}

/// Where the thickness of the completed wall came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ThicknessSource {
    /// Nothing was completed: the scanned inner wall covers the whole outer wall.
    Scanned,
    /// Median of the normal distances between the outer and the scanned inner wall.
    Estimated {
        /// The median (mm).
        median_mm: f64,
        /// Number of outer samples it was taken over.
        samples: usize,
    },
    /// The constant [`CompleteParams::thickness_mm`].
    Given {
        /// The thickness (mm).
        mm: f64,
    },
    /// Caliper readings, interpolated along the outer wall (sorted by height).
    Calipers {
        /// The readings used.
        readings: Vec<CaliperReading>,
    },
}

/// A profile whose inner wall has been completed where it was not scanned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompletedProfile {
    /// The outer wall as given (base → lip, mm).
    pub outer: Vec<[f64; 2]>,
    /// The inner wall, lip → floor like [`Profile::inner`](super::profile::Profile::inner)
    /// (mm).
    pub inner: Vec<[f64; 2]>,
    /// Per point of `inner`: reconstructed (offset or blend, drawn dashed) rather than scanned.
    pub inner_completed: Vec<bool>,
    /// Any point of `inner` was reconstructed.
    pub completed: bool,
    /// Where the thickness came from.
    pub source: ThicknessSource,
    /// [`METHOD`].
    pub method: String,
    /// The parameters used.
    pub params: CompleteParams,
}

// ---------------------------------------------------------------------------------------------
// Small geometry helpers

fn lerp(a: DVec2, b: DVec2, u: f64) -> DVec2 {
    a + (b - a) * u
}

fn lerp1(a: f64, b: f64, u: f64) -> f64 {
    a + (b - a) * u
}

fn rotate(v: DVec2, phi: f64) -> DVec2 {
    let (s, c) = phi.sin_cos();
    DVec2::new(v.x * c - v.y * s, v.x * s + v.y * c)
}

/// Closest point of segment `a–b` to `p`: `(distance, parameter in [0, 1])`.
fn point_segment(p: DVec2, a: DVec2, b: DVec2) -> (f64, f64) {
    let e = b - a;
    let l2 = e.length_squared();
    let u = if l2 > 0.0 {
        ((p - a).dot(e) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p - lerp(a, b, u)).length(), u)
}

/// Closest point of a polyline to `p`: `(distance, segment, parameter)`; `None` without
/// segments.
fn point_polyline(p: DVec2, line: &[DVec2]) -> Option<(f64, usize, f64)> {
    point_polyline_skip(p, line, &[])
}

/// [`point_polyline`] ignoring the segments `k` with `skip[k]`.
fn point_polyline_skip(p: DVec2, line: &[DVec2], skip: &[bool]) -> Option<(f64, usize, f64)> {
    let mut best: Option<(f64, usize, f64)> = None;
    for (k, w) in line.windows(2).enumerate() {
        if skip.get(k).copied().unwrap_or(false) {
            continue;
        }
        let (d, u) = point_segment(p, w[0], w[1]);
        if best.is_none_or(|b| d < b.0) {
            best = Some((d, k, u));
        }
    }
    best
}

/// The nearest hit of the ray `o + λ·d` (`λ > 1e-9`) with a polyline: `(λ, segment, param)`,
/// ignoring the segments `k` with `skip[k]`.
fn ray_hit(o: DVec2, d: DVec2, line: &[DVec2], skip: &[bool]) -> Option<(f64, usize, f64)> {
    let mut best: Option<(f64, usize, f64)> = None;
    for (k, w) in line.windows(2).enumerate() {
        if skip.get(k).copied().unwrap_or(false) {
            continue;
        }
        let e = w[1] - w[0];
        let den = d.perp_dot(e);
        if den.abs() < 1e-300 {
            continue;
        }
        let q = w[0] - o;
        let lam = q.perp_dot(e) / den;
        let u = q.perp_dot(d) / den;
        if lam > 1e-9 && (0.0..=1.0).contains(&u) && best.is_none_or(|b| lam < b.0) {
            best = Some((lam, k, u));
        }
    }
    best
}

/// Drop consecutive points closer than [`SAME_MM`], keeping the first of each cluster and its
/// parallel value.
fn dedup_points<T: Copy>(pts: &[DVec2], vals: &[T]) -> (Vec<DVec2>, Vec<T>) {
    let mut p: Vec<DVec2> = Vec::with_capacity(pts.len());
    let mut v: Vec<T> = Vec::with_capacity(pts.len());
    for (i, &q) in pts.iter().enumerate() {
        if p.last().is_none_or(|l| (*l - q).length() > SAME_MM) {
            p.push(q);
            v.push(vals[i]);
        }
    }
    (p, v)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Least-squares non-increasing fit (pool adjacent violators), in place.
fn isotonic_nonincreasing(v: &mut [f64]) {
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(v.len());
    for &x in v.iter() {
        blocks.push((x, 1));
        while blocks.len() >= 2 {
            let (s2, c2) = blocks[blocks.len() - 1];
            let (s1, c1) = blocks[blocks.len() - 2];
            if s1 / c1 as f64 >= s2 / c2 as f64 {
                break;
            }
            blocks.pop();
            if let Some(last) = blocks.last_mut() {
                *last = (s1 + s2, c1 + c2);
            }
        }
    }
    let mut i = 0;
    for (s, c) in blocks {
        let m = s / c as f64;
        for x in v.iter_mut().skip(i).take(c) {
            *x = m;
        }
        i += c;
    }
}

/// A uniform grid over the segments `(pts[k], pts[k + 1])` of a polyline.
struct SegGrid {
    cell: f64,
    nseg: usize,
    cells: HashMap<(i64, i64), Vec<usize>>,
}

impl SegGrid {
    /// Cells at least as large as the longest segment and as `min_cell`.
    fn new(pts: &[DVec2], min_cell: f64) -> SegGrid {
        let nseg = pts.len().saturating_sub(1);
        let longest = pts
            .windows(2)
            .map(|w| (w[1] - w[0]).abs().max_element())
            .fold(0.0, f64::max);
        let mut grid = SegGrid {
            cell: longest.max(min_cell).max(1e-6),
            nseg,
            cells: HashMap::new(),
        };
        for (k, w) in pts.windows(2).enumerate() {
            let (lo, hi) = (w[0].min(w[1]), w[0].max(w[1]));
            let (x0, y0) = grid.key(lo);
            let (x1, y1) = grid.key(hi);
            for cx in x0..=x1 {
                for cy in y0..=y1 {
                    grid.cells.entry((cx, cy)).or_default().push(k);
                }
            }
        }
        grid
    }

    fn key(&self, p: DVec2) -> (i64, i64) {
        // `as` saturates, so no overflow for any finite input.
        (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
        )
    }

    /// Segments whose cells meet the box `[lo, hi]`, sorted, without repeats.
    fn query(&self, lo: DVec2, hi: DVec2, out: &mut Vec<usize>) {
        out.clear();
        let (x0, y0) = self.key(lo);
        let (x1, y1) = self.key(hi);
        let span = (x1.saturating_sub(x0) as f64 + 1.0) * (y1.saturating_sub(y0) as f64 + 1.0);
        if span > 4096.0 {
            out.extend(0..self.nseg);
            return;
        }
        for cx in x0..=x1 {
            for cy in y0..=y1 {
                if let Some(v) = self.cells.get(&(cx, cy)) {
                    out.extend_from_slice(v);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// Where a point of [`remove_loops`]' output comes from.
#[derive(Debug, Clone, Copy)]
enum Src {
    /// Input vertex.
    Vertex(usize),
    /// Crossing of segment `seg` (at parameter `u`) with the earlier segment `other`.
    Cross { seg: usize, u: f64, other: usize },
}

/// Cut the loops out of an open polyline: follow it and, whenever a later segment crosses the
/// current one, jump to the crossing with the last such segment. The output never crosses
/// itself (up to collinear overlaps).
fn remove_loops(pts: &[DVec2]) -> Vec<(DVec2, Src)> {
    let n = pts.len();
    if n < 4 {
        return pts
            .iter()
            .enumerate()
            .map(|(i, &p)| (p, Src::Vertex(i)))
            .collect();
    }
    let grid = SegGrid::new(pts, 0.0);
    let mut out = vec![(pts[0], Src::Vertex(0))];
    let mut cand = Vec::new();
    let mut i = 0usize;
    let mut cur = pts[0];
    while i + 1 < n {
        let a1 = pts[i + 1];
        grid.query(cur.min(a1), cur.max(a1), &mut cand);
        let mut best: Option<(usize, f64)> = None;
        for &j in &cand {
            if j < i + 2 || j + 1 >= n {
                continue;
            }
            if let Some((s, u)) = segment_intersection(cur, a1, pts[j], pts[j + 1])
                && s > 1e-12
                && best.is_none_or(|b| j > b.0)
            {
                best = Some((j, u));
            }
        }
        match best {
            Some((j, u)) => {
                let x = lerp(pts[j], pts[j + 1], u);
                out.push((
                    x,
                    Src::Cross {
                        seg: j,
                        u,
                        other: i,
                    },
                ));
                cur = x;
                i = j;
            }
            None => {
                out.push((a1, Src::Vertex(i + 1)));
                cur = a1;
                i += 1;
            }
        }
    }
    out
}

/// [`remove_loops`] carrying a tag interpolated along the crossing segment.
fn remove_loops_tagged(pts: &[DVec2], tag: &[f64]) -> (Vec<DVec2>, Vec<f64>) {
    let r = remove_loops(pts);
    let mut p = Vec::with_capacity(r.len());
    let mut t = Vec::with_capacity(r.len());
    for (q, src) in r {
        p.push(q);
        t.push(match src {
            Src::Vertex(k) => tag[k],
            Src::Cross { seg, u, .. } => lerp1(tag[seg], tag[seg + 1], u),
        });
    }
    (p, t)
}

// ---------------------------------------------------------------------------------------------
// Offset line

/// A densely resampled line with thickness and arc length per point.
struct Dense {
    p: Vec<DVec2>,
    t: Vec<f64>,
    s: Vec<f64>,
}

/// Split every segment into pieces of at most `step` (interpolating `t` linearly).
fn subdivide(pts: &[DVec2], t: &[f64], step: f64) -> Dense {
    let total: f64 = pts.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let step = step.max(total / MAX_SAMPLES);
    let mut d = Dense {
        p: Vec::new(),
        t: Vec::new(),
        s: Vec::new(),
    };
    if pts.is_empty() {
        return d;
    }
    d.p.push(pts[0]);
    d.t.push(t[0]);
    d.s.push(0.0);
    let mut s0 = 0.0;
    for k in 0..pts.len() - 1 {
        let (a, b) = (pts[k], pts[k + 1]);
        let len = (b - a).length();
        // A hair of slack so that segments of exactly `step` are not split.
        let m = ((len / step) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        for j in 1..=m {
            let u = j as f64 / m as f64;
            d.p.push(if j == m { b } else { lerp(a, b, u) });
            d.t.push(lerp1(t[k], t[k + 1], u));
            d.s.push(s0 + len * u);
        }
        s0 += len;
    }
    d
}

/// The smallest value over segment `a–b` (thickness `ta → tb`, linear) of
/// `|p − x(σ)| − t(σ)`: negative when `p` lies inside one of its disks.
fn envelope_gap(p: DVec2, a: DVec2, b: DVec2, ta: f64, tb: f64) -> f64 {
    let e = b - a;
    let len = e.length();
    let f0 = (p - a).length() - ta;
    let f1 = (p - b).length() - tb;
    if len <= 0.0 {
        return f0.min(f1);
    }
    let tt = e / len;
    let x = (p - a).dot(tt);
    let y = tt.perp_dot(p - a).abs();
    let k = (tb - ta) / len;
    let mut g = f0.min(f1);
    if k.abs() < 1.0 {
        let sig = (x + k * y / (1.0 - k * k).sqrt()).clamp(0.0, len);
        let f = ((x - sig).powi(2) + y * y).sqrt() - (ta + k * sig);
        g = g.min(f);
    }
    g
}

/// The offset of a cleaned line (≥ 2 distinct points, finite, positive thickness) with each
/// output point's source arc length along the line.
fn offset_core(line: &[DVec2], thick: &[f64], step: f64) -> (Vec<DVec2>, Vec<f64>) {
    let d = subdivide(line, thick, step);
    let n = d.p.len();
    if n < 2 {
        return (Vec::new(), Vec::new());
    }
    // Tangent normals of the pieces (outer common tangents of the end circles).
    let mut m: Vec<DVec2> = Vec::with_capacity(n - 1);
    for k in 0..n - 1 {
        let e = d.p[k + 1] - d.p[k];
        let len = e.length().max(1e-300);
        let tt = e / len;
        let sb = ((d.t[k + 1] - d.t[k]) / len).clamp(-0.999, 0.999);
        let cb = (1.0 - sb * sb).sqrt();
        m.push(perp_ccw(tt) * cb - tt * sb);
    }
    // Raw offset with round joins on the outside of turns.
    let mut raw: Vec<DVec2> = Vec::with_capacity(2 * n);
    let mut tag: Vec<f64> = Vec::with_capacity(2 * n);
    raw.push(d.p[0] + m[0] * d.t[0]);
    tag.push(d.s[0]);
    for k in 0..n - 1 {
        let c = d.p[k + 1];
        let r = d.t[k + 1];
        raw.push(c + m[k] * r);
        tag.push(d.s[k + 1]);
        if k + 2 < n {
            let (a, b) = (m[k], m[k + 1]);
            let ang = a.perp_dot(b).atan2(a.dot(b));
            if ang < 0.0 {
                let dphi = (std::f64::consts::PI / 32.0).min(step / r.max(1e-12));
                let sub = ((ang.abs() / dphi).ceil() as usize).clamp(1, 4096);
                for j in 1..sub {
                    raw.push(c + rotate(a, ang * j as f64 / sub as f64) * r);
                    tag.push(d.s[k + 1]);
                }
            }
            let next = c + b * r;
            if raw.last().is_none_or(|l| (*l - next).length() > SAME_MM) {
                raw.push(next);
                tag.push(d.s[k + 1]);
            }
        }
    }
    let (raw, tag) = dedup_points(&raw, &tag);
    let (mut pts, mut tag) = remove_loops_tagged(&raw, &tag);

    // Trim what is still inside the disks of the line (dangling ends of swallowtails).
    let tmax = d.t.iter().copied().fold(0.0, f64::max);
    let tol = 1e-7 * tmax.max(1.0);
    let grid = SegGrid::new(&d.p, tmax);
    let mut cand = Vec::new();
    let mut gap_of = |p: DVec2| -> f64 {
        grid.query(p - DVec2::splat(tmax), p + DVec2::splat(tmax), &mut cand);
        let mut g = f64::INFINITY;
        for &k in &cand {
            g = g.min(envelope_gap(p, d.p[k], d.p[k + 1], d.t[k], d.t[k + 1]));
        }
        g
    };
    for _round in 0..2 {
        let gaps: Vec<f64> = pts.iter().map(|&p| gap_of(p)).collect();
        let good: Vec<bool> = gaps.iter().map(|&g| g >= -tol).collect();
        let (Some(f), Some(l)) = (good.iter().position(|&g| g), good.iter().rposition(|&g| g))
        else {
            return (Vec::new(), Vec::new());
        };
        let cut = |i: usize, j: usize| -> f64 {
            // fraction from i to j where the gap reaches −tol
            let den = gaps[j] - gaps[i];
            if den.abs() < 1e-300 {
                0.0
            } else {
                ((-tol - gaps[i]) / den).clamp(0.0, 1.0)
            }
        };
        let mut np = Vec::with_capacity(pts.len());
        let mut nt = Vec::with_capacity(pts.len());
        if f > 0 {
            let u = cut(f - 1, f);
            np.push(lerp(pts[f - 1], pts[f], u));
            nt.push(lerp1(tag[f - 1], tag[f], u));
        }
        let mut interior = false;
        for i in f..=l {
            if good[i] {
                np.push(pts[i]);
                nt.push(tag[i]);
            } else {
                interior = true;
            }
        }
        if l + 1 < pts.len() {
            let u = cut(l + 1, l);
            np.push(lerp(pts[l + 1], pts[l], u));
            nt.push(lerp1(tag[l + 1], tag[l], u));
        }
        let (dp, dt) = dedup_points(&np, &nt);
        if interior {
            let (lp, lt) = remove_loops_tagged(&dp, &dt);
            pts = lp;
            tag = lt;
        } else {
            pts = dp;
            tag = dt;
            break;
        }
    }
    clip_axis(&pts, &tag)
}

/// Keep the longest part of the line with r ≥ 0 (crossings of the axis interpolated).
fn clip_axis(pts: &[DVec2], tag: &[f64]) -> (Vec<DVec2>, Vec<f64>) {
    let mut pieces: Vec<(Vec<DVec2>, Vec<f64>)> = Vec::new();
    let mut cur: (Vec<DVec2>, Vec<f64>) = (Vec::new(), Vec::new());
    for i in 0..pts.len() {
        let inside = pts[i].x >= 0.0;
        if i > 0 {
            let (a, b) = (pts[i - 1], pts[i]);
            if (a.x >= 0.0) != inside {
                let u = (a.x / (a.x - b.x)).clamp(0.0, 1.0);
                let mut x = lerp(a, b, u);
                x.x = 0.0;
                cur.0.push(x);
                cur.1.push(lerp1(tag[i - 1], tag[i], u));
                if !inside {
                    pieces.push(std::mem::take(&mut cur));
                }
            }
        }
        if inside {
            cur.0.push(pts[i]);
            cur.1.push(tag[i]);
        }
    }
    pieces.push(cur);
    let len = |p: &[DVec2]| -> f64 { p.windows(2).map(|w| (w[1] - w[0]).length()).sum() };
    let mut best: (Vec<DVec2>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut best_len = -1.0;
    for p in pieces {
        if p.0.len() < 2 {
            continue;
        }
        let l = len(&p.0);
        if l > best_len {
            best_len = l;
            best = p;
        }
    }
    let (p, t) = dedup_points(&best.0, &best.1);
    if p.len() < 2 {
        return (Vec::new(), Vec::new());
    }
    (p, t)
}

/// The offset of the open polyline `line` by `thickness[i]` (mm, per vertex, > 0; a single
/// value applies to all) to its left: the counter-clockwise normal in the (r, z) plane with r
/// as x and z as y, which for an outer wall running base → lip is into the wall.
///
/// The line is resampled every `step_mm` (mm, > 0), the swallowtails (where t·κ ≥ 1) are
/// trimmed so that the result never crosses itself, and the result is clipped to r ≥ 0 (its
/// longest part there is kept). For a constant thickness every output point is at distance t
/// from the polyline, up to rounding. Returns an empty line for invalid input (fewer than two
/// distinct points, non-finite values, a thickness ≤ 0, a thickness list of the wrong length,
/// step ≤ 0) or when nothing of the offset remains. See the [module docs](self).
pub fn offset_polyline(line: &[[f64; 2]], thickness: &[f64], step_mm: f64) -> Vec<[f64; 2]> {
    if !(step_mm.is_finite() && step_mm > 0.0) || line.len() < 2 {
        return Vec::new();
    }
    let t: Vec<f64> = match thickness.len() {
        1 => vec![thickness[0]; line.len()],
        n if n == line.len() => thickness.to_vec(),
        _ => return Vec::new(),
    };
    if t.iter().any(|v| !(v.is_finite() && *v > 0.0))
        || line.iter().any(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Vec::new();
    }
    let pts: Vec<DVec2> = line.iter().map(|p| DVec2::new(p[0], p[1])).collect();
    let (pts, t) = dedup_points(&pts, &t);
    if pts.len() < 2 {
        return Vec::new();
    }
    let (out, _) = offset_core(&pts, &t, step_mm);
    out.into_iter().map(|p| [p.x, p.y]).collect()
}

// ---------------------------------------------------------------------------------------------
// Completion

fn validate_params(p: &CompleteParams) -> Result<(), CompleteError> {
    let bad = |m: String| Err(CompleteError::InvalidParams(m));
    if let Some(t) = p.thickness_mm
        && !(t.is_finite() && t > 0.0)
    {
        return bad(format!("thickness_mm = {t} must be a finite number > 0"));
    }
    if !(p.step_mm.is_finite() && p.step_mm > 0.0) {
        return bad(format!(
            "step_mm = {} must be a finite number > 0",
            p.step_mm
        ));
    }
    if !(p.blend_mm.is_finite() && p.blend_mm >= 0.0) {
        return bad(format!(
            "blend_mm = {} must be a finite number ≥ 0",
            p.blend_mm
        ));
    }
    if !(p.min_inner_fraction.is_finite() && (0.0..=1.0).contains(&p.min_inner_fraction)) {
        return bad(format!(
            "min_inner_fraction = {} must lie in [0, 1]",
            p.min_inner_fraction
        ));
    }
    for (i, c) in p.calipers.iter().enumerate() {
        if !(c.z_mm.is_finite() && c.z_mm >= 0.0) {
            return bad(format!(
                "caliper reading {}: z = {} mm must be finite and ≥ 0",
                i + 1,
                c.z_mm
            ));
        }
        if !(c.thickness_mm.is_finite() && c.thickness_mm > 0.0) {
            return bad(format!(
                "caliper reading {}: thickness = {} mm must be finite and > 0",
                i + 1,
                c.thickness_mm
            ));
        }
        if p.calipers[..i].iter().any(|d| d.z_mm == c.z_mm) {
            return bad(format!(
                "caliper reading {}: z = {} mm is given twice",
                i + 1,
                c.z_mm
            ));
        }
    }
    Ok(())
}

fn to_points(line: &[[f64; 2]], what: &str) -> Result<Vec<DVec2>, CompleteError> {
    if let Some(i) = line
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(CompleteError::InvalidProfile(format!(
            "point {i} of the {what} wall ({}, {}) is not finite",
            line[i][0], line[i][1]
        )));
    }
    let pts: Vec<DVec2> = line.iter().map(|p| DVec2::new(p[0], p[1])).collect();
    let unit = vec![(); pts.len()];
    Ok(dedup_points(&pts, &unit).0)
}

/// Arc length along `outer` (base → lip) of the first point at height `z` met walking down
/// from the lip.
fn caliper_arc_length(outer: &[DVec2], s: &[f64], z: f64) -> Option<f64> {
    for k in (0..outer.len().saturating_sub(1)).rev() {
        let (a, b) = (outer[k], outer[k + 1]);
        let (lo, hi) = (a.y.min(b.y), a.y.max(b.y));
        if z < lo || z > hi {
            continue;
        }
        let u = if (b.y - a.y).abs() < 1e-300 {
            1.0
        } else {
            ((z - a.y) / (b.y - a.y)).clamp(0.0, 1.0)
        };
        return Some(lerp1(s[k], s[k + 1], u));
    }
    None
}

/// A polyline with its arc lengths, evaluated by arc length.
struct ArcLine<'a> {
    p: &'a [DVec2],
    s: Vec<f64>,
}

impl<'a> ArcLine<'a> {
    fn new(p: &'a [DVec2]) -> Self {
        ArcLine {
            p,
            s: arc_lengths(p),
        }
    }

    fn total(&self) -> f64 {
        self.s.last().copied().unwrap_or(0.0)
    }

    fn at(&self, q: f64) -> DVec2 {
        let n = self.p.len();
        if n == 0 {
            return DVec2::ZERO;
        }
        if n == 1 || q <= 0.0 {
            return self.p[0];
        }
        if q >= self.total() {
            return self.p[n - 1];
        }
        let k = self
            .s
            .partition_point(|&v| v <= q)
            .saturating_sub(1)
            .min(n - 2);
        let len = self.s[k + 1] - self.s[k];
        let u = if len > 0.0 {
            (q - self.s[k]) / len
        } else {
            0.0
        };
        lerp(self.p[k], self.p[k + 1], u)
    }

    /// The points from arc length `q0` to `q1` (end points interpolated).
    fn between(&self, q0: f64, q1: f64, out: &mut Vec<(DVec2, bool)>) {
        out.push((self.at(q0), false));
        for (i, &p) in self.p.iter().enumerate() {
            if self.s[i] > q0 && self.s[i] < q1 {
                out.push((p, false));
            }
        }
        if q1 > q0 {
            out.push((self.at(q1), false));
        }
    }
}

/// A run of outer samples `[i0, i1]` that are all covered (`true`) or all not.
#[derive(Debug, Clone, Copy)]
struct Run {
    i0: usize,
    i1: usize,
    covered: bool,
}

fn runs_of(flags: &[bool]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (i, &f) in flags.iter().enumerate() {
        match out.last_mut() {
            Some(r) if r.covered == f => r.i1 = i,
            _ => out.push(Run {
                i0: i,
                i1: i,
                covered: f,
            }),
        }
    }
    out
}

/// Complete the inner wall of a profile where it was not scanned (see the
/// [module docs](self)): `outer` runs from the base centre (or the lowest point) up to the lip,
/// `inner` from the lip down to the floor (may be empty), both (r, z) in mm.
///
/// When the scanned inner wall covers the whole outer wall the input is returned unchanged
/// with `completed = false` and [`ThicknessSource::Scanned`].
pub fn complete_profile(
    outer: &[[f64; 2]],
    inner: &[[f64; 2]],
    params: &CompleteParams,
) -> Result<CompletedProfile, CompleteError> {
    validate_params(params)?;
    let o = to_points(outer, "outer")?;
    let inn = to_points(inner, "inner")?;
    if o.len() < 2 {
        return Err(CompleteError::InvalidProfile(format!(
            "the outer wall needs at least two distinct points, it has {}",
            o.len()
        )));
    }
    // A single inner point cannot be opposite anything: treat it as no scan.
    let inn: Vec<DVec2> = if inn.len() < 2 { Vec::new() } else { inn };
    let s_outer = arc_lengths(&o);
    let total = s_outer.last().copied().unwrap_or(0.0);
    let step = params.step_mm;
    if (total / step).is_nan() || total / step > MAX_SAMPLES {
        return Err(CompleteError::InvalidParams(format!(
            "step_mm = {step} is too small for an outer wall of {total:.1} mm (at most {} \
             samples)",
            MAX_SAMPLES
        )));
    }

    // Thickness from calipers or the given value, per arc length.
    let mut sorted_cal = params.calipers.clone();
    sorted_cal.sort_by(|a, b| a.z_mm.total_cmp(&b.z_mm));
    let caliper_fn = if sorted_cal.is_empty() {
        None
    } else {
        let (z_min, z_max) = o
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.y), hi.max(p.y))
            });
        let mut knots: Vec<(f64, f64)> = Vec::with_capacity(sorted_cal.len());
        for c in &sorted_cal {
            let s =
                caliper_arc_length(&o, &s_outer, c.z_mm).ok_or(CompleteError::CaliperOffWall {
                    z_mm: c.z_mm,
                    z_min_mm: z_min,
                    z_max_mm: z_max,
                })?;
            knots.push((s, c.thickness_mm));
        }
        knots.sort_by(|a, b| a.0.total_cmp(&b.0));
        knots.dedup_by(|b, a| (b.0 - a.0).abs() <= SAME_MM);
        let xs: Vec<f64> = knots.iter().map(|k| k.0).collect();
        let ys: Vec<f64> = knots.iter().map(|k| k.1).collect();
        Some(Pchip::new(&xs, &ys)?)
    };

    // Dense outer wall and its inward normals.
    let zeros = vec![0.0; o.len()];
    let dense = subdivide(&o, &zeros, step);
    let n = dense.p.len();
    let seg_n: Vec<DVec2> = dense
        .p
        .windows(2)
        .map(|w| perp_ccw((w[1] - w[0]).normalize_or_zero()))
        .collect();
    let normal: Vec<DVec2> = (0..n)
        .map(|i| {
            let a = if i > 0 { seg_n[i - 1] } else { seg_n[0] };
            let b = if i + 1 < n { seg_n[i] } else { seg_n[n - 2] };
            let m = (a + b).normalize_or_zero();
            if m == DVec2::ZERO { b } else { m }
        })
        .collect();

    // Inner segments much longer than the inner's spacing jump over an unscanned part.
    let seg_len: Vec<f64> = inn.windows(2).map(|w| (w[1] - w[0]).length()).collect();
    let spacing = median(seg_len.clone()).unwrap_or(0.0);
    // The first segment leaves the lip point: a short one is the lip's own closing (the
    // median profile thins out on a rounded lip, where few angles agree), not a gap.
    let jump: Vec<bool> = seg_len
        .iter()
        .enumerate()
        .map(|(k, &l)| {
            l > (JUMP_FACTOR * spacing).max(JUMP_MIN_MM) && !(k == 0 && l <= LIP_CLOSING_MM)
        })
        .collect();

    // Ray hits and nearest inner points.
    let inner_line = ArcLine::new(&inn);
    let q_of = |k: usize, u: f64| lerp1(inner_line.s[k], inner_line.s[k + 1], u);
    struct Probe {
        hit: Option<(f64, f64, bool)>, // (λ, q, mutual)
        near: Option<(f64, f64)>,      // (distance, q)
    }
    let probes: Vec<Probe> = (0..n)
        .map(|i| {
            let p = dense.p[i];
            let hit = ray_hit(p, normal[i], &inn, &jump).map(|(lam, k, u)| {
                let h = p + normal[i] * lam;
                let back = point_polyline(h, &o).map_or(f64::INFINITY, |b| b.0);
                (lam, q_of(k, u), lam <= MUTUAL_FACTOR * back + SAME_MM)
            });
            let near = point_polyline_skip(p, &inn, &jump).map(|(d, k, u)| (d, q_of(k, u)));
            Probe { hit, near }
        })
        .collect();

    let given_t: Option<Vec<f64>> = match (&caliper_fn, params.thickness_mm) {
        (Some(f), _) => Some(dense.s.iter().map(|&s| f.eval(s)).collect()),
        (None, Some(t)) => Some(vec![t; n]),
        (None, None) => None,
    };
    let coverage = |t_ref: &dyn Fn(usize) -> f64| -> (Vec<bool>, Vec<bool>) {
        let mut ray = vec![false; n];
        let mut any = vec![false; n];
        for i in 0..n {
            let t = t_ref(i);
            ray[i] = probes[i]
                .hit
                .is_some_and(|(lam, _, mutual)| mutual && lam <= MAX_WALL_FACTOR * t);
            any[i] = ray[i] || probes[i].near.is_some_and(|(d, _)| d < MEET_FACTOR * t);
        }
        (ray, any)
    };
    let ray_lengths = |ray: &[bool]| -> Vec<f64> {
        (0..n)
            .filter(|&i| ray[i])
            .filter_map(|i| probes[i].hit.map(|h| h.0))
            .collect()
    };
    let min_pct = 100.0 * params.min_inner_fraction;
    let (mut covered, estimate) = match &given_t {
        Some(t) => (coverage(&|i| t[i]).1, None),
        None => {
            let mutual: Vec<f64> = probes
                .iter()
                .filter_map(|p| p.hit.filter(|h| h.2).map(|h| h.0))
                .collect();
            let Some(mut t_est) = median(mutual) else {
                return Err(CompleteError::NeedsThickness {
                    scanned_pct: 0.0,
                    min_pct,
                });
            };
            let mut cov = coverage(&|_| t_est);
            for _ in 0..2 {
                if let Some(t) = median(ray_lengths(&cov.0)) {
                    t_est = t;
                }
                cov = coverage(&|_| t_est);
            }
            let lens = ray_lengths(&cov.0);
            let frac = lens.len() as f64 / n as f64;
            if lens.is_empty() || frac < params.min_inner_fraction {
                return Err(CompleteError::NeedsThickness {
                    scanned_pct: 100.0 * frac,
                    min_pct,
                });
            }
            let t = median(lens.clone()).unwrap_or(t_est);
            (cov.1, Some((t, lens.len())))
        }
    };
    let t_samples: Vec<f64> = match (&given_t, estimate) {
        (Some(t), _) => t.clone(),
        (None, Some((t, _))) => vec![t; n],
        (None, None) => vec![0.0; n],
    };
    let t_typ = median(t_samples.clone()).unwrap_or(0.0);

    // Clean-up: drop short covered islands between gaps, then close short gaps.
    for r in runs_of(&covered) {
        let len = dense.s[r.i1] - dense.s[r.i0];
        if r.covered && r.i0 > 0 && r.i1 + 1 < n && len < t_typ.max(2.0 * step) {
            covered[r.i0..=r.i1].iter_mut().for_each(|c| *c = false);
        }
    }
    for r in runs_of(&covered) {
        if !r.covered && r.i1 - r.i0 < 2 && !(r.i0 == 0 && r.i1 + 1 == n) {
            covered[r.i0..=r.i1].iter_mut().for_each(|c| *c = true);
        }
    }
    let runs = runs_of(&covered);
    if runs.iter().all(|r| r.covered) {
        return Ok(CompletedProfile {
            outer: outer.to_vec(),
            inner: inner.to_vec(),
            inner_completed: vec![false; inner.len()],
            completed: false,
            source: ThicknessSource::Scanned,
            method: METHOD.to_string(),
            params: params.clone(),
        });
    }

    let source = match (&caliper_fn, params.thickness_mm, estimate) {
        (Some(_), _, _) => ThicknessSource::Calipers {
            readings: sorted_cal.clone(),
        },
        (None, Some(mm), _) => ThicknessSource::Given { mm },
        (None, None, Some((median_mm, samples))) => {
            ThicknessSource::Estimated { median_mm, samples }
        }
        (None, None, None) => {
            return Err(CompleteError::NeedsThickness {
                scanned_pct: 0.0,
                min_pct,
            });
        }
    };

    // Inner arc length opposite every covered sample, made monotone per island.
    let mut qv: Vec<Option<f64>> = (0..n)
        .map(|i| {
            if !covered[i] {
                return None;
            }
            match (probes[i].hit, probes[i].near) {
                (Some((lam, q, mutual)), _) if mutual && lam <= MAX_WALL_FACTOR * t_samples[i] => {
                    Some(q)
                }
                (_, Some((d, q))) if d < MEET_FACTOR * t_samples[i] => Some(q),
                _ => None,
            }
        })
        .collect();
    let mut island_q: HashMap<usize, Vec<f64>> = HashMap::new();
    for r in runs.iter().filter(|r| r.covered) {
        let idx: Vec<usize> = (r.i0..=r.i1).filter(|&i| qv[i].is_some()).collect();
        let mut vals: Vec<f64> = idx.iter().filter_map(|&i| qv[i]).collect();
        if vals.is_empty() {
            // Covered only by the clean-up: take the nearest inner points.
            vals = (r.i0..=r.i1)
                .map(|i| probes[i].near.map_or(0.0, |x| x.1))
                .collect();
            isotonic_nonincreasing(&mut vals);
            island_q.insert(r.i0, vals);
            continue;
        }
        isotonic_nonincreasing(&mut vals);
        for (k, &i) in idx.iter().enumerate() {
            qv[i] = Some(vals[k]);
        }
        // Fill the samples without a value by interpolation in s (constant at the ends).
        let mut full = Vec::with_capacity(r.i1 - r.i0 + 1);
        for i in r.i0..=r.i1 {
            let k = idx.partition_point(|&j| j <= i);
            let v = if k == 0 {
                vals[0]
            } else if k == idx.len() {
                vals[idx.len() - 1]
            } else {
                let (a, b) = (idx[k - 1], idx[k]);
                if a == i {
                    vals[k - 1]
                } else {
                    let u = (dense.s[i] - dense.s[a]) / (dense.s[b] - dense.s[a]);
                    lerp1(vals[k - 1], vals[k], u)
                }
            };
            full.push(v);
        }
        island_q.insert(r.i0, full);
    }
    let island_of = |i: usize| runs.iter().find(|r| r.covered && r.i0 <= i && i <= r.i1);
    let q_at = |r: &Run, s: f64| -> f64 {
        let Some(v) = island_q.get(&r.i0) else {
            return 0.0;
        };
        let ss = &dense.s[r.i0..=r.i1];
        if s <= ss[0] {
            return v[0];
        }
        if s >= ss[ss.len() - 1] {
            return v[v.len() - 1];
        }
        let k = ss
            .partition_point(|&x| x <= s)
            .saturating_sub(1)
            .min(ss.len() - 2);
        let u = (s - ss[k]) / (ss[k + 1] - ss[k]).max(1e-300);
        lerp1(v[k], v[k + 1], u)
    };
    let blend_of = |r: &Run| -> f64 {
        let len = dense.s[r.i1] - dense.s[r.i0];
        let sides = usize::from(r.i0 > 0) + usize::from(r.i1 + 1 < n);
        if sides >= 2 {
            params.blend_mm.min(0.5 * len)
        } else {
            params.blend_mm.min(len)
        }
    };

    // The offset line of the whole outer wall.
    let (off, off_s) = offset_core(&dense.p, &t_samples, step);
    if off.len() < 2 {
        return Err(CompleteError::NotSimple(
            "cannot be built: nothing of the offset of the outer wall remains at r ≥ 0 \
             (a wall thicker than the vessel?)"
                .into(),
        ));
    }

    // Compose from the lip down.
    let lip = o[o.len() - 1];
    let qtot = inner_line.total();
    let mut out: Vec<(DVec2, bool)> = Vec::new();
    for r in runs.iter().rev() {
        if r.covered {
            let q_start = if r.i1 + 1 == n {
                0.0
            } else {
                q_at(r, dense.s[r.i1] - blend_of(r))
            };
            let q_end = if r.i0 == 0 {
                qtot
            } else {
                q_at(r, dense.s[r.i0] + blend_of(r))
            };
            inner_line.between(q_start, q_end.max(q_start), &mut out);
            continue;
        }
        if r.i1 + 1 == n {
            out.push((lip, true));
        }
        let above = (r.i1 + 1 < n).then(|| island_of(r.i1 + 1)).flatten();
        let below = (r.i0 > 0).then(|| island_of(r.i0 - 1)).flatten();
        let (s_b1, b_up) = above.map_or((f64::INFINITY, 0.0), |a| (dense.s[a.i0], blend_of(a)));
        let (s_a1, b_dn) = below.map_or((f64::NEG_INFINITY, 0.0), |b| (dense.s[b.i1], blend_of(b)));
        let (s_hi, s_lo) = (s_b1 + b_up, s_a1 - b_dn);
        for k in (0..off.len()).rev() {
            let s = off_s[k];
            if !(s < s_hi && s > s_lo) {
                continue;
            }
            let p = off[k];
            let q = match (above, below) {
                (Some(a), _) if s > s_b1 => {
                    let w = smoothstep((s - s_b1) / b_up.max(1e-300));
                    lerp(p, inner_line.at(q_at(a, s)), w)
                }
                (_, Some(b)) if s < s_a1 => {
                    let w = smoothstep((s_a1 - s) / b_dn.max(1e-300));
                    lerp(p, inner_line.at(q_at(b, s)), w)
                }
                _ => p,
            };
            out.push((q, true));
        }
    }

    // Merge repeated points (a point is completed when any of its copies is).
    let mut merged: Vec<(DVec2, bool)> = Vec::with_capacity(out.len());
    for (p, f) in out {
        match merged.last_mut() {
            Some(l) if (l.0 - p).length() <= SAME_MM => l.1 |= f,
            _ => merged.push((p, f)),
        }
    }
    // Cut any loop the blend may have made.
    let pts: Vec<DVec2> = merged.iter().map(|x| x.0).collect();
    let flags: Vec<bool> = merged.iter().map(|x| x.1).collect();
    let looped = remove_loops(&pts);
    let mut res_p: Vec<DVec2> = Vec::with_capacity(looped.len());
    let mut res_f: Vec<bool> = Vec::with_capacity(looped.len());
    for (p, src) in looped {
        res_p.push(p);
        res_f.push(match src {
            Src::Vertex(k) => flags[k],
            Src::Cross { seg, other, .. } => {
                flags[seg] || flags[seg + 1] || flags[other] || flags[other + 1]
            }
        });
    }
    check_result(&res_p, &res_f, &o)?;
    let completed = res_f.iter().any(|&f| f);
    Ok(CompletedProfile {
        outer: outer.to_vec(),
        inner: res_p.iter().map(|p| [p.x, p.y]).collect(),
        inner_completed: res_f,
        completed,
        source,
        method: METHOD.to_string(),
        params: params.clone(),
    })
}

/// A completed segment of `inner` must not cross the rest of `inner` nor `outer` (touching at
/// a shared end point, as at the lip, is allowed).
fn check_result(inner: &[DVec2], flags: &[bool], outer: &[DVec2]) -> Result<(), CompleteError> {
    let gi = SegGrid::new(inner, 0.0);
    let go = SegGrid::new(outer, 0.0);
    let mut cand = Vec::new();
    let shared = |a: [DVec2; 2], b: [DVec2; 2], x: DVec2| {
        a.iter()
            .any(|&p| (p - x).length() <= SAME_MM && b.iter().any(|&q| (q - x).length() <= SAME_MM))
    };
    for k in 0..inner.len().saturating_sub(1) {
        if !(flags[k] || flags[k + 1]) {
            continue;
        }
        let (a0, a1) = (inner[k], inner[k + 1]);
        let (lo, hi) = (a0.min(a1), a0.max(a1));
        gi.query(lo, hi, &mut cand);
        for &j in &cand {
            if j + 1 == k || j == k || j == k + 1 {
                continue;
            }
            if let Some((s, _)) = segment_intersection(a0, a1, inner[j], inner[j + 1]) {
                let x = lerp(a0, a1, s);
                return Err(CompleteError::NotSimple(format!(
                    "would cross itself at ({:.3}, {:.3}) mm",
                    x.x, x.y
                )));
            }
        }
        go.query(lo, hi, &mut cand);
        for &j in &cand {
            if let Some((s, _)) = segment_intersection(a0, a1, outer[j], outer[j + 1]) {
                let x = lerp(a0, a1, s);
                if shared([a0, a1], [outer[j], outer[j + 1]], x) {
                    continue;
                }
                return Err(CompleteError::NotSimple(format!(
                    "would cross the outer wall at ({:.3}, {:.3}) mm",
                    x.x, x.y
                )));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn v(p: [f64; 2]) -> DVec2 {
        DVec2::new(p[0], p[1])
    }

    fn dist_polyline(p: DVec2, line: &[DVec2]) -> f64 {
        point_polyline(p, line).map_or(f64::INFINITY, |x| x.0)
    }

    /// Foot of `p` on `line`: (distance, arc length).
    fn foot(p: DVec2, line: &[DVec2]) -> (f64, f64) {
        let s = arc_lengths(line);
        let (d, k, u) = point_polyline(p, line).unwrap();
        (d, lerp1(s[k], s[k + 1], u))
    }

    /// No two non-adjacent segments of the open polyline touch or cross (all pairs).
    fn assert_simple(line: &[DVec2]) {
        for i in 0..line.len().saturating_sub(1) {
            for j in i + 2..line.len().saturating_sub(1) {
                let hit = segment_intersection(line[i], line[i + 1], line[j], line[j + 1]);
                assert!(
                    hit.is_none(),
                    "segments {i} and {j} cross: {:?}-{:?} / {:?}-{:?}",
                    line[i],
                    line[i + 1],
                    line[j],
                    line[j + 1]
                );
            }
        }
    }

    fn hausdorff(a: &[DVec2], b: &[DVec2]) -> f64 {
        let dense = |l: &[DVec2]| -> Vec<DVec2> {
            let mut out = vec![l[0]];
            for w in l.windows(2) {
                let m = ((w[1] - w[0]).length() / 0.01).ceil().max(1.0) as usize;
                for j in 1..=m {
                    out.push(lerp(w[0], w[1], j as f64 / m as f64));
                }
            }
            out
        };
        let ab = dense(a)
            .iter()
            .map(|&p| dist_polyline(p, b))
            .fold(0.0, f64::max);
        let ba = dense(b)
            .iter()
            .map(|&p| dist_polyline(p, a))
            .fold(0.0, f64::max);
        ab.max(ba)
    }

    fn to_v(line: &[[f64; 2]]) -> Vec<DVec2> {
        line.iter().map(|&p| v(p)).collect()
    }

    #[test]
    fn circle_offsets_to_the_concentric_circle() {
        // Arc of radius 50 about (0, 70), counter-clockwise from the bottom (on the axis) to
        // 60°, vertices every 0.25 mm: the chord sagitta is h²/8R = 1.6e-4 mm, and the offset
        // vertices lie within t·α²/8 (α = h/R) of the circle R − t, so 1e-3 mm is a safe bound.
        let (c, r, t) = (DVec2::new(0.0, 70.0), 50.0, 5.0);
        let m = (r * (150.0f64).to_radians() / 0.25).ceil() as usize;
        let line: Vec<[f64; 2]> = (0..=m)
            .map(|k| {
                let a = -PI / 2.0 + (150.0f64).to_radians() * k as f64 / m as f64;
                [c.x + r * a.cos(), c.y + r * a.sin()]
            })
            .collect();
        let out = to_v(&offset_polyline(&line, &vec![t; line.len()], 0.25));
        assert!(out.len() > m / 2);
        let worst = out
            .iter()
            .map(|&p| ((p - c).length() - (r - t)).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-3, "worst radial error {worst}");
        assert!(out.iter().all(|p| p.x >= 0.0));
        // It spans the whole arc: from the axis to 60°.
        // The ends are the offsets of the end points along the end chords' normals.
        let (p0, p1) = (v(line[m - 1]), v(line[m]));
        let end = p1 + perp_ccw((p1 - p0).normalize()) * t;
        assert!(out[0].x.abs() < 1e-9 && (out[0].y - (c.y - (r - t))).abs() < 1e-3);
        assert!((out[out.len() - 1] - end).length() < 1e-9);
        let gap = out
            .windows(2)
            .map(|w| (w[1] - w[0]).length())
            .fold(0.0, f64::max);
        assert!(gap <= 0.25 + 1e-9, "gap {gap}");
        assert_simple(&out);
    }

    #[test]
    fn sine_offset_is_at_the_thickness_and_simple() {
        // z = 50 + 5 sin(x / 10): κ_max = 0.05, so t = 10 < 1/κ_max = 20. Offset to the left of
        // +x, both signs of curvature occur.
        let line: Vec<[f64; 2]> = (0..=400)
            .map(|k| {
                let x = 10.0 + 0.25 * k as f64;
                [x, 50.0 + 5.0 * (x / 10.0).sin()]
            })
            .collect();
        let poly = to_v(&line);
        for t in [1.0, 4.0, 10.0] {
            let out = to_v(&offset_polyline(&line, &[t], 0.25));
            assert!(out.len() > 300);
            for p in &out {
                let d = dist_polyline(*p, &poly);
                assert!((d - t).abs() <= 1e-6 * t, "t = {t}: distance {d} at {p:?}");
            }
            assert_simple(&out);
            // Ends opposite the ends of the line.
            let n0 = perp_ccw((poly[1] - poly[0]).normalize());
            assert!((out[0] - (poly[0] + n0 * t)).length() < 1e-9);
        }
        // A parabola: z = x²/40 (κ_max = 1/20 at the vertex), t = 15 < 20.
        let line: Vec<[f64; 2]> = (0..=240)
            .map(|k| {
                let x = -30.0 + 0.25 * k as f64;
                [x + 40.0, x * x / 40.0]
            })
            .collect();
        let poly = to_v(&line);
        let out = to_v(&offset_polyline(&line, &[15.0], 0.25));
        for p in &out {
            let d = dist_polyline(*p, &poly);
            assert!((d - 15.0).abs() <= 1.5e-5, "distance {d}");
        }
        assert_simple(&out);
    }

    #[test]
    fn sharp_corner_and_tight_bend_are_trimmed() {
        let step = 0.25;
        // An L turning towards the offset side: a corner with κ = ∞.
        let line = [[10.0, 0.0], [40.0, 0.0], [40.0, 30.0]];
        let out = to_v(&offset_polyline(&line, &[5.0], step));
        assert_simple(&out);
        let exact = [
            DVec2::new(10.0, 5.0),
            DVec2::new(35.0, 5.0),
            DVec2::new(35.0, 30.0),
        ];
        let h = hausdorff(&out, &exact);
        assert!(h <= step, "Hausdorff {h}");
        // A bend of radius 2 with t = 5 > 1/κ: a swallowtail.
        let mut line = vec![[10.0, 0.0]];
        for k in 0..=40 {
            let a = -PI / 2.0 + PI / 2.0 * k as f64 / 40.0;
            line.push([30.0 + 2.0 * a.cos(), 2.0 + 2.0 * a.sin()]);
        }
        line.push([32.0, 30.0]);
        let out = to_v(&offset_polyline(&line, &[5.0], step));
        assert_simple(&out);
        let exact = [
            DVec2::new(10.0, 5.0),
            DVec2::new(27.0, 5.0),
            DVec2::new(27.0, 30.0),
        ];
        let h = hausdorff(&out, &exact);
        assert!(h <= step, "Hausdorff {h}");
        // A zigzag with t much larger than its teeth: still simple, and far enough.
        let line: Vec<[f64; 2]> = (0..60)
            .map(|k| [10.0 + k as f64, if k % 2 == 0 { 0.0 } else { 3.0 }])
            .collect();
        let out = to_v(&offset_polyline(&line, &[6.0], step));
        assert_simple(&out);
        let poly = to_v(&line);
        assert!(out.iter().all(|&p| dist_polyline(p, &poly) >= 6.0 - 1e-6));
    }

    #[test]
    fn offset_rejects_bad_input_without_panicking() {
        assert!(offset_polyline(&[], &[], 0.25).is_empty());
        assert!(offset_polyline(&[[1.0, 1.0]], &[1.0], 0.25).is_empty());
        assert!(offset_polyline(&[[1.0, 1.0], [1.0, 1.0]], &[1.0], 0.25).is_empty());
        assert!(offset_polyline(&[[1.0, 1.0], [f64::NAN, 2.0]], &[1.0], 0.25).is_empty());
        assert!(offset_polyline(&[[1.0, 1.0], [1.0, 2.0]], &[0.0], 0.25).is_empty());
        assert!(offset_polyline(&[[1.0, 1.0], [1.0, 2.0]], &[1.0, 1.0, 1.0], 0.25).is_empty());
        assert!(offset_polyline(&[[1.0, 1.0], [1.0, 2.0]], &[1.0], 0.0).is_empty());
        // Entirely at r < 0 after the offset.
        assert!(offset_polyline(&[[1.0, 0.0], [1.0, 5.0]], &[2.0], 0.25).is_empty());
        // Huge coordinates overflow to infinities but do not panic.
        let _ = offset_polyline(&[[0.0, 0.0], [1e300, 0.0], [1e300, 1e300]], &[1.0], 0.25);
        let _ = offset_polyline(&[[-1e308, 0.0], [1e308, 0.0]], &[1e308], 1e-300);
        let p = CompleteParams {
            thickness_mm: Some(1.0),
            ..CompleteParams::default()
        };
        assert!(complete_profile(&[[0.0, 0.0], [1e308, 0.0], [-1e308, 1.0]], &[], &p).is_err());
        // Spikes and reversals.
        let line = [
            [5.0, 0.0],
            [10.0, 0.0],
            [5.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
        ];
        let out = to_v(&offset_polyline(&line, &[1.0], 0.25));
        assert_simple(&out);
    }

    #[test]
    fn random_curves_give_simple_offsets() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..24 {
            let mut p = DVec2::new(30.0, 0.0);
            let mut dir = rnd() * 2.0 * PI;
            let mut turn = 0.0;
            let mut line = vec![[p.x, p.y]];
            for _ in 0..120 {
                turn = (turn + (rnd() - 0.5) * 0.6).clamp(-0.8, 0.8);
                dir += turn;
                p += DVec2::new(dir.cos(), dir.sin()) * (0.3 + 2.0 * rnd());
                line.push([p.x, p.y]);
            }
            let t: Vec<f64> = (0..line.len())
                .map(|k| 2.0 + (k as f64 / 20.0).sin())
                .collect();
            let out = to_v(&offset_polyline(&line, &t, 0.25));
            assert_simple(&out);
            assert!(out.iter().all(|q| q.x >= 0.0));
        }
    }

    #[test]
    fn pchip_is_monotone_exact_on_lines_and_bounded() {
        let xs = [0.0, 1.0, 2.5, 3.0, 7.0, 8.0];
        // Monotone data stay monotone.
        let ys = [0.0, 0.1, 3.0, 3.05, 3.1, 9.0];
        let p = Pchip::new(&xs, &ys).unwrap();
        let mut last = f64::NEG_INFINITY;
        for k in 0..=8000 {
            let x = -1.0 + 10.0 * k as f64 / 8000.0;
            let y = p.eval(x);
            assert!(y >= last - 1e-12, "not monotone at {x}");
            last = y;
        }
        // Linear data are reproduced exactly.
        let lin: Vec<f64> = xs.iter().map(|x| 2.0 - 0.75 * x).collect();
        let p = Pchip::new(&xs, &lin).unwrap();
        for k in 0..=800 {
            let x = 8.0 * k as f64 / 800.0;
            assert!((p.eval(x) - (2.0 - 0.75 * x)).abs() < 1e-12);
        }
        // Between two readings the value stays within their range; constant beyond the ends.
        let ys = [6.5, 5.2, 5.9, 4.0, 4.1, 7.0];
        let p = Pchip::new(&xs, &ys).unwrap();
        for k in 0..xs.len() - 1 {
            let (lo, hi) = (ys[k].min(ys[k + 1]), ys[k].max(ys[k + 1]));
            for j in 0..=200 {
                let x = lerp1(xs[k], xs[k + 1], j as f64 / 200.0);
                let y = p.eval(x);
                assert!(
                    y >= lo - 1e-12 && y <= hi + 1e-12,
                    "{y} outside [{lo}, {hi}]"
                );
            }
            assert!((p.eval(xs[k]) - ys[k]).abs() < 1e-12);
        }
        assert_eq!(p.eval(-5.0), 6.5);
        assert_eq!(p.eval(100.0), 7.0);
        assert!(p.eval(f64::NAN).is_nan());
        // A single point is a constant.
        assert_eq!(Pchip::new(&[3.0], &[4.0]).unwrap().eval(-1.0), 4.0);
        // Errors.
        assert!(Pchip::new(&[], &[]).is_err());
        assert!(Pchip::new(&[0.0, 0.0], &[1.0, 2.0]).is_err());
        assert!(Pchip::new(&[1.0, 0.0], &[1.0, 2.0]).is_err());
        assert!(Pchip::new(&[0.0, 1.0], &[1.0]).is_err());
        assert!(Pchip::new(&[0.0, f64::NAN], &[1.0, 2.0]).is_err());
    }

    #[test]
    fn calipers_parse() {
        let r = parse_calipers("20:6.5,80:5.2").unwrap();
        assert_eq!(
            r,
            vec![
                CaliperReading {
                    z_mm: 20.0,
                    thickness_mm: 6.5
                },
                CaliperReading {
                    z_mm: 80.0,
                    thickness_mm: 5.2
                }
            ]
        );
        assert_eq!(parse_calipers(" 0 : 4 , 12.5:3e0 ").unwrap().len(), 2);
        let err = |s: &str| parse_calipers(s).unwrap_err().to_string();
        assert!(err("").contains("no caliper readings"));
        assert!(err("20:6.5,80").contains("reading 2 (\"80\")"));
        assert!(err("20:6.5,x:5").contains("not a number"));
        assert!(err("20:abc").contains("thickness T \"abc\" is not a number"));
        assert!(err("20:0").contains("not positive"));
        assert!(err("20:-1").contains("not positive"));
        assert!(err("-1:5").contains("below the base"));
        assert!(err("20:5,20:6").contains("given twice"));
        assert!(err("20:5,").contains("empty item"));
        assert!(err("inf:5").contains("not a finite number"));
        assert!(err("20:NaN").contains("not a finite number"));
    }

    /// A closed jar: a sphere of radius 60 about (0, 60) from the base centre up to r = 20 on
    /// its upper side, then a vertical neck to the (flat) lip at z = 135. Returns the outer wall
    /// and the arc length at θ = 110°.
    fn jar_outer() -> (Vec<[f64; 2]>, f64) {
        let (r, c) = (60.0, 60.0);
        let th_n = PI - (1.0f64 / 3.0).asin();
        let mut out = Vec::new();
        let mut k = 0;
        loop {
            let th = (0.5 * k as f64).to_radians();
            if th >= th_n - 1e-9 {
                break;
            }
            out.push([r * th.sin(), c - r * th.cos()]);
            k += 1;
        }
        let zn = c - r * th_n.cos();
        out.push([20.0, zn]);
        let mut z = zn;
        while z + 0.5 < 135.0 {
            z += 0.5;
            out.push([20.0, z]);
        }
        out.push([20.0, 135.0]);
        let s = arc_lengths(&to_v(&out));
        (out, s[220])
    }

    /// The inner wall (t = 6) scanned only from θ = 110° down to the floor centre.
    fn jar_inner_belly() -> Vec<[f64; 2]> {
        (0..=220)
            .rev()
            .map(|k| {
                let th = (0.5 * k as f64).to_radians();
                [54.0 * th.sin(), 60.0 - 54.0 * th.cos()]
            })
            .collect()
    }

    fn check_jar(res: &CompletedProfile, outer: &[DVec2], s110: f64, blend: f64) {
        let inner = to_v(&res.inner);
        assert_eq!(inner.len(), res.inner_completed.len());
        assert!(res.completed);
        // The section is closed at the lip.
        assert_eq!(res.inner[0], [20.0, 135.0]);
        assert!(res.inner_completed[0]);
        assert_simple(&inner);
        for w in inner.windows(2) {
            for o in outer.windows(2) {
                if let Some((s, _)) = segment_intersection(w[0], w[1], o[0], o[1]) {
                    assert!((lerp(w[0], w[1], s) - DVec2::new(20.0, 135.0)).length() < 1e-9);
                }
            }
        }
        // Flags: exactly the neck part and the blend below it.
        for (k, &p) in inner.iter().enumerate().skip(1) {
            let (_, s) = foot(p, outer);
            if res.inner_completed[k] {
                assert!(s >= s110 - blend - 1.0, "completed point {k} at s = {s}");
            } else {
                assert!(s <= s110 - blend + 1.0, "scanned point {k} at s = {s}");
            }
            if s > s110 + 1.0 {
                assert!(res.inner_completed[k]);
            }
        }
        // The floor is kept and reaches the axis.
        let last = inner[inner.len() - 1];
        assert!(last.x.abs() < 1e-9 && (last.y - 6.0).abs() < 1e-9);
    }

    #[test]
    fn jar_neck_is_completed_at_the_estimated_thickness() {
        let (outer, s110) = jar_outer();
        let o = to_v(&outer);
        let params = CompleteParams::default();
        let res = complete_profile(&outer, &jar_inner_belly(), &params).unwrap();
        let ThicknessSource::Estimated { median_mm, samples } = res.source else {
            panic!("source {:?}", res.source);
        };
        assert!((median_mm - 6.0).abs() <= 0.02 * 6.0, "t = {median_mm}");
        assert!(samples > 300);
        check_jar(&res, &o, s110, params.blend_mm);
        // The completed neck is at the thickness from the outer wall.
        let inner = to_v(&res.inner);
        let mut n_neck = 0;
        for (k, &p) in inner.iter().enumerate().skip(1) {
            let (d, s) = foot(p, &o);
            if s > s110 + 1.0 {
                assert!((d - median_mm).abs() < 1e-3, "point {k}: distance {d}");
                n_neck += 1;
            }
        }
        assert!(n_neck > 200);
        assert_eq!(res.method, METHOD);
    }

    #[test]
    fn calipers_override_the_thickness() {
        let (outer, s110) = jar_outer();
        let o = to_v(&outer);
        let params = CompleteParams {
            calipers: parse_calipers("20:6.5,80:5.2,130:4").unwrap(),
            thickness_mm: Some(9.0),
            ..CompleteParams::default()
        };
        let res = complete_profile(&outer, &jar_inner_belly(), &params).unwrap();
        assert!(matches!(res.source, ThicknessSource::Calipers { .. }));
        check_jar(&res, &o, s110, params.blend_mm);
        // Independent truth: the readings' arc lengths on the sphere and the neck.
        let th_n = PI - (1.0f64 / 3.0).asin();
        let zn = 60.0 - 60.0 * th_n.cos();
        let s_of = |z: f64| {
            if z <= zn {
                60.0 * (1.0 - z / 60.0).acos()
            } else {
                60.0 * th_n + (z - zn)
            }
        };
        let pchip = Pchip::new(&[s_of(20.0), s_of(80.0), s_of(130.0)], &[6.5, 5.2, 4.0]).unwrap();
        let inner = to_v(&res.inner);
        let mut n_neck = 0;
        for (k, &p) in inner.iter().enumerate().skip(1) {
            let (d, s) = foot(p, &o);
            if s > s110 + 1.0 {
                let want = pchip.eval(s);
                assert!(
                    (d - want).abs() <= 0.01,
                    "point {k}: distance {d}, PCHIP {want}"
                );
                n_neck += 1;
            }
        }
        assert!(n_neck > 200);
    }

    #[test]
    fn open_bowl_is_returned_unchanged() {
        // Hemisphere bowl, wall 6 mm, flat lip from (60, 60) to (54, 60).
        let outer: Vec<[f64; 2]> = (0..=180)
            .map(|k| {
                let th = (0.5 * k as f64).to_radians();
                [60.0 * th.sin(), 60.0 - 60.0 * th.cos()]
            })
            .collect();
        let mut inner = vec![[60.0, 60.0]];
        inner.extend((0..=180).rev().map(|k| {
            let th = (0.5 * k as f64).to_radians();
            [54.0 * th.sin(), 60.0 - 54.0 * th.cos()]
        }));
        for params in [
            CompleteParams::default(),
            CompleteParams {
                thickness_mm: Some(6.0),
                ..CompleteParams::default()
            },
        ] {
            let res = complete_profile(&outer, &inner, &params).unwrap();
            assert!(!res.completed);
            assert_eq!(res.source, ThicknessSource::Scanned);
            assert_eq!(res.inner, inner);
            assert_eq!(res.outer, outer);
            assert!(res.inner_completed.iter().all(|&f| !f));
        }
        // A rounded lip (radius 3 about (57, 60)) is covered too.
        let mut outer_r = outer.clone();
        let mut inner_r = Vec::new();
        for k in 1..=18 {
            let a = (5.0 * k as f64).to_radians();
            outer_r.push([57.0 + 3.0 * a.cos(), 60.0 + 3.0 * a.sin()]);
        }
        for k in 19..=36 {
            let a = (5.0 * k as f64).to_radians();
            inner_r.push([57.0 + 3.0 * a.cos(), 60.0 + 3.0 * a.sin()]);
        }
        inner_r.extend_from_slice(&inner[1..]);
        let res = complete_profile(&outer_r, &inner_r, &CompleteParams::default()).unwrap();
        assert!(!res.completed, "{:?}", res.source);
    }

    #[test]
    fn a_missing_inner_wall_needs_a_thickness() {
        let (outer, _) = jar_outer();
        let e = complete_profile(&outer, &[], &CompleteParams::default()).unwrap_err();
        assert!(matches!(e, CompleteError::NeedsThickness { .. }));
        assert!(e.to_string().contains("give a thickness"));
        // With a thickness the whole inner wall is the offset, from the lip to the axis.
        let params = CompleteParams {
            thickness_mm: Some(6.0),
            ..CompleteParams::default()
        };
        let res = complete_profile(&outer, &[], &params).unwrap();
        assert_eq!(res.source, ThicknessSource::Given { mm: 6.0 });
        assert!(res.inner_completed.iter().all(|&f| f));
        let inner = to_v(&res.inner);
        assert_simple(&inner);
        assert_eq!(res.inner[0], [20.0, 135.0]);
        assert!((inner[1] - DVec2::new(14.0, 135.0)).length() < 1e-6);
        let last = inner[inner.len() - 1];
        // The first chord rises by 0.0023 mm over 0.52 mm: its offset meets the axis 6e-5 mm
        // higher than the sphere's.
        assert!(
            last.x.abs() < 1e-9 && (last.y - 6.0).abs() < 1e-4,
            "{last:?}"
        );
        let o = to_v(&outer);
        for &p in &inner[1..] {
            assert!((dist_polyline(p, &o) - 6.0).abs() < 1e-6);
        }
        // Too little overlap to estimate.
        let few: Vec<[f64; 2]> = jar_inner_belly().into_iter().take(5).collect();
        let e = complete_profile(&outer, &few, &CompleteParams::default()).unwrap_err();
        assert!(matches!(e, CompleteError::NeedsThickness { .. }), "{e}");
    }

    #[test]
    fn bad_parameters_and_profiles_are_errors() {
        let (outer, _) = jar_outer();
        let inner = jar_inner_belly();
        let with = |f: &dyn Fn(&mut CompleteParams)| {
            let mut p = CompleteParams::default();
            f(&mut p);
            complete_profile(&outer, &inner, &p)
        };
        assert!(matches!(
            with(&|p| p.thickness_mm = Some(0.0)),
            Err(CompleteError::InvalidParams(_))
        ));
        assert!(matches!(
            with(&|p| p.thickness_mm = Some(f64::NAN)),
            Err(CompleteError::InvalidParams(_))
        ));
        assert!(matches!(
            with(&|p| p.step_mm = 0.0),
            Err(CompleteError::InvalidParams(_))
        ));
        assert!(matches!(
            with(&|p| p.blend_mm = -1.0),
            Err(CompleteError::InvalidParams(_))
        ));
        assert!(matches!(
            with(&|p| p.min_inner_fraction = 2.0),
            Err(CompleteError::InvalidParams(_))
        ));
        assert!(matches!(
            with(&|p| p.calipers = vec![CaliperReading {
                z_mm: 500.0,
                thickness_mm: 5.0
            }]),
            Err(CompleteError::CaliperOffWall { .. })
        ));
        assert!(matches!(
            with(&|p| p.step_mm = 1e-9),
            Err(CompleteError::InvalidParams(_))
        ));
        let p = CompleteParams::default();
        for bad in [
            vec![],
            vec![[1.0, 2.0]],
            vec![[1.0, 2.0], [1.0, 2.0]],
            vec![[1.0, 2.0], [f64::NAN, 2.0]],
        ] {
            assert!(matches!(
                complete_profile(&bad, &inner, &p),
                Err(CompleteError::InvalidProfile(_))
            ));
        }
        assert!(matches!(
            complete_profile(&outer, &[[f64::INFINITY, 0.0]], &p),
            Err(CompleteError::InvalidProfile(_))
        ));
        // Odd but valid input never panics.
        let t = CompleteParams {
            thickness_mm: Some(3.0),
            ..CompleteParams::default()
        };
        for (o, i) in [
            (vec![[0.0, 0.0], [0.0, 10.0]], vec![]),
            (vec![[0.0, 0.0], [10.0, 0.0]], vec![[5.0, 1.0]]),
            (vec![[5.0, 0.0], [5.0, 10.0], [5.0, 0.0]], vec![]),
            (vec![[0.0, 0.0], [1e6, 0.0], [1e6, 1.0]], vec![]),
        ] {
            let _ = complete_profile(&o, &i, &t);
            let _ = complete_profile(&o, &i, &CompleteParams::default());
        }
    }

    #[test]
    fn gaps_in_the_shoulder_and_the_floor_are_completed() {
        // Scanned: the lip and the neck down to z = 125, and the belly from θ = 110° to 60°.
        // Missing: the shoulder between them and everything below θ = 60° (the floor).
        let (outer, s110) = jar_outer();
        let o = to_v(&outer);
        let mut inner = vec![[20.0, 135.0]];
        let mut z = 135.0;
        while z > 125.0 {
            inner.push([14.0, z]);
            z -= 0.5;
        }
        inner.push([14.0, 125.0]);
        inner.extend((120..=220).rev().map(|k| {
            let th = (0.5 * k as f64).to_radians();
            [54.0 * th.sin(), 60.0 - 54.0 * th.cos()]
        }));
        let params = CompleteParams::default();
        let res = complete_profile(&outer, &inner, &params).unwrap();
        let ThicknessSource::Estimated { median_mm, .. } = res.source else {
            panic!("source {:?}", res.source);
        };
        assert!((median_mm - 6.0).abs() < 0.12);
        let pts = to_v(&res.inner);
        assert_simple(&pts);
        for w in pts.windows(2) {
            for q in o.windows(2) {
                if let Some((s, _)) = segment_intersection(w[0], w[1], q[0], q[1]) {
                    let x = lerp(w[0], w[1], s);
                    assert!((x - DVec2::new(20.0, 135.0)).length() < 1e-9, "{w:?} {q:?}");
                }
            }
        }
        // The scan starts the inner wall at the lip; the floor reaches the axis.
        assert_eq!(res.inner[0], [20.0, 135.0]);
        assert!(!res.inner_completed[0]);
        let last = pts[pts.len() - 1];
        assert!(
            last.x.abs() < 1e-9 && (last.y - 6.0).abs() < 1e-3,
            "{last:?}"
        );
        // Arc lengths of the scanned ranges on the outer wall.
        let s_total = arc_lengths(&o)[o.len() - 1];
        let s125 = s_total - 10.0;
        let s60 = 60.0 * 60f64.to_radians();
        let b = params.blend_mm;
        for (k, &p) in pts.iter().enumerate().skip(1) {
            let (d, s) = foot(p, &o);
            let scanned_zone = (s60 + b + 1.0..=s110 - b - 1.0).contains(&s) || s >= s125 + b + 1.0;
            let offset_zone = (s110 + 1.0..=s125 - 1.0).contains(&s) || s <= s60 - 1.0;
            if scanned_zone {
                assert!(!res.inner_completed[k], "point {k} at s = {s} is scanned");
            }
            if offset_zone {
                assert!(res.inner_completed[k], "point {k} at s = {s} is completed");
                assert!((d - median_mm).abs() < 1e-3, "point {k}: distance {d}");
            }
        }
    }

    #[test]
    fn serde_round_trip() {
        let params = CompleteParams {
            calipers: parse_calipers("20:6.5").unwrap(),
            ..CompleteParams::default()
        };
        let (outer, _) = jar_outer();
        let res = complete_profile(&outer, &jar_inner_belly(), &params).unwrap();
        let json = serde_json::to_string(&res).unwrap();
        let back: CompletedProfile = serde_json::from_str(&json).unwrap();
        assert_eq!(back.inner_completed, res.inner_completed);
        assert_eq!(back.source, res.source);
        assert_eq!(back.params, res.params);
        assert_eq!(back.inner.len(), res.inner.len());
        for (a, b) in back.inner.iter().zip(&res.inner) {
            assert!((v(*a) - v(*b)).length() < 1e-9);
        }
        let p: CompleteParams = serde_json::from_str("{}").unwrap();
        assert_eq!(p, CompleteParams::default());
    }
}
