//! Parameters of synthetic finds: vessels, sherds, spindle whorls, decoration and realism.
//!
//! All lengths are millimetres in the vessel frame (z along the axis from base to mouth,
//! z = 0 on the base plane). Every struct is serde (de)serialisable so that benches and tests
//! can describe variants compactly.

use serde::{Deserialize, Serialize};

/// One control point of the outer profile in the (r, z) half plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfilePoint {
    pub r_mm: f64,
    pub z_mm: f64,
    /// A tangent discontinuity here (a carination or a foot edge).
    #[serde(default)]
    pub corner: bool,
}

impl ProfilePoint {
    /// A smooth control point.
    pub const fn new(r_mm: f64, z_mm: f64) -> ProfilePoint {
        ProfilePoint {
            r_mm,
            z_mm,
            corner: false,
        }
    }

    /// A corner control point.
    pub const fn corner(r_mm: f64, z_mm: f64) -> ProfilePoint {
        ProfilePoint {
            r_mm,
            z_mm,
            corner: true,
        }
    }
}

/// The underside of a vessel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum BaseSpec {
    /// A flat base: the underside is the disc z = 0 out to the first outer control point,
    /// the inner floor is the plane z = `thickness_mm`.
    Flat { thickness_mm: f64 },
    /// A ring foot: the foot ring stands on z = 0 between `inner_radius_mm` and the first
    /// outer control point; inside the ring the underside is recessed to z = `height_mm`; the
    /// inner floor is at `height_mm + thickness_mm`.
    RingFoot {
        inner_radius_mm: f64,
        height_mm: f64,
        thickness_mm: f64,
    },
    /// A round bottom: the outer profile starts on the axis at z = 0 with a horizontal
    /// tangent; the floor thickness is the wall thickness there.
    Round,
}

/// The shape of the lip, closing the wall between the outer and the inner wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum LipShape {
    /// A semicircle across the wall end.
    Rounded,
    /// Cut off horizontally at the lower of the two wall ends; the rim diameter is taken at
    /// the outer edge of the flat top.
    Flat,
    /// The wall bends outward over `length_mm` to `angle_deg` from the vertical, then ends in
    /// a rounded lip.
    Everted { length_mm: f64, angle_deg: f64 },
}

/// An incised horizontal groove on the outer wall (rotationally symmetric).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Groove {
    /// Height of the groove centre on the outer wall (the first crossing from the base).
    pub z_mm: f64,
    pub width_mm: f64,
    pub depth_mm: f64,
}

/// The arrangement of impressed dots in a band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum DotPattern {
    /// `count` dots evenly around one row at the band height.
    Row { count: usize },
    /// A zigzag of `teeth` periods around, each stroke (up or down) made of
    /// `dots_per_stroke` dots, spanning `amplitude_mm` in height.
    Zigzag {
        teeth: usize,
        dots_per_stroke: usize,
        amplitude_mm: f64,
    },
}

/// A band of impressed dots: spherical dimples pressed into the outer wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DotBand {
    /// Height of the band centre on the outer wall.
    pub z_mm: f64,
    pub pattern: DotPattern,
    /// Radius of the dimple's outline on the surface.
    pub dot_radius_mm: f64,
    pub depth_mm: f64,
    /// Angle of the first dot (degrees about the axis, from the vessel's x axis).
    #[serde(default)]
    pub start_deg: f64,
}

/// A loop handle: a tube of elliptical section swept along a planar curve in the meridian
/// plane at `angle_deg`, from the wall at `z_upper_mm` out and down to the wall at
/// `z_lower_mm`, merged with the wall (the wall is opened where the handle joins it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandleSpec {
    pub z_upper_mm: f64,
    pub z_lower_mm: f64,
    pub angle_deg: f64,
    /// How far the handle's centre line reaches out (the Bézier handle length, mm).
    pub projection_mm: f64,
    /// Strap thickness (in the meridian plane) and width (around the vessel).
    pub thickness_mm: f64,
    pub width_mm: f64,
}

/// Mesh resolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Resolution {
    /// Target edge length along and around the wall.
    pub edge_mm: f64,
    /// Target edge length inside decorated bands (dots, incised lines).
    pub fine_edge_mm: f64,
    /// Largest distance between a profile chord and the smooth curve (sets the spacing at
    /// tight bends such as lips and carinations).
    pub chord_tolerance_mm: f64,
}

impl Default for Resolution {
    fn default() -> Self {
        Resolution {
            edge_mm: 1.5,
            fine_edge_mm: 0.5,
            chord_tolerance_mm: 0.01,
        }
    }
}

/// Low-frequency deviation from rotational symmetry, growing with height.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Asymmetry {
    /// Relative radial ovality at the rim: r → r·(1 + ε·(z/H)·cos 2(θ − θ₀)).
    pub ovality: f64,
    pub ovality_angle_deg: f64,
    /// Sideways shift of the rings at the rim, growing as (z/H)²: a slight lean (mm).
    pub lean_mm: f64,
    pub lean_angle_deg: f64,
}

/// What makes a synthetic scan look measured: noise, holes, asymmetry and an arbitrary pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Realism {
    /// Gaussian noise along the vertex normal (mm); 0 for none.
    pub noise_sigma_mm: f64,
    /// Number of small holes (patches of removed triangles).
    pub holes: usize,
    /// Radius range of the holes (mm).
    pub hole_radius_mm: [f64; 2],
    pub asymmetry: Asymmetry,
    /// Apply a random rotation and an offset of up to `max_offset_mm` per axis.
    pub random_pose: bool,
    pub max_offset_mm: f64,
}

impl Realism {
    /// Exact geometry in the vessel frame: no noise, no holes, symmetric, identity pose.
    pub const fn none() -> Realism {
        Realism {
            noise_sigma_mm: 0.0,
            holes: 0,
            hole_radius_mm: [0.6, 1.4],
            asymmetry: Asymmetry {
                ovality: 0.0,
                ovality_angle_deg: 0.0,
                lean_mm: 0.0,
                lean_angle_deg: 0.0,
            },
            random_pose: false,
            max_offset_mm: 0.0,
        }
    }

    /// A typical structured-light scan: σ = 0.03 mm, a random pose, no holes, symmetric.
    pub const fn scan() -> Realism {
        Realism {
            noise_sigma_mm: 0.03,
            holes: 0,
            hole_radius_mm: [0.6, 1.4],
            asymmetry: Asymmetry {
                ovality: 0.0,
                ovality_angle_deg: 0.0,
                lean_mm: 0.0,
                lean_angle_deg: 0.0,
            },
            random_pose: true,
            max_offset_mm: 60.0,
        }
    }
}

impl Default for Realism {
    fn default() -> Self {
        Realism::none()
    }
}

/// A complete vessel: a wall of revolution with a base, a lip and optional decoration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VesselSpec {
    /// Outer profile from the base edge (or the axis, for a round bottom) to the rim, base to
    /// mouth. For flat bases and ring feet the first point has z = 0 and r > 0 (the base or
    /// foot edge); for round bottoms it is (0, 0).
    pub outer: Vec<ProfilePoint>,
    /// Wall thickness knots `[u, t_mm]`, `u` the fraction of the outer wall's arc length
    /// from the base edge (0) to the lip (1); eased between knots.
    pub thickness: Vec<[f64; 2]>,
    pub base: BaseSpec,
    pub lip: LipShape,
    #[serde(default)]
    pub grooves: Vec<Groove>,
    #[serde(default)]
    pub dots: Vec<DotBand>,
    #[serde(default)]
    pub handle: Option<HandleSpec>,
    #[serde(default)]
    pub resolution: Resolution,
    #[serde(default)]
    pub realism: Realism,
}

impl VesselSpec {
    /// The same vessel with exact geometry (no noise, holes, asymmetry or pose).
    pub fn ideal(&self) -> VesselSpec {
        VesselSpec {
            realism: Realism::none(),
            ..self.clone()
        }
    }

    /// A plain test bowl: flat base Ø 80 mm, rim Ø 160 mm, height 70 mm, wall 6 → 5 mm.
    pub fn test_bowl() -> VesselSpec {
        VesselSpec {
            outer: vec![
                ProfilePoint::new(40.0, 0.0),
                ProfilePoint::new(58.0, 18.0),
                ProfilePoint::new(72.0, 45.0),
                ProfilePoint::new(80.0, 70.0),
            ],
            thickness: vec![[0.0, 6.0], [1.0, 5.0]],
            base: BaseSpec::Flat { thickness_mm: 7.0 },
            lip: LipShape::Rounded,
            grooves: vec![],
            dots: vec![],
            handle: None,
            resolution: Resolution::default(),
            realism: Realism::none(),
        }
    }

    /// A bulbous test pot (S-profile, everted rim), flat base.
    pub fn test_pot() -> VesselSpec {
        VesselSpec {
            outer: vec![
                ProfilePoint::new(35.0, 0.0),
                ProfilePoint::new(55.0, 25.0),
                ProfilePoint::new(68.0, 60.0),
                ProfilePoint::new(60.0, 95.0),
                ProfilePoint::new(48.0, 115.0),
                ProfilePoint::new(50.0, 128.0),
            ],
            thickness: vec![[0.0, 7.0], [0.5, 5.5], [1.0, 4.5]],
            base: BaseSpec::Flat { thickness_mm: 8.0 },
            lip: LipShape::Everted {
                length_mm: 10.0,
                angle_deg: 45.0,
            },
            grooves: vec![],
            dots: vec![],
            handle: None,
            resolution: Resolution::default(),
            realism: Realism::none(),
        }
    }
}

/// A sherd: the part of a vessel's wall between two (irregular) radial breaks at
/// `theta_start_deg` and `theta_start_deg + width_deg`, and inside the slab
/// `z_min_mm ≤ z ≤ z_max_mm` and outside the cylinder r = `r_min_mm`, closed by fracture
/// faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SherdSpec {
    pub vessel: VesselSpec,
    pub theta_start_deg: f64,
    pub width_deg: f64,
    pub z_min_mm: f64,
    pub z_max_mm: f64,
    #[serde(default)]
    pub r_min_mm: f64,
    /// Amplitude of the waviness of the radial breaks (degrees).
    #[serde(default)]
    pub break_amplitude_deg: f64,
    /// Resolution of the sherd mesh (overrides the vessel's).
    pub resolution: Resolution,
    pub realism: Realism,
}

impl SherdSpec {
    /// The same sherd with exact geometry.
    pub fn ideal(&self) -> SherdSpec {
        SherdSpec {
            realism: Realism::none(),
            ..self.clone()
        }
    }
}

/// A biconical spindle whorl with a central hole and incised radial lines on the upper cone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WhorlSpec {
    pub diameter_mm: f64,
    pub height_mm: f64,
    pub hole_diameter_mm: f64,
    /// Height of the carination (the widest point) as a fraction of the height.
    pub carination_fraction: f64,
    /// Radius of the rounding at the carination.
    pub carination_radius_mm: f64,
    /// Number of incised radial lines on the upper cone (0 for none).
    pub radial_lines: usize,
    pub line_width_mm: f64,
    pub line_depth_mm: f64,
    /// An incised groove around the upper cone at this fraction of the way from the hole to
    /// the carination (none when `None`).
    #[serde(default)]
    pub groove_fraction: Option<f64>,
    pub resolution: Resolution,
    pub realism: Realism,
}

impl WhorlSpec {
    /// The same whorl with exact geometry.
    pub fn ideal(&self) -> WhorlSpec {
        WhorlSpec {
            realism: Realism::none(),
            ..self.clone()
        }
    }
}
