//! Plane sections and profiles on a 1M-triangle mesh (a UV sphere of radius 80 mm with
//! 500 bands × 1000 segments: 998 000 triangles) and on the synthetic test pot.
//!
//! `cargo bench --bench section`. `single_plane_*` is one section through the centre
//! (`plane_section`: no index; `index_section`: with a prebuilt [`SectionIndex`]);
//! `axial_planes_100` is 100 planes through the axis with one index (parallel over planes);
//! `axial_pencil_100` the same planes with [`SectionIndex::sections_about_axis`] (triangles
//! sorted out by angle first); `index_build` is the index with its edge map; `profile_*` is [`extract_profile`] with 36 angles.

use std::sync::OnceLock;

use divan::{Bencher, black_box};
use glam::DVec3;
use sherd::mesh::Mesh;
use sherd::synth::{self, VesselSpec};
use sherd::vessel::Frame;
use sherd::vessel::profile::{ProfileParams, extract_profile};
use sherd::vessel::section::{Plane, SectionIndex, plane_section};

fn main() {
    divan::main();
}

fn sphere() -> &'static Mesh {
    static M: OnceLock<Mesh> = OnceLock::new();
    M.get_or_init(|| {
        // 2 · 1000 · 498 quads' triangles + 2 · 1000 pole triangles
        let m = synth::uv_sphere(80.0, 500, 1000);
        assert!(m.triangles.len() >= 990_000, "{}", m.triangles.len());
        m
    })
}

fn pot() -> &'static (Mesh, Frame) {
    static M: OnceLock<(Mesh, Frame)> = OnceLock::new();
    M.get_or_init(|| {
        let s = synth::vessel(&VesselSpec::test_pot(), 1).expect("pot");
        let f = Frame::new(DVec3::ZERO, DVec3::Z).expect("frame");
        (s.mesh, f)
    })
}

fn axial_planes(n: usize) -> Vec<Plane> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::PI * k as f64 / n as f64 + 0.01;
            Plane::new(DVec3::ZERO, DVec3::new(-a.sin(), a.cos(), 0.0)).expect("plane")
        })
        .collect()
}

#[divan::bench(sample_count = 30, sample_size = 1)]
fn single_plane_1m(b: Bencher) {
    let m = sphere();
    eprintln!("sphere: {} triangles", m.triangles.len());
    b.bench(|| {
        plane_section(
            black_box(m),
            DVec3::new(0.0, 0.0, 3.3),
            DVec3::new(0.1, 0.2, 1.0),
        )
    });
}

#[divan::bench(sample_count = 30, sample_size = 1)]
fn index_section_1m(b: Bencher) {
    let m = sphere();
    let idx = SectionIndex::new(m);
    let p = Plane::new(DVec3::new(0.0, 0.0, 3.3), DVec3::new(0.1, 0.2, 1.0)).expect("plane");
    b.bench(|| idx.section(black_box(&p)));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn index_build_1m(b: Bencher) {
    let m = sphere();
    b.bench(|| SectionIndex::new(black_box(m)).edge_count());
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn axial_planes_100_1m(b: Bencher) {
    let m = sphere();
    let idx = SectionIndex::new(m);
    let planes = axial_planes(100);
    b.bench(|| idx.sections(black_box(&planes)));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn axial_pencil_100_1m(b: Bencher) {
    let m = sphere();
    let idx = SectionIndex::new(m);
    let planes = axial_planes(100);
    b.bench(|| idx.sections_about_axis(DVec3::ZERO, DVec3::Z, black_box(&planes)));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn profile_36_angles_1m(b: Bencher) {
    let m = sphere();
    let f = Frame::new(DVec3::new(0.0, 0.0, -80.0), DVec3::Z).expect("frame");
    let p = ProfileParams::default();
    b.bench(|| extract_profile(black_box(m), &f, &p));
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn profile_36_angles_pot(b: Bencher) {
    let (m, f) = pot();
    let p = ProfileParams::default();
    b.bench(|| extract_profile(black_box(m), f, &p));
}
