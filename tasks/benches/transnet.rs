//! TransNet inference on one head-camera frame of a table with 3 glass objects: stage 1 and
//! stage 2 on every object, ground-truth masks (`cargo bench -p clearbench-tasks --bench
//! transnet`). Rendering the frame is not measured.

use clearbench_perception::stage1::compute_device;
use clearbench_perception::transnet::TransNet;
use clearbench_sim::objects::Split;
use clearbench_sim::render::{CameraSpec, DepthProfile};
use clearbench_tasks::{
    RenderOptions, default_fetch_urdf, default_pose_weights, default_stage1_weights,
    frame_to_image, render_scene,
};
use criterion::{Criterion, criterion_group, criterion_main};

fn transnet(c: &mut Criterion) {
    let options = RenderOptions {
        urdf: default_fetch_urdf(),
        seed: 4,
        objects: 3,
        split: Split::Test,
        profile: DepthProfile::L515,
        camera: CameraSpec::default(),
    };
    let frame = match render_scene(&options) {
        Ok(f) => f,
        Err(e) => panic!("cannot render the benchmark frame: {e}"),
    };
    let image = frame_to_image(&frame, 0, 4);
    let device = compute_device();
    let net = match TransNet::load(&default_stage1_weights(), &default_pose_weights(), &device) {
        Ok(n) => n,
        Err(e) => panic!("cannot load the shipped weights: {e}"),
    };
    let visible = image
        .meta
        .objects
        .iter()
        .filter(|o| o.bbox.is_some())
        .count();
    println!("{visible} visible objects");
    let mut group = c.benchmark_group("transnet");
    group.sample_size(20);
    group.bench_function("stage 1 + stage 2, 3-object 640x480 frame, gt masks", |b| {
        b.iter(|| net.estimate_image(&image, &device, 0))
    });
    group.finish();
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, transnet);
}
use group::benches;
criterion_main!(benches);
