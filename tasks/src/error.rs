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
    /// A command-line value that does not parse.
    #[error("{0}")]
    Usage(String),
}
