//! Static dynamics: the joint efforts that hold a configuration against gravity.

use nalgebra::{DVector, Vector3};

use crate::{JointKind, KinematicsData, RobotModel};

/// The effort each movable joint must exert to hold the robot still at the configuration of
/// `data` under `gravity` (m/s², world frame), N·m or N, in configuration order.
///
/// `data` must hold the forward kinematics of that configuration. With `V(q) = -Σ m g·c(q)`
/// the potential energy of the link centres of mass `c`, the holding effort is
/// `τ_j = ∂V/∂q_j = -Σ_{l below j} m_l g · ∂c_l/∂q_j`.
pub fn gravity_torques(
    model: &RobotModel,
    data: &KinematicsData,
    gravity: &Vector3<f64>,
) -> DVector<f64> {
    let centres: Vec<Vector3<f64>> = model
        .links
        .iter()
        .zip(&data.world_from_link)
        .map(|(link, world_from_link)| {
            (world_from_link * link.link_from_inertial)
                .translation
                .vector
        })
        .collect();
    let mut tau = DVector::zeros(model.n_dof());
    for joint in model.movable_joints() {
        let Some(dof) = joint.dof else { continue };
        let world_from_joint = data.world_from_link[joint.parent] * joint.parent_from_joint;
        let axis = world_from_joint.rotation * joint.axis.into_inner();
        let origin = world_from_joint.translation.vector;
        let mut generalized_force = 0.0;
        for &link in model.subtree_links(joint.child) {
            let m = model.links[link].mass;
            let dc_dq = match joint.kind {
                JointKind::Prismatic => axis,
                _ => axis.cross(&(centres[link] - origin)),
            };
            generalized_force += m * gravity.dot(&dc_dq);
        }
        tau[dof] = -generalized_force;
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RobotError, forward_kinematics};
    use nalgebra::Isometry3;

    #[test]
    fn horizontal_pendulum_needs_m_g_l() -> Result<(), RobotError> {
        let xml = r#"<robot name="p">
          <link name="base"/>
          <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
            <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
          <link name="slider"><inertial><mass value="1"/>
            <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
          <joint name="hinge" type="continuous"><parent link="base"/><child link="arm"/>
            <axis xyz="0 1 0"/><limit effort="100" velocity="1"/></joint>
          <joint name="lift" type="prismatic"><parent link="arm"/><child link="slider"/>
            <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
            <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
        </robot>"#;
        let robot = urdf_rs::read_from_string(xml).map_err(|e| RobotError::Parse {
            origin: "<string>".into(),
            message: e.to_string(),
        })?;
        let model = RobotModel::from_urdf(&robot, "<string>")?;
        let mut data = KinematicsData::new(&model);
        forward_kinematics(
            &model,
            &Isometry3::identity(),
            &model.zero_configuration(),
            &mut data,
        );
        let tau = gravity_torques(&model, &data, &Vector3::new(0.0, 0.0, -9.81));
        // Rotating about +y lowers +x: holding needs -(2·0.5 + 1·1)·g about y.
        assert!((tau[0] + 2.0 * 9.81).abs() < 1e-9, "{tau}");
        // The slider's lift holds 1 kg against gravity.
        assert!((tau[1] - 9.81).abs() < 1e-9, "{tau}");
        Ok(())
    }
}
