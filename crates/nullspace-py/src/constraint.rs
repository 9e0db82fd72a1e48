//! `ConstraintLearner`: the constraint `Λ̃` (hence `Ñ`) of every constraint group, as
//! `nullspace learn-constraint`.

use crate::convert::{array, dataset, labels, matrix, stack, to_py, value_error, OrPy};
use nullspace::constraint::{ConstraintModel, ConstraintSpec, Estimator};
use nullspace::robot::Robot;
use nullspace::Dataset;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Learn the constraint Λ̃ (hence the null-space projection Ñ) of every constraint group.
///
/// One constraint is learnt per group of samples sharing a label (``groups``). The closed form
/// (default) takes the eigenvectors of D = Σ Φ_A u uᵀ Φ_Aᵀ with the S smallest eigenvalues (the
/// exact minimum of the thesis' objective, eq. 3.16); the baseline fits hyperspherical angles by
/// Levenberg–Marquardt (slow, for comparison); the forced action learns from full actions
/// U_full = A⁺b + Nπ whose task b(x) = W_b Φ_b(x) is linear in known task features.
/// Then Ñ(x) = I − (Λ̃ Φ_A(x))⁺ (Λ̃ Φ_A(x)). The same estimators as
/// ``nullspace learn-constraint``, the same JSON model file.
///
/// Parameters
/// ----------
/// features : str, optional
///     Where Φ_A comes from: "data" (the ``Phi_A`` given to ``fit``), "jacobian" (the robot's 6×Q
///     geometric Jacobian at q = the first Q state coordinates), "axes" (its 9×Q frame-axes
///     Jacobian), "identity" (a constraint in joint space), "rbf:K" (K normalised RBF features
///     φ(x) ⊗ I_Q for a state-dependent constraint) or "rbf:auto" (the constant model or RBF
///     models, chosen by cross-validation). Default: "data" when ``fit`` gets ``Phi_A``, else
///     "rbf:auto" (as the CLI's --phi).
/// dim : int, optional
///     Constraint dimension S of every group (default: chosen from the noise-whitened spectrum by
///     its largest relative gap among the small values).
/// method : str
///     "closed-form" (default), "baseline" or "forced" (needs ``task_features`` and ``U_full``).
/// robot : str, optional
///     Robot for "jacobian"/"axes" features and "fk" task features: a preset (lwr3, ur5, panda), a
///     robot TOML file or a URDF. Default: the LWR-III.
/// task_features : str, optional
///     Task features Φ_b of method "forced": "constant", "state", "fk" or "data" (``Phi_b``).
/// refine : bool
///     Refine the closed form on the projection error Σ‖A⁺Au‖² (kept only where blocked
///     cross-validation says it helps; exact fits stay as they are). Default True.
/// seed : int
///     Seed of k-means (RBF features) and of the held-out split / baseline restarts.
///
/// Attributes (after ``fit`` or ``load``)
/// --------------------------------------
/// groups_ : list of int — the group labels, ascending.
/// dims_ : dict — S per group label.
/// spectrum_ : dict — per group, the ascending spectrum S was read from (eigenvalues of D/N, or
///     the noise-whitened spectrum when S was chosen).
#[pyclass(module = "nullspace._core")]
#[derive(Clone)]
pub struct ConstraintLearner {
    /// The hyper-parameters, with the library's defaults.
    spec: ConstraintSpec,
    /// The robot as given (a preset name or a file), for `repr`.
    robot: Option<String>,
    /// The fitted model.
    pub model: Option<ConstraintModel>,
}

impl ConstraintLearner {
    /// A learner holding an already fitted `model` (from a file or a bundle).
    pub fn fitted(model: ConstraintModel) -> Self {
        let robot = model.robot.as_ref().map(|r| r.name.clone());
        ConstraintLearner { spec: ConstraintSpec::default(), robot, model: Some(model) }
    }

    /// The fitted model, or a `ValueError` naming what to call first.
    pub fn model(&self) -> PyResult<&ConstraintModel> {
        self.model.as_ref().ok_or_else(|| value_error("this ConstraintLearner is not fitted yet: call fit(X, U) first"))
    }
}

/// The task features `Phi_b` (`N×R`) as `([N, R], values)`.
fn task_features_arg(phi_b: Option<&Bound<'_, PyAny>>) -> PyResult<Option<(Vec<usize>, Vec<f64>)>> {
    phi_b
        .map(|a| {
            let (n, r, v) = matrix(a, "Phi_b", None)?;
            Ok((vec![n, r], v.into_vec()))
        })
        .transpose()
}

/// A Dataset of `X`, `U` and the optional arrays a constraint call takes.
pub fn constraint_data<'py>(
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
    groups: Option<&Bound<'py, PyAny>>,
    phi_a: Option<&Bound<'py, PyAny>>,
    u_full: Option<&Bound<'py, PyAny>>,
    pi: Option<&Bound<'py, PyAny>>,
    n_true: Option<&Bound<'py, PyAny>>,
) -> PyResult<Dataset> {
    dataset(x, u, u_full, pi, n_true, phi_a, "groups", |name| {
        Ok((name == "constraint").then(|| groups.cloned()).flatten())
    })
}

#[pymethods]
impl ConstraintLearner {
    #[new]
    #[pyo3(signature = (features=None, *, dim=None, method="closed-form", robot=None, task_features=None, refine=true, seed=0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        features: Option<&str>,
        dim: Option<usize>,
        method: &str,
        robot: Option<String>,
        task_features: Option<&str>,
        refine: bool,
        seed: u64,
    ) -> PyResult<Self> {
        let spec = ConstraintSpec {
            estimator: method.parse().or_py()?,
            phi: features.map(str::parse).transpose().or_py()?,
            dim,
            refine,
            task_features: task_features.map(str::parse).transpose().or_py()?,
            robot: robot.as_deref().map(Robot::from_name_or_file).transpose().or_py()?,
            groups: None,
            seed,
        };
        if spec.task_features.is_some() && spec.estimator != Estimator::Forced {
            return Err(value_error(format!(
                "task_features is an option of method 'forced', not of method '{}'",
                spec.estimator
            )));
        }
        if dim == Some(0) {
            return Err(value_error("dim must be at least 1 (a constraint of dimension 0 constrains nothing)"));
        }
        Ok(ConstraintLearner { spec, robot, model: None })
    }

    /// fit(X, U, groups=None, Phi_A=None, U_full=None, Phi_b=None)
    ///
    /// Learn one constraint per group. X: states N×P; U: observed actions N×Q; groups: a label
    /// per sample (default: one group); Phi_A: N×T×Q features (for features "data"); U_full: full
    /// actions N×Q (method "forced"); Phi_b: task features N×R (task_features "data").
    /// Returns self.
    #[pyo3(signature = (X, U, groups=None, Phi_A=None, U_full=None, Phi_b=None))]
    #[allow(non_snake_case)]
    fn fit<'py>(
        mut slf: PyRefMut<'py, Self>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        groups: Option<&Bound<'py, PyAny>>,
        Phi_A: Option<&Bound<'py, PyAny>>,
        U_full: Option<&Bound<'py, PyAny>>,
        Phi_b: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let data = constraint_data(X, U, groups, Phi_A, U_full, None, None)?;
        let phi_b = task_features_arg(Phi_b)?;
        let spec = slf.spec.clone();
        let fit = crate::interrupt::run(slf.py(), move |c| spec.fit(&data, phi_b.as_ref(), &|| c.tick()))?.or_py()?;
        slf.model = Some(fit.model);
        Ok(slf)
    }

    /// partial_statistics(X, U, groups=None, Phi_A=None, U_full=None, Phi_b=None) -> ConstraintStatistics
    ///
    /// The sufficient statistics of ``fit`` on these samples (one chunk of a larger data set; the
    /// arguments as ``fit``'s): add the chunks' statistics (``a + b``) and give the sum to
    /// ``fit_statistics``. For the closed form and the forced action on fixed features; see
    /// docs/distributed.md.
    #[pyo3(signature = (X, U, **arrays))]
    #[allow(non_snake_case)]
    fn partial_statistics<'py>(
        slf: &Bound<'py, Self>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        arrays: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<crate::statistics::PyConstraintStatistics> {
        const NAMES: [&str; 4] = ["groups", "Phi_A", "U_full", "Phi_b"];
        let get = |k: &str| -> PyResult<Option<Bound<'py, PyAny>>> {
            Ok(arrays.map(|d| d.get_item(k)).transpose()?.flatten().filter(|v| !v.is_none()))
        };
        if let Some(d) = arrays {
            for k in d.keys() {
                let k: String = k.extract()?;
                if !NAMES.contains(&k.as_str()) {
                    return Err(value_error(format!("unknown argument '{k}' (expected {})", NAMES.join(", "))));
                }
            }
        }
        let [groups, phi_a, u_full, phi_b] = [get(NAMES[0])?, get(NAMES[1])?, get(NAMES[2])?, get(NAMES[3])?];
        let data = constraint_data(X, U, groups.as_ref(), phi_a.as_ref(), u_full.as_ref(), None, None)?;
        let phi_b = task_features_arg(phi_b.as_ref())?;
        let spec = slf.borrow().spec.clone();
        let stats = slf.py().detach(move || spec.statistics(&data, phi_b.as_ref())).or_py()?;
        Ok(crate::statistics::PyConstraintStatistics(stats))
    }

    /// fit_statistics(stats) -> self
    ///
    /// Fit from summed statistics (``partial_statistics`` of every chunk, added): the model
    /// ``fit`` gives on all the chunks' samples, to the rounding of the sums, without the
    /// refinement ``fit`` may apply to noisy data (an iteration over the samples). Returns self.
    fn fit_statistics<'py>(
        mut slf: PyRefMut<'py, Self>,
        stats: PyRef<'py, crate::statistics::PyConstraintStatistics>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let model = slf.spec.finish(&stats.0).or_py()?;
        slf.model = Some(model);
        Ok(slf)
    }

    /// projection(X, group=None, Phi_A=None) -> ndarray N×Q×Q
    ///
    /// Ñ(x) = I − (Λ̃Φ_A(x))⁺(Λ̃Φ_A(x)) at every state of X under the constraint of ``group``: one
    /// label for every state, or an array with a label per state. Default: the only group.
    #[pyo3(signature = (X, group=None, Phi_A=None))]
    #[allow(non_snake_case)]
    fn projection<'py>(
        &self,
        py: Python<'py>,
        X: &Bound<'py, PyAny>,
        group: Option<&Bound<'py, PyAny>>,
        Phi_A: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let model = self.model()?;
        let (n, p, x) = matrix(X, "X", Some(model.p))?;
        let q = model.q;
        let labels: Vec<i64> = match group {
            None if model.groups.len() == 1 => vec![model.groups[0].constraint; n],
            None => {
                return Err(value_error(format!(
                    "the model has {} groups: say which with group=LABEL (or a label per state)",
                    model.groups.len()
                )))
            }
            Some(g) => match g.extract::<i64>() {
                Ok(l) => vec![l; n],
                Err(_) => labels(g, "group", n)?,
            },
        };
        let phi = Phi_A.map(|a| stack(a, "Phi_A", n, None, Some(q))).transpose()?;
        let x = x.as_slice();
        let out = py
            .detach(|| -> nullspace::Result<Vec<f64>> {
                let mut out = Vec::with_capacity(n * q * q);
                for (i, &label) in labels.iter().enumerate() {
                    let phi_i = phi
                        .as_ref()
                        .map(|(t, _, v)| nalgebra::DMatrix::from_row_slice(*t, q, &v[i * t * q..(i + 1) * t * q]));
                    let m = model.projection(label, &x[i * p..(i + 1) * p], phi_i.as_ref())?;
                    out.extend(m.transpose().iter());
                }
                Ok(out)
            })
            .or_py()?;
        array(py, out, &[n, q, q])
    }

    /// error(X, U, groups=None, Phi_A=None, Pi=None) -> float
    ///
    /// NPOE = Σ‖u − Ñu‖² / (N σ²) (thesis eq. 3.25) of the learnt Ñ on these samples: an error,
    /// lower is better. σ² is the variance of the true policy Pi when given, else that of U.
    #[pyo3(signature = (X, U, groups=None, Phi_A=None, Pi=None))]
    #[allow(non_snake_case)]
    fn error<'py>(
        &self,
        py: Python<'py>,
        X: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
        groups: Option<&Bound<'py, PyAny>>,
        Phi_A: Option<&Bound<'py, PyAny>>,
        Pi: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<f64> {
        let model = self.model()?;
        let data = constraint_data(X, U, groups, Phi_A, None, Pi, None)?;
        let e = py.detach(|| model.errors(&data)).or_py()?;
        Ok(e.npoe)
    }

    /// The group labels, ascending.
    #[getter]
    fn groups_(&self) -> PyResult<Vec<i64>> {
        Ok(self.model()?.groups.iter().map(|g| g.constraint).collect())
    }

    /// The constraint dimension S of every group, {label: S}.
    #[getter]
    fn dims_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for g in &self.model()?.groups {
            d.set_item(g.constraint, g.dim)?;
        }
        Ok(d)
    }

    /// The spectrum S was read from, per group, {label: ascending array}.
    #[getter]
    fn spectrum_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for g in &self.model()?.groups {
            let s = g.dim_spectrum.clone().unwrap_or_else(|| g.eigenvalues.clone());
            let n = s.len();
            d.set_item(g.constraint, array(py, s, &[n])?)?;
        }
        Ok(d)
    }

    /// save(path): write the model as the JSON file ``nullspace learn-constraint`` writes.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.model()?.save(&path).or_py()
    }

    /// ConstraintLearner.load(path): a fitted learner from a constraint model JSON file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(ConstraintLearner::fitted(ConstraintModel::load(&path).map_err(to_py)?))
    }

    /// to_json() -> str: the model file's text (what ``save`` writes).
    fn to_json(&self) -> PyResult<String> {
        self.model()?.to_json().or_py()
    }

    /// ConstraintLearner.from_json(text): a fitted learner from a model file's text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Ok(ConstraintLearner::fitted(ConstraintModel::from_json(text, "the constraint model").or_py()?))
    }

    /// The hyper-parameters as given, keyword by keyword.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("features", self.spec.phi.map(|p| p.to_string()))?;
        d.set_item("dim", self.spec.dim)?;
        d.set_item("method", self.spec.estimator.to_string())?;
        d.set_item("robot", &self.robot)?;
        d.set_item("task_features", self.spec.task_features.map(|t| t.to_string()))?;
        d.set_item("refine", self.spec.refine)?;
        d.set_item("seed", self.spec.seed)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let fitted = match &self.model {
            Some(m) => format!(", fitted: S = {:?}", m.groups.iter().map(|g| g.dim).collect::<Vec<_>>()),
            None => String::new(),
        };
        format!(
            "ConstraintLearner({}, dim={}, method='{}', robot={}, task_features={}, seed={}{fitted})",
            py_str(&self.spec.phi.map(|p| p.to_string())),
            self.spec.dim.map_or("None".into(), |d| d.to_string()),
            self.spec.estimator,
            py_str(&self.robot),
            py_str(&self.spec.task_features.map(|t| t.to_string())),
            self.spec.seed
        )
    }
}

/// An optional string as Python writes it: `'text'` or `None`.
fn py_str(s: &Option<String>) -> String {
    s.as_ref().map_or("None".into(), |s| format!("'{s}'"))
}
