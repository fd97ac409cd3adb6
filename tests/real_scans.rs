//! Orientation on real scans in `../shared/data`: three scanned vessels (Google Scanned
//! Objects) and two sherds of one pot (AAFR point clouds with the true relative pose). Run with
//! `--nocapture` to see the measured figures.
//!
//! Measured (cargo test --test real_scans -- --nocapture, test profile):
//! - red_bowl: axis 0.94° from +Z, standing surface 0.24° off ⟂ the axis, residual 1.38°,
//!   bootstrap 90 % bound 0.27°; plate: 1.28°, 0.29°, 0.50°, 0.07°; ramekin: 0.71°, 0.14°,
//!   1.23°, 0.27°. The files' +Z is not exactly the axis: a plane fitted to each file's lowest
//!   millimetre is itself tilted 0.4–0.8° from the XY plane, towards the same side as the
//!   fitted axis, so about half of the angle to +Z is the objects' pose in the file.
//! - AAFR pot, two sherds (about 100 mm, 50 000 points each, fracture faces included):
//!   the axes fitted independently agree within 2.24° and 3.75 mm (distance between the
//!   lines at the pair's centroid); bootstrap bounds 0.88° and 2.54°; residuals 2.3° and 3.2°.
//!   Outer radii at common heights, each on its own axis, differ by 3.8 mm at the centroid
//!   height and by 5.5 % in the median over 35 common heights (consistent with the 3.7 mm
//!   offset of the lines). The up directions (both from the widening cue, point clouds have
//!   no wall-thickness cue) disagree: the sign of the axis of such sherds is not reliable.

mod common;
use common::shared_data;

use std::path::Path;

use glam::{DMat3, DVec3};
use sherd::mesh::io::{self, LoadOptions};
use sherd::mesh::{Mesh, Units};
use sherd::vessel::axis::OrientFlag;
use sherd::vessel::base::{BaseKind, OrientParams, Orientation, orient};

/// A scan in metres, converted to millimetres by the loader.
fn load_metres(path: &Path) -> Mesh {
    io::load(
        path,
        &LoadOptions {
            units: Some(Units::M),
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    .mesh
}

#[test]
fn scanned_vessels_axis_along_z() {
    let Some(data) = shared_data() else { return };
    for name in [
        "red_bowl.obj",
        "plate.obj",
        "glazed_rim_porcelain_ramekin.obj",
    ] {
        let mesh = load_metres(&data.join("vessels_gso").join(name));
        let t0 = std::time::Instant::now();
        let o = orient(&mesh, &OrientParams::default()).expect("orient");
        let secs = t0.elapsed().as_secs_f64();
        let angle = o
            .axis
            .direction
            .dot(DVec3::Z)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        eprintln!(
            "{name} ({} triangles, {secs:.2} s): axis {angle:.3}° from +Z, up {:?}, residual \
             {:.2}°, confidence {:.3}° {:.3} mm, coverage {}°, base {:?} tilt {:.3}° rms {:.3} \
             mm, height {:.2} mm, flags {:?}",
            mesh.triangles.len(),
            o.up_cue,
            o.axis.residual_deg,
            o.axis.confidence_deg,
            o.axis.offset_confidence_mm,
            o.axis.coverage_deg,
            o.base_kind,
            o.base_tilt_deg,
            o.base_rms_mm,
            o.height_mm,
            o.flags
        );
        // up is +Z (towards the mouth): the angle to +Z, not to ±Z
        assert!(angle < 2.0, "{name}: axis {angle}° from +Z");
        assert!(o.axis.coverage_deg >= 350.0, "{name}: complete");
        // a complete vessel, even the shallow plate: no degenerate-shape flags
        for f in [
            OrientFlag::NotAVessel,
            OrientFlag::NearFlat,
            OrientFlag::NearSpherical,
            OrientFlag::TooSmall,
        ] {
            assert!(!o.flags.contains(&f), "{name}: flag {f:?}");
        }
        // it stands on a flat base or foot nearly ⟂ the fitted axis, the file's z = 0
        // (the table) within the axis tilt times the base radius
        assert!(
            matches!(o.base_kind, BaseKind::Flat | BaseKind::RingFoot),
            "{name}: {:?}",
            o.base_kind
        );
        assert!(o.base_tilt_deg < 0.5, "{name}: tilt {}", o.base_tilt_deg);
        assert!(
            o.base_point.z.abs() < 2.0,
            "{name}: base at z {}",
            o.base_point.z
        );
    }
}

/// The true relative pose of the AAFR pair: `p2 = r · p1 + t` (file units, metres) maps sherd
/// 1 onto sherd 2 (checked: after it, 5 % of sherd 1's points lie within 0.9 mm of sherd 2,
/// the fracture contact; the inverse direction or the file's `gt_*` fields give 3 mm).
fn aafr_pose(dir: &Path) -> (DMat3, DVec3) {
    let text = std::fs::read_to_string(dir.join("Pot_solution.json")).expect("solution");
    let sol: serde_json::Value = serde_json::from_str(&text).expect("json");
    let num = |v: &serde_json::Value| v.as_f64().expect("number");
    let g = |i: usize, j: usize| num(&sol["r"][i][j]);
    let r = DMat3::from_cols(
        DVec3::new(g(0, 0), g(1, 0), g(2, 0)),
        DVec3::new(g(0, 1), g(1, 1), g(2, 1)),
        DVec3::new(g(0, 2), g(1, 2), g(2, 2)),
    );
    let t = DVec3::new(num(&sol["t"][0]), num(&sol["t"][1]), num(&sol["t"][2]));
    (r, t * 1000.0)
}

/// Outer radius (95th percentile of r) per 2 mm height bin along the axis `(a, c)`, heights
/// from the foot of `origin`: `(bin, radius, count)`.
fn outer_radius(pts: &[DVec3], a: DVec3, c: DVec3, origin: DVec3) -> Vec<(i64, f64, usize)> {
    let z0 = a + c * (origin - a).dot(c);
    let mut rows: Vec<(i64, f64)> = pts
        .iter()
        .map(|p| {
            let d = *p - z0;
            let h = d.dot(c);
            ((h / 2.0).floor() as i64, (d - c * h).length())
        })
        .collect();
    rows.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    let mut out = Vec::new();
    let mut i = 0;
    while i < rows.len() {
        let mut j = i;
        while j < rows.len() && rows[j].0 == rows[i].0 {
            j += 1;
        }
        let n = j - i;
        out.push((rows[i].0, rows[i + n * 95 / 100].1, n));
        i = j;
    }
    out
}

fn describe(name: &str, o: &Orientation) {
    eprintln!(
        "{name}: residual {:.2}°, confidence {:.2}° {:.2} mm, coverage {}°, inliers {:.3}, up \
         {:?}, flags {:?}",
        o.axis.residual_deg,
        o.axis.confidence_deg,
        o.axis.offset_confidence_mm,
        o.axis.coverage_deg,
        o.axis.inlier_fraction,
        o.up_cue,
        o.flags
    );
}

#[test]
fn two_sherds_of_one_pot_share_the_axis() {
    let Some(data) = shared_data() else { return };
    let dir = data.join("sherds_pointclouds_aafr");
    let s1 = load_metres(&dir.join("Pot_obj1.ply"));
    let s2 = load_metres(&dir.join("Pot_obj2.ply"));
    assert!(s1.is_point_cloud() && s1.normals.is_some());
    let (r, t) = aafr_pose(&dir);
    let o1 = orient(&s1, &OrientParams::default()).expect("orient 1");
    let o2 = orient(&s2, &OrientParams::default()).expect("orient 2");
    describe("sherd 1", &o1);
    describe("sherd 2", &o2);
    for o in [&o1, &o2] {
        assert!(!o.flags.contains(&OrientFlag::NotAVessel), "{:?}", o.flags);
        assert!(!o.flags.contains(&OrientFlag::TooSmall), "{:?}", o.flags);
    }
    // sherd 2's axis in sherd 1's frame: p1 = rᵀ (p2 − t)
    let rt = r.transpose();
    let (a1, c1) = (o1.axis.point, o1.axis.direction);
    let (a2, c2) = (rt * (o2.axis.point - t), rt * o2.axis.direction);
    let p2: Vec<DVec3> = s2.positions.iter().map(|p| rt * (*p - t)).collect();
    let centroid = (s1.positions.iter().sum::<DVec3>() + p2.iter().sum::<DVec3>())
        / (s1.positions.len() + p2.len()) as f64;
    let foot = |a: DVec3, c: DVec3| a + c * (centroid - a).dot(c);
    let angle = c1.dot(c2).abs().min(1.0).acos().to_degrees();
    let offset = foot(a1, c1).distance(foot(a2, c2));
    // outer radii at common heights (each sherd on its own axis, heights from the centroid)
    let r1 = outer_radius(&s1.positions, a1, c1, centroid);
    let r2 = outer_radius(&p2, a2, c2, centroid);
    let mut rel: Vec<f64> = Vec::new();
    let mut at_centroid = f64::NAN;
    for &(k, ra, na) in &r1 {
        if let Some(&(_, rb, nb)) = r2.iter().find(|x| x.0 == k)
            && na >= 200
            && nb >= 200
        {
            rel.push((ra - rb).abs() / ra.max(rb));
            if k == 0 {
                at_centroid = (ra - rb).abs();
            }
        }
    }
    rel.sort_by(|x, y| x.total_cmp(y));
    let median = rel.get(rel.len() / 2).copied().unwrap_or(f64::NAN);
    eprintln!(
        "axes agree within {angle:.3}° and {offset:.3} mm; outer radii at {} common heights: \
         median difference {:.2} %, {at_centroid:.2} mm at the centroid; up directions {}",
        rel.len(),
        100.0 * median,
        if o1.frame.axis.dot(rt * o2.frame.axis) > 0.0 {
            "agree"
        } else {
            "disagree"
        }
    );
    assert!(angle < 3.5, "angle {angle}");
    assert!(offset < 6.0, "offset {offset}");
    assert!(rel.len() >= 10, "common heights {}", rel.len());
    assert!(median < 0.08, "radius difference {median}");
}

/// Busts and a skull (../shared/data/artefacts/odedstein, read as millimetres after scaling
/// to a realistic size) are not vessels: principal axes and `not_a_vessel`, and they are not
/// called near spherical because their axis fit is poor.
#[test]
fn busts_and_skull_are_not_vessels() {
    let Some(data) = shared_data() else { return };
    for (name, size_mm) in [
        ("nefertiti-lowres.obj", 500.0),
        ("demosthenes-low-res.obj", 400.0),
        ("skull_low_resolution.obj", 200.0),
    ] {
        let mut mesh = io::load(
            &data.join("artefacts/odedstein").join(name),
            &LoadOptions {
                units: Some(Units::Mm),
            },
        )
        .expect("load")
        .mesh;
        let (lo, hi) = mesh.bbox().expect("bbox");
        mesh.scale(size_mm / (hi - lo).max_element());
        let o = orient(&mesh, &OrientParams::default()).expect("orient");
        eprintln!("{name}: flags {:?}", o.flags);
        assert!(o.flags.contains(&OrientFlag::NotAVessel), "{name}");
        assert!(!o.flags.contains(&OrientFlag::NearSpherical), "{name}");
    }
}
