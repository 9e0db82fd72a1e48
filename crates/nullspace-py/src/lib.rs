//! `nullspace._core`: the compiled half of the Python package `nullspace` (pyo3 + numpy), numpy
//! in, numpy out; the pure-Python half is `python/nullspace/`. Every number comes from the Rust
//! library; this crate only converts arrays, releases the GIL around long work and turns the
//! library's errors into `ValueError`s.

mod bundle;
mod constraint;
mod convert;
mod data;
mod interrupt;
mod policy;
mod robot;
mod statistics;

use ::nullspace::experiments::registry::{self, ConstraintTrials, RunOptions};
use ::nullspace::experiments::tables::Progress;
use convert::OrPy;
use pyo3::prelude::*;

/// Parses JSON text into Python objects with the standard `json` module.
pub(crate) fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Progress of a table experiment: every tick is a point where Ctrl-C can stop it.
struct Ticks<'a>(&'a interrupt::Cancel);

impl Progress for Ticks<'_> {
    fn inc(&self, _n: u64) {
        self.0.tick();
    }
}

/// Reproduce one of the thesis' experiments (as ``nullspace reproduce NAME --json FILE``).
///
/// Parameters
/// ----------
/// name : str
///     An experiment of the registry: fig-3.6, fig-3.8, table-3.1, table-3.2 or table-3.3.
/// trials : int, optional
///     Number of trials (default: the thesis' number for the experiment).
/// seed : int
///     Master seed; every trial derives its own stream from it. Default 1.
/// policy_trials, baseline_trials, baseline_samples : int, optional
///     fig-3.6 only, as the CLI's options (defaults 10, 1, 2400).
///
/// Returns
/// -------
/// dict
///     What ``--json`` writes (without ``command``): the result rows (``["rows"]``, mean ± std per
///     method and setting) with the trial count, timings and, for the policy experiments, model
///     counts and coverage; ``version``; ``thesis`` and ``ours``, lists of labelled values
///     ``{"method", "metric", "mean", "std"}``; and ``note``, what differs from the thesis and why.
#[pyfunction]
#[pyo3(signature = (name, *, trials=None, seed=1, policy_trials=None, baseline_trials=None, baseline_samples=None))]
fn reproduce<'py>(
    py: Python<'py>,
    name: &str,
    trials: Option<usize>,
    seed: u64,
    policy_trials: Option<usize>,
    baseline_trials: Option<usize>,
    baseline_samples: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    if name != "fig-3.6" && (policy_trials.is_some() || baseline_trials.is_some() || baseline_samples.is_some()) {
        return Err(convert::value_error("policy_trials, baseline_trials and baseline_samples are options of fig-3.6"));
    }
    let experiment = registry::find(name).or_py()?;
    let constraint = ConstraintTrials { policy_trials, baseline_trials, baseline_samples };
    let text = interrupt::run(py, move |c| {
        let o = RunOptions { trials, seed, constraint, progress: &Ticks(c), memo: None };
        experiment.run(&o).map(|r| to_json(&r))
    })?
    .or_py()?;
    json_to_py(py, &text)
}

fn to_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("experiment results serialise")
}

/// The compiled core of the `nullspace` package (`nullspace._core`). Import `nullspace`, the
/// pure-Python package that re-exports these names with its own documentation.
#[pymodule]
#[pyo3(name = "_core")]
fn nullspace_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(data::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(data::load, m)?)?;
    m.add_function(wrap_pyfunction!(data::save, m)?)?;
    m.add_function(wrap_pyfunction!(bundle::learn, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_class::<constraint::ConstraintLearner>()?;
    m.add_class::<policy::PolicyLearner>()?;
    m.add_class::<bundle::Bundle>()?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<statistics::PyConstraintStatistics>()?;
    m.add_class::<statistics::PyPolicyStatistics>()?;
    m.add_function(wrap_pyfunction!(statistics::_reproduce_trial, m)?)?;
    m.add_function(wrap_pyfunction!(statistics::_reproduce_combine, m)?)?;
    m.add_function(wrap_pyfunction!(statistics::_default_trials, m)?)?;
    Ok(())
}
