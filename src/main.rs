//! The `clearbench` command line: parses arguments and calls `clearbench-tasks`.
//!
//! User errors (bad files, flags, joint values) print one line and exit with code 2.

mod flags;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use clearbench_perception::CATEGORY_NAMES;
use clearbench_perception::classifier::ClassifierTrainOptions;
use clearbench_perception::pose_training::PoseTrainOptions;
use clearbench_perception::segmentation_training::SegTrainOptions;
use clearbench_perception::training::{RunPaths, TrainEnd};
use clearbench_perception::{TrainOptions, TrainTarget};
use clearbench_sim::objects::Split;
use clearbench_sim::render::{CameraSpec, DepthProfile};
use clearbench_tasks::record::EpisodeLog;
use clearbench_tasks::{
    BenchOptions, BenchTask, CalibrationError, EpisodeResult, Masks, PoseSource, RenderOptions,
    SimulateOptions, TaskError, Trial, ViewTarget, assets_dir, bench, calibrate_silhouette,
    default_baseline_weights, default_fetch_urdf, default_pose_weights,
    default_segmentation_weights, default_stage1_weights, demo_reach, eval_depth, eval_pose,
    eval_segmentation, evaluation_json, evaluation_table, export_meshes, merge_results,
    objects_table, parse_joint_values, parse_shard, pose_json, pose_table, render_scene,
    replay_mcap, rerun_layout, rerun_on_path, results_table, run_one, segmentation_json,
    segmentation_table, simulate, train_classifier_cmd, train_segmentation_cmd, train_stage1,
    train_stage2, train_trial, urdf_report, write_frame,
};

/// clearbench: a simulated manipulation testbed for transparent objects.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum SplitArg {
    Train,
    Test,
}

impl From<SplitArg> for Split {
    fn from(split: SplitArg) -> Self {
        match split {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::Test,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum TrainArg {
    /// Depth completion F_D with L_d.
    Depth,
    /// Surface normals F_SN on true depth with L_s.
    Normals,
    /// Both together from the separate pair, with L_d + L_s + L_con.
    Consistency,
    /// Stage 2 (Pointformer and the pose and scale decoders) on the shipped stage 1's
    /// estimates, with the paper's loss.
    Pose,
    /// The instance segmentation network on whole images (class logits and centre
    /// offsets per cell).
    Segmentation,
    /// The segmentation's category head on each object's patch.
    Classifier,
    /// Calibrate the silhouette refinement of the stage-2 weights in --out (each category's
    /// base-to-rim radius ratio) on the training dataset; no network is trained.
    Silhouette,
}

impl TrainArg {
    /// The stage-1 run, or `None` for stage 2.
    fn stage1(self) -> Option<TrainTarget> {
        match self {
            TrainArg::Depth => Some(TrainTarget::Depth),
            TrainArg::Normals => Some(TrainTarget::Normals),
            TrainArg::Consistency => Some(TrainTarget::Consistency),
            TrainArg::Pose
            | TrainArg::Segmentation
            | TrainArg::Classifier
            | TrainArg::Silhouette => None,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum PoseSourceArg {
    Oracle,
    NoisyOracle,
    Transnet,
    Baseline,
}

/// The arguments that define a benchmark's episode list.
#[derive(clap::Args)]
struct ListArgs {
    /// Episodes per object category.
    #[arg(long, default_value_t = 20)]
    #[arg(value_parser = flags::at_least_one, allow_negative_numbers = true)]
    episodes: usize,
    /// Seed of the episode list.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where object poses come from.
    #[arg(long, value_enum, default_value = "oracle")]
    pose_source: PoseSourceArg,
    /// noisy-oracle: translation noise σ, m.
    #[arg(long, default_value_t = 0.01)]
    #[arg(value_parser = flags::finite_non_negative, allow_negative_numbers = true)]
    noise_translation: f64,
    /// noisy-oracle: rotation noise σ, degrees.
    #[arg(long, default_value_t = 5.0)]
    #[arg(value_parser = flags::finite_non_negative, allow_negative_numbers = true)]
    noise_rotation: f64,
    /// noisy-oracle: relative scale noise σ.
    #[arg(long, default_value_t = 0.05)]
    #[arg(value_parser = flags::finite_non_negative, allow_negative_numbers = true)]
    noise_scale: f64,
    /// Object categories (the cups), comma separated.
    #[arg(long, default_value = "water_cup,wine_cup")]
    objects: String,
    /// Instances from this split.
    #[arg(long, value_enum, default_value = "test")]
    split: SplitArg,
    /// Simulated-time budget of one episode, s; past it the episode fails as "timeout".
    #[arg(long, default_value_t = 60.0)]
    #[arg(value_parser = flags::finite_positive, allow_negative_numbers = true)]
    budget_secs: f64,
    /// transnet and baseline: masks the objects are cut out with, predicted (the learned
    /// segmentation) or gt (the renderer's).
    #[arg(long, default_value = "predicted")]
    masks: String,
    /// The head camera's hand-eye calibration error, T_MM,R_DEG: every episode's believed
    /// camera pose is off the true one by T_MM millimetres and R_DEG degrees, in a seeded
    /// direction; 0,0 gives the exact pose.
    #[arg(long, value_name = "T_MM,R_DEG", default_value = "3,0.3")]
    calibration_error: String,
}

/// The arguments of a benchmark run.
#[derive(clap::Args)]
struct BenchArgs {
    #[command(flatten)]
    list: ListArgs,
    /// Episodes run in parallel.
    #[arg(long, default_value_t = 2)]
    #[arg(value_parser = flags::at_least_one, allow_negative_numbers = true)]
    jobs: usize,
    /// Run only shard K of N (1-based) of the episode list, for array jobs.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Output folder for results.json.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
    /// Write one MCAP file per episode (Foxglove schemas) into this folder.
    #[arg(long, value_name = "DIR")]
    mcap: Option<PathBuf>,
    /// Write one Rerun recording per episode into this folder.
    #[arg(long, value_name = "DIR")]
    rrd: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum TaskArg {
    PickPlace,
    Pour,
}

impl From<TaskArg> for BenchTask {
    fn from(task: TaskArg) -> Self {
        match task {
            TaskArg::PickPlace => BenchTask::PickPlace,
            TaskArg::Pour => BenchTask::Pour,
        }
    }
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The paper's pick-and-place experiment: pick a cup, place it upright on a target.
    PickPlace(BenchArgs),
    /// The paper's pouring experiment: pick a cup of water, pour it into a bowl.
    Pour(BenchArgs),
    /// Chart pick and place (or pour) success against pose error from noisy-oracle runs.
    Chart {
        /// results.json files, or the run folders holding them.
        #[arg(required = true)]
        results: Vec<PathBuf>,
        /// The PNG to write.
        #[arg(long, default_value = "out/bench/success_vs_pose_error.png")]
        out: PathBuf,
        /// A TrueType font for the labels (default: DejaVu Sans or Arial where installed).
        #[arg(long)]
        font: Option<PathBuf>,
    },
    /// Merge the results.json of shard runs into one table and results.json.
    Merge {
        /// Folders holding a shard's results.json.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder for the merged results.json.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum DemoCommand {
    /// Move the simulated gripper through the corners of a square with the IK controller.
    Reach {
        /// Side of the square, m.
        #[arg(long, default_value_t = 0.3)]
        #[arg(value_parser = flags::finite_positive, allow_negative_numbers = true)]
        side: f64,
        /// The robot's URDF (default: clearbench's Fetch).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum Command {
    /// Benchmarks with success rates, headless.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Run one episode of a benchmark's list (index and seed as in its results.json), and log it.
    Episode {
        /// The task.
        #[arg(value_enum)]
        task: TaskArg,
        /// Index of the episode in the list.
        #[arg(long, default_value_t = 0)]
        episode: usize,
        #[command(flatten)]
        list: ListArgs,
        /// Write the episode's MCAP file (Foxglove schemas) here.
        #[arg(long, value_name = "FILE")]
        mcap: Option<PathBuf>,
        /// Write the episode's Rerun recording here.
        #[arg(long, value_name = "FILE")]
        rrd: Option<PathBuf>,
        /// Print where the wall time went: physics by Rapier's stages, the looks, the rest.
        #[arg(long)]
        profile: bool,
    },
    /// Replay an episode into Rerun: an MCAP file written by `--mcap`, or a benchmark episode
    /// run now (`--task`). Spawns the viewer when `rerun` is on PATH, otherwise writes a .rrd.
    View {
        /// An episode's MCAP file.
        #[arg(required_unless_present = "task", conflicts_with = "task")]
        file: Option<PathBuf>,
        /// Run this task's episode instead.
        #[arg(long, value_enum)]
        task: Option<TaskArg>,
        /// `--task`: index of the episode in the list.
        #[arg(long, default_value_t = 0)]
        episode: usize,
        #[command(flatten)]
        list: ListArgs,
        /// Spawn the Rerun viewer (an error when `rerun` is not on PATH).
        #[arg(long, conflicts_with = "out")]
        spawn: bool,
        /// Write the recording to this .rrd instead of spawning the viewer (default when
        /// `rerun` is not on PATH: FILE.replay.rrd beside the MCAP, or
        /// out/view/episode-K.rrd for `--task`).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Replay what a truncated MCAP (an episode killed mid-way) holds before the cut.
        #[arg(long)]
        partial: bool,
    },
    /// Scripted robot demos in the simulated world.
    #[command(subcommand)]
    Demo(DemoCommand),
    /// Print a URDF's tree and the pose of its links at a configuration.
    Urdf {
        /// The URDF file.
        file: PathBuf,
        /// A directory to search for `package://` URIs (repeatable; ROS_PACKAGE_PATH is
        /// searched after these).
        #[arg(long = "package-path", value_name = "DIR")]
        package_path: Vec<PathBuf>,
        /// A joint value, NAME=RAD (or metres for prismatic joints); repeatable. Joints not
        /// named are at 0.
        #[arg(long = "q", value_name = "NAME=RAD", allow_hyphen_values = true)]
        q: Vec<String>,
        /// Report only this link.
        #[arg(long)]
        link: Option<String>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render one RGB-D frame of a seeded scene from the Fetch's head camera.
    Render {
        /// Seed of the scene, appearance, camera jitter and sensor noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Objects on the table (1–4).
        #[arg(long, default_value_t = 3)]
        objects: usize,
        /// Instances from this split.
        #[arg(long, value_enum, default_value = "test")]
        split: SplitArg,
        /// Depth sensor profile: l515 or ideal.
        #[arg(long, default_value = "l515")]
        profile: String,
        /// Image width, px.
        #[arg(long, default_value_t = 640)]
        width: u32,
        /// Image height, px.
        #[arg(long, default_value_t = 480)]
        height: u32,
        /// Focal length fx, px (default: the L515-like 601.3).
        #[arg(long, value_parser = flags::finite_positive, allow_negative_numbers = true)]
        fx: Option<f64>,
        /// Focal length fy, px.
        #[arg(long, value_parser = flags::finite_positive, allow_negative_numbers = true)]
        fy: Option<f64>,
        /// Output folder.
        #[arg(long, default_value = "out/render")]
        out: PathBuf,
    },
    /// Render a seeded RGB-D dataset for training and testing the perception models.
    Dataset {
        /// Output folder (an interrupted run resumes in it).
        #[arg(long, default_value = "out/dataset")]
        out: PathBuf,
        /// Number of images.
        #[arg(long, default_value_t = 1000)]
        #[arg(value_parser = flags::at_least_one, allow_negative_numbers = true)]
        images: usize,
        /// Object instances from this split.
        #[arg(long, value_enum, default_value = "train")]
        split: SplitArg,
        /// Seed of the dataset.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Images rendered in parallel.
        #[arg(long, default_value_t = 2)]
        #[arg(value_parser = flags::at_least_one, allow_negative_numbers = true)]
        jobs: usize,
        /// Depth sensor profile: l515 or ideal.
        #[arg(long, default_value = "l515")]
        profile: String,
    },
    /// Train TransNet: stage 1 (depth completion, surface normals, then both with cross-task
    /// consistency) or stage 2 (pose).
    Train {
        /// What to train.
        #[arg(value_enum)]
        target: TrainArg,
        /// Training dataset (from `clearbench dataset --split train`).
        #[arg(long, default_value = "out/dataset")]
        data: PathBuf,
        /// Optimizer steps.
        #[arg(long, default_value_t = 3000)]
        #[arg(value_parser = flags::at_least_one, allow_negative_numbers = true)]
        steps: usize,
        /// Output folder of the weights (NAME.bpk), their config (NAME.json), the run's
        /// options (NAME.train.json) and its checkpoint.
        #[arg(long, default_value = "out/weights")]
        out: PathBuf,
        /// consistency: folder with the separately trained depth.* and normals.* (default:
        /// --out).
        #[arg(long)]
        init: Option<PathBuf>,
        /// Continue from the checkpoint in --out.
        #[arg(long)]
        resume: bool,
        /// Replace weights of the same name already in --out.
        #[arg(long)]
        overwrite: bool,
        /// Seed of the initial weights and the batches.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Patches (stage 1, default 8) or objects (pose, default 16) per step.
        #[arg(long, value_parser = flags::at_least_one, allow_negative_numbers = true)]
        batch: Option<usize>,
        /// pose: folder of the stage-1 weights whose estimates it learns from (default: the
        /// shipped assets/weights/stage1).
        #[arg(long)]
        stage1: Option<PathBuf>,
        /// pose: transnet (Pointformer on the generalized point cloud) or baseline (3D-GCN
        /// on the plain point cloud, GPV-Pose-like).
        #[arg(long, default_value = "transnet")]
        method: String,
        /// pose: train the paper's ablation trial K (1–6, Table 2) instead of --method;
        /// trial 6 trains one model per category into --out/CATEGORY/.
        #[arg(long, value_name = "K")]
        trial: Option<usize>,
        /// AdamW learning rate at the start (cosine decay to a tenth of it).
        #[arg(long, default_value_t = 1e-3)]
        #[arg(value_parser = flags::finite_positive, allow_negative_numbers = true)]
        lr: f64,
        /// Steps between checkpoints.
        #[arg(long, default_value_t = 250)]
        #[arg(value_parser = flags::at_least_one, allow_negative_numbers = true)]
        checkpoint_every: usize,
    },
    /// Score stage 1 on a test dataset: the paper's Table 4 (depth and normal accuracy on the
    /// transparent pixels), with and without consistency, beside the raw sensor.
    EvalDepth {
        /// Test dataset (from `clearbench dataset --split test`).
        #[arg(long, default_value = "out/dataset-test")]
        data: PathBuf,
        /// Folder of the stage-1 weights (default: the shipped assets/weights/stage1).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Also draw a grid of test patches (RGB, sensor, completed and true depth, normals)
        /// into this PNG.
        #[arg(long, value_name = "PNG")]
        preview: Option<PathBuf>,
    },
    /// Score stage 2 on a test dataset: the paper's Tables 1–3 (3D IoU at 25/50/75 %, 5°5 cm,
    /// 10°5 cm, 10°10 cm) per category.
    EvalPose {
        /// Method: transnet, baseline, or an ablation trial trial-1 … trial-6 (weights from
        /// out/trials/trial-K unless --weights).
        #[arg(long, default_value = "transnet")]
        method: String,
        /// Test dataset (from `clearbench dataset --split test`).
        #[arg(long, default_value = "out/dataset-test")]
        data: PathBuf,
        /// Folder of the stage-2 weights pose.{json,bpk} (default: the shipped
        /// assets/weights/stage2, or assets/weights/baseline).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Folder of the stage-1 weights (default: the shipped assets/weights/stage1).
        #[arg(long)]
        stage1: Option<PathBuf>,
        /// Masks the patches are cut with: gt (ground truth, as the paper's tables) or
        /// predicted (the learned segmentation; objects it misses count as failures).
        #[arg(long, default_value = "gt")]
        masks: String,
        /// predicted masks: folder of the segmentation weights (default: the shipped
        /// assets/weights/segmentation).
        #[arg(long)]
        segmentation: Option<PathBuf>,
        /// Refinement of the network's estimates: silhouette (width, height and centre fitted
        /// to the mask's outline, where the weights are calibrated for it) or none (the
        /// paper's pipeline).
        #[arg(long, default_value = "silhouette")]
        refine: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Seed of the point sampling.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Score the instance segmentation on a test dataset: COCO mask AP per category, AP50,
    /// AP75 and the mean IoU of each object with its best prediction.
    EvalSegmentation {
        /// Test dataset (from `clearbench dataset --split test`).
        #[arg(long, default_value = "out/dataset-test")]
        data: PathBuf,
        /// Folder of the segmentation weights (default: the shipped
        /// assets/weights/segmentation).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Print the assets folder in use (the Fetch URDF, the shipped weights): CLEARBENCH_ASSETS,
    /// else an assets/ folder beside the executable or above it, else
    /// `<exe dir>/../share/clearbench/assets`, else the source tree's.
    Assets,
    /// List the transparent object library (instances, split, sizes, s_prior).
    Objects {
        /// Also write every instance's mesh as OBJ into this directory.
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
    },
    /// Step the Fetch, the table and transparent objects headless and report timing.
    Simulate {
        /// Simulated seconds.
        #[arg(long, default_value_t = 5.0)]
        #[arg(value_parser = flags::finite_non_negative, allow_negative_numbers = true)]
        seconds: f64,
        /// Seed for the choice and placement of objects.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Objects on the table (0–3).
        #[arg(long, default_value_t = 3)]
        objects: usize,
        /// Instances from this split.
        #[arg(long, value_enum, default_value = "test")]
        split: SplitArg,
        /// The robot's URDF (default: clearbench's Fetch).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// A directory to search for `package://` URIs (repeatable).
        #[arg(long = "package-path", value_name = "DIR")]
        package_path: Vec<PathBuf>,
        /// A start joint value, NAME=RAD; repeatable (default: the Fetch's tucked arm).
        #[arg(long = "q", value_name = "NAME=RAD", allow_hyphen_values = true)]
        q: Vec<String>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn run(cli: Cli) -> Result<(), clearbench_tasks::TaskError> {
    if reads_shipped_assets(&cli.command) {
        assets_dir()?;
    }
    match cli.command {
        Command::Urdf {
            file,
            package_path,
            q,
            link,
            json,
        } => {
            let values = parse_joint_values(&q)?;
            let report = urdf_report(&file, &package_path, &values, link.as_deref())?;
            for warning in &report.warnings {
                eprintln!("warning: {warning}");
            }
            if json {
                println!("{:#}", report.json);
            } else {
                print!("{}", report.text);
            }
        }
        Command::Bench(command @ (BenchCommand::PickPlace(_) | BenchCommand::Pour(_))) => {
            let (task, args) = match command {
                BenchCommand::PickPlace(args) => (BenchTask::PickPlace, args),
                BenchCommand::Pour(args) => (BenchTask::Pour, args),
                BenchCommand::Merge { .. } | BenchCommand::Chart { .. } => {
                    unreachable!("matched above")
                }
            };
            let BenchArgs {
                list,
                jobs,
                shard,
                out,
                mcap,
                rrd,
            } = args;
            let options = BenchOptions {
                jobs,
                out: out.clone(),
                shard: shard.as_deref().map(parse_shard).transpose()?,
                mcap_dir: mcap,
                rrd_dir: rrd,
                ..bench_options(task, list)?
            };
            let document = bench(&options)?;
            print!("{}", results_table(&document));
            println!("results: {}", out.join("results.json").display());
        }
        Command::Episode {
            task,
            episode,
            list,
            mcap,
            rrd,
            profile,
        } => {
            let options = bench_options(task.into(), list)?;
            let log = EpisodeLog {
                mcap,
                rrd,
                viewer: false,
                profile,
            };
            let result = run_one(&options, episode, &log)?;
            print_episode(&result);
            if let Some(profile) = &result.outcome.profile {
                print!("{}", profile.report(result.outcome.sim_secs));
            }
            for file in [&log.mcap, &log.rrd].into_iter().flatten() {
                println!("log: {}", file.display());
            }
        }
        Command::View {
            file,
            task,
            episode,
            list,
            spawn,
            out,
            partial,
        } => {
            let viewer = rerun_on_path();
            if spawn && viewer.is_none() {
                return Err(clearbench_tasks::TaskError::Usage(
                    "--spawn: no `rerun` on PATH (install the viewer with `pip install rerun-sdk==0.36.*`)".into(),
                ));
            }
            let default_out = match &file {
                Some(file) => file.with_extension("replay.rrd"),
                None => PathBuf::from(format!("out/view/episode-{episode:05}.rrd")),
            };
            let target = match (out, viewer.is_some()) {
                (Some(out), _) => ViewTarget::File(out),
                (None, true) => ViewTarget::Spawn,
                (None, false) => ViewTarget::File(default_out),
            };
            if let ViewTarget::File(out) = &target
                && let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty())
            {
                std::fs::create_dir_all(dir).map_err(|e| {
                    clearbench_tasks::TaskError::Usage(format!(
                        "cannot write {}: {e}",
                        dir.display()
                    ))
                })?;
            }
            match (file, task) {
                (Some(file), _) => {
                    let summary = replay_mcap(&file, &target, partial)?;
                    if let Some(cut) = &summary.truncated {
                        eprintln!(
                            "warning: {}: truncated ({cut}); replayed what it holds",
                            file.display()
                        );
                    }
                    println!(
                        "replayed {} messages ({} camera frames, {:.2} s of simulated time)",
                        summary.messages, summary.camera_frames, summary.end_secs
                    );
                }
                (None, Some(task)) => {
                    let options = bench_options(task.into(), list)?;
                    let log = match &target {
                        ViewTarget::File(out) => EpisodeLog {
                            rrd: Some(out.clone()),
                            ..EpisodeLog::none()
                        },
                        ViewTarget::Spawn => EpisodeLog::spawn_viewer(),
                    };
                    print_episode(&run_one(&options, episode, &log)?);
                }
                (None, None) => unreachable!("clap requires FILE or --task"),
            }
            match target {
                ViewTarget::Spawn => println!("streamed to the Rerun viewer"),
                ViewTarget::File(out) => {
                    println!("recording: {}", out.display());
                    println!(
                        "open it with `rerun {} {}` (the viewer: `pip install rerun-sdk==0.36.*`)",
                        out.display(),
                        rerun_layout().display()
                    );
                }
            }
        }
        Command::Bench(BenchCommand::Chart { results, out, font }) => {
            let data = clearbench_tasks::chart_data(&results)?;
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| {
                    clearbench_tasks::TaskError::Usage(format!(
                        "cannot write {}: {e}",
                        dir.display()
                    ))
                })?;
            }
            clearbench_tasks::draw_chart(&data, font.as_deref(), &out)?;
            for (what, bins) in [
                ("translation error, cm", &data.by_translation_cm),
                ("rotation error, deg", &data.by_rotation_deg),
            ] {
                println!("{what:<22} {:>6} {:>8} {:>8}", "n", "pick", &data.stage);
                for b in bins {
                    println!(
                        "{:>10.1} – {:<9.1} {:>6} {:>7.1}% {:>7.1}%",
                        b.range[0],
                        b.range[1],
                        b.pick.attempts,
                        b.pick.rate * 100.0,
                        b.stage.rate * 100.0
                    );
                }
            }
            println!("chart: {}", out.display());
        }
        Command::Bench(BenchCommand::Merge { dirs, out }) => {
            let document = merge_results(&dirs, &out)?;
            print!("{}", results_table(&document));
            println!("results: {}", out.join("results.json").display());
        }
        Command::Demo(DemoCommand::Reach { side, urdf, json }) => {
            let results = demo_reach(&urdf.unwrap_or_else(default_fetch_urdf), side)?;
            if json {
                println!("{:#}", serde_json::json!(results));
            } else {
                for r in &results {
                    println!(
                        "target [{:.3} {:.3} {:.3}] m: simulated gripper within {:.2} mm after {:.2} s",
                        r.target[0],
                        r.target[1],
                        r.target[2],
                        r.error_m * 1e3,
                        r.sim_secs
                    );
                }
            }
        }
        Command::Dataset {
            out,
            images,
            split,
            seed,
            jobs,
            profile,
        } => {
            let profile =
                DepthProfile::from_name(&profile).map_err(clearbench_tasks::TaskError::from)?;
            let report = clearbench_tasks::generate_dataset(&clearbench_tasks::DatasetOptions {
                out: out.clone(),
                images,
                split: split.into(),
                seed,
                jobs,
                profile,
                camera: CameraSpec::default(),
            })?;
            println!(
                "{} images ({} rendered now), {} objects, {} visible: {}",
                report.images,
                report.rendered,
                report.objects,
                report.visible_objects,
                out.display()
            );
        }
        Command::Train {
            target,
            data,
            steps,
            out,
            init,
            resume,
            overwrite,
            seed,
            batch,
            stage1,
            method,
            trial,
            lr,
            checkpoint_every,
        } => {
            if let TrainArg::Classifier = target {
                let options = ClassifierTrainOptions {
                    steps,
                    batch_size: batch.unwrap_or(32),
                    learning_rate: lr,
                    seed,
                    checkpoint_every,
                };
                let (weights, objects, secs) =
                    train_classifier_cmd(&data, &options, &out, resume, overwrite)?;
                if let Some(weights) = weights {
                    println!(
                        "trained the category head on {objects} objects in {secs:.0} s: {}",
                        weights.weights().display()
                    );
                }
                return Ok(());
            }
            if let TrainArg::Silhouette = target {
                let stage1 = stage1.unwrap_or_else(default_stage1_weights);
                let (ratios, errors, objects) = calibrate_silhouette(&data, &stage1, &out)?;
                println!(
                    "calibrated the silhouette refinement of {} on {objects} objects:",
                    out.display()
                );
                for ((name, ratio), error) in CATEGORY_NAMES.iter().zip(&ratios).zip(&errors) {
                    println!(
                        "  {name:<10} base-to-rim ratio {ratio:.2}, median size error {:.1} % (width + height)",
                        100.0 * error
                    );
                }
                return Ok(());
            }
            if let TrainArg::Segmentation = target {
                let options = SegTrainOptions {
                    steps,
                    batch_size: batch.unwrap_or(8),
                    learning_rate: lr,
                    final_learning_rate: lr / 20.0,
                    seed,
                    checkpoint_every,
                    ..SegTrainOptions::default()
                };
                let (weights, images, secs) =
                    train_segmentation_cmd(&data, &options, &out, resume, overwrite)?;
                if let Some(weights) = weights {
                    println!(
                        "trained segmentation on {images} images in {secs:.0} s: {}",
                        weights.weights().display()
                    );
                }
                return Ok(());
            }
            let Some(stage1_target) = target.stage1() else {
                let defaults = match (trial, method.as_str()) {
                    (Some(_), _) | (None, "transnet") => PoseTrainOptions::default(),
                    (None, "baseline") => PoseTrainOptions::baseline(),
                    (None, other) => {
                        return Err(TaskError::Usage(format!(
                            "--method {other}: expected transnet or baseline"
                        )));
                    }
                };
                let options = PoseTrainOptions {
                    steps,
                    batch_size: batch.unwrap_or(16),
                    learning_rate: lr,
                    seed,
                    checkpoint_every,
                    ..defaults
                };
                let stage1 = stage1.unwrap_or_else(default_stage1_weights);
                let runs = match trial {
                    Some(k) => train_trial(
                        &Trial::get(k)?,
                        &data,
                        &stage1,
                        options,
                        &out,
                        resume,
                        overwrite,
                    )?,
                    None => vec![train_stage2(
                        &data, &stage1, &options, &out, resume, overwrite,
                    )?],
                };
                for (weights, objects, secs) in runs.into_iter() {
                    if let Some(weights) = weights {
                        println!(
                            "trained pose on {objects} objects in {secs:.0} s: {}",
                            weights.weights().display()
                        );
                    }
                }
                return Ok(());
            };
            let options = TrainOptions {
                steps,
                batch_size: batch.unwrap_or(8),
                learning_rate: lr,
                final_learning_rate: lr / 10.0,
                seed,
                checkpoint_every,
                ..TrainOptions::new(stage1_target)
            };
            let paths = RunPaths {
                init: init.unwrap_or_else(|| out.clone()),
                out,
                resume,
                overwrite,
            };
            let (end, samples, secs) = train_stage1(&data, &options, &paths)?;
            if let TrainEnd::Finished {
                weights,
                parameters,
            } = end
            {
                println!(
                    "trained {} ({parameters} parameters) on {samples} patches in {secs:.0} s: {}",
                    options.target.name(),
                    weights.weights().display()
                );
            }
        }
        Command::EvalPose {
            method,
            data,
            weights,
            stage1,
            masks,
            segmentation,
            refine,
            json,
            seed,
        } => {
            let masks: Masks = masks.parse()?;
            let refine = match refine.as_str() {
                "silhouette" => true,
                "none" => false,
                other => {
                    return Err(TaskError::Usage(format!(
                        "--refine {other}: expected silhouette or none"
                    )));
                }
            };
            let trial = Trial::from_method(&method).transpose()?;
            let default_weights = match (method.as_str(), &trial) {
                ("transnet", _) => default_pose_weights(),
                ("baseline", _) => default_baseline_weights(),
                (_, Some(trial)) => PathBuf::from(format!("out/trials/trial-{}", trial.number)),
                (other, None) => {
                    return Err(TaskError::Usage(format!(
                        "--method {other}: expected transnet, baseline or trial-1 … trial-6"
                    )));
                }
            };
            let weights = weights.unwrap_or(default_weights);
            let stage1 = stage1.unwrap_or_else(default_stage1_weights);
            let segmentation = (masks == Masks::Predicted)
                .then(|| segmentation.unwrap_or_else(default_segmentation_weights));
            let (evaluation, info) = eval_pose(
                &data,
                &weights,
                &stage1,
                trial.as_ref(),
                segmentation.as_deref(),
                refine,
                seed,
            )?;
            if json {
                println!("{:#}", pose_json(&evaluation, &method, masks.name()));
            } else {
                print!(
                    "{}",
                    pose_table(&evaluation, &method, masks.name(), info.images)
                );
            }
        }
        Command::EvalSegmentation {
            data,
            weights,
            json,
        } => {
            let weights = weights.unwrap_or_else(default_segmentation_weights);
            let (info, scores) = eval_segmentation(&data, &weights)?;
            if json {
                println!("{:#}", segmentation_json(&scores));
            } else {
                print!("{}", segmentation_table(&scores, info.images));
            }
        }
        Command::EvalDepth {
            data,
            weights,
            json,
            preview,
        } => {
            let weights = weights.unwrap_or_else(default_stage1_weights);
            let (evaluation, images) = eval_depth(&data, &weights, preview.as_deref())?;
            if let Some(png) = &preview {
                eprintln!("preview: {}", png.display());
            }
            if json {
                println!("{:#}", evaluation_json(&evaluation, images));
            } else {
                print!("{}", evaluation_table(&evaluation, images));
            }
        }
        Command::Render {
            seed,
            objects,
            split,
            profile,
            width,
            height,
            fx,
            fy,
            out,
        } => {
            let defaults = CameraSpec::default();
            let scale_x = width as f64 / defaults.width_px as f64;
            let scale_y = height as f64 / defaults.height_px as f64;
            let camera = CameraSpec {
                width_px: width,
                height_px: height,
                fx: fx.unwrap_or(defaults.fx * scale_x),
                fy: fy.unwrap_or(defaults.fy * scale_y),
                cx: defaults.cx * scale_x,
                cy: defaults.cy * scale_y,
            };
            let profile =
                DepthProfile::from_name(&profile).map_err(clearbench_tasks::TaskError::from)?;
            let options = RenderOptions {
                urdf: default_fetch_urdf(),
                seed,
                objects,
                split: split.into(),
                profile,
                camera,
            };
            let frame = render_scene(&options)?;
            let files = write_frame(&frame, profile, seed, &out)?;
            let transparent = frame.transparent.iter().filter(|&&t| t).count();
            println!(
                "rendered {}×{} ({} transparent pixels, {} objects) into {}",
                width,
                height,
                transparent,
                frame.objects.len(),
                out.display()
            );
            for f in files {
                println!("  {}", f.display());
            }
        }
        Command::Assets => println!("{}", assets_dir()?.display()),
        Command::Objects { export } => {
            print!("{}", objects_table());
            if let Some(dir) = export {
                let n = export_meshes(&dir)?;
                println!("\nwrote {n} meshes to {}", dir.display());
            }
        }
        Command::Simulate {
            seconds,
            seed,
            objects,
            split,
            urdf,
            package_path,
            q,
            json,
        } => {
            let options = SimulateOptions {
                urdf: urdf.unwrap_or_else(default_fetch_urdf),
                package_dirs: package_path,
                joint_values: parse_joint_values(&q)?,
                seconds,
                seed,
                objects,
                split: split.into(),
            };
            let report = simulate(&options)?;
            for warning in &report.warnings {
                eprintln!("warning: {warning}");
            }
            if json {
                println!("{:#}", serde_json::json!(report));
            } else {
                println!(
                    "{} steps ({:.2} s simulated) in {:.2} s wall: {:.1} µs per step, {:.1}× real time",
                    report.steps,
                    report.sim_secs,
                    report.wall_secs,
                    report.step_micros,
                    report.sim_secs / report.wall_secs.max(1e-9)
                );
                for (name, p, tilt) in &report.objects {
                    println!(
                        "  {name:<14} at [{:.3} {:.3} {:.3}] m, tilt {tilt:.1}°",
                        p[0], p[1], p[2]
                    );
                }
            }
        }
    }
    Ok(())
}

/// Whether `command` reads the shipped assets (clearbench's Fetch, the weights), so that it
/// first checks they are found, and otherwise fails with the folders searched.
fn reads_shipped_assets(command: &Command) -> bool {
    match command {
        Command::Urdf { .. } | Command::Objects { .. } | Command::Dataset { .. } => false,
        Command::Bench(BenchCommand::Chart { .. } | BenchCommand::Merge { .. }) => false,
        Command::Bench(BenchCommand::PickPlace(_) | BenchCommand::Pour(_))
        | Command::Assets
        | Command::Episode { .. }
        | Command::Render { .. } => true,
        Command::View { task, .. } => task.is_some(),
        Command::Demo(DemoCommand::Reach { urdf, .. }) | Command::Simulate { urdf, .. } => {
            urdf.is_none()
        }
        Command::Train { target, stage1, .. } => {
            matches!(target, TrainArg::Pose | TrainArg::Silhouette) && stage1.is_none()
        }
        Command::EvalDepth { weights, .. } | Command::EvalSegmentation { weights, .. } => {
            weights.is_none()
        }
        Command::EvalPose {
            weights,
            stage1,
            masks,
            segmentation,
            method,
            ..
        } => {
            (weights.is_none() && matches!(method.as_str(), "transnet" | "baseline"))
                || stage1.is_none()
                || (masks.as_str() == "predicted" && segmentation.is_none())
        }
    }
}

/// The benchmark options of `task` and `list` (one job, output in out/bench, every shard,
/// no logs).
fn bench_options(
    task: BenchTask,
    list: ListArgs,
) -> Result<BenchOptions, clearbench_tasks::TaskError> {
    let ListArgs {
        episodes,
        seed,
        pose_source,
        noise_translation,
        noise_rotation,
        noise_scale,
        objects,
        split,
        budget_secs,
        masks,
        calibration_error,
    } = list;
    let pose_source = match pose_source {
        PoseSourceArg::Oracle => PoseSource::Oracle,
        PoseSourceArg::NoisyOracle => PoseSource::NoisyOracle {
            translation_m: noise_translation,
            rotation_deg: noise_rotation,
            scale_rel: noise_scale,
        },
        PoseSourceArg::Transnet => PoseSource::Transnet {
            masks: masks.parse()?,
        },
        PoseSourceArg::Baseline => PoseSource::Baseline {
            masks: masks.parse()?,
        },
    };
    let categories = objects
        .split(',')
        .map(|name| {
            clearbench_sim::objects::Category::from_name(name.trim()).ok_or_else(|| {
                clearbench_tasks::TaskError::Usage(format!(
                    "--objects: unknown category `{}` (bowl, water_cup, wine_cup)",
                    name.trim()
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(BenchOptions {
        episodes,
        seed,
        categories,
        pose_source,
        split: split.into(),
        budget_secs,
        calibration_error: CalibrationError::parse(&calibration_error)?,
        ..BenchOptions::new(task)
    })
}

/// One episode's outcome, one line.
fn print_episode(result: &EpisodeResult) {
    let stage = |s: Option<bool>| s.map(|ok| if ok { "yes" } else { "no" });
    let o = &result.outcome;
    println!(
        "episode {} seed {} {}: pick {}, {} {}, {:.1} s simulated in {:.1} s{}",
        result.index,
        result.seed,
        result.instance,
        if o.pick_success { "yes" } else { "no" },
        if o.pour_success.is_some() {
            "pour"
        } else {
            "place"
        },
        stage(o.place_success.or(o.pour_success)).unwrap_or("-"),
        o.sim_secs,
        result.wall_secs,
        o.failure
            .as_ref()
            .map(|f| format!(" ({f})"))
            .unwrap_or_default()
    );
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return flags::print_parse_error(&error),
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(2)
        }
    }
}
