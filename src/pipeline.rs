//! One find end to end: read its current scan from the archive, run the geometry, store the
//! results with their provenance (method, exact parameters, software version, input sha256).
//!
//! The work is split so that front ends can run the geometry in parallel and write to the
//! catalogue from one thread: [`plan_measure`] (reads the catalogue: what to do),
//! [`compute_measure`] (pure geometry on the original, no catalogue), [`store_measure`] (one
//! transaction per find: the whole result or nothing).

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use crate::catalogue::{
    Archive, CatalogueError, NewAnalysis, NewMeasurement, NewProfile, ScanRecord, record_job,
    replace_analysis,
};
use crate::mesh::Units;
use crate::mesh::io::{self as meshio, LoadError, LoadOptions};
use crate::vessel::analyze::{self, Analysis, AnalysisParams, AnalyzeError};

/// The kind under which measurements are stored in the catalogue's `analyses` table.
pub const MEASURE_KIND: &str = "measure";

/// Errors of the pipeline; each names the find or file concerned.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Catalogue(#[from] CatalogueError),
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error("{}: the original does not match its recorded sha256 ({recorded}); run `sherd verify`", path.display())]
    Modified { path: PathBuf, recorded: String },
    #[error("{}: unknown unit `{units}` recorded for the scan", path.display())]
    Units { path: PathBuf, units: String },
    #[error("{}: {error}", path.display())]
    Analyze { path: PathBuf, error: AnalyzeError },
    #[error("cannot serialise the result: {0}")]
    Json(#[from] serde_json::Error),
}

/// What [`plan_measure`] decided for one find.
#[derive(Debug, Clone, PartialEq)]
pub enum MeasurePlan {
    /// Measure this scan (its original's path in the archive).
    Measure {
        scan: Box<ScanRecord>,
        path: PathBuf,
    },
    /// The stored result has the same method, parameters, version and input.
    UpToDate,
    /// The find has no scan.
    NoScan,
}

/// The provenance parameters stored with a measurement.
pub fn measure_parameters(params: &AnalysisParams) -> serde_json::Value {
    serde_json::to_value(params).unwrap_or_else(|_| json!({}))
}

/// Decide whether a find needs measuring (`force`: always, when it has a scan).
pub fn plan_measure(
    archive: &Archive,
    find_id: i64,
    params: &AnalysisParams,
    force: bool,
) -> Result<MeasurePlan, PipelineError> {
    let Some(scan) = archive.scans_of(find_id)?.into_iter().next() else {
        return Ok(MeasurePlan::NoScan);
    };
    let path = archive.root().join(&scan.file);
    // up to date: same method, parameters, version and input, and the original is still the
    // file that was measured (its sha256 is checked again: a changed or missing original is
    // measured, and fails there with its reason)
    if !force
        && let Some((method, stored, version, sha)) =
            archive.analysis_provenance(find_id, MEASURE_KIND)?
        && method == analyze::METHOD
        && stored == measure_parameters(params)
        && version == crate::VERSION
        && sha == scan.sha256
        && crate::import::file_sha256(&path).is_ok_and(|h| h == scan.sha256)
    {
        return Ok(MeasurePlan::UpToDate);
    }
    Ok(MeasurePlan::Measure {
        scan: Box::new(scan),
        path,
    })
}

/// A computed measurement, ready to store.
#[derive(Debug, Clone)]
pub struct Measured {
    pub analysis: Analysis,
    pub seconds: f64,
}

/// Read the original and analyse it (no catalogue access; safe to run in parallel).
pub fn compute_measure(
    scan: &ScanRecord,
    path: &std::path::Path,
    params: &AnalysisParams,
) -> Result<Measured, PipelineError> {
    let t0 = Instant::now();
    let units: Units = scan.units.parse().map_err(|_| PipelineError::Units {
        path: path.to_path_buf(),
        units: scan.units.clone(),
    })?;
    let loaded = meshio::load(path, &LoadOptions { units: Some(units) })?;
    if loaded.sha256 != scan.sha256 {
        return Err(PipelineError::Modified {
            path: path.to_path_buf(),
            recorded: scan.sha256.clone(),
        });
    }
    let analysis =
        analyze::analyze(&loaded.mesh, params).map_err(|error| PipelineError::Analyze {
            path: path.to_path_buf(),
            error,
        })?;
    Ok(Measured {
        analysis,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The catalogue rows of an analysis.
pub fn analysis_rows(
    scan: &ScanRecord,
    m: &Measured,
    params: &AnalysisParams,
) -> Result<NewAnalysis, PipelineError> {
    let a = &m.analysis;
    let frame = json!({
        "frame": "vessel frame: z along the axis from base to mouth, z = 0 on the base plane, r = distance from the axis; mm",
        "origin_mm": a.orientation.base_point_mm,
        "axis_direction": a.orientation.axis_direction,
        "x_direction": a.orientation.frame_x,
    });
    let profiles = a
        .profile
        .iter()
        .flat_map(|p| {
            [("outer", &p.outer), ("inner", &p.inner)].map(|(kind, pts)| NewProfile {
                kind: kind.into(),
                frame: frame.clone(),
                points: pts.clone(),
                reconstructed: vec![false; pts.len()],
            })
        })
        .collect();
    Ok(NewAnalysis {
        scan_id: Some(scan.id),
        kind: MEASURE_KIND.into(),
        method: analyze::METHOD.into(),
        parameters: measure_parameters(params),
        result: serde_json::to_value(a)?,
        software_version: crate::VERSION.into(),
        input_sha256: scan.sha256.clone(),
        seconds: Some(m.seconds),
        measurements: a
            .quantities
            .iter()
            .map(|q| NewMeasurement {
                quantity: q.quantity.clone(),
                value: q.value,
                unit: q.unit.clone(),
                uncertainty: q.uncertainty,
                method: format!("{}: {}", analyze::METHOD, q.method),
            })
            .collect(),
        profiles,
    })
}

/// Store a computed measurement in one transaction (replacing the previous one).
pub fn store_measure(
    archive: &mut Archive,
    find_id: i64,
    scan: &ScanRecord,
    m: &Measured,
    params: &AnalysisParams,
) -> Result<i64, PipelineError> {
    let rows = analysis_rows(scan, m, params)?;
    let id = archive.transaction(|tx| {
        let id = replace_analysis(tx, find_id, &rows)?;
        record_job(tx, find_id, MEASURE_KIND, "done", None)?;
        Ok::<_, CatalogueError>(id)
    })?;
    Ok(id)
}

/// Record that measuring a find failed (the find is then listed as failed until it is
/// measured successfully); its stored results, if any, are kept.
pub fn record_measure_failure(
    archive: &mut Archive,
    find_id: i64,
    error: &str,
) -> Result<(), PipelineError> {
    archive.transaction(|tx| record_job(tx, find_id, MEASURE_KIND, "failed", Some(error)))?;
    Ok(())
}
