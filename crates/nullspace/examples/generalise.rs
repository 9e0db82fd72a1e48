//! Runs the generalisation experiment (docs/policy.md, "Generalisation") and prints its result as
//! JSON: `cargo run --release --example generalise -- [TRIALS] [ready|uniform] [SEED]`.

use nullspace::experiments::generalise::{run_generalise, GeneraliseOptions};
use nullspace::experiments::memo::Memo;
use nullspace::experiments::tables::Quiet;

fn main() -> nullspace::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut opts = GeneraliseOptions::default();
    if let Some(t) = args.first() {
        opts.trials = t.parse().map_err(|_| nullspace::Error::Invalid(format!("trials: '{t}'")))?;
    }
    if let Some(d) = args.get(1) {
        opts.start_poses = d.parse()?;
    }
    if let Some(s) = args.get(2) {
        opts.seed = s.parse().map_err(|_| nullspace::Error::Invalid(format!("seed: '{s}'")))?;
    }
    let mut r = run_generalise(&opts, &Quiet, &Memo::default())?;
    r.rollouts.clear();
    println!("{}", serde_json::to_string_pretty(&r).expect("serialises"));
    Ok(())
}
