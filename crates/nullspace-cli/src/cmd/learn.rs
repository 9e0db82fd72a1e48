//! `nullspace learn` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `learn`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'learn' is not implemented yet".into()))
}
