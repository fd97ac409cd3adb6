//! The full plate of a 1M-triangle vessel: vessel drawing (exterior view and the section view
//! beyond the cut, both composite), top view, unrolling, measurement table and scale bar, laid
//! out on A4 at 12 px per mm, then written as PNG.
//!
//! `cargo bench --bench plate` (medians are the figures to quote). The vessel is the synthetic
//! test pot at 0.47 mm edges (1 009 066 triangles), measured beforehand (the measurement has
//! its own bench, `analyze`); `plate_1m` times [`plate_of`] with the unrolling forced on,
//! `plate_png_1m` the page's rasterisation and PNG encoding.

use std::sync::OnceLock;

use sherd::plate::layout::FindHeader;
use sherd::publish::{PageFormat, PlateRequest, Subject, UnrollChoice, encode_page, plate_of};
use sherd::render::scene::{Scene, UpAxis};
use sherd::vessel::analyze::{AnalysisParams, analyze_prepared};

fn main() {
    divan::main();
}

fn subject() -> &'static Subject {
    static S: OnceLock<Subject> = OnceLock::new();
    S.get_or_init(|| {
        let mut spec = sherd::synth::VesselSpec::test_pot();
        spec.resolution.edge_mm = 0.47;
        spec.resolution.fine_edge_mm = 0.47;
        let mesh = sherd::synth::vessel(&spec, 1).expect("a valid vessel").mesh;
        let (analysis, prepared) =
            analyze_prepared(&mesh, &AnalysisParams::default()).expect("measured");
        let prepared = prepared.expect("a surface");
        let scene = Scene::from_analysis(
            &prepared.mesh,
            prepared.filled.clone(),
            &analysis,
            UpAxis::Z,
        );
        Subject {
            header: FindHeader {
                inventory_no: "BENCH-1M".into(),
                ..FindHeader::default()
            },
            find_id: None,
            scan_id: None,
            source: "bench pot".into(),
            input_sha256: String::new(),
            analysis,
            prepared,
            scene,
            calipers: Vec::new(),
        }
    })
}

fn request() -> PlateRequest {
    PlateRequest {
        unrolling: UnrollChoice::Always,
        ..PlateRequest::default()
    }
}

#[divan::bench(sample_count = 3)]
fn plate_1m(bencher: divan::Bencher) {
    let s = subject();
    let req = request();
    bencher.bench(|| {
        let out = plate_of(divan::black_box(s), &req).expect("a plate");
        divan::black_box(out.page.items.len())
    });
}

#[divan::bench(sample_count = 3)]
fn plate_png_1m(bencher: divan::Bencher) {
    let s = subject();
    let out = plate_of(s, &request()).expect("a plate");
    bencher.bench(|| {
        let png = encode_page(divan::black_box(&out.page), PageFormat::Png, 12.0).expect("a PNG");
        divan::black_box(png.len())
    });
}
