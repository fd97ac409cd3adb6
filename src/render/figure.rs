//! One figure: a scene drawn in one style from one view at one scale, with its parameters
//! recorded, encoded as PNG or SVG.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::bvh::Bvh;
use super::camera::{Camera, CameraError, Scale, View};
use super::hatch::{self, HatchParams, PrincipalFieldParams, StippleParams, VectorDrawing};
use super::lines::{LineParams, apply_mask, line_mask};
use super::occlusion::{self, OcclusionParams};
use super::outline::{self, Loop};
use super::output::{self, Background, Bilevel, OutputError, PngOptions};
use super::raster::{self, GBuffer, NO_TRIANGLE};
use super::scene::Scene;
use super::shade::{self, CartoonParams, CompositeParams, ShadeInput, ShadeStyle};
use super::{Light, ToneImage};
use crate::mesh::Mesh;
use crate::mesh::curvature::{
    Curvature, CurvatureParams, multiscale_normals, principal_curvatures,
};
use crate::mesh::normals::vertex_normals;

/// The method name recorded with every figure.
pub const METHOD: &str = "sherd.render/1";

/// The documentation styles (see each module for the method).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    /// Lambert plus a Blinn–Phong highlight.
    Phong,
    /// A smooth gradient from the lit pole to the opposite pole.
    Diffuse,
    /// Squared diffuse from the viewer.
    Headlight,
    /// A key light and a weaker light from the opposite side, in a few tones.
    Cartoon,
    /// Multi-scale exaggerated shading (Rusinkiewicz, Burns & DeCarlo 2006).
    Exaggerated,
    /// The first principal curvature on a grey base: concave darker, convex brighter.
    Curvature,
    /// Cartoon combined with curvature: the documentation default.
    Composite,
    /// Ambient occlusion (sky light) by ray casting.
    Occlusion,
    /// Weighted Voronoi stippling of the composite tone (vector).
    Stipple,
    /// Image-space hatching of the composite tone (vector).
    Hatch,
    /// Hatching along the principal curvature directions (vector).
    HatchPrincipal,
}

/// Every style, in the order of the documentation.
pub const STYLES: [Style; 11] = [
    Style::Phong,
    Style::Diffuse,
    Style::Headlight,
    Style::Cartoon,
    Style::Exaggerated,
    Style::Curvature,
    Style::Composite,
    Style::Occlusion,
    Style::Stipple,
    Style::Hatch,
    Style::HatchPrincipal,
];

impl Style {
    /// The name on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            Style::Phong => "phong",
            Style::Diffuse => "diffuse",
            Style::Headlight => "headlight",
            Style::Cartoon => "cartoon",
            Style::Exaggerated => "exaggerated",
            Style::Curvature => "curvature",
            Style::Composite => "composite",
            Style::Occlusion => "occlusion",
            Style::Stipple => "stipple",
            Style::Hatch => "hatch",
            Style::HatchPrincipal => "hatch_principal",
        }
    }

    /// Parse a style name (`hatch-principal` also accepted).
    pub fn parse(s: &str) -> Option<Style> {
        let s = s.trim().to_ascii_lowercase().replace('-', "_");
        STYLES.into_iter().find(|st| st.name() == s)
    }

    /// Stippling and hatching: drawn as vector strokes and dots.
    pub fn is_vector(self) -> bool {
        matches!(self, Style::Stipple | Style::Hatch | Style::HatchPrincipal)
    }
}

/// Errors of rendering.
#[derive(Debug, Error)]
pub enum RenderError {
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("a point cloud has no surface to draw (it has no faces)")]
    NoFaces,
    #[error("invalid parameter {name} = {value}: {reason}")]
    Parameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("{0}")]
    Style(String),
}

/// The file formats of figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// 8-bit grey (or 1-bit) PNG with the resolution in pHYs.
    Png,
    /// SVG true to scale (mm): vector strokes, dots and outline for the vector styles, the
    /// raster image embedded for the others.
    Svg,
}

impl Format {
    /// The format named by a file's extension (`.png`, `.svg`).
    pub fn from_path(path: &std::path::Path) -> Option<Format> {
        match path
            .extension()?
            .to_string_lossy()
            .to_ascii_lowercase()
            .as_str()
        {
            "png" => Some(Format::Png),
            "svg" => Some(Format::Svg),
            _ => None,
        }
    }

    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// Everything a figure is made with (recorded with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderParams {
    pub style: Style,
    pub view: View,
    pub scale: Scale,
    /// Where the light comes from (shaded styles and the occlusion style's key light).
    pub light: Light,
    /// Blank border around the object (mm).
    pub margin_mm: f64,
    pub background: Background,
    pub bilevel: Bilevel,
    /// Silhouettes (inside the object, on by default) and creases (off by default).
    pub lines: LineParams,
    /// Smoothing scale σ (mm) of the shading normals, so that scan noise and facets below it
    /// do not fray the tone (0: the raw one-ring normals). `None`: the larger of 0.5 mm and
    /// the mesh's mean edge length (resolved to its value in the recorded parameters).
    pub normal_scale_mm: Option<f64>,
    /// Reconstructed (hole-filled) surface is drawn lighter: its darkness `1 − tone` is
    /// multiplied by this factor in [0, 1] (1: not distinguished).
    pub filled_darkness: f64,
    /// The shading style with its parameters: the figure's tone for the shaded styles, the
    /// tone that the stipples and hatches follow for the vector styles.
    pub shade: Option<ShadeStyle>,
    pub occlusion: Option<OcclusionParams>,
    pub stipple: Option<StippleParams>,
    pub hatch: Option<HatchParams>,
    /// The principal direction field of `hatch_principal`.
    pub principal: Option<PrincipalFieldParams>,
    /// Smoothing scale (mm) of the curvature whose principal directions `hatch_principal`
    /// follows: the scale of the vessel's form, not of its decoration.
    pub direction_scale_mm: Option<f64>,
    /// Cut away everything nearer the viewer than this depth (mm along the view direction,
    /// measured from the object frame's origin): the front view with `Some(0.0)` shows a
    /// vessel's far half from the inside, the view beyond the section of a vessel drawing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_front_mm: Option<f64>,
}

impl Default for RenderParams {
    /// The documentation default: composite, front view, 1:1 at 600 dpi.
    fn default() -> RenderParams {
        RenderParams::for_style(Style::Composite)
    }
}

impl RenderParams {
    /// The defaults of `style`: front view, 1:1 at 600 dpi, light from the upper left,
    /// white background, silhouettes 0.3 mm, reconstructed surface at 40 % darkness.
    pub fn for_style(style: Style) -> RenderParams {
        let shade = match style {
            Style::Occlusion => None,
            // the tone stipples and hatches follow: the composite with a softer, lighter
            // cartoon (five tones, wide steps, white highlights), so dot and line density
            // change gradually and the lit parts stay open
            s if s.is_vector() => Some(ShadeStyle::Composite(CompositeParams {
                cartoon: CartoonParams {
                    levels: 5,
                    step_width: 0.12,
                    dark: 0.3,
                    light: 1.0,
                    ..CartoonParams::default()
                },
                ..CompositeParams::default()
            })),
            s => ShadeStyle::from_name(s.name()),
        };
        RenderParams {
            style,
            view: View::Front,
            scale: Scale::default(),
            light: Light::default(),
            margin_mm: 2.0,
            background: Background::White,
            bilevel: Bilevel::Off,
            lines: LineParams::default(),
            normal_scale_mm: None,
            filled_darkness: 0.4,
            shade,
            occlusion: (style == Style::Occlusion).then(OcclusionParams::default),
            stipple: (style == Style::Stipple).then(StippleParams::default),
            hatch: matches!(style, Style::Hatch | Style::HatchPrincipal).then(HatchParams::default),
            principal: (style == Style::HatchPrincipal).then(PrincipalFieldParams::default),
            direction_scale_mm: (style == Style::HatchPrincipal).then_some(2.0),
            clip_front_mm: None,
        }
    }

    /// Silhouette width in mm; 0 turns silhouettes off.
    pub fn set_silhouette_mm(&mut self, width_mm: f64) {
        if width_mm == 0.0 {
            self.lines.silhouette.enabled = false;
        } else {
            self.lines.silhouette.enabled = true;
            self.lines.silhouette.width_mm = width_mm;
        }
    }

    /// Draw creases above `angle_deg`.
    pub fn set_creases(&mut self, angle_deg: Option<f64>) {
        if let Some(a) = angle_deg {
            self.lines.crease.enabled = true;
            self.lines.crease.angle_deg = a;
        }
    }

    /// The smoothing scale of the curvature of the `curvature` and `composite` tones.
    pub fn set_curvature_scale_mm(&mut self, scale_mm: f64) {
        match &mut self.shade {
            Some(ShadeStyle::Curvature(c)) => c.scale_mm = scale_mm,
            Some(ShadeStyle::Composite(c)) => c.curvature.scale_mm = scale_mm,
            _ => {}
        }
    }

    /// Check the parameters that are this module's own (the styles check theirs).
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |name, value, reason| {
            Err(RenderError::Parameter {
                name,
                value,
                reason,
            })
        };
        let px = self.scale.px_per_mm();
        if !(px > 0.0 && px.is_finite()) {
            return bad("px_per_mm", px, "must be a positive number");
        }
        if !(self.margin_mm >= 0.0 && self.margin_mm.is_finite()) {
            return bad("margin_mm", self.margin_mm, "must be ≥ 0 mm");
        }
        if let Some(n) = self.normal_scale_mm
            && !(n >= 0.0 && n.is_finite())
        {
            return bad("normal_scale_mm", n, "must be ≥ 0 mm");
        }
        if !(0.0..=1.0).contains(&self.filled_darkness) {
            return bad(
                "filled_darkness",
                self.filled_darkness,
                "must be within 0..1",
            );
        }
        let s = &self.lines.silhouette;
        if s.enabled && !(s.width_mm > 0.0 && s.width_mm.is_finite()) {
            return bad(
                "silhouette_mm",
                s.width_mm,
                "must be a positive width in mm (0 turns silhouettes off)",
            );
        }
        let c = &self.lines.crease;
        if c.enabled && !(c.angle_deg > 0.0 && c.angle_deg < 180.0) {
            return bad(
                "creases",
                c.angle_deg,
                "must be an angle between 0 and 180 degrees",
            );
        }
        if let Some(d) = self.clip_front_mm
            && !d.is_finite()
        {
            return bad("clip_front_mm", d, "must be a finite depth in mm");
        }
        if let Some(d) = self.direction_scale_mm
            && !(d > 0.0 && d.is_finite())
        {
            return bad("direction_scale_mm", d, "must be a positive scale in mm");
        }
        if self.bilevel != Bilevel::Off && self.background == Background::Transparent {
            return Err(RenderError::Output(OutputError::BilevelTransparent));
        }
        Ok(())
    }
}

/// A drawn figure, ready to encode.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The figure as tones (background NaN), lines drawn in.
    pub image: ToneImage,
    /// The vector strokes and dots of the vector styles.
    pub vector: Option<VectorDrawing>,
    /// The object's outline (pixel coordinates) for vector silhouettes.
    pub outline: Vec<Loop>,
    pub camera: Camera,
    /// The parameters as used, with every default resolved to its value (mm).
    pub resolved: RenderParams,
}

/// View-independent data of one scene that several figures share: normals, curvature per
/// scale, multi-scale normals, the BVH. Filled on first use; valid for one scene only.
#[derive(Default)]
pub struct RenderCache {
    normals: Vec<(f64, Vec<DVec3>)>,
    curvature: Vec<(f64, Curvature)>,
    scale_normals: Vec<(Vec<f64>, Vec<Vec<DVec3>>)>,
    bvh: Option<Bvh>,
}

impl RenderCache {
    /// An empty cache.
    pub fn new() -> RenderCache {
        RenderCache::default()
    }

    /// Unit vertex normals smoothed at `scale_mm` (0: the one-ring normals of Max 1999).
    pub fn normals(&mut self, mesh: &Mesh, scale_mm: f64) -> Result<&[DVec3], RenderError> {
        let k = self.normals_index(mesh, scale_mm)?;
        Ok(&self.normals[k].1)
    }

    fn normals_index(&mut self, mesh: &Mesh, scale_mm: f64) -> Result<usize, RenderError> {
        if let Some(k) = self.normals.iter().position(|(s, _)| *s == scale_mm) {
            return Ok(k);
        }
        let n = if scale_mm > 0.0 {
            multiscale_normals(mesh, &[scale_mm])
                .map_err(|e| RenderError::Style(e.to_string()))?
                .pop()
                .unwrap_or_else(|| vertex_normals(mesh))
        } else {
            vertex_normals(mesh)
        };
        self.normals.push((scale_mm, n));
        Ok(self.normals.len() - 1)
    }

    /// Principal curvatures at the smoothing scale `scale_mm`.
    pub fn curvature(&mut self, mesh: &Mesh, scale_mm: f64) -> Result<&Curvature, RenderError> {
        let k = self.curvature_index(mesh, scale_mm)?;
        Ok(&self.curvature[k].1)
    }

    fn curvature_index(&mut self, mesh: &Mesh, scale_mm: f64) -> Result<usize, RenderError> {
        if let Some(k) = self.curvature.iter().position(|(s, _)| *s == scale_mm) {
            return Ok(k);
        }
        let c = principal_curvatures(
            mesh,
            &CurvatureParams {
                scale_mm: Some(scale_mm),
            },
        )
        .map_err(|e| RenderError::Style(e.to_string()))?;
        self.curvature.push((scale_mm, c));
        Ok(self.curvature.len() - 1)
    }

    /// Normals at each of `scales_mm`.
    pub fn scale_normals(
        &mut self,
        mesh: &Mesh,
        scales_mm: &[f64],
    ) -> Result<&[Vec<DVec3>], RenderError> {
        let k = self.scale_normals_index(mesh, scales_mm)?;
        Ok(&self.scale_normals[k].1)
    }

    fn scale_normals_index(
        &mut self,
        mesh: &Mesh,
        scales_mm: &[f64],
    ) -> Result<usize, RenderError> {
        if let Some(k) = self.scale_normals.iter().position(|(s, _)| s == scales_mm) {
            return Ok(k);
        }
        let n =
            multiscale_normals(mesh, scales_mm).map_err(|e| RenderError::Style(e.to_string()))?;
        self.scale_normals.push((scales_mm.to_vec(), n));
        Ok(self.scale_normals.len() - 1)
    }

    /// The BVH of the mesh's triangles.
    pub fn bvh(&mut self, mesh: &Mesh) -> Result<&Bvh, RenderError> {
        if self.bvh.is_none() {
            self.bvh = Some(
                Bvh::build(&mesh.positions, &mesh.triangles)
                    .map_err(|e| RenderError::Style(e.to_string()))?,
            );
        }
        match &self.bvh {
            Some(b) => Ok(b),
            None => Err(RenderError::Style("no BVH".into())),
        }
    }
}

/// Mean edge length of the mesh (mm), each interior edge counted twice.
fn mean_edge_mm(mesh: &Mesh) -> f64 {
    let p = &mesh.positions;
    // fixed chunks summed in order: the same value for any number of threads
    let parts: Vec<(f64, usize)> = mesh
        .triangles
        .par_chunks(4096)
        .map(|chunk| {
            let mut acc = (0.0, 0usize);
            for t in chunk {
                let [a, b, c] = t.map(|i| p.get(i as usize).copied().unwrap_or(DVec3::ZERO));
                let s = a.distance(b) + b.distance(c) + c.distance(a);
                if s.is_finite() {
                    acc = (acc.0 + s, acc.1 + 3);
                }
            }
            acc
        })
        .collect();
    let (sum, n) = parts
        .iter()
        .fold((0.0, 0usize), |x, y| (x.0 + y.0, x.1 + y.1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// Per-pixel flags of pixels showing reconstructed surface.
fn filled_pixels(gbuf: &GBuffer, filled: &[bool]) -> Vec<bool> {
    gbuf.tri
        .par_iter()
        .map(|&t| t != NO_TRIANGLE && filled.get(t as usize).copied().unwrap_or(false))
        .collect()
}

/// Draw `scene` with `params` (see the module documentation of [`crate::render`]).
pub fn render(scene: &Scene, params: &RenderParams) -> Result<Figure, RenderError> {
    render_cached(scene, params, &mut RenderCache::new())
}

/// [`render`] with the view-independent data of the scene taken from (and added to) `cache`.
pub fn render_cached(
    scene: &Scene,
    params: &RenderParams,
    cache: &mut RenderCache,
) -> Result<Figure, RenderError> {
    render_with_camera(scene, params, None, cache)
}

/// [`render_cached`] through a given camera (`None`: fitted to the mesh with the margin), so
/// that several figures of one object share one pixel grid (the halves of a vessel drawing).
/// The camera's scale must be the one of `params`.
pub fn render_with_camera(
    scene: &Scene,
    params: &RenderParams,
    camera: Option<Camera>,
    cache: &mut RenderCache,
) -> Result<Figure, RenderError> {
    params.validate()?;
    let mesh = &scene.mesh;
    if mesh.triangles.is_empty() {
        return Err(RenderError::NoFaces);
    }
    let mut resolved = params.clone();
    let px = params.scale.px_per_mm();
    let camera = match camera {
        Some(c) => c,
        None => Camera::fit(&mesh.positions, params.view, px, params.margin_mm)?,
    };
    let screen: Vec<DVec3> = mesh
        .positions
        .par_iter()
        .with_min_len(4096)
        .map(|&p| camera.project(p))
        .collect();
    let mut gbuf = GBuffer::empty(0, 0);
    let near = params.clip_front_mm.map_or(f32::NEG_INFINITY, |d| d as f32);
    raster::rasterize_beyond_into(
        &mut gbuf,
        &screen,
        &mesh.triangles,
        camera.width,
        camera.height,
        near,
    );
    let style_err = |e: &dyn std::fmt::Display| RenderError::Style(e.to_string());
    let normal_scale = params
        .normal_scale_mm
        .unwrap_or_else(|| mean_edge_mm(mesh).max(0.5));
    resolved.normal_scale_mm = Some(normal_scale);
    // the view-independent data, computed once per scene
    let ni = cache.normals_index(mesh, normal_scale)?;
    let shade_curvature = match (&params.shade, params.style) {
        (Some(style), st) if st != Style::Occlusion => style.curvature_scale_mm(px),
        _ => None,
    };
    let ci = match shade_curvature {
        Some(sc) => {
            resolved.set_curvature_scale_mm(sc);
            Some(cache.curvature_index(mesh, sc)?)
        }
        None => None,
    };
    let si = match (&params.shade, params.style) {
        (Some(style), st) if st != Style::Occlusion => match style.normal_scales_mm() {
            Some(scales) => Some(cache.scale_normals_index(mesh, &scales)?),
            None => None,
        },
        _ => None,
    };
    let di = if params.style == Style::HatchPrincipal {
        let sd = params.direction_scale_mm.unwrap_or(2.0);
        resolved.direction_scale_mm = Some(sd);
        Some(cache.curvature_index(mesh, sd)?)
    } else {
        None
    };
    if params.style == Style::Occlusion {
        cache.bvh(mesh)?;
    }
    let cache: &RenderCache = cache;
    let normals = &cache.normals[ni].1;

    // the tone of the shaded styles (and the tone the vector styles follow)
    let mut tone = match (&params.shade, params.style) {
        (_, Style::Occlusion) => {
            let mut occ = params.occlusion.unwrap_or_default();
            occ.light = params.light;
            let occ = occ.resolved(mesh).map_err(|e| style_err(&e))?;
            resolved.occlusion = Some(occ);
            let Some(bvh) = &cache.bvh else {
                return Err(RenderError::Style("no BVH".into()));
            };
            occlusion::occlusion(&camera, &gbuf, &screen, mesh, normals, bvh, &occ)
                .map_err(|e| style_err(&e))?
        }
        (Some(style), _) => {
            let input = ShadeInput {
                camera: &camera,
                gbuf: &gbuf,
                screen: &screen,
                mesh,
                normals,
                curvature: ci.map(|k| &cache.curvature[k].1),
                scale_normals: si.map(|k| cache.scale_normals[k].1.as_slice()),
            };
            shade::shade(&input, style, params.light).map_err(|e| style_err(&e))?
        }
        (None, s) => {
            return Err(RenderError::Style(format!(
                "the {} style needs shading parameters",
                s.name()
            )));
        }
    };

    // reconstructed surface: lighter
    if !scene.filled.is_empty() && params.filled_darkness < 1.0 {
        let f = filled_pixels(&gbuf, &scene.filled);
        let k = params.filled_darkness as f32;
        tone.tone
            .par_iter_mut()
            .zip(f.par_iter())
            .filter(|(_, f)| **f)
            .for_each(|(t, _)| *t = 1.0 - (1.0 - *t) * k);
    }

    let lines =
        line_mask(&gbuf, &camera, &screen, mesh, &params.lines).map_err(|e| style_err(&e))?;
    let mut vector = None;
    let mut outline = Vec::new();
    if params.style.is_vector() {
        let covered: Vec<bool> = gbuf.tri.par_iter().map(|&t| t != NO_TRIANGLE).collect();
        let drawing = match params.style {
            Style::Stipple => {
                let sp = params.stipple.unwrap_or_default();
                hatch::stipple(&tone, px, &sp).map_err(|e| style_err(&e))?
            }
            Style::Hatch => {
                let hp = params.hatch.unwrap_or_default();
                hatch::hatch(&tone, px, None, &hp).map_err(|e| style_err(&e))?
            }
            _ => {
                let hp = params.hatch.unwrap_or_default();
                let fp = params.principal.unwrap_or_default();
                let Some(c) = di.map(|k| &cache.curvature[k].1) else {
                    return Err(RenderError::Style("no direction field".into()));
                };
                hatch::hatch_principal(mesh, &camera, &gbuf, c, &tone, &fp, &hp)
                    .map_err(|e| style_err(&e))?
            }
        };
        let mut ink = drawing.rasterize();
        for (i, t) in ink.tone.iter_mut().enumerate() {
            if !covered[i] && *t >= 1.0 {
                *t = f32::NAN;
            }
        }
        tone = ink;
        if params.lines.silhouette.enabled {
            outline = outline::trace(&covered, camera.width, camera.height, 0.4);
        }
        vector = Some(drawing);
    }
    apply_mask(&mut tone, &lines).map_err(|e| style_err(&e))?;
    Ok(Figure {
        image: tone,
        vector,
        outline,
        camera,
        resolved,
    })
}

/// Encode a figure. `provenance` (JSON) is stored in the file: a `tEXt` chunk of the PNG, the
/// `<metadata>` of the SVG.
pub fn encode(
    fig: &Figure,
    params: &RenderParams,
    format: Format,
    provenance: &serde_json::Value,
) -> Result<Vec<u8>, RenderError> {
    let dpi = params.scale.dpi();
    let png = |text: Vec<(String, String)>| {
        output::encode_png(
            &fig.image,
            &PngOptions {
                dpi,
                background: params.background,
                bilevel: params.bilevel,
                text,
            },
        )
    };
    let software = format!("sherd {}", crate::VERSION);
    let meta = provenance.to_string();
    match format {
        Format::Png => Ok(png(vec![
            ("Software".into(), software),
            ("sherd:provenance".into(), meta),
        ])?),
        Format::Svg => {
            let title = format!("{} {}", params.style.name(), params.view.name());
            let mut svg = match &fig.vector {
                Some(d) => {
                    let bg = (params.background == Background::White).then_some([255u8, 255, 255]);
                    d.to_svg(bg)
                }
                None => output::svg_with_png(
                    &png(vec![("Software".into(), software.clone())])?,
                    fig.camera.width,
                    fig.camera.height,
                    fig.camera.px_per_mm,
                    &title,
                ),
            };
            let mut extra = format!(
                "<metadata id=\"sherd-provenance\">{}</metadata>\n",
                output::xml_escape(&meta)
            );
            if fig.vector.is_some() && !fig.outline.is_empty() {
                // the silhouette inside the object: a stroke of twice the width, clipped to
                // the outline
                let d = outline::svg_path(&fig.outline);
                let w = params.lines.silhouette.width_mm * fig.camera.px_per_mm * 2.0;
                extra.push_str(&format!(
                    "<clipPath id=\"object\"><path d=\"{d}\" clip-rule=\"evenodd\"/></clipPath>\n<path d=\"{d}\" fill=\"none\" stroke=\"black\" stroke-width=\"{w:.3}\" stroke-linejoin=\"round\" clip-path=\"url(#object)\"/>\n"
                ));
            }
            match svg.rfind("</svg>") {
                Some(at) => svg.insert_str(at, &extra),
                None => svg.push_str(&extra),
            }
            Ok(svg.into_bytes())
        }
    }
}
