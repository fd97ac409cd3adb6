//! Filling one hole of a triangle mesh after Liepa (2003, "Filling holes in meshes"):
//! minimum-weight triangulation, refinement to the surrounding density, and fairing.
//!
//! 1. **Triangulation** ([`triangulate_min_weight`]): dynamic programming over the boundary
//!    polygon `v₀ … vₙ₋₁`. The weight of a triangulation is the pair (largest dihedral angle
//!    between adjacent triangles, including the mesh triangles along the hole; total area),
//!    compared lexicographically. Triangles that would repeat an edge the mesh already has
//!    (or that name one vertex twice) are forbidden. O(n³) time, O(n²) memory.
//! 2. **Refinement**: every boundary vertex gets the scale σ = mean length of its mesh edges. A
//!    patch triangle with centroid `c` and interpolated scale σ(c) is split at `c` (1 → 3) when
//!    `α·|c − vₘ| > σ(c)` and `> σ(vₘ)` for all three corners (α = √2). Interior edges are then
//!    relaxed by Delaunay swaps (the two opposite angles sum to more than π). Repeated until no
//!    triangle splits.
//! 3. **Fairing**: the new vertices minimise the thin-plate energy Σ |L x(v)|² over the new
//!    vertices and the boundary vertices, where L is the uniform umbrella Laplacian on the mesh
//!    plus patch; the boundary and its one ring in the mesh stay fixed. The normal equations are
//!    solved by conjugate gradients (three coordinates at once). The patch then continues the
//!    surrounding surface with matching tangent planes.
//!
//! Everything is sequential and deterministic (callers fill several holes in parallel).
//! Lengths are in the units of the positions (millimetres in sherd).

use std::collections::{BTreeMap, HashMap};

use glam::DVec3;

use super::normals::Csr;

/// Why a hole was not filled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FillError {
    /// The loop has fewer than three vertices.
    #[error("boundary loop with {0} vertices cannot be filled")]
    TooShort(usize),
    /// The loop has more vertices than the triangulation accepts.
    #[error("boundary loop with {vertices} vertices exceeds the limit of {limit}")]
    TooManyVertices { vertices: usize, limit: usize },
    /// Every triangulation would repeat an existing edge or a vertex.
    #[error("no manifold triangulation of the boundary loop exists")]
    NoTriangulation,
    /// A loop vertex is not a vertex of the mesh.
    #[error("boundary vertex {0} is out of range")]
    BadVertex(u32),
}

/// Options of [`fill_hole`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FillParams {
    /// Largest loop (vertices) the O(n³) triangulation accepts.
    pub max_vertices: usize,
    /// Split patch triangles to the density of the surrounding mesh.
    pub refine: bool,
    /// Fair the new vertices (only meaningful with `refine`).
    pub fair: bool,
    /// Density factor α of the refinement (Liepa: √2).
    pub density: f64,
}

impl Default for FillParams {
    fn default() -> Self {
        FillParams {
            max_vertices: 200,
            refine: true,
            fair: true,
            density: std::f64::consts::SQRT_2,
        }
    }
}

/// The triangles and new vertices that close one hole.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Patch {
    /// Positions of the new vertices. New vertex `k` is referred to in `triangles` by the
    /// index `n + k`, where `n` is the number of positions of the mesh the patch was made for.
    pub new_positions: Vec<DVec3>,
    /// Patch triangles, oriented consistently with the mesh around the hole.
    pub triangles: Vec<[u32; 3]>,
}

/// Vertex → face incidence of a mesh, built once and shared by all holes of that mesh.
#[derive(Debug, Clone)]
pub struct SurfaceIndex<'a> {
    positions: &'a [DVec3],
    triangles: &'a [[u32; 3]],
    vf: Csr,
}

impl<'a> SurfaceIndex<'a> {
    /// Index `triangles` over `positions`. Faces with an index out of range are ignored.
    pub fn new(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Self {
        let n = positions.len();
        let vf = if triangles
            .iter()
            .all(|t| t.iter().all(|&i| (i as usize) < n))
        {
            Csr::vertex_faces(n, triangles)
        } else {
            // Index the valid faces only, keeping the face numbering.
            let ok = |t: &[u32; 3]| t.iter().all(|&i| (i as usize) < n);
            let valid: Vec<(usize, [u32; 3])> = triangles
                .iter()
                .enumerate()
                .filter(|(_, t)| ok(t))
                .map(|(f, t)| (f, *t))
                .collect();
            let sub: Vec<[u32; 3]> = valid.iter().map(|&(_, t)| t).collect();
            let mut vf = Csr::vertex_faces(n, &sub);
            for f in &mut vf.items {
                *f = valid[*f as usize].0 as u32;
            }
            vf
        };
        SurfaceIndex {
            positions,
            triangles,
            vf,
        }
    }

    fn faces(&self, v: u32) -> &[u32] {
        if (v as usize) < self.positions.len() {
            self.vf.row(v as usize)
        } else {
            &[]
        }
    }

    /// The distinct mesh neighbours of `v`, ascending.
    fn neighbours(&self, v: u32) -> Vec<u32> {
        let mut out: Vec<u32> = Vec::new();
        for &f in self.faces(v) {
            for &w in &self.triangles[f as usize] {
                if w != v {
                    out.push(w);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The third vertex of a face that runs along the directed edge `a → b`.
    fn across(&self, a: u32, b: u32) -> Option<u32> {
        self.faces(a).iter().find_map(|&f| {
            let t = self.triangles[f as usize];
            (0..3).find_map(|k| (t[k] == a && t[(k + 1) % 3] == b).then_some(t[(k + 2) % 3]))
        })
    }
}

/// The lexicographic weight (largest dihedral angle in radians, total area).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Weight {
    angle: f64,
    area: f64,
}

impl Weight {
    const INFEASIBLE: Weight = Weight {
        angle: f64::INFINITY,
        area: f64::INFINITY,
    };

    fn better_than(self, other: Weight) -> bool {
        const EPS: f64 = 1e-9;
        if self.angle < other.angle - EPS {
            true
        } else if self.angle > other.angle + EPS {
            false
        } else {
            self.area < other.area
        }
    }
}

/// Angle between two unit normals (π when one of them is zero: a degenerate triangle).
fn dihedral(a: DVec3, b: DVec3) -> f64 {
    if a == DVec3::ZERO || b == DVec3::ZERO {
        return std::f64::consts::PI;
    }
    a.dot(b).clamp(-1.0, 1.0).acos()
}

/// Minimum-weight triangulation of the closed polygon `points` (Liepa's dynamic programme).
///
/// `outside[i]` is the unit normal of the mesh face along the polygon edge `i → i+1` (or
/// `None`), `forbidden(i, k)` tells whether the chord between polygon corners `i` and `k` must
/// not be used. The returned triangles are polygon corner indices oriented *against* the
/// polygon's direction (so that they match faces that run along it). `None` when no
/// triangulation avoids the forbidden chords.
pub fn triangulate_min_weight(
    points: &[DVec3],
    outside: &[Option<DVec3>],
    forbidden: &dyn Fn(usize, usize) -> bool,
) -> Option<Vec<[usize; 3]>> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let idx = |i: usize, k: usize| i * n + k;
    // Row tables (i, k) and transposed copies (k, i), so that the inner loop over m reads
    // both sub-solutions (i, m) and (m, k) from contiguous memory.
    let mut weight = vec![Weight::INFEASIBLE; n * n];
    let mut weight_t = vec![Weight::INFEASIBLE; n * n];
    let mut lambda = vec![usize::MAX; n * n];
    let mut normal = vec![DVec3::ZERO; n * n];
    let mut normal_t = vec![DVec3::ZERO; n * n];
    let zero = Weight {
        angle: 0.0,
        area: 0.0,
    };
    for i in 0..n - 1 {
        weight[idx(i, i + 1)] = zero;
        weight_t[idx(i + 1, i)] = zero;
    }
    let outer = |i: usize| outside.get(i).copied().flatten();
    for len in 2..n {
        for i in 0..n - len {
            let k = i + len;
            if !(i == 0 && k == n - 1) && forbidden(i, k) {
                continue;
            }
            let top = if i == 0 && k == n - 1 {
                outer(n - 1)
            } else {
                None
            };
            let (pi, pk) = (points[i], points[k]);
            let mut best = Weight::INFEASIBLE;
            let mut best_m = usize::MAX;
            let mut best_n = DVec3::ZERO;
            for m in i + 1..k {
                let (wa, wb) = (weight[idx(i, m)], weight_t[idx(k, m)]);
                if wa.angle.is_infinite() || wb.angle.is_infinite() {
                    continue;
                }
                // Oriented against the polygon: i → k → m.
                let cr = (pk - pi).cross(points[m] - pi);
                let area = wa.area + wb.area + 0.5 * cr.length();
                let mut angle = wa.angle.max(wb.angle);
                // Prune: cannot beat the best even before the dihedral angles are added.
                if !(Weight { angle, area }).better_than(best) {
                    continue;
                }
                let nt = cr.normalize_or_zero();
                let left = if m == i + 1 {
                    outer(i)
                } else {
                    Some(normal[idx(i, m)])
                };
                let right = if k == m + 1 {
                    outer(m)
                } else {
                    Some(normal_t[idx(k, m)])
                };
                for s in [left, right, top].into_iter().flatten() {
                    angle = angle.max(dihedral(nt, s));
                }
                let w = Weight { angle, area };
                if w.better_than(best) {
                    best = w;
                    best_m = m;
                    best_n = nt;
                }
            }
            weight[idx(i, k)] = best;
            weight_t[idx(k, i)] = best;
            lambda[idx(i, k)] = best_m;
            normal[idx(i, k)] = best_n;
            normal_t[idx(k, i)] = best_n;
        }
    }
    if lambda[idx(0, n - 1)] == usize::MAX {
        return None;
    }
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, k)) = stack.pop() {
        if k < i + 2 {
            continue;
        }
        let m = lambda[idx(i, k)];
        if m == usize::MAX {
            return None;
        }
        out.push([i, k, m]);
        stack.push((i, m));
        stack.push((m, k));
    }
    Some(out)
}

/// Fill the hole bounded by `boundary` (mesh vertex indices in the direction of the boundary
/// edges, i.e. `boundary[i] → boundary[i+1]` runs along a mesh face).
///
/// Method, parameters and units: see the module documentation and [`FillParams`].
pub fn fill_hole(
    index: &SurfaceIndex<'_>,
    boundary: &[u32],
    params: &FillParams,
) -> Result<Patch, FillError> {
    let n = boundary.len();
    let nv = index.positions.len();
    if n < 3 {
        return Err(FillError::TooShort(n));
    }
    if n > params.max_vertices {
        return Err(FillError::TooManyVertices {
            vertices: n,
            limit: params.max_vertices,
        });
    }
    if let Some(&v) = boundary.iter().find(|&&v| v as usize >= nv) {
        return Err(FillError::BadVertex(v));
    }
    let pos = index.positions;
    let points: Vec<DVec3> = boundary.iter().map(|&v| pos[v as usize]).collect();
    let outside: Vec<Option<DVec3>> = (0..n)
        .map(|i| {
            let (a, b) = (boundary[i], boundary[(i + 1) % n]);
            index.across(a, b).map(|c| {
                let (pa, pb, pc) = (pos[a as usize], pos[b as usize], pos[c as usize]);
                (pb - pa).cross(pc - pa).normalize_or_zero()
            })
        })
        .collect();
    let rings: Vec<Vec<u32>> = boundary.iter().map(|&v| index.neighbours(v)).collect();
    let forbidden = |i: usize, k: usize| {
        let (a, b) = (boundary[i], boundary[k]);
        a == b || rings[i].binary_search(&b).is_ok()
    };
    let tris =
        triangulate_min_weight(&points, &outside, &forbidden).ok_or(FillError::NoTriangulation)?;
    let mut patch = PatchBuilder {
        index,
        nv,
        new_positions: Vec::new(),
        sigma: HashMap::new(),
        faces: tris
            .iter()
            .map(|t| [boundary[t[0]], boundary[t[1]], boundary[t[2]]])
            .collect(),
    };
    if params.refine {
        for (i, &v) in boundary.iter().enumerate() {
            let ring = &rings[i];
            let p = pos[v as usize];
            let s = if ring.is_empty() {
                0.0
            } else {
                ring.iter()
                    .map(|&w| p.distance(pos[w as usize]))
                    .sum::<f64>()
                    / ring.len() as f64
            };
            patch.sigma.insert(v, s);
        }
        patch.refine(params.density);
        if params.fair && !patch.new_positions.is_empty() {
            patch.fair(boundary, &rings);
        }
    }
    Ok(Patch {
        new_positions: patch.new_positions,
        triangles: patch.faces,
    })
}

/// Working state of one patch: faces over mesh vertices (`< nv`) and new vertices (`≥ nv`).
struct PatchBuilder<'i, 'a> {
    index: &'i SurfaceIndex<'a>,
    nv: usize,
    new_positions: Vec<DVec3>,
    sigma: HashMap<u32, f64>,
    faces: Vec<[u32; 3]>,
}

/// Largest number of new vertices per hole (a guard against runaway refinement).
const MAX_NEW_VERTICES: usize = 200_000;

impl PatchBuilder<'_, '_> {
    fn p(&self, v: u32) -> DVec3 {
        let v = v as usize;
        if v < self.nv {
            self.index.positions[v]
        } else {
            self.new_positions[v - self.nv]
        }
    }

    fn s(&self, v: u32) -> f64 {
        self.sigma.get(&v).copied().unwrap_or(0.0)
    }

    /// Liepa's split-and-relax loop.
    fn refine(&mut self, alpha: f64) {
        for _pass in 0..64 {
            let mut split = false;
            let count = self.faces.len();
            for f in 0..count {
                if self.new_positions.len() >= MAX_NEW_VERTICES {
                    break;
                }
                let t = self.faces[f];
                let c = (self.p(t[0]) + self.p(t[1]) + self.p(t[2])) / 3.0;
                let sc = (self.s(t[0]) + self.s(t[1]) + self.s(t[2])) / 3.0;
                let ok = t.iter().all(|&v| {
                    let d = alpha * c.distance(self.p(v));
                    d > sc && d > self.s(v)
                });
                if !ok {
                    continue;
                }
                let id = (self.nv + self.new_positions.len()) as u32;
                self.new_positions.push(c);
                self.sigma.insert(id, sc);
                self.faces[f] = [t[0], t[1], id];
                self.faces.push([t[1], t[2], id]);
                self.faces.push([t[2], t[0], id]);
                split = true;
            }
            self.relax();
            if !split {
                break;
            }
        }
    }

    fn angle_at(&self, c: u32, a: u32, b: u32) -> f64 {
        let (u, v) = (self.p(a) - self.p(c), self.p(b) - self.p(c));
        let d = u.length() * v.length();
        if d == 0.0 {
            return std::f64::consts::PI;
        }
        (u.dot(v) / d).clamp(-1.0, 1.0).acos()
    }

    fn normal(&self, t: [u32; 3]) -> DVec3 {
        let (a, b, c) = (self.p(t[0]), self.p(t[1]), self.p(t[2]));
        (b - a).cross(c - a)
    }

    fn has_mesh_edge(&self, a: u32, b: u32) -> bool {
        (a as usize) < self.nv
            && (b as usize) < self.nv
            && self
                .index
                .faces(a)
                .iter()
                .any(|&f| self.index.triangles[f as usize].contains(&b))
    }

    /// Delaunay edge swaps on the interior edges of the patch.
    fn relax(&mut self) {
        let mut edges: BTreeMap<(u32, u32), usize> = BTreeMap::new();
        for (f, t) in self.faces.iter().enumerate() {
            for k in 0..3 {
                edges.insert((t[k], t[(k + 1) % 3]), f);
            }
        }
        let limit = 50 * self.faces.len() + 100;
        let mut flips = 0;
        loop {
            let mut changed = false;
            for f in 0..self.faces.len() {
                for k in 0..3 {
                    let t = self.faces[f];
                    let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                    let Some(&g) = edges.get(&(b, a)) else {
                        continue;
                    };
                    if g == f {
                        continue;
                    }
                    let tg = self.faces[g];
                    let Some(j) = (0..3).find(|&j| tg[j] == b && tg[(j + 1) % 3] == a) else {
                        continue;
                    };
                    let d = tg[(j + 2) % 3];
                    if d == c
                        || edges.contains_key(&(c, d))
                        || edges.contains_key(&(d, c))
                        || self.has_mesh_edge(c, d)
                    {
                        continue;
                    }
                    if self.angle_at(c, a, b) + self.angle_at(d, b, a)
                        <= std::f64::consts::PI + 1e-9
                    {
                        continue;
                    }
                    let (n1, n2) = ([c, a, d], [d, b, c]);
                    let before = self.normal(t) + self.normal(tg);
                    if self.normal(n1).dot(before) <= 0.0 || self.normal(n2).dot(before) <= 0.0 {
                        continue;
                    }
                    for e in [(a, b), (b, c), (c, a), (b, a), (a, d), (d, b)] {
                        edges.remove(&e);
                    }
                    self.faces[f] = n1;
                    self.faces[g] = n2;
                    for (face, tt) in [(f, n1), (g, n2)] {
                        for q in 0..3 {
                            edges.insert((tt[q], tt[(q + 1) % 3]), face);
                        }
                    }
                    changed = true;
                    flips += 1;
                }
            }
            if !changed || flips > limit {
                break;
            }
        }
    }

    /// Thin-plate fairing of the new vertices (see the module documentation).
    fn fair(&mut self, boundary: &[u32], rings: &[Vec<u32>]) {
        let nv = self.nv as u32;
        let m = self.new_positions.len();
        // Neighbour lists of the new vertices (local 0..m) and of the boundary vertices.
        let mut nb_new: Vec<Vec<u32>> = vec![Vec::new(); m];
        let mut nb_bnd: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for (i, &v) in boundary.iter().enumerate() {
            nb_bnd.entry(v).or_default().extend_from_slice(&rings[i]);
        }
        for t in &self.faces {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                for (x, y) in [(a, b), (b, a)] {
                    if x >= nv {
                        nb_new[(x - nv) as usize].push(y);
                    } else if let Some(l) = nb_bnd.get_mut(&x) {
                        l.push(y);
                    }
                }
            }
        }
        for l in nb_new.iter_mut().chain(nb_bnd.values_mut()) {
            l.sort_unstable();
            l.dedup();
        }
        // Rows of the Laplacian: (centre, neighbours). Unknowns are the new vertices.
        let rows: Vec<(u32, &Vec<u32>)> = (0..m)
            .map(|k| (nv + k as u32, &nb_new[k]))
            .chain(nb_bnd.iter().map(|(&v, l)| (v, l)))
            .filter(|(_, l)| !l.is_empty())
            .collect();
        let fixed = |v: u32| -> DVec3 {
            if v >= nv {
                DVec3::ZERO
            } else {
                self.index.positions[v as usize]
            }
        };
        // A u: Laplacian rows applied to the unknowns only; b: applied to the fixed part.
        let apply = |u: &[DVec3]| -> Vec<DVec3> {
            rows.iter()
                .map(|&(c, l)| {
                    let w = 1.0 / l.len() as f64;
                    let mut s = DVec3::ZERO;
                    for &x in l {
                        if x >= nv {
                            s += u[(x - nv) as usize] * w;
                        }
                    }
                    if c >= nv {
                        s -= u[(c - nv) as usize];
                    }
                    s
                })
                .collect()
        };
        let apply_t = |r: &[DVec3]| -> Vec<DVec3> {
            let mut out = vec![DVec3::ZERO; m];
            for (&(c, l), &ri) in rows.iter().zip(r) {
                let w = 1.0 / l.len() as f64;
                for &x in l {
                    if x >= nv {
                        out[(x - nv) as usize] += ri * w;
                    }
                }
                if c >= nv {
                    out[(c - nv) as usize] -= ri;
                }
            }
            out
        };
        let b: Vec<DVec3> = rows
            .iter()
            .map(|&(c, l)| {
                let w = 1.0 / l.len() as f64;
                l.iter().map(|&x| fixed(x) * w).sum::<DVec3>() - fixed(c)
            })
            .collect();
        // Normal equations AᵀA u = −Aᵀ b, solved by CG per coordinate (component-wise).
        let mut u = self.new_positions.clone();
        let au = apply(&u);
        let res: Vec<DVec3> = au.iter().zip(&b).map(|(x, y)| *x + *y).collect();
        let mut r: Vec<DVec3> = apply_t(&res).iter().map(|x| -*x).collect();
        let mut p = r.clone();
        let dot = |x: &[DVec3], y: &[DVec3]| -> DVec3 {
            x.iter().zip(y).map(|(a, b)| *a * *b).sum::<DVec3>()
        };
        let mut rr = dot(&r, &r);
        let start = rr.max_element();
        if start == 0.0 {
            return;
        }
        for _ in 0..(4 * m + 200) {
            let ap = apply_t(&apply(&p));
            let pap = dot(&p, &ap);
            let alpha = DVec3::select(pap.cmpgt(DVec3::ZERO), rr / pap, DVec3::ZERO);
            for ((ui, ri), (pi, api)) in u.iter_mut().zip(r.iter_mut()).zip(p.iter().zip(&ap)) {
                *ui += alpha * *pi;
                *ri -= alpha * *api;
            }
            let rr_new = dot(&r, &r);
            if rr_new.max_element() <= 1e-24 * start {
                break;
            }
            let beta = DVec3::select(rr.cmpgt(DVec3::ZERO), rr_new / rr, DVec3::ZERO);
            for (pi, ri) in p.iter_mut().zip(&r) {
                *pi = *ri + beta * *pi;
            }
            rr = rr_new;
        }
        if u.iter().all(|x| x.is_finite()) {
            self.new_positions = u;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square grid in z = 0 of `k`×`k` cells of size `h`, with the cells whose centre lies
    /// within `r` of the middle removed.
    fn holed_grid(k: u32, h: f64, r: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..=k {
            for i in 0..=k {
                p.push(DVec3::new(f64::from(i) * h, f64::from(j) * h, 0.0));
            }
        }
        let mid = DVec3::new(f64::from(k) * h / 2.0, f64::from(k) * h / 2.0, 0.0);
        let mut t = Vec::new();
        for j in 0..k {
            for i in 0..k {
                let a = j * (k + 1) + i;
                let c = DVec3::new((f64::from(i) + 0.5) * h, (f64::from(j) + 0.5) * h, 0.0);
                if c.distance(mid) < r {
                    continue;
                }
                t.push([a, a + 1, a + k + 2]);
                t.push([a, a + k + 2, a + k + 1]);
            }
        }
        (p, t)
    }

    /// The inner boundary loop of `holed_grid` in boundary-edge direction.
    fn inner_loop(p: &[DVec3], t: &[[u32; 3]], mid: DVec3, r: f64) -> Vec<u32> {
        let mut next: BTreeMap<u32, u32> = BTreeMap::new();
        let mut set = std::collections::BTreeSet::new();
        for f in t {
            for k in 0..3 {
                set.insert((f[k], f[(k + 1) % 3]));
            }
        }
        for &(a, b) in &set {
            if !set.contains(&(b, a))
                && p[a as usize].distance(mid) < 2.0 * r
                && p[b as usize].distance(mid) < 2.0 * r
            {
                next.insert(a, b);
            }
        }
        let (&s, _) = next.iter().next().unwrap();
        let mut out = vec![s];
        let mut v = next[&s];
        while v != s {
            out.push(v);
            v = next[&v];
        }
        out
    }

    #[test]
    fn planar_hole_fill_is_planar_and_consistent() {
        let (p, t) = holed_grid(20, 1.0, 5.0);
        let mid = DVec3::new(10.0, 10.0, 0.0);
        let lp = inner_loop(&p, &t, mid, 5.0);
        let index = SurfaceIndex::new(&p, &t);
        let patch = fill_hole(&index, &lp, &FillParams::default()).unwrap();
        assert!(!patch.new_positions.is_empty());
        assert!(patch.new_positions.iter().all(|q| q.z.abs() < 1e-9));
        let all: Vec<DVec3> = p.iter().chain(&patch.new_positions).copied().collect();
        let mut area = 0.0;
        for f in &patch.triangles {
            let n = (all[f[1] as usize] - all[f[0] as usize])
                .cross(all[f[2] as usize] - all[f[0] as usize]);
            assert!(n.z > 0.0, "patch triangle faces down");
            area += 0.5 * n.length();
        }
        // The removed cells: the patch covers exactly their area.
        let removed = 2 * 20 * 20 - t.len();
        assert!((area - removed as f64 * 0.5).abs() < 1e-9, "{area}");
        // Combined edge set is closed (every directed edge has its twin).
        let mut set = std::collections::BTreeSet::new();
        for f in t.iter().chain(&patch.triangles) {
            for k in 0..3 {
                assert!(set.insert((f[k], f[(k + 1) % 3])), "duplicate edge");
            }
        }
        let interior_open = set
            .iter()
            .filter(|&&(a, b)| !set.contains(&(b, a)))
            .filter(|&&(a, _)| (a as usize) >= p.len() || all[a as usize].distance(mid) < 8.0)
            .count();
        assert_eq!(interior_open, 0);
    }

    #[test]
    fn triangle_and_forbidden_chords() {
        let pts = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let t = triangulate_min_weight(&pts, &[None, None, None], &|_, _| false).unwrap();
        assert_eq!(t, vec![[0, 2, 1]]);
        let quad = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let none = [None; 4];
        let t = triangulate_min_weight(&quad, &none, &|i, k| (i, k) == (0, 2)).unwrap();
        assert!(t.iter().all(|f| f.contains(&1) && f.contains(&3)));
        assert!(triangulate_min_weight(&quad, &none, &|_, _| true).is_none());
        assert!(triangulate_min_weight(&pts[..2], &none, &|_, _| false).is_none());
    }
}
