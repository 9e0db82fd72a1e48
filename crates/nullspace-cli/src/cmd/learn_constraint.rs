//! `nullspace learn-constraint` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `learn-constraint`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'learn-constraint' is not implemented yet".into()))
}
