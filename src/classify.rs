//! Similar finds and types in the catalogue: the glue between the archive and [`similar`].
//!
//! - Descriptors ([`refresh_descriptors`]) are made from each find's measured profile (the
//!   `measure` analysis) or, for a find without a scan, from its profile drawing, and stored
//!   with their source, method and parameters; they are remade when either changes.
//! - [`similar_finds`] ranks every other described find by a distance and stores the list
//!   with the method and parameters.
//! - Types: a user type is defined by reference finds ([`add_references`], or a drawing
//!   imported with a type), a clustering ([`cluster`]) makes types from groups of finds (its
//!   members are the references). [`classify`] assigns every other find to the type of its
//!   nearest reference, with the distance margin to the next type as confidence, and stores
//!   the assignment with method, parameters and time.
//! - [`import_drawing`] reads a profile drawing (SVG) as a find without a scan.

use std::path::Path;

use serde_json::{Value, json};

use crate::catalogue::{
    self, Archive, CatalogueError, DRAWINGS_DIR, FindMeta, NewAssignment, NewDrawing, NewSimilar,
};
use crate::similar::svg::{SvgProfileParams, parse_svg_profile};
use crate::similar::{
    self, Comparison, Descriptor, DescriptorParams, DistanceParams, Linkage, ProfileShape,
    SimilarError,
};

/// The stored descriptors' method name (with the descriptor version).
pub const DESCRIPTOR_METHOD: &str = "profile-functions/1";

/// Errors of the catalogue's similarity work.
#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    #[error(transparent)]
    Catalogue(#[from] CatalogueError),
    #[error(transparent)]
    Similar(#[from] SimilarError),
    #[error(transparent)]
    Svg(#[from] similar::svg::SvgError),
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}

type Result<T> = std::result::Result<T, ClassifyError>;

/// The profile of a stored `measure` analysis (None for finds that are not vessels or have
/// no profile).
pub fn shape_of_analysis(result: &Value) -> Option<ProfileShape> {
    let shape = result["shape"].as_str()?;
    if shape != "complete_vessel" && shape != "sherd" {
        return None;
    }
    // Open at both ends (a spindle whorl, a bead): not a vessel profile.
    if result["measurements"]["hole_diameter_mm"]
        .as_f64()
        .is_some()
    {
        return None;
    }
    let p = &result["profile"];
    let pts = |v: &Value| -> Vec<[f64; 2]> {
        v.as_array()
            .into_iter()
            .flatten()
            .filter_map(|q| Some([q.get(0)?.as_f64()?, q.get(1)?.as_f64()?]))
            .collect()
    };
    let outer = pts(&p["outer"]);
    if outer.len() < 2 {
        return None;
    }
    let max_r = outer.iter().map(|q| q[0]).fold(0.0, f64::max);
    let complete = p["complete"].as_bool().unwrap_or(false);
    Some(ProfileShape {
        inner: pts(&p["inner"]),
        mm_per_unit: Some(1.0),
        axis_known: true,
        rim: result["measurements"]["rim_diameter_mm"].as_f64().is_some(),
        base_complete: complete && outer[0][0] <= 0.02 * max_r,
        drawn: false,
        outer,
    })
}

/// The profile of a stored drawing.
pub fn shape_of_drawing(d: &catalogue::DrawingRecord) -> Option<ProfileShape> {
    let pts = |v: &Value| -> Vec<[f64; 2]> {
        v.as_array()
            .into_iter()
            .flatten()
            .filter_map(|q| Some([q.get(0)?.as_f64()?, q.get(1)?.as_f64()?]))
            .collect()
    };
    let outer = pts(&d.profile["outer"]);
    if outer.len() < 2 {
        return None;
    }
    Some(ProfileShape {
        outer,
        inner: pts(&d.profile["inner"]),
        mm_per_unit: d.mm_per_unit,
        axis_known: d.axis != "assumed",
        rim: d.parameters["rim"].as_bool().unwrap_or(true),
        base_complete: d.profile["reaches_axis"].as_bool().unwrap_or(false),
        drawn: true,
    })
}

/// What [`refresh_descriptors`] did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RefreshReport {
    pub described: usize,
    pub up_to_date: usize,
    pub removed: usize,
    /// Finds without a profile to describe (not measured, not a vessel).
    pub not_described: usize,
    /// (inventory number, reason) of the finds whose profile could not be described.
    pub failed: Vec<(String, String)>,
}

fn params_json(p: &DescriptorParams) -> String {
    serde_json::to_string(p).unwrap_or_else(|_| "{}".into())
}

/// Make the missing and stale descriptors of the catalogue (in transactions of up to 500
/// finds; a profile that cannot be described is reported and has no descriptor).
pub fn refresh_descriptors(
    archive: &mut Archive,
    params: &DescriptorParams,
) -> Result<RefreshReport> {
    let pj = params_json(params);
    let mut report = RefreshReport::default();
    let states = archive.descriptor_states()?;
    enum Todo {
        Store(i64, &'static str, i64, Vec<u8>, String),
        Remove(i64),
    }
    let mut todo: Vec<Todo> = Vec::new();
    for s in &states {
        let Some((source, source_id)) = s.wanted else {
            if s.stored.is_some() {
                todo.push(Todo::Remove(s.find_id));
                report.removed += 1;
            }
            report.not_described += 1;
            continue;
        };
        if let Some((ss, sid, m, sp)) = &s.stored
            && ss == source
            && *sid == source_id
            && m == DESCRIPTOR_METHOD
            && *sp == pj
        {
            report.up_to_date += 1;
            continue;
        }
        let (shape, sha) = match source {
            "measure" => {
                let (result, sha) = archive.analysis_result(source_id)?;
                (shape_of_analysis(&result), sha)
            }
            _ => {
                let d = archive.drawing(source_id)?;
                (shape_of_drawing(&d), d.sha256.clone())
            }
        };
        let Some(shape) = shape else {
            if s.stored.is_some() {
                todo.push(Todo::Remove(s.find_id));
                report.removed += 1;
            }
            report.not_described += 1;
            continue;
        };
        match similar::describe(&shape, params) {
            Ok(d) => {
                todo.push(Todo::Store(s.find_id, source, source_id, d.to_bytes(), sha));
                report.described += 1;
            }
            Err(e) => {
                report.failed.push((s.inventory_no.clone(), e.to_string()));
                if s.stored.is_some() {
                    todo.push(Todo::Remove(s.find_id));
                }
            }
        }
    }
    for chunk in todo.chunks(500) {
        archive.transaction(|tx| -> Result<()> {
            for t in chunk {
                match t {
                    Todo::Store(id, source, sid, data, sha) => catalogue::replace_descriptor(
                        tx,
                        *id,
                        source,
                        *sid,
                        DESCRIPTOR_METHOD,
                        &pj,
                        data,
                        sha,
                    )?,
                    Todo::Remove(id) => catalogue::delete_descriptor(tx, *id)?,
                }
            }
            Ok(())
        })?;
    }
    Ok(report)
}

/// The described finds of the catalogue, in id order.
#[derive(Debug, Clone, Default)]
pub struct Described {
    pub ids: Vec<i64>,
    pub inventory: Vec<String>,
    pub descriptors: Vec<Descriptor>,
}

impl Described {
    pub fn index_of(&self, find_id: i64) -> Option<usize> {
        self.ids.binary_search(&find_id).ok()
    }
}

/// Load every stored descriptor (refresh first with [`refresh_descriptors`]).
pub fn load_descriptors(archive: &Archive) -> Result<Described> {
    let rows = archive.descriptors(DESCRIPTOR_METHOD)?;
    let mut out = Described::default();
    for r in rows {
        let d = Descriptor::from_bytes(&r.data).map_err(|e| {
            ClassifyError::Invalid(format!(
                "{}: {e}; run the command again with fresh descriptors (`sherd similar --refresh`)",
                r.inventory_no
            ))
        })?;
        out.ids.push(r.find_id);
        out.inventory.push(r.inventory_no);
        out.descriptors.push(d);
    }
    Ok(out)
}

/// One similar find.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbour {
    pub find_id: i64,
    pub inventory_no: String,
    pub comparison: Comparison,
}

/// The parameters stored with a distance result.
pub fn distance_parameters(p: &DistanceParams, d: &DescriptorParams) -> Value {
    json!({ "distance": p, "descriptor": d, "descriptor_method": DESCRIPTOR_METHOD })
}

fn differs_json(c: &Comparison) -> Option<Value> {
    c.differs_at.map(|d| {
        json!({
            if d.s_in_mm { "s_mm" } else { "s_units" }: d.s,
            "term": d.term,
        })
    })
}

/// The `top` finds most similar to `find_id` (stored as its similar-finds list for the
/// method). Fails when the find has no descriptor (not measured, not a vessel).
pub fn similar_finds(
    archive: &mut Archive,
    described: &Described,
    find_id: i64,
    p: &DistanceParams,
    dparams: &DescriptorParams,
    top: usize,
) -> Result<Vec<Neighbour>> {
    p.check()?;
    let Some(q) = described.index_of(find_id) else {
        return Err(ClassifyError::Invalid(format!(
            "find {find_id} has no profile to compare: measure it first (`sherd measure`), \
             or it is not a vessel"
        )));
    };
    let near = similar::nearest(
        &described.descriptors[q],
        &described.descriptors,
        p,
        top,
        Some(q),
    );
    let out: Vec<Neighbour> = near
        .into_iter()
        .map(|(i, c)| Neighbour {
            find_id: described.ids[i],
            inventory_no: described.inventory[i].clone(),
            comparison: c,
        })
        .collect();
    let rows: Vec<NewSimilar> = out
        .iter()
        .map(|n| NewSimilar {
            other_id: n.find_id,
            distance: n.comparison.distance,
            space: format!("{:?}", n.comparison.space).to_ascii_lowercase(),
            differs_at: differs_json(&n.comparison),
        })
        .collect();
    let params = distance_parameters(p, dparams);
    archive.transaction(|tx| -> Result<()> {
        catalogue::replace_similar(tx, find_id, p.method.as_str(), &params, &rows)?;
        Ok(())
    })?;
    Ok(out)
}

/// The classification of one find.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Classified {
    pub find_id: i64,
    pub inventory_no: String,
    /// None: not described (not measured, not a vessel) or not comparable with any reference.
    pub type_name: Option<String>,
    pub confidence: Option<f64>,
    pub distance: Option<f64>,
    /// The nearest reference of the type.
    pub reference: Option<String>,
    /// Next best types: (type, distance).
    pub candidates: Vec<(String, f64)>,
    /// The find is a reference of its type (not classified).
    pub is_reference: bool,
    pub note: Option<String>,
}

impl Classified {
    /// A find left without a type, and why.
    fn without_type(find_id: i64, inventory_no: String, note: &str) -> Classified {
        Classified {
            find_id,
            inventory_no,
            type_name: None,
            confidence: None,
            distance: None,
            reference: None,
            candidates: Vec::new(),
            is_reference: false,
            note: Some(note.to_string()),
        }
    }
}

/// Next best types as stored: `[{"type": name, "distance": d}, ...]`.
fn candidates_json(c: &[(String, f64)]) -> Value {
    Value::from(
        c.iter()
            .map(|(t, d)| json!({"type": t, "distance": d}))
            .collect::<Vec<_>>(),
    )
}

struct References {
    /// Indices into the described finds, their type ids and names.
    idx: Vec<usize>,
    type_of: Vec<usize>,
    type_ids: Vec<i64>,
    type_names: Vec<String>,
}

fn references(archive: &Archive, described: &Described) -> Result<References> {
    let mut r = References {
        idx: Vec::new(),
        type_of: Vec::new(),
        type_ids: Vec::new(),
        type_names: Vec::new(),
    };
    for a in archive.assignments(None)? {
        if !a.is_reference {
            continue;
        }
        let Some(i) = described.index_of(a.find_id) else {
            continue;
        };
        let t = match r.type_ids.iter().position(|&t| t == a.type_id) {
            Some(t) => t,
            None => {
                r.type_ids.push(a.type_id);
                r.type_names.push(a.type_name.clone());
                r.type_ids.len() - 1
            }
        };
        r.idx.push(i);
        r.type_of.push(t);
    }
    Ok(r)
}

/// Number of next best types kept with an assignment.
pub const CANDIDATES: usize = 3;

/// Classify finds (all when `targets` is None): each find that is not a reference gets the
/// type of its nearest reference, stored with its confidence, candidates, method and
/// parameters.
pub fn classify(
    archive: &mut Archive,
    described: &Described,
    targets: Option<&[i64]>,
    p: &DistanceParams,
    dparams: &DescriptorParams,
) -> Result<Vec<Classified>> {
    p.check()?;
    let refs = references(archive, described)?;
    if refs.idx.is_empty() {
        return Err(ClassifyError::Invalid(
            "no types with described reference finds: import reference drawings with \
             `sherd import-profile --type T`, mark references with `sherd type add T ID...`, \
             or make types with `sherd cluster`"
                .into(),
        ));
    }
    let ref_desc: Vec<Descriptor> = refs
        .idx
        .iter()
        .map(|&i| described.descriptors[i].clone())
        .collect();
    let ids: Vec<i64> = match targets {
        Some(t) => t.to_vec(),
        None => archive.all_find_ids()?,
    };
    let existing = archive.assignments(Some(&ids))?;
    let params = distance_parameters(p, dparams);
    let method = format!("nearest-reference/{}", p.method.as_str());
    let mut out = Vec::with_capacity(ids.len());
    let mut store: Vec<(i64, Option<NewAssignment>)> = Vec::new();
    for &id in &ids {
        if let Some(a) = existing.iter().find(|a| a.find_id == id && a.is_reference) {
            out.push(Classified {
                find_id: id,
                inventory_no: a.inventory_no.clone(),
                type_name: Some(a.type_name.clone()),
                confidence: None,
                distance: None,
                reference: None,
                candidates: Vec::new(),
                is_reference: true,
                note: Some("a reference of its type".into()),
            });
            continue;
        }
        let inv = archive.inventory_no_of(id)?;
        let Some(q) = described.index_of(id) else {
            out.push(Classified::without_type(
                id,
                inv,
                "no profile to compare (not measured, or not a vessel)",
            ));
            store.push((id, None));
            continue;
        };
        let skip = refs.idx.iter().position(|&i| i == q);
        match similar::assign(
            &described.descriptors[q],
            &ref_desc,
            &refs.type_of,
            p,
            skip,
            CANDIDATES,
        ) {
            Some(a) => {
                let cands: Vec<(String, f64)> = a
                    .candidates
                    .iter()
                    .map(|c| (refs.type_names[c.type_index].clone(), c.distance))
                    .collect();
                let reference = described.inventory[refs.idx[a.best.reference]].clone();
                store.push((
                    id,
                    Some(NewAssignment {
                        type_id: refs.type_ids[a.best.type_index],
                        confidence: a.confidence,
                        is_reference: false,
                        distance: Some(a.best.distance),
                        reference_id: Some(described.ids[refs.idx[a.best.reference]]),
                        candidates: candidates_json(&cands),
                        method: method.clone(),
                        parameters: params.clone(),
                    }),
                ));
                out.push(Classified {
                    find_id: id,
                    inventory_no: inv,
                    type_name: Some(refs.type_names[a.best.type_index].clone()),
                    confidence: a.confidence,
                    distance: Some(a.best.distance),
                    reference: Some(reference),
                    candidates: cands,
                    is_reference: false,
                    note: None,
                });
            }
            None => {
                store.push((id, None));
                out.push(Classified::without_type(
                    id,
                    inv,
                    "not comparable with any reference",
                ));
            }
        }
    }
    for chunk in store.chunks(500) {
        archive.transaction(|tx| -> Result<()> {
            for (id, a) in chunk {
                match a {
                    Some(a) => catalogue::set_assignment(tx, *id, a)?,
                    None => {
                        catalogue::delete_classified(tx, &[*id])?;
                    }
                }
            }
            Ok(())
        })?;
    }
    Ok(out)
}

/// Where to cut the dendrogram.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cut {
    /// At this merge height (distance).
    Height(f64),
    /// Into this many types.
    Count(usize),
    /// At the largest gap between successive merge heights (2 to 30 types).
    LargestGap,
}

/// How [`cluster`] groups: the linkage, the cut and the prefix of the types' names.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterParams {
    pub linkage: Linkage,
    pub cut: Cut,
    pub prefix: String,
}

/// A member's leave-one-out margin and its next best clusters.
type Margin = (Option<f64>, Vec<(String, f64)>);

/// What [`cluster`] made.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClusterReport {
    pub finds: usize,
    pub linkage: Linkage,
    pub cut: Cut,
    /// The height the dendrogram was cut at.
    pub cut_height: f64,
    /// (type name, member inventory numbers) in the order of the types' first members.
    pub types: Vec<(String, Vec<String>)>,
    /// Finds left out: user references keep their types.
    pub kept_user_references: usize,
}

/// Cluster the described finds (all, or `targets`) into types named `{prefix}01`, … The
/// previous clustering's types are replaced; finds that are references of a user type are
/// left out and keep it. Each member becomes a reference of its cluster type, its confidence
/// the leave-one-out distance margin against the other types.
pub fn cluster(
    archive: &mut Archive,
    described: &Described,
    targets: Option<&[i64]>,
    cp: &ClusterParams,
    p: &DistanceParams,
    dparams: &DescriptorParams,
) -> Result<ClusterReport> {
    p.check()?;
    let (how, cut, prefix) = (cp.linkage, cp.cut, cp.prefix.as_str());
    let user_refs: Vec<i64> = archive
        .assignments(None)?
        .into_iter()
        .filter(|a| a.is_reference && !a.method.starts_with("cluster"))
        .map(|a| a.find_id)
        .collect();
    let mut items: Vec<usize> = (0..described.ids.len())
        .filter(|&i| targets.is_none_or(|t| t.contains(&described.ids[i])))
        .collect();
    let before = items.len();
    items.retain(|&i| !user_refs.contains(&described.ids[i]));
    let kept = before - items.len();
    if items.len() < 2 {
        return Err(ClassifyError::Invalid(format!(
            "{} described find(s) to cluster: at least 2 are needed (measure finds first)",
            items.len()
        )));
    }
    let n = items.len();
    let desc = &described.descriptors;
    let dist = |a: usize, b: usize| -> f64 {
        let (x, y) = (&desc[items[a]], &desc[items[b]]);
        // The shorter profile is the query (a sherd slides along a vessel).
        let (q, o) = if x.len() <= y.len() { (x, y) } else { (y, x) };
        similar::distance(q, o, p).unwrap_or(f64::INFINITY)
    };
    let mut m = similar::condensed_matrix(n, f64::INFINITY, dist);
    let max_finite = m
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f32, |a, &b| a.max(b));
    let missing = if max_finite > 0.0 {
        2.0 * max_finite
    } else {
        1.0
    };
    for v in &mut m {
        if !v.is_finite() {
            *v = missing;
        }
    }
    let dg = similar::linkage(n, m, how)?;
    let heights: Vec<f64> = dg.merges.iter().map(|x| x.height).collect();
    let (labels, cut_height) = match cut {
        Cut::Height(h) => (dg.cut_height(h), h),
        Cut::Count(k) => {
            let k = k.clamp(1, n);
            let h = if k < n { heights[n - k - 1] } else { 0.0 };
            (dg.cut_count(k), h)
        }
        Cut::LargestGap => {
            // k types leave the top k − 1 merges undone: the gap is heights[n−k] − heights[n−k−1].
            let kmax = 30.min(n);
            let mut best = (2.min(n), f64::NEG_INFINITY);
            for k in 2..=kmax {
                if n < k + 1 {
                    break;
                }
                let gap = heights[n - k] - heights[n - k - 1];
                if gap > best.1 {
                    best = (k, gap);
                }
            }
            let k = best.0;
            let h = if k < n { heights[n - k - 1] } else { 0.0 };
            (dg.cut_count(k), h)
        }
    };
    let n_types = labels.iter().copied().max().map_or(0, |m| m + 1);
    let width = n_types.to_string().len().max(2);
    let names: Vec<String> = (0..n_types)
        .map(|t| format!("{prefix}{:0width$}", t + 1))
        .collect();
    let method = format!("cluster/{}", how.as_str());
    let params = json!({
        "linkage": how,
        "cut": cut,
        "cut_height": cut_height,
        "distance": p,
        "descriptor": dparams,
        "descriptor_method": DESCRIPTOR_METHOD,
        "finds": n,
    });
    // Leave-one-out margins of each member against the other clusters.
    let member_desc: Vec<Descriptor> = items.iter().map(|&i| desc[i].clone()).collect();
    let margins: Vec<Margin> = (0..n)
        .map(|k| {
            match similar::assign(
                &member_desc[k],
                &member_desc,
                &labels,
                p,
                Some(k),
                CANDIDATES,
            ) {
                Some(a) if a.best.type_index == labels[k] => (
                    a.confidence,
                    a.candidates
                        .iter()
                        .map(|c| (names[c.type_index].clone(), c.distance))
                        .collect(),
                ),
                Some(a) => (
                    Some(0.0),
                    std::iter::once(&a.best)
                        .chain(a.candidates.iter())
                        .filter(|c| c.type_index != labels[k])
                        .take(CANDIDATES)
                        .map(|c| (names[c.type_index].clone(), c.distance))
                        .collect(),
                ),
                None => (None, Vec::new()),
            }
        })
        .collect();
    archive.transaction(|tx| -> Result<()> {
        catalogue::delete_cluster_types(tx)?;
        let mut type_ids = Vec::with_capacity(n_types);
        for name in &names {
            // A user type of the same name would be taken over: refuse.
            let existing: Option<String> = tx
                .query_row("SELECT origin FROM types WHERE name = ?1", [name], |r| {
                    r.get(0)
                })
                .ok();
            if existing.is_some() {
                return Err(ClassifyError::Invalid(format!(
                    "a user type is named `{name}`: choose another --prefix"
                )));
            }
            type_ids.push(catalogue::ensure_type(
                tx,
                name,
                "cluster",
                Some(&method),
                &params,
                Some("made by hierarchical clustering of the profiles"),
            )?);
        }
        for (k, &i) in items.iter().enumerate() {
            let (conf, cands) = &margins[k];
            catalogue::set_assignment(
                tx,
                described.ids[i],
                &NewAssignment {
                    type_id: type_ids[labels[k]],
                    confidence: *conf,
                    is_reference: true,
                    distance: None,
                    reference_id: None,
                    candidates: candidates_json(cands),
                    method: method.clone(),
                    parameters: params.clone(),
                },
            )?;
        }
        Ok(())
    })?;
    let mut types: Vec<(String, Vec<String>)> =
        names.iter().map(|n| (n.clone(), Vec::new())).collect();
    for (k, &i) in items.iter().enumerate() {
        types[labels[k]].1.push(described.inventory[i].clone());
    }
    Ok(ClusterReport {
        finds: n,
        linkage: how,
        cut,
        cut_height,
        types,
        kept_user_references: kept,
    })
}

/// Make finds references of the user type `name` (created if missing).
pub fn add_references(archive: &mut Archive, name: &str, finds: &[i64]) -> Result<()> {
    archive.transaction(|tx| -> Result<()> {
        for &f in finds {
            mark_reference(tx, name, f, json!({}))?;
        }
        Ok(())
    })
}

/// Make `find` a reference of the user type `name` (created if missing) inside `tx`; a
/// clustering's type is refused (the next clustering would replace it).
fn mark_reference(
    tx: &rusqlite::Transaction<'_>,
    name: &str,
    find: i64,
    parameters: Value,
) -> Result<()> {
    let name = name.trim();
    let origin: Option<String> = tx
        .query_row("SELECT origin FROM types WHERE name = ?1", [name], |r| {
            r.get(0)
        })
        .ok();
    if origin.as_deref() == Some("cluster") {
        return Err(ClassifyError::Invalid(format!(
            "`{name}` is a clustering's type: rename it first (`sherd type rename`) to keep \
             it, or choose another type name"
        )));
    }
    let tid = catalogue::ensure_type(tx, name, "user", Some("reference finds"), &json!({}), None)?;
    catalogue::set_assignment(
        tx,
        find,
        &NewAssignment {
            type_id: tid,
            confidence: None,
            is_reference: true,
            distance: None,
            reference_id: None,
            candidates: json!([]),
            method: "reference".into(),
            parameters,
        },
    )?;
    Ok(())
}

/// Options of [`import_drawing`].
#[derive(Debug, Clone, Default)]
pub struct DrawingImport {
    pub inventory_no: Option<String>,
    pub type_name: Option<String>,
    pub svg: SvgProfileParams,
    /// The drawing's top is not the rim (a body sherd).
    pub no_rim: bool,
}

/// What [`import_drawing`] recorded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImportedDrawing {
    pub find_id: i64,
    pub inventory_no: String,
    pub created: bool,
    pub file: String,
    pub sha256: String,
    pub mm_per_unit: Option<f64>,
    pub axis: String,
    pub side: String,
    pub reaches_axis: bool,
    pub type_name: Option<String>,
    pub notes: Vec<String>,
}

/// Import a profile drawing (SVG) as a find without a scan (or as a drawing of the existing
/// find of that inventory number): the original is copied to `drawings/`, the profile read
/// from it stored, its descriptor made, and with a type the find becomes its reference. One
/// transaction: a drawing that cannot be read changes nothing.
pub fn import_drawing(
    archive: &mut Archive,
    path: &Path,
    opts: &DrawingImport,
    dparams: &DescriptorParams,
) -> Result<ImportedDrawing> {
    let bytes = std::fs::read(path).map_err(|source| ClassifyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8(bytes.clone()).map_err(|_| {
        ClassifyError::Invalid(format!(
            "{}: not UTF-8 text, not an SVG file",
            path.display()
        ))
    })?;
    let drawn = parse_svg_profile(&text, path, &opts.svg)?;
    let inventory_no = match &opts.inventory_no {
        Some(n) => n.trim().to_string(),
        None => path
            .file_stem()
            .map(|s| s.to_string_lossy().trim().to_string())
            .unwrap_or_default(),
    };
    if inventory_no.is_empty() {
        return Err(ClassifyError::Invalid(format!(
            "{}: no inventory number (give --inventory-no)",
            path.display()
        )));
    }
    let sha = crate::pipeline::sha256_hex(&bytes);
    let rel = format!("{DRAWINGS_DIR}/{sha}.svg");
    let axis = serde_json::to_value(drawn.axis)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| "assumed".into());
    let side = serde_json::to_value(drawn.side)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| "left".into());
    let profile = json!({
        "outer": drawn.outer,
        "inner": drawn.inner,
        "section": drawn.section,
        "lip": drawn.lip,
        "reaches_axis": drawn.reaches_axis,
        "notes": drawn.notes,
    });
    let parameters = json!({
        "rim": !opts.no_rim,
        "scale_mm_per_unit": opts.svg.scale_mm_per_unit,
        "axis_x": opts.svg.axis_x,
        "side": opts.svg.side.map(|s| serde_json::to_value(s).unwrap_or(Value::Null)),
    });
    let shape = ProfileShape {
        outer: drawn.outer.clone(),
        inner: drawn.inner.clone(),
        mm_per_unit: drawn.mm_per_unit,
        axis_known: axis != "assumed",
        rim: !opts.no_rim,
        base_complete: drawn.reaches_axis,
        drawn: true,
    };
    let descriptor = similar::describe(&shape, dparams)
        .map_err(|e| ClassifyError::Invalid(format!("{}: {e}", path.display())))?;
    // The original first (content-addressed, written atomically), then the rows.
    let dir = archive.root().join(DRAWINGS_DIR);
    std::fs::create_dir_all(&dir).map_err(|source| ClassifyError::Io {
        path: dir.clone(),
        source,
    })?;
    let dest = archive.root().join(&rel);
    if !dest.exists() {
        let tmp = dir.join(format!(".{sha}.svg.tmp"));
        std::fs::write(&tmp, &bytes)
            .and_then(|_| {
                // Originals are read-only in the archive.
                let mut perms = std::fs::metadata(&tmp)?.permissions();
                perms.set_readonly(true);
                std::fs::set_permissions(&tmp, perms)
            })
            .and_then(|_| std::fs::rename(&tmp, &dest))
            .map_err(|source| ClassifyError::Io {
                path: dest.clone(),
                source,
            })?;
    }
    let meta = FindMeta {
        inventory_no: inventory_no.clone(),
        description: Some(format!(
            "Profile drawing {}",
            path.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
        )),
        ..FindMeta::default()
    };
    let pj = params_json(dparams);
    let type_name = opts.type_name.as_ref().map(|t| t.trim().to_string());
    let db_path = archive.db_path().to_path_buf();
    let (find_id, created) = archive.transaction(|tx| -> Result<(i64, bool)> {
        let existing: Option<i64> = tx
            .query_row(
                "SELECT id FROM finds WHERE inventory_no = ?1",
                [&inventory_no],
                |r| r.get(0),
            )
            .ok();
        let (id, created) = match existing {
            Some(id) => (id, false),
            None => catalogue::upsert_find(tx, &meta, &format!("drawing {}", path.display()))?,
        };
        let did = catalogue::insert_drawing(
            tx,
            id,
            &NewDrawing {
                file: rel.clone(),
                original_name: path
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
                original_path: Some(path.display().to_string()),
                sha256: sha.clone(),
                bytes: bytes.len() as u64,
                mm_per_unit: drawn.mm_per_unit,
                axis: axis.clone(),
                side: side.clone(),
                profile: profile.clone(),
                parameters: parameters.clone(),
            },
        )?;
        // A measured find keeps the descriptor of its scan.
        let measured: bool = tx
            .query_row(
                "SELECT EXISTS (SELECT 1 FROM analyses WHERE find_id = ?1 AND kind = 'measure')",
                [id],
                |r| r.get(0),
            )
            .map_err(|source| CatalogueError::Sqlite {
                path: db_path.clone(),
                source,
            })?;
        if !measured {
            catalogue::replace_descriptor(
                tx,
                id,
                "drawing",
                did,
                DESCRIPTOR_METHOD,
                &pj,
                &descriptor.to_bytes(),
                &sha,
            )?;
        }
        if let Some(t) = &type_name {
            mark_reference(tx, t, id, json!({"drawing": rel}))?;
        }
        Ok((id, created))
    })?;
    Ok(ImportedDrawing {
        find_id,
        inventory_no,
        created,
        file: rel,
        sha256: sha,
        mm_per_unit: drawn.mm_per_unit,
        axis,
        side,
        reaches_axis: drawn.reaches_axis,
        type_name,
        notes: drawn.notes,
    })
}
