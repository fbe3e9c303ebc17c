//! TransNet (or the baseline) as the robot's pose source: the head camera is rendered with the
//! `l515` sensor, and stage 1 and the method's stage 2 run on it (objects cut out by their
//! ground-truth masks until the learned segmentation exists).
//!
//! One camera shot serves every object estimated at the same simulated instant (the target
//! and its distractors): the frame and its estimates are kept per thread until the world's
//! time moves on. The shipped weights are loaded once per thread.

use std::cell::{OnceCell, RefCell};

use clearbench_perception::stage1::compute_device;
use clearbench_perception::transnet::TransNet;
use clearbench_sim::SimWorld;
use clearbench_sim::render::{CameraSpec, DepthProfile, RenderScene, render};
use nalgebra::{Isometry3, Vector3};

use crate::record::CAMERA_FRAME;
use crate::{
    TaskError, default_baseline_weights, default_pose_weights, default_stage1_weights,
    frame_to_image,
};

/// Which stage 2 estimates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Method {
    /// Pointformer on the generalized point cloud.
    Transnet,
    /// 3D-GCN on the plain point cloud.
    Baseline,
}

/// One object's estimate in the world, or why there is none.
type WorldEstimate = Result<(Isometry3<f64>, [f64; 3]), String>;

/// The estimates of one camera shot.
struct Shot {
    method: Method,
    time_secs: f64,
    world_seed: u64,
    estimates: Vec<(String, WorldEstimate)>,
}

thread_local! {
    static TRANSNET: OnceCell<Result<TransNet, String>> = const { OnceCell::new() };
    static BASELINE: OnceCell<Result<TransNet, String>> = const { OnceCell::new() };
    static LAST: RefCell<Option<Shot>> = const { RefCell::new(None) };
}

fn shoot(
    world: &mut SimWorld,
    method: Method,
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
    let (models, stage2) = match method {
        Method::Transnet => (&TRANSNET, default_pose_weights()),
        Method::Baseline => (&BASELINE, default_baseline_weights()),
    };
    models.with(|cell| {
        let net = cell.get_or_init(|| {
            TransNet::load(&default_stage1_weights(), &stage2, &device)
                .map_err(|e| format!("{method:?} weights: {e}"))
        });
        let net = net.as_ref().map_err(|e| TaskError::Usage(e.clone()))?;
        let results = net.estimate_image(&image, &device, seed)?;
        Ok(results
            .into_iter()
            .filter_map(|r| {
                let object = image.meta.objects.iter().find(|o| o.id == r.id)?;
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
                Some((object.instance.clone(), estimate))
            })
            .collect())
    })
}

/// `method`'s estimate of `instance` (pose in the world and 3D scale) from the head camera
/// now, the sensor's noise drawn from `seed` at the first call of this instant.
pub(crate) fn transnet_estimate(
    world: &mut SimWorld,
    method: Method,
    instance: &str,
    seed: u64,
) -> Result<(Isometry3<f64>, [f64; 3]), TaskError> {
    let (time_secs, world_seed) = (world.time_secs(), world.seed());
    let cached = LAST.with_borrow(|last| {
        last.as_ref()
            .filter(|s| {
                s.method == method && s.time_secs == time_secs && s.world_seed == world_seed
            })
            .map(|s| s.estimates.clone())
    });
    let estimates = match cached {
        Some(e) => e,
        None => {
            let e = shoot(world, method, seed)?;
            LAST.set(Some(Shot {
                method,
                time_secs,
                world_seed,
                estimates: e.clone(),
            }));
            e
        }
    };
    let (_, estimate) = estimates
        .into_iter()
        .find(|(name, _)| name == instance)
        .ok_or_else(|| TaskError::Usage(format!("perception: {instance} is not in view")))?;
    let (pose, size) =
        estimate.map_err(|reason| TaskError::Usage(format!("perception: {instance}: {reason}")))?;
    if !(pose.translation.vector.iter().all(|c| c.is_finite())
        && (pose.rotation * Vector3::z()).iter().all(|c| c.is_finite()))
    {
        return Err(TaskError::Usage(format!(
            "perception: {instance}: the estimate is not finite"
        )));
    }
    Ok((pose, size))
}
