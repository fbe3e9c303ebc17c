//! Per-object pose predictions in one file format: written from TransNet's evaluation, and
//! anyone's scored against a dataset with the same metrics as Tables 1–3.
//!
//! The format (`clearbench-pose-predictions`, version 1) is JSON:
//!
//! ```json
//! { "format": "clearbench-pose-predictions", "version": 1,
//!   "predictions": [ { "image": 0, "object": 2, "category": "water_cup", "score": 1.0,
//!                      "camera_from_object": [[r00, r01, r02, tx], ..., [0, 0, 0, 1]],
//!                      "size": [x, y, z] } ] }
//! ```
//!
//! One record per object, keyed by the image's index in the dataset and the object's id in
//! its `instance.png` (as `meta.json`'s objects). The pose is NOCS-style: a row-major 4×4
//! `camera_from_object` in metres, the object's canonical frame having its origin at the box
//! centre and z along the symmetry axis, in the camera's optical frame (x right, y down,
//! z forward), with the box's 3D `size` in metres. Category-level methods estimate a scale,
//! which BOP's CSV has no column for, and BOP puts the translation in millimetres; keying
//! by object id instead of matching by category and IoU (as NOCS's evaluation does) scores
//! each estimate against the object it was made for, as `eval-pose` does.
//!
//! Scoring takes every object of the dataset with at least [`MIN_VISIBLE_PIXELS`]; one
//! without a prediction counts as a miss, and predictions of other objects are ignored.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use crate::core::error::PerceptionError;
use crate::core::pose_geometry::rigid_transform;
use crate::data::dataset::{CATEGORY_NAMES, DatasetInfo, ImageMeta, read_json};
use crate::data::samples::{MIN_VISIBLE_PIXELS, PoseSample};
use crate::evaluation::pose::{PoseEvaluation, box_pose_error, evaluation_of};
use crate::models::pose_decode::PoseEstimate;

/// The `format` of a predictions file.
pub const PREDICTIONS_FORMAT: &str = "clearbench-pose-predictions";

/// Its `version`.
pub const PREDICTIONS_VERSION: u32 = 1;

/// One object's predicted pose and size (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PosePrediction {
    /// The image's index in the dataset.
    pub image: usize,
    /// The object's id in the image's `instance.png`.
    pub object: u8,
    /// The category the method saw (informative: scoring uses the true one).
    pub category: String,
    /// Confidence in [0, 1].
    pub score: f32,
    /// Row-major 4×4 pose of the object in the camera's optical frame, m.
    pub camera_from_object: [[f64; 4]; 4],
    /// The box's size `[x, y, z]`, m.
    pub size: [f64; 3],
}

/// A predictions file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictionsFile {
    /// [`PREDICTIONS_FORMAT`].
    pub format: String,
    /// [`PREDICTIONS_VERSION`].
    pub version: u32,
    /// The predictions.
    pub predictions: Vec<PosePrediction>,
}

impl PredictionsFile {
    /// The estimates of `samples` (in their order; `None` left out) as a file.
    pub fn of_estimates(samples: &[PoseSample], estimates: &[Option<PoseEstimate>]) -> Self {
        let predictions = samples
            .iter()
            .zip(estimates)
            .filter_map(|(s, e)| {
                let e = e.as_ref()?;
                let m = e.camera_from_object.to_homogeneous();
                Some(PosePrediction {
                    image: s.image,
                    object: s.object_id,
                    category: CATEGORY_NAMES
                        .get(s.seen_as)
                        .copied()
                        .unwrap_or("unknown")
                        .to_owned(),
                    score: 1.0,
                    camera_from_object: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
                    size: [e.size_m.x, e.size_m.y, e.size_m.z],
                })
            })
            .collect();
        Self {
            format: PREDICTIONS_FORMAT.to_owned(),
            version: PREDICTIONS_VERSION,
            predictions,
        }
    }

    /// Reads and checks the file at `path`: its format and version, one prediction per
    /// object, finite rigid poses and positive sizes.
    pub fn read(path: &Path) -> Result<Self, PerceptionError> {
        let bad = |reason: String| PerceptionError::Format {
            path: path.to_path_buf(),
            reason,
        };
        let file: Self = read_json(path)?;
        if file.format != PREDICTIONS_FORMAT || file.version != PREDICTIONS_VERSION {
            return Err(bad(format!(
                "format {} version {}, expected {PREDICTIONS_FORMAT} version {PREDICTIONS_VERSION}",
                file.format, file.version
            )));
        }
        let mut seen = BTreeMap::new();
        for (k, p) in file.predictions.iter().enumerate() {
            if let Some(first) = seen.insert((p.image, p.object), k) {
                return Err(bad(format!(
                    "predictions {first} and {k} are both of image {} object {}",
                    p.image, p.object
                )));
            }
            pose_of(p).map_err(|why| bad(format!("prediction {k}: {why}")))?;
        }
        Ok(file)
    }

    /// Writes the file to `path`.
    pub fn write(&self, path: &Path) -> Result<(), PerceptionError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| PerceptionError::Format {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        fs::write(path, text).map_err(|source| PerceptionError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The pose and size of `p`; fails unless finite and rigid (within 1e-6) with sizes > 0.
fn pose_of(p: &PosePrediction) -> Result<(Isometry3<f64>, Vector3<f64>), String> {
    if p.size.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(format!("size {:?}: expected finite sizes > 0 m", p.size));
    }
    let pose = rigid_transform(&p.camera_from_object)
        .map_err(|why| format!("camera_from_object is {why}"))?;
    Ok((pose, Vector3::from(p.size)))
}

/// Scores `file` against the dataset at `data` (see the module docs).
pub fn score_predictions(
    data: &Path,
    file: &PredictionsFile,
) -> Result<PoseEvaluation, PerceptionError> {
    let info = DatasetInfo::read(data)?;
    let by_key: BTreeMap<(usize, u8), &PosePrediction> = file
        .predictions
        .iter()
        .map(|p| ((p.image, p.object), p))
        .collect();
    let mut objects = Vec::new();
    for index in 0..info.images {
        let meta = ImageMeta::read(&DatasetInfo::image_dir(data, index))?;
        for o in meta
            .objects
            .iter()
            .filter(|o| o.visible_pixels >= MIN_VISIBLE_PIXELS)
        {
            let category = o.category_index()?;
            let error = match by_key.get(&(index, o.id)) {
                None => None,
                Some(p) => {
                    let (pose, size) = pose_of(p).map_err(PerceptionError::Invalid)?;
                    let truth = o.camera_from_object.isometry();
                    Some(box_pose_error(
                        category,
                        (&pose, size),
                        (&truth, Vector3::from(o.scale)),
                    ))
                }
            };
            objects.push((category, error));
        }
    }
    Ok(evaluation_of(&objects))
}
