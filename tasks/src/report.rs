//! `clearbench report`: the evaluations and benchmarks behind the README's tables, run (or
//! reused) and written into one Markdown report.
//!
//! The report is a list of parts (the test, training and novel datasets; Table 4, Table 1
//! and mask AP on the test and on the novel split; Table 2, its trials 4–6 scored on the
//! novel split, Table 3; the sensors; the robot on the test and the novel split). Each part has a
//! key: the SHA-256 of its name, its parameters, the keys of the parts it reads, the running
//! executable and the shipped weights and robot. A part whose stored key matches is reused;
//! any other is run again in its own work folder (`DIR/work/NAME-KEY/`), where the long
//! steps resume: datasets pick up at the first missing image, benchmarks at the first
//! unfinished episode, trainings at their last checkpoint. Parts run one after another, each
//! with `jobs` threads.
//!
//! `DIR/report.md` is assembled from the parts' stored Markdown, so a report that reused
//! every part is byte-identical to the one that ran them.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clearbench_perception::evaluation::PoseScores;
use clearbench_perception::inference::DepthSource;
use clearbench_perception::training::PoseTrainOptions;
use clearbench_sim::objects::Split;
use clearbench_sim::render::{CameraSpec, DepthProfile};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

use crate::bench::{BenchOptions, BenchTask, ResultsDocument, bench, results_table};
use crate::dataset_cmd::{DatasetOptions, generate_dataset};
use crate::episode::PoseSource;
use crate::instances_chart::{InstancePoint, draw_instance_chart, instance_points, instance_table};
use crate::pose_cmd::{TRIALS, Trial, eval_pose, pose_table, train_trial};
use crate::segmentation_cmd::{
    Masks, default_segmentation_weights, eval_segmentation, segmentation_table,
};
use crate::sensors_cmd::{SensorsOptions, compare_sensors, sensors_table};
use crate::stage1_cmd::{
    default_baseline_weights, default_pose_weights, default_stage1_weights, eval_depth,
    evaluation_table,
};
use crate::{TaskError, assets_dir, default_fetch_urdf};

/// What `clearbench report` is asked for.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// Folder of the report, its parts and their work folders.
    pub out: PathBuf,
    /// The reduced report: a few images, steps and episodes per table, in minutes.
    pub quick: bool,
    /// Threads of the parts that render or run episodes in parallel.
    pub jobs: usize,
}

/// What happened to one part.
#[derive(Clone, Debug, Serialize)]
pub struct PartOutcome {
    /// Its name (`table4`, `robot-test`, …).
    pub name: String,
    /// Whether its stored result was reused.
    pub reused: bool,
    /// Seconds it took when it ran.
    pub seconds: f64,
}

/// A finished report.
#[derive(Clone, Debug)]
pub struct ReportSummary {
    /// `DIR/report.md`.
    pub report: PathBuf,
    /// Every part, in the report's order.
    pub parts: Vec<PartOutcome>,
}

/// The sizes a report runs at: the README's, or the quick ones.
#[derive(Clone, Debug, Serialize)]
struct Scale {
    /// `quick` or `full`.
    name: &'static str,
    test_images: usize,
    train_images: usize,
    trial_steps: usize,
    trials: Vec<usize>,
    /// The trials of `trials` scored on the novel split too.
    novel_trials: Vec<usize>,
    sensor_scenes: usize,
    pick_episodes: usize,
    pour_episodes: usize,
}

impl Scale {
    /// The README's figures: 500 test and 2000 training images, 500-step trials, 20 sensor
    /// scenes, 100 episodes per category.
    fn full() -> Self {
        Self {
            name: "full",
            test_images: 500,
            train_images: 2000,
            trial_steps: 500,
            trials: (1..=6).collect(),
            novel_trials: vec![4, 5, 6],
            sensor_scenes: 20,
            pick_episodes: 100,
            pour_episodes: 100,
        }
    }

    /// A smoke run of every part: numbers with no statistical weight, in minutes.
    fn quick() -> Self {
        Self {
            name: "quick",
            test_images: 6,
            train_images: 6,
            trial_steps: 3,
            trials: vec![1, 2],
            novel_trials: vec![2],
            sensor_scenes: 1,
            pick_episodes: 1,
            pour_episodes: 1,
        }
    }
}

/// A part's stored result, `DIR/parts/NAME.json`.
#[derive(Serialize, Deserialize)]
struct StoredPart {
    key: String,
    markdown: String,
    seconds: f64,
}

/// What every part's key and work folder come from.
struct Context {
    out: PathBuf,
    jobs: usize,
    scale: Scale,
    /// SHA-256 of the running executable and of the shipped weights and robot.
    build: String,
    assets: String,
    outcomes: Vec<PartOutcome>,
    sections: Vec<String>,
}

/// A part ready to run: its key and work folder.
struct Part {
    name: &'static str,
    key: String,
    work: PathBuf,
}

impl Context {
    /// The part `name` with `params` (and the keys of the parts it reads among them).
    fn part(&self, name: &'static str, params: Value) -> Part {
        let text = json!({
            "part": name,
            "params": params,
            "build": self.build,
            "assets": self.assets,
        })
        .to_string();
        let key = hex(&Sha256::digest(text.as_bytes()));
        let work = self.out.join("work").join(format!("{name}-{}", &key[..12]));
        Part { name, key, work }
    }

    /// Reuses `part`'s stored result if its key matches, else runs `body` in its work folder
    /// and stores what it returns; adds the Markdown to the report.
    fn run(
        &mut self,
        part: &Part,
        title: &str,
        body: impl FnOnce(&Path) -> Result<String, TaskError>,
    ) -> Result<(), TaskError> {
        let stored_path = self.out.join("parts").join(format!("{}.json", part.name));
        let stored = fs::read_to_string(&stored_path)
            .ok()
            .and_then(|text| serde_json::from_str::<StoredPart>(&text).ok())
            .filter(|s| s.key == part.key);
        let step = self.outcomes.len() + 1;
        let (stored, reused) = match stored {
            Some(s) => {
                eprintln!(
                    "report [{step}] {}: reused ({:.0} s when run)",
                    part.name, s.seconds
                );
                (s, true)
            }
            None => {
                eprintln!("report [{step}] {}: running", part.name);
                create_dir(&part.work)?;
                let started = Instant::now();
                let markdown = body(&part.work)?;
                let s = StoredPart {
                    key: part.key.clone(),
                    markdown,
                    seconds: started.elapsed().as_secs_f64(),
                };
                let text = serde_json::to_string_pretty(&s)
                    .map_err(|e| TaskError::Output(format!("part {}: {e}", part.name)))?;
                write_file(&stored_path, &text)?;
                eprintln!("report [{step}] {}: done in {:.0} s", part.name, s.seconds);
                (s, false)
            }
        };
        self.sections.push(format!(
            "## {title}\n\n{}\n\n_Part `{}`, key `{}`, {:.0} s when run._\n",
            stored.markdown.trim_end(),
            part.name,
            &part.key[..12],
            stored.seconds
        ));
        self.outcomes.push(PartOutcome {
            name: part.name.into(),
            reused,
            seconds: stored.seconds,
        });
        Ok(())
    }
}

/// Runs (or reuses) every part of the report and writes `DIR/report.md`.
pub fn report(options: &ReportOptions) -> Result<ReportSummary, TaskError> {
    if options.jobs == 0 {
        return Err(TaskError::Usage("--jobs 0: use at least one job".into()));
    }
    create_dir(&options.out)?;
    let assets = assets_dir()?;
    let exe = std::env::current_exe()
        .map_err(|e| TaskError::Input(format!("cannot find the running executable: {e}")))?;
    let mut cx = Context {
        out: options.out.clone(),
        jobs: options.jobs,
        scale: if options.quick {
            Scale::quick()
        } else {
            Scale::full()
        },
        build: hash_files(&[exe])?,
        assets: hash_files(&files_under(&[
            assets.join("weights"),
            assets.join("robots"),
        ])?)?,
        outcomes: Vec::new(),
        sections: Vec::new(),
    };
    let test = datasets(&mut cx, Split::Test, 1, "data-test")?;
    let train = datasets(&mut cx, Split::Train, 7, "data-train")?;
    let novel = datasets(&mut cx, Split::Novel, 1, "data-novel")?;
    perception_tables(&mut cx, &test, ["table4", "table1", "masks"])?;
    perception_tables(
        &mut cx,
        &novel,
        ["table4-novel", "table1-novel", "masks-novel"],
    )?;
    let table2 = ablation(&mut cx, &test, &train)?;
    ablation_on(&mut cx, &novel, &table2)?;
    embeddings(&mut cx, &test, &train, &table2)?;
    sensors(&mut cx)?;
    robot(&mut cx, Split::Test, "robot-test")?;
    robot(&mut cx, Split::Novel, "robot-novel")?;

    let mut text = format!(
        "# clearbench report ({})\n\nEvery table below was run by `clearbench report{}` with \
         this build (executable `{}`, weights `{}`). {}\n\n",
        cx.scale.name,
        if options.quick { " --quick" } else { "" },
        &cx.build[..12],
        &cx.assets[..12],
        if options.quick {
            "Quick: a few images, steps and episodes per table, to check that every part runs; \
             its figures have no statistical weight."
        } else {
            "The README's sizes: its tables should agree within their stated noise."
        }
    );
    text += &cx.sections.join("\n");
    let path = options.out.join("report.md");
    write_file(&path, &text)?;
    Ok(ReportSummary {
        report: path,
        parts: cx.outcomes,
    })
}

/// A dataset part of `split` (test, train or novel): rendered into its work folder, which it returns.
fn datasets(
    cx: &mut Context,
    split: Split,
    seed: u64,
    name: &'static str,
) -> Result<DataPart, TaskError> {
    let images = match split {
        Split::Train => cx.scale.train_images,
        _ => cx.scale.test_images,
    };
    let part = cx.part(
        name,
        json!({ "split": split.name(), "seed": seed, "images": images, "profile": "l515" }),
    );
    let dir = part.work.join("dataset");
    let jobs = cx.jobs;
    cx.run(&part, &format!("The {} dataset", split.name()), |_| {
        let done = generate_dataset(&DatasetOptions {
            out: dir.clone(),
            images,
            split,
            seed,
            jobs,
            profile: DepthProfile::L515,
            camera: CameraSpec::default(),
        })?;
        Ok(format!(
            "`clearbench dataset --split {} --seed {seed} --images {images}`: {} images, \
                 {} objects ({} visible).\n",
            split.name(),
            done.images,
            done.objects,
            done.visible_objects
        ))
    })?;
    Ok(DataPart {
        dir,
        key: part.key,
        split: split.name(),
    })
}

/// A dataset's folder and its part's key, which the parts reading it put in theirs.
struct DataPart {
    dir: PathBuf,
    key: String,
    /// Its split's name.
    split: &'static str,
}

/// Table 4 (stage 1), Table 1 (TransNet against the baseline, true and predicted masks) and
/// the masks' AP, with the shipped weights on the dataset `test`; `names` are the three
/// parts'.
fn perception_tables(
    cx: &mut Context,
    test: &DataPart,
    names: [&'static str; 3],
) -> Result<(), TaskError> {
    let stage1 = default_stage1_weights();
    let on = format!(" (the {} split)", test.split);
    let part = cx.part(names[0], json!({ "test": test.key }));
    cx.run(
        &part,
        &format!("Table 4: depth completion and surface normals{on}"),
        |_| {
            let (e, images) = eval_depth(&test.dir, &stage1, None)?;
            Ok(evaluation_table(&e, images))
        },
    )?;

    let part = cx.part(names[1], json!({ "test": test.key }));
    cx.run(
        &part,
        &format!("Table 1: TransNet and the baseline{on}"),
        |_| {
            let mut text = String::new();
            for (method, weights, masks) in [
                ("transnet", default_pose_weights(), Masks::Truth),
                ("baseline", default_baseline_weights(), Masks::Truth),
                ("transnet", default_pose_weights(), Masks::Predicted),
            ] {
                let segmentation = (masks == Masks::Predicted).then(default_segmentation_weights);
                let (e, info, _) = eval_pose(
                    &test.dir,
                    &weights,
                    &stage1,
                    None,
                    segmentation.as_deref(),
                    DepthSource::Estimated,
                    true,
                    0,
                )?;
                text += &pose_table(&e, method, masks.name(), info.images);
                text += "\n";
            }
            Ok(text)
        },
    )?;

    let part = cx.part(names[2], json!({ "test": test.key }));
    cx.run(
        &part,
        &format!("Instance segmentation: mask AP{on}"),
        |_| {
            let (info, scores) = eval_segmentation(&test.dir, &default_segmentation_weights())?;
            Ok(segmentation_table(&scores, info.images))
        },
    )
}

/// The mean row of a trial's scores in the Table 2 layout.
fn mean_row(label: &str, m: &PoseScores) -> String {
    format!(
        "| {label} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} |\n",
        m.iou25, m.iou50, m.iou75, m.deg5cm5, m.deg10cm5, m.deg10cm10, m.count
    )
}

const MEAN_HEADER: &str = "| 3D25 | 3D50 | 3D75 | 5°5 cm | 10°5 cm | 10°10 cm | objects |\n";

/// Where a trial's mean scores are kept beside its weights, for Table 3 to read.
const SCORES_FILE: &str = "scores.json";

/// Trains trial `trial` on `depth` into `dir` (resuming a checkpoint there), scores it on
/// the test dataset with the same depth, unrefined, and keeps the mean scores in `dir`.
fn train_and_score(
    trial: &Trial,
    depth: DepthSource,
    steps: usize,
    train: &DataPart,
    test: &DataPart,
    dir: &Path,
) -> Result<PoseScores, TaskError> {
    let stage1 = default_stage1_weights();
    let defaults = PoseTrainOptions::default();
    let base = PoseTrainOptions {
        run: clearbench_perception::training::RunOptions {
            steps,
            ..defaults.run
        },
        depth,
        ..defaults
    };
    train_trial(trial, &train.dir, &stage1, base, dir, true, true)?;
    let mean = score_trial(trial, depth, test, dir)?;
    let text = serde_json::to_string_pretty(&mean)
        .map_err(|e| TaskError::Output(format!("{}: {e}", dir.display())))?;
    write_file(&dir.join(SCORES_FILE), &text)?;
    Ok(mean)
}

/// The mean scores of trial `trial`'s weights in `dir` on the dataset `data` as Table 2
/// scores them: ground-truth masks and the paper's pipeline, no silhouette refinement.
fn score_trial(
    trial: &Trial,
    depth: DepthSource,
    data: &DataPart,
    dir: &Path,
) -> Result<PoseScores, TaskError> {
    let stage1 = default_stage1_weights();
    let (e, _, _) = eval_pose(&data.dir, dir, &stage1, Some(trial), None, depth, false, 0)?;
    Ok(e.mean)
}

/// The mean scores [`train_and_score`] kept in `dir`.
fn read_scores(dir: &Path) -> Result<PoseScores, TaskError> {
    let path = dir.join(SCORES_FILE);
    let text = fs::read_to_string(&path)
        .map_err(|e| TaskError::Input(format!("cannot read {}: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map_err(|e| TaskError::Input(format!("{}: not a trial's scores: {e}", path.display())))
}

/// Table 2: the paper's ablation trials, each trained for the scale's steps. Returns its
/// part, whose work folder holds `trial-K/` with the weights and scores Table 3 reads.
fn ablation(cx: &mut Context, test: &DataPart, train: &DataPart) -> Result<Part, TaskError> {
    let (steps, trials) = (cx.scale.trial_steps, cx.scale.trials.clone());
    let part = cx.part(
        "table2",
        json!({ "test": test.key, "train": train.key, "steps": steps, "trials": trials }),
    );
    cx.run(&part, "Table 2: the ablation trials", |work| {
        let mut text = format!(
            "Each trial trained {steps} steps of 16 objects (seed 0) and scored with \
             ground-truth masks, without the silhouette refinement; mean over categories, \
             percent.\n\n| trial {MEAN_HEADER}\
             | --- | --- | --- | --- | --- | --- | --- | --- |\n"
        );
        for &k in &trials {
            let trial = Trial::get(k)?;
            let dir = work.join(format!("trial-{k}"));
            let scores = train_and_score(&trial, DepthSource::Estimated, steps, train, test, &dir)?;
            text += &mean_row(&k.to_string(), &scores);
        }
        Ok(text)
    })?;
    Ok(part)
}

/// Table 2's trials of the scale's `novel_trials`, their weights from Table 2's part, scored
/// on the dataset `novel` as Table 2 scores them (ground-truth masks, unrefined).
fn ablation_on(cx: &mut Context, novel: &DataPart, table2: &Part) -> Result<(), TaskError> {
    let trials = cx.scale.novel_trials.clone();
    let part = cx.part(
        "table2-novel",
        json!({ "novel": novel.key, "table2": table2.key, "trials": trials }),
    );
    let title = format!("Table 2 on the {} split: trials {trials:?}", novel.split);
    cx.run(&part, &title, |_| {
        let mut text = format!(
            "Table 2's trained trials, scored on the {} split with ground-truth masks, \
             without the silhouette refinement; mean over categories, percent.\n\n\
             | trial {MEAN_HEADER}| --- | --- | --- | --- | --- | --- | --- | --- |\n",
            novel.split
        );
        for &k in &trials {
            let trial = Trial::get(k)?;
            let dir = table2.work.join(format!("trial-{k}"));
            let mean = score_trial(&trial, DepthSource::Estimated, novel, &dir)?;
            text += &mean_row(&k.to_string(), &mean);
        }
        Ok(text)
    })
}

/// Table 3: trials 1 (3D-GCN) and 2 (Pointformer) trained and scored on true depth, beside
/// Table 2's runs of them on stage 1's estimated depth (their kept scores, not run again).
fn embeddings(
    cx: &mut Context,
    test: &DataPart,
    train: &DataPart,
    table2: &Part,
) -> Result<(), TaskError> {
    let steps = cx.scale.trial_steps;
    let part = cx.part(
        "table3",
        json!({ "test": test.key, "train": train.key, "table2": table2.key, "steps": steps }),
    );
    cx.run(
        &part,
        "Table 3: 3D-GCN and Pointformer on true and estimated depth",
        |work| {
            let mut text = format!(
                "Trials 1 (3D-GCN) and 2 (Pointformer): RGB, depth and ray direction, {steps} \
             steps each, trained and scored on the same depth (unrefined); mean over \
             categories, percent.\n\n| depth | embedding {MEAN_HEADER}\
             | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
            );
            let embeddings = [(1, "3D-GCN"), (2, "Pointformer")];
            for (k, embedding) in embeddings {
                let dir = work.join(format!("trial-{k}-true"));
                let scores =
                    train_and_score(&TRIALS[k - 1], DepthSource::True, steps, train, test, &dir)?;
                text += &mean_row(&format!("true | {embedding}"), &scores);
            }
            for (k, embedding) in embeddings {
                let scores = read_scores(&table2.work.join(format!("trial-{k}")))?;
                text += &mean_row(&format!("estimated | {embedding}"), &scores);
            }
            Ok(text)
        },
    )
}

/// The depth profiles side by side on the same scenes.
fn sensors(cx: &mut Context) -> Result<(), TaskError> {
    let scenes = cx.scale.sensor_scenes;
    let part = cx.part(
        "sensors",
        json!({ "scenes": scenes, "seed": 0, "objects": 4 }),
    );
    cx.run(&part, "The depth sensors on glass", |work| {
        let options = SensorsOptions {
            urdf: default_fetch_urdf(),
            scenes,
            seed: 0,
            objects: 4,
            split: Split::Test,
            profiles: vec![
                DepthProfile::L515,
                DepthProfile::D415(Default::default()),
                DepthProfile::Ideal,
            ],
            out: work.to_path_buf(),
        };
        let stats = compare_sensors(&options)?;
        Ok(sensors_table(&stats, &options))
    })
}

/// The robot's benchmarks on `split`: pick and place and pouring with the oracle, TransNet
/// and the baseline (predicted masks), seed 0.
fn robot(cx: &mut Context, split: Split, name: &'static str) -> Result<(), TaskError> {
    let (pick, pour, jobs) = (cx.scale.pick_episodes, cx.scale.pour_episodes, cx.jobs);
    let sources = [
        PoseSource::Oracle,
        PoseSource::Transnet {
            masks: Masks::Predicted,
        },
        PoseSource::Baseline {
            masks: Masks::Predicted,
        },
    ];
    let runs: Vec<(BenchTask, PoseSource, usize)> =
        [(BenchTask::PickPlace, pick), (BenchTask::Pour, pour)]
            .into_iter()
            .flat_map(|(task, episodes)| sources.map(|source| (task, source, episodes)))
            .collect();
    let described: Vec<Value> = runs
        .iter()
        .map(|(task, source, episodes)| json!([task.name(), source, episodes]))
        .collect();
    let part = cx.part(
        name,
        json!({ "split": split.name(), "seed": 0, "runs": described }),
    );
    let report_dir = cx.out.clone();
    let report_dir = report_dir.as_path();
    let title = format!("The robot on the {} split", split.name());
    cx.run(&part, &title, |work| {
        let mut text = format!(
            "`clearbench bench pick-place|pour --split {} --seed 0`, {pick} pick-and-place and \
             {pour} pouring episodes per category, predicted masks, the default calibration \
             error.\n\n",
            split.name()
        );
        let mut charted: Vec<(BenchTask, String, Vec<InstancePoint>)> = Vec::new();
        for (k, (task, source, episodes)) in runs.into_iter().enumerate() {
            let label = format!("{} with {}", task.name(), source.name());
            let name = source.name();
            let options = BenchOptions {
                episodes,
                pose_source: source,
                split,
                jobs,
                out: work.join(format!("run-{k}")),
                ..BenchOptions::new(task)
            };
            let document = bench(&options)?;
            text += &format!(
                "### {label}\n\n```text\n{}```\n\n",
                results_table(&document)
            );
            let read: ResultsDocument = serde_json::from_value(document)
                .map_err(|e| TaskError::Output(format!("{label}: results: {e}")))?;
            charted.push((task, name, instance_points(&read.episodes)?));
        }
        // Per instance against its size: where the rates come from.
        for task in [BenchTask::PickPlace, BenchTask::Pour] {
            let stage = if task == BenchTask::PickPlace {
                "place"
            } else {
                "pour"
            };
            let of: Vec<(String, Vec<InstancePoint>)> = charted
                .iter()
                .filter(|(t, _, _)| *t == task)
                .map(|(_, name, points)| (name.clone(), points.clone()))
                .collect();
            let png = work.join(format!("instances-{}.png", task.name()));
            text += &format!("### Per instance: {stage}\n\n");
            match draw_instance_chart(&of, stage, None, &png) {
                Ok(()) => {
                    let relative = png.strip_prefix(report_dir).unwrap_or(&png);
                    text += &format!(
                        "![{stage} per instance]({})\n\nFilled circles: glass; open: acrylic.\n\n",
                        relative.display()
                    );
                }
                Err(e) => text += &format!("(no chart: {e})\n\n"),
            }
            for (name, points) in &of {
                text += &format!("{name}:\n\n{}\n", instance_table(points, stage));
            }
        }
        Ok(text)
    })
}

/// Every file under `dirs`, sorted.
fn files_under(dirs: &[PathBuf]) -> Result<Vec<PathBuf>, TaskError> {
    let mut files = Vec::new();
    let mut stack: Vec<PathBuf> = dirs.to_vec();
    while let Some(dir) = stack.pop() {
        let entries = fs::read_dir(&dir)
            .map_err(|e| TaskError::Input(format!("cannot read {}: {e}", dir.display())))?;
        for entry in entries {
            let path = entry
                .map_err(|e| TaskError::Input(format!("cannot read {}: {e}", dir.display())))?
                .path();
            if path.is_dir() {
                stack.push(path);
            } else {
                files.push(path);
            }
        }
    }
    files.sort();
    Ok(files)
}

/// SHA-256 over the files' names and contents, hex.
fn hash_files(files: &[PathBuf]) -> Result<String, TaskError> {
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 20];
    for path in files {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        hasher.update(name.unwrap_or_default().as_bytes());
        let mut file = fs::File::open(path)
            .map_err(|e| TaskError::Input(format!("cannot read {}: {e}", path.display())))?;
        loop {
            let n = file
                .read(&mut buffer)
                .map_err(|e| TaskError::Input(format!("cannot read {}: {e}", path.display())))?;
            if n == 0 {
                break;
            }
            hasher.update(&buffer[..n]);
        }
    }
    Ok(hex(&hasher.finalize()))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn create_dir(dir: &Path) -> Result<(), TaskError> {
    fs::create_dir_all(dir)
        .map_err(|e| TaskError::Output(format!("cannot write {}: {e}", dir.display())))
}

fn write_file(path: &Path, text: &str) -> Result<(), TaskError> {
    if let Some(dir) = path.parent() {
        create_dir(dir)?;
    }
    // Written beside and renamed, so that an interrupted write never leaves half a file.
    let partial = path.with_extension("partial");
    fs::write(&partial, text)
        .and_then(|()| fs::rename(&partial, path))
        .map_err(|e| TaskError::Output(format!("cannot write {}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_key_changes_with_its_parameters_and_the_build() {
        let cx = |build: &str| Context {
            out: PathBuf::from("out/report"),
            jobs: 1,
            scale: Scale::quick(),
            build: build.into(),
            assets: "a".into(),
            outcomes: Vec::new(),
            sections: Vec::new(),
        };
        let a = cx("b1").part("table4", json!({ "test": "k" }));
        assert_eq!(a.key, cx("b1").part("table4", json!({ "test": "k" })).key);
        assert_ne!(a.key, cx("b1").part("table4", json!({ "test": "j" })).key);
        assert_ne!(a.key, cx("b2").part("table4", json!({ "test": "k" })).key);
        assert_ne!(a.key, cx("b1").part("masks", json!({ "test": "k" })).key);
        assert!(a.work.ends_with(format!("table4-{}", &a.key[..12])));
    }
}
