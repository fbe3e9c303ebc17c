//! Scoring TransNet's second stage: 3D IoU at 25/50/75 % and the 5°5 cm, 10°5 cm, 10°10 cm
//! rates per category (the paper's Tables 1–3).

use std::collections::BTreeMap;

use burn::tensor::Device;
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::core::error::PerceptionError;
use crate::core::pose_geometry::{OrientedBox, iou_3d, iou_3d_symmetric, rotation_error_deg};
use crate::data::dataset::CATEGORY_NAMES;
use crate::data::point_cloud::GeneralizedPointCloud;
use crate::data::samples::PoseSample;
use crate::inference::stage2::Stage2;
use crate::models::pose_decode::PoseEstimate;
use crate::models::pose_net::{CATEGORIES, SYMMETRIC};
use crate::models::silhouette::refine_with;

/// The accuracy rates of one category (or of all), percent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseScores {
    /// 3D IoU ≥ 25 %.
    #[serde(rename = "3d25")]
    pub iou25: f64,
    /// 3D IoU ≥ 50 %.
    #[serde(rename = "3d50")]
    pub iou50: f64,
    /// 3D IoU ≥ 75 %.
    #[serde(rename = "3d75")]
    pub iou75: f64,
    /// Rotation error ≤ 5° and translation error ≤ 5 cm.
    #[serde(rename = "5deg5cm")]
    pub deg5cm5: f64,
    /// ≤ 10°, ≤ 5 cm.
    #[serde(rename = "10deg5cm")]
    pub deg10cm5: f64,
    /// ≤ 10°, ≤ 10 cm.
    #[serde(rename = "10deg10cm")]
    pub deg10cm10: f64,
    /// Objects scored.
    pub count: usize,
}

/// One object's errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseError {
    /// 3D IoU of the boxes (symmetric categories turned about z first).
    pub iou: f64,
    /// Rotation error, degrees (the z axes' angle for symmetric categories).
    pub rotation_deg: f64,
    /// Translation error, m.
    pub translation_m: f64,
}

/// The errors of `estimate` against the truth of `sample`.
pub fn pose_error(estimate: &PoseEstimate, sample: &PoseSample) -> PoseError {
    box_pose_error(
        sample.category,
        (&estimate.camera_from_object, estimate.size_m),
        (&sample.camera_from_object, Vector3::from(sample.size_m)),
    )
}

/// The error of an estimated box `(camera_from_object, size_m)` of an object of `category`
/// against its true box: 3D IoU (about the symmetry axis for the symmetric categories), the
/// rotation error (of the symmetry axis alone for those) and the translation error.
pub fn box_pose_error(
    category: usize,
    (est_pose, est_size): (&Isometry3<f64>, Vector3<f64>),
    (true_pose, true_size): (&Isometry3<f64>, Vector3<f64>),
) -> PoseError {
    let symmetric = SYMMETRIC[category];
    let est = OrientedBox {
        world_from_box: *est_pose,
        size_m: est_size,
    };
    let truth = OrientedBox {
        world_from_box: *true_pose,
        size_m: true_size,
    };
    PoseError {
        iou: if symmetric {
            iou_3d_symmetric(&est, &truth)
        } else {
            iou_3d(&est, &truth)
        },
        rotation_deg: rotation_error_deg(&est_pose.rotation, &true_pose.rotation, symmetric),
        translation_m: (est_pose.translation.vector - true_pose.translation.vector).norm(),
    }
}

impl PoseScores {
    /// The rates over `errors`; an object without an estimate counts as a miss.
    pub fn of(errors: &[Option<PoseError>]) -> Self {
        let n = errors.len();
        let rate = |f: &dyn Fn(&PoseError) -> bool| {
            100.0 * errors.iter().flatten().filter(|e| f(e)).count() as f64 / n.max(1) as f64
        };
        Self {
            iou25: rate(&|e| e.iou >= 0.25),
            iou50: rate(&|e| e.iou >= 0.5),
            iou75: rate(&|e| e.iou >= 0.75),
            deg5cm5: rate(&|e| e.rotation_deg <= 5.0 && e.translation_m <= 0.05),
            deg10cm5: rate(&|e| e.rotation_deg <= 10.0 && e.translation_m <= 0.05),
            deg10cm10: rate(&|e| e.rotation_deg <= 10.0 && e.translation_m <= 0.10),
            count: n,
        }
    }
}

/// Scores of a method on a dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseEvaluation {
    /// Per category name, in [`CATEGORY_NAMES`] order (categories without objects left out).
    pub per_category: BTreeMap<String, PoseScores>,
    /// The mean of the categories' rates; `count` is every object.
    pub mean: PoseScores,
    /// Objects without an estimate, with the reason of the first.
    pub failures: usize,
    /// Median translation error, m.
    pub median_translation_m: f64,
    /// Median rotation error, degrees.
    pub median_rotation_deg: f64,
}

/// Scores `stage2` on `samples` (one seeded point sample per object), its estimates refined
/// by their silhouettes where its config is calibrated for it.
pub fn evaluate_pose(
    stage2: &Stage2,
    samples: &[PoseSample],
    seed: u64,
    device: &Device,
) -> Result<PoseEvaluation, PerceptionError> {
    evaluate_pose_per_category(&|_| stage2, samples, &[0; CATEGORIES], true, seed, device)
}

/// [`evaluate_pose`] with one model per category: `stage2_of(category)` estimates the
/// objects seen as that category (the paper's ablation trial 6). The models share their
/// point count. `missed[c]` true objects of category `c` without a sample (not found by the
/// segmentation) count as objects without an estimate. With `refine`, the estimates are
/// refined by their silhouettes ([`refine_with`]) where the model's config
/// is calibrated for it.
pub fn evaluate_pose_per_category<'a>(
    stage2_of: &dyn Fn(usize) -> &'a Stage2,
    samples: &[PoseSample],
    missed: &[usize; CATEGORIES],
    refine: bool,
    seed: u64,
    device: &Device,
) -> Result<PoseEvaluation, PerceptionError> {
    let estimates = estimate_pose_per_category(stage2_of, samples, refine, seed, device)?;
    Ok(score_estimates(samples, &estimates, missed))
}

/// The estimates of [`evaluate_pose_per_category`], one per sample (`None` where the point
/// sampling or the network failed), in the samples' order.
pub fn estimate_pose_per_category<'a>(
    stage2_of: &dyn Fn(usize) -> &'a Stage2,
    samples: &[PoseSample],
    refine: bool,
    seed: u64,
    device: &Device,
) -> Result<Vec<Option<PoseEstimate>>, PerceptionError> {
    let points = stage2_of(0).config.points;
    let mut all: Vec<Option<PoseEstimate>> = Vec::with_capacity(samples.len());
    for (k, chunk) in samples.chunks(64).enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ k as u64);
        let mut clouds = Vec::new();
        let mut index = Vec::new();
        for (j, s) in chunk.iter().enumerate() {
            if let Ok(cloud) =
                GeneralizedPointCloud::sample(&s.input, &s.estimate, points, &mut rng)
            {
                clouds.push(cloud);
                index.push(j);
            }
        }
        let mut chunk_estimates = vec![None; chunk.len()];
        for category in 0..CATEGORIES {
            let of: Vec<usize> = (0..index.len())
                .filter(|&i| chunk[index[i]].seen_as == category)
                .collect();
            if of.is_empty() {
                continue;
            }
            let refs: Vec<&GeneralizedPointCloud> = of.iter().map(|&i| &clouds[i]).collect();
            let model = stage2_of(category);
            let estimates = model.estimate(&refs, &vec![category; of.len()], device)?;
            for (&i, estimate) in of.iter().zip(estimates) {
                if let Ok(e) = estimate {
                    let sample = &chunk[index[i]];
                    chunk_estimates[index[i]] = Some(if refine {
                        refine_with(&model.config, e, &sample.input.silhouette)
                    } else {
                        e
                    });
                }
            }
        }
        all.extend(chunk_estimates);
    }
    Ok(all)
}

/// The scores of `estimates` of `samples` (in their order), `missed[c]` objects of
/// category `c` counting as objects without an estimate.
pub fn score_estimates(
    samples: &[PoseSample],
    estimates: &[Option<PoseEstimate>],
    missed: &[usize; CATEGORIES],
) -> PoseEvaluation {
    let objects: Vec<(usize, Option<PoseError>)> = samples
        .iter()
        .zip(estimates)
        .map(|(s, e)| (s.category, e.as_ref().map(|e| pose_error(e, s))))
        .chain((0..CATEGORIES).flat_map(|c| std::iter::repeat_n((c, None), missed[c])))
        .collect();
    evaluation_of(&objects)
}

/// The scores of `(category, error)` per object, `None` for an object without an estimate:
/// per category, the mean of the categories, the failures and the median errors.
pub fn evaluation_of(objects: &[(usize, Option<PoseError>)]) -> PoseEvaluation {
    let mut per_category = BTreeMap::new();
    let mut sums = PoseScores::default();
    let mut categories = 0;
    for (c, name) in CATEGORY_NAMES.iter().enumerate() {
        let of: Vec<Option<PoseError>> = objects
            .iter()
            .filter(|(category, _)| *category == c)
            .map(|(_, e)| *e)
            .collect();
        if of.is_empty() {
            continue;
        }
        let scores = PoseScores::of(&of);
        sums.iou25 += scores.iou25;
        sums.iou50 += scores.iou50;
        sums.iou75 += scores.iou75;
        sums.deg5cm5 += scores.deg5cm5;
        sums.deg10cm5 += scores.deg10cm5;
        sums.deg10cm10 += scores.deg10cm10;
        categories += 1;
        per_category.insert((*name).to_owned(), scores);
    }
    let k = categories.max(1) as f64;
    let mean = PoseScores {
        iou25: sums.iou25 / k,
        iou50: sums.iou50 / k,
        iou75: sums.iou75 / k,
        deg5cm5: sums.deg5cm5 / k,
        deg10cm5: sums.deg10cm5 / k,
        deg10cm10: sums.deg10cm10 / k,
        count: objects.len(),
    };
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let errors: Vec<&PoseError> = objects.iter().filter_map(|(_, e)| e.as_ref()).collect();
    PoseEvaluation {
        per_category,
        mean,
        failures: objects.len() - errors.len(),
        median_translation_m: median(errors.iter().map(|e| e.translation_m).collect()),
        median_rotation_deg: median(errors.iter().map(|e| e.rotation_deg).collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_count_missing_estimates_as_misses() {
        let good = PoseError {
            iou: 0.8,
            rotation_deg: 3.0,
            translation_m: 0.01,
        };
        let fair = PoseError {
            iou: 0.4,
            rotation_deg: 8.0,
            translation_m: 0.07,
        };
        let s = PoseScores::of(&[Some(good), Some(fair), None, Some(good)]);
        assert_eq!(s.count, 4);
        assert!((s.iou25 - 75.0).abs() < 1e-9);
        assert!((s.iou50 - 50.0).abs() < 1e-9);
        assert!((s.iou75 - 50.0).abs() < 1e-9);
        assert!((s.deg5cm5 - 50.0).abs() < 1e-9);
        assert!((s.deg10cm5 - 50.0).abs() < 1e-9);
        assert!((s.deg10cm10 - 75.0).abs() < 1e-9);
    }
}
