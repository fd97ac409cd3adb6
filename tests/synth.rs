//! Tests of the synthetic generator and the sample archive.
//!
//! `cargo test --release --test synth -- --ignored regenerate` rewrites `sample-archive/`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use sha2::{Digest, Sha256};

use sherd::mesh::Mesh;
use sherd::synth::{self, SampleKind, Truth};

fn archive_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive")
}

/// Closed and consistently oriented: every directed edge once, its reverse once.
fn edge_report(mesh: &Mesh) -> (usize, usize) {
    let mut count: BTreeMap<(u32, u32), u32> = BTreeMap::new();
    for t in &mesh.triangles {
        for e in 0..3 {
            *count.entry((t[e], t[(e + 1) % 3])).or_default() += 1;
        }
    }
    let duplicated = count.values().filter(|&&c| c > 1).count();
    let unmatched = count
        .keys()
        .filter(|&&(a, b)| !count.contains_key(&(b, a)))
        .count();
    (duplicated, unmatched)
}

fn assert_watertight(name: &str, mesh: &Mesh) {
    let (dup, unmatched) = edge_report(mesh);
    assert_eq!(dup, 0, "{name}: directed edges used twice");
    assert_eq!(
        unmatched, 0,
        "{name}: edges without an oppositely oriented twin"
    );
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        assert!(
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
            "{name}: degenerate index"
        );
        for &i in t {
            used[i as usize] = true;
        }
    }
    assert!(used.iter().all(|&u| u), "{name}: unreferenced vertices");
}

/// Enclosed volume by the divergence theorem.
fn mesh_volume(mesh: &Mesh) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn mesh_area(mesh: &Mesh) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
        .sum()
}

fn euler_characteristic(mesh: &Mesh) -> i64 {
    let mut edges: Vec<(u32, u32)> = Vec::new();
    for t in &mesh.triangles {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            edges.push((a.min(b), a.max(b)));
        }
    }
    edges.sort_unstable();
    edges.dedup();
    mesh.positions.len() as i64 - edges.len() as i64 + mesh.triangles.len() as i64
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

// ---------------------------------------------------------------------------------------
// Preview (manual): sections and shaded views as PNG in $TMPDIR/synth-preview.

fn render(mesh: &Mesh, view: DMat3, px: u32) -> image::GrayImage {
    let pts: Vec<DVec3> = mesh.positions.iter().map(|p| view * *p).collect();
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &pts {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let scale = (px as f64 - 20.0) / (hi.x - lo.x).max(hi.y - lo.y);
    let mut img = image::GrayImage::from_pixel(px, px, image::Luma([255]));
    let mut zb = vec![f64::NEG_INFINITY; (px * px) as usize];
    let light = DVec3::new(-0.5, 0.6, 0.8).normalize();
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| pts[i as usize]);
        let n = (b - a).cross(c - a).normalize_or_zero();
        if n.z <= 0.0 {
            continue;
        }
        let shade = (40.0 + 200.0 * n.dot(light).max(0.0)) as u8;
        let to = |p: DVec3| {
            (
                10.0 + (p.x - lo.x) * scale,
                px as f64 - 10.0 - (p.y - lo.y) * scale,
            )
        };
        let (pa, pb, pc) = (to(a), to(b), to(c));
        let minx = pa.0.min(pb.0).min(pc.0).floor().max(0.0) as u32;
        let maxx = pa.0.max(pb.0).max(pc.0).ceil().min(px as f64 - 1.0) as u32;
        let miny = pa.1.min(pb.1).min(pc.1).floor().max(0.0) as u32;
        let maxy = pa.1.max(pb.1).max(pc.1).ceil().min(px as f64 - 1.0) as u32;
        let area = (pb.0 - pa.0) * (pc.1 - pa.1) - (pb.1 - pa.1) * (pc.0 - pa.0);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in miny..=maxy {
            for x in minx..=maxx {
                let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = ((pb.0 - fx) * (pc.1 - fy) - (pb.1 - fy) * (pc.0 - fx)) / area;
                let w1 = ((pc.0 - fx) * (pa.1 - fy) - (pc.1 - fy) * (pa.0 - fx)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a.z + w1 * b.z + w2 * c.z;
                let k = (y * px + x) as usize;
                if z > zb[k] {
                    zb[k] = z;
                    img.put_pixel(x, y, image::Luma([shade]));
                }
            }
        }
    }
    img
}

fn draw_section(truth: &Truth, px: u32) -> image::GrayImage {
    let mut img = image::GrayImage::from_pixel(px, px, image::Luma([255]));
    let sec: Vec<[f64; 2]> = match &truth.sherd {
        Some(s) => s.preserved_section_mm.clone(),
        None => truth.section_mm.clone(),
    };
    let all: Vec<[f64; 2]> = truth.section_mm.iter().chain(&sec).copied().collect();
    let rmax = all.iter().map(|p| p[0]).fold(0.0, f64::max);
    let zmin = all.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let zmax = all.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    let scale = (px as f64 - 20.0) / rmax.max(zmax - zmin);
    let mut plot = |pts: &[[f64; 2]], v: u8| {
        for w in pts.windows(2) {
            let steps = 400;
            for k in 0..=steps {
                let t = k as f64 / steps as f64;
                let r = w[0][0] + (w[1][0] - w[0][0]) * t;
                let z = w[0][1] + (w[1][1] - w[0][1]) * t;
                let x = (10.0 + r * scale) as u32;
                let y = (px as f64 - 10.0 - (z - zmin) * scale) as u32;
                if x < px && y < px {
                    img.put_pixel(x, y, image::Luma([v]));
                }
            }
        }
    };
    plot(&truth.section_mm, 160);
    plot(&sec, 0);
    img
}

#[test]
#[ignore = "writes preview images for manual inspection"]
fn preview() {
    let out = std::env::temp_dir().join("synth-preview");
    std::fs::create_dir_all(&out).unwrap();
    for f in synth::sample_finds() {
        let t0 = std::time::Instant::now();
        let s = f.generate().unwrap();
        let dt = t0.elapsed();
        let inv = s.truth.pose.rotation_matrix().transpose();
        let mut m = s.mesh.clone();
        let tr = s.truth.pose.translation();
        for p in &mut m.positions {
            *p = inv * (*p - tr);
        }
        // Side view: x right, z up, looking along +y; tilted 20° to see the inside.
        let tilt = DMat3::from_rotation_x(-70f64.to_radians());
        let a = render(&m, tilt, 600);
        let b = render(&m, tilt * DMat3::from_rotation_z(90f64.to_radians()), 600);
        let mut both = image::GrayImage::new(1200, 600);
        image::imageops::replace(&mut both, &a, 0, 0);
        image::imageops::replace(&mut both, &b, 600, 0);
        both.save(out.join(format!("{}-view.png", f.inventory_no)))
            .unwrap();
        draw_section(&s.truth, 700)
            .save(out.join(format!("{}-section.png", f.inventory_no)))
            .unwrap();
        let ideal = f.ideal().generate().unwrap();
        let ev = mesh_volume(&ideal.mesh) / ideal.truth.volume_mm3 - 1.0;
        let ea = ideal
            .truth
            .surface_area_mm2
            .map(|a| mesh_area(&ideal.mesh) / a - 1.0);
        println!(
            "{:10} ideal: volume rel err {ev:+.2e}, area rel err {ea:?}",
            f.inventory_no
        );
        println!(
            "{:10} {:14} tris {:7} verts {:7} {:?} vol {:.0} cap {:?} H {:.1} rim {:?}",
            f.inventory_no,
            f.object_type,
            s.mesh.triangles.len(),
            s.mesh.positions.len(),
            dt,
            s.truth.volume_mm3,
            s.truth.capacity_ml,
            s.truth.height_mm,
            s.truth.rim_diameter_mm
        );
    }
}

// ---------------------------------------------------------------------------------------
// The sample archive.

#[test]
#[ignore = "rewrites sample-archive/ (run after changing the generator)"]
fn regenerate() {
    let t0 = std::time::Instant::now();
    let summary = synth::write_sample_archive(&archive_dir()).unwrap();
    println!("wrote {} finds in {:?}", summary.finds.len(), t0.elapsed());
    for f in &summary.finds {
        println!(
            "{:10} {:14} {:7} triangles {:7} vertices {:9} bytes",
            f.inventory_no, f.object_type, f.triangles, f.vertices, f.scan_bytes
        );
    }
    println!("total {} bytes", summary.total_scan_bytes);
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn sample_archive_is_what_the_generator_writes() {
    let tmp = tempfile::tempdir().unwrap();
    let summary = synth::write_sample_archive(tmp.path()).unwrap();
    assert_eq!(summary.finds.len(), 12);
    let repo = archive_dir();
    let hint =
        "sample-archive/ is stale: run `cargo test --release --test synth -- --ignored regenerate`";
    for sub in ["source", "truth"] {
        let fresh = files_under(&tmp.path().join(sub));
        let stored = files_under(&repo.join(sub));
        let names = |v: &[PathBuf]| -> Vec<String> {
            v.iter()
                .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(names(&fresh), names(&stored), "{hint}");
        for (a, b) in fresh.iter().zip(&stored) {
            let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
            assert!(x == y, "{} differs; {hint}", b.display());
        }
    }
    let m1 = std::fs::read(tmp.path().join("manifest.csv")).unwrap();
    let m2 = std::fs::read(repo.join("manifest.csv")).unwrap();
    assert!(m1 == m2, "manifest.csv differs; {hint}");
    // The summary matches the files.
    for f in &summary.finds {
        let bytes = std::fs::read(tmp.path().join(&f.scan)).unwrap();
        assert_eq!(bytes.len() as u64, f.scan_bytes);
        assert_eq!(sha256_hex(&bytes), f.scan_sha256);
    }
}

#[test]
fn archive_sizes_and_counts() {
    let repo = archive_dir();
    let mut total = 0u64;
    let mut n = 0;
    for p in files_under(&repo.join("source")) {
        let bytes = std::fs::read(&p).unwrap();
        total += bytes.len() as u64;
        n += 1;
        // Face count from the PLY header equals the truth's triangle count, within bounds.
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(2000)]).into_owned();
        let faces: usize = head
            .lines()
            .find_map(|l| l.strip_prefix("element face "))
            .and_then(|x| x.trim().parse().ok())
            .unwrap();
        let inv = p.file_stem().unwrap().to_string_lossy().into_owned();
        let truth: Truth = serde_json::from_slice(
            &std::fs::read(repo.join("truth").join(format!("{inv}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(truth.triangle_count, faces, "{inv}");
        assert!(
            (50_000..=300_000).contains(&faces),
            "{inv}: {faces} triangles"
        );
        assert_eq!(truth.inventory_no.as_deref(), Some(inv.as_str()));
        assert_eq!(
            truth.scan_file.as_deref(),
            Some(format!("source/{inv}.ply").as_str())
        );
    }
    assert_eq!(n, 12);
    assert!(
        total <= 25 * 1024 * 1024,
        "archive scans total {total} bytes"
    );
}

#[test]
fn manifest_is_importable() {
    let repo = archive_dir();
    let mut rdr = csv::Reader::from_path(repo.join("manifest.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(&header[..9], sherd::catalogue::MANIFEST_COLUMNS);
    assert!(header.len() > 9, "extra free-attribute columns");
    let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 12);
    let mut empty_units = 0;
    let mut types = Vec::new();
    for r in &rows {
        let scan = repo.join(&r[6]);
        assert!(scan.is_file(), "{} missing", scan.display());
        types.push(r[5].to_string());
        if r[7].is_empty() {
            empty_units += 1;
            // The unit guess (extent > 10 → mm) must be right for this one.
            let truth: Truth = serde_json::from_slice(
                &std::fs::read(repo.join("truth").join(format!("{}.json", &r[0]))).unwrap(),
            )
            .unwrap();
            assert!(truth.max_diameter_mm > 10.0 && truth.height_mm > 10.0);
        } else {
            assert_eq!(&r[7], "mm");
        }
    }
    assert_eq!(empty_units, 1);
    for t in [
        "beaker",
        "bowl",
        "jar",
        "cup",
        "carinated bowl",
        "plate",
        "sherd",
        "spindle whorl",
    ] {
        assert!(types.iter().any(|x| x == t), "no {t}");
    }
    assert_eq!(types.iter().filter(|x| *x == "beaker").count(), 2);
    assert!(types.iter().filter(|x| *x == "sherd").count() >= 3);
}

// ---------------------------------------------------------------------------------------
// Geometry and truth.

#[test]
fn exact_finds_are_watertight_with_the_truth_volume() {
    for f in synth::sample_finds() {
        let s = f.ideal().generate().unwrap();
        let name = f.inventory_no;
        assert_watertight(name, &s.mesh);
        assert!(s.truth.watertight && s.truth.holes.is_empty());
        let v = mesh_volume(&s.mesh);
        let rel = (v - s.truth.volume_mm3).abs() / s.truth.volume_mm3;
        assert!(rel < 0.005, "{name}: mesh {v} truth {}", s.truth.volume_mm3);
        // Tighter than required: the mesh only loses the polygonal chord area.
        assert!(rel < 0.001, "{name}: relative volume error {rel}");
        let genus_zero = !matches!(f.kind, SampleKind::Whorl(_))
            && !matches!(&f.kind, SampleKind::Vessel(v) if v.handle.is_some());
        let chi = euler_characteristic(&s.mesh);
        assert_eq!(
            chi,
            if genus_zero { 2 } else { 0 },
            "{name}: Euler characteristic"
        );
        if let Some(a) = s.truth.surface_area_mm2 {
            let am = mesh_area(&s.mesh);
            assert!(
                (am - a).abs() / a < 0.01,
                "{name}: area mesh {am} truth {a}"
            );
        }
    }
}

#[test]
fn scanned_finds_keep_their_truth() {
    for f in synth::sample_finds() {
        let s = f.generate().unwrap();
        let t = &s.truth;
        let name = f.inventory_no;
        assert_eq!(!t.holes.is_empty(), !t.watertight, "{name}");
        let (dup, unmatched) = edge_report(&s.mesh);
        assert_eq!(dup, 0, "{name}");
        assert_eq!(
            unmatched > 0,
            !t.holes.is_empty(),
            "{name}: holes leave open edges"
        );
        assert!(
            t.noise_sigma_mm >= 0.02 && t.noise_sigma_mm <= 0.05,
            "{name}"
        );
        // The pose: back in the vessel frame the base is at z = 0 and the top at the height.
        let pose = &t.pose;
        let r = pose.rotation_matrix();
        assert!((r.determinant() - 1.0).abs() < 1e-5);
        let axis = DVec3::from_array(t.axis_direction);
        assert!((axis - r * DVec3::Z).length() < 1e-5);
        assert!((DVec3::from_array(t.axis_point_mm) - pose.translation()).length() < 1e-5);
        let local: Vec<DVec3> = s
            .mesh
            .positions
            .iter()
            .map(|p| pose.to_vessel(*p))
            .collect();
        let zmin = local.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let zmax = local.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
        let tol = 6.0 * t.noise_sigma_mm + 0.01;
        if let Some(sh) = &t.sherd {
            assert!(
                (zmin - sh.preserved_z_range_mm[0]).abs() < tol,
                "{name}: zmin {zmin}"
            );
            assert!(
                (zmax - sh.preserved_z_range_mm[1]).abs() < tol,
                "{name}: zmax {zmax}"
            );
        } else {
            assert!(zmin.abs() < tol, "{name}: base at z = {zmin}");
            assert!(
                (zmax - t.height_mm).abs() < tol,
                "{name}: top {zmax} vs {}",
                t.height_mm
            );
        }
        // The axis is on z: the mid-height ring is centred on it (no handle).
        let has_handle = t
            .decorations
            .iter()
            .any(|d| matches!(d, synth::Decoration::Handle { .. }));
        if t.sherd.is_none() && !has_handle {
            let band: Vec<&DVec3> = local
                .iter()
                .filter(|p| p.z > 0.3 * t.height_mm && p.z < 0.7 * t.height_mm)
                .collect();
            let c = band.iter().fold(DVec3::ZERO, |a, p| a + **p) / band.len() as f64;
            assert!(c.x.hypot(c.y) < 0.3, "{name}: mid-height centroid {c:?}");
        }
    }
}

#[test]
fn pose_is_a_pure_rigid_motion() {
    let mut spec = synth::VesselSpec::test_pot();
    spec.realism.random_pose = true;
    spec.realism.max_offset_mm = 50.0;
    let posed = synth::vessel(&spec, 99).unwrap();
    let plain = synth::vessel(&spec.ideal(), 99).unwrap();
    assert_eq!(posed.mesh.triangles, plain.mesh.triangles);
    for (p, q) in posed.mesh.positions.iter().zip(&plain.mesh.positions) {
        assert!((posed.truth.pose.to_vessel(*p) - *q).length() < 1e-5);
    }
    let t = posed.truth.pose.translation();
    assert!(t.length() > 1.0 && t.abs().max_element() <= 50.0);
}

#[test]
fn generation_is_deterministic() {
    let finds = synth::sample_finds();
    for f in [&finds[1], &finds[5], &finds[9], &finds[11]] {
        let a = f.generate().unwrap();
        let b = f.generate().unwrap();
        assert_eq!(
            sha256_hex(&a.ply_bytes(&[])),
            sha256_hex(&b.ply_bytes(&[])),
            "{}",
            f.inventory_no
        );
        assert_eq!(a.truth_json().unwrap(), b.truth_json().unwrap());
    }
    // Different seeds give different noise.
    let mut spec = synth::VesselSpec::test_bowl();
    spec.realism = synth::Realism::scan();
    let a = synth::vessel(&spec, 1).unwrap();
    let b = synth::vessel(&spec, 2).unwrap();
    assert_ne!(a.ply_bytes(&[]), b.ply_bytes(&[]));
}

#[test]
fn cylinder_cup_has_exact_truth() {
    use synth::{BaseSpec, LipShape, ProfilePoint, VesselSpec};
    let spec = VesselSpec {
        outer: vec![ProfilePoint::new(50.0, 0.0), ProfilePoint::new(50.0, 100.0)],
        thickness: vec![[0.0, 5.0]],
        base: BaseSpec::Flat { thickness_mm: 5.0 },
        lip: LipShape::Flat,
        ..VesselSpec::test_bowl()
    };
    let s = synth::vessel(&spec, 0).unwrap();
    let t = &s.truth;
    let pi = std::f64::consts::PI;
    assert!((t.height_mm - 100.0).abs() < 1e-9);
    assert!((t.rim_diameter_mm.unwrap() - 100.0).abs() < 1e-9);
    assert!((t.rim_inner_diameter_mm.unwrap() - 90.0).abs() < 1e-6);
    assert!((t.base_diameter_mm.unwrap() - 100.0).abs() < 1e-9);
    assert!((t.max_diameter_mm - 100.0).abs() < 1e-9);
    let v = pi * (50.0f64.powi(2) * 100.0 - 45.0f64.powi(2) * 95.0);
    assert!((t.volume_mm3 - v).abs() < 1e-3, "{} vs {v}", t.volume_mm3);
    let cap = pi * 45.0f64.powi(2) * 95.0 / 1000.0;
    assert!((t.capacity_ml.unwrap() - cap).abs() < 1e-5);
    for w in &t.wall_thickness_samples {
        if w.z_mm > 5.0 {
            assert!((w.thickness_mm - 5.0).abs() < 1e-6, "{w:?}");
        }
    }
    let area = pi * 50.0f64.powi(2)
        + 2.0 * pi * 50.0 * 100.0
        + 2.0 * pi * 45.0 * 95.0
        + pi * 45.0f64.powi(2)
        + pi * (50.0f64.powi(2) - 45.0f64.powi(2));
    assert!((t.surface_area_mm2.unwrap() - area).abs() < 1e-3);
    assert_watertight("cylinder cup", &s.mesh);
    assert!((mesh_volume(&s.mesh) - v).abs() / v < 1e-3);
}

#[test]
fn noise_has_the_requested_sigma() {
    let mut spec = synth::VesselSpec::test_bowl();
    let exact = synth::vessel(&spec, 5).unwrap();
    spec.realism.noise_sigma_mm = 0.04;
    let noisy = synth::vessel(&spec, 5).unwrap();
    let n = exact.mesh.positions.len() as f64;
    let ms: f64 = exact
        .mesh
        .positions
        .iter()
        .zip(&noisy.mesh.positions)
        .map(|(a, b)| (*a - *b).length_squared())
        .sum::<f64>()
        / n;
    assert!((ms.sqrt() - 0.04).abs() < 0.002, "rms {}", ms.sqrt());
}

#[test]
fn sherds_record_what_they_preserve() {
    let finds = synth::sample_finds();
    let rim = finds
        .iter()
        .find(|f| f.inventory_no == "KBS-G16-3")
        .unwrap();
    let t = rim.generate().unwrap().truth;
    let sh = t.sherd.as_ref().unwrap();
    assert!(sh.has_rim);
    let frac = t.rim_fraction.unwrap();
    // 70° nominal, breaks wave by up to ±3° each.
    assert!((frac * 360.0 - 70.0).abs() <= 6.0 + 1e-9, "{frac}");
    assert!((frac * 360.0 - sh.preserved_angle_deg).abs() < 1e-4);
    let body = finds
        .iter()
        .find(|f| f.inventory_no == "KBS-G18-4")
        .unwrap();
    let t = body.generate().unwrap().truth;
    assert_eq!(t.rim_fraction, Some(0.0));
    assert!(
        t.decorations
            .iter()
            .any(|d| matches!(d, synth::Decoration::Dots { count, .. } if *count > 5))
    );
    assert!(
        t.decorations
            .iter()
            .filter(|d| matches!(d, synth::Decoration::Groove { .. }))
            .count()
            == 2
    );
}

#[test]
fn shapes_are_closed() {
    for (name, m) in [
        ("icosphere", synth::icosphere(10.0, 4)),
        ("uv sphere", synth::uv_sphere(10.0, 32, 64)),
        ("torus", synth::torus(30.0, 8.0, 96, 48)),
        ("cylinder", synth::cylinder(10.0, 30.0, 64, 10, true)),
        (
            "frustum",
            synth::cone_frustum(10.0, 4.0, 30.0, 64, 10, true),
        ),
    ] {
        assert_watertight(name, &m);
        assert!(mesh_volume(&m) > 0.0, "{name}");
    }
    let (r, t) = synth::random_rigid_motion(3);
    let mut m = synth::icosphere(5.0, 2);
    synth::apply_rigid_motion(&mut m, r, t);
    assert!(
        m.positions
            .iter()
            .all(|p| ((*p - t).length() - 5.0).abs() < 1e-9)
    );
    synth::add_normal_noise(&mut m, 0.01, 4);
    assert!(
        m.positions
            .iter()
            .all(|p| ((*p - t).length() - 5.0).abs() < 0.08)
    );
}

#[test]
fn scans_load_with_the_right_unit_guess() {
    use sherd::mesh::io::{LoadOptions, load};
    let f = synth::sample_finds()
        .into_iter()
        .find(|f| f.units.is_none())
        .unwrap();
    let s = f.generate().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("scan.ply");
    std::fs::write(&path, s.ply_bytes(&[])).unwrap();
    let scan = load(&path, &LoadOptions::default()).unwrap();
    assert!(scan.units_guessed);
    assert_eq!(scan.units, sherd::mesh::Units::Mm);
    assert_eq!(scan.mesh.triangles, s.mesh.triangles);
    assert_eq!(scan.mesh.positions, s.mesh.positions);
}

#[test]
fn invalid_specs_are_errors_not_panics() {
    use synth::{HandleSpec, SherdSpec, VesselSpec};
    let mut v = VesselSpec::test_bowl();
    v.handle = Some(HandleSpec {
        z_upper_mm: 69.9,
        z_lower_mm: 1.0,
        angle_deg: 0.0,
        projection_mm: 20.0,
        thickness_mm: 6.0,
        width_mm: 12.0,
    });
    assert!(synth::vessel(&v, 1).is_err(), "handle on the lip");
    let mut v = VesselSpec::test_bowl();
    v.grooves.push(synth::Groove {
        z_mm: 500.0,
        width_mm: 1.0,
        depth_mm: 0.3,
    });
    assert!(synth::vessel(&v, 1).is_err(), "groove off the wall");
    let s = SherdSpec {
        vessel: VesselSpec::test_bowl(),
        theta_start_deg: 0.0,
        width_deg: 60.0,
        z_min_mm: 200.0,
        z_max_mm: 300.0,
        r_min_mm: 0.0,
        break_amplitude_deg: 0.0,
        resolution: synth::Resolution::default(),
        realism: synth::Realism::none(),
    };
    assert!(synth::sherd(&s, 1).is_err(), "empty sherd");
    let s = SherdSpec {
        z_min_mm: -1.0,
        z_max_mm: 20.0,
        ..s
    };
    assert!(synth::sherd(&s, 1).is_err(), "base sherd through the axis");
    let s = SherdSpec {
        r_min_mm: 10.0,
        ..s
    };
    let ok = synth::sherd(&s, 1).unwrap();
    assert_watertight("base sherd", &ok.mesh);
    let v = mesh_volume(&ok.mesh);
    assert!((v - ok.truth.volume_mm3).abs() / v < 1e-3);
}
