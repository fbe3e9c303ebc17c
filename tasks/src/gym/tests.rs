use super::*;

fn env(task: EnvTask, obs_mode: ObsMode, control_mode: ControlMode) -> Env {
    let options = EnvOptions {
        obs_mode,
        control_mode,
        image_scale: 0.25,
        points: 64,
        max_steps: 5,
        ..EnvOptions::new(task)
    };
    match Env::new(options) {
        Ok(env) => env,
        Err(e) => panic!("env: {e}"),
    }
}

#[test]
fn bad_options_are_refused() {
    for options in [
        EnvOptions {
            control_hz: 7.0,
            ..EnvOptions::new(EnvTask::Lift)
        },
        EnvOptions {
            image_scale: 0.0,
            ..EnvOptions::new(EnvTask::Lift)
        },
        EnvOptions {
            max_step_m: f64::NAN,
            ..EnvOptions::new(EnvTask::Lift)
        },
    ] {
        assert!(Env::new(options).is_err());
    }
    assert!(EnvTask::parse("juggle").is_err());
    assert!(ObsMode::parse("sonar").is_err());
    assert!(ControlMode::parse("torque").is_err());
}

#[test]
fn a_state_episode_is_the_bench_episode_and_refuses_bad_actions() -> Result<(), TaskError> {
    let mut env = env(EnvTask::Lift, ObsMode::State, ControlMode::EeDeltaPose);
    assert!(env.step(&[0.0; 7]).is_err(), "a step before reset");
    let (first, (index, seed, instance)) = env.reset(Some(3), None)?;
    assert_eq!(index, 0);
    assert_eq!(seed, crate::bench::episode_seed(3, 0));
    assert!(instance.starts_with("water_cup"), "{instance}");
    let state = first
        .state
        .clone()
        .ok_or(TaskError::Usage("no state".into()))?;
    // The object stands on the table, below the goal 5 cm up.
    assert!(state.goal[2] > state.object_pose[2] + 0.04);
    assert!(env.step(&[0.0; 6]).is_err());
    assert!(
        env.step(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, -1.0])
            .is_err()
    );
    let down = env.step(&[0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0])?;
    assert!(
        down.observation.ee_pose[2] < first.ee_pose[2] - 0.005,
        "{} then {}",
        first.ee_pose[2],
        down.observation.ee_pose[2]
    );
    assert!(down.reward > 0.0 && down.reward < 5.0);
    // The same seed gives the same episode.
    let (again, _) = env.reset(Some(3), None)?;
    assert_eq!(again, first);
    Ok(())
}

#[test]
fn image_modes_fill_their_buffers() -> Result<(), TaskError> {
    let mut rgbd = env(EnvTask::Lift, ObsMode::Rgbd, ControlMode::JointPos);
    let (obs, _) = rgbd.reset(Some(1), Some(1))?;
    let image = obs.rgbd.ok_or(TaskError::Usage("no image".into()))?;
    assert_eq!((image.width_px, image.height_px), (160, 120));
    assert_eq!(image.rgb.len(), 160 * 120 * 3);
    let seen = image.depth_m.iter().filter(|d| **d > 0.0).count();
    assert!(seen > 160 * 120 / 2, "{seen} pixels with depth");
    let mut cloud = env(EnvTask::Lift, ObsMode::PointCloud, ControlMode::JointPos);
    let (obs, _) = cloud.reset(Some(1), Some(1))?;
    let points = obs.points.ok_or(TaskError::Usage("no points".into()))?;
    assert_eq!(points.xyz.len(), 64 * 3);
    // The points lie about the table in front of the robot.
    assert!(points.xyz.chunks(3).all(|p| p[2] > -0.1 && p[2] < 2.0));
    Ok(())
}
