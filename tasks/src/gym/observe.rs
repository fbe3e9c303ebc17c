//! An [`Env`](super::Env)'s observations: proprioception, and the task's truth or the head
//! camera's image or points, by [`ObsMode`].

use clearbench_robot::fetch::GRIPPER_LINK;
use clearbench_sim::render::CameraSpec;
use nalgebra::{Isometry3, Point3};
use rand::Rng;

use super::{Episode, ObsMode, PROPRIO_JOINTS};
use crate::TaskError;

/// One observation of an [`Env`](super::Env).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvObservation {
    /// Measured positions of the 8 arm joints (torso first) and the 2 fingers, rad and m.
    pub qpos: [f64; 10],
    /// Their measured velocities, rad/s and m/s.
    pub qvel: [f64; 10],
    /// The gripper's measured pose in the world: position, m, then quaternion `[x, y, z, w]`.
    pub ee_pose: [f64; 7],
    /// The task's truth, in `state` mode.
    pub state: Option<TaskState>,
    /// The head camera's image, in `rgbd` mode.
    pub rgbd: Option<RgbdObs>,
    /// Points of the raw depth, in `pointcloud` mode.
    pub points: Option<PointCloudObs>,
}

/// The task's truth (privileged information, `state` mode only).
#[derive(Clone, Debug, PartialEq)]
pub struct TaskState {
    /// The target object's pose in the world: position, m, then quaternion `[x, y, z, w]`.
    pub object_pose: [f64; 7],
    /// Where the object should go, m: the place target on the table (pick-and-place), the
    /// bowl's centre (pour), 5 cm above its start (lift).
    pub goal: [f64; 3],
}

/// The head camera's image as the robot gets it.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdObs {
    /// Image width, px.
    pub width_px: u32,
    /// Image height, px.
    pub height_px: u32,
    /// Colour, row-major `[height, width, 3]`.
    pub rgb: Vec<u8>,
    /// The sensor's raw depth along the optical axis, m, row-major `[height, width]`; 0 where
    /// it returned none.
    pub depth_m: Vec<f32>,
    /// Pinhole intrinsics `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, px.
    pub k: [[f64; 3]; 3],
    /// The camera's pose as the robot believes it (calibration error included), row-major.
    pub world_from_camera: [[f64; 4]; 4],
}

/// Points of the raw depth in the world frame (as the robot believes its camera).
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloudObs {
    /// `[n, 3]` row-major, m; repeated draws when fewer pixels have depth, all zero when none.
    pub xyz: Vec<f32>,
    /// `[n, 3]` colours of the points.
    pub rgb: Vec<u8>,
}

/// A pose as position and quaternion `[x, y, z, w]`.
fn pose7(pose: &Isometry3<f64>) -> [f64; 7] {
    let (t, q) = (pose.translation.vector, pose.rotation.coords);
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
}

/// The observation of `episode` in `mode`.
pub(super) fn observe(
    episode: &mut Episode,
    mode: ObsMode,
    camera: &CameraSpec,
    points: usize,
) -> Result<EnvObservation, TaskError> {
    let runner = &mut episode.runner;
    let (q, v) = (
        runner.world.joint_positions()?,
        runner.world.joint_velocities()?,
    );
    let mut qpos = [0.0; 10];
    let mut qvel = [0.0; 10];
    for (k, name) in PROPRIO_JOINTS.iter().enumerate() {
        let dof = runner.model.dof_of(name)?;
        qpos[k] = q[dof];
        qvel[k] = v[dof];
    }
    let ee_pose = pose7(&runner.world.link_pose(GRIPPER_LINK)?);
    let mut observation = EnvObservation {
        qpos,
        qvel,
        ee_pose,
        state: None,
        rgbd: None,
        points: None,
    };
    match mode {
        ObsMode::State => {
            let instance = &episode.planned.instance;
            let object = runner.world.body_pose(instance)?;
            let goal = match &episode.planned.bowl {
                Some(bowl) => runner.world.body_pose(bowl)?.translation.vector.into(),
                None => episode.goal,
            };
            observation.state = Some(TaskState {
                object_pose: pose7(&object),
                goal,
            });
        }
        ObsMode::Rgbd | ObsMode::PointCloud => {
            let look = runner.looks();
            let (_, seen) = runner.observe(camera)?;
            let m = seen.world_from_camera.to_homogeneous();
            let world_from_camera = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
            if mode == ObsMode::Rgbd {
                observation.rgbd = Some(RgbdObs {
                    width_px: seen.width_px,
                    height_px: seen.height_px,
                    rgb: seen.rgb.iter().flatten().copied().collect(),
                    depth_m: seen.depth_m.clone(),
                    k: seen.k,
                    world_from_camera,
                });
            } else {
                let valid: Vec<usize> = (0..seen.depth_m.len())
                    .filter(|&i| seen.depth_m[i] > 0.0)
                    .collect();
                let mut rng = runner.seeds.points(look);
                let mut xyz = Vec::with_capacity(points * 3);
                let mut rgb = Vec::with_capacity(points * 3);
                let width = seen.width_px as usize;
                for _ in 0..points {
                    if valid.is_empty() {
                        xyz.extend([0.0; 3]);
                        rgb.extend([0; 3]);
                        continue;
                    }
                    let i = valid[rng.random_range(0..valid.len())];
                    let (u, v) = ((i % width) as f64, (i / width) as f64);
                    let p: Point3<f64> = seen.world_from_camera
                        * camera.unproject([u, v], f64::from(seen.depth_m[i]));
                    xyz.extend([p.x as f32, p.y as f32, p.z as f32]);
                    rgb.extend(seen.rgb[i]);
                }
                observation.points = Some(PointCloudObs { xyz, rgb });
            }
        }
    }
    Ok(observation)
}
