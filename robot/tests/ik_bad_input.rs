//! Bad IK input fails at construction with an error naming the culprit: unknown frames and
//! joints (listing the valid ones), NaN targets, gains outside [0, 1]; never a panic or NaN.

use std::path::PathBuf;

use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, DampingTask, FrameTask, IkSolver, Limit, PostureTask, Task,
};
use clearbench_robot::{
    KinematicsData, PackagePath, RobotError, RobotModel, UrdfDocument, forward_kinematics,
};
use nalgebra::{Isometry3, Translation3};

fn fetch() -> Result<RobotModel, Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    Ok(UrdfDocument::load(&urdf, &PackagePath::default())?.model()?)
}

#[test]
fn unknown_frame_lists_the_links() -> Result<(), Box<dyn std::error::Error>> {
    let model = fetch()?;
    let err = FrameTask::new(&model, "hand", 1.0, 1.0)
        .err()
        .ok_or("accepted `hand`")?;
    let message = err.to_string();
    assert!(
        message.contains("`hand`") && message.contains("gripper_link"),
        "{message}"
    );
    Ok(())
}

#[test]
fn unknown_joint_lists_the_joints() -> Result<(), Box<dyn std::error::Error>> {
    let model = fetch()?;
    let err = Controlled::new(&model, &["elbow"])
        .err()
        .ok_or("accepted `elbow`")?;
    let message = err.to_string();
    assert!(
        message.contains("`elbow`") && message.contains("elbow_flex_joint"),
        "{message}"
    );
    Ok(())
}

#[test]
fn nan_targets_and_bad_gains_are_rejected() -> Result<(), Box<dyn std::error::Error>> {
    let model = fetch()?;
    let mut task = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?;
    let nan = Isometry3::from_parts(Translation3::new(f64::NAN, 0.0, 0.0), Default::default());
    assert!(matches!(
        task.set_target(nan),
        Err(RobotError::NonFiniteInput { .. })
    ));
    for gain in [-0.1, 1.5, f64::NAN] {
        assert!(matches!(
            FrameTask::new(&model, "gripper_link", 1.0, 1.0)?.with_gain(gain),
            Err(RobotError::InvalidGain { .. })
        ));
        assert!(matches!(
            ConfigurationLimit::new(gain),
            Err(RobotError::InvalidGain { .. })
        ));
        assert!(matches!(
            PostureTask::new(&model, model.zero_configuration(), 1.0)?.with_gain(gain),
            Err(RobotError::InvalidGain { .. })
        ));
    }
    assert!(matches!(
        DampingTask::new(&model, -1.0),
        Err(RobotError::InvalidParameter { .. })
    ));
    assert!(matches!(
        FrameTask::new(&model, "gripper_link", f64::NAN, 1.0),
        Err(RobotError::InvalidParameter { .. })
    ));
    Ok(())
}

#[test]
fn a_nan_configuration_is_an_error_not_nan_velocities() -> Result<(), Box<dyn std::error::Error>> {
    let model = fetch()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let mut q = model.zero_configuration();
    let mut data = KinematicsData::new(&model);
    forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
    q[controlled.dofs()[2]] = f64::NAN;
    let task = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?;
    let limit = ConfigurationLimit::new(0.9)?;
    let tasks: [&dyn Task; 1] = [&task];
    let limits: [&dyn Limit; 1] = [&limit];
    let result = IkSolver::new().solve(&model, &data, &q, &controlled, &tasks, &limits, 0.01);
    assert!(
        matches!(result, Err(RobotError::NonFiniteInput { .. })),
        "{result:?}"
    );
    Ok(())
}

#[test]
fn inconsistent_limits_are_an_error() -> Result<(), Box<dyn std::error::Error>> {
    // Outside its limits the configuration limit asks for a move the velocity limit forbids.
    let model = fetch()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let mut q = model.zero_configuration();
    q[controlled.dofs()[2]] = 3.0; // shoulder_lift far above its 1.518 rad limit
    let mut data = KinematicsData::new(&model);
    forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
    let task = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?;
    let configuration = ConfigurationLimit::new(1.0)?;
    let velocity = clearbench_robot::ik::VelocityLimit::from_model(&model, &controlled);
    let tasks: [&dyn Task; 1] = [&task];
    let limits: [&dyn Limit; 2] = [&configuration, &velocity];
    let result = IkSolver::new().solve(&model, &data, &q, &controlled, &tasks, &limits, 0.01);
    assert!(
        matches!(result, Err(RobotError::IkFailed { .. })),
        "{result:?}"
    );
    Ok(())
}
