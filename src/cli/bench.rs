//! `clearbench bench`: the pick-and-place and pouring benchmarks, their charts and the merge
//! of shard runs.

use std::path::PathBuf;

use clap::Subcommand;
use clearbench_tasks::{
    BenchOptions, BenchTask, TaskError, bench, chart_data, draw_chart, instances_report,
    merge_results, parse_shard, results_table, speed_summary,
};

use super::create_parent_dir;
use super::list::ListArgs;
use crate::flags;

/// The benchmarks and what is done with their results.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// The paper's pick-and-place experiment: pick a cup, place it upright on a target.
    PickPlace(RunArgs),
    /// The paper's pouring experiment: pick a cup of water, pour it into a bowl.
    Pour(RunArgs),
    /// Chart pick and place (or pour) success against pose error from noisy-oracle runs.
    Chart(ChartArgs),
    /// Merge the results.json of shard runs into one table and results.json.
    Merge(MergeArgs),
    /// Per instance: place (or pour) success and median pose error against the instance's
    /// height, as a PNG and a table per run.
    Instances(InstancesArgs),
}

impl BenchCommand {
    /// Whether the command reads the shipped assets.
    pub fn reads_shipped_assets(&self) -> bool {
        matches!(self, Self::PickPlace(_) | Self::Pour(_))
    }
}

/// The arguments of a benchmark run.
#[derive(clap::Args)]
pub struct RunArgs {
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

/// The arguments of `bench chart`.
#[derive(clap::Args)]
pub struct ChartArgs {
    /// results.json files, or the run folders holding them.
    #[arg(required = true)]
    results: Vec<PathBuf>,
    /// The PNG to write.
    #[arg(long, default_value = "out/bench/success_vs_pose_error.png")]
    out: PathBuf,
    /// A TrueType font for the labels (default: DejaVu Sans or Arial where installed).
    #[arg(long)]
    font: Option<PathBuf>,
}

/// The arguments of `bench instances`.
#[derive(clap::Args)]
pub struct InstancesArgs {
    /// results.json files, or the run folders holding them (one task).
    #[arg(required = true)]
    results: Vec<PathBuf>,
    /// The PNG to write.
    #[arg(long, default_value = "out/bench/instances.png")]
    out: PathBuf,
    /// A TrueType font for the labels (default: DejaVu Sans or Arial where installed).
    #[arg(long)]
    font: Option<PathBuf>,
}

/// The arguments of `bench merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Folders holding a shard's results.json.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder for the merged results.json.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
}

/// Runs `command`.
pub fn run(command: BenchCommand) -> Result<(), TaskError> {
    match command {
        BenchCommand::PickPlace(args) => run_benchmark(BenchTask::PickPlace, args),
        BenchCommand::Pour(args) => run_benchmark(BenchTask::Pour, args),
        BenchCommand::Chart(args) => chart(args),
        BenchCommand::Instances(InstancesArgs { results, out, font }) => {
            create_parent_dir(&out)?;
            print!("{}", instances_report(&results, font.as_deref(), &out)?);
            println!("chart: {}", out.display());
            Ok(())
        }
        BenchCommand::Merge(MergeArgs { dirs, out }) => {
            let document = merge_results(&dirs, &out)?;
            print!("{}", results_table(&document));
            print!("{}", speed_summary(&document).unwrap_or_default());
            println!("results: {}", out.join("results.json").display());
            Ok(())
        }
    }
}

fn run_benchmark(task: BenchTask, args: RunArgs) -> Result<(), TaskError> {
    let RunArgs {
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
        ..list.options(task)?
    };
    let document = bench(&options)?;
    print!("{}", results_table(&document));
    print!("{}", speed_summary(&document).unwrap_or_default());
    println!("results: {}", out.join("results.json").display());
    Ok(())
}

fn chart(ChartArgs { results, out, font }: ChartArgs) -> Result<(), TaskError> {
    let data = chart_data(&results)?;
    create_parent_dir(&out)?;
    draw_chart(&data, font.as_deref(), &out)?;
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
    Ok(())
}
