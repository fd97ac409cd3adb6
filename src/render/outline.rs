//! The object's outline as vector polygons, traced from the coverage of the pixel grid, for
//! the silhouettes of vector figures (SVG).
//!
//! # Method
//! Marching squares on the coverage mask sampled at pixel centres (1 = object), the contour at
//! iso level ½: it runs along the pixel boundaries between covered and uncovered pixels, with
//! the corners cut at 45°. The closed loops are then simplified (Douglas–Peucker; a tolerance
//! of 0.4 px, just above the 0.35 px by which the cut staircase of a slanted edge departs from
//! the straight edge, and below the 0.43 px of a right-angled corner), which turns staircases
//! back into straight lines without moving the outline by more than the pixel quantisation.
//! Loops are oriented (object on the left when y points down the image, holes the other
//! way) and emitted in a fixed order, so the output is deterministic.

use std::collections::BTreeMap;

/// A closed polygon in pixel coordinates (x right, y down; pixel centres at `i + ½`).
pub type Loop = Vec<[f64; 2]>;

/// Trace the outline of the covered pixels (`mask[y * width + x]`).
pub fn trace(mask: &[bool], width: u32, height: u32, tolerance_px: f64) -> Vec<Loop> {
    let (w, h) = (width as i64, height as i64);
    let at = |x: i64, y: i64| -> bool {
        x >= 0 && y >= 0 && x < w && y < h && mask[(y * w + x) as usize]
    };
    // Grid of cells between pixel centres, cell (i, j) has corners at centres (i-1..i, j-1..j)
    // for i in 0..=w, j in 0..=h (a one-cell border of background around the image).
    // Edge midpoints are keyed by doubled coordinates so they are exact integers.
    let mut next: BTreeMap<(i64, i64), (i64, i64)> = BTreeMap::new();
    for j in 0..=h {
        for i in 0..=w {
            // corners: a = (i-1, j-1) top-left, b = (i, j-1) top-right, c = (i, j) bottom-right,
            // d = (i-1, j) bottom-left, as pixel indices
            let a = at(i - 1, j - 1);
            let b = at(i, j - 1);
            let c = at(i, j);
            let d = at(i - 1, j);
            let case = (a as u8) << 3 | (b as u8) << 2 | (c as u8) << 1 | d as u8;
            if case == 0 || case == 15 {
                continue;
            }
            // doubled coordinates of pixel centre (i, j) are (2i + 1, 2j + 1); the cell spans
            // centres i-1..i → doubled x from 2i - 1 to 2i + 1
            let (x0, x1, y0, y1) = (2 * i - 1, 2 * i + 1, 2 * j - 1, 2 * j + 1);
            let top = (2 * i, y0);
            let right = (x1, 2 * j);
            let bottom = (2 * i, y1);
            let left = (x0, 2 * j);
            // segments oriented with the object on the left (y down: walking so that the
            // covered side is on the left-hand side in image coordinates means clockwise
            // around the object as seen on screen)
            let mut seg = |from: (i64, i64), to: (i64, i64)| {
                next.insert(from, to);
            };
            match case {
                // single corners
                0b1000 => seg(left, top),
                0b0100 => seg(top, right),
                0b0010 => seg(right, bottom),
                0b0001 => seg(bottom, left),
                // three corners (complements)
                0b0111 => seg(top, left),
                0b1011 => seg(right, top),
                0b1101 => seg(bottom, right),
                0b1110 => seg(left, bottom),
                // halves
                0b1100 => seg(left, right),
                0b0011 => seg(right, left),
                0b1001 => seg(bottom, top),
                0b0110 => seg(top, bottom),
                // saddles: keep diagonal pixels apart (4-connected object)
                0b1010 => {
                    seg(left, top);
                    seg(right, bottom);
                }
                0b0101 => {
                    seg(top, right);
                    seg(bottom, left);
                }
                _ => {}
            }
        }
    }
    let mut loops = Vec::new();
    while let Some((&start, _)) = next.iter().next() {
        let mut pts = vec![start];
        let mut cur = start;
        while let Some(n) = next.remove(&cur) {
            if n == start {
                break;
            }
            pts.push(n);
            cur = n;
        }
        if pts.len() >= 3 {
            let poly: Loop = pts
                .iter()
                .map(|&(x, y)| [x as f64 / 2.0, y as f64 / 2.0])
                .collect();
            loops.push(simplify_closed(&poly, tolerance_px));
        }
    }
    loops
}

/// Douglas–Peucker simplification of a closed polygon, keeping its two farthest-apart
/// vertices (chosen deterministically) as anchors.
pub fn simplify_closed(poly: &Loop, tol: f64) -> Loop {
    let n = poly.len();
    if n < 4 || tol <= 0.0 {
        return poly.clone();
    }
    let far = (1..n)
        .max_by(|&a, &b| {
            let da = d2(poly[0], poly[a]);
            let db = d2(poly[0], poly[b]);
            da.total_cmp(&db).then(b.cmp(&a))
        })
        .unwrap_or(n / 2);
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    let chain_a: Vec<usize> = (0..=far).collect();
    let chain_b: Vec<usize> = (far..n).chain(std::iter::once(0)).collect();
    for chain in [chain_a, chain_b] {
        dp(poly, &chain, tol, &mut keep);
    }
    poly.iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect()
}

fn d2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn dp(poly: &Loop, chain: &[usize], tol: f64, keep: &mut [bool]) {
    let mut stack = vec![(0usize, chain.len() - 1)];
    while let Some((s, e)) = stack.pop() {
        if e <= s + 1 {
            continue;
        }
        let (a, b) = (poly[chain[s]], poly[chain[e]]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let mut best = (0.0f64, s);
        for (k, &idx) in chain.iter().enumerate().take(e).skip(s + 1) {
            let p = poly[idx];
            let dist = if len > 0.0 {
                ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
            } else {
                d2(p, a).sqrt()
            };
            if dist > best.0 {
                best = (dist, k);
            }
        }
        if best.0 > tol {
            keep[chain[best.1]] = true;
            stack.push((s, best.1));
            stack.push((best.1, e));
        }
    }
}

/// The loops as one SVG path `d` attribute (user units = pixels), 3 decimals.
pub fn svg_path(loops: &[Loop]) -> String {
    let mut d = String::new();
    for l in loops {
        for (k, p) in l.iter().enumerate() {
            d.push_str(if k == 0 { "M" } else { "L" });
            d.push_str(&format!("{:.3} {:.3}", p[0], p[1]));
        }
        d.push('Z');
    }
    d
}

/// Signed area of a loop (positive = clockwise on screen, y down).
pub fn area(l: &Loop) -> f64 {
    let n = l.len();
    (0..n)
        .map(|k| {
            let (a, b) = (l[k], l[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_traces_to_its_pixel_boundary() {
        let (w, h) = (10u32, 8u32);
        let mut mask = vec![false; 80];
        for y in 2..6 {
            for x in 3..8 {
                mask[y * 10 + x] = true;
            }
        }
        let loops = trace(&mask, w, h, 0.4);
        assert_eq!(loops.len(), 1);
        // 5 × 4 pixels: the contour through the edge midpoints between centres has the area of
        // the pixels minus the four cut corners (4 × 1/8 px²)
        let a = area(&loops[0]).abs();
        assert!((a - (20.0 - 0.5)).abs() < 1e-9, "{a} {:?}", loops[0]);
        for p in &loops[0] {
            assert!(
                p[0] >= 3.0 && p[0] <= 8.0 && p[1] >= 2.0 && p[1] <= 6.0,
                "{p:?}"
            );
        }
    }

    #[test]
    fn a_ring_has_an_outer_loop_and_a_hole() {
        let n = 40u32;
        let mut mask = vec![false; (n * n) as usize];
        for y in 0..n {
            for x in 0..n {
                let r = ((x as f64 + 0.5 - 20.0).powi(2) + (y as f64 + 0.5 - 20.0).powi(2)).sqrt();
                mask[(y * n + x) as usize] = (8.0..16.0).contains(&r);
            }
        }
        let loops = trace(&mask, n, n, 0.5);
        assert_eq!(loops.len(), 2);
        let mut areas: Vec<f64> = loops.iter().map(area).collect();
        areas.sort_by(f64::total_cmp);
        // opposite orientations; the difference is the ring's area ≈ π(16² − 8²)
        assert!(areas[0] < 0.0 && areas[1] > 0.0);
        let ring = areas[1] + areas[0];
        let truth = std::f64::consts::PI * (256.0 - 64.0);
        assert!(
            (ring.abs() - truth).abs() / truth < 0.03,
            "{ring} vs {truth}"
        );
        let d = svg_path(&loops);
        assert_eq!(d.matches('Z').count(), 2);
    }
}
