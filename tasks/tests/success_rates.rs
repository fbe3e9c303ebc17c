//! The benchmark's success rates, measured: pick and place and pouring with the oracle and
//! with TransNet (predicted masks, the default calibration error), on fixed seeds that are not
//! the README's. Each threshold sits a little below the rate this build measured on the same
//! episodes (stated beside it), so that a real regression, such as a grasp planned 3 cm low,
//! fails the test.

use clearbench_sim::objects::Category;
use clearbench_tasks::{BenchOptions, BenchTask, Masks, PoseSource, bench, results_table};

/// Successes of the first and second stage over every category of a run.
fn run(
    task: BenchTask,
    pose_source: PoseSource,
    episodes: usize,
    seed: u64,
) -> Result<(usize, usize, usize), Box<dyn std::error::Error>> {
    let out = std::env::temp_dir().join(format!(
        "clearbench-rates-{}-{}-{seed}-{}",
        std::process::id(),
        task.name(),
        pose_source.name().replace(' ', "-")
    ));
    let document = bench(&BenchOptions {
        episodes,
        seed,
        pose_source,
        categories: vec![Category::WaterCup, Category::WineCup],
        jobs: 2,
        out: out.clone(),
        ..BenchOptions::new(task)
    })?;
    println!("{}", results_table(&document));
    let list = document["episodes"].as_array().ok_or("no episodes")?;
    for e in list {
        if let Some(f) = e["failure"].as_str() {
            println!("episode {} {}: {f}", e["index"], e["instance"]);
        }
    }
    let picks = list.iter().filter(|e| e["pick_success"] == true).count();
    let stage = list
        .iter()
        .filter(|e| e["place_success"] == true || e["pour_success"] == true)
        .count();
    std::fs::remove_dir_all(&out).ok();
    Ok((list.len(), picks, stage))
}

const TRANSNET: PoseSource = PoseSource::Transnet {
    masks: Masks::Predicted,
};

#[test]
fn pick_and_place_with_the_oracle() -> Result<(), Box<dyn std::error::Error>> {
    // Measured with this build: 20 picks and 20 places of 20.
    let (n, picks, places) = run(BenchTask::PickPlace, PoseSource::Oracle, 10, 101)?;
    assert_eq!(n, 20);
    assert!(
        picks >= 19 && places >= 18,
        "{picks} picks, {places} places"
    );
    Ok(())
}

#[test]
fn pick_and_place_with_transnet() -> Result<(), Box<dyn std::error::Error>> {
    // Measured with this build: 20 picks and 19 places of 20.
    let (n, picks, places) = run(BenchTask::PickPlace, TRANSNET, 10, 101)?;
    assert_eq!(n, 20);
    assert!(
        picks >= 18 && places >= 17,
        "{picks} picks, {places} places"
    );
    Ok(())
}

#[test]
fn pouring_with_the_oracle() -> Result<(), Box<dyn std::error::Error>> {
    // Measured with this build: 20 picks and 20 pours of 20.
    let (n, picks, pours) = run(BenchTask::Pour, PoseSource::Oracle, 10, 102)?;
    assert_eq!(n, 20);
    assert!(picks >= 19 && pours >= 18, "{picks} picks, {pours} pours");
    Ok(())
}

#[test]
fn pouring_with_transnet() -> Result<(), Box<dyn std::error::Error>> {
    // Measured with this build: 20 picks and 20 pours of 20.
    let (n, picks, pours) = run(BenchTask::Pour, TRANSNET, 10, 102)?;
    assert_eq!(n, 20);
    assert!(picks >= 19 && pours >= 18, "{picks} picks, {pours} pours");
    Ok(())
}
