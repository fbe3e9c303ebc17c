//! The step-wise environments for Python: one ([`Env`]) or a vector stepped in parallel
//! threads ([`VecEnv`]).

use clearbench_tasks::gym::{self, ControlMode, EnvOptions, EnvTask, ObsMode, StepInfo};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::convert::{info_dict, observation_dict, stacked_dict};
use crate::{parse_categories, parse_split, py_error};

/// The options of an environment of `task` from the Python keywords (`obs_mode`,
/// `control_mode`, `image_scale`, `control_hz`, `max_steps`, `points`, `split`, `episodes`,
/// `categories`); an unknown keyword is a `ValueError`.
fn options(task: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<EnvOptions> {
    let task = EnvTask::parse(task).map_err(py_error)?;
    let mut options = EnvOptions::new(task);
    let Some(kwargs) = kwargs else {
        return Ok(options);
    };
    for (key, value) in kwargs.iter() {
        let key: String = key.extract()?;
        let bad = |e: PyErr| PyValueError::new_err(format!("{key}: {}", e.value(value.py())));
        match key.as_str() {
            "obs_mode" => {
                options.obs_mode =
                    ObsMode::parse(&value.extract::<String>().map_err(bad)?).map_err(py_error)?;
            }
            "control_mode" => {
                let name = value.extract::<String>().map_err(bad)?;
                options.control_mode = ControlMode::parse(&name).map_err(py_error)?;
            }
            "image_scale" => options.image_scale = value.extract().map_err(bad)?,
            "control_hz" => options.control_hz = value.extract().map_err(bad)?,
            "max_steps" => options.max_steps = value.extract().map_err(bad)?,
            "points" => options.points = value.extract().map_err(bad)?,
            "episodes" => options.episodes = value.extract().map_err(bad)?,
            "split" => options.split = parse_split(&value.extract::<String>().map_err(bad)?)?,
            "categories" => {
                if value.is_none() {
                    continue;
                }
                let names: Vec<String> = value.extract().map_err(bad)?;
                options.categories = parse_categories(&names)?;
            }
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown keyword {key:?}: expected obs_mode, control_mode, image_scale, \
                     control_hz, max_steps, points, split, episodes or categories"
                )));
            }
        }
    }
    Ok(options)
}

/// One environment: see `clearbench_tasks::gym`.
#[pyclass(module = "clearbench._native")]
pub struct Env {
    inner: gym::Env,
    id: (usize, u64, String),
}

/// One step's outcome as Python values.
type StepTuple<'py> = (Bound<'py, PyDict>, f64, bool, bool, Bound<'py, PyDict>);

#[pymethods]
impl Env {
    /// An environment of `task` (`pick-place`, `pour` or `lift`); see [`options`] for
    /// the keywords.
    #[new]
    #[pyo3(signature = (task, **kwargs))]
    fn new(py: Python<'_>, task: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let options = options(task, kwargs)?;
        let inner = py.detach(|| gym::Env::new(options)).map_err(py_error)?;
        Ok(Self {
            inner,
            id: (0, 0, String::new()),
        })
    }

    /// Starts an episode (episode `episode` of the benchmark list of `seed`, or the next one
    /// of the current list); returns `(obs, info)`.
    #[pyo3(signature = (seed = None, episode = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        episode: Option<usize>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let inner = &mut self.inner;
        let (obs, id, info) = py
            .detach(|| -> Result<_, clearbench_tasks::TaskError> {
                let (obs, id) = inner.reset(seed, episode)?;
                let info = inner.progress()?;
                Ok((obs, id, info))
            })
            .map_err(py_error)?;
        self.id = id;
        Ok((observation_dict(py, &obs)?, info_dict(py, &info, &self.id)?))
    }

    /// Applies `action` (float64, the control mode's length) for one step; returns
    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<StepTuple<'py>> {
        let action = action.as_slice()?.to_vec();
        let inner = &mut self.inner;
        let step = py.detach(|| inner.step(&action)).map_err(py_error)?;
        Ok((
            observation_dict(py, &step.observation)?,
            step.reward,
            step.terminated,
            step.truncated,
            info_dict(py, &step.info, &self.id)?,
        ))
    }

    /// Values per action.
    #[getter]
    fn action_len(&self) -> usize {
        self.inner.options().control_mode.action_len()
    }

    /// `(height, width)` of the image observations.
    #[getter]
    fn image_shape(&self) -> (u32, u32) {
        (self.inner.camera().height_px, self.inner.camera().width_px)
    }

    /// `(lower, upper)` position limits of the 8 arm joints, torso first.
    #[getter]
    fn arm_limits(&self) -> PyResult<Vec<(f64, f64)>> {
        self.inner.arm_limits().map_err(py_error)
    }

    /// Episodes in the list.
    #[getter]
    fn list_len(&self) -> usize {
        self.inner.list_len()
    }

    /// Steps after which an episode is truncated.
    #[getter]
    fn max_steps(&self) -> usize {
        self.inner.options().max_steps
    }

    /// Steps per simulated second.
    #[getter]
    fn control_hz(&self) -> f64 {
        self.inner.options().control_hz
    }
}

/// Environments stepped together in parallel (Rayon's threads, one per core), with Gymnasium's next-step
/// autoreset: the step after an episode ends resets that environment (its action ignored).
#[pyclass(module = "clearbench._native")]
pub struct VecEnv {
    envs: Vec<gym::Env>,
    ids: Vec<(usize, u64, String)>,
    done: Vec<bool>,
}

/// One environment's part of a vector step.
struct Part {
    observation: gym::EnvObservation,
    reward: f64,
    terminated: bool,
    truncated: bool,
    info: StepInfo,
    id: Option<(usize, u64, String)>,
}

#[pymethods]
impl VecEnv {
    /// `num_envs` environments of `task`; the keywords as [`Env`]'s.
    #[new]
    #[pyo3(signature = (num_envs, task, **kwargs))]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        task: &str,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs 0: make at least one"));
        }
        let options = options(task, kwargs)?;
        let envs = py
            .detach(|| {
                (0..num_envs)
                    .map(|_| gym::Env::new(options.clone()))
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(py_error)?;
        Ok(Self {
            ids: vec![(0, 0, String::new()); num_envs],
            done: vec![false; num_envs],
            envs,
        })
    }

    /// Resets every environment: environment `k` with `seeds[k]` (or the next episode of its
    /// list); returns `(obs, infos)` stacked.
    #[pyo3(signature = (seeds = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<(Bound<'py, PyDict>, Vec<Bound<'py, PyDict>>)> {
        let n = self.envs.len();
        let seeds = seeds.unwrap_or_else(|| vec![None; n]);
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} environments",
                seeds.len()
            )));
        }
        let envs = &mut self.envs;
        let results: Vec<_> = py.detach(|| {
            envs.par_iter_mut()
                .zip(&seeds)
                .map(|(env, seed)| -> Result<_, clearbench_tasks::TaskError> {
                    let (obs, id) = env.reset(*seed, None)?;
                    Ok((obs, id, env.progress()?))
                })
                .collect()
        });
        let mut observations = Vec::with_capacity(n);
        let mut infos = Vec::with_capacity(n);
        for (k, result) in results.into_iter().enumerate() {
            let (obs, id, info) = result.map_err(py_error)?;
            self.ids[k] = id;
            self.done[k] = false;
            infos.push(info_dict(py, &info, &self.ids[k])?);
            observations.push(obs);
        }
        Ok((stacked_dict(py, &observations)?, infos))
    }

    /// Steps every environment with its row of `actions` (`[num_envs, action_len]`
    /// float64); returns `(obs, rewards, terminated, truncated, infos)`.
    #[allow(clippy::type_complexity, reason = "the Gymnasium tuple")]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyDict>,
        Vec<f64>,
        Vec<bool>,
        Vec<bool>,
        Vec<Bound<'py, PyDict>>,
    )> {
        let n = self.envs.len();
        let shape = actions.shape().to_vec();
        if shape[0] != n {
            return Err(PyValueError::new_err(format!(
                "actions of shape {shape:?} for {n} environments"
            )));
        }
        let actions = actions.as_array();
        let rows: Vec<Vec<f64>> = actions.outer_iter().map(|r| r.to_vec()).collect();
        let (envs, done) = (&mut self.envs, &self.done);
        let results: Vec<_> = py.detach(|| {
            envs.par_iter_mut()
                .zip(&rows)
                .zip(done)
                .map(
                    |((env, action), &done)| -> Result<Part, clearbench_tasks::TaskError> {
                        if done {
                            let (observation, id) = env.reset(None, None)?;
                            return Ok(Part {
                                observation,
                                reward: 0.0,
                                terminated: false,
                                truncated: false,
                                info: env.progress()?,
                                id: Some(id),
                            });
                        }
                        let s = env.step(action)?;
                        Ok(Part {
                            observation: s.observation,
                            reward: s.reward,
                            terminated: s.terminated,
                            truncated: s.truncated,
                            info: s.info,
                            id: None,
                        })
                    },
                )
                .collect()
        });
        let mut observations = Vec::with_capacity(n);
        let (mut rewards, mut terminated, mut truncated, mut infos) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (k, result) in results.into_iter().enumerate() {
            let part = result.map_err(py_error)?;
            if let Some(id) = part.id {
                self.ids[k] = id;
            }
            self.done[k] = part.terminated || part.truncated;
            rewards.push(part.reward);
            terminated.push(part.terminated);
            truncated.push(part.truncated);
            infos.push(info_dict(py, &part.info, &self.ids[k])?);
            observations.push(part.observation);
        }
        Ok((
            stacked_dict(py, &observations)?,
            rewards,
            terminated,
            truncated,
            infos,
        ))
    }

    /// Environments in the vector.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
}
