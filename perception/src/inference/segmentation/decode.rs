//! Decoding the dense network's cells into instances: connected foreground regions, split
//! where their votes for centres gather at more than one peak, and the masks brought back to
//! full resolution.

use crate::data::segmentation::{SEG_CLASSES, SEG_STRIDE};
use crate::inference::segmentation::masks::{InstanceMask, Segmentation};

/// Fewest foreground cells an instance must gather (8 cells ≈ 128 pixels).
pub const MIN_INSTANCE_CELLS: usize = 8;
/// Peaks of the vote map closer than this to a stronger one are the same object's, cells.
pub const PEAK_SEPARATION_CELLS: f32 = 5.0;

/// The network's output for one image, at cell resolution.
pub(super) struct CellOutput {
    pub(super) width: usize,
    pub(super) height: usize,
    /// Class probabilities, [`SEG_CLASSES`] planes.
    pub(super) probabilities: Vec<f32>,
    /// Offsets to the centre, cells, 2 planes.
    pub(super) offsets: Vec<f32>,
}

/// Groups foreground cells into instances by their votes and brings the masks back to
/// `width_px × height_px`.
pub(super) fn decode(cells: &CellOutput, width_px: usize, height_px: usize) -> Segmentation {
    // Connected foreground regions, split by their votes: a group per cell (0 background).
    let (label, groups) = group_cells(cells);
    // Category and score per group from its cells' probabilities; small groups are dropped.
    let (ids, mut instances) = instances_of_groups(cells, &label, groups);
    let cell_id: Vec<u8> = label
        .iter()
        .map(|&l| if l == 0 { 0 } else { ids[l - 1] })
        .collect();
    // Full resolution: bilinear foreground probability, the nearest labelled cell's id.
    let mut instance = full_resolution(cells, &cell_id, &mut instances, width_px, height_px);
    // Instances whose cells gave no full-resolution pixel are dropped, and ids renumbered.
    let instances = drop_empty(instances, &mut instance);
    Segmentation {
        width: width_px,
        instance,
        instances,
    }
}

/// The group of every cell (from 1; 0 for background and for regions too small to be an
/// object) and the number of groups: each connected foreground region of at least
/// [`MIN_INSTANCE_CELLS`], split by its cells' votes ([`split_component`]).
fn group_cells(cells: &CellOutput) -> (Vec<usize>, usize) {
    let (w, h) = (cells.width, cells.height);
    let plane = w * h;
    let background = &cells.probabilities[..plane];
    let is_foreground: Vec<bool> = background.iter().map(|&p| p < 0.5).collect();
    // Each foreground cell's vote for its centre, in cells.
    let vote = |c: usize| {
        let (x, y) = ((c % w) as f32, (c / w) as f32);
        (x + cells.offsets[c], y + cells.offsets[plane + c])
    };
    let mut label = vec![0usize; plane];
    let mut centres: Vec<(f32, f32)> = Vec::new();
    let mut count = vec![0.0f32; plane];
    let mut seen = vec![false; plane];
    for start in 0..plane {
        if !is_foreground[start] || seen[start] {
            continue;
        }
        let component = connected(&is_foreground, &mut seen, w, start);
        if component.len() < MIN_INSTANCE_CELLS || centres.len() >= u8::MAX as usize {
            continue;
        }
        let ours = split_component(&component, &vote, &mut count, w, h);
        for (&c, k) in component.iter().zip(ours.assignment) {
            label[c] = centres.len() + k + 1;
        }
        centres.extend(ours.centres);
    }
    (label, centres.len())
}

/// The instance of each of `groups` groups of cells `label`: its id (0 for a group of fewer
/// than [`MIN_INSTANCE_CELLS`], or past the 255th instance), and the instances, their
/// category and score taken from their cells' probabilities (no pixels and no box yet).
fn instances_of_groups(
    cells: &CellOutput,
    label: &[usize],
    groups: usize,
) -> (Vec<u8>, Vec<InstanceMask>) {
    let plane = cells.width * cells.height;
    let mut class_sums = vec![[0.0f32; SEG_CLASSES]; groups];
    let mut sizes = vec![0usize; groups];
    for c in 0..plane {
        if label[c] > 0 {
            sizes[label[c] - 1] += 1;
            for (k, sum) in class_sums[label[c] - 1].iter_mut().enumerate() {
                *sum += cells.probabilities[k * plane + c];
            }
        }
    }
    let mut ids = vec![0u8; groups];
    let mut instances = Vec::new();
    for (k, sums) in class_sums.iter().enumerate() {
        // Ids are bytes: past 255 objects the rest are left out.
        if sizes[k] < MIN_INSTANCE_CELLS || instances.len() == u8::MAX as usize {
            continue;
        }
        let (category, best) = sums[1..]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or((0, 0.0), |(i, s)| (i, *s));
        let id = instances.len() as u8 + 1;
        ids[k] = id;
        instances.push(InstanceMask {
            id,
            category,
            score: (best / sizes[k] as f32).clamp(f32::MIN_POSITIVE, 1.0),
            pixels: 0,
            bbox: [u32::MAX, u32::MAX, 0, 0],
        });
    }
    (ids, instances)
}

/// The instance id of every pixel of `width_px × height_px`: where the bilinearly
/// interpolated foreground probability exceeds ½, the id of the nearest cell around it with
/// one in `cell_id`. Counts each instance's pixels and grows its box.
fn full_resolution(
    cells: &CellOutput,
    cell_id: &[u8],
    instances: &mut [InstanceMask],
    width_px: usize,
    height_px: usize,
) -> Vec<u8> {
    let (w, h) = (cells.width, cells.height);
    let background = &cells.probabilities[..w * h];
    let mut instance = vec![0u8; width_px * height_px];
    let scale = 1.0 / SEG_STRIDE as f32;
    for y in 0..height_px {
        let fy = ((y as f32 + 0.5) * scale - 0.5).clamp(0.0, (h - 1) as f32);
        let (y0, ty) = (fy.floor() as usize, fy.fract());
        let y1 = (y0 + 1).min(h - 1);
        for x in 0..width_px {
            let fx = ((x as f32 + 0.5) * scale - 0.5).clamp(0.0, (w - 1) as f32);
            let (x0, tx) = (fx.floor() as usize, fx.fract());
            let x1 = (x0 + 1).min(w - 1);
            let corners = [
                (y0 * w + x0, (1.0 - tx) * (1.0 - ty)),
                (y0 * w + x1, tx * (1.0 - ty)),
                (y1 * w + x0, (1.0 - tx) * ty),
                (y1 * w + x1, tx * ty),
            ];
            let fg: f32 = corners
                .iter()
                .map(|&(c, t)| t * (1.0 - background[c]))
                .sum();
            if fg <= 0.5 {
                continue;
            }
            let id = corners
                .iter()
                .filter(|&&(c, _)| cell_id[c] > 0)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0, |&(c, _)| cell_id[c]);
            if id > 0 {
                instance[y * width_px + x] = id;
                let m = &mut instances[id as usize - 1];
                m.pixels += 1;
                let (x, y) = (x as u32, y as u32);
                m.bbox = [
                    m.bbox[0].min(x),
                    m.bbox[1].min(y),
                    m.bbox[2].max(x),
                    m.bbox[3].max(y),
                ];
            }
        }
    }
    instance
}

/// `instances` without those that gave no full-resolution pixel, their ids renumbered from 1
/// in `instance` and in themselves.
fn drop_empty(instances: Vec<InstanceMask>, instance: &mut [u8]) -> Vec<InstanceMask> {
    let kept: Vec<InstanceMask> = instances.into_iter().filter(|m| m.pixels > 0).collect();
    let mut renumber = [0u8; 256];
    for (k, m) in kept.iter().enumerate() {
        renumber[m.id as usize] = k as u8 + 1;
    }
    for id in instance.iter_mut() {
        *id = renumber[*id as usize];
    }
    kept.into_iter()
        .map(|m| InstanceMask {
            id: renumber[m.id as usize],
            ..m
        })
        .collect()
}

/// The 4-connected foreground cells reachable from `start`, marking them seen.
fn connected(foreground: &[bool], seen: &mut [bool], w: usize, start: usize) -> Vec<usize> {
    let h = foreground.len() / w;
    let mut cells = vec![start];
    seen[start] = true;
    let mut k = 0;
    while k < cells.len() {
        let c = cells[k];
        k += 1;
        let (x, y) = (c % w, c / w);
        let neighbours = [
            (x > 0).then(|| c - 1),
            (x + 1 < w).then_some(c + 1),
            (y > 0).then(|| c - w),
            (y + 1 < h).then_some(c + w),
        ];
        for n in neighbours.into_iter().flatten() {
            if foreground[n] && !seen[n] {
                seen[n] = true;
                cells.push(n);
            }
        }
    }
    cells
}

/// A connected foreground region's objects: their centres and, per cell, which one.
struct Split {
    centres: Vec<(f32, f32)>,
    assignment: Vec<usize>,
}

/// A secondary peak of a region's votes must gather this share of the strongest one's.
pub const SECONDARY_PEAK_FRACTION: f32 = 0.3;

/// Splits a connected region by its cells' votes: the strongest peak of the 5×5 vote sums is
/// one object; another peak at least [`PEAK_SEPARATION_CELLS`] from those taken, with at
/// least [`SECONDARY_PEAK_FRACTION`] of the strongest's votes and [`MIN_INSTANCE_CELLS`], is
/// another. Each cell joins the centre nearest its vote. `count` is scratch, all zero.
fn split_component(
    cells: &[usize],
    vote: &dyn Fn(usize) -> (f32, f32),
    count: &mut [f32],
    w: usize,
    h: usize,
) -> Split {
    let votes: Vec<(f32, f32)> = cells.iter().map(|&c| vote(c)).collect();
    let mut hit = Vec::new();
    for &(x, y) in &votes {
        let (x, y) = (x.round(), y.round());
        if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
            let c = y as usize * w + x as usize;
            count[c] += 1.0;
            hit.push(c);
        }
    }
    let window = |c: usize| {
        let (x, y) = ((c % w) as i64, (c / w) as i64);
        let mut s = 0.0;
        for v in (y - 2).max(0)..=(y + 2).min(h as i64 - 1) {
            for u in (x - 2).max(0)..=(x + 2).min(w as i64 - 1) {
                s += count[v as usize * w + u as usize];
            }
        }
        s
    };
    hit.sort_unstable();
    hit.dedup();
    let mut peaks: Vec<(usize, f32)> = hit.iter().map(|&c| (c, window(c))).collect();
    for &c in &hit {
        count[c] = 0.0;
    }
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let strongest = peaks.first().map_or(0.0, |p| p.1);
    let mut centres: Vec<(f32, f32)> = Vec::new();
    for (c, votes_near) in peaks {
        if !centres.is_empty()
            && (votes_near < SECONDARY_PEAK_FRACTION * strongest
                || votes_near < MIN_INSTANCE_CELLS as f32)
        {
            break;
        }
        let (x, y) = ((c % w) as f32, (c / w) as f32);
        let near = centres
            .iter()
            .any(|&(u, v)| (u - x).powi(2) + (v - y).powi(2) < PEAK_SEPARATION_CELLS.powi(2));
        if !near {
            centres.push((x, y));
        }
    }
    if centres.is_empty() {
        // Every vote left the image: the region is one object centred on its cells.
        let n = cells.len() as f32;
        let x = cells.iter().map(|&c| (c % w) as f32).sum::<f32>() / n;
        let y = cells.iter().map(|&c| (c / w) as f32).sum::<f32>() / n;
        centres.push((x, y));
    }
    let assignment = votes
        .iter()
        .map(|&(x, y)| {
            centres
                .iter()
                .enumerate()
                .map(|(k, &(u, v))| (k, (u - x).powi(2) + (v - y).powi(2)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0, |(k, _)| k)
        })
        .collect();
    Split {
        centres,
        assignment,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::image_with;
    use crate::inference::segmentation::matching::{mask_ious, match_to_truth};

    /// The output a perfect network gives for cell rectangles `(class, [x0, y0, x1, y1))`.
    fn perfect_cells(w: usize, h: usize, blobs: &[(usize, [usize; 4])]) -> CellOutput {
        let plane = w * h;
        let mut probabilities = vec![0.0; SEG_CLASSES * plane];
        probabilities[..plane].fill(1.0);
        let mut offsets = vec![0.0; 2 * plane];
        for &(class, [x0, y0, x1, y1]) in blobs {
            let (cx, cy) = ((x0 + x1 - 1) as f32 / 2.0, (y0 + y1 - 1) as f32 / 2.0);
            for y in y0..y1 {
                for x in x0..x1 {
                    let c = y * w + x;
                    probabilities[c] = 0.1;
                    probabilities[class * plane + c] = 0.9;
                    offsets[c] = cx - x as f32;
                    offsets[plane + c] = cy - y as f32;
                }
            }
        }
        CellOutput {
            width: w,
            height: h,
            probabilities,
            offsets,
        }
    }

    #[test]
    fn decoding_separates_touching_objects_and_keeps_their_categories() {
        // Two objects side by side, their cells touching: only the votes tell them apart.
        let cells = perfect_cells(24, 12, &[(2, [2, 2, 8, 10]), (3, [8, 3, 14, 10])]);
        let s = decode(&cells, 96, 48);
        assert_eq!(s.instances.len(), 2, "{:?}", s.instances);
        let mut categories: Vec<usize> = s.instances.iter().map(|m| m.category).collect();
        categories.sort_unstable();
        assert_eq!(categories, [1, 2]);
        // The full-resolution masks are the rectangles times the stride.
        let truth = image_with(96, 48, &[(1, 1, [8, 8, 32, 40]), (2, 2, [32, 12, 56, 40])]);
        let matched = match_to_truth(&s, &truth.instance, &[1, 2]);
        let iou = mask_ious(&s.instance, s.instances.len(), &truth.instance, &[1, 2]);
        for (t, p) in matched.iter().enumerate() {
            let p = p.unwrap_or_else(|| panic!("object {} not found", t + 1));
            assert!(iou[p][t] > 0.85, "IoU {}", iou[p][t]);
            assert_eq!(s.instances[p].category, t + 1);
            assert!(s.instances[p].score > 0.85);
        }
    }

    #[test]
    fn no_glass_and_specks_give_no_instances() {
        let s = decode(&perfect_cells(20, 10, &[]), 80, 40);
        assert!(s.instances.is_empty());
        assert!(s.instance.iter().all(|&id| id == 0));
        // Three cells (48 pixels) are below MIN_INSTANCE_CELLS.
        let s = decode(&perfect_cells(20, 10, &[(1, [4, 4, 7, 5])]), 80, 40);
        assert!(s.instances.is_empty(), "{:?}", s.instances);
    }
}
