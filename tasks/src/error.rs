//! The tasks crate's error type: every user-facing failure, one line each.

use clearbench_robot::RobotError;
use clearbench_sim::SimError;

/// A failure of a clearbench command, caused by its input.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// From the robot crate.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A command-line value that does not parse.
    #[error("{0}")]
    Usage(String),
}
