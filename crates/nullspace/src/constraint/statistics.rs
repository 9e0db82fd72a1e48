//! Sufficient statistics of the closed-form estimators (docs/distributed.md): everything a fit
//! reads from the samples is a sum over them, so a fit splits over chunks of the data exactly.
//!
//! Per constraint group the closed form reads `D = Σ_n Φ_A u_n u_nᵀ Φ_Aᵀ` (thesis eq. 3.16), the
//! noise metric `M = Σ_n Φ_A Φ_Aᵀ` when `S` is chosen from the whitened spectrum, the sample
//! count and whether any action is not zero; the forced-action estimator reads the same with
//! `h_n = [Φ_A u_full; −Φ_b]` in place of `Φ_A u`; the diagnostics read `Σ_n u_n u_nᵀ`.
//! [`ConstraintStatistics`] holds them for the groups of one chunk; [`ConstraintStatistics::add`]
//! sums two chunks' (associative and commutative up to the rounding order); the estimators'
//! `finish` solves what `fit` solves. `fit` itself is the statistics of all the samples followed
//! by the same finish, so the two agree to the rounding of the sums.
//!
//! Not sums, so not here: the refinement on the projection error (an iteration over the samples,
//! `refine`), RBF features (`rbf:K`: centres placed by k-means on each group's states) and the
//! baseline (an iterative fit).

use super::dimension::whitened_spectrum;
use super::features::{FeatureMap, PhiSpec};
use super::model::{ConstraintGroup, ConstraintModel, Method};
use super::scatter::{check_finite, group_scatter, noise_metric, scatter};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// The sums one group's closed-form fit reads (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupStatistics {
    /// The group's `constraint` label.
    pub label: i64,
    /// Samples summed.
    pub n: usize,
    /// Whether any action the estimator reads (`U`, or `U_full`) is not zero.
    pub nonzero: bool,
    /// `D = Σ v_n v_nᵀ` (`T×T`, or `(T+R)×(T+R)` for the forced action).
    pub d: DMatrix<f64>,
    /// The noise metric `Σ Φ_A Φ_Aᵀ` (`T×T`), when `S` is chosen from the spectrum (always for the
    /// forced action).
    pub m: Option<DMatrix<f64>>,
    /// `Σ u_n u_nᵀ` (`Q×Q`) of the observed actions, for the diagnostics' rank; kept by
    /// [`ConstraintStatistics`], not by a plain fit.
    pub actions: Option<DMatrix<f64>>,
}

impl GroupStatistics {
    /// The closed form's sums over the samples `idx` of group `label`, `M` among them (the span
    /// of `Φ_A`'s rows, and the whitened spectrum when `S` is chosen, are read from it).
    pub fn closed_form(data: &Dataset, label: i64, idx: &[usize], map: &FeatureMap<'_>) -> Self {
        GroupStatistics {
            label,
            n: idx.len(),
            nonzero: super::any_nonzero_action(&data.u, data.q, idx),
            d: group_scatter(data, idx, map),
            m: Some(noise_metric(data, idx, map)),
            actions: None,
        }
    }

    /// The forced-action estimator's sums over the samples `idx` of group `label`: the scatter of
    /// `h_n = [Φ_A u_full; −Φ_b]` and `M`; `phi_b` holds `R` task features per sample of `data`.
    pub fn forced(data: &Dataset, label: i64, idx: &[usize], map: &FeatureMap<'_>, phi_b: &[f64], r: usize) -> Self {
        let q = data.q;
        let t = map.rows(q);
        let u_full = data.u_full.as_deref().unwrap_or(&[]);
        let d = scatter(idx.len(), t + r, |j, out| {
            let i = idx[j];
            map.apply(data.x(i), map.given(data, i), &u_full[i * q..(i + 1) * q], &mut out[..t]);
            for (o, &b) in out[t..].iter_mut().zip(&phi_b[i * r..(i + 1) * r]) {
                *o = -b;
            }
        });
        GroupStatistics {
            label,
            n: idx.len(),
            nonzero: super::any_nonzero_action(u_full, q, idx),
            d,
            m: Some(noise_metric(data, idx, map)),
            actions: None,
        }
    }

    /// Adds the sums of `other` (the same group, shapes checked by the caller).
    fn add(&mut self, other: &GroupStatistics) {
        self.n += other.n;
        self.nonzero |= other.nonzero;
        self.d += &other.d;
        if let (Some(m), Some(o)) = (&mut self.m, &other.m) {
            *m += o;
        }
        if let (Some(a), Some(o)) = (&mut self.actions, &other.actions) {
            *a += o;
        }
    }

    /// `D/N`, checked for overflow and underflow.
    pub fn mean_scatter(&self) -> Result<DMatrix<f64>> {
        let d = &self.d / self.n as f64;
        check_finite(&d, self.label)?;
        Ok(d)
    }

    /// The closed form's estimate from these sums (thesis eqs. 3.16–3.17 by Ky Fan; `S` given
    /// as `dim` or chosen by `rule` from the noise-whitened spectrum), before any refinement.
    pub fn finish_closed_form(
        &self,
        dim: Option<usize>,
        rule: &super::DimensionRule,
        phi: PhiSpec,
        t: usize,
        q: usize,
    ) -> Result<ConstraintGroup> {
        let d = self.mean_scatter()?;
        let auto = dim.is_none();
        // Λ̃ in the span of Φ_A's rows over the samples (zero or dependent rows left out)
        let span = self.span()?;
        span.check_dim(self.label, dim.unwrap_or(1), &phi.to_string())?;
        super::check_dim_leaves_null_space(self.label, dim, q)?;
        // S not given: read from the noise-whitened spectrum (see `dimension`), kept for the
        // report.
        let (dim, whitened) = match dim {
            Some(s) => (s, None),
            None => {
                let w = whitened_spectrum(&span.restrict(&d), &span.metric);
                (super::closed_form::auto_dim(rule, &w, q), Some(w))
            }
        };
        let (lambda, eigenvalues) = span.smallest_rows(&d, dim);
        Ok(ConstraintGroup {
            dim,
            lambda,
            eigenvalues,
            dim_spectrum: whitened,
            feature_rank: span.basis.is_some().then_some(span.rank),
            ..ConstraintGroup::base(self.label, Method::ClosedForm, phi, t, self.n, auto)
        })
    }

    /// The span of `Φ_A`'s rows over the summed samples, from `M`
    /// ([`super::closed_form::FeatureSpan`]).
    pub fn span(&self) -> Result<super::closed_form::FeatureSpan> {
        let m = self.m.as_ref().ok_or_else(|| Error::Invalid("statistics without the noise metric M".into()))?;
        Ok(super::closed_form::FeatureSpan::of_metric(&(m / self.n.max(1) as f64)))
    }
}

/// Which estimator a [`ConstraintStatistics`] is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "estimator")]
pub enum StatisticsKind {
    /// The closed form ([`super::ClosedForm`]).
    ClosedForm,
    /// The forced-action estimator ([`super::ForcedAction`]) with `r` task features.
    ForcedAction {
        /// Number of task features `R`.
        r: usize,
    },
}

/// The sufficient statistics of a closed-form (or forced-action) fit over one chunk of samples,
/// per constraint group (module docs): `a.add(&b)` then the estimator's `finish` gives the model
/// its `fit` gives on the samples of both. Serialises to JSON (`serde`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintStatistics {
    /// The estimator the sums are for.
    pub kind: StatisticsKind,
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// Rows `T` of `Φ_A`.
    pub t: usize,
    /// The `Φ_A` the sums were taken with.
    pub phi: PhiSpec,
    /// Per group, in ascending label order.
    pub groups: Vec<GroupStatistics>,
}

impl ConstraintStatistics {
    /// The statistics of the groups `groups` (label, sample indices) of `data`; every group's
    /// sample-wise inputs are checked (counts are checked by `finish`, on the sums).
    pub(crate) fn of_groups(
        kind: StatisticsKind,
        data: &Dataset,
        map: &FeatureMap<'_>,
        groups: &[(i64, Vec<usize>)],
        group: impl Fn(i64, &[usize]) -> GroupStatistics + Sync,
    ) -> Result<Self> {
        use rayon::prelude::*;
        let groups = groups
            .par_iter()
            .map(|(label, idx)| {
                let mut g = group(*label, idx);
                let q = data.q;
                let mut s = DMatrix::<f64>::zeros(q, q);
                for &i in idx {
                    let u = data.u_view(i);
                    s += u * u.transpose();
                }
                g.actions = Some(s);
                g
            })
            .collect();
        Ok(ConstraintStatistics { kind, p: data.p, q: data.q, t: map.rows(data.q), phi: map.spec(), groups })
    }

    /// The groups of `data` to sum, as `fit` selects them (`wanted`: only these labels) but
    /// without the error for a wanted group this chunk does not hold.
    pub(crate) fn chunk_groups(data: &Dataset, wanted: Option<&[i64]>) -> Result<Vec<(i64, Vec<usize>)>> {
        super::check_inputs(data)?;
        Ok(data.groups().into_iter().filter(|(l, _)| wanted.is_none_or(|w| w.contains(l))).collect())
    }

    /// Adds the sums of `other` (another chunk of the same estimator): groups present in both are
    /// summed, the others kept. An error when the two are for different estimators or shapes.
    pub fn add(&mut self, other: &ConstraintStatistics) -> Result<()> {
        if (self.kind, self.p, self.q, self.t, self.phi) != (other.kind, other.p, other.q, other.t, other.phi) {
            return Err(Error::Invalid(format!(
                "cannot add constraint statistics of different fits ({:?}, P = {}, Q = {}, T = {}, Phi_A {} and \
                 {:?}, P = {}, Q = {}, T = {}, Phi_A {})",
                self.kind, self.p, self.q, self.t, self.phi, other.kind, other.p, other.q, other.t, other.phi
            )));
        }
        for g in &other.groups {
            if g.m.is_some() != self.groups.first().map_or(g.m.is_some(), |s| s.m.is_some()) {
                return Err(Error::Invalid("cannot add statistics taken with and without the noise metric".into()));
            }
            match self.groups.binary_search_by_key(&g.label, |s| s.label) {
                Ok(k) => self.groups[k].add(g),
                Err(k) => self.groups.insert(k, g.clone()),
            }
        }
        Ok(())
    }

    /// The statistics of `self` and `other`, as [`ConstraintStatistics::add`].
    pub fn sum(mut self, other: &ConstraintStatistics) -> Result<Self> {
        self.add(other)?;
        Ok(self)
    }

    /// Samples summed over every group.
    pub fn samples(&self) -> usize {
        self.groups.iter().map(|g| g.n).sum()
    }

    /// The groups to finish: all, or the `wanted` labels (each must be present).
    pub(crate) fn selected(&self, wanted: Option<&[i64]>) -> Result<Vec<&GroupStatistics>> {
        if self.groups.is_empty() {
            return Err(Error::InsufficientData(
                "the data hold no samples, so there is no constraint group to fit".into(),
            ));
        }
        match wanted {
            None => Ok(self.groups.iter().collect()),
            Some(w) => {
                let mut w = w.to_vec();
                w.sort_unstable();
                w.dedup();
                w.iter()
                    .map(|l| {
                        self.groups
                            .iter()
                            .find(|g| g.label == *l)
                            .ok_or_else(|| Error::InsufficientData(format!("group {l} has no samples in the data")))
                    })
                    .collect()
            }
        }
    }

    /// The diagnostics ([`super::diagnostics`]) of `model`, fitted from these statistics, with
    /// each group's rank read from its summed `Σ u uᵀ`.
    pub fn diagnostics(
        &self,
        model: &ConstraintModel,
        rule: &super::DimensionRule,
    ) -> Result<super::diagnostics::Diagnostics> {
        super::diagnostics::diagnose_with(model, rule, |label| {
            let g = self.groups.iter().find(|g| g.label == label)?;
            let a = g.actions.as_ref()?;
            Some(super::diagnostics::rank_of_scatter(&(a / g.n.max(1) as f64), rule))
        })
    }
}
