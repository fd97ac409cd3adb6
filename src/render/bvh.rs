//! A bounding volume hierarchy over the triangles of a mesh, for ray casting (ambient
//! occlusion, shadows, visibility of lines).
//!
//! # Build
//! Top-down binned surface-area-heuristic (SAH) build: at every node the triangle centroids
//! are binned into [`BINS`] slabs along each of the three axes, and the split plane with the
//! least estimated cost (traversal cost 1, intersection cost 1 per triangle, costs weighted by
//! the surface area of the child boxes) is taken; a node becomes a leaf when that is cheaper
//! and it holds at most [`MAX_LEAF`] triangles. Large nodes build their two halves in
//! parallel with rayon. Every step is a deterministic function of its input (in-place
//! partitions in a fixed order, no shared state), so the tree is identical for any number of
//! threads.
//!
//! # Layout
//! The tree is flattened depth first into 64-byte, cache-line aligned *node pairs*: the two
//! children of an inner node side by side, each an `f32` box (rounded outwards and padded,
//! see below) with either the range of its triangles (a leaf) or the index of the pair of its
//! own children. A traversal step fetches one cache line and tests both boxes at once. The
//! triangles' vertices are copied in leaf order as `f64`.
//!
//! # Robustness
//! Boxes are tested in `f32` (slab test); each box is padded by `2⁻²⁰ ×` the largest absolute
//! coordinate of the mesh (plus outward rounding), which covers the rounding of the ray
//! origin to `f32` and of the slab distances, so a box test never rejects a ray that meets a
//! triangle inside the box. Triangles are tested in `f64` with the watertight test of Woop,
//! Benthin & Wald (2013, "Watertight ray/triangle intersection"): a ray through a shared edge
//! or vertex of a closed mesh hits at least one of the triangles meeting there. Hits count for
//! `0 < t ≤ t_max` (a ray starting on a triangle does not hit it at `t = 0`).

use glam::DVec3;
use rayon::join;
use thiserror::Error;

use crate::mesh::Mesh;

/// Number of SAH bins per axis.
pub const BINS: usize = 16;

/// Largest number of triangles in a leaf: nodes with more are always split (by the SAH, or by
/// count when all their centroids coincide).
pub const MAX_LEAF: usize = 8;

/// Nodes with at least this many triangles build their children in parallel.
const PARALLEL_MIN: usize = 4096;

/// Depth limit of the build (and so of the traversal stack).
const MAX_DEPTH: usize = 60;

/// Errors of the BVH build.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BvhError {
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} names vertex {index}, but the mesh has {vertex_count} vertices")]
    IndexOutOfRange {
        /// Index of the triangle.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertices of the mesh.
        vertex_count: usize,
    },
    /// A vertex used by a triangle has a NaN or infinite coordinate.
    #[error("vertex {vertex} (used by triangle {triangle}) has a non-finite position")]
    NonFinite {
        /// Index of the vertex.
        vertex: u32,
        /// Index of the first triangle found using it.
        triangle: usize,
    },
    /// The mesh has more triangles than a `u32` can index.
    #[error("{0} triangles are more than the BVH can index")]
    TooManyTriangles(usize),
}

/// A ray–triangle intersection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit point is `origin + t · dir` (mm when `dir` is a unit vector).
    pub t: f64,
    /// Index of the triangle in the mesh's triangle list.
    pub triangle: u32,
    /// Barycentric weights of the triangle's three vertices (in the order of the triangle's
    /// indices) at the hit point; they sum to 1.
    pub barycentrics: [f64; 3],
}

/// The two children of an inner node (64 bytes, one cache line). Child `k` has the box
/// `lo[axis][k] ..= hi[axis][k]`; `meta[k] == INNER` makes `index[k]` the pair of its own
/// children, otherwise it is a leaf of `meta[k]` triangles from `index[k]` on.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
struct Pair {
    lo: [[f32; 2]; 3],
    hi: [[f32; 2]; 3],
    index: [u32; 2],
    meta: [u32; 2],
}

const INNER: u32 = u32::MAX;

/// A bounding volume hierarchy over the triangles of a mesh (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// Pair 0 holds the root's children (or the root leaf and an empty leaf).
    pairs: Vec<Pair>,
    /// The root's box (empty when there are no triangles).
    root_lo: [f32; 3],
    root_hi: [f32; 3],
    /// Triangle vertices in leaf order.
    tris: Vec<[DVec3; 3]>,
    /// Original triangle index, in leaf order.
    ids: Vec<u32>,
}

/// Axis-aligned box in `f64` during the build.
#[derive(Debug, Clone, Copy)]
struct Aabb {
    lo: DVec3,
    hi: DVec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: DVec3::splat(f64::INFINITY),
        hi: DVec3::splat(f64::NEG_INFINITY),
    };

    #[inline]
    fn grow(&mut self, b: &Aabb) {
        self.lo = self.lo.min(b.lo);
        self.hi = self.hi.max(b.hi);
    }

    #[inline]
    fn grow_point(&mut self, p: DVec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }

    /// Half the surface area (enough for cost ratios); 0 for an empty box.
    #[inline]
    fn half_area(&self) -> f64 {
        let d = self.hi - self.lo;
        if d.x < 0.0 {
            0.0
        } else {
            d.x * d.y + d.y * d.z + d.z * d.x
        }
    }
}

/// Per-triangle build input (partitioned in place, so the build streams through memory).
#[derive(Debug, Clone, Copy)]
struct Prim {
    bounds: Aabb,
    centroid: DVec3,
    id: u32,
}

/// The tree during the build.
enum BuildNode {
    Leaf {
        bounds: Aabb,
        start: usize,
        count: usize,
    },
    Inner {
        bounds: Aabb,
        children: Box<(BuildNode, BuildNode)>,
    },
}

impl BuildNode {
    fn bounds(&self) -> &Aabb {
        match self {
            BuildNode::Leaf { bounds, .. } | BuildNode::Inner { bounds, .. } => bounds,
        }
    }

    fn count_inner(&self) -> usize {
        match self {
            BuildNode::Leaf { .. } => 0,
            BuildNode::Inner { children, .. } => {
                1 + children.0.count_inner() + children.1.count_inner()
            }
        }
    }
}

/// Traversal stack depth (the build never goes deeper than `MAX_DEPTH`).
const STACK: usize = MAX_DEPTH + 4;

impl Bvh {
    /// Build over a mesh's triangles (see [`Bvh::build`]).
    pub fn from_mesh(mesh: &Mesh) -> Result<Bvh, BvhError> {
        Bvh::build(&mesh.positions, &mesh.triangles)
    }

    /// Build over `triangles` indexing `positions` (mm). Degenerate triangles are kept (rays
    /// never hit them). Fails on an index out of range or a non-finite position of a vertex
    /// that a triangle uses.
    pub fn build(positions: &[DVec3], triangles: &[[u32; 3]]) -> Result<Bvh, BvhError> {
        if triangles.len() >= u32::MAX as usize {
            return Err(BvhError::TooManyTriangles(triangles.len()));
        }
        let mut scale = 0.0f64;
        for (ti, t) in triangles.iter().enumerate() {
            for &i in t {
                let Some(p) = positions.get(i as usize) else {
                    return Err(BvhError::IndexOutOfRange {
                        triangle: ti,
                        index: i,
                        vertex_count: positions.len(),
                    });
                };
                if !p.is_finite() {
                    return Err(BvhError::NonFinite {
                        vertex: i,
                        triangle: ti,
                    });
                }
                scale = scale.max(p.abs().max_element());
            }
        }
        if triangles.is_empty() {
            return Ok(Bvh {
                pairs: Vec::new(),
                root_lo: [f32::INFINITY; 3],
                root_hi: [f32::NEG_INFINITY; 3],
                tris: Vec::new(),
                ids: Vec::new(),
            });
        }
        let mut prims: Vec<Prim> = triangles
            .iter()
            .enumerate()
            .map(|(id, t)| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                Prim {
                    bounds: Aabb {
                        lo: a.min(b).min(c),
                        hi: a.max(b).max(c),
                    },
                    centroid: (a + b + c) / 3.0,
                    id: id as u32,
                }
            })
            .collect();
        let root = build_node(&mut prims, 0, 0);
        let pad = scale * (2f64).powi(-20) + f64::from(f32::MIN_POSITIVE);
        let rounded = Rounded(pad);
        let mut pairs = Vec::with_capacity(root.count_inner().max(1));
        match &root {
            BuildNode::Inner { children, .. } => {
                emit(&children.0, &children.1, &mut pairs, &rounded);
            }
            leaf => {
                let empty = BuildNode::Leaf {
                    bounds: Aabb::EMPTY,
                    start: 0,
                    count: 0,
                };
                emit(leaf, &empty, &mut pairs, &rounded);
            }
        }
        let rb = root.bounds();
        let ids: Vec<u32> = prims.iter().map(|p| p.id).collect();
        let tris = ids
            .iter()
            .map(|&i| triangles[i as usize].map(|v| positions[v as usize]))
            .collect();
        Ok(Bvh {
            pairs,
            root_lo: rb.lo.to_array().map(|x| rounded.down(x)),
            root_hi: rb.hi.to_array().map(|x| rounded.up(x)),
            tris,
            ids,
        })
    }

    /// Number of triangles in the hierarchy.
    pub fn triangle_count(&self) -> usize {
        self.ids.len()
    }

    /// Number of nodes (inner nodes and leaves).
    pub fn node_count(&self) -> usize {
        if self.pairs.is_empty() {
            0
        } else {
            2 * self.pairs.len() + 1
        }
    }

    /// The box around all triangles `(min, max)` in mm (slightly padded); `None` when empty.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        if self.pairs.is_empty() {
            return None;
        }
        Some((
            DVec3::from(self.root_lo.map(f64::from)),
            DVec3::from(self.root_hi.map(f64::from)),
        ))
    }

    /// True when the ray `origin + t · dir` (origin in mm; `dir` need not be unit, `t` is in
    /// units of its length) hits any triangle with `0 < t ≤ t_max`. Stops at the first hit
    /// found. A zero or non-finite `dir`, or a NaN `t_max`, gives `false`.
    pub fn occluded(&self, origin: DVec3, dir: DVec3, t_max: f64) -> bool {
        let Some(ray) = Ray::new(origin, dir, t_max) else {
            return false;
        };
        let t_box = box_limit(ray.t_max);
        if self.pairs.is_empty() || !ray.hits_box(&self.root_lo, &self.root_hi, t_box) {
            return false;
        }
        let mut stack = [0u32; STACK];
        let mut sp = 0usize;
        let mut pair = 0usize;
        loop {
            let p = &self.pairs[pair];
            let (near, hit) = ray.hits_pair(p, t_box);
            let mut next = [0u32; 2];
            let mut n_next = 0;
            for k in [near, 1 - near] {
                if !hit[k] {
                    continue;
                }
                if p.meta[k] == INNER {
                    next[n_next] = p.index[k];
                    n_next += 1;
                } else {
                    let start = p.index[k] as usize;
                    for tri in &self.tris[start..start + p.meta[k] as usize] {
                        if ray.intersect(tri, ray.t_max).is_some() {
                            return true;
                        }
                    }
                }
            }
            match n_next {
                2 => {
                    stack[sp] = next[1];
                    sp += 1;
                    pair = next[0] as usize;
                }
                1 => pair = next[0] as usize,
                _ => {
                    if sp == 0 {
                        return false;
                    }
                    sp -= 1;
                    pair = stack[sp] as usize;
                }
            }
        }
    }

    /// The nearest triangle hit by the ray `origin + t · dir` with `0 < t ≤ t_max` (see
    /// [`Bvh::occluded`] for the units). Of two hits at exactly the same `t`, the one with the
    /// lower triangle index is returned, so the answer does not depend on the tree.
    pub fn closest_hit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        let mut ray = Ray::new(origin, dir, t_max)?;
        if self.pairs.is_empty() || !ray.hits_box(&self.root_lo, &self.root_hi, box_limit(t_max)) {
            return None;
        }
        let mut best: Option<Hit> = None;
        let mut stack = [(0u32, 0f32); STACK];
        let mut sp = 0usize;
        let mut pair = 0usize;
        loop {
            let p = &self.pairs[pair];
            let t_box = box_limit(ray.t_max);
            let (near, hit, t_near) = ray.hits_pair_near(p, t_box);
            let mut next = [(0u32, 0f32); 2];
            let mut n_next = 0;
            for k in [near, 1 - near] {
                if !hit[k] {
                    continue;
                }
                if p.meta[k] == INNER {
                    next[n_next] = (p.index[k], t_near[k]);
                    n_next += 1;
                } else {
                    let start = p.index[k] as usize;
                    let tris = &self.tris[start..start + p.meta[k] as usize];
                    for (j, tri) in tris.iter().enumerate() {
                        if let Some((t, b)) = ray.intersect(tri, ray.t_max) {
                            let id = self.ids[start + j];
                            let better = match &best {
                                None => true,
                                Some(h) => t < h.t || (t == h.t && id < h.triangle),
                            };
                            if better {
                                ray.t_max = t;
                                best = Some(Hit {
                                    t,
                                    triangle: id,
                                    barycentrics: b,
                                });
                            }
                        }
                    }
                }
            }
            match n_next {
                2 => {
                    stack[sp] = next[1];
                    sp += 1;
                    pair = next[0].0 as usize;
                }
                1 => pair = next[0].0 as usize,
                _ => loop {
                    if sp == 0 {
                        return best;
                    }
                    sp -= 1;
                    let (i, tn) = stack[sp];
                    // skip subtrees that start beyond the nearest hit found since
                    if tn <= box_limit(ray.t_max) * (1.0 + 4.0 * f32::EPSILON) {
                        pair = i as usize;
                        break;
                    }
                },
            }
        }
    }
}

/// `t_max` as an `f32` box limit, rounded up.
#[inline]
fn box_limit(t: f64) -> f32 {
    let f = t as f32;
    if f64::from(f) < t { f.next_up() } else { f }
}

/// A ray prepared for traversal.
struct Ray {
    origin: DVec3,
    t_max: f64,
    /// `f32` origin and inverse direction for the box tests.
    o: [f32; 3],
    inv: [f32; 3],
    /// Per axis: 1 when the direction is negative (the near slab is the box's `hi`).
    neg: [usize; 3],
    /// Watertight test set-up: the dominant axis `kz` last, and the shear.
    k: [usize; 3],
    shear: DVec3,
}

impl Ray {
    fn new(origin: DVec3, dir: DVec3, t_max: f64) -> Option<Ray> {
        if !(origin.is_finite() && dir.is_finite()) || dir == DVec3::ZERO || t_max.is_nan() {
            return None;
        }
        let t_max = t_max.min(f64::MAX);
        if t_max <= 0.0 {
            return None;
        }
        let a = dir.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let shear = DVec3::new(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0 / dir[kz]);
        // the near slab follows the sign of the inverse (1 / −0 = −∞ counts as negative)
        let inv = [0, 1, 2].map(|i| (1.0 / dir[i]) as f32);
        Some(Ray {
            origin,
            t_max,
            o: origin.to_array().map(|c| c as f32),
            inv,
            neg: inv.map(|x| usize::from(x < 0.0)),
            k: [kx, ky, kz],
            shear,
        })
    }

    /// Slab test of one box against `[0, t_max]`.
    #[inline]
    fn hits_box(&self, lo: &[f32; 3], hi: &[f32; 3], t_max: f32) -> bool {
        let mut t0 = 0.0f32;
        let mut t1 = t_max;
        for i in 0..3 {
            let a = (lo[i] - self.o[i]) * self.inv[i];
            let b = (hi[i] - self.o[i]) * self.inv[i];
            // NaN (0 · ∞) leaves the interval unchanged: `max`/`min` ignore it.
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        t0 <= t1 * (1.0 + 4.0 * f32::EPSILON)
    }

    /// Slab test of both boxes of a pair: entry distances and hit flags.
    #[inline(always)]
    fn pair_slabs(&self, p: &Pair, t_max: f32) -> ([f32; 2], [bool; 2]) {
        let mut t0 = [0.0f32; 2];
        let mut t1 = [t_max; 2];
        for i in 0..3 {
            let (near, far) = if self.neg[i] == 1 {
                (&p.hi[i], &p.lo[i])
            } else {
                (&p.lo[i], &p.hi[i])
            };
            for k in 0..2 {
                // with the near slab chosen by the direction's sign, no min/max per slab is
                // needed; a NaN (0 · ∞) is ignored by `max`/`min`
                t0[k] = t0[k].max((near[k] - self.o[i]) * self.inv[i]);
                t1[k] = t1[k].min((far[k] - self.o[i]) * self.inv[i]);
            }
        }
        let slack = 1.0 + 4.0 * f32::EPSILON;
        (t0, [t0[0] <= t1[0] * slack, t0[1] <= t1[1] * slack])
    }

    /// [`Ray::pair_slabs`] with the nearer child first (`0` or `1`).
    #[inline]
    fn hits_pair(&self, p: &Pair, t_max: f32) -> (usize, [bool; 2]) {
        let (t0, hit) = self.pair_slabs(p, t_max);
        (usize::from(t0[1] < t0[0]), hit)
    }

    /// [`Ray::hits_pair`] with the entry distances.
    #[inline]
    fn hits_pair_near(&self, p: &Pair, t_max: f32) -> (usize, [bool; 2], [f32; 2]) {
        let (t0, hit) = self.pair_slabs(p, t_max);
        (usize::from(t0[1] < t0[0]), hit, t0)
    }

    /// Watertight ray–triangle test: `(t, barycentrics)` for a hit with `0 < t ≤ t_max`.
    #[inline]
    fn intersect(&self, tri: &[DVec3; 3], t_max: f64) -> Option<(f64, [f64; 3])> {
        let [kx, ky, kz] = self.k;
        let a = tri[0] - self.origin;
        let b = tri[1] - self.origin;
        let c = tri[2] - self.origin;
        let s = self.shear;
        let ax = a[kx] - s.x * a[kz];
        let ay = a[ky] - s.y * a[kz];
        let bx = b[kx] - s.x * b[kz];
        let by = b[ky] - s.y * b[kz];
        let cx = c[kx] - s.x * c[kz];
        let cy = c[ky] - s.y * c[kz];
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let t_scaled = u * (s.z * a[kz]) + v * (s.z * b[kz]) + w * (s.z * c[kz]);
        let inv_det = 1.0 / det;
        let t = t_scaled * inv_det;
        if !(t > 0.0 && t <= t_max) {
            return None;
        }
        Some((t, [u * inv_det, v * inv_det, w * inv_det]))
    }
}

/// Build the subtree over `prims` (`start` is the position of `prims[0]` in the full list).
fn build_node(prims: &mut [Prim], start: usize, depth: usize) -> BuildNode {
    let mut bounds = Aabb::EMPTY;
    let mut cb = Aabb::EMPTY;
    for p in prims.iter() {
        bounds.grow(&p.bounds);
        cb.grow_point(p.centroid);
    }
    let n = prims.len();
    let leaf = BuildNode::Leaf {
        bounds,
        start,
        count: n,
    };
    if n == 1 {
        return leaf;
    }
    let split = if depth + 1 >= MAX_DEPTH {
        None
    } else {
        best_split(prims, &bounds, &cb)
    };
    let mid = match split {
        Some((axis, bin, cost)) => {
            if n <= MAX_LEAF && cost >= n as f64 {
                return leaf;
            }
            let (lo, ext) = (cb.lo[axis], cb.hi[axis] - cb.lo[axis]);
            partition(prims, |p| bin_of(p.centroid[axis], lo, ext) < bin)
        }
        None => {
            if n <= MAX_LEAF || depth + 1 >= MAX_DEPTH {
                return leaf;
            }
            // all centroids coincide: split by count
            n / 2
        }
    };
    let (left_prims, right_prims) = prims.split_at_mut(mid);
    let (left, right) = if n >= PARALLEL_MIN {
        join(
            || build_node(left_prims, start, depth + 1),
            || build_node(right_prims, start + mid, depth + 1),
        )
    } else {
        (
            build_node(left_prims, start, depth + 1),
            build_node(right_prims, start + mid, depth + 1),
        )
    };
    BuildNode::Inner {
        bounds,
        children: Box::new((left, right)),
    }
}

#[inline]
fn bin_of(c: f64, lo: f64, ext: f64) -> usize {
    let b = ((c - lo) / ext * BINS as f64) as usize;
    b.min(BINS - 1)
}

/// The best SAH split `(axis, first bin of the right side, cost)` with cost relative to one
/// triangle intersection in the node (a leaf costs `n`); `None` when no axis has a centroid
/// extent or no split leaves both sides non-empty.
fn best_split(prims: &[Prim], bounds: &Aabb, cb: &Aabb) -> Option<(usize, usize, f64)> {
    let area = bounds.half_area();
    let mut best: Option<(usize, usize, f64)> = None;
    let mut count = [[0usize; BINS]; 3];
    let mut boxes = [[Aabb::EMPTY; BINS]; 3];
    let lo = cb.lo;
    let ext = cb.hi - cb.lo;
    for p in prims {
        for axis in 0..3 {
            if ext[axis] > 0.0 {
                let b = bin_of(p.centroid[axis], lo[axis], ext[axis]);
                count[axis][b] += 1;
                boxes[axis][b].grow(&p.bounds);
            }
        }
    }
    for axis in 0..3 {
        // (ext is never NaN: the positions are finite)
        if ext[axis] <= 0.0 {
            continue;
        }
        let (count, boxes) = (&count[axis], &boxes[axis]);
        // right-to-left sweep: area and count of bins k.. for k = 1..BINS
        let mut right_area = [0.0f64; BINS];
        let mut right_count = [0usize; BINS];
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0usize;
        for k in (1..BINS).rev() {
            acc.grow(&boxes[k]);
            cnt += count[k];
            right_area[k] = acc.half_area();
            right_count[k] = cnt;
        }
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0usize;
        for k in 1..BINS {
            acc.grow(&boxes[k - 1]);
            cnt += count[k - 1];
            if cnt == 0 || right_count[k] == 0 {
                continue;
            }
            let cost = if area > 0.0 {
                1.0 + (acc.half_area() * cnt as f64 + right_area[k] * right_count[k] as f64) / area
            } else {
                1.0 + (cnt.max(right_count[k])) as f64
            };
            if best.is_none_or(|(_, _, c)| cost < c) {
                best = Some((axis, k, cost));
            }
        }
    }
    best
}

/// In-place partition: elements with `left(e)` first; returns their number.
fn partition(prims: &mut [Prim], left: impl Fn(&Prim) -> bool) -> usize {
    let mut i = 0usize;
    let mut j = prims.len();
    while i < j {
        if left(&prims[i]) {
            i += 1;
        } else {
            j -= 1;
            prims.swap(i, j);
        }
    }
    i
}

/// Outward rounding of `f64` box coordinates to `f32`, with a pad (mm).
struct Rounded(f64);

impl Rounded {
    fn down(&self, x: f64) -> f32 {
        let x = x - self.0;
        let f = x as f32;
        if f64::from(f) > x { f.next_down() } else { f }
    }

    fn up(&self, x: f64) -> f32 {
        let x = x + self.0;
        let f = x as f32;
        if f64::from(f) < x { f.next_up() } else { f }
    }
}

/// Append the pair of children `a`, `b` and then, depth first, the pairs below them; returns
/// the index of the pair.
fn emit(a: &BuildNode, b: &BuildNode, out: &mut Vec<Pair>, r: &Rounded) -> u32 {
    let at = out.len();
    out.push(Pair {
        lo: [[0.0; 2]; 3],
        hi: [[0.0; 2]; 3],
        index: [0; 2],
        meta: [0; 2],
    });
    for (k, child) in [a, b].into_iter().enumerate() {
        let bounds = child.bounds();
        let (index, meta) = match child {
            BuildNode::Leaf { start, count, .. } => (*start as u32, *count as u32),
            BuildNode::Inner { children, .. } => (emit(&children.0, &children.1, out, r), INNER),
        };
        let p = &mut out[at];
        for axis in 0..3 {
            p.lo[axis][k] = if bounds.lo[axis].is_finite() {
                r.down(bounds.lo[axis])
            } else {
                f32::INFINITY
            };
            p.hi[axis][k] = if bounds.hi[axis].is_finite() {
                r.up(bounds.hi[axis])
            } else {
                f32::NEG_INFINITY
            };
        }
        p.index[k] = index;
        p.meta[k] = meta;
    }
    at as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::rng::Rng;

    /// Brute-force reference: the same triangle test over all triangles.
    fn brute(
        positions: &[DVec3],
        tris: &[[u32; 3]],
        o: DVec3,
        d: DVec3,
        t_max: f64,
    ) -> Option<Hit> {
        let ray = Ray::new(o, d, t_max)?;
        let mut best: Option<Hit> = None;
        for (i, t) in tris.iter().enumerate() {
            let v = t.map(|k| positions[k as usize]);
            if let Some((t, b)) = ray.intersect(&v, t_max)
                && best.is_none_or(|h| t < h.t || (t == h.t && (i as u32) < h.triangle))
            {
                best = Some(Hit {
                    t,
                    triangle: i as u32,
                    barycentrics: b,
                });
            }
        }
        best
    }

    fn random_mesh(rng: &mut Rng, n: usize) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut pos = Vec::new();
        let mut tris = Vec::new();
        for k in 0..n {
            let c = DVec3::new(
                rng.range(-50.0, 50.0),
                rng.range(-50.0, 50.0),
                rng.range(-50.0, 50.0),
            );
            let s = rng.range(0.5, 8.0);
            for _ in 0..3 {
                pos.push(c + DVec3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s)));
            }
            tris.push([3 * k as u32, 3 * k as u32 + 1, 3 * k as u32 + 2]);
        }
        (pos, tris)
    }

    fn random_dir(rng: &mut Rng) -> DVec3 {
        loop {
            let d = DVec3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
                return d.normalize();
            }
        }
    }

    #[test]
    fn matches_brute_force_on_random_rays() {
        let mut rng = Rng::new(7);
        let (pos, tris) = random_mesh(&mut rng, 2000);
        let bvh = Bvh::build(&pos, &tris).unwrap();
        assert_eq!(bvh.triangle_count(), 2000);
        let mut hits = 0;
        for k in 0..4000 {
            let o = DVec3::new(
                rng.range(-70.0, 70.0),
                rng.range(-70.0, 70.0),
                rng.range(-70.0, 70.0),
            );
            let mut d = random_dir(&mut rng) * rng.range(0.1, 3.0);
            // axis-parallel rays, with +0 and -0 components
            match k % 6 {
                1 => d = DVec3::new(0.0, -0.0, d.z),
                2 => d = DVec3::new(-0.0, d.y, 0.0),
                3 => d.x = -0.0,
                _ => {}
            }
            let t_max = if k % 3 == 0 {
                f64::INFINITY
            } else {
                rng.range(1.0, 80.0)
            };
            let want = brute(&pos, &tris, o, d, t_max);
            let got = bvh.closest_hit(o, d, t_max);
            assert_eq!(got, want, "ray {k}");
            assert_eq!(bvh.occluded(o, d, t_max), want.is_some(), "ray {k}");
            hits += want.is_some() as usize;
        }
        assert!(hits > 500, "too few hits to be a test: {hits}");
    }

    #[test]
    fn closed_mesh_is_watertight_along_edges_and_vertices() {
        let sphere = crate::synth::icosphere(10.0, 3);
        let bvh = Bvh::from_mesh(&sphere).unwrap();
        let c = DVec3::ZERO;
        let mut rays = 0;
        // rays from the centre through every vertex and through every edge midpoint must
        // leave the closed sphere through some triangle
        for t in &sphere.triangles {
            let v = t.map(|i| sphere.positions[i as usize]);
            for k in 0..3 {
                for target in [v[k], (v[k] + v[(k + 1) % 3]) * 0.5] {
                    let d = target - c;
                    let h = bvh.closest_hit(c, d, f64::INFINITY).unwrap();
                    assert!((h.t - 1.0).abs() < 1e-9, "t = {}", h.t);
                    assert!(bvh.occluded(c, d, f64::INFINITY));
                    rays += 1;
                }
            }
        }
        assert!(rays > 1000);
        // rays in the plane of a face, along its edge line, from outside
        let mut rng = Rng::new(3);
        for _ in 0..500 {
            let ti = (rng.next_u64() % sphere.triangles.len() as u64) as usize;
            let v = sphere.triangles[ti].map(|i| sphere.positions[i as usize]);
            let d = v[1] - v[0];
            let o = v[0] - d * rng.range(0.5, 3.0);
            let want = brute(&sphere.positions, &sphere.triangles, o, d, f64::INFINITY);
            assert_eq!(bvh.closest_hit(o, d, f64::INFINITY), want);
        }
    }

    #[test]
    fn grazing_and_axis_aligned_rays_on_a_grid() {
        // a flat grid of unit squares in z = 0; rays straight down through vertices, edges
        // and centres must all hit (shared edges and vertices included)
        let n = 20u32;
        let mut pos = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                pos.push(DVec3::new(i as f64, j as f64, 0.0));
            }
        }
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                tris.push([a, a + 1, a + n + 2]);
                tris.push([a, a + n + 2, a + n + 1]);
            }
        }
        let bvh = Bvh::build(&pos, &tris).unwrap();
        for j in 0..=2 * n {
            for i in 0..=2 * n {
                let o = DVec3::new(i as f64 * 0.5, j as f64 * 0.5, 5.0);
                let h = bvh.closest_hit(o, -DVec3::Z, 10.0).unwrap();
                assert!((h.t - 5.0).abs() < 1e-12);
                assert!((h.barycentrics.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                // a ray along the plane's own edges lies in the plane: never a hit
                assert!(!bvh.occluded(o - DVec3::Z * 5.0, DVec3::X, 100.0));
            }
        }
        // t_max just short of the plane
        assert!(!bvh.occluded(DVec3::new(3.3, 4.4, 1.0), -DVec3::Z, 0.999_999));
        assert!(bvh.occluded(DVec3::new(3.3, 4.4, 1.0), -DVec3::Z, 1.0));
    }

    #[test]
    fn build_is_the_same_for_any_thread_count() {
        let mut rng = Rng::new(11);
        let (pos, tris) = random_mesh(&mut rng, 20_000);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| Bvh::build(&pos, &tris).unwrap());
        let b = three.install(|| Bvh::build(&pos, &tris).unwrap());
        assert_eq!(a, b);
        // leaves hold at most MAX_LEAF triangles and cover every triangle once
        let mut seen = vec![false; tris.len()];
        for p in &a.pairs {
            for k in 0..2 {
                if p.meta[k] != INNER {
                    assert!(p.meta[k] as usize <= MAX_LEAF);
                    for i in p.index[k]..p.index[k] + p.meta[k] {
                        assert!(!seen[a.ids[i as usize] as usize]);
                        seen[a.ids[i as usize] as usize] = true;
                    }
                }
            }
        }
        assert_eq!(std::mem::size_of::<Pair>(), 64);
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn errors_and_empty() {
        let pos = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        assert_eq!(
            Bvh::build(&pos, &[[0, 1, 3]]),
            Err(BvhError::IndexOutOfRange {
                triangle: 0,
                index: 3,
                vertex_count: 3
            })
        );
        let bad = vec![DVec3::ZERO, DVec3::X, DVec3::new(f64::NAN, 0.0, 0.0)];
        assert!(matches!(
            Bvh::build(&bad, &[[0, 1, 2]]),
            Err(BvhError::NonFinite { vertex: 2, .. })
        ));
        let empty = Bvh::build(&pos, &[]).unwrap();
        assert!(!empty.occluded(DVec3::ZERO, DVec3::Z, 1.0));
        assert!(empty.closest_hit(DVec3::ZERO, DVec3::Z, 1.0).is_none());
        let one = Bvh::build(&pos, &[[0, 1, 2]]).unwrap();
        let o = DVec3::new(0.25, 0.25, 1.0);
        assert!(one.occluded(o, -DVec3::Z, 2.0));
        assert!(!one.occluded(o, DVec3::ZERO, 2.0));
        assert!(!one.occluded(o, -DVec3::Z, f64::NAN));
        let h = one.closest_hit(o, -DVec3::Z * 2.0, 2.0).unwrap();
        assert!((h.t - 0.5).abs() < 1e-15);
        let p =
            pos[0] * h.barycentrics[0] + pos[1] * h.barycentrics[1] + pos[2] * h.barycentrics[2];
        assert!((p - DVec3::new(0.25, 0.25, 0.0)).length() < 1e-15);
    }
}
