//! Publication figures of finds and scan files: vessel drawings and plates, plane sections,
//! unrollings and completed profiles, written as PNG, SVG or PDF and, for finds of an archive,
//! stored under `figures/` with a catalogue row and their provenance.
//!
//! A [`Subject`] is one find (or one scan file) read, checked against its sha256 and measured
//! (a stale stored measurement of a find is brought up to date first), in its vessel frame.
//! The functions here put the geometry ([`crate::vessel`]), the renderer ([`crate::render`])
//! and the page layout ([`crate::plate`]) together; no algorithm lives here.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use crate::catalogue::{
    Archive, CatalogueError, NewFigure, NewProfile, record_figure, record_job,
    replace_derived_profile,
};
use crate::mesh::Units;
use crate::mesh::io::{self as meshio, LoadError, LoadOptions};
use crate::mesh::prepare::Prepared;
use crate::pipeline::{
    self, MeasurePlan, PipelineError, compute_measure_prepared, plan_measure, sha256_hex,
    store_measure,
};
use crate::plate::drawing::{DrawingKind, SectionProfile};
use crate::plate::layout::{self, FindHeader, PlateFind, PlateInfo, PlateParams, UnrollPart};
use crate::plate::page::{Page, PlateError};
use crate::plate::section::{SectionParams, SectionSummary, section_drawing};
use crate::render::ToneImage;
use crate::render::camera::Scale;
use crate::render::figure::{self, RenderCache, RenderError, RenderParams};
use crate::render::output::write_atomic;
use crate::render::scene::{Scene, UpAxis};
use crate::render::unroll::{self, Developed, UnrollError, UnrollParams};
use crate::vessel::analyze::{self, Analysis, AnalysisParams, AnalyzeError, Shape};
use crate::vessel::complete::{
    self, CaliperReading, CompleteError, CompleteParams, CompletedProfile,
};
use crate::vessel::reconstruct::{self, ReconstructError, ReconstructParams};

/// Errors of publishing; each names the find or file concerned.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    Catalogue(#[from] CatalogueError),
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error("{what}: {error}")]
    Analyze { what: String, error: AnalyzeError },
    #[error("{what}: {error}")]
    Plate { what: String, error: PlateError },
    #[error("{what}: {error}")]
    Render { what: String, error: RenderError },
    #[error("{what}: {error}")]
    Unroll { what: String, error: UnrollError },
    #[error("{what}: {error}")]
    Complete { what: String, error: CompleteError },
    #[error("{what}: {error}")]
    Reconstruct {
        what: String,
        error: ReconstructError,
    },
    #[error("{what}: {reason}")]
    Unsuitable { what: String, reason: String },
    #[error("{}: {reason}", path.display())]
    Output { path: PathBuf, reason: String },
}

/// The file formats of pages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PageFormat {
    Png,
    Svg,
    Pdf,
}

impl PageFormat {
    /// From a file name's extension (`.png`, `.svg`, `.pdf`).
    pub fn from_path(path: &Path) -> Option<PageFormat> {
        match path
            .extension()?
            .to_string_lossy()
            .to_ascii_lowercase()
            .as_str()
        {
            "png" => Some(PageFormat::Png),
            "svg" => Some(PageFormat::Svg),
            "pdf" => Some(PageFormat::Pdf),
            _ => None,
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            PageFormat::Png => "png",
            PageFormat::Svg => "svg",
            PageFormat::Pdf => "pdf",
        }
    }
}

/// Encode a page (`px_per_mm` for the raster format).
pub fn encode_page(page: &Page, format: PageFormat, px_per_mm: f64) -> Result<Vec<u8>, PlateError> {
    match format {
        PageFormat::Png => crate::plate::png::to_png(page, px_per_mm),
        PageFormat::Svg => crate::plate::svg::to_svg(page).map(String::into_bytes),
        PageFormat::Pdf => crate::plate::pdf::to_pdf(page),
    }
}

/// One find or scan file, read, measured and placed in its vessel frame.
#[derive(Debug, Clone)]
pub struct Subject {
    pub header: FindHeader,
    pub find_id: Option<i64>,
    pub scan_id: Option<i64>,
    /// What the messages name: the file, or the find's inventory number.
    pub source: String,
    pub input_sha256: String,
    pub analysis: Analysis,
    /// The prepared mesh in scan coordinates (mm) with its filled faces.
    pub prepared: Prepared,
    /// The mesh in its vessel frame (or the scan's frame for other finds).
    pub scene: Scene,
    /// The find's stored caliper readings.
    pub calipers: Vec<CaliperReading>,
}

/// A scan file as a subject (`units` as given or guessed, `up` for finds that are not
/// vessels).
pub fn subject_from_file(
    path: &Path,
    units: Option<Units>,
    up: Option<UpAxis>,
) -> Result<Subject, PublishError> {
    let scan = meshio::load(path, &LoadOptions { units })?;
    let source = path.display().to_string();
    let (analysis, prepared) = analyze::analyze_prepared(&scan.mesh, &AnalysisParams::default())
        .map_err(|error| PublishError::Analyze {
            what: source.clone(),
            error,
        })?;
    let Some(prepared) = prepared else {
        return Err(PublishError::Unsuitable {
            what: source,
            reason: "a point cloud has no surface to draw".into(),
        });
    };
    let up = up.unwrap_or_else(|| UpAxis::for_file(path));
    let scene = Scene::from_analysis(&prepared.mesh, prepared.filled.clone(), &analysis, up);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(Subject {
        header: FindHeader {
            inventory_no: stem,
            ..FindHeader::default()
        },
        find_id: None,
        scan_id: None,
        source,
        input_sha256: scan.sha256,
        analysis,
        prepared,
        scene,
        calipers: Vec::new(),
    })
}

/// A find of the archive as a subject: its current scan read and checked, its measurement
/// brought up to date (stored) when stale.
pub fn subject_from_find(
    archive: &mut Archive,
    find_id: i64,
    up: Option<UpAxis>,
    measure: &AnalysisParams,
) -> Result<Subject, PublishError> {
    let detail = archive.find_detail(find_id)?;
    let meta = detail.meta;
    let inventory_no = meta.inventory_no.clone();
    let (scan, path, stale) = match plan_measure(archive, find_id, measure, false)? {
        MeasurePlan::NoScan => {
            return Err(PipelineError::NoScan { inventory_no }.into());
        }
        MeasurePlan::Measure { scan, path } => (*scan, path, true),
        MeasurePlan::UpToDate => {
            let Some(scan) = archive.scans_of(find_id)?.into_iter().next() else {
                return Err(PipelineError::NoScan { inventory_no }.into());
            };
            let path = archive.root().join(&scan.file);
            (scan, path, false)
        }
    };
    let (measured, prepared) = compute_measure_prepared(&scan, &path, measure)?;
    if stale {
        store_measure(archive, find_id, &scan, &measured, measure)?;
    }
    let Some(prepared) = prepared else {
        return Err(PublishError::Unsuitable {
            what: inventory_no,
            reason: "a point cloud has no surface to draw".into(),
        });
    };
    let up = up.unwrap_or_else(|| UpAxis::for_file(Path::new(&format!("x.{}", scan.format))));
    let scene = Scene::from_analysis(
        &prepared.mesh,
        prepared.filled.clone(),
        &measured.analysis,
        up,
    );
    let calipers = archive
        .calipers_of(find_id)?
        .into_iter()
        .map(|(z_mm, thickness_mm)| CaliperReading { z_mm, thickness_mm })
        .collect();
    Ok(Subject {
        header: FindHeader {
            inventory_no: meta.inventory_no,
            site: meta.site.unwrap_or_default(),
            context: meta.context.unwrap_or_default(),
            period: meta.period.unwrap_or_default(),
            object_type: meta.object_type.unwrap_or_default(),
        },
        find_id: Some(find_id),
        scan_id: Some(scan.id),
        source: inventory_no,
        input_sha256: scan.sha256,
        analysis: measured.analysis,
        prepared,
        scene,
        calipers,
    })
}

/// How the inner wall is completed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CompletionRequest {
    /// A constant wall thickness (mm) given by the user.
    pub thickness_mm: Option<f64>,
    /// Caliper readings for this run (None: the find's stored ones).
    pub calipers: Option<Vec<CaliperReading>>,
}

/// The profile with its inner wall completed where it was not scanned (`Ok(None)` for a find
/// without a profile). A profile without any inner wall and no thickness to offset by stays
/// as it is, with the reason in the second value.
pub fn completion(
    subject: &Subject,
    req: &CompletionRequest,
) -> Result<(Option<CompletedProfile>, Option<String>), PublishError> {
    let Some(p) = &subject.analysis.profile else {
        return Ok((None, None));
    };
    let params = CompleteParams {
        thickness_mm: req.thickness_mm,
        calipers: req
            .calipers
            .clone()
            .unwrap_or_else(|| subject.calipers.clone()),
        ..CompleteParams::default()
    };
    match complete::complete_profile(&p.outer, &p.inner, &params) {
        Ok(c) => Ok((Some(c), None)),
        Err(e @ CompleteError::NeedsThickness { .. }) => Ok((None, Some(e.to_string()))),
        Err(error) => Err(PublishError::Complete {
            what: subject.source.clone(),
            error,
        }),
    }
}

/// Store a completed profile of a find (kind `completed`, flags per point).
pub fn store_completion(
    archive: &mut Archive,
    subject: &Subject,
    c: &CompletedProfile,
) -> Result<(), PublishError> {
    let Some(find_id) = subject.find_id else {
        return Ok(());
    };
    let o = &subject.analysis.orientation;
    let frame = json!({
        "frame": "vessel frame: z along the axis from base to mouth, z = 0 on the base plane, r = distance from the axis; mm",
        "origin_mm": o.base_point_mm,
        "axis_direction": o.axis_direction,
        "x_direction": o.frame_x,
    });
    let profile = NewProfile {
        kind: "completed".into(),
        frame,
        points: c.inner.clone(),
        reconstructed: c.inner_completed.clone(),
    };
    let params = json!({ "completion": c.params, "source": c.source });
    let calipers: Vec<(f64, f64)> = subject
        .calipers
        .iter()
        .map(|r| (r.z_mm, r.thickness_mm))
        .collect();
    let _ = calipers;
    archive.transaction(|tx| {
        replace_derived_profile(
            tx,
            find_id,
            subject.scan_id,
            &profile,
            complete::METHOD,
            &params,
            &subject.input_sha256,
        )?;
        record_job(tx, find_id, "profile", "done", None)?;
        Ok::<_, CatalogueError>(())
    })?;
    Ok(())
}

/// Whether a developed surface carries relief that is not rotationally symmetric
/// (decoration an unrolling shows: stamps, dots, zigzags, radial lines), and the fraction of
/// its vertices that stand out.
///
/// Method: the relief `d` of the developed vertices is binned into 2 mm cells of the
/// development, each cell's median taken, and every vertex compared with the median of the
/// 5 × 5 cells around its own (a 10 mm high-pass, which removes ovality, lean and the
/// profile's own grooves running round the vessel). A vertex stands out when it differs by
/// more than `threshold_mm`; the surface is decorated when more than `min_fraction` of its
/// vertices do.
pub fn relief_fraction(dev: &Developed, threshold_mm: f64) -> f64 {
    let cell = 2.0;
    let [x0, x1, y0, y1] = dev.extent_mm;
    if !(x1 > x0 && y1 > y0) {
        return 0.0;
    }
    let nx = ((x1 - x0) / cell).floor() as usize + 1;
    let ny = ((y1 - y0) / cell).floor() as usize + 1;
    if nx.saturating_mul(ny) > 50_000_000 {
        return 0.0;
    }
    let pts: Vec<(usize, f64)> = dev
        .mesh
        .positions
        .iter()
        .filter(|p| p.is_finite())
        .map(|p| {
            let i = (((p.x - x0) / cell).floor().max(0.0) as usize).min(nx - 1);
            let j = (((p.z - y0) / cell).floor().max(0.0) as usize).min(ny - 1);
            (j * nx + i, -p.y)
        })
        .collect();
    if pts.is_empty() {
        return 0.0;
    }
    // per cell: the median relief (cells sorted by index, then relief)
    let mut sorted = pts.clone();
    sorted.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut med = vec![f64::NAN; nx * ny];
    let mut k = 0;
    while k < sorted.len() {
        let c = sorted[k].0;
        let mut e = k;
        while e < sorted.len() && sorted[e].0 == c {
            e += 1;
        }
        med[c] = sorted[(k + e) / 2].1;
        k = e;
    }
    // per cell: the median of the 5 × 5 cell medians around it
    let mut around = vec![f64::NAN; nx * ny];
    let mut buf: Vec<f64> = Vec::with_capacity(25);
    for j in 0..ny {
        for i in 0..nx {
            if med[j * nx + i].is_nan() {
                continue;
            }
            buf.clear();
            for jj in j.saturating_sub(2)..(j + 3).min(ny) {
                for ii in i.saturating_sub(2)..(i + 3).min(nx) {
                    let m = med[jj * nx + ii];
                    if !m.is_nan() {
                        buf.push(m);
                    }
                }
            }
            buf.sort_by(f64::total_cmp);
            around[j * nx + i] = buf[buf.len() / 2];
        }
    }
    let out = pts
        .iter()
        .filter(|(c, d)| (d - around[*c]).abs() > threshold_mm)
        .count();
    out as f64 / pts.len() as f64
}

/// Relief (mm) above which a developed vertex stands out from its surroundings.
pub const DECORATION_RELIEF_MM: f64 = 0.15;
/// Fraction of standing-out vertices above which a surface counts as decorated.
pub const DECORATION_FRACTION: f64 = 0.01;

/// Whether the plate shows an unrolling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnrollChoice {
    /// When the find is decorated (see [`relief_fraction`]).
    Auto,
    Always,
    Never,
}

/// What a plate is made with.
#[derive(Debug, Clone)]
pub struct PlateRequest {
    pub plate: PlateParams,
    pub reconstruct: bool,
    pub completion: CompletionRequest,
    pub unroll: UnrollParams,
    pub unrolling: UnrollChoice,
    /// Only the vessel drawing (with its scale bar and inventory number), on a page of its
    /// own size.
    pub drawing_only: bool,
}

impl Default for PlateRequest {
    fn default() -> PlateRequest {
        PlateRequest {
            plate: PlateParams::default(),
            reconstruct: false,
            completion: CompletionRequest::default(),
            unroll: UnrollParams::default(),
            unrolling: UnrollChoice::Auto,
            drawing_only: false,
        }
    }
}

/// A finished plate.
#[derive(Debug, Clone)]
pub struct PlateOutput {
    pub page: Page,
    pub info: PlateInfo,
    pub provenance: Value,
    pub notes: Vec<String>,
}

/// The scene and drawing kind of a subject (reconstructed when asked and a sherd).
struct Prepared2 {
    scene: Scene,
    kind: DrawingKind,
    sherd_view: bool,
    outer: Vec<[f64; 2]>,
    inner: Vec<[f64; 2]>,
    flags: Vec<bool>,
    notes: Vec<String>,
    record: Value,
    developed: Option<Developed>,
}

fn prepare_plate(
    subject: &Subject,
    req: &PlateRequest,
    for_catalogue: bool,
) -> Result<Prepared2, PublishError> {
    let a = &subject.analysis;
    let src = || subject.source.clone();
    let Some(profile) = &a.profile else {
        return Err(PublishError::Unsuitable {
            what: src(),
            reason: "the find is not a vessel (no profile was measured): draw its cross sections with `sherd section --plane`".into(),
        });
    };
    if a.shape == Shape::NotAVessel {
        return Err(PublishError::Unsuitable {
            what: src(),
            reason:
                "the find is not a vessel: draw its cross sections with `sherd section --plane`"
                    .into(),
        });
    }
    let mut notes = Vec::new();
    let (completed, why) = completion(subject, &req.completion)?;
    let (outer, inner, flags) = match &completed {
        Some(c) => {
            if c.completed {
                notes.push(format!(
                    "Inner wall partly completed (dashed): offset of the outer wall, thickness {}.",
                    source_text(&c.source)
                ));
            }
            (c.outer.clone(), c.inner.clone(), c.inner_completed.clone())
        }
        None => {
            if let Some(w) = why {
                notes.push(format!("Inner wall not completed: {w}"));
            }
            (
                profile.outer.clone(),
                profile.inner.clone(),
                vec![false; profile.inner.len()],
            )
        }
    };
    let sherd = a.shape == Shape::Sherd && !profile.complete;
    let mut record = json!({
        "completion": completed.as_ref().map(|c| json!({
            "method": c.method, "source": c.source, "completed": c.completed, "parameters": c.params,
        })),
    });
    let (scene, kind, sherd_view) = if sherd && req.reconstruct {
        let rec = reconstruct::reconstruct(
            &subject.scene.mesh,
            &subject.scene.filled,
            &outer,
            &inner,
            &ReconstructParams::default(),
        )
        .map_err(|error| PublishError::Reconstruct { what: src(), error })?;
        let rim = a
            .quantities
            .iter()
            .find(|q| q.quantity == "rim_diameter_mm")
            .map(|q| analyze::format_measurement(q.value, &q.unit, q.uncertainty));
        notes.push(format!(
            "Reconstructed from a sherd covering {:.0}°: the brighter surface is revolved from its profile{}.",
            rec.preserved_deg[1] - rec.preserved_deg[0],
            rim.map(|r| format!("; rim Ø {r}")).unwrap_or_default()
        ));
        record["reconstruction"] = json!({
            "method": reconstruct::METHOD,
            "parameters": ReconstructParams::default(),
            "preserved_deg": rec.preserved_deg,
            "revolved_faces": rec.revolved_faces,
        });
        (
            Scene {
                mesh: rec.mesh,
                filled: rec.reconstructed,
                frame: subject.scene.frame.clone(),
            },
            DrawingKind::Reconstructed,
            false,
        )
    } else if sherd {
        (subject.scene.clone(), DrawingKind::Profile, true)
    } else {
        (subject.scene.clone(), DrawingKind::Vessel, false)
    };
    // the unrolling of a decorated find
    let mut developed = None;
    if !for_catalogue && req.unrolling != UnrollChoice::Never && req.plate.unrolling {
        match unroll::unroll(
            &subject.scene.mesh,
            &subject.scene.filled,
            &outer,
            &req.unroll,
        ) {
            Ok(dev) => {
                let f = relief_fraction(&dev, DECORATION_RELIEF_MM);
                let decorated = f > DECORATION_FRACTION;
                record["decoration"] = json!({
                    "relief_threshold_mm": DECORATION_RELIEF_MM,
                    "fraction_standing_out": f,
                    "decorated": decorated,
                });
                if decorated || req.unrolling == UnrollChoice::Always {
                    record["unrolling"] = json!({
                        "method": unroll::METHOD,
                        "parameters": req.unroll,
                        "pieces": dev.pieces,
                        "distortion": dev.distortion,
                    });
                    developed = Some(dev);
                }
            }
            Err(e) => {
                if req.unrolling == UnrollChoice::Always {
                    return Err(PublishError::Unroll {
                        what: src(),
                        error: e,
                    });
                }
                notes.push(format!("No unrolling: {e}"));
            }
        }
    }
    Ok(Prepared2 {
        scene,
        kind,
        sherd_view,
        outer,
        inner,
        flags,
        notes,
        record,
        developed,
    })
}

fn source_text(s: &complete::ThicknessSource) -> String {
    use complete::ThicknessSource as T;
    match s {
        T::Scanned => "as scanned".into(),
        T::Estimated { median_mm, samples } => {
            format!("{median_mm:.1} mm estimated from {samples} scanned samples")
        }
        T::Given { mm } => format!("{mm:.1} mm as given"),
        T::Calipers { readings } => format!(
            "from {} caliper readings ({})",
            readings.len(),
            readings
                .iter()
                .map(|r| format!("{:.0}:{:.1}", r.z_mm, r.thickness_mm))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The caption of an unrolling: kind, reference length, distortion.
pub fn unroll_caption(dev: &Developed) -> String {
    let kinds: Vec<&str> = dev.pieces.iter().map(|p| p.kind.name()).collect();
    let kind = if kinds.len() == 1 {
        kinds[0].to_string()
    } else {
        format!("{} cones", kinds.len())
    };
    format!(
        "{kind}, reference circle {:.1} mm; angle distortion mean {:.3}, max {:.3}; area distortion max {:+.1} %",
        dev.reference_length_mm,
        dev.distortion.angle_mean,
        dev.distortion.angle_max,
        100.0 * dev.distortion.area_max
    )
}

fn base_radius(a: &Analysis) -> Option<f64> {
    a.measurements.base_diameter_mm.map(|d| d / 2.0)
}

/// The plate of one subject.
pub fn plate_of(subject: &Subject, req: &PlateRequest) -> Result<PlateOutput, PublishError> {
    let prep = prepare_plate(subject, req, req.drawing_only)?;
    let mut exterior = req.plate.exterior.clone();
    if prep.kind == DrawingKind::Reconstructed {
        exterior.filled_darkness = exterior.filled_darkness.min(0.25);
    }
    let mut plate = req.plate.clone();
    plate.exterior = exterior.clone();
    let render_src = subject.source.clone();
    let unrolling = prep.developed.as_ref().map(|dev| {
        let style = exterior.clone();
        let src = render_src.clone();
        UnrollPart {
            extent_mm: [
                dev.extent_mm[1] - dev.extent_mm[0] + 2.0 * style.margin_mm,
                dev.extent_mm[3] - dev.extent_mm[2] + 2.0 * style.margin_mm,
            ],
            caption: unroll_caption(dev),
            draw: Box::new(move |px: f64| -> Result<ToneImage, PlateError> {
                let mut p = style.clone();
                p.scale = Scale::PxPerMm(px);
                let mut cache = RenderCache::new();
                unroll::render_developed(dev, &p, &mut cache)
                    .map(|f| f.image)
                    .map_err(|e| PlateError::Geometry {
                        what: format!("{src}: unrolling"),
                        reason: e.to_string(),
                    })
            }),
        }
    });
    let mut find = PlateFind {
        header: subject.header.clone(),
        analysis: &subject.analysis,
        scene: &prep.scene,
        section: SectionProfile {
            outer: &prep.outer,
            inner: &prep.inner,
            inner_completed: &prep.flags,
            base_radius_mm: base_radius(&subject.analysis),
        },
        kind: prep.kind,
        sherd_view: prep.sherd_view.then_some(&subject.scene),
        unrolling,
        notes: prep.notes.clone(),
    };
    let provenance = json!({
        "method": layout::METHOD,
        "parameters": plate,
        "reconstruct": req.reconstruct,
        "drawing_only": req.drawing_only,
        "derived": prep.record,
        "analysis_method": subject.analysis.method,
        "frame": subject.scene.frame,
        "software_version": crate::VERSION,
        "input_sha256": subject.input_sha256,
    });
    let hash = sha256_hex(provenance.to_string().as_bytes())[..12].to_string();
    let mut cache = RenderCache::new();
    let (mut page, info) =
        layout::find_plate(&mut find, &plate, &hash, &mut cache).map_err(|error| {
            PublishError::Plate {
                what: subject.source.clone(),
                error,
            }
        })?;
    let mut provenance = provenance;
    provenance["layout"] = serde_json::to_value(&info).unwrap_or(Value::Null);
    page.title = format!("{} — plate", subject.header.inventory_no);
    page.provenance = provenance.to_string();
    Ok(PlateOutput {
        page,
        info,
        provenance,
        notes: find.notes,
    })
}

/// Catalogue plates of several subjects, `per_page` finds a page.
pub fn catalogue_plates_of(
    subjects: &[Subject],
    per_page: usize,
    req: &PlateRequest,
) -> Result<Vec<PlateOutput>, PublishError> {
    let mut prepared = Vec::new();
    for s in subjects {
        prepared.push((s, prepare_plate(s, req, true)?));
    }
    let mut finds: Vec<PlateFind> = prepared
        .iter()
        .map(|(s, p)| PlateFind {
            header: s.header.clone(),
            analysis: &s.analysis,
            scene: &p.scene,
            section: SectionProfile {
                outer: &p.outer,
                inner: &p.inner,
                inner_completed: &p.flags,
                base_radius_mm: base_radius(&s.analysis),
            },
            kind: p.kind,
            sherd_view: None,
            unrolling: None,
            notes: Vec::new(),
        })
        .collect();
    let pages = layout::catalogue_plates(&mut finds, per_page, &req.plate).map_err(|error| {
        PublishError::Plate {
            what: "catalogue plate".into(),
            error,
        }
    })?;
    let inputs: Vec<Value> = subjects
        .iter()
        .map(|s| json!({"inventory_no": s.header.inventory_no, "input_sha256": s.input_sha256}))
        .collect();
    Ok(pages
        .into_iter()
        .enumerate()
        .map(|(i, (mut page, info))| {
            let provenance = json!({
                "method": layout::METHOD,
                "catalogue_page": i + 1,
                "per_page": per_page,
                "parameters": req.plate,
                "layout": info,
                "inputs": inputs,
                "software_version": crate::VERSION,
            });
            page.title = format!("catalogue plate {}", i + 1);
            page.provenance = provenance.to_string();
            PlateOutput {
                page,
                info,
                provenance,
                notes: Vec::new(),
            }
        })
        .collect())
}

/// A figure stored for a find.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredFigure {
    /// Relative to the archive.
    pub file: String,
    pub path: PathBuf,
    pub sha256: String,
    pub bytes: u64,
}

/// Write `data` under the find's figure folder as `<stem>-<hash8>.<ext>` (the hash of the
/// provenance, so the same request replaces the same file) and record it with a job, in one
/// transaction; the file is removed again when the catalogue cannot record it.
#[allow(clippy::too_many_arguments)]
pub fn store_figure(
    archive: &mut Archive,
    subject: &Subject,
    kind: &str,
    style: Option<&str>,
    stem: &str,
    ext: &str,
    data: &[u8],
    provenance: &Value,
    px_per_mm: Option<f64>,
) -> Result<Option<StoredFigure>, PublishError> {
    let Some(find_id) = subject.find_id else {
        return Ok(None);
    };
    let name = format!(
        "{stem}-{}.{ext}",
        &sha256_hex(provenance.to_string().as_bytes())[..8]
    );
    let file = format!(
        "{}/{name}",
        pipeline::figure_folder(find_id, &subject.header.inventory_no)
    );
    let abs = archive.root().join(&file);
    write_atomic(&abs, data).map_err(|e| PublishError::Output {
        path: abs.clone(),
        reason: e.to_string(),
    })?;
    let sha = sha256_hex(data);
    let record = NewFigure {
        kind: kind.into(),
        style: style.map(str::to_string),
        parameters: provenance.clone(),
        file: file.clone(),
        sha256: sha.clone(),
        bytes: data.len() as u64,
        px_per_mm,
        software_version: crate::VERSION.into(),
        input_sha256: subject.input_sha256.clone(),
    };
    let stored = archive.transaction(|tx| {
        record_figure(tx, find_id, &record)?;
        record_job(tx, find_id, kind, "done", None)?;
        Ok::<_, CatalogueError>(())
    });
    if let Err(e) = stored {
        let _ = std::fs::remove_file(&abs);
        return Err(e.into());
    }
    Ok(Some(StoredFigure {
        file,
        path: abs,
        sha256: sha,
        bytes: data.len() as u64,
    }))
}

/// An unrolling of a subject, drawn.
#[derive(Debug, Clone)]
pub struct UnrollOutput {
    pub developed: Developed,
    pub figure: figure::Figure,
    pub params: RenderParams,
    pub provenance: Value,
    /// The distortion map, when asked for.
    pub distortion_map: Option<ToneImage>,
}

/// Unroll a subject's exterior and draw it (`style`'s scale and style; the view is forced to
/// the development's front).
pub fn unroll_of(
    subject: &Subject,
    params: &UnrollParams,
    style: &RenderParams,
    with_map: bool,
) -> Result<UnrollOutput, PublishError> {
    let a = &subject.analysis;
    let Some(profile) = a.profile.as_ref().filter(|_| a.shape != Shape::NotAVessel) else {
        return Err(PublishError::Unsuitable {
            what: subject.source.clone(),
            reason: "only vessels and sherds with a measured profile can be unrolled".into(),
        });
    };
    let dev = unroll::unroll(
        &subject.scene.mesh,
        &subject.scene.filled,
        &profile.outer,
        params,
    )
    .map_err(|error| PublishError::Unroll {
        what: subject.source.clone(),
        error,
    })?;
    let mut cache = RenderCache::new();
    let fig = unroll::render_developed(&dev, style, &mut cache).map_err(|error| {
        PublishError::Render {
            what: subject.source.clone(),
            error,
        }
    })?;
    let map = with_map.then(|| unroll::distortion_map(&dev, &fig));
    let provenance = json!({
        "method": unroll::METHOD,
        "parameters": params,
        "render": fig.resolved,
        "pieces": dev.pieces,
        "distortion": dev.distortion,
        "reference_length_mm": dev.reference_length_mm,
        "frame": subject.scene.frame,
        "software_version": crate::VERSION,
        "input_sha256": subject.input_sha256,
    });
    Ok(UnrollOutput {
        developed: dev,
        params: fig.resolved.clone(),
        figure: fig,
        provenance,
        distortion_map: map,
    })
}

/// Sections of a subject through parallel planes (scan coordinates, mm).
pub fn sections_of(
    subject: &Subject,
    params: &SectionParams,
) -> Result<(Page, Vec<SectionSummary>, Value), PublishError> {
    let (mut page, summaries) =
        section_drawing(&subject.prepared.mesh, params).map_err(|error| PublishError::Plate {
            what: subject.source.clone(),
            error,
        })?;
    let provenance = json!({
        "method": crate::plate::section::METHOD,
        "parameters": params,
        "coordinates": "the scan's coordinates, mm",
        "software_version": crate::VERSION,
        "input_sha256": subject.input_sha256,
    });
    page.title = format!("{} — sections", subject.header.inventory_no);
    page.provenance = provenance.to_string();
    Ok((page, summaries, provenance))
}
