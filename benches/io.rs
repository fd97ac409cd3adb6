//! Scan reading and mesh statistics on 1M-triangle meshes (a torus of 1000 × 500 quads).
//!
//! `cargo bench --bench io`. The files are written once into a temporary folder: binary PLY
//! with double and with float coordinates, ascii PLY, OBJ and binary STL. `inspect_*` is what
//! `sherd inspect` does: load (with sha256) and statistics.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use divan::{Bencher, black_box};
use glam::DVec3;
use sherd::mesh::Mesh;
use sherd::mesh::io::{self, LoadOptions};
use sherd::mesh::stats::MeshStats;

fn main() {
    divan::main();
}

/// A torus with `nu × nv` quads split into `2 nu nv` triangles, radii 60 and 20 mm.
fn torus(nu: u32, nv: u32) -> Mesh {
    let (big, small) = (60.0, 20.0);
    let mut positions = Vec::with_capacity((nu * nv) as usize);
    for i in 0..nu {
        let u = f64::from(i) / f64::from(nu) * std::f64::consts::TAU;
        for j in 0..nv {
            let v = f64::from(j) / f64::from(nv) * std::f64::consts::TAU;
            let r = big + small * v.cos();
            positions.push(DVec3::new(r * u.cos(), r * u.sin(), small * v.sin()));
        }
    }
    let mut triangles = Vec::with_capacity((2 * nu * nv) as usize);
    for i in 0..nu {
        for j in 0..nv {
            let a = i * nv + j;
            let b = ((i + 1) % nu) * nv + j;
            let c = ((i + 1) % nu) * nv + (j + 1) % nv;
            let d = i * nv + (j + 1) % nv;
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    Mesh {
        positions,
        triangles,
        ..Default::default()
    }
}

struct Files {
    _dir: tempfile::TempDir,
    mesh: Mesh,
    ply_double: PathBuf,
    ply_float: PathBuf,
    ply_ascii: PathBuf,
    obj: PathBuf,
    stl: PathBuf,
}

fn files() -> &'static Files {
    static FILES: OnceLock<Files> = OnceLock::new();
    FILES.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temp dir");
        let mesh = torus(1000, 500);
        assert_eq!(mesh.triangles.len(), 1_000_000);
        let write = |name: &str, f: &dyn Fn(&mut Vec<u8>)| {
            let mut buf = Vec::new();
            f(&mut buf);
            let p = dir.path().join(name);
            std::fs::write(&p, &buf).expect("write bench file");
            p
        };
        let ply_double = write("torus.ply", &|b| {
            io::ply::write_binary(b, &mesh, &[], &[]).expect("ply")
        });
        let ply_float = write("torus_float.ply", &|b| float_ply(b, &mesh));
        let ply_ascii = write("torus_ascii.ply", &|b| {
            io::ply::write(b, &mesh, io::ply::Encoding::Ascii, &[], &[]).expect("ply")
        });
        let obj = write("torus.obj", &|b| {
            io::obj::write(b, &mesh, &[]).expect("obj")
        });
        let stl = write("torus.stl", &|b| {
            io::stl::write_binary(b, &mesh, "torus").expect("stl")
        });
        Files {
            _dir: dir,
            mesh,
            ply_double,
            ply_float,
            ply_ascii,
            obj,
            stl,
        }
    })
}

/// Binary PLY with `float` coordinates and `uchar uint` face lists.
fn float_ply(b: &mut Vec<u8>, m: &Mesh) {
    b.extend_from_slice(
        format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\n\
             property float y\nproperty float z\nelement face {}\n\
             property list uchar uint vertex_indices\nend_header\n",
            m.positions.len(),
            m.triangles.len()
        )
        .as_bytes(),
    );
    for p in &m.positions {
        for c in p.as_vec3().to_array() {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &m.triangles {
        b.push(3);
        for i in t {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
}

fn load(path: &Path) -> io::Scan {
    io::load(path, &LoadOptions::default()).expect("bench file loads")
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn read_ply_binary_double_1m(b: Bencher) {
    let f = files();
    b.bench(|| load(&f.ply_double));
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn read_ply_binary_float_1m(b: Bencher) {
    let f = files();
    b.bench(|| load(&f.ply_float));
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn read_ply_ascii_1m(b: Bencher) {
    let f = files();
    b.bench(|| load(&f.ply_ascii));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn read_obj_1m(b: Bencher) {
    let f = files();
    b.bench(|| load(&f.obj));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn read_stl_binary_1m(b: Bencher) {
    let f = files();
    b.bench(|| load(&f.stl));
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn stats_1m(b: Bencher) {
    let f = files();
    b.bench(|| MeshStats::compute(black_box(&f.mesh)));
}

/// What `sherd inspect` does: load (with sha256) and statistics.
#[divan::bench(sample_count = 20, sample_size = 1)]
fn inspect_ply_1m(b: Bencher) {
    let f = files();
    b.bench(|| {
        let s = load(&f.ply_double);
        MeshStats::compute(&s.mesh)
    });
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn inspect_obj_1m(b: Bencher) {
    let f = files();
    b.bench(|| {
        let s = load(&f.obj);
        MeshStats::compute(&s.mesh)
    });
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn sha256_of_ply_1m(b: Bencher) {
    let f = files();
    let bytes = std::fs::read(&f.ply_double).expect("read");
    b.bench(|| io::sha256_hex(black_box(&bytes)));
}
