//! Step-wise environments of the benchmark's tasks, for learned policies and for other
//! people's controllers (the Python package's Gymnasium environments wrap these).
//!
//! An [`Env`] builds the scene of one benchmark episode exactly as `clearbench bench` does
//! (the same list, seed and instance for `(seed, episode)`), lets it settle as the episode
//! does, raises the arm to the ready pose, and then hands control over: each
//! [`Env::step`] applies one action for `1 / control_hz` seconds of simulated time.
//!
//! - observations ([`ObsMode`]): proprioception always; the object's and the goal's truth in
//!   `state` mode (privileged, as in ManiSkill's state mode); the head camera's `l515`
//!   colour and raw depth with its intrinsics and believed pose in `rgbd`; a seeded sample
//!   of the world-frame points of the raw depth in `pointcloud`;
//! - actions ([`ControlMode`]): a gripper pose delta through the QP IK, or joint position
//!   targets; the last value opens (< 0) or closes (≥ 0) the gripper;
//! - success: the benchmark's checks of the task ([`EnvTask`]), judged on the truth.
//!
//! Bad actions (wrong length, NaN) are an error; the episode goes on untouched.

mod observe;

use std::path::PathBuf;

use clearbench_robot::fetch::{ARM_JOINTS, FINGER_JOINTS, GRIPPER_LINK};
use clearbench_robot::motion::GripperCommand;
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::objects::{Category, ObjectModel, Split};
use clearbench_sim::render::CameraSpec;
use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::bench::{BenchOptions, BenchTask, PLACE_TARGET_XY, Planned, plan_episodes};
use crate::episode::{
    EpisodeRun, EpisodeSeeds, PoseSource, Runner, fill_cup, in_bowl, lift_check, pick_place_scene,
    place_check, pour_scene,
};
use crate::{CONTROL_RATE_HZ, CalibrationError, GripHold, POUR_SUCCESS_FRACTION, TaskError};

pub use observe::{EnvObservation, PointCloudObs, RgbdObs, TaskState};

/// The tasks an [`Env`] offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnvTask {
    /// The benchmark's pick and place: the object upright within 3 cm of the target, released.
    PickPlace,
    /// The benchmark's pouring: ≥ 70 % of the water in the bowl.
    Pour,
    /// A quick check: the pick-and-place scene, success once the object is lifted ≥ 5 cm and
    /// held (the benchmark's pick check).
    Lift,
}

impl EnvTask {
    /// Parses `pick-place`, `pour` or `lift`.
    pub fn parse(name: &str) -> Result<Self, TaskError> {
        match name {
            "pick-place" => Ok(Self::PickPlace),
            "pour" => Ok(Self::Pour),
            "lift" => Ok(Self::Lift),
            _ => Err(TaskError::Usage(format!(
                "task {name:?}: expected pick-place, pour or lift"
            ))),
        }
    }

    /// The benchmark list whose scenes this task uses.
    fn bench_task(self) -> BenchTask {
        match self {
            Self::Pour => BenchTask::Pour,
            Self::PickPlace | Self::Lift => BenchTask::PickPlace,
        }
    }
}

/// What an observation holds besides proprioception.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsMode {
    /// The object's and goal's true poses (privileged).
    State,
    /// The head camera's colour, raw depth, intrinsics and believed pose.
    Rgbd,
    /// Points of the raw depth in the world frame, with their colours.
    PointCloud,
}

impl ObsMode {
    /// Parses `state`, `rgbd` or `pointcloud`.
    pub fn parse(name: &str) -> Result<Self, TaskError> {
        match name {
            "state" => Ok(Self::State),
            "rgbd" => Ok(Self::Rgbd),
            "pointcloud" => Ok(Self::PointCloud),
            _ => Err(TaskError::Usage(format!(
                "obs_mode {name:?}: expected state, rgbd or pointcloud"
            ))),
        }
    }
}

/// How an action drives the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlMode {
    /// `[dx, dy, dz, droll, dpitch, dyaw, gripper]` in [-1, 1]: the gripper's target moves by
    /// up to [`EnvOptions::max_step_m`] and [`EnvOptions::max_step_rad`] per step in the
    /// world frame, followed by the QP IK.
    EeDeltaPose,
    /// The 8 arm joints' position targets ([`ARM_JOINTS`], torso first; rad, m), then the
    /// gripper; followed at the joints' velocity limits.
    JointPos,
}

impl ControlMode {
    /// Parses `pd_ee_delta_pose` or `pd_joint_pos` (ManiSkill's names).
    pub fn parse(name: &str) -> Result<Self, TaskError> {
        match name {
            "pd_ee_delta_pose" => Ok(Self::EeDeltaPose),
            "pd_joint_pos" => Ok(Self::JointPos),
            _ => Err(TaskError::Usage(format!(
                "control_mode {name:?}: expected pd_ee_delta_pose or pd_joint_pos"
            ))),
        }
    }

    /// The action's length.
    pub fn action_len(self) -> usize {
        match self {
            Self::EeDeltaPose => 7,
            Self::JointPos => ARM_JOINTS.len() + 1,
        }
    }
}

/// Options of an [`Env`].
#[derive(Clone, Debug)]
pub struct EnvOptions {
    /// The task.
    pub task: EnvTask,
    /// What observations hold (default `State`).
    pub obs_mode: ObsMode,
    /// How actions drive the robot (default `EeDeltaPose`).
    pub control_mode: ControlMode,
    /// The robot's URDF (default clearbench's Fetch).
    pub urdf: PathBuf,
    /// Split the instances come from (default test), as `bench --split`.
    pub split: Split,
    /// Categories of the episode list (default water_cup, wine_cup), as `bench --objects`.
    pub categories: Vec<Category>,
    /// Episodes per category in the list (default 20), as `bench --episodes`.
    pub episodes: usize,
    /// Steps per simulated second (default 20 Hz; a divisor of the 120 Hz control rate).
    pub control_hz: f64,
    /// Steps after which an episode is truncated (default 400: 20 s at 20 Hz).
    pub max_steps: usize,
    /// Scale of the 640×480 camera image in `rgbd` and `pointcloud` modes (default 1).
    pub image_scale: f64,
    /// Points in a `pointcloud` observation (default 4096).
    pub points: usize,
    /// Largest gripper translation per step, m (default 2 cm).
    pub max_step_m: f64,
    /// Largest gripper rotation per step, rad (default 0.1).
    pub max_step_rad: f64,
    /// The head camera's calibration error, as in the benchmark (default 3 mm, 0.3°).
    pub calibration_error: CalibrationError,
}

impl EnvOptions {
    /// The defaults of `task`.
    pub fn new(task: EnvTask) -> Self {
        Self {
            task,
            obs_mode: ObsMode::State,
            control_mode: ControlMode::EeDeltaPose,
            urdf: crate::default_fetch_urdf(),
            split: Split::Test,
            categories: vec![Category::WaterCup, Category::WineCup],
            episodes: 20,
            control_hz: 20.0,
            max_steps: 400,
            image_scale: 1.0,
            points: 4096,
            max_step_m: 0.02,
            max_step_rad: 0.1,
            calibration_error: CalibrationError::default(),
        }
    }

    /// Control ticks per step; fails unless `control_hz` divides the control rate.
    fn ticks_per_step(&self) -> Result<usize, TaskError> {
        let ticks = CONTROL_RATE_HZ / self.control_hz;
        if !(self.control_hz.is_finite() && self.control_hz > 0.0)
            || (ticks - ticks.round()).abs() > 1e-9
            || ticks.round() < 1.0
        {
            return Err(TaskError::Usage(format!(
                "control_hz {}: expected a divisor of {CONTROL_RATE_HZ} Hz (e.g. 10, 20, 30, 60)",
                self.control_hz
            )));
        }
        Ok(ticks.round() as usize)
    }

    /// The camera of the image observations.
    fn camera(&self) -> Result<CameraSpec, TaskError> {
        let s = self.image_scale;
        if !(s.is_finite() && s > 0.0 && s <= 1.0) {
            return Err(TaskError::Usage(format!(
                "image_scale {s}: expected a number in (0, 1]"
            )));
        }
        let full = CameraSpec::default();
        let width_px = (f64::from(full.width_px) * s).round().max(8.0) as u32;
        let height_px = (f64::from(full.height_px) * s).round().max(8.0) as u32;
        let (sx, sy) = (
            f64::from(width_px) / f64::from(full.width_px),
            f64::from(height_px) / f64::from(full.height_px),
        );
        Ok(CameraSpec {
            width_px,
            height_px,
            fx: full.fx * sx,
            fy: full.fy * sy,
            cx: (full.cx + 0.5) * sx - 0.5,
            cy: (full.cy + 0.5) * sy - 0.5,
        })
    }

    /// Fails on options that cannot run.
    fn check(&self) -> Result<(), TaskError> {
        self.ticks_per_step()?;
        self.camera()?;
        if self.max_steps == 0 || self.episodes == 0 || self.categories.is_empty() {
            return Err(TaskError::Usage(
                "max_steps, episodes and categories must not be zero or empty".into(),
            ));
        }
        if self.obs_mode == ObsMode::PointCloud && self.points == 0 {
            return Err(TaskError::Usage(
                "points 0: sample at least one point".into(),
            ));
        }
        for (name, v) in [
            ("max_step_m", self.max_step_m),
            ("max_step_rad", self.max_step_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(TaskError::Usage(format!(
                    "{name} {v}: expected a number > 0"
                )));
            }
        }
        let c = self.calibration_error;
        CalibrationError::new(c.translation_m, c.rotation_deg)?;
        Ok(())
    }
}

/// What one [`Env::step`] gives back.
#[derive(Clone, Debug)]
pub struct StepResult {
    /// The observation after the step.
    pub observation: EnvObservation,
    /// The dense reward of the step.
    pub reward: f64,
    /// The task succeeded.
    pub terminated: bool,
    /// The episode ran out of steps.
    pub truncated: bool,
    /// The task's progress.
    pub info: StepInfo,
}

/// The task's progress after a step (truth, for rewards and success only).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// The task's success check holds now.
    pub success: bool,
    /// The object is in the gripper and off the table.
    pub grasped: bool,
    /// Distance between the gripper and the object, m.
    pub reach_m: f64,
    /// Pick-and-place: the object's distance from the place target, m; pour: the share of
    /// the water in the bowl; lift: the object's bottom above the table, m.
    pub progress: f64,
    /// Steps taken in this episode.
    pub steps: usize,
}

/// The scene of the running episode.
struct Episode {
    planned: Planned,
    runner: Runner<'static>,
    /// The water spheres of a pour and the bowl's model.
    water: Vec<String>,
    bowl_model: Option<ObjectModel>,
    ee_target: Isometry3<f64>,
    /// Where the object should go (the bowl's start for a pour).
    goal: [f64; 3],
    steps: usize,
    closed: bool,
}

/// The benchmark's tasks step by step (see the module docs).
pub struct Env {
    options: EnvOptions,
    doc: UrdfDocument,
    camera: CameraSpec,
    ticks_per_step: usize,
    list_seed: u64,
    next_episode: usize,
    episode: Option<Episode>,
}

static ENV_SOURCE: PoseSource = PoseSource::Oracle;

impl Env {
    /// An environment of `options`; fails on bad options or a URDF that does not load.
    pub fn new(options: EnvOptions) -> Result<Self, TaskError> {
        options.check()?;
        let doc = UrdfDocument::load(&options.urdf, &PackagePath::with_env([]))?;
        Ok(Self {
            camera: options.camera()?,
            ticks_per_step: options.ticks_per_step()?,
            options,
            doc,
            list_seed: 0,
            next_episode: 0,
            episode: None,
        })
    }

    /// The options.
    pub fn options(&self) -> &EnvOptions {
        &self.options
    }

    /// The camera of the image observations.
    pub fn camera(&self) -> &CameraSpec {
        &self.camera
    }

    /// Position limits `(lower, upper)` of the [`ARM_JOINTS`], rad or m (infinite for
    /// continuous joints).
    pub fn arm_limits(&self) -> Result<Vec<(f64, f64)>, TaskError> {
        let model = self.doc.model()?;
        ARM_JOINTS
            .iter()
            .map(|name| {
                let joint = model.movable_joint(model.dof_of(name)?);
                Ok((joint.lower, joint.upper))
            })
            .collect()
    }

    /// The episodes of the list.
    pub fn list_len(&self) -> usize {
        self.options.episodes * self.options.categories.len()
    }

    /// Starts an episode: with `seed`, episode `episode` (default 0) of the benchmark list of
    /// that seed; without, the next episode of the current list (wrapping round). Returns the
    /// first observation and the episode's `(index, seed, instance)`.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        episode: Option<usize>,
    ) -> Result<(EnvObservation, (usize, u64, String)), TaskError> {
        if let Some(seed) = seed {
            self.list_seed = seed;
            self.next_episode = 0;
        }
        if let Some(k) = episode {
            if k >= self.list_len() {
                return Err(TaskError::Usage(format!(
                    "episode {k}: the list holds episodes 0 to {}",
                    self.list_len() - 1
                )));
            }
            self.next_episode = k;
        }
        let index = self.next_episode % self.list_len();
        self.next_episode = index + 1;
        let bench = BenchOptions {
            seed: self.list_seed,
            episodes: self.options.episodes,
            categories: self.options.categories.clone(),
            split: self.options.split,
            ..BenchOptions::new(self.options.task.bench_task())
        };
        let planned = plan_episodes(&bench)?.swap_remove(index);
        self.episode = None;
        let episode = self.start(planned)?;
        let id = (
            episode.planned.index,
            episode.planned.seed,
            episode.planned.instance.clone(),
        );
        self.episode = Some(episode);
        Ok((self.observe()?, id))
    }

    /// Builds the episode's world as the benchmark does, settles it, and raises the arm.
    fn start(&self, planned: Planned) -> Result<Episode, TaskError> {
        let seeds = EpisodeSeeds::new(planned.seed);
        let run = EpisodeRun {
            calibration_error: self.options.calibration_error,
            budget_secs: f64::INFINITY,
            ..EpisodeRun::new(&ENV_SOURCE)
        };
        let (placements, bowl_model) = match &planned.bowl {
            Some(bowl) => {
                let (p, m) = pour_scene(&planned.instance, bowl, &seeds)?;
                (p, Some(m))
            }
            None => (
                pick_place_scene(
                    &planned.instance,
                    &planned.distractors,
                    &seeds,
                    PLACE_TARGET_XY,
                )?,
                None,
            ),
        };
        let mut runner = Runner::new(&self.doc, placements, seeds, &run, "env")?;
        let water = match &planned.bowl {
            Some(_) => fill_cup(&mut runner, &planned.instance)?,
            None => {
                runner.settle(0.3)?;
                Vec::new()
            }
        };
        runner.raise_arm()?;
        let ee_target = runner.controller.commanded_gripper_pose();
        let object = runner
            .world
            .body_pose(&planned.instance)?
            .translation
            .vector;
        let height = runner.world.objects()[&planned.instance].size()[2];
        let goal = match (self.options.task, &planned.bowl) {
            (_, Some(bowl)) => runner.world.body_pose(bowl)?.translation.vector.into(),
            (EnvTask::Lift, None) => [object.x, object.y, runner.table_z + 0.05 + height / 2.0],
            _ => [PLACE_TARGET_XY[0], PLACE_TARGET_XY[1], runner.table_z],
        };
        Ok(Episode {
            goal,
            planned,
            runner,
            water,
            bowl_model,
            ee_target,
            steps: 0,
            closed: false,
        })
    }

    fn episode(&mut self) -> Result<&mut Episode, TaskError> {
        self.episode
            .as_mut()
            .ok_or_else(|| TaskError::Usage("step before reset: call reset first".into()))
    }

    /// Applies `action` for one step (see [`ControlMode`]); fails, changing nothing, on an
    /// action of the wrong length or with a value that is not finite.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult, TaskError> {
        let mode = self.options.control_mode;
        if action.len() != mode.action_len() {
            return Err(TaskError::Usage(format!(
                "action of {} values: {mode:?} takes {}",
                action.len(),
                mode.action_len()
            )));
        }
        if let Some(k) = action.iter().position(|a| !a.is_finite()) {
            return Err(TaskError::Usage(format!(
                "action[{k}] is {}: expected finite values",
                action[k]
            )));
        }
        let (max_m, max_rad, ticks, max_steps) = (
            self.options.max_step_m,
            self.options.max_step_rad,
            self.ticks_per_step,
            self.options.max_steps,
        );
        let episode = self.episode()?;
        if episode.steps >= max_steps {
            return Err(TaskError::Usage(
                "step after the episode was truncated: call reset".into(),
            ));
        }
        let Episode {
            runner,
            ee_target,
            closed,
            ..
        } = episode;
        let grip = action[action.len() - 1];
        let close = grip >= 0.0;
        if close != *closed {
            if close {
                runner
                    .controller
                    .grip(&mut runner.world, &GripperCommand::close(60.0)?)?;
                runner.controller.hold_grip(GripHold::default());
            } else {
                runner
                    .controller
                    .grip(&mut runner.world, &GripperCommand::open(0.05, 60.0))?;
            }
            *closed = close;
        }
        match mode {
            ControlMode::EeDeltaPose => {
                let a = |k: usize| action[k].clamp(-1.0, 1.0);
                let dp = Vector3::new(a(0), a(1), a(2)) * max_m;
                let dr = UnitQuaternion::from_euler_angles(
                    a(3) * max_rad,
                    a(4) * max_rad,
                    a(5) * max_rad,
                );
                *ee_target = Isometry3::from_parts(
                    Translation3::from(ee_target.translation.vector + dp),
                    dr * ee_target.rotation,
                );
                for _ in 0..ticks {
                    runner
                        .controller
                        .advance(&mut runner.world, Some(&*ee_target))?;
                }
            }
            ControlMode::JointPos => {
                let model = &runner.model;
                let dofs = ARM_JOINTS
                    .iter()
                    .map(|name| model.dof_of(name))
                    .collect::<Result<Vec<_>, _>>()?;
                let dt = 1.0 / CONTROL_RATE_HZ;
                for _ in 0..ticks {
                    let mut q: DVector<f64> = runner.controller.commanded().clone();
                    for (&dof, &target) in dofs.iter().zip(action) {
                        let joint = model.movable_joint(dof);
                        let target = target.clamp(joint.lower, joint.upper);
                        let step = joint.velocity * dt;
                        q[dof] += (target - q[dof]).clamp(-step, step);
                    }
                    runner.controller.set_arm_command(&q);
                    runner.controller.advance(&mut runner.world, None)?;
                }
                *ee_target = runner.controller.commanded_gripper_pose();
            }
        }
        episode.steps += 1;
        let info = self.progress()?;
        let reward = self.reward(&info);
        let truncated = !info.success && info.steps >= self.options.max_steps;
        Ok(StepResult {
            observation: self.observe()?,
            reward,
            terminated: info.success,
            truncated,
            info,
        })
    }

    /// The task's progress now, judged on the truth.
    pub fn progress(&mut self) -> Result<StepInfo, TaskError> {
        let task = self.options.task;
        let episode = self.episode()?;
        let runner = &mut episode.runner;
        let instance = episode.planned.instance.as_str();
        let table_z = runner.table_z;
        let (object, bottom_m, held) = lift_check(&mut runner.world, instance, table_z)?;
        let gripper = runner.world.link_pose(GRIPPER_LINK)?;
        let reach_m = (gripper.translation.vector - object.translation.vector).norm();
        let grasped = held && bottom_m > 0.01;
        let (success, progress) = match task {
            EnvTask::Lift => (bottom_m >= 0.05 && held, bottom_m),
            EnvTask::PickPlace => {
                let placed = place_check(&runner.world, instance, PLACE_TARGET_XY, table_z)?;
                // Released: the fingers are off the object.
                (placed.success && reach_m > 0.06, placed.error_m)
            }
            EnvTask::Pour => {
                let (Some(bowl), Some(model)) = (&episode.planned.bowl, &episode.bowl_model) else {
                    return Err(TaskError::Usage("a pour episode without a bowl".into()));
                };
                let fraction = in_bowl(runner, bowl, model, &episode.water)?;
                (fraction >= POUR_SUCCESS_FRACTION, fraction)
            }
        };
        Ok(StepInfo {
            success,
            grasped,
            reach_m,
            progress,
            steps: episode.steps,
        })
    }

    /// The dense reward of `info`, in [0, 5]: reaching (1), grasping (1), the task's progress
    /// (2), and 5 on success (ManiSkill's staged shape).
    fn reward(&self, info: &StepInfo) -> f64 {
        if info.success {
            return 5.0;
        }
        let reach = 1.0 - (5.0 * info.reach_m).tanh();
        let grasp = if info.grasped { 1.0 } else { 0.0 };
        let progress = match self.options.task {
            EnvTask::Lift => (info.progress / 0.05).clamp(0.0, 1.0),
            EnvTask::PickPlace => 1.0 - (5.0 * info.progress).tanh(),
            EnvTask::Pour => info.progress / POUR_SUCCESS_FRACTION,
        };
        reach + grasp + 2.0 * grasp * progress.min(1.0)
    }

    /// The observation now.
    fn observe(&mut self) -> Result<EnvObservation, TaskError> {
        let (mode, camera, points) = (self.options.obs_mode, self.camera, self.options.points);
        let episode = self.episode()?;
        observe::observe(episode, mode, &camera, points)
    }
}

/// The joints and link of the proprioception.
const PROPRIO_JOINTS: [&str; 10] = [
    ARM_JOINTS[0],
    ARM_JOINTS[1],
    ARM_JOINTS[2],
    ARM_JOINTS[3],
    ARM_JOINTS[4],
    ARM_JOINTS[5],
    ARM_JOINTS[6],
    ARM_JOINTS[7],
    FINGER_JOINTS[0],
    FINGER_JOINTS[1],
];

#[cfg(test)]
mod tests;
