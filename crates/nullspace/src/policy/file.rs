//! Any fitted policy ([`Policy`]) and its file: JSON with a `format` tag (the model class) and a
//! `version`; loading dispatches on the tag, and files without one (version 1) are local linear.
//!
//! - `local-linear`: see [`super::model`].
//! - every class of the registry ([`super::classes`]: `task-space`, `global-rbf`, `polynomial`):
//!   `{"format", "version", "method", "ridge", "model": {"class", … the set-up model (spec,
//!   robot, task points, RBFs)}, "theta": […]}`, `format` and `class` both the class tag.

use super::model::LocalLinearPolicy;
use super::objective::Method;
use super::parametric::{class_names, ParametricModel, ParametricPolicy};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the policy files this library writes.
pub const VERSION: u32 = 2;
/// Format tag of local linear policy files.
pub const LOCAL_LINEAR: &str = "local-linear";

/// A fitted policy of any model class.
#[derive(Debug, Clone, PartialEq)]
pub enum Policy {
    /// Local linear models on receptive fields (thesis eq. 2.18).
    LocalLinear(LocalLinearPolicy),
    /// A model linear in its parameters (docs/methods.md §4.4).
    Parametric(ParametricPolicy),
}

/// The parametric policy file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParametricFile {
    format: String,
    version: u32,
    method: Method,
    ridge: f64,
    model: ParametricModel,
    theta: Vec<f64>,
}

#[derive(Deserialize)]
struct Tag {
    #[serde(default)]
    format: Option<String>,
    #[serde(default)]
    version: Option<u32>,
}

/// Checks a policy file's `version` (absent: version 1): from 1 to [`VERSION`].
pub(super) fn check_version(version: Option<u32>, source: &str) -> Result<()> {
    match version {
        Some(v) if v > VERSION => Err(Error::parse(
            source,
            None,
            format!("policy file version {v} is newer than this program reads ({VERSION})"),
        )),
        Some(0) => Err(Error::parse(source, None, format!("policy file version 0 was never written (1 to {VERSION})"))),
        _ => Ok(()),
    }
}

impl Policy {
    /// State dimension `P`.
    pub fn p(&self) -> usize {
        use super::linear::LinearModel;
        match self {
            Policy::LocalLinear(p) => p.p(),
            Policy::Parametric(p) => p.model.p(),
        }
    }

    /// Action dimension `Q`.
    pub fn q(&self) -> usize {
        use super::linear::LinearModel;
        match self {
            Policy::LocalLinear(p) => p.q,
            Policy::Parametric(p) => p.model.q(),
        }
    }

    /// The objective it was fitted with.
    pub fn method(&self) -> Method {
        match self {
            Policy::LocalLinear(p) => p.method,
            Policy::Parametric(p) => p.method,
        }
    }

    /// A short name of the model: `local-linear (M models)` or its spec.
    pub fn describe(&self) -> String {
        match self {
            Policy::LocalLinear(p) => format!("local linear ({} models)", p.models()),
            Policy::Parametric(p) => p.model.spec().to_string(),
        }
    }

    /// `π̃` of every row of `x` (`N×P` row-major) into `out` (`N×Q`); shapes and values checked.
    pub fn predict_into(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        match self {
            Policy::LocalLinear(p) => {
                let v = p.predict_all(x)?;
                if v.len() != out.len() {
                    return Err(Error::Shape(format!("an output of {} values for {} predictions", out.len(), v.len())));
                }
                out.copy_from_slice(&v);
                Ok(())
            }
            Policy::Parametric(p) => p.predict_into(x, out),
        }
    }

    /// `π̃` of every row of `x`, `N×Q` row-major.
    pub fn predict_all(&self, x: &[f64]) -> Result<Vec<f64>> {
        let p = self.p();
        if !x.len().is_multiple_of(p) {
            return Err(Error::Shape(format!("{} state values are not whole states of dimension {p}", x.len())));
        }
        let mut out = vec![0.0; x.len() / p * self.q()];
        self.predict_into(x, &mut out)?;
        Ok(out)
    }

    /// Checks that data of state dimension `p` and action dimension `q` suit this policy.
    pub fn check_dimensions(&self, p: usize, q: usize) -> Result<()> {
        if p != self.p() || q != self.q() {
            return Err(Error::Shape(format!(
                "the policy maps states of dimension {} to actions of dimension {}, but the data have P = {p}, Q = {q}",
                self.p(),
                self.q()
            )));
        }
        Ok(())
    }

    /// The policy file's JSON text.
    pub fn to_json(&self) -> String {
        match self {
            Policy::LocalLinear(p) => p.to_json(),
            Policy::Parametric(p) => {
                let f = ParametricFile {
                    format: p.model.class().into(),
                    version: VERSION,
                    method: p.method,
                    ridge: p.ridge,
                    model: p.model.clone(),
                    theta: p.theta.clone(),
                };
                serde_json::to_string(&f).expect("a policy always serialises")
            }
        }
    }

    /// Parses a policy file of any format; `source` names it in errors.
    pub fn from_json(text: &str, source: &str) -> Result<Self> {
        let tag: Tag =
            serde_json::from_str(text).map_err(|e| Error::parse(source, None, format!("not a policy file: {e}")))?;
        check_version(tag.version, source)?;
        match tag.format.as_deref() {
            None | Some(LOCAL_LINEAR) => Ok(Policy::LocalLinear(LocalLinearPolicy::from_json(text, source)?)),
            Some(tagged) if super::classes::by_name(tagged).is_some() => {
                let f: ParametricFile = serde_json::from_str(text)
                    .map_err(|e| Error::parse(source, None, format!("not a '{tagged}' policy file: {e}")))?;
                if f.model.class() != tagged {
                    return Err(Error::parse(
                        source,
                        None,
                        format!("format '{tagged}' but the model is another class ('{}')", f.model.class()),
                    ));
                }
                let p = ParametricPolicy { method: f.method, ridge: f.ridge, model: f.model, theta: f.theta };
                p.check().map_err(|e| Error::parse(source, None, e))?;
                Ok(Policy::Parametric(p))
            }
            Some(other) => Err(Error::parse(
                source,
                None,
                format!("unknown policy format '{other}' (expected {LOCAL_LINEAR}, {})", class_names(" or ")),
            )),
        }
    }

    /// Writes the policy file (atomically).
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::data::atomic::write_string_atomic(path, &(self.to_json() + "\n"))
    }

    /// Reads a policy file of any format.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::data::read_text(path, "a JSON policy file")?;
        Self::from_json(&text, &path.display().to_string())
    }
}
