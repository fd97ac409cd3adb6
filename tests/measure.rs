//! Measurements from profiles, against the exact truth of the sample archive's vessels (the
//! truth profiles are the polylines the scans were revolved from, so these checks are exact
//! up to the stated conventions).

use serde_json::Value;
use sherd::vessel::measure::{MeasureParams, measure_profile};

fn truths() -> Vec<Value> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive/truth");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap())
        .collect()
}

fn points(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

#[test]
fn vessel_measurements_match_the_truth() {
    let mut checked = 0;
    for t in truths() {
        if t["kind"] != "vessel" {
            continue;
        }
        let inv = t["inventory_no"].as_str().unwrap();
        let outer = points(&t["outer_profile_mm"]);
        let inner = points(&t["inner_profile_mm"]);
        let m = measure_profile(&outer, &inner, &MeasureParams::default()).unwrap();
        let close = |what: &str, got: f64, want: f64, tol: f64| {
            assert!(
                (got - want).abs() <= tol,
                "{inv}: {what} = {got}, truth {want} (tolerance {tol})"
            );
        };
        let f = |k: &str| t[k].as_f64().unwrap();
        close("height", m.height_mm, f("height_mm"), 1e-5);
        close(
            "rim diameter",
            m.rim_diameter_mm,
            f("rim_diameter_mm"),
            1e-5,
        );
        close(
            "max diameter",
            m.max_diameter_mm,
            f("max_diameter_mm"),
            1e-5,
        );
        close(
            "max diameter height",
            m.max_diameter_height_mm,
            f("max_diameter_z_mm"),
            1e-5,
        );
        close(
            "base diameter",
            m.base_diameter_mm,
            f("base_diameter_mm"),
            1e-5,
        );
        assert_eq!(
            m.base_inner_diameter_mm.is_some(),
            t["base_inner_diameter_mm"].is_number(),
            "{inv}: ring foot"
        );
        if let Some(bi) = t["base_inner_diameter_mm"].as_f64() {
            close(
                "ring foot inner",
                m.base_inner_diameter_mm.unwrap(),
                bi,
                1e-5,
            );
        }
        let cap = f("capacity_ml");
        close("capacity", m.capacity_ml.unwrap(), cap, 1e-6 * cap);
        match t["neck_diameter_mm"].as_f64() {
            Some(n) => close("neck", m.neck_diameter_mm.unwrap_or(f64::NAN), n, 1e-6),
            None => assert!(m.neck_diameter_mm.is_none(), "{inv}: no neck in the truth"),
        }
        // handles and impressed dots are not part of the profile
        let has_handle = t["decorations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|d| d["type"] == "handle");
        if !has_handle {
            let vol = (f("volume_mm3") + f("decoration_volume_mm3")) / 1000.0;
            close(
                "material volume",
                m.material_volume_cm3.unwrap(),
                vol,
                1e-6 * vol,
            );
        }
        let w = m.wall_thickness_mm.unwrap();
        if let Some(want) = t["wall_thickness_rim_minus_10mm_mm"].as_f64() {
            close("wall below the rim", w.below_rim.unwrap(), want, 0.05);
        }
        if let Some(want) = t["wall_thickness_at_max_diameter_mm"]
            .as_f64()
            .filter(|_| f("max_diameter_z_mm") < f("height_mm") - 1.0)
        {
            close(
                "wall at max diameter",
                w.at_max_diameter.unwrap(),
                want,
                0.05,
            );
        }
        checked += 1;
    }
    assert!(checked >= 7, "only {checked} vessels checked");
}
