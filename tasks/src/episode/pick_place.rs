//! Pick and place: the target among 0–2 distractors is picked from its detection and put down
//! upright at a target on the table.

use clearbench_robot::UrdfDocument;
use clearbench_robot::fetch::GRIPPER_LINK;
use clearbench_robot::motion::{CartesianMove, GripperCommand, MoveLimits, hold};
use clearbench_robot::planning::{ObjectEstimate, plan_place};
use clearbench_sim::ObjectPlacement;
use nalgebra::{Isometry3, Point3, Translation3};

use super::layout::{DISTRACTOR_REGION_M, PICK_REGION_M, upright_layout};
use super::perceive::category_of;
use super::runner::{PickFailure, RaisedLook, Runner, estimate_of, tilt_deg};
use super::seeds::EpisodeSeeds;
use super::{EpisodeOutcome, EpisodeRun, models_of};
use crate::record::EventLevel;
use crate::{GripHold, TaskError};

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

/// Free space kept between objects, and around the place target for the placed object, m.
const LAYOUT_GAP_M: f64 = 0.08;

/// Runs one pick-and-place of `instance` among `distractors`, placed by `seed`, to
/// `place_xy` on the table, as `run` says.
pub fn pick_and_place(
    doc: &UrdfDocument,
    instance: &str,
    distractors: &[String],
    seed: u64,
    place_xy: [f64; 2],
    run: &EpisodeRun,
) -> Result<EpisodeOutcome, TaskError> {
    run.check()?;
    let seeds = EpisodeSeeds::new(seed);
    let placements = pick_place_scene(instance, distractors, &seeds, place_xy)?;
    let title = format!("pick-place {instance} seed {seed}");
    let mut runner = Runner::new(doc, placements, seeds, run, &title)?;
    let result = pick_and_place_in(&mut runner, instance, place_xy);
    runner.conclude(result)
}

/// Where the objects of a pick-and-place of `instance` among `distractors` stand, drawn from
/// the episode's layout stream, clear of `place_xy`.
pub(crate) fn pick_place_scene(
    instance: &str,
    distractors: &[String],
    seeds: &EpisodeSeeds,
    place_xy: [f64; 2],
) -> Result<Vec<ObjectPlacement>, TaskError> {
    let names: Vec<&str> = std::iter::once(instance)
        .chain(distractors.iter().map(String::as_str))
        .collect();
    let models = models_of(&names)?;
    let table_z = clearbench_sim::TableSpec::default().top_z();
    let target_radius = models[0].size()[0].max(models[0].size()[1]) / 2.0;
    let regions: Vec<_> = models
        .iter()
        .enumerate()
        .map(|(k, m)| {
            (
                m,
                if k == 0 {
                    PICK_REGION_M
                } else {
                    DISTRACTOR_REGION_M
                },
            )
        })
        .collect();
    let keep_clear = (place_xy, target_radius + LAYOUT_GAP_M);
    let poses = upright_layout(
        &regions,
        table_z,
        LAYOUT_GAP_M,
        Some(keep_clear),
        &mut seeds.layout(),
    );
    Ok(names
        .iter()
        .zip(poses)
        .map(|(name, pose)| ObjectPlacement {
            instance: (*name).to_owned(),
            world_from_object: Some(pose),
        })
        .collect())
}

/// The benchmark's check of a placed object (truth): upright (< 10°), within 3 cm of
/// `place_xy` and resting on the table.
pub(crate) fn place_check(
    world: &clearbench_sim::SimWorld,
    instance: &str,
    place_xy: [f64; 2],
    table_z: f64,
) -> Result<PlaceCheck, TaskError> {
    let placed = world.body_pose(instance)?;
    let error_m = ((placed.translation.x - place_xy[0]).powi(2)
        + (placed.translation.y - place_xy[1]).powi(2))
    .sqrt();
    let tilt_deg = tilt_deg(&placed);
    let resting =
        (placed.translation.z - world.objects()[instance].size()[2] / 2.0 - table_z).abs() < 0.01;
    Ok(PlaceCheck {
        success: tilt_deg < 10.0 && error_m < 0.03 && resting,
        error_m,
        tilt_deg,
        resting,
    })
}

/// What [`place_check`] found.
pub(crate) struct PlaceCheck {
    pub success: bool,
    pub error_m: f64,
    pub tilt_deg: f64,
    pub resting: bool,
}

/// [`pick_and_place`] in its built runner.
fn pick_and_place_in(
    runner: &mut Runner,
    instance: &str,
    place_xy: [f64; 2],
) -> Result<EpisodeOutcome, TaskError> {
    let table_z = runner.table_z;
    runner.event(EventLevel::Info, "phase: settle");
    runner.settle(0.3)?;
    runner.event(EventLevel::Info, "phase: perceive");
    // The arm rises to the ready pose while the robot perceives.
    let RaisedLook {
        look,
        at_look,
        raised,
    } = runner.look_raising_arm()?;
    let failed = |runner: &Runner, failure: String, tilt_deg: Option<f64>| EpisodeOutcome {
        place_success: Some(false),
        failure: Some(failure),
        sim_secs: runner.world.time_secs(),
        tilt_deg,
        ..EpisodeOutcome::default()
    };
    let (target, obstacles) = match look.split(instance) {
        Ok(split) => split,
        // The episode ends at its look.
        Err(failure) => {
            return Ok(EpisodeOutcome {
                sim_secs: at_look.time_secs,
                ..failed(runner, failure, None)
            });
        }
    };
    let pose_error = Some(runner.pose_error_at(&at_look, instance, &target)?);
    let failed = |runner: &Runner, failure: String, tilt_deg: f64| EpisodeOutcome {
        pose_error,
        ..failed(runner, failure, Some(tilt_deg))
    };
    let estimate = estimate_of(&target, 0);
    // Carry above the tallest other detection.
    let tallest = obstacles.iter().map(|o| o.size_m[2]).fold(0.0, f64::max);
    raised?;
    let grasp = match runner.plan_grasp(&estimate, category_of(&target), &obstacles) {
        Ok(g) => g,
        Err(e) => {
            let tilt = tilt_deg(&estimate.world_from_object);
            return Ok(failed(runner, e.to_string(), tilt));
        }
    };
    if let Some(PickFailure { failure, tilt_deg }) = runner.pick(instance, &grasp)? {
        return Ok(failed(runner, failure, tilt_deg));
    }
    // From here on the object is where the fingers say it is.
    let checked = match runner.check_grasp(&grasp, &estimate)? {
        Ok(checked) => checked,
        Err(e) => {
            let tilt = tilt_deg(&runner.world.body_pose(instance)?);
            return Ok(EpisodeOutcome {
                pick_success: true,
                ..failed(runner, e.to_string(), tilt)
            });
        }
    };
    let grasp = checked.grasp;
    runner.event(EventLevel::Info, "phase: carry");
    let set_down = carry_and_set_down(runner, &grasp, &estimate, tallest, place_xy)?;
    runner.event(EventLevel::Info, "phase: release");
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    controller.grip(world, &GripperCommand::open(0.05, 60.0))?;
    controller.follow(world, &hold(set_down.0, 0.8)?, 0.0)?;
    runner.event(EventLevel::Info, "phase: retreat");
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    let limits = MoveLimits::default();
    controller.follow(
        world,
        &CartesianMove::new(set_down.0, set_down.1, &limits)?,
        0.5,
    )?;
    // The success check: the simulator's truth.
    let PlaceCheck {
        success: place_success,
        error_m: error,
        tilt_deg: tilt,
        resting,
    } = place_check(world, instance, place_xy, table_z)?;
    Ok(EpisodeOutcome {
        pose_error,
        pick_success: true,
        place_success: Some(place_success),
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
        place_error_m: Some(error),
        grasp_width_m: Some(checked.width_m),
        in_hand_offset_m: Some(checked.offset_m),
        tilt_deg: Some(tilt),
        ..EpisodeOutcome::default()
    })
}

/// Carries the held object above the tallest other detection to above `place_xy` and sets
/// it down by its estimated size with a guarded descent; returns where the gripper let go
/// and where it retreats to.
fn carry_and_set_down(
    runner: &mut Runner,
    grasp: &clearbench_robot::planning::GraspPlan,
    estimate: &ObjectEstimate,
    tallest_m: f64,
    place_xy: [f64; 2],
) -> Result<(Isometry3<f64>, Isometry3<f64>), TaskError> {
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    let limits = MoveLimits::default();
    let target = Point3::new(place_xy[0], place_xy[1], runner.table_z);
    // Put down by the estimated size: where the bottom is below the gripper.
    let place = plan_place(grasp, estimate.size_m, &target, PLACE_OFFSET_M, 0.10);
    // Carry with the object's bottom clear of the tallest other detection.
    let lifted_bottom = grasp.lift.translation.z - grasp.grasp.translation.z;
    let raise = (tallest_m + LAYOUT_GAP_M - lifted_bottom).max(0.0);
    let carry_z = grasp.lift.translation.z + raise;
    let high = |pose: &Isometry3<f64>| {
        Translation3::new(0.0, 0.0, (carry_z - pose.translation.z).max(0.0)) * pose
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
    runner.event(EventLevel::Info, "phase: place");
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    // Down to a little above where the estimated size puts the table, then slowly on until
    // the arm feels it: the gripper stops following its command.
    let above = Translation3::new(0.0, 0.0, PLACE_GUARD_M) * place.place;
    let below = Translation3::new(0.0, 0.0, -PLACE_GUARD_M) * place.place;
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
    let retreat = set_down * (place.place.inverse() * place.retreat);
    Ok((set_down, retreat))
}
