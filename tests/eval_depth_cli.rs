//! `clearbench eval-depth` with the shipped weights prints the Table 4 JSON the issue names
//! (finite values, percentages within 0–100) and draws the patch preview.

use std::process::Command;

use clearbench_sim::objects::Split;
use clearbench_sim::render::{CameraSpec, DepthProfile};
use clearbench_tasks::{DatasetOptions, generate_dataset};

#[test]
fn eval_depth_prints_table_4_as_json_and_draws_the_preview()
-> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join(format!("clearbench-eval-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let data = dir.join("test");
    generate_dataset(&DatasetOptions {
        out: data.clone(),
        images: 3,
        split: Split::Test,
        seed: 11,
        jobs: 2,
        profile: DepthProfile::L515,
        camera: CameraSpec::default(),
    })?;
    let preview = dir.join("preview.png");
    let out = Command::new(env!("CARGO_BIN_EXE_clearbench"))
        .args(["eval-depth", "--json", "--data"])
        .arg(&data)
        .arg("--preview")
        .arg(&preview)
        .output()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    assert_eq!(json["images"], 3);
    for run in ["with_consistency", "without_consistency", "raw_sensor"] {
        for key in [
            "rmse",
            "rel",
            "mae",
            "delta_1.05",
            "delta_1.10",
            "delta_1.25",
        ] {
            let v = json["depth"][run][key]
                .as_f64()
                .ok_or(format!("depth.{run}.{key}"))?;
            assert!(v.is_finite() && v >= 0.0, "depth.{run}.{key} = {v}");
            if key.starts_with("delta") {
                assert!(v <= 100.0);
            }
        }
    }
    for run in ["with_consistency", "without_consistency"] {
        for key in [
            "rmse",
            "mae",
            "mean_deg",
            "within_11.25",
            "within_22.5",
            "within_30",
        ] {
            let v = json["normals"][run][key]
                .as_f64()
                .ok_or(format!("normals.{run}.{key}"))?;
            assert!((0.0..=180.0).contains(&v), "normals.{run}.{key} = {v}");
        }
    }
    // The shipped weights complete depth far better than the sensor reads it.
    let rmse = |run: &str| json["depth"][run]["rmse"].as_f64().unwrap_or(f64::NAN);
    assert!(
        rmse("with_consistency") < 0.5 * rmse("raw_sensor"),
        "{json:#}"
    );
    // Eight columns of 32 × 32 patches zoomed 4×.
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&preview)?));
    let info = decoder.read_info()?.info().clone();
    assert_eq!(info.width, 8 * 128);
    assert!(info.height >= 128 && info.height % 128 == 0);
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}
