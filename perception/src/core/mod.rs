//! Layer 1, shared by every other: the compute device, tensor helpers, networks' weights on
//! disk, camera and pose geometry, and the crate's error type. Nothing here knows a dataset,
//! a network or a training run.

pub mod camera;
pub mod device;
pub mod error;
pub mod pose_geometry;
pub mod tensor;
pub mod weights;

pub use device::compute_device;
pub use error::PerceptionError;
pub use pose_geometry::{OrientedBox, iou_3d, iou_3d_symmetric, orthogonalise, rotation_error_deg};
pub use tensor::{stack, to_vec};
pub use weights::{NetworkConfig, WeightsPath};
