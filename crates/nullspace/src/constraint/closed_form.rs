//! The closed-form constraint estimator (docs/methods.md §3.1; the thesis' §3.3.1 solved exactly).
//!
//! The thesis minimises `E(Λ) = ½ tr(Λ D Λᵀ)` (eq. 3.16) subject to `ΛΛᵀ = I` (eq. 3.17) by an
//! interior-point method. By the Ky Fan theorem the global minimum is attained by the eigenvectors
//! of `D` with the `S` smallest eigenvalues, so no iteration is needed.

use super::dimension::group_whitened_spectrum;
use super::model::{ConstraintGroup, Method};
use super::scatter::{group_scatter, smallest_rows};
use super::{check_group, ConstraintEstimator, ConstraintOptions};
use crate::data::Dataset;
use crate::error::Result;
use nalgebra::DMatrix;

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
        let w = group_whitened_spectrum(data, idx, &map, &d);
        Ok((o.rule.choose(&w).dim, w))
    }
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
        let d = group_scatter(data, idx, &map) / idx.len() as f64;
        super::scatter::check_finite(&d, label)?;
        // S not given: read from the noise-whitened spectrum (see `dimension`), kept for the
        // report. (Given, the metric is not computed: it would double the fit's time.)
        let (dim, whitened) = match o.dim {
            Some(s) => (s, None),
            None => {
                let w = group_whitened_spectrum(data, idx, &map, &d);
                (o.rule.choose(&w).dim, Some(w))
            }
        };
        let (lambda, eigenvalues) = smallest_rows(&d, dim);
        let (lambda, objectives) = match &o.refine {
            Some(r) => {
                let start = DMatrix::from_fn(dim, t, |s, k| lambda[s][k]);
                let refined = super::refine::refine_checked(data, idx, &map, &start, None, r, &|train| {
                    let (rows, _) = smallest_rows(&group_scatter(data, train, &map), dim);
                    Ok((DMatrix::from_fn(dim, t, |s, k| rows[s][k]), None))
                })?;
                let rows = refined.lambda.row_iter().map(|r| r.iter().copied().collect()).collect();
                (rows, Some(refined.objectives))
            }
            None => (lambda, None),
        };
        Ok(ConstraintGroup {
            dim,
            lambda,
            eigenvalues,
            objectives,
            dim_spectrum: whitened,
            ..ConstraintGroup::base(label, Method::ClosedForm, map.spec(), t, idx.len(), o.dim.is_none())
        })
    }
}
