//! The commands, one module each: an `Args` that clap parses and a `run` that calls
//! `clearbench-tasks` and prints what it returns. Values with a fixed set of names are typed
//! here ([`ValueEnum`]) so that a bad one is refused while the command line is parsed.

mod bench;
mod dataset;
mod demo;
mod episode;
mod eval;
mod info;
mod list;
mod render;
mod report;
mod train;
mod view;

use std::path::Path;

use clap::{Subcommand, ValueEnum};
use clearbench_perception::inference::DepthSource;
use clearbench_sim::objects::Split;
use clearbench_sim::render::DepthProfile;
use clearbench_tasks::{BenchTask, Masks, TaskError, assets_dir};

/// Every command of `clearbench`.
#[derive(Subcommand)]
pub enum Command {
    /// Benchmarks with success rates, headless.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Run one episode of a benchmark's list (index and seed as in its results.json), and log it.
    Episode(episode::Args),
    /// Replay an episode into Rerun: an MCAP file written by `--mcap`, or a benchmark episode
    /// run now (`--task`). Spawns the viewer when `rerun` is on PATH, otherwise writes a .rrd.
    View(view::Args),
    /// Scripted robot demos in the simulated world.
    #[command(subcommand)]
    Demo(demo::DemoCommand),
    /// Print a URDF's tree and the pose of its links at a configuration.
    Urdf(info::UrdfArgs),
    /// Render one RGB-D frame of a seeded scene from the Fetch's head camera.
    Render(render::Args),
    /// Compare the depth-sensor profiles on the same seeded scenes: fill rate and error on
    /// opaque pixels by distance, and what each reads on glass (holes, see-through, other).
    Sensors(render::SensorsArgs),
    /// Render a seeded RGB-D dataset for training and testing the perception models.
    Dataset(dataset::Args),
    /// Train TransNet: stage 1 (depth completion, surface normals, then both with cross-task
    /// consistency), stage 2 (pose), the segmentation and its category head, or calibrate the
    /// silhouette refinement.
    #[command(subcommand)]
    Train(train::TrainCommand),
    /// Score stage 1 on a test dataset: the paper's Table 4 (depth and normal accuracy on the
    /// transparent pixels), with and without consistency, beside the raw sensor.
    EvalDepth(eval::DepthArgs),
    /// Score stage 2 on a test dataset: the paper's Tables 1–3 (3D IoU at 25/50/75 %, 5°5 cm,
    /// 10°5 cm, 10°10 cm) per category.
    EvalPose(eval::PoseArgs),
    /// Score the instance segmentation on a test dataset: COCO mask AP per category, AP50,
    /// AP75 and the mean IoU of each object with its best prediction.
    EvalSegmentation(eval::SegmentationArgs),
    /// Print the assets folder in use (the Fetch URDF, the shipped weights): CLEARBENCH_ASSETS,
    /// else an assets/ folder beside the executable or above it, else
    /// `<exe dir>/../share/clearbench/assets`, else the source tree's.
    Assets,
    /// List the transparent object library (instances, split, sizes, s_prior).
    Objects(info::ObjectsArgs),
    /// Step the Fetch, the table and transparent objects headless and report timing.
    Simulate(info::SimulateArgs),
    /// Run (or reuse, by content hash of inputs and build) the evaluations and benchmarks
    /// behind the README's tables and write them into one Markdown report.
    Report(report::Args),
}

/// Runs `command`. A command that reads the shipped assets (clearbench's Fetch, the weights)
/// first checks that they are found, and otherwise fails with the folders searched.
pub fn run(command: Command) -> Result<(), TaskError> {
    let reads_assets = match &command {
        Command::Bench(c) => c.reads_shipped_assets(),
        Command::Episode(_)
        | Command::Render(_)
        | Command::Sensors(_)
        | Command::Assets
        | Command::Report(_) => true,
        Command::View(args) => args.reads_shipped_assets(),
        Command::Demo(c) => c.reads_shipped_assets(),
        Command::Train(c) => c.reads_shipped_assets(),
        Command::EvalDepth(args) => args.reads_shipped_assets(),
        Command::EvalPose(args) => args.reads_shipped_assets(),
        Command::EvalSegmentation(args) => args.reads_shipped_assets(),
        Command::Simulate(args) => args.reads_shipped_assets(),
        Command::Urdf(_) | Command::Objects(_) | Command::Dataset(_) => false,
    };
    if reads_assets {
        assets_dir()?;
    }
    match command {
        Command::Bench(c) => bench::run(c),
        Command::Episode(args) => episode::run(args),
        Command::View(args) => view::run(args),
        Command::Demo(c) => demo::run(c),
        Command::Urdf(args) => info::urdf(args),
        Command::Render(args) => render::run(args),
        Command::Sensors(args) => render::sensors(args),
        Command::Dataset(args) => dataset::run(args),
        Command::Train(c) => train::run(c),
        Command::EvalDepth(args) => eval::depth(args),
        Command::EvalPose(args) => eval::pose(args),
        Command::EvalSegmentation(args) => eval::segmentation(args),
        Command::Assets => {
            println!("{}", assets_dir()?.display());
            Ok(())
        }
        Command::Objects(args) => info::objects(args),
        Command::Simulate(args) => info::simulate(args),
        Command::Report(args) => report::run(args),
    }
}

/// The object split a command draws instances from.
#[derive(Clone, Copy, ValueEnum)]
pub enum SplitArg {
    /// The 25 instances the perception models were trained on.
    Train,
    /// The 8 held-out instances, ClearPose's size.
    Test,
    /// 25 more unseen instances per category, 5 of them beyond the training range (the extended
    /// novel split).
    Novel,
}

impl From<SplitArg> for Split {
    fn from(split: SplitArg) -> Self {
        match split {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::Test,
            SplitArg::Novel => Split::Novel,
        }
    }
}

/// A benchmark task.
#[derive(Clone, Copy, ValueEnum)]
pub enum TaskArg {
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

/// The masks objects are cut out with.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MasksArg {
    /// The learned segmentation's.
    Predicted,
    /// The renderer's ground truth.
    Gt,
}

impl From<MasksArg> for Masks {
    fn from(masks: MasksArg) -> Self {
        match masks {
            MasksArg::Predicted => Masks::Predicted,
            MasksArg::Gt => Masks::Truth,
        }
    }
}

/// Where stage 2's depth and normals come from.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DepthArg {
    /// Stage 1's completed depth and estimated normals (TransNet's pipeline).
    Estimated,
    /// The renderer's true depth and normals (the paper's Table 3, "ground truth" rows).
    True,
}

impl From<DepthArg> for DepthSource {
    fn from(depth: DepthArg) -> Self {
        match depth {
            DepthArg::Estimated => DepthSource::Estimated,
            DepthArg::True => DepthSource::True,
        }
    }
}

/// A depth-sensor profile.
#[derive(Clone, Copy, ValueEnum)]
pub enum ProfileArg {
    /// A RealSense L515-like sensor.
    L515,
    /// Perfect depth of the first surface, glass included.
    Ideal,
    /// A RealSense D415-like active stereo sensor: IR pattern, two IR images, matching.
    D415,
}

/// The depth profile `profile` names, the `d415` one with the parameters of `stereo_config`
/// if given (a JSON file of any of its fields).
fn depth_profile(
    profile: ProfileArg,
    stereo_config: Option<&Path>,
) -> Result<DepthProfile, TaskError> {
    match (profile, stereo_config) {
        (ProfileArg::L515, None) => Ok(DepthProfile::L515),
        (ProfileArg::Ideal, None) => Ok(DepthProfile::Ideal),
        (ProfileArg::D415, None) => Ok(DepthProfile::D415(Default::default())),
        (ProfileArg::D415, Some(path)) => Ok(DepthProfile::D415(
            clearbench_tasks::stereo_params_from_file(path)?,
        )),
        (_, Some(path)) => Err(TaskError::Usage(format!(
            "--stereo-config {}: only the d415 profile takes stereo parameters",
            path.display()
        ))),
    }
}

/// Creates the folder `file` will be written in, or fails naming it.
fn create_parent_dir(file: &Path) -> Result<(), TaskError> {
    match file.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::create_dir_all(dir)
            .map_err(|e| TaskError::Output(format!("cannot write {}: {e}", dir.display()))),
        None => Ok(()),
    }
}
