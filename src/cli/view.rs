//! `clearbench view`: an episode's MCAP replayed into Rerun, or a benchmark episode run into
//! it.

use std::path::PathBuf;

use clearbench_tasks::record::EpisodeLog;
use clearbench_tasks::{TaskError, ViewTarget, replay_mcap, rerun_layout, rerun_on_path, run_one};

use super::list::{ListArgs, print_episode};
use super::{TaskArg, create_parent_dir};

/// The arguments of `view`.
#[derive(clap::Args)]
pub struct Args {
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
}

impl Args {
    /// Whether the command reads the shipped assets: only to run an episode.
    pub fn reads_shipped_assets(&self) -> bool {
        self.task.is_some()
    }
}

/// Replays the file or runs the episode into the viewer or a recording.
pub fn run(args: Args) -> Result<(), TaskError> {
    let viewer = rerun_on_path();
    if args.spawn && viewer.is_none() {
        return Err(TaskError::Usage(
            "--spawn: no `rerun` on PATH (install the viewer with `pip install rerun-sdk==0.36.*`)"
                .into(),
        ));
    }
    let default_out = match &args.file {
        Some(file) => file.with_extension("replay.rrd"),
        None => PathBuf::from(format!("out/view/episode-{:05}.rrd", args.episode)),
    };
    let target = match (args.out, viewer.is_some()) {
        (Some(out), _) => ViewTarget::File(out),
        (None, true) => ViewTarget::Spawn,
        (None, false) => ViewTarget::File(default_out),
    };
    if let ViewTarget::File(out) = &target {
        create_parent_dir(out)?;
    }
    match (args.file, args.task) {
        (Some(file), _) => {
            let summary = replay_mcap(&file, &target, args.partial)?;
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
            let options = args.list.options(task.into())?;
            let log = match &target {
                ViewTarget::File(out) => EpisodeLog {
                    rrd: Some(out.clone()),
                    ..EpisodeLog::none()
                },
                ViewTarget::Spawn => EpisodeLog::spawn_viewer(),
            };
            print_episode(&run_one(&options, args.episode, &log)?);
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
    Ok(())
}
