//! Stage 2's loss: the paper's equations 7–9 with its weights, on a batch of freshly sampled
//! point clouds and their truth.

use burn::tensor::{Device, Tensor, TensorData};
use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::core::error::PerceptionError;
use crate::data::point_cloud::GeneralizedPointCloud;
use crate::data::samples::PoseSample;
use crate::models::pose_input::stack_clouds;
use crate::models::pose_net::{PoseInput, PoseNetConfig, PoseOutput, RESIDUAL_SCALE_M, SYMMETRIC};

/// The paper's loss weights `{λ_rx, λ_rz, λ_ra, λ_t, λ_s, λ_con_x, λ_con_z}`.
pub const LOSS_WEIGHTS: [f32; 7] = [8e-4, 8e-4, 4e-4, 8e-4, 8e-4, 1e-4, 1e-4];

/// `α` of the confidence loss: the confidence learned is `exp(−α ‖â − a*‖)`.
pub const CONFIDENCE_ALPHA: f32 = 13.7;

/// The truth of a batch, as tensors.
#[derive(Clone, Debug)]
pub struct PoseTruth {
    /// `t* − t_prior`, m: `[batch, 3]`.
    pub translation_residual_m: Tensor<2>,
    /// `a*_x`: `[batch, 3]`.
    pub axis_x: Tensor<2>,
    /// `a*_z`: `[batch, 3]`.
    pub axis_z: Tensor<2>,
    /// `s* − s_prior`, m: `[batch, 3]`.
    pub scale_residual_m: Tensor<2>,
    /// 1 for objects whose x axis is defined (not symmetric): `[batch, 1]`.
    pub x_defined: Tensor<2>,
}

/// The terms of the loss, for reports.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct LossTerms {
    /// `L_t`, m.
    pub translation: f32,
    /// `L_rz`.
    pub axis_z: f32,
    /// `L_s`, m.
    pub scale: f32,
}

fn unit(a: Tensor<2>) -> Tensor<2> {
    let norm = a.clone().powf_scalar(2.0).sum_dim(1).sqrt().clamp_min(1e-6);
    a / norm
}

/// The paper's stage-2 loss `L` (equation 9) with [`LOSS_WEIGHTS`], and its main terms. The
/// x-axis terms count only for objects whose x axis is defined.
pub fn pose_loss(out: &PoseOutput, truth: &PoseTruth) -> (Tensor<1>, [Tensor<1>; 3]) {
    let r = RESIDUAL_SCALE_M;
    let l_t = (out.translation.clone() * r - truth.translation_residual_m.clone())
        .abs()
        .mean();
    let l_s = (out.scale.clone() * r - truth.scale_residual_m.clone())
        .abs()
        .mean();
    let (ax, az) = (unit(out.axis_x.clone()), unit(out.axis_z.clone()));
    // L_r = |â − a*| + 1 − ⟨â, a*⟩, per object.
    let axis_loss = |a: &Tensor<2>, truth: &Tensor<2>| {
        let l1 = (a.clone() - truth.clone()).abs().sum_dim(1);
        let cos = (a.clone() * truth.clone()).sum_dim(1);
        l1 - cos + 1.0
    };
    let defined = truth.x_defined.clone();
    let count_x = defined.clone().sum().clamp_min(1.0);
    let l_rx = (axis_loss(&ax, &truth.axis_x) * defined.clone()).sum() / count_x.clone();
    let l_rz = axis_loss(&az, &truth.axis_z).mean();
    let l_a = (ax.clone() * az.clone()).sum_dim(1).abs().mean();
    let confidence_loss = |a: &Tensor<2>, truth: &Tensor<2>, c: &Tensor<2>| {
        let distance = (a.clone() - truth.clone())
            .powf_scalar(2.0)
            .sum_dim(1)
            .sqrt()
            .detach();
        (c.clone() - (distance * -CONFIDENCE_ALPHA).exp()).abs()
    };
    let l_con_x =
        (confidence_loss(&ax, &truth.axis_x, &out.confidence_x) * defined).sum() / count_x;
    let l_con_z = confidence_loss(&az, &truth.axis_z, &out.confidence_z).mean();
    let [w_rx, w_rz, w_ra, w_t, w_s, w_cx, w_cz] = LOSS_WEIGHTS;
    let total = l_rx * w_rx
        + l_rz.clone() * w_rz
        + l_a * w_ra
        + l_t.clone() * w_t
        + l_s.clone() * w_s
        + l_con_x * w_cx
        + l_con_z * w_cz;
    (total, [l_t, l_rz, l_s])
}

/// Samples one cloud per object and stacks the network input and truth.
pub fn pose_batch(
    config: &PoseNetConfig,
    samples: &[&PoseSample],
    rng: &mut impl Rng,
    device: &Device,
) -> Result<(PoseInput, PoseTruth), PerceptionError> {
    let (priors, points) = (&config.scale_prior_m, config.points);
    let mut clouds = Vec::with_capacity(samples.len());
    for s in samples {
        clouds.push(GeneralizedPointCloud::sample(
            &s.input,
            &s.estimate,
            points,
            rng,
        )?);
    }
    let refs: Vec<&GeneralizedPointCloud> = clouds.iter().collect();
    let categories: Vec<usize> = samples.iter().map(|s| s.category).collect();
    let input = stack_clouds(config, &refs, &categories, device);
    let b = samples.len();
    let mut t = Vec::with_capacity(3 * b);
    let mut ax = Vec::with_capacity(3 * b);
    let mut az = Vec::with_capacity(3 * b);
    let mut s_res = Vec::with_capacity(3 * b);
    let mut defined = Vec::with_capacity(b);
    for (s, cloud) in samples.iter().zip(&clouds) {
        let pose = &s.camera_from_object;
        let truth_t = pose.translation.vector;
        t.extend((0..3).map(|k| truth_t[k] as f32 - cloud.translation_prior_m[k]));
        let x = pose.rotation * Vector3::x();
        let z = pose.rotation * Vector3::z();
        ax.extend(x.iter().map(|&v| v as f32));
        az.extend(z.iter().map(|&v| v as f32));
        let prior = priors.get(s.category).copied().unwrap_or([0.0; 3]);
        s_res.extend((0..3).map(|k| s.size_m[k] as f32 - prior[k]));
        defined.push(if SYMMETRIC[s.category] { 0.0 } else { 1.0 });
    }
    let t2 = |v: Vec<f32>, w: usize| Tensor::from_data(TensorData::new(v, [b, w]), device);
    Ok((
        input,
        PoseTruth {
            translation_residual_m: t2(t, 3),
            axis_x: t2(ax, 3),
            axis_z: t2(az, 3),
            scale_residual_m: t2(s_res, 3),
            x_defined: t2(defined, 1),
        },
    ))
}
