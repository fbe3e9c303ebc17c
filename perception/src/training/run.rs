//! What every training run shares: the learning-rate schedule, the loss check, the
//! checkpoint written every `checkpoint_every` steps through temporary files and resumed
//! from, and the end of a run (weights, config and options written, checkpoint removed).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::Tensor;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::core::error::PerceptionError;
use crate::core::weights::{WeightsPath, load_module, rename, save_module};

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
