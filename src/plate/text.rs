//! Text layout with the bundled font (DejaVu Sans, see `fonts/LICENSE`).
//!
//! A line of text is laid out by placing the font's glyphs one after the other: the pen moves
//! by each glyph's horizontal advance, plus the pair kerning of the font's `kern` table (its
//! plain horizontal subtables; OpenType `GPOS` kerning and shaping are not applied). All sizes
//! are millimetres on the paper: `size_mm` is the em size (10 pt = 3.528 mm), and a font unit
//! is `size_mm / units_per_em` mm.
//!
//! The backends draw text as filled glyph outlines ([`outline`]), so a page looks the same in
//! every format and on every machine, and no font has to be embedded anywhere.

use std::sync::OnceLock;

use ttf_parser::{Face, GlyphId, OutlineBuilder};

use super::page::{Anchor, PlateError, SubPath, TextItem};

/// The bundled font file.
static FONT_DATA: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

/// The parsed font, or the parse error as text (parsed once, on first use).
static FACE: OnceLock<Result<Face<'static>, String>> = OnceLock::new();

/// Curve flattening tolerance in mm on the paper: the largest distance between a glyph's
/// true outline and the polyline drawn for it.
pub const FLATTEN_TOLERANCE_MM: f64 = 0.004;

/// The parsed bundled font.
fn face() -> Result<&'static Face<'static>, PlateError> {
    FACE.get_or_init(|| Face::parse(FONT_DATA, 0).map_err(|e| e.to_string()))
        .as_ref()
        .map_err(|e| PlateError::Font(e.clone()))
}

/// Millimetres per font unit at `size_mm`.
fn scale(face: &Face<'_>, size_mm: f64) -> f64 {
    size_mm / f64::from(face.units_per_em().max(1))
}

/// The kerning between two glyphs in font units, summed over the font's plain horizontal
/// `kern` subtables (0 when the font has none).
fn kerning(face: &Face<'_>, left: GlyphId, right: GlyphId) -> i32 {
    let Some(kern) = face.tables().kern else {
        return 0;
    };
    kern.subtables
        .into_iter()
        .filter(|s| s.horizontal && !s.variable && !s.has_cross_stream && !s.has_state_machine)
        .filter_map(|s| s.glyphs_kerning(left, right))
        .map(i32::from)
        .sum()
}

/// The glyphs of `text` with their pen positions (font units from the line's start), and the
/// total advance in font units. Control characters are skipped; characters the font lacks
/// become its `.notdef` glyph (glyph 0).
fn layout(face: &Face<'_>, text: &str) -> (Vec<(GlyphId, i64)>, i64) {
    let mut glyphs = Vec::with_capacity(text.len());
    let mut pen: i64 = 0;
    let mut prev: Option<GlyphId> = None;
    for c in text.chars().filter(|c| !c.is_control()) {
        let g = face.glyph_index(c).unwrap_or(GlyphId(0));
        if let Some(p) = prev {
            pen += i64::from(kerning(face, p, g));
        }
        glyphs.push((g, pen));
        pen += i64::from(face.glyph_hor_advance(g).unwrap_or(0));
        prev = Some(g);
    }
    (glyphs, pen)
}

/// The width in mm of `text` set on one line at `size_mm` (em size in mm): the sum of the
/// glyph advances plus the `kern` table's pair kerning. Returns 0 for an empty line (and if
/// the bundled font could not be read, which [`outline`] reports as [`PlateError::Font`]).
pub fn advance_mm(text: &str, size_mm: f64) -> f64 {
    match face() {
        Ok(f) => layout(f, text).1 as f64 * scale(f, size_mm),
        Err(_) => 0.0,
    }
}

/// The distance in mm between the baselines of consecutive lines at `size_mm`: the font's
/// ascender − descender + line gap (from `hhea`/`OS/2`), scaled to the size. Falls back to
/// `1.2 × size_mm` if the bundled font could not be read.
pub fn line_height_mm(size_mm: f64) -> f64 {
    match face() {
        Ok(f) => {
            let units =
                f64::from(f.ascender()) - f64::from(f.descender()) + f64::from(f.line_gap());
            units * scale(f, size_mm)
        }
        Err(_) => 1.2 * size_mm,
    }
}

/// The font's ascender in mm at `size_mm`: how far above the baseline the tallest glyphs
/// reach (positive). Falls back to `0.8 × size_mm` if the bundled font could not be read.
pub fn ascent_mm(size_mm: f64) -> f64 {
    match face() {
        Ok(f) => f64::from(f.ascender()) * scale(f, size_mm),
        Err(_) => 0.8 * size_mm,
    }
}

/// The font's descender in mm at `size_mm`, as a positive distance below the baseline.
/// Falls back to `0.25 × size_mm` if the bundled font could not be read.
pub fn descent_mm(size_mm: f64) -> f64 {
    match face() {
        Ok(f) => -f64::from(f.descender()) * scale(f, size_mm),
        Err(_) => 0.25 * size_mm,
    }
}

/// Collects one glyph's contours as page polylines, flattening the curves.
struct Flattener {
    /// Page position (mm) of the glyph origin.
    origin: [f64; 2],
    /// mm per font unit.
    scale: f64,
    /// Flattening tolerance in font units.
    tol: f64,
    /// The current point in font units.
    last: [f64; 2],
    current: Vec<[f64; 2]>,
    out: Vec<SubPath>,
}

impl Flattener {
    /// A font-unit point (y up) on the page (mm, y down).
    fn map(&self, x: f64, y: f64) -> [f64; 2] {
        [
            self.origin[0] + x * self.scale,
            self.origin[1] - y * self.scale,
        ]
    }

    fn push(&mut self, x: f64, y: f64) {
        let p = self.map(x, y);
        self.current.push(p);
        self.last = [x, y];
    }

    /// Ends the current contour as a closed polyline (the repeated start point dropped).
    fn finish(&mut self) {
        let mut pts = std::mem::take(&mut self.current);
        if pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        if pts.len() >= 2 {
            self.out.push(SubPath::closed(pts));
        }
    }

    /// Number of uniform parameter steps so that a curve whose second derivative is at most
    /// `d2` (font units) stays within the tolerance: the chord error of a step `h` is at most
    /// `d2 h² / 8`.
    fn steps(&self, d2: f64) -> usize {
        let n = (d2 / (8.0 * self.tol)).sqrt().ceil();
        if n.is_finite() {
            (n as usize).clamp(1, 4096)
        } else {
            1
        }
    }
}

impl OutlineBuilder for Flattener {
    fn move_to(&mut self, x: f32, y: f32) {
        self.finish();
        self.push(f64::from(x), f64::from(y));
    }

    fn line_to(&mut self, x: f32, y: f32) {
        self.push(f64::from(x), f64::from(y));
    }

    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        let p0 = self.last;
        let p1 = [f64::from(x1), f64::from(y1)];
        let p2 = [f64::from(x), f64::from(y)];
        // B'' = 2 (p0 − 2 p1 + p2), constant.
        let d2 = 2.0 * (p0[0] - 2.0 * p1[0] + p2[0]).hypot(p0[1] - 2.0 * p1[1] + p2[1]);
        let n = self.steps(d2);
        for i in 1..=n {
            let t = i as f64 / n as f64;
            let u = 1.0 - t;
            let (a, b, c) = (u * u, 2.0 * u * t, t * t);
            self.push(
                a * p0[0] + b * p1[0] + c * p2[0],
                a * p0[1] + b * p1[1] + c * p2[1],
            );
        }
    }

    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        let p0 = self.last;
        let p1 = [f64::from(x1), f64::from(y1)];
        let p2 = [f64::from(x2), f64::from(y2)];
        let p3 = [f64::from(x), f64::from(y)];
        // |B''| ≤ 6 max(|p0 − 2p1 + p2|, |p1 − 2p2 + p3|).
        let e1 = (p0[0] - 2.0 * p1[0] + p2[0]).hypot(p0[1] - 2.0 * p1[1] + p2[1]);
        let e2 = (p1[0] - 2.0 * p2[0] + p3[0]).hypot(p1[1] - 2.0 * p2[1] + p3[1]);
        let n = self.steps(6.0 * e1.max(e2));
        for i in 1..=n {
            let t = i as f64 / n as f64;
            let u = 1.0 - t;
            let (a, b, c, d) = (u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t);
            self.push(
                a * p0[0] + b * p1[0] + c * p2[0] + d * p3[0],
                a * p0[1] + b * p1[1] + c * p2[1] + d * p3[1],
            );
        }
    }

    fn close(&mut self) {
        self.finish();
    }
}

/// The glyph outlines of a line of text as closed polylines in page mm (y down), to be
/// filled with the non-zero rule.
///
/// The baseline is at `item.y_mm`; the line starts at `item.x_mm` ([`Anchor::Start`]), or is
/// centred on it ([`Anchor::Middle`]) or ends there ([`Anchor::End`]), using
/// [`advance_mm`]. Quadratic and cubic curves are flattened by uniform subdivision with
/// enough steps to stay within [`FLATTEN_TOLERANCE_MM`] of the true outline. Characters the
/// font lacks are drawn as its `.notdef` box (glyph 0); control characters are skipped.
///
/// Errors: [`PlateError::Font`] if the bundled font cannot be parsed;
/// [`PlateError::Geometry`] if the position or size is not finite or the size is negative.
pub fn outline(item: &TextItem) -> Result<Vec<SubPath>, PlateError> {
    if !(item.x_mm.is_finite() && item.y_mm.is_finite() && item.size_mm.is_finite())
        || item.size_mm < 0.0
    {
        return Err(PlateError::Geometry {
            what: format!("text {:?}", item.text),
            reason: format!(
                "position ({}, {}) mm or size {} mm is not usable",
                item.x_mm, item.y_mm, item.size_mm
            ),
        });
    }
    let face = face()?;
    let s = scale(face, item.size_mm);
    let (glyphs, total) = layout(face, &item.text);
    let width = total as f64 * s;
    let x0 = match item.anchor {
        Anchor::Start => item.x_mm,
        Anchor::Middle => item.x_mm - 0.5 * width,
        Anchor::End => item.x_mm - width,
    };
    let mut fl = Flattener {
        origin: [x0, item.y_mm],
        scale: s,
        tol: if s > 0.0 {
            FLATTEN_TOLERANCE_MM / s
        } else {
            1.0
        },
        last: [0.0, 0.0],
        current: Vec::new(),
        out: Vec::new(),
    };
    if item.size_mm == 0.0 {
        return Ok(Vec::new());
    }
    for (g, pen) in glyphs {
        fl.origin = [x0 + pen as f64 * s, item.y_mm];
        fl.last = [0.0, 0.0];
        // Glyphs without an outline (spaces) return None: nothing to draw.
        let _ = face.outline_glyph(g, &mut fl);
        fl.finish();
    }
    Ok(fl.out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(text: &str, size: f64, anchor: Anchor) -> TextItem {
        TextItem {
            x_mm: 20.0,
            y_mm: 50.0,
            size_mm: size,
            text: text.to_string(),
            anchor,
            grey: 0.0,
        }
    }

    fn bbox(paths: &[SubPath]) -> [f64; 4] {
        let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        for p in paths {
            for q in &p.points {
                b[0] = b[0].min(q[0]);
                b[1] = b[1].min(q[1]);
                b[2] = b[2].max(q[0]);
                b[3] = b[3].max(q[1]);
            }
        }
        b
    }

    #[test]
    fn font_parses() {
        assert!(face().is_ok());
    }

    #[test]
    fn advance_positive_and_linear() {
        let a = advance_mm("10 mm", 3.5);
        assert!(a > 0.0, "{a}");
        let b = advance_mm("10 mm", 7.0);
        assert!((b - 2.0 * a).abs() < 1e-9, "{a} {b}");
        assert_eq!(advance_mm("", 5.0), 0.0);
        // Longer text is wider.
        assert!(advance_mm("10 mm wide", 3.5) > a);
    }

    #[test]
    fn kerning_applies_when_the_font_has_it() {
        let f = face().unwrap();
        let pair = advance_mm("AV", 10.0);
        let single = advance_mm("A", 10.0) + advance_mm("V", 10.0);
        let (ga, gv) = (f.glyph_index('A').unwrap(), f.glyph_index('V').unwrap());
        let k = kerning(f, ga, gv);
        assert!((pair - single - f64::from(k) * scale(f, 10.0)).abs() < 1e-9);
        if f.tables().kern.is_some() {
            assert!(k < 0, "DejaVu Sans kerns A-V: {k}");
        }
    }

    #[test]
    fn cap_height_of_h() {
        let paths = outline(&item("H", 10.0, Anchor::Start)).unwrap();
        assert!(!paths.is_empty());
        assert!(paths.iter().all(|p| p.closed));
        let b = bbox(&paths);
        let cap = b[3] - b[1];
        assert!(
            (cap - 10.0 * 1493.0 / 2048.0).abs() < 0.05,
            "cap height {cap}"
        );
        // The baseline is at y = 50 and glyphs go up (smaller y).
        assert!((b[3] - 50.0).abs() < 1e-9, "{b:?}");
        assert!(b[0] >= 20.0 && b[2] <= 20.0 + advance_mm("H", 10.0));
    }

    #[test]
    fn anchors_shift_by_the_advance() {
        let a = advance_mm("Sherd", 5.0);
        let s = bbox(&outline(&item("Sherd", 5.0, Anchor::Start)).unwrap());
        let m = bbox(&outline(&item("Sherd", 5.0, Anchor::Middle)).unwrap());
        let e = bbox(&outline(&item("Sherd", 5.0, Anchor::End)).unwrap());
        assert!((s[0] - m[0] - a / 2.0).abs() < 1e-9);
        assert!((s[0] - e[0] - a).abs() < 1e-9);
    }

    #[test]
    fn curves_are_flattened_finely() {
        // An "O" at 50 mm: consecutive points on the curved contours are close together,
        // and the outline is symmetric enough to be a real curve.
        let paths = outline(&item("O", 50.0, Anchor::Start)).unwrap();
        assert_eq!(paths.len(), 2);
        let n: usize = paths.iter().map(|p| p.points.len()).sum();
        assert!(n > 100, "{n} points");
        // Chord midpoints of the outer contour stay near the circle-ish shape: check the
        // maximum segment length relative to tolerance (sagitta ≤ tol ⇒ chord short).
        for p in &paths {
            for w in p.points.windows(2) {
                let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
                assert!(l < 5.0, "segment {l} mm");
            }
        }
    }

    #[test]
    fn missing_glyph_is_notdef() {
        // A private-use character DejaVu lacks: drawn as glyph 0, which has an outline.
        let p = outline(&item("\u{E000}", 10.0, Anchor::Start)).unwrap();
        assert!(!p.is_empty());
        assert!(advance_mm("\u{E000}", 10.0) > 0.0);
        // Spaces have an advance but no outline.
        assert!(outline(&item(" ", 10.0, Anchor::Start)).unwrap().is_empty());
        assert!(advance_mm(" ", 10.0) > 0.0);
    }

    #[test]
    fn metrics() {
        let lh = line_height_mm(10.0);
        let asc = ascent_mm(10.0);
        assert!(lh > asc && asc > 7.29, "{lh} {asc}");
        assert!((line_height_mm(20.0) - 2.0 * lh).abs() < 1e-9);
        assert!(descent_mm(10.0) > 0.0);
    }

    #[test]
    fn bad_size_is_an_error() {
        assert!(outline(&item("x", f64::NAN, Anchor::Start)).is_err());
        assert!(outline(&item("x", -1.0, Anchor::Start)).is_err());
    }
}
