//! Building complete synthetic finds: mesh + truth for vessels, sherds and spindle whorls.

use std::f64::consts::TAU;

use glam::{DMat3, DVec2, DVec3};

use super::decor::{self, Dot, RadialLines};
use super::geom2::{
    is_simple_polygon, revolved_area, revolved_volume, signed_area, swept_volume_variable_angle,
};
use super::realism::{self, HoleTruth};
use super::revolve::{revolve, sweep_piece};
use super::rng::Rng;
use super::section::{self, Part, Section};
use super::spec::{Realism, SherdSpec, VesselSpec, WhorlSpec};
use super::truth::{self, Decoration, Pose, SherdTruth, Truth, pairs, round6};
use super::{SynthError, Synthetic};
use crate::mesh::Mesh;

/// Apply the realism steps in order: asymmetry, noise, holes (in the vessel frame), pose.
/// Returns the pose and the holes (centres mapped to scan coordinates).
fn finish(
    mesh: &mut Mesh,
    realism: &Realism,
    height: f64,
    seed: u64,
) -> (DMat3, DVec3, Vec<HoleTruth>) {
    realism::apply_asymmetry(mesh, &realism.asymmetry, height);
    realism::add_normal_noise(mesh, realism.noise_sigma_mm, seed);
    let mut holes =
        realism::punch_holes(mesh, realism.holes, realism.hole_radius_mm, seed, &|_| true);
    realism::compact(mesh);
    let (rot, t) = if realism.random_pose {
        realism::random_rigid_motion_within(seed, realism.max_offset_mm)
    } else {
        (DMat3::IDENTITY, DVec3::ZERO)
    };
    realism::apply_rigid_motion(mesh, rot, t);
    for h in &mut holes {
        let c = rot * DVec3::from_array(h.center_vessel_mm) + t;
        h.center_mm = c.to_array().map(round6);
        h.center_vessel_mm = h.center_vessel_mm.map(round6);
        h.radius_mm = round6(h.radius_mm);
    }
    (rot, t, holes)
}

/// Fill the pose-dependent and mesh-dependent fields of a truth record.
fn stamp(
    truth: &mut Truth,
    mesh: &Mesh,
    realism: &Realism,
    rot: DMat3,
    t: DVec3,
    holes: Vec<HoleTruth>,
) {
    truth.pose = Pose::new(rot, t);
    truth.axis_point_mm = t.to_array();
    truth.axis_direction = (rot * DVec3::Z).to_array();
    truth.noise_sigma_mm = realism.noise_sigma_mm;
    truth.asymmetry = realism.asymmetry;
    truth.watertight = holes.is_empty();
    truth.holes = holes;
    truth.triangle_count = mesh.triangles.len();
    truth.vertex_count = mesh.positions.len();
}

fn dot_decoration(band: &super::spec::DotBand, dots: &[Dot]) -> Decoration {
    Decoration::Dots {
        pattern: band.pattern,
        z_mm: band.z_mm,
        count: dots.len(),
        dot_radius_mm: band.dot_radius_mm,
        depth_mm: band.depth_mm,
        volume_mm3: round6(dots.iter().map(Dot::volume).sum()),
        centres_deg_mm: dots
            .iter()
            .map(|d| [round6(d.theta.to_degrees()), round6(d.z)])
            .collect(),
    }
}

/// A complete vessel with a real wall, closed and (without holes) watertight.
pub fn vessel(spec: &VesselSpec, seed: u64) -> Result<Synthetic, SynthError> {
    let res = &spec.resolution;
    let geo = section::build_vessel(spec, res)?;
    let metrics = truth::vessel_metrics(&geo, spec);
    let (counts, plan) = decor::plan_rings(&geo.section, spec.handle.as_ref())?;
    let skip = |i: usize, j: usize| {
        plan.is_some_and(|p| p.upper.contains(i, j, p.count) || p.lower.contains(i, j, p.count))
    };
    let mut rm = revolve(&geo.section.pts, &counts, false, &skip);

    let mut decorations = Vec::new();
    for (g, s) in spec.grooves.iter().zip(&geo.groove_s) {
        decorations.push(Decoration::Groove {
            z_mm: g.z_mm,
            s_outer_mm: round6(*s),
            width_mm: g.width_mm,
            depth_mm: g.depth_mm,
        });
    }
    let mut all_dots = Vec::new();
    for band in &spec.dots {
        let dots = decor::dot_centres(&geo, band)?;
        decorations.push(dot_decoration(band, &dots));
        all_dots.extend(dots);
    }
    decor::apply_dots(&mut rm, &geo.section, &all_dots);
    let dots_volume: f64 = all_dots.iter().map(Dot::volume).sum();
    let dots_area: f64 = all_dots.iter().map(Dot::area_change).sum();
    let mut handle_volume = 0.0;
    let mut handle_area = 0.0;
    if let (Some(h), Some(p)) = (&spec.handle, &plan) {
        let built = decor::build_handle(&mut rm, &geo.section, p, h, res.edge_mm)?;
        handle_volume = built.volume_mm3;
        handle_area = built.area_change_mm2;
        decorations.push(Decoration::Handle {
            angle_deg: round6((TAU * p.upper.j_centre as f64 / p.count as f64).to_degrees()),
            z_upper_mm: round6(built.z_upper_mm),
            z_lower_mm: round6(built.z_lower_mm),
            thickness_mm: h.thickness_mm,
            width_mm: h.width_mm,
            projection_mm: h.projection_mm,
            centre_line_length_mm: round6(built.centre_line_length_mm),
            volume_mm3: round6(built.volume_mm3),
            merged: true,
        });
    }
    let mut mesh = rm.mesh;
    realism::compact(&mut mesh);

    let mut t = Truth::from_vessel_metrics(&metrics, seed, res.edge_mm);
    t.volume_mm3 = round6(metrics.volume - dots_volume + handle_volume);
    t.decoration_volume_mm3 = round6(dots_volume);
    let outer_area = metrics.outer_area + handle_area + dots_area;
    t.surface_area_mm2 = Some(round6(outer_area + metrics.inner_area));
    t.outer_surface_area_mm2 = Some(round6(outer_area));
    t.decorations = decorations;
    t.section_mm = pairs(&geo.section.pts);
    let (rot, tr, holes) = finish(&mut mesh, &spec.realism, metrics.height, seed);
    stamp(&mut t, &mesh, &spec.realism, rot, tr, holes);
    Ok(Synthetic { mesh, truth: t })
}

/// A smooth random wave in [-1, 1] along z (sum of three sines), for wavy breaks.
fn break_wave(rng: &mut Rng) -> impl Fn(f64) -> f64 + use<> {
    let mut terms = [(0.0, 0.0, 0.0); 3];
    for (i, w) in [0.5, 0.3, 0.2].iter().enumerate() {
        let lambda = rng.range(12.0, 45.0);
        let phase = rng.range(0.0, TAU);
        terms[i] = (*w, TAU / lambda, phase);
    }
    move |z: f64| terms.iter().map(|(w, k, p)| w * (k * z + p).sin()).sum()
}

/// A section vertex with its attributes, for clipping.
#[derive(Debug, Clone, Copy)]
struct Sv {
    p: DVec2,
    part: Part,
    s_outer: f64,
    normal: DVec2,
    h_ang: f64,
    clip: u8,
}

fn lerp_sv(a: &Sv, b: &Sv, t: f64, clip: u8) -> Sv {
    let s_outer = if a.s_outer.is_nan() || b.s_outer.is_nan() {
        f64::NAN
    } else {
        a.s_outer + (b.s_outer - a.s_outer) * t
    };
    Sv {
        p: a.p + (b.p - a.p) * t,
        part: if a.part == b.part { a.part } else { b.part },
        s_outer,
        normal: (a.normal + (b.normal - a.normal) * t).normalize_or_zero(),
        h_ang: a.h_ang + (b.h_ang - a.h_ang) * t,
        clip,
    }
}

/// Clip a closed polygon of attributed vertices to `n · p <= c`.
fn clip_sv(poly: &[Sv], n: DVec2, c: f64, id: u8) -> Vec<Sv> {
    let m = poly.len();
    let mut out = Vec::with_capacity(m + 4);
    for i in 0..m {
        let a = &poly[i];
        let b = &poly[(i + 1) % m];
        let da = n.dot(a.p) - c;
        let db = n.dot(b.p) - c;
        if da <= 0.0 {
            out.push(*a);
        }
        if (da <= 0.0) != (db <= 0.0) {
            out.push(lerp_sv(a, b, da / (da - db), id));
        }
    }
    out.dedup_by(|b, a| (a.p - b.p).length() < 1e-9);
    while out.len() > 1 && (out[0].p - out[out.len() - 1].p).length() < 1e-9 {
        out.pop();
    }
    out
}

/// A sherd: a closed solid piece of a vessel's wall (see [`SherdSpec`]).
pub fn sherd(spec: &SherdSpec, seed: u64) -> Result<Synthetic, SynthError> {
    let res = &spec.resolution;
    if !(spec.width_deg > 0.0 && spec.width_deg < 360.0) || spec.z_max_mm <= spec.z_min_mm {
        return Err(SynthError::InvalidSpec(
            "sherd: need 0 < width < 360° and z_min < z_max".into(),
        ));
    }
    let geo = section::build_vessel(&spec.vessel, res)?;
    let metrics = truth::vessel_metrics(&geo, &spec.vessel);
    let sec = &geo.section;
    let mut poly: Vec<Sv> = (0..sec.pts.len())
        .map(|k| Sv {
            p: sec.pts[k],
            part: sec.parts[k],
            s_outer: sec.s_outer[k],
            normal: sec.normals[k],
            h_ang: sec.h_ang[k],
            clip: 0,
        })
        .collect();
    poly = clip_sv(&poly, DVec2::new(0.0, -1.0), -spec.z_min_mm, 1);
    poly = clip_sv(&poly, DVec2::new(0.0, 1.0), spec.z_max_mm, 2);
    poly = clip_sv(&poly, DVec2::new(-1.0, 0.0), -spec.r_min_mm.max(0.0), 3);
    // Subdivide the new break edges along the clip lines.
    let mut full: Vec<Sv> = Vec::with_capacity(poly.len() * 2);
    let m = poly.len();
    for i in 0..m {
        let a = poly[i];
        let b = poly[(i + 1) % m];
        full.push(a);
        if a.clip != 0 && a.clip == b.clip {
            let steps = (((b.p - a.p).length() / res.edge_mm).ceil() as usize).max(1);
            for k in 1..steps {
                let mut v = lerp_sv(&a, &b, k as f64 / steps as f64, a.clip);
                v.part = Part::Fracture;
                v.s_outer = f64::NAN;
                v.h_ang = res.edge_mm;
                full.push(v);
            }
        }
    }
    let pts: Vec<DVec2> = full.iter().map(|v| v.p).collect();
    if pts.len() < 3
        || !is_simple_polygon(&pts)
        || signed_area(&pts) <= 0.0
        || pts.iter().any(|p| p.x <= 1e-6)
    {
        return Err(SynthError::InvalidSpec(
            "sherd: the clipped wall section is empty, touches the axis or is not simple".into(),
        ));
    }
    let piece = Section {
        pts: pts.clone(),
        parts: full.iter().map(|v| v.part).collect(),
        s_outer: full.iter().map(|v| v.s_outer).collect(),
        normals: full.iter().map(|v| v.normal).collect(),
        h_ang: full.iter().map(|v| v.h_ang).collect(),
        closed: true,
    };

    // Wavy radial breaks.
    let mut rng = Rng::stream(seed, 0x0062_726b);
    let wa = break_wave(&mut rng);
    let wb = break_wave(&mut rng);
    let amp = spec.break_amplitude_deg.to_radians();
    let t0 = spec.theta_start_deg.to_radians();
    let t1 = t0 + spec.width_deg.to_radians();
    let theta_a = |z: f64| t0 + amp * wa(z);
    let theta_b = |z: f64| t1 + amp * wb(z);
    let counts: Vec<usize> = (0..pts.len())
        .map(|k| {
            let arc = pts[k].x * (theta_b(pts[k].y) - theta_a(pts[k].y));
            ((arc / piece.h_ang[k]).ceil() as usize).max(1)
        })
        .collect();
    let mut rm = sweep_piece(&pts, &counts, &theta_a, &theta_b, res.edge_mm);

    // Decoration of the parent that falls on the piece.
    let mut decorations = Vec::new();
    let zr = pts
        .iter()
        .fold([f64::INFINITY, f64::NEG_INFINITY], |acc, p| {
            [acc[0].min(p.y), acc[1].max(p.y)]
        });
    for (g, s) in spec.vessel.grooves.iter().zip(&geo.groove_s) {
        if g.z_mm > zr[0] && g.z_mm < zr[1] {
            decorations.push(Decoration::Groove {
                z_mm: g.z_mm,
                s_outer_mm: round6(*s),
                width_mm: g.width_mm,
                depth_mm: g.depth_mm,
            });
        }
    }
    let so_range = piece
        .s_outer
        .iter()
        .filter(|s| !s.is_nan())
        .fold([f64::INFINITY, f64::NEG_INFINITY], |acc, s| {
            [acc[0].min(*s), acc[1].max(*s)]
        });
    let mut kept = Vec::new();
    for band in &spec.vessel.dots {
        let dots = decor::dot_centres(&geo, band)?;
        decor::apply_dots(&mut rm, &piece, &dots);
        let inside: Vec<Dot> = dots
            .into_iter()
            .filter(|d| {
                let rel = (d.theta - theta_a(d.z)).rem_euclid(TAU);
                let width = theta_b(d.z) - theta_a(d.z);
                rel > 0.0 && rel < width && d.s_outer > so_range[0] && d.s_outer < so_range[1]
            })
            .collect();
        if !inside.is_empty() {
            decorations.push(dot_decoration(band, &inside));
            kept.extend(inside);
        }
    }
    let dots_volume: f64 = kept.iter().map(Dot::volume).sum();
    let mut mesh = rm.mesh;

    let volume = swept_volume_variable_angle(&pts, |z| theta_b(z) - theta_a(z)) - dots_volume;
    let h = metrics.height;
    let has_rim = spec.z_max_mm >= h;
    let z_ref = if has_rim { h } else { 0.5 * (zr[0] + zr[1]) };
    let angle = (theta_b(z_ref) - theta_a(z_ref)).to_degrees();
    let mut t = Truth::from_vessel_metrics(&metrics, seed, res.edge_mm);
    t.kind = "sherd".into();
    t.volume_mm3 = round6(volume);
    t.decoration_volume_mm3 = round6(dots_volume);
    t.capacity_ml = None;
    t.surface_area_mm2 = None;
    t.outer_surface_area_mm2 = None;
    t.inner_surface_area_mm2 = None;
    t.rim_fraction = Some(if has_rim { angle / 360.0 } else { 0.0 });
    t.sherd = Some(SherdTruth {
        theta_start_deg: spec.theta_start_deg,
        theta_end_deg: spec.theta_start_deg + spec.width_deg,
        break_amplitude_deg: spec.break_amplitude_deg,
        z_min_mm: spec.z_min_mm,
        z_max_mm: spec.z_max_mm,
        r_min_mm: spec.r_min_mm,
        has_rim,
        preserved_angle_deg: round6(angle),
        preserved_z_range_mm: [round6(zr[0]), round6(zr[1])],
        preserved_section_mm: pairs(&pts),
    });
    t.decorations = decorations;
    t.section_mm = pairs(&geo.section.pts);
    let (rot, tr, holes) = finish(&mut mesh, &spec.realism, h, seed);
    stamp(&mut t, &mesh, &spec.realism, rot, tr, holes);
    Ok(Synthetic { mesh, truth: t })
}

/// A biconical spindle whorl with a central hole and incised radial lines.
pub fn spindle_whorl(spec: &WhorlSpec, seed: u64) -> Result<Synthetic, SynthError> {
    let geo = section::build_whorl(spec)?;
    let sec = &geo.section;
    let counts: Vec<usize> = sec
        .pts
        .iter()
        .zip(&sec.h_ang)
        .map(|(p, h)| ((TAU * p.x / h).round() as usize).max(6))
        .collect();
    let mut rm = revolve(&sec.pts, &counts, true, &|_, _| false);
    let lines = RadialLines {
        count: spec.radial_lines,
        start: 0.0,
        width: spec.line_width_mm,
        depth: spec.line_depth_mm,
        r_min: geo.line_r[0],
        r_max: geo.line_r[1],
    };
    decor::apply_radial_lines(&mut rm, sec, &lines);
    let lines_volume = lines.volume(sec);
    let mut mesh = rm.mesh;

    let mut closed = sec.pts.clone();
    closed.push(sec.pts[0]);
    let area = revolved_area(&closed);
    let hole_idx: Vec<usize> = (0..sec.pts.len())
        .filter(|&k| sec.parts[k] == Part::Hole)
        .collect();
    // The section starts on the hole wall's lower end: the exterior runs from the first
    // non-hole vertex to the last one, the hole wall from the top back down.
    let outer: Vec<DVec2> = (0..sec.pts.len())
        .filter(|&k| sec.parts[k] != Part::Hole)
        .map(|k| sec.pts[k])
        .collect();
    let mut hole: Vec<DVec2> = hole_idx.iter().skip(1).map(|&k| sec.pts[k]).collect();
    if let Some(&first) = hole_idx.first() {
        hole.push(sec.pts[first]);
    }
    let mut decorations = Vec::new();
    if let Some((rg, _)) = geo.groove {
        decorations.push(Decoration::Groove {
            z_mm: round6(
                outer
                    .iter()
                    .filter(|p| p.y > geo.z_max_radius)
                    .min_by(|a, b| (a.x - rg).abs().total_cmp(&(b.x - rg).abs()))
                    .map_or(0.0, |p| p.y),
            ),
            s_outer_mm: 0.0,
            width_mm: 3.0 * spec.line_width_mm,
            depth_mm: spec.line_depth_mm,
        });
    }
    if spec.radial_lines > 0 {
        decorations.push(Decoration::RadialLines {
            count: spec.radial_lines,
            start_deg: 0.0,
            width_mm: spec.line_width_mm,
            depth_mm: spec.line_depth_mm,
            r_min_mm: round6(lines.r_min),
            r_max_mm: round6(lines.r_max),
            volume_mm3: round6(lines_volume),
        });
    }
    let mut t = Truth {
        schema: truth::TRUTH_SCHEMA.into(),
        inventory_no: None,
        object_type: None,
        scan_file: None,
        kind: "spindle_whorl".into(),
        seed,
        units: "mm".into(),
        frame: truth::FRAME.into(),
        axis_point_mm: [0.0; 3],
        axis_direction: [0.0, 0.0, 1.0],
        pose: Pose::new(DMat3::IDENTITY, DVec3::ZERO),
        height_mm: round6(geo.height),
        max_diameter_mm: round6(2.0 * geo.max_radius),
        max_diameter_z_mm: round6(geo.z_max_radius),
        max_diameter_at_corner: false,
        rim_diameter_mm: None,
        rim_inner_diameter_mm: None,
        lip_shape: None,
        neck_diameter_mm: None,
        neck_z_mm: None,
        base_type: None,
        base_diameter_mm: None,
        base_inner_diameter_mm: None,
        base_curvature_radius_mm: None,
        base_thickness_mm: None,
        hole_diameter_mm: Some(round6(2.0 * geo.hole_radius)),
        wall_thickness_samples: Vec::new(),
        wall_thickness_rim_minus_10mm_mm: None,
        wall_thickness_at_max_diameter_mm: None,
        volume_mm3: round6(revolved_volume(&sec.pts) - lines_volume),
        decoration_volume_mm3: round6(lines_volume),
        capacity_ml: None,
        surface_area_mm2: Some(round6(area + lines.area_change(sec))),
        outer_surface_area_mm2: None,
        inner_surface_area_mm2: None,
        rim_fraction: None,
        sherd: None,
        noise_sigma_mm: 0.0,
        asymmetry: Default::default(),
        holes: Vec::new(),
        decorations,
        triangle_count: 0,
        vertex_count: 0,
        watertight: true,
        edge_mm: spec.resolution.edge_mm,
        outer_profile_mm: pairs(&outer),
        inner_profile_mm: pairs(&hole),
        section_mm: pairs(&sec.pts),
    };
    let (rot, tr, holes) = finish(&mut mesh, &spec.realism, geo.height, seed);
    stamp(&mut t, &mesh, &spec.realism, rot, tr, holes);
    Ok(Synthetic { mesh, truth: t })
}
