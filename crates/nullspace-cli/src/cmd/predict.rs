//! `nullspace predict`: the learnt policy π̃(x) for the states of a dataset.

use crate::common::timed;
use nullspace::data::atomic::check_not_input;
use nullspace::data::npz::{read_npz, write_arrays};
use nullspace::policy::LocalLinearPolicy;
use nullspace::{Error, Result};
use std::path::{Path, PathBuf};

/// Arguments of `predict`.
///
/// Writes PRED.npz holding one array, Pi_hat (N×Q): π̃ at every state X of the data, by the
/// weighted mean of the local models (thesis eq. 2.18).
///
/// With a model bundle directory (from `learn`) instead of a policy file:
///   nullspace predict MODEL_DIR STATES --out FILE
/// STATES is a .npz with X (or a CSV with x0… columns); FILE (.npz: X, Pi, N as G×N×Q×Q,
/// constraint; otherwise CSV: x…, pi…, N_g<label>_i_j) holds π̃(x) and, per group, Ñ(x).
///
/// With a constraint model (JSON from `learn-constraint`): OUT.npz holds N (N×Q×Q), Ñ(x) of
/// every sample of DATA for its constraint group, and the labels `constraint`:
///   nullspace predict constraint.json DATA.npz --out P.npz
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Policy file (JSON, from `learn-policy`), or a model bundle directory from `learn`, for
    /// which DATA may be a .npz or CSV of states and the output holds π̃ and Ñ per group.
    pub model: PathBuf,
    /// Dataset .npz whose states X are predicted at.
    pub data: PathBuf,
    /// Output .npz with the array Pi_hat (N×Q), written atomically.
    #[arg(long)]
    pub out: PathBuf,
}

/// Predicts with a policy file at the states of `data` and writes `Pi_hat` to `out`; returns
/// the number of samples.
pub fn predict_policy(model: &Path, data: &Path, out: &Path) -> Result<usize> {
    let policy = LocalLinearPolicy::load(model)?;
    let d = read_npz(data)?;
    if d.p != policy.p() {
        return Err(Error::Shape(format!(
            "the policy expects states of dimension {} but {} has P = {}",
            policy.p(),
            data.display(),
            d.p
        )));
    }
    let pi_hat = policy.predict_all(&d.x)?;
    write_arrays(out, &[("Pi_hat", vec![d.len(), policy.q], &pi_hat)])?;
    Ok(d.len())
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    check_not_input(&args.out, &[&args.model, &args.data])?;
    if args.model.is_dir() {
        // A model bundle from `learn`: π̃ and Ñ per group (docs/recordings.md).
        return super::predict_bundle::run(&args.model, &args.data, &args.out);
    }
    if super::constraint_model::is_constraint_model(&args.model) {
        return super::constraint_model::predict(&args.model, &args.data, &args.out);
    }
    let (n, t) = timed(|| predict_policy(&args.model, &args.data, &args.out));
    println!("predicted {} states in {t:.2} s; wrote {}", n?, args.out.display());
    Ok(())
}
