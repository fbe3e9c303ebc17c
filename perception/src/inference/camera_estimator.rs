//! TransNet (or the baseline) as an [`Estimator`]: the learned segmentation finds the objects
//! in the observation, and both stages estimate each one's pose and size.
//!
//! Everything a detection holds comes from the networks: the mask and category from the
//! segmentation, the pose and size from stages 1 and 2, placed in the world by the
//! observation's `world_from_camera` (the robot's belief). A found object whose pose cannot be
//! estimated (too few pixels, no valid depth) gives no detection.

use burn::tensor::Device;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::core::error::PerceptionError;
use crate::data::dataset::RgbdImage;
use crate::data::observation::{Detection, Estimator, Mask, Observation};
use crate::inference::segmentation::masks::{InstanceMask, Segmentation};
use crate::inference::segmentation::matching::predicted_image;
use crate::inference::segmentation::segmenter::Segmenter;
use crate::inference::transnet::TransNet;

/// TransNet's stages behind a segmenter, with the seed of its point samples.
#[derive(Debug)]
pub struct CameraEstimator<'a> {
    name: String,
    net: &'a TransNet,
    segmenter: &'a Segmenter,
    device: Device,
    seed: u64,
    looks: u64,
}

impl<'a> CameraEstimator<'a> {
    /// `net` on the masks of `segmenter`, called `name`; look `k`'s point samples are drawn
    /// from stream `k` of `seed`.
    pub fn new(
        name: impl Into<String>,
        net: &'a TransNet,
        segmenter: &'a Segmenter,
        device: Device,
        seed: u64,
    ) -> Self {
        Self {
            name: name.into(),
            net,
            segmenter,
            device,
            seed,
            looks: 0,
        }
    }

    /// The detections of `observation` with its objects cut out by `segmentation` (the
    /// network's, or given, e.g. true masks for a diagnostic run).
    pub fn detect_in(
        &mut self,
        observation: &Observation,
        segmentation: &Segmentation,
    ) -> Result<Vec<Detection>, PerceptionError> {
        observation.check()?;
        self.estimate(observation, &observation.to_image(), segmentation)
    }

    /// [`detect_in`](Self::detect_in) with the checked observation's `image` already made.
    fn estimate(
        &mut self,
        observation: &Observation,
        image: &RgbdImage,
        segmentation: &Segmentation,
    ) -> Result<Vec<Detection>, PerceptionError> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(self.looks);
        self.looks += 1;
        let image = predicted_image(image, segmentation);
        let results = self
            .net
            .estimate_image(&image, &self.device, rng.next_u64())?;
        let mut detections = Vec::new();
        for result in results {
            let found = segmentation.instances.iter().find(|m| m.id == result.id);
            let (Some(found), Ok(estimate)) = (found, result.estimate) else {
                continue;
            };
            let size = estimate.size_m;
            let detection = Detection {
                category: found.category,
                score: found.score,
                mask: Mask::of_id(observation.width_px, &segmentation.instance, found.id),
                world_from_object: observation.world_from_camera * estimate.camera_from_object,
                size_m: [size.x, size.y, size.z],
            };
            if detection.check().is_ok() {
                detections.push(detection);
            }
        }
        Ok(detections)
    }
}

impl Estimator for CameraEstimator<'_> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn detect(&mut self, observation: &Observation) -> Result<Vec<Detection>, PerceptionError> {
        observation.check()?;
        let image = observation.to_image();
        let segmentation = self.segmenter.segment(&image, &self.device)?;
        self.estimate(observation, &image, &segmentation)
    }
}

/// A segmentation from an instance-id image and each id's category index (score 1): how
/// known masks enter [`CameraEstimator::detect_in`].
pub fn segmentation_of_ids(width: usize, instance: Vec<u8>, ids: &[(u8, usize)]) -> Segmentation {
    let mut instances: Vec<InstanceMask> = ids
        .iter()
        .map(|&(id, category)| InstanceMask {
            id,
            category,
            score: 1.0,
            pixels: 0,
            bbox: [u32::MAX, u32::MAX, 0, 0],
        })
        .collect();
    for (p, &id) in instance.iter().enumerate() {
        let Some(m) = instances.iter_mut().find(|m| m.id == id && id != 0) else {
            continue;
        };
        let (x, y) = ((p % width.max(1)) as u32, (p / width.max(1)) as u32);
        m.pixels += 1;
        m.bbox = [
            m.bbox[0].min(x),
            m.bbox[1].min(y),
            m.bbox[2].max(x),
            m.bbox[3].max(y),
        ];
    }
    instances.retain(|m| m.pixels > 0);
    Segmentation {
        width,
        instance,
        instances,
    }
}
