//! `clearbench simulate`: the Fetch, a table and objects, stepped headless.

use std::path::PathBuf;
use std::time::Instant;

use clearbench_robot::fetch::TUCK;
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::objects::{Split, all_instances};
use clearbench_sim::{ObjectPlacement, SimWorld, TIMESTEP_SECS, WorldSpec};

use crate::TaskError;

/// Options of a headless simulation run.
#[derive(Clone, Debug)]
pub struct SimulateOptions {
    /// The robot's URDF (default: clearbench's Fetch).
    pub urdf: PathBuf,
    /// Extra package search directories.
    pub package_dirs: Vec<PathBuf>,
    /// Joint values of the start configuration (others at 0); empty for the Fetch tuck pose when the
    /// robot is a Fetch.
    pub joint_values: Vec<(String, f64)>,
    /// Simulated seconds (default 5).
    pub seconds: f64,
    /// Seed for object choice and placement (default 0).
    pub seed: u64,
    /// Number of objects on the table, 0–3 (default 3).
    pub objects: usize,
    /// Which split the objects come from (default test).
    pub split: Split,
}

/// The summary of a run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SimulateReport {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub sim_secs: f64,
    /// Wall time of the stepping, s.
    pub wall_secs: f64,
    /// Mean wall time per physics step, µs.
    pub step_micros: f64,
    /// Final pose per object: `[x, y, z]` m and tilt from upright, degrees.
    pub objects: Vec<(String, [f64; 3], f64)>,
    /// Loader warnings.
    pub warnings: Vec<String>,
}

/// The default robot description, clearbench's Fetch in the assets folder of
/// [`crate::assets_dir`].
pub fn default_fetch_urdf() -> PathBuf {
    crate::assets::asset(crate::assets::FETCH_URDF)
}

/// Builds the scene and steps it for `options.seconds`.
pub fn simulate(options: &SimulateOptions) -> Result<SimulateReport, TaskError> {
    if !options.seconds.is_finite() || options.seconds < 0.0 {
        return Err(TaskError::Usage(format!(
            "--seconds {}: expected a non-negative number",
            options.seconds
        )));
    }
    if options.objects > 3 {
        return Err(TaskError::Usage(format!(
            "--objects {}: the scene holds 0 to 3 objects",
            options.objects
        )));
    }
    let packages = PackagePath::with_env(options.package_dirs.iter().cloned());
    let doc = UrdfDocument::load(&options.urdf, &packages)?;
    let mut warnings: Vec<String> = doc.warnings.iter().map(ToString::to_string).collect();
    let model = doc.model()?;
    let is_fetch = TUCK.iter().all(|(name, _)| model.dof_of(name).is_ok());
    let q0 = if options.joint_values.is_empty() && is_fetch {
        model.configuration_from_named(TUCK)?
    } else {
        model
            .configuration_from_named(options.joint_values.iter().map(|(n, v)| (n.as_str(), *v)))?
    };
    // Deterministic choice: one instance per category in turn, rotated by the seed.
    let candidates: Vec<_> = all_instances()
        .into_iter()
        .filter(|o| o.split == options.split)
        .collect();
    let objects = (0..options.objects)
        .map(|k| {
            let index =
                (options.seed as usize).wrapping_mul(7).wrapping_add(k * 5) % candidates.len();
            ObjectPlacement {
                instance: candidates[index].name.clone(),
                world_from_object: None,
            }
        })
        .collect::<Vec<_>>();
    let mut unique = objects.clone();
    unique.dedup_by(|a, b| a.instance == b.instance);
    let spec = WorldSpec {
        robot: Some((doc, q0)),
        objects: unique,
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, options.seed)?;
    if let Some(robot) = world.robot() {
        warnings.extend(robot.warnings.iter().cloned());
    }
    let steps = (options.seconds / TIMESTEP_SECS).round() as u64;
    let start = Instant::now();
    for _ in 0..steps {
        world.step();
    }
    let wall_secs = start.elapsed().as_secs_f64();
    let objects = world
        .objects()
        .keys()
        .map(|name| {
            let pose = world.body_pose(name)?;
            let up = pose.rotation * nalgebra::Vector3::z();
            let p = pose.translation.vector;
            Ok((
                name.clone(),
                [p.x, p.y, p.z],
                up.angle(&nalgebra::Vector3::z()).to_degrees(),
            ))
        })
        .collect::<Result<Vec<_>, TaskError>>()?;
    Ok(SimulateReport {
        steps,
        sim_secs: world.time_secs(),
        wall_secs,
        step_micros: if steps > 0 {
            wall_secs * 1e6 / steps as f64
        } else {
            0.0
        },
        objects,
        warnings,
    })
}
