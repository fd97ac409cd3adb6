//! The whole measurement of a 1M-triangle vessel (the synthetic test pot at 0.5 mm edges,
//! 0.02 mm noise, three small holes, a random pose): `analyze` end to end and its stages.
//!
//! `cargo bench --bench analyze`.

use std::sync::OnceLock;

use divan::{Bencher, black_box};
use sherd::mesh::Mesh;
use sherd::mesh::prepare::{PrepareParams, prepare};
use sherd::synth::{self, Realism, Resolution, VesselSpec};
use sherd::vessel::analyze::{AnalysisParams, analyze};
use sherd::vessel::base::{OrientParams, orient};
use sherd::vessel::profile::{ProfileParams, extract_profile};

fn main() {
    divan::main();
}

fn pot() -> &'static Mesh {
    static M: OnceLock<Mesh> = OnceLock::new();
    M.get_or_init(|| {
        let spec = VesselSpec {
            resolution: Resolution {
                edge_mm: 0.5,
                fine_edge_mm: 0.5,
                chord_tolerance_mm: 0.01,
            },
            realism: Realism {
                noise_sigma_mm: 0.02,
                holes: 3,
                random_pose: true,
                max_offset_mm: 60.0,
                ..Realism::none()
            },
            ..VesselSpec::test_pot()
        };
        let m = synth::vessel(&spec, 11).expect("pot").mesh;
        eprintln!("pot: {} triangles", m.triangles.len());
        m
    })
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn analyze_1m(b: Bencher) {
    let m = pot();
    let p = AnalysisParams::default();
    b.bench(|| analyze(black_box(m), &p).expect("analyze"));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn prepare_1m(b: Bencher) {
    let m = pot();
    b.bench(|| prepare(black_box(m), &PrepareParams::default()).expect("prepare"));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn orient_1m(b: Bencher) {
    let m = pot();
    b.bench(|| orient(black_box(m), &OrientParams::default()).expect("orient"));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn profile_1m(b: Bencher) {
    let m = pot();
    let o = orient(m, &OrientParams::default()).expect("orient");
    b.bench(|| {
        extract_profile(black_box(m), &o.frame, &ProfileParams::default()).expect("profile")
    });
}
