//! Training the segmentation's category head ([`crate::models::classifier`]) on the true
//! masks of the training set with cross-entropy, seeded and mirrored like stage 1.

use std::ops::ControlFlow;
use std::path::Path;

use burn::tensor::activation::log_softmax;
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::core::device::compute_device;
use crate::core::error::PerceptionError;
use crate::core::weights::WeightsPath;
use crate::data::dataset::CATEGORY_NAMES;
use crate::data::samples::per_object;
use crate::data::stage1_input::{DEPTH_INPUT_CHANNELS, Stage1Input};
use crate::models::classifier::{
    CLASSIFIER_PATCH, CLASSIFIER_WEIGHTS, CategoryNet, CategoryNetConfig, patch_tensor,
};
use crate::training::run::{
    Checkpoint, RunOptions, Schedule, StepReport, TrainEnd, finish_run, optimize,
};

/// Options of a training run of the head, saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassifierTrainOptions {
    /// The run: 600 steps of 32 patches at a constant rate of 1e-3, weight decay 1e-4, seed
    /// 0, a checkpoint every 200 steps.
    #[serde(flatten)]
    pub run: RunOptions,
}

impl Default for ClassifierTrainOptions {
    fn default() -> Self {
        Self {
            run: RunOptions {
                steps: 600,
                batch_size: 32,
                learning_rate: 1e-3,
                schedule: Schedule::Constant,
                weight_decay: 1e-4,
                seed: 0,
                checkpoint_every: 200,
            },
        }
    }
}

/// Every object of the dataset at `dir` as a head input with its category index.
pub fn load_classifier_samples(
    dir: &Path,
    on_image: &(dyn Fn() + Sync),
) -> Result<Vec<(Stage1Input, usize)>, PerceptionError> {
    let (_, samples, _) = per_object(dir, CLASSIFIER_PATCH, on_image, |_, o, p| {
        Ok((Stage1Input::from_patch(p)?, o.category_index()?))
    })?;
    Ok(samples)
}

/// Trains the head on `samples` into `out` (`classifier.{json,bpk,train.json}`); `progress`
/// sees every step's loss (its `loss`) and breaking from it stops after a checkpoint.
pub fn train_classifier(
    samples: &[(Stage1Input, usize)],
    options: &ClassifierTrainOptions,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(StepReport) -> ControlFlow<()>,
) -> Result<TrainEnd, PerceptionError> {
    let run = &options.run;
    if samples.is_empty() || run.batch_size == 0 || run.steps == 0 {
        return Err(PerceptionError::Invalid(
            "category head: no samples, steps or batch".into(),
        ));
    }
    let device = compute_device().autodiff();
    device.seed(run.seed);
    let config = CategoryNetConfig::new(DEPTH_INPUT_CHANNELS);
    let checkpoint = Checkpoint {
        dir: out.join(format!("{CLASSIFIER_WEIGHTS}.checkpoint")),
    };
    let resumed = checkpoint.resume(resume, options, config.init(&device), run.optimizer())?;
    let categories = CATEGORY_NAMES.len();
    let loss_at = |net: &CategoryNet, step: usize| {
        let drawn = run.mirrored_batch(samples, step, |(input, c)| (input.mirrored(), *c));
        let refs: Vec<&Stage1Input> = drawn.iter().map(|d| &d.0).collect();
        let mut one_hot = vec![0.0f32; drawn.len() * categories];
        for (k, (_, c)) in drawn.iter().enumerate() {
            one_hot[k * categories + c] = 1.0;
        }
        let truth: Tensor<2> =
            Tensor::from_data(TensorData::new(one_hot, [drawn.len(), categories]), &device);
        let logits = net.forward(patch_tensor(&refs, &device)?);
        Ok((
            (log_softmax(logits, 1) * truth).sum().neg() / drawn.len() as f32,
            (),
        ))
    };
    let report = |step, loss, ()| {
        progress(StepReport {
            step,
            steps: run.steps,
            loss,
        })
    };
    let net = match optimize(run, resumed, &checkpoint, options, loss_at, report)? {
        Ok(net) => net,
        Err(step) => return Ok(TrainEnd::Stopped { step }),
    };
    finish_run(
        WeightsPath::new(out, CLASSIFIER_WEIGHTS),
        &config,
        net,
        options,
        &checkpoint,
    )
}
