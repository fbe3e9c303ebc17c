//! A `clearbench` moved out of the checkout (as `cargo install` does) finds its assets beside
//! it, in its install prefix's `share/clearbench/assets` or through `CLEARBENCH_ASSETS`, and runs
//! the main job from another folder; an assets folder that lacks the assets is one line, exit 2.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh temporary folder for `name`.
fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("clearbench-moved-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// The built binary placed at `dir/clearbench` (a hard link where the file system allows,
/// else a copy).
fn place_binary(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let exe = dir.join("clearbench");
    let built = env!("CARGO_BIN_EXE_clearbench");
    std::fs::hard_link(built, &exe)
        .or_else(|_| std::fs::copy(built, &exe).map(|_| ()))
        .unwrap_or_else(|e| panic!("{built} to {}: {e}", exe.display()));
    exe
}

/// The checkout's assets linked at `at`.
fn link_assets(at: &Path) {
    if let Some(parent) = at.parent() {
        std::fs::create_dir_all(parent).unwrap_or_else(|e| panic!("{}: {e}", parent.display()));
    }
    std::os::unix::fs::symlink(repo().join("assets"), at)
        .unwrap_or_else(|e| panic!("{}: {e}", at.display()));
}

/// Runs `exe` with `args` in `cwd`, with `CLEARBENCH_ASSETS` set to `assets` or removed.
fn run(exe: &Path, args: &[&str], cwd: &Path, assets: Option<&Path>) -> Output {
    let mut command = Command::new(exe);
    command.args(args).current_dir(cwd);
    match assets {
        Some(dir) => command.env("CLEARBENCH_ASSETS", dir),
        None => command.env_remove("CLEARBENCH_ASSETS"),
    };
    command
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", exe.display()))
}

/// The assets folder `exe` reports (`clearbench assets`) when run in `cwd`.
fn assets_in_use(exe: &Path, cwd: &Path, assets: Option<&Path>) -> PathBuf {
    let out = run(exe, &["assets"], cwd, assets);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
}

#[test]
fn a_moved_binary_runs_the_main_job_from_another_folder_with_assets_beside_it() {
    let root = temp("beside");
    let exe = place_binary(&root.join("bin"));
    link_assets(&root.join("bin/assets"));
    let elsewhere = root.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        assets_in_use(&exe, &elsewhere, None),
        root.join("bin/assets")
    );

    // The main job (TransNet on predicted masks), one episode.
    let out = run(
        &exe,
        &[
            "bench",
            "pick-place",
            "--pose-source",
            "transnet",
            "--episodes",
            "1",
            "--objects",
            "water_cup",
            "--jobs",
            "1",
            "--out",
            "bench",
        ],
        &elsewhere,
        None,
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        elsewhere.join("bench/results.json").is_file(),
        "no results.json in the working folder"
    );
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn an_install_prefix_share_folder_and_the_variable_are_found() {
    let root = temp("prefix");
    let exe = place_binary(&root.join("prefix/bin"));
    link_assets(&root.join("prefix/share/clearbench/assets"));
    assert_eq!(
        assets_in_use(&exe, &root, None),
        root.join("prefix/share/clearbench/assets")
    );
    // The variable wins over every other place.
    link_assets(&root.join("mine"));
    assert_eq!(
        assets_in_use(&exe, &root, Some(&root.join("mine"))),
        root.join("mine")
    );
    let out = run(
        &exe,
        &["simulate", "--seconds", "0.05", "--objects", "0"],
        &root,
        Some(&root.join("mine")),
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn a_variable_naming_a_folder_without_the_assets_is_one_line_and_exit_2() {
    let root = temp("empty");
    let exe = place_binary(&root.join("bin"));
    let empty = root.join("empty");
    std::fs::create_dir_all(&empty).unwrap_or_else(|e| panic!("{e}"));
    for args in [
        &["assets"][..],
        &["simulate", "--seconds", "0.05"],
        &["bench", "pick-place", "--episodes", "1"],
    ] {
        let out = run(&exe, args, &root, Some(&empty));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {stderr}");
        assert!(
            lines[0].contains("CLEARBENCH_ASSETS") && lines[0].contains("robots/fetch/fetch.urdf"),
            "{args:?}: {stderr}"
        );
    }
    // Commands that need no assets do not look for them.
    let out = run(&exe, &["objects"], &root, Some(&empty));
    assert_eq!(out.status.code(), Some(0));
    std::fs::remove_dir_all(&root).ok();
}
