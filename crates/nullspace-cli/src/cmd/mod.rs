//! One module per subcommand: its arguments (clap) and its `run`.

pub mod constraint_model;
pub mod demo;
pub mod evaluate;
pub mod learn;
pub mod learn_constraint;
pub mod learn_policy;
pub mod predict;
pub mod predict_bundle;
pub mod reproduce;
pub mod rollout;
pub mod simulate;
