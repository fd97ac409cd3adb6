//! The shading styles of the seed paper's Fig. 2: one function per style and the dispatcher
//! [`shade`].
//!
//! # Sampling
//! Every covered pixel is shaded from its nearest triangle (the [`GBuffer`]) at the pixel
//! centre: the vertex normals (in view coordinates: x right, y up, z towards the viewer) are
//! interpolated with the barycentric coordinates of the centre and normalised; the
//! per-vertex scalar a style needs (the curvature tone, the exaggerated-shading tone) is
//! interpolated with the same weights. Everything that does not depend on the pixel is
//! computed once per vertex (view-space normals, curvature tones, the multi-scale
//! exaggerated tone), so a pixel costs one barycentric evaluation and a few multiplications;
//! rows of pixels are shaded in parallel, each pixel independently (bit-identical for any
//! number of threads).
//!
//! # Two-sided shading
//! The inside of an open vessel or the inner face of a sherd modelled as a single sheet is
//! seen from behind: its outward normals face away from the viewer. A pixel is treated as
//! seen from behind when its interpolated normal faces away (`n·v < 0`) *and* its triangle
//! is back-facing by its winding (counter-clockwise seen from outside is the mesh
//! convention). There the normal is flipped and the curvature negated (a convex surface seen
//! from behind is concave): the curvature and exaggerated tones `g`, which are odd about ½,
//! become `1 − g`. Requiring both conditions keeps the thin fringe of front-facing triangles
//! just inside a contour, whose interpolated normals may point slightly away, from being
//! flipped, and ignores single folded triangles of a noisy scan.
//!
//! # Tones
//! All tones are in [0, 1] (0 black, 1 white); background pixels are `NaN`. The light is
//! given in the image ([`Light`]: default from the upper left, 45° high); "grey base" styles
//! keep flat, light-independent surface at mid grey so that black lines and white highlights
//! stay readable.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::camera::Camera;
use super::raster::{GBuffer, NO_TRIANGLE};
use super::{Light, ToneImage};
use crate::mesh::Mesh;
use crate::mesh::curvature::{Curvature, CurvatureError, multiscale_normals};

/// Errors of the shading styles.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ShadeError {
    /// Two inputs that must agree in size do not.
    #[error("{what}: expected {expected} entries, got {got}")]
    SizeMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A triangle names a vertex the mesh does not have.
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    /// The style needs per-vertex curvature and none was given.
    #[error("the {style} style needs the per-vertex curvature (computed at {scale_mm} mm)")]
    MissingCurvature { style: &'static str, scale_mm: f64 },
    /// The exaggerated style needs multi-scale normals and none were given.
    #[error("the exaggerated style needs {levels} fields of multi-scale normals")]
    MissingScaleNormals { levels: usize },
    /// A style parameter is out of its range.
    #[error("shading parameter {name} = {value} is out of range ({range})")]
    BadParameter {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    /// Computing the multi-scale normals failed.
    #[error(transparent)]
    Curvature(#[from] CurvatureError),
}

/// What every style shades from. All slices are indexed like the mesh's vertices.
#[derive(Debug, Clone, Copy)]
pub struct ShadeInput<'a> {
    /// The camera the G-buffer was rendered with (view directions, px per mm).
    pub camera: &'a Camera,
    /// Nearest triangle and depth per pixel.
    pub gbuf: &'a GBuffer,
    /// The mesh's vertices projected with `camera` (`x`, `y` px, depth mm).
    pub screen: &'a [DVec3],
    /// The mesh, in the object frame the camera looks at (mm).
    pub mesh: &'a Mesh,
    /// Unit outward vertex normals in the object frame (e.g.
    /// [`crate::mesh::normals::vertex_normals`]); zero normals are allowed (shaded as facing
    /// the viewer).
    pub normals: &'a [DVec3],
    /// Per-vertex curvature at the scale the style asks for
    /// ([`ShadeStyle::curvature_scale_mm`]); needed by `curvature` and `composite`.
    pub curvature: Option<&'a Curvature>,
    /// Multi-scale normals for `exaggerated` ([`exaggerated_normals`]), one field per scale
    /// of [`ExaggeratedParams::scales_mm`].
    pub scale_normals: Option<&'a [Vec<DVec3>]>,
}

/// Lambert plus Blinn–Phong specular on a grey base (Fig. 2a).
///
/// `tone = ambient + diffuse · max(0, n·l) + specular · max(0, n·h)^shininess`, clamped to
/// [0, 1], with `h` the half vector between the light and the viewer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PhongParams {
    /// Tone where the light does not reach (0–1).
    pub ambient: f64,
    /// Weight of the Lambert term (≥ 0).
    pub diffuse: f64,
    /// Weight of the specular highlight (≥ 0).
    pub specular: f64,
    /// Blinn–Phong exponent (≥ 1; larger gives a smaller highlight).
    pub shininess: f64,
}

impl Default for PhongParams {
    fn default() -> Self {
        PhongParams {
            ambient: 0.15,
            diffuse: 0.75,
            specular: 0.2,
            shininess: 24.0,
        }
    }
}

/// Smooth diffuse (Fig. 2b, Gooch et al. 1998 in grey): the gradient runs from the lit pole
/// to the opposite pole, `t = (1 + n·l)/2`, `tone = dark + (light − dark)·t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DiffuseParams {
    /// Tone at the pole facing away from the light (0–1).
    pub dark: f64,
    /// Tone at the lit pole (0–1).
    pub light: f64,
}

impl Default for DiffuseParams {
    fn default() -> Self {
        DiffuseParams {
            dark: 0.15,
            light: 1.0,
        }
    }
}

/// Sharp diffuse with a headlight (Fig. 2c): `tone = dark + (light − dark)·max(0, n·v)^exponent`
/// with `v` towards the viewer (the light argument is ignored).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HeadlightParams {
    /// The power of `n·v` (2 = the squared diffuse term of the paper; > 0).
    pub exponent: f64,
    /// Tone where the surface is seen edge-on (0–1).
    pub dark: f64,
    /// Tone where the surface faces the viewer (0–1).
    pub light: f64,
}

impl Default for HeadlightParams {
    fn default() -> Self {
        HeadlightParams {
            exponent: 2.0,
            dark: 0.0,
            light: 1.0,
        }
    }
}

/// Two-light cartoon shading (Fig. 2d, Gooch et al. 1999): the key light `l` plus a weaker
/// fill light from the opposite direction `−l` (it lights the side turned away from the key
/// light, so nothing is black), `I = min(1, max(0, n·l) + fill · max(0, −n·l))`, quantised
/// into `levels` evenly spaced tones from `dark` to `light`. The `levels − 1` thresholds are
/// spaced evenly from `low_threshold` to `high_threshold` (one threshold halfway between
/// them for two levels), each a smooth step of width `step_width` (no aliasing at the tone
/// borders). With the defaults the lit quarter is light, the surface facing the viewer
/// (`n·l ≈ 0.71` under the default light) mid grey, the band around the terminator dark (the
/// paper's "cords near the equator") and the fill-lit side mid grey again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CartoonParams {
    /// Strength of the fill light relative to the key light (0–1).
    pub fill: f64,
    /// Number of tones (2–16).
    pub levels: u32,
    /// The lowest threshold on the intensity `I` (0–1).
    pub low_threshold: f64,
    /// The highest threshold on the intensity `I` (`low_threshold`–1).
    pub high_threshold: f64,
    /// Width of the smooth step between two tones, in units of the intensity `I` (0–0.5).
    pub step_width: f64,
    /// Darkest tone (0–1).
    pub dark: f64,
    /// Lightest tone (0–1).
    pub light: f64,
}

impl Default for CartoonParams {
    fn default() -> Self {
        CartoonParams {
            fill: 0.6,
            levels: 3,
            low_threshold: 0.25,
            high_threshold: 0.8,
            step_width: 0.05,
            dark: 0.4,
            light: 0.92,
        }
    }
}

/// Multi-scale exaggerated shading (Rusinkiewicz, Burns & DeCarlo 2006; Fig. 2e).
///
/// Normal fields `n_0 … n_L` (L = `levels`) are the vertex normals smoothed to
/// `σ_i = base_scale_mm · √2^i`. At every scale `i < L` the global light `l` is projected
/// into the tangent plane of the next-coarser normal, `l_{i+1} = normalise(l − (l·n_{i+1})
/// n_{i+1})` (a grazing light relative to the coarser shape), and the term is
/// `c_i = tanh(strength · n_i·l_{i+1})` (a smooth clamp); the coarsest field gives the
/// ambient term `c_L = n_L·l` with the unprojected light (the overall form). With the
/// weights `k_i = (σ_i / σ_0)^detail`, `tone = ½ + ½ ((1 − ambient) Σ_{i<L} k_i c_i / Σ_{i<L}
/// k_i + ambient · c_L)`. Detail of every size is shown whatever the light's direction;
/// featureless surface is mid grey shaded by the ambient term.
///
/// The shading is evaluated per vertex (it is light-dependent but not pixel-dependent) and
/// interpolated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ExaggeratedParams {
    /// Number of detail scales L (1–16); L + 1 normal fields are needed.
    pub levels: u32,
    /// The finest smoothing scale σ_0 in mm (> 0); about the scan's sampling distance.
    pub base_scale_mm: f64,
    /// Exponent of the per-scale weights `k_i ∝ σ_i^detail`: negative emphasises fine
    /// detail, positive the coarse shape.
    pub detail: f64,
    /// The clamp coefficient `a` (> 0): larger gives harder, more contrasted shading.
    pub strength: f64,
    /// Weight of the ambient term from the coarsest normals (0–1; the rest goes to the
    /// detail terms).
    pub ambient: f64,
}

impl Default for ExaggeratedParams {
    fn default() -> Self {
        ExaggeratedParams {
            levels: 8,
            base_scale_mm: 0.25,
            detail: 0.0,
            strength: 10.0,
            ambient: 0.5,
        }
    }
}

impl ExaggeratedParams {
    /// The smoothing scales σ_0 … σ_L in mm (L + 1 values, `σ_{i+1} = √2 σ_i`).
    pub fn scales_mm(&self) -> Vec<f64> {
        (0..=self.levels)
            .map(|i| self.base_scale_mm * std::f64::consts::SQRT_2.powi(i as i32))
            .collect()
    }

    fn validate(&self) -> Result<(), ShadeError> {
        check("levels", self.levels as f64, 1.0, 16.0, "1–16")?;
        positive("base_scale_mm", self.base_scale_mm)?;
        positive("strength", self.strength)?;
        unit("ambient", self.ambient)?;
        if !self.detail.is_finite() {
            return Err(bad("detail", self.detail, "finite"));
        }
        Ok(())
    }
}

/// Curvature shading (Fig. 2f): the first principal curvature κ (the principal curvature of
/// larger magnitude, signed: positive convex) on a grey base, `tone = ½ + ½ tanh(κ · contrast_mm)`:
/// grooves, cracks and incisions darker, ridges and edges brighter, the smooth body (κ ≪
/// 1/contrast) mid grey. Light- and view-independent.
///
/// The curvature is estimated at the smoothing scale σ = max(`scale_mm`, `min_scale_px` /
/// px per mm) ([`ShadeStyle::curvature_scale_mm`]): fine enough for incisions of about a
/// millimetre, coarse enough that scan noise (≈ 0.02–0.05 mm) and detail below the pixel
/// size do not speckle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CurvatureShadeParams {
    /// Smoothing scale σ of the curvature estimate in mm (> 0).
    pub scale_mm: f64,
    /// Lower bound of σ in pixels (≥ 0): at coarse print scales σ grows with the pixel.
    pub min_scale_px: f64,
    /// Contrast length ρ in mm (> 0): a curvature of 1/ρ gives the tone ½ + ½ tanh 1 ≈ 0.88.
    pub contrast_mm: f64,
}

impl Default for CurvatureShadeParams {
    fn default() -> Self {
        CurvatureShadeParams {
            scale_mm: 0.5,
            min_scale_px: 1.5,
            contrast_mm: 1.0,
        }
    }
}

impl CurvatureShadeParams {
    /// The smoothing scale σ (mm) at `px_per_mm`: max(`scale_mm`, `min_scale_px` / px per mm).
    pub fn scale_at(&self, px_per_mm: f64) -> f64 {
        let px = if px_per_mm > 0.0 && px_per_mm.is_finite() {
            self.min_scale_px / px_per_mm
        } else {
            0.0
        };
        self.scale_mm.max(px)
    }

    fn validate(&self) -> Result<(), ShadeError> {
        positive("scale_mm", self.scale_mm)?;
        if !(self.min_scale_px.is_finite() && self.min_scale_px >= 0.0) {
            return Err(bad("min_scale_px", self.min_scale_px, "≥ 0"));
        }
        positive("contrast_mm", self.contrast_mm)
    }
}

/// The documentation default (Fig. 2g): cartoon shading combined with curvature shading by a
/// hard-light blend. With `a` the cartoon tone and `b = ½ + weight·(g − ½)` the curvature
/// tone `g` scaled about mid grey (clamped to [0, 1]): `tone = 2ab` where `b < ½` (concave:
/// multiplied darker) and `1 − 2(1 − a)(1 − b)` where `b ≥ ½` (convex: screened lighter).
/// Flat surface (`g = ½`) keeps the cartoon tone exactly; the result is continuous and
/// monotone in both tones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CompositeParams {
    /// The cartoon layer.
    pub cartoon: CartoonParams,
    /// The curvature layer.
    pub curvature: CurvatureShadeParams,
    /// Weight of the curvature layer (0 = cartoon only, 1 = full, up to 2).
    pub weight: f64,
}

impl Default for CompositeParams {
    fn default() -> Self {
        CompositeParams {
            cartoon: CartoonParams::default(),
            curvature: CurvatureShadeParams::default(),
            weight: 1.0,
        }
    }
}

/// A shading style with its parameters. Serialised with the tag `style` in snake_case, the
/// parameters beside it, each with its default: `{"style": "cartoon", "fill": 0.3}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "style", rename_all = "snake_case")]
pub enum ShadeStyle {
    /// [`PhongParams`].
    Phong(PhongParams),
    /// [`DiffuseParams`].
    Diffuse(DiffuseParams),
    /// [`HeadlightParams`].
    Headlight(HeadlightParams),
    /// [`CartoonParams`].
    Cartoon(CartoonParams),
    /// [`ExaggeratedParams`].
    Exaggerated(ExaggeratedParams),
    /// [`CurvatureShadeParams`].
    Curvature(CurvatureShadeParams),
    /// [`CompositeParams`].
    Composite(CompositeParams),
}

impl Default for ShadeStyle {
    /// The documentation default, `composite`.
    fn default() -> Self {
        ShadeStyle::Composite(CompositeParams::default())
    }
}

impl ShadeStyle {
    /// The style names, as used in parameters and on the command line.
    pub const NAMES: [&'static str; 7] = [
        "phong",
        "diffuse",
        "headlight",
        "cartoon",
        "exaggerated",
        "curvature",
        "composite",
    ];

    /// The style's name (`phong`, `diffuse`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            ShadeStyle::Phong(_) => "phong",
            ShadeStyle::Diffuse(_) => "diffuse",
            ShadeStyle::Headlight(_) => "headlight",
            ShadeStyle::Cartoon(_) => "cartoon",
            ShadeStyle::Exaggerated(_) => "exaggerated",
            ShadeStyle::Curvature(_) => "curvature",
            ShadeStyle::Composite(_) => "composite",
        }
    }

    /// The style `name` with default parameters; `None` for an unknown name.
    pub fn from_name(name: &str) -> Option<ShadeStyle> {
        Some(match name.trim().to_ascii_lowercase().as_str() {
            "phong" => ShadeStyle::Phong(PhongParams::default()),
            "diffuse" => ShadeStyle::Diffuse(DiffuseParams::default()),
            "headlight" => ShadeStyle::Headlight(HeadlightParams::default()),
            "cartoon" => ShadeStyle::Cartoon(CartoonParams::default()),
            "exaggerated" => ShadeStyle::Exaggerated(ExaggeratedParams::default()),
            "curvature" => ShadeStyle::Curvature(CurvatureShadeParams::default()),
            "composite" => ShadeStyle::Composite(CompositeParams::default()),
            _ => return None,
        })
    }

    /// The smoothing scale σ (mm) at which the caller should compute the curvature
    /// (`CurvatureParams { scale_mm: Some(σ) }`) for this style at `px_per_mm`; `None` when
    /// the style does not use curvature.
    pub fn curvature_scale_mm(&self, px_per_mm: f64) -> Option<f64> {
        match self {
            ShadeStyle::Curvature(c) => Some(c.scale_at(px_per_mm)),
            ShadeStyle::Composite(c) => Some(c.curvature.scale_at(px_per_mm)),
            _ => None,
        }
    }

    /// The smoothing scales (mm) of the multi-scale normals this style needs
    /// ([`exaggerated_normals`]); `None` when it needs none.
    pub fn normal_scales_mm(&self) -> Option<Vec<f64>> {
        match self {
            ShadeStyle::Exaggerated(e) => Some(e.scales_mm()),
            _ => None,
        }
    }
}

/// The multi-scale normals (object frame) for [`exaggerated`]: one field per scale of
/// [`ExaggeratedParams::scales_mm`], by [`multiscale_normals`]. View-independent: compute once
/// per mesh and parameters.
pub fn exaggerated_normals(
    mesh: &Mesh,
    params: &ExaggeratedParams,
) -> Result<Vec<Vec<DVec3>>, ShadeError> {
    params.validate()?;
    Ok(multiscale_normals(mesh, &params.scales_mm())?)
}

/// Shade with `style` under `light` (ignored by `headlight`, `curvature`).
pub fn shade(
    input: &ShadeInput<'_>,
    style: &ShadeStyle,
    light: Light,
) -> Result<ToneImage, ShadeError> {
    match style {
        ShadeStyle::Phong(p) => phong(input, p, light),
        ShadeStyle::Diffuse(p) => diffuse(input, p, light),
        ShadeStyle::Headlight(p) => headlight(input, p),
        ShadeStyle::Cartoon(p) => cartoon(input, p, light),
        ShadeStyle::Exaggerated(p) => exaggerated(input, p, light),
        ShadeStyle::Curvature(p) => curvature(input, p),
        ShadeStyle::Composite(p) => composite(input, p, light),
    }
}

/// Phong shading ([`PhongParams`]).
pub fn phong(
    input: &ShadeInput<'_>,
    params: &PhongParams,
    light: Light,
) -> Result<ToneImage, ShadeError> {
    unit("ambient", params.ambient)?;
    non_negative("diffuse", params.diffuse)?;
    non_negative("specular", params.specular)?;
    check("shininess", params.shininess, 1.0, 1e4, "1–10000")?;
    let l = light_vector(light)?;
    let h = (l + Vec3::Z).normalize_or(Vec3::Z);
    let (amb, kd, ks, sh) = (
        params.ambient as f32,
        params.diffuse as f32,
        params.specular as f32,
        params.shininess as f32,
    );
    render(input, None, |n, _| {
        let d = n.dot(l).max(0.0);
        let s = n.dot(h).max(0.0);
        let spec = if ks > 0.0 && s > 0.0 { s.powf(sh) } else { 0.0 };
        (amb + kd * d + ks * spec).clamp(0.0, 1.0)
    })
}

/// Smooth diffuse shading ([`DiffuseParams`]).
pub fn diffuse(
    input: &ShadeInput<'_>,
    params: &DiffuseParams,
    light: Light,
) -> Result<ToneImage, ShadeError> {
    unit("dark", params.dark)?;
    unit("light", params.light)?;
    let l = light_vector(light)?;
    let (lo, span) = (params.dark as f32, (params.light - params.dark) as f32);
    render(input, None, |n, _| {
        let t = 0.5 * (1.0 + n.dot(l));
        (lo + span * t).clamp(0.0, 1.0)
    })
}

/// Headlight shading ([`HeadlightParams`]).
pub fn headlight(
    input: &ShadeInput<'_>,
    params: &HeadlightParams,
) -> Result<ToneImage, ShadeError> {
    unit("dark", params.dark)?;
    unit("light", params.light)?;
    positive("exponent", params.exponent)?;
    let (lo, span, e) = (
        params.dark as f32,
        (params.light - params.dark) as f32,
        params.exponent as f32,
    );
    render(input, None, |n, _| {
        let t = n.z.max(0.0);
        let t = if e == 2.0 { t * t } else { t.powf(e) };
        (lo + span * t).clamp(0.0, 1.0)
    })
}

/// Two-light cartoon shading ([`CartoonParams`]).
pub fn cartoon(
    input: &ShadeInput<'_>,
    params: &CartoonParams,
    light: Light,
) -> Result<ToneImage, ShadeError> {
    let toon = Toon::new(params, light)?;
    render(input, None, |n, _| toon.tone(n))
}

/// Exaggerated shading ([`ExaggeratedParams`]); needs [`ShadeInput::scale_normals`].
pub fn exaggerated(
    input: &ShadeInput<'_>,
    params: &ExaggeratedParams,
    light: Light,
) -> Result<ToneImage, ShadeError> {
    params.validate()?;
    let fields = params.levels as usize + 1;
    let Some(scales) = input.scale_normals else {
        return Err(ShadeError::MissingScaleNormals { levels: fields });
    };
    if scales.len() != fields {
        return Err(ShadeError::SizeMismatch {
            what: "multi-scale normal fields",
            expected: fields,
            got: scales.len(),
        });
    }
    let nv = input.mesh.positions.len();
    for f in scales {
        if f.len() != nv {
            return Err(ShadeError::SizeMismatch {
                what: "multi-scale normals",
                expected: nv,
                got: f.len(),
            });
        }
    }
    let l_view = light_vector(light)?;
    let l = input.camera.from_view(l_view.as_dvec3());
    let sig = params.scales_mm();
    let k: Vec<f64> = sig
        .iter()
        .map(|s| (s / params.base_scale_mm).powf(params.detail))
        .collect();
    let levels = params.levels as usize;
    let ksum: f64 = k[..levels].iter().sum();
    let (a, amb) = (params.strength, params.ambient);
    let tone: Vec<f32> = (0..nv)
        .into_par_iter()
        .with_min_len(4096)
        .map(|v| {
            let mut acc = 0.0;
            for i in 0..levels {
                let coarse = scales[i + 1][v];
                let li = (l - coarse * l.dot(coarse)).normalize_or_zero();
                acc += k[i] * (a * scales[i][v].dot(li)).tanh();
            }
            let t = (1.0 - amb) * acc / ksum + amb * scales[levels][v].dot(l);
            (0.5 + 0.5 * t).clamp(0.0, 1.0) as f32
        })
        .collect();
    render(input, Some(tone), |_, s| s)
}

/// Curvature shading ([`CurvatureShadeParams`]); needs [`ShadeInput::curvature`].
pub fn curvature(
    input: &ShadeInput<'_>,
    params: &CurvatureShadeParams,
) -> Result<ToneImage, ShadeError> {
    params.validate()?;
    let g = curvature_tones(input, params, "curvature")?;
    render(input, Some(g), |_, s| s)
}

/// Composite shading ([`CompositeParams`]); needs [`ShadeInput::curvature`].
pub fn composite(
    input: &ShadeInput<'_>,
    params: &CompositeParams,
    light: Light,
) -> Result<ToneImage, ShadeError> {
    params.curvature.validate()?;
    check("weight", params.weight, 0.0, 2.0, "0–2")?;
    let toon = Toon::new(&params.cartoon, light)?;
    let g = curvature_tones(input, &params.curvature, "composite")?;
    let w = params.weight as f32;
    render(input, Some(g), |n, g| {
        let a = toon.tone(n);
        let b = (0.5 + w * (g - 0.5)).clamp(0.0, 1.0);
        hard_light(a, b)
    })
}

/// The hard-light blend of a base tone `a` with a blend tone `b` (½ neutral).
#[inline]
fn hard_light(a: f32, b: f32) -> f32 {
    if b < 0.5 {
        2.0 * a * b
    } else {
        1.0 - 2.0 * (1.0 - a) * (1.0 - b)
    }
}

/// The per-vertex curvature tone `½ + ½ tanh(κ ρ)` (κ the principal curvature of larger
/// magnitude); ½ at invalid vertices.
fn curvature_tones(
    input: &ShadeInput<'_>,
    params: &CurvatureShadeParams,
    style: &'static str,
) -> Result<Vec<f32>, ShadeError> {
    let Some(c) = input.curvature else {
        return Err(ShadeError::MissingCurvature {
            style,
            scale_mm: params.scale_at(input.camera.px_per_mm),
        });
    };
    let nv = input.mesh.positions.len();
    for (len, what) in [
        (c.k1.len(), "curvature k1"),
        (c.k2.len(), "curvature k2"),
        (c.valid.len(), "curvature valid flags"),
    ] {
        if len != nv {
            return Err(ShadeError::SizeMismatch {
                what,
                expected: nv,
                got: len,
            });
        }
    }
    let rho = params.contrast_mm;
    Ok((0..nv)
        .into_par_iter()
        .with_min_len(4096)
        .map(|v| {
            let (a, b) = (c.k1[v], c.k2[v]);
            let k = if a.abs() >= b.abs() { a } else { b };
            if !c.valid[v] || !k.is_finite() {
                0.5
            } else {
                (0.5 + 0.5 * (k * rho).tanh()) as f32
            }
        })
        .collect())
}

/// The cartoon tone function, set up once per image.
#[derive(Debug, Clone, Copy)]
struct Toon {
    key: Vec3,
    fill: f32,
    thresholds: [f32; 15],
    count: usize,
    half: f32,
    lo: f32,
    step: f32,
}

impl Toon {
    fn new(p: &CartoonParams, light: Light) -> Result<Toon, ShadeError> {
        unit("fill", p.fill)?;
        check("levels", p.levels as f64, 2.0, 16.0, "2–16")?;
        unit("low_threshold", p.low_threshold)?;
        check(
            "high_threshold",
            p.high_threshold,
            p.low_threshold,
            1.0,
            "low_threshold–1",
        )?;
        check("step_width", p.step_width, 0.0, 0.5, "0–0.5")?;
        unit("dark", p.dark)?;
        unit("light", p.light)?;
        let key = light_vector(light)?;
        let count = p.levels as usize - 1;
        let mut thresholds = [0.0f32; 15];
        for (j, t) in thresholds.iter_mut().enumerate().take(count) {
            let f = if count == 1 {
                0.5
            } else {
                j as f64 / (count - 1) as f64
            };
            *t = (p.low_threshold + f * (p.high_threshold - p.low_threshold)) as f32;
        }
        Ok(Toon {
            key,
            fill: p.fill as f32,
            thresholds,
            count,
            half: 0.5 * p.step_width as f32,
            lo: p.dark as f32,
            step: ((p.light - p.dark) / count as f64) as f32,
        })
    }

    #[inline]
    fn tone(&self, n: Vec3) -> f32 {
        let d = n.dot(self.key);
        let i = (d.max(0.0) + self.fill * (-d).max(0.0)).min(1.0);
        let mut q = 0.0;
        for &t in &self.thresholds[..self.count] {
            q += smoothstep(t - self.half, t + self.half, i);
        }
        (self.lo + self.step * q).clamp(0.0, 1.0)
    }
}

/// 0 below `e0`, 1 above `e1`, the cubic smooth step between (a hard step if `e0 == e1`).
#[inline]
fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    if x <= e0 {
        0.0
    } else if x >= e1 {
        1.0
    } else {
        let t = (x - e0) / (e1 - e0);
        t * t * (3.0 - 2.0 * t)
    }
}

/// Per-vertex data of the pixel loop: screen position, view-space normal and one scalar.
#[derive(Debug, Clone, Copy, Default)]
struct Vert {
    x: f32,
    y: f32,
    n: Vec3,
    s: f32,
}

/// Check the input sizes and indices.
fn validate(input: &ShadeInput<'_>) -> Result<(), ShadeError> {
    let nv = input.mesh.positions.len();
    let g = input.gbuf;
    let np = g.width as usize * g.height as usize;
    for (len, expected, what) in [
        (input.screen.len(), nv, "projected vertices"),
        (input.normals.len(), nv, "vertex normals"),
        (g.tri.len(), np, "G-buffer triangles"),
        (g.depth.len(), np, "G-buffer depths"),
    ] {
        if len != expected {
            return Err(ShadeError::SizeMismatch {
                what,
                expected,
                got: len,
            });
        }
    }
    let bad = input
        .mesh
        .triangles
        .par_iter()
        .enumerate()
        .find_first(|(_, t)| t.iter().any(|&i| i as usize >= nv));
    if let Some((triangle, t)) = bad {
        let index = t.iter().copied().find(|&i| i as usize >= nv).unwrap_or(0);
        return Err(ShadeError::IndexOutOfRange {
            triangle,
            index,
            vertices: nv,
        });
    }
    Ok(())
}

/// Shade every covered pixel with `f(n, s)`: `n` the interpolated unit view-space normal
/// (flipped when seen from behind), `s` the interpolated per-vertex scalar (`1 − s` when
/// seen from behind; 0 without scalars).
fn render<F>(
    input: &ShadeInput<'_>,
    scalar: Option<Vec<f32>>,
    f: F,
) -> Result<ToneImage, ShadeError>
where
    F: Fn(Vec3, f32) -> f32 + Sync,
{
    validate(input)?;
    if let Some(s) = &scalar
        && s.len() != input.mesh.positions.len()
    {
        return Err(ShadeError::SizeMismatch {
            what: "per-vertex tones",
            expected: input.mesh.positions.len(),
            got: s.len(),
        });
    }
    let cam = input.camera;
    let verts: Vec<Vert> = (0..input.mesh.positions.len())
        .into_par_iter()
        .with_min_len(4096)
        .map(|v| {
            let p = input.screen[v];
            let n = cam.to_view(input.normals[v]).as_vec3();
            Vert {
                x: p.x as f32,
                y: p.y as f32,
                n: if n.is_finite() { n } else { Vec3::ZERO },
                s: scalar.as_ref().map_or(0.0, |s| s[v]),
            }
        })
        .collect();
    let tris = &input.mesh.triangles;
    let g = input.gbuf;
    let w = g.width as usize;
    if w == 0 {
        return Ok(ToneImage::empty(g.width, g.height));
    }
    // Every pixel is written below (background NaN), rows in parallel: a zeroed allocation
    // is mapped lazily, so no serial fill first.
    let mut img = ToneImage {
        width: g.width,
        height: g.height,
        tone: vec![0.0f32; w * g.height as usize],
    };
    img.tone
        .par_chunks_mut(w)
        .zip(g.tri.par_chunks(w))
        .enumerate()
        .for_each(|(y, (row, trow))| {
            let py = y as f32 + 0.5;
            // neighbouring pixels mostly show the same triangle: its corners are set up once
            let mut last: Option<(u32, Corners)> = None;
            for (x, (out, &t)) in row.iter_mut().zip(trow).enumerate() {
                *out = f32::NAN;
                if t == NO_TRIANGLE {
                    continue;
                }
                let c = match last {
                    Some((lt, c)) if lt == t => c,
                    _ => {
                        let Some(tri) = tris.get(t as usize) else {
                            continue;
                        };
                        let c = Corners::new(&verts, tri);
                        last = Some((t, c));
                        c
                    }
                };
                let (n, s) = c.sample(x as f32 + 0.5, py);
                *out = f(n, s);
            }
        });
    Ok(img)
}

/// The corners of one triangle and its signed screen area, for [`Corners::sample`].
#[derive(Debug, Clone, Copy)]
struct Corners {
    a: Vert,
    b: Vert,
    c: Vert,
    area: f32,
}

impl Corners {
    #[inline]
    fn new(verts: &[Vert], tri: &[u32; 3]) -> Corners {
        let a = verts[tri[0] as usize];
        let b = verts[tri[1] as usize];
        let c = verts[tri[2] as usize];
        let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        Corners { a, b, c, area }
    }

    /// The interpolated normal and scalar at the screen point `(px, py)`, with the two-sided
    /// flip (see the module documentation).
    #[inline]
    fn sample(&self, px: f32, py: f32) -> (Vec3, f32) {
        let Corners { a, b, c, area } = *self;
        let (wa, wb, wc) = if area != 0.0 && area.is_finite() {
            let wa = ((c.x - b.x) * (py - b.y) - (c.y - b.y) * (px - b.x)) / area;
            let wb = ((a.x - c.x) * (py - c.y) - (a.y - c.y) * (px - c.x)) / area;
            (wa, wb, 1.0 - wa - wb)
        } else {
            (1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0)
        };
        let n = (a.n * wa + b.n * wb + c.n * wc).normalize_or(Vec3::Z);
        let s = a.s * wa + b.s * wb + c.s * wc;
        // Screen y points down: a front-facing (counter-clockwise seen by the viewer) triangle
        // has a negative signed area here.
        if n.z < 0.0 && area > 0.0 {
            (-n, 1.0 - s)
        } else {
            (n, s)
        }
    }
}

/// The light as a unit f32 vector in view coordinates.
fn light_vector(light: Light) -> Result<Vec3, ShadeError> {
    if !light.azimuth_deg.is_finite() {
        return Err(bad("light azimuth_deg", light.azimuth_deg, "finite"));
    }
    check(
        "light elevation_deg",
        light.elevation_deg,
        -90.0,
        90.0,
        "−90–90",
    )?;
    Ok(light.view_vector().as_vec3().normalize_or(Vec3::Z))
}

fn bad(name: &'static str, value: f64, range: &'static str) -> ShadeError {
    ShadeError::BadParameter { name, value, range }
}

fn check(
    name: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    range: &'static str,
) -> Result<(), ShadeError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(bad(name, v, range))
    }
}

fn unit(name: &'static str, v: f64) -> Result<(), ShadeError> {
    check(name, v, 0.0, 1.0, "0–1")
}

fn positive(name: &'static str, v: f64) -> Result<(), ShadeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(name, v, "> 0"))
    }
}

fn non_negative(name: &'static str, v: f64) -> Result<(), ShadeError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(name, v, "≥ 0"))
    }
}

/// Scenes for the tests of the renderer: a mesh seen through a fitted camera.
#[cfg(test)]
pub(crate) mod testutil {
    use glam::DVec3;

    use crate::mesh::Mesh;
    use crate::mesh::curvature::{Curvature, CurvatureParams, principal_curvatures};
    use crate::mesh::normals::vertex_normals;
    use crate::render::ToneImage;
    use crate::render::camera::{Camera, View};
    use crate::render::raster::{GBuffer, rasterize};

    use super::ShadeInput;

    pub(crate) struct Scene {
        pub mesh: Mesh,
        pub camera: Camera,
        pub screen: Vec<DVec3>,
        pub gbuf: GBuffer,
        pub normals: Vec<DVec3>,
    }

    impl Scene {
        pub fn new(mesh: Mesh, view: View, px_per_mm: f64, margin_mm: f64) -> Scene {
            let camera = Camera::fit(&mesh.positions, view, px_per_mm, margin_mm).unwrap();
            let screen: Vec<DVec3> = mesh.positions.iter().map(|&p| camera.project(p)).collect();
            let gbuf = rasterize(&screen, &mesh.triangles, camera.width, camera.height);
            let normals = vertex_normals(&mesh);
            Scene {
                mesh,
                camera,
                screen,
                gbuf,
                normals,
            }
        }

        pub fn curvature(&self, scale_mm: f64) -> Curvature {
            principal_curvatures(
                &self.mesh,
                &CurvatureParams {
                    scale_mm: Some(scale_mm),
                },
            )
            .unwrap()
        }

        pub fn input<'a>(
            &'a self,
            curvature: Option<&'a Curvature>,
            scale_normals: Option<&'a [Vec<DVec3>]>,
        ) -> ShadeInput<'a> {
            ShadeInput {
                camera: &self.camera,
                gbuf: &self.gbuf,
                screen: &self.screen,
                mesh: &self.mesh,
                normals: &self.normals,
                curvature,
                scale_normals,
            }
        }

        /// The pixel index an object-frame point projects to.
        pub fn pixel_of(&self, p: DVec3) -> usize {
            let s = self.camera.project(p);
            let (x, y) = (s.x.floor() as usize, s.y.floor() as usize);
            assert!(x < self.camera.width as usize && y < self.camera.height as usize);
            y * self.camera.width as usize + x
        }

        /// Mean tone in a 5 × 5 pixel window around the projection of `p`.
        pub fn tone_near(&self, img: &ToneImage, p: DVec3) -> f32 {
            let i = self.pixel_of(p);
            let w = img.width as usize;
            let (x, y) = (i % w, i / w);
            let mut s = 0.0;
            let mut n = 0;
            for yy in y - 2..=y + 2 {
                for xx in x - 2..=x + 2 {
                    let t = img.tone[yy * w + xx];
                    assert!(!t.is_nan(), "background near {p}");
                    s += t;
                    n += 1;
                }
            }
            s / n as f32
        }
    }

    /// Write a tone image as an 8-bit grey PNG (background white).
    pub fn write_png(img: &ToneImage, path: &str) {
        let bytes: Vec<u8> = img
            .tone
            .iter()
            .map(|&t| {
                if t.is_nan() {
                    255
                } else {
                    (t.clamp(0.0, 1.0) * 255.0).round() as u8
                }
            })
            .collect();
        image::GrayImage::from_raw(img.width, img.height, bytes)
            .unwrap()
            .save(path)
            .unwrap();
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::TAU;

    use glam::{DVec2, DVec3};

    use super::testutil::{Scene, write_png};
    use super::*;
    use crate::render::camera::View;
    use crate::synth;

    fn sphere_scene() -> Scene {
        Scene::new(synth::icosphere(10.0, 4), View::Front, 8.0, 1.0)
    }

    /// The point of the sphere of radius 10 about the origin whose normal is `n_view` (view
    /// coordinates).
    fn sphere_point(s: &Scene, n_view: DVec3) -> DVec3 {
        s.camera.from_view(n_view.normalize()) * 10.0
    }

    fn check_tones(s: &Scene, img: &ToneImage) {
        assert_eq!(img.tone.len(), s.gbuf.tri.len());
        for (t, &tri) in img.tone.iter().zip(&s.gbuf.tri) {
            if tri == NO_TRIANGLE {
                assert!(t.is_nan());
            } else {
                assert!((0.0..=1.0).contains(t), "tone {t}");
            }
        }
    }

    #[test]
    fn lit_side_is_brighter_in_the_light_styles() {
        let s = sphere_scene();
        let lit = sphere_point(&s, DVec3::new(-0.5, 0.5, 0.7));
        let far = sphere_point(&s, DVec3::new(0.5, -0.5, 0.7));
        for style in ["phong", "diffuse", "cartoon"] {
            let st = ShadeStyle::from_name(style).unwrap();
            let img = shade(&s.input(None, None), &st, Light::default()).unwrap();
            check_tones(&s, &img);
            let (a, b) = (s.tone_near(&img, lit), s.tone_near(&img, far));
            assert!(a > b + 0.2, "{style}: lit {a} far {b}");
        }
        // The cartoon has flat tone levels: the lit quarter is the lightest tone, the band
        // around the terminator the darkest, the fill-lit rim at the lower right mid grey.
        let c = CartoonParams {
            fill: 0.8,
            ..Default::default()
        };
        let img = cartoon(&s.input(None, None), &c, Light::default()).unwrap();
        let mid = 0.5 * (c.dark + c.light) as f32;
        assert!((s.tone_near(&img, lit) - c.light as f32).abs() < 1e-3);
        let band = sphere_point(&s, DVec3::new(0.55, -0.55, 0.63));
        assert!((s.tone_near(&img, band) - c.dark as f32).abs() < 1e-3);
        let rim = sphere_point(&s, DVec3::new(0.69, -0.69, 0.3));
        assert!((s.tone_near(&img, rim) - mid).abs() < 0.02);
        let front = sphere_point(&s, DVec3::Z);
        assert!((s.tone_near(&img, front) - mid).abs() < 1e-3);
    }

    #[test]
    fn headlight_is_brightest_at_the_centre() {
        let s = sphere_scene();
        let img = headlight(&s.input(None, None), &HeadlightParams::default()).unwrap();
        check_tones(&s, &img);
        let centre = s.tone_near(&img, sphere_point(&s, DVec3::Z));
        assert!(centre > 0.99, "centre {centre}");
        let (mut best, mut at) = (0.0f32, 0usize);
        for (i, &t) in img.tone.iter().enumerate() {
            if t > best {
                (best, at) = (t, i);
            }
        }
        let c = s.camera.project(DVec3::ZERO);
        let w = img.width as usize;
        let (x, y) = ((at % w) as f64 + 0.5, (at / w) as f64 + 0.5);
        assert!(
            (x - c.x).hypot(y - c.y) < 8.0,
            "brightest pixel {x},{y} vs centre {c}"
        );
        // (n·v)² at n·v = 0.6.
        let ring = s.tone_near(&img, sphere_point(&s, DVec3::new(0.8, 0.0, 0.6)));
        assert!((ring - 0.36).abs() < 0.03, "ring {ring}");
    }

    /// A tube of radius `r` and height 40 about z with a Gaussian groove at z = 20 (depth
    /// 0.6 mm, half-width 0.8 mm).
    fn grooved_tube(r: f64) -> crate::mesh::Mesh {
        let pts: Vec<DVec2> = (0..=400)
            .map(|i| {
                let z = i as f64 * 0.1;
                DVec2::new(r - 0.6 * (-((z - 20.0) / 0.8).powi(2)).exp(), z)
            })
            .collect();
        synth::revolve(&pts, &vec![240; pts.len()], false, &|_, _| false).mesh
    }

    #[test]
    fn a_groove_is_darker_than_the_wall_in_curvature_and_composite() {
        let s = Scene::new(grooved_tube(15.0), View::Front, 8.0, 1.0);
        let style = ShadeStyle::from_name("curvature").unwrap();
        let sigma = style.curvature_scale_mm(s.camera.px_per_mm).unwrap();
        assert_eq!(sigma, 0.5);
        let k = s.curvature(sigma);
        let img = shade(&s.input(Some(&k), None), &style, Light::default()).unwrap();
        check_tones(&s, &img);
        let groove = s.tone_near(&img, DVec3::new(0.0, -14.4, 20.0));
        let wall = s.tone_near(&img, DVec3::new(0.0, -15.0, 8.0));
        // The wall is convex with k1 = 1/15: ½ + ½ tanh(1/15).
        assert!((wall - 0.533).abs() < 0.02, "wall {wall}");
        assert!(groove < wall - 0.15, "groove {groove}");
        // Composite: the groove darkens the cartoon tone.
        let comp = CompositeParams::default();
        let img = composite(&s.input(Some(&k), None), &comp, Light::default()).unwrap();
        let toon = cartoon(&s.input(None, None), &comp.cartoon, Light::default()).unwrap();
        let (g, t) = (
            s.tone_near(&img, DVec3::new(0.0, -14.4, 20.0)),
            s.tone_near(&toon, DVec3::new(0.0, -14.4, 20.0)),
        );
        assert!(g < t - 0.25, "composite {g} cartoon {t}");
        let wall_c = s.tone_near(&img, DVec3::new(0.0, -15.0, 8.0));
        let wall_t = s.tone_near(&toon, DVec3::new(0.0, -15.0, 8.0));
        assert!(
            wall_c >= wall_t && wall_c - wall_t < 0.05,
            "{wall_c} {wall_t}"
        );
        // Missing curvature is an error, not a panic.
        assert!(matches!(
            curvature(&s.input(None, None), &CurvatureShadeParams::default()),
            Err(ShadeError::MissingCurvature { .. })
        ));
    }

    #[test]
    fn the_inside_of_an_open_tube_is_shaded_from_its_visible_side() {
        // An open tube seen from above: through the mouth one sees the inner face, whose
        // outward normals face away; it is concave from there.
        let mesh = synth::cylinder(10.0, 10.0, 160, 20, false);
        let s = Scene::new(
            mesh,
            View::Angle {
                azimuth_deg: 0.0,
                elevation_deg: 40.0,
            },
            8.0,
            1.0,
        );
        let k = s.curvature(0.5);
        let img = curvature(&s.input(Some(&k), None), &CurvatureShadeParams::default()).unwrap();
        let inner = s.tone_near(&img, DVec3::new(0.0, 10.0, 5.0)); // back wall, seen from inside
        let outer = s.tone_near(&img, DVec3::new(0.0, -10.0, 2.0)); // front wall, outside
        assert!(
            (inner - (1.0 - 0.5 * (1.0 + (0.1f32).tanh()))).abs() < 0.02,
            "{inner}"
        );
        assert!(
            (outer - 0.5 * (1.0 + (0.1f32).tanh())).abs() < 0.02,
            "{outer}"
        );
        // Headlight: the back wall's inside faces the viewer at n·v = cos 40°.
        let img = headlight(&s.input(None, None), &HeadlightParams::default()).unwrap();
        let t = s.tone_near(&img, DVec3::new(0.0, 10.0, 5.0));
        let want = (40f32.to_radians().cos()).powi(2);
        assert!((t - want).abs() < 0.03, "inside {t} want {want}");
    }

    /// A 40 × 40 mm plane with an isotropic relief of three sinusoids (λ = 4 mm, amplitude
    /// 0.15 mm each), spacing 0.25 mm.
    fn relief_plane() -> crate::mesh::Mesh {
        let n = 161usize;
        let k = TAU / 4.0;
        let mut positions = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f64 * 0.25 - 20.0, j as f64 * 0.25 - 20.0);
                let h: f64 = (0..3)
                    .map(|d| {
                        let a = d as f64 * TAU / 6.0 + 0.3;
                        (k * (x * a.cos() + y * a.sin())).sin()
                    })
                    .sum();
                positions.push(DVec3::new(x, y, 0.15 * h));
            }
        }
        let mut triangles = Vec::new();
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let v = |a: usize, b: usize| (b * n + a) as u32;
                triangles.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
                triangles.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
            }
        }
        crate::mesh::Mesh {
            positions,
            triangles,
            ..Default::default()
        }
    }

    /// Standard deviation of the tone over the pixels showing the central 20 × 20 mm.
    fn central_contrast(s: &Scene, img: &ToneImage) -> f64 {
        let w = img.width as usize;
        let mut v = Vec::new();
        for (i, &t) in img.tone.iter().enumerate() {
            if t.is_nan() {
                continue;
            }
            let p = s.camera.unproject(
                (i % w) as f64 + 0.5,
                (i / w) as f64 + 0.5,
                s.gbuf.depth[i] as f64,
            );
            if p.x.abs() < 10.0 && p.y.abs() < 10.0 {
                v.push(t as f64);
            }
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|t| (t - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    }

    fn rel_spread(c: &[f64]) -> (f64, f64) {
        let m = c.iter().sum::<f64>() / c.len() as f64;
        let sd = (c.iter().map(|x| (x - m).powi(2)).sum::<f64>() / c.len() as f64).sqrt();
        let (lo, hi) = c
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        (sd / m, (hi - lo) / m)
    }

    #[test]
    fn exaggerated_contrast_is_nearly_independent_of_the_light_azimuth() {
        let view = View::Angle {
            azimuth_deg: 0.0,
            elevation_deg: 50.0,
        };
        let s = Scene::new(relief_plane(), view, 6.0, 0.5);
        let p = ExaggeratedParams::default();
        let fields = exaggerated_normals(&s.mesh, &p).unwrap();
        let lambert = PhongParams {
            ambient: 0.0,
            diffuse: 1.0,
            specular: 0.0,
            shininess: 1.0,
        };
        let (mut ex, mut la) = (Vec::new(), Vec::new());
        for a in 0..8 {
            let light = Light {
                azimuth_deg: 45.0 * a as f64,
                elevation_deg: 30.0,
            };
            let img = exaggerated(&s.input(None, Some(&fields)), &p, light).unwrap();
            check_tones(&s, &img);
            ex.push(central_contrast(&s, &img));
            let img = phong(&s.input(None, None), &lambert, light).unwrap();
            la.push(central_contrast(&s, &img));
        }
        let (ex_sd, _) = rel_spread(&ex);
        let (la_sd, la_range) = rel_spread(&la);
        eprintln!(
            "exaggerated {ex:.4?} rel sd {ex_sd:.3}; lambert {la:.4?} rel sd {la_sd:.3} range {la_range:.3}"
        );
        assert!(ex.iter().all(|&c| c > 0.03), "visible contrast {ex:?}");
        assert!(ex_sd < 0.10, "exaggerated rel sd {ex_sd}");
        assert!(la_range > 0.5, "lambert rel range {la_range}");
    }

    #[test]
    fn multiscale_normals_are_incremental_and_exact_on_a_sphere() {
        let m = synth::icosphere(10.0, 4);
        let f = multiscale_normals(&m, &[0.0, 0.5, 1.0, 2.0]).unwrap();
        assert_eq!(f.len(), 4);
        for field in &f {
            for (n, p) in field.iter().zip(&m.positions) {
                assert!((*n - p.normalize()).length() < 2e-3);
            }
        }
        // On a relief the fields smooth progressively, and the incremental field agrees with
        // a direct diffusion to the same scale.
        let r = relief_plane();
        let f = multiscale_normals(&r, &[0.25, 0.5, 1.0]).unwrap();
        let direct = multiscale_normals(&r, &[1.0]).unwrap();
        let dev =
            |field: &Vec<DVec3>| field.iter().map(|n| 1.0 - n.z).sum::<f64>() / field.len() as f64;
        assert!(dev(&f[0]) > dev(&f[1]) && dev(&f[1]) > dev(&f[2]));
        let worst = f[2]
            .iter()
            .zip(&direct[0])
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        assert!(worst < 0.02, "incremental vs direct {worst}");
        assert!(multiscale_normals(&r, &[1.0, 0.5]).is_err());
    }

    #[test]
    fn styles_are_deterministic_across_thread_counts() {
        let s = Scene::new(grooved_tube(12.0), View::Front, 6.0, 1.0);
        let k = s.curvature(0.5);
        let ep = ExaggeratedParams {
            levels: 3,
            ..Default::default()
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let fields = exaggerated_normals(&s.mesh, &ep).unwrap();
                let mut out = Vec::new();
                for name in ShadeStyle::NAMES {
                    let st = match ShadeStyle::from_name(name).unwrap() {
                        ShadeStyle::Exaggerated(_) => ShadeStyle::Exaggerated(ep),
                        other => other,
                    };
                    let img =
                        shade(&s.input(Some(&k), Some(&fields)), &st, Light::default()).unwrap();
                    out.push(img.tone.iter().map(|t| t.to_bits()).collect::<Vec<u32>>());
                }
                out
            })
        };
        let one = run(1);
        assert_eq!(one, run(3));
        assert_eq!(one, run(2));
    }

    #[test]
    fn styles_serialise_with_defaults() {
        let st: ShadeStyle = serde_json::from_str(r#"{"style": "cartoon", "fill": 0.3}"#).unwrap();
        assert_eq!(
            st,
            ShadeStyle::Cartoon(CartoonParams {
                fill: 0.3,
                ..Default::default()
            })
        );
        for name in ShadeStyle::NAMES {
            let st = ShadeStyle::from_name(name).unwrap();
            assert_eq!(st.name(), name);
            let j = serde_json::to_string(&st).unwrap();
            let back: ShadeStyle = serde_json::from_str(&j).unwrap();
            assert_eq!(back, st);
            let bare: ShadeStyle =
                serde_json::from_str(&format!(r#"{{"style": "{name}"}}"#)).unwrap();
            assert_eq!(bare, st);
        }
        assert_eq!(ShadeStyle::default().name(), "composite");
        assert!(ShadeStyle::from_name("watercolour").is_none());
        let s = sphere_scene();
        let bad = CartoonParams {
            levels: 1,
            ..Default::default()
        };
        assert!(cartoon(&s.input(None, None), &bad, Light::default()).is_err());
    }

    /// Renders every style of a sample vessel to /tmp for looking at (not run by default).
    #[test]
    #[ignore]
    fn write_style_images() {
        let finds = synth::sample_finds();
        let find = finds[0].ideal();
        let mut mesh = find.generate().unwrap().mesh;
        synth::add_normal_noise(&mut mesh, 0.03, 7);
        let s = Scene::new(mesh, View::Front, 5.0, 2.0);
        let style = ShadeStyle::default();
        let k = s.curvature(style.curvature_scale_mm(s.camera.px_per_mm).unwrap());
        let ep = ExaggeratedParams::default();
        let fields = exaggerated_normals(&s.mesh, &ep).unwrap();
        for name in ShadeStyle::NAMES {
            let st = ShadeStyle::from_name(name).unwrap();
            let mut img = shade(&s.input(Some(&k), Some(&fields)), &st, Light::default()).unwrap();
            let mask = crate::render::lines::line_mask(
                &s.gbuf,
                &s.camera,
                &s.screen,
                &s.mesh,
                &crate::render::lines::LineParams::default(),
            )
            .unwrap();
            crate::render::lines::apply_mask(&mut img, &mask).unwrap();
            write_png(&img, &format!("/tmp/sherd_style_{name}.png"));
        }
    }
}
