//! The robot side of clearbench: what runs on a real Fetch as well as in simulation.
//!
//! - [`UrdfDocument`] reads a URDF, resolves `package://` URIs through a [`PackagePath`] and
//!   replaces missing meshes with fallbacks (reported as [`UrdfWarning`]s).
//! - [`RobotModel`] is the immutable kinematic tree with limits and mass properties;
//!   [`KinematicsData`] holds per-configuration state, filled by [`forward_kinematics`];
//!   [`gravity_torques`] gives the efforts that hold a configuration.
//!
//! This crate never depends on the simulator.

mod dynamics;
mod error;
mod kinematics;
mod model;
mod package;
mod urdf;

pub use dynamics::gravity_torques;
pub use error::RobotError;
pub use kinematics::{KinematicsData, forward_kinematics};
pub use model::{Joint, JointKind, Link, RobotModel};
pub use package::PackagePath;
pub use urdf::{UrdfDocument, UrdfWarning};
