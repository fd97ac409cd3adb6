//! Wavefront OBJ reading and writing.
//!
//! Our own reader (tobj renumbers vertices by first use and reads `f32`): `positions` are
//! the file's `v` records in order, so `positions.len()` is the number of `v` lines. Faces
//! (`f`) take every index form (`v`, `v/vt`, `v//vn`, `v/vt/vn`, negative = relative) and
//! polygons are fan triangulated. Texture coordinates and normals are kept per position only
//! when they are consistent (every corner of a position uses the same value); otherwise they
//! are dropped with a warning. `v x y z r g b` colours are kept when every `v` has them.
//! `o`, `g`, `s`, `usemtl` are ignored; `mtllib` files and the textures they name are
//! checked, and a missing one is a warning. Free-form geometry, lines and points are skipped
//! with a warning. Line continuations (a backslash ending a line) are not supported.

use std::io::Write;
use std::path::Path;

use glam::{DVec3, Vec2, Vec3};

use super::text::{self, is_blank};
use super::{Fail, Format, LoadErrorKind, Location, PResult, Parsed, fail};
use crate::mesh::Mesh;

/// Statements that make a file look like OBJ.
const KEYWORDS: &[&[u8]] = &[
    b"v", b"vt", b"vn", b"vp", b"f", b"o", b"g", b"s", b"l", b"p", b"mtllib", b"usemtl",
];

/// Whether the first statements of `sample` are OBJ statements.
pub(crate) fn looks_like_obj(sample: &[u8]) -> bool {
    let sample = text::strip_bom(sample);
    let mut seen = 0;
    // The last line of the sample may be cut; look only at complete lines.
    let complete = match sample.iter().rposition(|&b| b == b'\n') {
        Some(i) if sample.len() >= 4093 => &sample[..i],
        _ => sample,
    };
    for (_, line) in text::lines(complete) {
        let line = line.trim_ascii();
        if line.is_empty() || line[0] == b'#' {
            continue;
        }
        let kw = text::words(line).next().unwrap_or(b"");
        if !KEYWORDS.contains(&kw) {
            return false;
        }
        seen += 1;
        if seen >= 16 {
            break;
        }
    }
    seen > 0
}

/// Corner attribute index meaning "none given".
const NONE: u32 = u32::MAX;
/// Corner attribute index meaning "given but invalid" (zero or before the first record).
const INVALID: u32 = u32::MAX - 1;

#[derive(Default)]
struct State {
    positions: Vec<DVec3>,
    colors: Vec<[u8; 4]>,
    texcoords: Vec<Vec2>,
    normals: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    /// Texture coordinate index per triangle corner, once any corner has one.
    tri_vt: Option<Vec<[u32; 3]>>,
    /// Normal index per triangle corner, once any corner has one.
    tri_vn: Option<Vec<[u32; 3]>>,
    /// `(line, index)` of positive position indices beyond the `v` records read so far.
    forward: Vec<(u64, i64)>,
    /// Scratch: corners of the current face.
    corners: Vec<[u32; 3]>,
    /// `v` records without colour (when others have one).
    v_without_color: u64,
    mtllibs: Vec<(u64, String)>,
    skipped: Vec<(u64, String)>,
    skipped_count: u64,
}

fn value_err(line: u64, msg: String) -> Fail {
    fail(Location::Line(line), LoadErrorKind::Value(msg))
}

/// Parse `n` numbers of a statement into `out`, returning how many there were (at most
/// `out.len()`).
fn numbers<'a>(
    words: &mut impl Iterator<Item = &'a [u8]>,
    out: &mut [f64],
    line: u64,
    what: &str,
) -> PResult<usize> {
    let mut k = 0;
    for w in words {
        if k == out.len() {
            break;
        }
        out[k] = text::parse_f64(w).ok_or_else(|| {
            value_err(
                line,
                format!(
                    "`{}` is not a number (in a `{what}` statement)",
                    text::show(w)
                ),
            )
        })?;
        k += 1;
    }
    Ok(k)
}

/// Split a face corner `v[/vt[/vn]]` into its (optional) integers.
fn corner_parts(tok: &[u8]) -> Option<(i64, Option<i64>, Option<i64>)> {
    let mut parts = tok.splitn(3, |&b| b == b'/');
    let v = text::parse_i64(parts.next()?)?;
    let opt = |p: Option<&[u8]>| -> Option<Option<i64>> {
        match p {
            None => Some(None),
            Some([]) => Some(None),
            Some(s) => text::parse_i64(s).map(Some),
        }
    };
    let vt = opt(parts.next())?;
    let vn = opt(parts.next())?;
    Some((v, vt, vn))
}

/// Resolve an attribute index (1-based or negative) against `count` records so far. Positive
/// indices are checked at the end (forward references are allowed).
fn attr_index(raw: Option<i64>, count: usize) -> u32 {
    match raw {
        None => NONE,
        Some(r) if r > 0 => u32::try_from(r - 1).unwrap_or(INVALID).min(INVALID),
        Some(r) if r < 0 => {
            let i = count as i64 + r;
            if i < 0 {
                INVALID
            } else {
                u32::try_from(i).unwrap_or(INVALID).min(INVALID)
            }
        }
        Some(_) => INVALID,
    }
}

impl State {
    fn face<'a>(&mut self, words: impl Iterator<Item = &'a [u8]>, line: u64) -> PResult<()> {
        self.corners.clear();
        let nv = self.positions.len();
        let mut any_vt = false;
        let mut any_vn = false;
        for w in words {
            let (v, vt, vn) = corner_parts(w).ok_or_else(|| {
                value_err(
                    line,
                    format!(
                        "`{}` is not a vertex reference (v, v/vt, v//vn or v/vt/vn)",
                        text::show(w)
                    ),
                )
            })?;
            let vi = if v > 0 {
                if v as u64 > nv as u64 {
                    self.forward.push((line, v));
                }
                u32::try_from(v - 1).map_err(|_| out_of_range(line, v, nv))?
            } else if v < 0 && nv as i64 + v >= 0 {
                (nv as i64 + v) as u32
            } else {
                return Err(out_of_range(line, v, nv));
            };
            let ti = attr_index(vt, self.texcoords.len());
            let ni = attr_index(vn, self.normals.len());
            any_vt |= ti != NONE;
            any_vn |= ni != NONE;
            self.corners.push([vi, ti, ni]);
        }
        if self.corners.len() < 3 {
            return Err(fail(
                Location::Line(line),
                LoadErrorKind::TooFewIndices {
                    count: self.corners.len() as u64,
                },
            ));
        }
        let before = self.triangles.len();
        if any_vt && self.tri_vt.is_none() {
            self.tri_vt = Some(vec![[NONE; 3]; before]);
        }
        if any_vn && self.tri_vn.is_none() {
            self.tri_vn = Some(vec![[NONE; 3]; before]);
        }
        let c0 = self.corners[0];
        for w in self.corners[1..].windows(2) {
            let (c1, c2) = (w[0], w[1]);
            self.triangles.push([c0[0], c1[0], c2[0]]);
            if let Some(t) = &mut self.tri_vt {
                t.push([c0[1], c1[1], c2[1]]);
            }
            if let Some(t) = &mut self.tri_vn {
                t.push([c0[2], c1[2], c2[2]]);
            }
        }
        Ok(())
    }

    fn statement(&mut self, kw: &[u8], rest: &[u8], line: u64) -> PResult<()> {
        let mut words = text::words(rest);
        match kw {
            b"v" => {
                let mut c = [0.0f64; 7];
                let k = numbers(&mut words, &mut c, line, "v")?;
                if k < 3 {
                    return Err(fail(
                        Location::Line(line),
                        LoadErrorKind::Syntax(format!("`v` needs 3 coordinates, found {k}")),
                    ));
                }
                let p = DVec3::new(c[0], c[1], c[2]);
                if !p.is_finite() {
                    return Err(fail(
                        Location::Line(line),
                        LoadErrorKind::NonFinite(format!(
                            "vertex {}: x = {}, y = {}, z = {}",
                            self.positions.len() + 1,
                            p.x,
                            p.y,
                            p.z
                        )),
                    ));
                }
                self.positions.push(p);
                if k >= 6 {
                    let ch = |v: f64| (v * 255.0).round().clamp(0.0, 255.0) as u8;
                    self.colors.push([ch(c[3]), ch(c[4]), ch(c[5]), 255]);
                } else {
                    self.v_without_color += 1;
                }
            }
            b"vt" => {
                let mut c = [0.0f64; 3];
                let k = numbers(&mut words, &mut c, line, "vt")?;
                if k < 1 {
                    return Err(fail(
                        Location::Line(line),
                        LoadErrorKind::Syntax("`vt` needs at least one coordinate".into()),
                    ));
                }
                self.texcoords.push(Vec2::new(c[0] as f32, c[1] as f32));
            }
            b"vn" => {
                let mut c = [0.0f64; 3];
                let k = numbers(&mut words, &mut c, line, "vn")?;
                if k < 3 {
                    return Err(fail(
                        Location::Line(line),
                        LoadErrorKind::Syntax(format!("`vn` needs 3 coordinates, found {k}")),
                    ));
                }
                self.normals
                    .push(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32));
            }
            b"f" | b"fo" => self.face(words, line)?,
            b"mtllib" => {
                let name = String::from_utf8_lossy(rest.trim_ascii()).into_owned();
                if !name.is_empty() {
                    self.mtllibs.push((line, name));
                }
            }
            b"o" | b"g" | b"s" | b"usemtl" | b"mg" | b"usemap" | b"maplib" | b"lod"
            | b"shadow_obj" | b"trace_obj" | b"bevel" | b"c_interp" | b"d_interp" => {}
            _ => {
                self.skipped_count += 1;
                if self.skipped.len() < 3 {
                    let k = String::from_utf8_lossy(kw).into_owned();
                    if !self.skipped.iter().any(|(_, s)| *s == k) {
                        self.skipped.push((line, k));
                    }
                }
            }
        }
        Ok(())
    }
}

fn out_of_range(line: u64, index: i64, vertices: usize) -> Fail {
    fail(
        Location::Line(line),
        LoadErrorKind::IndexOutOfRange {
            index,
            vertices: vertices as u64,
        },
    )
}

/// Parse an OBJ file; `path` locates material libraries.
pub(crate) fn parse(bytes: &[u8], path: &Path) -> PResult<Parsed> {
    let bytes = text::strip_bom(bytes);
    let mut st = State::default();
    let lines_guess = bytes.len() / 32;
    st.positions.reserve(lines_guess / 3);
    st.triangles.reserve(lines_guess / 2);
    for (idx, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = idx as u64 + 1;
        let mut i = 0;
        while i < line.len() && is_blank(line[i]) {
            i += 1;
        }
        let Some(&first) = line.get(i) else {
            continue;
        };
        if first == b'#' {
            continue;
        }
        let mut j = i;
        while j < line.len() && !is_blank(line[j]) {
            j += 1;
        }
        st.statement(&line[i..j], &line[j..], line_no)?;
    }
    let nv = st.positions.len();
    if let Some(&(line, index)) = st.forward.iter().find(|(_, i)| *i as u64 > nv as u64) {
        return Err(out_of_range(line, index, nv));
    }
    let mut warnings = Vec::new();
    if !st.skipped.is_empty() {
        let names: Vec<String> = st
            .skipped
            .iter()
            .map(|(l, k)| format!("`{k}` (line {l})"))
            .collect();
        warnings.push(format!(
            "{} statements not read (free-form geometry, lines, points or unknown): {}",
            st.skipped_count,
            names.join(", ")
        ));
    }
    let uvs = per_position(
        &st.texcoords,
        st.tri_vt.as_deref(),
        &st.triangles,
        nv,
        "texture coordinates",
        &mut warnings,
    );
    let mut normals = per_position(
        &st.normals,
        st.tri_vn.as_deref(),
        &st.triangles,
        nv,
        "normals",
        &mut warnings,
    );
    if st.triangles.is_empty() && !st.normals.is_empty() {
        if st.normals.len() == nv {
            // A point cloud written as `v` / `vn` pairs.
            normals = Some(std::mem::take(&mut st.normals));
        } else {
            warnings.push(format!(
                "{} normals for {nv} points without faces ignored",
                st.normals.len()
            ));
        }
    }
    let colors = if st.colors.is_empty() {
        None
    } else if st.v_without_color == 0 {
        Some(st.colors)
    } else {
        warnings.push(format!(
            "vertex colours dropped: {} of {nv} `v` records have none",
            st.v_without_color
        ));
        None
    };
    check_materials(path, &st.mtllibs, &mut warnings);
    Ok(Parsed {
        mesh: Mesh {
            positions: st.positions,
            triangles: st.triangles,
            normals,
            colors,
            uvs,
        },
        format: Format::Obj,
        warnings,
    })
}

/// One attribute value per position from the per-corner indices, when consistent.
fn per_position<T: Copy + Default + PartialEq>(
    values: &[T],
    corners: Option<&[[u32; 3]]>,
    triangles: &[[u32; 3]],
    positions: usize,
    what: &str,
    warnings: &mut Vec<String>,
) -> Option<Vec<T>> {
    let corners = corners?;
    let mut slot = vec![NONE; positions];
    for (t, c) in triangles.iter().zip(corners) {
        for k in 0..3 {
            let ci = c[k];
            if ci == NONE {
                warnings.push(format!("{what} dropped: some faces have none"));
                return None;
            }
            if ci as usize >= values.len() {
                warnings.push(format!(
                    "{what} dropped: a face refers to {what} record {} of {}",
                    if ci == INVALID { 0 } else { i64::from(ci) + 1 },
                    values.len()
                ));
                return None;
            }
            let s = slot.get_mut(t[k] as usize)?;
            if *s == NONE {
                *s = ci;
            } else if *s != ci && values.get(*s as usize) != values.get(ci as usize) {
                warnings.push(format!(
                    "{what} dropped: vertex {} has more than one (seams); sherd keeps one per vertex",
                    t[k] + 1
                ));
                return None;
            }
        }
    }
    Some(
        slot.iter()
            .map(|&s| values.get(s as usize).copied().unwrap_or_default())
            .collect(),
    )
}

/// Check that each `mtllib` exists and that the textures it names exist; warn otherwise.
fn check_materials(path: &Path, libs: &[(u64, String)], warnings: &mut Vec<String>) {
    let dir = path.parent().unwrap_or(Path::new(""));
    for (line, name) in libs {
        let file = resolve(dir, name);
        let Ok(bytes) = std::fs::read(&file) else {
            warnings.push(format!(
                "material library `{name}` (line {line}) not found next to the OBJ"
            ));
            continue;
        };
        let mut reader = std::io::BufReader::new(&bytes[..]);
        match tobj::load_mtl_buf(&mut reader) {
            Ok((materials, _)) => {
                let mtl_dir = file.parent().unwrap_or(dir);
                for m in &materials {
                    let maps = [
                        &m.ambient_texture,
                        &m.diffuse_texture,
                        &m.specular_texture,
                        &m.normal_texture,
                        &m.shininess_texture,
                        &m.dissolve_texture,
                    ];
                    for t in maps.into_iter().flatten() {
                        if !texture_exists(mtl_dir, t) {
                            warnings.push(format!(
                                "texture `{t}` of material `{}` (in `{name}`) not found",
                                m.name
                            ));
                        }
                    }
                }
            }
            Err(e) => warnings.push(format!("material library `{name}` cannot be read: {e}")),
        }
    }
}

fn resolve(dir: &Path, name: &str) -> std::path::PathBuf {
    let direct = dir.join(name);
    if direct.exists() {
        return direct;
    }
    dir.join(name.replace('\\', "/"))
}

/// A texture statement may carry options (`-s 1 1 1 tex.png`): try the whole text, then
/// its last word.
fn texture_exists(dir: &Path, t: &str) -> bool {
    resolve(dir, t).is_file()
        || t.split_ascii_whitespace()
            .last()
            .is_some_and(|last| resolve(dir, last).is_file())
}

/// Write `mesh` as OBJ: `v` (with `r g b` when it has colours), `vt` and `vn` when present
/// (one per vertex, same index), and `f` lines. Numbers are printed in their shortest form
/// that reads back to the same value.
pub fn write<W: Write>(w: W, mesh: &Mesh, comments: &[&str]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::with_capacity(1 << 16, w);
    for c in comments {
        for l in c.lines() {
            writeln!(w, "# {l}")?;
        }
    }
    let n = mesh.positions.len();
    let colors = mesh.colors.as_ref().filter(|c| c.len() == n);
    let uvs = mesh.uvs.as_ref().filter(|c| c.len() == n);
    let normals = mesh.normals.as_ref().filter(|c| c.len() == n);
    for (i, p) in mesh.positions.iter().enumerate() {
        write!(w, "v {} {} {}", p.x, p.y, p.z)?;
        if let Some(c) = colors {
            let c = c[i];
            let f = |v: u8| f32::from(v) / 255.0;
            write!(w, " {} {} {}", f(c[0]), f(c[1]), f(c[2]))?;
        }
        w.write_all(b"\n")?;
    }
    if let Some(uvs) = uvs {
        for t in uvs {
            writeln!(w, "vt {} {}", t.x, t.y)?;
        }
    }
    if let Some(ns) = normals {
        for v in ns {
            writeln!(w, "vn {} {} {}", v.x, v.y, v.z)?;
        }
    }
    let mut line = String::with_capacity(64);
    for t in &mesh.triangles {
        use std::fmt::Write as _;
        line.clear();
        line.push('f');
        for &i in t {
            let i = u64::from(i) + 1;
            match (uvs.is_some(), normals.is_some()) {
                (false, false) => write!(line, " {i}"),
                (true, false) => write!(line, " {i}/{i}"),
                (false, true) => write!(line, " {i}//{i}"),
                (true, true) => write!(line, " {i}/{i}/{i}"),
            }
            .map_err(std::io::Error::other)?;
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}
