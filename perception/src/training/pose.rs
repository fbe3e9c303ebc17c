//! Training TransNet's second stage: seeded AdamW runs with the paper's warm-up and late
//! cosine annealing; every step draws fresh point samples of its objects, and the weights
//! are checkpointed.

use std::ops::ControlFlow;
use std::path::Path;

use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::Tensor;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::core::device::compute_device;
use crate::core::error::PerceptionError;
use crate::core::tensor::to_vec;
use crate::core::weights::WeightsPath;
use crate::data::point_cloud::DEFAULT_POINTS;
use crate::data::samples::PoseSample;
use crate::models::pose_net::{CloudInput, Embedding, POSE_WEIGHTS, PoseNetConfig};
use crate::training::calibration::{calibrate, scale_priors, size_ranges};
use crate::training::pose_loss::{LossTerms, pose_batch, pose_loss};
use crate::training::run::{Checkpoint, write_options};

/// Options of a stage-2 run, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseTrainOptions {
    /// Optimizer steps. Default 3000.
    pub steps: usize,
    /// Objects per step. Default 16.
    pub batch_size: usize,
    /// Points per cloud. Default [`DEFAULT_POINTS`].
    pub points: usize,
    /// Peak AdamW learning rate. Default 1e-3.
    pub learning_rate: f64,
    /// Linear warm-up steps. Default 1000 (the paper's), at most a tenth of the run.
    pub warmup_steps: usize,
    /// Fraction of the run after which the rate anneals (cosine) to zero. Default 0.72
    /// (the paper's).
    pub anneal_point: f64,
    /// AdamW weight decay. Default 1e-4.
    pub weight_decay: f32,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// Steps between checkpoints. Default 250.
    pub checkpoint_every: usize,
    /// Embedding of the points. Default Pointformer (TransNet).
    #[serde(default = "pointformer")]
    pub embedding: Embedding,
    /// What each point carries. Default the generalized point cloud (TransNet).
    #[serde(default = "generalized")]
    pub input: CloudInput,
}

fn pointformer() -> Embedding {
    Embedding::Pointformer
}

fn generalized() -> CloudInput {
    CloudInput::Generalized
}

impl PoseTrainOptions {
    /// The baseline (GPV-Pose-like): the same decoders on a plain point cloud with the
    /// 3D-GCN-style embedding, on 128 points (its neighbourhood convolutions cost about as
    /// much per step on 128 points as the Pointformer on 256 here).
    pub fn baseline() -> Self {
        Self {
            embedding: Embedding::Gcn,
            input: CloudInput::Plain,
            points: 128,
            ..Self::default()
        }
    }
}

impl Default for PoseTrainOptions {
    fn default() -> Self {
        Self {
            steps: 3000,
            batch_size: 16,
            points: DEFAULT_POINTS,
            learning_rate: 1e-3,
            warmup_steps: 1000,
            anneal_point: 0.72,
            weight_decay: 1e-4,
            seed: 0,
            checkpoint_every: 250,
            embedding: Embedding::Pointformer,
            input: CloudInput::Generalized,
        }
    }
}

impl PoseTrainOptions {
    /// Linear warm-up, flat, then cosine annealing from the anneal point.
    pub fn learning_rate_at(&self, step: usize) -> f64 {
        let warmup = self.warmup_steps.min(self.steps / 10).max(1);
        if step < warmup {
            return self.learning_rate * (step + 1) as f64 / warmup as f64;
        }
        let start = (self.anneal_point * self.steps as f64) as usize;
        if step < start {
            return self.learning_rate;
        }
        let x = (step - start) as f64 / (self.steps - start).max(1) as f64;
        self.learning_rate * 0.5 * (1.0 + (std::f64::consts::PI * x).cos())
    }
}

/// One step's figures, for progress displays.
#[derive(Clone, Copy, Debug)]
pub struct PoseStepReport {
    /// Steps done.
    pub step: usize,
    /// Steps of the run.
    pub steps: usize,
    /// The step's weighted loss.
    pub loss: f32,
    /// Its main terms.
    pub terms: LossTerms,
}

fn scalar(t: Tensor<1>) -> f32 {
    to_vec(t).map_or(f32::NAN, |v| v.first().copied().unwrap_or(f32::NAN))
}

/// Trains stage 2 on `samples` and writes `pose.{json,bpk}` and `pose.train.json` into
/// `out`. Every `checkpoint_every` steps the weights, the optimizer's state and the step go
/// to `out/pose.checkpoint/`; with `resume`, a run continues from there. `progress` sees every step; breaking from it stops after a checkpoint.
/// Returns the weights written, or `None` when stopped.
pub fn train_pose(
    samples: &[PoseSample],
    options: &PoseTrainOptions,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(PoseStepReport) -> ControlFlow<()>,
) -> Result<Option<WeightsPath>, PerceptionError> {
    if samples.is_empty() {
        return Err(PerceptionError::Invalid("no training objects".into()));
    }
    if options.steps == 0 || options.batch_size == 0 || options.points == 0 {
        return Err(PerceptionError::Invalid(
            "steps, batch size and points must be at least 1".into(),
        ));
    }
    let device = compute_device().autodiff();
    device.seed(options.seed);
    let priors = scale_priors(samples);
    let (ratios, _) = calibrate(samples, &priors);
    let config = PoseNetConfig {
        points: options.points,
        embedding: options.embedding,
        input: options.input,
        silhouette_base_ratio: Some(ratios),
        silhouette_size_range_m: Some(size_ranges(samples)),
        ..PoseNetConfig::new(priors)
    };
    let checkpoint = Checkpoint {
        dir: out.join(format!("{POSE_WEIGHTS}.checkpoint")),
    };
    let optim = AdamWConfig::new()
        .with_weight_decay(options.weight_decay)
        .init();
    let (mut model, mut optim, start) =
        checkpoint.resume(resume, options, config.init(&device), optim)?;
    for step in start..options.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(
            options.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let drawn: Vec<&PoseSample> = (0..options.batch_size)
            .map(|_| &samples[rng.random_range(0..samples.len())])
            .collect();
        let (input, truth) = pose_batch(&config, &drawn, &mut rng, &device)?;
        let out_t = model.forward(input);
        let (loss, [l_t, l_rz, l_s]) = pose_loss(&out_t, &truth);
        let value = scalar(loss.clone());
        if !value.is_finite() {
            return Err(PerceptionError::Invalid(format!(
                "step {step}: the loss is {value}; lower the learning rate"
            )));
        }
        let terms = LossTerms {
            translation: scalar(l_t),
            axis_z: scalar(l_rz),
            scale: scalar(l_s),
        };
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(options.learning_rate_at(step), model, grads);
        let done = step + 1;
        let flow = progress(PoseStepReport {
            step: done,
            steps: options.steps,
            loss: value,
            terms,
        });
        let stop = flow.is_break() && done < options.steps;
        if stop || (done % options.checkpoint_every.max(1) == 0 && done < options.steps) {
            checkpoint.write(done, options, model.clone(), &optim)?;
        }
        if stop {
            return Ok(None);
        }
    }
    let weights = WeightsPath::new(out, POSE_WEIGHTS);
    weights.save(&config, model)?;
    write_options(&out.join(format!("{POSE_WEIGHTS}.train.json")), options)?;
    checkpoint.remove()?;
    Ok(Some(weights))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learning_rate_warms_up_then_anneals_late() {
        let o = PoseTrainOptions {
            steps: 1000,
            warmup_steps: 1000,
            ..Default::default()
        };
        // Warm-up is capped at a tenth of the run.
        assert!((o.learning_rate_at(0) - 1e-5).abs() < 1e-12);
        assert!((o.learning_rate_at(99) - 1e-3).abs() < 1e-12);
        assert!((o.learning_rate_at(500) - 1e-3).abs() < 1e-12);
        assert!((o.learning_rate_at(720) - 1e-3).abs() < 1e-12);
        assert!(o.learning_rate_at(860) < 0.6e-3 && o.learning_rate_at(860) > 0.4e-3);
        assert!(o.learning_rate_at(999) < 1e-6);
    }
}
