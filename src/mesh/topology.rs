//! Edge and connectivity structure of triangle meshes: the undirected edge table (built by
//! sorting packed edge keys in parallel), boundary loops, connected components.
//!
//! Faces whose indices repeat (`[a, a, b]`) or point past the positions have no proper edges
//! and take no part in the edge table.

use glam::DVec3;
use rayon::prelude::*;

/// Disjoint sets over `0..n` with path halving and union by size.
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singleton sets.
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// The representative of the set holding `x` (`x` must be below `n`).
    pub fn find(&mut self, mut x: u32) -> u32 {
        while let Some(&p) = self.parent.get(x as usize) {
            if p == x {
                break;
            }
            let gp = self.parent[p as usize];
            self.parent[x as usize] = gp;
            x = gp;
        }
        x
    }

    /// Merge the sets of `a` and `b`; true when they were apart.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        let (big, small) = if self.size[ra as usize] >= self.size[rb as usize] {
            (ra, rb)
        } else {
            (rb, ra)
        };
        self.parent[small as usize] = big;
        self.size[big as usize] += self.size[small as usize];
        true
    }
}

/// What the edge table of a mesh says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EdgeSummary {
    /// Number of distinct undirected edges.
    pub unique_edges: usize,
    /// Sum of the lengths of the distinct edges.
    pub length_sum: f64,
    /// Edges with exactly one face, directed as in that face.
    pub boundary_edges: Vec<[u32; 2]>,
    /// Edges with more than two faces.
    pub non_manifold_edges: usize,
    /// Edges with two faces that run the same way along them (inconsistent orientation).
    pub inconsistent_edges: usize,
}

/// A packed edge key: the two vertex indices (lower first) and the direction in its face.
trait EdgeKey: Copy + Ord + Send + Sync {
    const NONE: Self;
    fn make(a: u32, b: u32) -> Self;
    fn same_edge(self, other: Self) -> bool;
    /// `(lo, hi, reversed)` where reversed means the face runs hi → lo.
    fn parts(self) -> (u32, u32, bool);
}

impl EdgeKey for u64 {
    const NONE: u64 = u64::MAX;
    #[inline]
    fn make(a: u32, b: u32) -> u64 {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        (u64::from(lo) << 33) | (u64::from(hi) << 1) | u64::from(a > b)
    }
    #[inline]
    fn same_edge(self, other: u64) -> bool {
        self >> 1 == other >> 1
    }
    #[inline]
    fn parts(self) -> (u32, u32, bool) {
        (
            (self >> 33) as u32,
            ((self >> 1) & 0xffff_ffff) as u32,
            self & 1 == 1,
        )
    }
}

impl EdgeKey for u128 {
    const NONE: u128 = u128::MAX;
    #[inline]
    fn make(a: u32, b: u32) -> u128 {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        (u128::from(lo) << 65) | (u128::from(hi) << 1) | u128::from(a > b)
    }
    #[inline]
    fn same_edge(self, other: u128) -> bool {
        self >> 1 == other >> 1
    }
    #[inline]
    fn parts(self) -> (u32, u32, bool) {
        (
            (self >> 65) as u32,
            ((self >> 1) & 0xffff_ffff) as u32,
            self & 1 == 1,
        )
    }
}

/// True when the face has three distinct indices that all point into `n` positions.
#[inline]
pub fn is_proper(t: &[u32; 3], n: usize) -> bool {
    t[0] != t[1]
        && t[1] != t[2]
        && t[0] != t[2]
        && (t[0] as usize) < n
        && (t[1] as usize) < n
        && (t[2] as usize) < n
}

/// Build the edge table of `triangles` over `positions` and summarise it.
pub fn edge_summary(positions: &[DVec3], triangles: &[[u32; 3]]) -> EdgeSummary {
    if positions.len() <= 1 << 31 {
        summarise::<u64>(positions, triangles)
    } else {
        summarise::<u128>(positions, triangles)
    }
}

/// Runs per parallel work item.
const CHUNK: usize = 1 << 16;

fn summarise<K: EdgeKey>(positions: &[DVec3], triangles: &[[u32; 3]]) -> EdgeSummary {
    let n = positions.len();
    let mut keys: Vec<K> = (0..triangles.len() * 3)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|j| {
            let t = &triangles[j / 3];
            if !is_proper(t, n) {
                return K::NONE;
            }
            let k = j % 3;
            K::make(t[k], t[(k + 1) % 3])
        })
        .collect();
    keys.par_sort_unstable();
    let valid = keys.partition_point(|&k| k != K::NONE);
    keys.truncate(valid);

    // Split into chunks that do not cut a run of equal edges; deterministic boundaries.
    let mut ranges = Vec::with_capacity(keys.len() / CHUNK + 1);
    let mut b = 0;
    while b < keys.len() {
        let mut e = (b + CHUNK).min(keys.len());
        while e < keys.len() && keys[e - 1].same_edge(keys[e]) {
            e += 1;
        }
        ranges.push((b, e));
        b = e;
    }
    let parts: Vec<EdgeSummary> = ranges
        .par_iter()
        .map(|&(b, e)| {
            let mut s = EdgeSummary::default();
            let run = &keys[b..e];
            let mut i = 0;
            while i < run.len() {
                let first = run[i];
                let mut j = i + 1;
                while j < run.len() && run[j].same_edge(first) {
                    j += 1;
                }
                let count = j - i;
                let forward = run[i..j].iter().filter(|k| !k.parts().2).count();
                let (lo, hi, rev) = first.parts();
                s.unique_edges += 1;
                s.length_sum += positions[lo as usize].distance(positions[hi as usize]);
                match count {
                    1 => s.boundary_edges.push(if rev { [hi, lo] } else { [lo, hi] }),
                    2 if forward != 1 => s.inconsistent_edges += 1,
                    2 => {}
                    _ => s.non_manifold_edges += 1,
                }
                i = j;
            }
            s
        })
        .collect();
    let mut out = EdgeSummary::default();
    for p in parts {
        out.unique_edges += p.unique_edges;
        out.length_sum += p.length_sum;
        out.non_manifold_edges += p.non_manifold_edges;
        out.inconsistent_edges += p.inconsistent_edges;
        out.boundary_edges.extend_from_slice(&p.boundary_edges);
    }
    out
}

/// Count the closed loops formed by boundary edges.
///
/// Edges are followed as undirected (a flipped face does not break a loop). Where several
/// loops touch at one vertex, a walk that comes back to a vertex already on its path closes
/// a loop there, so touching loops are counted separately (a figure eight is two loops).
/// Chains that do not close (possible next to non-manifold edges) are not counted.
pub fn boundary_loops(edges: &[[u32; 2]]) -> usize {
    if edges.is_empty() {
        return 0;
    }
    // Compact vertex numbering and an adjacency list (CSR) of edge ids per vertex.
    let mut verts: Vec<u32> = edges.iter().flatten().copied().collect();
    verts.par_sort_unstable();
    verts.dedup();
    let id = |v: u32| verts.binary_search(&v).unwrap_or(0);
    let ends: Vec<[usize; 2]> = edges.iter().map(|e| [id(e[0]), id(e[1])]).collect();
    let nv = verts.len();
    let mut start = vec![0usize; nv + 1];
    for e in &ends {
        start[e[0] + 1] += 1;
        start[e[1] + 1] += 1;
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![0usize; start[nv]];
    for (ei, e) in ends.iter().enumerate() {
        for &v in e {
            adj[fill[v]] = ei;
            fill[v] += 1;
        }
    }
    let mut used = vec![false; ends.len()];
    let mut cursor = start[..nv].to_vec();
    let mut on_path = vec![usize::MAX; nv];
    let mut path: Vec<usize> = Vec::new();
    let mut loops = 0;
    // The next unused edge at `v`, if any.
    let mut next_edge = |v: usize, used: &mut Vec<bool>| -> Option<usize> {
        while cursor[v] < start[v + 1] {
            let e = adj[cursor[v]];
            cursor[v] += 1;
            if !used[e] {
                used[e] = true;
                return Some(e);
            }
        }
        None
    };
    for first in 0..ends.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let s = ends[first][0];
        path.push(s);
        on_path[s] = 0;
        let mut at = ends[first][1];
        loop {
            if on_path[at] != usize::MAX {
                // Closed a loop: drop its vertices from the path, keep `at`.
                loops += 1;
                let keep = on_path[at] + 1;
                for &v in &path[keep..] {
                    on_path[v] = usize::MAX;
                }
                path.truncate(keep);
            } else {
                on_path[at] = path.len();
                path.push(at);
            }
            // Continue from the end of the path, backing up where it is stuck.
            let mut moved = false;
            while let Some(&top) = path.last() {
                if let Some(e) = next_edge(top, &mut used) {
                    let [a, b] = ends[e];
                    at = if a == top { b } else { a };
                    moved = true;
                    break;
                }
                on_path[top] = usize::MAX;
                path.pop();
            }
            if !moved {
                break;
            }
        }
    }
    loops
}

/// Number of connected components of the faces, where faces sharing a vertex are
/// connected. Vertices not used by any face do not count (a point cloud has 0 components).
/// Faces with indices past the positions are ignored.
pub fn face_components(vertex_count: usize, triangles: &[[u32; 3]]) -> usize {
    let mut uf = UnionFind::new(vertex_count);
    let mut used = vec![false; vertex_count];
    for t in triangles {
        if t.iter().all(|&i| (i as usize) < vertex_count) {
            uf.union(t[0], t[1]);
            uf.union(t[1], t[2]);
            for &i in t {
                used[i as usize] = true;
            }
        }
    }
    (0..vertex_count as u32)
        .filter(|&v| used[v as usize] && uf.find(v) == v)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_eight_is_two_loops() {
        // Two triangles' boundaries sharing vertex 0.
        let e = [[0, 1], [1, 2], [2, 0], [0, 3], [3, 4], [4, 0]];
        assert_eq!(boundary_loops(&e), 2);
        // Order in which the walk meets the edges must not matter.
        let e = [[1, 2], [0, 3], [2, 0], [4, 0], [0, 1], [3, 4]];
        assert_eq!(boundary_loops(&e), 2);
    }

    #[test]
    fn open_chain_is_no_loop() {
        assert_eq!(boundary_loops(&[[0, 1], [1, 2]]), 0);
        assert_eq!(boundary_loops(&[[0, 1], [1, 2], [2, 0], [2, 5]]), 1);
    }

    #[test]
    fn union_find_merges() {
        let mut uf = UnionFind::new(5);
        assert!(uf.union(0, 1));
        assert!(uf.union(3, 4));
        assert!(!uf.union(1, 0));
        assert_eq!(uf.find(0), uf.find(1));
        assert_ne!(uf.find(0), uf.find(3));
        assert_eq!(face_components(6, &[[0, 1, 2], [3, 4, 5]]), 2);
        assert_eq!(face_components(6, &[[0, 1, 2], [2, 4, 5]]), 1);
    }

    #[test]
    fn u64_and_u128_keys_agree() {
        for (a, b) in [(0u32, 1u32), (5, 2), (u32::MAX - 1, 3)] {
            let k64 = <u64 as EdgeKey>::make(a.min(1 << 30), b.min(1 << 30));
            let (lo, hi, rev) = k64.parts();
            assert_eq!((lo, hi), (a.min(b).min(1 << 30), a.max(b).min(1 << 30)));
            assert_eq!(rev, a.min(1 << 30) > b.min(1 << 30));
            let k128 = <u128 as EdgeKey>::make(a, b);
            let (lo, hi, rev) = k128.parts();
            assert_eq!((lo, hi, rev), (a.min(b), a.max(b), a > b));
        }
    }
}
