//! The two stage-1 networks: depth completion `F_D` and surface normal estimation `F_SN`.
//!
//! Both are encoder–decoders over square patches whose side is divisible by `2^levels`:
//! - [`DepthNet`] (`F_D`) follows TransCG's DFNet: each encoder level is a dense block (every
//!   layer sees the concatenated outputs of the ones before it) followed by a 1×1 transition,
//!   and the decoder adds the encoder's features back level by level.
//! - [`NormalNet`] (`F_SN`) is a U-Net: two 3×3 convolutions per level, max-pool down,
//!   nearest-neighbour up and concatenated skip connections.
//!
//! Every convolution is followed by group normalisation and a ReLU, so that a batch of one
//! (inference on one object) behaves as a training batch does.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::interpolate::{Interpolate2d, Interpolate2dConfig, InterpolateMode};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, PaddingConfig2d, Relu};
use burn::tensor::{Device, Tensor};

use crate::core::weights::NetworkConfig;

/// Groups of the group normalisations (channel counts are multiples of it).
pub const NORM_GROUPS: usize = 4;

/// A 3×3 (or 1×1) convolution, group norm and ReLU.
#[derive(Module, Debug)]
pub struct ConvNormRelu {
    conv: Conv2d,
    norm: GroupNorm,
    act: Relu,
}

impl ConvNormRelu {
    fn new(channels_in: usize, channels_out: usize, kernel: usize, device: &Device) -> Self {
        Self {
            conv: Conv2dConfig::new([channels_in, channels_out], [kernel, kernel])
                .with_padding(PaddingConfig2d::Same)
                .init(device),
            norm: GroupNormConfig::new(NORM_GROUPS, channels_out).init(device),
            act: Relu::new(),
        }
    }

    /// # Shapes
    /// `[batch, in, h, w]` → `[batch, out, h, w]`.
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.act.forward(self.norm.forward(self.conv.forward(x)))
    }
}

/// A 1×1 convolution to the output channels, no normalisation.
fn head(channels_in: usize, channels_out: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([channels_in, channels_out], [1, 1]).init(device)
}

fn down() -> MaxPool2d {
    MaxPool2dConfig::new([2, 2]).with_strides([2, 2]).init()
}

fn up() -> Interpolate2d {
    Interpolate2dConfig::new()
        .with_scale_factor(Some([2.0, 2.0]))
        .with_mode(InterpolateMode::Nearest)
        .init()
}

/// Runs the encoder levels, each followed by a 2× max-pool; returns the result and each
/// level's output before pooling (the skips).
fn encode<B>(
    levels: &[B],
    forward: impl Fn(&B, Tensor<4>) -> Tensor<4>,
    down: &MaxPool2d,
    mut x: Tensor<4>,
) -> (Tensor<4>, Vec<Tensor<4>>) {
    let mut skips = Vec::with_capacity(levels.len());
    for level in levels {
        x = forward(level, x);
        skips.push(x.clone());
        x = down.forward(x);
    }
    (x, skips)
}

/// A dense block: `layers` 3×3 convolutions, each on the concatenation of the block's input
/// and all earlier layers' outputs, then a 1×1 transition to `channels_out`.
#[derive(Module, Debug)]
pub struct DenseBlock {
    layers: Vec<ConvNormRelu>,
    transition: ConvNormRelu,
}

impl DenseBlock {
    fn new(
        channels_in: usize,
        growth: usize,
        layers: usize,
        channels_out: usize,
        device: &Device,
    ) -> Self {
        Self {
            layers: (0..layers)
                .map(|k| ConvNormRelu::new(channels_in + k * growth, growth, 3, device))
                .collect(),
            transition: ConvNormRelu::new(channels_in + layers * growth, channels_out, 1, device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut features = vec![x];
        for layer in &self.layers {
            let y = layer.forward(Tensor::cat(features.clone(), 1));
            features.push(y);
        }
        self.transition.forward(Tensor::cat(features, 1))
    }
}

/// Configuration of [`DepthNet`] (`F_D`).
#[derive(Config, Debug)]
pub struct DepthNetConfig {
    /// Input channels (see [`crate::data::stage1_input::DEPTH_INPUT_CHANNELS`]).
    pub channels_in: usize,
    /// Channels of the first level; each level down doubles them.
    #[config(default = 16)]
    pub base_channels: usize,
    /// Levels below the input resolution.
    #[config(default = 3)]
    pub levels: usize,
    /// Layers per dense block.
    #[config(default = 3)]
    pub dense_layers: usize,
    /// Growth rate of the dense blocks, channels per layer.
    #[config(default = 8)]
    pub growth: usize,
}

/// `F_D`: completes a patch's depth from its RGB, raw depth and mask.
#[derive(Module, Debug)]
pub struct DepthNet {
    stem: ConvNormRelu,
    encoder: Vec<DenseBlock>,
    bottleneck: DenseBlock,
    decoder: Vec<ConvNormRelu>,
    head: Conv2d,
    down: MaxPool2d,
    up: Interpolate2d,
}

impl DepthNetConfig {
    /// Builds the network, with parameters drawn from `device`'s seeded generator.
    pub fn init(&self, device: &Device) -> DepthNet {
        let c = |level: usize| self.base_channels << level;
        let dense = |cin, cout| DenseBlock::new(cin, self.growth, self.dense_layers, cout, device);
        DepthNet {
            stem: ConvNormRelu::new(self.channels_in, c(0), 3, device),
            encoder: (0..self.levels)
                .map(|l| dense(if l == 0 { c(0) } else { c(l - 1) }, c(l)))
                .collect(),
            bottleneck: dense(c(self.levels - 1), c(self.levels - 1)),
            // Decoder level l takes the upsampled features (c(l)) plus level l's skip.
            decoder: (0..self.levels)
                .map(|l| ConvNormRelu::new(c(l), if l == 0 { c(0) } else { c(l - 1) }, 3, device))
                .collect(),
            head: head(c(0), 1, device),
            down: down(),
            up: up(),
        }
    }
}

impl DepthNet {
    /// # Shapes
    /// `[batch, channels_in, s, s]` → `[batch, 1, s, s]` (normalised depth, see
    /// [`crate::data::stage1_input`]). `s` must be divisible by `2^levels`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = self.stem.forward(x);
        let (x, skips) = encode(&self.encoder, DenseBlock::forward, &self.down, x);
        let mut x = self.bottleneck.forward(x);
        for (block, skip) in self.decoder.iter().zip(skips).rev() {
            // DFNet-style: the skip is added, not concatenated.
            x = block.forward(self.up.forward(x) + skip);
        }
        self.head.forward(x)
    }
}

/// Two 3×3 convolution layers, the unit of a U-Net level.
#[derive(Module, Debug)]
pub struct DoubleConv {
    first: ConvNormRelu,
    second: ConvNormRelu,
}

impl DoubleConv {
    fn new(channels_in: usize, channels_out: usize, device: &Device) -> Self {
        Self {
            first: ConvNormRelu::new(channels_in, channels_out, 3, device),
            second: ConvNormRelu::new(channels_out, channels_out, 3, device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.second.forward(self.first.forward(x))
    }
}

/// Configuration of [`NormalNet`] (`F_SN`).
#[derive(Config, Debug)]
pub struct NormalNetConfig {
    /// Input channels (see [`crate::data::stage1_input::NORMAL_INPUT_CHANNELS`]).
    pub channels_in: usize,
    /// Channels of the first level; each level down doubles them.
    #[config(default = 16)]
    pub base_channels: usize,
    /// Levels below the input resolution.
    #[config(default = 3)]
    pub levels: usize,
}

/// `F_SN`: a U-Net from a patch's (completed) depth to its surface normals.
#[derive(Module, Debug)]
pub struct NormalNet {
    encoder: Vec<DoubleConv>,
    bottleneck: DoubleConv,
    decoder: Vec<DoubleConv>,
    head: Conv2d,
    down: MaxPool2d,
    up: Interpolate2d,
}

/// The levels of a U-Net: encoder, bottleneck and decoder.
struct UNetLevels {
    encoder: Vec<DoubleConv>,
    bottleneck: DoubleConv,
    decoder: Vec<DoubleConv>,
}

impl UNetLevels {
    fn new(channels_in: usize, base_channels: usize, levels: usize, device: &Device) -> Self {
        let c = |level: usize| base_channels << level;
        Self {
            encoder: (0..levels)
                .map(|l| {
                    let cin = if l == 0 { channels_in } else { c(l - 1) };
                    DoubleConv::new(cin, c(l), device)
                })
                .collect(),
            bottleneck: DoubleConv::new(c(levels - 1), c(levels), device),
            // Decoder level l: upsampled c(l + 1) concatenated with the skip c(l).
            decoder: (0..levels)
                .map(|l| DoubleConv::new(c(l + 1) + c(l), c(l), device))
                .collect(),
        }
    }
}

/// A U-Net's pass up to its head: `[batch, in, h, w]` → `[batch, base_channels, h, w]`.
fn unet_features(
    encoder: &[DoubleConv],
    bottleneck: &DoubleConv,
    decoder: &[DoubleConv],
    (down, up): (&MaxPool2d, &Interpolate2d),
    x: Tensor<4>,
) -> Tensor<4> {
    let (x, skips) = encode(encoder, DoubleConv::forward, down, x);
    let mut x = bottleneck.forward(x);
    for (block, skip) in decoder.iter().zip(skips).rev() {
        x = block.forward(Tensor::cat(vec![up.forward(x), skip], 1));
    }
    x
}

impl NormalNetConfig {
    /// Builds the network, with parameters drawn from `device`'s seeded generator.
    pub fn init(&self, device: &Device) -> NormalNet {
        let levels = UNetLevels::new(self.channels_in, self.base_channels, self.levels, device);
        NormalNet {
            encoder: levels.encoder,
            bottleneck: levels.bottleneck,
            decoder: levels.decoder,
            head: head(self.base_channels, 3, device),
            down: down(),
            up: up(),
        }
    }
}

impl NormalNet {
    /// # Shapes
    /// `[batch, channels_in, s, s]` → `[batch, 3, s, s]`, unit vectors along dim 1.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let pools = (&self.down, &self.up);
        let x = unet_features(&self.encoder, &self.bottleneck, &self.decoder, pools, x);
        unit_vectors(self.head.forward(x))
    }
}

/// Name of the segmentation network's weights file (`segmentation.{json,bpk}`).
pub const SEG_WEIGHTS: &str = "segmentation";

/// Configuration of [`SegNet`], the instance segmentation network.
#[derive(Config, Debug)]
pub struct SegNetConfig {
    /// Input channels (see [`crate::data::segmentation::SEG_INPUT_CHANNELS`]).
    pub channels_in: usize,
    /// Output channels: the class logits and the two offset planes (see
    /// [`crate::data::segmentation::SEG_OUTPUT_CHANNELS`]).
    pub channels_out: usize,
    /// Channels of the first level; each level down doubles them.
    #[config(default = 16)]
    pub base_channels: usize,
    /// Levels below the input resolution.
    #[config(default = 4)]
    pub levels: usize,
}

/// A U-Net from a whole (downsampled) RGB-D image to per-pixel class logits and offsets to
/// the pixel's instance centre.
#[derive(Module, Debug)]
pub struct SegNet {
    encoder: Vec<DoubleConv>,
    bottleneck: DoubleConv,
    decoder: Vec<DoubleConv>,
    head: Conv2d,
    down: MaxPool2d,
    up: Interpolate2d,
}

impl SegNetConfig {
    /// Builds the network, with parameters drawn from `device`'s seeded generator.
    pub fn init(&self, device: &Device) -> SegNet {
        let levels = UNetLevels::new(self.channels_in, self.base_channels, self.levels, device);
        SegNet {
            encoder: levels.encoder,
            bottleneck: levels.bottleneck,
            decoder: levels.decoder,
            head: head(self.base_channels, self.channels_out, device),
            down: down(),
            up: up(),
        }
    }
}

impl SegNet {
    /// # Shapes
    /// `[batch, channels_in, h, w]` → `[batch, channels_out, h, w]`; `h` and `w` divisible
    /// by `2^levels`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let pools = (&self.down, &self.up);
        let x = unet_features(&self.encoder, &self.bottleneck, &self.decoder, pools, x);
        self.head.forward(x)
    }
}

/// Scales each pixel's vector along dim 1 to unit length.
///
/// # Shapes
/// `[batch, 3, h, w]` → `[batch, 3, h, w]`.
pub fn unit_vectors(x: Tensor<4>) -> Tensor<4> {
    let norm = x.clone().powi_scalar(2).sum_dim(1).add_scalar(1e-12).sqrt();
    x / norm
}

/// Largest channel count a loaded config may ask for at its deepest level: far above the
/// shipped networks, below what would exhaust memory.
pub const MAX_CHANNELS: usize = 4096;

/// Most levels a loaded U-Net config may ask for.
pub const MAX_LEVELS: usize = 8;

/// Fails unless `channels` (named) are positive multiples of [`NORM_GROUPS`] and at most
/// [`MAX_CHANNELS`] at the deepest of `levels` (at most [`MAX_LEVELS`]); group norm and the
/// level doublings need both.
pub fn check_channels(named: &[(&str, usize)], levels: usize) -> Result<(), String> {
    if levels > MAX_LEVELS {
        return Err(format!("levels {levels}: at most {MAX_LEVELS}"));
    }
    for &(name, c) in named {
        if c == 0 || !c.is_multiple_of(NORM_GROUPS) || c > MAX_CHANNELS >> levels {
            return Err(format!(
                "{name} {c}: expected a positive multiple of {NORM_GROUPS} (the group norm's \
                 groups), at most {} channels at the deepest level",
                MAX_CHANNELS
            ));
        }
    }
    Ok(())
}

impl NetworkConfig for DepthNetConfig {
    fn check(&self) -> Result<(), String> {
        check_channels(
            &[
                ("base_channels", self.base_channels),
                ("growth", self.growth),
            ],
            self.levels,
        )?;
        if self.dense_layers == 0 || self.dense_layers > 16 || self.channels_in == 0 {
            return Err(format!(
                "dense_layers {} or channels_in {}: out of range",
                self.dense_layers, self.channels_in
            ));
        }
        Ok(())
    }
}

impl NetworkConfig for NormalNetConfig {
    fn check(&self) -> Result<(), String> {
        check_channels(&[("base_channels", self.base_channels)], self.levels)
    }
}

impl NetworkConfig for SegNetConfig {
    fn check(&self) -> Result<(), String> {
        check_channels(&[("base_channels", self.base_channels)], self.levels)
    }
}
