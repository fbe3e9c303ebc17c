//! The head camera's hand-eye calibration error: the pose the robot believes its camera has
//! is off the true one by a fixed offset, drawn once per episode.
//!
//! A real Fetch knows its head camera's pose through a kinematic calibration (ROS
//! `robot_calibration` with a checkerboard or LED targets in the gripper). Such calibrations
//! leave residuals of a few millimetres and a few tenths of a degree; at the table's 1 m from
//! the camera, 0.3° alone moves a point by 5 mm. The default, 3 mm and 0.3°, sits in that
//! range; `0,0` gives the simulator's exact camera pose.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, UnitSphere};

use crate::TaskError;

/// The size of the calibration error: every episode's offset has exactly this translation
/// length and rotation angle, in a direction and about an axis drawn uniformly.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationError {
    /// Length of the camera's position error, m. Default 3 mm.
    pub translation_m: f64,
    /// Angle of the camera's orientation error, degrees. Default 0.3°.
    pub rotation_deg: f64,
}

impl Default for CalibrationError {
    fn default() -> Self {
        Self {
            translation_m: 0.003,
            rotation_deg: 0.3,
        }
    }
}

impl CalibrationError {
    /// No error: the robot knows its camera's exact pose.
    pub const NONE: Self = Self {
        translation_m: 0.0,
        rotation_deg: 0.0,
    };

    /// Parses `T_MM,R_DEG` (millimetres and degrees, both finite and ≥ 0), e.g. `3,0.3`.
    pub fn parse(text: &str) -> Result<Self, TaskError> {
        let bad = |why: &str| {
            TaskError::Usage(format!(
                "--calibration-error {text}: {why}; expected T_MM,R_DEG, e.g. 3,0.3"
            ))
        };
        let (t, r) = text.split_once(',').ok_or_else(|| bad("no comma"))?;
        let number = |s: &str| -> Result<f64, TaskError> {
            let v: f64 = s.trim().parse().map_err(|_| bad("not a number"))?;
            if !v.is_finite() || v < 0.0 {
                return Err(bad("each part must be finite and non-negative"));
            }
            Ok(v)
        };
        Self::new(number(t)? / 1000.0, number(r)?)
    }

    /// A calibration error of `translation_m` and `rotation_deg`, both finite and ≥ 0.
    pub fn new(translation_m: f64, rotation_deg: f64) -> Result<Self, TaskError> {
        let usable = |v: f64| v.is_finite() && v >= 0.0;
        if !usable(translation_m) || !usable(rotation_deg) {
            return Err(TaskError::Usage(format!(
                "calibration error {translation_m} m, {rotation_deg}°: both must be finite and non-negative"
            )));
        }
        Ok(Self {
            translation_m,
            rotation_deg,
        })
    }

    /// `true_camera_from_believed`: the offset of one episode, drawn from `rng`. The robot
    /// believes its camera is at `world_from_camera * offset`.
    pub fn draw(&self, rng: &mut impl Rng) -> Isometry3<f64> {
        let direction = |rng: &mut dyn rand::RngCore| {
            let [x, y, z]: [f64; 3] = UnitSphere.sample(rng);
            Unit::new_normalize(Vector3::new(x, y, z))
        };
        let shift = direction(rng).into_inner() * self.translation_m;
        let axis = direction(rng);
        Isometry3::from_parts(
            Translation3::from(shift),
            UnitQuaternion::from_axis_angle(&axis, self.rotation_deg.to_radians()),
        )
    }

    /// `T_MM,R_DEG`, as [`parse`](Self::parse) reads it.
    pub fn label(&self) -> String {
        format!("{},{}", self.translation_m * 1000.0, self.rotation_deg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn parses_millimetres_and_degrees_and_refuses_the_rest() -> Result<(), TaskError> {
        let c = CalibrationError::parse("3,0.3")?;
        assert!((c.translation_m - 0.003).abs() < 1e-12 && (c.rotation_deg - 0.3).abs() < 1e-12);
        assert_eq!(CalibrationError::parse("0,0")?, CalibrationError::NONE);
        for bad in ["3", "a,1", "1,inf", "NaN,0", "-1,0", "1,-0.5", ""] {
            assert!(CalibrationError::parse(bad).is_err(), "{bad}");
        }
        Ok(())
    }

    #[test]
    fn the_drawn_offset_has_the_stated_size() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let c = CalibrationError::default();
        for _ in 0..20 {
            let offset = c.draw(&mut rng);
            assert!((offset.translation.vector.norm() - 0.003).abs() < 1e-12);
            assert!((offset.rotation.angle().to_degrees() - 0.3).abs() < 1e-9);
        }
        let none = CalibrationError::NONE.draw(&mut rng);
        assert!(none.translation.vector.norm() == 0.0 && none.rotation.angle() == 0.0);
    }
}
