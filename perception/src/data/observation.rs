//! The one interface between a camera and a robot's decisions: an [`Observation`] goes into
//! an [`Estimator`], [`Detection`]s come out.
//!
//! Everything here is what a real robot has: the image its sensor returned, the intrinsics,
//! where it believes its camera is (its calibration, not the truth) and the time. A detection
//! is what an estimator claims about one object: its category, a confidence, its mask in the
//! image, its pose in the world and its 3D size. Nothing else reaches a planner.

use nalgebra::Isometry3;

use crate::core::error::PerceptionError;
use crate::data::dataset::{CATEGORY_NAMES, ImageMeta, Pose, RgbdImage};

/// One look of an RGB-D camera.
///
/// # Shapes
/// `rgb` and `depth_m` hold `width_px * height_px` pixels, row-major from the top left.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// When the image was taken, s.
    pub time_secs: f64,
    /// Image width, px.
    pub width_px: u32,
    /// Image height, px.
    pub height_px: u32,
    /// Pinhole intrinsics `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, px.
    pub k: [[f64; 3]; 3],
    /// The camera's pose as the robot believes it (calibration error included).
    pub world_from_camera: Isometry3<f64>,
    /// Colour per pixel.
    pub rgb: Vec<[u8; 3]>,
    /// The sensor's raw depth along the optical axis per pixel, m; 0 where it returned none.
    pub depth_m: Vec<f32>,
}

impl Observation {
    /// Pixels in the image.
    pub fn pixels(&self) -> usize {
        self.width_px as usize * self.height_px as usize
    }

    /// Fails unless the buffers hold one value per pixel and every value is usable (depth
    /// finite and ≥ 0, the pose and intrinsics finite).
    pub fn check(&self) -> Result<(), PerceptionError> {
        let n = self.pixels();
        if n == 0 || self.rgb.len() != n || self.depth_m.len() != n {
            return Err(PerceptionError::Invalid(format!(
                "observation: {}×{} px with {} colours and {} depths",
                self.width_px,
                self.height_px,
                self.rgb.len(),
                self.depth_m.len()
            )));
        }
        if let Some(p) = self.depth_m.iter().position(|d| !d.is_finite() || *d < 0.0) {
            return Err(PerceptionError::Invalid(format!(
                "observation: depth {} at pixel {p} (expected finite, ≥ 0 m)",
                self.depth_m[p]
            )));
        }
        let pose = self.world_from_camera.to_homogeneous();
        if pose
            .iter()
            .chain(self.k.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return Err(PerceptionError::Invalid(
                "observation: non-finite intrinsics or camera pose".into(),
            ));
        }
        Ok(())
    }

    /// The observation as a dataset image without annotations (no truth: depth_gt and
    /// normals zero), the form the networks read.
    pub fn to_image(&self) -> RgbdImage {
        let n = self.pixels();
        RgbdImage {
            meta: ImageMeta {
                index: 0,
                seed: 0,
                width: self.width_px,
                height: self.height_px,
                k: self.k,
                world_from_camera: Pose::from_isometry(&self.world_from_camera),
                objects: Vec::new(),
            },
            rgb: self.rgb.clone(),
            depth_raw: self.depth_m.clone(),
            depth_gt: vec![0.0; n],
            normal: vec![[0.0; 3]; n],
            instance: vec![0; n],
            category: vec![0; n],
        }
    }
}

/// A binary mask over an observation's pixels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mask {
    /// Image width, px.
    pub width_px: u32,
    /// Whether each pixel (row-major) belongs to the object.
    pub pixels: Vec<bool>,
}

impl Mask {
    /// The pixels of an instance-id image equal to `id`.
    pub fn of_id(width_px: u32, instance: &[u8], id: u8) -> Self {
        Self {
            width_px,
            pixels: instance.iter().map(|&i| i == id).collect(),
        }
    }

    /// Pixels in the mask.
    pub fn area(&self) -> usize {
        self.pixels.iter().filter(|&&p| p).count()
    }

    /// Intersection over union with `other` (0 when both are empty or the sizes differ).
    pub fn iou(&self, other: &Mask) -> f64 {
        if self.pixels.len() != other.pixels.len() {
            return 0.0;
        }
        let (mut both, mut either) = (0usize, 0usize);
        for (&a, &b) in self.pixels.iter().zip(&other.pixels) {
            both += usize::from(a && b);
            either += usize::from(a || b);
        }
        if either == 0 {
            0.0
        } else {
            both as f64 / either as f64
        }
    }
}

/// What an estimator claims about one object it found.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Category index in [`CATEGORY_NAMES`].
    pub category: usize,
    /// Confidence in [0, 1].
    pub score: f32,
    /// Where the object is in the observation's image.
    pub mask: Mask,
    /// Pose of the object's canonical frame (origin the box centre, z the symmetry axis),
    /// in the world as the observation's `world_from_camera` places it.
    pub world_from_object: Isometry3<f64>,
    /// 3D size `[x, y, z]` of the object's box, m.
    pub size_m: [f64; 3],
}

impl Detection {
    /// The category's name.
    pub fn category_name(&self) -> &'static str {
        CATEGORY_NAMES
            .get(self.category)
            .copied()
            .unwrap_or("unknown")
    }

    /// Fails unless the pose and size are finite, the size positive and the category known.
    pub fn check(&self) -> Result<(), PerceptionError> {
        let pose = self.world_from_object.to_homogeneous();
        if self.category >= CATEGORY_NAMES.len()
            || !self.score.is_finite()
            || pose.iter().any(|v| !v.is_finite())
            || self.size_m.iter().any(|s| !s.is_finite() || *s <= 0.0)
        {
            return Err(PerceptionError::Invalid(format!(
                "detection: category {}, score {}, size {:?} m or a non-finite pose",
                self.category, self.score, self.size_m
            )));
        }
        Ok(())
    }
}

/// Anything that turns observations into detections: TransNet, the baseline, an oracle, a
/// user's own method.
pub trait Estimator {
    /// The estimator's name, for tables and logs.
    fn name(&self) -> String;

    /// The objects found in `observation`. An estimator that finds nothing returns an empty
    /// list; an error means it could not look at all (bad input, bad weights).
    fn detect(&mut self, observation: &Observation) -> Result<Vec<Detection>, PerceptionError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_iou_counts_overlap_over_union() {
        let a = Mask::of_id(4, &[1, 1, 0, 0, 1, 1, 0, 0], 1);
        let b = Mask::of_id(4, &[0, 1, 1, 0, 0, 1, 1, 0], 1);
        assert_eq!(a.area(), 4);
        assert!((a.iou(&b) - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(a.iou(&a), 1.0);
        let empty = Mask::of_id(4, &[0; 8], 1);
        assert_eq!(empty.iou(&empty), 0.0);
    }

    #[test]
    fn bad_observations_are_refused() {
        let good = Observation {
            time_secs: 0.0,
            width_px: 2,
            height_px: 1,
            k: [[1.0, 0.0, 1.0], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]],
            world_from_camera: Isometry3::identity(),
            rgb: vec![[0; 3]; 2],
            depth_m: vec![0.0, 1.0],
        };
        assert!(good.check().is_ok());
        let nan = Observation {
            depth_m: vec![f32::NAN, 1.0],
            ..good.clone()
        };
        assert!(nan.check().is_err());
        let short = Observation {
            rgb: vec![[0; 3]],
            ..good
        };
        assert!(short.check().is_err());
    }
}
