//! Stage 1 on one object patch: input preparation, `F_D` and `F_SN`, on the flex CPU backend.
//! Uses the shipped weights when present (the cost is the same with fresh ones).

use std::path::PathBuf;

use burn::tensor::Device;
use clearbench_perception::inference::{Stage1, load_consistency};
use clearbench_perception::{PATCH_SIZE, Patch, PatchBox, Stage1Config, Stage1Input};
use criterion::{Criterion, criterion_group, criterion_main};

const K: [[f64; 3]; 3] = [[601.3, 0.0, 320.0], [0.0, 601.3, 240.0], [0.0, 0.0, 1.0]];

/// A patch of a cup in front of a table 0.8 m away.
fn patch() -> Patch {
    let s = PATCH_SIZE;
    let plane = s * s;
    let patch_box = PatchBox {
        u0: 280.0,
        v0: 200.0,
        side: 80.0,
    };
    let mut p = Patch {
        size: s,
        patch_box,
        object_id: 1,
        rgb: vec![0.5; 3 * plane],
        depth_raw: vec![0.8; plane],
        ray: patch_box.ray_planes(&K, s),
        mask: vec![0.0; plane],
        depth_gt: vec![0.8; plane],
        normal: vec![0.0; 3 * plane],
        silhouette: Default::default(),
    };
    for i in 0..s {
        for j in 0..s {
            if (s / 4..3 * s / 4).contains(&j) && (s / 8..7 * s / 8).contains(&i) {
                p.mask[i * s + j] = 1.0;
                p.depth_raw[i * s + j] = 0.0;
            }
        }
    }
    p
}

fn stage1(c: &mut Criterion) {
    let device = Device::flex();
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/weights/stage1");
    let stage1 = load_consistency(&shipped, &device).unwrap_or_else(|_| {
        let config = Stage1Config::standard(PATCH_SIZE);
        Stage1 {
            model: config.init(&device),
            config,
        }
    });
    let patch = patch();
    c.bench_function("stage1_one_patch", |b| {
        b.iter(|| {
            let input = Stage1Input::from_patch(&patch).map_err(|e| e.to_string());
            let out =
                input.and_then(|i| stage1.estimate(&[&i], &device).map_err(|e| e.to_string()));
            std::hint::black_box(out)
        })
    });
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, stage1);
}
use group::benches;
criterion_main!(benches);
