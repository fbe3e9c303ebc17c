//! Training and scoring the instance segmentation of [`crate::segmentation`].
//!
//! - Truth per cell: the object most of the cell's pixels show (or background), its class,
//!   and the offset from the cell to the mean of that object's cells.
//! - Loss: cross-entropy of the classes, foreground cells weighted by
//!   [`SegTrainOptions::foreground_weight`], plus the L1 error of the offsets on the true
//!   foreground cells (Panoptic-DeepLab's offset loss).
//! - Runs are seeded and resumable like stage 1's: batch `k` is drawn from `(seed, k)` and a
//!   checkpoint is written every `checkpoint_every` steps.
//! - Scores: COCO-style mask AP (the mean over IoU thresholds 0.50:0.05:0.95 of the
//!   101-point interpolated precision, per category then averaged), AP50 and AP75, and the
//!   mean IoU of each true object with its best prediction.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::Path;

use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::PerceptionError;
use crate::dataset::{CATEGORY_NAMES, DatasetInfo, RgbdImage};
use crate::nets::SegNetConfig;
use crate::segmentation::{
    OFFSET_UNIT_CELLS, SEG_CLASSES, SEG_INPUT_CHANNELS, SEG_OUTPUT_CHANNELS, SEG_STRIDE,
    SEG_WEIGHTS, SegInput, Segmenter, mask_ious, mirror_rows, stack_inputs, stack_padded,
};
use crate::stage1::WeightsPath;
use crate::training::{
    Checkpoint, MIN_VISIBLE_PIXELS, StepReport, TrainEnd, checkpoint_step, cosine_decay,
    finish_run, finite_loss,
};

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

/// Options of a segmentation training run, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegTrainOptions {
    /// Optimizer steps. Default 2000.
    pub steps: usize,
    /// Images per step. Default 8.
    pub batch_size: usize,
    /// AdamW learning rate at the start. Default 2e-3.
    pub learning_rate: f64,
    /// Learning rate at the end of the cosine decay. Default 1e-4.
    pub final_learning_rate: f64,
    /// AdamW weight decay. Default 1e-4.
    pub weight_decay: f32,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// Steps between checkpoints. Default 250.
    pub checkpoint_every: usize,
    /// Channels of the U-Net's first level. Default 8 (16 costs 1.9 s a step here, 8 about
    /// a quarter of that).
    pub base_channels: usize,
    /// Levels of the U-Net. Default 4.
    pub levels: usize,
    /// Weight of a foreground cell in the cross-entropy, background being 1. Default 4.
    pub foreground_weight: f32,
    /// Weight of the offset loss. Default 1.
    pub offset_weight: f32,
}

impl Default for SegTrainOptions {
    fn default() -> Self {
        Self {
            steps: 2000,
            batch_size: 8,
            learning_rate: 2e-3,
            final_learning_rate: 1e-4,
            weight_decay: 1e-4,
            seed: 0,
            checkpoint_every: 250,
            base_channels: 8,
            levels: 4,
            foreground_weight: 4.0,
            offset_weight: 1.0,
        }
    }
}

impl SegTrainOptions {
    /// Cosine decay from `learning_rate` to `final_learning_rate`.
    pub fn learning_rate_at(&self, step: usize) -> f64 {
        cosine_decay(
            self.learning_rate,
            self.final_learning_rate,
            step,
            self.steps,
        )
    }
}

/// The truth of a batch, as zero-padded tensors.
struct SegTruth {
    /// One-hot classes times each cell's weight (0 on padding): `[batch, SEG_CLASSES, h, w]`.
    weighted_classes: Tensor<4>,
    /// The sum of the cells' weights.
    weight_sum: f32,
    /// `[batch, 2, h, w]`.
    offsets: Tensor<4>,
    /// 1 on true foreground cells: `[batch, 1, h, w]`.
    foreground: Tensor<4>,
}

fn truth_of(samples: &[&SegSample], options: &SegTrainOptions, device: &Device) -> SegTruth {
    let (w, h) = (samples[0].input.width, samples[0].input.height);
    let plane = w * h;
    let mut weight_sum = 0.0;
    let classes: Vec<Vec<f32>> = samples
        .iter()
        .map(|s| {
            let mut planes = vec![0.0; SEG_CLASSES * plane];
            for (c, &k) in s.classes.iter().enumerate() {
                let weight = if k > 0 {
                    options.foreground_weight
                } else {
                    1.0
                };
                planes[k as usize * plane + c] = weight;
                weight_sum += weight;
            }
            planes
        })
        .collect();
    let foreground: Vec<Vec<f32>> = samples
        .iter()
        .map(|s| s.classes.iter().map(|&k| f32::from(k > 0)).collect())
        .collect();
    let offsets: Vec<&[f32]> = samples.iter().map(|s| s.offsets.as_slice()).collect();
    let levels = options.levels;
    SegTruth {
        weighted_classes: stack_padded(&slices(&classes), SEG_CLASSES, (w, h), levels, device),
        weight_sum,
        offsets: stack_padded(&offsets, 2, (w, h), levels, device),
        foreground: stack_padded(&slices(&foreground), 1, (w, h), levels, device),
    }
}

fn slices(v: &[Vec<f32>]) -> Vec<&[f32]> {
    v.iter().map(Vec::as_slice).collect()
}

/// The loss of one batch: `(total, cross-entropy, offset L1 in cells)`.
///
/// # Shapes
/// `out`: `[batch, SEG_OUTPUT_CHANNELS, h, w]`.
fn seg_loss(out: Tensor<4>, truth: &SegTruth, offset_weight: f32) -> [Tensor<1>; 3] {
    let log_p = log_softmax(out.clone().narrow(1, 0, SEG_CLASSES), 1);
    let cross_entropy =
        (log_p * truth.weighted_classes.clone()).sum().neg() / truth.weight_sum.max(1.0);
    let cells = truth.foreground.clone().sum().clamp_min(1.0) * 2.0;
    let offset = ((out.narrow(1, SEG_CLASSES, 2) - truth.offsets.clone()).abs()
        * truth.foreground.clone())
    .sum()
        / cells;
    let total = cross_entropy.clone() + offset.clone() * offset_weight;
    [total, cross_entropy, offset * OFFSET_UNIT_CELLS]
}

/// One step's figures.
#[derive(Clone, Copy, Debug)]
pub struct SegStepReport {
    /// Step, loss and run length.
    pub step: StepReport,
    /// The cross-entropy term.
    pub cross_entropy: f32,
    /// Mean offset error on foreground cells, cells.
    pub offset_cells: f32,
}

/// Trains the segmentation network on `samples` into `out` (`segmentation.{json,bpk}` and
/// `segmentation.train.json`), resuming from the checkpoint there when `resume` is set.
/// `progress` sees every step; breaking from it stops the run after a checkpoint.
pub fn train_segmentation(
    samples: &[SegSample],
    options: &SegTrainOptions,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(SegStepReport) -> ControlFlow<()>,
) -> Result<TrainEnd, PerceptionError> {
    if samples.is_empty() {
        return Err(PerceptionError::Invalid("no training images".into()));
    }
    if options.batch_size == 0 || options.steps == 0 || options.levels == 0 {
        return Err(PerceptionError::Invalid(
            "segmentation training: steps, batch size and levels must be positive".into(),
        ));
    }
    let device = crate::stage1::compute_device().autodiff();
    device.seed(options.seed);
    let config = SegNetConfig::new(SEG_INPUT_CHANNELS, SEG_OUTPUT_CHANNELS)
        .with_base_channels(options.base_channels)
        .with_levels(options.levels);
    let checkpoint = Checkpoint {
        dir: out.join(format!("{SEG_WEIGHTS}.checkpoint")),
    };
    let optim = AdamWConfig::new()
        .with_weight_decay(options.weight_decay)
        .init();
    let (mut net, mut optim, start) =
        checkpoint.resume(resume, options, config.init(&device), optim)?;
    for step in start..options.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(
            options.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let drawn: Vec<SegSample> = (0..options.batch_size)
            .map(|_| {
                let s = &samples[rng.random_range(0..samples.len())];
                if rng.random_bool(0.5) {
                    s.mirrored()
                } else {
                    s.clone()
                }
            })
            .collect();
        let refs: Vec<&SegSample> = drawn.iter().collect();
        let inputs: Vec<&SegInput> = drawn.iter().map(|s| &s.input).collect();
        let truth = truth_of(&refs, options, &device);
        let out_t = net.forward(stack_inputs(&inputs, options.levels, &device));
        let [loss, cross_entropy, offset] = seg_loss(out_t, &truth, options.offset_weight);
        let scalar = |t: Tensor<1>| t.into_data().try_to_vec::<f32>().map_or(f32::NAN, |v| v[0]);
        let value = finite_loss(&loss, step)?;
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(options.learning_rate_at(step), net, grads);
        let done = step + 1;
        let flow = progress(SegStepReport {
            step: StepReport {
                step: done,
                steps: options.steps,
                loss: value,
            },
            cross_entropy: scalar(cross_entropy),
            offset_cells: scalar(offset),
        });
        let at = (done, options.steps, options.checkpoint_every);
        let stop = checkpoint_step(&checkpoint, at, flow, options, &net, &optim)?;
        if stop {
            return Ok(TrainEnd::Stopped { step: done });
        }
    }
    finish_run(
        WeightsPath::new(out, SEG_WEIGHTS),
        &config,
        net,
        options,
        &checkpoint,
    )
}

/// Mask AP and IoU over a dataset, percent.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegScores {
    /// COCO mask AP, the mean over IoU 0.50:0.05:0.95 and the categories.
    pub ap: f64,
    /// AP at IoU 0.5.
    pub ap50: f64,
    /// AP at IoU 0.75.
    pub ap75: f64,
    /// AP per category name.
    pub per_category_ap: BTreeMap<String, f64>,
    /// Mean over true objects of the IoU of the best-overlapping prediction (0 for none).
    pub mean_iou: f64,
    /// Share of true objects found with IoU ≥ 0.5 and the right category.
    pub recall50: f64,
    /// Share of true objects whose best-overlapping prediction has the right category.
    pub category_accuracy: f64,
    /// True objects scored (with at least [`MIN_VISIBLE_PIXELS`] pixels).
    pub objects: usize,
    /// Predicted instances.
    pub predictions: usize,
}

/// IoU thresholds of COCO's AP.
fn thresholds() -> [f64; 10] {
    std::array::from_fn(|k| 0.5 + 0.05 * k as f64)
}

/// What one image contributes to the scores.
#[derive(Clone, Debug, Default)]
pub struct ImageMatches {
    /// Per category and threshold: `(score, true positive)` of each prediction not ignored.
    detections: Vec<Vec<Vec<(f32, bool)>>>,
    /// True objects per category.
    truths: [usize; 3],
    /// Per true object: best IoU, and whether that prediction's category is right.
    best: Vec<(f64, bool)>,
    predictions: usize,
}

/// Matches `segmentation` against `image`'s true masks. True objects with fewer than
/// [`MIN_VISIBLE_PIXELS`] pixels are ignored: predictions that match one are not counted.
pub fn match_image(
    image: &RgbdImage,
    segmentation: &crate::segmentation::Segmentation,
) -> ImageMatches {
    let truths: Vec<(u8, usize, bool)> = image
        .meta
        .objects
        .iter()
        .filter_map(|o| {
            let c = o.category_index().ok()?;
            Some((o.id, c, o.visible_pixels >= MIN_VISIBLE_PIXELS))
        })
        .collect();
    let ids: Vec<u8> = truths.iter().map(|t| t.0).collect();
    let predicted = &segmentation.instances;
    let iou = mask_ious(
        &segmentation.instance,
        predicted.len(),
        &image.instance,
        &ids,
    );
    let mut m = ImageMatches {
        detections: vec![vec![Vec::new(); thresholds().len()]; CATEGORY_NAMES.len()],
        predictions: predicted.len(),
        ..Default::default()
    };
    for (t, &(_, c, scored)) in truths.iter().enumerate() {
        if scored {
            m.truths[c] += 1;
            let best = (0..predicted.len()).max_by(|&a, &b| iou[a][t].total_cmp(&iou[b][t]));
            m.best
                .push(best.map_or((0.0, false), |p| (iou[p][t], predicted[p].category == c)));
        }
    }
    let mut order: Vec<usize> = (0..predicted.len()).collect();
    order.sort_by(|&a, &b| predicted[b].score.total_cmp(&predicted[a].score));
    for (k, threshold) in thresholds().into_iter().enumerate() {
        let mut taken = vec![false; truths.len()];
        for &p in &order {
            let c = predicted[p].category;
            // The unmatched true object of the category with the highest IoU above threshold.
            let hit = (0..truths.len())
                .filter(|&t| truths[t].1 == c && !taken[t] && iou[p][t] >= threshold)
                .max_by(|&a, &b| iou[p][a].total_cmp(&iou[p][b]));
            match hit {
                Some(t) => {
                    taken[t] = true;
                    if truths[t].2 {
                        m.detections[c][k].push((predicted[p].score, true));
                    }
                }
                None => m.detections[c][k].push((predicted[p].score, false)),
            }
        }
    }
    m
}

/// COCO's 101-point interpolated average precision of `detections` against `truths`.
fn average_precision(mut detections: Vec<(f32, bool)>, truths: usize) -> f64 {
    if truths == 0 {
        return 0.0;
    }
    detections.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut points = Vec::with_capacity(detections.len());
    let mut tp = 0usize;
    for (k, &(_, hit)) in detections.iter().enumerate() {
        tp += usize::from(hit);
        points.push((tp as f64 / truths as f64, tp as f64 / (k + 1) as f64));
    }
    // Precision made monotone from the right.
    for k in (0..points.len().saturating_sub(1)).rev() {
        points[k].1 = points[k].1.max(points[k + 1].1);
    }
    (0..=100)
        .map(|r| {
            let recall = r as f64 / 100.0;
            points
                .iter()
                .find(|p| p.0 >= recall - 1e-12)
                .map_or(0.0, |p| p.1)
        })
        .sum::<f64>()
        / 101.0
}

/// The scores of every image's matches.
pub fn seg_scores(images: &[ImageMatches]) -> SegScores {
    let categories = CATEGORY_NAMES.len();
    let truths: Vec<usize> = (0..categories)
        .map(|c| images.iter().map(|m| m.truths[c]).sum())
        .collect();
    let present: Vec<usize> = (0..categories).filter(|&c| truths[c] > 0).collect();
    let ap_at = |c: usize, k: usize| {
        let d: Vec<(f32, bool)> = images
            .iter()
            .flat_map(|m| m.detections[c][k].iter().copied())
            .collect();
        average_precision(d, truths[c])
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let per_category: Vec<f64> = present
        .iter()
        .map(|&c| {
            mean(
                &(0..thresholds().len())
                    .map(|k| ap_at(c, k))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let at = |k: usize| mean(&present.iter().map(|&c| ap_at(c, k)).collect::<Vec<_>>());
    let best: Vec<(f64, bool)> = images.iter().flat_map(|m| m.best.iter().copied()).collect();
    let objects = best.len();
    let share = |f: &dyn Fn(&(f64, bool)) -> bool| {
        100.0 * best.iter().filter(|b| f(b)).count() as f64 / objects.max(1) as f64
    };
    SegScores {
        ap: 100.0 * mean(&per_category),
        ap50: 100.0 * at(0),
        ap75: 100.0 * at(5),
        per_category_ap: present
            .iter()
            .zip(&per_category)
            .map(|(&c, &ap)| (CATEGORY_NAMES[c].to_owned(), 100.0 * ap))
            .collect(),
        mean_iou: 100.0 * mean(&best.iter().map(|b| b.0).collect::<Vec<_>>()),
        recall50: share(&|b| b.0 >= 0.5 && b.1),
        category_accuracy: share(&|b| b.1),
        objects,
        predictions: images.iter().map(|m| m.predictions).sum(),
    }
}

/// Segments every image of the dataset at `dir` and scores the masks; `on_image` is called
/// once per image.
pub fn evaluate_segmentation(
    segmenter: &Segmenter,
    dir: &Path,
    device: &Device,
    on_image: &(dyn Fn() + Sync),
) -> Result<(DatasetInfo, SegScores), PerceptionError> {
    let info = DatasetInfo::read(dir)?;
    let mut matches = Vec::with_capacity(info.images);
    for index in 0..info.images {
        let image = RgbdImage::read(&DatasetInfo::image_dir(dir, index))?;
        let segmentation = segmenter.segment(&image, device)?;
        matches.push(match_image(&image, &segmentation));
        on_image();
    }
    Ok((info, seg_scores(&matches)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn average_precision_of_known_rankings() {
        // All hits before any miss: full precision at every recall.
        assert!(
            (average_precision(vec![(0.9, true), (0.8, true), (0.1, false)], 2) - 1.0).abs()
                < 1e-12
        );
        // A miss ranked first: precision 1/2 at recall 1/2, 2/3 at recall 1.
        let ap = average_precision(vec![(0.9, false), (0.8, true), (0.7, true)], 2);
        assert!((ap - 2.0 / 3.0).abs() < 1e-12, "{ap}");
        // One of two objects found: precision 1 up to recall 1/2 (51 of 101 points).
        let ap = average_precision(vec![(0.9, true)], 2);
        assert!((ap - 51.0 / 101.0).abs() < 1e-12, "{ap}");
        assert_eq!(average_precision(Vec::new(), 3), 0.0);
    }

    #[test]
    fn mask_ious_of_known_masks() {
        // Truth: id 5 on pixels 0..4; prediction 1 on pixels 2..6, prediction 2 on 8..10.
        let truth = [5, 5, 5, 5, 0, 0, 0, 0, 0, 0];
        let predicted = [0, 0, 1, 1, 1, 1, 0, 0, 2, 2];
        let iou = mask_ious(&predicted, 2, &truth, &[5]);
        assert!((iou[0][0] - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(iou[1][0], 0.0);
    }
}

#[cfg(test)]
mod training_tests {
    use super::*;
    use crate::segmentation::tests::image_with;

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

    #[test]
    fn a_tiny_run_lowers_the_loss() -> Result<(), PerceptionError> {
        let samples: Vec<SegSample> = (0..4)
            .map(|k| {
                let x = 4 + 8 * k;
                SegSample::from_image(&image_with(64, 32, &[(1, k % 3, [x, 8, x + 16, 28])]))
            })
            .collect::<Result<_, _>>()?;
        let options = SegTrainOptions {
            steps: 40,
            batch_size: 2,
            base_channels: 8,
            levels: 2,
            checkpoint_every: 1000,
            ..SegTrainOptions::default()
        };
        let out = std::env::temp_dir().join(format!("clearbench-seg-{}", std::process::id()));
        let mut losses = Vec::new();
        let end = train_segmentation(&samples, &options, &out, false, &mut |r| {
            losses.push(r.step.loss);
            ControlFlow::Continue(())
        })?;
        let first: f32 = losses[..5].iter().sum::<f32>() / 5.0;
        let last: f32 = losses[35..].iter().sum::<f32>() / 5.0;
        assert!(last < 0.75 * first, "loss {first} → {last}");
        let device = crate::stage1::compute_device();
        // An untrained category head beside the trained dense network.
        let head = crate::classifier::CategoryNetConfig::new(crate::stage1::DEPTH_INPUT_CHANNELS);
        WeightsPath::new(&out, crate::classifier::CLASSIFIER_WEIGHTS)
            .save(&head, head.init(&device))?;
        let segmenter = Segmenter::load(&out, &device)?;
        let s = segmenter.segment(&image_with(64, 32, &[(1, 0, [20, 8, 36, 28])]), &device)?;
        assert!(s.instance.len() == 64 * 32);
        std::fs::remove_dir_all(&out)
            .map_err(|source| PerceptionError::Io { path: out, source })?;
        assert!(matches!(end, TrainEnd::Finished { .. }));
        Ok(())
    }
}
