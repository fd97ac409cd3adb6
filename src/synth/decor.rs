//! Decoration that is not rotationally symmetric, applied to a ring mesh: impressed dots,
//! incised radial lines, and loop handles merged into the wall.
//!
//! (Horizontal grooves are symmetric and are cut into the section itself, see `section`.)

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use super::SynthError;
use super::geom2::smoothstep;
use super::revolve::RingMesh;
use super::section::{Part, Section, VesselGeometry};
use super::spec::{DotBand, DotPattern, HandleSpec};

/// One impressed dot: centre on the outer wall and the dimple shape.
#[derive(Debug, Clone, Copy)]
pub struct Dot {
    pub s_outer: f64,
    pub theta: f64,
    pub z: f64,
    pub radius: f64,
    pub depth: f64,
}

impl Dot {
    /// Volume removed by the dimple (spherical cap on a plane).
    pub fn volume(&self) -> f64 {
        PI * self.depth * (3.0 * self.radius * self.radius + self.depth * self.depth) / 6.0
    }

    /// Area added by the dimple: the spherical cap minus the disc it replaces.
    pub fn area_change(&self) -> f64 {
        let rho = (self.radius * self.radius + self.depth * self.depth) / (2.0 * self.depth);
        2.0 * PI * rho * self.depth - PI * self.radius * self.radius
    }
}

/// The dot centres of a band (in spec order).
pub fn dot_centres(geo: &VesselGeometry, band: &DotBand) -> Result<Vec<Dot>, SynthError> {
    if band.dot_radius_mm <= 0.0 || band.depth_mm <= 0.0 || band.depth_mm >= band.dot_radius_mm {
        return Err(SynthError::InvalidSpec(
            "dots need 0 < depth < radius".into(),
        ));
    }
    let start = band.start_deg.to_radians();
    let mut tz: Vec<(f64, f64)> = Vec::new();
    match band.pattern {
        DotPattern::Row { count } => {
            for i in 0..count {
                tz.push((start + TAU * i as f64 / count as f64, band.z_mm));
            }
        }
        DotPattern::Zigzag {
            teeth,
            dots_per_stroke,
            amplitude_mm,
        } => {
            let strokes = 2 * teeth;
            let per = dots_per_stroke.max(1);
            for i in 0..strokes * per {
                let stroke = i / per;
                let f = (i % per) as f64 / per as f64;
                let theta = start + TAU * (stroke as f64 + f) / strokes as f64;
                let z = if stroke % 2 == 0 {
                    band.z_mm + 0.5 * amplitude_mm - amplitude_mm * f
                } else {
                    band.z_mm - 0.5 * amplitude_mm + amplitude_mm * f
                };
                tz.push((theta, z));
            }
        }
    }
    tz.into_iter()
        .map(|(theta, z)| {
            let s = geo.s_at_z(z).ok_or_else(|| {
                SynthError::InvalidSpec(format!("a dot at z = {z} is off the outer wall"))
            })?;
            Ok(Dot {
                s_outer: s,
                theta: theta.rem_euclid(TAU),
                z,
                radius: band.dot_radius_mm,
                depth: band.depth_mm,
            })
        })
        .collect()
}

fn wrap_pi(a: f64) -> f64 {
    let mut x = a.rem_euclid(TAU);
    if x > PI {
        x -= TAU;
    }
    x
}

/// Outward 3D normal of the surface of revolution at a section normal and angle.
pub fn normal3(n: DVec2, theta: f64) -> DVec3 {
    let (s, c) = theta.sin_cos();
    DVec3::new(n.x * c, n.x * s, n.y)
}

/// Press `dots` into the outer-wall vertices of `rm` (spherical dimples along the normal).
pub fn apply_dots(rm: &mut RingMesh, sec: &Section, dots: &[Dot]) {
    if dots.is_empty() {
        return;
    }
    let mut sorted: Vec<Dot> = dots.to_vec();
    sorted.sort_by(|a, b| a.s_outer.total_cmp(&b.s_outer));
    let rmax = sorted.iter().map(|d| d.radius).fold(0.0, f64::max);
    for v in 0..rm.vsec.len() {
        let k = rm.vsec[v];
        if k == u32::MAX {
            continue;
        }
        let k = k as usize;
        if sec.parts[k] != Part::OuterWall || sec.s_outer[k].is_nan() {
            continue;
        }
        let s = sec.s_outer[k];
        let r = sec.pts[k].x;
        let theta = rm.vtheta[v];
        let lo = sorted.partition_point(|d| d.s_outer < s - rmax);
        let mut depth = 0.0f64;
        for d in &sorted[lo..] {
            if d.s_outer > s + rmax {
                break;
            }
            let ds = s - d.s_outer;
            let dt = r * wrap_pi(theta - d.theta);
            let x2 = ds * ds + dt * dt;
            if x2 < d.radius * d.radius {
                let rho = (d.radius * d.radius + d.depth * d.depth) / (2.0 * d.depth);
                depth = depth.max((rho * rho - x2).sqrt() - (rho - d.depth));
            }
        }
        if depth > 0.0 {
            let n = normal3(sec.normals[k], theta);
            rm.mesh.positions[v] -= n * depth;
        }
    }
}

/// Incised radial lines on a whorl's upper face.
#[derive(Debug, Clone, Copy)]
pub struct RadialLines {
    pub count: usize,
    pub start: f64,
    pub width: f64,
    pub depth: f64,
    pub r_min: f64,
    pub r_max: f64,
}

impl RadialLines {
    fn taper(&self, r: f64) -> f64 {
        smoothstep((r - self.r_min) / 1.0) * smoothstep((self.r_max - r) / 1.0)
    }

    /// Depth of the cut at radius `r` and angle `theta`.
    pub fn depth_at(&self, r: f64, theta: f64) -> f64 {
        if self.count == 0 || r <= self.r_min || r >= self.r_max {
            return 0.0;
        }
        let pitch = TAU / self.count as f64;
        let u = (theta - self.start) / pitch;
        let dtheta = (u - u.round()) * pitch;
        let x = r * dtheta.sin();
        if x.abs() >= 0.5 * self.width {
            return 0.0;
        }
        let c = (PI * x / self.width).cos();
        self.depth * c * c * self.taper(r)
    }

    /// Σ over the upper face's section segments within the lines' radial range of
    /// `f(segment length, taper at its mid radius)`, times the number of lines.
    fn along_lines(&self, sec: &Section, f: impl Fn(f64, f64) -> f64) -> f64 {
        let mut acc = 0.0;
        for k in 1..sec.pts.len() {
            if sec.parts[k] != Part::Upper || sec.parts[k - 1] != Part::Upper {
                continue;
            }
            let (a, b) = (sec.pts[k - 1], sec.pts[k]);
            let rm = 0.5 * (a.x + b.x);
            if rm > self.r_min && rm < self.r_max {
                acc += f((b - a).length(), self.taper(rm));
            }
        }
        self.count as f64 * acc
    }

    /// First-order removed volume: the cut's cross-section (depth · width / 2) integrated
    /// along each line's slant length, with the taper.
    pub fn volume(&self, sec: &Section) -> f64 {
        self.along_lines(sec, |len, taper| {
            len * 0.5 * self.depth * taper * self.width
        })
    }

    /// First-order added area: the excess arc length of the cut's cross-section over its
    /// width, integrated along the lines.
    pub fn area_change(&self, sec: &Section) -> f64 {
        let excess = |depth: f64| {
            let n = 256;
            let w = self.width;
            (0..n)
                .map(|i| {
                    let x = -0.5 * w + w * (i as f64 + 0.5) / n as f64;
                    let slope = depth * PI / w * (2.0 * PI * x / w).sin();
                    ((1.0 + slope * slope).sqrt() - 1.0) * w / n as f64
                })
                .sum::<f64>()
        };
        self.along_lines(sec, |len, taper| len * excess(self.depth * taper))
    }
}

/// Cut radial lines into the upper-face vertices of `rm`.
pub fn apply_radial_lines(rm: &mut RingMesh, sec: &Section, lines: &RadialLines) {
    for v in 0..rm.vsec.len() {
        let k = rm.vsec[v];
        if k == u32::MAX {
            continue;
        }
        let k = k as usize;
        if sec.parts[k] != Part::Upper {
            continue;
        }
        let d = lines.depth_at(sec.pts[k].x, rm.vtheta[v]);
        if d > 0.0 {
            let n = normal3(sec.normals[k], rm.vtheta[v]);
            rm.mesh.positions[v] -= n * d;
        }
    }
}

/// Where a handle joins the wall: a rectangle of ring quads.
#[derive(Debug, Clone, Copy)]
pub struct Patch {
    /// Centre ring and half extent in rings (rings `centre − m ..= centre + m`).
    pub centre: usize,
    pub m: usize,
    /// Centre segment and half extent in segments.
    pub j_centre: i64,
    pub q: i64,
}

impl Patch {
    /// True when the quad of strip `i` (rings `i`, `i + 1`) at segment `j` is inside.
    pub fn contains(&self, i: usize, j: usize, n: usize) -> bool {
        if i + self.m < self.centre || i >= self.centre + self.m {
            return false;
        }
        let d = (j as i64 - (self.j_centre - self.q)).rem_euclid(n as i64);
        d < 2 * self.q
    }
}

/// The plan of a handle: the two wall patches and the ring count of the handle zone.
#[derive(Debug, Clone, Copy)]
pub struct HandlePlan {
    pub upper: Patch,
    pub lower: Patch,
    pub count: usize,
}

/// Ring counts for a section: `2πr / h_ang`, at least 6, with one common count over the
/// handle zone so that the wall patches are rectangles of quads.
pub fn plan_rings(
    sec: &Section,
    handle: Option<&HandleSpec>,
) -> Result<(Vec<usize>, Option<HandlePlan>), SynthError> {
    let mut counts: Vec<usize> = sec
        .pts
        .iter()
        .zip(&sec.h_ang)
        .map(|(p, h)| ((TAU * p.x / h).round() as usize).max(6))
        .collect();
    let Some(h) = handle else {
        return Ok((counts, None));
    };
    let bad = |m: &str| SynthError::InvalidSpec(format!("handle: {m}"));
    if h.thickness_mm <= 0.0 || h.width_mm <= 0.0 || h.projection_mm <= 0.0 {
        return Err(bad("thickness, width and projection must be positive"));
    }
    let nearest = |z: f64| {
        (0..sec.pts.len())
            .filter(|&k| sec.parts[k] == Part::OuterWall)
            .min_by(|&a, &b| {
                (sec.pts[a].y - z)
                    .abs()
                    .total_cmp(&(sec.pts[b].y - z).abs())
            })
    };
    let (Some(ku), Some(kl)) = (nearest(h.z_upper_mm), nearest(h.z_lower_mm)) else {
        return Err(bad("no outer wall at the attachment heights"));
    };
    let last = sec.pts.len() - 1;
    if ku <= kl || kl == 0 || ku >= last {
        return Err(bad(
            "the upper attachment must be above the lower one, both on the wall",
        ));
    }
    let spacing = (sec.pts[ku + 1] - sec.pts[ku - 1]).length() * 0.5;
    let m = ((0.5 * h.thickness_mm / spacing.max(1e-6)).round() as usize).max(1);
    let lo = kl.saturating_sub(m + 2);
    let hi = (ku + m + 2).min(last);
    if kl < m + 2 || ku + m + 2 > last || (lo..=hi).any(|k| sec.parts[k] != Part::OuterWall) {
        return Err(bad("the attachments are too close to the base or the lip"));
    }
    if ku - kl <= 2 * m + 1 {
        return Err(bad("the two attachments overlap"));
    }
    let count = counts[lo..=hi].iter().copied().max().unwrap_or(6);
    for c in &mut counts[lo..=hi] {
        *c = count;
    }
    let r = 0.5 * (sec.pts[ku].x + sec.pts[kl].x);
    let arc = TAU * r / count as f64;
    let q = ((0.5 * h.width_mm / arc).round() as i64).max(1);
    let j_centre = ((h.angle_deg.to_radians().rem_euclid(TAU) / TAU) * count as f64).round() as i64
        % count as i64;
    Ok((
        counts,
        Some(HandlePlan {
            upper: Patch {
                centre: ku,
                m,
                j_centre,
                q,
            },
            lower: Patch {
                centre: kl,
                m,
                j_centre,
                q,
            },
            count,
        }),
    ))
}

/// What the truth records of a built handle.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct HandleBuilt {
    /// Length of the centre line between the two wall points (mm).
    pub centre_line_length_mm: f64,
    /// Volume added by the handle (mm³), from its noise-free surface closed by the wall
    /// patches it replaced (divergence theorem on the exact tube geometry).
    pub volume_mm3: f64,
    /// Area of the tube surface minus the wall patches it replaced (mm²).
    pub area_change_mm2: f64,
    /// Height of the attachment centres on the wall.
    pub z_upper_mm: f64,
    pub z_lower_mm: f64,
}

fn cubic_bezier(b: [DVec3; 4], t: f64) -> DVec3 {
    let u = 1.0 - t;
    b[0] * (u * u * u) + b[1] * (3.0 * u * u * t) + b[2] * (3.0 * u * t * t) + b[3] * (t * t * t)
}

fn tri_volume(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    a.dot(b.cross(c)) / 6.0
}

fn tri_area(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    0.5 * (b - a).cross(c - a).length()
}

/// The boundary loop of a patch (mesh vertex indices), counter-clockwise about the outward
/// wall normal.
fn patch_loop(rm: &RingMesh, p: &Patch) -> Vec<u32> {
    let (k_lo, k_hi) = (p.centre - p.m, p.centre + p.m);
    let (j_lo, j_hi) = (p.j_centre - p.q, p.j_centre + p.q);
    let mut l = Vec::new();
    // Right side (j_hi) going up, top (k_hi) going back, left (j_lo) down, bottom forward.
    for k in k_lo..k_hi {
        l.push(rm.vertex(k, j_hi));
    }
    let mut j = j_hi;
    while j > j_lo {
        l.push(rm.vertex(k_hi, j));
        j -= 1;
    }
    let mut k = k_hi;
    while k > k_lo {
        l.push(rm.vertex(k, j_lo));
        k -= 1;
    }
    let mut j = j_lo;
    while j < j_hi {
        l.push(rm.vertex(k_lo, j));
        j += 1;
    }
    l
}

/// Build the handle tube and append it to `rm` (whose wall already lacks the patches).
pub fn build_handle(
    rm: &mut RingMesh,
    sec: &Section,
    plan: &HandlePlan,
    spec: &HandleSpec,
    edge_mm: f64,
) -> Result<HandleBuilt, SynthError> {
    let n = plan.count;
    let theta = TAU * plan.upper.j_centre as f64 / n as f64;
    let (su, cu) = theta.sin_cos();
    let e_theta = DVec3::new(-su, cu, 0.0);
    let wall_point = |k: usize| {
        let p = sec.pts[k];
        DVec3::new(p.x * cu, p.x * su, p.y)
    };
    let c0 = wall_point(plan.upper.centre);
    let c1 = wall_point(plan.lower.centre);
    let n0 = normal3(sec.normals[plan.upper.centre], theta);
    let n1 = normal3(sec.normals[plan.lower.centre], theta);
    let bez = [
        c0,
        c0 + n0 * spec.projection_mm,
        c1 + n1 * spec.projection_mm,
        c1,
    ];
    // Arc-length table of the centre line.
    let samples = 4000;
    let mut pts: Vec<DVec3> = Vec::with_capacity(samples + 1);
    let mut cum: Vec<f64> = Vec::with_capacity(samples + 1);
    for i in 0..=samples {
        let p = cubic_bezier(bez, i as f64 / samples as f64);
        let l = if i == 0 {
            0.0
        } else {
            cum[i - 1] + (p - pts[i - 1]).length()
        };
        pts.push(p);
        cum.push(l);
    }
    let length = cum[samples];
    let at = |s: f64| -> (DVec3, DVec3) {
        let k = cum.partition_point(|&x| x < s).clamp(1, samples);
        let span = cum[k] - cum[k - 1];
        let t = if span > 0.0 {
            ((s - cum[k - 1]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = pts[k - 1] + (pts[k] - pts[k - 1]) * t;
        let tangent = (pts[k] - pts[k - 1]).normalize_or_zero();
        (p, tangent)
    };
    let (a_e, b_e) = (0.5 * spec.thickness_mm, 0.5 * spec.width_mm);
    let blend = (2.0 * a_e + 2.0).min(0.3 * length);
    if length < 4.0 * a_e {
        return Err(SynthError::InvalidSpec(
            "handle: the loop is too short for its thickness".into(),
        ));
    }

    // Loops in the (U, V) frames of the two ends, counter-clockwise about the path tangent,
    // starting at the (+U, +V) corner.
    let frame = |t: DVec3| {
        let u = e_theta.cross(t).normalize_or_zero();
        (u, e_theta)
    };
    let prepare = |mut l: Vec<u32>, origin: DVec3, t: DVec3, positions: &[DVec3]| {
        let (u, v) = frame(t);
        let uv: Vec<DVec2> = l
            .iter()
            .map(|&i| {
                let d = positions[i as usize] - origin;
                DVec2::new(d.dot(u), d.dot(v))
            })
            .collect();
        let area = super::geom2::signed_area(&uv);
        let mut uv = uv;
        if area < 0.0 {
            l.reverse();
            uv.reverse();
        }
        let ru = uv.iter().map(|p| p.x.abs()).fold(0.0, f64::max).max(1e-9);
        let rv = uv.iter().map(|p| p.y.abs()).fold(0.0, f64::max).max(1e-9);
        let start = (0..uv.len())
            .max_by(|&a, &b| {
                (uv[a].x / ru + uv[a].y / rv).total_cmp(&(uv[b].x / ru + uv[b].y / rv))
            })
            .unwrap_or(0);
        l.rotate_left(start);
        uv.rotate_left(start);
        let mut psi: Vec<f64> = uv.iter().map(|p| (p.y / rv).atan2(p.x / ru)).collect();
        for i in 1..psi.len() {
            while psi[i] < psi[i - 1] {
                psi[i] += TAU;
            }
        }
        (l, psi)
    };
    let (_, t_start) = at(0.0);
    let (_, t_end) = at(length);
    let (loop_u, psi_u) = prepare(patch_loop(rm, &plan.upper), c0, t_start, &rm.mesh.positions);
    let (loop_l, psi_l) = prepare(patch_loop(rm, &plan.lower), c1, t_end, &rm.mesh.positions);
    if loop_u.len() != loop_l.len() {
        return Err(SynthError::InvalidSpec(
            "handle: the two wall patches differ".into(),
        ));
    }
    let mloop = loop_u.len();
    let stations = ((length / edge_mm.min(1.0)).ceil() as usize).max(8);
    let mut rings: Vec<Vec<u32>> = vec![loop_u.clone()];
    let base = rm.mesh.positions.len() as u32;
    let mut new_pos: Vec<DVec3> = Vec::new();
    for i in 1..stations {
        let sigma = length * i as f64 / stations as f64;
        let (c, t) = at(sigma);
        let (u, v) = frame(t);
        let w_s = smoothstep(sigma / blend);
        let w_e = smoothstep((length - sigma) / blend);
        let f = sigma / length;
        let mut ring = Vec::with_capacity(mloop);
        for m in 0..mloop {
            let psi = psi_u[m] + (psi_l[m] - psi_u[m]) * f;
            let e = c + u * (a_e * psi.cos()) + v * (b_e * psi.sin());
            let s_ext = rm.mesh.positions[loop_u[m] as usize] + (c - c0);
            let e_ext = rm.mesh.positions[loop_l[m] as usize] + (c - c1);
            let p = e + (s_ext - e) * (1.0 - w_s) + (e_ext - e) * (1.0 - w_e);
            ring.push(base + new_pos.len() as u32);
            new_pos.push(p);
        }
        rings.push(ring);
    }
    rings.push(loop_l.clone());

    let mut tube: Vec<[u32; 3]> = Vec::new();
    for w in rings.windows(2) {
        let (ra, rb) = (&w[0], &w[1]);
        for m in 0..mloop {
            let m1 = (m + 1) % mloop;
            tube.push([ra[m], ra[m1], rb[m]]);
            tube.push([ra[m1], rb[m1], rb[m]]);
        }
    }
    rm.mesh.positions.extend_from_slice(&new_pos);
    rm.vsec.extend(std::iter::repeat_n(u32::MAX, new_pos.len()));
    rm.vtheta.extend(std::iter::repeat_n(theta, new_pos.len()));

    // Volume and area of the handle: tube faces plus the replaced patches, reversed.
    let pos = &rm.mesh.positions;
    let mut vol = 0.0;
    let mut area = 0.0;
    for t in &tube {
        let (a, b, c) = (pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]);
        vol += tri_volume(a, b, c);
        area += tri_area(a, b, c);
    }
    for p in [&plan.upper, &plan.lower] {
        for i in p.centre - p.m..p.centre + p.m {
            for j in p.j_centre - p.q..p.j_centre + p.q {
                let a = pos[rm.vertex(i, j) as usize];
                let b = pos[rm.vertex(i, j + 1) as usize];
                let c = pos[rm.vertex(i + 1, j + 1) as usize];
                let d = pos[rm.vertex(i + 1, j) as usize];
                vol -= tri_volume(a, b, d) + tri_volume(b, c, d);
                area -= tri_area(a, b, d) + tri_area(b, c, d);
            }
        }
    }
    rm.mesh.triangles.extend_from_slice(&tube);
    Ok(HandleBuilt {
        centre_line_length_mm: length,
        volume_mm3: vol,
        area_change_mm2: area,
        z_upper_mm: c0.z,
        z_lower_mm: c1.z,
    })
}
