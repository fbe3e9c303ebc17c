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
use super::reset;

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
    hits.ray_x
        .extend((0..w).map(|u| ((u as f64 + 0.5 - camera.cx) / camera.fx) as f32));
    hits.ray_y.clear();
    hits.ray_y
        .extend((0..h).map(|v| ((v as f64 + 0.5 - camera.cy) / camera.fy) as f32));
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

/// Cells per side of the busiest cube-map faces around the light.
const LIGHT_GRID: usize = 256;
/// Points per parallel task where points are processed in chunks.
const CHUNK: usize = 8192;
/// Shadow rays per cell the grids aim at.
const POINTS_PER_CELL: f64 = 16.0;
/// Distance from the light inside which triangles are ignored, m.
const LIGHT_NEAR_M: f32 = 1e-6;

/// The cube-map face a direction from the light falls on, and its coordinates there.
fn face_of(d: Vec3) -> (usize, f32, f32) {
    let a = d.abs();
    let axis = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let face = 2 * axis + usize::from(d[axis] < 0.0);
    let h = a[axis];
    if h == 0.0 {
        return (face, 0.0, 0.0);
    }
    (face, d[(axis + 1) % 3] / h, d[(axis + 2) % 3] / h)
}

/// One face's grid over the bounds of the shadow rays that fall on it.
#[derive(Clone, Copy, Debug)]
struct FaceGrid {
    /// Index of its first cell.
    base: usize,
    cells: [usize; 2],
    min: [f32; 2],
    max: [f32; 2],
    scale: [f32; 2],
}

impl FaceGrid {
    fn cell_of(&self, k: usize, x: f32) -> usize {
        // Through `i32`, whose conversion is one instruction; grids are far smaller.
        (((x - self.min[k]) * self.scale[k]).max(0.0) as i32 as usize).min(self.cells[k] - 1)
    }
}

/// Up to four triangles prepared for rays from the light, by lane.
#[derive(Clone, Copy, Debug)]
struct LightPacket {
    a: [[f32; 4]; 3],
    b: [[f32; 4]; 3],
    c: [[f32; 4]; 3],
    k: [f32; 4],
    /// Lanes holding a triangle, and those of them that are opaque.
    filled: u32,
    opaque: u32,
}

impl LightPacket {
    const EMPTY: Self = Self {
        a: [[0.0; 4]; 3],
        b: [[0.0; 4]; 3],
        c: [[0.0; 4]; 3],
        k: [0.0; 4],
        filled: 0,
        opaque: 0,
    };

    fn set(&mut self, lane: usize, tri: &FixedOriginTriangle, opaque: bool) {
        for axis in 0..3 {
            self.a[axis][lane] = tri.a[axis];
            self.b[axis][lane] = tri.b[axis];
            self.c[axis][lane] = tri.c[axis];
        }
        self.k[lane] = tri.k;
        self.filled |= 1 << lane;
        self.opaque |= u32::from(opaque) << lane;
    }

    /// Lanes whose triangle the ray `light + t·d` meets for `t` in `(0, t_max)`.
    #[inline(always)]
    fn hits(&self, d: [f32x4; 3], t_max: f32x4) -> u32 {
        let dot = |v: &[[f32; 4]; 3]| {
            d[0] * f32x4::new(v[0]) + d[1] * f32x4::new(v[1]) + d[2] * f32x4::new(v[2])
        };
        let det = dot(&self.a);
        let inverse = f32x4::ONE / det;
        let u = dot(&self.b) * inverse;
        let v = dot(&self.c) * inverse;
        let t = f32x4::new(self.k) * inverse;
        let zero = f32x4::ZERO;
        let hit = det.abs().simd_ge(f32x4::splat(1e-12))
            & u.simd_ge(zero)
            & v.simd_ge(zero)
            & (u + v).simd_le(f32x4::ONE)
            & t.simd_gt(zero)
            & t.simd_lt(t_max);
        hit.to_bitmask() & self.filled
    }
}

/// The cells `[a0, b0, a1, b1]` (inclusive) that triangle `tri` covers on each face's grid
/// around `light`, for the faces that have points; `None` where it covers none.
fn cell_rectangles(
    tri: &[Vec3; 3],
    light: Vec3,
    grids: &[FaceGrid; 6],
    face_has_points: [bool; 6],
) -> [Option<[usize; 4]>; 6] {
    let r = tri.map(|p| p - light);
    let mut out = [None; 6];
    for (face, g) in grids.iter().enumerate() {
        if !face_has_points[face] {
            continue;
        }
        let (axis, sign) = (face / 2, if face % 2 == 0 { 1.0 } else { -1.0 });
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
        let mut visit = |p: Vec3| {
            let h = sign * p[axis];
            let ab = [p[i] / h, p[j] / h];
            for k in 0..2 {
                lo[k] = lo[k].min(ab[k]);
                hi[k] = hi[k].max(ab[k]);
            }
        };
        // The triangle clipped to the face's side of the light.
        for k in 0..3 {
            let (p, q) = (r[k], r[(k + 1) % 3]);
            let (hp, hq) = (sign * p[axis], sign * q[axis]);
            if hp >= LIGHT_NEAR_M {
                visit(p);
            }
            if (hp >= LIGHT_NEAR_M) != (hq >= LIGHT_NEAR_M) {
                visit(p + (q - p) * ((LIGHT_NEAR_M - hp) / (hq - hp)));
            }
        }
        if lo[0] > hi[0] {
            continue;
        }
        // A margin for rounding between the vertices' and the rays' projections.
        let margin = |x: f32| 1e-5 * (1.0 + x.abs());
        let (lo, hi) = (
            [lo[0] - margin(lo[0]), lo[1] - margin(lo[1])],
            [hi[0] + margin(hi[0]), hi[1] + margin(hi[1])],
        );
        if (0..2).any(|k| hi[k] < g.min[k] || lo[k] > g.max[k]) {
            continue;
        }
        out[face] = Some([
            g.cell_of(0, lo[0]),
            g.cell_of(1, lo[1]),
            g.cell_of(0, hi[0]),
            g.cell_of(1, hi[1]),
        ]);
    }
    out
}

/// Buffers of [`light_visibility`], kept between frames.
#[derive(Default)]
pub(super) struct LightScratch {
    placed: Vec<(usize, f32, f32)>,
    point_cell: Vec<u32>,
    occupied: Vec<bool>,
    pairs: Vec<(u32, u32)>,
    tri_start: Vec<u32>,
    next: Vec<u32>,
    cell_tris: Vec<u32>,
    packet_start: Vec<u32>,
    packets: Vec<LightPacket>,
    prepared: Vec<FixedOriginTriangle>,
}

/// Light reaching each of `points` from `light`, into `visibility`: 0 behind an opaque
/// triangle, else `transmission` per glass triangle crossed. The segment stops `clearance`
/// short of the point, as a shadow ray leaving the surface would start.
#[allow(
    clippy::too_many_arguments,
    reason = "the scene, the rays, and the buffers"
)]
pub(super) fn light_visibility(
    triangles: &[[Vec3; 3]],
    glass: impl Fn(u32) -> bool + Sync,
    light: Vec3,
    points: &[Vec3],
    transmission: f32,
    clearance: f32,
    scratch: &mut LightScratch,
    visibility: &mut Vec<f32>,
) {
    let LightScratch {
        placed,
        point_cell,
        occupied,
        pairs,
        tri_start,
        next,
        cell_tris,
        packet_start,
        packets,
        prepared,
    } = scratch;
    // Each point's face and coordinates, and per face the points' count and bounds.
    type Extents = [(usize, [f32; 2], [f32; 2]); 6];
    let empty: Extents = [(0, [f32::MAX; 2], [f32::MIN; 2]); 6];
    super::fit(placed, points.len(), (0, 0.0, 0.0));
    let chunks: Vec<Extents> = placed
        .par_chunks_mut(CHUNK)
        .zip(points.par_chunks(CHUNK))
        .map(|(placed, points)| {
            let mut extents = empty;
            for (slot, &p) in placed.iter_mut().zip(points) {
                let (f, a, b) = face_of(p - light);
                *slot = (f, a, b);
                let (n, min, max) = &mut extents[f];
                *n += 1;
                *min = [min[0].min(a), min[1].min(b)];
                *max = [max[0].max(a), max[1].max(b)];
            }
            extents
        })
        .collect();
    let mut extents = empty;
    for chunk in chunks {
        for (x, y) in extents.iter_mut().zip(chunk) {
            x.0 += y.0;
            x.1 = [x.1[0].min(y.1[0]), x.1[1].min(y.1[1])];
            x.2 = [x.2[0].max(y.2[0]), x.2[1].max(y.2[1])];
        }
    }
    // One grid per face over the rays that fall on it, finer where there are more.
    let mut grids = [FaceGrid {
        base: 0,
        cells: [1, 1],
        min: [0.0; 2],
        max: [0.0; 2],
        scale: [0.0; 2],
    }; 6];
    let mut cell_count = 0;
    for (grid, (n, min, max)) in grids.iter_mut().zip(extents) {
        let side = ((n as f64 / POINTS_PER_CELL).sqrt().ceil() as usize).clamp(1, LIGHT_GRID);
        let cells = if n == 0 { [1, 1] } else { [side, side] };
        *grid = FaceGrid {
            base: cell_count,
            cells,
            min,
            max,
            scale: [0, 1].map(|k| cells[k] as f32 / (max[k] - min[k]).max(1e-9)),
        };
        cell_count += cells[0] * cells[1];
    }
    // Each point's cell, and the cells that hold points.
    point_cell.clear();
    point_cell.par_extend(placed.par_iter().map(|&(f, a, b)| {
        let g = &grids[f];
        (g.base + g.cell_of(0, a) * g.cells[1] + g.cell_of(1, b)) as u32
    }));
    reset(occupied, cell_count, false);
    for &c in point_cell.iter() {
        occupied[c as usize] = true;
    }

    // Every (cell, triangle) pair with points in the cell, in triangle order, found in
    // parallel from each triangle's cell rectangles; then triangles by cell (counting sort).
    let face_has_points = extents.map(|(n, _, _)| n > 0);
    let occupied = &*occupied;
    pairs.clear();
    pairs.par_extend(triangles.par_iter().enumerate().flat_map_iter(|(t, tri)| {
        let rects = cell_rectangles(tri, light, &grids, face_has_points);
        grids.iter().zip(rects).flat_map(move |(g, rect)| {
            let [a0, b0, a1, b1] = rect.unwrap_or([1, 1, 0, 0]);
            (a0..=a1).flat_map(move |a| {
                (b0..=b1).filter_map(move |b| {
                    let c = g.base + a * g.cells[1] + b;
                    occupied[c].then_some((c as u32, t as u32))
                })
            })
        })
    }));
    reset(tri_start, cell_count + 1, 0);
    for &(c, _) in pairs.iter() {
        tri_start[c as usize + 1] += 1;
    }
    for c in 0..cell_count {
        tri_start[c + 1] += tri_start[c];
    }
    next.clear();
    next.extend_from_slice(tri_start);
    reset(cell_tris, pairs.len(), 0);
    for &(c, t) in pairs.iter() {
        cell_tris[next[c as usize] as usize] = t;
        next[c as usize] += 1;
    }
    // Each cell's triangles in packets of four, prepared for rays from the light.
    prepared.clear();
    prepared.par_extend(
        triangles
            .par_iter()
            .map(|tri| FixedOriginTriangle::new(tri, light)),
    );
    reset(packet_start, cell_count + 1, 0);
    for c in 0..cell_count {
        packet_start[c + 1] = packet_start[c] + (tri_start[c + 1] - tri_start[c]).div_ceil(4);
    }
    let (prepared, cell_tris, tri_start_ref) = (&*prepared, &*cell_tris, &*tri_start);
    packets.clear();
    packets.par_extend((0..cell_count).into_par_iter().flat_map_iter(|c| {
        let list = &cell_tris[tri_start_ref[c] as usize..tri_start_ref[c + 1] as usize];
        list.chunks(4).map(|four| {
            let mut packet = LightPacket::EMPTY;
            for (lane, &t) in four.iter().enumerate() {
                packet.set(lane, &prepared[t as usize], !glass(t));
            }
            packet
        })
    }));

    // Every point against its cell's packets, in parallel.
    let (packets, packet_start) = (&*packets, &*packet_start);
    visibility.clear();
    visibility.par_extend(
        points
            .par_iter()
            .zip(point_cell.par_iter())
            .map(|(&p, &c)| {
                let d = p - light;
                let t_max = f32x4::splat(1.0 - clearance / d.length().max(clearance));
                let d = [d.x, d.y, d.z].map(f32x4::splat);
                let cell = &packets
                    [packet_start[c as usize] as usize..packet_start[c as usize + 1] as usize];
                let mut crossed = 0;
                for packet in cell {
                    let hits = packet.hits(d, t_max);
                    if hits & packet.opaque != 0 {
                        return 0.0;
                    }
                    crossed += hits.count_ones();
                }
                transmission.powi(crossed as i32)
            }),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Bvh, Ray};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A seeded soup of small triangles in a 2 m cube around `centre`.
    fn soup(rng: &mut ChaCha8Rng, centre: Vec3, count: usize) -> Vec<[Vec3; 3]> {
        let mut point = |s: f32| {
            Vec3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        (0..count)
            .map(|_| {
                let c = centre + point(1.0);
                [c + point(0.15), c + point(0.15), c + point(0.15)]
            })
            .collect()
    }

    /// Every pixel's binned closest hit is the BVH's closest hit along the same ray, and
    /// the opaque-only depth is the BVH's filtered hit.
    #[test]
    fn camera_hits_agree_with_the_bvh() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let world_from_camera = Isometry3::new(
            nalgebra::Vector3::new(0.3, -0.2, 0.1),
            nalgebra::Vector3::new(0.2, -0.1, 0.3),
        );
        // Triangles 1.5–4.5 m in front of the camera, and some behind it and across it.
        let ahead = world_from_camera * Point3::new(0.0, 0.0, 3.0);
        let mut triangles = soup(
            &mut rng,
            Vec3::new(ahead.x as f32, ahead.y as f32, ahead.z as f32),
            600,
        );
        let at = world_from_camera * Point3::new(0.0, 0.0, 0.0);
        triangles.extend(soup(
            &mut rng,
            Vec3::new(at.x as f32, at.y as f32, at.z as f32),
            100,
        ));
        let opaque = |t: u32| !t.is_multiple_of(3);
        let camera = CameraSpec {
            width_px: 96,
            height_px: 72,
            fx: 80.0,
            fy: 80.0,
            cx: 47.3,
            cy: 36.1,
        };
        let mut hits = CameraHits::default();
        camera_hits(
            &triangles,
            opaque,
            &camera,
            &world_from_camera,
            &mut CameraScratch::default(),
            &mut hits,
        );
        let bvh = Bvh::build(&triangles);
        let (mut hit_pixels, mut differing) = (0, 0);
        for v in 0..72 {
            for u in 0..96 {
                let k = v * 96 + u;
                let d_cam = nalgebra::Vector3::new(
                    (u as f64 + 0.5 - camera.cx) / camera.fx,
                    (v as f64 + 0.5 - camera.cy) / camera.fy,
                    1.0,
                );
                let d = world_from_camera.rotation * d_cam.normalize();
                let o = world_from_camera.translation.vector;
                let ray = Ray {
                    origin: Vec3::new(o.x as f32, o.y as f32, o.z as f32),
                    direction: Vec3::new(d.x as f32, d.y as f32, d.z as f32),
                };
                let scale = d_cam.norm() as f32;
                let want = bvh.cast(&ray, CAMERA_NEAR_M, f32::MAX);
                let want_opaque = bvh.cast_filtered(&ray, CAMERA_NEAR_M, f32::MAX, opaque);
                let got = (hits.triangle[k] != u32::MAX).then(|| (hits.triangle[k], hits.depth[k]));
                hit_pixels += usize::from(want.is_some());
                let same = match (got, want) {
                    (None, None) => true,
                    (Some((tri, z)), Some(hit)) => {
                        tri == hit.triangle && (z * scale - hit.t).abs() < 1e-4
                    }
                    _ => false,
                };
                let same_opaque = match want_opaque {
                    None => hits.opaque_depth[k].is_infinite(),
                    Some(hit) => (hits.opaque_depth[k] * scale - hit.t).abs() < 1e-4,
                };
                differing += usize::from(!same || !same_opaque);
            }
        }
        assert!(hit_pixels > 2000, "only {hit_pixels} pixels hit");
        // Rounding differs between the two tests only for rays through a shared edge or
        // vertex; random soups have next to none.
        assert!(differing <= 3, "{differing} of 6912 pixels differ");
    }

    /// The binned shadow rays find the same blockers and glass crossings as the BVH's
    /// any-hit traversal, for points all around the light.
    #[test]
    fn light_visibility_agrees_with_the_bvh() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let light = Vec3::new(0.1, 0.2, 0.3);
        let triangles = soup(&mut rng, light, 800);
        let glass = |t: u32| t.is_multiple_of(2);
        let points: Vec<Vec3> = (0..4000)
            .map(|_| {
                light
                    + Vec3::new(
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-1.5..1.5),
                    )
            })
            .collect();
        let mut visibility = Vec::new();
        light_visibility(
            &triangles,
            glass,
            light,
            &points,
            0.5,
            1e-4,
            &mut LightScratch::default(),
            &mut visibility,
        );
        let bvh = Bvh::build(&triangles);
        let (mut differing, mut shadowed, mut through_glass) = (0, 0, 0);
        for (p, &got) in points.iter().zip(&visibility) {
            let to_light = light - *p;
            let distance = to_light.length();
            let ray = Ray {
                origin: *p,
                direction: to_light / distance,
            };
            let mut crossed = 0;
            let blocked = bvh.any_hit(&ray, 1e-4, distance, |t, _| {
                crossed += 1;
                !glass(t)
            });
            let want = if blocked { 0.0 } else { 0.5f32.powi(crossed) };
            shadowed += usize::from(blocked);
            through_glass += usize::from(!blocked && crossed > 0);
            differing += usize::from((got - want).abs() > 1e-6);
        }
        assert!(
            shadowed > 400 && through_glass > 400,
            "{shadowed} shadowed, {through_glass} through glass"
        );
        assert!(differing <= 4, "{differing} of 4000 points differ");
    }
}
