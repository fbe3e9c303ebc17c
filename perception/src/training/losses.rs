//! The stage-1 losses of the paper's equation 3, all means over the `N_p` masked pixels of a
//! batch.
//!
//! - `L_d`: squared depth error inside the transparent mask, in [`DEPTH_SCALE_M`] units, plus
//!   [`BACKGROUND_WEIGHT`] times the same around the object (clearbench's addition: `F_SN`
//!   reads the completed depth of the whole patch, so it must stay sensible off the object).
//! - `L_s`: squared error of the unit normals inside the mask.
//! - `L_con`: squared difference between the normals estimated from the completed depth and
//!   those a frozen `F_SN` estimates from the true depth (Zamir et al.'s perceptual loss).

use burn::tensor::Tensor;

use crate::data::stage1_input::DEPTH_SCALE_M;

/// Weight of the depth error off the object in `L_d`.
pub const BACKGROUND_WEIGHT: f32 = 0.1;

/// `Σ_p w_p ‖a_p − b_p‖² / max(Σ_p w_p, 1)`.
///
/// # Shapes
/// `a`, `b`: `[batch, c, h, w]`; `weight`: `[batch, 1, h, w]` → `[1]`.
pub fn masked_l2(a: Tensor<4>, b: Tensor<4>, weight: Tensor<4>) -> Tensor<1> {
    let pixels = weight.clone().sum().clamp_min(1.0);
    let squared = (a - b).powi_scalar(2).sum_dim(1);
    (squared * weight).sum() / pixels
}

/// `L_d` for metric depths.
///
/// # Shapes
/// All `[batch, 1, h, w]`; `valid` is 1 where the true depth is known.
pub fn depth_loss(
    predicted_m: Tensor<4>,
    truth_m: Tensor<4>,
    mask: Tensor<4>,
    valid: Tensor<4>,
) -> Tensor<1> {
    let p = predicted_m / DEPTH_SCALE_M;
    let t = truth_m / DEPTH_SCALE_M;
    let inside = mask.clone() * valid.clone();
    let outside = (mask.neg() + 1.0) * valid;
    masked_l2(p.clone(), t.clone(), inside) + masked_l2(p, t, outside) * BACKGROUND_WEIGHT
}

/// `L_s`.
///
/// # Shapes
/// `predicted`, `truth`: `[batch, 3, h, w]`; `mask`: `[batch, 1, h, w]`.
pub fn normal_loss(predicted: Tensor<4>, truth: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    masked_l2(predicted, truth, mask)
}

/// `L_con`: `normals_of_truth` is `F_SN(D*)` and carries no gradient.
///
/// # Shapes
/// As [`normal_loss`].
pub fn consistency_loss(
    predicted: Tensor<4>,
    normals_of_truth: Tensor<4>,
    mask: Tensor<4>,
) -> Tensor<1> {
    masked_l2(predicted, normals_of_truth.detach(), mask)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn t(values: &[f32], shape: [usize; 4]) -> Tensor<4> {
        Tensor::from_data(TensorData::new(values.to_vec(), shape), &Device::flex())
    }

    fn scalar(x: Tensor<1>) -> f32 {
        x.into_data().try_to_vec::<f32>().map_or(f32::NAN, |v| v[0])
    }

    #[test]
    fn masked_l2_is_the_mean_over_masked_pixels() {
        // Two pixels of two channels; only the first is masked.
        // Pixel 0: (1, 2) vs (0, 0) → 5. Pixel 1 would give 100.
        let a = t(&[1.0, 10.0, 2.0, 0.0], [1, 2, 1, 2]);
        let b = t(&[0.0; 4], [1, 2, 1, 2]);
        let m = t(&[1.0, 0.0], [1, 1, 1, 2]);
        assert!((scalar(masked_l2(a.clone(), b.clone(), m)) - 5.0).abs() < 1e-6);
        // Both masked: (5 + 100) / 2.
        let m = t(&[1.0, 1.0], [1, 1, 1, 2]);
        assert!((scalar(masked_l2(a.clone(), b.clone(), m)) - 52.5).abs() < 1e-5);
        // An empty mask gives 0, not NaN.
        let m = t(&[0.0, 0.0], [1, 1, 1, 2]);
        assert_eq!(scalar(masked_l2(a, b, m)), 0.0);
    }

    #[test]
    fn depth_loss_weights_the_background() {
        // Errors of 0.1 m on the object and 0.2 m beside it: 1² + 0.1 · 2² in 0.1 m units.
        // The third pixel has no true depth and does not count.
        let p = t(&[1.1, 1.2, 5.0], [1, 1, 1, 3]);
        let truth = t(&[1.0, 1.0, 0.0], [1, 1, 1, 3]);
        let mask = t(&[1.0, 0.0, 0.0], [1, 1, 1, 3]);
        let valid = t(&[1.0, 1.0, 0.0], [1, 1, 1, 3]);
        let loss = scalar(depth_loss(p, truth, mask, valid));
        assert!((loss - 1.4).abs() < 1e-4, "{loss}");
    }

    #[test]
    fn normal_and_consistency_losses_are_squared_vector_errors() {
        // (0, 0, 1) against (1, 0, 0): ‖·‖² = 2; against itself: 0.
        let p = t(&[0.0, 0.0, 0.0, 0.0, 1.0, 1.0], [1, 3, 1, 2]);
        let truth = t(&[1.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1, 3, 1, 2]);
        let m = t(&[1.0, 1.0], [1, 1, 1, 2]);
        assert!((scalar(normal_loss(p.clone(), truth.clone(), m.clone())) - 1.0).abs() < 1e-6);
        assert!((scalar(consistency_loss(p, truth, m)) - 1.0).abs() < 1e-6);
    }
}
