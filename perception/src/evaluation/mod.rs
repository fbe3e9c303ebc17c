//! Layer 6, evaluation: the accuracy metrics and the paper's tables — stage 1's depth and
//! normals (Table 4), stage 2's pose rates (Tables 1–3), the segmentation's mask AP.

pub mod mask_ap;
pub mod metrics;
pub mod pose;
pub mod stage1;

pub use mask_ap::{SegScores, evaluate_segmentation, match_image, seg_scores};
pub use metrics::{DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics};
pub use pose::{
    PoseError, PoseEvaluation, PoseScores, evaluate_pose, evaluate_pose_per_category, pose_error,
};
pub use stage1::{Stage1Evaluation, evaluate};
