//! `nullspace reproduce` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `reproduce`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'reproduce' is not implemented yet".into()))
}
