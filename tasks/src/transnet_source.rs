//! TransNet (or the baseline) as the robot's pose source: the head camera is rendered with the
//! `l515` sensor, the learned segmentation finds the objects (or their ground-truth masks
//! are used), and stage 1 and the source's stage 2 run on each.
//!
//! With predicted masks, which simulated object a predicted instance is comes from the
//! overlap of its mask with the renderer's (`match_to_truth`): the task names its target,
//! and this is how the name is found among the detections. The mask, the category and
//! everything estimated from them are the network's.
//!
//! One camera shot serves every object estimated at the same simulated instant (the target
//! and its distractors): the frame and its estimates are kept per thread until the world's
//! time moves on. The shipped weights are loaded once per thread.

use std::cell::{OnceCell, RefCell};

use clearbench_perception::segmentation::{Segmenter, match_to_truth, predicted_image};
use clearbench_perception::stage1::compute_device;
use clearbench_perception::transnet::TransNet;
use clearbench_sim::SimWorld;
use clearbench_sim::render::{CameraSpec, DepthProfile, RenderScene, render};
use nalgebra::Isometry3;

use crate::record::CAMERA_FRAME;
use crate::{
    Masks, PoseSource, TaskError, default_baseline_weights, default_pose_weights,
    default_segmentation_weights, default_stage1_weights, frame_to_image,
};

/// One object's estimate in the world, or why there is none.
type WorldEstimate = Result<(Isometry3<f64>, [f64; 3]), String>;

/// The estimates of one camera shot.
struct Shot {
    source: PoseSource,
    time_secs: f64,
    world_seed: u64,
    estimates: Vec<(String, WorldEstimate)>,
}

thread_local! {
    static TRANSNET: OnceCell<Result<TransNet, String>> = const { OnceCell::new() };
    static BASELINE: OnceCell<Result<TransNet, String>> = const { OnceCell::new() };
    static SEGMENTER: OnceCell<Result<Segmenter, String>> = const { OnceCell::new() };
    static LAST: RefCell<Option<Shot>> = const { RefCell::new(None) };
}

fn shoot(
    world: &mut SimWorld,
    source: PoseSource,
    seed: u64,
) -> Result<Vec<(String, WorldEstimate)>, TaskError> {
    let world_from_camera = world.link_pose(CAMERA_FRAME)?;
    let scene = RenderScene::from_world(world, world.seed())?;
    let frame = render(
        &scene,
        &CameraSpec::default(),
        &world_from_camera,
        DepthProfile::L515,
        seed,
    )?;
    let image = frame_to_image(&frame, 0, seed);
    let device = compute_device();
    let masks = camera_masks(source)?;
    // The image the stages see, and the simulated object each of its objects is.
    let (seen, names): (_, Vec<(u8, String)>) = match masks {
        Masks::Truth => {
            let names = image
                .meta
                .objects
                .iter()
                .map(|o| (o.id, o.instance.clone()))
                .collect();
            (image, names)
        }
        Masks::Predicted => with_segmenter(|segmenter| {
            let segmentation = segmenter.segment(&image, &device)?;
            let ids: Vec<u8> = image.meta.objects.iter().map(|o| o.id).collect();
            let names = match_to_truth(&segmentation, &image.instance, &ids)
                .into_iter()
                .zip(&image.meta.objects)
                .filter_map(|(p, o)| Some((segmentation.instances[p?].id, o.instance.clone())))
                .collect();
            Ok((predicted_image(&image, &segmentation), names))
        })?,
    };
    with_models(source, |net| {
        let results = net.estimate_image(&seen, &device, seed)?;
        Ok(results
            .into_iter()
            .filter_map(|r| {
                let (_, name) = names.iter().find(|(id, _)| *id == r.id)?;
                let estimate = r
                    .estimate
                    .map(|e| {
                        let size = e.size_m;
                        (
                            world_from_camera * e.camera_from_object,
                            [size.x, size.y, size.z],
                        )
                    })
                    .map_err(|e| e.to_string());
                Some((name.clone(), estimate))
            })
            .collect())
    })
}

/// The masks of a camera source.
fn camera_masks(source: PoseSource) -> Result<Masks, TaskError> {
    match source {
        PoseSource::Transnet { masks } | PoseSource::Baseline { masks } => Ok(masks),
        _ => Err(TaskError::Usage(format!("{source:?} uses no camera"))),
    }
}

/// Runs `f` with this thread's segmenter, loaded from the shipped weights at first use.
fn with_segmenter<T>(f: impl FnOnce(&Segmenter) -> Result<T, TaskError>) -> Result<T, TaskError> {
    SEGMENTER.with(|cell| {
        let segmenter = cell.get_or_init(|| {
            Segmenter::load(&default_segmentation_weights(), &compute_device())
                .map_err(|e| format!("segmentation weights: {e}"))
        });
        f(segmenter
            .as_ref()
            .map_err(|e| TaskError::Usage(e.clone()))?)
    })
}

/// Runs `f` with this thread's TransNet (or baseline) of `source`, loaded from the shipped
/// weights at first use.
fn with_models<T>(
    source: PoseSource,
    f: impl FnOnce(&TransNet) -> Result<T, TaskError>,
) -> Result<T, TaskError> {
    let (models, stage2) = match source {
        PoseSource::Baseline { .. } => (&BASELINE, default_baseline_weights()),
        _ => (&TRANSNET, default_pose_weights()),
    };
    models.with(|cell| {
        let net = cell.get_or_init(|| {
            TransNet::load(&default_stage1_weights(), &stage2, &compute_device())
                .map_err(|e| format!("{source:?} weights: {e}"))
        });
        f(net.as_ref().map_err(|e| TaskError::Usage(e.clone()))?)
    })
}

/// Fails when the weights a camera source needs do not load (a benchmark checks this before
/// its first episode). Other sources need none.
pub(crate) fn check_weights(source: PoseSource) -> Result<(), TaskError> {
    let Ok(masks) = camera_masks(source) else {
        return Ok(());
    };
    with_models(source, |_| Ok(()))?;
    if masks == Masks::Predicted {
        with_segmenter(|_| Ok(()))?;
    }
    Ok(())
}

/// The camera pose `source`'s estimate of `instance` (pose in the world and 3D scale) from
/// the head camera now, the sensor's noise drawn from `seed` at the first call of this instant.
pub(crate) fn transnet_estimate(
    world: &mut SimWorld,
    source: PoseSource,
    instance: &str,
    seed: u64,
) -> Result<(Isometry3<f64>, [f64; 3]), TaskError> {
    let (time_secs, world_seed) = (world.time_secs(), world.seed());
    let current = LAST.with_borrow(|last| {
        last.as_ref().is_some_and(|s| {
            s.source == source && s.time_secs == time_secs && s.world_seed == world_seed
        })
    });
    if !current {
        let estimates = shoot(world, source, seed)?;
        LAST.set(Some(Shot {
            source,
            time_secs,
            world_seed,
            estimates,
        }));
    }
    let estimate = LAST.with_borrow(|last| {
        last.as_ref()?
            .estimates
            .iter()
            .find(|(name, _)| name == instance)
            .map(|(_, e)| e.clone())
    });
    // Stage 2's decoding refuses non-finite estimates, so what comes back is usable.
    estimate
        .ok_or_else(|| {
            TaskError::Usage(format!(
                "perception: {instance} is not in view or not found by the segmentation"
            ))
        })?
        .map_err(|reason| TaskError::Usage(format!("perception: {instance}: {reason}")))
}
