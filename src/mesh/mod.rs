//! The one mesh type of sherd, the scan readers and writers, and topology statistics.
//!
//! Positions are `f64` millimetres once a scan is loaded with [`io::load`]; triangles index
//! into the positions with `u32`. Per-vertex normals, colours and texture coordinates are kept
//! when the file has them. A point cloud is a `Mesh` with no triangles.

pub mod curvature;
pub mod holes;
pub mod io;
pub mod normals;
pub mod prepare;
pub mod stats;
pub mod topology;

use glam::{DVec3, Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// An indexed triangle mesh (or, with no triangles, a point cloud).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions (millimetres after loading).
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Optional per-vertex unit normals.
    pub normals: Option<Vec<Vec3>>,
    /// Optional per-vertex colours, RGBA 8 bit.
    pub colors: Option<Vec<[u8; 4]>>,
    /// Optional per-vertex texture coordinates.
    pub uvs: Option<Vec<Vec2>>,
}

impl Mesh {
    /// True when the mesh has vertices but no triangles.
    pub fn is_point_cloud(&self) -> bool {
        self.triangles.is_empty() && !self.positions.is_empty()
    }

    /// Axis-aligned bounding box `(min, max)`; `None` for an empty mesh.
    pub fn bbox(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))),
        )
    }

    /// Multiply every position by `factor` (unit conversion).
    pub fn scale(&mut self, factor: f64) {
        if factor != 1.0 {
            for p in &mut self.positions {
                *p *= factor;
            }
        }
    }
}

/// Length unit of a scan file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    Mm,
    Cm,
    M,
}

impl Units {
    /// Millimetres per file unit.
    pub fn to_mm(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::Cm => "cm",
            Units::M => "m",
        }
    }

    /// Guess the unit of a file from the largest extent of its bounding box, in file units.
    ///
    /// Finds in an archive are between a few millimetres and about two metres. An extent of at
    /// most 2.0 is read as metres (a 2 mm object is rarer than a 2 m one), up to 10 as
    /// centimetres, anything larger as millimetres. The result is always recorded as a guess.
    pub fn guess_from_extent(extent: f64) -> Units {
        if extent <= 2.0 {
            Units::M
        } else if extent <= 10.0 {
            Units::Cm
        } else {
            Units::Mm
        }
    }
}

impl std::str::FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" | "millimetre" | "millimeter" | "millimetres" | "millimeters" => Ok(Units::Mm),
            "cm" | "centimetre" | "centimeter" | "centimetres" | "centimeters" => Ok(Units::Cm),
            "m" | "metre" | "meter" | "metres" | "meters" => Ok(Units::M),
            other => Err(format!("unknown unit `{other}` (expected mm, cm or m)")),
        }
    }
}

impl std::fmt::Display for Units {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
