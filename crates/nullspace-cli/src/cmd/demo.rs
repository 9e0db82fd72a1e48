//! `nullspace demo` (not built yet).

use nullspace::{Error, Result};

/// Arguments of `demo`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::Invalid("'demo' is not implemented yet".into()))
}
