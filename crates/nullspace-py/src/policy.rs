//! `PolicyLearner`: the unconstrained policy π̃ as local linear models, as
//! `nullspace learn-policy`.

use crate::constraint::{constraint_data, ConstraintLearner};
use crate::convert::{array, dataset, matrix, stack, to_py, value_error, OrPy};
use nalgebra::DMatrix;
use nullspace::constraint::ConstraintModel;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::{LocalLinearPolicy, Method, ModelChoice, Policy, PolicySpec, Selected};
use nullspace::robot::Robot;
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
///     Policy model class, as the CLI's --model: "auto" (default unless an option of local
///     models is given: every candidate scored by cross-validation), "local" (local linear
///     models on receptive fields, the thesis'), "rbf:K" or "rbf:K,w=W" (global RBF model, W
///     times the nearest-centre variance), "additive:K", "poly:D" or a "task:…" member.
/// scale : float
///     Scale factor s of the field width var = σ(X)/s (eq. 3.28); larger s, thinner fields and
///     more models. Thesis: 1 (Table 3.1), 25 (Table 3.2), 9 (Table 3.3). Default: chosen by
///     cross-validation among s = 1, 4, 16, 64, 256 (narrowing while the held-out score improves).
/// centres : ndarray M×P, optional
///     Field centres instead of k-means; needs ``var``. With ``model="rbf:K"``, the K centres of
///     the global RBF model (K = M).
/// var : float, optional
///     Field (or RBF) variance with ``centres``.
/// normalised_weights : bool
///     Normalise each sample's weights across models when fitting (as the MATLAB CCL toolbox).
/// initial_centres : int, optional
///     Number of k-means centres to start from (default: half a greedy cover of the data).
/// min_weight : float
///     Samples weighing less than this in a model are left out of its fit. Default 1e-4.
/// rtol : float
///     Relative eigenvalue cut-off of each model's pseudo-inverse solve. Default: chosen by
///     cross-validation between 1e-12 (exact on exact data) and 1e-3 (the thesis').
/// ridge : float, optional
///     Instead of the pseudo-inverse, a Cholesky solve of (H + ridge·tr(H)/dim·I) b = g.
/// seed : int
///     Seed of the k-means draws. Default 0.
///
/// Attributes (after ``fit`` or ``load``)
/// --------------------------------------
/// n_models_ : int — number of local models.  centres_ : ndarray M×P.  var_ : float.
#[pyclass(module = "nullspace._core")]
#[derive(Clone)]
pub struct PolicyLearner {
    /// The hyper-parameters, with the library's defaults.
    spec: PolicySpec,
    /// The robot as given (a preset name or a file), for `params`.
    robot: Option<String>,
    /// The shape `[M, P]` of the given centres, for `params`.
    centres_shape: Option<[usize; 2]>,
    /// The fitted policy.
    pub policy: Option<Policy>,
    /// `auto`'s scored candidates and its choice, after a fit with `model="auto"`.
    selection: Option<Selected>,
}

impl PolicyLearner {
    /// A learner holding an already fitted `policy` (from a file or a bundle).
    pub fn fitted(policy: Policy) -> Self {
        let spec = PolicySpec::new(policy.method());
        PolicyLearner { spec, robot: None, centres_shape: None, policy: Some(policy), selection: None }
    }

    /// The fitted policy, or a `ValueError` naming what to call first.
    pub fn policy(&self) -> PyResult<&Policy> {
        self.policy
            .as_ref()
            .ok_or_else(|| value_error("this PolicyLearner is not fitted yet: call fit(X, U, ...) first"))
    }

    /// The fitted local linear models, or a `ValueError` for another class.
    fn local(&self) -> PyResult<&LocalLinearPolicy> {
        match self.policy()? {
            Policy::LocalLinear(p) => Ok(p),
            p => Err(value_error(format!("the policy is a {}, not local linear models", p.describe()))),
        }
    }
}

/// `π̃` at the states `x` (`N×P`, or one state of `P` values) as numpy.
pub fn predict_states<'py>(py: Python<'py>, policy: &Policy, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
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
            let mut pi = vec![0.0; policy.q()];
            match policy.predict_into(x, &mut pi).is_ok() && pi.iter().all(|v| v.is_finite()) {
                true => Ok(pi),
                false => policy.predict_all(x),
            }
        }
        // A few states are cheaper than releasing the GIL.
        _ if x.len() <= 64 * p => policy.predict_all(x),
        _ => py.detach(|| policy.predict_all(x)),
    }
    .or_py()?;
    match n {
        None => array(py, pi, &[policy.q()]),
        Some(n) => array(py, pi, &[n, policy.q()]),
    }
}

/// The `Ñ_n` LWCP learns with, from ``projections`` (N×Q×Q) or ``constraint_model`` (a fitted
/// core ConstraintLearner or its file) for each sample's group; `None` for the other objectives.
fn lwcp_projections(
    py: Python<'_>,
    method: Method,
    data: &nullspace::Dataset,
    projections: Option<&Bound<'_, PyAny>>,
    constraint_model: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<Vec<DMatrix<f64>>>> {
    if method != Method::Lwcp && (projections.is_some() || constraint_model.is_some()) {
        return Err(value_error(format!("projections and constraint_model are for lwcp, not {}", method.name())));
    }
    Ok(match (projections, constraint_model) {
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
                        value_error("constraint_model must be a fitted ConstraintLearner or the path of its JSON file")
                    })?;
                    ConstraintModel::load(&path).map_err(to_py)?
                }
            };
            Some(py.detach(|| model.projections(data)).or_py()?)
        }
        (None, None) if method == Method::Lwcp => {
            return Err(value_error(
                "lwcp needs the projections: give constraint_model=ConstraintLearner(...).fit(...) or projections=N",
            ))
        }
        (None, None) => None,
    })
}

#[pymethods]
impl PolicyLearner {
    #[new]
    #[pyo3(signature = (objective="lwcp", *, model=None, scale=None, centres=None, var=None, normalised_weights=false, initial_centres=None, min_weight=None, rtol=None, ridge=None, robot=None, seed=0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        objective: &str,
        model: Option<&str>,
        scale: Option<f64>,
        centres: Option<&Bound<'_, PyAny>>,
        var: Option<f64>,
        normalised_weights: bool,
        initial_centres: Option<usize>,
        min_weight: Option<f64>,
        rtol: Option<f64>,
        ridge: Option<f64>,
        robot: Option<String>,
        seed: u64,
    ) -> PyResult<Self> {
        if centres.is_some() != var.is_some() {
            return Err(value_error("centres and var go together: give both or neither"));
        }
        let centres = centres.map(|c| matrix(c, "centres", None)).transpose()?;
        let centres_shape = centres.as_ref().map(|(m, p, _)| [*m, *p]);
        let centres = centres.map(|(_, _, v)| v.into_vec());
        let spec = PolicySpec {
            method: Method::parse(objective).or_py()?,
            model: model.map(str::parse::<ModelChoice>).transpose().or_py()?,
            scale,
            fields: centres.zip(var),
            normalised_weights,
            initial_centres,
            min_weight,
            rtol,
            ridge,
            seed,
            robot: robot.as_deref().map(Robot::from_name_or_file).transpose().or_py()?,
        };
        spec.check().or_py()?;
        Ok(PolicyLearner { spec, robot, centres_shape, policy: None, selection: None })
    }

    /// fit(X, U, projections=None, constraint_model=None, groups=None, Phi_A=None, task_points=None)
    ///
    /// Fit the policy. X: states N×P; U: observed actions N×Q. LWCP needs Ñ of every
    /// sample: ``projections`` (N×Q×Q, e.g. the true N as an oracle) or ``constraint_model`` (a
    /// fitted ConstraintLearner or the path of its JSON file), whose Ñ is taken for each sample's
    /// group (``groups``, a label per sample; ``Phi_A`` when its features come from the data).
    /// ``task_points``: a mapping with the Dataset file's ``task_point_columns``,
    /// ``task_point_origin`` and ``task_point_axes`` (e.g. the loaded Dataset itself), for the
    /// task-space models that use task points, as the CLI takes them from the file.
    /// Returns self. Releases the GIL; Ctrl-C interrupts it.
    #[pyo3(signature = (X, U, projections=None, constraint_model=None, groups=None, Phi_A=None, task_points=None))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn fit<'py>(
        mut slf: PyRefMut<'py, Self>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        projections: Option<&Bound<'py, PyAny>>,
        constraint_model: Option<&Bound<'py, PyAny>>,
        groups: Option<&Bound<'py, PyAny>>,
        Phi_A: Option<&Bound<'py, PyAny>>,
        task_points: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let py = slf.py();
        let mut data = constraint_data(X, U, groups, Phi_A, None, None, None)?;
        if let Some(t) = task_points {
            data.task_points = crate::convert::task_points(t, data.p)?;
        }
        let method = slf.spec.method;
        let proj = lwcp_projections(py, method, &data, projections, constraint_model)?;
        if let Some((c, _)) = &slf.spec.fields {
            if c.len() % data.p.max(1) != 0 || c.is_empty() {
                return Err(value_error(format!("centres must be an M×{} array (one centre per row)", data.p)));
            }
        }
        let spec = slf.spec.clone();
        let fit = crate::interrupt::run(py, move |c| spec.fit(&data, proj.as_deref(), &|_| c.tick()))?.or_py()?;
        slf.policy = Some(fit.policy);
        slf.selection = fit.selection;
        Ok(slf)
    }

    /// partial_statistics(X, U, projections=None, constraint_model=None, groups=None, Phi_A=None, max_action_norm=None, set_up=None) -> PolicyStatistics
    ///
    /// The sufficient statistics of ``fit`` on these samples (one chunk; the arguments as
    /// ``fit``'s), with the bases of ``set_up`` (a PolicyLearner fitted on a sample of all the
    /// chunks: its model class, placed bases and ridge) or, without it, local models on the given
    /// ``centres``. ``max_action_norm``: the largest ‖u‖ over all chunks, for LWCC's zero-action
    /// tolerance. Add the chunks' statistics and give the sum to ``fit_statistics``.
    #[pyo3(signature = (X, U, projections=None, constraint_model=None, groups=None, Phi_A=None, max_action_norm=None, set_up=None))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn partial_statistics<'py>(
        &self,
        py: Python<'py>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        projections: Option<&Bound<'py, PyAny>>,
        constraint_model: Option<&Bound<'py, PyAny>>,
        groups: Option<&Bound<'py, PyAny>>,
        Phi_A: Option<&Bound<'py, PyAny>>,
        max_action_norm: Option<f64>,
        set_up: Option<PyRef<'py, PolicyLearner>>,
    ) -> PyResult<crate::statistics::PyPolicyStatistics> {
        let data = constraint_data(X, U, groups, Phi_A, None, None, None)?;
        let proj = lwcp_projections(py, self.spec.method, &data, projections, constraint_model)?;
        let zero_tol = max_action_norm.map(nullspace::policy::statistics::zero_tolerance);
        let set_up = set_up.and_then(|l| l.policy.clone());
        let spec = self.spec.clone();
        let stats = py.detach(move || spec.statistics(set_up.as_ref(), &data, proj.as_deref(), zero_tol)).or_py()?;
        Ok(crate::statistics::PyPolicyStatistics(stats))
    }

    /// fit_statistics(stats) -> self
    ///
    /// Fit from summed statistics (``partial_statistics`` of every chunk, added): the policy
    /// ``fit`` gives on all the chunks' samples with the same set-up model, to the rounding of the
    /// sums. Returns self.
    fn fit_statistics<'py>(
        mut slf: PyRefMut<'py, Self>,
        stats: PyRef<'py, crate::statistics::PyPolicyStatistics>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let policy = slf.spec.finish(&stats.0).or_py()?;
        slf.policy = Some(policy);
        slf.selection = None;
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

    /// error(X, U, Pi=None, N=None) -> float
    ///
    /// An error of the prediction on held-out samples (lower is better), normalised by the
    /// variance σ²_π of the true policy Pi: NCPE = Σ‖Nπ − Nπ̃‖²/(N σ²_π) (eq. 3.22) when the true
    /// projections N are given, else NCCE = Σ‖u − ûûᵀπ̃‖²/(N σ²_π) (eq. 3.23). Without Pi: the
    /// unnormalised CCE = Σ‖u − ûûᵀπ̃‖²/N.
    #[pyo3(signature = (X, U, Pi=None, N=None))]
    #[allow(non_snake_case)]
    fn error<'py>(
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

    /// Number of local models (local linear policies).
    #[getter]
    fn n_models_(&self) -> PyResult<usize> {
        Ok(self.local()?.models())
    }

    /// The receptive fields' centres, M×P (local linear policies).
    #[getter]
    fn centres_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let f = &self.local()?.fields;
        array(py, f.centres.clone(), &[f.len(), f.p])
    }

    /// The receptive fields' variance var (local linear policies).
    #[getter]
    fn var_(&self) -> PyResult<f64> {
        Ok(self.local()?.fields.var)
    }

    /// The fitted model class, as the CLI prints it (e.g. "local linear, 42 models" or a
    /// parametric spec such as "task:J=tool.xy,y=point.tool.xy,v=linear").
    #[getter]
    fn model_(&self) -> PyResult<String> {
        Ok(self.policy()?.describe())
    }

    /// After ``model="auto"``, or local models whose width or cut-off was chosen by
    /// cross-validation: every candidate scored, as a list of dicts (model, regulariser,
    /// parameters, score, chosen); ``None`` after another fit or a load.
    #[getter]
    fn selection_<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, pyo3::types::PyList>>> {
        let Some(s) = &self.selection else { return Ok(None) };
        let list = pyo3::types::PyList::empty(py);
        for (i, c) in s.candidates.iter().enumerate() {
            let d = PyDict::new(py);
            d.set_item("model", &c.model)?;
            d.set_item("regulariser", &c.regulariser)?;
            d.set_item("parameters", c.parameters)?;
            d.set_item("score", c.score)?;
            d.set_item("chosen", i == s.chosen)?;
            list.append(d)?;
        }
        Ok(Some(list))
    }

    /// save(path): write the policy as the JSON file ``nullspace learn-policy`` writes.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.policy()?.save(&path).or_py()
    }

    /// PolicyLearner.load(path): a fitted learner from a policy JSON file of any model class.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(PolicyLearner::fitted(Policy::load(&path).map_err(to_py)?))
    }

    /// to_json() -> str: the policy file's text (what ``save`` writes).
    fn to_json(&self) -> PyResult<String> {
        Ok(self.policy()?.to_json())
    }

    /// PolicyLearner.from_json(text): a fitted learner from a policy file's text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Ok(PolicyLearner::fitted(Policy::from_json(text, "the policy").or_py()?))
    }

    /// The hyper-parameters as given, keyword by keyword (centres as an M×P array).
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.spec;
        let d = PyDict::new(py);
        d.set_item("objective", s.method.name())?;
        d.set_item("model", s.model.as_ref().map(|m| m.to_string()))?;
        d.set_item("scale", s.scale)?;
        match (&s.fields, self.centres_shape) {
            (Some((c, v)), Some(shape)) => {
                d.set_item("centres", array(py, c.clone(), &shape)?)?;
                d.set_item("var", *v)?;
            }
            _ => {
                d.set_item("centres", py.None())?;
                d.set_item("var", py.None())?;
            }
        }
        d.set_item("normalised_weights", s.normalised_weights)?;
        d.set_item("initial_centres", s.initial_centres)?;
        d.set_item("min_weight", s.min_weight)?;
        d.set_item("rtol", s.rtol)?;
        d.set_item("ridge", s.ridge)?;
        d.set_item("robot", &self.robot)?;
        d.set_item("seed", s.seed)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let fitted = self.policy.as_ref().map_or(String::new(), |p| format!(", fitted: {}", p.describe()));
        format!(
            "PolicyLearner('{}', model={}, seed={}{fitted})",
            self.spec.method.name(),
            self.spec.model.as_ref().map_or("None".to_string(), |m| format!("'{m}'")),
            self.spec.seed
        )
    }
}
