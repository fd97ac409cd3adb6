//! The PDF backend (with `pdf-writer`).
//!
//! One page whose MediaBox is the page size in points (mm × 72 / 25.4). The content stream
//! starts with a `cm` that scales by 72 / 25.4 and flips y, so every coordinate, line width
//! and dash length after it is in page millimetres with y down, exactly as in the page
//! model. Paths are written with `re` (axis-aligned rectangles) or `m`/`l`/`h`, painted with
//! `f`/`f*` (fill), `S` (stroke) or `B`/`B*` (both), in DeviceGray (`g`/`G`); images are
//! DeviceGray image XObjects (Flate-compressed, with an SMask for alpha) placed with `cm` on
//! their rectangle; text is filled glyph outlines, so no font is embedded. The document
//! information has the title, `sherd <version>` as Creator and Producer, and the
//! provenance as Subject; there is no date, so the same page gives the same bytes.

use std::io::Write as _;

use flate2::Compression;
use flate2::write::ZlibEncoder;
use pdf_writer::types::{LineCapStyle, LineJoinStyle};
use pdf_writer::{Content, Filter, Finish, Name, Pdf, Rect, Ref, TextStr};

use super::page::{FillRule, ImageItem, Item, LineCap, LineJoin, Page, PlateError, SubPath};
use super::png::{MITER_LIMIT, grey_u8, validate_page};
use super::text;

/// Points per millimetre.
pub const PT_PER_MM: f64 = 72.0 / 25.4;

/// The fixed zlib level of all streams.
const ZLIB_LEVEL: u32 = 6;

fn encode_err(e: impl std::fmt::Display) -> PlateError {
    PlateError::Encode {
        format: "PDF",
        reason: e.to_string(),
    }
}

fn deflate(data: &[u8]) -> Result<Vec<u8>, PlateError> {
    let mut z = ZlibEncoder::new(Vec::new(), Compression::new(ZLIB_LEVEL));
    z.write_all(data).map_err(encode_err)?;
    z.finish().map_err(encode_err)
}

/// A coordinate in mm rounded to 0.1 µm, for compact, stable numbers.
fn c(v: f64) -> f32 {
    ((v * 1e4).round() / 1e4) as f32
}

/// A grey level as written (the 8-bit level all backends use).
fn g(v: f32) -> f32 {
    f32::from(grey_u8(v)) / 255.0
}

/// If `s` is an axis-aligned rectangle (as [`SubPath::rect`] makes), its `x, y, w, h`.
fn as_rect(s: &SubPath) -> Option<[f64; 4]> {
    if !s.closed || s.points.len() != 4 {
        return None;
    }
    let p = &s.points;
    // `re` runs x → x + w first, then y → y + h: the same corners in the same order.
    let same = p[0][1] == p[1][1] && p[1][0] == p[2][0] && p[2][1] == p[3][1] && p[3][0] == p[0][0];
    same.then(|| [p[0][0], p[0][1], p[1][0] - p[0][0], p[2][1] - p[1][1]])
}

/// Appends the sub-paths to the content stream.
fn path(content: &mut Content, subpaths: &[SubPath]) -> bool {
    let mut any = false;
    for s in subpaths {
        if s.points.is_empty() {
            continue;
        }
        any = true;
        if let Some([x, y, w, h]) = as_rect(s) {
            content.rect(c(x), c(y), c(w), c(h));
            continue;
        }
        content.move_to(c(s.points[0][0]), c(s.points[0][1]));
        for p in &s.points[1..] {
            content.line_to(c(p[0]), c(p[1]));
        }
        if s.closed {
            content.close_path();
        }
    }
    any
}

/// Writes an image as a DeviceGray XObject (plus an SMask for alpha); returns its name.
fn image(
    pdf: &mut Pdf,
    img: &ImageItem,
    next_id: &mut i32,
    xobjects: &mut Vec<(String, Ref)>,
) -> Result<String, PlateError> {
    let id = Ref::new(*next_id);
    *next_id += 1;
    let mask = match &img.alpha {
        Some(a) => {
            let mid = Ref::new(*next_id);
            *next_id += 1;
            let data = deflate(a)?;
            let mut m = pdf.image_xobject(mid, &data);
            m.filter(Filter::FlateDecode);
            m.width(img.width_px as i32);
            m.height(img.height_px as i32);
            m.color_space().device_gray();
            m.bits_per_component(8);
            m.finish();
            Some(mid)
        }
        None => None,
    };
    let data = deflate(&img.grey)?;
    let mut x = pdf.image_xobject(id, &data);
    x.filter(Filter::FlateDecode);
    x.width(img.width_px as i32);
    x.height(img.height_px as i32);
    x.color_space().device_gray();
    x.bits_per_component(8);
    if let Some(m) = mask {
        x.s_mask(m);
    }
    x.finish();
    let name = format!("Im{}", xobjects.len());
    xobjects.push((name.clone(), id));
    Ok(name)
}

/// The page as a one-page PDF (see the module documentation): MediaBox in points, a
/// Flate-compressed content stream in mm with y down, DeviceGray paths, images and text
/// outlines, and document information without dates, so the bytes are deterministic.
///
/// Errors: [`PlateError::Page`]/[`PlateError::Geometry`] for an unusable page,
/// [`PlateError::Encode`] if compression fails, [`PlateError::Font`] if the bundled font
/// cannot be read.
pub fn to_pdf(page: &Page) -> Result<Vec<u8>, PlateError> {
    to_pdf_pages(std::slice::from_ref(page))
}

/// Several pages as one PDF (catalogue plates), each as [`to_pdf`] draws it; the document
/// information (title, provenance) is the first page's.
pub fn to_pdf_pages(pages: &[Page]) -> Result<Vec<u8>, PlateError> {
    let Some(first) = pages.first() else {
        return Err(PlateError::Page("a PDF needs at least one page".into()));
    };
    for page in pages {
        validate_page(page)?;
    }
    let catalog_id = Ref::new(1);
    let pages_id = Ref::new(2);
    let info_id = Ref::new(3);
    let mut next_id = 4;
    let mut pdf = Pdf::new();
    let mut kids = Vec::with_capacity(pages.len());
    for page in pages {
        let page_id = Ref::new(next_id);
        let content_id = Ref::new(next_id + 1);
        next_id += 2;
        kids.push(page_id);
        let (wpt, hpt) = (page.width_mm * PT_PER_MM, page.height_mm * PT_PER_MM);
        let mut xobjects: Vec<(String, Ref)> = Vec::new();
        let mut content = Content::new();
        // mm, y down: x_pt = k·x, y_pt = H − k·y.
        let k = PT_PER_MM as f32;
        content.transform([k, 0.0, 0.0, -k, 0.0, hpt as f32]);
        draw_items(&mut pdf, &mut content, page, &mut next_id, &mut xobjects)?;
        let raw = content.finish();
        let stream = deflate(&raw)?;
        pdf.stream(content_id, &stream).filter(Filter::FlateDecode);
        let mut pg = pdf.page(page_id);
        pg.parent(pages_id)
            .media_box(Rect::new(0.0, 0.0, wpt as f32, hpt as f32))
            .contents(content_id);
        let mut res = pg.resources();
        let mut xo = res.x_objects();
        for (name, id) in &xobjects {
            xo.pair(Name(name.as_bytes()), *id);
        }
    }
    pdf.catalog(catalog_id).pages(pages_id);
    pdf.pages(pages_id)
        .kids(kids.iter().copied())
        .count(kids.len() as i32);
    let creator = format!("sherd {}", crate::VERSION);
    {
        let mut info = pdf.document_info(info_id);
        info.title(TextStr(&first.title));
        info.creator(TextStr(&creator));
        info.producer(TextStr(&creator));
        info.subject(TextStr(&first.provenance));
    }
    Ok(pdf.finish())
}

/// The items of `page` into `content` (images as XObjects of `pdf`).
fn draw_items(
    pdf: &mut Pdf,
    content: &mut Content,
    page: &Page,
    next_id: &mut i32,
    xobjects: &mut Vec<(String, Ref)>,
) -> Result<(), PlateError> {
    for item in &page.items {
        match item {
            Item::Path(p) => {
                let stroke = p.stroke.as_ref().filter(|s| s.width_mm > 0.0);
                if p.fill.is_none() && stroke.is_none() {
                    continue;
                }
                if let Some(f) = &p.fill {
                    content.set_fill_gray(g(f.grey));
                }
                if let Some(s) = stroke {
                    content.set_stroke_gray(g(s.grey));
                    content.set_line_width(c(s.width_mm));
                    content.set_line_cap(match s.cap {
                        LineCap::Butt => LineCapStyle::ButtCap,
                        LineCap::Round => LineCapStyle::RoundCap,
                        LineCap::Square => LineCapStyle::ProjectingSquareCap,
                    });
                    content.set_line_join(match s.join {
                        LineJoin::Miter => LineJoinStyle::MiterJoin,
                        LineJoin::Round => LineJoinStyle::RoundJoin,
                        LineJoin::Bevel => LineJoinStyle::BevelJoin,
                    });
                    content.set_miter_limit(MITER_LIMIT as f32);
                    let dashed = !s.dash_mm.is_empty() && s.dash_mm.iter().sum::<f64>() > 0.0;
                    let dash: Vec<f32> = if dashed {
                        s.dash_mm.iter().map(|&d| c(d)).collect()
                    } else {
                        Vec::new()
                    };
                    content.set_dash_pattern(dash, 0.0);
                }
                if !path(content, &p.subpaths) {
                    continue;
                }
                match (p.fill.map(|f| f.rule), stroke.is_some()) {
                    (Some(FillRule::NonZero), false) => content.fill_nonzero(),
                    (Some(FillRule::EvenOdd), false) => content.fill_even_odd(),
                    (Some(FillRule::NonZero), true) => content.fill_nonzero_and_stroke(),
                    (Some(FillRule::EvenOdd), true) => content.fill_even_odd_and_stroke(),
                    (None, _) => content.stroke(),
                };
            }
            Item::Image(img) => {
                if img.width_px == 0
                    || img.height_px == 0
                    || img.width_mm <= 0.0
                    || img.height_mm <= 0.0
                {
                    continue;
                }
                let name = image(pdf, img, next_id, xobjects)?;
                // The unit square's top (v = 1, the first image row) goes to y_mm.
                content.save_state();
                content.transform([
                    c(img.width_mm),
                    0.0,
                    0.0,
                    -c(img.height_mm),
                    c(img.x_mm),
                    c(img.y_mm + img.height_mm),
                ]);
                content.x_object(Name(name.as_bytes()));
                content.restore_state();
            }
            Item::Text(t) => {
                let outline = text::outline(t)?;
                if outline.iter().any(|s| !s.points.is_empty()) {
                    content.set_fill_gray(g(t.grey));
                    path(content, &outline);
                    content.fill_nonzero();
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::page::{A4_MM, Anchor, Fill, Stroke};
    use super::super::png::rasterize;
    use super::*;

    fn inflate(data: &[u8]) -> Vec<u8> {
        use std::io::Read;
        let mut out = Vec::new();
        flate2::read::ZlibDecoder::new(data)
            .read_to_end(&mut out)
            .unwrap();
        out
    }

    fn test_page() -> Page {
        let mut page = Page::new(A4_MM[0], A4_MM[1]);
        page.title = "Plate 1 — Grube 7".into();
        page.provenance = "{\"mesh\": \"sherd-12.ply\"}".into();
        page.path(
            vec![SubPath::rect(20.0, 30.0, 60.0, 25.0)],
            Some(Fill::black()),
            None,
        );
        page.text(20.0, 80.0, 8.0, "Rim 184 mm", Anchor::Start);
        page
    }

    #[test]
    fn header_media_box_and_info() {
        let bytes = to_pdf(&test_page()).unwrap();
        assert!(bytes.starts_with(b"%PDF-"));
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("/MediaBox [0 0 595.2756 841.8898]"), "{text}");
        assert!(text.contains("/Creator (sherd "));
        assert!(text.contains("/Subject ("));
        assert!(!text.contains("/CreationDate"));
        assert!(text.contains("/Filter /FlateDecode"));
        assert!(text.trim_end().ends_with("%%EOF"));
    }

    #[test]
    fn content_stream_ops() {
        let mut page = test_page();
        let mut s = Stroke::dashed(0.5, &[2.0, 1.0]);
        s.cap = LineCap::Round;
        s.join = LineJoin::Miter;
        page.path(
            vec![SubPath::open(vec![[1.0, 2.0], [3.0, 4.0]])],
            Some(Fill {
                grey: 0.5,
                rule: FillRule::EvenOdd,
            }),
            Some(s),
        );
        page.items.push(Item::Image(ImageItem {
            x_mm: 10.0,
            y_mm: 20.0,
            width_mm: 30.0,
            height_mm: 15.0,
            width_px: 2,
            height_px: 2,
            grey: vec![0, 255, 255, 0],
            alpha: Some(vec![255, 128, 0, 255]),
        }));
        let bytes = to_pdf(&page).unwrap();
        // The content stream of the first page is object 5.
        let pos = bytes.windows(7).position(|w| w == b"5 0 obj").unwrap();
        let start = pos
            + bytes[pos..]
                .windows(7)
                .position(|w| w == b"stream\n")
                .unwrap()
            + 7;
        let end = start
            + bytes[start..]
                .windows(9)
                .position(|w| w == b"endstream")
                .unwrap();
        let raw = inflate(&bytes[start..end]);
        let ops = String::from_utf8(raw).unwrap();
        assert!(
            ops.starts_with("2.8346457 0 0 -2.8346457 0 841.8898 cm"),
            "{ops}"
        );
        assert!(ops.contains("20 30 60 25 re\nf"), "{ops}");
        assert!(ops.contains("0.5019608 g"), "{ops}");
        assert!(ops.contains("[2 1] 0 d"), "{ops}");
        assert!(ops.contains("1 J") && ops.contains("0 j") && ops.contains("4 M"));
        assert!(ops.contains("1 2 m\n3 4 l\nB*"), "{ops}");
        assert!(ops.contains("q\n30 0 0 -15 10 35 cm\n/Im0 Do\nQ"), "{ops}");
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("/SMask"));
        assert!(text.contains("/ColorSpace /DeviceGray"));
    }

    #[test]
    fn deterministic() {
        assert_eq!(to_pdf(&test_page()).unwrap(), to_pdf(&test_page()).unwrap());
    }

    fn read_grey_png(path: &std::path::Path) -> (usize, usize, Vec<u8>) {
        let dec = ::png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let (w, h) = (info.width as usize, info.height as usize);
        let grey = match info.color_type {
            ::png::ColorType::Grayscale => buf[..w * h].to_vec(),
            ::png::ColorType::Rgb => buf[..w * h * 3].chunks(3).map(|p| p[1]).collect(),
            other => panic!("unexpected {other:?}"),
        };
        (w, h, grey)
    }

    fn dark_bbox(w: usize, h: usize, grey: &[u8], x_lo: usize, x_hi: usize) -> [usize; 4] {
        let mut b = [usize::MAX, usize::MAX, 0, 0];
        // Above the text line (y < 65 mm).
        for y in 0..h.min(765) {
            for x in x_lo..x_hi.min(w) {
                if grey[y * w + x] < 128 {
                    b[0] = b[0].min(x);
                    b[1] = b[1].min(y);
                    b[2] = b[2].max(x);
                    b[3] = b[3].max(y);
                }
            }
        }
        b
    }

    #[test]
    fn renders_like_the_png_backend() {
        let which = std::process::Command::new("which").arg("pdftoppm").output();
        if !which.is_ok_and(|o| o.status.success()) {
            if std::env::var_os("CI").is_some() {
                panic!("pdftoppm (poppler-utils) is required when CI is set");
            }
            eprintln!("pdftoppm not installed: skipping the PDF rendering comparison");
            return;
        }
        let mut page = test_page();
        // An image that shows any flip: dark top-left, light bottom-right, half of it
        // transparent.
        page.items.push(Item::Image(ImageItem {
            x_mm: 100.0,
            y_mm: 30.0,
            width_mm: 40.0,
            height_mm: 20.0,
            width_px: 8,
            height_px: 4,
            grey: (0..32u32)
                .map(|i| ((i % 8) * 24 + (i / 8) * 40) as u8)
                .collect(),
            alpha: Some(
                (0..32u32)
                    .map(|i| if i % 8 < 6 { 255 } else { 0 })
                    .collect(),
            ),
        }));
        let dir = tempfile::tempdir().unwrap();
        let pdf_path = dir.path().join("page.pdf");
        std::fs::write(&pdf_path, to_pdf(&page).unwrap()).unwrap();
        let out = dir.path().join("render");
        let status = std::process::Command::new("pdftoppm")
            .args(["-r", "300", "-gray", "-png", "-singlefile"])
            .arg(&pdf_path)
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success());
        let (w, h, theirs) = read_grey_png(&dir.path().join("render.png"));
        let ours = rasterize(&page, 300.0 / 25.4).unwrap();
        // Poppler rounds the size up (2481 px for 2480.3), this backend to the nearest.
        let (ow, oh) = (ours.width as usize, ours.height as usize);
        assert!(
            w.abs_diff(ow) <= 1 && h.abs_diff(oh) <= 1,
            "{w}×{h} vs {ow}×{oh}"
        );
        let (cw, ch) = (w.min(ow), h.min(oh));
        let mut sum = 0.0;
        for y in 0..ch {
            for x in 0..cw {
                sum += (f64::from(theirs[y * w + x]) - f64::from(ours.grey[y * ow + x])).abs();
            }
        }
        let mad = sum / (cw * ch) as f64;
        eprintln!("pdftoppm vs rasterize: mean |Δ| = {mad:.4} grey levels");
        assert!(mad < 0.5, "mean absolute difference {mad}");
        // The image region (x 100..140, y 30..50 mm) matches closely (edges of the image
        // pixels may be resampled differently).
        let (mut isum, mut n) = (0.0, 0usize);
        for y in 354..590 {
            for x in 1181..1653 {
                isum += (f64::from(theirs[y * w + x]) - f64::from(ours.grey[y * ow + x])).abs();
                n += 1;
            }
        }
        let imad = isum / n as f64;
        eprintln!("image region: mean |Δ| = {imad:.3}");
        assert!(imad < 4.0, "image region differs by {imad}");
        // The rectangle (x 20..80 mm): same dark bbox ±1 px.
        let (x_lo, x_hi) = (200, 1000); // left of the image
        let a = dark_bbox(w, h, &theirs, x_lo, x_hi);
        let b = dark_bbox(ow, oh, &ours.grey, x_lo, x_hi);
        for (p, q) in a.iter().zip(b) {
            assert!(p.abs_diff(q) <= 1, "{a:?} vs {b:?}");
        }
        // The text line: dark pixels match closely too.
        let band = |g: &[u8], w: usize| -> usize {
            let y0 = (70.0 * 300.0 / 25.4) as usize;
            let y1 = (85.0 * 300.0 / 25.4) as usize;
            g[y0 * w..y1 * w].iter().filter(|&&v| v < 128).count()
        };
        let (ta, tb) = (band(&theirs, w), band(&ours.grey, ow));
        eprintln!("rect bbox {a:?} vs {b:?}; dark text pixels {ta} vs {tb}");
        assert!(
            ta > 1000 && (ta as f64 / tb as f64 - 1.0).abs() < 0.03,
            "{ta} vs {tb}"
        );
    }

    #[test]
    fn several_pages_make_one_document() {
        let mut a = Page::new(A4_MM[0], A4_MM[1]);
        a.text(20.0, 20.0, 5.0, "page one", Anchor::Start);
        let mut b = Page::new(A4_MM[0], A4_MM[1]);
        b.path(
            vec![SubPath::rect(10.0, 10.0, 50.0, 20.0)],
            Some(Fill::black()),
            None,
        );
        let bytes = to_pdf_pages(&[a.clone(), b]).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("/Count 2"), "two pages");
        let pages = text.matches("/Type /Page").count() - text.matches("/Type /Pages").count();
        assert_eq!(pages, 2);
        assert!(to_pdf_pages(&[]).is_err());
        // one page through either entry point: the same bytes
        assert_eq!(to_pdf(&a).unwrap(), to_pdf_pages(&[a]).unwrap());
    }
}
