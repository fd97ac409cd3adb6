//! The catalogue: migrations, refusal of newer schemas, transactions, import semantics.

use std::path::{Path, PathBuf};

use glam::DVec3;
use sherd::catalogue::{
    Archive, CatalogueError, FindFilter, FindMeta, FindSort, MIGRATIONS, SortKey, schema_version,
};
use sherd::import::{self, Outcome};
use sherd::mesh::Mesh;

/// A closed tetrahedron-like box of `size` mm as binary PLY, offset so files differ by `tag`.
fn write_box(path: &Path, size: f64, tag: f64) {
    let s = size;
    let positions = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(s, 0.0, 0.0),
        DVec3::new(s, s, 0.0),
        DVec3::new(0.0, s, 0.0),
        DVec3::new(0.0, 0.0, s + tag),
        DVec3::new(s, 0.0, s + tag),
        DVec3::new(s, s, s + tag),
        DVec3::new(0.0, s, s + tag),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    let mesh = Mesh {
        positions,
        triangles,
        ..Mesh::default()
    };
    let f = std::fs::File::create(path).unwrap();
    sherd::mesh::io::ply::write_binary(std::io::BufWriter::new(f), &mesh, &[], &[]).unwrap();
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn init_creates_layout_and_refuses_second_init() {
    let t = tmp();
    let dir = t.path().join("arch");
    let a = Archive::init(&dir).unwrap();
    assert!(dir.join("catalogue.sqlite").is_file());
    assert!(dir.join("scans").is_dir());
    assert!(dir.join("figures").is_dir());
    assert_eq!(a.current_schema_version().unwrap(), schema_version());
    let applied = a.applied_migrations().unwrap();
    assert_eq!(applied.len(), MIGRATIONS.len());
    assert_eq!(applied[0].1, "0001_initial");
    drop(a);
    assert!(matches!(
        Archive::init(&dir),
        Err(CatalogueError::AlreadyAnArchive { .. })
    ));
    let mode: String = Archive::open(&dir)
        .unwrap()
        .connection()
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
}

#[test]
fn open_of_a_plain_folder_is_a_clear_error() {
    let t = tmp();
    let err = Archive::open(t.path()).err().unwrap();
    assert!(matches!(err, CatalogueError::NotAnArchive { .. }));
    assert!(err.to_string().contains("sherd init"));
    assert!(!t.path().join("catalogue.sqlite").exists());
}

#[test]
fn archive_made_with_first_migration_opens_after_later_ones() {
    let t = tmp();
    let dir = t.path();
    {
        let mut a = Archive::open_at_version(dir, 1).unwrap();
        assert_eq!(a.current_schema_version().unwrap(), 1);
        // history table of migration 2 does not exist yet
        let n: i64 = a
            .connection()
            .query_row(
                "SELECT count(*) FROM sqlite_master WHERE name = 'find_history'",
                [],
                |r| r.get(0),
            )
            .unwrap();
        assert_eq!(n, 0);
        a.transaction(|tx| {
            tx.execute(
                "INSERT INTO finds (inventory_no, site) VALUES ('OLD-1', 'Old site')",
                [],
            )
            .map(|_| ())
            .map_err(|e| CatalogueError::Invalid(e.to_string()))
        })
        .unwrap();
    }
    let a = Archive::open(dir).unwrap();
    assert_eq!(a.current_schema_version().unwrap(), schema_version());
    let id = a.resolve("OLD-1").unwrap();
    let d = a.find_detail(id).unwrap();
    assert_eq!(d.meta.site.as_deref(), Some("Old site"));
    let n: i64 = a
        .connection()
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE name = 'find_history'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(n, 1);
    // migration 2 computed the natural sort key of the old row
    let key: String = a
        .connection()
        .query_row(
            "SELECT inventory_sort FROM finds WHERE inventory_no = 'OLD-1'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(key, sherd::catalogue::natural_key("OLD-1"));
}

#[test]
fn newer_schema_is_refused_and_left_untouched() {
    let t = tmp();
    let dir = t.path();
    drop(Archive::init(dir).unwrap());
    {
        let conn = rusqlite::Connection::open(dir.join("catalogue.sqlite")).unwrap();
        conn.pragma_update(None, "user_version", schema_version() + 5)
            .unwrap();
        conn.pragma_update(None, "journal_mode", "DELETE").unwrap();
    }
    let before = std::fs::read(dir.join("catalogue.sqlite")).unwrap();
    let err = Archive::open(dir).err().unwrap();
    match &err {
        CatalogueError::NewerSchema { found, known, .. } => {
            assert_eq!(*found, schema_version() + 5);
            assert_eq!(*known, schema_version());
        }
        other => panic!("expected NewerSchema, got {other}"),
    }
    assert!(err.to_string().contains("newer"));
    let after = std::fs::read(dir.join("catalogue.sqlite")).unwrap();
    assert_eq!(before, after, "the catalogue file must not change");
    assert!(!dir.join("catalogue.sqlite-wal").exists());
}

#[test]
fn edited_migration_is_detected() {
    let t = tmp();
    drop(Archive::init(t.path()).unwrap());
    let conn = rusqlite::Connection::open(t.path().join("catalogue.sqlite")).unwrap();
    conn.execute(
        "UPDATE schema_migrations SET sha256 = 'x' WHERE version = 1",
        [],
    )
    .unwrap();
    drop(conn);
    assert!(matches!(
        Archive::open(t.path()),
        Err(CatalogueError::MigrationMismatch { .. })
    ));
}

fn manifest(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("finds.csv");
    std::fs::write(
        &p,
        format!(
            "inventory_no,site,context,period,material,object_type,scan,units,description,fabric\n{body}"
        ),
    )
    .unwrap();
    p
}

#[test]
fn manifest_import_with_bad_rows_reports_lines_and_imports_the_rest() {
    let t = tmp();
    let src = t.path().join("src");
    std::fs::create_dir_all(&src).unwrap();
    write_box(&src.join("a.ply"), 40.0, 0.0);
    write_box(&src.join("b.ply"), 50.0, 1.0);
    let m = manifest(
        &src,
        "A-1,Hill,G1,LBA,ceramic,bowl,a.ply,mm,A bowl,coarse\n\
         A-2,Hill,G2,LBA,ceramic,jar,missing.ply,mm,,fine\n\
         A-3,Hill,G3,LBA,ceramic,cup,b.ply,inch,,fine\n\
         ,Hill,G4,LBA,ceramic,cup,,,,\n\
         A-1,Hill,G5,LBA,ceramic,cup,,,,\n\
         A-6,Hill,G6,LBA,ceramic,plate,b.ply,,,\"fine, red\"\n\
         A-7,Hill\n",
    );
    let (reqs, errs) = import::read_manifest(&m).unwrap();
    let lines: Vec<u64> = errs.iter().map(|e| e.line).collect();
    assert_eq!(lines, vec![3, 4, 5, 6, 8], "{errs:#?}");
    assert!(errs[0].reason.contains("missing.ply"));
    assert!(errs[1].reason.contains("inch"));
    assert!(errs[2].reason.contains("empty"));
    assert!(errs[3].reason.contains("line 2"));
    assert!(errs[4].reason.contains("fields"));
    assert_eq!(reqs.len(), 2);

    let mut a = Archive::init(&t.path().join("arch")).unwrap();
    let report = import::import(&mut a, &reqs, |_| {});
    assert_eq!(report.created(), 2, "{report:#?}");
    let d = a.find_detail(a.resolve("A-1").unwrap()).unwrap();
    assert_eq!(d.meta.object_type.as_deref(), Some("bowl"));
    assert_eq!(
        d.meta.attributes,
        vec![("fabric".to_string(), "coarse".to_string())]
    );
    assert_eq!(d.scans.len(), 1);
    let s = &d.scans[0];
    assert_eq!(s.units, "mm");
    assert!(!s.units_guessed);
    assert_eq!(s.faces, 12);
    assert_eq!(s.vertices, 8);
    let copy = a.root().join(&s.file);
    assert!(copy.is_file());
    assert_eq!(
        std::fs::read(&copy).unwrap(),
        std::fs::read(src.join("a.ply")).unwrap()
    );
    assert_eq!(import::file_sha256(&copy).unwrap(), s.sha256);
    assert!(copy.metadata().unwrap().permissions().readonly());
    // units guessed (50 mm box → mm), recorded as a guess and warned about
    let d6 = a.find_detail(a.resolve("A-6").unwrap()).unwrap();
    assert!(d6.scans[0].units_guessed);
    assert_eq!(d6.scans[0].units, "mm");
    assert!(d6.scans[0].warnings.iter().any(|w| w.contains("guessed")));
    assert_eq!(
        d6.meta.attributes,
        vec![("fabric".to_string(), "fine, red".to_string())]
    );

    // re-import: nothing changes
    let again = import::import(&mut a, &reqs, |_| {});
    assert_eq!(again.unchanged(), 2, "{again:#?}");
    assert_eq!(a.count_finds(&FindFilter::default()).unwrap(), 2);
    assert!(import::verify_originals(&a).unwrap().is_empty());
}

#[test]
fn same_content_for_another_find_is_reported_and_not_linked() {
    let t = tmp();
    write_box(&t.path().join("x.ply"), 30.0, 0.0);
    std::fs::copy(t.path().join("x.ply"), t.path().join("y.ply")).unwrap();
    let mut a = Archive::init(&t.path().join("arch")).unwrap();
    let reqs = vec![
        import::request_for_file(&t.path().join("x.ply"), None),
        import::request_for_file(&t.path().join("y.ply"), None),
    ];
    let report = import::import(&mut a, &reqs, |_| {});
    assert!(matches!(report.items[0].outcome, Outcome::Created { .. }));
    match &report.items[1].outcome {
        Outcome::Failed { error } => {
            assert!(
                error.contains("already imported as a scan of find x"),
                "{error}"
            );
            assert!(error.contains("y.ply"));
        }
        other => panic!("expected a duplicate failure, got {other:?}"),
    }
    assert_eq!(a.count_finds(&FindFilter::default()).unwrap(), 1);
}

#[test]
fn a_malformed_scan_fails_its_find_only_and_leaves_no_row() {
    let t = tmp();
    write_box(&t.path().join("good.ply"), 30.0, 0.0);
    std::fs::write(
        t.path().join("bad.ply"),
        b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x01",
    )
    .unwrap();
    let mut a = Archive::init(&t.path().join("arch")).unwrap();
    let reqs = vec![
        import::request_for_file(&t.path().join("bad.ply"), Some(sherd::mesh::Units::Mm)),
        import::request_for_file(&t.path().join("good.ply"), Some(sherd::mesh::Units::Mm)),
    ];
    let report = import::import(&mut a, &reqs, |_| {});
    match &report.items[0].outcome {
        Outcome::Failed { error } => assert!(error.contains("bad.ply"), "{error}"),
        other => panic!("expected failure, got {other:?}"),
    }
    assert!(matches!(report.items[1].outcome, Outcome::Created { .. }));
    assert!(a.resolve("bad").is_err());
    let scans: i64 = a
        .connection()
        .query_row("SELECT count(*) FROM scans", [], |r| r.get(0))
        .unwrap();
    assert_eq!(scans, 1);
}

#[test]
fn list_filters_sort_and_paging() {
    let t = tmp();
    let mut a = Archive::init(t.path()).unwrap();
    a.transaction(|tx| {
        for i in 0..30 {
            let meta = FindMeta {
                inventory_no: format!("F-{i:03}"),
                site: Some(if i % 3 == 0 { "Hill" } else { "Valley" }.into()),
                period: Some(if i < 10 { "Ha A1" } else { "Ha B" }.into()),
                object_type: Some(if i % 2 == 0 { "bowl" } else { "cup" }.into()),
                description: (i == 7).then(|| "zigzag band of impressed dots".into()),
                ..FindMeta::default()
            };
            sherd::catalogue::upsert_find(tx, &meta, "test")?;
        }
        Ok::<_, CatalogueError>(())
    })
    .unwrap();
    let all = FindFilter::default();
    assert_eq!(a.count_finds(&all).unwrap(), 30);
    let page = a.list_finds(&all, FindSort::default(), 10, 5).unwrap();
    let invs: Vec<_> = page.iter().map(|r| r.inventory_no.as_str()).collect();
    assert_eq!(invs, ["F-010", "F-011", "F-012", "F-013", "F-014"]);
    let desc = FindSort {
        key: SortKey::InventoryNo,
        descending: true,
    };
    assert_eq!(
        a.list_finds(&all, desc, 0, 1).unwrap()[0].inventory_no,
        "F-029"
    );
    let hill = FindFilter {
        site: Some("hill".into()),
        ..FindFilter::default()
    };
    assert_eq!(a.count_finds(&hill).unwrap(), 10);
    let text = FindFilter {
        text: Some("ZIGZAG dots".into()),
        ..FindFilter::default()
    };
    let hits = a.list_finds(&text, FindSort::default(), 0, 100).unwrap();
    assert_eq!(hits.len(), 1);
    assert_eq!(hits[0].inventory_no, "F-007");
    // LIKE wildcards in user text are literal
    let pct = FindFilter {
        text: Some("%".into()),
        ..FindFilter::default()
    };
    assert_eq!(a.count_finds(&pct).unwrap(), 0);
    let combo = FindFilter {
        site: Some("Valley".into()),
        period: Some("Ha A1".into()),
        object_type: Some("cup".into()),
        ..FindFilter::default()
    };
    // i < 10, i % 3 != 0, odd: 1, 5, 7
    assert_eq!(a.count_finds(&combo).unwrap(), 3);
}

#[test]
fn a_failed_transaction_leaves_nothing() {
    let t = tmp();
    let mut a = Archive::init(t.path()).unwrap();
    let r: Result<(), CatalogueError> = a.transaction(|tx| {
        sherd::catalogue::upsert_find(
            tx,
            &FindMeta {
                inventory_no: "T-1".into(),
                ..FindMeta::default()
            },
            "test",
        )?;
        Err(CatalogueError::Invalid("stop".into()))
    });
    assert!(r.is_err());
    assert!(a.resolve("T-1").is_err());
    let hist: i64 = a
        .connection()
        .query_row("SELECT count(*) FROM find_history", [], |r| r.get(0))
        .unwrap();
    assert_eq!(hist, 0);
}
