//! TransNet's second-stage network: from an object's generalized point cloud to its 6D pose
//! and 3D scale (the paper's equations 3–9).
//!
//! - Embedding: a Pointformer-style multi-stage transformer over the points, each stage one
//!   self-attention encoder layer; the stages' outputs are concatenated into the local
//!   features `P_emb` (`[batch, n, stages · width]`).
//! - Point pooling: an MLP and a max over the points gives `P_global`; `P_concat = [P_emb,
//!   P_global, P_c]` with the one-hot category (equation 4).
//! - Four decoders, per-point MLPs averaged over the points: the translation residual over
//!   `t_prior` (which also sees the points themselves, equation 5), the x- and z-axis each
//!   with a confidence (equation 6), and the scale residual over the category's mean scale
//!   (equation 8).
//!
//! Residuals are learned in units of [`RESIDUAL_SCALE_M`]. The network sees each cloud
//! centred: ray directions minus their mean, times the cloud's mean depth (so that lateral
//! offsets are metric and the object's size can be read from them), and depth minus its
//! mean, both in [`RESIDUAL_SCALE_M`]; one network serves every distance.

use burn::config::Config;
use burn::module::Module;
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Linear, LinearConfig, Relu};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Int, Tensor};

use crate::core::weights::NetworkConfig;

/// Categories the decoders know, in [`crate::CATEGORY_NAMES`] order.
pub const CATEGORIES: usize = 3;
/// Unit of the translation and scale residuals, m.
pub const RESIDUAL_SCALE_M: f32 = 0.1;
/// Whether each category is symmetric about its z axis (all three are): only the z axis is
/// defined, and the x-axis terms drop out of the losses and metrics.
pub const SYMMETRIC: [bool; CATEGORIES] = [true, true, true];

/// How the points are embedded.
#[derive(Config, Debug, PartialEq, Eq, Copy)]
pub enum Embedding {
    /// Multi-stage transformer (TransNet's).
    Pointformer,
    /// 3D-GCN-style neighbourhood convolutions (the ablation's and the baseline's).
    Gcn,
}

/// What each point carries into the network.
#[derive(Config, Debug, PartialEq, Eq, Copy)]
pub enum CloudInput {
    /// The generalized point cloud: RGB, ray direction, completed depth, normal (10).
    Generalized,
    /// The generalized point cloud without the normal: RGB, ray direction, depth (7); the
    /// paper's ablation trials 1–2.
    NoNormal,
    /// The generalized point cloud without the ray direction: RGB, depth, normal (7); the
    /// paper's ablation trial 3.
    NoRay,
    /// A plain point cloud: completed depth × ray direction, the 3D point (3), as GPV-Pose.
    Plain,
}

impl CloudInput {
    /// Channels per point.
    pub fn channels(self) -> usize {
        self.kept().len()
    }

    /// Which channels of the generalized point cloud the network sees (for `Plain`, the
    /// three coordinates it computes instead).
    pub(crate) fn kept(self) -> &'static [usize] {
        match self {
            CloudInput::Generalized => &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
            CloudInput::NoNormal => &[0, 1, 2, 3, 4, 5, 6],
            CloudInput::NoRay => &[0, 1, 2, 6, 7, 8, 9],
            CloudInput::Plain => &[0, 1, 2],
        }
    }
}

/// The architecture of the stage-2 network.
#[derive(Config, Debug, PartialEq)]
pub struct PoseNetConfig {
    /// Points per cloud.
    #[config(default = 256)]
    pub points: usize,
    /// Embedding of the points.
    #[config(default = "Embedding::Pointformer")]
    pub embedding: Embedding,
    /// What each point carries.
    #[config(default = "CloudInput::Generalized")]
    pub input: CloudInput,
    /// Neighbours of each point in the 3D-GCN embedding.
    #[config(default = 10)]
    pub neighbours: usize,
    /// Support directions of each 3D-GCN layer.
    #[config(default = 3)]
    pub supports: usize,
    /// Width of the transformer stages.
    #[config(default = 64)]
    pub width: usize,
    /// Attention heads per stage.
    #[config(default = 4)]
    pub heads: usize,
    /// Transformer stages.
    #[config(default = 2)]
    pub stages: usize,
    /// Width of the global feature.
    #[config(default = 128)]
    pub global: usize,
    /// Hidden width of the decoders.
    #[config(default = 128)]
    pub hidden: usize,
    /// Mean 3D scale of each category's training instances, m (`s_prior`).
    pub scale_prior_m: Vec<[f32; 3]>,
    /// Per category, the base-to-rim radius ratio of the silhouette refinement's model
    /// ([`crate::models::silhouette`]), calibrated on the training split. `None` (also when a config
    /// file has no such field): the estimates are not refined, as in the paper's pipeline.
    #[config(default = "None")]
    pub silhouette_base_ratio: Option<Vec<f32>>,
    /// Per category, the least and greatest width and height of the training instances,
    /// `[w_min, w_max, h_min, h_max]`, m: a refined size beyond them by more than
    /// [`crate::models::silhouette::SIZE_RANGE_MARGIN_REL`] comes from a bad mask, and the network's
    /// estimate is kept. `None`: no such check.
    #[config(default = "None")]
    pub silhouette_size_range_m: Option<Vec<[f32; 4]>>,
}

/// Two linear layers with a ReLU between them, applied to every point.
#[derive(Module, Debug)]
pub struct Mlp {
    first: Linear,
    second: Linear,
    act: Relu,
}

impl Mlp {
    fn new(input: usize, hidden: usize, output: usize, device: &Device) -> Self {
        Self {
            first: LinearConfig::new(input, hidden).init(device),
            second: LinearConfig::new(hidden, output).init(device),
            act: Relu::new(),
        }
    }

    /// # Shapes
    /// `[batch, n, input]` → `[batch, n, output]`.
    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.second.forward(self.act.forward(self.first.forward(x)))
    }
}

/// One 3D-GCN-style layer: each point's neighbours, weighted by how well the direction to
/// them matches each of the layer's learned support directions (`ReLU(d̂ᵢⱼ · k̂ₛ)`), are
/// transformed per support and max-pooled; the supports are summed and the point's own
/// transform added (3D-GCN's convolution, Lin et al. 2020).
#[derive(Module, Debug)]
pub struct GcnLayer {
    directions: burn::module::Param<Tensor<2>>,
    neighbour: Linear,
    centre: Linear,
    act: Relu,
    supports: usize,
    output: usize,
}

impl GcnLayer {
    fn new(input: usize, output: usize, supports: usize, device: &Device) -> Self {
        let directions = Tensor::random(
            [3, supports],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            device,
        );
        Self {
            directions: burn::module::Param::from_tensor(directions),
            neighbour: LinearConfig::new(input, supports * output).init(device),
            centre: LinearConfig::new(input, output).init(device),
            act: Relu::new(),
            supports,
            output,
        }
    }

    /// # Shapes
    /// `x` `[batch, n, input]`, `directions` (unit, to each neighbour) `[batch, n·k, 3]`,
    /// `neighbours` (indices into the points, repeated over `supports · output` channels)
    /// `[batch, n·k, supports · output]` → `[batch, n, output]`.
    fn forward(
        &self,
        x: Tensor<3>,
        directions: Tensor<3>,
        neighbours: Tensor<3, Int>,
    ) -> Tensor<3> {
        let [batch, n, _] = x.dims();
        let k = directions.dims()[1] / n.max(1);
        let (s, o) = (self.supports, self.output);
        let kernel = unit_columns(self.directions.val());
        // [batch, n·k, s]: how well each neighbour's direction matches each support.
        let theta = self
            .act
            .forward(directions.matmul(kernel.unsqueeze_dim::<3>(0).repeat_dim(0, batch)));
        let transformed = self.neighbour.forward(x.clone()).gather(1, neighbours);
        let weighted =
            transformed.reshape([batch, n * k, s, o]) * theta.reshape([batch, n * k, s, 1]);
        let pooled = weighted.reshape([batch, n, k, s * o]).max_dim(2);
        let summed = pooled
            .reshape([batch, n, s, o])
            .sum_dim(2)
            .reshape([batch, n, o]);
        self.act.forward(summed + self.centre.forward(x))
    }
}

/// Columns of `m` scaled to unit length.
fn unit_columns(m: Tensor<2>) -> Tensor<2> {
    let norm = m.clone().powf_scalar(2.0).sum_dim(0).sqrt().clamp_min(1e-6);
    m / norm
}

/// The stage-2 network.
#[derive(Module, Debug)]
pub struct PoseNet {
    input: Linear,
    stages: Vec<TransformerEncoder>,
    gcn: Vec<GcnLayer>,
    pool: Mlp,
    translation: Mlp,
    axis_x: Mlp,
    axis_z: Mlp,
    scale: Mlp,
}

/// The raw outputs of a batch.
#[derive(Clone, Debug)]
pub struct PoseOutput {
    /// Translation residual, in [`RESIDUAL_SCALE_M`]: `[batch, 3]`.
    pub translation: Tensor<2>,
    /// x-axis estimate (not normalised): `[batch, 3]`.
    pub axis_x: Tensor<2>,
    /// z-axis estimate (not normalised): `[batch, 3]`.
    pub axis_z: Tensor<2>,
    /// Confidences in `(0, 1)`: `[batch, 1]` each.
    pub confidence_x: Tensor<2>,
    /// See `confidence_x`.
    pub confidence_z: Tensor<2>,
    /// Scale residual, in [`RESIDUAL_SCALE_M`]: `[batch, 3]`.
    pub scale: Tensor<2>,
}

impl NetworkConfig for PoseNetConfig {
    fn check(&self) -> Result<(), String> {
        let sizes = [
            ("points", self.points, 1 << 16),
            ("width", self.width, 4096),
            ("heads", self.heads, 64),
            ("stages", self.stages, 16),
            ("global", self.global, 4096),
            ("hidden", self.hidden, 4096),
            ("neighbours", self.neighbours, 64),
            ("supports", self.supports, 64),
        ];
        for (name, v, max) in sizes {
            if v == 0 || v > max {
                return Err(format!("{name} {v}: expected 1 to {max}"));
            }
        }
        if !self.width.is_multiple_of(self.heads) {
            return Err(format!(
                "width {} is not a multiple of heads {}",
                self.width, self.heads
            ));
        }
        if self.neighbours >= self.points {
            return Err(format!(
                "neighbours {} of {} points",
                self.neighbours, self.points
            ));
        }
        for (k, r) in self.silhouette_size_range_m.iter().flatten().enumerate() {
            let ordered = r[0] <= r[1] && r[2] <= r[3];
            if !(r.iter().all(|x| x.is_finite() && *x > 0.0) && ordered) {
                return Err(format!(
                    "silhouette_size_range_m[{k}] {r:?}: expected 0 < w_min <= w_max and 0 < h_min <= h_max"
                ));
            }
        }
        Ok(())
    }
}

impl PoseNetConfig {
    /// Width of `P_concat`.
    fn concat_width(&self) -> usize {
        self.stages * self.width + self.global + CATEGORIES
    }

    /// A network with seeded random weights (seed the device first).
    pub fn init(&self, device: &Device) -> PoseNet {
        let local = self.stages * self.width;
        let concat = self.concat_width();
        let pointformer = self.embedding == Embedding::Pointformer;
        PoseNet {
            input: LinearConfig::new(self.input.channels(), self.width).init(device),
            stages: (0..self.stages)
                .filter(|_| pointformer)
                .map(|_| {
                    TransformerEncoderConfig::new(self.width, 2 * self.width, self.heads, 1)
                        .with_dropout(0.0)
                        .with_norm_first(true)
                        .init(device)
                })
                .collect(),
            gcn: (0..self.stages)
                .filter(|_| !pointformer)
                .map(|_| GcnLayer::new(self.width, self.width, self.supports, device))
                .collect(),
            pool: Mlp::new(local, self.global, self.global, device),
            translation: Mlp::new(concat + self.input.channels(), self.hidden, 3, device),
            axis_x: Mlp::new(concat, self.hidden, 4, device),
            axis_z: Mlp::new(concat, self.hidden, 4, device),
            scale: Mlp::new(concat, self.hidden, 3, device),
        }
    }
}

impl PoseNet {
    /// The network on a stacked batch (see [`stack_clouds`](crate::models::pose_input::stack_clouds)).
    pub fn forward(&self, input: PoseInput) -> PoseOutput {
        let PoseInput {
            points,
            category,
            directions,
            neighbours,
        } = input;
        let [batch, n, _] = points.dims();
        // Embedding: P_emb, the stages' outputs side by side.
        let mut x = self.input.forward(points.clone());
        let mut locals = Vec::with_capacity(self.stages.len() + self.gcn.len());
        for stage in &self.stages {
            x = stage.forward(TransformerEncoderInput::new(x));
            locals.push(x.clone());
        }
        if let (Some(directions), Some(neighbours)) = (directions, neighbours) {
            let [_, nk] = neighbours.dims();
            for layer in &self.gcn {
                let index = neighbours
                    .clone()
                    .reshape([batch, nk, 1])
                    .repeat_dim(2, layer.supports * layer.output);
                x = layer.forward(x, directions.clone(), index);
                locals.push(x.clone());
            }
        }
        let local = Tensor::cat(locals, 2);
        // Point pooling and P_concat.
        let global = self.pool.forward(local.clone()).max_dim(1).repeat_dim(1, n);
        let one_hot = category.unsqueeze_dim::<3>(1).repeat_dim(1, n);
        let concat = Tensor::cat(vec![local, global, one_hot], 2);
        // Decoders, averaged over the points.
        let mean = |t: Tensor<3>, width: usize| t.mean_dim(1).reshape([batch, width]);
        let translation = mean(
            self.translation
                .forward(Tensor::cat(vec![concat.clone(), points], 2)),
            3,
        );
        let ax = mean(self.axis_x.forward(concat.clone()), 4);
        let az = mean(self.axis_z.forward(concat.clone()), 4);
        let scale = mean(self.scale.forward(concat), 3);
        PoseOutput {
            translation,
            axis_x: ax.clone().slice([0..batch, 0..3]),
            axis_z: az.clone().slice([0..batch, 0..3]),
            confidence_x: sigmoid(ax.slice([0..batch, 3..4])),
            confidence_z: sigmoid(az.slice([0..batch, 3..4])),
            scale,
        }
    }
}

/// A batch stacked for the network.
#[derive(Clone, Debug)]
pub struct PoseInput {
    /// Per point, centred (see the module docs): `[batch, n, channels]`.
    pub points: Tensor<3>,
    /// One-hot categories: `[batch, CATEGORIES]`.
    pub category: Tensor<2>,
    /// 3D-GCN only: unit direction from each point to each of its neighbours, `[batch, n·k, 3]`.
    pub directions: Option<Tensor<3>>,
    /// 3D-GCN only: the neighbours' indices, `[batch, n·k]`.
    pub neighbours: Option<Tensor<2, Int>>,
}

/// The name of stage 2's weights in a folder: `pose.{json,bpk}`.
pub const POSE_WEIGHTS: &str = "pose";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::point_cloud::POINT_CHANNELS;

    fn config() -> PoseNetConfig {
        PoseNetConfig::new(vec![[0.1, 0.1, 0.1], [0.08, 0.08, 0.1], [0.07, 0.07, 0.15]])
    }

    /// Residuals are added to the priors in units of `RESIDUAL_SCALE_M`, and a symmetric
    /// category keeps its z axis exactly.

    #[test]
    fn forward_has_the_documented_shapes() {
        let device = Device::default();
        device.seed(3);
        let net = PoseNetConfig {
            points: 16,
            width: 16,
            heads: 2,
            ..config()
        }
        .init(&device);
        let input = PoseInput {
            points: Tensor::<3>::ones([2, 16, POINT_CHANNELS], &device),
            category: Tensor::<2>::ones([2, CATEGORIES], &device),
            directions: None,
            neighbours: None,
        };
        let out = net.forward(input);
        assert_eq!(out.translation.dims(), [2, 3]);
        assert_eq!(out.axis_x.dims(), [2, 3]);
        assert_eq!(out.confidence_z.dims(), [2, 1]);
        assert_eq!(out.scale.dims(), [2, 3]);
    }
}
