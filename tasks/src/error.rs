//! The tasks crate's error type: every user-facing failure, one line each.

use clearbench_perception::PerceptionError;
use clearbench_robot::RobotError;
use clearbench_sim::SimError;

/// A failure of a clearbench command, caused by its input.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// From the robot crate.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// From perception: datasets, weights, patches.
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// No assets folder (the Fetch URDF, the shipped weights) where clearbench looks.
    #[error(transparent)]
    Assets(#[from] crate::AssetsError),
    /// An episode used up its simulated-time budget.
    #[error("timeout: the episode used up its budget of {budget_secs} s of simulated time")]
    Timeout {
        /// The budget, s.
        budget_secs: f64,
    },
    /// A command-line value that does not parse or does not fit the command.
    #[error("{0}")]
    Usage(String),
    /// An input file or folder (a log, a results file, a dataset) that is missing, unreadable
    /// or malformed; the message names it.
    #[error("{0}")]
    Input(String),
    /// An output that cannot be written (a file, a folder, a recording, the viewer); the
    /// message names it.
    #[error("{0}")]
    Output(String),
    /// A network whose weights could not be loaded; the message names the weights.
    #[error("{0}")]
    Model(String),
}

impl TaskError {
    /// The process exit code the command line gives for this failure. Every variant is
    /// caused by what the user passed in (a flag, a file, weights, a URDF, an output path, a
    /// budget) and gets 2, the code of bad input; the match is exhaustive so that a new kind
    /// of failure must choose its code here.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Robot(_)
            | Self::Perception(_)
            | Self::Sim(_)
            | Self::Assets(_)
            | Self::Timeout { .. }
            | Self::Usage(_)
            | Self::Input(_)
            | Self::Output(_)
            | Self::Model(_) => 2,
        }
    }
}
