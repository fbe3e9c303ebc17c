//! Motion primitives: time-parameterised Cartesian moves and gripper commands.

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::RobotError;
use crate::ik::check_non_negative;

/// Speed and acceleration limits of a Cartesian move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveLimits {
    /// Largest linear speed of the tool, m/s (default 0.15).
    pub max_speed_m_s: f64,
    /// Largest linear acceleration, m/s² (default 0.5).
    pub max_accel_m_s2: f64,
    /// Largest angular speed, rad/s (default 0.8).
    pub max_angular_speed_rad_s: f64,
    /// Largest angular acceleration, rad/s² (default 2).
    pub max_angular_accel_rad_s2: f64,
}

impl Default for MoveLimits {
    fn default() -> Self {
        Self {
            max_speed_m_s: 0.15,
            max_accel_m_s2: 0.5,
            max_angular_speed_rad_s: 0.8,
            max_angular_accel_rad_s2: 2.0,
        }
    }
}

impl MoveLimits {
    fn check(&self) -> Result<(), RobotError> {
        for (what, v) in [
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_accel_m_s2", self.max_accel_m_s2),
            ("max_angular_speed_rad_s", self.max_angular_speed_rad_s),
            ("max_angular_accel_rad_s2", self.max_angular_accel_rad_s2),
        ] {
            if check_non_negative(what, v)? == 0.0 {
                return Err(RobotError::InvalidParameter {
                    what: what.into(),
                    value: v,
                });
            }
        }
        Ok(())
    }
}

/// Time to cover `distance` from rest to rest with a trapezoidal (or triangular) profile.
pub(crate) fn trapezoid_duration(distance: f64, v_max: f64, a_max: f64) -> f64 {
    if distance <= 0.0 {
        return 0.0;
    }
    let ramp = v_max / a_max;
    if distance >= v_max * ramp {
        distance / v_max + ramp
    } else {
        2.0 * (distance / a_max).sqrt()
    }
}

/// Fraction `s(t)` in `[0, 1]` of a rest-to-rest trapezoidal move of `duration` whose peak
/// acceleration phase lasts `ramp` s.
pub(crate) fn trapezoid_fraction(t: f64, duration: f64, ramp: f64) -> f64 {
    if duration <= 0.0 || t >= duration {
        return 1.0;
    }
    if t <= 0.0 {
        return 0.0;
    }
    let ramp = ramp.min(duration / 2.0);
    if ramp <= 0.0 {
        return t / duration;
    }
    // Unit-distance profile with cruise speed v = 1 / (duration - ramp).
    let v = 1.0 / (duration - ramp);
    let a = v / ramp;
    if t < ramp {
        0.5 * a * t * t
    } else if t <= duration - ramp {
        0.5 * a * ramp * ramp + v * (t - ramp)
    } else {
        let left = duration - t;
        1.0 - 0.5 * a * left * left
    }
}

/// A time-parameterised tool trajectory that starts and ends at rest.
pub trait Motion {
    /// Total duration, s.
    fn duration_secs(&self) -> f64;
    /// The pose at `t_secs` after the start (clamped to the ends).
    fn pose_at(&self, t_secs: f64) -> Isometry3<f64>;
}

/// A straight-line Cartesian move of a tool pose: position along the segment and orientation
/// along the geodesic, both on one synchronised trapezoidal profile, at rest at both ends.
#[derive(Clone, Debug)]
pub struct CartesianMove {
    start: Isometry3<f64>,
    end: Isometry3<f64>,
    duration_secs: f64,
    ramp_secs: f64,
}

impl CartesianMove {
    /// Plans the move from `start` to `end` within `limits`.
    pub fn new(
        start: Isometry3<f64>,
        end: Isometry3<f64>,
        limits: &MoveLimits,
    ) -> Result<Self, RobotError> {
        limits.check()?;
        for (what, pose) in [("move start", &start), ("move end", &end)] {
            let finite = pose.translation.vector.iter().all(|v| v.is_finite())
                && pose.rotation.coords.iter().all(|v| v.is_finite());
            if !finite {
                return Err(RobotError::NonFiniteInput { what: what.into() });
            }
        }
        let distance = (end.translation.vector - start.translation.vector).norm();
        let angle = start.rotation.angle_to(&end.rotation);
        let linear = trapezoid_duration(distance, limits.max_speed_m_s, limits.max_accel_m_s2);
        let angular = trapezoid_duration(
            angle,
            limits.max_angular_speed_rad_s,
            limits.max_angular_accel_rad_s2,
        );
        // The slower of the two sets the duration; its ramp shapes the shared profile.
        let (duration_secs, ramp_secs) = if linear >= angular {
            (linear, limits.max_speed_m_s / limits.max_accel_m_s2)
        } else {
            (
                angular,
                limits.max_angular_speed_rad_s / limits.max_angular_accel_rad_s2,
            )
        };
        Ok(Self {
            start,
            end,
            duration_secs,
            ramp_secs,
        })
    }

    /// A move of `distance_m` along the tool's own x axis (the Fetch gripper's approach
    /// direction); negative distances retreat.
    pub fn along_tool_x(
        start: Isometry3<f64>,
        distance_m: f64,
        limits: &MoveLimits,
    ) -> Result<Self, RobotError> {
        let end = start * Translation3::from(Vector3::x() * distance_m);
        Self::new(start, end, limits)
    }

    /// The end pose.
    pub fn end(&self) -> &Isometry3<f64> {
        &self.end
    }
}

impl Motion for CartesianMove {
    /// Total duration, s.
    fn duration_secs(&self) -> f64 {
        self.duration_secs
    }

    /// The pose at `t_secs` after the start (clamped to the ends).
    fn pose_at(&self, t_secs: f64) -> Isometry3<f64> {
        let s = trapezoid_fraction(t_secs, self.duration_secs, self.ramp_secs);
        let translation = self
            .start
            .translation
            .vector
            .lerp(&self.end.translation.vector, s);
        let rotation = self
            .start
            .rotation
            .try_slerp(&self.end.rotation, s, 1e-12)
            .unwrap_or(self.end.rotation);
        Isometry3::from_parts(Translation3::from(translation), rotation)
    }
}

/// Gripper command: a finger opening and the force the fingers may squeeze with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperCommand {
    /// Opening of each finger from the centre, m (0 closed, 0.05 fully open on the Fetch).
    pub finger_position_m: f64,
    /// Largest force per finger, N.
    pub max_force_n: f64,
}

impl GripperCommand {
    /// Fully open at the finger's effort limit.
    pub fn open(max_opening_m: f64, max_force_n: f64) -> Self {
        Self {
            finger_position_m: max_opening_m,
            max_force_n,
        }
    }

    /// Closing on whatever is between the fingers, squeezing with at most `force_n`.
    pub fn close(force_n: f64) -> Result<Self, RobotError> {
        Ok(Self {
            finger_position_m: 0.0,
            max_force_n: check_non_negative("gripper force", force_n)?,
        })
    }
}

/// Keeps a pose: a zero-length move that lasts `duration_secs`.
pub fn hold(pose: Isometry3<f64>, duration_secs: f64) -> Result<CartesianMove, RobotError> {
    let duration_secs = check_non_negative("hold duration", duration_secs)?;
    Ok(CartesianMove {
        start: pose,
        end: pose,
        duration_secs,
        ramp_secs: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn trapezoid_respects_speed_and_acceleration() -> Result<(), RobotError> {
        let limits = MoveLimits::default();
        let start = Isometry3::identity();
        let end = Isometry3::from_parts(
            Translation3::new(0.3, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        let m = CartesianMove::new(start, end, &limits)?;
        let dt = 1e-3;
        let (mut prev_v, mut max_v, mut max_a) = (0.0f64, 0.0f64, 0.0f64);
        let mut t = 0.0;
        while t < m.duration_secs() {
            let v = (m.pose_at(t + dt).translation.vector - m.pose_at(t).translation.vector).norm()
                / dt;
            max_v = max_v.max(v);
            max_a = max_a.max((v - prev_v).abs() / dt);
            prev_v = v;
            t += dt;
        }
        assert!(max_v <= limits.max_speed_m_s * 1.001, "{max_v}");
        assert!(max_a <= limits.max_accel_m_s2 * 1.05, "{max_a}");
        assert!(
            (m.pose_at(m.duration_secs()).translation.vector - end.translation.vector).norm()
                < 1e-12
        );
        assert!(
            m.pose_at(m.duration_secs())
                .rotation
                .angle_to(&end.rotation)
                < 1e-9
        );
        // 0.3 m at 0.15 m/s with 0.3 s ramps: 2.3 s.
        assert!(
            (m.duration_secs() - 2.3).abs() < 1e-9,
            "{}",
            m.duration_secs()
        );
        Ok(())
    }
}
