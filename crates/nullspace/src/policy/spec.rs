//! What a policy fit is asked for, with the defaults every front end shares: the objective, the
//! model class (local linear models, a named class of the registry, or `auto`), the regulariser
//! and the receptive fields. The CLI's `learn-policy` and the Python `PolicyLearner` build a
//! [`PolicySpec`] and call [`PolicySpec::fit`]; neither holds a default of its own.

use super::fields::{FieldOptions, ReceptiveFields, Weighting};
use super::file::Policy;
use super::learner::PolicyLearner;
use super::objective::{Method, Solver};
use super::parametric::{ParametricPolicy, ParametricSpec};
use super::select::{choose, folds, select, select_auto, select_local, Candidate, Folds, LOCAL_RTOLS, LOCAL_SCALES};
use super::statistics::{LocalStatistics, ParametricStatistics};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::time::Instant;

/// Ridge of a named parametric model when none is given.
pub const DEFAULT_RIDGE: f64 = 1e-7;
/// Relative eigenvalue cut-off of [`PolicyLearner`]'s pseudo-inverse solve when none is given
/// (the thesis'). A [`PolicySpec`] without `rtol` or `ridge` chooses the cut-off by
/// cross-validation among [`LOCAL_RTOLS`] instead (exact on exact data), falling back to this
/// one only where no candidate can be scored (fewer than two samples).
pub const DEFAULT_RTOL: f64 = 1e-3;
/// Weight below which a sample is left out of a local model's fit, when none is given.
pub const DEFAULT_MIN_WEIGHT: f64 = 1e-4;
/// Receptive-field scale factor `s` (thesis eq. 3.28) the widths start from: a [`PolicySpec`]
/// without `scale` or given fields scores `s` times each factor of [`LOCAL_SCALES`] by
/// cross-validation and keeps the best.
pub const DEFAULT_SCALE: f64 = 1.0;

/// The policy's model class: `auto`, `local`, a class of the registry by its spec (`rbf:K`,
/// `poly:D`, `task:…`), or a class by its name alone (`rbf`, `additive`, `task`: its members of
/// `auto`'s family, chosen by the same cross-validation).
#[derive(Debug, Clone, PartialEq)]
pub enum ModelChoice {
    /// Every candidate of the family scored by leave-one-group-out cross-validation
    /// ([`select_auto`]).
    Auto,
    /// Local linear models on receptive fields (the thesis').
    Local,
    /// One parametric model.
    Named(ParametricSpec),
    /// The members of one class (its tag) in `--model auto`'s family ([`super::ModelClass::family`]),
    /// scored by [`select`]: `rbf` chooses the number of centres and their width.
    Class(&'static str),
}

impl FromStr for ModelChoice {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "auto" => Ok(ModelChoice::Auto),
            "local" => Ok(ModelChoice::Local),
            other => match super::classes::classes().iter().find(|c| c.prefix.strip_suffix(':') == Some(other)) {
                Some(class) => Ok(ModelChoice::Class(class.name)),
                None => Ok(ModelChoice::Named(other.parse()?)),
            },
        }
    }
}

impl fmt::Display for ModelChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelChoice::Auto => f.write_str("auto"),
            ModelChoice::Local => f.write_str("local"),
            ModelChoice::Named(s) => write!(f, "{s}"),
            ModelChoice::Class(name) => {
                let prefix = super::classes::by_name(name).map_or(*name, |c| c.prefix);
                f.write_str(prefix.trim_end_matches(':'))
            }
        }
    }
}

/// Where a policy fit is ([`PolicySpec::fit`]'s progress callback).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Placing the receptive fields (k-means, then the coverage rule).
    Fields,
    /// Fitting `n` local models; a [`Stage::Tick`] follows each.
    Models(u64),
    /// Scoring the candidates of `auto`.
    Select,
    /// Fitting one parametric model.
    Fit,
    /// One local model done.
    Tick,
}

/// Hyper-parameters of a policy fit. `Default` is what `learn-policy --method lwcp` does with no
/// other option: `model` auto, every other field at its documented default.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PolicySpec {
    /// The objective.
    pub method: Method,
    /// The model class; `None`: `local` when an option of local models is given (scale,
    /// centres, initial centres, normalised weights, min weight, rtol, ridge), else `auto`
    /// ([`PolicySpec::model_choice`]).
    pub model: Option<ModelChoice>,
    /// Field scale `s` (local models; default: chosen by cross-validation among [`DEFAULT_SCALE`]
    /// times [`LOCAL_SCALES`]).
    pub scale: Option<f64>,
    /// Given field centres (`M×P` row-major) and variance, instead of k-means; with a named
    /// `rbf:K` model, its `K` RBF centres and variance.
    pub fields: Option<(Vec<f64>, f64)>,
    /// Normalise each sample's weights across models when fitting.
    pub normalised_weights: bool,
    /// Number of k-means centres to start from (default: from the data).
    pub initial_centres: Option<usize>,
    /// Weight below which a sample is left out of a model (default [`DEFAULT_MIN_WEIGHT`]).
    pub min_weight: Option<f64>,
    /// Cut-off of the local pseudo-inverse solve (default: chosen by cross-validation among
    /// [`LOCAL_RTOLS`]).
    pub rtol: Option<f64>,
    /// A ridge instead: a Cholesky solve for local models, the regulariser of a named
    /// parametric model (default [`DEFAULT_RIDGE`]); refused with `auto`, which chooses it.
    pub ridge: Option<f64>,
    /// Seed of the k-means draws and of the RBF centres.
    pub seed: u64,
    /// The arm whose kinematics task-space models use; `None`: the LWR-III.
    pub robot: Option<Robot>,
}

/// What `auto` scored and chose.
#[derive(Debug, Clone)]
pub struct Selected {
    /// Every candidate, scored.
    pub candidates: Vec<Candidate>,
    /// Index of the choice in `candidates`.
    pub chosen: usize,
    /// How the folds were formed.
    pub folds: Folds,
}

/// A fitted policy and how it was reached.
#[derive(Debug, Clone)]
pub struct PolicyFit {
    /// The policy.
    pub policy: Policy,
    /// The model class that was fitted (`auto` resolved to a candidate is still `Auto`).
    pub model: ModelChoice,
    /// `auto`'s candidates, each scored, the choice and the folds (the policy is the choice).
    pub selection: Option<Selected>,
    /// Seconds spent placing fields (local models).
    pub fields_secs: f64,
    /// Seconds spent fitting (and, for `auto`, selecting).
    pub fit_secs: f64,
}

impl PolicySpec {
    /// The defaults for `method`.
    pub fn new(method: Method) -> Self {
        PolicySpec { method, ..Default::default() }
    }

    /// Whether an option only local linear models have is set.
    fn has_local_options(&self) -> bool {
        self.scale.is_some()
            || self.fields.is_some()
            || self.initial_centres.is_some()
            || self.normalised_weights
            || self.min_weight.is_some()
            || self.rtol.is_some()
            || self.ridge.is_some()
    }

    /// The model class to fit: the given one, else `local` when an option only local models
    /// have is set, else `auto`.
    pub fn model_choice(&self) -> ModelChoice {
        match &self.model {
            Some(m) => m.clone(),
            None if self.has_local_options() => ModelChoice::Local,
            None => ModelChoice::Auto,
        }
    }

    /// Checks the options alone (independent of the data; values are checked where they are used).
    pub fn check(&self) -> Result<()> {
        if matches!(self.model, Some(ModelChoice::Auto | ModelChoice::Class(_))) && self.ridge.is_some() {
            return Err(Error::Invalid(
                "--ridge fixes the regulariser, which --model auto chooses by cross-validation; name a model with \
                 --model"
                    .into(),
            ));
        }
        Ok(())
    }

    /// The field placement of local models (and of `auto`'s local candidates).
    fn field_options(&self) -> FieldOptions {
        FieldOptions {
            scale: self.scale.unwrap_or(DEFAULT_SCALE),
            initial_centres: self.initial_centres,
            seed: self.seed,
            weighting: if self.normalised_weights { Weighting::Normalised } else { Weighting::Gaussian },
            ..Default::default()
        }
    }

    /// Fits the policy on `data`; `projections` are `Ñ_n` for LWCP. `progress` hears the stages.
    pub fn fit(
        &self,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
        progress: &(dyn Fn(Stage) + Sync),
    ) -> Result<PolicyFit> {
        self.check()?;
        let model = self.model_choice();
        let lwr3;
        let robot = match &self.robot {
            Some(r) => r,
            None => {
                lwr3 = Robot::lwr3();
                &lwr3
            }
        };
        let method = self.method;
        let t0 = Instant::now();
        match &model {
            ModelChoice::Auto => {
                progress(Stage::Select);
                let fields = FieldOptions { seed: self.seed, ..Default::default() };
                let s = select_auto(data, projections, method, robot, &fields, self.seed)?;
                let fit_secs = t0.elapsed().as_secs_f64();
                Ok(PolicyFit {
                    policy: s.policy,
                    model,
                    selection: Some(Selected { candidates: s.candidates, chosen: s.chosen, folds: s.folds }),
                    fields_secs: 0.0,
                    fit_secs,
                })
            }
            ModelChoice::Class(name) => {
                progress(Stage::Select);
                let class = super::classes::by_name(name)
                    .ok_or_else(|| Error::Invalid(format!("unknown policy model class '{name}'")))?;
                let family: Vec<ParametricSpec> =
                    (class.family)(data, robot).iter().map(|s| s.parse()).collect::<Result<_>>()?;
                if family.is_empty() {
                    return Err(Error::Invalid(format!(
                        "model class '{model}' has no members to choose from on these data: name one, {}",
                        class.syntax
                    )));
                }
                let s = select(data, projections, method, robot, &family, self.seed)?;
                let candidates = s
                    .table
                    .iter()
                    .map(|c| Candidate {
                        model: c.spec.to_string(),
                        regulariser: format!("ridge {:e}", c.ridge),
                        parameters: c.parameters,
                        score: c.score,
                    })
                    .collect();
                Ok(PolicyFit {
                    policy: Policy::Parametric(s.policy),
                    model,
                    selection: Some(Selected { candidates, chosen: s.chosen, folds: s.folds }),
                    fields_secs: 0.0,
                    fit_secs: t0.elapsed().as_secs_f64(),
                })
            }
            ModelChoice::Named(spec) => {
                progress(Stage::Fit);
                let ridge = self.ridge.unwrap_or(DEFAULT_RIDGE);
                let built = match &self.fields {
                    Some((centres, var)) => spec.build_on_centres(data, centres, *var)?,
                    None => spec.build(data, robot, self.seed)?,
                };
                let policy = ParametricPolicy::fit(built, method, ridge, data, projections)?;
                let fit_secs = t0.elapsed().as_secs_f64();
                Ok(PolicyFit { policy: Policy::Parametric(policy), model, selection: None, fields_secs: 0.0, fit_secs })
            }
            ModelChoice::Local => {
                let learner = self.local_learner();
                let options = self.field_options();
                let given = match &self.fields {
                    Some((centres, var)) => {
                        Some(ReceptiveFields::new(data.p, centres.clone(), *var, options.weighting)?)
                    }
                    None => None,
                };
                if let Some(fit) = self.select_local(data, projections, &learner, given.clone(), progress)? {
                    return Ok(fit);
                }
                let fields = match given {
                    Some(f) => f,
                    None => {
                        progress(Stage::Fields);
                        options.fit(&data.x, data.p)?
                    }
                };
                let fields_secs = t0.elapsed().as_secs_f64();
                let t1 = Instant::now();
                progress(Stage::Models(fields.len() as u64));
                let policy = learner.fields(fields).fit_with_progress(data, projections, &|| progress(Stage::Tick))?;
                Ok(PolicyFit {
                    policy: Policy::LocalLinear(policy),
                    model,
                    selection: None,
                    fields_secs,
                    fit_secs: t1.elapsed().as_secs_f64(),
                })
            }
        }
    }
}

/// The sufficient statistics of a policy fit over one chunk of samples (docs/distributed.md), of
/// a model set up beforehand: a parametric class with its bases placed, or local linear models on
/// given fields. Chunks' statistics add ([`PolicyStatistics::add`]); [`PolicySpec::finish`]
/// solves the sum. JSON (`serde_json`) round-trips it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PolicyStatistics {
    /// A parametric model's normal equations, with the ridge its fit solves them with.
    Parametric {
        /// The sums.
        sums: ParametricStatistics,
        /// The relative ridge of the solve.
        ridge: f64,
    },
    /// Local linear models' normal equations on given fields.
    Local {
        /// The sums.
        sums: LocalStatistics,
    },
}

impl PolicyStatistics {
    /// Adds the sums of `other` (another chunk of the same set-up model).
    pub fn add(&mut self, other: &PolicyStatistics) -> Result<()> {
        match (self, other) {
            (
                PolicyStatistics::Parametric { sums: a, ridge: ra },
                PolicyStatistics::Parametric { sums: b, ridge: rb },
            ) => {
                if ra != rb {
                    return Err(Error::Invalid(format!("cannot add policy statistics of ridges {ra:e} and {rb:e}")));
                }
                a.add(b)
            }
            (PolicyStatistics::Local { sums: a }, PolicyStatistics::Local { sums: b }) => a.add(b),
            _ => Err(Error::Invalid("cannot add statistics of a parametric model to those of local models".into())),
        }
    }

    /// Samples summed.
    pub fn samples(&self) -> usize {
        match self {
            PolicyStatistics::Parametric { sums, .. } => sums.samples,
            PolicyStatistics::Local { sums } => sums.samples,
        }
    }

    /// The model the sums are of, as [`Policy::describe`] names it.
    pub fn describe(&self) -> String {
        match self {
            PolicyStatistics::Parametric { sums, .. } => sums.model.spec().to_string(),
            PolicyStatistics::Local { sums } => format!("local linear ({} models)", sums.fields.len()),
        }
    }
}

impl PolicySpec {
    /// Local linear models whose width (no `scale` and no given fields) or solver (no `rtol`
    /// and no `ridge`) is not given: both chosen by the cross-validation of `--model auto`
    /// ([`select_local`]: the widths of [`LOCAL_SCALES`], the cut-offs of [`LOCAL_RTOLS`]),
    /// and the choice fitted on all the data. `None` when both are given, or when the
    /// cross-validation cannot score any candidate on these data (the plain fit at the defaults
    /// [`DEFAULT_SCALE`] and [`DEFAULT_RTOL`] follows and reports what is wrong).
    fn select_local(
        &self,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
        learner: &PolicyLearner,
        given: Option<ReceptiveFields>,
        progress: &(dyn Fn(Stage) + Sync),
    ) -> Result<Option<PolicyFit>> {
        let choose_width = given.is_none() && self.scale.is_none();
        let choose_solver = self.rtol.is_none() && self.ridge.is_none();
        if !choose_width && !choose_solver {
            return Ok(None);
        }
        learner.check_options()?;
        let t0 = Instant::now();
        progress(Stage::Select);
        let learner = match given {
            Some(f) => learner.clone().fields(f),
            None => learner.clone(),
        };
        let scales: &[f64] = if choose_width { &LOCAL_SCALES } else { &[1.0] };
        let solvers: Vec<Solver> = if choose_solver {
            LOCAL_RTOLS.iter().map(|&rtol| Solver::Pinv { rtol }).collect()
        } else {
            vec![learner.options.solver]
        };
        let Ok((_, how)) = folds(data) else { return Ok(None) };
        let scored = select_local(data, projections, &learner, &self.field_options(), scales, &solvers);
        let Some((local, chosen)) =
            scored.ok().and_then(|l| choose(&l.candidates, |i| l.strength[i]).ok().map(|c| (l, c)))
        else {
            return Ok(None);
        };
        let policy = local.learners[chosen].fit_with_progress(data, projections, &|| progress(Stage::Tick))?;
        Ok(Some(PolicyFit {
            policy: Policy::LocalLinear(policy),
            model: ModelChoice::Local,
            selection: Some(Selected { candidates: local.candidates, chosen, folds: how }),
            fields_secs: 0.0,
            fit_secs: t0.elapsed().as_secs_f64(),
        }))
    }

    /// The local linear learner of this spec's solver and minimum weight.
    fn local_learner(&self) -> PolicyLearner {
        let solver = match self.ridge {
            Some(lambda) => Solver::Ridge { lambda },
            None => Solver::Pinv { rtol: self.rtol.unwrap_or(DEFAULT_RTOL) },
        };
        PolicyLearner::new(self.method).min_weight(self.min_weight.unwrap_or(DEFAULT_MIN_WEIGHT)).solver(solver)
    }

    /// The statistics of this fit on the samples of `data` (one chunk), with the bases of
    /// `set_up` (a policy fitted on a sample of all the chunks: its class, its placed bases and,
    /// for a parametric model, its ridge), or, without one, local models on this spec's given
    /// fields. `projections` are `Ñ_n` (LWCP); `zero_tol` LWCC's absolute zero-action tolerance
    /// (the same for every chunk, [`super::statistics::zero_tolerance`]).
    pub fn statistics(
        &self,
        set_up: Option<&Policy>,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
        zero_tol: Option<f64>,
    ) -> Result<PolicyStatistics> {
        self.check()?;
        match set_up {
            Some(Policy::Parametric(p)) => Ok(PolicyStatistics::Parametric {
                sums: ParametricStatistics::of(p.model.clone(), self.method, data, projections, zero_tol)?,
                ridge: p.ridge,
            }),
            Some(Policy::LocalLinear(p)) => Ok(PolicyStatistics::Local {
                sums: self.local_learner().fields(p.fields.clone()).statistics(data, projections, zero_tol)?,
            }),
            None => match (&self.fields, self.model_choice()) {
                (Some((centres, var)), ModelChoice::Local) => {
                    let weighting = self.field_options().weighting;
                    let fields = ReceptiveFields::new(data.p, centres.clone(), *var, weighting)?;
                    Ok(PolicyStatistics::Local {
                        sums: self.local_learner().fields(fields).statistics(data, projections, zero_tol)?,
                    })
                }
                (Some((centres, var)), ModelChoice::Named(spec)) => Ok(PolicyStatistics::Parametric {
                    sums: ParametricStatistics::of(
                        spec.build_on_centres(data, centres, *var)?,
                        self.method,
                        data,
                        projections,
                        zero_tol,
                    )?,
                    ridge: self.ridge.unwrap_or(DEFAULT_RIDGE),
                }),
                (_, model) => Err(Error::Invalid(format!(
                    "statistics of a policy of model '{model}' need its bases placed first (k-means centres or fields are \
                     not a sum over the samples): fit it on a sample, then take the chunks' statistics with it"
                ))),
            },
        }
    }

    /// The policy from summed [`PolicySpec::statistics`]: what `fit` gives on the samples summed
    /// with the same set-up model.
    pub fn finish(&self, stats: &PolicyStatistics) -> Result<Policy> {
        match stats {
            PolicyStatistics::Parametric { sums, ridge } => Ok(Policy::Parametric(sums.clone().finish(*ridge)?)),
            PolicyStatistics::Local { sums } => {
                Ok(Policy::LocalLinear(self.local_learner().fields(sums.fields.clone()).finish(sums)?))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_parse_once_and_print_back() {
        for s in ["auto", "local", "rbf:10", "poly:2"] {
            assert_eq!(s.parse::<ModelChoice>().unwrap().to_string(), s);
        }
        assert!("nonsense".parse::<ModelChoice>().is_err());
    }

    #[test]
    fn the_model_is_auto_unless_a_local_option() {
        let spec = PolicySpec::new(Method::Lwcp);
        assert_eq!(spec.model_choice(), ModelChoice::Auto);
        let local = PolicySpec { scale: Some(9.0), ..spec.clone() };
        assert_eq!(local.model_choice(), ModelChoice::Local);
        let auto_ridge = PolicySpec { model: Some(ModelChoice::Auto), ridge: Some(1e-3), ..spec };
        assert!(auto_ridge.check().unwrap_err().to_string().contains("ridge"));
    }
}
