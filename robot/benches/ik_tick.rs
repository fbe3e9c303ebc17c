//! One IK tick for the Fetch arm (8 DOF, frame + posture task, configuration and velocity
//! limits): forward kinematics, QP assembly and the clarabel solve.

use std::path::PathBuf;

use clearbench_robot::fetch::READY;
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, IkSolver, Limit, PostureTask, QpMethod, Task,
    VelocityLimit,
};
use clearbench_robot::{KinematicsData, PackagePath, UrdfDocument, forward_kinematics};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3};

fn ik_tick(c: &mut Criterion) {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let setup = || -> Result<_, Box<dyn std::error::Error>> {
        let model = UrdfDocument::load(&urdf, &PackagePath::default())?.model()?;
        let controlled = Controlled::fetch_arm(&model)?;
        let q = model.configuration_from_named(READY)?;
        let mut data = KinematicsData::new(&model);
        forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
        let mut frame = FrameTask::new(&model, "gripper_link", 1.0, 1.0)?.with_lm_damping(1.0)?;
        let target = data.world_from_link[model.link_id("gripper_link")?]
            * Translation3::new(0.05, 0.1, -0.05);
        frame.set_target(target)?;
        let posture = PostureTask::new(&model, q.clone(), 1e-5)?;
        let velocity = VelocityLimit::from_model(&model, &controlled);
        Ok((model, controlled, q, data, frame, posture, velocity))
    };
    let (model, controlled, q, mut data, frame, posture, velocity) = match setup() {
        Ok(s) => s,
        Err(e) => panic!("cannot set up the benchmark: {e}"),
    };
    let configuration = match ConfigurationLimit::new(0.95) {
        Ok(l) => l,
        Err(e) => panic!("{e}"),
    };
    for (name, method) in [
        (
            "ik tick fetch arm (8 dof, frame+posture, 2 limits)",
            QpMethod::Auto,
        ),
        (
            "ik tick fetch arm, every QP to clarabel",
            QpMethod::Clarabel,
        ),
    ] {
        let mut solver = IkSolver::new().with_method(method);
        c.bench_function(name, |b| {
            b.iter(|| {
                forward_kinematics(&model, &Isometry3::identity(), &q, &mut data);
                let tasks: [&dyn Task; 2] = [&frame, &posture];
                let limits: [&dyn Limit; 2] = [&configuration, &velocity];
                solver.solve(&model, &data, &q, &controlled, &tasks, &limits, 0.01)
            })
        });
    }
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, ik_tick);
}
use group::benches;
criterion_main!(benches);
