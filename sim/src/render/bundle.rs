//! Rays that share an origin, intersected by binning instead of the BVH.
//!
//! Every camera ray starts at the eye and every shadow ray ends at the point light. For a
//! bundle with a fixed origin the Möller–Trumbore test splits into per-triangle constants and
//! three dot products per ray, and a triangle can only be hit by rays whose directions fall
//! inside its central projection. So each triangle is projected once, and tested only
//! against the rays binned under its projected bounds: pixels of the image for camera rays,
//! cells of a cube map around the light for shadow rays. The intersections are the same
//! exact ray–triangle tests as the BVH's; only the search for candidates differs.

use nalgebra::{Isometry3, Point3};
use rapier3d::math::Vector as Vec3;
use rayon::prelude::*;
use wide::f32x4;

use super::camera::CameraSpec;

mod light;

pub(in crate::render) use light::{LightScratch, light_visibility};

/// A triangle prepared for rays `o + t·d` from one fixed origin `o`: with `det = d·a`, the
/// hit has barycentrics `u = d·b / det`, `v = d·c / det` and parameter `t = k / det`
/// (Möller–Trumbore with the origin's terms taken out of the loop).
#[derive(Clone, Copy, Debug)]
pub(super) struct FixedOriginTriangle {
    a: Vec3,
    b: Vec3,
    c: Vec3,
    k: f32,
}

impl FixedOriginTriangle {
    pub(super) fn new(tri: &[Vec3; 3], origin: Vec3) -> Self {
        let (e1, e2) = (tri[1] - tri[0], tri[2] - tri[0]);
        let s = origin - tri[0];
        let c = s.cross(e1);
        Self {
            a: e2.cross(e1),
            b: e2.cross(s),
            c,
            k: e2.dot(c),
        }
    }
}

/// Four lanes from `values` at `start`, padded with zeros past its end.
#[inline(always)]
fn lanes(values: &[f32], start: usize) -> f32x4 {
    let mut out = [0.0; 4];
    match values.get(start..start + 4) {
        Some(four) => out.copy_from_slice(four),
        None => {
            let rest = values.get(start..).unwrap_or_default();
            out[..rest.len()].copy_from_slice(rest);
        }
    }
    f32x4::new(out)
}

/// Closest surfaces along the camera ray of every pixel, row-major.
#[derive(Default)]
pub(super) struct CameraHits {
    /// Optical-axis depth of the closest surface, m (`∞` where nothing is hit). The pixel's
    /// ray is `(x, y, 1)` in the camera frame, so its parameter is this depth.
    pub depth: Vec<f32>,
    /// Triangle of the closest surface (`u32::MAX` where nothing is hit).
    pub triangle: Vec<u32>,
    /// Depth of the closest opaque surface, m (`∞` where none): what a sensor ray that
    /// passes through glass returns.
    pub opaque_depth: Vec<f32>,
    /// The `x` of each column's ray `(x, y, 1)`.
    pub ray_x: Vec<f32>,
    /// The `y` of each row's ray.
    pub ray_y: Vec<f32>,
}

/// Nearest depth a camera ray sees, m.
const CAMERA_NEAR_M: f32 = 1e-4;
/// Rows of the image one parallel task rasterises.
const BAND_ROWS: usize = 16;

/// Pixel bounds `[u0, v0, u1, v1]` (inclusive) of a camera-frame triangle's part in front
/// of the camera, one pixel wider on each side than its projection; `None` off screen.
fn pixel_bounds(tri: &[Vec3; 3], camera: &CameraSpec) -> Option<[usize; 4]> {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    let mut visit = |p: Vec3| {
        let z = p.z as f64;
        let uv = [
            camera.fx * p.x as f64 / z + camera.cx,
            camera.fy * p.y as f64 / z + camera.cy,
        ];
        for k in 0..2 {
            lo[k] = lo[k].min(uv[k]);
            hi[k] = hi[k].max(uv[k]);
        }
    };
    // The triangle clipped to the near plane: its vertices in front and its edges' crossings.
    for k in 0..3 {
        let (p, q) = (tri[k], tri[(k + 1) % 3]);
        if p.z >= CAMERA_NEAR_M {
            visit(p);
        }
        if (p.z >= CAMERA_NEAR_M) != (q.z >= CAMERA_NEAR_M) {
            visit(p + (q - p) * ((CAMERA_NEAR_M - p.z) / (q.z - p.z)));
        }
    }
    let size = [camera.width_px as f64, camera.height_px as f64];
    let mut bounds = [0usize; 4];
    for k in 0..2 {
        // Pixel `i` has its centre at `i + 0.5`.
        let first = (lo[k] - 0.5).ceil() - 1.0;
        let last = (hi[k] - 0.5).floor() + 1.0;
        if lo[k] > hi[k] || last < 0.0 || first > size[k] - 1.0 {
            return None;
        }
        bounds[k] = first.max(0.0) as usize;
        bounds[k + 2] = last.min(size[k] - 1.0) as usize;
    }
    Some(bounds)
}

/// Buffers of [`camera_hits`], kept between frames.
#[derive(Default)]
pub(super) struct CameraScratch {
    prepared: Vec<Option<(FixedOriginTriangle, [usize; 4])>>,
    bands: Vec<Vec<u32>>,
}

/// Casts every pixel's camera ray against `triangles` (world frame) into `hits`: each
/// triangle is tested against the pixels under its projection, in bands of rows in parallel.
pub(super) fn camera_hits(
    triangles: &[[Vec3; 3]],
    opaque: impl Fn(u32) -> bool + Sync,
    camera: &CameraSpec,
    world_from_camera: &Isometry3<f64>,
    scratch: &mut CameraScratch,
    hits: &mut CameraHits,
) {
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let camera_from_world = world_from_camera.inverse();
    let CameraScratch { prepared, bands } = scratch;
    prepared.clear();
    prepared.par_extend(triangles.par_iter().map(|tri| {
        let local = tri.map(|p| {
            let q = camera_from_world * Point3::new(p.x as f64, p.y as f64, p.z as f64);
            Vec3::new(q.x as f32, q.y as f32, q.z as f32)
        });
        let bounds = pixel_bounds(&local, camera)?;
        Some((FixedOriginTriangle::new(&local, Vec3::ZERO), bounds))
    }));
    bands.resize_with(h.div_ceil(BAND_ROWS), Vec::new);
    for band in bands.iter_mut() {
        band.clear();
    }
    for (i, p) in prepared.iter().enumerate() {
        if let Some((_, [_, v0, _, v1])) = p {
            for band in &mut bands[v0 / BAND_ROWS..=v1 / BAND_ROWS] {
                band.push(i as u32);
            }
        }
    }
    // Pixel `i` has its centre at `i + 0.5`.
    hits.ray_x.clear();
    let ray = |u: usize, v: usize| camera.unproject([u as f64 + 0.5, v as f64 + 0.5], 1.0);
    hits.ray_x.extend((0..w).map(|u| ray(u, 0).x as f32));
    hits.ray_y.clear();
    hits.ray_y.extend((0..h).map(|v| ray(0, v).y as f32));
    // Each band clears its own part.
    super::fit(&mut hits.depth, w * h, f32::INFINITY);
    super::fit(&mut hits.opaque_depth, w * h, f32::INFINITY);
    super::fit(&mut hits.triangle, w * h, u32::MAX);
    let (prepared, xs, ys) = (&*prepared, &*hits.ray_x, &*hits.ray_y);
    hits.depth
        .par_chunks_mut(w * BAND_ROWS)
        .zip(hits.triangle.par_chunks_mut(w * BAND_ROWS))
        .zip(hits.opaque_depth.par_chunks_mut(w * BAND_ROWS))
        .zip(&*bands)
        .enumerate()
        .for_each(|(band, (((depth, triangle), opaque_depth), list))| {
            raster_band(
                band * BAND_ROWS,
                BandOut {
                    depth,
                    triangle,
                    opaque_depth,
                },
                list,
                prepared,
                &opaque,
                xs,
                ys,
            )
        });
}

/// One band of rows of [`CameraHits`].
struct BandOut<'a> {
    depth: &'a mut [f32],
    triangle: &'a mut [u32],
    opaque_depth: &'a mut [f32],
}

/// Tests the triangles `list` against the pixels of the band starting at `first_row`.
/// `xs` and `ys` are the columns' and rows' ray coordinates.
#[allow(
    clippy::too_many_arguments,
    reason = "the band, its triangles and the rays"
)]
fn raster_band(
    first_row: usize,
    out: BandOut,
    list: &[u32],
    prepared: &[Option<(FixedOriginTriangle, [usize; 4])>],
    opaque: &(impl Fn(u32) -> bool + Sync),
    xs: &[f32],
    ys: &[f32],
) {
    let BandOut {
        depth,
        triangle,
        opaque_depth,
    } = out;
    depth.fill(f32::INFINITY);
    opaque_depth.fill(f32::INFINITY);
    triangle.fill(u32::MAX);
    let w = xs.len();
    let last_row = first_row + depth.len() / w - 1;
    let near = f32x4::splat(CAMERA_NEAR_M);
    for &i in list {
        let Some((tri, [u0, v0, u1, v1])) = &prepared[i as usize] else {
            continue;
        };
        let is_opaque = opaque(i);
        let (a, b, c) = (tri.a, tri.b, tri.c);
        let [ax, bx, cx] = [a.x, b.x, c.x].map(f32x4::splat);
        let k_tri = f32x4::splat(tri.k);
        let rows = (*v0).max(first_row)..=(*v1).min(last_row);
        for (v, &y) in rows.clone().zip(&ys[rows]) {
            // The ray `(x, y, 1)`: along a row only x varies.
            let [a_row, b_row, c_row] =
                [a.y * y + a.z, b.y * y + b.z, c.y * y + c.z].map(f32x4::splat);
            let row = (v - first_row) * w;
            let mut u = *u0;
            while u <= *u1 {
                let x = lanes(xs, u);
                let det = ax * x + a_row;
                let bu = bx * x + b_row;
                let cv = cx * x + c_row;
                // Barycentrics `bu / det`, `cv / det` inside the triangle, tested by sign.
                let zero = f32x4::ZERO;
                let inside = (bu * det).simd_ge(zero)
                    & (cv * det).simd_ge(zero)
                    & ((bu + cv) * det).simd_le(det * det)
                    & det.abs().simd_ge(f32x4::splat(1e-12));
                // Lanes past the bounds (or the row) are not this triangle's.
                let mut mask = inside.to_bitmask() & ((1u32 << (*u1 + 1 - u).min(4)) - 1);
                if mask != 0 {
                    let k = row + u;
                    let t_max = if is_opaque {
                        lanes(&opaque_depth[k..row + w], 0)
                    } else {
                        lanes(&depth[k..row + w], 0)
                    };
                    let z = k_tri / det;
                    mask &= (z.simd_gt(near) & z.simd_lt(t_max)).to_bitmask();
                    let z = z.to_array();
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        if is_opaque {
                            opaque_depth[k + lane] = z[lane];
                        }
                        if z[lane] < depth[k + lane] {
                            depth[k + lane] = z[lane];
                            triangle[k + lane] = i;
                        }
                    }
                }
                u += 4;
            }
        }
    }
}

#[cfg(test)]
mod tests;
