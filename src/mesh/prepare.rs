//! Mesh preparation: a **derived** mesh ready for measurement and drawing, and a report of what
//! was changed. The input is never modified.
//!
//! Steps, in order:
//! 1. **Weld** duplicate vertices: exact duplicates (tolerance 0) by sorting the positions, or
//!    all vertices within `weld_tolerance_mm` of each other through a uniform grid of that cell
//!    size (transitively: chains of close vertices become one). The surviving vertex of a group
//!    is its lowest input index, at its original position; output vertices keep the input
//!    order. Unreferenced vertices are kept (a point cloud stays a point cloud).
//! 2. **Drop degenerate faces**: repeated indices (after welding), indices out of range, zero
//!    area (twice the area at most `1e-12` times the squared longest edge, as in
//!    [`super::stats`]).
//! 3. **Orient** faces consistently: breadth-first search over the manifold edges (exactly two
//!    faces), flipping a neighbour that runs along the shared edge in the same direction. In
//!    each patch the orientation held by the majority of the input faces is kept. After the
//!    holes are filled, each closed patch is flipped as a whole when its signed volume is
//!    negative (outward normals). Open patches keep the majority orientation.
//! 4. **Boundary loops** are traced along the directed boundary edges. A loop is a *hole* and is
//!    filled ([`super::holes`]: Liepa's minimum-weight triangulation, refinement, fairing) when
//!    its perimeter is at most `max_hole_perimeter_mm`, it has at most `max_hole_vertices`
//!    vertices, and it is not the **border** of its patch. The border is the longest loop of
//!    a patch when it is at least `border_ratio` times longer than the next one (or the only
//!    loop) *and* a disc of the same perimeter would have at least `border_area_fraction` of the
//!    patch's area (a sherd's edge or a vessel's mouth encloses about as much as the surface
//!    itself; a scanning hole encloses almost nothing).
//!
//! Filled faces are marked in [`Prepared::filled`] (archaeological honesty: drawings show
//! restored areas differently). Holes are filled in parallel (rayon) and assembled in loop
//! order, so the result does not depend on the number of threads. Vertex normals, when the
//! input has them, are recomputed; colours and texture coordinates of new vertices are the
//! mean over their hole's boundary.

use std::collections::BTreeMap;

use glam::{DVec3, Vec2, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::holes::{self, FillParams, SurfaceIndex};
use super::topology::{self, UnionFind};
use super::{Mesh, normals};

/// Parameters of [`prepare`] (all lengths in millimetres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PrepareParams {
    /// Vertices closer than this are merged; 0 merges exact duplicates only.
    pub weld_tolerance_mm: f64,
    /// Boundary loops longer than this are never filled.
    pub max_hole_perimeter_mm: f64,
    /// Boundary loops with more vertices are never filled (the triangulation is O(n³)).
    pub max_hole_vertices: usize,
    /// The longest loop of a patch is its border when it is this many times longer than the
    /// second longest (see the module documentation).
    pub border_ratio: f64,
    /// ... and when a disc of its perimeter has at least this fraction of the patch's area.
    pub border_area_fraction: f64,
    /// Fill small holes at all.
    pub fill_holes: bool,
    /// Refine patches to the density of the surrounding mesh.
    pub refine: bool,
    /// Fair the new vertices of refined patches (thin-plate energy, boundary fixed).
    pub fair: bool,
}

impl Default for PrepareParams {
    fn default() -> Self {
        PrepareParams {
            weld_tolerance_mm: 0.0,
            max_hole_perimeter_mm: 30.0,
            max_hole_vertices: 200,
            border_ratio: 3.0,
            border_area_fraction: 0.05,
            fill_holes: true,
            refine: true,
            fair: true,
        }
    }
}

/// Errors of [`prepare`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrepareError {
    /// A parameter is negative or not a number.
    #[error("invalid preparation parameter {name} = {value}")]
    InvalidParameter { name: &'static str, value: f64 },
    /// A vertex position is not finite.
    #[error("vertex {vertex} has a non-finite position")]
    NonFinite { vertex: usize },
    /// More vertices than `u32` indices can address after filling.
    #[error("mesh too large: {0} vertices")]
    TooLarge(usize),
}

/// Why a boundary loop was left open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeftReason {
    /// Longer than `max_hole_perimeter_mm`.
    Perimeter,
    /// More vertices than `max_hole_vertices`.
    Vertices,
    /// The border of its patch (a sherd's edge, a vessel's mouth).
    Border,
    /// Not filled because of the parameters (`fill_holes = false`).
    Disabled,
    /// No manifold triangulation exists (every one would repeat an edge).
    NoTriangulation,
}

/// A boundary loop of the prepared mesh that was not filled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HoleLeft {
    /// Length of the loop, mm.
    pub perimeter_mm: f64,
    /// Number of vertices (= edges) of the loop.
    pub vertices: usize,
    /// Why it was left.
    pub reason: LeftReason,
}

/// What [`prepare`] changed.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PrepareReport {
    /// Input vertices merged into another one.
    pub welded_vertices: usize,
    /// Input faces dropped (repeated or invalid indices, zero area).
    pub dropped_degenerate_faces: usize,
    /// Kept input faces whose orientation was reversed.
    pub flipped_faces: usize,
    /// Edges with more than two faces (left as they are; orientation does not cross them).
    pub non_manifold_edges: usize,
    /// Connected components of faces (sharing vertices) of the result.
    pub components: usize,
    /// Boundary loops before filling.
    pub boundary_loops: usize,
    /// Holes closed.
    pub holes_filled: usize,
    /// Faces added by filling.
    pub filled_faces: usize,
    /// Vertices added by filling (refinement).
    pub added_vertices: usize,
    /// Boundary loops left open, with the reason.
    pub holes_left: Vec<HoleLeft>,
}

/// The derived mesh and its provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// The prepared mesh: input vertices (welded) first, then the vertices added by filling;
    /// kept input faces first (in input order), then the filled faces.
    pub mesh: Mesh,
    /// Per face of `mesh`: true when it was made by hole filling (reconstructed, not scanned).
    pub filled: Vec<bool>,
    /// Input vertex → output vertex.
    pub vertex_map: Vec<u32>,
    /// What was changed.
    pub report: PrepareReport,
}

/// Prepare `mesh`: weld, drop degenerate faces, orient, fill small holes (see the module
/// documentation for the method and [`PrepareParams`] for the parameters). The input is not
/// modified; the result is deterministic.
pub fn prepare(mesh: &Mesh, params: &PrepareParams) -> Result<Prepared, PrepareError> {
    for (name, value) in [
        ("weld_tolerance_mm", params.weld_tolerance_mm),
        ("max_hole_perimeter_mm", params.max_hole_perimeter_mm),
        ("border_ratio", params.border_ratio),
        ("border_area_fraction", params.border_area_fraction),
    ] {
        if value.is_nan() || value < 0.0 {
            return Err(PrepareError::InvalidParameter { name, value });
        }
    }
    if let Some(vertex) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(PrepareError::NonFinite { vertex });
    }
    if mesh.positions.len() >= u32::MAX as usize {
        return Err(PrepareError::TooLarge(mesh.positions.len()));
    }
    let mut report = PrepareReport::default();

    // 1. Weld.
    let (vertex_map, kept) = weld(&mesh.positions, params.weld_tolerance_mm);
    report.welded_vertices = mesh.positions.len() - kept.len();
    let mut positions: Vec<DVec3> = kept.iter().map(|&v| mesh.positions[v as usize]).collect();

    // 2. Degenerate faces.
    let n = mesh.positions.len();
    let mut tris: Vec<[u32; 3]> = mesh
        .triangles
        .par_iter()
        .filter_map(|t| {
            if t.iter().any(|&i| i as usize >= n) {
                return None;
            }
            let f = t.map(|i| vertex_map[i as usize]);
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return None;
            }
            let [a, b, c] = f.map(|i| positions[i as usize]);
            let area2 = (b - a).cross(c - a).length();
            let longest2 = (b - a)
                .length_squared()
                .max((c - b).length_squared())
                .max((a - c).length_squared());
            if area2 <= 1e-12 * longest2 || area2 == 0.0 {
                return None;
            }
            Some(f)
        })
        .collect();
    report.dropped_degenerate_faces = mesh.triangles.len() - tris.len();

    // 3. Consistent orientation per patch (majority kept).
    let orient = orient(&mut tris);
    report.non_manifold_edges = orient.non_manifold_edges;
    let mut comp = orient.component;
    let mut flipped = orient.flipped;

    // 4. Boundary loops and hole filling.
    let loops = trace_loops(&orient.records);
    let (boundary_edges, defective) = edge_defects(&orient.records, &comp, orient.components);
    let mut filled_edges = vec![0usize; orient.components];
    report.boundary_loops = loops.len();
    let mut comp_area = vec![0.0f64; orient.components];
    for (t, &c) in tris.iter().zip(&comp) {
        let [a, b, cc] = t.map(|i| positions[i as usize]);
        comp_area[c as usize] += 0.5 * (b - a).cross(cc - a).length();
    }
    let perimeter = |l: &[u32]| -> f64 {
        (0..l.len())
            .map(|i| positions[l[i] as usize].distance(positions[l[(i + 1) % l.len()] as usize]))
            .sum()
    };
    let perims: Vec<f64> = loops.iter().map(|l| perimeter(&l.vertices)).collect();
    // Border loop per patch.
    let mut by_comp: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, l) in loops.iter().enumerate() {
        by_comp.entry(comp[l.face as usize]).or_default().push(i);
    }
    let mut border = vec![false; loops.len()];
    for (&c, ids) in &by_comp {
        let mut sorted = ids.clone();
        sorted.sort_by(|&a, &b| perims[b].total_cmp(&perims[a]).then(a.cmp(&b)));
        let first = perims[sorted[0]];
        let second = sorted.get(1).map_or(0.0, |&i| perims[i]);
        let disc = first * first / (4.0 * std::f64::consts::PI);
        if first >= params.border_ratio * second
            && disc >= params.border_area_fraction * comp_area[c as usize]
        {
            border[sorted[0]] = true;
        }
    }
    let mut left: Vec<(usize, LeftReason)> = Vec::new();
    let mut todo: Vec<usize> = Vec::new();
    for (i, l) in loops.iter().enumerate() {
        let reason = if border[i] {
            Some(LeftReason::Border)
        } else if perims[i] > params.max_hole_perimeter_mm {
            Some(LeftReason::Perimeter)
        } else if l.vertices.len() > params.max_hole_vertices {
            Some(LeftReason::Vertices)
        } else if !params.fill_holes {
            Some(LeftReason::Disabled)
        } else {
            None
        };
        match reason {
            Some(r) => left.push((i, r)),
            None => todo.push(i),
        }
    }
    let fill_params = FillParams {
        max_vertices: params.max_hole_vertices,
        refine: params.refine,
        fair: params.fair,
        ..FillParams::default()
    };
    let index = SurfaceIndex::new(&positions, &tris);
    let patches: Vec<Result<holes::Patch, holes::FillError>> = todo
        .par_iter()
        .map(|&i| holes::fill_hole(&index, &loops[i].vertices, &fill_params))
        .collect();
    drop(index);
    let base_faces = tris.len();
    let nv0 = positions.len();
    let mut new_colors: Vec<[u8; 4]> = Vec::new();
    let mut new_uvs: Vec<Vec2> = Vec::new();
    for (&i, patch) in todo.iter().zip(patches) {
        let patch = match patch {
            Ok(p) => p,
            Err(_) => {
                left.push((i, LeftReason::NoTriangulation));
                continue;
            }
        };
        let offset = positions.len() - nv0;
        if positions.len() + patch.new_positions.len() >= u32::MAX as usize {
            return Err(PrepareError::TooLarge(positions.len()));
        }
        let c = comp[loops[i].face as usize];
        for t in &patch.triangles {
            tris.push(t.map(|v| {
                if (v as usize) < nv0 {
                    v
                } else {
                    v + offset as u32
                }
            }));
            comp.push(c);
            flipped.push(false);
        }
        // Attributes of the new vertices: means over the boundary (in input numbering).
        let bnd: Vec<usize> = loops[i]
            .vertices
            .iter()
            .map(|&v| kept[v as usize] as usize)
            .collect();
        if let Some(cols) = &mesh.colors {
            let mut sum = [0u32; 4];
            for &v in &bnd {
                if let Some(col) = cols.get(v) {
                    for k in 0..4 {
                        sum[k] += u32::from(col[k]);
                    }
                }
            }
            let mean = sum.map(|s| (s / bnd.len().max(1) as u32).min(255) as u8);
            new_colors.extend(std::iter::repeat_n(mean, patch.new_positions.len()));
        }
        if let Some(uvs) = &mesh.uvs {
            let sum: Vec2 = bnd.iter().filter_map(|&v| uvs.get(v)).copied().sum();
            let mean = sum / bnd.len().max(1) as f32;
            new_uvs.extend(std::iter::repeat_n(mean, patch.new_positions.len()));
        }
        positions.extend_from_slice(&patch.new_positions);
        filled_edges[c as usize] += loops[i].vertices.len();
        report.holes_filled += 1;
        report.filled_faces += patch.triangles.len();
        report.added_vertices += patch.new_positions.len();
    }
    left.sort_by_key(|&(i, _)| i);
    report.holes_left = left
        .iter()
        .map(|&(i, reason)| HoleLeft {
            perimeter_mm: perims[i],
            vertices: loops[i].vertices.len(),
            reason,
        })
        .collect();

    // 5. Outward orientation of closed patches.
    // Closed: no defective edge, and every boundary edge lies on a filled loop.
    let closed: Vec<bool> = (0..orient.components)
        .map(|c| !defective[c] && boundary_edges[c] == filled_edges[c])
        .collect();
    let mut volume = vec![0.0f64; orient.components];
    let mut centre = vec![(DVec3::ZERO, 0usize); orient.components];
    for (t, &c) in tris.iter().zip(&comp) {
        let e = &mut centre[c as usize];
        e.0 += positions[t[0] as usize];
        e.1 += 1;
    }
    for (t, &c) in tris.iter().zip(&comp) {
        let o = centre[c as usize].0 / centre[c as usize].1.max(1) as f64;
        let [a, b, cc] = t.map(|i| positions[i as usize] - o);
        volume[c as usize] += a.dot(b.cross(cc));
    }
    for ((t, &c), fl) in tris.iter_mut().zip(&comp).zip(flipped.iter_mut()) {
        if closed[c as usize] && volume[c as usize] < 0.0 {
            t.swap(1, 2);
            *fl = !*fl;
        }
    }
    report.flipped_faces = flipped[..base_faces].iter().filter(|&&f| f).count();

    let filled: Vec<bool> = (0..tris.len()).map(|f| f >= base_faces).collect();
    let mut out = Mesh {
        positions,
        triangles: tris,
        normals: None,
        colors: None,
        uvs: None,
    };
    report.components = topology::face_components(out.positions.len(), &out.triangles);
    if mesh.normals.is_some() {
        out.normals = Some(
            normals::vertex_normals(&out)
                .iter()
                .map(|n| n.as_vec3())
                .collect::<Vec<Vec3>>(),
        );
    }
    if let Some(cols) = &mesh.colors {
        let mut c: Vec<[u8; 4]> = kept
            .iter()
            .map(|&v| cols.get(v as usize).copied().unwrap_or([0; 4]))
            .collect();
        c.extend(new_colors);
        out.colors = Some(c);
    }
    if let Some(uvs) = &mesh.uvs {
        let mut u: Vec<Vec2> = kept
            .iter()
            .map(|&v| uvs.get(v as usize).copied().unwrap_or(Vec2::ZERO))
            .collect();
        u.extend(new_uvs);
        out.uvs = Some(u);
    }
    Ok(Prepared {
        mesh: out,
        filled,
        vertex_map,
        report,
    })
}

/// Weld: returns (input → output map, output → surviving input vertex).
fn weld(positions: &[DVec3], tol: f64) -> (Vec<u32>, Vec<u32>) {
    let n = positions.len();
    // Canonical coordinates: -0.0 and 0.0 are the same point.
    let key = |v: usize| (positions[v] + DVec3::ZERO).to_array();
    let mut rep: Vec<u32> = (0..n as u32).collect();
    if tol == 0.0 {
        // Keys in the order of `f64::total_cmp`, as unsigned integers.
        let ord = |x: f64| {
            let b = x.to_bits();
            if b >> 63 == 1 { !b } else { b | (1 << 63) }
        };
        let mut keyed: Vec<([u64; 3], u32)> = (0..n)
            .into_par_iter()
            .map(|v| (key(v).map(ord), v as u32))
            .collect();
        keyed.par_sort_unstable();
        let order: Vec<u32> = keyed.into_iter().map(|k| k.1).collect();
        let mut s = 0;
        while s < order.len() {
            let mut e = s + 1;
            while e < order.len() && key(order[e] as usize) == key(order[s] as usize) {
                e += 1;
            }
            // Sorted by index within the run: the first is the lowest.
            for &v in &order[s..e] {
                rep[v as usize] = order[s];
            }
            s = e;
        }
    } else {
        let cell = |p: DVec3| -> [i64; 3] { (p / tol).floor().as_i64vec3().to_array() };
        let mut order: Vec<([i64; 3], u32)> =
            (0..n).map(|v| (cell(positions[v]), v as u32)).collect();
        order.par_sort_unstable();
        // Runs of equal cells: (cell, start, end) into `order`.
        let mut cells: Vec<([i64; 3], usize, usize)> = Vec::new();
        for (k, &(c, _)) in order.iter().enumerate() {
            match cells.last_mut() {
                Some(last) if last.0 == c => last.2 = k + 1,
                _ => cells.push((c, k, k + 1)),
            }
        }
        let mut uf = UnionFind::new(n);
        for &(c, b, e) in &cells {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let q = [c[0] + dx, c[1] + dy, c[2] + dz];
                        // Each unordered pair of cells once (and the cell with itself).
                        if q < c {
                            continue;
                        }
                        let Ok(j) = cells.binary_search_by(|x| x.0.cmp(&q)) else {
                            continue;
                        };
                        let (_, qb, qe) = cells[j];
                        for &(_, v) in &order[b..e] {
                            for &(_, w) in &order[qb..qe] {
                                if (q != c || w > v)
                                    && positions[v as usize].distance(positions[w as usize]) <= tol
                                {
                                    uf.union(v, w);
                                }
                            }
                        }
                    }
                }
            }
        }
        let mut low = vec![u32::MAX; n];
        for v in 0..n as u32 {
            let r = uf.find(v) as usize;
            low[r] = low[r].min(v);
        }
        for v in 0..n as u32 {
            rep[v as usize] = low[uf.find(v) as usize];
        }
    }
    let mut map = vec![0u32; n];
    let mut kept = Vec::new();
    for v in 0..n {
        let r = rep[v] as usize;
        if r == v {
            map[v] = kept.len() as u32;
            kept.push(v as u32);
        } else {
            map[v] = map[r];
        }
    }
    (map, kept)
}

/// Result of [`orient`].
struct Orientation {
    /// Patch (manifold-edge connected set of faces) per face.
    component: Vec<u32>,
    components: usize,
    /// Per face: reversed relative to the input.
    flipped: Vec<bool>,
    non_manifold_edges: usize,
    /// Edge records of the oriented faces (see [`edge_records`]).
    records: Vec<(u32, u32, u32, bool)>,
}

/// Directed edge records `(lo, hi, face, forward)` sorted by edge then face.
fn edge_records(tris: &[[u32; 3]]) -> Vec<(u32, u32, u32, bool)> {
    // Counting sort by the lower vertex (faces in order within a bucket), then each small
    // bucket sorted by the rest of the record: the same order as a full sort.
    let nv = tris
        .iter()
        .flat_map(|t| t.iter())
        .map(|&v| v as usize + 1)
        .max()
        .unwrap_or(0);
    let mut start = vec![0u32; nv + 1];
    for t in tris {
        for k in 0..3 {
            let lo = t[k].min(t[(k + 1) % 3]) as usize;
            start[lo + 1] += 1;
        }
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut e: Vec<(u32, u32, u32, bool)> = vec![(0, 0, 0, false); tris.len() * 3];
    for (f, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let lo = a.min(b) as usize;
            e[fill[lo] as usize] = (a.min(b), a.max(b), f as u32, a < b);
            fill[lo] += 1;
        }
    }
    let mut rest: &mut [(u32, u32, u32, bool)] = &mut e;
    for w in start.windows(2) {
        let (bucket, tail) = rest.split_at_mut((w[1] - w[0]) as usize);
        if bucket.len() > 1 {
            bucket.sort_unstable();
        }
        rest = tail;
    }
    e
}

/// Orient `tris` consistently across manifold edges (in place).
fn orient(tris: &mut [[u32; 3]]) -> Orientation {
    let nf = tris.len();
    let mut rec = edge_records(tris);
    // Adjacency across manifold edges: (other face, same direction), at most three per face.
    let mut adj: Vec<[(u32, bool); 3]> = vec![[(u32::MAX, false); 3]; nf];
    let mut add = |f: u32, g: u32, same: bool| {
        if let Some(slot) = adj[f as usize].iter_mut().find(|e| e.0 == u32::MAX) {
            *slot = (g, same);
        }
    };
    let mut non_manifold = 0;
    let mut s = 0;
    while s < rec.len() {
        let mut e = s + 1;
        while e < rec.len() && (rec[e].0, rec[e].1) == (rec[s].0, rec[s].1) {
            e += 1;
        }
        if e - s == 2 {
            let (f, g) = (rec[s].2, rec[s + 1].2);
            let same = rec[s].3 == rec[s + 1].3;
            if f != g {
                add(f, g, same);
                add(g, f, same);
            }
        } else if e - s > 2 {
            non_manifold += 1;
        }
        s = e;
    }
    let mut component = vec![u32::MAX; nf];
    let mut flip = vec![false; nf];
    let mut count = 0u32;
    let mut queue = std::collections::VecDeque::new();
    let mut members: Vec<u32> = Vec::new();
    for start in 0..nf {
        if component[start] != u32::MAX {
            continue;
        }
        component[start] = count;
        members.clear();
        queue.push_back(start as u32);
        while let Some(f) = queue.pop_front() {
            members.push(f);
            for &(g, same) in &adj[f as usize] {
                if g != u32::MAX && component[g as usize] == u32::MAX {
                    component[g as usize] = count;
                    flip[g as usize] = flip[f as usize] ^ same;
                    queue.push_back(g);
                }
            }
        }
        let flipped = members.iter().filter(|&&f| flip[f as usize]).count();
        if 2 * flipped > members.len() {
            for &f in &members {
                flip[f as usize] = !flip[f as usize];
            }
        }
        count += 1;
    }
    for (t, &fl) in tris.iter_mut().zip(&flip) {
        if fl {
            t.swap(1, 2);
        }
    }
    for r in &mut rec {
        r.3 ^= flip[r.2 as usize];
    }
    Orientation {
        records: rec,
        component,
        components: count as usize,
        flipped: flip,
        non_manifold_edges: non_manifold,
    }
}

/// Per patch: the number of boundary edges, and whether it has an edge that is neither a
/// boundary edge nor a consistent manifold edge (non-manifold or inconsistent).
fn edge_defects(rec: &[(u32, u32, u32, bool)], comp: &[u32], n: usize) -> (Vec<usize>, Vec<bool>) {
    let mut boundary = vec![0usize; n];
    let mut bad = vec![false; n];
    let mut s = 0;
    while s < rec.len() {
        let mut e = s + 1;
        while e < rec.len() && (rec[e].0, rec[e].1) == (rec[s].0, rec[s].1) {
            e += 1;
        }
        match e - s {
            1 => boundary[comp[rec[s].2 as usize] as usize] += 1,
            2 if rec[s].3 != rec[s + 1].3 => {}
            _ => {
                for r in &rec[s..e] {
                    bad[comp[r.2 as usize] as usize] = true;
                }
            }
        }
        s = e;
    }
    (boundary, bad)
}

/// A closed loop of boundary edges.
#[derive(Debug, Clone)]
struct BoundaryLoop {
    /// Vertices in the direction of the boundary edges (`v[i] → v[i+1]` runs along a face).
    vertices: Vec<u32>,
    /// The face along the first edge.
    face: u32,
}

/// Trace the loops of directed boundary edges (edges with one face). Where loops touch at a
/// vertex, a walk that comes back to a vertex on its path closes a loop there (as in
/// [`topology::boundary_loops`]); chains that do not close are skipped.
fn trace_loops(rec: &[(u32, u32, u32, bool)]) -> Vec<BoundaryLoop> {
    // Directed boundary edges (from, to, face), sorted by `from`.
    let mut bnd: Vec<(u32, u32, u32)> = Vec::new();
    let mut s = 0;
    while s < rec.len() {
        let mut e = s + 1;
        while e < rec.len() && (rec[e].0, rec[e].1) == (rec[s].0, rec[s].1) {
            e += 1;
        }
        if e - s == 1 {
            let (lo, hi, f, fwd) = rec[s];
            bnd.push(if fwd { (lo, hi, f) } else { (hi, lo, f) });
        }
        s = e;
    }
    bnd.sort_unstable();
    let mut used = vec![false; bnd.len()];
    let next_from = |v: u32, used: &[bool]| -> Option<usize> {
        let lo = bnd.partition_point(|e| e.0 < v);
        (lo..bnd.len())
            .take_while(|&i| bnd[i].0 == v)
            .find(|&i| !used[i])
    };
    let mut loops = Vec::new();
    let mut on_path: BTreeMap<u32, usize> = BTreeMap::new();
    for first in 0..bnd.len() {
        if used[first] {
            continue;
        }
        // Path of edge ids; the walk is at the head of the last edge.
        let mut path: Vec<usize> = vec![first];
        used[first] = true;
        on_path.clear();
        on_path.insert(bnd[first].0, 0);
        while let Some(&last) = path.last() {
            let at = bnd[last].1;
            if let Some(&k) = on_path.get(&at) {
                // Closed a loop from path[k] to the end.
                let edges: Vec<usize> = path.drain(k..).collect();
                for &ei in &edges {
                    on_path.remove(&bnd[ei].0);
                }
                loops.push(BoundaryLoop {
                    vertices: edges.iter().map(|&ei| bnd[ei].0).collect(),
                    face: bnd[edges[0]].2,
                });
                if path.is_empty() {
                    break;
                }
                continue;
            }
            match next_from(at, &used) {
                Some(ei) => {
                    used[ei] = true;
                    on_path.insert(at, path.len());
                    path.push(ei);
                }
                None => break, // an open chain: dropped
            }
        }
    }
    loops
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> Mesh {
        Mesh {
            positions: vec![
                DVec3::new(1.0, 1.0, 1.0),
                DVec3::new(1.0, -1.0, -1.0),
                DVec3::new(-1.0, 1.0, -1.0),
                DVec3::new(-1.0, -1.0, 1.0),
            ],
            triangles: vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]],
            ..Mesh::default()
        }
    }

    #[test]
    fn weld_exact_and_tolerance() {
        let p = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(-0.0, 0.0, 0.0),
            DVec3::new(1.0 + 1e-4, 0.0, 0.0),
        ];
        let (map, kept) = weld(&p, 0.0);
        assert_eq!(map, vec![0, 1, 0, 2]);
        assert_eq!(kept, vec![0, 1, 3]);
        let (map, kept) = weld(&p, 1e-3);
        assert_eq!(map, vec![0, 1, 0, 1]);
        assert_eq!(kept, vec![0, 1]);
        // Across a grid cell boundary (cells of 1e-3 at x = 0.999 | 1.0), and not too far.
        let q = vec![
            DVec3::new(0.9995, 0.0, 0.0),
            DVec3::new(1.0004, 0.0, 0.0),
            DVec3::new(1.0025, 0.0, 0.0),
        ];
        let (map, _) = weld(&q, 1e-3);
        assert_eq!(map, vec![0, 0, 1]);
    }

    #[test]
    fn inside_out_tetra_is_turned_outward() {
        let mut m = tetra();
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
        let p = prepare(&m, &PrepareParams::default()).unwrap();
        assert_eq!(p.report.flipped_faces, 4);
        assert_eq!(p.mesh.triangles, tetra().triangles);
    }

    #[test]
    fn open_tetra_hole_is_closed() {
        let mut m = tetra();
        m.triangles.pop();
        // Three faces round one loop: by default that loop is the border of an open patch.
        let p = prepare(&m, &PrepareParams::default()).unwrap();
        assert_eq!(p.report.holes_filled, 0);
        assert_eq!(p.report.holes_left[0].reason, LeftReason::Border);
        let params = PrepareParams {
            border_area_fraction: 1.0,
            ..PrepareParams::default()
        };
        let p = prepare(&m, &params).unwrap();
        assert_eq!(p.report.boundary_loops, 1);
        assert_eq!(p.report.holes_filled, 1);
        assert_eq!(p.report.filled_faces, 1);
        assert_eq!(p.filled, vec![false, false, false, true]);
        let s = crate::mesh::stats::MeshStats::compute(&p.mesh);
        assert!(s.watertight);
    }

    #[test]
    fn figure_eight_boundary_gives_two_loops() {
        let t = vec![[0, 1, 2], [0, 3, 4]];
        let loops = trace_loops(&edge_records(&t));
        assert_eq!(loops.len(), 2);
        assert!(loops.iter().all(|l| l.vertices.len() == 3));
        assert!(trace_loops(&[]).is_empty());
    }
}
