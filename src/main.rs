//! The `sherd` command line: parse and dispatch, nothing else.

mod commands;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

/// sherd: a workstation for archaeological archives.
///
/// Imports 3D scans of finds into a catalogue, reports what they are, and lets archivists
/// browse them in a terminal UI. The archive is chosen by --archive DIR, else the
/// SHERD_ARCHIVE environment variable, else the current folder.
#[derive(Debug, Parser)]
#[command(name = "sherd", version, propagate_version = true)]
pub struct Cli {
    /// The archive folder (default: $SHERD_ARCHIVE, else the current folder).
    #[arg(long, global = true, env = "SHERD_ARCHIVE", value_name = "DIR")]
    pub archive: Option<PathBuf>,

    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Create a new, empty archive (catalogue.sqlite, scans/, figures/) in DIR.
    Init {
        /// Folder to create the archive in (created if missing).
        dir: PathBuf,
        #[command(flatten)]
        out: Output,
    },
    /// Import scans and/or a manifest of finds into the archive.
    ///
    /// Originals are copied into scans/ under their sha256 and never modified; each find is
    /// written in its own transaction. The manifest is CSV with a header row: inventory_no,
    /// site, context, period, material, object_type, scan, units, description; other columns
    /// are kept as free attributes. A bare FILE becomes a find named after the file.
    Import {
        /// A CSV manifest of finds (scan paths relative to the manifest).
        #[arg(long, value_name = "CSV")]
        manifest: Option<PathBuf>,
        /// Unit of the coordinates of the FILES given on the command line (mm, cm, m);
        /// guessed from the size when absent.
        #[arg(long, value_name = "UNIT")]
        units: Option<String>,
        /// Scan files (PLY, OBJ, STL) to import as finds named after the files.
        files: Vec<PathBuf>,
        #[command(flatten)]
        out: Output,
    },
    /// List the finds of the archive, filtered and sorted.
    List {
        #[command(flatten)]
        filter: FilterArgs,
        /// Sort by: inventory_no, site, period, object_type, type, triangles, state.
        #[arg(long, default_value = "inventory_no")]
        sort: String,
        /// Sort in descending order.
        #[arg(long)]
        desc: bool,
        /// Show at most N finds.
        #[arg(long, value_name = "N")]
        limit: Option<u64>,
        #[command(flatten)]
        out: Output,
    },
    /// Show everything recorded about one find.
    Show {
        /// The find's id or inventory number.
        find: String,
        #[command(flatten)]
        out: Output,
    },
    /// Read one scan file without any archive and report what it holds.
    ///
    /// Besides the file's statistics: the orientation (axis, base plane, up), the profile and
    /// the measurements, each with its unit, uncertainty and method; what cannot be measured
    /// is null with the reason in `flags`.
    Inspect {
        /// The scan file (PLY, OBJ, STL).
        file: PathBuf,
        /// Unit of the file's coordinates (mm, cm, m); guessed from the size when absent.
        #[arg(long, value_name = "UNIT")]
        units: Option<String>,
        /// Only read the file and its statistics (no orientation, profile or measurements).
        #[arg(long)]
        quick: bool,
        #[command(flatten)]
        out: Output,
    },
    /// Measure finds of the archive: orientation, profile and every measurement, stored with
    /// their provenance (method, parameters, version, the original's sha256).
    ///
    /// A find whose stored result is up to date (same method, parameters, version and scan)
    /// is skipped unless --force is given. Each find is stored in its own transaction; a find
    /// that fails is reported and the others go on (exit code 1 when any failed).
    Measure {
        /// Ids or inventory numbers of the finds.
        finds: Vec<String>,
        /// Measure every find of the archive.
        #[arg(long, conflicts_with = "finds")]
        all: bool,
        /// Measure again even when the stored result is up to date.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        out: Output,
    },
    /// Principal curvatures of a scan, written as binary PLY.
    ///
    /// The output has the input's vertices in the input's order and coordinates (file units),
    /// its faces, and per-vertex properties: normals nx ny nz, k1 and k2 (1/mm, k1 ≥ k2,
    /// positive where convex), the principal directions d1x d1y d1z and d2x d2y d2z, and
    /// `valid` (0 where no estimate was possible). The header comments record the method,
    /// parameters, sherd's version and the input's sha256.
    Curvature {
        /// The scan file.
        file: PathBuf,
        /// Smoothing scale in mm: the standard deviation of the Gaussian the curvature tensors
        /// are averaged with (default: 1.5 × the mean edge length).
        #[arg(long, value_name = "MM")]
        scale_mm: Option<f64>,
        /// Unit of the file's coordinates (mm, cm, m); guessed from the size when absent.
        #[arg(long, value_name = "UNIT")]
        units: Option<String>,
        /// Output PLY file.
        #[arg(short = 'o', long = "output", value_name = "OUT.ply")]
        output: PathBuf,
        #[command(flatten)]
        out: Output,
    },
    /// Draw a find or a scan file true to scale in one of the documentation styles.
    ///
    /// Vessels and sherds are drawn in their vessel frame (front = the profile view, the base
    /// down), other finds in the scan's own coordinates (--up). Styles: phong, diffuse,
    /// headlight, cartoon, exaggerated, curvature, composite (the documentation default),
    /// occlusion, and the vector styles stipple, hatch and hatch_principal. Silhouettes are
    /// drawn inside the object, so its drawn extent is its true extent. Filled holes
    /// (reconstructed surface) are drawn brighter.
    ///
    /// For a find of the archive the figure is written under figures/ and recorded in the
    /// catalogue with its parameters, hash and scale (and copied to -o if given); for a file,
    /// -o is required. The threads follow RAYON_NUM_THREADS; the output is the same for any.
    Render(RenderArgs),
    /// Check every imported original against its recorded sha256.
    Verify {
        #[command(flatten)]
        out: Output,
    },
    /// Open the archive in the terminal UI (DIR defaults to the archive chosen above).
    ///
    /// A folder with a manifest.csv but no catalogue yet (like sample-archive/) gets its
    /// catalogue built first, with progress shown.
    Open {
        /// The archive folder.
        dir: Option<PathBuf>,
    },
    /// Write the synthetic sample archive's scans, truth files and manifest into DIR,
    /// byte for byte as shipped in sample-archive/.
    Synth {
        /// Output folder.
        dir: PathBuf,
        #[command(flatten)]
        out: Output,
    },
}

/// Options of `sherd render`.
#[derive(Debug, Args, Clone)]
pub struct RenderArgs {
    /// A scan file, or the id or inventory number of a find of the archive.
    pub target: String,
    /// The style (see above).
    #[arg(long, default_value = "composite")]
    pub style: String,
    /// front, back, left, right, top, bottom, or AZIMUTH,ELEVATION in degrees.
    #[arg(long, default_value = "front")]
    pub view: String,
    /// Print scale 1:N (with --dpi); default 1:1.
    #[arg(long, value_name = "1:N", conflicts_with = "px_per_mm")]
    pub scale: Option<String>,
    /// Print resolution for --scale, dots per inch.
    #[arg(long, default_value_t = 600.0, value_name = "D")]
    pub dpi: f64,
    /// Pixels per millimetre of the object instead of a print scale.
    #[arg(long, value_name = "P")]
    pub px_per_mm: Option<f64>,
    /// Light direction AZIMUTH,ELEVATION in degrees (azimuth counter-clockwise from the
    /// image's up; default 45,45: from the upper left).
    #[arg(long, value_name = "AZ,EL")]
    pub light: Option<String>,
    /// white or transparent.
    #[arg(long, default_value = "white")]
    pub background: String,
    /// 1-bit black and white (thresholded for the vector styles, dithered otherwise).
    #[arg(long)]
    pub bilevel: bool,
    /// Silhouette line width in mm (0: no silhouettes).
    #[arg(long, value_name = "MM")]
    pub silhouette_mm: Option<f64>,
    /// Draw creases where the surface bends by more than DEG degrees.
    #[arg(long, value_name = "DEG")]
    pub creases: Option<f64>,
    /// Smoothing scale of the curvature in mm (curvature and composite styles).
    #[arg(long, value_name = "MM")]
    pub curvature_scale_mm: Option<f64>,
    /// Smoothing scale of the shading normals in mm (default: the larger of 0.5 mm and the
    /// scan's mean edge length).
    #[arg(long, value_name = "MM")]
    pub normal_scale_mm: Option<f64>,
    /// Blank border around the object, mm.
    #[arg(long, value_name = "MM")]
    pub margin_mm: Option<f64>,
    /// Unit of a scan file's coordinates (mm, cm, m); guessed when absent.
    #[arg(long, value_name = "UNIT")]
    pub units: Option<String>,
    /// For finds that are not vessels: the scan axis that is up (x, y, z, -x, -y, -z;
    /// default y for OBJ and glTF, z otherwise).
    #[arg(long, value_name = "AXIS")]
    pub up: Option<String>,
    /// Output file (.png or .svg).
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub out: Output,
}

/// Output options shared by the reporting commands.
#[derive(Debug, Args, Clone, Copy)]
pub struct Output {
    /// Print one JSON document on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Filters of the finds list (case-insensitive substring matches).
#[derive(Debug, Args, Clone)]
pub struct FilterArgs {
    /// Only finds whose site contains TEXT.
    #[arg(long, value_name = "TEXT")]
    pub site: Option<String>,
    /// Only finds whose period contains TEXT.
    #[arg(long, value_name = "TEXT")]
    pub period: Option<String>,
    /// Only finds assigned to a type whose name contains TEXT.
    #[arg(long = "type", value_name = "TEXT")]
    pub type_name: Option<String>,
    /// Only finds whose object type contains TEXT.
    #[arg(long, value_name = "TEXT")]
    pub object_type: Option<String>,
    /// Free text: every word must occur in some descriptive field.
    #[arg(long, short = 'q', value_name = "TEXT")]
    pub search: Option<String>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match commands::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sherd: error: {}", message(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes in one line, each cause said once (the library's messages already
/// include their cause).
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
