//! `clearbench report --quick` runs every part of the report on small counts, writes each
//! table, and a second run with the same build and inputs reuses every part and writes the
//! same report byte for byte.

use std::path::PathBuf;
use std::process::Command;

fn report(out: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clearbench"))
        .args(["report", "--quick", "--jobs", "2", "--out"])
        .arg(out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap_or_else(|e| panic!("clearbench report: {e}"))
}

fn read(path: &std::path::Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_quick_report_writes_every_table_and_reuses_its_parts() {
    let out: PathBuf =
        std::env::temp_dir().join(format!("clearbench-report-{}", std::process::id()));
    std::fs::remove_dir_all(&out).ok();

    let first = report(&out);
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(first.status.success(), "first run failed: {stderr}");
    let stdout = String::from_utf8_lossy(&first.stdout);
    assert!(stdout.contains("15 parts (0 reused)"), "{stdout}");
    let text = read(&out.join("report.md"));
    for heading in [
        "## The test dataset",
        "## The train dataset",
        "## The novel dataset",
        "## Table 4: depth completion and surface normals (the novel split)",
        "## Table 1: TransNet and the baseline (the novel split)",
        "## Instance segmentation: mask AP (the novel split)",
        "## Table 2 on the novel split: trials [2]",
        "## Table 4: depth completion and surface normals",
        "## Table 1: TransNet and the baseline",
        "## Instance segmentation: mask AP",
        "## Table 2: the ablation trials",
        "## Table 3: 3D-GCN and Pointformer on true and estimated depth",
        "## The depth sensors on glass",
        "## The robot on the test split",
        "## The robot on the novel split",
    ] {
        assert!(text.contains(heading), "no {heading:?} in the report");
    }
    // Rows of real results, not placeholders.
    for row in [
        "| w consistency |",
        "| mean |",
        "| true | 3D-GCN |",
        "| estimated | Pointformer |",
        "| d415 |",
        "pick-place   water_cup ",
        "pour         wine_cup ",
        "### pour with baseline",
    ] {
        assert!(text.contains(row), "no {row:?} in the report:\n{text}");
    }

    let second = report(&out);
    assert!(
        second.status.success(),
        "second run failed: {}",
        String::from_utf8_lossy(&second.stderr)
    );
    let stdout = String::from_utf8_lossy(&second.stdout);
    assert!(stdout.contains("15 parts (15 reused)"), "{stdout}");
    let again = read(&out.join("report.md"));
    assert_eq!(again, text, "a report of reused parts differs");

    // A part whose stored result is damaged runs again; the others stay reused.
    let damaged = out.join("parts").join("masks.json");
    std::fs::write(&damaged, "{ not json").unwrap_or_else(|e| panic!("{}: {e}", damaged.display()));
    let third = report(&out);
    assert!(third.status.success());
    let stdout = String::from_utf8_lossy(&third.stdout);
    assert!(stdout.contains("15 parts (14 reused)"), "{stdout}");
    std::fs::remove_dir_all(&out).ok();
}
