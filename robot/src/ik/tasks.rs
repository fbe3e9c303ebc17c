//! IK tasks: what the robot should do, as costs on the joint displacement.

use nalgebra::{DMatrix, DVector, Isometry3, Point3, Vector3};

use super::{Controlled, check_gain, check_non_negative};
use crate::jacobian::{frame_jacobian, so3_left_jacobian_inverse};
use crate::{KinematicsData, RobotError, RobotModel};

/// The quadratic cost `½ Δqᵀ H Δq + cᵀ Δq` of one task over the controlled joints.
#[derive(Clone, Debug)]
pub struct Objective {
    /// Hessian `(n x n)`.
    pub hessian: DMatrix<f64>,
    /// Linear term `(n)`.
    pub linear: DVector<f64>,
}

/// A task: an error `e(q)` to drive to zero, its Jacobian, and its weights.
pub trait Task {
    /// The task error at the configuration of `data` (`q` is that configuration).
    fn error(&self, model: &RobotModel, data: &KinematicsData, q: &DVector<f64>) -> DVector<f64>;

    /// `∂e/∂q` over the controlled joints `(k x n_controlled)`.
    fn jacobian(
        &self,
        model: &RobotModel,
        data: &KinematicsData,
        q: &DVector<f64>,
        controlled: &Controlled,
    ) -> DMatrix<f64>;

    /// Per-row weights `W` (the diagonal), length `k`.
    fn weights(&self) -> DVector<f64>;

    /// Fraction of the error corrected per tick, `α` in `[0, 1]`.
    fn gain(&self) -> f64;

    /// Levenberg–Marquardt damping `λ`: adds `λ‖W e‖²` to the Hessian's diagonal.
    fn lm_damping(&self) -> f64;

    /// The task's contribution to the QP: `H = JᵀWJ + μI`, `c = JᵀW α e`.
    fn qp_objective(
        &self,
        model: &RobotModel,
        data: &KinematicsData,
        q: &DVector<f64>,
        controlled: &Controlled,
    ) -> Objective {
        let e = self.error(model, data, q);
        let j = self.jacobian(model, data, q, controlled);
        let w = self.weights();
        let weighted_j = DMatrix::from_fn(j.nrows(), j.ncols(), |r, c| w[r] * j[(r, c)]);
        let weighted_e = e.component_mul(&w);
        let mu = self.lm_damping() * weighted_e.norm_squared();
        let mut hessian = j.transpose() * &weighted_j;
        for k in 0..hessian.nrows() {
            hessian[(k, k)] += mu;
        }
        Objective {
            hessian,
            linear: weighted_j.transpose() * (self.gain() * &e),
        }
    }
}

/// Drive a point of a link to a target pose in the world.
///
/// Error `[p - p*; log(R R*ᵀ)]` (position m, rotation vector rad, world frame).
#[derive(Clone, Debug)]
pub struct FrameTask {
    link: usize,
    link_name: String,
    point_in_link: Point3<f64>,
    world_from_target: Isometry3<f64>,
    position_cost: f64,
    orientation_cost: f64,
    gain: f64,
    lm_damping: f64,
}

impl FrameTask {
    /// A task on `link`'s origin with the given costs (per metre and per radian); gain 1,
    /// LM damping 0, target at the identity until [`FrameTask::set_target`].
    pub fn new(
        model: &RobotModel,
        link: &str,
        position_cost: f64,
        orientation_cost: f64,
    ) -> Result<Self, RobotError> {
        Ok(Self {
            link: model.link_id(link)?,
            link_name: link.to_owned(),
            point_in_link: Point3::origin(),
            world_from_target: Isometry3::identity(),
            position_cost: check_non_negative("frame task position cost", position_cost)?,
            orientation_cost: check_non_negative("frame task orientation cost", orientation_cost)?,
            gain: 1.0,
            lm_damping: 0.0,
        })
    }

    /// Sets `α` (checked in `[0, 1]`).
    pub fn with_gain(mut self, gain: f64) -> Result<Self, RobotError> {
        self.gain = check_gain(&format!("frame task on `{}`", self.link_name), gain)?;
        Ok(self)
    }

    /// Sets the Levenberg–Marquardt damping `λ` (non-negative).
    pub fn with_lm_damping(mut self, lm_damping: f64) -> Result<Self, RobotError> {
        self.lm_damping = check_non_negative("frame task LM damping", lm_damping)?;
        Ok(self)
    }

    /// Controls this point of the link instead of its origin (a tool-centre point).
    pub fn with_point(mut self, point_in_link: Point3<f64>) -> Result<Self, RobotError> {
        if !point_in_link.coords.iter().all(|v| v.is_finite()) {
            return Err(RobotError::NonFiniteInput {
                what: format!("frame task point on `{}`", self.link_name),
            });
        }
        self.point_in_link = point_in_link;
        Ok(self)
    }

    /// Sets the target pose of the controlled point.
    pub fn set_target(&mut self, world_from_target: Isometry3<f64>) -> Result<(), RobotError> {
        let t = world_from_target.translation.vector;
        let r = world_from_target.rotation.quaternion().coords;
        if !t.iter().chain(r.iter()).all(|v| v.is_finite()) {
            return Err(RobotError::NonFiniteInput {
                what: format!("frame task target for `{}`", self.link_name),
            });
        }
        self.world_from_target = world_from_target;
        Ok(())
    }

    /// The target pose.
    pub fn target(&self) -> &Isometry3<f64> {
        &self.world_from_target
    }

    /// The controlled point's pose in the world at the configuration of `data`.
    pub fn world_from_point(&self, data: &KinematicsData) -> Isometry3<f64> {
        data.world_from_link[self.link] * nalgebra::Translation3::from(self.point_in_link.coords)
    }

    /// Position error (m) and orientation error (rad) at the configuration of `data`.
    pub fn residual(&self, data: &KinematicsData) -> (f64, f64) {
        let current = self.world_from_point(data);
        (
            (current.translation.vector - self.world_from_target.translation.vector).norm(),
            current.rotation.angle_to(&self.world_from_target.rotation),
        )
    }

    fn rotation_error(&self, data: &KinematicsData) -> Vector3<f64> {
        let current = self.world_from_point(data);
        (current.rotation * self.world_from_target.rotation.inverse()).scaled_axis()
    }
}

impl Task for FrameTask {
    fn error(&self, _: &RobotModel, data: &KinematicsData, _: &DVector<f64>) -> DVector<f64> {
        let current = self.world_from_point(data);
        let dp = current.translation.vector - self.world_from_target.translation.vector;
        let dr = self.rotation_error(data);
        DVector::from_iterator(6, dp.iter().chain(dr.iter()).copied())
    }

    fn jacobian(
        &self,
        model: &RobotModel,
        data: &KinematicsData,
        _: &DVector<f64>,
        controlled: &Controlled,
    ) -> DMatrix<f64> {
        let full = frame_jacobian(model, data, self.link, &self.point_in_link);
        let mut j = controlled.select_columns(&full);
        let jl_inv = so3_left_jacobian_inverse(&self.rotation_error(data));
        let angular = jl_inv * j.rows(3, 3);
        j.rows_mut(3, 3).copy_from(&angular);
        j
    }

    fn weights(&self) -> DVector<f64> {
        let (p, o) = (self.position_cost, self.orientation_cost);
        DVector::from_vec(vec![p, p, p, o, o, o])
    }

    fn gain(&self) -> f64 {
        self.gain
    }

    fn lm_damping(&self) -> f64 {
        self.lm_damping
    }
}

/// Pull the controlled joints towards a reference configuration: error `q - q*`.
#[derive(Clone, Debug)]
pub struct PostureTask {
    target: DVector<f64>,
    cost: f64,
    gain: f64,
}

impl PostureTask {
    /// A posture task towards `target` (a full configuration) with `cost` per rad (or m).
    pub fn new(model: &RobotModel, target: DVector<f64>, cost: f64) -> Result<Self, RobotError> {
        model.check_configuration(&target)?;
        Ok(Self {
            target,
            cost: check_non_negative("posture task cost", cost)?,
            gain: 1.0,
        })
    }

    /// Sets `α` (checked in `[0, 1]`).
    pub fn with_gain(mut self, gain: f64) -> Result<Self, RobotError> {
        self.gain = check_gain("posture task", gain)?;
        Ok(self)
    }
}

impl Task for PostureTask {
    fn error(&self, _: &RobotModel, _: &KinematicsData, q: &DVector<f64>) -> DVector<f64> {
        q - &self.target
    }

    fn jacobian(
        &self,
        model: &RobotModel,
        _: &KinematicsData,
        _: &DVector<f64>,
        controlled: &Controlled,
    ) -> DMatrix<f64> {
        identity_on(model, controlled)
    }

    fn weights(&self) -> DVector<f64> {
        DVector::from_element(self.target.len(), self.cost)
    }

    fn gain(&self) -> f64 {
        self.gain
    }

    fn lm_damping(&self) -> f64 {
        0.0
    }
}

/// `∂q/∂q` over the controlled joints: the identity's controlled columns `(n_dof x n)`.
fn identity_on(model: &RobotModel, controlled: &Controlled) -> DMatrix<f64> {
    controlled.select_columns(&DMatrix::identity(model.n_dof(), model.n_dof()))
}

/// Penalise joint motion itself: error 0, Jacobian the identity, so the cost is `½ c ‖Δq‖²`.
#[derive(Clone, Debug)]
pub struct DampingTask {
    cost: f64,
    n_dof: usize,
}

impl DampingTask {
    /// A damping task on `model`'s joints with `cost` per rad (or m) of displacement.
    pub fn new(model: &RobotModel, cost: f64) -> Result<Self, RobotError> {
        Ok(Self {
            cost: check_non_negative("damping task cost", cost)?,
            n_dof: model.n_dof(),
        })
    }
}

impl Task for DampingTask {
    fn error(&self, _: &RobotModel, _: &KinematicsData, _: &DVector<f64>) -> DVector<f64> {
        DVector::zeros(self.n_dof)
    }

    fn jacobian(
        &self,
        model: &RobotModel,
        _: &KinematicsData,
        _: &DVector<f64>,
        controlled: &Controlled,
    ) -> DMatrix<f64> {
        identity_on(model, controlled)
    }

    fn weights(&self) -> DVector<f64> {
        DVector::from_element(self.n_dof, self.cost)
    }

    fn gain(&self) -> f64 {
        0.0
    }

    fn lm_damping(&self) -> f64 {
        0.0
    }
}
