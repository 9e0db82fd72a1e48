//! What a constraint fit is asked for, with the defaults every front end shares: the estimator,
//! where `Φ_A` comes from, the dimension `S`, the refinement and the task features of the forced
//! action. The CLI's `learn-constraint`, the Python `ConstraintLearner` and the recordings
//! pipeline build a [`ConstraintSpec`] and call [`ConstraintSpec::fit`]; none holds a default of
//! its own.

use super::baseline::BaselineOptions;
use super::baseline_estimator::Baseline;
use super::features::{PhiSpec, RbfFeatures};
use super::forced::ForcedAction;
use super::model::ConstraintModel;
use super::refine::RefineOptions;
use super::task_features::TaskFeatures;
use super::{exact, select_groups, ConstraintEstimator, ConstraintOptions};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;
use std::time::Instant;

/// A constraint estimator by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Estimator {
    /// The exact closed form (RBF features: the state-dependent estimator).
    #[default]
    ClosedForm,
    /// The literature's hyperspherical angles, by Levenberg–Marquardt.
    Baseline,
    /// The closed form on forced actions `U_full` with task features.
    Forced,
}

impl Estimator {
    /// The names [`Estimator::from_str`] takes.
    pub const NAMES: [&'static str; 3] = ["closed-form", "baseline", "forced"];
}

impl FromStr for Estimator {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "closed-form" => Ok(Estimator::ClosedForm),
            "baseline" => Ok(Estimator::Baseline),
            "forced" => Ok(Estimator::Forced),
            other => {
                Err(Error::Invalid(format!("unknown method '{other}' (expected closed-form, baseline or forced)")))
            }
        }
    }
}

impl fmt::Display for Estimator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Estimator::ClosedForm => "closed-form",
            Estimator::Baseline => "baseline",
            Estimator::Forced => "forced",
        })
    }
}

/// Hyper-parameters of a constraint fit. `Default` is what `learn-constraint` does with no
/// option: the closed form, `Φ_A` from the data when they hold it (else `rbf:auto`), `S` chosen
/// from the spectrum, refined on the projection error.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstraintSpec {
    /// The estimator.
    pub estimator: Estimator,
    /// Where `Φ_A` comes from; `None`: [`ConstraintSpec::phi_for`].
    pub phi: Option<PhiSpec>,
    /// The constraint dimension `S` of every group; `None`: chosen from each group's spectrum.
    pub dim: Option<usize>,
    /// Refine the closed form on the projection error (exact fits stay as they are; the other
    /// estimators are never refined).
    pub refine: bool,
    /// Task features `Φ_b` of the forced action (required by it, refused by the others).
    pub task_features: Option<TaskFeatures>,
    /// The robot of `jacobian`/`axes` features and `fk` task features; `None`: the LWR-III.
    pub robot: Option<Robot>,
    /// Fit only these groups; `None`: every group.
    pub groups: Option<Vec<i64>>,
    /// Seed of k-means (RBF features) and of the baseline restarts.
    pub seed: u64,
}

impl Default for ConstraintSpec {
    fn default() -> Self {
        ConstraintSpec {
            estimator: Estimator::ClosedForm,
            phi: None,
            dim: None,
            refine: true,
            task_features: None,
            robot: None,
            groups: None,
            seed: 0,
        }
    }
}

/// The forced action's task features and their count `R`.
pub type TaskSet = (TaskFeatures, usize);

/// A fitted constraint model and how it was reached.
#[derive(Debug, Clone)]
pub struct ConstraintFit {
    /// The model, with the per-group diagnostics recorded.
    pub model: ConstraintModel,
    /// The `Φ_A` it was fitted with.
    pub phi: PhiSpec,
    /// The forced action's task features and their count `R`.
    pub task: Option<TaskSet>,
    /// Seconds per fitted group, in the model's group order.
    pub seconds: Vec<f64>,
}

impl ConstraintSpec {
    /// `Φ_A` for `data`: the given source, else the data's `Phi_A` when they hold one, else
    /// `rbf:auto`.
    pub fn phi_for(&self, data: &Dataset) -> PhiSpec {
        match self.phi {
            Some(phi) => phi,
            None if data.phi_a.is_some() => PhiSpec::Data,
            None => PhiSpec::Rbf(RbfFeatures::Auto),
        }
    }

    /// The estimator's shared options for `data`.
    pub fn options(&self, data: &Dataset) -> ConstraintOptions {
        let mut o = ConstraintOptions {
            phi: self.phi_for(data),
            dim: self.dim,
            groups: self.groups.clone(),
            robot: self.robot.clone(),
            refine: (self.refine && self.estimator == Estimator::ClosedForm).then(RefineOptions::default),
            ..Default::default()
        };
        o.rbf.seed = self.seed;
        o
    }

    /// The configured estimator for `data`, with the task features' description for the forced
    /// action. `phi_b` is the data's task features (`Phi_b`: shape and values) for
    /// `task_features` `data`.
    pub fn estimator(
        &self,
        data: &Dataset,
        phi_b: Option<&(Vec<usize>, Vec<f64>)>,
    ) -> Result<(Box<dyn ConstraintEstimator>, Option<TaskSet>)> {
        let options = self.options(data);
        if self.task_features.is_some() && self.estimator != Estimator::Forced {
            return Err(Error::Invalid(format!(
                "--task-features is an option of --method forced, not of --method {}",
                self.estimator
            )));
        }
        Ok(match self.estimator {
            Estimator::ClosedForm => (exact(options), None),
            Estimator::Baseline => {
                (Box::new(Baseline::new(options, BaselineOptions { seed: self.seed, ..Default::default() })), None)
            }
            Estimator::Forced => {
                let (forced, task) = self.forced(data, phi_b, options)?;
                (Box::new(forced), Some(task))
            }
        })
    }

    /// The forced-action estimator for `data` with `options`, its task features evaluated on
    /// `data` (`phi_b`: the data's `Phi_b` for `task_features` `data`).
    fn forced(
        &self,
        data: &Dataset,
        phi_b: Option<&(Vec<usize>, Vec<f64>)>,
        options: ConstraintOptions,
    ) -> Result<(ForcedAction, TaskSet)> {
        let features = self
            .task_features
            .ok_or_else(|| Error::Invalid("--method forced needs --task-features constant|state|fk|data".into()))?;
        if data.u_full.is_none() {
            return Err(Error::Invalid(
                "--method forced learns from the full actions, but the data hold no array 'U_full'".into(),
            ));
        }
        if features == TaskFeatures::Data && phi_b.is_none() {
            return Err(Error::Invalid(
                "--task-features data reads the task features from an array 'Phi_b' (N×R), which is missing".into(),
            ));
        }
        let robot = options.robot_or_default();
        let (r, values) = features.evaluate(&data.x, data.p, data.q, Some(&robot), phi_b)?;
        Ok((ForcedAction::new(options, values, r), (features, r)))
    }

    /// The sufficient statistics of this fit on the samples of `data`, one chunk of a larger
    /// data set (docs/distributed.md): chunks' statistics add, and [`ConstraintSpec::finish`]
    /// turns the sum into the model. For the closed form and the forced action on features that
    /// are not RBF (whose centres depend on all the samples).
    pub fn statistics(
        &self,
        data: &Dataset,
        phi_b: Option<&(Vec<usize>, Vec<f64>)>,
    ) -> Result<super::ConstraintStatistics> {
        let options = self.options(data);
        match self.estimator {
            Estimator::ClosedForm if !matches!(options.phi, PhiSpec::Rbf(_)) => {
                super::ClosedForm::new(options).statistics(data)
            }
            Estimator::Forced if !matches!(options.phi, PhiSpec::Rbf(_)) => {
                self.forced(data, phi_b, options)?.0.statistics(data)
            }
            e => Err(Error::Invalid(format!(
                "method '{e}' with features {} is not a sum over the samples: statistics are for the closed form \
                 and the forced action on data, jacobian, axes or identity features",
                options.phi
            ))),
        }
    }

    /// The model from summed [`ConstraintSpec::statistics`], with the diagnostics `fit` records;
    /// not refined (the refinement iterates over the samples).
    pub fn finish(&self, stats: &super::ConstraintStatistics) -> Result<ConstraintModel> {
        use super::statistics::StatisticsKind;
        if let Some(phi) = self.phi.filter(|&p| p != stats.phi) {
            return Err(Error::Invalid(format!("the statistics were summed with Phi_A = {}, not {phi}", stats.phi)));
        }
        let options = ConstraintOptions {
            phi: stats.phi,
            dim: self.dim,
            robot: self.robot.clone(),
            refine: None,
            ..Default::default()
        };
        let rule = options.rule;
        let mut model = match (self.estimator, stats.kind) {
            (Estimator::ClosedForm, StatisticsKind::ClosedForm) => super::ClosedForm::new(options).finish(stats)?,
            (Estimator::Forced, StatisticsKind::ForcedAction { r }) => {
                ForcedAction::new(options, Vec::new(), r).finish(stats)?
            }
            (m, k) => {
                return Err(Error::Invalid(format!(
                    "statistics of the {k:?} estimator cannot finish a fit with method '{m}'"
                )))
            }
        };
        model.diagnostics = Some(stats.diagnostics(&model, &rule)?);
        Ok(model)
    }

    /// Checks the options and every selected group of `data`, then fits the groups (in parallel;
    /// `done` hears each one) and records the per-group diagnostics in the model.
    pub fn fit(
        &self,
        data: &Dataset,
        phi_b: Option<&(Vec<usize>, Vec<f64>)>,
        done: &(dyn Fn() + Sync),
    ) -> Result<ConstraintFit> {
        let (estimator, task) = self.estimator(data, phi_b)?;
        estimator.check_options()?;
        let groups = select_groups(data, self.groups.as_deref())?;
        for (label, idx) in &groups {
            estimator.check_group(data, *label, idx)?;
        }
        let fitted: Vec<(super::ConstraintGroup, f64)> = groups
            .par_iter()
            .map(|(label, idx)| {
                let t = Instant::now();
                let g = estimator.fit_checked(data, *label, idx)?;
                done();
                Ok((g, t.elapsed().as_secs_f64()))
            })
            .collect::<Result<_>>()?;
        let (fitted, seconds): (Vec<_>, Vec<_>) = fitted.into_iter().unzip();
        let mut model = ConstraintModel::new(data.p, data.q, estimator.model_robot(), fitted)?;
        model.diagnostics = Some(super::diagnostics::diagnose(&model, data, &estimator.options().rule)?);
        Ok(ConstraintFit { model, phi: estimator.options().phi, task, seconds })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimators_parse_once_and_print_back() {
        for s in Estimator::NAMES {
            assert_eq!(s.parse::<Estimator>().unwrap().to_string(), s);
        }
        assert!("closed".parse::<Estimator>().unwrap_err().to_string().contains("closed-form, baseline or forced"));
    }

    #[test]
    fn the_default_is_the_refined_closed_form_on_data_or_rbf_auto() {
        let spec = ConstraintSpec::default();
        let mut d = Dataset::from_states_actions(1, 2, vec![0.5; 4], vec![1.0; 8]).unwrap();
        assert_eq!(spec.phi_for(&d), PhiSpec::Rbf(RbfFeatures::Auto));
        d.phi_a = Some((2, vec![0.0; d.len() * 2 * d.q]));
        assert_eq!(spec.phi_for(&d), PhiSpec::Data);
        assert!(spec.options(&d).refine.is_some());
        let baseline = ConstraintSpec { estimator: Estimator::Baseline, ..spec };
        assert!(baseline.options(&d).refine.is_none());
    }
}
