//! Predicted masks against true ones: IoUs, which true object a prediction is, and an image
//! whose annotations are the predictions.

use crate::data::dataset::{CATEGORY_NAMES, ObjectAnnotation, Pose, RgbdImage};
use crate::inference::segmentation::masks::Segmentation;

/// `image` with its instance and category masks and its object annotations replaced by
/// `segmentation`'s. A predicted object carries no pose or scale (zero and identity) and is
/// named `predicted-ID`.
pub fn predicted_image(image: &RgbdImage, segmentation: &Segmentation) -> RgbdImage {
    let category_of: Vec<u8> = std::iter::once(0)
        .chain(segmentation.instances.iter().map(|m| m.category as u8 + 1))
        .collect();
    let objects = segmentation
        .instances
        .iter()
        .map(|m| ObjectAnnotation {
            id: m.id,
            instance: format!("predicted-{}", m.id),
            category: CATEGORY_NAMES[m.category].to_owned(),
            scale: [0.0; 3],
            camera_from_object: Pose::IDENTITY,
            world_from_object: Pose::IDENTITY,
            bbox: Some(m.bbox),
            visible_pixels: m.pixels,
        })
        .collect();
    let mut meta = image.meta.clone();
    meta.objects = objects;
    RgbdImage {
        meta,
        instance: segmentation.instance.clone(),
        category: segmentation
            .instance
            .iter()
            .map(|&id| category_of.get(id as usize).copied().unwrap_or(0))
            .collect(),
        ..image.clone()
    }
}

/// Intersection over union of every pair of predicted and true instances: `iou[p][t]` for
/// predicted id `p + 1` and true id `true_ids[t]`.
pub fn mask_ious(
    predicted: &[u8],
    predicted_count: usize,
    truth: &[u8],
    true_ids: &[u8],
) -> Vec<Vec<f64>> {
    let mut index = [usize::MAX; 256];
    for (t, &id) in true_ids.iter().enumerate() {
        index[id as usize] = t;
    }
    let mut pred_area = vec![0u64; predicted_count + 1];
    let mut true_area = vec![0u64; true_ids.len()];
    let mut overlap = vec![vec![0u64; true_ids.len()]; predicted_count + 1];
    for (&p, &t) in predicted.iter().zip(truth) {
        let p = p as usize;
        let t = index[t as usize];
        if p <= predicted_count {
            pred_area[p] += 1;
        }
        if t != usize::MAX {
            true_area[t] += 1;
            if p > 0 && p <= predicted_count {
                overlap[p][t] += 1;
            }
        }
    }
    (1..=predicted_count)
        .map(|p| {
            (0..true_ids.len())
                .map(|t| {
                    let union = pred_area[p] + true_area[t] - overlap[p][t];
                    if union == 0 {
                        0.0
                    } else {
                        overlap[p][t] as f64 / union as f64
                    }
                })
                .collect()
        })
        .collect()
}

/// Mask IoU at which a prediction is taken for a true object.
pub const MATCH_IOU: f64 = 0.5;

/// Pairs true objects with predicted instances: per id of `true_ids` (in `truth`, the true
/// instance mask), the index in `segmentation.instances` of its prediction. Pairs of mask
/// IoU ≥ [`MATCH_IOU`] are taken in decreasing IoU, each side at most once; the category
/// plays no part. This says which simulated object a prediction is, nothing more.
pub fn match_to_truth(
    segmentation: &Segmentation,
    truth: &[u8],
    true_ids: &[u8],
) -> Vec<Option<usize>> {
    let predicted = segmentation.instances.len();
    let iou = mask_ious(&segmentation.instance, predicted, truth, true_ids);
    let mut pairs: Vec<(usize, usize)> = (0..predicted)
        .flat_map(|p| (0..true_ids.len()).map(move |t| (p, t)))
        .filter(|&(p, t)| iou[p][t] >= MATCH_IOU)
        .collect();
    pairs.sort_by(|a, b| iou[b.0][b.1].total_cmp(&iou[a.0][a.1]).then(a.cmp(b)));
    let mut taken = vec![false; predicted];
    let mut of_truth = vec![None; true_ids.len()];
    for (p, t) in pairs {
        if !taken[p] && of_truth[t].is_none() {
            taken[p] = true;
            of_truth[t] = Some(p);
        }
    }
    of_truth
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::image_with;
    use crate::inference::segmentation::masks::InstanceMask;

    #[test]
    fn predicted_images_carry_the_predicted_masks() {
        let image = image_with(32, 16, &[(1, 0, [0, 0, 8, 8])]);
        let segmentation = Segmentation {
            width: 32,
            instance: image.instance.clone(),
            instances: vec![InstanceMask {
                id: 1,
                category: 2,
                score: 0.7,
                pixels: 64,
                bbox: [0, 0, 7, 7],
            }],
        };
        let seen = predicted_image(&image, &segmentation);
        assert_eq!(seen.meta.objects.len(), 1);
        assert_eq!(seen.meta.objects[0].category, "wine_cup");
        assert_eq!(seen.category[0], 3);
        assert_eq!(seen.category[9], 0);
        assert_eq!(seen.rgb, image.rgb);
    }
}
