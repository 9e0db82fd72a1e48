//! `nullspace learn-policy` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `learn-policy`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'learn-policy' is not implemented yet".into()))
}
