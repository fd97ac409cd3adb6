//! The base plane and the up direction: the vessel frame.
//!
//! # Method
//!
//! [`orient`] fits the axis ([`super::axis::fit_axis`]), then
//!
//! 1. **Up (the sign of the axis).** For a find that covers the whole circumference (a
//!    complete vessel): the closed end is where the surface crosses the axis (floor and
//!    underside, points closer to the axis than a fifth of the largest radius); up points away
//!    from it. Without such points (an open tube, a whorl with a hole) the find stands on the
//!    end whose support surface (the points within 0.3 mm of the end) reaches farther from the
//!    axis: the larger support facet of the convex hull ([`UpCue::Support`]). For sherds: a
//!    base sherd's flat region marks the bottom; otherwise the wall thins towards the mouth,
//!    or the end where the find is wider is the mouth.
//! 2. **Base plane: the support plane ⟂ the axis.** From the lowest points (within
//!    [`OrientParams::base_band_mm`] of a robust lowest point): when they reach out to the
//!    wall (a flat base or ring foot), a plane is fitted to the standing surface by trimmed
//!    least squares and the base plane ⟂ the axis touches it where it is lowest — exact on a
//!    base ⟂ the axis, unbiased by noise, and with no part of the standing surface below it
//!    when the base is slightly tilted against the axis (hand-made or leaning finds; the tilt
//!    is reported). Otherwise (a round bottom) `t = z₀ + k r²` is fitted and the base is its
//!    lowest point on the axis. The kind of base is recorded ([`BaseKind`]): a ring foot is a
//!    flat support with a recessed, downward-facing underside inside the ring.
//! 3. **Frame.** origin = axis ∩ base plane, z = up, x chosen by [`Frame::new`].
//!
//! Non-vessels (flag `not_a_vessel`) get the principal-axes direction from the axis fit and
//! the same sign and base rules. All lengths in mm.

use glam::DVec3;
use rayon::prelude::*;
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
    /// A complete find open at both ends (a spindle whorl, a tube): it stands on the end
    /// whose support surface (the points within 0.3 mm of the end) reaches farther from the
    /// axis, i.e. the larger support facet of the convex hull.
    Support,
    /// A rim sherd whose other cues pointed the wrong way: its level, curved end is the lip
    /// (the mouth), its flat end a break (set by [`crate::vessel::analyze`]).
    RimEnd,
}

/// What the find stands on (see [`Orientation::base_kind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseKind {
    /// A flat base: the find stands on a disc.
    Flat,
    /// A ring foot: the find stands on a ring around a recessed underside.
    RingFoot,
    /// A round (or pointed) bottom: the base plane touches the lowest point on the axis.
    Round,
    /// No base in the scan (a sherd without a base region): the base plane is the lowest
    /// support of the fragment, not the vessel's base.
    Unknown,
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
    /// What kind of base carries the base plane.
    pub base_kind: BaseKind,
    /// Tilt (degrees) of the standing surface of a flat base or ring foot against the plane
    /// ⟂ the axis (0 for an exact vessel; NaN for round or unknown bases).
    pub base_tilt_deg: f64,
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
    let support = base_support(&pts, mesh, fit.point, up, params.base_band_mm);
    let t0 = support.t0;
    let base_rms = support.rms;
    let complete = fit.coverage_deg >= 350.0;
    let base_kind = if complete || fit.flags.contains(&OrientFlag::BaseSherd) {
        support.kind
    } else {
        BaseKind::Unknown
    };
    let base_tilt_deg = match base_kind {
        BaseKind::Flat | BaseKind::RingFoot => support.tilt.atan().to_degrees(),
        _ => f64::NAN,
    };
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
        base_kind,
        base_tilt_deg,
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
    if complete {
        // the larger support facet: how far from the axis the points within 0.3 mm of each
        // end reach (robust: the 98th percentile of their radii)
        let reach = |lowest: bool| -> f64 {
            let mut rs: Vec<f64> = tr
                .iter()
                .filter(|(t, _)| {
                    if lowest {
                        *t <= tmin + 0.3
                    } else {
                        *t >= tmax - 0.3
                    }
                })
                .map(|x| x.1)
                .collect();
            if rs.len() < 8 {
                return f64::NAN;
            }
            let k = (rs.len() * 98 / 100).min(rs.len() - 1);
            *rs.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
        };
        let (r_lo, r_hi) = (reach(true), reach(false));
        if r_lo > 1.15 * r_hi {
            return (c, UpCue::Support);
        }
        if r_hi > 1.15 * r_lo {
            return (-c, UpCue::Support);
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

/// The support plane found by [`base_support`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Support {
    /// Height of the base plane along `up` from the axis point.
    t0: f64,
    /// Residual RMS of the support fit (NaN with too few points).
    rms: f64,
    /// Slope |g| of the standing surface against the plane ⟂ `up` (0 for round bottoms).
    tilt: f64,
    kind: BaseKind,
}

/// Trimmed least-squares plane `t = z0 + gu·u + gv·v` through the lowest points `(u, v, t)`,
/// started on those within `start` of `t_low`, window ±max(4σ, 0.005) about the plane.
/// Returns `(z0, gu, gv, σ, inlier mask)`.
fn trimmed_plane(
    near: &[(f64, f64, f64)],
    t_low: f64,
    start: f64,
) -> Option<(f64, f64, f64, f64, Vec<bool>)> {
    let mut keep: Vec<bool> = near.iter().map(|x| x.2 <= t_low + start).collect();
    let mut out = None;
    for _ in 0..16 {
        let n = keep.iter().filter(|k| **k).count();
        if n < 8 {
            break;
        }
        // centred normal equations
        let (mut mu, mut mv, mut mt) = (0.0, 0.0, 0.0);
        for (x, _) in near.iter().zip(&keep).filter(|(_, k)| **k) {
            mu += x.0;
            mv += x.1;
            mt += x.2;
        }
        let nf = n as f64;
        let (mu, mv, mt) = (mu / nf, mv / nf, mt / nf);
        let (mut suu, mut suv, mut svv, mut sut, mut svt) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (x, _) in near.iter().zip(&keep).filter(|(_, k)| **k) {
            let (u, v, t) = (x.0 - mu, x.1 - mv, x.2 - mt);
            suu += u * u;
            suv += u * v;
            svv += v * v;
            sut += u * t;
            svt += v * t;
        }
        let det = suu * svv - suv * suv;
        let (gu, gv) = if det > 1e-12 * (suu * svv).max(1e-300) && det > 0.0 {
            ((svv * sut - suv * svt) / det, (suu * svt - suv * sut) / det)
        } else {
            (0.0, 0.0)
        };
        // a support surface steeper than ~6° to the axis is not a base: keep it level
        let (gu, gv) = if gu.hypot(gv) > 0.1 {
            (0.0, 0.0)
        } else {
            (gu, gv)
        };
        let z0 = mt - gu * mu - gv * mv;
        let mut ss = 0.0;
        for (x, _) in near.iter().zip(&keep).filter(|(_, k)| **k) {
            ss += (x.2 - z0 - gu * x.0 - gv * x.1).powi(2);
        }
        let sigma = (ss / nf).sqrt();
        let w = (4.0 * sigma).max(0.005);
        let next: Vec<bool> = near
            .iter()
            .map(|x| (x.2 - z0 - gu * x.0 - gv * x.1).abs() <= w)
            .collect();
        let done = next == keep;
        out = Some((z0, gu, gv, sigma, next.clone()));
        keep = next;
        if done {
            break;
        }
    }
    out
}

/// Surface elements (triangles, or points of a cloud with normals) closer to the axis than
/// `r_max` and higher than `t_min` along `up`: `(all, facing down)` (normal within 45° of
/// −up).
fn recess(mesh: &Mesh, a: DVec3, up: DVec3, r_max: f64, t_min: f64) -> (usize, usize) {
    let test = |p: DVec3, n: Option<DVec3>| -> (usize, usize) {
        let d = p - a;
        let t = d.dot(up);
        if !(t > t_min && (d - up * t).length() < r_max) {
            return (0, 0);
        }
        (1, n.is_some_and(|n| n.dot(up) < -0.7) as usize)
    };
    let add = |x: (usize, usize), y: (usize, usize)| (x.0 + y.0, x.1 + y.1);
    let nv = mesh.positions.len();
    if !mesh.triangles.is_empty() {
        mesh.triangles
            .par_iter()
            .filter(|t| t.iter().all(|&i| (i as usize) < nv))
            .map(|t| {
                let [p0, p1, p2] = t.map(|i| mesh.positions[i as usize]);
                test(
                    (p0 + p1 + p2) / 3.0,
                    (p1 - p0).cross(p2 - p0).try_normalize(),
                )
            })
            .reduce(|| (0, 0), add)
    } else if let Some(normals) = &mesh.normals {
        mesh.positions
            .par_iter()
            .zip(normals.par_iter())
            .map(|(p, n)| test(*p, n.as_dvec3().try_normalize()))
            .reduce(|| (0, 0), add)
    } else {
        (0, 0)
    }
}

/// The base plane ⟂ `up` (height along `up` from the axis point `a`) and what kind of base
/// carries it.
///
/// 1. The lowest points: within `band` of a robust lowest height (the `N/5000`-th lowest
///    point, at least the 3rd, so that a few stray points below the base are ignored).
/// 2. **Flat or round.** When the lowest 0.3 mm reach at least half the largest radius of the
///    band (the find stands on a disc or ring), a plane `t = z0 + g·(u, v)` is fitted to the
///    lowest points by trimmed least squares; its tilt `g` is the (small) deviation of the
///    standing surface from the fitted axis. The base plane ⟂ the axis is the support plane:
///    the plane's lowest height over its inliers, so that no part of the standing surface is
///    below it beyond the noise; on a base exactly ⟂ the axis that is the noise-free plane
///    itself. Otherwise (a round bottom) `t = z0 + k r²` is fitted by trimmed least squares and
///    z0, the lowest point on the axis, is the base.
/// 3. **Ring foot or flat.** A flat support is a ring foot when the support inliers leave a
///    hole around the axis (their 5 % radius quantile above 30 % of their largest radius)
///    holding downward-facing surface (normals within 45° of −up) above the plane: the
///    recessed underside.
fn base_support(pts: &[DVec3], mesh: &Mesh, a: DVec3, up: DVec3, band: f64) -> Support {
    let band = band.max(0.05);
    let (t1, t2) = super::frame::orthonormal_basis(up);
    let fail = |t0: f64| Support {
        t0,
        rms: f64::NAN,
        tilt: 0.0,
        kind: BaseKind::Unknown,
    };
    let mut ts: Vec<f64> = pts.iter().map(|p| (*p - a).dot(up)).collect();
    if ts.is_empty() {
        return fail(0.0);
    }
    let k = (ts.len() / 5000).max(2).min(ts.len() - 1);
    let t_low = *ts.select_nth_unstable_by(k, |x, y| x.total_cmp(y)).1;
    if !t_low.is_finite() {
        return fail(0.0);
    }
    // (u, v, t, index) of the lowest points
    let near: Vec<(f64, f64, f64, usize)> = pts
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let d = *p - a;
            let t = d.dot(up);
            (t <= t_low + band).then(|| (d.dot(t1), d.dot(t2), t, i))
        })
        .collect();
    if near.len() < 8 {
        return fail(t_low);
    }
    let r2 = |x: &(f64, f64, f64, usize)| x.0 * x.0 + x.1 * x.1;
    let r2max = near.iter().map(r2).fold(0.0f64, f64::max);
    let mut r2_low: Vec<f64> = near
        .iter()
        .filter(|x| x.2 <= t_low + 0.3f64.min(band))
        .map(r2)
        .collect();
    r2_low.sort_by(|a, b| a.total_cmp(b));
    let r2_90 = r2_low.get(r2_low.len() * 9 / 10).copied().unwrap_or(r2max);
    if r2_90 >= 0.25 * r2max || r2_low.len() < 8 {
        let uvt: Vec<(f64, f64, f64)> = near.iter().map(|x| (x.0, x.1, x.2)).collect();
        let Some((z0, gu, gv, sigma, inl)) = trimmed_plane(&uvt, t_low, 0.3f64.min(band)) else {
            return fail(t_low);
        };
        let mut support = f64::INFINITY;
        let mut rs: Vec<f64> = Vec::new();
        for (x, _) in uvt.iter().zip(&inl).filter(|(_, k)| **k) {
            support = support.min(z0 + gu * x.0 + gv * x.1);
            rs.push(x.0.hypot(x.1));
        }
        if !support.is_finite() {
            return fail(t_low);
        }
        rs.sort_by(|a, b| a.total_cmp(b));
        let r_in = rs[rs.len() / 20];
        let r_out = rs[rs.len() - 1];
        let mut kind = BaseKind::Flat;
        if r_in > 0.3 * r_out {
            let (inside, recess) =
                recess(mesh, a, up, 0.9 * r_in, support + (4.0 * sigma).max(0.05));
            if recess >= 8 && recess * 20 >= inside {
                kind = BaseKind::RingFoot;
            }
        }
        return Support {
            t0: support,
            rms: sigma,
            tilt: gu.hypot(gv),
            kind,
        };
    }
    // a round bottom: t = z0 + k r² over the band, trimmed
    let r2lim = r2max.max(1e-12);
    let (mut qz, mut qk, mut sigma) = (t_low, 0.0, f64::NAN);
    let mut window = band;
    for _ in 0..8 {
        let (mut s, mut su, mut suu, mut st, mut sut) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for x in &near {
            let (t, u) = (x.2, r2(x) / r2lim);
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
        for x in &near {
            let res = x.2 - (qz + qk * r2(x) / r2lim);
            if res.abs() <= window {
                ss += res * res;
                m += 1.0;
            }
        }
        sigma = (ss / m.max(1.0)).sqrt();
        window = (4.0 * sigma).max(0.005);
    }
    Support {
        t0: qz.max(t_low - 1.0),
        rms: sigma,
        tilt: 0.0,
        kind: BaseKind::Round,
    }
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
        let s = base_support(&pts, &Mesh::default(), DVec3::ZERO, DVec3::Z, 1.5);
        assert!(s.t0.abs() < 0.005, "{s:?}");
        assert_eq!(s.kind, BaseKind::Flat);
    }

    #[test]
    fn support_plane_of_a_tilted_disc_touches_its_low_edge() {
        // a disc of radius 30 mm tilted by 0.2° about x, plus a wall above it
        let slope = 0.2f64.to_radians().tan();
        let mut pts = Vec::new();
        for i in 0..4000 {
            let f = i as f64;
            let (x, y) = ((f * 0.37).sin() * 30.0, (f * 0.61).cos() * 30.0);
            if x.hypot(y) <= 30.0 {
                pts.push(DVec3::new(x, y, slope * y));
            }
            pts.push(DVec3::new(x, y, 5.0 + f * 0.01));
        }
        let s = base_support(&pts, &Mesh::default(), DVec3::ZERO, DVec3::Z, 1.5);
        let lowest = pts.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        assert!((s.t0 - lowest).abs() < 1e-6, "{s:?} vs {lowest}");
        assert!((s.tilt - slope).abs() < 1e-9, "{s:?}");
        assert_eq!(s.kind, BaseKind::Flat);
    }
}
