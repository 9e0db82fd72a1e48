//! `reproduce fig-3.8 | table-3.1 | table-3.2 | table-3.3` (not built yet).

use super::Args;
use nullspace::{Error, Result};

/// Runs one of the policy-learning experiments and prints it.
pub fn run(_args: &Args, experiment: &str) -> Result<()> {
    Err(Error::Invalid(format!("'reproduce {experiment}' is not implemented yet")))
}
