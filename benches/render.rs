//! The raster pass and the projection pass on tori filling most of a 2000 × 2000 image.
//!
//! `cargo bench --bench render` (medians are the figures to quote). A torus (R = 60 mm,
//! r = 25 mm) seen from 30° azimuth, 40° elevation at the scale that makes it about 1900 px
//! wide; `raster_*` times [`rasterize`] alone on vertices projected beforehand (both windings
//! drawn, no culling), `raster_into_*` the same into a reused buffer, `project_*` the projection of all vertices with [`Camera::project`].
//! Triangle counts: 1 000 × 500, 316 × 158 and 100 × 50 quads (1M, 100k, 10k triangles).

use std::sync::OnceLock;

use divan::{Bencher, black_box};
use glam::DVec3;
use sherd::render::camera::{Camera, View};
use sherd::render::raster::{rasterize, rasterize_into};

fn main() {
    divan::main();
}

/// Image side in pixels.
const SIDE: u32 = 2000;

struct Scene {
    positions: Vec<DVec3>,
    screen: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    camera: Camera,
}

fn scene(n_major: u32, n_minor: u32) -> Scene {
    let mesh = sherd::synth::torus(60.0, 25.0, n_major, n_minor);
    let view = View::Angle {
        azimuth_deg: 30.0,
        elevation_deg: 40.0,
    };
    // The torus is 170 mm across: 11 px/mm makes it about 1870 px wide.
    let mut camera = Camera::fit(&mesh.positions, view, 11.0, 0.0).expect("a valid camera");
    // Centre it in a SIDE × SIDE image.
    let (dw, dh) = (
        (SIDE as f64 - camera.width as f64) / 2.0,
        (SIDE as f64 - camera.height as f64) / 2.0,
    );
    camera.u0 -= dw.floor() / camera.px_per_mm;
    camera.v0 += dh.floor() / camera.px_per_mm;
    camera.width = SIDE;
    camera.height = SIDE;
    let screen = mesh.positions.iter().map(|&p| camera.project(p)).collect();
    Scene {
        positions: mesh.positions,
        screen,
        triangles: mesh.triangles,
        camera,
    }
}

fn torus_1m() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| scene(1000, 500))
}

fn torus_100k() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| scene(316, 158))
}

fn torus_10k() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| scene(100, 50))
}

fn raster(bencher: Bencher, s: &'static Scene) {
    bencher
        .counter(divan::counter::ItemsCount::new(s.triangles.len()))
        .bench(|| black_box(rasterize(black_box(&s.screen), &s.triangles, SIDE, SIDE)).width);
}

/// `rasterize_into` a buffer of the right size from the previous run: no page faults for the
/// 32 MB of output.
fn raster_reused(bencher: Bencher, s: &'static Scene) {
    let mut g = rasterize(&s.screen, &s.triangles, SIDE, SIDE);
    bencher
        .counter(divan::counter::ItemsCount::new(s.triangles.len()))
        .bench_local(|| {
            rasterize_into(&mut g, black_box(&s.screen), &s.triangles, SIDE, SIDE);
            black_box(&g.tri);
        });
}

fn project(bencher: Bencher, s: &'static Scene) {
    bencher
        .counter(divan::counter::ItemsCount::new(s.positions.len()))
        .bench(|| {
            let c = black_box(&s.camera);
            black_box(
                black_box(&s.positions)
                    .iter()
                    .map(|&p| c.project(p))
                    .collect::<Vec<DVec3>>(),
            )
            .len()
        });
}

#[divan::bench(sample_count = 20)]
fn raster_torus_1m(bencher: Bencher) {
    raster(bencher, torus_1m());
}

#[divan::bench(sample_count = 20)]
fn raster_into_torus_1m(bencher: Bencher) {
    raster_reused(bencher, torus_1m());
}

#[divan::bench(sample_count = 20)]
fn raster_torus_100k(bencher: Bencher) {
    raster(bencher, torus_100k());
}

#[divan::bench(sample_count = 20)]
fn raster_torus_10k(bencher: Bencher) {
    raster(bencher, torus_10k());
}

#[divan::bench(sample_count = 20)]
fn project_torus_1m(bencher: Bencher) {
    project(bencher, torus_1m());
}

// ---- ambient occlusion -------------------------------------------------------------------
// A 1M-triangle synthetic vessel (`VesselSpec::test_pot`, edge 0.47 mm: 1 009 066 triangles)
// seen from azimuth 20°, elevation 35°, at the scale that makes the image 2000 px high
// (1632 × 1989 px, 2.5M covered). `occlusion_1m` times the `occlusion` style with its default
// parameters (32 rays every 3rd pixel in x and y, edge-aware interpolation in between; the BVH,
// G-buffer and normals built beforehand); `bvh_build_1m` the BVH build.

struct AoScene {
    mesh: sherd::mesh::Mesh,
    camera: sherd::render::camera::Camera,
    screen: Vec<glam::DVec3>,
    gbuf: sherd::render::raster::GBuffer,
    normals: Vec<glam::DVec3>,
    bvh: sherd::render::bvh::Bvh,
}

fn ao_scene() -> &'static AoScene {
    static S: std::sync::OnceLock<AoScene> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        use sherd::render::camera::{Camera, View};
        let mut spec = sherd::synth::VesselSpec::test_pot();
        spec.resolution.edge_mm = 0.47;
        spec.resolution.fine_edge_mm = 0.47;
        let mesh = sherd::synth::vessel(&spec, 1).expect("a valid vessel").mesh;
        let view = View::Angle {
            azimuth_deg: 20.0,
            elevation_deg: 35.0,
        };
        let unit = Camera::fit(&mesh.positions, view, 1.0, 0.0).expect("a valid camera");
        let px = 2000.0 / f64::from(unit.width.max(unit.height));
        let camera = Camera::fit(&mesh.positions, view, px, 0.0).expect("a valid camera");
        let screen: Vec<glam::DVec3> = mesh.positions.iter().map(|&p| camera.project(p)).collect();
        let gbuf =
            sherd::render::raster::rasterize(&screen, &mesh.triangles, camera.width, camera.height);
        let normals = sherd::mesh::normals::vertex_normals(&mesh);
        let bvh = sherd::render::bvh::Bvh::from_mesh(&mesh).expect("a valid mesh");
        AoScene {
            mesh,
            camera,
            screen,
            gbuf,
            normals,
            bvh,
        }
    })
}

#[divan::bench(sample_count = 3)]
fn occlusion_1m(bencher: divan::Bencher) {
    let s = ao_scene();
    let params = sherd::render::occlusion::OcclusionParams::default();
    bencher.bench(|| {
        let img = sherd::render::occlusion::occlusion(
            &s.camera, &s.gbuf, &s.screen, &s.mesh, &s.normals, &s.bvh, &params,
        )
        .expect("valid inputs");
        divan::black_box(img.width)
    });
}

#[divan::bench(sample_count = 3)]
fn bvh_build_1m(bencher: divan::Bencher) {
    let s = ao_scene();
    bencher.bench(|| {
        let bvh = sherd::render::bvh::Bvh::from_mesh(divan::black_box(&s.mesh)).expect("valid");
        divan::black_box(bvh.node_count())
    });
}

/// A whole figure: projection, raster, composite shading and silhouettes of the 1M-triangle
/// torus at about 2000 × 1500 px, with the view-independent data (normals, curvature) cached
/// as for the second and later figures of a find.
struct FigureScene {
    scene: sherd::render::scene::Scene,
    cache: std::sync::Mutex<sherd::render::figure::RenderCache>,
}

fn figure_scene() -> &'static FigureScene {
    static S: OnceLock<FigureScene> = OnceLock::new();
    S.get_or_init(|| {
        let mesh = sherd::synth::torus(60.0, 25.0, 1000, 500);
        let scene = sherd::render::scene::Scene {
            mesh,
            filled: Vec::new(),
            frame: sherd::render::scene::ObjectFrame::Scan {
                up: sherd::render::scene::UpAxis::Z,
            },
        };
        let mut cache = sherd::render::figure::RenderCache::new();
        for style in [
            sherd::render::figure::Style::Composite,
            sherd::render::figure::Style::Cartoon,
        ] {
            let p = figure_params(style);
            sherd::render::figure::render_cached(&scene, &p, &mut cache).expect("renders");
        }
        FigureScene {
            scene,
            cache: std::sync::Mutex::new(cache),
        }
    })
}

fn figure_params(style: sherd::render::figure::Style) -> sherd::render::figure::RenderParams {
    let mut p = sherd::render::figure::RenderParams::for_style(style);
    p.view = View::Angle {
        azimuth_deg: 30.0,
        elevation_deg: 40.0,
    };
    p.scale = sherd::render::camera::Scale::PxPerMm(11.0);
    p.margin_mm = 0.0;
    p
}

fn figure(bencher: Bencher, style: sherd::render::figure::Style) {
    let s = figure_scene();
    let p = figure_params(style);
    bencher.bench(|| {
        let mut cache = s.cache.lock().expect("cache");
        black_box(sherd::render::figure::render_cached(&s.scene, &p, &mut cache).expect("renders"))
    });
}

#[divan::bench(sample_count = 10)]
fn figure_composite_1m(bencher: Bencher) {
    figure(bencher, sherd::render::figure::Style::Composite);
}

#[divan::bench(sample_count = 10)]
fn figure_cartoon_1m(bencher: Bencher) {
    figure(bencher, sherd::render::figure::Style::Cartoon);
}
