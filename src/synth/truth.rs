//! The truth written beside every synthetic scan, and the exact measurements of a section.
//!
//! Everything here is computed from the section polylines the mesh was built on (frustum and
//! Pappus sums, ray casts in the (r, z) plane), never from the mesh — except the volume and
//! area of a handle, which come from its exact (noise-free) tube surface.

use glam::{DMat3, DVec2, DVec3};
use serde::{Deserialize, Serialize};

use super::geom2::{perp_ccw, ray_polyline, revolved_area, revolved_volume};
use super::realism::HoleTruth;
use super::section::{Part, VesselGeometry};
use super::spec::{Asymmetry, BaseSpec, DotPattern, LipShape, VesselSpec};

/// Version tag of the truth format.
pub const TRUTH_SCHEMA: &str = "sherd-synth-truth/1";

/// Where the vessel frame sits in scan coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation matrix, row-major: `rotation[i][j]` is row i, column j.
    pub rotation: [[f64; 3]; 3],
    pub translation_mm: [f64; 3],
    /// How to read it.
    pub convention: String,
}

impl Pose {
    /// The pose of `p_scan = rotation · p_vessel + translation`.
    pub fn new(rotation: DMat3, translation: DVec3) -> Pose {
        let r = rotation.transpose().to_cols_array_2d(); // rows of `rotation`
        Pose {
            rotation: r,
            translation_mm: translation.to_array(),
            convention: "p_scan = rotation · p_vessel + translation_mm (rotation row-major)".into(),
        }
    }

    /// The rotation as a matrix.
    pub fn rotation_matrix(&self) -> DMat3 {
        DMat3::from_cols_array_2d(&self.rotation).transpose()
    }

    /// The translation as a vector.
    pub fn translation(&self) -> DVec3 {
        DVec3::from_array(self.translation_mm)
    }

    /// Map a scan-coordinate point into the vessel frame.
    pub fn to_vessel(&self, p: DVec3) -> DVec3 {
        self.rotation_matrix().transpose() * (p - self.translation())
    }
}

/// Wall thickness along the exterior normal at one point of the outer wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThicknessSample {
    pub z_mm: f64,
    pub r_outer_mm: f64,
    /// Arc length along the outer wall from its start (base edge or axis).
    pub s_outer_mm: f64,
    pub thickness_mm: f64,
    /// The point lies on an incised groove (the local normal is tilted by the groove).
    #[serde(default)]
    pub on_groove: bool,
}

/// One decoration element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Decoration {
    /// An incised horizontal groove (cut into the section: included exactly in the volume).
    Groove {
        z_mm: f64,
        s_outer_mm: f64,
        width_mm: f64,
        depth_mm: f64,
    },
    /// A band of impressed spherical dimples; centres as `[theta_deg, z_mm]` on the
    /// undisplaced outer wall, θ about the axis from the vessel-frame x axis.
    Dots {
        pattern: DotPattern,
        z_mm: f64,
        count: usize,
        dot_radius_mm: f64,
        depth_mm: f64,
        /// Removed volume (spherical caps on a plane; first order).
        volume_mm3: f64,
        centres_deg_mm: Vec<[f64; 2]>,
    },
    /// Incised radial lines on the upper face of a whorl.
    RadialLines {
        count: usize,
        start_deg: f64,
        width_mm: f64,
        depth_mm: f64,
        r_min_mm: f64,
        r_max_mm: f64,
        /// Removed volume (cross-section × slant length; first order).
        volume_mm3: f64,
    },
    /// A loop handle merged with the wall.
    Handle {
        angle_deg: f64,
        z_upper_mm: f64,
        z_lower_mm: f64,
        thickness_mm: f64,
        width_mm: f64,
        projection_mm: f64,
        centre_line_length_mm: f64,
        /// Added volume, from the exact tube surface (mm³).
        volume_mm3: f64,
        merged: bool,
    },
}

/// What a sherd preserves of its vessel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SherdTruth {
    /// Nominal angular range of the piece (the breaks wave about these).
    pub theta_start_deg: f64,
    pub theta_end_deg: f64,
    pub break_amplitude_deg: f64,
    pub z_min_mm: f64,
    pub z_max_mm: f64,
    pub r_min_mm: f64,
    /// Whether the lip is preserved.
    pub has_rim: bool,
    /// Angular width of the piece at the lip (rim present) or at mid-height (in degrees).
    pub preserved_angle_deg: f64,
    /// Height range of the piece in the vessel frame.
    pub preserved_z_range_mm: [f64; 2],
    /// The closed section of the piece (r, z), counter-clockwise.
    pub preserved_section_mm: Vec<[f64; 2]>,
}

/// The truth of one synthetic find.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub schema: String,
    /// Inventory number, object type and scan path (relative to the archive) when the find
    /// belongs to the sample archive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inventory_no: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_type: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan_file: Option<String>,
    /// "vessel", "sherd" or "spindle_whorl".
    pub kind: String,
    pub seed: u64,
    pub units: String,
    pub frame: String,
    /// The vessel frame's origin (axis ∩ base plane) in scan coordinates.
    pub axis_point_mm: [f64; 3],
    /// The axis direction (base → mouth) in scan coordinates.
    pub axis_direction: [f64; 3],
    pub pose: Pose,
    pub height_mm: f64,
    pub max_diameter_mm: f64,
    pub max_diameter_z_mm: f64,
    /// The widest point is a corner of the profile (a carination), not a vertical tangent.
    #[serde(default)]
    pub max_diameter_at_corner: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rim_diameter_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rim_inner_diameter_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lip_shape: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neck_diameter_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neck_z_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_type: Option<String>,
    /// Outer diameter of the standing surface (0 for a round bottom).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_diameter_mm: Option<f64>,
    /// Inner diameter of a foot ring's standing surface.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_inner_diameter_mm: Option<f64>,
    /// Round bottom: radius of the circle tangent to the base plane at the axis through the
    /// outer profile at r = 5 mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_curvature_radius_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_thickness_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hole_diameter_mm: Option<f64>,
    #[serde(default)]
    pub wall_thickness_samples: Vec<ThicknessSample>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_thickness_rim_minus_10mm_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_thickness_at_max_diameter_mm: Option<f64>,
    /// Material volume of the solid as modelled (mm³): exact for the section (grooves
    /// included), minus the first-order dot and line volumes, plus the handle.
    pub volume_mm3: f64,
    /// Volume removed by dots and incised lines (already subtracted from `volume_mm3`).
    pub decoration_volume_mm3: f64,
    /// Interior volume up to the plane of the lip top (ml).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capacity_ml: Option<f64>,
    /// Total surface area (mm²) of complete finds: exact for the section (Pappus), plus the
    /// first-order area change of dots and incised lines, plus the handle's change.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_area_mm2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outer_surface_area_mm2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inner_surface_area_mm2: Option<f64>,
    /// Sherds: the preserved fraction of the rim circumference (0 without rim).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rim_fraction: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sherd: Option<SherdTruth>,
    pub noise_sigma_mm: f64,
    pub asymmetry: Asymmetry,
    pub holes: Vec<HoleTruth>,
    pub decorations: Vec<Decoration>,
    pub triangle_count: usize,
    pub vertex_count: usize,
    /// Closed and consistently oriented (no holes).
    pub watertight: bool,
    pub edge_mm: f64,
    /// Exterior profile (r, z) from the axis or base centre to the lip top, vessel frame.
    pub outer_profile_mm: Vec<[f64; 2]>,
    /// Interior profile (r, z) from the lip top to the axis (inner floor centre).
    pub inner_profile_mm: Vec<[f64; 2]>,
    /// The whole section (r, z) the mesh was revolved from, counter-clockwise.
    pub section_mm: Vec<[f64; 2]>,
}

/// Round to 1e-6 (files stay readable; values far below any measurement error).
pub fn round6(x: f64) -> f64 {
    let r = (x * 1e6).round() / 1e6;
    if r == 0.0 { 0.0 } else { r }
}

/// Points as rounded `[r, z]` pairs.
pub fn pairs(pts: &[DVec2]) -> Vec<[f64; 2]> {
    pts.iter().map(|p| [round6(p.x), round6(p.y)]).collect()
}

/// The measurements of a vessel section.
#[derive(Debug, Clone, Default)]
pub struct VesselMetrics {
    pub height: f64,
    pub rim_diameter: f64,
    pub rim_inner_diameter: f64,
    pub max_diameter: f64,
    pub max_diameter_z: f64,
    pub max_at_corner: bool,
    pub neck: Option<(f64, f64)>,
    pub base_type: String,
    pub base_diameter: f64,
    pub base_inner_diameter: Option<f64>,
    pub base_curvature_radius: Option<f64>,
    pub base_thickness: f64,
    pub samples: Vec<ThicknessSample>,
    pub t_rim_minus_10: Option<f64>,
    pub t_at_max: Option<f64>,
    pub volume: f64,
    pub capacity_mm3: f64,
    pub outer_area: f64,
    pub inner_area: f64,
    pub outer_profile: Vec<DVec2>,
    pub inner_profile: Vec<DVec2>,
    pub lip_shape: String,
}

/// Wall thickness along the exterior normal at height `z` (first outer-wall crossing from
/// the base): the distance to the nearest other part of the section boundary along the inward
/// normal (at a vertex, the bisector of its two segments' normals).
fn thickness_at(geo: &VesselGeometry, z: f64) -> Option<ThicknessSample> {
    let sec = &geo.section;
    for k in 1..sec.pts.len() {
        if sec.parts[k] != Part::OuterWall || sec.parts[k - 1] != Part::OuterWall {
            continue;
        }
        let (a, b) = (sec.pts[k - 1], sec.pts[k]);
        if (a.y - z) * (b.y - z) <= 0.0 && a.y != b.y {
            let t = (z - a.y) / (b.y - a.y);
            let p = a + (b - a) * t;
            let dir = if t <= 1e-12 {
                -sec.normals[k - 1]
            } else if t >= 1.0 - 1e-12 {
                -sec.normals[k]
            } else {
                perp_ccw((b - a).normalize_or_zero())
            };
            let mut best: Option<f64> = None;
            for (i, w) in sec.pts.windows(2).enumerate() {
                // Skip the segments the ray starts on.
                if i + 1 == k || (t <= 1e-12 && i + 2 == k) || (t >= 1.0 - 1e-12 && i == k) {
                    continue;
                }
                if let Some(h) = ray_polyline(p, dir, w)
                    && h > 1e-6
                    && best.is_none_or(|b| h < b)
                {
                    best = Some(h);
                }
            }
            let th = best?;
            let so = sec.s_outer[k - 1] + (sec.s_outer[k] - sec.s_outer[k - 1]) * t;
            return Some(ThicknessSample {
                z_mm: round6(z),
                r_outer_mm: round6(p.x),
                s_outer_mm: round6(so),
                thickness_mm: round6(th),
                on_groove: false,
            });
        }
    }
    None
}

/// Exact measurements of a vessel from its section.
pub fn vessel_metrics(geo: &VesselGeometry, spec: &VesselSpec) -> VesselMetrics {
    let (base, lip) = (&spec.base, &spec.lip);
    let sec = &geo.section;
    let lm = &geo.landmarks;
    let top = lm.lip_top;
    let outer: Vec<DVec2> = sec.pts[..=top].to_vec();
    let inner: Vec<DVec2> = sec.pts[top..].to_vec();
    let h = sec.pts[top].y;
    let (imax, pmax) =
        outer.iter().enumerate().fold(
            (0, DVec2::ZERO),
            |acc, (i, p)| if p.x > acc.1.x { (i, *p) } else { acc },
        );
    // Neck: an interior minimum of the outer wall between the widest point and the lip.
    let mut neck = None;
    if imax < lm.outer_end {
        let (kmin, pmin) = (imax + 1..=lm.outer_end).map(|k| (k, sec.pts[k])).fold(
            (0, DVec2::new(f64::INFINITY, 0.0)),
            |acc, (k, p)| {
                if p.x < acc.1.x { (k, p) } else { acc }
            },
        );
        let r_top = sec.pts[top].x;
        if kmin > imax + 1 && kmin < lm.outer_end && pmin.x < r_top - 0.5 && pmin.x < pmax.x - 0.5 {
            neck = Some((2.0 * pmin.x, pmin.y));
        }
    }
    let (base_type, base_diameter, base_inner, base_curv) = match base {
        BaseSpec::Flat { .. } => (
            "flat",
            lm.base_edge.map_or(0.0, |k| 2.0 * sec.pts[k].x),
            None,
            None,
        ),
        BaseSpec::RingFoot { .. } => (
            "ring_foot",
            lm.base_edge.map_or(0.0, |k| 2.0 * sec.pts[k].x),
            lm.foot_inner.map(|k| 2.0 * sec.pts[k].x),
            None,
        ),
        BaseSpec::Round => {
            let r0 = 5.0;
            let curv = (1..geo.outer_dense.len()).find_map(|k| {
                let (a, b) = (geo.outer_dense[k - 1], geo.outer_dense[k]);
                (a.x < r0 && b.x >= r0).then(|| {
                    let t = (r0 - a.x) / (b.x - a.x);
                    let z = a.y + (b.y - a.y) * t;
                    (r0 * r0 + z * z) / (2.0 * z)
                })
            });
            ("round", 0.0, None, curv)
        }
    };
    let mut samples = Vec::new();
    for i in 1..20 {
        if let Some(mut s) = thickness_at(geo, h * i as f64 / 20.0) {
            s.on_groove = spec
                .grooves
                .iter()
                .zip(&geo.groove_s)
                .any(|(g, sg)| (s.s_outer_mm - sg).abs() < 0.5 * g.width_mm);
            samples.push(s);
        }
    }
    let t_rim = thickness_at(geo, h - 10.0).map(|s| s.thickness_mm);
    let t_max = thickness_at(geo, pmax.y).map(|s| s.thickness_mm);
    // A corner: the section turns by more than 5° at the widest vertex.
    let max_at_corner = imax > 0 && imax + 1 < sec.pts.len() && {
        let u = sec.pts[imax] - sec.pts[imax - 1];
        let v = sec.pts[imax + 1] - sec.pts[imax];
        u.perp_dot(v).atan2(u.dot(v)).abs() > 5f64.to_radians()
    };
    // Cavity: the inner profile closed by the axis and the plane of the lip top (clockwise).
    let mut cavity = inner.clone();
    cavity.push(DVec2::new(0.0, h));
    let capacity = -revolved_volume(&cavity);
    let lip_shape = match lip {
        LipShape::Rounded => "rounded",
        LipShape::Flat => "flat",
        LipShape::Everted { .. } => "everted",
    };
    VesselMetrics {
        height: h,
        rim_diameter: 2.0 * sec.pts[top].x,
        rim_inner_diameter: 2.0 * sec.pts[lm.inner_start].x,
        max_diameter: 2.0 * pmax.x,
        max_diameter_z: pmax.y,
        max_at_corner,
        neck,
        base_type: base_type.into(),
        base_diameter,
        base_inner_diameter: base_inner,
        base_curvature_radius: base_curv,
        base_thickness: geo.base_thickness,
        samples,
        t_rim_minus_10: t_rim,
        t_at_max: t_max,
        volume: revolved_volume(&sec.pts),
        capacity_mm3: capacity,
        outer_area: revolved_area(&outer),
        inner_area: revolved_area(&inner),
        outer_profile: outer,
        inner_profile: inner,
        lip_shape: lip_shape.into(),
    }
}

impl Truth {
    /// A truth record with the vessel metrics filled in and everything else empty.
    pub fn from_vessel_metrics(m: &VesselMetrics, seed: u64, edge_mm: f64) -> Truth {
        Truth {
            schema: TRUTH_SCHEMA.into(),
            inventory_no: None,
            object_type: None,
            scan_file: None,
            kind: "vessel".into(),
            seed,
            units: "mm".into(),
            frame: FRAME.into(),
            axis_point_mm: [0.0; 3],
            axis_direction: [0.0, 0.0, 1.0],
            pose: Pose::new(DMat3::IDENTITY, DVec3::ZERO),
            height_mm: round6(m.height),
            max_diameter_mm: round6(m.max_diameter),
            max_diameter_z_mm: round6(m.max_diameter_z),
            max_diameter_at_corner: m.max_at_corner,
            rim_diameter_mm: Some(round6(m.rim_diameter)),
            rim_inner_diameter_mm: Some(round6(m.rim_inner_diameter)),
            lip_shape: Some(m.lip_shape.clone()),
            neck_diameter_mm: m.neck.map(|n| round6(n.0)),
            neck_z_mm: m.neck.map(|n| round6(n.1)),
            base_type: Some(m.base_type.clone()),
            base_diameter_mm: Some(round6(m.base_diameter)),
            base_inner_diameter_mm: m.base_inner_diameter.map(round6),
            base_curvature_radius_mm: m.base_curvature_radius.map(round6),
            base_thickness_mm: Some(round6(m.base_thickness)),
            hole_diameter_mm: None,
            wall_thickness_samples: m.samples.clone(),
            wall_thickness_rim_minus_10mm_mm: m.t_rim_minus_10,
            wall_thickness_at_max_diameter_mm: m.t_at_max,
            volume_mm3: round6(m.volume),
            decoration_volume_mm3: 0.0,
            capacity_ml: Some(round6(m.capacity_mm3 / 1000.0)),
            surface_area_mm2: Some(round6(m.outer_area + m.inner_area)),
            outer_surface_area_mm2: Some(round6(m.outer_area)),
            inner_surface_area_mm2: Some(round6(m.inner_area)),
            rim_fraction: None,
            sherd: None,
            noise_sigma_mm: 0.0,
            asymmetry: Asymmetry::default(),
            holes: Vec::new(),
            decorations: Vec::new(),
            triangle_count: 0,
            vertex_count: 0,
            watertight: true,
            edge_mm,
            outer_profile_mm: pairs(&m.outer_profile),
            inner_profile_mm: pairs(&m.inner_profile),
            section_mm: Vec::new(),
        }
    }
}

/// The description of the vessel frame written into every truth file.
pub const FRAME: &str = "vessel frame: z along the rotational axis from base to mouth, z = 0 on the \
                         base plane (lowest point of a round bottom), r = distance from the axis, \
                         angles about z from the x axis; all lengths in mm";
