//! A fitted policy linear in its parameters, `π̃(x) = G(x) θ` (docs/methods.md §4.4): a model class set up
//! on the training data plus its `θ`, and the estimator that fits it with an objective.

use super::global_rbf::GlobalRbfModel;
use super::linear::{self, LinearModel};
use super::objective::Method;
use super::task_space::{TaskSpaceModel, TaskSpaceSpec};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A model class linear in its parameters, set up on training data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "class", rename_all = "kebab-case")]
pub enum ParametricModel {
    /// `J_F(q)⁺ V ψ(y(x)) + L x̄`.
    TaskSpace(TaskSpaceModel),
    /// `W φ(x) + w_0`.
    GlobalRbf(GlobalRbfModel),
}

impl ParametricModel {
    fn inner(&self) -> &dyn LinearModel {
        match self {
            ParametricModel::TaskSpace(m) => m,
            ParametricModel::GlobalRbf(m) => m,
        }
    }

    /// The spec that names this model.
    pub fn spec(&self) -> ParametricSpec {
        match self {
            ParametricModel::TaskSpace(m) => ParametricSpec::TaskSpace(m.spec.clone()),
            ParametricModel::GlobalRbf(m) => ParametricSpec::GlobalRbf(m.rbf.len()),
        }
    }
}

impl LinearModel for ParametricModel {
    fn p(&self) -> usize {
        self.inner().p()
    }
    fn q(&self) -> usize {
        self.inner().q()
    }
    fn dim(&self) -> usize {
        self.inner().dim()
    }
    fn design(&self, x: &[f64], g: &mut [f64]) {
        self.inner().design(x, g)
    }
    fn kron_blocks(&self) -> Vec<super::kron::KronBlock> {
        self.inner().kron_blocks()
    }
    fn kron_design(&self, x: &[f64], b: &mut [f64], phi: &mut [f64]) {
        self.inner().kron_design(x, b, phi)
    }
}

/// The name of a parametric model class and its structure: `rbf:K` (global RBF) or a
/// task-space spec `task:…` ([`TaskSpaceSpec`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ParametricSpec {
    /// Global RBF model with `K` centres.
    GlobalRbf(usize),
    /// A task-space member.
    TaskSpace(TaskSpaceSpec),
}

impl FromStr for ParametricSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        if t.starts_with("task:") {
            return Ok(ParametricSpec::TaskSpace(t.parse()?));
        }
        match crate::cluster::parse_rbf_count(t) {
            Some(Ok(k)) => Ok(ParametricSpec::GlobalRbf(k)),
            _ => Err(Error::Invalid(format!(
                "unknown policy model '{s}' (expected local, rbf:K, task:J=...,y=...,v=... or auto)"
            ))),
        }
    }
}

impl fmt::Display for ParametricSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParametricSpec::GlobalRbf(k) => write!(f, "rbf:{k}"),
            ParametricSpec::TaskSpace(s) => s.fmt(f),
        }
    }
}

impl ParametricSpec {
    /// Sets the model up on `data` (RBF centres on its states, seed `seed`); task-space models
    /// need the `robot` and take the task points from the data.
    pub fn build(&self, data: &Dataset, robot: &Robot, seed: u64) -> Result<ParametricModel> {
        match self {
            ParametricSpec::GlobalRbf(k) => {
                Ok(ParametricModel::GlobalRbf(GlobalRbfModel::new(*k, data.p, data.q, &data.x, seed)?))
            }
            ParametricSpec::TaskSpace(s) => {
                if robot.dof() != data.q {
                    return Err(Error::Shape(format!(
                        "robot '{}' has {} joints but the actions have Q = {}",
                        robot.name,
                        robot.dof(),
                        data.q
                    )));
                }
                Ok(ParametricModel::TaskSpace(TaskSpaceModel::new(
                    s.clone(),
                    robot.clone(),
                    data.p,
                    data.task_points.clone(),
                    &data.x,
                    seed,
                )?))
            }
        }
    }

    /// Number of parameters of the model once set up (for simplicity ordering).
    pub fn complexity(&self, model: &ParametricModel) -> usize {
        model.dim()
    }
}

/// A fitted parametric policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParametricPolicy {
    /// The objective it was fitted with.
    pub method: Method,
    /// Its relative ridge `λ` ([`linear::ridge_solve`]).
    pub ridge: f64,
    /// The model class, set up.
    pub model: ParametricModel,
    /// `θ`.
    pub theta: Vec<f64>,
}

impl ParametricPolicy {
    /// Fits `model` with `method` and ridge `ridge` on `data` (`projections` `Ñ_n` for LWCP).
    pub fn fit(
        model: ParametricModel,
        method: Method,
        ridge: f64,
        data: &Dataset,
        projections: Option<&[DMatrix<f64>]>,
    ) -> Result<Self> {
        data.validate()?;
        let theta = linear::fit(&model, method, data, projections, ridge)?;
        Ok(ParametricPolicy { method, ridge, model, theta: theta.as_slice().to_vec() })
    }

    /// `π̃` of every row of `x` (`N×P`) into `out` (`N×Q`).
    pub fn predict_into(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        linear::predict_into(&self.model, &self.theta, x, out)
    }

    /// Checks the parameter count against the model (after loading a file).
    pub fn check(&self) -> Result<()> {
        if self.theta.len() != self.model.dim() {
            return Err(Error::Shape(format!(
                "{} parameters for model '{}', which has {}",
                self.theta.len(),
                self.model.spec(),
                self.model.dim()
            )));
        }
        if self.theta.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("the policy's parameters hold NaN or infinite values".into()));
        }
        Ok(())
    }
}
