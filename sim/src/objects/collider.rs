//! Convex decomposition of a revolved container, good enough to hold liquid.
//!
//! A dynamic triangle mesh has no inside, so cups are compounds of convex pieces instead:
//! - the wall, cut into angular sectors and height bands, each piece a thin oriented box
//!   along the wall's mid-surface, as thick as the wall and as wide as the sector's outer chord;
//! - the solid below the inside floor (bottom, stem, foot), as disc slices, each a fan of
//!   radial boxes as wide as the profile at the slice's wider end.
//!
//! Only boxes: with parry 0.31, 4–5 mm spheres resting on small convex polyhedra (hulls of
//! the wall's corner points) sink 2–7 mm into them and leak through a 3 mm wall, and a bowl
//! standing on stacked cylinder slices slowly rocks over; box contacts do neither.

use std::f64::consts::TAU;

use super::profile::Profile;

/// How finely the container is cut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecompositionParams {
    /// Angular sectors around the axis (default 24).
    pub sectors: usize,
    /// Maximum height of one wall band, m (default 0.025).
    pub max_band_height_m: f64,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        Self {
            sectors: 24,
            max_band_height_m: 0.025,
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
    let (floor, top) = (profile.floor_z(), profile.height());
    // Band edges: every profile height inside the wall range (so that curved walls follow
    // their profile), subdivided to at most `max_band_height_m`.
    let mut levels: Vec<f64> = profile
        .inner
        .iter()
        .map(|p| p[1])
        .filter(|&z| z > floor && z < top)
        .collect();
    levels.push(floor);
    levels.push(top);
    levels.sort_by(f64::total_cmp);
    levels.dedup_by(|a, b| (*a - *b).abs() < 1e-4);
    let mut edges = vec![levels[0]];
    for w in levels.windows(2) {
        let n = ((w[1] - w[0]) / params.max_band_height_m).ceil().max(1.0) as usize;
        edges.extend((1..=n).map(|k| w[0] + (w[1] - w[0]) * k as f64 / n as f64));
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
    // Slices between profile points, cut finer where the radius changes (a wine glass's
    // curved bowl bottom), each as wide as its wider end so that no gap opens up to the wall.
    const MAX_RADIUS_STEP_M: f64 = 0.002;
    for w in below.windows(2) {
        let ([r0, z0], [r1, z1]) = (w[0], w[1]);
        if z1 - z0 < 1e-6 {
            continue;
        }
        let n = ((r1 - r0).abs() / MAX_RADIUS_STEP_M).ceil().clamp(1.0, 8.0) as usize;
        for k in 0..n {
            let za = z0 + (z1 - z0) * k as f64 / n as f64;
            let zb = z0 + (z1 - z0) * (k + 1) as f64 / n as f64;
            // Sample just inside the slice so that a step in the profile (a foot's edge)
            // belongs to the slice it bounds.
            let eps = 1e-7;
            let radius = profile
                .outer_radius_at(za + eps)
                .max(profile.outer_radius_at(zb - eps));
            push_disc(&mut pieces, radius, za + z_offset, zb + z_offset, sectors);
        }
    }
    pieces
}

/// A solid disc from `z0` to `z1` as a fan of radial boxes: each reaches from the axis to
/// `radius` and is as wide as its sector's chord there, so the fan covers the disc.
fn push_disc(pieces: &mut Vec<BoxPiece>, radius: f64, z0: f64, z1: f64, sectors: usize) {
    // Thin stems need few boxes; wide feet get the full sector count.
    let n = sectors.min(((radius / 0.002).ceil() as usize).max(4));
    let half_width = radius * (std::f64::consts::PI / n as f64).tan();
    for k in 0..n {
        let a = TAU * k as f64 / n as f64;
        let radial = [a.cos(), a.sin(), 0.0];
        pieces.push(BoxPiece {
            centre: [
                0.5 * radius * radial[0],
                0.5 * radius * radial[1],
                0.5 * (z0 + z1),
            ],
            axes: [radial, [-a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]],
            half_extents: [0.5 * radius, half_width, 0.5 * (z1 - z0)],
        });
    }
}
