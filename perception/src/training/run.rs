//! What every training run shares: its options ([`RunOptions`]: length, batch, AdamW and its
//! learning-rate [`Schedule`], seed, checkpoints), the step loop (`optimize`) with its loss
//! check, the checkpoint written every `checkpoint_every` steps through temporary files and
//! resumed from, and the end of a run (weights, config and options written, checkpoint
//! removed).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::Tensor;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::core::error::PerceptionError;
use crate::core::weights::{WeightsPath, load_module, rename, save_module};

/// How a run's learning rate moves from step to step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "schedule", rename_all = "snake_case")]
pub enum Schedule {
    /// The peak rate throughout.
    Constant,
    /// A half cosine from the peak rate to `final_learning_rate` over the run.
    Cosine {
        /// The rate at the end of the run.
        final_learning_rate: f64,
    },
    /// Linear warm-up over `warmup_steps` (at most a tenth of the run), the peak rate, then
    /// a half cosine to zero from `anneal_point` (a fraction) of the run: the paper's stage-2
    /// schedule.
    WarmupAnneal {
        /// Steps of the linear warm-up.
        warmup_steps: usize,
        /// Fraction of the run after which the rate anneals.
        anneal_point: f64,
    },
}

/// What every training run is given, whatever it trains; each network's options hold one
/// beside their own fields, and save it flattened into `NAME.train.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunOptions {
    /// Optimizer steps.
    pub steps: usize,
    /// Samples (patches, objects or images) per step.
    pub batch_size: usize,
    /// Peak AdamW learning rate.
    pub learning_rate: f64,
    /// How the rate moves over the run.
    #[serde(flatten)]
    pub schedule: Schedule,
    /// AdamW weight decay.
    pub weight_decay: f32,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// Steps between checkpoints.
    pub checkpoint_every: usize,
}

impl RunOptions {
    /// The learning rate of optimizer step `step` (0-based).
    pub fn learning_rate_at(&self, step: usize) -> f64 {
        match self.schedule {
            Schedule::Constant => self.learning_rate,
            Schedule::Cosine {
                final_learning_rate,
            } => cosine_decay(self.learning_rate, final_learning_rate, step, self.steps),
            Schedule::WarmupAnneal {
                warmup_steps,
                anneal_point,
            } => {
                let warmup = warmup_steps.min(self.steps / 10).max(1);
                if step < warmup {
                    return self.learning_rate * (step + 1) as f64 / warmup as f64;
                }
                let start = (anneal_point * self.steps as f64) as usize;
                if step < start {
                    return self.learning_rate;
                }
                let x = (step - start) as f64 / (self.steps - start).max(1) as f64;
                self.learning_rate * 0.5 * (1.0 + (std::f64::consts::PI * x).cos())
            }
        }
    }

    /// The seed of step `step`'s batch draws.
    pub fn step_seed(&self, step: usize) -> u64 {
        self.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
    }

    /// Step `step`'s batch: `batch_size` samples drawn with replacement from the step's
    /// generator, each mirrored (by `mirror`) with probability ½.
    pub(crate) fn mirrored_batch<T: Clone>(
        &self,
        samples: &[T],
        step: usize,
        mirror: impl Fn(&T) -> T,
    ) -> Vec<T> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.step_seed(step));
        (0..self.batch_size)
            .map(|_| {
                let s = &samples[rng.random_range(0..samples.len())];
                if rng.random_bool(0.5) {
                    mirror(s)
                } else {
                    s.clone()
                }
            })
            .collect()
    }

    /// The run's optimizer: AdamW with this weight decay.
    pub(crate) fn optimizer(&self) -> ModuleOptimizer {
        AdamWConfig::new()
            .with_weight_decay(self.weight_decay)
            .init()
    }
}

/// Runs the optimizer steps `start..run.steps` of every network's training: `loss_at(model,
/// step)` gives the step's loss (and whatever the run reports beside it), which must be
/// finite; a backward pass and an optimizer step at the schedule's rate follow; `progress`
/// sees the steps done, the loss and the extra, and breaking from it stops the run. The
/// checkpoint is written every `run.checkpoint_every` steps and when the run stops early.
/// Returns the trained model, or the step the run stopped at.
pub(crate) fn optimize<M: Module, O: Serialize, R>(
    run: &RunOptions,
    (mut model, mut optim, start): (M, ModuleOptimizer, usize),
    checkpoint: &Checkpoint,
    options: &O,
    mut loss_at: impl FnMut(&M, usize) -> Result<(Tensor<1>, R), PerceptionError>,
    mut progress: impl FnMut(usize, f32, R) -> ControlFlow<()>,
) -> Result<Result<M, usize>, PerceptionError> {
    for step in start..run.steps {
        let (loss, extra) = loss_at(&model, step)?;
        let value = finite_loss(&loss, step)?;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(run.learning_rate_at(step), model, grads);
        let done = step + 1;
        let flow = progress(done, value, extra);
        let at = (done, run.steps, run.checkpoint_every);
        if checkpoint_step(checkpoint, at, flow, options, &model, &optim)? {
            return Ok(Err(done));
        }
    }
    Ok(Ok(model))
}

/// The learning rate at `step` of `steps`, decaying from `start` to `end` along a half cosine.
pub fn cosine_decay(start: f64, end: f64, step: usize, steps: usize) -> f64 {
    let x = step as f64 / steps.max(1) as f64;
    end + (start - end) * 0.5 * (1.0 + (std::f64::consts::PI * x).cos())
}

/// The value of a one-element loss; a non-finite one is an error naming the step.
pub(crate) fn finite_loss(loss: &Tensor<1>, step: usize) -> Result<f32, PerceptionError> {
    let value = loss
        .clone()
        .into_data()
        .try_to_vec::<f32>()
        .map_or(f32::NAN, |v| v[0]);
    if !value.is_finite() {
        return Err(PerceptionError::Invalid(format!(
            "step {step}: the loss is {value}; lower the learning rate"
        )));
    }
    Ok(value)
}

/// After `done` of `steps` steps: writes the checkpoint every `every` steps (not after the
/// last) and when `flow` stops the run early. Returns whether the run stops here.
pub(crate) fn checkpoint_step<O: Serialize, M: Module>(
    checkpoint: &Checkpoint,
    (done, steps, every): (usize, usize, usize),
    flow: ControlFlow<()>,
    options: &O,
    model: &M,
    optim: &ModuleOptimizer,
) -> Result<bool, PerceptionError> {
    let stop = flow.is_break() && done < steps;
    if stop || (done % every.max(1) == 0 && done < steps) {
        checkpoint.write(done, options, model.clone(), optim)?;
    }
    Ok(stop)
}

/// Ends a finished run: the weights and config under `weights`, the run's options beside
/// them (`NAME.train.json`), and the checkpoint removed.
pub(crate) fn finish_run<C: burn::config::Config, M: Module, O: Serialize>(
    weights: WeightsPath,
    config: &C,
    model: M,
    options: &O,
    checkpoint: &Checkpoint,
) -> Result<TrainEnd, PerceptionError> {
    let parameters = model.num_params();
    weights.save(config, model)?;
    write_options(
        &weights.dir.join(format!("{}.train.json", weights.name)),
        options,
    )?;
    checkpoint.remove()?;
    Ok(TrainEnd::Finished {
        weights,
        parameters,
    })
}

/// One step's figures, for progress displays.
#[derive(Clone, Copy, Debug)]
pub struct StepReport {
    /// Steps done.
    pub step: usize,
    /// Steps of the run.
    pub steps: usize,
    /// The step's loss.
    pub loss: f32,
}

/// The checkpoint of a run in `dir`: weights, optimizer state, and the step reached with the
/// options it was reached with (stage 1's and stage 2's runs alike).
#[derive(Clone, Debug)]
pub(crate) struct Checkpoint {
    pub(crate) dir: PathBuf,
}

#[derive(Serialize, Deserialize)]
struct CheckpointState<O> {
    step: usize,
    options: O,
}

impl Checkpoint {
    fn state(&self) -> PathBuf {
        self.dir.join("state.json")
    }

    fn read<O: DeserializeOwned>(&self) -> Result<Option<CheckpointState<O>>, PerceptionError> {
        let path = self.state();
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|source| PerceptionError::Io {
            path: path.clone(),
            source,
        })?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| PerceptionError::Format {
                path,
                reason: e.to_string(),
            })
    }

    /// Continues from this checkpoint when there is one and `resume` is set: the model and
    /// optimizer as saved, and the step to go on from. A checkpoint without `resume`, or one
    /// written with other options, is an error.
    pub(crate) fn resume<O: DeserializeOwned + PartialEq, M: Module>(
        &self,
        resume: bool,
        options: &O,
        model: M,
        optim: ModuleOptimizer,
    ) -> Result<(M, ModuleOptimizer, usize), PerceptionError> {
        match (self.read::<O>()?, resume) {
            (Some(state), true) => {
                if state.options != *options {
                    return Err(PerceptionError::Invalid(format!(
                        "{}: the checkpoint was written with other options; resume with the same ones",
                        self.state().display()
                    )));
                }
                let model = load_module(&self.dir.join("model.bpk"), model)?;
                let opt = self.dir.join("optimizer.bpk");
                let optim = optim.load(&opt).map_err(|e| PerceptionError::Format {
                    path: opt,
                    reason: e.to_string(),
                })?;
                Ok((model, optim, state.step))
            }
            (Some(state), false) => Err(PerceptionError::Invalid(format!(
                "{} holds a checkpoint at step {}: pass --resume, or choose another --out",
                self.dir.display(),
                state.step
            ))),
            (None, _) => Ok((model, optim, 0)),
        }
    }

    pub(crate) fn write<O: Serialize, M: Module>(
        &self,
        step: usize,
        options: &O,
        model: M,
        optim: &ModuleOptimizer,
    ) -> Result<(), PerceptionError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| PerceptionError::Io { path, source }
        };
        std::fs::create_dir_all(&self.dir).map_err(io(&self.dir))?;
        save_module(&self.dir.join("model.bpk"), model)?;
        let opt = self.dir.join("optimizer.bpk");
        let tmp = opt.with_extension("partial");
        optim.save(&tmp).map_err(|e| PerceptionError::Format {
            path: opt.clone(),
            reason: e.to_string(),
        })?;
        rename(&tmp, &opt)?;
        let state = serde_json::to_string_pretty(&CheckpointState { step, options })
            .map_err(|e| PerceptionError::Invalid(e.to_string()))?;
        let path = self.state();
        let tmp = path.with_extension("partial");
        std::fs::write(&tmp, state).map_err(io(&path))?;
        rename(&tmp, &path)
    }

    /// Deletes the checkpoint once its run has finished.
    pub(crate) fn remove(&self) -> Result<(), PerceptionError> {
        if self.dir.is_dir() {
            std::fs::remove_dir_all(&self.dir).map_err(|source| PerceptionError::Io {
                path: self.dir.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum TrainEnd {
    /// All steps done; the weights are written.
    Finished {
        /// Weights and config written.
        weights: WeightsPath,
        /// Parameters of the trained network(s).
        parameters: usize,
    },
    /// Stopped by the progress callback after `step` steps, with a checkpoint to resume from.
    Stopped {
        /// Steps done.
        step: usize,
    },
}

/// Writes a run's options as JSON beside its weights.
pub(crate) fn write_options<O: Serialize>(path: &Path, options: &O) -> Result<(), PerceptionError> {
    let text = serde_json::to_string_pretty(options)
        .map_err(|e| PerceptionError::Invalid(e.to_string()))?;
    std::fs::write(path, text).map_err(|source| PerceptionError::Io {
        path: path.to_owned(),
        source,
    })
}
