//! IK limits: inequalities `G Δq ≤ h` on the joint displacement of one tick.

use nalgebra::{DMatrix, DVector};

use super::{Controlled, check_gain};
use crate::{RobotError, RobotModel};

/// A block of inequality rows `G Δq ≤ h` over the controlled joints.
#[derive(Clone, Debug)]
pub struct Constraint {
    /// `(m x n_controlled)`.
    pub g: DMatrix<f64>,
    /// `(m)`.
    pub h: DVector<f64>,
}

/// A limit on the joint displacement of one tick of `dt_secs`.
pub trait Limit {
    /// The inequalities at configuration `q`, or `None` when the limit does not apply.
    fn qp_inequalities(
        &self,
        model: &RobotModel,
        q: &DVector<f64>,
        controlled: &Controlled,
        dt_secs: f64,
    ) -> Option<Constraint>;
}

/// Keep joints within their position limits: `Δq ≤ gain (q_max - q)` and
/// `-Δq ≤ gain (q - q_min)` for every controlled joint with finite limits.
#[derive(Clone, Debug)]
pub struct ConfigurationLimit {
    gain: f64,
}

impl ConfigurationLimit {
    /// A configuration limit approaching the bounds by at most `gain` of the remaining
    /// distance per tick (mink's default is 0.95).
    pub fn new(gain: f64) -> Result<Self, RobotError> {
        Ok(Self {
            gain: check_gain("configuration limit", gain)?,
        })
    }
}

impl Limit for ConfigurationLimit {
    fn qp_inequalities(
        &self,
        model: &RobotModel,
        q: &DVector<f64>,
        controlled: &Controlled,
        _dt_secs: f64,
    ) -> Option<Constraint> {
        let n = controlled.len();
        let mut rows: Vec<(usize, f64, f64)> = Vec::new();
        for (k, &dof) in controlled.dofs().iter().enumerate() {
            let joint = model.movable_joint(dof);
            if joint.upper.is_finite() {
                rows.push((k, 1.0, self.gain * (joint.upper - q[dof])));
            }
            if joint.lower.is_finite() {
                rows.push((k, -1.0, self.gain * (q[dof] - joint.lower)));
            }
        }
        if rows.is_empty() {
            return None;
        }
        let mut g = DMatrix::zeros(rows.len(), n);
        let mut h = DVector::zeros(rows.len());
        for (r, (k, sign, bound)) in rows.into_iter().enumerate() {
            g[(r, k)] = sign;
            h[r] = bound;
        }
        Some(Constraint { g, h })
    }
}

/// Keep joint speeds within limits: `|Δq| ≤ v_max dt`.
#[derive(Clone, Debug)]
pub struct VelocityLimit {
    /// Per controlled joint, rad/s or m/s.
    max_velocity: DVector<f64>,
}

impl VelocityLimit {
    /// The URDF velocity limits of the controlled joints.
    pub fn from_model(model: &RobotModel, controlled: &Controlled) -> Self {
        let joints: Vec<f64> = model.movable_joints().map(|j| j.velocity).collect();
        Self {
            max_velocity: DVector::from_iterator(
                controlled.len(),
                controlled.dofs().iter().map(|&d| joints[d]),
            ),
        }
    }

    /// The velocity limits, per controlled joint.
    pub fn max_velocity(&self) -> &DVector<f64> {
        &self.max_velocity
    }
}

impl Limit for VelocityLimit {
    fn qp_inequalities(
        &self,
        _: &RobotModel,
        _: &DVector<f64>,
        controlled: &Controlled,
        dt_secs: f64,
    ) -> Option<Constraint> {
        let n = controlled.len();
        let mut g = DMatrix::zeros(2 * n, n);
        let mut h = DVector::zeros(2 * n);
        for k in 0..n {
            g[(2 * k, k)] = 1.0;
            g[(2 * k + 1, k)] = -1.0;
            h[2 * k] = self.max_velocity[k] * dt_secs;
            h[2 * k + 1] = self.max_velocity[k] * dt_secs;
        }
        Some(Constraint { g, h })
    }
}
