//! The segmentation's category head for inference ([`crate::models::classifier`]'s network
//! with its weights): the category probabilities of each found object's patch.

use std::path::Path;

use burn::tensor::Device;
use burn::tensor::activation::softmax;

use crate::core::error::PerceptionError;
use crate::core::tensor::to_vec;
use crate::core::weights::WeightsPath;
use crate::data::stage1_input::{DEPTH_INPUT_CHANNELS, Stage1Input};
use crate::models::classifier::{CLASSIFIER_WEIGHTS, CategoryNet, CategoryNetConfig, patch_tensor};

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

    /// The category probabilities of each patch, [`CATEGORY_NAMES`](crate::data::dataset::CATEGORY_NAMES) order.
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
