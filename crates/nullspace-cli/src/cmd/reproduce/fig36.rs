//! `reproduce fig-3.6` (not built yet).

use super::Args;
use nullspace::{Error, Result};

/// Runs Figure 3.6's experiment and prints it.
pub fn run(_args: &Args) -> Result<()> {
    Err(Error::Invalid("'reproduce fig-3.6' is not implemented yet".into()))
}
