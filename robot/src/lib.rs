//! The robot side of clearbench: what runs on a real Fetch as well as in simulation.
//!
//! - [`UrdfDocument`] reads a URDF, resolves `package://` URIs through a [`PackagePath`] and
//!   replaces missing meshes with fallbacks (reported as [`UrdfWarning`]s).
//! - [`RobotModel`] is the immutable kinematic tree with limits and mass properties;
//!   [`KinematicsData`] holds per-configuration state, filled by [`forward_kinematics`];
//!   [`gravity_torques`] gives the efforts that hold a configuration; [`frame_jacobian`]
//!   the `(6 x n_dof)` world-frame Jacobian of any frame.
//! - [`ik`]: QP differential inverse kinematics on clarabel (tasks, limits, [`ik::IkSolver`]).
//! - [`motion`]: straight-line Cartesian moves with speed and acceleration limits, holds and
//!   gripper commands.
//! - [`planning`]: side grasps, upright placing and pouring from an object's pose and scale.
//!
//! This crate never depends on the simulator.

mod dynamics;
mod error;
pub mod fetch;
pub mod ik;
mod jacobian;
mod kinematics;
mod model;
pub mod motion;
mod package;
pub mod planning;
mod urdf;

pub use dynamics::gravity_torques;
pub use error::RobotError;
pub use jacobian::{frame_jacobian, skew, so3_left_jacobian_inverse};
pub use kinematics::{KinematicsData, forward_kinematics};
pub use model::{Joint, JointKind, Link, RobotModel};
pub use package::PackagePath;
pub use urdf::{UrdfDocument, UrdfWarning, inertia_box_size};
