//! Scoring the instance segmentation: COCO-style mask AP (the mean over IoU thresholds
//! 0.50:0.05:0.95 of the 101-point interpolated precision, per category then averaged), AP50
//! and AP75, and the mean IoU of each true object with its best prediction.

use std::collections::BTreeMap;
use std::path::Path;

use burn::tensor::Device;
use serde::Serialize;

use crate::core::error::PerceptionError;
use crate::data::dataset::{CATEGORY_NAMES, DatasetInfo, RgbdImage};
use crate::data::samples::MIN_VISIBLE_PIXELS;
use crate::inference::segmentation::masks::Segmentation;
use crate::inference::segmentation::matching::mask_ious;
use crate::inference::segmentation::segmenter::Segmenter;

/// Mask AP and IoU over a dataset, percent.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegScores {
    /// COCO mask AP, the mean over IoU 0.50:0.05:0.95 and the categories.
    pub ap: f64,
    /// AP at IoU 0.5.
    pub ap50: f64,
    /// AP at IoU 0.75.
    pub ap75: f64,
    /// AP per category name.
    pub per_category_ap: BTreeMap<String, f64>,
    /// Mean over true objects of the IoU of the best-overlapping prediction (0 for none).
    pub mean_iou: f64,
    /// Share of true objects found with IoU ≥ 0.5 and the right category.
    pub recall50: f64,
    /// Share of true objects whose best-overlapping prediction has the right category.
    pub category_accuracy: f64,
    /// True objects scored (with at least [`MIN_VISIBLE_PIXELS`] pixels).
    pub objects: usize,
    /// Predicted instances.
    pub predictions: usize,
}

/// IoU thresholds of COCO's AP.
fn thresholds() -> [f64; 10] {
    std::array::from_fn(|k| 0.5 + 0.05 * k as f64)
}

/// What one image contributes to the scores.
#[derive(Clone, Debug, Default)]
pub struct ImageMatches {
    /// Per category and threshold: `(score, true positive)` of each prediction not ignored.
    detections: Vec<Vec<Vec<(f32, bool)>>>,
    /// True objects per category.
    truths: [usize; 3],
    /// Per true object: best IoU, and whether that prediction's category is right.
    best: Vec<(f64, bool)>,
    predictions: usize,
}

/// Matches `segmentation` against `image`'s true masks. True objects with fewer than
/// [`MIN_VISIBLE_PIXELS`] pixels are ignored: predictions that match one are not counted.
pub fn match_image(image: &RgbdImage, segmentation: &Segmentation) -> ImageMatches {
    let truths: Vec<(u8, usize, bool)> = image
        .meta
        .objects
        .iter()
        .filter_map(|o| {
            let c = o.category_index().ok()?;
            Some((o.id, c, o.visible_pixels >= MIN_VISIBLE_PIXELS))
        })
        .collect();
    let ids: Vec<u8> = truths.iter().map(|t| t.0).collect();
    let predicted = &segmentation.instances;
    let iou = mask_ious(
        &segmentation.instance,
        predicted.len(),
        &image.instance,
        &ids,
    );
    let mut m = ImageMatches {
        detections: vec![vec![Vec::new(); thresholds().len()]; CATEGORY_NAMES.len()],
        predictions: predicted.len(),
        ..Default::default()
    };
    for (t, &(_, c, scored)) in truths.iter().enumerate() {
        if scored {
            m.truths[c] += 1;
            let best = (0..predicted.len()).max_by(|&a, &b| iou[a][t].total_cmp(&iou[b][t]));
            m.best
                .push(best.map_or((0.0, false), |p| (iou[p][t], predicted[p].category == c)));
        }
    }
    let mut order: Vec<usize> = (0..predicted.len()).collect();
    order.sort_by(|&a, &b| predicted[b].score.total_cmp(&predicted[a].score));
    for (k, threshold) in thresholds().into_iter().enumerate() {
        let mut taken = vec![false; truths.len()];
        for &p in &order {
            let c = predicted[p].category;
            // The unmatched true object of the category with the highest IoU above threshold.
            let hit = (0..truths.len())
                .filter(|&t| truths[t].1 == c && !taken[t] && iou[p][t] >= threshold)
                .max_by(|&a, &b| iou[p][a].total_cmp(&iou[p][b]));
            match hit {
                Some(t) => {
                    taken[t] = true;
                    if truths[t].2 {
                        m.detections[c][k].push((predicted[p].score, true));
                    }
                }
                None => m.detections[c][k].push((predicted[p].score, false)),
            }
        }
    }
    m
}

/// COCO's 101-point interpolated average precision of `detections` against `truths`.
fn average_precision(mut detections: Vec<(f32, bool)>, truths: usize) -> f64 {
    if truths == 0 {
        return 0.0;
    }
    detections.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut points = Vec::with_capacity(detections.len());
    let mut tp = 0usize;
    for (k, &(_, hit)) in detections.iter().enumerate() {
        tp += usize::from(hit);
        points.push((tp as f64 / truths as f64, tp as f64 / (k + 1) as f64));
    }
    // Precision made monotone from the right.
    for k in (0..points.len().saturating_sub(1)).rev() {
        points[k].1 = points[k].1.max(points[k + 1].1);
    }
    (0..=100)
        .map(|r| {
            let recall = r as f64 / 100.0;
            points
                .iter()
                .find(|p| p.0 >= recall - 1e-12)
                .map_or(0.0, |p| p.1)
        })
        .sum::<f64>()
        / 101.0
}

/// The scores of every image's matches.
pub fn seg_scores(images: &[ImageMatches]) -> SegScores {
    let categories = CATEGORY_NAMES.len();
    let truths: Vec<usize> = (0..categories)
        .map(|c| images.iter().map(|m| m.truths[c]).sum())
        .collect();
    let present: Vec<usize> = (0..categories).filter(|&c| truths[c] > 0).collect();
    let ap_at = |c: usize, k: usize| {
        let d: Vec<(f32, bool)> = images
            .iter()
            .flat_map(|m| m.detections[c][k].iter().copied())
            .collect();
        average_precision(d, truths[c])
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let per_category: Vec<f64> = present
        .iter()
        .map(|&c| {
            mean(
                &(0..thresholds().len())
                    .map(|k| ap_at(c, k))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let at = |k: usize| mean(&present.iter().map(|&c| ap_at(c, k)).collect::<Vec<_>>());
    let best: Vec<(f64, bool)> = images.iter().flat_map(|m| m.best.iter().copied()).collect();
    let objects = best.len();
    let share = |f: &dyn Fn(&(f64, bool)) -> bool| {
        100.0 * best.iter().filter(|b| f(b)).count() as f64 / objects.max(1) as f64
    };
    SegScores {
        ap: 100.0 * mean(&per_category),
        ap50: 100.0 * at(0),
        ap75: 100.0 * at(5),
        per_category_ap: present
            .iter()
            .zip(&per_category)
            .map(|(&c, &ap)| (CATEGORY_NAMES[c].to_owned(), 100.0 * ap))
            .collect(),
        mean_iou: 100.0 * mean(&best.iter().map(|b| b.0).collect::<Vec<_>>()),
        recall50: share(&|b| b.0 >= 0.5 && b.1),
        category_accuracy: share(&|b| b.1),
        objects,
        predictions: images.iter().map(|m| m.predictions).sum(),
    }
}

/// Segments every image of the dataset at `dir` and scores the masks; `on_image` is called
/// once per image.
pub fn evaluate_segmentation(
    segmenter: &Segmenter,
    dir: &Path,
    device: &Device,
    on_image: &(dyn Fn() + Sync),
) -> Result<(DatasetInfo, SegScores), PerceptionError> {
    let info = DatasetInfo::read(dir)?;
    let mut matches = Vec::with_capacity(info.images);
    for index in 0..info.images {
        let image = RgbdImage::read(&DatasetInfo::image_dir(dir, index))?;
        let segmentation = segmenter.segment(&image, device)?;
        matches.push(match_image(&image, &segmentation));
        on_image();
    }
    Ok((info, seg_scores(&matches)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn average_precision_of_known_rankings() {
        // All hits before any miss: full precision at every recall.
        assert!(
            (average_precision(vec![(0.9, true), (0.8, true), (0.1, false)], 2) - 1.0).abs()
                < 1e-12
        );
        // A miss ranked first: precision 1/2 at recall 1/2, 2/3 at recall 1.
        let ap = average_precision(vec![(0.9, false), (0.8, true), (0.7, true)], 2);
        assert!((ap - 2.0 / 3.0).abs() < 1e-12, "{ap}");
        // One of two objects found: precision 1 up to recall 1/2 (51 of 101 points).
        let ap = average_precision(vec![(0.9, true)], 2);
        assert!((ap - 51.0 / 101.0).abs() < 1e-12, "{ap}");
        assert_eq!(average_precision(Vec::new(), 3), 0.0);
    }

    #[test]
    fn mask_ious_of_known_masks() {
        // Truth: id 5 on pixels 0..4; prediction 1 on pixels 2..6, prediction 2 on 8..10.
        let truth = [5, 5, 5, 5, 0, 0, 0, 0, 0, 0];
        let predicted = [0, 0, 1, 1, 1, 1, 0, 0, 2, 2];
        let iou = mask_ious(&predicted, 2, &truth, &[5]);
        assert!((iou[0][0] - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(iou[1][0], 0.0);
    }
}
