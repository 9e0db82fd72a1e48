//! Learning the unconstrained policy π̃ (docs/methods.md §4): objectives (LWCC, LWCP, DPL) and model classes.
//!
//! Objectives ([`Method`]) are separate from model classes: local linear models on receptive
//! fields ([`LocalLinearPolicy`], thesis eq. 2.18, fitted per model by [`PolicyLearner`]), and
//! models linear in their parameters `π̃(x) = G(x) θ` ([`linear::LinearModel`]: the global RBF
//! model and the task-space family, docs/methods.md §4.4), where every objective is one least-squares
//! problem. [`select`] picks a model by cross-validated constrained error; [`Policy`] is any
//! fitted policy, with `predict_into` and a tagged, versioned file.

pub mod additive;
pub mod classes;
pub mod dense;
pub mod fields;
pub mod file;
pub mod global_rbf;
pub mod kron;
pub mod learner;
pub mod linear;
pub mod model;
pub mod model_class;
pub mod objective;
pub mod parametric;
pub mod polynomial;
pub mod select;
pub mod spec;
pub mod statistics;
pub mod task_space;

pub use dense::Assembly;
pub use fields::{FieldOptions, ReceptiveFields, Weighting};
pub use file::Policy;
pub use learner::{PolicyLearner, PolicyOptions};
pub use model::LocalLinearPolicy;
pub use model_class::ModelClass;
pub use objective::{Method, Solver};
pub use parametric::{ParametricModel, ParametricPolicy, ParametricSpec};
pub use spec::{ModelChoice, PolicyFit, PolicySpec, PolicyStatistics, Selected, Stage};
pub use statistics::{LocalStatistics, ParametricStatistics};
pub use task_space::{TaskSpaceModel, TaskSpaceSpec};
