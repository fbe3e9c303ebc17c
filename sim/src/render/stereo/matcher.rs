//! Semi-global stereo matching on census costs: from a rectified pair of 8-bit images to the
//! left image's disparity.
//!
//! The steps:
//! 1. a census transform of each image (a bit per window pixel darker than the centre);
//! 2. the Hamming cost of every pixel at every disparity, pixel `x` of the left image against
//!    pixel `x − d` of the right;
//! 3. semi-global aggregation (Hirschmüller 2008) along 4 paths, top–bottom and bottom–top
//!    over the whole image first, then per row right–left and left–right:
//!    `L(p, d) = C(p, d) + min(L(p−r, d), L(p−r, d±1) + P1, min_k L(p−r, k) + P2) −
//!    min_k L(p−r, k)`, summed;
//! 4. in the same row pass, winner-takes-all with a uniqueness ratio, a parabola through the
//!    best summed cost and its neighbours for the sub-pixel disparity, and a left–right
//!    check against the right image's disparity taken from the same sums (a row's totals
//!    stay in its buffer);
//! 5. a median over the valid disparities around each valid pixel.
//!
//! Costs and sums are `i16` so that the aggregation's inner loops are plain SIMD minima. The
//! loops are compiled with AVX2 and POPCNT where the processor has them (through `pulp`,
//! checked at run time): each closure handed to `with_simd` is `#[inline(always)]`, or it
//! would be compiled apart, for the baseline processor.

use rayon::prelude::*;

use crate::render::fit;

/// The matcher's parameters (see [`StereoParams`](super::StereoParams) for their values).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatcherParams {
    /// Census window, px: width, height (odd, at most 64 comparisons).
    pub census: [usize; 2],
    /// Disparities searched: 0 to this less one.
    pub disparities: usize,
    /// Penalty of a 1 px disparity change along a path.
    pub p1: i16,
    /// Penalty of a larger change.
    pub p2: i16,
    /// Uniqueness ratio.
    pub uniqueness: f32,
    /// Largest left–right disagreement, px.
    pub lr_max_diff_px: f32,
    /// Median filter side, px (1: none).
    pub median_px: usize,
}

/// `f`, compiled with AVX2 and POPCNT where the CPU has them (pulp checks at run time):
/// `f` itself and the functions it calls must be `#[inline(always)]`, so that they are
/// compiled into pulp's function with those features (a closure that is not is compiled on
/// its own, for the baseline processor, as the whole matcher was until this was found).
#[inline(always)]
fn with_simd<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if let Some(simd) = pulp::x86::V3::try_new() {
        return simd.vectorize(f);
    }
    f()
}

/// A path cost no real one reaches, with room to add a penalty.
const FAR: i16 = i16::MAX / 4;

/// The matcher's buffers, kept between frames (the cost volume of an 848×480 pair at 128
/// disparities is 104 MB of sums).
#[derive(Default)]
pub struct StereoMatcher {
    census_left: Vec<u64>,
    census_right: Vec<u64>,
    cost: Vec<u8>,
    sum: Vec<i16>,
    raw: Vec<f32>,
}

impl StereoMatcher {
    /// The disparity of every pixel of `left` (row-major, `width × height`) against `right`,
    /// px, into `disparity`; 0 where no match passes the checks.
    pub fn disparity(
        &mut self,
        left: &[u8],
        right: &[u8],
        [width, height]: [usize; 2],
        params: &MatcherParams,
        disparity: &mut Vec<f32>,
    ) {
        let (w, h, nd) = (width, height, params.disparities);
        assert!(left.len() == w * h && right.len() == w * h, "image sizes");
        fit(&mut self.census_left, w * h, 0);
        fit(&mut self.census_right, w * h, 0);
        census(left, [w, h], params.census, &mut self.census_left);
        census(right, [w, h], params.census, &mut self.census_right);
        let bits = (params.census[0] * params.census[1] - 1) as u8;
        fit(&mut self.cost, w * h * nd, 0);
        self.cost
            .par_chunks_mut(w * nd)
            .zip(self.census_left.par_chunks(w))
            .zip(self.census_right.par_chunks(w))
            .for_each(|((cost, left), right)| {
                with_simd(
                    #[inline(always)]
                    || row_costs(left, right, nd, bits, cost),
                )
            });
        fit(&mut self.sum, w * h * nd, 0);
        aggregate_columns(&self.cost, [w, h], nd, params, &mut self.sum);
        fit(&mut self.raw, w * h, 0.0);
        rows_and_selection(&self.cost, &self.sum, [w, h], params, &mut self.raw);
        fit(disparity, w * h, 0.0);
        median(&self.raw, [w, h], params.median_px, disparity);
    }
}

/// The census transform: for every pixel, a bit per other pixel of the window around it,
/// set where that pixel is darker than the centre. The window is clamped to the image.
fn census(image: &[u8], [w, h]: [usize; 2], [cw, ch]: [usize; 2], out: &mut [u64]) {
    out.par_chunks_mut(w).enumerate().for_each(|(y, codes)| {
        with_simd(
            #[inline(always)]
            || census_row(image, [w, h], [cw, ch], y, codes),
        )
    });
}

/// The census codes of row `y` into `out`.
#[inline(always)]
fn census_row(image: &[u8], [w, h]: [usize; 2], [cw, ch]: [usize; 2], y: usize, out: &mut [u64]) {
    let (rx, ry) = (cw / 2, ch / 2);
    let centre = &image[y * w..(y + 1) * w];
    // The window's rows with their ends repeated `rx` times: every shift is a slice.
    let mut padded = vec![0u8; w + 2 * rx];
    out.fill(0);
    for dy in 0..ch {
        let yy = (y + dy).saturating_sub(ry).min(h - 1);
        let line = &image[yy * w..(yy + 1) * w];
        padded[..rx].fill(line[0]);
        padded[rx..rx + w].copy_from_slice(line);
        padded[rx + w..].fill(line[w - 1]);
        for dx in 0..cw {
            if dx == rx && dy == ry {
                continue;
            }
            // One comparison for the whole row at a time, so that the loop vectorises.
            let shifted = &padded[dx..dx + w];
            for ((code, &n), &c) in out.iter_mut().zip(shifted).zip(centre) {
                *code = (*code << 1) | u64::from(n < c);
            }
        }
    }
}

/// One row's Hamming costs, `nd` per pixel; a disparity that leaves the right image costs
/// the most, `bits`.
#[inline(always)]
fn row_costs(left: &[u64], right: &[u64], nd: usize, bits: u8, out: &mut [u8]) {
    // The right row reversed: pixel `x − d` is then `d` entries after `w − 1 − x`, so that
    // the loop over disparities reads forwards and vectorises.
    let w = left.len();
    let reversed: Vec<u64> = right.iter().rev().copied().collect();
    for (x, (costs, &l)) in out.chunks_exact_mut(nd).zip(left).enumerate() {
        let reach = nd.min(x + 1);
        for (cost, &r) in costs[..reach].iter_mut().zip(&reversed[w - 1 - x..]) {
            *cost = (l ^ r).count_ones() as u8;
        }
        costs[reach..].fill(bits);
    }
}

/// One step along a path: `cur` from the costs `c` and the previous pixel's `prev`, whose
/// minimum is `prev_min`. Both path buffers hold `FAR` at index 0 and `nd + 1`, the costs at
/// `1..=nd`. Returns `cur`'s minimum.
#[inline(always)]
fn path_step(c: &[u8], prev: &[i16], prev_min: i16, cur: &mut [i16], p1: i16, p2: i16) -> i16 {
    let jump = prev_min + p2;
    let nd = c.len();
    let (below, here, above) = (&prev[..nd], &prev[1..=nd], &prev[2..nd + 2]);
    let out = &mut cur[1..=nd];
    for d in 0..nd {
        let best = here[d].min(below[d] + p1).min(above[d] + p1).min(jump);
        out[d] = c[d] as i16 + best - prev_min;
    }
    out.iter().copied().fold(FAR, i16::min)
}

/// The first pixel of a path: its costs.
#[inline(always)]
fn path_start(c: &[u8], cur: &mut [i16]) -> i16 {
    for (out, &c) in cur[1..=c.len()].iter_mut().zip(c) {
        *out = c as i16;
    }
    cur[1..=c.len()].iter().copied().fold(FAR, i16::min)
}

/// A path buffer for `nd` disparities, padded with `FAR` on both sides.
fn path_buffer(nd: usize) -> Vec<i16> {
    vec![FAR; nd + 2]
}

/// The two horizontal paths of every row added to its vertical sums, and the row's
/// disparities selected from the total, into `raw`: the totals stay in a row's buffer and
/// never go back to memory.
fn rows_and_selection(
    cost: &[u8],
    vertical: &[i16],
    [w, _h]: [usize; 2],
    params: &MatcherParams,
    raw: &mut [f32],
) {
    let nd = params.disparities;
    raw.par_chunks_mut(w)
        .zip(vertical.par_chunks(w * nd))
        .zip(cost.par_chunks(w * nd))
        .for_each_init(Vec::new, |total, ((out, vertical), costs)| {
            with_simd(
                #[inline(always)]
                || {
                    row_paths(total, vertical, costs, nd, params.p1, params.p2);
                    select_row(total, nd, params, out);
                },
            )
        });
}

/// One row's total: its vertical sums `vertical` plus both horizontal paths, into `total`.
/// The right-to-left path is written first, and the left-to-right one adds itself and the
/// vertical sums.
#[inline(always)]
fn row_paths(total: &mut Vec<i16>, vertical: &[i16], costs: &[u8], nd: usize, p1: i16, p2: i16) {
    let w = costs.len() / nd;
    fit(total, w * nd, 0);
    let (mut prev, mut cur) = (path_buffer(nd), path_buffer(nd));
    let mut prev_min = 0;
    for forward in [false, true] {
        for k in 0..w {
            let x = if forward { k } else { w - 1 - k };
            let c = &costs[x * nd..(x + 1) * nd];
            prev_min = if k == 0 {
                path_start(c, &mut cur)
            } else {
                path_step(c, &prev, prev_min, &mut cur, p1, p2)
            };
            let out = &mut total[x * nd..(x + 1) * nd];
            if forward {
                let v = &vertical[x * nd..(x + 1) * nd];
                for ((s, l), v) in out.iter_mut().zip(&cur[1..=nd]).zip(v) {
                    *s += l + v;
                }
            } else {
                out.copy_from_slice(&cur[1..=nd]);
            }
            std::mem::swap(&mut prev, &mut cur);
        }
    }
}

/// Columns one task of the vertical paths takes.
const COLUMN_BLOCK: usize = 32;

/// The two vertical paths of every column, written into `sum` (the first path) and added to
/// it (the second); columns in blocks, in parallel.
fn aggregate_columns(
    cost: &[u8],
    [w, h]: [usize; 2],
    nd: usize,
    params: &MatcherParams,
    sum: &mut [i16],
) {
    let (p1, p2) = (params.p1, params.p2);
    // Each block's slice of every row, so that blocks own disjoint parts of `sum`.
    let blocks = w.div_ceil(COLUMN_BLOCK);
    let mut parts: Vec<Vec<&mut [i16]>> = (0..blocks).map(|_| Vec::with_capacity(h)).collect();
    for row in sum.chunks_mut(w * nd) {
        for (part, slice) in parts.iter_mut().zip(row.chunks_mut(COLUMN_BLOCK * nd)) {
            part.push(slice);
        }
    }
    parts.into_par_iter().enumerate().for_each(|(b, mut rows)| {
        with_simd(
            #[inline(always)]
            || {
                column_paths(&mut rows, cost, [w, h], b * COLUMN_BLOCK, nd, p1, p2);
            },
        )
    });
}

/// Both vertical paths of the columns from `x0` whose slices of every row are `rows`: the
/// top-to-bottom one written into them, the bottom-to-top one added.
#[inline(always)]
fn column_paths(
    rows: &mut [&mut [i16]],
    cost: &[u8],
    [w, h]: [usize; 2],
    x0: usize,
    nd: usize,
    p1: i16,
    p2: i16,
) {
    let columns = rows[0].len() / nd;
    let mut prev: Vec<Vec<i16>> = (0..columns).map(|_| path_buffer(nd)).collect();
    let mut cur: Vec<Vec<i16>> = (0..columns).map(|_| path_buffer(nd)).collect();
    let mut prev_min = vec![0i16; columns];
    for pass in 0..2 {
        for k in 0..h {
            let y = if pass == 0 { k } else { h - 1 - k };
            let costs = &cost[(y * w + x0) * nd..(y * w + x0 + columns) * nd];
            let sums = &mut *rows[y];
            for j in 0..columns {
                let c = &costs[j * nd..(j + 1) * nd];
                prev_min[j] = if k == 0 {
                    path_start(c, &mut cur[j])
                } else {
                    path_step(c, &prev[j], prev_min[j], &mut cur[j], p1, p2)
                };
                let out = &mut sums[j * nd..(j + 1) * nd];
                if pass == 0 {
                    out.copy_from_slice(&cur[j][1..=nd]);
                } else {
                    for (s, l) in out.iter_mut().zip(&cur[j][1..=nd]) {
                        *s += l;
                    }
                }
            }
            std::mem::swap(&mut prev, &mut cur);
        }
    }
}

/// The lowest of `values` with the first index holding it, branch-free: each value packed
/// above its index (`values.len() ≤ 256`).
#[inline(always)]
fn argmin(values: impl Iterator<Item = i16>) -> (i16, usize) {
    let key = values
        .enumerate()
        .map(|(d, v)| ((v as i32) << 8) | d as i32)
        .fold(i32::MAX, i32::min);
    ((key >> 8) as i16, (key & 0xff) as usize)
}

/// One row's disparities from its summed costs: winner-takes-all with the uniqueness ratio,
/// sub-pixel by a parabola, and the left–right check; 0 where a check fails.
#[inline(always)]
fn select_row(sums: &[i16], nd: usize, params: &MatcherParams, out: &mut [f32]) {
    let w = out.len();
    // The right image's disparity at each of its pixels, from the same sums: pixel `xr`
    // of the right image is pixel `xr + d` of the left at disparity `d`. Kept reversed
    // (`xr` at `w − 1 − xr`), as packed keys, so that each left pixel's update reads forwards.
    let mut right = vec![i32::MAX; w];
    for x in 0..w {
        let reach = nd.min(x + 1);
        let s = &sums[x * nd..x * nd + reach];
        for (d, (best, &v)) in right[w - 1 - x..w - 1 - x + reach]
            .iter_mut()
            .zip(s)
            .enumerate()
        {
            *best = (*best).min(((v as i32) << 8) | d as i32);
        }
    }
    let right_disparity = |xr: usize| (right[w - 1 - xr] & 0xff) as usize;
    let keep = 1.0 - params.uniqueness;
    for (x, out) in out.iter_mut().enumerate() {
        *out = 0.0;
        let s = &sums[x * nd..x * nd + nd.min(x + 1)];
        let (best, best_d) = argmin(s.iter().copied());
        let fold = |part: &[i16]| part.iter().copied().fold(i16::MAX, i16::min);
        let second =
            fold(&s[..best_d.saturating_sub(1)]).min(fold(&s[(best_d + 2).min(s.len())..]));
        // Ties fail too: a pixel whose costs are all equal has no match.
        if (second as f32) * keep <= best as f32 {
            continue;
        }
        if (right_disparity(x - best_d) as f32 - best_d as f32).abs() > params.lr_max_diff_px {
            continue;
        }
        let sub = if best_d > 0 && best_d + 1 < s.len() {
            let (a, b, c) = (s[best_d - 1] as f32, best as f32, s[best_d + 1] as f32);
            let curvature = a - 2.0 * b + c;
            if curvature > 0.0 {
                0.5 * (a - c) / curvature
            } else {
                0.0
            }
        } else {
            0.0
        };
        *out = best_d as f32 + sub;
    }
}

/// A `side × side` median of the valid (non-zero) disparities around each valid pixel;
/// invalid pixels stay 0.
fn median(raw: &[f32], [w, h]: [usize; 2], side: usize, out: &mut [f32]) {
    if side <= 1 {
        out.copy_from_slice(raw);
        return;
    }
    let r = side / 2;
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let interior = side == 3 && (1..h - 1).contains(&y) && w > 2;
        if interior {
            with_simd(
                #[inline(always)]
                || median_3x3_row(raw, w, y, &mut row[1..w - 1]),
            );
        }
        let mut window = Vec::with_capacity(side * side);
        for (x, out) in row.iter_mut().enumerate() {
            if interior && (1..w - 1).contains(&x) {
                continue;
            }
            *out = 0.0;
            if raw[y * w + x] == 0.0 {
                continue;
            }
            window.clear();
            for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                    let v = raw[yy * w + xx];
                    if v > 0.0 {
                        window.push(v);
                    }
                }
            }
            window.sort_unstable_by(f32::total_cmp);
            *out = window[window.len() / 2];
        }
    });
}

/// A 9-input sorting network (25 compare-exchanges; checked by the 0–1 principle in the
/// tests).
#[rustfmt::skip]
const NETWORK_9: [(usize, usize); 25] = [
    (0, 1), (3, 4), (6, 7), (1, 2), (4, 5), (7, 8), (0, 1), (3, 4), (6, 7), (0, 3), (3, 6),
    (0, 3), (1, 4), (4, 7), (1, 4), (2, 5), (5, 8), (2, 5), (1, 3), (5, 7), (2, 6), (4, 6),
    (2, 4), (2, 3), (5, 6),
];

/// The 3×3 medians of the valid values around pixels `1..w − 1` of interior row `y`, into
/// `out`, eight pixels at a time and without branches, so that the loops vectorise: the
/// invalid values sort last as infinities, and the median is picked by the count of valid
/// ones; 0 where the centre is invalid.
#[inline(always)]
fn median_3x3_row(raw: &[f32], w: usize, y: usize, out: &mut [f32]) {
    let rows = [
        &raw[(y - 1) * w..y * w],
        &raw[y * w..(y + 1) * w],
        &raw[(y + 1) * w..(y + 2) * w],
    ];
    let (chunks, rest) = out.as_chunks_mut::<MEDIAN_LANES>();
    let start = chunks.len() * MEDIAN_LANES;
    for (c, chunk) in chunks.iter_mut().enumerate() {
        median_3x3_lanes(&rows, c * MEDIAN_LANES, chunk);
    }
    for (i, out) in rest.iter_mut().enumerate() {
        median_3x3_lanes(&rows, start + i, std::array::from_mut(out));
    }
}

/// Pixels a step of [`median_3x3_row`] takes (a 256-bit register of `f32`).
const MEDIAN_LANES: usize = 8;

/// The medians of `L` consecutive outputs from output `i` (pixel `i + 1`, whose window
/// starts at column `i` of `rows`).
#[inline(always)]
fn median_3x3_lanes<const L: usize>(rows: &[&[f32]; 3], i: usize, out: &mut [f32; L]) {
    let mut v = [[0.0f32; L]; 9];
    let mut valid = [0u32; L];
    for (k, lanes) in v.iter_mut().enumerate() {
        let source = &rows[k / 3][i + k % 3..i + k % 3 + L];
        for ((slot, &value), count) in lanes.iter_mut().zip(source).zip(&mut valid) {
            *slot = if value > 0.0 { value } else { f32::INFINITY };
            *count += u32::from(value > 0.0);
        }
    }
    for (a, b) in NETWORK_9 {
        // `a < b` in every pair.
        let (low, high) = v.split_at_mut(b);
        for (x, y) in low[a].iter_mut().zip(high[0].iter_mut()) {
            let (lo, hi) = (x.min(*y), x.max(*y));
            *x = lo;
            *y = hi;
        }
    }
    let centre = &rows[1][i + 1..i + 1 + L];
    for l in 0..L {
        let middle = valid[l] / 2;
        let mut median = 0.0;
        for (k, lanes) in v.iter().enumerate() {
            if k as u32 == middle {
                median = lanes[l];
            }
        }
        out[l] = if centre[l] > 0.0 { median } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> MatcherParams {
        MatcherParams {
            census: [7, 7],
            disparities: 32,
            p1: 8,
            p2: 32,
            uniqueness: 0.15,
            lr_max_diff_px: 1.0,
            median_px: 3,
        }
    }

    /// A seeded random-dot image: what a projector paints on a wall.
    fn dots(w: usize, h: usize, seed: u64) -> Vec<u8> {
        let mut state = seed;
        (0..w * h)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                if (state >> 60) < 4 { 220 } else { 30 }
            })
            .collect()
    }

    #[test]
    fn a_shifted_image_is_matched_at_its_shift() {
        let (w, h, shift) = (96, 40, 11);
        // The right view of a fronto-parallel wall: the left image moved `shift` px left.
        let right = dots(w, h, 7);
        let left: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                right[y * w + x.saturating_sub(shift)]
            })
            .collect();
        let mut disparity = Vec::new();
        StereoMatcher::default().disparity(&left, &right, [w, h], &params(), &mut disparity);
        let inner: Vec<f32> = (0..w * h)
            .filter(|i| (i % w) >= 2 * shift && (i % w) + 4 < w)
            .map(|i| disparity[i])
            .collect();
        let exact = inner
            .iter()
            .filter(|d| (**d - shift as f32).abs() < 0.25)
            .count();
        assert!(
            exact as f64 > 0.95 * inner.len() as f64,
            "{exact} of {} within 0.25 px of {shift}",
            inner.len()
        );
    }

    #[test]
    fn the_nine_input_network_sorts_every_zero_one_input() {
        for bits in 0u32..512 {
            let mut v: Vec<u32> = (0..9).map(|k| (bits >> k) & 1).collect();
            for (i, j) in NETWORK_9 {
                let (lo, hi) = (v[i].min(v[j]), v[i].max(v[j]));
                v[i] = lo;
                v[j] = hi;
            }
            assert!(
                v.windows(2).all(|p| p[0] <= p[1]),
                "input {bits:09b} gives {v:?}"
            );
        }
    }

    #[test]
    fn the_3x3_median_is_the_sorted_window_s_middle() {
        // Valid and invalid values mixed, ties included.
        let (w, h) = (9, 7);
        let mut state = 11u64;
        let raw: Vec<f32> = (0..w * h)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                let k = (state >> 59) as f32;
                if k < 10.0 { 0.0 } else { k / 4.0 }
            })
            .collect();
        let mut fast = vec![0.0; w * h];
        median(&raw, [w, h], 3, &mut fast);
        for y in 0..h {
            for x in 0..w {
                let mut window: Vec<f32> = (y.saturating_sub(1)..(y + 2).min(h))
                    .flat_map(|yy| (x.saturating_sub(1)..(x + 2).min(w)).map(move |xx| (xx, yy)))
                    .map(|(xx, yy)| raw[yy * w + xx])
                    .filter(|&v| v > 0.0)
                    .collect();
                window.sort_by(f32::total_cmp);
                let expected = if raw[y * w + x] > 0.0 {
                    window[window.len() / 2]
                } else {
                    0.0
                };
                assert_eq!(fast[y * w + x], expected, "pixel ({x}, {y})");
            }
        }
    }

    #[test]
    fn a_textureless_pair_matches_nothing() {
        let (w, h) = (64, 24);
        let flat = vec![120u8; w * h];
        let mut disparity = Vec::new();
        StereoMatcher::default().disparity(&flat, &flat, [w, h], &params(), &mut disparity);
        // Every disparity costs the same: the uniqueness check rejects them all.
        assert!(disparity.iter().all(|&d| d == 0.0));
    }
}
