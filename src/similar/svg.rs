//! Profile drawings read from SVG files.
//!
//! Archaeologists publish pottery as profile drawings: the wall section (a closed outline,
//! usually filled black) on one side of a vertical rotation axis, often with the axis drawn as
//! a dash-dot vertical line. [`parse_svg_profile`] turns such a drawing into a [`DrawnProfile`]
//! in the vessel's (r, z) half plane, so that published profiles and profiles of 3D scans can be
//! compared in one space.
//!
//! What is read: `path` (all commands, curves and arcs flattened adaptively to 1e-3 of the
//! drawing's size), `polyline`, `polygon`, `line`, `rect`, `circle` and `ellipse`, inside nested
//! `g`, `a`, `switch` and `svg` elements with their transforms and viewports. `defs`, `clipPath`,
//! `mask`, `symbol`, `text`, `metadata`, `title` and content with `display="none"` are skipped;
//! `use` references are not followed.
//!
//! How the drawing is interpreted:
//! - the section is the closed shape (polygon, rect, circle, ellipse, closed subpath, or a
//!   polyline or subpath whose ends meet within 0.5 % of the drawing's size) with the largest
//!   area; shapes smaller than 5 % of the drawing's size (dots, hatching) are ignored, and so is
//!   a closed shape less than half as large as an open curved line (a scale bar beside a profile
//!   line). Without a closed shape, the longest open line that is not straight is taken as an
//!   outer profile only: then `inner` is empty and `section` is that line, in file order;
//! - an outline that crosses itself (hand tracing) is untangled first by reconnecting each pair
//!   of crossing edges, which keeps every vertex;
//! - the axis is, in this order: the one given in [`SvgProfileParams::axis_x`]; a straight
//!   near-vertical line (within 2°, dash-dot pieces at one x merged) at least 40 % of the
//!   section's height long, not part of the section (the one nearest the section); the floor
//!   cut: the section's extreme x on the axis side where the outline ends in a roughly vertical
//!   cut (2 % to 60 % of the section's height, below the top tenth) that the floor and the base
//!   both approach within 25° of horizontal (measured 3 %–8 % and 5 %–15 % of the height away
//!   from the cut); otherwise it is assumed at the section's extreme x on the axis side, and the
//!   radii are not absolute;
//! - the side is the one the section's centroid lies on when the axis is known from a line or
//!   given, else [`SvgProfileParams::side`] or [`Side::Left`];
//! - the lip is the highest point (of a flat top, within 0.5 % of the height, the one farthest
//!   from the axis). When the outline meets the axis (within 2 % of the height), the outer wall
//!   runs from the lower end of the cut along the axis to the lip and the inner wall from the
//!   lip to the upper end. Otherwise (a sherd) the outline is split at its lowest point (the
//!   middle of a flat bottom face), and the outer wall is the side that a counter-clockwise
//!   outline in (r, z) runs up (for an outline that stays tangled: the side farther from the
//!   axis on average). The original vertices are kept;
//! - z points up (SVG's y points down), z = 0 at the section's lowest point; r is the distance
//!   from the axis on the section's side (points beyond the axis clipped to 0), in mm when the
//!   scale is known: from `width`/`height` in mm, cm, in, pt or pc with the `viewBox` and
//!   `preserveAspectRatio` of the root `<svg>` (px and bare numbers give no physical scale), or
//!   given.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Which side of the axis the section is drawn on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The section lies left of the axis (smaller x); the usual convention.
    Left,
    /// The section lies right of the axis (larger x).
    Right,
}

/// Where the axis position came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisSource {
    /// A vertical axis line drawn in the file.
    Line,
    /// The section's floor cut: the outline ends at the axis in a vertical cut.
    FloorCut,
    /// Given by the caller ([`SvgProfileParams::axis_x`]).
    Given,
    /// No axis known: assumed at the section's extreme x on the axis side.
    Assumed,
}

/// Parameters of [`parse_svg_profile`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SvgProfileParams {
    /// Millimetres per user unit of the SVG's root coordinate system; overrides the file's own
    /// units.
    pub scale_mm_per_unit: Option<f64>,
    /// The axis position in the SVG's root user units (after all transforms), if known.
    pub axis_x: Option<f64>,
    /// The side of the axis the section is on; `None` detects it (with an axis) or takes
    /// [`Side::Left`] when undecidable.
    pub side: Option<Side>,
}

/// A profile read from a drawing, in the vessel's (r, z) half plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrawnProfile {
    /// Outer wall (r, z): from the base centre (or the lowest preserved point) up to the lip.
    pub outer: Vec<[f64; 2]>,
    /// Inner wall (r, z): from the lip down to the floor centre (or the lowest preserved point).
    /// Empty when the drawing has no closed section, only an open line.
    pub inner: Vec<[f64; 2]>,
    /// The whole section outline (r, z), closed (first point not repeated), counter-clockwise.
    /// When the drawing has no closed section, the open line itself, in file order.
    pub section: Vec<[f64; 2]>,
    /// Millimetres per unit of r and z: `Some` when the scale is known (physical units in the
    /// file or given), `None` otherwise (then r, z are in the drawing's user units).
    pub mm_per_unit: Option<f64>,
    /// Where the axis position came from.
    pub axis: AxisSource,
    /// The side of the axis the section is drawn on.
    pub side: Side,
    /// The outer wall reaches the axis (a complete profile down to the base centre).
    pub reaches_axis: bool,
    /// The lip point (r, z).
    pub lip: [f64; 2],
    /// Human-readable notes on how the drawing was interpreted.
    pub notes: Vec<String>,
}

/// Errors of reading a profile drawing. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum SvgError {
    /// The file could not be read.
    #[error("{}: cannot read the file: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is empty (or whitespace only).
    #[error("{}: the file is empty", file.display())]
    Empty {
        /// The file.
        file: PathBuf,
    },
    /// The text is not well-formed XML.
    #[error("{}: not well-formed XML at line {line}, column {column}: {message}", file.display())]
    Xml {
        /// The file.
        file: PathBuf,
        /// Line (1-based).
        line: u32,
        /// Column (1-based).
        column: u32,
        /// The parser's message.
        message: String,
    },
    /// The XML document is not an SVG drawing.
    #[error("{}: not an SVG drawing: the root element is <{root}>", file.display())]
    NotSvg {
        /// The file.
        file: PathBuf,
        /// The root element's name.
        root: String,
    },
    /// An attribute could not be understood.
    #[error("{}: line {line}: <{element}> attribute `{attribute}`: {message}", file.display())]
    Attribute {
        /// The file.
        file: PathBuf,
        /// The element's name.
        element: String,
        /// The element's line (1-based).
        line: u32,
        /// The attribute's name.
        attribute: String,
        /// What is wrong.
        message: String,
    },
    /// Malformed path data in a `d` attribute.
    #[error(
        "{}: line {line}: <{element}> path data `d`, at character {position}: {message}",
        file.display()
    )]
    PathData {
        /// The file.
        file: PathBuf,
        /// The element's name.
        element: String,
        /// The element's line (1-based).
        line: u32,
        /// Position in the attribute value (1-based, in bytes).
        position: usize,
        /// What is wrong.
        message: String,
    },
    /// A coordinate is not finite (NaN or infinite, also after transforms).
    #[error("{}: line {line}: <{element}> has a non-finite coordinate", file.display())]
    NonFinite {
        /// The file.
        file: PathBuf,
        /// The element's name.
        element: String,
        /// The element's line (1-based).
        line: u32,
    },
    /// Elements nested too deeply to be read.
    #[error("{}: line {line}: elements nested deeper than {limit} levels", file.display())]
    TooDeep {
        /// The file.
        file: PathBuf,
        /// The line of the element that is too deep (1-based).
        line: u32,
        /// The nesting limit.
        limit: usize,
    },
    /// The drawing has no usable shape.
    #[error("{}: no profile found: {reason}", file.display())]
    NoShapes {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// A parameter is invalid.
    #[error("{}: invalid parameter: {message}", file.display())]
    Params {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Reads an SVG profile drawing from `path`, then interprets it as [`parse_svg_profile`] does.
pub fn read_svg_profile(path: &Path, params: &SvgProfileParams) -> Result<DrawnProfile, SvgError> {
    let bytes = std::fs::read(path).map_err(|source| SvgError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| SvgError::Io {
        file: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e.utf8_error()),
    })?;
    parse_svg_profile(&text, path, params)
}

/// Interprets the SVG text `text` (read from `file`, which is used in messages only) as a
/// profile drawing and returns the profile in the (r, z) half plane.
pub fn parse_svg_profile(
    text: &str,
    file: &Path,
    params: &SvgProfileParams,
) -> Result<DrawnProfile, SvgError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(SvgError::Empty {
            file: file.to_path_buf(),
        });
    }
    check_params(file, params)?;
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, opts).map_err(|e| {
        let pos = e.pos();
        SvgError::Xml {
            file: file.to_path_buf(),
            line: pos.row,
            column: pos.col,
            message: e.to_string(),
        }
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "svg" || !is_svg_ns(root) {
        return Err(SvgError::NotSvg {
            file: file.to_path_buf(),
            root: root.tag_name().name().to_string(),
        });
    }
    let mut reader = Reader {
        file,
        raw: Vec::new(),
    };
    let (root_ctm, file_mm) = reader.root_viewport(root)?;
    reader.walk_children(root, root_ctm, 1)?;
    let shapes = flatten_all(file, reader.raw)?;
    let mut notes = Vec::new();
    let mm_per_unit = match (params.scale_mm_per_unit, file_mm) {
        (Some(s), _) => {
            notes.push(format!("scale given: {s} mm per unit"));
            Some(s)
        }
        (None, Some(s)) => {
            notes.push(format!("scale from the file's units: {s} mm per unit"));
            Some(s)
        }
        (None, None) => {
            notes.push("scale unknown: r and z are in the drawing's user units".to_string());
            None
        }
    };
    interpret(file, &shapes, params, mm_per_unit, notes)
}

fn check_params(file: &Path, params: &SvgProfileParams) -> Result<(), SvgError> {
    if let Some(s) = params.scale_mm_per_unit
        && !(s.is_finite() && s > 0.0)
    {
        return Err(SvgError::Params {
            file: file.to_path_buf(),
            message: format!("scale_mm_per_unit must be finite and positive, not {s}"),
        });
    }
    if let Some(a) = params.axis_x
        && !a.is_finite()
    {
        return Err(SvgError::Params {
            file: file.to_path_buf(),
            message: format!("axis_x must be finite, not {a}"),
        });
    }
    Ok(())
}

const SVG_NS: &str = "http://www.w3.org/2000/svg";
const MAX_DEPTH: usize = 200;
const MM_PER_PX: f64 = 25.4 / 96.0;

type P = [f64; 2];

fn is_svg_ns(node: roxmltree::Node) -> bool {
    match node.tag_name().namespace() {
        None => true,
        Some(ns) => ns == SVG_NS,
    }
}

// ---------------------------------------------------------------------------------------------
// Affine transforms

/// x' = a x + c y + e, y' = b x + d y + f, stored as [a, b, c, d, e, f].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Affine([f64; 6]);

impl Affine {
    const IDENTITY: Affine = Affine([1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);

    fn translate(tx: f64, ty: f64) -> Affine {
        Affine([1.0, 0.0, 0.0, 1.0, tx, ty])
    }

    fn scale(sx: f64, sy: f64) -> Affine {
        Affine([sx, 0.0, 0.0, sy, 0.0, 0.0])
    }

    fn rotate_deg(angle: f64) -> Affine {
        let (s, c) = angle.to_radians().sin_cos();
        Affine([c, s, -s, c, 0.0, 0.0])
    }

    /// `self ∘ other`: applies `other` first.
    fn then_inner(self, other: Affine) -> Affine {
        let [a, b, c, d, e, f] = self.0;
        let [a2, b2, c2, d2, e2, f2] = other.0;
        Affine([
            a * a2 + c * b2,
            b * a2 + d * b2,
            a * c2 + c * d2,
            b * c2 + d * d2,
            a * e2 + c * f2 + e,
            b * e2 + d * f2 + f,
        ])
    }

    fn apply(&self, p: P) -> P {
        let [a, b, c, d, e, f] = self.0;
        [a * p[0] + c * p[1] + e, b * p[0] + d * p[1] + f]
    }
}

/// Parses a `transform` attribute value (a list of transform functions).
fn parse_transform(s: &str) -> Result<Affine, String> {
    let mut m = Affine::IDENTITY;
    let b = s.as_bytes();
    let mut i = 0;
    loop {
        while i < b.len() && (b[i].is_ascii_whitespace() || b[i] == b',') {
            i += 1;
        }
        if i >= b.len() {
            break;
        }
        let start = i;
        while i < b.len() && b[i].is_ascii_alphabetic() {
            i += 1;
        }
        let name = &s[start..i];
        if name.is_empty() {
            return Err(format!("expected a transform name at character {}", i + 1));
        }
        while i < b.len() && b[i].is_ascii_whitespace() {
            i += 1;
        }
        if i >= b.len() || b[i] != b'(' {
            return Err(format!("expected `(` after `{name}`"));
        }
        i += 1;
        let close = s[i..]
            .find(')')
            .map(|k| k + i)
            .ok_or_else(|| format!("missing `)` after `{name}(`"))?;
        let args = parse_number_list(&s[i..close]).map_err(|e| format!("in `{name}(...)`: {e}"))?;
        i = close + 1;
        let n = args.len();
        let bad = || format!("`{name}` takes a different number of arguments than {n}");
        let t = match name {
            "matrix" if n == 6 => Affine([args[0], args[1], args[2], args[3], args[4], args[5]]),
            "translate" if n == 1 => Affine::translate(args[0], 0.0),
            "translate" if n == 2 => Affine::translate(args[0], args[1]),
            "scale" if n == 1 => Affine::scale(args[0], args[0]),
            "scale" if n == 2 => Affine::scale(args[0], args[1]),
            "rotate" if n == 1 => Affine::rotate_deg(args[0]),
            "rotate" if n == 3 => Affine::translate(args[1], args[2])
                .then_inner(Affine::rotate_deg(args[0]))
                .then_inner(Affine::translate(-args[1], -args[2])),
            "skewX" if n == 1 => Affine([1.0, 0.0, args[0].to_radians().tan(), 1.0, 0.0, 0.0]),
            "skewY" if n == 1 => Affine([1.0, args[0].to_radians().tan(), 0.0, 1.0, 0.0, 0.0]),
            "matrix" | "translate" | "scale" | "rotate" | "skewX" | "skewY" => return Err(bad()),
            _ => return Err(format!("unknown transform `{name}`")),
        };
        m = m.then_inner(t);
    }
    if m.0.iter().any(|v| !v.is_finite()) {
        return Err("the transform is not finite".to_string());
    }
    Ok(m)
}

// ---------------------------------------------------------------------------------------------
// Numbers and lengths

/// Scans an SVG number at `b[i..]`; returns the value and the index after it.
fn scan_number(s: &str, i: usize) -> Option<(f64, usize)> {
    let b = s.as_bytes();
    let mut j = i;
    if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
        j += 1;
    }
    let int_start = j;
    while j < b.len() && b[j].is_ascii_digit() {
        j += 1;
    }
    let mut digits = j - int_start;
    if j < b.len() && b[j] == b'.' {
        j += 1;
        let frac_start = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        digits += j - frac_start;
    }
    if digits == 0 {
        return None;
    }
    if j < b.len() && (b[j] == b'e' || b[j] == b'E') {
        let mut k = j + 1;
        if k < b.len() && (b[k] == b'+' || b[k] == b'-') {
            k += 1;
        }
        let exp_start = k;
        while k < b.len() && b[k].is_ascii_digit() {
            k += 1;
        }
        // "1em"/"1ex" are units, not exponents.
        if k > exp_start {
            j = k;
        }
    }
    s[i..j].parse::<f64>().ok().map(|v| (v, j))
}

/// Parses a list of numbers separated by whitespace and/or commas.
fn parse_number_list(s: &str) -> Result<Vec<f64>, String> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    loop {
        while i < b.len() && (b[i].is_ascii_whitespace() || b[i] == b',') {
            i += 1;
        }
        if i >= b.len() {
            return Ok(out);
        }
        match scan_number(s, i) {
            Some((v, j)) => {
                out.push(v);
                i = j;
            }
            None => {
                let c = s[i..].chars().next().unwrap_or(' ');
                return Err(format!(
                    "expected a number at character {}, found `{c}`",
                    i + 1
                ));
            }
        }
    }
}

/// A length's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Unit {
    None,
    Px,
    Mm,
    Cm,
    In,
    Pt,
    Pc,
    Percent,
}

impl Unit {
    fn px_per_unit(self) -> f64 {
        match self {
            Unit::None | Unit::Px | Unit::Percent => 1.0,
            Unit::Mm => 96.0 / 25.4,
            Unit::Cm => 96.0 / 2.54,
            Unit::In => 96.0,
            Unit::Pt => 96.0 / 72.0,
            Unit::Pc => 16.0,
        }
    }

    fn is_physical(self) -> bool {
        matches!(self, Unit::Mm | Unit::Cm | Unit::In | Unit::Pt | Unit::Pc)
    }
}

fn parse_length(s: &str) -> Result<(f64, Unit), String> {
    let t = s.trim();
    let (v, j) = scan_number(t, 0).ok_or_else(|| format!("`{t}` is not a length"))?;
    let unit = match t[j..].trim() {
        "" => Unit::None,
        "px" => Unit::Px,
        "mm" => Unit::Mm,
        "cm" => Unit::Cm,
        "in" => Unit::In,
        "pt" => Unit::Pt,
        "pc" => Unit::Pc,
        "%" => Unit::Percent,
        u => return Err(format!("unsupported unit `{u}` in `{t}`")),
    };
    if !v.is_finite() {
        return Err(format!("`{t}` is not finite"));
    }
    Ok((v, unit))
}

// ---------------------------------------------------------------------------------------------
// Raw geometry: subpaths of lines and cubic Béziers in root user units

#[derive(Debug, Clone, Copy)]
enum Seg {
    Line(P),
    Cubic(P, P, P),
}

#[derive(Debug, Clone)]
struct RawSub {
    start: P,
    segs: Vec<Seg>,
    closed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Path,
    Polyline,
    Closed,
    Line,
}

#[derive(Debug, Clone)]
struct RawShape {
    subs: Vec<RawSub>,
    kind: Kind,
    element: String,
    line: u32,
}

/// Builds subpaths in local coordinates, storing them transformed to root user units.
struct Builder {
    m: Affine,
    subs: Vec<RawSub>,
    cur: Option<RawSub>,
}

impl Builder {
    fn new(m: Affine) -> Builder {
        Builder {
            m,
            subs: Vec::new(),
            cur: None,
        }
    }

    fn move_to(&mut self, p: P) {
        self.finish();
        self.cur = Some(RawSub {
            start: self.m.apply(p),
            segs: Vec::new(),
            closed: false,
        });
    }

    fn ensure(&mut self, from: P) -> &mut RawSub {
        let m = self.m;
        self.cur.get_or_insert_with(|| RawSub {
            start: m.apply(from),
            segs: Vec::new(),
            closed: false,
        })
    }

    fn line_to(&mut self, from: P, p: P) {
        let q = self.m.apply(p);
        self.ensure(from).segs.push(Seg::Line(q));
    }

    fn cubic_to(&mut self, from: P, c1: P, c2: P, p: P) {
        let (c1, c2, q) = (self.m.apply(c1), self.m.apply(c2), self.m.apply(p));
        self.ensure(from).segs.push(Seg::Cubic(c1, c2, q));
    }

    fn quad_to(&mut self, from: P, c: P, p: P) {
        let c1 = [
            from[0] + 2.0 / 3.0 * (c[0] - from[0]),
            from[1] + 2.0 / 3.0 * (c[1] - from[1]),
        ];
        let c2 = [
            p[0] + 2.0 / 3.0 * (c[0] - p[0]),
            p[1] + 2.0 / 3.0 * (c[1] - p[1]),
        ];
        self.cubic_to(from, c1, c2, p);
    }

    /// An elliptical arc (SVG endpoint parametrization), as cubics of at most 45°.
    #[allow(clippy::too_many_arguments)]
    fn arc_to(&mut self, from: P, rx: f64, ry: f64, phi_deg: f64, large: bool, sweep: bool, p: P) {
        if from == p {
            return;
        }
        let (mut rx, mut ry) = (rx.abs(), ry.abs());
        if rx == 0.0 || ry == 0.0 {
            self.line_to(from, p);
            return;
        }
        let (sin, cos) = phi_deg.to_radians().sin_cos();
        let dx2 = (from[0] - p[0]) / 2.0;
        let dy2 = (from[1] - p[1]) / 2.0;
        let x1 = cos * dx2 + sin * dy2;
        let y1 = -sin * dx2 + cos * dy2;
        let lambda = x1 * x1 / (rx * rx) + y1 * y1 / (ry * ry);
        if lambda > 1.0 {
            rx *= lambda.sqrt();
            ry *= lambda.sqrt();
        }
        let num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1;
        let den = rx * rx * y1 * y1 + ry * ry * x1 * x1;
        let mut coef = if den > 0.0 {
            (num / den).max(0.0).sqrt()
        } else {
            0.0
        };
        if large == sweep {
            coef = -coef;
        }
        let cxp = coef * rx * y1 / ry;
        let cyp = -coef * ry * x1 / rx;
        let cx = cos * cxp - sin * cyp + (from[0] + p[0]) / 2.0;
        let cy = sin * cxp + cos * cyp + (from[1] + p[1]) / 2.0;
        let angle = |u: P, v: P| (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1]);
        let u = [(x1 - cxp) / rx, (y1 - cyp) / ry];
        let v = [(-x1 - cxp) / rx, (-y1 - cyp) / ry];
        let theta1 = angle([1.0, 0.0], u);
        let mut dtheta = angle(u, v);
        if !sweep && dtheta > 0.0 {
            dtheta -= std::f64::consts::TAU;
        } else if sweep && dtheta < 0.0 {
            dtheta += std::f64::consts::TAU;
        }
        if !dtheta.is_finite() || !cx.is_finite() || !cy.is_finite() {
            self.line_to(from, p);
            return;
        }
        let n = (dtheta.abs() / std::f64::consts::FRAC_PI_4)
            .ceil()
            .clamp(1.0, 16.0) as usize;
        let step = dtheta / n as f64;
        let k = 4.0 / 3.0 * (step / 4.0).tan();
        let map = |u: f64, v: f64| -> P {
            [
                cx + rx * cos * u - ry * sin * v,
                cy + rx * sin * u + ry * cos * v,
            ]
        };
        let mut a = theta1;
        let mut start = from;
        for i in 0..n {
            let b = if i + 1 == n {
                theta1 + dtheta
            } else {
                a + step
            };
            let (sa, ca) = a.sin_cos();
            let (sb, cb) = b.sin_cos();
            let c1 = map(ca - k * sa, sa + k * ca);
            let c2 = map(cb + k * sb, sb - k * cb);
            let end = if i + 1 == n { p } else { map(cb, sb) };
            self.cubic_to(start, c1, c2, end);
            start = end;
            a = b;
        }
    }

    fn close(&mut self) {
        if let Some(sub) = self.cur.as_mut() {
            sub.closed = true;
        }
        self.finish();
    }

    fn finish(&mut self) {
        if let Some(sub) = self.cur.take()
            && !sub.segs.is_empty()
        {
            self.subs.push(sub);
        }
    }

    fn into_subs(mut self) -> Vec<RawSub> {
        self.finish();
        self.subs
    }
}

// ---------------------------------------------------------------------------------------------
// Path data

struct PathLexer<'a> {
    s: &'a str,
    i: usize,
}

impl PathLexer<'_> {
    fn skip_wsp(&mut self) {
        let b = self.s.as_bytes();
        while self.i < b.len() && b[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    fn skip_wsp_comma(&mut self) {
        self.skip_wsp();
        if self.s.as_bytes().get(self.i) == Some(&b',') {
            self.i += 1;
            self.skip_wsp();
        }
    }

    fn found(&self) -> String {
        match self.s[self.i..].chars().next() {
            Some(c) => format!("found `{c}`"),
            None => "found the end of the data".to_string(),
        }
    }

    fn number(&mut self) -> Result<f64, (usize, String)> {
        self.skip_wsp_comma();
        match scan_number(self.s, self.i) {
            Some((v, j)) => {
                if !v.is_finite() {
                    return Err((self.i + 1, "the number is not finite".to_string()));
                }
                self.i = j;
                Ok(v)
            }
            None => Err((self.i + 1, format!("expected a number, {}", self.found()))),
        }
    }

    fn flag(&mut self) -> Result<bool, (usize, String)> {
        self.skip_wsp_comma();
        match self.s.as_bytes().get(self.i) {
            Some(b'0') => {
                self.i += 1;
                Ok(false)
            }
            Some(b'1') => {
                self.i += 1;
                Ok(true)
            }
            _ => Err((
                self.i + 1,
                format!("expected an arc flag 0 or 1, {}", self.found()),
            )),
        }
    }

    fn at_number(&self) -> bool {
        let b = self.s.as_bytes();
        let mut j = self.i;
        while j < b.len() && (b[j].is_ascii_whitespace() || b[j] == b',') {
            j += 1;
        }
        matches!(b.get(j), Some(c) if c.is_ascii_digit() || matches!(c, b'.' | b'+' | b'-'))
    }
}

/// Parses path data into subpaths; errors carry the 1-based position and a message.
fn parse_path_data(d: &str, m: Affine) -> Result<Vec<RawSub>, (usize, String)> {
    let mut lx = PathLexer { s: d, i: 0 };
    let mut bld = Builder::new(m);
    let mut cur: P = [0.0, 0.0];
    let mut start: P = [0.0, 0.0];
    // The reflected control point for S (cubic) and T (quadratic).
    let mut last_c2: Option<P> = None;
    let mut last_q: Option<P> = None;
    let mut cmd: Option<u8> = None;
    let mut first = true;
    loop {
        lx.skip_wsp();
        let Some(&c) = d.as_bytes().get(lx.i) else {
            break;
        };
        let here = lx.i + 1;
        let this = if c.is_ascii_alphabetic() {
            lx.i += 1;
            c
        } else if let Some(prev) = cmd {
            if !lx.at_number() || prev.eq_ignore_ascii_case(&b'z') {
                return Err((here, format!("unexpected `{}`", c as char)));
            }
            match prev {
                b'M' => b'L',
                b'm' => b'l',
                p => p,
            }
        } else {
            return Err((
                here,
                "path data must start with a moveto (M or m)".to_string(),
            ));
        };
        if first && !this.eq_ignore_ascii_case(&b'm') {
            return Err((
                here,
                "path data must start with a moveto (M or m)".to_string(),
            ));
        }
        first = false;
        let rel = this.is_ascii_lowercase();
        let off = |p: P, cur: P| {
            if rel {
                [p[0] + cur[0], p[1] + cur[1]]
            } else {
                p
            }
        };
        let mut next_c2 = None;
        let mut next_q = None;
        match this.to_ascii_uppercase() {
            b'M' => {
                let p = off([lx.number()?, lx.number()?], cur);
                bld.move_to(p);
                cur = p;
                start = p;
            }
            b'L' => {
                let p = off([lx.number()?, lx.number()?], cur);
                bld.line_to(cur, p);
                cur = p;
            }
            b'H' => {
                let x = lx.number()?;
                let p = [if rel { cur[0] + x } else { x }, cur[1]];
                bld.line_to(cur, p);
                cur = p;
            }
            b'V' => {
                let y = lx.number()?;
                let p = [cur[0], if rel { cur[1] + y } else { y }];
                bld.line_to(cur, p);
                cur = p;
            }
            b'C' => {
                let c1 = off([lx.number()?, lx.number()?], cur);
                let c2 = off([lx.number()?, lx.number()?], cur);
                let p = off([lx.number()?, lx.number()?], cur);
                bld.cubic_to(cur, c1, c2, p);
                next_c2 = Some(c2);
                cur = p;
            }
            b'S' => {
                let c2 = off([lx.number()?, lx.number()?], cur);
                let p = off([lx.number()?, lx.number()?], cur);
                let c1 = match last_c2 {
                    Some(q) => [2.0 * cur[0] - q[0], 2.0 * cur[1] - q[1]],
                    None => cur,
                };
                bld.cubic_to(cur, c1, c2, p);
                next_c2 = Some(c2);
                cur = p;
            }
            b'Q' => {
                let q = off([lx.number()?, lx.number()?], cur);
                let p = off([lx.number()?, lx.number()?], cur);
                bld.quad_to(cur, q, p);
                next_q = Some(q);
                cur = p;
            }
            b'T' => {
                let p = off([lx.number()?, lx.number()?], cur);
                let q = match last_q {
                    Some(q) => [2.0 * cur[0] - q[0], 2.0 * cur[1] - q[1]],
                    None => cur,
                };
                bld.quad_to(cur, q, p);
                next_q = Some(q);
                cur = p;
            }
            b'A' => {
                let rx = lx.number()?;
                let ry = lx.number()?;
                let phi = lx.number()?;
                let large = lx.flag()?;
                let sweep = lx.flag()?;
                let p = off([lx.number()?, lx.number()?], cur);
                bld.arc_to(cur, rx, ry, phi, large, sweep, p);
                cur = p;
            }
            b'Z' => {
                bld.close();
                cur = start;
            }
            _ => return Err((here, format!("unknown path command `{}`", this as char))),
        }
        last_c2 = next_c2;
        last_q = next_q;
        cmd = Some(this);
    }
    Ok(bld.into_subs())
}

// ---------------------------------------------------------------------------------------------
// Walking the document

struct Reader<'f> {
    file: &'f Path,
    raw: Vec<RawShape>,
}

const SKIPPED: &[&str] = &[
    "defs",
    "clipPath",
    "mask",
    "symbol",
    "text",
    "metadata",
    "title",
    "desc",
    "style",
    "script",
    "pattern",
    "marker",
    "linearGradient",
    "radialGradient",
    "filter",
    "foreignObject",
    "image",
    "use",
];

fn line_of(node: roxmltree::Node) -> u32 {
    node.document().text_pos_at(node.range().start).row
}

fn is_hidden(node: roxmltree::Node) -> bool {
    if node.attribute("display").map(str::trim) == Some("none") {
        return true;
    }
    node.attribute("style").is_some_and(|style| {
        style.split(';').any(|decl| {
            let mut kv = decl.splitn(2, ':');
            let k = kv.next().unwrap_or("").trim();
            let v = kv.next().unwrap_or("").trim();
            k == "display" && v == "none"
        })
    })
}

/// preserveAspectRatio: alignment fractions (x, y) or None for "none", and slice.
fn parse_par(s: Option<&str>) -> Result<(Option<(f64, f64)>, bool), String> {
    let Some(s) = s else {
        return Ok((Some((0.5, 0.5)), false));
    };
    let mut words = s.split_whitespace();
    let mut align = words.next().unwrap_or("xMidYMid");
    if align == "defer" {
        align = words.next().unwrap_or("xMidYMid");
    }
    let slice = match words.next() {
        None | Some("meet") => false,
        Some("slice") => true,
        Some(w) => return Err(format!("unknown meetOrSlice `{w}`")),
    };
    if align == "none" {
        return Ok((None, slice));
    }
    let frac = |t: &str| match t {
        "Min" => Some(0.0),
        "Mid" => Some(0.5),
        "Max" => Some(1.0),
        _ => None,
    };
    let parsed =
        if align.is_ascii() && align.len() == 8 && align.starts_with('x') && &align[4..5] == "Y" {
            frac(&align[1..4]).zip(frac(&align[5..8]))
        } else {
            None
        };
    match parsed {
        Some(a) => Ok((Some(a), slice)),
        None => Err(format!("unknown alignment `{align}`")),
    }
}

impl Reader<'_> {
    fn attr_err(&self, node: roxmltree::Node, attribute: &str, message: String) -> SvgError {
        SvgError::Attribute {
            file: self.file.to_path_buf(),
            element: node.tag_name().name().to_string(),
            line: line_of(node),
            attribute: attribute.to_string(),
            message,
        }
    }

    fn transform_of(&self, node: roxmltree::Node) -> Result<Affine, SvgError> {
        match node.attribute("transform") {
            None => Ok(Affine::IDENTITY),
            Some(t) => parse_transform(t).map_err(|e| self.attr_err(node, "transform", e)),
        }
    }

    fn view_box(&self, node: roxmltree::Node) -> Result<Option<[f64; 4]>, SvgError> {
        let Some(v) = node.attribute("viewBox") else {
            return Ok(None);
        };
        let nums = parse_number_list(v).map_err(|e| self.attr_err(node, "viewBox", e))?;
        match nums[..] {
            [x, y, w, h] if nums.iter().all(|v| v.is_finite()) && w > 0.0 && h > 0.0 => {
                Ok(Some([x, y, w, h]))
            }
            _ => Err(self.attr_err(
                node,
                "viewBox",
                format!("expected four finite numbers with positive width and height, got `{v}`"),
            )),
        }
    }

    /// A length attribute that must not be a percentage, in user units (CSS px).
    fn coord(&self, node: roxmltree::Node, name: &str, default: f64) -> Result<f64, SvgError> {
        let Some(v) = node.attribute(name) else {
            return Ok(default);
        };
        let (value, unit) = parse_length(v).map_err(|e| self.attr_err(node, name, e))?;
        if unit == Unit::Percent {
            return Err(self.attr_err(node, name, "percentages are not supported".to_string()));
        }
        Ok(value * unit.px_per_unit())
    }

    /// The root viewport: the transform from root user units (after the root's own
    /// `transform`) and the file's mm per user unit when its size is physical.
    fn root_viewport(&self, root: roxmltree::Node) -> Result<(Affine, Option<f64>), SvgError> {
        let vb = self.view_box(root)?;
        let mut size = [None, None];
        let mut physical = false;
        for (k, name) in ["width", "height"].into_iter().enumerate() {
            if let Some(v) = root.attribute(name) {
                let (value, unit) = parse_length(v).map_err(|e| self.attr_err(root, name, e))?;
                if unit != Unit::Percent && value > 0.0 {
                    size[k] = Some(value * unit.px_per_unit());
                    physical |= unit.is_physical();
                }
            }
        }
        let (align, slice) = parse_par(root.attribute("preserveAspectRatio"))
            .map_err(|e| self.attr_err(root, "preserveAspectRatio", e))?;
        let mut ctm = self.transform_of(root)?;
        let px_per_unit = match vb {
            None => 1.0,
            Some([_, _, w, h]) => {
                let sx = size[0].map(|v| v / w);
                let sy = size[1].map(|v| v / h);
                match (sx, sy) {
                    (Some(sx), Some(sy)) => match align {
                        None => {
                            // Non-uniform: keep x units, bring y to the same scale.
                            if (sx - sy).abs() > 1e-12 * sx.abs().max(sy.abs()) {
                                ctm = Affine::scale(1.0, sy / sx).then_inner(ctm);
                            }
                            sx
                        }
                        Some(_) if slice => sx.max(sy),
                        Some(_) => sx.min(sy),
                    },
                    (Some(s), None) | (None, Some(s)) => s,
                    (None, None) => 1.0,
                }
            }
        };
        let mm = physical.then_some(px_per_unit * MM_PER_PX);
        Ok((ctm, mm))
    }

    /// The transform of a nested `<svg>` element's viewport into its parent's user units.
    fn nested_viewport(&self, node: roxmltree::Node) -> Result<Affine, SvgError> {
        let x = self.coord(node, "x", 0.0)?;
        let y = self.coord(node, "y", 0.0)?;
        let mut m = Affine::translate(x, y);
        if let Some([vx, vy, vw, vh]) = self.view_box(node)? {
            let w = match node.attribute("width") {
                Some(v) if !v.trim().ends_with('%') => self.coord(node, "width", vw)?,
                _ => vw,
            };
            let h = match node.attribute("height") {
                Some(v) if !v.trim().ends_with('%') => self.coord(node, "height", vh)?,
                _ => vh,
            };
            let (align, slice) = parse_par(node.attribute("preserveAspectRatio"))
                .map_err(|e| self.attr_err(node, "preserveAspectRatio", e))?;
            let (sx, sy) = (w / vw, h / vh);
            let vbm = match align {
                None => Affine::scale(sx, sy).then_inner(Affine::translate(-vx, -vy)),
                Some((ax, ay)) => {
                    let s = if slice { sx.max(sy) } else { sx.min(sy) };
                    Affine::translate(ax * (w - vw * s), ay * (h - vh * s))
                        .then_inner(Affine::scale(s, s))
                        .then_inner(Affine::translate(-vx, -vy))
                }
            };
            m = m.then_inner(vbm);
        }
        Ok(m)
    }

    fn walk_children(
        &mut self,
        parent: roxmltree::Node,
        ctm: Affine,
        depth: usize,
    ) -> Result<(), SvgError> {
        for node in parent.children().filter(|n| n.is_element()) {
            if depth > MAX_DEPTH {
                return Err(SvgError::TooDeep {
                    file: self.file.to_path_buf(),
                    line: line_of(node),
                    limit: MAX_DEPTH,
                });
            }
            let name = node.tag_name().name();
            if !is_svg_ns(node) || SKIPPED.contains(&name) || is_hidden(node) {
                continue;
            }
            let m = ctm.then_inner(self.transform_of(node)?);
            match name {
                "g" | "a" | "switch" => self.walk_children(node, m, depth + 1)?,
                "svg" => {
                    let inner = m.then_inner(self.nested_viewport(node)?);
                    self.walk_children(node, inner, depth + 1)?;
                }
                _ => self.shape(node, m)?,
            }
        }
        Ok(())
    }

    fn shape(&mut self, node: roxmltree::Node, m: Affine) -> Result<(), SvgError> {
        let name = node.tag_name().name();
        let (subs, kind) = match name {
            "path" => {
                let d = node.attribute("d").unwrap_or("");
                let subs =
                    parse_path_data(d, m).map_err(|(position, message)| SvgError::PathData {
                        file: self.file.to_path_buf(),
                        element: name.to_string(),
                        line: line_of(node),
                        position,
                        message,
                    })?;
                (subs, Kind::Path)
            }
            "polyline" | "polygon" => {
                let pts = node.attribute("points").unwrap_or("");
                let nums = parse_number_list(pts).map_err(|e| self.attr_err(node, "points", e))?;
                if nums.len() % 2 != 0 {
                    return Err(self.attr_err(
                        node,
                        "points",
                        format!("an odd number of coordinates ({})", nums.len()),
                    ));
                }
                let mut bld = Builder::new(m);
                let mut prev = [0.0, 0.0];
                for (k, xy) in nums.chunks_exact(2).enumerate() {
                    let p = [xy[0], xy[1]];
                    if k == 0 {
                        bld.move_to(p);
                    } else {
                        bld.line_to(prev, p);
                    }
                    prev = p;
                }
                if name == "polygon" {
                    bld.close();
                    (bld.into_subs(), Kind::Closed)
                } else {
                    (bld.into_subs(), Kind::Polyline)
                }
            }
            "line" => {
                let a = [self.coord(node, "x1", 0.0)?, self.coord(node, "y1", 0.0)?];
                let b = [self.coord(node, "x2", 0.0)?, self.coord(node, "y2", 0.0)?];
                let mut bld = Builder::new(m);
                bld.move_to(a);
                bld.line_to(a, b);
                (bld.into_subs(), Kind::Line)
            }
            "rect" => {
                let x = self.coord(node, "x", 0.0)?;
                let y = self.coord(node, "y", 0.0)?;
                let w = self.coord(node, "width", 0.0)?;
                let h = self.coord(node, "height", 0.0)?;
                if !(w > 0.0 && h > 0.0) {
                    return Ok(());
                }
                let rx_attr = node.attribute("rx").map(|_| self.coord(node, "rx", 0.0));
                let ry_attr = node.attribute("ry").map(|_| self.coord(node, "ry", 0.0));
                let (rx, ry) = match (rx_attr.transpose()?, ry_attr.transpose()?) {
                    (None, None) => (0.0, 0.0),
                    (Some(r), None) | (None, Some(r)) => (r, r),
                    (Some(a), Some(b)) => (a, b),
                };
                let rx = rx.abs().min(w / 2.0);
                let ry = ry.abs().min(h / 2.0);
                let mut bld = Builder::new(m);
                if rx > 0.0 && ry > 0.0 {
                    let pts = [
                        [x + rx, y],
                        [x + w - rx, y],
                        [x + w, y + ry],
                        [x + w, y + h - ry],
                        [x + w - rx, y + h],
                        [x + rx, y + h],
                        [x, y + h - ry],
                        [x, y + ry],
                    ];
                    bld.move_to(pts[0]);
                    for k in 0..4 {
                        let (a, b, c) = (pts[2 * k], pts[2 * k + 1], pts[(2 * k + 2) % 8]);
                        bld.line_to(a, b);
                        bld.arc_to(b, rx, ry, 0.0, false, true, c);
                    }
                } else {
                    bld.move_to([x, y]);
                    bld.line_to([x, y], [x + w, y]);
                    bld.line_to([x + w, y], [x + w, y + h]);
                    bld.line_to([x + w, y + h], [x, y + h]);
                }
                bld.close();
                (bld.into_subs(), Kind::Closed)
            }
            "circle" | "ellipse" => {
                let cx = self.coord(node, "cx", 0.0)?;
                let cy = self.coord(node, "cy", 0.0)?;
                let (rx, ry) = if name == "circle" {
                    let r = self.coord(node, "r", 0.0)?;
                    (r, r)
                } else {
                    (self.coord(node, "rx", 0.0)?, self.coord(node, "ry", 0.0)?)
                };
                if !(rx > 0.0 && ry > 0.0) {
                    return Ok(());
                }
                let pts = [[cx + rx, cy], [cx, cy + ry], [cx - rx, cy], [cx, cy - ry]];
                let mut bld = Builder::new(m);
                bld.move_to(pts[0]);
                for k in 0..4 {
                    bld.arc_to(pts[k], rx, ry, 0.0, false, true, pts[(k + 1) % 4]);
                }
                bld.close();
                (bld.into_subs(), Kind::Closed)
            }
            _ => return Ok(()),
        };
        if subs.is_empty() {
            return Ok(());
        }
        let finite = subs.iter().all(|s| {
            s.start.iter().all(|v| v.is_finite())
                && s.segs.iter().all(|seg| match seg {
                    Seg::Line(p) => p.iter().all(|v| v.is_finite()),
                    Seg::Cubic(a, b, c) => [a, b, c]
                        .iter()
                        .flat_map(|p| p.iter())
                        .all(|v| v.is_finite()),
                })
        });
        if !finite {
            return Err(SvgError::NonFinite {
                file: self.file.to_path_buf(),
                element: name.to_string(),
                line: line_of(node),
            });
        }
        self.raw.push(RawShape {
            subs,
            kind,
            element: name.to_string(),
            line: line_of(node),
        });
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Flattening

/// A flattened shape in root user units.
#[derive(Debug, Clone)]
struct Shape {
    pts: Vec<P>,
    closed: bool,
    element: String,
    line: u32,
}

fn dist(a: P, b: P) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn dist_to_segment(p: P, a: P, b: P) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    if l2 == 0.0 {
        return dist(p, a);
    }
    let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

fn flatten_cubic(p0: P, c1: P, c2: P, p3: P, tol: f64, depth: u32, out: &mut Vec<P>) {
    let flat = dist_to_segment(c1, p0, p3).max(dist_to_segment(c2, p0, p3));
    if depth >= 16 || flat <= tol {
        out.push(p3);
        return;
    }
    let mid = |a: P, b: P| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let (a, b, c) = (mid(p0, c1), mid(c1, c2), mid(c2, p3));
    let (d, e) = (mid(a, b), mid(b, c));
    let f = mid(d, e);
    flatten_cubic(p0, a, d, f, tol, depth + 1, out);
    flatten_cubic(f, e, c, p3, tol, depth + 1, out);
}

fn flatten_all(file: &Path, raw: Vec<RawShape>) -> Result<Vec<Shape>, SvgError> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut grow = |p: &P| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    for shape in &raw {
        for sub in &shape.subs {
            grow(&sub.start);
            for seg in &sub.segs {
                match seg {
                    Seg::Line(p) => grow(p),
                    Seg::Cubic(a, b, c) => {
                        grow(a);
                        grow(b);
                        grow(c);
                    }
                }
            }
        }
    }
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    if raw.is_empty() || !(size.is_finite() && size > 0.0) {
        return Err(SvgError::NoShapes {
            file: file.to_path_buf(),
            reason: "the drawing has no path, polyline, polygon, line, rect, circle or ellipse \
                     of non-zero size"
                .to_string(),
        });
    }
    let tol = 1e-3 * size;
    let same = 1e-9 * size;
    let close_tol = 5e-3 * size;
    let mut out = Vec::new();
    for shape in raw {
        for sub in shape.subs {
            let mut pts = vec![sub.start];
            for seg in &sub.segs {
                match *seg {
                    Seg::Line(p) => pts.push(p),
                    Seg::Cubic(c1, c2, p) => {
                        let p0 = pts.last().copied().unwrap_or(sub.start);
                        flatten_cubic(p0, c1, c2, p, tol, 0, &mut pts);
                    }
                }
            }
            pts.dedup_by(|b, a| dist(*a, *b) <= same);
            let ends_meet = pts.len() > 2
                && pts
                    .first()
                    .zip(pts.last())
                    .is_some_and(|(a, b)| dist(*a, *b) <= close_tol);
            let closed = match shape.kind {
                Kind::Closed => true,
                Kind::Path => sub.closed || ends_meet,
                Kind::Polyline => ends_meet,
                Kind::Line => false,
            };
            if closed {
                while pts.len() > 1
                    && pts
                        .first()
                        .zip(pts.last())
                        .is_some_and(|(a, b)| dist(*a, *b) <= same)
                {
                    pts.pop();
                }
            }
            let enough = if closed {
                pts.len() >= 3
            } else {
                pts.len() >= 2
            };
            if enough {
                out.push(Shape {
                    pts,
                    closed,
                    element: shape.element.clone(),
                    line: shape.line,
                });
            }
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Interpretation

fn signed_area(p: &[P]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

fn bbox(p: &[P]) -> (P, P) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for q in p {
        for k in 0..2 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    (lo, hi)
}

fn polyline_length(p: &[P]) -> f64 {
    p.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// The x of the area centroid (the vertex mean for a degenerate or open outline).
fn centroid_x(p: &[P], closed: bool) -> f64 {
    let a = if closed { signed_area(p) } else { 0.0 };
    let (lo, hi) = bbox(p);
    if a.abs() > 1e-12 * (hi[0] - lo[0]).max(hi[1] - lo[1]).powi(2) {
        let n = p.len();
        let s: f64 = (0..n)
            .map(|i| {
                let (u, v) = (p[i], p[(i + 1) % n]);
                (u[0] + v[0]) * (u[0] * v[1] - v[0] * u[1])
            })
            .sum();
        s / (6.0 * a)
    } else {
        p.iter().map(|q| q[0]).sum::<f64>() / p.len() as f64
    }
}

/// The straight near-vertical open pieces, merged by x: candidates for the axis line.
struct AxisLine {
    x: f64,
    span: f64,
    element: String,
    line: u32,
}

fn is_vertical_straight(s: &Shape, tol: f64) -> Option<(f64, f64, f64, f64)> {
    if s.closed {
        return None;
    }
    let (a, b) = (*s.pts.first()?, *s.pts.last()?);
    let (dx, dy) = ((b[0] - a[0]).abs(), (b[1] - a[1]).abs());
    if dy <= 0.0 || dx > 2f64.to_radians().tan() * dy {
        return None;
    }
    if s.pts.iter().any(|p| dist_to_segment(*p, a, b) > 2.0 * tol) {
        return None;
    }
    let len = dist(a, b);
    Some(((a[0] + b[0]) / 2.0, a[1].min(b[1]), a[1].max(b[1]), len))
}

/// All points within 2 % of the chord's length from the chord.
fn is_straight(s: &Shape) -> bool {
    match (s.pts.first(), s.pts.last()) {
        (Some(&a), Some(&b)) => {
            let len = dist(a, b);
            s.pts
                .iter()
                .all(|p| dist_to_segment(*p, a, b) <= 0.02 * len)
        }
        _ => true,
    }
}

/// A straight vertical piece: x, top y, bottom y, length, shape index.
type Piece = (f64, f64, f64, f64, usize);

fn find_axis_line(shapes: &[Shape], skip: usize, sec: (P, P), tol: f64) -> Option<AxisLine> {
    let height = sec.1[1] - sec.0[1];
    let mut pieces: Vec<Piece> = shapes
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != skip)
        .filter_map(|(i, s)| is_vertical_straight(s, tol).map(|(x, y0, y1, l)| (x, y0, y1, l, i)))
        .collect();
    pieces.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut groups: Vec<Vec<Piece>> = Vec::new();
    for piece in pieces {
        match groups.last_mut() {
            Some(g) if g.last().is_some_and(|q| piece.0 - q.0 <= 2.0 * tol) => g.push(piece),
            _ => groups.push(vec![piece]),
        }
    }
    let mut best: Option<(f64, AxisLine)> = None;
    for g in groups {
        let y0 = g.iter().map(|q| q.1).fold(f64::INFINITY, f64::min);
        let y1 = g.iter().map(|q| q.2).fold(f64::NEG_INFINITY, f64::max);
        let span = y1 - y0;
        if span < 0.4 * height {
            continue;
        }
        let total: f64 = g.iter().map(|q| q.3).sum();
        let x = g.iter().map(|q| q.0 * q.3).sum::<f64>() / total;
        let gap = (sec.0[0] - x).max(x - sec.1[0]).max(0.0);
        let longest = g
            .iter()
            .max_by(|a, b| a.3.total_cmp(&b.3))
            .map_or(0, |q| q.4);
        let better = match &best {
            None => true,
            Some((bg, bl)) => gap < *bg - tol || (gap <= *bg + tol && span > bl.span),
        };
        if better {
            best = Some((
                gap,
                AxisLine {
                    x,
                    span,
                    element: shapes[longest].element.clone(),
                    line: shapes[longest].line,
                },
            ));
        }
    }
    best.map(|(_, a)| a)
}

fn orient(a: P, b: P, c: P) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Segments a-b and c-d cross properly (touching and collinear overlaps do not count).
fn crosses(a: P, b: P, c: P, d: P) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    o1 * o2 < 0.0 && o3 * o4 < 0.0
}

/// The closed outline has no proper self-crossing.
fn is_simple(pts: &[P]) -> bool {
    if pts.len() > MAX_CROSSING_TEST {
        return false;
    }
    let mut copy = pts.to_vec();
    count_crossings(&mut copy, false) == 0
}

/// Removes self-crossings of a closed outline by reconnecting the crossing edges (reversing
/// the vertices between them), which keeps every vertex and shortens the outline, so it ends.
/// Returns the number of crossings undone (bounded, for hand-traced tangles).
fn untangle(pts: &mut [P]) -> usize {
    if pts.len() > MAX_CROSSING_TEST {
        return 0;
    }
    count_crossings(pts, true)
}

/// Counts proper crossings; with `fix`, undoes each one found (see [`untangle`]), otherwise
/// stops at the first.
fn count_crossings(pts: &mut [P], fix: bool) -> usize {
    let n = pts.len();
    if n < 4 {
        return 0;
    }
    let mut fixes = 0;
    for _ in 0..MAX_UNTANGLE_PASSES {
        let mut found = false;
        for i in 0..n {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            let (alo, ahi) = bbox(&[a, b]);
            for j in i + 2..n {
                if i == 0 && j == n - 1 {
                    continue;
                }
                let (c, d) = (pts[j], pts[(j + 1) % n]);
                if c[0].max(d[0]) < alo[0]
                    || c[0].min(d[0]) > ahi[0]
                    || c[1].max(d[1]) < alo[1]
                    || c[1].min(d[1]) > ahi[1]
                {
                    continue;
                }
                if crosses(pts[i], pts[(i + 1) % n], c, d) {
                    if !fix {
                        return 1;
                    }
                    pts[i + 1..=j].reverse();
                    fixes += 1;
                    found = true;
                    if fixes >= MAX_UNTANGLE {
                        return fixes;
                    }
                    break;
                }
            }
        }
        if !found {
            break;
        }
    }
    fixes
}

const MAX_UNTANGLE_PASSES: usize = 50;
/// Outlines with more vertices are not tested for crossings (the test is quadratic).
const MAX_CROSSING_TEST: usize = 20_000;
const MAX_UNTANGLE: usize = 10_000;

/// Signed distance of x from the axis towards the section's side.
fn radius(x: f64, axis: f64, side: Side) -> f64 {
    match side {
        Side::Left => axis - x,
        Side::Right => x - axis,
    }
}

/// The cyclic run of vertices within `delta` of the axis that contains the vertex closest to
/// it, as (first, last) in forward order; None when no vertex is that close or all are.
fn axis_run(r: &[f64], delta: f64) -> Option<(usize, usize)> {
    let n = r.len();
    let m = (0..n).min_by(|&i, &j| r[i].total_cmp(&r[j]))?;
    if r[m] > delta {
        return None;
    }
    let mut a = m;
    let mut count = 1;
    while count < n && r[(a + n - 1) % n] <= delta {
        a = (a + n - 1) % n;
        count += 1;
    }
    if count >= n {
        return None;
    }
    let mut b = m;
    while count < n && r[(b + 1) % n] <= delta {
        b = (b + 1) % n;
        count += 1;
    }
    if count >= n {
        return None;
    }
    Some((a, b))
}

fn in_run(i: usize, run: (usize, usize), n: usize) -> bool {
    (i + n - run.0) % n <= (run.1 + n - run.0) % n
}

/// Walks from `from` in direction `step` (±1) until r ≥ `reach`; returns that vertex.
fn walk_until(
    r: &[f64],
    from: usize,
    step: isize,
    reach: f64,
    run: (usize, usize),
) -> Option<usize> {
    let n = r.len();
    let mut i = from;
    if r[i] >= reach && !in_run(i, run, n) {
        return Some(i);
    }
    for _ in 0..n {
        i = (i as isize + step).rem_euclid(n as isize) as usize;
        if in_run(i, run, n) {
            return None;
        }
        if r[i] >= reach {
            return Some(i);
        }
    }
    None
}

/// Diagnostics of a floor-cut test.
#[derive(Debug, Clone)]
struct CutTest {
    run: (usize, usize),
    cut: f64,
    angles: [f64; 2],
    ok: bool,
}

fn floor_cut(pts: &[P], side: Side, height: f64) -> Option<CutTest> {
    let ext = match side {
        Side::Left => pts.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max),
        Side::Right => pts.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min),
    };
    let r: Vec<f64> = pts.iter().map(|p| radius(p[0], ext, side)).collect();
    let delta = CUT_DELTA * height;
    let run = axis_run(&r, delta)?;
    let n = pts.len();
    let mut ylo = f64::INFINITY;
    let mut yhi = f64::NEG_INFINITY;
    let mut i = run.0;
    loop {
        ylo = ylo.min(pts[i][1]);
        yhi = yhi.max(pts[i][1]);
        if i == run.1 {
            break;
        }
        i = (i + 1) % n;
    }
    let cut = yhi - ylo;
    // The walls' direction a little away from the cut, which is often messy.
    // Each chain's least steep direction over a few windows (a foot ring close to the axis
    // or a bevel at the cut spoils one window, not all).
    let mut angles = [90.0f64; 2];
    for (k, (from, step)) in [(run.0, -1isize), (run.1, 1)].into_iter().enumerate() {
        for (w0, w1) in CUT_WINDOWS {
            let near = walk_until(&r, from, step, w0 * height, run);
            let far = near.and_then(|a| walk_until(&r, a, step, w1 * height, run));
            if let (Some(a), Some(b)) = (near, far) {
                let (p, q) = (pts[a], pts[b]);
                let angle = (q[1] - p[1]).abs().atan2((q[0] - p[0]).abs()).to_degrees();
                angles[k] = angles[k].min(angle);
            }
        }
    }
    // A floor cut lies below the rim (a flange at the top ending in a vertical face is none).
    let ok = cut >= CUT_MIN * height
        && cut <= CUT_MAX * height
        && ylo - pts.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min) >= CUT_BELOW_TOP * height
        && angles.iter().all(|a| *a <= CUT_MAX_ANGLE_DEG);
    Some(CutTest {
        run,
        cut,
        angles,
        ok,
    })
}

const CUT_DELTA: f64 = 0.02;
/// Windows (fractions of the height from the cut) where the walls' direction is measured.
const CUT_WINDOWS: [(f64, f64); 2] = [(0.03, 0.08), (0.05, 0.15)];
const CUT_MIN: f64 = 0.02;
const CUT_BELOW_TOP: f64 = 0.1;
const CUT_MAX: f64 = 0.6;
const CUT_MAX_ANGLE_DEG: f64 = 25.0;
/// Vertices within this fraction of the height from the top (bottom) form a flat top (bottom).
const FLAT: f64 = 0.005;

/// The chain of indices from `from` to `to` stepping by `step` (±1), both included.
fn chain(n: usize, from: usize, to: usize, step: isize) -> Vec<usize> {
    let mut out = vec![from];
    let mut i = from;
    while i != to && out.len() <= n {
        i = (i as isize + step).rem_euclid(n as isize) as usize;
        out.push(i);
    }
    out
}

fn mean_radius(idx: &[usize], r: &[f64], pts: &[P]) -> f64 {
    let mut total = 0.0;
    let mut sum = 0.0;
    for w in idx.windows(2) {
        let l = dist(pts[w[0]], pts[w[1]]);
        total += l;
        sum += l * (r[w[0]] + r[w[1]]) / 2.0;
    }
    if total > 0.0 {
        sum / total
    } else {
        idx.iter().map(|&i| r[i]).sum::<f64>() / idx.len().max(1) as f64
    }
}

/// The lip: the highest vertex; of a flat top, the one farthest from the axis.
fn lip_index(pts: &[P], r: &[f64], top: f64, flat: f64) -> usize {
    let n = pts.len();
    // The highest vertex (SVG y grows downwards); ties go to the one farther from the axis.
    let mut best = 0;
    for i in 0..n {
        if pts[i][1] < pts[best][1] || (pts[i][1] == pts[best][1] && r[i] > r[best]) {
            best = i;
        }
    }
    if n < 3 || pts[best][1] > top + flat {
        return best;
    }
    // A flat top: from the highest vertex along segments within 8° of the horizontal (in
    // either direction); the lip is the end of the flat farthest from the axis. The test
    // is on the segments' slope, not on a tolerance in units, so a crop of a drawing and
    // the whole drawing give the same lip.
    let slope = 8f64.to_radians().tan();
    let mut pick = best;
    for dir in [1usize, n - 1] {
        let mut i = best;
        for _ in 0..n {
            let j = (i + dir) % n;
            let (dx, dy) = (pts[j][0] - pts[i][0], pts[j][1] - pts[i][1]);
            if dy.abs() > slope * dx.abs() || (dx == 0.0 && dy == 0.0) || pts[j][1] > top + flat {
                break;
            }
            i = j;
            if r[i] > r[pick] {
                pick = i;
            }
        }
    }
    pick
}

/// The bottom of a broken section: the lowest vertex, or the middle of a flat bottom face.
fn bottom_index(pts: &[P], bottom: f64, flat: f64) -> usize {
    let n = pts.len();
    let m = (0..n)
        .max_by(|&i, &j| pts[i][1].total_cmp(&pts[j][1]).then(j.cmp(&i)))
        .unwrap_or(0);
    let low = |i: usize| pts[i][1] >= bottom - flat;
    let mut a = m;
    let mut count = 1;
    while count < n && low((a + n - 1) % n) {
        a = (a + n - 1) % n;
        count += 1;
    }
    let mut b = m;
    while count < n && low((b + 1) % n) {
        b = (b + 1) % n;
        count += 1;
    }
    if a == b || count >= n {
        return m;
    }
    let face = chain(n, a, b, 1);
    let half = face
        .windows(2)
        .map(|w| dist(pts[w[0]], pts[w[1]]))
        .sum::<f64>()
        / 2.0;
    let mut acc = 0.0;
    let mut best = (f64::INFINITY, m);
    for (k, &i) in face.iter().enumerate() {
        if k > 0 {
            acc += dist(pts[face[k - 1]], pts[i]);
        }
        let d = (acc - half).abs();
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

fn interpret(
    file: &Path,
    shapes: &[Shape],
    params: &SvgProfileParams,
    mm_per_unit: Option<f64>,
    mut notes: Vec<String>,
) -> Result<DrawnProfile, SvgError> {
    let all: Vec<P> = shapes.iter().flat_map(|s| s.pts.iter().copied()).collect();
    let (lo, hi) = bbox(&all);
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let tol = 1e-3 * size;
    let extent = |s: &Shape| {
        let (a, b) = bbox(&s.pts);
        (b[0] - a[0]).max(b[1] - a[1])
    };
    let big = |s: &Shape| extent(s) >= 0.05 * size;
    let closed = shapes
        .iter()
        .enumerate()
        .filter(|(_, s)| s.closed && big(s))
        .map(|(i, s)| (i, signed_area(&s.pts).abs()))
        .filter(|(_, a)| *a > 0.0)
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
    // Open lines that are not straight (axis, rim lines and scale bars are).
    let open = shapes
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.closed && big(s) && !is_straight(s))
        .map(|(i, s)| (i, polyline_length(&s.pts)))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
    // A closed shape much smaller than an open line (a scale bar beside a profile line) is no
    // section.
    let closed = closed
        .filter(|(i, _)| open.is_none_or(|(j, _)| 2.0 * extent(&shapes[*i]) >= extent(&shapes[j])));
    let (sec_idx, is_closed) = match closed {
        Some((i, _)) => (i, true),
        None => match open {
            Some((i, _)) => {
                notes.push(
                    "no closed section: the longest open line is taken as the outer profile"
                        .to_string(),
                );
                (i, false)
            }
            None => {
                return Err(SvgError::NoShapes {
                    file: file.to_path_buf(),
                    reason: "no closed outline and no open line large enough for a section"
                        .to_string(),
                });
            }
        },
    };
    let sec = &shapes[sec_idx];
    let mut untangled = sec.pts.clone();
    if is_closed {
        let fixes = untangle(&mut untangled);
        if fixes > 0 {
            notes.push(format!(
                "the outline crossed itself: {fixes} crossing(s) undone by reconnecting"
            ));
        }
    }
    let pts = &untangled;
    let n = pts.len();
    let (slo, shi) = bbox(pts);
    let height = shi[1] - slo[1];
    if !(height.is_finite() && height > 0.0) {
        return Err(SvgError::NoShapes {
            file: file.to_path_buf(),
            reason: format!(
                "the section (<{}> at line {}) has no height",
                sec.element, sec.line
            ),
        });
    }
    notes.push(format!(
        "section: <{}> at line {} ({} points)",
        sec.element, sec.line, n
    ));
    let cx = centroid_x(pts, is_closed);
    let side_from_axis = |axis: f64, notes: &mut Vec<String>| {
        let detected = if cx <= axis { Side::Left } else { Side::Right };
        match params.side {
            Some(s) => {
                if s != detected {
                    notes.push(format!(
                        "side given as {s:?} although the section lies {detected:?} of the axis"
                    ));
                }
                s
            }
            None => detected,
        }
    };
    let mut cut_run = None;
    let (axis_x, source, side) = if let Some(a) = params.axis_x {
        notes.push(format!("axis given at x = {a}"));
        (a, AxisSource::Given, side_from_axis(a, &mut notes))
    } else if let Some(line) = find_axis_line(shapes, sec_idx, (slo, shi), tol) {
        notes.push(format!(
            "axis line at x = {:.6} (<{}> at line {}, {:.1} units long)",
            line.x, line.element, line.line, line.span
        ));
        (line.x, AxisSource::Line, side_from_axis(line.x, &mut notes))
    } else {
        let first = params.side.unwrap_or(Side::Left);
        let mut found = None;
        if is_closed {
            found = floor_cut(pts, first, height)
                .filter(|t| t.ok)
                .map(|t| (first, t));
            // Not on the usual side: a section drawn right of the axis has its floor cut at
            // the left edge, with the lip (the top point) far from it.
            if found.is_none() && params.side.is_none() {
                let top = pts.iter().copied().fold([f64::NAN, f64::INFINITY], |b, p| {
                    if p[1] < b[1] { p } else { b }
                });
                let width = shi[0] - slo[0];
                if width > 0.0 && top[0] - slo[0] >= 0.5 * width {
                    found = floor_cut(pts, Side::Right, height)
                        .filter(|t| t.ok)
                        .map(|t| (Side::Right, t));
                }
            }
        }
        match found {
            Some((s, t)) => {
                let x = match s {
                    Side::Left => shi[0],
                    Side::Right => slo[0],
                };
                notes.push(format!(
                    "no axis line: axis at the floor cut, x = {x:.6} (cut {:.3} units high, walls \
                     approaching it at {:.1}° and {:.1}°)",
                    t.cut, t.angles[0], t.angles[1]
                ));
                cut_run = Some(t.run);
                (x, AxisSource::FloorCut, s)
            }
            None => {
                let (x, edge) = match first {
                    Side::Left => (shi[0], "right"),
                    Side::Right => (slo[0], "left"),
                };
                notes.push(format!(
                    "no axis found: assumed at the section's {edge} edge (x = {x:.6}); radii are \
                     not absolute"
                ));
                (x, AxisSource::Assumed, first)
            }
        }
    };
    let r: Vec<f64> = pts.iter().map(|p| radius(p[0], axis_x, side)).collect();
    let delta = CUT_DELTA * height;
    if r.iter().any(|v| *v < -delta) {
        notes.push("the section crosses the axis: radii beyond it are clipped to 0".to_string());
    }
    let flat = FLAT * height;
    let lip = lip_index(pts, &r, slo[1], flat);
    let (outer_idx, inner_idx, reaches) = if is_closed {
        let run = match source {
            AxisSource::FloorCut => cut_run,
            AxisSource::Line | AxisSource::Given => axis_run(&r, delta),
            AxisSource::Assumed => None,
        };
        match run.filter(|run| !in_run(lip, *run, n)) {
            Some((a, b)) => {
                let fwd = chain(n, lip, a, 1);
                let bwd = chain(n, lip, b, -1);
                let (mut outer, inner) = if pts[a][1] >= pts[b][1] {
                    (fwd, bwd)
                } else {
                    (bwd, fwd)
                };
                outer.reverse();
                (outer, inner, true)
            }
            None => {
                let bottom = bottom_index(pts, shi[1], flat);
                let fwd = chain(n, lip, bottom, 1);
                let bwd = chain(n, lip, bottom, -1);
                // Counter-clockwise in (r, z), the outline runs up the outer wall and down the
                // inner one; for an outline that is not simple even after untangling, the wall
                // farther from the axis on average is the outer one.
                let ccw_rz = match side {
                    Side::Left => signed_area(pts) > 0.0,
                    Side::Right => signed_area(pts) < 0.0,
                };
                let fwd_is_outer = if is_simple(pts) {
                    // Forward from the lip is the inner wall when counter-clockwise.
                    !ccw_rz
                } else {
                    mean_radius(&fwd, &r, pts) >= mean_radius(&bwd, &r, pts)
                };
                let (mut outer, inner) = if fwd_is_outer { (fwd, bwd) } else { (bwd, fwd) };
                outer.reverse();
                notes.push(
                    "the section does not reach the axis: outer and inner walls split at its \
                     lowest point"
                        .to_string(),
                );
                (outer, inner, false)
            }
        }
    } else {
        let to_start: Vec<usize> = (0..=lip).rev().collect();
        let to_end: Vec<usize> = (lip..n).collect();
        let len = |idx: &[usize]| {
            idx.windows(2)
                .map(|w| dist(pts[w[0]], pts[w[1]]))
                .sum::<f64>()
        };
        let mut outer = if len(&to_start) >= len(&to_end) {
            to_start
        } else {
            to_end
        };
        outer.reverse();
        let reaches =
            source != AxisSource::Assumed && outer.first().is_some_and(|&i| r[i] <= delta);
        (outer, Vec::new(), reaches)
    };
    let k = mm_per_unit.unwrap_or(1.0);
    let map = |i: usize| -> P { [r[i].max(0.0) * k, (shi[1] - pts[i][1]) * k] };
    let mapped = |idx: &[usize]| {
        let mut v: Vec<P> = idx.iter().map(|&i| map(i)).collect();
        v.dedup();
        v
    };
    let outer = mapped(&outer_idx);
    let inner = mapped(&inner_idx);
    let mut section: Vec<P> = (0..n).map(map).collect();
    section.dedup();
    if is_closed {
        while section.len() > 1 && section.first() == section.last() {
            section.pop();
        }
        if signed_area(&section) < 0.0 {
            section.reverse();
        }
    }
    if reaches {
        notes.push("the section reaches the axis".to_string());
    }
    Ok(DrawnProfile {
        outer,
        inner,
        section,
        mm_per_unit,
        axis: source,
        side,
        reaches_axis: reaches,
        lip: map(lip),
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 60.0;
    const H: f64 = 40.0;
    const T: f64 = 5.0;
    const AX: f64 = 100.0;
    const BY: f64 = 80.0;

    fn outer_curve(th: f64) -> P {
        [R * th.sin(), H * (1.0 - th.cos())]
    }

    fn inner_curve(th: f64) -> P {
        [(R - T) * th.sin(), T + (H - T) * (1.0 - th.cos())]
    }

    /// The analytic bowl section (r, z), counter-clockwise, from the base centre.
    fn bowl_rz(n: usize) -> Vec<P> {
        let q = std::f64::consts::FRAC_PI_2;
        let mut v: Vec<P> = (0..=n)
            .map(|i| outer_curve(q * i as f64 / n as f64))
            .collect();
        v.extend((0..=n).rev().map(|i| inner_curve(q * i as f64 / n as f64)));
        v
    }

    fn to_svg(p: P, side: Side) -> P {
        match side {
            Side::Left => [AX - p[0], BY - p[1]],
            Side::Right => [AX + p[0], BY - p[1]],
        }
    }

    fn polygon(side: Side) -> String {
        let pts: Vec<String> = bowl_rz(40)
            .into_iter()
            .map(|p| {
                let q = to_svg(p, side);
                format!("{},{}", q[0], q[1])
            })
            .collect();
        format!(r#"<polygon points="{}" fill="black"/>"#, pts.join(" "))
    }

    /// The same section as a path with relative commands and one cubic per quarter ellipse.
    fn bezier_path() -> String {
        let k = 4.0 / 3.0 * (std::f64::consts::FRAC_PI_8).tan();
        // Outer: (0,0) -> (R,H), centre (0,H); inner: (R-T,H) -> (0,T), centre (0,H).
        let ri = R - T;
        let hi = H - T;
        // In SVG units (x = AX - r, y = BY - z), relative to the current point.
        format!(
            "m {} {} c {} 0 {} {} {} {} h {} c 0 {} {} {} {} {} v {} z",
            AX,
            BY,
            -k * R,
            -R,
            -(H - k * H),
            -R,
            -H,
            T,
            k * hi,
            ri - k * ri,
            hi,
            ri,
            hi,
            T
        )
    }

    fn svg_doc(body: &str) -> String {
        format!(
            r#"<?xml version="1.0"?><svg xmlns="http://www.w3.org/2000/svg" width="220" height="120">{body}</svg>"#
        )
    }

    const AXIS_LINE: &str = r#"<line x1="100" y1="90" x2="100" y2="30" stroke="black" stroke-dasharray="8 2 1 2"/>
        <line x1="20" y1="40" x2="100" y2="40" stroke="black"/>
        <rect x="10" y="100" width="20" height="1"/>"#;
    const AXIS_LINE_RIGHT: &str = r#"<path d="M100 95 V 70 M 100 68 V 40 M 100 38 V 25"/>"#;

    fn parse(text: &str, params: &SvgProfileParams) -> DrawnProfile {
        match parse_svg_profile(text, Path::new("synthetic.svg"), params) {
            Ok(p) => p,
            Err(e) => panic!("{e}"),
        }
    }

    fn dist_to_curve(p: P, f: impl Fn(f64) -> P, scale: f64) -> f64 {
        let q = std::f64::consts::FRAC_PI_2;
        let c: Vec<P> = (0..=4000)
            .map(|i| {
                let v = f(q * i as f64 / 4000.0);
                [v[0] * scale, v[1] * scale]
            })
            .collect();
        c.windows(2)
            .map(|w| dist_to_segment(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Checks the recovered walls against the analytic curves scaled by `scale`.
    fn check_bowl(p: &DrawnProfile, scale: f64, tol: f64) {
        assert!(p.reaches_axis, "{:?}", p.notes);
        assert!(p.outer.len() > 3 && p.inner.len() > 3);
        for q in &p.outer {
            let d = dist_to_curve(*q, outer_curve, scale);
            assert!(d <= tol * scale, "outer point {q:?} off by {d}");
        }
        for q in &p.inner[1..] {
            let d = dist_to_curve(*q, inner_curve, scale);
            assert!(d <= tol * scale, "inner point {q:?} off by {d}");
        }
        let near = |a: P, b: P| dist(a, [b[0] * scale, b[1] * scale]) <= tol * scale;
        assert!(
            near(p.outer[0], [0.0, 0.0]),
            "outer starts at {:?}",
            p.outer[0]
        );
        assert!(near(*p.outer.last().unwrap(), [R, H]));
        assert!(near(p.lip, [R, H]), "lip {:?}", p.lip);
        assert_eq!(p.inner[0], p.lip);
        assert!(near(*p.inner.last().unwrap(), [0.0, T]));
        assert!(signed_area(&p.section) > 0.0);
        assert_ne!(p.section.first(), p.section.last());
        let area = signed_area(&p.section);
        let expect = signed_area(&bowl_rz(200)) * scale * scale;
        assert!((area - expect).abs() < 0.02 * expect, "{area} vs {expect}");
    }

    #[test]
    fn polygon_without_axis_line_uses_the_floor_cut() {
        let p = parse(&svg_doc(&polygon(Side::Left)), &SvgProfileParams::default());
        assert_eq!(p.axis, AxisSource::FloorCut);
        assert_eq!(p.side, Side::Left);
        assert_eq!(p.mm_per_unit, None);
        check_bowl(&p, 1.0, 1e-9);
    }

    #[test]
    fn polygon_with_dash_dot_axis_line() {
        let body = format!("{}{}", polygon(Side::Left), AXIS_LINE);
        let p = parse(&svg_doc(&body), &SvgProfileParams::default());
        assert_eq!(p.axis, AxisSource::Line);
        assert_eq!(p.side, Side::Left);
        check_bowl(&p, 1.0, 1e-9);
    }

    #[test]
    fn relative_bezier_path() {
        let body = format!(r#"<path d="{}"/>"#, bezier_path());
        let p = parse(&svg_doc(&body), &SvgProfileParams::default());
        assert_eq!(p.axis, AxisSource::FloorCut);
        // A single cubic per quarter ellipse deviates by 2.7e-4 of the radius.
        check_bowl(&p, 1.0, 0.03);
    }

    #[test]
    fn transformed_group() {
        let body = format!(
            r#"<g transform="translate(30 40) scale(2)"><g transform="rotate(0)">{}</g>{}</g>"#,
            polygon(Side::Left),
            AXIS_LINE
        );
        let p = parse(&svg_doc(&body), &SvgProfileParams::default());
        assert_eq!(p.axis, AxisSource::Line);
        check_bowl(&p, 2.0, 1e-9);
        // The axis in root user units after the transforms.
        let given = SvgProfileParams {
            axis_x: Some(30.0 + 2.0 * AX),
            ..Default::default()
        };
        let g = parse(&svg_doc(&body), &given);
        assert_eq!(g.axis, AxisSource::Given);
        check_bowl(&g, 2.0, 1e-9);
    }

    #[test]
    fn view_box_in_millimetres() {
        let text = format!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="200mm" height="100mm" viewBox="0 0 400 200"><path d="{}"/></svg>"#,
            bezier_path()
        );
        let p = parse(&text, &SvgProfileParams::default());
        let mm = p.mm_per_unit.unwrap();
        assert!((mm - 0.5).abs() <= 1e-9 * 0.5, "{mm}");
        check_bowl(&p, 0.5, 0.03);
        // Inches, and a given scale overriding the file's.
        let inch = text.replace("200mm", "8in").replace("100mm", "4in");
        let q = parse(&inch, &SvgProfileParams::default());
        let mm = q.mm_per_unit.unwrap();
        assert!((mm - 8.0 * 25.4 / 400.0).abs() <= 1e-9 * mm);
        let given = SvgProfileParams {
            scale_mm_per_unit: Some(0.25),
            ..Default::default()
        };
        let g = parse(&text, &given);
        assert_eq!(g.mm_per_unit, Some(0.25));
        check_bowl(&g, 0.25, 0.03);
        // px and bare numbers are no physical scale.
        let px = text.replace("200mm", "200px").replace("100mm", "100");
        assert_eq!(parse(&px, &SvgProfileParams::default()).mm_per_unit, None);
    }

    #[test]
    fn mirrored_section_on_the_right() {
        let with = format!("{}{}", polygon(Side::Right), AXIS_LINE_RIGHT);
        let p = parse(&svg_doc(&with), &SvgProfileParams::default());
        assert_eq!(p.axis, AxisSource::Line);
        assert_eq!(p.side, Side::Right);
        check_bowl(&p, 1.0, 1e-9);
        let right = SvgProfileParams {
            side: Some(Side::Right),
            ..Default::default()
        };
        let without = parse(&svg_doc(&polygon(Side::Right)), &right);
        assert_eq!(without.axis, AxisSource::FloorCut);
        assert_eq!(without.side, Side::Right);
        check_bowl(&without, 1.0, 1e-9);
    }

    #[test]
    fn sherd_with_given_axis_and_assumed_axis() {
        // The upper part of the bowl wall only (z >= 20), drawn as a closed polygon.
        let q = std::f64::consts::FRAC_PI_2;
        let th0 = (1.0f64 - 20.0 / H).acos();
        let mut rz: Vec<P> = (0..=30)
            .map(|i| outer_curve(th0 + (q - th0) * i as f64 / 30.0))
            .collect();
        let thi = (1.0 - (20.0 - T) / (H - T)).acos();
        rz.extend(
            (0..=30)
                .rev()
                .map(|i| inner_curve(thi + (q - thi) * i as f64 / 30.0)),
        );
        let pts: Vec<String> = rz
            .iter()
            .map(|p| format!("{} {}", AX - p[0], BY - p[1]))
            .collect();
        let body = format!(r#"<polygon points="{}"/>"#, pts.join(" "));
        let given = SvgProfileParams {
            axis_x: Some(AX),
            ..Default::default()
        };
        let p = parse(&svg_doc(&body), &given);
        assert!(!p.reaches_axis);
        assert_eq!(p.axis, AxisSource::Given);
        assert_eq!(p.side, Side::Left);
        assert!((p.lip[0] - R).abs() < 1e-9 && (p.lip[1] - 20.0).abs() < 1e-9);
        // The bottom face is one edge: its first vertex may belong to either wall.
        for w in &p.outer[1..] {
            assert!(dist_to_curve([w[0], w[1] + 20.0], outer_curve, 1.0) < 1e-5);
        }
        for w in &p.inner[1..] {
            assert!(dist_to_curve([w[0], w[1] + 20.0], inner_curve, 1.0) < 1e-5);
        }
        let a = parse(&svg_doc(&body), &SvgProfileParams::default());
        assert_eq!(a.axis, AxisSource::Assumed);
        assert!(!a.reaches_axis);
        assert!(a.notes.iter().any(|n| n.contains("not absolute")));
        assert!(a.section.iter().all(|p| p[0] >= 0.0));
    }

    #[test]
    fn open_line_is_an_outer_profile() {
        let pts: Vec<String> = (0..=40)
            .map(|i| {
                let p = to_svg(
                    outer_curve(std::f64::consts::FRAC_PI_2 * i as f64 / 40.0),
                    Side::Left,
                );
                format!("{},{}", p[0], p[1])
            })
            .collect();
        let body = format!(
            r#"<polyline points="{}" fill="none"/>{}"#,
            pts.join(" "),
            AXIS_LINE
        );
        let p = parse(&svg_doc(&body), &SvgProfileParams::default());
        assert!(p.inner.is_empty());
        assert_eq!(p.outer.len(), 41);
        assert_eq!(p.axis, AxisSource::Line);
        assert!(p.reaches_axis);
        for q in &p.outer {
            assert!(dist_to_curve(*q, outer_curve, 1.0) < 1e-9);
        }
        assert!(dist(p.lip, [R, H]) < 1e-9);
    }

    #[test]
    fn arcs_transforms_and_hidden_content() {
        // A full circle of radius 10 from two arcs, rotated about its centre: stays on the circle.
        let text = svg_doc(
            r#"<defs><rect width="500" height="500"/></defs>
               <g display="none"><rect width="400" height="400"/></g>
               <text>ignored</text>
               <path transform="rotate(30 50 50)" d="M40 50a10 10 0 1 1 20 0A10 10 0 1 1 40 50z"/>"#,
        );
        let shapes = {
            let doc = roxmltree::Document::parse(&text).unwrap();
            let mut rd = Reader {
                file: Path::new("t.svg"),
                raw: Vec::new(),
            };
            rd.walk_children(doc.root_element(), Affine::IDENTITY, 1)
                .unwrap();
            flatten_all(Path::new("t.svg"), rd.raw).unwrap()
        };
        assert_eq!(shapes.len(), 1);
        assert!(shapes[0].closed);
        for p in &shapes[0].pts {
            assert!((dist(*p, [50.0, 50.0]) - 10.0).abs() < 1e-3, "{p:?}");
        }
        let a = signed_area(&shapes[0].pts).abs();
        assert!((a - std::f64::consts::PI * 100.0).abs() < 1.0, "{a}");
        // Transform lists.
        let m = parse_transform("translate(10,20) rotate(90) scale(2 3)").unwrap();
        let p = m.apply([1.0, 1.0]);
        assert!(
            (p[0] - 7.0).abs() < 1e-12 && (p[1] - 22.0).abs() < 1e-12,
            "{p:?}"
        );
        let s = parse_transform("skewX(45)").unwrap().apply([0.0, 1.0]);
        assert!((s[0] - 1.0).abs() < 1e-12);
        let s = parse_transform("skewY(45),matrix(1 0 0 1 0 0)")
            .unwrap()
            .apply([1.0, 0.0]);
        assert!((s[1] - 1.0).abs() < 1e-12);
        let c = parse_transform("rotate(180 5 5)")
            .unwrap()
            .apply([0.0, 0.0]);
        assert!((c[0] - 10.0).abs() < 1e-12 && (c[1] - 10.0).abs() < 1e-12);
        assert!(parse_transform("spin(3)").is_err());
        assert!(parse_transform("rotate(1 2)").is_err());
        // Implicit repeats, S, Q, T, H, V and compact numbers.
        let subs = parse_path_data(
            "M0,0L10-5.5.5,1e1S20 10 30 0Q35 5 40 0T50 0H60V10h-5v-5z",
            Affine::IDENTITY,
        )
        .unwrap();
        assert_eq!(subs.len(), 1);
        assert!(subs[0].closed);
        assert_eq!(subs[0].segs.len(), 9);
    }

    #[test]
    fn serde_names_are_snake_case() {
        let j = serde_json::to_string(&(AxisSource::FloorCut, Side::Right)).unwrap();
        assert_eq!(j, r#"["floor_cut","right"]"#);
        let p: SvgProfileParams = serde_json::from_str(r#"{"side":"left"}"#).unwrap();
        assert_eq!(p.side, Some(Side::Left));
        assert_eq!(p.axis_x, None);
    }

    #[test]
    fn nested_viewport_and_rounded_rect() {
        // A nested <svg> maps its viewBox 0 0 50 25 onto 100 x 50 at (10, 20): scale 2.
        let text = svg_doc(&format!(
            r#"<svg x="10" y="20" width="100" height="50" viewBox="0 0 50 25"><g transform="translate(-50 -40) scale(0.5)">{}</g></svg>"#,
            polygon(Side::Left)
        ));
        let p = parse(&text, &SvgProfileParams::default());
        assert_eq!(p.axis, AxisSource::FloorCut);
        check_bowl(&p, 1.0, 1e-9);
        let shapes = {
            let doc = roxmltree::Document::parse(
                r#"<svg><rect x="0" y="0" width="20" height="10" rx="2"/></svg>"#,
            )
            .unwrap();
            let mut rd = Reader {
                file: Path::new("t.svg"),
                raw: Vec::new(),
            };
            rd.walk_children(doc.root_element(), Affine::IDENTITY, 1)
                .unwrap();
            flatten_all(Path::new("t.svg"), rd.raw).unwrap()
        };
        let a = signed_area(&shapes[0].pts).abs();
        let expect = 200.0 - (4.0 - std::f64::consts::PI) * 4.0;
        assert!((a - expect).abs() < 0.15, "{a} vs {expect}");
    }

    fn err(text: &str) -> SvgError {
        match parse_svg_profile(
            text,
            Path::new("bad_drawing.svg"),
            &SvgProfileParams::default(),
        ) {
            Ok(p) => panic!("expected an error, got {p:?}"),
            Err(e) => {
                assert!(e.to_string().contains("bad_drawing.svg"), "{e}");
                e
            }
        }
    }

    #[test]
    fn errors_name_the_file_and_the_problem() {
        assert!(matches!(err(""), SvgError::Empty { .. }));
        assert!(matches!(err("   \n"), SvgError::Empty { .. }));
        assert!(matches!(err("this is not xml"), SvgError::Xml { .. }));
        assert!(matches!(err("<svg><g></svg>"), SvgError::Xml { .. }));
        assert!(matches!(
            err("<html><body/></html>"),
            SvgError::NotSvg { .. }
        ));
        let e = err(&svg_doc(r#"<path d="M 10 20 L x"/>"#));
        assert!(matches!(e, SvgError::PathData { position: 11, .. }), "{e}");
        assert!(e.to_string().contains("line 1"), "{e}");
        assert!(matches!(
            err(&svg_doc(r#"<path d="L 10 20"/>"#)),
            SvgError::PathData { .. }
        ));
        assert!(matches!(
            err(&svg_doc(r#"<path d="M 10 20 A 1 1 0 2 1 5 5"/>"#)),
            SvgError::PathData { .. }
        ));
        let e = err(&svg_doc(r#"<polygon points="0,0 NaN,1 2,2"/>"#));
        assert!(
            matches!(e, SvgError::Attribute { ref attribute, .. } if attribute == "points"),
            "{e}"
        );
        let e = err(&svg_doc(r#"<polygon points="0,0 1e400,1 2,2"/>"#));
        assert!(matches!(e, SvgError::NonFinite { .. }), "{e}");
        let e = err(&svg_doc(
            r#"<g transform="scale(1e300)"><polygon points="0,0 1e10,1 2,2"/></g>"#,
        ));
        assert!(matches!(e, SvgError::NonFinite { .. }), "{e}");
        let e = err(&svg_doc(r#"<polyline points="0,0 1"/>"#));
        assert!(matches!(e, SvgError::Attribute { .. }), "{e}");
        let e = err(&svg_doc(
            r#"<g transform="rotate(x)"><line x1="0" x2="1"/></g>"#,
        ));
        assert!(
            matches!(e, SvgError::Attribute { ref attribute, .. } if attribute == "transform"),
            "{e}"
        );
        let e = err(r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 -1 3"/>"#);
        assert!(matches!(e, SvgError::Attribute { .. }), "{e}");
        let e = err(r#"<svg xmlns="http://www.w3.org/2000/svg" preserveAspectRatio="xMidéMi"/>"#);
        assert!(matches!(e, SvgError::Attribute { .. }), "{e}");
        let e = err(&svg_doc("<path d=\"M 1 2 L 3 4 é\"/>"));
        assert!(matches!(e, SvgError::PathData { .. }), "{e}");
        let e = err(&svg_doc(r#"<text>no shapes</text>"#));
        assert!(matches!(e, SvgError::NoShapes { .. }), "{e}");
        let e = err(&svg_doc(r#"<line x1="5" y1="0" x2="5" y2="50"/>"#));
        assert!(matches!(e, SvgError::NoShapes { .. }), "{e}");
        let e = err(&svg_doc(r#"<line x1="0" y1="5" x2="50" y2="5"/>"#));
        assert!(matches!(e, SvgError::NoShapes { .. }), "{e}");
        let bad = SvgProfileParams {
            axis_x: Some(f64::NAN),
            ..Default::default()
        };
        let e = parse_svg_profile(
            &svg_doc(&polygon(Side::Left)),
            Path::new("bad_drawing.svg"),
            &bad,
        )
        .unwrap_err();
        assert!(matches!(e, SvgError::Params { .. }) && e.to_string().contains("bad_drawing.svg"));
        let e = read_svg_profile(
            Path::new("/nonexistent/bad_drawing.svg"),
            &SvgProfileParams::default(),
        )
        .unwrap_err();
        assert!(matches!(e, SvgError::Io { .. }) && e.to_string().contains("bad_drawing.svg"));
    }

    #[test]
    fn self_touching_outline_does_not_fail() {
        // A bow tie and a figure with a repeated vertex and a spike.
        let body = r#"<polygon points="0,0 50,60 50,0 0,40"/>"#;
        let p = parse(&svg_doc(body), &SvgProfileParams::default());
        assert!(!p.outer.is_empty());
        let body = r#"<polygon points="0,0 40,0 40,0 40,30 90,30.2 40,30.4 40,60 0,60 0,60 0,0"/>"#;
        let p = parse(&svg_doc(body), &SvgProfileParams::default());
        assert!(!p.outer.is_empty() && !p.inner.is_empty());
        assert!(p.outer.windows(2).all(|w| w[0] != w[1]));
    }

    fn smoggii_dir() -> Option<PathBuf> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/data/profiles_2d_terra_sigillata_smoggii");
        if dir.is_dir() {
            return Some(dir);
        }
        if std::env::var_os("CI").is_some() {
            panic!("{} is missing", dir.display());
        }
        eprintln!("notice: {} is absent; test skipped", dir.display());
        None
    }

    #[test]
    fn smoggii_profiles() {
        let Some(dir) = smoggii_dir() else {
            return;
        };
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "svg"))
            .collect();
        files.sort();
        assert_eq!(files.len(), 45);
        let mut reaching = Vec::new();
        let mut failures = Vec::new();
        for f in &files {
            let name = f.file_stem().unwrap().to_string_lossy().to_string();
            let p = match read_svg_profile(f, &SvgProfileParams::default()) {
                Ok(p) => p,
                Err(e) => panic!("{e}"),
            };
            assert!(!p.outer.is_empty() && !p.inner.is_empty(), "{name}");
            assert_eq!(p.side, Side::Left, "{name}");
            assert_eq!(p.mm_per_unit, None, "{name}");
            let top = p
                .section
                .iter()
                .map(|q| q[1])
                .fold(f64::NEG_INFINITY, f64::max);
            assert!((top - 150.0).abs() < 1.0, "{name}: height {top}");
            assert!(p.lip[1] >= top - 1.0, "{name}: lip {:?}", p.lip);
            assert_eq!(p.outer.last(), Some(&p.lip), "{name}");
            assert_eq!(p.inner.first(), Some(&p.lip), "{name}");
            // Below the rim, the outer wall lies outside the inner wall (mean radius in a band
            // 15 to 37.5 units below the top), or below it where the band is empty.
            let band = |w: &[P]| -> (f64, f64, usize) {
                let v: Vec<&P> = w
                    .iter()
                    .filter(|q| q[1] <= top - 15.0 && q[1] >= top - 37.5)
                    .collect();
                let k = v.len().max(1) as f64;
                (
                    v.iter().map(|q| q[0]).sum::<f64>() / k,
                    v.iter().map(|q| q[1]).sum::<f64>() / k,
                    v.len(),
                )
            };
            let (ro, zo, no) = band(&p.outer);
            let (ri, zi, ni) = band(&p.inner);
            let ok = if no > 0 && ni > 0 { ro >= ri } else { zo <= zi };
            if !ok {
                failures.push(format!("{name}: outer ({ro}, {zo}) inner ({ri}, {zi})"));
            }
            let doc = std::fs::read_to_string(f).unwrap();
            let pts: Vec<P> = {
                let d = roxmltree::Document::parse(&doc).unwrap();
                let mut rd = Reader {
                    file: f,
                    raw: Vec::new(),
                };
                rd.walk_children(d.root_element(), Affine::IDENTITY, 1)
                    .unwrap();
                flatten_all(f, rd.raw).unwrap().remove(0).pts
            };
            let (lo, hi) = bbox(&pts);
            let cut = floor_cut(&pts, Side::Left, hi[1] - lo[1]);
            eprintln!(
                "{name:24} {:?} reaches={} outer={} inner={} cut={:?}",
                p.axis,
                p.reaches_axis,
                p.outer.len(),
                p.inner.len(),
                cut.map(|c| (c.cut, c.angles))
            );
            for n in &p.notes {
                if n.contains("crossed") {
                    eprintln!("    {n}");
                }
            }
            if p.reaches_axis {
                reaching.push(name);
            }
        }
        eprintln!(
            "reaching the axis ({}): {}",
            reaching.len(),
            reaching.join(", ")
        );
        assert!(failures.is_empty(), "{failures:#?}");
    }
}
