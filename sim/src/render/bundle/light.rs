//! Shadow rays, which all end at the point light: binned on a cube map around it.

use rapier3d::math::Vector as Vec3;
use rayon::prelude::*;
use wide::f32x4;

use super::FixedOriginTriangle;
use crate::render::reset;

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
pub(in crate::render) struct LightScratch {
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
pub(in crate::render) fn light_visibility(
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
    crate::render::fit(placed, points.len(), (0, 0.0, 0.0));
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
