//! Stage 1 for inference: the trained pair with the patch size it was trained on, run on a
//! batch of patches, and loaded from its weights folder.

use std::path::Path;

use burn::tensor::Device;
use serde::Deserialize;

use crate::core::error::PerceptionError;
use crate::core::tensor::to_vec;
use crate::core::weights::WeightsPath;
use crate::data::patch::PATCH_SIZE;
use crate::data::stage1_input::{PatchEstimate, Stage1Batch, Stage1Input};
use crate::models::nets::{DepthNetConfig, NormalNetConfig};
use crate::models::stage1::{Stage1Config, Stage1Model};

/// A stage-1 pair ready for inference, with the patch size it was trained on.
#[derive(Debug)]
pub struct Stage1 {
    /// The architecture and patch size.
    pub config: Stage1Config,
    /// The networks.
    pub model: Stage1Model,
}

impl Stage1 {
    /// Runs on a batch of patches and splits the result per patch. Patches of another size
    /// than the networks were trained on are an error.
    pub fn estimate(
        &self,
        inputs: &[&Stage1Input],
        device: &Device,
    ) -> Result<Vec<PatchEstimate>, PerceptionError> {
        let size = self.config.patch_size;
        if let Some(bad) = inputs.iter().find(|i| i.size != size) {
            return Err(PerceptionError::Invalid(format!(
                "patch of {0}×{0} px: these weights take {size}×{size}",
                bad.size
            )));
        }
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        let out = self.model.forward(&Stage1Batch::new(inputs, device));
        let depth = to_vec(out.depth_m)?;
        let normals = to_vec(out.normals)?;
        let plane = size * size;
        Ok(depth
            .chunks_exact(plane)
            .zip(normals.chunks_exact(3 * plane))
            .map(|(d, n)| PatchEstimate {
                depth_m: d.to_vec(),
                normals: n.to_vec(),
            })
            .collect())
    }
}

/// The consistency-trained pair in `dir` (`consistency.{json,bpk}`): stage 1 as shipped.
pub fn load_consistency(dir: &Path, device: &Device) -> Result<Stage1, PerceptionError> {
    let (config, model) =
        WeightsPath::new(dir, "consistency").load(|c: &Stage1Config| c.init(device))?;
    Ok(Stage1 { config, model })
}

/// What inference reads of a stage-1 run's options (`NAME.train.json`, written by
/// [`crate::training::stage1::train`]): the patch side the networks were trained on, px.
#[derive(Deserialize)]
struct TrainingRecord {
    patch_size: usize,
}

/// The separately trained pair in `dir` (`depth.*` and `normals.*`), for the ablation.
/// The patch size is the one `depth` was trained on (its `depth.train.json`), or
/// [`crate::PATCH_SIZE`] for weights without a training record.
pub fn load_separate(dir: &Path, device: &Device) -> Result<Stage1, PerceptionError> {
    let (depth_config, depth) =
        WeightsPath::new(dir, "depth").load(|c: &DepthNetConfig| c.init(device))?;
    let (normals_config, normals) =
        WeightsPath::new(dir, "normals").load(|c: &NormalNetConfig| c.init(device))?;
    let record = dir.join("depth.train.json");
    let patch_size = match std::fs::read_to_string(&record) {
        Ok(text) => {
            let options: TrainingRecord =
                serde_json::from_str(&text).map_err(|e| PerceptionError::Format {
                    path: record.clone(),
                    reason: e.to_string(),
                })?;
            options.patch_size
        }
        Err(_) => PATCH_SIZE,
    };
    Ok(Stage1 {
        config: Stage1Config::new(depth_config, normals_config, patch_size),
        model: Stage1Model { depth, normals },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::patch;

    #[test]
    fn stage1_runs_on_its_patch_size_only() -> Result<(), PerceptionError> {
        let device = Device::flex();
        let config = Stage1Config::standard(16);
        let stage1 = Stage1 {
            model: config.init(&device),
            config,
        };
        let input = Stage1Input::from_patch(&patch(16))?;
        let out = stage1.estimate(&[&input], &device)?;
        assert_eq!(out.len(), 1);
        assert!(out[0].depth_m.iter().all(|d| d.is_finite()));
        // Unit normals.
        let plane = 16 * 16;
        for p in 0..plane {
            let n = [0, 1, 2].map(|c| out[0].normals[c * plane + p]);
            let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((norm - 1.0).abs() < 1e-3, "{norm}");
        }
        let wrong = Stage1Input::from_patch(&patch(8))?;
        assert!(
            matches!(stage1.estimate(&[&wrong], &device), Err(PerceptionError::Invalid(m)) if m.contains("8×8"))
        );
        Ok(())
    }

    #[test]
    fn weights_round_trip_and_bad_files_name_themselves() -> Result<(), PerceptionError> {
        let device = Device::flex();
        let dir = std::env::temp_dir().join(format!("clearbench-weights-{}", std::process::id()));
        let config = Stage1Config::standard(16);
        let model = config.init(&device);
        let input = Stage1Input::from_patch(&patch(16))?;
        let before = Stage1 {
            config: config.clone(),
            model: model.clone(),
        }
        .estimate(&[&input], &device)?;
        let path = WeightsPath::new(&dir, "consistency");
        path.save(&config, model)?;
        let loaded = load_consistency(&dir, &device)?;
        assert_eq!(loaded.estimate(&[&input], &device)?, before);
        // Corrupt weights, a missing file.
        std::fs::write(path.weights(), b"not burnpack").map_err(|source| PerceptionError::Io {
            path: path.weights(),
            source,
        })?;
        let err = load_consistency(&dir, &device)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("consistency.bpk"), "{err}");
        let err = load_separate(&dir, &device)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("depth.json"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
        Ok(())
    }
}
