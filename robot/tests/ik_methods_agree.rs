//! The active-set method for bounds and clarabel's interior-point method solve the same IK
//! QPs to the same cost, the exact method never above clarabel's: along 40 seeded reaches from random configurations (some
//! starting against a joint limit), every tick is solved by both from the same state.

use std::path::PathBuf;

use clearbench_robot::fetch::READY;
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, IkSolver, Limit, PostureTask, QpMethod, Task,
    VelocityLimit, integrate,
};
use clearbench_robot::{KinematicsData, PackagePath, UrdfDocument, forward_kinematics};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT_SECS: f64 = 0.01;

#[test]
fn both_methods_reach_the_same_cost() -> Result<(), Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let model = UrdfDocument::load(&urdf, &PackagePath::default())?.model()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let ready = model.configuration_from_named(READY)?;
    let gripper = model.link_id("gripper_link")?;
    let velocity = VelocityLimit::from_model(&model, &controlled);
    let configuration = ConfigurationLimit::new(0.95)?;
    let posture = PostureTask::new(&model, ready.clone(), 1e-5)?;
    let mut active_set = IkSolver::new();
    let mut clarabel = IkSolver::new().with_method(QpMethod::Clarabel);
    let mut data = KinematicsData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut ticks, mut worst, mut at_bound) = (0, 0.0f64, 0);
    let (mut worst_cost, mut clarabel_excess) = (f64::NEG_INFINITY, 0.0f64);
    for reach in 0..40 {
        let mut q = ready.clone();
        for (k, &dof) in controlled.dofs().iter().enumerate() {
            let joint = model.movable_joint(dof);
            let (lo, hi) = (joint.lower.max(-3.0), joint.upper.min(3.0));
            q[dof] = rng.random_range(lo..=hi);
            // Every fourth reach starts with one joint on its limit.
            if reach % 4 == 0 && k == reach % controlled.len() {
                q[dof] = hi;
            }
        }
        forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
        let offset = Translation3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
        );
        let turn = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
        );
        let mut frame = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?.with_lm_damping(1.0)?;
        frame.set_target(Isometry3::from_parts(offset, turn) * data.world_from_link[gripper])?;
        for _ in 0..60 {
            forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
            let tasks: [&dyn Task; 2] = [&frame, &posture];
            let limits: [&dyn Limit; 2] = [&configuration, &velocity];
            let a = active_set.solve(&model, &data, &q, &controlled, &tasks, &limits, DT_SECS)?;
            let b = clarabel.solve(&model, &data, &q, &controlled, &tasks, &limits, DT_SECS)?;
            let difference = ((&a - &b) * DT_SECS).amax();
            worst = worst.max(difference);
            // The cost of each displacement: the active set's must not be above clarabel's.
            let cost = |v: &nalgebra::DVector<f64>| {
                let dq = v * DT_SECS;
                tasks
                    .iter()
                    .map(|t| {
                        let o = t.qp_objective(&model, &data, &q, &controlled);
                        0.5 * dq.dot(&(&o.hessian * &dq)) + o.linear.dot(&dq)
                    })
                    .sum::<f64>()
            };
            let (fa, fb) = (cost(&a), cost(&b));
            worst_cost = worst_cost.max((fa - fb) / (1.0 + fb.abs()));
            clarabel_excess = clarabel_excess.max(fb - fa);
            at_bound += (0..controlled.len())
                .filter(|&k| {
                    let joint = model.movable_joint(controlled.dofs()[k]);
                    (a[k].abs() - joint.velocity).abs() < 1e-9
                })
                .count();
            ticks += 1;
            integrate(&mut q, &controlled, &a, DT_SECS);
        }
    }
    println!(
        "{ticks} ticks, {at_bound} joint velocities at their limit; largest displacement \
         difference {worst:.2e} rad, active set's cost above clarabel's by at most \
         {worst_cost:.2e} (relative), clarabel's above the active set's by at most \
         {clarabel_excess:.2e}"
    );
    // The exact method is never worse than the interior-point one, and clarabel stops within
    // its gap tolerance (1e-6 absolute) of the exact optimum. The displacements themselves
    // may differ by more (up to ~1e-2 rad here): along the posture task's 1e-5 weight the
    // cost is nearly flat, and clarabel's tolerance lets it stop anywhere on that flat.
    assert!(
        worst_cost <= 1e-12,
        "the active set's cost is above clarabel's: {worst_cost:.2e}"
    );
    assert!(
        clarabel_excess <= 2e-6,
        "clarabel stops {clarabel_excess:.2e} above the optimum"
    );
    assert!(
        at_bound > 100,
        "too few ticks meet a velocity limit ({at_bound}) to compare the bounds' handling"
    );
    Ok(())
}
