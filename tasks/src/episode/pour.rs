//! Pouring: a cup filled with water spheres is picked from its detection, carried above the
//! bowl's detection and tilted until it empties.

use clearbench_robot::UrdfDocument;
use clearbench_robot::motion::{CartesianMove, MoveLimits};
use clearbench_robot::planning::plan_pour;
use clearbench_sim::ObjectPlacement;
use clearbench_sim::objects::ObjectModel;
use nalgebra::Point3;

use super::layout::{BOWL_REGION_M, CUP_REGION_M, upright_layout};
use super::perceive::category_of;
use super::runner::{PickFailure, RaisedLook, Runner, estimate_of};
use super::seeds::EpisodeSeeds;
use super::{EpisodeOutcome, EpisodeRun, PoseError, models_of};
use crate::TaskError;
use crate::record::EventLevel;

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

/// Free space kept between the cup and the bowl, m.
const POUR_GAP_M: f64 = 0.01;

/// Runs one pouring episode: `cup` filled with [`POUR_SPHERES`] water spheres and `bowl`,
/// placed by `seed` (the cup on the robot's left, the bowl on its right); the robot picks the
/// cup, holds it upright above the bowl, tilts it, waits for the water and turns it upright
/// again, as `run` says.
pub fn pour(
    doc: &UrdfDocument,
    cup: &str,
    bowl: &str,
    seed: u64,
    run: &EpisodeRun,
) -> Result<EpisodeOutcome, TaskError> {
    run.check()?;
    let seeds = EpisodeSeeds::new(seed);
    let (placements, bowl_model) = pour_scene(cup, bowl, &seeds)?;
    let title = format!("pour {cup} into {bowl} seed {seed}");
    let mut runner = Runner::new(doc, placements, seeds, run, &title)?;
    let result = pour_in(&mut runner, cup, bowl, &bowl_model);
    runner.conclude(result)
}

/// Where the cup (on the robot's left) and the bowl (on its right) of a pouring episode
/// stand, drawn from the episode's layout stream; and the bowl's model.
pub(crate) fn pour_scene(
    cup: &str,
    bowl: &str,
    seeds: &EpisodeSeeds,
) -> Result<(Vec<ObjectPlacement>, ObjectModel), TaskError> {
    let mut models = models_of(&[cup, bowl])?.into_iter();
    let (Some(cup_model), Some(bowl_model)) = (models.next(), models.next()) else {
        unreachable!("models_of returns one model per name")
    };
    let table_z = clearbench_sim::TableSpec::default().top_z();
    let poses = upright_layout(
        &[(&cup_model, CUP_REGION_M), (&bowl_model, BOWL_REGION_M)],
        table_z,
        POUR_GAP_M,
        None,
        &mut seeds.layout(),
    );
    let placements = [cup, bowl]
        .into_iter()
        .zip(poses)
        .map(|(name, pose)| ObjectPlacement {
            instance: name.to_owned(),
            world_from_object: Some(pose),
        })
        .collect();
    Ok((placements, bowl_model))
}

/// Lets the scene settle, fills `cup` with the water spheres and lets them settle; returns
/// the spheres' names.
pub(crate) fn fill_cup(runner: &mut Runner, cup: &str) -> Result<Vec<String>, TaskError> {
    runner.settle(0.1)?;
    let water = runner.world.add_liquid(
        cup,
        POUR_SPHERES,
        POUR_SPHERE_RADIUS_M,
        runner.seeds.liquid(),
    )?;
    if let Some(r) = runner.controller.recorder() {
        r.add_water(&water, POUR_SPHERE_RADIUS_M, &mut runner.world);
    }
    runner.settle(0.6)?;
    Ok(water)
}

/// The share of `water` inside the simulated `bowl` (the success check: truth).
pub(crate) fn in_bowl(
    runner: &Runner,
    bowl: &str,
    bowl_model: &ObjectModel,
    water: &[String],
) -> Result<f64, TaskError> {
    let world_from_bowl = runner.world.body_pose(bowl)?;
    let mut inside = 0;
    for name in water {
        let p = world_from_bowl.inverse()
            * Point3::from(runner.world.body_pose(name)?.translation.vector);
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
}

/// [`pour`] in its built runner.
fn pour_in(
    runner: &mut Runner,
    cup: &str,
    bowl: &str,
    bowl_model: &ObjectModel,
) -> Result<EpisodeOutcome, TaskError> {
    runner.event(EventLevel::Info, "phase: settle");
    let water = fill_cup(runner, cup)?;
    runner.event(EventLevel::Info, "phase: perceive");
    // An episode that ends at its look ends with the water as it was then.
    let fraction_at_look = in_bowl(runner, bowl, bowl_model, &water)?;
    // The arm rises to the ready pose while the robot perceives.
    let RaisedLook {
        look,
        at_look,
        raised,
    } = runner.look_raising_arm()?;
    let failed_at_look = |failure: String, pose_error: Option<PoseError>| EpisodeOutcome {
        pour_success: Some(false),
        pour_fraction: Some(fraction_at_look),
        failure: Some(failure),
        sim_secs: at_look.time_secs,
        pose_error,
        ..EpisodeOutcome::default()
    };
    let (cup_detection, obstacles) = match look.split(cup) {
        Ok(split) => split,
        Err(failure) => return Ok(failed_at_look(failure, None)),
    };
    let pose_error = Some(runner.pose_error_at(&at_look, cup, &cup_detection)?);
    // Later failures end with the water and the time as they are then.
    let failed = |runner: &Runner, failure: String| -> Result<EpisodeOutcome, TaskError> {
        Ok(EpisodeOutcome {
            pour_fraction: Some(in_bowl(runner, bowl, bowl_model, &water)?),
            sim_secs: runner.world.time_secs(),
            ..failed_at_look(failure, pose_error)
        })
    };
    // The bowl is the detection the task points at as the bowl.
    let bowl_estimate = match look.split(bowl) {
        Ok((detection, _)) => estimate_of(&detection, 1),
        Err(failure) => return Ok(failed_at_look(failure, pose_error)),
    };
    let cup_estimate = estimate_of(&cup_detection, 0);
    raised?;
    let grasp = match runner.plan_grasp(&cup_estimate, category_of(&cup_detection), &obstacles) {
        Ok(g) => g,
        Err(e) => return failed(runner, e.to_string()),
    };
    if let Some(PickFailure { failure, .. }) = runner.pick(cup, &grasp)? {
        return failed(runner, failure);
    }
    // From here on the cup is where the fingers say it is.
    let checked = match runner.check_grasp(&grasp, &cup_estimate)? {
        Ok(checked) => checked,
        Err(e) => {
            return Ok(EpisodeOutcome {
                pick_success: true,
                ..failed(runner, e.to_string())?
            });
        }
    };
    let grasp = checked.grasp;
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
    runner.event(EventLevel::Info, "phase: carry");
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    controller.follow(
        world,
        &CartesianMove::new(grasp.lift, plan.above, &carry)?,
        0.5,
    )?;
    runner.event(EventLevel::Info, "phase: pour");
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    controller.follow(world, &plan.tilt(0.0, plan.tilt_rad, &carry), 2.0)?;
    runner.event(EventLevel::Info, "phase: upright");
    let (world, controller) = (&mut runner.world, &mut runner.controller);
    controller.follow(world, &plan.tilt(plan.tilt_rad, 0.0, &carry), 1.0)?;
    let fraction = in_bowl(runner, bowl, bowl_model, &water)?;
    let pour_success = fraction >= POUR_SUCCESS_FRACTION;
    Ok(EpisodeOutcome {
        pose_error,
        pick_success: true,
        pour_success: Some(pour_success),
        pour_fraction: Some(fraction),
        failure: (!pour_success)
            .then(|| format!("pour: {:.0} % of the water in the bowl", fraction * 100.0)),
        grasp_width_m: Some(checked.width_m),
        in_hand_offset_m: Some(checked.offset_m),
        sim_secs: runner.world.time_secs(),
        ..EpisodeOutcome::default()
    })
}
