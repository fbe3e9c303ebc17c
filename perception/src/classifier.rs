//! The category head of the segmentation: a small CNN on each found object's patch (RGB,
//! sensor depth, its validity and the predicted mask, as `F_D` sees it), Mask R-CNN's
//! per-region classification in spirit. The dense network finds and separates the objects;
//! at this machine's training budget its per-cell category logits stayed at the class prior,
//! so the category (and the instance's score) come from here.
//!
//! Trained on the true masks of the training set with cross-entropy, seeded and mirrored
//! like stage 1.

use std::ops::ControlFlow;
use std::path::Path;

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig2d, Relu};
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::activation::{log_softmax, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::PerceptionError;
use crate::dataset::CATEGORY_NAMES;
use crate::stage1::{DEPTH_INPUT_CHANNELS, Stage1Input, WeightsPath, stack, to_vec};
use crate::training::{
    Checkpoint, StepReport, TrainEnd, checkpoint_step, finish_run, finite_loss, per_object,
};

/// Side of the patches the head classifies, px.
pub const CLASSIFIER_PATCH: usize = 48;
/// Name of the weights file (`classifier.{json,bpk}`).
pub const CLASSIFIER_WEIGHTS: &str = "classifier";

/// Configuration of [`CategoryNet`].
#[derive(Config, Debug)]
pub struct CategoryNetConfig {
    /// Input planes ([`DEPTH_INPUT_CHANNELS`]).
    pub channels_in: usize,
    /// Channels of the first level; each of the three levels down doubles them.
    #[config(default = 16)]
    pub base_channels: usize,
}

impl crate::stage1::NetworkConfig for CategoryNetConfig {
    fn check(&self) -> Result<(), String> {
        // Three levels down, each doubling the channels.
        crate::nets::check_channels(&[("base_channels", self.base_channels)], 3)
    }
}

/// A 3×3 convolution, group norm, ReLU and 2× max-pool.
#[derive(Module, Debug)]
pub struct DownBlock {
    conv: Conv2d,
    norm: GroupNorm,
    act: Relu,
    pool: MaxPool2d,
}

impl DownBlock {
    fn new(channels_in: usize, channels_out: usize, device: &Device) -> Self {
        Self {
            conv: Conv2dConfig::new([channels_in, channels_out], [3, 3])
                .with_padding(PaddingConfig2d::Same)
                .init(device),
            norm: GroupNormConfig::new(4, channels_out).init(device),
            act: Relu::new(),
            pool: MaxPool2dConfig::new([2, 2]).with_strides([2, 2]).init(),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.pool
            .forward(self.act.forward(self.norm.forward(self.conv.forward(x))))
    }
}

/// Three conv levels, global average and max pooling, and a linear layer to the category
/// logits.
#[derive(Module, Debug)]
pub struct CategoryNet {
    levels: Vec<DownBlock>,
    head: Linear,
}

impl CategoryNetConfig {
    /// Builds the network, with parameters drawn from `device`'s seeded generator.
    pub fn init(&self, device: &Device) -> CategoryNet {
        let c = |l: usize| self.base_channels << l;
        CategoryNet {
            levels: (0..3)
                .map(|l| {
                    DownBlock::new(
                        if l == 0 { self.channels_in } else { c(l - 1) },
                        c(l),
                        device,
                    )
                })
                .collect(),
            head: LinearConfig::new(2 * c(2), CATEGORY_NAMES.len()).init(device),
        }
    }
}

impl CategoryNet {
    /// # Shapes
    /// `[batch, channels_in, s, s]` → `[batch, categories]` logits.
    pub fn forward(&self, mut x: Tensor<4>) -> Tensor<2> {
        for level in &self.levels {
            x = level.forward(x);
        }
        let [b, c, _, _] = x.dims();
        let mean = x.clone().mean_dim(2).mean_dim(3).reshape([b, c]);
        let max = x.max_dim(2).max_dim(3).reshape([b, c]);
        self.head.forward(Tensor::cat(vec![mean, max], 1))
    }
}

/// The head, ready for inference.
#[derive(Debug)]
pub struct CategoryHead {
    /// Its architecture.
    pub config: CategoryNetConfig,
    /// The network.
    pub net: CategoryNet,
}

impl CategoryHead {
    /// The weights `dir/classifier.{json,bpk}`.
    pub fn load(dir: &Path, device: &Device) -> Result<Self, PerceptionError> {
        let path = WeightsPath::new(dir, CLASSIFIER_WEIGHTS);
        let (config, net) = path.load(|c: &CategoryNetConfig| c.init(device))?;
        if config.channels_in != DEPTH_INPUT_CHANNELS {
            return Err(PerceptionError::Format {
                path: path.config(),
                reason: format!(
                    "a network of {} input planes; the head takes {DEPTH_INPUT_CHANNELS}",
                    config.channels_in
                ),
            });
        }
        Ok(Self { config, net })
    }

    /// The category probabilities of each patch, [`CATEGORY_NAMES`] order.
    pub fn classify(
        &self,
        inputs: &[&Stage1Input],
        device: &Device,
    ) -> Result<Vec<[f32; 3]>, PerceptionError> {
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        let x = patch_tensor(inputs, device)?;
        let p = to_vec(softmax(self.net.forward(x), 1))?;
        if p.iter().any(|v| !v.is_finite()) {
            return Err(PerceptionError::Invalid(
                "category head: the output is not finite (bad weights?)".into(),
            ));
        }
        Ok(p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    }
}

fn patch_tensor(inputs: &[&Stage1Input], device: &Device) -> Result<Tensor<4>, PerceptionError> {
    if let Some(bad) = inputs.iter().find(|i| i.size != CLASSIFIER_PATCH) {
        return Err(PerceptionError::Invalid(format!(
            "category head: a patch of {0}×{0} px; it takes {CLASSIFIER_PATCH}",
            bad.size
        )));
    }
    let planes: Vec<&[f32]> = inputs.iter().map(|i| i.depth_input.as_slice()).collect();
    Ok(stack(
        &planes,
        DEPTH_INPUT_CHANNELS,
        CLASSIFIER_PATCH,
        device,
    ))
}

/// Options of a training run of the head, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassifierTrainOptions {
    /// Optimizer steps. Default 600.
    pub steps: usize,
    /// Patches per step. Default 32.
    pub batch_size: usize,
    /// AdamW learning rate, constant. Default 1e-3.
    pub learning_rate: f64,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// Steps between checkpoints. Default 200.
    pub checkpoint_every: usize,
}

impl Default for ClassifierTrainOptions {
    fn default() -> Self {
        Self {
            steps: 600,
            batch_size: 32,
            learning_rate: 1e-3,
            seed: 0,
            checkpoint_every: 200,
        }
    }
}

/// Every object of the dataset at `dir` as a head input with its category index.
pub fn load_classifier_samples(
    dir: &Path,
    on_image: &(dyn Fn() + Sync),
) -> Result<Vec<(Stage1Input, usize)>, PerceptionError> {
    let (_, samples, _) = per_object(dir, CLASSIFIER_PATCH, on_image, |o, p| {
        Ok((Stage1Input::from_patch(p)?, o.category_index()?))
    })?;
    Ok(samples)
}

/// Trains the head on `samples` into `out` (`classifier.{json,bpk,train.json}`); `progress`
/// sees every step's loss (its `loss`) and breaking from it stops after a checkpoint.
pub fn train_classifier(
    samples: &[(Stage1Input, usize)],
    options: &ClassifierTrainOptions,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(StepReport) -> ControlFlow<()>,
) -> Result<TrainEnd, PerceptionError> {
    if samples.is_empty() || options.batch_size == 0 || options.steps == 0 {
        return Err(PerceptionError::Invalid(
            "category head: no samples, steps or batch".into(),
        ));
    }
    let device = crate::stage1::compute_device().autodiff();
    device.seed(options.seed);
    let config = CategoryNetConfig::new(DEPTH_INPUT_CHANNELS);
    let checkpoint = Checkpoint {
        dir: out.join(format!("{CLASSIFIER_WEIGHTS}.checkpoint")),
    };
    let optim = AdamWConfig::new().with_weight_decay(1e-4).init();
    let (mut net, mut optim, start) =
        checkpoint.resume(resume, options, config.init(&device), optim)?;
    let categories = CATEGORY_NAMES.len();
    for step in start..options.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(
            options.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let drawn: Vec<(Stage1Input, usize)> = (0..options.batch_size)
            .map(|_| {
                let (input, category) = &samples[rng.random_range(0..samples.len())];
                let input = if rng.random_bool(0.5) {
                    input.mirrored()
                } else {
                    input.clone()
                };
                (input, *category)
            })
            .collect();
        let refs: Vec<&Stage1Input> = drawn.iter().map(|d| &d.0).collect();
        let mut one_hot = vec![0.0f32; drawn.len() * categories];
        for (k, (_, c)) in drawn.iter().enumerate() {
            one_hot[k * categories + c] = 1.0;
        }
        let truth: Tensor<2> =
            Tensor::from_data(TensorData::new(one_hot, [drawn.len(), categories]), &device);
        let logits = net.forward(patch_tensor(&refs, &device)?);
        let loss = (log_softmax(logits, 1) * truth).sum().neg() / drawn.len() as f32;
        let value = finite_loss(&loss, step)?;
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(options.learning_rate, net, grads);
        let done = step + 1;
        let flow = progress(StepReport {
            step: done,
            steps: options.steps,
            loss: value,
        });
        let at = (done, options.steps, options.checkpoint_every);
        let stop = checkpoint_step(&checkpoint, at, flow, options, &net, &optim)?;
        if stop {
            return Ok(TrainEnd::Stopped { step: done });
        }
    }
    finish_run(
        WeightsPath::new(out, CLASSIFIER_WEIGHTS),
        &config,
        net,
        options,
        &checkpoint,
    )
}
