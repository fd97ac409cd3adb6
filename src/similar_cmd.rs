//! The similarity commands: `import-profile`, `similar`, `classify`, `cluster`, `type`. They
//! resolve the finds, call [`sherd::classify`] and report.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Result, bail};
use serde_json::{Value, json};

use sherd::catalogue::Archive;
use sherd::classify::{self, Cut, Described, DrawingImport};
use sherd::similar::svg::{Side, SvgProfileParams};
use sherd::similar::{DescriptorParams, DistanceParams, Linkage, Method, Scale};

use crate::commands::{open_archive, print_json};
use crate::{ClassifyArgs, ClusterArgs, DistanceArgs, ImportProfileArgs, SimilarArgs, TypeAction};

fn distance_params(a: &DistanceArgs) -> Result<DistanceParams> {
    let mut p = DistanceParams {
        method: Method::parse(&a.method)?,
        scale: if a.absolute {
            Scale::Absolute
        } else {
            Scale::Normalised
        },
        ..DistanceParams::default()
    };
    if let Some(w) = &a.weights {
        let v: Vec<f64> = w
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("--weights {w}: expected three numbers WR,WT,WK"))?;
        let [wr, wt, wk] = v[..] else {
            bail!("--weights {w}: expected three numbers WR,WT,WK");
        };
        p.w_radius = wr;
        p.w_tangent = wt;
        p.w_curvature = wk;
    }
    p.check()?;
    Ok(p)
}

/// Refresh the descriptors (reporting problems on stderr) and load them.
fn described(archive: &mut Archive, quiet: bool) -> Result<Described> {
    let report = classify::refresh_descriptors(archive, &DescriptorParams::default())?;
    if !quiet {
        for (inv, why) in &report.failed {
            eprintln!("{inv}: warning: profile not described: {why}");
        }
    }
    Ok(classify::load_descriptors(archive)?)
}

fn resolve_all(archive: &Archive, keys: &[String]) -> Result<Vec<i64>> {
    let mut ids = Vec::new();
    for k in keys {
        let id = archive.resolve(k)?;
        if !ids.contains(&id) {
            ids.push(id);
        }
    }
    Ok(ids)
}

pub fn import_profile(archive_dir: &Path, args: &ImportProfileArgs) -> Result<ExitCode> {
    let mut archive = open_archive(archive_dir)?;
    if args.inventory_no.is_some() && args.files.len() > 1 {
        bail!("--inventory-no names one find: give one file with it");
    }
    if let Some(s) = args.scale_mm_per_unit
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--scale-mm-per-unit {s}: must be a positive number of mm per SVG unit");
    }
    let side = match args.side.as_deref().map(str::to_ascii_lowercase).as_deref() {
        None => None,
        Some("left") => Some(Side::Left),
        Some("right") => Some(Side::Right),
        Some(other) => bail!("--side {other}: expected left or right"),
    };
    let opts = DrawingImport {
        inventory_no: args.inventory_no.clone(),
        type_name: args.type_name.clone(),
        svg: SvgProfileParams {
            scale_mm_per_unit: args.scale_mm_per_unit,
            axis_x: args.axis_x,
            side,
        },
        no_rim: args.no_rim,
    };
    let dparams = DescriptorParams::default();
    let mut done = Vec::new();
    let mut failed = 0usize;
    for f in &args.files {
        match classify::import_drawing(&mut archive, f, &opts, &dparams) {
            Ok(r) => {
                if !args.out.json {
                    eprintln!(
                        "{}: {} find {} ({}; axis {}, section {} of it{}{})",
                        f.display(),
                        if r.created { "created" } else { "added to" },
                        r.inventory_no,
                        match r.mm_per_unit {
                            Some(m) => format!("{m} mm per unit"),
                            None => "no absolute scale".into(),
                        },
                        r.axis.replace('_', " "),
                        r.side,
                        if r.reaches_axis {
                            ", complete profile"
                        } else {
                            ""
                        },
                        r.type_name
                            .as_ref()
                            .map_or(String::new(), |t| format!(", reference of type {t}")),
                    );
                    for n in &r.notes {
                        eprintln!("{}: note: {n}", f.display());
                    }
                }
                done.push(r);
            }
            Err(e) => {
                failed += 1;
                eprintln!("sherd: error: {e}");
            }
        }
    }
    if args.out.json {
        print_json(&json!({ "imported": done, "failed": failed }))?;
    } else {
        eprintln!("{} imported, {} failed", done.len(), failed);
    }
    Ok(if failed > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn differs_text(n: &classify::Neighbour, rim: bool) -> String {
    match n.comparison.differs_at {
        Some(d) => format!(
            "{} {:.1} {} below the {}",
            match d.term {
                sherd::similar::Term::Radius => "radius",
                sherd::similar::Term::Tangent => "wall direction",
                sherd::similar::Term::Curvature => "curvature",
                sherd::similar::Term::Diameter => "diameter",
            },
            d.s,
            if d.s_in_mm { "mm" } else { "units" },
            if rim { "lip" } else { "top" }
        ),
        None => "-".into(),
    }
}

pub fn similar(archive_dir: &Path, args: &SimilarArgs) -> Result<ExitCode> {
    let p = distance_params(&args.distance)?;
    if args.top == 0 {
        bail!("--top 0: list at least one find");
    }
    let mut archive = open_archive(archive_dir)?;
    let id = archive.resolve(&args.find)?;
    let inv = archive.inventory_no_of(id)?;
    let d = described(&mut archive, args.out.json)?;
    let dparams = DescriptorParams::default();
    let near = classify::similar_finds(&mut archive, &d, id, &p, &dparams, args.top)?;
    let rim = d.index_of(id).is_some_and(|i| d.descriptors[i].rim);
    let axis = d.index_of(id).is_some_and(|i| d.descriptors[i].axis_known);
    let note = near.is_empty().then(|| {
        if p.method == Method::Diameter && !(rim && axis) {
            "the diameter distance compares rim-aligned radii: it needs the rim and the axis of \
             both finds, and this find has no rim (or no axis)"
                .to_string()
        } else {
            "no other find could be compared".to_string()
        }
    });
    if args.out.json {
        print_json(&json!({
            "inventory_no": inv,
            "id": id,
            "method": p.method.as_str(),
            "parameters": classify::distance_parameters(&p, &dparams),
            "compared": d.ids.len().saturating_sub(1),
            "note": note,
            "similar": near.iter().enumerate().map(|(k, n)| json!({
                "rank": k + 1,
                "id": n.find_id,
                "inventory_no": n.inventory_no,
                "distance": n.comparison.distance,
                "space": n.comparison.space,
                "differs_at": n.comparison.differs_at.map(|x| json!({
                    if x.s_in_mm { "s_mm" } else { "s_units" }: x.s,
                    "term": x.term,
                })),
            })).collect::<Vec<_>>(),
        }))?;
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "finds most similar to {inv} ({} distance, {} finds compared)",
        p.method.as_str(),
        d.ids.len().saturating_sub(1)
    );
    println!(
        "{:>4}  {:<20} {:>9}  {:<11}  differs most",
        "rank", "inventory no.", "distance", "space"
    );
    for (k, n) in near.iter().enumerate() {
        println!(
            "{:>4}  {:<20} {:>9.4}  {:<11}  {}",
            k + 1,
            n.inventory_no,
            n.comparison.distance,
            format!("{:?}", n.comparison.space).to_ascii_lowercase(),
            differs_text(n, rim)
        );
    }
    if let Some(n) = &note {
        println!("({n})");
    }
    Ok(ExitCode::SUCCESS)
}

fn classified_json(c: &classify::Classified) -> Value {
    json!({
        "inventory_no": c.inventory_no,
        "id": c.find_id,
        "type": c.type_name,
        "confidence": c.confidence,
        "distance": c.distance,
        "reference": c.reference,
        "is_reference": c.is_reference,
        "candidates": c.candidates.iter().map(|(t, d)| json!({"type": t, "distance": d})).collect::<Vec<_>>(),
        "note": c.note,
    })
}

pub fn classify(archive_dir: &Path, args: &ClassifyArgs) -> Result<ExitCode> {
    let p = distance_params(&args.distance)?;
    let mut archive = open_archive(archive_dir)?;
    if args.finds.is_empty() && !args.all {
        bail!("name the finds to classify (ids or inventory numbers), or give --all");
    }
    let targets = if args.all {
        None
    } else {
        Some(resolve_all(&archive, &args.finds)?)
    };
    let d = described(&mut archive, args.out.json)?;
    let out = classify::classify(
        &mut archive,
        &d,
        targets.as_deref(),
        &p,
        &DescriptorParams::default(),
    )?;
    if args.out.json {
        print_json(&Value::from(
            out.iter().map(classified_json).collect::<Vec<_>>(),
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<20} {:<18} {:>10} {:>9}  next best",
        "inventory no.", "type", "confidence", "distance"
    );
    for c in &out {
        let next: Vec<String> = c
            .candidates
            .iter()
            .map(|(t, d)| format!("{t} ({d:.3})"))
            .collect();
        println!(
            "{:<20} {:<18} {:>10} {:>9}  {}",
            c.inventory_no,
            c.type_name.as_deref().unwrap_or("-"),
            if c.is_reference {
                "reference".to_string()
            } else {
                c.confidence.map_or("-".into(), |v| format!("{v:.2}"))
            },
            c.distance.map_or("-".into(), |v| format!("{v:.4}")),
            if next.is_empty() {
                c.note.clone().unwrap_or_default()
            } else {
                next.join(", ")
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub fn cluster(archive_dir: &Path, args: &ClusterArgs) -> Result<ExitCode> {
    let p = distance_params(&args.distance)?;
    let how = Linkage::parse(&args.linkage)?;
    let cut = match (args.cut, args.types) {
        (Some(h), _) => {
            if !(h.is_finite() && h >= 0.0) {
                bail!("--cut {h}: must be a distance ≥ 0");
            }
            Cut::Height(h)
        }
        (None, Some(0)) => bail!("--types 0: make at least one type"),
        (None, Some(k)) => Cut::Count(k),
        (None, None) => Cut::LargestGap,
    };
    if args.prefix.trim().is_empty() {
        bail!("--prefix must not be empty");
    }
    let mut archive = open_archive(archive_dir)?;
    let targets = if args.finds.is_empty() {
        None
    } else {
        Some(resolve_all(&archive, &args.finds)?)
    };
    let d = described(&mut archive, args.out.json)?;
    let report = classify::cluster(
        &mut archive,
        &d,
        targets.as_deref(),
        &classify::ClusterParams {
            linkage: how,
            cut,
            prefix: args.prefix.trim().to_string(),
        },
        &p,
        &DescriptorParams::default(),
    )?;
    if args.out.json {
        print_json(&json!({
            "finds": report.finds,
            "linkage": report.linkage,
            "cut": report.cut,
            "cut_height": report.cut_height,
            "kept_user_references": report.kept_user_references,
            "types": report.types.iter().map(|(t, m)| json!({"type": t, "members": m})).collect::<Vec<_>>(),
        }))?;
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} finds into {} types ({} linkage, cut at {:.4})",
        report.finds,
        report.types.len(),
        how.as_str(),
        report.cut_height
    );
    for (t, m) in &report.types {
        println!("  {t:<14} {:>3}  {}", m.len(), m.join(", "));
    }
    if report.kept_user_references > 0 {
        println!(
            "  ({} references of user types kept their types)",
            report.kept_user_references
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub fn type_cmd(archive_dir: &Path, action: &TypeAction) -> Result<ExitCode> {
    let mut archive = open_archive(archive_dir)?;
    match action {
        TypeAction::List { out } => {
            let types = archive.types()?;
            if out.json {
                print_json(&json!({ "types": types }))?;
            } else {
                println!(
                    "{:<24} {:<8} {:>10} {:>8}  method",
                    "type", "origin", "references", "members"
                );
                for t in &types {
                    println!(
                        "{:<24} {:<8} {:>10} {:>8}  {}",
                        t.name,
                        t.origin,
                        t.references,
                        t.members,
                        t.method.as_deref().unwrap_or("-")
                    );
                }
                if types.is_empty() {
                    println!("(no types yet)");
                }
            }
        }
        TypeAction::Add { name, finds } => {
            let ids = resolve_all(&archive, finds)?;
            classify::add_references(&mut archive, name, &ids)?;
            eprintln!("{} reference(s) of type {name}", ids.len());
        }
        TypeAction::Rename { old, new } => {
            archive.transaction(|tx| sherd::catalogue::rename_type(tx, old, new))?;
            eprintln!("type {old} is now {new}");
        }
        TypeAction::Remove { name } => {
            archive.transaction(|tx| sherd::catalogue::delete_type(tx, name))?;
            eprintln!("type {name} removed");
        }
    }
    Ok(ExitCode::SUCCESS)
}
