//! Stage 1's inputs: each object patch made ready for the networks ([`Stage1Input`]), a
//! batch of them as tensors ([`Stage1Batch`]), and what stage 1 says about one patch
//! ([`PatchEstimate`]).
//!
//! Depth enters and leaves the networks normalised per patch: `(d − z₀) / DEPTH_SCALE_M`, where
//! the reference depth `z₀` is a low quantile ([`REFERENCE_QUANTILE`]) of the patch's valid
//! sensor depths: the table near the object, not the floor behind it when the object stands
//! near the table's edge (a median there can land metres away). `F_D` outputs a correction of
//! the sensor depth where the sensor returned off the object, and of `z₀` on the object and
//! wherever the sensor did not return. `F_SN` sees depth as
//! geometry: each pixel's depth back-projected along its ray (`d · K⁻¹p`, from the ray patch of
//! equation 1), relative to the point at `z₀` on the patch's mean ray and in the same units,
//! so that one network serves every crop scale and distance.

use burn::tensor::{Device, Tensor, TensorData};

use crate::core::error::PerceptionError;
use crate::core::tensor::stack;
use crate::data::patch::Patch;
use crate::data::silhouette::Silhouette;

/// Depth unit of the networks, m.
pub const DEPTH_SCALE_M: f32 = 0.1;
/// `F_D`'s input planes: RGB (3), sensor depth (1), depth valid (1), object mask (1).
pub const DEPTH_INPUT_CHANNELS: usize = 6;
/// `F_SN`'s input planes: back-projected point (3), object mask (1).
pub const NORMAL_INPUT_CHANNELS: usize = 4;
/// Normalised depths and points are clamped to ± this (0.5 m): the floor behind the table
/// matters to no object.
pub const INPUT_LIMIT: f32 = 5.0;

/// One patch made ready for the networks.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage1Input {
    /// Side `S`, px.
    pub size: usize,
    /// Reference depth `z₀`, m.
    pub reference_depth_m: f32,
    /// `F_D`'s input, [`DEPTH_INPUT_CHANNELS`] planes.
    pub depth_input: Vec<f32>,
    /// What `F_D`'s output corrects, m: the sensor depth where valid off the object, else
    /// `z₀` (on glass the sensor may read the floor behind it); 1 plane.
    pub base_depth_m: Vec<f32>,
    /// `K⁻¹p` per pixel (z = 1), 3 planes.
    pub rays: Vec<f32>,
    /// Object mask, 1 plane.
    pub mask: Vec<f32>,
    /// The object's outline at full resolution.
    pub silhouette: Silhouette,
}

/// Quantile of the valid sensor depths of a patch taken as its reference depth `z₀`.
pub const REFERENCE_QUANTILE: f64 = 0.2;

/// The `q`-quantile of the positive, finite values, or `None`.
fn quantile(mut values: Vec<f32>, q: f64) -> Option<f32> {
    values.retain(|d| d.is_finite() && *d > 0.0);
    if values.is_empty() {
        return None;
    }
    let k = ((values.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = values.select_nth_unstable_by(k, f32::total_cmp);
    Some(*x)
}

impl Stage1Input {
    /// Prepares `patch`. Fails when the patch has no object pixel or no valid sensor depth at
    /// all (nothing to anchor the depth to), and on non-finite inputs.
    pub fn from_patch(patch: &Patch) -> Result<Self, PerceptionError> {
        let plane = patch.size * patch.size;
        if plane == 0 || patch.mask_pixels() == 0 {
            return Err(PerceptionError::Invalid(format!(
                "object {}: empty mask",
                patch.object_id
            )));
        }
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !(finite(&patch.rgb) && finite(&patch.depth_raw) && finite(&patch.ray)) {
            return Err(PerceptionError::Invalid(format!(
                "object {}: the patch holds NaN or infinite values",
                patch.object_id
            )));
        }
        let z0 = quantile(patch.depth_raw.clone(), REFERENCE_QUANTILE).ok_or_else(|| {
            PerceptionError::Invalid(format!(
                "object {}: no valid sensor depth in its patch",
                patch.object_id
            ))
        })?;
        let mut depth_input = vec![0.0; DEPTH_INPUT_CHANNELS * plane];
        depth_input[..3 * plane].copy_from_slice(&patch.rgb);
        let mut base_depth_m = vec![z0; plane];
        for p in 0..plane {
            let d = patch.depth_raw[p];
            if d > 0.0 {
                depth_input[3 * plane + p] =
                    ((d - z0) / DEPTH_SCALE_M).clamp(-INPUT_LIMIT, INPUT_LIMIT);
                depth_input[4 * plane + p] = 1.0;
                if patch.mask[p] < 0.5 {
                    base_depth_m[p] = d;
                }
            }
        }
        depth_input[5 * plane..].copy_from_slice(&patch.mask);
        // Equation 1's ray is K⁻¹p / ‖K⁻¹p‖², whose z is 1 / ‖K⁻¹p‖²: dividing by it gives K⁻¹p.
        let mut rays = vec![0.0; 3 * plane];
        for p in 0..plane {
            let z = patch.ray[2 * plane + p];
            if z <= 0.0 {
                return Err(PerceptionError::Invalid(format!(
                    "object {}: a ray of the patch points away from the camera",
                    patch.object_id
                )));
            }
            for c in 0..3 {
                rays[c * plane + p] = patch.ray[c * plane + p] / z;
            }
        }
        Ok(Self {
            size: patch.size,
            reference_depth_m: z0,
            depth_input,
            base_depth_m,
            rays,
            mask: patch.mask.clone(),
            silhouette: patch.silhouette.clone(),
        })
    }

    /// Mirrors the patch left to right: the planes flip and so does the camera's x axis.
    pub fn mirrored(&self) -> Self {
        let s = self.size;
        let flip = |planes: &[f32], negate| mirror_planes(planes, s, negate);
        Self {
            size: s,
            reference_depth_m: self.reference_depth_m,
            depth_input: flip(&self.depth_input, None),
            base_depth_m: flip(&self.base_depth_m, None),
            rays: flip(&self.rays, Some(0)),
            mask: flip(&self.mask, None),
            silhouette: self.silhouette.mirrored(),
        }
    }
}

/// Mirrors channel-major planes left to right, negating plane `negate` (a normal's x).
pub fn mirror_planes(planes: &[f32], size: usize, negate: Option<usize>) -> Vec<f32> {
    let mut out = vec![0.0; planes.len()];
    for (c, (src, dst)) in planes
        .chunks_exact(size * size)
        .zip(out.chunks_exact_mut(size * size))
        .enumerate()
    {
        let sign = if Some(c) == negate { -1.0 } else { 1.0 };
        for i in 0..size {
            for j in 0..size {
                dst[i * size + j] = sign * src[i * size + (size - 1 - j)];
            }
        }
    }
    out
}

/// A batch of [`Stage1Input`]s as tensors.
#[derive(Clone, Debug)]
pub struct Stage1Batch {
    /// `[batch, DEPTH_INPUT_CHANNELS, s, s]`.
    pub depth_input: Tensor<4>,
    /// Reference depths, m: `[batch, 1, 1, 1]`.
    pub reference_depth_m: Tensor<4>,
    /// What `F_D` corrects, m: `[batch, 1, s, s]`.
    pub base_depth_m: Tensor<4>,
    /// `K⁻¹p`: `[batch, 3, s, s]`.
    pub rays: Tensor<4>,
    /// `[batch, 1, s, s]`.
    pub mask: Tensor<4>,
}

impl Stage1Batch {
    /// Stacks `inputs`, which share one size.
    pub fn new(inputs: &[&Stage1Input], device: &Device) -> Self {
        let s = inputs.first().map_or(0, |i| i.size);
        let z0: Vec<f32> = inputs.iter().map(|i| i.reference_depth_m).collect();
        let n = inputs.len();
        let planes =
            |f: fn(&Stage1Input) -> &[f32]| inputs.iter().map(|i| f(i)).collect::<Vec<_>>();
        Self {
            depth_input: stack(&planes(|i| &i.depth_input), DEPTH_INPUT_CHANNELS, s, device),
            reference_depth_m: Tensor::from_data(TensorData::new(z0, [n, 1, 1, 1]), device),
            base_depth_m: stack(&planes(|i| &i.base_depth_m), 1, s, device),
            rays: stack(&planes(|i| &i.rays), 3, s, device),
            mask: stack(&planes(|i| &i.mask), 1, s, device),
        }
    }

    /// Metric depth `[batch, 1, s, s]` from `F_D`'s output, a correction of the base depth in
    /// [`DEPTH_SCALE_M`] units.
    pub fn depth_m(&self, correction: Tensor<4>) -> Tensor<4> {
        correction * DEPTH_SCALE_M + self.base_depth_m.clone()
    }

    /// `F_SN`'s input from a metric depth `[batch, 1, s, s]`: the back-projected points relative
    /// to the reference point, in [`DEPTH_SCALE_M`] units, and the mask.
    pub fn normal_input(&self, depth_m: Tensor<4>) -> Tensor<4> {
        // [batch, 3, 1, 1]: the point at z₀ on the patch's mean ray.
        let centre = self.rays.clone().mean_dim(2).mean_dim(3) * self.reference_depth_m.clone();
        let points = ((self.rays.clone() * depth_m - centre) / DEPTH_SCALE_M)
            .clamp(-INPUT_LIMIT, INPUT_LIMIT);
        Tensor::cat(vec![points, self.mask.clone()], 1)
    }
}

/// Stage 1 on one patch, for inference: completed depth (m) and unit normals, channel-major.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchEstimate {
    /// Completed depth, m, 1 plane.
    pub depth_m: Vec<f32>,
    /// Unit normals in the camera frame, 3 planes.
    pub normals: Vec<f32>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::patch;

    #[test]
    fn inputs_are_normalised_around_the_sensor_depth() -> Result<(), PerceptionError> {
        let s = 8;
        let input = Stage1Input::from_patch(&patch(s))?;
        assert_eq!(input.reference_depth_m, 0.8); // half the pixels are invalid: q0.2 of the rest
        let plane = s * s;
        // Right half: sensor depth at z₀ → 0, valid; left half: no return → 0, invalid.
        assert_eq!(input.depth_input[3 * plane + s - 1], 0.0);
        assert_eq!(input.depth_input[4 * plane + s - 1], 1.0);
        assert_eq!(input.depth_input[4 * plane], 0.0);
        assert_eq!(input.depth_input[5 * plane], 1.0);
        // K⁻¹p has z = 1.
        assert!(
            input.rays[2 * plane..]
                .iter()
                .all(|z| (z - 1.0).abs() < 1e-6)
        );
        // Mirroring twice is the identity; once, it negates the rays' x.
        assert_eq!(input.mirrored().mirrored(), input);
        assert_eq!(input.mirrored().rays[0], -input.rays[s - 1]);
        Ok(())
    }

    #[test]
    fn bad_patches_are_errors_not_nan() {
        let s = 8;
        let mut empty = patch(s);
        empty.mask.fill(0.0);
        assert!(
            matches!(Stage1Input::from_patch(&empty), Err(PerceptionError::Invalid(m)) if m.contains("empty mask"))
        );
        let mut blind = patch(s);
        blind.depth_raw.fill(0.0);
        assert!(
            matches!(Stage1Input::from_patch(&blind), Err(PerceptionError::Invalid(m)) if m.contains("no valid sensor depth"))
        );
        let mut nan = patch(s);
        nan.rgb[3] = f32::NAN;
        assert!(Stage1Input::from_patch(&nan).is_err());
    }
}
