//! Differential inverse kinematics as one quadratic program per control tick, mink-style.
//!
//! Each tick stacks [`Task`]s (costs on the joint displacement `Δq`) and [`Limit`]s
//! (inequalities `G Δq ≤ h`) into
//!
//! ```text
//! min_Δq  Σ_tasks ½‖J Δq + α e‖²_W + ½ μ ‖Δq‖²   s.t.  G Δq ≤ h
//! ```
//!
//! with `μ = λ‖W e‖²` the Levenberg–Marquardt damping of each task, and solves it with
//! clarabel, or, where every limit row bounds a single joint, with an exact active-set method
//! for bounds (see [`QpMethod`]). The result is the velocity `Δq / dt` of the [`Controlled`] joints.

mod box_qp;
mod limits;
mod solve;
mod tasks;

pub use limits::{ConfigurationLimit, Constraint, Limit, VelocityLimit};
pub use solve::{Controlled, IkSolver, QpMethod, integrate, reach};
pub use tasks::{DampingTask, FrameTask, Objective, PostureTask, Task};

pub(crate) fn check_gain(what: &str, gain: f64) -> Result<f64, crate::RobotError> {
    if gain.is_finite() && (0.0..=1.0).contains(&gain) {
        Ok(gain)
    } else {
        Err(crate::RobotError::InvalidGain {
            what: what.to_owned(),
            value: gain,
        })
    }
}

pub(crate) fn check_non_negative(what: &str, value: f64) -> Result<f64, crate::RobotError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(crate::RobotError::InvalidParameter {
            what: what.to_owned(),
            value,
        })
    }
}
