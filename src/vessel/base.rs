//! The base plane and the up direction: the vessel frame.
//!
//! # Method
//!
//! [`orient`] fits the axis ([`super::axis::fit_axis`]), then
//!
//! 1. **Up (the sign of the axis).** For a find that covers the whole circumference (a
//!    complete vessel): the closed end is where the surface crosses the axis (floor and
//!    underside, points closer to the axis than a fifth of the largest radius); up points away
//!    from it. Without such points (an open tube, a whorl with a hole) and for sherds: a base
//!    sherd's flat region marks the bottom; otherwise the end where the find is wider is the
//!    mouth (area-weighted slope of the radius along the axis).
//! 2. **Base plane.** Perpendicular to the axis at the lowest support along up. The points
//!    within [`OrientParams::base_band_mm`] of the lowest vertex are fitted with
//!    `z = z₀ + k r²` (r the distance from the axis) by iteratively trimmed least squares
//!    (window ±4 residual σ), which gives the plane of a flat base or ring foot without the
//!    noise bias of the lowest vertex, and the lowest point of a round bottom on the axis.
//! 3. **Frame.** origin = axis ∩ base plane, z = up, x chosen by [`Frame::new`].
//!
//! Non-vessels (flag `not_a_vessel`) get the principal-axes direction from the axis fit and
//! the same sign and base rules. All lengths in mm.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::Frame;
use super::axis::{AxisFit, AxisParams, OrientError, OrientFlag, fit_axis};
use crate::mesh::Mesh;

/// Parameters of [`orient`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OrientParams {
    /// Parameters of the axis fit.
    pub axis: AxisParams,
    /// Height band (mm) above the lowest vertex searched for the support surface.
    pub base_band_mm: f64,
}

impl Default for OrientParams {
    fn default() -> Self {
        OrientParams {
            axis: AxisParams::default(),
            base_band_mm: 1.5,
        }
    }
}

/// Which cue decided the up direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpCue {
    /// The surface crosses the axis at the closed (base) end.
    ClosedEnd,
    /// The flat region of a base sherd is the bottom.
    BaseRegion,
    /// The wall of a sherd thins towards the mouth (radial thickness from the outer and inner
    /// wall, per 2 mm height bin, regressed over the height).
    Thinning,
    /// The find widens towards the mouth.
    Widening,
}

/// The orientation of a find.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Orientation {
    /// The vessel frame (z from base to mouth, z = 0 on the base plane).
    pub frame: Frame,
    /// The axis fit, its direction made to point up.
    pub axis: AxisFit,
    /// Where the axis meets the base plane (= `frame.origin`), scan coordinates, mm.
    pub base_point: DVec3,
    /// Height of the find above the base plane (mm).
    pub height_mm: f64,
    /// Residual RMS of the base-plane fit (mm; NaN when too few points).
    pub base_rms_mm: f64,
    /// Which cue gave the up direction.
    pub up_cue: UpCue,
    /// The axis fit's flags.
    pub flags: Vec<OrientFlag>,
}

/// Orient a find: axis, up direction, base plane and the vessel frame (see the module
/// documentation).
pub fn orient(mesh: &Mesh, params: &OrientParams) -> Result<Orientation, OrientError> {
    let mut fit = fit_axis(mesh, &params.axis)?;
    let pts: Vec<DVec3> = mesh
        .positions
        .iter()
        .copied()
        .filter(|p| p.is_finite())
        .collect();
    let (up, cue) = up_direction(&pts, mesh, &fit);
    fit.direction = up;
    let (t0, base_rms) = base_height(&pts, fit.point, up, params.base_band_mm);
    let base_point = fit.point + up * t0;
    let frame = Frame::new(base_point, up)
        .ok_or_else(|| OrientError::Degenerate("the axis has no direction".into()))?;
    let height_mm = pts
        .iter()
        .map(|p| (*p - base_point).dot(up))
        .fold(0.0f64, f64::max);
    Ok(Orientation {
        frame,
        base_point,
        height_mm,
        base_rms_mm: base_rms,
        up_cue: cue,
        flags: fit.flags.clone(),
        axis: fit,
    })
}

/// The up direction (±axis) and the cue that decided it.
fn up_direction(pts: &[DVec3], mesh: &Mesh, fit: &AxisFit) -> (DVec3, UpCue) {
    let c = fit.direction.normalize_or(DVec3::Z);
    let a = fit.point;
    let tr: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| {
            let d = *p - a;
            let t = d.dot(c);
            (t, (d - c * t).length())
        })
        .collect();
    let (tmin, tmax, rmax) = tr.iter().fold(
        (f64::INFINITY, f64::NEG_INFINITY, 0.0f64),
        |(lo, hi, rm), &(t, r)| (lo.min(t), hi.max(t), rm.max(r)),
    );
    let span = tmax - tmin;
    if span.is_nan() || span <= 0.0 {
        return (c, UpCue::Widening);
    }
    let complete = fit.coverage_deg >= 350.0;
    if complete {
        let core: Vec<f64> = tr
            .iter()
            .filter(|(_, r)| *r < 0.2 * rmax)
            .map(|(t, _)| *t)
            .collect();
        if core.len() >= 3 {
            let mean = core.iter().sum::<f64>() / core.len() as f64;
            let u = (mean - tmin) / span;
            if (u - 0.5).abs() > 0.1 {
                return (if u < 0.5 { c } else { -c }, UpCue::ClosedEnd);
            }
        }
    }
    if fit.flags.contains(&OrientFlag::BaseSherd) && !mesh.triangles.is_empty() {
        // the flat region (normals within 15° of the axis): its mean height vs the middle
        let nv = mesh.positions.len();
        let (mut sum, mut wsum) = (0.0, 0.0);
        for t in &mesh.triangles {
            if t.iter().any(|&i| i as usize >= nv) {
                continue;
            }
            let [p0, p1, p2] = t.map(|i| mesh.positions[i as usize]);
            let f = (p1 - p0).cross(p2 - p0);
            let ar = f.length();
            if !ar.is_finite() || ar <= 0.0 {
                continue;
            }
            if (f / ar).dot(c).abs() > 0.966 {
                sum += ar * ((p0 + p1 + p2) / 3.0 - a).dot(c);
                wsum += ar;
            }
        }
        if wsum > 0.0 {
            let u = (sum / wsum - tmin) / span;
            if (u - 0.5).abs() > 0.1 {
                return (if u < 0.5 { c } else { -c }, UpCue::BaseRegion);
            }
        }
    }
    if !complete
        && !mesh.triangles.is_empty()
        && let Some(slope) = thickness_slope(mesh, a, c)
    {
        return (if slope <= 0.0 { c } else { -c }, UpCue::Thinning);
    }
    // widening: slope of r over t (least squares)
    let n = tr.len() as f64;
    let (mt, mr) = tr
        .iter()
        .fold((0.0, 0.0), |(st, sr), &(t, r)| (st + t / n, sr + r / n));
    let cov: f64 = tr.iter().map(|&(t, r)| (t - mt) * (r - mr)).sum();
    (if cov >= 0.0 { c } else { -c }, UpCue::Widening)
}

/// Slope of the radial wall thickness along `c` (mm per mm), from triangle centroids of the
/// outer wall (normal pointing away from the axis) and the inner wall (towards it) in 2 mm
/// height bins holding both; `None` with fewer than 4 such bins or under 0.002 mm/mm of
/// total change (no usable trend).
fn thickness_slope(mesh: &Mesh, a: DVec3, c: DVec3) -> Option<f64> {
    let nv = mesh.positions.len();
    let bin = 2.0;
    // (bin, outer?, r) per triangle
    let mut rows: Vec<(i64, bool, f64)> = Vec::new();
    for t in &mesh.triangles {
        if t.iter().any(|&i| i as usize >= nv) {
            continue;
        }
        let [p0, p1, p2] = t.map(|i| mesh.positions[i as usize]);
        let Some(n) = (p1 - p0).cross(p2 - p0).try_normalize() else {
            continue;
        };
        let d = (p0 + p1 + p2) / 3.0 - a;
        let h = d.dot(c);
        let radial = d - c * h;
        let r = radial.length();
        if !r.is_finite() || r <= 0.0 {
            continue;
        }
        let nr = n.dot(radial / r);
        if nr.abs() > 0.7 {
            rows.push(((h / bin).floor() as i64, nr > 0.0, r));
        }
    }
    rows.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.total_cmp(&y.2)));
    let mut pts: Vec<(f64, f64)> = Vec::new();
    let mut i = 0;
    while i < rows.len() {
        let b = rows[i].0;
        let mut j = i;
        while j < rows.len() && rows[j].0 == b {
            j += 1;
        }
        let inner: Vec<f64> = rows[i..j].iter().filter(|x| !x.1).map(|x| x.2).collect();
        let outer: Vec<f64> = rows[i..j].iter().filter(|x| x.1).map(|x| x.2).collect();
        if inner.len() >= 3 && outer.len() >= 3 {
            // both are sorted by r: take the medians
            let th = outer[outer.len() / 2] - inner[inner.len() / 2];
            pts.push(((b as f64 + 0.5) * bin, th));
        }
        i = j;
    }
    if pts.len() < 4 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(sx, sy), p| (sx + p.0 / n, sy + p.1 / n));
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let span = pts.last().map_or(0.0, |l| l.0) - pts[0].0;
    (slope.abs() * span > 0.002 * span.max(1.0) && slope.is_finite()).then_some(slope)
}

/// Height (along `up`, from `a`) of the base plane and the fit's residual RMS.
///
/// When the points within 0.3 mm of the lowest vertex reach at least half the largest radius
/// of the band (a flat base or ring foot), the base is a plane ⟂ `up` at the trimmed mean
/// height of the lowest points (window ±4 σ, σ their RMS, at least 0.005 mm, starting from
/// those 0.3 mm). Otherwise (a round bottom) `t = z₀ + k r²` is fitted to the band by
/// trimmed least squares and z₀ is the base.
fn base_height(pts: &[DVec3], a: DVec3, up: DVec3, band: f64) -> (f64, f64) {
    let band = band.max(0.05);
    let tr: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| {
            let d = *p - a;
            let t = d.dot(up);
            (t, (d - up * t).length_squared())
        })
        .collect();
    let tmin = tr.iter().map(|x| x.0).fold(f64::INFINITY, f64::min);
    if !tmin.is_finite() {
        return (0.0, f64::NAN);
    }
    let near: Vec<(f64, f64)> = tr.iter().copied().filter(|x| x.0 <= tmin + band).collect();
    if near.len() < 8 {
        return (tmin, f64::NAN);
    }
    // flat or round: how far from the axis do the lowest 0.3 mm reach?
    let r2max = near.iter().map(|x| x.1).fold(0.0f64, f64::max);
    let mut r2_low: Vec<f64> = near
        .iter()
        .filter(|x| x.0 <= tmin + 0.3f64.min(band))
        .map(|x| x.1)
        .collect();
    r2_low.sort_by(|a, b| a.total_cmp(b));
    let r2_90 = r2_low.get(r2_low.len() * 9 / 10).copied().unwrap_or(r2max);
    if r2_90 >= 0.25 * r2max || r2_low.len() < 8 {
        // a flat base or ring foot: a constant height, trimmed mean
        let (mut lo, mut hi) = (tmin, tmin + 0.3f64.min(band));
        let (mut z0, mut sigma) = (tmin, f64::NAN);
        for _ in 0..12 {
            let kept: Vec<f64> = near
                .iter()
                .filter(|x| x.0 >= lo && x.0 <= hi)
                .map(|x| x.0)
                .collect();
            if kept.len() < 4 {
                break;
            }
            let m = kept.iter().sum::<f64>() / kept.len() as f64;
            let s = (kept.iter().map(|t| (t - m).powi(2)).sum::<f64>() / kept.len() as f64).sqrt();
            let converged = (m - z0).abs() < 1e-6 && (s - sigma).abs() < 1e-6;
            z0 = m;
            sigma = s;
            let w = (4.0 * s).max(0.005);
            lo = m - w;
            hi = m + w;
            if converged {
                break;
            }
        }
        return (z0, sigma);
    }
    // a round bottom: t = z0 + k r² over the band, trimmed
    let r2lim = r2max.max(1e-12);
    let (mut qz, mut qk, mut sigma) = (tmin, 0.0, f64::NAN);
    let mut window = band;
    for _ in 0..8 {
        let (mut s, mut su, mut suu, mut st, mut sut) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(t, r2) in &near {
            let u = r2 / r2lim;
            if (t - (qz + qk * u)).abs() <= window {
                s += 1.0;
                su += u;
                suu += u * u;
                st += t;
                sut += u * t;
            }
        }
        let det = s * suu - su * su;
        if s < 8.0 || det.abs() <= 1e-12 * s * s {
            break;
        }
        let k = (s * sut - su * st) / det;
        if k > 0.0 {
            qz = (suu * st - su * sut) / det;
            qk = k;
        } else {
            qz = st / s;
            qk = 0.0;
        }
        let (mut ss, mut m) = (0.0f64, 0.0f64);
        for &(t, r2) in &near {
            let res = t - (qz + qk * r2 / r2lim);
            if res.abs() <= window {
                ss += res * res;
                m += 1.0;
            }
        }
        sigma = (ss / m.max(1.0)).sqrt();
        window = (4.0 * sigma).max(0.005);
    }
    (qz.max(tmin - 1.0), sigma)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base_height_of_a_noisy_plane_is_unbiased() {
        // points on z = 0 (disc) with a ±0.02 mm deterministic wiggle plus a wall above
        let mut pts = Vec::new();
        for i in 0..2000 {
            let f = i as f64;
            let (x, y) = ((f * 0.37).sin() * 30.0, (f * 0.61).cos() * 30.0);
            pts.push(DVec3::new(x, y, 0.02 * (f * 1.7).sin()));
            pts.push(DVec3::new(x, y, 5.0 + f * 0.01));
        }
        let (z0, _) = base_height(&pts, DVec3::ZERO, DVec3::Z, 1.5);
        assert!(z0.abs() < 0.005, "{z0}");
    }
}
