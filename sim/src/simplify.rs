//! Making a URDF cheaper to simulate without changing what it does: joints a task never moves
//! locked at their start value, and links on fixed joints merged into their parents.
//!
//! Rapier's multibody spends most of a step on its mass matrix, whose cost grows with the
//! number of links times the square of the degrees of freedom. The Fetch has 25 links and 15
//! degrees of freedom, but a table-top task moves only the torso, the arm and the fingers.

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use urdf_rs::{Inertia, JointType, Pose, Robot, Vec3};

fn isometry(pose: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
        UnitQuaternion::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]),
    )
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let (r, p, y) = iso.rotation.euler_angles();
    let t = iso.translation.vector;
    Pose {
        xyz: Vec3([t.x, t.y, t.z]),
        rpy: Vec3([r, p, y]),
    }
}

fn tensor(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// Turns each joint named in `locked` (with its value, rad or m) into a fixed joint holding
/// that value.
pub(crate) fn lock_joints(robot: &mut Robot, locked: &[(String, f64)]) {
    for joint in &mut robot.joints {
        let Some((_, q)) = locked.iter().find(|(name, _)| *name == joint.name) else {
            continue;
        };
        let axis = Vector3::from(joint.axis.xyz.0);
        let Some(axis) = Unit::try_new(axis, 1e-12) else {
            continue;
        };
        let motion = match joint.joint_type {
            JointType::Revolute | JointType::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&axis, *q),
            ),
            JointType::Prismatic => Isometry3::translation(axis.x * q, axis.y * q, axis.z * q),
            _ => continue,
        };
        joint.origin = pose(&(isometry(&joint.origin) * motion));
        joint.joint_type = JointType::Fixed;
    }
}

/// Merges every link attached by a fixed joint into its parent: its visuals, collisions and
/// inertia move to the parent (the inertia combined about the joint centre of mass), and its
/// children hang from the parent, with their joint origins composed. Link poses and the
/// kinematic tree of the moving joints stay the same.
pub(crate) fn merge_fixed_links(robot: &mut Robot) {
    while let Some(j) = robot
        .joints
        .iter()
        .position(|j| j.joint_type == JointType::Fixed)
    {
        let joint = robot.joints.remove(j);
        let (parent, child) = (joint.parent.link.clone(), joint.child.link.clone());
        let parent_from_child = isometry(&joint.origin);
        let Some(c) = robot.links.iter().position(|l| l.name == child) else {
            continue;
        };
        let child_link = robot.links.remove(c);
        let Some(parent_link) = robot.links.iter_mut().find(|l| l.name == parent) else {
            continue;
        };
        for mut visual in child_link.visual {
            visual.origin = pose(&(parent_from_child * isometry(&visual.origin)));
            parent_link.visual.push(visual);
        }
        for mut collision in child_link.collision {
            collision.origin = pose(&(parent_from_child * isometry(&collision.origin)));
            parent_link.collision.push(collision);
        }
        let (a, b) = (&parent_link.inertial, &child_link.inertial);
        let (ma, mb) = (a.mass.value, b.mass.value);
        if mb > 0.0 {
            let frame_a = isometry(&a.origin);
            let frame_b = parent_from_child * isometry(&b.origin);
            let (ca, cb) = (frame_a.translation.vector, frame_b.translation.vector);
            let com = (ca * ma + cb * mb) / (ma + mb);
            let about = |frame: &Isometry3<f64>, i: &Inertia, m: f64, c: Vector3<f64>| {
                let r = frame.rotation.to_rotation_matrix();
                let d = c - com;
                r * tensor(i) * r.transpose()
                    + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
            };
            let total = about(&frame_a, &a.inertia, ma, ca) + about(&frame_b, &b.inertia, mb, cb);
            parent_link.inertial.origin = Pose {
                xyz: Vec3([com.x, com.y, com.z]),
                rpy: Vec3([0.0; 3]),
            };
            parent_link.inertial.mass.value = ma + mb;
            parent_link.inertial.inertia = Inertia {
                ixx: total[(0, 0)],
                ixy: total[(0, 1)],
                ixz: total[(0, 2)],
                iyy: total[(1, 1)],
                iyz: total[(1, 2)],
                izz: total[(2, 2)],
            };
        }
        for grandchild in robot.joints.iter_mut().filter(|g| g.parent.link == child) {
            grandchild.parent.link = parent.clone();
            grandchild.origin = pose(&(parent_from_child * isometry(&grandchild.origin)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const URDF: &str = r#"<robot name="r">
      <link name="base"><inertial><mass value="2"/><origin xyz="0 0 0.1"/>
        <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="plate"><inertial><mass value="1"/><origin xyz="0.2 0 0"/>
        <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial>
        <collision><origin xyz="0.1 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
      <link name="arm"/>
      <joint name="fix" type="fixed"><parent link="base"/><child link="plate"/>
        <origin xyz="0 0 0.5" rpy="0 0 1.5707963267948966"/></joint>
      <joint name="spin" type="revolute"><parent link="plate"/><child link="arm"/>
        <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;

    #[test]
    fn merging_keeps_poses_mass_and_inertia() -> Result<(), urdf_rs::UrdfError> {
        let mut robot = urdf_rs::read_from_string(URDF)?;
        merge_fixed_links(&mut robot);
        assert_eq!(robot.links.len(), 2);
        let base = &robot.links[0];
        // The plate's box: 0.1 along the plate's x, which is the base's y, 0.5 up.
        let c = isometry(&base.collision[0].origin).translation.vector;
        assert!((c - Vector3::new(0.0, 0.1, 0.5)).norm() < 1e-12, "{c:?}");
        // Mass 3 kg at the mean of (0, 0, 0.1)·2 and (0, 0.2, 0.5)·1.
        assert_eq!(base.inertial.mass.value, 3.0);
        let com = Vector3::from(base.inertial.origin.xyz.0);
        assert!(
            (com - Vector3::new(0.0, 0.2 / 3.0, 0.7 / 3.0)).norm() < 1e-12,
            "{com:?}"
        );
        // izz: 0.1 + 0.03 + parallel axes, 2·(0.2/3)² + 1·(0.4/3)².
        let izz = 0.1 + 0.03 + 2.0 * (0.2f64 / 3.0).powi(2) + (0.4f64 / 3.0).powi(2);
        assert!((base.inertial.inertia.izz - izz).abs() < 1e-12);
        // The plate's ixx (0.01) lies along the base's y after the quarter turn.
        let dz = (0.5f64 - 0.1) / 3.0;
        let iyy = 0.1 + 0.01 + 2.0 * dz.powi(2) + (2.0 * dz).powi(2);
        assert!((base.inertial.inertia.iyy - iyy).abs() < 1e-12);
        // The revolute joint now hangs from the base at the composed origin.
        let spin = &robot.joints[0];
        assert_eq!(spin.parent.link, "base");
        let o = isometry(&spin.origin).translation.vector;
        assert!((o - Vector3::new(0.0, 0.3, 0.5)).norm() < 1e-12, "{o:?}");
        Ok(())
    }

    #[test]
    fn a_locked_joint_holds_its_value() -> Result<(), urdf_rs::UrdfError> {
        let mut robot = urdf_rs::read_from_string(URDF)?;
        lock_joints(&mut robot, &[("spin".into(), 0.5)]);
        let spin = &robot.joints[1];
        assert_eq!(spin.joint_type, JointType::Fixed);
        let r = isometry(&spin.origin).rotation;
        assert!((r.angle() - 0.5).abs() < 1e-12);
        Ok(())
    }
}
