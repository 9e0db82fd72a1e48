//! `nullspace evaluate`: the policy errors NUPE, NCPE, NCCE of a learnt policy on a dataset.

use crate::common::{fmt_num, write_json};
use nullspace::data::read_dataset;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::Policy;
use nullspace::recording::Bundle;
use nullspace::Result;
use std::path::PathBuf;

/// Evaluate a learnt policy on a dataset: NUPE, NCPE, NCCE.
///
/// Prints, on held-out data, the errors of thesis eqs. (3.21)–(3.23), normalised by the variance
/// of the true policy σ²_π (docs/methods.md §4.3):
///   NUPE  Σ‖π − π̃‖² / (N σ²_π)           needs Pi
///   NCPE  Σ‖Nπ − Nπ̃‖² / (N σ²_π)         needs Pi and N
///   NCCE  Σ‖u − ûûᵀπ̃‖² / (N σ²_π)        needs Pi
/// and CCE = Σ‖u − ûûᵀπ̃‖² / N (unnormalised), which needs only X and U (real recordings).
/// MODEL is a policy file or a model bundle directory (from `learn`), whose policy is evaluated.
///
/// With a constraint model (JSON from `learn-constraint`) instead of a policy: NPOE per group and
/// over all samples (eq. 3.25), and NPPE (eq. 3.24) where the data carry Pi and N:
///   nullspace evaluate constraint.json test.npz [--json errors.json]
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Policy file (JSON, from `learn-policy`), model bundle directory (from `learn`) or
    /// constraint model (JSON, from `learn-constraint`).
    pub model: PathBuf,
    /// Dataset to evaluate on (.npz, or CSV with x0…, u0… columns).
    pub data: PathBuf,
    /// Also write the errors as JSON ({"nupe", "ncpe", "ncce", "cce"}, null where not computable);
    /// an existing file is replaced, with a note.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    if let Some(json) = &args.json {
        crate::common::check_output(json, &[&args.model, &args.data])?;
    }
    if super::constraint_model::is_constraint_model(&args.model) {
        return super::constraint_model::evaluate(&args.model, &args.data, args.json.as_deref());
    }
    let policy = if args.model.is_dir() { Bundle::load(&args.model)?.policy } else { Policy::load(&args.model)? };
    let data = read_dataset(&args.data)?;
    policy.check_dimensions(data.p, data.q)?;
    let pi_hat = policy.predict_all(&data.x)?;
    let e = PolicyErrors::evaluate(&data, &pi_hat)?;
    let show = |v: Option<f64>, why: &str| v.map(fmt_num).unwrap_or_else(|| format!("n/a ({why})"));
    println!("samples  {}", data.len());
    println!("NUPE     {}", show(e.nupe, "no Pi in the data"));
    println!("NCPE     {}", show(e.ncpe, if data.pi.is_none() { "no Pi in the data" } else { "no N in the data" }));
    println!("NCCE     {}", show(e.ncce, "no Pi in the data"));
    println!("CCE      {}", fmt_num(e.cce));
    if let Some(path) = &args.json {
        write_json(path, &e)?;
    }
    Ok(())
}
