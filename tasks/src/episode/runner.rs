//! The episode runner: the world, the controller (which steps the world and then records each
//! tick), the head camera and the pose source of one episode, and the phases both tasks share.

use clearbench_perception::{Detection, Observation};
use clearbench_robot::fetch::{
    FINGER_FACE_INSET_M, FINGER_JOINTS, GRIPPER_LINK, HEAD_CAMERA_FRAME, HEAD_TILT_JOINT,
    IDLE_IN_TABLE_TASKS, READY, SHOULDER_PAN_JOINT, TABLE_VIEW_HEAD_TILT_RAD, TUCK,
    WRIST_FLEX_JOINT,
};
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, Limit, PostureTask, VelocityLimit, reach,
};
use clearbench_robot::motion::{CartesianMove, GripperCommand, MoveLimits, hold};
use clearbench_robot::planning::{
    GraspCheck, GraspParams, GraspPlan, ObjectEstimate, check_grasp, plan_side_grasp,
};
use clearbench_robot::{RobotModel, UrdfDocument};
use clearbench_sim::objects::Category;
use clearbench_sim::render::{CameraSpec, DepthProfile, Frame, RenderScene, Renderer};
use clearbench_sim::{ObjectPlacement, RobotSimplification, SimWorld, WorldSpec};
use nalgebra::{DVector, Isometry3, Point3, Vector3};
use std::sync::Mutex;
use std::time::Instant;

use super::perceive::{LookTruth, SensorWeights, category_of, detect, observation_of};
use super::seeds::EpisodeSeeds;
use super::{EpisodeOutcome, EpisodeProfile, EpisodeRun, ExternalEstimator, PoseError, PoseSource};
use crate::record::{EventLevel, LoggedBox, Recorder};
use crate::{ArmController, GripHold, TaskError};

/// How long the arm takes from tucked to ready, s: into the ready shape beside the robot,
/// then turned to the front, each half of it; and the wrist lowered last.
const RAISE_ARM_SECS: f64 = 2.5;

/// How long the wrist takes from its swept angle down to the ready pose's, s (the turn of
/// 1 rad under the Fetch wrist's 2.3 rad/s).
const LOWER_WRIST_SECS: f64 = 1.0;

/// The wrist's flex while the arm turns from the side to the front, rad: the gripper tipped
/// up, about 1.2 m high and 0.66 m out, the wrist joint 0.96 m high and 0.50 m out, in front
/// of the objects. At the ready pose's −1.0 the gripper sweeps level 24 cm above the table
/// through the objects' region and knocked over the 22 cm wine glass (`wine_cup_35`, every
/// one of its pours, oracle or TransNet).
const SWEEP_WRIST_FLEX_RAD: f64 = -2.0;

/// How long a lifted object is held before the pick is judged, s.
const HOLD_CHECK_SECS: f64 = 1.0;

/// Free space the grasp approach keeps from other objects, m: half the Fetch gripper's width
/// (its palm is 13 cm wide) and 1 cm.
const GRIPPER_CLEARANCE_M: f64 = 0.075;

/// Where the fingers close along a category's height, from the bottom: wine glasses high on
/// the bowl, above their centre of mass; the others at the centre.
///
/// A wine glass's bowl is widest at 62–75 % of its height across the library's shapes. Held
/// below that, on the underside that curves in towards the stem, the squeeze pushes the
/// glass up through the fingers: at 0.65 the glasses with long stems slid 1–2 cm up the
/// fingers during the carry and set-down, leaned on a finger when let go and were dragged
/// by the retreat (novel split, oracle: 54 of 60 placed, every failure such a glass).
/// At 0.72 the fingers sit at or just above the widest point, where the wall is steep
/// enough to hold: 60 of 60.
fn grasp_height_fraction(category: Category) -> f64 {
    match category {
        Category::WineCup => 0.72,
        Category::Bowl | Category::WaterCup => 0.5,
    }
}

/// The joint-space moves that raise the arm from `from` (where it looked, tucked) to `ready`,
/// each with its duration, s: into the ready shape while still turned to the side (beside
/// the robot, clear of the table) with the gripper tipped up; turned to the front so; then
/// the wrist lowered into the ready pose, the gripper swinging down from above the objects.
pub(crate) fn raise_path(
    model: &RobotModel,
    ready: &DVector<f64>,
    from: &DVector<f64>,
) -> Result<Vec<(DVector<f64>, f64)>, clearbench_robot::RobotError> {
    let pan = model.dof_of(SHOULDER_PAN_JOINT)?;
    let wrist = model.dof_of(WRIST_FLEX_JOINT)?;
    let mut front = ready.clone();
    front[wrist] = SWEEP_WRIST_FLEX_RAD;
    let mut beside = front.clone();
    beside[pan] = from[pan];
    Ok(vec![
        (beside, RAISE_ARM_SECS / 2.0),
        (front, RAISE_ARM_SECS / 2.0),
        (ready.clone(), LOWER_WRIST_SECS),
    ])
}

/// Moves the arm through `path`, each configuration reached in its time, s.
fn follow_joint_path(
    controller: &mut ArmController,
    world: &mut SimWorld,
    path: Vec<(DVector<f64>, f64)>,
) -> Result<(), TaskError> {
    for (target, secs) in path {
        controller.move_joints(world, &target, secs)?;
    }
    Ok(())
}

/// What one look of the head camera gave: the detections, and the renderer's truth of the
/// same image (for pointing at the target and scoring only).
pub(crate) struct Look {
    /// What the pose source found.
    pub detections: Vec<Detection>,
    /// The renderer's truth of the look.
    pub truth: LookTruth,
}

/// What a shot of the head camera takes from the world.
struct Shot {
    /// The look's number.
    k: u64,
    world_from_camera: Isometry3<f64>,
    /// Simulated time, s.
    time_secs: f64,
}

/// The head camera and the pose source behind it: all of a look that reads neither the world
/// nor the controller, so that a look can run beside the arm's motion.
struct HeadCamera<'a> {
    source: &'a PoseSource,
    external: Option<&'a dyn ExternalEstimator>,
    /// The depth sensor.
    sensor: DepthProfile,
    /// The weights of the camera sources.
    weights: SensorWeights,
    /// `true_camera_from_believed`: the episode's calibration error.
    calibration: Isometry3<f64>,
    /// The render scene of the last look, moved to the world's state at the next one.
    scene: Option<RenderScene>,
    /// The renderer, with the workspaces of its frames.
    renderer: CameraRenderer<'a>,
}

impl HeadCamera<'_> {
    /// Renders `shot`'s frame with `camera` and the sensor (the look's sensor noise drawn from
    /// its own stream of `seeds`), and the observation the robot gets of it.
    fn shoot(
        &mut self,
        seeds: &EpisodeSeeds,
        shot: &Shot,
        camera: &CameraSpec,
    ) -> Result<(Frame, Observation), TaskError> {
        let scene = self
            .scene
            .as_ref()
            .ok_or_else(|| TaskError::Output("the look's scene is missing".into()))?;
        let frame = self.renderer.with(|renderer| {
            renderer.render(
                scene,
                camera,
                &shot.world_from_camera,
                self.sensor,
                seeds.sensor(shot.k),
            )
        })?;
        let observation = observation_of(
            &frame,
            shot.world_from_camera * self.calibration,
            shot.time_secs,
        );
        Ok((frame, observation))
    }

    /// The pose source's detections in `observation` of `frame`, with the frame's truth.
    fn perceive(
        &self,
        seeds: &EpisodeSeeds,
        shot: &Shot,
        frame: &Frame,
        observation: &Observation,
    ) -> Result<Look, TaskError> {
        let truth = LookTruth::of_frame(frame);
        let detections = detect(
            self.source,
            self.external,
            &self.weights,
            observation,
            &truth,
            seeds,
            shot.k,
        )?;
        Ok(Look { detections, truth })
    }
}

/// What the world was when the head camera looked: where an episode that ends at its look
/// ends, and the truth its detections are scored against.
pub(crate) struct AtLook {
    /// Simulated time, s.
    pub time_secs: f64,
    /// Every object's true pose.
    poses: Vec<(String, Isometry3<f64>)>,
}

impl AtLook {
    fn of(world: &SimWorld) -> Result<Self, TaskError> {
        let poses = world
            .objects()
            .keys()
            .map(|name| Ok((name.clone(), world.body_pose(name)?)))
            .collect::<Result<_, TaskError>>()?;
        Ok(Self {
            time_secs: world.time_secs(),
            poses,
        })
    }
}

/// A look taken while the arm rose ([`Runner::look_raising_arm`]).
pub(crate) struct RaisedLook {
    pub look: Look,
    pub at_look: AtLook,
    /// How the raise went: an episode that goes on past its look fails with its error.
    pub raised: Result<(), TaskError>,
}

impl Look {
    /// The detection the task means by the simulated object `name`, and the others (the
    /// obstacles, false positives included), as the planner's estimates. Fails with the
    /// episode's failure when no detection overlaps the object enough.
    pub fn split(&self, name: &str) -> Result<(Detection, Vec<ObjectEstimate>), String> {
        let Some(k) = self.truth.point_at(name, &self.detections) else {
            return Err(format!(
                "perception: no detection is {name} ({} found)",
                self.detections.len()
            ));
        };
        let others = self
            .detections
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .map(|(j, d)| estimate_of(d, j))
            .collect();
        Ok((self.detections[k].clone(), others))
    }
}

/// A detection as the planner takes it, called `detection J`.
pub(crate) fn estimate_of(detection: &Detection, j: usize) -> ObjectEstimate {
    ObjectEstimate {
        name: format!("detection {j}"),
        world_from_object: detection.world_from_object,
        size_m: detection.size_m,
    }
}

/// Why a pick failed.
pub(crate) struct PickFailure {
    /// What happened.
    pub failure: String,
    /// The object's tilt then, degrees.
    pub tilt_deg: f64,
}

/// The robot, world, controller, camera and pose source of one episode.
pub(crate) struct Runner<'a> {
    pub model: RobotModel,
    pub ready: DVector<f64>,
    pub world: SimWorld,
    pub controller: ArmController,
    pub table_z: f64,
    start: Isometry3<f64>,
    pub seeds: EpisodeSeeds,
    camera: HeadCamera<'a>,
    looks: u64,
    /// When the runner was built, and the wall time its looks took, ms (for the profile).
    started: Instant,
    looks_ms: f64,
    /// Of `looks_ms`, rendering the frames.
    look_frames_ms: f64,
}

/// The renderer of an episode's head camera: its own, or one its worker lends it.
enum CameraRenderer<'a> {
    Own(Box<Renderer>),
    Shared(&'a Mutex<Renderer>),
}

impl CameraRenderer<'_> {
    fn with<T>(&mut self, f: impl FnOnce(&mut Renderer) -> T) -> T {
        match self {
            Self::Own(renderer) => f(renderer),
            // A worker's renderer serves one episode at a time; a panicked episode leaves
            // nothing half-written that the next frame reads (every buffer is refitted).
            Self::Shared(shared) => f(&mut shared
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())),
        }
    }
}

impl<'a> Runner<'a> {
    /// The Fetch with its arm tucked and its head looking at the table with `objects`.
    pub fn new(
        doc: &UrdfDocument,
        objects: Vec<ObjectPlacement>,
        seeds: EpisodeSeeds,
        run: &EpisodeRun<'a>,
        title: &str,
    ) -> Result<Self, TaskError> {
        let model: RobotModel = doc.model()?;
        // The head looks down at the table, where the camera sees the objects. The robot
        // looks with its arm tucked, out of the camera's view, and then raises it to the
        // ready pose the IK works from.
        let head = [(HEAD_TILT_JOINT, TABLE_VIEW_HEAD_TILT_RAD)];
        let ready = model.configuration_from_named(READY.into_iter().chain(head))?;
        let look = model.configuration_from_named(TUCK.into_iter().chain(head))?;
        // The wheels, head and bellows stay put: locking them and merging the links on fixed
        // joints makes a physics step about twice as fast.
        let simplification = RobotSimplification {
            locked_joints: IDLE_IN_TABLE_TASKS
                .iter()
                .filter(|name| model.dof_of(name).is_ok())
                .map(|name| (*name).to_owned())
                .collect(),
            merge_fixed_links: true,
            // The fingers hang from the gripper on impulse joints: their contacts with what
            // they hold are solved between rigid bodies, outside the arm's factorised mass
            // matrix (a wine-glass episode's physics step 28 % cheaper).
            impulse_joints: FINGER_JOINTS
                .iter()
                .map(|name| (*name).to_owned())
                .collect(),
        };
        let spec = WorldSpec {
            robot: Some((doc.clone(), look.clone())),
            objects,
            simplification,
            ..Default::default()
        };
        let started = Instant::now();
        let mut world = SimWorld::new(spec, seeds.scene())?;
        if run.log.profile {
            world.start_profiling();
        }
        let table_z = world.spec().table.as_ref().map_or(0.0, |t| t.top_z());
        let mut controller = ArmController::new(model.clone(), ready.clone())?;
        controller.set_budget(run.budget_secs);
        let start = controller.commanded_gripper_pose();
        controller.set_command(look);
        controller.set_recorder(Recorder::open(run.log, title, &mut world, &model)?);
        let calibration = run.calibration_error.draw(&mut seeds.calibration());
        Ok(Self {
            model,
            ready,
            world,
            controller,
            table_z,
            start,
            seeds,
            camera: HeadCamera {
                source: run.pose_source,
                external: run.external,
                sensor: run.sensor,
                weights: SensorWeights::new(
                    run.sensor,
                    run.stage1_weights,
                    run.segmentation_weights,
                    run.pose_weights,
                ),
                calibration,
                scene: None,
                renderer: match run.renderer {
                    Some(shared) => CameraRenderer::Shared(shared),
                    None => CameraRenderer::Own(Box::default()),
                },
            },
            looks: 0,
            started,
            looks_ms: 0.0,
            look_frames_ms: 0.0,
        })
    }

    /// Logs a task event, if the episode is logged.
    pub fn event(&mut self, level: EventLevel, text: &str) {
        if let Some(r) = self.controller.recorder() {
            r.event(&self.world, level, text);
        }
    }

    /// One look of the head camera: the `l515` frame is rendered once, handed to the pose
    /// source as an observation (the camera pose as the robot believes it) and logged as is,
    /// with the detections' boxes.
    pub fn look(&mut self) -> Result<Look, TaskError> {
        let started = Instant::now();
        let look = self.look_now();
        self.looks_ms += started.elapsed().as_secs_f64() * 1e3;
        look
    }

    /// The look, and the arm raised to the ready pose ([`Runner::raise_arm`]) while the pose
    /// source works: the raise does not depend on what the robot sees, so a robot would move
    /// while it perceives. The frame and the pose source run on this thread (its networks'
    /// caches are this thread's) and the raise's physics on another, so the look's wall time
    /// hides behind the raise's; an external estimator is called from this thread too. The
    /// look and the raise are those of [`Runner::look`] then [`Runner::raise_arm`], bit for
    /// bit; an episode that ends at the look, its target not detected, ends as of
    /// [`RaisedLook::at_look`] and ignores `raised`. A logged or profiled episode does the
    /// two one after the other, so that its log stays in time order and its profile splits.
    pub fn look_raising_arm(&mut self) -> Result<RaisedLook, TaskError> {
        let at_look = AtLook::of(&self.world)?;
        if self.controller.recorder().is_some() || self.world.profile().is_some() {
            let look = self.look()?;
            let raised = self.raise_arm();
            return Ok(RaisedLook {
                look,
                at_look,
                raised,
            });
        }
        let shot = self.prepare_shot()?;
        let path = raise_path(&self.model, &self.ready, self.controller.commanded())?;
        let (world, controller) = (&mut self.world, &mut self.controller);
        let (camera, seeds) = (&mut self.camera, &self.seeds);
        let (look, raised) = std::thread::scope(|scope| {
            let raising = scope.spawn(move || follow_joint_path(controller, world, path));
            let look = camera.shoot(seeds, &shot, &CameraSpec::default()).and_then(
                |(frame, observation)| camera.perceive(seeds, &shot, &frame, &observation),
            );
            let raised = raising
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (look, raised)
        });
        Ok(RaisedLook {
            look: look?,
            at_look,
            raised,
        })
    }

    fn look_now(&mut self) -> Result<Look, TaskError> {
        let started = Instant::now();
        let shot = self.prepare_shot()?;
        let (frame, observation) = self
            .camera
            .shoot(&self.seeds, &shot, &CameraSpec::default())?;
        self.look_frames_ms += started.elapsed().as_secs_f64() * 1e3;
        let look = self
            .camera
            .perceive(&self.seeds, &shot, &frame, &observation)?;
        if let Some(r) = self.controller.recorder() {
            r.look(&frame, shot.time_secs);
            let boxes: Vec<LoggedBox> = look
                .detections
                .iter()
                .enumerate()
                .map(|(j, d)| LoggedBox {
                    name: format!("detection {j}"),
                    category: category_of(d),
                    world_from_box: d.world_from_object,
                    size_m: d.size_m,
                })
                .collect();
            r.boxes(&self.world, &boxes);
        }
        Ok(look)
    }

    /// Looks taken so far.
    pub fn looks(&self) -> u64 {
        self.looks
    }

    /// Renders the head camera's frame with `camera` and the episode's sensor (the look's
    /// sensor noise drawn from its own stream) and the observation the robot gets of it.
    pub fn observe(&mut self, camera: &CameraSpec) -> Result<(Frame, Observation), TaskError> {
        let shot = self.prepare_shot()?;
        self.camera.shoot(&self.seeds, &shot, camera)
    }

    /// The next look's number, where the camera is and the render scene moved to the world:
    /// everything of a shot that reads the world.
    fn prepare_shot(&mut self) -> Result<Shot, TaskError> {
        let k = self.looks;
        self.looks += 1;
        let world_from_camera = self.world.link_pose(HEAD_CAMERA_FRAME)?;
        self.gather_scene()?;
        Ok(Shot {
            k,
            world_from_camera,
            time_secs: self.world.time_secs(),
        })
    }

    /// The render scene moved to the world's state (gathered at the episode's first look).
    fn gather_scene(&mut self) -> Result<(), TaskError> {
        let scene = match self.camera.scene.take() {
            Some(mut scene) => {
                scene.update_from_world(&mut self.world)?;
                scene
            }
            None => RenderScene::from_world(&mut self.world, self.seeds.scene())?,
        };
        self.camera.scene = Some(scene);
        Ok(())
    }

    /// How far `detection` is from the truth of the simulated object `name` at a look
    /// (scoring only).
    pub fn pose_error_at(
        &self,
        at_look: &AtLook,
        name: &str,
        detection: &Detection,
    ) -> Result<PoseError, TaskError> {
        let truth = at_look
            .poses
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, pose)| *pose)
            .ok_or_else(|| TaskError::Output(format!("no object {name} at the look")))?;
        let size = self.world.objects()[name].size();
        Ok(PoseError {
            translation_m: (detection.world_from_object.translation.vector
                - truth.translation.vector)
                .norm(),
            rotation_deg: (detection.world_from_object.rotation * Vector3::z())
                .angle(&(truth.rotation * Vector3::z()))
                .to_degrees(),
            scale_rel: detection
                .size_m
                .iter()
                .zip(size)
                .map(|(e, t)| (e / t - 1.0).abs())
                .fold(0.0, f64::max),
        })
    }

    /// Logs how the episode ended and completes its log files: `result` unless the log fails.
    pub fn conclude(
        &mut self,
        result: Result<EpisodeOutcome, TaskError>,
    ) -> Result<EpisodeOutcome, TaskError> {
        let result = result.map(|outcome| EpisodeOutcome {
            profile: self.world.profile().map(|physics| EpisodeProfile {
                wall_ms: self.started.elapsed().as_secs_f64() * 1e3,
                looks_ms: self.looks_ms,
                look_frames_ms: self.look_frames_ms,
                physics: physics.clone(),
            }),
            ..outcome
        });
        let Some(mut recorder) = self.controller.take_recorder() else {
            return result;
        };
        recorder.sample(&mut self.world);
        let (level, text) = match &result {
            Ok(o) => match &o.failure {
                None => (EventLevel::Info, "outcome: success".to_owned()),
                Some(f) => (EventLevel::Warning, format!("outcome: failed, {f}")),
            },
            Err(e) => (EventLevel::Error, format!("outcome: stopped, {e}")),
        };
        recorder.event(&self.world, level, &text);
        let finished = recorder.finish();
        let value = result?;
        finished.map(|()| value)
    }

    /// Keeps the robot still for `secs` while the world settles.
    pub fn settle(&mut self, secs: f64) -> Result<(), TaskError> {
        let q = self.controller.commanded().clone();
        self.controller.move_joints(&mut self.world, &q, secs)?;
        Ok(())
    }

    /// Raises the arm from where it looked to the ready pose, in joint space (see
    /// [`raise_path`]).
    pub fn raise_arm(&mut self) -> Result<(), TaskError> {
        self.event(EventLevel::Info, "phase: raise arm");
        let path = raise_path(&self.model, &self.ready, self.controller.commanded())?;
        follow_joint_path(&mut self.controller, &mut self.world, path)
    }

    /// A side grasp of `target` of the estimated `category` that the arm reaches (checked by
    /// running the IK kinematically from the ready pose), avoiding `obstacles`.
    pub fn plan_grasp(
        &self,
        target: &ObjectEstimate,
        category: Category,
        obstacles: &[ObjectEstimate],
    ) -> Result<GraspPlan, clearbench_robot::RobotError> {
        let model = &self.model;
        let controlled = Controlled::fetch_arm(model)?;
        let posture = PostureTask::new(model, self.ready.clone(), 1e-5)?;
        let configuration = ConfigurationLimit::new(0.95)?;
        let velocity = VelocityLimit::from_model(model, &controlled);
        let ik_limits: [&dyn Limit; 2] = [&configuration, &velocity];
        let mut reachable = |pose: &Isometry3<f64>| {
            let Ok(mut task) = FrameTask::new(model, GRIPPER_LINK, 1.0, 1.0) else {
                return false;
            };
            task.set_target(*pose).is_ok()
                && reach(
                    model,
                    &self.ready,
                    &controlled,
                    &task,
                    &posture,
                    &ik_limits,
                    0.01,
                    600,
                    (1e-3, 0.01),
                )
                .is_some()
        };
        let params = GraspParams {
            support_z_m: Some(self.table_z),
            height_fraction: grasp_height_fraction(category),
            clearance_m: GRIPPER_CLEARANCE_M,
            ..GraspParams::default()
        };
        plan_side_grasp(
            target,
            obstacles,
            &Point3::origin(),
            &params,
            &mut reachable,
        )
    }

    /// Approaches open, closes on the object, lifts and holds. The pick succeeds (judged on
    /// the simulated object `instance`'s truth) when it is ≥ 5 cm above the table and still
    /// in the gripper after [`HOLD_CHECK_SECS`].
    pub fn pick(
        &mut self,
        instance: &str,
        grasp: &GraspPlan,
    ) -> Result<Option<PickFailure>, TaskError> {
        self.event(EventLevel::Info, "phase: approach");
        let (world, controller) = (&mut self.world, &mut self.controller);
        let limits = MoveLimits::default();
        controller.grip(world, &GripperCommand::open(0.05, 60.0))?;
        // Come in from above the pre-grasp pose so that the arm never sweeps through the object.
        let above = nalgebra::Translation3::new(0.0, 0.0, 0.25) * grasp.pre_grasp;
        controller.follow(world, &CartesianMove::new(self.start, above, &limits)?, 0.2)?;
        controller.follow(
            world,
            &CartesianMove::new(above, grasp.pre_grasp, &limits)?,
            0.3,
        )?;
        // The last 10 cm slowly, so that a light cup is not shoved.
        let slow = MoveLimits {
            max_speed_m_s: 0.04,
            ..MoveLimits::default()
        };
        controller.follow(
            world,
            &CartesianMove::new(grasp.pre_grasp, grasp.grasp, &slow)?,
            0.3,
        )?;
        self.event(EventLevel::Info, "phase: close gripper");
        let (world, controller) = (&mut self.world, &mut self.controller);
        controller.grip(world, &GripperCommand::close(60.0)?)?;
        controller.follow(world, &hold(grasp.grasp, 0.8)?, 0.0)?;
        controller.hold_grip(GripHold::default());
        self.event(EventLevel::Info, "phase: lift");
        let (world, controller) = (&mut self.world, &mut self.controller);
        controller.follow(
            world,
            &CartesianMove::new(grasp.grasp, grasp.lift, &limits)?,
            0.0,
        )?;
        controller.follow(world, &hold(grasp.lift, HOLD_CHECK_SECS)?, 0.0)?;
        // The success check: the simulator's truth.
        let (lifted, bottom_m, held) = lift_check(world, instance, self.table_z)?;
        if bottom_m >= 0.05 && held {
            return Ok(None);
        }
        Ok(Some(PickFailure {
            failure: format!(
                "pick: object bottom {:.1} cm above the table, {} the gripper",
                bottom_m * 100.0,
                if held { "in" } else { "not in" }
            ),
            tilt_deg: tilt_deg(&lifted),
        }))
    }
}

impl Runner<'_> {
    /// The robot's check of the object in its hand by the fingers' measured positions (see
    /// [`check_grasp`]): the same for every pose source. Logged either way.
    pub fn check_grasp(
        &mut self,
        grasp: &GraspPlan,
        estimate: &ObjectEstimate,
    ) -> Result<Result<GraspCheck, clearbench_robot::RobotError>, TaskError> {
        let reading = self.controller.finger_reading(&self.world)?;
        let check = check_grasp(grasp, estimate, reading, FINGER_FACE_INSET_M);
        match &check {
            Ok(c) => self.event(
                EventLevel::Info,
                &format!(
                    "grasp check: {:.1} cm between the fingers (estimated {:.1} cm wide), held {:+.1} mm off the gripper's centre",
                    c.width_m * 100.0,
                    estimate.size_m[0].max(estimate.size_m[1]) * 100.0,
                    c.offset_m * 1000.0
                ),
            ),
            Err(e) => self.event(EventLevel::Warning, &e.to_string()),
        }
        Ok(check)
    }
}

/// The pick's check (truth): the simulated object `instance`'s pose, its bottom's height
/// above the table, m, and whether it is in the gripper: the gripper within 5 cm of the
/// object's axis between its bottom and its top (the fingers close anywhere along it, a
/// wine glass high on its bowl). A pick succeeds at ≥ 5 cm, held.
pub(crate) fn lift_check(
    world: &mut SimWorld,
    instance: &str,
    table_z: f64,
) -> Result<(Isometry3<f64>, f64, bool), TaskError> {
    let lifted = world.body_pose(instance)?;
    let half_height = world.objects()[instance].size()[2] / 2.0;
    let bottom = lifted.translation.z - half_height;
    let gripper = world.link_pose(GRIPPER_LINK)?;
    // The gripper in the object's frame, to the nearest point of its axis segment.
    let local = lifted.inverse_transform_point(&Point3::from(gripper.translation.vector));
    let along = local.z.clamp(-half_height, half_height);
    let held = (local.coords - Vector3::new(0.0, 0.0, along)).norm() < 0.05;
    Ok((lifted, bottom - table_z, held))
}

/// Tilt of an object's symmetry axis from vertical, degrees.
pub(crate) fn tilt_deg(pose: &Isometry3<f64>) -> f64 {
    (pose.rotation * Vector3::z())
        .angle(&Vector3::z())
        .to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use clearbench_robot::PackagePath;
    use clearbench_robot::{KinematicsData, forward_kinematics};

    /// The lowest point of the arm (its links' origins and the midpoints between each and its
    /// parent) over the objects' part of the table along the straight joint-space move from
    /// `a` to `b`, m above the table top.
    fn lowest_over_objects(
        model: &RobotModel,
        a: &DVector<f64>,
        b: &DVector<f64>,
    ) -> Result<f64, TaskError> {
        let table_z = clearbench_sim::TableSpec::default().top_z();
        let shoulder = model.link_id("shoulder_pan_link")?;
        let arm: Vec<usize> = model.subtree_links(shoulder).to_vec();
        let parent_of = |link: usize| {
            model.links[link]
                .parent_joint
                .map(|j| model.joints[j].parent)
        };
        let mut data = KinematicsData::new(model);
        let mut lowest = f64::INFINITY;
        for k in 0..=60 {
            let q = a + (b - a) * (k as f64 / 60.0);
            forward_kinematics(model, &Isometry3::identity(), &q, &mut data);
            for &link in &arm {
                let here = data.world_from_link[link].translation.vector;
                let mut points = vec![here];
                if let Some(parent) = parent_of(link) {
                    points.push((here + data.world_from_link[parent].translation.vector) / 2.0);
                }
                for p in points {
                    if (0.6..=1.1).contains(&p.x) && p.y.abs() <= 0.45 {
                        lowest = lowest.min(p.z - table_z);
                    }
                }
            }
        }
        Ok(lowest)
    }

    /// How far the arm's body reaches below its links' origins, m.
    const BODY_M: f64 = 0.05;

    #[test]
    fn the_arm_turns_to_the_front_above_the_tallest_object() -> Result<(), TaskError> {
        let doc = UrdfDocument::load(&crate::default_fetch_urdf(), &PackagePath::with_env([]))?;
        let model = doc.model()?;
        let head = [(HEAD_TILT_JOINT, TABLE_VIEW_HEAD_TILT_RAD)];
        let ready = model.configuration_from_named(READY.into_iter().chain(head))?;
        let look = model.configuration_from_named(TUCK.into_iter().chain(head))?;
        let path = raise_path(&model, &ready, &look)?;
        assert_eq!(path.last().map(|(q, _)| q), Some(&ready));
        // The library's tallest object stands 22 cm: the moves that turn the arm clear it
        // with room for the arm's body about its links' origins (the gripper is 13 cm wide
        // and 6 cm high about its axis; 5 cm, and a margin).
        let tallest = clearbench_sim::objects::all_instances()
            .iter()
            .map(|spec| clearbench_sim::objects::ObjectModel::new(spec).size()[2])
            .fold(0.0, f64::max);
        let mut from = look.clone();
        for (to, _) in &path[..2] {
            let lowest = lowest_over_objects(&model, &from, to)?;
            assert!(
                lowest > tallest + BODY_M,
                "{lowest:.3} m over {tallest:.3} m"
            );
            from = to.clone();
        }
        // Turned with the wrist of the ready pose, as it was, the arm's body passes at the
        // tallest object's height: what knocked it over.
        let pan = model.dof_of(SHOULDER_PAN_JOINT)?;
        let mut beside = ready.clone();
        beside[pan] = look[pan];
        let level = lowest_over_objects(&model, &beside, &ready)?;
        assert!(level < tallest + BODY_M, "{level:.3} m over {tallest:.3} m");
        Ok(())
    }
}
