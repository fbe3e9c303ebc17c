//! The commands of clearbench: each wires the simulator, the robot and (later) perception.
//!
//! - [`urdf_report`]: the tree and link poses of a URDF (`clearbench urdf`).
//! - [`objects_table`], [`export_meshes`]: the transparent object library (`clearbench objects`).
//! - [`render_scene`], [`write_frame`]: one RGB-D frame of a seeded scene (`clearbench render`).
//! - [`compare_sensors`]: the depth profiles side by side on the same scenes, scored against
//!   the truth (`clearbench sensors`).
//! - [`bench()`]: the pick-and-place and pouring benchmarks (`clearbench bench pick-place|pour`);
//!   [`chart_data`] and [`draw_chart`] chart success against pose error (`bench chart`).
//! - [`generate_dataset`]: RGB-D training and test images for the perception models
//!   (`clearbench dataset`).
//! - [`train_stage1`], [`eval_depth`]: TransNet's stage 1 (depth completion and surface
//!   normals) trained and scored on those datasets (`clearbench train`, `clearbench eval-depth`).
//! - [`train_segmentation_cmd`], [`eval_segmentation`]: the learned instance masks
//!   (`clearbench train segmentation`, `clearbench eval-segmentation`).
//! - [`report()`]: every table of the README run (or reused by content hash) and written into
//!   one Markdown report (`clearbench report`).
//! - [`simulate`]: the Fetch, a table and objects stepped headless (`clearbench simulate`).
//! - [`ArmController`]: the IK driving the simulated Fetch's motors at [`CONTROL_RATE_HZ`];
//!   `clearbench demo reach` moves the gripper through targets with it.
//!
//! Errors are [`TaskError`]s caused by the user's input; the binary prints them on one line
//! and exits with code 2.

mod assets;
mod bench;
mod calibration;
mod chart;
mod control;
mod dataset_cmd;
mod demo;
mod episode;
mod error;
pub mod gym;
mod instances_chart;
mod objects_info;
mod pose_cmd;
pub mod record;
mod render_cmd;
mod report;
mod segmentation_cmd;
mod sensors_cmd;
mod simulate;
mod stage1_cmd;
mod stats;
mod urdf_info;
mod view_cmd;

pub use assets::{ASSETS_ENV, AssetsError, assets_dir};
pub use bench::{
    BenchOptions, BenchTask, CategorySummary, EpisodeResult, PLACE_TARGET_XY, Rate,
    ResultsDocument, bench, merge_results, parse_shard, results_table, run_one, speed_summary,
};
pub use calibration::CalibrationError;
pub use chart::{ChartBin, ChartData, FONT_CANDIDATES, chart_data, draw_chart};
pub use control::{ArmController, CONTROL_RATE_HZ, GripHold};
pub use dataset_cmd::{
    DatasetOptions, DatasetReport, frame_to_image, generate_dataset, render_dataset_image,
};
pub use demo::{ReachResult, demo_reach};
pub use episode::{
    EpisodeOutcome, EpisodeProfile, EpisodeRun, EpisodeSeeds, ExternalEstimator, LookOracle,
    ORACLE_MIN_PIXELS, POUR_SPHERE_RADIUS_M, POUR_SPHERES, POUR_SUCCESS_FRACTION, PoseError,
    PoseSource, TARGET_IOU, pick_and_place, pour,
};
pub use error::TaskError;
pub use instances_chart::{
    InstancePoint, draw_instance_chart, instance_points, instance_table, instances_report,
};
pub use objects_info::{export_meshes, objects_table};
pub use pose_cmd::{
    TRIALS, Trial, calibrate_silhouette, eval_pose, pose_json, pose_table, read_pose_samples,
    train_stage2, train_trial,
};
pub use render_cmd::{
    RenderOptions, frame_meta, instance_colour, render_scene, stereo_params_from_file, write_frame,
};
pub use report::{PartOutcome, ReportOptions, ReportSummary, report};
pub use segmentation_cmd::{
    Masks, default_segmentation_weights, eval_segmentation, segmentation_json, segmentation_table,
    segmentation_weights_for, train_classifier_cmd, train_segmentation_cmd,
};
pub use sensors_cmd::{
    DEPTH_BANDS_M, GlassReadings, OpaqueBand, RELATIVE_TOLERANCE, SURFACE_TOLERANCE_M, SensorStats,
    SensorsOptions, compare_sensors, sensors_table,
};
pub use simulate::{SimulateOptions, SimulateReport, default_fetch_urdf, simulate};
pub use stage1_cmd::{
    default_baseline_weights, default_pose_weights, default_stage1_weights, eval_depth,
    evaluation_json, evaluation_table, pose_weights_for, read_samples, rerun_layout,
    stage1_weights_for, train_stage1,
};
pub use urdf_info::{UrdfReport, parse_joint_values, urdf_report};
pub use view_cmd::{ReplaySummary, ViewTarget, replay_mcap, rerun_on_path};
