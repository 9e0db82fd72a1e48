//! A fitted policy linear in its parameters, `π̃(x) = G(x) θ` (docs/methods.md §4.4): a model class set up
//! on the training data plus its `θ`, and the estimator that fits it with an objective.

use super::classes;
use super::linear::{self, LinearModel};
use super::model_class::{ClassSpec, SetUp};
use super::objective::Method;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// A model class linear in its parameters, set up on training data: any class of the registry
/// ([`classes::classes`]). In a file it is `{"class": <tag>, …the class's fields}`.
#[derive(Debug)]
pub struct ParametricModel(Box<dyn SetUp>);

impl ParametricModel {
    /// The spec that names this model.
    pub fn spec(&self) -> ParametricSpec {
        ParametricSpec(Arc::from(self.0.class_spec()))
    }

    /// The class tag (`task-space`, `global-rbf`, …): the policy file's `format`.
    pub fn class(&self) -> &'static str {
        self.0.class_name()
    }

    /// The concrete model, when it is of class `T`.
    pub fn downcast_ref<T: 'static>(&self) -> Option<&T> {
        self.0.as_any().downcast_ref()
    }
}

impl From<Box<dyn SetUp>> for ParametricModel {
    fn from(m: Box<dyn SetUp>) -> Self {
        ParametricModel(m)
    }
}

impl Clone for ParametricModel {
    fn clone(&self) -> Self {
        ParametricModel(self.0.clone_box())
    }
}

impl PartialEq for ParametricModel {
    fn eq(&self, other: &Self) -> bool {
        self.0.eq_dyn(other.0.as_ref())
    }
}

impl LinearModel for ParametricModel {
    fn p(&self) -> usize {
        self.0.p()
    }
    fn q(&self) -> usize {
        self.0.q()
    }
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn design(&self, x: &[f64], g: &mut [f64]) {
        self.0.design(x, g)
    }
    fn kron_blocks(&self) -> Vec<super::kron::KronBlock> {
        self.0.kron_blocks()
    }
    fn kron_design(&self, x: &[f64], b: &mut [f64], phi: &mut [f64]) {
        self.0.kron_design(x, b, phi)
    }
    fn unpenalised(&self) -> Vec<usize> {
        self.0.unpenalised()
    }
}

/// JSON only: the class's own layout, written as is.
impl Serialize for ParametricModel {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let raw = serde_json::value::RawValue::from_string(self.0.to_json()).map_err(serde::ser::Error::custom)?;
        raw.serialize(s)
    }
}

/// Dispatches on the `class` key through the registry.
impl<'de> Deserialize<'de> for ParametricModel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let value = serde_json::Value::deserialize(d)?;
        let name = value
            .get("class")
            .and_then(|c| c.as_str())
            .ok_or_else(|| D::Error::custom("the model has no 'class'"))?
            .to_string();
        let class = classes::by_name(&name).ok_or_else(|| {
            D::Error::custom(format!("unknown model class '{name}' (expected {})", class_names(" or ")))
        })?;
        (class.load)(value).map(ParametricModel).map_err(D::Error::custom)
    }
}

/// The registered class tags, `a, b or c` (`last` joins the last two).
pub fn class_names(last: &str) -> String {
    join(classes::classes().iter().map(|c| c.name).collect(), last)
}

fn join(names: Vec<&str>, last: &str) -> String {
    match names.split_last() {
        Some((l, rest)) if !rest.is_empty() => format!("{}{last}{l}", rest.join(", ")),
        _ => names.concat(),
    }
}

/// The name of a parametric model and its structure, parsed by the class whose prefix it
/// starts with (`rbf:K`, `task:…`, docs/policy.md "Model classes"); two specs are equal when
/// they are spelt the same canonically (`Display`).
#[derive(Debug, Clone)]
pub struct ParametricSpec(Arc<dyn ClassSpec>);

impl PartialEq for ParametricSpec {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl Eq for ParametricSpec {}

impl FromStr for ParametricSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        match classes::by_spec(t) {
            Some(class) => Ok(ParametricSpec(Arc::from((class.parse)(t)?))),
            None => {
                let mut names = vec!["local"];
                names.extend(classes::classes().iter().map(|c| c.syntax));
                names.push("auto");
                Err(Error::Invalid(format!("unknown policy model '{s}' (expected {})", join(names, " or "))))
            }
        }
    }
}

impl fmt::Display for ParametricSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

impl ParametricSpec {
    /// Sets the model up on `data` (bases placed on its states with seed `seed`); classes that
    /// need kinematics (task-space) take the `robot`, and the task points from the data.
    pub fn build(&self, data: &Dataset, robot: &Robot, seed: u64) -> Result<ParametricModel> {
        self.0.build(data, robot, seed).map(ParametricModel)
    }

    /// Sets the model up on given centres (`K×P` row-major) of variance `var` (`--centres`,
    /// `--var`): a global RBF model's RBFs; an error for a class that places no such centres.
    pub fn build_on_centres(&self, data: &Dataset, centres: &[f64], var: f64) -> Result<ParametricModel> {
        match self.0.build_on_centres(data, centres, var) {
            Some(m) => m.map(ParametricModel),
            None => Err(Error::Invalid(format!(
                "--centres and --var give the fields of local models or the centres of rbf:K; model '{self}' places \
                 its own bases"
            ))),
        }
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
