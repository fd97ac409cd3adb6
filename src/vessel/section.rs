//! Exact plane sections of meshes.
//!
//! # Method
//! For a plane through `point` with unit `normal`, every vertex gets the signed distance
//! `d = (p − point) · normal` (millimetres). A vertex with `d = 0` counts as being on the
//! positive side (symbolic perturbation), so every triangle is either untouched or crossed
//! with exactly one segment, and no segment degenerates into a point *topologically*. The
//! segment's two ends lie on two triangle edges; the crossing point of an edge `(u, v)` is
//! computed from the edge in a canonical order (lower vertex index first,
//! `p = p_u + t (p_v − p_u)`, `t = d_u / (d_u − d_v)`), so the two triangles sharing an edge
//! produce the bit-identical point.
//!
//! Segments are chained into polylines **by edge identity** (the undirected vertex pair),
//! never by distance: ends meeting on an edge used by exactly two crossed triangles are joined.
//! An edge used by one crossed triangle (an open boundary) ends an open chain; an edge used by
//! more than two (a non-manifold fin) ends every chain that reaches it. Closed, consistently
//! oriented meshes therefore give closed loops; open scans give open chains.
//!
//! Every segment is oriented along `normal × n_triangle` (the triangle's winding normal), and
//! every polyline is traversed in the direction most of its segments agree with. For a closed,
//! outward-oriented solid the loops run counter-clockwise about `normal` around the material
//! (clockwise around holes). A closed polyline starts at the crossing of its lowest edge
//! (by vertex indices); the polylines are sorted by their first point. Consecutive points that
//! are exactly equal (a vertex lying on the plane is the crossing point of all its edges) are
//! merged, and polylines with fewer than two distinct points (three for closed ones) are
//! dropped. The result depends only on the mesh and the plane, not on the thread count.
//!
//! Cost: O(V + F) per plane, parallel over vertices and triangles ([`plane_section`]) or over
//! planes ([`SectionIndex::sections`]).

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;

/// A plane through `point` with unit `normal` (scan coordinates, millimetres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub point: DVec3,
    /// Unit normal; the positive side is where `(p − point) · normal ≥ 0`.
    pub normal: DVec3,
}

impl Plane {
    /// A plane with the normal normalised; `None` when the normal has no direction or a
    /// coordinate is not finite.
    pub fn new(point: DVec3, normal: DVec3) -> Option<Plane> {
        if !point.is_finite() {
            return None;
        }
        let normal = normal.try_normalize()?;
        Some(Plane { point, normal })
    }

    /// Signed distance of `p` from the plane (mm).
    pub fn distance(&self, p: DVec3) -> f64 {
        (p - self.point).dot(self.normal)
    }
}

/// One chain of section points (scan coordinates, mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polyline {
    pub points: Vec<DVec3>,
    /// The last point joins the first (the first point is not repeated at the end).
    pub closed: bool,
}

impl Polyline {
    /// Total length (mm), including the closing segment of a closed polyline.
    pub fn length(&self) -> f64 {
        let open: f64 = self.points.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        match (self.closed, self.points.first(), self.points.last()) {
            (true, Some(a), Some(b)) => open + (*a - *b).length(),
            _ => open,
        }
    }
}

/// The section of a mesh by a plane: closed loops and open chains.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Section {
    pub polylines: Vec<Polyline>,
}

/// Undirected edge key: lower vertex index in the high 32 bits.
#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (u64::from(lo) << 32) | u64::from(hi)
}

/// The section of `mesh` by the plane through `point` with normal `normal` (need not be
/// unit). An empty section when the normal is zero or not finite. See the module docs for
/// the method; O(V + F), parallel inside.
pub fn plane_section(mesh: &Mesh, point: DVec3, normal: DVec3) -> Section {
    match Plane::new(point, normal) {
        Some(plane) => section_core(mesh, &plane, None, true),
        None => Section::default(),
    }
}

/// The edge map of a mesh, built once and reused for many planes.
///
/// It holds every valid triangle (indices in range, three distinct vertices) with its three
/// undirected edge keys in sorted order, so a section only evaluates the plane and walks the
/// crossed triangles. Identity of edges is the vertex pair, exactly as in [`plane_section`],
/// and the results are identical.
#[derive(Debug, Clone)]
pub struct SectionIndex<'a> {
    mesh: &'a Mesh,
    /// Triangles that can be crossed (valid indices, distinct vertices).
    valid: Vec<u32>,
    /// Distinct undirected edges (sorted `edge_key`s) with the number of valid triangles using
    /// each (1 boundary, 2 manifold, more: non-manifold); built on first use, since sections
    /// do not need it.
    edges: std::sync::OnceLock<(Vec<u64>, Vec<u32>)>,
}

impl<'a> SectionIndex<'a> {
    /// Build the index: O(F), parallel (the edge statistics are built on first use).
    pub fn new(mesh: &'a Mesh) -> SectionIndex<'a> {
        let n = mesh.positions.len();
        let valid: Vec<u32> = (0..mesh.triangles.len())
            .into_par_iter()
            .filter(|&t| valid_triangle(&mesh.triangles[t], n))
            .map(|t| t as u32)
            .collect();
        SectionIndex {
            mesh,
            valid,
            edges: std::sync::OnceLock::new(),
        }
    }

    /// The distinct edges and their use counts: O(F log F), parallel sort.
    fn edge_map(&self) -> &(Vec<u64>, Vec<u32>) {
        self.edges.get_or_init(|| {
            let tris = &self.mesh.triangles;
            let mut keys: Vec<u64> = self
                .valid
                .par_iter()
                .flat_map_iter(|&t| {
                    let [a, b, c] = tris[t as usize];
                    [edge_key(a, b), edge_key(b, c), edge_key(c, a)]
                })
                .collect();
            keys.par_sort_unstable();
            let mut edges = Vec::with_capacity(keys.len() / 2 + 1);
            let mut edge_use: Vec<u32> = Vec::with_capacity(keys.len() / 2 + 1);
            for k in keys {
                if edges.last() == Some(&k) {
                    if let Some(u) = edge_use.last_mut() {
                        *u += 1;
                    }
                } else {
                    edges.push(k);
                    edge_use.push(1);
                }
            }
            (edges, edge_use)
        })
    }

    /// The mesh this index was built on.
    pub fn mesh(&self) -> &'a Mesh {
        self.mesh
    }

    /// Number of distinct edges.
    pub fn edge_count(&self) -> usize {
        self.edge_map().0.len()
    }

    /// Number of edges used by one triangle (boundary) and by more than two (non-manifold).
    pub fn boundary_and_nonmanifold_edges(&self) -> (usize, usize) {
        let edge_use = &self.edge_map().1;
        let b = edge_use.iter().filter(|&&u| u == 1).count();
        let nm = edge_use.iter().filter(|&&u| u > 2).count();
        (b, nm)
    }

    /// The section by one plane (parallel over vertices and triangles).
    pub fn section(&self, plane: &Plane) -> Section {
        section_core(self.mesh, plane, Some(&self.valid), true)
    }

    /// The sections by many planes, in the order given (parallel over planes; each plane is
    /// computed serially, so the results equal [`SectionIndex::section`]).
    pub fn sections(&self, planes: &[Plane]) -> Vec<Section> {
        planes
            .par_iter()
            .map(|p| section_core(self.mesh, p, Some(&self.valid), false))
            .collect()
    }

    /// The sections by many planes that all contain the line through `point` along `axis`
    /// (a pencil of planes, as for the profile sections through a vessel's axis), in the
    /// order given. The results equal [`SectionIndex::sections`] bit for bit; the triangles
    /// are first sorted out by their angle about the axis, so each plane only walks the
    /// triangles it can cross. A plane that does not contain the line (beyond rounding) is
    /// computed over all triangles.
    pub fn sections_about_axis(&self, point: DVec3, axis: DVec3, planes: &[Plane]) -> Vec<Section> {
        let lists = self.pencil_candidates(point, axis, planes);
        planes
            .par_iter()
            .zip(lists.par_iter())
            .map(|(p, l)| match l {
                Some(l) => section_of(self.mesh, p, l),
                None => section_core(self.mesh, p, Some(&self.valid), false),
            })
            .collect()
    }

    /// Per plane: the valid triangles (in order) that can be crossed by it, `None` for a plane
    /// that does not contain the line (all triangles are tried).
    ///
    /// A vertex at angle `φ` about the axis has `d = r sin(ψ − φ)` (up to rounding) for a
    /// plane through the axis at angle `ψ`. A triangle whose vertices are all at least
    /// `r_min` from the axis and span less than 90° about it covers exactly the angles between
    /// its vertices; when neither `ψ` nor `ψ + π` is within that range widened by `δ`, all
    /// three `d` have one sign and |d| ≥ r_min sin δ, far above the rounding, so the triangle
    /// is not crossed. Other triangles (near the axis, wide, non-finite) go to every plane.
    fn pencil_candidates(
        &self,
        point: DVec3,
        axis: DVec3,
        planes: &[Plane],
    ) -> Vec<Option<Vec<u32>>> {
        use std::f64::consts::{FRAC_PI_2, PI, TAU};
        let none = || planes.iter().map(|_| None).collect();
        let Some(axis) = axis.try_normalize() else {
            return none();
        };
        if !point.is_finite() || planes.is_empty() {
            return none();
        }
        let pos = &self.mesh.positions;
        let (e1, e2) = super::frame::orthonormal_basis(axis);
        let reach = pos
            .par_iter()
            .map(|p| (*p - point).length())
            .filter(|l| l.is_finite())
            .reduce(|| 0.0, f64::max);
        if reach <= 0.0 {
            return none();
        }
        let tol = 1e-12 * reach;
        let r_min = 1e-4 * reach;
        const DELTA: f64 = 1e-6;
        // (angle of the plane's in-plane direction mod π, plane index) for pencil planes
        let mut psi: Vec<(f64, usize)> = Vec::new();
        let mut in_pencil = vec![false; planes.len()];
        for (k, pl) in planes.iter().enumerate() {
            let n = pl.normal;
            let nl = n.length();
            if !(nl > 0.0 && n.is_finite() && pl.point.is_finite()) {
                continue;
            }
            if n.dot(axis).abs() > 1e-12 * nl || (pl.point - point).dot(n).abs() > tol * nl {
                continue;
            }
            let u = axis.cross(n);
            let a = u.dot(e2).atan2(u.dot(e1)).rem_euclid(PI);
            if a.is_finite() {
                psi.push((a, k));
                in_pencil[k] = true;
            }
        }
        if psi.is_empty() {
            return none();
        }
        psi.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        // per vertex: angle about the axis, NaN near the axis or when not finite
        let phi: Vec<f64> = pos
            .par_iter()
            .map(|p| {
                let d = *p - point;
                let (x, y) = (d.dot(e1), d.dot(e2));
                if x.is_finite() && y.is_finite() && x.hypot(y) >= r_min {
                    y.atan2(x)
                } else {
                    f64::NAN
                }
            })
            .collect();
        let tris = &self.mesh.triangles;
        let wrap = |a: f64| {
            let a = (a + PI).rem_euclid(TAU) - PI;
            if a.is_finite() { a } else { f64::NAN }
        };
        // planes (indices into `psi`) whose angle mod π lies in [lo, hi] (hi − lo < π)
        let hits = |lo: f64, hi: f64, out: &mut Vec<usize>| {
            for shift in [0.0, PI] {
                // ψ + shift ∈ [lo', hi'] with lo' = lo mod π
                let l = lo - shift;
                let h = hi - shift;
                let i0 = psi.partition_point(|x| x.0 < l);
                let i1 = psi.partition_point(|x| x.0 <= h);
                out.extend(i0..i1.max(i0));
            }
        };
        let chunks: Vec<Vec<(u32, u32)>> = self
            .valid
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut out: Vec<(u32, u32)> = Vec::new();
                let mut ks: Vec<usize> = Vec::new();
                for &t in chunk {
                    let [a, b, c] = tris[t as usize];
                    let f0 = phi[a as usize];
                    let d1 = wrap(phi[b as usize] - f0);
                    let d2 = wrap(phi[c as usize] - f0);
                    let lo = 0f64.min(d1).min(d2);
                    let hi = 0f64.max(d1).max(d2);
                    ks.clear();
                    if f0.is_finite() && d1.is_finite() && d2.is_finite() && hi - lo < FRAC_PI_2 {
                        let lo2 = (f0 + lo - DELTA).rem_euclid(PI);
                        let hi2 = lo2 + (hi - lo) + 2.0 * DELTA;
                        // [lo2, hi2] ⊂ [0, 2π): ψ ∈ [0, π) and ψ + π
                        hits(lo2, hi2, &mut ks);
                        ks.sort_unstable();
                        ks.dedup();
                        for &k in &ks {
                            out.push((psi[k].1 as u32, t));
                        }
                    } else {
                        for &(_, k) in &psi {
                            out.push((k as u32, t));
                        }
                    }
                }
                out
            })
            .collect();
        let mut lists: Vec<Option<Vec<u32>>> = in_pencil
            .iter()
            .map(|&p| if p { Some(Vec::new()) } else { None })
            .collect();
        for chunk in chunks {
            for (k, t) in chunk {
                if let Some(Some(l)) = lists.get_mut(k as usize) {
                    l.push(t);
                }
            }
        }
        lists
    }
}

fn valid_triangle(t: &[u32; 3], n: usize) -> bool {
    let [a, b, c] = *t;
    (a as usize) < n && (b as usize) < n && (c as usize) < n && a != b && b != c && a != c
}

/// One crossing segment: edge keys and points of its two ends, oriented.
#[derive(Clone, Copy)]
struct Seg {
    key: [u64; 2],
    pt: [DVec3; 2],
}

const CHUNK: usize = 1 << 15;

/// The crossing point on edge (a, b), canonical order (lower index first).
#[inline]
fn crossing(pos: &[DVec3], d: &impl Fn(u32) -> f64, a: u32, b: u32) -> DVec3 {
    let (u, v) = if a < b { (a, b) } else { (b, a) };
    let (du, dv) = (d(u), d(v));
    let (pu, pv) = (pos[u as usize], pos[v as usize]);
    // a vertex on the plane is the crossing point itself, bit for bit
    if du == 0.0 {
        return pu;
    }
    if dv == 0.0 {
        return pv;
    }
    let t = du / (du - dv);
    if t.is_finite() {
        pu + (pv - pu) * t
    } else {
        pu
    }
}

/// The segment of triangle `tri` if it crosses the plane.
#[inline]
fn triangle_segment(
    pos: &[DVec3],
    d: &impl Fn(u32) -> f64,
    normal: DVec3,
    tri: [u32; 3],
) -> Option<Seg> {
    let s = tri.map(|v| d(v) >= 0.0);
    let npos = s.iter().filter(|&&x| x).count();
    if npos == 0 || npos == 3 {
        return None;
    }
    // the lone vertex: the one whose side differs from the other two
    let lone = if s[1] == s[2] {
        0
    } else if s[0] == s[2] {
        1
    } else {
        2
    };
    let a = tri[lone];
    let b = tri[(lone + 1) % 3];
    let c = tri[(lone + 2) % 3];
    let p1 = crossing(pos, d, a, b);
    let p2 = crossing(pos, d, a, c);
    let k1 = edge_key(a, b);
    let k2 = edge_key(a, c);
    // orientation along normal × n_tri
    let [pa, pb, pc] = [a, b, c].map(|v| pos[v as usize]);
    let nt = (pb - pa).cross(pc - pa);
    let want = normal.cross(nt);
    if (p2 - p1).dot(want) >= 0.0 {
        Some(Seg {
            key: [k1, k2],
            pt: [p1, p2],
        })
    } else {
        Some(Seg {
            key: [k2, k1],
            pt: [p2, p1],
        })
    }
}

fn section_core(mesh: &Mesh, plane: &Plane, valid: Option<&[u32]>, parallel: bool) -> Section {
    let pos = &mesh.positions;
    let n = pos.len();
    let (o, nrm) = (plane.point, plane.normal);
    let d: Vec<f64> = if parallel {
        pos.par_iter().map(|p| (*p - o).dot(nrm)).collect()
    } else {
        pos.iter().map(|p| (*p - o).dot(nrm)).collect()
    };
    let tris = &mesh.triangles;
    let d = |v: u32| d[v as usize];
    let segs: Vec<Seg> = match valid {
        Some(valid) => {
            let f = |chunk: &[u32]| -> Vec<Seg> {
                chunk
                    .iter()
                    .filter_map(|&t| triangle_segment(pos, &d, nrm, tris[t as usize]))
                    .collect()
            };
            if parallel {
                valid.par_chunks(CHUNK).map(f).collect::<Vec<_>>().concat()
            } else {
                f(valid)
            }
        }
        None => {
            let f = |chunk: &[[u32; 3]]| -> Vec<Seg> {
                chunk
                    .iter()
                    .filter(|t| valid_triangle(t, n))
                    .filter_map(|&t| triangle_segment(pos, &d, nrm, t))
                    .collect()
            };
            if parallel {
                tris.par_chunks(CHUNK).map(f).collect::<Vec<_>>().concat()
            } else {
                f(tris)
            }
        }
    };
    chain(&segs)
}

/// The section by `plane` over the valid triangles `tris` only (serial): the signed distances
/// are evaluated per crossed-triangle vertex, with the same arithmetic as [`section_core`].
fn section_of(mesh: &Mesh, plane: &Plane, tris: &[u32]) -> Section {
    let pos = &mesh.positions;
    let (o, nrm) = (plane.point, plane.normal);
    let d = |v: u32| (pos[v as usize] - o).dot(nrm);
    let segs: Vec<Seg> = tris
        .iter()
        .filter_map(|&t| triangle_segment(pos, &d, nrm, mesh.triangles[t as usize]))
        .collect();
    chain(&segs)
}

/// Chain segments through shared edge keys (see the module docs).
fn chain(segs: &[Seg]) -> Section {
    let m = segs.len();
    if m == 0 {
        return Section::default();
    }
    // segment ends 2 s + e, sorted by edge key
    let mut ends: Vec<(u64, u32)> = Vec::with_capacity(2 * m);
    for (s, seg) in segs.iter().enumerate() {
        ends.push((seg.key[0], 2 * s as u32));
        ends.push((seg.key[1], 2 * s as u32 + 1));
    }
    ends.sort_unstable();
    const NONE: u32 = u32::MAX;
    let mut partner = vec![NONE; 2 * m];
    let mut i = 0;
    while i < ends.len() {
        let mut j = i + 1;
        while j < ends.len() && ends[j].0 == ends[i].0 {
            j += 1;
        }
        if j - i == 2 {
            let (a, b) = (ends[i].1, ends[i + 1].1);
            // two ends of one segment on the same edge cannot happen for valid triangles
            if a / 2 != b / 2 {
                partner[a as usize] = b;
                partner[b as usize] = a;
            }
        }
        i = j;
    }
    let mut used = vec![false; m];
    let mut out: Vec<Polyline> = Vec::new();
    // walk from `start_end` (an end of an unused segment) through its segment and onwards
    let walk = |start_end: u32, used: &mut Vec<bool>| -> (Vec<(u64, DVec3)>, i64, bool) {
        let mut pts: Vec<(u64, DVec3)> = Vec::new();
        let mut agree: i64 = 0;
        let mut e = start_end;
        let first_seg = start_end / 2;
        let s0 = first_seg as usize;
        pts.push((
            segs[s0].key[(e % 2) as usize],
            segs[s0].pt[(e % 2) as usize],
        ));
        let closed;
        loop {
            let s = (e / 2) as usize;
            used[s] = true;
            agree += if e & 1 == 0 { 1 } else { -1 };
            let far = e ^ 1;
            let p = partner[far as usize];
            if p == NONE {
                pts.push((
                    segs[s].key[(far % 2) as usize],
                    segs[s].pt[(far % 2) as usize],
                ));
                closed = false;
                break;
            }
            if p / 2 == first_seg {
                closed = true;
                break;
            }
            if used[(p / 2) as usize] {
                // cannot happen with degree ≤ 2, but never loop forever
                pts.push((
                    segs[s].key[(far % 2) as usize],
                    segs[s].pt[(far % 2) as usize],
                ));
                closed = false;
                break;
            }
            pts.push((
                segs[s].key[(far % 2) as usize],
                segs[s].pt[(far % 2) as usize],
            ));
            e = p;
        }
        (pts, agree, closed)
    };
    // open chains first: from every free end of an unused segment
    for s in 0..m {
        for e in [2 * s as u32, 2 * s as u32 + 1] {
            if !used[s] && partner[e as usize] == NONE {
                let (pts, agree, closed) = walk(e, &mut used);
                if let Some(pl) = finish(pts, agree, closed) {
                    out.push(pl);
                }
            }
        }
    }
    for s in 0..m {
        if !used[s] {
            let (pts, agree, closed) = walk(2 * s as u32, &mut used);
            if let Some(pl) = finish(pts, agree, closed) {
                out.push(pl);
            }
        }
    }
    out.sort_by(|a, b| {
        let (pa, pb) = (a.points[0], b.points[0]);
        pa.x.total_cmp(&pb.x)
            .then(pa.y.total_cmp(&pb.y))
            .then(pa.z.total_cmp(&pb.z))
            .then(a.points.len().cmp(&b.points.len()))
            .then(a.closed.cmp(&b.closed))
    });
    Section { polylines: out }
}

/// Orient, rotate (closed: start at the lowest edge key), merge exact duplicates.
fn finish(mut pts: Vec<(u64, DVec3)>, agree: i64, closed: bool) -> Option<Polyline> {
    if agree < 0 {
        pts.reverse();
    }
    if closed && let Some((imin, _)) = pts.iter().enumerate().min_by_key(|(_, (k, _))| *k) {
        pts.rotate_left(imin);
    }
    let mut points: Vec<DVec3> = pts.into_iter().map(|(_, p)| p).collect();
    points.dedup();
    if closed {
        while points.len() > 1 && points.first() == points.last() {
            points.pop();
        }
    }
    let min = if closed { 3 } else { 2 };
    (points.len() >= min).then_some(Polyline { points, closed })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_strip() -> Mesh {
        // two triangles in the z = 0 plane: an open mesh
        Mesh {
            positions: vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(2.0, 0.0, 0.0),
                DVec3::new(2.0, 1.0, 0.0),
                DVec3::new(0.0, 1.0, 0.0),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            ..Default::default()
        }
    }

    #[test]
    fn pencil_sections_equal_full_sections() {
        // a UV sphere moved off the origin and a pencil through a tilted line near its
        // centre (crossing the surface at the line's ends), plus planes off the pencil
        let mut m = crate::synth::uv_sphere(30.0, 40, 80);
        for p in &mut m.positions {
            *p += DVec3::new(3.0, -2.0, 1.5);
        }
        let point = DVec3::new(3.2, -1.9, 1.0);
        let axis = DVec3::new(0.1, 0.2, 1.0).normalize();
        let (e1, e2) = crate::vessel::frame::orthonormal_basis(axis);
        let mut planes: Vec<Plane> = (0..36)
            .map(|k| {
                let (sn, cs) = (k as f64 * 10.0f64.to_radians()).sin_cos();
                let u = e1 * cs + e2 * sn;
                Plane {
                    point: point + axis * (k as f64 - 10.0),
                    normal: u.cross(axis),
                }
            })
            .collect();
        planes.push(Plane {
            point: point + e1,
            normal: e2,
        });
        planes.push(Plane {
            point,
            normal: (e2 + axis * 0.01).normalize(),
        });
        // through a vertex (d = 0 exactly)
        let v = m.positions[100];
        planes.push(Plane {
            point: v,
            normal: (v - point).cross(axis),
        });
        let idx = SectionIndex::new(&m);
        let full = idx.sections(&planes);
        let pencil = idx.sections_about_axis(point, axis, &planes);
        assert_eq!(full, pencil);
        assert!(full.iter().all(|s| !s.polylines.is_empty()));
        assert_eq!(idx.sections_about_axis(point, DVec3::ZERO, &planes), full);
    }

    #[test]
    fn open_strip_gives_one_open_chain() {
        let m = quad_strip();
        let s = plane_section(&m, DVec3::new(0.5, 0.0, 0.0), DVec3::X);
        assert_eq!(s.polylines.len(), 1);
        let pl = &s.polylines[0];
        assert!(!pl.closed);
        assert_eq!(pl.points.len(), 3);
        assert!(pl.points.iter().all(|p| (p.x - 0.5).abs() < 1e-15));
        assert!((pl.length() - 1.0).abs() < 1e-12);
        let idx = SectionIndex::new(&m);
        assert_eq!(idx.edge_count(), 5);
        assert_eq!(idx.boundary_and_nonmanifold_edges(), (4, 0));
        let p = Plane::new(DVec3::new(0.5, 0.0, 0.0), DVec3::X).unwrap();
        assert_eq!(idx.section(&p), s);
    }

    #[test]
    fn degenerate_input_does_not_panic() {
        let mut m = quad_strip();
        m.triangles.push([0, 0, 1]);
        m.triangles.push([0, 1, 99]);
        let s = plane_section(&m, DVec3::new(0.5, 0.0, 0.0), DVec3::X);
        assert_eq!(s.polylines.len(), 1);
        assert!(
            plane_section(&m, DVec3::ZERO, DVec3::ZERO)
                .polylines
                .is_empty()
        );
        assert!(
            plane_section(&Mesh::default(), DVec3::ZERO, DVec3::Z)
                .polylines
                .is_empty()
        );
        m.positions[2] = DVec3::NAN;
        let _ = plane_section(&m, DVec3::new(0.5, 0.0, 0.0), DVec3::X);
    }

    #[test]
    fn plane_through_vertices_has_no_duplicates() {
        let m = quad_strip();
        // x = 0 passes through vertices 0 and 3 (on the positive side by convention)
        let s = plane_section(&m, DVec3::ZERO, DVec3::X);
        assert!(s.polylines.is_empty(), "{s:?}");
        // x = 2 through vertices 1, 2: all d ≤ 0 besides them; the chain is the edge 1–2
        let s = plane_section(&m, DVec3::new(2.0, 0.0, 0.0), DVec3::X);
        for pl in &s.polylines {
            for w in pl.points.windows(2) {
                assert!(w[0] != w[1]);
            }
        }
    }
}
