//! nullspace: learning constrained null-space policies from demonstrations.
//!
//! A demonstrated action decomposes as `u = A(x)⁺b(x) + N(x)π(x)` (thesis eq. 2.2). From data
//! alone this library learns the constraint `Λ̃` (hence the projection `Ñ`, [`constraint`]) and the
//! unconstrained policy `π̃` ([`policy`]), with the simulator ([`robot`], [`sim`]) and experiments
//! ([`experiments`]) of the thesis "Learning Constrained Null Space Policies" (Bosga, 2016).
//!
//! Data flow: robot → sim → [`data::Dataset`] → constraint → policy → [`metrics`] → report.

// `!(x > 0.0)` is how a check says "positive, and not NaN": the negated comparisons are meant.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cluster;
pub mod constraint;
pub mod data;
pub mod error;
pub mod experiments;
pub mod format;
pub mod linalg;
pub mod metrics;
pub mod policy;
pub mod recording;
pub mod rng;
pub mod robot;
pub mod sim;

pub use data::Dataset;
pub use error::{Error, Result};
