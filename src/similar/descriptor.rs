//! Profile descriptors: the outer wall as functions of arc length from the rim.
//!
//! # What
//! After Karasik & Smilansky (2011), a profile is described by three functions of the arc
//! length s along the outer wall, measured from the lip down to the base centre (or to the
//! lowest preserved point of a sherd):
//! - the radius r(s), the distance from the rotation axis;
//! - the tangent angle θ(s), the direction the wall runs in, in radians: 0 where it runs
//!   straight down, positive where it runs outwards (away from the axis) while going down,
//!   −π/2 along a flat base towards the axis; continuous (unwrapped) along the wall;
//! - the curvature κ(s) = dθ/ds.
//!
//! They are sampled at equal steps of arc length, in a scale-normalised unit: one unit is the
//! rim radius when the profile's axis and rim are known (so a vessel and a drawing of it at
//! any scale give the same functions), otherwise the outer wall's own length. The unit's
//! length in millimetres is kept when the profile has an absolute scale, so that sizes can be
//! compared in mm too ([`Descriptor::unit_mm`]); the comparison in mm resamples these
//! functions (see [`super::distance`]).
//!
//! # Method
//! 1. The outer wall is walked from the lip down and resampled at `step / 4` of arc length.
//! 2. The points are smoothed with a Gaussian of σ = `smoothing` along the wall (the ends are
//!    reflected through the end point, so the lip stays in place and keeps its tangent): κ is
//!    a second derivative, and scan noise or a draughtsman's tremor would dominate it. The
//!    default σ (0.04 rim radii, 2 mm on a 10 cm rim) follows the 1–2 mm that Karasik &
//!    Smilansky recommend.
//! 3. θ is taken from central differences of the smoothed points, unwrapped; r and θ are kept
//!    every fourth point (at `step`); κ is the central difference of θ at `step`.
//! 4. The radius as a function of depth below the lip (the largest radius of the outer wall
//!    at each depth), at the same step, for the diameter distance of CeraMatch.
//! 5. Proportion indices from the same profile ([`Proportions`]).
//!
//! A drawn sherd's section is split at its lowest point (and a rimless one at its top), so the
//! outer wall may end with part of the break face; it is cut off (see `trim_break_end`).
//! Measured profiles have their walls separated from the breaks already.
//!
//! A profile without a rim radius (no axis or no rim) is smoothed with σ = `smoothing` / 2 of
//! its wall length, as if its rim radius were half of it (a typical ratio).
//!
//! Outer walls longer than `max_length` units are cut there (a very tall find would otherwise
//! dominate memory; the upper part, which carries the rim, is what types are told by).

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::{ProfileShape, SimilarError};

/// Version of the descriptor's definition and binary layout (stored with each descriptor).
pub const DESCRIPTOR_VERSION: u32 = 1;

/// Parameters of [`describe`], in scale units (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DescriptorParams {
    /// Sampling step along the outer wall (units).
    pub step: f64,
    /// Standard deviation of the Gaussian smoothing along the wall (units).
    pub smoothing: f64,
    /// Longest outer wall described (units).
    pub max_length: f64,
}

impl Default for DescriptorParams {
    fn default() -> Self {
        DescriptorParams {
            step: 1.0 / 32.0,
            smoothing: 0.04,
            max_length: 12.0,
        }
    }
}

/// What one scale unit of a descriptor is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnitKind {
    /// The rim radius (axis and rim known).
    RimRadius,
    /// The length of the described outer wall (no axis, or no rim).
    OuterLength,
}

/// Proportion indices of a profile (ratios, no unit); `None` where the profile does not show
/// the parts they need (a sherd, a drawing without axis).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Proportions {
    /// Height / rim diameter.
    pub height_to_rim: Option<f64>,
    /// Maximum diameter / rim diameter.
    pub max_to_rim: Option<f64>,
    /// Height of the maximum diameter / height.
    pub max_height_fraction: Option<f64>,
    /// Smallest diameter between the maximum diameter and the lip (the neck) / maximum
    /// diameter (1 when the vessel widens up to the lip).
    pub neck_to_max: Option<f64>,
    /// Median wall thickness / rim diameter.
    pub thickness_to_rim: Option<f64>,
}

/// The description of one profile (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Descriptor {
    pub params: DescriptorParams,
    pub unit_kind: UnitKind,
    /// One unit in the profile's own coordinates (mm for a scan).
    pub unit: f64,
    /// One unit in millimetres, when the profile has an absolute scale.
    pub unit_mm: Option<f64>,
    /// r is measured from the true axis.
    pub axis_known: bool,
    /// The first sample is the lip.
    pub rim: bool,
    /// The outer wall reaches the axis at the bottom (a complete profile).
    pub base_complete: bool,
    /// Length of the described outer wall (units).
    pub length: f64,
    /// r(s) / unit at s = i · step.
    pub r: Vec<f32>,
    /// θ(s) (radians).
    pub theta: Vec<f32>,
    /// κ(s) · unit.
    pub kappa: Vec<f32>,
    /// Largest radius / unit at depth i · step below the lip.
    pub depth_r: Vec<f32>,
    pub proportions: Proportions,
}

impl Descriptor {
    /// Number of samples along the wall.
    pub fn len(&self) -> usize {
        self.r.len()
    }

    /// The descriptor has no samples (never true for one made by [`describe`]).
    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }

    /// Arc length from the first sample (the lip) of sample `i`, in mm when the scale is
    /// known, else in units.
    pub fn s_of(&self, i: usize) -> f64 {
        i as f64 * self.params.step * self.unit_mm.unwrap_or(1.0)
    }
}

/// Describe a profile.
pub fn describe(
    shape: &ProfileShape,
    params: &DescriptorParams,
) -> Result<Descriptor, SimilarError> {
    check_params(params)?;
    let mut curve = outer_curve(shape)?;
    if shape.drawn
        && let Some(t) = wall_thickness(shape, &curve)
    {
        if !shape.base_complete {
            trim_break_end(&mut curve, t);
        }
        if !shape.rim {
            curve.reverse();
            trim_break_end(&mut curve, t);
            curve.reverse();
        }
    }
    let total = polyline_length(&curve);
    if total <= 0.0 {
        return Err(SimilarError::Profile("the outer wall has no length".into()));
    }
    let lip_r = curve[0].x;
    let extent = bbox_diagonal(&curve);
    let (unit_kind, unit) = if shape.axis_known && shape.rim && lip_r > 1e-3 * extent {
        (UnitKind::RimRadius, lip_r)
    } else {
        (UnitKind::OuterLength, total)
    };
    let unit_mm = shape
        .mm_per_unit
        .filter(|m| m.is_finite() && *m > 0.0)
        .map(|m| m * unit);
    let length_units = (total / unit).min(params.max_length);
    let fine = params.step / 4.0;
    let m = (length_units / fine).floor() as usize;
    if m < 8 {
        return Err(SimilarError::Profile(format!(
            "the outer wall is too short to describe ({:.3} units at a step of {})",
            length_units, params.step
        )));
    }
    // Resample in profile units at the fine step, then smooth.
    let pts: Vec<DVec2> = resample(&curve, fine * unit, m + 1);
    // Without a rim radius, smooth as if the rim radius were half the wall length (a typical
    // ratio), so that a drawing without axis is smoothed about as its scanned twin.
    let smoothing = match unit_kind {
        UnitKind::RimRadius => params.smoothing,
        UnitKind::OuterLength => 0.5 * params.smoothing,
    };
    let sigma_samples = smoothing / fine;
    let smooth = gaussian_smooth_reflect(&pts, sigma_samples);
    // Tangent angle at every fine sample.
    let n_f = smooth.len();
    let mut theta_f = Vec::with_capacity(n_f);
    for i in 0..n_f {
        let (a, b) = if i == 0 {
            (smooth[0], smooth[1])
        } else if i + 1 == n_f {
            (smooth[n_f - 2], smooth[n_f - 1])
        } else {
            (smooth[i - 1], smooth[i + 1])
        };
        let d = b - a;
        theta_f.push(d.x.atan2(-d.y));
    }
    unwrap_angles(&mut theta_f);
    let mut r = Vec::new();
    let mut theta = Vec::new();
    let mut i = 0;
    while i < n_f {
        r.push((smooth[i].x.max(0.0) / unit) as f32);
        theta.push(theta_f[i] as f32);
        i += 4;
    }
    let kappa = curvature_of(&theta, params.step);
    let depth_r = depth_profile(&curve, unit, params.step, length_units);
    let proportions = proportions(shape, &curve);
    Ok(Descriptor {
        params: *params,
        unit_kind,
        unit,
        unit_mm,
        axis_known: shape.axis_known,
        rim: shape.rim,
        base_complete: shape.base_complete && total / unit <= params.max_length,
        length: length_units,
        r,
        theta,
        kappa,
        depth_r,
        proportions,
    })
}

fn check_params(p: &DescriptorParams) -> Result<(), SimilarError> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !ok(p.step) || p.step > 0.5 {
        return Err(SimilarError::Params(format!(
            "descriptor step {} must be in (0, 0.5] units",
            p.step
        )));
    }
    if !ok(p.smoothing) || p.smoothing > 1.0 {
        return Err(SimilarError::Params(format!(
            "descriptor smoothing {} must be in (0, 1] units",
            p.smoothing
        )));
    }
    if !ok(p.max_length) || p.max_length < 4.0 * p.step {
        return Err(SimilarError::Params(format!(
            "descriptor max_length {} must be at least 4 steps",
            p.max_length
        )));
    }
    Ok(())
}

/// Central-difference derivative of θ at `step` (one-sided at the ends).
pub(crate) fn curvature_of(theta: &[f32], step: f64) -> Vec<f32> {
    let n = theta.len();
    (0..n)
        .map(|i| {
            if n < 2 {
                return 0.0;
            }
            let (a, b, span) = if i == 0 {
                (theta[0], theta[1], 1.0)
            } else if i + 1 == n {
                (theta[n - 2], theta[n - 1], 1.0)
            } else {
                (theta[i - 1], theta[i + 1], 2.0)
            };
            ((b - a) as f64 / (span * step)) as f32
        })
        .collect()
}

/// The outer wall from the lip down, finite points without repeats.
fn outer_curve(shape: &ProfileShape) -> Result<Vec<DVec2>, SimilarError> {
    let mut out: Vec<DVec2> = Vec::with_capacity(shape.outer.len());
    for p in shape.outer.iter().rev() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(SimilarError::Profile(
                "the outer wall has a non-finite point".into(),
            ));
        }
        let q = DVec2::new(p[0], p[1]);
        if out.last().is_none_or(|l| l.distance(q) > 1e-12) {
            out.push(q);
        }
    }
    if out.len() < 2 {
        return Err(SimilarError::Profile(format!(
            "the outer wall has {} distinct point(s)",
            out.len()
        )));
    }
    Ok(out)
}

/// Median distance of the inner wall's points from the outer wall (None without inner wall).
fn wall_thickness(shape: &ProfileShape, curve: &[DVec2]) -> Option<f64> {
    let mut t: Vec<f64> = shape
        .inner
        .iter()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .map(|q| distance_to_polyline(DVec2::new(q[0], q[1]), curve))
        .filter(|d| *d > 0.0)
        .collect();
    if t.len() < 3 {
        return None;
    }
    t.sort_by(f64::total_cmp);
    Some(t[t.len() / 2])
}

/// The point at arc length `s` along `line` (clamped).
fn point_at(line: &[DVec2], s: f64) -> DVec2 {
    let mut acc = 0.0;
    for w in line.windows(2) {
        let l = w[0].distance(w[1]);
        if acc + l >= s {
            let t = if l > 0.0 { (s - acc) / l } else { 0.0 };
            return w[0].lerp(w[1], t.clamp(0.0, 1.0));
        }
        acc += l;
    }
    line[line.len() - 1]
}

/// Remove a break face from the end of the outer wall of a sherd drawing: where the outline
/// was split at the lowest point of the break, the outer wall may end with (part of) the
/// break, which runs across the wall. The wall's line is extended from above the break (from
/// 2.8 to 1.5 wall thicknesses before the end); where the outline leaves it for good (by more
/// than 15 % of the thickness up to the end), it is cut, at the last point still on it.
fn trim_break_end(curve: &mut Vec<DVec2>, t: f64) {
    let total = polyline_length(curve);
    if t <= 0.0 || total < 3.0 * t {
        return;
    }
    let a = point_at(curve, total - 2.8 * t);
    let b = point_at(curve, total - 1.5 * t);
    if (b - a).length() <= 0.0 {
        return;
    }
    let w = (b - a).normalize();
    let nrm = DVec2::new(-w.y, w.x);
    let step = t / 20.0;
    let samples: Vec<(f64, f64)> = (0..=30)
        .map(|k| {
            let sk = (total - 1.5 * t + k as f64 * step).min(total);
            (sk, (point_at(curve, sk) - b).dot(nrm).abs())
        })
        .collect();
    // The first sample from which the outline stays off the wall's line.
    let mut leave = None;
    for k in (0..samples.len()).rev() {
        if samples[k].1 > 0.15 * t {
            leave = Some(k);
        } else {
            break;
        }
    }
    let Some(k) = leave else {
        return;
    };
    if k == 0 {
        return;
    }
    // Back to the last sample still on the line.
    let cut = samples[..k]
        .iter()
        .rev()
        .find(|q| q.1 <= 0.05 * t)
        .map_or(samples[k - 1].0, |q| q.0);
    if cut >= total - 1e-9 {
        return;
    }
    let end = point_at(curve, cut);
    let mut acc = 0.0;
    let mut keep = 1;
    for k in 1..curve.len() {
        acc += curve[k - 1].distance(curve[k]);
        if acc >= cut {
            break;
        }
        keep = k + 1;
    }
    curve.truncate(keep);
    if curve.last().is_none_or(|l| l.distance(end) > 1e-12) {
        curve.push(end);
    }
}

fn polyline_length(p: &[DVec2]) -> f64 {
    p.windows(2).map(|w| w[0].distance(w[1])).sum()
}

fn bbox_diagonal(p: &[DVec2]) -> f64 {
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for q in p {
        lo = lo.min(*q);
        hi = hi.max(*q);
    }
    (hi - lo).length()
}

/// `count` points at arc lengths 0, step, 2·step, … along `line` (clamped to its end).
fn resample(line: &[DVec2], step: f64, count: usize) -> Vec<DVec2> {
    let mut out = Vec::with_capacity(count);
    let mut seg = 0usize;
    let mut seg_start = 0.0;
    let mut seg_len = line[1].distance(line[0]);
    for k in 0..count {
        let s = k as f64 * step;
        while s > seg_start + seg_len && seg + 2 < line.len() {
            seg_start += seg_len;
            seg += 1;
            seg_len = line[seg + 1].distance(line[seg]);
        }
        let t = if seg_len > 0.0 {
            ((s - seg_start) / seg_len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(line[seg].lerp(line[seg + 1], t));
    }
    out
}

/// Gaussian smoothing of a polyline's points (σ in samples), the ends reflected through the
/// end points (p(−k) = 2p(0) − p(k)), which keeps the end points and their tangents.
fn gaussian_smooth_reflect(p: &[DVec2], sigma: f64) -> Vec<DVec2> {
    let n = p.len();
    if sigma < 0.3 || n < 3 {
        return p.to_vec();
    }
    let half = (3.0 * sigma).ceil() as i64;
    let w: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let wsum: f64 = w.iter().sum();
    let at = |k: i64| -> DVec2 {
        let last = n as i64 - 1;
        if k < 0 {
            let m = (-k).min(last) as usize;
            2.0 * p[0] - p[m]
        } else if k > last {
            let m = (2 * last - k).max(0) as usize;
            2.0 * p[n - 1] - p[m]
        } else {
            p[k as usize]
        }
    };
    (0..n as i64)
        .map(|i| {
            let mut acc = DVec2::ZERO;
            for (j, wk) in w.iter().enumerate() {
                acc += *wk * at(i + j as i64 - half);
            }
            acc / wsum
        })
        .collect()
}

fn unwrap_angles(a: &mut [f64]) {
    use std::f64::consts::{PI, TAU};
    for i in 1..a.len() {
        let mut d = a[i] - a[i - 1];
        while d > PI {
            d -= TAU;
        }
        while d < -PI {
            d += TAU;
        }
        a[i] = a[i - 1] + d;
    }
}

/// Largest radius of the outer wall at each depth below the lip (units), from the lip down to
/// the described length's depth.
fn depth_profile(curve: &[DVec2], unit: f64, step: f64, length_units: f64) -> Vec<f32> {
    let z_lip = curve[0].y;
    // Only the described part of the wall.
    let mut part = vec![curve[0]];
    let mut acc = 0.0;
    let cap = length_units * unit;
    for w in curve.windows(2) {
        let l = w[0].distance(w[1]);
        if acc + l >= cap {
            let t = if l > 0.0 { (cap - acc) / l } else { 0.0 };
            part.push(w[0].lerp(w[1], t.clamp(0.0, 1.0)));
            break;
        }
        acc += l;
        part.push(w[1]);
    }
    let max_depth = part.iter().map(|p| z_lip - p.y).fold(0.0, f64::max);
    let n = (max_depth / (step * unit)).floor() as usize + 1;
    let mut best = vec![f64::NEG_INFINITY; n];
    let h = step * unit;
    for w in part.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (da, db) = (z_lip - a.y, z_lip - b.y);
        let (lo, hi) = (da.min(db), da.max(db));
        let k0 = (lo / h).ceil().max(0.0) as usize;
        let k1 = ((hi / h).floor() as usize).min(n.saturating_sub(1));
        for (k, slot) in best.iter_mut().enumerate().take(k1 + 1).skip(k0) {
            let d = k as f64 * h;
            let r = if (db - da).abs() < 1e-12 {
                a.x.max(b.x)
            } else {
                let t = (d - da) / (db - da);
                a.x + (b.x - a.x) * t
            };
            if r > *slot {
                *slot = r;
            }
        }
        if (db - da).abs() < 1e-12 {
            let k = (da / h).round() as usize;
            if k < n && (k as f64 * h - da).abs() < 1e-9 {
                best[k] = best[k].max(a.x.max(b.x));
            }
        }
    }
    // Depths no segment crossed (cannot happen inside the range, but guard) take the previous.
    let mut last = curve[0].x;
    best.iter()
        .map(|&r| {
            if r.is_finite() {
                last = r;
            }
            (last.max(0.0) / unit) as f32
        })
        .collect()
}

fn proportions(shape: &ProfileShape, curve: &[DVec2]) -> Proportions {
    let mut p = Proportions::default();
    if !shape.axis_known || !shape.rim {
        return p;
    }
    let lip = curve[0];
    let d_rim = 2.0 * lip.x;
    if d_rim <= 0.0 {
        return p;
    }
    let z_min = curve.iter().map(|q| q.y).fold(f64::INFINITY, f64::min);
    let (imax, dmax) = curve
        .iter()
        .enumerate()
        .map(|(i, q)| (i, 2.0 * q.x))
        .fold((0, f64::NEG_INFINITY), |b, c| if c.1 > b.1 { c } else { b });
    p.max_to_rim = Some(dmax / d_rim);
    // The neck: the narrowest point between the lip and the maximum (curve runs lip → base).
    let neck = curve[..=imax]
        .iter()
        .map(|q| 2.0 * q.x)
        .fold(f64::INFINITY, f64::min);
    if dmax > 0.0 {
        p.neck_to_max = Some((neck / dmax).min(1.0));
    }
    if shape.base_complete {
        let h = lip.y - z_min;
        if h > 0.0 {
            p.height_to_rim = Some(h / d_rim);
            p.max_height_fraction = Some(((curve[imax].y - z_min) / h).clamp(0.0, 1.0));
        }
    }
    if shape.inner.len() >= 2 {
        let mut t: Vec<f64> = shape
            .inner
            .iter()
            .filter(|q| q[0].is_finite() && q[1].is_finite())
            .map(|q| distance_to_polyline(DVec2::new(q[0], q[1]), curve))
            .collect();
        if !t.is_empty() {
            t.sort_by(f64::total_cmp);
            p.thickness_to_rim = Some(t[t.len() / 2] / d_rim);
        }
    }
    p
}

fn distance_to_polyline(q: DVec2, line: &[DVec2]) -> f64 {
    line.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let l2 = ab.length_squared();
            let t = if l2 > 0.0 {
                ((q - a).dot(ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            q.distance(a + ab * t)
        })
        .fold(f64::INFINITY, f64::min)
}

// ---- binary form -------------------------------------------------------------------------

const MAGIC: &[u8; 4] = b"SHPD";

impl Descriptor {
    /// The descriptor as bytes (little endian; layout versioned by [`DESCRIPTOR_VERSION`]).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(96 + 16 * self.r.len() + 4 * self.depth_r.len());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&DESCRIPTOR_VERSION.to_le_bytes());
        let flags: u32 = u32::from(self.axis_known)
            | u32::from(self.rim) << 1
            | u32::from(self.base_complete) << 2
            | u32::from(self.unit_kind == UnitKind::OuterLength) << 3;
        b.extend_from_slice(&flags.to_le_bytes());
        for v in [
            self.params.step,
            self.params.smoothing,
            self.params.max_length,
            self.unit,
            self.unit_mm.unwrap_or(f64::NAN),
            self.length,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let pr = &self.proportions;
        for v in [
            pr.height_to_rim,
            pr.max_to_rim,
            pr.max_height_fraction,
            pr.neck_to_max,
            pr.thickness_to_rim,
        ] {
            b.extend_from_slice(&v.unwrap_or(f64::NAN).to_le_bytes());
        }
        b.extend_from_slice(&(self.r.len() as u32).to_le_bytes());
        b.extend_from_slice(&(self.depth_r.len() as u32).to_le_bytes());
        for a in [&self.r, &self.theta, &self.depth_r] {
            for v in a.iter() {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b
    }

    /// Read a descriptor written by [`Descriptor::to_bytes`].
    pub fn from_bytes(b: &[u8]) -> Result<Descriptor, SimilarError> {
        let bad = |what: &str| SimilarError::Corrupt(what.to_string());
        let mut cur = Reader { b, at: 0 };
        if cur.take(4).ok_or_else(|| bad("truncated header"))? != MAGIC {
            return Err(bad("not a profile descriptor"));
        }
        let version = cur.u32().ok_or_else(|| bad("truncated header"))?;
        if version != DESCRIPTOR_VERSION {
            return Err(SimilarError::Corrupt(format!(
                "descriptor version {version}, this sherd reads version {DESCRIPTOR_VERSION}"
            )));
        }
        let flags = cur.u32().ok_or_else(|| bad("truncated header"))?;
        let mut f = [0.0f64; 11];
        for v in &mut f {
            *v = cur.f64().ok_or_else(|| bad("truncated header"))?;
        }
        let n = cur.u32().ok_or_else(|| bad("truncated header"))? as usize;
        let nd = cur.u32().ok_or_else(|| bad("truncated header"))? as usize;
        if b.len() != cur.at + 4 * (2 * n + nd) {
            return Err(bad("length does not match its sample counts"));
        }
        let mut read = |k: usize| -> Vec<f32> { (0..k).filter_map(|_| cur.f32()).collect() };
        let r = read(n);
        let theta = read(n);
        let depth_r = read(nd);
        let opt = |v: f64| v.is_finite().then_some(v);
        let params = DescriptorParams {
            step: f[0],
            smoothing: f[1],
            max_length: f[2],
        };
        if !(params.step.is_finite() && params.step > 0.0) || n < 2 {
            return Err(bad("invalid step or sample count"));
        }
        let kappa = curvature_of(&theta, params.step);
        Ok(Descriptor {
            params,
            unit_kind: if flags & 8 != 0 {
                UnitKind::OuterLength
            } else {
                UnitKind::RimRadius
            },
            unit: f[3],
            unit_mm: opt(f[4]),
            axis_known: flags & 1 != 0,
            rim: flags & 2 != 0,
            base_complete: flags & 4 != 0,
            length: f[5],
            r,
            theta,
            kappa,
            depth_r,
            proportions: Proportions {
                height_to_rim: opt(f[6]),
                max_to_rim: opt(f[7]),
                max_height_fraction: opt(f[8]),
                neck_to_max: opt(f[9]),
                thickness_to_rim: opt(f[10]),
            },
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, k: usize) -> Option<&[u8]> {
        let s = self.b.get(self.at..self.at + k)?;
        self.at += k;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .and_then(|s| s.try_into().ok())
            .map(u32::from_le_bytes)
    }
    fn f32(&mut self) -> Option<f32> {
        self.take(4)
            .and_then(|s| s.try_into().ok())
            .map(f32::from_le_bytes)
    }
    fn f64(&mut self) -> Option<f64> {
        self.take(8)
            .and_then(|s| s.try_into().ok())
            .map(f64::from_le_bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// A hemispherical bowl's outer wall: a quarter circle of radius `r` from the base centre
    /// (0, 0) up to the lip (r, r).
    fn hemisphere(r: f64, n: usize) -> ProfileShape {
        let outer = (0..=n)
            .map(|i| {
                let a = -FRAC_PI_2 + FRAC_PI_2 * i as f64 / n as f64;
                [r * a.cos(), r + r * a.sin()]
            })
            .collect();
        ProfileShape {
            outer,
            inner: vec![],
            mm_per_unit: Some(1.0),
            axis_known: true,
            rim: true,
            base_complete: true,
            drawn: false,
        }
    }

    #[test]
    fn hemisphere_functions_are_analytic() {
        let d = describe(&hemisphere(60.0, 400), &DescriptorParams::default()).unwrap();
        assert_eq!(d.unit_kind, UnitKind::RimRadius);
        assert!((d.unit - 60.0).abs() < 1e-9);
        assert_eq!(d.unit_mm, Some(60.0));
        // Arc length π/2 rim radii.
        assert!((d.length - FRAC_PI_2).abs() < 1e-4, "{}", d.length);
        // Going down from the lip the wall runs straight down (θ = 0), turning inwards to
        // −π/2 at the base centre; on the circle θ(s) = −s (in rim radii), r(s) = cos s,
        // κ = −1 (the wall turns towards the axis).
        for i in 4..d.len() - 4 {
            let s = i as f64 * d.params.step;
            assert!((d.r[i] as f64 - s.cos()).abs() < 2e-3, "r at {s}");
            assert!(
                (d.theta[i] as f64 + s).abs() < 2e-3,
                "θ at {s}: {}",
                d.theta[i]
            );
            assert!(
                (d.kappa[i] as f64 + 1.0).abs() < 0.02,
                "κ at {s}: {}",
                d.kappa[i]
            );
        }
        // Depth profile: r(d) = sqrt(1 − d²) on the unit circle below the lip.
        for (k, &r) in d.depth_r.iter().enumerate() {
            let dd = k as f64 * d.params.step;
            if dd < 0.98 {
                assert!(
                    (r as f64 - (1.0 - dd * dd).sqrt()).abs() < 2e-3,
                    "depth {dd}"
                );
            }
        }
        let p = d.proportions;
        assert!((p.height_to_rim.unwrap() - 0.5).abs() < 1e-6);
        assert!((p.max_to_rim.unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn scale_and_rigid_motion_in_z_leave_the_normalised_descriptor_unchanged() {
        let p = DescriptorParams::default();
        let a = describe(&hemisphere(60.0, 400), &p).unwrap();
        let mut big = hemisphere(150.0, 400);
        for q in &mut big.outer {
            q[1] += 17.0;
        }
        big.mm_per_unit = Some(0.25); // drawn at 1:4 in mm … any scale
        let b = describe(&big, &p).unwrap();
        assert_eq!(a.len(), b.len());
        for i in 0..a.len() {
            assert!((a.r[i] - b.r[i]).abs() < 1e-5);
            assert!((a.theta[i] - b.theta[i]).abs() < 1e-5);
        }
        assert!((b.unit_mm.unwrap() - 37.5).abs() < 1e-9);
    }

    #[test]
    fn without_axis_the_unit_is_the_wall_length() {
        let mut s = hemisphere(60.0, 200);
        s.axis_known = false;
        let d = describe(&s, &DescriptorParams::default()).unwrap();
        assert_eq!(d.unit_kind, UnitKind::OuterLength);
        assert!((d.unit - 60.0 * FRAC_PI_2).abs() < 1e-3);
        assert!((d.length - 1.0).abs() < 1e-9);
        assert!(d.proportions.max_to_rim.is_none());
    }

    #[test]
    fn bytes_round_trip_and_corruption_is_reported() {
        let d = describe(&hemisphere(40.0, 100), &DescriptorParams::default()).unwrap();
        let b = d.to_bytes();
        let e = Descriptor::from_bytes(&b).unwrap();
        assert_eq!(e.r, d.r);
        assert_eq!(e.theta, d.theta);
        assert_eq!(e.kappa, d.kappa);
        assert_eq!(e.depth_r, d.depth_r);
        assert_eq!(e.proportions, d.proportions);
        assert_eq!(e.unit_mm, d.unit_mm);
        assert!(matches!(
            Descriptor::from_bytes(&b[..b.len() - 3]),
            Err(SimilarError::Corrupt(_))
        ));
        assert!(Descriptor::from_bytes(b"nonsense").is_err());
    }

    #[test]
    fn degenerate_profiles_are_errors_not_panics() {
        let mut s = hemisphere(40.0, 10);
        s.outer = vec![[1.0, 1.0]];
        assert!(describe(&s, &DescriptorParams::default()).is_err());
        s.outer = vec![[1.0, 1.0], [f64::NAN, 2.0]];
        assert!(describe(&s, &DescriptorParams::default()).is_err());
        s.outer = vec![[1.0, 1.0], [1.0, 1.0 + 1e-6]];
        assert!(describe(&s, &DescriptorParams::default()).is_err());
        let bad = DescriptorParams {
            step: 0.0,
            ..DescriptorParams::default()
        };
        assert!(describe(&hemisphere(40.0, 10), &bad).is_err());
    }

    #[test]
    fn a_break_face_at_the_end_of_a_sherd_drawing_is_cut_off() {
        // A cylinder wall r = 50 from z = 60 (lip) down to z = 20, then the break running
        // inwards across the 6 mm wall; the inner wall at r = 44.
        let mut outer = vec![[44.0, 20.0], [47.0, 20.0]];
        outer.extend((0..=40).map(|i| [50.0, 20.0 + i as f64]));
        let inner: Vec<[f64; 2]> = (0..=40).rev().map(|i| [44.0, 20.0 + i as f64]).collect();
        let s = ProfileShape {
            outer,
            inner,
            mm_per_unit: Some(1.0),
            axis_known: true,
            rim: true,
            base_complete: false,
            drawn: true,
        };
        let d = describe(&s, &DescriptorParams::default()).unwrap();
        // 40 mm of wall = 0.8 rim radii, straight down all the way.
        assert!((d.length - 0.8).abs() < 0.02, "{}", d.length);
        assert!(d.theta.iter().all(|t| t.abs() < 1e-3), "{:?}", d.theta);
    }

    #[test]
    fn smoothing_keeps_the_lip_and_a_straight_wall() {
        // A conical wall: straight line from the base centre to the base edge, then a cone.
        let s = ProfileShape {
            outer: vec![[0.0, 0.0], [30.0, 0.0], [60.0, 60.0]],
            inner: vec![],
            mm_per_unit: Some(1.0),
            axis_known: true,
            rim: true,
            base_complete: true,
            drawn: false,
        };
        let d = describe(&s, &DescriptorParams::default()).unwrap();
        assert!((d.r[0] - 1.0).abs() < 1e-6, "the lip keeps its radius");
        // The cone runs down and inwards at atan(30/60) from the vertical.
        let want = -(0.5f64).atan();
        assert!((d.theta[5] as f64 - want).abs() < 1e-4);
        // Along the flat base, θ = −π/2.
        let last = d.len() - 3;
        assert!((d.theta[last] as f64 + FRAC_PI_2).abs() < 1e-3);
        assert!(d.theta.iter().all(|t| (*t as f64).abs() <= PI));
    }
}
