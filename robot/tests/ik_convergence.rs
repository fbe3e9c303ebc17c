//! From the ready configuration, at least 98 % of 200 seeded random reachable targets in front
//! of the Fetch are reached to < 1 mm and < 0.5° within 300 ticks of 10 ms, and no tick ever
//! leaves the joint position or velocity limits.

use std::path::PathBuf;

use clearbench_robot::fetch::READY;
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, IkSolver, Limit, PostureTask, Task, VelocityLimit,
    integrate,
};
use clearbench_robot::{KinematicsData, PackagePath, UrdfDocument, forward_kinematics};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT_SECS: f64 = 0.01;
const TICKS: usize = 300;

#[test]
fn reaches_random_targets_within_limits() -> Result<(), Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let model = UrdfDocument::load(&urdf, &PackagePath::default())?.model()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let ready = model.configuration_from_named(READY)?;
    let gripper = model.link_id("gripper_link")?;
    let velocity = VelocityLimit::from_model(&model, &controlled);
    let configuration = ConfigurationLimit::new(0.95)?;
    let posture = PostureTask::new(&model, ready.clone(), 1e-5)?;
    let mut solver = IkSolver::new();
    let mut data = KinematicsData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(11);

    // Reachable targets: the gripper pose at random configurations near the ready pose,
    // kept when the gripper is in front of the robot above the table.
    let mut targets = Vec::new();
    while targets.len() < 200 {
        let mut q = ready.clone();
        for &dof in controlled.dofs() {
            let joint = model.movable_joint(dof);
            let spread = if joint.kind == clearbench_robot::JointKind::Prismatic {
                0.2
            } else {
                0.6
            };
            let (lo, hi) = (
                (q[dof] - spread).max(joint.lower),
                (q[dof] + spread).min(joint.upper),
            );
            q[dof] = rng.random_range(lo..=hi);
        }
        forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
        let pose = data.world_from_link[gripper];
        if pose.translation.x > 0.45 && pose.translation.z > 0.6 {
            targets.push(pose);
        }
    }

    let mut reached = 0;
    let mut worst_violation = 0.0f64;
    for target in &targets {
        let mut frame = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?.with_lm_damping(1.0)?;
        frame.set_target(*target)?;
        let mut q = ready.clone();
        let mut done = false;
        for _ in 0..TICKS {
            forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
            let (dp, dr) = frame.residual(&data);
            if dp < 1e-3 && dr < 0.5f64.to_radians() {
                done = true;
                break;
            }
            let tasks: [&dyn Task; 2] = [&frame, &posture];
            let limits: [&dyn Limit; 2] = [&configuration, &velocity];
            let v = solver.solve(&model, &data, &q, &controlled, &tasks, &limits, DT_SECS)?;
            for (k, &dof) in controlled.dofs().iter().enumerate() {
                let joint = model.movable_joint(dof);
                worst_violation = worst_violation.max(v[k].abs() - joint.velocity);
            }
            integrate(&mut q, &controlled, &v, DT_SECS);
            for &dof in controlled.dofs() {
                let joint = model.movable_joint(dof);
                worst_violation = worst_violation
                    .max(joint.lower - q[dof])
                    .max(q[dof] - joint.upper);
            }
        }
        if done {
            reached += 1;
        }
    }
    println!(
        "reached {reached} of {} targets; worst limit excess {worst_violation:.2e}",
        targets.len()
    );
    assert!(
        worst_violation <= 1e-9,
        "a limit was violated by {worst_violation}"
    );
    assert!(
        reached * 100 >= 98 * targets.len(),
        "reached only {reached} of {}",
        targets.len()
    );
    Ok(())
}
