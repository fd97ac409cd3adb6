//! PLY reading (ascii, binary little- and big-endian) and PLY writing.
//!
//! The reader understands every scalar type of the format, vertex positions of any scalar
//! type, normals (`nx ny nz`), colours (`red green blue [alpha]`, also `diffuse_*`; integer
//! or float 0..1), texture coordinates (`u v`, `s t`, `texture_u texture_v`), faces
//! (`vertex_indices` or `vertex_index` lists of any length, fan triangulated) and triangle
//! strips (`tristrips` with `vertex_indices`, `-1` restarting a strip). Any other element or
//! property, scalar or list, is skipped (with a warning). Binary vertex records of fixed
//! size and faces that are all triangles are decoded in parallel.

use std::io::Write;

use glam::{DVec3, Vec2, Vec3};
use rayon::prelude::*;

use super::text::{self, Tokens};
use super::{Fail, Format, LoadErrorKind, Location, PResult, Parsed, capped, fail};
use crate::mesh::Mesh;

/// An extra per-vertex `float` property written after the standard ones.
pub struct VertexProperty<'a> {
    /// Property name in the header.
    pub name: &'a str,
    /// One value per vertex.
    pub values: &'a [f32],
}

/// The encoding of a PLY file's data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// `format ascii 1.0`
    Ascii,
    /// `format binary_little_endian 1.0`
    BinaryLe,
    /// `format binary_big_endian 1.0`
    BinaryBe,
}

impl Encoding {
    fn header_name(self) -> &'static str {
        match self {
            Encoding::Ascii => "ascii",
            Encoding::BinaryLe => "binary_little_endian",
            Encoding::BinaryBe => "binary_big_endian",
        }
    }

    fn format(self) -> Format {
        match self {
            Encoding::Ascii => Format::PlyAscii,
            Encoding::BinaryLe => Format::PlyBinaryLe,
            Encoding::BinaryBe => Format::PlyBinaryBe,
        }
    }
}

/// Write `mesh` as binary little-endian PLY: `x y z` as double, then `nx ny nz` (float),
/// `red green blue alpha` (uchar) when present, then the `extra` float properties in order,
/// and the faces as `list uchar int vertex_indices`. Output is deterministic byte for byte.
pub fn write_binary<W: Write>(
    w: W,
    mesh: &Mesh,
    comments: &[&str],
    extra: &[VertexProperty<'_>],
) -> std::io::Result<()> {
    write(w, mesh, Encoding::BinaryLe, comments, extra)
}

/// Write `mesh` as PLY in any [`Encoding`], with the layout of [`write_binary`]. Ascii output
/// prints every number in its shortest form that reads back to the same value.
pub fn write<W: Write>(
    mut w: W,
    mesh: &Mesh,
    encoding: Encoding,
    comments: &[&str],
    extra: &[VertexProperty<'_>],
) -> std::io::Result<()> {
    let n = mesh.positions.len();
    for p in extra {
        if p.values.len() != n {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "property {} has {} values for {} vertices",
                    p.name,
                    p.values.len(),
                    n
                ),
            ));
        }
    }
    let normals = mesh.normals.as_ref().filter(|v| v.len() == n);
    let colors = mesh.colors.as_ref().filter(|v| v.len() == n);
    let mut header = format!("ply\nformat {} 1.0\n", encoding.header_name());
    for c in comments {
        for line in c.lines() {
            header.push_str("comment ");
            header.push_str(line);
            header.push('\n');
        }
    }
    header.push_str(&format!(
        "element vertex {n}\nproperty double x\nproperty double y\nproperty double z\n"
    ));
    if normals.is_some() {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if colors.is_some() {
        header.push_str(
            "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n",
        );
    }
    for p in extra {
        header.push_str(&format!("property float {}\n", p.name));
    }
    header.push_str(&format!(
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.triangles.len()
    ));
    w.write_all(header.as_bytes())?;

    if encoding == Encoding::Ascii {
        return write_ascii_body(w, mesh, normals, colors, extra);
    }
    let be = encoding == Encoding::BinaryBe;
    let f64b = |v: f64| if be { v.to_be_bytes() } else { v.to_le_bytes() };
    let f32b = |v: f32| if be { v.to_be_bytes() } else { v.to_le_bytes() };
    let i32b = |v: i32| if be { v.to_be_bytes() } else { v.to_le_bytes() };

    let mut stride = 24;
    if normals.is_some() {
        stride += 12;
    }
    if colors.is_some() {
        stride += 4;
    }
    stride += 4 * extra.len();
    let mut buf = Vec::with_capacity(stride * n.min(1 << 16));
    for (i, p) in mesh.positions.iter().enumerate() {
        for c in p.to_array() {
            buf.extend_from_slice(&f64b(c));
        }
        if let Some(ns) = normals {
            for c in ns[i].to_array() {
                buf.extend_from_slice(&f32b(c));
            }
        }
        if let Some(cs) = colors {
            buf.extend_from_slice(&cs[i]);
        }
        for p in extra {
            buf.extend_from_slice(&f32b(p.values[i]));
        }
        if buf.len() >= stride * (1 << 16) {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    for t in &mesh.triangles {
        buf.push(3);
        for &i in t {
            buf.extend_from_slice(&i32b(i as i32));
        }
        if buf.len() >= 13 * (1 << 16) {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)?;
    w.flush()
}

fn write_ascii_body<W: Write>(
    w: W,
    mesh: &Mesh,
    normals: Option<&Vec<Vec3>>,
    colors: Option<&Vec<[u8; 4]>>,
    extra: &[VertexProperty<'_>],
) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(w);
    for (i, p) in mesh.positions.iter().enumerate() {
        write!(w, "{} {} {}", p.x, p.y, p.z)?;
        if let Some(ns) = normals {
            let v = ns[i];
            write!(w, " {} {} {}", v.x, v.y, v.z)?;
        }
        if let Some(cs) = colors {
            let c = cs[i];
            write!(w, " {} {} {} {}", c[0], c[1], c[2], c[3])?;
        }
        for p in extra {
            write!(w, " {}", p.values[i])?;
        }
        w.write_all(b"\n")?;
    }
    for t in &mesh.triangles {
        writeln!(w, "3 {} {} {}", t[0] as i32, t[1] as i32, t[2] as i32)?;
    }
    w.flush()
}

// ---------------------------------------------------------------------------------------
// Header

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn from_name(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_int(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: PropKind,
    /// Header line of the property.
    line: u64,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
    /// Header line of the element.
    line: u64,
}

#[derive(Debug)]
struct Header {
    encoding: Encoding,
    elements: Vec<Element>,
    /// Byte offset of the first data byte.
    data_start: usize,
    /// Line number of the first data line (ascii).
    data_line: u64,
}

fn header_err(line: u64, msg: impl Into<String>) -> Fail {
    fail(Location::Line(line), LoadErrorKind::Header(msg.into()))
}

fn parse_header(bytes: &[u8]) -> PResult<Header> {
    let mut pos = 0usize;
    let mut line_no = 0u64;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            let rest = &bytes[pos..];
            let last = rest.strip_suffix(b"\r").unwrap_or(rest);
            if last.trim_ascii() == b"end_header" {
                return finish_header(encoding, elements, bytes.len(), line_no + 2, line_no + 1);
            }
            return Err(header_err(
                line_no.max(1),
                "no `end_header` line: the header never ends",
            ));
        };
        let raw = &bytes[pos..pos + len];
        pos += len + 1;
        line_no += 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let line = String::from_utf8_lossy(raw);
        let mut words = line.split_ascii_whitespace();
        let keyword = words.next().unwrap_or("");
        if line_no == 1 {
            if keyword != "ply" {
                return Err(header_err(1, "the file does not start with `ply`"));
            }
            continue;
        }
        match keyword {
            "" | "comment" | "obj_info" => {}
            "format" => {
                let enc = match words.next() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::BinaryLe,
                    Some("binary_big_endian") => Encoding::BinaryBe,
                    other => {
                        return Err(header_err(
                            line_no,
                            format!(
                                "unknown format `{}` (expected ascii, binary_little_endian or \
                                 binary_big_endian)",
                                other.unwrap_or("")
                            ),
                        ));
                    }
                };
                match words.next() {
                    Some("1.0") | Some("1") => {}
                    v => {
                        return Err(header_err(
                            line_no,
                            format!("unsupported PLY version `{}`", v.unwrap_or("")),
                        ));
                    }
                }
                if encoding.is_some() {
                    return Err(header_err(line_no, "a second `format` line"));
                }
                encoding = Some(enc);
            }
            "element" => {
                let (Some(name), Some(count)) = (words.next(), words.next()) else {
                    return Err(header_err(line_no, "`element` needs a name and a count"));
                };
                let count: u64 = count.parse().map_err(|_| {
                    header_err(
                        line_no,
                        format!("element `{name}` has a bad count `{count}`"),
                    )
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                    line: line_no,
                });
            }
            "property" => {
                let Some(el) = elements.last_mut() else {
                    return Err(header_err(line_no, "`property` before any `element`"));
                };
                let words: Vec<&str> = words.collect();
                let kind;
                let name;
                if words.first() == Some(&"list") {
                    let [_, ctype, itype, pname] = words[..] else {
                        return Err(header_err(
                            line_no,
                            "`property list` needs a count type, an item type and a name",
                        ));
                    };
                    let count = scalar_type(ctype, line_no)?;
                    let item = scalar_type(itype, line_no)?;
                    if !count.is_int() {
                        return Err(header_err(
                            line_no,
                            format!(
                                "list `{pname}` has a count of type `{ctype}` (must be an integer type)"
                            ),
                        ));
                    }
                    kind = PropKind::List { count, item };
                    name = pname;
                } else {
                    let [ty, pname] = words[..] else {
                        return Err(header_err(line_no, "`property` needs a type and a name"));
                    };
                    kind = PropKind::Scalar(scalar_type(ty, line_no)?);
                    name = pname;
                }
                el.props.push(Property {
                    name: name.to_string(),
                    kind,
                    line: line_no,
                });
            }
            "end_header" => {
                return finish_header(encoding, elements, pos, line_no + 1, line_no);
            }
            other => {
                return Err(header_err(
                    line_no,
                    format!("unknown header keyword `{}`", text::show(other.as_bytes())),
                ));
            }
        }
    }
}

fn scalar_type(name: &str, line: u64) -> PResult<Scalar> {
    Scalar::from_name(name).ok_or_else(|| {
        header_err(
            line,
            format!("unknown scalar type `{}`", text::show(name.as_bytes())),
        )
    })
}

fn finish_header(
    encoding: Option<Encoding>,
    elements: Vec<Element>,
    data_start: usize,
    data_line: u64,
    end_line: u64,
) -> PResult<Header> {
    let Some(encoding) = encoding else {
        return Err(header_err(end_line, "no `format` line"));
    };
    Ok(Header {
        encoding,
        elements,
        data_start,
        data_line,
    })
}

// ---------------------------------------------------------------------------------------
// Roles of properties

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    X,
    Y,
    Z,
    Nx,
    Ny,
    Nz,
    R,
    G,
    B,
    A,
    U,
    V,
    /// The vertex index list of a face or a triangle strip.
    Indices,
    Skip,
}

const N_ROLES: usize = 12;

fn vertex_role(name: &str) -> Role {
    match name {
        "x" => Role::X,
        "y" => Role::Y,
        "z" => Role::Z,
        "nx" | "normal_x" => Role::Nx,
        "ny" | "normal_y" => Role::Ny,
        "nz" | "normal_z" => Role::Nz,
        "red" | "diffuse_red" | "r" => Role::R,
        "green" | "diffuse_green" | "g" => Role::G,
        "blue" | "diffuse_blue" | "b" => Role::B,
        "alpha" | "diffuse_alpha" | "a" => Role::A,
        "u" | "s" | "texture_u" | "texture_s" => Role::U,
        "v" | "t" | "texture_v" | "texture_t" => Role::V,
        _ => Role::Skip,
    }
}

/// How each vertex property is used, and which attribute groups are complete.
struct VertexLayout {
    roles: Vec<Role>,
    types: [Option<Scalar>; N_ROLES],
    normals: bool,
    colors: bool,
    alpha: bool,
    uvs: bool,
    ignored: Vec<String>,
}

fn vertex_layout(el: &Element) -> PResult<VertexLayout> {
    let mut types: [Option<Scalar>; N_ROLES] = [None; N_ROLES];
    let mut roles = Vec::with_capacity(el.props.len());
    let mut ignored = Vec::new();
    for p in &el.props {
        let mut role = vertex_role(&p.name);
        match p.kind {
            PropKind::Scalar(ty) if (role as usize) < N_ROLES => {
                let slot = &mut types[role as usize];
                if slot.is_some() {
                    // A second property for the same role (e.g. `s` after `u`): keep the first.
                    role = Role::Skip;
                    ignored.push(p.name.clone());
                } else {
                    *slot = Some(ty);
                }
            }
            PropKind::List { .. } if role != Role::Skip => {
                role = Role::Skip;
                ignored.push(p.name.clone());
            }
            _ => ignored.push(p.name.clone()),
        }
        roles.push(role);
    }
    let has = |r: Role| types[r as usize].is_some();
    if !(has(Role::X) && has(Role::Y) && has(Role::Z)) {
        return Err(header_err(
            el.line,
            "the vertex element lacks one of the properties x, y, z",
        ));
    }
    let normals = has(Role::Nx) && has(Role::Ny) && has(Role::Nz);
    let colors = has(Role::R) && has(Role::G) && has(Role::B);
    let uvs = has(Role::U) && has(Role::V);
    let mut partial = |ok: bool, group: [Role; 3]| {
        if !ok {
            for (r, p) in roles.iter_mut().zip(&el.props) {
                if group.contains(r) {
                    *r = Role::Skip;
                    ignored.push(p.name.clone());
                }
            }
        }
    };
    partial(normals, [Role::Nx, Role::Ny, Role::Nz]);
    partial(colors, [Role::R, Role::G, Role::B]);
    if !colors {
        partial(false, [Role::A, Role::A, Role::A]);
    }
    partial(uvs, [Role::U, Role::V, Role::V]);
    Ok(VertexLayout {
        roles,
        types,
        normals,
        colors,
        alpha: colors && has(Role::A),
        uvs,
        ignored,
    })
}

/// Convert a colour channel to 8 bits: integers as they are (16-bit scaled down), floats as
/// fractions of one.
fn channel(v: f64, ty: Option<Scalar>) -> u8 {
    let v = match ty {
        Some(Scalar::U16) => v / 257.0,
        Some(Scalar::F32) | Some(Scalar::F64) => v * 255.0,
        _ => v,
    };
    if v.is_nan() {
        0
    } else {
        v.round().clamp(0.0, 255.0) as u8
    }
}

/// Vertex attributes as they are read.
struct Vertices {
    positions: Vec<DVec3>,
    normals: Option<Vec<Vec3>>,
    colors: Option<Vec<[u8; 4]>>,
    uvs: Option<Vec<Vec2>>,
}

impl Vertices {
    fn with_capacity(layout: &VertexLayout, n: usize) -> Self {
        Vertices {
            positions: Vec::with_capacity(n),
            normals: layout.normals.then(|| Vec::with_capacity(n)),
            colors: layout.colors.then(|| Vec::with_capacity(n)),
            uvs: layout.uvs.then(|| Vec::with_capacity(n)),
        }
    }

    /// Add one vertex from its role values; `Err` names the non-finite coordinate.
    fn push(&mut self, vals: &[f64; N_ROLES], layout: &VertexLayout) -> Result<(), String> {
        let p = DVec3::new(
            vals[Role::X as usize],
            vals[Role::Y as usize],
            vals[Role::Z as usize],
        );
        if !p.is_finite() {
            return Err(nonfinite_message(p));
        }
        self.positions.push(p);
        if let Some(ns) = &mut self.normals {
            ns.push(normal_of(vals));
        }
        if let Some(cs) = &mut self.colors {
            cs.push(color_of(vals, layout));
        }
        if let Some(us) = &mut self.uvs {
            us.push(uv_of(vals));
        }
        Ok(())
    }
}

fn nonfinite_message(p: DVec3) -> String {
    format!("x = {}, y = {}, z = {}", p.x, p.y, p.z)
}

fn normal_of(vals: &[f64; N_ROLES]) -> Vec3 {
    Vec3::new(
        vals[Role::Nx as usize] as f32,
        vals[Role::Ny as usize] as f32,
        vals[Role::Nz as usize] as f32,
    )
}

fn color_of(vals: &[f64; N_ROLES], layout: &VertexLayout) -> [u8; 4] {
    let t = &layout.types;
    [
        channel(vals[Role::R as usize], t[Role::R as usize]),
        channel(vals[Role::G as usize], t[Role::G as usize]),
        channel(vals[Role::B as usize], t[Role::B as usize]),
        if layout.alpha {
            channel(vals[Role::A as usize], t[Role::A as usize])
        } else {
            255
        },
    ]
}

fn uv_of(vals: &[f64; N_ROLES]) -> Vec2 {
    Vec2::new(vals[Role::U as usize] as f32, vals[Role::V as usize] as f32)
}

/// Which element of the file plays which part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ElementUse {
    Vertex,
    Face,
    Strips,
    Skip,
}

/// Roles of the properties of a face or strip element (the index list, everything else
/// skipped); `None` when the element has no index list.
fn index_roles(el: &Element) -> PResult<Option<Vec<Role>>> {
    let mut found = false;
    let mut roles = Vec::with_capacity(el.props.len());
    for p in &el.props {
        let is_indices = !found && (p.name == "vertex_indices" || p.name == "vertex_index");
        if is_indices {
            match p.kind {
                PropKind::List { item, .. } if item.is_int() => {}
                PropKind::List { .. } => {
                    return Err(header_err(
                        p.line,
                        format!("`{}` of `{}` has a non-integer item type", p.name, el.name),
                    ));
                }
                PropKind::Scalar(_) => {
                    return Err(header_err(
                        p.line,
                        format!("`{}` of `{}` must be a list", p.name, el.name),
                    ));
                }
            }
            found = true;
            roles.push(Role::Indices);
        } else {
            roles.push(Role::Skip);
        }
    }
    Ok(found.then_some(roles))
}

// ---------------------------------------------------------------------------------------
// Reading

/// The faces read so far and how to check their indices.
struct Faces {
    triangles: Vec<[u32; 3]>,
    /// Number of vertices the indices may refer to.
    vertices: u64,
    scratch: Vec<u32>,
    dropped_strip_triangles: u64,
}

impl Faces {
    /// Check one vertex index (`-1` restarts a strip where `allow_restart`).
    fn check(&self, v: i64, allow_restart: bool) -> Result<u32, LoadErrorKind> {
        if allow_restart && v == -1 {
            return Ok(u32::MAX);
        }
        if v < 0 || v as u64 >= self.vertices {
            return Err(LoadErrorKind::IndexOutOfRange {
                index: v,
                vertices: self.vertices,
            });
        }
        Ok(v as u32)
    }

    /// Turn the indices in `scratch` into triangles: a fan for a face, a strip otherwise.
    fn emit(&mut self, strips: bool) -> Result<(), LoadErrorKind> {
        let s = &self.scratch;
        if !strips {
            if s.len() < 3 {
                return Err(LoadErrorKind::TooFewIndices {
                    count: s.len() as u64,
                });
            }
            let a = s[0];
            for w in s[1..].windows(2) {
                self.triangles.push([a, w[0], w[1]]);
            }
            return Ok(());
        }
        for run in s.split(|&i| i == u32::MAX) {
            for (j, w) in run.windows(3).enumerate() {
                let t = if j % 2 == 0 {
                    [w[0], w[1], w[2]]
                } else {
                    [w[1], w[0], w[2]]
                };
                if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                    self.dropped_strip_triangles += 1;
                } else {
                    self.triangles.push(t);
                }
            }
        }
        Ok(())
    }
}

/// Parse a whole PLY file.
pub(crate) fn parse(bytes: &[u8]) -> PResult<Parsed> {
    let header = parse_header(bytes)?;
    let mut warnings = Vec::new();

    // Decide what each element is for, and check the vertex element's layout up front.
    let mut uses = Vec::with_capacity(header.elements.len());
    let mut layout = None;
    let mut vertex_count = None;
    let mut face_roles = Vec::with_capacity(header.elements.len());
    let mut has_faces = false;
    for el in &header.elements {
        let mut u = ElementUse::Skip;
        let mut roles = None;
        match el.name.as_str() {
            "vertex" if vertex_count.is_none() => {
                let l = vertex_layout(el)?;
                if !l.ignored.is_empty() {
                    warnings.push(format!(
                        "ignored vertex properties: {}",
                        l.ignored.join(", ")
                    ));
                }
                layout = Some(l);
                vertex_count = Some(el.count);
                u = ElementUse::Vertex;
            }
            "face" | "tristrips" if !(el.name == "face" && has_faces) => {
                roles = index_roles(el)?;
                if roles.is_some() {
                    u = if el.name == "face" {
                        has_faces = true;
                        ElementUse::Face
                    } else {
                        ElementUse::Strips
                    };
                }
            }
            _ => {}
        }
        if u == ElementUse::Skip && el.count > 0 {
            warnings.push(format!(
                "skipped element `{}` ({} records)",
                el.name, el.count
            ));
        }
        uses.push(u);
        face_roles.push(roles);
    }
    let (Some(layout), Some(nverts)) = (layout, vertex_count) else {
        return Err(fail(
            Location::File,
            LoadErrorKind::Empty("the PLY header declares no vertex element".into()),
        ));
    };
    if nverts > u64::from(u32::MAX) {
        return Err(fail(
            Location::File,
            LoadErrorKind::Unsupported(format!("{nverts} vertices (at most 2^32 - 1)")),
        ));
    }

    let mut faces = Faces {
        triangles: Vec::new(),
        vertices: nverts,
        scratch: Vec::new(),
        dropped_strip_triangles: 0,
    };
    let mut vertices = None;
    let data = bytes.get(header.data_start..).unwrap_or(&[]);
    match header.encoding {
        Encoding::Ascii => {
            let mut toks = Tokens::new(data, header.data_line);
            for ((el, u), roles) in header.elements.iter().zip(&uses).zip(&face_roles) {
                match u {
                    ElementUse::Vertex => {
                        vertices = Some(ascii_vertices(&mut toks, el, &layout, data.len())?);
                    }
                    ElementUse::Face | ElementUse::Strips => {
                        let roles = roles.as_deref().unwrap_or(&[]);
                        ascii_faces(&mut toks, el, roles, *u == ElementUse::Strips, &mut faces)?;
                    }
                    ElementUse::Skip => ascii_skip(&mut toks, el)?,
                }
            }
            if toks.next_token().is_some() {
                warnings.push(format!(
                    "data after the last element ignored (from line {})",
                    toks.line()
                ));
            }
        }
        Encoding::BinaryLe | Encoding::BinaryBe => {
            let be = header.encoding == Encoding::BinaryBe;
            let mut cur = Cursor {
                data: bytes,
                pos: header.data_start,
                be,
            };
            for ((el, u), roles) in header.elements.iter().zip(&uses).zip(&face_roles) {
                match u {
                    ElementUse::Vertex => {
                        vertices = Some(binary_vertices(&mut cur, el, &layout)?);
                    }
                    ElementUse::Face | ElementUse::Strips => {
                        let roles = roles.as_deref().unwrap_or(&[]);
                        binary_faces(&mut cur, el, roles, *u == ElementUse::Strips, &mut faces)?;
                    }
                    ElementUse::Skip => binary_skip(&mut cur, el)?,
                }
            }
            let rest = bytes.len().saturating_sub(cur.pos);
            if rest > 0 {
                warnings.push(format!(
                    "{rest} bytes after the last element ignored (from byte {})",
                    cur.pos
                ));
            }
        }
    }
    if faces.dropped_strip_triangles > 0 {
        warnings.push(format!(
            "dropped {} degenerate triangles of triangle strips",
            faces.dropped_strip_triangles
        ));
    }
    let v = vertices.unwrap_or(Vertices {
        positions: Vec::new(),
        normals: None,
        colors: None,
        uvs: None,
    });
    let mut normals = v.normals;
    if let Some(ns) = &mut normals {
        let bad = ns.iter().filter(|n| !n.is_finite()).count();
        if bad > 0 {
            ns.iter_mut()
                .filter(|n| !n.is_finite())
                .for_each(|n| *n = Vec3::ZERO);
            warnings.push(format!("{bad} non-finite normals set to zero"));
        }
    }
    Ok(Parsed {
        mesh: Mesh {
            positions: v.positions,
            triangles: faces.triangles,
            normals,
            colors: v.colors,
            uvs: v.uvs,
        },
        format: header.encoding.format(),
        warnings,
    })
}

// ----- ascii

fn ascii_value(toks: &mut Tokens<'_>, ty: Scalar, el: &Element, index: u64) -> PResult<f64> {
    let Some(tok) = toks.next_token() else {
        return Err(ascii_eof(toks, el, index));
    };
    let v = match ty {
        Scalar::F64 => text::parse_f64(tok),
        // A `float` property holds the nearest f32, as in a binary file.
        Scalar::F32 => text::parse_f32(tok).map(f64::from),
        _ => text::parse_i64(tok).map(|v| v as f64),
    };
    v.ok_or_else(|| {
        fail(
            Location::Line(toks.line()),
            LoadErrorKind::Value(format!(
                "`{}` is not a number ({} {index})",
                text::show(tok),
                el.name
            )),
        )
    })
}

fn ascii_int(toks: &mut Tokens<'_>, el: &Element, index: u64, what: &str) -> PResult<i64> {
    let Some(tok) = toks.next_token() else {
        return Err(ascii_eof(toks, el, index));
    };
    text::parse_i64(tok).ok_or_else(|| {
        fail(
            Location::Line(toks.line()),
            LoadErrorKind::Value(format!(
                "`{}` is not an integer {what} ({} {index})",
                text::show(tok),
                el.name
            )),
        )
    })
}

fn ascii_eof(toks: &Tokens<'_>, el: &Element, index: u64) -> Fail {
    fail(
        Location::Line(toks.line()),
        LoadErrorKind::CountMismatch {
            what: format!("{} records", el.name),
            declared: el.count,
            found: index,
        },
    )
}

fn ascii_list_len(toks: &mut Tokens<'_>, el: &Element, index: u64) -> PResult<u64> {
    let n = ascii_int(toks, el, index, "list length")?;
    u64::try_from(n).map_err(|_| {
        fail(
            Location::Line(toks.line()),
            LoadErrorKind::Value(format!("negative list length {n} ({} {index})", el.name)),
        )
    })
}

fn ascii_vertices(
    toks: &mut Tokens<'_>,
    el: &Element,
    layout: &VertexLayout,
    available: usize,
) -> PResult<Vertices> {
    let mut out = Vertices::with_capacity(layout, capped(el.count, available, 2 * el.props.len()));
    let mut vals = [0.0f64; N_ROLES];
    for i in 0..el.count {
        let mut first_line = 0;
        for (p, role) in el.props.iter().zip(&layout.roles) {
            match p.kind {
                PropKind::Scalar(ty) => {
                    let v = ascii_value(toks, ty, el, i)?;
                    if first_line == 0 {
                        first_line = toks.line();
                    }
                    if let Some(slot) = vals.get_mut(*role as usize) {
                        *slot = v;
                    }
                }
                PropKind::List { item, .. } => {
                    let n = ascii_list_len(toks, el, i)?;
                    for _ in 0..n {
                        ascii_value(toks, item, el, i)?;
                    }
                }
            }
        }
        out.push(&vals, layout).map_err(|m| {
            fail(
                Location::Line(if first_line == 0 {
                    toks.line()
                } else {
                    first_line
                }),
                LoadErrorKind::NonFinite(format!("vertex {i}: {m}")),
            )
        })?;
    }
    Ok(out)
}

fn ascii_faces(
    toks: &mut Tokens<'_>,
    el: &Element,
    roles: &[Role],
    strips: bool,
    faces: &mut Faces,
) -> PResult<()> {
    for i in 0..el.count {
        for (p, role) in el.props.iter().zip(roles) {
            match p.kind {
                PropKind::Scalar(ty) => {
                    ascii_value(toks, ty, el, i)?;
                }
                PropKind::List { item, .. } => {
                    let n = ascii_list_len(toks, el, i)?;
                    if *role == Role::Indices {
                        // Index problems name the record (the face number), like binary files.
                        let at = || Location::Element {
                            element: el.name.clone(),
                            index: i,
                        };
                        faces.scratch.clear();
                        for _ in 0..n {
                            let v = ascii_int(toks, el, i, "vertex index")?;
                            let idx = faces.check(v, strips).map_err(|k| fail(at(), k))?;
                            faces.scratch.push(idx);
                        }
                        faces.emit(strips).map_err(|k| fail(at(), k))?;
                    } else {
                        for _ in 0..n {
                            ascii_value(toks, item, el, i)?;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

fn ascii_skip(toks: &mut Tokens<'_>, el: &Element) -> PResult<()> {
    for i in 0..el.count {
        for p in &el.props {
            match p.kind {
                PropKind::Scalar(ty) => {
                    ascii_value(toks, ty, el, i)?;
                }
                PropKind::List { item, .. } => {
                    let n = ascii_list_len(toks, el, i)?;
                    for _ in 0..n {
                        ascii_value(toks, item, el, i)?;
                    }
                }
            }
        }
    }
    Ok(())
}

// ----- binary

/// A position in the binary data, with its byte order.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    be: bool,
}

/// Read a scalar of type `ty` at the start of `b` (which holds at least its size).
#[inline]
fn read_at(b: &[u8], ty: Scalar, be: bool) -> Option<f64> {
    macro_rules! rd {
        ($t:ty, $n:expr) => {{
            let a: [u8; $n] = b.get(..$n)?.try_into().ok()?;
            if be {
                <$t>::from_be_bytes(a)
            } else {
                <$t>::from_le_bytes(a)
            }
        }};
    }
    Some(match ty {
        Scalar::I8 => f64::from(*b.first()? as i8),
        Scalar::U8 => f64::from(*b.first()?),
        Scalar::I16 => f64::from(rd!(i16, 2)),
        Scalar::U16 => f64::from(rd!(u16, 2)),
        Scalar::I32 => f64::from(rd!(i32, 4)),
        Scalar::U32 => f64::from(rd!(u32, 4)),
        Scalar::F32 => f64::from(rd!(f32, 4)),
        Scalar::F64 => rd!(f64, 8),
    })
}

/// Read an integer scalar at the start of `b`.
#[inline]
fn read_int_at(b: &[u8], ty: Scalar, be: bool) -> Option<i64> {
    macro_rules! rd {
        ($t:ty, $n:expr) => {{
            let a: [u8; $n] = b.get(..$n)?.try_into().ok()?;
            if be {
                <$t>::from_be_bytes(a)
            } else {
                <$t>::from_le_bytes(a)
            }
        }};
    }
    Some(match ty {
        Scalar::I8 => i64::from(*b.first()? as i8),
        Scalar::U8 => i64::from(*b.first()?),
        Scalar::I16 => i64::from(rd!(i16, 2)),
        Scalar::U16 => i64::from(rd!(u16, 2)),
        Scalar::I32 => i64::from(rd!(i32, 4)),
        Scalar::U32 => i64::from(rd!(u32, 4)),
        Scalar::F32 | Scalar::F64 => return None,
    })
}

impl Cursor<'_> {
    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    fn truncated(&self, el: &Element, index: u64, need: usize) -> Fail {
        fail(
            Location::Byte(self.pos as u64),
            LoadErrorKind::Truncated(format!(
                "{} {index} of {} needs {need} more bytes, {} are left",
                el.name,
                el.count,
                self.remaining()
            )),
        )
    }

    fn scalar(&mut self, ty: Scalar, el: &Element, index: u64) -> PResult<f64> {
        let b = self.data.get(self.pos..).unwrap_or(&[]);
        let v = read_at(b, ty, self.be).ok_or_else(|| self.truncated(el, index, ty.size()))?;
        self.pos += ty.size();
        Ok(v)
    }

    fn int(&mut self, ty: Scalar, el: &Element, index: u64) -> PResult<i64> {
        let b = self.data.get(self.pos..).unwrap_or(&[]);
        if b.len() < ty.size() {
            return Err(self.truncated(el, index, ty.size()));
        }
        let v = read_int_at(b, ty, self.be).ok_or_else(|| {
            fail(
                Location::Byte(self.pos as u64),
                LoadErrorKind::Value("integer expected".into()),
            )
        })?;
        self.pos += ty.size();
        Ok(v)
    }

    fn skip(&mut self, n: usize, el: &Element, index: u64) -> PResult<()> {
        if self.remaining() < n {
            return Err(self.truncated(el, index, n));
        }
        self.pos += n;
        Ok(())
    }

    /// Read a list length and check that its items fit in the data.
    fn list_len(
        &mut self,
        count: Scalar,
        item: Scalar,
        el: &Element,
        index: u64,
    ) -> PResult<usize> {
        let at = self.pos;
        let n = self.int(count, el, index)?;
        let n = usize::try_from(n).map_err(|_| {
            fail(
                Location::Byte(at as u64),
                LoadErrorKind::Value(format!("negative list length {n} ({} {index})", el.name)),
            )
        })?;
        match n.checked_mul(item.size()) {
            Some(bytes) if bytes <= self.remaining() => Ok(n),
            _ => Err(self.truncated(el, index, n.saturating_mul(item.size()))),
        }
    }
}

/// Size of one record when every list has `list_len` items; `None` for an impossible size.
fn fixed_stride(el: &Element, list_len: usize) -> usize {
    el.props
        .iter()
        .map(|p| match p.kind {
            PropKind::Scalar(t) => t.size(),
            PropKind::List { count, item } => count.size() + list_len * item.size(),
        })
        .sum()
}

fn count_mismatch(el: &Element, start: usize, stride: usize, available: usize) -> Fail {
    let found = (available / stride.max(1)) as u64;
    fail(
        Location::Byte((start + found as usize * stride) as u64),
        LoadErrorKind::CountMismatch {
            what: format!("{} records", el.name),
            declared: el.count,
            found,
        },
    )
}

/// Records per parallel work item.
const CHUNK: usize = 1 << 14;

/// Reads one PLY scalar type in one byte order; lets the hot loops be compiled per layout.
trait Reader {
    /// Bytes per value.
    const SIZE: usize;
    /// The value at `off` in `rec` (NaN when out of the record, which the callers rule out).
    fn f64_at(rec: &[u8], off: usize) -> f64;
    /// The value at `off` in `rec` as an integer (-1 when out of the record).
    fn i64_at(rec: &[u8], off: usize) -> i64;
}

macro_rules! reader {
    ($name:ident, $t:ty, $n:expr, $from:ident) => {
        struct $name;
        #[allow(clippy::unnecessary_cast)]
        impl Reader for $name {
            const SIZE: usize = $n;
            #[inline(always)]
            fn f64_at(rec: &[u8], off: usize) -> f64 {
                rec.get(off..off + $n)
                    .and_then(|b| <[u8; $n]>::try_from(b).ok())
                    .map_or(f64::NAN, |a| <$t>::$from(a) as f64)
            }
            #[inline(always)]
            fn i64_at(rec: &[u8], off: usize) -> i64 {
                rec.get(off..off + $n)
                    .and_then(|b| <[u8; $n]>::try_from(b).ok())
                    .map_or(-1, |a| <$t>::$from(a) as i64)
            }
        }
    };
}

reader!(RI8, i8, 1, from_le_bytes);
reader!(RU8, u8, 1, from_le_bytes);
reader!(RI16Le, i16, 2, from_le_bytes);
reader!(RI16Be, i16, 2, from_be_bytes);
reader!(RU16Le, u16, 2, from_le_bytes);
reader!(RU16Be, u16, 2, from_be_bytes);
reader!(RI32Le, i32, 4, from_le_bytes);
reader!(RI32Be, i32, 4, from_be_bytes);
reader!(RU32Le, u32, 4, from_le_bytes);
reader!(RU32Be, u32, 4, from_be_bytes);
reader!(RF32Le, f32, 4, from_le_bytes);
reader!(RF32Be, f32, 4, from_be_bytes);
reader!(RF64Le, f64, 8, from_le_bytes);
reader!(RF64Be, f64, 8, from_be_bytes);

/// Evaluate `$body` with the type alias `$R` naming the [`Reader`] for `$ty` and `$be`.
macro_rules! with_reader {
    ($ty:expr, $be:expr, |$R:ident| $body:expr) => {
        match ($ty, $be) {
            (Scalar::I8, _) => {
                type $R = RI8;
                $body
            }
            (Scalar::U8, _) => {
                type $R = RU8;
                $body
            }
            (Scalar::I16, false) => {
                type $R = RI16Le;
                $body
            }
            (Scalar::I16, true) => {
                type $R = RI16Be;
                $body
            }
            (Scalar::U16, false) => {
                type $R = RU16Le;
                $body
            }
            (Scalar::U16, true) => {
                type $R = RU16Be;
                $body
            }
            (Scalar::I32, false) => {
                type $R = RI32Le;
                $body
            }
            (Scalar::I32, true) => {
                type $R = RI32Be;
                $body
            }
            (Scalar::U32, false) => {
                type $R = RU32Le;
                $body
            }
            (Scalar::U32, true) => {
                type $R = RU32Be;
                $body
            }
            (Scalar::F32, false) => {
                type $R = RF32Le;
                $body
            }
            (Scalar::F32, true) => {
                type $R = RF32Be;
                $body
            }
            (Scalar::F64, false) => {
                type $R = RF64Le;
                $body
            }
            (Scalar::F64, true) => {
                type $R = RF64Be;
                $body
            }
        }
    };
}

/// Decode three same-typed fields of every fixed-size record (positions).
fn decode_dvec3<R: Reader>(block: &[u8], stride: usize, o: [usize; 3]) -> Vec<DVec3> {
    block
        .par_chunks_exact(stride)
        .with_min_len(CHUNK)
        .map(|r| DVec3::new(R::f64_at(r, o[0]), R::f64_at(r, o[1]), R::f64_at(r, o[2])))
        .collect()
}

/// Decode three same-typed fields of every fixed-size record as `f32` (normals).
fn decode_vec3<R: Reader>(block: &[u8], stride: usize, o: [usize; 3]) -> Vec<Vec3> {
    block
        .par_chunks_exact(stride)
        .with_min_len(CHUNK)
        .map(|r| {
            Vec3::new(
                R::f64_at(r, o[0]) as f32,
                R::f64_at(r, o[1]) as f32,
                R::f64_at(r, o[2]) as f32,
            )
        })
        .collect()
}

/// Marks a face the fast path cannot take (not a triangle, or an index out of range).
const NOT_FAST: [u32; 3] = [u32::MAX; 3];

/// Decode triangle records: count of type `C` at `off` (must be 3), then three `I` indices.
fn decode_triangles<C: Reader, I: Reader>(
    block: &[u8],
    stride: usize,
    off: usize,
    nverts: u64,
) -> Vec<[u32; 3]> {
    block
        .par_chunks_exact(stride)
        .with_min_len(CHUNK)
        .map(|r| {
            if C::i64_at(r, off) != 3 {
                return NOT_FAST;
            }
            let o = off + C::SIZE;
            let t = [
                I::i64_at(r, o),
                I::i64_at(r, o + I::SIZE),
                I::i64_at(r, o + 2 * I::SIZE),
            ];
            // Negative values become huge as u64 and fail the test too.
            if t.iter().all(|&v| (v as u64) < nverts) {
                t.map(|v| v as u32)
            } else {
                NOT_FAST
            }
        })
        .collect()
}

fn binary_vertices(cur: &mut Cursor<'_>, el: &Element, layout: &VertexLayout) -> PResult<Vertices> {
    let has_lists = el
        .props
        .iter()
        .any(|p| matches!(p.kind, PropKind::List { .. }));
    if has_lists {
        return binary_vertices_slow(cur, el, layout);
    }
    let stride = fixed_stride(el, 0);
    let start = cur.pos;
    let available = cur.remaining();
    let total = usize::try_from(el.count)
        .ok()
        .and_then(|n| n.checked_mul(stride))
        .filter(|&t| t <= available)
        .ok_or_else(|| count_mismatch(el, start, stride, available))?;
    let n = total / stride.max(1);
    let block = &cur.data[start..start + total];
    let be = cur.be;
    // Offsets and types of the used properties.
    let mut fields: [(usize, Scalar); N_ROLES] = [(0, Scalar::U8); N_ROLES];
    let mut off = 0;
    for (p, role) in el.props.iter().zip(&layout.roles) {
        if let PropKind::Scalar(t) = p.kind {
            if let Some(slot) = fields.get_mut(*role as usize) {
                *slot = (off, t);
            }
            off += t.size();
        }
    }
    let get = |rec: &[u8], r: Role| {
        let (o, t) = fields[r as usize];
        rec.get(o..).and_then(|b| read_at(b, t, be)).unwrap_or(0.0)
    };
    let rec = |i: usize| block.get(i * stride..(i + 1) * stride).unwrap_or(&[]);
    let field = |r: Role| fields[r as usize];
    let same_type = |a: Role, b: Role, c: Role| {
        let t = field(a).1;
        (field(b).1 == t && field(c).1 == t).then_some((t, [field(a).0, field(b).0, field(c).0]))
    };
    let positions: Vec<DVec3> = match same_type(Role::X, Role::Y, Role::Z) {
        Some((t, o)) => with_reader!(t, be, |R| decode_dvec3::<R>(block, stride, o)),
        None => (0..n)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| {
                let r = rec(i);
                DVec3::new(get(r, Role::X), get(r, Role::Y), get(r, Role::Z))
            })
            .collect(),
    };
    if let Some(i) = positions.par_iter().position_first(|p| !p.is_finite()) {
        return Err(fail(
            Location::Element {
                element: el.name.clone(),
                index: i as u64,
            },
            LoadErrorKind::NonFinite(nonfinite_message(positions[i])),
        ));
    }
    let normals = layout
        .normals
        .then(|| match same_type(Role::Nx, Role::Ny, Role::Nz) {
            Some((t, o)) => with_reader!(t, be, |R| decode_vec3::<R>(block, stride, o)),
            None => (0..n)
                .into_par_iter()
                .with_min_len(CHUNK)
                .map(|i| {
                    let r = rec(i);
                    Vec3::new(
                        get(r, Role::Nx) as f32,
                        get(r, Role::Ny) as f32,
                        get(r, Role::Nz) as f32,
                    )
                })
                .collect(),
        });
    let colors = layout.colors.then(|| {
        (0..n)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| {
                let r = rec(i);
                let mut vals = [0.0; N_ROLES];
                for role in [Role::R, Role::G, Role::B, Role::A] {
                    vals[role as usize] = get(r, role);
                }
                color_of(&vals, layout)
            })
            .collect()
    });
    let uvs = layout.uvs.then(|| {
        (0..n)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| {
                let r = rec(i);
                Vec2::new(get(r, Role::U) as f32, get(r, Role::V) as f32)
            })
            .collect()
    });
    cur.pos = start + total;
    Ok(Vertices {
        positions,
        normals,
        colors,
        uvs,
    })
}

fn binary_vertices_slow(
    cur: &mut Cursor<'_>,
    el: &Element,
    layout: &VertexLayout,
) -> PResult<Vertices> {
    let min_rec = fixed_stride(el, 0);
    let mut out = Vertices::with_capacity(layout, capped(el.count, cur.remaining(), min_rec));
    let mut vals = [0.0f64; N_ROLES];
    for i in 0..el.count {
        for (p, role) in el.props.iter().zip(&layout.roles) {
            match p.kind {
                PropKind::Scalar(ty) => {
                    let v = cur.scalar(ty, el, i)?;
                    if let Some(slot) = vals.get_mut(*role as usize) {
                        *slot = v;
                    }
                }
                PropKind::List { count, item } => {
                    let n = cur.list_len(count, item, el, i)?;
                    cur.skip(n * item.size(), el, i)?;
                }
            }
        }
        out.push(&vals, layout).map_err(|m| {
            fail(
                Location::Element {
                    element: el.name.clone(),
                    index: i,
                },
                LoadErrorKind::NonFinite(m),
            )
        })?;
    }
    Ok(out)
}

fn binary_faces(
    cur: &mut Cursor<'_>,
    el: &Element,
    roles: &[Role],
    strips: bool,
    faces: &mut Faces,
) -> PResult<()> {
    if !strips && binary_triangles_fast(cur, el, roles, faces) {
        return Ok(());
    }
    let min_rec = fixed_stride(el, 0);
    let want = capped(el.count, cur.remaining(), min_rec.max(1));
    faces.triangles.reserve(want);
    for i in 0..el.count {
        for (p, role) in el.props.iter().zip(roles) {
            match p.kind {
                PropKind::Scalar(ty) => cur.skip(ty.size(), el, i)?,
                PropKind::List { count, item } => {
                    let n = cur.list_len(count, item, el, i)?;
                    if *role != Role::Indices {
                        cur.skip(n * item.size(), el, i)?;
                        continue;
                    }
                    faces.scratch.clear();
                    let at = Location::Element {
                        element: el.name.clone(),
                        index: i,
                    };
                    for _ in 0..n {
                        let v = cur.int(item, el, i)?;
                        let idx = faces.check(v, strips).map_err(|k| fail(at.clone(), k))?;
                        faces.scratch.push(idx);
                    }
                    faces.emit(strips).map_err(|k| fail(at, k))?;
                }
            }
        }
    }
    Ok(())
}

/// Decode a face element in parallel when every face is a triangle. Returns false (and
/// leaves the cursor alone) when the layout or the data do not allow it; the general reader
/// then reads the element and reports any error precisely.
fn binary_triangles_fast(
    cur: &mut Cursor<'_>,
    el: &Element,
    roles: &[Role],
    faces: &mut Faces,
) -> bool {
    let mut pre = 0usize;
    let mut list = None;
    for (p, role) in el.props.iter().zip(roles) {
        match (p.kind, role) {
            (PropKind::List { count, item }, Role::Indices) => list = Some((pre, count, item)),
            (PropKind::List { .. }, _) => return false,
            (PropKind::Scalar(t), _) => {
                if list.is_none() {
                    pre += t.size();
                }
            }
        }
    }
    let Some((off, count_ty, item_ty)) = list else {
        return false;
    };
    let stride = fixed_stride(el, 3);
    let Some(total) = usize::try_from(el.count)
        .ok()
        .and_then(|n| n.checked_mul(stride))
        .filter(|&t| t <= cur.remaining())
    else {
        return false;
    };
    let n = total / stride.max(1);
    let block = &cur.data[cur.pos..cur.pos + total];
    let be = cur.be;
    let nverts = faces.vertices;
    let tris: Vec<[u32; 3]> = if count_ty == Scalar::U8 {
        with_reader!(item_ty, be, |I| decode_triangles::<RU8, I>(
            block, stride, off, nverts
        ))
    } else {
        let cs = count_ty.size();
        let is = item_ty.size();
        (0..n)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| {
                let decode = || {
                    let r = block.get(i * stride + off..(i + 1) * stride)?;
                    if read_int_at(r, count_ty, be)? != 3 {
                        return None;
                    }
                    let mut t = [0u32; 3];
                    for (k, slot) in t.iter_mut().enumerate() {
                        let v = read_int_at(r.get(cs + k * is..)?, item_ty, be)?;
                        if v < 0 || v as u64 >= nverts {
                            return None;
                        }
                        *slot = v as u32;
                    }
                    Some(t)
                };
                decode().unwrap_or(NOT_FAST)
            })
            .collect()
    };
    if tris.len() != n || tris.par_iter().any(|t| *t == NOT_FAST) {
        return false;
    }
    if faces.triangles.is_empty() {
        faces.triangles = tris;
    } else {
        faces.triangles.extend_from_slice(&tris);
    }
    cur.pos += total;
    true
}

fn binary_skip(cur: &mut Cursor<'_>, el: &Element) -> PResult<()> {
    let has_lists = el
        .props
        .iter()
        .any(|p| matches!(p.kind, PropKind::List { .. }));
    if !has_lists {
        let stride = fixed_stride(el, 0);
        let start = cur.pos;
        let available = cur.remaining();
        let total = usize::try_from(el.count)
            .ok()
            .and_then(|n| n.checked_mul(stride))
            .filter(|&t| t <= available)
            .ok_or_else(|| count_mismatch(el, start, stride, available))?;
        cur.pos += total;
        return Ok(());
    }
    for i in 0..el.count {
        for p in &el.props {
            match p.kind {
                PropKind::Scalar(ty) => cur.skip(ty.size(), el, i)?,
                PropKind::List { count, item } => {
                    let n = cur.list_len(count, item, el, i)?;
                    cur.skip(n * item.size(), el, i)?;
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(s: &str) -> PResult<Parsed> {
        parse(s.as_bytes())
    }

    #[test]
    fn ascii_quad_and_strip() {
        let p = parse_str(
            "ply\r\nformat ascii 1.0\r\nelement vertex 4\r\nproperty float x\r\nproperty float y\r\n\
             property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\n\
             element tristrips 1\r\nproperty list int int vertex_indices\r\nend_header\r\n\
             0 0 0\r\n1 0 0\r\n1 1 0\r\n0 1 0\r\n4 0 1 2 3\r\n6 0 1 3 2 -1 0\r\n",
        )
        .unwrap();
        assert_eq!(
            p.mesh.triangles,
            vec![[0, 1, 2], [0, 2, 3], [0, 1, 3], [3, 1, 2]]
        );
        assert_eq!(p.format, Format::PlyAscii);
    }

    #[test]
    fn header_errors_name_lines() {
        let e =
            parse_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n")
                .unwrap_err();
        assert_eq!(e.at, Location::Line(4));
        assert!(matches!(e.kind, LoadErrorKind::Header(_)));
    }

    #[test]
    fn writer_le_layout_is_stable() {
        let mesh = Mesh {
            positions: vec![DVec3::new(1.0, 2.0, 3.0)],
            triangles: vec![[0, 0, 0]],
            ..Default::default()
        };
        let mut out = Vec::new();
        write_binary(&mut out, &mesh, &["hi"], &[]).unwrap();
        let head = b"ply\nformat binary_little_endian 1.0\ncomment hi\nelement vertex 1\n\
property double x\nproperty double y\nproperty double z\nelement face 1\n\
property list uchar int vertex_indices\nend_header\n";
        assert_eq!(&out[..head.len()], &head[..]);
        assert_eq!(out.len(), head.len() + 24 + 13);
        assert_eq!(&out[head.len()..head.len() + 8], &1.0f64.to_le_bytes());
        assert_eq!(out[head.len() + 24], 3);
    }
}
