//! The closed-form constraint estimator (docs/methods.md §3.1; the thesis' §3.3.1 solved exactly).
//!
//! The thesis minimises `E(Λ) = ½ tr(Λ D Λᵀ)` (eq. 3.16) subject to `ΛΛᵀ = I` (eq. 3.17) by an
//! interior-point method. By the Ky Fan theorem the global minimum is attained by the eigenvectors
//! of `D` with the `S` smallest eigenvalues, so no iteration is needed.

use super::dimension::whitened_spectrum;
use super::features::FeatureMap;
use super::model::ConstraintGroup;
use super::model::ConstraintModel;
use super::scatter::{ascending_eigen, group_scatter, noise_metric, smallest_rows};
use super::statistics::{ConstraintStatistics, GroupStatistics, StatisticsKind};
use super::{check_group, check_group_counts, ConstraintEstimator, ConstraintOptions};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Eigenvalues of the feature metric `M = mean_n Φ_A Φ_Aᵀ` at or below this fraction of its
/// largest are directions no sample's `Φ_A` reaches: rows of `Φ_A` that are zero, or
/// (numerically) dependent on the others, over the data.
pub const FEATURE_RANK_RTOL: f64 = 1e-13;

/// The span of `Φ_A`'s rows over some samples: an orthonormal basis `V` (`T×r`) of the range of
/// their metric `M = mean_n Φ_A Φ_Aᵀ` ([`FEATURE_RANK_RTOL`]), or `None` when it is all of
/// `R^T`. Every `ΛΦ_A` at those samples equals `(ΛV)(VᵀΦ_A)`, so the estimate is sought in that
/// span: a `Λ̃` row along a zero or dependent row of `Φ_A` constrains nothing there.
#[derive(Debug, Clone)]
pub struct FeatureSpan {
    /// The rows `T` of `Φ_A`.
    pub t: usize,
    /// The rank `r` of the rows over the samples.
    pub rank: usize,
    /// `T×r` orthonormal basis of the span; `None` when `r = T` (nothing to leave out).
    pub basis: Option<DMatrix<f64>>,
    /// The metric `M` restricted to the span (`r×r`), for the noise-whitened spectrum.
    pub metric: DMatrix<f64>,
}

impl FeatureSpan {
    /// The span of `m` (`T×T`, a mean of `Φ_A Φ_Aᵀ`).
    pub fn of_metric(m: &DMatrix<f64>) -> Self {
        let t = m.nrows();
        let (values, vectors) = ascending_eigen(m);
        let max = values.last().copied().unwrap_or(0.0);
        let kept: Vec<usize> = (0..t).filter(|&k| values[k] > FEATURE_RANK_RTOL * max && values[k] > 0.0).collect();
        if kept.len() == t {
            return FeatureSpan { t, rank: t, basis: None, metric: m.clone() };
        }
        let basis = DMatrix::from_fn(t, kept.len(), |i, j| vectors[(i, kept[j])]);
        let metric = basis.transpose() * m * &basis;
        FeatureSpan { t, rank: kept.len(), basis: Some(basis), metric: (&metric + metric.transpose()) * 0.5 }
    }

    /// The span of `Φ_A`'s rows over the samples `idx` of `data`.
    pub fn of_samples(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>) -> Self {
        Self::of_metric(&(noise_metric(data, idx, map) / idx.len().max(1) as f64))
    }

    /// `d` (`T×T`) restricted to the span, `VᵀdV`.
    pub fn restrict(&self, d: &DMatrix<f64>) -> DMatrix<f64> {
        match &self.basis {
            None => d.clone(),
            Some(v) => {
                let r = v.transpose() * d * v;
                (&r + r.transpose()) * 0.5
            }
        }
    }

    /// `Λ̃` (`S×T` rows) of a scatter `d` (`T×T`): the `s` smallest eigenvectors of `d` within
    /// the span, in `R^T`; with the ascending eigenvalues of the restricted `d` (`r` values).
    pub fn smallest_rows(&self, d: &DMatrix<f64>, s: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let (rows, values) = smallest_rows(&self.restrict(d), s);
        match &self.basis {
            None => (rows, values),
            Some(v) => {
                let full = rows.iter().map(|r| (v * nalgebra::DVector::from_column_slice(r)).iter().copied().collect());
                (full.collect(), values)
            }
        }
    }

    /// Checks a given `S` against the rank (`S < r`, as `S < T` without zero rows).
    pub fn check_dim(&self, label: i64, s: usize, phi: &str) -> Result<()> {
        if self.basis.is_some() && s >= self.rank {
            return Err(Error::Invalid(format!(
                "group {label}: S = {s} is more than Phi_A ({phi}) allows: its T = {} rows have rank {} over the group's samples ({} zero or dependent), so S must be below {}",
                self.t,
                self.rank,
                self.t - self.rank,
                self.rank
            )));
        }
        if self.rank < 2 {
            return Err(Error::Invalid(format!(
                "group {label}: the rows of Phi_A ({phi}) have rank {} over the group's samples: a constraint needs rank at least 2 (S ≥ 1 and S below it)",
                self.rank
            )));
        }
        Ok(())
    }
}

/// The closed-form estimator (thesis eqs. 3.16–3.17, solved exactly); `ClosedForm::new(options).fit(&data)`
/// ([`ConstraintEstimator::fit`]) returns the model.
#[derive(Debug, Clone, Default)]
pub struct ClosedForm {
    /// Its options.
    pub options: ConstraintOptions,
}

impl ClosedForm {
    /// An estimator with these options (`phi` a fixed `Φ_A`: not RBF features, which are the
    /// [`super::StateDependent`] estimator's).
    pub fn new(options: ConstraintOptions) -> Self {
        ClosedForm { options }
    }

    /// The `S` a fit would choose for the samples `idx` (labelled `label`) if `S` were not
    /// given, and the noise-whitened spectrum it reads it from (see `dimension`); for reports
    /// beside a fit with `S` given.
    pub fn auto_dimension(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<(usize, Vec<f64>)> {
        self.check_options()?;
        self.check_group(data, label, idx)?;
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "closed form")?;
        let d = group_scatter(data, idx, &map) / idx.len() as f64;
        super::scatter::check_finite(&d, label)?;
        let span = FeatureSpan::of_samples(data, idx, &map);
        span.check_dim(label, 1, &map.spec().to_string())?;
        let w = whitened_spectrum(&span.restrict(&d), &span.metric);
        Ok((auto_dim(&o.rule, &w, data.q), w))
    }
}

/// `S` read from the whitened spectrum `w` by `rule`, never above `Q − 1` (a constraint of rank
/// `Q` leaves no null space).
pub(crate) fn auto_dim(rule: &super::DimensionRule, w: &[f64], q: usize) -> usize {
    rule.choose(w).dim.min(q.saturating_sub(1)).max(1)
}

impl ConstraintEstimator for ClosedForm {
    fn options(&self) -> &ConstraintOptions {
        &self.options
    }

    fn check_options(&self) -> Result<()> {
        self.options.require_fixed("closed form")
    }

    fn check_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()> {
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "closed form")?;
        map.check_dims(data.p, data.q).map_err(|e| e.within(format!("group {label}")))?;
        check_group(data, label, idx, &o.phi, map.rows(data.q), o.dim)
    }

    fn fit_checked(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "closed form")?;
        let t = map.rows(data.q);
        let stats = GroupStatistics::closed_form(data, label, idx, &map);
        let group = stats.finish_closed_form(o.dim, &o.rule, map.spec(), t, data.q)?;
        let Some(r) = &o.refine else { return Ok(group) };
        let dim = group.dim;
        // the folds' closed forms in the same span of Φ_A's rows as the group's
        let span = stats.span()?;
        let start = DMatrix::from_fn(dim, t, |s, k| group.lambda[s][k]);
        let refined = super::refine::refine_checked(data, idx, &map, &start, None, r, &|train| {
            let (rows, _) = span.smallest_rows(&group_scatter(data, train, &map), dim);
            Ok((DMatrix::from_fn(dim, t, |s, k| rows[s][k]), None))
        })?;
        let lambda = refined.lambda.row_iter().map(|r| r.iter().copied().collect()).collect();
        Ok(ConstraintGroup { lambda, objectives: Some(refined.objectives), ..group })
    }
}

impl ClosedForm {
    /// The sufficient statistics of a fit on the samples of `data` (one chunk of a larger data
    /// set; [`super::statistics`]): add chunks' statistics, then [`ClosedForm::finish`]. Checks
    /// the inputs sample by sample as `fit` does; counts are checked by `finish`.
    pub fn statistics(&self, data: &Dataset) -> Result<ConstraintStatistics> {
        self.check_options()?;
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.fixed_map(data, &robot, "closed form")?;
        map.check_dims(data.p, data.q)?;
        let groups = ConstraintStatistics::chunk_groups(data, o.groups.as_deref())?;
        for (label, idx) in &groups {
            super::check_group_values(data, ("U", &data.u), *label, idx, &o.phi)?;
        }
        ConstraintStatistics::of_groups(StatisticsKind::ClosedForm, data, &map, &groups, |label, idx| {
            GroupStatistics::closed_form(data, label, idx, &map)
        })
    }

    /// The model `fit` gives on the samples `stats` were taken from (the closed form; the
    /// refinement, an iteration over the samples, is not applied: [`super::statistics`]).
    pub fn finish(&self, stats: &ConstraintStatistics) -> Result<ConstraintModel> {
        self.check_options()?;
        let o = &self.options;
        if stats.kind != StatisticsKind::ClosedForm {
            return Err(Error::Invalid(format!("statistics of {:?} cannot finish a closed-form fit", stats.kind)));
        }
        if stats.phi != o.phi {
            return Err(Error::Invalid(format!(
                "the statistics were taken with Phi_A {} but the estimator's is {}",
                stats.phi, o.phi
            )));
        }
        let groups = stats.selected(o.groups.as_deref())?;
        let fitted = groups
            .par_iter()
            .map(|g| {
                check_group_counts("U", g.label, g.n, g.nonzero, stats.t, o.dim)?;
                g.finish_closed_form(o.dim, &o.rule, stats.phi, stats.t, stats.q)
            })
            .collect::<Result<Vec<_>>>()?;
        ConstraintModel::new(stats.p, stats.q, self.model_robot(), fitted)
    }
}
