//! STL reading (ascii and binary) and writing.
//!
//! A binary STL is an 80-byte header, a little-endian `u32` triangle count and 50 bytes per
//! triangle (normal, three vertices as `f32`, a 16-bit attribute). It is recognised by its
//! size (`84 + 50 * count`), even when the header starts with `solid`. Vertices are welded by
//! exact position (bit pattern, with `-0.0` taken as `0.0`) in first-seen order, so
//! `positions` holds each distinct corner once.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::io::Write;

use glam::{DVec3, Vec3};

use super::text::{self, Tokens};
use super::{Fail, Format, LoadErrorKind, Location, PResult, Parsed, capped, fail};
use crate::mesh::Mesh;

/// Bytes per binary triangle record.
const RECORD: usize = 50;
/// Header plus count.
const PREFIX: usize = 84;

/// The triangle count a binary STL header declares, when there is a header.
fn declared_count(bytes: &[u8]) -> Option<u32> {
    let c: [u8; 4] = bytes.get(80..84)?.try_into().ok()?;
    Some(u32::from_le_bytes(c))
}

/// True when the size of `bytes` is exactly that of a binary STL with the declared count.
pub(crate) fn size_rule_holds(bytes: &[u8]) -> bool {
    declared_count(bytes)
        .is_some_and(|n| PREFIX as u64 + RECORD as u64 * u64::from(n) == bytes.len() as u64)
}

/// True when the text starts (after blanks) with the keyword `solid`.
pub(crate) fn starts_with_solid(bytes: &[u8]) -> bool {
    let t = text::strip_bom(bytes).trim_ascii_start();
    t.len() >= 5
        && t[..5].eq_ignore_ascii_case(b"solid")
        && t.get(5).is_none_or(|&c| text::is_blank(c))
}

/// A fast hasher for welding keys (not DoS resistant; the keys are coordinates).
#[derive(Default)]
struct WeldHasher(u64);

impl Hasher for WeldHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(26) ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
    fn write_u128(&mut self, v: u128) {
        self.write_u64(v as u64);
        self.write_u64((v >> 64) as u64);
        self.0 ^= self.0 >> 29;
    }
}

/// Welds corners into vertices by exact position.
struct Welder {
    map: HashMap<u128, u32, BuildHasherDefault<WeldHasher>>,
    positions: Vec<DVec3>,
}

impl Welder {
    fn new(capacity: usize) -> Self {
        Welder {
            map: HashMap::with_capacity_and_hasher(capacity, Default::default()),
            positions: Vec::with_capacity(capacity),
        }
    }

    fn vertex(&mut self, p: [f32; 3]) -> u32 {
        // `+ 0.0` turns -0.0 into 0.0 so that both weld.
        let key = u128::from((p[0] + 0.0).to_bits())
            | u128::from((p[1] + 0.0).to_bits()) << 32
            | u128::from((p[2] + 0.0).to_bits()) << 64;
        let next = self.positions.len() as u32;
        let positions = &mut self.positions;
        *self.map.entry(key).or_insert_with(|| {
            positions.push(DVec3::new(
                f64::from(p[0]),
                f64::from(p[1]),
                f64::from(p[2]),
            ));
            next
        })
    }
}

fn finish(
    welder: Welder,
    triangles: Vec<[u32; 3]>,
    format: Format,
    warnings: Vec<String>,
) -> Parsed {
    Parsed {
        mesh: Mesh {
            positions: welder.positions,
            triangles,
            ..Default::default()
        },
        format,
        warnings,
    }
}

fn f32_at(b: &[u8], off: usize) -> f32 {
    b.get(off..off + 4)
        .and_then(|s| s.try_into().ok())
        .map_or(f32::NAN, f32::from_le_bytes)
}

/// Parse a binary STL. The size must hold the declared count; extra bytes are a warning.
pub(crate) fn parse_binary(bytes: &[u8]) -> PResult<Parsed> {
    let Some(n) = declared_count(bytes) else {
        return Err(fail(
            Location::Byte(bytes.len() as u64),
            LoadErrorKind::Truncated(format!(
                "a binary STL needs an 84-byte header, the file has {} bytes",
                bytes.len()
            )),
        ));
    };
    let need = PREFIX as u64 + RECORD as u64 * u64::from(n);
    let have = bytes.len() as u64;
    let mut warnings = Vec::new();
    if have < need {
        let found = (have - PREFIX as u64) / RECORD as u64;
        return Err(fail(
            Location::Byte(PREFIX as u64 + found * RECORD as u64),
            LoadErrorKind::CountMismatch {
                what: "triangles".into(),
                declared: u64::from(n),
                found,
            },
        ));
    }
    if have > need {
        warnings.push(format!(
            "{} bytes after the last triangle ignored (from byte {need})",
            have - need
        ));
    }
    let n = n as usize;
    let data = &bytes[PREFIX..PREFIX + n * RECORD];
    let mut welder = Welder::new(n / 2 + 3);
    let mut triangles = Vec::with_capacity(n);
    for (i, rec) in data.chunks_exact(RECORD).enumerate() {
        let mut t = [0u32; 3];
        for (k, slot) in t.iter_mut().enumerate() {
            let o = 12 + 12 * k;
            let p = [f32_at(rec, o), f32_at(rec, o + 4), f32_at(rec, o + 8)];
            if !p.iter().all(|c| c.is_finite()) {
                return Err(fail(
                    Location::Element {
                        element: "facet".into(),
                        index: i as u64,
                    },
                    LoadErrorKind::NonFinite(format!(
                        "corner {k}: x = {}, y = {}, z = {}",
                        p[0], p[1], p[2]
                    )),
                ));
            }
            *slot = welder.vertex(p);
        }
        triangles.push(t);
    }
    Ok(finish(welder, triangles, Format::StlBinary, warnings))
}

fn syntax(line: u64, msg: String) -> Fail {
    fail(Location::Line(line), LoadErrorKind::Syntax(msg))
}

/// Expect the keyword `kw` as the next token.
fn expect(toks: &mut Tokens<'_>, kw: &str, facet: u64) -> PResult<()> {
    match toks.next_token() {
        Some(t) if t.eq_ignore_ascii_case(kw.as_bytes()) => Ok(()),
        Some(t) => Err(syntax(
            toks.line(),
            format!("expected `{kw}`, found `{}` (facet {facet})", text::show(t)),
        )),
        None => Err(fail(
            Location::Line(toks.line()),
            LoadErrorKind::Truncated(format!("the file ends inside facet {facet}, before `{kw}`")),
        )),
    }
}

fn coords(toks: &mut Tokens<'_>, what: &str, facet: u64) -> PResult<[f32; 3]> {
    let mut c = [0.0; 3];
    for slot in &mut c {
        let Some(t) = toks.next_token() else {
            return Err(fail(
                Location::Line(toks.line()),
                LoadErrorKind::Truncated(format!("the file ends inside facet {facet}")),
            ));
        };
        *slot = text::parse_f32(t).ok_or_else(|| {
            fail(
                Location::Line(toks.line()),
                LoadErrorKind::Value(format!(
                    "`{}` is not a number ({what} of facet {facet})",
                    text::show(t)
                )),
            )
        })?;
    }
    Ok(c)
}

/// Parse an ascii STL (`solid` ... `endsolid`, possibly several solids).
pub(crate) fn parse_ascii(bytes: &[u8]) -> PResult<Parsed> {
    let bytes = text::strip_bom(bytes);
    let mut toks = Tokens::new(bytes, 1);
    let mut warnings = Vec::new();
    let mut welder = Welder::new(capped(u64::MAX, bytes.len(), 600));
    let mut triangles = Vec::new();
    let mut corners: Vec<u32> = Vec::with_capacity(3);
    let mut facet = 0u64;
    let mut in_solid = false;
    let mut solids = 0;
    while let Some(tok) = toks.next_token() {
        let line = toks.line();
        if tok.eq_ignore_ascii_case(b"solid") {
            if in_solid {
                return Err(syntax(
                    line,
                    "`solid` inside a solid (missing `endsolid`)".into(),
                ));
            }
            in_solid = true;
            solids += 1;
            toks.skip_line();
        } else if tok.eq_ignore_ascii_case(b"endsolid") {
            if !in_solid {
                return Err(syntax(line, "`endsolid` without `solid`".into()));
            }
            in_solid = false;
            toks.skip_line();
        } else if tok.eq_ignore_ascii_case(b"facet") {
            if !in_solid {
                return Err(syntax(line, "`facet` outside a solid".into()));
            }
            expect(&mut toks, "normal", facet)?;
            coords(&mut toks, "normal", facet)?;
            expect(&mut toks, "outer", facet)?;
            expect(&mut toks, "loop", facet)?;
            corners.clear();
            loop {
                match toks.next_token() {
                    Some(t) if t.eq_ignore_ascii_case(b"vertex") => {
                        let vline = toks.line();
                        let c = coords(&mut toks, "vertex", facet)?;
                        let p = c;
                        if !p.iter().all(|v| v.is_finite()) {
                            return Err(fail(
                                Location::Line(vline),
                                LoadErrorKind::NonFinite(format!(
                                    "vertex {} {} {} of facet {facet}",
                                    c[0], c[1], c[2]
                                )),
                            ));
                        }
                        corners.push(welder.vertex(p));
                    }
                    Some(t) if t.eq_ignore_ascii_case(b"endloop") => break,
                    Some(t) => {
                        return Err(syntax(
                            toks.line(),
                            format!(
                                "expected `vertex` or `endloop`, found `{}` (facet {facet})",
                                text::show(t)
                            ),
                        ));
                    }
                    None => {
                        return Err(fail(
                            Location::Line(toks.line()),
                            LoadErrorKind::Truncated(format!(
                                "the file ends inside facet {facet}, before `endloop`"
                            )),
                        ));
                    }
                }
            }
            expect(&mut toks, "endfacet", facet)?;
            if corners.len() < 3 {
                return Err(fail(
                    Location::Element {
                        element: "facet".into(),
                        index: facet,
                    },
                    LoadErrorKind::TooFewIndices {
                        count: corners.len() as u64,
                    },
                ));
            }
            for w in corners[1..].windows(2) {
                triangles.push([corners[0], w[0], w[1]]);
            }
            facet += 1;
        } else {
            return Err(syntax(
                line,
                format!(
                    "expected `facet`, `endsolid` or `solid`, found `{}`",
                    text::show(tok)
                ),
            ));
        }
    }
    if in_solid {
        warnings.push(format!(
            "no `endsolid` after facet {}",
            facet.saturating_sub(1)
        ));
    }
    if solids > 1 {
        warnings.push(format!("{solids} solids merged into one mesh"));
    }
    Ok(finish(welder, triangles, Format::StlAscii, warnings))
}

/// Write `mesh` as binary STL (normals computed from the triangles, attribute 0).
pub fn write_binary<W: Write>(mut w: W, mesh: &Mesh, header: &str) -> std::io::Result<()> {
    let mut head = [0u8; 80];
    let hb = header.as_bytes();
    let k = hb.len().min(80);
    head[..k].copy_from_slice(&hb[..k]);
    w.write_all(&head)?;
    let n = u32::try_from(mesh.triangles.len())
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidInput, "too many triangles"))?;
    w.write_all(&n.to_le_bytes())?;
    let mut buf = Vec::with_capacity(RECORD * mesh.triangles.len().min(1 << 16));
    for t in &mesh.triangles {
        let p = corners_of(mesh, t)?;
        let nrm = face_normal(&p);
        for v in std::iter::once(nrm).chain(p.iter().map(|q| q.as_vec3())) {
            for c in v.to_array() {
                buf.extend_from_slice(&c.to_le_bytes());
            }
        }
        buf.extend_from_slice(&0u16.to_le_bytes());
        if buf.len() >= RECORD * (1 << 16) {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)?;
    w.flush()
}

/// Write `mesh` as ascii STL named `name`.
pub fn write_ascii<W: Write>(w: W, mesh: &Mesh, name: &str) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(w);
    writeln!(w, "solid {name}")?;
    for t in &mesh.triangles {
        let p = corners_of(mesh, t)?;
        let n = face_normal(&p);
        writeln!(w, "  facet normal {} {} {}", n.x, n.y, n.z)?;
        writeln!(w, "    outer loop")?;
        for q in p {
            let q = q.as_vec3();
            writeln!(w, "      vertex {} {} {}", q.x, q.y, q.z)?;
        }
        writeln!(w, "    endloop")?;
        writeln!(w, "  endfacet")?;
    }
    writeln!(w, "endsolid {name}")?;
    w.flush()
}

fn corners_of(mesh: &Mesh, t: &[u32; 3]) -> std::io::Result<[DVec3; 3]> {
    let get = |i: u32| {
        mesh.positions.get(i as usize).copied().ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("triangle refers to missing vertex {i}"),
            )
        })
    };
    Ok([get(t[0])?, get(t[1])?, get(t[2])?])
}

fn face_normal(p: &[DVec3; 3]) -> Vec3 {
    (p[1] - p[0])
        .cross(p[2] - p[0])
        .normalize_or_zero()
        .as_vec3()
}
