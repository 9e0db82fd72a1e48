//! `nullspace simulate` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `simulate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'simulate' is not implemented yet".into()))
}
