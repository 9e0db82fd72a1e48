//! nullspace: learning constrained null-space policies from demonstrations.
//!
//! A demonstrated action decomposes as `u = A(x)⁺b(x) + N(x)π(x)` (thesis eq. 2.2). From data
//! alone this library learns the constraint `Λ̃` (hence the projection `Ñ`, [`constraint`]) and the
//! unconstrained policy `π̃` ([`policy`]), with the simulator ([`robot`], [`sim`]) and experiments
//! ([`experiments`]) of the thesis "Learning Constrained Null Space Policies" (Bosga, 2016).
//!
//! Data flow: robot → sim → [`data::Dataset`] → constraint → policy → [`metrics`] → report; for
//! recordings, [`recording`] → [`pipeline`] → a model bundle.
//!
//! The front ends (the CLI, the Python package, [`pipeline::learn`]) set a fit up one way: a
//! [`constraint::ConstraintSpec`] or a [`policy::PolicySpec`], whose `Default` is what the CLI
//! does with no option, and its `fit`. [`prelude`] holds the names a user needs.
//!
//! # Example
//!
//! A three-joint arm whose third joint is held fixed (`A = [0 0 1]`, so `N = diag(1, 1, 0)`)
//! follows the policy `π(x) = −x`; only `u = Nπ` is observed. The closed form recovers the
//! constraint exactly, and DPL fitted on the data reproduces the observed actions:
//!
//! ```
//! use nullspace::prelude::*;
//!
//! // States on a grid, actions u = N π(x) with π(x) = −x and N = diag(1, 1, 0).
//! let (mut x, mut u) = (Vec::new(), Vec::new());
//! for i in 0..20 {
//!     let s = [0.1 * i as f64 - 1.0, (0.37 * i as f64).sin(), (0.71 * i as f64).cos()];
//!     x.extend_from_slice(&s);
//!     u.extend_from_slice(&[-s[0], -s[1], 0.0]);
//! }
//! let data = Dataset::from_states_actions(3, 3, x, u)?;
//!
//! // The constraint in joint space (Φ_A = I): Λ̃ = ±[0 0 1], exactly.
//! let spec = ConstraintSpec { phi: Some(PhiSpec::Identity), ..Default::default() };
//! let model = spec.fit(&data, None, &|| {})?.model;
//! let n = model.projection(0, data.x(0), None)?;
//! let want = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 1.0, 0.0]));
//! assert!((n - want).amax() < 1e-12);
//!
//! // A policy by direct regression of u (DPL) with local linear models, from the same data.
//! let spec = PolicySpec { model: Some(ModelChoice::Local), ..PolicySpec::new(Method::Dpl) };
//! let policy = spec.fit(&data, None, &|_| {})?.policy;
//! let u_hat = policy.predict_all(&data.x)?;
//! let err = u_hat.iter().zip(&data.u).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
//! assert!(err < 1e-6, "largest error {err}");
//! # Ok::<(), nullspace::Error>(())
//! ```

// `!(x > 0.0)` is how a check says "positive, and not NaN": the negated comparisons are meant.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// The names a user of the library needs: the data, the two specs and what they fit, the robot.
pub mod prelude {
    pub use crate::constraint::{ConstraintFit, ConstraintModel, ConstraintSpec, Estimator, PhiSpec, TaskFeatures};
    pub use crate::data::Dataset;
    pub use crate::error::{Error, Result};
    pub use crate::policy::{Method, ModelChoice, Policy, PolicyFit, PolicySpec};
    pub use crate::robot::Robot;
}

pub mod cluster;
pub mod constraint;
pub mod data;
pub mod error;
pub mod experiments;
pub mod format;
pub mod linalg;
pub mod metrics;
pub mod pipeline;
pub mod policy;
pub mod recording;
pub mod rng;
pub mod robot;
pub mod sim;

pub use data::Dataset;
pub use error::{Error, Result};
