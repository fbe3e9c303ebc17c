//! One 640×480 RGB-D frame of the Fetch head view of a table with 4 objects
//! (`cargo bench -p clearbench-sim --bench render`).

use std::path::PathBuf;

use clearbench_robot::fetch::{HEAD_CAMERA_FRAME, HEAD_TILT_JOINT, TABLE_VIEW_HEAD_TILT_RAD, TUCK};
use clearbench_robot::{PackagePath, UrdfDocument};
use clearbench_sim::render::stereo::{StereoMatcher, StereoParams};
use clearbench_sim::render::{CameraSpec, DepthProfile, RenderScene, Renderer};
use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};
use criterion::{Criterion, criterion_group, criterion_main};

fn setup() -> Result<(SimWorld, nalgebra::Isometry3<f64>), Box<dyn std::error::Error>> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/fetch/fetch.urdf");
    let doc = UrdfDocument::load(&urdf, &PackagePath::default())?;
    let q0 = doc.model()?.configuration_from_named(
        TUCK.into_iter()
            .chain([(HEAD_TILT_JOINT, TABLE_VIEW_HEAD_TILT_RAD)]),
    )?;
    let objects = ["water_cup_09", "wine_cup_10", "bowl_09", "water_cup_10"]
        .map(|name| ObjectPlacement {
            instance: name.into(),
            world_from_object: None,
        })
        .to_vec();
    let spec = WorldSpec {
        robot: Some((doc, q0)),
        objects,
        ..Default::default()
    };
    let mut world = SimWorld::new(spec, 3)?;
    for _ in 0..60 {
        world.step();
    }
    let camera = world.link_pose(HEAD_CAMERA_FRAME)?;
    Ok((world, camera))
}

/// FNV-1a over a frame's images (colour, raw and true depth, ids, normals): equal digests
/// from two builds mean byte-equal frames.
fn digest(frame: &clearbench_sim::render::Frame) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    frame.rgb.iter().for_each(|p| eat(p));
    for depth in [&frame.depth_raw, &frame.depth_gt, &frame.depth_opaque] {
        depth.iter().for_each(|z| eat(&z.to_le_bytes()));
    }
    frame.instance.iter().for_each(|i| eat(&i.to_le_bytes()));
    frame.category.iter().for_each(|c| eat(&[*c]));
    frame
        .normal
        .iter()
        .flatten()
        .for_each(|n| eat(&n.to_le_bytes()));
    frame.transparent.iter().for_each(|t| eat(&[u8::from(*t)]));
    h
}

fn render_frame(c: &mut Criterion) {
    let (mut world, world_from_camera) = match setup() {
        Ok(s) => s,
        Err(e) => panic!("cannot build the benchmark world: {e}"),
    };
    let scene = match RenderScene::from_world(&mut world, 3) {
        Ok(s) => s,
        Err(e) => panic!("cannot build the benchmark scene: {e}"),
    };
    let camera = CameraSpec::default();
    // The camera's renderer, whose workspaces every frame below reuses.
    let mut renderer = Renderer::new();
    if let Ok(frame) = renderer.render(&scene, &camera, &world_from_camera, DepthProfile::L515, 3) {
        let transparent = frame.transparent.iter().filter(|&&t| t).count();
        println!(
            "{} triangles (BVH {:?}), {} rays per frame, {} transparent pixels, frame digest {:016x}",
            scene.triangle_count(),
            scene.bvh_stats(),
            frame.rays_cast,
            transparent,
            digest(&frame)
        );
    }
    let mut group = c.benchmark_group("render");
    group.sample_size(20);
    group.bench_function("640x480 rgb-d head view, 4 objects", |b| {
        b.iter(|| renderer.render(&scene, &camera, &world_from_camera, DepthProfile::L515, 3))
    });
    // A streaming camera renders into the previous frame's buffers.
    if let Ok(mut frame) =
        renderer.render(&scene, &camera, &world_from_camera, DepthProfile::L515, 3)
    {
        group.bench_function("640x480 rgb-d head view, 4 objects, reused frame", |b| {
            b.iter(|| {
                renderer.render_into(
                    &scene,
                    &camera,
                    &world_from_camera,
                    DepthProfile::L515,
                    3,
                    &mut frame,
                )
            })
        });
    }
    // What a shot in an episode adds to the frame: the scene gathered from the world.
    group.bench_function(
        "scene from the world (tessellation and BVH), 4 objects",
        |b| b.iter(|| RenderScene::from_world(&mut world, 3)),
    );
    // A camera that shoots again in the same episode moves its scene instead.
    if let Ok(mut moved) = RenderScene::from_world(&mut world, 3) {
        group.bench_function("scene moved to the world (BVH refitted), 4 objects", |b| {
            b.iter(|| moved.update_from_world(&mut world))
        });
    }
    group.bench_function("640x480 primary rays only (BVH throughput)", |b| {
        b.iter(|| clearbench_sim::render::cast_primary_rays(&scene, &camera, &world_from_camera))
    });
    group.finish();

    // The active stereo sensor: the colour pass, both 848x480 IR passes, the matching and
    // the registration; then the matcher alone on that frame's IR pair.
    let d415 = DepthProfile::D415(StereoParams::default());
    let mut group = c.benchmark_group("d415");
    group.sample_size(10);
    if let Ok(mut frame) = renderer.render(&scene, &camera, &world_from_camera, d415, 3) {
        group.bench_function("640x480 rgb + d415 depth, 4 objects, reused frame", |b| {
            b.iter(|| {
                renderer.render_into(&scene, &camera, &world_from_camera, d415, 3, &mut frame)
            })
        });
        if let Some(stereo) = &frame.stereo {
            let params = StereoParams::default();
            let size = [params.ir_width_px as usize, params.ir_height_px as usize];
            let mut matcher = StereoMatcher::default();
            let mut disparity = Vec::new();
            group.bench_function("848x480 matcher alone, 128 disparities", |b| {
                b.iter(|| {
                    matcher.disparity(
                        &stereo.left,
                        &stereo.right,
                        size,
                        &params.matcher(),
                        &mut disparity,
                    )
                })
            });
        }
    }
    group.finish();
}

#[allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]
mod group {
    use super::*;
    criterion_group!(benches, render_frame);
}
use group::benches;
criterion_main!(benches);
