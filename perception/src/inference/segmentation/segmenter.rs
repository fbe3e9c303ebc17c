//! The instance network and its category head behind one call: an image in, its
//! [`Segmentation`] out.

use std::path::Path;

use burn::tensor::Device;
use burn::tensor::activation::softmax;

use crate::core::error::PerceptionError;
use crate::core::tensor::to_vec;
use crate::core::weights::WeightsPath;
use crate::data::dataset::RgbdImage;
use crate::data::patch::Patch;
use crate::data::segmentation::{
    OFFSET_UNIT_CELLS, SEG_CLASSES, SEG_INPUT_CHANNELS, SEG_OUTPUT_CHANNELS, SegInput, stack_inputs,
};
use crate::data::stage1_input::Stage1Input;
use crate::inference::classifier::CategoryHead;
use crate::inference::segmentation::decode::{CellOutput, decode};
use crate::inference::segmentation::masks::Segmentation;
use crate::inference::segmentation::matching::predicted_image;
use crate::models::classifier::CLASSIFIER_PATCH;
use crate::models::nets::{SEG_WEIGHTS, SegNet, SegNetConfig};

/// The instance network and its category head, ready for inference.
#[derive(Debug)]
pub struct Segmenter {
    /// The dense network's architecture.
    pub config: SegNetConfig,
    /// The dense network.
    pub net: SegNet,
    /// The category of each instance found.
    pub head: CategoryHead,
}

impl Segmenter {
    /// The weights `dir/segmentation.{json,bpk}` and `dir/classifier.{json,bpk}`.
    pub fn load(dir: &Path, device: &Device) -> Result<Self, PerceptionError> {
        let (config, net) =
            WeightsPath::new(dir, SEG_WEIGHTS).load(|c: &SegNetConfig| c.init(device))?;
        if config.channels_in != SEG_INPUT_CHANNELS || config.channels_out != SEG_OUTPUT_CHANNELS {
            return Err(PerceptionError::Format {
                path: WeightsPath::new(dir, SEG_WEIGHTS).config(),
                reason: format!(
                    "a network of {} inputs and {} outputs; segmentation takes {SEG_INPUT_CHANNELS} and gives {SEG_OUTPUT_CHANNELS}",
                    config.channels_in, config.channels_out
                ),
            });
        }
        Ok(Self {
            config,
            net,
            head: CategoryHead::load(dir, device)?,
        })
    }

    /// Segments `image`. An image without glass gives no instances.
    pub fn segment(
        &self,
        image: &RgbdImage,
        device: &Device,
    ) -> Result<Segmentation, PerceptionError> {
        let input = SegInput::from_image(image)?;
        let cells = self.cells(&input, device)?;
        let mut segmentation = decode(
            &cells,
            image.meta.width as usize,
            image.meta.height as usize,
        );
        // The head names each instance whose patch can be cut; the score is its confidence.
        let seen = predicted_image(image, &segmentation);
        let mut patches = Vec::new();
        for (k, m) in segmentation.instances.iter().enumerate() {
            let patch = Patch::of_object(&seen, m.id, CLASSIFIER_PATCH);
            if let Ok(input) = patch.and_then(|p| Stage1Input::from_patch(&p)) {
                patches.push((k, input));
            }
        }
        let refs: Vec<&Stage1Input> = patches.iter().map(|p| &p.1).collect();
        let probabilities = self.head.classify(&refs, device)?;
        for ((k, _), p) in patches.iter().zip(probabilities) {
            let (category, score) = (0..p.len())
                .map(|c| (c, p[c]))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, 0.0));
            let m = &mut segmentation.instances[*k];
            m.category = category;
            m.score = score.clamp(f32::MIN_POSITIVE, 1.0);
        }
        Ok(segmentation)
    }

    fn cells(&self, input: &SegInput, device: &Device) -> Result<CellOutput, PerceptionError> {
        let levels = self.config.levels;
        let out = self.net.forward(stack_inputs(&[input], levels, device));
        let (w, h) = (input.width, input.height);
        let [_, _, ph, pw] = out.dims();
        let probabilities = softmax(out.clone().narrow(1, 0, SEG_CLASSES), 1);
        let offsets = out.narrow(1, SEG_CLASSES, 2) * OFFSET_UNIT_CELLS;
        let crop = |planes: Vec<f32>, channels: usize| -> Vec<f32> {
            (0..channels)
                .flat_map(|c| (0..h).flat_map(move |y| (0..w).map(move |x| (c, y, x))))
                .map(|(c, y, x)| planes[(c * ph + y) * pw + x])
                .collect()
        };
        let probabilities = crop(to_vec(probabilities)?, SEG_CLASSES);
        let offsets = crop(to_vec(offsets)?, 2);
        if probabilities.iter().chain(&offsets).any(|v| !v.is_finite()) {
            return Err(PerceptionError::Invalid(
                "segmentation: the network's output is not finite (bad weights?)".into(),
            ));
        }
        Ok(CellOutput {
            width: w,
            height: h,
            probabilities,
            offsets,
        })
    }
}
