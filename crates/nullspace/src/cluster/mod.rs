//! Clustering and radial-basis features shared by the constraint and policy learners.

pub mod kmeans;
pub mod rbf;

pub use kmeans::KMeans;
pub use rbf::Rbf;

/// Parses `rbf:K`, the number `K ≥ 1` of normalised Gaussian RBFs on k-means centres that every
/// `rbf:K` spec names (the constraint features `Φ_A`, a global RBF policy, a task-space model's
/// basis `v`): `None` when `s` does not start with `rbf:`, an error when `K` is not a positive
/// integer.
///
/// ```
/// use nullspace::cluster::parse_rbf_count;
/// assert_eq!(parse_rbf_count("rbf:20").unwrap().unwrap(), 20);
/// assert!(parse_rbf_count("rbf:0").unwrap().is_err());
/// assert!(parse_rbf_count("linear").is_none());
/// ```
pub fn parse_rbf_count(s: &str) -> Option<crate::Result<usize>> {
    s.strip_prefix("rbf:").map(|k| match k.parse::<usize>() {
        Ok(k) if k >= 1 => Ok(k),
        _ => Err(crate::Error::Invalid(format!("'{s}': K in rbf:K must be a positive integer"))),
    })
}
