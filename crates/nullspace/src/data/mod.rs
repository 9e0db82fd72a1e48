//! Datasets, their labels and splits, and the files they live in.

pub mod atomic;
pub mod csv;
pub mod dataset;
pub mod npz;
pub mod split;

pub use dataset::{Dataset, Labels};
