//! The benchmark's episodes: pick-and-place, and pouring from a cup filled with water spheres
//! into a bowl. Both perceive, plan a side grasp from the estimate, pick, and then either put
//! the object down upright at a target or tilt it over the bowl.

use clearbench_robot::fetch::{GRIPPER_LINK, IDLE_IN_TABLE_TASKS, READY, TUCK};
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, Limit, PostureTask, VelocityLimit, reach,
};
use clearbench_robot::motion::{CartesianMove, GripperCommand, MoveLimits, hold};
use clearbench_robot::planning::{
    GraspParams, GraspPlan, ObjectEstimate, plan_place, plan_pour, plan_side_grasp,
};
use clearbench_robot::{RobotModel, UrdfDocument};
use clearbench_sim::objects::{Category, ObjectModel, find_object};
use clearbench_sim::{ObjectPlacement, RobotSimplification, SimWorld, WorldSpec};
use nalgebra::{DVector, Isometry3, Point3, Vector3};

use crate::record::{EpisodeLog, EventLevel, LoggedBox, Recorder};
use crate::{ArmController, GripHold, Masks, TaskError};

/// Where the fingers close along a category's height, from the bottom: wine glasses on the
/// bowl, above their centre of mass; the others at the centre.
fn grasp_height_fraction(category: Category) -> f64 {
    match category {
        Category::WineCup => WINE_GRASP_FRACTION,
        Category::Bowl | Category::WaterCup => 0.5,
    }
}

const WINE_GRASP_FRACTION: f64 = 0.65;

/// Where the robot's object pose estimate comes from.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PoseSource {
    /// The ground-truth pose and scale.
    Oracle,
    /// Ground truth plus seeded Gaussian noise.
    NoisyOracle {
        /// Translation noise σ per axis, m.
        translation_m: f64,
        /// Rotation noise σ, degrees (about a random axis).
        rotation_deg: f64,
        /// Relative scale noise σ.
        scale_rel: f64,
    },
    /// TransNet on the head camera's `l515` frame, from the shipped weights; objects cut out
    /// by `masks`. The object is not looked at again in the hand: its grasp is trusted.
    Transnet {
        /// The learned segmentation's masks, or the renderer's true ones.
        #[serde(default = "truth_masks")]
        masks: Masks,
    },
    /// As `Transnet`, with the baseline's stage 2 (3D-GCN on the plain point cloud).
    Baseline {
        /// As `Transnet`'s.
        #[serde(default = "truth_masks")]
        masks: Masks,
    },
}

/// The masks of results written before the choice was recorded.
fn truth_masks() -> Masks {
    Masks::Truth
}

/// How far the estimate was from the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseError {
    /// Translation error, m.
    pub translation_m: f64,
    /// Error of the symmetry axis, degrees.
    pub rotation_deg: f64,
    /// Largest relative scale error.
    pub scale_rel: f64,
}

impl PoseSource {
    /// The estimate of an object with pose `truth` and `size`, drawn with `seed`.
    fn estimate(
        &self,
        world: &mut SimWorld,
        instance: &str,
        truth: &Isometry3<f64>,
        size: [f64; 3],
        seed: u64,
    ) -> Result<(Isometry3<f64>, [f64; 3]), TaskError> {
        Ok(match *self {
            PoseSource::Oracle => (*truth, size),
            PoseSource::Transnet { .. } | PoseSource::Baseline { .. } => {
                crate::transnet_source::transnet_estimate(world, *self, instance, seed)?
            }
            PoseSource::NoisyOracle {
                translation_m,
                rotation_deg,
                scale_rel,
            } => {
                use rand::SeedableRng;
                use rand_distr::{Distribution, Normal, UnitSphere};
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x7053_6e6f);
                let normal = |sigma: f64| {
                    Normal::new(0.0, sigma.max(0.0)).unwrap_or_else(|_| unreachable!())
                };
                let mut gauss = |sigma: f64| normal(sigma).sample(&mut rng);
                let dt = Vector3::new(
                    gauss(translation_m),
                    gauss(translation_m),
                    gauss(translation_m),
                );
                let angle = gauss(rotation_deg).to_radians();
                let scale = 1.0 + gauss(scale_rel);
                let [ax, ay, az]: [f64; 3] = UnitSphere.sample(&mut rng);
                let axis = nalgebra::Unit::new_normalize(Vector3::new(ax, ay, az));
                let pose = Isometry3::from_parts(
                    nalgebra::Translation3::from(truth.translation.vector + dt),
                    nalgebra::UnitQuaternion::from_axis_angle(&axis, angle) * truth.rotation,
                );
                (pose, size.map(|s| s * scale.max(0.1)))
            }
        })
    }

    /// Whether the object is looked at again once in the hand.
    fn looks_in_hand(&self) -> bool {
        !self.is_camera()
    }

    /// Whether the estimates come from the head camera.
    fn is_camera(&self) -> bool {
        matches!(
            self,
            PoseSource::Transnet { .. } | PoseSource::Baseline { .. }
        )
    }
}

/// The outcome of one pick-and-place episode.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PickPlaceOutcome {
    /// Estimate error of the pose source.
    pub pose_error: PoseError,
    /// The object was ≥ 5 cm above the table and still held after 1 s.
    pub pick_success: bool,
    /// The object rests upright (< 10°) within 3 cm of the target, released.
    pub place_success: bool,
    /// Why the episode stopped short, if it did.
    pub failure: Option<String>,
    /// Simulated time, s.
    pub sim_secs: f64,
    /// Final distance of the object from the place target, m.
    pub place_error_m: f64,
    /// Final tilt of the object, degrees.
    pub tilt_deg: f64,
}

/// Tilt of an object's symmetry axis from vertical, degrees.
fn tilt_deg(pose: &Isometry3<f64>) -> f64 {
    (pose.rotation * Vector3::z())
        .angle(&Vector3::z())
        .to_degrees()
}

/// How long the arm takes from tucked to ready, s.
const RAISE_ARM_SECS: f64 = 2.5;

/// How long a lifted object is held before the pick is judged, s.
const HOLD_CHECK_SECS: f64 = 1.0;

/// Water spheres in a pouring episode's cup.
pub const POUR_SPHERES: usize = 40;

/// Radius of the water spheres, m.
pub const POUR_SPHERE_RADIUS_M: f64 = 0.0045;

/// Share of the water that must end in the bowl for a pour to succeed.
pub const POUR_SUCCESS_FRACTION: f64 = 0.7;

/// Tilt of the cup when pouring, rad (135°: well past horizontal, so that it empties).
const POUR_TILT_RAD: f64 = 135.0 * std::f64::consts::PI / 180.0;

/// Height of the pouring cup's lip and bottom above the bowl's rim, m.
const POUR_CLEARANCE_M: f64 = 0.03;

/// The pose source's estimate of `instance` in `world`, and how far it is from the truth.
fn estimate_in(
    world: &mut SimWorld,
    instance: &str,
    pose_source: &PoseSource,
    seed: u64,
) -> Result<(ObjectEstimate, PoseError), TaskError> {
    let size = world.objects()[instance].size();
    let truth = world.body_pose(instance)?;
    let (world_from_object, size_m) = pose_source.estimate(world, instance, &truth, size, seed)?;
    let pose_error = PoseError {
        translation_m: (world_from_object.translation.vector - truth.translation.vector).norm(),
        rotation_deg: (world_from_object.rotation * Vector3::z())
            .angle(&(truth.rotation * Vector3::z()))
            .to_degrees(),
        scale_rel: size_m
            .iter()
            .zip(size)
            .map(|(e, t)| (e / t - 1.0).abs())
            .fold(0.0, f64::max),
    };
    let estimate = ObjectEstimate {
        name: instance.to_owned(),
        world_from_object,
        size_m,
    };
    Ok((estimate, pose_error))
}

/// The robot, world and controller of one episode.
struct Scene {
    model: RobotModel,
    ready: DVector<f64>,
    world: SimWorld,
    controller: ArmController,
    table_z: f64,
    start: Isometry3<f64>,
}

/// Why a pick failed.
struct PickFailure {
    failure: String,
    tilt_deg: f64,
}

impl Scene {
    /// The Fetch with its arm tucked and its head looking at the table with `objects`,
    /// placed from `seed`.
    fn new(
        doc: &UrdfDocument,
        objects: Vec<ObjectPlacement>,
        seed: u64,
        budget_secs: f64,
        log: &EpisodeLog,
        title: &str,
    ) -> Result<Self, TaskError> {
        let model: RobotModel = doc.model()?;
        // The head looks down at the table, where the camera sees the objects. The robot
        // looks with its arm tucked, out of the camera's view, and then raises it to the
        // ready pose the IK works from.
        let head = [("head_tilt_joint", crate::HEAD_TILT_RAD)];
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
        };
        let spec = WorldSpec {
            robot: Some((doc.clone(), look.clone())),
            objects,
            simplification,
            ..Default::default()
        };
        let mut world = SimWorld::new(spec, seed)?;
        let table_z = world.spec().table.as_ref().map_or(0.0, |t| t.top_z());
        let mut controller = ArmController::new(model.clone(), ready.clone())?;
        controller.set_budget(budget_secs);
        let start = controller.commanded_gripper_pose();
        controller.set_command(look);
        controller.set_recorder(Recorder::open(log, title, &mut world, &model)?);
        Ok(Self {
            model,
            ready,
            world,
            controller,
            table_z,
            start,
        })
    }

    /// Logs a task event, if the episode is logged.
    fn event(&mut self, level: EventLevel, text: &str) {
        if let Some(r) = self.controller.recorder() {
            r.event(&self.world, level, text);
        }
    }

    /// Logs the true boxes of the objects and `estimates`, and with `camera_seed` what the
    /// head camera sees (the scene's look drawn from the episode's seed, the sensor noise from
    /// `camera_seed`), if the episode is logged.
    fn log_estimates(
        &mut self,
        estimates: &[(&ObjectEstimate, Category)],
        camera_seed: Option<u64>,
    ) {
        let look_seed = self.world.seed();
        let Some(r) = self.controller.recorder() else {
            return;
        };
        if let Some(noise_seed) = camera_seed {
            r.look(&mut self.world, look_seed, noise_seed);
        }
        let boxes: Vec<LoggedBox> = estimates
            .iter()
            .map(|(e, category)| LoggedBox {
                name: e.name.clone(),
                category: *category,
                world_from_box: e.world_from_object,
                size_m: e.size_m,
            })
            .collect();
        r.boxes(&self.world, &boxes);
    }

    /// Logs how the episode ended and completes its log files: `result` unless the log fails.
    fn conclude<T>(
        &mut self,
        result: Result<T, TaskError>,
        failure: impl Fn(&T) -> Option<String>,
    ) -> Result<T, TaskError> {
        let Some(mut recorder) = self.controller.take_recorder() else {
            return result;
        };
        recorder.sample(&mut self.world);
        let (level, text) = match &result {
            Ok(o) => match failure(o) {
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
    fn settle(&mut self, secs: f64) -> Result<(), TaskError> {
        let q = self.controller.commanded().clone();
        self.controller.move_joints(&mut self.world, &q, secs)?;
        Ok(())
    }

    /// Raises the arm from where it looked to the ready pose, in joint space: first into
    /// the ready shape while still turned to the side (beside the robot, clear of the table),
    /// then turned to the front at the ready height, above the objects.
    fn raise_arm(&mut self) -> Result<(), TaskError> {
        self.event(EventLevel::Info, "phase: raise arm");
        let pan = self.model.dof_of("shoulder_pan_joint")?;
        let mut beside = self.ready.clone();
        beside[pan] = self.controller.commanded()[pan];
        for target in [beside, self.ready.clone()] {
            self.controller
                .move_joints(&mut self.world, &target, RAISE_ARM_SECS / 2.0)?;
        }
        Ok(())
    }

    /// The pose source's estimate of `instance`, and how far it is from the truth.
    fn estimate(
        &mut self,
        instance: &str,
        pose_source: &PoseSource,
        seed: u64,
    ) -> Result<(ObjectEstimate, PoseError), TaskError> {
        estimate_in(&mut self.world, instance, pose_source, seed)
    }

    /// A side grasp of `target` that the arm reaches (checked by running the IK kinematically
    /// from the ready pose), avoiding `obstacles`.
    fn plan_grasp(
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

    /// Approaches open, closes on `instance`, lifts and holds: the pick succeeds when the
    /// object is ≥ 5 cm above the table and still in the gripper after
    /// [`HOLD_CHECK_SECS`].
    fn pick(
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
        let lifted = world.body_pose(instance)?;
        let bottom = lifted.translation.z - world.objects()[instance].size()[2] / 2.0;
        let gripper = world.link_pose(GRIPPER_LINK)?;
        let held = (gripper.translation.vector - lifted.translation.vector).norm() < 0.05;
        if bottom - self.table_z >= 0.05 && held {
            return Ok(None);
        }
        Ok(Some(PickFailure {
            failure: format!(
                "pick: object bottom {:.1} cm above the table, {} the gripper",
                (bottom - self.table_z) * 100.0,
                if held { "in" } else { "not in" }
            ),
            tilt_deg: tilt_deg(&lifted),
        }))
    }
}

/// Where pick-and-place targets go on the table, `[x_min, x_max, y_min, y_max]`, m: within
/// the Fetch's reach, clear of the table edge for the forearm.
const PICK_REGION_M: [f64; 4] = [0.68, 0.85, -0.25, 0.25];

/// Where distractors go: anywhere on the table's near half.
const DISTRACTOR_REGION_M: [f64; 4] = [0.64, 0.95, -0.4, 0.4];

/// Height of the object's bottom above the table at the nominal set-down pose, m. The paper
/// puts objects down 2 cm above the target; dropped from 2 cm, a simulated wine glass lands
/// with a sideways kick of 1–3 cm, so clearbench aims at 5 mm, and the guarded descent
/// around that pose lets go where the arm feels the table (the estimated height may be off).
const PLACE_OFFSET_M: f64 = 0.005;

/// How far above and below the estimated set-down pose the guarded descent starts and ends,
/// m: the object's estimated height may be off by a few per cent.
const PLACE_GUARD_M: f64 = 0.03;

/// Speed of the guarded descent, m/s.
const PLACE_GUARD_SPEED_M_S: f64 = 0.03;

/// How far the gripper may lag above its command before the descent takes it as touching
/// the table, m.
const CONTACT_LAG_M: f64 = 0.004;

/// Free space the grasp approach keeps from other objects, m: half the Fetch gripper's width
/// (its palm is 13 cm wide) and 1 cm.
const GRIPPER_CLEARANCE_M: f64 = 0.075;

/// Free space kept between objects, and around the place target for the placed object, m.
const LAYOUT_GAP_M: f64 = 0.08;

/// Upright poses for `models` (the target first, in [`PICK_REGION_M`], then distractors, in
/// [`DISTRACTOR_REGION_M`]), drawn from `seed`: no two closer than their radii plus [`LAYOUT_GAP_M`], and distractors
/// clear of a disc of `keep_clear_m` around `keep_clear_xy` (where the target is put down).
fn pick_layout(
    models: &[ObjectModel],
    table_z: f64,
    keep_clear_xy: [f64; 2],
    keep_clear_m: f64,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x7069_636b);
    let mut placed: Vec<([f64; 2], f64)> = Vec::new();
    let mut poses = Vec::new();
    for (k, model) in models.iter().enumerate() {
        let [x0, x1, y0, y1] = if k == 0 {
            PICK_REGION_M
        } else {
            DISTRACTOR_REGION_M
        };
        let radius = model.size()[0].max(model.size()[1]) / 2.0;
        let mut xy = [x0, y0];
        // Rejection sampling; after 500 tries the last draw is used even if it overlaps.
        for _ in 0..500 {
            xy = [rng.random_range(x0..=x1), rng.random_range(y0..=y1)];
            let apart = |p: [f64; 2]| ((p[0] - xy[0]).powi(2) + (p[1] - xy[1]).powi(2)).sqrt();
            let clear = placed
                .iter()
                .all(|(p, r)| apart(*p) > r + radius + LAYOUT_GAP_M)
                && (k == 0 || apart(keep_clear_xy) > keep_clear_m + radius);
            if clear {
                break;
            }
        }
        placed.push((xy, radius));
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        poses.push(Isometry3::from_parts(
            nalgebra::Translation3::new(xy[0], xy[1], table_z + model.size()[2] / 2.0 + 0.001),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        ));
    }
    poses
}

/// The models of named library instances.
fn models_of(names: &[&str]) -> Result<Vec<ObjectModel>, TaskError> {
    names
        .iter()
        .map(|name| {
            find_object(name)
                .map(|spec| ObjectModel::new(&spec))
                .ok_or_else(|| TaskError::Usage(format!("unknown object instance {name:?}")))
        })
        .collect()
}

/// How an episode runs: where its pose estimates come from, its budget and its log.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeRun<'a> {
    /// Where the robot's object pose estimates come from.
    pub pose_source: &'a PoseSource,
    /// Simulated time after which the episode fails with [`TaskError::Timeout`], s.
    pub budget_secs: f64,
    /// Where the episode is logged.
    pub log: &'a EpisodeLog,
}

/// Runs one pick-and-place of `instance` among `distractors`, placed by `seed`, to
/// `place_xy` on the table, as `run` says.
pub fn pick_and_place(
    doc: &UrdfDocument,
    instance: &str,
    distractors: &[String],
    seed: u64,
    place_xy: [f64; 2],
    run: &EpisodeRun,
) -> Result<PickPlaceOutcome, TaskError> {
    let names: Vec<&str> = std::iter::once(instance)
        .chain(distractors.iter().map(String::as_str))
        .collect();
    let models = models_of(&names)?;
    let table_z = clearbench_sim::TableSpec::default().top_z();
    let target_radius = models[0].size()[0].max(models[0].size()[1]) / 2.0;
    let poses = pick_layout(
        &models,
        table_z,
        place_xy,
        target_radius + LAYOUT_GAP_M,
        seed,
    );
    let placements = names
        .iter()
        .zip(poses)
        .map(|(name, pose)| ObjectPlacement {
            instance: (*name).to_owned(),
            world_from_object: Some(pose),
        })
        .collect();
    let title = format!("pick-place {instance} seed {seed}");
    let mut scene = Scene::new(doc, placements, seed, run.budget_secs, run.log, &title)?;
    let result = pick_and_place_in(
        &mut scene,
        instance,
        distractors,
        seed,
        place_xy,
        run.pose_source,
    );
    scene.conclude(result, |o| o.failure.clone())
}

/// [`pick_and_place`] in its built scene.
fn pick_and_place_in(
    scene: &mut Scene,
    instance: &str,
    distractors: &[String],
    seed: u64,
    place_xy: [f64; 2],
    pose_source: &PoseSource,
) -> Result<PickPlaceOutcome, TaskError> {
    let table_z = scene.table_z;
    scene.event(EventLevel::Info, "phase: settle");
    scene.settle(0.3)?;
    let mut obstacles = Vec::new();
    for (k, name) in distractors.iter().enumerate() {
        match scene.estimate(name, pose_source, seed ^ (k as u64 + 1)) {
            Ok((estimate, _)) => obstacles.push(estimate),
            // A camera misses what it cannot see: the plan then does not avoid it.
            Err(e) if pose_source.is_camera() => {
                scene.event(EventLevel::Warning, &format!("{e}; not avoided"));
            }
            Err(e) => return Err(e),
        }
    }
    // Carry above the tallest distractor seen.
    let tallest = obstacles.iter().map(|o| o.size_m[2]).fold(0.0, f64::max);
    let object = scene.world.objects()[instance].clone();
    let (estimate, pose_error) = scene.estimate(instance, pose_source, seed)?;
    scene.event(EventLevel::Info, "phase: perceive");
    let category_of = |e: &ObjectEstimate| scene.world.objects()[&e.name].spec.category;
    let seen: Vec<(ObjectEstimate, Category)> = std::iter::once(&estimate)
        .chain(&obstacles)
        .map(|e| (e.clone(), category_of(e)))
        .collect();
    let seen: Vec<(&ObjectEstimate, Category)> = seen.iter().map(|(e, c)| (e, *c)).collect();
    scene.log_estimates(&seen, Some(seed));
    scene.raise_arm()?;
    let failed = |scene: &Scene, failure: String, tilt_deg: f64| PickPlaceOutcome {
        pose_error,
        pick_success: false,
        place_success: false,
        failure: Some(failure),
        sim_secs: scene.world.time_secs(),
        place_error_m: f64::NAN,
        tilt_deg,
    };
    let grasp = match scene.plan_grasp(&estimate, object.spec.category, &obstacles) {
        Ok(g) => g,
        Err(e) => {
            let tilt = tilt_deg(&estimate.world_from_object);
            return Ok(failed(scene, e.to_string(), tilt));
        }
    };
    if let Some(PickFailure { failure, tilt_deg }) = scene.pick(instance, &grasp)? {
        return Ok(failed(scene, failure, tilt_deg));
    }
    // Look at the object in the hand again before carrying it: it may have shifted between
    // the fingers.
    let mut grasp = grasp;
    let look_in_hand = |world: &mut SimWorld, grasp: &mut GraspPlan, k: u64| {
        if !pose_source.looks_in_hand() {
            return Ok(());
        }
        let (in_hand, _) = estimate_in(world, instance, pose_source, seed ^ (0x1a_4d + k))?;
        let world_from_gripper = world.link_pose(GRIPPER_LINK)?;
        grasp.gripper_from_object = world_from_gripper.inverse() * in_hand.world_from_object;
        Ok::<(), TaskError>(())
    };
    look_in_hand(&mut scene.world, &mut grasp, 0)?;
    scene.event(EventLevel::Info, "phase: look in hand");
    let in_hand = ObjectEstimate {
        world_from_object: scene.world.link_pose(GRIPPER_LINK)? * grasp.gripper_from_object,
        ..estimate.clone()
    };
    // The raised elbow fills the head camera's view here: the boxes only.
    scene.log_estimates(&[(&in_hand, object.spec.category)], None);
    scene.event(EventLevel::Info, "phase: carry");

    // Place upright at the target, release, retreat.
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    let limits = MoveLimits::default();
    let target = Point3::new(place_xy[0], place_xy[1], table_z);
    // Put down by the estimated size: where the bottom is below the gripper.
    let place = plan_place(&grasp, estimate.size_m, &target, PLACE_OFFSET_M, 0.10);
    // Carry with the object's bottom clear of the tallest distractor.
    let lifted_bottom = grasp.lift.translation.z - grasp.grasp.translation.z;
    let raise = (tallest + LAYOUT_GAP_M - lifted_bottom).max(0.0);
    let carry_z = grasp.lift.translation.z + raise;
    let high = |pose: &Isometry3<f64>| {
        nalgebra::Translation3::new(0.0, 0.0, (carry_z - pose.translation.z).max(0.0)) * pose
    };
    let (lift_high, pre_place_high) = (high(&grasp.lift), high(&place.pre_place));
    for (from, to) in [
        (grasp.lift, lift_high),
        (lift_high, pre_place_high),
        (pre_place_high, place.pre_place),
    ] {
        if (to.translation.vector - from.translation.vector).norm() > 1e-6 {
            controller.follow(world, &CartesianMove::new(from, to, &limits)?, 0.0)?;
        }
    }
    controller.follow(world, &hold(place.pre_place, 0.2)?, 0.0)?;
    scene.event(EventLevel::Info, "phase: place");
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    // Down to a little above where the estimated size puts the table, then slowly on until
    // the arm feels it: the gripper stops following its command.
    let above = nalgebra::Translation3::new(0.0, 0.0, PLACE_GUARD_M) * place.place;
    let below = nalgebra::Translation3::new(0.0, 0.0, -PLACE_GUARD_M) * place.place;
    controller.follow(
        world,
        &CartesianMove::new(place.pre_place, above, &limits)?,
        0.2,
    )?;
    let guarded = MoveLimits {
        max_speed_m_s: PLACE_GUARD_SPEED_M_S,
        ..MoveLimits::default()
    };
    controller.follow_until(
        world,
        &CartesianMove::new(above, below, &guarded)?,
        0.0,
        |world, commanded| {
            let actual = world.link_pose(GRIPPER_LINK)?;
            Ok(actual.translation.z - commanded.translation.z > CONTACT_LAG_M)
        },
    )?;
    // Stay where the gripper is, not where it was told to go, so that the object is not
    // pressed into the table; ease the squeeze before opening, so that the fingers let go
    // of it gently.
    let set_down = Isometry3::from_parts(
        world.link_pose(GRIPPER_LINK)?.translation,
        place.place.rotation,
    );
    controller.hold_grip(GripHold::light());
    controller.follow(world, &hold(set_down, 0.3)?, 0.0)?;
    scene.event(EventLevel::Info, "phase: release");
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    controller.grip(world, &GripperCommand::open(0.05, 60.0))?;
    controller.follow(world, &hold(set_down, 0.8)?, 0.0)?;
    let retreat = set_down * (place.place.inverse() * place.retreat);
    scene.event(EventLevel::Info, "phase: retreat");
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    controller.follow(world, &CartesianMove::new(set_down, retreat, &limits)?, 0.5)?;
    let placed = world.body_pose(instance)?;
    let error = ((placed.translation.x - target.x).powi(2)
        + (placed.translation.y - target.y).powi(2))
    .sqrt();
    let tilt = tilt_deg(&placed);
    let resting = (placed.translation.z - object.size()[2] / 2.0 - table_z).abs() < 0.01;
    let place_success = tilt < 10.0 && error < 0.03 && resting;
    Ok(PickPlaceOutcome {
        pose_error,
        pick_success: true,
        place_success,
        failure: (!place_success).then(|| {
            format!(
                "place: {:.1} cm from the target, tilted {tilt:.1}°, {}",
                error * 100.0,
                if resting {
                    "resting"
                } else {
                    "not on the table"
                }
            )
        }),
        sim_secs: world.time_secs(),
        place_error_m: error,
        tilt_deg: tilt,
    })
}

/// The outcome of one pouring episode.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PourOutcome {
    /// Estimate error of the pose source, for the cup.
    pub pose_error: PoseError,
    /// The cup was ≥ 5 cm above the table and still held after 1 s.
    pub pick_success: bool,
    /// At least [`POUR_SUCCESS_FRACTION`] of the water ended in the bowl.
    pub pour_success: bool,
    /// Share of the water spheres inside the bowl at the end.
    pub pour_fraction: f64,
    /// Why the episode stopped short, if it did.
    pub failure: Option<String>,
    /// Simulated time, s.
    pub sim_secs: f64,
}

/// Upright poses of a pouring episode's cup and bowl, drawn from `seed`: the cup on the
/// robot's left (y 0.05–0.22 m), the bowl on its right (y −0.22 to −0.12 m), both 0.70–0.80 m
/// ahead, at random yaw.
fn pour_layout(
    cup: &ObjectModel,
    bowl: &ObjectModel,
    table_z: f64,
    seed: u64,
) -> [Isometry3<f64>; 2] {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x706f_7572);
    let mut upright = |model: &ObjectModel, y: std::ops::RangeInclusive<f64>| {
        let (x, y) = (rng.random_range(0.70..=0.80), rng.random_range(y));
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        Isometry3::from_parts(
            nalgebra::Translation3::new(x, y, table_z + model.size()[2] / 2.0 + 0.001),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    };
    [upright(cup, 0.05..=0.22), upright(bowl, -0.22..=-0.12)]
}

/// Runs one pouring episode: `cup` filled with [`POUR_SPHERES`] water spheres and `bowl`,
/// placed by `seed`; the robot picks the cup, holds it upright above the bowl, tilts it,
/// waits for the water and turns it upright again, as `run` says.
pub fn pour(
    doc: &UrdfDocument,
    cup: &str,
    bowl: &str,
    seed: u64,
    run: &EpisodeRun,
) -> Result<PourOutcome, TaskError> {
    let mut models = models_of(&[cup, bowl])?.into_iter();
    let (Some(cup_model), Some(bowl_model)) = (models.next(), models.next()) else {
        unreachable!("models_of returns one model per name")
    };
    let table_z = clearbench_sim::TableSpec::default().top_z();
    let poses = pour_layout(&cup_model, &bowl_model, table_z, seed);
    let placements = [cup, bowl]
        .into_iter()
        .zip(poses)
        .map(|(name, pose)| ObjectPlacement {
            instance: name.to_owned(),
            world_from_object: Some(pose),
        })
        .collect();
    let title = format!("pour {cup} into {bowl} seed {seed}");
    let mut scene = Scene::new(doc, placements, seed, run.budget_secs, run.log, &title)?;
    let result = pour_in(
        &mut scene,
        cup,
        bowl,
        seed,
        run.pose_source,
        &cup_model,
        &bowl_model,
    );
    scene.conclude(result, |o| o.failure.clone())
}

/// [`pour`] in its built scene.
fn pour_in(
    scene: &mut Scene,
    cup: &str,
    bowl: &str,
    seed: u64,
    pose_source: &PoseSource,
    cup_model: &ObjectModel,
    bowl_model: &ObjectModel,
) -> Result<PourOutcome, TaskError> {
    scene.event(EventLevel::Info, "phase: settle");
    scene.settle(0.1)?;
    let water = scene
        .world
        .add_liquid(cup, POUR_SPHERES, POUR_SPHERE_RADIUS_M, seed)?;
    if let Some(r) = scene.controller.recorder() {
        r.add_water(&water, POUR_SPHERE_RADIUS_M, &mut scene.world);
    }
    scene.settle(0.6)?;
    let (cup_estimate, pose_error) = scene.estimate(cup, pose_source, seed)?;
    let (bowl_estimate, _) = scene.estimate(bowl, pose_source, seed ^ 0xb0_71)?;
    scene.event(EventLevel::Info, "phase: perceive");
    scene.log_estimates(
        &[
            (&cup_estimate, cup_model.spec.category),
            (&bowl_estimate, bowl_model.spec.category),
        ],
        Some(seed),
    );
    scene.raise_arm()?;
    let in_bowl = |scene: &Scene| -> Result<f64, TaskError> {
        let world_from_bowl = scene.world.body_pose(bowl)?;
        let mut inside = 0;
        for name in &water {
            let p = world_from_bowl.inverse()
                * Point3::from(scene.world.body_pose(name)?.translation.vector);
            let z = p.z.clamp(bowl_model.floor_z(), bowl_model.rim_z());
            let radial = (p.x * p.x + p.y * p.y).sqrt();
            if p.z <= bowl_model.rim_z()
                && p.z >= bowl_model.floor_z() - POUR_SPHERE_RADIUS_M
                && radial <= bowl_model.inner_radius_at(z)
            {
                inside += 1;
            }
        }
        Ok(inside as f64 / water.len().max(1) as f64)
    };
    let failed = |scene: &Scene, failure: String| -> Result<PourOutcome, TaskError> {
        Ok(PourOutcome {
            pose_error,
            pick_success: false,
            pour_success: false,
            pour_fraction: in_bowl(scene)?,
            failure: Some(failure),
            sim_secs: scene.world.time_secs(),
        })
    };
    let grasp = match scene.plan_grasp(
        &cup_estimate,
        cup_model.spec.category,
        std::slice::from_ref(&bowl_estimate),
    ) {
        Ok(g) => g,
        Err(e) => return failed(scene, e.to_string()),
    };
    if let Some(PickFailure { failure, .. }) = scene.pick(cup, &grasp)? {
        return failed(scene, failure);
    }
    let plan = plan_pour(
        &grasp,
        cup_estimate.size_m,
        &Point3::from(cup_estimate.world_from_object.translation.vector),
        &bowl_estimate,
        POUR_CLEARANCE_M,
        POUR_TILT_RAD,
    );
    // Carry gently, so that the water does not slosh out, then tilt about the lip.
    let carry = MoveLimits {
        max_speed_m_s: 0.1,
        max_accel_m_s2: 0.25,
        ..MoveLimits::default()
    };
    scene.event(EventLevel::Info, "phase: carry");
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    controller.follow(
        world,
        &CartesianMove::new(grasp.lift, plan.above, &carry)?,
        0.5,
    )?;
    scene.event(EventLevel::Info, "phase: pour");
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    controller.follow(world, &plan.tilt(0.0, plan.tilt_rad, &carry), 2.0)?;
    scene.event(EventLevel::Info, "phase: upright");
    let (world, controller) = (&mut scene.world, &mut scene.controller);
    controller.follow(world, &plan.tilt(plan.tilt_rad, 0.0, &carry), 1.0)?;
    let fraction = in_bowl(scene)?;
    let pour_success = fraction >= POUR_SUCCESS_FRACTION;
    Ok(PourOutcome {
        pose_error,
        pick_success: true,
        pour_success,
        pour_fraction: fraction,
        failure: (!pour_success)
            .then(|| format!("pour: {:.0} % of the water in the bowl", fraction * 100.0)),
        sim_secs: scene.world.time_secs(),
    })
}
