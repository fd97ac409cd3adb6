//! Accuracy of the profile similarity and classification, end to end from drawings.
//!
//! `cargo test --release --test similar -- --nocapture` prints the figures quoted in the
//! README:
//! - synthetic type families (`synth::families`): every member drawn independently (its own
//!   tremor, vertex reduction, tilt, scale error, scale and units, side, SVG element), read
//!   back by the SVG importer and classified leave-one-out against all other members; and
//!   rim sherds cropped from the members, drawn the same way, classified against the whole
//!   drawn members other than their own source;
//! - the 45 terra sigillata reference profiles (`../shared/data/profiles_2d_terra_sigillata_smoggii`)
//!   matched against distorted copies of themselves (noise, scale change, tilt, cropped rims).

mod common;

use sherd::similar::svg::{DrawnProfile, SvgProfileParams, parse_svg_profile};
use sherd::similar::{
    Descriptor, DescriptorParams, DistanceParams, ProfileShape, assign, describe,
};
use sherd::synth::families::{
    Distortion, DrawingStyle, crop_rim, distort_outline, draw_profile_svg, family_member,
    type_families, vessel_section,
};
use sherd::synth::rng::Rng;

fn shape_of(d: &DrawnProfile, axis_known: bool) -> ProfileShape {
    ProfileShape {
        outer: d.outer.clone(),
        inner: d.inner.clone(),
        mm_per_unit: d.mm_per_unit,
        axis_known,
        rim: true,
        base_complete: d.reaches_axis,
        drawn: true,
    }
}

fn read(svg: &str, name: &str) -> (DrawnProfile, Descriptor) {
    let path = std::path::PathBuf::from(name);
    let d = parse_svg_profile(svg, &path, &SvgProfileParams::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let axis = !matches!(d.axis, sherd::similar::svg::AxisSource::Assumed);
    let desc = describe(&shape_of(&d, axis), &DescriptorParams::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    (d, desc)
}

/// Top-1 and top-3 hits of classifying each query against the references (`exclude[q]`: a
/// reference index left out for query q).
fn rates(
    queries: &[(Descriptor, usize)],
    refs: &[Descriptor],
    ref_types: &[usize],
    exclude: &dyn Fn(usize) -> Option<usize>,
) -> (f64, f64, Vec<(usize, usize)>) {
    let p = DistanceParams::default();
    let mut top1 = 0usize;
    let mut top3 = 0usize;
    let mut confusions = Vec::new();
    for (k, (q, truth)) in queries.iter().enumerate() {
        let a = assign(q, refs, ref_types, &p, exclude(k), 2).expect("comparable");
        let mut ranked = vec![a.best.type_index];
        ranked.extend(a.candidates.iter().map(|c| c.type_index));
        if ranked[0] == *truth {
            top1 += 1;
        } else {
            confusions.push((*truth, ranked[0]));
        }
        if ranked.iter().take(3).any(|t| t == truth) {
            top3 += 1;
        }
    }
    let n = queries.len() as f64;
    (top1 as f64 / n, top3 as f64 / n, confusions)
}

#[test]
fn synthetic_families_independently_drawn() {
    let fams = type_families();
    let per_family = 10;
    let mut drawn: Vec<(Descriptor, usize)> = Vec::new();
    let mut crops: Vec<(Descriptor, usize, usize)> = Vec::new();
    for (f, fam) in fams.iter().enumerate() {
        for m in 0..per_family {
            let seed = 1000 * f as u64 + m as u64;
            let spec = family_member(fam, seed);
            let section = vessel_section(&spec).expect("a section");
            let style = DrawingStyle::random(seed ^ 0x5EED);
            let svg = draw_profile_svg(&section, &style, seed);
            let (_, d) = read(&svg.svg, &format!("{}-{m}.svg", fam.name));
            drawn.push((d, f));
            // A rim sherd of the same vessel, drawn by yet another hand.
            let mut rng = Rng::new(seed ^ 0xC809);
            let keep = rng.range(0.3, 0.6);
            let piece = crop_rim(&section, keep, seed);
            let svg = draw_profile_svg(&piece, &DrawingStyle::random(seed ^ 0xD0D0), seed + 7);
            let (_, d) = read(&svg.svg, &format!("{}-{m}-rim.svg", fam.name));
            crops.push((d, f, drawn.len() - 1));
        }
    }
    let refs: Vec<Descriptor> = drawn.iter().map(|x| x.0.clone()).collect();
    let types: Vec<usize> = drawn.iter().map(|x| x.1).collect();
    let (t1, t3, conf) = rates(&drawn, &refs, &types, &|k| Some(k));
    let crop_q: Vec<(Descriptor, usize)> = crops.iter().map(|c| (c.0.clone(), c.1)).collect();
    let (c1, c3, cconf) = rates(&crop_q, &refs, &types, &|k| Some(crops[k].2));
    let name = |i: usize| fams[i].name;
    println!(
        "synthetic families ({} types × {per_family}, each drawn independently): \
         leave-one-out top-1 {:.1} %, top-3 {:.1} %",
        fams.len(),
        100.0 * t1,
        100.0 * t3
    );
    for (a, b) in &conf {
        println!("  {} taken for {}", name(*a), name(*b));
    }
    println!(
        "rim sherds (30–60 % of the height, drawn independently) against the whole drawn \
         members: top-1 {:.1} %, top-3 {:.1} %",
        100.0 * c1,
        100.0 * c3
    );
    for (a, b) in &cconf {
        println!("  rim of {} taken for {}", name(*a), name(*b));
    }
    assert!(t1 >= 0.90, "leave-one-out top-1 {t1}");
    assert!(t3 >= 0.98, "leave-one-out top-3 {t3}");
    assert!(c1 >= 0.55, "rim sherds top-1 {c1}");
    assert!(c3 >= 0.80, "rim sherds top-3 {c3}");
}

#[test]
fn clustering_recovers_the_synthetic_types() {
    use sherd::similar::{Linkage, adjusted_rand_index, condensed_matrix, distance, linkage};
    let fams = type_families();
    let mut drawn: Vec<(Descriptor, usize)> = Vec::new();
    for (f, fam) in fams.iter().enumerate() {
        for m in 0..10u64 {
            let seed = 5000 + 1000 * f as u64 + m;
            let section = vessel_section(&family_member(fam, seed)).expect("a section");
            let svg = draw_profile_svg(&section, &DrawingStyle::random(seed), seed);
            let (_, d) = read(&svg.svg, &format!("{}-{m}.svg", fam.name));
            drawn.push((d, f));
        }
    }
    let p = DistanceParams::default();
    let cluster = |items: &[&(Descriptor, usize)], k: usize, how: Linkage| -> f64 {
        let m = condensed_matrix(items.len(), 10.0, |i, j| {
            distance(&items[i].0, &items[j].0, &p).unwrap_or(f64::INFINITY)
        });
        let labels = linkage(items.len(), m, how)
            .expect("a dendrogram")
            .cut_count(k);
        let truth: Vec<usize> = items.iter().map(|x| x.1).collect();
        adjusted_rand_index(&labels, &truth)
    };
    // Three well separated types (a bowl, an urn, a beaker): recovered exactly.
    let names = [
        "conical_bowl_deep",
        "biconical_urn",
        "straight_sided_beaker",
    ];
    let three: Vec<&(Descriptor, usize)> = drawn
        .iter()
        .filter(|x| names.contains(&fams[x.1].name))
        .collect();
    for how in [Linkage::Ward, Linkage::Average] {
        let ari = cluster(&three, 3, how);
        assert!((ari - 1.0).abs() < 1e-12, "{how:?}: ARI {ari}");
    }
    // All 14 types, close pairs included.
    let all: Vec<&(Descriptor, usize)> = drawn.iter().collect();
    let ward = cluster(&all, fams.len(), Linkage::Ward);
    let average = cluster(&all, fams.len(), Linkage::Average);
    println!(
        "clustering 14 synthetic types × 10 independently drawn members into 14: adjusted Rand \
         index {ward:.3} (Ward), {average:.3} (average)"
    );
    assert!(ward >= 0.8, "Ward ARI {ward}");
}

#[test]
fn terra_sigillata_references_against_distorted_copies() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let dir = data.join("profiles_2d_terra_sigillata_smoggii");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("the profiles folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 45, "the 45 type profiles");
    let mut refs = Vec::new();
    let mut originals = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("readable");
        let (d, desc) = read(&text, &f.display().to_string());
        refs.push(desc);
        originals.push(d);
    }
    let types: Vec<usize> = (0..refs.len()).collect();
    let mut full = Vec::new();
    let mut cropped = Vec::new();
    for (t, d) in originals.iter().enumerate() {
        let axis = !matches!(d.axis, sherd::similar::svg::AxisSource::Assumed);
        // The section in page coordinates: x = −r (the axis at x = 0), y = −z.
        let outline: Vec<[f64; 2]> = d.section.iter().map(|q| [-q[0], -q[1]]).collect();
        let height = d.section.iter().map(|q| q[1]).fold(0.0, f64::max);
        for k in 0..6u64 {
            let mut rng = Rng::new(77 + 1000 * t as u64 + k);
            let crop = (k >= 3).then(|| rng.range(0.3, 0.6));
            let dist = Distortion {
                noise: rng.range(0.001, 0.004) * height,
                correlation: 0.02 * height,
                scale: rng.range(0.95, 1.05),
                tilt_deg: rng.range(-1.0, 1.0),
                crop_fraction: crop,
            };
            let copy = distort_outline(&outline, axis.then_some(0.0), &dist, 5 + k);
            let xs: Vec<f64> = copy.iter().map(|q| q[0]).collect();
            let ys: Vec<f64> = copy.iter().map(|q| q[1]).collect();
            let (x0, y0) = (
                xs.iter().copied().fold(f64::INFINITY, f64::min) - 5.0,
                ys.iter().copied().fold(f64::INFINITY, f64::min) - 5.0,
            );
            let pts: Vec<String> = copy
                .iter()
                .map(|q| format!("{:.3},{:.3}", q[0] - x0, q[1] - y0))
                .collect();
            let axis_line = if axis {
                format!(
                    "<line x1=\"{ax:.3}\" y1=\"{:.3}\" x2=\"{ax:.3}\" y2=\"{:.3}\" stroke=\"black\" stroke-dasharray=\"6 2 1 2\"/>",
                    0.0,
                    ys.iter().copied().fold(f64::NEG_INFINITY, f64::max) - y0 + 5.0,
                    ax = -x0,
                )
            } else {
                String::new()
            };
            let svg = format!(
                "<svg xmlns=\"http://www.w3.org/2000/svg\"><polygon points=\"{}\"/>{axis_line}</svg>",
                pts.join(" ")
            );
            let (_, desc) = read(&svg, &format!("copy-{t}-{k}.svg"));
            if crop.is_some() {
                cropped.push((desc, t));
            } else {
                full.push((desc, t));
            }
        }
    }
    let (f1, f3, fconf) = rates(&full, &refs, &types, &|_| None);
    let (c1, c3, cconf) = rates(&cropped, &refs, &types, &|_| None);
    let name = |i: usize| {
        files[i]
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    println!(
        "terra sigillata, 45 types: whole distorted copies ({}) top-1 {:.1} %, top-3 {:.1} %; \
         rim crops (30–60 % of the height, {}) top-1 {:.1} %, top-3 {:.1} %",
        full.len(),
        100.0 * f1,
        100.0 * f3,
        cropped.len(),
        100.0 * c1,
        100.0 * c3
    );
    for (a, b) in fconf.iter().chain(&cconf) {
        println!("  {} taken for {}", name(*a), name(*b));
    }
    assert!(f1 >= 0.90, "whole copies top-1 {f1}");
    assert!(f3 >= 0.98, "whole copies top-3 {f3}");
    assert!(c1 >= 0.40, "rim crops top-1 {c1}");
    assert!(c3 >= 0.50, "rim crops top-3 {c3}");
}

/// The sample archive's vessel families: a sherd and the vessel it comes from, or two
/// vessels of one form (see sample-archive/README.md).
const FAMILIES: &[&[&str]] = &[
    &["KBS-G3-1", "KBS-G7-2", "KBS-G18-4"],
    &["KBS-G12-1", "KBS-G16-3"],
    &["KBS-G5-1", "KBS-G21-2"],
];

#[test]
fn sample_archive_similar_classify_cluster_from_the_command_line() {
    use common::{ok_json, run};
    let t = common::sample_archive();
    let a = t.path().to_str().expect("a UTF-8 path");
    ok_json(&["--archive", a, "measure", "--all", "--json"], t.path());
    // Retrieval: the nearest find of every family member is of its family.
    let mut hits = 0;
    let mut total = 0;
    for fam in FAMILIES {
        for inv in *fam {
            let v = ok_json(
                &["--archive", a, "similar", inv, "--top", "3", "--json"],
                t.path(),
            );
            assert_eq!(v["inventory_no"], *inv);
            assert_eq!(v["method"], "profile");
            let first = v["similar"][0]["inventory_no"]
                .as_str()
                .expect("a neighbour");
            let d0 = v["similar"][0]["distance"].as_f64().expect("a distance");
            let d1 = v["similar"][1]["distance"].as_f64().expect("a distance");
            assert!(d0 >= 0.0 && d0 <= d1, "{inv}: sorted distances");
            assert!(
                v["similar"][0]["differs_at"].is_object(),
                "{inv}: where they differ"
            );
            total += 1;
            if fam.contains(&first) {
                hits += 1;
            } else {
                println!("{inv}: nearest {first}");
            }
        }
    }
    println!("sample archive families: precision at 1 = {hits}/{total}");
    assert_eq!(
        hits, total,
        "every family member's nearest find is of its family"
    );
    // The sherds' parents, by the diameter distance too.
    let v = ok_json(
        &[
            "--archive",
            a,
            "similar",
            "KBS-G16-3",
            "--method",
            "diameter",
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["similar"][0]["inventory_no"], "KBS-G12-1", "by diameter");
    // The diameter distance aligns rims: a base sherd has none to align.
    let v = ok_json(
        &[
            "--archive",
            a,
            "similar",
            "KBS-G21-2",
            "--method",
            "diameter",
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["similar"].as_array().map(Vec::len), Some(0));
    assert!(v["note"].as_str().is_some_and(|n| n.contains("rim")), "{v}");
    // The list is stored with its method and parameters.
    let show = ok_json(&["--archive", a, "show", "KBS-G16-3", "--json"], t.path());
    let stored = show["similar"].as_array().expect("stored similar finds");
    assert!(
        stored
            .iter()
            .any(|s| s["method"] == "profile" && s["rank"] == 1)
    );
    assert!(stored[0]["parameters"]["distance"]["w_tangent"].is_number());
    // Its descriptor: the profile functions, scale-normalised and in mm.
    let pd = &show["profile_descriptor"];
    assert_eq!(pd["method"], "profile-functions/1");
    assert_eq!(pd["unit"], "rim_radius");
    let rim_r = pd["unit_mm"].as_f64().expect("the rim radius in mm");
    assert!((rim_r - 78.7).abs() < 1.0, "rim radius {rim_r}");
    assert_eq!(pd["r_units"][0], 1.0);
    let n = pd["r_mm"].as_array().map_or(0, Vec::len);
    assert!(n > 20 && n == pd["theta_rad"].as_array().map_or(0, Vec::len));
    // A spindle whorl is not a vessel: a clear error, no panic.
    let out = run(&["--archive", a, "similar", "KBS-G16-5"], t.path());
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no profile to compare"), "{err}");
    // Classification without types is refused with a hint.
    let out = run(&["--archive", a, "classify", "--all"], t.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no types"));
    // User types from reference finds, then every find classified.
    for (ty, refs) in [
        ("beaker", "KBS-G3-1"),
        ("jar", "KBS-G12-1"),
        ("bowl", "KBS-G9-3"),
    ] {
        let out = run(&["--archive", a, "type", "add", ty, refs], t.path());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let v = ok_json(&["--archive", a, "classify", "--all", "--json"], t.path());
    let list = v.as_array().expect("a list of objects");
    assert_eq!(list.len(), 12);
    let of = |inv: &str| {
        list.iter()
            .find(|o| o["inventory_no"] == inv)
            .unwrap_or_else(|| panic!("{inv} listed"))
    };
    for (inv, ty) in [
        ("KBS-G7-2", "beaker"),
        ("KBS-G18-4", "beaker"),
        ("KBS-G16-3", "jar"),
        ("KBS-G5-1", "bowl"),
    ] {
        let o = of(inv);
        assert_eq!(o["type"], ty, "{inv}: {o}");
        let c = o["confidence"].as_f64().expect("a confidence");
        assert!((0.0..=1.0).contains(&c), "{inv}: confidence {c}");
        let cands = o["candidates"].as_array().expect("candidates");
        assert_eq!(cands.len(), 2, "the two other types");
        assert!(
            cands
                .iter()
                .all(|c| c["type"].is_string() && c["distance"].is_number())
        );
        assert!(cands[0]["distance"].as_f64() >= o["distance"].as_f64());
    }
    assert_eq!(of("KBS-G3-1")["is_reference"], true);
    assert!(of("KBS-G16-5")["type"].is_null(), "the whorl has no type");
    // Stored, and shown in list and show.
    let l = ok_json(
        &["--archive", a, "list", "--type", "jar", "--json"],
        t.path(),
    );
    let invs: Vec<&str> = l["finds"]
        .as_array()
        .expect("finds")
        .iter()
        .filter_map(|f| f["inventory_no"].as_str())
        .collect();
    assert!(
        invs.contains(&"KBS-G16-3") && invs.contains(&"KBS-G12-1"),
        "{invs:?}"
    );
    let s = ok_json(&["--archive", a, "show", "KBS-G16-3", "--json"], t.path());
    assert_eq!(s["type"], "jar");
    assert_eq!(s["type_assignment"]["method"], "nearest-reference/profile");
    assert_eq!(s["type_assignment"]["reference_inventory_no"], "KBS-G12-1");
    // Clustering into four types keeps the user references' types.
    let c = ok_json(
        &[
            "--archive",
            a,
            "cluster",
            "--types",
            "3",
            "--linkage",
            "average",
            "--json",
        ],
        t.path(),
    );
    assert_eq!(c["types"].as_array().map(Vec::len), Some(3));
    assert_eq!(c["kept_user_references"], 3);
    let types = ok_json(&["--archive", a, "type", "list", "--json"], t.path());
    let names: Vec<&str> = types["types"]
        .as_array()
        .expect("types")
        .iter()
        .filter_map(|t| t["name"].as_str())
        .collect();
    assert!(
        names.contains(&"cluster-01") && names.contains(&"jar"),
        "{names:?}"
    );
}

#[test]
fn drawings_import_as_reference_finds() {
    use common::{ok_json, run};
    let Some(data) = common::shared_data() else {
        return;
    };
    let t = tempfile::tempdir().expect("a folder");
    let a = t.path().to_str().expect("a UTF-8 path");
    ok_json(&["init", a, "--json"], t.path());
    let dir = data.join("profiles_2d_terra_sigillata_smoggii");
    for name in ["Drag.18", "Drag.33", "Drag.37", "Niederbieber104"] {
        let f = dir.join(format!("{name}.svg"));
        let v = ok_json(
            &[
                "--archive",
                a,
                "import-profile",
                f.to_str().expect("a path"),
                "--type",
                name,
                "--json",
            ],
            t.path(),
        );
        let r = &v["imported"][0];
        assert_eq!(r["inventory_no"], name);
        assert!(
            r["mm_per_unit"].is_null(),
            "no absolute scale in these drawings"
        );
        assert_eq!(r["type_name"], name);
    }
    // A distorted copy of Drag.37 (drawn larger, shifted) is classified as Drag.37.
    let text = std::fs::read_to_string(dir.join("Drag.37.svg")).expect("readable");
    let copy = text
        .replacen(
            "<polyline",
            "<g transform=\"translate(40 12) scale(1.3)\"><polyline",
            1,
        )
        .replacen("/>", "/></g>", 1);
    let copy_path = t.path().join("sherd-1234.svg");
    std::fs::write(&copy_path, copy).expect("written");
    ok_json(
        &[
            "--archive",
            a,
            "import-profile",
            copy_path.to_str().expect("a path"),
            "--json",
        ],
        t.path(),
    );
    let v = ok_json(
        &["--archive", a, "classify", "sherd-1234", "--json"],
        t.path(),
    );
    assert_eq!(v[0]["type"], "Drag.37", "{v}");
    let show = ok_json(&["--archive", a, "show", "sherd-1234", "--json"], t.path());
    assert_eq!(show["state"], "drawing");
    assert_eq!(show["drawings"][0]["axis"], "floor_cut");
    let stored = t
        .path()
        .join(show["drawings"][0]["file"].as_str().expect("a file"));
    assert!(stored.is_file(), "the original is kept in the archive");
    // `verify` checks drawings like scans.
    let v = ok_json(&["--archive", a, "verify", "--json"], t.path());
    assert_eq!(v["problems"].as_array().map(Vec::len), Some(0), "{v}");
    let mut perms = std::fs::metadata(&stored).expect("a file").permissions();
    #[allow(clippy::permissions_set_readonly_false)]
    perms.set_readonly(false);
    std::fs::set_permissions(&stored, perms).expect("writable for the test");
    std::fs::write(&stored, "<svg xmlns=\"http://www.w3.org/2000/svg\"/>").expect("tampered");
    let out = run(&["--archive", a, "verify"], t.path());
    assert!(!out.status.success(), "a changed drawing is reported");
    std::fs::write(&stored, std::fs::read(&copy_path).expect("the copy")).expect("restored");
    // A broken drawing: one clear message naming the file, nothing recorded.
    let before = ok_json(&["--archive", a, "list", "--json"], t.path())["count"].clone();
    let bad = t.path().join("broken.svg");
    std::fs::write(
        &bad,
        "<svg xmlns=\"http://www.w3.org/2000/svg\"><path d=\"M 10 20 L x\"/></svg>",
    )
    .expect("written");
    let out = run(
        &[
            "--archive",
            a,
            "import-profile",
            bad.to_str().expect("a path"),
        ],
        t.path(),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.svg"), "{err}");
    let after = ok_json(&["--archive", a, "list", "--json"], t.path())["count"].clone();
    assert_eq!(before, after, "nothing recorded for the broken drawing");
}
