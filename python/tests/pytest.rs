//! Runs the Python package's tests (`python/tests/test_*.py`, pytest) against the extension
//! module this build made, so that `cargo test --release --workspace` tests the Python API too.
//!
//! The interpreter is `$CLEARBENCH_PYTHON`, else the checkout's `.venv` (made with
//! `python3 -m venv .venv` and `python/requirements-test.txt` from the registries when it is
//! missing, as `.ci/run` does).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The checkout.
fn checkout() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `command`, failing the test with its output unless it succeeds.
fn run(command: &mut Command, what: &str) {
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        output.status.success(),
        "{what} failed ({}):\n{}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The Python interpreter with the test requirements installed.
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("CLEARBENCH_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = checkout().join(".venv");
    let python = venv.join("bin").join("python");
    if !python.exists() {
        run(
            Command::new("python3").args(["-m", "venv"]).arg(&venv),
            "python3 -m venv .venv",
        );
        run(
            Command::new(&python)
                .args(["-m", "pip", "install", "--quiet", "-r"])
                .arg(checkout().join("python/requirements-test.txt")),
            "pip install -r python/requirements-test.txt",
        );
    }
    python
}

#[test]
fn the_python_package_passes_its_tests() {
    // The build's folder: this test runs from its `deps` folder, where cargo leaves the
    // extension module it built for this test.
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("no test executable: {e}"));
    let (Some(deps), Some(build)) = (exe.parent(), exe.parent().and_then(Path::parent)) else {
        panic!("{} has no build folder", exe.display())
    };
    let module = deps.join("lib_native.so");
    assert!(
        module.exists(),
        "{} is missing: cargo builds it with the workspace",
        module.display()
    );
    // The package as pip would lay it out: the Python sources and the extension module.
    let site = build.join("python-test").join("site");
    let package = site.join("clearbench");
    let _ = std::fs::remove_dir_all(&site);
    std::fs::create_dir_all(&package).unwrap_or_else(|e| panic!("{}: {e}", package.display()));
    let sources = checkout().join("python/clearbench");
    for entry in std::fs::read_dir(&sources).unwrap_or_else(|e| panic!("{e}")) {
        let path = entry.unwrap_or_else(|e| panic!("{e}")).path();
        if path.is_file() {
            let name = path.file_name().unwrap_or_default();
            std::fs::copy(&path, package.join(name)).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    std::fs::copy(&module, package.join("_native.abi3.so")).unwrap_or_else(|e| panic!("{e}"));
    let binary = build.join("clearbench");
    run(
        Command::new(python())
            .args(["-m", "pytest", "-p", "no:cacheprovider", "-q"])
            .arg(checkout().join("python/tests"))
            .current_dir(build.join("python-test"))
            .env("PYTHONPATH", &site)
            .env("CLEARBENCH_BIN", &binary),
        "pytest python/tests",
    );
}
