//! Sufficient statistics as Python objects (docs/distributed.md): picklable, added with `+`,
//! finished by the learners' `fit_statistics`; and `reproduce` split into trials.

use crate::convert::{value_error, OrPy};
use nullspace::constraint::ConstraintStatistics;
use nullspace::experiments::registry::{self, RunOptions};
use nullspace::experiments::tables::Quiet;
use nullspace::policy::PolicyStatistics;
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Parses `text` as JSON of type `T`, a `ValueError` naming `what` otherwise.
fn from_json<T: serde::de::DeserializeOwned>(text: &str, what: &str) -> PyResult<T> {
    serde_json::from_str(text).map_err(|e| value_error(format!("not {what}: {e}")))
}

/// `v` as JSON text.
fn to_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("statistics serialise")
}

/// The sufficient statistics of a constraint fit over a chunk of samples, per constraint group
/// (``ConstraintLearner.partial_statistics``): the scatter D (and the noise metric M when S is
/// chosen) of every group, sample counts and Σ u uᵀ. ``a + b`` (or ``a.add(b)``) sums two chunks';
/// ``ConstraintLearner.fit_statistics(total)`` fits from the sum. Picklable (as JSON).
#[pyclass(module = "nullspace", name = "ConstraintStatistics")]
#[derive(Clone)]
pub struct PyConstraintStatistics(pub ConstraintStatistics);

/// The methods every statistics class has (add, `+`, samples, JSON, pickling, equality), and
/// the class's own (`$extra`).
macro_rules! statistics_methods {
    ($class:ident, $what:literal, { $($extra:tt)* }) => {
        #[pymethods]
        impl $class {
            /// add(other): add the sums of another chunk in place; returns self.
            fn add<'py>(mut slf: PyRefMut<'py, Self>, other: PyRef<'py, Self>) -> PyResult<PyRefMut<'py, Self>> {
                slf.0.add(&other.0).or_py()?;
                Ok(slf)
            }

            fn __add__(&self, other: PyRef<'_, Self>) -> PyResult<Self> {
                let mut sum = self.0.clone();
                sum.add(&other.0).or_py()?;
                Ok($class(sum))
            }

            /// Samples summed.
            #[getter]
            fn samples(&self) -> usize {
                self.0.samples()
            }

            /// to_json() -> str: the statistics as JSON text (what pickling stores).
            fn to_json(&self) -> String {
                to_json(&self.0)
            }

            /// from_json(text): statistics from ``to_json``'s text.
            #[staticmethod]
            fn from_json(text: &str) -> PyResult<Self> {
                Ok($class(from_json(text, $what)?))
            }

            fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
                let cls: Bound<'py, PyType> = slf.get_type();
                Ok((cls.getattr("from_json")?, (to_json(&slf.borrow().0),)))
            }

            fn __eq__(&self, other: PyRef<'_, Self>) -> bool {
                self.0 == other.0
            }

            $($extra)*
        }
    };
}

statistics_methods!(PyConstraintStatistics, "constraint statistics", {
    /// The group labels summed, ascending.
    #[getter]
    fn groups(&self) -> Vec<i64> {
        self.0.groups.iter().map(|g| g.label).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "ConstraintStatistics({:?}, Phi_A {}, {} samples in groups {:?})",
            self.0.kind,
            self.0.phi,
            self.0.samples(),
            self.groups()
        )
    }
});

/// The sufficient statistics of a policy fit over a chunk of samples
/// (``PolicyLearner.partial_statistics``): the normal equations of a set-up parametric model or
/// of local linear models on given fields. ``a + b`` (or ``a.add(b)``) sums two chunks';
/// ``PolicyLearner.fit_statistics(total)`` fits from the sum. Picklable (as JSON).
#[pyclass(module = "nullspace", name = "PolicyStatistics")]
#[derive(Clone)]
pub struct PyPolicyStatistics(pub PolicyStatistics);

statistics_methods!(PyPolicyStatistics, "policy statistics", {
    fn __repr__(&self) -> String {
        format!("PolicyStatistics({}, {} samples)", self.0.describe(), self.0.samples())
    }
});

/// _reproduce_trial(name, trial, seed=1) -> str: trial ``trial`` (from 0) of experiment ``name``
/// under master ``seed``, its outcome as JSON text; for ``nullspace.distributed.reproduce``.
#[pyfunction]
#[pyo3(signature = (name, trial, *, seed=1))]
pub fn _reproduce_trial(py: Python<'_>, name: &str, trial: usize, seed: u64) -> PyResult<String> {
    let experiment = registry::find(name).or_py()?;
    if trial >= nullspace::experiments::MAX_TRIALS {
        return Err(value_error(format!(
            "trial {trial} is past the last trial {}",
            nullspace::experiments::MAX_TRIALS - 1
        )));
    }
    crate::interrupt::run(py, move |_| experiment.run_trial(&RunOptions::new(seed, &Quiet), trial))?.or_py()
}

/// _reproduce_combine(name, trials, seed=1, seconds=0.0) -> dict: what ``reproduce(name,
/// trials=len(trials), seed=seed)`` returns, from the outcomes of trials 0, 1, … in order.
#[pyfunction]
#[pyo3(signature = (name, trials, *, seed=1, seconds=0.0))]
pub fn _reproduce_combine<'py>(
    py: Python<'py>,
    name: &str,
    trials: Vec<String>,
    seed: u64,
    seconds: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let experiment = registry::find(name).or_py()?;
    let report = experiment.combine(&RunOptions::new(seed, &Quiet), &trials, seconds).or_py()?;
    crate::json_to_py(py, &serde_json::to_string(&report).expect("experiment results serialise"))
}

/// _default_trials(name) -> int: the thesis' number of trials of experiment ``name``; a
/// ``ValueError`` for an unknown experiment or one that does not run trial by trial.
#[pyfunction]
pub fn _default_trials(name: &str) -> PyResult<usize> {
    let experiment = registry::find(name).or_py()?;
    if !experiment.by_trial() {
        return Err(crate::convert::to_py(experiment.not_by_trial()));
    }
    Ok(experiment.default_trials())
}
