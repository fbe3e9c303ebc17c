//! The depth and surface-normal metrics of the paper's Table 4, accumulated pixel by pixel.
//!
//! Depth, over pixels with a valid ground truth (`D* > 0`): RMSE and MAE in metres, REL the
//! mean of `|D̂ - D*| / D*`, and `δ_n` the percentage of pixels with
//! `max(D̂ / D*, D* / D̂) < n` for n = 1.05, 1.10, 1.25. A missing prediction (`D̂ = 0`, as
//! a sensor's "no return") counts as an error of `D*` and is never within a threshold.
//!
//! Normals, over pixels with a ground-truth normal: RMSE and MAE of the unit vectors'
//! components (`n̂ - n*`, three values per pixel), the mean angle between them in degrees, and
//! the percentage of pixels within 11.25°, 22.5° and 30°. A zero or non-finite prediction
//! counts as 180° off with component errors against the zero vector.
//!
//! Percentages are 0–100 like the paper. An accumulator that saw no pixel finishes as `None`,
//! never as NaN.

/// Depth metrics over a set of pixels.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthMetrics {
    /// Root mean squared error, m.
    pub rmse: f64,
    /// Mean absolute relative error.
    pub rel: f64,
    /// Mean absolute error, m.
    pub mae: f64,
    /// % of pixels within a ratio of 1.05.
    #[serde(rename = "delta_1.05")]
    pub delta_105: f64,
    /// % within 1.10.
    #[serde(rename = "delta_1.10")]
    pub delta_110: f64,
    /// % within 1.25.
    #[serde(rename = "delta_1.25")]
    pub delta_125: f64,
    /// Pixels evaluated.
    pub pixels: u64,
}

/// Sums for [`DepthMetrics`].
#[derive(Clone, Copy, Debug, Default)]
pub struct DepthAccumulator {
    squared: f64,
    relative: f64,
    absolute: f64,
    within: [u64; 3],
    pixels: u64,
}

const DELTAS: [f64; 3] = [1.05, 1.10, 1.25];

impl DepthAccumulator {
    /// Adds one pixel: prediction and truth in metres. Pixels without a valid truth are
    /// skipped.
    pub fn add(&mut self, predicted: f32, truth: f32) {
        let (p, t) = (predicted as f64, truth as f64);
        if !(t.is_finite() && t > 0.0) {
            return;
        }
        let p = if p.is_finite() && p > 0.0 { p } else { 0.0 };
        let error = (p - t).abs();
        self.squared += error * error;
        self.absolute += error;
        self.relative += error / t;
        if p > 0.0 {
            let ratio = (p / t).max(t / p);
            for (count, delta) in self.within.iter_mut().zip(DELTAS) {
                *count += u64::from(ratio < delta);
            }
        }
        self.pixels += 1;
    }

    /// Adds the pixels of another accumulator.
    pub fn merge(&mut self, other: &Self) {
        self.squared += other.squared;
        self.relative += other.relative;
        self.absolute += other.absolute;
        for (a, b) in self.within.iter_mut().zip(other.within) {
            *a += b;
        }
        self.pixels += other.pixels;
    }

    /// The metrics, or `None` without pixels.
    pub fn finish(&self) -> Option<DepthMetrics> {
        (self.pixels > 0).then(|| {
            let n = self.pixels as f64;
            let percent = |k: usize| 100.0 * self.within[k] as f64 / n;
            DepthMetrics {
                rmse: (self.squared / n).sqrt(),
                rel: self.relative / n,
                mae: self.absolute / n,
                delta_105: percent(0),
                delta_110: percent(1),
                delta_125: percent(2),
                pixels: self.pixels,
            }
        })
    }
}

/// Surface-normal metrics over a set of pixels.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormalMetrics {
    /// Root mean squared error of the vector components.
    pub rmse: f64,
    /// Mean absolute error of the vector components.
    pub mae: f64,
    /// Mean angle between prediction and truth, degrees.
    pub mean_deg: f64,
    /// % of pixels within 11.25°.
    #[serde(rename = "within_11.25")]
    pub within_1125: f64,
    /// % within 22.5°.
    #[serde(rename = "within_22.5")]
    pub within_225: f64,
    /// % within 30°.
    pub within_30: f64,
    /// Pixels evaluated.
    pub pixels: u64,
}

/// Sums for [`NormalMetrics`].
#[derive(Clone, Copy, Debug, Default)]
pub struct NormalAccumulator {
    squared: f64,
    absolute: f64,
    angle_deg: f64,
    within: [u64; 3],
    pixels: u64,
}

const ANGLES_DEG: [f64; 3] = [11.25, 22.5, 30.0];

fn unit(v: [f32; 3]) -> Option<[f64; 3]> {
    let v = v.map(f64::from);
    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (norm.is_finite() && norm > 1e-12).then(|| v.map(|c| c / norm))
}

impl NormalAccumulator {
    /// Adds one pixel; the prediction is normalised first. Pixels whose truth is zero or not
    /// finite are skipped.
    pub fn add(&mut self, predicted: [f32; 3], truth: [f32; 3]) {
        let Some(t) = unit(truth) else {
            return;
        };
        let (p, angle) = match unit(predicted) {
            Some(p) => {
                let cos = (p[0] * t[0] + p[1] * t[1] + p[2] * t[2]).clamp(-1.0, 1.0);
                (p, cos.acos().to_degrees())
            }
            None => ([0.0; 3], 180.0),
        };
        for c in 0..3 {
            let e = p[c] - t[c];
            self.squared += e * e;
            self.absolute += e.abs();
        }
        self.angle_deg += angle;
        for (count, limit) in self.within.iter_mut().zip(ANGLES_DEG) {
            *count += u64::from(angle < limit);
        }
        self.pixels += 1;
    }

    /// Adds the pixels of another accumulator.
    pub fn merge(&mut self, other: &Self) {
        self.squared += other.squared;
        self.absolute += other.absolute;
        self.angle_deg += other.angle_deg;
        for (a, b) in self.within.iter_mut().zip(other.within) {
            *a += b;
        }
        self.pixels += other.pixels;
    }

    /// The metrics, or `None` without pixels.
    pub fn finish(&self) -> Option<NormalMetrics> {
        (self.pixels > 0).then(|| {
            let n = self.pixels as f64;
            let percent = |k: usize| 100.0 * self.within[k] as f64 / n;
            NormalMetrics {
                rmse: (self.squared / (3.0 * n)).sqrt(),
                mae: self.absolute / (3.0 * n),
                mean_deg: self.angle_deg / n,
                within_1125: percent(0),
                within_225: percent(1),
                within_30: percent(2),
                pixels: self.pixels,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_metrics_match_hand_computed_values() -> Result<(), String> {
        let mut acc = DepthAccumulator::default();
        // Errors: +0.02 (ratio 1.02), -0.10 (ratio 1.111), missing (error 1.0), and a pixel
        // without truth, which is skipped.
        acc.add(1.02, 1.0);
        acc.add(0.9, 1.0);
        acc.add(0.0, 1.0);
        acc.add(0.5, 0.0);
        let m = acc.finish().ok_or("no pixels")?;
        assert_eq!(m.pixels, 3);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
        assert!(
            close(m.rmse, ((0.02f64.powi(2) + 0.01 + 1.0) / 3.0).sqrt()),
            "{m:?}"
        );
        assert!(close(m.mae, (0.02 + 0.1 + 1.0) / 3.0), "{m:?}");
        assert!(close(m.rel, (0.02 + 0.1 + 1.0) / 3.0), "{m:?}");
        assert!(close(m.delta_105, 100.0 / 3.0), "{m:?}");
        assert!(close(m.delta_110, 100.0 / 3.0), "{m:?}");
        assert!(close(m.delta_125, 200.0 / 3.0), "{m:?}");
        Ok(())
    }

    #[test]
    fn normal_metrics_match_hand_computed_values() -> Result<(), String> {
        let mut acc = NormalAccumulator::default();
        // Exact; 20° off (not normalised: scaled by 3); 90° off; a zero prediction (180°);
        // a pixel without truth, which is skipped.
        let a = 20f32.to_radians();
        acc.add([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]);
        acc.add([0.0, 3.0 * a.sin(), 3.0 * a.cos()], [0.0, 0.0, 1.0]);
        acc.add([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        acc.add([0.0; 3], [0.0, 0.0, 1.0]);
        acc.add([0.0, 0.0, 1.0], [0.0; 3]);
        let m = acc.finish().ok_or("no pixels")?;
        assert_eq!(m.pixels, 4);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-4;
        assert!(
            close(m.mean_deg, (0.0 + 20.0 + 90.0 + 180.0) / 4.0),
            "{m:?}"
        );
        assert!(
            close(m.within_1125, 25.0) && close(m.within_225, 50.0),
            "{m:?}"
        );
        assert!(close(m.within_30, 50.0), "{m:?}");
        // Component errors: (0, sin a, cos a - 1), (1, 0, -1), (0, 0, -1).
        let (s, c) = (20f64.to_radians().sin(), 20f64.to_radians().cos());
        let squared = s * s + (c - 1.0).powi(2) + 2.0 + 1.0;
        let absolute = s + (1.0 - c) + 2.0 + 1.0;
        assert!(close(m.rmse, (squared / 12.0).sqrt()), "{m:?}");
        assert!(close(m.mae, absolute / 12.0), "{m:?}");
        Ok(())
    }

    #[test]
    fn no_pixels_give_no_metrics_and_nan_inputs_stay_finite() {
        assert!(DepthAccumulator::default().finish().is_none());
        assert!(NormalAccumulator::default().finish().is_none());
        let mut depth = DepthAccumulator::default();
        depth.add(f32::NAN, 1.0);
        depth.add(1.0, f32::NAN);
        let m = depth.finish();
        assert!(m.is_some_and(|m| m.pixels == 1 && m.rmse == 1.0 && m.delta_125 == 0.0));
        let mut normals = NormalAccumulator::default();
        normals.add([f32::NAN, 0.0, 1.0], [0.0, 0.0, 1.0]);
        assert!(
            normals
                .finish()
                .is_some_and(|m| m.mean_deg == 180.0 && m.rmse.is_finite())
        );
    }

    #[test]
    fn merging_equals_accumulating_once() {
        let pairs = [(1.0, 1.1), (0.7, 0.69), (0.0, 0.8), (1.3, 1.0)];
        let mut all = DepthAccumulator::default();
        let (mut a, mut b) = (DepthAccumulator::default(), DepthAccumulator::default());
        for (k, &(p, t)) in pairs.iter().enumerate() {
            all.add(p, t);
            if k < 2 { a.add(p, t) } else { b.add(p, t) }
        }
        a.merge(&b);
        assert_eq!(a.finish(), all.finish());
    }
}
