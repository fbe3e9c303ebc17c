//! Layer 3, the models: every network's configuration, its `forward` with the shapes of its
//! tensors documented, and the decoding of its outputs — stage 1's `F_D` and `F_SN`, stage
//! 2's Pointformer (or 3D-GCN) with its four decoders, the segmentation's U-Net and its
//! category head — and the frustum model the silhouette refinement fits to an outline.

pub mod classifier;
pub mod nets;
pub mod pose_decode;
pub mod pose_input;
pub mod pose_net;
pub mod silhouette;
pub mod stage1;

pub use classifier::{CLASSIFIER_PATCH, CLASSIFIER_WEIGHTS, CategoryNet, CategoryNetConfig};
pub use nets::{
    DepthNet, DepthNetConfig, NormalNet, NormalNetConfig, SEG_WEIGHTS, SegNet, SegNetConfig,
};
pub use pose_decode::PoseEstimate;
pub use pose_input::stack_clouds;
pub use pose_net::{
    CATEGORIES, CloudInput, Embedding, POSE_WEIGHTS, PoseInput, PoseNet, PoseNetConfig, PoseOutput,
    RESIDUAL_SCALE_M, SYMMETRIC,
};
pub use silhouette::{refine, refine_with};
pub use stage1::{Stage1Config, Stage1Model, Stage1Output};
