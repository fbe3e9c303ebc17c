//! The simulated world of clearbench: a Rapier physics scene with a Fetch robot loaded from its
//! URDF, a table, and transparent cups and bowls from a procedural object library.
//!
//! - [`objects`]: the ClearPose categories as generated meshes, instances, split and `s_prior`.
//! - [`SimRobot`]: a URDF loaded as a fixed-base Rapier multibody with a position motor on
//!   every movable joint, gravity-compensated so it holds any commanded configuration; joints
//!   a task never moves can be locked, and leaf joints (the fingers) taken out of the
//!   multibody onto impulse joints ([`RobotSimplification`]).
//! - [`render`]: the synthetic RGB-D camera (ray-traced glass, a depth sensor model that fails
//!   on it, ground truth).
//! - [`SimWorld`]: the scene ([`WorldSpec`]) stepped at a fixed timestep ([`TIMESTEP_SECS`]);
//!   bodies by name, joint positions and velocities, reset from a seed.
//!
//! Deterministic: the same spec, seed and commands give bit-identical states on one binary.

mod convert;
mod error;
pub mod layout;
mod liquid;
pub mod objects;
mod profile;
pub mod render;
mod robot;
mod simplify;
mod world;

pub use error::SimError;
pub use profile::PhysicsProfile;
pub use robot::{MotorGains, RobotSimplification, SimRobot};
pub use world::{
    CONTACT_RECYCLE_DISTANCE_M, GRAVITY_M_S2, ObjectPlacement, PREDICTION_DISTANCE_M,
    SOLVER_SUBSTEPS, SimWorld, TIMESTEP_SECS, TableSpec, WorldSpec,
};
