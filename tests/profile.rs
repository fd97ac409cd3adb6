//! Plane sections and vessel profiles against analytic shapes and synthetic truth.
//!
//! `cargo test --test profile -- --nocapture` prints the accuracy report.

mod common;
use common::seg_dist;

use std::path::Path;

use glam::{DMat3, DVec2, DVec3};
use sherd::mesh::Mesh;
use sherd::synth::{self, Realism, SherdSpec, Synthetic, Truth, VesselSpec};
use sherd::vessel::Frame;
use sherd::vessel::profile::{Profile, ProfileParams, extract_profile};
use sherd::vessel::section::{Plane, SectionIndex, plane_section};

fn cube() -> Mesh {
    let positions = (0..8)
        .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
        .collect();
    // outward-oriented faces
    let quads: [[u32; 4]; 6] = [
        [0, 2, 3, 1], // z = 0
        [4, 5, 7, 6], // z = 1
        [0, 1, 5, 4], // y = 0
        [2, 6, 7, 3], // y = 1
        [0, 4, 6, 2], // x = 0
        [1, 3, 7, 5], // x = 1
    ];
    let mut triangles = Vec::new();
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    Mesh {
        positions,
        triangles,
        ..Default::default()
    }
}

/// The vessel frame of a synthetic find in scan coordinates (x = the vessel frame's x).
fn truth_frame(t: &Truth) -> Frame {
    let rot: DMat3 = t.pose.rotation_matrix();
    Frame {
        origin: DVec3::from_array(t.axis_point_mm),
        axis: DVec3::from_array(t.axis_direction).normalize(),
        x: (rot * DVec3::X).normalize(),
    }
}

fn poly_dist(p: DVec2, poly: &[DVec2]) -> f64 {
    if poly.len() == 1 {
        return (poly[0] - p).length();
    }
    poly.windows(2)
        .map(|w| seg_dist(p, w[0], w[1]))
        .fold(f64::INFINITY, f64::min)
}

fn v2(c: &[[f64; 2]]) -> Vec<DVec2> {
    c.iter().map(|p| DVec2::new(p[0], p[1])).collect()
}

/// (max, mean) distance of the points of `a` to the polyline `b`.
fn one_sided(a: &[DVec2], b: &[DVec2]) -> (f64, f64) {
    let d: Vec<f64> = a.iter().map(|p| poly_dist(*p, b)).collect();
    let max = d.iter().cloned().fold(0.0, f64::max);
    (max, d.iter().sum::<f64>() / d.len().max(1) as f64)
}

/// Symmetric Hausdorff distance and the mean of the point-to-curve distances of `a` to `b`.
fn hausdorff(a: &[DVec2], b: &[DVec2]) -> (f64, f64) {
    let (m1, mean) = one_sided(a, b);
    let (m2, _) = one_sided(b, a);
    (m1.max(m2), mean)
}

fn report(name: &str, p: &Profile, t: &Truth) -> (f64, f64, f64, f64) {
    let (ho, mo) = hausdorff(&v2(&p.outer), &v2(&t.outer_profile_mm));
    let (hi, mi) = hausdorff(&v2(&p.inner), &v2(&t.inner_profile_mm));
    let spread = p.outer_spread_mm.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "{name}: outer Hausdorff {ho:.4} mean {mo:.4} | inner Hausdorff {hi:.4} mean {mi:.4} \
         | lip ({:.3}, {:.3}) vs height {:.3} rim r {:.3} | max outer spread {spread:.4} mm",
        p.lip[0],
        p.lip[1],
        t.height_mm,
        t.rim_diameter_mm.unwrap_or(f64::NAN) / 2.0
    );
    (ho, mo, hi, mi)
}

// ---------------------------------------------------------------- exact sections

#[test]
fn cube_section_is_an_exact_square() {
    let m = cube();
    let s = plane_section(&m, DVec3::new(0.5, 0.3, 0.3), DVec3::X);
    assert_eq!(s.polylines.len(), 1);
    let pl = &s.polylines[0];
    assert!(pl.closed);
    for c in [
        DVec3::new(0.5, 0.0, 0.0),
        DVec3::new(0.5, 1.0, 0.0),
        DVec3::new(0.5, 1.0, 1.0),
        DVec3::new(0.5, 0.0, 1.0),
    ] {
        assert!(pl.points.contains(&c), "corner {c} missing: {pl:?}");
    }
    for p in &pl.points {
        assert_eq!(p.x, 0.5);
        assert!(p.y == 0.0 || p.y == 1.0 || p.z == 0.0 || p.z == 1.0);
    }
    assert!((pl.length() - 4.0).abs() < 1e-12);
    // counter-clockwise about +x around the material (outward-oriented mesh)
    let n = pl.points.len();
    let area: f64 = (0..n)
        .map(|i| {
            let (a, b) = (pl.points[i], pl.points[(i + 1) % n]);
            a.y * b.z - a.z * b.y
        })
        .sum::<f64>()
        * 0.5;
    assert!((area - 1.0).abs() < 1e-12, "area {area}");
}

#[test]
fn plane_through_vertices_is_exact_without_duplicates() {
    let m = cube();
    let s = plane_section(&m, DVec3::new(1.0, 0.0, 0.0), DVec3::ONE);
    assert_eq!(s.polylines.len(), 1, "{s:?}");
    let pl = &s.polylines[0];
    assert!(pl.closed);
    let n = pl.points.len();
    for i in 0..n {
        let (a, b) = (pl.points[i], pl.points[(i + 1) % n]);
        assert!(a != b, "duplicate point {a}");
        assert!((a.x + a.y + a.z - 1.0).abs() < 1e-15);
    }
    for v in [DVec3::X, DVec3::Y, DVec3::Z] {
        assert!(pl.points.contains(&v));
    }
    assert!((pl.length() - 3.0 * 2f64.sqrt()).abs() < 1e-12);
    // a plane touching the mesh in one vertex only gives nothing
    let s = plane_section(&m, DVec3::ONE, DVec3::ONE);
    assert!(s.polylines.is_empty(), "{s:?}");
    // a cube face in the plane: the vertices count as positive, the loop is that face
    let s = plane_section(&m, DVec3::ZERO, DVec3::Z);
    assert!(s.polylines.is_empty());
    let s = plane_section(&m, DVec3::ZERO, -DVec3::Z);
    assert_eq!(s.polylines.len(), 1);
    assert!(s.polylines[0].points.iter().all(|p| p.z == 0.0));
}

#[test]
fn cylinder_sections_lie_on_the_surface() {
    let (r, h, n) = (10.0, 20.0, 64u32);
    let m = synth::cylinder(r, h, n, 4, true);
    // a ring height: the section is the ring itself
    let s = plane_section(&m, DVec3::new(0.0, 0.0, 5.0), DVec3::Z);
    assert_eq!(s.polylines.len(), 1);
    assert!(s.polylines[0].closed);
    assert_eq!(s.polylines[0].points.len(), n as usize);
    for p in &s.polylines[0].points {
        assert!((p.truncate().length() - r).abs() < 1e-12 && (p.z - 5.0).abs() < 1e-15);
    }
    // between rings: points on the vertical edges at r, on the diagonals inside the chord
    let s = plane_section(&m, DVec3::new(0.0, 0.0, 7.3), DVec3::Z);
    assert_eq!(s.polylines.len(), 1);
    let chord = r * (std::f64::consts::PI / f64::from(n)).cos();
    for p in &s.polylines[0].points {
        let q = p.truncate().length();
        assert!(q <= r + 1e-12 && q >= chord - 1e-12);
    }
    // an axial plane through vertex columns: every point on the surface, exactly
    let s = plane_section(&m, DVec3::ZERO, DVec3::Y);
    assert_eq!(s.polylines.len(), 1);
    let pl = &s.polylines[0];
    assert!(pl.closed);
    for p in &pl.points {
        let on_side = (p.x.abs() - r).abs() < 1e-12;
        let on_cap = p.z.abs() < 1e-15 || (p.z - h).abs() < 1e-15;
        assert!(on_side || on_cap, "{p}");
    }
    assert!((pl.length() - (4.0 * r + 2.0 * h)).abs() < 1e-9);
    // index, batch and single-plane results agree
    let idx = SectionIndex::new(&m);
    let raw: Vec<DVec3> = (0..12)
        .map(|k| {
            let a = 0.37 + k as f64 * 0.5;
            DVec3::new(a.cos(), a.sin(), 0.2)
        })
        .collect();
    let o = DVec3::new(0.0, 0.0, 3.0);
    let planes: Vec<Plane> = raw.iter().map(|n| Plane::new(o, *n).unwrap()).collect();
    let batch = idx.sections(&planes);
    for ((p, n), b) in planes.iter().zip(&raw).zip(&batch) {
        assert_eq!(&idx.section(p), b);
        assert_eq!(&plane_section(&m, o, *n), b);
        assert_eq!(b.polylines.len(), 1);
        assert!(b.polylines[0].closed);
    }
}

#[test]
fn open_mesh_gives_open_chains() {
    let m = synth::cylinder(10.0, 20.0, 48, 5, false);
    let s = plane_section(&m, DVec3::ZERO, DVec3::new(0.3, 1.0, 0.0));
    assert_eq!(s.polylines.len(), 2, "{s:?}");
    for pl in &s.polylines {
        assert!(!pl.closed);
        let (a, b) = (pl.points[0], pl.points[pl.points.len() - 1]);
        assert!(
            (a.z - b.z).abs() > 19.999,
            "chain runs from the bottom to the top edge"
        );
    }
    let s = plane_section(&m, DVec3::new(0.0, 0.0, 9.0), DVec3::Z);
    assert_eq!(s.polylines.len(), 1);
    assert!(s.polylines[0].closed);
}

#[test]
fn non_manifold_fin_does_not_panic() {
    let mut m = cube();
    // two fins on the edge (0,0,0)–(1,0,0): that edge is used by four triangles
    m.positions.push(DVec3::new(0.5, -1.0, -1.0));
    m.positions.push(DVec3::new(0.5, -1.0, 0.5));
    m.triangles.push([0, 1, 8]);
    m.triangles.push([1, 0, 9]);
    for x in [0.25, 0.5, 0.75] {
        let s = plane_section(&m, DVec3::new(x, 0.0, 0.0), DVec3::X);
        assert!(!s.polylines.is_empty());
        let total: f64 = s.polylines.iter().map(|p| p.length()).sum();
        assert!(total >= 4.0 - 1e-12, "{s:?}");
    }
    let idx = SectionIndex::new(&m);
    // the fin edge is used four times; the fins' other edges are boundaries
    assert_eq!(idx.boundary_and_nonmanifold_edges(), (4, 1));
    let s = idx.section(&Plane::new(DVec3::new(0.5, 0.0, 0.0), DVec3::X).unwrap());
    assert!(
        s.polylines.iter().any(|p| !p.closed),
        "the fin ends chains: {s:?}"
    );
}

#[test]
fn sphere_sections_are_single_loops_and_deterministic() {
    let m = synth::icosphere(20.0, 4);
    let idx = SectionIndex::new(&m);
    for k in 0..8 {
        let a = k as f64 * 0.7;
        let n = DVec3::new(a.cos(), a.sin(), 0.3 * a).normalize();
        let off = 15.0 * (k as f64 / 8.0);
        let p = Plane::new(n * off, n).unwrap();
        let s = idx.section(&p);
        assert_eq!(s.polylines.len(), 1);
        let pl = &s.polylines[0];
        assert!(pl.closed);
        let rr = (400.0 - off * off).sqrt();
        for q in &pl.points {
            assert!(p.distance(*q).abs() < 1e-9);
            assert!((*q - n * off).length() <= rr + 1e-9);
        }
        assert_eq!(idx.section(&p), s);
    }
}

// ---------------------------------------------------------------- profiles

#[test]
fn ideal_bowl_profile_matches_truth() {
    let s = synth::vessel(&VesselSpec::test_bowl().ideal(), 1).expect("bowl");
    let f = truth_frame(&s.truth);
    let p = extract_profile(&s.mesh, &f, &ProfileParams::default()).expect("profile");
    let (ho, _, hi, _) = report("ideal bowl", &p, &s.truth);
    assert!(p.complete);
    assert_eq!(p.angles_deg.len(), 36);
    assert!(ho <= 0.1 && hi <= 0.1, "outer {ho} inner {hi}");
    assert!((p.lip[1] - s.truth.height_mm).abs() < 0.02);
    let rim = s.truth.rim_diameter_mm.expect("rim") / 2.0;
    assert!(
        (p.lip[0] - rim).abs() < 0.05,
        "lip r {} rim {rim}",
        p.lip[0]
    );
    // base: the outer wall starts on the axis on the base plane, the inner ends on the floor
    let b = p.outer[0];
    assert!(b[0].abs() < 1e-9 && b[1].abs() < 0.01, "{b:?}");
    let fl = p.inner[p.inner.len() - 1];
    assert!(fl[0].abs() < 1e-9 && (fl[1] - 7.0).abs() < 0.01, "{fl:?}");
    let spread = p.outer_spread_mm.iter().cloned().fold(0.0, f64::max);
    assert!(spread < 0.01, "spread {spread}");
    assert_eq!(p.outer.len(), p.outer_spread_mm.len());
    assert_eq!(p.inner.len(), p.inner_range_mm.len());
    // deterministic, serialisable
    let q = extract_profile(&s.mesh, &f, &ProfileParams::default()).expect("profile");
    assert_eq!(p, q);
    let json = serde_json::to_string(&p).expect("json");
    assert!(json.contains("outer_spread_mm"));
}

#[test]
fn noisy_posed_pot_profile_matches_truth() {
    let spec = VesselSpec {
        realism: Realism::scan(),
        ..VesselSpec::test_pot()
    };
    let s = synth::vessel(&spec, 7).expect("pot");
    let f = truth_frame(&s.truth);
    let p = extract_profile(&s.mesh, &f, &ProfileParams::default()).expect("profile");
    let (ho, mo, hi, mi) = report("noisy pot σ=0.03", &p, &s.truth);
    let sigma = s.truth.noise_sigma_mm;
    assert!(
        ho <= 5.0 * sigma && hi <= 5.0 * sigma,
        "outer {ho} inner {hi}"
    );
    assert!(mo <= sigma && mi <= sigma, "means {mo} {mi}");
    assert!((p.lip[1] - s.truth.height_mm).abs() < 3.0 * sigma);
    let max_spread = p.outer_spread_mm.iter().cloned().fold(0.0, f64::max);
    assert!(max_spread < 4.0 * sigma, "spread {max_spread}");
}

#[test]
fn ideal_pot_everted_rim() {
    let s = synth::vessel(&VesselSpec::test_pot().ideal(), 3).expect("pot");
    let f = truth_frame(&s.truth);
    let p = extract_profile(&s.mesh, &f, &ProfileParams::default()).expect("profile");
    let (ho, _, hi, _) = report("ideal pot", &p, &s.truth);
    assert!(ho <= 0.1 && hi <= 0.1, "outer {ho} inner {hi}");
    let zmax = p
        .outer
        .iter()
        .map(|q| q[1])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((zmax - s.truth.height_mm).abs() < 0.02);
}

fn bowl_sherd(realism: Realism) -> SherdSpec {
    SherdSpec {
        vessel: VesselSpec::test_bowl(),
        theta_start_deg: 330.0,
        width_deg: 70.0,
        z_min_mm: 25.0,
        z_max_mm: 100.0,
        r_min_mm: 0.0,
        break_amplitude_deg: 3.0,
        resolution: Default::default(),
        realism,
    }
}

/// `check_inner`: compare the inner wall too (not for base sherds, whose radial break at
/// `r_min` is attributed to the inner wall).
fn check_sherd(name: &str, s: &Synthetic, tol: f64, check_inner: bool) {
    let t = &s.truth;
    let f = truth_frame(t);
    let p = extract_profile(&s.mesh, &f, &ProfileParams::default()).expect("profile");
    let st = t.sherd.as_ref().expect("sherd truth");
    let rim_deg = t.rim_fraction.expect("rim fraction") * 360.0;
    eprintln!(
        "{name}: range {:?} (truth {}..{} ± {}), top angle {:.2}° vs rim {:.2}°, {} angles",
        p.angular_range_deg,
        st.theta_start_deg,
        st.theta_end_deg,
        st.break_amplitude_deg,
        p.top_angle_deg,
        rim_deg,
        p.angles_deg.len()
    );
    assert!(!p.complete);
    let amp = st.break_amplitude_deg + 0.5;
    let ds = (p.angular_range_deg[0] - st.theta_start_deg.rem_euclid(360.0) + 180.0)
        .rem_euclid(360.0)
        - 180.0;
    assert!(ds.abs() <= amp, "start {ds}");
    let width = st.theta_end_deg - st.theta_start_deg;
    assert!((p.coverage_deg - width).abs() <= 2.0 * amp);
    if st.has_rim {
        assert!((p.top_angle_deg - rim_deg).abs() < 1.5, "rim angle");
    }
    for a in &p.angles_deg {
        let rel = (a - p.angular_range_deg[0]).rem_euclid(360.0);
        assert!(rel <= p.coverage_deg);
    }
    // the outer wall lies on the vessel's outer profile, inside the preserved height
    let truth_outer = v2(&t.outer_profile_mm);
    let (m, mean) = one_sided(&v2(&p.outer), &truth_outer);
    let (mi, meani) = one_sided(&v2(&p.inner), &v2(&t.inner_profile_mm));
    eprintln!(
        "{name}: outer→truth max {m:.4} mean {mean:.4}; inner→truth max {mi:.4} mean {meani:.4}"
    );
    assert!(m <= tol, "outer {m}");
    if check_inner {
        assert!(mi <= tol, "inner {mi}");
    }
    if st.has_rim {
        assert!((p.lip[1] - t.height_mm).abs() < tol);
    }
    let z = p.outer.iter().map(|q| q[1]);
    let zlo = z.clone().fold(f64::INFINITY, f64::min);
    assert!(
        zlo < st.preserved_z_range_mm[0] + 3.0,
        "outer starts near the break: {zlo}"
    );
}

#[test]
fn ideal_rim_sherd_across_the_wrap() {
    let s = synth::sherd(&bowl_sherd(Realism::none()), 5).expect("sherd");
    check_sherd("ideal bowl sherd", &s, 0.1, true);
}

#[test]
fn noisy_posed_rim_sherd() {
    let s = synth::sherd(&bowl_sherd(Realism::scan()), 6).expect("sherd");
    check_sherd("noisy bowl sherd", &s, 0.2, true);
}

// ---------------------------------------------------------------- sample archive

fn load_sample(inv: &str) -> (Mesh, Truth) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-archive");
    let scan = sherd::mesh::io::load(
        &root.join("source").join(format!("{inv}.ply")),
        &Default::default(),
    )
    .expect("sample scan");
    let truth: Truth = serde_json::from_str(
        &std::fs::read_to_string(root.join("truth").join(format!("{inv}.json"))).expect("truth"),
    )
    .expect("truth json");
    (scan.mesh, truth)
}

/// |r component| of the unit normal of a profile polyline at sample `k`.
fn normal_r(c: &[[f64; 2]], k: usize) -> f64 {
    let a = v2(&c[k.saturating_sub(1)..=k.saturating_sub(1)])[0];
    let b = v2(&c[(k + 1).min(c.len() - 1)..=(k + 1).min(c.len() - 1)])[0];
    let t = (b - a).normalize_or_zero();
    t.y.abs()
}

/// 1.4826 × MAD of the radial deviation the asymmetry puts at height z over the angles.
fn expected_spread(t: &Truth, z: f64, r: f64, angles: &[f64]) -> f64 {
    let a = &t.asymmetry;
    let h = z / t.height_mm;
    let d: Vec<f64> = angles
        .iter()
        .map(|th| {
            let th = th.to_radians();
            r * a.ovality * h * (2.0 * (th - a.ovality_angle_deg.to_radians())).cos()
                + a.lean_mm * h * h * (th - a.lean_angle_deg.to_radians()).cos()
        })
        .collect();
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    let mut dd = d.clone();
    let m = med(&mut dd);
    let mut dev: Vec<f64> = d.iter().map(|x| (x - m).abs()).collect();
    1.4826 * med(&mut dev)
}

#[test]
fn sample_archive_profiles() {
    for inv in [
        "KBS-G3-1",
        "KBS-G7-2",
        "KBS-G5-1",
        "KBS-G9-3",
        "KBS-G12-1",
        "KBS-G12-2",
        "KBS-G14-1",
        "KBS-G14-2",
    ] {
        let (mesh, t) = load_sample(inv);
        if t.kind != "vessel" {
            continue;
        }
        let f = truth_frame(&t);
        let p = extract_profile(&mesh, &f, &ProfileParams::default()).expect("profile");
        let (_, mo, _, _) = report(inv, &p, &t);
        assert!(p.complete);
        // the median profile is close to the truth on average (asymmetry moves every angle)
        assert!(mo < 0.1, "{inv}: mean outer distance {mo}");
        // spread near the rim ≈ the asymmetry
        let k = p
            .outer
            .iter()
            .rposition(|q| q[1] < 0.85 * t.height_mm)
            .expect("sample");
        let (r, z) = (p.outer[k][0], p.outer[k][1]);
        let want = expected_spread(&t, z, r, &p.angles_deg) * normal_r(&p.outer, k);
        let got = p.outer_spread_mm[k];
        eprintln!("{inv}: spread at z = {z:.1}: {got:.3} mm, asymmetry gives {want:.3} mm");
        assert!(
            (got - want).abs() < 0.35 * want + 3.0 * t.noise_sigma_mm,
            "{inv}: spread {got} vs {want}"
        );
    }
}

#[test]
fn sample_archive_sherds() {
    for inv in ["KBS-G16-3", "KBS-G18-4", "KBS-G21-2"] {
        let (mesh, truth) = load_sample(inv);
        let base_sherd = truth.sherd.as_ref().is_some_and(|s| s.r_min_mm > 0.0);
        check_sherd(inv, &Synthetic { mesh, truth }, 0.25, !base_sherd);
    }
}

/// algorithms.md §4 oracle: an oval vessel (r → r (1 + ε (z/H) cos 2θ)): the median r is the
/// mean radius and the spread is the half difference (a − b)/2 = ε (z/H) r.
#[test]
fn oval_bowl_spread_is_half_the_axis_difference() {
    let mut spec = VesselSpec::test_bowl();
    spec.realism.asymmetry.ovality = 0.02;
    spec.realism.asymmetry.ovality_angle_deg = 17.0;
    let s = synth::vessel(&spec, 2).expect("bowl");
    let f = truth_frame(&s.truth);
    let p = extract_profile(&s.mesh, &f, &ProfileParams::default()).expect("profile");
    let truth = v2(&s.truth.outer_profile_mm);
    let h = s.truth.height_mm;
    let mut worst_r: f64 = 0.0;
    let mut worst_spread: f64 = 0.0;
    for (k, (q, spread)) in p.outer.iter().zip(&p.outer_spread_mm).enumerate() {
        let (r, z) = (q[0], q[1]);
        if !(0.2 * h..0.9 * h).contains(&z) {
            continue;
        }
        worst_r = worst_r.max(poly_dist(DVec2::new(r, z), &truth) / r);
        // the spread is measured along the profile normal: Δr at fixed z times |n_r|
        let want = 0.02 * (z / h) * r * normal_r(&p.outer, k);
        worst_spread = worst_spread.max((spread - want).abs() / want);
    }
    eprintln!(
        "oval bowl: median r rel. error ≤ {worst_r:.5}, spread rel. error ≤ {worst_spread:.3}"
    );
    assert!(worst_r < 1e-3, "median radius off by {worst_r}");
    assert!(worst_spread < 0.1, "spread off by {worst_spread}");
}
