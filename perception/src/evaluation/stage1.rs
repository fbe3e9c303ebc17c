//! The paper's Table 4: depth and normal accuracy of stage 1 on the transparent pixels of
//! object patches, with and without consistency training, beside the raw sensor.

use burn::tensor::Device;
use rayon::prelude::*;

use crate::core::error::PerceptionError;
use crate::data::samples::Sample;
use crate::data::stage1_input::{PatchEstimate, Stage1Input};
use crate::evaluation::metrics::{
    DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics,
};
use crate::inference::stage1::Stage1;

/// Patches per forward pass.
const EVAL_BATCH: usize = 16;

/// Table 4 over a set of samples.
#[derive(Clone, Debug)]
pub struct Stage1Evaluation {
    /// Object patches scored.
    pub patches: usize,
    /// Completed depth of the consistency-trained pair.
    pub depth_with_consistency: DepthMetrics,
    /// Completed depth of the separately trained pair.
    pub depth_without_consistency: DepthMetrics,
    /// The sensor's own depth on the same pixels (no return counts as depth 0).
    pub depth_raw_sensor: DepthMetrics,
    /// Normals of the consistency-trained pair.
    pub normals_with_consistency: NormalMetrics,
    /// Normals of the separately trained pair.
    pub normals_without_consistency: NormalMetrics,
}

/// Scores of one model on a set of samples.
#[derive(Clone, Copy, Debug, Default)]
pub struct Scores {
    /// Depth on the masked pixels with a known truth.
    pub depth: DepthAccumulator,
    /// Normals on the masked pixels.
    pub normals: NormalAccumulator,
}

impl Scores {
    fn add(&mut self, sample: &Sample, estimate: &PatchEstimate) {
        let plane = sample.input.size * sample.input.size;
        for p in (0..plane).filter(|&p| sample.input.mask[p] > 0.5) {
            self.depth.add(estimate.depth_m[p], sample.depth_gt[p]);
            let at = |v: &[f32]| [v[p], v[plane + p], v[2 * plane + p]];
            self.normals
                .add(at(&estimate.normals), at(&sample.normal_gt));
        }
    }
}

/// Runs `model` over `samples` on `device` and scores it; `on_batch` is called with the
/// number of patches of each batch done.
pub fn score(
    model: &Stage1,
    samples: &[Sample],
    device: &Device,
    on_batch: &(dyn Fn(usize) + Sync),
) -> Result<Scores, PerceptionError> {
    let mut scores = Scores::default();
    for chunk in samples.chunks(EVAL_BATCH) {
        let inputs: Vec<&Stage1Input> = chunk.iter().map(|s| &s.input).collect();
        let estimates = model.estimate(&inputs, device)?;
        for (sample, estimate) in chunk.iter().zip(&estimates) {
            scores.add(sample, estimate);
        }
        on_batch(chunk.len());
    }
    Ok(scores)
}

/// The raw sensor's depth accuracy on the masked pixels of `samples`.
pub fn raw_sensor(samples: &[Sample]) -> DepthAccumulator {
    samples
        .par_iter()
        .map(|s| {
            let mut acc = DepthAccumulator::default();
            for (p, m) in s.input.mask.iter().enumerate() {
                if *m > 0.5 {
                    acc.add(s.depth_raw[p], s.depth_gt[p]);
                }
            }
            acc
        })
        .reduce(DepthAccumulator::default, |mut a, b| {
            a.merge(&b);
            a
        })
}

/// Table 4 for the two pairs.
pub fn evaluate(
    with_consistency: &Stage1,
    without_consistency: &Stage1,
    samples: &[Sample],
    device: &Device,
    on_batch: &(dyn Fn(usize) + Sync),
) -> Result<Stage1Evaluation, PerceptionError> {
    let empty = || PerceptionError::Invalid("no transparent pixels to score".into());
    let with = score(with_consistency, samples, device, on_batch)?;
    let without = score(without_consistency, samples, device, on_batch)?;
    Ok(Stage1Evaluation {
        patches: samples.len(),
        depth_with_consistency: with.depth.finish().ok_or_else(empty)?,
        depth_without_consistency: without.depth.finish().ok_or_else(empty)?,
        depth_raw_sensor: raw_sensor(samples).finish().ok_or_else(empty)?,
        normals_with_consistency: with.normals.finish().ok_or_else(empty)?,
        normals_without_consistency: without.normals.finish().ok_or_else(empty)?,
    })
}
