//! The whole measurement of a find: mesh preparation, orientation, profile and every
//! measurement, each with its unit, method and (where it means something) a standard
//! uncertainty, and flags that say why a value is missing.
//!
//! # Pipeline
//! 1. **Preparation** ([`crate::mesh::prepare`]): welded, degenerate faces dropped, faces
//!    oriented, small holes filled. The derived mesh is used for everything below; the
//!    original is not changed. Point clouds skip this step.
//! 2. **Orientation** ([`super::orient`]): axis, up direction, base plane, the vessel frame.
//!    A find that is not a surface of revolution (flag `not_a_vessel`) gets its principal
//!    axes as orientation and no profile or measurements.
//! 3. **Profile** ([`super::profile::extract_profile`]): sections through the axis, outer and
//!    inner wall, the median profile and its spread.
//! 4. **Measurements** ([`super::measure::measure_profile`]) on the median profile, and on
//!    every section angle separately for the uncertainties.
//!
//! # What is measured on a sherd
//! A sherd preserves part of a profile. The **rim** counts as preserved when the top of the
//! profile is a lip: level along the preserved arc (the lip heights of the section angles
//! within [`AnalysisParams::rim_level_tol_mm`]) and not a flat face across the wall (a flat
//! top on a sherd cannot be told from a horizontal break by its geometry, so it is not taken
//! as a rim; flag `top_flat_ambiguous`). The **base** counts as preserved when the orientation
//! found a base region (flag `base_sherd` or the up direction from the base region). Values
//! that need a part that is not preserved are null, with the reason in the flags: height
//! needs rim and base (the preserved height is given instead), capacity needs the whole
//! profile, the rim fraction is the preserved rim arc over 360° (0 without rim).
//!
//! # Uncertainties
//! Standard uncertainties (k = 1, same unit as the value):
//! - over the section angles: 1.4826 × the median absolute deviation of the value measured on
//!   each angle's section separately (the definitional uncertainty: how much the value depends
//!   on where around the vessel it is taken; on a complete vessel this includes the axis
//!   error, whose first-order effect is a variation around the circumference);
//! - for partial finds (sherds), where the axis error does not average out, combined in
//!   quadrature with the axis position's bootstrap uncertainty (diameters: 2 × the offset;
//!   heights: the direction's angle × the radius).
//!
//! The 90 % bootstrap bounds of [`super::axis::AxisFit`] are converted to standard
//! uncertainties by dividing by 1.645.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::axis::{OrientError, OrientFlag};
use super::base::{OrientParams, Orientation, UpCue, orient};
use super::measure::{MeasureParams, ProfileMeasurements, measure_profile};
use super::profile::{Profile, ProfileParams, extract_profile};
use crate::mesh::Mesh;
use crate::mesh::prepare::{PrepareError, PrepareParams, Prepared, prepare};

/// Name and version of the analysis method (stored with every result).
pub const METHOD: &str = "sherd.analyze/1";

/// Standing-surface tolerance of the per-angle (raw, noisy) sections (mm).
const PER_ANGLE_BASE_TOL_MM: f64 = 0.3;

/// 90 % bound → standard uncertainty (normal distribution).
const Z90: f64 = 1.645;

/// Parameters of [`analyze`] (lengths in mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AnalysisParams {
    pub prepare: PrepareParams,
    pub orient: OrientParams,
    pub profile: ProfileParams,
    pub measure: MeasureParams,
    /// A sherd's top is a lip only when the lip heights of its section angles lie within this
    /// range (mm).
    pub rim_level_tol_mm: f64,
}

impl Default for AnalysisParams {
    fn default() -> Self {
        AnalysisParams {
            prepare: PrepareParams::default(),
            orient: OrientParams::default(),
            profile: ProfileParams::default(),
            measure: MeasureParams::default(),
            rim_level_tol_mm: 1.0,
        }
    }
}

/// What kind of find the geometry says it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// The scan covers the whole circumference.
    CompleteVessel,
    /// A part of a vessel (the scan leaves an angular gap).
    Sherd,
    /// Not a surface of revolution: oriented by principal axes, not measured.
    NotAVessel,
}

/// A note on the analysis: a hard case of the orientation, or why a value is missing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Flag {
    /// Stable snake_case code.
    pub code: String,
    /// The measurement it concerns (a key of [`Measurements`]), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Plain-language reason.
    pub reason: String,
}

impl Flag {
    fn new(code: &str, quantity: Option<&str>, reason: impl Into<String>) -> Flag {
        Flag {
            code: code.into(),
            quantity: quantity.map(str::to_string),
            reason: reason.into(),
        }
    }
}

/// The orientation in the file's coordinates (converted to mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrientationReport {
    /// `rotational_axis` or `principal_axes` (not a vessel).
    pub method: String,
    /// A point of the axis (mm).
    pub axis_point_mm: [f64; 3],
    /// Unit vector along the axis from the base to the mouth.
    pub axis_direction: [f64; 3],
    /// Where the axis meets the base plane (mm): the origin of the vessel frame.
    pub base_point_mm: [f64; 3],
    /// The vessel frame's x direction (the zero of the section angles).
    pub frame_x: [f64; 3],
    /// 90 % bound of the axis direction error (degrees; null without bootstrap).
    pub axis_confidence_deg: Option<f64>,
    /// 90 % bound of the axis position error (mm; null without bootstrap).
    pub axis_offset_confidence_mm: Option<f64>,
    /// Which cue gave the up direction.
    pub up_cue: UpCue,
    /// Robust RMS distance of the normal lines from the axis (mm).
    pub axis_rms_mm: f64,
    /// Angular coverage of the surface around the axis (degrees).
    pub coverage_deg: f64,
    /// The orientation's hard cases (snake_case codes).
    pub flags: Vec<OrientFlag>,
}

/// Wall thickness along the profile (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallStats {
    pub min: f64,
    pub median: f64,
    pub max: f64,
    /// 10 mm (see [`MeasureParams::below_rim_mm`]) below the lip top.
    pub below_rim: Option<f64>,
    /// At the height of the maximum diameter.
    pub at_max_diameter: Option<f64>,
    /// 10 mm (see [`MeasureParams::near_base_mm`]) above the base plane.
    pub near_base: Option<f64>,
}

/// The headline measurements (null: not measurable, see the flags).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Measurements {
    pub height_mm: Option<f64>,
    pub rim_diameter_mm: Option<f64>,
    pub rim_inner_diameter_mm: Option<f64>,
    pub max_diameter_mm: Option<f64>,
    pub max_diameter_height_mm: Option<f64>,
    pub neck_diameter_mm: Option<f64>,
    pub base_diameter_mm: Option<f64>,
    /// Inner diameter of a ring foot's standing ring.
    pub base_inner_diameter_mm: Option<f64>,
    pub wall_thickness_mm: Option<WallStats>,
    pub capacity_ml: Option<f64>,
    pub material_volume_cm3: Option<f64>,
    pub surface_area_mm2: Option<f64>,
    pub rim_fraction: Option<f64>,
    pub asymmetry_mm: Option<f64>,
    /// Extent of the preserved part along the axis (mm).
    pub preserved_height_mm: Option<f64>,
    /// A find open at both ends (a spindle whorl, a bead): the narrowest hole diameter.
    pub hole_diameter_mm: Option<f64>,
}

/// One measured value as stored in the catalogue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quantity {
    /// Key (as in [`Measurements`], wall thickness as `wall_thickness_<stat>_mm`).
    pub quantity: String,
    pub value: f64,
    pub unit: String,
    /// Standard uncertainty (k = 1), same unit.
    pub uncertainty: Option<f64>,
    /// How the value was obtained.
    pub method: String,
}

/// The profile in the vessel frame, (r, z) in mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileReport {
    /// Median outer wall, base centre (or lowest point) → lip.
    pub outer: Vec<[f64; 2]>,
    /// Median inner wall, lip → floor centre (or lowest point).
    pub inner: Vec<[f64; 2]>,
    /// Spread (asymmetry) per point of `outer` (mm).
    pub outer_spread_mm: Vec<f64>,
    /// Spread per point of `inner` (mm).
    pub inner_spread_mm: Vec<f64>,
    /// The find covers the full circle.
    pub complete: bool,
    /// Angular range the find covers, degrees in the vessel frame.
    pub angular_range_deg: [f64; 2],
    /// Number of section angles in the median.
    pub angles: usize,
}

/// What preparation changed in the derived mesh.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PreparationSummary {
    pub welded_vertices: usize,
    pub dropped_degenerate_faces: usize,
    pub flipped_faces: usize,
    pub holes_filled: usize,
    pub filled_faces: usize,
    pub holes_left: usize,
}

/// The result of [`analyze`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    pub method: String,
    pub shape: Shape,
    pub orientation: OrientationReport,
    pub measurements: Measurements,
    /// Every measured value with unit, uncertainty and method.
    pub quantities: Vec<Quantity>,
    pub profile: Option<ProfileReport>,
    pub preparation: PreparationSummary,
    /// Hard cases and the reasons for null values.
    pub flags: Vec<Flag>,
}

/// Errors of [`analyze`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalyzeError {
    #[error("mesh preparation failed: {0}")]
    Prepare(#[from] PrepareError),
    #[error("orientation failed: {0}")]
    Orient(#[from] OrientError),
}

/// A short label for a measured quantity's key (for tables, the TUI and reports).
pub fn quantity_label(key: &str) -> &str {
    match key {
        "height_mm" => "Height",
        "preserved_height_mm" => "Preserved height",
        "rim_diameter_mm" => "Rim diameter",
        "rim_inner_diameter_mm" => "Rim inner diam.",
        "max_diameter_mm" => "Max. diameter",
        "max_diameter_height_mm" => "Max. diam. height",
        "neck_diameter_mm" => "Neck diameter",
        "base_diameter_mm" => "Base diameter",
        "base_inner_diameter_mm" => "Foot inner diam.",
        "wall_thickness_min_mm" => "Wall min.",
        "wall_thickness_median_mm" => "Wall median",
        "wall_thickness_max_mm" => "Wall max.",
        "wall_thickness_below_rim_mm" => "Wall below rim",
        "wall_thickness_at_max_diameter_mm" => "Wall at max. diam.",
        "wall_thickness_near_base_mm" => "Wall near base",
        "capacity_ml" => "Capacity",
        "material_volume_cm3" => "Material volume",
        "surface_area_mm2" => "Surface area",
        "rim_fraction" => "Rim fraction",
        "asymmetry_mm" => "Asymmetry",
        "hole_diameter_mm" => "Hole diameter",
        "mesh_volume_cm3" => "Scan volume",
        other => other,
    }
}

/// The order in which quantities are shown (unknown keys last).
pub fn quantity_rank(key: &str) -> usize {
    const ORDER: [&str; 22] = [
        "height_mm",
        "preserved_height_mm",
        "rim_diameter_mm",
        "rim_inner_diameter_mm",
        "max_diameter_mm",
        "max_diameter_height_mm",
        "neck_diameter_mm",
        "base_diameter_mm",
        "base_inner_diameter_mm",
        "hole_diameter_mm",
        "wall_thickness_min_mm",
        "wall_thickness_median_mm",
        "wall_thickness_max_mm",
        "wall_thickness_below_rim_mm",
        "wall_thickness_at_max_diameter_mm",
        "wall_thickness_near_base_mm",
        "capacity_ml",
        "material_volume_cm3",
        "mesh_volume_cm3",
        "surface_area_mm2",
        "rim_fraction",
        "asymmetry_mm",
    ];
    ORDER.iter().position(|k| *k == key).unwrap_or(ORDER.len())
}

/// A measured value as text for people: a precision suited to its unit (mm to 0.01, ml and mm²
/// whole, fractions to 0.001), the standard uncertainty with at least one significant digit,
/// and the unit (`1` for dimensionless values is left out).
pub fn format_measurement(value: f64, unit: &str, uncertainty: Option<f64>) -> String {
    let digits: usize = match unit {
        "1" => 3,
        "ml" | "mm2" => 0,
        "cm3" => 1,
        _ => 2,
    };
    let unit = match unit {
        "1" => String::new(),
        "mm2" => " mm²".into(),
        "cm3" => " cm³".into(),
        other => format!(" {other}"),
    };
    match uncertainty.filter(|u| u.is_finite() && *u >= 0.0) {
        Some(u) => {
            let mut d = digits;
            while d < 4 && u > 0.0 && u < 10f64.powi(-(d as i32)) {
                d += 1;
            }
            format!("{value:.d$} ± {u:.d$}{unit}")
        }
        None => format!("{value:.digits$}{unit}"),
    }
}

fn arr(v: DVec3) -> [f64; 3] {
    v.to_array()
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Robust standard deviation (1.4826 × MAD); None for fewer than three values.
fn robust_sd(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.len() < 3 {
        return None;
    }
    let m = median(&mut v);
    let mut d: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    Some(1.4826 * median(&mut d))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn quad(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.hypot(b)),
        (a, b) => a.or(b),
    }
}

/// The radius where the lip ends on the inner wall (the inner rim point).
///
/// On a flat top: its inner edge (the innermost point of the inner profile within `tol` of
/// the top, interpolated where the wall leaves the top face). On a curved top: where the
/// lip's curl ends, i.e. the first point past the lip's strongest bend where the inner
/// profile's curvature (tangent turn over 1 mm of arc) falls below a quarter of that bend's.
/// `wall` (mm) bounds the search to the lip zone.
fn lip_inner_radius(inner: &[[f64; 2]], flat: bool, wall: f64, tol: f64) -> Option<f64> {
    if inner.len() < 3 || !(wall.is_finite() && wall > 0.0) {
        return None;
    }
    let top = inner.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    if flat {
        // walk from the lip along the top face until the wall drops below it
        for w in inner.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b[1] < top - tol {
                let t = if a[1] > b[1] {
                    ((a[1] - (top - tol)) / (a[1] - b[1])).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                return Some(a[0] + t * (b[0] - a[0]));
            }
        }
        return None;
    }
    // resample every 0.25 mm of arc length over the lip zone
    const H: f64 = 0.25;
    let mut pts: Vec<[f64; 2]> = vec![inner[0]];
    let mut carry = 0.0;
    let zone = 3.0 * wall;
    let mut s = 0.0;
    'outer: for w in inner.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        if len <= 0.0 {
            continue;
        }
        let mut d = H - carry;
        while d <= len {
            let t = d / len;
            pts.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            s += H;
            if s > zone {
                break 'outer;
            }
            d += H;
        }
        carry = len - (d - H);
    }
    let n = pts.len();
    if n < 12 {
        return None;
    }
    // tangent angle (unwrapped) at every sample, curvature over 1 mm (4 samples)
    let mut phi = Vec::with_capacity(n - 1);
    for w in pts.windows(2) {
        phi.push((w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]));
    }
    for i in 1..phi.len() {
        while phi[i] - phi[i - 1] > std::f64::consts::PI {
            phi[i] -= std::f64::consts::TAU;
        }
        while phi[i] - phi[i - 1] < -std::f64::consts::PI {
            phi[i] += std::f64::consts::TAU;
        }
    }
    let k: Vec<f64> = (0..phi.len().saturating_sub(4))
        .map(|i| ((phi[i + 4] - phi[i]) / (4.0 * H)).abs())
        .collect();
    let lip_zone = ((wall / H).ceil() as usize).min(k.len());
    let (imax, kmax) = k[..lip_zone]
        .iter()
        .enumerate()
        .fold((0, 0.0f64), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
    if kmax < 1.0 / wall {
        // no curl (a pointed or tapering lip): the inner rim point is the top
        return Some(inner[0][0]);
    }
    let i = (imax..k.len()).find(|&i| k[i] < 0.25 * kmax)?;
    // the window [i, i + 4] is the first straight one: the curl ends at its start
    Some(pts[i + 1][0])
}

fn orientation_report(o: &Orientation, method: &str) -> OrientationReport {
    OrientationReport {
        method: method.into(),
        axis_point_mm: arr(o.axis.point),
        axis_direction: arr(o.frame.axis),
        base_point_mm: arr(o.base_point),
        frame_x: arr(o.frame.x),
        axis_confidence_deg: finite(o.axis.confidence_deg),
        axis_offset_confidence_mm: finite(o.axis.offset_confidence_mm),
        up_cue: o.up_cue,
        axis_rms_mm: o.axis.rms_mm,
        coverage_deg: o.axis.coverage_deg,
        flags: o.flags.clone(),
    }
}

fn orient_flag_reason(f: OrientFlag) -> &'static str {
    match f {
        OrientFlag::NearFlat => {
            "almost all normals are parallel: the axis position is weakly determined"
        }
        OrientFlag::NearSpherical => {
            "the surface is nearly spherical: the axis direction is weakly determined"
        }
        OrientFlag::NearCylindrical => {
            "the surface is nearly cylindrical: heights and the base are weakly determined"
        }
        OrientFlag::BaseSherd => "a base fragment: the axis comes mostly from the base",
        OrientFlag::TooSmall => "the find is smaller than the orientation needs to be reliable",
        OrientFlag::NotAVessel => {
            "not a surface of revolution: oriented by principal axes, no profile measured"
        }
    }
}

fn snake(f: OrientFlag) -> String {
    serde_json::to_value(f)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Measure a find (see the module documentation). `mesh` is in millimetres.
pub fn analyze(mesh: &Mesh, params: &AnalysisParams) -> Result<Analysis, AnalyzeError> {
    analyze_prepared(mesh, params).map(|(a, _)| a)
}

/// [`analyze`], also returning the prepared (derived) mesh it measured, with its filled faces
/// marked (`None` for a point cloud). Figures are drawn from this mesh in the frame of the
/// analysis.
pub fn analyze_prepared(
    mesh: &Mesh,
    params: &AnalysisParams,
) -> Result<(Analysis, Option<Prepared>), AnalyzeError> {
    let prepared = if mesh.triangles.is_empty() {
        None
    } else {
        Some(prepare(mesh, &params.prepare)?)
    };
    let analysis = analyze_on(mesh, prepared.as_ref(), params)?;
    Ok((analysis, prepared))
}

fn analyze_on(
    mesh: &Mesh,
    prepared: Option<&Prepared>,
    params: &AnalysisParams,
) -> Result<Analysis, AnalyzeError> {
    let mut flags: Vec<Flag> = Vec::new();
    let mut preparation = PreparationSummary::default();
    let work: &Mesh = if let Some(prepared) = prepared.filter(|_| !mesh.triangles.is_empty()) {
        let r = &prepared.report;
        preparation = PreparationSummary {
            welded_vertices: r.welded_vertices,
            dropped_degenerate_faces: r.dropped_degenerate_faces,
            flipped_faces: r.flipped_faces,
            holes_filled: r.holes_filled,
            filled_faces: r.filled_faces,
            holes_left: r.holes_left.len(),
        };
        if r.holes_filled > 0 {
            flags.push(Flag::new(
                "holes_filled",
                None,
                format!(
                    "{} small hole(s) filled with {} face(s) for sectioning; filled geometry is not scanned geometry",
                    r.holes_filled, r.filled_faces
                ),
            ));
        }
        &prepared.mesh
    } else {
        flags.push(Flag::new(
            "point_cloud",
            None,
            "a point cloud: oriented from its normals; sections and the profile need faces",
        ));
        mesh
    };

    let o = orient(work, &params.orient)?;
    for f in &o.flags {
        flags.push(Flag::new(&snake(*f), None, orient_flag_reason(*f)));
    }
    let not_vessel = o.flags.contains(&OrientFlag::NotAVessel);
    let mut analysis = Analysis {
        method: METHOD.into(),
        shape: Shape::NotAVessel,
        orientation: orientation_report(
            &o,
            if not_vessel {
                "principal_axes"
            } else {
                "rotational_axis"
            },
        ),
        measurements: Measurements::default(),
        quantities: Vec::new(),
        profile: None,
        preparation,
        flags,
    };
    if not_vessel {
        return Ok(analysis);
    }
    if work.triangles.is_empty() {
        analysis.shape = if o.axis.coverage_deg >= 340.0 {
            Shape::CompleteVessel
        } else {
            Shape::Sherd
        };
        analysis.flags.push(Flag::new(
            "no_profile",
            None,
            "no faces to section: the profile and the measurements are not taken",
        ));
        return Ok(analysis);
    }
    let profile = match extract_profile(work, &o.frame, &params.profile) {
        Ok(p) => p,
        Err(e) => {
            analysis.shape = Shape::Sherd;
            analysis.flags.push(Flag::new(
                "no_profile",
                None,
                format!("the profile could not be extracted: {e}"),
            ));
            return Ok(analysis);
        }
    };
    // a rim sherd whose weak up cue pointed the wrong way: turn it over
    let (o, profile) = match turned_over(work, &o, &profile, params) {
        Some((o2, p2)) => {
            analysis.orientation = orientation_report(&o2, "rotational_axis");
            analysis.flags.push(Flag::new(
                "turned_over",
                None,
                "the sherd's level, curved end is a lip and its flat end a break: the mouth is taken to be at the lip",
            ));
            (o2, p2)
        }
        None => (o, profile),
    };
    analysis.shape = if profile.complete {
        Shape::CompleteVessel
    } else {
        Shape::Sherd
    };
    analysis.profile = Some(ProfileReport {
        outer: profile.outer.clone(),
        inner: profile.inner.clone(),
        outer_spread_mm: profile.outer_spread_mm.clone(),
        inner_spread_mm: profile.inner_spread_mm.clone(),
        complete: profile.complete,
        angular_range_deg: profile.angular_range_deg,
        angles: profile.angles_deg.len(),
    });
    let mp = MeasureParams {
        sample_step_mm: Some(profile.step_mm),
        ..params.measure
    };
    match measure_profile(&profile.outer, &profile.inner, &mp) {
        Ok(m) => {
            let volume = crate::mesh::stats::MeshStats::compute(work).volume_mm3;
            measure_all(&mut analysis, &o, &profile, &m, &mp, params, volume);
            null_reasons(&mut analysis);
        }
        Err(e) => analysis.flags.push(Flag::new(
            "not_measured",
            None,
            format!("the median profile cannot be measured: {e}"),
        )),
    }
    Ok(analysis)
}

/// A sherd oriented by a weak cue (thinning or widening) whose top is a level flat face (a
/// break) and whose bottom is a level, curved end (a lip) is upside down: the orientation and
/// profile turned over, or `None`.
fn turned_over(
    mesh: &Mesh,
    o: &Orientation,
    profile: &Profile,
    params: &AnalysisParams,
) -> Option<(Orientation, Profile)> {
    let weak = matches!(o.up_cue, UpCue::Thinning | UpCue::Widening);
    let level = |r: [f64; 2]| r[1] - r[0] <= params.rim_level_tol_mm;
    let upside_down = !profile.complete
        && weak
        && profile.flat_top_fraction >= 0.5
        && level(profile.lip_z_range_mm)
        && profile.flat_bottom_fraction < 0.5
        && level(profile.bottom_z_range_mm);
    if !upside_down {
        return None;
    }
    let axis = -o.frame.axis;
    let origin = o.frame.origin + o.frame.axis * o.height_mm;
    let frame = super::Frame::new(origin, axis)?;
    let p = extract_profile(mesh, &frame, &params.profile).ok()?;
    let mut turned = o.clone();
    turned.frame = frame;
    turned.base_point = origin;
    turned.axis.direction = axis;
    turned.up_cue = UpCue::RimEnd;
    Some((turned, p))
}

/// Every headline value that is null gets a reason in the flags (when no flag names it yet).
fn null_reasons(a: &mut Analysis) {
    let m = &a.measurements;
    let checks: [(&str, bool, &str); 13] = [
        (
            "height_mm",
            m.height_mm.is_none(),
            "the height is not measurable",
        ),
        ("rim_diameter_mm", m.rim_diameter_mm.is_none(), "no rim"),
        (
            "rim_inner_diameter_mm",
            m.rim_inner_diameter_mm.is_none(),
            "no rim, or the lip's end on the inner wall was not found",
        ),
        (
            "max_diameter_mm",
            m.max_diameter_mm.is_none(),
            "the maximum diameter is not preserved",
        ),
        (
            "max_diameter_height_mm",
            m.max_diameter_height_mm.is_none(),
            "no maximum diameter, or no base plane to measure its height from (z = 0 is then the lowest point of the find)",
        ),
        (
            "neck_diameter_mm",
            m.neck_diameter_mm.is_none(),
            "no neck: the outer profile does not narrow between its widest point and the rim",
        ),
        ("base_diameter_mm", m.base_diameter_mm.is_none(), "no base"),
        (
            "wall_thickness_mm",
            m.wall_thickness_mm.is_none(),
            "the outer and inner walls could not be paired",
        ),
        (
            "capacity_ml",
            m.capacity_ml.is_none(),
            "the capacity is not measurable",
        ),
        (
            "material_volume_cm3",
            m.material_volume_cm3.is_none(),
            "the material volume is not measurable",
        ),
        (
            "surface_area_mm2",
            m.surface_area_mm2.is_none(),
            "the exterior surface area is not measurable",
        ),
        (
            "rim_fraction",
            m.rim_fraction.is_none(),
            "the rim fraction is defined for vessels only",
        ),
        (
            "asymmetry_mm",
            m.asymmetry_mm.is_none(),
            "the asymmetry is not measurable",
        ),
    ];
    let mut add = Vec::new();
    for (key, missing, reason) in checks {
        if missing && !a.flags.iter().any(|f| f.quantity.as_deref() == Some(key)) {
            add.push(Flag::new("not_measured", Some(key), reason));
        }
    }
    if let Some(w) = m.wall_thickness_mm {
        for (key, missing, reason) in [
            (
                "wall_thickness_mm.below_rim",
                w.below_rim.is_none(),
                "no rim, or the wall is shorter than 10 mm below it",
            ),
            (
                "wall_thickness_mm.at_max_diameter",
                w.at_max_diameter.is_none(),
                "no maximum diameter below the lip (the widest point is the lip itself, or it is not preserved)",
            ),
            (
                "wall_thickness_mm.near_base",
                w.near_base.is_none(),
                "no base, or the wall does not reach 10 mm above it",
            ),
        ] {
            if missing {
                add.push(Flag::new("not_measured", Some(key), reason));
            }
        }
    }
    a.flags.extend(add);
}

/// Per-angle measurements of the section angles (for the spreads).
fn per_angle(profile: &Profile, params: &MeasureParams) -> Vec<ProfileMeasurements> {
    use rayon::prelude::*;
    profile
        .sections
        .par_iter()
        .filter_map(|s| measure_profile(&s.outer, &s.inner, params).ok())
        .collect()
}

fn measure_all(
    a: &mut Analysis,
    o: &Orientation,
    profile: &Profile,
    m: &ProfileMeasurements,
    mp: &MeasureParams,
    params: &AnalysisParams,
    mesh_volume_mm3: Option<f64>,
) {
    let complete = profile.complete;
    // the per-angle walls are raw sections (noisy, not resampled): no edge reconstruction,
    // and a standing-surface tolerance well above the scan noise
    let angles = per_angle(
        profile,
        &MeasureParams {
            sample_step_mm: None,
            base_tolerance_mm: mp.base_tolerance_mm.max(PER_ANGLE_BASE_TOL_MM),
            ..*mp
        },
    );
    let sd = |f: &dyn Fn(&ProfileMeasurements) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = angles.iter().filter_map(f).collect();
        robust_sd(&v)
    };
    // axis uncertainty (partial finds only)
    let u_off = (!complete)
        .then(|| finite(o.axis.offset_confidence_mm / Z90))
        .flatten();
    let u_ang = (!complete)
        .then(|| finite((o.axis.confidence_deg / Z90).to_radians()))
        .flatten();
    let u_diam = |s: Option<f64>| quad(s, u_off.map(|u| 2.0 * u));
    let u_height = |s: Option<f64>, r: f64| quad(s, u_ang.map(|u| u * r));

    let zs = profile.outer.iter().chain(&profile.inner).map(|p| p[1]);
    let (zlo, zhi) = zs.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), z| {
        (l.min(z), h.max(z))
    });
    let preserved_height = finite(zhi - zlo);

    // rim and base preserved?
    let lip_level = profile.lip_z_range_mm[1] - profile.lip_z_range_mm[0];
    let flat_top = profile.flat_top_fraction >= 0.5;
    let rim = complete || (lip_level <= params.rim_level_tol_mm && !flat_top);
    let base =
        complete || o.flags.contains(&OrientFlag::BaseSherd) || o.up_cue == UpCue::BaseRegion;
    // a complete find open at both ends (a spindle whorl, a bead, a tube) has no vessel rim
    let open_ends = complete && o.up_cue == UpCue::Support;
    let vessel_rim = rim && !open_ends;
    let mut flag = |code: &str, q: Option<&str>, why: String| {
        a.flags.push(Flag::new(code, q, why));
    };
    if open_ends {
        flag(
            "open_at_both_ends",
            Some("rim_diameter_mm"),
            "the find is open at both ends (a spindle whorl, a bead, a tube): no rim, capacity or rim fraction; the hole is measured instead".into(),
        );
    }
    if !complete {
        if flat_top && lip_level <= params.rim_level_tol_mm {
            flag(
                "top_flat_ambiguous",
                Some("rim_diameter_mm"),
                "the top of the sherd is a level flat face: a flat lip or a horizontal break cannot be told apart, so no rim is measured".into(),
            );
        } else if !rim {
            flag(
                "rim_not_preserved",
                Some("rim_diameter_mm"),
                format!(
                    "the top of the sherd is not a lip (its height varies by {lip_level:.1} mm along the preserved arc)"
                ),
            );
        }
        if !base {
            flag(
                "base_not_preserved",
                Some("base_diameter_mm"),
                "no base region on the sherd".into(),
            );
        }
    }
    let mut q: Vec<Quantity> = Vec::new();
    let mut push = |name: &str, value: f64, unit: &str, u: Option<f64>, method: &str| {
        if value.is_finite() {
            q.push(Quantity {
                quantity: name.into(),
                value,
                unit: unit.into(),
                uncertainty: u.filter(|u| u.is_finite()),
                method: method.into(),
            });
        }
    };
    let mut out = Measurements {
        preserved_height_mm: preserved_height,
        ..Measurements::default()
    };
    let rim_r = 0.5 * m.rim_diameter_mm;
    if rim && base {
        out.height_mm = Some(m.height_mm);
        push(
            "height_mm",
            m.height_mm,
            "mm",
            u_height(sd(&|x| Some(x.height_mm)), rim_r),
            "highest point of the median profile above the base plane",
        );
    } else {
        a.flags.push(Flag::new(
            "height_not_measurable",
            Some("height_mm"),
            "the height needs both rim and base; preserved_height_mm gives the extent of the sherd",
        ));
    }
    if let Some(h) = preserved_height.filter(|_| !complete) {
        push(
            "preserved_height_mm",
            h,
            "mm",
            None,
            "extent of the median profile along the axis",
        );
    }
    if open_ends {
        let r = profile
            .inner
            .iter()
            .map(|p| p[0])
            .fold(f64::INFINITY, f64::min);
        if r.is_finite() {
            let per: Vec<f64> = profile
                .sections
                .iter()
                .map(|s| 2.0 * s.inner.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min))
                .collect();
            out.hole_diameter_mm = Some(2.0 * r);
            push(
                "hole_diameter_mm",
                2.0 * r,
                "mm",
                robust_sd(&per),
                "narrowest diameter of the hole along the axis (inner median profile)",
            );
        }
    }
    if vessel_rim {
        out.rim_diameter_mm = Some(m.rim_diameter_mm);
        push(
            "rim_diameter_mm",
            m.rim_diameter_mm,
            "mm",
            u_diam(sd(&|x| Some(x.rim_diameter_mm))),
            "twice the radius of the lip top (outer edge of a flat lip) on the median profile",
        );
        let wall = m
            .wall_thickness_mm
            .and_then(|w| w.below_rim.or(Some(w.median)))
            .unwrap_or(f64::NAN);
        let tol = params.profile.lip_tol_mm.max(0.05);
        if let Some(ri) = lip_inner_radius(&profile.inner, flat_top, wall, tol) {
            let per: Vec<f64> = profile
                .sections
                .iter()
                .filter_map(|s| lip_inner_radius(&s.inner, s.flat_top, wall, tol).map(|r| 2.0 * r))
                .collect();
            out.rim_inner_diameter_mm = Some(2.0 * ri);
            push(
                "rim_inner_diameter_mm",
                2.0 * ri,
                "mm",
                u_diam(robust_sd(&per)),
                "twice the radius where the lip meets the inner wall on the median profile",
            );
        } else {
            a.flags.push(Flag::new(
                "rim_inner_not_found",
                Some("rim_inner_diameter_mm"),
                "the inner wall below the lip is too short to find where the lip ends",
            ));
        }
    }
    // maximum diameter: on a sherd only when it lies inside the preserved part
    let max_inside = complete || (rim && base) || {
        let lo = zlo + 2.0;
        let hi = zhi - 2.0;
        m.max_diameter_height_mm > lo && m.max_diameter_height_mm < hi
    };
    if max_inside {
        out.max_diameter_mm = Some(m.max_diameter_mm);
        push(
            "max_diameter_mm",
            m.max_diameter_mm,
            "mm",
            u_diam(sd(&|x| Some(x.max_diameter_mm))),
            "widest point of the median outer profile",
        );
        if base {
            out.max_diameter_height_mm = Some(m.max_diameter_height_mm);
            push(
                "max_diameter_height_mm",
                m.max_diameter_height_mm,
                "mm",
                u_height(
                    sd(&|x| Some(x.max_diameter_height_mm)),
                    0.5 * m.max_diameter_mm,
                ),
                "height of the widest point above the base plane",
            );
        }
        if !(complete || rim && base) {
            a.flags.push(Flag::new(
                "max_diameter_of_preserved_part",
                Some("max_diameter_mm"),
                "the widest point of the preserved part; the vessel may be wider elsewhere",
            ));
        }
    } else {
        a.flags.push(Flag::new(
            "max_diameter_at_break",
            Some("max_diameter_mm"),
            "the widest preserved point is at a break: the maximum diameter is not preserved",
        ));
    }
    if vessel_rim && let Some(n) = m.neck_diameter_mm {
        out.neck_diameter_mm = Some(n);
        push(
            "neck_diameter_mm",
            n,
            "mm",
            u_diam(sd(&|x| x.neck_diameter_mm)),
            "narrowest point of the outer profile between the maximum and the rim",
        );
    }
    if base {
        let b = m.base_diameter_mm;
        out.base_diameter_mm = Some(b);
        push(
            "base_diameter_mm",
            b,
            "mm",
            u_diam(sd(&|x| Some(x.base_diameter_mm))),
            if m.round_base {
                "round bottom: 0 (the vessel touches its base plane in a point)"
            } else {
                "outer edge of the standing surface on the base plane"
            },
        );
        if let Some(bi) = m.base_inner_diameter_mm {
            out.base_inner_diameter_mm = Some(bi);
            push(
                "base_inner_diameter_mm",
                bi,
                "mm",
                u_diam(sd(&|x| x.base_inner_diameter_mm)),
                "inner edge of the ring foot's standing surface",
            );
        }
        if m.round_base {
            a.flags.push(Flag::new(
                "round_base",
                Some("base_diameter_mm"),
                "a round bottom: the base diameter is 0",
            ));
        }
    }
    if let Some(w) = m.wall_thickness_mm {
        let ws = WallStats {
            min: w.min,
            median: w.median,
            max: w.max,
            below_rim: w.below_rim.filter(|_| vessel_rim),
            at_max_diameter: w.at_max_diameter.filter(|_| max_inside),
            near_base: w.near_base.filter(|_| base),
        };
        out.wall_thickness_mm = Some(ws);
        let method = "distance from the outer to the inner median profile, every 0.5 mm along the outer wall";
        push("wall_thickness_min_mm", ws.min, "mm", None, method);
        push(
            "wall_thickness_median_mm",
            ws.median,
            "mm",
            sd(&|x| x.wall_thickness_mm.map(|w| w.median)),
            method,
        );
        push("wall_thickness_max_mm", ws.max, "mm", None, method);
        if let Some(t) = ws.below_rim {
            push(
                "wall_thickness_below_rim_mm",
                t,
                "mm",
                sd(&|x| x.wall_thickness_mm.and_then(|w| w.below_rim)),
                "wall thickness 10 mm below the lip top",
            );
        }
        if let Some(t) = ws.at_max_diameter {
            push(
                "wall_thickness_at_max_diameter_mm",
                t,
                "mm",
                sd(&|x| x.wall_thickness_mm.and_then(|w| w.at_max_diameter)),
                "wall thickness at the height of the maximum diameter",
            );
        }
        if let Some(t) = ws.near_base {
            push(
                "wall_thickness_near_base_mm",
                t,
                "mm",
                sd(&|x| x.wall_thickness_mm.and_then(|w| w.near_base)),
                "wall thickness 10 mm above the base plane",
            );
        }
    }
    let whole_profile = vessel_rim && base;
    match (m.capacity_ml, whole_profile) {
        (Some(c), true) => {
            out.capacity_ml = Some(c);
            let u = quad(
                sd(&|x| x.capacity_ml),
                u_off.map(|u| c * 2.0 * u / rim_r.max(1.0)),
            );
            push(
                "capacity_ml",
                c,
                "ml",
                u,
                "volume inside the inner median profile up to the lip top (revolved, exact per segment)",
            );
        }
        _ => a.flags.push(Flag::new(
            "capacity_not_measurable",
            Some("capacity_ml"),
            "the capacity needs the whole inner profile from the lip to the floor centre",
        )),
    }
    let mesh_cm3 = mesh_volume_mm3.map(|v| v / 1000.0);
    match (m.material_volume_cm3, whole_profile, mesh_cm3) {
        (Some(v), true, _) => {
            out.material_volume_cm3 = Some(v);
            push(
                "material_volume_cm3",
                v,
                "cm3",
                sd(&|x| x.material_volume_cm3),
                "volume of the median section revolved about the axis",
            );
            if let Some(mv) = mesh_cm3.filter(|mv| (mv - v).abs() > 0.02 * mv.abs().max(1e-9)) {
                a.flags.push(Flag::new(
                    "not_rotational_parts",
                    Some("material_volume_cm3"),
                    format!(
                        "the scan encloses {mv:.1} cm³, the revolved median profile {v:.1} cm³: parts that are not rotationally symmetric (handles, lugs, damage) are not in the revolved values (material volume, surface area); mesh_volume_cm3 includes them"
                    ),
                ));
            }
        }
        (_, _, Some(mv)) => {
            out.material_volume_cm3 = Some(mv);
            push(
                "material_volume_cm3",
                mv,
                "cm3",
                None,
                "volume enclosed by the closed scan surface (the find as preserved)",
            );
        }
        _ => a.flags.push(Flag::new(
            "material_volume_not_measurable",
            Some("material_volume_cm3"),
            "the section does not reach the axis and the scan surface is not closed",
        )),
    }
    if let Some(mv) = mesh_cm3 {
        push(
            "mesh_volume_cm3",
            mv,
            "cm3",
            None,
            "volume enclosed by the closed scan surface (small holes filled)",
        );
    }
    if complete {
        out.surface_area_mm2 = Some(m.outer_surface_area_mm2);
        push(
            "surface_area_mm2",
            m.outer_surface_area_mm2,
            "mm2",
            sd(&|x| Some(x.outer_surface_area_mm2)),
            "exterior surface of the median outer profile revolved about the axis",
        );
        let s: Vec<f64> = profile
            .outer_spread_mm
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        if !s.is_empty() {
            let rms = (s.iter().map(|x| x * x).sum::<f64>() / s.len() as f64).sqrt();
            out.asymmetry_mm = Some(rms);
            push(
                "asymmetry_mm",
                rms,
                "mm",
                None,
                "RMS over the outer profile of the spread of the section angles about the median profile",
            );
        }
    } else {
        a.flags.push(Flag::new(
            "whole_vessel_values",
            Some("surface_area_mm2"),
            "the exterior surface area needs the whole circumference",
        ));
        a.flags.push(Flag::new(
            "whole_vessel_values",
            Some("asymmetry_mm"),
            "the asymmetry needs the whole circumference",
        ));
    }
    let rim_fraction = if open_ends {
        None
    } else if complete {
        Some(1.0)
    } else if rim {
        Some((profile.top_angle_deg.min(profile.coverage_deg) / 360.0).clamp(0.0, 1.0))
    } else {
        Some(0.0)
    };
    out.rim_fraction = rim_fraction;
    if let Some(f) = rim_fraction {
        push(
            "rim_fraction",
            f,
            "1",
            None,
            if complete {
                "complete vessel"
            } else {
                "preserved rim arc / 360° (estimated vessel equivalent)"
            },
        );
    }
    a.measurements = out;
    a.quantities = q;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_lip_inner_corner_is_exact() {
        // lip top from r = 50 to r = 45 at z = 100, wall straight down at r = 45
        let mut inner = vec![];
        for k in 0..=10 {
            inner.push([50.0 - 0.5 * k as f64, 100.0]);
        }
        for k in 1..=60 {
            inner.push([45.0, 100.0 - 0.5 * k as f64]);
        }
        let r = lip_inner_radius(&inner, true, 5.0, 0.1).unwrap();
        assert!((r - 45.0).abs() < 1e-9, "{r}");
    }

    #[test]
    fn rounded_lip_inner_end_within_tolerance() {
        // semicircular lip of radius 2.5 centred at (47.5, 97.5), inner wall at r = 45
        let mut inner = vec![];
        for k in 0..=18 {
            let t = std::f64::consts::FRAC_PI_2 * (1.0 + k as f64 / 18.0);
            inner.push([47.5 + 2.5 * t.cos(), 97.5 + 2.5 * t.sin()]);
        }
        for k in 1..=60 {
            inner.push([45.0, 97.5 - 0.5 * k as f64]);
        }
        let r = lip_inner_radius(&inner, false, 5.0, 0.1).unwrap();
        assert!((r - 45.0).abs() <= 0.1 + 1e-9, "{r}");
    }

    #[test]
    fn measurements_format_with_their_units() {
        assert_eq!(
            format_measurement(100.256, "mm", Some(0.35)),
            "100.26 ± 0.35 mm"
        );
        assert_eq!(format_measurement(752.5, "ml", Some(2.4)), "752 ± 2 ml");
        assert_eq!(
            format_measurement(752.5, "ml", Some(0.04)),
            "752.50 ± 0.04 ml"
        );
        assert_eq!(format_measurement(0.19531, "1", None), "0.195");
        assert_eq!(format_measurement(44828.0, "mm2", None), "44828 mm²");
    }

    #[test]
    fn robust_sd_of_few_values_is_none() {
        assert_eq!(robust_sd(&[1.0, 2.0]), None);
        let s = robust_sd(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert!((s - 1.4826).abs() < 1e-12);
    }
}
