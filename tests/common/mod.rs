//! Helpers shared by the integration tests (each test file uses what it needs).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `../shared/data`, or `None` with a notice when it is absent (a user's clone). With `CI`
/// set its absence is a failure: the tests on real scans must never pass silently.
pub fn shared_data() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "CI is set but the shared data folder {} is missing",
            dir.display()
        );
    }
    eprintln!(
        "notice: {} is absent; skipping the test on real scans",
        dir.display()
    );
    None
}

/// A scan read with the given unit, in millimetres.
pub fn load(path: &Path, units: sherd::mesh::Units) -> sherd::mesh::Mesh {
    sherd::mesh::io::load(path, &sherd::mesh::io::LoadOptions { units: Some(units) })
        .unwrap_or_else(|e| panic!("{e}"))
        .mesh
}
