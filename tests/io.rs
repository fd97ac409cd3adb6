//! Scan readers: every variant of PLY, OBJ and STL, a corpus of malformed files (each with
//! its error kind and location), writer round trips, a no-panic mutation test, and the real
//! scans in `../shared/data`.

mod common;
use common::shared_data;

use std::path::{Path, PathBuf};

use glam::{DVec3, Vec2, Vec3};
use sherd::mesh::io::{self, Format, LoadError, LoadErrorKind, LoadOptions, Location, Scan};
use sherd::mesh::stats::MeshStats;
use sherd::mesh::{Mesh, Units};

// ------------------------------------------------------------------------------------------
// Helpers

/// Millimetres, so that positions come back exactly as written.
fn mm() -> LoadOptions {
    LoadOptions {
        units: Some(Units::Mm),
    }
}

fn parse(name: &str, bytes: &[u8]) -> Result<Scan, LoadError> {
    io::load_bytes(Path::new(name), bytes, &mm())
}

fn ok(name: &str, bytes: &[u8]) -> Scan {
    match parse(name, bytes) {
        Ok(s) => s,
        Err(e) => panic!("{name} should load: {e}"),
    }
}

fn err(name: &str, bytes: &[u8]) -> LoadError {
    match parse(name, bytes) {
        Ok(s) => panic!(
            "{name} should fail, loaded {} vertices {} triangles",
            s.mesh.positions.len(),
            s.mesh.triangles.len()
        ),
        Err(e) => e,
    }
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write test file");
    p
}

fn el(element: &str, index: u64) -> Location {
    Location::Element {
        element: element.into(),
        index,
    }
}

/// A small deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
    fn f64(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Enc {
    Ascii,
    Le,
    Be,
}

const ENCODINGS: [Enc; 3] = [Enc::Ascii, Enc::Le, Enc::Be];

impl Enc {
    fn name(self) -> &'static str {
        match self {
            Enc::Ascii => "ascii",
            Enc::Le => "binary_little_endian",
            Enc::Be => "binary_big_endian",
        }
    }
    fn format(self) -> Format {
        match self {
            Enc::Ascii => Format::PlyAscii,
            Enc::Le => Format::PlyBinaryLe,
            Enc::Be => Format::PlyBinaryBe,
        }
    }
}

/// Builds a PLY file: a header and values appended in the file's encoding.
struct Ply {
    enc: Enc,
    header: String,
    body: Vec<u8>,
}

impl Ply {
    fn new(enc: Enc, header_lines: &str) -> Ply {
        Ply {
            enc,
            header: format!("ply\nformat {} 1.0\n{header_lines}end_header\n", enc.name()),
            body: Vec::new(),
        }
    }

    /// Append one value of PLY type `ty`.
    fn v(&mut self, ty: &str, x: f64) -> &mut Ply {
        let be = self.enc == Enc::Be;
        macro_rules! b {
            ($v:expr) => {{
                let v = $v;
                if be {
                    v.to_be_bytes().to_vec()
                } else {
                    v.to_le_bytes().to_vec()
                }
            }};
        }
        let bytes = match ty {
            "char" | "int8" => b!(x as i8),
            "uchar" | "uint8" => b!(x as u8),
            "short" | "int16" => b!(x as i16),
            "ushort" | "uint16" => b!(x as u16),
            "int" | "int32" => b!(x as i32),
            "uint" | "uint32" => b!(x as u32),
            "float" | "float32" => b!(x as f32),
            "double" | "float64" => b!(x),
            other => panic!("type {other}"),
        };
        if self.enc == Enc::Ascii {
            let s = match ty {
                "float" | "float32" => format!("{} ", x as f32),
                "double" | "float64" => format!("{x} "),
                _ => format!("{} ", x as i64),
            };
            self.body.extend_from_slice(s.as_bytes());
        } else {
            self.body.extend_from_slice(&bytes);
        }
        self
    }

    /// Several values of one type.
    fn vs(&mut self, ty: &str, xs: &[f64]) -> &mut Ply {
        for &x in xs {
            self.v(ty, x);
        }
        self
    }

    /// End a record (a newline in ascii).
    fn nl(&mut self) -> &mut Ply {
        if self.enc == Enc::Ascii {
            self.body.push(b'\n');
        }
        self
    }

    fn bytes(&self) -> Vec<u8> {
        let mut b = self.header.clone().into_bytes();
        b.extend_from_slice(&self.body);
        b
    }

    fn header_len(&self) -> u64 {
        self.header.len() as u64
    }
}

const XYZ_FLOAT: &str = "property float x\nproperty float y\nproperty float z\n";
const FACE_UCHAR_INT: &str = "property list uchar int vertex_indices\n";

/// A unit square as four float vertices and the given faces (lists of indices).
fn square(enc: Enc, faces: &[&[f64]]) -> Ply {
    let mut p = Ply::new(
        enc,
        &format!(
            "element vertex 4\n{XYZ_FLOAT}element face {}\n{FACE_UCHAR_INT}",
            faces.len()
        ),
    );
    for v in [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        p.vs("float", &v).nl();
    }
    for f in faces {
        p.v("uchar", f.len() as f64).vs("int", f).nl();
    }
    p
}

fn dv(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

// ------------------------------------------------------------------------------------------
// PLY

#[test]
fn ply_every_scalar_type_for_positions_and_indices() {
    let types = [
        ("char", true),
        ("int8", true),
        ("uchar", false),
        ("uint8", false),
        ("short", true),
        ("int16", true),
        ("ushort", false),
        ("uint16", false),
        ("int", true),
        ("int32", true),
        ("uint", false),
        ("uint32", false),
        ("float", true),
        ("float32", true),
        ("double", true),
        ("float64", true),
    ];
    let int_types = [
        "char", "uchar", "short", "ushort", "int", "uint", "int8", "uint32",
    ];
    let mut files = 0;
    for enc in ENCODINGS {
        for (i, (ty, signed)) in types.iter().enumerate() {
            let ct = int_types[i % int_types.len()];
            let it = int_types[(i + 3) % int_types.len()];
            let mut p = Ply::new(
                enc,
                &format!(
                    "element vertex 3\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\n\
                     element face 1\nproperty list {ct} {it} vertex_indices\n"
                ),
            );
            let neg = if *signed { -7.0 } else { 7.0 };
            let verts = [[1.0, 2.0, 3.0], [neg, 100.0, 0.0], [5.0, 6.0, 127.0]];
            for v in verts {
                p.vs(ty, &v).nl();
            }
            p.v(ct, 3.0).vs(it, &[2.0, 0.0, 1.0]).nl();
            let s = ok(&format!("t_{ty}_{enc:?}.ply"), &p.bytes());
            assert_eq!(s.format, enc.format(), "{ty} {enc:?}");
            let want: Vec<DVec3> = verts.iter().map(|v| dv(v[0], v[1], v[2])).collect();
            assert_eq!(s.mesh.positions, want, "{ty} {enc:?}");
            assert_eq!(s.mesh.triangles, vec![[2, 0, 1]], "{ty}/{ct}/{it} {enc:?}");
            files += 1;
        }
    }
    assert_eq!(files, 48);
}

#[test]
fn ply_fractional_values_survive_every_encoding() {
    for enc in ENCODINGS {
        let mut p = Ply::new(
            enc,
            "element vertex 2\nproperty double x\nproperty double y\nproperty float z\n",
        );
        p.vs("double", &[0.1, -1.0e-300]).v("float", 0.3).nl();
        p.vs("double", &[123456.789012345, 7.0])
            .v("float", -2.5e-3)
            .nl();
        let s = ok("frac.ply", &p.bytes());
        assert_eq!(s.mesh.positions[0], dv(0.1, -1.0e-300, f64::from(0.3f32)));
        assert_eq!(
            s.mesh.positions[1],
            dv(123456.789012345, 7.0, f64::from(-2.5e-3f32))
        );
        assert!(s.is_point_cloud());
    }
}

#[test]
fn ply_polygons_are_fan_triangulated() {
    for enc in ENCODINGS {
        let p = square(
            enc,
            &[
                &[0.0, 1.0, 2.0, 3.0],
                &[3.0, 0.0, 2.0],
                &[0.0, 1.0, 2.0, 3.0, 1.0],
            ],
        );
        let s = ok("poly.ply", &p.bytes());
        assert_eq!(
            s.mesh.triangles,
            vec![
                [0, 1, 2],
                [0, 2, 3],
                [3, 0, 2],
                [0, 1, 2],
                [0, 2, 3],
                [0, 3, 1]
            ],
            "{enc:?}"
        );
        let st = MeshStats::compute(&s.mesh);
        assert!((st.surface_area_mm2 - (1.0 + 0.5 + 1.0 + 0.5)).abs() < 1e-12);
    }
}

#[test]
fn ply_tristrips_restart_and_alternate_winding() {
    for enc in ENCODINGS {
        let mut p = Ply::new(
            enc,
            &format!(
                "element vertex 6\n{XYZ_FLOAT}element tristrips 1\n\
                 property list int int vertex_indices\n"
            ),
        );
        for i in 0..6 {
            p.vs("float", &[f64::from(i), f64::from(i % 2), 0.0]).nl();
        }
        // Strip 0 1 2 3 4, restart, strip 5 4 3 with a degenerate joint 3 3 (dropped).
        let strip = [0.0, 1.0, 2.0, 3.0, 4.0, -1.0, 5.0, 4.0, 3.0, 3.0];
        p.v("int", strip.len() as f64).vs("int", &strip).nl();
        let s = ok("strip.ply", &p.bytes());
        assert_eq!(
            s.mesh.triangles,
            vec![[0, 1, 2], [2, 1, 3], [2, 3, 4], [5, 4, 3]],
            "{enc:?}"
        );
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("degenerate triangles"))
        );
    }
}

#[test]
fn ply_faces_and_strips_together() {
    let mut p = Ply::new(
        Enc::Le,
        &format!(
            "element vertex 4\n{XYZ_FLOAT}element face 1\n{FACE_UCHAR_INT}element tristrips 1\n\
             property list uchar uint vertex_indices\n"
        ),
    );
    for v in [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        p.vs("float", &v);
    }
    p.v("uchar", 3.0).vs("int", &[0.0, 1.0, 2.0]);
    p.v("uchar", 4.0).vs("uint", &[1.0, 2.0, 0.0, 3.0]);
    let s = ok("both.ply", &p.bytes());
    assert_eq!(s.mesh.triangles, vec![[0, 1, 2], [1, 2, 0], [0, 2, 3]]);
}

#[test]
fn ply_unknown_elements_and_list_properties_are_skipped() {
    for enc in ENCODINGS {
        let mut p = Ply::new(
            enc,
            "comment made by hand\nobj_info scanner v1\n\
             element material 2\nproperty uchar ambient\nproperty list ushort float coeffs\n\
             element vertex 3\nproperty float confidence\nproperty double x\n\
             property list uchar short samples\nproperty double y\nproperty double z\n\
             property int flags\n\
             element face 2\nproperty list uchar float texcoord\n\
             property list ushort uint vertex_index\nproperty uchar quality\n\
             element edge 1\nproperty int vertex1\nproperty int vertex2\n\
             property list int double weights\n",
        );
        p.v("uchar", 1.0)
            .v("ushort", 2.0)
            .vs("float", &[0.5, 0.25])
            .nl();
        p.v("uchar", 9.0).v("ushort", 0.0).nl();
        for (i, v) in [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.5]]
            .iter()
            .enumerate()
        {
            p.v("float", 0.9).v("double", v[0]);
            p.v("uchar", i as f64).vs("short", &vec![-3.0; i]);
            p.vs("double", &v[1..]).v("int", -1.0).nl();
        }
        p.v("uchar", 6.0).vs("float", &[0.0; 6]);
        p.v("ushort", 3.0)
            .vs("uint", &[0.0, 1.0, 2.0])
            .v("uchar", 200.0)
            .nl();
        p.v("uchar", 0.0)
            .v("ushort", 4.0)
            .vs("uint", &[2.0, 1.0, 0.0, 1.0]);
        p.v("uchar", 1.0).nl();
        p.vs("int", &[0.0, 1.0])
            .v("int", 2.0)
            .vs("double", &[1.0, 2.0])
            .nl();
        let s = ok("skip.ply", &p.bytes());
        assert_eq!(
            s.mesh.positions,
            vec![dv(1.0, 2.0, 3.0), dv(4.0, 5.0, 6.0), dv(7.0, 8.0, 9.5)],
            "{enc:?}"
        );
        assert_eq!(s.mesh.triangles, vec![[0, 1, 2], [2, 1, 0], [2, 0, 1]]);
        let w = s.warnings.join("\n");
        assert!(w.contains("skipped element `material` (2 records)"), "{w}");
        assert!(w.contains("skipped element `edge` (1 records)"), "{w}");
        assert!(w.contains("confidence, samples, flags"), "{w}");
        assert!(!w.contains("bytes after"), "{w}");
    }
}

#[test]
fn ply_face_fast_path_and_general_path_agree() {
    // All-triangle faces with an extra scalar (fast path) against the same faces with one
    // quad split by hand (general path) and with an extra list (general path).
    let mut r = Rng(7);
    let n = 50u32;
    let tris: Vec<[u32; 3]> = (0..3000)
        .map(|_| {
            [
                r.below(u64::from(n)) as u32,
                r.below(u64::from(n)) as u32,
                r.below(u64::from(n)) as u32,
            ]
        })
        .collect();
    for enc in [Enc::Le, Enc::Be] {
        for extra in [
            "property uchar flags\n",
            "property list uchar uchar other\n",
        ] {
            let mut p = Ply::new(
                enc,
                &format!(
                    "element vertex {n}\n{XYZ_FLOAT}element face {}\n\
                     property list uchar uint vertex_indices\n{extra}",
                    tris.len()
                ),
            );
            for i in 0..n {
                p.vs("float", &[f64::from(i), 0.0, 0.0]);
            }
            for t in &tris {
                p.v("uchar", 3.0).vs("uint", &t.map(f64::from));
                if extra.contains("list") {
                    p.v("uchar", 2.0).vs("uchar", &[1.0, 2.0]);
                } else {
                    p.v("uchar", 5.0);
                }
            }
            let s = ok("fast.ply", &p.bytes());
            assert_eq!(s.mesh.triangles, tris, "{enc:?} {extra}");
        }
    }
}

#[test]
fn ply_normals_colours_uvs() {
    let cases = [
        // (header of the attribute properties, values written, expected colour, uv)
        (
            "property float nx\nproperty float ny\nproperty float nz\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\n\
             property float u\nproperty float v\n",
            vec![
                ("float", 0.0),
                ("float", 0.6),
                ("float", 0.8),
                ("uchar", 10.0),
                ("uchar", 20.0),
                ("uchar", 30.0),
                ("float", 0.25),
                ("float", 0.75),
            ],
            Some([10, 20, 30, 255]),
            Some(Vec2::new(0.25, 0.75)),
            true,
        ),
        (
            "property float diffuse_red\nproperty float diffuse_green\nproperty float diffuse_blue\n\
             property float alpha\nproperty double s\nproperty double t\n",
            vec![
                ("float", 1.0),
                ("float", 0.5),
                ("float", 0.0),
                ("float", 0.2),
                ("double", 0.5),
                ("double", 1.0),
            ],
            Some([255, 128, 0, 51]),
            Some(Vec2::new(0.5, 1.0)),
            false,
        ),
        (
            "property uchar diffuse_red\nproperty uchar diffuse_green\nproperty uchar diffuse_blue\n\
             property uchar diffuse_alpha\nproperty float texture_u\nproperty float texture_v\n",
            vec![
                ("uchar", 1.0),
                ("uchar", 2.0),
                ("uchar", 3.0),
                ("uchar", 4.0),
                ("float", 0.125),
                ("float", 0.5),
            ],
            Some([1, 2, 3, 4]),
            Some(Vec2::new(0.125, 0.5)),
            false,
        ),
        (
            // Half a colour and half a uv: neither is kept.
            "property uchar red\nproperty float u\n",
            vec![("uchar", 1.0), ("float", 0.5)],
            None,
            None,
            false,
        ),
    ];
    for enc in ENCODINGS {
        for (props, vals, colour, uv, normals) in &cases {
            let mut p = Ply::new(enc, &format!("element vertex 2\n{XYZ_FLOAT}{props}"));
            for i in 0..2 {
                p.vs("float", &[f64::from(i), 0.0, 0.0]);
                for (ty, v) in vals {
                    p.v(ty, *v);
                }
                p.nl();
            }
            let s = ok("attr.ply", &p.bytes());
            assert_eq!(s.mesh.positions.len(), 2);
            assert_eq!(
                s.mesh.colors.as_ref().map(|c| c[1]),
                *colour,
                "{enc:?} {props}"
            );
            assert_eq!(s.mesh.uvs.as_ref().map(|c| c[0]), *uv, "{enc:?} {props}");
            assert_eq!(s.mesh.normals.is_some(), *normals);
            if *normals {
                let n = s.mesh.normals.as_ref().map(|n| n[1]);
                assert_eq!(n, Some(Vec3::new(0.0, 0.6, 0.8)));
            }
            if colour.is_none() {
                assert!(
                    s.warnings
                        .iter()
                        .any(|w| w.contains("ignored vertex properties"))
                );
            }
        }
    }
}

#[test]
fn ply_point_cloud_keeps_positions_and_normals() {
    let mut p = Ply::new(
        Enc::Le,
        "element vertex 3\nproperty double x\nproperty double y\nproperty double z\n\
         property double nx\nproperty double ny\nproperty double nz\n",
    );
    for i in 0..3 {
        p.vs("double", &[f64::from(i), 1.0, 2.0, 0.0, 0.0, 1.0]);
    }
    let s = ok("cloud.ply", &p.bytes());
    assert!(s.is_point_cloud());
    assert!(s.mesh.is_point_cloud());
    assert_eq!(s.mesh.positions[2], dv(2.0, 1.0, 2.0));
    assert_eq!(s.mesh.normals.as_deref(), Some(&[Vec3::Z; 3][..]));
    assert!(
        s.warnings
            .contains(&"point cloud: 3 points, no faces".to_string())
    );
    // With an empty face element it is still a point cloud.
    let p2 = Ply::new(
        Enc::Ascii,
        &format!("element vertex 1\n{XYZ_FLOAT}element face 0\n{FACE_UCHAR_INT}"),
    );
    let mut b = p2.bytes();
    b.extend_from_slice(b"1 2 3\n");
    let s = ok("cloud2.ply", &b);
    assert!(s.is_point_cloud());
    assert_eq!(s.mesh.positions, vec![dv(1.0, 2.0, 3.0)]);
}

#[test]
fn ply_crlf_header_and_trailing_bytes() {
    let p = square(Enc::Le, &[&[0.0, 1.0, 2.0]]);
    let mut b = p.header.replace('\n', "\r\n").into_bytes();
    b.extend_from_slice(&p.body);
    b.extend_from_slice(b"junk!");
    let s = ok("crlf.ply", &b);
    assert_eq!(s.mesh.triangles, vec![[0, 1, 2]]);
    let w = s.warnings.join("\n");
    assert!(w.contains("5 bytes after the last element ignored"), "{w}");
    // Ascii with trailing tokens.
    let mut a = square(Enc::Ascii, &[&[0.0, 1.0, 2.0]]).bytes();
    a.extend_from_slice(b"9 9 9\n");
    let s = ok("trail.ply", &a);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("after the last element"))
    );
}

#[test]
fn ply_sha256_size_and_units() {
    let bytes = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let d = tmp();
    let path = write_file(d.path(), "tri.ply", bytes);
    let s = io::load(&path, &LoadOptions::default()).expect("loads");
    assert_eq!(
        s.sha256,
        "63b20ee04952175933ef1fb50ad90c6e1cd47c3f66106e9a0a51d88941e9abd8"
    );
    assert_eq!(s.file_bytes, 180);
    assert_eq!(s.path, path);
    // Extent 1 is read as metres.
    assert_eq!((s.units, s.units_guessed), (Units::M, true));
    assert_eq!(s.mesh.positions[1], dv(1000.0, 0.0, 0.0));
    let s = io::load(
        &path,
        &LoadOptions {
            units: Some(Units::Cm),
        },
    )
    .expect("loads");
    assert_eq!((s.units, s.units_guessed), (Units::Cm, false));
    assert_eq!(s.mesh.positions[2], dv(0.0, 10.0, 0.0));
}

// ------------------------------------------------------------------------------------------
// OBJ

#[test]
fn obj_polygons_negative_indices_and_all_forms() {
    let text = "# test\nmtllib missing.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n\
                vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n\
                g quad\nusemtl m\ns 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\n\
                v 2 0 0\nv 2 1 0\nf -5 -2 -1\nf 2//1 5//1 6//1 3//1\nf 6/3 -3/4 4/4\n\
                l 1 2\nf 1 2 3 4 5\n";
    let s = ok("poly.obj", text.as_bytes());
    assert_eq!(s.format, Format::Obj);
    assert_eq!(s.mesh.positions.len(), 6);
    assert_eq!(s.mesh.positions[4], dv(2.0, 0.0, 0.0));
    assert_eq!(
        s.mesh.triangles,
        vec![
            [0, 1, 2],
            [0, 2, 3],
            [1, 4, 5],
            [1, 4, 5],
            [1, 5, 2],
            [5, 3, 3],
            [0, 1, 2],
            [0, 2, 3],
            [0, 3, 4]
        ]
    );
    let w = s.warnings.join("\n");
    assert!(
        w.contains("material library `missing.mtl` (line 2) not found"),
        "{w}"
    );
    assert!(w.contains("`l` (line 22)"), "{w}");
    // Some faces lack texture coordinates: dropped.
    assert!(s.mesh.uvs.is_none());
    assert!(w.contains("texture coordinates dropped"), "{w}");
}

#[test]
fn obj_consistent_attributes_are_kept_per_position() {
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 5 5\n\
                vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 1 0\n\
                vn 0 0 1\nvn 0 0 1\n\
                f 1/1/1 2/2/1 3/3/2\nf 1/1/2 3/3/1 4/4/1\nf 2/5/1 4/4/2 3/3/2\n";
    let s = ok("attrs.obj", text.as_bytes());
    // vt 5 has the same value as vt 2, and vn 1 == vn 2: consistent.
    assert_eq!(
        s.mesh.uvs.as_deref(),
        Some(
            &[
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(0.0, 1.0),
                Vec2::ZERO
            ][..]
        )
    );
    assert_eq!(s.mesh.normals.as_deref().map(|n| n.len()), Some(5));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    // Unreferenced `v` records are kept, in order.
    assert_eq!(s.mesh.positions[4], dv(5.0, 5.0, 5.0));
    // A seam: one position with two different uvs drops them with a warning.
    let seam = "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0.5 0.5\n\
                f 1/1 2/2 3/3\nf 1/4 3/3 2/2\n";
    let s = ok("seam.obj", seam.as_bytes());
    assert!(s.mesh.uvs.is_none());
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("texture coordinates dropped: vertex 1"))
    );
}

#[test]
fn obj_vertex_colours_and_point_cloud() {
    let s = ok(
        "c.obj",
        b"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 0.5\nf 1 2 3\n",
    );
    assert_eq!(
        s.mesh.colors.as_deref(),
        Some(&[[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 128, 255]][..])
    );
    let s = ok("pc.obj", b"v 0 0 0\nvn 0 0 1\nv 1 2 3\nvn 1 0 0\n");
    assert!(s.is_point_cloud());
    assert_eq!(s.mesh.normals.as_deref(), Some(&[Vec3::Z, Vec3::X][..]));
    assert!(
        s.warnings
            .iter()
            .any(|w| w == "point cloud: 2 points, no faces")
    );
}

#[test]
fn obj_material_and_texture_checks() {
    let d = tmp();
    let obj = "mtllib good.mtl\nmtllib nomap.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    write_file(
        d.path(),
        "good.mtl",
        b"newmtl a\nKd 1 1 1\nmap_Kd tex.png\n",
    );
    write_file(d.path(), "tex.png", b"not really a png");
    write_file(
        d.path(),
        "nomap.mtl",
        b"newmtl b\nmap_Kd gone.png\nmap_Bump -bm 1 bump.png\n",
    );
    write_file(d.path(), "bump.png", b"x");
    let p = write_file(d.path(), "m.obj", obj.as_bytes());
    let s = io::load(&p, &mm()).expect("loads");
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    assert!(s.warnings[0].contains("texture `gone.png` of material `b`"));
}

#[test]
fn obj_crlf_tabs_and_exponents() {
    let s = ok(
        "w.obj",
        b"v\t1e2  -2.5E-1\t3\r\nv 0 0 0\r\nv +1 .5 5.\r\nf 1 2 3\r\n",
    );
    assert_eq!(s.mesh.positions[0], dv(100.0, -0.25, 3.0));
    assert_eq!(s.mesh.positions[2], dv(1.0, 0.5, 5.0));
    assert_eq!(s.mesh.triangles, vec![[0, 1, 2]]);
    // A byte order mark does not hide the first statement.
    let s = ok("bom", b"\xEF\xBB\xBFv 1 2 3\nv 0 0 0\nv 0 1 0\nf 1 2 3\n");
    assert_eq!(s.format, Format::Obj);
    assert_eq!(s.mesh.positions[0], dv(1.0, 2.0, 3.0));
}

#[test]
fn obj_forward_references_are_allowed() {
    let s = ok("fw.obj", b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
    assert_eq!(s.mesh.triangles, vec![[0, 1, 2]]);
}

// ------------------------------------------------------------------------------------------
// STL

fn stl_binary(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b[..header.len().min(80)].copy_from_slice(&header[..header.len().min(80)]);
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        for _ in 0..3 {
            b.extend_from_slice(&0f32.to_le_bytes());
        }
        for v in t {
            for c in v {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

/// A tetrahedron O, Y, X, Z with outward faces; one corner written as -0.0.
const TET: [[[f32; 3]; 3]; 4] = [
    [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
    [[-0.0, 0.0, -0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
    [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]],
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
];

#[test]
fn stl_binary_welds_and_detects_by_size() {
    for header in [
        &b"binary tetrahedron"[..],
        b"solid but binary, as some exporters write",
    ] {
        let b = stl_binary(header, &TET);
        let s = ok("tet.stl", &b);
        assert_eq!(s.format, Format::StlBinary);
        // 12 corners, 4 distinct positions (-0.0 welds with 0.0), first-seen order.
        assert_eq!(
            s.mesh.positions,
            vec![
                dv(0.0, 0.0, 0.0),
                dv(0.0, 1.0, 0.0),
                dv(1.0, 0.0, 0.0),
                dv(0.0, 0.0, 1.0)
            ]
        );
        assert_eq!(
            s.mesh.triangles,
            vec![[0, 1, 2], [0, 2, 3], [0, 3, 1], [2, 1, 3]]
        );
        let st = MeshStats::compute(&s.mesh);
        assert!(st.watertight);
        assert!((st.volume_mm3.unwrap_or(0.0) - 1.0 / 6.0).abs() < 1e-12);
        // Detected by content without an extension too.
        assert_eq!(ok("noext", &b).format, Format::StlBinary);
    }
}

#[test]
fn stl_binary_trailing_bytes_are_a_warning() {
    let mut b = stl_binary(b"x", &TET);
    b.extend_from_slice(b"extra");
    let s = ok("tail.stl", &b);
    assert_eq!(s.mesh.triangles.len(), 4);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("5 bytes after the last triangle"))
    );
}

#[test]
fn stl_ascii_solids_and_polygons() {
    let text = "solid one\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n\
                vertex 1 1 0\n  endloop\n endfacet\nendsolid one\n\
                SOLID two\nFACET NORMAL 0 0 1\nOUTER LOOP\nVERTEX 1 1 0\nVERTEX 0 1 0\nVERTEX 0 0 0\n\
                VERTEX -1 0 0\nENDLOOP\nENDFACET\nENDSOLID\n";
    let s = ok("two.stl", text.as_bytes());
    assert_eq!(s.format, Format::StlAscii);
    assert_eq!(s.mesh.positions.len(), 5);
    assert_eq!(s.mesh.triangles, vec![[0, 1, 2], [2, 3, 0], [2, 0, 4]]);
    assert!(s.warnings.iter().any(|w| w.contains("2 solids")));
    // An ascii STL without `.stl` is recognised by `solid` + `facet`.
    assert_eq!(ok("two.txt", text.as_bytes()).format, Format::StlAscii);
}

// ------------------------------------------------------------------------------------------
// Detection

#[test]
fn content_wins_over_extension() {
    let ply = square(Enc::Ascii, &[&[0.0, 1.0, 2.0]]).bytes();
    assert_eq!(ok("really_ply.obj", &ply).format, Format::PlyAscii);
    assert_eq!(
        ok("really_obj.stl", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").format,
        Format::Obj
    );
    assert_eq!(ok("noext", b"# hi\nv 0 0 0\n").format, Format::Obj);
    // glTF is read by its content: an asset without geometry is empty, a GLB header that
    // promises more bytes than the file has is truncated
    let e = err("model.gltf", br#"{"asset": {"version": "2.0"}}"#);
    assert!(matches!(e.kind, LoadErrorKind::Empty(_)), "{e}");
    let e = err("x.glb", b"glTF\x02\0\0\0rest");
    assert!(matches!(e.kind, LoadErrorKind::Truncated(_)), "{e}");
    let e = err("notes.txt", b"hello world\nthis is not a scan\n");
    assert!(
        matches!(&e.kind, LoadErrorKind::UnknownFormat(m) if m.contains("`.txt`") && m.contains("hello world")),
        "{e}"
    );
}

// ------------------------------------------------------------------------------------------
// Malformed files

/// Which error a malformed file must give.
#[derive(Debug)]
enum Want {
    Header,
    Syntax,
    Truncated,
    Count { declared: u64, found: u64 },
    Index { index: i64, vertices: u64 },
    TooFew(u64),
    NonFinite,
    Empty,
    Value,
    Unknown,
    Unsupported,
}

fn matches_want(kind: &LoadErrorKind, want: &Want) -> bool {
    match (kind, want) {
        (LoadErrorKind::Header(_), Want::Header)
        | (LoadErrorKind::Syntax(_), Want::Syntax)
        | (LoadErrorKind::Truncated(_), Want::Truncated)
        | (LoadErrorKind::NonFinite(_), Want::NonFinite)
        | (LoadErrorKind::Empty(_), Want::Empty)
        | (LoadErrorKind::Value(_), Want::Value)
        | (LoadErrorKind::UnknownFormat(_), Want::Unknown)
        | (LoadErrorKind::Unsupported(_), Want::Unsupported) => true,
        (
            LoadErrorKind::CountMismatch {
                declared, found, ..
            },
            Want::Count {
                declared: d,
                found: f,
            },
        ) => declared == d && found == f,
        (
            LoadErrorKind::IndexOutOfRange { index, vertices },
            Want::Index {
                index: i,
                vertices: v,
            },
        ) => index == i && vertices == v,
        (LoadErrorKind::TooFewIndices { count }, Want::TooFew(c)) => count == c,
        _ => false,
    }
}

struct Bad {
    name: &'static str,
    bytes: Vec<u8>,
    want: Want,
    at: Location,
}

fn bad(name: &'static str, bytes: impl Into<Vec<u8>>, want: Want, at: Location) -> Bad {
    Bad {
        name,
        bytes: bytes.into(),
        want,
        at,
    }
}

fn malformed_corpus() -> Vec<Bad> {
    let mut v = Vec::new();
    let tri_le = |n_faces: usize| {
        let mut p = Ply::new(
            Enc::Le,
            &format!("element vertex 3\n{XYZ_FLOAT}element face {n_faces}\n{FACE_UCHAR_INT}"),
        );
        for x in [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            p.vs("float", &x);
        }
        p
    };

    // 1. Truncated binary vertex block: 4 declared, 2.5 present.
    let mut p = Ply::new(Enc::Le, &format!("element vertex 4\n{XYZ_FLOAT}"));
    p.vs("float", &[0.0; 6]).vs("float", &[1.0, 2.0]);
    let at = Location::Byte(p.header_len() + 24);
    v.push(bad(
        "ply_truncated_vertices.ply",
        p.bytes(),
        Want::Count {
            declared: 4,
            found: 2,
        },
        at,
    ));

    // 2. Truncated face block: the second face lacks its last index.
    let mut p = tri_le(2);
    p.v("uchar", 3.0).vs("int", &[0.0, 1.0, 2.0]);
    p.v("uchar", 3.0).vs("int", &[0.0, 1.0]);
    let at = Location::Byte(p.header_len() + 36 + 13 + 1);
    v.push(bad(
        "ply_truncated_faces.ply",
        p.bytes(),
        Want::Truncated,
        at,
    ));

    // 3. Header count lies (ascii): 5 vertices declared, 3 given.
    let mut p = Ply::new(Enc::Ascii, &format!("element vertex 5\n{XYZ_FLOAT}"));
    for _ in 0..3 {
        p.vs("float", &[1.0, 2.0, 3.0]).nl();
    }
    v.push(bad(
        "ply_count_lies.ply",
        p.bytes(),
        Want::Count {
            declared: 5,
            found: 3,
        },
        Location::Line(10),
    ));

    // 4. Huge count in binary: no huge allocation, a count mismatch.
    let mut p = Ply::new(
        Enc::Be,
        "element vertex 1000000000\nproperty double x\nproperty double y\nproperty double z\n",
    );
    p.vs("double", &[1.0, 2.0, 3.0]);
    let at = Location::Byte(p.header_len() + 24);
    v.push(bad(
        "ply_huge_count.ply",
        p.bytes(),
        Want::Count {
            declared: 1_000_000_000,
            found: 1,
        },
        at,
    ));

    // 5. Missing end_header.
    v.push(bad(
        "ply_no_end_header.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
        Want::Header,
        Location::Line(4),
    ));
    // 6. Bad format line.
    v.push(bad(
        "ply_bad_format.ply",
        "ply\nformat binary_middle_endian 1.0\nelement vertex 0\nend_header\n",
        Want::Header,
        Location::Line(2),
    ));
    // 7. Unknown scalar type.
    v.push(bad(
        "ply_float128.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n1\n",
        Want::Header,
        Location::Line(4),
    ));
    // 8. List count of type float.
    v.push(bad(
        "ply_list_count_float.ply",
        format!("ply\nformat ascii 1.0\nelement vertex 3\n{XYZ_FLOAT}element face 1\nproperty list float int vertex_indices\nend_header\n"),
        Want::Header,
        Location::Line(8),
    ));
    // 9. Face index out of range (binary, second face).
    let mut p = tri_le(2);
    p.v("uchar", 3.0).vs("int", &[0.0, 1.0, 2.0]);
    p.v("uchar", 3.0).vs("int", &[0.0, 7.0, 2.0]);
    v.push(bad(
        "ply_index_range.ply",
        p.bytes(),
        Want::Index {
            index: 7,
            vertices: 3,
        },
        el("face", 1),
    ));
    // 10. Negative index (ascii).
    let p = square(Enc::Ascii, &[&[0.0, -1.0, 2.0]]);
    v.push(bad(
        "ply_negative_index.ply",
        p.bytes(),
        Want::Index {
            index: -1,
            vertices: 4,
        },
        el("face", 0),
    ));
    // 11. NaN ascii coordinate on the third vertex line.
    let mut b = Ply::new(Enc::Ascii, &format!("element vertex 3\n{XYZ_FLOAT}")).bytes();
    b.extend_from_slice(b"0 0 0\n1 1 1\n2 nan 2\n");
    v.push(bad(
        "ply_nan_ascii.ply",
        b,
        Want::NonFinite,
        Location::Line(10),
    ));
    // 12. Infinity in binary, vertex 2.
    let mut p = Ply::new(Enc::Le, &format!("element vertex 3\n{XYZ_FLOAT}"));
    p.vs("float", &[0.0; 6])
        .vs("float", &[1.0, f64::INFINITY, 0.0]);
    v.push(bad(
        "ply_inf_binary.ply",
        p.bytes(),
        Want::NonFinite,
        el("vertex", 2),
    ));
    // 13. Empty file.
    v.push(bad("empty.ply", Vec::new(), Want::Empty, Location::File));
    // 14. Zero vertices.
    v.push(bad(
        "ply_zero_vertices.ply",
        format!("ply\nformat binary_little_endian 1.0\nelement vertex 0\n{XYZ_FLOAT}end_header\n"),
        Want::Empty,
        Location::File,
    ));
    // 15. Garbage bytes.
    let mut r = Rng(99);
    let garbage: Vec<u8> = (0..1000).map(|_| r.next() as u8).collect();
    v.push(bad("garbage.bin", garbage, Want::Unknown, Location::File));
    // 16. STL size mismatch: 10 triangles declared, 3 present.
    let mut b = stl_binary(b"binary", &TET[..3]);
    b[80..84].copy_from_slice(&10u32.to_le_bytes());
    v.push(bad(
        "stl_short.stl",
        b,
        Want::Count {
            declared: 10,
            found: 3,
        },
        Location::Byte(84 + 150),
    ));
    // 17. STL ascii missing endloop.
    v.push(bad(
        "stl_no_endloop.stl",
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendfacet\nendsolid s\n",
        Want::Syntax,
        Location::Line(7),
    ));
    // 18. OBJ face referencing a missing vertex.
    v.push(bad(
        "obj_missing_vertex.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n",
        Want::Index {
            index: 4,
            vertices: 3,
        },
        Location::Line(5),
    ));
    // 19. OBJ bad float.
    v.push(bad(
        "obj_bad_float.obj",
        "v 0 0 0\nv 1 0.0.1 0\n",
        Want::Value,
        Location::Line(2),
    ));
    // 20. PLY face with 2 indices.
    let p = square(Enc::Le, &[&[0.0, 1.0, 2.0], &[0.0, 1.0]]);
    v.push(bad(
        "ply_two_index_face.ply",
        p.bytes(),
        Want::TooFew(2),
        el("face", 1),
    ));
    // 21. PLY magic missing (by extension).
    v.push(bad(
        "plx.ply",
        "plx\nformat ascii 1.0\n",
        Want::Header,
        Location::Line(1),
    ));
    // 22. Property before element.
    v.push(bad(
        "ply_prop_first.ply",
        "ply\nformat ascii 1.0\nproperty float x\nend_header\n",
        Want::Header,
        Location::Line(3),
    ));
    // 23. Vertex without z.
    v.push(bad(
        "ply_no_z.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
        Want::Header,
        Location::Line(3),
    ));
    // 24. Negative list length in binary.
    let mut p = Ply::new(
        Enc::Le,
        &format!(
            "element vertex 3\n{XYZ_FLOAT}element face 1\nproperty list int int vertex_indices\n"
        ),
    );
    p.vs("float", &[0.0; 9]).v("int", -5.0).vs("int", &[0.0; 4]);
    let at = Location::Byte(p.header_len() + 36);
    v.push(bad("ply_negative_list.ply", p.bytes(), Want::Value, at));
    // 25. Ascii PLY bad number.
    let mut b = Ply::new(Enc::Ascii, &format!("element vertex 2\n{XYZ_FLOAT}")).bytes();
    b.extend_from_slice(b"0 0 0\n1 1.0.0 1\n");
    v.push(bad("ply_bad_number.ply", b, Want::Value, Location::Line(9)));
    // 26. OBJ index 0.
    v.push(bad(
        "obj_zero_index.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
        Want::Index {
            index: 0,
            vertices: 3,
        },
        Location::Line(4),
    ));
    // 27. OBJ negative index reaching before the first vertex.
    v.push(bad(
        "obj_negative_far.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n",
        Want::Index {
            index: -4,
            vertices: 3,
        },
        Location::Line(4),
    ));
    // 28. OBJ face with two corners.
    v.push(bad(
        "obj_two_corners.obj",
        "v 0 0 0\nv 1 0 0\n\nf 1 2\n",
        Want::TooFew(2),
        Location::Line(4),
    ));
    // 29. OBJ non-finite coordinate.
    v.push(bad(
        "obj_inf.obj",
        "v 0 0 0\nv 1 inf 0\n",
        Want::NonFinite,
        Location::Line(2),
    ));
    // 30. STL binary NaN in facet 1.
    let mut tris = TET;
    tris[1][2][0] = f32::NAN;
    v.push(bad(
        "stl_nan.stl",
        stl_binary(b"b", &tris),
        Want::NonFinite,
        el("facet", 1),
    ));
    // 31. STL ascii bad number.
    v.push(bad(
        "stl_bad_number.stl",
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 x 0\n",
        Want::Value,
        Location::Line(5),
    ));
    // 32. STL ascii ending inside a facet.
    v.push(bad(
        "stl_cut.stl",
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n",
        Want::Truncated,
        Location::Line(4),
    ));
    // 33. STL shorter than its header.
    v.push(bad(
        "stl_tiny.stl",
        vec![1u8; 40],
        Want::Truncated,
        Location::Byte(40),
    ));
    // 34. OBJ with no vertices.
    v.push(bad(
        "obj_empty.obj",
        "# nothing here\ng group\n",
        Want::Empty,
        Location::File,
    ));
    // 35. GLB whose header claims more bytes than the file has.
    v.push(bad(
        "scan.glb",
        b"glTF\x02\0\0\0\x10\0\0\0".to_vec(),
        Want::Truncated,
        Location::Byte(8),
    ));
    // 35b. glTF that needs a decompressor sherd does not have.
    v.push(bad(
        "draco.gltf",
        br#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_draco_mesh_compression"]}"#
            .to_vec(),
        Want::Unsupported,
        Location::File,
    ));
    // 36. Element count not a number.
    v.push(bad(
        "ply_count_nan.ply",
        "ply\nformat ascii 1.0\nelement vertex many\nend_header\n",
        Want::Header,
        Location::Line(3),
    ));
    // 37. vertex_indices not a list.
    v.push(bad(
        "ply_indices_scalar.ply",
        format!("ply\nformat ascii 1.0\nelement vertex 1\n{XYZ_FLOAT}element face 1\nproperty int vertex_indices\nend_header\n"),
        Want::Header,
        Location::Line(8),
    ));
    // 38. No format line.
    v.push(bad(
        "ply_no_format.ply",
        format!("ply\nelement vertex 1\n{XYZ_FLOAT}end_header\n"),
        Want::Header,
        Location::Line(6),
    ));
    // 39. OBJ `v` with two coordinates.
    v.push(bad(
        "obj_v2.obj",
        "v 1 2\n",
        Want::Syntax,
        Location::Line(1),
    ));
    // 40. An unknown list property whose count runs past the end of the data.
    let mut p = Ply::new(
        Enc::Le,
        &format!("element vertex 1\n{XYZ_FLOAT}property list uchar double samples\n"),
    );
    p.vs("float", &[0.0; 3])
        .v("uchar", 200.0)
        .vs("double", &[1.0; 3]);
    let at = Location::Byte(p.header_len() + 13);
    v.push(bad("ply_list_past_end.ply", p.bytes(), Want::Truncated, at));
    // 41. Face index out of range in a face element that comes before the vertices.
    let mut p = Ply::new(
        Enc::Le,
        &format!("element face 1\n{FACE_UCHAR_INT}element vertex 3\n{XYZ_FLOAT}"),
    );
    p.v("uchar", 3.0)
        .vs("int", &[0.0, 1.0, 3.0])
        .vs("float", &[0.0; 9]);
    v.push(bad(
        "ply_faces_first.ply",
        p.bytes(),
        Want::Index {
            index: 3,
            vertices: 3,
        },
        el("face", 0),
    ));
    // 42. Ascii tristrip with an index below -1.
    let mut b = Ply::new(
        Enc::Ascii,
        &format!("element vertex 3\n{XYZ_FLOAT}element tristrips 1\nproperty list int int vertex_indices\n"),
    )
    .bytes();
    b.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0\n4 0 1 2 -2\n");
    v.push(bad(
        "ply_strip_index.ply",
        b,
        Want::Index {
            index: -2,
            vertices: 3,
        },
        el("tristrips", 0),
    ));
    // 43. Unknown header keyword (binary garbage after the magic).
    v.push(bad(
        "ply_garbage_header.ply",
        b"ply\nformat binary_little_endian 1.0\n\x01\x02\xff\xfe\nend_header\n".to_vec(),
        Want::Header,
        Location::Line(3),
    ));
    v
}

#[test]
fn malformed_files_give_their_specific_error() {
    let corpus = malformed_corpus();
    assert!(corpus.len() >= 25);
    let d = tmp();
    let mut names = std::collections::HashSet::new();
    for case in &corpus {
        assert!(names.insert(case.name), "duplicate case {}", case.name);
        let path = write_file(d.path(), case.name, &case.bytes);
        let e = match io::load(&path, &LoadOptions::default()) {
            Ok(s) => panic!(
                "{}: loaded {} vertices, {} triangles, warnings {:?}",
                case.name,
                s.mesh.positions.len(),
                s.mesh.triangles.len(),
                s.warnings
            ),
            Err(e) => e,
        };
        assert!(
            matches_want(&e.kind, &case.want),
            "{}: want {:?}, got {:?} ({e})",
            case.name,
            case.want,
            e.kind
        );
        assert_eq!(e.at, case.at, "{}: {e}", case.name);
        let msg = e.to_string();
        assert!(
            msg.contains(case.name),
            "{}: message does not name the file: {msg}",
            case.name
        );
        assert_eq!(e.path, path);
    }
}

#[test]
fn missing_file_is_an_io_error() {
    let d = tmp();
    let p = d.path().join("nope.ply");
    let e = io::load(&p, &LoadOptions::default()).expect_err("missing");
    assert!(matches!(e.kind, LoadErrorKind::Io(_)));
    assert!(e.to_string().contains("nope.ply"));
}

// ------------------------------------------------------------------------------------------
// Round trips and robustness

fn random_mesh(r: &mut Rng, n: usize, faces: usize, attrs: bool) -> Mesh {
    let positions: Vec<DVec3> = (0..n)
        .map(|_| dv(r.f64() * 2e3 - 1e3, r.f64() * 1e-3, (r.f64() - 0.5) * 1e9))
        .collect();
    let triangles = (0..faces)
        .map(|_| {
            let a = r.below(n as u64) as u32;
            let b = (a + 1 + r.below(n as u64 - 1) as u32) % n as u32;
            let mut c = r.below(n as u64) as u32;
            while c == a || c == b {
                c = (c + 1) % n as u32;
            }
            [a, b, c]
        })
        .collect();
    Mesh {
        positions,
        triangles,
        normals: attrs.then(|| {
            (0..n)
                .map(|_| Vec3::new(r.f64() as f32, -(r.f64() as f32), 1e-7).normalize())
                .collect()
        }),
        colors: attrs.then(|| (0..n).map(|_| (r.next() as u32).to_le_bytes()).collect()),
        uvs: None,
    }
}

#[test]
fn ply_writers_round_trip() {
    let mut r = Rng(2024);
    for round in 0..24 {
        let attrs = round % 2 == 0;
        let n = 3 + r.below(300) as usize;
        let faces = r.below(600) as usize;
        let m = random_mesh(&mut r, n, faces, attrs);
        for enc in [
            sherd::mesh::io::ply::Encoding::BinaryLe,
            sherd::mesh::io::ply::Encoding::BinaryBe,
            sherd::mesh::io::ply::Encoding::Ascii,
        ] {
            let mut buf = Vec::new();
            if enc == sherd::mesh::io::ply::Encoding::BinaryLe {
                io::ply::write_binary(&mut buf, &m, &["round\ntrip"], &[]).expect("write");
            } else {
                io::ply::write(&mut buf, &m, enc, &["round trip"], &[]).expect("write");
            }
            let s = ok("rt.ply", &buf);
            assert_eq!(s.mesh.positions, m.positions, "{enc:?}");
            assert_eq!(s.mesh.triangles, m.triangles, "{enc:?}");
            assert_eq!(s.mesh.normals, m.normals, "{enc:?}");
            assert_eq!(s.mesh.colors, m.colors, "{enc:?}");
        }
    }
}

#[test]
fn ply_extra_properties_are_skipped_on_read() {
    let mut r = Rng(5);
    let m = random_mesh(&mut r, 40, 60, true);
    let q: Vec<f32> = (0..40).map(|i| i as f32).collect();
    let extra = [io::ply::VertexProperty {
        name: "quality",
        values: &q,
    }];
    let mut buf = Vec::new();
    io::ply::write_binary(&mut buf, &m, &[], &extra).expect("write");
    let s = ok("q.ply", &buf);
    assert_eq!(s.mesh.positions, m.positions);
    assert_eq!(s.mesh.colors, m.colors);
    assert!(s.warnings.iter().any(|w| w.contains("quality")));
}

#[test]
fn obj_and_stl_writers_round_trip() {
    let mut r = Rng(77);
    for round in 0..10 {
        let n = 3 + r.below(200) as usize;
        let faces = 1 + r.below(300) as usize;
        let mut m = random_mesh(&mut r, n, faces, false);
        if round % 2 == 0 {
            m.uvs = Some((0..n).map(|i| Vec2::new(i as f32 * 0.01, 0.5)).collect());
            m.normals = Some(
                (0..n)
                    .map(|i| Vec3::new(1.0, i as f32, -0.25).normalize())
                    .collect(),
            );
        }
        let mut buf = Vec::new();
        io::obj::write(&mut buf, &m, &["round trip"]).expect("write");
        let s = ok("rt.obj", &buf);
        assert_eq!(s.mesh.positions, m.positions);
        assert_eq!(s.mesh.triangles, m.triangles);
        assert_eq!(s.mesh.uvs, m.uvs);
        assert_eq!(s.mesh.normals, m.normals);

        // STL keeps f32 corners; compare triangle by triangle.
        for ascii in [false, true] {
            let mut buf = Vec::new();
            if ascii {
                io::stl::write_ascii(&mut buf, &m, "rt").expect("write");
            } else {
                io::stl::write_binary(&mut buf, &m, "rt").expect("write");
            }
            let s = ok("rt.stl", &buf);
            assert_eq!(
                s.format,
                if ascii {
                    Format::StlAscii
                } else {
                    Format::StlBinary
                }
            );
            assert_eq!(s.mesh.triangles.len(), m.triangles.len());
            for (a, b) in s.mesh.triangles.iter().zip(&m.triangles) {
                for k in 0..3 {
                    let got = s.mesh.positions[a[k] as usize];
                    let want = m.positions[b[k] as usize].as_vec3().as_dvec3();
                    assert_eq!(got, want);
                }
            }
            let used: std::collections::HashSet<_> = m
                .triangles
                .iter()
                .flatten()
                .map(|&i| {
                    m.positions[i as usize]
                        .as_vec3()
                        .to_array()
                        .map(f32::to_bits)
                })
                .collect();
            assert_eq!(s.mesh.positions.len(), used.len());
        }
    }
}

/// Valid files of every format, as seeds for mutation.
fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let mut r = Rng(11);
    let m = random_mesh(&mut r, 12, 20, true);
    let mut out = Vec::new();
    for (name, enc) in [
        ("s.ply", io::ply::Encoding::Ascii),
        ("s.ply", io::ply::Encoding::BinaryLe),
        ("s.ply", io::ply::Encoding::BinaryBe),
    ] {
        let mut b = Vec::new();
        io::ply::write(&mut b, &m, enc, &[], &[]).expect("write");
        out.push((name, b));
    }
    let mut b = Vec::new();
    io::obj::write(&mut b, &m, &[]).expect("write");
    out.push(("s.obj", b));
    let mut b = Vec::new();
    io::stl::write_ascii(&mut b, &m, "s").expect("write");
    out.push(("s.stl", b));
    let mut b = Vec::new();
    io::stl::write_binary(&mut b, &m, "solid s").expect("write");
    out.push(("s.stl", b));
    let strip = Ply::new(
        Enc::Le,
        &format!(
            "element vertex 3\n{XYZ_FLOAT}element tristrips 1\nproperty list uchar int vertex_indices\n"
        ),
    );
    let mut sb = strip.bytes();
    for x in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        sb.extend_from_slice(&x.to_le_bytes());
    }
    sb.push(4);
    for i in [0i32, 1, 2, -1] {
        sb.extend_from_slice(&i.to_le_bytes());
    }
    out.push(("strip.ply", sb));
    out
}

#[test]
fn mutated_files_never_panic() {
    let mut r = Rng(4242);
    let mut loaded = 0;
    let mut failed = 0;
    for (name, seed) in seeds() {
        for _ in 0..400 {
            let mut b = seed.clone();
            match r.below(5) {
                0 => {
                    let cut = r.below(b.len() as u64 + 1) as usize;
                    b.truncate(cut);
                }
                1 => {
                    for _ in 0..1 + r.below(8) {
                        let i = r.below(b.len() as u64) as usize;
                        b[i] = r.next() as u8;
                    }
                }
                2 => {
                    let i = r.below(b.len() as u64) as usize;
                    let junk: Vec<u8> = (0..r.below(16)).map(|_| r.next() as u8).collect();
                    b.splice(i..i, junk);
                }
                3 => {
                    // Digits changed: counts and indices that lie.
                    for _ in 0..3 {
                        let i = r.below(b.len() as u64) as usize;
                        if b[i].is_ascii_digit() {
                            b[i] = b'0' + r.below(10) as u8;
                        }
                    }
                }
                _ => {
                    let i = r.below(b.len() as u64) as usize;
                    let j = (i + r.below(64) as usize).min(b.len());
                    b.drain(i..j);
                }
            }
            let result = std::panic::catch_unwind(|| parse(name, &b));
            match result {
                Ok(Ok(s)) => {
                    loaded += 1;
                    let n = s.mesh.positions.len() as u32;
                    assert!(s.mesh.triangles.iter().flatten().all(|&i| i < n));
                    assert!(s.mesh.positions.iter().all(|p| p.is_finite()));
                    let _ = MeshStats::compute(&s.mesh);
                }
                Ok(Err(e)) => {
                    failed += 1;
                    assert!(e.to_string().contains(name));
                }
                Err(_) => panic!(
                    "{name}: panicked on a mutated file: {:?}",
                    String::from_utf8_lossy(&b)
                ),
            }
        }
    }
    // Both outcomes occur: the mutations are neither all harmless nor all fatal.
    assert!(
        loaded > 100 && failed > 100,
        "loaded {loaded}, failed {failed}"
    );
}

// ------------------------------------------------------------------------------------------
// Real scans

fn load_shared(dir: &Path, rel: &str) -> Scan {
    let p = dir.join(rel);
    io::load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

#[test]
fn real_obj_scans_have_their_counts() {
    let Some(dir) = shared_data() else { return };
    // (file, v records, f records, unit guess)
    let cases = [
        ("vessels_gso/red_bowl.obj", 7017, 14030, Units::M),
        ("vessels_gso/plate.obj", 1734, 3464, Units::M),
        (
            "vessels_gso/glazed_rim_porcelain_ramekin.obj",
            8307,
            16274,
            Units::M,
        ),
        (
            "artefacts/odedstein/demosthenes-low-res.obj",
            8394,
            16719,
            Units::Cm,
        ),
        (
            "artefacts/odedstein/nefertiti-lowres.obj",
            35002,
            70000,
            Units::Mm,
        ),
        (
            "artefacts/odedstein/skull_low_resolution.obj",
            5154,
            10312,
            Units::Mm,
        ),
    ];
    for (rel, v, f, units) in cases {
        let s = load_shared(&dir, rel);
        assert_eq!(s.format, Format::Obj, "{rel}");
        assert_eq!(s.mesh.positions.len(), v, "{rel}");
        // All faces in these files are triangles.
        assert_eq!(s.mesh.triangles.len(), f, "{rel}");
        assert_eq!((s.units, s.units_guessed), (units, true), "{rel}");
        let bytes = std::fs::read(dir.join(rel)).expect("read");
        assert_eq!(s.file_bytes, bytes.len() as u64);
        assert_eq!(s.sha256, io::sha256_hex(&bytes));
        assert_eq!(s.sha256.len(), 64);
    }
}

#[test]
fn real_gso_vessels() {
    let Some(dir) = shared_data() else { return };
    let bowl = load_shared(&dir, "vessels_gso/red_bowl.obj");
    // The first `v` record, in metres, now in millimetres.
    assert!((bowl.mesh.positions[0] - dv(-40.169, -3.171, 1.763)).length() < 1e-9);
    assert!(
        bowl.warnings
            .iter()
            .any(|w| w.contains("`model.mtl`") && w.contains("not found"))
    );
    let (lo, hi) = bowl.mesh.bbox().expect("bbox");
    let size = hi - lo;
    assert!(
        size.max_element() > 50.0 && size.max_element() < 300.0,
        "{size}"
    );
    let st = MeshStats::compute(&bowl.mesh);
    assert!(st.watertight);
    assert_eq!(st.components, 1);

    let plate = load_shared(&dir, "vessels_gso/plate.obj");
    assert!(
        plate
            .warnings
            .iter()
            .any(|w| w.contains("material library `model.mtl` (line 10) not found"))
    );
    let st = MeshStats::compute(&plate.mesh);
    // The plate's faces form a single closed piece (edge- and vertex-connected alike),
    // with two zero-area faces.
    assert_eq!(st.components, 1);
    assert!(st.watertight);
    assert_eq!(st.degenerate_faces, 2);
    assert_eq!(st.boundary_loops, 0);

    let ramekin = load_shared(&dir, "vessels_gso/glazed_rim_porcelain_ramekin.obj");
    // Its MTL and texture exist: no material warning; one vt per v, kept.
    assert!(
        !ramekin
            .warnings
            .iter()
            .any(|w| w.contains("material") || w.contains("texture")),
        "{:?}",
        ramekin.warnings
    );
    assert_eq!(ramekin.mesh.uvs.as_ref().map(Vec::len), Some(8307));
    let st = MeshStats::compute(&ramekin.mesh);
    assert_eq!(
        (st.components, st.boundary_loops, st.watertight),
        (2, 2, false)
    );
}

#[test]
fn real_point_clouds() {
    let Some(dir) = shared_data() else { return };
    for rel in [
        "sherds_pointclouds_aafr/Pot_obj1.ply",
        "sherds_pointclouds_aafr/Pot_obj2.ply",
    ] {
        let s = load_shared(&dir, rel);
        assert_eq!(s.format, Format::PlyBinaryLe);
        assert!(s.is_point_cloud());
        assert_eq!(s.mesh.positions.len(), 50_000);
        assert!(s.mesh.triangles.is_empty());
        let normals = s.mesh.normals.as_ref().expect("normals");
        assert_eq!(normals.len(), 50_000);
        // The file's normals have lengths 0.87..1.0; the loader makes them unit and says so.
        assert!(normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("normals were not of unit length"))
        );
        assert!(
            s.warnings
                .contains(&"point cloud: 50000 points, no faces".to_string())
        );
        // Six doubles per point fill the file after its short header, nothing left over.
        assert!(s.file_bytes > 50_000 * 48 && s.file_bytes - 50_000 * 48 < 1024);
        assert!(!s.warnings.iter().any(|w| w.contains("bytes after")));
        let st = MeshStats::compute(&s.mesh);
        assert_eq!(st.components, 0);
    }
}

#[test]
fn real_unsupported_files_are_named() {
    let Some(dir) = shared_data() else { return };
    let glb = dir.join("artefacts/smithsonian_USNM1145291");
    let Ok(entries) = std::fs::read_dir(&glb) else {
        panic!("{} missing", glb.display())
    };
    let mut seen = 0;
    for e in entries.flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "glb") {
            let err = io::load(&p, &LoadOptions::default()).expect_err("glb");
            assert!(matches!(err.kind, LoadErrorKind::Unsupported(_)), "{err}");
            seen += 1;
        }
    }
    assert!(seen > 0);
}
