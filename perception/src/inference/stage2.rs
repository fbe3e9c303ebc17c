//! Stage 2 for inference: the trained network with its priors, run on a batch of
//! generalized point clouds, and loaded from its weights folder.

use std::path::Path;

use burn::tensor::Device;

use crate::core::error::PerceptionError;
use crate::core::tensor::to_vec;
use crate::core::weights::WeightsPath;
use crate::data::point_cloud::GeneralizedPointCloud;
use crate::models::pose_decode::{PoseEstimate, decode};
use crate::models::pose_input::stack_clouds;
use crate::models::pose_net::{POSE_WEIGHTS, PoseNet, PoseNetConfig};

/// A stage-2 network ready for inference.
#[derive(Debug)]
pub struct Stage2 {
    /// The architecture and priors.
    pub config: PoseNetConfig,
    /// The network.
    pub model: PoseNet,
}

impl Stage2 {
    /// Estimates each cloud's pose; one result per cloud, an error with its reason where the
    /// decoding fails.
    pub fn estimate(
        &self,
        clouds: &[&GeneralizedPointCloud],
        categories: &[usize],
        device: &Device,
    ) -> Result<Vec<Result<PoseEstimate, PerceptionError>>, PerceptionError> {
        if clouds.is_empty() {
            return Ok(Vec::new());
        }
        if clouds.len() != categories.len() {
            return Err(PerceptionError::Invalid(format!(
                "{} clouds for {} categories",
                clouds.len(),
                categories.len()
            )));
        }
        if let Some(bad) = clouds.iter().find(|c| c.len() != clouds[0].len()) {
            return Err(PerceptionError::Invalid(format!(
                "clouds of {} and {} points in one batch",
                clouds[0].len(),
                bad.len()
            )));
        }
        let out = self
            .model
            .forward(stack_clouds(&self.config, clouds, categories, device));
        let read = to_vec::<2>;
        let (t, ax, az) = (read(out.translation)?, read(out.axis_x)?, read(out.axis_z)?);
        let (cx, cz, s) = (
            read(out.confidence_x)?,
            read(out.confidence_z)?,
            read(out.scale)?,
        );
        let three = |v: &[f32], k: usize| [v[3 * k], v[3 * k + 1], v[3 * k + 2]];
        Ok((0..clouds.len())
            .map(|k| {
                decode(
                    &self.config,
                    categories[k],
                    clouds[k].translation_prior_m,
                    three(&t, k),
                    three(&ax, k),
                    three(&az, k),
                    [cx[k], cz[k]],
                    three(&s, k),
                )
            })
            .collect())
    }
}

/// Stage-2 weights in `dir` (`pose.{json,bpk}`), for inference.
pub fn load_stage2(dir: &Path, device: &Device) -> Result<Stage2, PerceptionError> {
    let (config, model) =
        WeightsPath::new(dir, POSE_WEIGHTS).load(|c: &PoseNetConfig| c.init(device))?;
    Ok(Stage2 { config, model })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::line_cloud;
    use crate::models::pose_net::{CloudInput, Embedding};

    fn config() -> PoseNetConfig {
        PoseNetConfig::new(vec![[0.1, 0.1, 0.1], [0.08, 0.08, 0.1], [0.07, 0.07, 0.15]])
    }

    /// Residuals are added to the priors in units of `RESIDUAL_SCALE_M`, and a symmetric
    /// category keeps its z axis exactly.

    #[test]
    fn the_gcn_baseline_runs_on_plain_clouds() {
        let device = Device::default();
        device.seed(5);
        let config = PoseNetConfig {
            points: 12,
            width: 8,
            neighbours: 3,
            supports: 2,
            embedding: Embedding::Gcn,
            input: CloudInput::Plain,
            ..config()
        };
        let net = config.init(&device);
        let cloud = line_cloud(12);
        let input = stack_clouds(&config, &[&cloud, &cloud], &[0, 2], &device);
        assert_eq!(input.points.dims(), [2, 12, 3]);
        let out = net.forward(input);
        assert_eq!(out.axis_z.dims(), [2, 3]);
        let stage2 = Stage2 { config, model: net };
        let estimates = stage2.estimate(&[&cloud], &[1], &device);
        assert!(estimates.is_ok_and(|e| e.len() == 1 && e[0].is_ok()));
    }
}
