//! What logging costs: one oracle pick-and-place episode (benchmark episode 0 of the water-cup
//! list, seed 0) without logs, with an MCAP, with a Rerun recording, and with both
//! (`cargo bench -p clearbench-tasks --bench episode_log`).

use clearbench_sim::objects::Category;
use clearbench_tasks::record::EpisodeLog;
use clearbench_tasks::{BenchOptions, BenchTask, run_one};
use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};

fn episode_log(c: &mut Criterion) {
    let options = BenchOptions {
        episodes: 1,
        categories: vec![Category::WaterCup],
        ..BenchOptions::new(BenchTask::PickPlace)
    };
    let dir = std::env::temp_dir().join(format!("clearbench-bench-log-{}", std::process::id()));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        panic!("{}: {e}", dir.display());
    }
    let logs = [
        ("no_log", EpisodeLog::none()),
        (
            "mcap",
            EpisodeLog {
                mcap: Some(dir.join("e.mcap")),
                ..EpisodeLog::none()
            },
        ),
        (
            "rrd",
            EpisodeLog {
                rrd: Some(dir.join("e.rrd")),
                ..EpisodeLog::none()
            },
        ),
        (
            "mcap_and_rrd",
            EpisodeLog {
                mcap: Some(dir.join("e.mcap")),
                rrd: Some(dir.join("e.rrd")),
                ..EpisodeLog::none()
            },
        ),
    ];
    let mut group = c.benchmark_group("pick_place_episode");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.measurement_time(std::time::Duration::from_secs(20));
    for (name, log) in &logs {
        group.bench_function(*name, |b| {
            b.iter(|| match run_one(&options, 0, log) {
                Ok(r) if r.outcome.failure.is_none() => r,
                Ok(r) => panic!("the episode failed: {r:?}"),
                Err(e) => panic!("{e}"),
            })
        });
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, episode_log);
}
use group::benches;
criterion_main!(benches);
