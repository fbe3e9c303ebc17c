//! Where an episode's objects stand: the regions of both tasks, sampled with the world's
//! placement sampler ([`clearbench_sim::layout`]).

use clearbench_sim::layout::{KeepClear, Layout, Region};
use clearbench_sim::objects::ObjectModel;
use nalgebra::Isometry3;
use rand::Rng;

/// Where pick-and-place targets go on the table: within the Fetch's reach, clear of the
/// table edge for the forearm.
pub const PICK_REGION_M: Region = [0.68, 0.85, -0.25, 0.25];

/// Where pick-and-place distractors go: anywhere on the table's near half.
pub const DISTRACTOR_REGION_M: Region = [0.64, 0.95, -0.4, 0.4];

/// Where a pour's cup stands: on the robot's left.
pub const CUP_REGION_M: Region = [0.70, 0.80, 0.05, 0.22];

/// Where a pour's bowl stands: on the robot's right.
pub const BOWL_REGION_M: Region = [0.70, 0.80, -0.22, -0.12];

/// Rejection-sampling draws per object.
const TRIES: usize = 500;

/// Upright poses at random yaw of `objects` (each in its region, in order), drawn from `rng`
/// with the world's sampler: no two closer than their radii plus `gap_m`, and every object
/// but the first clear of `keep_clear`.
pub fn upright_layout(
    objects: &[(&ObjectModel, Region)],
    table_z: f64,
    gap_m: f64,
    keep_clear: Option<KeepClear>,
    rng: &mut impl Rng,
) -> Vec<Isometry3<f64>> {
    let mut layout = Layout::new(table_z, gap_m, TRIES);
    objects
        .iter()
        .enumerate()
        .map(|(k, (model, region))| layout.place(model, *region, keep_clear.filter(|_| k > 0), rng))
        .collect()
}
