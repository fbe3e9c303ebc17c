//! Convex decomposition of a revolved container, good enough to hold liquid.
//!
//! A dynamic triangle mesh has no inside, so cups are compounds of convex pieces instead:
//! - the wall, cut into angular sectors and height bands, each piece a thin oriented box
//!   along the wall's mid-surface, as thick as the wall and as wide as the sector's outer chord;
//!   a band spans as many profile points as it can while its straight wall stays within
//!   half a millimetre of the curved one (`DecompositionParams::band_tolerance_m`);
//! - the solid below the inside floor (bottom, stem, foot), as disc slices, each tiled by
//!   parallel boxes and as wide as the profile within the slice.
//!
//! Boxes rather than convex hulls of the wall's corner points: ball–box and box–box contacts
//! are exact in parry, while its point queries on such small hulls answered "inside" for
//! points up to 6 mm outside them (parry 0.31). The world must run with Rapier's contact
//! clustering off (see `SimWorld::new`): with it, the hundreds of per-piece manifolds are
//! merged into four points that miss the supporting ones.

use std::f64::consts::TAU;

use super::profile::Profile;

/// How finely the container is cut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecompositionParams {
    /// Angular sectors around the axis (default 24).
    pub sectors: usize,
    /// Maximum height of one wall band, m (default 0.025).
    pub max_band_height_m: f64,
    /// How far a band's straight wall may stray from the curved profile it spans, m
    /// (default 0.0005): a band ends at a profile height only where spanning on would bend
    /// the wall more than this.
    pub band_tolerance_m: f64,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        Self {
            sectors: 24,
            max_band_height_m: 0.025,
            band_tolerance_m: 0.0005,
        }
    }
}

/// One piece of a container's collider: an oriented box.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxPiece {
    /// Centre, m.
    pub centre: [f64; 3],
    /// The box's local x, y and z axes in the object frame (orthonormal, right-handed).
    pub axes: [[f64; 3]; 3],
    /// Half extents along those axes, m.
    pub half_extents: [f64; 3],
}

/// The convex pieces that make up the object, in the profile's frame shifted by `z_offset` m.
pub fn convex_pieces(
    profile: &Profile,
    params: &DecompositionParams,
    z_offset: f64,
) -> Vec<BoxPiece> {
    let sectors = params.sectors.max(3);
    let mut pieces = Vec::new();

    // Wall: from the inside floor up to the rim.
    let floor = profile.floor_z();
    // Band edges: the profile heights inside the wall range where the wall bends more than
    // the tolerance (so that curved walls follow their profile), subdivided to at most
    // `max_band_height_m`.
    let levels = band_levels(profile, &wall_heights(profile), params.band_tolerance_m);
    let mut edges = vec![levels[0]];
    for w in levels.windows(2) {
        let n = ((w[1] - w[0]) / params.max_band_height_m).ceil().max(1.0) as usize;
        edges.extend((1..n).map(|k| w[0] + (w[1] - w[0]) * k as f64 / n as f64));
        // The level itself, not `w[0] + (w[1] - w[0]) · n / n`: rounded past the rim, the
        // profile has no inner radius there (0), and the top band became a cone closing the
        // mouth, a lid that kept the water in however far the cup was tipped.
        edges.push(w[1]);
    }
    for band in edges.windows(2) {
        let (z0, z1) = (band[0], band[1]);
        let (ro0, ro1) = (profile.outer_radius_at(z0), profile.outer_radius_at(z1));
        let (ri0, ri1) = (profile.inner_radius_at(z0), profile.inner_radius_at(z1));
        // The band's mid-surface segment in the (r, z) half-plane, its direction `d` and
        // outward normal `n`.
        let (m0, m1) = ([(ro0 + ri0) / 2.0, z0], [(ro1 + ri1) / 2.0, z1]);
        let length = ((m1[0] - m0[0]).powi(2) + (m1[1] - m0[1]).powi(2)).sqrt();
        if length < 1e-6 {
            continue;
        }
        let d = [(m1[0] - m0[0]) / length, (m1[1] - m0[1]) / length];
        let n = [d[1], -d[0]];
        // Thickness across the wall, at least the horizontal wall thickness where the wall is
        // shallow (the bottom of a bowl).
        let horizontal = 0.5 * ((ro0 - ri0) + (ro1 - ri1));
        let thickness = (horizontal * d[1].abs()).max(horizontal.min(0.003));
        let mid = [(m0[0] + m1[0]) / 2.0, (m0[1] + m1[1]) / 2.0];
        // Wide enough to close the outer circle between sectors.
        let width = 2.0 * ro0.max(ro1) * (std::f64::consts::PI / sectors as f64).tan();
        for s in 0..sectors {
            let a = TAU * (s as f64 + 0.5) / sectors as f64;
            let (radial, tangent) = ([a.cos(), a.sin(), 0.0], [-a.sin(), a.cos(), 0.0]);
            let along_r = |v: [f64; 2]| [v[0] * radial[0], v[0] * radial[1], v[1]];
            pieces.push(BoxPiece {
                centre: [mid[0] * radial[0], mid[0] * radial[1], mid[1] + z_offset],
                axes: [along_r(n), tangent, along_r(d)],
                // Overlap the next band by half a thickness so bends leave no gap.
                half_extents: [thickness / 2.0, width / 2.0, (length + thickness) / 2.0],
            });
        }
    }

    // Solid part under the floor: slices of the outer profile, solid to the axis.
    let below: Vec<[f64; 2]> = profile
        .outer
        .iter()
        .copied()
        .filter(|p| p[1] < floor - 1e-9)
        .chain(std::iter::once([profile.outer_radius_at(floor), floor]))
        .collect();
    // Slices between profile heights, merged until at least MIN_SLICE_M thick (no sliver
    // boxes thinner than the solver's allowed penetration), then cut finer where the radius
    // changes a lot (a wine glass's curved bowl bottom). Each slice is as wide as the widest
    // profile point within it, so no gap opens up to the wall.
    const MIN_SLICE_M: f64 = 0.002;
    const MAX_RADIUS_STEP_M: f64 = 0.002;
    let heights: Vec<f64> = below.iter().map(|p| p[1]).collect();
    let mut cuts = vec![heights[0]];
    for &z in &heights[1..] {
        let last = cuts[cuts.len() - 1];
        if z - last >= MIN_SLICE_M {
            cuts.push(z);
        }
    }
    // The top cut is the floor itself; a thin remainder joins the slice below it.
    let top = heights[heights.len() - 1];
    if cuts.len() > 1 && top - cuts[cuts.len() - 1] < MIN_SLICE_M {
        cuts.pop();
    }
    if top > cuts[cuts.len() - 1] {
        cuts.push(top);
    }
    let widest = |za: f64, zb: f64| {
        below
            .iter()
            .filter(|p| p[1] > za && p[1] < zb)
            .map(|p| p[0])
            .chain([
                profile.outer_radius_at(za + 1e-7),
                profile.outer_radius_at(zb - 1e-7),
            ])
            .fold(0.0, f64::max)
    };
    for w in cuts.windows(2) {
        let (z0, z1) = (w[0], w[1]);
        let change =
            (profile.outer_radius_at(z1 - 1e-7) - profile.outer_radius_at(z0 + 1e-7)).abs();
        let by_radius = (change / MAX_RADIUS_STEP_M).ceil();
        let by_height = ((z1 - z0) / MIN_SLICE_M).floor();
        let n = by_radius.min(by_height).clamp(1.0, 8.0) as usize;
        for k in 0..n {
            let za = z0 + (z1 - z0) * k as f64 / n as f64;
            let zb = z0 + (z1 - z0) * (k + 1) as f64 / n as f64;
            push_disc(&mut pieces, widest(za, zb), za + z_offset, zb + z_offset);
        }
    }
    pieces
}

/// Every profile height of the wall, inner and outer, from the inside floor to the rim,
/// ascending.
fn wall_heights(profile: &Profile) -> Vec<f64> {
    let (floor, top) = (profile.floor_z(), profile.height());
    let mut heights: Vec<f64> = profile
        .inner
        .iter()
        .chain(&profile.outer)
        .map(|p| p[1])
        .filter(|&z| z > floor && z < top)
        .chain([floor, top])
        .collect();
    heights.sort_by(f64::total_cmp);
    heights.dedup_by(|a, b| (*a - *b).abs() < 1e-4);
    heights
}

/// The heights among `heights` (ascending, the first the floor and the last the rim) at
/// which the wall's bands end: from each edge, the band reaches the highest height it can
/// while the inner and outer radii at every height it spans stay within `tolerance` m of
/// the straight line between its ends.
fn band_levels(profile: &Profile, heights: &[f64], tolerance: f64) -> Vec<f64> {
    let radii: Vec<[f64; 2]> = heights
        .iter()
        .map(|&z| [profile.inner_radius_at(z), profile.outer_radius_at(z)])
        .collect();
    let straight = |from: usize, to: usize| {
        (from + 1..to).all(|k| {
            let t = (heights[k] - heights[from]) / (heights[to] - heights[from]);
            (0..2).all(|side| {
                let line = radii[from][side] + (radii[to][side] - radii[from][side]) * t;
                (radii[k][side] - line).abs() <= tolerance
            })
        })
    };
    let mut levels = vec![heights[0]];
    let mut from = 0;
    while from + 1 < heights.len() {
        let mut to = from + 1;
        while to + 1 < heights.len() && straight(from, to + 1) {
            to += 1;
        }
        levels.push(heights[to]);
        from = to;
    }
    levels
}

/// A solid disc from `z0` to `z1` as parallel strips that tile it without overlapping: each
/// strip as long as the disc's chord at its edge nearer the centre, so the strips cover the
/// disc with few pieces.
fn push_disc(pieces: &mut Vec<BoxPiece>, radius: f64, z0: f64, z1: f64) {
    const STRIP_WIDTH_M: f64 = 0.008;
    let n = ((2.0 * radius / STRIP_WIDTH_M).ceil() as usize).clamp(1, 12);
    let width = 2.0 * radius / n as f64;
    for k in 0..n {
        let (y0, y1) = (-radius + width * k as f64, -radius + width * (k + 1) as f64);
        let nearest = if y0 <= 0.0 && y1 >= 0.0 {
            0.0
        } else {
            y0.abs().min(y1.abs())
        };
        let half_length = (radius * radius - nearest * nearest).max(0.0).sqrt();
        pieces.push(BoxPiece {
            centre: [0.0, 0.5 * (y0 + y1), 0.5 * (z0 + z1)],
            axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            half_extents: [half_length, 0.5 * width, 0.5 * (z1 - z0)],
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::{ObjectModel, all_instances};

    /// Between two band edges, the inner and outer radii at every profile height stay within
    /// the tolerance of the band's straight line, and the bands are fewer than the heights.
    #[test]
    fn bands_follow_the_profile_within_the_tolerance() {
        let tolerance = DecompositionParams::default().band_tolerance_m;
        let (mut bands, mut heights_seen) = (0, 0);
        for spec in all_instances() {
            let profile = ObjectModel::new(&spec).profile;
            let heights = wall_heights(&profile);
            let levels = band_levels(&profile, &heights, tolerance);
            assert_eq!(levels.first(), heights.first(), "{}", spec.name);
            assert_eq!(levels.last(), heights.last(), "{}", spec.name);
            for pair in levels.windows(2) {
                let (z0, z1) = (pair[0], pair[1]);
                for &z in heights.iter().filter(|&&z| z > z0 && z < z1) {
                    let t = (z - z0) / (z1 - z0);
                    for radius in [Profile::inner_radius_at, Profile::outer_radius_at] {
                        let line = radius(&profile, z0)
                            + (radius(&profile, z1) - radius(&profile, z0)) * t;
                        let off = (radius(&profile, z) - line).abs();
                        assert!(
                            off <= tolerance,
                            "{}: the band {z0:.4}–{z1:.4} m strays {off:.5} m at {z:.4} m",
                            spec.name
                        );
                    }
                }
            }
            bands += levels.len() - 1;
            heights_seen += heights.len() - 1;
        }
        assert!(
            bands * 2 < heights_seen,
            "{bands} bands for {heights_seen} profile intervals"
        );
    }
}
