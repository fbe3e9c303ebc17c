//! The robot crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong when reading a robot description or a configuration.
///
/// Every variant names its culprit (file, joint, value) so that a command-line tool can print
/// it as one line.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The URDF file could not be read.
    #[error("cannot read URDF {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML or not a valid URDF document.
    #[error("malformed URDF {origin}: {message}")]
    Parse {
        /// The file, or `<string>` for in-memory descriptions.
        origin: String,
        /// The parser's message, on one line.
        message: String,
    },
    /// The URDF parses, but its kinematic tree or a value in it is invalid.
    #[error("invalid URDF {origin}: {message}")]
    Invalid {
        /// The file, or `<string>`.
        origin: String,
        /// What is wrong, naming the link or joint.
        message: String,
    },
    /// A `package://` URI whose package is found on none of the search paths.
    #[error("{uri}: package `{package}` not found on the package path [{}] (add one with --package-path or ROS_PACKAGE_PATH)", searched.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    PackageNotFound {
        /// The URI as written in the URDF.
        uri: String,
        /// The package name.
        package: String,
        /// The directories searched, in order.
        searched: Vec<PathBuf>,
    },
    /// A joint name that the robot does not have.
    #[error("unknown joint `{name}`; the movable joints are: {}", valid.join(", "))]
    UnknownJoint {
        /// The name asked for.
        name: String,
        /// The movable joints of the robot.
        valid: Vec<String>,
    },
    /// A link name that the robot does not have.
    #[error("unknown link `{name}`; the links are: {}", valid.join(", "))]
    UnknownLink {
        /// The name asked for.
        name: String,
        /// The links of the robot.
        valid: Vec<String>,
    },
    /// A joint value that is not a finite number.
    #[error("joint `{joint}`: value {value} is not a finite number")]
    NonFinite {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
    /// A joint value outside the joint's limits.
    #[error("joint `{joint}`: value {value} is outside its limits [{lower}, {upper}]")]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
        /// Lower limit (rad or m).
        lower: f64,
        /// Upper limit (rad or m).
        upper: f64,
    },
    /// A configuration vector of the wrong length.
    #[error("configuration has {got} values, the robot has {expected} movable joints")]
    ConfigurationSize {
        /// Values given.
        got: usize,
        /// Movable joints.
        expected: usize,
    },
    /// A task or limit gain outside `[0, 1]`.
    #[error("{what}: gain {value} is outside [0, 1]")]
    InvalidGain {
        /// The task or limit.
        what: String,
        /// The gain given.
        value: f64,
    },
    /// A cost, weight or time step that is negative or not finite.
    #[error("{what}: {value} must be a finite, non-negative number")]
    InvalidParameter {
        /// The parameter.
        what: String,
        /// The value given.
        value: f64,
    },
    /// A target or state holding NaN or infinity.
    #[error("{what} holds a value that is not a finite number")]
    NonFiniteInput {
        /// What was given.
        what: String,
    },
    /// The IK quadratic program has no solution (inconsistent limits) or the solver failed.
    #[error("inverse kinematics: the QP could not be solved ({status})")]
    IkFailed {
        /// The solver's status.
        status: String,
    },
    /// An object the gripper cannot hold.
    #[error("cannot grasp `{object}`: {width_m:.3} m wide, the gripper opens {stroke_m:.3} m")]
    TooWide {
        /// The object.
        object: String,
        /// Its width, m.
        width_m: f64,
        /// The gripper stroke, m.
        stroke_m: f64,
    },
    /// No candidate passed the checks.
    #[error("no grasp for `{object}`: {reason}")]
    NoGrasp {
        /// The object.
        object: String,
        /// Why each candidate failed.
        reason: String,
    },
    /// The fingers closed well inside the object's estimated width.
    #[error(
        "grasp check: the fingers closed to {:.1} cm on `{object}`, estimated {:.1} cm wide: not held as planned",
        width_m * 100.0,
        estimated_m * 100.0
    )]
    GraspCheck {
        /// The object.
        object: String,
        /// Distance between the finger faces, m.
        width_m: f64,
        /// The object's estimated width, m.
        estimated_m: f64,
    },
}
