//! Where objects stand on the table: one sampler of upright, non-overlapping poses at random
//! yaw, used by the world's random placements and by the benchmark's layouts.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use crate::objects::ObjectModel;

/// A rectangle of the table, `[x_min, x_max, y_min, y_max]`, m, in the world frame.
pub type Region = [f64; 4];

/// A disc of the table that an object keeps clear of: `(centre, radius)`, m.
pub type KeepClear = ([f64; 2], f64);

/// Objects placed so far on a table, and the rules for the next.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Height of the table top, m; objects stand 1 mm above it.
    pub table_z: f64,
    /// Free space between two objects' bounding circles, m.
    pub gap_m: f64,
    /// Rejection-sampling draws per object; after them the last draw is used even if it
    /// overlaps.
    pub tries: usize,
    placed: Vec<([f64; 2], f64)>,
}

impl Layout {
    /// An empty table at `table_z`, objects `gap_m` apart, `tries` draws each.
    pub fn new(table_z: f64, gap_m: f64, tries: usize) -> Self {
        Self {
            table_z,
            gap_m,
            tries: tries.max(1),
            placed: Vec::new(),
        }
    }

    /// An upright pose of `model` in `region` at random yaw, drawn from `rng`, clear of the
    /// objects placed so far and of `keep_clear`.
    pub fn place(
        &mut self,
        model: &ObjectModel,
        region: Region,
        keep_clear: Option<KeepClear>,
        rng: &mut impl Rng,
    ) -> Isometry3<f64> {
        let [x0, x1, y0, y1] = region;
        let radius = model.size()[0].max(model.size()[1]) / 2.0;
        let mut xy = [x0, y0];
        for _ in 0..self.tries {
            xy = [rng.random_range(x0..=x1), rng.random_range(y0..=y1)];
            let apart = |p: [f64; 2]| ((p[0] - xy[0]).powi(2) + (p[1] - xy[1]).powi(2)).sqrt();
            let clear_of_others = self
                .placed
                .iter()
                .all(|(p, r)| apart(*p) > r + radius + self.gap_m);
            let clear_of_disc = keep_clear.is_none_or(|(centre, r)| apart(centre) > r + radius);
            if clear_of_others && clear_of_disc {
                break;
            }
        }
        self.placed.push((xy, radius));
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        Isometry3::from_parts(
            Translation3::new(xy[0], xy[1], self.table_z + model.size()[2] / 2.0 + 0.001),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    }
}
