//! Hierarchical clustering of profiles into types.
//!
//! Agglomerative clustering on a condensed distance matrix with Ward's or average linkage,
//! by the nearest-neighbour chain algorithm (Murtagh 1983): O(n²) time and the matrix's
//! memory, exact for these reducible linkages. Ward's criterion is applied to the squared
//! distances with the Lance–Williams update
//! d²(k, i∪j) = ((nᵢ + n_k)·d²(k, i) + (nⱼ + n_k)·d²(k, j) − n_k·d²(i, j)) / (nᵢ + nⱼ + n_k),
//! and the merge heights are reported as distances (the square root), as is usual; average
//! linkage (UPGMA) averages the distances. The dendrogram is cut at a height or into a number
//! of clusters; clusters are numbered in the order of their first member, so the labels are
//! deterministic.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::SimilarError;

/// The linkage criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Linkage {
    #[default]
    Ward,
    Average,
}

impl Linkage {
    pub fn as_str(self) -> &'static str {
        match self {
            Linkage::Ward => "ward",
            Linkage::Average => "average",
        }
    }

    /// Parse `ward` or `average`.
    pub fn parse(s: &str) -> Result<Linkage, SimilarError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ward" => Ok(Linkage::Ward),
            "average" | "upgma" => Ok(Linkage::Average),
            other => Err(SimilarError::Params(format!(
                "unknown linkage {other:?}: expected ward or average"
            ))),
        }
    }
}

/// One merge: clusters `a` and `b` (ids: 0..n the items, n + k the k-th merge) join at
/// `height` into a cluster of `size` items.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Merge {
    pub a: usize,
    pub b: usize,
    pub height: f64,
    pub size: usize,
}

/// The result of [`linkage`]: n − 1 merges in increasing height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dendrogram {
    pub n: usize,
    pub merges: Vec<Merge>,
}

fn tri_index(n: usize, i: usize, j: usize) -> usize {
    let (i, j) = if i < j { (i, j) } else { (j, i) };
    i * (2 * n - i - 1) / 2 + (j - i - 1)
}

/// The condensed distance matrix of `n` items (row-major upper triangle, as scipy's `pdist`):
/// `dist(i, j)` for i < j, computed in parallel. Non-finite distances (not comparable) are
/// replaced by `missing`.
pub fn condensed_matrix(
    n: usize,
    missing: f64,
    dist: impl Fn(usize, usize) -> f64 + Sync,
) -> Vec<f32> {
    let mut out = vec![0.0f32; n * n.saturating_sub(1) / 2];
    // Rows are split so that every task holds about the same number of pairs.
    let mut rows: Vec<(usize, &mut [f32])> = Vec::with_capacity(n);
    let mut rest: &mut [f32] = &mut out;
    for i in 0..n.saturating_sub(1) {
        let (row, tail) = rest.split_at_mut(n - i - 1);
        rows.push((i, row));
        rest = tail;
    }
    rows.into_par_iter().with_min_len(1).for_each(|(i, row)| {
        for (k, slot) in row.iter_mut().enumerate() {
            let d = dist(i, i + 1 + k);
            *slot = if d.is_finite() {
                d as f32
            } else {
                missing as f32
            };
        }
    });
    out
}

/// Cluster `n` items from their condensed distance matrix `d` (consumed as working memory).
pub fn linkage(n: usize, mut d: Vec<f32>, how: Linkage) -> Result<Dendrogram, SimilarError> {
    if d.len() != n * n.saturating_sub(1) / 2 {
        return Err(SimilarError::Params(format!(
            "a condensed matrix of {n} items has {} entries, not {}",
            n * n.saturating_sub(1) / 2,
            d.len()
        )));
    }
    if d.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(SimilarError::Params(
            "distances must be finite and not negative".into(),
        ));
    }
    if n < 2 {
        return Ok(Dendrogram {
            n,
            merges: Vec::new(),
        });
    }
    if how == Linkage::Ward {
        for v in &mut d {
            *v *= *v;
        }
    }
    let mut active = vec![true; n];
    let mut size = vec![1usize; n];
    // The cluster id each slot currently holds.
    let mut id: Vec<usize> = (0..n).collect();
    let mut raw: Vec<(usize, usize, f64, usize)> = Vec::with_capacity(n - 1);
    let mut chain: Vec<usize> = Vec::with_capacity(n);
    let mut next_id = n;
    let mut height_of = vec![0.0f64; n];
    let mut remaining = n;
    while remaining > 1 {
        if chain.is_empty() {
            let first = active.iter().position(|&a| a).unwrap_or(0);
            chain.push(first);
        }
        let top = chain[chain.len() - 1];
        let prev = if chain.len() >= 2 {
            Some(chain[chain.len() - 2])
        } else {
            None
        };
        // Nearest active cluster to `top`; ties prefer the previous chain element, then the
        // lowest slot.
        let mut best = (usize::MAX, f32::INFINITY);
        if let Some(p) = prev {
            best = (p, d[tri_index(n, top, p)]);
        }
        for k in 0..n {
            if k == top || !active[k] {
                continue;
            }
            let v = d[tri_index(n, top, k)];
            if v < best.1 || (v == best.1 && Some(best.0) != prev && k < best.0) {
                best = (k, v);
            }
        }
        let c = best.0;
        if Some(c) == prev {
            chain.pop();
            chain.pop();
            let (i, j) = if top < c { (top, c) } else { (c, top) };
            let dij = d[tri_index(n, i, j)];
            let (ni, nj) = (size[i], size[j]);
            for k in 0..n {
                if !active[k] || k == i || k == j {
                    continue;
                }
                let dik = d[tri_index(n, i, k)];
                let djk = d[tri_index(n, j, k)];
                let nk = size[k];
                let v = match how {
                    Linkage::Ward => (((ni + nk) as f64 * dik as f64
                        + (nj + nk) as f64 * djk as f64
                        - nk as f64 * dij as f64)
                        / (ni + nj + nk) as f64)
                        .max(0.0) as f32,
                    Linkage::Average => {
                        ((ni as f64 * dik as f64 + nj as f64 * djk as f64) / (ni + nj) as f64)
                            as f32
                    }
                };
                d[tri_index(n, i, k)] = v;
            }
            active[j] = false;
            size[i] = ni + nj;
            let h = match how {
                Linkage::Ward => (dij as f64).sqrt(),
                Linkage::Average => dij as f64,
            };
            // Rounding must not make a merge lower than the merges it contains.
            let h = h.max(height_of[id[i]]).max(height_of[id[j]]);
            height_of.push(h);
            raw.push((id[i], id[j], h, ni + nj));
            id[i] = next_id;
            next_id += 1;
            remaining -= 1;
        } else {
            chain.push(c);
        }
    }
    Ok(Dendrogram {
        n,
        merges: relabel(n, raw),
    })
}

/// Sort the merges by height (stable) and renumber the clusters in that order.
fn relabel(n: usize, raw: Vec<(usize, usize, f64, usize)>) -> Vec<Merge> {
    let mut order: Vec<usize> = (0..raw.len()).collect();
    order.sort_by(|&x, &y| raw[x].2.total_cmp(&raw[y].2).then(x.cmp(&y)));
    // Union–find over items; each root knows its current cluster id.
    let mut parent: Vec<usize> = (0..n).collect();
    let mut cid: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    // Any item of each raw cluster id, to find its root.
    let mut member = vec![0usize; n + raw.len()];
    for (i, m) in member.iter_mut().enumerate().take(n) {
        *m = i;
    }
    for (k, r) in raw.iter().enumerate() {
        member[n + k] = member[r.0];
    }
    let mut out = Vec::with_capacity(raw.len());
    for (k, &o) in order.iter().enumerate() {
        let (a, b, h, s) = raw[o];
        let ra = find(&mut parent, member[a]);
        let rb = find(&mut parent, member[b]);
        let (ca, cb) = (cid[ra].min(cid[rb]), cid[ra].max(cid[rb]));
        out.push(Merge {
            a: ca,
            b: cb,
            height: h,
            size: s,
        });
        parent[rb] = ra;
        cid[ra] = n + k;
    }
    out
}

impl Dendrogram {
    fn labels_after(&self, merges: usize) -> Vec<usize> {
        let n = self.n;
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        // An item of every cluster id (items first, then one per merge).
        let mut item: Vec<usize> = (0..n).collect();
        for m in self.merges.iter().take(merges) {
            let ra = find(&mut parent, item[m.a]);
            let rb = find(&mut parent, item[m.b]);
            parent[ra.max(rb)] = ra.min(rb);
            item.push(ra.min(rb));
        }
        // Number the clusters in the order of their first item.
        let mut label = vec![usize::MAX; n];
        let mut of_root = std::collections::BTreeMap::new();
        for (i, slot) in label.iter_mut().enumerate() {
            let r = find(&mut parent, i);
            let next = of_root.len();
            *slot = *of_root.entry(r).or_insert(next);
        }
        label
    }

    /// Cluster labels (0-based) with every merge at or below `height` applied.
    pub fn cut_height(&self, height: f64) -> Vec<usize> {
        let k = self
            .merges
            .iter()
            .take_while(|m| m.height <= height)
            .count();
        self.labels_after(k)
    }

    /// Cluster labels for `clusters` clusters (1 ≤ clusters ≤ n).
    pub fn cut_count(&self, clusters: usize) -> Vec<usize> {
        let k = self.n.saturating_sub(clusters.clamp(1, self.n.max(1)));
        self.labels_after(k)
    }
}

/// The adjusted Rand index of two labelings of the same items (Hubert & Arabie 1985): 1 for
/// identical partitions (up to renaming), about 0 for independent ones.
pub fn adjusted_rand_index(a: &[usize], b: &[usize]) -> f64 {
    use std::collections::BTreeMap;
    assert_eq!(a.len(), b.len(), "labelings of different lengths");
    let n = a.len() as f64;
    let c2 = |x: f64| x * (x - 1.0) / 2.0;
    let mut cells: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    let mut ra: BTreeMap<usize, f64> = BTreeMap::new();
    let mut rb: BTreeMap<usize, f64> = BTreeMap::new();
    for (&x, &y) in a.iter().zip(b) {
        *cells.entry((x, y)).or_default() += 1.0;
        *ra.entry(x).or_default() += 1.0;
        *rb.entry(y).or_default() += 1.0;
    }
    let index: f64 = cells.values().map(|&v| c2(v)).sum();
    let sa: f64 = ra.values().map(|&v| c2(v)).sum();
    let sb: f64 = rb.values().map(|&v| c2(v)).sum();
    let expected = sa * sb / c2(n);
    let max = 0.5 * (sa + sb);
    if (max - expected).abs() < 1e-12 {
        return 1.0;
    }
    (index - expected) / (max - expected)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn euclid(p: &[[f64; 2]]) -> Vec<f32> {
        condensed_matrix(p.len(), f64::INFINITY, |i, j| {
            ((p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2)).sqrt()
        })
    }

    #[test]
    fn known_small_example() {
        // Points on a line at 0, 1, 5, 6, 20: merges (0,1) at 1, (2,3) at 1, then the pairs,
        // then the outlier.
        let p = [[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [6.0, 0.0], [20.0, 0.0]];
        let av = linkage(5, euclid(&p), Linkage::Average).unwrap();
        let h: Vec<f64> = av.merges.iter().map(|m| m.height).collect();
        assert_eq!(h.len(), 4);
        assert!((h[0] - 1.0).abs() < 1e-6 && (h[1] - 1.0).abs() < 1e-6);
        // Average of {0,1} and {5,6}: (5 + 6 + 4 + 5) / 4 = 5.
        assert!((h[2] - 5.0).abs() < 1e-5, "{h:?}");
        // {0,1,5,6} to 20: mean 17.
        assert!((h[3] - 17.0).abs() < 1e-4);
        assert_eq!(av.merges[3].size, 5);
        // Ward: the pair merge of {0,1} and {5,6}: sqrt(2·(nᵢnⱼ/(nᵢ+nⱼ))·|cᵢ − cⱼ|²) = sqrt(2·1·25) (scipy).
        let w = linkage(5, euclid(&p), Linkage::Ward).unwrap();
        assert!(
            (w.merges[2].height - 50f64.sqrt()).abs() < 1e-4,
            "{:?}",
            w.merges
        );
        assert_eq!(w.cut_count(2), vec![0, 0, 0, 0, 1]);
        assert_eq!(w.cut_count(3), vec![0, 0, 1, 1, 2]);
        assert_eq!(w.cut_height(2.0), vec![0, 0, 1, 1, 2]);
        assert_eq!(w.cut_height(0.5), vec![0, 1, 2, 3, 4]);
        assert_eq!(w.cut_count(1), vec![0; 5]);
    }

    #[test]
    fn three_separated_groups_are_recovered() {
        let mut s = 7u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let centres = [[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]];
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        for k in 0..30 {
            let c = centres[k % 3];
            pts.push([c[0] + rnd(), c[1] + rnd()]);
            truth.push(k % 3);
        }
        for how in [Linkage::Ward, Linkage::Average] {
            let dg = linkage(pts.len(), euclid(&pts), how).unwrap();
            assert!(dg.merges.windows(2).all(|w| w[0].height <= w[1].height));
            let labels = dg.cut_count(3);
            assert!(
                (adjusted_rand_index(&labels, &truth) - 1.0).abs() < 1e-12,
                "{how:?}"
            );
        }
    }

    #[test]
    fn ari_values() {
        assert!((adjusted_rand_index(&[0, 0, 1, 1], &[5, 5, 2, 2]) - 1.0).abs() < 1e-12);
        let v = adjusted_rand_index(&[0, 0, 1, 1], &[0, 1, 0, 1]);
        assert!(v < 0.0 + 1e-12, "{v}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(linkage(3, vec![1.0, 2.0], Linkage::Ward).is_err());
        assert!(linkage(3, vec![1.0, f32::NAN, 2.0], Linkage::Ward).is_err());
        assert!(Linkage::parse("single").is_err());
        let one = linkage(1, vec![], Linkage::Average).unwrap();
        assert!(one.merges.is_empty());
        assert_eq!(one.cut_count(1), vec![0]);
    }
}
