//! Geometric Jacobians of frames, and SO(3) helpers for rotation errors.

use nalgebra::{DMatrix, Matrix3, Point3, Vector3};

use crate::{JointKind, KinematicsData, RobotModel};

/// The geometric Jacobian `(6 x n_dof)` of a point fixed in `link`, in the world frame.
///
/// Rows 0–2 map joint velocities to the point's linear velocity, rows 3–5 to the link's angular
/// velocity, both in world coordinates. `point_in_link` is the point in the link frame (the
/// link origin for `Point3::origin()`). `data` must hold the forward kinematics of the
/// configuration.
pub fn frame_jacobian(
    model: &RobotModel,
    data: &KinematicsData,
    link: usize,
    point_in_link: &Point3<f64>,
) -> DMatrix<f64> {
    let mut jacobian = DMatrix::zeros(6, model.n_dof());
    let point = data.world_from_link[link] * point_in_link;
    let mut current = link;
    while let Some(j) = model.links[current].parent_joint {
        let joint = &model.joints[j];
        if let Some(dof) = joint.dof {
            let world_from_joint = data.world_from_link[joint.parent] * joint.parent_from_joint;
            let axis = world_from_joint.rotation * joint.axis.into_inner();
            match joint.kind {
                JointKind::Prismatic => {
                    jacobian.fixed_view_mut::<3, 1>(0, dof).copy_from(&axis);
                }
                JointKind::Revolute | JointKind::Continuous => {
                    let origin = Point3::from(world_from_joint.translation.vector);
                    let linear = axis.cross(&(point - origin));
                    jacobian.fixed_view_mut::<3, 1>(0, dof).copy_from(&linear);
                    jacobian.fixed_view_mut::<3, 1>(3, dof).copy_from(&axis);
                }
                JointKind::Fixed => {}
            }
        }
        current = joint.parent;
    }
    jacobian
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Inverse of the left Jacobian of SO(3) at rotation vector `phi`: the map from angular
/// velocity `ω` (world frame) to `d/dt log(R)` when `Ṙ = [ω]× R`.
pub fn so3_left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = skew(phi);
    if theta < 1e-6 {
        // Series: I - K/2 + K²/12.
        return Matrix3::identity() - 0.5 * k + k * k / 12.0;
    }
    let coefficient = 1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin());
    Matrix3::identity() - 0.5 * k + coefficient * k * k
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn left_jacobian_inverse_matches_finite_differences() {
        let phi = Vector3::new(0.3, -0.7, 1.1);
        let omega = Vector3::new(0.2, 0.5, -0.4);
        let h = 1e-7;
        let r = UnitQuaternion::from_scaled_axis(phi);
        let moved = UnitQuaternion::from_scaled_axis(omega * h) * r;
        let numeric = (moved.scaled_axis() - r.scaled_axis()) / h;
        let analytic = so3_left_jacobian_inverse(&phi) * omega;
        assert!(
            (numeric - analytic).norm() < 1e-6,
            "{numeric} vs {analytic}"
        );
        assert!((skew(&phi) * omega - phi.cross(&omega)).norm() < 1e-15);
    }
}
