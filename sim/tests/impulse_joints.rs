//! Joints simulated outside the multibody (`RobotSimplification::impulse_joints`): the Fetch's
//! fingers on impulse joints read back the configuration they were placed at, follow their
//! commands, stay on their axes, and a joint that cannot be one is refused.

use std::path::PathBuf;

use clearbench_robot::fetch::{FINGER_JOINTS, FINGER_LINKS, IDLE_IN_TABLE_TASKS, READY};
use clearbench_robot::{KinematicsData, PackagePath, RobotModel, UrdfDocument, forward_kinematics};
use clearbench_sim::{RobotSimplification, SimError, SimWorld, TIMESTEP_SECS, WorldSpec};
use nalgebra::{DVector, Isometry3};

fn fetch() -> Result<(UrdfDocument, DVector<f64>), Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    // The arm where the tasks' IK starts from, the fingers apart by different amounts.
    let q0 = doc.model()?.configuration_from_named(
        READY
            .into_iter()
            .chain([(FINGER_JOINTS[0], 0.03), (FINGER_JOINTS[1], 0.02)]),
    )?;
    Ok((doc, q0))
}

fn world_with(impulse_joints: &[&str]) -> Result<SimWorld, Box<dyn std::error::Error>> {
    let (doc, q0) = fetch()?;
    let spec = WorldSpec {
        robot: Some((doc, q0)),
        table: None,
        simplification: RobotSimplification {
            locked_joints: IDLE_IN_TABLE_TASKS.map(String::from).to_vec(),
            merge_fixed_links: true,
            impulse_joints: impulse_joints.iter().map(|j| (*j).to_owned()).collect(),
        },
        ..Default::default()
    };
    Ok(SimWorld::new(spec, 0)?)
}

/// Largest distance between each finger link as simulated and where the kinematic model puts
/// it at the measured configuration, m.
fn off_axis_m(
    world: &mut SimWorld,
    model: &RobotModel,
    data: &mut KinematicsData,
) -> Result<f64, Box<dyn std::error::Error>> {
    forward_kinematics(
        model,
        &Isometry3::identity(),
        &world.joint_positions()?,
        data,
    );
    let mut worst = 0.0f64;
    for link in FINGER_LINKS {
        let modelled = data.world_from_link[model.link_id(link)?]
            .translation
            .vector;
        let simulated = world.link_pose(link)?.translation.vector;
        worst = worst.max((modelled - simulated).norm());
    }
    Ok(worst)
}

#[test]
fn impulse_fingers_read_back_follow_and_stay_on_their_axes()
-> Result<(), Box<dyn std::error::Error>> {
    let (doc, q0) = fetch()?;
    let model = doc.model()?;
    let fingers = FINGER_JOINTS
        .map(|j| model.dof_of(j))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let mut world = world_with(&FINGER_JOINTS)?;
    let mut data = KinematicsData::new(&model);

    // Placed where they were asked to be, at rest.
    let q = world.joint_positions()?;
    let v = world.joint_velocities()?;
    for &k in &fingers {
        assert!(
            (q[k] - q0[k]).abs() < 1e-5,
            "finger {k} reads {} after being placed at {}",
            q[k],
            q0[k]
        );
        assert!(
            v[k].abs() < 1e-6,
            "finger {k} moves at {} m/s at rest",
            v[k]
        );
    }
    assert!(off_axis_m(&mut world, &model, &mut data)? < 1e-5);

    // Commanded apart, each reaches its command within a millimetre in a second, on its axis.
    let mut command = q0.clone();
    command[fingers[0]] = 0.045;
    command[fingers[1]] = 0.01;
    world.set_joint_command(&command)?;
    let mut worst_off_axis = 0.0f64;
    for _ in 0..(1.0 / TIMESTEP_SECS).round() as usize {
        world.step();
        worst_off_axis = worst_off_axis.max(off_axis_m(&mut world, &model, &mut data)?);
    }
    let q = world.joint_positions()?;
    for &k in &fingers {
        assert!(
            (q[k] - command[k]).abs() < 1e-3,
            "finger {k} at {} after 1 s, commanded {}",
            q[k],
            command[k]
        );
    }
    println!(
        "fingers off their axes by at most {:.4} mm",
        worst_off_axis * 1e3
    );
    assert!(
        worst_off_axis < 5e-4,
        "a finger left its axis by {:.3} mm",
        worst_off_axis * 1e3
    );
    Ok(())
}

#[test]
fn a_joint_that_cannot_be_an_impulse_joint_is_refused() -> Result<(), Box<dyn std::error::Error>> {
    for (joints, expected) in [
        (vec!["no_such_joint"], "no joint `no_such_joint`"),
        // The fingers would hang from the wrist's free body as a second multibody.
        (vec!["wrist_roll_joint"], "hangs below an impulse joint"),
    ] {
        match world_with(&joints) {
            Err(error) => {
                let simplification = error
                    .downcast_ref::<SimError>()
                    .is_some_and(|e| matches!(e, SimError::Simplification(_)));
                assert!(simplification, "{joints:?}: {error}");
                assert!(error.to_string().contains(expected), "{joints:?}: {error}");
            }
            Ok(_) => panic!("{joints:?} was accepted as impulse joints"),
        }
    }
    Ok(())
}
