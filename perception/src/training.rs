//! Training stage 1: samples from a dataset, batches, and the three runs of the paper —
//! `F_D` with `L_d`, `F_SN` with `L_s` (on true depth, so that it can serve as the frozen
//! perceptual network), then both together with `L_d + L_s + L_con`.
//!
//! Runs are seeded and resumable: the batch of step `k` is drawn from a generator seeded by
//! `(seed, k)`, and a checkpoint (weights, optimizer state, step) is written every
//! `checkpoint_every` steps through temporary files.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::PerceptionError;
use crate::dataset::{DatasetInfo, ObjectAnnotation, RgbdImage};
use crate::losses::{consistency_loss, depth_loss, normal_loss};
use crate::nets::{DepthNet, DepthNetConfig, NormalNet, NormalNetConfig};
use crate::patch::Patch;
use crate::stage1::{
    Stage1Batch, Stage1Config, Stage1Input, Stage1Model, WeightsPath, load_module, mirror_planes,
    rename, save_module, stack,
};

/// Objects with fewer visible pixels are not used.
pub const MIN_VISIBLE_PIXELS: u32 = 100;

/// A training or test example: one object's prepared patch and its truth.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The networks' input.
    pub input: Stage1Input,
    /// Sensor depth, m (0 = no return), 1 plane.
    pub depth_raw: Vec<f32>,
    /// True depth, m (0 = unknown), 1 plane.
    pub depth_gt: Vec<f32>,
    /// True normals, camera frame, 3 planes.
    pub normal_gt: Vec<f32>,
}

impl Sample {
    /// Prepares `patch`; see [`Stage1Input::from_patch`] for the failures.
    pub fn from_patch(patch: &Patch) -> Result<Self, PerceptionError> {
        Ok(Self {
            input: Stage1Input::from_patch(patch)?,
            depth_raw: patch.depth_raw.clone(),
            depth_gt: patch.depth_gt.clone(),
            normal_gt: patch.normal.clone(),
        })
    }

    /// Left-right mirror image (see [`Stage1Input::mirrored`]).
    pub fn mirrored(&self) -> Self {
        let s = self.input.size;
        Self {
            input: self.input.mirrored(),
            depth_raw: mirror_planes(&self.depth_raw, s, None),
            depth_gt: mirror_planes(&self.depth_gt, s, None),
            normal_gt: mirror_planes(&self.normal_gt, s, Some(0)),
        }
    }
}

/// What [`load_samples`] found.
#[derive(Clone, Debug)]
pub struct LoadedSamples {
    /// The dataset's description.
    pub info: DatasetInfo,
    /// One per usable object view.
    pub samples: Vec<Sample>,
    /// Object views left out: too small, or without any valid depth in their patch.
    pub skipped: usize,
}

/// Reads every image of the dataset at `dir` in parallel and applies `prepare` to the
/// `size × size` patch of each object with at least [`MIN_VISIBLE_PIXELS`]. Returns the
/// dataset's description, what `prepare` made, and how many object views were left out (too
/// small, or their patch or `prepare` failed). `on_image` is called once per image read.
pub(crate) fn per_object<T: Send>(
    dir: &Path,
    size: usize,
    on_image: &(dyn Fn() + Sync),
    prepare: impl Fn(&ObjectAnnotation, &Patch) -> Result<T, PerceptionError> + Sync,
) -> Result<(DatasetInfo, Vec<T>, usize), PerceptionError> {
    let info = DatasetInfo::read(dir)?;
    let per_image: Vec<Result<(Vec<T>, usize), PerceptionError>> = (0..info.images)
        .into_par_iter()
        .map(|index| {
            let image = RgbdImage::read(&DatasetInfo::image_dir(dir, index))?;
            on_image();
            let mut made = Vec::new();
            let mut skipped = 0;
            for object in &image.meta.objects {
                if object.visible_pixels < MIN_VISIBLE_PIXELS {
                    skipped += 1;
                    continue;
                }
                match Patch::of_object(&image, object.id, size).and_then(|p| prepare(object, &p)) {
                    Ok(item) => made.push(item),
                    Err(_) => skipped += 1,
                }
            }
            Ok((made, skipped))
        })
        .collect();
    let mut made = Vec::new();
    let mut skipped = 0;
    for r in per_image {
        let (m, k) = r?;
        made.extend(m);
        skipped += k;
    }
    Ok((info, made, skipped))
}

/// Reads every image of the dataset at `dir` and prepares the patch of each object with at
/// least [`MIN_VISIBLE_PIXELS`], in parallel. `on_image` is called once per image read.
pub fn load_samples(
    dir: &Path,
    size: usize,
    on_image: &(dyn Fn() + Sync),
) -> Result<LoadedSamples, PerceptionError> {
    let (info, samples, skipped) = per_object(dir, size, on_image, |_, p| Sample::from_patch(p))?;
    Ok(LoadedSamples {
        info,
        samples,
        skipped,
    })
}

/// The truth of a batch, as tensors.
#[derive(Clone, Debug)]
pub struct TruthBatch {
    /// True depth, m: `[batch, 1, s, s]`.
    pub depth_m: Tensor<4>,
    /// 1 where the true depth is known: `[batch, 1, s, s]`.
    pub valid: Tensor<4>,
    /// True depth where known, the reference depth elsewhere: `[batch, 1, s, s]`.
    pub depth_filled_m: Tensor<4>,
    /// True normals: `[batch, 3, s, s]`.
    pub normals: Tensor<4>,
}

fn slices(v: &[Vec<f32>]) -> Vec<&[f32]> {
    v.iter().map(Vec::as_slice).collect()
}

/// Stacks `samples` into network inputs and truth.
pub fn batch(samples: &[&Sample], device: &Device) -> (Stage1Batch, TruthBatch) {
    let inputs: Vec<&Stage1Input> = samples.iter().map(|s| &s.input).collect();
    let input = Stage1Batch::new(&inputs, device);
    let s = samples.first().map_or(0, |x| x.input.size);
    let valid: Vec<Vec<f32>> = samples
        .iter()
        .map(|x| x.depth_gt.iter().map(|&d| f32::from(d > 0.0)).collect())
        .collect();
    let filled: Vec<Vec<f32>> = samples
        .iter()
        .map(|x| {
            let z0 = x.input.reference_depth_m;
            x.depth_gt
                .iter()
                .map(|&d| if d > 0.0 { d } else { z0 })
                .collect()
        })
        .collect();
    let depth: Vec<&[f32]> = samples.iter().map(|x| x.depth_gt.as_slice()).collect();
    let normals: Vec<&[f32]> = samples.iter().map(|x| x.normal_gt.as_slice()).collect();
    let truth = TruthBatch {
        depth_m: stack(&depth, 1, s, device),
        valid: stack(&slices(&valid), 1, s, device),
        depth_filled_m: stack(&slices(&filled), 1, s, device),
        normals: stack(&normals, 3, s, device),
    };
    (input, truth)
}

/// Which network(s) a run trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrainTarget {
    /// `F_D` alone, with `L_d`.
    Depth,
    /// `F_SN` alone on true depth, with `L_s`.
    Normals,
    /// Both, from the separately trained pair, with `L_d + L_s + L_con`.
    Consistency,
}

impl TrainTarget {
    /// The name of the weights a run writes.
    pub fn name(self) -> &'static str {
        match self {
            Self::Depth => "depth",
            Self::Normals => "normals",
            Self::Consistency => "consistency",
        }
    }
}

/// Options of a training run, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    /// What is trained.
    pub target: TrainTarget,
    /// Optimizer steps. Default 3000.
    pub steps: usize,
    /// Patches per step. Default 8 (the paper's batch size).
    pub batch_size: usize,
    /// AdamW learning rate at the start. Default 1e-3 (the paper's).
    pub learning_rate: f64,
    /// Learning rate at the end of the cosine decay. Default 1e-4.
    pub final_learning_rate: f64,
    /// AdamW weight decay. Default 1e-4.
    pub weight_decay: f32,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// Steps between checkpoints. Default 250.
    pub checkpoint_every: usize,
    /// Patch side, px. Default [`crate::PATCH_SIZE`].
    pub patch_size: usize,
    /// Weight of `L_con` in the consistency run. Default 1.
    pub consistency_weight: f32,
}

impl TrainOptions {
    /// The defaults for `target`.
    pub fn new(target: TrainTarget) -> Self {
        Self {
            target,
            steps: 3000,
            batch_size: 8,
            learning_rate: 1e-3,
            final_learning_rate: 1e-4,
            weight_decay: 1e-4,
            seed: 0,
            checkpoint_every: 250,
            patch_size: crate::PATCH_SIZE,
            consistency_weight: 1.0,
        }
    }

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

/// Where a run writes, and whether it continues an interrupted one.
#[derive(Clone, Debug)]
pub struct RunPaths {
    /// Folder of the resulting weights (`NAME.{json,bpk}`, `NAME.train.json`) and of the
    /// checkpoint (`NAME.checkpoint/`).
    pub out: PathBuf,
    /// For the consistency run: the folder holding `depth` and `normals`.
    pub init: PathBuf,
    /// Continue from the checkpoint in `out`.
    pub resume: bool,
    /// Replace weights of the same name already in `out` (else that is an error).
    pub overwrite: bool,
}

impl RunPaths {
    /// Fails when finished weights of `target` are in `out` and `overwrite` is off.
    pub fn check_overwrite(&self, target: TrainTarget) -> Result<(), PerceptionError> {
        let weights = WeightsPath::new(&self.out, target.name()).weights();
        if weights.exists() && !self.overwrite {
            return Err(PerceptionError::Invalid(format!(
                "{} exists: pass --overwrite to replace it, or choose another --out",
                weights.display()
            )));
        }
        Ok(())
    }
}

/// The seeded batch of `step`.
fn draw<'a>(samples: &'a [Sample], options: &TrainOptions, step: usize) -> Vec<Sample> {
    let mut rng =
        ChaCha8Rng::seed_from_u64(options.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    (0..options.batch_size)
        .map(|_| {
            let s: &'a Sample = &samples[rng.random_range(0..samples.len())];
            if rng.random_bool(0.5) {
                s.mirrored()
            } else {
                s.clone()
            }
        })
        .collect()
}

/// The loss of one batch for the model being trained.
type LossFn<'a, M> = dyn Fn(&M, &Stage1Batch, &TruthBatch) -> Tensor<1> + 'a;

/// The network being trained, its config and where the result goes.
struct Trainee<'a, C, M> {
    model: M,
    config: &'a C,
    weights: &'a WeightsPath,
}

fn run<C: burn::config::Config, M: Module>(
    trainee: Trainee<'_, C, M>,
    samples: &[Sample],
    options: &TrainOptions,
    paths: &RunPaths,
    loss_of: &LossFn<'_, M>,
    device: &Device,
    progress: &mut dyn FnMut(StepReport) -> ControlFlow<()>,
) -> Result<TrainEnd, PerceptionError> {
    let mut model = trainee.model;
    if samples.is_empty() {
        return Err(PerceptionError::Invalid("no training samples".into()));
    }
    paths.check_overwrite(options.target)?;
    let checkpoint = Checkpoint {
        dir: paths
            .out
            .join(format!("{}.checkpoint", options.target.name())),
    };
    let optim = AdamWConfig::new()
        .with_weight_decay(options.weight_decay)
        .init();
    let (resumed, mut optim, start) = checkpoint.resume(paths.resume, options, model, optim)?;
    model = resumed;
    for step in start..options.steps {
        let drawn = draw(samples, options, step);
        let refs: Vec<&Sample> = drawn.iter().collect();
        let (input, truth) = batch(&refs, device);
        let loss = loss_of(&model, &input, &truth);
        let value = finite_loss(&loss, step)?;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(options.learning_rate_at(step), model, grads);
        let done = step + 1;
        let flow = progress(StepReport {
            step: done,
            steps: options.steps,
            loss: value,
        });
        let at = (done, options.steps, options.checkpoint_every);
        if checkpoint_step(&checkpoint, at, flow, options, &model, &optim)? {
            return Ok(TrainEnd::Stopped { step: done });
        }
    }
    let parameters = model.num_params();
    trainee.weights.save(trainee.config, model)?;
    Ok(TrainEnd::Finished {
        weights: trainee.weights.clone(),
        parameters,
    })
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

/// Trains what `options.target` names on `samples` and writes the weights into `paths.out`.
/// `progress` sees every step; breaking from it stops the run after a checkpoint.
pub fn train(
    samples: &[Sample],
    options: &TrainOptions,
    paths: &RunPaths,
    progress: &mut dyn FnMut(StepReport) -> ControlFlow<()>,
) -> Result<TrainEnd, PerceptionError> {
    let device = crate::stage1::compute_device().autodiff();
    device.seed(options.seed);
    let weights = WeightsPath::new(&paths.out, options.target.name());
    let standard = Stage1Config::standard(options.patch_size);
    let end = match options.target {
        TrainTarget::Depth => {
            let loss: &LossFn<'_, DepthNet> = &|net, input, truth| {
                let depth = input.depth_m(net.forward(input.depth_input.clone()));
                depth_loss(
                    depth,
                    truth.depth_m.clone(),
                    input.mask.clone(),
                    truth.valid.clone(),
                )
            };
            let trainee = Trainee {
                model: standard.depth.init(&device),
                config: &standard.depth,
                weights: &weights,
            };
            run(trainee, samples, options, paths, loss, &device, progress)?
        }
        TrainTarget::Normals => {
            let loss: &LossFn<'_, NormalNet> = &|net, input, truth| {
                let normals = net.forward(input.normal_input(truth.depth_filled_m.clone()));
                normal_loss(normals, truth.normals.clone(), input.mask.clone())
            };
            let trainee = Trainee {
                model: standard.normals.init(&device),
                config: &standard.normals,
                weights: &weights,
            };
            run(trainee, samples, options, paths, loss, &device, progress)?
        }
        TrainTarget::Consistency => {
            let (depth_config, depth) = WeightsPath::new(&paths.init, "depth")
                .load(|c: &DepthNetConfig| c.init(&device))?;
            let (normals_config, normals) = WeightsPath::new(&paths.init, "normals")
                .load(|c: &NormalNetConfig| c.init(&device))?;
            let config = Stage1Config::new(depth_config, normals_config, options.patch_size);
            // The perceptual network: the separately trained F_SN, frozen.
            let perceptual = normals.clone().no_grad();
            let lambda = options.consistency_weight;
            let loss: &LossFn<'_, Stage1Model> = &|model, input, truth| {
                let out = model.forward(input);
                let of_truth = perceptual.forward(input.normal_input(truth.depth_filled_m.clone()));
                let l_d = depth_loss(
                    out.depth_m,
                    truth.depth_m.clone(),
                    input.mask.clone(),
                    truth.valid.clone(),
                );
                let l_s = normal_loss(
                    out.normals.clone(),
                    truth.normals.clone(),
                    input.mask.clone(),
                );
                let l_con = consistency_loss(out.normals, of_truth, input.mask.clone());
                l_d + l_s + l_con * lambda
            };
            let trainee = Trainee {
                model: Stage1Model { depth, normals },
                config: &config,
                weights: &weights,
            };
            run(trainee, samples, options, paths, loss, &device, progress)?
        }
    };
    if matches!(end, TrainEnd::Stopped { .. }) {
        return Ok(end);
    }
    write_options(
        &paths
            .out
            .join(format!("{}.train.json", options.target.name())),
        options,
    )?;
    Checkpoint {
        dir: paths
            .out
            .join(format!("{}.checkpoint", options.target.name())),
    }
    .remove()?;
    Ok(end)
}
