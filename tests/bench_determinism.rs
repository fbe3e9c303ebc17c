//! The same seed gives the same `results.json` (apart from wall times) with any `--jobs`.

use clearbench_sim::objects::{Category, Split};
use clearbench_tasks::{BenchOptions, PoseSource, bench_pick_place, default_fetch_urdf};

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
        bench_pick_place(&BenchOptions {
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
        })
    };
    let (one, two) = (without_wall_times(run(1)?), without_wall_times(run(2)?));
    assert_eq!(one, two);
    assert_eq!(one["episodes"].as_array().map(Vec::len), Some(2));
    Ok(())
}
