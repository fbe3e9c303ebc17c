//! Layer 6, evaluation: the accuracy metrics and the paper's tables — stage 1's depth and
//! normals (Table 4), stage 2's pose rates (Tables 1–3), the segmentation's mask AP.

pub mod mask_ap;
pub mod metrics;
pub mod pose;
pub mod predictions;
pub mod stage1;

pub use mask_ap::{SegScores, evaluate_segmentation, match_image, seg_scores};
pub use metrics::{DepthAccumulator, DepthMetrics, NormalAccumulator, NormalMetrics};
pub use pose::{
    PoseError, PoseEvaluation, PoseScores, box_pose_error, estimate_pose_per_category,
    evaluate_pose, evaluate_pose_per_category, evaluation_of, pose_error, score_estimates,
};
pub use predictions::{
    PREDICTIONS_FORMAT, PREDICTIONS_VERSION, PosePrediction, PredictionsFile, score_predictions,
};
pub use stage1::{Stage1Evaluation, evaluate};
