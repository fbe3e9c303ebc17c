//! Stage 2's input: each generalized point cloud centred for the network, the 3D-GCN
//! neighbourhoods, and a batch of clouds stacked into a [`PoseInput`].

use burn::tensor::{Device, Tensor, TensorData};

use crate::data::point_cloud::{GeneralizedPointCloud, POINT_CHANNELS};
use crate::models::pose_net::{
    CATEGORIES, CloudInput, Embedding, PoseInput, PoseNetConfig, RESIDUAL_SCALE_M,
};

/// The network's input for one cloud: `[n, input.channels()]`, centred (see the module docs).
pub fn network_points(cloud: &GeneralizedPointCloud, input: CloudInput) -> Vec<f32> {
    if input == CloudInput::Plain {
        let prior = cloud.translation_prior_m;
        return cloud
            .points_m
            .iter()
            .flat_map(|p| (0..3).map(move |c| (p[c] - prior[c]) / RESIDUAL_SCALE_M))
            .collect();
    }
    let n = cloud.len().max(1) as f32;
    let mut mean = [0.0f32; POINT_CHANNELS];
    for point in cloud.features.chunks_exact(POINT_CHANNELS) {
        for (m, x) in mean.iter_mut().zip(point) {
            *m += x / n;
        }
    }
    let kept = input.kept();
    let mut out = Vec::with_capacity(cloud.len() * kept.len());
    let lateral = mean[6] / RESIDUAL_SCALE_M;
    for point in cloud.features.chunks_exact(POINT_CHANNELS) {
        let mut centred: [f32; POINT_CHANNELS] = [0.0; POINT_CHANNELS];
        centred.copy_from_slice(point);
        for c in 3..6 {
            centred[c] = (point[c] - mean[c]) * lateral;
        }
        centred[6] = (point[6] - mean[6]) / RESIDUAL_SCALE_M;
        out.extend(kept.iter().map(|&c| centred[c]));
    }
    out
}

/// The `k` nearest other points of every point of `cloud` (3D distance, ties by index) and
/// the unit direction to each: `(indices [n·k], directions [n·k·3])`.
pub fn neighbourhoods(cloud: &GeneralizedPointCloud, k: usize) -> (Vec<i64>, Vec<f32>) {
    let p = &cloud.points_m;
    let n = p.len();
    let mut indices = Vec::with_capacity(n * k);
    let mut directions = Vec::with_capacity(n * k * 3);
    let mut order: Vec<(f32, usize)> = Vec::with_capacity(n);
    for i in 0..n {
        order.clear();
        order.extend((0..n).filter(|&j| j != i).map(|j| {
            let d: f32 = (0..3).map(|c| (p[j][c] - p[i][c]).powi(2)).sum();
            (d, j)
        }));
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for q in 0..k {
            // Clouds of fewer than k + 1 points repeat their neighbours.
            let j = order.get(q % order.len().max(1)).map_or(i, |o| o.1);
            indices.push(j as i64);
            let d = [0, 1, 2].map(|c| p[j][c] - p[i][c]);
            let norm = d.iter().map(|x| x * x).sum::<f32>().sqrt();
            directions.extend(d.map(|x| if norm > 1e-9 { x / norm } else { 0.0 }));
        }
    }
    (indices, directions)
}

/// Stacks clouds into the network's input for `config`.
pub fn stack_clouds(
    config: &PoseNetConfig,
    clouds: &[&GeneralizedPointCloud],
    categories: &[usize],
    device: &Device,
) -> PoseInput {
    let (b, n) = (clouds.len(), clouds.first().map_or(0, |c| c.len()));
    let channels = config.input.channels();
    let mut points = Vec::with_capacity(b * n * channels);
    for cloud in clouds {
        points.extend(network_points(cloud, config.input));
    }
    let mut one_hot = vec![0.0f32; b * CATEGORIES];
    for (k, &c) in categories.iter().enumerate() {
        one_hot[k * CATEGORIES + c.min(CATEGORIES - 1)] = 1.0;
    }
    let (directions, neighbours) = if config.embedding == Embedding::Gcn {
        let k = config.neighbours.max(1);
        let mut indices = Vec::with_capacity(b * n * k);
        let mut directions = Vec::with_capacity(b * n * k * 3);
        for cloud in clouds {
            let (i, d) = neighbourhoods(cloud, k);
            indices.extend(i);
            directions.extend(d);
        }
        (
            Some(Tensor::from_data(
                TensorData::new(directions, [b, n * k, 3]),
                device,
            )),
            Some(Tensor::from_data(
                TensorData::new(indices, [b, n * k]),
                device,
            )),
        )
    } else {
        (None, None)
    };
    PoseInput {
        points: Tensor::from_data(TensorData::new(points, [b, n, channels]), device),
        category: Tensor::from_data(TensorData::new(one_hot, [b, CATEGORIES]), device),
        directions,
        neighbours,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fixtures::line_cloud;

    #[test]
    fn neighbourhoods_are_the_nearest_points_with_their_directions() {
        let (index, direction) = neighbourhoods(&line_cloud(4), 2);
        assert_eq!(index, vec![1, 2, 0, 2, 1, 3, 2, 1]);
        assert_eq!(&direction[..3], &[1.0, 0.0, 0.0]);
        assert_eq!(&direction[18..21], &[-1.0, 0.0, 0.0]);
    }

    /// The ablations' clouds drop the normal (channels 7–9) or the ray direction (3–5) of
    /// the generalized cloud and keep the rest as it is.
    #[test]
    fn ablation_inputs_drop_their_channels() {
        let mut cloud = line_cloud(3);
        for (i, x) in cloud.features.iter_mut().enumerate() {
            *x = 0.1 * (i % POINT_CHANNELS) as f32 + 0.01 * (i / POINT_CHANNELS) as f32;
        }
        let full = network_points(&cloud, CloudInput::Generalized);
        let no_normal = network_points(&cloud, CloudInput::NoNormal);
        let no_ray = network_points(&cloud, CloudInput::NoRay);
        assert_eq!((full.len(), no_normal.len(), no_ray.len()), (30, 21, 21));
        for k in 0..3 {
            let point = &full[k * 10..k * 10 + 10];
            assert_eq!(&no_normal[k * 7..k * 7 + 7], &point[..7]);
            assert_eq!(&no_ray[k * 7..k * 7 + 3], &point[..3]);
            assert_eq!(&no_ray[k * 7 + 3..k * 7 + 7], &point[6..]);
        }
        assert_eq!(CloudInput::NoRay.channels(), 7);
    }
}
