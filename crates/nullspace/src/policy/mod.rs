//! Learning the unconstrained policy π̃ (docs/methods.md §4): receptive fields, LWCC, LWCP, DPL.
//!
//! A policy is a set of local linear models `π_m(x) = B_m x̄`, `x̄ = (x, 1)`, each fitted by
//! weighted least squares with one of three objectives ([`Method`]), combined by their Gaussian
//! weights (thesis eq. 2.18). Configure a [`PolicyLearner`], `fit` it on a [`crate::Dataset`], and
//! ask the returned [`LocalLinearPolicy`] to `predict`.

pub mod fields;
pub mod learner;
pub mod model;
pub mod objective;

pub use fields::{FieldOptions, ReceptiveFields, Weighting};
pub use learner::{PolicyLearner, PolicyOptions};
pub use model::LocalLinearPolicy;
pub use objective::{Method, Solver};
