//! Principal curvatures against analytic truths (issue 3, item 2).
//!
//! Errors are RMS over vertices, relative to the reference curvature: 1/R for spheres, 1/r
//! (the tube radius) for the torus. `cargo test --test curvature -- --nocapture` prints them;
//! the 1M-triangle noisy sphere is `#[ignore]`d (run with `--ignored`).

use glam::DVec3;
use sherd::mesh::Mesh;
use sherd::mesh::curvature::{Curvature, CurvatureError, CurvatureParams, principal_curvatures};
use sherd::mesh::normals::vertex_normals;
use sherd::synth::{
    add_normal_noise, apply_rigid_motion, cylinder, icosphere, random_rigid_motion, torus,
};

fn curv(mesh: &Mesh, scale_mm: Option<f64>) -> Curvature {
    match principal_curvatures(mesh, &CurvatureParams { scale_mm }) {
        Ok(c) => c,
        Err(e) => panic!("curvature failed: {e}"),
    }
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v * v;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// RMS of (k1 − 1/R) and (k2 − 1/R) relative to 1/R.
fn sphere_errors(c: &Curvature, radius: f64) -> (f64, f64) {
    let k = 1.0 / radius;
    (
        rms(c.k1.iter().map(|x| (x - k) / k)),
        rms(c.k2.iter().map(|x| (x - k) / k)),
    )
}

/// RMS of k1 − 1/r and k2 − cos v/(R + r cos v), relative to 1/r.
fn torus_errors(mesh: &Mesh, c: &Curvature, big: f64, small: f64) -> (f64, f64) {
    let e1 = rms(c.k1.iter().map(|k| (k - 1.0 / small) * small));
    let e2 = rms(mesh.positions.iter().zip(&c.k2).map(|(p, k)| {
        let rho = p.truncate().length();
        let cos_v = (rho - big) / small;
        (k - cos_v / rho) * small
    }));
    (e1, e2)
}

#[test]
fn clean_icosphere_is_exact() {
    let r = 50.0;
    let mesh = icosphere(r, 5);
    let c = curv(&mesh, None);
    let (e1, e2) = sphere_errors(&c, r);
    eprintln!(
        "icosphere R=50, {} triangles, default scale {:.3} mm: RMS rel k1 {e1:.2e}, k2 {e2:.2e}",
        mesh.triangles.len(),
        c.scale_mm
    );
    assert!(e1 <= 0.005 && e2 <= 0.005);
    let raw = curv(&mesh, Some(0.0));
    let (r1, r2) = sphere_errors(&raw, r);
    eprintln!("icosphere R=50, one ring (scale 0): RMS rel k1 {r1:.2e}, k2 {r2:.2e}");
    assert!(r1 <= 1e-6 && r2 <= 1e-6);
    assert!(c.valid.iter().all(|&v| v) && !c.boundary.iter().any(|&b| b));
    // Normals point outward and the directions form a frame with them.
    for i in 0..mesh.positions.len() {
        let n = mesh.positions[i].normalize();
        assert!((c.normals[i] - n).length() < 1e-3);
        assert!(c.d1[i].dot(n).abs() < 1e-3 && c.d2[i].dot(n).abs() < 1e-3);
        assert!(c.d1[i].dot(c.d2[i]).abs() < 1e-12);
        assert!((c.d1[i].length() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn torus_200k_within_two_percent() {
    let (big, small) = (60.0, 20.0);
    let mesh = torus(big, small, 500, 200);
    assert_eq!(mesh.triangles.len(), 200_000);
    let c = curv(&mesh, None);
    let (e1, e2) = torus_errors(&mesh, &c, big, small);
    eprintln!(
        "torus 60/20, 200k triangles, default scale {:.3} mm: RMS (rel. 1/r) k1 {e1:.2e}, k2 {e2:.2e}",
        c.scale_mm
    );
    assert!(e1 <= 0.02 && e2 <= 0.02);
    // Principal directions: d1 along the tube's meridian (perpendicular to the parallel
    // circle, which is the direction of k2).
    let mut worst = 0.0f64;
    for (p, d2) in mesh.positions.iter().zip(&c.d2) {
        let parallel = DVec3::new(-p.y, p.x, 0.0).normalize();
        worst = worst.max(d2.dot(parallel).abs().min(1.0).acos().to_degrees());
    }
    eprintln!("torus: worst angle of d2 to the parallel circle {worst:.3}°");
    assert!(worst < 2.0);
}

fn noisy_sphere(subdivisions: u32, scale_mm: f64) -> (usize, f64, f64, f64) {
    let r = 50.0;
    let mut mesh = icosphere(r, subdivisions);
    add_normal_noise(&mut mesh, 0.05, 7);
    let c = curv(&mesh, Some(scale_mm));
    let (e1, e2) = sphere_errors(&c, r);
    (mesh.triangles.len(), c.mean_edge_mm, e1, e2)
}

#[test]
fn noisy_sphere_within_ten_percent() {
    let scale = 2.0;
    let (n, edge, e1, e2) = noisy_sphere(7, scale);
    eprintln!(
        "icosphere R=50, {n} triangles (edge {edge:.3} mm), noise 0.05 mm, scale {scale} mm: RMS rel k1 {e1:.3}, k2 {e2:.3}"
    );
    assert!(e1 <= 0.10 && e2 <= 0.10);
}

#[test]
#[ignore = "1.3M triangles: slow in the test profile"]
fn noisy_sphere_1m_within_ten_percent() {
    for scale in [2.0, 3.0] {
        let (n, edge, e1, e2) = noisy_sphere(8, scale);
        eprintln!(
            "icosphere R=50, {n} triangles (edge {edge:.3} mm), noise 0.05 mm, scale {scale} mm: RMS rel k1 {e1:.3}, k2 {e2:.3}"
        );
        if scale == 3.0 {
            assert!(e1 <= 0.10 && e2 <= 0.10);
        }
    }
}

#[test]
fn invariant_under_rigid_motion() {
    let (big, small) = (60.0, 20.0);
    let mesh = torus(big, small, 160, 64);
    let c = curv(&mesh, None);
    for seed in [1, 2, 3] {
        let mut moved = mesh.clone();
        let (rot, t) = random_rigid_motion(seed);
        apply_rigid_motion(&mut moved, rot, t);
        let m = curv(&moved, Some(c.scale_mm));
        let mut worst = 0.0f64;
        for i in 0..mesh.positions.len() {
            worst = worst.max((c.k1[i] - m.k1[i]).abs() * small);
            worst = worst.max((c.k2[i] - m.k2[i]).abs() * small);
            assert!((rot * c.d1[i]).dot(m.d1[i]).abs() > 1.0 - 1e-6);
        }
        eprintln!("rigid motion {seed}: max |Δk|·r = {worst:.2e}");
        assert!(worst <= 1e-9);
    }
}

#[test]
fn cylinder_directions() {
    let r = 10.0;
    let mesh = cylinder(r, 40.0, 128, 32, false);
    let c = curv(&mesh, None);
    let mut n = 0;
    for (i, p) in mesh.positions.iter().enumerate() {
        if p.z < 8.0 || p.z > 32.0 {
            continue;
        }
        n += 1;
        assert!(!c.boundary[i]);
        let around = DVec3::new(-p.y, p.x, 0.0).normalize();
        assert!((c.k1[i] * r - 1.0).abs() < 0.02, "k1 {}", c.k1[i]);
        assert!(c.k2[i].abs() * r < 0.02, "k2 {}", c.k2[i]);
        assert!(c.d1[i].dot(around).abs() > 0.999);
        assert!(c.d2[i].z.abs() > 0.999);
    }
    assert!(n > 1000);
    // The open borders are flagged and finite.
    let nb = c.boundary.iter().filter(|&&b| b).count();
    assert_eq!(nb, 2 * 128);
    assert!(c.k1.iter().chain(&c.k2).all(|k| k.is_finite()));
}

#[test]
fn inward_normals_flip_the_sign() {
    let mesh = torus(60.0, 20.0, 160, 64);
    let mut flipped = mesh.clone();
    for t in &mut flipped.triangles {
        t.swap(1, 2);
    }
    let c = curv(&mesh, None);
    let f = curv(&flipped, None);
    for i in 0..mesh.positions.len() {
        assert!((c.normals[i] + f.normals[i]).length() < 1e-12);
        assert!((c.k1[i] + f.k2[i]).abs() < 1e-9 * c.k1[i].abs().max(0.05));
        assert!((c.k2[i] + f.k1[i]).abs() < 1e-9 * c.k1[i].abs().max(0.05));
    }
    let s = icosphere(10.0, 3);
    let mut inward = s.clone();
    inward.triangles.iter_mut().for_each(|t| t.swap(0, 1));
    let c = curv(&inward, None);
    assert!(c.k1.iter().chain(&c.k2).all(|k| (k + 0.1).abs() < 1e-3));
}

#[test]
fn degenerate_and_non_manifold_do_not_panic() {
    // A 6×6 grid patch on a paraboloid, then: a face with a repeated vertex, a zero-area
    // (collinear) face, a third face on an interior edge (non-manifold), a duplicate face and
    // an isolated vertex.
    let n = 6u32;
    let mut positions = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (f64::from(i), f64::from(j));
            positions.push(DVec3::new(x, y, 0.02 * (x * x + y * y)));
        }
    }
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i;
            triangles.push([a, a + 1, a + n + 1]);
            triangles.push([a, a + n + 1, a + n]);
        }
    }
    let fin = positions.len() as u32;
    positions.push(DVec3::new(2.5, 2.5, -3.0));
    let collinear = positions.len() as u32;
    positions.push(DVec3::new(10.0, 0.0, 0.0));
    positions.push(DVec3::new(11.0, 0.0, 0.0));
    positions.push(DVec3::new(12.0, 0.0, 0.0));
    let isolated = positions.len() as u32;
    positions.push(DVec3::new(-5.0, -5.0, -5.0));
    triangles.push([7, 7, 8]);
    triangles.push([collinear, collinear + 1, collinear + 2]);
    triangles.push([14, 21, fin]); // 14–21 is a diagonal already shared by two faces
    triangles.push(triangles[0]);
    let mesh = Mesh {
        positions,
        triangles,
        ..Mesh::default()
    };
    for scale in [None, Some(0.0), Some(3.0)] {
        let c = curv(&mesh, scale);
        assert_eq!(c.k1.len(), mesh.positions.len());
        for i in 0..mesh.positions.len() {
            assert!(c.k1[i].is_finite() && c.k2[i].is_finite() && c.k1[i] >= c.k2[i]);
            assert!(c.normals[i].is_finite() && c.d1[i].is_finite() && c.d2[i].is_finite());
        }
        let iso = isolated as usize;
        assert!(!c.valid[iso]);
        assert_eq!(
            (c.k1[iso], c.k2[iso], c.normals[iso]),
            (0.0, 0.0, DVec3::ZERO)
        );
        for v in collinear..collinear + 3 {
            assert!(!c.valid[v as usize]);
        }
        assert!(c.valid[7] && c.valid[14] && c.boundary[0] && !c.boundary[7]);
    }
    // Normals alone as well.
    let normals = vertex_normals(&mesh);
    assert_eq!(normals[isolated as usize], DVec3::ZERO);
}

#[test]
fn errors_and_empty_meshes() {
    let mut mesh = icosphere(1.0, 1);
    mesh.triangles.push([0, 1, 999]);
    assert!(matches!(
        principal_curvatures(&mesh, &CurvatureParams::default()),
        Err(CurvatureError::IndexOutOfRange { index: 999, .. })
    ));
    let mesh = icosphere(1.0, 1);
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            principal_curvatures(
                &mesh,
                &CurvatureParams {
                    scale_mm: Some(bad)
                }
            ),
            Err(CurvatureError::InvalidScale(_))
        ));
    }
    let mut nan = mesh.clone();
    nan.positions[3].x = f64::NAN;
    assert!(matches!(
        principal_curvatures(&nan, &CurvatureParams::default()),
        Err(CurvatureError::NonFinitePosition { vertex: 3 })
    ));
    let empty = curv(&Mesh::default(), None);
    assert!(empty.k1.is_empty());
    let cloud = Mesh {
        positions: vec![DVec3::ZERO, DVec3::X],
        ..Mesh::default()
    };
    let c = curv(&cloud, None);
    assert_eq!(c.valid, vec![false, false]);
    let json = r#"{"scale_mm": 2.5}"#;
    let p: CurvatureParams = match serde_json::from_str(json) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(p.scale_mm, Some(2.5));
}

#[test]
fn independent_of_thread_count() {
    let mut mesh = torus(60.0, 20.0, 200, 80);
    add_normal_noise(&mut mesh, 0.05, 3);
    let run = |threads: usize, scale: Option<f64>| {
        let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
            Ok(p) => p,
            Err(e) => panic!("{e}"),
        };
        pool.install(|| curv(&mesh, scale))
    };
    // The default scale (no normal smoothing) and a larger one (normals smoothed too).
    for scale in [None, Some(3.0), Some(8.0)] {
        let one = run(1, scale);
        assert_eq!(one, run(2, scale));
        assert_eq!(one, run(3, scale));
    }
}

#[test]
fn continuous_in_the_scale_and_smoothing_reduces_noise() {
    let r = 50.0;
    let mut mesh = icosphere(r, 6);
    add_normal_noise(&mut mesh, 0.05, 11);
    // The number of diffusion steps is fractional: nearby scales give nearby results.
    let a = curv(&mesh, Some(2.0));
    let b = curv(&mesh, Some(2.0 + 1e-9));
    let worst =
        a.k1.iter()
            .zip(&b.k1)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
    assert!(worst * r < 1e-6, "jump {worst}");
    // The error falls with the scale (noise dominated here).
    let errors: Vec<f64> = [1.0, 2.0, 4.0]
        .iter()
        .map(|&s| {
            let (e1, e2) = sphere_errors(&curv(&mesh, Some(s)), r);
            e1.max(e2)
        })
        .collect();
    eprintln!("noisy icosphere level 6, scales 1, 2, 4 mm: RMS rel {errors:.3?}");
    assert!(errors[0] > errors[1] && errors[1] > errors[2]);
}
