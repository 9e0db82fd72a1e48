//! The closed-form constraint estimator (SPEC §3.1; the thesis' §3.3.1 solved exactly).
//!
//! The thesis minimises `E(Λ) = ½ tr(Λ D Λᵀ)` (eq. 3.16) subject to `ΛΛᵀ = I` (eq. 3.17) by an
//! interior-point method. By the Ky Fan theorem the global minimum is attained by the eigenvectors
//! of `D` with the `S` smallest eigenvalues, so no iteration is needed.

use super::dimension::whitened_spectrum;
use super::features::FeatureMap;
use super::model::{ConstraintGroup, ConstraintModel, Method};
use super::scatter::{ascending_eigen, scatter, scatter_blocks};
use super::{check_group, state_dependent, ConstraintOptions, GroupEstimator};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::DMatrix;

/// The closed-form estimator; `ClosedForm::new(options).fit(&data)` returns the model.
#[derive(Debug, Clone, Default)]
pub struct ClosedForm {
    /// Its options.
    pub options: ConstraintOptions,
}

/// `Λ̃` from a scatter matrix: the `dim` (given, or chosen by `rule`) eigenvectors of the smallest
/// eigenvalues, as rows; returns `(Λ̃, ascending eigenvalues, dim)`.
pub fn smallest_rows(
    d: &DMatrix<f64>,
    dim: Option<usize>,
    rule: &super::DimensionRule,
) -> (Vec<Vec<f64>>, Vec<f64>, usize) {
    let (values, vectors) = ascending_eigen(d);
    let s = dim.unwrap_or_else(|| rule.choose(&values).dim);
    let rows = (0..s).map(|k| vectors.column(k).iter().copied().collect()).collect();
    (rows, values, s)
}

impl ClosedForm {
    /// An estimator with these options.
    pub fn new(options: ConstraintOptions) -> Self {
        ClosedForm { options }
    }

    /// Fits every selected group (in parallel; the result does not depend on the thread count).
    pub fn fit(&self, data: &Dataset) -> Result<ConstraintModel> {
        self.fit_all(data)
    }

    /// The robot the model must carry: the options' (or the LWR-III) when `Φ_A` is a Jacobian.
    pub fn model_robot(&self) -> Option<Robot> {
        self.options.model_robot()
    }

    /// Checks one group's inputs (see [`super::check_group`]).
    pub fn check(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()> {
        GroupEstimator::check(self, data, label, idx)
    }

    /// Fits one group: the samples `idx` of `data`, labelled `label`.
    pub fn fit_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        self.fit_one(data, label, idx)
    }

    /// The `S` a fit would choose for the samples `idx` (labelled `label`) if `S` were not
    /// given, and the noise-whitened spectrum it reads it from (see `dimension`); for reports
    /// beside a fit with `S` given. Not for RBF features, whose `S` comes from a local spectrum.
    pub fn auto_dimension(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<(usize, Vec<f64>)> {
        GroupEstimator::check(self, data, label, idx)?;
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.feature_map(data, &robot).map_err(|_| {
            Error::Invalid(format!("group {label}: with RBF features S is read from the local action spectrum"))
        })?;
        let d = group_scatter(data, idx, &map) / idx.len() as f64;
        super::scatter::check_finite(&d, label)?;
        let w = group_whitened_spectrum(data, idx, &map, &d);
        Ok((o.rule.choose(&w).dim, w))
    }
}

impl GroupEstimator for ClosedForm {
    fn options(&self) -> &ConstraintOptions {
        &self.options
    }

    fn check(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()> {
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = match o.feature_map(data, &robot) {
            Ok(map) => map,
            Err(features) => return state_dependent::check(data, label, idx, features, o),
        };
        map.check_dims(data.p, data.q).map_err(|e| e.within(format!("group {label}")))?;
        check_group(data, label, idx, &o.phi, map.rows(data.q), o.dim)
    }

    fn fit_checked(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = match o.feature_map(data, &robot) {
            Ok(map) => map,
            Err(features) => return state_dependent::fit_group(data, label, idx, features, o),
        };
        let t = map.rows(data.q);
        let d = group_scatter(data, idx, &map) / idx.len() as f64;
        super::scatter::check_finite(&d, label)?;
        // S not given: read from the noise-whitened spectrum (see `dimension`), kept for the
        // report. (Given, the metric is not computed: it would double the fit's time.)
        let whitened = o.dim.is_none().then(|| group_whitened_spectrum(data, idx, &map, &d));
        let dim = o.dim.or_else(|| whitened.as_ref().map(|w| o.rule.choose(w).dim));
        let (lambda, eigenvalues, dim) = smallest_rows(&d, dim, &o.rule);
        let (lambda, objectives) = match &o.refine {
            Some(r) => {
                let start = DMatrix::from_fn(dim, t, |s, k| lambda[s][k]);
                let refined = super::refine::refine(data, idx, &map, &start, None, r)?;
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
            ..ConstraintGroup::base(label, Method::ClosedForm, map.kind(), t, idx.len(), o.dim.is_none())
        })
    }
}

/// `D = Σ_n Φ_A(x_n) u_n u_nᵀ Φ_A(x_n)ᵀ` over the samples `idx` (thesis eq. 3.16).
pub fn group_scatter(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>) -> DMatrix<f64> {
    scatter(idx.len(), map.rows(data.q), |j, out| {
        let i = idx[j];
        map.apply(data.x(i), map.given(data, i), data.u(i), out);
    })
}

/// The noise-whitened spectrum (see `dimension`) of the samples `idx`, whose `D/N` is `d`.
fn group_whitened_spectrum(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>, d: &DMatrix<f64>) -> Vec<f64> {
    whitened_spectrum(d, &(noise_metric(data, idx, map) / idx.len() as f64))
}

/// `Σ_n Φ_A(x_n) Φ_A(x_n)ᵀ` over the samples `idx`: what unit isotropic noise in the actions adds
/// to [`group_scatter`]'s `D` (the noise metric of `dimension`).
pub fn noise_metric(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>) -> DMatrix<f64> {
    let q = data.q;
    scatter_blocks(idx.len(), map.rows(q), q, |j, out| {
        let i = idx[j];
        map.fill_matrix(data.x(i), map.given(data, i), q, out);
    })
}
