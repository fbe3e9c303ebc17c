//! The same seed gives the same `results.json` (apart from wall times) with any `--jobs` and
//! when sharded and merged, with the oracle and with TransNet (predicted masks, the default
//! calibration error).

use clearbench_sim::objects::{Category, Split};
use clearbench_tasks::{
    BenchOptions, BenchTask, Masks, PoseSource, bench, default_fetch_urdf, merge_results,
};

fn without_wall_times(mut document: serde_json::Value) -> serde_json::Value {
    if let Some(episodes) = document["episodes"].as_array_mut() {
        for e in episodes {
            if let Some(map) = e.as_object_mut() {
                map.remove("wall_secs");
            }
        }
    }
    document
}

#[test]
fn results_do_not_depend_on_the_number_of_jobs() -> Result<(), Box<dyn std::error::Error>> {
    let run = |jobs: usize| {
        bench(&BenchOptions {
            task: BenchTask::PickPlace,
            urdf: default_fetch_urdf(),
            episodes: 2,
            seed: 11,
            categories: vec![Category::WaterCup],
            pose_source: PoseSource::NoisyOracle {
                translation_m: 0.005,
                rotation_deg: 2.0,
                scale_rel: 0.02,
            },
            jobs,
            split: Split::Test,
            out: std::env::temp_dir().join(format!(
                "clearbench-bench-det-{}-{jobs}",
                std::process::id()
            )),
            ..BenchOptions::new(BenchTask::PickPlace)
        })
    };
    let (one, two) = (without_wall_times(run(1)?), without_wall_times(run(2)?));
    assert_eq!(one, two);
    assert_eq!(one["episodes"].as_array().map(Vec::len), Some(2));
    Ok(())
}

#[test]
fn shards_merge_into_the_unsharded_results() -> Result<(), Box<dyn std::error::Error>> {
    let base = std::env::temp_dir().join(format!("clearbench-shards-{}", std::process::id()));
    let options = |shard: Option<(usize, usize)>, out: std::path::PathBuf| BenchOptions {
        task: BenchTask::PickPlace,
        urdf: default_fetch_urdf(),
        episodes: 3,
        seed: 5,
        categories: vec![Category::WaterCup],
        pose_source: PoseSource::Oracle,
        jobs: 2,
        split: Split::Test,
        out,
        shard,
        ..BenchOptions::new(BenchTask::PickPlace)
    };
    let whole = without_wall_times(bench(&options(None, base.join("whole")))?);
    let mut dirs = Vec::new();
    for k in 1..=2 {
        let dir = base.join(format!("shard{k}"));
        bench(&options(Some((k, 2)), dir.clone()))?;
        dirs.push(dir);
    }
    let merged = without_wall_times(merge_results(&dirs, &base.join("merged"))?);
    assert_eq!(whole, merged);
    std::fs::remove_dir_all(&base).ok();
    Ok(())
}

#[test]
fn a_rerun_in_the_same_folder_skips_finished_episodes() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::temp_dir().join(format!("clearbench-resume-{}", std::process::id()));
    let options = BenchOptions {
        task: BenchTask::PickPlace,
        urdf: default_fetch_urdf(),
        episodes: 2,
        seed: 9,
        categories: vec![Category::WaterCup],
        pose_source: PoseSource::Oracle,
        jobs: 2,
        split: Split::Test,
        out: out.clone(),
        ..BenchOptions::new(BenchTask::PickPlace)
    };
    let first = bench(&options)?;
    // Mark episode 0 as if an earlier, interrupted run had finished it, and drop the table.
    let path = out.join("episodes/00000.json");
    let mut episode: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    episode["sim_secs"] = serde_json::json!(12345.0);
    std::fs::write(&path, serde_json::to_string(&episode)?)?;
    std::fs::remove_file(out.join("results.json"))?;
    let second = bench(&options)?;
    assert_eq!(
        second["episodes"][0]["sim_secs"], 12345.0,
        "episode 0 was run again"
    );
    assert_eq!(second["episodes"][1], first["episodes"][1]);
    std::fs::remove_dir_all(&out).ok();
    Ok(())
}

#[test]
fn transnet_results_do_not_depend_on_jobs_or_shards() -> Result<(), Box<dyn std::error::Error>> {
    let base = std::env::temp_dir().join(format!("clearbench-det-tn-{}", std::process::id()));
    let options =
        |jobs: usize, shard: Option<(usize, usize)>, out: std::path::PathBuf| BenchOptions {
            episodes: 2,
            seed: 23,
            pose_source: PoseSource::Transnet {
                masks: Masks::Predicted,
            },
            jobs,
            shard,
            out,
            ..BenchOptions::new(BenchTask::PickPlace)
        };
    let one = without_wall_times(bench(&options(1, None, base.join("one")))?);
    let two = without_wall_times(bench(&options(2, None, base.join("two")))?);
    assert_eq!(one, two);
    let mut dirs = Vec::new();
    for k in 1..=2 {
        let dir = base.join(format!("shard{k}"));
        bench(&options(1, Some((k, 2)), dir.clone()))?;
        dirs.push(dir);
    }
    let merged = without_wall_times(merge_results(&dirs, &base.join("merged"))?);
    assert_eq!(one, merged);
    // Four episodes (two per cup category), each with an estimate of its target.
    let episodes = one["episodes"].as_array().ok_or("no episodes")?;
    assert_eq!(episodes.len(), 4);
    assert!(
        episodes.iter().all(|e| e["pose_error"].is_object()),
        "{one}"
    );
    std::fs::remove_dir_all(&base).ok();
    Ok(())
}
