//! Datasets, their labels and splits, and the files they live in.

pub mod atomic;
pub mod csv;
pub mod dataset;
pub mod npz;
pub mod split;
pub mod task_points;

pub use dataset::{Dataset, Labels};
pub use task_points::TaskPoints;

/// Reads a text file the user gives (`what` names its kind, e.g. "a JSON policy file"); a binary
/// file such as an `.npz` passed by mistake is an error saying so, not "stream did not contain
/// valid UTF-8".
pub fn read_text(path: &std::path::Path, what: &str) -> crate::Result<String> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|_| crate::Error::parse(path, None, format!("not a text file: expected {what}")))
}
