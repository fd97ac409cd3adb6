//! The page: what a drawing or a plate is made of, independent of the file format.
//!
//! Coordinates are millimetres on the paper, origin at the page's top-left corner, x to the
//! right, y downwards (as in SVG). A page is a list of items painted in order: vector paths
//! (filled and/or stroked), grey raster images placed at a rectangle, and text. The backends
//! ([`super::svg`], [`super::png`], [`super::pdf`]) draw the same items; text is drawn from the
//! bundled font's outlines ([`super::text`]) so it looks the same on every machine.

use serde::{Deserialize, Serialize};

/// A4 portrait, mm.
pub const A4_MM: [f64; 2] = [210.0, 297.0];

/// How the inside of a path with several sub-paths is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FillRule {
    #[default]
    NonZero,
    EvenOdd,
}

/// Line ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LineCap {
    #[default]
    Butt,
    Round,
    Square,
}

/// Line corners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LineJoin {
    Miter,
    #[default]
    Round,
    Bevel,
}

/// A fill: grey level (0 black … 1 white) and rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fill {
    pub grey: f32,
    pub rule: FillRule,
}

impl Fill {
    /// Solid black, non-zero rule.
    pub fn black() -> Fill {
        Fill {
            grey: 0.0,
            rule: FillRule::NonZero,
        }
    }
}

/// A stroke: width and dash pattern in mm on the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stroke {
    pub width_mm: f64,
    pub grey: f32,
    /// Alternating dash and gap lengths (mm); empty = solid.
    pub dash_mm: Vec<f64>,
    pub cap: LineCap,
    pub join: LineJoin,
}

impl Stroke {
    /// A solid black line of `width_mm`.
    pub fn solid(width_mm: f64) -> Stroke {
        Stroke {
            width_mm,
            grey: 0.0,
            dash_mm: Vec::new(),
            cap: LineCap::Butt,
            join: LineJoin::Round,
        }
    }

    /// A black dashed line of `width_mm` with the pattern `dash_mm`.
    pub fn dashed(width_mm: f64, dash_mm: &[f64]) -> Stroke {
        Stroke {
            dash_mm: dash_mm.to_vec(),
            ..Stroke::solid(width_mm)
        }
    }
}

/// A polyline, closed or open (mm on the page).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubPath {
    pub points: Vec<[f64; 2]>,
    pub closed: bool,
}

impl SubPath {
    pub fn open(points: Vec<[f64; 2]>) -> SubPath {
        SubPath {
            points,
            closed: false,
        }
    }

    pub fn closed(points: Vec<[f64; 2]>) -> SubPath {
        SubPath {
            points,
            closed: true,
        }
    }

    /// The axis-aligned rectangle `[x, y, width, height]`, closed.
    pub fn rect(x: f64, y: f64, w: f64, h: f64) -> SubPath {
        SubPath::closed(vec![[x, y], [x + w, y], [x + w, y + h], [x, y + h]])
    }
}

/// A vector path: sub-paths filled (the fill first) and/or stroked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathItem {
    pub subpaths: Vec<SubPath>,
    pub fill: Option<Fill>,
    pub stroke: Option<Stroke>,
}

/// A grey raster image drawn into the rectangle `[x_mm, y_mm, width_mm, height_mm]` (its
/// top-left corner and size on the page). Pixel `(0, 0)` is the top-left one.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageItem {
    pub x_mm: f64,
    pub y_mm: f64,
    pub width_mm: f64,
    pub height_mm: f64,
    pub width_px: u32,
    pub height_px: u32,
    /// `width_px × height_px` grey values, row-major (0 black, 255 white).
    pub grey: Vec<u8>,
    /// Optional coverage per pixel (0 transparent … 255 opaque); `None` = opaque.
    pub alpha: Option<Vec<u8>>,
}

/// Horizontal placement of text relative to its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Anchor {
    #[default]
    Start,
    Middle,
    End,
}

/// One line of text: the anchor point is on the baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextItem {
    pub x_mm: f64,
    pub y_mm: f64,
    /// The font size (em) in mm (10 pt = 3.528 mm).
    pub size_mm: f64,
    pub text: String,
    pub anchor: Anchor,
    pub grey: f32,
}

/// One thing drawn on a page.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    Path(PathItem),
    Image(ImageItem),
    Text(TextItem),
}

/// A page: its size, what is drawn on it, and what it records.
#[derive(Debug, Clone, PartialEq)]
pub struct Page {
    pub width_mm: f64,
    pub height_mm: f64,
    pub items: Vec<Item>,
    /// The document title (file metadata).
    pub title: String,
    /// Provenance (JSON text) stored in the file: PNG text chunk, SVG `<metadata>`, PDF
    /// document information.
    pub provenance: String,
}

impl Page {
    /// An empty page of `width_mm × height_mm`.
    pub fn new(width_mm: f64, height_mm: f64) -> Page {
        Page {
            width_mm,
            height_mm,
            items: Vec::new(),
            title: String::new(),
            provenance: String::new(),
        }
    }

    /// Add a path.
    pub fn path(&mut self, subpaths: Vec<SubPath>, fill: Option<Fill>, stroke: Option<Stroke>) {
        self.items.push(Item::Path(PathItem {
            subpaths,
            fill,
            stroke,
        }));
    }

    /// Add a straight line from `a` to `b`.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], stroke: Stroke) {
        self.path(vec![SubPath::open(vec![a, b])], None, Some(stroke));
    }

    /// Add a line of text.
    pub fn text(&mut self, x_mm: f64, y_mm: f64, size_mm: f64, text: &str, anchor: Anchor) {
        self.items.push(Item::Text(TextItem {
            x_mm,
            y_mm,
            size_mm,
            text: text.to_string(),
            anchor,
            grey: 0.0,
        }));
    }

    /// Append `other`'s items moved by `(dx, dy)` mm.
    pub fn place(&mut self, other: &Page, dx: f64, dy: f64) {
        for item in &other.items {
            self.items.push(item.translated(dx, dy));
        }
    }
}

impl Item {
    /// The item moved by `(dx, dy)` mm.
    pub fn translated(&self, dx: f64, dy: f64) -> Item {
        match self {
            Item::Path(p) => Item::Path(PathItem {
                subpaths: p
                    .subpaths
                    .iter()
                    .map(|s| SubPath {
                        points: s.points.iter().map(|q| [q[0] + dx, q[1] + dy]).collect(),
                        closed: s.closed,
                    })
                    .collect(),
                fill: p.fill,
                stroke: p.stroke.clone(),
            }),
            Item::Image(i) => Item::Image(ImageItem {
                x_mm: i.x_mm + dx,
                y_mm: i.y_mm + dy,
                ..i.clone()
            }),
            Item::Text(t) => Item::Text(TextItem {
                x_mm: t.x_mm + dx,
                y_mm: t.y_mm + dy,
                ..t.clone()
            }),
        }
    }
}

/// Errors of the plate module.
#[derive(Debug, thiserror::Error)]
pub enum PlateError {
    #[error("the bundled font cannot be read: {0}")]
    Font(String),
    #[error("the page cannot be drawn: {0}")]
    Page(String),
    #[error("encoding the {format} file failed: {reason}")]
    Encode {
        format: &'static str,
        reason: String,
    },
    #[error("{what}: {reason}")]
    Geometry { what: String, reason: String },
}
