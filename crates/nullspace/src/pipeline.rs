//! The recordings pipeline: demonstrations in, a model bundle out (docs/recordings.md).
//!
//! [`learn`] checks the demonstrations, learns one constraint per group (the closed form, or the
//! forced-action estimator when the recorded actions are full actions, docs/methods.md §3.1–§3.2),
//! then the policy (LWCP on the learnt `Ñ`, or LWCC, §4), and reports the errors of [`crate::metrics`]
//! on the training data: NPOE per group (eq. 3.25), the constrained error and NCCE (eq. 3.23).

use crate::constraint::{ConstraintSpec, Estimator, PhiSpec, RbfFeatures, TaskFeatures};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::metrics::policy::{consistency_sum, constrained_residual};
use crate::metrics::policy_variance;
use crate::metrics::projection::observation_residual;
use crate::policy::{Method, ModelChoice, Policy, PolicySpec};
use crate::recording::bundle::{
    check_robot, Bundle, BundleMeta, BundleReport, GroupReport, PolicyReport, FORMAT, VERSION,
};
use crate::recording::Demonstrations;
use crate::robot::Robot;
use nalgebra::{DMatrix, DVectorView};

/// Hyper-parameters of [`learn`].
#[derive(Debug, Clone)]
pub struct LearnOptions {
    /// `Φ_A`; `None`: `Data` when the data hold `Phi_A`, else `Jacobian` when a robot is given,
    /// else `rbf:auto` (the constant model or RBF models, chosen by blocked CV, as
    /// `learn-constraint` does for data without `Phi_A`).
    pub phi: Option<PhiSpec>,
    /// The arm for `Jacobian` and `Axes`.
    pub robot: Option<Robot>,
    /// Constraint dimension `S` of every group; `None` chooses it from each group's spectrum.
    pub dim: Option<usize>,
    /// Policy objective: LWCP (with the learnt `Ñ`) or LWCC.
    pub method: Method,
    /// The policy's model class; `None`: as [`PolicySpec::model_choice`] (`auto` unless `scale`
    /// asks for local models).
    pub model: Option<ModelChoice>,
    /// Receptive-field scale factor `s` of local models (thesis eq. 3.28); giving it fits local
    /// models when `model` is `None`.
    pub scale: Option<f64>,
    /// Seed of k-means (receptive fields and RBF centres).
    pub seed: u64,
    /// Task features `Φ_b`: when given, the recorded actions are taken as full actions
    /// `u_full = A⁺b + Nπ`, each constraint is the forced-action estimate, and the policy is learnt
    /// from `Ñ(x_n) u_full,n`. `None`: the recorded actions are the null-space part `u = Nπ`.
    pub task_features: Option<TaskFeatures>,
}

impl Default for LearnOptions {
    fn default() -> Self {
        LearnOptions {
            phi: None,
            robot: None,
            dim: None,
            method: Method::Lwcp,
            model: None,
            scale: None,
            seed: 0,
            task_features: None,
        }
    }
}

/// Largest magnitude of `learn`'s data: beyond it squares overflow (`1e154²` is infinite).
const HUGE: f64 = 1e125;
/// Smallest non-zero magnitude: below it squares approach the subnormal range (`1e-154²`).
const TINY: f64 = 1e-125;

/// An error when the largest magnitude of `v` (the `what` of the data) is non-zero but below
/// [`TINY`] or above [`HUGE`]: distances and scatters of such values leave floating point's
/// normal range, and what is learnt from them is rounding.
fn check_magnitude(what: &str, v: &[f64]) -> Result<()> {
    let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if big > 0.0 && !(TINY..=HUGE).contains(&big) {
        let how = if big > HUGE { "overflow" } else { "underflow" };
        return Err(Error::Invalid(format!(
            "the {what} are of magnitude {big:.1e}, outside {TINY:.0e} to {HUGE:.0e}: its square {how}s floating \
             point; rescale them (e.g. to SI units)"
        )));
    }
    Ok(())
}

/// Learns constraints per group and then the policy from `demos` (docs/methods.md §3.1, §4).
///
/// The constraint of every group is the closed-form estimate; the policy is LWCP with the learnt
/// `Ñ` of each sample's group, or LWCC, of the model class `learn-policy` would fit
/// ([`PolicySpec`]). With a robot, `Φ_A` is its Jacobian at the first `Q`
/// state entries, which must be the joint angles, and `Q` must equal its joint count.
pub fn learn(demos: &Demonstrations, opts: &LearnOptions) -> Result<Bundle> {
    let mut owned: Dataset = demos.dataset.clone();
    owned.validate()?;
    check_magnitude("states X", &owned.x)?;
    check_magnitude("actions U", &owned.u)?;
    for (label, idx) in owned.groups() {
        if idx.iter().all(|&i| owned.u(i).iter().all(|&v| v == 0.0)) {
            let file = demos.groups.iter().find(|g| g.label == label).map_or("the data", |g| g.file.as_str());
            return Err(Error::InsufficientData(format!(
                "{file}: every action of group {label} is zero: the demonstration never moves, there is nothing to \
                 learn a constraint from"
            )));
        }
    }
    let (p, q) = (owned.p, owned.q);
    if let Some(scale) = opts.scale.filter(|s| !(*s > 0.0 && s.is_finite())) {
        return Err(Error::Invalid(format!("the receptive-field scale must be a positive number, got {scale}")));
    }
    if !matches!(opts.method, Method::Lwcp | Method::Lwcc) {
        return Err(Error::Invalid(format!(
            "a bundle's policy is learnt with lwcp or lwcc, not {}",
            opts.method.name()
        )));
    }
    let phi = match opts.phi {
        Some(phi) => phi,
        None if owned.phi_a.is_some() && opts.robot.is_none() => PhiSpec::Data,
        None if opts.robot.is_some() => PhiSpec::Jacobian,
        None => PhiSpec::Rbf(RbfFeatures::Auto),
    };
    let robot = match phi {
        PhiSpec::Jacobian | PhiSpec::Axes => {
            let robot = opts
                .robot
                .clone()
                .ok_or_else(|| Error::Invalid(format!("{} features need a robot", phi.describe())))?;
            check_robot(&robot, p, q)?;
            Some(robot)
        }
        _ => {
            if opts.robot.is_some() {
                return Err(Error::Invalid(format!(
                    "a robot was given but the constraint features are {}",
                    phi.describe()
                )));
            }
            None
        }
    };
    if phi == PhiSpec::Data && owned.phi_a.is_none() {
        return Err(Error::Invalid(
            "Phi_A is to come from the data but the data hold no Phi_A (give a robot, or use rbf or identity features)"
                .into(),
        ));
    }
    if phi != PhiSpec::Data {
        // Features computed from the state or the robot: Φ_A in the files plays no part (and
        // its T need not match the features').
        owned.phi_a = None;
    }
    let data = &owned;
    // Every group needs at least T samples (the rows of Φ_A); say which file falls short.
    // rbf:auto needs Q (its simplest candidate is the constant model, Φ_A = I_Q).
    let t = match phi {
        PhiSpec::Data => data.phi_rows().unwrap_or(0),
        PhiSpec::Jacobian => 6,
        PhiSpec::Axes => 9,
        PhiSpec::Identity | PhiSpec::Rbf(RbfFeatures::Auto) => q,
        PhiSpec::Rbf(RbfFeatures::Fixed(k)) => k.checked_mul(q).ok_or_else(|| {
            Error::Invalid(format!("rbf:{k}: T = K × Q overflows; K must be below the samples of every group"))
        })?,
    };
    // The T×T scatter of every group is held in memory (one per thread while it is summed).
    let limit = crate::data::input::Limits::from_env()?.max_bytes;
    if t.checked_mul(t).and_then(|tt| tt.checked_mul(8)).is_none_or(|b| b as u64 > limit) {
        return Err(Error::Invalid(format!(
            "Φ_A ({phi}) has T = {t} rows: its T×T scatter would not fit the memory limit of {} MiB (raise it with \
             NULLSPACE_MAX_INPUT_MB); use fewer features",
            limit >> 20
        )));
    }
    let task = match opts.task_features {
        Some(f) => Some(task_features(f, data, phi, robot.as_ref())?),
        None => None,
    };
    // The forced action's rows h_n = [Φ_A u_full; −Φ_b] need T + R samples.
    let (need, rows) = match &task {
        Some((r, _)) => (t + r, format!("[Φ_A u_full; −Φ_b] (Φ_A {}) has T + R = {t} + {r} rows", phi.describe())),
        None => (t, format!("Φ_A ({}) has T = {t} rows", phi.describe())),
    };
    for (label, idx) in data.groups() {
        if idx.len() < need {
            let file = demos.groups.iter().find(|g| g.label == label).map_or("the data", |g| g.file.as_str());
            return Err(Error::InsufficientData(format!(
                "{file}: group {label} has {} samples but {rows}: a constraint needs at least that many samples",
                idx.len()
            )));
        }
    }
    // The closed form refined on the projection error (constraint::refine): exact fits stay
    // as they are, the others only improve.
    let spec = ConstraintSpec {
        estimator: if task.is_some() { Estimator::Forced } else { Estimator::ClosedForm },
        phi: Some(phi),
        dim: opts.dim,
        task_features: opts.task_features,
        robot,
        seed: opts.seed,
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    if task.is_some() {
        // The recorded actions are full actions; N A⁺ = 0, so Ñ(x_n) u_full,n is the
        // null-space action the policy is learnt from (exact when Ñ = N).
        owned.u_full = Some(owned.u.clone());
    }
    let constraint = spec.fit(&owned, None, &|| {})?.model;
    let projections = constraint.projections(&owned)?;
    let t_constraint = t0.elapsed().as_secs_f64();
    // The recorded actions, kept for the report; the policy learns from the null-space part.
    let recorded = owned.u.clone();
    if task.is_some() {
        for (i, n) in projections.iter().enumerate() {
            let u = n * DVectorView::from_slice(&recorded[i * q..(i + 1) * q], q);
            owned.u[i * q..(i + 1) * q].copy_from_slice(u.as_slice());
        }
        owned.u_full = None;
    }
    let data = &owned;
    let t1 = std::time::Instant::now();
    let proj = (opts.method == Method::Lwcp).then_some(projections.as_slice());
    // The policy as `learn-policy` fits it: by default every candidate of the family scored by
    // cross-validation (docs/methods.md §4.4), the task-space members when the robot and the
    // data's task points allow them.
    let spec = PolicySpec {
        model: opts.model.clone(),
        scale: opts.scale,
        seed: opts.seed,
        robot: opts.robot.clone(),
        ..PolicySpec::new(opts.method)
    };
    let fit = spec.fit(data, proj, &|_| {})?;
    let policy = fit.policy;
    let choice = match &fit.selection {
        Some(s) => format!("{}; chosen by cross-validation, {}", s.candidates[s.chosen].regulariser, s.folds),
        None => "given".to_string(),
    };
    let t_policy = t1.elapsed().as_secs_f64();
    let pi_hat = policy.predict_all(&data.x)?;
    // σ²_π when the data hold a policy that varies, else σ²_u (Pi all zero normalises nothing).
    let (normalised_by, var) = match &data.pi {
        Some(pi) if policy_variance(pi, q) > 0.0 => ("pi", policy_variance(pi, q)),
        _ => ("u", policy_variance(&recorded, q)),
    };
    if !(var > 0.0 && var.is_finite()) {
        return Err(Error::InsufficientData(format!(
            "the recorded actions do not vary (σ²_u = {var}): there is no motion to learn from"
        )));
    }
    let mut groups = Vec::new();
    for g in &constraint.groups {
        let idx: Vec<usize> = (0..data.len()).filter(|&i| data.labels.constraint[i] == g.constraint).collect();
        let u: Vec<f64> = idx.iter().flat_map(|&i| recorded[i * q..(i + 1) * q].iter().copied()).collect();
        let n_group: Vec<DMatrix<f64>> = idx.iter().map(|&i| projections[i].clone()).collect();
        let npoe = observation_residual(&u, q, &n_group)? / (idx.len().max(1) as f64 * var);
        let file = demos.groups.iter().find(|s| s.label == g.constraint).map_or_else(String::new, |s| s.file.clone());
        groups.push(GroupReport {
            label: g.constraint,
            file,
            samples: idx.len(),
            dim: g.dim,
            dim_auto: g.dim_auto,
            spectrum: g.eigenvalues.clone(),
            npoe,
        });
    }
    let norm = data.len() as f64 * var;
    let constrained = constrained_residual(&data.u, &pi_hat, q, &projections)?;
    let ncce = consistency_sum(&data.u, &pi_hat, q);
    let report = BundleReport {
        normalised_by: normalised_by.into(),
        variance: var,
        files: demos.files.clone(),
        groups,
        policy: PolicyReport {
            method: opts.method.name().into(),
            model: policy.describe(),
            choice,
            models: match &policy {
                Policy::LocalLinear(p) => p.models(),
                Policy::Parametric(_) => 0,
            },
            scale: opts.scale,
            rtol: None,
            training_constrained_error: constrained / norm,
            training_ncce: ncce / norm,
        },
        seconds: [t_constraint, t_policy],
        task_features: opts.task_features,
    };
    let meta = BundleMeta {
        format: FORMAT.into(),
        version: VERSION,
        p,
        q,
        phi,
        state_names: demos.state_names.clone(),
        groups: demos.groups.clone(),
    };
    Ok(Bundle { meta, constraint, policy, report: Some(report) })
}

/// The task features `(R, N×R)` of `data` for the forced-action estimator, checked against the
/// bundle's `Φ_A` and robot.
fn task_features(f: TaskFeatures, data: &Dataset, phi: PhiSpec, robot: Option<&Robot>) -> Result<(usize, Vec<f64>)> {
    if let PhiSpec::Rbf(_) = phi {
        return Err(Error::Invalid(
            "task features (the forced-action estimator) take Phi_A from a robot, the data or the identity, not RBF \
             features"
                .into(),
        ));
    }
    match f {
        TaskFeatures::Data => Err(Error::Invalid(
            "task features 'data' are read from a Dataset file's Phi_b by learn-constraint; learn takes constant, \
             state or fk"
                .into(),
        )),
        TaskFeatures::Fk if robot.is_none() => Err(Error::Invalid(
            "task features 'fk' need the robot's forward kinematics: give --robot (and --jacobian)".into(),
        )),
        _ => f.evaluate(&data.x, data.p, data.q, robot, None),
    }
}
