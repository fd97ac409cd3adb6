//! glTF 2.0 reading: `.gltf` (JSON, buffers in external files or `data:` base64 URIs) and
//! `.glb` (the binary container: a 12-byte header, a JSON chunk and an optional BIN chunk).
//!
//! What is read:
//! - The default scene (`scene`), else scene 0, else every root node; with no nodes at all,
//!   every mesh once. Node transforms (`matrix`, or translation, rotation quaternion and scale)
//!   are composed parent to child; positions are transformed, normals with the inverse
//!   transpose. A mesh instanced by several nodes appears once per instance. Instances come
//!   in node index order, primitives in their order in the mesh.
//! - Primitives of mode 4 (triangles), 5 (strips) and 6 (fans), converted to triangles (a
//!   node transform with a negative determinant reverses the winding, as the specification
//!   says, so triangles are flipped back to counter-clockwise). Points (mode 0) are read as a
//!   point cloud only when the scene has no triangles; lines are skipped with a warning.
//! - `indices` (unsigned byte, short or int; none = sequential), `POSITION` (float, or the
//!   integer types of `KHR_mesh_quantization` when the file declares it), `NORMAL`,
//!   `TEXCOORD_0` and `COLOR_0`. An attribute is kept when every primitive read has it.
//!   Primitives sharing the same vertex accessors share their vertices.
//! - Sparse accessors and accessors without a buffer view (zeros), `byteStride`, `byteOffset`,
//!   every component type and normalisation, all checked against the buffer sizes.
//!
//! Conventions: positions are in the file's units (metres by the glTF specification; the
//! caller converts). Texture coordinates are flipped to the bottom-left origin of OBJ and PLY
//! (`v = 1 - v_gltf`). Vertex colours, which glTF stores as linear values, are converted to
//! 8-bit sRGB (alpha stays linear). The axes are kept as written (glTF is +Y up).
//!
//! Not read: Draco (`KHR_draco_mesh_compression`) and meshopt (`EXT_meshopt_compression`)
//! compressed geometry, which is an error saying how to convert the file; morph targets
//! (ignored with a warning); materials and textures. Other extensions the file *requires*
//! are an error naming them, except those that only concern appearance.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use glam::{DMat3, DMat4, DQuat, DVec3, Vec2, Vec3};
use serde::Deserialize;
use serde_json::{Map, Value};

use super::text;
use super::{Fail, Format, LoadErrorKind, Location, PResult, Parsed, fail};
use crate::mesh::Mesh;

/// The first four bytes of a GLB file.
const GLB_MAGIC: &[u8; 4] = b"glTF";
/// Chunk type of the JSON chunk (`JSON` little-endian).
const CHUNK_JSON: u32 = 0x4E4F_534A;
/// Chunk type of the binary chunk (`BIN\0` little-endian).
const CHUNK_BIN: u32 = 0x004E_4942;

const DRACO: &str = "KHR_draco_mesh_compression";
const MESHOPT: &[&str] = &["EXT_meshopt_compression", "KHR_meshopt_compression"];
const QUANTIZATION: &str = "KHR_mesh_quantization";

/// Required extensions that change only the appearance, never the geometry read here.
const APPEARANCE_ONLY: &[&str] = &[
    "KHR_texture_transform",
    "KHR_texture_basisu",
    "EXT_texture_webp",
    "EXT_texture_avif",
    "KHR_lights_punctual",
    "KHR_xmp_json_ld",
    "KHR_animation_pointer",
];

/// The most elements, in all, of accessors whose values are not in any buffer (all zeros, or
/// sparse) that one document may make read: their counts are not bounded by the file size,
/// so they are bounded here (a few bytes of JSON must not ask for gigabytes).
const MAX_UNBACKED_ELEMENTS: u64 = 1 << 24;

/// Whether `bytes` start like a GLB file.
pub(crate) fn is_glb(bytes: &[u8]) -> bool {
    bytes.starts_with(GLB_MAGIC)
}

/// Whether `bytes` look like a glTF JSON document: a JSON object with an `"asset"` key near
/// its start.
pub(crate) fn looks_like_gltf_json(bytes: &[u8]) -> bool {
    let b = text::strip_bom(bytes).trim_ascii_start();
    b.starts_with(b"{") && text::contains(&b[..b.len().min(1 << 20)], b"\"asset\"")
}

/// The files a glTF document (`.gltf` JSON or `.glb`) refers to by relative path: external
/// buffers and images, percent-decoded, in the order they appear. `data:` URIs, URIs with a
/// scheme, absolute paths and paths leaving the document's folder (`..`) are left out. Unreadable
/// documents give an empty list.
pub fn companions(bytes: &[u8]) -> Vec<PathBuf> {
    #[derive(Deserialize, Default)]
    struct Uri {
        #[serde(default)]
        uri: Option<String>,
    }
    #[derive(Deserialize, Default)]
    struct Refs {
        #[serde(default)]
        buffers: Vec<Uri>,
        #[serde(default)]
        images: Vec<Uri>,
    }
    let json = if is_glb(bytes) {
        match glb_chunks(bytes) {
            Ok((json, _, _)) => json,
            Err(_) => return Vec::new(),
        }
    } else {
        text::strip_bom(bytes)
    };
    let Ok(refs) = serde_json::from_slice::<Refs>(json) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = Vec::new();
    for uri in refs
        .buffers
        .iter()
        .chain(&refs.images)
        .filter_map(|u| u.uri.as_deref())
    {
        if uri.starts_with("data:") || has_scheme(uri) {
            continue;
        }
        let Ok(rel) = percent_decode(uri) else {
            continue;
        };
        let p = PathBuf::from(rel.replace('\\', "/"));
        let safe = !p.as_os_str().is_empty()
            && p.components()
                .all(|c| matches!(c, std::path::Component::Normal(_)));
        if safe && !out.contains(&p) {
            out.push(p);
        }
    }
    out
}

/// Parse a `.gltf` JSON document. `folder` is where external buffers are read from; `None`
/// when only the bytes are at hand (external buffers are then an error naming them).
pub(crate) fn parse_gltf(bytes: &[u8], folder: Option<&Path>) -> PResult<Parsed> {
    let root = parse_json(text::strip_bom(bytes), false)?;
    read(root, None, folder, Format::Gltf)
}

/// Parse a `.glb` binary container (see [`parse_gltf`] for `folder`).
pub(crate) fn parse_glb(bytes: &[u8], folder: Option<&Path>) -> PResult<Parsed> {
    let (json, bin, mut warnings) = glb_chunks(bytes)?;
    let root = parse_json(text::strip_bom(json), true)?;
    let mut parsed = read(root, bin, folder, Format::Glb)?;
    warnings.append(&mut parsed.warnings);
    parsed.warnings = warnings;
    Ok(parsed)
}

// ------------------------------------------------------------------------------------------
// GLB container

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(s.try_into().ok()?))
}

/// `b` without trailing NUL bytes.
fn trim_end_nul(b: &[u8]) -> &[u8] {
    let end = b.iter().rposition(|&c| c != 0).map_or(0, |i| i + 1);
    &b[..end]
}

fn glb_err(at: usize, kind: LoadErrorKind) -> Fail {
    fail(Location::Byte(at as u64), kind)
}

/// The parts of a GLB file: its JSON chunk, its BIN chunk (if any) and warnings.
type GlbParts<'a> = (&'a [u8], Option<&'a [u8]>, Vec<String>);

/// Split a GLB file into its chunks, checking every length against the file.
fn glb_chunks(bytes: &[u8]) -> PResult<GlbParts<'_>> {
    let mut warnings = Vec::new();
    if bytes.len() < 12 {
        return Err(glb_err(
            0,
            LoadErrorKind::Truncated(format!(
                "a GLB header takes 12 bytes, the file holds {}",
                bytes.len()
            )),
        ));
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(glb_err(
            4,
            LoadErrorKind::Unsupported(format!(
                "GLB container version {version}; only glTF 2.0 (version 2) is read"
            )),
        ));
    }
    let declared = u32_at(bytes, 8).unwrap_or(0) as usize;
    if declared > bytes.len() {
        return Err(glb_err(
            8,
            LoadErrorKind::Truncated(format!(
                "the GLB header declares {declared} bytes but the file holds {}",
                bytes.len()
            )),
        ));
    }
    if declared < bytes.len() {
        warnings.push(format!(
            "{} bytes after the end the GLB header declares (byte {declared}) were ignored",
            bytes.len() - declared
        ));
    }
    let data = &bytes[..declared];
    let mut pos = 12usize;
    let mut json: Option<&[u8]> = None;
    let mut bin: Option<&[u8]> = None;
    let mut chunk_no = 0u64;
    while pos < data.len() {
        let (Some(len), Some(kind)) = (u32_at(data, pos), u32_at(data, pos + 4)) else {
            return Err(glb_err(
                pos,
                LoadErrorKind::Truncated(format!(
                    "chunk {chunk_no} needs an 8-byte chunk header, {} bytes remain",
                    data.len() - pos
                )),
            ));
        };
        let start = pos + 8;
        let end = start.checked_add(len as usize).filter(|&e| e <= data.len());
        let Some(end) = end else {
            return Err(glb_err(
                pos,
                LoadErrorKind::Truncated(format!(
                    "chunk {chunk_no} declares {len} bytes but only {} remain",
                    data.len() - start
                )),
            ));
        };
        let body = &data[start..end];
        match (chunk_no, kind) {
            // Padding is spaces by the specification; some writers pad with NUL bytes.
            (0, CHUNK_JSON) => json = Some(trim_end_nul(body)),
            (0, other) => {
                return Err(glb_err(
                    pos + 4,
                    LoadErrorKind::Header(format!(
                        "the first GLB chunk must be JSON (0x4E4F534A), it is of type \
                         0x{other:08X}"
                    )),
                ));
            }
            (_, CHUNK_JSON) => {
                return Err(glb_err(
                    pos + 4,
                    LoadErrorKind::Header(format!("chunk {chunk_no} is a second JSON chunk")),
                ));
            }
            (_, CHUNK_BIN) if bin.is_none() => bin = Some(body),
            (_, other) => warnings.push(format!(
                "GLB chunk {chunk_no} of type 0x{other:08X} ({len} bytes) was skipped"
            )),
        }
        pos = end;
        chunk_no += 1;
    }
    let Some(json) = json else {
        return Err(glb_err(
            12,
            LoadErrorKind::Truncated("the GLB file has no JSON chunk".into()),
        ));
    };
    Ok((json, bin, warnings))
}

// ------------------------------------------------------------------------------------------
// The JSON document (only what is read)

#[derive(Deserialize)]
struct Probe {
    #[serde(default)]
    asset: Option<Asset>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Asset {
    #[serde(default)]
    version: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct Root {
    #[serde(default)]
    scene: Option<usize>,
    #[serde(default)]
    scenes: Vec<Scene>,
    #[serde(default)]
    nodes: Vec<Node>,
    #[serde(default)]
    meshes: Vec<MeshDef>,
    #[serde(default)]
    accessors: Vec<Accessor>,
    #[serde(default)]
    buffer_views: Vec<BufferView>,
    #[serde(default)]
    buffers: Vec<Buffer>,
    #[serde(default)]
    extensions_used: Vec<String>,
    #[serde(default)]
    extensions_required: Vec<String>,
}

#[derive(Deserialize, Default)]
struct Scene {
    #[serde(default)]
    nodes: Vec<usize>,
}

#[derive(Deserialize, Default)]
struct Node {
    #[serde(default)]
    children: Vec<usize>,
    #[serde(default)]
    mesh: Option<usize>,
    #[serde(default)]
    matrix: Option<[f64; 16]>,
    #[serde(default)]
    translation: Option<[f64; 3]>,
    #[serde(default)]
    rotation: Option<[f64; 4]>,
    #[serde(default)]
    scale: Option<[f64; 3]>,
}

#[derive(Deserialize, Default)]
struct MeshDef {
    #[serde(default)]
    primitives: Vec<Primitive>,
}

fn triangles_mode() -> u64 {
    4
}

#[derive(Deserialize)]
struct Primitive {
    attributes: BTreeMap<String, usize>,
    #[serde(default)]
    indices: Option<usize>,
    #[serde(default = "triangles_mode")]
    mode: u64,
    #[serde(default)]
    targets: Vec<Value>,
    #[serde(default)]
    extensions: Map<String, Value>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Accessor {
    #[serde(default)]
    buffer_view: Option<usize>,
    #[serde(default)]
    byte_offset: u64,
    component_type: u32,
    #[serde(default)]
    normalized: bool,
    count: u64,
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    sparse: Option<Sparse>,
}

#[derive(Deserialize)]
struct Sparse {
    count: u64,
    indices: SparseIndices,
    values: SparseValues,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct SparseIndices {
    buffer_view: usize,
    #[serde(default)]
    byte_offset: u64,
    component_type: u32,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct SparseValues {
    buffer_view: usize,
    #[serde(default)]
    byte_offset: u64,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct BufferView {
    buffer: usize,
    #[serde(default)]
    byte_offset: u64,
    byte_length: u64,
    #[serde(default)]
    byte_stride: Option<u64>,
    #[serde(default)]
    extensions: Map<String, Value>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Buffer {
    #[serde(default)]
    uri: Option<String>,
    byte_length: u64,
}

fn parse_json(json: &[u8], glb: bool) -> PResult<Root> {
    let (at, what) = if glb {
        (Location::Byte(20), "the GLB JSON chunk")
    } else {
        (Location::File, "the JSON")
    };
    let syntax = |e: serde_json::Error| {
        fail(
            at.clone(),
            LoadErrorKind::Syntax(format!("{what} is not a glTF document: {e}")),
        )
    };
    let probe: Probe = serde_json::from_slice(json).map_err(syntax)?;
    let Some(asset) = probe.asset else {
        return Err(fail(
            at,
            LoadErrorKind::Syntax(format!(
                "{what} has no `asset` object, which every glTF document has"
            )),
        ));
    };
    let version = asset.version.unwrap_or_default();
    if version.split('.').next() != Some("2") {
        return Err(fail(
            at,
            LoadErrorKind::Unsupported(format!(
                "glTF version `{version}`; only glTF 2.0 is read (convert glTF 1.0 files with \
                 a glTF 1.0 to 2.0 converter, or re-export as PLY)"
            )),
        ));
    }
    serde_json::from_slice(json).map_err(syntax)
}

// ------------------------------------------------------------------------------------------
// Errors

fn at(element: &str, index: usize) -> Location {
    Location::Element {
        element: element.to_string(),
        index: index as u64,
    }
}

fn err(element: &str, index: usize, kind: LoadErrorKind) -> Fail {
    fail(at(element, index), kind)
}

fn value(element: &str, index: usize, msg: String) -> Fail {
    err(element, index, LoadErrorKind::Value(msg))
}

fn draco_error() -> Fail {
    fail(
        Location::File,
        LoadErrorKind::Unsupported(format!(
            "the scan is Draco-compressed ({DRACO}), which sherd does not read; decompress it \
             first (e.g. `gltf-transform cp in.glb out.glb`) or re-export it as PLY"
        )),
    )
}

fn meshopt_error(name: &str) -> Fail {
    fail(
        Location::File,
        LoadErrorKind::Unsupported(format!(
            "the scan is meshopt-compressed ({name}), which sherd does not read; re-export it \
             without compression or as PLY"
        )),
    )
}

/// Check the extensions the document requires.
fn check_required(root: &Root) -> PResult<()> {
    let mut unknown = Vec::new();
    for name in &root.extensions_required {
        if name == DRACO {
            return Err(draco_error());
        }
        if let Some(m) = MESHOPT.iter().find(|m| *m == name) {
            return Err(meshopt_error(m));
        }
        let harmless = name == QUANTIZATION
            || name.starts_with("KHR_materials_")
            || APPEARANCE_ONLY.contains(&name.as_str());
        if !harmless {
            unknown.push(name.as_str());
        }
    }
    if unknown.is_empty() {
        Ok(())
    } else {
        Err(fail(
            Location::File,
            LoadErrorKind::Unsupported(format!(
                "the scan requires glTF extension{} sherd does not read: {}",
                if unknown.len() == 1 { "" } else { "s" },
                unknown.join(", ")
            )),
        ))
    }
}

// ------------------------------------------------------------------------------------------
// Base64 and URIs

/// Decode standard (or URL-safe) base64; padding is optional, ASCII whitespace is skipped.
fn base64_decode(s: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 2);
    let mut acc: u32 = 0;
    let mut bits = 0u32;
    let mut padding = 0usize;
    for (i, c) in s.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => {
                padding += 1;
                if padding > 2 {
                    return Err(format!("more than two `=` at character {i}"));
                }
                continue;
            }
            b' ' | b'\t' | b'\r' | b'\n' => continue,
            other => {
                return Err(format!(
                    "character {i} ({}) is not a base64 digit",
                    show_byte(other)
                ));
            }
        };
        if padding > 0 {
            return Err(format!("base64 digit after `=` padding at character {i}"));
        }
        acc = ((acc << 6) | u32::from(v)) & 0xFFFF;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    if bits == 6 {
        return Err("the data ends in the middle of a byte (a lone final digit)".into());
    }
    Ok(out)
}

fn show_byte(b: u8) -> String {
    if b.is_ascii_graphic() {
        format!("`{}`", char::from(b))
    } else {
        format!("byte 0x{b:02x}")
    }
}

/// Whether a URI starts with a scheme (`http:`, `file:`, ...).
fn has_scheme(uri: &str) -> bool {
    match uri.find(':') {
        Some(i) if i > 0 => {
            let scheme = &uri[..i];
            scheme.starts_with(|c: char| c.is_ascii_alphabetic())
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
        }
        _ => false,
    }
}

/// Decode `%XX` escapes of a relative URI into a UTF-8 path.
fn percent_decode(uri: &str) -> Result<String, String> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while let Some(&c) = b.get(i) {
        if c == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok());
            let Some(v) = hex else {
                return Err(format!("bad percent escape at character {i}"));
            };
            out.push(v);
            i += 3;
        } else {
            out.push(c);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "the decoded path is not UTF-8".to_string())
}

/// The bytes of a `data:` URI (base64 only).
fn data_uri(uri: &str, buffer: usize) -> PResult<Vec<u8>> {
    let rest = &uri["data:".len()..];
    let Some((header, payload)) = rest.split_once(',') else {
        return Err(value(
            "buffer",
            buffer,
            "the data URI has no `,` before its data".into(),
        ));
    };
    if !header.ends_with(";base64") {
        return Err(err(
            "buffer",
            buffer,
            LoadErrorKind::Unsupported(format!(
                "data URI `data:{header},...` is not base64; only base64 data URIs are read"
            )),
        ));
    }
    base64_decode(payload).map_err(|m| {
        value(
            "buffer",
            buffer,
            format!("the base64 data URI is malformed: {m}"),
        )
    })
}

// ------------------------------------------------------------------------------------------
// Accessors

/// A component type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Comp {
    I8,
    U8,
    I16,
    U16,
    U32,
    F32,
}

impl Comp {
    fn from_code(code: u32) -> Option<Comp> {
        Some(match code {
            5120 => Comp::I8,
            5121 => Comp::U8,
            5122 => Comp::I16,
            5123 => Comp::U16,
            5125 => Comp::U32,
            5126 => Comp::F32,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Comp::I8 | Comp::U8 => 1,
            Comp::I16 | Comp::U16 => 2,
            Comp::U32 | Comp::F32 => 4,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Comp::I8 => "byte",
            Comp::U8 => "unsigned byte",
            Comp::I16 => "short",
            Comp::U16 => "unsigned short",
            Comp::U32 => "unsigned int",
            Comp::F32 => "float",
        }
    }
}

/// One component at byte `at` of `b` (as a number; normalised integers to -1..1 or 0..1).
fn component(b: &[u8], at: usize, comp: Comp, normalized: bool) -> Option<f64> {
    fn arr<const N: usize>(b: &[u8], at: usize) -> Option<[u8; N]> {
        b.get(at..at.checked_add(N)?)?.try_into().ok()
    }
    let v = match comp {
        Comp::I8 => {
            let v = f64::from(i8::from_le_bytes(arr(b, at)?));
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        Comp::U8 => {
            let v = f64::from(u8::from_le_bytes(arr(b, at)?));
            if normalized { v / 255.0 } else { v }
        }
        Comp::I16 => {
            let v = f64::from(i16::from_le_bytes(arr(b, at)?));
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        Comp::U16 => {
            let v = f64::from(u16::from_le_bytes(arr(b, at)?));
            if normalized { v / 65535.0 } else { v }
        }
        Comp::U32 => f64::from(u32::from_le_bytes(arr(b, at)?)),
        Comp::F32 => f64::from(f32::from_le_bytes(arr(b, at)?)),
    };
    Some(v)
}

/// An unsigned integer at byte `at` of `b`.
fn uint(b: &[u8], at: usize, comp: Comp) -> Option<u32> {
    match comp {
        Comp::U8 => b.get(at).map(|&v| u32::from(v)),
        Comp::U16 => {
            let s = b.get(at..at.checked_add(2)?)?;
            Some(u32::from(u16::from_le_bytes(s.try_into().ok()?)))
        }
        Comp::U32 => u32_at(b, at),
        _ => None,
    }
}

/// Number of components of an accessor type (vector and scalar types only).
fn components_of(kind: &str) -> Option<usize> {
    Some(match kind {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        _ => return None,
    })
}

/// The sparse substitutions of an accessor, checked against their buffer views.
struct SparseView<'a> {
    count: usize,
    indices: &'a [u8],
    index_comp: Comp,
    values: &'a [u8],
}

/// An accessor checked against its buffer view and buffer: every element it declares lies
/// within the data.
struct View<'a> {
    accessor: usize,
    /// The bytes from the first element on; `None` when the accessor has no buffer view.
    data: Option<&'a [u8]>,
    stride: usize,
    comp: Comp,
    ncomp: usize,
    normalized: bool,
    count: usize,
    sparse: Option<SparseView<'a>>,
}

impl View<'_> {
    /// All components, `count × ncomp` values, sparse substitutions applied.
    fn floats(&self) -> PResult<Vec<f64>> {
        let size = self.comp.size();
        let mut out = Vec::with_capacity(self.count * self.ncomp);
        match self.data {
            Some(data) => {
                for i in 0..self.count {
                    let base = i * self.stride;
                    for c in 0..self.ncomp {
                        let v = component(data, base + c * size, self.comp, self.normalized)
                            .ok_or_else(|| self.outside(i))?;
                        out.push(v);
                    }
                }
            }
            None => out.resize(self.count * self.ncomp, 0.0),
        }
        if let Some(sp) = &self.sparse {
            for k in 0..sp.count {
                let target = self.sparse_index(sp, k)?;
                for c in 0..self.ncomp {
                    let at = (k * self.ncomp + c) * size;
                    let v = component(sp.values, at, self.comp, self.normalized)
                        .ok_or_else(|| self.outside(k))?;
                    if let Some(slot) = out.get_mut(target * self.ncomp + c) {
                        *slot = v;
                    }
                }
            }
        }
        Ok(out)
    }

    /// All elements of a scalar unsigned integer accessor, sparse substitutions applied.
    fn uints(&self) -> PResult<Vec<u32>> {
        let mut out = Vec::with_capacity(self.count);
        match self.data {
            Some(data) => {
                for i in 0..self.count {
                    out.push(
                        uint(data, i * self.stride, self.comp).ok_or_else(|| self.outside(i))?,
                    );
                }
            }
            None => out.resize(self.count, 0),
        }
        if let Some(sp) = &self.sparse {
            for k in 0..sp.count {
                let target = self.sparse_index(sp, k)?;
                let v = uint(sp.values, k * self.comp.size(), self.comp)
                    .ok_or_else(|| self.outside(k))?;
                if let Some(slot) = out.get_mut(target) {
                    *slot = v;
                }
            }
        }
        Ok(out)
    }

    fn sparse_index(&self, sp: &SparseView<'_>, k: usize) -> PResult<usize> {
        let i = uint(sp.indices, k * sp.index_comp.size(), sp.index_comp)
            .ok_or_else(|| self.outside(k))? as usize;
        if i >= self.count {
            return Err(value(
                "accessor",
                self.accessor,
                format!(
                    "sparse index {k} is {i}, beyond the accessor's {} elements",
                    self.count
                ),
            ));
        }
        Ok(i)
    }

    /// An element outside the data (cannot happen after the checks of [`Reader::view`]).
    fn outside(&self, i: usize) -> Fail {
        err(
            "accessor",
            self.accessor,
            LoadErrorKind::Truncated(format!("element {i} lies outside its buffer view")),
        )
    }
}

/// Which component types an attribute may have.
#[derive(Debug, Clone, Copy)]
enum Want {
    Position,
    Normal,
    TexCoord,
    Color,
    Indices,
}

impl Want {
    fn name(self) -> &'static str {
        match self {
            Want::Position => "POSITION",
            Want::Normal => "NORMAL",
            Want::TexCoord => "TEXCOORD_0",
            Want::Color => "COLOR_0",
            Want::Indices => "indices",
        }
    }

    fn types(self) -> &'static [&'static str] {
        match self {
            Want::Position | Want::Normal => &["VEC3"],
            Want::TexCoord => &["VEC2"],
            Want::Color => &["VEC3", "VEC4"],
            Want::Indices => &["SCALAR"],
        }
    }

    /// Whether `comp` (normalised or not) is allowed; `quantized` when the document uses
    /// `KHR_mesh_quantization`.
    fn allows(self, comp: Comp, normalized: bool, quantized: bool) -> bool {
        use Comp::*;
        match self {
            Want::Position => comp == F32 || (quantized && matches!(comp, I8 | U8 | I16 | U16)),
            Want::Normal => comp == F32 || (quantized && normalized && matches!(comp, I8 | I16)),
            Want::TexCoord => {
                comp == F32
                    || (normalized && matches!(comp, U8 | U16))
                    || (quantized && matches!(comp, I8 | U8 | I16 | U16))
            }
            Want::Color => comp == F32 || (normalized && matches!(comp, U8 | U16)),
            Want::Indices => !normalized && matches!(comp, U8 | U16 | U32),
        }
    }

    fn allowed_text(self, quantized: bool) -> &'static str {
        match (self, quantized) {
            (Want::Position, false) => {
                "float (integer positions need KHR_mesh_quantization, which the file does not \
                 declare)"
            }
            (Want::Position, true) => "float, byte, unsigned byte, short or unsigned short",
            (Want::Normal, false) => "float",
            (Want::Normal, true) => "float, normalized byte or normalized short",
            (Want::TexCoord, false) => "float, normalized unsigned byte or unsigned short",
            (Want::TexCoord, true) => "float, byte, unsigned byte, short or unsigned short",
            (Want::Color, _) => "float, normalized unsigned byte or unsigned short",
            (Want::Indices, _) => "unsigned byte, unsigned short or unsigned int",
        }
    }
}

// ------------------------------------------------------------------------------------------
// Reading the document

/// The parts of a primitive that are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Topology {
    Points,
    Triangles,
    Strip,
    Fan,
}

/// A mesh placed by a node (or, in a document without nodes, by itself).
struct Instance {
    node: Option<usize>,
    world: DMat4,
    mesh: usize,
}

/// The vertex block of a primitive instance: (instance, POSITION, NORMAL, TEXCOORD_0,
/// COLOR_0), with `usize::MAX` for an attribute that is not read.
type BlockKey = (usize, usize, usize, usize, usize);

/// One primitive of one instance to read.
struct Item {
    instance: usize,
    mesh: usize,
    prim: usize,
    topology: Topology,
    position: usize,
}

struct Reader<'a> {
    root: Root,
    bin: Option<&'a [u8]>,
    folder: Option<&'a Path>,
    quantized: bool,
    /// Buffer data by buffer index, loaded for the buffers that are used.
    buffers: Vec<Option<Cow<'a, [u8]>>>,
    /// Elements of accessors without buffer data read so far (see [`MAX_UNBACKED_ELEMENTS`]).
    unbacked: std::cell::Cell<u64>,
}

fn read(root: Root, bin: Option<&[u8]>, folder: Option<&Path>, format: Format) -> PResult<Parsed> {
    check_required(&root)?;
    let quantized = root
        .extensions_used
        .iter()
        .chain(&root.extensions_required)
        .any(|e| e == QUANTIZATION);
    let mut warnings = Vec::new();
    let instances = instances(&root, &mut warnings)?;
    let items = items(&root, &instances, &mut warnings)?;
    let has = |name: &str| {
        let with = items
            .iter()
            .filter(|it| primitive(&root, it).attributes.contains_key(name))
            .count();
        with == items.len()
    };
    let keep_normals = has("NORMAL");
    let keep_uvs = has("TEXCOORD_0");
    let keep_colors = has("COLOR_0");
    for (keep, name) in [
        (keep_normals, "NORMAL"),
        (keep_uvs, "TEXCOORD_0"),
        (keep_colors, "COLOR_0"),
    ] {
        let some = items
            .iter()
            .any(|it| primitive(&root, it).attributes.contains_key(name));
        if !keep && some {
            warnings.push(format!(
                "{name} is missing on some of the primitives read, so it was dropped for all"
            ));
        }
    }
    let mut reader = Reader {
        buffers: (0..root.buffers.len()).map(|_| None).collect(),
        unbacked: std::cell::Cell::new(0),
        root,
        bin,
        folder,
        quantized,
    };
    reader.load_buffers(&items, [keep_normals, keep_uvs, keep_colors])?;

    let mut mesh = Mesh {
        normals: keep_normals.then(Vec::new),
        uvs: keep_uvs.then(Vec::new),
        colors: keep_colors.then(Vec::new),
        ..Mesh::default()
    };
    // Vertex blocks already emitted: (instance, POSITION, NORMAL, TEXCOORD_0, COLOR_0) →
    // (first vertex, vertex count).
    let mut blocks: HashMap<BlockKey, (u32, u32)> = HashMap::new();
    let mut dropped_indices = 0u64;
    for it in &items {
        let inst = &instances[it.instance];
        let prim = primitive(&reader.root, it);
        let attr = |name: &str, keep: bool| {
            if keep {
                prim.attributes.get(name).copied().unwrap_or(usize::MAX)
            } else {
                usize::MAX
            }
        };
        let key = (
            it.instance,
            it.position,
            attr("NORMAL", keep_normals),
            attr("TEXCOORD_0", keep_uvs),
            attr("COLOR_0", keep_colors),
        );
        let (base, n) = match blocks.get(&key) {
            Some(&b) => b,
            None => {
                let b = reader.vertices(it, inst, key, &mut mesh)?;
                blocks.insert(key, b);
                b
            }
        };
        if it.topology == Topology::Points {
            continue;
        }
        let flip = DMat3::from_mat4(inst.world).determinant() < 0.0;
        dropped_indices += reader.triangles(it, prim, base, n, flip, &mut mesh.triangles)?;
    }
    if dropped_indices > 0 {
        warnings.push(format!(
            "{dropped_indices} trailing indices that make no whole triangle were ignored"
        ));
    }
    Ok(Parsed {
        mesh,
        format,
        warnings,
    })
}

fn primitive<'r>(root: &'r Root, it: &Item) -> &'r Primitive {
    // `items` only holds primitives that exist.
    &root.meshes[it.mesh].primitives[it.prim]
}

/// The transform of a node relative to its parent.
fn local_transform(node: &Node, index: usize) -> PResult<DMat4> {
    if let Some(m) = node.matrix {
        if m.iter().any(|v| !v.is_finite()) {
            return Err(err(
                "node",
                index,
                LoadErrorKind::NonFinite("a `matrix` entry is not finite".into()),
            ));
        }
        // Column-major: the bottom row is entries 3, 7, 11, 15.
        let affine = m[3].abs() < 1e-9 && m[7].abs() < 1e-9 && m[11].abs() < 1e-9;
        if !affine || (m[15] - 1.0).abs() > 1e-9 {
            return Err(value(
                "node",
                index,
                format!(
                    "`matrix` is not an affine transform (bottom row {}, {}, {}, {})",
                    m[3], m[7], m[11], m[15]
                ),
            ));
        }
        return Ok(DMat4::from_cols_array(&m));
    }
    let t = DVec3::from_array(node.translation.unwrap_or([0.0; 3]));
    let s = DVec3::from_array(node.scale.unwrap_or([1.0; 3]));
    let r = node.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
    let q = DQuat::from_xyzw(r[0], r[1], r[2], r[3]);
    if !t.is_finite() || !s.is_finite() || !q.is_finite() {
        return Err(err(
            "node",
            index,
            LoadErrorKind::NonFinite("translation, rotation or scale is not finite".into()),
        ));
    }
    let len = q.length();
    if len < 1e-12 {
        return Err(value(
            "node",
            index,
            "`rotation` is the zero quaternion, which is no rotation".into(),
        ));
    }
    Ok(DMat4::from_scale_rotation_translation(s, q / len, t))
}

/// The meshes to read, with their world transforms, in node index order.
fn instances(root: &Root, warnings: &mut Vec<String>) -> PResult<Vec<Instance>> {
    let n = root.nodes.len();
    if n == 0 {
        if !root.meshes.is_empty() {
            warnings.push(format!(
                "the file has no nodes; each of its {} meshes was read once, untransformed",
                root.meshes.len()
            ));
        }
        return Ok((0..root.meshes.len())
            .map(|m| Instance {
                node: None,
                world: DMat4::IDENTITY,
                mesh: m,
            })
            .collect());
    }
    let roots: Vec<usize> = match (root.scene, root.scenes.first()) {
        (Some(s), _) => {
            let Some(scene) = root.scenes.get(s) else {
                return Err(fail(
                    Location::File,
                    LoadErrorKind::Value(format!(
                        "the default scene is {s} but the file has {} scenes",
                        root.scenes.len()
                    )),
                ));
            };
            if root.scenes.len() > 1 {
                warnings.push(format!(
                    "the file has {} scenes; the default scene {s} was read",
                    root.scenes.len()
                ));
            }
            scene.nodes.clone()
        }
        (None, Some(scene)) => {
            if root.scenes.len() > 1 {
                warnings.push(format!(
                    "the file has {} scenes and no default; scene 0 was read",
                    root.scenes.len()
                ));
            }
            scene.nodes.clone()
        }
        (None, None) => {
            let mut is_child = vec![false; n];
            for node in &root.nodes {
                for &c in &node.children {
                    if let Some(flag) = is_child.get_mut(c) {
                        *flag = true;
                    }
                }
            }
            (0..n).filter(|&i| !is_child[i]).collect()
        }
    };
    let mut world: Vec<Option<DMat4>> = vec![None; n];
    let mut stack: Vec<(usize, DMat4, Option<usize>)> = Vec::new();
    for (k, &r) in roots.iter().enumerate().rev() {
        if r >= n {
            return Err(value(
                "scene root",
                k,
                format!("node {r} does not exist (the file has {n} nodes)"),
            ));
        }
        stack.push((r, DMat4::IDENTITY, None));
    }
    while let Some((i, parent_world, parent)) = stack.pop() {
        if world[i].is_some() {
            let how = match parent {
                Some(p) => format!("as a child of node {p}"),
                None => "as a scene root".to_string(),
            };
            return Err(value(
                "node",
                i,
                format!(
                    "the node is reached a second time ({how}); glTF node hierarchies must be \
                     trees without cycles"
                ),
            ));
        }
        let node = &root.nodes[i];
        if node.matrix.is_some()
            && (node.translation.is_some() || node.rotation.is_some() || node.scale.is_some())
        {
            warnings.push(format!(
                "node {i} has both `matrix` and translation/rotation/scale; the matrix was used"
            ));
        }
        let w = parent_world * local_transform(node, i)?;
        world[i] = Some(w);
        for &c in node.children.iter().rev() {
            if c >= n {
                return Err(value(
                    "node",
                    i,
                    format!("child {c} does not exist (the file has {n} nodes)"),
                ));
            }
            stack.push((c, w, Some(i)));
        }
    }
    let mut out = Vec::new();
    for (i, w) in world.iter().enumerate() {
        let (Some(w), Some(m)) = (w, root.nodes[i].mesh) else {
            continue;
        };
        if m >= root.meshes.len() {
            return Err(value(
                "node",
                i,
                format!(
                    "mesh {m} does not exist (the file has {} meshes)",
                    root.meshes.len()
                ),
            ));
        }
        out.push(Instance {
            node: Some(i),
            world: *w,
            mesh: m,
        });
    }
    Ok(out)
}

/// The primitives to read: every triangle-based primitive, or the point primitives when
/// there is no triangle-based one.
fn items(root: &Root, instances: &[Instance], warnings: &mut Vec<String>) -> PResult<Vec<Item>> {
    let mut tris = Vec::new();
    let mut points = Vec::new();
    let mut lines = 0usize;
    let mut no_position = 0usize;
    let mut targets = 0usize;
    let mut draco_fallback = 0usize;
    for (k, inst) in instances.iter().enumerate() {
        let mesh = &root.meshes[inst.mesh];
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let place = format!("mesh {} primitive", inst.mesh);
            let topology = match prim.mode {
                0 => Some(Topology::Points),
                1..=3 => None,
                4 => Some(Topology::Triangles),
                5 => Some(Topology::Strip),
                6 => Some(Topology::Fan),
                m => {
                    return Err(value(
                        &place,
                        p,
                        format!("mode {m} is not a glTF primitive mode (0 to 6)"),
                    ));
                }
            };
            let Some(topology) = topology else {
                lines += 1;
                continue;
            };
            if prim.extensions.contains_key(DRACO) {
                // Not required: the uncompressed fallback is read when it is there.
                let backed = |a: usize| {
                    root.accessors
                        .get(a)
                        .is_some_and(|acc| acc.buffer_view.is_some())
                };
                if !(prim.attributes.values().all(|&a| backed(a))
                    && prim.indices.is_none_or(backed))
                {
                    return Err(draco_error());
                }
                draco_fallback += 1;
            }
            let Some(&position) = prim.attributes.get("POSITION") else {
                no_position += 1;
                continue;
            };
            if !prim.targets.is_empty() {
                targets += 1;
            }
            let item = Item {
                instance: k,
                mesh: inst.mesh,
                prim: p,
                topology,
                position,
            };
            if topology == Topology::Points {
                points.push(item);
            } else {
                tris.push(item);
            }
        }
    }
    if lines > 0 {
        warnings.push(format!("{lines} line primitives were skipped"));
    }
    if no_position > 0 {
        warnings.push(format!(
            "{no_position} primitives without POSITION were skipped"
        ));
    }
    if targets > 0 {
        warnings.push(format!(
            "morph targets of {targets} primitives were ignored (the base shape was read)"
        ));
    }
    if draco_fallback > 0 {
        warnings.push(format!(
            "{draco_fallback} Draco-compressed primitives were read from their uncompressed \
             fallback data"
        ));
    }
    if tris.is_empty() {
        return Ok(points);
    }
    if !points.is_empty() {
        warnings.push(format!(
            "{} point primitives were skipped (the file has triangles)",
            points.len()
        ));
    }
    Ok(tris)
}

impl<'a> Reader<'a> {
    /// Load every buffer that the accessors of `items` use.
    fn load_buffers(&mut self, items: &[Item], keep: [bool; 3]) -> PResult<()> {
        let mut accessors = BTreeSet::new();
        for it in items {
            let prim = primitive(&self.root, it);
            accessors.insert(it.position);
            for (name, k) in ["NORMAL", "TEXCOORD_0", "COLOR_0"].into_iter().zip(keep) {
                if let (true, Some(&a)) = (k, prim.attributes.get(name)) {
                    accessors.insert(a);
                }
            }
            if it.topology != Topology::Points {
                accessors.extend(prim.indices);
            }
        }
        let mut views = BTreeSet::new();
        for &a in &accessors {
            let Some(acc) = self.root.accessors.get(a) else {
                continue; // reported when the accessor is read
            };
            views.extend(acc.buffer_view);
            if let Some(sp) = &acc.sparse {
                views.insert(sp.indices.buffer_view);
                views.insert(sp.values.buffer_view);
            }
        }
        let mut buffers = BTreeSet::new();
        for &v in &views {
            if let Some(view) = self.root.buffer_views.get(v) {
                if let Some(m) = MESHOPT.iter().find(|m| view.extensions.contains_key(**m)) {
                    return Err(meshopt_error(m));
                }
                buffers.insert(view.buffer);
            }
        }
        for b in buffers {
            if b < self.buffers.len() {
                let data = self.load_buffer(b)?;
                self.buffers[b] = Some(data);
            }
        }
        Ok(())
    }

    fn load_buffer(&self, b: usize) -> PResult<Cow<'a, [u8]>> {
        let buffer = &self.root.buffers[b];
        let data: Cow<'a, [u8]> = match buffer.uri.as_deref() {
            None => match (b, self.bin) {
                (0, Some(bin)) => Cow::Borrowed(bin),
                (0, None) if self.root.buffers.len() == 1 => {
                    return Err(value(
                        "buffer",
                        b,
                        "the buffer has no uri and the file has no GLB BIN chunk".into(),
                    ));
                }
                _ => {
                    return Err(value(
                        "buffer",
                        b,
                        "the buffer has no uri (only buffer 0 of a GLB file may lack one)".into(),
                    ));
                }
            },
            Some(uri) if uri.starts_with("data:") => Cow::Owned(data_uri(uri, b)?),
            Some(uri) if has_scheme(uri) => {
                return Err(err(
                    "buffer",
                    b,
                    LoadErrorKind::Unsupported(format!(
                        "the buffer's uri `{uri}` is not a relative file path; only files \
                         beside the glTF and data URIs are read"
                    )),
                ));
            }
            Some(uri) => {
                let rel = percent_decode(uri).map_err(|m| {
                    value("buffer", b, format!("the uri `{uri}` is malformed: {m}"))
                })?;
                let Some(folder) = self.folder else {
                    return Err(err(
                        "buffer",
                        b,
                        LoadErrorKind::Unsupported(format!(
                            "the buffer is the external file `{rel}`, which cannot be read when \
                             only the bytes of the glTF are given; load the .gltf from its \
                             folder (or embed the buffer)"
                        )),
                    ));
                };
                let file = folder.join(&rel);
                let bytes = std::fs::read(&file).map_err(|e| {
                    err(
                        "buffer",
                        b,
                        LoadErrorKind::Io(std::io::Error::new(
                            e.kind(),
                            format!("external buffer file {}: {e}", file.display()),
                        )),
                    )
                })?;
                Cow::Owned(bytes)
            }
        };
        if (data.len() as u64) < buffer.byte_length {
            let source = match buffer.uri.as_deref() {
                None => "the BIN chunk".to_string(),
                Some(u) if u.starts_with("data:") => "the data URI".to_string(),
                Some(u) => format!("`{u}`"),
            };
            return Err(err(
                "buffer",
                b,
                LoadErrorKind::Truncated(format!(
                    "the buffer declares byteLength {} but {source} holds {} bytes",
                    buffer.byte_length,
                    data.len()
                )),
            ));
        }
        Ok(data)
    }

    /// The bytes of buffer view `v`, checked against its buffer.
    fn view_bytes(&self, v: usize, user: &str, user_index: usize) -> PResult<&[u8]> {
        let Some(view) = self.root.buffer_views.get(v) else {
            return Err(value(
                user,
                user_index,
                format!(
                    "bufferView {v} does not exist (the file has {} buffer views)",
                    self.root.buffer_views.len()
                ),
            ));
        };
        let Some(Some(data)) = self.buffers.get(view.buffer) else {
            return Err(value(
                "bufferView",
                v,
                format!(
                    "buffer {} does not exist (the file has {} buffers)",
                    view.buffer,
                    self.root.buffers.len()
                ),
            ));
        };
        let declared = self
            .root
            .buffers
            .get(view.buffer)
            .map_or(0, |b| b.byte_length);
        let end = view.byte_offset.checked_add(view.byte_length);
        match end {
            Some(end) if end <= declared => {}
            _ => {
                return Err(err(
                    "bufferView",
                    v,
                    LoadErrorKind::Truncated(format!(
                        "byteOffset {} + byteLength {} goes beyond buffer {}, whose byteLength \
                         is {declared}",
                        view.byte_offset, view.byte_length, view.buffer
                    )),
                ));
            }
        }
        // The buffer holds at least `declared` bytes (checked when it was loaded).
        let range = view.byte_offset as usize..(view.byte_offset + view.byte_length) as usize;
        data.get(range).ok_or_else(|| {
            err(
                "bufferView",
                v,
                LoadErrorKind::Truncated(format!("goes beyond buffer {}", view.buffer)),
            )
        })
    }

    /// Accessor `a`, used as `want` by `user`, checked against its data.
    fn view(&self, a: usize, want: Want, user: &str, user_index: usize) -> PResult<View<'_>> {
        let Some(acc) = self.root.accessors.get(a) else {
            return Err(value(
                user,
                user_index,
                format!(
                    "{} refers to accessor {a}, but the file has {} accessors",
                    want.name(),
                    self.root.accessors.len()
                ),
            ));
        };
        let bad = |msg: String| value("accessor", a, msg);
        let comp = Comp::from_code(acc.component_type).ok_or_else(|| {
            bad(format!(
                "componentType {} is not a glTF component type",
                acc.component_type
            ))
        })?;
        let ncomp = components_of(&acc.kind)
            .filter(|_| want.types().contains(&acc.kind.as_str()))
            .ok_or_else(|| {
                bad(format!(
                    "{} must be of type {}, this accessor is `{}`",
                    want.name(),
                    want.types().join(" or "),
                    acc.kind
                ))
            })?;
        if acc.normalized && !matches!(comp, Comp::I8 | Comp::U8 | Comp::I16 | Comp::U16) {
            return Err(bad(format!(
                "`normalized` is set on {} components, which cannot be normalised",
                comp.name()
            )));
        }
        if !want.allows(comp, acc.normalized, self.quantized) {
            let what = format!(
                "{}{}",
                if acc.normalized { "normalized " } else { "" },
                comp.name()
            );
            return Err(err(
                "accessor",
                a,
                LoadErrorKind::Unsupported(format!(
                    "{} holds {what} components; sherd reads {}",
                    want.name(),
                    want.allowed_text(self.quantized)
                )),
            ));
        }
        let size = comp.size();
        let elem = size * ncomp;
        let too_many = || {
            bad(format!(
                "count {} is too large for an accessor without buffer data (at most \
                 {MAX_UNBACKED_ELEMENTS} such elements are read in all)",
                acc.count
            ))
        };
        let (data, stride) = match acc.buffer_view {
            Some(v) => {
                let bytes = self.view_bytes(v, "accessor", a)?;
                let stride = match self.root.buffer_views.get(v).and_then(|bv| bv.byte_stride) {
                    Some(s) if (s as usize) < elem || s == 0 => {
                        return Err(value(
                            "bufferView",
                            v,
                            format!(
                                "byteStride {s} is smaller than an element of accessor {a} \
                                 ({elem} bytes)"
                            ),
                        ));
                    }
                    Some(s) => s,
                    None => elem as u64,
                };
                let need = acc
                    .count
                    .checked_sub(1)
                    .map(|last| {
                        last.checked_mul(stride)
                            .and_then(|x| x.checked_add(acc.byte_offset))
                            .and_then(|x| x.checked_add(elem as u64))
                    })
                    .unwrap_or(Some(acc.byte_offset));
                match need {
                    Some(need) if need <= bytes.len() as u64 => {}
                    _ => {
                        return Err(err(
                            "accessor",
                            a,
                            LoadErrorKind::Truncated(format!(
                                "{} elements of {elem} bytes with stride {stride} from \
                                 byteOffset {} need {} bytes, but bufferView {v} holds {}",
                                acc.count,
                                acc.byte_offset,
                                need.map_or_else(
                                    || "more than 2^64".to_string(),
                                    |n| n.to_string()
                                ),
                                bytes.len()
                            )),
                        ));
                    }
                }
                let data = bytes.get(acc.byte_offset as usize..);
                (data, stride as usize)
            }
            None => {
                let total = self.unbacked.get().saturating_add(acc.count);
                if total > MAX_UNBACKED_ELEMENTS {
                    return Err(too_many());
                }
                self.unbacked.set(total);
                (None, elem)
            }
        };
        let count = usize::try_from(acc.count).map_err(|_| too_many())?;
        let sparse = match &acc.sparse {
            None => None,
            Some(sp) => Some(self.sparse(a, sp, acc.count, elem)?),
        };
        Ok(View {
            accessor: a,
            data,
            stride,
            comp,
            ncomp,
            normalized: acc.normalized,
            count,
            sparse,
        })
    }

    fn sparse(&self, a: usize, sp: &Sparse, count: u64, elem: usize) -> PResult<SparseView<'_>> {
        let bad = |msg: String| value("accessor", a, msg);
        if sp.count > count {
            return Err(bad(format!(
                "sparse count {} exceeds the accessor's count {count}",
                sp.count
            )));
        }
        let index_comp = Comp::from_code(sp.indices.component_type)
            .filter(|c| matches!(c, Comp::U8 | Comp::U16 | Comp::U32))
            .ok_or_else(|| {
                bad(format!(
                    "sparse indices have componentType {}, not an unsigned integer type",
                    sp.indices.component_type
                ))
            })?;
        let n = sp.count as usize;
        let part = |v: usize, offset: u64, each: usize, what: &str| -> PResult<&[u8]> {
            let bytes = self.view_bytes(v, "accessor", a)?;
            let need = (n as u64)
                .checked_mul(each as u64)
                .and_then(|x| x.checked_add(offset));
            match need {
                Some(need) if need <= bytes.len() as u64 => Ok(bytes
                    .get(offset as usize..need as usize)
                    .unwrap_or_default()),
                _ => Err(err(
                    "accessor",
                    a,
                    LoadErrorKind::Truncated(format!(
                        "{n} sparse {what} of {each} bytes from byteOffset {offset} do not fit \
                         in bufferView {v} ({} bytes)",
                        bytes.len()
                    )),
                )),
            }
        };
        let indices = part(
            sp.indices.buffer_view,
            sp.indices.byte_offset,
            index_comp.size(),
            "indices",
        )?;
        let values = part(sp.values.buffer_view, sp.values.byte_offset, elem, "values")?;
        Ok(SparseView {
            count: n,
            indices,
            index_comp,
            values,
        })
    }

    /// Append the vertices of an item's instance; returns (first vertex, count).
    fn vertices(
        &self,
        it: &Item,
        inst: &Instance,
        key: BlockKey,
        mesh: &mut Mesh,
    ) -> PResult<(u32, u32)> {
        let place = format!("mesh {} primitive", it.mesh);
        let pos = self.view(it.position, Want::Position, &place, it.prim)?;
        let n = pos.count;
        let first = mesh.positions.len();
        let total = first
            .checked_add(n)
            .filter(|&t| t <= u32::MAX as usize)
            .ok_or_else(|| {
                value(
                    &place,
                    it.prim,
                    format!("more than 2^32 vertices in all ({first} + {n})"),
                )
            })?;
        let check_count = |v: &View<'_>, want: Want| {
            if v.count == n {
                Ok(())
            } else {
                Err(value(
                    &place,
                    it.prim,
                    format!(
                        "{} accessor {} has {} elements but POSITION accessor {} has {n}",
                        want.name(),
                        v.accessor,
                        v.count,
                        it.position
                    ),
                ))
            }
        };
        let w = inst.world;
        let values = pos.floats()?;
        mesh.positions.reserve(n);
        for (i, c) in values.chunks_exact(3).enumerate() {
            let p = DVec3::new(c[0], c[1], c[2]);
            if !p.is_finite() {
                return Err(err(
                    "accessor",
                    it.position,
                    LoadErrorKind::NonFinite(format!(
                        "POSITION element {i}: x = {}, y = {}, z = {}",
                        p.x, p.y, p.z
                    )),
                ));
            }
            let q = w.transform_point3(p);
            if !q.is_finite() {
                let node = inst.node.map_or_else(|| "-".into(), |n| n.to_string());
                return Err(err(
                    "accessor",
                    it.position,
                    LoadErrorKind::NonFinite(format!(
                        "POSITION element {i} is not finite after the transform of node {node}"
                    )),
                ));
            }
            mesh.positions.push(q);
        }
        if let Some(normals) = &mut mesh.normals {
            let v = self.view(key.2, Want::Normal, &place, it.prim)?;
            check_count(&v, Want::Normal)?;
            let m = DMat3::from_mat4(w);
            let det = m.determinant();
            let nm = if det.abs() > f64::MIN_POSITIVE && det.is_finite() {
                m.inverse().transpose()
            } else {
                // Singular transform: the cofactor matrix still maps normals of the
                // surviving directions.
                cofactor(m)
            };
            let values = v.floats()?;
            normals.reserve(n);
            for c in values.chunks_exact(3) {
                let t = nm * DVec3::new(c[0], c[1], c[2]);
                let t = t.try_normalize().unwrap_or(DVec3::ZERO);
                normals.push(Vec3::new(t.x as f32, t.y as f32, t.z as f32));
            }
        }
        if let Some(uvs) = &mut mesh.uvs {
            let v = self.view(key.3, Want::TexCoord, &place, it.prim)?;
            check_count(&v, Want::TexCoord)?;
            let values = v.floats()?;
            uvs.reserve(n);
            for c in values.chunks_exact(2) {
                uvs.push(Vec2::new(c[0] as f32, (1.0 - c[1]) as f32));
            }
        }
        if let Some(colors) = &mut mesh.colors {
            let v = self.view(key.4, Want::Color, &place, it.prim)?;
            check_count(&v, Want::Color)?;
            let values = v.floats()?;
            colors.reserve(n);
            for c in values.chunks_exact(v.ncomp) {
                let alpha = c.get(3).map_or(255, |&a| unit_to_u8(a));
                colors.push([
                    linear_to_srgb8(c[0]),
                    linear_to_srgb8(c[1]),
                    linear_to_srgb8(c[2]),
                    alpha,
                ]);
            }
        }
        debug_assert_eq!(mesh.positions.len(), total);
        Ok((first as u32, n as u32))
    }

    /// Append an item's triangles (vertex indices offset by `base`); returns how many
    /// trailing indices made no whole triangle.
    fn triangles(
        &self,
        it: &Item,
        prim: &Primitive,
        base: u32,
        n: u32,
        flip: bool,
        out: &mut Vec<[u32; 3]>,
    ) -> PResult<u64> {
        let place = format!("mesh {} primitive", it.mesh);
        let idx = match prim.indices {
            Some(a) => {
                let v = self.view(a, Want::Indices, &place, it.prim)?;
                let idx = v.uints()?;
                if let Some((k, &bad)) = idx.iter().enumerate().find(|(_, i)| **i >= n) {
                    return Err(value(
                        "accessor",
                        a,
                        format!(
                            "index {k} is {bad}, but POSITION accessor {} has {n} vertices",
                            it.position
                        ),
                    ));
                }
                idx
            }
            None => (0..n).collect(),
        };
        let mut push = |a: u32, b: u32, c: u32| {
            let t = if flip { [a, c, b] } else { [a, b, c] };
            out.push([base + t[0], base + t[1], base + t[2]]);
        };
        let mut dropped = 0u64;
        match it.topology {
            Topology::Triangles => {
                let chunks = idx.chunks_exact(3);
                dropped = chunks.remainder().len() as u64;
                for t in chunks {
                    push(t[0], t[1], t[2]);
                }
            }
            Topology::Strip => {
                for (i, w) in idx.windows(3).enumerate() {
                    if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
                        continue;
                    }
                    if i.is_multiple_of(2) {
                        push(w[0], w[1], w[2]);
                    } else {
                        push(w[0], w[2], w[1]);
                    }
                }
            }
            Topology::Fan => {
                if let Some((&centre, rest)) = idx.split_first() {
                    for w in rest.windows(2) {
                        if w[0] == w[1] || w[0] == centre || w[1] == centre {
                            continue;
                        }
                        push(w[0], w[1], centre);
                    }
                }
            }
            Topology::Points => {}
        }
        Ok(dropped)
    }
}

/// The cofactor matrix of `m` (`det(m) · m⁻ᵀ` where the inverse exists).
fn cofactor(m: DMat3) -> DMat3 {
    DMat3::from_cols(
        m.y_axis.cross(m.z_axis),
        m.z_axis.cross(m.x_axis),
        m.x_axis.cross(m.y_axis),
    )
}

/// A value in 0..1 as 8 bits.
fn unit_to_u8(v: f64) -> u8 {
    if v.is_nan() {
        0
    } else {
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    }
}

/// A linear colour channel in 0..1 as 8-bit sRGB.
fn linear_to_srgb8(v: f64) -> u8 {
    if v.is_nan() {
        return 0;
    }
    let c = v.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    unit_to_u8(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// Standard base64 with padding (the encoder the tests need to build data URIs).
    fn base64(data: &[u8]) -> String {
        const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut s = String::new();
        for chunk in data.chunks(3) {
            let b = [
                chunk[0],
                chunk.get(1).copied().unwrap_or(0),
                chunk.get(2).copied().unwrap_or(0),
            ];
            let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
            for k in 0..4 {
                if k <= chunk.len() {
                    s.push(char::from(A[((n >> (18 - 6 * k)) & 63) as usize]));
                } else {
                    s.push('=');
                }
            }
        }
        s
    }

    /// A document under construction: one buffer, its views and accessors.
    #[derive(Default)]
    struct Doc {
        bin: Vec<u8>,
        views: Vec<Value>,
        accessors: Vec<Value>,
    }

    impl Doc {
        fn view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
            while !self.bin.len().is_multiple_of(4) {
                self.bin.push(0);
            }
            let mut v =
                json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
            if let Some(s) = stride {
                v["byteStride"] = json!(s);
            }
            self.bin.extend_from_slice(bytes);
            self.views.push(v);
            self.views.len() - 1
        }

        fn accessor(&mut self, v: Value) -> usize {
            self.accessors.push(v);
            self.accessors.len() - 1
        }

        fn floats(&mut self, data: &[f32], kind: &str) -> usize {
            let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
            let n = components_of(kind).unwrap_or(1);
            let view = self.view(&bytes, None);
            self.accessor(json!({"bufferView": view, "componentType": 5126,
                "count": data.len() / n, "type": kind}))
        }

        fn indices(&mut self, idx: &[u32], ctype: u32) -> usize {
            let bytes: Vec<u8> = match ctype {
                5121 => idx.iter().map(|&i| i as u8).collect(),
                5123 => idx.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect(),
                _ => idx.iter().flat_map(|&i| i.to_le_bytes()).collect(),
            };
            let view = self.view(&bytes, None);
            self.accessor(json!({"bufferView": view, "componentType": ctype,
                "count": idx.len(), "type": "SCALAR"}))
        }

        fn json(&self, rest: Value, uri: Option<String>) -> Value {
            let mut buffer = json!({"byteLength": self.bin.len()});
            if let Some(u) = uri {
                buffer["uri"] = json!(u);
            }
            let mut doc = json!({
                "asset": {"version": "2.0"},
                "buffers": [buffer],
                "bufferViews": self.views,
                "accessors": self.accessors,
            });
            if let (Some(d), Value::Object(r)) = (doc.as_object_mut(), rest) {
                d.extend(r);
            }
            doc
        }

        /// A `.gltf` with the buffer as a data URI.
        fn gltf(&self, rest: Value) -> Vec<u8> {
            let uri = format!("data:application/octet-stream;base64,{}", base64(&self.bin));
            serde_json::to_vec_pretty(&self.json(rest, Some(uri))).unwrap()
        }

        /// A `.glb` with the buffer in the BIN chunk.
        fn glb(&self, rest: Value) -> Vec<u8> {
            glb(
                &serde_json::to_vec(&self.json(rest, None)).unwrap(),
                Some(&self.bin),
            )
        }
    }

    fn glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
        let mut j = json.to_vec();
        while !j.len().is_multiple_of(4) {
            j.push(b' ');
        }
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&(j.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
        out.extend_from_slice(&j);
        if let Some(b) = bin {
            let mut b = b.to_vec();
            while !b.len().is_multiple_of(4) {
                b.push(0);
            }
            out.extend_from_slice(&(b.len() as u32).to_le_bytes());
            out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
            out.extend_from_slice(&b);
        }
        let len = out.len() as u32;
        out[8..12].copy_from_slice(&len.to_le_bytes());
        out
    }

    const TRI: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

    /// One triangle primitive in mesh 0, placed by the nodes given.
    fn triangle_doc(ctype: u32) -> (Doc, Value) {
        let mut d = Doc::default();
        let pos = d.floats(&TRI, "VEC3");
        let idx = d.indices(&[0, 1, 2], ctype);
        let rest = json!({
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}],
            "nodes": [{"mesh": 0}],
            "scenes": [{"nodes": [0]}],
            "scene": 0,
        });
        (d, rest)
    }

    fn ok_gltf(bytes: &[u8]) -> Parsed {
        match parse_gltf(bytes, None) {
            Ok(p) => p,
            Err(f) => panic!("should parse: {}{}", f.at, f.kind),
        }
    }

    fn fail_gltf(bytes: &[u8]) -> Fail {
        match parse_gltf(bytes, None) {
            Ok(p) => panic!("should fail, read {} vertices", p.mesh.positions.len()),
            Err(f) => f,
        }
    }

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    #[test]
    fn base64_round_trips_and_rejects_garbage() {
        for n in 0..20u8 {
            let data: Vec<u8> = (0..n)
                .map(|i| i.wrapping_mul(37).wrapping_add(200))
                .collect();
            assert_eq!(base64_decode(&base64(&data)).unwrap(), data, "length {n}");
        }
        assert_eq!(base64_decode("aGVsbG8").unwrap(), b"hello");
        assert!(
            base64_decode("aGV*bG8=")
                .unwrap_err()
                .contains("character 3")
        );
        assert!(base64_decode("aGVsb").is_err(), "a lone final digit");
        assert!(base64_decode("aG=Vs").is_err(), "digit after padding");
    }

    #[test]
    fn triangle_as_data_uri() {
        let (d, rest) = triangle_doc(5123);
        let p = ok_gltf(&d.gltf(rest));
        assert_eq!(p.format, Format::Gltf);
        assert_eq!(p.mesh.triangles, vec![[0, 1, 2]]);
        assert_eq!(p.mesh.positions.len(), 3);
        assert!(close(p.mesh.positions[1], DVec3::X));
        assert!(close(p.mesh.positions[2], DVec3::Y));
        assert!(p.mesh.normals.is_none() && p.mesh.uvs.is_none() && p.mesh.colors.is_none());
        assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    }

    #[test]
    fn glb_with_bin_chunk() {
        let (d, rest) = triangle_doc(5125);
        let bytes = d.glb(rest);
        assert!(is_glb(&bytes));
        let p = parse_glb(&bytes, None)
            .map_err(|f| f.kind.to_string())
            .unwrap();
        assert_eq!(p.format, Format::Glb);
        assert_eq!(p.mesh.triangles, vec![[0, 1, 2]]);
        assert!(close(p.mesh.positions[1], DVec3::X));
    }

    #[test]
    fn index_component_types() {
        for ctype in [5121, 5123, 5125] {
            let (d, rest) = triangle_doc(ctype);
            let p = ok_gltf(&d.gltf(rest));
            assert_eq!(p.mesh.triangles, vec![[0, 1, 2]], "componentType {ctype}");
        }
        // Signed or float indices are refused.
        let (mut d, _) = triangle_doc(5123);
        let bad = d.accessor(json!({"bufferView": 1, "componentType": 5126, "count": 1,
            "type": "SCALAR"}));
        let rest = json!({"meshes": [{"primitives": [{"attributes": {"POSITION": 0},
            "indices": bad}]}]});
        let f = fail_gltf(&d.gltf(rest));
        assert!(
            matches!(f.kind, LoadErrorKind::Unsupported(_)),
            "{}",
            f.kind
        );
        assert_eq!(f.at, at("accessor", bad));
    }

    #[test]
    fn non_indexed_and_strips_and_fans() {
        // A square 0 (0,0) 1 (1,0) 2 (0,1) 3 (1,1).
        let sq = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0];
        let mut d = Doc::default();
        let pos = d.floats(&sq, "VEC3");
        let strip = d.indices(&[0, 1, 2, 3], 5123);
        let fan = d.indices(&[0, 1, 3, 2], 5123);
        let seq = d.floats(&TRI, "VEC3");
        let rest = json!({
            "meshes": [{"primitives": [
                {"attributes": {"POSITION": pos}, "indices": strip, "mode": 5},
                {"attributes": {"POSITION": pos}, "indices": fan, "mode": 6},
                {"attributes": {"POSITION": seq}},
            ]}],
            "nodes": [{"mesh": 0}],
        });
        let p = ok_gltf(&d.gltf(rest));
        // The strip and the fan share their vertices (same accessor); the third primitive
        // brings three more.
        assert_eq!(p.mesh.positions.len(), 7);
        assert_eq!(
            p.mesh.triangles,
            vec![[0, 1, 2], [1, 3, 2], [1, 3, 0], [3, 2, 0], [4, 5, 6]]
        );
        // Every triangle is counter-clockwise seen from +z.
        for t in &p.mesh.triangles {
            let [a, b, c] = t.map(|i| p.mesh.positions[i as usize]);
            assert!((b - a).cross(c - a).z > 0.0, "{t:?}");
        }
    }

    #[test]
    fn trs_and_matrix_and_hierarchy() {
        let (mut d, _) = triangle_doc(5123);
        let nrm = d.floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0], "VEC3");
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // Parent: translation (10, 0, 0). Child: rotation 90° about z, scale (2, 3, 1).
        // Grandchild by matrix: translation (0, 0, 5) in column-major order.
        let rest = json!({
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": nrm},
                "indices": 1}]}],
            "nodes": [
                {"children": [1], "translation": [10.0, 0.0, 0.0]},
                {"children": [2], "rotation": [0.0, 0.0, s, s], "scale": [2.0, 3.0, 1.0],
                 "mesh": 0},
                {"matrix": [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                            0.0, 0.0, 5.0, 1.0], "mesh": 0},
            ],
            "scenes": [{"nodes": [0]}],
        });
        let p = ok_gltf(&d.gltf(rest));
        assert_eq!(p.mesh.positions.len(), 6, "one copy per instance");
        let pos = &p.mesh.positions;
        // Node 1: x → (0, 2, 0), y → (-3, 0, 0), then + (10, 0, 0).
        assert!(close(pos[0], DVec3::new(10.0, 0.0, 0.0)), "{}", pos[0]);
        assert!(close(pos[1], DVec3::new(10.0, 2.0, 0.0)), "{}", pos[1]);
        assert!(close(pos[2], DVec3::new(7.0, 0.0, 0.0)), "{}", pos[2]);
        // Node 2 adds (0, 0, 5) in node 1's frame.
        assert!(close(pos[4], DVec3::new(10.0, 2.0, 5.0)), "{}", pos[4]);
        assert_eq!(p.mesh.triangles, vec![[0, 1, 2], [3, 4, 5]]);
        let normals = p.mesh.normals.unwrap();
        for n in normals {
            assert!((n - Vec3::Z).length() < 1e-6, "{n}");
        }
    }

    #[test]
    fn normals_use_the_inverse_transpose() {
        // A plane x + y = 1 has normal (1,1,0)/√2; scaling x by 2 maps it to the plane
        // x/2 + y = 1 with normal (1,2,0)/√5.
        let mut d = Doc::default();
        let pos = d.floats(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0], "VEC3");
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let nrm = d.floats(&[h, h, 0.0, h, h, 0.0, h, h, 0.0], "VEC3");
        let rest = json!({
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}}]}],
            "nodes": [{"mesh": 0, "scale": [2.0, 1.0, 1.0]}],
        });
        let p = ok_gltf(&d.gltf(rest));
        let want = Vec3::new(1.0, 2.0, 0.0).normalize();
        for n in p.mesh.normals.unwrap() {
            assert!((n - want).length() < 1e-6, "{n}");
        }
    }

    #[test]
    fn mirror_transform_keeps_counter_clockwise_winding() {
        let (d, _) = triangle_doc(5123);
        let rest = json!({
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "nodes": [{"mesh": 0, "scale": [-1.0, 1.0, 1.0]}],
        });
        let p = ok_gltf(&d.gltf(rest));
        assert_eq!(p.mesh.triangles, vec![[0, 2, 1]]);
        let [a, b, c] = p.mesh.triangles[0].map(|i| p.mesh.positions[i as usize]);
        // The mirrored triangle seen from +z is counter-clockwise again.
        assert!((b - a).cross(c - a).z > 0.0);
    }

    #[test]
    fn default_scene_and_root_nodes() {
        let (d, _) = triangle_doc(5123);
        let prim = json!([{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}]);
        // Scene 1 is the default and shows node 1 only.
        let rest = json!({"meshes": prim, "scene": 1,
            "nodes": [{"mesh": 0}, {"mesh": 0, "translation": [0.0, 0.0, 7.0]}],
            "scenes": [{"nodes": [0]}, {"nodes": [1]}]});
        let p = ok_gltf(&d.gltf(rest));
        assert_eq!(p.mesh.positions.len(), 3);
        assert!(close(p.mesh.positions[0], DVec3::new(0.0, 0.0, 7.0)));
        // No scenes: the root nodes (node 1 is a child of node 0, so read once).
        let rest = json!({"meshes": prim,
            "nodes": [{"mesh": 0, "children": [1]}, {"mesh": 0, "translation": [0.0, 0.0, 7.0]}]});
        assert_eq!(ok_gltf(&d.gltf(rest)).mesh.positions.len(), 6);
        // A default scene that does not exist.
        let rest = json!({"meshes": prim, "scene": 4, "nodes": [{"mesh": 0}],
            "scenes": [{"nodes": [0]}]});
        let f = fail_gltf(&d.gltf(rest));
        assert!(f.kind.to_string().contains("scene is 4"), "{}", f.kind);
        // A cycle.
        let rest = json!({"meshes": prim, "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "children": [1]}, {"children": [0]}]});
        let f = fail_gltf(&d.gltf(rest));
        assert_eq!(f.at, at("node", 0));
        assert!(f.kind.to_string().contains("second time"), "{}", f.kind);
    }

    #[test]
    fn points_only_when_there_are_no_triangles() {
        let (d, _) = triangle_doc(5123);
        let rest = json!({"meshes": [{"primitives": [
            {"attributes": {"POSITION": 0}, "mode": 0},
            {"attributes": {"POSITION": 0}, "indices": 1, "mode": 1}]}],
            "nodes": [{"mesh": 0}]});
        let p = ok_gltf(&d.gltf(rest));
        assert!(p.mesh.is_point_cloud());
        assert_eq!(p.mesh.positions.len(), 3);
        assert!(
            p.warnings.iter().any(|w| w.contains("line")),
            "{:?}",
            p.warnings
        );
        let rest = json!({"meshes": [{"primitives": [
            {"attributes": {"POSITION": 0}, "mode": 0},
            {"attributes": {"POSITION": 0}, "indices": 1}]}],
            "nodes": [{"mesh": 0}]});
        let p = ok_gltf(&d.gltf(rest));
        assert_eq!(p.mesh.triangles.len(), 1);
        assert!(
            p.warnings
                .iter()
                .any(|w| w.contains("point primitives were skipped"))
        );
    }

    #[test]
    fn attributes_colours_and_uvs() {
        let (mut d, _) = triangle_doc(5123);
        let uv = d.floats(&[0.0, 0.0, 1.0, 0.25, 0.5, 1.0], "VEC2");
        let col = d.view(&[255, 0, 0, 255, 128, 128, 128, 128, 0, 0, 0, 0], None);
        let col = d.accessor(json!({"bufferView": col, "componentType": 5121,
            "normalized": true, "count": 3, "type": "VEC4"}));
        let rest = json!({"meshes": [{"primitives": [{"attributes": {"POSITION": 0,
            "TEXCOORD_0": uv, "COLOR_0": col}, "indices": 1}]}]});
        let p = ok_gltf(&d.gltf(rest));
        assert!(p.warnings.iter().any(|w| w.contains("no nodes")));
        let uvs = p.mesh.uvs.unwrap();
        assert_eq!(
            uvs,
            vec![
                Vec2::new(0.0, 1.0),
                Vec2::new(1.0, 0.75),
                Vec2::new(0.5, 0.0)
            ]
        );
        let colors = p.mesh.colors.unwrap();
        assert_eq!(colors[0], [255, 0, 0, 255]);
        // Linear 128/255 = 0.502 is sRGB 0.737 = 188; alpha stays linear.
        assert_eq!(colors[1], [188, 188, 188, 128]);
        assert_eq!(colors[2], [0, 0, 0, 0]);
    }

    #[test]
    fn attribute_missing_on_one_primitive_is_dropped() {
        let (mut d, _) = triangle_doc(5123);
        let nrm = d.floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0], "VEC3");
        let rest = json!({"meshes": [{"primitives": [
            {"attributes": {"POSITION": 0, "NORMAL": nrm}, "indices": 1},
            {"attributes": {"POSITION": 0}, "indices": 1}]}]});
        let p = ok_gltf(&d.gltf(rest));
        assert!(p.mesh.normals.is_none());
        // Same POSITION accessor and (kept) attributes: the vertices are shared.
        assert_eq!(p.mesh.positions.len(), 3);
        assert_eq!(p.mesh.triangles.len(), 2);
        assert!(p.warnings.iter().any(|w| w.contains("NORMAL")));
    }

    #[test]
    fn interleaved_with_stride_and_sparse() {
        // Positions interleaved with a 4-byte pad per vertex (stride 16).
        let mut bytes = Vec::new();
        for v in TRI.chunks(3) {
            for f in v {
                bytes.extend_from_slice(&f.to_le_bytes());
            }
            bytes.extend_from_slice(&[0xAA; 4]);
        }
        let mut d = Doc::default();
        let view = d.view(&bytes, Some(16));
        let sp_idx = d.view(&[2u8], None);
        let sp_val = d.view(
            &[5.0f32, 6.0, 7.0]
                .iter()
                .flat_map(|f| f.to_le_bytes())
                .collect::<Vec<_>>(),
            None,
        );
        let pos = d.accessor(
            json!({"bufferView": view, "componentType": 5126, "count": 3,
            "type": "VEC3", "sparse": {"count": 1,
                "indices": {"bufferView": sp_idx, "componentType": 5121},
                "values": {"bufferView": sp_val}}}),
        );
        let rest = json!({"meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}]});
        let p = ok_gltf(&d.gltf(rest));
        assert!(close(p.mesh.positions[1], DVec3::X));
        assert!(close(p.mesh.positions[2], DVec3::new(5.0, 6.0, 7.0)));
        // A sparse accessor without a buffer view: zeros, then the substitution.
        let mut d2 = d;
        let zero = d2.accessor(json!({"componentType": 5126, "count": 3, "type": "VEC3",
            "sparse": {"count": 1, "indices": {"bufferView": sp_idx, "componentType": 5121},
                "values": {"bufferView": sp_val}}}));
        let rest = json!({"meshes": [{"primitives": [{"attributes": {"POSITION": zero}}]}]});
        let p = ok_gltf(&d2.gltf(rest));
        assert_eq!(p.mesh.positions[0], DVec3::ZERO);
        assert!(close(p.mesh.positions[2], DVec3::new(5.0, 6.0, 7.0)));
    }

    #[test]
    fn quantized_positions_need_the_extension() {
        let mut d = Doc::default();
        let q: Vec<u8> = [0u16, 0, 0, 0, 100, 0, 100, 0, 0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        // VEC3 of u16 padded to 8 bytes per vertex.
        let mut bytes = Vec::new();
        for v in q.chunks(6) {
            bytes.extend_from_slice(v);
            bytes.extend_from_slice(&[0, 0]);
        }
        let view = d.view(&bytes, Some(8));
        let pos = d.accessor(
            json!({"bufferView": view, "componentType": 5123, "count": 3,
            "type": "VEC3"}),
        );
        let mesh = json!([{"primitives": [{"attributes": {"POSITION": pos}}]}]);
        let f = fail_gltf(&d.gltf(json!({"meshes": mesh})));
        assert!(
            matches!(&f.kind, LoadErrorKind::Unsupported(m) if m.contains("KHR_mesh_quantization"))
        );
        let rest = json!({"meshes": mesh, "extensionsUsed": [QUANTIZATION],
            "extensionsRequired": [QUANTIZATION],
            "nodes": [{"mesh": 0, "scale": [0.01, 0.01, 0.01]}]});
        let p = ok_gltf(&d.gltf(rest));
        assert!(close(p.mesh.positions[0], DVec3::ZERO));
        assert!(
            close(p.mesh.positions[1], DVec3::new(0.0, 1.0, 0.0)),
            "{}",
            p.mesh.positions[1]
        );
        assert!(close(p.mesh.positions[2], DVec3::new(1.0, 0.0, 0.0)));
    }

    #[test]
    fn compressed_and_unknown_extensions() {
        let (d, rest) = triangle_doc(5123);
        let mut r = rest.clone();
        r["extensionsRequired"] = json!([DRACO]);
        let f = fail_gltf(&d.gltf(r));
        let m = f.kind.to_string();
        assert!(
            m.contains("Draco") && m.contains("gltf-transform") && m.contains("PLY"),
            "{m}"
        );
        let mut r = rest.clone();
        r["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
        assert!(fail_gltf(&d.gltf(r)).kind.to_string().contains("meshopt"));
        let mut r = rest.clone();
        r["extensionsRequired"] = json!(["KHR_materials_unlit", "EXT_fancy", "VENDOR_x"]);
        let m = fail_gltf(&d.gltf(r)).kind.to_string();
        assert!(
            m.contains("EXT_fancy, VENDOR_x") && !m.contains("unlit"),
            "{m}"
        );
        // Draco on a primitive without fallback data.
        let mut d2 = Doc::default();
        let pos = d2.accessor(json!({"componentType": 5126, "count": 3, "type": "VEC3"}));
        let r = json!({"meshes": [{"primitives": [{"attributes": {"POSITION": pos},
            "extensions": {DRACO: {"bufferView": 0, "attributes": {"POSITION": 0}}}}]}]});
        assert!(fail_gltf(&d2.gltf(r)).kind.to_string().contains("Draco"));
        // Draco on a primitive with fallback data: the fallback is read.
        let mut r = rest;
        r["meshes"][0]["primitives"][0]["extensions"] = json!({DRACO: {"bufferView": 0}});
        let p = ok_gltf(&d.gltf(r));
        assert_eq!(p.mesh.triangles.len(), 1);
        assert!(p.warnings.iter().any(|w| w.contains("fallback")));
    }

    #[test]
    fn bad_references_and_sizes_are_errors() {
        let (d, rest) = triangle_doc(5123);
        // Accessor index out of range.
        let mut r = rest.clone();
        r["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(9);
        let f = fail_gltf(&d.gltf(r));
        assert_eq!(f.at, at("mesh 0 primitive", 0));
        assert!(f.kind.to_string().contains("accessor 9"), "{}", f.kind);
        // Vertex index out of range.
        let mut d2 = Doc::default();
        d2.floats(&TRI, "VEC3");
        d2.indices(&[0, 1, 3], 5123);
        let f = fail_gltf(&d2.gltf(rest.clone()));
        assert_eq!(f.at, at("accessor", 1));
        assert!(f.kind.to_string().contains("index 2 is 3"), "{}", f.kind);
        // Count beyond the buffer view.
        let mut d3 = Doc::default();
        d3.floats(&TRI, "VEC3");
        d3.indices(&[0, 1, 2], 5123);
        d3.accessors[0]["count"] = json!(4);
        let f = fail_gltf(&d3.gltf(rest.clone()));
        assert!(matches!(f.kind, LoadErrorKind::Truncated(_)));
        assert_eq!(f.at, at("accessor", 0));
        // A count that overflows the arithmetic.
        d3.accessors[0]["count"] = json!(u64::MAX);
        assert!(matches!(
            fail_gltf(&d3.gltf(rest.clone())).kind,
            LoadErrorKind::Truncated(_)
        ));
        // Stride smaller than an element, and a stride that runs past the end.
        let mut d4 = Doc::default();
        d4.floats(&TRI, "VEC3");
        d4.indices(&[0, 1, 2], 5123);
        d4.views[0]["byteStride"] = json!(8);
        let f = fail_gltf(&d4.gltf(rest.clone()));
        assert_eq!(f.at, at("bufferView", 0));
        d4.views[0]["byteStride"] = json!(16);
        let f = fail_gltf(&d4.gltf(rest.clone()));
        assert!(matches!(f.kind, LoadErrorKind::Truncated(_)), "{}", f.kind);
        // A buffer view beyond its buffer.
        let mut d5 = Doc::default();
        d5.floats(&TRI, "VEC3");
        d5.indices(&[0, 1, 2], 5123);
        d5.views[1]["byteLength"] = json!(600);
        let f = fail_gltf(&d5.gltf(rest.clone()));
        assert_eq!(f.at, at("bufferView", 1));
        // A buffer shorter than its byteLength.
        let mut j = d.json(
            rest.clone(),
            Some(format!("data:;base64,{}", base64(&d.bin[..20]))),
        );
        let f = fail_gltf(&serde_json::to_vec(&j).unwrap());
        assert!(matches!(f.kind, LoadErrorKind::Truncated(_)) && f.at == at("buffer", 0));
        // An external buffer when only bytes are given.
        j["buffers"][0]["uri"] = json!("scan%20data.bin");
        let f = fail_gltf(&serde_json::to_vec(&j).unwrap());
        assert!(f.kind.to_string().contains("`scan data.bin`"), "{}", f.kind);
        // A missing external buffer file.
        let dir = std::env::temp_dir();
        let f = parse_gltf(&serde_json::to_vec(&j).unwrap(), Some(&dir))
            .err()
            .unwrap();
        assert!(matches!(f.kind, LoadErrorKind::Io(_)));
        assert!(f.kind.to_string().contains("scan data.bin"), "{}", f.kind);
        // Wrong accessor type and component type.
        let mut d6 = Doc::default();
        d6.floats(&TRI, "VEC3");
        d6.indices(&[0, 1, 2], 5123);
        d6.accessors[0]["type"] = json!("MAT3");
        assert_eq!(fail_gltf(&d6.gltf(rest.clone())).at, at("accessor", 0));
        d6.accessors[0]["type"] = json!("VEC3");
        d6.accessors[0]["componentType"] = json!(5130);
        assert!(fail_gltf(&d6.gltf(rest)).kind.to_string().contains("5130"));
        // Not JSON, not glTF 2.
        assert!(matches!(
            fail_gltf(b"{\"asset\": ").kind,
            LoadErrorKind::Syntax(_)
        ));
        let f = fail_gltf(br#"{"asset": {"version": "1.0"}, "meshes": {}}"#);
        assert!(matches!(f.kind, LoadErrorKind::Unsupported(_)));
    }

    #[test]
    fn glb_container_errors() {
        let (d, rest) = triangle_doc(5123);
        let good = d.glb(rest);
        let e = |b: &[u8]| parse_glb(b, None).err().map(|f| (f.at, f.kind.to_string()));
        assert!(e(&good).is_none());
        let (at0, m) = e(&good[..good.len() - 4]).unwrap();
        assert_eq!(at0, Location::Byte(8));
        assert!(m.contains("declares"), "{m}");
        let mut v1 = good.clone();
        v1[4] = 1;
        assert!(e(&v1).unwrap().1.contains("version 1"));
        // The chunk length runs past the end.
        let mut long = good.clone();
        long[12..16].copy_from_slice(&100_000u32.to_le_bytes());
        assert_eq!(e(&long).unwrap().0, Location::Byte(12));
        // No BIN chunk for a buffer without uri.
        let (d, rest) = triangle_doc(5123);
        let json = serde_json::to_vec(&d.json(rest, None)).unwrap();
        assert!(e(&glb(&json, None)).unwrap().1.contains("BIN chunk"));
    }

    #[test]
    fn mutated_files_never_panic() {
        let (d, rest) = triangle_doc(5123);
        let glb_bytes = d.glb(rest.clone());
        let gltf_bytes = d.gltf(rest);
        for cut in 0..glb_bytes.len() {
            let _ = parse_glb(&glb_bytes[..cut], None);
        }
        let mut seed = 0x2545_f491_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        for _ in 0..3000 {
            let mut b = glb_bytes.clone();
            for _ in 0..1 + next() % 4 {
                let i = next() as usize % b.len();
                b[i] = next() as u8;
            }
            let _ = parse_glb(&b, None);
            let mut t = gltf_bytes.clone();
            let i = next() as usize % t.len();
            t[i] = b"0123456789-{}[],:\"e."[next() as usize % 20];
            let _ = parse_gltf(&t, None);
        }
    }

    #[test]
    fn hostile_numbers_in_the_json_never_panic() {
        // Every number of a document with a strip, a fan, sparse data, normals, colours
        // and a node hierarchy replaced by values near the edges of the ranges.
        let (mut d, _) = triangle_doc(5123);
        let nrm = d.floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0], "VEC3");
        let col = d.floats(&[1.0; 12], "VEC4");
        let sp_idx = d.view(&[1u8, 2], None);
        let sp_val = d.view(&[0u8; 24], None);
        d.accessors[0]["sparse"] = json!({"count": 2,
            "indices": {"bufferView": sp_idx, "componentType": 5121},
            "values": {"bufferView": sp_val}});
        let rest = json!({
            "meshes": [{"primitives": [
                {"attributes": {"POSITION": 0, "NORMAL": nrm, "COLOR_0": col}, "indices": 1},
                {"attributes": {"POSITION": 0, "NORMAL": nrm, "COLOR_0": col}, "indices": 1,
                 "mode": 5},
                {"attributes": {"POSITION": 0, "NORMAL": nrm, "COLOR_0": col}, "mode": 6}]}],
            "nodes": [{"mesh": 0, "children": [1], "scale": [1.0, 2.0, 3.0]},
                      {"mesh": 0, "rotation": [0.0, 1.0, 0.0, 1.0]}],
            "scenes": [{"nodes": [0]}],
        });
        let base = d.json(rest, Some(format!("data:;base64,{}", base64(&d.bin))));
        let mut paths = Vec::new();
        fn numbers(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
            match v {
                Value::Number(_) => out.push(path.clone()),
                Value::Array(a) => {
                    for (i, x) in a.iter().enumerate() {
                        path.push(i.to_string());
                        numbers(x, path, out);
                        path.pop();
                    }
                }
                Value::Object(m) => {
                    for (k, x) in m {
                        path.push(k.clone());
                        numbers(x, path, out);
                        path.pop();
                    }
                }
                _ => {}
            }
        }
        numbers(&base, &mut Vec::new(), &mut paths);
        assert!(paths.len() > 50, "{}", paths.len());
        let hostile = [
            json!(0),
            json!(1),
            json!(3),
            json!(7),
            json!(255),
            json!(65535),
            json!(4_294_967_295u64),
            json!(4_294_967_296u64),
            json!(u64::MAX),
            json!(-1),
            json!(0.5),
            json!(1e308),
            json!(5120),
            json!(5125),
        ];
        let mut parsed = 0;
        for p in &paths {
            for h in &hostile {
                let mut doc = base.clone();
                let mut slot = &mut doc;
                for k in p {
                    slot = match slot {
                        Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
                        other => &mut other[k.as_str()],
                    };
                }
                *slot = h.clone();
                let bytes = serde_json::to_vec(&doc).unwrap();
                if parse_gltf(&bytes, None).is_ok() {
                    parsed += 1;
                }
                let _ = parse_glb(&glb(&bytes, None), None);
            }
        }
        assert!(parsed > 0);
    }

    #[test]
    fn companions_lists_relative_files() {
        let doc = br#"{"asset": {"version": "2.0"},
            "buffers": [{"uri": "a%20b.bin", "byteLength": 1}, {"uri": "data:;base64,AA==",
                "byteLength": 1}, {"uri": "../up.bin", "byteLength": 1},
                {"uri": "http://x/y.bin", "byteLength": 1}],
            "images": [{"uri": "tex/t.jpg"}, {"bufferView": 0}]}"#;
        assert_eq!(
            companions(doc),
            vec![PathBuf::from("a b.bin"), PathBuf::from("tex/t.jpg")]
        );
        assert!(companions(b"not json").is_empty());
    }

    #[test]
    fn detection_helpers() {
        assert!(looks_like_gltf_json(b"\xEF\xBB\xBF  {\"asset\": {}}"));
        assert!(!looks_like_gltf_json(b"{\"type\": \"FeatureCollection\"}"));
        assert!(is_glb(b"glTF\x02\0\0\0"));
    }
}
