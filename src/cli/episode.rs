//! `clearbench episode`: one episode of a benchmark's list, logged and optionally profiled.

use std::path::PathBuf;

use clearbench_tasks::record::EpisodeLog;
use clearbench_tasks::{TaskError, run_one};

use super::TaskArg;
use super::list::{ListArgs, print_episode};

/// The arguments of `episode`.
#[derive(clap::Args)]
pub struct Args {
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
}

/// Runs the episode and prints its outcome, its profile and its log files.
pub fn run(args: Args) -> Result<(), TaskError> {
    let options = args.list.options(args.task.into())?;
    let log = EpisodeLog {
        mcap: args.mcap,
        rrd: args.rrd,
        viewer: false,
        profile: args.profile,
    };
    let result = run_one(&options, args.episode, &log)?;
    print_episode(&result);
    if let Some(profile) = &result.outcome.profile {
        print!("{}", profile.report(result.outcome.sim_secs));
    }
    for file in [&log.mcap, &log.rrd].into_iter().flatten() {
        println!("log: {}", file.display());
    }
    Ok(())
}
