//! Fixed-seed oracle pouring episodes succeed (the cup is picked and ≥ 70 % of its water ends in
//! the bowl), and the pouring benchmark writes the documented `results.json`.

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::objects::Category;
use clearbench_tasks::{
    BenchOptions, BenchTask, EpisodeRun, POUR_SUCCESS_FRACTION, PoseSource, bench,
    default_fetch_urdf, pour,
};

#[test]
fn oracle_pour_from_a_wine_glass() -> Result<(), Box<dyn std::error::Error>> {
    let doc = UrdfDocument::load(&default_fetch_urdf(), &PackagePath::default())?;
    let outcome = pour(
        &doc,
        "wine_cup_11",
        "bowl_11",
        3,
        &EpisodeRun::new(&PoseSource::Oracle),
    )?;
    println!("{outcome:?}");
    assert!(
        outcome.pick_success && outcome.pour_success == Some(true),
        "{outcome:?}"
    );
    assert!(outcome.pour_fraction >= Some(POUR_SUCCESS_FRACTION));
    Ok(())
}

#[test]
fn pour_benchmark_results_follow_the_schema() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::temp_dir().join(format!("clearbench-pour-{}", std::process::id()));
    let document = bench(&BenchOptions {
        episodes: 1,
        categories: vec![Category::WaterCup],
        out: out.clone(),
        ..BenchOptions::new(BenchTask::Pour)
    })?;
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json"))?)?;
    assert_eq!(written, document);
    assert_eq!(document["task"], "pour");
    let episode = &document["episodes"][0];
    for key in [
        "index",
        "seed",
        "category",
        "instance",
        "bowl",
        "pick_success",
        "pour_success",
        "pour_fraction",
        "pose_error",
        "failure",
        "wall_secs",
        "sim_secs",
    ] {
        assert!(
            episode.get(key).is_some(),
            "episode lacks `{key}`: {episode}"
        );
    }
    assert!(episode.get("place_success").is_none(), "{episode}");
    assert_eq!(episode["pick_success"], true, "{episode}");
    assert_eq!(episode["pour_success"], true, "{episode}");
    let summary = &document["summary"]["water_cup"];
    assert_eq!(summary["pour"]["successes"], 1, "{summary}");
    assert!(summary.get("place").is_none(), "{summary}");
    let table = clearbench_tasks::results_table(&document);
    assert!(
        table.contains("#Pour") && table.contains("pour "),
        "{table}"
    );
    std::fs::remove_dir_all(&out).ok();
    Ok(())
}
