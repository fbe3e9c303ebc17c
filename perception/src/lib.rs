//! TransNet perception for clearbench: segmentation, depth completion and surface normals,
//! the generalized point cloud, the Pointformer and the pose and scale decoders.
//!
//! So far: the on-disk RGB-D [`dataset`] format the models train on, the object [`patch`]es
//! of the paper's first stage (RGB, raw depth, ray direction, ground truth) and the depth and
//! normal [`metrics`] of its Table 4. The models come with the TransNet issues. Like `clearbench-robot`, this crate never depends on
//! the simulator: it would run on a real Fetch.

pub mod dataset;
mod error;
pub mod metrics;
pub mod patch;

pub use dataset::{CATEGORY_NAMES, DatasetInfo, ObjectAnnotation, Pose, RgbdImage};
pub use error::PerceptionError;
pub use metrics::{DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics};
pub use patch::{PATCH_MARGIN, PATCH_SIZE, Patch, PatchBox, ray_direction};
