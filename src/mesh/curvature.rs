//! Per-vertex principal curvatures and directions, smoothed at a physical scale (mm).
//!
//! # Method
//! Rusinkiewicz (2004, "Estimating curvatures and their derivatives on triangle meshes"), with
//! the smoothing done by diffusion over the mesh edges to a Gaussian of standard deviation σ
//! (mm):
//!
//! 1. Vertex normals with the weights of Max (1999) ([`super::normals::vertex_normals`]).
//! 2. If σ exceeds [`NORMAL_SMOOTHING_EDGES`] × the mean edge length, the normals are
//!    diffused to σ (below) and normalised.
//! 3. Every vertex gets an orthonormal tangent frame (u, w) ⟂ n.
//! 4. Per face, the second fundamental form `II = [[a, b], [b, c]]` in the face frame
//!    (t = first edge, b = n_f × t) is the least-squares solution of `II·(e·t, e·b) =
//!    (Δn·t, Δn·b)` over the three edges `e` and the normal differences `Δn` along them
//!    (3 unknowns, 6 equations). Faces whose system is singular (zero area, slivers, vertices
//!    without a normal) are skipped.
//! 5. Each face tensor is re-expressed in the frames of its corners (the vertex frame is first
//!    rotated into the face plane by the minimal rotation taking n_v to n_f) and averaged with
//!    the mixed Voronoi corner areas of Meyer et al. (2003) as weights.
//! 6. If σ > 0 the per-vertex tensors are diffused to σ, carried between neighbouring frames
//!    by the minimal rotation of the tangent planes (a connection on the tensor field).
//! 7. The 2×2 tensor is diagonalised in closed form: k1 ≥ k2 with unit directions d1 ⟂ d2 in
//!    the tangent plane.
//!
//! **Diffusion.** One step replaces the value at v by a weighted mean over v and its
//! one-ring. A neighbour j has the weight `cot_vj · max(0, n_v·n_j)`: the cotangent weight
//! `(cot α + cot β)/2` of the edge (clamped at 0), whose steps have no mean drift in the
//! tangent plane (linear precision) and an isotropic spread, so the smoothing neither shifts
//! features nor depends much on the triangulation; the normal term keeps the average from
//! crossing sharp rims, and the averaging only ever follows mesh edges (never to the other
//! side of a thin wall). v itself has the mean weight of its neighbours. Such a step is a
//! random-walk step whose mean squared length `s` (mm², the area-weighted mean over the
//! mesh) is measured from the weights; `t = 2σ²/s` steps (the fractional rest as a last
//! partial step, so the result is continuous in σ and in the positions) spread a value like
//! a Gaussian of standard deviation σ per tangent axis. The steps are gathers over flat CSR
//! arrays, one set per fixed block of vertices (u32 neighbours, zero weights dropped,
//! precomputed normalised weights and, for tensors, the transport between neighbouring frames
//! as a unit complex factor `e^{−2iφ}` on the deviator `((a − c)/2, b)`; the mean `(a + c)/2`
//! is invariant), parallel over the blocks, double-buffered, no allocation per step. The cost is O(t · edges)
//! with t ≈ 3.5 (σ / mean edge)²: about 8 steps at the default scale, about 100 at 2 mm on
//! a 1M-triangle torus with 0.36 mm edges. There is no neighbourhood search.
//!
//! **Memory.** The one-ring adjacency is never stored: a single parallel pass over blocks of
//! vertices walks the faces around each vertex, recomputes the corner areas and cotangents of
//! those faces (cheaper than storing them), and produces the border flags, the per-vertex
//! tensors and the diffusion weights of its block. Per face only the normal and the form
//! `[a, b, c]` are stored (the face tangent is recomputed from the positions); per vertex
//! only the first tangent of the frame (the second is `n × u`).
//!
//! The default σ is [`DEFAULT_SCALE_EDGES`] = 1.5 × the mean edge length. It is the same amount
//! of smoothing as the earlier default: a Gaussian of σ = 2 × the mean edge, truncated at 2σ
//! and shifted to zero there, has the variance 0.545 σ², that is a standard deviation of
//! 1.48 × the mean edge. That is enough to average out the one-ring discretisation error of a
//! clean mesh (torus at 200k triangles: 0.03 % / 0.06 % RMS), and far below any smoothing
//! bias.
//! Normals are smoothed only above [`NORMAL_SMOOTHING_EDGES`] × the mean edge (= the default
//! scale), that is for the explicit, noise-suppressing scales (1–3 mm for the body curvature
//! of scans); at the default scale the one-ring normals are kept (exact on a sphere).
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

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::Mesh;
use super::normals::{Csr, normals_from};

/// The default smoothing scale σ as a multiple of the mean edge length.
pub const DEFAULT_SCALE_EDGES: f64 = 1.5;

/// Normals are smoothed (diffused to σ) only when σ exceeds this multiple of the mean edge
/// length (the default scale); up to it the one-ring normals are kept.
pub const NORMAL_SMOOTHING_EDGES: f64 = DEFAULT_SCALE_EDGES;

/// Parameters of [`principal_curvatures`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CurvatureParams {
    /// Smoothing scale σ in mm: the standard deviation of the Gaussian that the diffusion
    /// spreads a value to. `None` means [`DEFAULT_SCALE_EDGES`] × the mean edge length of the
    /// mesh. `Some(0.0)` gives the raw one-ring estimate (no smoothing at all). Normals are
    /// smoothed only when σ exceeds [`NORMAL_SMOOTHING_EDGES`] × the mean edge length.
    pub scale_mm: Option<f64>,
}

/// Per-vertex principal curvatures, one entry per vertex of the mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curvature {
    /// The unit normals the curvature was computed with (smoothed at `scale_mm` when it exceeds
    /// [`NORMAL_SMOOTHING_EDGES`] × the mean edge length); zero for invalid vertices.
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
    let mean_edge = mean_edge_length(pos, tris);
    let sigma = params.scale_mm.unwrap_or(DEFAULT_SCALE_EDGES * mean_edge);

    let mut normals = normals_from(pos, tris, &vf);
    if sigma > NORMAL_SMOOTHING_EDGES * mean_edge && sigma > 0.0 {
        let pass = vertex_pass(pos, tris, &vf, &normals, None, true);
        normals = pass.step.diffuse(normals, sigma, |x, b, k, v| {
            let (nbr, w, _) = b.row(k);
            let mut s = x[v] * b.own[k];
            for (&j, &c) in nbr.iter().zip(w) {
                s += x[j as usize] * c;
            }
            s
        });
        normals.par_iter_mut().with_min_len(4096).for_each(|n| {
            *n = n.normalize_or_zero();
        });
    }
    let valid: Vec<bool> = normals.par_iter().map(|n| *n != DVec3::ZERO).collect();
    // The first tangent of every vertex frame (the second is n × u).
    let tangents: Vec<DVec3> = normals
        .par_iter()
        .with_min_len(4096)
        .map(|&n| Frame::from_normal(n).u)
        .collect();

    // Per-face second fundamental forms in the face frames, as (n_f, [a, b, c]) with the face
    // frame (t, n_f × t, n_f) (t is recomputed from the positions by `face_tangent`); n_f = 0
    // marks a skipped face.
    let faces: Vec<FaceForm> = tris
        .par_iter()
        .with_min_len(4096)
        .map(|t| {
            face_tensor(t.map(|i| pos[i as usize]), t.map(|i| normals[i as usize]))
                .map_or(FaceForm::default(), |(f, k)| FaceForm { n: f.n, k })
        })
        .collect();

    // Area-weighted per-vertex tensors, as [mean, deviator re, deviator im] (see `Step`), the
    // border flags and the diffusion weights in one pass over the vertices.
    let Pass {
        step,
        tensors,
        boundary,
    } = vertex_pass(
        pos,
        tris,
        &vf,
        &normals,
        Some(Tensors {
            faces: &faces,
            tangents: &tangents,
            valid: &valid,
        }),
        sigma > 0.0,
    );
    drop(faces);
    drop(vf);

    let tensors = if sigma > 0.0 {
        step.diffuse(tensors, sigma, |x, b, k, v| {
            let own = b.own[k];
            let [m, zr, zi] = x[v];
            let mut acc = [own * m, own * zr, own * zi];
            let (nbr, w, q) = b.row(k);
            for ((&j, &w), &[qr, qi]) in nbr.iter().zip(w).zip(q) {
                let [m, zr, zi] = x[j as usize];
                acc[0] += w * m;
                acc[1] += qr * zr - qi * zi;
                acc[2] += qr * zi + qi * zr;
            }
            acc
        })
    } else {
        tensors
    };
    drop(step);

    let mut out = Curvature {
        normals,
        k1: vec![0.0; nv],
        k2: vec![0.0; nv],
        d1: vec![DVec3::ZERO; nv],
        d2: vec![DVec3::ZERO; nv],
        valid,
        boundary,
        scale_mm: sigma,
        mean_edge_mm: mean_edge,
    };
    out.k1
        .par_chunks_mut(CHUNK)
        .zip(out.k2.par_chunks_mut(CHUNK))
        .zip(out.d1.par_chunks_mut(CHUNK))
        .zip(out.d2.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (((k1, k2), d1), d2))| {
            for i in 0..k1.len() {
                let v = c * CHUNK + i;
                if !out.valid[v] {
                    continue;
                }
                let u = tangents[v];
                let w = out.normals[v].cross(u);
                let (a, b, co, si) = eigen(tensors[v]);
                k1[i] = a;
                k2[i] = b;
                d1[i] = u * co + w * si;
                d2[i] = w * co - u * si;
            }
        });
    Ok(out)
}

/// Vertices per parallel work item of the vertex pass and the diffusion steps (a fixed split:
/// every output is a fixed function of the inputs, so the split does not change the results).
const CHUNK: usize = 2048;

/// A face's second fundamental form `k = [a, b, c]` in its frame `(t, n × t, n)`; `n = 0`
/// for a skipped face.
#[derive(Debug, Clone, Copy, Default)]
struct FaceForm {
    n: DVec3,
    k: [f64; 3],
}

/// The inputs of the per-vertex tensors in [`vertex_pass`].
#[derive(Clone, Copy)]
struct Tensors<'a> {
    faces: &'a [FaceForm],
    tangents: &'a [DVec3],
    valid: &'a [bool],
}

/// The output of [`vertex_pass`].
struct Pass {
    step: Step,
    /// Per vertex `[mean, deviator re, deviator im]` (empty without [`Tensors`]).
    tensors: Vec<[f64; 3]>,
    /// Per vertex: on an edge used by exactly one face.
    boundary: Vec<bool>,
}

/// The diffusion weights of one block of [`CHUNK`] vertices from `lo`: row `k` (vertex
/// `lo + k`) holds the neighbours with a positive weight `nbr[off[k]..off[k + 1]]`, their
/// normalised weights `w` and (for tensors) the weight times the transport `e^{−2iφ}` of
/// [`transport`] in `q`; `own[k]` is the normalised weight of the vertex itself.
struct Block {
    off: Vec<u32>,
    nbr: Vec<u32>,
    w: Vec<f64>,
    q: Vec<[f64; 2]>,
    own: Vec<f64>,
}

impl Block {
    #[inline]
    fn row(&self, k: usize) -> (&[u32], &[f64], &[[f64; 2]]) {
        let (r0, r1) = (self.off[k] as usize, self.off[k + 1] as usize);
        let q = if self.q.is_empty() {
            &[][..]
        } else {
            &self.q[r0..r1]
        };
        (&self.nbr[r0..r1], &self.w[r0..r1], q)
    }
}

/// One step of the diffusion, as blocks of vertices, and the mean squared length of a step
/// (`moment`, mm², area weighted; see the module documentation).
///
/// A neighbour `j` of `v` has the raw weight `cot_vj · max(0, n_v·n_j)` and `v` itself the
/// mean raw weight of its neighbours (all of them, also those of weight 0), divided by their
/// sum.
struct Step {
    blocks: Vec<Block>,
    moment: f64,
}

/// One parallel pass over blocks of vertices: the edges around each vertex with their
/// cotangent weights `(cot α + cot β)/2` over the angles opposite (one for a border edge,
/// more on non-manifold edges; clamped at 0), from which the border flags and (if `step`) the
/// diffusion weights; the mixed Voronoi areas; with `tensors`, the area-weighted mean of the
/// face forms around each vertex in its frame. Nothing of the adjacency is stored beyond the
/// diffusion weights.
fn vertex_pass(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    vf: &Csr,
    normals: &[DVec3],
    tensors: Option<Tensors>,
    step: bool,
) -> Pass {
    let nv = pos.len();
    let mut out = if tensors.is_some() {
        vec![[0.0; 3]; nv]
    } else {
        Vec::new()
    };
    let mut boundary = vec![false; nv];
    let nblocks = nv.div_ceil(CHUNK);
    let mut tensor_chunks: Vec<&mut [[f64; 3]]> = out.chunks_mut(CHUNK).collect();
    tensor_chunks.resize_with(nblocks, || &mut []);
    let parts: Vec<(Block, f64, f64)> = tensor_chunks
        .into_par_iter()
        .zip(boundary.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(b, (tens, bnd))| {
            let lo = b * CHUNK;
            let hi = (lo + CHUNK).min(nv);
            let cap = if step {
                vf.offsets[hi] - vf.offsets[lo] + (hi - lo)
            } else {
                0
            };
            let mut blk = Block {
                off: Vec::with_capacity(if step { hi - lo + 1 } else { 0 }),
                nbr: Vec::with_capacity(cap),
                w: Vec::with_capacity(cap),
                q: Vec::with_capacity(if step && tensors.is_some() { cap } else { 0 }),
                own: Vec::with_capacity(if step { hi - lo } else { 0 }),
            };
            if step {
                blk.off.push(0);
            }
            let (mut num, mut den) = (0.0, 0.0);
            let mut scratch: Vec<(u32, f64)> = Vec::new();
            for v in lo..hi {
                let k = v - lo;
                let nvv = normals[v];
                let fv = tensors.map(|t| Frame {
                    u: t.tangents[v],
                    w: nvv.cross(t.tangents[v]),
                    n: nvv,
                });
                let use_tensor = tensors.is_some_and(|t| t.valid[v]);
                let mut acc = [0.0; 3];
                let mut wsum = 0.0;
                let mut area = 0.0;
                scratch.clear();
                for &f in vf.row(v) {
                    let t = &tris[f as usize];
                    let Some(c) = corner_of(t, v as u32) else {
                        continue;
                    };
                    let p = t.map(|i| pos[i as usize]);
                    let (corner, cot) = corner_areas(p);
                    area += corner[c];
                    // The edge from v to the next corner is opposite the previous corner and
                    // vice versa (a face with a repeated vertex has zero cotangents).
                    let (j, kk) = ((c + 1) % 3, (c + 2) % 3);
                    if t[j] as usize != v {
                        scratch.push((t[j], 0.5 * cot[kk]));
                    }
                    if t[kk] as usize != v {
                        scratch.push((t[kk], 0.5 * cot[j]));
                    }
                    if let (true, Some(ts), Some(fv)) = (use_tensor, tensors, fv.as_ref()) {
                        let face = ts.faces[f as usize];
                        let wc = corner[c];
                        if face.n == DVec3::ZERO || wc.is_nan() || wc <= 0.0 {
                            continue;
                        }
                        let tf = face_tangent(p, face.n);
                        let ff = Frame {
                            u: tf,
                            w: face.n.cross(tf),
                            n: face.n,
                        };
                        let pr = project(face.k, &ff, fv);
                        for (a, b) in acc.iter_mut().zip(pr) {
                            *a += wc * b;
                        }
                        wsum += wc;
                    }
                }
                if tensors.is_some() && wsum > 0.0 {
                    let [a, b, c] = acc.map(|a| a / wsum);
                    tens[k] = [0.5 * (a + c), 0.5 * (a - c), b];
                }
                scratch.sort_unstable_by_key(|e| e.0);
                let mut on_border = false;
                let row0 = blk.nbr.len();
                let (mut total, mut m2, mut count) = (0.0, 0.0, 0usize);
                let mut i = 0;
                while i < scratch.len() {
                    let mut e = i + 1;
                    let mut cw = scratch[i].1;
                    while e < scratch.len() && scratch[e].0 == scratch[i].0 {
                        cw += scratch[e].1;
                        e += 1;
                    }
                    if e - i == 1 {
                        on_border = true;
                    }
                    if step {
                        count += 1;
                        let j = scratch[i].0;
                        let cot = if cw > 0.0 && cw.is_finite() { cw } else { 0.0 };
                        let w = cot * nvv.dot(normals[j as usize]).max(0.0);
                        if w > 0.0 {
                            total += w;
                            m2 += w * pos[j as usize].distance_squared(pos[v]);
                            blk.nbr.push(j);
                            blk.w.push(w);
                        }
                    }
                    i = e;
                }
                bnd[k] = on_border;
                if !step {
                    continue;
                }
                if total.is_nan() || total <= 0.0 {
                    blk.nbr.truncate(row0);
                    blk.w.truncate(row0);
                    blk.own.push(1.0);
                    blk.off.push(row0 as u32);
                    continue;
                }
                // The own weight is the mean of the neighbours' weights.
                let self_w = total / count as f64;
                let inv = 1.0 / (total + self_w);
                blk.own.push(self_w * inv);
                let s2 = m2 * inv;
                if s2 > 0.0 {
                    num += area * s2;
                    den += area;
                }
                for x in &mut blk.w[row0..] {
                    *x *= inv;
                }
                if let (Some(ts), Some(fv)) = (tensors, fv.as_ref()) {
                    for (&j, &w) in blk.nbr[row0..].iter().zip(&blk.w[row0..]) {
                        let ju = j as usize;
                        let nj = normals[ju];
                        let fj = Frame {
                            u: ts.tangents[ju],
                            w: nj.cross(ts.tangents[ju]),
                            n: nj,
                        };
                        let q = transport(fv, &fj);
                        blk.q.push([w * q[0], w * q[1]]);
                    }
                }
                blk.off.push(blk.nbr.len() as u32);
            }
            (blk, num, den)
        })
        .collect();
    let (num, den) = parts
        .iter()
        .fold((0.0, 0.0), |(n, d), p| (n + p.1, d + p.2));
    let moment = if den > 0.0 { num / den } else { 0.0 };
    Pass {
        step: Step {
            blocks: parts.into_iter().map(|p| p.0).collect(),
            moment,
        },
        tensors: out,
        boundary,
    }
}

impl Step {
    /// `x` after diffusing to the variance σ² per axis: `⌊t⌋` steps `x ← f(x)` and a last
    /// partial step `x ← x + (t − ⌊t⌋)(f(x) − x)`, where `t = 2σ² / moment` (each step
    /// adds `moment / 2` to the variance per axis). `f(x, block, k, v)` is the new value of
    /// vertex `v`, row `k` of `block`.
    fn diffuse<T>(
        &self,
        x: Vec<T>,
        sigma: f64,
        f: impl Fn(&[T], &Block, usize, usize) -> T + Sync,
    ) -> Vec<T>
    where
        T: Copy + Send + Sync + Lerp,
    {
        if self.moment.is_nan() || self.moment <= 0.0 || x.is_empty() {
            return x;
        }
        let t = 2.0 * sigma * sigma / self.moment;
        let full = t.floor();
        let frac = t - full;
        let mut a = x;
        let mut b = a.clone();
        let count = full as u64 + u64::from(frac > 0.0);
        for i in 0..count {
            let alpha = if (i as f64) < full { 1.0 } else { frac };
            b.par_chunks_mut(CHUNK)
                .zip(self.blocks.par_iter())
                .enumerate()
                .for_each(|(c, (out, blk))| {
                    let lo = c * CHUNK;
                    for (k, o) in out.iter_mut().enumerate() {
                        let v = lo + k;
                        let y = f(&a, blk, k, v);
                        *o = if alpha == 1.0 {
                            y
                        } else {
                            a[v].lerp_to(y, alpha)
                        };
                    }
                });
            std::mem::swap(&mut a, &mut b);
        }
        a
    }
}

/// Linear interpolation for the partial diffusion step.
trait Lerp {
    fn lerp_to(self, to: Self, t: f64) -> Self;
}

impl Lerp for DVec3 {
    fn lerp_to(self, to: Self, t: f64) -> Self {
        self + (to - self) * t
    }
}

impl Lerp for [f64; 3] {
    fn lerp_to(self, to: Self, t: f64) -> Self {
        [0, 1, 2].map(|i| self[i] + (to[i] - self[i]) * t)
    }
}

/// Principal curvatures and the direction of the larger from `[mean, deviator re, im]`:
/// `(k1, k2, cos θ, sin θ)` with `k1 ≥ k2`.
fn eigen(t: [f64; 3]) -> (f64, f64, f64, f64) {
    let [m, x, b] = t;
    let rad = x.hypot(b);
    if rad.is_nan() || rad <= 0.0 {
        return (m + rad, m - rad, 1.0, 0.0);
    }
    // Half-angle formulas for θ = atan2(b, x) / 2 ∈ (−π/2, π/2], each branch well conditioned.
    let (c, s) = if x >= 0.0 {
        let c = ((rad + x) / (2.0 * rad)).sqrt();
        (c, b / (2.0 * rad * c))
    } else {
        let s = ((rad - x) / (2.0 * rad)).sqrt().copysign(b);
        (b / (2.0 * rad * s), s)
    };
    (m + rad, m - rad, c, s)
}

/// The transport of a tensor deviator from the frame of `j` to the frame of `v`, as the unit
/// complex number `e^{−2iφ}`: φ is the angle, in `j`'s frame, of `v`'s first tangent rotated
/// into `j`'s tangent plane by the minimal rotation taking `n_v` to `n_j`. A deviator `z`
/// given in `j`'s frame is `z e^{−2iφ}` in `v`'s. Only called for `n_v·n_j > 0`.
#[inline]
fn transport(fv: &Frame, fj: &Frame) -> [f64; 2] {
    let c = fv.n.dot(fj.n);
    let m = (fv.n + fj.n) / (1.0 + c);
    let q = fv.u - m * fj.n.dot(fv.u);
    let (x, y) = (q.dot(fj.u), q.dot(fj.w));
    let h2 = x * x + y * y;
    if h2.is_nan() || h2 <= 0.0 {
        return [1.0, 0.0];
    }
    [(x * x - y * y) / h2, -2.0 * x * y / h2]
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

/// Re-express the symmetric tangent tensor `k = [k_uu, k_uw, k_ww]`, given in frame `src`, in
/// frame `dst`: the `dst` tangents are rotated into the `src` tangent plane by the minimal
/// rotation and the quadratic form is evaluated on them.
#[inline]
fn project(k: [f64; 3], src: &Frame, dst: &Frame) -> [f64; 3] {
    // For x ⟂ a, the minimal rotation taking a to b is x ↦ x − (b·x)/(1 + a·b) (a + b).
    let c = dst.n.dot(src.n);
    let (ru, rw) = if c <= -1.0 + 1e-12 {
        // Opposite normals: any half turn; quadratic forms are invariant under x → −x.
        (-dst.u, -dst.w)
    } else {
        let m = (dst.n + src.n) / (1.0 + c);
        (dst.u - m * src.n.dot(dst.u), dst.w - m * src.n.dot(dst.w))
    };
    let (u1, v1) = (ru.dot(src.u), ru.dot(src.w));
    let (u2, v2) = (rw.dot(src.u), rw.dot(src.w));
    [
        k[0] * u1 * u1 + 2.0 * k[1] * u1 * v1 + k[2] * v1 * v1,
        k[0] * u1 * u2 + k[1] * (u1 * v2 + v1 * u2) + k[2] * v1 * v2,
        k[0] * u2 * u2 + 2.0 * k[1] * u2 * v2 + k[2] * v2 * v2,
    ]
}

/// The corner of triangle `t` at vertex `v`.
#[inline]
fn corner_of(t: &[u32; 3], v: u32) -> Option<usize> {
    t.iter().position(|&x| x == v)
}

/// Mixed Voronoi corner areas of a triangle (Meyer et al. 2003): Voronoi areas for
/// non-obtuse triangles; for an obtuse one, half the area at the obtuse corner and a quarter
/// at the others. Also the cotangents of the corner angles. Zeros for degenerate triangles.
fn corner_areas(p: [DVec3; 3]) -> ([f64; 3], [f64; 3]) {
    let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]; // e[i] opposite corner i
    let twice = e[0].cross(e[1]).length();
    let area = 0.5 * twice;
    if area.is_nan() || area <= 0.0 || !area.is_finite() {
        return ([0.0; 3], [0.0; 3]);
    }
    // dot products at the corners: d[i] = (edges leaving corner i)
    let d = [-e[2].dot(e[1]), -e[0].dot(e[2]), -e[1].dot(e[0])];
    let cot = d.map(|x| x / twice);
    if !cot.iter().all(|c| c.is_finite()) {
        return ([0.0; 3], [0.0; 3]);
    }
    for i in 0..3 {
        if d[i] < 0.0 {
            let mut c = [0.25 * area; 3];
            c[i] = 0.5 * area;
            return (c, cot);
        }
    }
    let l2 = e.map(|x| x.length_squared());
    // corner i: edges to j and k, with lengths l2[k] (edge opposite k) and l2[j].
    let areas = [0usize, 1, 2].map(|i| {
        let j = (i + 1) % 3;
        let k = (i + 2) % 3;
        (l2[k] * cot[k] + l2[j] * cot[j]) / 8.0
    });
    (areas, cot)
}

/// The first tangent of a face frame with the normal `nf`: the first edge `p[2] − p[1]`
/// projected into the plane ⟂ `nf`, normalised (zero if degenerate).
#[inline]
fn face_tangent(p: [DVec3; 3], nf: DVec3) -> DVec3 {
    let e0 = p[2] - p[1];
    (e0 - nf * nf.dot(e0)).normalize_or_zero()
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
    let t = face_tangent(p, nf);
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

/// Vertex normals smoothed to several scales, for multi-scale shading.
///
/// `scales_mm` are standard deviations σ in mm, each finite and ≥ 0, in non-decreasing
/// order. The result has one field per scale: unit normals (Max-weighted one-ring normals,
/// [`super::normals::vertex_normals`], diffused over the mesh edges to a Gaussian of σ, with
/// the same diffusion as [`principal_curvatures`], then normalised); zero for vertices
/// without a face of positive area. σ = 0 gives the one-ring normals themselves.
///
/// The fields are computed incrementally: variances add under diffusion, so the field at σ_i
/// starts from the (unnormalised) field at σ_{i−1} and is diffused by
/// `√(σ_i² − σ_{i−1}²)` only. The total cost is that of one diffusion to the largest
/// scale, O((σ_max / mean edge)² · edges). Parallel and deterministic like
/// [`principal_curvatures`].
///
/// Errors on triangle indices out of range, non-finite positions and a negative, non-finite
/// or decreasing scale.
pub fn multiscale_normals(
    mesh: &Mesh,
    scales_mm: &[f64],
) -> Result<Vec<Vec<DVec3>>, CurvatureError> {
    let pos = &mesh.positions;
    let tris = &mesh.triangles;
    let nv = pos.len();
    let mut prev = 0.0;
    for &s in scales_mm {
        if !(s.is_finite() && s >= prev) {
            return Err(CurvatureError::InvalidScale(s));
        }
        prev = s;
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
    if scales_mm.is_empty() {
        return Ok(Vec::new());
    }
    let vf = Csr::vertex_faces(nv, tris);
    let raw = normals_from(pos, tris, &vf);
    let needs_step = scales_mm.iter().any(|&s| s > 0.0);
    let step = if needs_step {
        Some(vertex_pass(pos, tris, &vf, &raw, None, true).step)
    } else {
        None
    };
    drop(vf);
    let mut current = raw;
    let mut sigma_done = 0.0f64;
    let mut out = Vec::with_capacity(scales_mm.len());
    for &s in scales_mm {
        let inc2 = s * s - sigma_done * sigma_done;
        if let (Some(step), true) = (step.as_ref(), inc2 > 0.0) {
            current = step.diffuse(current, inc2.sqrt(), |x, b, k, v| {
                let (nbr, w, _) = b.row(k);
                let mut acc = x[v] * b.own[k];
                for (&j, &c) in nbr.iter().zip(w) {
                    acc += x[j as usize] * c;
                }
                acc
            });
            sigma_done = s;
        }
        out.push(
            current
                .par_iter()
                .with_min_len(4096)
                .map(|n| n.normalize_or_zero())
                .collect(),
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transport_is_consistent_both_ways_and_keeps_isotropic_tensors() {
        let a = Frame::from_normal(DVec3::new(0.1, 0.2, 1.0).normalize());
        let b = Frame::from_normal(DVec3::new(-0.3, 0.1, 1.0).normalize());
        let [x, y] = transport(&a, &b);
        let [p, q] = transport(&b, &a);
        // e^{-2iφ_ab} e^{-2iφ_ba} = 1 and unit length.
        assert!((x * p - y * q - 1.0).abs() < 1e-12 && (x * q + y * p).abs() < 1e-12);
        assert!((x.hypot(y) - 1.0).abs() < 1e-12);
        // The tensor of b carried to a agrees with `project` on the same minimal rotation.
        let k = [0.3, -0.1, 0.05];
        let z = (0.5 * (k[0] - k[2]), k[1]);
        let carried = (z.0 * x - z.1 * y, z.0 * y + z.1 * x);
        let direct = project(k, &b, &a);
        assert!((0.5 * (direct[0] - direct[2]) - carried.0).abs() < 1e-12);
        assert!((direct[1] - carried.1).abs() < 1e-12);
        assert!((0.5 * (direct[0] + direct[2]) - 0.5 * (k[0] + k[2])).abs() < 1e-12);
    }

    #[test]
    fn eigen_orders_and_orients() {
        // Input [mean, (a − c)/2, b]: [[1.5, 0], [0, 0.5]].
        let (k1, k2, c, s) = eigen([1.0, 0.5, 0.0]);
        assert_eq!((k1, k2), (1.5, 0.5));
        assert!((c - 1.0).abs() < 1e-15 && s.abs() < 1e-15);
        // [[a, b], [b, c]] = [[0, 1], [1, 0]]: k1 = 1 along (1, 1)/√2.
        let (k1, k2, c, s) = eigen([0.0, 0.0, 1.0]);
        assert!((k1 - 1.0).abs() < 1e-15 && (k2 + 1.0).abs() < 1e-15);
        assert!((c - s).abs() < 1e-15 && c > 0.0);
    }
}
