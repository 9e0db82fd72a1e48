//! The baseline estimator ([`super::baseline`], docs/methods.md §3.2) behind the same interface as the
//! closed form: `Baseline::new(options, baseline_options).fit(&data)` returns a
//! `ConstraintModel` whose groups carry the fitted angles.
//!
//! `Φ_A` from the data, a robot Jacobian or the identity gives constant (state-independent)
//! angles. `--phi rbf:K` (no Jacobian known) gives the literature's state-dependent variant:
//! `Φ_A = I_Q` and angles linear in `K` normalised RBF features of the state (`rbf:auto` uses
//! [`AUTO_ANGLE_FEATURES`]).

use super::baseline::{fit_group as fit_angles, BaselineOptions};
use super::features::{FeatureMap, PhiSpec, RbfFeatures};
use super::model::{ConstraintGroup, GroupEstimate, Method};
use super::scatter::{group_scatter, smallest_rows};
use super::{check_group, ConstraintEstimator, ConstraintOptions};
use crate::cluster::Rbf;
use crate::data::Dataset;
use crate::error::Result;
use nalgebra::DVector;

/// RBF features of the state-dependent angles under `rbf:auto`.
pub const AUTO_ANGLE_FEATURES: usize = 10;

/// The baseline estimator; see the module docs.
#[derive(Debug, Clone, Default)]
pub struct Baseline {
    /// Options shared with the closed form (`dim` overrides `baseline.dim`).
    pub options: ConstraintOptions,
    /// The baseline's own hyper-parameters.
    pub baseline: BaselineOptions,
}

impl Baseline {
    /// An estimator with these options.
    pub fn new(options: ConstraintOptions, baseline: BaselineOptions) -> Self {
        Baseline { options, baseline }
    }

    /// Angle features for `rbf:K` sources.
    fn angle_features(&self) -> Option<usize> {
        match &self.options.phi {
            PhiSpec::Rbf(RbfFeatures::Fixed(k)) => Some(*k),
            PhiSpec::Rbf(RbfFeatures::Auto) => Some(AUTO_ANGLE_FEATURES),
            _ => None,
        }
    }

    fn map<'a>(&self, data: &Dataset, robot: &'a crate::robot::Robot) -> FeatureMap<'a> {
        // RBF features make the angles state dependent; the rows then act on u itself.
        self.options.phi.fixed_map(data.phi_rows().unwrap_or(0), robot).unwrap_or(FeatureMap::Identity)
    }
}

impl ConstraintEstimator for Baseline {
    fn options(&self) -> &ConstraintOptions {
        &self.options
    }

    fn check_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()> {
        let robot = self.options.robot_or_default();
        let map = self.map(data, &robot);
        map.check_dims(data.p, data.q).map_err(|e| e.within(format!("group {label}")))?;
        super::check_dim_leaves_null_space(label, self.options.dim, data.q)?;
        check_group(data, label, idx, &self.options.phi, map.rows(data.q), self.options.dim)
    }

    fn fit_checked(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = self.map(data, &robot);
        let t = map.rows(data.q);
        let v: Vec<DVector<f64>> = idx
            .iter()
            .map(|&i| {
                let mut out = DVector::zeros(t);
                map.apply(data.x(i), map.given(data, i), data.u(i), out.as_mut_slice());
                out
            })
            .collect();
        let angle_rbf = match self.angle_features() {
            Some(k) => {
                let xs: Vec<f64> = idx.iter().flat_map(|&i| data.x(i).iter().copied()).collect();
                Some(Rbf::fit(&xs, data.p, k, o.rbf.seed).map_err(|e| e.within(format!("group {label}")))?)
            }
            None => None,
        };
        let features: Option<Vec<DVector<f64>>> =
            angle_rbf.as_ref().map(|r| idx.iter().map(|&i| r.features(data.x(i))).collect());
        let mut bo = self.baseline.clone();
        if o.dim.is_some() {
            bo.dim = o.dim;
        }
        let fitted = fit_angles(&v, features.as_deref(), &bo).map_err(|e| e.within(format!("group {label}")))?;
        // The spectrum of D, reported beside the closed form's for comparison.
        let d = group_scatter(data, idx, &map) / idx.len() as f64;
        let (_, eigenvalues) = smallest_rows(&d, 1);
        let lambda = if angle_rbf.is_some() {
            Vec::new()
        } else {
            let l = fitted.try_lambda(None).map_err(|e| e.within(format!("group {label}")))?;
            l.row_iter().map(|r| r.iter().copied().collect()).collect()
        };
        Ok(ConstraintGroup {
            dim: fitted.dim(),
            lambda,
            eigenvalues,
            estimate: GroupEstimate::Angles { angles: fitted, rbf: angle_rbf },
            ..ConstraintGroup::base(label, Method::Baseline, map.spec(), t, idx.len(), o.dim.is_none())
        })
    }
}
