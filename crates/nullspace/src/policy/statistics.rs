//! Sufficient statistics of the policy fits (docs/distributed.md): for a model set up beforehand
//! (a class of [`super::classes`] with its bases placed, or local linear models on given
//! receptive fields) every objective's normal equations are sums over the samples, so a fit
//! splits over chunks of the data exactly.
//!
//! - [`ParametricStatistics`]: per constraint group `H = Σ AᵀA`, `g = Σ Aᵀt`, `c = Σ tᵀt` of a
//!   model linear in its parameters ([`super::linear`]); finished by the ridge solve.
//!   [`ParametricPolicy::fit`] is these statistics over all its samples, finished.
//! - [`LocalStatistics`]: per local model the Kronecker blocks of its weighted normal equations
//!   ([`LocalSums`]) on given fields; finished by each model's solve, as
//!   [`PolicyLearner::fit`](super::PolicyLearner::fit) solves them.
//!
//! What is not a sum: placing bases (k-means centres of an RBF class, the fields' k-means and
//! coverage rule). Statistics take the set-up model as given; set up on a sample of the data it
//! is an approximation of the set-up on all of it. LWCC skips actions below a tolerance relative
//! to the largest action of the data: chunks must be given the same absolute tolerance
//! (`zero_tol`, from the largest action over every chunk) for their sums to add up exactly, and
//! statistics taken with different tolerances refuse to be added.

use super::fields::ReceptiveFields;
use super::learner::{model_lists, weight_sums, PolicyLearner};
use super::linear::{
    max_action_norm, ridge_solve_free, scatter_with_tolerance, total, GroupScatter, LinearModel, ZERO_ACTION,
};
use super::model::LocalLinearPolicy;
use super::objective::{check_projections, LocalSums, Method, SampleTerms};
use super::parametric::{ParametricModel, ParametricPolicy};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// LWCC's absolute zero-action tolerance for a chunk: `zero_tol` when given (from the largest
/// action of all chunks), else `relative` times this chunk's largest action.
fn tolerance(zero_tol: Option<f64>, relative: f64, umax: f64) -> Result<f64> {
    match zero_tol {
        Some(t) if !(t >= 0.0 && t.is_finite()) => {
            Err(Error::Invalid(format!("the zero-action tolerance must be finite and non-negative, got {t}")))
        }
        Some(t) => Ok(t),
        None => Ok(relative * umax),
    }
}

/// [`ZERO_ACTION`] times `max_action_norm`: the tolerance to give every chunk's statistics when
/// `max_action_norm` is the largest `‖u‖` over all of them.
pub fn zero_tolerance(max_action_norm: f64) -> f64 {
    ZERO_ACTION * max_action_norm
}

/// The checks of adding two chunks' statistics: the same objective, and for LWCC the same
/// zero-action tolerance.
fn check_same(method: (Method, Method), zero_tol: (f64, f64)) -> Result<()> {
    if method.0 != method.1 {
        return Err(Error::Invalid(format!(
            "cannot add policy statistics of objectives {} and {}",
            method.0.name(),
            method.1.name()
        )));
    }
    if method.0 == Method::Lwcc && zero_tol.0 != zero_tol.1 {
        return Err(Error::Invalid(format!(
            "LWCC statistics taken with different zero-action tolerances ({:e} and {:e}) do not add up to the fit \
             on all samples: take every chunk's with the tolerance of the largest action over all chunks",
            zero_tol.0, zero_tol.1
        )));
    }
    Ok(())
}

/// The normal equations of a parametric policy fit over one chunk of samples, per constraint
/// group (module docs). JSON (`serde_json`) round-trips it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParametricStatistics {
    /// The objective.
    pub method: Method,
    /// The model class, set up.
    pub model: ParametricModel,
    /// LWCC's absolute zero-action tolerance the sums were taken with.
    pub zero_tol: f64,
    /// The largest `‖u_n‖` summed.
    pub max_action_norm: f64,
    /// Samples summed.
    pub samples: usize,
    /// Per constraint group, in label order.
    pub groups: Vec<GroupScatter>,
}

impl ParametricStatistics {
    /// The sums of `method` for `model` over the samples of `data` (`projections` the `Ñ_n`,
    /// LWCP only; `zero_tol`: LWCC's absolute zero-action tolerance, module docs; `None`: [`ZERO_ACTION`] times the largest action of `data`).
    pub fn of(
        model: ParametricModel,
        method: Method,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
        zero_tol: Option<f64>,
    ) -> Result<Self> {
        data.validate()?;
        let umax = max_action_norm(&data.u, data.q);
        let zero_tol = tolerance(zero_tol, ZERO_ACTION, umax)?;
        let groups = scatter_with_tolerance(&model, method, data, projections, zero_tol)?;
        Ok(ParametricStatistics { method, model, zero_tol, max_action_norm: umax, samples: data.len(), groups })
    }

    /// Adds the sums of `other` (another chunk, the same objective and model).
    pub fn add(&mut self, other: &ParametricStatistics) -> Result<()> {
        check_same((self.method, other.method), (self.zero_tol, other.zero_tol))?;
        if self.model != other.model {
            return Err(Error::Invalid(format!(
                "cannot add policy statistics of different models ({} and {}, or the same class set up differently)",
                self.model.spec(),
                other.model.spec()
            )));
        }
        for g in &other.groups {
            match self.groups.binary_search_by_key(&g.label, |s| s.label) {
                Ok(k) => self.groups[k].add(g),
                Err(k) => self.groups.insert(k, g.clone()),
            }
        }
        self.samples += other.samples;
        self.max_action_norm = self.max_action_norm.max(other.max_action_norm);
        Ok(())
    }

    /// The policy fitted with relative ridge `ridge` ([`ridge_solve`](super::linear::ridge_solve)): what
    /// [`ParametricPolicy::fit`] gives on the samples summed.
    pub fn finish(self, ridge: f64) -> Result<ParametricPolicy> {
        super::linear::check_ridge(ridge)?;
        if self.max_action_norm == 0.0 {
            return Err(Error::InsufficientData("every action is zero: the data say nothing about the policy".into()));
        }
        let t = total(&self.groups, None);
        let theta = ridge_solve_free(&t.h, &t.g, ridge, &self.model.unpenalised());
        Ok(ParametricPolicy { method: self.method, ridge, model: self.model, theta: theta.as_slice().to_vec() })
    }
}

impl ParametricPolicy {
    /// Fits `model` with `method` and ridge `ridge` on `data` (`projections` `Ñ_n` for LWCP): the
    /// [`ParametricStatistics`] of all of `data`, finished.
    pub fn fit(
        model: ParametricModel,
        method: Method,
        ridge: f64,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
    ) -> Result<Self> {
        super::linear::check_ridge(ridge)?;
        let umax = max_action_norm(&data.u, data.q);
        if umax == 0.0 && !data.is_empty() {
            return Err(Error::InsufficientData("every action is zero: the data say nothing about the policy".into()));
        }
        ParametricStatistics::of(model, method, data, projections, None)?.finish(ridge)
    }
}

/// The normal equations of local linear models on given receptive fields over one chunk of
/// samples, one [`LocalSums`] per model (module docs). JSON (`serde_json`) round-trips it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalStatistics {
    /// The objective.
    pub method: Method,
    /// The fields (centres, width, weighting).
    pub fields: ReceptiveFields,
    /// Action dimension `Q`.
    pub q: usize,
    /// LWCC's absolute zero-action tolerance the sums were taken with.
    pub zero_tol: f64,
    /// The largest `‖u_n‖` summed.
    pub max_action_norm: f64,
    /// Samples summed.
    pub samples: usize,
    /// Whether some state summed weighs at least the minimum weight in some field.
    pub reached: bool,
    /// Per model, in the fields' order.
    pub models: Vec<LocalSums>,
}

impl LocalStatistics {
    /// Adds the sums of `other` (another chunk, the same objective and fields).
    pub fn add(&mut self, other: &LocalStatistics) -> Result<()> {
        check_same((self.method, other.method), (self.zero_tol, other.zero_tol))?;
        if self.fields != other.fields || self.q != other.q {
            return Err(Error::Invalid("cannot add local policy statistics taken on different fields".into()));
        }
        self.models.iter_mut().zip(&other.models).for_each(|(a, b)| a.add(b));
        self.samples += other.samples;
        self.max_action_norm = self.max_action_norm.max(other.max_action_norm);
        self.reached |= other.reached;
        Ok(())
    }
}

impl PolicyLearner {
    /// The statistics of a fit on the samples of `data` (one chunk) with this learner's given
    /// fields (`fields(…)`: placing fields is not a sum, module docs); `projections` the `Ñ_n`
    /// (LWCP); `zero_tol` LWCC's absolute zero-action tolerance (see the module docs).
    pub fn statistics(
        &self,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
        zero_tol: Option<f64>,
    ) -> Result<LocalStatistics> {
        let o = &self.options;
        let fields = o.given_fields.as_ref().ok_or_else(|| {
            Error::Invalid(
                "statistics of local models need given receptive fields (centres and var): placing fields by \
                 k-means is not a sum over the samples"
                    .into(),
            )
        })?;
        data.validate()?;
        self.check_options()?;
        let (n, p, q) = (data.len(), data.p, data.q);
        if fields.p != p {
            return Err(Error::Shape(format!(
                "the given centres have {} coordinates but states have P = {p}",
                fields.p
            )));
        }
        let projections = check_projections(o.method, n, q, projections)?;
        let umax = max_action_norm(&data.u, q);
        let zero_tol = tolerance(zero_tol, o.zero_action, umax)?;
        let terms = SampleTerms::new(o.method, q, &data.u, projections, zero_tol)?;
        let reached = data.x.par_chunks(p).any(|x| fields.max_weight(x) >= o.min_weight);
        let sums =
            (fields.weighting == super::Weighting::Normalised).then(|| weight_sums(fields, &data.x, o.min_weight));
        let models = fields
            .blocks(8)
            .into_par_iter()
            .flat_map_iter(|r| {
                let lists = model_lists(fields, r.clone(), &data.x, o.min_weight, &terms.active, sums.as_deref());
                r.zip(lists)
                    .map(|(m, list)| {
                        let mut s = LocalSums::zeros(p, q);
                        s.accumulate(fields.centre(m), &list, &data.x, &terms);
                        s
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        Ok(LocalStatistics {
            method: o.method,
            fields: fields.clone(),
            q,
            zero_tol,
            max_action_norm: umax,
            samples: n,
            reached,
            models,
        })
    }

    /// The policy [`PolicyLearner::fit`] gives on the samples `stats` were taken from.
    pub fn finish(&self, stats: &LocalStatistics) -> Result<LocalLinearPolicy> {
        let o = &self.options;
        self.check_options()?;
        if stats.method != o.method || o.given_fields.as_ref() != Some(&stats.fields) {
            return Err(Error::Invalid(
                "these statistics were taken by a learner with another objective or other fields".into(),
            ));
        }
        if stats.samples == 0 {
            return Err(Error::InsufficientData("no samples to learn a policy from".into()));
        }
        if stats.max_action_norm == 0.0 {
            return Err(Error::InsufficientData("every action is zero: the data say nothing about the policy".into()));
        }
        let fields = &stats.fields;
        if !stats.reached {
            return Err(Error::InsufficientData(format!(
                "no training state weighs {} or more in any of the {} given receptive fields: the centres and var \
                 miss the data",
                o.min_weight,
                fields.len()
            )));
        }
        let b: Vec<f64> =
            stats.models.par_iter().enumerate().flat_map_iter(|(m, s)| s.solve(fields.centre(m), &o.solver)).collect();
        LocalLinearPolicy::new(o.method, fields.clone(), stats.q, b)
    }
}
