//! What the integration tests share: where the manufacturer's Fetch description is. The root
//! tests and the crates' tests (through `#[path]`) include this one file.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The environment variable naming the folder that holds `fetch_description/`.
pub const REFERENCE_ENV: &str = "CLEARBENCH_REFERENCE_DIR";

/// The folder holding the manufacturer's `fetch_description/`: `CLEARBENCH_REFERENCE_DIR`, or
/// `../shared/reference` beside the checkout. Where neither exists, prints one line saying
/// that `what` is skipped and returns `None` (a fresh clone has no `../shared`; CI checks it
/// has one before it runs the tests). A variable naming a folder without the description is
/// a mistake and fails the test.
pub fn reference_dir(what: &str) -> Option<PathBuf> {
    let urdf = |dir: &PathBuf| dir.join("fetch_description/robots/fetch.urdf");
    if let Some(dir) = std::env::var_os(REFERENCE_ENV).filter(|v| !v.is_empty()) {
        let dir = PathBuf::from(dir);
        assert!(
            urdf(&dir).is_file(),
            "{REFERENCE_ENV}={}: no fetch_description/robots/fetch.urdf there",
            dir.display()
        );
        return Some(dir);
    }
    // The checkout: the first folder up from the including crate that holds `Cargo.lock`.
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let checkout = crate_dir
        .ancestors()
        .find(|d| d.join("Cargo.lock").is_file())
        .unwrap_or(crate_dir);
    let beside = checkout.join("../shared/reference");
    if urdf(&beside).is_file() {
        return Some(beside);
    }
    // Straight to stderr, past the test harness's capture, so that `cargo test` shows it.
    let line = format!(
        "skipped: {what} needs the manufacturer's Fetch description (set {REFERENCE_ENV} or place ../shared/reference)\n"
    );
    std::io::stderr().write_all(line.as_bytes()).ok();
    None
}
