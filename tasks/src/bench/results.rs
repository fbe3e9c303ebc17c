//! The results document of a run: per category and per instance, with intervals over
//! instances; merging shards into it; and its table.

use std::fs;
use std::path::{Path, PathBuf};

use clearbench_sim::objects::Category;

use super::{BenchTask, EpisodeResult};
use crate::stats::median;
use crate::{PoseSource, Rate, TaskError};

/// An instance's name, its (picks, attempts) and its (stage successes, picks).
type InstanceCounts<'a> = (&'a str, (usize, usize), (usize, usize));

/// A benchmark run's `results.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResultsDocument {
    /// Pick-and-place or pouring.
    pub task: BenchTask,
    /// Where the detections came from.
    pub pose_source: PoseSource,
    /// The name of the [`PoseSource::External`] estimator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<String>,
    /// The head camera's calibration error.
    pub calibration_error: crate::CalibrationError,
    /// Seed of the episode list.
    pub seed: u64,
    /// The head camera's depth sensor (`l515` for results written before it was recorded).
    #[serde(default = "default_sensor")]
    pub sensor: String,
    /// The weights a camera pose source ran with (none for the oracles and the external
    /// source, and in results written before they were recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<NetworkWeights>,
    /// `K/N` for one shard of the list.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// The episodes, by index.
    pub episodes: Vec<EpisodeResult>,
    /// Per category name: its rates.
    pub summary: std::collections::BTreeMap<String, CategorySummary>,
}

/// The folders of the weights a camera pose source loads.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NetworkWeights {
    /// Stage 1 (depth completion, normals).
    pub stage1: PathBuf,
    /// The instance segmentation (none with the renderer's masks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segmentation: Option<PathBuf>,
    /// Stage 2: TransNet's or the baseline's.
    pub pose: PathBuf,
}

/// The rates of one category (or of one instance).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CategorySummary {
    /// Picks out of episodes.
    pub pick: Rate,
    /// Pick-and-place: places out of picks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place: Option<Rate>,
    /// Pouring: pours out of picks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pour: Option<Rate>,
    /// Per instance name: its rates (empty in an instance's own row).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub instances: std::collections::BTreeMap<String, CategorySummary>,
}

impl CategorySummary {
    /// Rates of `task` from `(picks, attempts)` and `(stage successes, picks)` per instance.
    fn new(task: BenchTask, pick: &[(usize, usize)], stage: &[(usize, usize)]) -> Self {
        let stage = Some(Rate::over_instances(stage));
        Self {
            pick: Rate::over_instances(pick),
            place: stage.filter(|_| task == BenchTask::PickPlace),
            pour: stage.filter(|_| task == BenchTask::Pour),
            instances: Default::default(),
        }
    }

    /// The second stage's rate: place or pour.
    pub fn stage(&self) -> Option<&Rate> {
        self.place.as_ref().or(self.pour.as_ref())
    }
}

fn default_sensor() -> String {
    "l515".into()
}

impl ResultsDocument {
    /// The document of `episodes` of a run: sorted by index, with per category the rates over
    /// its episodes (intervals over instances) and per instance.
    pub(super) fn new(
        task: BenchTask,
        pose_source: PoseSource,
        calibration_error: crate::CalibrationError,
        seed: u64,
        mut episodes: Vec<EpisodeResult>,
        categories: &[Category],
    ) -> Self {
        episodes.sort_by_key(|r| r.index);
        let mut summary = std::collections::BTreeMap::new();
        for &category in categories {
            let of: Vec<&EpisodeResult> =
                episodes.iter().filter(|r| r.category == category).collect();
            let mut names: Vec<&str> = of.iter().map(|r| r.instance.as_str()).collect();
            names.sort();
            names.dedup();
            // Per instance: (picks, attempts) and (stage successes, picks).
            let counts: Vec<InstanceCounts> = names
                .iter()
                .map(|name| {
                    let mine: Vec<&&EpisodeResult> =
                        of.iter().filter(|r| r.instance == *name).collect();
                    let picks = mine.iter().filter(|r| r.outcome.pick_success).count();
                    let stage = mine.iter().filter(|r| r.outcome.stage_success()).count();
                    (*name, (picks, mine.len()), (stage, picks))
                })
                .collect();
            let pick: Vec<(usize, usize)> = counts.iter().map(|c| c.1).collect();
            let stage: Vec<(usize, usize)> = counts.iter().map(|c| c.2).collect();
            let mut rates = CategorySummary::new(task, &pick, &stage);
            rates.instances = counts
                .iter()
                .map(|(name, pick, stage)| {
                    let row = CategorySummary::new(task, &[*pick], &[*stage]);
                    ((*name).to_owned(), row)
                })
                .collect();
            summary.insert(category.name().to_owned(), rates);
        }
        Self {
            task,
            pose_source,
            estimator: None,
            calibration_error,
            seed,
            sensor: default_sensor(),
            weights: None,
            shard: None,
            episodes,
            summary,
        }
    }

    /// The document as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_else(|e| serde_json::json!({ "error": e.to_string() }))
    }
}

/// Merges the `results.json` of shard runs (folders) into one document, written into `out`:
/// the same as an unsharded run of the same list, apart from wall times.
pub fn merge_results(dirs: &[PathBuf], out: &Path) -> Result<serde_json::Value, TaskError> {
    if dirs.is_empty() {
        return Err(TaskError::Usage(
            "bench merge: name the shard folders to merge".into(),
        ));
    }
    let mut episodes: Vec<EpisodeResult> = Vec::new();
    type Header = (
        BenchTask,
        PoseSource,
        crate::CalibrationError,
        u64,
        String,
        Option<NetworkWeights>,
    );
    let mut header: Option<Header> = None;
    let mut estimator = None;
    for dir in dirs {
        let path = dir.join("results.json");
        let text = fs::read_to_string(&path)
            .map_err(|e| TaskError::Input(format!("cannot read {}: {e}", path.display())))?;
        let doc: ResultsDocument = serde_json::from_str(&text).map_err(|e| {
            TaskError::Input(format!("{}: not a results file: {e}", path.display()))
        })?;
        let this = (
            doc.task,
            doc.pose_source,
            doc.calibration_error,
            doc.seed,
            doc.sensor,
            doc.weights,
        );
        estimator = estimator.or(doc.estimator);
        match &header {
            None => header = Some(this),
            Some(h) if *h != this => {
                return Err(TaskError::Input(format!(
                    "{}: another run (task, pose source, calibration error, seed, sensor or weights differ)",
                    path.display()
                )));
            }
            Some(_) => {}
        }
        episodes.extend(doc.episodes);
    }
    episodes.sort_by_key(|e| e.index);
    episodes.dedup_by_key(|e| e.index);
    let Some((task, pose_source, calibration_error, seed, sensor, weights)) = header else {
        unreachable!("dirs is not empty")
    };
    let mut categories: Vec<Category> = episodes.iter().map(|e| e.category).collect();
    categories.sort();
    categories.dedup();
    let mut document = ResultsDocument::new(
        task,
        pose_source,
        calibration_error,
        seed,
        episodes,
        &categories,
    );
    document.estimator = estimator;
    document.sensor = sensor;
    document.weights = weights;
    let document = document.to_json();
    fs::create_dir_all(out)
        .map_err(|e| TaskError::Output(format!("cannot write {}: {e}", out.display())))?;
    write_atomically(&out.join("results.json"), &document)?;
    Ok(document)
}

pub(super) fn write_atomically(path: &Path, document: &serde_json::Value) -> Result<(), TaskError> {
    let io = |e: std::io::Error| TaskError::Output(format!("cannot write {}: {e}", path.display()));
    let text = serde_json::to_string_pretty(document)
        .map_err(|e| TaskError::Output(format!("cannot encode results: {e}")))?;
    let tmp = path.with_extension("json.tmp");
    fs::write(&tmp, text).map_err(io)?;
    fs::rename(&tmp, path).map_err(io)
}

/// How fast the run's episodes ran, a line: their wall time in all, and per category the
/// median (the upper middle for an even count) and range over its episodes of simulated
/// time over wall time; `None` for a document with no timed episode, or not a results
/// document. Episodes run in parallel (`--jobs`) each count their own wall time.
pub fn speed_summary(document: &serde_json::Value) -> Option<String> {
    let document: ResultsDocument = serde_json::from_value(document.clone()).ok()?;
    let mut by_category: std::collections::BTreeMap<&str, Vec<f64>> = Default::default();
    let mut wall_secs = 0.0;
    for episode in &document.episodes {
        let sim_secs = episode.outcome.sim_secs;
        if !(episode.wall_secs > 0.0 && sim_secs.is_finite() && episode.wall_secs.is_finite()) {
            continue;
        }
        wall_secs += episode.wall_secs;
        by_category
            .entry(episode.category.name())
            .or_default()
            .push(sim_secs / episode.wall_secs);
    }
    let count: usize = by_category.values().map(Vec::len).sum();
    let categories: Vec<String> = by_category
        .into_iter()
        .filter_map(|(name, speeds)| {
            let low = speeds.iter().copied().fold(f64::INFINITY, f64::min);
            let high = speeds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let median = median(speeds)?;
            Some(format!("{name} {median:.1}x ({low:.1}–{high:.1})"))
        })
        .collect();
    if categories.is_empty() {
        return None;
    }
    Some(format!(
        "Speed: {count} episodes in {wall_secs:.1} s of episode wall time; real time per \
         episode, median (range): {}\n",
        categories.join(", ")
    ))
}

/// The paper's robot table for a results document: per category the pooled rates with their
/// 95 % intervals over instances (Wilson where there is one instance), then a row per
/// instance.
pub fn results_table(document: &serde_json::Value) -> String {
    let document: ResultsDocument = match serde_json::from_value(document.clone()) {
        Ok(d) => d,
        Err(e) => return format!("not a results document: {e}\n"),
    };
    let task = document.task;
    let stage = task.stage();
    let stage_title = format!("{}{}", stage[..1].to_uppercase(), &stage[1..]);
    let mut out = format!(
        "{:<12} {:<18} {:>6} {:>22} {:>7} {:>22}\n",
        "Task",
        "Objects",
        "#Pick",
        "Success Rate (95 % CI)",
        format!("#{stage_title}"),
        "Success Rate (95 % CI)"
    );
    let cell = |r: Option<&Rate>| -> (usize, String) {
        let Some(r) = r else {
            return (0, "-".into());
        };
        let [low, high] = r.ci95_instances.unwrap_or(r.ci95);
        let text = format!(
            "{:.1}% ({:.0}–{:.0})",
            r.rate * 100.0,
            low * 100.0,
            high * 100.0
        );
        (r.attempts, text)
    };
    let mut row = |name: &str, s: &CategorySummary| {
        let (picks, pick) = cell(Some(&s.pick));
        let (stages, second) = cell(s.stage());
        out.push_str(&format!(
            "{:<12} {:<18} {:>6} {:>22} {:>7} {:>22}\n",
            task.name(),
            name,
            picks,
            pick,
            stages,
            second
        ));
    };
    for (category, s) in &document.summary {
        row(category, s);
        for (name, i) in &s.instances {
            row(&format!("  {name}"), i);
        }
    }
    out.push_str(
        "Intervals: Wilson over the episodes' effective number (count / design effect of \
         sharing instances); plain Wilson for a single instance.\n",
    );
    out
}
