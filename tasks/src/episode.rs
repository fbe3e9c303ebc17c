//! One pick-and-place episode with ground-truth (oracle) object poses: the first piece of the
//! benchmark. Work in progress: over 60 seeded episodes of the five test cups it picks 60 and
//! places 56 (`wine_cup_10` slips in the hand); the benchmark issue tracks the rest.

use clearbench_robot::fetch::{GRIPPER_LINK, READY};
use clearbench_robot::ik::{
    ConfigurationLimit, Controlled, FrameTask, Limit, PostureTask, VelocityLimit, reach,
};
use clearbench_robot::motion::{CartesianMove, GripperCommand, MoveLimits, hold};
use clearbench_robot::planning::{GraspParams, ObjectEstimate, plan_place, plan_side_grasp};
use clearbench_robot::{RobotModel, UrdfDocument};
use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};
use nalgebra::{Isometry3, Point3, Vector3};

use crate::{ArmController, TaskError};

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
        truth: &Isometry3<f64>,
        size: [f64; 3],
        seed: u64,
    ) -> (Isometry3<f64>, [f64; 3]) {
        match *self {
            PoseSource::Oracle => (*truth, size),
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
        }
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

/// Runs one pick-and-place of `instance` placed by `seed`, to `place_xy` on the table, with
/// poses from `pose_source`; fails with [`TaskError::Timeout`] past `budget_secs` of
/// simulated time.
pub fn pick_and_place(
    doc: &UrdfDocument,
    instance: &str,
    seed: u64,
    place_xy: [f64; 2],
    pose_source: &PoseSource,
    budget_secs: f64,
) -> Result<PickPlaceOutcome, TaskError> {
    let model: RobotModel = doc.model()?;
    let ready = model.configuration_from_named(READY)?;
    let spec = WorldSpec {
        robot: Some((doc.clone(), ready.clone())),
        objects: vec![ObjectPlacement {
            instance: instance.to_owned(),
            world_from_object: None,
        }],
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, seed)?;
    let table_z = world.spec().table.as_ref().map_or(0.0, |t| t.top_z());
    let mut controller = ArmController::new(model.clone(), ready.clone())?;
    controller.set_budget(budget_secs);
    let limits = MoveLimits::default();
    // Let the object settle.
    let start = controller.commanded_gripper_pose();
    controller.follow(&mut world, &hold(start, 0.3)?, 0.0)?;

    let object = world.objects()[instance].clone();
    let truth = world.body_pose(instance)?;
    let (world_from_object, size_m) = pose_source.estimate(&truth, object.size(), seed);
    let pose_error = PoseError {
        translation_m: (world_from_object.translation.vector - truth.translation.vector).norm(),
        rotation_deg: (world_from_object.rotation * Vector3::z())
            .angle(&(truth.rotation * Vector3::z()))
            .to_degrees(),
        scale_rel: size_m
            .iter()
            .zip(object.size())
            .map(|(e, t)| (e / t - 1.0).abs())
            .fold(0.0, f64::max),
    };
    let estimate = ObjectEstimate {
        name: instance.to_owned(),
        world_from_object,
        size_m,
    };
    // Reachability by running the IK kinematically from the ready pose.
    let controlled = Controlled::fetch_arm(&model)?;
    let posture = PostureTask::new(&model, ready.clone(), 1e-5)?;
    let configuration = ConfigurationLimit::new(0.95)?;
    let velocity = VelocityLimit::from_model(&model, &controlled);
    let ik_limits: [&dyn Limit; 2] = [&configuration, &velocity];
    let mut reachable = |pose: &Isometry3<f64>| {
        let Ok(mut task) = FrameTask::new(&model, GRIPPER_LINK, 1.0, 1.0) else {
            return false;
        };
        task.set_target(*pose).is_ok()
            && reach(
                &model,
                &ready,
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
        support_z_m: Some(table_z),
        ..GraspParams::default()
    };
    let grasp = match plan_side_grasp(&estimate, &[], &Point3::origin(), &params, &mut reachable) {
        Ok(g) => g,
        Err(e) => {
            return Ok(PickPlaceOutcome {
                pose_error,
                pick_success: false,
                place_success: false,
                failure: Some(e.to_string()),
                sim_secs: world.time_secs(),
                place_error_m: f64::NAN,
                tilt_deg: tilt_deg(&estimate.world_from_object),
            });
        }
    };

    // Approach open, close, lift.
    controller.grip(&mut world, &GripperCommand::open(0.05, 60.0))?;
    // Come in from above the pre-grasp pose so that the arm never sweeps through the object.
    let above = nalgebra::Translation3::new(0.0, 0.0, 0.25) * grasp.pre_grasp;
    controller.follow(&mut world, &CartesianMove::new(start, above, &limits)?, 0.2)?;
    controller.follow(
        &mut world,
        &CartesianMove::new(above, grasp.pre_grasp, &limits)?,
        0.3,
    )?;
    // The last 10 cm slowly, so that a light cup is not shoved.
    let slow = MoveLimits {
        max_speed_m_s: 0.04,
        ..MoveLimits::default()
    };
    controller.follow(
        &mut world,
        &CartesianMove::new(grasp.pre_grasp, grasp.grasp, &slow)?,
        0.3,
    )?;
    controller.grip(&mut world, &GripperCommand::close(60.0)?)?;
    controller.follow(&mut world, &hold(grasp.grasp, 0.8)?, 0.0)?;
    controller.follow(
        &mut world,
        &CartesianMove::new(grasp.grasp, grasp.lift, &limits)?,
        0.0,
    )?;
    controller.follow(&mut world, &hold(grasp.lift, 1.0)?, 0.0)?;
    let lifted = world.body_pose(instance)?;
    let bottom = lifted.translation.z - object.size()[2] / 2.0;
    let gripper = world.link_pose(GRIPPER_LINK)?;
    let held = (gripper.translation.vector - lifted.translation.vector).norm() < 0.05;
    let pick_success = bottom - table_z >= 0.05 && held;
    if !pick_success {
        return Ok(PickPlaceOutcome {
            pose_error,
            pick_success,
            place_success: false,
            failure: Some(format!(
                "pick: object bottom {:.1} cm above the table, {} the gripper",
                (bottom - table_z) * 100.0,
                if held { "in" } else { "not in" }
            )),
            sim_secs: world.time_secs(),
            place_error_m: f64::NAN,
            tilt_deg: tilt_deg(&lifted),
        });
    }

    // Place upright at the target, release, retreat.
    let target = Point3::new(place_xy[0], place_xy[1], table_z);
    let place = plan_place(&grasp, object.size(), &target, 0.02, 0.10);
    controller.follow(
        &mut world,
        &CartesianMove::new(grasp.lift, place.pre_place, &limits)?,
        0.2,
    )?;
    controller.follow(
        &mut world,
        &CartesianMove::new(place.pre_place, place.place, &limits)?,
        0.3,
    )?;
    controller.grip(&mut world, &GripperCommand::open(0.05, 60.0))?;
    controller.follow(&mut world, &hold(place.place, 0.8)?, 0.0)?;
    controller.follow(
        &mut world,
        &CartesianMove::new(place.place, place.retreat, &limits)?,
        0.5,
    )?;
    let placed = world.body_pose(instance)?;
    let error = ((placed.translation.x - target.x).powi(2)
        + (placed.translation.y - target.y).powi(2))
    .sqrt();
    let tilt = tilt_deg(&placed);
    let resting = (placed.translation.z - object.size()[2] / 2.0 - table_z).abs() < 0.01;
    let place_success = tilt < 10.0 && error < 0.03 && resting;
    Ok(PickPlaceOutcome {
        pose_error,
        pick_success,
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
