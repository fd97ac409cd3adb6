//! Per-vertex principal curvatures and directions, smoothed at a physical scale (mm).
//!
//! # Method
//! Rusinkiewicz (2004, "Estimating curvatures and their derivatives on triangle meshes") with
//! Gaussian diffusion of normals and tensors in the manner of trimesh2, every scale in mm:
//!
//! 1. Vertex normals with the weights of Max (1999) ([`super::normals::vertex_normals`]).
//! 2. If the smoothing scale σ exceeds the mean edge length, the normals are smoothed: each
//!    becomes the normalised weighted sum of the normals in its neighbourhood (below).
//! 3. Every vertex gets an orthonormal tangent frame (u, w) ⟂ n.
//! 4. Per face, the second fundamental form `II = [[a, b], [b, c]]` in the face frame
//!    (t = first edge, b = n_f × t) is the least-squares solution of `II·(e·t, e·b) =
//!    (Δn·t, Δn·b)` over the three edges `e` and the normal differences `Δn` along them
//!    (3 unknowns, 6 equations). Faces whose system is singular (zero area, slivers, vertices
//!    without a normal) are skipped.
//! 5. Each face tensor is re-expressed in the frames of its corners (the vertex frame is first
//!    rotated into the face plane by the minimal rotation taking n_v to n_f) and averaged with
//!    the mixed Voronoi corner areas of Meyer et al. (2003) as weights.
//! 6. The per-vertex tensors are smoothed: vertex v takes the weighted mean of the tensors of
//!    its neighbourhood, each re-expressed in v's frame the same way.
//! 7. The 2×2 tensor is diagonalised in closed form: k1 ≥ k2 with unit directions d1 ⟂ d2 in
//!    the tangent plane.
//!
//! The **neighbourhood** of v is the set of vertices reachable from v over mesh edges without
//! leaving the ball of radius 2σ about v (a breadth-first search over the vertex adjacency,
//! so the other side of a thin wall is not included). A neighbour at distance d has weight
//! `(exp(−d²/2σ²) − exp(−2)) · A · max(0, n_v·n)`: a Gaussian shifted to reach zero at the cut
//! (no jump, so results are continuous in the positions), times the neighbour's mixed area A,
//! times the agreement of the normals (no averaging across sharp rims).
//! (`exp` is evaluated by a fixed polynomial, 3e-6 relative.) The neighbourhoods found for
//! the normal pass are kept for the tensor pass when they fit in 40 M entries (160 MB);
//! otherwise they are searched again. The cost grows like (σ / mean edge)².
//!
//! The default σ is [`DEFAULT_SCALE_EDGES`] = 2 × the mean edge length: enough to average
//! out the one-ring discretisation error, small enough to keep the smoothing bias well below
//! 1 % on clean meshes. For noisy scans give the scale explicitly (1–3 mm for body
//! curvature).
//!
//! # Conventions
//! Positive curvature is convex with outward normals: a sphere of radius R with triangles
//! counter-clockwise seen from outside has k1 = k2 = +1/R; reversing the winding flips the
//! signs. Curvatures are in mm⁻¹ when positions are in mm.
//!
//! # Robustness and determinism
//! Degenerate faces are skipped, non-manifold and open meshes are handled as they come
//! (boundary vertices get finite one-sided estimates and are flagged in
//! [`Curvature::boundary`]). Vertices without any face of positive area get zero curvature,
//! zero normal and zero directions, and `valid = false`. All stages are gathers, parallel over
//! vertices or faces with rayon, each sum in a fixed order: the result is bit-for-bit the same
//! for any number of threads.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::Mesh;
use super::normals::{Csr, normals_from};

/// The default smoothing scale σ as a multiple of the mean edge length.
pub const DEFAULT_SCALE_EDGES: f64 = 2.0;

/// Parameters of [`principal_curvatures`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CurvatureParams {
    /// Smoothing scale σ in mm: the standard deviation of the Gaussian weights; neighbourhoods
    /// are cut at 2σ. `None` means [`DEFAULT_SCALE_EDGES`] × the mean edge length of the mesh.
    /// `Some(0.0)` gives the raw one-ring estimate (no smoothing at all). Normals are smoothed
    /// only when σ exceeds the mean edge length.
    pub scale_mm: Option<f64>,
}

/// Per-vertex principal curvatures, one entry per vertex of the mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curvature {
    /// The unit normals the curvature was computed with (smoothed at `scale_mm` when it exceeds
    /// the mean edge length); zero for invalid vertices.
    pub normals: Vec<DVec3>,
    /// Maximum principal curvature (mm⁻¹), `k1 ≥ k2`.
    pub k1: Vec<f64>,
    /// Minimum principal curvature (mm⁻¹).
    pub k2: Vec<f64>,
    /// Unit direction of `k1`, in the tangent plane.
    pub d1: Vec<DVec3>,
    /// Unit direction of `k2`, in the tangent plane (`d2 = n × d1`).
    pub d2: Vec<DVec3>,
    /// False for vertices with no face of positive area (their values are all zero).
    pub valid: Vec<bool>,
    /// True for vertices on an edge used by exactly one face (open borders of scans).
    pub boundary: Vec<bool>,
    /// The smoothing scale σ actually used (mm).
    pub scale_mm: f64,
    /// Mean edge length of the mesh (mm), the basis of the default scale.
    pub mean_edge_mm: f64,
}

impl Curvature {
    /// Mean curvature (k1 + k2) / 2 per vertex.
    pub fn mean(&self) -> Vec<f64> {
        self.k1
            .iter()
            .zip(&self.k2)
            .map(|(a, b)| 0.5 * (a + b))
            .collect()
    }

    /// Gaussian curvature k1·k2 per vertex.
    pub fn gaussian(&self) -> Vec<f64> {
        self.k1.iter().zip(&self.k2).map(|(a, b)| a * b).collect()
    }
}

/// Errors of [`principal_curvatures`].
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CurvatureError {
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    #[error("vertex {vertex} has a non-finite position")]
    NonFinitePosition { vertex: usize },
    #[error("the curvature scale must be finite and ≥ 0 mm, got {0}")]
    InvalidScale(f64),
}

/// Principal curvatures, directions and normals per vertex (see the module documentation for
/// the method and conventions).
///
/// Errors on triangle indices out of range, non-finite positions and a negative or non-finite
/// scale. A mesh without triangles gives zero curvature everywhere (`valid = false`).
pub fn principal_curvatures(
    mesh: &Mesh,
    params: &CurvatureParams,
) -> Result<Curvature, CurvatureError> {
    let pos = &mesh.positions;
    let tris = &mesh.triangles;
    let nv = pos.len();
    if let Some(s) = params.scale_mm
        && !(s.is_finite() && s >= 0.0)
    {
        return Err(CurvatureError::InvalidScale(s));
    }
    if let Some(vertex) = pos.iter().position(|p| !p.is_finite()) {
        return Err(CurvatureError::NonFinitePosition { vertex });
    }
    for (triangle, t) in tris.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= nv) {
            return Err(CurvatureError::IndexOutOfRange {
                triangle,
                index,
                vertices: nv,
            });
        }
    }

    let vf = Csr::vertex_faces(nv, tris);
    let (adj, boundary) = vertex_adjacency(nv, tris, &vf);
    let mean_edge = mean_edge_length(pos, tris);
    let sigma = params.scale_mm.unwrap_or(DEFAULT_SCALE_EDGES * mean_edge);

    // Corner areas per face and mixed areas per vertex.
    let corner: Vec<[f64; 3]> = tris
        .par_iter()
        .with_min_len(4096)
        .map(|t| corner_areas(t.map(|i| pos[i as usize])))
        .collect();
    let area: Vec<f64> = (0..nv)
        .into_par_iter()
        .with_min_len(1024)
        .map(|v| {
            vf.row(v)
                .iter()
                .map(|&f| {
                    corner_of(&tris[f as usize], v as u32).map_or(0.0, |c| corner[f as usize][c])
                })
                .sum()
        })
        .collect();

    let smoothing = Smoothing {
        pos,
        adj: &adj,
        area: &area,
        sigma,
        inv_two_sigma2: if sigma > 0.0 {
            0.5 / (sigma * sigma)
        } else {
            0.0
        },
        floor: exp_neg(2.0),
    };

    let mut normals = normals_from(pos, tris, &vf);
    let mut cache = None;
    if sigma > mean_edge && sigma > 0.0 {
        let raw = normals;
        (normals, cache) = smoothing.run(None, true, |center, neighbours| {
            let nc = raw[center];
            let mut sum = DVec3::ZERO;
            for &(j, w) in neighbours {
                let n = raw[j as usize];
                sum += n * (w * nc.dot(n).max(0.0));
            }
            if sum == DVec3::ZERO {
                raw[center]
            } else {
                sum.normalize_or_zero()
            }
        });
    }
    let valid: Vec<bool> = normals.iter().map(|n| *n != DVec3::ZERO).collect();
    let frames: Vec<Frame> = normals.par_iter().map(|&n| Frame::from_normal(n)).collect();

    // Per-face second fundamental forms in the face frames.
    let faces: Vec<Option<(Frame, [f64; 3])>> = tris
        .par_iter()
        .with_min_len(4096)
        .map(|t| face_tensor(t.map(|i| pos[i as usize]), t.map(|i| normals[i as usize])))
        .collect();

    // Area-weighted per-vertex tensors.
    let tensors: Vec<[f64; 3]> = (0..nv)
        .into_par_iter()
        .with_min_len(1024)
        .map(|v| {
            if !valid[v] {
                return [0.0; 3];
            }
            let mut acc = [0.0; 3];
            let mut wsum = 0.0;
            for &f in vf.row(v) {
                let Some((ff, k)) = &faces[f as usize] else {
                    continue;
                };
                let Some(c) = corner_of(&tris[f as usize], v as u32) else {
                    continue;
                };
                let w = corner[f as usize][c];
                if w <= 0.0 {
                    continue;
                }
                let p = project(*k, ff, &frames[v]);
                for (a, b) in acc.iter_mut().zip(p) {
                    *a += w * b;
                }
                wsum += w;
            }
            if wsum > 0.0 {
                acc.map(|a| a / wsum)
            } else {
                [0.0; 3]
            }
        })
        .collect();

    let tensors = if sigma > 0.0 {
        let world: Vec<[f64; 6]> = tensors
            .par_iter()
            .zip(&frames)
            .with_min_len(4096)
            .map(|(k, f)| to_world(*k, f))
            .collect();
        let (smoothed, _) = smoothing.run(cache.as_ref(), false, |center, neighbours| {
            if !valid[center] {
                return [0.0; 3];
            }
            let mut acc = [0.0; 3];
            let mut wsum = 0.0;
            let fc = &frames[center];
            for &(j, w) in neighbours {
                let j = j as usize;
                let nj = frames[j].n;
                let c = fc.n.dot(nj);
                let w = w * c;
                if w.is_nan() || w <= 0.0 {
                    continue;
                }
                // Rotate the centre's tangents into the neighbour's tangent plane by the
                // minimal rotation taking n_c to n_j: x ↦ x − (n_j·x)/(1 + c) (n_c + n_j)
                // for x ⟂ n_c, then evaluate the neighbour's tensor on them.
                let m = (fc.n + nj) / (1.0 + c);
                let qu = fc.u - m * nj.dot(fc.u);
                let qw = fc.w - m * nj.dot(fc.w);
                let t = &world[j];
                let tu = sym_mul(t, qu);
                let tw = sym_mul(t, qw);
                acc[0] += w * qu.dot(tu);
                acc[1] += w * qw.dot(tu);
                acc[2] += w * qw.dot(tw);
                wsum += w;
            }
            if wsum > 0.0 {
                acc.map(|a| a / wsum)
            } else {
                tensors[center]
            }
        });
        smoothed
    } else {
        tensors
    };

    let mut out = Curvature {
        normals: Vec::with_capacity(nv),
        k1: Vec::with_capacity(nv),
        k2: Vec::with_capacity(nv),
        d1: Vec::with_capacity(nv),
        d2: Vec::with_capacity(nv),
        valid,
        boundary,
        scale_mm: sigma,
        mean_edge_mm: mean_edge,
    };
    let principal: Vec<(f64, f64, DVec3, DVec3)> = (0..nv)
        .into_par_iter()
        .with_min_len(4096)
        .map(|v| {
            if !out.valid[v] {
                return (0.0, 0.0, DVec3::ZERO, DVec3::ZERO);
            }
            let f = &frames[v];
            let (k1, k2, c, s) = eigen_sym2(tensors[v]);
            (k1, k2, f.u * c + f.w * s, f.w * c - f.u * s)
        })
        .collect();
    for (v, (k1, k2, d1, d2)) in principal.into_iter().enumerate() {
        out.normals.push(normals[v]);
        out.k1.push(k1);
        out.k2.push(k2);
        out.d1.push(d1);
        out.d2.push(d2);
    }
    Ok(out)
}

/// An orthonormal frame: tangents `u`, `w` and normal `n = u × w`.
#[derive(Debug, Clone, Copy)]
struct Frame {
    u: DVec3,
    w: DVec3,
    n: DVec3,
}

impl Frame {
    /// A tangent frame for the unit normal `n` (any frame will do; this one is a fixed function
    /// of `n`). A zero normal gives a zero frame.
    fn from_normal(n: DVec3) -> Frame {
        if n == DVec3::ZERO {
            return Frame {
                u: DVec3::ZERO,
                w: DVec3::ZERO,
                n,
            };
        }
        let a = if n.x.abs() <= n.y.abs() && n.x.abs() <= n.z.abs() {
            DVec3::X
        } else if n.y.abs() <= n.z.abs() {
            DVec3::Y
        } else {
            DVec3::Z
        };
        let u = a.cross(n).normalize();
        let w = n.cross(u);
        Frame { u, w, n }
    }
}

/// Rotate `x` by the minimal rotation taking the unit vector `from` to the unit vector `to`.
#[inline]
fn rotate(x: DVec3, from: DVec3, to: DVec3) -> DVec3 {
    let c = from.dot(to);
    if c <= -1.0 + 1e-12 {
        // Opposite normals: any half turn; quadratic forms are invariant under x → −x.
        return -x;
    }
    let k = from.cross(to);
    x * c + k.cross(x) + k * (k.dot(x) / (1.0 + c))
}

/// Re-express the symmetric tangent tensor `k = [k_uu, k_uw, k_ww]`, given in frame `src`, in
/// frame `dst`: the `dst` tangents are rotated into the `src` tangent plane by the minimal
/// rotation and the quadratic form is evaluated on them.
#[inline]
fn project(k: [f64; 3], src: &Frame, dst: &Frame) -> [f64; 3] {
    let ru = rotate(dst.u, dst.n, src.n);
    let rw = rotate(dst.w, dst.n, src.n);
    let (u1, v1) = (ru.dot(src.u), ru.dot(src.w));
    let (u2, v2) = (rw.dot(src.u), rw.dot(src.w));
    [
        k[0] * u1 * u1 + 2.0 * k[1] * u1 * v1 + k[2] * v1 * v1,
        k[0] * u1 * u2 + k[1] * (u1 * v2 + v1 * u2) + k[2] * v1 * v2,
        k[0] * u2 * u2 + 2.0 * k[1] * u2 * v2 + k[2] * v2 * v2,
    ]
}

/// Eigen-decomposition of the symmetric 2×2 matrix `[[a, b], [b, c]]` given as `[a, b, c]`:
/// `(λ1, λ2, cos θ, sin θ)` with `λ1 ≥ λ2` and `(cos θ, sin θ)` the unit eigenvector of `λ1`.
fn eigen_sym2(k: [f64; 3]) -> (f64, f64, f64, f64) {
    let [a, b, c] = k;
    let mean = 0.5 * (a + c);
    let half = 0.5 * (a - c);
    let rad = half.hypot(b);
    let theta = 0.5 * b.atan2(half);
    let (s, co) = theta.sin_cos();
    (mean + rad, mean - rad, co, s)
}

/// The symmetric tangent tensor `[k_uu, k_uw, k_ww]` of frame `f` as a symmetric 3×3 matrix
/// `[xx, xy, xz, yy, yz, zz]` in world coordinates.
fn to_world(k: [f64; 3], f: &Frame) -> [f64; 6] {
    let (u, w) = (f.u, f.w);
    let e = |a: usize, b: usize| {
        k[0] * u[a] * u[b] + k[1] * (u[a] * w[b] + w[a] * u[b]) + k[2] * w[a] * w[b]
    };
    [e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)]
}

/// Symmetric matrix `[xx, xy, xz, yy, yz, zz]` times a vector.
#[inline]
fn sym_mul(t: &[f64; 6], x: DVec3) -> DVec3 {
    DVec3::new(
        t[0] * x.x + t[1] * x.y + t[2] * x.z,
        t[1] * x.x + t[3] * x.y + t[4] * x.z,
        t[2] * x.x + t[4] * x.y + t[5] * x.z,
    )
}

/// `exp(−x)` for `0 ≤ x ≤ 2` to about 3e-6 relative: a degree-5 Taylor polynomial of
/// `exp(−x/8)`, raised to the 8th power. A fixed function, so the weights are deterministic.
#[inline]
fn exp_neg(x: f64) -> f64 {
    let y = x * 0.125;
    let p = 1.0 - y * (1.0 - y * (0.5 - y * (1.0 / 6.0 - y * (1.0 / 24.0 - y / 120.0))));
    let p2 = p * p;
    let p4 = p2 * p2;
    p4 * p4
}

/// The corner of triangle `t` at vertex `v`.
#[inline]
fn corner_of(t: &[u32; 3], v: u32) -> Option<usize> {
    t.iter().position(|&x| x == v)
}

/// Mixed Voronoi corner areas of a triangle (Meyer et al. 2003): Voronoi areas for
/// non-obtuse triangles; for an obtuse one, half the area at the obtuse corner and a quarter
/// at the others. Zero for degenerate triangles.
fn corner_areas(p: [DVec3; 3]) -> [f64; 3] {
    let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]; // e[i] opposite corner i
    let twice = e[0].cross(e[1]).length();
    let area = 0.5 * twice;
    if area.is_nan() || area <= 0.0 || !area.is_finite() {
        return [0.0; 3];
    }
    // dot products at the corners: d[i] = (edges leaving corner i)
    let d = [-e[2].dot(e[1]), -e[0].dot(e[2]), -e[1].dot(e[0])];
    for i in 0..3 {
        if d[i] < 0.0 {
            let mut c = [0.25 * area; 3];
            c[i] = 0.5 * area;
            return c;
        }
    }
    let cot = d.map(|x| x / twice);
    let l2 = e.map(|x| x.length_squared());
    // corner i: edges to j and k, with lengths l2[k] (edge opposite k) and l2[j].
    [0usize, 1, 2].map(|i| {
        let j = (i + 1) % 3;
        let k = (i + 2) % 3;
        (l2[k] * cot[k] + l2[j] * cot[j]) / 8.0
    })
}

/// Second fundamental form of a face from its corner positions and normals, in the face frame.
fn face_tensor(p: [DVec3; 3], n: [DVec3; 3]) -> Option<(Frame, [f64; 3])> {
    if n.contains(&DVec3::ZERO) {
        return None;
    }
    let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]];
    let l2: f64 = e.iter().map(|x| x.length_squared()).sum();
    let cross = e[0].cross(e[1]);
    let c2 = cross.length_squared();
    // Slivers: area² tiny against the squared edge lengths.
    if c2.is_nan() || c2 <= 1e-14 * l2 * l2 {
        return None;
    }
    // The face plane is taken perpendicular to the mean of the corner normals rather than the
    // geometric face normal: with smoothed normals this discards the scanner noise of the
    // positions across the surface (for exact normals on a sphere both give II = I/R).
    let mut nf = (n[0] + n[1] + n[2]).normalize_or_zero();
    if nf == DVec3::ZERO {
        return None;
    }
    if nf.dot(cross) < 0.0 {
        nf = cross / c2.sqrt();
    }
    let t = (e[0] - nf * nf.dot(e[0])).normalize_or_zero();
    if t == DVec3::ZERO {
        return None;
    }
    let b = nf.cross(t);
    let (mut m00, mut m01, mut m11, mut m22) = (0.0, 0.0, 0.0, 0.0);
    let (mut r0, mut r1, mut r2) = (0.0, 0.0, 0.0);
    for i in 0..3 {
        let dn = n[(i + 2) % 3] - n[(i + 1) % 3];
        let (u, v) = (e[i].dot(t), e[i].dot(b));
        let (dt, db) = (dn.dot(t), dn.dot(b));
        m00 += u * u;
        m01 += u * v;
        m11 += u * u + v * v;
        m22 += v * v;
        r0 += u * dt;
        r1 += v * dt + u * db;
        r2 += v * db;
    }
    // Symmetric system [[m00, m01, 0], [m01, m11, m01], [0, m01, m22]] x = r (Cramer).
    let m12 = m01;
    let c00 = m11 * m22 - m12 * m12;
    let c01 = m01 * m22;
    let c02 = m01 * m12;
    let det = m00 * c00 - m01 * c01;
    if det.is_nan() || det.abs() <= 1e-12 * m00.max(m22).powi(3) {
        return None;
    }
    let c11 = m00 * m22;
    let c12 = m00 * m12;
    let c22 = m00 * m11 - m01 * m01;
    // Inverse = adjugate / det (signs of the cofactors folded in).
    let a = (c00 * r0 - c01 * r1 + c02 * r2) / det;
    let bb = (-c01 * r0 + c11 * r1 - c12 * r2) / det;
    let c = (c02 * r0 - c12 * r1 + c22 * r2) / det;
    if !(a.is_finite() && bb.is_finite() && c.is_finite()) {
        return None;
    }
    Some((Frame { u: t, w: b, n: nf }, [a, bb, c]))
}

/// Vertex adjacency (sorted neighbours, no self) and boundary flags (a vertex with an edge
/// used by exactly one face).
fn vertex_adjacency(nv: usize, tris: &[[u32; 3]], vf: &Csr) -> (Csr, Vec<bool>) {
    const CHUNK: usize = 4096;
    let parts: Vec<(Vec<u32>, Vec<usize>, Vec<bool>)> = (0..nv.div_ceil(CHUNK))
        .into_par_iter()
        .map(|chunk| {
            let lo = chunk * CHUNK;
            let hi = (lo + CHUNK).min(nv);
            let mut items = Vec::new();
            let mut counts = Vec::with_capacity(hi - lo);
            let mut boundary = Vec::with_capacity(hi - lo);
            let mut scratch: Vec<u32> = Vec::new();
            for v in lo..hi {
                scratch.clear();
                for &f in vf.row(v) {
                    for &x in &tris[f as usize] {
                        if x as usize != v {
                            scratch.push(x);
                        }
                    }
                }
                scratch.sort_unstable();
                let mut on_border = false;
                let start = items.len();
                let mut i = 0;
                while i < scratch.len() {
                    let mut j = i + 1;
                    while j < scratch.len() && scratch[j] == scratch[i] {
                        j += 1;
                    }
                    if j - i == 1 {
                        on_border = true;
                    }
                    items.push(scratch[i]);
                    i = j;
                }
                counts.push(items.len() - start);
                boundary.push(on_border);
            }
            (items, counts, boundary)
        })
        .collect();
    let mut offsets = Vec::with_capacity(nv + 1);
    offsets.push(0usize);
    let total: usize = parts.iter().map(|p| p.0.len()).sum();
    let mut items = Vec::with_capacity(total);
    let mut boundary = Vec::with_capacity(nv);
    for (it, counts, b) in parts {
        items.extend_from_slice(&it);
        for c in counts {
            let last = offsets.last().copied().unwrap_or(0);
            offsets.push(last + c);
        }
        boundary.extend_from_slice(&b);
    }
    (Csr { offsets, items }, boundary)
}

/// Mean length of the triangle edges (interior edges counted twice), 0 for no triangles.
/// Summed in fixed chunks, then in chunk order: deterministic.
fn mean_edge_length(pos: &[DVec3], tris: &[[u32; 3]]) -> f64 {
    if tris.is_empty() {
        return 0.0;
    }
    let sums: Vec<f64> = tris
        .par_chunks(8192)
        .map(|c| {
            c.iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| pos[i as usize]);
                    a.distance(b) + b.distance(c) + c.distance(a)
                })
                .sum()
        })
        .collect();
    sums.iter().sum::<f64>() / (3 * tris.len()) as f64
}

/// Gaussian neighbourhood averaging (see the module documentation).
struct Smoothing<'a> {
    pos: &'a [DVec3],
    adj: &'a Csr,
    area: &'a [f64],
    sigma: f64,
    /// 1 / (2σ²).
    inv_two_sigma2: f64,
    /// The Gaussian at the cut, exp(−2).
    floor: f64,
}

/// At most this many neighbourhood entries (4 bytes each) are kept from the first smoothing
/// pass for the second one; beyond it the second pass searches again.
const NEIGHBOUR_CACHE_ENTRIES: usize = 40_000_000;

impl Smoothing<'_> {
    /// The weight of a neighbour at squared distance `d2` with mixed area `area`.
    #[inline]
    fn weight(&self, d2: f64, area: f64) -> f64 {
        (exp_neg(d2 * self.inv_two_sigma2) - self.floor) * area
    }

    /// For every vertex, gather its neighbourhood as `(vertex, weight)` in BFS order (the
    /// weight without the normal term) and map it with `f(vertex, neighbourhood)`.
    ///
    /// With `cache`, the neighbourhoods are read from it instead of searched. With `record`,
    /// the searched neighbourhoods are returned as a table for a later pass when they fit in
    /// [`NEIGHBOUR_CACHE_ENTRIES`]. The results are the same either way.
    fn run<T: Send>(
        &self,
        cache: Option<&Csr>,
        record: bool,
        f: impl Fn(usize, &[(u32, f64)]) -> T + Sync,
    ) -> (Vec<T>, Option<Csr>) {
        let nv = self.pos.len();
        let r2 = 4.0 * self.sigma * self.sigma;
        let used = AtomicUsize::new(0);
        // Fixed blocks of vertices, one search state each (the result of a vertex does not
        // depend on the blocks).
        let blocks = (rayon::current_num_threads() * 8).clamp(1, nv.div_ceil(256).max(1));
        let size = nv.div_ceil(blocks).max(1);
        type Part<T> = (Vec<T>, Option<(Vec<u32>, Vec<usize>)>);
        let parts: Vec<Part<T>> = (0..nv.div_ceil(size))
            .into_par_iter()
            .map(|b| {
                let lo = b * size;
                let hi = (lo + size).min(nv);
                let mut found: Vec<(u32, f64)> = Vec::new();
                if let Some(csr) = cache {
                    let out = (lo..hi)
                        .map(|v| {
                            let c = self.pos[v];
                            found.clear();
                            found.extend(csr.row(v).iter().map(|&y| {
                                let yi = y as usize;
                                (
                                    y,
                                    self.weight(self.pos[yi].distance_squared(c), self.area[yi]),
                                )
                            }));
                            f(v, &found)
                        })
                        .collect();
                    return (out, None);
                }
                let mut stamp = vec![0u32; nv];
                let mut generation = 0u32;
                let mut queue: Vec<u32> = Vec::new();
                let mut rec: Option<(Vec<u32>, Vec<usize>)> =
                    record.then(|| (Vec::new(), Vec::with_capacity(hi - lo)));
                let out = (lo..hi)
                    .map(|v| {
                        generation = generation.wrapping_add(1);
                        if generation == 0 {
                            stamp.iter_mut().for_each(|x| *x = 0);
                            generation = 1;
                        }
                        let g = generation;
                        let c = self.pos[v];
                        queue.clear();
                        found.clear();
                        queue.push(v as u32);
                        stamp[v] = g;
                        found.push((v as u32, self.weight(0.0, self.area[v])));
                        let mut head = 0;
                        while head < queue.len() {
                            let x = queue[head] as usize;
                            head += 1;
                            for &y in self.adj.row(x) {
                                let yi = y as usize;
                                if stamp[yi] == g {
                                    continue;
                                }
                                stamp[yi] = g;
                                let d2 = self.pos[yi].distance_squared(c);
                                if d2 < r2 {
                                    queue.push(y);
                                    found.push((y, self.weight(d2, self.area[yi])));
                                }
                            }
                        }
                        if let Some((items, counts)) = &mut rec {
                            if used.fetch_add(found.len(), Ordering::Relaxed) + found.len()
                                <= NEIGHBOUR_CACHE_ENTRIES
                            {
                                items.extend(found.iter().map(|e| e.0));
                                counts.push(found.len());
                            } else {
                                rec = None;
                            }
                        }
                        f(v, &found)
                    })
                    .collect();
                (out, rec)
            })
            .collect();
        let mut out = Vec::with_capacity(nv);
        let complete = record && cache.is_none() && parts.iter().all(|p| p.1.is_some());
        let mut table = complete.then(|| Csr {
            offsets: vec![0],
            items: Vec::with_capacity(used.load(Ordering::Relaxed)),
        });
        for (values, rec) in parts {
            out.extend(values);
            if let (Some(t), Some((items, counts))) = (&mut table, rec) {
                t.items.extend_from_slice(&items);
                for n in counts {
                    let last = t.offsets.last().copied().unwrap_or(0);
                    t.offsets.push(last + n);
                }
            }
        }
        (out, table)
    }
}
