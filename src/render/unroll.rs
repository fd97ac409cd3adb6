//! (in progress: replaced by the unrolling module)
use crate::mesh::Mesh;
use crate::render::ToneImage;
use crate::render::figure::{Figure, RenderCache, RenderError, RenderParams};
use serde::{Deserialize, Serialize};
pub const METHOD: &str = "sherd.unroll/1";
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnrollKind {
    Cylinder,
    Cone,
    Auto,
}
impl UnrollKind {
    pub fn parse(s: &str) -> Option<UnrollKind> {
        match s {
            "cylinder" => Some(UnrollKind::Cylinder),
            "cone" => Some(UnrollKind::Cone),
            "auto" => Some(UnrollKind::Auto),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            UnrollKind::Cylinder => "cylinder",
            UnrollKind::Cone => "cone",
            UnrollKind::Auto => "auto",
        }
    }
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConeSpec {
    pub apex_z_mm: f64,
    pub half_angle_deg: f64,
}
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnrollParams {
    pub kind: UnrollKind,
    pub band_mm: Option<[f64; 2]>,
    pub radius_mm: Option<f64>,
    pub cone: Option<ConeSpec>,
    pub seam_deg: f64,
    pub max_angle_distortion: f64,
    pub min_band_mm: f64,
}
impl Default for UnrollParams {
    fn default() -> Self {
        UnrollParams {
            kind: UnrollKind::Auto,
            band_mm: None,
            radius_mm: None,
            cone: None,
            seam_deg: 90.0,
            max_angle_distortion: 1.02,
            min_band_mm: 5.0,
        }
    }
}
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Piece {
    pub z0_mm: f64,
    pub z1_mm: f64,
    pub kind: UnrollKind,
    pub apex_z_mm: Option<f64>,
    pub half_angle_deg: f64,
    pub reference_radius_mm: f64,
}
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    pub area_mean: f64,
    pub area_max: f64,
    pub angle_mean: f64,
    pub angle_max: f64,
    pub isometric_max: f64,
    pub triangles: usize,
}
#[derive(Debug, Clone, PartialEq)]
pub struct Developed {
    pub mesh: Mesh,
    pub filled: Vec<bool>,
    pub pieces: Vec<Piece>,
    pub distortion: Distortion,
    pub face_area_distortion: Vec<f32>,
    pub face_angle_distortion: Vec<f32>,
    pub extent_mm: [f64; 4],
    pub reference_length_mm: f64,
}
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnrollError {
    #[error("not yet")]
    NotYet,
}
pub fn unroll(
    _m: &Mesh,
    _f: &[bool],
    _o: &[[f64; 2]],
    _p: &UnrollParams,
) -> Result<Developed, UnrollError> {
    Err(UnrollError::NotYet)
}
pub fn render_developed(
    _d: &Developed,
    _p: &RenderParams,
    _c: &mut RenderCache,
) -> Result<Figure, RenderError> {
    Err(RenderError::NoFaces)
}
pub fn distortion_map(_d: &Developed, fig: &Figure) -> ToneImage {
    fig.image.clone()
}
