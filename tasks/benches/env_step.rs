//! One control step of the step-wise PickPlace environment in `state` mode, in Rust: the
//! baseline the Python package's step is measured against (`python/benches/step.py`), and
//! one step of each observation mode (`cargo bench -p clearbench-tasks --bench env_step`).
//!
//! The episode is benchmark episode 0 of seed 0; the action holds the gripper where it is.

use clearbench_tasks::gym::{ControlMode, Env, EnvOptions, EnvTask, ObsMode};
use criterion::{Criterion, criterion_group, criterion_main};

fn env(obs_mode: ObsMode) -> Env {
    let options = EnvOptions {
        obs_mode,
        control_mode: ControlMode::EeDeltaPose,
        max_steps: usize::MAX,
        ..EnvOptions::new(EnvTask::PickPlace)
    };
    let mut env = Env::new(options).unwrap_or_else(|e| panic!("env: {e}"));
    env.reset(Some(0), None)
        .unwrap_or_else(|e| panic!("reset: {e}"));
    env
}

fn env_step(c: &mut Criterion) {
    let still = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0];
    for (name, mode) in [
        ("state", ObsMode::State),
        ("rgbd", ObsMode::Rgbd),
        ("pointcloud", ObsMode::PointCloud),
    ] {
        let mut env = env(mode);
        c.bench_function(&format!("pick_place_step_{name}"), |b| {
            b.iter(|| env.step(&still).unwrap_or_else(|e| panic!("step: {e}")))
        });
    }
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group! {
        name = benches;
        config = Criterion::default().sample_size(30);
        targets = env_step
    }
}
use group::benches;
criterion_main!(benches);
