//! Stage 1's networks as a pair: depth completion followed by surface normal estimation
//! (`Ŝ = F_SN(F_D(I, D))`, the paper's equation 2), and their configurations.

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

use crate::core::weights::NetworkConfig;
use crate::data::stage1_input::{DEPTH_INPUT_CHANNELS, NORMAL_INPUT_CHANNELS, Stage1Batch};
use crate::models::nets::{DepthNet, DepthNetConfig, NormalNet, NormalNetConfig};

/// Depth completion and normal estimation, as a pair.
#[derive(Module, Debug)]
pub struct Stage1Model {
    /// `F_D`.
    pub depth: DepthNet,
    /// `F_SN`.
    pub normals: NormalNet,
}

/// What stage 1 says about one batch.
#[derive(Clone, Debug)]
pub struct Stage1Output {
    /// Completed depth, m: `[batch, 1, s, s]`.
    pub depth_m: Tensor<4>,
    /// Unit normals in the camera frame: `[batch, 3, s, s]`.
    pub normals: Tensor<4>,
}

impl Stage1Model {
    /// `Ŝ = F_SN(F_D(I, D))`.
    pub fn forward(&self, batch: &Stage1Batch) -> Stage1Output {
        let depth_m = batch.depth_m(self.depth.forward(batch.depth_input.clone()));
        let normals = self.normals.forward(batch.normal_input(depth_m.clone()));
        Stage1Output { depth_m, normals }
    }
}

/// The configurations of a [`Stage1Model`], saved beside its weights.
#[derive(Config, Debug)]
pub struct Stage1Config {
    /// `F_D`.
    pub depth: DepthNetConfig,
    /// `F_SN`.
    pub normals: NormalNetConfig,
    /// Patch side the networks were trained on, px.
    pub patch_size: usize,
}

impl Stage1Config {
    /// The shipped architecture, for patches of `patch_size`.
    pub fn standard(patch_size: usize) -> Self {
        Self::new(
            DepthNetConfig::new(DEPTH_INPUT_CHANNELS),
            NormalNetConfig::new(NORMAL_INPUT_CHANNELS),
            patch_size,
        )
    }

    /// Fresh networks.
    pub fn init(&self, device: &Device) -> Stage1Model {
        Stage1Model {
            depth: self.depth.init(device),
            normals: self.normals.init(device),
        }
    }
}

impl NetworkConfig for Stage1Config {
    fn check(&self) -> Result<(), String> {
        self.depth.check()?;
        self.normals.check()?;
        if self.patch_size == 0 || self.patch_size > 1024 {
            return Err(format!("patch_size {}: out of range", self.patch_size));
        }
        Ok(())
    }
}
