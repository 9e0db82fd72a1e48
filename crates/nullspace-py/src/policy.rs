//! `PolicyLearner`: the unconstrained policy π̃ as local linear models, as
//! `nullspace learn-policy`.

use crate::constraint::{constraint_data, ConstraintLearner};
use crate::convert::{array, dataset, matrix, stack, to_py, value_error, OrPy};
use nalgebra::DMatrix;
use nullspace::constraint::ConstraintModel;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::{
    FieldOptions, LocalLinearPolicy, Method, PolicyLearner as Learner, ReceptiveFields, Solver, Weighting,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Learn the unconstrained policy π̃ from constrained demonstrations (LWCP, LWCC or DPL).
///
/// Fits local linear models π_m(x) = B_m (x, 1) on Gaussian receptive fields
/// w_m(x) = exp(−‖x − c_m‖²/(2 var)) and predicts π̃(x) = Σ w_m B_m x̄ / Σ w_m (thesis eq. 2.18).
/// Fields are placed by k-means followed by the coverage rule (every training state has a weight
/// ≥ 0.7 in some field), with var = σ(X)/s; or given as ``centres`` and ``var``. The same learner
/// as ``nullspace learn-policy``, the same JSON policy file.
///
/// Parameters
/// ----------
/// objective : str
///     "lwcp" (constrained policy learning with the projections Ñ, eq. 3.11; default), "lwcc"
///     (constraint-consistent learning, eq. 2.14) or "dpl" (direct regression of U, eq. 2.8).
/// model : str
///     Policy model class: "local" (local linear models on receptive fields, the thesis'; the
///     only class in this version; the CLI's --model).
/// scale : float
///     Scale factor s of the field width var = σ(X)/s (eq. 3.28); larger s, thinner fields and
///     more models. Thesis: 1 (Table 3.1), 25 (Table 3.2), 9 (Table 3.3). Default 1.
/// centres : ndarray M×P, optional
///     Field centres instead of k-means; needs ``var``.
/// var : float, optional
///     Field variance with ``centres``.
/// normalised_weights : bool
///     Normalise each sample's weights across models when fitting (as the MATLAB CCL toolbox).
/// initial_centres : int, optional
///     Number of k-means centres to start from (default: half a greedy cover of the data).
/// min_weight : float
///     Samples weighing less than this in a model are left out of its fit. Default 1e-4.
/// rtol : float
///     Relative eigenvalue cut-off of each model's pseudo-inverse solve. Default 1e-3.
/// ridge : float, optional
///     Instead of the pseudo-inverse, a Cholesky solve of (H + ridge·tr(H)/dim·I) b = g.
/// seed : int
///     Seed of the k-means draws. Default 0.
///
/// Attributes (after ``fit`` or ``load``)
/// --------------------------------------
/// n_models_ : int — number of local models.  centres_ : ndarray M×P.  var_ : float.
#[pyclass(module = "nullspace")]
#[derive(Clone)]
pub struct PolicyLearner {
    objective: String,
    model: String,
    scale: f64,
    centres: Option<Vec<f64>>,
    var: Option<f64>,
    normalised_weights: bool,
    initial_centres: Option<usize>,
    min_weight: f64,
    rtol: f64,
    ridge: Option<f64>,
    seed: u64,
    /// The fitted policy.
    pub policy: Option<LocalLinearPolicy>,
}

impl PolicyLearner {
    /// A learner holding an already fitted `policy` (from a file or a bundle).
    pub fn fitted(policy: LocalLinearPolicy) -> Self {
        PolicyLearner {
            objective: policy.method.name().into(),
            normalised_weights: policy.fields.weighting == Weighting::Normalised,
            policy: Some(policy),
            ..PolicyLearner::with_defaults()
        }
    }

    fn with_defaults() -> Self {
        PolicyLearner {
            objective: "lwcp".into(),
            model: "local".into(),
            scale: 1.0,
            centres: None,
            var: None,
            normalised_weights: false,
            initial_centres: None,
            min_weight: 1e-4,
            rtol: 1e-3,
            ridge: None,
            seed: 0,
            policy: None,
        }
    }

    /// The fitted policy, or a `ValueError` naming what to call first.
    pub fn policy(&self) -> PyResult<&LocalLinearPolicy> {
        self.policy
            .as_ref()
            .ok_or_else(|| value_error("this PolicyLearner is not fitted yet: call fit(X, U, ...) first"))
    }

    /// The library's learner for these hyper-parameters and states of dimension `p`.
    fn learner(&self, p: usize) -> nullspace::Result<Learner> {
        let method = Method::parse(&self.objective)?;
        let weighting = if self.normalised_weights { Weighting::Normalised } else { Weighting::Gaussian };
        let solver = match self.ridge {
            Some(lambda) => Solver::Ridge { lambda },
            None => Solver::Pinv { rtol: self.rtol },
        };
        let learner = Learner::new(method).min_weight(self.min_weight).solver(solver);
        Ok(match (&self.centres, self.var) {
            (Some(c), Some(v)) => learner.fields(ReceptiveFields::new(p, c.clone(), v, weighting)?),
            _ => learner.field_options(FieldOptions {
                scale: self.scale,
                initial_centres: self.initial_centres,
                seed: self.seed,
                weighting,
                ..Default::default()
            }),
        })
    }
}

/// `π̃` at the states `x` (`N×P`, or one state of `P` values) as numpy.
pub fn predict_states<'py>(
    py: Python<'py>,
    policy: &LocalLinearPolicy,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (shape, v) = crate::convert::floats(x, "X")?;
    let p = policy.p();
    let n = match *shape.as_slice() {
        [m] if m == p => None,
        [n, c] if c == p => Some(n),
        _ => {
            return Err(value_error(format!(
                "X has shape {shape:?} but the policy takes states of P = {p} (an N×{p} array, or one state of {p})"
            )))
        }
    };
    let x = v.as_slice();
    let pi = match n {
        // One state (a control loop): the library's single-state evaluation of eq. 2.18, which
        // reads the centres in place; equal to the batch path to rounding. Non-finite input or
        // output goes through the checked batch path for its error.
        None if x.iter().all(|v| v.is_finite()) => {
            let pi = policy.predict(x);
            match pi.iter().all(|v| v.is_finite()) {
                true => Ok(pi.as_slice().to_vec()),
                false => policy.predict_all(x),
            }
        }
        // A few states are cheaper than releasing the GIL.
        _ if x.len() <= 64 * p => policy.predict_all(x),
        _ => py.detach(|| policy.predict_all(x)),
    }
    .or_py()?;
    match n {
        None => array(py, pi, &[policy.q]),
        Some(n) => array(py, pi, &[n, policy.q]),
    }
}

#[pymethods]
impl PolicyLearner {
    #[new]
    #[pyo3(signature = (objective="lwcp", *, model="local", scale=1.0, centres=None, var=None, normalised_weights=false, initial_centres=None, min_weight=1e-4, rtol=1e-3, ridge=None, seed=0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        objective: &str,
        model: &str,
        scale: f64,
        centres: Option<&Bound<'_, PyAny>>,
        var: Option<f64>,
        normalised_weights: bool,
        initial_centres: Option<usize>,
        min_weight: f64,
        rtol: f64,
        ridge: Option<f64>,
        seed: u64,
    ) -> PyResult<Self> {
        Method::parse(objective).or_py()?;
        if model != "local" {
            return Err(value_error(format!("unknown policy model '{model}' (expected local)")));
        }
        if centres.is_some() != var.is_some() {
            return Err(value_error("centres and var go together: give both or neither"));
        }
        let centres = centres.map(|c| matrix(c, "centres", None).map(|(_, _, v)| v.into_vec())).transpose()?;
        Ok(PolicyLearner {
            objective: objective.to_ascii_lowercase(),
            model: model.into(),
            scale,
            centres,
            var,
            normalised_weights,
            initial_centres,
            min_weight,
            rtol,
            ridge,
            seed,
            policy: None,
        })
    }

    /// fit(X, U, projections=None, constraint_model=None, groups=None, Phi_A=None)
    ///
    /// Fit the local models. X: states N×P; U: observed actions N×Q. LWCP needs Ñ of every
    /// sample: ``projections`` (N×Q×Q, e.g. the true N as an oracle) or ``constraint_model`` (a
    /// fitted ConstraintLearner or the path of its JSON file), whose Ñ is taken for each sample's
    /// group (``groups``, a label per sample; ``Phi_A`` when its features come from the data).
    /// Returns self. Releases the GIL; Ctrl-C interrupts it.
    #[pyo3(signature = (X, U, projections=None, constraint_model=None, groups=None, Phi_A=None))]
    #[allow(non_snake_case)]
    fn fit<'py>(
        mut slf: PyRefMut<'py, Self>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        projections: Option<&Bound<'py, PyAny>>,
        constraint_model: Option<&Bound<'py, PyAny>>,
        groups: Option<&Bound<'py, PyAny>>,
        Phi_A: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let py = slf.py();
        let data = constraint_data(X, U, groups, Phi_A, None, None, None)?;
        let method = Method::parse(&slf.objective).or_py()?;
        if method != Method::Lwcp && (projections.is_some() || constraint_model.is_some()) {
            return Err(value_error(format!("projections and constraint_model are for lwcp, not {}", method.name())));
        }
        let proj: Option<Vec<DMatrix<f64>>> = match (projections, constraint_model) {
            (Some(_), Some(_)) => return Err(value_error("give projections or constraint_model, not both")),
            (Some(a), None) => {
                let q = data.q;
                let (_, _, v) = stack(a, "projections", data.len(), Some(q), Some(q))?;
                Some(v.chunks_exact(q * q).map(|m| DMatrix::from_row_slice(q, q, m)).collect())
            }
            (None, Some(c)) => {
                let model: ConstraintModel = match c.extract::<PyRef<'_, ConstraintLearner>>() {
                    Ok(l) => l.model()?.clone(),
                    Err(_) => {
                        let path: PathBuf = c.extract().map_err(|_| {
                            value_error(
                                "constraint_model must be a fitted ConstraintLearner or the path of its JSON file",
                            )
                        })?;
                        ConstraintModel::load(&path).map_err(to_py)?
                    }
                };
                Some(py.detach(|| model.projections(&data)).or_py()?)
            }
            (None, None) if method == Method::Lwcp => return Err(value_error(
                "lwcp needs the projections: give constraint_model=ConstraintLearner(...).fit(...) or projections=N",
            )),
            (None, None) => None,
        };
        let learner = slf.learner(data.p).or_py()?;
        let policy =
            crate::interrupt::run(py, move |c| learner.fit_with_progress(&data, proj.as_deref(), &|| c.tick()))?
                .or_py()?;
        slf.policy = Some(policy);
        Ok(slf)
    }

    /// predict(X) -> ndarray N×Q
    ///
    /// π̃(x) at every state of X (N×P), or at one state (P values, giving Q values): the weighted
    /// mean of the local models, thesis eq. 2.18. One state (a 1-D X, as in a control loop) takes
    /// the library's single-state path, equal to the batch prediction to rounding.
    #[allow(non_snake_case)]
    fn predict<'py>(&self, py: Python<'py>, X: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        predict_states(py, self.policy()?, X)
    }

    /// score(X, U, Pi=None, N=None) -> float
    ///
    /// An error of the prediction on held-out samples (lower is better), normalised by the
    /// variance σ²_π of the true policy Pi: NCPE = Σ‖Nπ − Nπ̃‖²/(N σ²_π) (eq. 3.22) when the true
    /// projections N are given, else NCCE = Σ‖u − ûûᵀπ̃‖²/(N σ²_π) (eq. 3.23). Without Pi: the
    /// unnormalised CCE = Σ‖u − ûûᵀπ̃‖²/N.
    #[pyo3(signature = (X, U, Pi=None, N=None))]
    #[allow(non_snake_case)]
    fn score<'py>(
        &self,
        py: Python<'py>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        Pi: Option<&Bound<'py, PyAny>>,
        N: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<f64> {
        let policy = self.policy()?;
        if N.is_some() && Pi.is_none() {
            return Err(value_error("NCPE needs the true policy Pi beside N"));
        }
        let data = dataset(X, U, None, Pi, N, None, "groups", |_| Ok(None))?;
        policy.check_dimensions(data.p, data.q).or_py()?;
        let e = py
            .detach(|| {
                let pi_hat = policy.predict_all(&data.x)?;
                PolicyErrors::evaluate(&data, &pi_hat)
            })
            .or_py()?;
        Ok(e.ncpe.or(e.ncce).unwrap_or(e.cce))
    }

    /// Number of local models.
    #[getter]
    fn n_models_(&self) -> PyResult<usize> {
        Ok(self.policy()?.models())
    }

    /// The receptive fields' centres, M×P.
    #[getter]
    fn centres_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let f = &self.policy()?.fields;
        array(py, f.centres.clone(), &[f.len(), f.p])
    }

    /// The receptive fields' variance var.
    #[getter]
    fn var_(&self) -> PyResult<f64> {
        Ok(self.policy()?.fields.var)
    }

    /// save(path): write the policy as the JSON file ``nullspace learn-policy`` writes.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.policy()?.save(&path).or_py()
    }

    /// PolicyLearner.load(path): a fitted learner from a policy JSON file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(PolicyLearner::fitted(LocalLinearPolicy::load(&path).map_err(to_py)?))
    }

    /// The hyper-parameters, as scikit-learn's ``get_params``.
    #[pyo3(signature = (deep=true))]
    fn get_params<'py>(&self, py: Python<'py>, deep: bool) -> PyResult<Bound<'py, PyDict>> {
        let _ = deep;
        let d = PyDict::new(py);
        d.set_item("objective", &self.objective)?;
        d.set_item("model", &self.model)?;
        d.set_item("scale", self.scale)?;
        d.set_item("centres", self.centres.as_ref().map(|_| "given"))?;
        d.set_item("var", self.var)?;
        d.set_item("normalised_weights", self.normalised_weights)?;
        d.set_item("initial_centres", self.initial_centres)?;
        d.set_item("min_weight", self.min_weight)?;
        d.set_item("rtol", self.rtol)?;
        d.set_item("ridge", self.ridge)?;
        d.set_item("seed", self.seed)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let fitted = self.policy.as_ref().map_or(String::new(), |p| format!(", fitted: {} local models", p.models()));
        format!(
            "PolicyLearner('{}', model='{}', scale={}, seed={}{fitted})",
            self.objective, self.model, self.scale, self.seed
        )
    }
}
