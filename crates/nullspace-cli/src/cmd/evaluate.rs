//! `nullspace evaluate` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `evaluate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'evaluate' is not implemented yet".into()))
}
