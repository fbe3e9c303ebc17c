//! Learned instance segmentation: which pixels of an RGB-D image are glass, of which category,
//! and which object each belongs to. These are the masks the robot cuts its objects with; the
//! paper's pose tables use the ground-truth ones.
//!
//! A dense, bottom-up network in the manner of Panoptic-DeepLab, sized for the CPU:
//! - the image is averaged down by [`SEG_STRIDE`] (640×480 → 160×120 cells) into RGB, the
//!   sensor's depth and how much of it is valid ([`SEG_INPUT_CHANNELS`]);
//! - a U-Net ([`SegNet`]) predicts per cell the logits of background and the three categories,
//!   and the offset from the cell to its object's centre (the mean of its cells);
//! - connected foreground regions are objects, split where their cells' votes for centres
//!   gather at more than one clear peak (two glasses in front of each other). Each cell joins
//!   the peak nearest its vote, and an instance takes the category its cells' probabilities
//!   favour;
//! - a category head ([`crate::classifier`]) names each instance from its patch, and its
//!   confidence is the instance's score;
//! - masks come back at full resolution. A pixel is foreground where the bilinearly
//!   interpolated foreground probability exceeds ½, and belongs to the instance of the nearest
//!   foreground cell around it.
//!
//! [`Segmenter::segment`] returns the instances; [`predicted_image`] swaps an image's
//! ground-truth masks and annotations for them, so that everything downstream (patches, both
//! stages) runs on predicted masks unchanged.

use std::path::Path;

use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor, TensorData};

use crate::PerceptionError;
use crate::classifier::{CLASSIFIER_PATCH, CategoryHead};
use crate::dataset::{CATEGORY_NAMES, RgbdImage};
use crate::nets::{SegNet, SegNetConfig};
use crate::patch::Patch;
use crate::stage1::{Stage1Input, WeightsPath, to_vec};

mod decode;
mod matching;

pub use decode::SECONDARY_PEAK_FRACTION;
use decode::{CellOutput, decode};
pub use matching::{MATCH_IOU, mask_ious, match_to_truth, predicted_image};

/// Full-resolution pixels per cell side.
pub const SEG_STRIDE: usize = 4;
/// Input planes per cell: RGB (3), sensor depth relative to the image's median (1), the
/// fraction of the cell's pixels with a depth return (1).
pub const SEG_INPUT_CHANNELS: usize = 5;
/// Classes: background, then [`CATEGORY_NAMES`] in order.
pub const SEG_CLASSES: usize = 1 + CATEGORY_NAMES.len();
/// Output planes: the class logits and the offset (x, y) to the instance centre.
pub const SEG_OUTPUT_CHANNELS: usize = SEG_CLASSES + 2;
/// Offsets are predicted in units of this many cells.
pub const OFFSET_UNIT_CELLS: f32 = 8.0;
/// Depth unit of the input, m.
pub const SEG_DEPTH_UNIT_M: f32 = 0.25;
/// Fewest foreground cells an instance must gather (8 cells ≈ 128 pixels).
pub const MIN_INSTANCE_CELLS: usize = 8;
/// Peaks of the vote map closer than this to a stronger one are the same object's, cells.
pub const PEAK_SEPARATION_CELLS: f32 = 5.0;
/// Name of the weights file (`segmentation.{json,bpk}`).
pub const SEG_WEIGHTS: &str = "segmentation";

/// One image made ready for [`SegNet`], at cell resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct SegInput {
    /// Cells across.
    pub width: usize,
    /// Cells down.
    pub height: usize,
    /// [`SEG_INPUT_CHANNELS`] planes of `width × height`, channel-major.
    pub planes: Vec<f32>,
}

/// Cell grid of an image of `width_px × height_px`.
fn grid(width_px: usize, height_px: usize) -> (usize, usize) {
    (
        width_px.div_ceil(SEG_STRIDE),
        height_px.div_ceil(SEG_STRIDE),
    )
}

impl SegInput {
    /// Averages `image` down to cells. Fails on an empty image and on non-finite depths.
    pub fn from_image(image: &RgbdImage) -> Result<Self, PerceptionError> {
        let (w_px, h_px) = (image.meta.width as usize, image.meta.height as usize);
        if w_px == 0 || h_px == 0 || image.rgb.len() != w_px * h_px {
            return Err(PerceptionError::Invalid(format!(
                "segmentation: an image of {w_px}×{h_px} px with {} pixels",
                image.rgb.len()
            )));
        }
        if image.depth_raw.len() != w_px * h_px || image.depth_raw.iter().any(|d| !d.is_finite()) {
            return Err(PerceptionError::Invalid(
                "segmentation: the sensor depth holds NaN or infinite values, or is of another size"
                    .into(),
            ));
        }
        let mut valid: Vec<f32> = image
            .depth_raw
            .iter()
            .copied()
            .filter(|&d| d > 0.0)
            .collect();
        let median = if valid.is_empty() {
            0.0
        } else {
            let k = valid.len() / 2;
            *valid.select_nth_unstable_by(k, f32::total_cmp).1
        };
        let (width, height) = grid(w_px, h_px);
        let plane = width * height;
        let mut planes = vec![0.0; SEG_INPUT_CHANNELS * plane];
        for cy in 0..height {
            for cx in 0..width {
                let (mut rgb, mut depth, mut pixels, mut returns) = ([0.0f32; 3], 0.0f32, 0, 0);
                for y in cy * SEG_STRIDE..((cy + 1) * SEG_STRIDE).min(h_px) {
                    for x in cx * SEG_STRIDE..((cx + 1) * SEG_STRIDE).min(w_px) {
                        let p = y * w_px + x;
                        for (sum, &v) in rgb.iter_mut().zip(&image.rgb[p]) {
                            *sum += v as f32 / 255.0;
                        }
                        pixels += 1;
                        if image.depth_raw[p] > 0.0 {
                            depth += image.depth_raw[p];
                            returns += 1;
                        }
                    }
                }
                let cell = cy * width + cx;
                for (c, sum) in rgb.iter().enumerate() {
                    planes[c * plane + cell] = sum / pixels as f32;
                }
                if returns > 0 {
                    let d = depth / returns as f32;
                    planes[3 * plane + cell] = ((d - median) / SEG_DEPTH_UNIT_M).clamp(-4.0, 4.0);
                }
                planes[4 * plane + cell] = returns as f32 / pixels as f32;
            }
        }
        Ok(Self {
            width,
            height,
            planes,
        })
    }

    /// Mirrors the cells left to right.
    pub fn mirrored(&self) -> Self {
        Self {
            planes: mirror_rows(&self.planes, self.width),
            ..self.clone()
        }
    }
}

/// Reverses every row of `width`-wide planes.
pub(crate) fn mirror_rows<T: Copy>(planes: &[T], width: usize) -> Vec<T> {
    planes
        .chunks_exact(width.max(1))
        .flat_map(|row| row.iter().rev().copied())
        .collect()
}

/// The side a grid dimension is padded to so that `levels` 2× poolings divide it.
pub fn padded(cells: usize, levels: usize) -> usize {
    cells.div_ceil(1 << levels) << levels
}

/// Stacks inputs of one grid size into `[batch, SEG_INPUT_CHANNELS, h', w']`, zero-padded at
/// the right and bottom to multiples of `2^levels`.
pub fn stack_inputs(inputs: &[&SegInput], levels: usize, device: &Device) -> Tensor<4> {
    let (w, h) = inputs.first().map_or((0, 0), |i| (i.width, i.height));
    stack_padded(
        &inputs
            .iter()
            .map(|i| i.planes.as_slice())
            .collect::<Vec<_>>(),
        SEG_INPUT_CHANNELS,
        (w, h),
        levels,
        device,
    )
}

/// Stacks `channels`-plane grids of `w × h` into a zero-padded `[batch, channels, h', w']`.
pub(crate) fn stack_padded(
    planes: &[&[f32]],
    channels: usize,
    (w, h): (usize, usize),
    levels: usize,
    device: &Device,
) -> Tensor<4> {
    let (pw, ph) = (padded(w, levels), padded(h, levels));
    let mut data = vec![0.0; planes.len() * channels * pw * ph];
    for (b, p) in planes.iter().enumerate() {
        for c in 0..channels {
            for y in 0..h {
                let from = &p[(c * h + y) * w..][..w];
                let at = ((b * channels + c) * ph + y) * pw;
                data[at..at + w].copy_from_slice(from);
            }
        }
    }
    Tensor::from_data(
        TensorData::new(data, [planes.len(), channels, ph, pw]),
        device,
    )
}

/// One predicted object.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceMask {
    /// Its id in [`Segmentation::instance`], from 1.
    pub id: u8,
    /// Category index in [`CATEGORY_NAMES`].
    pub category: usize,
    /// Confidence in (0, 1]: the mean probability of its category over its cells.
    pub score: f32,
    /// Full-resolution pixels.
    pub pixels: u32,
    /// Bounding box `[x_min, y_min, x_max, y_max]`, px, inclusive.
    pub bbox: [u32; 4],
}

/// The segmentation of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    /// Image width, px.
    pub width: usize,
    /// Instance id per full-resolution pixel, 0 for background.
    pub instance: Vec<u8>,
    /// The instances, by id.
    pub instances: Vec<InstanceMask>,
}

/// The instance network and its category head, ready for inference.
#[derive(Debug)]
pub struct Segmenter {
    /// The dense network's architecture.
    pub config: SegNetConfig,
    /// The dense network.
    pub net: SegNet,
    /// The category of each instance found.
    pub head: CategoryHead,
}

impl Segmenter {
    /// The weights `dir/segmentation.{json,bpk}` and `dir/classifier.{json,bpk}`.
    pub fn load(dir: &Path, device: &Device) -> Result<Self, PerceptionError> {
        let (config, net) =
            WeightsPath::new(dir, SEG_WEIGHTS).load(|c: &SegNetConfig| c.init(device))?;
        if config.channels_in != SEG_INPUT_CHANNELS || config.channels_out != SEG_OUTPUT_CHANNELS {
            return Err(PerceptionError::Format {
                path: WeightsPath::new(dir, SEG_WEIGHTS).config(),
                reason: format!(
                    "a network of {} inputs and {} outputs; segmentation takes {SEG_INPUT_CHANNELS} and gives {SEG_OUTPUT_CHANNELS}",
                    config.channels_in, config.channels_out
                ),
            });
        }
        Ok(Self {
            config,
            net,
            head: CategoryHead::load(dir, device)?,
        })
    }

    /// Segments `image`. An image without glass gives no instances.
    pub fn segment(
        &self,
        image: &RgbdImage,
        device: &Device,
    ) -> Result<Segmentation, PerceptionError> {
        let input = SegInput::from_image(image)?;
        let cells = self.cells(&input, device)?;
        let mut segmentation = decode(
            &cells,
            image.meta.width as usize,
            image.meta.height as usize,
        );
        // The head names each instance whose patch can be cut; the score is its confidence.
        let seen = predicted_image(image, &segmentation);
        let mut patches = Vec::new();
        for (k, m) in segmentation.instances.iter().enumerate() {
            let patch = Patch::of_object(&seen, m.id, CLASSIFIER_PATCH);
            if let Ok(input) = patch.and_then(|p| Stage1Input::from_patch(&p)) {
                patches.push((k, input));
            }
        }
        let refs: Vec<&Stage1Input> = patches.iter().map(|p| &p.1).collect();
        let probabilities = self.head.classify(&refs, device)?;
        for ((k, _), p) in patches.iter().zip(probabilities) {
            let (category, score) = (0..p.len())
                .map(|c| (c, p[c]))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, 0.0));
            let m = &mut segmentation.instances[*k];
            m.category = category;
            m.score = score.clamp(f32::MIN_POSITIVE, 1.0);
        }
        Ok(segmentation)
    }

    fn cells(&self, input: &SegInput, device: &Device) -> Result<CellOutput, PerceptionError> {
        let levels = self.config.levels;
        let out = self.net.forward(stack_inputs(&[input], levels, device));
        let (w, h) = (input.width, input.height);
        let [_, _, ph, pw] = out.dims();
        let probabilities = softmax(out.clone().narrow(1, 0, SEG_CLASSES), 1);
        let offsets = out.narrow(1, SEG_CLASSES, 2) * OFFSET_UNIT_CELLS;
        let crop = |planes: Vec<f32>, channels: usize| -> Vec<f32> {
            (0..channels)
                .flat_map(|c| (0..h).flat_map(move |y| (0..w).map(move |x| (c, y, x))))
                .map(|(c, y, x)| planes[(c * ph + y) * pw + x])
                .collect()
        };
        let probabilities = crop(to_vec(probabilities)?, SEG_CLASSES);
        let offsets = crop(to_vec(offsets)?, 2);
        if probabilities.iter().chain(&offsets).any(|v| !v.is_finite()) {
            return Err(PerceptionError::Invalid(
                "segmentation: the network's output is not finite (bad weights?)".into(),
            ));
        }
        Ok(CellOutput {
            width: w,
            height: h,
            probabilities,
            offsets,
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dataset::{ImageMeta, ObjectAnnotation, Pose};

    /// A `width × height` px image of a grey table at 1 m with `objects`: `(id, category
    /// index, [x0, y0, x1, y1) px)`, glass giving no depth.
    pub(crate) fn image_with(
        width: usize,
        height: usize,
        objects: &[(u8, usize, [usize; 4])],
    ) -> RgbdImage {
        let n = width * height;
        let mut image = RgbdImage {
            meta: ImageMeta {
                index: 0,
                seed: 0,
                width: width as u32,
                height: height as u32,
                k: [[500.0, 0.0, 0.0], [0.0, 500.0, 0.0], [0.0, 0.0, 1.0]],
                world_from_camera: Pose::IDENTITY,
                objects: Vec::new(),
            },
            rgb: (0..n).map(|p| [100 + (p % 7) as u8 * 10, 90, 80]).collect(),
            depth_raw: vec![1.0; n],
            depth_gt: vec![1.0; n],
            normal: vec![[0.0, 0.0, -1.0]; n],
            instance: vec![0; n],
            category: vec![0; n],
        };
        for &(id, category, [x0, y0, x1, y1]) in objects {
            for y in y0..y1 {
                for x in x0..x1 {
                    let p = y * width + x;
                    image.instance[p] = id;
                    image.category[p] = category as u8 + 1;
                    image.depth_raw[p] = 0.0;
                    image.rgb[p] = [200, 210, 220];
                }
            }
            image.meta.objects.push(ObjectAnnotation {
                id,
                instance: format!("object-{id}"),
                category: CATEGORY_NAMES[category].to_owned(),
                scale: [0.08, 0.08, 0.1],
                camera_from_object: Pose::IDENTITY,
                world_from_object: Pose::IDENTITY,
                bbox: Some([x0 as u32, y0 as u32, x1 as u32 - 1, y1 as u32 - 1]),
                visible_pixels: ((x1 - x0) * (y1 - y0)) as u32,
            });
        }
        image
    }
    #[test]
    fn cell_inputs_average_their_pixels() -> Result<(), PerceptionError> {
        let image = image_with(16, 8, &[(1, 0, [0, 0, 2, 4])]);
        let input = SegInput::from_image(&image)?;
        assert_eq!((input.width, input.height), (4, 2));
        let plane = 8;
        // Cell (0, 0): half its pixels are glass without depth.
        assert!((input.planes[4 * plane] - 0.5).abs() < 1e-6);
        // Cells without glass: full returns, depth at the image's median.
        assert_eq!(input.planes[4 * plane + 5], 1.0);
        assert_eq!(input.planes[3 * plane + 5], 0.0);
        let mut bad = image.clone();
        bad.depth_raw[3] = f32::NAN;
        assert!(SegInput::from_image(&bad).is_err());
        Ok(())
    }

    #[test]
    fn predicted_images_carry_the_predicted_masks() {
        let image = image_with(32, 16, &[(1, 0, [0, 0, 8, 8])]);
        let segmentation = Segmentation {
            width: 32,
            instance: image.instance.clone(),
            instances: vec![InstanceMask {
                id: 1,
                category: 2,
                score: 0.7,
                pixels: 64,
                bbox: [0, 0, 7, 7],
            }],
        };
        let seen = predicted_image(&image, &segmentation);
        assert_eq!(seen.meta.objects.len(), 1);
        assert_eq!(seen.meta.objects[0].category, "wine_cup");
        assert_eq!(seen.category[0], 3);
        assert_eq!(seen.category[9], 0);
        assert_eq!(seen.rgb, image.rgb);
    }
}
