//! The simulator's error type.

use clearbench_robot::RobotError;

/// What can go wrong building or driving a simulated world.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The robot description is invalid (wraps the robot crate's error).
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// No body, link or object of that name.
    #[error("no body named `{name}`; the bodies are: {}", valid.join(", "))]
    UnknownBody {
        /// The name asked for.
        name: String,
        /// The valid names.
        valid: Vec<String>,
    },
    /// An object instance that is not in the library.
    #[error("no object instance named `{name}` (see `clearbench objects`)")]
    UnknownObject {
        /// The name asked for.
        name: String,
    },
    /// A shape that could not be built (degenerate geometry).
    #[error("object `{name}`: cannot build its collider: {reason}")]
    Geometry {
        /// The object.
        name: String,
        /// Why.
        reason: String,
    },
    /// A command that is not a finite number.
    #[error("{what}: value {value} is not a finite number")]
    NonFinite {
        /// What was commanded.
        what: String,
        /// The value.
        value: f64,
    },
    /// A robot simplification that cannot be applied to this robot.
    #[error("robot simplification: {0}")]
    Simplification(String),
    /// A camera or rendering parameter that is out of range.
    #[error("camera: {0}")]
    Camera(String),
}
