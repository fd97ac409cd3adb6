//! Plane geometry in the (r, z) half plane: splines, offsets, clipping, triangulation and the
//! exact integrals of surfaces of revolution of polylines (Pappus / frustum sums).
//!
//! Points are `DVec2` with `x = r` and `y = z` (millimetres).

use std::f64::consts::PI;

use glam::DVec2;

/// `0` for `x <= 0`, `1` for `x >= 1`, the cubic smoothstep in between.
pub fn smoothstep(x: f64) -> f64 {
    let t = x.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Interpolate sorted knots `(u, value)` with a cosine ease between neighbours: C¹, never
/// overshoots the knot range, constant beyond the ends.
pub fn ease_knots(knots: &[[f64; 2]], u: f64) -> f64 {
    match knots {
        [] => 0.0,
        [k] => k[1],
        _ => {
            if u <= knots[0][0] {
                return knots[0][1];
            }
            for w in knots.windows(2) {
                let (a, b) = (w[0], w[1]);
                if u <= b[0] {
                    let span = b[0] - a[0];
                    if span <= 0.0 {
                        return b[1];
                    }
                    let t = (u - a[0]) / span;
                    let e = 0.5 - 0.5 * (PI * t).cos();
                    return a[1] + (b[1] - a[1]) * e;
                }
            }
            knots[knots.len() - 1][1]
        }
    }
}

/// Cumulative arc length of a polyline (first entry 0).
pub fn arc_lengths(pts: &[DVec2]) -> Vec<f64> {
    let mut s = Vec::with_capacity(pts.len());
    let mut acc = 0.0;
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            acc += (*p - pts[i - 1]).length();
        }
        s.push(acc);
    }
    s
}

/// Rotate a 2D vector by +90° (counter-clockwise).
pub fn perp_ccw(v: DVec2) -> DVec2 {
    DVec2::new(-v.y, v.x)
}

/// Rotate a 2D vector by −90° (clockwise).
pub fn perp_cw(v: DVec2) -> DVec2 {
    DVec2::new(v.y, -v.x)
}

/// Evaluate one centripetal Catmull–Rom segment between `p[1]` and `p[2]` at `u ∈ [0, 1]`
/// (Barry–Goldman pyramid).
fn catmull_rom_point(p: [DVec2; 4], u: f64) -> DVec2 {
    let knot = |a: DVec2, b: DVec2| (b - a).length().sqrt().max(1e-9);
    let t0 = 0.0;
    let t1 = t0 + knot(p[0], p[1]);
    let t2 = t1 + knot(p[1], p[2]);
    let t3 = t2 + knot(p[2], p[3]);
    let t = t1 + (t2 - t1) * u;
    let a1 = p[0] * ((t1 - t) / (t1 - t0)) + p[1] * ((t - t0) / (t1 - t0));
    let a2 = p[1] * ((t2 - t) / (t2 - t1)) + p[2] * ((t - t1) / (t2 - t1));
    let a3 = p[2] * ((t3 - t) / (t3 - t2)) + p[3] * ((t - t2) / (t3 - t2));
    let b1 = a1 * ((t2 - t) / (t2 - t0)) + a2 * ((t - t0) / (t2 - t0));
    let b2 = a2 * ((t3 - t) / (t3 - t1)) + a3 * ((t - t1) / (t3 - t1));
    b1 * ((t2 - t) / (t2 - t1)) + b2 * ((t - t1) / (t2 - t1))
}

/// A densely sampled curve point; `corner` marks a tangent discontinuity.
#[derive(Debug, Clone, Copy)]
pub struct DensePoint {
    pub p: DVec2,
    pub corner: bool,
}

/// Sample a centripetal Catmull–Rom spline through `pts` with about `step` mm between samples.
///
/// The spline is broken into independent smooth runs at the points flagged in `corners` (the
/// first and last point are always ends). With `mirror_start`, the first point must lie on
/// the axis (r = 0) and the curve leaves it horizontally (its phantom point is the mirror
/// image of the second point), as a round bottom does.
pub fn catmull_rom_dense(
    pts: &[DVec2],
    corners: &[bool],
    mirror_start: bool,
    step: f64,
) -> Vec<DensePoint> {
    let n = pts.len();
    let mut out: Vec<DensePoint> = Vec::new();
    if n == 0 {
        return out;
    }
    if n == 1 {
        out.push(DensePoint {
            p: pts[0],
            corner: true,
        });
        return out;
    }
    // Split into runs [a, b] at corners.
    let mut breaks = vec![0usize];
    for (i, &c) in corners.iter().enumerate().take(n - 1).skip(1) {
        if c {
            breaks.push(i);
        }
    }
    breaks.push(n - 1);
    out.push(DensePoint {
        p: pts[0],
        corner: true,
    });
    for w in breaks.windows(2) {
        let (a, b) = (w[0], w[1]);
        let run = &pts[a..=b];
        let m = run.len();
        for i in 0..m - 1 {
            let p1 = run[i];
            let p2 = run[i + 1];
            let p0 = if i > 0 {
                run[i - 1]
            } else if a == 0 && mirror_start {
                DVec2::new(-p2.x, p2.y)
            } else {
                p1 * 2.0 - p2
            };
            let p3 = if i + 2 < m { run[i + 2] } else { p2 * 2.0 - p1 };
            let samples = (((p2 - p1).length() / step).ceil() as usize).max(4);
            for k in 1..=samples {
                let u = k as f64 / samples as f64;
                let p = if k == samples {
                    p2
                } else {
                    catmull_rom_point([p0, p1, p2, p3], u)
                };
                out.push(DensePoint { p, corner: false });
            }
        }
        if let Some(last) = out.last_mut() {
            last.corner = true;
        }
    }
    out
}

/// Intersection of segments `a0–a1` and `b0–b1`: the parameters `(s, t)` along each, both in
/// `[0, 1]`, or `None` (parallel segments count as not intersecting).
pub fn segment_intersection(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> Option<(f64, f64)> {
    let da = a1 - a0;
    let db = b1 - b0;
    let den = da.perp_dot(db);
    if den.abs() < 1e-300 {
        return None;
    }
    let w = b0 - a0;
    let s = w.perp_dot(db) / den;
    let t = w.perp_dot(da) / den;
    if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
        Some((s, t))
    } else {
        None
    }
}

/// Remove local loops (swallowtails) from an open polyline: whenever segment `i` crosses a
/// later segment `j` within `window` segments, the points between are cut out and replaced
/// by the crossing point. The parallel array `tag` is kept in step.
pub fn remove_local_loops<T: Copy>(pts: &mut Vec<DVec2>, tag: &mut Vec<T>, window: usize) {
    let mut out_p: Vec<DVec2> = Vec::with_capacity(pts.len());
    let mut out_t: Vec<T> = Vec::with_capacity(pts.len());
    let n = pts.len();
    if n < 4 {
        return;
    }
    out_p.push(pts[0]);
    out_t.push(tag[0]);
    let mut i = 0usize;
    // The current segment starts at `cur` (maybe a crossing point) and ends at pts[i + 1].
    let mut cur = pts[0];
    while i + 1 < n {
        let a1 = pts[i + 1];
        let mut hit: Option<(usize, DVec2)> = None;
        let jmax = (i + window).min(n - 2);
        let mut j = jmax;
        while j >= i + 2 {
            if let Some((s, _)) = segment_intersection(cur, a1, pts[j], pts[j + 1])
                && s > 1e-12
            {
                let x = cur + (a1 - cur) * s;
                hit = Some((j, x));
                break;
            }
            j -= 1;
        }
        match hit {
            Some((j, x)) => {
                out_p.push(x);
                out_t.push(tag[j]);
                cur = x;
                // Continue on segment j from the crossing point to pts[j + 1].
                i = j;
            }
            None => {
                out_p.push(a1);
                out_t.push(tag[i + 1]);
                cur = a1;
                i += 1;
            }
        }
    }
    *pts = out_p;
    *tag = out_t;
}

/// Signed area of a closed polygon (positive when counter-clockwise).
pub fn signed_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    let mut a = 0.0;
    for i in 0..n {
        a += poly[i].perp_dot(poly[(i + 1) % n]);
    }
    0.5 * a
}

/// Volume of the solid swept by a closed counter-clockwise polygon in the (r, z) half plane
/// rotated once about the z axis: `π/3 · Σ (z₁ − z₀)(r₀² + r₀r₁ + r₁²)` (exact frustum sum,
/// equal to 2π · area · centroid radius by Pappus).
pub fn revolved_volume(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    let mut v = 0.0;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        v += (b.y - a.y) * (a.x * a.x + a.x * b.x + b.x * b.x);
    }
    PI / 3.0 * v
}

/// Area of the surface swept by an open polyline rotated once about the z axis:
/// `2π Σ |segment| · (r₀ + r₁)/2` (exact for frustums).
pub fn revolved_area(line: &[DVec2]) -> f64 {
    let mut a = 0.0;
    for w in line.windows(2) {
        a += (w[1] - w[0]).length() * 0.5 * (w[0].x + w[1].x);
    }
    2.0 * PI * a
}

/// Volume of `{(r, θ, z) : (r, z) ∈ poly, θ ∈ [0, Δθ(z)]}` for a closed counter-clockwise
/// polygon, by Green's theorem `∮ r²/2 · Δθ(z) dz`, with 8-point Gauss–Legendre per edge.
pub fn swept_volume_variable_angle(poly: &[DVec2], dtheta: impl Fn(f64) -> f64) -> f64 {
    const X: [f64; 4] = [
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    let n = poly.len();
    let mut v = 0.0;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let dz = b.y - a.y;
        if dz == 0.0 {
            continue;
        }
        let mut acc = 0.0;
        for k in 0..4 {
            for sign in [-1.0, 1.0] {
                let t = 0.5 + 0.5 * sign * X[k];
                let p = a + (b - a) * t;
                acc += W[k] * 0.5 * p.x * p.x * dtheta(p.y);
            }
        }
        v += acc * 0.5 * dz;
    }
    v
}

/// Clip a closed polygon to the half plane `n · p <= c` (Sutherland–Hodgman). Returns the
/// clipped polygon; it may be empty.
pub fn clip_half_plane(poly: &[DVec2], n: DVec2, c: f64) -> Vec<DVec2> {
    let m = poly.len();
    let mut out = Vec::with_capacity(m + 4);
    for i in 0..m {
        let a = poly[i];
        let b = poly[(i + 1) % m];
        let da = n.dot(a) - c;
        let db = n.dot(b) - c;
        let a_in = da <= 0.0;
        let b_in = db <= 0.0;
        if a_in {
            out.push(a);
        }
        if a_in != b_in {
            let t = da / (da - db);
            out.push(a + (b - a) * t);
        }
    }
    // Drop consecutive duplicates created by vertices exactly on the line.
    let mut dedup: Vec<DVec2> = Vec::with_capacity(out.len());
    for p in out {
        if dedup
            .last()
            .is_none_or(|q: &DVec2| (*q - p).length() > 1e-9)
        {
            dedup.push(p);
        }
    }
    while dedup.len() > 1 && (dedup[0] - dedup[dedup.len() - 1]).length() <= 1e-9 {
        dedup.pop();
    }
    dedup
}

/// True when the closed polygon has no two non-adjacent edges that touch or cross.
pub fn is_simple_polygon(poly: &[DVec2]) -> bool {
    let n = poly.len();
    if n < 3 {
        return false;
    }
    // Sweep in x to keep this near O(n log n) for the usual tall, thin sections.
    let mut edges: Vec<(f64, f64, usize)> = (0..n)
        .map(|i| {
            let a = poly[i];
            let b = poly[(i + 1) % n];
            (a.x.min(b.x), a.x.max(b.x), i)
        })
        .collect();
    edges.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.2.cmp(&q.2)));
    for (k, &(_, hi, i)) in edges.iter().enumerate() {
        for &(lo2, _, j) in &edges[k + 1..] {
            if lo2 > hi {
                break;
            }
            let adjacent = j == (i + 1) % n || i == (j + 1) % n;
            if adjacent {
                continue;
            }
            let (a0, a1) = (poly[i], poly[(i + 1) % n]);
            let (b0, b1) = (poly[j], poly[(j + 1) % n]);
            if a0.y.min(a1.y) > b0.y.max(b1.y) || b0.y.min(b1.y) > a0.y.max(a1.y) {
                continue;
            }
            if segment_intersection(a0, a1, b0, b1).is_some() {
                return false;
            }
        }
    }
    true
}

/// Triangulate a simple counter-clockwise polygon by ear clipping, preferring well-shaped
/// ears. Returns index triples into `poly`, counter-clockwise.
pub fn ear_clip(poly: &[DVec2]) -> Vec<[usize; 3]> {
    let n = poly.len();
    let mut tris = Vec::with_capacity(n.saturating_sub(2));
    if n < 3 {
        return tris;
    }
    let mut idx: Vec<usize> = (0..n).collect();
    let cross = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let inside = |p: DVec2, a: DVec2, b: DVec2, c: DVec2| {
        cross(a, b, p) >= 0.0 && cross(b, c, p) >= 0.0 && cross(c, a, p) >= 0.0
    };
    while idx.len() > 3 {
        let m = idx.len();
        let mut best: Option<(f64, usize)> = None;
        let reflex: Vec<usize> = (0..m)
            .filter(|&k| {
                let a = poly[idx[(k + m - 1) % m]];
                let b = poly[idx[k]];
                let c = poly[idx[(k + 1) % m]];
                cross(a, b, c) <= 0.0
            })
            .collect();
        for k in 0..m {
            let ia = idx[(k + m - 1) % m];
            let ib = idx[k];
            let ic = idx[(k + 1) % m];
            let (a, b, c) = (poly[ia], poly[ib], poly[ic]);
            let area2 = cross(a, b, c);
            if area2 <= 0.0 {
                continue;
            }
            let blocked = reflex.iter().any(|&r| {
                let ir = idx[r];
                ir != ia && ir != ib && ir != ic && inside(poly[ir], a, b, c)
            });
            if blocked {
                continue;
            }
            // Quality: 2·area / (longest edge²), larger is better.
            let l = (a - b)
                .length_squared()
                .max((b - c).length_squared())
                .max((c - a).length_squared());
            let q = area2 / l.max(1e-300);
            if best.is_none_or(|(bq, _)| q > bq) {
                best = Some((q, k));
            }
        }
        let k = match best {
            Some((_, k)) => k,
            // Numerically degenerate remainder: clip the first convex-or-flat vertex.
            None => 0,
        };
        let m = idx.len();
        tris.push([idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]]);
        idx.remove(k);
    }
    tris.push([idx[0], idx[1], idx[2]]);
    tris
}

/// Improve a triangulation of a point set by Lawson edge flips until every interior edge is
/// locally Delaunay (no new points; boundary edges are kept). Triangles are counter-clockwise
/// index triples into `pts`; the result covers the same region.
pub fn delaunay_flips(pts: &[DVec2], tris: &mut [[usize; 3]]) {
    use std::collections::HashMap;
    let orient = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let in_circle = |a: DVec2, b: DVec2, c: DVec2, d: DVec2| {
        let (ax, ay) = (a.x - d.x, a.y - d.y);
        let (bx, by) = (b.x - d.x, b.y - d.y);
        let (cx, cy) = (c.x - d.x, c.y - d.y);
        (ax * ax + ay * ay) * (bx * cy - cx * by) - (bx * bx + by * by) * (ax * cy - cx * ay)
            + (cx * cx + cy * cy) * (ax * by - bx * ay)
    };
    // Undirected edge -> the (up to two) triangles using it. Only looked up, never iterated.
    let key = |a: usize, b: usize| (a.min(b), a.max(b));
    let mut edges: HashMap<(usize, usize), [usize; 2]> = HashMap::new();
    for (t, tri) in tris.iter().enumerate() {
        for e in 0..3 {
            let slot = edges
                .entry(key(tri[e], tri[(e + 1) % 3]))
                .or_insert([usize::MAX; 2]);
            if slot[0] == usize::MAX {
                slot[0] = t;
            } else {
                slot[1] = t;
            }
        }
    }
    let replace = |edges: &mut HashMap<(usize, usize), [usize; 2]>, e, from, to| {
        if let Some(s) = edges.get_mut(&e) {
            for x in s.iter_mut() {
                if *x == from {
                    *x = to;
                }
            }
        }
    };
    let max_passes = 64;
    for _ in 0..max_passes {
        let mut changed = false;
        for t in 0..tris.len() {
            for e in 0..3 {
                let (a, b, c) = (tris[t][e], tris[t][(e + 1) % 3], tris[t][(e + 2) % 3]);
                let Some(&[t0, t1]) = edges.get(&key(a, b)) else {
                    continue;
                };
                let u = if t0 == t { t1 } else { t0 };
                if u == usize::MAX {
                    continue;
                }
                let Some(d) = tris[u].iter().copied().find(|&v| v != a && v != b) else {
                    continue;
                };
                let (pa, pb, pc, pd) = (pts[a], pts[b], pts[c], pts[d]);
                if in_circle(pa, pb, pc, pd) <= 1e-12 * (pa - pb).length_squared().powi(2) {
                    continue;
                }
                if orient(pa, pd, pc) <= 0.0 || orient(pd, pb, pc) <= 0.0 {
                    continue;
                }
                tris[t] = [a, d, c];
                tris[u] = [d, b, c];
                edges.remove(&key(a, b));
                edges.insert(key(c, d), [t, u]);
                replace(&mut edges, key(a, d), u, t);
                replace(&mut edges, key(b, c), t, u);
                changed = true;
                break;
            }
        }
        if !changed {
            break;
        }
    }
}

/// Refine a triangulation of a polygon region with interior points: every triangle larger
/// than an equilateral triangle of side `1.3·h` gets a point at its centroid, then edges are
/// flipped to Delaunay; repeated until no triangle is too large (or `max_rounds`). Boundary
/// edges are never touched, so the region and its boundary stay exactly the same. New points
/// are appended to `pts`.
pub fn refine_triangulation(pts: &mut Vec<DVec2>, tris: &mut Vec<[usize; 3]>, h: f64) {
    let max_area = 3f64.sqrt() / 4.0 * (1.3 * h) * (1.3 * h);
    for _round in 0..16 {
        let mut next: Vec<[usize; 3]> = Vec::with_capacity(tris.len() * 2);
        let mut split = false;
        for t in tris.iter() {
            let (a, b, c) = (pts[t[0]], pts[t[1]], pts[t[2]]);
            let area = 0.5 * (b - a).perp_dot(c - a);
            if area > max_area {
                let p = (a + b + c) / 3.0;
                pts.push(p);
                let i = pts.len() - 1;
                next.push([t[0], t[1], i]);
                next.push([t[1], t[2], i]);
                next.push([t[2], t[0], i]);
                split = true;
            } else {
                next.push(*t);
            }
        }
        *tris = next;
        delaunay_flips(pts, tris);
        if !split {
            break;
        }
    }
}

/// The nearest hit of the ray `o + t·d` (`t > 1e-9`) with the segments of `line`; returns `t`.
pub fn ray_polyline(o: DVec2, d: DVec2, line: &[DVec2]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for w in line.windows(2) {
        let e = w[1] - w[0];
        let den = d.perp_dot(e);
        if den.abs() < 1e-300 {
            continue;
        }
        let q = w[0] - o;
        let t = q.perp_dot(e) / den;
        let u = q.perp_dot(d) / den;
        if t > 1e-9 && (0.0..=1.0).contains(&u) && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frustum_volume_of_a_cylinder_and_cone() {
        // Closed CCW rectangle r ∈ [0, 10], z ∈ [0, 5]: a cylinder.
        let rect = [
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 5.0),
            DVec2::new(0.0, 5.0),
        ];
        assert!((revolved_volume(&rect) - PI * 100.0 * 5.0).abs() < 1e-9);
        let tri = [
            DVec2::new(0.0, 0.0),
            DVec2::new(3.0, 0.0),
            DVec2::new(0.0, 4.0),
        ];
        assert!((revolved_volume(&tri) - PI * 9.0 * 4.0 / 3.0).abs() < 1e-9);
        // Lateral area of the cone: π r l.
        let side = [DVec2::new(3.0, 0.0), DVec2::new(0.0, 4.0)];
        assert!((revolved_area(&side) - PI * 3.0 * 5.0).abs() < 1e-9);
        // A constant angle sweep is the revolved volume scaled.
        let v = swept_volume_variable_angle(&rect, |_| PI / 2.0);
        assert!((v - revolved_volume(&rect) / 4.0).abs() < 1e-9);
    }

    #[test]
    fn ease_knots_stays_in_range() {
        let k = [[0.0, 7.0], [0.5, 5.0], [1.0, 4.0]];
        assert_eq!(ease_knots(&k, -1.0), 7.0);
        assert_eq!(ease_knots(&k, 2.0), 4.0);
        for i in 0..=100 {
            let v = ease_knots(&k, i as f64 / 100.0);
            assert!((4.0..=7.0).contains(&v));
        }
        assert!((ease_knots(&k, 0.5) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn catmull_rom_passes_through_points() {
        let pts = [
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 5.0),
            DVec2::new(12.0, 20.0),
            DVec2::new(8.0, 30.0),
        ];
        let d = catmull_rom_dense(&pts, &[false, true, false, false], false, 0.1);
        for p in pts {
            assert!(d.iter().any(|q| (q.p - p).length() < 1e-12));
        }
        assert!(d.iter().filter(|q| q.corner).count() == 3);
    }

    #[test]
    fn loops_are_removed() {
        // A polyline with a swallowtail: goes right, back left below, then right again.
        let mut pts = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(2.0, 1.0),
            DVec2::new(1.0, -1.0),
            DVec2::new(3.0, -1.0),
        ];
        let mut tags = vec![0, 1, 2, 3, 4];
        remove_local_loops(&mut pts, &mut tags, 10);
        assert_eq!(pts.len(), 4);
        assert!((pts[1] - DVec2::new(1.5, 0.0)).length() < 1e-12);
    }

    #[test]
    fn clip_and_triangulate() {
        let sq = [
            DVec2::new(0.0, 0.0),
            DVec2::new(4.0, 0.0),
            DVec2::new(4.0, 4.0),
            DVec2::new(2.0, 1.0),
            DVec2::new(0.0, 4.0),
        ];
        assert!(is_simple_polygon(&sq));
        let c = clip_half_plane(&sq, DVec2::new(0.0, 1.0), 2.0);
        assert!(is_simple_polygon(&c));
        let tris = ear_clip(&c);
        assert_eq!(tris.len(), c.len() - 2);
        let a: f64 = tris
            .iter()
            .map(|t| 0.5 * (c[t[1]] - c[t[0]]).perp_dot(c[t[2]] - c[t[0]]))
            .sum();
        assert!((a - signed_area(&c)).abs() < 1e-9);
        let bow = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(0.0, 1.0),
        ];
        assert!(!is_simple_polygon(&bow));
    }

    #[test]
    fn flips_make_a_band_zigzag() {
        // A long thin band whose ear clipping tends to fan: flips keep area and improve angles.
        let mut poly = Vec::new();
        for i in 0..=20 {
            poly.push(DVec2::new(i as f64, 0.0));
        }
        for i in (0..=20).rev() {
            poly.push(DVec2::new(i as f64, 3.0));
        }
        let mut tris = ear_clip(&poly);
        delaunay_flips(&poly, &mut tris);
        let area: f64 = tris
            .iter()
            .map(|t| 0.5 * (poly[t[1]] - poly[t[0]]).perp_dot(poly[t[2]] - poly[t[0]]))
            .sum();
        assert!((area - 60.0).abs() < 1e-9);
        assert!(tris.iter().all(|t| {
            let (a, b, c) = (poly[t[0]], poly[t[1]], poly[t[2]]);
            (b - a).perp_dot(c - a) > 0.0 && (a - b).length().max((b - c).length()) < 4.0
        }));
    }

    #[test]
    fn refinement_keeps_the_region() {
        let mut poly = Vec::new();
        for i in 0..=20 {
            poly.push(DVec2::new(i as f64, 0.0));
        }
        for i in (0..=20).rev() {
            poly.push(DVec2::new(i as f64, 3.0 + 0.1 * i as f64));
        }
        let n = poly.len();
        let mut tris = ear_clip(&poly);
        let mut pts = poly.clone();
        refine_triangulation(&mut pts, &mut tris, 0.7);
        assert!(pts.len() > n);
        let area: f64 = tris
            .iter()
            .map(|t| 0.5 * (pts[t[1]] - pts[t[0]]).perp_dot(pts[t[2]] - pts[t[0]]))
            .sum();
        assert!((area - signed_area(&poly)).abs() < 1e-9);
        assert!(
            tris.iter()
                .all(|t| { (pts[t[1]] - pts[t[0]]).perp_dot(pts[t[2]] - pts[t[0]]) > 0.0 })
        );
        // Every boundary edge is still used, in boundary direction.
        for k in 0..n {
            let (a, b) = (k, (k + 1) % n);
            assert!(
                tris.iter()
                    .any(|t| (0..3).any(|e| t[e] == a && t[(e + 1) % 3] == b))
            );
        }
    }

    #[test]
    fn ray_hits_nearest() {
        let line = [DVec2::new(5.0, -1.0), DVec2::new(5.0, 1.0)];
        let t = ray_polyline(DVec2::ZERO, DVec2::X, &line);
        assert_eq!(t, Some(5.0));
        assert_eq!(ray_polyline(DVec2::ZERO, -DVec2::X, &line), None);
    }
}
