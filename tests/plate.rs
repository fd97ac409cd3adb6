//! Publication figures end to end: the vessel drawing's section against analytic truth, the
//! plates' scale bars to the pixel, completion and reconstruction flagged in data and drawing,
//! sections, unrollings, and the CLI's plates of the sample archive and the real vessels.

mod common;
use common::{ok_json, read_png, repo, run, sample_archive, seg_dist, shared_data};

use std::path::Path;

use glam::DVec2;
use serde_json::Value;
use sherd::plate::drawing::{DrawingKind, SectionProfile, vessel_drawing};
use sherd::plate::page::{Item, Page};
use sherd::render::figure::{RenderCache, RenderParams};
use sherd::render::scene::{Scene, UpAxis};
use sherd::synth::{self, VesselSpec};
use sherd::vessel::analyze::{AnalysisParams, analyze_prepared};

/// Distance from `p` to the closed polygon `poly`.
fn polygon_dist(p: DVec2, poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            seg_dist(p, DVec2::new(a[0], a[1]), DVec2::new(b[0], b[1]))
        })
        .fold(f64::INFINITY, f64::min)
}

/// The black filled path (the section's cut) of a drawing.
fn section_path(page: &Page) -> Vec<[f64; 2]> {
    page.items
        .iter()
        .find_map(|i| match i {
            Item::Path(p) if p.fill.is_some_and(|f| f.grey == 0.0) => {
                Some(p.subpaths[0].points.clone())
            }
            _ => None,
        })
        .expect("the drawing has a filled section")
}

#[test]
fn the_drawn_section_of_an_analytic_vessel_is_its_profile() {
    for (name, spec) in [
        ("bowl", VesselSpec::test_bowl().ideal()),
        ("pot", VesselSpec::test_pot().ideal()),
    ] {
        let s = synth::vessel(&spec, 3).unwrap();
        let (analysis, prepared) = analyze_prepared(&s.mesh, &AnalysisParams::default()).unwrap();
        let prepared = prepared.unwrap();
        let scene = Scene::from_analysis(
            &prepared.mesh,
            prepared.filled.clone(),
            &analysis,
            UpAxis::Z,
        );
        let p = analysis.profile.as_ref().unwrap();
        let section = SectionProfile {
            outer: &p.outer,
            inner: &p.inner,
            inner_completed: &[],
            base_radius_mm: analysis.measurements.base_diameter_mm.map(|d| d / 2.0),
        };
        for d in [1.0, 2.0] {
            let dw = vessel_drawing(
                &scene,
                &section,
                DrawingKind::Vessel,
                &RenderParams::default(),
                d,
                8.0,
                &mut RenderCache::new(),
            )
            .unwrap();
            let drawn = section_path(&dw.page);
            assert!(drawn.len() > 50, "{name}: {} points", drawn.len());
            // back from paper to the (r, z) half plane
            let e = s.truth.edge_mm;
            let mut worst: f64 = 0.0;
            for q in &drawn {
                let r = (dw.axis_x_mm - q[0]) * d;
                let z = (dw.base_y_mm - q[1]) * d;
                let dist = polygon_dist(DVec2::new(r, z), &s.truth.section_mm);
                // the chord error of the tessellation: the sagitta of a ring edge at this
                // radius (the section cuts between the ring's vertices) and of a meridian
                // edge on the profile's sharpest bend (κ ≤ 1 / 2 mm on these shapes)
                let chord = e * e / (8.0 * r.max(e)) + e * e / (8.0 * 2.0);
                worst = worst.max(dist - chord);
                assert!(
                    dist <= 0.01 + chord,
                    "{name} 1:{d}: ({r:.3}, {z:.3}) is {dist:.4} mm off the profile (chord {chord:.4})"
                );
            }
            eprintln!("{name} 1:{d}: worst excess over the chord error {worst:.4} mm");
        }
    }
}

/// The plate's scale bar in a rendered PNG: its full-length base stroke spans exactly the
/// stated length in pixels.
fn check_scale_bar(png_path: &Path, bar: &Value, px_per_mm: f64) {
    let (grey, w, _h, ppm, _) = read_png(png_path);
    assert_eq!(ppm, Some((px_per_mm * 1000.0).round() as u32));
    let x0 = bar["x_mm"].as_f64().unwrap() * px_per_mm;
    let len_px = bar["paper_length_mm"].as_f64().unwrap() * px_per_mm;
    let obj = bar["object_length_mm"].as_f64().unwrap();
    let d = bar["denominator"].as_f64().unwrap();
    assert!((len_px - obj / d * px_per_mm).abs() < 1e-9);
    let y = ((bar["y_mm"].as_f64().unwrap() + bar["base_height_mm"].as_f64().unwrap() / 2.0)
        * px_per_mm) as u32;
    let row = &grey[(y * w) as usize..((y + 1) * w) as usize];
    // the contiguous dark run that starts at the bar's left end
    let start = row.iter().position(|&g| g < 128).unwrap();
    let run = row[start..].iter().take_while(|&&g| g < 128).count();
    let (first, last) = (start as f64, (start + run) as f64);
    assert_eq!(first, x0.round(), "{}", png_path.display());
    assert!(
        (last - first - len_px).abs() <= 0.5,
        "{}: bar spans {} px, stated {len_px} px",
        png_path.display(),
        last - first
    );
    if (len_px - len_px.round()).abs() < 1e-9 {
        assert_eq!(last - first, len_px, "an integral bar is exact");
    }
}

#[test]
fn plates_of_the_sample_archive_are_true_to_scale() {
    let dir = sample_archive();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let finds = [
        "KBS-G16-5",
        "KBS-G3-1",
        "KBS-G7-2",
        "KBS-G5-1",
        "KBS-G9-3",
        "KBS-G12-1",
        "KBS-G12-2",
        "KBS-G14-1",
        "KBS-G14-2",
        "KBS-G16-3",
        "KBS-G18-4",
        "KBS-G21-2",
    ];
    for inv in finds {
        let png = out.join(format!("{inv}.png"));
        let v = ok_json(
            &["plate", inv, "-o", png.to_str().unwrap(), "--json"],
            dir.path(),
        );
        let file = v["file"].as_str().unwrap();
        assert!(file.starts_with("figures/"), "{v}");
        assert!(dir.path().join(file).is_file());
        let d = v["denominator"].as_f64().unwrap();
        assert!(d == 1.0 || d == 2.0, "{inv}: 1:{d}");
        for bar in v["scale_bars"].as_array().unwrap() {
            check_scale_bar(&png, bar, 12.0);
        }
        let parts: Vec<&str> = v["parts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_str().unwrap())
            .collect();
        assert!(
            parts.contains(&"drawing") && parts.contains(&"table"),
            "{inv}: {parts:?}"
        );
        // the decorated beaker and the decorated sherd are unrolled, the plain bowls not
        let unrolled = parts.iter().any(|p| p.starts_with("unrolling"));
        match inv {
            "KBS-G7-2" | "KBS-G18-4" => assert!(unrolled, "{inv}: {parts:?}"),
            "KBS-G5-1" | "KBS-G9-3" | "KBS-G14-2" | "KBS-G21-2" => {
                assert!(!unrolled, "{inv}: {parts:?}")
            }
            _ => {}
        }
    }
    // recorded in the catalogue
    let shown = ok_json(&["show", "KBS-G3-1", "--json"], dir.path());
    let figures = shown["figures"].as_array().unwrap();
    assert!(figures.iter().any(|f| f["kind"] == "plate"), "{shown}");
    // the same request gives the same bytes
    let again = out.join("again.png");
    ok_json(
        &["plate", "KBS-G3-1", "-o", again.to_str().unwrap(), "--json"],
        dir.path(),
    );
    assert_eq!(
        std::fs::read(out.join("KBS-G3-1.png")).unwrap(),
        std::fs::read(&again).unwrap()
    );
}

#[test]
fn plates_in_svg_and_pdf_and_catalogue_plates() {
    let dir = sample_archive();
    let svg = dir.path().join("p.svg");
    let v = ok_json(
        &["plate", "KBS-G12-1", "-o", svg.to_str().unwrap(), "--json"],
        dir.path(),
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("viewBox=\"0 0 210 297\""), "A4 in mm");
    assert!(text.contains("sherd-provenance"));
    assert!(text.contains("data:image/png;base64,"));
    assert_eq!(v["format"], "svg");
    let pdf = dir.path().join("p.pdf");
    ok_json(
        &[
            "plate",
            "KBS-G16-3",
            "--reconstruct",
            "-o",
            pdf.to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    let bytes = std::fs::read(&pdf).unwrap();
    assert!(bytes.starts_with(b"%PDF-"));
    // catalogue plates, four finds a page
    let cat = dir.path().join("catalogue.pdf");
    let v = ok_json(
        &[
            "plate",
            "--all",
            "--per-page",
            "4",
            "-o",
            cat.to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    assert_eq!(v["pages"], 3, "{v}");
    assert_eq!(v["finds"].as_array().unwrap().len(), 12, "{v}");
    assert!(v["skipped"].as_array().unwrap().is_empty(), "{v}");
    let png = dir.path().join("cat.png");
    let v = ok_json(
        &[
            "plate",
            "KBS-G3-1",
            "KBS-G5-1",
            "--per-page",
            "2",
            "-o",
            png.to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    assert_eq!(v["pages"], 1);
    assert!(png.is_file());
}

#[test]
fn bad_requests_get_one_clear_error() {
    let dir = sample_archive();
    let cases: [(&[&str], &str); 6] = [
        (&["plate", "KBS-G3-1", "--unroll", "often"], "--unroll"),
        (&["plate", "KBS-G3-1", "-o", "w.txt"], ".png, .svg or .pdf"),
        (&["section", "KBS-G16-5", "--plane", "0,0,1"], "six numbers"),
        (&["unroll", "KBS-G3-1", "--kind", "sphere"], "--kind"),
        (&["profile", "KBS-G12-1", "--caliper", "20:x"], "--caliper"),
        (&["plate", "KBS-G3-1", "--scale", "2:1"], "--scale"),
    ];
    for (args, expect) in cases {
        let out = run(args, dir.path());
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn calipers_are_stored_and_drive_the_completion() {
    let dir = sample_archive();
    let v = ok_json(
        &[
            "profile",
            "KBS-G12-1",
            "--caliper",
            "30:7,120:5.5,200:4.5",
            "--json",
        ],
        dir.path(),
    );
    assert_eq!(v["calipers"].as_array().unwrap().len(), 3, "{v}");
    // stored: a later call without readings still has them
    let v = ok_json(&["profile", "KBS-G12-1", "--json"], dir.path());
    assert_eq!(v["calipers"].as_array().unwrap().len(), 3, "{v}");
    assert_eq!(v["calipers"][1]["thickness_mm"], 5.5);
    // the jar's inner wall is fully scanned: nothing is completed
    assert_eq!(v["completed"], false, "{v}");
    let v = ok_json(
        &["profile", "KBS-G12-1", "--clear-calipers", "--json"],
        dir.path(),
    );
    assert!(v["calipers"].as_array().unwrap().is_empty());
}

#[test]
fn sections_through_parallel_planes() {
    let dir = sample_archive();
    let scan = repo().join("sample-archive/source/KBS-G16-5.ply");
    let info = ok_json(
        &["inspect", scan.to_str().unwrap(), "--quick", "--json"],
        dir.path(),
    );
    let c: Vec<f64> = (0..3)
        .map(|i| {
            0.5 * (info["bbox_min_mm"][i].as_f64().unwrap()
                + info["bbox_max_mm"][i].as_f64().unwrap())
        })
        .collect();
    let plane = format!("{},{},{},0,0,1", c[0], c[1], c[2]);
    let out = dir.path().join("s.svg");
    let v = ok_json(
        &[
            "section",
            "KBS-G16-5",
            "--plane",
            &plane,
            "--count",
            "3",
            "--step-mm",
            "2",
            "-o",
            out.to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    let sections = v["sections"].as_array().unwrap();
    assert_eq!(sections.len(), 3);
    for s in sections {
        // a closed solid: closed loops only, with area
        assert!(s["loops"].as_u64().unwrap() >= 1, "{s}");
        assert_eq!(s["open_chains"], 0, "{s}");
        assert!(s["area_mm2"].as_f64().unwrap() > 10.0, "{s}");
    }
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(
        svg.contains("evenodd"),
        "the cut is filled with the even-odd rule"
    );
    assert!(v["file"].as_str().unwrap().starts_with("figures/"));
    // a plane that misses the find is named in the error
    let out2 = run(
        &["section", "KBS-G16-5", "--plane", "1000,1000,1000,0,0,1"],
        dir.path(),
    );
    assert!(!out2.status.success());
    assert!(String::from_utf8_lossy(&out2.stderr).contains("does not cut the find"));
}

#[test]
fn unrolling_of_the_decorated_beaker() {
    let dir = sample_archive();
    let out = dir.path().join("u.png");
    let map = dir.path().join("map.png");
    let v = ok_json(
        &[
            "unroll",
            "KBS-G7-2",
            "--kind",
            "cylinder",
            "--px-per-mm",
            "4",
            "--distortion-map",
            map.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    let reference = v["reference_length_mm"].as_f64().unwrap();
    let width = v["developed_width_mm"].as_f64().unwrap();
    assert!(
        (width - reference).abs() < 0.05 * reference,
        "{width} vs {reference}"
    );
    assert!(map.is_file() && out.is_file());
    let (_, w, _, ppm, _) = read_png(&out);
    assert_eq!(ppm, Some(4000));
    assert!(w as f64 >= width * 4.0);
}

#[test]
fn plates_of_the_real_vessels() {
    let Some(data) = shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    for f in [
        "red_bowl.obj",
        "plate.obj",
        "glazed_rim_porcelain_ramekin.obj",
    ] {
        let scan = data.join("vessels_gso").join(f);
        let out = dir.path().join(format!("{f}.png"));
        let v = ok_json(
            &[
                "plate",
                scan.to_str().unwrap(),
                "--units",
                "m",
                "-o",
                out.to_str().unwrap(),
                "--json",
            ],
            dir.path(),
        );
        for bar in v["scale_bars"].as_array().unwrap() {
            check_scale_bar(&out, bar, 12.0);
        }
    }
    // a find that is not a vessel has no plate, and says what to do instead
    let bust = data.join("artefacts/odedstein/nefertiti-lowres.obj");
    if bust.is_file() {
        let out = run(
            &[
                "plate",
                bust.to_str().unwrap(),
                "--units",
                "mm",
                "-o",
                "n.png",
            ],
            dir.path(),
        );
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("not a vessel") && err.contains("sherd section"),
            "{err}"
        );
    }
}

/// The test pot with its inner wall removed above `z_cut` (below the lip), as an OBJ: the
/// scan of a closed jar whose neck could not be reached inside.
fn jar_without_neck_inside(dir: &Path, z_cut: f64) -> (std::path::PathBuf, sherd::synth::Truth) {
    let s = synth::vessel(&VesselSpec::test_pot().ideal(), 5).unwrap();
    let t = s.truth.clone();
    let a = glam::DVec3::from_array(t.axis_point_mm);
    let c = glam::DVec3::from_array(t.axis_direction).normalize();
    let mut mesh = s.mesh.clone();
    mesh.triangles.retain(|tri| {
        let [p, q, r] = tri.map(|i| mesh.positions[i as usize]);
        let m = (p + q + r) / 3.0;
        let n = (q - p).cross(r - p);
        let z = (m - a).dot(c);
        let radial = (m - a) - c * z;
        let inward = n.dot(radial) < 0.0 && n.dot(c).abs() < 0.7 * n.length();
        !(inward && z > z_cut && z < t.height_mm - 4.0)
    });
    let path = dir.join("jar.obj");
    let f = std::fs::File::create(&path).unwrap();
    sherd::mesh::io::obj::write(std::io::BufWriter::new(f), &mesh, &["test jar"]).unwrap();
    (path, t)
}

#[test]
fn an_unscanned_neck_is_completed_and_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let height = synth::vessel(&VesselSpec::test_pot().ideal(), 5)
        .unwrap()
        .truth
        .height_mm;
    let (jar, truth) = jar_without_neck_inside(dir.path(), 0.6 * height);
    // only the lip's inside is left: too little to estimate the wall from, so it asks
    let v = ok_json(
        &["profile", jar.to_str().unwrap(), "--units", "mm", "--json"],
        dir.path(),
    );
    assert_eq!(v["completed"], false);
    let why = v["not_completed_because"].as_str().unwrap();
    assert!(why.contains("caliper readings"), "{why}");
    // with the wall thickness given (the true median thickness) the inner wall is completed
    let mut t: Vec<f64> = truth
        .wall_thickness_samples
        .iter()
        .map(|w| w.thickness_mm)
        .collect();
    t.sort_by(f64::total_cmp);
    let thickness = format!("{}", t[t.len() / 2]);
    let v = ok_json(
        &[
            "profile",
            jar.to_str().unwrap(),
            "--units",
            "mm",
            "--thickness-mm",
            &thickness,
            "--json",
        ],
        dir.path(),
    );
    assert_eq!(v["completed"], true, "{}", v["not_completed_because"]);
    assert!(v["source"]["Given"].is_object(), "{}", v["source"]);
    // caliper readings of the true wall at several heights drive it instead, and the
    // completed wall then lies on the true inner wall (PCHIP between the readings)
    let readings: Vec<String> = truth
        .wall_thickness_samples
        .iter()
        .filter(|w| {
            !w.on_groove && w.z_mm > 0.15 * truth.height_mm && w.z_mm < 0.95 * truth.height_mm
        })
        .map(|w| format!("{:.3}:{:.3}", w.z_mm, w.thickness_mm))
        .collect();
    assert!(readings.len() >= 4, "{readings:?}");
    let calipers = readings.join(",");
    let v = ok_json(
        &[
            "profile",
            jar.to_str().unwrap(),
            "--units",
            "mm",
            "--caliper",
            &calipers,
            "--json",
        ],
        dir.path(),
    );
    assert!(v["source"]["Calipers"].is_object(), "{}", v["source"]);
    let inner: Vec<[f64; 2]> = serde_json::from_value(v["inner"].clone()).unwrap();
    let flags: Vec<bool> = serde_json::from_value(v["inner_completed"].clone()).unwrap();
    let done: Vec<&[f64; 2]> = inner
        .iter()
        .zip(&flags)
        .filter(|(_, f)| **f)
        .map(|(p, _)| p)
        .collect();
    assert!(done.len() > 10, "{} completed points", done.len());
    let (z_lo, z_hi) = truth
        .wall_thickness_samples
        .iter()
        .filter(|w| {
            !w.on_groove && w.z_mm > 0.15 * truth.height_mm && w.z_mm < 0.95 * truth.height_mm
        })
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), w| {
            (a.min(w.z_mm), b.max(w.z_mm))
        });
    let mut worst: f64 = 0.0;
    for p in done.iter().filter(|p| p[1] > z_lo && p[1] < z_hi) {
        let d = polygon_dist(DVec2::new(p[0], p[1]), &truth.section_mm);
        worst = worst.max(d);
    }
    eprintln!(
        "completed wall from {} caliper readings: {} points, worst distance to the true section {worst:.3} mm",
        readings.len(),
        done.len()
    );
    assert!(worst < 0.3, "{worst}");
    // the plate says so, and draws the completed part
    let out = dir.path().join("jar.svg");
    let v = ok_json(
        &[
            "plate",
            jar.to_str().unwrap(),
            "--units",
            "mm",
            "--thickness-mm",
            &thickness,
            "-o",
            out.to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    let notes = v["notes"].to_string();
    assert!(notes.contains("completed (dashed)"), "{notes}");
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(
        svg.contains("stroke-dasharray"),
        "dashed lines in the drawing"
    );
}
