//! Principal curvatures on 1M-triangle meshes: a torus (R = 60, r = 20 mm, 1000 × 500 quads)
//! and a UV sphere (R = 50 mm, 500 × 1000), at the default scale (1.5 × the mean edge length)
//! and at 2 mm.
//!
//! `cargo bench --bench curvature` (medians are the figures to quote).
//! `torus_1m_one_ring` is the pipeline without smoothing, `torus_1m_vertex_normals` its first
//! stage.

use std::sync::OnceLock;

use divan::{Bencher, black_box};
use sherd::mesh::Mesh;
use sherd::mesh::curvature::{CurvatureParams, principal_curvatures};
use sherd::mesh::normals::vertex_normals;

fn main() {
    divan::main();
}

fn torus() -> &'static Mesh {
    static MESH: OnceLock<Mesh> = OnceLock::new();
    MESH.get_or_init(|| sherd::synth::torus(60.0, 20.0, 1000, 500))
}

fn sphere() -> &'static Mesh {
    static MESH: OnceLock<Mesh> = OnceLock::new();
    MESH.get_or_init(|| sherd::synth::uv_sphere(50.0, 500, 1000))
}

fn run(bencher: Bencher, mesh: &'static Mesh, scale_mm: Option<f64>) {
    let params = CurvatureParams { scale_mm };
    bencher.bench(|| black_box(principal_curvatures(black_box(mesh), &params)).is_ok());
}

#[divan::bench(sample_count = 10)]
fn torus_1m_default_scale(bencher: Bencher) {
    run(bencher, torus(), None);
}

#[divan::bench(sample_count = 3)]
fn torus_1m_scale_2mm(bencher: Bencher) {
    run(bencher, torus(), Some(2.0));
}

#[divan::bench(sample_count = 10)]
fn sphere_1m_default_scale(bencher: Bencher) {
    run(bencher, sphere(), None);
}

#[divan::bench(sample_count = 3)]
fn sphere_1m_scale_2mm(bencher: Bencher) {
    run(bencher, sphere(), Some(2.0));
}

#[divan::bench(sample_count = 10)]
fn torus_1m_one_ring(bencher: Bencher) {
    run(bencher, torus(), Some(0.0));
}

#[divan::bench(sample_count = 10)]
fn torus_1m_vertex_normals(bencher: Bencher) {
    let mesh = torus();
    bencher.bench(|| black_box(vertex_normals(black_box(mesh))).len());
}
