//! The glTF reader on real scans in `../shared/data` (a Blender export with an external
//! buffer, a Draco-compressed Smithsonian GLB) and on files written to a temporary folder
//! (external buffers resolved beside the `.gltf`).

mod common;
use common::shared_data;

use std::path::{Path, PathBuf};

use glam::DVec3;
use sherd::mesh::Units;
use sherd::mesh::io::{self, Format, LoadErrorKind, LoadOptions, Location};

fn mask_path(dir: &Path) -> PathBuf {
    dir.join("artefacts/mask_bali_glTF/mask-gltf-2.0_separated-valid.gltf")
}

fn json_of(path: &Path) -> serde_json::Value {
    let text = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A GLB holding `json` and `bin`.
fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

#[test]
fn real_mask_gltf_with_external_buffer() {
    let Some(dir) = shared_data() else { return };
    let path = mask_path(&dir);
    let doc = json_of(&path);
    let prim = &doc["meshes"][0]["primitives"][0];
    let pos_acc = &doc["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize];
    let idx_acc = &doc["accessors"][prim["indices"].as_u64().unwrap() as usize];
    let vertices = pos_acc["count"].as_u64().unwrap() as usize;
    let indices = idx_acc["count"].as_u64().unwrap() as usize;

    let scan = io::load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scan.format, Format::Gltf);
    // glTF is metres by specification: not guessed.
    assert_eq!(scan.units, Units::M);
    assert!(!scan.units_guessed);
    let mesh = &scan.mesh;
    assert_eq!(mesh.positions.len(), vertices);
    assert_eq!(mesh.triangles.len(), indices / 3);
    assert!(!scan.is_point_cloud());
    assert!(mesh.normals.as_ref().is_some_and(|n| n.len() == vertices));
    assert!(mesh.uvs.as_ref().is_some_and(|u| u.len() == vertices));
    assert!(mesh.colors.is_none());

    // The single node has no transform: the bounding box is the accessor's min and max, in
    // millimetres.
    let (lo, hi) = mesh.bbox().unwrap();
    let arr = |v: &serde_json::Value| {
        DVec3::new(
            v[0].as_f64().unwrap(),
            v[1].as_f64().unwrap(),
            v[2].as_f64().unwrap(),
        ) * 1000.0
    };
    let size = hi - lo;
    eprintln!(
        "mask bbox (mm): min {lo:.2}, max {hi:.2}, size {size:.1}; {} vertices, {} triangles; \
         warnings {:?}",
        mesh.positions.len(),
        mesh.triangles.len(),
        scan.warnings
    );
    assert!((lo - arr(&pos_acc["min"])).abs().max_element() < 1e-3);
    assert!((hi - arr(&pos_acc["max"])).abs().max_element() < 1e-3);
    // A face mask: some 15 to 35 cm high and wide, 5 to 25 cm deep.
    let mut dims = size.to_array();
    dims.sort_by(f64::total_cmp);
    assert!(dims[2] > 150.0 && dims[2] < 350.0, "{size}");
    assert!(dims[0] > 50.0 && dims[0] < 250.0, "{size}");
    // Every index is in range and every normal of unit length.
    assert!(
        mesh.triangles
            .iter()
            .flatten()
            .all(|&i| (i as usize) < vertices)
    );
    let normals = mesh.normals.as_ref().unwrap();
    assert!(normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-4));

    // A unit given by the user wins.
    let cm = io::load(
        &path,
        &LoadOptions {
            units: Some(Units::Cm),
        },
    )
    .unwrap();
    assert_eq!(cm.units, Units::Cm);
    assert!((cm.mesh.bbox().unwrap().1 - hi / 100.0).abs().max_element() < 1e-9);

    // The same bytes without the folder: the external buffer is named in the error.
    let bytes = std::fs::read(&path).unwrap();
    let e = io::load_bytes(&path, &bytes, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Unsupported(_)), "{e}");
    assert!(
        e.to_string()
            .contains("`mask-gltf-2.0_separated-valid.bin`"),
        "{e}"
    );
    assert_eq!(
        e.at,
        Location::Element {
            element: "buffer".into(),
            index: 0
        }
    );

    // The same document packed as a GLB reads to the same mesh from bytes alone.
    let bin = std::fs::read(path.with_extension("bin")).unwrap();
    let mut packed = doc.clone();
    packed["buffers"][0].as_object_mut().unwrap().remove("uri");
    let glb_bytes = glb(&packed, &bin);
    let g = io::load_bytes(Path::new("mask.glb"), &glb_bytes, &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.format, Format::Glb);
    assert_eq!(g.mesh, scan.mesh);
}

#[test]
fn real_draco_glb_is_refused_with_advice() {
    let Some(dir) = shared_data() else { return };
    let folder = dir.join("artefacts/smithsonian_USNM1145291");
    let entries = std::fs::read_dir(&folder)
        .unwrap_or_else(|e| panic!("{}: {e}", folder.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "glb"))
        .collect::<Vec<_>>();
    assert!(!entries.is_empty(), "no .glb in {}", folder.display());
    for p in entries {
        let e = io::load(&p, &LoadOptions::default()).expect_err("Draco GLB");
        let msg = e.to_string();
        eprintln!("{msg}");
        assert!(matches!(e.kind, LoadErrorKind::Unsupported(_)), "{msg}");
        assert!(msg.contains("Draco") && msg.contains("KHR_draco_mesh_compression"));
        assert!(
            msg.contains("gltf-transform") && msg.contains("PLY"),
            "{msg}"
        );
        assert!(msg.contains(&*p.to_string_lossy()), "names the file: {msg}");
    }
}

/// A two-triangle square in metres, with its buffer in `bin_name` beside the `.gltf`.
fn write_square(dir: &Path, bin_name: &str, uri: &str) -> PathBuf {
    let pos: [f32; 12] = [0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.1, 0.1, 0.0, 0.0, 0.1, 0.0];
    let idx: [u16; 6] = [0, 1, 2, 0, 2, 3];
    let mut bin: Vec<u8> = pos.iter().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join(bin_name), &bin).unwrap();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [0.0, 0.0, 0.5]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12}
        ],
        "buffers": [{"byteLength": bin.len(), "uri": uri}]
    });
    let path = dir.join("square.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    path
}

#[test]
fn external_buffer_beside_the_gltf() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("data")).unwrap();
    let path = write_square(tmp.path(), "data/sq uare.bin", "data/sq%20uare.bin");
    let scan = io::load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scan.units, Units::M);
    assert_eq!(scan.mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    let (lo, hi) = scan.mesh.bbox().unwrap();
    assert!((lo - DVec3::new(0.0, 0.0, 500.0)).length() < 1e-4, "{lo}");
    assert!(
        (hi - DVec3::new(100.0, 100.0, 500.0)).length() < 1e-4,
        "{hi}"
    );
    assert_eq!(
        io::gltf::companions(&std::fs::read(&path).unwrap()),
        vec![PathBuf::from("data/sq uare.bin")]
    );

    // A missing buffer file names the file.
    std::fs::remove_file(tmp.path().join("data/sq uare.bin")).unwrap();
    let e = io::load(&path, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Io(_)), "{e}");
    assert!(e.to_string().contains("sq uare.bin"), "{e}");

    // A buffer file shorter than its byteLength.
    let path = write_square(tmp.path(), "short.bin", "short.bin");
    let full = std::fs::read(tmp.path().join("short.bin")).unwrap();
    std::fs::write(tmp.path().join("short.bin"), &full[..50]).unwrap();
    let e = io::load(&path, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Truncated(_)), "{e}");
    assert!(e.to_string().contains("short.bin"), "{e}");
}

#[test]
fn detection_by_content_and_extension() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write_square(tmp.path(), "sq.bin", "sq.bin");
    // Content wins: the same JSON under another name is still glTF.
    let other = tmp.path().join("square.json");
    std::fs::copy(&path, &other).unwrap();
    let scan = io::load(&other, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scan.format, Format::Gltf);
    // A document with no meshes holds no geometry.
    let e = io::load_bytes(
        Path::new("empty.gltf"),
        br#"{"asset": {"version": "2.0"}}"#,
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Empty(_)), "{e}");
    // A GLB cut short.
    let e = io::load_bytes(
        Path::new("x.glb"),
        b"glTF\x02\0\0\0\x10\0\0\0",
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Truncated(_)), "{e}");
    assert_eq!(e.at, Location::Byte(8));
}

#[test]
fn glb_in_metres_and_a_warning_when_it_looks_like_millimetres() {
    let square = |size: f32| {
        let pos: [f32; 12] = [
            0.0, 0.0, 0.0, size, 0.0, 0.0, size, size, 0.0, 0.0, size, 0.0,
        ];
        let mut bin: Vec<u8> = pos.iter().flat_map(|f| f.to_le_bytes()).collect();
        bin.extend([0u8, 1, 2, 0, 2, 3]);
        let doc = serde_json::json!({
            "asset": {"version": "2.0"},
            "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                {"bufferView": 1, "componentType": 5121, "count": 6, "type": "SCALAR"}
            ],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 48},
                {"buffer": 0, "byteOffset": 48, "byteLength": 6}
            ],
            "buffers": [{"byteLength": bin.len()}]
        });
        glb(&doc, &bin)
    };
    let opts = LoadOptions::default();
    let small = io::load_bytes(Path::new("sherd.glb"), &square(0.08), &opts).unwrap();
    assert_eq!((small.units, small.units_guessed), (Units::M, false));
    assert!((small.mesh.bbox().unwrap().1.x - 80.0).abs() < 1e-4);
    assert!(small.warnings.is_empty(), "{:?}", small.warnings);
    // Written in millimetres against the specification: still metres, with a warning.
    let big = io::load_bytes(Path::new("sherd.glb"), &square(150.0), &opts).unwrap();
    assert_eq!(big.units, Units::M);
    assert!((big.mesh.bbox().unwrap().1.x - 150_000.0).abs() < 1e-3);
    assert!(
        big.warnings
            .iter()
            .any(|w| w.contains("150.0 m") && w.contains("mm")),
        "{:?}",
        big.warnings
    );
    let mm = LoadOptions {
        units: Some(Units::Mm),
    };
    let given = io::load_bytes(Path::new("sherd.glb"), &square(150.0), &mm).unwrap();
    assert!((given.mesh.bbox().unwrap().1.x - 150.0).abs() < 1e-4);
    assert!(given.warnings.is_empty(), "{:?}", given.warnings);
}
