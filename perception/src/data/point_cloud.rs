//! The generalized point cloud of TransNet's second stage: `N` pixels sampled inside the
//! object mask, each with its RGB, ray direction (equation 1), completed depth and estimated
//! normal — `P ∈ ℝ^{N×10}` — and the translation prior `t_prior`, the mean back-projected
//! point of the sampled pixels (equation 5).

use rand::Rng;

use crate::core::error::PerceptionError;
use crate::data::stage1_input::{PatchEstimate, Stage1Input};

/// Channels per point: RGB (3), ray direction (3), completed depth (1), normal (3).
pub const POINT_CHANNELS: usize = 10;

/// Default points per object.
pub const DEFAULT_POINTS: usize = 256;

/// Masks with fewer pixels give no point cloud: too little of the object is seen to place it.
pub const MIN_MASK_PIXELS: usize = 16;

/// One object's generalized point cloud.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneralizedPointCloud {
    /// `[N, POINT_CHANNELS]`, row-major.
    pub features: Vec<f32>,
    /// The patch pixel of each point.
    pub pixels: Vec<usize>,
    /// Each point back-projected, `K⁻¹[u v 1]ᵀ · D̂`, camera frame, m.
    pub points_m: Vec<[f32; 3]>,
    /// `t_prior`: the mean of `points_m`, m.
    pub translation_prior_m: [f32; 3],
}

impl GeneralizedPointCloud {
    /// Samples `n` mask pixels of `input` (with replacement when the mask is smaller than `n`,
    /// so every cloud has `n` points) and gathers their features from the patch and its stage-1
    /// estimate. Fails on a mask of fewer than [`MIN_MASK_PIXELS`], on `n == 0` and on
    /// non-finite estimates.
    pub fn sample(
        input: &Stage1Input,
        estimate: &PatchEstimate,
        n: usize,
        rng: &mut impl Rng,
    ) -> Result<Self, PerceptionError> {
        let plane = input.size * input.size;
        let mask: Vec<usize> = (0..plane).filter(|&p| input.mask[p] > 0.5).collect();
        if n == 0 {
            return Err(PerceptionError::Invalid("a point cloud of 0 points".into()));
        }
        if mask.len() < MIN_MASK_PIXELS {
            return Err(PerceptionError::Invalid(format!(
                "a mask of {} pixels: at least {MIN_MASK_PIXELS} are needed to place the object",
                mask.len()
            )));
        }
        if estimate.depth_m.len() != plane || estimate.normals.len() != 3 * plane {
            return Err(PerceptionError::Invalid(format!(
                "a stage-1 estimate of {} depths for a {0}×{0} patch",
                input.size
            )));
        }
        let pixels: Vec<usize> = if mask.len() >= n {
            rand::seq::index::sample(rng, mask.len(), n)
                .into_iter()
                .map(|k| mask[k])
                .collect()
        } else {
            (0..n)
                .map(|_| mask[rng.random_range(0..mask.len())])
                .collect()
        };
        let mut features = Vec::with_capacity(n * POINT_CHANNELS);
        let mut points_m = Vec::with_capacity(n);
        for &p in &pixels {
            let depth = estimate.depth_m[p];
            let k_inv_p = [0, 1, 2].map(|c| input.rays[c * plane + p]);
            let normal = [0, 1, 2].map(|c| estimate.normals[c * plane + p]);
            if !(depth.is_finite() && normal.iter().all(|x| x.is_finite())) {
                return Err(PerceptionError::Invalid(format!(
                    "the stage-1 estimate is not finite at patch pixel {p}"
                )));
            }
            // Equation 1: K⁻¹p / ‖K⁻¹p‖².
            let norm2: f32 = k_inv_p.iter().map(|x| x * x).sum();
            let ray = k_inv_p.map(|x| x / norm2);
            features.extend([0, 1, 2].map(|c| input.depth_input[c * plane + p]));
            features.extend(ray);
            features.push(depth);
            features.extend(normal);
            points_m.push(k_inv_p.map(|x| x * depth));
        }
        let mut prior = [0.0f32; 3];
        for q in &points_m {
            for c in 0..3 {
                prior[c] += q[c] / n as f32;
            }
        }
        Ok(Self {
            features,
            pixels,
            points_m,
            translation_prior_m: prior,
        })
    }

    /// Points in the cloud.
    pub fn len(&self) -> usize {
        self.pixels.len()
    }

    /// Whether the cloud has no point (never, for a sampled one).
    pub fn is_empty(&self) -> bool {
        self.pixels.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A 4 × 4 patch whose K⁻¹p is (j, i, 1) and whose mask is the first `masked` pixels.
    fn input(masked: usize) -> Stage1Input {
        let (s, plane) = (4, 16);
        let mut rays = vec![1.0; 3 * plane];
        for p in 0..plane {
            rays[p] = (p % s) as f32;
            rays[plane + p] = (p / s) as f32;
        }
        Stage1Input {
            size: s,
            reference_depth_m: 1.0,
            depth_input: (0..6 * plane).map(|k| k as f32 / 100.0).collect(),
            base_depth_m: vec![1.0; plane],
            rays,
            mask: (0..plane).map(|p| f32::from(p < masked)).collect(),
            silhouette: Default::default(),
        }
    }

    fn estimate() -> PatchEstimate {
        PatchEstimate {
            depth_m: (0..16).map(|p| 1.0 + p as f32 / 10.0).collect(),
            normals: (0..48).map(|k| if k >= 32 { -1.0 } else { 0.0 }).collect(),
        }
    }

    #[test]
    fn points_carry_the_ten_features_and_the_prior_is_their_mean() -> Result<(), PerceptionError> {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let input = input(16);
        let cloud = GeneralizedPointCloud::sample(&input, &estimate(), 16, &mut rng)?;
        assert_eq!(cloud.len(), 16);
        assert_eq!(cloud.features.len(), 16 * POINT_CHANNELS);
        // All 16 pixels are drawn once each.
        let mut seen = cloud.pixels.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..16).collect::<Vec<_>>());
        for (k, &p) in cloud.pixels.iter().enumerate() {
            let f = &cloud.features[k * POINT_CHANNELS..(k + 1) * POINT_CHANNELS];
            assert_eq!(f[0], p as f32 / 100.0); // red
            let (x, y) = ((p % 4) as f32, (p / 4) as f32);
            let norm2 = x * x + y * y + 1.0;
            assert!((f[3] - x / norm2).abs() < 1e-6 && (f[5] - 1.0 / norm2).abs() < 1e-6);
            assert_eq!(f[6], 1.0 + p as f32 / 10.0); // completed depth
            assert_eq!(&f[7..], &[0.0, 0.0, -1.0]); // normal
            let d = f[6];
            assert_eq!(cloud.points_m[k], [x * d, y * d, d]);
        }
        // t_prior by hand: mean over all 16 pixels of (j·d, i·d, d), d = 1 + p/10.
        let d = |p: usize| 1.0 + p as f32 / 10.0;
        let mean_z: f32 = (0..16).map(d).sum::<f32>() / 16.0;
        let mean_x: f32 = (0..16).map(|p| (p % 4) as f32 * d(p)).sum::<f32>() / 16.0;
        assert!((cloud.translation_prior_m[2] - mean_z).abs() < 1e-5);
        assert!((cloud.translation_prior_m[0] - mean_x).abs() < 1e-5);
        Ok(())
    }

    #[test]
    fn small_masks_repeat_pixels_tiny_ones_are_refused() -> Result<(), PerceptionError> {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let cloud = GeneralizedPointCloud::sample(&input(16), &estimate(), 40, &mut rng)?;
        assert_eq!(cloud.len(), 40);
        let three = GeneralizedPointCloud::sample(&input(3), &estimate(), 8, &mut rng);
        assert!(matches!(three, Err(PerceptionError::Invalid(m)) if m.contains("3 pixels")));
        assert!(GeneralizedPointCloud::sample(&input(16), &estimate(), 0, &mut rng).is_err());
        let mut nan = estimate();
        nan.depth_m.fill(f32::NAN);
        assert!(GeneralizedPointCloud::sample(&input(16), &nan, 8, &mut rng).is_err());
        // Seeded: the same draw twice.
        let a = GeneralizedPointCloud::sample(
            &input(16),
            &estimate(),
            8,
            &mut ChaCha8Rng::seed_from_u64(3),
        )?;
        let b = GeneralizedPointCloud::sample(
            &input(16),
            &estimate(),
            8,
            &mut ChaCha8Rng::seed_from_u64(3),
        )?;
        assert_eq!(a, b);
        Ok(())
    }
}
