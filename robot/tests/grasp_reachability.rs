//! Grasp planning with an IK reachability check: a cup on the table in front of the Fetch gets
//! a side grasp the IK can reach; a cup 2 m away gets a clear "out of reach" error.

use std::path::PathBuf;

use clearbench_robot::fetch::READY;
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, Limit, PostureTask, VelocityLimit, reach,
};
use clearbench_robot::planning::{GraspParams, ObjectEstimate, plan_side_grasp};
use clearbench_robot::{PackagePath, RobotError, UrdfDocument};
use nalgebra::{Isometry3, Point3};

#[test]
fn reachable_grasps_are_found_and_unreachable_ones_reported()
-> Result<(), Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let model = UrdfDocument::load(&urdf, &PackagePath::default())?.model()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let ready = model.configuration_from_named(READY)?;
    let posture = PostureTask::new(&model, ready.clone(), 1e-5)?;
    let configuration = ConfigurationLimit::new(0.95)?;
    let velocity = VelocityLimit::from_model(&model, &controlled);
    let limits: [&dyn Limit; 2] = [&configuration, &velocity];
    let mut reachable = |pose: &Isometry3<f64>| {
        let Ok(task) =
            FrameTask::new(&model, "gripper_link", 1.0, 1.0).and_then(|t| t.with_lm_damping(1.0))
        else {
            return false;
        };
        let mut task = task;
        if task.set_target(*pose).is_err() {
            return false;
        }
        reach(
            &model,
            &ready,
            &controlled,
            &task,
            &posture,
            &limits,
            0.01,
            600,
            (1e-3, 0.5f64.to_radians()),
        )
        .is_some()
    };
    let cup = |x: f64| ObjectEstimate {
        name: "water_cup_09".into(),
        world_from_object: Isometry3::translation(x, 0.1, 0.72 + 0.055),
        size_m: [0.07, 0.07, 0.11],
    };
    let base = Point3::origin();
    let plan = plan_side_grasp(
        &cup(0.7),
        &[],
        &base,
        &GraspParams::default(),
        &mut reachable,
    )?;
    assert!(
        plan.approach.x > 0.9,
        "approaches from the robot: {}",
        plan.approach
    );
    let far = plan_side_grasp(
        &cup(2.0),
        &[],
        &base,
        &GraspParams::default(),
        &mut reachable,
    );
    match far {
        Err(RobotError::NoGrasp { reason, .. }) => {
            assert!(reason.contains("out of reach"), "{reason}")
        }
        other => panic!("expected NoGrasp, got {other:?}"),
    }
    Ok(())
}
