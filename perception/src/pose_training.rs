//! Training and scoring TransNet's second stage.
//!
//! - [`load_pose_samples`]: every object of a dataset with its patch (ground-truth mask, as
//!   the paper's pose experiments use), its stage-1 estimate and its true pose and scale.
//! - [`pose_loss`]: the paper's loss (equations 7–9) with its weights.
//! - [`train_pose`]: seeded AdamW runs with the paper's warm-up and late cosine annealing;
//!   every step draws fresh point samples of its objects, and the weights are checkpointed.
//! - [`evaluate_pose`]: 3D IoU at 25/50/75 % and the 5°5 cm, 10°5 cm, 10°10 cm rates per
//!   category (the paper's Tables 1–3).

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::Path;

use burn::config::Config;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::PerceptionError;
use crate::dataset::{CATEGORY_NAMES, DatasetInfo, RgbdImage};
use crate::patch::Patch;
use crate::point_cloud::GeneralizedPointCloud;
use crate::pose_geometry::{OrientedBox, iou_3d, iou_3d_symmetric, rotation_error_deg};
use crate::segmentation::{Segmentation, Segmenter, match_to_truth, predicted_image};
use crate::silhouette::{calibrate, refine_with};
use crate::stage1::{PatchEstimate, Stage1, Stage1Input, WeightsPath, to_vec};
use crate::stage2::{
    CATEGORIES, CloudInput, Embedding, PoseEstimate, PoseInput, PoseNetConfig, PoseOutput,
    RESIDUAL_SCALE_M, SYMMETRIC, Stage2, stack_clouds,
};
use crate::training::{Checkpoint, MIN_VISIBLE_PIXELS, per_object, write_options};

/// One object view for stage 2: its stage-1 input and estimate, and its truth.
#[derive(Clone, Debug)]
pub struct PoseSample {
    /// The patch made ready for stage 1.
    pub input: Stage1Input,
    /// Stage 1's completed depth and normals of the patch.
    pub estimate: PatchEstimate,
    /// Category index (0-based).
    pub category: usize,
    /// The category stage 2 is told: the true one with ground-truth masks, the
    /// segmentation's with predicted ones.
    pub seen_as: usize,
    /// Instance name.
    pub instance: String,
    /// True pose in the camera frame.
    pub camera_from_object: Isometry3<f64>,
    /// True 3D scale, m.
    pub size_m: [f64; 3],
}

/// Reads every object of the dataset at `dir` with at least [`crate::training::MIN_VISIBLE_PIXELS`], runs
/// `stage1` on their patches and returns them with the dataset's description and the number
/// of views left out. `on_image` is called once per image read.
pub fn load_pose_samples(
    dir: &Path,
    stage1: &Stage1,
    device: &Device,
    on_image: &(dyn Fn() + Sync),
) -> Result<(DatasetInfo, Vec<PoseSample>, usize), PerceptionError> {
    let (info, mut views, skipped) =
        per_object(dir, stage1.config.patch_size, on_image, |o, p| {
            let category = o.category_index()?;
            Ok(PoseSample {
                input: Stage1Input::from_patch(p)?,
                estimate: PatchEstimate {
                    depth_m: Vec::new(),
                    normals: Vec::new(),
                },
                category,
                seen_as: category,
                instance: o.instance.clone(),
                camera_from_object: o.camera_from_object.isometry(),
                size_m: o.scale,
            })
        })?;
    run_stage1(&mut views, stage1, device)?;
    Ok((info, views, skipped))
}

/// Stage 1 in batches of 64 fills in each sample's estimate.
fn run_stage1(
    samples: &mut [PoseSample],
    stage1: &Stage1,
    device: &Device,
) -> Result<(), PerceptionError> {
    for chunk in samples.chunks_mut(64) {
        let inputs: Vec<&Stage1Input> = chunk.iter().map(|v| &v.input).collect();
        let estimates = stage1.estimate(&inputs, device)?;
        for (view, estimate) in chunk.iter_mut().zip(estimates) {
            view.estimate = estimate;
        }
    }
    Ok(())
}

/// The samples of one image on predicted masks: each true object with at least
/// [`MIN_VISIBLE_PIXELS`] is paired with a prediction by [`match_to_truth`] and cut out by
/// that prediction's mask, stage 2 being told the predicted category. Returns the samples and the true objects per
/// category that found no prediction or whose patch failed.
pub fn predicted_samples(
    image: &RgbdImage,
    segmentation: &Segmentation,
    patch_size: usize,
) -> Result<(Vec<PoseSample>, [usize; CATEGORIES]), PerceptionError> {
    let truths: Vec<(&crate::dataset::ObjectAnnotation, usize)> = image
        .meta
        .objects
        .iter()
        .filter(|o| o.visible_pixels >= MIN_VISIBLE_PIXELS)
        .map(|o| Ok((o, o.category_index()?)))
        .collect::<Result<_, PerceptionError>>()?;
    let ids: Vec<u8> = truths.iter().map(|t| t.0.id).collect();
    let predicted = &segmentation.instances;
    let t_taken = match_to_truth(segmentation, &image.instance, &ids);
    let seen = predicted_image(image, segmentation);
    let mut samples = Vec::new();
    let mut missed = [0; CATEGORIES];
    for (t, (object, category)) in truths.iter().enumerate() {
        let sample = t_taken[t].ok_or(()).and_then(|p| {
            let patch = Patch::of_object(&seen, predicted[p].id, patch_size).map_err(|_| ())?;
            Ok(PoseSample {
                input: Stage1Input::from_patch(&patch).map_err(|_| ())?,
                estimate: PatchEstimate {
                    depth_m: Vec::new(),
                    normals: Vec::new(),
                },
                category: *category,
                seen_as: predicted[p].category,
                instance: object.instance.clone(),
                camera_from_object: object.camera_from_object.isometry(),
                size_m: object.scale,
            })
        });
        match sample {
            Ok(s) => samples.push(s),
            Err(()) => missed[*category] += 1,
        }
    }
    Ok((samples, missed))
}

/// [`load_pose_samples`] on predicted masks (see [`predicted_samples`]): also returns, per
/// category, the true objects left without a sample, which the evaluation counts as misses.
pub fn load_predicted_pose_samples(
    dir: &Path,
    stage1: &Stage1,
    segmenter: &Segmenter,
    device: &Device,
    on_image: &(dyn Fn() + Sync),
) -> Result<(DatasetInfo, Vec<PoseSample>, [usize; CATEGORIES]), PerceptionError> {
    let info = DatasetInfo::read(dir)?;
    let mut samples = Vec::new();
    let mut missed = [0; CATEGORIES];
    for index in 0..info.images {
        let image = RgbdImage::read(&DatasetInfo::image_dir(dir, index))?;
        let segmentation = segmenter.segment(&image, device)?;
        let (of, lost) = predicted_samples(&image, &segmentation, stage1.config.patch_size)?;
        samples.extend(of);
        for c in 0..CATEGORIES {
            missed[c] += lost[c];
        }
        on_image();
    }
    run_stage1(&mut samples, stage1, device)?;
    Ok((info, samples, missed))
}

/// The sizes of the distinct instances of `category` among `samples`, m.
fn instance_sizes(samples: &[PoseSample], category: usize) -> Vec<[f64; 3]> {
    let instances: BTreeMap<&str, [f64; 3]> = samples
        .iter()
        .filter(|s| s.category == category)
        .map(|s| (s.instance.as_str(), s.size_m))
        .collect();
    instances.into_values().collect()
}

/// `s_prior`: the mean scale of each category's distinct instances among `samples`, m
/// (zero for a category without any).
pub fn scale_priors(samples: &[PoseSample]) -> Vec<[f32; 3]> {
    (0..CATEGORIES)
        .map(|c| {
            let sizes = instance_sizes(samples, c);
            let n = sizes.len().max(1) as f64;
            [0, 1, 2].map(|a| (sizes.iter().map(|s| s[a]).sum::<f64>() / n) as f32)
        })
        .collect()
}

/// Per category, the least and greatest width and height of the training instances in
/// `samples`, `[w_min, w_max, h_min, h_max]`, m (see
/// [`PoseNetConfig::silhouette_size_range_m`]); a category without samples gets its whole
/// range open.
pub fn size_ranges(samples: &[PoseSample]) -> Vec<[f32; 4]> {
    (0..CATEGORIES)
        .map(|c| {
            let mut r = [f64::INFINITY, 0.0, f64::INFINITY, 0.0];
            for s in instance_sizes(samples, c) {
                let w = s[0].max(s[1]);
                r = [r[0].min(w), r[1].max(w), r[2].min(s[2]), r[3].max(s[2])];
            }
            if r[1] == 0.0 {
                r = [1e-3, 1e3, 1e-3, 1e3];
            }
            r.map(|x| x as f32)
        })
        .collect()
}

/// The paper's loss weights `{λ_rx, λ_rz, λ_ra, λ_t, λ_s, λ_con_x, λ_con_z}`.
pub const LOSS_WEIGHTS: [f32; 7] = [8e-4, 8e-4, 4e-4, 8e-4, 8e-4, 1e-4, 1e-4];

/// `α` of the confidence loss: the confidence learned is `exp(−α ‖â − a*‖)`.
pub const CONFIDENCE_ALPHA: f32 = 13.7;

/// The truth of a batch, as tensors.
#[derive(Clone, Debug)]
pub struct PoseTruth {
    /// `t* − t_prior`, m: `[batch, 3]`.
    pub translation_residual_m: Tensor<2>,
    /// `a*_x`: `[batch, 3]`.
    pub axis_x: Tensor<2>,
    /// `a*_z`: `[batch, 3]`.
    pub axis_z: Tensor<2>,
    /// `s* − s_prior`, m: `[batch, 3]`.
    pub scale_residual_m: Tensor<2>,
    /// 1 for objects whose x axis is defined (not symmetric): `[batch, 1]`.
    pub x_defined: Tensor<2>,
}

/// The terms of the loss, for reports.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct LossTerms {
    /// `L_t`, m.
    pub translation: f32,
    /// `L_rz`.
    pub axis_z: f32,
    /// `L_s`, m.
    pub scale: f32,
}

fn unit(a: Tensor<2>) -> Tensor<2> {
    let norm = a.clone().powf_scalar(2.0).sum_dim(1).sqrt().clamp_min(1e-6);
    a / norm
}

/// The paper's stage-2 loss `L` (equation 9) with [`LOSS_WEIGHTS`], and its main terms. The
/// x-axis terms count only for objects whose x axis is defined.
pub fn pose_loss(out: &PoseOutput, truth: &PoseTruth) -> (Tensor<1>, [Tensor<1>; 3]) {
    let r = RESIDUAL_SCALE_M;
    let l_t = (out.translation.clone() * r - truth.translation_residual_m.clone())
        .abs()
        .mean();
    let l_s = (out.scale.clone() * r - truth.scale_residual_m.clone())
        .abs()
        .mean();
    let (ax, az) = (unit(out.axis_x.clone()), unit(out.axis_z.clone()));
    // L_r = |â − a*| + 1 − ⟨â, a*⟩, per object.
    let axis_loss = |a: &Tensor<2>, truth: &Tensor<2>| {
        let l1 = (a.clone() - truth.clone()).abs().sum_dim(1);
        let cos = (a.clone() * truth.clone()).sum_dim(1);
        l1 - cos + 1.0
    };
    let defined = truth.x_defined.clone();
    let count_x = defined.clone().sum().clamp_min(1.0);
    let l_rx = (axis_loss(&ax, &truth.axis_x) * defined.clone()).sum() / count_x.clone();
    let l_rz = axis_loss(&az, &truth.axis_z).mean();
    let l_a = (ax.clone() * az.clone()).sum_dim(1).abs().mean();
    let confidence_loss = |a: &Tensor<2>, truth: &Tensor<2>, c: &Tensor<2>| {
        let distance = (a.clone() - truth.clone())
            .powf_scalar(2.0)
            .sum_dim(1)
            .sqrt()
            .detach();
        (c.clone() - (distance * -CONFIDENCE_ALPHA).exp()).abs()
    };
    let l_con_x =
        (confidence_loss(&ax, &truth.axis_x, &out.confidence_x) * defined).sum() / count_x;
    let l_con_z = confidence_loss(&az, &truth.axis_z, &out.confidence_z).mean();
    let [w_rx, w_rz, w_ra, w_t, w_s, w_cx, w_cz] = LOSS_WEIGHTS;
    let total = l_rx * w_rx
        + l_rz.clone() * w_rz
        + l_a * w_ra
        + l_t.clone() * w_t
        + l_s.clone() * w_s
        + l_con_x * w_cx
        + l_con_z * w_cz;
    (total, [l_t, l_rz, l_s])
}

/// Samples one cloud per object and stacks the network input and truth.
pub fn pose_batch(
    config: &PoseNetConfig,
    samples: &[&PoseSample],
    rng: &mut impl Rng,
    device: &Device,
) -> Result<(PoseInput, PoseTruth), PerceptionError> {
    let (priors, points) = (&config.scale_prior_m, config.points);
    let mut clouds = Vec::with_capacity(samples.len());
    for s in samples {
        clouds.push(GeneralizedPointCloud::sample(
            &s.input,
            &s.estimate,
            points,
            rng,
        )?);
    }
    let refs: Vec<&GeneralizedPointCloud> = clouds.iter().collect();
    let categories: Vec<usize> = samples.iter().map(|s| s.category).collect();
    let input = stack_clouds(config, &refs, &categories, device);
    let b = samples.len();
    let mut t = Vec::with_capacity(3 * b);
    let mut ax = Vec::with_capacity(3 * b);
    let mut az = Vec::with_capacity(3 * b);
    let mut s_res = Vec::with_capacity(3 * b);
    let mut defined = Vec::with_capacity(b);
    for (s, cloud) in samples.iter().zip(&clouds) {
        let pose = &s.camera_from_object;
        let truth_t = pose.translation.vector;
        t.extend((0..3).map(|k| truth_t[k] as f32 - cloud.translation_prior_m[k]));
        let x = pose.rotation * Vector3::x();
        let z = pose.rotation * Vector3::z();
        ax.extend(x.iter().map(|&v| v as f32));
        az.extend(z.iter().map(|&v| v as f32));
        let prior = priors.get(s.category).copied().unwrap_or([0.0; 3]);
        s_res.extend((0..3).map(|k| s.size_m[k] as f32 - prior[k]));
        defined.push(if SYMMETRIC[s.category] { 0.0 } else { 1.0 });
    }
    let t2 = |v: Vec<f32>, w: usize| Tensor::from_data(TensorData::new(v, [b, w]), device);
    Ok((
        input,
        PoseTruth {
            translation_residual_m: t2(t, 3),
            axis_x: t2(ax, 3),
            axis_z: t2(az, 3),
            scale_residual_m: t2(s_res, 3),
            x_defined: t2(defined, 1),
        },
    ))
}

/// Options of a stage-2 run, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseTrainOptions {
    /// Optimizer steps. Default 3000.
    pub steps: usize,
    /// Objects per step. Default 16.
    pub batch_size: usize,
    /// Points per cloud. Default [`crate::point_cloud::DEFAULT_POINTS`].
    pub points: usize,
    /// Peak AdamW learning rate. Default 1e-3.
    pub learning_rate: f64,
    /// Linear warm-up steps. Default 1000 (the paper's), at most a tenth of the run.
    pub warmup_steps: usize,
    /// Fraction of the run after which the rate anneals (cosine) to zero. Default 0.72
    /// (the paper's).
    pub anneal_point: f64,
    /// AdamW weight decay. Default 1e-4.
    pub weight_decay: f32,
    /// Seed of the initial weights and of every batch.
    pub seed: u64,
    /// Steps between checkpoints. Default 250.
    pub checkpoint_every: usize,
    /// Embedding of the points. Default Pointformer (TransNet).
    #[serde(default = "pointformer")]
    pub embedding: Embedding,
    /// What each point carries. Default the generalized point cloud (TransNet).
    #[serde(default = "generalized")]
    pub input: CloudInput,
}

fn pointformer() -> Embedding {
    Embedding::Pointformer
}

fn generalized() -> CloudInput {
    CloudInput::Generalized
}

impl PoseTrainOptions {
    /// The baseline (GPV-Pose-like): the same decoders on a plain point cloud with the
    /// 3D-GCN-style embedding, on 128 points (its neighbourhood convolutions cost about as
    /// much per step on 128 points as the Pointformer on 256 here).
    pub fn baseline() -> Self {
        Self {
            embedding: Embedding::Gcn,
            input: CloudInput::Plain,
            points: 128,
            ..Self::default()
        }
    }
}

impl Default for PoseTrainOptions {
    fn default() -> Self {
        Self {
            steps: 3000,
            batch_size: 16,
            points: crate::point_cloud::DEFAULT_POINTS,
            learning_rate: 1e-3,
            warmup_steps: 1000,
            anneal_point: 0.72,
            weight_decay: 1e-4,
            seed: 0,
            checkpoint_every: 250,
            embedding: Embedding::Pointformer,
            input: CloudInput::Generalized,
        }
    }
}

impl PoseTrainOptions {
    /// Linear warm-up, flat, then cosine annealing from the anneal point.
    pub fn learning_rate_at(&self, step: usize) -> f64 {
        let warmup = self.warmup_steps.min(self.steps / 10).max(1);
        if step < warmup {
            return self.learning_rate * (step + 1) as f64 / warmup as f64;
        }
        let start = (self.anneal_point * self.steps as f64) as usize;
        if step < start {
            return self.learning_rate;
        }
        let x = (step - start) as f64 / (self.steps - start).max(1) as f64;
        self.learning_rate * 0.5 * (1.0 + (std::f64::consts::PI * x).cos())
    }
}

/// The name of stage 2's weights in a folder: `pose.{json,bpk}`.
pub const POSE_WEIGHTS: &str = "pose";

/// One step's figures, for progress displays.
#[derive(Clone, Copy, Debug)]
pub struct PoseStepReport {
    /// Steps done.
    pub step: usize,
    /// Steps of the run.
    pub steps: usize,
    /// The step's weighted loss.
    pub loss: f32,
    /// Its main terms.
    pub terms: LossTerms,
}

fn scalar(t: Tensor<1>) -> f32 {
    to_vec(t).map_or(f32::NAN, |v| v.first().copied().unwrap_or(f32::NAN))
}

/// Trains stage 2 on `samples` and writes `pose.{json,bpk}` and `pose.train.json` into
/// `out`. Every `checkpoint_every` steps the weights, the optimizer's state and the step go
/// to `out/pose.checkpoint/`; with `resume`, a run continues from there. `progress` sees every step; breaking from it stops after a checkpoint.
/// Returns the weights written, or `None` when stopped.
pub fn train_pose(
    samples: &[PoseSample],
    options: &PoseTrainOptions,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(PoseStepReport) -> ControlFlow<()>,
) -> Result<Option<WeightsPath>, PerceptionError> {
    if samples.is_empty() {
        return Err(PerceptionError::Invalid("no training objects".into()));
    }
    if options.steps == 0 || options.batch_size == 0 || options.points == 0 {
        return Err(PerceptionError::Invalid(
            "steps, batch size and points must be at least 1".into(),
        ));
    }
    let device = crate::stage1::compute_device().autodiff();
    device.seed(options.seed);
    let priors = scale_priors(samples);
    let (ratios, _) = calibrate(samples, &priors);
    let config = PoseNetConfig {
        points: options.points,
        embedding: options.embedding,
        input: options.input,
        silhouette_base_ratio: Some(ratios),
        silhouette_size_range_m: Some(size_ranges(samples)),
        ..PoseNetConfig::new(priors)
    };
    let checkpoint = Checkpoint {
        dir: out.join(format!("{POSE_WEIGHTS}.checkpoint")),
    };
    let optim = AdamWConfig::new()
        .with_weight_decay(options.weight_decay)
        .init();
    let (mut model, mut optim, start) =
        checkpoint.resume(resume, options, config.init(&device), optim)?;
    for step in start..options.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(
            options.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let drawn: Vec<&PoseSample> = (0..options.batch_size)
            .map(|_| &samples[rng.random_range(0..samples.len())])
            .collect();
        let (input, truth) = pose_batch(&config, &drawn, &mut rng, &device)?;
        let out_t = model.forward(input);
        let (loss, [l_t, l_rz, l_s]) = pose_loss(&out_t, &truth);
        let value = scalar(loss.clone());
        if !value.is_finite() {
            return Err(PerceptionError::Invalid(format!(
                "step {step}: the loss is {value}; lower the learning rate"
            )));
        }
        let terms = LossTerms {
            translation: scalar(l_t),
            axis_z: scalar(l_rz),
            scale: scalar(l_s),
        };
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(options.learning_rate_at(step), model, grads);
        let done = step + 1;
        let flow = progress(PoseStepReport {
            step: done,
            steps: options.steps,
            loss: value,
            terms,
        });
        let stop = flow.is_break() && done < options.steps;
        if stop || (done % options.checkpoint_every.max(1) == 0 && done < options.steps) {
            checkpoint.write(done, options, model.clone(), &optim)?;
        }
        if stop {
            return Ok(None);
        }
    }
    let weights = WeightsPath::new(out, POSE_WEIGHTS);
    weights.save(&config, model)?;
    write_options(&out.join(format!("{POSE_WEIGHTS}.train.json")), options)?;
    checkpoint.remove()?;
    Ok(Some(weights))
}

/// Calibrates the silhouette refinement of the stage-2 weights in `dir` on `samples` (training
/// views) with [`calibrate`] and the weights' own `s_prior`, and rewrites their config (through
/// a temporary file; the weights file is not touched). Returns the ratios and their median
/// size errors per category.
pub fn calibrate_stage2(
    dir: &Path,
    samples: &[PoseSample],
) -> Result<(Vec<f32>, Vec<f64>), PerceptionError> {
    let weights = WeightsPath::new(dir, POSE_WEIGHTS);
    let path = weights.config();
    if !path.is_file() {
        return Err(PerceptionError::Io {
            path,
            source: std::io::ErrorKind::NotFound.into(),
        });
    }
    let mut config = PoseNetConfig::load(&path).map_err(|e| PerceptionError::Format {
        path: path.clone(),
        reason: format!("not a stage-2 config: {e}"),
    })?;
    let (ratios, errors) = calibrate(samples, &config.scale_prior_m);
    config.silhouette_base_ratio = Some(ratios.clone());
    config.silhouette_size_range_m = Some(size_ranges(samples));
    weights.save_config(&config)?;
    Ok((ratios, errors))
}

/// Stage-2 weights in `dir` (`pose.{json,bpk}`), for inference.
pub fn load_stage2(dir: &Path, device: &Device) -> Result<Stage2, PerceptionError> {
    let (config, model) =
        WeightsPath::new(dir, POSE_WEIGHTS).load(|c: &PoseNetConfig| c.init(device))?;
    Ok(Stage2 { config, model })
}

/// The accuracy rates of one category (or of all), percent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseScores {
    /// 3D IoU ≥ 25 %.
    #[serde(rename = "3d25")]
    pub iou25: f64,
    /// 3D IoU ≥ 50 %.
    #[serde(rename = "3d50")]
    pub iou50: f64,
    /// 3D IoU ≥ 75 %.
    #[serde(rename = "3d75")]
    pub iou75: f64,
    /// Rotation error ≤ 5° and translation error ≤ 5 cm.
    #[serde(rename = "5deg5cm")]
    pub deg5cm5: f64,
    /// ≤ 10°, ≤ 5 cm.
    #[serde(rename = "10deg5cm")]
    pub deg10cm5: f64,
    /// ≤ 10°, ≤ 10 cm.
    #[serde(rename = "10deg10cm")]
    pub deg10cm10: f64,
    /// Objects scored.
    pub count: usize,
}

/// One object's errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseError {
    /// 3D IoU of the boxes (symmetric categories turned about z first).
    pub iou: f64,
    /// Rotation error, degrees (the z axes' angle for symmetric categories).
    pub rotation_deg: f64,
    /// Translation error, m.
    pub translation_m: f64,
}

/// The errors of `estimate` against the truth of `sample`.
pub fn pose_error(estimate: &PoseEstimate, sample: &PoseSample) -> PoseError {
    let symmetric = SYMMETRIC[sample.category];
    let est = OrientedBox {
        world_from_box: estimate.camera_from_object,
        size_m: estimate.size_m,
    };
    let truth = OrientedBox {
        world_from_box: sample.camera_from_object,
        size_m: Vector3::from(sample.size_m),
    };
    PoseError {
        iou: if symmetric {
            iou_3d_symmetric(&est, &truth)
        } else {
            iou_3d(&est, &truth)
        },
        rotation_deg: rotation_error_deg(
            &estimate.camera_from_object.rotation,
            &sample.camera_from_object.rotation,
            symmetric,
        ),
        translation_m: (estimate.camera_from_object.translation.vector
            - sample.camera_from_object.translation.vector)
            .norm(),
    }
}

impl PoseScores {
    /// The rates over `errors`; an object without an estimate counts as a miss.
    pub fn of(errors: &[Option<PoseError>]) -> Self {
        let n = errors.len();
        let rate = |f: &dyn Fn(&PoseError) -> bool| {
            100.0 * errors.iter().flatten().filter(|e| f(e)).count() as f64 / n.max(1) as f64
        };
        Self {
            iou25: rate(&|e| e.iou >= 0.25),
            iou50: rate(&|e| e.iou >= 0.5),
            iou75: rate(&|e| e.iou >= 0.75),
            deg5cm5: rate(&|e| e.rotation_deg <= 5.0 && e.translation_m <= 0.05),
            deg10cm5: rate(&|e| e.rotation_deg <= 10.0 && e.translation_m <= 0.05),
            deg10cm10: rate(&|e| e.rotation_deg <= 10.0 && e.translation_m <= 0.10),
            count: n,
        }
    }
}

/// Scores of a method on a dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseEvaluation {
    /// Per category name, in [`CATEGORY_NAMES`] order (categories without objects left out).
    pub per_category: BTreeMap<String, PoseScores>,
    /// The mean of the categories' rates; `count` is every object.
    pub mean: PoseScores,
    /// Objects without an estimate, with the reason of the first.
    pub failures: usize,
    /// Median translation error, m.
    pub median_translation_m: f64,
    /// Median rotation error, degrees.
    pub median_rotation_deg: f64,
}

/// Scores `stage2` on `samples` (one seeded point sample per object), its estimates refined
/// by their silhouettes where its config is calibrated for it.
pub fn evaluate_pose(
    stage2: &Stage2,
    samples: &[PoseSample],
    seed: u64,
    device: &Device,
) -> Result<PoseEvaluation, PerceptionError> {
    evaluate_pose_per_category(&|_| stage2, samples, &[0; CATEGORIES], true, seed, device)
}

/// [`evaluate_pose`] with one model per category: `stage2_of(category)` estimates the
/// objects seen as that category (the paper's ablation trial 6). The models share their
/// point count. `missed[c]` true objects of category `c` without a sample (not found by the
/// segmentation) count as objects without an estimate. With `refine`, the estimates are
/// refined by their silhouettes ([`crate::silhouette::refine_with`]) where the model's config
/// is calibrated for it.
pub fn evaluate_pose_per_category<'a>(
    stage2_of: &dyn Fn(usize) -> &'a Stage2,
    samples: &[PoseSample],
    missed: &[usize; CATEGORIES],
    refine: bool,
    seed: u64,
    device: &Device,
) -> Result<PoseEvaluation, PerceptionError> {
    let points = stage2_of(0).config.points;
    let mut errors: Vec<Option<PoseError>> = Vec::with_capacity(samples.len());
    for (k, chunk) in samples.chunks(64).enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ k as u64);
        let mut clouds = Vec::new();
        let mut index = Vec::new();
        for (j, s) in chunk.iter().enumerate() {
            if let Ok(cloud) =
                GeneralizedPointCloud::sample(&s.input, &s.estimate, points, &mut rng)
            {
                clouds.push(cloud);
                index.push(j);
            }
        }
        let mut chunk_errors = vec![None; chunk.len()];
        for category in 0..CATEGORIES {
            let of: Vec<usize> = (0..index.len())
                .filter(|&i| chunk[index[i]].seen_as == category)
                .collect();
            if of.is_empty() {
                continue;
            }
            let refs: Vec<&GeneralizedPointCloud> = of.iter().map(|&i| &clouds[i]).collect();
            let model = stage2_of(category);
            let estimates = model.estimate(&refs, &vec![category; of.len()], device)?;
            for (&i, estimate) in of.iter().zip(estimates) {
                if let Ok(e) = estimate {
                    let sample = &chunk[index[i]];
                    let e = if refine {
                        refine_with(&model.config, e, &sample.input.silhouette)
                    } else {
                        e
                    };
                    chunk_errors[index[i]] = Some(pose_error(&e, sample));
                }
            }
        }
        errors.extend(chunk_errors);
    }
    let mut per_category = BTreeMap::new();
    let mut sums = PoseScores::default();
    let mut categories = 0;
    for (c, name) in CATEGORY_NAMES.iter().enumerate() {
        let of: Vec<Option<PoseError>> = samples
            .iter()
            .zip(&errors)
            .filter(|(s, _)| s.category == c)
            .map(|(_, e)| *e)
            .chain(std::iter::repeat_n(None, missed[c]))
            .collect();
        if of.is_empty() {
            continue;
        }
        let scores = PoseScores::of(&of);
        sums.iou25 += scores.iou25;
        sums.iou50 += scores.iou50;
        sums.iou75 += scores.iou75;
        sums.deg5cm5 += scores.deg5cm5;
        sums.deg10cm5 += scores.deg10cm5;
        sums.deg10cm10 += scores.deg10cm10;
        categories += 1;
        per_category.insert((*name).to_owned(), scores);
    }
    let k = categories.max(1) as f64;
    let mean = PoseScores {
        iou25: sums.iou25 / k,
        iou50: sums.iou50 / k,
        iou75: sums.iou75 / k,
        deg5cm5: sums.deg5cm5 / k,
        deg10cm5: sums.deg10cm5 / k,
        deg10cm10: sums.deg10cm10 / k,
        count: samples.len() + missed.iter().sum::<usize>(),
    };
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    Ok(PoseEvaluation {
        per_category,
        mean,
        failures: errors.iter().filter(|e| e.is_none()).count() + missed.iter().sum::<usize>(),
        median_translation_m: median(errors.iter().flatten().map(|e| e.translation_m).collect()),
        median_rotation_deg: median(errors.iter().flatten().map(|e| e.rotation_deg).collect()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learning_rate_warms_up_then_anneals_late() {
        let o = PoseTrainOptions {
            steps: 1000,
            warmup_steps: 1000,
            ..Default::default()
        };
        // Warm-up is capped at a tenth of the run.
        assert!((o.learning_rate_at(0) - 1e-5).abs() < 1e-12);
        assert!((o.learning_rate_at(99) - 1e-3).abs() < 1e-12);
        assert!((o.learning_rate_at(500) - 1e-3).abs() < 1e-12);
        assert!((o.learning_rate_at(720) - 1e-3).abs() < 1e-12);
        assert!(o.learning_rate_at(860) < 0.6e-3 && o.learning_rate_at(860) > 0.4e-3);
        assert!(o.learning_rate_at(999) < 1e-6);
    }

    #[test]
    fn scores_count_missing_estimates_as_misses() {
        let good = PoseError {
            iou: 0.8,
            rotation_deg: 3.0,
            translation_m: 0.01,
        };
        let fair = PoseError {
            iou: 0.4,
            rotation_deg: 8.0,
            translation_m: 0.07,
        };
        let s = PoseScores::of(&[Some(good), Some(fair), None, Some(good)]);
        assert_eq!(s.count, 4);
        assert!((s.iou25 - 75.0).abs() < 1e-9);
        assert!((s.iou50 - 50.0).abs() < 1e-9);
        assert!((s.iou75 - 50.0).abs() < 1e-9);
        assert!((s.deg5cm5 - 50.0).abs() < 1e-9);
        assert!((s.deg10cm5 - 50.0).abs() < 1e-9);
        assert!((s.deg10cm10 - 75.0).abs() < 1e-9);
    }
}
