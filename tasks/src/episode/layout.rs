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

#[cfg(test)]
mod tests {
    use clearbench_sim::objects::{Category, Split, library};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn objects_stand_upright_in_their_regions_apart_and_seeded() {
        let models: Vec<ObjectModel> = library()
            .iter()
            .filter(|o| o.split == Split::Test && o.category != Category::Bowl)
            .take(3)
            .map(ObjectModel::new)
            .collect();
        let regions = [PICK_REGION_M, DISTRACTOR_REGION_M, DISTRACTOR_REGION_M];
        let objects: Vec<(&ObjectModel, Region)> = models.iter().zip(regions).collect();
        let (table_z, gap_m) = (0.72, 0.08);
        let kept: KeepClear = ([0.75, -0.15], 0.1);
        let radius = |m: &ObjectModel| m.size()[0].max(m.size()[1]) / 2.0;
        for seed in 0..40 {
            let draw = |seed| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                upright_layout(&objects, table_z, gap_m, Some(kept), &mut rng)
            };
            let poses = draw(seed);
            assert_eq!(
                poses,
                draw(seed),
                "seed {seed}: the same seed, the same layout"
            );
            for (k, ((model, [x0, x1, y0, y1]), pose)) in objects.iter().zip(&poses).enumerate() {
                let p = pose.translation.vector;
                assert!(
                    (*x0..=*x1).contains(&p.x) && (*y0..=*y1).contains(&p.y),
                    "{p:?}"
                );
                let base = p.z - model.size()[2] / 2.0;
                assert!(
                    (base - table_z - 0.001).abs() < 1e-9,
                    "standing on the table"
                );
                let up = pose.rotation * nalgebra::Vector3::z();
                assert!((up.z - 1.0).abs() < 1e-12, "upright");
                if k > 0 {
                    let ([cx, cy], r) = kept;
                    let away = ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt();
                    assert!(
                        away > r + radius(model),
                        "seed {seed}: object {k} in the kept disc"
                    );
                }
                for (j, other) in poses.iter().enumerate().take(k) {
                    let d = (other.translation.vector - p).xy().norm();
                    let clear = radius(objects[j].0) + radius(model) + gap_m;
                    assert!(d > clear, "seed {seed}: objects {j} and {k} {d} m apart");
                }
            }
        }
        let mut a = ChaCha8Rng::seed_from_u64(1);
        let mut b = ChaCha8Rng::seed_from_u64(2);
        assert_ne!(
            upright_layout(&objects, table_z, gap_m, None, &mut a),
            upright_layout(&objects, table_z, gap_m, None, &mut b)
        );
    }
}
