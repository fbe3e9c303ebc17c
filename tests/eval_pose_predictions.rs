//! `clearbench eval-pose --export FILE` writes TransNet's per-object estimates in the
//! predictions format, and `eval-pose --predictions FILE` scores them back to the same table;
//! a missing or malformed predictions file is one clear line and exit 2.

use std::path::Path;
use std::process::Command;

use clearbench_sim::objects::Split;
use clearbench_sim::render::{CameraSpec, DepthProfile};
use clearbench_tasks::{DatasetOptions, generate_dataset};

/// `eval-pose` with `args` on `data`; its JSON.
fn eval_pose(data: &Path, args: &[&str]) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let out = Command::new(env!("CARGO_BIN_EXE_clearbench"))
        .args(["eval-pose", "--json", "--data"])
        .arg(data)
        .args(args)
        .output()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(serde_json::from_slice(&out.stdout)?)
}

#[test]
fn exported_predictions_score_to_the_same_table() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join(format!("clearbench-predictions-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let data = dir.join("test");
    generate_dataset(&DatasetOptions {
        out: data.clone(),
        images: 6,
        split: Split::Test,
        seed: 5,
        jobs: 2,
        profile: DepthProfile::L515,
        camera: CameraSpec::default(),
    })?;
    for masks in ["gt", "predicted"] {
        let file = dir.join(format!("transnet-{masks}.json"));
        let file_arg = file.display().to_string();
        let table = eval_pose(&data, &["--masks", masks, "--export", &file_arg])?;
        let predictions: serde_json::Value = serde_json::from_slice(&std::fs::read(&file)?)?;
        assert_eq!(predictions["format"], "clearbench-pose-predictions");
        let count = predictions["predictions"].as_array().map_or(0, Vec::len);
        let objects = table["objects"].as_u64().unwrap_or(0) as usize;
        let failures = table["failures"].as_u64().unwrap_or(0) as usize;
        assert!(
            count > 0 && count == objects - failures,
            "{count} of {objects}"
        );
        let rescored = eval_pose(&data, &["--predictions", &file_arg])?;
        for key in ["per_category", "mean", "objects", "failures"] {
            assert_eq!(rescored[key], table[key], "{masks} masks: {key}");
        }
        for key in ["median_translation_cm", "median_rotation_deg"] {
            let (a, b) = (
                rescored[key].as_f64().unwrap_or(f64::NAN),
                table[key].as_f64().unwrap_or(f64::NAN),
            );
            assert!((a - b).abs() < 1e-9, "{masks} masks: {key} {a} against {b}");
        }
    }
    // A file that is not one, and a pose that is not rigid: one line naming it, exit 2.
    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"format": "nocs", "version": 1, "predictions": []}"#,
    )?;
    let skewed = dir.join("skewed.json");
    std::fs::write(
        &skewed,
        r#"{"format": "clearbench-pose-predictions", "version": 1, "predictions": [
            {"image": 0, "object": 1, "category": "bowl", "score": 1.0,
             "camera_from_object": [[2,0,0,0],[0,1,0,0],[0,0,1,0.5],[0,0,0,1]],
             "size": [0.1, 0.1, 0.05]}]}"#,
    )?;
    for (file, culprit) in [(&bad, "format nocs"), (&skewed, "prediction 0")] {
        let out = Command::new(env!("CARGO_BIN_EXE_clearbench"))
            .args(["eval-pose", "--data"])
            .arg(&data)
            .arg("--predictions")
            .arg(file)
            .output()?;
        let stderr = String::from_utf8_lossy(&out.stderr);
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert_eq!(lines.len(), 1, "{lines:#?}");
        assert!(lines[0].contains(culprit), "{}", lines[0]);
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}
