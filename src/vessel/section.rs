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
    /// Distinct undirected edges, sorted (`edge_key`).
    edges: Vec<u64>,
    /// How many valid triangles use each edge (1 boundary, 2 manifold, more: non-manifold).
    edge_use: Vec<u32>,
}

impl<'a> SectionIndex<'a> {
    /// Build the edge map: O(F log F), parallel sort.
    pub fn new(mesh: &'a Mesh) -> SectionIndex<'a> {
        let n = mesh.positions.len();
        let valid: Vec<u32> = (0..mesh.triangles.len())
            .into_par_iter()
            .filter(|&t| valid_triangle(&mesh.triangles[t], n))
            .map(|t| t as u32)
            .collect();
        let mut keys: Vec<u64> = valid
            .par_iter()
            .flat_map_iter(|&t| {
                let [a, b, c] = mesh.triangles[t as usize];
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
        SectionIndex {
            mesh,
            valid,
            edges,
            edge_use,
        }
    }

    /// The mesh this index was built on.
    pub fn mesh(&self) -> &'a Mesh {
        self.mesh
    }

    /// Number of distinct edges.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// Number of edges used by one triangle (boundary) and by more than two (non-manifold).
    pub fn boundary_and_nonmanifold_edges(&self) -> (usize, usize) {
        let b = self.edge_use.iter().filter(|&&u| u == 1).count();
        let nm = self.edge_use.iter().filter(|&&u| u > 2).count();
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
fn crossing(pos: &[DVec3], d: &[f64], a: u32, b: u32) -> DVec3 {
    let (u, v) = if a < b { (a, b) } else { (b, a) };
    let (du, dv) = (d[u as usize], d[v as usize]);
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
fn triangle_segment(pos: &[DVec3], d: &[f64], normal: DVec3, tri: [u32; 3]) -> Option<Seg> {
    let s = tri.map(|v| d[v as usize] >= 0.0);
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
