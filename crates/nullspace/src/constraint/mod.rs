//! Learning the constraint Λ̃ (SPEC §3): closed-form estimator and the baseline.

pub mod baseline;
