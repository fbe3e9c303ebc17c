//! `clearbench bench pick-place|pour`: seeded episodes in parallel, the paper's success-rate
//! table and `results.json`.

use std::fs;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use clearbench_sim::render::{DepthProfile, Renderer};
use std::time::Instant;

use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::objects::{Category, Split, all_instances};
use indicatif::{ProgressBar, ProgressStyle};

use crate::record::EpisodeLog;
pub use crate::stats::Rate;
use crate::{
    EpisodeOutcome, EpisodeRun, ExternalEstimator, PoseSource, TaskError, pick_and_place, pour,
};

mod results;

use results::write_atomically;
pub use results::{
    CategorySummary, NetworkWeights, ResultsDocument, merge_results, results_table, speed_summary,
};

/// The benchmark's two tasks, as in the paper's robot table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchTask {
    /// Pick a cup and place it upright on a target.
    PickPlace,
    /// Pick a cup filled with water and pour it into a bowl.
    Pour,
}

impl BenchTask {
    /// The task's name in tables and `results.json`.
    pub fn name(self) -> &'static str {
        match self {
            BenchTask::PickPlace => "pick-place",
            BenchTask::Pour => "pour",
        }
    }

    /// The name of the second stage: `place` or `pour`.
    fn stage(self) -> &'static str {
        match self {
            BenchTask::PickPlace => "place",
            BenchTask::Pour => "pour",
        }
    }
}

/// Options of a benchmark run.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Pick-and-place or pouring.
    pub task: BenchTask,
    /// The robot's URDF.
    pub urdf: PathBuf,
    /// Episodes per object category (the paper runs 20).
    pub episodes: usize,
    /// Seed of the episode list.
    pub seed: u64,
    /// Categories to pick (default water_cup, wine_cup).
    pub categories: Vec<Category>,
    /// Where the robot's pose estimates come from.
    pub pose_source: PoseSource,
    /// The estimator of [`PoseSource::External`] (default none).
    pub external: Option<Arc<dyn ExternalEstimator>>,
    /// The head camera's calibration error, drawn per episode (default 3 mm, 0.3°).
    pub calibration_error: crate::CalibrationError,
    /// Parallel episodes.
    pub jobs: usize,
    /// Split the instances come from (default test: novel to the perception models).
    pub split: Split,
    /// Output folder for `results.json`.
    pub out: PathBuf,
    /// Simulated-time budget of one episode, s (an episode takes about 13 s).
    pub budget_secs: f64,
    /// `(k, n)`: run only the episodes whose index is `k - 1` modulo `n` (1-based shard `k` of
    /// `n`); `None` runs them all.
    pub shard: Option<(usize, usize)>,
    /// A folder for one MCAP file per episode (`episode-00042.mcap`), if any.
    pub mcap_dir: Option<PathBuf>,
    /// A folder for one Rerun recording per episode (`episode-00042.rrd`), if any.
    pub rrd_dir: Option<PathBuf>,
    /// The head camera's depth sensor (default `l515`).
    pub sensor: DepthProfile,
    /// Stage-1 weights instead of the ones trained for the sensor (a cross-sensor test).
    pub stage1_weights: Option<PathBuf>,
    /// Segmentation weights instead of the ones trained for the sensor.
    pub segmentation_weights: Option<PathBuf>,
    /// Stage-2 weights of the camera source (TransNet's or the baseline's) instead of the
    /// shipped ones.
    pub pose_weights: Option<PathBuf>,
}

impl BenchOptions {
    /// The shipped defaults of `task`: clearbench's Fetch, 20 episodes per cup category of the
    /// test split, seed 0, ground-truth poses, one job, 60 s budgets, `out/bench`, every shard,
    /// no logs.
    pub fn new(task: BenchTask) -> Self {
        Self {
            task,
            urdf: crate::default_fetch_urdf(),
            episodes: 20,
            seed: 0,
            categories: vec![Category::WaterCup, Category::WineCup],
            pose_source: PoseSource::Oracle,
            external: None,
            calibration_error: crate::CalibrationError::default(),
            jobs: 1,
            split: Split::Test,
            out: PathBuf::from("out/bench"),
            budget_secs: 60.0,
            shard: None,
            mcap_dir: None,
            rrd_dir: None,
            sensor: DepthProfile::L515,
            stage1_weights: None,
            segmentation_weights: None,
            pose_weights: None,
        }
    }
}

/// Parses `K/N` with `1 ≤ K ≤ N`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), TaskError> {
    let bad = || {
        TaskError::Usage(format!(
            "--shard {text}: expected K/N with 1 ≤ K ≤ N, e.g. 2/4"
        ))
    };
    let (k, n) = text.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// Whether episode `index` of the list belongs to shard `K/N` (1-based `K`): every `N`th
/// episode from the `K`th, so that shards of any list hold about as many episodes each.
fn in_shard(index: usize, (k, n): (usize, usize)) -> bool {
    index % n == k - 1
}

/// Where objects are put down, on the table, m.
pub const PLACE_TARGET_XY: [f64; 2] = [0.75, -0.15];

/// One episode of the list.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeResult {
    /// Position in the list.
    pub index: usize,
    /// Episode seed.
    pub seed: u64,
    /// Object category.
    pub category: Category,
    /// Object instance.
    pub instance: String,
    /// Pouring: the bowl poured into.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bowl: Option<String>,
    /// Pick-and-place: the other objects on the table.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub distractors: Vec<String>,
    /// What happened.
    #[serde(flatten)]
    pub outcome: EpisodeOutcome,
    /// Wall time, s.
    pub wall_secs: f64,
}

/// splitmix64 of a seed and an index: independent, reproducible seeds of episodes and
/// dataset images.
pub(crate) fn episode_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The weights of the sensor of `options`, or those it names.
fn sensor_weights(options: &BenchOptions) -> crate::episode::perceive::SensorWeights {
    crate::episode::perceive::SensorWeights::new(
        options.sensor,
        options.stage1_weights.as_deref(),
        options.segmentation_weights.as_deref(),
        options.pose_weights.as_deref(),
    )
}

/// The weights the camera pose source of `options` loads, `None` for the other sources.
fn network_weights(options: &BenchOptions) -> Option<NetworkWeights> {
    sensor_weights(options).used_by(&options.pose_source)
}

/// What makes two runs into one folder the same run, whose finished episodes the second may
/// read back: everything but the episode list's seed and length, which each episode's file
/// checks itself.
fn run_identity(options: &BenchOptions) -> serde_json::Value {
    serde_json::json!({
        "task": options.task,
        "urdf": options.urdf,
        "pose_source": options.pose_source,
        "estimator": options.external.as_ref().map(|e| e.name()),
        "calibration_error": options.calibration_error,
        "budget_secs": options.budget_secs,
        "split": options.split,
        "sensor": options.sensor,
        "weights": network_weights(options),
    })
}

/// Runs the benchmark and writes `results.json` into `options.out`; returns the results
/// document.
pub fn bench(options: &BenchOptions) -> Result<serde_json::Value, TaskError> {
    check_options(options)?;
    let doc = UrdfDocument::load(&options.urdf, &PackagePath::with_env([]))?;
    let mut list = plan_episodes(options)?;
    if let Some((k, n)) = options.shard {
        parse_shard(&format!("{k}/{n}"))?;
        list.retain(|p| in_shard(p.index, (k, n)));
    }
    for dir in [
        Some(&options.out),
        options.mcap_dir.as_ref(),
        options.rrd_dir.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        fs::create_dir_all(dir)
            .map_err(|e| TaskError::Output(format!("cannot write {}: {e}", dir.display())))?;
    }

    // Resume: episodes already finished in this folder (same index, seed and instance) are
    // read back instead of run again.
    let episodes_dir = options.out.join("episodes");
    // Finished episodes count only for the same run: another pose source, split, sensor or
    // weights starts over.
    let run = run_identity(options);
    let run_path = options.out.join("run.json");
    let same_run = fs::read_to_string(&run_path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|previous| previous == run);
    if !same_run && episodes_dir.exists() {
        fs::remove_dir_all(&episodes_dir).map_err(|e| {
            TaskError::Output(format!("cannot clear {}: {e}", episodes_dir.display()))
        })?;
    }
    fs::create_dir_all(&episodes_dir)
        .map_err(|e| TaskError::Output(format!("cannot write {}: {e}", episodes_dir.display())))?;
    write_atomically(&run_path, &run)?;
    let episode_path = |index: usize| episodes_dir.join(format!("{index:05}.json"));
    let finished = |index: usize, seed: u64, instance: &str| -> Option<EpisodeResult> {
        let text = fs::read_to_string(episode_path(index)).ok()?;
        let r: EpisodeResult = serde_json::from_str(&text).ok()?;
        (r.index == index && r.seed == seed && r.instance == instance).then_some(r)
    };
    let bar = ProgressBar::new(list.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes  {elapsed} elapsed, eta {eta}  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let run_planned = |planned: &Planned, renderer: &Mutex<Renderer>| {
        let Planned {
            index,
            seed,
            instance,
            ..
        } = planned;
        if let Some(done) = finished(*index, *seed, instance) {
            bar.inc(1);
            return Ok(done);
        }
        let start = Instant::now();
        let log = EpisodeLog::in_dirs(
            options.mcap_dir.as_deref(),
            options.rrd_dir.as_deref(),
            *index,
        );
        let outcome = caught(|| run_episode(options, &doc, planned, &log, Some(renderer)));
        bar.inc(1);
        let result = episode_result(planned, outcome, start.elapsed().as_secs_f64());
        let path = episode_path(*index);
        serde_json::to_value(&result)
            .map_err(|e| TaskError::Output(format!("cannot encode an episode: {e}")))
            .and_then(|v| write_atomically(&path, &v))?;
        Ok(result)
    };
    let results = in_workers(&list, options.jobs, run_planned)?;
    bar.finish_and_clear();

    let mut document = ResultsDocument::new(
        options.task,
        options.pose_source,
        options.calibration_error,
        options.seed,
        results,
        &options.categories,
    );
    document.shard = options.shard.map(|(k, n)| format!("{k}/{n}"));
    document.estimator = options.external.as_ref().map(|e| e.name());
    document.sensor = options.sensor.name().into();
    document.weights = network_weights(options);
    let document = document.to_json();
    write_atomically(&options.out.join("results.json"), &document)?;
    Ok(document)
}

/// Fails on options that cannot run: no episodes, jobs or categories, a bad budget, noise or
/// calibration error, or weights that do not load.
fn check_options(options: &BenchOptions) -> Result<(), TaskError> {
    if options.episodes == 0 {
        return Err(TaskError::Usage(
            "--episodes 0: run at least one episode".into(),
        ));
    }
    if options.jobs == 0 {
        return Err(TaskError::Usage("--jobs 0: use at least one job".into()));
    }
    if options.categories.is_empty() {
        return Err(TaskError::Usage(
            "--objects: name at least one category".into(),
        ));
    }
    let c = options.calibration_error;
    crate::CalibrationError::new(c.translation_m, c.rotation_deg)?;
    EpisodeRun {
        pose_source: &options.pose_source,
        external: options.external.as_deref(),
        calibration_error: c,
        budget_secs: options.budget_secs,
        log: &EpisodeLog::none(),
        sensor: options.sensor,
        stage1_weights: options.stage1_weights.as_deref(),
        segmentation_weights: options.segmentation_weights.as_deref(),
        pose_weights: options.pose_weights.as_deref(),
        renderer: None,
    }
    .check()?;
    crate::episode::perceive::check_source(&options.pose_source, &sensor_weights(options))
}

/// The episode list of `options` (every shard): per category, instances of the split in turn;
/// pouring meets every bowl in turn, each cup every bowl once the list is long enough (cups
/// times bowls episodes); pick-and-place scenes hold 0–2 distractors besides.
pub(crate) fn plan_episodes(options: &BenchOptions) -> Result<Vec<Planned>, TaskError> {
    let instances = all_instances();
    let pool_of = |category: Category| -> Vec<String> {
        instances
            .iter()
            .filter(|o| o.category == category && o.split == options.split)
            .map(|o| o.name.clone())
            .collect()
    };
    let bowls = pool_of(Category::Bowl);
    if options.task == BenchTask::Pour && options.categories.contains(&Category::Bowl) {
        return Err(TaskError::Usage(
            "--objects bowl: the pouring task pours from cups (water_cup, wine_cup) into bowls"
                .into(),
        ));
    }
    // Pouring gives cup `i` of round `r` (the cups come round every `n` episodes) bowl
    // `i + r`, so that a round of cups spreads over the bowls (one bowl per round left all
    // but `episodes / n` bowls unused on a split with many cups).
    let everything: Vec<String> = instances
        .iter()
        .filter(|o| o.split == options.split)
        .map(|o| o.name.clone())
        .collect();
    let mut list = Vec::new();
    for &category in &options.categories {
        let pool = pool_of(category);
        for k in 0..options.episodes {
            let index = list.len();
            let seed = episode_seed(options.seed, index);
            let instance = pool[k % pool.len()].clone();
            let (bowl, distractors) = match options.task {
                BenchTask::Pour => {
                    let bowl = (k % pool.len() + k / pool.len()) % bowls.len();
                    (Some(bowls[bowl].clone()), vec![])
                }
                BenchTask::PickPlace => (None, pick_distractors(&everything, &instance, seed)),
            };
            list.push(Planned {
                index,
                seed,
                category,
                instance,
                bowl,
                distractors,
            });
        }
    }
    Ok(list)
}

/// Runs episode `index` of the benchmark list of `options` alone (`options.jobs`,
/// `options.out` and `options.shard` are not used), logging it to `log`.
pub fn run_one(
    options: &BenchOptions,
    index: usize,
    log: &EpisodeLog,
) -> Result<EpisodeResult, TaskError> {
    check_options(options)?;
    let list = plan_episodes(options)?;
    let planned = list.get(index).ok_or_else(|| {
        TaskError::Usage(format!(
            "--episode {index}: the list holds episodes 0 to {}",
            list.len().saturating_sub(1)
        ))
    })?;
    let doc = UrdfDocument::load(&options.urdf, &PackagePath::with_env([]))?;
    log.prepare()?;
    let start = Instant::now();
    let outcome = caught(|| run_episode(options, &doc, planned, log, None));
    Ok(episode_result(
        planned,
        outcome,
        start.elapsed().as_secs_f64(),
    ))
}

/// Runs one episode, turning what stops it into the recorded failure: `timeout` past its
/// budget, `error: ...` for an error, and `crash: ...` with the message for a panic (the run
/// goes on).
fn caught<T>(episode: impl FnOnce() -> Result<T, TaskError>) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(episode)) {
        Ok(Ok(o)) => Ok(o),
        Ok(Err(TaskError::Timeout { .. })) => Err("timeout".to_owned()),
        Ok(Err(e)) => Err(format!("error: {e}")),
        Err(panic) => Err(format!(
            "crash: {}",
            panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_else(|| "panic".into())
        )),
    }
}

/// The result of `planned`, from its outcome or the failure that stopped it.
fn episode_result(
    planned: &Planned,
    outcome: Result<EpisodeOutcome, String>,
    wall_secs: f64,
) -> EpisodeResult {
    let pour = planned.bowl.is_some();
    // A run stopped by an error counts as an episode that neither picked nor placed; its
    // pose error is unknown.
    let outcome = outcome.unwrap_or_else(|failure| EpisodeOutcome {
        place_success: (!pour).then_some(false),
        pour_success: pour.then_some(false),
        failure: Some(failure),
        ..EpisodeOutcome::default()
    });
    EpisodeResult {
        index: planned.index,
        seed: planned.seed,
        category: planned.category,
        instance: planned.instance.clone(),
        bowl: planned.bowl.clone(),
        distractors: planned.distractors.clone(),
        outcome,
        wall_secs,
    }
}

/// One episode of the list.
pub(crate) struct Planned {
    pub index: usize,
    pub seed: u64,
    pub category: Category,
    pub instance: String,
    pub bowl: Option<String>,
    pub distractors: Vec<String>,
}

/// 0–2 distractors for a pick-and-place of `target`, drawn from `seed` among `pool`.
fn pick_distractors(pool: &[String], target: &str, seed: u64) -> Vec<String> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x6469_7374);
    let mut others: Vec<&String> = pool.iter().filter(|n| *n != target).collect();
    let count = rng.random_range(0..=2usize).min(others.len());
    (0..count)
        .map(|_| others.remove(rng.random_range(0..others.len())).clone())
        .collect()
}

/// Runs `work` on every item of `list` in `jobs` worker threads, each with its own head-camera
/// renderer; the results in the list's order, or the error of the first item that failed.
///
/// The workers are plain threads, not a rayon pool of `jobs` threads: the parallel parts of
/// an episode (its frame, TransNet) then run on rayon's global pool, every core, so that
/// `--jobs 1` leaves no core idle while an episode looks. Physics stays on the worker.
fn in_workers<T: Send>(
    list: &[Planned],
    jobs: usize,
    work: impl Fn(&Planned, &Mutex<Renderer>) -> Result<T, TaskError> + Sync,
) -> Result<Vec<T>, TaskError> {
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let done: Mutex<Vec<(usize, Result<T, TaskError>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, list.len().max(1)) {
            scope.spawn(|| {
                let renderer = Mutex::new(Renderer::new());
                while !failed.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(planned) = list.get(k) else { break };
                    let result = work(planned, &renderer);
                    if result.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    done.lock()
                        .unwrap_or_else(|poisoned| poisoned.into_inner())
                        .push((k, result));
                }
            });
        }
    });
    let mut done = done
        .into_inner()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    done.sort_by_key(|(k, _)| *k);
    done.into_iter().map(|(_, result)| result).collect()
}

/// One episode of `options.task`, with the worker's head-camera renderer if it lends one.
fn run_episode(
    options: &BenchOptions,
    doc: &UrdfDocument,
    planned: &Planned,
    log: &EpisodeLog,
    renderer: Option<&Mutex<Renderer>>,
) -> Result<EpisodeOutcome, TaskError> {
    let run = EpisodeRun {
        pose_source: &options.pose_source,
        external: options.external.as_deref(),
        calibration_error: options.calibration_error,
        budget_secs: options.budget_secs,
        log,
        sensor: options.sensor,
        stage1_weights: options.stage1_weights.as_deref(),
        segmentation_weights: options.segmentation_weights.as_deref(),
        pose_weights: options.pose_weights.as_deref(),
        renderer,
    };
    let (instance, seed) = (planned.instance.as_str(), planned.seed);
    match planned.bowl.as_deref() {
        None => pick_and_place(
            doc,
            instance,
            &planned.distractors,
            seed,
            PLACE_TARGET_XY,
            &run,
        ),
        Some(bowl) => pour(doc, instance, bowl, seed, &run),
    }
}

#[cfg(test)]
mod tests;
