//! Layer 4, training: the losses, the run loop's shared parts (schedule, checkpoints, the end
//! of a run), and each network's training — stage 1's three runs, stage 2's run and its
//! calibration, the segmentation and its category head. Inference never reaches here.

pub mod calibration;
pub mod classifier;
pub mod losses;
pub mod pose;
pub mod pose_loss;
pub mod run;
pub mod segmentation;
pub mod stage1;

pub use calibration::{calibrate, calibrate_stage2, scale_priors, size_ranges};
pub use classifier::{ClassifierTrainOptions, load_classifier_samples, train_classifier};
pub use pose::{PoseStepReport, PoseTrainOptions, train_pose};
pub use pose_loss::{LossTerms, PoseTruth, pose_batch, pose_loss};
pub use run::{RunOptions, Schedule, StepReport, TrainEnd, cosine_decay};
pub use segmentation::{SegStepReport, SegTrainOptions, train_segmentation};
pub use stage1::{RunPaths, TrainOptions, TrainTarget, train};
