//! Axis, up direction and base plane against synthetic truth (`sherd::synth`) under random
//! rigid motions, and on the sample archive. Run with `--nocapture` to see every error.

use glam::DVec3;
use sherd::mesh::Mesh;
use sherd::synth::{self, Realism, SherdSpec, Synthetic, VesselSpec};
use sherd::vessel::axis::{AxisParams, OrientError, OrientFlag, fit_axis};
use sherd::vessel::base::{OrientParams, orient};

/// Angle (degrees) between the fitted and true axis lines, and the distance (mm) of the true
/// axis point at height `z_mid` (vessel frame) from the fitted line.
fn axis_error(point: DVec3, dir: DVec3, truth: &synth::Truth, z_mid: f64) -> (f64, f64) {
    let td = DVec3::from_array(truth.axis_direction);
    let tp = DVec3::from_array(truth.axis_point_mm) + td * z_mid;
    let ang = dir.dot(td).abs().min(1.0).acos().to_degrees();
    let d = tp - point;
    let off = (d - dir * d.dot(dir)).length();
    (ang, off)
}

fn realism(sigma: f64) -> Realism {
    Realism {
        noise_sigma_mm: sigma,
        random_pose: true,
        max_offset_mm: 60.0,
        ..Realism::none()
    }
}

fn vessel(spec: VesselSpec, sigma: f64, seed: u64) -> Synthetic {
    let spec = VesselSpec {
        realism: realism(sigma),
        ..spec
    };
    synth::vessel(&spec, seed).expect("synthetic vessel")
}

fn sherd(width_deg: f64, height_mm: f64, sigma: f64, seed: u64) -> Synthetic {
    let parent = VesselSpec::test_pot();
    let z_mid = 60.0;
    let spec = SherdSpec {
        vessel: parent,
        theta_start_deg: 17.0 * seed as f64,
        width_deg,
        z_min_mm: z_mid - height_mm / 2.0,
        z_max_mm: z_mid + height_mm / 2.0,
        r_min_mm: 0.0,
        break_amplitude_deg: 2.0,
        resolution: Default::default(),
        realism: realism(sigma),
    };
    synth::sherd(&spec, seed).expect("synthetic sherd")
}

/// Orient a complete vessel; returns (angle°, offset mm, up right, base error mm).
fn check_vessel(s: &Synthetic) -> (f64, f64, bool, f64) {
    let o = orient(&s.mesh, &OrientParams::default()).expect("orient");
    let (ang, off) = axis_error(
        o.axis.point,
        o.axis.direction,
        &s.truth,
        s.truth.height_mm / 2.0,
    );
    let td = DVec3::from_array(s.truth.axis_direction);
    let up_ok = o.frame.axis.dot(td) > 0.0;
    let base = (o.base_point - DVec3::from_array(s.truth.axis_point_mm)).length();
    (ang, off, up_ok, base)
}

#[test]
fn complete_vessels_low_noise() {
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for (k, spec) in [VesselSpec::test_pot(), VesselSpec::test_bowl()]
        .into_iter()
        .enumerate()
    {
        for seed in [11u64, 12] {
            let s = vessel(spec.clone(), 0.02, seed + 10 * k as u64);
            let (ang, off, up, base) = check_vessel(&s);
            eprintln!(
                "vessel {k} seed {seed} σ=0.02: angle {ang:.5}° offset {off:.4} mm up {up} base {base:.4} mm"
            );
            assert!(up, "up direction wrong");
            worst = (worst.0.max(ang), worst.1.max(off), worst.2.max(base));
        }
    }
    eprintln!(
        "worst σ=0.02: angle {:.5}° offset {:.4} mm base point {:.4} mm",
        worst.0, worst.1, worst.2
    );
    assert!(worst.0 < 0.01, "angle {}", worst.0);
    assert!(worst.1 < 0.02, "offset {}", worst.1);
}

#[test]
fn complete_vessels_high_noise() {
    let mut worst = 0.0f64;
    for (k, spec) in [VesselSpec::test_pot(), VesselSpec::test_bowl()]
        .into_iter()
        .enumerate()
    {
        for seed in [21u64, 22] {
            let s = vessel(spec.clone(), 0.1, seed + 10 * k as u64);
            let (ang, off, up, base) = check_vessel(&s);
            eprintln!(
                "vessel {k} seed {seed} σ=0.1: angle {ang:.5}° offset {off:.4} mm up {up} base {base:.4} mm"
            );
            assert!(up, "up direction wrong");
            worst = worst.max(ang);
        }
    }
    eprintln!("worst σ=0.1: angle {worst:.5}°");
    assert!(worst < 0.05, "angle {worst}");
}

fn sherd_cell(width: f64, height: f64, sigma: f64, seeds: &[u64], limit_deg: f64) {
    let mut worst = 0.0f64;
    for &seed in seeds {
        let s = sherd(width, height, sigma, seed);
        let o = orient(&s.mesh, &OrientParams::default()).expect("orient");
        let fit = &o.axis;
        let (ang, off) = axis_error(fit.point, fit.direction, &s.truth, 60.0);
        let up = o.frame.axis.dot(DVec3::from_array(s.truth.axis_direction)) > 0.0;
        eprintln!(
            "sherd {width}°×{height} mm σ={sigma} seed {seed}: angle {ang:.4}° offset {off:.3} mm \
             up {up} (confidence {:.3}°, {:.3} mm; flags {:?})",
            fit.confidence_deg, fit.offset_confidence_mm, fit.flags
        );
        worst = worst.max(ang);
    }
    eprintln!("worst sherd {width}°×{height} mm σ={sigma}: {worst:.4}°");
    assert!(worst < limit_deg, "angle {worst}");
}

#[test]
fn sherd_120_by_100_high_noise() {
    sherd_cell(120.0, 100.0, 0.1, &[1, 2, 3], 0.5);
}

#[test]
fn sherd_60_by_60_low_noise() {
    sherd_cell(60.0, 60.0, 0.02, &[1, 2, 3], 0.3);
}

#[test]
fn sherd_30_by_30_low_noise() {
    sherd_cell(30.0, 30.0, 0.02, &[1, 2, 3], 2.0);
}

#[test]
fn sample_archive() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive");
    let mut names: Vec<_> = std::fs::read_dir(root.join("truth"))
        .expect("truth folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    names.sort();
    assert_eq!(names.len(), 12);
    for path in names {
        let truth: synth::Truth =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
        let scan = root.join(truth.scan_file.as_deref().expect("scan file"));
        let mesh = sherd::mesh::io::load(
            &scan,
            &sherd::mesh::io::LoadOptions {
                units: Some(sherd::mesh::Units::Mm),
            },
        )
        .expect("load")
        .mesh;
        let t0 = std::time::Instant::now();
        let o = orient(&mesh, &OrientParams::default()).expect("orient");
        let secs = t0.elapsed().as_secs_f64();
        let z_mid = match &truth.sherd {
            Some(s) => 0.5 * (s.preserved_z_range_mm[0] + s.preserved_z_range_mm[1]),
            None => truth.height_mm / 2.0,
        };
        let (ang, off) = axis_error(o.axis.point, o.axis.direction, &truth, z_mid);
        let td = DVec3::from_array(truth.axis_direction);
        let up = o.frame.axis.dot(td) > 0.0;
        let db = o.base_point - DVec3::from_array(truth.axis_point_mm);
        let (base, base_h) = (db.length(), db.dot(td));
        // the support property: how far the lowest scan point lies below the base plane
        let below = mesh
            .positions
            .iter()
            .map(|p| o.frame.to_local(*p).z)
            .fold(f64::INFINITY, f64::min);
        eprintln!(
            "{} ({}, {} triangles, {secs:.2} s): angle {ang:.4}° offset {off:.3} mm up {up} ({:?}) \
             base point {base:.3} mm (height {base_h:.3} mm, {:?} vs {:?}, tilt {:.3}°, lowest \
             point {below:.3} mm) conf {:.3}° {:.3} mm flags {:?}",
            truth.inventory_no.as_deref().unwrap_or("?"),
            truth.kind,
            mesh.triangles.len(),
            o.up_cue,
            o.base_kind,
            truth.base_type,
            o.base_tilt_deg,
            o.axis.confidence_deg,
            o.axis.offset_confidence_mm,
            o.flags
        );
        let kind_name = serde_json::to_value(o.base_kind).expect("kind");
        // every find stands on its base plane: nothing below it beyond the noise (σ ≤ 0.04 mm)
        assert!(below > -0.2, "{below}");
        // the archive finds are slightly asymmetric (lean up to 0.5 mm at the rim): their
        // axis is a best fit, not the generator's axis
        match truth.kind.as_str() {
            "vessel" => {
                assert!(up, "up");
                assert!(ang < 0.2 && off < 0.3, "{ang} {off}");
                // the base plane is ⟂ the fitted axis and touches the base where it is
                // lowest: off the true plane by at most the base radius times the axis error
                let r_base = 0.5 * truth.base_diameter_mm.unwrap_or(0.0);
                let lim = 0.05 + r_base * ang.to_radians().tan();
                assert!(base_h.abs() < lim, "base height {base_h} (limit {lim})");
                assert_eq!(kind_name.as_str(), truth.base_type.as_deref(), "base kind");
            }
            "sherd" => {
                assert!(up, "up");
                assert!(ang < 0.5 && off < 0.5, "{ang} {off}");
                let has_base = truth.sherd.as_ref().is_some_and(|s| s.z_min_mm < 0.0);
                assert_eq!(
                    o.flags.contains(&OrientFlag::BaseSherd),
                    has_base,
                    "base_sherd"
                );
                if has_base {
                    assert_eq!(kind_name.as_str(), truth.base_type.as_deref(), "base kind");
                }
            }
            _ => {
                // a spindle whorl: it stands on its wider flat end (the carination is
                // below the middle, the decorated cone on top)
                assert!(ang < 0.5, "{ang}");
                assert!(up, "whorl up");
                assert!(base_h.abs() < 0.05, "whorl base height {base_h}");
            }
        }
    }
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let p = OrientParams::default();
    assert_eq!(
        orient(&Mesh::default(), &p).map(|_| ()),
        Err(OrientError::Empty)
    );
    // a flat square grid
    let mut plane = Mesh::default();
    let n = 20u32;
    for i in 0..n {
        for j in 0..n {
            plane
                .positions
                .push(DVec3::new(i as f64 * 3.0, j as f64 * 3.0, 0.0));
        }
    }
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let v = i * n + j;
            plane.triangles.push([v, v + n, v + 1]);
            plane.triangles.push([v + 1, v + n, v + n + 1]);
        }
    }
    let o = orient(&plane, &p).expect("plane");
    assert!(o.flags.contains(&OrientFlag::NearFlat));
    assert!(o.axis.direction.z.abs() > 0.999);
    // a sphere
    let sphere = synth::icosphere(40.0, 4);
    let f = fit_axis(&sphere, &p.axis).expect("sphere");
    assert!(
        f.flags.contains(&OrientFlag::NearSpherical),
        "{:?}",
        f.flags
    );
    // coincident points with normals
    let cloud = Mesh {
        positions: vec![DVec3::ONE; 50],
        normals: Some(vec![glam::Vec3::Z; 50]),
        ..Mesh::default()
    };
    assert!(fit_axis(&cloud, &p.axis).is_err());
    // a triaxial ellipsoid is not a surface of revolution
    let mut ell = synth::icosphere(30.0, 4);
    for q in &mut ell.positions {
        *q *= DVec3::new(1.8, 1.0, 0.6);
    }
    let o = orient(&ell, &p).expect("ellipsoid");
    eprintln!(
        "ellipsoid flags {:?}, residual {:.3}°",
        o.flags, o.axis.residual_deg
    );
    assert!(o.flags.contains(&OrientFlag::NotAVessel));
}

#[test]
fn point_cloud_with_normals() {
    let s = vessel(VesselSpec::test_pot(), 0.02, 5);
    let normals = sherd::mesh::normals::vertex_normals(&s.mesh);
    let cloud = Mesh {
        positions: s.mesh.positions.clone(),
        normals: Some(normals.iter().map(|n| n.as_vec3()).collect()),
        ..Mesh::default()
    };
    let fit = fit_axis(&cloud, &AxisParams::default()).expect("fit");
    let (ang, off) = axis_error(fit.point, fit.direction, &s.truth, s.truth.height_mm / 2.0);
    eprintln!("point cloud σ=0.02: angle {ang:.4}° offset {off:.4} mm");
    assert!(ang < 0.1 && off < 0.2, "{ang} {off}");
}

#[test]
fn deterministic() {
    let s = sherd(60.0, 60.0, 0.05, 9);
    let a = fit_axis(&s.mesh, &AxisParams::default()).expect("fit");
    let b = fit_axis(&s.mesh, &AxisParams::default()).expect("fit");
    assert_eq!(a, b);
}

/// Timing of `orient` on a 1M-triangle vessel (release: `cargo test --release --test orient
/// -- --ignored --nocapture`; the bench is `benches/orient.rs`).
#[test]
#[ignore]
fn timing_one_million_triangles() {
    let spec = VesselSpec {
        resolution: synth::Resolution {
            edge_mm: 0.47,
            fine_edge_mm: 0.47,
            chord_tolerance_mm: 0.01,
        },
        realism: realism(0.03),
        ..VesselSpec::test_pot()
    };
    let t0 = std::time::Instant::now();
    let s = synth::vessel(&spec, 3).expect("vessel");
    eprintln!(
        "built {} triangles in {:.2} s",
        s.mesh.triangles.len(),
        t0.elapsed().as_secs_f64()
    );
    for _ in 0..3 {
        let t0 = std::time::Instant::now();
        let o = orient(&s.mesh, &OrientParams::default()).expect("orient");
        let (ang, off, up, base) = check_vessel_with(&s, &o);
        eprintln!(
            "orient {:.3} s: angle {ang:.4}° offset {off:.4} mm up {up} base {base:.4} mm",
            t0.elapsed().as_secs_f64()
        );
    }
}

fn check_vessel_with(s: &Synthetic, o: &sherd::vessel::Orientation) -> (f64, f64, bool, f64) {
    let (ang, off) = axis_error(
        o.axis.point,
        o.axis.direction,
        &s.truth,
        s.truth.height_mm / 2.0,
    );
    let td = DVec3::from_array(s.truth.axis_direction);
    let up_ok = o.frame.axis.dot(td) > 0.0;
    let base = (o.base_point - DVec3::from_array(s.truth.axis_point_mm)).length();
    (ang, off, up_ok, base)
}
