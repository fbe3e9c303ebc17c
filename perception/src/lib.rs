//! TransNet perception for clearbench: segmentation, depth completion and surface normals,
//! the generalized point cloud, the Pointformer and the pose and scale decoders.
//!
//! The crate is in layers, one folder each, in the manner of Burn's examples (data, model,
//! training, inference). A file imports only from its own layer or the layers listed before
//! it, inference never imports training, and no two files import each other in a circle
//! (`tests/layers.rs` checks all three):
//!
//! 1. [`core`]: the compute device, tensor helpers, weights files ([`WeightsPath`]) and the
//!    check of a loaded config ([`core::NetworkConfig`]), camera and pose geometry (axis
//!    orthogonalisation, symmetric rotation error, exact 3D IoU), the error type;
//! 2. [`data`]: the on-disk RGB-D format the models train on, each object's patch (RGB, raw
//!    depth, ray direction of equation 1, truth) and its outline, stage 1's inputs, the
//!    segmentation's cells, the generalized point cloud and `t_prior`, the training samples,
//!    and the robot's interface: what a camera gives ([`Observation`]), what an estimator
//!    returns ([`Detection`]) and the [`Estimator`] trait;
//! 3. [`models`]: the networks and the decoding of their outputs — depth completion `F_D`
//!    and normal estimation `F_SN`, the Pointformer-style embedding with point pooling and
//!    the four decoders of stage 2, the segmentation's dense U-Net and its category head —
//!    and the frustum model of the silhouette refinement, clearbench's step past the paper;
//! 4. [`training`]: `L_d`, `L_s`, `L_con` and stage 2's loss, the seeded, resumable run loop
//!    and its checkpoints, and the runs of every network;
//! 5. [`inference`]: the trained networks loaded and run — stage 1, stage 2, both on one
//!    image ([`inference::TransNet`]), the segmentation and its decoding into masks, and
//!    TransNet behind the segmentation as an [`Estimator`]
//!    ([`inference::CameraEstimator`]);
//! 6. [`evaluation`]: the depth and normal accuracy of the paper's Table 4, the pose metrics
//!    of Tables 1–3, and mask AP.
//!
//! Each layer re-exports its main items for other crates
//! (`clearbench_perception::inference::TransNet`), and the most used ones are re-exported
//! here; inside the crate, files import each other by their own path.
//!
//! Like `clearbench-robot`, this crate never depends on the simulator: it would run on a real
//! Fetch.

pub mod core;
pub mod data;
pub mod evaluation;
pub mod inference;
pub mod models;
pub mod training;

pub use burn::tensor::Device;

pub use crate::core::{PerceptionError, WeightsPath, compute_device};
pub use crate::data::{
    CATEGORY_NAMES, DatasetInfo, Detection, Estimator, Mask, ObjectAnnotation, Observation,
    PATCH_MARGIN, PATCH_SIZE, Patch, PatchBox, PatchEstimate, Pose, RgbdImage, Sample, Stage1Input,
    ray_direction,
};
pub use crate::evaluation::{DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics};
pub use crate::inference::Stage1;
pub use crate::models::{Stage1Config, Stage1Model};
pub use crate::training::{TrainOptions, TrainTarget};
