//! Training the instance segmentation of [`crate::inference::segmentation`].
//!
//! - Loss: cross-entropy of the classes, foreground cells weighted by
//!   [`SegTrainOptions::foreground_weight`], plus the L1 error of the offsets on the true
//!   foreground cells (Panoptic-DeepLab's offset loss).
//! - Runs are seeded and resumable like stage 1's: batch `k` is drawn from `(seed, k)` and a
//!   checkpoint is written every `checkpoint_every` steps.

use std::ops::ControlFlow;
use std::path::Path;

use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::core::device::compute_device;
use crate::core::error::PerceptionError;
use crate::core::weights::WeightsPath;
use crate::data::segmentation::{
    OFFSET_UNIT_CELLS, SEG_CLASSES, SEG_INPUT_CHANNELS, SEG_OUTPUT_CHANNELS, SegInput, SegSample,
    stack_inputs, stack_padded,
};
use crate::models::nets::{SEG_WEIGHTS, SegNet, SegNetConfig};
use crate::training::run::{
    Checkpoint, RunOptions, Schedule, StepReport, TrainEnd, finish_run, optimize,
};

/// Options of a segmentation training run, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegTrainOptions {
    /// The run: 2000 steps of 8 images, a rate decaying from 2e-3 to 1e-4 along a half
    /// cosine, weight decay 1e-4, seed 0, a checkpoint every 250 steps.
    #[serde(flatten)]
    pub run: RunOptions,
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
            run: RunOptions {
                steps: 2000,
                batch_size: 8,
                learning_rate: 2e-3,
                schedule: Schedule::Cosine {
                    final_learning_rate: 1e-4,
                },
                weight_decay: 1e-4,
                seed: 0,
                checkpoint_every: 250,
            },
            base_channels: 8,
            levels: 4,
            foreground_weight: 4.0,
            offset_weight: 1.0,
        }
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
    let run = &options.run;
    if run.batch_size == 0 || run.steps == 0 || options.levels == 0 {
        return Err(PerceptionError::Invalid(
            "segmentation training: steps, batch size and levels must be positive".into(),
        ));
    }
    let device = compute_device().autodiff();
    device.seed(run.seed);
    let config = SegNetConfig::new(SEG_INPUT_CHANNELS, SEG_OUTPUT_CHANNELS)
        .with_base_channels(options.base_channels)
        .with_levels(options.levels);
    let checkpoint = Checkpoint {
        dir: out.join(format!("{SEG_WEIGHTS}.checkpoint")),
    };
    let resumed = checkpoint.resume(resume, options, config.init(&device), run.optimizer())?;
    let loss_at = |net: &SegNet, step: usize| {
        let drawn = run.mirrored_batch(samples, step, SegSample::mirrored);
        let refs: Vec<&SegSample> = drawn.iter().collect();
        let inputs: Vec<&SegInput> = drawn.iter().map(|s| &s.input).collect();
        let truth = truth_of(&refs, options, &device);
        let out_t = net.forward(stack_inputs(&inputs, options.levels, &device));
        let [loss, cross_entropy, offset] = seg_loss(out_t, &truth, options.offset_weight);
        Ok((loss, (cross_entropy, offset)))
    };
    let scalar = |t: Tensor<1>| t.into_data().try_to_vec::<f32>().map_or(f32::NAN, |v| v[0]);
    let report = |done, loss, (cross_entropy, offset)| {
        progress(SegStepReport {
            step: StepReport {
                step: done,
                steps: run.steps,
                loss,
            },
            cross_entropy: scalar(cross_entropy),
            offset_cells: scalar(offset),
        })
    };
    let net = match optimize(run, resumed, &checkpoint, options, loss_at, report)? {
        Ok(net) => net,
        Err(step) => return Ok(TrainEnd::Stopped { step }),
    };
    finish_run(
        WeightsPath::new(out, SEG_WEIGHTS),
        &config,
        net,
        options,
        &checkpoint,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::image_with;
    use crate::inference::segmentation::segmenter::Segmenter;

    #[test]
    fn a_tiny_run_lowers_the_loss() -> Result<(), PerceptionError> {
        let samples: Vec<SegSample> = (0..4)
            .map(|k| {
                let x = 4 + 8 * k;
                SegSample::from_image(&image_with(64, 32, &[(1, k % 3, [x, 8, x + 16, 28])]))
            })
            .collect::<Result<_, _>>()?;
        let defaults = SegTrainOptions::default();
        let options = SegTrainOptions {
            run: RunOptions {
                steps: 40,
                batch_size: 2,
                checkpoint_every: 1000,
                ..defaults.run
            },
            base_channels: 8,
            levels: 2,
            ..defaults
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
        let device = compute_device();
        // An untrained category head beside the trained dense network.
        let head = crate::models::classifier::CategoryNetConfig::new(
            crate::data::stage1_input::DEPTH_INPUT_CHANNELS,
        );
        WeightsPath::new(&out, crate::models::classifier::CLASSIFIER_WEIGHTS)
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
