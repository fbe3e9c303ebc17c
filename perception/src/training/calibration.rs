//! What stage 2's config learns from the training split besides the network: the scale
//! priors `s_prior`, the instances' size ranges, and the base-to-rim ratio of the silhouette
//! refinement ([`crate::models::silhouette`]) per category.

use std::collections::BTreeMap;
use std::path::Path;

use burn::config::Config;
use nalgebra::Vector3;

use crate::core::error::PerceptionError;
use crate::core::weights::WeightsPath;
use crate::data::samples::PoseSample;
use crate::models::pose_decode::PoseEstimate;
use crate::models::pose_net::{CATEGORIES, POSE_WEIGHTS, PoseNetConfig};
use crate::models::silhouette::refine;

/// The sizes of the distinct instances of `category` among `samples`, m.
fn instance_sizes(samples: &[PoseSample], category: usize) -> Vec<[f64; 3]> {
    let instances: BTreeMap<&str, [f64; 3]> = samples
        .iter()
        .filter(|s| s.category == category)
        .map(|s| (s.instance.as_str(), s.size_m))
        .collect();
    instances.into_values().collect()
}

/// `s_prior`: the mean scale of each category's distinct instances among `samples`, m
/// (zero for a category without any).
pub fn scale_priors(samples: &[PoseSample]) -> Vec<[f32; 3]> {
    (0..CATEGORIES)
        .map(|c| {
            let sizes = instance_sizes(samples, c);
            let n = sizes.len().max(1) as f64;
            [0, 1, 2].map(|a| (sizes.iter().map(|s| s[a]).sum::<f64>() / n) as f32)
        })
        .collect()
}

/// Per category, the least and greatest width and height of the training instances in
/// `samples`, `[w_min, w_max, h_min, h_max]`, m (see
/// [`PoseNetConfig::silhouette_size_range_m`]); a category without samples gets its whole
/// range open.
pub fn size_ranges(samples: &[PoseSample]) -> Vec<[f32; 4]> {
    (0..CATEGORIES)
        .map(|c| {
            let mut r = [f64::INFINITY, 0.0, f64::INFINITY, 0.0];
            for s in instance_sizes(samples, c) {
                let w = s[0].max(s[1]);
                r = [r[0].min(w), r[1].max(w), r[2].min(s[2]), r[3].max(s[2])];
            }
            if r[1] == 0.0 {
                r = [1e-3, 1e3, 1e-3, 1e3];
            }
            r.map(|x| x as f32)
        })
        .collect()
}

/// The base-to-rim ratios [`calibrate`] tries.
pub const CALIBRATION_RATIOS: [f64; 15] = [
    0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0,
];

/// Samples per category [`calibrate`] reads at most (the first ones).
pub const CALIBRATION_SAMPLES: usize = 1500;

/// Per category, the ratio of [`CALIBRATION_RATIOS`] whose refinement best recovers the true
/// size of `samples` (training views) from their true pose and the category's mean size
/// `priors`: the least median of the width's and the height's relative errors, summed. A
/// category without samples gets 1 (a cylinder). Returns the ratios and their median errors.
pub fn calibrate(samples: &[PoseSample], priors: &[[f32; 3]]) -> (Vec<f32>, Vec<f64>) {
    let mut ratios = Vec::new();
    let mut errors = Vec::new();
    for (category, prior) in priors.iter().enumerate() {
        let of: Vec<&PoseSample> = samples
            .iter()
            .filter(|s| s.category == category)
            .take(CALIBRATION_SAMPLES)
            .collect();
        if of.is_empty() {
            ratios.push(1.0);
            errors.push(f64::NAN);
            continue;
        }
        let scored = CALIBRATION_RATIOS.map(|ratio| {
            let mut e: Vec<f64> = of
                .iter()
                .map(|s| {
                    let start = PoseEstimate {
                        category,
                        camera_from_object: s.camera_from_object,
                        size_m: Vector3::from(prior.map(f64::from)),
                        confidence: [1.0, 1.0],
                    };
                    let fitted = refine(&start, &s.input.silhouette, ratio).unwrap_or(start);
                    (fitted.size_m.x / s.size_m[0] - 1.0).abs()
                        + (fitted.size_m.z / s.size_m[2] - 1.0).abs()
                })
                .collect();
            let k = e.len() / 2;
            let (_, median, _) = e.select_nth_unstable_by(k, f64::total_cmp);
            (ratio, *median)
        });
        let (ratio, error) = scored
            .into_iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((1.0, f64::NAN));
        ratios.push(ratio as f32);
        errors.push(error);
    }
    (ratios, errors)
}

/// Calibrates the silhouette refinement of the stage-2 weights in `dir` on `samples` (training
/// views) with [`calibrate`] and the weights' own `s_prior`, and rewrites their config (through
/// a temporary file; the weights file is not touched). Returns the ratios and their median
/// size errors per category.
pub fn calibrate_stage2(
    dir: &Path,
    samples: &[PoseSample],
) -> Result<(Vec<f32>, Vec<f64>), PerceptionError> {
    let weights = WeightsPath::new(dir, POSE_WEIGHTS);
    let path = weights.config();
    if !path.is_file() {
        return Err(PerceptionError::Io {
            path,
            source: std::io::ErrorKind::NotFound.into(),
        });
    }
    let mut config = PoseNetConfig::load(&path).map_err(|e| PerceptionError::Format {
        path: path.clone(),
        reason: format!("not a stage-2 config: {e}"),
    })?;
    let (ratios, errors) = calibrate(samples, &config.scale_prior_m);
    config.silhouette_base_ratio = Some(ratios.clone());
    config.silhouette_size_range_m = Some(size_ranges(samples));
    weights.save_config(&config)?;
    Ok((ratios, errors))
}
