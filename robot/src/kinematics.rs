//! Forward kinematics: per-configuration scratch data apart from the model.

use nalgebra::{DVector, Isometry3};

use crate::RobotModel;

/// The per-configuration state computed from a [`RobotModel`]: pose of every link.
#[derive(Clone, Debug)]
pub struct KinematicsData {
    /// `world_from_link[i]` is the pose of link `i` in the world (root) frame.
    pub world_from_link: Vec<Isometry3<f64>>,
}

impl KinematicsData {
    /// Scratch data sized for `model`, all links at the identity.
    pub fn new(model: &RobotModel) -> Self {
        Self {
            world_from_link: vec![Isometry3::identity(); model.links.len()],
        }
    }
}

/// Computes `world_from_link` of every link at configuration `q`, with the root link at
/// `world_from_root`.
///
/// `q` must have [`RobotModel::n_dof`] entries (see [`RobotModel::check_configuration`]).
pub fn forward_kinematics(
    model: &RobotModel,
    world_from_root: &Isometry3<f64>,
    q: &DVector<f64>,
    data: &mut KinematicsData,
) {
    data.world_from_link[model.root] = *world_from_root;
    for &j in model.topological_order() {
        let joint = &model.joints[j];
        let q_j = joint.dof.map_or(0.0, |dof| q[dof]);
        data.world_from_link[joint.child] =
            data.world_from_link[joint.parent] * joint.parent_from_child(q_j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotError;
    use nalgebra::Vector3;

    const TWO_LINK: &str = r#"
        <robot name="arm">
          <link name="base"/>
          <link name="upper"/>
          <link name="slider"/>
          <joint name="shoulder" type="revolute">
            <origin xyz="0 0 1" rpy="0 0 0"/>
            <parent link="base"/><child link="upper"/>
            <axis xyz="0 0 1"/>
            <limit lower="-2" upper="2" effort="10" velocity="1"/>
          </joint>
          <joint name="slide" type="prismatic">
            <origin xyz="1 0 0" rpy="0 0 0"/>
            <parent link="upper"/><child link="slider"/>
            <axis xyz="1 0 0"/>
            <limit lower="0" upper="0.5" effort="10" velocity="1"/>
          </joint>
        </robot>"#;

    #[test]
    fn revolute_then_prismatic() -> Result<(), RobotError> {
        let robot = urdf_rs::read_from_string(TWO_LINK).map_err(|e| RobotError::Parse {
            origin: "<string>".into(),
            message: e.to_string(),
        })?;
        let model = RobotModel::from_urdf(&robot, "<string>")?;
        let q = model.configuration_from_named([
            ("shoulder", std::f64::consts::FRAC_PI_2),
            ("slide", 0.25),
        ])?;
        let mut data = KinematicsData::new(&model);
        forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
        let slider = data.world_from_link[model.link_id("slider")?];
        // The shoulder turns the x axis onto y: the slider sits at (0, 1.25, 1).
        assert!((slider.translation.vector - Vector3::new(0.0, 1.25, 1.0)).norm() < 1e-12);
        assert!(matches!(
            model.configuration_from_named([("slide", 0.6)]),
            Err(RobotError::OutOfLimits { .. })
        ));
        assert!(matches!(
            model.configuration_from_named([("elbow", 0.0)]),
            Err(RobotError::UnknownJoint { .. })
        ));
        assert!(matches!(
            model.configuration_from_named([("shoulder", f64::NAN)]),
            Err(RobotError::NonFinite { .. })
        ));
        Ok(())
    }
}
