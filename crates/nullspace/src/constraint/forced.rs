//! The closed form on forced actions (docs/methods.md §3.1, "forced action"): when the observed action holds a
//! task-space part, `u_full = A⁺b + Nπ`, and the task is linear in known features,
//! `b(x) = W_b Φ_b(x)`, then `A u_full = b` gives `[Λ  W_b] h_n = 0` with
//! `h_n = [Φ_A(x_n) u_full,n ; −Φ_b(x_n)]`. The smallest left singular vectors of `[h_1 … h_N]`
//! (the smallest eigenvectors of `Σ h_n h_nᵀ`) give `[Λ̃ W̃_b]`; their first `T` columns give `Λ̃`.
//! `S` is read from the noise-whitened spectrum, as in the closed form; the task features `Φ_b`
//! come from [`super::TaskFeatures`] or the caller.

use super::dimension::whitened_spectrum;
use super::features::PhiSpec;
use super::model::ConstraintModel;
use super::model::{ConstraintGroup, Method};
use super::scatter::{ascending_eigen, smallest_rows};
use super::statistics::{ConstraintStatistics, GroupStatistics, StatisticsKind};
use super::{check_group_actions, check_group_counts, ConstraintEstimator, ConstraintOptions};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;

/// The forced-action estimator; `ForcedAction::new(options, phi_b, r).fit(&data)`. Its task
/// features `Φ_b(x_n)` are its parameters, evaluated once for the data it is fitted on (e.g. by
/// [`super::TaskFeatures::evaluate`]).
#[derive(Debug, Clone, Default)]
pub struct ForcedAction {
    /// Its options (`phi` must be a fixed `Φ_A`: data, a robot Jacobian or the identity).
    pub options: ConstraintOptions,
    /// Task features of every sample of the data, `N×R` row-major, one row `Φ_b(x_n)` per sample.
    pub phi_b: Vec<f64>,
    /// Number of task features `R`.
    pub r: usize,
}

impl ForcedAction {
    /// An estimator with these options and the task features `phi_b` (`N×R` row-major) of the
    /// data it will be fitted on.
    pub fn new(options: ConstraintOptions, phi_b: Vec<f64>, r: usize) -> Self {
        ForcedAction { options, phi_b, r }
    }
}

impl ConstraintEstimator for ForcedAction {
    fn options(&self) -> &ConstraintOptions {
        &self.options
    }

    fn check_options(&self) -> Result<()> {
        self.options.require_fixed("forced-action estimator")?;
        if self.r == 0 {
            return Err(Error::Shape("the forced-action estimator needs at least one task feature (R ≥ 1)".into()));
        }
        Ok(())
    }

    /// Checks one group's inputs: the task features' shape and values, `U_full` present and
    /// finite, `Φ_A` usable, and at least `T + R` samples (the rows of `h_n`).
    fn check_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()> {
        let (phi_b, r) = (&self.phi_b, self.r);
        super::check_inputs(data)?;
        if r == 0 || phi_b.len() != data.len() * r {
            return Err(Error::Shape(format!(
                "task features hold {} values but {} samples × R = {r} are needed",
                phi_b.len(),
                data.len()
            )));
        }
        let u_full = data.u_full.as_ref().ok_or_else(|| {
            Error::Invalid(
                "the forced-action estimator needs the full actions U_full, which the data do not hold".into(),
            )
        })?;
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "forced-action estimator")?;
        map.check_dims(data.p, data.q).map_err(|e| e.within(format!("group {label}")))?;
        let t = map.rows(data.q);
        check_group_actions(data, ("U_full", u_full), label, idx, &o.phi, t, o.dim)?;
        if let Some(i) = idx.iter().copied().find(|&i| phi_b[i * r..(i + 1) * r].iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinite(format!("group {label}: the task features of sample {i} are not finite")));
        }
        if idx.len() < t + r {
            return Err(Error::InsufficientData(format!(
                "group {label} has {} samples but [Phi_A u_full; -Phi_b] has T + R = {t} + {r} = {} rows: \
                 at least T + R samples are needed",
                idx.len(),
                t + r
            )));
        }
        Ok(())
    }

    fn fit_checked(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "forced-action estimator")?;
        if data.u_full.is_none() {
            return Err(Error::Invalid("no U_full".into()));
        }
        let stats = GroupStatistics::forced(data, label, idx, &map, &self.phi_b, self.r);
        finish_group(&stats, o, map.spec(), map.rows(data.q))
    }
}

impl ForcedAction {
    /// The sufficient statistics of a fit on the samples of `data` (one chunk; the task features
    /// `phi_b` of this estimator are those of `data`'s samples; [`super::statistics`]): add
    /// chunks' statistics, then [`ForcedAction::finish`].
    pub fn statistics(&self, data: &Dataset) -> Result<ConstraintStatistics> {
        self.check_options()?;
        let (phi_b, r) = (&self.phi_b, self.r);
        if phi_b.len() != data.len() * r {
            return Err(Error::Shape(format!(
                "task features hold {} values but {} samples × R = {r} are needed",
                phi_b.len(),
                data.len()
            )));
        }
        let u_full = data.u_full.as_ref().ok_or_else(|| {
            Error::Invalid(
                "the forced-action estimator needs the full actions U_full, which the data do not hold".into(),
            )
        })?;
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "forced-action estimator")?;
        map.check_dims(data.p, data.q)?;
        let groups = ConstraintStatistics::chunk_groups(data, o.groups.as_deref())?;
        for (label, idx) in &groups {
            super::check_group_values(data, ("U_full", u_full), *label, idx, &o.phi)?;
            if let Some(i) = idx.iter().copied().find(|&i| phi_b[i * r..(i + 1) * r].iter().any(|v| !v.is_finite())) {
                return Err(Error::NonFinite(format!("group {label}: the task features of sample {i} are not finite")));
            }
        }
        ConstraintStatistics::of_groups(StatisticsKind::ForcedAction { r }, data, &map, &groups, |label, idx| {
            GroupStatistics::forced(data, label, idx, &map, phi_b, r)
        })
    }

    /// The model `fit` gives on the samples `stats` were taken from.
    pub fn finish(&self, stats: &ConstraintStatistics) -> Result<ConstraintModel> {
        self.check_options()?;
        let o = &self.options;
        if stats.kind != (StatisticsKind::ForcedAction { r: self.r }) || stats.phi != o.phi {
            return Err(Error::Invalid(format!(
                "statistics of {:?} on Phi_A {} cannot finish a forced-action fit with R = {} on Phi_A {}",
                stats.kind, stats.phi, self.r, o.phi
            )));
        }
        let t = stats.t;
        let fitted = stats
            .selected(o.groups.as_deref())?
            .into_iter()
            .map(|g| {
                check_group_counts("U_full", g.label, g.n, g.nonzero, t, o.dim)?;
                if g.n < t + self.r {
                    return Err(Error::InsufficientData(format!(
                        "group {} has {} samples but [Phi_A u_full; -Phi_b] has T + R = {t} + {} = {} rows: \
                         at least T + R samples are needed",
                        g.label,
                        g.n,
                        self.r,
                        t + self.r
                    )));
                }
                finish_group(g, o, stats.phi, t)
            })
            .collect::<Result<Vec<_>>>()?;
        ConstraintModel::new(stats.p, stats.q, self.model_robot(), fitted)
    }
}

/// One group's forced-action estimate from its sums (module docs).
fn finish_group(stats: &GroupStatistics, o: &ConstraintOptions, phi: PhiSpec, t: usize) -> Result<ConstraintGroup> {
    let label = stats.label;
    let d = stats.mean_scatter()?;
    let d = without_dependent_features(&d, t);
    if let Some(s) = o.dim {
        if s >= t {
            return Err(Error::Invalid(format!("group {label}: S = {s} must be smaller than the {t} rows T of Phi_A")));
        }
    }
    // S is read from the noise-whitened spectrum, as in the closed form (see `dimension`):
    // noise in u_full enters only the Φ_A u_full block, with metric mean Φ_A Φ_Aᵀ; the task
    // features are known exactly, so their block has none. Its R' directions then have
    // values inflated by `whitened_spectrum`'s tiny regulariser; they hold no constraint and
    // would swamp the rule's relative thresholds, so only the T smallest values are kept.
    let metric =
        stats.m.as_ref().ok_or_else(|| Error::Invalid("forced-action statistics without M".into()))? / stats.n as f64;
    let mut padded = DMatrix::zeros(d.nrows(), d.ncols());
    padded.view_mut((0, 0), (t, t)).copy_from(&metric);
    let mut whitened = whitened_spectrum(&d, &padded);
    whitened.truncate(t);
    let dim = o.dim.unwrap_or_else(|| o.rule.choose(&whitened).dim);
    let (rows, eigenvalues) = smallest_rows(&d, dim);
    if dim == 0 || dim >= t {
        return Err(Error::InsufficientData(format!(
            "group {label}: the spectrum of [Phi_A u_full; -Phi_b] gives S = {dim}, but 1 ≤ S < T = {t} is \
             needed; give --dim"
        )));
    }
    // Keep the first T columns and re-orthonormalise them: Ñ depends only on their row space.
    let head = DMatrix::from_fn(dim, t, |a, c| rows[a][c]);
    let svd = crate::linalg::svd(&head, false, true).ok_or_else(|| {
        Error::NonFinite(format!("group {label}: the singular vectors of the forced actions are not finite"))
    })?;
    let smax = svd.singular_values.max();
    if svd.singular_values.iter().any(|&s| s <= 1e-8 * smax.max(f64::MIN_POSITIVE)) || smax == 0.0 {
        return Err(Error::InsufficientData(format!(
            "group {label}: the task features explain the forced actions without any constraint; \
             the first T columns of the left singular vectors are rank deficient"
        )));
    }
    let vt = svd.v_t.as_ref().ok_or_else(|| Error::Invalid("SVD without V".into()))?;
    let lambda = (0..dim).map(|a| vt.row(a).iter().copied().collect()).collect();
    Ok(ConstraintGroup {
        dim,
        lambda,
        eigenvalues,
        dim_spectrum: Some(whitened),
        ..ConstraintGroup::base(label, Method::ForcedAction, phi, t, stats.n, o.dim.is_none())
    })
}

/// Restricts the scatter of `h_n = [Φ_A u_full; −Φ_b]` to task features that are linearly
/// independent on the group. A dependence `wᵀΦ_b(x_n) = 0` on every sample (a state entry that is
/// constant in the group, beside the constant feature) adds a null direction `[0; w]` that holds
/// no constraint; the block-diagonal basis `[I_T 0; 0 V]`, `V` the non-null eigenvectors of the
/// features' own scatter, removes it and leaves the first `T` columns as they are.
fn without_dependent_features(d: &DMatrix<f64>, t: usize) -> DMatrix<f64> {
    let r = d.nrows() - t;
    let (values, vectors) = ascending_eigen(&d.view((t, t), (r, r)).into_owned());
    let top = values.last().copied().unwrap_or(0.0).max(f64::MIN_POSITIVE);
    let keep: Vec<usize> = (0..r).filter(|&k| values[k] > 1e-12 * top).collect();
    if keep.len() == r {
        return d.clone();
    }
    let mut basis = DMatrix::zeros(t + r, t + keep.len());
    basis.view_mut((0, 0), (t, t)).fill_with_identity();
    for (j, &k) in keep.iter().enumerate() {
        basis.view_mut((t, t + j), (r, 1)).copy_from(&vectors.column(k));
    }
    basis.transpose() * d * basis
}
