//! Clustering and radial-basis features shared by the constraint and policy learners.

pub mod kmeans;
pub mod rbf;

pub use kmeans::KMeans;
pub use rbf::Rbf;
