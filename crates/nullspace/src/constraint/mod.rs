//! Learning the constraint `Λ̃` (docs/methods.md §3), one estimate per constraint group, and the projection
//! `Ñ(x)` it implies.
//!
//! - [`ClosedForm`]: the thesis' estimator (§3.3.1) solved exactly: the rows of `Λ̃` are the
//!   eigenvectors of `D = Σ_n Φ_A u_n u_nᵀ Φ_Aᵀ` with the `S` smallest eigenvalues (Ky Fan).
//! - [`ForcedAction`]: the same on full actions with a task-space part linear in known features
//!   ([`TaskFeatures`]).
//! - [`StateDependent`]: RBF features `φ(x) ⊗ I_Q` for a state-dependent constraint without a
//!   known Jacobian, normalised over the data.
//! - [`Baseline`]: the literature's hyperspherical-angle estimator, for comparison.
//!
//! Every estimator implements [`ConstraintEstimator`]: configured once, then
//! `fit(&data) -> ConstraintModel`. [`exact`] picks the closed form or, for RBF features, the
//! state-dependent estimator.

pub mod baseline;
pub mod baseline_estimator;
pub mod closed_form;
pub mod diagnostics;
pub mod dimension;
pub mod features;
pub mod forced;
pub mod model;
pub mod refine;
pub mod scatter;
pub mod selection;
pub mod spec;
pub mod state_dependent;
pub mod statistics;
pub mod task_features;

pub use baseline::BaselineOptions;
pub use baseline_estimator::Baseline;
pub use closed_form::ClosedForm;
pub use dimension::{DimensionChoice, DimensionRule};
pub use features::{FeatureMap, PhiSpec, RbfFeatures};
pub use forced::ForcedAction;
pub use model::{ConstraintGroup, ConstraintModel, GroupEstimate, GroupLambda, Method, Normalisation};
pub use refine::{Objectives, RefineOptions};
pub use selection::{Candidate, Selection};
pub use spec::{ConstraintFit, ConstraintSpec, Estimator};
pub use state_dependent::{RbfOptions, StateDependent};
pub use statistics::ConstraintStatistics;
pub use task_features::TaskFeatures;

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Options shared by every constraint estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintOptions {
    /// Where `Φ_A` comes from.
    pub phi: PhiSpec,
    /// The constraint dimension `S`; `None` chooses it from the spectrum with `rule`.
    pub dim: Option<usize>,
    /// Rule for the automatic choice of `S`.
    pub rule: DimensionRule,
    /// Settings of the RBF variant (used when `phi` is RBF).
    pub rbf: RbfOptions,
    /// Fit only these groups (labels); `None` fits every group of the data.
    pub groups: Option<Vec<i64>>,
    /// The robot whose Jacobians `PhiSpec::Jacobian` and `Axes` use; `None`: the LWR-III.
    pub robot: Option<Robot>,
    /// Refine the closed form on the projection error ([`refine`]); `None`: the closed form as is.
    #[serde(default)]
    pub refine: Option<RefineOptions>,
}

impl Default for ConstraintOptions {
    /// `Φ_A` from the data, `S` chosen from the spectrum, every group.
    fn default() -> Self {
        ConstraintOptions {
            phi: PhiSpec::Data,
            dim: None,
            rule: DimensionRule::default(),
            rbf: RbfOptions::default(),
            groups: None,
            robot: None,
            refine: None,
        }
    }
}

impl ConstraintOptions {
    /// Options with `Φ_A` from `phi` and everything else default.
    pub fn with_phi(phi: PhiSpec) -> Self {
        ConstraintOptions { phi, ..Default::default() }
    }

    /// The robot for Jacobian features: the given one, or the LWR-III.
    pub fn robot_or_default(&self) -> Robot {
        self.robot.clone().unwrap_or_else(Robot::lwr3)
    }

    /// The robot a fitted model must carry: [`ConstraintOptions::robot_or_default`] when `Φ_A` is
    /// a Jacobian of it, otherwise none.
    pub fn model_robot(&self) -> Option<Robot> {
        self.phi.uses_robot().then(|| self.robot_or_default())
    }

    /// The fixed feature map `Φ_A(x)` the options ask for on `data`, with `robot` for the
    /// Jacobians; for RBF features, which are fitted per group by [`StateDependent`], the error
    /// of [`ConstraintOptions::require_fixed`].
    pub fn fixed_map<'r>(&self, data: &Dataset, robot: &'r Robot, estimator: &str) -> Result<FeatureMap<'r>> {
        self.phi.fixed_map(data.phi_rows().unwrap_or(0), robot).ok_or_else(|| self.not_fixed(estimator))
    }

    /// Checks that `phi` is a fixed `Φ_A` (data, a robot Jacobian or the identity), as
    /// `estimator` needs; the message names it.
    pub fn require_fixed(&self, estimator: &str) -> Result<()> {
        match self.phi {
            PhiSpec::Rbf(_) => Err(self.not_fixed(estimator)),
            _ => Ok(()),
        }
    }

    /// Refines every closed-form estimate on the projection error with `refine` (`None`: off).
    pub fn refine(mut self, refine: Option<RefineOptions>) -> Self {
        self.refine = refine;
        self
    }

    fn not_fixed(&self, estimator: &str) -> Error {
        Error::Invalid(format!(
            "the {estimator} takes Phi_A from the data, a robot Jacobian or the identity; \
             RBF features ({}) are the state-dependent estimator's",
            self.phi
        ))
    }

    /// Sets the constraint dimension `S` (`None`: choose from the spectrum).
    pub fn dim(mut self, dim: Option<usize>) -> Self {
        self.dim = dim;
        self
    }
}

/// Checks the shapes of the arrays an estimator reads (`X`, `U`, `Phi_A`, the constraint labels).
/// Values are checked per group (`check_group`); arrays only used for evaluation (`Pi`, `N`,
/// `U_full`) are not read, so not checked, by a fit.
pub fn check_inputs(data: &Dataset) -> Result<()> {
    let n = data.len();
    if data.p == 0 || data.q == 0 {
        return Err(Error::Shape("state and action dimensions must be positive".into()));
    }
    if data.x.len() != n * data.p {
        return Err(Error::Shape(format!("X holds {} values, not a multiple of P = {}", data.x.len(), data.p)));
    }
    if data.u.len() != n * data.q {
        return Err(Error::Shape(format!("U holds {} values but X has {n} samples of Q = {}", data.u.len(), data.q)));
    }
    if data.labels.constraint.len() != n {
        return Err(Error::Shape(format!("{} constraint labels for {n} samples", data.labels.constraint.len())));
    }
    Ok(())
}

/// A constraint estimator (thesis §3.3): configured once, then fitted on a [`Dataset`], one
/// estimate `Λ̃` per constraint group. `fit` checks the options once, then every group's inputs
/// (in label order, so an error names the first bad group), then fits the groups in parallel (the
/// result does not depend on the thread count). A front end that reports per group calls
/// [`ConstraintEstimator::check_options`], [`ConstraintEstimator::check_group`] and
/// [`ConstraintEstimator::fit_checked`] itself.
pub trait ConstraintEstimator: Sync {
    /// Its shared options.
    fn options(&self) -> &ConstraintOptions;

    /// Checks the options, independent of any data (e.g. the closed form refuses RBF features).
    fn check_options(&self) -> Result<()> {
        Ok(())
    }

    /// Checks one group's inputs (the samples `idx` labelled `label`); the message names the group.
    fn check_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()>;

    /// Fits one group whose inputs have passed [`ConstraintEstimator::check_group`].
    fn fit_checked(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup>;

    /// The robot the fitted model carries: the options' (or the LWR-III) when `Φ_A` is one of
    /// its Jacobians, otherwise none.
    fn model_robot(&self) -> Option<Robot> {
        self.options().model_robot()
    }

    /// Fits every selected group ([`ConstraintOptions::groups`]) of `data`.
    fn fit(&self, data: &Dataset) -> Result<ConstraintModel> {
        self.check_options()?;
        let groups = select_groups(data, self.options().groups.as_deref())?;
        for (label, idx) in &groups {
            self.check_group(data, *label, idx)?;
        }
        check_inputs(data)?;
        use rayon::prelude::*;
        let fitted: Vec<ConstraintGroup> =
            groups.par_iter().map(|(label, idx)| self.fit_checked(data, *label, idx)).collect::<Result<_>>()?;
        ConstraintModel::new(data.p, data.q, self.model_robot(), fitted)
    }

    /// Fits one group: the samples `idx` of `data`, labelled `label`.
    fn fit_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        self.check_options()?;
        self.check_group(data, label, idx)?;
        check_inputs(data)?;
        self.fit_checked(data, label, idx)
    }
}

/// The exact estimator for `options`: the [`ClosedForm`] on a fixed `Φ_A`, the
/// [`StateDependent`] estimator on RBF features (`--phi rbf:K`).
pub fn exact(options: ConstraintOptions) -> Box<dyn ConstraintEstimator> {
    match options.phi {
        PhiSpec::Rbf(_) => Box::new(StateDependent::new(options)),
        _ => Box::new(ClosedForm::new(options)),
    }
}

/// The groups to fit: `(label, sample indices)` in ascending label order; a requested label with
/// no samples is an error naming it.
pub fn select_groups(data: &Dataset, wanted: Option<&[i64]>) -> Result<Vec<(i64, Vec<usize>)>> {
    if data.is_empty() {
        return Err(Error::InsufficientData("the data hold no samples, so there is no constraint group to fit".into()));
    }
    check_inputs(data)?;
    let all = data.groups();
    match wanted {
        None => Ok(all.into_iter().collect()),
        Some(w) => {
            let mut w = w.to_vec();
            w.sort_unstable();
            w.dedup();
            w.into_iter()
                .map(|g| match all.get(&g) {
                    Some(idx) => Ok((g, idx.clone())),
                    None => Err(Error::InsufficientData(format!("group {g} has no samples in the data"))),
                })
                .collect()
        }
    }
}

/// Checks one group's inputs before fitting: samples present, finite and not all zero actions,
/// at least `T` samples, `Φ_A` matching `U`, and `1 ≤ S < T`. Every message names the group.
pub(crate) fn check_group(
    data: &Dataset,
    label: i64,
    idx: &[usize],
    phi: &PhiSpec,
    t: usize,
    dim: Option<usize>,
) -> Result<()> {
    check_group_actions(data, ("U", &data.u), label, idx, phi, t, dim)
}

/// A given `S` below the action dimension `Q`: a constraint of `Q` or more rows leaves no null
/// space (`Ñ = 0`) for the null-space actions `U` to come from.
pub(crate) fn check_dim_leaves_null_space(label: i64, dim: Option<usize>, q: usize) -> Result<()> {
    match dim {
        Some(s) if s >= q => Err(Error::Invalid(format!(
            "group {label}: S = {s} leaves no null space for actions of Q = {q} dimensions (Ñ = 0): S must be below {q}"
        ))),
        _ => Ok(()),
    }
}

/// [`check_group`] with the actions the estimator reads given as `(name, N×Q values)`: `U`, or
/// `U_full` for the forced-action estimator.
pub(crate) fn check_group_actions(
    data: &Dataset,
    (name, actions): (&str, &[f64]),
    label: i64,
    idx: &[usize],
    phi: &PhiSpec,
    t: usize,
    dim: Option<usize>,
) -> Result<()> {
    check_group_values(data, (name, actions), label, idx, phi)?;
    check_group_counts(name, label, idx.len(), any_nonzero_action(actions, data.q, idx), t, dim)
}

/// The checks of [`check_group_actions`] that hold sample by sample (so also on any chunk of a
/// group): indices in range, the actions `name` and the states `Φ_A` reads finite, `Phi_A` of the
/// data present, of a matching shape and finite.
pub(crate) fn check_group_values(
    data: &Dataset,
    (name, actions): (&str, &[f64]),
    label: i64,
    idx: &[usize],
    phi: &PhiSpec,
) -> Result<()> {
    if idx.is_empty() {
        return Err(Error::InsufficientData(format!("group {label} has no samples")));
    }
    let q = data.q;
    if let Some(&i) = idx.iter().find(|&&i| i >= data.len()) {
        return Err(Error::Shape(format!("group {label}: sample index {i} but the data have {} samples", data.len())));
    }
    if actions.len() != data.len() * q {
        return Err(Error::Shape(format!(
            "group {label}: {name} holds {} values, not {} samples × Q = {q}",
            actions.len(),
            data.len()
        )));
    }
    // in parallel, the first bad sample in `idx` order (the message a sequential scan gives)
    // without an early exit, so that the scan vectorises (the data are finite but for a mistake)
    let finite = |v: &[f64]| v.iter().fold(true, |ok, a| ok & a.is_finite());
    let reads_state = phi.reads_state();
    let bad = idx
        .par_iter()
        .position_first(|&i| !finite(&actions[i * q..(i + 1) * q]) || (reads_state && !finite(data.x(i))));
    if let Some(pos) = bad {
        let i = idx[pos];
        let u = &actions[i * q..(i + 1) * q];
        if let Some(k) = u.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("group {label}: {name} of sample {i} holds {} in column {k}", u[k])));
        }
        let x = data.x(i);
        let k = x.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(Error::NonFinite(format!("group {label}: X of sample {i} holds {} in column {k}", x[k])));
    }
    check_group_phi(data, label, idx, phi)
}

/// Whether any of the actions `idx` (rows of `Q` values) is not zero.
pub(crate) fn any_nonzero_action(actions: &[f64], q: usize, idx: &[usize]) -> bool {
    idx.par_iter().any(|&i| actions[i * q..(i + 1) * q].iter().any(|&v| v != 0.0))
}

/// The checks of [`check_group_actions`] on the `Phi_A` of the data (with `phi` data): present,
/// of a matching shape, finite on the samples `idx`.
pub(crate) fn check_group_phi(data: &Dataset, label: i64, idx: &[usize], phi: &PhiSpec) -> Result<()> {
    let q = data.q;
    let finite = |v: &[f64]| v.iter().fold(true, |ok, a| ok & a.is_finite());
    if *phi == PhiSpec::Data {
        match &data.phi_a {
            None => {
                return Err(Error::Invalid(format!(
                    "group {label}: Phi_A is to come from the data but the data hold no Phi_A"
                )))
            }
            Some((tt, v)) if v.len() != data.len() * tt * q => {
                return Err(Error::Shape(format!(
                "group {label}: Phi_A holds {} values but U has {} samples of Q = {q}, so {tt}×{q} matrices need {}",
                v.len(),
                data.len(),
                data.len() * tt * q
            )))
            }
            Some(_) => {}
        }
        if let Some((tt, v)) = &data.phi_a {
            let w = tt * q;
            if let Some(i) = idx.par_iter().copied().find_first(|&i| !finite(&v[i * w..(i + 1) * w])) {
                return Err(Error::NonFinite(format!(
                    "group {label}: Phi_A of sample {i} holds NaN or infinite values"
                )));
            }
        }
    }
    Ok(())
}

/// The checks of [`check_group_actions`] on a group's counts: some action `name` not zero, `T ≥ 2`,
/// `1 ≤ S < T` and at least `T` samples (`n`); also what finishing statistics checks on the sums.
pub(crate) fn check_group_counts(
    name: &str,
    label: i64,
    n: usize,
    any_nonzero: bool,
    t: usize,
    dim: Option<usize>,
) -> Result<()> {
    if !any_nonzero {
        return Err(Error::InsufficientData(format!(
            "group {label}: every action {name} is zero, so the data show nothing of the constraint"
        )));
    }
    if t < 2 {
        return Err(Error::Invalid(format!(
            "group {label}: Phi_A has T = {t} row; a constraint needs T ≥ 2 (S ≥ 1 and S < T)"
        )));
    }
    if let Some(s) = dim {
        if s == 0 {
            return Err(Error::Invalid(format!("group {label}: the constraint dimension S must be at least 1")));
        }
        if s >= t {
            return Err(Error::Invalid(format!("group {label}: S = {s} must be smaller than the {t} rows T of Phi_A")));
        }
    }
    if n < t {
        return Err(Error::InsufficientData(format!(
            "group {label} has {n} samples but Phi_A has T = {t} rows: at least T samples are needed"
        )));
    }
    Ok(())
}
