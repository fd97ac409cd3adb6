//! The rotational axis of vessels and sherds.
//!
//! # Method
//!
//! The normal lines of a surface of revolution all meet its axis. [`fit_axis`] estimates the
//! axis from oriented samples (position + unit normal + area weight) in four stages:
//!
//! 1. **Samples.** For a triangle mesh: every referenced vertex with its area-weighted normal,
//!    smoothed by repeated one-ring averaging to about [`AxisParams::smoothing_mm`] (smoothing
//!    keeps a normal in its meridian plane by symmetry, so it removes noise without biasing
//!    the axis); the weight is a third of the incident face area. For a point cloud
//!    (`mesh.normals` present, no triangles) the given normals with unit weights. At most
//!    [`AxisParams::max_samples`] samples are kept (a fixed stride).
//! 2. **Starts.** The three eigenvectors of the Schur complement of the Pottmann–Wallner
//!    linear line complex (Plücker coordinates `(x × n, n)` of the normal lines), a search
//!    over [`AxisParams::search_directions`] directions of the hemisphere scored by the
//!    angle-normalised cost (axis point solved linearly per direction), and the principal
//!    axes of the samples.
//! 3. **Refinement.** Levenberg–Marquardt over 4 degrees of freedom on the angle residual
//!    `e = n · (c × (x − a)) / |c × (x − a)|` (the sine of the angle between the normal and
//!    the meridian plane through the sample), with Tukey biweights from a MAD scale in an
//!    IRLS loop, so fracture faces, handles and decoration are ignored. The best start by the
//!    trimmed, angle-normalised cost `Σ w min(e², τ²) / Σ w |n⊥|²` wins.
//! 4. **Confidence.** A patch bootstrap: samples are grouped in spatial cells, cells are
//!    resampled with replacement and the fit is refined again; the spread of the replicate
//!    axes gives an approximate 90 % bound on the direction (degrees) and on the axis
//!    position at the samples' centroid (mm).
//!
//! Everything is in millimetres (radians inside, degrees in the results), deterministic (fixed
//! summation order, a seeded generator, rayon only over independent candidates and
//! replicates whose results are collected in order).

use glam::{DVec3, Vec3A};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;

/// Parameters of [`fit_axis`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AxisParams {
    /// Radius (mm) over which vertex normals are averaged before fitting (meshes only).
    pub smoothing_mm: f64,
    /// Most samples used (vertices beyond are skipped with a fixed stride).
    pub max_samples: usize,
    /// Directions of the hemisphere tried as starts.
    pub search_directions: usize,
    /// Bootstrap replicates for the confidence (0: no confidence, reported as NaN).
    pub bootstrap: usize,
    /// Cell size of the bootstrap patches (mm); 0 picks 1/6 of the bounding-box diagonal.
    pub bootstrap_cell_mm: f64,
    /// Seed of the bootstrap resampling.
    pub seed: u64,
    /// Objects whose bounding-box diagonal is below this (mm) are flagged `too_small`.
    pub min_size_mm: f64,
    /// Robust residual scale (degrees) above which the object is `not_a_vessel`. Measured:
    /// scanned vessels 0.5–1.4° (Google Scanned Objects bowl, plate, ramekin), real sherd
    /// point clouds with fracture faces 2.3–3.2° (AAFR pot), non-vessels 12–24° (busts and a
    /// skull), a triaxial ellipsoid 28°.
    pub max_residual_deg: f64,
}

impl Default for AxisParams {
    fn default() -> Self {
        AxisParams {
            smoothing_mm: 2.0,
            max_samples: 60_000,
            search_directions: 600,
            bootstrap: 10,
            bootstrap_cell_mm: 0.0,
            seed: 0x5eed,
            min_size_mm: 20.0,
            max_residual_deg: 5.0,
        }
    }
}

/// Hard cases of orientation (serialised in snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrientFlag {
    /// Almost all normals are parallel: the axis direction is the normal, its position is
    /// undetermined (point = centroid).
    NearFlat,
    /// The normal lines almost all pass through one point: any axis through it fits.
    NearSpherical,
    /// Almost all normals are perpendicular to the axis: heights and the base are weakly
    /// determined by the shape.
    NearCylindrical,
    /// A partial find dominated by a surface perpendicular to the axis (a base fragment).
    BaseSherd,
    /// Fewer samples or a smaller extent than the parameters ask for.
    TooSmall,
    /// The surface is not a surface of revolution; the orientation comes from principal axes.
    NotAVessel,
}

/// Errors of the axis and orientation fits.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrientError {
    /// The mesh has no vertices.
    #[error("the mesh is empty")]
    Empty,
    /// A point cloud without normals.
    #[error("a point cloud needs per-vertex normals for the axis fit")]
    NoNormals,
    /// Too few usable samples (vertices with a normal and a finite position).
    #[error("too few usable samples for an axis fit: {found} (need at least {needed})")]
    TooFewSamples { found: usize, needed: usize },
    /// Non-finite coordinates or a zero extent.
    #[error("degenerate input: {0}")]
    Degenerate(String),
}

/// The fitted axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisFit {
    /// A point of the axis (scan coordinates, mm): the foot of the samples' centroid.
    pub point: DVec3,
    /// Unit direction of the axis (sign arbitrary here; [`super::base::orient`] makes it point
    /// from the base to the mouth).
    pub direction: DVec3,
    /// Robust RMS distance (mm) between the normal lines and the axis, weighted by area and
    /// by the squared sine of the normal's angle to the axis.
    pub rms_mm: f64,
    /// Robust scale (MAD) of the angle residual, degrees.
    pub residual_deg: f64,
    /// Approximate 90 % bound of the direction error from the bootstrap (degrees; NaN without
    /// bootstrap).
    pub confidence_deg: f64,
    /// Approximate 90 % bound of the axis position at the samples' centroid (mm; NaN without
    /// bootstrap).
    pub offset_confidence_mm: f64,
    /// Fraction of the sample weight the robust fit keeps.
    pub inlier_fraction: f64,
    /// Angular coverage of the samples around the axis (degrees, 5° bins; 360 for complete
    /// vessels).
    pub coverage_deg: f64,
    /// Number of samples used.
    pub samples: usize,
    /// The hard cases met (sorted, no duplicates).
    pub flags: Vec<OrientFlag>,
}

/// One oriented sample in normalised coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sample {
    pub x: DVec3,
    pub n: DVec3,
    pub w: f64,
}

/// Samples in normalised coordinates: `x_world = centre + scale · x`.
pub(crate) struct SampleSet {
    /// Samples with smoothed normals (starts, flags).
    pub samples: Vec<Sample>,
    /// The same samples with unsmoothed normals (final refinement, bootstrap).
    pub fine: Vec<Sample>,
    pub centre: DVec3,
    pub scale: f64,
    pub diag_mm: f64,
}

const MIN_SAMPLES: usize = 12;

/// Area-weighted vertex normals smoothed by `iterations` one-ring averages, and vertex areas.
fn mesh_normals(mesh: &Mesh, iterations: usize) -> (Vec<DVec3>, Vec<DVec3>, Vec<f64>) {
    let nv = mesh.positions.len();
    let valid: Vec<[usize; 3]> = mesh
        .triangles
        .par_iter()
        .filter(|t| t.iter().all(|&i| (i as usize) < nv))
        .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
        .collect();
    // vertex → incident triangles (in triangle order, so that every vertex sums its
    // triangles in the same order as a sequential scatter would: deterministic, parallel)
    let mut start = vec![0u32; nv + 1];
    for t in &valid {
        for &i in t {
            start[i + 1] += 1;
        }
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut incident = vec![0u32; start[nv] as usize];
    for (k, t) in valid.iter().enumerate() {
        for &i in t {
            incident[fill[i] as usize] = k as u32;
            fill[i] += 1;
        }
    }
    // area-weighted face normals (non-finite ones skipped) and a third of the face area
    let faces: Vec<Option<(DVec3, f64)>> = valid
        .par_iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i]);
            let f = (b - a).cross(c - a);
            f.is_finite().then(|| (f, 0.5 * f.length() / 3.0))
        })
        .collect();
    let (normals, area): (Vec<DVec3>, Vec<f64>) = (0..nv)
        .into_par_iter()
        .map(|i| {
            let (mut n, mut ar) = (DVec3::ZERO, 0.0);
            for &k in &incident[start[i] as usize..start[i + 1] as usize] {
                if let Some((f, a)) = faces[k as usize] {
                    n += f;
                    ar += a;
                }
            }
            (n.normalize_or_zero(), ar)
        })
        .unzip();
    let raw = normals.clone();
    if iterations == 0 {
        return (raw, normals, area);
    }
    // The passes run in single precision (half the memory traffic; the smoothed normals
    // only need to be good to far below the scan noise), in the same fixed order.
    let vt: Vec<[u32; 3]> = valid
        .iter()
        .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
        .collect();
    let mut cur: Vec<Vec3A> = normals.iter().map(|n| n.as_vec3a()).collect();
    let mut next = vec![Vec3A::ZERO; nv];
    let mut tri_sum = vec![Vec3A::ZERO; vt.len()];
    for _ in 0..iterations {
        tri_sum
            .par_iter_mut()
            .zip(vt.par_iter())
            .for_each(|(s, t)| *s = cur[t[0] as usize] + cur[t[1] as usize] + cur[t[2] as usize]);
        next.par_iter_mut().enumerate().for_each(|(i, n)| {
            let mut acc = Vec3A::ZERO;
            for &k in &incident[start[i] as usize..start[i + 1] as usize] {
                acc += tri_sum[k as usize];
            }
            *n = acc.normalize_or_zero();
        });
        std::mem::swap(&mut cur, &mut next);
    }
    let normals: Vec<DVec3> = cur
        .par_iter()
        .map(|n| n.as_dvec3().normalize_or_zero())
        .collect();
    (raw, normals, area)
}

/// Mean edge length of the mesh (mm), 0 without triangles.
fn mean_edge(mesh: &Mesh) -> f64 {
    let nv = mesh.positions.len();
    let (mut sum, mut count) = (0.0, 0usize);
    for t in mesh.triangles.iter().step_by(7) {
        if t.iter().any(|&i| i as usize >= nv) {
            continue;
        }
        for k in 0..3 {
            let d = mesh.positions[t[k] as usize].distance(mesh.positions[t[(k + 1) % 3] as usize]);
            if d.is_finite() {
                sum += d;
                count += 1;
            }
        }
    }
    if count == 0 { 0.0 } else { sum / count as f64 }
}

/// Normals of a point cloud averaged over the neighbours within `radius` (mm), with weights
/// `1 − d²/radius²` and each neighbour's sign flipped to agree with the point's own normal
/// (scanner normals are often unoriented). A uniform grid of cell `radius`; points whose
/// average vanishes keep their own normal. `radius <= 0` returns the given normals.
fn cloud_normals(pts: &[(DVec3, DVec3)], radius: f64) -> Vec<DVec3> {
    if radius.is_nan() || radius <= 0.0 || pts.len() < 2 {
        return pts.iter().map(|p| p.1).collect();
    }
    let key = |p: DVec3| (p / radius).floor().as_i64vec3().to_array();
    let mut order: Vec<([i64; 3], u32)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p.0), i as u32))
        .collect();
    order.sort_unstable();
    // cell → range in `order`
    let mut cells: std::collections::HashMap<[i64; 3], (usize, usize)> =
        std::collections::HashMap::new();
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j < order.len() && order[j].0 == order[i].0 {
            j += 1;
        }
        cells.insert(order[i].0, (i, j));
        i = j;
    }
    let r2 = radius * radius;
    pts.par_iter()
        .map(|&(p, n)| {
            let k = key(p);
            let mut acc = DVec3::ZERO;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(&(lo, hi)) = cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) else {
                            continue;
                        };
                        for &(_, j) in &order[lo..hi] {
                            let (q, m) = pts[j as usize];
                            let d2 = p.distance_squared(q);
                            if d2 < r2 {
                                let w = 1.0 - d2 / r2;
                                acc += if m.dot(n) < 0.0 { -m * w } else { m * w };
                            }
                        }
                    }
                }
            }
            acc.try_normalize().unwrap_or(n)
        })
        .collect()
}

/// Build the oriented, normalised samples of a mesh or point cloud.
pub(crate) fn samples(mesh: &Mesh, params: &AxisParams) -> Result<SampleSet, OrientError> {
    if mesh.positions.is_empty() {
        return Err(OrientError::Empty);
    }
    // (position, smoothed normal, fine normal, weight)
    let raw: Vec<(DVec3, DVec3, DVec3, f64)> = if !mesh.triangles.is_empty() {
        let edge = mean_edge(mesh);
        let iterations = if edge > 0.0 {
            ((params.smoothing_mm.max(0.0) / edge).powi(2).round() as usize).min(40)
        } else {
            1
        };
        let (fine, normals, area) = mesh_normals(mesh, iterations);
        mesh.positions
            .iter()
            .zip(normals.iter().zip(fine.iter().zip(&area)))
            .filter(|(p, (n, (f, a)))| {
                p.is_finite() && n.length_squared() > 0.5 && f.length_squared() > 0.5 && **a > 0.0
            })
            .map(|(p, (n, (f, a)))| (*p, *n, *f, *a))
            .collect()
    } else {
        let normals = mesh.normals.as_ref().ok_or(OrientError::NoNormals)?;
        let given: Vec<(DVec3, DVec3)> = mesh
            .positions
            .iter()
            .zip(normals)
            .filter_map(|(p, n)| {
                let n = n.as_dvec3().try_normalize()?;
                p.is_finite().then_some((*p, n))
            })
            .collect();
        let smooth = cloud_normals(&given, params.smoothing_mm);
        given
            .iter()
            .zip(smooth)
            .map(|(&(p, n), s)| (p, s, n, 1.0))
            .collect()
    };
    if raw.len() < MIN_SAMPLES {
        return Err(OrientError::TooFewSamples {
            found: raw.len(),
            needed: MIN_SAMPLES,
        });
    }
    let stride = raw.len().div_ceil(params.max_samples.max(MIN_SAMPLES));
    let raw: Vec<_> = raw.into_iter().step_by(stride.max(1)).collect();
    let wsum: f64 = raw.iter().map(|s| s.3).sum();
    let centre = raw.iter().map(|s| s.0 * s.3).sum::<DVec3>() / wsum;
    let var = raw
        .iter()
        .map(|s| (s.0 - centre).length_squared() * s.3)
        .sum::<f64>()
        / wsum;
    let scale = var.sqrt();
    if !(scale.is_finite() && scale > 1e-9) {
        return Err(OrientError::Degenerate("all samples coincide".into()));
    }
    let (lo, hi) = raw.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), s| (lo.min(s.0), hi.max(s.0)),
    );
    let make = |fine: bool| -> Vec<Sample> {
        raw.iter()
            .map(|s| Sample {
                x: (s.0 - centre) / scale,
                n: if fine { s.2 } else { s.1 },
                w: s.3 / wsum * raw.len() as f64,
            })
            .collect()
    };
    Ok(SampleSet {
        samples: make(false),
        fine: make(true),
        centre,
        scale,
        diag_mm: (hi - lo).length(),
    })
}

// ---------------------------------------------------------------------------------------
// Small linear algebra

/// Eigen-decomposition of a symmetric 3×3 matrix (cyclic Jacobi): eigenvalues ascending with
/// unit eigenvectors.
pub(crate) fn sym_eigen3(m: [[f64; 3]; 3]) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..60 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for (k, (x, y)) in rp.iter().zip(&rq).enumerate() {
                a[p][k] = c * x - s * y;
                a[q][k] = s * x + c * y;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let vals = [a[idx[0]][idx[0]], a[idx[1]][idx[1]], a[idx[2]][idx[2]]];
    let vecs = idx.map(|i| DVec3::new(v[0][i], v[1][i], v[2][i]).normalize_or_zero());
    (vals, vecs)
}

fn outer(a: DVec3, b: DVec3) -> [[f64; 3]; 3] {
    let (a, b) = (a.to_array(), b.to_array());
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[i] * b[j];
        }
    }
    m
}

fn add3(m: &mut [[f64; 3]; 3], o: [[f64; 3]; 3], w: f64) {
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] += w * o[i][j];
        }
    }
}

fn mul3(m: &[[f64; 3]; 3], v: DVec3) -> DVec3 {
    let r = |i: usize| m[i][0] * v.x + m[i][1] * v.y + m[i][2] * v.z;
    DVec3::new(r(0), r(1), r(2))
}

/// Pseudo-inverse of a symmetric 3×3 matrix (eigenvalues below `rel` × the largest dropped).
fn pinv3(m: [[f64; 3]; 3], rel: f64) -> [[f64; 3]; 3] {
    let (vals, vecs) = sym_eigen3(m);
    let top = vals[2].abs().max(1e-300);
    let mut out = [[0.0; 3]; 3];
    for k in 0..3 {
        if vals[k].abs() > rel * top {
            add3(&mut out, outer(vecs[k], vecs[k]), 1.0 / vals[k]);
        }
    }
    out
}

/// Solve a small dense system by Gaussian elimination with partial pivoting.
fn solve<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    for col in 0..N {
        let piv = (col..N).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..N {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col];
            for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let s: f64 = (i + 1..N).map(|k| a[i][k] * x[k]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Two unit vectors completing `c` to an orthonormal basis (deterministic).
pub(crate) fn basis(c: DVec3) -> (DVec3, DVec3) {
    super::frame::orthonormal_basis(c)
}

/// Tukey biweight of every sample's residual for the axis `(a, c)`, times its own weight.
fn robust_weights(samples: &[Sample], a: DVec3, c: DVec3, k: f64) -> Vec<f64> {
    samples
        .iter()
        .map(|s| {
            let (e, _, rw, _) = resid(s, a, c);
            s.w * rw * tukey(e, k)
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *m
}

// ---------------------------------------------------------------------------------------
// Residuals and costs

/// Samples closer to the axis than this (normalised units) are down-weighted: their angle
/// residual is ill-conditioned.
const R0: f64 = 0.02;

/// `(e, |n⊥|², near-axis weight, r)` of one sample for the axis `(a, c)`.
#[inline]
fn resid(s: &Sample, a: DVec3, c: DVec3) -> (f64, f64, f64, f64) {
    let q = c.cross(s.x - a);
    let r2 = q.length_squared();
    let nc = s.n.dot(c);
    let np2 = (1.0 - nc * nc).max(0.0);
    if r2 < 1e-24 {
        return (0.0, np2, 0.0, 0.0);
    }
    let r = r2.sqrt();
    (s.n.dot(q) / r, np2, r2 / (r2 + R0 * R0), r)
}

/// The angle residual `e` of [`resid`] and its derivatives along the 4 parameters of
/// [`refine`]'s steps at zero: the direction tilted along `t1` and `t2` (`c + t1 p0 + t2 p1`,
/// normalised) and the point moved along them (`a + t1 p2 + t2 p3`). With `q = c × (x − a)`,
/// `r = |q|`: `de = n·dq / r − e (q·dq) / r²`, `dq = dc × (x − a) − c × da`. `None` on the
/// axis (where [`resid`] gives 0).
#[inline]
fn resid_jacobian(s: &Sample, a: DVec3, c: DVec3, t1: DVec3, t2: DVec3) -> Option<(f64, [f64; 4])> {
    let xa = s.x - a;
    let q = c.cross(xa);
    let r2 = q.length_squared();
    if r2 < 1e-24 {
        return None;
    }
    let r = r2.sqrt();
    let e = s.n.dot(q) / r;
    let dqs = [t1.cross(xa), t2.cross(xa), -c.cross(t1), -c.cross(t2)];
    let j = dqs.map(|dq| s.n.dot(dq) / r - e * q.dot(dq) / r2);
    Some((e, j))
}

/// Tukey biweight for residual `e` and tuning constant `k`.
#[inline]
fn tukey(e: f64, k: f64) -> f64 {
    let u = e / k;
    if u.abs() >= 1.0 {
        0.0
    } else {
        (1.0 - u * u).powi(2)
    }
}

/// Trimmed, angle-normalised cost `Σ w min(e², τ²) / Σ w |n⊥|²`.
fn score(samples: &[Sample], a: DVec3, c: DVec3, tau: f64) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for s in samples {
        let (e, np2, rw, _) = resid(s, a, c);
        num += s.w * rw * (e * e).min(tau * tau);
        den += s.w * rw * np2;
    }
    if den > 1e-12 {
        num / den
    } else {
        f64::INFINITY
    }
}

/// The axis point (⊥ `c` through the origin's foot) minimising the angle residual for a fixed
/// direction: weighted linear least squares, reweighted by 1/r² twice.
fn solve_point(samples: &[Sample], c: DVec3, start: Option<DVec3>) -> Option<DVec3> {
    let (t1, t2) = basis(c);
    let mut a = start.map(|a| a - c * a.dot(c));
    for _ in 0..3 {
        let (mut m, mut b) = ([[0.0; 2]; 2], [0.0; 2]);
        for s in samples {
            let nc = s.n.cross(c);
            let g = [nc.dot(t1), nc.dot(t2)];
            let rhs = s.n.dot(c.cross(s.x));
            let wr = match a {
                Some(a) => {
                    let r2 = c.cross(s.x - a).length_squared();
                    s.w / (r2 + R0 * R0)
                }
                None => s.w,
            };
            for i in 0..2 {
                for j in 0..2 {
                    m[i][j] += wr * g[i] * g[j];
                }
                b[i] += wr * g[i] * rhs;
            }
        }
        let tr = m[0][0] + m[1][1];
        m[0][0] += 1e-9 * tr + 1e-300;
        m[1][1] += 1e-9 * tr + 1e-300;
        let x = solve(m, b)?;
        a = Some(t1 * x[0] + t2 * x[1]);
    }
    a
}

/// Result of a robust refinement, normalised coordinates.
#[derive(Debug, Clone, Copy)]
struct Refined {
    a: DVec3,
    c: DVec3,
    /// MAD scale of the angle residual.
    sigma: f64,
}

/// Robust scale of the angle residual (1.4826 · median |e|).
fn mad_scale(samples: &[Sample], a: DVec3, c: DVec3) -> f64 {
    let v: Vec<f64> = samples
        .iter()
        .filter_map(|s| {
            let (e, _, rw, _) = resid(s, a, c);
            (rw > 0.5).then_some(e.abs())
        })
        .collect();
    (1.4826 * median(v)).max(2e-5)
}

/// The weighted cost `Σ w e²` at the axis `(a, c)` and its Gauss–Newton normal equations
/// (`JᵀWJ`, `JᵀWe`) over the 4 step parameters of [`refine`], in one pass.
fn normal_equations(
    samples: &[Sample],
    weights: &[f64],
    a: DVec3,
    c: DVec3,
) -> (f64, [[f64; 4]; 4], [f64; 4]) {
    let (t1, t2) = basis(c);
    let mut cost = 0.0;
    let mut hm = [[0.0; 4]; 4];
    let mut g = [0.0; 4];
    for (s, &w) in samples.iter().zip(weights) {
        if w == 0.0 {
            continue;
        }
        let Some((e, j)) = resid_jacobian(s, a, c, t1, t2) else {
            continue;
        };
        cost += w * e * e;
        for p in 0..4 {
            let wj = w * j[p];
            for q in p..4 {
                hm[p][q] += wj * j[q];
            }
            g[p] += wj * e;
        }
    }
    let hm: [[f64; 4]; 4] =
        std::array::from_fn(|p| std::array::from_fn(|q| if q < p { hm[q][p] } else { hm[p][q] }));
    (cost, hm, g)
}

/// IRLS with Tukey weights around Levenberg–Marquardt steps over 4 DOF. Each trial point is
/// evaluated once: its cost and, for the next step, its normal equations.
fn refine(
    samples: &[Sample],
    a0: DVec3,
    c0: DVec3,
    outer_iters: usize,
    lm_iters: usize,
) -> Refined {
    let mut c = c0.normalize();
    let mut a = a0 - c * a0.dot(c);
    let mut sigma = mad_scale(samples, a, c);
    for _ in 0..outer_iters {
        let k = 4.685 * sigma;
        let weights = robust_weights(samples, a, c, k);
        let mut lambda = 1e-3;
        let (mut cost, mut hm, mut g) = normal_equations(samples, &weights, a, c);
        for _ in 0..lm_iters {
            let (t1, t2) = basis(c);
            let at = |p: [f64; 4]| -> (DVec3, DVec3) {
                let cc = (c + t1 * p[0] + t2 * p[1]).normalize();
                (a + t1 * p[2] + t2 * p[3], cc)
            };
            let mut improved = false;
            for _ in 0..8 {
                let mut m = hm;
                for (p, row) in m.iter_mut().enumerate() {
                    row[p] += lambda * hm[p][p] + 1e-18;
                }
                let Some(step) = solve(m, g.map(|x| -x)) else {
                    lambda *= 10.0;
                    continue;
                };
                // converged: a step this small changes nothing that is reported
                if step.iter().map(|x| x * x).sum::<f64>() < 1e-22 {
                    break;
                }
                let (na, nc) = at(step);
                let na = na - nc * na.dot(nc);
                let (ncost, nhm, ng) = normal_equations(samples, &weights, na, nc);
                if ncost.is_finite() && ncost <= cost {
                    a = na;
                    c = nc;
                    cost = ncost;
                    hm = nhm;
                    g = ng;
                    lambda = (lambda / 3.0).max(1e-9);
                    improved = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved {
                break;
            }
        }
        sigma = mad_scale(samples, a, c);
    }
    Refined { a, c, sigma }
}

/// Pottmann–Wallner linear line complex: the three eigenvectors of the Schur complement
/// `S = A − B D⁺ Bᵀ` of `M = Σ w m mᵀ`, `m = (x × n, n)`, each with its axis point
/// `c × c̄`, `c̄ = −D⁺ Bᵀ c`. Returns `(eigenvalues, [(point, direction)])`.
fn pottmann(samples: &[Sample]) -> ([f64; 3], [(DVec3, DVec3); 3]) {
    let (mut am, mut bm, mut dm) = ([[0.0; 3]; 3], [[0.0; 3]; 3], [[0.0; 3]; 3]);
    for s in samples {
        let l = s.x.cross(s.n);
        add3(&mut am, outer(l, l), s.w);
        add3(&mut bm, outer(l, s.n), s.w);
        add3(&mut dm, outer(s.n, s.n), s.w);
    }
    let dp = pinv3(dm, 1e-9);
    // S = A − B D⁺ Bᵀ
    let mut sm = am;
    for i in 0..3 {
        for j in 0..3 {
            let mut v = 0.0;
            for k in 0..3 {
                for l in 0..3 {
                    v += bm[i][k] * dp[k][l] * bm[j][l];
                }
            }
            sm[i][j] -= v;
        }
    }
    let (vals, vecs) = sym_eigen3(sm);
    let bt = |c: DVec3| -> DVec3 {
        DVec3::new(
            bm[0][0] * c.x + bm[1][0] * c.y + bm[2][0] * c.z,
            bm[0][1] * c.x + bm[1][1] * c.y + bm[2][1] * c.z,
            bm[0][2] * c.x + bm[1][2] * c.y + bm[2][2] * c.z,
        )
    };
    let out = vecs.map(|c| {
        let cbar = -mul3(&dp, bt(c));
        (c.cross(cbar), c)
    });
    (vals, out)
}

/// Weighted scatter matrices: of the normals (trace 1) and of the positions.
fn scatters(samples: &[Sample]) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
    let (mut nn, mut xx) = ([[0.0; 3]; 3], [[0.0; 3]; 3]);
    let mut wsum = 0.0;
    for s in samples {
        add3(&mut nn, outer(s.n, s.n), s.w);
        add3(&mut xx, outer(s.x, s.x), s.w);
        wsum += s.w;
    }
    for m in [&mut nn, &mut xx] {
        for row in m.iter_mut() {
            for v in row.iter_mut() {
                *v /= wsum.max(1e-300);
            }
        }
    }
    (nn, xx)
}

/// Fibonacci directions on the upper hemisphere.
fn hemisphere(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// The point of least squared distance to all normal lines and that RMS distance
/// (normalised units), with weights `weights`.
fn sphere_centre(samples: &[Sample], weights: &[f64]) -> Option<(DVec3, f64)> {
    let (mut m, mut b) = ([[0.0; 3]; 3], DVec3::ZERO);
    let mut wsum = 0.0;
    for (s, &w) in samples.iter().zip(weights) {
        let mut p = outer(s.n, s.n);
        for (i, row) in p.iter_mut().enumerate() {
            for v in row.iter_mut() {
                *v = -*v;
            }
            row[i] += 1.0;
        }
        add3(&mut m, p, w);
        b += mul3(&p, s.x) * w;
        wsum += w;
    }
    let x = solve(m, b.to_array())?;
    let c = DVec3::from_array(x);
    let mut ss = 0.0;
    for (s, &w) in samples.iter().zip(weights) {
        let d = s.x - c;
        ss += w * (d - s.n * d.dot(s.n)).length_squared();
    }
    Some((c, (ss / wsum.max(1e-300)).sqrt()))
}

/// A small deterministic generator (SplitMix64).
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// The best axis over all starts, normalised coordinates.
fn best_axis(set: &SampleSet, params: &AxisParams) -> Refined {
    let samples = &set.samples;
    let sub_stride = samples.len().div_ceil(5000).max(1);
    let sub: Vec<Sample> = samples.iter().step_by(sub_stride).copied().collect();

    let mut starts: Vec<(DVec3, DVec3)> = Vec::new();
    let (_, pw) = pottmann(samples);
    starts.extend(pw.iter().copied());
    // direction search on the subsample
    let dirs = hemisphere(params.search_directions.max(8));
    let scored: Vec<(f64, DVec3, DVec3)> = dirs
        .par_iter()
        .map(|&c| match solve_point(&sub, c, None) {
            Some(a) => (score(&sub, a, c, 0.1), a, c),
            None => (f64::INFINITY, DVec3::ZERO, c),
        })
        .collect();
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&i, &j| scored[i].0.total_cmp(&scored[j].0).then(i.cmp(&j)));
    let mut taken: Vec<DVec3> = Vec::new();
    for &i in &order {
        if taken.len() >= 3 || !scored[i].0.is_finite() {
            break;
        }
        let c = scored[i].2;
        if taken.iter().all(|t| t.dot(c).abs() < 0.99) {
            taken.push(c);
            starts.push((scored[i].1, c));
        }
    }
    let (_, xx) = scatters(samples);
    let (_, pca) = sym_eigen3(xx);
    for c in pca {
        if let Some(a) = solve_point(samples, c, None) {
            starts.push((a, c));
        }
    }
    starts.retain(|(a, c)| a.is_finite() && c.is_finite() && c.length_squared() > 0.5);

    // quick refinement of every start on the subsample
    let quick: Vec<Refined> = starts
        .par_iter()
        .map(|&(a, c)| {
            let a = solve_point(&sub, c, Some(a)).unwrap_or(a);
            refine(&sub, a, c, 3, 6)
        })
        .collect();
    let tau_q = quick
        .iter()
        .map(|r| r.sigma)
        .fold(f64::INFINITY, f64::min)
        .max(1e-3)
        * 3.0;
    let mut ranked: Vec<(f64, usize)> = quick
        .iter()
        .enumerate()
        .map(|(i, r)| (score(&sub, r.a, r.c, tau_q), i))
        .collect();
    ranked.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let mut finalists: Vec<Refined> = Vec::new();
    for &(_, i) in &ranked {
        if finalists.len() >= 2 {
            break;
        }
        let r = quick[i];
        if finalists.iter().all(|f| f.c.dot(r.c).abs() < 0.9995) {
            finalists.push(r);
        }
    }
    let fine = &set.fine;
    let full: Vec<Refined> = finalists
        .par_iter()
        .map(|r| {
            let r = refine(samples, r.a, r.c, 2, 8);
            refine(fine, r.a, r.c, 4, 10)
        })
        .collect();
    let tau = full
        .iter()
        .map(|r| r.sigma)
        .fold(f64::INFINITY, f64::min)
        .max(1e-3)
        * 3.0;
    full.into_iter()
        .map(|r| (score(fine, r.a, r.c, tau), r))
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|x| x.1)
        .unwrap_or(Refined {
            a: DVec3::ZERO,
            c: DVec3::Z,
            sigma: 1.0,
        })
}

/// Fit the rotational axis of a vessel or sherd (see the module documentation for the
/// method). Works on triangle meshes and on point clouds with normals.
///
/// Errors: an empty mesh, a point cloud without normals, fewer than 12 usable samples, or
/// coincident points. Degenerate shapes (plane, sphere, non-vessels) give a flagged result.
pub fn fit_axis(mesh: &Mesh, params: &AxisParams) -> Result<AxisFit, OrientError> {
    let set = samples(mesh, params)?;
    Ok(fit_samples(&set, params))
}

/// A partial find with a base region: the surface ⟂ the axis (normals within 15° of it)
/// nearer the axis than the lower quartile of the other surface's radii (a base lies inside
/// the wall; horizontal break faces and flat lips lie on it) holds more than 8 % of the area,
/// or the surface ⟂ the axis holds more than 30 % of it in all. Measured (inner fraction):
/// the base sherd KBS-G21-2 15 %; the rim and body sherds of the sample archive ≤ 1 %;
/// synthetic body sherds (30°–120° wide, with horizontal break faces) 2.7–5 %.
fn is_base_sherd(samples: &[Sample], a: DVec3, c: DVec3, wtot: f64) -> bool {
    let rows: Vec<(bool, f64, f64)> = samples
        .iter()
        .map(|s| {
            let d = s.x - a;
            let r = (d - c * d.dot(c)).length();
            (s.n.dot(c).abs() > 0.966, r, s.w)
        })
        .collect();
    let mut other: Vec<(f64, f64)> = rows.iter().filter(|x| !x.0).map(|x| (x.1, x.2)).collect();
    let fw: f64 = rows.iter().filter(|x| x.0).map(|x| x.2).sum();
    if fw > 0.3 * wtot {
        return true;
    }
    if other.is_empty() {
        return false;
    }
    other.sort_by(|x, y| x.0.total_cmp(&y.0));
    let ow: f64 = other.iter().map(|x| x.1).sum();
    let mut acc = 0.0;
    let mut q25 = other[0].0;
    for &(r, w) in &other {
        acc += w;
        q25 = r;
        if acc >= 0.25 * ow {
            break;
        }
    }
    let inner: f64 = rows.iter().filter(|x| x.0 && x.1 < q25).map(|x| x.2).sum();
    inner > 0.08 * wtot
}

/// [`fit_axis`] on prepared samples.
pub(crate) fn fit_samples(set: &SampleSet, params: &AxisParams) -> AxisFit {
    let samples = &set.samples;
    let mut flags = Vec::new();
    if set.diag_mm < params.min_size_mm || samples.len() < 200 {
        flags.push(OrientFlag::TooSmall);
    }
    let (nn, xx) = scatters(samples);
    let (nvals, nvecs) = sym_eigen3(nn);
    let (_, pca) = sym_eigen3(xx);
    let to_world = |a: DVec3| set.centre + a * set.scale;

    if nvals[2] > 0.9985 {
        // a plane (or nearly): every axis parallel to the normal fits
        flags.push(OrientFlag::NearFlat);
        flags.sort();
        return AxisFit {
            point: set.centre,
            direction: nvecs[2],
            rms_mm: f64::NAN,
            residual_deg: f64::NAN,
            confidence_deg: f64::NAN,
            offset_confidence_mm: f64::NAN,
            inlier_fraction: 1.0,
            coverage_deg: 0.0,
            samples: samples.len(),
            flags,
        };
    }

    let best = best_axis(set, params);
    let (a, c) = (best.a, best.c);
    // statistics and flags on the smoothed normals (their residual is the shape's, less noise)
    let sigma_s = mad_scale(samples, a, c);
    let k = 4.685 * sigma_s;
    let weights = robust_weights(samples, a, c, k);
    let wtot: f64 = samples.iter().map(|s| s.w).sum();
    let (mut num, mut den, mut wkeep, mut along) = (0.0, 0.0, 0.0, 0.0);
    let mut bins = [0.0f64; 72];
    let (t1, t2) = basis(c);
    for (s, &w) in samples.iter().zip(&weights) {
        let (e, np2, _, r) = resid(s, a, c);
        num += w * (e * r).powi(2);
        den += w * np2;
        if w > 0.0 {
            wkeep += s.w;
        }
        along += s.w * s.n.dot(c).powi(2);
        let d = s.x - a;
        let th = d.dot(t2).atan2(d.dot(t1));
        let b = (((th + std::f64::consts::PI) / std::f64::consts::TAU * 72.0) as usize).min(71);
        bins[b] += s.w;
    }
    let rms_mm = if den > 0.0 {
        (num / den).sqrt() * set.scale
    } else {
        f64::NAN
    };
    let inlier_fraction = wkeep / wtot.max(1e-300);
    let min_bin = 0.05 * wtot / 72.0;
    let coverage_deg = bins.iter().filter(|&&b| b > min_bin).count() as f64 * 5.0;
    let complete = coverage_deg >= 350.0;
    let residual_deg = sigma_s.min(1.0).asin().to_degrees();

    if along / wtot.max(1e-300) < 1e-3 {
        flags.push(OrientFlag::NearCylindrical);
    }
    // near spherical: the normal lines meet in one point about as well as they meet the axis,
    // and well in absolute terms (a non-vessel's poor axis fit must not make it "spherical")
    if let Some((_, rms_sph)) = sphere_centre(samples, &weights)
        && rms_sph * set.scale < 3.0 * rms_mm + 0.002 * set.scale
        && rms_sph * set.scale < 0.02 * set.diag_mm
    {
        flags.push(OrientFlag::NearSpherical);
    }
    if !complete && is_base_sherd(samples, a, c, wtot) {
        flags.push(OrientFlag::BaseSherd);
    }
    let not_vessel = residual_deg > params.max_residual_deg || inlier_fraction < 0.5;

    let (point, direction) = if not_vessel {
        flags.push(OrientFlag::NotAVessel);
        // principal axes: the one whose variance is most distinct from the other two
        let (vals, _) = sym_eigen3(xx);
        let v = vals.map(|x| x.max(1e-300).ln());
        let iso0 = (v[1] - v[0]).abs();
        let iso2 = (v[2] - v[1]).abs();
        let d = if iso0 >= iso2 { pca[0] } else { pca[2] };
        (set.centre, d)
    } else {
        (to_world(a), c)
    };

    // bootstrap over spatial patches
    let (mut confidence_deg, mut offset_confidence_mm) = (f64::NAN, f64::NAN);
    if params.bootstrap > 0 && !not_vessel {
        let cell = if params.bootstrap_cell_mm > 0.0 {
            params.bootstrap_cell_mm
        } else {
            (set.diag_mm / 6.0).max(1.0)
        } / set.scale;
        let mut keys: Vec<([i64; 3], usize)> = samples
            .iter()
            .enumerate()
            .map(|(i, s)| ((s.x / cell).floor().as_i64vec3().to_array(), i))
            .collect();
        keys.sort();
        let mut patch = vec![0usize; samples.len()];
        let mut npatch = 0usize;
        for (j, (key, i)) in keys.iter().enumerate() {
            if j > 0 && keys[j - 1].0 != *key {
                npatch += 1;
            }
            patch[*i] = npatch;
        }
        let npatch = npatch + 1;
        let sub_stride = samples.len().div_ceil(20_000).max(1);
        let reps: Vec<(f64, f64)> = (0..params.bootstrap)
            .into_par_iter()
            .map(|b| {
                let mut rng =
                    SplitMix(params.seed ^ (b as u64).wrapping_mul(0x2545_F491_4F6C_DD1D));
                let mut count = vec![0u32; npatch];
                for _ in 0..npatch {
                    count[(rng.next() % npatch as u64) as usize] += 1;
                }
                let rs: Vec<Sample> = set
                    .fine
                    .iter()
                    .zip(&patch)
                    .step_by(sub_stride)
                    .filter(|(_, p)| count[**p] > 0)
                    .map(|(s, p)| Sample {
                        w: s.w * count[*p] as f64,
                        ..*s
                    })
                    .collect();
                if rs.len() < MIN_SAMPLES {
                    return (f64::NAN, f64::NAN);
                }
                let r = refine(&rs, a, c, 2, 6);
                let ang = r.c.dot(c).abs().min(1.0).acos();
                // offset at the centroid: foot points of the origin on both lines
                let p0 = a - c * a.dot(c);
                let p1 = r.a - r.c * r.a.dot(r.c);
                (ang, (p1 - p0).length())
            })
            .collect();
        let ok: Vec<(f64, f64)> = reps.into_iter().filter(|r| r.0.is_finite()).collect();
        if !ok.is_empty() {
            let n = ok.len() as f64;
            let ra = (ok.iter().map(|r| r.0 * r.0).sum::<f64>() / n).sqrt();
            let ro = (ok.iter().map(|r| r.1 * r.1).sum::<f64>() / n).sqrt();
            // RMS of a 2-D Gaussian magnitude → its 90 % quantile (Rayleigh): × 1.517
            confidence_deg = (1.517 * ra).to_degrees();
            offset_confidence_mm = 1.517 * ro * set.scale;
        }
    }
    flags.sort();
    flags.dedup();
    AxisFit {
        point,
        direction,
        rms_mm,
        residual_deg,
        confidence_deg,
        offset_confidence_mm,
        inlier_fraction,
        coverage_deg,
        samples: samples.len(),
        flags,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen3_diagonalises() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 1.0]];
        let (vals, vecs) = sym_eigen3(m);
        for k in 0..3 {
            let mv = mul3(&m, vecs[k]);
            assert!((mv - vecs[k] * vals[k]).length() < 1e-12);
        }
        assert!(vals[0] <= vals[1] && vals[1] <= vals[2]);
    }

    #[test]
    fn empty_and_tiny_inputs_are_errors() {
        let p = AxisParams::default();
        assert_eq!(fit_axis(&Mesh::default(), &p), Err(OrientError::Empty));
        let cloud = Mesh {
            positions: vec![DVec3::ZERO; 3],
            ..Mesh::default()
        };
        assert_eq!(fit_axis(&cloud, &p), Err(OrientError::NoNormals));
    }
}
