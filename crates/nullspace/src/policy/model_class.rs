//! What a policy model class linear in its parameters (`π̃(x) = G(x) θ`, docs/methods.md §4.4)
//! provides, and its registry entry ([`ModelClass`]; the registry is [`super::classes`]).
//!
//! A class is one file with two types:
//! - its **spec** (the name a user writes, `rbf:20`, `task:J=…`), `FromStr` + `Display` (the
//!   canonical spelling) + [`ClassSpec`], which sets the model up on training data;
//! - its **set-up model** (the spec plus whatever it placed on the data: RBF centres, a robot),
//!   [`LinearModel`] (the design `G(x)`) + serde + [`Class`] (its tag and spec). [`SetUp`], the
//!   object-safe form the rest of the library holds, follows for every [`Class`].
//!
//! and one `pub const CLASS: ModelClass` that the registry lists. The policy file, `--model`'s
//! parser and `--model auto`'s family reach the class only through that entry.

use super::linear::LinearModel;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::any::Any;
use std::fmt;

/// A parsed model spec: sets the class up on training data (docs/methods.md §4.4).
pub trait ClassSpec: fmt::Display + fmt::Debug + Send + Sync {
    /// The model of this spec set up on `data` (bases placed on its states with seed `seed`);
    /// classes that need kinematics take `robot`.
    fn build(&self, data: &Dataset, robot: &Robot, seed: u64) -> Result<Box<dyn SetUp>>;

    /// The model of this spec on given centres (`K×P` row-major, `P` the data's) of variance
    /// `var` instead of the ones [`ClassSpec::build`] places; `None` for a class whose bases are
    /// not centres with one variance.
    fn build_on_centres(&self, _data: &Dataset, _centres: &[f64], _var: f64) -> Option<Result<Box<dyn SetUp>>> {
        None
    }
}

/// A class's set-up model type: its design `G(x)` ([`LinearModel`]), its file layout (serde;
/// the file's `model` object is this type's fields after `"class": NAME`) and its spec.
pub trait Class: LinearModel + Serialize + DeserializeOwned + Clone + PartialEq + fmt::Debug + 'static {
    /// The class tag: the policy file's `format` and its model's `class`.
    const NAME: &'static str;
    /// The spec that names this model (its `Display` is what `describe` prints).
    fn spec(&self) -> Box<dyn ClassSpec>;
}

/// A set-up model of any class, as the library holds it (implemented for every [`Class`]).
pub trait SetUp: LinearModel + fmt::Debug {
    /// The class tag ([`Class::NAME`]).
    fn class_name(&self) -> &'static str;
    /// The spec that names this model.
    fn class_spec(&self) -> Box<dyn ClassSpec>;
    /// The file's `model` object: `{"class": NAME, …the type's fields in declaration order}`.
    fn to_json(&self) -> String;
    /// A boxed copy.
    fn clone_box(&self) -> Box<dyn SetUp>;
    /// Equal class and equal fields.
    fn eq_dyn(&self, other: &dyn SetUp) -> bool;
    /// The concrete model, for downcasting.
    fn as_any(&self) -> &dyn Any;
}

/// `{"class": NAME, …fields}`, byte for byte what serde writes for an internally tagged enum.
#[derive(Serialize)]
struct Tagged<'a, T> {
    class: &'static str,
    #[serde(flatten)]
    model: &'a T,
}

impl<T: Class> SetUp for T {
    fn class_name(&self) -> &'static str {
        T::NAME
    }
    fn class_spec(&self) -> Box<dyn ClassSpec> {
        self.spec()
    }
    fn to_json(&self) -> String {
        serde_json::to_string(&Tagged { class: T::NAME, model: self }).expect("a model always serialises")
    }
    fn clone_box(&self) -> Box<dyn SetUp> {
        Box::new(self.clone())
    }
    fn eq_dyn(&self, other: &dyn SetUp) -> bool {
        other.as_any().downcast_ref::<T>().is_some_and(|o| o == self)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Reads a file's `model` object (its `class` key already matched to `T::NAME`) as a `T`.
pub fn load<T: Class>(mut value: serde_json::Value) -> Result<Box<dyn SetUp>> {
    if let Some(map) = value.as_object_mut() {
        map.remove("class");
    }
    let model: T = serde_json::from_value(value).map_err(|e| Error::Invalid(format!("a {} model: {e}", T::NAME)))?;
    Ok(Box::new(model))
}

/// Parses `s` as the spec type `S` of a class (for [`ModelClass::parse`]).
pub fn parse<S>(s: &str) -> Result<Box<dyn ClassSpec>>
where
    S: ClassSpec + std::str::FromStr<Err = Error> + 'static,
{
    Ok(Box::new(s.parse::<S>()?))
}

/// One registry entry: everything the library needs to know about a model class.
pub struct ModelClass {
    /// The class tag ([`Class::NAME`]): the policy file's `format` and its model's `class`.
    pub name: &'static str,
    /// The prefix of its specs (`rbf:`, `task:`): a spec starting with it is this class's.
    pub prefix: &'static str,
    /// Its spec syntax, for messages (`rbf:K`).
    pub syntax: &'static str,
    /// Parses a spec starting with `prefix`.
    pub parse: fn(&str) -> Result<Box<dyn ClassSpec>>,
    /// Reads the file's `model` object ([`load`]).
    pub load: fn(serde_json::Value) -> Result<Box<dyn SetUp>>,
    /// Its members in `--model auto`'s family for these data and robot (spec strings, in order;
    /// empty when the class takes no part in the selection).
    pub family: fn(&Dataset, &Robot) -> Vec<String>,
}

impl fmt::Debug for ModelClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ModelClass").field("name", &self.name).field("prefix", &self.prefix).finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::global_rbf::GlobalRbfModel;
    use crate::policy::task_space::TaskSpaceModel;

    /// The layout of the files written before the registry: serde's internally tagged enum.
    #[derive(Serialize)]
    #[serde(tag = "class", rename_all = "kebab-case")]
    enum Before<'a> {
        TaskSpace(&'a TaskSpaceModel),
        GlobalRbf(&'a GlobalRbfModel),
    }

    #[test]
    fn the_model_object_is_byte_identical_to_the_tagged_enum_layout() {
        let x: Vec<f64> = (0..90).map(|i| ((i as f64) * 0.731).sin() * 1.7).collect();
        let rbf = GlobalRbfModel::new(4, 9, 7, &x, 3).unwrap();
        let spec = "task:J=tool.xy,y=q,v=rbf:3".parse().unwrap();
        let task = TaskSpaceModel::new(spec, Robot::lwr3(), 9, None, &x, 1).unwrap();
        assert_eq!(SetUp::to_json(&rbf), serde_json::to_string(&Before::GlobalRbf(&rbf)).unwrap());
        assert_eq!(SetUp::to_json(&task), serde_json::to_string(&Before::TaskSpace(&task)).unwrap());
        let back = load::<TaskSpaceModel>(serde_json::from_str(&SetUp::to_json(&task)).unwrap()).unwrap();
        assert!(back.eq_dyn(&task) && !back.eq_dyn(&rbf));
        assert!(load::<GlobalRbfModel>(serde_json::json!({"class": "global-rbf", "q": 1})).is_err());
    }
}
