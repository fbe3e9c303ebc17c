//! The frame Jacobian and every task Jacobian match central finite differences to 1e-6 at 50
//! seeded random configurations of the Fetch.

use std::path::PathBuf;

use clearbench_robot::ik::{Controlled, FrameTask, PostureTask, Task};
use clearbench_robot::{
    KinematicsData, PackagePath, RobotModel, UrdfDocument, forward_kinematics, frame_jacobian,
};
use nalgebra::{DMatrix, DVector, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn fetch() -> Result<RobotModel, Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    Ok(UrdfDocument::load(&urdf, &PackagePath::default())?.model()?)
}

fn random_configuration(model: &RobotModel, rng: &mut ChaCha8Rng) -> DVector<f64> {
    DVector::from_iterator(
        model.n_dof(),
        model.movable_joints().map(|j| {
            let (lo, hi) = (j.lower.max(-3.0), j.upper.min(3.0));
            rng.random_range(lo..=hi)
        }),
    )
}

fn fk(model: &RobotModel, q: &DVector<f64>) -> KinematicsData {
    let mut data = KinematicsData::new(model);
    forward_kinematics(model, &Isometry3::identity(), q, &mut data);
    data
}

const H: f64 = 1e-6;

#[test]
fn frame_jacobian_matches_finite_differences() -> Result<(), Box<dyn std::error::Error>> {
    let model = fetch()?;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let link = model.link_id("gripper_link")?;
    let point = Point3::new(0.02, -0.01, 0.03);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let q = random_configuration(&model, &mut rng);
        let data = fk(&model, &q);
        let j = frame_jacobian(&model, &data, link, &point);
        for dof in 0..model.n_dof() {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[dof] += H;
            qm[dof] -= H;
            let (tp, tm) = (
                fk(&model, &qp).world_from_link[link],
                fk(&model, &qm).world_from_link[link],
            );
            let linear = ((tp * point) - (tm * point)) / (2.0 * H);
            // Angular velocity from the rotation change: log(R+ R-ᵀ) / 2h.
            let angular = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * H);
            let column = j.column(dof);
            let err = (Vector3::new(column[0], column[1], column[2]) - linear)
                .norm()
                .max((Vector3::new(column[3], column[4], column[5]) - angular).norm());
            worst = worst.max(err);
        }
    }
    println!("frame Jacobian: worst column error {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
    Ok(())
}

fn numeric_task_jacobian(
    model: &RobotModel,
    task: &dyn Task,
    q: &DVector<f64>,
    controlled: &Controlled,
) -> DMatrix<f64> {
    let e0 = task.error(model, &fk(model, q), q);
    let mut j = DMatrix::zeros(e0.len(), controlled.len());
    for (k, &dof) in controlled.dofs().iter().enumerate() {
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[dof] += H;
        qm[dof] -= H;
        let ep = task.error(model, &fk(model, &qp), &qp);
        let em = task.error(model, &fk(model, &qm), &qm);
        j.set_column(k, &((ep - em) / (2.0 * H)));
    }
    j
}

#[test]
fn task_jacobians_match_finite_differences() -> Result<(), Box<dyn std::error::Error>> {
    let model = fetch()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..50 {
        let q = random_configuration(&model, &mut rng);
        let data = fk(&model, &q);
        let mut frame = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?;
        // A target a few centimetres and up to ~1 rad away from the current pose.
        let current = data.world_from_link[model.link_id("gripper_link")?];
        let offset = Isometry3::from_parts(
            Translation3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                0.05,
            ),
            UnitQuaternion::from_euler_angles(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
            ),
        );
        frame.set_target(current * offset)?;
        let posture = PostureTask::new(&model, model.zero_configuration(), 1.0)?;
        for (task, slot) in [(&frame as &dyn Task, 0), (&posture as &dyn Task, 1)] {
            let analytic = task.jacobian(&model, &data, &q, &controlled);
            let numeric = numeric_task_jacobian(&model, task, &q, &controlled);
            let err = (analytic - numeric).abs().max();
            if slot == 0 {
                worst.0 = worst.0.max(err);
            } else {
                worst.1 = worst.1.max(err);
            }
        }
    }
    println!("frame task: {:.2e}, posture task: {:.2e}", worst.0, worst.1);
    assert!(worst.0 < 1e-6 && worst.1 < 1e-6, "{worst:?}");
    Ok(())
}

#[test]
fn damping_task_costs_c_times_the_displacement_squared() -> Result<(), Box<dyn std::error::Error>> {
    use clearbench_robot::ik::DampingTask;
    let model = fetch()?;
    let controlled = Controlled::fetch_arm(&model)?;
    let q = model.zero_configuration();
    let data = fk(&model, &q);
    let objective = DampingTask::new(&model, 0.3)?.qp_objective(&model, &data, &q, &controlled);
    let expected = DMatrix::<f64>::identity(controlled.len(), controlled.len()) * 0.3;
    assert!((objective.hessian - expected).abs().max() < 1e-15);
    assert!(objective.linear.abs().max() == 0.0);
    Ok(())
}
