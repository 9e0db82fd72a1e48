//! `learn` and `Bundle`: recordings in, the model bundle of `nullspace learn` out.

use crate::constraint::ConstraintLearner;
use crate::convert::{array, floats, stack, value_error, OrPy};
use crate::policy::{predict_states, PolicyLearner};
use nullspace::constraint::PhiSpec;
use nullspace::pipeline::{learn as learn_bundle, LearnOptions};
use nullspace::policy::Method;
use nullspace::recording::rosbag::tf::TaskSource;
use nullspace::recording::{
    read_demonstrations, BagOptions, Bundle as LibBundle, ColumnSelection, RecordingOptions, StampSource, VelocityAt,
    VelocitySource,
};
use nullspace::robot::Robot;
use pyo3::prelude::*;
use std::path::PathBuf;

/// A learnt model bundle: one constraint Λ̃ per demonstration group and one policy π̃.
///
/// The same directory as ``nullspace learn --out DIR`` writes (bundle.json, constraint.json,
/// policy.json, report.json, report.txt): ``save`` writes it, ``Bundle.load`` reads one the CLI
/// wrote, and ``nullspace predict DIR STATES`` uses one Python saved.
///
/// Attributes
/// ----------
/// groups : list of int — the constraint group labels, ascending.
/// constraint : ConstraintLearner — the fitted constraints.
/// policy : PolicyLearner — the fitted policy.
/// report : dict or None — what ``learn`` found (report.json).
#[pyclass(module = "nullspace")]
pub struct Bundle {
    inner: LibBundle,
}

/// `Phi_A` for a bundle's prediction: `(T, N×T×Q values)`.
fn bundle_phi(
    b: &LibBundle,
    x: &Bound<'_, PyAny>,
    phi_a: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<(usize, Vec<f64>)>> {
    let (shape, _) = floats(x, "X")?;
    let n = if shape.len() == 2 { shape[0] } else { 1 };
    phi_a.map(|a| stack(a, "Phi_A", n, None, Some(b.meta.q)).map(|(t, _, v)| (t, v))).transpose()
}

#[pymethods]
impl Bundle {
    /// predict(X, Phi_A=None) -> ndarray N×Q
    ///
    /// π̃(x) at the states X (N×P, or one state of P values). Phi_A (N×T×Q) is not needed by the
    /// policy; it is accepted so that calls match ``projections``.
    #[pyo3(signature = (X, Phi_A=None))]
    #[allow(non_snake_case)]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        X: &Bound<'py, PyAny>,
        Phi_A: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let _ = Phi_A;
        predict_states(py, &self.inner.policy, X)
    }

    /// projections(X, Phi_A=None) -> ndarray G×N×Q×Q
    ///
    /// Ñ_g(x) of every group g (in the order of ``groups``) at the states X (N×P). Phi_A
    /// (N×T×Q) is required when the bundle's features come from the data.
    #[pyo3(signature = (X, Phi_A=None))]
    #[allow(non_snake_case)]
    fn projections<'py>(
        &self,
        py: Python<'py>,
        X: &Bound<'py, PyAny>,
        Phi_A: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, _, x) = crate::convert::matrix(X, "X", Some(self.inner.meta.p))?;
        let phi = bundle_phi(&self.inner, X, Phi_A)?;
        let x = x.as_slice();
        let pred = py.detach(|| self.inner.predict(x, phi.as_ref())).or_py()?;
        let (g, q) = (pred.groups.len(), pred.q);
        array(py, pred.projections, &[g, n, q, q])
    }

    /// The constraint group labels, ascending.
    #[getter]
    fn groups(&self) -> Vec<i64> {
        self.inner.group_labels()
    }

    /// The fitted constraints, as a ConstraintLearner.
    #[getter]
    fn constraint(&self) -> ConstraintLearner {
        ConstraintLearner::fitted(self.inner.constraint.clone())
    }

    /// The fitted policy, as a PolicyLearner.
    #[getter]
    fn policy(&self) -> PolicyLearner {
        PolicyLearner::fitted(self.inner.policy.clone())
    }

    /// What ``learn`` found (report.json) as a dict, or None for a bundle without a report.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.inner.report {
            None => Ok(None),
            Some(r) => {
                Ok(Some(crate::json_to_py(py, &serde_json::to_string(r).map_err(|e| value_error(e.to_string()))?)?))
            }
        }
    }

    /// save(path): write the bundle directory (atomically; an existing bundle there is replaced).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.inner.save(&path)).or_py()
    }

    /// Bundle.load(path): read a bundle directory written by ``nullspace learn`` or ``save``.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(Bundle { inner: LibBundle::load(&path).or_py()? })
    }

    fn __repr__(&self) -> String {
        let m = &self.inner.meta;
        format!(
            "Bundle(P={}, Q={}, Phi_A={}, groups={:?}, policy={} {})",
            m.p,
            m.q,
            m.phi,
            self.inner.group_labels(),
            self.inner.policy.method().name(),
            self.inner.policy.describe()
        )
    }
}

/// Learn constraints and policy from recorded demonstrations into one model bundle (as
/// ``nullspace learn``).
///
/// Parameters
/// ----------
/// recordings : list of str or PathLike
///     Demonstration files: Dataset .npz or CSV (x0…, u0… columns), or CSV exported from a ROS bag
///     (a nanosecond time stamp column, then position, joint or quaternion columns; velocities by
///     Savitzky–Golay differentiation), or ROS 2 bags (a rosbag2 directory with metadata.yaml, or
///     a single .mcap or .db3 file; sensor_msgs/msg/JointState matched to the joints by name).
///     Each ROS-bag file or bag is one constraint group.
/// out : str or PathLike, optional
///     Also write the bundle directory there.
/// robot : str, optional
///     Robot whose Jacobian at the joint angles (the first Q state entries) gives Φ_A: a preset
///     (lwr3, ur5) or a robot TOML file.
/// jacobian : str
///     With robot: "geometric" (6×Q) or "axes" (9×Q frame-axes Jacobian).
/// state_dependent : str, optional
///     "rbf:K": Φ_A = φ(x) ⊗ I_Q with K normalised RBFs (a state-dependent constraint).
/// task_features : str, optional
///     The recordings are full actions with a task part linear in "constant", "state" or "fk"
///     features: forced-action constraints, policy learnt from Ñ u_full.
/// dim : int, optional
///     Constraint dimension S of every group (default: from each group's spectrum).
/// method : str
///     Policy objective: "lwcp" (default) or "lwcc".
/// model : str, optional
///     The policy's model class, as ``PolicyLearner``'s: "auto" (default: chosen by
///     cross-validation), "local", "rbf:K", "poly:D", "additive:K" or a "task:…" member.
/// scale : float, optional
///     Receptive-field scale factor s of local models (var = σ(X)/s); giving it without
///     ``model`` fits local models.
/// seed : int
///     Seed of k-means (receptive fields and RBF centres). Default 0.
/// window, order, velocity_at, jump_factor, max_flip_rows, columns, time_column
///     ROS-bag CSV reading, as the CLI's options of the same names (defaults 9, 3, "sample", 8.0,
///     3, every column, auto-detected).
/// topic, joints, stamp, velocity, split_on_gap, task_frame, task_topic
///     ROS 2 bag reading, as the CLI's options of the same names (defaults: the only JointState
///     topic, the robot's joint names or else the first message's, "header", "positions", no split,
///     no task point).
///
/// Returns
/// -------
/// Bundle
#[pyfunction]
#[pyo3(signature = (recordings, *, out=None, robot=None, jacobian="geometric", state_dependent=None, task_features=None, dim=None, method="lwcp", model=None, scale=None, seed=0, window=9, order=3, velocity_at="sample", jump_factor=8.0, max_flip_rows=3, columns=None, time_column=None, topic=None, joints=None, stamp="header", velocity="positions", split_on_gap=None, task_frame=None, task_topic=None))]
#[allow(clippy::too_many_arguments)]
pub fn learn(
    py: Python<'_>,
    recordings: Vec<PathBuf>,
    out: Option<PathBuf>,
    robot: Option<&str>,
    jacobian: &str,
    state_dependent: Option<&str>,
    task_features: Option<&str>,
    dim: Option<usize>,
    method: &str,
    model: Option<&str>,
    scale: Option<f64>,
    seed: u64,
    window: usize,
    order: usize,
    velocity_at: &str,
    jump_factor: f64,
    max_flip_rows: usize,
    columns: Option<Vec<String>>,
    time_column: Option<String>,
    topic: Option<String>,
    joints: Option<Vec<String>>,
    stamp: &str,
    velocity: &str,
    split_on_gap: Option<f64>,
    task_frame: Option<&str>,
    task_topic: Option<&str>,
) -> PyResult<Bundle> {
    let method = match method {
        "lwcp" => Method::Lwcp,
        "lwcc" => Method::Lwcc,
        m => return Err(value_error(format!("method '{m}': expected lwcp or lwcc"))),
    };
    if robot.is_some() && state_dependent.is_some() {
        return Err(value_error("robot and state_dependent exclude each other (Φ_A is the Jacobian or RBF features)"));
    }
    let robot = robot.map(Robot::from_name_or_file).transpose().or_py()?;
    let phi = match (&robot, state_dependent) {
        (Some(_), _) => Some(match jacobian {
            "geometric" => PhiSpec::Jacobian,
            "axes" => PhiSpec::Axes,
            j => return Err(value_error(format!("jacobian '{j}': expected geometric or axes"))),
        }),
        (None, Some(s)) => Some(PhiSpec::fixed_rbf(s).map_err(|e| e.within("state_dependent")).or_py()?),
        (None, None) => None,
    };
    let velocity_at = match velocity_at {
        "sample" => VelocityAt::Sample,
        "interval" => VelocityAt::Interval,
        v => return Err(value_error(format!("velocity_at '{v}': expected sample or interval"))),
    };
    if task_frame.is_some() && task_topic.is_some() {
        return Err(value_error("task_frame and task_topic exclude each other (one task point)"));
    }
    let task = match (task_frame, task_topic) {
        (Some(f), _) => Some(TaskSource::frame(f).map_err(value_error)?),
        (None, Some(t)) => Some(TaskSource::pose(t).map_err(value_error)?),
        (None, None) => None,
    };
    let bag = BagOptions {
        topic,
        joints: joints.or_else(|| robot.as_ref().map(Robot::joint_names)),
        stamp: match stamp {
            "header" => StampSource::Header,
            "receive" => StampSource::Receive,
            s => return Err(value_error(format!("stamp '{s}': expected header or receive"))),
        },
        velocity: match velocity {
            "positions" => VelocitySource::Positions,
            "message" => VelocitySource::Message,
            v => return Err(value_error(format!("velocity '{v}': expected positions or message"))),
        },
        split_on_gap,
        task,
    };
    let ropts = RecordingOptions::default()
        .savgol(window, order)
        .velocity_at(velocity_at)
        .jump_factor(jump_factor)
        .max_flip_rows(max_flip_rows)
        .columns(ColumnSelection { time: time_column, states: columns })
        .bag(bag);
    let task_features = task_features.map(str::parse).transpose().or_py()?;
    let model = model.map(str::parse).transpose().or_py()?;
    let opts = LearnOptions { phi, robot, dim, method, model, scale, seed, task_features };
    let bundle = crate::interrupt::run(py, move |_| -> nullspace::Result<LibBundle> {
        let demos = read_demonstrations(&recordings, &ropts)?;
        let b = learn_bundle(&demos, &opts)?;
        if let Some(dir) = &out {
            b.save(dir)?;
        }
        Ok(b)
    })?
    .or_py()?;
    Ok(Bundle { inner: bundle })
}
