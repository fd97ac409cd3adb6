//! The SVG backend.
//!
//! The document is sized in millimetres with a `viewBox` in millimetres, so one user unit is
//! one millimetre on the paper and the file prints true to scale. Items are written in page
//! order: paths as `<path>` (fill first, then stroke, as SVG paints them), images as
//! `<image>` with an embedded grey (or grey-alpha) PNG drawn pixelated, and text as filled
//! glyph-outline paths from [`super::text::outline`], so it looks the same in every viewer
//! without fonts. Numbers are written with at most 4 decimals (0.1 µm), so the output is
//! the same text on every run.

use std::fmt::Write as _;

use super::page::{
    Fill, FillRule, ImageItem, Item, LineCap, LineJoin, Page, PlateError, Stroke, SubPath, TextItem,
};
use super::png::{MITER_LIMIT, grey_u8, image_png, validate_page};
use super::text;
use crate::render::output::{base64, xml_escape};

/// `v` with at most 4 decimals, trailing zeros dropped, no negative zero.
pub(crate) fn num(v: f64) -> String {
    let r = (v * 1e4).round() / 1e4;
    if r == 0.0 {
        return "0".to_string();
    }
    let mut s = format!("{r:.4}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    s
}

/// A grey level (0 black … 1 white) as `#rrggbb`.
fn colour(g: f32) -> String {
    let v = grey_u8(g);
    format!("#{v:02x}{v:02x}{v:02x}")
}

/// Text for XML: characters XML 1.0 does not allow dropped, then escaped.
fn xml_text(s: &str) -> String {
    let clean: String = s
        .chars()
        .filter(|&c| {
            matches!(c, '\t' | '\n' | '\r') || (c >= ' ' && c != '\u{FFFE}' && c != '\u{FFFF}')
        })
        .collect();
    xml_escape(&clean)
}

/// Path data for the sub-paths (`M … L … Z`); empty sub-paths are skipped.
fn path_data(subpaths: &[SubPath]) -> String {
    let mut d = String::new();
    for s in subpaths {
        for (i, p) in s.points.iter().enumerate() {
            if !d.is_empty() {
                d.push(' ');
            }
            d.push(if i == 0 { 'M' } else { 'L' });
            d.push_str(&num(p[0]));
            d.push(' ');
            d.push_str(&num(p[1]));
        }
        if s.closed && !s.points.is_empty() {
            d.push_str(" Z");
        }
    }
    d
}

fn fill_attrs(out: &mut String, fill: Option<&Fill>) {
    match fill {
        Some(f) => {
            let rule = match f.rule {
                FillRule::NonZero => "nonzero",
                FillRule::EvenOdd => "evenodd",
            };
            let _ = write!(out, " fill=\"{}\" fill-rule=\"{rule}\"", colour(f.grey));
        }
        None => out.push_str(" fill=\"none\""),
    }
}

fn stroke_attrs(out: &mut String, stroke: Option<&Stroke>) {
    let Some(s) = stroke.filter(|s| s.width_mm > 0.0) else {
        return;
    };
    let cap = match s.cap {
        LineCap::Butt => "butt",
        LineCap::Round => "round",
        LineCap::Square => "square",
    };
    let join = match s.join {
        LineJoin::Miter => "miter",
        LineJoin::Round => "round",
        LineJoin::Bevel => "bevel",
    };
    let _ = write!(
        out,
        " stroke=\"{}\" stroke-width=\"{}\" stroke-linecap=\"{cap}\" stroke-linejoin=\"{join}\" stroke-miterlimit=\"{}\"",
        colour(s.grey),
        num(s.width_mm),
        num(MITER_LIMIT)
    );
    if !s.dash_mm.is_empty() && s.dash_mm.iter().sum::<f64>() > 0.0 {
        let dash: Vec<String> = s.dash_mm.iter().map(|&d| num(d)).collect();
        let _ = write!(out, " stroke-dasharray=\"{}\"", dash.join(" "));
    }
}

fn write_path(
    out: &mut String,
    subpaths: &[SubPath],
    fill: Option<&Fill>,
    stroke: Option<&Stroke>,
) {
    let d = path_data(subpaths);
    if d.is_empty() {
        return;
    }
    let _ = write!(out, "<path d=\"{d}\"");
    fill_attrs(out, fill);
    stroke_attrs(out, stroke);
    out.push_str("/>\n");
}

fn write_image(out: &mut String, img: &ImageItem) -> Result<(), PlateError> {
    if img.width_px == 0 || img.height_px == 0 || img.width_mm <= 0.0 || img.height_mm <= 0.0 {
        return Ok(());
    }
    let png = image_png(img)?;
    let _ = writeln!(
        out,
        "<image x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>",
        num(img.x_mm),
        num(img.y_mm),
        num(img.width_mm),
        num(img.height_mm),
        base64(&png)
    );
    Ok(())
}

fn write_text(out: &mut String, t: &TextItem) -> Result<(), PlateError> {
    let outline = text::outline(t)?;
    let fill = Fill {
        grey: t.grey,
        rule: FillRule::NonZero,
    };
    write_path(out, &outline, Some(&fill), None);
    Ok(())
}

/// The page as an SVG document: `width`/`height` in mm and `viewBox="0 0 w h"` (one user
/// unit = 1 mm), a `<title>` with the page title, `<metadata id="sherd-provenance">` with
/// the provenance (XML-escaped), then the items in page order — paths with their fill
/// (`#rrggbb` grey, `fill-rule`) or `fill="none"` and stroke attributes (width, dashes,
/// caps, joins, miter limit 4), images as pixelated `<image>` elements with an embedded PNG
/// (fixed encoder settings), text as filled outline paths.
///
/// Errors: [`PlateError::Page`]/[`PlateError::Geometry`] for an unusable page (non-finite
/// coordinates, inconsistent image buffers), [`PlateError::Encode`] if an image cannot be
/// encoded, [`PlateError::Font`] if the bundled font cannot be read.
pub fn to_svg(page: &Page) -> Result<String, PlateError> {
    validate_page(page)?;
    let (w, h) = (num(page.width_mm), num(page.height_mm));
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{w}mm\" height=\"{h}mm\" viewBox=\"0 0 {w} {h}\">"
    );
    let _ = writeln!(out, "<title>{}</title>", xml_text(&page.title));
    let _ = writeln!(
        out,
        "<metadata id=\"sherd-provenance\">{}</metadata>",
        xml_text(&page.provenance)
    );
    for item in &page.items {
        match item {
            Item::Path(p) => {
                let stroke = p.stroke.as_ref().filter(|s| s.width_mm > 0.0);
                if p.fill.is_some() || stroke.is_some() {
                    write_path(&mut out, &p.subpaths, p.fill.as_ref(), stroke);
                }
            }
            Item::Image(i) => write_image(&mut out, i)?,
            Item::Text(t) => write_text(&mut out, t)?,
        }
    }
    out.push_str("</svg>\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::page::{A4_MM, Anchor};
    use super::*;

    fn page() -> Page {
        let mut page = Page::new(A4_MM[0], A4_MM[1]);
        page.title = "Plate 2 <Grube & 7>".into();
        page.provenance = "{\"mesh\": \"a<b>.ply\", \"sha256\": \"00ff\"}".into();
        page.path(
            vec![SubPath::rect(10.0, 20.0, 30.0, 40.5)],
            Some(Fill {
                grey: 0.5,
                rule: FillRule::EvenOdd,
            }),
            Some(Stroke::dashed(0.35, &[2.0, 1.0])),
        );
        page.line([1.0 / 3.0, 0.0], [100.0, -0.00001], Stroke::solid(0.25));
        page.items.push(Item::Image(ImageItem {
            x_mm: 50.0,
            y_mm: 60.0,
            width_mm: 20.0,
            height_mm: 10.0,
            width_px: 4,
            height_px: 2,
            grey: vec![0, 50, 100, 150, 200, 250, 255, 0],
            alpha: Some(vec![255; 8]),
        }));
        page.text(105.0, 280.0, 3.5, "Fig. 1", Anchor::Middle);
        page
    }

    #[test]
    fn numbers() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(0.1 + 0.2), "0.3");
        assert_eq!(num(1.0 / 3.0), "0.3333");
        assert_eq!(num(-0.00001), "0");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(210.0), "210");
    }

    #[test]
    fn header_metadata_and_items() {
        let svg = to_svg(&page()).unwrap();
        assert!(svg.contains("width=\"210mm\" height=\"297mm\" viewBox=\"0 0 210 297\""));
        assert!(svg.contains("<title>Plate 2 &lt;Grube &amp; 7&gt;</title>"));
        assert!(svg.contains(
            "<metadata id=\"sherd-provenance\">{&quot;mesh&quot;: &quot;a&lt;b&gt;.ply&quot;, &quot;sha256&quot;: &quot;00ff&quot;}</metadata>"
        ));
        assert!(svg.contains(
            "<path d=\"M10 20 L40 20 L40 60.5 L10 60.5 Z\" fill=\"#808080\" fill-rule=\"evenodd\" stroke=\"#000000\" stroke-width=\"0.35\""
        ));
        assert!(svg.contains("stroke-dasharray=\"2 1\""));
        assert!(svg.contains("<path d=\"M0.3333 0 L100 0\" fill=\"none\" stroke="));
        assert!(svg.contains(
            "<image x=\"50\" y=\"60\" width=\"20\" height=\"10\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,iVBORw0KGgo"
        ));
        // Text is outlines: a filled path, no <text>.
        assert!(!svg.contains("<text"));
        assert_eq!(svg.matches("<path").count(), 3);
        assert!(svg.ends_with("</svg>\n"));
        // No number has more than 4 decimals.
        for tok in svg.split(|c: char| !(c.is_ascii_digit() || c == '.')) {
            if let Some((_, frac)) = tok.split_once('.') {
                assert!(frac.len() <= 4, "{tok}");
            }
        }
    }

    #[test]
    fn deterministic() {
        assert_eq!(to_svg(&page()).unwrap(), to_svg(&page()).unwrap());
    }

    #[test]
    fn bad_page_is_an_error() {
        let mut p = page();
        p.line([0.0, f64::INFINITY], [1.0, 1.0], Stroke::solid(1.0));
        assert!(to_svg(&p).is_err());
    }
}
