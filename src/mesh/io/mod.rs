//! Reading scan files into a [`Mesh`] in millimetres, and writing meshes.
//!
//! Formats are recognised by content first (PLY magic, binary STL size rule, `solid` +
//! `facet`, OBJ statements), by extension second. Every reader is our own code, written to
//! never panic on any input: lying header counts, truncated data, garbage bytes, non-finite
//! numbers and out-of-range indices all come back as a [`LoadError`] naming the file, the
//! place (line, byte offset or element record) and what is wrong.
//!
//! - PLY ([`ply`]): ascii and binary (both byte orders), every scalar type, polygons (fan
//!   triangulated), triangle strips, normals, colours, texture coordinates, unknown elements
//!   and properties skipped. Binary vertex and triangle blocks are decoded in parallel.
//! - OBJ ([`obj`]): `v` (optionally with colour), `vt`, `vn`, `f` with every index form
//!   including negative ones, polygons fan triangulated. Positions are the file's `v` records
//!   in order. Material libraries and their textures are checked and reported as warnings.
//! - STL ([`stl`]): ascii and binary; vertices are welded by exact position.
//! - glTF 2.0 ([`gltf`]): `.gltf` (external or `data:` buffers) and `.glb`; the scene graph
//!   with node transforms, triangles, strips, fans (points when there are no triangles),
//!   normals, colours and texture coordinates. glTF is in metres by specification, so a glTF
//!   scan is read as metres unless a unit is given (not guessed). Draco and meshopt
//!   compressed files are an error saying how to convert them.
//!
//! [`load`] reads a file, [`load_bytes`] parses bytes already in memory; both compute the
//! sha256 of the bytes (in parallel with parsing) and convert to millimetres. Only [`load`]
//! reads the external buffer files of a `.gltf`.

pub mod gltf;
pub mod obj;
pub mod ply;
pub mod stl;
mod text;

use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest, Sha256};

use super::{Mesh, Units};

/// File format (and encoding) of a scan as read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// PLY, `format ascii 1.0`.
    PlyAscii,
    /// PLY, `format binary_little_endian 1.0`.
    PlyBinaryLe,
    /// PLY, `format binary_big_endian 1.0`.
    PlyBinaryBe,
    /// Wavefront OBJ.
    Obj,
    /// STL, ascii (`solid` ... `endsolid`).
    StlAscii,
    /// STL, binary (80-byte header, triangle count, 50 bytes per triangle).
    StlBinary,
    /// glTF 2.0, JSON (`.gltf`).
    Gltf,
    /// glTF 2.0, binary container (`.glb`).
    Glb,
}

impl Format {
    /// Stable snake_case name used in JSON and in the catalogue.
    pub fn as_str(self) -> &'static str {
        match self {
            Format::PlyAscii => "ply_ascii",
            Format::PlyBinaryLe => "ply_binary_le",
            Format::PlyBinaryBe => "ply_binary_be",
            Format::Obj => "obj",
            Format::StlAscii => "stl_ascii",
            Format::StlBinary => "stl_binary",
            Format::Gltf => "gltf",
            Format::Glb => "glb",
        }
    }

    /// The usual file extension of the format (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            Format::PlyAscii | Format::PlyBinaryLe | Format::PlyBinaryBe => "ply",
            Format::Obj => "obj",
            Format::StlAscii | Format::StlBinary => "stl",
            Format::Gltf => "gltf",
            Format::Glb => "glb",
        }
    }

    /// The unit the format's specification fixes, if any (glTF: metres). A file of such a
    /// format is read in that unit unless [`LoadOptions::units`] says otherwise.
    pub fn specified_units(self) -> Option<Units> {
        match self {
            Format::Gltf | Format::Glb => Some(Units::M),
            _ => None,
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Options for [`load`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// The unit of the file's coordinates; `None` takes the unit the format specifies
    /// (glTF: metres) or else guesses it from the size.
    pub units: Option<Units>,
}

/// A scan file read into memory, converted to millimetres.
#[derive(Debug, Clone)]
pub struct Scan {
    /// The file the scan was read from (as given to [`load`]).
    pub path: PathBuf,
    /// The mesh in millimetres.
    pub mesh: Mesh,
    /// The format the file was read as.
    pub format: Format,
    /// sha256 of the file's bytes, lowercase hex.
    pub sha256: String,
    /// Size of the file in bytes.
    pub file_bytes: u64,
    /// The unit of the file's coordinates (given, fixed by the format, or guessed).
    pub units: Units,
    /// True when `units` was guessed from the size of the scan.
    pub units_guessed: bool,
    /// Non-fatal problems (a missing MTL or texture, skipped elements, ...).
    pub warnings: Vec<String>,
}

impl Scan {
    /// True when the scan has points but no faces (see [`Mesh::is_point_cloud`]).
    pub fn is_point_cloud(&self) -> bool {
        self.mesh.is_point_cloud()
    }
}

/// Where in a file a problem was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// Nowhere in particular (the whole file).
    File,
    /// 1-based line of a text file.
    Line(u64),
    /// Byte offset from the start of the file.
    Byte(u64),
    /// The `index`th (0-based) record of an element (`vertex`, `face`, `facet`, ...).
    Element {
        /// Name of the element (`vertex`, `face`, `tristrips`, `facet`).
        element: String,
        /// 0-based record number within the element.
        index: u64,
    },
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::File => Ok(()),
            Location::Line(l) => write!(f, "line {l}: "),
            Location::Byte(b) => write!(f, "byte {b}: "),
            Location::Element { element, index } => write!(f, "{element} {index}: "),
        }
    }
}

/// What went wrong reading a scan.
#[derive(Debug, thiserror::Error)]
pub enum LoadErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(#[from] std::io::Error),
    /// The content is not one of the formats sherd reads; says what was seen.
    #[error("unknown scan format ({0})")]
    UnknownFormat(String),
    /// A recognised format (or a part of one) sherd does not read (Draco-compressed glTF,
    /// ...).
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A PLY header (or an STL header) is malformed.
    #[error("malformed header: {0}")]
    Header(String),
    /// A text file does not follow the format's grammar.
    #[error("syntax error: {0}")]
    Syntax(String),
    /// The data ends before a record is complete.
    #[error("the file ends early: {0}")]
    Truncated(String),
    /// The header declares more records than the file holds.
    #[error("the header declares {declared} {what} but the file holds {found}")]
    CountMismatch {
        /// What is counted (`vertex records`, `triangles`, ...).
        what: String,
        /// The count the header declares.
        declared: u64,
        /// The number of complete records the file holds.
        found: u64,
    },
    /// A face refers to a vertex that does not exist (negative, zero in OBJ, or too large).
    #[error("vertex index {index} is out of range (the file has {vertices} vertices)")]
    IndexOutOfRange {
        /// The index as written in the file.
        index: i64,
        /// The number of vertices in the file.
        vertices: u64,
    },
    /// A face with fewer than three vertex indices.
    #[error("a face needs at least 3 vertex indices, this one has {count}")]
    TooFewIndices {
        /// The number of indices the face has.
        count: u64,
    },
    /// A coordinate is NaN or infinite.
    #[error("coordinate is not a finite number ({0})")]
    NonFinite(String),
    /// The file holds no vertices.
    #[error("the file holds no geometry ({0})")]
    Empty(String),
    /// A value that cannot be read as what it should be (a bad number, a negative count).
    #[error("bad value: {0}")]
    Value(String),
}

/// An error reading a scan: the file, where in it, and what.
#[derive(Debug, thiserror::Error)]
#[error("{}: {at}{kind}", path.display())]
pub struct LoadError {
    /// The file.
    pub path: PathBuf,
    /// Where in the file.
    pub at: Location,
    /// What went wrong (part of the message, so not also reported as a source: the message
    /// is said once).
    pub kind: LoadErrorKind,
}

impl LoadError {
    /// An error about `path`.
    pub fn new(path: &Path, at: Location, kind: LoadErrorKind) -> Self {
        LoadError {
            path: path.to_path_buf(),
            at,
            kind,
        }
    }
}

/// A parse failure before the file name is attached.
#[derive(Debug)]
pub(crate) struct Fail {
    pub(crate) at: Location,
    pub(crate) kind: LoadErrorKind,
}

/// Result of the format parsers.
pub(crate) type PResult<T> = Result<T, Fail>;

/// Shorthand for a [`Fail`].
pub(crate) fn fail(at: Location, kind: LoadErrorKind) -> Fail {
    Fail { at, kind }
}

/// What a format parser hands back: the mesh in file units, the format, warnings.
#[derive(Debug)]
pub(crate) struct Parsed {
    pub(crate) mesh: Mesh,
    pub(crate) format: Format,
    pub(crate) warnings: Vec<String>,
}

/// Read a scan file into a [`Scan`] (mesh in millimetres).
///
/// The format is recognised by content, then by extension. Units are `opts.units` or guessed
/// from the largest bounding-box extent ([`Units::guess_from_extent`]). A file with vertices
/// but no faces loads as a point cloud, with a warning.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Scan, LoadError> {
    let bytes = std::fs::read(path)
        .map_err(|e| LoadError::new(path, Location::File, LoadErrorKind::Io(e)))?;
    load_from(path, &bytes, opts, true)
}

/// Parse the bytes of a scan file already in memory.
///
/// `path` names the file in messages, gives the extension used when the content is
/// ambiguous, and is the folder in which an OBJ's material libraries are looked for. The
/// external buffer files of a `.gltf` are not read (a `.glb`, or a `.gltf` with `data:`
/// buffers, is complete in its bytes); a `.gltf` that needs one is an error naming it.
pub fn load_bytes(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Scan, LoadError> {
    load_from(path, bytes, opts, false)
}

/// [`load_bytes`], reading external glTF buffers beside `path` when `external` is set.
fn load_from(
    path: &Path,
    bytes: &[u8],
    opts: &LoadOptions,
    external: bool,
) -> Result<Scan, LoadError> {
    let (sha256, parsed) = rayon::join(|| sha256_hex(bytes), || parse(path, bytes, external));
    let Parsed {
        mut mesh,
        format,
        mut warnings,
    } = parsed.map_err(|f| LoadError::new(path, f.at, f.kind))?;
    let Some((lo, hi)) = mesh.bbox() else {
        return Err(LoadError::new(
            path,
            Location::File,
            LoadErrorKind::Empty(format!("no vertices in the {} file", format.extension())),
        ));
    };
    let extent = (hi - lo).max_element();
    let (units, units_guessed) = match (opts.units, format.specified_units()) {
        (Some(u), _) => (u, false),
        (None, Some(u)) => {
            if u == Units::M && extent > 10.0 {
                warnings.push(format!(
                    "the {format} format is in metres, which makes this scan {extent:.1} m \
                     across; if it was written in millimetres, load it with the unit mm"
                ));
            }
            (u, false)
        }
        (None, None) => (Units::guess_from_extent(extent), true),
    };
    mesh.scale(units.to_mm());
    if let Some(normals) = &mut mesh.normals {
        let rescaled = unit_normals(normals);
        if rescaled > 0 {
            warnings.push(format!(
                "{rescaled} of {} normals were not of unit length and were normalised",
                normals.len()
            ));
        }
    }
    if mesh.is_point_cloud() {
        warnings.push(format!(
            "point cloud: {} points, no faces",
            mesh.positions.len()
        ));
    }
    Ok(Scan {
        path: path.to_path_buf(),
        mesh,
        format,
        sha256,
        file_bytes: bytes.len() as u64,
        units,
        units_guessed,
        warnings,
    })
}

/// Scale normals whose length is off by more than 1e-5 to unit length (zero stays zero;
/// normals already of unit length are kept bit for bit); returns how many were rescaled.
fn unit_normals(normals: &mut [glam::Vec3]) -> usize {
    use rayon::prelude::*;
    normals
        .par_iter_mut()
        .with_min_len(1 << 14)
        .map(|n| {
            let len = n.length();
            if (len - 1.0).abs() > 1e-5 && len > 0.0 && len.is_finite() {
                *n /= len;
                1
            } else {
                0
            }
        })
        .sum()
}

/// Lowercase hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        s.push(char::from(HEX[usize::from(b >> 4)]));
        s.push(char::from(HEX[usize::from(b & 15)]));
    }
    s
}

const HEX: &[u8; 16] = b"0123456789abcdef";

/// The family of format recognised before parsing (PLY's encoding is in its header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Family {
    Ply,
    Obj,
    StlAscii,
    StlBinary,
    Gltf,
    Glb,
}

fn parse(path: &Path, bytes: &[u8], external: bool) -> PResult<Parsed> {
    let folder = || external.then(|| path.parent().unwrap_or(Path::new("")));
    match detect(path, bytes)? {
        Family::Gltf => gltf::parse_gltf(bytes, folder()),
        Family::Glb => gltf::parse_glb(bytes, folder()),
        Family::Ply => ply::parse(bytes),
        Family::Obj => obj::parse(bytes, path),
        Family::StlAscii => stl::parse_ascii(bytes),
        Family::StlBinary => stl::parse_binary(bytes),
    }
}

/// Recognise the format of `bytes` by content first, by `path`'s extension second.
fn detect(path: &Path, bytes: &[u8]) -> PResult<Family> {
    if bytes.is_empty() {
        return Err(fail(
            Location::File,
            LoadErrorKind::Empty("the file is empty".into()),
        ));
    }
    if bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n") {
        return Ok(Family::Ply);
    }
    if gltf::is_glb(bytes) {
        return Ok(Family::Glb);
    }
    if stl::size_rule_holds(bytes) {
        return Ok(Family::StlBinary);
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let sample = &bytes[..bytes.len().min(4096)];
    let textual = text::looks_textual(sample);
    if textual
        && stl::starts_with_solid(bytes)
        && (text::contains(&bytes[..bytes.len().min(1 << 16)], b"facet") || ext == "stl")
    {
        return Ok(Family::StlAscii);
    }
    if textual && obj::looks_like_obj(sample) {
        return Ok(Family::Obj);
    }
    if textual && gltf::looks_like_gltf_json(bytes) {
        return Ok(Family::Gltf);
    }
    if let Some(what) = known_unsupported(bytes) {
        return Err(fail(Location::File, LoadErrorKind::Unsupported(what)));
    }
    match ext.as_str() {
        "ply" => Ok(Family::Ply),
        "obj" if textual => Ok(Family::Obj),
        "stl" if textual && stl::starts_with_solid(bytes) => Ok(Family::StlAscii),
        "stl" => Ok(Family::StlBinary),
        "gltf" => Ok(Family::Gltf),
        "glb" => Ok(Family::Glb),
        _ => {
            let ext_note = if ext.is_empty() {
                "no extension".to_string()
            } else {
                format!("extension `.{ext}`")
            };
            Err(fail(
                Location::File,
                LoadErrorKind::UnknownFormat(format!("{ext_note}, content {}", describe(bytes))),
            ))
        }
    }
}

/// Recognise a few formats that are scans or images sherd does not read.
fn known_unsupported(bytes: &[u8]) -> Option<String> {
    let head = &bytes[..bytes.len().min(512)];
    if head.starts_with(b"\x89PNG") {
        return Some("this is a PNG image, not a scan".into());
    }
    if head.starts_with(b"\xff\xd8\xff") {
        return Some("this is a JPEG image, not a scan".into());
    }
    if head.starts_with(b"PK\x03\x04") {
        return Some("this is a ZIP archive (3MF or zipped scan?); unpack it first".into());
    }
    None
}

/// A short description of what the start of a file looks like, for error messages.
fn describe(bytes: &[u8]) -> String {
    let head = &bytes[..bytes.len().min(32)];
    if text::looks_textual(&bytes[..bytes.len().min(4096)]) {
        let line = head.split(|&b| b == b'\n').next().unwrap_or(head);
        let s: String = String::from_utf8_lossy(line)
            .chars()
            .filter(|c| !c.is_control())
            .collect();
        format!("is text starting with `{}`", s.trim())
    } else {
        let hex: Vec<String> = head.iter().take(8).map(|b| format!("{b:02x}")).collect();
        format!(
            "is binary data starting with {} ({} bytes)",
            hex.join(" "),
            bytes.len()
        )
    }
}

/// How many elements to reserve for `count` records when each takes at least `min_bytes`
/// of the `available` bytes: never more than the data can hold (header counts may lie).
pub(crate) fn capped(count: u64, available: usize, min_bytes: usize) -> usize {
    let most = available / min_bytes.max(1);
    usize::try_from(count).unwrap_or(usize::MAX).min(most)
}
