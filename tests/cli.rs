//! The `sherd` binary end to end: init, import, list, show, inspect, errors, concurrency,
//! and the shipped sample archive.

mod common;
use common::{ok_json, run, shared_data, sherd};

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde_json::Value;
use sherd::mesh::Mesh;

/// A closed cylinder-like prism (n sides, radius r, height h) in the given unit scale.
fn prism(n: u32, r: f64, h: f64) -> Mesh {
    let mut positions = Vec::new();
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        positions.push(DVec3::new(r * a.cos(), r * a.sin(), 0.0));
    }
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        positions.push(DVec3::new(r * a.cos(), r * a.sin(), h));
    }
    positions.push(DVec3::new(0.0, 0.0, 0.0));
    positions.push(DVec3::new(0.0, 0.0, h));
    let (cb, ct) = (2 * n, 2 * n + 1);
    let mut triangles = Vec::new();
    for k in 0..n {
        let k1 = (k + 1) % n;
        triangles.push([k, k1, n + k1]);
        triangles.push([k, n + k1, n + k]);
        triangles.push([cb, k1, k]);
        triangles.push([ct, n + k, n + k1]);
    }
    Mesh {
        positions,
        triangles,
        ..Mesh::default()
    }
}

fn write_ply(path: &Path, mesh: &Mesh) {
    let f = std::fs::File::create(path).unwrap();
    sherd::mesh::io::ply::write_binary(std::io::BufWriter::new(f), mesh, &[], &[]).unwrap();
}

#[test]
fn inspect_json_has_exactly_the_documented_keys_and_true_values() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("prism.ply");
    // radius 0.05 m, height 0.1 m: guessed as metres
    let mesh = prism(64, 0.05, 0.1);
    write_ply(&p, &mesh);
    let v = ok_json(
        &["inspect", p.to_str().unwrap(), "--quick", "--json"],
        t.path(),
    );
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort_unstable();
    let mut want = vec![
        "file",
        "format",
        "sha256",
        "vertices",
        "faces",
        "units",
        "units_guessed",
        "bbox_min_mm",
        "bbox_max_mm",
        "surface_area_mm2",
        "volume_mm3",
        "watertight",
        "boundary_loops",
        "components",
        "non_manifold_edges",
        "degenerate_faces",
        "mean_edge_mm",
    ];
    want.sort_unstable();
    assert_eq!(keys, want);
    assert_eq!(v["format"], "ply_binary_le");
    assert_eq!(v["vertices"], 130);
    assert_eq!(v["faces"], 256);
    assert_eq!(v["units"], "m");
    assert_eq!(v["units_guessed"], true);
    assert_eq!(v["watertight"], true);
    assert_eq!(v["components"], 1);
    assert_eq!(v["boundary_loops"], 0);
    assert_eq!(v["non_manifold_edges"], 0);
    assert_eq!(v["degenerate_faces"], 0);
    assert_eq!(
        v["sha256"].as_str().unwrap(),
        sherd::import::file_sha256(&p).unwrap()
    );
    // volume of a regular 64-gon prism: n/2 r² sin(2π/n) h, in mm
    let (r, h, n) = (50.0f64, 100.0f64, 64.0f64);
    let vol = n / 2.0 * r * r * (std::f64::consts::TAU / n).sin() * h;
    let got = v["volume_mm3"].as_f64().unwrap();
    assert!((got - vol).abs() < 1e-6 * vol, "{got} vs {vol}");
    let zmax = v["bbox_max_mm"][2].as_f64().unwrap();
    assert!((zmax - 100.0).abs() < 1e-9);
    // without --quick: the orientation, measurements and profile are added
    let full = ok_json(&["inspect", p.to_str().unwrap(), "--json"], t.path());
    let mut keys: Vec<&str> = full
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    keys.sort_unstable();
    let mut more = want.clone();
    more.extend([
        "shape",
        "orientation",
        "measurements",
        "quantities",
        "profile",
        "preparation",
        "flags",
        "analysis",
    ]);
    more.sort_unstable();
    assert_eq!(keys, more);
    // a closed prism along z: the axis is z, the base at z = 0, the height 100 mm
    let o = &full["orientation"];
    assert!(o["axis_direction"][2].as_f64().unwrap() > 0.9999, "{o}");
    assert!(o["base_point_mm"][2].as_f64().unwrap().abs() < 1e-3, "{o}");
    let m = &full["measurements"];
    assert!(
        (m["height_mm"].as_f64().unwrap() - 100.0).abs() < 1e-3,
        "{m}"
    );
    // explicit units override the guess
    let v = ok_json(
        &["inspect", p.to_str().unwrap(), "--units", "cm", "--json"],
        t.path(),
    );
    assert_eq!(v["units"], "cm");
    assert_eq!(v["units_guessed"], false);
    assert!((v["bbox_max_mm"][2].as_f64().unwrap() - 1.0).abs() < 1e-9);
}

#[test]
fn errors_are_one_clear_message_and_a_nonzero_exit() {
    let t = tempfile::tempdir().unwrap();
    let bad = t.path().join("broken.ply");
    std::fs::write(&bad, b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    let out = run(&["inspect", bad.to_str().unwrap(), "--json"], t.path());
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.ply"), "{err}");
    assert!(err.contains("out of range"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    // the cause is said once, not repeated by the error chain
    assert_eq!(err.matches("out of range").count(), 1, "{err}");

    let out = run(&["list"], t.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a sherd archive"));

    let out = run(&["inspect", "nope.ply", "--units", "inch"], t.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("inch"));

    let out = run(&["inspect", "does-not-exist.ply"], t.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("does-not-exist.ply"));
}

#[test]
fn init_import_list_show_roundtrip_with_archive_flag_and_env() {
    let t = tempfile::tempdir().unwrap();
    let arch = t.path().join("arch");
    let src = t.path().join("incoming");
    std::fs::create_dir_all(&src).unwrap();
    write_ply(&src.join("bowl.ply"), &prism(48, 60.0, 40.0));
    write_ply(&src.join("cup.ply"), &prism(40, 35.0, 70.0));
    std::fs::write(
        src.join("finds.csv"),
        "inventory_no,site,context,period,material,object_type,scan,units,description,excavator\n\
         HB-1,Hallstatt Hill,Grave 3,Ha A1,ceramic,bowl,bowl.ply,mm,Shallow bowl,M. Weber\n\
         HB-2,Hallstatt Hill,Grave 4,Ha B,ceramic,cup,cup.ply,mm,Cup with handle,M. Weber\n\
         HB-3,River Ford,Pit 1,Ha B,bronze,pin,,,Pin without scan,\n",
    )
    .unwrap();
    let v = ok_json(&["init", arch.to_str().unwrap(), "--json"], t.path());
    assert_eq!(v["schema_version"], sherd::catalogue::schema_version());
    let a = arch.to_str().unwrap();
    let m = src.join("finds.csv");
    let v = ok_json(
        &[
            "--archive",
            a,
            "import",
            "--manifest",
            m.to_str().unwrap(),
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["created"], 3);
    assert_eq!(v["failed"], 0);
    // again: unchanged
    let v = ok_json(
        &[
            "--archive",
            a,
            "import",
            "--manifest",
            m.to_str().unwrap(),
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["unchanged"], 3);

    let out = sherd()
        .args(["list", "--json", "--period", "ha b"])
        .env("SHERD_ARCHIVE", &arch)
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["count"], 2);
    let invs: Vec<&str> = v["finds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["inventory_no"].as_str().unwrap())
        .collect();
    assert_eq!(invs, ["HB-2", "HB-3"]);
    assert_eq!(v["finds"][0]["triangles"], 160);
    assert_eq!(v["finds"][0]["state"], "imported");
    assert_eq!(v["finds"][1]["state"], "no_scan");

    let v = ok_json(
        &["--archive", a, "list", "--json", "-q", "handle"],
        t.path(),
    );
    assert_eq!(v["count"], 1);
    let v = ok_json(
        &["--archive", a, "list", "--json", "--site", "ford"],
        t.path(),
    );
    assert_eq!(v["finds"][0]["inventory_no"], "HB-3");
    let v = ok_json(
        &[
            "--archive",
            a,
            "list",
            "--json",
            "--sort",
            "triangles",
            "--desc",
        ],
        t.path(),
    );
    assert_eq!(v["finds"][0]["inventory_no"], "HB-1");

    // show by inventory number and by id
    let v = ok_json(&["--archive", a, "show", "HB-1", "--json"], t.path());
    assert_eq!(v["site"], "Hallstatt Hill");
    assert_eq!(v["attributes"]["excavator"], "M. Weber");
    let scan = &v["scans"][0];
    assert_eq!(scan["units"], "mm");
    assert_eq!(scan["faces"], 192);
    assert_eq!(scan["watertight"], true);
    let file = arch.join(scan["file"].as_str().unwrap());
    assert_eq!(
        std::fs::read(file).unwrap(),
        std::fs::read(src.join("bowl.ply")).unwrap()
    );
    let id = v["id"].as_i64().unwrap().to_string();
    let v2 = ok_json(&["--archive", a, "show", &id, "--json"], t.path());
    assert_eq!(v2["inventory_no"], "HB-1");
    let out = run(&["--archive", a, "show", "HB-99"], t.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("HB-99"));

    // the human forms work too
    let out = run(&["--archive", a, "list"], t.path());
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("HB-2"));
    let out = run(&["--archive", a, "show", "HB-2"], t.path());
    assert!(String::from_utf8_lossy(&out.stdout).contains("Cup with handle"));
    let out = run(&["--archive", a, "verify"], t.path());
    assert!(out.status.success());
}

#[test]
fn import_with_a_bad_row_exits_nonzero_and_names_the_line() {
    let t = tempfile::tempdir().unwrap();
    let arch = t.path().join("arch");
    write_ply(&t.path().join("a.ply"), &prism(16, 20.0, 30.0));
    std::fs::write(
        t.path().join("m.csv"),
        "inventory_no,site,context,period,material,object_type,scan,units,description\n\
         X-1,S,C,P,ceramic,bowl,a.ply,mm,ok\n\
         X-2,S,C,P,ceramic,bowl,a.ply,furlong,bad unit\n",
    )
    .unwrap();
    ok_json(&["init", arch.to_str().unwrap(), "--json"], t.path());
    let out = run(
        &[
            "--archive",
            arch.to_str().unwrap(),
            "import",
            "--manifest",
            "m.csv",
        ],
        t.path(),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("m.csv:3"), "{err}");
    assert!(err.contains("furlong"), "{err}");
    let v = ok_json(
        &["--archive", arch.to_str().unwrap(), "list", "--json"],
        t.path(),
    );
    assert_eq!(v["count"], 1);
}

#[test]
fn two_processes_importing_into_one_archive_both_succeed() {
    let t = tempfile::tempdir().unwrap();
    let arch = t.path().join("arch");
    ok_json(&["init", arch.to_str().unwrap(), "--json"], t.path());
    let mut dirs = Vec::new();
    for p in 0..2 {
        let d = t.path().join(format!("batch{p}"));
        std::fs::create_dir_all(&d).unwrap();
        let mut csv = String::from("inventory_no,site,scan,units\n");
        for i in 0..15 {
            let name = format!("P{p}-{i:02}.ply");
            write_ply(
                &d.join(&name),
                &prism(12 + i, 20.0 + i as f64 + p as f64 * 0.5, 30.0),
            );
            csv.push_str(&format!("P{p}-{i:02},Site {p},{name},mm\n"));
        }
        std::fs::write(d.join("m.csv"), csv).unwrap();
        dirs.push(d);
    }
    let children: Vec<_> = dirs
        .iter()
        .map(|d| {
            sherd()
                .args([
                    "--archive",
                    arch.to_str().unwrap(),
                    "import",
                    "--manifest",
                    d.join("m.csv").to_str().unwrap(),
                    "--json",
                ])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in children {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["created"], 15);
    }
    let v = ok_json(
        &["--archive", arch.to_str().unwrap(), "list", "--json"],
        t.path(),
    );
    assert_eq!(v["count"], 30);
    let out = run(&["--archive", arch.to_str().unwrap(), "verify"], t.path());
    assert!(out.status.success());
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_sample_archive_builds_into_a_full_catalogue() {
    let t = tempfile::tempdir().unwrap();
    let sample = repo().join("sample-archive");
    let manifest = sample.join("manifest.csv");
    assert!(manifest.is_file(), "sample-archive/manifest.csv is missing");
    let arch = t.path().join("arch");
    ok_json(&["init", arch.to_str().unwrap(), "--json"], t.path());
    let v = ok_json(
        &[
            "--archive",
            arch.to_str().unwrap(),
            "import",
            "--manifest",
            manifest.to_str().unwrap(),
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["failed"], 0, "{v:#}");
    let n = v["created"].as_u64().unwrap();
    assert!((10..=16).contains(&n), "{n} finds");
    let v = ok_json(
        &["--archive", arch.to_str().unwrap(), "list", "--json"],
        t.path(),
    );
    for f in v["finds"].as_array().unwrap() {
        let tri = f["triangles"].as_u64().unwrap();
        assert!((50_000..=300_000).contains(&tri), "{f}");
        assert_eq!(f["state"], "imported");
    }
    let types: std::collections::BTreeSet<String> = v["finds"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f["object_type"].as_str().map(str::to_string))
        .collect();
    assert!(types.len() >= 6, "{types:?}");
}

/// `sherd measure` on the built sample archive: every find measured and stored with its
/// provenance, a second run skips them all, values match the recorded truth, and `show`
/// reports them.
#[test]
fn measure_stores_results_with_provenance_and_skips_up_to_date_finds() {
    let t = tempfile::tempdir().unwrap();
    let sample = repo().join("sample-archive");
    let arch = t.path().join("arch");
    let a = arch.to_str().unwrap();
    ok_json(&["init", a, "--json"], t.path());
    let manifest = sample.join("manifest.csv");
    ok_json(
        &[
            "--archive",
            a,
            "import",
            "--manifest",
            manifest.to_str().unwrap(),
            "--json",
        ],
        t.path(),
    );
    let v = ok_json(&["--archive", a, "measure", "--all", "--json"], t.path());
    assert_eq!(v["failed"], 0, "{v:#}");
    assert_eq!(v["measured"], 12);
    let finds = v["finds"].as_array().unwrap();
    let g3 = finds
        .iter()
        .find(|f| f["inventory_no"] == "KBS-G3-1")
        .unwrap();
    let truth: Value =
        serde_json::from_slice(&std::fs::read(sample.join("truth/KBS-G3-1.json")).unwrap())
            .unwrap();
    let rim = g3["measurements"]["rim_diameter_mm"].as_f64().unwrap();
    let want = truth["rim_diameter_mm"].as_f64().unwrap();
    assert!((rim - want).abs() < 0.5, "{rim} vs {want}");
    assert_eq!(g3["shape"], "complete_vessel");
    // the second run finds everything up to date
    let v = ok_json(&["--archive", a, "measure", "--all", "--json"], t.path());
    assert_eq!(v["measured"], 0);
    assert_eq!(v["up_to_date"], 12);
    // stored with provenance
    let d = ok_json(&["--archive", a, "show", "KBS-G3-1", "--json"], t.path());
    let ms = d["measurements"].as_array().unwrap();
    let rim_row = ms
        .iter()
        .find(|m| m["quantity"] == "rim_diameter_mm")
        .unwrap();
    assert_eq!(rim_row["unit"], "mm");
    assert_eq!(rim_row["software_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(rim_row["input_sha256"], d["scans"][0]["sha256"]);
    assert!(rim_row["uncertainty"].as_f64().is_some());
    assert!(
        rim_row["parameters"]["profile"]["angles"]
            .as_u64()
            .is_some()
    );
    let an = &d["analyses"][0];
    assert_eq!(an["kind"], "measure");
    assert!(an["result"]["orientation"]["axis_direction"].is_array());
    assert_eq!(d["state"], "measured");
    // --force measures again; a find that does not exist is an error naming it
    let v = ok_json(
        &["--archive", a, "measure", "KBS-G3-1", "--force", "--json"],
        t.path(),
    );
    assert_eq!(v["measured"], 1);
    let out = run(&["--archive", a, "measure", "NO-SUCH-FIND"], t.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("NO-SUCH-FIND"));
    // a modified original is reported, not measured, and the rest goes on
    let scan = d["scans"][0]["file"].as_str().unwrap();
    let path = arch.join(scan);
    let mut perm = std::fs::metadata(&path).unwrap().permissions();
    #[allow(clippy::permissions_set_readonly_false)]
    perm.set_readonly(false);
    std::fs::set_permissions(&path, perm).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    // the lowest mantissa byte of the first vertex coordinate: still a valid file
    let header = b"end_header\n";
    let at = bytes
        .windows(header.len())
        .position(|w| w == header)
        .unwrap()
        + header.len();
    bytes[at] ^= 1;
    std::fs::write(&path, bytes).unwrap();
    // (without --force too: the up-to-date check reads the original again)
    let out = run(
        &["--archive", a, "measure", "KBS-G3-1", "KBS-G5-1"],
        t.path(),
    );
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sha256"), "{err}");
    assert!(err.contains("0 measured, 1 up to date"), "{err}");
    // the find is listed as failed
    let d = ok_json(&["--archive", a, "show", "KBS-G3-1", "--json"], t.path());
    assert_eq!(d["state"], "failed");
    // curvature refuses to write over an original or into the originals folder
    let out = run(
        &[
            "curvature",
            path.to_str().unwrap(),
            "-o",
            path.to_str().unwrap(),
        ],
        t.path(),
    );
    assert!(!out.status.success());
    let beside = path.with_file_name("curvature.ply");
    let out = run(
        &[
            "curvature",
            path.to_str().unwrap(),
            "-o",
            beside.to_str().unwrap(),
        ],
        t.path(),
    );
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("originals folder"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!beside.exists());
}

#[test]
fn real_scans_import_with_companions_warnings_and_point_clouds() {
    let Some(data) = shared_data() else { return };
    let t = tempfile::tempdir().unwrap();
    let arch = t.path().join("arch");
    ok_json(&["init", arch.to_str().unwrap(), "--json"], t.path());
    let ramekin = data.join("vessels_gso/glazed_rim_porcelain_ramekin.obj");
    let bowl = data.join("vessels_gso/red_bowl.obj");
    let pot1 = data.join("sherds_pointclouds_aafr/Pot_obj1.ply");
    let v = ok_json(
        &[
            "--archive",
            arch.to_str().unwrap(),
            "import",
            "--units",
            "m",
            ramekin.to_str().unwrap(),
            bowl.to_str().unwrap(),
            pot1.to_str().unwrap(),
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["created"], 3, "{v:#}");
    let items = v["items"].as_array().unwrap();
    // red_bowl names model.mtl, which is not there: a warning, not an error
    let bowl_item = items
        .iter()
        .find(|i| i["inventory_no"] == "red_bowl")
        .unwrap();
    let warnings = bowl_item["warnings"].to_string();
    assert!(warnings.contains("model.mtl"), "{warnings}");
    // the point cloud is said to be one
    let pot_item = items
        .iter()
        .find(|i| i["inventory_no"] == "Pot_obj1")
        .unwrap();
    assert!(
        pot_item["warnings"].to_string().contains("point cloud"),
        "{pot_item}"
    );

    let v = ok_json(
        &[
            "--archive",
            arch.to_str().unwrap(),
            "show",
            "glazed_rim_porcelain_ramekin",
            "--json",
        ],
        t.path(),
    );
    let scan = &v["scans"][0];
    assert_eq!(scan["vertices"], 8307);
    assert_eq!(scan["faces"], 16274);
    assert_eq!(scan["units"], "m");
    assert_eq!(scan["units_guessed"], false);
    // the MTL and its texture were copied beside the original, unchanged
    let copy = arch.join(scan["file"].as_str().unwrap());
    let dir = copy.parent().unwrap();
    for companion in ["glazed_rim_porcelain_ramekin.mtl", "texture.png"] {
        let got = std::fs::read(dir.join(companion)).unwrap();
        let want = std::fs::read(data.join("vessels_gso").join(companion)).unwrap();
        assert!(got == want, "{companion} differs");
    }
    // size in mm: a ramekin of roughly 9 cm
    let w = scan["bbox_max_mm"][0].as_f64().unwrap() - scan["bbox_min_mm"][0].as_f64().unwrap();
    assert!((50.0..150.0).contains(&w), "{w}");

    let v = ok_json(
        &[
            "--archive",
            arch.to_str().unwrap(),
            "show",
            "Pot_obj1",
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["scans"][0]["point_cloud"], true);
    assert_eq!(v["scans"][0]["vertices"], 50000);
    assert_eq!(v["scans"][0]["faces"], 0);
    let out = run(&["--archive", arch.to_str().unwrap(), "verify"], t.path());
    assert!(out.status.success());
}

#[test]
fn an_import_killed_midway_leaves_whole_finds_and_resumes() {
    let t = tempfile::tempdir().unwrap();
    let arch = t.path().join("arch");
    ok_json(&["init", arch.to_str().unwrap(), "--json"], t.path());
    let src = t.path().join("src");
    std::fs::create_dir_all(&src).unwrap();
    let n = 60;
    let mut csv = String::from("inventory_no,site,scan,units\n");
    for i in 0..n {
        let name = format!("K-{i:03}.ply");
        // big enough that the import takes a while
        write_ply(&src.join(&name), &prism(2000 + i, 30.0 + i as f64, 50.0));
        csv.push_str(&format!("K-{i:03},Kill site,{name},mm\n"));
    }
    std::fs::write(src.join("m.csv"), csv).unwrap();
    let args = [
        "--archive",
        arch.to_str().unwrap(),
        "import",
        "--manifest",
        src.join("m.csv").to_str().unwrap().to_string().leak(),
        "--json",
    ];
    let mut child = sherd()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // kill it (SIGKILL) once some finds are in
    let start = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(20));
        let v = ok_json(
            &["--archive", arch.to_str().unwrap(), "list", "--json"],
            t.path(),
        );
        let count = v["count"].as_u64().unwrap();
        if count >= 3 || start.elapsed().as_secs() > 60 {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();

    // whatever got in is whole: every find has its scan, every scan its verified original
    let v = ok_json(
        &["--archive", arch.to_str().unwrap(), "list", "--json"],
        t.path(),
    );
    let partial = v["count"].as_u64().unwrap();
    eprintln!("killed after {partial} of {n} finds");
    assert!(partial >= 3 && partial < n as u64, "{partial}");
    for f in v["finds"].as_array().unwrap() {
        assert_eq!(f["state"], "imported", "{f}");
        assert!(f["triangles"].as_u64().unwrap() > 0);
    }
    let out = run(&["--archive", arch.to_str().unwrap(), "verify"], t.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // running the import again completes it without redoing what is there
    let v = ok_json(&args, t.path());
    assert_eq!(v["failed"], 0, "{v:#}");
    assert_eq!(
        v["created"].as_u64().unwrap() + v["unchanged"].as_u64().unwrap(),
        n as u64
    );
    assert!(v["unchanged"].as_u64().unwrap() >= partial);
    let v = ok_json(
        &["--archive", arch.to_str().unwrap(), "list", "--json"],
        t.path(),
    );
    assert_eq!(v["count"], n);
}

#[test]
fn synth_command_rewrites_the_sample_archive_byte_for_byte() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("regen");
    let v = ok_json(&["synth", out.to_str().unwrap(), "--json"], t.path());
    let finds = v["finds"].as_array().unwrap();
    assert_eq!(finds.len(), 12);
    let sample = repo().join("sample-archive");
    for rel in [
        "manifest.csv",
        "source/KBS-G12-2.ply",
        "truth/KBS-G16-3.json",
    ] {
        let a = std::fs::read(out.join(rel)).unwrap();
        let b = std::fs::read(sample.join(rel)).unwrap();
        assert!(a == b, "{rel} differs from the shipped sample archive");
    }
}

#[test]
fn curvature_command_writes_the_input_vertices_with_k1_k2() {
    let t = tempfile::tempdir().unwrap();
    let input = t.path().join("sphere.ply");
    // R = 50 mm, written in centimetres: the output keeps the file's coordinates
    let sphere = sherd::synth::icosphere(5.0, 4);
    write_ply(&input, &sphere);
    let output = t.path().join("k.ply");
    let v = ok_json(
        &[
            "curvature",
            input.to_str().unwrap(),
            "--units",
            "cm",
            "-o",
            output.to_str().unwrap(),
            "--json",
        ],
        t.path(),
    );
    assert_eq!(v["units"], "cm");
    assert_eq!(v["vertices"], sphere.positions.len());
    let bytes = std::fs::read(&output).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains("input_sha256"), "{header}");
    let props: Vec<(&str, usize)> = header
        .lines()
        .filter_map(|l| l.strip_prefix("property "))
        .take_while(|l| !l.starts_with("list"))
        .map(|l| {
            let mut it = l.split_whitespace();
            let ty = it.next().unwrap();
            let name = it.next().unwrap();
            (name, if ty == "double" { 8 } else { 4 })
        })
        .collect();
    let stride: usize = props.iter().map(|p| p.1).sum();
    let offset = |name: &str| {
        props
            .iter()
            .take_while(|p| p.0 != name)
            .map(|p| p.1)
            .sum::<usize>()
    };
    let (ok1, ok2, ox) = (offset("k1"), offset("k2"), offset("x"));
    let f32_at = |i: usize, o: usize| {
        let s = end + i * stride + o;
        f32::from_le_bytes(bytes[s..s + 4].try_into().unwrap()) as f64
    };
    for (i, p) in sphere.positions.iter().enumerate() {
        let s = end + i * stride + ox;
        let x = f64::from_le_bytes(bytes[s..s + 8].try_into().unwrap());
        assert_eq!(x, p.x, "vertex {i} moved");
        for k in [f32_at(i, ok1), f32_at(i, ok2)] {
            assert!(
                (k - 0.02).abs() < 0.02 * 0.02,
                "vertex {i}: k = {k}, want 1/50 mm"
            );
        }
    }
    let out = run(
        &[
            "curvature",
            input.to_str().unwrap(),
            "--scale-mm=-1",
            "-o",
            output.to_str().unwrap(),
        ],
        t.path(),
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("scale"));
}
