//! `clearbench demo reach`: the simulated Fetch moves its gripper through a square of targets.

use std::path::Path;

use clearbench_robot::fetch::{GRIPPER_LINK, READY};
use clearbench_robot::motion::{CartesianMove, MoveLimits};
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::{SimWorld, WorldSpec};
use nalgebra::Translation3;

use crate::{ArmController, TaskError};

/// One reached target.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ReachResult {
    /// Target position, m.
    pub target: [f64; 3],
    /// Distance of the simulated gripper from the target after the move, m.
    pub error_m: f64,
    /// Simulated time of the move, s.
    pub sim_secs: f64,
}

/// Moves the gripper from the ready pose through the corners of a `side_m` square in the
/// vertical plane in front of the robot, back to the start, and reports each error.
pub fn demo_reach(urdf: &Path, side_m: f64) -> Result<Vec<ReachResult>, TaskError> {
    if !side_m.is_finite() || side_m <= 0.0 || side_m > 0.6 {
        return Err(TaskError::Usage(format!(
            "--side {side_m}: expected a size in metres in (0, 0.6]"
        )));
    }
    let doc = UrdfDocument::load(urdf, &PackagePath::with_env([]))?;
    let model = doc.model()?;
    let ready = model.configuration_from_named(READY)?;
    let spec = WorldSpec {
        robot: Some((doc, ready.clone())),
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 0)?;
    let mut controller = ArmController::new(model, ready)?;
    let start = controller.commanded_gripper_pose();
    let h = side_m / 2.0;
    let corners = [(-h, -h), (h, -h), (h, h), (-h, h), (0.0, 0.0)];
    let mut from = start;
    let mut results = Vec::new();
    for (dy, dz) in corners {
        let target = Translation3::new(0.0, dy, dz) * start;
        let motion = CartesianMove::new(from, target, &MoveLimits::default())?;
        let sim_secs = controller.follow(&mut world, &motion, 0.5)?;
        let reached = world.link_pose(GRIPPER_LINK)?;
        let t = target.translation.vector;
        results.push(ReachResult {
            target: [t.x, t.y, t.z],
            error_m: (reached.translation.vector - t).norm(),
            sim_secs,
        });
        from = target;
    }
    Ok(results)
}
