//! Distances between profile descriptors, nearest finds and the nearest type.
//!
//! # Methods
//! - [`Method::Profile`] (after Karasik & Smilansky 2011): a weighted root-mean-square
//!   difference of the profile functions along the outer wall,
//!   D² = mean over the compared samples of w_r·Δr² + w_θ·Δθ² + w_κ·Δκ²,
//!   with r and κ in scale units (see [`super::descriptor`]) and θ in radians. The profiles
//!   are aligned at the rim, and the alignment may shift by up to `shift` units (the lip of a
//!   drawing and of a scan are not placed alike to the millimetre); the smallest D over the
//!   shifts counts. When both profiles are complete (down to the base centre), the shorter is
//!   continued by its last value (r and θ at the base centre, κ = 0) to the end of the longer,
//!   so a shallow and a deep bowl with the same rim differ; a sherd is compared over the part
//!   it preserves. A profile without rim (a body or base sherd) slides along the other
//!   profile to the place where it fits best, overlapping at least `min_overlap` of the
//!   shorter.
//! - [`Method::Diameter`] (CeraMatch's diameter distance, Demján et al. 2022): with the rims
//!   aligned, 1 − Σ min(r₁, r₂) / Σ max(r₁, r₂) over the depths below the lip, r the largest
//!   radius of the outer wall at each depth; when both are complete, the shallower counts as
//!   radius 0 below its base. It needs the axis of both profiles and their rims, and is
//!   0 for equal shapes and 1 at most.
//!
//! # Scale
//! In [`Scale::Normalised`] (the default) two profiles with rims and axes are compared in
//! rim radii, so size does not count, only shape. A profile without rim or axis cannot be
//! normalised like that: it is compared at its true size against the other (both need an
//! absolute scale, which scans and drawings with a known scale have), or, when either lacks
//! an absolute scale too, at the scale that fits best (a search over the ratio of their units,
//! using θ and κ only, since r means nothing without an axis). In [`Scale::Absolute`] both
//! are compared at their true sizes in units of `absolute_unit_mm`, so size differences
//! count; profiles without an absolute scale are then not comparable.
//!
//! Where two profiles differ most is reported as the query's sample with the largest
//! pointwise term (averaged over ±2 samples), with the arc length from the query's lip (mm
//! when known) and which function dominates there.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::SimilarError;
use super::descriptor::{Descriptor, UnitKind};

/// A distance between profiles (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    #[default]
    Profile,
    Diameter,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Profile => "profile",
            Method::Diameter => "diameter",
        }
    }

    /// Parse a method name (`profile`, `diameter`).
    pub fn parse(s: &str) -> Result<Method, SimilarError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "profile" | "profile_functions" | "ks" => Ok(Method::Profile),
            "diameter" | "ceramatch_diameter" => Ok(Method::Diameter),
            other => Err(SimilarError::Params(format!(
                "unknown method {other:?}: expected profile or diameter"
            ))),
        }
    }
}

/// Whether sizes count (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    #[default]
    Normalised,
    Absolute,
}

/// Parameters of a distance; stored with every result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DistanceParams {
    pub method: Method,
    pub scale: Scale,
    /// Weight of the radius term (per unit²).
    pub w_radius: f64,
    /// Weight of the tangent-angle term (per rad²).
    pub w_tangent: f64,
    /// Weight of the curvature term (per (1/unit)²).
    pub w_curvature: f64,
    /// Largest shift of the rim alignment (units).
    pub shift: f64,
    /// Least overlap of a sliding (rimless) profile, as a fraction of the shorter one.
    pub min_overlap: f64,
    /// The unit of [`Scale::Absolute`] comparisons (mm).
    pub absolute_unit_mm: f64,
}

impl Default for DistanceParams {
    fn default() -> Self {
        DistanceParams {
            method: Method::Profile,
            scale: Scale::Normalised,
            w_radius: 1.0,
            w_tangent: 0.25,
            w_curvature: 0.002,
            shift: 0.06,
            min_overlap: 0.6,
            absolute_unit_mm: 50.0,
        }
    }
}

impl DistanceParams {
    /// Check the parameters (finite, non-negative weights, not all zero).
    pub fn check(&self) -> Result<(), SimilarError> {
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if ![self.w_radius, self.w_tangent, self.w_curvature, self.shift]
            .into_iter()
            .all(nonneg)
        {
            return Err(SimilarError::Params(
                "weights and shift must be finite and not negative".into(),
            ));
        }
        if self.w_radius + self.w_tangent + self.w_curvature <= 0.0 {
            return Err(SimilarError::Params("all weights are zero".into()));
        }
        if !(self.min_overlap > 0.0 && self.min_overlap <= 1.0) {
            return Err(SimilarError::Params(format!(
                "min_overlap {} must be in (0, 1]",
                self.min_overlap
            )));
        }
        if !(self.absolute_unit_mm.is_finite() && self.absolute_unit_mm > 0.0) {
            return Err(SimilarError::Params(
                "absolute_unit_mm must be positive".into(),
            ));
        }
        Ok(())
    }
}

/// How two profiles were put into one space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Space {
    /// Both in rim radii.
    Normalised,
    /// At their true sizes.
    TrueSize,
    /// At the best-fitting scale (no common absolute scale).
    FittedScale,
}

/// Which term dominates where two profiles differ most.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    Radius,
    Tangent,
    Curvature,
    Diameter,
}

/// Where two profiles differ most.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiffersAt {
    /// The query's sample index.
    pub index: usize,
    /// Arc length from the query's first sample (its lip; for a rimless sherd its top), in
    /// mm when the query's scale is known, otherwise in the query's units.
    pub s: f64,
    /// `s` is in mm.
    pub s_in_mm: bool,
    pub term: Term,
}

/// The comparison of a query with another profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub distance: f64,
    pub space: Space,
    /// The query's length unit in the other's units (1 in the normalised space).
    pub scale_ratio: f64,
    /// Position of the query's first sample along the other profile (the other's units).
    pub offset: f64,
    /// Length compared (the other's units).
    pub compared: f64,
    pub differs_at: Option<DiffersAt>,
}

/// The query's functions on the other's grid.
struct Grid {
    r: Vec<f32>,
    theta: Vec<f32>,
    kappa: Vec<f32>,
    /// Query units per grid sample index (to map back).
    ratio: f64,
}

fn resample(a: &[f32], ratio: f64, step: f64, a_step: f64, value_scale: f64) -> Vec<f32> {
    // Grid sample j sits at t = j·step in the other's units = t / ratio in the query's units.
    if a.is_empty() {
        return Vec::new();
    }
    let a_len = (a.len() - 1) as f64 * a_step;
    let n = ((a_len * ratio) / step).floor() as usize + 1;
    (0..n)
        .map(|j| {
            let u = (j as f64 * step / ratio) / a_step;
            let i = (u.floor() as usize).min(a.len() - 1);
            let f = (u - i as f64).clamp(0.0, 1.0);
            let v = if i + 1 < a.len() {
                a[i] as f64 * (1.0 - f) + a[i + 1] as f64 * f
            } else {
                a[i] as f64
            };
            (v * value_scale) as f32
        })
        .collect()
}

fn grid_of(a: &Descriptor, ratio: f64, step: f64) -> Grid {
    let sa = a.params.step;
    Grid {
        r: resample(&a.r, ratio, step, sa, ratio),
        theta: resample(&a.theta, ratio, step, sa, 1.0),
        kappa: resample(&a.kappa, ratio, step, sa, 1.0 / ratio),
        ratio,
    }
}

/// Term weights in the comparison grid.
#[derive(Clone, Copy)]
struct Weights {
    r: f32,
    t: f32,
    k: f32,
}

#[derive(Clone, Copy)]
struct Best {
    d2: f64,
    offset: i64,
    n: usize,
}

#[derive(Clone, Copy, PartialEq)]
enum Anchor {
    Rim { k: i64, tails: bool },
    Sliding { min_overlap: f64 },
}

/// Sum of the weighted squared differences at offset `o` (b index = a index + o).
#[allow(clippy::too_many_arguments)]
fn sum_at(
    ar: &[f32],
    at: &[f32],
    ak: &[f32],
    b: &Descriptor,
    w: Weights,
    o: i64,
    tails: bool,
) -> (f64, usize) {
    let (na, nb) = (ar.len() as i64, b.r.len() as i64);
    let j0 = o.max(0);
    let j1 = (na + o).min(nb);
    let mut acc = 0.0f32;
    let mut n = 0usize;
    if j1 > j0 {
        let ia = (j0 - o) as usize;
        let len = (j1 - j0) as usize;
        let jb = j0 as usize;
        let (ar, at, ak) = (&ar[ia..ia + len], &at[ia..ia + len], &ak[ia..ia + len]);
        let (br, bt, bk) = (
            &b.r[jb..jb + len],
            &b.theta[jb..jb + len],
            &b.kappa[jb..jb + len],
        );
        for i in 0..len {
            let dr = ar[i] - br[i];
            let dt = at[i] - bt[i];
            let dk = ak[i] - bk[i];
            acc += w.r * dr * dr + w.t * dt * dt + w.k * dk * dk;
        }
        n = len;
    }
    let mut total = acc as f64;
    if tails && na > 0 && nb > 0 {
        // Continue the shorter by its last value (κ = 0) to the end of the longer.
        if na + o < nb {
            let (lr, lt) = (ar[(na - 1) as usize], at[(na - 1) as usize]);
            for j in (na + o).max(0) as usize..nb as usize {
                let dr = lr - b.r[j];
                let dt = lt - b.theta[j];
                let dk = b.kappa[j];
                total += (w.r * dr * dr + w.t * dt * dt + w.k * dk * dk) as f64;
                n += 1;
            }
        } else if na + o > nb {
            let (lr, lt) = (b.r[(nb - 1) as usize], b.theta[(nb - 1) as usize]);
            for i in (nb - o).max(0) as usize..na as usize {
                let dr = ar[i] - lr;
                let dt = at[i] - lt;
                let dk = ak[i];
                total += (w.r * dr * dr + w.t * dt * dt + w.k * dk * dk) as f64;
                n += 1;
            }
        }
    }
    (total, n)
}

fn best_offset(
    ar: &[f32],
    at: &[f32],
    ak: &[f32],
    b: &Descriptor,
    w: Weights,
    anchor: Anchor,
) -> Option<Best> {
    let (na, nb) = (ar.len() as i64, b.r.len() as i64);
    if na < 2 || nb < 2 {
        return None;
    }
    let mut best: Option<Best> = None;
    let consider = |o: i64, best: &mut Option<Best>, tails: bool, need: usize| {
        let (s, n) = sum_at(ar, at, ak, b, w, o, tails);
        if n >= need.max(2) {
            let d2 = s / n as f64;
            if best.is_none_or(|bb| d2 < bb.d2) {
                *best = Some(Best { d2, offset: o, n });
            }
        }
    };
    match anchor {
        Anchor::Rim { k, tails } => {
            let need = (na.min(nb) as usize).div_ceil(2);
            for o in -k..=k {
                consider(o, &mut best, tails, need);
            }
        }
        Anchor::Sliding { min_overlap } => {
            let shorter = na.min(nb);
            let need = ((shorter as f64 * min_overlap).ceil() as i64).max(2);
            let lo = need - na;
            let hi = nb - need;
            // Coarse pass every other offset, then the neighbours of the best.
            let mut o = lo;
            while o <= hi {
                consider(o, &mut best, false, need as usize);
                o += 2;
            }
            if let Some(b0) = best {
                for o in [b0.offset - 1, b0.offset + 1] {
                    if (lo..=hi).contains(&o) {
                        consider(o, &mut best, false, need as usize);
                    }
                }
            }
        }
    }
    best
}

/// The query's sample (in grid indices) where the terms are largest at offset `o`.
fn differs_at(
    ar: &[f32],
    at: &[f32],
    ak: &[f32],
    b: &Descriptor,
    w: Weights,
    o: i64,
) -> Option<(usize, Term)> {
    let na = ar.len() as i64;
    let nb = b.r.len() as i64;
    let i0 = (-o).max(0);
    let i1 = na.min(nb - o);
    if i1 <= i0 {
        return None;
    }
    let terms: Vec<[f32; 3]> = (i0..i1)
        .map(|i| {
            let (ia, jb) = (i as usize, (i + o) as usize);
            let dr = ar[ia] - b.r[jb];
            let dt = at[ia] - b.theta[jb];
            let dk = ak[ia] - b.kappa[jb];
            [w.r * dr * dr, w.t * dt * dt, w.k * dk * dk]
        })
        .collect();
    let m = terms.len();
    let mut best = (0usize, f32::NEG_INFINITY);
    for c in 0..m {
        let lo = c.saturating_sub(2);
        let hi = (c + 3).min(m);
        let v: f32 = terms[lo..hi]
            .iter()
            .map(|t| t[0] + t[1] + t[2])
            .sum::<f32>()
            / (hi - lo) as f32;
        if v > best.1 {
            best = (c, v);
        }
    }
    let t = terms[best.0];
    let term = if t[0] >= t[1] && t[0] >= t[2] {
        Term::Radius
    } else if t[1] >= t[2] {
        Term::Tangent
    } else {
        Term::Curvature
    };
    Some((i0 as usize + best.0, term))
}

/// Put the query `a` into the space of `b`: (space, ratio, weight scale for r, for κ) or
/// None when not comparable.
fn space_of(a: &Descriptor, b: &Descriptor, p: &DistanceParams) -> Option<(Space, f64, f64)> {
    match p.scale {
        Scale::Normalised => {
            if a.unit_kind == UnitKind::RimRadius && b.unit_kind == UnitKind::RimRadius {
                Some((Space::Normalised, 1.0, 1.0))
            } else if let (Some(ua), Some(ub)) = (a.unit_mm, b.unit_mm) {
                Some((Space::TrueSize, ua / ub, 1.0))
            } else {
                Some((Space::FittedScale, f64::NAN, 1.0))
            }
        }
        Scale::Absolute => match (a.unit_mm, b.unit_mm) {
            (Some(ua), Some(ub)) => Some((Space::TrueSize, ua / ub, ub / p.absolute_unit_mm)),
            _ => None,
        },
    }
}

/// Compare the query `a` with `b` (None when they cannot be compared: a method's needs are
/// not met, no common scale in [`Scale::Absolute`], or too little overlap).
pub fn compare(a: &Descriptor, b: &Descriptor, p: &DistanceParams) -> Option<Comparison> {
    compare_with(a, b, p, true)
}

/// The distance of [`compare`] alone (None when not comparable), without locating where the
/// profiles differ: what ranking and clustering need.
pub fn distance(a: &Descriptor, b: &Descriptor, p: &DistanceParams) -> Option<f64> {
    compare_with(a, b, p, false).map(|c| c.distance)
}

fn compare_with(
    a: &Descriptor,
    b: &Descriptor,
    p: &DistanceParams,
    locate: bool,
) -> Option<Comparison> {
    if a.params.step <= 0.0 || b.params.step <= 0.0 {
        return None;
    }
    let (space, ratio, unit_scale) = space_of(a, b, p)?;
    match p.method {
        Method::Profile => compare_profile(a, b, p, space, ratio, unit_scale, locate),
        Method::Diameter => compare_diameter(a, b, p, space, ratio),
    }
}

fn compare_profile(
    a: &Descriptor,
    b: &Descriptor,
    p: &DistanceParams,
    space: Space,
    ratio: f64,
    unit_scale: f64,
    locate: bool,
) -> Option<Comparison> {
    let step = b.params.step;
    let use_r = a.axis_known && b.axis_known && space != Space::FittedScale;
    let w = Weights {
        r: if use_r {
            (p.w_radius * unit_scale * unit_scale) as f32
        } else {
            0.0
        },
        t: p.w_tangent as f32,
        k: (p.w_curvature / (unit_scale * unit_scale)) as f32,
    };
    if w.r + w.t + w.k <= 0.0 {
        return None;
    }
    let rims = a.rim && b.rim;
    let anchor = |shift_units: f64| {
        if rims {
            Anchor::Rim {
                k: (shift_units / step).round() as i64,
                tails: a.base_complete && b.base_complete,
            }
        } else {
            Anchor::Sliding {
                min_overlap: p.min_overlap,
            }
        }
    };
    let same_grid = space == Space::Normalised && (a.params.step - step).abs() < 1e-12;
    let shift_units = p.shift / unit_scale;
    let (best, grid_ratio, grid) = if same_grid {
        let best = best_offset(&a.r, &a.theta, &a.kappa, b, w, anchor(shift_units))?;
        (best, 1.0, None)
    } else if space != Space::FittedScale {
        let g = grid_of(a, ratio, step);
        let best = best_offset(&g.r, &g.theta, &g.kappa, b, w, anchor(shift_units))?;
        (best, ratio, Some(g))
    } else {
        // Search the ratio of the units: around the ratio of the lengths when both
        // describe whole walls with rims, else over a wide range.
        let (lo, hi, n) = if rims && a.base_complete && b.base_complete {
            let r0 = b.length / a.length;
            (r0 * 0.8, r0 * 1.25, 9)
        } else {
            let r0 = b.length / a.length;
            (r0 * 0.05, r0 * 1.2, 25)
        };
        let mut found: Option<(Best, f64, Grid)> = None;
        let try_ratio = |rt: f64, found: &mut Option<(Best, f64, Grid)>| {
            let g = grid_of(a, rt, step);
            if let Some(bb) = best_offset(&g.r, &g.theta, &g.kappa, b, w, anchor(p.shift))
                && found.as_ref().is_none_or(|f| bb.d2 < f.0.d2)
            {
                *found = Some((bb, rt, g));
            }
        };
        let q = (hi / lo).powf(1.0 / (n - 1) as f64);
        for i in 0..n {
            try_ratio(lo * q.powi(i), &mut found);
        }
        let r_best = found.as_ref()?.1;
        let q2 = q.powf(0.25);
        for e in [-2, -1, 1, 2] {
            try_ratio(r_best * q2.powi(e), &mut found);
        }
        let (bb, rt, g) = found?;
        (bb, rt, Some(g))
    };
    let (ar, at, ak) = match &grid {
        Some(g) => (&g.r[..], &g.theta[..], &g.kappa[..]),
        None => (&a.r[..], &a.theta[..], &a.kappa[..]),
    };
    let differs = if !locate {
        None
    } else {
        differs_at(ar, at, ak, b, w, best.offset)
    }
    .map(|(j, term)| {
        // Grid index j ↔ query units j·step / ratio ↔ query sample index.
        let s_units = j as f64 * step / grid_ratio;
        DiffersAt {
            index: (s_units / a.params.step).round() as usize,
            s: s_units * a.unit_mm.unwrap_or(1.0),
            s_in_mm: a.unit_mm.is_some(),
            term,
        }
    });
    Some(Comparison {
        distance: best.d2.max(0.0).sqrt(),
        space,
        scale_ratio: if grid.is_some() {
            grid.as_ref().map_or(1.0, |g| g.ratio)
        } else {
            1.0
        },
        offset: best.offset as f64 * step,
        compared: best.n as f64 * step,
        differs_at: differs,
    })
}

fn compare_diameter(
    a: &Descriptor,
    b: &Descriptor,
    p: &DistanceParams,
    space: Space,
    ratio: f64,
) -> Option<Comparison> {
    if !(a.axis_known && b.axis_known && a.rim && b.rim) || space == Space::FittedScale {
        return None;
    }
    let step = b.params.step;
    let owned;
    let (ad, grid_ratio): (&[f32], f64) =
        if space == Space::Normalised && (a.params.step - step).abs() < 1e-12 {
            (&a.depth_r, 1.0)
        } else {
            owned = resample(&a.depth_r, ratio, step, a.params.step, ratio);
            (&owned, ratio)
        };
    let bd = &b.depth_r;
    if ad.len() < 2 || bd.len() < 2 {
        return None;
    }
    let both_complete = a.base_complete && b.base_complete;
    let k = (p.shift / step).round() as i64;
    let (na, nb) = (ad.len() as i64, bd.len() as i64);
    let mut best: Option<(f64, i64, usize, usize)> = None;
    for o in -k..=k {
        let (mut smin, mut smax) = (0.0f64, 0.0f64);
        let mut worst = (0usize, -1.0f64);
        let mut n = 0usize;
        let j_end = if both_complete {
            nb.max(na + o)
        } else {
            nb.min(na + o)
        };
        for j in o.max(0)..j_end {
            let i = j - o;
            let ra = if i < na { ad[i as usize] as f64 } else { 0.0 };
            let rb = if j < nb { bd[j as usize] as f64 } else { 0.0 };
            smin += ra.min(rb);
            smax += ra.max(rb);
            let rel = (ra - rb).abs();
            if i < na && rel > worst.1 {
                worst = (i as usize, rel);
            }
            n += 1;
        }
        if n >= (na.min(nb) as usize).div_ceil(2) && smax > 0.0 {
            let d = 1.0 - smin / smax;
            if best.is_none_or(|bb| d < bb.0) {
                best = Some((d, o, n, worst.0));
            }
        }
    }
    let (d, o, n, wi) = best?;
    let s_units = wi as f64 * step / grid_ratio;
    Some(Comparison {
        distance: d.max(0.0),
        space,
        scale_ratio: grid_ratio,
        offset: o as f64 * step,
        compared: n as f64 * step,
        differs_at: Some(DiffersAt {
            index: (s_units / a.params.step).round() as usize,
            s: s_units * a.unit_mm.unwrap_or(1.0),
            s_in_mm: a.unit_mm.is_some(),
            term: Term::Diameter,
        }),
    })
}

/// The `top` profiles of `others` nearest to `query` (index into `others`, comparison), in
/// increasing distance, ties by index; `skip` is left out (the query itself). Profiles that
/// cannot be compared are left out. Parallel; the result does not depend on the threads.
pub fn nearest(
    query: &Descriptor,
    others: &[Descriptor],
    p: &DistanceParams,
    top: usize,
    skip: Option<usize>,
) -> Vec<(usize, Comparison)> {
    let mut all: Vec<(usize, f64)> = others
        .par_iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != skip)
        .filter_map(|(i, o)| distance(query, o, p).map(|d| (i, d)))
        .collect();
    let order = |x: &(usize, f64), y: &(usize, f64)| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0));
    if top < all.len() {
        all.select_nth_unstable_by(top, order);
        all.truncate(top);
    }
    all.sort_by(order);
    // Only the nearest are located (where they differ).
    all.into_iter()
        .filter_map(|(i, _)| compare(query, &others[i], p).map(|c| (i, c)))
        .collect()
}

/// A type's score for one find.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TypeScore {
    /// Index of the type.
    pub type_index: usize,
    /// Distance to the type's nearest reference.
    pub distance: f64,
    /// Index of that reference.
    pub reference: usize,
}

/// The nearest type of a find and the next best.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    pub best: TypeScore,
    /// The distance margin: (d₂ − d₁) / d₂ with d₁ the best type's distance and d₂ the next
    /// type's, in [0, 1] (0: a tie, 1: the find equals a reference and no other type is
    /// equally near); None when only one type could be compared.
    pub confidence: Option<f64>,
    /// The next best types, nearest first.
    pub candidates: Vec<TypeScore>,
}

/// Assign `query` to the type of its nearest reference (1-NN by type: each type's distance
/// is that of its nearest reference). `types[i]` is the type of `references[i]`; `skip` is a
/// reference left out (leave-one-out). `candidates` next best types are kept.
pub fn assign(
    query: &Descriptor,
    references: &[Descriptor],
    types: &[usize],
    p: &DistanceParams,
    skip: Option<usize>,
    candidates: usize,
) -> Option<Assignment> {
    let mut all: Vec<(usize, f64)> = references
        .par_iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != skip)
        .filter_map(|(i, o)| distance(query, o, p).map(|d| (i, d)))
        .collect();
    all.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
    let mut per_type: Vec<TypeScore> = Vec::new();
    for (i, d) in all {
        let t = *types.get(i)?;
        if !per_type.iter().any(|s| s.type_index == t) {
            per_type.push(TypeScore {
                type_index: t,
                distance: d,
                reference: i,
            });
        }
    }
    let best = *per_type.first()?;
    let confidence = per_type.get(1).map(|s| {
        if s.distance > 0.0 {
            ((s.distance - best.distance) / s.distance).clamp(0.0, 1.0)
        } else {
            0.0
        }
    });
    Some(Assignment {
        best,
        confidence,
        candidates: per_type.into_iter().skip(1).take(candidates).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::similar::ProfileShape;
    use crate::similar::descriptor::{DescriptorParams, describe};

    /// A bowl: flat base of radius `b` at z = 0, straight-ish wall bulging by `bulge` to the
    /// rim (`rim`, `h`), sampled densely.
    fn bowl(b: f64, rim: f64, h: f64, bulge: f64) -> ProfileShape {
        let mut outer = vec![[0.0, 0.0]];
        for i in 0..=40 {
            outer.push([b * i as f64 / 40.0, 0.0]);
        }
        for i in 1..=200 {
            let t = i as f64 / 200.0;
            let r = b + (rim - b) * t + bulge * (std::f64::consts::PI * t).sin();
            outer.push([r, h * t]);
        }
        outer.dedup();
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

    fn d(s: &ProfileShape) -> Descriptor {
        describe(s, &DescriptorParams::default()).unwrap()
    }

    #[test]
    fn identity_symmetry_and_scale_invariance() {
        let p = DistanceParams::default();
        let a = d(&bowl(30.0, 80.0, 70.0, 6.0));
        let b = d(&bowl(35.0, 80.0, 60.0, 2.0));
        assert!(compare(&a, &a, &p).unwrap().distance < 1e-6);
        let ab = compare(&a, &b, &p).unwrap().distance;
        let ba = compare(&b, &a, &p).unwrap().distance;
        assert!(ab > 0.01);
        assert!((ab - ba).abs() < 1e-6 * ab.max(1.0), "{ab} vs {ba}");
        // The same bowl twice as large: distance 0 normalised, not in absolute.
        let big = d(&bowl(60.0, 160.0, 140.0, 12.0));
        assert!(compare(&a, &big, &p).unwrap().distance < 1e-3);
        let abs = DistanceParams {
            scale: Scale::Absolute,
            ..p
        };
        assert!(compare(&a, &big, &abs).unwrap().distance > 0.1);
        for m in [Method::Profile, Method::Diameter] {
            let q = DistanceParams { method: m, ..p };
            assert!(compare(&a, &big, &q).unwrap().distance < 1e-3, "{m:?}");
        }
    }

    #[test]
    fn distance_grows_with_the_parameter_difference() {
        // A family with one parameter varied (the height): monotone distances.
        let p = DistanceParams::default();
        let base = d(&bowl(30.0, 80.0, 50.0, 4.0));
        let mut last = 0.0;
        for k in 1..8 {
            let other = d(&bowl(30.0, 80.0, 50.0 + 6.0 * k as f64, 4.0));
            let dist = compare(&base, &other, &p).unwrap().distance;
            assert!(dist > last, "k = {k}: {dist} ≤ {last}");
            last = dist;
        }
        let q = DistanceParams {
            method: Method::Diameter,
            ..p
        };
        let mut last = 0.0;
        for k in 1..8 {
            let other = d(&bowl(30.0, 80.0, 50.0 + 6.0 * k as f64, 4.0));
            let dist = compare(&base, &other, &q).unwrap().distance;
            assert!(
                dist > last && dist <= 1.0,
                "diameter k = {k}: {dist} ≤ {last}"
            );
            last = dist;
        }
    }

    #[test]
    fn a_rim_piece_matches_its_vessel_and_reports_where_others_differ() {
        let p = DistanceParams::default();
        let whole = bowl(30.0, 80.0, 70.0, 6.0);
        // The same bowl with a cordon (a raised band) round it at z = 50 mm.
        let mut cordon = whole.clone();
        for q in &mut cordon.outer {
            if q[1] > 0.0 {
                q[0] += 3.0 * (-((q[1] - 50.0) / 4.0).powi(2)).exp();
            }
        }
        let other = d(&cordon);
        // The upper 40 mm of the wall, as a rim sherd preserves it.
        let mut piece = whole.clone();
        piece.outer.retain(|q| q[1] >= 30.0);
        piece.base_complete = false;
        let pd = d(&piece);
        let w = d(&whole);
        let same = compare(&pd, &w, &p).unwrap();
        let diff = compare(&pd, &other, &p).unwrap();
        assert!(same.distance < 0.02, "{}", same.distance);
        assert!(diff.distance > 3.0 * same.distance.max(0.01));
        // They differ most at the cordon, 20 mm below the lip, about 24 mm down the wall.
        let at = diff.differs_at.unwrap();
        assert!(at.s_in_mm && at.s > 16.0 && at.s < 32.0, "{at:?}");
    }

    #[test]
    fn a_rimless_piece_slides_to_where_it_fits() {
        let p = DistanceParams::default();
        let whole = bowl(30.0, 80.0, 70.0, 6.0);
        let mut piece = whole.clone();
        piece.outer.retain(|q| q[1] >= 15.0 && q[1] <= 50.0);
        piece.rim = false;
        piece.base_complete = false;
        let pd = d(&piece);
        let w = d(&whole);
        let c = compare(&pd, &w, &p).unwrap();
        assert_eq!(c.space, Space::TrueSize);
        assert!(c.distance < 0.02, "{c:?}");
        // It sits about 20 mm below the rim along the wall (rim radius 80 mm → 0.25 units).
        assert!(c.offset > 0.15 && c.offset < 0.45, "{}", c.offset);
    }

    #[test]
    fn without_absolute_scale_or_axis_the_scale_is_fitted() {
        let p = DistanceParams::default();
        let a = bowl(30.0, 80.0, 70.0, 6.0);
        let mut drawn = a.clone();
        for q in &mut drawn.outer {
            q[0] *= 2.7;
            q[1] *= 2.7;
        }
        drawn.axis_known = false;
        drawn.mm_per_unit = None;
        let other = bowl(30.0, 80.0, 40.0, -3.0);
        let c = compare(&d(&drawn), &d(&a), &p).unwrap();
        assert_eq!(c.space, Space::FittedScale);
        let c2 = compare(&d(&drawn), &d(&other), &p).unwrap();
        assert!(c.distance < 0.03, "{c:?}");
        assert!(
            c2.distance > 3.0 * c.distance.max(0.01),
            "{} vs {}",
            c2.distance,
            c.distance
        );
    }

    #[test]
    fn nearest_and_assign_are_deterministic_and_skip() {
        let p = DistanceParams::default();
        let refs: Vec<Descriptor> = (0..6)
            .map(|k| d(&bowl(30.0, 80.0, 40.0 + 10.0 * k as f64, 4.0)))
            .collect();
        let types = [0, 1, 1, 1, 2, 2];
        let q = refs[2].clone();
        let n = nearest(&q, &refs, &p, 3, Some(2));
        assert_eq!(n.len(), 3);
        assert!(n.iter().all(|(i, _)| *i != 2));
        assert!(n.windows(2).all(|w| w[0].1.distance <= w[1].1.distance));
        let a = assign(&q, &refs, &types, &p, None, 2).unwrap();
        assert_eq!(a.best.type_index, 1);
        assert_eq!(a.confidence, Some(1.0));
        let loo = assign(&q, &refs, &types, &p, Some(2), 2).unwrap();
        assert_eq!(
            loo.best.type_index, 1,
            "both its neighbours are of its type"
        );
        assert!(loo.confidence.unwrap() > 0.0 && loo.confidence.unwrap() < 1.0);
        assert_eq!(loo.candidates.len(), 2);
        assert!(Method::parse("bogus").is_err());
    }
}
