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
//! Stage 2 so far: the [`point_cloud`] (the generalized point cloud and `t_prior`) and the
//! [`pose_geometry`] of its decoders and metrics (axis orthogonalisation, symmetric rotation
//! error, exact 3D IoU).
//!
//! Like `clearbench-robot`, this crate never depends on the simulator: it would run on a real
//! Fetch.

pub mod dataset;
mod error;
pub mod evaluation;
pub mod losses;
pub mod metrics;
pub mod nets;
pub mod patch;
pub mod point_cloud;
pub mod pose_geometry;
pub mod stage1;
pub mod training;

pub use burn::tensor::Device;
pub use dataset::{CATEGORY_NAMES, DatasetInfo, ObjectAnnotation, Pose, RgbdImage};
pub use error::PerceptionError;
pub use metrics::{DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics};
pub use patch::{PATCH_MARGIN, PATCH_SIZE, Patch, PatchBox, ray_direction};
pub use stage1::{PatchEstimate, Stage1, Stage1Config, Stage1Input, Stage1Model, WeightsPath};
pub use training::{Sample, TrainOptions, TrainTarget};
