//! `clearbench._native`: the Rust side of the Python package.
//!
//! - `env`: the step-wise environments ([`clearbench_tasks::gym::Env`]) one at a time and
//!   a vector of them stepped in parallel threads;
//! - `bench`: the benchmark with a built-in pose source or a Python callable in the
//!   perception slot;
//! - `dataset`: a clearbench dataset's images as NumPy arrays;
//! - `convert`: observations and detections to and from NumPy.
//!
//! Rust works with the GIL released. Errors are Python exceptions: `ValueError` for bad
//! input, `RuntimeError` for the rest.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use clearbench_tasks::TaskError;

mod bench;
mod convert;
mod dataset;
mod env;

/// A task error as a Python exception: bad input is a `ValueError`.
pub(crate) fn py_error(e: TaskError) -> PyErr {
    match e {
        TaskError::Usage(_) | TaskError::Input(_) => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// A split by its name: `train`, `test` or `novel`.
pub(crate) fn parse_split(name: &str) -> PyResult<clearbench_sim::objects::Split> {
    use clearbench_sim::objects::Split;
    [Split::Train, Split::Test, Split::Novel]
        .into_iter()
        .find(|s| s.name() == name)
        .ok_or_else(|| {
            PyValueError::new_err(format!("split {name:?}: expected train, test or novel"))
        })
}

/// Categories by their names (`bowl`, `water_cup`, `wine_cup`).
pub(crate) fn parse_categories(
    names: &[String],
) -> PyResult<Vec<clearbench_sim::objects::Category>> {
    names
        .iter()
        .map(|n| {
            clearbench_sim::objects::Category::from_name(n).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "category {n:?}: expected bowl, water_cup or wine_cup"
                ))
            })
        })
        .collect()
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::Env>()?;
    m.add_class::<env::VecEnv>()?;
    m.add_class::<dataset::Dataset>()?;
    m.add_function(wrap_pyfunction!(bench::bench, m)?)?;
    m.add_function(wrap_pyfunction!(bench::oracle_detections, m)?)?;
    m.add(
        "CATEGORY_NAMES",
        clearbench_perception::CATEGORY_NAMES.to_vec(),
    )?;
    m.add("CONTROL_RATE_HZ", clearbench_tasks::CONTROL_RATE_HZ)?;
    Ok(())
}
