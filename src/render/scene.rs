//! What is drawn: a mesh in its object frame, with its reconstructed (filled) faces marked.
//!
//! A vessel (a complete vessel or a sherd) is drawn in its vessel frame: z along the axis from
//! base to mouth, z = 0 on the base plane, x the frame's reference direction, so the six
//! standard views are the archaeological ones (front = the profile view). Any other find is
//! drawn in the scan's own coordinates, turned so that the chosen up axis of the scan is the
//! image's up in the `front` view.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;
use crate::vessel::analyze::{Analysis, Shape};
use crate::vessel::frame::Frame;

/// An axis of the scan's coordinates, with its sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpAxis {
    X,
    Y,
    Z,
    NegX,
    NegY,
    NegZ,
}

impl UpAxis {
    /// Parse `x`, `y`, `z`, `-x`, `-y`, `-z` (also `+x` ...).
    pub fn parse(s: &str) -> Option<UpAxis> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "x" | "+x" => UpAxis::X,
            "y" | "+y" => UpAxis::Y,
            "z" | "+z" => UpAxis::Z,
            "-x" => UpAxis::NegX,
            "-y" => UpAxis::NegY,
            "-z" => UpAxis::NegZ,
            _ => return None,
        })
    }

    /// The convention of a scan format: +y up for OBJ and glTF (the convention of the programs
    /// that write them), +z up for PLY and STL (the convention of scanners).
    pub fn for_file(path: &std::path::Path) -> UpAxis {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "obj" | "gltf" | "glb" => UpAxis::Y,
            _ => UpAxis::Z,
        }
    }

    /// `(up, towards the front viewer)` as unit vectors of the scan.
    fn vectors(self) -> (DVec3, DVec3) {
        match self {
            UpAxis::Y => (DVec3::Y, DVec3::Z),
            UpAxis::NegY => (-DVec3::Y, -DVec3::Z),
            UpAxis::Z => (DVec3::Z, -DVec3::Y),
            UpAxis::NegZ => (-DVec3::Z, DVec3::Y),
            UpAxis::X => (DVec3::X, DVec3::Z),
            UpAxis::NegX => (-DVec3::X, DVec3::Z),
        }
    }

    /// The frame whose z is this axis and whose `front` viewer looks from the format's usual
    /// front (+z for y-up scans, −y for z-up scans).
    pub fn frame(self) -> Frame {
        let (up, toward) = self.vectors();
        let y = -toward;
        let x = y.cross(up);
        Frame {
            origin: DVec3::ZERO,
            axis: up,
            x,
        }
    }
}

/// The frame a figure is drawn in (recorded with the figure).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObjectFrame {
    /// The vessel frame of the measurement.
    Vessel {
        origin_mm: [f64; 3],
        axis: [f64; 3],
        x: [f64; 3],
    },
    /// The scan's own coordinates with this axis up.
    Scan { up: UpAxis },
}

/// A mesh in its object frame, ready to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Positions in the object frame (mm), the faces of the source mesh.
    pub mesh: Mesh,
    /// Per face: made by hole filling (reconstructed, drawn brighter). Empty = none.
    pub filled: Vec<bool>,
    pub frame: ObjectFrame,
}

impl Scene {
    /// `mesh` (scan coordinates, mm) expressed in `frame`.
    pub fn in_frame(mesh: &Mesh, filled: Vec<bool>, frame: &Frame, recorded: ObjectFrame) -> Scene {
        let mut m = Mesh {
            positions: mesh.positions.iter().map(|&p| frame.to_local(p)).collect(),
            triangles: mesh.triangles.clone(),
            normals: None,
            colors: None,
            uvs: None,
        };
        if let Some(n) = &mesh.normals {
            let (x, y, z) = (frame.x, frame.y(), frame.axis);
            m.normals = Some(
                n.iter()
                    .map(|v| {
                        let d = v.as_dvec3();
                        glam::Vec3::new(d.dot(x) as f32, d.dot(y) as f32, d.dot(z) as f32)
                    })
                    .collect(),
            );
        }
        Scene {
            mesh: m,
            filled,
            frame: recorded,
        }
    }

    /// A find in the frame its analysis gives: the vessel frame for vessels and sherds (a
    /// sherd turned about the axis so that the middle of its arc faces the `front` viewer:
    /// the exterior view), the scan's coordinates with `up` for anything else.
    pub fn from_analysis(mesh: &Mesh, filled: Vec<bool>, analysis: &Analysis, up: UpAxis) -> Scene {
        let o = &analysis.orientation;
        let vessel = analysis.shape != Shape::NotAVessel;
        let mut frame = Frame {
            origin: DVec3::from_array(o.base_point_mm),
            axis: DVec3::from_array(o.axis_direction),
            x: DVec3::from_array(o.frame_x),
        };
        // a sherd is drawn from the outside, the middle of its arc facing the front viewer
        // (at −y, angle −90°): the frame is turned about the axis by (middle + 90°)
        if analysis.shape == Shape::Sherd
            && let Some(p) = &analysis.profile
            && !p.complete
        {
            let mid = 0.5 * (p.angular_range_deg[0] + p.angular_range_deg[1]);
            let phi = (mid + 90.0).to_radians();
            if phi.is_finite() {
                frame.x = (frame.x * phi.cos() + frame.y() * phi.sin()).normalize_or_zero();
            }
        }
        let ok = frame.origin.is_finite()
            && (frame.axis.length() - 1.0).abs() < 1e-6
            && (frame.x.length() - 1.0).abs() < 1e-6
            && frame.axis.dot(frame.x).abs() < 1e-6;
        if vessel && ok {
            Scene::in_frame(
                mesh,
                filled,
                &frame,
                ObjectFrame::Vessel {
                    origin_mm: o.base_point_mm,
                    axis: o.axis_direction,
                    x: frame.x.to_array(),
                },
            )
        } else {
            Scene::scan(mesh, filled, up)
        }
    }

    /// A find in the scan's own coordinates, `up` up.
    pub fn scan(mesh: &Mesh, filled: Vec<bool>, up: UpAxis) -> Scene {
        Scene::in_frame(mesh, filled, &up.frame(), ObjectFrame::Scan { up })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn up_axes_give_right_handed_frames() {
        for up in [
            UpAxis::X,
            UpAxis::Y,
            UpAxis::Z,
            UpAxis::NegX,
            UpAxis::NegY,
            UpAxis::NegZ,
        ] {
            let f = up.frame();
            assert!((f.x.cross(f.y()) - f.axis).length() < 1e-12, "{up:?}");
        }
        // a y-up scan: its +y is the object's z, its +z (towards the usual viewer) is −y
        let f = UpAxis::Y.frame();
        assert!((f.to_local(DVec3::Y) - DVec3::Z).length() < 1e-12);
        assert!((f.to_local(DVec3::Z) + DVec3::Y).length() < 1e-12);
        assert!((f.to_local(DVec3::X) - DVec3::X).length() < 1e-12);
        assert_eq!(UpAxis::parse("-Z"), Some(UpAxis::NegZ));
    }
}
