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
use crate::dataset::{CATEGORY_NAMES, ObjectAnnotation, Pose, RgbdImage};
use crate::nets::{SegNet, SegNetConfig};
use crate::patch::Patch;
use crate::stage1::{Stage1Input, WeightsPath, to_vec};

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

/// The network's output for one image, at cell resolution.
struct CellOutput {
    width: usize,
    height: usize,
    /// Class probabilities, [`SEG_CLASSES`] planes.
    probabilities: Vec<f32>,
    /// Offsets to the centre, cells, 2 planes.
    offsets: Vec<f32>,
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

/// Groups foreground cells into instances by their votes and brings the masks back to
/// `width_px × height_px`.
fn decode(cells: &CellOutput, width_px: usize, height_px: usize) -> Segmentation {
    let (w, h) = (cells.width, cells.height);
    let plane = w * h;
    let background = &cells.probabilities[..plane];
    let is_foreground: Vec<bool> = background.iter().map(|&p| p < 0.5).collect();
    // Each foreground cell's vote for its centre, in cells.
    let vote = |c: usize| {
        let (x, y) = ((c % w) as f32, (c / w) as f32);
        (x + cells.offsets[c], y + cells.offsets[plane + c])
    };
    let mut label = vec![0usize; plane];
    let mut centres: Vec<(f32, f32)> = Vec::new();
    let mut count = vec![0.0f32; plane];
    let mut seen = vec![false; plane];
    for start in 0..plane {
        if !is_foreground[start] || seen[start] {
            continue;
        }
        let component = connected(&is_foreground, &mut seen, w, start);
        if component.len() < MIN_INSTANCE_CELLS || centres.len() >= u8::MAX as usize {
            continue;
        }
        let ours = split_component(&component, &vote, &mut count, w, h);
        for (&c, k) in component.iter().zip(ours.assignment) {
            label[c] = centres.len() + k + 1;
        }
        centres.extend(ours.centres);
    }
    // Category and score per centre from its cells' probabilities; small groups are dropped.
    let mut class_sums = vec![[0.0f32; SEG_CLASSES]; centres.len()];
    let mut sizes = vec![0usize; centres.len()];
    for c in 0..plane {
        if label[c] > 0 {
            sizes[label[c] - 1] += 1;
            for (k, sum) in class_sums[label[c] - 1].iter_mut().enumerate() {
                *sum += cells.probabilities[k * plane + c];
            }
        }
    }
    let mut ids = vec![0u8; centres.len()];
    let mut instances = Vec::new();
    for (k, sums) in class_sums.iter().enumerate() {
        // Ids are bytes: past 255 objects the rest are left out.
        if sizes[k] < MIN_INSTANCE_CELLS || instances.len() == u8::MAX as usize {
            continue;
        }
        let (category, best) = sums[1..]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or((0, 0.0), |(i, s)| (i, *s));
        let id = instances.len() as u8 + 1;
        ids[k] = id;
        instances.push(InstanceMask {
            id,
            category,
            score: (best / sizes[k] as f32).clamp(f32::MIN_POSITIVE, 1.0),
            pixels: 0,
            bbox: [u32::MAX, u32::MAX, 0, 0],
        });
    }
    let cell_id: Vec<u8> = label
        .iter()
        .map(|&l| if l == 0 { 0 } else { ids[l - 1] })
        .collect();
    // Full resolution: bilinear foreground probability, the nearest labelled cell's id.
    let mut instance = vec![0u8; width_px * height_px];
    let scale = 1.0 / SEG_STRIDE as f32;
    for y in 0..height_px {
        let fy = ((y as f32 + 0.5) * scale - 0.5).clamp(0.0, (h - 1) as f32);
        let (y0, ty) = (fy.floor() as usize, fy.fract());
        let y1 = (y0 + 1).min(h - 1);
        for x in 0..width_px {
            let fx = ((x as f32 + 0.5) * scale - 0.5).clamp(0.0, (w - 1) as f32);
            let (x0, tx) = (fx.floor() as usize, fx.fract());
            let x1 = (x0 + 1).min(w - 1);
            let corners = [
                (y0 * w + x0, (1.0 - tx) * (1.0 - ty)),
                (y0 * w + x1, tx * (1.0 - ty)),
                (y1 * w + x0, (1.0 - tx) * ty),
                (y1 * w + x1, tx * ty),
            ];
            let fg: f32 = corners
                .iter()
                .map(|&(c, t)| t * (1.0 - background[c]))
                .sum();
            if fg <= 0.5 {
                continue;
            }
            let id = corners
                .iter()
                .filter(|&&(c, _)| cell_id[c] > 0)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0, |&(c, _)| cell_id[c]);
            if id > 0 {
                instance[y * width_px + x] = id;
                let m = &mut instances[id as usize - 1];
                m.pixels += 1;
                let (x, y) = (x as u32, y as u32);
                m.bbox = [
                    m.bbox[0].min(x),
                    m.bbox[1].min(y),
                    m.bbox[2].max(x),
                    m.bbox[3].max(y),
                ];
            }
        }
    }
    // Instances whose cells gave no full-resolution pixel are dropped, and ids renumbered.
    let kept: Vec<InstanceMask> = instances.into_iter().filter(|m| m.pixels > 0).collect();
    let mut renumber = [0u8; 256];
    for (k, m) in kept.iter().enumerate() {
        renumber[m.id as usize] = k as u8 + 1;
    }
    for id in &mut instance {
        *id = renumber[*id as usize];
    }
    let instances = kept
        .into_iter()
        .map(|m| InstanceMask {
            id: renumber[m.id as usize],
            ..m
        })
        .collect();
    Segmentation {
        width: width_px,
        instance,
        instances,
    }
}

/// The 4-connected foreground cells reachable from `start`, marking them seen.
fn connected(foreground: &[bool], seen: &mut [bool], w: usize, start: usize) -> Vec<usize> {
    let h = foreground.len() / w;
    let mut cells = vec![start];
    seen[start] = true;
    let mut k = 0;
    while k < cells.len() {
        let c = cells[k];
        k += 1;
        let (x, y) = (c % w, c / w);
        let neighbours = [
            (x > 0).then(|| c - 1),
            (x + 1 < w).then_some(c + 1),
            (y > 0).then(|| c - w),
            (y + 1 < h).then_some(c + w),
        ];
        for n in neighbours.into_iter().flatten() {
            if foreground[n] && !seen[n] {
                seen[n] = true;
                cells.push(n);
            }
        }
    }
    cells
}

/// A connected foreground region's objects: their centres and, per cell, which one.
struct Split {
    centres: Vec<(f32, f32)>,
    assignment: Vec<usize>,
}

/// A secondary peak of a region's votes must gather this share of the strongest one's.
pub const SECONDARY_PEAK_FRACTION: f32 = 0.3;

/// Splits a connected region by its cells' votes: the strongest peak of the 5×5 vote sums is
/// one object; another peak at least [`PEAK_SEPARATION_CELLS`] from those taken, with at
/// least [`SECONDARY_PEAK_FRACTION`] of the strongest's votes and [`MIN_INSTANCE_CELLS`], is
/// another. Each cell joins the centre nearest its vote. `count` is scratch, all zero.
fn split_component(
    cells: &[usize],
    vote: &dyn Fn(usize) -> (f32, f32),
    count: &mut [f32],
    w: usize,
    h: usize,
) -> Split {
    let votes: Vec<(f32, f32)> = cells.iter().map(|&c| vote(c)).collect();
    let mut hit = Vec::new();
    for &(x, y) in &votes {
        let (x, y) = (x.round(), y.round());
        if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
            let c = y as usize * w + x as usize;
            count[c] += 1.0;
            hit.push(c);
        }
    }
    let window = |c: usize| {
        let (x, y) = ((c % w) as i64, (c / w) as i64);
        let mut s = 0.0;
        for v in (y - 2).max(0)..=(y + 2).min(h as i64 - 1) {
            for u in (x - 2).max(0)..=(x + 2).min(w as i64 - 1) {
                s += count[v as usize * w + u as usize];
            }
        }
        s
    };
    hit.sort_unstable();
    hit.dedup();
    let mut peaks: Vec<(usize, f32)> = hit.iter().map(|&c| (c, window(c))).collect();
    for &c in &hit {
        count[c] = 0.0;
    }
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let strongest = peaks.first().map_or(0.0, |p| p.1);
    let mut centres: Vec<(f32, f32)> = Vec::new();
    for (c, votes_near) in peaks {
        if !centres.is_empty()
            && (votes_near < SECONDARY_PEAK_FRACTION * strongest
                || votes_near < MIN_INSTANCE_CELLS as f32)
        {
            break;
        }
        let (x, y) = ((c % w) as f32, (c / w) as f32);
        let near = centres
            .iter()
            .any(|&(u, v)| (u - x).powi(2) + (v - y).powi(2) < PEAK_SEPARATION_CELLS.powi(2));
        if !near {
            centres.push((x, y));
        }
    }
    if centres.is_empty() {
        // Every vote left the image: the region is one object centred on its cells.
        let n = cells.len() as f32;
        let x = cells.iter().map(|&c| (c % w) as f32).sum::<f32>() / n;
        let y = cells.iter().map(|&c| (c / w) as f32).sum::<f32>() / n;
        centres.push((x, y));
    }
    let assignment = votes
        .iter()
        .map(|&(x, y)| {
            centres
                .iter()
                .enumerate()
                .map(|(k, &(u, v))| (k, (u - x).powi(2) + (v - y).powi(2)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0, |(k, _)| k)
        })
        .collect();
    Split {
        centres,
        assignment,
    }
}

/// `image` with its instance and category masks and its object annotations replaced by
/// `segmentation`'s. A predicted object carries no pose or scale (zero and identity) and is
/// named `predicted-ID`.
pub fn predicted_image(image: &RgbdImage, segmentation: &Segmentation) -> RgbdImage {
    let category_of: Vec<u8> = std::iter::once(0)
        .chain(segmentation.instances.iter().map(|m| m.category as u8 + 1))
        .collect();
    let objects = segmentation
        .instances
        .iter()
        .map(|m| ObjectAnnotation {
            id: m.id,
            instance: format!("predicted-{}", m.id),
            category: CATEGORY_NAMES[m.category].to_owned(),
            scale: [0.0; 3],
            camera_from_object: Pose::IDENTITY,
            world_from_object: Pose::IDENTITY,
            bbox: Some(m.bbox),
            visible_pixels: m.pixels,
        })
        .collect();
    let mut meta = image.meta.clone();
    meta.objects = objects;
    RgbdImage {
        meta,
        instance: segmentation.instance.clone(),
        category: segmentation
            .instance
            .iter()
            .map(|&id| category_of.get(id as usize).copied().unwrap_or(0))
            .collect(),
        ..image.clone()
    }
}

/// Intersection over union of every pair of predicted and true instances: `iou[p][t]` for
/// predicted id `p + 1` and true id `true_ids[t]`.
pub fn mask_ious(
    predicted: &[u8],
    predicted_count: usize,
    truth: &[u8],
    true_ids: &[u8],
) -> Vec<Vec<f64>> {
    let mut index = [usize::MAX; 256];
    for (t, &id) in true_ids.iter().enumerate() {
        index[id as usize] = t;
    }
    let mut pred_area = vec![0u64; predicted_count + 1];
    let mut true_area = vec![0u64; true_ids.len()];
    let mut overlap = vec![vec![0u64; true_ids.len()]; predicted_count + 1];
    for (&p, &t) in predicted.iter().zip(truth) {
        let p = p as usize;
        let t = index[t as usize];
        if p <= predicted_count {
            pred_area[p] += 1;
        }
        if t != usize::MAX {
            true_area[t] += 1;
            if p > 0 && p <= predicted_count {
                overlap[p][t] += 1;
            }
        }
    }
    (1..=predicted_count)
        .map(|p| {
            (0..true_ids.len())
                .map(|t| {
                    let union = pred_area[p] + true_area[t] - overlap[p][t];
                    if union == 0 {
                        0.0
                    } else {
                        overlap[p][t] as f64 / union as f64
                    }
                })
                .collect()
        })
        .collect()
}

/// Mask IoU at which a prediction is taken for a true object.
pub const MATCH_IOU: f64 = 0.5;

/// Pairs true objects with predicted instances: per id of `true_ids` (in `truth`, the true
/// instance mask), the index in `segmentation.instances` of its prediction. Pairs of mask
/// IoU ≥ [`MATCH_IOU`] are taken in decreasing IoU, each side at most once; the category
/// plays no part. This says which simulated object a prediction is, nothing more.
pub fn match_to_truth(
    segmentation: &Segmentation,
    truth: &[u8],
    true_ids: &[u8],
) -> Vec<Option<usize>> {
    let predicted = segmentation.instances.len();
    let iou = mask_ious(&segmentation.instance, predicted, truth, true_ids);
    let mut pairs: Vec<(usize, usize)> = (0..predicted)
        .flat_map(|p| (0..true_ids.len()).map(move |t| (p, t)))
        .filter(|&(p, t)| iou[p][t] >= MATCH_IOU)
        .collect();
    pairs.sort_by(|a, b| iou[b.0][b.1].total_cmp(&iou[a.0][a.1]).then(a.cmp(b)));
    let mut taken = vec![false; predicted];
    let mut of_truth = vec![None; true_ids.len()];
    for (p, t) in pairs {
        if !taken[p] && of_truth[t].is_none() {
            taken[p] = true;
            of_truth[t] = Some(p);
        }
    }
    of_truth
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dataset::ImageMeta;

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

    /// The output a perfect network gives for cell rectangles `(class, [x0, y0, x1, y1))`.
    fn perfect_cells(w: usize, h: usize, blobs: &[(usize, [usize; 4])]) -> CellOutput {
        let plane = w * h;
        let mut probabilities = vec![0.0; SEG_CLASSES * plane];
        probabilities[..plane].fill(1.0);
        let mut offsets = vec![0.0; 2 * plane];
        for &(class, [x0, y0, x1, y1]) in blobs {
            let (cx, cy) = ((x0 + x1 - 1) as f32 / 2.0, (y0 + y1 - 1) as f32 / 2.0);
            for y in y0..y1 {
                for x in x0..x1 {
                    let c = y * w + x;
                    probabilities[c] = 0.1;
                    probabilities[class * plane + c] = 0.9;
                    offsets[c] = cx - x as f32;
                    offsets[plane + c] = cy - y as f32;
                }
            }
        }
        CellOutput {
            width: w,
            height: h,
            probabilities,
            offsets,
        }
    }

    #[test]
    fn decoding_separates_touching_objects_and_keeps_their_categories() {
        // Two objects side by side, their cells touching: only the votes tell them apart.
        let cells = perfect_cells(24, 12, &[(2, [2, 2, 8, 10]), (3, [8, 3, 14, 10])]);
        let s = decode(&cells, 96, 48);
        assert_eq!(s.instances.len(), 2, "{:?}", s.instances);
        let mut categories: Vec<usize> = s.instances.iter().map(|m| m.category).collect();
        categories.sort_unstable();
        assert_eq!(categories, [1, 2]);
        // The full-resolution masks are the rectangles times the stride.
        let truth = image_with(96, 48, &[(1, 1, [8, 8, 32, 40]), (2, 2, [32, 12, 56, 40])]);
        let matched = match_to_truth(&s, &truth.instance, &[1, 2]);
        let iou = mask_ious(&s.instance, s.instances.len(), &truth.instance, &[1, 2]);
        for (t, p) in matched.iter().enumerate() {
            let p = p.unwrap_or_else(|| panic!("object {} not found", t + 1));
            assert!(iou[p][t] > 0.85, "IoU {}", iou[p][t]);
            assert_eq!(s.instances[p].category, t + 1);
            assert!(s.instances[p].score > 0.85);
        }
    }

    #[test]
    fn no_glass_and_specks_give_no_instances() {
        let s = decode(&perfect_cells(20, 10, &[]), 80, 40);
        assert!(s.instances.is_empty());
        assert!(s.instance.iter().all(|&id| id == 0));
        // Three cells (48 pixels) are below MIN_INSTANCE_CELLS.
        let s = decode(&perfect_cells(20, 10, &[(1, [4, 4, 7, 5])]), 80, 40);
        assert!(s.instances.is_empty(), "{:?}", s.instances);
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
