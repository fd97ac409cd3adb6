//! The whole measurement (`sherd::vessel::analyze`) against analytic truth: synthetic vessels
//! and sherds under random rigid motions with scan noise, and the sample archive's recorded
//! truth. Run with `--nocapture` to see every comparison.

mod common;
use common::shared_data;

use sherd::synth::{self, Realism, SherdSpec, Synthetic, Truth, VesselSpec};
use sherd::vessel::analyze::{Analysis, AnalysisParams, Shape, analyze};

fn realism(sigma: f64, holes: usize) -> Realism {
    Realism {
        noise_sigma_mm: sigma,
        holes,
        random_pose: true,
        max_offset_mm: 60.0,
        ..Realism::none()
    }
}

fn vessel(spec: VesselSpec, sigma: f64, seed: u64) -> Synthetic {
    let spec = VesselSpec {
        realism: realism(sigma, 3),
        ..spec
    };
    synth::vessel(&spec, seed).expect("synthetic vessel")
}

fn value(a: &Analysis, name: &str) -> Option<f64> {
    a.quantities
        .iter()
        .find(|q| q.quantity == name)
        .map(|q| q.value)
}

fn close(inv: &str, what: &str, got: Option<f64>, want: f64, tol: f64) {
    let got = got.unwrap_or_else(|| panic!("{inv}: {what} not measured"));
    eprintln!(
        "{inv}: {what} = {got:.4}, truth {want:.4}, error {:+.4}",
        got - want
    );
    assert!(
        (got - want).abs() <= tol,
        "{inv}: {what} = {got}, truth {want} (tolerance {tol})"
    );
}

/// Lengths within 0.1 mm and capacity within 0.5 % on complete vessels at 0.02 mm noise.
fn check_complete(s: &Synthetic, inv: &str) -> Analysis {
    let a = analyze(&s.mesh, &AnalysisParams::default()).expect("analyze");
    let t = &s.truth;
    assert_eq!(a.shape, Shape::CompleteVessel, "{inv}: {:?}", a.flags);
    close(inv, "height", value(&a, "height_mm"), t.height_mm, 0.1);
    close(
        inv,
        "rim diameter",
        value(&a, "rim_diameter_mm"),
        t.rim_diameter_mm.expect("rim"),
        0.1,
    );
    close(
        inv,
        "max diameter",
        value(&a, "max_diameter_mm"),
        t.max_diameter_mm,
        0.1,
    );
    close(
        inv,
        "base diameter",
        value(&a, "base_diameter_mm"),
        t.base_diameter_mm.expect("base"),
        0.1,
    );
    if let Some(n) = t.neck_diameter_mm {
        close(inv, "neck diameter", value(&a, "neck_diameter_mm"), n, 0.1);
    }
    if let Some(w) = t.wall_thickness_rim_minus_10mm_mm {
        close(
            inv,
            "wall below the rim",
            value(&a, "wall_thickness_below_rim_mm"),
            w,
            0.1,
        );
    }
    let cap = t.capacity_ml.expect("capacity");
    close(inv, "capacity", value(&a, "capacity_ml"), cap, 0.005 * cap);
    assert_eq!(value(&a, "rim_fraction"), Some(1.0));
    let prov = a
        .quantities
        .iter()
        .find(|q| q.quantity == "rim_diameter_mm")
        .expect("rim quantity");
    assert_eq!(prov.unit, "mm");
    assert!(prov.uncertainty.is_some_and(|u| (0.0..0.2).contains(&u)));
    a
}

#[test]
fn complete_vessels_at_low_noise() {
    for (k, spec) in [VesselSpec::test_pot(), VesselSpec::test_bowl()]
        .into_iter()
        .enumerate()
    {
        let s = vessel(spec, 0.02, 11 + k as u64);
        let inv = format!("synthetic vessel {k}");
        let a = check_complete(&s, &inv);
        assert!(
            a.flags.iter().all(|f| f.code != "not_a_vessel"),
            "{:?}",
            a.flags
        );
    }
}

fn sherd(width_deg: f64, z: [f64; 2], sigma: f64, seed: u64) -> Synthetic {
    let spec = SherdSpec {
        vessel: VesselSpec::test_pot(),
        theta_start_deg: 23.0 * seed as f64,
        width_deg,
        z_min_mm: z[0],
        z_max_mm: z[1],
        r_min_mm: 0.0,
        break_amplitude_deg: 2.0,
        resolution: Default::default(),
        realism: realism(sigma, 0),
    };
    synth::sherd(&spec, seed).expect("synthetic sherd")
}

/// Height of the exact test pot (its lip top), mm.
fn pot_height() -> f64 {
    synth::vessel(&VesselSpec::test_pot().ideal(), 1)
        .expect("pot")
        .truth
        .height_mm
}

/// The rim diameter's error lies within 3 stated standard uncertainties; returns (value, u).
fn rim_within_uncertainty(a: &Analysis, want: f64, inv: &str) -> (f64, f64) {
    let Some(q) = a
        .quantities
        .iter()
        .find(|q| q.quantity == "rim_diameter_mm")
    else {
        panic!("{inv}: no rim diameter: {:?}", a.flags);
    };
    let u = q
        .uncertainty
        .expect("uncertainty of a sherd's rim diameter");
    eprintln!(
        "{inv}: rim diameter {:.3} ± {u:.3} mm, truth {want:.3}, error {:+.3}",
        q.value,
        q.value - want
    );
    assert!(
        (q.value - want).abs() <= 3.0 * u,
        "{inv}: error {} beyond 3 u = {}",
        q.value - want,
        3.0 * u
    );
    (q.value, u)
}

#[test]
fn rim_sherd_of_60_degrees() {
    let top = pot_height();
    for seed in [1, 2, 3] {
        let s = sherd(60.0, [top - 60.0, top + 10.0], 0.02, seed);
        let a = analyze(&s.mesh, &AnalysisParams::default()).expect("analyze");
        let inv = format!("60° rim sherd {seed}");
        assert_eq!(a.shape, Shape::Sherd);
        let want = s.truth.rim_diameter_mm.expect("rim");
        close(
            &inv,
            "rim diameter",
            value(&a, "rim_diameter_mm"),
            want,
            0.01 * want,
        );
        // the stated standard uncertainty covers the error
        rim_within_uncertainty(&a, want, &inv);
        let f = s.truth.rim_fraction.expect("rim fraction");
        close(&inv, "rim fraction", value(&a, "rim_fraction"), f, 0.02);
        // not measurable on a rim sherd without base: null with a reason
        assert!(a.measurements.capacity_ml.is_none());
        assert!(a.measurements.height_mm.is_none());
        assert!(
            a.flags
                .iter()
                .any(|f| f.quantity.as_deref() == Some("capacity_ml"))
        );
        assert!(a.measurements.preserved_height_mm.is_some());
    }
}

#[test]
fn body_sherd_has_no_rim() {
    let s = sherd(70.0, [40.0, 100.0], 0.02, 4);
    let a = analyze(&s.mesh, &AnalysisParams::default()).expect("analyze");
    assert_eq!(a.shape, Shape::Sherd);
    assert!(a.measurements.rim_diameter_mm.is_none(), "{:?}", a.flags);
    assert_eq!(a.measurements.rim_fraction, Some(0.0));
    assert!(a.measurements.wall_thickness_mm.is_some());
}

fn truths() -> Vec<Truth> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive/truth");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("truth folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| serde_json::from_slice(&std::fs::read(p).expect("read")).expect("truth json"))
        .collect()
}

/// The sample archive's finds are asymmetric (ovality, lean), noisy and have holes: the
/// median profile is compared with the truth profile the scan was revolved from.
#[test]
fn sample_archive_against_truth() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive");
    let mut vessels = 0;
    for t in truths() {
        let inv = t.inventory_no.clone().unwrap_or_default();
        let scan = root.join(t.scan_file.as_deref().expect("scan file"));
        let mesh = common::load(&scan, sherd::mesh::Units::Mm);
        let a = analyze(&mesh, &AnalysisParams::default()).expect("analyze");
        eprintln!(
            "{inv}: {:?}, flags {:?}",
            a.shape,
            a.flags.iter().map(|f| &f.code).collect::<Vec<_>>()
        );
        match t.kind.as_str() {
            "vessel" => {
                vessels += 1;
                assert_eq!(a.shape, Shape::CompleteVessel, "{inv}");
                close(&inv, "height", value(&a, "height_mm"), t.height_mm, 0.3);
                let rim = t.rim_diameter_mm.expect("rim");
                close(
                    &inv,
                    "rim diameter",
                    value(&a, "rim_diameter_mm"),
                    rim,
                    0.005 * rim,
                );
                close(
                    &inv,
                    "rim inner diameter",
                    value(&a, "rim_inner_diameter_mm"),
                    t.rim_inner_diameter_mm.expect("inner rim"),
                    0.01 * rim,
                );
                close(
                    &inv,
                    "max diameter",
                    value(&a, "max_diameter_mm"),
                    t.max_diameter_mm,
                    0.005 * t.max_diameter_mm,
                );
                let cap = t.capacity_ml.expect("capacity");
                close(&inv, "capacity", value(&a, "capacity_ml"), cap, 0.02 * cap);
                let base = t.base_diameter_mm.expect("base");
                close(
                    &inv,
                    "base diameter",
                    value(&a, "base_diameter_mm"),
                    base,
                    (0.01 * base).max(0.1),
                );
                match t.base_inner_diameter_mm {
                    Some(bi) => close(
                        &inv,
                        "ring foot inner diameter",
                        value(&a, "base_inner_diameter_mm"),
                        bi,
                        0.01 * bi,
                    ),
                    None => assert!(
                        a.measurements.base_inner_diameter_mm.is_none(),
                        "{inv}: no ring foot"
                    ),
                }
            }
            "sherd" => {
                assert_eq!(a.shape, Shape::Sherd, "{inv}");
                let has_rim = t.sherd.as_ref().is_some_and(|s| s.has_rim);
                assert_eq!(
                    a.measurements.rim_diameter_mm.is_some(),
                    has_rim,
                    "{inv}: rim {:?}",
                    a.flags
                );
                if t.sherd.as_ref().is_some_and(|s| s.z_min_mm <= 0.0) {
                    // a base sherd: the base is measured
                    let base = t.base_diameter_mm.expect("base");
                    close(
                        &inv,
                        "base diameter",
                        value(&a, "base_diameter_mm"),
                        base,
                        0.01 * base,
                    );
                }
                if has_rim {
                    let rim = t.rim_diameter_mm.expect("rim");
                    close(
                        &inv,
                        "rim diameter",
                        value(&a, "rim_diameter_mm"),
                        rim,
                        0.01 * rim,
                    );
                    let f = t.rim_fraction.expect("fraction");
                    close(&inv, "rim fraction", value(&a, "rim_fraction"), f, 0.03);
                }
            }
            "spindle_whorl" => {
                assert!(
                    a.flags.iter().any(|f| f.code == "open_at_both_ends"),
                    "{inv}: {:?}",
                    a.flags
                );
                assert!(a.measurements.rim_diameter_mm.is_none());
                assert!(a.measurements.capacity_ml.is_none());
                close(&inv, "height", value(&a, "height_mm"), t.height_mm, 0.1);
                close(
                    &inv,
                    "max diameter",
                    value(&a, "max_diameter_mm"),
                    t.max_diameter_mm,
                    0.01 * t.max_diameter_mm,
                );
                close(
                    &inv,
                    "hole diameter",
                    value(&a, "hole_diameter_mm"),
                    t.hole_diameter_mm.expect("hole"),
                    0.1,
                );
            }
            _ => {}
        }
    }
    assert!(vessels >= 7);
}

#[test]
fn deterministic() {
    let s = vessel(VesselSpec::test_bowl(), 0.05, 5);
    let p = AnalysisParams::default();
    let a = analyze(&s.mesh, &p).expect("analyze");
    let b = analyze(&s.mesh, &p).expect("analyze");
    assert_eq!(a, b);
}

/// The scanned bowl, plate and ramekin (axis along +Z in their files, metres): complete
/// vessels whose maximum diameter is the width of their bounding box and whose height is its
/// depth along the axis (up to the tilt of the axis against the file's z).
#[test]
fn scanned_vessels_measure_consistently_with_their_extent() {
    let Some(data) = shared_data() else { return };
    for name in ["red_bowl", "plate", "glazed_rim_porcelain_ramekin"] {
        let path = data.join("vessels_gso").join(format!("{name}.obj"));
        let mesh = common::load(&path, sherd::mesh::Units::M);
        let a = analyze(&mesh, &AnalysisParams::default()).expect("analyze");
        assert_eq!(a.shape, Shape::CompleteVessel, "{name}: {:?}", a.flags);
        let (lo, hi) = mesh.bbox().expect("bbox");
        let width = 0.5 * ((hi.x - lo.x) + (hi.y - lo.y));
        let m = &a.measurements;
        let dmax = m.max_diameter_mm.expect("max diameter");
        close(
            name,
            "max diameter vs box width",
            Some(dmax),
            width,
            0.01 * width,
        );
        let tilt = a.orientation.axis_direction[2].clamp(-1.0, 1.0).acos();
        let h = m.height_mm.expect("height");
        let depth = hi.z - lo.z;
        eprintln!(
            "{name}: height {h:.2} mm, box depth {depth:.2} mm, tilt {:.2}°",
            tilt.to_degrees()
        );
        assert!(h <= depth + 0.5, "{name}: height {h} > depth {depth}");
        assert!(
            h >= depth - dmax * tilt.sin() - 0.5,
            "{name}: height {h} vs depth {depth}"
        );
        let rim = m.rim_diameter_mm.expect("rim");
        assert!(rim <= dmax + 1e-9 && rim > 0.9 * dmax, "{name}: rim {rim}");
        let cap = m.capacity_ml.expect("capacity");
        assert!(cap > 0.0);
        let w = m.wall_thickness_mm.expect("wall");
        assert!((2.0..12.0).contains(&w.median), "{name}: wall {w:?}");
        assert!(a.quantities.iter().all(|q| q.value.is_finite()));
    }
}

/// Point clouds (the two AAFR sherds, normals but no faces): oriented, no profile, and the
/// reason is said.
#[test]
fn point_cloud_sherds_are_oriented_but_not_sectioned() {
    let Some(data) = shared_data() else { return };
    let path = data.join("sherds_pointclouds_aafr/Pot_obj1.ply");
    let mesh = common::load(&path, sherd::mesh::Units::M);
    let a = analyze(&mesh, &AnalysisParams::default()).expect("analyze");
    assert!(a.profile.is_none());
    assert!(a.flags.iter().any(|f| f.code == "point_cloud"));
    assert!(a.flags.iter().any(|f| f.code == "no_profile"));
    assert!(a.measurements.rim_diameter_mm.is_none());
    let d = a.orientation.axis_direction;
    assert!((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0).abs() < 1e-9);
}

/// Small rim sherds (30° × 30 mm) give a poorer rim diameter, and say so: the stated standard
/// uncertainty covers the error.
#[test]
fn small_rim_sherd_states_its_uncertainty() {
    let top = pot_height();
    for seed in [5, 6, 7] {
        let s = sherd(30.0, [top - 30.0, top + 10.0], 0.02, seed);
        let a = analyze(&s.mesh, &AnalysisParams::default()).expect("analyze");
        let inv = format!("30° rim sherd {seed}");
        let want = s.truth.rim_diameter_mm.expect("rim");
        rim_within_uncertainty(&a, want, &inv);
        // and the mouth is up (turned over by its lip when the thinning cue misleads)
        let d = a.orientation.axis_direction;
        let t = s.truth.axis_direction;
        assert!(
            d[0] * t[0] + d[1] * t[1] + d[2] * t[2] > 0.99,
            "{inv}: upside down"
        );
    }
}
