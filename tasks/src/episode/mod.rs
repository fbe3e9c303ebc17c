//! The benchmark's episodes: pick-and-place, and pouring from a cup filled with water spheres
//! into a bowl. Both look once with the head camera, take the detection the task points at as
//! the object, plan a side grasp from it among the other detections, pick, and then either
//! put the object down upright at a target or tilt it over the bowl.
//!
//! - [`perceive`]: the pose sources, observations and detections, pointing at the target;
//! - [`runner`]: the world, controller, camera and source of one episode, the shared phases;
//! - [`pick_place`] and [`pour`]: the two tasks;
//! - [`layout`]: where the objects stand; [`seeds`]: the episode's named random streams.

mod layout;
pub(crate) mod perceive;
mod pick_place;
mod pour;
mod runner;
mod seeds;

use std::path::Path;
use std::sync::Mutex;

use clearbench_sim::render::{DepthProfile, Renderer};

pub use perceive::{ExternalEstimator, LookOracle, ORACLE_MIN_PIXELS, PoseSource, TARGET_IOU};
pub use pick_place::pick_and_place;
pub use pour::{POUR_SPHERE_RADIUS_M, POUR_SPHERES, POUR_SUCCESS_FRACTION, pour};
pub use seeds::EpisodeSeeds;

pub(crate) use pick_place::{pick_place_scene, place_check};
pub(crate) use pour::{fill_cup, in_bowl, pour_scene};
pub(crate) use runner::{Runner, lift_check};

use clearbench_sim::PhysicsProfile;
use clearbench_sim::objects::{ObjectModel, find_object};

use crate::record::EpisodeLog;
use crate::{CalibrationError, TaskError};

/// How far the target's estimate was from the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseError {
    /// Translation error, m.
    pub translation_m: f64,
    /// Error of the symmetry axis, degrees.
    pub rotation_deg: f64,
    /// Largest relative scale error.
    pub scale_rel: f64,
}

/// The outcome of one episode, of either task.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeOutcome {
    /// The target's estimate error; `None` when no detection was the target.
    pub pose_error: Option<PoseError>,
    /// The object was ≥ 5 cm above the table and still held after 1 s.
    pub pick_success: bool,
    /// Pick-and-place: the object rests upright (< 10°) within 3 cm of the target, released.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place_success: Option<bool>,
    /// Pouring: at least [`POUR_SUCCESS_FRACTION`] of the water ended in the bowl.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pour_success: Option<bool>,
    /// Pouring: share of the water spheres inside the bowl at the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pour_fraction: Option<f64>,
    /// Pick-and-place: final distance of the object from the place target, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place_error_m: Option<f64>,
    /// Distance between the finger faces after the pick, m: the robot's grasp check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_width_m: Option<f64>,
    /// Where the fingers centre the held object along the gripper's y, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_hand_offset_m: Option<f64>,
    /// Final tilt of the object, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_deg: Option<f64>,
    /// Why the episode stopped short, if it did.
    pub failure: Option<String>,
    /// Simulated time, s.
    pub sim_secs: f64,
    /// Where the episode's wall time went, when it was profiled ([`EpisodeLog::profile`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<EpisodeProfile>,
}

/// Where one episode's wall time went: the physics by stage, the head camera's looks
/// (rendering and the pose source), and the rest (control, IK, recording).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeProfile {
    /// From building the world to the outcome, ms.
    pub wall_ms: f64,
    /// The looks: rendering the frame and the pose source's estimate, ms.
    pub looks_ms: f64,
    /// Of the looks, rendering the frame (the render scene gathered or moved, then traced),
    /// ms; the rest of them is the pose source's estimate, and the look's log when one is
    /// written.
    #[serde(default)]
    pub look_frames_ms: f64,
    /// The physics steps by stage.
    pub physics: PhysicsProfile,
}

impl EpisodeProfile {
    /// The profile as text: the split of the wall time, then the physics stages' table.
    pub fn report(&self, sim_secs: f64) -> String {
        let physics_ms = self.physics.motors_ms + self.physics.step_ms;
        let rest_ms = (self.wall_ms - physics_ms - self.looks_ms).max(0.0);
        let share = |ms: f64| 100.0 * ms / self.wall_ms.max(f64::MIN_POSITIVE);
        format!(
            "{:.2} s of wall time for {sim_secs:.1} s simulated ({:.1}x real time): \
             physics {:.0} ms ({:.1} %), looks {:.0} ms ({:.1} %: the frames {:.0} ms, \
             the pose source and logging {:.0} ms), control, IK and logging {:.0} ms ({:.1} %)\n{}",
            self.wall_ms / 1e3,
            sim_secs / (self.wall_ms / 1e3).max(f64::MIN_POSITIVE),
            physics_ms,
            share(physics_ms),
            self.looks_ms,
            share(self.looks_ms),
            self.look_frames_ms,
            self.looks_ms - self.look_frames_ms,
            rest_ms,
            share(rest_ms),
            self.physics.table()
        )
    }
}

impl EpisodeOutcome {
    /// Whether the second stage (place or pour) succeeded.
    pub fn stage_success(&self) -> bool {
        self.place_success.or(self.pour_success).unwrap_or(false)
    }
}

/// How an episode runs: where its detections come from, the camera's calibration error, its
/// budget and its log.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeRun<'a> {
    /// Where the robot's detections come from.
    pub pose_source: &'a PoseSource,
    /// The estimator of [`PoseSource::External`].
    pub external: Option<&'a dyn ExternalEstimator>,
    /// The head camera's calibration error, drawn from the episode's seed.
    pub calibration_error: CalibrationError,
    /// Simulated time after which the episode fails with [`TaskError::Timeout`], s.
    pub budget_secs: f64,
    /// Where the episode is logged.
    pub log: &'a EpisodeLog,
    /// The head camera's depth sensor (default `l515`). TransNet and the baseline use the
    /// stage-1, segmentation and TransNet's stage-2 weights trained for it
    /// ([`crate::stage1_weights_for`], [`crate::segmentation_weights_for`],
    /// [`crate::pose_weights_for`]) unless the three fields below name others.
    pub sensor: DepthProfile,
    /// Stage-1 weights to use instead of the sensor's (a cross-sensor test).
    pub stage1_weights: Option<&'a Path>,
    /// Segmentation weights to use instead of the sensor's.
    pub segmentation_weights: Option<&'a Path>,
    /// Stage-2 weights of the camera source (TransNet's or the baseline's) to use instead of
    /// the shipped ones.
    pub pose_weights: Option<&'a Path>,
    /// The head camera's renderer, for a worker that runs episode after episode: its frame
    /// buffers then outlive one episode instead of being allocated, and faulted in, at every
    /// episode's look. `None`: the episode makes its own. The frames are the same either way.
    pub renderer: Option<&'a Mutex<Renderer>>,
}

impl<'a> EpisodeRun<'a> {
    /// `pose_source` with the default calibration error, a 60 s budget and no log.
    pub fn new(pose_source: &'a PoseSource) -> Self {
        Self {
            pose_source,
            external: None,
            calibration_error: CalibrationError::default(),
            budget_secs: 60.0,
            log: &NO_LOG,
            sensor: DepthProfile::L515,
            stage1_weights: None,
            segmentation_weights: None,
            pose_weights: None,
            renderer: None,
        }
    }

    /// Fails on a budget that is not finite and positive, or bad source options.
    pub fn check(&self) -> Result<(), TaskError> {
        if !(self.budget_secs.is_finite() && self.budget_secs > 0.0) {
            return Err(TaskError::Usage(format!(
                "--budget-secs {}: expected a finite number of seconds > 0",
                self.budget_secs
            )));
        }
        if *self.pose_source == PoseSource::External && self.external.is_none() {
            return Err(TaskError::Usage(
                "the external pose source needs an estimator".into(),
            ));
        }
        self.pose_source.check()
    }
}

static NO_LOG: EpisodeLog = EpisodeLog {
    mcap: None,
    rrd: None,
    viewer: false,
    profile: false,
};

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

#[cfg(test)]
mod tests {
    use super::EpisodeProfile;
    use clearbench_sim::PhysicsProfile;

    #[test]
    fn the_profile_splits_the_wall_time_and_the_looks() {
        let profile = EpisodeProfile {
            wall_ms: 1000.0,
            looks_ms: 150.0,
            look_frames_ms: 60.0,
            physics: PhysicsProfile {
                steps: 100,
                motors_ms: 10.0,
                step_ms: 790.0,
                ..Default::default()
            },
        };
        let report = profile.report(20.0);
        assert!(
            report.starts_with(
                "1.00 s of wall time for 20.0 s simulated (20.0x real time): physics 800 ms \
                 (80.0 %), looks 150 ms (15.0 %: the frames 60 ms, the pose source and \
                 logging 90 ms), \
                 control, IK and logging 50 ms (5.0 %)\n100 physics steps"
            ),
            "{report}"
        );
        // A profile written before the frames were timed reads as all pose source.
        let Ok(old) = serde_json::from_str::<EpisodeProfile>(
            r#"{"wall_ms": 10.0, "looks_ms": 4.0, "physics": {"steps": 1, "motors_ms": 0.0,
                "step_ms": 5.0, "user_changes_ms": 0.0, "broad_phase_ms": 0.0,
                "narrow_phase_ms": 0.0, "islands_ms": 0.0, "solver_ms": 0.0, "ccd_ms": 0.0,
                "update_ms": 0.0, "contact_pairs": 0, "contact_points": 0, "constraints": 0}}"#,
        ) else {
            panic!("an older profile must still read");
        };
        assert_eq!(old.look_frames_ms, 0.0);
        assert!(
            old.report(1.0)
                .contains("the frames 0 ms, the pose source and logging 4 ms")
        );
    }
}
