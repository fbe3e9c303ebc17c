//! The benchmark from Python: a built-in pose source, or a Python callable in the
//! perception slot ([`PyEstimator`]).

use std::cell::RefCell;
use std::path::PathBuf;
use std::sync::Arc;

use clearbench_perception::{Detection, Observation};
use clearbench_tasks::{
    BenchOptions, BenchTask, CalibrationError, ExternalEstimator, LookOracle, Masks, PoseSource,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::convert::{detection_dict, detections_from_py, estimator_observation};
use crate::{parse_categories, parse_split, py_error};

thread_local! {
    /// The oracle's detections of the look a [`PyEstimator`] is being called on, with the
    /// image's height.
    static LOOK: RefCell<Option<(Vec<Detection>, usize)>> = const { RefCell::new(None) };
}

/// A Python callable `estimator(obs) -> list[dict]` as a pose source.
#[derive(Debug)]
struct PyEstimator {
    callable: Py<PyAny>,
    name: String,
}

impl ExternalEstimator for PyEstimator {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn detect(
        &self,
        observation: &Observation,
        look: &LookOracle,
    ) -> Result<Vec<Detection>, String> {
        let height = observation.height_px as usize;
        LOOK.with(|cell| *cell.borrow_mut() = Some((look.detections(), height)));
        let result = Python::attach(|py| -> PyResult<Vec<Detection>> {
            let obs = estimator_observation(py, observation)?;
            let returned = self.callable.bind(py).call1((obs,))?;
            detections_from_py(&returned, observation)
        });
        LOOK.with(|cell| *cell.borrow_mut() = None);
        result.map_err(|e| Python::attach(|py| describe(py, &e)))
    }
}

/// `TypeName: message` of a Python exception.
fn describe(py: Python<'_>, e: &PyErr) -> String {
    let kind = e
        .get_type(py)
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "Exception".into());
    format!("{kind}: {}", e.value(py))
}

/// The oracle's detections of the look being estimated, in the estimators' format; only
/// inside an estimator's call (a diagnostic: it reads the simulator's truth).
#[pyfunction]
pub fn oracle_detections(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    LOOK.with(|cell| {
        let look = cell.borrow();
        let Some((detections, height)) = look.as_ref() else {
            return Err(PyRuntimeError::new_err(
                "oracle_detections() is only available inside an estimator's call",
            ));
        };
        let dicts = detections
            .iter()
            .map(|d| detection_dict(py, d, *height))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, dicts)
    })
}

/// Runs the benchmark `task` (`pick-place` or `pour`) with `estimator` (`oracle`,
/// `transnet`, `baseline`, or a callable) and returns `results.json` as text.
#[pyfunction]
#[pyo3(signature = (task, estimator, episodes = 20, seed = 0, jobs = 1, out = "out/bench-python".into(),
    split = "test", objects = None, masks = "predicted", budget_secs = 60.0,
    calibration_error = (3.0, 0.3), name = None))]
#[allow(
    clippy::too_many_arguments,
    reason = "the benchmark's keywords, as the CLI's flags"
)]
pub fn bench(
    py: Python<'_>,
    task: &str,
    estimator: Bound<'_, PyAny>,
    episodes: usize,
    seed: u64,
    jobs: usize,
    out: PathBuf,
    split: &str,
    objects: Option<Vec<String>>,
    masks: &str,
    budget_secs: f64,
    calibration_error: (f64, f64),
    name: Option<String>,
) -> PyResult<String> {
    let task = match task {
        "pick-place" => BenchTask::PickPlace,
        "pour" => BenchTask::Pour,
        _ => {
            return Err(PyValueError::new_err(format!(
                "task {task:?}: expected pick-place or pour"
            )));
        }
    };
    let masks = match masks {
        "predicted" => Masks::Predicted,
        "gt" => Masks::Truth,
        _ => {
            return Err(PyValueError::new_err(format!(
                "masks {masks:?}: expected predicted or gt"
            )));
        }
    };
    let (pose_source, external): (PoseSource, Option<Arc<dyn ExternalEstimator>>) =
        if let Ok(builtin) = estimator.extract::<String>() {
            let source = match builtin.as_str() {
                "oracle" => PoseSource::Oracle,
                "transnet" => PoseSource::Transnet { masks },
                "baseline" => PoseSource::Baseline { masks },
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "estimator {builtin:?}: expected oracle, transnet, baseline or a callable"
                    )));
                }
            };
            (source, None)
        } else if estimator.is_callable() {
            let name = match name {
                Some(n) => n,
                None => estimator
                    .getattr("__name__")
                    .and_then(|n| n.extract::<String>())
                    .unwrap_or_else(|_| "python estimator".into()),
            };
            let callable = estimator.clone().unbind();
            (
                PoseSource::External,
                Some(Arc::new(PyEstimator { callable, name })),
            )
        } else {
            return Err(PyValueError::new_err(
                "estimator: expected oracle, transnet, baseline or a callable",
            ));
        };
    let split = parse_split(split)?;
    let mut options = BenchOptions::new(task);
    if let Some(names) = objects {
        options.categories = parse_categories(&names)?;
    }
    let options = BenchOptions {
        episodes,
        seed,
        jobs,
        out,
        split,
        pose_source,
        external,
        budget_secs,
        calibration_error: CalibrationError::new(calibration_error.0 / 1e3, calibration_error.1)
            .map_err(py_error)?,
        ..options
    };
    let document = py
        .detach(|| clearbench_tasks::bench(&options))
        .map_err(py_error)?;
    serde_json::to_string_pretty(&document).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}
