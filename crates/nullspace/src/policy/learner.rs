//! Fitting a local linear policy: receptive fields, then one weighted least-squares problem per
//! local model (docs/methods.md §4.2), in parallel across models.

use super::dense::{self, Assembly, DENSE_FILL};
use super::fields::{FieldOptions, ReceptiveFields, Weighting};
use super::model::LocalLinearPolicy;
use super::objective::{check_projections, fit_local_model, Method, SampleTerms, Solver};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hyper-parameters of policy learning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyOptions {
    /// The objective.
    pub method: Method,
    /// How fields are placed when none are given.
    pub fields: FieldOptions,
    /// Fields to use as they are (user-given centres and `var`), instead of placing them.
    pub given_fields: Option<ReceptiveFields>,
    /// Samples whose weight in a model is below this are left out of its fit (their share of
    /// the weighted sums is negligible, and leaving them out makes the cost linear in `N`).
    pub min_weight: f64,
    /// How each model's normal equations are solved.
    pub solver: Solver,
    /// LWCC skips samples with `‖u‖ ≤ zero_action · max_n ‖u_n‖`.
    pub zero_action: f64,
    /// Dense (all models as one matrix product) or per-model sparse assembly of the normal
    /// equations; by default chosen from the fill of the weights.
    #[serde(default)]
    pub assembly: Assembly,
}

impl PolicyOptions {
    /// Defaults for `method`: scale 1, coverage 0.7, min weight 1e-4, pseudo-inverse with a
    /// relative eigenvalue cut-off of 1e-3 (exact where the local problem is well posed; it
    /// drops the directions the data barely determine, which generalise worst to unseen states:
    /// on Table 3.3 a cut-off of 1e-8 gave a test NCPE ten times higher).
    pub fn new(method: Method) -> Self {
        PolicyOptions {
            method,
            fields: FieldOptions::default(),
            given_fields: None,
            min_weight: super::spec::DEFAULT_MIN_WEIGHT,
            solver: Solver::Pinv { rtol: super::spec::DEFAULT_RTOL },
            zero_action: 1e-9,
            assembly: Assembly::Auto,
        }
    }
}

/// Learns a [`LocalLinearPolicy`]: `PolicyLearner::new(Method::Lwcp).scale(9.0).fit(&data, Some(&proj))`.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyLearner {
    /// Its options.
    pub options: PolicyOptions,
}

impl PolicyLearner {
    /// A learner for `method` with default options.
    pub fn new(method: Method) -> Self {
        PolicyLearner { options: PolicyOptions::new(method) }
    }

    /// A learner with the given options.
    pub fn with_options(options: PolicyOptions) -> Self {
        PolicyLearner { options }
    }

    /// Scale factor `s` of the field width, `var = σ(X)/s` (thesis eq. 3.28).
    pub fn scale(mut self, s: f64) -> Self {
        self.options.fields.scale = s;
        self
    }

    /// Uses these fields (centres and `var`) instead of placing new ones.
    pub fn fields(mut self, f: ReceptiveFields) -> Self {
        self.options.given_fields = Some(f);
        self
    }

    /// Options of field placement.
    pub fn field_options(mut self, f: FieldOptions) -> Self {
        self.options.fields = f;
        self
    }

    /// Normalise weights across models when fitting, as the MATLAB CCL toolbox does.
    pub fn normalised_weights(mut self, on: bool) -> Self {
        let w = if on { Weighting::Normalised } else { Weighting::Gaussian };
        self.options.fields.weighting = w;
        if let Some(f) = &mut self.options.given_fields {
            f.weighting = w;
        }
        self
    }

    /// Weight below which a sample is left out of a model's fit.
    pub fn min_weight(mut self, w: f64) -> Self {
        self.options.min_weight = w;
        self
    }

    /// How the normal equations are assembled (dense, sparse, or chosen from the fill).
    pub fn assembly(mut self, a: Assembly) -> Self {
        self.options.assembly = a;
        self
    }

    /// How the normal equations are solved.
    pub fn solver(mut self, s: Solver) -> Self {
        self.options.solver = s;
        self
    }

    /// Checks the minimum weight (in `(0, 1)`) and the solver's parameter.
    pub fn check_options(&self) -> Result<()> {
        let o = &self.options;
        if !(o.min_weight > 0.0 && o.min_weight < 1.0) {
            return Err(Error::Invalid(format!("the minimum weight must lie in (0, 1), got {}", o.min_weight)));
        }
        o.solver.validate()
    }

    /// Fits the policy on `data`; `projections` are `Ñ_n` (`Q×Q`) for every sample, required by
    /// LWCP and ignored otherwise.
    pub fn fit(&self, data: &Dataset, projections: Option<&[DMatrix<f64>]>) -> Result<LocalLinearPolicy> {
        self.fit_with_progress(data, projections, &|| {})
    }

    /// [`PolicyLearner::fit`], calling `tick` once per fitted local model (from any thread).
    pub fn fit_with_progress(
        &self,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
        tick: &(dyn Fn() + Sync),
    ) -> Result<LocalLinearPolicy> {
        let o = &self.options;
        data.validate()?;
        let (n, p, q) = (data.len(), data.p, data.q);
        if n == 0 {
            return Err(Error::InsufficientData("no samples to learn a policy from".into()));
        }
        self.check_options()?;
        let projections = check_projections(o.method, n, q, projections)?;
        let umax = data.u.chunks_exact(q).map(|u| u.iter().map(|v| v * v).sum::<f64>().sqrt()).fold(0.0, f64::max);
        if umax == 0.0 {
            return Err(Error::InsufficientData("every action is zero: the data say nothing about the policy".into()));
        }
        let terms = SampleTerms::new(o.method, q, &data.u, projections, o.zero_action * umax)?;
        let fields = match &o.given_fields {
            Some(f) => {
                if f.p != p {
                    return Err(Error::Shape(format!(
                        "the given centres have {} coordinates but states have P = {p}",
                        f.p
                    )));
                }
                // Fields given by hand can miss the data; every model would then be fitted on
                // nothing and the policy be zero everywhere. (One state within reach settles it;
                // the largest weight is computed for the message only.)
                if !data.x.par_chunks(p).any(|x| f.max_weight(x) >= o.min_weight) {
                    let reach = data.x.par_chunks(p).map(|x| f.max_weight(x)).reduce(|| 0.0, f64::max);
                    return Err(Error::InsufficientData(format!(
                        "no training state weighs {} or more in any of the {} given receptive fields (largest \
                         weight {reach:.3e}): the centres and var miss the data",
                        o.min_weight,
                        f.len()
                    )));
                }
                f.clone()
            }
            None => o.fields.fit(&data.x, p)?,
        };
        // Models are fitted block by block, each block computing its own weights, so memory
        // stays at one block's lists however wide the fields (Table 3.1: every sample in
        // every model).
        let active = &terms.active;
        let sums = (fields.weighting == Weighting::Normalised).then(|| weight_sums(&fields, &data.x, o.min_weight));
        let dense = match o.assembly {
            Assembly::Auto => fields.fill(&data.x, o.min_weight) >= DENSE_FILL,
            Assembly::Dense => true,
            Assembly::Sparse => false,
        };
        if dense {
            let identity = o.method == Method::Dpl;
            let b = dense::fit_all(&fields, &data.x, &terms, identity, o.min_weight, sums.as_deref(), &o.solver, tick);
            return LocalLinearPolicy::new(o.method, fields, q, b);
        }
        let b: Vec<f64> = fields
            .blocks(8)
            .into_par_iter()
            .flat_map_iter(|r| {
                let lists = model_lists(&fields, r.clone(), &data.x, o.min_weight, active, sums.as_deref());
                let mut out = Vec::with_capacity(r.len() * q * (p + 1));
                for (m, list) in r.zip(lists) {
                    out.extend(fit_local_model(fields.centre(m), &list, &data.x, &terms, &o.solver));
                    tick();
                }
                out
            })
            .collect();
        LocalLinearPolicy::new(o.method, fields, q, b)
    }
}

/// Each sample's summed weight over every field (weights below `min_weight` left out): the
/// normaliser of [`Weighting::Normalised`], summed in block order so that the numbers do not
/// depend on the thread count.
pub(crate) fn weight_sums(fields: &ReceptiveFields, x: &[f64], min_weight: f64) -> Vec<f64> {
    let n = x.len() / fields.p.max(1);
    let partial: Vec<Vec<f64>> = fields
        .blocks(64)
        .into_par_iter()
        .map(|r| {
            let mut s = vec![0.0; n];
            for l in fields.block_weights(r, x, min_weight) {
                for (i, w) in l {
                    s[i as usize] += w;
                }
            }
            s
        })
        .collect();
    let mut total = vec![0.0; n];
    for part in partial {
        total.iter_mut().zip(part).for_each(|(t, v)| *t += v);
    }
    total
}

/// The `(sample, weight)` lists of the models `models`: weights of at least `min_weight`, active
/// samples only, divided by each sample's `sums` when the weighting is normalised.
pub(crate) fn model_lists(
    fields: &ReceptiveFields,
    models: std::ops::Range<usize>,
    x: &[f64],
    min_weight: f64,
    active: &[bool],
    sums: Option<&[f64]>,
) -> Vec<Vec<(u32, f64)>> {
    let mut lists = fields.block_weights(models, x, min_weight);
    for list in &mut lists {
        list.retain(|&(i, _)| active[i as usize]);
        if let Some(s) = sums {
            list.iter_mut().for_each(|(i, w)| *w /= s[*i as usize]);
        }
    }
    lists
}
