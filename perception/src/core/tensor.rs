//! Tensor helpers: channel-major planes stacked into a batch, a tensor read back.

use burn::tensor::{Device, Tensor, TensorData};

use crate::core::error::PerceptionError;

/// Stacks equal-length planes into a `[batch, channels, s, s]` tensor.
pub fn stack(planes: &[&[f32]], channels: usize, size: usize, device: &Device) -> Tensor<4> {
    let data: Vec<f32> = planes.iter().flat_map(|p| p.iter().copied()).collect();
    Tensor::from_data(
        TensorData::new(data, [planes.len(), channels, size, size]),
        device,
    )
}

/// Reads a tensor back into a `Vec<f32>`.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, PerceptionError> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PerceptionError::Invalid(format!("tensor readback: {e:?}")))
}
