//! Cylindrical, conical and piecewise-conical developments ("unrollings") of decorated vessels,
//! drawn true to scale by the normal renderer.
//!
//! # Input
//! A mesh in its vessel frame (z along the axis from base to mouth, z = 0 on the base plane,
//! mm), its per-face `filled` flags and the vessel's median outer profile as `(r, z)` points
//! from the base to the lip.
//!
//! # Method
//! 1. **Band.** `band_mm = [z0, z1]`, or by default the outer wall: from where the profile
//!    leaves the bottom (the end of the initial run of profile segments flatter than 45°
//!    within `max(0.5 mm, 1 %` of the height) of the lowest z) to the highest point of the
//!    profile. The profile used below is the wall
//!    part of the outer profile (from that point on) clipped to the band.
//! 2. **Exterior faces.** A face is developed when its unit normal points away from the axis
//!    (`n̂·r̂ > 0` at its centroid), its centroid's `(r, z)` lies within
//!    [`UnrollParams::surface_tolerance_mm`] of the band's profile, and it reaches into the
//!    open band. Handles and the inner wall are left out. Faces are clipped exactly at the
//!    planes `z = z0`, `z = z1` and, for piecewise cones, at every piece boundary, so each
//!    developed triangle lies on one piece.
//! 3. **Seam.** Angles θ are measured from +x towards +y. Faces crossing the cut half-plane
//!    θ = θ0 (`seam_deg`) are split exactly by it (a triangle with one vertex on one side
//!    becomes three triangles with new vertices on the two cut edges); points on the cut get
//!    two developed copies, one at θ' = θ0 and one at θ' = θ0 + 2π, so the development is
//!    one piece from θ0 to θ0 + 2π without overlap. Every other point uses the unwrapped
//!    θ' ∈ [θ0, θ0 + 2π). With `u = θ' − θc`, θc = θ0 + π (the centre meridian, opposite
//!    the seam: with the default seam at +y it is the front, −y).
//! 4. **Maps** (X right along the circles, Y up, `d` the relief, positive outwards):
//!    - *Cylinder* of radius R0: `X = Xc + R0·u`, `Y = Y0 + z`, `d = r − R0`. A single
//!      cylinder has `Xc = π R0`, `Y0 = 0`, i.e. `X = R0 (θ' − θ0)`, `Y = z`.
//!    - *Cone* with apex `z_a` on the axis and half-angle α (`tan α = dr/dz`, negative when
//!      the cone narrows upwards): with `g = (sin α, cos α)` the generator and
//!      `n = (cos α, −sin α)` the outward normal in the `(r, z)` half-plane, the signed slant
//!      distance from the apex is `t = r sin α + (z − z_a) cos α` and the relief
//!      `d = r cos α − (z − z_a) sin α` (the signed normal distance to the cone). With
//!      `φ = u sin α`: `X = Xc + t sin φ`, `Y = Y0 + t cos φ`. The development is an
//!      annular sector of angle 2π |sin α| about the developed apex `(Xc, Y0)`, the mouth up
//!      (below the apex for a cone narrowing upwards), X growing with θ like the cylinder,
//!      the sector's centre line the vertical `X = Xc`. |sin α| < 1e-6 is the cylinder.
//!    - *Auto*: the cylinder of the mean radius when its distortion over the band's profile
//!      is within `max_angle_distortion`, else the least-squares cone when it is, else
//!      piecewise cones: the profile is split recursively (Douglas–Peucker: at the profile
//!      point farthest from the chord, both parts at least `min_band_mm` high) until the
//!      cone through each part's end points (its chord) keeps the estimated angle
//!      distortion within the tolerance. Neighbouring chord cones share the profile point
//!      at their boundary, so the lower band's top circle and the upper band's bottom circle
//!      have the same developed length; the bands are stacked with their centre lines on
//!      `X = Xc` and touching there (the arcs are tangent at the centre line and part
//!      towards the seam, as they must: the two cones' developed radii differ).
//!
//!    `Xc = π R_ref` for every piece, with `R_ref` the radius of the reference circle: the
//!    piece's surface (cylinder or cone) at the middle height of the band;
//!    [`Developed::reference_length_mm`] = 2π R_ref is its developed length. On the centre
//!    line Y starts at z0 at the band's bottom and grows by the slant length.
//! 5. **Developed mesh.** Positions `(X, −d, Y)`: x right, y = −relief (relief comes
//!    towards the front viewer at −y), z = Y up: drawn with `View::Front` by the normal
//!    renderer ([`render_developed`]). Normals are left out.
//! 6. **Distortion.** Per developed face, the Jacobian J of the affine map from the 3D face
//!    (in its own orthonormal 2D frame) to its developed `(X, Y)` triangle, singular values
//!    σ1 ≥ σ2: area distortion `σ1σ2 − 1`, angle distortion `σ1/σ2`, isometric distortion
//!    `max(|σ1 − 1|, |1/σ2 − 1|)`. A face split at the seam or a piece boundary reports the
//!    Jacobian of its whole source face on that piece (the cut points interpolate the
//!    surface, so the slivers of a cut would otherwise report their interpolation error).
//!    The statistics ([`Distortion`]) are area-weighted (3D area) over the *surface* faces:
//!    those whose normal is within 60° of the reference surface's normal. The walls of
//!    incisions and stamps are relief that a development shows edge-on (their `(X, Y)`
//!    triangle degenerates, σ2 → 0); their values are in the per-face vectors but not in the
//!    statistics. Degenerate source faces get NaN.
//!
//! # Performance
//! Classification, the maps and the distortion run in parallel (rayon) over faces and
//! vertices; only the assembly of the developed index buffer is a sequential pass over the
//! faces (array look-ups; a hash map only for cut points). The output is a fixed function of
//! the input: the same for any number of threads.
//!
//! # Limits
//! The profile is taken as a function r(z) over the band: an overhanging rim (where the
//! profile turns back down) is developed on the piece of its height. With piecewise cones
//! the relief next to a piece boundary is developed by each piece's own cone, so deep relief
//! crossing a boundary shows a small step there; towards the seam the pieces' arcs part
//! (gaps or overlaps of the order of the band width times the difference of the pieces'
//! sector angles).

use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::ToneImage;
use super::camera::View;
use super::figure::{Figure, RenderCache, RenderError, RenderParams, render_cached};
use super::raster::{self, NO_TRIANGLE};
use super::scene::{ObjectFrame, Scene, UpAxis};
use crate::mesh::Mesh;

/// The method name recorded with every development.
pub const METHOD: &str = "sherd.unroll/1";

/// |sin α| below which a cone is developed as a cylinder.
const CYLINDER_SIN: f64 = 1e-6;

/// Relative distance (× the point's distance from the axis) within which a vertex counts as
/// lying on the seam half-plane.
const SEAM_EPS: f64 = 1e-12;

/// The most pieces a piecewise development is split into.
const MAX_PIECES: usize = 200;

/// The surface a development is made on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnrollKind {
    /// A cylinder of a reference radius.
    Cylinder,
    /// One cone, given or fitted to the profile.
    Cone,
    /// A cylinder, a cone or piecewise cones, whatever keeps the angle distortion within
    /// the tolerance.
    Auto,
}

impl UnrollKind {
    /// The name in parameters and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            UnrollKind::Cylinder => "cylinder",
            UnrollKind::Cone => "cone",
            UnrollKind::Auto => "auto",
        }
    }

    /// Parse `cylinder`, `cone` or `auto` (case-insensitive).
    pub fn parse(s: &str) -> Option<UnrollKind> {
        match s.trim().to_ascii_lowercase().as_str() {
            "cylinder" => Some(UnrollKind::Cylinder),
            "cone" => Some(UnrollKind::Cone),
            "auto" => Some(UnrollKind::Auto),
            _ => None,
        }
    }
}

/// A given cone: its apex on the axis and its half-angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConeSpec {
    /// Height of the apex on the axis (mm).
    pub apex_z_mm: f64,
    /// Half-angle α in degrees, `tan α = dr/dz`: positive for a cone widening upwards (apex
    /// below the band), negative for one narrowing upwards (apex above); |α| < 90°.
    pub half_angle_deg: f64,
}

/// Everything a development is made with (recorded with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct UnrollParams {
    /// The surface to develop on.
    pub kind: UnrollKind,
    /// The height band `[z0, z1]` (mm, z0 < z1); `None`: the whole outer wall, from where
    /// the profile leaves the bottom to the lip.
    pub band_mm: Option<[f64; 2]>,
    /// Cylinder: the reference radius (mm); `None`: the mean outer radius over the band
    /// (weighted by the profile's arc length).
    pub radius_mm: Option<f64>,
    /// Cone: the cone; `None`: the least-squares line r(z) of the profile over the band.
    pub cone: Option<ConeSpec>,
    /// The cut meridian θ0 in degrees (from +x towards +y); 90 = at the back (+y), away
    /// from the front viewer. For a sherd, put it opposite the sherd's middle.
    pub seam_deg: f64,
    /// Auto: the largest angle distortion σ1/σ2 (≥ 1) a piece may have.
    pub max_angle_distortion: f64,
    /// Auto: the lowest piece (mm, > 0).
    pub min_band_mm: f64,
    /// Largest distance (mm, > 0) of a face's centroid from the outer profile in the
    /// `(r, z)` half-plane for the face to count as exterior surface (covers relief and the
    /// profile's inaccuracy; less than half the wall thickness keeps the inner wall out).
    pub surface_tolerance_mm: f64,
}

impl Default for UnrollParams {
    /// Auto, the whole wall, the seam at the back, σ1/σ2 ≤ 1.02, pieces ≥ 5 mm, faces within
    /// 3 mm of the profile.
    fn default() -> UnrollParams {
        UnrollParams {
            kind: UnrollKind::Auto,
            band_mm: None,
            radius_mm: None,
            cone: None,
            seam_deg: 90.0,
            max_angle_distortion: 1.02,
            min_band_mm: 5.0,
            surface_tolerance_mm: 3.0,
        }
    }
}

/// One band of a development and the surface it is developed on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Piece {
    /// Bottom of the band (mm).
    pub z0_mm: f64,
    /// Top of the band (mm).
    pub z1_mm: f64,
    /// [`UnrollKind::Cylinder`] or [`UnrollKind::Cone`].
    pub kind: UnrollKind,
    /// The cone's apex height on the axis (mm); `None` for a cylinder.
    pub apex_z_mm: Option<f64>,
    /// The cone's half-angle (degrees, `tan α = dr/dz`); 0 for a cylinder.
    pub half_angle_deg: f64,
    /// The surface's radius at the band's middle height (cylinder: its radius) (mm).
    pub reference_radius_mm: f64,
    /// Developed X of the centre meridian θ0 + π (mm).
    pub x_centre_mm: f64,
    /// Developed Y of the apex (cone) or of z = 0 (cylinder) (mm).
    pub y_origin_mm: f64,
    /// The seam θ0 (degrees).
    pub seam_deg: f64,
}

/// Distortion statistics of a development (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    /// Area-weighted mean of σ1σ2 − 1 (signed).
    pub area_mean: f64,
    /// Largest |σ1σ2 − 1|.
    pub area_max: f64,
    /// Area-weighted mean of σ1/σ2.
    pub angle_mean: f64,
    /// Largest σ1/σ2.
    pub angle_max: f64,
    /// Largest max(|σ1 − 1|, |1/σ2 − 1|).
    pub isometric_max: f64,
    /// The faces in the statistics.
    pub triangles: usize,
}

/// A development: the developed mesh, ready to draw from the front, with its pieces and
/// distortion.
#[derive(Debug, Clone, PartialEq)]
pub struct Developed {
    /// Positions `(X, −relief, Y)` (mm); normals `None`.
    pub mesh: Mesh,
    /// Per developed face: from a reconstructed (filled) source face (empty when the input
    /// had no flags).
    pub filled: Vec<bool>,
    /// The bands, from the bottom up.
    pub pieces: Vec<Piece>,
    /// Distortion statistics over the surface faces.
    pub distortion: Distortion,
    /// Per developed face: σ1σ2 − 1 (NaN for degenerate source faces).
    pub face_area_distortion: Vec<f32>,
    /// Per developed face: σ1/σ2 (∞ where the developed triangle degenerates, NaN for
    /// degenerate source faces).
    pub face_angle_distortion: Vec<f32>,
    /// `[xmin, xmax, ymin, ymax]` of the development (mm).
    pub extent_mm: [f64; 4],
    /// The developed length of the reference circle (mm).
    pub reference_length_mm: f64,
    /// Per developed vertex: its position on the vessel (vessel frame, mm).
    pub source_mm: Vec<DVec3>,
    /// Per developed vertex: the index of its piece in `pieces`.
    pub vertex_piece: Vec<u16>,
    /// The parameters as used.
    pub params: UnrollParams,
}

/// Errors of unrolling.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum UnrollError {
    /// Fewer than two usable profile points.
    #[error(
        "no outer profile: at least two finite (r, z) points with r ≥ 0 are needed, got {points} usable of {given}"
    )]
    NoProfile { points: usize, given: usize },
    /// The band does not meet the outer wall's profile.
    #[error(
        "the band z = {z0} … {z1} mm lies outside the outer wall's profile (z = {profile_z0} … {profile_z1} mm)"
    )]
    BandOutsideProfile {
        z0: f64,
        z1: f64,
        profile_z0: f64,
        profile_z1: f64,
    },
    /// No face of the mesh is exterior wall within the band.
    #[error(
        "no exterior faces in the band z = {z0} … {z1} mm (faces facing away from the axis within {tolerance} mm of the outer profile)"
    )]
    NoFaces { z0: f64, z1: f64, tolerance: f64 },
    /// A parameter out of its range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    BadParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// The cone cannot develop the band (its apex within the band, no height to fit).
    #[error("the cone is degenerate: {0}")]
    ConeDegenerate(String),
    /// Per-face input of the wrong length.
    #[error("{what}: expected {expected} entries, got {got}")]
    SizeMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A triangle names a vertex the mesh does not have.
    #[error("triangle {triangle} refers to vertex {index}, but there are {vertices} vertices")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
}

fn bad(name: &'static str, value: f64, reason: &'static str) -> UnrollError {
    UnrollError::BadParameter {
        name,
        value,
        reason,
    }
}

/// A piece's map in computable form.
#[derive(Debug, Clone, Copy)]
struct Map {
    cylinder: bool,
    /// Cylinder radius.
    r0: f64,
    sa: f64,
    ca: f64,
    za: f64,
    xc: f64,
    y0: f64,
    theta_c: f64,
}

impl Map {
    fn of(p: &Piece) -> Map {
        let a = p.half_angle_deg.to_radians();
        let theta0 = p.seam_deg.to_radians();
        Map {
            cylinder: p.kind == UnrollKind::Cylinder,
            r0: p.reference_radius_mm,
            sa: a.sin(),
            ca: a.cos(),
            za: p.apex_z_mm.unwrap_or(0.0),
            xc: p.x_centre_mm,
            y0: p.y_origin_mm,
            theta_c: theta0 + PI,
        }
    }

    /// `(X, Y, d)` of the point at radius `r`, height `z`, unwrapped angle `theta`.
    #[inline]
    fn develop(&self, r: f64, z: f64, theta: f64) -> DVec3 {
        let u = theta - self.theta_c;
        if self.cylinder {
            DVec3::new(self.xc + self.r0 * u, self.y0 + z, r - self.r0)
        } else {
            let dz = z - self.za;
            let t = r * self.sa + dz * self.ca;
            let d = r * self.ca - dz * self.sa;
            let (s, c) = (u * self.sa).sin_cos();
            DVec3::new(self.xc + t * s, self.y0 + t * c, d)
        }
    }

    /// Slant coordinate of the surface's circle at height z (cylinder: z).
    fn t_at(&self, z: f64) -> f64 {
        if self.cylinder {
            z
        } else {
            (z - self.za) / self.ca
        }
    }

    /// The surface's radius at height z.
    fn radius_at(&self, z: f64) -> f64 {
        if self.cylinder {
            self.r0
        } else {
            (z - self.za) * self.sa / self.ca
        }
    }

    /// Unit outward normal of the surface at the angle of the point `p`.
    fn normal_at(&self, p: DVec3) -> DVec3 {
        let rhat = DVec3::new(p.x, p.y, 0.0).normalize_or_zero();
        if self.cylinder {
            rhat
        } else {
            rhat * self.ca - DVec3::Z * self.sa
        }
    }

    /// Angle distortion estimated at a profile point `(r, z)` with unit tangent `tau`.
    fn profile_distortion(&self, p: DVec2, tau: DVec2) -> f64 {
        let (kc, km) = if self.cylinder {
            (self.r0 / p.x, tau.y.abs())
        } else {
            let t = p.x * self.sa + (p.y - self.za) * self.ca;
            (t * self.sa / p.x, (tau.x * self.sa + tau.y * self.ca).abs())
        };
        let (hi, lo) = (kc.max(km), kc.min(km));
        if lo > 0.0 { hi / lo } else { f64::INFINITY }
    }
}

impl Piece {
    /// The developed position `(X, −d, Y)` of the vessel-frame point `p`, at the unwrapped
    /// angle `theta_deg` ∈ [θ0, θ0 + 360°] (`None`: from `p`, unwrapped into
    /// [θ0, θ0 + 360°)).
    pub fn develop(&self, p: DVec3, theta_deg: Option<f64>) -> DVec3 {
        let m = Map::of(self);
        let theta = match theta_deg {
            Some(t) => t.to_radians(),
            None => unwrap_theta(p, self.seam_deg.to_radians()),
        };
        let q = m.develop(p.x.hypot(p.y), p.z, theta);
        DVec3::new(q.x, -q.z, q.y)
    }

    /// Roll a developed position `(X, −d, Y)` back onto the vessel: the inverse of
    /// [`Piece::develop`].
    pub fn roll(&self, q: DVec3) -> DVec3 {
        let m = Map::of(self);
        let d = -q.y;
        let (u, r, z) = if m.cylinder {
            ((q.x - m.xc) / m.r0, m.r0 + d, q.z - m.y0)
        } else {
            let (dx, dy) = (q.x - m.xc, q.z - m.y0);
            let s = m.sa.signum();
            let t = s * dx.hypot(dy);
            let phi = (s * dx).atan2(s * dy);
            (phi / m.sa, t * m.sa + d * m.ca, m.za + t * m.ca - d * m.sa)
        };
        let (st, ct) = (m.theta_c + u).sin_cos();
        DVec3::new(r * ct, r * st, z)
    }
}

/// θ unwrapped into [θ0, θ0 + 2π).
#[inline]
fn unwrap_theta(p: DVec3, theta0: f64) -> f64 {
    theta0 + (p.y.atan2(p.x) - theta0).rem_euclid(TAU)
}

/// A cone or cylinder over a band, before placement.
#[derive(Debug, Clone, Copy)]
struct Surface {
    z0: f64,
    z1: f64,
    /// `Some((apex z, α rad))` for a cone.
    cone: Option<(f64, f64)>,
    /// Cylinder radius.
    radius: f64,
}

impl Surface {
    fn map(&self) -> Map {
        match self.cone {
            Some((za, a)) => Map {
                cylinder: false,
                r0: 0.0,
                sa: a.sin(),
                ca: a.cos(),
                za,
                xc: 0.0,
                y0: 0.0,
                theta_c: 0.0,
            },
            None => Map {
                cylinder: true,
                r0: self.radius,
                sa: 0.0,
                ca: 1.0,
                za: 0.0,
                xc: 0.0,
                y0: 0.0,
                theta_c: 0.0,
            },
        }
    }

    /// The cone through two profile points (a cylinder when nearly vertical).
    fn chord(a: DVec2, b: DVec2) -> Surface {
        let (z0, z1) = (a.y.min(b.y), a.y.max(b.y));
        let k = (b.x - a.x) / (b.y - a.y);
        let alpha = k.atan();
        if !k.is_finite() || alpha.sin().abs() < CYLINDER_SIN {
            Surface {
                z0,
                z1,
                cone: None,
                radius: 0.5 * (a.x + b.x),
            }
        } else {
            Surface {
                z0,
                z1,
                cone: Some((a.y - a.x / k, alpha)),
                radius: 0.0,
            }
        }
    }

    /// The cone of a line r = c0 + k z over [z0, z1].
    fn line(z0: f64, z1: f64, c0: f64, k: f64) -> Result<Surface, UnrollError> {
        let alpha = k.atan();
        if alpha.sin().abs() < CYLINDER_SIN {
            return Ok(Surface {
                z0,
                z1,
                cone: None,
                radius: c0 + k * 0.5 * (z0 + z1),
            });
        }
        let s = Surface {
            z0,
            z1,
            cone: Some((-c0 / k, alpha)),
            radius: 0.0,
        };
        s.check()?;
        Ok(s)
    }

    /// The surface must have a positive radius over the whole band.
    fn check(&self) -> Result<(), UnrollError> {
        let m = self.map();
        let (ra, rb) = (m.radius_at(self.z0), m.radius_at(self.z1));
        if !(ra > 0.0 && rb > 0.0 && ra.is_finite() && rb.is_finite()) {
            return Err(UnrollError::ConeDegenerate(format!(
                "its radius over the band z = {} … {} mm runs from {ra:.4} to {rb:.4} mm: the apex (z = {:.4} mm) must lie outside the band, on the side where the cone narrows to it",
                self.z0, self.z1, m.za
            )));
        }
        Ok(())
    }

    /// The largest estimated angle distortion over the profile samples within the band.
    fn max_distortion(&self, prof: &[DVec2]) -> f64 {
        let m = self.map();
        let mut worst: f64 = 1.0;
        for w in prof.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (lo, hi) = (a.y.min(b.y), a.y.max(b.y));
            if hi < self.z0 - 1e-9 || lo > self.z1 + 1e-9 {
                continue;
            }
            let dl = b - a;
            let len = dl.length();
            if len.is_nan() || len <= 0.0 {
                continue;
            }
            let tau = dl / len;
            for f in [0.0, 0.25, 0.5, 0.75, 1.0] {
                let p = a + dl * f;
                if p.y < self.z0 - 1e-9 || p.y > self.z1 + 1e-9 || p.x <= 0.0 {
                    continue;
                }
                worst = worst.max(m.profile_distortion(p, tau));
            }
        }
        worst
    }
}

/// The usable profile points.
fn clean_profile(outer: &[[f64; 2]]) -> Result<Vec<DVec2>, UnrollError> {
    let mut pts: Vec<DVec2> = Vec::with_capacity(outer.len());
    for p in outer {
        let q = DVec2::new(p[0], p[1]);
        if q.is_finite() && q.x >= 0.0 && pts.last() != Some(&q) {
            pts.push(q);
        }
    }
    if pts.len() < 2 {
        return Err(UnrollError::NoProfile {
            points: pts.len(),
            given: outer.len(),
        });
    }
    Ok(pts)
}

/// The index where the wall leaves the bottom: the end of the initial run of profile
/// segments flatter than 45° within `max(0.5 mm, 1 %` of the height) of the lowest point.
fn wall_start(pts: &[DVec2]) -> usize {
    let zmin = pts.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let zmax = pts.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    let tol = (0.01 * (zmax - zmin)).max(0.5);
    let mut k = 0;
    while k + 2 < pts.len() {
        let d = pts[k + 1] - pts[k];
        if pts[k + 1].y > zmin + tol || d.y.abs() > d.x.abs() {
            break;
        }
        k += 1;
    }
    k
}

/// The wall polyline clipped to the slab z0 ≤ z ≤ z1.
fn clip_profile(wall: &[DVec2], z0: f64, z1: f64) -> Vec<DVec2> {
    fn push(p: DVec2, out: &mut Vec<DVec2>) {
        if out.last().is_none_or(|l| (*l - p).length() > 1e-12) {
            out.push(p);
        }
    }
    let mut out: Vec<DVec2> = Vec::new();
    for w in wall.windows(2) {
        let (a, b) = (w[0], w[1]);
        let d = b.y - a.y;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        if d.abs() < 1e-300 {
            if a.y < z0 || a.y > z1 {
                continue;
            }
        } else {
            let (ta, tb) = ((z0 - a.y) / d, (z1 - a.y) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
            if t0 > t1 {
                continue;
            }
        }
        let pa = if t0 == 0.0 { a } else { a + (b - a) * t0 };
        let pb = if t1 == 1.0 { b } else { a + (b - a) * t1 };
        push(pa, &mut out);
        push(pb, &mut out);
    }
    out
}

/// Arc-length weighted least-squares line r = c0 + k z and the mean radius.
fn fit_line(prof: &[DVec2]) -> (Option<(f64, f64)>, f64) {
    let (mut sw, mut sz, mut sr, mut szz, mut szr) = (0.0, 0.0, 0.0, 0.0, 0.0);
    // two-point Gauss–Legendre per segment: exact for the quadratic integrands
    let g = 0.5 / 3f64.sqrt();
    for w in prof.windows(2) {
        let len = (w[1] - w[0]).length();
        for f in [0.5 - g, 0.5 + g] {
            let p = w[0] + (w[1] - w[0]) * f;
            let wt = 0.5 * len;
            sw += wt;
            sz += wt * p.y;
            sr += wt * p.x;
            szz += wt * p.y * p.y;
            szr += wt * p.y * p.x;
        }
    }
    if sw.is_nan() || sw <= 0.0 {
        return (None, prof.first().map_or(0.0, |p| p.x));
    }
    let mean_r = sr / sw;
    let (mz, mr) = (sz / sw, sr / sw);
    let var = szz / sw - mz * mz;
    let cov = szr / sw - mz * mr;
    let span = prof.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max)
        - prof.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    if var.is_nan() || var <= 1e-12 * span.max(1.0).powi(2) {
        return (None, mean_r);
    }
    let k = cov / var;
    (Some((mr - k * mz, k)), mean_r)
}

/// Douglas–Peucker splitting of the profile into chord cones.
fn split_profile(
    prof: &[DVec2],
    tol: f64,
    min_band: f64,
    out: &mut Vec<usize>,
    a: usize,
    b: usize,
) {
    let chord = Surface::chord(prof[a], prof[b]);
    if chord.max_distortion(&prof[a..=b]) <= tol || out.len() >= MAX_PIECES {
        return;
    }
    let (pa, pb) = (prof[a], prof[b]);
    let dir = (pb - pa).normalize_or_zero();
    let mut best: Option<(usize, f64)> = None;
    for (k, p) in prof.iter().enumerate().take(b).skip(a + 1) {
        if p.y - pa.y < min_band || pb.y - p.y < min_band {
            continue;
        }
        let v = *p - pa;
        let dist = (v.x * dir.y - v.y * dir.x).abs();
        if best.is_none_or(|(_, d)| dist > d) {
            best = Some((k, dist));
        }
    }
    if let Some((k, _)) = best {
        split_profile(prof, tol, min_band, out, a, k);
        out.push(k);
        split_profile(prof, tol, min_band, out, k, b);
    }
}

/// The surfaces of the development over [z0, z1], bottom up.
fn surfaces(
    prof: &[DVec2],
    z0: f64,
    z1: f64,
    params: &UnrollParams,
) -> Result<Vec<Surface>, UnrollError> {
    let (line, mean_r) = fit_line(prof);
    let cylinder = |radius: f64| -> Result<Surface, UnrollError> {
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(bad(
                "radius_mm",
                radius,
                "the cylinder's radius must be a positive number of mm",
            ));
        }
        Ok(Surface {
            z0,
            z1,
            cone: None,
            radius,
        })
    };
    let fitted_cone = || -> Result<Surface, UnrollError> {
        match line {
            Some((c0, k)) => Surface::line(z0, z1, c0, k),
            None => Err(UnrollError::ConeDegenerate(format!(
                "the outer profile over the band z = {z0} … {z1} mm has no height to fit a line r(z) to"
            ))),
        }
    };
    match params.kind {
        UnrollKind::Cylinder => Ok(vec![cylinder(params.radius_mm.unwrap_or(mean_r))?]),
        UnrollKind::Cone => match params.cone {
            Some(c) => {
                let a = c.half_angle_deg.to_radians();
                if !(c.apex_z_mm.is_finite() && c.half_angle_deg.abs() < 90.0) {
                    return Err(bad(
                        "cone.half_angle_deg",
                        c.half_angle_deg,
                        "the half-angle must lie strictly between −90 and 90 degrees and the apex be finite",
                    ));
                }
                if a.sin().abs() < CYLINDER_SIN {
                    let s = Surface {
                        z0,
                        z1,
                        cone: Some((c.apex_z_mm, a)),
                        radius: 0.0,
                    };
                    let r = s.map().radius_at(0.5 * (z0 + z1));
                    return Ok(vec![cylinder(if r > 0.0 { r } else { mean_r })?]);
                }
                let s = Surface {
                    z0,
                    z1,
                    cone: Some((c.apex_z_mm, a)),
                    radius: 0.0,
                };
                s.check()?;
                Ok(vec![s])
            }
            None => Ok(vec![fitted_cone()?]),
        },
        UnrollKind::Auto => {
            let tol = params.max_angle_distortion;
            let cyl = cylinder(mean_r)?;
            if cyl.max_distortion(prof) <= tol {
                return Ok(vec![cyl]);
            }
            if let Ok(c) = fitted_cone()
                && c.max_distortion(prof) <= tol
            {
                return Ok(vec![c]);
            }
            let min_band = params.min_band_mm.max((z1 - z0) / MAX_PIECES as f64);
            let mut cuts = Vec::new();
            split_profile(prof, tol, min_band, &mut cuts, 0, prof.len() - 1);
            let mut zs: Vec<f64> = vec![z0];
            let mut pts: Vec<DVec2> = vec![prof[0]];
            for &k in &cuts {
                let p = prof[k];
                if p.y > zs[zs.len() - 1] + 1e-9 && p.y < z1 - 1e-9 {
                    zs.push(p.y);
                    pts.push(p);
                }
            }
            pts.push(prof[prof.len() - 1]);
            zs.push(z1);
            let mut out = Vec::with_capacity(pts.len() - 1);
            for k in 0..pts.len() - 1 {
                let mut s = Surface::chord(pts[k], pts[k + 1]);
                s.z0 = zs[k];
                s.z1 = zs[k + 1];
                if s.check().is_err() {
                    // a chord reaching the axis: the piece's mean-radius cylinder instead
                    let sub = clip_profile(prof, s.z0, s.z1);
                    let (_, r) = fit_line(&sub);
                    s = Surface {
                        cone: None,
                        radius: r.max(1e-3),
                        ..s
                    };
                }
                out.push(s);
            }
            Ok(out)
        }
    }
}

/// Place the surfaces: common centre line, stacked along it.
fn place(surf: &[Surface], z0: f64, z1: f64, seam_deg: f64) -> (Vec<Piece>, f64) {
    let zm = 0.5 * (z0 + z1);
    let k_ref = surf
        .iter()
        .position(|s| zm <= s.z1)
        .unwrap_or(surf.len().saturating_sub(1));
    let r_ref = surf.get(k_ref).map_or(0.0, |s| s.map().radius_at(zm));
    let xc = PI * r_ref;
    let mut pieces = Vec::with_capacity(surf.len());
    let mut y_bottom = z0; // the centre line's Y at the current piece's bottom
    for s in surf {
        let m = s.map();
        let y0 = y_bottom - m.t_at(s.z0);
        let (kind, apex, alpha) = match s.cone {
            Some((za, a)) => (UnrollKind::Cone, Some(za), a.to_degrees()),
            None => (UnrollKind::Cylinder, None, 0.0),
        };
        pieces.push(Piece {
            z0_mm: s.z0,
            z1_mm: s.z1,
            kind,
            apex_z_mm: apex,
            half_angle_deg: alpha,
            reference_radius_mm: m.radius_at(0.5 * (s.z0 + s.z1)),
            x_centre_mm: xc,
            y_origin_mm: y0,
            seam_deg,
        });
        y_bottom = y0 + m.t_at(s.z1);
    }
    (pieces, TAU * r_ref)
}

/// Distance queries to the band's profile in the (r, z) half-plane, bucketed by z.
struct ProfileIndex {
    segs: Vec<(DVec2, DVec2)>,
    bins: Vec<Vec<u32>>,
    zlo: f64,
    inv: f64,
    tol: f64,
}

impl ProfileIndex {
    fn new(prof: &[DVec2], tol: f64) -> ProfileIndex {
        let segs: Vec<(DVec2, DVec2)> = if prof.len() == 1 {
            vec![(prof[0], prof[0])]
        } else {
            prof.windows(2).map(|w| (w[0], w[1])).collect()
        };
        let zlo = prof.iter().map(|p| p.y).fold(f64::INFINITY, f64::min) - tol;
        let zhi = prof.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max) + tol;
        let n = (2 * segs.len()).clamp(16, 4096);
        let inv = n as f64 / (zhi - zlo).max(1e-9);
        let mut bins = vec![Vec::new(); n];
        for (i, (a, b)) in segs.iter().enumerate() {
            let lo = ((a.y.min(b.y) - tol - zlo) * inv).floor().max(0.0) as usize;
            let hi = ((a.y.max(b.y) + tol - zlo) * inv).floor().max(0.0) as usize;
            for bin in bins.iter_mut().take(hi.min(n - 1) + 1).skip(lo.min(n - 1)) {
                bin.push(i as u32);
            }
        }
        ProfileIndex {
            segs,
            bins,
            zlo,
            inv,
            tol,
        }
    }

    fn near(&self, p: DVec2) -> bool {
        let k = (p.y - self.zlo) * self.inv;
        if !(k >= 0.0 && k < self.bins.len() as f64) {
            return false;
        }
        let t2 = self.tol * self.tol;
        self.bins[k as usize].iter().any(|&i| {
            let (a, b) = self.segs[i as usize];
            let ab = b - a;
            let l2 = ab.length_squared();
            let f = if l2 > 0.0 {
                ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (a + ab * f - p).length_squared() <= t2
        })
    }
}

/// How a face is developed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Class {
    Out,
    Whole(u16),
    Cut,
}

/// A point of a clipped polygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum PointKey {
    Vertex(u32),
    /// On mesh edge (lo, hi), cut by plane.
    Edge(u32, u32, u16),
    /// Inside a face: on the cut line of plane `.1`, cut by plane `.2`.
    Inner(u32, u16, u16),
}

/// The side marker of a developed face that is its whole source face.
const WHOLE: u8 = u8::MAX;

/// The plane id of the seam (z-planes are their boundary index).
const SEAM_PLANE: u16 = u16::MAX;

#[derive(Debug, Clone, Copy)]
struct PolyPoint {
    key: PointKey,
    p: DVec3,
    on_seam: bool,
    /// Label of the edge from this point to the next: a mesh edge or a plane.
    edge: EdgeLabel,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum EdgeLabel {
    Mesh(u32, u32),
    Plane(u16),
}

/// A developed vertex to be computed.
#[derive(Debug, Clone, Copy)]
struct DevVertex {
    p: DVec3,
    piece: u16,
    /// 0: from the point's angle; 1: θ0; 2: θ0 + 2π.
    seam: u8,
}

struct Geometry<'a> {
    pos: &'a [DVec3],
    planes: &'a [f64],
    ns: DVec3,
}

impl Geometry<'_> {
    fn value(&self, plane: u16, p: DVec3) -> f64 {
        if plane == SEAM_PLANE {
            p.dot(self.ns)
        } else {
            p.z - self.planes[plane as usize]
        }
    }

    fn seam_value(&self, p: DVec3) -> f64 {
        let s = p.dot(self.ns);
        if s.abs() <= SEAM_EPS * p.truncate().length() {
            0.0
        } else {
            s
        }
    }

    /// Sutherland–Hodgman: the part of `poly` where `sign · value ≥ 0`.
    fn clip(&self, face: u32, poly: &[PolyPoint], plane: u16, sign: f64) -> Vec<PolyPoint> {
        let n = poly.len();
        let val = |q: &PolyPoint| {
            let v = if plane == SEAM_PLANE {
                if q.on_seam { 0.0 } else { self.seam_value(q.p) }
            } else {
                self.value(plane, q.p)
            };
            sign * v
        };
        let mut out = Vec::with_capacity(n + 2);
        for i in 0..n {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let (fa, fb) = (val(&a), val(&b));
            if fa >= 0.0 {
                let mut a = a;
                if fa == 0.0 && fb < 0.0 {
                    // the polygon leaves along the cut line from here
                    a.edge = EdgeLabel::Plane(plane);
                }
                out.push(a);
            }
            if (fa > 0.0 && fb < 0.0) || (fa < 0.0 && fb > 0.0) {
                let (key, p) = match a.edge {
                    EdgeLabel::Mesh(u, v) => {
                        let (lo, hi) = (u.min(v), u.max(v));
                        let (pl, ph) = (self.pos[lo as usize], self.pos[hi as usize]);
                        let (gl, gh) = (self.value(plane, pl), self.value(plane, ph));
                        let t = gl / (gl - gh);
                        (PointKey::Edge(lo, hi, plane), pl + (ph - pl) * t)
                    }
                    EdgeLabel::Plane(q) => {
                        let (ga, gb) = (self.value(plane, a.p), self.value(plane, b.p));
                        let t = ga / (ga - gb);
                        (PointKey::Inner(face, q, plane), a.p + (b.p - a.p) * t)
                    }
                };
                let on_seam = plane == SEAM_PLANE || self.seam_value(p) == 0.0;
                // the part of a→b kept after the cut point: from the cut point on (a kept)
                // or up to it (b kept)
                if fa >= 0.0 {
                    // a kept: a→x keeps a's label (already pushed), x→next is the cut line
                    out.push(PolyPoint {
                        key,
                        p,
                        on_seam,
                        edge: EdgeLabel::Plane(plane),
                    });
                } else {
                    out.push(PolyPoint {
                        key,
                        p,
                        on_seam,
                        edge: a.edge,
                    });
                }
            }
        }
        out
    }
}

fn tri_area(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    0.5 * (b - a).cross(c - a).length()
}

/// Singular values (σ1 ≥ σ2) of the affine map from the 3D triangle to the 2D one.
fn singular_values(p: [DVec3; 3], q: [DVec2; 3]) -> Option<(f64, f64)> {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let l1 = e1.length();
    let n = e1.cross(e2);
    let nl = n.length();
    if !(l1 > 0.0 && nl > 0.0 && nl.is_finite()) {
        return None;
    }
    let u = e1 / l1;
    let w = (n / nl).cross(u);
    // 3D edges in the face's frame: (l1, 0) and (e2·u, e2·w)
    let (a00, a01, a11) = (l1, e2.dot(u), e2.dot(w));
    let (f1, f2) = (q[1] - q[0], q[2] - q[0]);
    // J = F · A⁻¹ with A = [[a00, a01], [0, a11]]
    let inv00 = 1.0 / a00;
    let inv01 = -a01 / (a00 * a11);
    let inv11 = 1.0 / a11;
    let j00 = f1.x * inv00;
    let j01 = f1.x * inv01 + f2.x * inv11;
    let j10 = f1.y * inv00;
    let j11 = f1.y * inv01 + f2.y * inv11;
    let h1 = (j00 + j11).hypot(j10 - j01);
    let h2 = (j00 - j11).hypot(j10 + j01);
    let s1 = 0.5 * (h1 + h2);
    let s2 = 0.5 * (h1 - h2).abs();
    s1.is_finite().then_some((s1, s2))
}

/// Develop the exterior wall of `mesh` over a band (see the module documentation).
pub fn unroll(
    mesh: &Mesh,
    filled: &[bool],
    outer: &[[f64; 2]],
    params: &UnrollParams,
) -> Result<Developed, UnrollError> {
    // ---- parameters
    if !params.seam_deg.is_finite() {
        return Err(bad(
            "seam_deg",
            params.seam_deg,
            "must be a finite angle in degrees",
        ));
    }
    if !(params.max_angle_distortion >= 1.0 && params.max_angle_distortion.is_finite()) {
        return Err(bad(
            "max_angle_distortion",
            params.max_angle_distortion,
            "must be a ratio σ1/σ2 ≥ 1",
        ));
    }
    if !(params.min_band_mm > 0.0 && params.min_band_mm.is_finite()) {
        return Err(bad(
            "min_band_mm",
            params.min_band_mm,
            "must be a positive height in mm",
        ));
    }
    if !(params.surface_tolerance_mm > 0.0 && params.surface_tolerance_mm.is_finite()) {
        return Err(bad(
            "surface_tolerance_mm",
            params.surface_tolerance_mm,
            "must be a positive distance in mm",
        ));
    }
    if let Some(r) = params.radius_mm
        && !(r > 0.0 && r.is_finite())
    {
        return Err(bad("radius_mm", r, "must be a positive radius in mm"));
    }
    if !filled.is_empty() && filled.len() != mesh.triangles.len() {
        return Err(UnrollError::SizeMismatch {
            what: "filled flags (one per face)",
            expected: mesh.triangles.len(),
            got: filled.len(),
        });
    }
    let nv = mesh.positions.len();
    if let Some((triangle, t)) = mesh
        .triangles
        .par_iter()
        .enumerate()
        .find_first(|(_, t)| t.iter().any(|&i| i as usize >= nv))
    {
        return Err(UnrollError::IndexOutOfRange {
            triangle,
            index: t.iter().copied().find(|&i| i as usize >= nv).unwrap_or(0),
            vertices: nv,
        });
    }

    // ---- profile and band
    let pts = clean_profile(outer)?;
    let wall = &pts[wall_start(&pts)..];
    let wz0 = wall[0].y;
    let wz1 = wall.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    let (z0, z1) = match params.band_mm {
        Some([a, b]) => {
            if !(a.is_finite() && b.is_finite()) {
                return Err(bad(
                    "band_mm",
                    if a.is_finite() { b } else { a },
                    "must be finite heights in mm",
                ));
            }
            if a >= b {
                return Err(bad(
                    "band_mm",
                    b - a,
                    "the band's top must lie above its bottom (z0 < z1)",
                ));
            }
            (a, b)
        }
        None => (wz0, wz1),
    };
    let prof = clip_profile(wall, z0, z1);
    let (pz0, pz1) = prof
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    if prof.len() < 2 || pz1 <= pz0 {
        return Err(UnrollError::BandOutsideProfile {
            z0,
            z1,
            profile_z0: wz0,
            profile_z1: wz1,
        });
    }
    // the band where the profile is
    let (z0, z1) = (z0.max(pz0), z1.min(pz1));

    // ---- surfaces and pieces
    let surf = surfaces(&prof, z0, z1, params)?;
    let (pieces, reference_length_mm) = place(&surf, z0, z1, params.seam_deg);
    let maps: Vec<Map> = pieces.iter().map(Map::of).collect();
    let planes: Vec<f64> = std::iter::once(z0)
        .chain(pieces.iter().map(|p| p.z1_mm))
        .collect();
    let np = pieces.len();
    let theta0 = params.seam_deg.to_radians();
    let es = DVec3::new(theta0.cos(), theta0.sin(), 0.0);
    let ns = DVec3::new(-theta0.sin(), theta0.cos(), 0.0);
    let geo = Geometry {
        pos: &mesh.positions,
        planes: &planes,
        ns,
    };
    let index = ProfileIndex::new(&prof, params.surface_tolerance_mm);
    let piece_of = |z: f64| -> usize { planes[1..np].partition_point(|&b| b < z) };

    // ---- classify faces
    let pos = &mesh.positions;
    let classes: Vec<Class> = mesh
        .triangles
        .par_iter()
        .with_min_len(1024)
        .map(|t| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                return Class::Out;
            }
            let zlo = a.z.min(b.z).min(c.z);
            let zhi = a.z.max(b.z).max(c.z);
            if zhi <= z0 || zlo >= z1 {
                return Class::Out;
            }
            let g = (a + b + c) / 3.0;
            let rg = g.truncate().length();
            let n = (b - a).cross(c - a);
            let nl = n.length();
            if !(rg > 0.0 && nl > 0.0) {
                return Class::Out;
            }
            let rhat = DVec3::new(g.x / rg, g.y / rg, 0.0);
            if n.dot(rhat) <= 0.0 || !index.near(DVec2::new(rg, g.z)) {
                return Class::Out;
            }
            let ph = piece_of(zhi);
            let z_cut = zlo < planes[ph] || zhi > planes[ph + 1];
            let s = [a, b, c].map(|p| geo.seam_value(p));
            let seam =
                g.dot(es) > 0.0 && s.iter().any(|&v| v <= 0.0) && s.iter().any(|&v| v >= 0.0);
            if z_cut || seam {
                Class::Cut
            } else {
                Class::Whole(ph as u16)
            }
        })
        .collect();

    // ---- assemble (sequential, in face order)
    let mut verts: Vec<DevVertex> = Vec::new();
    let mut slot: Vec<(u16, u32)> = vec![(u16::MAX, u32::MAX); nv];
    let mut extra: HashMap<(PointKey, u16, u8), u32> = HashMap::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    // per developed face: the source face and the unwrap side of its Jacobian
    let mut src: Vec<(u32, u16, u8)> = Vec::new();
    let mut dev_index =
        |key: PointKey, p: DVec3, piece: u16, seam: u8, verts: &mut Vec<DevVertex>| -> u32 {
            if let (PointKey::Vertex(v), 0) = (key, seam) {
                let s = &mut slot[v as usize];
                if s.0 == piece {
                    return s.1;
                }
                if s.0 == u16::MAX {
                    verts.push(DevVertex { p, piece, seam });
                    *s = (piece, (verts.len() - 1) as u32);
                    return s.1;
                }
            }
            *extra.entry((key, piece, seam)).or_insert_with(|| {
                verts.push(DevVertex { p, piece, seam });
                (verts.len() - 1) as u32
            })
        };
    for (f, (t, class)) in mesh.triangles.iter().zip(&classes).enumerate() {
        match *class {
            Class::Out => {}
            Class::Whole(pc) => {
                let idx =
                    t.map(|v| dev_index(PointKey::Vertex(v), pos[v as usize], pc, 0, &mut verts));
                tris.push(idx);
                src.push((f as u32, pc, WHOLE));
            }
            Class::Cut => {
                let f32i = f as u32;
                let tri: Vec<PolyPoint> = (0..3)
                    .map(|k| {
                        let v = t[k];
                        let p = pos[v as usize];
                        PolyPoint {
                            key: PointKey::Vertex(v),
                            p,
                            on_seam: geo.seam_value(p) == 0.0 && p.dot(es) > 0.0,
                            edge: EdgeLabel::Mesh(v, t[(k + 1) % 3]),
                        }
                    })
                    .collect();
                let zlo = tri.iter().map(|q| q.p.z).fold(f64::INFINITY, f64::min);
                let zhi = tri.iter().map(|q| q.p.z).fold(f64::NEG_INFINITY, f64::max);
                let g = (tri[0].p + tri[1].p + tri[2].p) / 3.0;
                let near_seam = g.dot(es) > 0.0;
                for pc in piece_of(zlo.max(z0))..=piece_of(zhi.min(z1)).min(np - 1) {
                    let mut poly = tri.clone();
                    if zlo < planes[pc] {
                        poly = geo.clip(f32i, &poly, pc as u16, 1.0);
                    }
                    if poly.len() >= 3 && zhi > planes[pc + 1] {
                        poly = geo.clip(f32i, &poly, (pc + 1) as u16, -1.0);
                    }
                    if poly.len() < 3 {
                        continue;
                    }
                    let sides: Vec<(Vec<PolyPoint>, u8)> = if near_seam {
                        vec![
                            (geo.clip(f32i, &poly, SEAM_PLANE, 1.0), 1),
                            (geo.clip(f32i, &poly, SEAM_PLANE, -1.0), 2),
                        ]
                    } else {
                        vec![(poly, 0)]
                    };
                    for (poly, side) in sides {
                        if poly.len() < 3 {
                            continue;
                        }
                        let idx: Vec<u32> = poly
                            .iter()
                            .map(|q| {
                                let seam = if q.on_seam { side } else { 0 };
                                dev_index(q.key, q.p, pc as u16, seam, &mut verts)
                            })
                            .collect();
                        for k in 1..idx.len() - 1 {
                            tris.push([idx[0], idx[k], idx[k + 1]]);
                            src.push((f32i, pc as u16, side));
                        }
                    }
                }
            }
        }
    }
    if tris.is_empty() {
        return Err(UnrollError::NoFaces {
            z0,
            z1,
            tolerance: params.surface_tolerance_mm,
        });
    }

    // ---- developed positions
    let develop = |p: DVec3, piece: u16, seam: u8| -> DVec3 {
        let theta = match seam {
            1 => theta0,
            2 => theta0 + TAU,
            _ => unwrap_theta(p, theta0),
        };
        let q = maps[piece as usize].develop(p.truncate().length(), p.z, theta);
        DVec3::new(q.x, -q.z, q.y)
    };
    let positions: Vec<DVec3> = verts
        .par_iter()
        .with_min_len(4096)
        .map(|v| develop(v.p, v.piece, v.seam))
        .collect();

    // ---- distortion per developed face
    let per_face: Vec<(f64, f64, f64, f64, bool)> = tris
        .par_iter()
        .zip(src.par_iter())
        .with_min_len(1024)
        .map(|(t, &(f, pc, side))| {
            let st = mesh.triangles[f as usize];
            let p3 = st.map(|v| pos[v as usize]);
            let m = &maps[pc as usize];
            // the source face mapped whole, unwrapped to the side of this part
            let q: [DVec2; 3] = if side == WHOLE {
                t.map(|i| {
                    let d = positions[i as usize];
                    DVec2::new(d.x, d.z)
                })
            } else {
                let mut th = p3.map(|p| unwrap_theta(p, theta0));
                match side {
                    1 => th.iter_mut().for_each(|a| {
                        if *a > theta0 + PI {
                            *a -= TAU;
                        }
                    }),
                    2 => th.iter_mut().for_each(|a| {
                        if *a < theta0 + PI {
                            *a += TAU;
                        }
                    }),
                    _ => {}
                }
                std::array::from_fn(|k| {
                    let d = m.develop(p3[k].truncate().length(), p3[k].z, th[k]);
                    DVec2::new(d.x, d.y)
                })
            };
            let area = {
                let [a, b, c] = t.map(|i| verts[i as usize].p);
                tri_area(a, b, c)
            };
            let g = (p3[0] + p3[1] + p3[2]) / 3.0;
            let n = (p3[1] - p3[0]).cross(p3[2] - p3[0]).normalize_or_zero();
            let surface = n.dot(m.normal_at(g)) >= 0.5;
            match singular_values(p3, q) {
                Some((s1, s2)) => {
                    let ang = if s2 > 0.0 { s1 / s2 } else { f64::INFINITY };
                    let iso = (s1 - 1.0).abs().max(if s2 > 0.0 {
                        (1.0 / s2 - 1.0).abs()
                    } else {
                        f64::INFINITY
                    });
                    (s1 * s2 - 1.0, ang, area, iso, surface && ang.is_finite())
                }
                None => (f64::NAN, f64::NAN, area, f64::NAN, false),
            }
        })
        .collect();
    // fixed-order reduction over chunks: the same for any number of threads
    let stats: Vec<[f64; 7]> = per_face
        .par_chunks(8192)
        .map(|chunk| {
            let mut s = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
            for &(ar, an, area, iso, ok) in chunk {
                if !ok {
                    continue;
                }
                s[0] += area;
                s[1] += area * ar;
                s[2] = s[2].max(ar.abs());
                s[3] += area * an;
                s[4] = s[4].max(an);
                s[5] = s[5].max(iso);
                s[6] += 1.0;
            }
            s
        })
        .collect();
    let mut tot = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    for s in &stats {
        tot[0] += s[0];
        tot[1] += s[1];
        tot[2] = tot[2].max(s[2]);
        tot[3] += s[3];
        tot[4] = tot[4].max(s[4]);
        tot[5] = tot[5].max(s[5]);
        tot[6] += s[6];
    }
    let w = if tot[0] > 0.0 { 1.0 / tot[0] } else { 0.0 };
    let distortion = Distortion {
        area_mean: tot[1] * w,
        area_max: tot[2],
        angle_mean: if tot[0] > 0.0 { tot[3] * w } else { 1.0 },
        angle_max: tot[4],
        isometric_max: tot[5],
        triangles: tot[6] as usize,
    };
    let face_area_distortion = per_face.iter().map(|x| x.0 as f32).collect();
    let face_angle_distortion = per_face.iter().map(|x| x.1 as f32).collect();

    let extent_mm = positions.iter().fold(
        [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ],
        |e, p| [e[0].min(p.x), e[1].max(p.x), e[2].min(p.z), e[3].max(p.z)],
    );
    let dev_filled = if filled.is_empty() {
        Vec::new()
    } else {
        src.iter().map(|s| filled[s.0 as usize]).collect()
    };
    Ok(Developed {
        mesh: Mesh {
            positions,
            triangles: tris,
            ..Mesh::default()
        },
        filled: dev_filled,
        pieces,
        distortion,
        face_area_distortion,
        face_angle_distortion,
        extent_mm,
        reference_length_mm,
        source_mm: verts.iter().map(|v| v.p).collect(),
        vertex_piece: verts.iter().map(|v| v.piece).collect(),
        params: params.clone(),
    })
}

/// Draw a development with the normal renderer from the front (`params.view` is forced to
/// `View::Front`; the style and everything else as given). The silhouette lies inside the
/// object, so the drawn extent is the development's true extent.
pub fn render_developed(
    dev: &Developed,
    params: &RenderParams,
    cache: &mut RenderCache,
) -> Result<Figure, RenderError> {
    let scene = Scene {
        mesh: dev.mesh.clone(),
        filled: dev.filled.clone(),
        frame: ObjectFrame::Scan { up: UpAxis::Z },
    };
    let mut p = params.clone();
    p.view = View::Front;
    render_cached(&scene, &p, cache)
}

/// The angle distortion at which [`distortion_map`] is black.
pub const DISTORTION_MAP_BLACK: f64 = 1.10;

/// A map of the angle distortion over a figure of the development: per pixel the angle
/// distortion σ1/σ2 of the face seen there, as a grey ramp linear from white (1.00) to black
/// ([`DISTORTION_MAP_BLACK`] = 1.10 and above; 1.05 mid grey); faces with no defined value
/// are black, pixels showing no face background (NaN). The faces are found again by
/// rasterizing `dev.mesh` with the figure's camera.
pub fn distortion_map(dev: &Developed, fig: &Figure) -> ToneImage {
    let cam = &fig.camera;
    let screen: Vec<DVec3> = dev
        .mesh
        .positions
        .par_iter()
        .with_min_len(4096)
        .map(|&p| cam.project(p))
        .collect();
    let gbuf = raster::rasterize(&screen, &dev.mesh.triangles, cam.width, cam.height);
    let span = (DISTORTION_MAP_BLACK - 1.0) as f32;
    let tone = gbuf
        .tri
        .par_iter()
        .map(|&t| {
            if t == NO_TRIANGLE {
                return f32::NAN;
            }
            match dev.face_angle_distortion.get(t as usize) {
                Some(&a) if !a.is_nan() => (1.0 - (a - 1.0) / span).clamp(0.0, 1.0),
                _ => 0.0,
            }
        })
        .collect();
    ToneImage {
        width: cam.width,
        height: cam.height,
        tone,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::Scale;
    use crate::render::shade::ShadeStyle;
    use crate::synth::{cone_frustum, cylinder, revolve};

    fn params(kind: UnrollKind) -> UnrollParams {
        UnrollParams {
            kind,
            ..UnrollParams::default()
        }
    }

    fn area3(m: &Mesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                tri_area(a, b, c)
            })
            .sum()
    }

    /// Area of the developed triangles in the (X, Y) plane (signed: all must be positive).
    fn dev_area_xy(m: &Mesh) -> (f64, usize) {
        let mut flipped = 0;
        let a = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] =
                    t.map(|i| DVec2::new(m.positions[i as usize].x, m.positions[i as usize].z));
                let s = 0.5 * (b - a).perp_dot(c - a);
                if s < 0.0 {
                    flipped += 1;
                }
                s
            })
            .sum();
        (a, flipped)
    }

    fn revolved(prof: &[DVec2], n_around: usize) -> Mesh {
        revolve(prof, &vec![n_around; prof.len()], false, &|_, _| false).mesh
    }

    #[test]
    fn kinds_parse() {
        for k in [UnrollKind::Cylinder, UnrollKind::Cone, UnrollKind::Auto] {
            assert_eq!(UnrollKind::parse(k.name()), Some(k));
        }
        assert_eq!(UnrollKind::parse(" Cone "), Some(UnrollKind::Cone));
        assert_eq!(UnrollKind::parse("sphere"), None);
        let p = UnrollParams::default();
        let back: UnrollParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }

    /// An exact cylinder (R = 40, H = 30, 2048 segments, vertices on the surface): a
    /// rectangle of exactly 2πR × H. Every face's circumferential chord c = 2R sin(π/n) is
    /// developed to the arc R·2π/n, so σ1 = (π/n)/sin(π/n) = 1 + 3.9e-7, σ2 = 1 exactly.
    #[test]
    fn cylinder_is_a_rectangle() {
        let (r, h, n) = (40.0, 30.0, 2048u32);
        let m = cylinder(r, h, n, 6, false);
        let outer = [[r, 0.0], [r, h]];
        let dev = unroll(&m, &[], &outer, &params(UnrollKind::Cylinder)).unwrap();
        assert_eq!(dev.pieces.len(), 1);
        assert_eq!(dev.pieces[0].kind, UnrollKind::Cylinder);
        let [x0, x1, y0, y1] = dev.extent_mm;
        assert!(x0.abs() < 1e-9 && (x1 - TAU * r).abs() < 1e-9, "{x0} {x1}");
        assert!(y0.abs() < 1e-12 && (y1 - h).abs() < 1e-12);
        assert!((dev.reference_length_mm - TAU * r).abs() < 1e-9);
        let chord = (PI / n as f64) / (PI / n as f64).sin();
        let d = dev.distortion;
        assert!(chord - 1.0 < 1e-6);
        assert!((d.angle_max - chord).abs() < 1e-9, "{d:?}");
        assert!((d.area_max - (chord - 1.0)).abs() < 1e-9, "{d:?}");
        assert!(d.angle_max - 1.0 < 1e-6 && d.isometric_max < 1e-6);
        assert_eq!(d.triangles, dev.mesh.triangles.len());
        let (a, flipped) = dev_area_xy(&dev.mesh);
        assert_eq!(flipped, 0);
        assert!((a - TAU * r * h).abs() / a < 1e-12, "{a}");
        assert!((area3(&m) * chord - a).abs() / a < 1e-9);
        // the default seam (90°) runs through a column of vertices: they are doubled
        assert_eq!(dev.mesh.positions.len(), m.positions.len() + 7);
    }

    /// The seam off the vertices: crossing triangles are split in three, none spans the
    /// seam, and the area is kept.
    #[test]
    fn seam_splits_crossing_faces() {
        let (r, h, n) = (40.0, 30.0, 2048u32);
        let m = cylinder(r, h, n, 6, false);
        let outer = [[r, 0.0], [r, h]];
        let step = 360.0 / n as f64;
        let p = UnrollParams {
            seam_deg: 90.0 + 0.37 * step,
            ..params(UnrollKind::Cylinder)
        };
        let dev = unroll(&m, &[], &outer, &p).unwrap();
        // one quad column (2 triangles per row, 6 rows) is cut: 12 triangles become 36
        assert_eq!(dev.mesh.triangles.len(), m.triangles.len() + 24);
        let edge = TAU * r / n as f64;
        let mut widest: f64 = 0.0;
        for t in &dev.mesh.triangles {
            let xs = t.map(|i| dev.mesh.positions[i as usize].x);
            let w = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - xs.iter().cloned().fold(f64::INFINITY, f64::min);
            widest = widest.max(w);
        }
        // the widest developed triangle is one column of the grid: R·2π/n
        assert!(widest <= edge * (1.0 + 1e-9), "{widest} vs edge {edge}");
        let [x0, x1, _, _] = dev.extent_mm;
        assert!(x0.abs() < 1e-9 && (x1 - TAU * r).abs() < 1e-9);
        let (a, flipped) = dev_area_xy(&dev.mesh);
        assert_eq!(flipped, 0);
        assert!((a - TAU * r * h).abs() / a < 1e-12, "{a}");
        let chord = (PI / n as f64) / (PI / n as f64).sin();
        assert!((area3(&m) * chord - a).abs() / a < 1e-9);
        // the split faces report their source face's distortion
        assert!((dev.distortion.angle_max - chord).abs() < 1e-9);
    }

    fn frustum_dev(n: u32) -> (Mesh, Developed, f64) {
        let (r0, r1, h) = (30.0, 45.0, 40.0);
        let m = cone_frustum(r0, r1, h, n, 8, false);
        let outer = [[r0, 0.0], [r1, h]];
        let dev = unroll(&m, &[], &outer, &params(UnrollKind::Cone)).unwrap();
        let sa = ((r1 - r0) / h).atan().sin();
        (m, dev, sa)
    }

    /// An exact cone frustum develops to an annular sector of angle 2π sin α about the
    /// developed apex, with the slant radii r/sin α of its rims.
    #[test]
    fn cone_is_an_annular_sector() {
        let (r0, r1) = (30.0, 45.0);
        let (m, dev, sa) = frustum_dev(2048);
        let pc = &dev.pieces[0];
        assert_eq!(pc.kind, UnrollKind::Cone);
        assert!((pc.apex_z_mm.unwrap() + r0 / (15.0 / 40.0)).abs() < 1e-9);
        assert!((pc.half_angle_deg.to_radians().sin() - sa).abs() < 1e-12);
        let apex = DVec2::new(pc.x_centre_mm, pc.y_origin_mm);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (q, s) in dev.mesh.positions.iter().zip(&dev.source_mm) {
            let v = DVec2::new(q.x, q.z) - apex;
            let expect = if s.z < 1e-9 {
                r0 / sa
            } else if s.z > 40.0 - 1e-9 {
                r1 / sa
            } else {
                continue;
            };
            assert!(
                (v.length() - expect).abs() < 1e-9 * expect,
                "{} vs {expect}",
                v.length()
            );
            let ang = v.x.atan2(v.y);
            lo = lo.min(ang);
            hi = hi.max(ang);
        }
        let angle = hi - lo;
        assert!(
            (angle - TAU * sa).abs() < 1e-9 * TAU * sa,
            "{angle} vs {}",
            TAU * sa
        );
        let d = dev.distortion;
        assert!(
            d.angle_max - 1.0 < 1e-6 && d.area_max < 1e-6 && d.isometric_max < 1e-6,
            "{d:?}"
        );
        let (a, flipped) = dev_area_xy(&dev.mesh);
        assert_eq!(flipped, 0);
        // the developed rims are polygons inscribed in the arcs: n sectors of angle 2π sin α / n
        let dphi = TAU * sa / 2048.0;
        let exact = 0.5 * 2048.0 * ((r1 / sa).powi(2) - (r0 / sa).powi(2)) * dphi.sin();
        assert!((a - exact).abs() / exact < 1e-9, "{a} vs {exact}");
        assert!((area3(&m) - a).abs() / a < 1e-6);
    }

    /// Rolling the development back onto the cone gives the vessel's points.
    #[test]
    fn rolling_back_reproduces_the_points() {
        let (r0, r1, h) = (30.0, 45.0, 40.0);
        let mut m = cone_frustum(r0, r1, h, 256, 16, false);
        // relief: a deterministic bump field
        for (i, p) in m.positions.iter_mut().enumerate() {
            let f = 1.0 + 0.02 * ((i as f64) * 0.7).sin();
            p.x *= f;
            p.y *= f;
        }
        let outer = [[r0, 0.0], [r1, h]];
        for kind in [UnrollKind::Cone, UnrollKind::Cylinder] {
            let dev = unroll(&m, &[], &outer, &params(kind)).unwrap();
            let mut worst: f64 = 0.0;
            for (k, q) in dev.mesh.positions.iter().enumerate() {
                let pc = &dev.pieces[dev.vertex_piece[k] as usize];
                let back = pc.roll(*q);
                let s = dev.source_mm[k];
                worst = worst.max((back - s).length() / s.length());
            }
            assert!(worst < 1e-9, "{kind:?}: {worst}");
            assert!(dev.mesh.positions.len() >= m.positions.len());
        }
    }

    fn sphere_profile() -> Vec<DVec2> {
        // a globular body: a sphere of radius 60 about z = 50, from z = 10 to z = 95
        (0..=400)
            .map(|i| {
                let z = 10.0 + 85.0 * i as f64 / 400.0;
                DVec2::new((60.0f64 * 60.0 - (z - 50.0) * (z - 50.0)).sqrt(), z)
            })
            .collect()
    }

    fn s_profile() -> Vec<DVec2> {
        (0..=400)
            .map(|i| {
                let z = 100.0 * i as f64 / 400.0;
                DVec2::new(50.0 + 8.0 * (z * TAU / 100.0).sin(), z)
            })
            .collect()
    }

    /// Auto: curved profiles give several chord cones within the tolerance; a cylinder a
    /// single cylinder. The margin 1e-3 covers the mesh's chord factor (≈ 1e-6 at 1024
    /// segments) and the linear interpolation of a face between the sampled profile points.
    #[test]
    fn auto_splits_curved_profiles() {
        for prof in [sphere_profile(), s_profile()] {
            let m = revolved(&prof, 1024);
            let outer: Vec<[f64; 2]> = prof.iter().map(|p| [p.x, p.y]).collect();
            let dev = unroll(&m, &[], &outer, &UnrollParams::default()).unwrap();
            assert!(dev.pieces.len() >= 3, "{}", dev.pieces.len());
            // the whole wall: these profiles have no bottom to leave out
            assert_eq!(dev.pieces[0].z0_mm, prof[0].y);
            assert_eq!(dev.pieces[dev.pieces.len() - 1].z1_mm, prof[400].y);
            let d = dev.distortion;
            eprintln!(
                "auto: {} pieces, angle max {:.5} mean {:.5}",
                dev.pieces.len(),
                d.angle_max,
                d.angle_mean
            );
            assert!(d.angle_max <= 1.02 + 1e-3, "{d:?}");
            assert!(d.triangles > m.triangles.len() * 9 / 10);
            for w in dev.pieces.windows(2) {
                assert!((w[0].z1_mm - w[1].z0_mm).abs() < 1e-12);
                assert!(w[1].z1_mm - w[1].z0_mm >= 5.0 - 1e-9);
            }
            // one cone alone is far worse
            let one = unroll(&m, &[], &outer, &params(UnrollKind::Cone)).unwrap();
            assert!(one.distortion.angle_max > 1.05, "{:?}", one.distortion);
            // no flipped triangles, and the pieces meet on the centre line
            let (_, flipped) = dev_area_xy(&dev.mesh);
            assert_eq!(flipped, 0);
            for w in dev.pieces.windows(2) {
                let z = w[0].z1_mm;
                let r = prof
                    .iter()
                    .find(|p| (p.y - z).abs() < 1e-9)
                    .map_or(0.0, |p| p.x);
                let p = DVec3::new(0.0, -r, z); // θ = −90°: the centre meridian
                let (a, b) = (w[0].develop(p, None), w[1].develop(p, None));
                assert!((a - b).length() < 1e-9, "{a} {b}");
            }
        }
        let m = cylinder(40.0, 30.0, 256, 4, false);
        let dev = unroll(
            &m,
            &[],
            &[[40.0, 0.0], [40.0, 30.0]],
            &UnrollParams::default(),
        )
        .unwrap();
        assert_eq!(dev.pieces.len(), 1);
        assert_eq!(dev.pieces[0].kind, UnrollKind::Cylinder);
    }

    /// Only the exterior wall is developed: a double-walled cup (outer R 40, inner R 35, a
    /// flat base) keeps the outer wall alone.
    #[test]
    fn inner_wall_and_base_are_left_out() {
        let sec = [
            DVec2::new(0.0, 35.0),
            DVec2::new(35.0, 35.0),
            DVec2::new(35.0, 5.0),
            DVec2::new(0.0, 5.0),
        ];
        let outer_sec = [
            DVec2::new(0.0, 0.0),
            DVec2::new(20.0, 0.0),
            DVec2::new(40.0, 0.0),
            DVec2::new(40.0, 35.0),
        ];
        let mut m = revolved(&outer_sec, 512);
        let inner = revolved(&sec, 512);
        let off = m.positions.len() as u32;
        m.positions.extend(&inner.positions);
        m.triangles
            .extend(inner.triangles.iter().map(|t| t.map(|i| i + off)));
        let outer: Vec<[f64; 2]> = outer_sec.iter().map(|p| [p.x, p.y]).collect();
        let dev = unroll(&m, &[], &outer, &params(UnrollKind::Cylinder)).unwrap();
        assert_eq!(dev.mesh.triangles.len(), 2 * 512);
        let [_, _, y0, y1] = dev.extent_mm;
        assert!(y0.abs() < 1e-12 && (y1 - 35.0).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_an_error() {
        let m = cylinder(40.0, 30.0, 64, 4, false);
        let outer = [[40.0, 0.0], [40.0, 30.0]];
        let p = params(UnrollKind::Cylinder);
        assert!(matches!(
            unroll(&m, &[], &[[1.0, f64::NAN]], &p),
            Err(UnrollError::NoProfile { .. })
        ));
        let band = |b| UnrollParams {
            band_mm: Some(b),
            ..p.clone()
        };
        assert!(matches!(
            unroll(&m, &[], &outer, &band([50.0, 60.0])),
            Err(UnrollError::BandOutsideProfile { .. })
        ));
        assert!(matches!(
            unroll(&m, &[], &outer, &band([10.0, 5.0])),
            Err(UnrollError::BadParameter {
                name: "band_mm",
                ..
            })
        ));
        assert!(matches!(
            unroll(&m, &[], &[[60.0, 0.0], [60.0, 30.0]], &p),
            Err(UnrollError::NoFaces { .. })
        ));
        assert!(matches!(
            unroll(&m, &[true], &outer, &p),
            Err(UnrollError::SizeMismatch { .. })
        ));
        let cone = UnrollParams {
            cone: Some(ConeSpec {
                apex_z_mm: 10.0,
                half_angle_deg: 20.0,
            }),
            ..params(UnrollKind::Cone)
        };
        let e = unroll(&m, &[], &outer, &cone).unwrap_err();
        assert!(matches!(e, UnrollError::ConeDegenerate(_)), "{e}");
        let wide = UnrollParams {
            cone: Some(ConeSpec {
                apex_z_mm: 10.0,
                half_angle_deg: 95.0,
            }),
            ..params(UnrollKind::Cone)
        };
        assert!(unroll(&m, &[], &outer, &wide).is_err());
        let tol = UnrollParams {
            max_angle_distortion: 0.9,
            ..UnrollParams::default()
        };
        assert!(matches!(
            unroll(&m, &[], &outer, &tol),
            Err(UnrollError::BadParameter {
                name: "max_angle_distortion",
                ..
            })
        ));
        let mut broken = m.clone();
        broken.triangles.push([0, 1, 9999]);
        assert!(matches!(
            unroll(&broken, &[], &outer, &p),
            Err(UnrollError::IndexOutOfRange { .. })
        ));
    }

    /// A grid mesh of a surface of revolution with a groove of depth `depth` (a cosine
    /// across z over `width` about `zc`) over θ ∈ [−π, 0], ending in sharp walls; columns
    /// refined near the ends. `at(θ, z, d)` is the point at depth d below the surface.
    fn grooved(
        at: &dyn Fn(f64, f64, f64) -> DVec3,
        radius: f64,
        height: f64,
        zc: f64,
        width: f64,
        depth: f64,
    ) -> Mesh {
        let n = 1024;
        let mut th: Vec<f64> = (0..n).map(|j| -PI + TAU * j as f64 / n as f64).collect();
        for e in [-PI, 0.0, PI] {
            for k in 1..=60 {
                let d = 0.01 * k as f64 / radius;
                th.push(e + d);
                th.push(e - d);
            }
        }
        th.retain(|t| *t >= -PI && *t < PI);
        th.sort_by(|a, b| a.total_cmp(b));
        th.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        // columns: (θ, inside, twin)
        let mut cols: Vec<(f64, bool)> = Vec::new();
        for &t in &th {
            if t.abs() < 1e-12 {
                cols.push((0.0, true));
                cols.push((0.0, false));
            } else if (t + PI).abs() < 1e-12 {
                cols.push((-PI, false));
                cols.push((-PI, true));
            } else {
                cols.push((t, t < 0.0));
            }
        }
        let mut zs: Vec<f64> = Vec::new();
        let mut z = 0.0;
        while z < height - 1e-9 {
            zs.push(z);
            z += if (z - zc).abs() < 0.5 * width + 0.5 {
                0.1
            } else {
                1.0
            };
        }
        zs.push(height);
        let g = |z: f64| {
            let u = (z - zc) / width;
            if u.abs() < 0.5 {
                0.5 * (1.0 + (TAU * u).cos())
            } else {
                0.0
            }
        };
        let mut pos = Vec::new();
        let mut idx = vec![vec![0u32; zs.len()]; cols.len()];
        for (c, &(t, inside)) in cols.iter().enumerate() {
            for (i, &z) in zs.iter().enumerate() {
                let d = if inside { depth * g(z) } else { 0.0 };
                // a wall column shares its vertices with its twin where there is no groove
                let twin = if c > 0 && cols[c - 1].0 == t {
                    Some(c - 1)
                } else {
                    None
                };
                if let (Some(tw), true) = (twin, d == 0.0 && (depth * g(z) == 0.0)) {
                    idx[c][i] = idx[tw][i];
                    continue;
                }
                idx[c][i] = pos.len() as u32;
                pos.push(at(t, z, d));
            }
        }
        let mut tris = Vec::new();
        for c in 0..cols.len() {
            let c1 = (c + 1) % cols.len();
            for i in 0..zs.len() - 1 {
                let (a, b, cc, d) = (idx[c][i], idx[c1][i], idx[c1][i + 1], idx[c][i + 1]);
                for t in [[a, b, d], [b, cc, d]] {
                    if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                        tris.push(t);
                    }
                }
            }
        }
        Mesh {
            positions: pos,
            triangles: tris,
            ..Mesh::default()
        }
    }

    fn groove_params(px: f64) -> RenderParams {
        let mut rp = RenderParams {
            scale: Scale::PxPerMm(px),
            normal_scale_mm: Some(0.0),
            ..RenderParams::default()
        };
        rp.lines.silhouette.interior = false;
        if let Some(ShadeStyle::Composite(c)) = &mut rp.shade {
            c.curvature.scale_mm = 0.02;
            c.curvature.min_scale_px = 0.0;
        }
        rp
    }

    /// A groove over the half circle θ ∈ [−π, 0] on a cylinder, rendered at 8 px/mm
    /// (composite): its length along X is π R0, R0 the reference circle (the plain wall's
    /// radius; the cylinder development does not depend on the depth). R0 = 125.75/π ≈
    /// 40.03 mm puts the groove's ends on pixel borders (X = π R0/2 and 3π R0/2 are whole
    /// multiples of 1/8 mm, as is the image's left edge), so every pixel centre is 1/16 mm
    /// from them and the column count measures the length without quantisation:
    /// 1006 px = 125.75 mm.
    #[test]
    fn groove_length_on_a_cylinder() {
        let r = 125.75 / PI;
        let at = |t: f64, z: f64, d: f64| DVec3::new((r - d) * t.cos(), (r - d) * t.sin(), z);
        let m = grooved(&at, r, 20.0, 10.0, 4.0, 1.0);
        let dev = unroll(
            &m,
            &[],
            &[[r, 0.0], [r, 20.0]],
            &params(UnrollKind::Cylinder),
        )
        .unwrap();
        let px = 8.0;
        let fig = render_developed(&dev, &groove_params(px), &mut RenderCache::new()).unwrap();
        let cam = fig.camera;
        let img = &fig.image;
        // the row through the groove's upper flank (z = 11)
        let row = ((cam.v0 - 11.0) * px).floor() as u32;
        let tone = |i: u32| img.tone[(row * img.width + i) as usize];
        let plain = tone(((20.0 - cam.u0) * px) as u32);
        let inside = tone(((PI * r - cam.u0) * px) as u32);
        assert!((plain - inside).abs() > 0.1, "{plain} {inside}");
        let thr = 0.5 * (plain - inside).abs();
        // away from the outline at the seam's two edges
        let inner = ((2.0 - cam.u0) * px) as u32..((TAU * r - 2.0 - cam.u0) * px) as u32;
        let cols: Vec<u32> = inner
            .filter(|&i| !tone(i).is_nan() && (tone(i) - plain).abs() > thr)
            .collect();
        let (first, last) = (cols[0], cols[cols.len() - 1]);
        let length = cols.len() as f64 / px;
        assert_eq!((last - first + 1) as usize, cols.len(), "one run");
        eprintln!(
            "cylinder groove: {} columns = {length} mm, π R0 = {} mm",
            cols.len(),
            PI * r
        );
        assert!((length - PI * r).abs() <= 0.05, "{length} vs {}", PI * r);
        assert!((first as f64 / px + cam.u0 - 0.5 * PI * r).abs() < 0.07);
    }

    /// The same groove on a cone frustum (r 30 → 45 over 40 mm, sin α = 0.351), centred on
    /// z = 20: on the development its ends are rays from the apex, the groove an arc. Along
    /// arcs of radius t about the developed apex through the groove's upper flank, the
    /// groove spans the angle π sin α, i.e. the arc length π·r(t) with r(t) = t sin α the
    /// cone's radius there (the reference for a cone is its own surface: the developed arc
    /// of a circle of the cone is as long as the circle). The end rays are slanted to the
    /// pixel grid, so averaging the angular extent over 25 arcs across the flank (1.2 mm,
    /// about 10 pixel phases) measures it below the pixel: |t·Δφ − π r(t)| ≤ 0.05 mm.
    #[test]
    fn groove_length_on_a_cone() {
        let (r0, r1, h) = (30.0, 45.0, 40.0);
        let k: f64 = (r1 - r0) / h;
        let (sa, ca) = (k.atan().sin(), k.atan().cos());
        let at = |t: f64, z: f64, d: f64| {
            let r = r0 + k * z - d * ca;
            DVec3::new(r * t.cos(), r * t.sin(), z + d * sa)
        };
        let m = grooved(&at, r0, h, 20.0, 4.0, 1.0);
        let dev = unroll(&m, &[], &[[r0, 0.0], [r1, h]], &params(UnrollKind::Cone)).unwrap();
        let pc = &dev.pieces[0];
        let px = 8.0;
        let fig = render_developed(&dev, &groove_params(px), &mut RenderCache::new()).unwrap();
        let (cam, img) = (fig.camera, &fig.image);
        let apex = DVec2::new(pc.x_centre_mm, pc.y_origin_mm);
        let za = pc.apex_z_mm.unwrap();
        let sample = |t: f64, phi: f64| {
            let q = apex + DVec2::new(phi.sin(), phi.cos()) * t;
            let i = ((q.x - cam.u0) * px).floor() as u32;
            let j = ((cam.v0 - q.y) * px).floor() as u32;
            img.tone[(j * img.width + i) as usize]
        };
        let (mut sum_len, mut sum_truth, mut n) = (0.0, 0.0, 0.0);
        for s in 0..25 {
            // the foot of the flank point at z ≈ 20.4 … 21.6 on the cone
            let z = 20.4 + 1.2 * s as f64 / 24.0;
            let t = (z - za) / ca;
            let plain = sample(t, 0.75 * PI * sa);
            let inside = sample(t, 0.0);
            if (plain - inside).abs() < 0.15 {
                continue; // a flank row drawn in the wall's cartoon tone
            }
            let thr = 0.5 * (plain - inside).abs();
            let steps = 20_000;
            let lim = 0.9 * PI * sa;
            let hits: Vec<f64> = (0..=steps)
                .map(|q| -lim + 2.0 * lim * q as f64 / steps as f64)
                .filter(|&phi| (sample(t, phi) - plain).abs() > thr)
                .collect();
            let span = hits[hits.len() - 1] - hits[0];
            sum_len += t * span;
            sum_truth += PI * t * sa;
            n += 1.0;
        }
        assert!(n >= 8.0, "{n} arcs with contrast");
        let (len, truth) = (sum_len / n, sum_truth / n);
        eprintln!("cone groove ({n} arcs): measured {len:.4} mm, analytic {truth:.4} mm");
        assert!((len - truth).abs() <= 0.05, "{len} vs {truth}");
    }

    /// The distortion map: white where the development is conformal, darker with σ1/σ2,
    /// background where nothing is drawn; filled flags follow their faces.
    #[test]
    fn distortion_map_and_filled_flags() {
        let prof = sphere_profile();
        let m = revolved(&prof, 256);
        let filled: Vec<bool> = (0..m.triangles.len()).map(|f| f % 7 == 0).collect();
        let outer: Vec<[f64; 2]> = prof.iter().map(|p| [p.x, p.y]).collect();
        let one = UnrollParams {
            band_mm: Some([20.0, 80.0]),
            ..params(UnrollKind::Cylinder)
        };
        let dev = unroll(&m, &filled, &outer, &one).unwrap();
        assert_eq!(dev.filled.len(), dev.mesh.triangles.len());
        assert!(dev.filled.iter().any(|&f| f) && dev.filled.iter().any(|&f| !f));
        let rp = RenderParams {
            scale: Scale::PxPerMm(2.0),
            ..RenderParams::default()
        };
        let fig = render_developed(&dev, &rp, &mut RenderCache::new()).unwrap();
        let map = distortion_map(&dev, &fig);
        assert_eq!((map.width, map.height), (fig.image.width, fig.image.height));
        let mut covered = 0;
        for (a, b) in map.tone.iter().zip(&fig.image.tone) {
            assert_eq!(a.is_nan(), b.is_nan());
            if !a.is_nan() {
                covered += 1;
                assert!((0.0..=1.0).contains(a));
            }
        }
        assert!(covered > 1000);
        // a cylinder of the mean radius R0 on a sphere (R 60): at the equator the faces are
        // vertical and σ1/σ2 = 60/R0 (the circumferential scale R0/60 < 1); near z = 20 the
        // slope adds to it (σ1/σ2 ≈ 1.2: black)
        let col = map.width / 2;
        let tone_at = |z: f64| {
            let j = ((fig.camera.v0 - z) * 2.0) as u32;
            map.tone[(j * map.width + col) as usize]
        };
        let r0 = dev.pieces[0].reference_radius_mm;
        let expect = 1.0 - (60.0 / r0 - 1.0) / (DISTORTION_MAP_BLACK - 1.0);
        assert!(
            (tone_at(50.0) as f64 - expect).abs() < 0.03,
            "{} vs {expect}",
            tone_at(50.0)
        );
        assert!(tone_at(22.0) < 0.01, "{}", tone_at(22.0));
    }

    /// 1M triangles unroll fast (release: well under a second) and deterministically.
    #[test]
    #[ignore = "timing; run with --ignored (release for the real figure)"]
    fn a_million_triangles() {
        let m = cylinder(60.0, 100.0, 2000, 250, false);
        assert_eq!(m.triangles.len(), 1_000_000);
        let outer = [[60.0, 0.0], [60.0, 100.0]];
        let p = UnrollParams {
            seam_deg: 90.1,
            ..UnrollParams::default()
        };
        let t = std::time::Instant::now();
        let a = unroll(&m, &[], &outer, &p).unwrap();
        let dt = t.elapsed();
        eprintln!("1M triangles: {:.3} s", dt.as_secs_f64());
        let b = unroll(&m, &[], &outer, &p).unwrap();
        assert_eq!(a, b);
    }

    /// A sherd away from the seam is developed as it is: no face is cut, X = R0 (θ' − θ0).
    #[test]
    fn a_sherd_off_the_seam_is_not_cut() {
        let (r, n) = (40.0, 360u32);
        let mut m = cylinder(r, 30.0, n, 6, false);
        let p = m.positions.clone();
        m.triangles.retain(|t| {
            let g = (p[t[0] as usize] + p[t[1] as usize] + p[t[2] as usize]) / 3.0;
            let a = g.y.atan2(g.x).to_degrees();
            (-120.0..=-60.0).contains(&a)
        });
        let dev = unroll(
            &m,
            &[],
            &[[r, 0.0], [r, 30.0]],
            &params(UnrollKind::Cylinder),
        )
        .unwrap();
        assert_eq!(dev.mesh.triangles.len(), m.triangles.len());
        let [x0, x1, _, _] = dev.extent_mm;
        assert!((x0 - r * 150f64.to_radians()).abs() < 1e-9, "{x0}");
        assert!((x1 - r * 210f64.to_radians()).abs() < 1e-9, "{x1}");
    }
}
