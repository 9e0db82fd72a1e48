//! `nullspace predict` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `predict`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'predict' is not implemented yet".into()))
}
