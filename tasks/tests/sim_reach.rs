//! Commanded through the IK controller to a target 30 cm away, the simulated Fetch's gripper
//! (as Rapier moves it) ends within 5 mm of the target.

use std::path::PathBuf;

use clearbench_robot::fetch::READY;
use clearbench_robot::motion::{CartesianMove, MoveLimits};
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{SimWorld, WorldSpec};
use clearbench_tasks::ArmController;
use nalgebra::Translation3;

#[test]
fn simulated_gripper_reaches_a_target_thirty_centimetres_away()
-> Result<(), Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    let model = doc.model()?;
    let ready = model.configuration_from_named(READY)?;
    let spec = WorldSpec {
        robot: Some((doc, ready.clone())),
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 0)?;
    let mut controller = ArmController::new(model, ready)?;
    let start = controller.commanded_gripper_pose();
    // Back, sideways and up, scaled to exactly 30 cm.
    let offset = Translation3::new(-0.1, -0.2, 0.2);
    let offset = Translation3::from(offset.vector * (0.3 / offset.vector.norm()));
    let target = offset * start;
    let distance = (target.translation.vector - start.translation.vector).norm();
    assert!((distance - 0.3).abs() < 1e-9);
    let motion = CartesianMove::new(start, target, &MoveLimits::default())?;
    controller.follow(&mut world, &motion, 1.0)?;
    let reached = world.link_pose("gripper_link")?;
    let error = (reached.translation.vector - target.translation.vector).norm();
    println!(
        "simulated gripper error after a 30 cm move: {:.2} mm",
        error * 1e3
    );
    assert!(error < 5e-3, "{:.2} mm", error * 1e3);
    Ok(())
}

#[test]
fn gripper_closes_only_with_enough_force() -> Result<(), Box<dyn std::error::Error>> {
    use clearbench_robot::motion::{GripperCommand, hold};
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    let model = doc.model()?;
    let finger = model.dof_of("r_gripper_finger_joint")?;
    let ready = model.configuration_from_named(READY)?;
    let finger_after = |force_n: f64| -> Result<f64, Box<dyn std::error::Error>> {
        let spec = WorldSpec {
            robot: Some((doc.clone(), ready.clone())),
            table: None,
            ..Default::default()
        };
        let mut world = SimWorld::new(spec, 0)?;
        let mut controller = ArmController::new(model.clone(), ready.clone())?;
        let pose = controller.commanded_gripper_pose();
        controller.grip(&mut world, &GripperCommand::open(0.05, 60.0))?;
        controller.follow(&mut world, &hold(pose, 1.5)?, 0.0)?;
        controller.grip(&mut world, &GripperCommand::close(force_n)?)?;
        controller.follow(&mut world, &hold(pose, 1.5)?, 0.0)?;
        Ok(world.joint_positions()?[finger])
    };
    let free = finger_after(20.0)?;
    let stalled = finger_after(0.0)?;
    println!("finger after closing: {free:.4} m with 20 N, {stalled:.4} m with 0 N");
    assert!(free < 0.002, "closed to {free}");
    assert!(
        stalled > 0.045,
        "a 0 N gripper must not close, finger at {stalled}"
    );
    Ok(())
}
