//! TransNet on one RGB-D image: each masked object's patch through stage 1, its generalized
//! point cloud through stage 2.
//!
//! Each estimate is refined by the object's silhouette where stage 2's config is calibrated for
//! it ([`crate::models::silhouette`]).
//!
//! Objects come from the image's annotations (ids, categories and 2D boxes, with the masks in
//! `instance`): the ground-truth masks of the paper's pose tables. An object that cannot be
//! estimated (an empty mask, too few pixels, no valid depth near it) gets its reason instead
//! of an estimate; nothing here panics on such input.

use std::path::Path;

use burn::tensor::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::core::error::PerceptionError;
use crate::data::dataset::RgbdImage;
use crate::data::patch::Patch;
use crate::data::point_cloud::GeneralizedPointCloud;
use crate::data::stage1_input::Stage1Input;
use crate::inference::stage1::{Stage1, load_consistency};
use crate::inference::stage2::{Stage2, load_stage2};
use crate::models::pose_decode::PoseEstimate;
use crate::models::silhouette::refine_with;

/// Both stages, ready for inference.
#[derive(Debug)]
pub struct TransNet {
    /// Depth completion and normals.
    pub stage1: Stage1,
    /// Pose and scale.
    pub stage2: Stage2,
}

/// One object's outcome.
#[derive(Debug)]
pub struct ObjectEstimate {
    /// Its id in the image's instance mask.
    pub id: u8,
    /// The estimate, or why there is none.
    pub estimate: Result<PoseEstimate, PerceptionError>,
}

impl TransNet {
    /// Stage 1 from `stage1` (`consistency.*`) and stage 2 from `stage2` (`pose.*`).
    pub fn load(stage1: &Path, stage2: &Path, device: &Device) -> Result<Self, PerceptionError> {
        Ok(Self {
            stage1: load_consistency(stage1, device)?,
            stage2: load_stage2(stage2, device)?,
        })
    }

    /// Estimates every annotated object of `image`; `seed` draws the point samples.
    pub fn estimate_image(
        &self,
        image: &RgbdImage,
        device: &Device,
        seed: u64,
    ) -> Result<Vec<ObjectEstimate>, PerceptionError> {
        let size = self.stage1.config.patch_size;
        let mut results: Vec<ObjectEstimate> = Vec::new();
        let mut ready: Vec<(usize, Stage1Input, usize)> = Vec::new();
        for object in &image.meta.objects {
            let prepared = object.category_index().and_then(|category| {
                let patch = Patch::of_object(image, object.id, size)?;
                Ok((Stage1Input::from_patch(&patch)?, category))
            });
            // Prepared objects wait for the batch below to fill in their estimate.
            let estimate = match prepared {
                Ok((input, category)) => {
                    ready.push((results.len(), input, category));
                    Err(PerceptionError::Invalid(format!(
                        "object {}: not estimated",
                        object.id
                    )))
                }
                Err(e) => Err(e),
            };
            results.push(ObjectEstimate {
                id: object.id,
                estimate,
            });
        }
        if ready.is_empty() {
            return Ok(results);
        }
        let inputs: Vec<&Stage1Input> = ready.iter().map(|r| &r.1).collect();
        let estimates = self.stage1.estimate(&inputs, device)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let points = self.stage2.config.points;
        let mut clouds = Vec::new();
        for ((slot, input, category), estimate) in ready.iter().zip(&estimates) {
            match GeneralizedPointCloud::sample(input, estimate, points, &mut rng) {
                Ok(cloud) => clouds.push((*slot, cloud, *category, &input.silhouette)),
                Err(e) => results[*slot].estimate = Err(e),
            }
        }
        let refs: Vec<&GeneralizedPointCloud> = clouds.iter().map(|c| &c.1).collect();
        let categories: Vec<usize> = clouds.iter().map(|c| c.2).collect();
        let poses = self.stage2.estimate(&refs, &categories, device)?;
        for ((slot, _, _, silhouette), pose) in clouds.iter().zip(poses) {
            results[*slot].estimate = pose.map(|e| refine_with(&self.stage2.config, e, silhouette));
        }
        Ok(results)
    }
}
