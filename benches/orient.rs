//! Orientation (axis fit, up direction, base plane) of a 1M-triangle vessel: the synthetic
//! test pot at 0.47 mm edges (1 009 066 triangles) with scan noise σ = 0.03 mm and a random
//! pose, and of the 100k-triangle sample pot at the default resolution.
//!
//! `cargo bench --bench orient`. `orient_1m` is [`orient`] end to end; `fit_axis_1m` the axis
//! fit alone (samples, starts, refinement, bootstrap).

use std::sync::OnceLock;

use divan::{Bencher, black_box};
use sherd::mesh::Mesh;
use sherd::synth::{self, Realism, Resolution, VesselSpec};
use sherd::vessel::axis::{AxisParams, fit_axis};
use sherd::vessel::base::{OrientParams, orient};

fn main() {
    divan::main();
}

fn realism() -> Realism {
    Realism {
        noise_sigma_mm: 0.03,
        random_pose: true,
        max_offset_mm: 60.0,
        ..Realism::none()
    }
}

fn big() -> &'static Mesh {
    static M: OnceLock<Mesh> = OnceLock::new();
    M.get_or_init(|| {
        let spec = VesselSpec {
            resolution: Resolution {
                edge_mm: 0.47,
                fine_edge_mm: 0.47,
                chord_tolerance_mm: 0.01,
            },
            realism: realism(),
            ..VesselSpec::test_pot()
        };
        let m = synth::vessel(&spec, 3).expect("vessel").mesh;
        assert!(m.triangles.len() >= 1_000_000, "{}", m.triangles.len());
        m
    })
}

fn pot() -> &'static Mesh {
    static M: OnceLock<Mesh> = OnceLock::new();
    M.get_or_init(|| {
        let spec = VesselSpec {
            realism: realism(),
            ..VesselSpec::test_pot()
        };
        synth::vessel(&spec, 3).expect("vessel").mesh
    })
}

#[divan::bench(sample_count = 10)]
fn orient_1m(b: Bencher) {
    let m = big();
    let p = OrientParams::default();
    b.bench(|| orient(black_box(m), &p).expect("orient"));
}

#[divan::bench(sample_count = 10)]
fn fit_axis_1m(b: Bencher) {
    let m = big();
    let p = AxisParams::default();
    b.bench(|| fit_axis(black_box(m), &p).expect("fit"));
}

#[divan::bench(sample_count = 20)]
fn orient_pot(b: Bencher) {
    let m = pot();
    let p = OrientParams::default();
    b.bench(|| orient(black_box(m), &p).expect("orient"));
}
