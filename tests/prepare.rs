//! Tests of mesh preparation (`sherd::mesh::prepare`): welding, degenerate faces, orientation
//! and hole filling, against analytic shapes, the synthetic finds and the sample archive.
//!
//! `cargo test --release --test prepare -- --ignored --nocapture` runs the timing on a
//! 100k-triangle vessel.

use std::path::Path;

use glam::DVec3;

use sherd::mesh::Mesh;
use sherd::mesh::prepare::{LeftReason, PrepareParams, Prepared, prepare};
use sherd::mesh::stats::MeshStats;
use sherd::mesh::topology;
use sherd::synth::{self, SampleKind, VesselSpec};

/// Signed volume (positive for outward-facing closed surfaces).
fn signed_volume(m: &Mesh) -> f64 {
    let o = m
        .bbox()
        .map(|(lo, hi)| (lo + hi) * 0.5)
        .unwrap_or(DVec3::ZERO);
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize] - o);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// The project's deterministic generator, with the call these tests use.
struct Rng(sherd::synth::rng::Rng);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(sherd::synth::rng::Rng::new(seed))
    }
    fn unit(&mut self) -> f64 {
        self.0.uniform()
    }
}

/// The filled faces are exactly the last `filled_faces` faces and all marked.
fn check_marks(p: &Prepared) {
    assert_eq!(p.filled.len(), p.mesh.triangles.len());
    let marked = p.filled.iter().filter(|&&f| f).count();
    assert_eq!(marked, p.report.filled_faces);
    let first = p.mesh.triangles.len() - p.report.filled_faces;
    assert!(p.filled[first..].iter().all(|&f| f));
    assert!(p.filled[..first].iter().all(|&f| !f));
}

#[test]
fn sphere_holes_are_filled_and_faired() {
    let r = 20.0;
    let full = synth::icosphere(r, 5);
    let v_full = MeshStats::compute(&full).volume_mm3.unwrap();
    let mut holed = full.clone();
    let holes = synth::punch_holes(&mut holed, 4, [2.0, 3.5], 7, &|_| true);
    assert_eq!(holes.len(), 4);
    let before = MeshStats::compute(&holed);
    assert_eq!(before.boundary_loops, 4);

    let p = prepare(&holed, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.boundary_loops, 4);
    assert_eq!(p.report.holes_filled, 4, "{:?}", p.report.holes_left);
    assert!(p.report.holes_left.is_empty());
    assert!(p.report.filled_faces > 0);
    assert!(p.report.added_vertices > 0);
    check_marks(&p);
    let s = MeshStats::compute(&p.mesh);
    assert!(s.watertight);
    assert_eq!(s.boundary_loops, 0);
    assert_eq!(s.non_manifold_edges, 0);
    let v = s.volume_mm3.unwrap();
    let err = (v - v_full).abs() / v_full;
    // Radial deviation of the new vertices after fairing.
    let n0 = holed.positions.len();
    let dev = p.mesh.positions[n0..]
        .iter()
        .map(|q| (q.length() - r).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "sphere R={r}: volume error {:.4} %, max radial deviation {:.4} mm ({:.3} % of R), \
         {} faces / {} vertices added",
        100.0 * err,
        dev,
        100.0 * dev / r,
        p.report.filled_faces,
        p.report.added_vertices
    );
    assert!(err < 0.005, "volume error {err}");
    assert!(dev < 0.01 * r, "deviation {dev}");
    assert!(signed_volume(&p.mesh) > 0.0);
    // Edge lengths of the patch are close to the surrounding ones (refinement).
    let mean = before.mean_edge_mm;
    for (t, _) in p.mesh.triangles.iter().zip(&p.filled).filter(|(_, f)| **f) {
        for k in 0..3 {
            let l =
                p.mesh.positions[t[k] as usize].distance(p.mesh.positions[t[(k + 1) % 3] as usize]);
            assert!(l < 3.0 * mean, "patch edge {l} vs mean {mean}");
        }
    }
    // The input positions are unchanged in the output.
    assert_eq!(&p.mesh.positions[..n0], &holed.positions[..]);
}

/// Max radial deviation of the vertices added to a sphere of radius `r`, with `n0` old vertices.
fn radial_deviation(p: &Prepared, n0: usize, r: f64) -> f64 {
    p.mesh.positions[n0..]
        .iter()
        .map(|q| (q.length() - r).abs())
        .fold(0.0, f64::max)
}

#[test]
fn spherical_cap_hole_of_15_degrees() {
    // The oracle of the reference notes: a cap of angular radius 15° cut from a sphere.
    let r = 10.0;
    let mut m = synth::icosphere(r, 5);
    let cos15 = 15f64.to_radians().cos();
    let pos = m.positions.clone();
    m.triangles.retain(|t| {
        let c = (pos[t[0] as usize] + pos[t[1] as usize] + pos[t[2] as usize]) / 3.0;
        c.normalize().z < cos15
    });
    let v_full = MeshStats::compute(&synth::icosphere(r, 5))
        .volume_mm3
        .unwrap();
    let params = PrepareParams {
        max_hole_perimeter_mm: 100.0,
        ..PrepareParams::default()
    };
    let p = prepare(&m, &params).unwrap();
    assert_eq!(p.report.holes_filled, 1, "{:?}", p.report.holes_left);
    let faired = radial_deviation(&p, m.positions.len(), r);
    let flat = prepare(
        &m,
        &PrepareParams {
            fair: false,
            ..params.clone()
        },
    )
    .unwrap();
    let unfaired = radial_deviation(&flat, m.positions.len(), r);
    let v = MeshStats::compute(&p.mesh).volume_mm3.unwrap();
    eprintln!(
        "15° cap on R={r}: {} new vertices, max radial deviation {:.4} mm faired ({:.3} % of R), \
         {:.4} mm unfaired; volume error {:.4} %",
        p.report.added_vertices,
        faired,
        100.0 * faired / r,
        unfaired,
        100.0 * (v - v_full).abs() / v_full
    );
    assert!(faired < 0.01 * r, "{faired}");
    assert!(faired < 0.25 * unfaired);
    assert!((v - v_full).abs() / v_full < 0.005);
}

#[test]
fn without_refinement_the_patch_only_triangulates() {
    let mut m = synth::icosphere(10.0, 4);
    synth::punch_holes(&mut m, 2, [1.0, 1.5], 3, &|_| true);
    let params = PrepareParams {
        refine: false,
        ..PrepareParams::default()
    };
    let p = prepare(&m, &params).unwrap();
    assert_eq!(p.report.holes_filled, 2);
    assert_eq!(p.report.added_vertices, 0);
    assert_eq!(p.mesh.positions.len(), m.positions.len());
    assert!(MeshStats::compute(&p.mesh).watertight);
}

#[test]
fn open_cylinder_keeps_its_mouths() {
    let mut m = synth::cylinder(20.0, 40.0, 128, 40, false);
    let holes = synth::punch_holes(&mut m, 3, [1.5, 3.0], 11, &|_| true);
    let n_holes = holes.len();
    assert!(n_holes >= 2);
    let p = prepare(&m, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.boundary_loops, 2 + n_holes);
    assert_eq!(p.report.holes_filled, n_holes);
    assert_eq!(p.report.holes_left.len(), 2);
    assert!(
        p.report
            .holes_left
            .iter()
            .all(|h| h.vertices == 128 && h.perimeter_mm > 120.0)
    );
    check_marks(&p);
    let s = MeshStats::compute(&p.mesh);
    assert_eq!(s.boundary_loops, 2);
    assert_eq!(s.non_manifold_edges, 0);
    let e = topology::edge_summary(&p.mesh.positions, &p.mesh.triangles);
    assert_eq!(e.inconsistent_edges, 0);
    // The new vertices stay near the cylinder.
    let dev = p.mesh.positions[m.positions.len()..]
        .iter()
        .map(|q| (q.truncate().length() - 20.0).abs())
        .fold(0.0, f64::max);
    eprintln!("open cylinder R=20: max radial deviation of new vertices {dev:.4} mm");
    assert!(dev < 0.005 * 20.0, "{dev}");
}

#[test]
fn sherd_like_cap_border_is_not_filled() {
    // A spherical cap (an open surface like a one-sided sherd scan) with a short border.
    let sphere = synth::icosphere(10.0, 4);
    let centroid_z = |t: &[u32; 3]| {
        t.iter()
            .map(|&i| sphere.positions[i as usize].z)
            .sum::<f64>()
            / 3.0
    };
    let mut cap = Mesh {
        positions: sphere.positions.clone(),
        triangles: sphere
            .triangles
            .iter()
            .copied()
            .filter(|t| centroid_z(t) > 6.0)
            .collect(),
        ..Mesh::default()
    };
    let tri_z: Vec<f64> = cap.triangles.iter().map(&centroid_z).collect();
    let holes = synth::punch_holes(&mut cap, 1, [1.0, 1.2], 5, &|t| tri_z[t] > 8.8);
    assert_eq!(holes.len(), 1);
    // Even with a perimeter limit above the border's length, the border stays open.
    let params = PrepareParams {
        max_hole_perimeter_mm: 200.0,
        ..PrepareParams::default()
    };
    let p = prepare(&cap, &params).unwrap();
    assert_eq!(p.report.boundary_loops, 2);
    assert_eq!(p.report.holes_filled, 1);
    assert_eq!(p.report.holes_left.len(), 1);
    assert_eq!(p.report.holes_left[0].reason, LeftReason::Border);
    assert_eq!(MeshStats::compute(&p.mesh).boundary_loops, 1);
    // The original orientation (outward) is kept on an open surface.
    assert_eq!(p.report.flipped_faces, 0);
}

fn holed_vessel(spec: &VesselSpec, holes: usize, seed: u64) -> (Mesh, Mesh, usize) {
    let mut s = spec.ideal();
    s.realism.holes = holes;
    s.realism.hole_radius_mm = [0.6, 1.6];
    let holed = synth::vessel(&s, seed).unwrap();
    let ideal = synth::vessel(&spec.ideal(), seed).unwrap();
    let n = holed.truth.holes.len();
    (holed.mesh, ideal.mesh, n)
}

#[test]
fn synthetic_vessels_are_closed_again() {
    for (name, spec) in [
        ("bowl", VesselSpec::test_bowl()),
        ("pot", VesselSpec::test_pot()),
    ] {
        let (holed, ideal, n) = holed_vessel(&spec, 6, 42);
        assert!(n >= 3, "{name}: {n} holes");
        let v_ideal = MeshStats::compute(&ideal).volume_mm3.unwrap();
        let p = prepare(&holed, &PrepareParams::default()).unwrap();
        assert_eq!(
            p.report.holes_filled, n,
            "{name}: {:?}",
            p.report.holes_left
        );
        assert!(p.report.holes_left.is_empty());
        assert_eq!(p.report.components, 1);
        check_marks(&p);
        let s = MeshStats::compute(&p.mesh);
        assert!(s.watertight, "{name}");
        let err = (s.volume_mm3.unwrap() - v_ideal).abs() / v_ideal;
        eprintln!("{name}: {n} holes, volume error {:.5} %", 100.0 * err);
        assert!(err < 1e-3, "{name}: {err}");
    }
}

#[test]
fn synthetic_sherd_holes_are_filled() {
    let finds = synth::sample_finds();
    let Some(SampleKind::Sherd(spec)) = finds
        .iter()
        .map(|f| &f.kind)
        .find(|k| matches!(k, SampleKind::Sherd(_)))
    else {
        panic!("no sherd in the sample finds");
    };
    let mut s = spec.ideal();
    s.realism.holes = 3;
    let holed = synth::sherd(&s, 9).unwrap();
    let n = holed.truth.holes.len();
    assert!(n >= 1);
    let p = prepare(&holed.mesh, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.holes_filled, n, "{:?}", p.report.holes_left);
    let st = MeshStats::compute(&p.mesh);
    assert!(st.watertight);
    assert_eq!(st.boundary_loops, 0);
}

#[test]
fn sample_archive_scans_with_holes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive");
    for name in ["KBS-G7-2", "KBS-G14-2"] {
        let truth: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("truth/{name}.json"))).unwrap(),
        )
        .unwrap();
        let n = truth["holes"].as_array().unwrap().len();
        let scan = sherd::mesh::io::load(
            &dir.join(format!("source/{name}.ply")),
            &sherd::mesh::io::LoadOptions::default(),
        )
        .unwrap();
        let p = prepare(&scan.mesh, &PrepareParams::default()).unwrap();
        assert_eq!(p.report.boundary_loops, n, "{name}");
        assert_eq!(p.report.holes_filled, n, "{name}");
        let s = MeshStats::compute(&p.mesh);
        assert!(s.watertight, "{name}");
        let v_truth = truth["volume_mm3"].as_f64().unwrap();
        let err = (s.volume_mm3.unwrap() - v_truth).abs() / v_truth;
        eprintln!(
            "{name}: {n} holes filled, volume vs truth {:.3} %",
            100.0 * err
        );
        assert!(err < 0.01, "{name}: {err}");
    }
}

#[test]
fn random_flips_are_made_consistent_and_outward() {
    let sphere = synth::icosphere(5.0, 3);
    let torus = synth::torus(30.0, 6.0, 64, 24);
    let mut m = sphere.clone();
    let off = m.positions.len() as u32;
    m.positions
        .extend(torus.positions.iter().map(|p| *p + DVec3::X * 100.0));
    m.triangles
        .extend(torus.triangles.iter().map(|t| t.map(|i| i + off)));
    let v_want = signed_volume(&m);
    assert!(v_want > 0.0);
    let mut rng = Rng::new(17);
    let mut flipped = 0;
    for t in &mut m.triangles {
        if rng.unit() < 0.2 {
            t.swap(1, 2);
            flipped += 1;
        }
    }
    let p = prepare(&m, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.flipped_faces, flipped);
    assert_eq!(p.report.components, 2);
    assert_eq!(p.report.holes_filled, 0);
    let e = topology::edge_summary(&p.mesh.positions, &p.mesh.triangles);
    assert_eq!(e.inconsistent_edges, 0);
    assert!(MeshStats::compute(&p.mesh).watertight);
    assert!((signed_volume(&p.mesh) - v_want).abs() < 1e-9 * v_want);

    // Wholly inside out: every face turns.
    let mut inv = sphere.clone();
    for t in &mut inv.triangles {
        t.swap(1, 2);
    }
    let p = prepare(&inv, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.flipped_faces, inv.triangles.len());
    assert_eq!(p.mesh.triangles, sphere.triangles);
}

#[test]
fn inside_out_holed_sphere_is_filled_and_turned() {
    let mut m = synth::icosphere(10.0, 4);
    synth::punch_holes(&mut m, 2, [1.0, 1.5], 21, &|_| true);
    for t in &mut m.triangles {
        t.swap(1, 2);
    }
    let p = prepare(&m, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.holes_filled, 2);
    assert_eq!(p.report.flipped_faces, m.triangles.len());
    assert!(MeshStats::compute(&p.mesh).watertight);
    assert!(signed_volume(&p.mesh) > 0.0);
}

fn soup(m: &Mesh) -> Mesh {
    let mut out = Mesh::default();
    for t in &m.triangles {
        let base = out.positions.len() as u32;
        out.positions
            .extend(t.iter().map(|&i| m.positions[i as usize]));
        out.triangles.push([base, base + 1, base + 2]);
    }
    out
}

#[test]
fn triangle_soup_welds_back() {
    let m = synth::icosphere(10.0, 3);
    let s = soup(&m);
    let p = prepare(&s, &PrepareParams::default()).unwrap();
    assert_eq!(p.mesh.positions.len(), m.positions.len());
    assert_eq!(
        p.report.welded_vertices,
        s.positions.len() - m.positions.len()
    );
    assert_eq!(p.vertex_map.len(), s.positions.len());
    for (v, &o) in p.vertex_map.iter().enumerate() {
        assert_eq!(p.mesh.positions[o as usize], s.positions[v]);
    }
    let st = MeshStats::compute(&p.mesh);
    assert!(st.watertight);
    assert_eq!(p.report.holes_filled, 0);

    // Jittered by up to 1 µm: exact welding leaves the soup, a tolerance welds it.
    let mut rng = Rng::new(5);
    let mut jit = s.clone();
    for q in &mut jit.positions {
        *q += DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5) * 2e-3;
    }
    let p = prepare(&jit, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.welded_vertices, 0);
    let params = PrepareParams {
        weld_tolerance_mm: 0.01,
        ..PrepareParams::default()
    };
    let p = prepare(&jit, &params).unwrap();
    assert_eq!(p.mesh.positions.len(), m.positions.len());
    assert!(MeshStats::compute(&p.mesh).watertight);
}

#[test]
fn degenerate_faces_are_dropped() {
    let mut m = synth::icosphere(1.0, 2);
    let nf = m.triangles.len();
    let n = m.positions.len() as u32;
    // A collinear vertex on the segment 0–1.
    let mid = (m.positions[0] + m.positions[1]) * 0.5;
    m.positions.push(mid);
    m.triangles.push([0, 0, 1]);
    m.triangles.push([0, 1, n]);
    m.triangles.push([0, 1, n + 7]);
    let p = prepare(&m, &PrepareParams::default()).unwrap();
    assert_eq!(p.report.dropped_degenerate_faces, 3);
    assert_eq!(p.mesh.triangles.len(), nf);
    assert!(MeshStats::compute(&p.mesh).watertight);
}

#[test]
fn odd_inputs_do_not_panic() {
    let params = PrepareParams::default();
    let p = prepare(&Mesh::default(), &params).unwrap();
    assert!(p.mesh.positions.is_empty() && p.mesh.triangles.is_empty());
    assert_eq!(p.report.components, 0);

    let cloud = Mesh {
        positions: vec![DVec3::ZERO, DVec3::X, DVec3::X],
        ..Mesh::default()
    };
    let p = prepare(&cloud, &params).unwrap();
    assert!(p.mesh.is_point_cloud());
    assert_eq!(p.mesh.positions.len(), 2);
    assert_eq!(p.vertex_map, vec![0, 1, 1]);

    // A fin: three faces on one edge.
    let fin = Mesh {
        positions: vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(0.5, 1.0, 0.0),
            DVec3::new(0.5, -1.0, 0.0),
            DVec3::new(0.5, 0.0, 1.0),
        ],
        triangles: vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]],
        ..Mesh::default()
    };
    let p = prepare(&fin, &params).unwrap();
    assert_eq!(p.report.non_manifold_edges, 1);
    assert_eq!(p.mesh.triangles.len() - p.report.filled_faces, 3);

    // A single triangle, two triangles sharing a vertex (bow tie).
    let bow = Mesh {
        positions: vec![
            DVec3::ZERO,
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(-1.0, 1.0, 0.0),
            DVec3::new(-1.0, -1.0, 0.0),
        ],
        triangles: vec![[0, 2, 1], [0, 3, 4]],
        ..Mesh::default()
    };
    let p = prepare(&bow, &params).unwrap();
    assert_eq!(p.report.boundary_loops, 2);
    assert_eq!(p.report.components, 1);

    // Errors, not panics.
    let bad = Mesh {
        positions: vec![DVec3::new(f64::NAN, 0.0, 0.0)],
        ..Mesh::default()
    };
    assert!(prepare(&bad, &params).is_err());
    let neg = PrepareParams {
        weld_tolerance_mm: -1.0,
        ..PrepareParams::default()
    };
    assert!(prepare(&Mesh::default(), &neg).is_err());
}

#[test]
fn deterministic_across_runs_and_threads() {
    let (holed, _, _) = holed_vessel(&VesselSpec::test_pot(), 6, 3);
    let a = prepare(&holed, &PrepareParams::default()).unwrap();
    let b = prepare(&holed, &PrepareParams::default()).unwrap();
    assert_eq!(a, b);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let c = pool.install(|| prepare(&holed, &PrepareParams::default()).unwrap());
    assert_eq!(a, c);
    // The report serialises.
    let json = serde_json::to_string(&a.report).unwrap();
    assert!(json.contains("\"holes_filled\""));
    let params: PrepareParams = serde_json::from_str("{\"fair\": false}").unwrap();
    assert!(!params.fair && params.refine);
}

#[test]
#[ignore = "timing; run in release"]
fn timing_100k_vessel() {
    let mut spec = VesselSpec::test_pot();
    spec.resolution.edge_mm = 1.5;
    let (holed, _, n) = holed_vessel(&spec, 10, 1);
    let t0 = std::time::Instant::now();
    let p = prepare(&holed, &PrepareParams::default()).unwrap();
    let dt = t0.elapsed();
    eprintln!(
        "prepare: {} triangles, {} holes filled of {n}, {} faces added, {:.1} ms",
        holed.triangles.len(),
        p.report.holes_filled,
        p.report.filled_faces,
        dt.as_secs_f64() * 1e3
    );
    // The O(n³) triangulation alone on a wavy circular hole.
    for n in [50usize, 100, 200] {
        let pts: Vec<DVec3> = (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                DVec3::new(10.0 * a.cos(), 10.0 * a.sin(), 0.5 * (5.0 * a).sin())
            })
            .collect();
        let outside = vec![None; n];
        let t0 = std::time::Instant::now();
        let t = sherd::mesh::holes::triangulate_min_weight(&pts, &outside, &|_, _| false);
        let dt = t0.elapsed();
        assert_eq!(t.map(|t| t.len()), Some(n - 2));
        eprintln!("triangulation n = {n}: {:.2} ms", dt.as_secs_f64() * 1e3);
    }
    let s = soup(&holed);
    let t0 = std::time::Instant::now();
    let q = prepare(&s, &PrepareParams::default()).unwrap();
    eprintln!(
        "prepare of the triangle soup: {} vertices welded, {:.1} ms",
        q.report.welded_vertices,
        t0.elapsed().as_secs_f64() * 1e3
    );
    let params = PrepareParams {
        weld_tolerance_mm: 0.001,
        ..PrepareParams::default()
    };
    let t0 = std::time::Instant::now();
    let q = prepare(&s, &params).unwrap();
    eprintln!(
        "prepare of the soup with a 1 µm weld: {} welded, {:.1} ms",
        q.report.welded_vertices,
        t0.elapsed().as_secs_f64() * 1e3
    );
}
