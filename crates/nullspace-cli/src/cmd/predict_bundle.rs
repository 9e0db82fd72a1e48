//! `nullspace predict MODEL_DIR STATES --out FILE`: a model bundle's `π̃(x)` and, per group,
//! `Ñ(x)` at new states (dispatched from `predict` when its first argument is a directory).

use crate::common::{fmt_num, timed};
use nullspace::recording::predict_files;
use nullspace::Result;
use std::path::Path;

/// Predicts with the bundle in `model_dir` at the states of `states` (.npz with `X`, or CSV
/// with `x0…` columns; plus `Phi_A` when the bundle's features come from the data) and writes
/// `out` (.npz: `X`, `Pi_hat`, `N` G×N×Q×Q, `constraint`; otherwise CSV: `x…`, `pi_hat…`,
/// `N_g{label}_{i}_{j}`), atomically.
pub fn run(model_dir: &Path, states: &Path, out: &Path) -> Result<()> {
    let (pred, secs) = timed(|| predict_files(model_dir, states, out));
    let pred = pred?;
    let n = pred.len();
    let mean_norm =
        (0..n).map(|i| pred.pi[i * pred.q..(i + 1) * pred.q].iter().map(|v| v * v).sum::<f64>().sqrt()).sum::<f64>()
            / n.max(1) as f64;
    let labels: Vec<String> = pred.groups.iter().map(|g| g.to_string()).collect();
    println!(
        "predicted π̃ and Ñ for {n} states (P = {}, Q = {}) with {} in {secs:.3} s",
        pred.p,
        pred.q,
        model_dir.display()
    );
    println!("  groups {}; mean ‖π̃(x)‖ = {}", labels.join(", "), fmt_num(mean_norm));
    println!("  wrote {}", out.display());
    Ok(())
}
