//! TransNet perception for clearbench: segmentation, depth completion and surface normals,
//! the generalized point cloud, the Pointformer and the pose and scale decoders.
//!
//! Stage 1 so far, in pipeline order:
//! - [`dataset`]: the on-disk RGB-D format the models train on;
//! - [`patch`]: each object's patch (RGB, raw depth, ray direction of equation 1, truth);
//! - [`nets`] and [`stage1`]: depth completion `F_D` and normal estimation `F_SN` in Burn,
//!   their inputs and weights files;
//! - [`losses`] and [`training`]: `L_d`, `L_s`, `L_con` and the three training runs;
//! - [`metrics`] and [`evaluation`]: the depth and normal accuracy of the paper's Table 4.
//!
//! Stage 2:
//! - [`point_cloud`]: the generalized point cloud and `t_prior`;
//! - [`stage2`]: the Pointformer-style embedding, point pooling and the four decoders;
//! - [`pose_geometry`]: axis orthogonalisation, symmetric rotation error, exact 3D IoU;
//! - [`pose_training`]: the paper's loss, training runs and the pose metrics of Tables 1–3;
//! - [`transnet`]: both stages on one image.
//!
//! Segmentation, which finds the objects the stages estimate:
//! - [`segmentation`]: a dense instance network on the whole RGB-D image (class logits and
//!   centre offsets per cell), its decoding into masks and the masks' IoUs;
//! - [`classifier`]: the category head on each found object's patch;
//! - [`segmentation_training`]: its truth, loss and training run, and mask AP.
//!
//! The robot's interface: [`observation`] defines what a camera gives ([`Observation`]),
//! what an estimator returns ([`Detection`]) and the [`Estimator`] trait;
//! [`camera_estimator`] is TransNet behind the segmentation as one.
//!
//! Like `clearbench-robot`, this crate never depends on the simulator: it would run on a real
//! Fetch.

pub mod camera_estimator;
pub mod classifier;
pub mod dataset;
mod error;
pub mod evaluation;
pub mod losses;
pub mod metrics;
pub mod nets;
pub mod observation;
pub mod patch;
pub mod point_cloud;
pub mod pose_geometry;
pub mod pose_training;
pub mod segmentation;
pub mod segmentation_training;
pub mod silhouette;
pub mod stage1;
pub mod stage2;
pub mod training;
pub mod transnet;

pub use burn::tensor::Device;
pub use dataset::{CATEGORY_NAMES, DatasetInfo, ObjectAnnotation, Pose, RgbdImage};
pub use error::PerceptionError;
pub use metrics::{DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics};
pub use observation::{Detection, Estimator, Mask, Observation};
pub use patch::{PATCH_MARGIN, PATCH_SIZE, Patch, PatchBox, ray_direction};
pub use stage1::{PatchEstimate, Stage1, Stage1Config, Stage1Input, Stage1Model, WeightsPath};
pub use training::{Sample, TrainOptions, TrainTarget};
