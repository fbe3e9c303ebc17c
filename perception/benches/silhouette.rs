//! The silhouette refinement's cost per object: reading the outline of a cup seen 1 m away
//! (about 50 × 70 px) from a 640 × 480 mask, and fitting the size to it.

use clearbench_perception::data::Silhouette;
use clearbench_perception::models::PoseEstimate;
use clearbench_perception::models::refine;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

const K: [[f64; 3]; 3] = [[601.3, 0.0, 334.7], [0.0, 601.3, 248.0], [0.0, 0.0, 1.0]];
const W: usize = 640;
const H: usize = 480;

/// An upright cup (radius 4 cm, height 11 cm, base 85 % of the rim) 1 m away, seen 40° from
/// above, splatted into an instance mask point by point over its surface and lids.
fn cup() -> (Isometry3<f64>, Vec<u8>) {
    let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), -50f64.to_radians());
    let pose = Isometry3::from_parts(
        Translation3::new(0.02, 0.03, 1.0),
        UnitQuaternion::from_rotation_matrix(&tilt),
    );
    let mut mask = vec![0u8; W * H];
    let (r, h, base) = (0.04, 0.11, 0.85);
    for i in 0..=400 {
        let s = i as f64 / 400.0;
        for j in 0..720 {
            let phi = (j as f64 / 2.0).to_radians();
            for fill in [1.0, 0.66, 0.33] {
                let radius = r * (base + (1.0 - base) * s) * fill;
                let q = pose * Point3::new(radius * phi.cos(), radius * phi.sin(), (s - 0.5) * h);
                let (u, v) = (K[0][0] * q.x / q.z + K[0][2], K[1][1] * q.y / q.z + K[1][2]);
                if u >= 0.0 && v >= 0.0 && (u as usize) < W && (v as usize) < H {
                    mask[v as usize * W + u as usize] = 1;
                }
            }
        }
    }
    (pose, mask)
}

fn silhouette(c: &mut Criterion) {
    let (pose, mask) = cup();
    let region = [250, 150, 450, 350];
    let outline = Silhouette::of_mask(&mask, W, 1, region, &K);
    let start = PoseEstimate {
        category: 1,
        camera_from_object: pose,
        size_m: Vector3::new(0.096, 0.096, 0.094),
        confidence: [1.0, 1.0],
    };
    let mut group = c.benchmark_group("silhouette");
    group.bench_function("outline of a cup 1 m away, from a 640x480 mask", |b| {
        b.iter(|| Silhouette::of_mask(&mask, W, 1, region, &K))
    });
    group.bench_function("fit from a 20 % size error", |b| {
        b.iter(|| refine(&start, &outline, 0.85))
    });
    group.finish();
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, silhouette);
}
use group::benches;
criterion_main!(benches);
