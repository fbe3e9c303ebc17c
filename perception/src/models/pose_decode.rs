//! Stage 2's outputs decoded into an object's pose and size ([`PoseEstimate`]): residuals
//! added to the priors, axes made perpendicular.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::core::error::PerceptionError;
use crate::core::pose_geometry::orthogonalise;
use crate::models::pose_net::{PoseNetConfig, RESIDUAL_SCALE_M, SYMMETRIC};

/// One object's estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseEstimate {
    /// Category index (0-based, [`crate::CATEGORY_NAMES`] order).
    pub category: usize,
    /// Pose of the object's frame (centre, z its symmetry axis) in the camera frame.
    pub camera_from_object: Isometry3<f64>,
    /// 3D scale `[x, y, z]`, m.
    pub size_m: Vector3<f64>,
    /// Confidences of the x and z axes.
    pub confidence: [f64; 2],
}

/// Decodes the outputs for the object of `category` whose cloud had `translation_prior_m`:
/// residuals added to the priors, axes made perpendicular. For the symmetric categories the
/// z axis is kept and x is only made perpendicular to it; otherwise [`orthogonalise`] shares
/// the correction by confidence. `None` with a reason for degenerate axes.
#[allow(clippy::too_many_arguments, reason = "one object's decoded outputs")]
pub fn decode(
    config: &PoseNetConfig,
    category: usize,
    translation_prior_m: [f32; 3],
    translation: [f32; 3],
    axis_x: [f32; 3],
    axis_z: [f32; 3],
    confidence: [f32; 2],
    scale: [f32; 3],
) -> Result<PoseEstimate, PerceptionError> {
    let v = |a: [f32; 3]| Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    let (x, z) = (v(axis_x), v(axis_z));
    let [cx, cz] = confidence.map(|c| c as f64);
    let symmetric = SYMMETRIC.get(category).copied().unwrap_or(false);
    let rotation = if symmetric {
        let z = z
            .try_normalize(1e-9)
            .ok_or_else(|| PerceptionError::Invalid("the z-axis estimate is zero".into()))?;
        // Any x perpendicular to z will do: the one nearest the estimate, else the camera's.
        let x = [x, Vector3::x(), Vector3::y()]
            .into_iter()
            .find_map(|c| (c - z * z.dot(&c)).try_normalize(1e-6))
            .ok_or_else(|| PerceptionError::Invalid("no x axis perpendicular to z".into()))?;
        Rotation3::from_basis_unchecked(&[x, z.cross(&x), z])
    } else {
        orthogonalise(x, cx, z, cz).ok_or_else(|| {
            PerceptionError::Invalid("the axis estimates are parallel or zero".into())
        })?
    };
    let prior = config.scale_prior_m.get(category).ok_or_else(|| {
        PerceptionError::Invalid(format!("no scale prior for category {category}"))
    })?;
    let r = RESIDUAL_SCALE_M as f64;
    let t = v(translation_prior_m) + v(translation) * r;
    let size = (v(*prior) + v(scale) * r).map(|s| s.max(1e-3));
    if !(t.iter().all(|c| c.is_finite()) && size.iter().all(|c| c.is_finite())) {
        return Err(PerceptionError::Invalid(
            "the estimate is not finite".into(),
        ));
    }
    Ok(PoseEstimate {
        category,
        camera_from_object: Isometry3::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        size_m: size,
        confidence: [cx, cz],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> PoseNetConfig {
        PoseNetConfig::new(vec![[0.1, 0.1, 0.1], [0.08, 0.08, 0.1], [0.07, 0.07, 0.15]])
    }

    /// Residuals are added to the priors in units of `RESIDUAL_SCALE_M`, and a symmetric
    /// category keeps its z axis exactly.
    #[test]
    fn decode_adds_residuals_and_keeps_z_for_symmetric_objects() {
        let e = decode(
            &config(),
            1,
            [0.1, -0.2, 0.9],
            [0.5, 0.0, 0.2],
            [1.0, 0.0, 0.3],
            [0.0, 0.0, 2.0],
            [0.9, 0.4],
            [0.1, 0.0, -0.2],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let t = e.camera_from_object.translation.vector;
        assert!((t - Vector3::new(0.15, -0.2, 0.92)).norm() < 1e-6);
        assert!((e.size_m - Vector3::new(0.09, 0.08, 0.08)).norm() < 1e-6);
        let z = e.camera_from_object.rotation * Vector3::z();
        let x = e.camera_from_object.rotation * Vector3::x();
        assert!((z - Vector3::z()).norm() < 1e-9);
        // x: (1, 0, 0.3) without its z part.
        assert!((x - Vector3::x()).norm() < 1e-9);
        assert!(
            decode(
                &config(),
                0,
                [0.0; 3],
                [0.0; 3],
                [1.0, 0.0, 0.0],
                [0.0; 3],
                [0.5; 2],
                [0.0; 3]
            )
            .is_err()
        );
    }
}
