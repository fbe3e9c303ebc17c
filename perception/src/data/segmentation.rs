//! The segmentation's data at cell resolution: an image averaged down into the dense
//! network's input ([`SegInput`]), the layout of its output planes, and a training image with
//! its truth per cell ([`SegSample`]).

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use rayon::prelude::*;

use crate::core::error::PerceptionError;
use crate::data::dataset::{CATEGORY_NAMES, DatasetInfo, RgbdImage};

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

/// One image made ready for [`SegNet`](crate::models::nets::SegNet), at cell resolution.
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

/// One training image at cell resolution with its truth.
#[derive(Clone, Debug, PartialEq)]
pub struct SegSample {
    /// The network's input.
    pub input: SegInput,
    /// Class per cell: 0 background, else the category index + 1.
    pub classes: Vec<u8>,
    /// Offset to the cell's object centre in [`OFFSET_UNIT_CELLS`], 2 planes (zero on
    /// background).
    pub offsets: Vec<f32>,
}

impl SegSample {
    /// The input and truth of `image`.
    pub fn from_image(image: &RgbdImage) -> Result<Self, PerceptionError> {
        let input = SegInput::from_image(image)?;
        let (w, h) = (input.width, input.height);
        let (w_px, h_px) = (image.meta.width as usize, image.meta.height as usize);
        let mut class_of = [0u8; 256];
        for o in &image.meta.objects {
            class_of[o.id as usize] = o.category_id();
        }
        // The object most of each cell's pixels show.
        let mut owner = vec![0u8; w * h];
        for cy in 0..h {
            for cx in 0..w {
                let mut votes: Vec<(u8, usize)> = Vec::with_capacity(4);
                for y in cy * SEG_STRIDE..((cy + 1) * SEG_STRIDE).min(h_px) {
                    for x in cx * SEG_STRIDE..((cx + 1) * SEG_STRIDE).min(w_px) {
                        let id = image.instance[y * w_px + x];
                        match votes.iter_mut().find(|v| v.0 == id) {
                            Some(v) => v.1 += 1,
                            None => votes.push((id, 1)),
                        }
                    }
                }
                owner[cy * w + cx] = votes
                    .iter()
                    .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
                    .map_or(0, |v| v.0);
            }
        }
        let mut sums = [(0.0f64, 0.0f64, 0usize); 256];
        for (c, &id) in owner.iter().enumerate() {
            if id > 0 {
                let s = &mut sums[id as usize];
                s.0 += (c % w) as f64;
                s.1 += (c / w) as f64;
                s.2 += 1;
            }
        }
        let plane = w * h;
        let mut classes = vec![0u8; plane];
        let mut offsets = vec![0.0f32; 2 * plane];
        for (c, &id) in owner.iter().enumerate() {
            if id == 0 || class_of[id as usize] == 0 {
                continue;
            }
            let (sx, sy, n) = sums[id as usize];
            classes[c] = class_of[id as usize];
            offsets[c] = ((sx / n as f64 - (c % w) as f64) as f32) / OFFSET_UNIT_CELLS;
            offsets[plane + c] = ((sy / n as f64 - (c / w) as f64) as f32) / OFFSET_UNIT_CELLS;
        }
        Ok(Self {
            input,
            classes,
            offsets,
        })
    }

    /// Left-right mirror image: the cells flip, and so does the x offset.
    pub fn mirrored(&self) -> Self {
        let w = self.input.width;
        let plane = w * self.input.height;
        let mut offsets = mirror_rows(&self.offsets, w);
        for x in &mut offsets[..plane] {
            *x = -*x;
        }
        Self {
            input: self.input.mirrored(),
            classes: mirror_rows(&self.classes, w),
            offsets,
        }
    }
}

/// Reads every image of the dataset at `dir` in parallel; `on_image` is called once per image.
pub fn load_seg_samples(
    dir: &Path,
    on_image: &(dyn Fn() + Sync),
) -> Result<(DatasetInfo, Vec<SegSample>), PerceptionError> {
    let info = DatasetInfo::read(dir)?;
    let samples = (0..info.images)
        .into_par_iter()
        .map(|index| {
            let image = RgbdImage::read(&DatasetInfo::image_dir(dir, index))?;
            on_image();
            SegSample::from_image(&image)
        })
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(s) = samples.iter().find(|s| {
        let first = &samples[0].input;
        (s.input.width, s.input.height) != (first.width, first.height)
    }) {
        return Err(PerceptionError::Invalid(format!(
            "{}: images of different sizes ({} and {} cells across)",
            dir.display(),
            s.input.width,
            samples[0].input.width
        )));
    }
    Ok((info, samples))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::image_with;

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
    fn truth_offsets_point_at_the_object_centre() -> Result<(), PerceptionError> {
        // An object on cells x 2..4, y 1..3 of a 8 × 4 grid: centre (2.5, 1.5).
        let image = image_with(32, 16, &[(3, 1, [8, 4, 16, 12])]);
        let s = SegSample::from_image(&image)?;
        let plane = 32;
        assert_eq!(s.classes[8 + 2], 2);
        assert_eq!(s.classes[0], 0);
        assert!((s.offsets[8 + 2] - 0.5 / OFFSET_UNIT_CELLS).abs() < 1e-6);
        assert!((s.offsets[plane + 8 + 2] - 0.5 / OFFSET_UNIT_CELLS).abs() < 1e-6);
        assert!((s.offsets[2 * 8 + 3] + 0.5 / OFFSET_UNIT_CELLS).abs() < 1e-6);
        assert_eq!(s.mirrored().mirrored(), s);
        // Mirrored, the object's x offsets change sign.
        let m = s.mirrored();
        assert!((m.offsets[8 + 5] + 0.5 / OFFSET_UNIT_CELLS).abs() < 1e-6);
        Ok(())
    }
}
