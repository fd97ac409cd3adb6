//! Profiles of vessels in the (r, z) half plane: sections through the axis at many angles,
//! split into the outer and the inner wall, and their median across angles.
//!
//! # Method
//! 1. **Angles.** The cylindrical angle θ (degrees, from the frame's `x` towards its `y`) of
//!    every vertex is sorted; the largest circular gap between neighbours decides whether the
//!    find is complete (gap < [`ProfileParams::full_gap_deg`]: sections at
//!    θ_k = k · 360° / `angles`) or a sherd covering the complement of the gap (sections spread
//!    evenly over the middle 90 % of its range, about `angles · coverage / 360°` of them, at
//!    least three).
//! 2. **Sections.** Each angle's plane contains the axis ([`SectionIndex`], exact edge-keyed
//!    chaining). Points map to r = (p − o) · u(θ), z = (p − o) · axis (mm, z = 0 on the base
//!    plane); the half plane r ≥ 0 is kept, chains are cut where they cross the axis (the cut
//!    point lies exactly on r = 0).
//! 3. **Outer and inner wall.** The main curve of an angle is the highest of the curves at least
//!    half as long as the longest one. It is oriented counter-clockwise in (r, z) (positive
//!    shoelace area, the open ends joined), so that the material lies on its left. The **lip**
//!    is found at its highest point: when the points within [`ProfileParams::lip_tol_mm`] of
//!    it span nearly the same width as those within three times that (a curved top widens as
//!    √tol, a flat one does not), the top is flat and the lip is its outer edge (the
//!    archaeological rim point of a flat lip); otherwise it is the point nearest to the vertex
//!    of a parabola z(r) fitted to those points (robust to noise). On an open curve (both ends
//!    on the axis or at holes) the part before the lip is the outer wall (base centre → lip) and
//!    the part after it the inner wall (lip → floor). A closed curve (a sherd: its section is a
//!    closed loop) is cut at the lip and at its lowest point; flat faces there are taken as
//!    break faces: the inner wall starts at the inner edge of a flat top, and a flat bottom
//!    is left out of both walls (the outer wall starts at its outer edge, the inner ends at
//!    its inner edge). A break that is not horizontal (a base sherd's radial break) stays
//!    attached to the wall it meets.
//! 4. **Median profile** (Karasik & Smilansky). Every outer and inner wall is resampled by arc
//!    length from the lip every [`ProfileParams::step_mm`]; at each sample the median of r
//!    and of z over the angles that reach it is taken, as long as at least
//!    [`ProfileParams::min_fraction`] of the angles do; the median of the walls' end points is
//!    appended. The **spread** per sample (the asymmetry) is measured across the median
//!    curve: each angle's wall is intersected with the median curve's normal line at the
//!    sample (within ±5 mm of arc length), and the spread is 1.4826 × the median absolute
//!    deviation of those signed offsets (mm). On a vertical wall this is the spread of r at
//!    fixed z; on a slope it is that times |n_r|; for r = R + a cos kθ it is ≈ 1.05 a, the
//!    half difference between the largest and the smallest radius, and it is robust to a few
//!    outliers such as a handle or a hole. The full range (max − min) of the offsets is given
//!    too.
//!
//! Everything is deterministic: the sections are computed in parallel, but the results are
//! collected in angle order.

use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::frame::Frame;
use super::section::{Plane, SectionIndex};
use crate::mesh::Mesh;

/// Parameters of [`extract_profile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ProfileParams {
    /// Number of section angles over the full circle (a sherd gets its share of them, at
    /// least three).
    pub angles: usize,
    /// Arc-length step of the resampled profiles (mm).
    pub step_mm: f64,
    /// A sample of the median profile needs at least this fraction of the angles.
    pub min_fraction: f64,
    /// A find whose vertices leave no angular gap of this size (degrees) is complete.
    pub full_gap_deg: f64,
    /// Height band below the highest vertex for [`Profile::top_angle_deg`] (mm).
    pub rim_band_mm: f64,
    /// Height tolerance for the lip and bottom faces (mm, about 3 × the scan noise): the
    /// points within it of the highest point decide between a flat and a curved top.
    pub lip_tol_mm: f64,
    /// Keep the per-angle walls in [`Profile::sections`].
    pub keep_sections: bool,
}

impl Default for ProfileParams {
    fn default() -> Self {
        ProfileParams {
            angles: 36,
            step_mm: 0.5,
            min_fraction: 0.5,
            full_gap_deg: 20.0,
            rim_band_mm: 2.0,
            lip_tol_mm: 0.1,
            keep_sections: true,
        }
    }
}

/// The walls of one section angle, vessel frame (r, z) in mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleSection {
    pub angle_deg: f64,
    /// Outer wall, from the base centre (or the lowest point) to the lip.
    pub outer: Vec<[f64; 2]>,
    /// Inner wall, from the lip to the floor centre (or the lowest point).
    pub inner: Vec<[f64; 2]>,
    /// The lip: the highest point of the section.
    pub lip: [f64; 2],
    /// The section was a closed loop (a sherd or a piece not reaching the axis).
    pub closed: bool,
    /// The top of the section is a flat face (a flat lip, or on a sherd possibly a break).
    pub flat_top: bool,
}

/// The profile of a find in its vessel frame: (r, z) in mm, z = 0 on the base plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// The frame the profile is expressed in.
    pub frame: Frame,
    /// Median outer wall, from the base centre (or the lowest point reached) to the lip.
    pub outer: Vec<[f64; 2]>,
    /// Median inner wall, from the lip to the floor centre (or the lowest point reached).
    pub inner: Vec<[f64; 2]>,
    /// Per sample of `outer`: 1.4826 × MAD over the angles of the walls' offsets along the
    /// median's normal (mm), the asymmetry.
    pub outer_spread_mm: Vec<f64>,
    /// Per sample of `inner`: 1.4826 × MAD of the offsets along the normal (mm).
    pub inner_spread_mm: Vec<f64>,
    /// Per sample of `outer`: max − min of the offsets along the normal (mm).
    pub outer_range_mm: Vec<f64>,
    /// Per sample of `inner`: max − min of the offsets along the normal (mm).
    pub inner_range_mm: Vec<f64>,
    /// Number of angles contributing to each sample of `outer`.
    pub outer_count: Vec<usize>,
    /// Number of angles contributing to each sample of `inner`.
    pub inner_count: Vec<usize>,
    /// Median lip point (r, z) over the angles.
    pub lip: [f64; 2],
    /// Lowest and highest lip z over the angles (mm).
    pub lip_z_range_mm: [f64; 2],
    /// Fraction of the angles whose top is a flat face (a flat lip, or a horizontal break).
    pub flat_top_fraction: f64,
    /// Fraction of the angles whose section is a closed loop with a flat bottom face.
    pub flat_bottom_fraction: f64,
    /// Lowest and highest bottom z over the angles (mm).
    pub bottom_z_range_mm: [f64; 2],
    /// The angles that gave a section (degrees, in increasing order).
    pub angles_deg: Vec<f64>,
    /// The vertices cover the full circle.
    pub complete: bool,
    /// Angular range covered by the vertices, `[start, end]` in degrees with
    /// `start ∈ [0, 360)` and `end ≥ start` (may exceed 360 across the wrap);
    /// `[0, 360]` for a complete find.
    pub angular_range_deg: [f64; 2],
    /// `end − start` of `angular_range_deg` (degrees).
    pub coverage_deg: f64,
    /// Angular extent of the vertices within `rim_band_mm` of the highest vertex
    /// (degrees): the preserved rim arc when the lip is preserved.
    pub top_angle_deg: f64,
    /// Resampling step (mm).
    pub step_mm: f64,
    /// The walls of each angle (empty unless [`ProfileParams::keep_sections`]).
    pub sections: Vec<AngleSection>,
}

/// Errors of [`extract_profile`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    #[error("the mesh has no triangles")]
    EmptyMesh,
    #[error("invalid frame: {0}")]
    InvalidFrame(String),
    #[error("invalid profile parameters: {0}")]
    InvalidParams(String),
    #[error("no section through the axis met the mesh")]
    NoSection,
}

/// Angular range of a set of angles (degrees in [0, 360)): `(start, end, largest gap)`.
fn angular_range(mut deg: Vec<f64>) -> Option<(f64, f64, f64)> {
    deg.retain(|a| a.is_finite());
    if deg.is_empty() {
        return None;
    }
    deg.par_sort_unstable_by(f64::total_cmp);
    let n = deg.len();
    // gap after element i (to the next, circularly)
    let mut best = (deg[0] + 360.0 - deg[n - 1], n - 1);
    for i in 0..n - 1 {
        let g = deg[i + 1] - deg[i];
        if g > best.0 {
            best = (g, i);
        }
    }
    let (gap, i) = best;
    let start = deg[(i + 1) % n];
    let mut end = deg[i];
    if end < start {
        end += 360.0;
    }
    Some((start, end, gap))
}

/// Extent of a set of angles (degrees): 360 minus the largest gap, 360 when that gap is
/// below `full_gap`.
fn extent(deg: Vec<f64>, full_gap: f64) -> f64 {
    match angular_range(deg) {
        Some((s, e, gap)) if gap >= full_gap => e - s,
        Some(_) => 360.0,
        None => 0.0,
    }
}

/// Cut polylines (r, z) to the half plane r ≥ 0. Returns open and closed curves.
fn clip_half(points: &[DVec2], closed: bool) -> Vec<(Vec<DVec2>, bool)> {
    let n = points.len();
    if n < 2 {
        return Vec::new();
    }
    let inside = |p: &DVec2| p.x >= 0.0;
    if points.iter().all(inside) {
        return vec![(points.to_vec(), closed)];
    }
    // walk from a point outside (closed) or from the start (open)
    let (start, count) = if closed {
        let s = points.iter().position(|p| !inside(p)).unwrap_or(0);
        (s, n + 1)
    } else {
        (0, n)
    };
    let mut out = Vec::new();
    let mut cur: Vec<DVec2> = Vec::new();
    let cut = |a: DVec2, b: DVec2| -> DVec2 {
        let t = a.x / (a.x - b.x);
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        DVec2::new(0.0, a.y + (b.y - a.y) * t)
    };
    let mut prev: Option<DVec2> = None;
    for k in 0..count {
        let p = points[(start + k) % n];
        if let Some(q) = prev {
            match (inside(&q), inside(&p)) {
                (true, true) => cur.push(p),
                (true, false) => {
                    cur.push(cut(q, p));
                    if cur.len() >= 2 {
                        out.push((std::mem::take(&mut cur), false));
                    }
                    cur.clear();
                }
                (false, true) => {
                    cur.push(cut(q, p));
                    cur.push(p);
                }
                (false, false) => {}
            }
        } else if inside(&p) {
            cur.push(p);
        }
        prev = Some(p);
    }
    if cur.len() >= 2 {
        out.push((cur, false));
    }
    for (c, _) in &mut out {
        c.dedup();
    }
    out.retain(|(c, _)| c.len() >= 2);
    out
}

fn length(c: &[DVec2]) -> f64 {
    c.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

/// Shoelace area of the polygon through the points (closed back to the first).
fn signed_area(c: &[DVec2]) -> f64 {
    let n = c.len();
    (0..n)
        .map(|i| {
            let (a, b) = (c[i], c[(i + 1) % n]);
            a.x * b.y - a.y * b.x
        })
        .sum::<f64>()
        * 0.5
}

/// Index of the highest point (ties: larger r, then the first).
fn top_index(c: &[DVec2]) -> usize {
    let mut best = 0;
    for (i, p) in c.iter().enumerate() {
        let b = c[best];
        if p.y > b.y || (p.y == b.y && p.x > b.x) {
            best = i;
        }
    }
    best
}

/// Index of the lowest point (ties: larger r, then the first).
fn bottom_index(c: &[DVec2]) -> usize {
    let mut best = 0;
    for (i, p) in c.iter().enumerate() {
        let b = c[best];
        if p.y < b.y || (p.y == b.y && p.x > b.x) {
            best = i;
        }
    }
    best
}

/// The contiguous run of indices around `i` whose z is within `tol` of `c[i].z` (on the
/// inner side: below for `up`, above otherwise), wrapping on closed curves.
fn run_around(c: &[DVec2], i: usize, tol: f64, up: bool, closed: bool) -> Vec<usize> {
    let n = c.len();
    let z0 = c[i].y;
    let ok = |k: usize| {
        if up {
            c[k].y >= z0 - tol
        } else {
            c[k].y <= z0 + tol
        }
    };
    let mut back = Vec::new();
    let mut k = i;
    for _ in 1..n {
        let prev = match (k, closed) {
            (0, true) => n - 1,
            (0, false) => break,
            _ => k - 1,
        };
        if !ok(prev) {
            break;
        }
        back.push(prev);
        k = prev;
    }
    let mut fwd = Vec::new();
    let mut k = i;
    for _ in 1..n {
        let next = if k + 1 == n {
            if closed { 0 } else { break }
        } else {
            k + 1
        };
        if !ok(next) || back.contains(&next) {
            break;
        }
        fwd.push(next);
        k = next;
    }
    back.reverse();
    back.push(i);
    back.extend(fwd);
    back
}

fn r_extent(c: &[DVec2], run: &[usize]) -> (f64, f64) {
    run.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &k| {
            (a.min(c[k].x), b.max(c[k].x))
        })
}

/// The extreme (top or bottom) of a wall section: a flat face when the points within `tol`
/// of the extreme span nearly the same width as those within `3 tol` (a curved end widens
/// as √tol); returns the run within `tol` and whether it is flat.
fn extreme_run(c: &[DVec2], i: usize, tol: f64, up: bool, closed: bool) -> (Vec<usize>, bool) {
    let run = run_around(c, i, tol, up, closed);
    let wide = run_around(c, i, 3.0 * tol, up, closed);
    let (a, b) = r_extent(c, &run);
    let (wa, wb) = r_extent(c, &wide);
    let w = b - a;
    let flat = w > 4.0 * tol && (wb - wa) < 1.3 * w;
    (run, flat)
}

/// The lip on a curved top: the run point nearest to the vertex of the parabola
/// z = a + b r + c r² fitted to the run (least squares), else the highest point.
fn refine_top(c: &[DVec2], top: usize, run: &[usize]) -> usize {
    if run.len() < 5 {
        return top;
    }
    let r0 = c[top].x;
    // normal equations in (r − r0)
    let mut mat = glam::DMat3::ZERO;
    let mut v = DVec3::ZERO;
    for &k in run {
        let x = c[k].x - r0;
        let f = DVec3::new(1.0, x, x * x);
        // symmetric: columns f · f_j
        mat += glam::DMat3::from_cols(f * f.x, f * f.y, f * f.z);
        v += f * c[k].y;
    }
    if mat.determinant().abs() < 1e-12 {
        return top;
    }
    let sol = mat.inverse() * v;
    if sol.z >= 0.0 || sol.z.is_nan() {
        return top;
    }
    let rv = r0 - sol.y / (2.0 * sol.z);
    let (lo, hi) = r_extent(c, run);
    if !(rv >= lo && rv <= hi) {
        return top;
    }
    run.iter()
        .copied()
        .min_by(|&a, &b| (c[a].x - rv).abs().total_cmp(&(c[b].x - rv).abs()))
        .unwrap_or(top)
}

/// One angle's walls: outer (base → lip), inner (lip → floor), the lip, closed loop, flat top,
/// flat bottom (closed loops only), the lowest z of the section.
type Walls = (Vec<DVec2>, Vec<DVec2>, DVec2, bool, bool, bool, f64);

/// Split one angle's curves into its [`Walls`].
fn split_walls(curves: Vec<(Vec<DVec2>, bool)>, tol: f64) -> Option<Walls> {
    let lens: Vec<f64> = curves.iter().map(|(c, _)| length(c)).collect();
    let lmax = lens.iter().cloned().fold(0.0, f64::max);
    if lmax <= 0.0 || !lmax.is_finite() {
        return None;
    }
    let mut main: Option<usize> = None;
    for (i, (c, _)) in curves.iter().enumerate() {
        if lens[i] < 0.5 * lmax {
            continue;
        }
        let z = c[top_index(c)].y;
        if main.is_none_or(|m| z > curves[m].0[top_index(&curves[m].0)].y) {
            main = Some(i);
        }
    }
    let (mut c, closed) = curves.into_iter().nth(main?)?;
    if signed_area(&c) < 0.0 {
        c.reverse();
    }
    let n = c.len();
    // the lip: outer edge of a flat top, else the top of the fitted parabola
    let top = top_index(&c);
    let (run, flat) = extreme_run(&c, top, tol, true, closed);
    let (lip_i, inner_start) = if flat {
        let outer_edge = run
            .iter()
            .copied()
            .max_by(|&a, &b| c[a].x.total_cmp(&c[b].x))
            .unwrap_or(top);
        let inner_edge = run
            .iter()
            .copied()
            .min_by(|&a, &b| c[a].x.total_cmp(&c[b].x))
            .unwrap_or(top);
        // a closed loop (sherd) may end in a break face: its inner wall starts past the flat
        (outer_edge, if closed { inner_edge } else { outer_edge })
    } else {
        let t = refine_top(&c, top, &run);
        (t, t)
    };
    let lip = c[lip_i];
    if !closed {
        let outer = c[..=lip_i].to_vec();
        let inner = c[lip_i..].to_vec();
        let zlow = c.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        return Some((outer, inner, lip, false, flat, false, zlow));
    }
    // closed: rotate to the lip, cut at the bottom (flat: its outer and inner edges)
    c.rotate_left(lip_i);
    let inner_start = (inner_start + n - lip_i) % n;
    let bot = bottom_index(&c);
    let (brun, bflat) = extreme_run(&c, bot, tol, false, true);
    let (outer_start, inner_end) = if bflat {
        let o = brun
            .iter()
            .copied()
            .max_by(|&a, &b| c[a].x.total_cmp(&c[b].x))
            .unwrap_or(bot);
        let i = brun
            .iter()
            .copied()
            .min_by(|&a, &b| c[a].x.total_cmp(&c[b].x))
            .unwrap_or(bot);
        (o, i)
    } else {
        (bot, bot)
    };
    // CCW from the lip: inner wall (down), bottom, outer wall (up) back to the lip
    let inner_end = inner_end.max(inner_start);
    let outer_start = outer_start.max(inner_end);
    let inner: Vec<DVec2> = c[inner_start..=inner_end].to_vec();
    let mut outer: Vec<DVec2> = c[outer_start..].to_vec();
    outer.push(c[0]);
    let zlow = c[bot].y;
    Some((outer, inner, lip, true, flat, bflat, zlow))
}

/// Resample a curve by arc length from its first point every `step` (plus nothing else).
fn resample(c: &[DVec2], step: f64) -> Vec<DVec2> {
    let mut out = Vec::new();
    if c.is_empty() {
        return out;
    }
    out.push(c[0]);
    let mut next = step;
    let mut s0 = 0.0;
    for w in c.windows(2) {
        let l = (w[1] - w[0]).length();
        while l > 0.0 && next <= s0 + l {
            let t = (next - s0) / l;
            out.push(w[0] + (w[1] - w[0]) * t);
            next += step;
        }
        s0 += l;
    }
    out
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

struct Median {
    pts: Vec<[f64; 2]>,
    spread: Vec<f64>,
    range: Vec<f64>,
    count: Vec<usize>,
}

/// Signed offset of `curve` from `m` along the unit normal `n`: the intersection of the line
/// `m + λ n` with the curve's segments between samples `lo..hi` nearest to `m`; `None` when
/// the line misses them.
fn normal_offset(curve: &[DVec2], lo: usize, hi: usize, m: DVec2, n: DVec2) -> Option<f64> {
    let t = DVec2::new(-n.y, n.x);
    let mut best: Option<f64> = None;
    for w in curve[lo..hi.min(curve.len())].windows(2) {
        // along-line coordinate u = (p − m)·t must change sign over the segment
        let (ua, ub) = ((w[0] - m).dot(t), (w[1] - m).dot(t));
        if (ua > 0.0 && ub > 0.0) || (ua < 0.0 && ub < 0.0) || ua == ub {
            continue;
        }
        let f = ua / (ua - ub);
        let q = w[0] + (w[1] - w[0]) * f;
        let lam = (q - m).dot(n);
        if best.is_none_or(|b: f64| lam.abs() < b.abs()) {
            best = Some(lam);
        }
    }
    best
}

/// Sample-wise median of curves starting at the lip (resampled every `step`), with the
/// end points appended; spread and range of the curves' offsets along the median normal.
fn median_curve(curves: &[Vec<DVec2>], ends: &[DVec2], min_count: usize, step: f64) -> Median {
    // sample j: the curves reaching it; the last entry stands for the end points
    let mut sets: Vec<Vec<DVec2>> = Vec::new();
    let mut members: Vec<Vec<usize>> = Vec::new();
    let jmax = curves.iter().map(Vec::len).max().unwrap_or(0);
    for j in 0..jmax {
        let idx: Vec<usize> = (0..curves.len()).filter(|&k| curves[k].len() > j).collect();
        if idx.len() < min_count {
            break;
        }
        sets.push(idx.iter().map(|&k| curves[k][j]).collect());
        members.push(idx);
    }
    let regular = sets.len();
    if let Some(last) = members.last().cloned() {
        sets.push(last.iter().map(|&k| ends[k]).collect());
        members.push(last);
    }
    let med: Vec<DVec2> = sets
        .iter()
        .map(|vals| {
            let mut rs: Vec<f64> = vals.iter().map(|p| p.x).collect();
            let mut zs: Vec<f64> = vals.iter().map(|p| p.y).collect();
            DVec2::new(median(&mut rs), median(&mut zs))
        })
        .collect();
    let mut keep: Vec<usize> = (0..regular).collect();
    if med.len() > regular {
        let dup = regular > 0 && (med[regular] - med[regular - 1]).length() < 1e-9;
        if !dup {
            keep.push(regular);
        }
    }
    let window = ((5.0 / step).ceil() as usize).max(2);
    let mut m = Median {
        pts: Vec::with_capacity(keep.len()),
        spread: Vec::with_capacity(keep.len()),
        range: Vec::with_capacity(keep.len()),
        count: Vec::with_capacity(keep.len()),
    };
    for (pos, &j) in keep.iter().enumerate() {
        let p = med[j];
        let prev = med[keep[pos.saturating_sub(1)]];
        let next = med[keep[(pos + 1).min(keep.len() - 1)]];
        let n = (next - prev).perp().try_normalize();
        let offsets: Vec<f64> = members[j]
            .iter()
            .enumerate()
            .map(|(slot, &k)| {
                let fallback = sets[j][slot] - p;
                match n {
                    Some(n) => {
                        let c = &curves[k];
                        let lo = j.min(c.len()).saturating_sub(window);
                        let hi = j.saturating_add(window + 1);
                        let mut ext: Vec<DVec2>;
                        let curve: &[DVec2] = if j == regular {
                            // end sample: include the end point
                            ext = c.clone();
                            ext.push(ends[k]);
                            &ext
                        } else {
                            c
                        };
                        let hi = if j == regular { curve.len() } else { hi };
                        normal_offset(curve, lo, hi, p, n).unwrap_or(fallback.dot(n))
                    }
                    None => fallback.x,
                }
            })
            .collect();
        let mut sorted = offsets.clone();
        let mo = median(&mut sorted);
        let mut dev: Vec<f64> = offsets.iter().map(|x| (x - mo).abs()).collect();
        let mad = median(&mut dev);
        let (lo, hi) = offsets
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        m.pts.push([p.x, p.y]);
        m.spread.push(1.4826 * mad);
        m.range.push(hi - lo);
        m.count.push(offsets.len());
    }
    m
}

fn pairs(c: &[DVec2]) -> Vec<[f64; 2]> {
    c.iter().map(|p| [p.x, p.y]).collect()
}

/// The profile of `mesh` in `frame` (see the module docs for the method). Units: mm and
/// degrees. Errors on an empty mesh, an invalid frame or parameters, or when no section
/// meets the mesh; never panics on degenerate geometry.
pub fn extract_profile(
    mesh: &Mesh,
    frame: &Frame,
    params: &ProfileParams,
) -> Result<Profile, ProfileError> {
    if mesh.triangles.is_empty() || mesh.positions.is_empty() {
        return Err(ProfileError::EmptyMesh);
    }
    if !(params.angles >= 1 && params.angles <= 36_000) {
        return Err(ProfileError::InvalidParams(
            "angles must be in 1..=36000".into(),
        ));
    }
    if !(params.step_mm.is_finite() && params.step_mm > 0.0) {
        return Err(ProfileError::InvalidParams(
            "step_mm must be positive".into(),
        ));
    }
    if !(params.min_fraction.is_finite() && params.min_fraction <= 1.0) {
        return Err(ProfileError::InvalidParams(
            "min_fraction must be at most 1".into(),
        ));
    }
    if !(params.lip_tol_mm.is_finite() && params.lip_tol_mm > 0.0) {
        return Err(ProfileError::InvalidParams(
            "lip_tol_mm must be positive".into(),
        ));
    }
    if !frame.origin.is_finite() {
        return Err(ProfileError::InvalidFrame("origin is not finite".into()));
    }
    let axis = frame
        .axis
        .try_normalize()
        .ok_or_else(|| ProfileError::InvalidFrame("axis has no direction".into()))?;
    let x = (frame.x - axis * frame.x.dot(axis))
        .try_normalize()
        .ok_or_else(|| ProfileError::InvalidFrame("x is parallel to the axis".into()))?;
    let frame = Frame {
        origin: frame.origin,
        axis,
        x,
    };
    let y = frame.y();
    let o = frame.origin;

    // 1. angular coverage from the vertices used by triangles
    let n = mesh.positions.len();
    let mut used = vec![false; n];
    for t in &mesh.triangles {
        for &v in t {
            if let Some(u) = used.get_mut(v as usize) {
                *u = true;
            }
        }
    }
    let cyl: Vec<(f64, f64)> = mesh
        .positions
        .par_iter()
        .zip(used.par_iter())
        .filter(|(p, u)| **u && p.is_finite())
        .map(|(p, _)| {
            let d = *p - o;
            let (a, b) = (d.dot(x), d.dot(y));
            (b.atan2(a).to_degrees().rem_euclid(360.0), d.dot(axis))
        })
        .collect();
    if cyl.is_empty() {
        return Err(ProfileError::EmptyMesh);
    }
    let (start, end, gap) =
        angular_range(cyl.iter().map(|c| c.0).collect()).ok_or(ProfileError::EmptyMesh)?;
    let complete = gap < params.full_gap_deg;
    let (start, end) = if complete { (0.0, 360.0) } else { (start, end) };
    let coverage = end - start;
    let zmax = cyl.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
    let top_angle_deg = extent(
        cyl.iter()
            .filter(|c| c.1 >= zmax - params.rim_band_mm)
            .map(|c| c.0)
            .collect(),
        params.full_gap_deg,
    );

    // 2. section angles
    let angles: Vec<f64> = if complete {
        (0..params.angles)
            .map(|k| 360.0 * k as f64 / params.angles as f64)
            .collect()
    } else {
        let k = ((params.angles as f64 * coverage / 360.0).round() as usize).max(3);
        (0..k)
            .map(|i| start + coverage * (0.05 + 0.9 * (i as f64 + 0.5) / k as f64))
            .collect()
    };
    let dirs: Vec<DVec3> = angles
        .iter()
        .map(|a| {
            let (s, c) = a.to_radians().sin_cos();
            x * c + y * s
        })
        .collect();
    let planes: Vec<Plane> = dirs
        .iter()
        .map(|u| Plane {
            point: o,
            normal: u.cross(axis),
        })
        .collect();
    let index = SectionIndex::new(mesh);
    let sections = index.sections_about_axis(o, axis, &planes);

    // 3. walls per angle
    let walls: Vec<Option<Walls>> = sections
        .par_iter()
        .zip(dirs.par_iter())
        .map(|(sec, u)| {
            let mut curves = Vec::new();
            for pl in &sec.polylines {
                let pts: Vec<DVec2> = pl
                    .points
                    .iter()
                    .map(|p| {
                        let d = *p - o;
                        DVec2::new(d.dot(*u), d.dot(axis))
                    })
                    .collect();
                curves.extend(clip_half(&pts, pl.closed));
            }
            split_walls(curves, params.lip_tol_mm)
        })
        .collect();

    // 4. median
    let mut kept_angles = Vec::new();
    let mut outers = Vec::new();
    let mut inners = Vec::new();
    let mut outer_ends = Vec::new();
    let mut inner_ends = Vec::new();
    let mut lips = Vec::new();
    let mut per_angle = Vec::new();
    let mut flat_tops = 0usize;
    let mut flat_bottoms = 0usize;
    let mut bottoms: Vec<f64> = Vec::new();
    for (a, w) in angles.iter().zip(walls) {
        let Some((outer, inner, lip, closed, flat, bflat, zlow)) = w else {
            continue;
        };
        flat_tops += usize::from(flat);
        flat_bottoms += usize::from(bflat);
        bottoms.push(zlow);
        let mut from_lip: Vec<DVec2> = outer.clone();
        from_lip.reverse();
        outers.push(resample(&from_lip, params.step_mm));
        outer_ends.push(*outer.first().unwrap_or(&lip));
        inners.push(resample(&inner, params.step_mm));
        inner_ends.push(*inner.last().unwrap_or(&lip));
        lips.push(lip);
        kept_angles.push(a.rem_euclid(360.0));
        if params.keep_sections {
            per_angle.push(AngleSection {
                angle_deg: a.rem_euclid(360.0),
                outer: pairs(&outer),
                inner: pairs(&inner),
                lip: [lip.x, lip.y],
                closed,
                flat_top: flat,
            });
        }
    }
    if lips.is_empty() {
        return Err(ProfileError::NoSection);
    }
    let min_count = ((params.min_fraction * lips.len() as f64).ceil() as usize).max(1);
    let mo = median_curve(&outers, &outer_ends, min_count, params.step_mm);
    let mi = median_curve(&inners, &inner_ends, min_count, params.step_mm);
    let mut lr: Vec<f64> = lips.iter().map(|p| p.x).collect();
    let mut lz: Vec<f64> = lips.iter().map(|p| p.y).collect();
    let lip = [median(&mut lr), median(&mut lz)];
    let lip_z_range_mm = [lz[0], lz[lz.len() - 1]];

    let mut outer = mo.pts;
    let mut outer_spread = mo.spread;
    let mut outer_range = mo.range;
    let mut outer_count = mo.count;
    outer.reverse();
    outer_spread.reverse();
    outer_range.reverse();
    outer_count.reverse();
    Ok(Profile {
        frame,
        outer,
        inner: mi.pts,
        outer_spread_mm: outer_spread,
        inner_spread_mm: mi.spread,
        outer_range_mm: outer_range,
        inner_range_mm: mi.range,
        outer_count,
        inner_count: mi.count,
        lip,
        lip_z_range_mm,
        flat_top_fraction: flat_tops as f64 / lips.len() as f64,
        flat_bottom_fraction: flat_bottoms as f64 / lips.len() as f64,
        bottom_z_range_mm: bottoms
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |r, z| {
                [r[0].min(*z), r[1].max(*z)]
            }),
        angles_deg: kept_angles,
        complete,
        angular_range_deg: [start, end],
        coverage_deg: coverage,
        top_angle_deg,
        step_mm: params.step_mm,
        sections: per_angle,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angular_range_wraps() {
        let (s, e, g) = angular_range(vec![350.0, 355.0, 5.0, 10.0]).unwrap();
        assert_eq!((s, e), (350.0, 370.0));
        assert!((g - 340.0).abs() < 1e-12);
        let (s, e, _) = angular_range(vec![30.0, 100.0, 60.0]).unwrap();
        assert_eq!((s, e), (30.0, 100.0));
        assert!(angular_range(vec![]).is_none());
    }

    #[test]
    fn clip_cuts_at_axis() {
        let pts = vec![
            DVec2::new(-1.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(1.0, 2.0),
            DVec2::new(-1.0, 2.0),
        ];
        let c = clip_half(&pts, true);
        assert_eq!(c.len(), 1);
        let (c, closed) = &c[0];
        assert!(!closed);
        assert_eq!(c.first(), Some(&DVec2::new(0.0, 0.0)));
        assert_eq!(c.last(), Some(&DVec2::new(0.0, 2.0)));
        assert_eq!(c.len(), 4);
    }

    #[test]
    fn walls_of_a_cup_section() {
        // axis → out along the base → up the outer wall → lip → down inside → floor at axis
        let c = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 10.0),
            DVec2::new(9.0, 10.5),
            DVec2::new(8.0, 10.0),
            DVec2::new(8.0, 2.0),
            DVec2::new(0.0, 2.0),
        ];
        let mut rev = c.clone();
        rev.reverse();
        let (o, i, lip, closed, _, _, _) = split_walls(vec![(rev, false)], 0.1).unwrap();
        assert!(!closed);
        assert_eq!(lip, DVec2::new(9.0, 10.5));
        assert_eq!(o.first(), Some(&DVec2::ZERO));
        assert_eq!(i.last(), Some(&DVec2::new(0.0, 2.0)));
        let r = resample(&o, 0.5);
        assert_eq!(r.len(), 1 + (length(&o) / 0.5).floor() as usize);
    }

    #[test]
    fn errors_not_panics() {
        let f = Frame::new(DVec3::ZERO, DVec3::Z).unwrap();
        let p = ProfileParams::default();
        assert_eq!(
            extract_profile(&Mesh::default(), &f, &p),
            Err(ProfileError::EmptyMesh)
        );
        let m = crate::synth::cylinder(10.0, 5.0, 16, 2, true);
        let bad = Frame {
            origin: DVec3::ZERO,
            axis: DVec3::ZERO,
            x: DVec3::X,
        };
        assert!(matches!(
            extract_profile(&m, &bad, &p),
            Err(ProfileError::InvalidFrame(_))
        ));
        let far = Frame::new(DVec3::new(1e3, 0.0, 0.0), DVec3::Z).unwrap();
        let _ = extract_profile(&m, &far, &p);
    }
}
