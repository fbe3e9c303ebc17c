//! The category head of the segmentation: a small CNN on each found object's patch (RGB,
//! sensor depth, its validity and the predicted mask, as `F_D` sees it), Mask R-CNN's
//! per-region classification in spirit. The dense network finds and separates the objects;
//! at this machine's training budget its per-cell category logits stayed at the class prior,
//! so the category (and the instance's score) come from here.
//!
//! Trained on the true masks of the training set with cross-entropy, seeded and mirrored
//! like stage 1.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig2d, Relu};
use burn::tensor::{Device, Tensor};

use crate::core::error::PerceptionError;
use crate::core::tensor::stack;
use crate::core::weights::NetworkConfig;
use crate::data::dataset::CATEGORY_NAMES;
use crate::data::stage1_input::{DEPTH_INPUT_CHANNELS, Stage1Input};
use crate::models::nets::check_channels;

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

impl NetworkConfig for CategoryNetConfig {
    fn check(&self) -> Result<(), String> {
        // Three levels down, each doubling the channels.
        check_channels(&[("base_channels", self.base_channels)], 3)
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

/// The head's input: the patches' `F_D` planes, `[batch, DEPTH_INPUT_CHANNELS, s, s]`.
pub(crate) fn patch_tensor(
    inputs: &[&Stage1Input],
    device: &Device,
) -> Result<Tensor<4>, PerceptionError> {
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
